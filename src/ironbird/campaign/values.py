"""The values of a campaign spec: what one key is (:class:`Setting`: unit, type, allowed range),
and its value -- :class:`Fixed` (a number), :class:`Grid` (an array: a grid axis) or :class:`Dist`
(a distribution table sampled per run) -- with their validation.

Distributions (``kind``): ``uniform {low, high}``, ``normal {mean, std}``, ``lognormal {median,
sigma}`` (sigma of the logarithm), ``choice {values, weights}``.  ``normal`` and ``lognormal``
may be bounded by ``truncate = [low, high]`` (drawn from the truncated distribution) or ``clip =
[low, high]`` (values beyond are set to the bound), each with a ``reason``.  ``relative = true``
(parameters only) makes every number a multiple of the parameter's base value; ``mean``/``median``
default to the base value (1 when relative).  Integer and boolean keys take ``choice`` only.
A bounded distribution must stay inside the allowed range; an unbounded one must be centred in it
(a sample outside makes that run fail, and the run is recorded as failed with the reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ironbird.config.fields import BAD, REQUIRED, Errors, Field, finite_float, is_number
from ironbird.errors import close_match

DISTRIBUTIONS = ("uniform", "normal", "lognormal", "choice")
DIST_FIELDS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std", "truncate", "clip"),
    "lognormal": ("median", "sigma", "truncate", "clip"),
    "choice": ("values", "weights"),
}
COMMON_DIST_FIELDS = ("kind", "relative", "reason")


# --- settings: what one key of the spec is -------------------------------------------------------
class Setting(Field):
    """One settable key: a :class:`ironbird.config.fields.Field` (unit, type "float"/"int"/"bool",
    allowed range, default, meaning) and, for a fault setting that sets a parameter, ``param`` (its
    range comes from the parameter schema) and ``base`` (the base set's value, that relative
    distributions scale).  Built as ``Setting(key, unit, type, lo, hi, meaning, required=...,
    default=..., lo_open=..., hi_open=..., param=..., base=...)``."""

    def __init__(
        self,
        key: str,
        unit: str,
        type: str,
        lo,
        hi,
        meaning: str,
        required: bool = False,
        default: Any = None,
        lo_open: bool = False,
        hi_open: bool = False,
        param: str | None = None,
        base: Any = None,
    ):
        super().__init__(
            key,
            type,
            unit,
            lo,
            hi,
            meaning,
            REQUIRED if required else default,
            lo_open=lo_open,
            hi_open=hi_open,
        )
        object.__setattr__(self, "param", param)  # frozen like every Field
        object.__setattr__(self, "base", base)


def num_text(x) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return repr(x)
    return f"{x:g}" if isinstance(x, float) else str(x)


# --- values: fixed, grid, distribution -----------------------------------------------------------
@dataclass(frozen=True)
class Fixed:
    value: Any

    def canonical(self):
        return self.value


@dataclass(frozen=True)
class Grid:
    values: tuple

    def canonical(self):
        return {"grid": list(self.values)}


@dataclass(frozen=True)
class Dist:
    """A distribution sampled per run.  With ``relative`` every number of it is a multiple of the
    base value (``base``)."""

    kind: str
    args: tuple  # ((field, value), ...) in DIST_FIELDS order, given fields only
    relative: bool = False
    reason: str | None = None
    base: Any = None

    def get(self, name: str, default=None):
        return dict(self.args).get(name, default)

    def canonical(self):
        out = {"kind": self.kind, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in self.args}}
        if self.relative:
            out["relative"] = True
        if self.reason is not None:
            out["reason"] = self.reason
        return out

    def _scale(self) -> float:
        return float(self.base) if self.relative else 1.0

    def center(self) -> float:
        """mean (normal) or median (lognormal), absolute; default: the base value."""
        key = "mean" if self.kind == "normal" else "median"
        v = self.get(key)
        if v is None:
            return float(self.base)
        return v * self._scale()

    def support(self) -> tuple[float, float] | None:
        """The closed interval every sample lies in, absolute (None: unbounded)."""
        s = self._scale()
        if self.kind == "uniform":
            return tuple(sorted((self.get("low") * s, self.get("high") * s)))
        if self.kind == "choice":
            vals = [v for v in self.get("values") if not isinstance(v, bool)]
            return (min(vals) * s, max(vals) * s) if vals else None
        bounds = self.get("truncate") or self.get("clip")
        if bounds is None:
            return (0.0, math.inf) if self.kind == "lognormal" and s > 0 else None
        return tuple(sorted((bounds[0] * s, bounds[1] * s)))

    def sample(self, rng):
        """One draw from ``rng`` (a numpy Generator): a Python float, int or bool."""
        s = self._scale()
        if self.kind == "choice":
            vals = self.get("values")
            w = self.get("weights")
            p = None if w is None else [x / sum(w) for x in w]
            v = vals[int(rng.choice(len(vals), p=p))]
            return v if isinstance(v, (bool, int)) and not self.relative else float(v * s)
        if self.kind == "uniform":
            lo, hi = self.get("low"), self.get("high")
            return float((lo + (hi - lo) * rng.random()) * s)
        trunc, clip = self.get("truncate"), self.get("clip")
        if self.kind == "normal":
            mean = self.get("mean", 1.0 if self.relative else None)
            mean = float(self.base) if mean is None else mean
            std = self.get("std")
            if trunc is not None:
                from scipy.stats import truncnorm

                a, b = (trunc[0] - mean) / std, (trunc[1] - mean) / std
                x = float(truncnorm.ppf(rng.random(), a, b, loc=mean, scale=std))
            else:
                x = float(rng.normal(mean, std))
        else:  # lognormal: median * exp(sigma * z)
            med = self.get("median", 1.0 if self.relative else None)
            med = float(self.base) if med is None else med
            sigma = self.get("sigma")
            if trunc is not None:
                from scipy.stats import truncnorm

                a, b = (math.log(trunc[0] / med) / sigma, math.log(trunc[1] / med) / sigma)
                z = float(truncnorm.ppf(rng.random(), a, b))
            else:
                z = float(rng.standard_normal())
            x = med * math.exp(sigma * z)
        if clip is not None:
            x = min(max(x, clip[0]), clip[1])
        return float(x * s)


Value = Fixed | Grid | Dist


# --- validation ------------------------------------------------------------------------------------
Ctx = Errors  # the collector of one spec's errors (ironbird.config.fields)


def _check_scalar(ctx: Errors, key: str, raw, s: Setting, what: str = "value"):
    """``raw`` as a value of setting ``s`` (type and range), or None after recording an error."""
    if s.type == "float" and not is_number(raw):
        ctx.err(
            key,
            f"{what} must be a number, an array of numbers (grid) or a distribution table",
            value=raw,
            unit=s.unit,
            allowed=s.allowed(),
        )
        return None
    x = s.read(ctx, key, raw, what=f"{what} ")
    return None if x is BAD else x


def _positive(ctx: Errors, key: str, raw, unit: str | None = None):
    if finite_float(raw) is None or not raw > 0:
        ctx.err(key, "must be a positive number", value=raw, unit=unit, allowed="> 0")
        return None
    return float(raw)


def _finite(ctx: Errors, key: str, raw, unit: str | None = None):
    if finite_float(raw) is None:
        ctx.err(key, "must be a finite number", value=raw, unit=unit)
        return None
    return float(raw)


def _bounds(ctx: Errors, key: str, raw, unit: str | None):
    if not isinstance(raw, list) or len(raw) != 2 or any(finite_float(x) is None for x in raw):
        ctx.err(key, "must be [low, high], two finite numbers", value=raw, unit=unit)
        return None
    if not raw[0] < raw[1]:
        ctx.err(key, "low must be below high", value=raw, unit=unit, allowed="low < high")
        return None
    return (float(raw[0]), float(raw[1]))


def _read_dist(ctx: Errors, key: str, raw: dict, s: Setting):
    """A distribution table -> Dist, or None after recording errors."""
    kind = raw.get("kind")
    if kind is None:
        ctx.err(f"{key}.kind", "a distribution table needs 'kind'", allowed=", ".join(DISTRIBUTIONS))
        return None
    if kind not in DISTRIBUTIONS:
        ctx.err(
            f"{key}.kind",
            "unknown distribution",
            value=kind,
            allowed=", ".join(DISTRIBUTIONS),
            suggestion=close_match(str(kind), DISTRIBUTIONS),
        )
        return None
    fields = DIST_FIELDS[kind]
    n_err = len(ctx.errors)
    ctx.unknown_keys(key, raw, COMMON_DIST_FIELDS + fields, what=f"field of a '{kind}' distribution")
    relative = raw.get("relative", False)
    if not isinstance(relative, bool):
        ctx.err(f"{key}.relative", "must be true or false", value=relative, allowed="true or false")
        relative = False
    if relative and (s.base is None or s.type != "float"):
        ctx.err(
            f"{key}.relative",
            "relative needs a float parameter with a base value "
            "([dispersion] entries and the parameter keys of [faults.*] only)",
            value=True,
        )
        relative = False
    if relative and s.base == 0:
        ctx.err(
            f"{key}.relative",
            f"the base value of {s.param} is 0; a relative spread of it is always 0 (give absolute numbers)",
            value=True,
        )
        relative = False
    reason = raw.get("reason")
    if reason is not None and (not isinstance(reason, str) or not reason.strip()):
        ctx.err(f"{key}.reason", "must be a non-empty string", value=reason)
        reason = None
    unit = "1 (multiples of the base value)" if relative else s.unit
    if s.type in ("int", "bool") and kind != "choice":
        ctx.err(f"{key}.kind", f"{s.type} values take a 'choice' distribution", value=kind, allowed="choice")
        return None
    args: dict[str, Any] = {}
    missing = [
        f
        for f in {
            "uniform": ("low", "high"),
            "normal": ("std",),
            "lognormal": ("sigma",),
            "choice": ("values",),
        }[kind]
        if f not in raw
    ]
    for f in missing:
        ctx.err(f"{key}.{f}", f"missing field of a '{kind}' distribution", allowed=", ".join(fields))
    if kind == "uniform" and not missing:
        lo, hi = _finite(ctx, f"{key}.low", raw["low"], unit), _finite(ctx, f"{key}.high", raw["high"], unit)
        if lo is not None and hi is not None:
            if not lo < hi:
                ctx.err(
                    f"{key}.high",
                    f"must be above low = {num_text(lo)}",
                    value=hi,
                    unit=unit,
                    allowed=f"> {num_text(lo)}",
                )
            args = {"low": lo, "high": hi}
    elif kind in ("normal", "lognormal"):
        center, spread = ("mean", "std") if kind == "normal" else ("median", "sigma")
        if center in raw:
            c = (_finite if kind == "normal" else _positive)(ctx, f"{key}.{center}", raw[center], unit)
            if c is not None:
                args[center] = c
        elif s.base is None:
            ctx.err(
                f"{key}.{center}",
                f"missing field of a '{kind}' distribution (no base value to default to)",
                unit=s.unit,
            )
        if spread in raw:
            v = _positive(ctx, f"{key}.{spread}", raw[spread], unit if kind == "normal" else "1")
            if v is not None:
                args[spread] = v
        if "truncate" in raw and "clip" in raw:
            ctx.err(f"{key}.clip", "give truncate or clip, not both", value=raw["clip"])
        for bound in ("truncate", "clip"):
            if bound in raw:
                b = _bounds(ctx, f"{key}.{bound}", raw[bound], unit)
                if b is not None:
                    if kind == "lognormal" and b[0] <= 0:
                        ctx.err(
                            f"{key}.{bound}",
                            "a lognormal is positive: low must be > 0",
                            value=list(b),
                            unit=unit,
                            allowed="0 < low < high",
                        )
                    else:
                        args[bound] = b
                if reason is None:
                    ctx.err(
                        f"{key}.reason",
                        f'{bound} needs a reason = "..." (why the '
                        "distribution is bounded; stored with the runs)",
                    )
    elif kind == "choice" and not missing:
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            ctx.err(
                f"{key}.values", "must be a non-empty array", value=vals, unit=s.unit, allowed=s.allowed()
            )
        else:
            checked = [
                _check_scalar(ctx, f"{key}.values[{i}]", v, s)
                if not relative
                else _finite(ctx, f"{key}.values[{i}]", v, unit)
                for i, v in enumerate(vals)
            ]
            if all(c is not None for c in checked):
                args["values"] = tuple(checked)
        if "weights" in raw:
            w = raw["weights"]
            if (
                not isinstance(w, list)
                or not all(finite_float(x) is not None and x >= 0 for x in w)
                or not sum(w) > 0
            ):
                ctx.err(
                    f"{key}.weights", "must be an array of non-negative numbers with a positive sum", value=w
                )
            elif isinstance(vals, list) and len(w) != len(vals):
                ctx.err(
                    f"{key}.weights",
                    f"{len(w)} weights for {len(vals)} values",
                    value=w,
                    allowed=f"{len(vals)} weights (one per value)",
                )
            else:
                args["weights"] = tuple(float(x) for x in w)
    if len(ctx.errors) > n_err:
        return None
    d = Dist(kind, tuple((f, args[f]) for f in fields if f in args), relative, reason, s.base)
    _check_support(ctx, key, d, s)
    return d if len(ctx.errors) == n_err else None


def _check_support(ctx: Errors, key: str, d: Dist, s: Setting) -> None:
    """Bounded distributions must stay inside the allowed range; unbounded ones must be centred
    inside it (a sample outside makes that run fail, and is recorded as such)."""
    if s.type == "bool":
        return
    if d.kind == "choice":
        if d.relative:
            for i, v in enumerate(d.get("values")):
                if not s.contains(v * d.base):
                    ctx.err(
                        f"{key}.values[{i}]",
                        f"x base value {num_text(d.base)} is out of range",
                        value=v * d.base,
                        unit=s.unit,
                        allowed=s.allowed(),
                    )
        return
    sup = d.support()
    if sup is not None and math.isfinite(sup[1]):
        if not (s.contains(sup[0]) and s.contains(sup[1])):
            ctx.err(
                key,
                f"the '{d.kind}' distribution reaches outside the allowed range "
                f"(samples in [{num_text(sup[0])}, {num_text(sup[1])}])",
                value=list(sup),
                unit=s.unit,
                allowed=s.allowed(),
            )
        return
    if d.kind in ("normal", "lognormal"):
        c = d.center()
        if not s.contains(c):
            what = "mean" if d.kind == "normal" else "median"
            ctx.err(
                key,
                f"the {what} of the '{d.kind}' distribution is out of range",
                value=c,
                unit=s.unit,
                allowed=s.allowed(),
            )


def read_value(ctx: Errors, key: str, raw, s: Setting):
    """A spec value: number/bool (Fixed), array (Grid) or table (Dist); None after errors."""
    if isinstance(raw, dict):
        return _read_dist(ctx, key, raw, s)
    if isinstance(raw, list):
        if not raw:
            ctx.err(key, "a grid needs at least one value", value=raw, unit=s.unit, allowed=s.allowed())
            return None
        vals = [_check_scalar(ctx, f"{key}[{i}]", v, s) for i, v in enumerate(raw)]
        if any(v is None for v in vals):
            return None
        if len(set(vals)) != len(vals):
            ctx.err(key, "a grid lists a value twice", value=raw, unit=s.unit)
            return None
        return Grid(tuple(vals))
    v = _check_scalar(ctx, key, raw, s)
    return None if v is None else Fixed(v)
