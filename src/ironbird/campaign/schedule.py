"""A run's frame inputs (the scenario, its input modifiers and the fault schedule) and the
ground-truth label columns of its records.

Fault schedule (frame ``k`` covers ``[k/500, (k+1)/500)`` s; the onset is on that grid), by the
fault's ``injection`` in ``core.catalog.FAULTS``:

* ``scale`` (EMDMD, MTEL, EMSE): severity ``0`` before the onset, then ``severity + rate_per_s *
  (t - onset)`` clipped to the input's range (``core.layout.INPUT_RANGES``), evaluated at each
  frame's start;
* ``switch`` (MBDO): the input (``switch_open``) switches to the run's ``switch`` (1..6) at the onset;
* ``step``: the input switches to the fault's ``on_value`` at the onset -- EMTTS: ``tts_onset`` 1
  (the shorted fraction then grows by the model's Arrhenius law from
  ``faults.tts_initial_fraction``); MTBCKL / REBCKL: ``backlash_fault`` 1 / 2 (the gap then grows
  by the model's wear law, ``faults.backlash_wear_rate_m_per_j``).

Every other fault input is 0 for the whole run.  Labels, per record (the record at ``t_s`` was
produced by the step that starts at ``t_s``, inside frame ``floor(t_s * 500)``):

* ``label_fault_active``: that frame is at or after the onset (always False for healthy runs);
* ``label_fault``: the run's fault type while active, ``"healthy"`` otherwise;
* ``label_severity``: 0 while inactive; while active, the recorded ``label`` output of the fault
  minus its ``label_baseline`` parameter (EMTTS: ``tts_fraction``; MTBCKL, REBCKL: ``backlash_m``
  minus the healthy gap ``kinematics.rod_end_backlash_m``, the wear in m; these truths are
  sampled, not anti-alias filtered: ``sim.batch.TRUTHS``), else the severity input of that frame
  (``scale``) or 1.0 (MBDO: the switch is open).
"""

from __future__ import annotations

import numpy as np

from ironbird.campaign.plan import Run
from ironbird.campaign.spec import FAULTS, HEALTHY
from ironbird.core import layout
from ironbird.core.catalog import FRAME_RATE_HZ
from ironbird.errors import InputError

#: signals the labels need (recorded for every run; stored only if the spec asks for them)
LABEL_SIGNALS = {code: f.label for code, f in FAULTS.items() if f.label is not None}
SEVERITY_UNITS = {HEALTHY: "1", **{code: f.severity_unit for code, f in FAULTS.items()}}


def _severity_source(f) -> str:
    if f.label is not None:
        return f"recorded {f.label}" + (f" minus {f.label_baseline}" if f.label_baseline else "")
    if f.injection == "scale":
        return f"{f.input} input of the frame"
    return "1 while active"


SEVERITY_SOURCE = {HEALTHY: "always 0", **{code: _severity_source(f) for code, f in FAULTS.items()}}
_COL = {name: i for i, name in enumerate(layout.INPUT_NAMES)}


def n_frames(duration_s: float) -> int:
    return max(1, int(round(duration_s * FRAME_RATE_HZ)))


def onset_frame(run: Run) -> int:
    return int(round(run.fault_settings["onset_s"] * FRAME_RATE_HZ))


def severity_at(run: Run, t: np.ndarray) -> np.ndarray:
    """The value of the run's fault input at times ``t`` (frame starts), 0 before the onset."""
    t = np.asarray(t, dtype=np.float64)
    if run.fault == HEALTHY:
        return np.zeros_like(t)
    fs = run.fault_settings
    k = np.floor(t * FRAME_RATE_HZ + 1e-6)
    active = k >= onset_frame(run)
    f = FAULTS[run.fault]
    if f.injection == "scale":
        lo, hi = layout.INPUT_RANGES[f.input]
        s = np.clip(fs["severity"] + fs.get("rate_per_s", 0.0) * (t - fs["onset_s"]), lo, hi)
    elif f.injection == "switch":
        s = np.full_like(t, float(fs["switch"]))
    else:
        s = np.full_like(t, f.on_value)
    return np.where(active, s, 0.0)


_INPUTS: dict = {}  # (id(scenario), n_frames) -> (scenario, its input rows): this process's
_INPUTS_MAX = 8


def _scenario_inputs(scenario, t: np.ndarray) -> np.ndarray:
    """``scenario.inputs_at(t)`` (a fresh copy), evaluated once per process for each scenario
    and number of frames: every run of a scenario starts from the same rows."""
    key = (id(scenario), t.size)
    hit = _INPUTS.get(key)
    if hit is None or hit[0] is not scenario:
        if len(_INPUTS) >= _INPUTS_MAX:
            _INPUTS.pop(next(iter(_INPUTS)))
        hit = _INPUTS[key] = (scenario, scenario.inputs_at(t))
    return hit[1].copy()


def frame_inputs(run: Run, scenario, source: str = "campaign") -> np.ndarray:
    """The (n_frames, N_INPUTS) input rows of the run; InputError when a scaled input leaves its
    range."""
    n = n_frames(run.duration_s)
    t = np.arange(n, dtype=np.float64) / FRAME_RATE_HZ
    u = _scenario_inputs(scenario, t)
    for name, mods in sorted(run.inputs.items()):
        j = _COL[name]
        u[:, j] = u[:, j] * mods["scale"] + mods["offset"]
        lo, hi = layout.INPUT_RANGES[name]
        bad = np.nonzero((u[:, j] < lo) | (u[:, j] > hi))[0]
        if bad.size:
            k = int(bad[np.argmax(np.abs(u[bad, j]))])
            unit = layout.INPUT_UNITS[j]
            raise InputError(
                f"{source} run {run.run_id}",
                f"inputs.{name}",
                f"scale {mods['scale']!r} and offset {mods['offset']!r} take the "
                f"scenario's {name} out of range at t = {t[k]:.6g} s",
                value=float(u[k, j]),
                unit=unit,
                allowed=f"[{lo:g}, {hi:g}]",
            )
    for f in FAULTS.values():
        u[:, _COL[f.input]] = 0.0
    if run.fault != HEALTHY:
        u[:, _COL[FAULTS[run.fault].input]] = severity_at(run, t)
    return u


def labels(
    run: Run, t_s: np.ndarray, frames: np.ndarray, recorded: dict, params, categorical: bool = False
) -> dict:
    """``label_fault`` (str), ``label_fault_active`` (bool), ``label_severity`` (float64) of the
    records at ``t_s`` (see the module docstring); ``params``: the run's parameter set (the
    healthy value a label is measured from).  ``categorical``: ``label_fault`` as ``(int32
    codes, categories)`` instead of one string per record (what ``dataset.encode_run`` writes)."""
    t_s = np.asarray(t_s, dtype=np.float64)
    k = np.clip(np.floor(t_s * FRAME_RATE_HZ + 1e-6).astype(np.int64), 0, frames.shape[0] - 1)
    if run.fault == HEALTHY:
        active = np.zeros(t_s.shape, dtype=bool)
        sev = np.zeros(t_s.shape)
    else:
        active = k >= onset_frame(run)
        f = FAULTS[run.fault]
        if f.label is not None:
            sev = np.asarray(recorded[f.label], dtype=np.float64).copy()
            if f.label_baseline is not None:
                sev = np.maximum(sev - params[f.label_baseline], 0.0)
        elif f.injection == "scale":
            sev = frames[k, _COL[f.input]].copy()
        else:
            sev = np.ones(t_s.shape)
        sev = np.where(active, sev, 0.0)
    if categorical:  # (codes, categories in the order of first appearance), as a dictionary
        # column is written: active is False up to the onset and True from it
        if not active.any():
            names = (np.zeros(active.size, np.int32), [HEALTHY])
        elif active[0]:
            names = (np.zeros(active.size, np.int32), [run.fault])
        else:
            names = (active.astype(np.int32), [HEALTHY, run.fault])
    else:
        names = np.where(active, run.fault, HEALTHY)
    return {"label_fault": names, "label_fault_active": active, "label_severity": sev}


def schedule_text(run: Run) -> str:
    """The severity schedule of the run in words (stored with its metadata)."""
    fs = run.fault_settings
    if run.fault == HEALTHY:
        return "healthy: every fault input 0"
    f = FAULTS[run.fault]
    inp = f.input
    if f.injection == "scale":
        hi = layout.INPUT_RANGES[inp][1]
        return (
            f"{inp} = 0 for t < {fs['onset_s']:g} s, then min({fs['severity']:g} + "
            f"{fs.get('rate_per_s', 0.0):g}/s * (t - {fs['onset_s']:g} s), {hi:g})"
        )
    value = fs["switch"] if f.injection == "switch" else f"{f.on_value:g}"
    grows = f"; {f.label} then grows by the model" if f.label is not None else ""
    return f"{inp} = 0 for t < {fs['onset_s']:g} s, then {value}{grows}"
