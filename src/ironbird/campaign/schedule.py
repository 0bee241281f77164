"""A run's frame inputs (the scenario, its input modifiers and the fault schedule) and the
ground-truth label columns of its records.

Fault schedule (frame ``k`` covers ``[k/500, (k+1)/500)`` s; the onset is on that grid):

* EMDMD, MTEL, EMSE: severity ``0`` before the onset, then ``severity + rate_per_s * (t - onset)``
  clipped to the input's range (``core.layout.INPUT_RANGES``), evaluated at each frame's start;
* EMTTS: ``tts_onset`` switches to 1 at the onset (the shorted fraction then grows by the model's
  Arrhenius law from ``faults.tts_initial_fraction``);
* MBDO: ``switch_open`` switches to the run's switch (1..6) at the onset;
* MTBCKL / REBCKL: ``backlash_fault`` switches to 1 / 2 at the onset (the gap then grows by the
  model's wear law, ``faults.backlash_wear_rate_m_per_j``).

Every other fault input is 0 for the whole run.  Labels, per record (the record at ``t_s`` was
produced by the step that starts at ``t_s``, inside frame ``floor(t_s * 500)``):

* ``label_fault_active``: that frame is at or after the onset (always False for healthy runs);
* ``label_fault``: the run's fault type while active, ``"healthy"`` otherwise;
* ``label_severity``: 0 while inactive; while active, the severity input of that frame (EMDMD,
  MTEL, EMSE), 1.0 (MBDO: the switch is open), the recorded ``tts_fraction`` (EMTTS) or the
  recorded ``backlash_m`` minus the healthy gap ``kinematics.rod_end_backlash_m`` (MTBCKL,
  REBCKL: the wear, in m; records are anti-alias filtered, negative filter ripple is cut at 0).
"""

from __future__ import annotations

import numpy as np

from ironbird.campaign.plan import FRAME_RATE_HZ, Run
from ironbird.campaign.spec import BACKLASH_VALUE, FAULT_INPUTS, HEALTHY, SCALE_FAULTS
from ironbird.core import layout
from ironbird.errors import InputError

#: signals the labels need (recorded for every run; stored only if the spec asks for them)
LABEL_SIGNALS = {"EMTTS": "tts_fraction", "MTBCKL": "backlash_m", "REBCKL": "backlash_m"}
SEVERITY_UNITS = {"EMDMD": "1", "MTEL": "1", "EMSE": "1", "EMTTS": "1", "MBDO": "1",
                  "MTBCKL": "m", "REBCKL": "m", HEALTHY: "1"}
SEVERITY_SOURCE = {
    "EMDMD": "magnet_degradation input of the frame", "MTEL": "efficiency_loss input of the frame",
    "EMSE": "eccentricity input of the frame", "MBDO": "1 while the switch is open",
    "EMTTS": "recorded tts_fraction", "MTBCKL": "recorded backlash_m minus the healthy gap",
    "REBCKL": "recorded backlash_m minus the healthy gap", HEALTHY: "always 0",
}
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
    if run.fault in SCALE_FAULTS:
        lo, hi = layout.INPUT_RANGES[FAULT_INPUTS[run.fault]]
        s = np.clip(fs["severity"] + fs.get("rate_per_s", 0.0) * (t - fs["onset_s"]), lo, hi)
    elif run.fault == "MBDO":
        s = np.full_like(t, float(fs["switch"]))
    elif run.fault == "EMTTS":
        s = np.ones_like(t)
    else:
        s = np.full_like(t, BACKLASH_VALUE[run.fault])
    return np.where(active, s, 0.0)


def frame_inputs(run: Run, scenario, source: str = "campaign") -> np.ndarray:
    """The (n_frames, N_INPUTS) input rows of the run; InputError when a scaled input leaves its
    range."""
    n = n_frames(run.duration_s)
    t = np.arange(n, dtype=np.float64) / FRAME_RATE_HZ
    u = scenario.inputs_at(t)
    for name, mods in sorted(run.inputs.items()):
        j = _COL[name]
        u[:, j] = u[:, j] * mods["scale"] + mods["offset"]
        lo, hi = layout.INPUT_RANGES[name]
        bad = np.nonzero((u[:, j] < lo) | (u[:, j] > hi))[0]
        if bad.size:
            k = int(bad[np.argmax(np.abs(u[bad, j]))])
            unit = layout.INPUT_UNITS[j]
            raise InputError(f"{source} run {run.run_id}", f"inputs.{name}",
                             f"scale {mods['scale']!r} and offset {mods['offset']!r} take the "
                             f"scenario's {name} out of range at t = {t[k]:.6g} s",
                             value=float(u[k, j]), unit=unit, allowed=f"[{lo:g}, {hi:g}]")
    for name in set(FAULT_INPUTS.values()):
        u[:, _COL[name]] = 0.0
    if run.fault != HEALTHY:
        u[:, _COL[FAULT_INPUTS[run.fault]]] = severity_at(run, t)
    return u


def labels(run: Run, t_s: np.ndarray, frames: np.ndarray, recorded: dict,
           healthy_backlash_m: float) -> dict[str, np.ndarray]:
    """``label_fault`` (str), ``label_fault_active`` (bool), ``label_severity`` (float64) of the
    records at ``t_s`` (see the module docstring)."""
    t_s = np.asarray(t_s, dtype=np.float64)
    k = np.clip(np.floor(t_s * FRAME_RATE_HZ + 1e-6).astype(np.int64), 0, frames.shape[0] - 1)
    if run.fault == HEALTHY:
        active = np.zeros(t_s.shape, dtype=bool)
        sev = np.zeros(t_s.shape)
    else:
        active = k >= onset_frame(run)
        if run.fault in SCALE_FAULTS:
            sev = frames[k, _COL[FAULT_INPUTS[run.fault]]].copy()
        elif run.fault == "MBDO":
            sev = np.ones(t_s.shape)
        elif run.fault == "EMTTS":
            sev = np.asarray(recorded["tts_fraction"], dtype=np.float64).copy()
        else:
            sev = np.maximum(np.asarray(recorded["backlash_m"], dtype=np.float64)
                             - healthy_backlash_m, 0.0)
        sev = np.where(active, sev, 0.0)
    names = np.where(active, run.fault, HEALTHY)
    return {"label_fault": names, "label_fault_active": active, "label_severity": sev}


def schedule_text(run: Run) -> str:
    """The severity schedule of the run in words (stored with its metadata)."""
    fs = run.fault_settings
    if run.fault == HEALTHY:
        return "healthy: every fault input 0"
    inp = FAULT_INPUTS[run.fault]
    if run.fault in SCALE_FAULTS:
        hi = layout.INPUT_RANGES[inp][1]
        return (f"{inp} = 0 for t < {fs['onset_s']:g} s, then min({fs['severity']:g} + "
                f"{fs.get('rate_per_s', 0.0):g}/s * (t - {fs['onset_s']:g} s), {hi:g})")
    value = fs["switch"] if run.fault == "MBDO" else 1 if run.fault == "EMTTS" \
        else int(BACKLASH_VALUE[run.fault])
    grows = {"EMTTS": "; the shorted fraction grows by the model's Arrhenius law",
             "MTBCKL": "; the gap grows by the model's wear law",
             "REBCKL": "; the gap grows by the model's wear law"}.get(run.fault, "")
    return f"{inp} = 0 for t < {fs['onset_s']:g} s, then {value}{grows}"
