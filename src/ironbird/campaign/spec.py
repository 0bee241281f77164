"""Campaign specification files (TOML): schema, validation and the validated :class:`CampaignSpec`.

A campaign spec names the scenarios, the fault classes with their grids or sampled distributions,
the parameter dispersions and input (load) modifiers, what to record at which rate, how many runs
and where the dataset goes.  ``docs/campaign.md`` is the reference; in short::

    [campaign]
    name = "balanced"                     # default: the file name without .toml
    seed = 20240917                       # integer >= 0; same seed -> same dataset
    output_dir = "balanced_dataset"       # relative to the current directory
    scenarios = ["position_loop", "tet_sequence"]   # built-ins or .toml paths (relative to this file)
    duration_s = 0.5                      # optional: simulate only the first 0.5 s of each
    runs_per_case = 2                     # runs of every (scenario, fault case, grid case)
    batch_size = 32                       # runs per task (the kernel steps them together)
    params = "my_actuator.toml"           # optional base parameter set (default: reference)

    [record]
    signals = ["rod_position_m", "i_q_a"] # any of ironbird.sim.batch.RECORDABLE
    rate_hz = 1000.0                      # divides the 12 kHz step rate; anti-alias filtered
    anti_alias_order = 4                  # Butterworth order 0..8 (0 = plain decimation)

    [faults]
    types = ["healthy", "EMDMD", "MBDO"]  # the classes; each fault needs its table below

    [faults.EMDMD]
    severity = [0.2, 0.5]                 # an array is a grid axis
    onset_s = { kind = "uniform", low = 0.1, high = 0.3 }   # a table is sampled per run
    rate_per_s = 0.0                      # a number is fixed

    [dispersion]                          # parameters, by their parameter-file name
    "motor.resistance_ohm" = { kind = "normal", mean = 1.0, std = 0.05, relative = true }

    [inputs.hinge_moment_nm]              # scale and offset of a scenario input (loads)
    scale = { kind = "uniform", low = 0.5, high = 1.5 }

Every value is a number (fixed), an array (a grid axis: the runs are the product of all axes) or a
distribution table (``uniform``, ``normal``, ``lognormal``, ``choice``) sampled per run from the
run's own seed.  All problems of a file are raised together (:class:`ironbird.errors.InputErrors`),
each naming the file, the key, the value, the unit and the allowed range, with a close-match
suggestion for unknown keys.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ironbird.campaign.values import DIST_FIELDS, Ctx, Fixed, Grid, Setting, num_text, read_value
from ironbird.config import toml as tomlfile
from ironbird.config.fields import BAD, Field, finite_float, table_schema
from ironbird.core import catalog, layout
from ironbird.errors import InputError, InputErrors, close_match

FORMAT = "ironbird-campaign/1"
LEVEL = "full"  # every fault needs the full model (V15-V22 are full + a fault)
HEALTHY = "healthy"
#: the fault classes of core.catalog.FAULTS by code
FAULTS = {f.code: f for f in catalog.FAULTS}
#: fault code -> the kernel input that injects it
FAULT_INPUTS = {code: f.input for code, f in FAULTS.items()}
FAULT_TYPES = (HEALTHY,) + tuple(FAULTS)

TOP_LEVEL_KEYS = ("campaign", "record", "faults", "dispersion", "inputs")
INPUT_MODIFIER_KEYS = ("scale", "offset")
#: inputs whose scenario signal a campaign may scale and offset (continuous, not faults)
MODIFIABLE_INPUTS = tuple(
    s.name for s in catalog.INPUTS if s.kind == "continuous" and s.name not in FAULT_INPUTS.values()
)
MAX_RUNS = 10_000_000
MAX_SEED = 2**63 - 1

_STRINGS = {"type": "array", "minItems": 1, "items": {"type": "string", "pattern": r"\S"}}
#: [campaign] keys; "scenarios" and "duration_s" are checked against the scenarios they name
#: runs per task by default: one block of the lane kernel (``core.soa.W`` lanes, which the kernel
#: steps together; measured per CPU second on 4 s runs: 8 lanes 457, 16 502, 32 550 sim-s)
DEFAULT_BATCH = 32
CAMPAIGN_FIELDS = {
    f.name: f
    for f in (
        Field("name", "str", meaning="campaign name (default: the file name without .toml)", default=None),
        Field("seed", "int", min=0, max=MAX_SEED, meaning="same seed -> same dataset"),
        Field(
            "output_dir",
            "str",
            meaning="folder the dataset is written to (relative to the current directory)",
        ),
        Field(
            "scenarios",
            "scenarios",
            meaning="built-in scenario names or .toml paths (relative to this file)",
            schema=_STRINGS,
        ),
        Field(
            "duration_s",
            "duration",
            "s",
            meaning="simulate only the first duration_s of each scenario",
            default=None,
            schema={"type": "number", "exclusiveMinimum": 0},
        ),
        Field(
            "runs_per_case",
            "int",
            min=1,
            max=MAX_RUNS,
            default=1,
            meaning="runs of every (scenario, fault case, grid case)",
        ),
        Field(
            "batch_size",
            "int",
            min=1,
            max=4096,
            default=DEFAULT_BATCH,
            meaning="runs per task (the kernel steps them together)",
        ),
        Field("params", "str", meaning="base parameter file (default: the reference set)", default=None),
    )
}
#: [record] keys; "rate_hz" must divide the step rate of the base parameter set
RECORD_FIELDS = {
    f.name: f
    for f in (
        Field(
            "signals", "signals", meaning="signals to record (ironbird.sim.batch.RECORDABLE)", schema=_STRINGS
        ),
        Field(
            "rate_hz",
            "rate",
            "Hz",
            meaning="record rate; divides the step rate",
            schema={"type": "number", "exclusiveMinimum": 0},
        ),
        Field(
            "anti_alias_order",
            "int",
            min=0,
            max=8,
            default=4,
            meaning="Butterworth order of the anti-alias filter (0 = plain decimation)",
        ),
    )
}
CAMPAIGN_KEYS = tuple(CAMPAIGN_FIELDS)
RECORD_KEYS = tuple(RECORD_FIELDS)


def _fault_settings(code: str, duration_s: float | None, schema, base) -> dict[str, Setting]:
    """The keys of ``[faults.<code>]`` (``duration_s``: the shortest simulated scenario)."""
    hi_onset = duration_s if duration_s is not None else math.inf
    out = {
        "onset_s": Setting(
            "onset_s",
            "s",
            "float",
            0.0,
            hi_onset,
            "fault onset, from the scenario start (rounded up to the "
            f"{1e3 / catalog.FRAME_RATE_HZ:g} ms frame grid); before it the run "
            "is healthy",
            required=True,
            hi_open=True,
        )
    }
    f = FAULTS[code]
    lo, hi = layout.INPUT_RANGES[f.input]
    if f.injection == "scale":
        unit = layout.INPUT_UNITS[layout.INPUT_NAMES.index(f.input)]
        out["severity"] = Setting(
            "severity", unit, "float", lo, hi, f"{f.input} at the onset", required=True, lo_open=True
        )
        out["rate_per_s"] = Setting(
            "rate_per_s",
            "1/s",
            "float",
            0.0,
            10.0,
            f"severity growth after the onset (0 = a step fault); clipped at {num_text(hi)}",
            default=0.0,
        )
    elif f.injection == "switch":
        meaning = next(s.meaning for s in catalog.INPUTS if s.name == f.input)
        out["switch"] = Setting(
            "switch", "1", "int", 1, int(hi), f"{f.input} from the onset ({meaning})", required=True
        )
    for key, pname in f.settings:
        out[key] = _param_setting(key, schema[pname], base)
    return out


def _param_setting(key: str, spec, base) -> Setting:
    lo, hi = (None, None) if spec.type == "bool" else (spec.min, spec.max)
    return Setting(
        key,
        spec.unit,
        spec.type,
        lo,
        hi,
        f"sets {spec.name}: {spec.meaning}",
        param=spec.name,
        base=None if base is None else base[spec.name],
    )


def input_settings(name: str) -> dict[str, Setting]:
    lo, hi = layout.INPUT_RANGES[name]
    unit = dict(zip(layout.INPUT_NAMES, layout.INPUT_UNITS))[name]
    return {
        "scale": Setting(
            "scale", "1", "float", -100.0, 100.0, f"multiplies the scenario's {name}", default=1.0
        ),
        "offset": Setting(
            "offset",
            unit,
            "float",
            -(hi - lo),
            hi - lo,
            f"added to the scenario's {name} (after the scale)",
            default=0.0,
        ),
    }


# --- the validated spec --------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioRef:
    """A scenario of the campaign: the name used in run labels, as written, and the scenario."""

    name: str
    ref: str
    scenario: Any  # ironbird.scenarios.Scenario
    duration_s: float  # simulated duration (the campaign's duration_s or the scenario's)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign specification (see the module docstring)."""

    source: str
    name: str
    seed: int
    output_dir: Path
    scenarios: tuple[ScenarioRef, ...]
    runs_per_case: int
    batch_size: int
    params: Any  # the base ParameterSet
    params_ref: str | None
    signals: tuple[str, ...]
    rate_hz: float
    anti_alias_order: int
    fault_types: tuple[str, ...]
    faults: dict  # code -> {key: Value}
    fault_settings: dict  # code -> {key: Setting}
    dispersion: dict  # parameter name -> Value
    inputs: dict  # input name -> {"scale": Value, "offset": Value}
    text: str = field(repr=False, default="")
    duration_s: float | None = None

    def canonical(self) -> dict:
        """Everything that determines the dataset, as plain JSON-ready data (sorted keys where
        order does not matter).  The output folder is not part of it."""
        return {
            "format": FORMAT,
            "name": self.name,
            "seed": self.seed,
            "level": LEVEL,
            "scenarios": [
                {
                    "name": s.name,
                    "ref": s.ref,
                    "duration_s": s.duration_s,
                    "scenario": _without_source(s.scenario.to_dict()),
                }
                for s in self.scenarios
            ],
            "runs_per_case": self.runs_per_case,
            "batch_size": self.batch_size,
            "base_params": self.params.values,
            "record": {
                "signals": list(self.signals),
                "rate_hz": self.rate_hz,
                "anti_alias_order": self.anti_alias_order,
            },
            "faults": {
                "types": list(self.fault_types),
                **{
                    code: {k: v.canonical() for k, v in sorted(self.faults[code].items())}
                    for code in self.fault_types
                    if code != HEALTHY
                },
            },
            "dispersion": {k: v.canonical() for k, v in sorted(self.dispersion.items())},
            "inputs": {
                name: {k: v.canonical() for k, v in sorted(mods.items())}
                for name, mods in sorted(self.inputs.items())
            },
        }

    @property
    def digest(self) -> str:
        """sha256 of :meth:`canonical`: two specs with the same digest plan the same dataset."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def scenario(self, name: str) -> ScenarioRef:
        return next(s for s in self.scenarios if s.name == name)


def _without_source(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "source"}


# --- parsing -------------------------------------------------------------------------------------
def _read(ctx: Ctx, key: str, raw, field: Field):
    """``raw`` checked against ``field`` (key ``key``), or None after recording an error."""
    value = field.read(ctx, key, raw)
    return None if value is BAD else value


def _resolve(base_dir: Path, ref: str) -> Path:
    p = Path(os.path.expanduser(ref))
    return p if p.is_absolute() else base_dir / p


def _load_scenarios(ctx: Ctx, raw, base_dir: Path) -> list[tuple[str, str, Any]]:
    from ironbird.scenarios import builtin_names, load_scenario

    if not isinstance(raw, list) or not raw or not all(isinstance(x, str) and x.strip() for x in raw):
        ctx.err(
            "campaign.scenarios",
            "must be a non-empty array of built-in scenario names or .toml paths",
            value=raw,
            allowed=", ".join(builtin_names()) + " or a path",
        )
        return []
    out = []
    names = builtin_names()
    for i, ref in enumerate(raw):
        bare = ref[len("builtin:") :] if ref.startswith("builtin:") else ref
        if bare in names or ref.startswith("builtin:"):
            target = ref
        else:
            path = _resolve(base_dir, ref)
            looks_like_path = path.exists() or ref.endswith(".toml") or "/" in ref or os.sep in ref
            target = path if looks_like_path else ref  # else load_scenario suggests a built-in
        try:
            sc = load_scenario(target)
        except InputErrors as e:
            ctx.absorb(e)
            continue
        except InputError as e:
            if e.source == "scenario":  # a bad name, not a bad file: say where it is
                ctx.err(
                    f"campaign.scenarios[{i}]",
                    e.problem,
                    value=ref,
                    allowed=e.allowed,
                    suggestion=e.suggestion,
                )
            else:
                ctx.errors.append(e)
            continue
        driven = [n for n in sc.signals if n in FAULT_INPUTS.values()]
        if driven:
            ctx.err(
                f"campaign.scenarios[{i}]",
                f"scenario {sc.name!r} drives the fault input(s) "
                f"{', '.join(driven)}; a campaign injects the faults itself (use a healthy "
                "scenario)",
                value=ref,
            )
            continue
        if any(sc.name == n for n, _, _ in out):
            ctx.err(f"campaign.scenarios[{i}]", f"scenario {sc.name!r} is listed twice", value=ref)
            continue
        out.append((sc.name, ref, sc))
    return out


def _base_params(ctx: Ctx, raw, base_dir: Path):
    from ironbird.params import load_params

    if raw is None:
        return load_params(), None
    ref = _read(ctx, "campaign.params", raw, CAMPAIGN_FIELDS["params"])
    if ref is None:
        return None, None
    try:
        return load_params(_resolve(base_dir, ref)), ref
    except (InputError, InputErrors) as e:
        ctx.absorb(e)
    return None, ref


def _parameter_setting(ctx: Ctx, key: str, name: str, schema, base, raw=None) -> Setting | None:
    from ironbird.params.checks import suggest

    spec = schema.get(name)
    if spec is None:
        group, dot, k = name.partition(".")
        hint = suggest(group, k, schema) if dot else suggest("", name, schema)
        if hint is not None and "." not in hint:
            hint = f"{group}.{hint}"
        hs = schema.get(hint) if hint else None
        ctx.err(
            key,
            "unknown parameter" + (f" (range shown is that of {hint})" if hs else ""),
            value=None if isinstance(raw, dict) else raw,
            unit=hs.unit if hs else None,
            allowed=hs.allowed() if hs else None,
            suggestion=hint,
        )
        return None
    return _param_setting(name, spec, base)


def _read_dispersion(ctx: Ctx, table, schema, base) -> dict:
    """``[dispersion]``: quoted ``"group.key" = value`` or ``[dispersion.group] key = value``."""
    if not isinstance(table, dict):
        ctx.err("dispersion", "must be a table of parameters", value=table)
        return {}
    flat: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict) and "kind" not in v:  # a parameter group
            for kk, vv in v.items():
                flat[f"{k}.{kk}"] = vv
        else:
            flat[k] = v
    out = {}
    for name, raw in flat.items():
        key = f"dispersion.{name}"
        s = _parameter_setting(ctx, key, name, schema, base, raw)
        if s is None:
            continue
        if name == "controller.step_rate_hz":
            ctx.err(
                key,
                "the step rate is fixed in a campaign (the frames hold their inputs for "
                "a whole number of steps and the record rate divides it)",
                value=raw,
            )
            continue
        v = read_value(ctx, key, raw, s)
        if v is not None:
            out[name] = v
    return out


def _read_faults(ctx: Ctx, table, duration_s, schema, base):
    if not isinstance(table, dict):
        ctx.err("faults", "must be a table with 'types' and one table per fault", value=table)
        return (), {}, {}
    types_raw = table.get("types")
    types: list[str] = []
    if types_raw is None:
        ctx.err("faults.types", "missing: the classes of the campaign", allowed=", ".join(FAULT_TYPES))
    elif not isinstance(types_raw, list) or not types_raw:
        ctx.err(
            "faults.types",
            "must be a non-empty array of fault types",
            value=types_raw,
            allowed=", ".join(FAULT_TYPES),
        )
    else:
        for i, t in enumerate(types_raw):
            if t not in FAULT_TYPES:
                ctx.err(
                    f"faults.types[{i}]",
                    "unknown fault type",
                    value=t,
                    allowed=", ".join(FAULT_TYPES),
                    suggestion=close_match(str(t).upper(), FAULT_TYPES) or close_match(str(t), FAULT_TYPES),
                )
            elif t in types:
                ctx.err(f"faults.types[{i}]", "fault type listed twice", value=t)
            else:
                types.append(t)
    faults, settings = {}, {}
    for k in table:
        if k == "types":
            continue
        if k not in FAULT_TYPES:
            ctx.err(
                f"faults.{k}",
                "unknown fault table",
                allowed=", ".join(FAULT_TYPES[1:]),
                suggestion=close_match(str(k).upper(), FAULT_TYPES) or close_match(k, FAULT_TYPES),
            )
        elif k == HEALTHY:
            ctx.err(f"faults.{k}", "healthy runs take no settings (list 'healthy' in faults.types)")
        elif not (isinstance(types_raw, list) and k in types_raw):
            ctx.err(
                f"faults.{k}",
                "table of a fault type that faults.types does not list",
                value=k,
                allowed=", ".join(types) or "(none listed)",
            )
    for code in types:
        if code == HEALTHY:
            continue
        sub = table.get(code)
        key = f"faults.{code}"
        sets = _fault_settings(code, duration_s, schema, base)
        settings[code] = sets
        if not isinstance(sub, dict):
            ctx.err(
                key,
                f"missing table [faults.{code}] (required: "
                f"{', '.join(k for k, s in sets.items() if s.required)})"
                if sub is None
                else "must be a table",
                value=sub,
                allowed=", ".join(sets),
            )
            continue
        ctx.unknown_keys(key, sub, tuple(sets))
        values = {}
        for name, s in sets.items():
            if name in sub:
                v = read_value(ctx, f"{key}.{name}", sub[name], s)
                if v is not None:
                    values[name] = v
            elif s.required:
                ctx.err(f"{key}.{name}", "missing required setting", unit=s.unit, allowed=s.allowed())
            elif s.default is not None:
                values[name] = Fixed(s.default)
        faults[code] = values
    return tuple(types), faults, settings


def _read_inputs(ctx: Ctx, table) -> dict:
    if not isinstance(table, dict):
        ctx.err("inputs", "must be a table of [inputs.<name>] tables", value=table)
        return {}
    out = {}
    for name, mods in table.items():
        key = f"inputs.{name}"
        if name not in MODIFIABLE_INPUTS:
            reason = (
                "a fault input: the campaign sets it from [faults]"
                if name in FAULT_INPUTS.values()
                else "not an input a campaign can scale"
                if name in layout.INPUT_NAMES
                else "unknown input"
            )
            ctx.err(
                key,
                reason,
                allowed=", ".join(MODIFIABLE_INPUTS),
                suggestion=close_match(name, MODIFIABLE_INPUTS),
            )
            continue
        if not isinstance(mods, dict):
            ctx.err(
                key,
                "must be a table with scale and/or offset",
                value=mods,
                allowed=", ".join(INPUT_MODIFIER_KEYS),
            )
            continue
        ctx.unknown_keys(key, mods, INPUT_MODIFIER_KEYS)
        sets = input_settings(name)
        vals = {}
        for k, s in sets.items():
            if k in mods:
                v = read_value(ctx, f"{key}.{k}", mods[k], s)
                if v is not None:
                    vals[k] = v
        if vals:
            out[name] = vals
    return out


def _read_record(ctx: Ctx, table, step_rate_hz: float):
    RECORDABLE = tuple(s.name for s in catalog.OUTPUTS if s.recordable)  # no kernel import

    if not isinstance(table, dict):
        ctx.err(
            "record",
            "missing [record] table" if table is None else "must be a table",
            allowed=", ".join(RECORD_KEYS),
        )
        return (), None, 4
    ctx.unknown_keys("record", table, RECORD_KEYS)
    sigs = table.get("signals")
    signals: list[str] = []
    if sigs is None:
        ctx.err("record.signals", "missing: the signals to record", allowed=", ".join(RECORDABLE))
    elif not isinstance(sigs, list) or not sigs:
        ctx.err(
            "record.signals",
            "must be a non-empty array of signal names",
            value=sigs,
            allowed=", ".join(RECORDABLE),
        )
    else:
        for i, s in enumerate(sigs):
            if s not in RECORDABLE:
                ctx.err(
                    f"record.signals[{i}]",
                    "unknown signal",
                    value=s,
                    allowed=", ".join(RECORDABLE),
                    suggestion=close_match(str(s), RECORDABLE),
                )
            elif s in signals:
                ctx.err(f"record.signals[{i}]", "signal listed twice", value=s)
            else:
                signals.append(s)
    rate = table.get("rate_hz")
    allowed = f"{step_rate_hz:g}/k for a whole k >= 1 (e.g. 4000, 2000, 1000, 500)"
    if rate is None:
        ctx.err("record.rate_hz", "missing: the record rate", unit="Hz", allowed=allowed)
    elif finite_float(rate) is None or rate <= 0:
        ctx.err("record.rate_hz", "must be a positive number", value=rate, unit="Hz", allowed=allowed)
        rate = None
    else:
        n = step_rate_hz / rate
        if n < 1.0 - 1e-12 or abs(n - round(n)) > 1e-9:
            ctx.err(
                "record.rate_hz",
                f"must divide the step rate {step_rate_hz:g} Hz",
                value=rate,
                unit="Hz",
                allowed=allowed,
            )
            rate = None
        else:
            rate = float(rate)
    order = table.get("anti_alias_order", 4)
    order = _read(ctx, "record.anti_alias_order", order, RECORD_FIELDS["anti_alias_order"])
    return tuple(signals), rate, 4 if order is None else order


def parse_spec(
    doc: dict,
    source: str,
    base_dir: Path,
    default_name: str = "campaign",
    text: str = "",
    output_dir: str | os.PathLike | None = None,
) -> CampaignSpec:
    """Validate a parsed spec document; raise InputError(s) with every problem found.

    Scenario and parameter paths are relative to ``base_dir`` (the spec file's folder); the
    output folder is relative to the current directory (``output_dir`` overrides the spec's).
    """
    from ironbird.params.schema import load_schema

    ctx = Ctx(source)
    ctx.unknown_keys("", doc, TOP_LEVEL_KEYS, what="top-level table")
    camp = doc.get("campaign")
    if not isinstance(camp, dict):
        ctx.err(
            "campaign",
            "missing [campaign] table" if camp is None else "must be a table",
            allowed=", ".join(CAMPAIGN_KEYS),
        )
        camp = {}
    ctx.unknown_keys("campaign", camp, CAMPAIGN_KEYS)
    name = camp.get("name", default_name)
    name = _read(ctx, "campaign.name", name, CAMPAIGN_FIELDS["name"]) or default_name
    seed = camp.get("seed")
    if seed is None:
        ctx.err(
            "campaign.seed",
            "missing: the campaign seed (same seed -> same dataset)",
            allowed=f"integer in [0, {MAX_SEED}]",
        )
    else:
        seed = _read(ctx, "campaign.seed", seed, CAMPAIGN_FIELDS["seed"])
    out = output_dir if output_dir is not None else camp.get("output_dir")
    if out is None:
        ctx.err(
            "campaign.output_dir",
            "missing: the folder the dataset is written to",
            allowed="a path (relative to the current directory)",
        )
    elif output_dir is None:
        out = _read(ctx, "campaign.output_dir", out, CAMPAIGN_FIELDS["output_dir"])
    runs_per_case = _read(
        ctx, "campaign.runs_per_case", camp.get("runs_per_case", 1), CAMPAIGN_FIELDS["runs_per_case"]
    )
    batch_size = _read(
        ctx, "campaign.batch_size", camp.get("batch_size", DEFAULT_BATCH), CAMPAIGN_FIELDS["batch_size"]
    )
    params, params_ref = _base_params(ctx, camp.get("params"), base_dir)
    scen = _load_scenarios(ctx, camp.get("scenarios"), base_dir) if "scenarios" in camp else []
    if "scenarios" not in camp:
        ctx.err(
            "campaign.scenarios",
            "missing: the scenarios to run",
            allowed="built-in names (ironbird scenarios) or .toml paths",
        )
    duration = camp.get("duration_s")
    shortest = min((sc.duration_s for _, _, sc in scen), default=None)
    if duration is not None:
        hi = shortest if shortest is not None else 86400.0
        if finite_float(duration) is None or not 0 < duration <= hi:
            who = (
                f" (the shortest scenario, {min(scen, key=lambda x: x[2].duration_s)[0]})"
                if shortest is not None
                else ""
            )
            ctx.err(
                "campaign.duration_s",
                "must be positive and at most the duration of every scenario" + who,
                value=duration,
                unit="s",
                allowed=f"(0, {num_text(hi)}]",
            )
            duration = None
        else:
            duration = float(duration)
    for _, ref, sc in scen:
        if params is not None:
            try:
                sc.check_initial(params)
            except InputError as e:
                ctx.err(
                    "campaign.scenarios",
                    f"scenario {ref!r}: {e.key}: {e.problem}",
                    value=e.value,
                    unit=e.unit,
                    allowed=e.allowed,
                )
    refs = tuple(
        ScenarioRef(n, r, sc, duration if duration is not None else sc.duration_s) for n, r, sc in scen
    )
    sim_min = min((s.duration_s for s in refs), default=None)
    schema = load_schema()
    step_rate = params["controller.step_rate_hz"] if params is not None else 12000.0
    signals, rate, order = _read_record(ctx, doc.get("record"), step_rate)
    if "faults" not in doc:
        ctx.err("faults", "missing [faults] table with types = [...]", allowed=", ".join(FAULT_TYPES))
        types, faults, settings = (), {}, {}
    else:
        types, faults, settings = _read_faults(ctx, doc["faults"], sim_min, schema, params)
    dispersion = _read_dispersion(ctx, doc.get("dispersion", {}), schema, params)
    for code, vals in faults.items():
        for k, s in settings[code].items():
            if s.param is not None and k in vals and s.param in dispersion:
                ctx.err(
                    f"faults.{code}.{k}",
                    f"sets {s.param}, which [dispersion] also sets; give it in one place",
                    value=s.param,
                )
    inputs = _read_inputs(ctx, doc.get("inputs", {}))
    if not ctx.errors:
        n = count_runs_of(refs, types, faults, dispersion, inputs, runs_per_case)
        if n > MAX_RUNS:
            ctx.err(
                "campaign.runs_per_case",
                f"the grid expands to {n} runs",
                value=runs_per_case,
                allowed=f"at most {MAX_RUNS} runs in all",
            )
    ctx.raise_if_any()
    return CampaignSpec(
        source=source,
        name=name,
        seed=seed,
        output_dir=Path(out).expanduser().absolute(),
        scenarios=refs,
        runs_per_case=runs_per_case,
        batch_size=batch_size,
        params=params,
        params_ref=params_ref,
        signals=signals,
        rate_hz=rate,
        anti_alias_order=order,
        fault_types=types,
        faults=faults,
        fault_settings=settings,
        dispersion=dispersion,
        inputs=inputs,
        text=text,
        duration_s=duration,
    )


def _value_schema(s: Setting) -> dict:
    """A spec value of setting ``s``: a number (fixed), an array (grid) or a distribution table."""
    scalar = s.json_schema()
    return {
        "anyOf": [
            scalar,
            {"type": "array", "minItems": 1, "items": scalar},
            {"$ref": "#/$defs/distribution"},
        ],
        "description": scalar.get("description", ""),
    }


def _distribution_schema() -> dict:
    """A distribution table of any kind (the ranges are checked by the loader)."""
    number = {"type": "number"}
    bounds = {"type": "array", "items": number, "minItems": 2, "maxItems": 2}
    fields = {
        "low": number,
        "high": number,
        "mean": number,
        "std": number,
        "median": number,
        "sigma": number,
        "values": {"type": "array", "minItems": 1},
        "weights": {"type": "array", "items": {"type": "number", "minimum": 0}},
        "truncate": bounds,
        "clip": bounds,
    }
    required = {"uniform": ["low", "high"], "normal": ["std"], "lognormal": ["sigma"], "choice": ["values"]}
    common = {"relative": {"type": "boolean"}, "reason": {"type": "string", "pattern": r"\S"}}
    return {
        "oneOf": [
            {
                "type": "object",
                "additionalProperties": False,
                "required": ["kind", *required[k]],
                "properties": {"kind": {"const": k}, **common, **{f: fields[f] for f in names}},
            }
            for k, names in DIST_FIELDS.items()
        ]
    }


def json_schema() -> dict:
    """JSON Schema (draft 2020-12 body) of a campaign spec file.  The loader checks more: the
    scenarios and parameter file it names, onsets inside the scenario durations, record signals
    and rate, distributions inside the allowed ranges."""
    from ironbird.params.schema import load_schema

    schema = load_schema()
    faults = {
        code: table_schema(
            {
                k: Field(k, "value", schema=_value_schema(st), default=st.default)
                for k, st in _fault_settings(code, None, schema, None).items()
            }
        )
        for code in FAULT_TYPES
        if code != HEALTHY
    }
    faults["types"] = {"type": "array", "minItems": 1, "items": {"enum": list(FAULT_TYPES)}}
    params = {name: _value_schema(_param_setting(name, spec, None)) for name, spec in schema.items()}
    groups: dict[str, dict] = {}
    for name, spec in schema.items():
        groups.setdefault(spec.group, {})[spec.key] = params[name]
    dispersion = {
        **params,
        **{
            g: {"type": "object", "properties": keys, "additionalProperties": False}
            for g, keys in groups.items()
        },
    }
    inputs = {
        name: table_schema(
            {
                k: Field(k, "value", schema=_value_schema(st), default=None)
                for k, st in input_settings(name).items()
            }
        )
        for name in MODIFIABLE_INPUTS
    }
    return {
        "$defs": {"distribution": _distribution_schema()},
        "type": "object",
        "additionalProperties": False,
        "required": ["campaign", "record", "faults"],
        "description": "ironbird campaign spec: scenarios x fault classes x dispersions -> dataset",
        "properties": {
            "campaign": table_schema(CAMPAIGN_FIELDS),
            "record": table_schema(RECORD_FIELDS),
            "faults": {
                "type": "object",
                "properties": faults,
                "required": ["types"],
                "additionalProperties": False,
            },
            "dispersion": {"type": "object", "properties": dispersion, "additionalProperties": False},
            "inputs": {"type": "object", "properties": inputs, "additionalProperties": False},
        },
    }


def count_runs_of(scenarios, types, faults, dispersion, inputs, runs_per_case) -> int:
    """Number of runs the grid expands to."""
    common = 1
    for v in list(dispersion.values()) + [v for m in inputs.values() for v in m.values()]:
        if isinstance(v, Grid):
            common *= len(v.values)
    per_type = 0
    for code in types:
        n = 1
        for v in faults.get(code, {}).values():
            if isinstance(v, Grid):
                n *= len(v.values)
        per_type += n
    return len(scenarios) * per_type * common * runs_per_case


def load_spec(path: str | os.PathLike, output_dir: str | os.PathLike | None = None) -> CampaignSpec:
    """Read and validate a campaign spec file (see the module docstring); ``output_dir``
    overrides ``campaign.output_dir``.  Raises InputError / InputErrors."""
    path = Path(path).expanduser()
    doc = tomlfile.read_toml(path, "campaign spec")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = ""
    return parse_spec(
        doc, str(path), path.resolve().parent, default_name=path.stem, text=text, output_dir=output_dir
    )
