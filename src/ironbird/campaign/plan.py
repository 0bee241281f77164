"""Expanding a campaign spec into its deterministic list of runs.

Order: for each scenario (as listed), each fault type (as listed), each combination of the grid
axes (the fault's own keys, then ``[dispersion]`` and ``[inputs]``, each in sorted key order, the
last axis varying fastest), ``runs_per_case`` repeats.  Run ``i`` (0-based) has the id
``f"{i:06d}"`` and the seed ``[campaign.seed, i]``; each sampled key draws from its own stream
``numpy.random.SeedSequence([seed, i, crc32(key)])``, so adding a dispersion does not change the
samples of the other keys.  Same spec, same seed -> same plan, on any machine.

Sampled fault settings are checked here (a run with an out-of-range sample is planned with its
``invalid`` reason and recorded as failed); sampled parameters are checked when the run's
parameter set is built (:func:`run_params`), with the parameter file's rules and messages.
"""

from __future__ import annotations

import itertools
import math
import zlib
from dataclasses import asdict, dataclass

import numpy as np

from ironbird.campaign.spec import HEALTHY, CampaignSpec, input_settings
from ironbird.campaign.values import Dist, Fixed, Grid
from ironbird.core.catalog import FRAME_RATE_HZ
from ironbird.errors import InputError


@dataclass(frozen=True)
class Run:
    """One planned run.  Keys of ``case``/``sampled`` are spec keys ("faults.EMDMD.severity",
    "dispersion.motor.resistance_ohm", "inputs.hinge_moment_nm.scale")."""

    index: int
    run_id: str
    scenario: str
    duration_s: float
    fault: str
    repeat: int
    seed: tuple[int, int]
    case: dict  # values chosen from grid axes
    sampled: dict  # values drawn from distributions
    fault_settings: dict  # onset_s (frame grid), severity, rate_per_s, switch (as applicable)
    params: dict  # parameter -> value set for this run (fixed, grid or sampled)
    inputs: dict  # input -> {"scale": s, "offset": o}
    invalid: str | None = None  # why this run cannot run (a sampled setting out of range)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["seed"] = list(self.seed)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Run:
        d = dict(d)
        d["seed"] = tuple(d["seed"])
        return cls(**d)


def key_stream(seed: int, index: int, key: str) -> np.random.Generator:
    """The random stream of one sampled key of one run."""
    return np.random.default_rng(np.random.SeedSequence([seed, index, zlib.crc32(key.encode())]))


def frame_onset(onset_s: float) -> float:
    """``onset_s`` rounded up to the 2 ms frame grid (the time the fault input switches on)."""
    k = math.ceil(onset_s * FRAME_RATE_HZ - 1e-6)
    return k / FRAME_RATE_HZ


def _items(spec: CampaignSpec, code: str):
    """(spec key, Value, target) of everything a run of fault ``code`` sets.  Target:
    ("fault", key) | ("param", name) | ("input", name, "scale"|"offset")."""
    out = []
    if code != HEALTHY:
        sets = spec.fault_settings[code]
        for k, v in sorted(spec.faults[code].items()):
            target = ("param", sets[k].param) if sets[k].param else ("fault", k)
            out.append((f"faults.{code}.{k}", v, target))
    for name, v in sorted(spec.dispersion.items()):
        out.append((f"dispersion.{name}", v, ("param", name)))
    for name, mods in sorted(spec.inputs.items()):
        for k, v in sorted(mods.items()):
            out.append((f"inputs.{name}.{k}", v, ("input", name, k)))
    return out


def _check_setting(
    spec: CampaignSpec, run_id: str, code: str, key: str, value, duration_s: float
) -> str | None:
    s = spec.fault_settings[code][key]
    if key == "onset_s":
        if not 0.0 <= value < duration_s:
            return str(
                InputError(
                    f"{spec.source} run {run_id}",
                    f"faults.{code}.onset_s",
                    "sampled onset (rounded up to the 2 ms frame grid) is not inside the scenario",
                    value=value,
                    unit="s",
                    allowed=f"[0, {duration_s:g})",
                )
            )
        return None
    if not s.contains(value):
        return str(
            InputError(
                f"{spec.source} run {run_id}",
                f"faults.{code}.{key}",
                "sampled value out of range",
                value=value,
                unit=s.unit,
                allowed=s.allowed(),
            )
        )
    return None


def _check_input_mod(spec: CampaignSpec, run_id: str, name: str, k: str, value) -> str | None:
    s = input_settings(name)[k]
    if not s.contains(value):
        return str(
            InputError(
                f"{spec.source} run {run_id}",
                f"inputs.{name}.{k}",
                "sampled value out of range",
                value=value,
                unit=s.unit,
                allowed=s.allowed(),
            )
        )
    return None


def plan(spec: CampaignSpec) -> list[Run]:
    """Every run of the campaign, in order (see the module docstring)."""
    runs: list[Run] = []
    for sref in spec.scenarios:
        for code in spec.fault_types:
            items = _items(spec, code)
            axes = [(key, v) for key, v, _ in items if isinstance(v, Grid)]
            for combo in itertools.product(*(v.values for _, v in axes)):
                chosen = dict(zip((k for k, _ in axes), combo))
                for rep in range(spec.runs_per_case):
                    runs.append(_make_run(spec, len(runs), sref, code, rep, items, chosen))
    return runs


def _make_run(spec, index, sref, code, rep, items, chosen) -> Run:
    run_id = f"{index:06d}"
    sampled, settings, params, inputs = {}, {}, {}, {}
    invalid = None
    for key, v, target in items:
        if isinstance(v, Fixed):
            x = v.value
        elif isinstance(v, Grid):
            x = chosen[key]
        else:
            assert isinstance(v, Dist)
            x = v.sample(key_stream(spec.seed, index, key))
            sampled[key] = x
        if target[0] == "fault":
            if target[1] == "onset_s":
                x = frame_onset(x)
                if key in sampled:
                    sampled[key] = x
            settings[target[1]] = x
            if key in sampled and invalid is None:
                invalid = _check_setting(spec, run_id, code, target[1], x, sref.duration_s)
        elif target[0] == "param":
            params[target[1]] = x
        else:
            inputs.setdefault(target[1], {"scale": 1.0, "offset": 0.0})[target[2]] = x
            if key in sampled and invalid is None:
                invalid = _check_input_mod(spec, run_id, target[1], target[2], x)
    if code != HEALTHY and invalid is None and not settings["onset_s"] < sref.duration_s:
        invalid = _check_setting(spec, run_id, code, "onset_s", settings["onset_s"], sref.duration_s)
    return Run(
        index=index,
        run_id=run_id,
        scenario=sref.name,
        duration_s=sref.duration_s,
        fault=code,
        repeat=rep,
        seed=(spec.seed, index),
        case=dict(chosen),
        sampled=sampled,
        fault_settings=settings,
        params=params,
        inputs=inputs,
        invalid=invalid,
    )


def run_params(base_values: dict, run: Run, source: str):
    """The run's ParameterSet: the base values with the run's parameters, validated like a
    parameter file (InputError / InputErrors naming the parameter, value, unit and range)."""
    from ironbird.config.fields import BAD, Errors
    from ironbird.params import ParameterSet
    from ironbird.params.checks import check_consistency
    from ironbird.params.schema import load_schema

    if not run.params:
        return ParameterSet._trusted(dict(base_values), source, ())
    where = f"{source} run {run.run_id}"
    overrides = tuple(f"{k}={v!r}" for k, v in sorted(run.params.items()))
    raw = dict(base_values)
    raw.update(run.params)
    # the base values are a validated set: check the run's own values (type, range) and the
    # cross-parameter rules on the whole set, which is what validate_flat finds wrong in it (at
    # a fraction of the cost); any error: the full validation, for its complete message
    schema = load_schema()
    errors = Errors(where)
    values = dict(base_values)
    for name, value in run.params.items():
        spec = schema.get(name)
        value = BAD if spec is None else spec.read(errors, name, value)
        if value is BAD:
            return ParameterSet(raw, where, overrides)  # raises
        values[name] = value
    if check_consistency(values, schema, where):
        return ParameterSet(raw, where, overrides)  # raises
    return ParameterSet._trusted(values, where, overrides)


def count_by_fault(runs: list[Run]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in runs:
        out[r.fault] = out.get(r.fault, 0) + 1
    return out
