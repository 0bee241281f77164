"""Validation of parameter values: each value against its field, and combinations of values.

:func:`check_flat` checks a flat ``{"group.key": value}`` mapping against the schema (unknown keys
with a close match, missing keys, type, finiteness, closed range); :func:`parse_override` reads
one ``--set group.key=value``; :func:`check_consistency` runs the cross-parameter rules (endstops
vs linkage, controller rates, limits vs motor ratings, filter cutoffs vs Nyquist, sensor range,
series compliance of the high-fidelity backlash contact) and returns every violation;
:func:`validate_flat` and :func:`merge_overrides` combine them for :class:`ParameterSet`.
Each message names the keys and values involved; units are SI (m, rad, Hz, A, rad/s).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping

from ironbird.config.fields import BAD, Errors
from ironbird.errors import InputError, close_match
from ironbird.params.schema import Spec, groups, load_schema
from ironbird.params.schema import format_number as _f

RATE_RATIO_RTOL = 1e-9  # relative tolerance on "step_rate / loop_rate is a whole number"


# --- linkage geometry (eq. 2-3 of the paper) -----------------------------------------------------


def rod_length(es: float, rs: float, beta0: float, beta: float) -> float:
    """Actuator length L(beta) = sqrt(E_s^2 + R_s^2 - 2 E_s R_s cos(beta + beta_s0)) [m]."""
    return math.sqrt(es * es + rs * rs - 2.0 * es * rs * math.cos(beta + beta0))


def rod_position(es: float, rs: float, beta0: float, beta: float) -> float:
    """Rod position x(beta) = L(beta) - L(0) [m] for surface angle ``beta`` [rad]."""
    return rod_length(es, rs, beta0, beta) - rod_length(es, rs, beta0, 0.0)


def lever_arm(es: float, rs: float, beta0: float, beta: float) -> float:
    """Lever arm dx/dbeta = E_s R_s sin(beta + beta_s0) / L(beta) [m/rad = m]."""
    return es * rs * math.sin(beta + beta0) / rod_length(es, rs, beta0, beta)


# --- cross-parameter rules -----------------------------------------------------------------------


class _Ctx:
    """Values, per-key sources and the collected errors of one consistency pass."""

    def __init__(self, values: Mapping, specs: Mapping[str, Spec], source: str, origins: Mapping[str, str]):
        self.v, self.specs, self.source, self.origins = values, specs, source, origins
        self.errors: list[InputError] = []

    def has(self, *keys: str) -> bool:
        return all(k in self.v for k in keys)

    def fail(self, key: str, problem: str, allowed: str, *others: str) -> None:
        """Record that ``key`` (checked against ``others``) breaks a rule."""
        src = next((self.origins[k] for k in (key, *others) if k in self.origins), self.source)
        self.errors.append(
            InputError(src, key, problem, value=self.v[key], unit=self.specs[key].unit, allowed=allowed)
        )

    def kv(self, key: str) -> str:
        unit = self.specs[key].unit
        return f"{key} = {_f(self.v[key])}" + (f" {unit}" if unit != "1" else "")


_OPS = {
    "<": (lambda a, b: a < b, "below"),
    "<=": (lambda a, b: a <= b, "at most"),
    ">=": (lambda a, b: a >= b, "at least"),
}


def _cmp(c: _Ctx, key: str, op: str, other: str) -> None:
    """Rule ``v[key] <op> v[other]``; a violation is reported on ``key``."""
    if not c.has(key, other):
        return
    test, words = _OPS[op]
    if not test(c.v[key], c.v[other]):
        c.fail(key, f"must be {words} {c.kv(other)}", f"{op} {_f(c.v[other])}", other)


def _endstops(c: _Ctx) -> None:
    _cmp(c, "endstops.rod_min_m", "<", "endstops.rod_max_m")
    _cmp(c, "endstops.surface_min_rad", "<", "endstops.surface_max_rad")
    _cmp(c, "kinematics.min_surface_angle_rad", "<", "kinematics.max_surface_angle_rad")
    _cmp(c, "endstops.surface_min_rad", ">=", "kinematics.min_surface_angle_rad")
    _cmp(c, "endstops.surface_max_rad", "<=", "kinematics.max_surface_angle_rad")


def _linkage(c: _Ctx) -> None:
    e, r, b0 = (
        "kinematics.hinge_to_airframe_m",
        "kinematics.hinge_to_rod_end_m",
        "kinematics.neutral_angle_rad",
    )
    lo, hi = "kinematics.min_surface_angle_rad", "kinematics.max_surface_angle_rad"
    if not c.has(e, r, b0, lo, hi):
        return
    v = c.v
    geometry_ok = True
    if not v[e] > v[r]:
        c.fail(e, f"must be longer than {c.kv(r)} (3-bar linkage E_s > R_s)", f"> {_f(v[r])}", r)
        geometry_ok = False
    if not v[b0] + v[lo] > 0.0:
        c.fail(
            lo,
            f"{c.kv(b0)} + {c.kv(lo)} must stay above 0 rad so that the rod length is monotonic",
            f"> {_f(-v[b0])}",
            b0,
        )
        geometry_ok = False
    if not v[b0] + v[hi] < math.pi:
        c.fail(
            hi,
            f"{c.kv(b0)} + {c.kv(hi)} must stay below pi rad so that the rod length is monotonic",
            f"< {_f(math.pi - v[b0])}",
            b0,
        )
        geometry_ok = False
    if not geometry_ok or not v[lo] < v[hi] or not c.has("endstops.rod_min_m", "endstops.rod_max_m"):
        return
    x_lo = rod_position(v[e], v[r], v[b0], v[lo])
    x_hi = rod_position(v[e], v[r], v[b0], v[hi])
    stroke = f"[{x_lo:.6g}, {x_hi:.6g}]"
    why = (
        f"must lie inside the rod stroke {stroke} m that the linkage ({c.kv(e)}, {c.kv(r)}, {c.kv(b0)}) "
        f"produces over [{_f(v[lo])}, {_f(v[hi])}] rad"
    )
    for key in ("endstops.rod_min_m", "endstops.rod_max_m"):
        if not x_lo <= v[key] <= x_hi:
            c.fail(key, why, stroke, e, r, b0, lo, hi)


_LOOP_RATES = (
    "controller.setpoint_rate_hz",
    "controller.position_loop_rate_hz",
    "controller.speed_loop_rate_hz",
)


def _rates(c: _Ctx) -> None:
    step = "controller.step_rate_hz"
    if c.has(step):
        fs = c.v[step]
        for key in _LOOP_RATES:
            if not c.has(key):
                continue
            n = fs / c.v[key]
            k = round(n)
            if k < 1 or abs(n - k) > RATE_RATIO_RTOL * n:
                k1 = max(1, math.floor(n))
                near = sorted({fs / k1, fs / (k1 + 1)}, reverse=True)
                c.fail(
                    key,
                    f"{c.kv(step)} divided by it is {n:.6g}, not a whole number of steps",
                    f"{step} / whole number, e.g. " + " or ".join(f"{x:.6g}" for x in near),
                    step,
                )
    chain = (*_LOOP_RATES, step)
    for low, high in itertools.pairwise(chain):
        _cmp(c, low, "<=", high)


def _limits(c: _Ctx) -> None:
    _cmp(c, "controller.current_limit_a", "<=", "motor.max_current_a")
    _cmp(c, "controller.speed_limit_rad_s", "<=", "motor.max_speed_rad_s")
    _cmp(c, "sensors.current_range_a", ">=", "motor.max_current_a")


def _filters(c: _Ctx) -> None:
    loop = "controller.speed_loop_rate_hz"
    for key in ("controller.speed_filter_cutoff_hz", "controller.command_filter_cutoff_hz"):
        if c.has(key, loop) and not c.v[key] < c.v[loop] / 2.0:
            c.fail(
                key,
                f"must be below the Nyquist frequency of the speed loop ({c.kv(loop)} / 2)",
                f"< {_f(c.v[loop] / 2.0)}",
                loop,
            )


def _hifi(c: _Ctx) -> None:
    """The high-fidelity model puts the structure in series with the backlash contact: the
    contact must be stiffer than the whole compliance (kinematics.stiffness_n_per_m)."""
    kc, kt = "hifi.backlash_contact_stiffness_n_per_m", "kinematics.stiffness_n_per_m"
    if c.has(kc, kt) and not c.v[kc] > c.v[kt]:
        c.fail(
            kc,
            f"must exceed {c.kv(kt)} (the structure in series with the contact makes up "
            "the rest of the compliance)",
            f"> {_f(c.v[kt])}",
            kt,
        )


def elastic_stop_limit(v: Mapping) -> tuple[float, float]:
    """(omega_c * dt, the largest stable hifi.endstop_stiffness_n_per_m [N/m]) of the elastic
    endstops of the real-time step (full level and above, ``sim.coefficients.drivetrain``).

    In contact the stop spring and the rod compliance act together; the fastest mode of the
    contact is bounded (Gershgorin) by the larger row of M^-1 K:

        rotor:    (k_cs + 2 k_r) lead_k^2 / J_e          k_cs = k_c k_a / (k_c + k_a)
        surface:  (k_c la0^2 + 2 k_r la_max^2) / J_s      k_r = k_t k_a / (k_t + k_a)

    (k_c stop, k_a screw axial, k_t rod stiffness; la0 the lever arm at 0 and la_max its largest
    value over the working range).  Semi-implicit Euler with the damper implicit is stable for
    omega dt < 2 whatever the damping (docs/model.md); the rule asks omega_c dt <= 1, a factor
    of 2 of margin for the stroke, the friction and the control loops."""
    lead_k = v["screw.lead_m"] / (2.0 * math.pi)
    dt = 1.0 / v["controller.step_rate_hz"]
    e, r, b0 = (
        v["kinematics.hinge_to_airframe_m"],
        v["kinematics.hinge_to_rod_end_m"],
        v["kinematics.neutral_angle_rad"],
    )
    lo, hi = v["kinematics.min_surface_angle_rad"], v["kinematics.max_surface_angle_rad"]
    la0 = lever_arm(e, r, b0, 0.0)
    la_max = max(abs(lever_arm(e, r, b0, lo + (hi - lo) * i / 200.0)) for i in range(201))
    k_a, k_t, k_c = (
        v["hifi.screw_stiffness_n_per_m"],
        v["kinematics.stiffness_n_per_m"],
        v["hifi.endstop_stiffness_n_per_m"],
    )
    k_r = k_t * k_a / (k_t + k_a)
    j_e, j_s = v["motor.ema_inertia_kg_m2"], v["surface.inertia_kg_m2"]
    k_cs = k_c * k_a / (k_c + k_a)
    w2 = max((k_cs + 2.0 * k_r) * lead_k**2 / j_e, (k_c * la0**2 + 2.0 * k_r * la_max**2) / j_s)
    # the stiffness at which omega_c dt = 1
    k_rot = j_e / (lead_k * dt) ** 2 - 2.0 * k_r  # largest k_cs of the rotor row
    k_max_rot = math.inf if k_rot >= k_a else (1.0 / (1.0 / k_rot - 1.0 / k_a) if k_rot > 0 else 0.0)
    k_max_surf = max(j_s / dt**2 - 2.0 * k_r * la_max**2, 0.0) / la0**2
    return math.sqrt(w2) * dt, min(k_max_rot, k_max_surf)


_ELASTIC_KEYS = (
    "screw.lead_m",
    "controller.step_rate_hz",
    "kinematics.hinge_to_airframe_m",
    "kinematics.hinge_to_rod_end_m",
    "kinematics.neutral_angle_rad",
    "kinematics.min_surface_angle_rad",
    "kinematics.max_surface_angle_rad",
    "hifi.screw_stiffness_n_per_m",
    "kinematics.stiffness_n_per_m",
    "hifi.endstop_stiffness_n_per_m",
    "motor.ema_inertia_kg_m2",
    "surface.inertia_kg_m2",
)


def _elastic_stops(c: _Ctx) -> None:
    """The elastic endstops of the real-time step (full level and above) must be stable at its
    step rate: omega_c dt <= 1 (``elastic_stop_limit``)."""
    if not c.has(*_ELASTIC_KEYS) or c.errors:
        return
    wdt, k_max = elastic_stop_limit(c.v)
    if wdt > 1.0:
        key = "hifi.endstop_stiffness_n_per_m"
        c.fail(
            key,
            f"makes the elastic endstop contact of the real-time step too fast for its step rate "
            f"(omega_c * dt = {wdt:.3g}, at most 1 with {c.kv('controller.step_rate_hz')})",
            f"<= {_f(k_max)}",
            "controller.step_rate_hz",
        )


def _thermal(c: _Ctx) -> None:
    """A heated rotor node needs a path out: rotor losses with both rotor conductances at 0 would
    heat the magnets without bound."""
    share = "thermal.rotor_loss_share"
    g = ("thermal.magnet_to_winding_conductance_w_per_k", "thermal.magnet_to_housing_conductance_w_per_k")
    if c.has(share, *g) and c.v[share] > 0.0 and c.v[g[0]] + c.v[g[1]] <= 0.0:
        c.fail(
            share,
            f"heats a rotor node with no path out ({c.kv(g[0])}, {c.kv(g[1])}): "
            "the magnets would heat without bound",
            "0 while both rotor conductances are 0",
            *g,
        )


RULES: tuple[Callable[[_Ctx], None], ...] = (
    _thermal,
    _endstops,
    _linkage,
    _rates,
    _limits,
    _filters,
    _hifi,
    _elastic_stops,
)


def check_consistency(
    values: Mapping, specs: Mapping[str, Spec], source: str, origins: Mapping[str, str] | None = None
) -> list[InputError]:
    """Every violated cross-parameter rule, as InputErrors (empty list: consistent).

    ``values`` may be partial (keys that failed their own checks are left out); a rule whose keys
    are not all present is skipped.  ``origins`` maps keys set by an override to that override's
    source (``"--set k=v"``), which is then named instead of ``source``.
    """
    ctx = _Ctx(values, specs, source, origins or {})
    for rule in RULES:
        rule(ctx)
    return ctx.errors


# --- values against the schema --------------------------------------------------------------------


def suggest(group: str, key: str, schema: Mapping[str, Spec]) -> str | None:
    """Best guess for an unknown ``group.key``: a key of the same group, else a dotted key elsewhere."""
    by_group = groups(schema)
    elsewhere = [f"{g}.{key}" for g, keys in by_group.items() if key in keys and g != group]
    if elsewhere:  # right key, wrong group
        return elsewhere[0]
    if group in by_group:
        hit = close_match(key, by_group[group])
        if hit:
            return hit
    bare = {s.key: s.name for s in schema.values()}
    hit = close_match(key, bare)
    if hit:
        return bare[hit]
    return close_match(f"{group}.{key}", schema)


def unknown_parameter(
    source: str, name: str, value, hint: str | None, group: str, schema: Mapping[str, Spec]
) -> InputError:
    """Unknown-key error; with a suggestion, it also shows the suggested key's unit and range."""
    spec = schema.get(hint if hint and "." in hint else f"{group}.{hint}") if hint else None
    if spec is None:
        return InputError(source, name, "unknown parameter", value=value, suggestion=hint)
    return InputError(
        source,
        name,
        f"unknown parameter (range shown is that of {spec.name})",
        value=value,
        unit=spec.unit,
        allowed=spec.allowed(),
        suggestion=hint,
    )


def check_flat(flat: Mapping, source: str, schema: Mapping[str, Spec]) -> tuple[dict, list[InputError]]:
    """Valid values of a flat mapping and the errors of the rest (unknown, missing, type, range)."""
    values: dict = {}
    errors = Errors(source)
    for name, raw in flat.items():
        spec = schema.get(name)
        if spec is None:
            group, _, key = str(name).partition(".")
            errors.errors.append(
                unknown_parameter(source, str(name), raw, suggest(group, key, schema), group, schema)
            )
            continue
        value = spec.read(errors, name, raw)
        if value is not BAD:
            values[name] = value
    present = {str(n).partition(".")[0] for n in flat}
    for group, keys in groups(schema).items():
        if group not in present:
            errors.err(group, f"missing table [{group}] and its parameter(s): " + ", ".join(keys))
            continue
        for key in keys:
            spec = schema[f"{group}.{key}"]
            if spec.name not in flat:
                errors.err(spec.name, "missing parameter", unit=spec.unit, allowed=spec.allowed())
    return values, errors.errors


def validate_flat(values: Mapping, source: str = "<memory>") -> dict:
    """A complete flat ``{"group.key": value}`` mapping, checked and coerced; raises InputError(s)."""
    schema = load_schema()
    errors = Errors(source)
    checked, value_errors = check_flat(values, source, schema)
    errors.extend(value_errors)
    errors.extend(check_consistency(checked, schema, source))
    errors.raise_if_any()
    return checked


def _parse_text(spec: Spec, text: str, source: str):
    """Override text -> typed value (not yet range-checked)."""

    def bad(problem: str):
        return InputError(source, spec.name, problem, value=text, unit=spec.unit, allowed=spec.allowed())

    if spec.type == "bool":
        if text.lower() in ("true", "false"):
            return text.lower() == "true"
        raise bad("must be true or false")
    if spec.type == "int":
        try:
            return int(text)
        except ValueError:
            pass
        try:
            number = float(text)
        except ValueError:
            raise bad("must be an integer") from None
        if number.is_integer():
            return int(number)
        raise bad("must be an integer")
    try:
        return float(text)
    except ValueError:
        raise bad("must be a number") from None


def parse_override(text: str, schema: Mapping[str, Spec] | None = None) -> tuple[str, object]:
    """``"motor.resistance_ohm=0.4"`` -> ``("motor.resistance_ohm", 0.4)``, checked; raises InputError.

    The error source is ``"--set <text>"``.
    """
    schema = load_schema() if schema is None else schema
    source = f"--set {text}"
    name, eq, value_text = str(text).partition("=")
    name, value_text = name.strip(), value_text.strip()
    if not eq or not name:
        raise InputError(
            source,
            name or "(none)",
            "malformed override, expected GROUP.KEY=VALUE",
            allowed="e.g. motor.resistance_ohm=0.4",
        )
    spec = schema.get(name)
    if spec is None:
        group, dot, key = name.partition(".")
        hint = suggest(group, key, schema) if dot else suggest("", name, schema)
        if hint is not None and "." not in hint:
            hint = f"{group}.{hint}"
        raise unknown_parameter(source, name, value_text, hint, group, schema)
    errors = Errors(source)
    value = spec.read(errors, name, _parse_text(spec, value_text, source))
    errors.raise_if_any()
    return name, value


def merge_overrides(
    values: dict, source: str, base: tuple[str, ...], overrides: Iterable[str], errors: list[InputError]
) -> tuple[dict, tuple[str, ...]]:
    """Apply overrides to ``values`` (in place), check the result, append every problem to
    ``errors``; returns the values and every override applied (``base`` first)."""
    schema = load_schema()
    applied = list(base)
    origins: dict[str, str] = {}
    for text in overrides:
        try:
            name, value = parse_override(text, schema)
        except InputError as err:
            errors.append(err)
            continue
        values[name] = value
        origins[name] = f"--set {text}"
        applied.append(str(text))
    errors += check_consistency(values, schema, source, origins)
    return values, tuple(applied)
