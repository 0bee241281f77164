"""Frequency response and dynamic stiffness of the actuator by stepped sines (``ironbird
frequency-response``), checked three ways: real-time model, high-fidelity model, linear model.

* **Command to position** (test ``command``): the rod position command is x0 + A sin(2 pi f t) in
  position mode; the rod position x_r and the surface angle beta respond.  For each frequency f
  and amplitude A: the complex ratio of the fundamentals (least-squares fit of offset, drift,
  cos and sin over a whole number of periods after a settling time), the coherence over the
  periods, the share of the response's power in the fundamental (1 = linear), whether the
  position loop's rate demand or the current limit saturated.  The surface angle is given as
  l_a beta / x_cmd (l_a the lever arm at the operating point, so that both are 0 dB at low
  frequency) and in rad/m.  Figures: -3 dB bandwidth, the -90 degree frequency, the phase lag at
  1, 2 and 5 Hz, and the smallest amplitude at which the rate or the current saturates.
* **Dynamic stiffness** (test ``stiffness``): the loading actuator's hinge moment is
  M0 + M sin(2 pi f t); the stiffness is -M_applied / beta [N*m/rad] (positive: the surface
  yields against the moment), and the same at the rod end, -M_applied / (l_a^2 beta) [N/m], and
  at the screw, -(M_applied / l_a) / x_r [N/m].  Conditions: ``closed`` (the position loop holds
  x0), ``brake`` (brake engaged, drive inhibited), ``unpowered`` (current mode at 0 A: no torque,
  the rotor back-driven).  The unpowered actuator has no static stiffness: its moment starts as a
  cosine, so that the free rotor does not drift.
* **Three ways**: the real-time model at any level, the high-fidelity model (a few frequencies,
  it is slow) and the linear model of ``analysis.linearise`` (python-control), with the
  position loop's Nyquist plot and margins.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ironbird.core import layout as L
from ironbird.errors import InputError

log = logging.getLogger("ironbird.analysis")

TESTS = ("command", "stiffness")
CONDITIONS = ("closed", "brake", "unpowered")
MODELS = ("rt", "hifi")
#: the phase lag is reported at these frequencies (always in the default grid)
LAG_FREQUENCIES_HZ = (1.0, 2.0, 5.0)
DEFAULT_RANGE_HZ = (0.1, 100.0)
DEFAULT_POINTS_PER_DECADE = 4
DEFAULT_AMPLITUDES_M = (1e-4, 1e-3, 4e-3)
DEFAULT_MOMENTS_NM = (20.0, 100.0, 400.0)
#: frequencies allowed: at least 1 mHz; the command at most the FCC setpoint's Nyquist frequency
MIN_FREQUENCY_HZ = 1e-3
MAX_STIFFNESS_FREQUENCY_HZ = 1000.0
#: agreement asked of the three models at small amplitude, below AGREE_BELOW_HZ
AGREE_BELOW_HZ = 20.0
TOL_MAG_DB = 1.0
TOL_PHASE_DEG = 5.0
RECORD_RATE_HZ = 1000.0  # the raw record written by --out
_RECORDED = (
    "rod_position_m",
    "rod_position_measured_m",
    "position_setpoint_m",
    "surface_angle_rad",
    "hinge_moment_applied_nm",
    "i_q_a",
    "rotor_speed_rad_s",
    "rod_force_n",
)
_STATUS_ISAT = 2  # core.catalog.STATUS_BITS current_saturated


# ---- settings ---------------------------------------------------------------------------------------------
@dataclass
class Dwell:
    """How long each frequency is held: ``settle_s`` (at least ``settle_periods`` periods) before
    a measured window of at least ``measure_periods`` whole periods and ``measure_s`` seconds."""

    settle_s: float = 0.25
    settle_periods: int = 1
    measure_s: float = 0.5
    measure_periods: int = 2

    def periods(self, f: float) -> tuple[float, int]:
        settle = max(self.settle_s, self.settle_periods / f)
        n = max(self.measure_periods, math.ceil(self.measure_s * f - 1e-9))
        return settle, n


def frequency_grid(lo: float, hi: float, per_decade: int, include=LAG_FREQUENCIES_HZ) -> np.ndarray:
    """Log-spaced frequencies [Hz] from lo to hi, per_decade per decade, plus ``include`` within."""
    n = max(2, round(per_decade * math.log10(hi / lo)) + 1)
    f = np.geomspace(lo, hi, n)
    extra = [x for x in include if lo <= x <= hi]
    return np.unique(np.round(np.concatenate([f, extra]), 12))


_UNITS_M = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6}
_UNITS_NM = {"N*m": 1.0, "N.m": 1.0, "N·m": 1.0, "Nm": 1.0, "kN*m": 1e3, "kN.m": 1e3, "kN·m": 1e3, "kNm": 1e3}


def parse_quantity(text, option: str, unit: str) -> float:
    """A number in SI (``unit``: "m" or "N*m") or a number with a unit suffix (m, mm, um; N*m,
    kN*m).  A unit of another dimension or an unknown one is an InputError naming the option."""
    table = _UNITS_M if unit == "m" else _UNITS_NM
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return float(text)
    s = str(text).strip().replace(" ", "")
    k = len(s)
    while k > 0 and not (s[k - 1].isdigit() or s[k - 1] == "."):
        k -= 1
    num, suffix = s[:k], s[k:]
    try:
        value = float(num)
    except ValueError:
        raise InputError(option, str(text), "not a number", value=text, unit=unit) from None
    if suffix == "":
        return value
    if suffix not in table:
        raise InputError(
            option,
            str(text),
            f"unit {suffix!r} is not a unit of {'length' if unit == 'm' else 'moment'}",
            value=text,
            allowed=", ".join(table),
        )
    return value * table[suffix]


def check_frequencies(freqs, test: str, params) -> np.ndarray:
    """The frequencies [Hz] as an ascending array, or InputError naming the value and the range."""
    f = np.asarray(freqs, dtype=float).ravel()
    hi = (
        0.5 * params["controller.setpoint_rate_hz"]
        if test == "command"
        else min(MAX_STIFFNESS_FREQUENCY_HZ, 0.5 * params["controller.step_rate_hz"])
    )
    command = test == "command"
    why = (
        "below the FCC setpoint's Nyquist frequency: the sampled command carries no sine at or above it"
        if command
        else "at most the stiffness limit"
    )
    allowed = f"[{MIN_FREQUENCY_HZ:g}, {hi:g})" if command else f"[{MIN_FREQUENCY_HZ:g}, {hi:g}]"
    if f.size == 0:
        raise InputError("--frequencies", test, "no frequency given", allowed=allowed, unit="Hz")
    for x in f:
        if not (math.isfinite(x) and MIN_FREQUENCY_HZ <= x and (x < hi if command else x <= hi)):
            raise InputError(
                "--frequencies",
                test,
                f"frequency out of range ({why})",
                value=float(x),
                unit="Hz",
                allowed=allowed,
            )
    return np.unique(f)


def command_grid(grid, params) -> np.ndarray:
    """A frequency grid for the command test: the points below the FCC setpoint's Nyquist
    frequency f_N, and 0.9 f_N in place of those at or above it."""
    f_n = 0.5 * params["controller.setpoint_rate_hz"]
    g = np.asarray(grid, dtype=float)
    return np.unique(np.concatenate([g[g < f_n], [0.9 * f_n] if np.any(g >= f_n) else []]))


def check_amplitudes(values, test: str, params, rod_position_m: float) -> list[float]:
    """Positive amplitudes; command amplitudes must keep the rod inside its endstops."""
    out = []
    opt = "--amplitudes" if test == "command" else "--moments"
    unit = "m" if test == "command" else "N*m"
    for v in values:
        if not (math.isfinite(v) and v > 0.0):
            raise InputError(opt, test, "amplitude must be positive", value=v, unit=unit, allowed="> 0")
        if test == "command":
            lo, hi = params["endstops.rod_min_m"], params["endstops.rod_max_m"]
            room = min(hi - rod_position_m, rod_position_m - lo)
            if v >= room:
                raise InputError(
                    opt,
                    test,
                    "the sine would reach a rod endstop (endstops.rod_min_m, rod_max_m) from the "
                    f"operating point {rod_position_m:g} m",
                    value=v,
                    unit="m",
                    allowed=f"(0, {room:g})",
                )
        elif v > 1e5:
            raise InputError(
                opt, test, "hinge-moment amplitude too large", value=v, unit="N*m", allowed="(0, 1e5]"
            )
        out.append(float(v))
    return out


# ---- one dwell --------------------------------------------------------------------------------------------
@dataclass
class Point:
    """The measured response at one frequency and amplitude."""

    test: str
    condition: str
    model: str
    frequency_hz: float
    amplitude: float  # m (command) or N*m (stiffness)
    excitation: complex  # phasor of the command [m] or of the applied moment [N*m]
    responses: dict[str, complex]  # phasors of the responses, per signal
    coherence: dict[str, float]
    fundamental_share: dict[str, float]
    rate_demand_ratio: float  # max |k_x (x_sp - x_meas)| / rate limit over the window
    current_saturated_samples: int
    voltage_saturated_steps: int
    t_measure_s: tuple[float, float]
    record: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def rate_saturated(self) -> bool:
        return self.rate_demand_ratio >= 1.0

    @property
    def saturated(self) -> bool:
        return self.rate_saturated or self.current_saturated_samples > 0


def phasor_fit(t: np.ndarray, y: np.ndarray, f: float) -> tuple[complex, float]:
    """y ~ a + b t + Re(Y e^(j w t)): the complex amplitude Y and the share of the detrended
    signal's power in the fundamental (1 for a pure sine)."""
    w = 2.0 * math.pi * f
    tc = t - t.mean()
    basis = np.column_stack([np.ones_like(tc), tc, np.cos(w * t), np.sin(w * t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    fund = complex(coef[2], -coef[3])
    detr = y - basis[:, :2] @ coef[:2]
    var = float(np.mean(detr * detr))
    share = (0.5 * abs(fund) ** 2 / var) if var > 0.0 else 1.0
    return fund, min(share, 1.0)


def coherence(t: np.ndarray, u: np.ndarray, y: np.ndarray, f: float, periods: int) -> float:
    """Coherence of y with u at f over the periods of the window: |sum Y_k U_k*|^2 /
    (sum |U_k|^2 sum |Y_k|^2), each period's phasors fitted alone (1: every period the same)."""
    n = t.size
    edges = np.linspace(0, n, periods + 1).astype(int)
    if periods < 2:
        return float("nan")
    us, ys = [], []
    for a, b in itertools.pairwise(edges):
        us.append(phasor_fit(t[a:b], u[a:b], f)[0])
        ys.append(phasor_fit(t[a:b], y[a:b], f)[0])
    U, Y = np.array(us), np.array(ys)
    den = float(np.sum(np.abs(U) ** 2) * np.sum(np.abs(Y) ** 2))
    return float(abs(np.sum(Y * np.conj(U))) ** 2 / den) if den > 0 else float("nan")


def excitation_scenario(
    test: str,
    condition: str,
    f: float,
    amplitude: float,
    duration_s: float,
    rod_position_m: float = 0.0,
    preload_nm: float = 0.0,
    fault_inputs: dict[str, float] | None = None,
):
    """The dwell as a scenario (one for both models): inputs and their constants."""
    from ironbird.scenarios.scenario import parse_scenario

    inputs: dict[str, dict] = {"mode": {"kind": "constant", "value": "position"}}
    if test == "command":
        inputs["position_cmd_m"] = {
            "kind": "sine",
            "amplitude": amplitude,
            "frequency_hz": f,
            "offset": rod_position_m,
        }
        inputs["hinge_moment_nm"] = {"kind": "constant", "value": preload_nm}
    else:
        inputs["position_cmd_m"] = {"kind": "constant", "value": rod_position_m}
        inputs["hinge_moment_nm"] = {
            "kind": "sine",
            "amplitude": amplitude,
            "frequency_hz": f,
            "offset": preload_nm,
            "phase_rad": 0.5 * math.pi if condition == "unpowered" else 0.0,
        }
        if condition == "brake":
            inputs["brake_release"] = {"kind": "constant", "value": 0.0}
        elif condition == "unpowered":
            inputs["mode"] = {"kind": "constant", "value": "current"}
            inputs["current_cmd_a"] = {"kind": "constant", "value": 0.0}
    for name, value in (fault_inputs or {}).items():
        inputs[name] = {"kind": "constant", "value": float(value)}
    doc = {
        "scenario": {
            "name": f"fr_{test}_{condition}",
            "description": f"frequency response: {test} ({condition}), {f:g} Hz, amplitude {amplitude:g}",
            "duration_s": duration_s,
            "key_signals": ["rod_position_m", "surface_angle_rad"],
        },
        "initial": {"rod_position_m": rod_position_m},
        "inputs": inputs,
    }
    return parse_scenario(doc, "<frequency-response>")


@dataclass
class Setup:
    """Everything a sweep needs: parameters, level, operating point, faults, dwell."""

    params: object
    level: str = "full"
    rod_position_m: float = 0.0
    preload_nm: float = 0.0
    fault_inputs: dict[str, float] = field(default_factory=dict)
    dwell: Dwell = field(default_factory=Dwell)
    keep_record: bool = False

    def all_fault_inputs(self) -> dict[str, float]:
        """The level's fault inputs (V15-V22) and the explicit ones (these win)."""
        from ironbird.sim.levels import get_level

        return {**dict(get_level(self.level).fault_inputs), **self.fault_inputs}


class _RtRunner:
    """The real-time model, reset for every dwell, run in one-second chunks."""

    def __init__(self, setup: Setup):
        from ironbird.sim.coefficients import FAULT_MAPS
        from ironbird.sim.model import Model

        faults = setup.all_fault_inputs()
        maps = tuple(
            m
            for m in FAULT_MAPS
            if (m == "tts" and faults.get("tts_onset")) or (m == "ecc" and faults.get("eccentricity"))
        )
        self.model = Model(setup.params, setup.level, rod_position_m=setup.rod_position_m, fault_maps=maps)
        self.setup = setup
        self.cols = [L.OUTPUT_NAMES.index(n) for n in _RECORDED]
        self.i_status = L.OUTPUT_NAMES.index("status")

    def run(self, scenario, t_split: float):
        m = self.model
        m.reset(self.setup.rod_position_m)
        rate = m.step_rate_hz
        n = scenario.n_steps(rate)
        k_split = int(round(t_split * rate))
        chunk = int(rate)
        rec = np.empty((n, len(self.cols)))
        u_exc = np.empty(n)
        counts0 = None
        k = 0
        while k < n:
            stop = min(n, k + chunk, k_split if k < k_split else n)
            t = np.arange(k, stop) / rate
            inp = scenario.inputs_at(t)
            out = m.run(inp)
            rec[k:stop] = out[:, self.cols]
            u_exc[k:stop] = (
                inp[:, L.IN_POSITION_CMD] if "command" in scenario.name else inp[:, L.IN_HINGE_MOMENT]
            )
            k = stop
            if k == k_split:
                counts0 = m.status_counts()
        counts1 = m.status_counts()
        counts0 = counts0 or dict.fromkeys(counts1, 0)
        data = {name: rec[:, j] for j, name in enumerate(_RECORDED)}
        return np.arange(n) / rate, u_exc, data, {key: counts1[key] - counts0[key] for key in counts1}


class _LogLines:
    """A text stream whose lines go to the log (the hifi model's progress lines)."""

    def write(self, text: str) -> int:
        for line in text.splitlines():
            if line.strip():
                log.info("frequency-response: %s", line.strip())
        return len(text)

    def flush(self) -> None:
        pass


def _run_hifi(setup: Setup, scenario, t_split: float):
    from ironbird.hifi.model import simulate_hifi

    res = simulate_hifi(scenario, setup.params, progress=_LogLines())
    t = res.time_s
    exc = res["input_position_cmd_m"] if "command" in scenario.name else res["input_hinge_moment_nm"]
    data = {n: np.asarray(res[n]) for n in _RECORDED if n in res}
    if "rod_position_measured_m" not in data:
        data["rod_position_measured_m"] = data["rod_position_m"]
    if "position_setpoint_m" not in data:
        data["position_setpoint_m"] = np.asarray(res["input_position_cmd_m"])
    win = t >= t_split
    isat = 0
    if "status" in res:
        isat = int(np.count_nonzero((res["status"][win].astype(np.int64) & _STATUS_ISAT) != 0))
    return t, np.asarray(exc), data, {"current_saturated_samples": isat, "voltage_saturated_steps": 0}


def measure(
    setup: Setup, test: str, condition: str, f: float, amplitude: float, model: str = "rt", runner=None
) -> Point:
    """One dwell at f [Hz] and ``amplitude`` [m or N*m] on the real-time or the hifi model."""
    settle, periods = setup.dwell.periods(f)
    duration = settle + periods / f
    sc = excitation_scenario(
        test,
        condition,
        f,
        amplitude,
        duration,
        setup.rod_position_m,
        setup.preload_nm,
        setup.all_fault_inputs(),
    )
    if model == "rt":
        runner = runner or _RtRunner(setup)
        t, u, data, counts = runner.run(sc, settle)
    else:
        t, u, data, counts = _run_hifi(setup, sc, settle)
    n_meas = int(round(periods / f / (t[1] - t[0])))
    win = slice(t.size - n_meas, t.size)
    tw = t[win]
    if test == "stiffness":
        u = data["hinge_moment_applied_nm"]
    uw = u[win]
    exc, _ = phasor_fit(tw, uw, f)
    responses, coh, share = {}, {}, {}
    for name in ("rod_position_m", "surface_angle_rad", "rod_position_measured_m", "rod_force_n", "i_q_a"):
        yw = data[name][win]
        responses[name], share[name] = phasor_fit(tw, yw, f)
        coh[name] = coherence(tw, uw, yw, f, periods)
    p = setup.params
    lead_k = p["screw.lead_m"] / (2.0 * math.pi)
    v_lim = p["controller.speed_limit_rad_s"] * lead_k
    err = data["position_setpoint_m"][win] - data["rod_position_measured_m"][win]
    rate_ratio = float(np.max(np.abs(err)) * p["controller.position_gain_per_s"] / v_lim)
    if test != "command" and condition != "closed":
        rate_ratio = 0.0  # no position loop
    rec = {}
    if setup.keep_record:
        step = max(1, int(round(1.0 / (t[1] - t[0]) / RECORD_RATE_HZ)))
        rec = {"t_s": t[::step], "excitation": u[::step], **{k: v[::step] for k, v in data.items()}}
    return Point(
        test,
        condition,
        model,
        float(f),
        float(amplitude),
        exc,
        responses,
        coh,
        share,
        rate_ratio,
        int(counts.get("current_saturated_samples", 0)),
        int(counts.get("voltage_saturated_steps", 0)),
        (float(tw[0]), float(tw[-1])),
        rec,
    )


# ---- sweeps and figures -----------------------------------------------------------------------------------
def _progress(done: int, total: int, what: str, t0: float) -> None:
    el = time.perf_counter() - t0
    log.info("frequency-response: %d/%d dwells (%s), %.1f s", done, total, what, el)


def sweep(
    setup: Setup, test: str, condition: str, freqs, amplitudes, model: str = "rt", progress=None
) -> list[Point]:
    """Every frequency at every amplitude; ``progress(point)`` after each dwell."""
    runner = _RtRunner(setup) if model == "rt" else None
    out = []
    for a in amplitudes:
        for f in freqs:
            pt = measure(setup, test, condition, float(f), float(a), model, runner)
            out.append(pt)
            if progress is not None:
                progress(pt)
    return out


def lever_arm_at(setup: Setup) -> float:
    from ironbird.analysis.linearise import lever_arm, linearise

    beta = linearise(setup.params, setup.level, setup.rod_position_m).params_used["surface_angle_rad"]
    return lever_arm(setup.params, beta)


def command_ratio(pt: Point, l_a: float, signal: str = "rod_position_m") -> complex:
    """x_r / x_cmd, or l_a beta / x_cmd for the surface."""
    y = pt.responses[signal]
    if signal == "surface_angle_rad":
        y = y * l_a
    return y / pt.excitation


def stiffness_of(pt: Point, l_a: float) -> dict[str, complex]:
    """-M / beta [N*m/rad], -M / (l_a^2 beta) [N/m], -(M / l_a) / x_r [N/m]."""
    m = pt.excitation
    beta = pt.responses["surface_angle_rad"]
    x = pt.responses["rod_position_m"]
    return {
        "surface_nm_per_rad": -m / beta if beta != 0 else complex("inf"),
        "rod_end_n_per_m": -m / (l_a * l_a * beta) if beta != 0 else complex("inf"),
        "screw_n_per_m": -(m / l_a) / x if x != 0 else complex("inf"),
    }


def _db(h) -> np.ndarray:
    return 20.0 * np.log10(np.abs(h))


def _phase_deg(h) -> np.ndarray:
    return np.degrees(np.unwrap(np.angle(np.asarray(h))))


def _crossing(f, y, level) -> float | None:
    """First frequency where y (ascending f) falls through ``level``, log-interpolated."""
    f, y = np.asarray(f), np.asarray(y)
    for k in range(1, f.size):
        if y[k - 1] >= level > y[k]:
            w = (y[k - 1] - level) / (y[k - 1] - y[k])
            return float(math.exp(math.log(f[k - 1]) + w * (math.log(f[k]) - math.log(f[k - 1]))))
    return None


def bode_figures(f, h) -> dict:
    """-3 dB bandwidth, -90 degree frequency [Hz] and the phase lag [deg] at 1, 2, 5 Hz of the
    complex response h at the ascending frequencies f (None: not reached in the range)."""
    f = np.asarray(f)
    mag, ph = _db(h), _phase_deg(h)
    lags = {}
    for fl in LAG_FREQUENCIES_HZ:
        if f[0] <= fl <= f[-1]:
            lags[f"{fl:g}"] = float(-np.interp(math.log(fl), np.log(f), ph))
    return {
        "bandwidth_3db_hz": _crossing(f, mag, -3.0),
        "phase_90_hz": _crossing(f, ph, -90.0),
        "phase_lag_deg": lags,
    }


def saturation_amplitude(setup: Setup, f: float, hi: float, iterations: int = 8, runner=None) -> dict:
    """The smallest command amplitude [m] at f [Hz] at which the position loop's rate demand or
    the drive's current limit saturates (bisection in log amplitude from 10 um to ``hi``)."""
    runner = runner or _RtRunner(setup)

    def sat(a: float):
        pt = measure(setup, "command", "closed", f, a, "rt", runner)
        return pt.saturated, pt

    lo = 1e-5
    s_hi, p_hi = sat(hi)
    if not s_hi:
        return {"frequency_hz": f, "amplitude_m": None, "below_m": hi, "limit": None}
    s_lo, _ = sat(lo)
    if s_lo:
        return {"frequency_hz": f, "amplitude_m": lo, "below_m": lo, "limit": _limit(p_hi)}
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        s, p = sat(mid)
        if s:
            hi, p_hi = mid, p
        else:
            lo = mid
    return {"frequency_hz": f, "amplitude_m": hi, "below_m": lo, "limit": _limit(p_hi)}


def _limit(pt: Point) -> str:
    both = pt.rate_saturated and pt.current_saturated_samples > 0
    return "rate and current" if both else ("rate" if pt.rate_saturated else "current")


# ---- the whole analysis -----------------------------------------------------------------------------------
@dataclass
class Plan:
    """What ``frequency_response`` runs."""

    tests: tuple[str, ...] = TESTS
    command_frequencies_hz: tuple[float, ...] = ()
    stiffness_frequencies_hz: tuple[float, ...] = ()
    amplitudes_m: tuple[float, ...] = DEFAULT_AMPLITUDES_M
    moments_nm: tuple[float, ...] = DEFAULT_MOMENTS_NM
    conditions: tuple[str, ...] = CONDITIONS
    hifi_frequencies_hz: tuple[float, ...] = ()
    saturation_frequencies_hz: tuple[float, ...] = LAG_FREQUENCIES_HZ


def _unpowered_excursion(lm, f: float, moment: float) -> float:
    """|beta| [rad] of the linear model's free (unpowered) rotor under the moment at f."""
    return float(abs(lm.response("unpowered", "m_h", "beta", [f])[0]) * moment)


def frequency_response(setup: Setup, plan: Plan) -> dict:
    """Run the plan; returns the report (JSON-ready: figures, tables) with ``"_points"``, the
    measured Points (the raw data), and ``"_linear"``, the linear model."""
    from ironbird.analysis.linearise import linearise
    from ironbird.sim.levels import get_level

    p = setup.params
    lev = get_level(setup.level)
    lm = linearise(p, setup.level, setup.rod_position_m)
    l_a = lm.params_used["lever_arm_m"]
    t0 = time.perf_counter()
    points: list[Point] = []
    surf_travel = p["endstops.surface_max_rad"] - p["endstops.surface_min_rad"]
    jobs: list[tuple] = []
    if "command" in plan.tests:
        jobs += [("command", "closed", f, a) for a in plan.amplitudes_m for f in plan.command_frequencies_hz]
    skipped = []
    # the moment the unpowered screw's back-driving friction holds at the hinge: a larger preload
    # back-drives the unpowered actuator into its stop
    hold_nm = p["screw.no_drive_backdriving_torque_nm"] / lm.params_used["lead_k_m_per_rad"] * l_a
    if "stiffness" in plan.tests:
        for cond in plan.conditions:
            for m in plan.moments_nm:
                for f in plan.stiffness_frequencies_hz:
                    why = None
                    if cond == "unpowered" and abs(setup.preload_nm) > hold_nm:
                        why = f"the preload exceeds the {hold_nm:.3g} N*m the back-driving friction holds"
                    elif cond == "unpowered" and _unpowered_excursion(lm, f, m) > 0.25 * surf_travel:
                        why = "the free surface would swing past a quarter of its travel"
                    if why:
                        skipped.append({"condition": cond, "frequency_hz": f, "moment_nm": m, "reason": why})
                        continue
                    jobs.append(("stiffness", cond, f, m))
    n_hifi = 0
    if plan.hifi_frequencies_hz:
        n_hifi = len(plan.hifi_frequencies_hz) * (1 + ("stiffness" in plan.tests))
    total = len(jobs) + n_hifi
    runner = _RtRunner(setup)
    every = max(1, total // 20)
    for k, (test, cond, f, a) in enumerate(jobs):
        points.append(measure(setup, test, cond, f, a, "rt", runner))
        if (k + 1) % every == 0 or k + 1 == total:
            _progress(k + 1, total, f"{test} {cond} {f:g} Hz", t0)
    hifi_points: list[Point] = []
    if plan.hifi_frequencies_hz:
        hsetup = Setup(**{**setup.__dict__, "keep_record": False})
        for f in plan.hifi_frequencies_hz:
            if "command" in plan.tests:
                hifi_points.append(measure(hsetup, "command", "closed", f, min(plan.amplitudes_m), "hifi"))
                _progress(len(jobs) + len(hifi_points), total, f"hifi command {f:g} Hz", t0)
            if "stiffness" in plan.tests:
                hifi_points.append(measure(hsetup, "stiffness", "closed", f, min(plan.moments_nm), "hifi"))
                _progress(len(jobs) + len(hifi_points), total, f"hifi stiffness {f:g} Hz", t0)
    report: dict = {
        "level": lev.name,
        "version": lev.version,
        "operating_point": {
            "rod_position_m": setup.rod_position_m,
            "preload_nm": setup.preload_nm,
            "surface_angle_rad": lm.params_used["surface_angle_rad"],
            "lever_arm_m": l_a,
        },
        "faults": setup.all_fault_inputs(),
        "dwell": setup.dwell.__dict__,
    }
    margins = lm.margins()
    report["linear"] = {"margins": margins, "parameters": lm.params_used}
    dense = np.geomspace(DEFAULT_RANGE_HZ[0] / 10, 1000.0, 600)
    if "command" in plan.tests:
        report["command"] = _command_report(setup, plan, points, hifi_points, lm, l_a, dense)
    if "stiffness" in plan.tests:
        report["stiffness"] = _stiffness_report(plan, points, hifi_points, lm, l_a)
        report["stiffness"]["skipped"] = skipped
    report["wall_s"] = time.perf_counter() - t0
    report["_points"] = points + hifi_points
    report["_params"] = p
    report["_linear"] = lm
    return report


def _agreement(f_a, h_a, f_b, h_b, below: float) -> dict:
    """Largest magnitude [dB] and phase [deg] differences of two responses at the common
    frequencies up to ``below`` [Hz] (h_b interpolated if needed)."""
    f_a = np.asarray(f_a)
    sel = f_a <= below
    if not np.any(sel):
        return {"max_mag_db": None, "max_phase_deg": None, "frequencies": 0, "agree": None}
    ha = np.asarray(h_a)[sel]
    hb = np.asarray(h_b)[sel] if len(h_b) == len(h_a) else np.interp(f_a[sel], f_b, h_b)
    dm = np.abs(_db(ha) - _db(hb))
    dp = np.abs((np.degrees(np.angle(ha / hb)) + 180.0) % 360.0 - 180.0)
    ok = bool(np.max(dm) <= TOL_MAG_DB and np.max(dp) <= TOL_PHASE_DEG)
    return {
        "max_mag_db": float(np.max(dm)),
        "max_phase_deg": float(np.max(dp)),
        "frequencies": int(sel.sum()),
        "agree": ok,
    }


def _command_report(setup, plan, points, hifi_points, lm, l_a, dense) -> dict:
    from ironbird.analysis.linearise import quasi_linear_command

    freqs = np.array(plan.command_frequencies_hz)
    out: dict = {"frequencies_hz": freqs.tolist(), "amplitudes_m": list(plan.amplitudes_m), "rt": []}
    lin_x = lm.response("closed", "x_cmd", "x_r", dense)
    lin_b = lm.response("closed", "x_cmd", "beta", dense) * l_a
    out["linear"] = {
        "rod_position": bode_figures(dense, lin_x),
        "surface": bode_figures(dense, lin_b),
    }
    for a in plan.amplitudes_m:
        pts = [q for q in points if q.test == "command" and q.amplitude == a]
        hx = np.array([command_ratio(q, l_a) for q in pts])
        hb = np.array([command_ratio(q, l_a, "surface_angle_rad") for q in pts])
        rows = [
            {
                "frequency_hz": q.frequency_hz,
                "rod_mag_db": float(_db(x)),
                "rod_phase_deg": float(ph),
                "surface_mag_db": float(_db(b)),
                "surface_phase_deg": float(phb),
                "surface_rad_per_m": [float(b.real / l_a), float(b.imag / l_a)],
                "coherence": q.coherence["rod_position_m"],
                "fundamental_share": q.fundamental_share["rod_position_m"],
                "rate_demand_ratio": q.rate_demand_ratio,
                "current_saturated_samples": q.current_saturated_samples,
                "saturated": q.saturated,
            }
            for q, x, b, ph, phb in zip(pts, hx, hb, _phase_deg(hx), _phase_deg(hb))
        ]
        lin_at = quasi_linear_command(setup.params, setup.level, setup.rod_position_m, a, freqs)
        out["rt"].append(
            {
                "amplitude_m": a,
                "rod_position": bode_figures(freqs, hx),
                "surface": bode_figures(freqs, hb),
                "saturated_from_hz": next((r["frequency_hz"] for r in rows if r["saturated"]), None),
                "vs_linear": _agreement(freqs, hx, freqs, lin_at, AGREE_BELOW_HZ),
                "points": rows,
            }
        )
    if plan.saturation_frequencies_hz:
        room = min(
            setup.params["endstops.rod_max_m"] - setup.rod_position_m,
            setup.rod_position_m - setup.params["endstops.rod_min_m"],
        )
        runner = _RtRunner(Setup(**{**setup.__dict__, "keep_record": False}))
        hsetup = runner.setup
        out["saturation"] = [
            saturation_amplitude(hsetup, f, 0.9 * room, runner=runner) for f in plan.saturation_frequencies_hz
        ]
    hp = [q for q in hifi_points if q.test == "command"]
    if hp:
        fh = np.array([q.frequency_hz for q in hp])
        hh = np.array([command_ratio(q, l_a) for q in hp])
        small = min(plan.amplitudes_m)
        rt_small = [q for q in points if q.test == "command" and q.amplitude == small]
        rt_at = {q.frequency_hz: command_ratio(q, l_a) for q in rt_small}
        out["hifi"] = {
            "amplitude_m": small,
            "points": [
                {
                    "frequency_hz": float(f),
                    "rod_mag_db": float(_db(h)),
                    "rod_phase_deg": float(np.degrees(np.angle(h))),
                    "coherence": q.coherence["rod_position_m"],
                }
                for f, h, q in zip(fh, hh, hp)
            ],
            "vs_linear": _agreement(
                fh,
                hh,
                fh,
                quasi_linear_command(setup.params, setup.level, setup.rod_position_m, small, fh),
                AGREE_BELOW_HZ,
            ),
        }
        if all(f in rt_at for f in fh):
            out["hifi"]["vs_rt"] = _agreement(fh, hh, fh, np.array([rt_at[f] for f in fh]), AGREE_BELOW_HZ)
    return out


def _stiffness_report(plan, points, hifi_points, lm, l_a) -> dict:
    freqs = np.array(plan.stiffness_frequencies_hz)
    out: dict = {"frequencies_hz": freqs.tolist(), "moments_nm": list(plan.moments_nm), "conditions": {}}
    for cond in plan.conditions:
        lin = -1.0 / lm.response(cond, "m_h", "beta", freqs)
        entry: dict = {
            "linear": [
                {
                    "frequency_hz": float(f),
                    "surface_nm_per_rad": [float(k.real), float(k.imag)],
                    "magnitude_nm_per_rad": float(abs(k)),
                }
                for f, k in zip(freqs, lin)
            ],
            "rt": [],
        }
        for m in plan.moments_nm:
            pts = [q for q in points if q.test == "stiffness" and q.condition == cond and q.amplitude == m]
            rows = []
            for q in pts:
                k = stiffness_of(q, l_a)
                ks = k["surface_nm_per_rad"]
                rows.append(
                    {
                        "frequency_hz": q.frequency_hz,
                        "magnitude_nm_per_rad": float(abs(ks)),
                        "phase_deg": float(np.degrees(np.angle(ks))),
                        "rod_end_n_per_m": float(abs(k["rod_end_n_per_m"])),
                        "screw_n_per_m": float(abs(k["screw_n_per_m"])),
                        "coherence": q.coherence["surface_angle_rad"],
                        "fundamental_share": q.fundamental_share["surface_angle_rad"],
                        "current_saturated_samples": q.current_saturated_samples,
                    }
                )
            # the least stiffness of the servo and structure, below the loading actuator's and the
            # structural mode's frequencies (above them the surface inertia decides)
            low = [r for r in rows if r["frequency_hz"] <= AGREE_BELOW_HZ]
            least = min(low, key=lambda r: r["magnitude_nm_per_rad"]) if low else None
            entry["rt"].append(
                {
                    "moment_nm": m,
                    "min_magnitude_nm_per_rad": least["magnitude_nm_per_rad"] if least else None,
                    "min_at_hz": least["frequency_hz"] if least else None,
                    "min_up_to_hz": AGREE_BELOW_HZ,
                    "points": rows,
                }
            )
        out["conditions"][cond] = entry
    hp = [q for q in hifi_points if q.test == "stiffness"]
    if hp:
        out["hifi"] = {
            "condition": "closed",
            "moment_nm": min(plan.moments_nm),
            "points": [
                {
                    "frequency_hz": q.frequency_hz,
                    "magnitude_nm_per_rad": float(abs(stiffness_of(q, l_a)["surface_nm_per_rad"])),
                    "phase_deg": float(np.degrees(np.angle(stiffness_of(q, l_a)["surface_nm_per_rad"]))),
                }
                for q in hp
            ],
        }
    return out


# ---- raw data -------------------------------------------------------------------------------------------
def raw_results(report: dict):
    """The recorded dwells (real-time model, ``Setup.keep_record``) as one Results on a running
    time axis: each dwell's signals at RECORD_RATE_HZ with its frequency, amplitude and test."""
    from ironbird.results import Results

    codes = {
        ("command", "closed"): 0,
        ("stiffness", "closed"): 1,
        ("stiffness", "brake"): 2,
        ("stiffness", "unpowered"): 3,
    }
    cols: dict[str, list] = {}
    t_all = []
    offset = 0.0
    for k, q in enumerate(p for p in report["_points"] if p.record):
        r = q.record
        n = r["t_s"].size
        t_all.append(offset + r["t_s"])
        offset += r["t_s"][-1] + 1.0 / RECORD_RATE_HZ
        add = {
            "dwell_index": np.full(n, k),
            "test_code": np.full(n, codes[(q.test, q.condition)]),
            "frequency_hz": np.full(n, q.frequency_hz),
            "command_amplitude_m": np.full(n, q.amplitude if q.test == "command" else 0.0),
            "moment_amplitude_nm": np.full(n, q.amplitude if q.test == "stiffness" else 0.0),
            "dwell_time_s": r["t_s"],
            "excitation": r["excitation"],
            "in_window": ((r["t_s"] >= q.t_measure_s[0]) & (r["t_s"] <= q.t_measure_s[1])).astype(float),
            **{name: r[name] for name in _RECORDED},
        }
        for name, v in add.items():
            cols.setdefault(name, []).append(np.asarray(v, dtype=float))
    units = {
        "dwell_index": "1",
        "test_code": "1",
        "frequency_hz": "Hz",
        "command_amplitude_m": "m",
        "moment_amplitude_nm": "N*m",
        "dwell_time_s": "s",
        "excitation": "m|N*m",
        "in_window": "1",
        **{n: L.OUTPUT_UNITS[L.OUTPUT_NAMES.index(n)] for n in _RECORDED},
    }
    signals = {n: np.concatenate(v) for n, v in cols.items()}
    meta = {k: v for k, v in report.items() if not k.startswith("_")}
    meta["test_codes"] = {f"{a} {b}": c for (a, b), c in codes.items()}
    return Results(
        np.concatenate(t_all) if t_all else np.zeros(0), signals, units, {"frequency_response": meta}
    )


# ---- plots ------------------------------------------------------------------------------------------------
def _figure(rows: int, cols: int = 1, height: float = 3.0):
    from ironbird.plots import _use_agg

    _use_agg()
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, height * rows), dpi=110, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def plot_bode(report: dict, path) -> None:
    """Rod position and surface over the command, per amplitude; linear model; hifi points;
    saturated dwells marked with crosses."""
    c = report["command"]
    lm = report["_linear"]
    l_a = report["operating_point"]["lever_arm_m"]
    fig, ax = _figure(2, 2, 3.2)
    dense = np.geomspace(min(c["frequencies_hz"]), max(c["frequencies_hz"]), 400)
    for col, (sig, key, title) in enumerate(
        (("x_r", "rod", "rod position x_r / x_cmd"), ("beta", "surface", "surface l_a beta / x_cmd"))
    ):
        for entry in c["rt"]:
            f = np.array([r["frequency_hz"] for r in entry["points"]])
            mag = np.array([r[f"{key}_mag_db"] for r in entry["points"]])
            ph = np.array([r[f"{key}_phase_deg"] for r in entry["points"]])
            sat = np.array([r["saturated"] for r in entry["points"]])
            (line,) = ax[0, col].semilogx(
                f, mag, "o-", ms=3, label=f"real-time {entry['amplitude_m'] * 1e3:g} mm"
            )
            ax[1, col].semilogx(f, ph, "o-", ms=3, color=line.get_color())
            if sat.any():
                ax[0, col].semilogx(f[sat], mag[sat], "x", ms=8, color=line.get_color())
                ax[1, col].semilogx(f[sat], ph[sat], "x", ms=8, color=line.get_color())
        h = lm.response("closed", "x_cmd", sig, dense) * (l_a if sig == "beta" else 1.0)
        ax[0, col].semilogx(dense, _db(h), "k--", lw=1, label="linear model (small signal)")
        ax[1, col].semilogx(dense, _phase_deg(h), "k--", lw=1)
        if col == 0:
            from ironbird.analysis.linearise import quasi_linear_command

            a_min = min(c["amplitudes_m"])
            fq = np.geomspace(dense[0], min(dense[-1], 2.0 * AGREE_BELOW_HZ), 40)
            op = report["operating_point"]
            hq = quasi_linear_command(report["_params"], report["level"], op["rod_position_m"], a_min, fq)
            ax[0, col].semilogx(fq, _db(hq), "k:", lw=1.2, label=f"quasi-linear at {a_min * 1e3:g} mm")
            ax[1, col].semilogx(fq, _phase_deg(hq), "k:", lw=1.2)
        if col == 0 and "hifi" in c:
            fh = [r["frequency_hz"] for r in c["hifi"]["points"]]
            ax[0, col].semilogx(
                fh,
                [r["rod_mag_db"] for r in c["hifi"]["points"]],
                "s",
                mfc="none",
                ms=8,
                color="tab:red",
                label=f"hifi {c['hifi']['amplitude_m'] * 1e3:g} mm",
            )
            ax[1, col].semilogx(
                fh, [r["rod_phase_deg"] for r in c["hifi"]["points"]], "s", mfc="none", ms=8, color="tab:red"
            )
        ax[0, col].axhline(-3.0, color="0.6", lw=0.8)
        ax[1, col].axhline(-90.0, color="0.6", lw=0.8)
        ax[0, col].set_title(title)
        ax[0, col].set_ylabel("magnitude [dB]")
        ax[1, col].set_ylabel("phase [deg]")
        ax[1, col].set_xlabel("frequency [Hz]")
        ax[0, col].set_ylim(max(-40.0, ax[0, col].get_ylim()[0]), 3.0)
        for a in ax[:, col]:
            a.grid(True, which="both", alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(
        f"command to position, level {report['level']} ({report['version']}); x: rate or current saturated"
    )
    fig.savefig(path)


def plot_stiffness(report: dict, path) -> None:
    """Dynamic stiffness magnitude and phase per condition and moment amplitude, linear model."""
    s = report["stiffness"]
    lm = report["_linear"]
    conds = list(s["conditions"])
    fig, ax = _figure(2, len(conds), 3.2)
    for col, cond in enumerate(conds):
        e = s["conditions"][cond]
        for entry in e["rt"]:
            if not entry["points"]:
                continue
            f = [r["frequency_hz"] for r in entry["points"]]
            (line,) = ax[0, col].loglog(
                f,
                [r["magnitude_nm_per_rad"] for r in entry["points"]],
                "o-",
                ms=3,
                label=f"real-time {entry['moment_nm']:g} N*m",
            )
            ax[1, col].semilogx(
                f, [r["phase_deg"] for r in entry["points"]], "o-", ms=3, color=line.get_color()
            )
        fs = s["frequencies_hz"]
        dense = np.geomspace(min(fs), max(fs), 400)
        k = -1.0 / lm.response(cond, "m_h", "beta", dense)
        ax[0, col].loglog(dense, np.abs(k), "k--", lw=1, label="linear model (healthy, no friction)")
        ax[1, col].semilogx(dense, np.degrees(np.angle(k)), "k--", lw=1)
        if cond == "closed" and "hifi" in s:
            fh = [r["frequency_hz"] for r in s["hifi"]["points"]]
            ax[0, col].loglog(
                fh,
                [r["magnitude_nm_per_rad"] for r in s["hifi"]["points"]],
                "s",
                mfc="none",
                ms=8,
                color="tab:red",
                label=f"hifi {s['hifi']['moment_nm']:g} N*m",
            )
        ax[0, col].set_title(
            {
                "closed": "position loop closed",
                "brake": "brake engaged",
                "unpowered": "drive unpowered (0 A)",
            }[cond]
        )
        ax[0, col].set_ylabel("|-M / beta| [N*m/rad]")
        ax[1, col].set_ylabel("phase [deg]")
        ax[1, col].set_xlabel("frequency [Hz]")
        ax[0, col].legend(fontsize=7)
        for a in ax[:, col]:
            a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"dynamic stiffness at the surface, level {report['level']} ({report['version']})")
    fig.savefig(path)


def plot_nyquist(report: dict, path) -> None:
    """Nyquist plot of the position loop's open-loop transfer with its margins."""
    lm = report["_linear"]
    mg = report["linear"]["margins"]
    f = np.geomspace(0.5, 2000.0, 3000)
    h = lm.loop_response(f)
    fig, ax = _figure(1, 2, 4.5)
    a = ax[0, 0]
    a.plot(h.real, h.imag, "b-", lw=1.2, label="L(j w), w > 0")
    a.plot(h.real, -h.imag, "b:", lw=0.8, label="w < 0")
    a.plot([-1], [0], "r+", ms=12, mew=2)
    th = np.linspace(0, 2 * np.pi, 200)
    a.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8)
    if math.isfinite(mg["gain_margin_db"]):
        g = -(10 ** (-mg["gain_margin_db"] / 20.0))
        a.plot(
            [g],
            [0],
            "go",
            label=f"gain margin {mg['gain_margin_db']:.1f} dB at {mg['phase_crossover_hz']:.1f} Hz",
        )
    pm = math.radians(mg["phase_margin_deg"])
    a.plot(
        [-math.cos(pm)],
        [-math.sin(pm)],
        "mo",
        label=f"phase margin {mg['phase_margin_deg']:.1f} deg at {mg['gain_crossover_hz']:.2f} Hz",
    )
    a.set_xlim(-2.0, 1.0)
    a.set_ylim(-2.0, 1.0)
    a.set_aspect("equal")
    a.set_xlabel("Re L")
    a.set_ylabel("Im L")
    a.legend(fontsize=7, loc="lower left")
    a.grid(True, alpha=0.3)
    a.set_title("position loop, linear model: Nyquist")
    b = ax[0, 1]
    b.semilogx(f, _db(h), "b-")
    b.axhline(0.0, color="0.6", lw=0.8)
    b.set_xlabel("frequency [Hz]")
    b.set_ylabel("|L| [dB]", color="b")
    b2 = b.twinx()
    b2.semilogx(f, _phase_deg(h), "r-")
    b2.axhline(-180.0, color="r", lw=0.5, ls=":")
    b2.set_ylabel("phase L [deg]", color="r")
    b.grid(True, which="both", alpha=0.3)
    b.set_title("open loop L = k_x D_x(s) x_r / w_cmd / lead_k")
    fig.savefig(path)


def write_plots(report: dict, folder) -> list:
    from pathlib import Path

    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    out = []
    if "command" in report:
        plot_bode(report, d / "bode.png")
        out.append(d / "bode.png")
    if "stiffness" in report:
        plot_stiffness(report, d / "stiffness.png")
        out.append(d / "stiffness.png")
    plot_nyquist(report, d / "nyquist.png")
    out.append(d / "nyquist.png")
    return out


# ---- text --------------------------------------------------------------------------------------------------
def _hz(x) -> str:
    return "not reached" if x is None else f"{x:.3g} Hz"


def format_text(report: dict) -> str:
    """The figures of the report, one line each."""
    w = []
    op = report["operating_point"]
    faults = ", ".join(f"{k}={v:g}" for k, v in report["faults"].items()) or "none"
    w.append(
        f"frequency response: level {report['level']} ({report['version']}), "
        f"rod at {op['rod_position_m'] * 1e3:g} mm, "
        f"preload {op['preload_nm']:g} N*m, faults {faults}"
    )
    mg = report["linear"]["margins"]
    w.append(
        f"  linear model: position loop gain margin {mg['gain_margin_db']:.2f} dB at "
        f"{mg['phase_crossover_hz']:.3g} Hz, "
        f"phase margin {mg['phase_margin_deg']:.2f} deg at {mg['gain_crossover_hz']:.3g} Hz"
    )
    if "command" in report:
        c = report["command"]
        lin = c["linear"]["rod_position"]
        lags = ", ".join(f"{k} Hz {v:.2f}" for k, v in lin["phase_lag_deg"].items())
        w.append(
            f"  command, linear model:  -3 dB {_hz(lin['bandwidth_3db_hz'])}, "
            f"-90 deg {_hz(lin['phase_90_hz'])}, "
            f"phase lag deg: {lags}"
        )
        for e in c["rt"]:
            fig = e["rod_position"]
            lags = ", ".join(f"{k} Hz {v:.2f}" for k, v in fig["phase_lag_deg"].items())
            va = e["vs_linear"]
            agree = (
                f"; vs linear up to {AGREE_BELOW_HZ:g} Hz: {va['max_mag_db']:.2f} dB, "
                f"{va['max_phase_deg']:.2f} deg"
                if va["max_mag_db"] is not None
                else ""
            )
            w.append(
                f"  command {e['amplitude_m'] * 1e3:g} mm: -3 dB {_hz(fig['bandwidth_3db_hz'])}, -90 deg "
                f"{_hz(fig['phase_90_hz'])}, phase lag deg: {lags}; "
                f"saturated from {_hz(e['saturated_from_hz'])}{agree}"
            )
        for s in c.get("saturation", []):
            if s["amplitude_m"] is None:
                w.append(f"  saturation at {s['frequency_hz']:g} Hz: none up to {s['below_m'] * 1e3:.3g} mm")
            else:
                w.append(
                    f"  saturation at {s['frequency_hz']:g} Hz: {s['limit']} from "
                    f"{s['amplitude_m'] * 1e3:.3g} mm "
                    f"(not at {s['below_m'] * 1e3:.3g} mm)"
                )
        if "hifi" in c:
            h = c["hifi"]
            pts = ", ".join(
                f"{r['frequency_hz']:g} Hz {r['rod_mag_db']:.2f} dB {r['rod_phase_deg']:.1f} deg"
                for r in h["points"]
            )
            vl = h["vs_linear"]
            line = (
                f"  hifi {h['amplitude_m'] * 1e3:g} mm: {pts}; vs linear {vl['max_mag_db']:.2f} dB, "
                f"{vl['max_phase_deg']:.2f} deg"
            )
            if "vs_rt" in h:
                line += (
                    f"; vs real-time {h['vs_rt']['max_mag_db']:.2f} dB, {h['vs_rt']['max_phase_deg']:.2f} deg"
                )
            w.append(line)
    if "stiffness" in report:
        s = report["stiffness"]
        for cond, e in s["conditions"].items():
            parts = []
            for r in e["rt"]:
                if r["min_magnitude_nm_per_rad"] is not None:
                    parts.append(
                        f"{r['moment_nm']:g} N*m: {r['min_magnitude_nm_per_rad']:.3g} "
                        f"at {r['min_at_hz']:g} Hz"
                    )
            low = [r for r in e["linear"] if r["frequency_hz"] <= AGREE_BELOW_HZ] or e["linear"]
            lin = min(low, key=lambda r: r["magnitude_nm_per_rad"])
            w.append(
                f"  stiffness {cond}, least |K| up to {AGREE_BELOW_HZ:g} Hz, N*m/rad: "
                + ("; ".join(parts) or "no dwell")
                + f"; linear {lin['magnitude_nm_per_rad']:.3g} at {lin['frequency_hz']:g} Hz"
            )
        if "hifi" in s:
            pts = ", ".join(
                f"{r['frequency_hz']:g} Hz {r['magnitude_nm_per_rad']:.3g}" for r in s["hifi"]["points"]
            )
            w.append(f"  stiffness hifi closed {s['hifi']['moment_nm']:g} N*m, |K| N*m/rad: {pts}")
        reasons: dict[str, int] = {}
        for x in s.get("skipped", []):
            reasons[x["reason"]] = reasons.get(x["reason"], 0) + 1
        for why, n in reasons.items():
            w.append(f"  skipped {n} unpowered dwells: {why}")
    w.append(f"  {len(report['_points'])} dwells in {report['wall_s']:.1f} s")
    return "\n".join(w)


def to_json(report: dict) -> dict:
    """The report without the Python objects (points, linear model), inf/nan as null."""

    def clean(x):
        if isinstance(x, dict):
            return {str(k): clean(v) for k, v in x.items() if not str(k).startswith("_")}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, (bool, np.bool_)):
            return bool(x)
        if isinstance(x, (int, np.integer)):
            return int(x)
        if isinstance(x, (float, np.floating)):
            return float(x) if math.isfinite(x) else None
        return x

    return clean(report)
