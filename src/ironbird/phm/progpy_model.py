"""An EMA wear model for NASA's ProgPy (``pip install 'ironbird[phm]'``; optional).

:class:`EMAWear` is a ``progpy.PrognosticsModel`` of the three growing failure modes with the
growth laws of ironbird's fault models (``core.physics.faults``, ``docs/model.md``):

* ``backlash_m`` b (MTBCKL/REBCKL wear above the healthy gap): ``db/dt = k_w |v_rod F_rod|``; the
  power ``|v F|`` of a repeated duty cycle is not measured, so the model carries the product as a
  state, ``backlash_rate_m_s`` (a random walk the filter estimates), up to ``b_max``;
* ``shorted_fraction`` W (EMTTS): ``dW/dt = k_ref exp(-E_a/k_B (1/T_w - 1/T_ref))`` with the
  measured winding temperature as the input and ``k_ref`` as a state (``tts_k_ref_per_s``), up to
  ``W_max``;
* ``magnet`` s (EMDMD): ``ds/dt = r`` with ``magnet_rate_per_s`` r a state.

Its outputs are the baseline's health features (:mod:`ironbird.phm.features`), linear in the
states with gains fitted on a benchmark's train split (:func:`calibrate`): ``lin_resid_m`` (the
spread of the LVDT position about the rotor angle x lead / 2 pi: the ball-screw gap), ``i0_rms``
(the zero-sequence current of the short) and ``iq_err_mean`` (the current-loop error of the
nominal-flux feedforward: the weaker magnet).  The features were chosen as the ones most
correlated with each true wear state on the small benchmark's train windows (|r| 0.92, 0.64 and
0.23: the magnet loss is only weakly visible in one window's features).  Events: each wear state reaching its
end-of-life threshold.  :func:`track_unit` runs ProgPy's unscented Kalman filter over a unit's
windows and its unscented-transform predictor for the RUL with its uncertainty.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

K_BOLTZMANN_EV = 8.617333262e-5

try:  # the optional extra
    from progpy import PrognosticsModel
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("ironbird.phm.progpy_model needs ProgPy: pip install 'ironbird[phm]'") from e

#: wear state -> (fault class, health feature that observes it, threshold parameter)
STATE_OF = {"MTBCKL": "backlash_m", "REBCKL": "backlash_m", "EMTTS": "shorted_fraction", "EMDMD": "magnet"}
FEATURE_OF = {"backlash_m": "lin_resid_m", "shorted_fraction": "i0_rms", "magnet": "iq_err_mean"}
EVENT_OF = {"backlash_m": "backlash_eol", "shorted_fraction": "short_eol", "magnet": "magnet_eol"}


class EMAWear(PrognosticsModel):
    """Wear states of an EMA (see the module docstring); parameters in SI units."""

    inputs: ClassVar[list[str]] = ["winding_temperature_k"]
    states: ClassVar[list[str]] = [
        "backlash_m",
        "backlash_rate_m_s",
        "shorted_fraction",
        "tts_k_ref_per_s",
        "magnet",
        "magnet_rate_per_s",
    ]
    outputs: ClassVar[list[str]] = ["lin_resid_m", "i0_rms", "iq_err_mean"]
    events: ClassVar[list[str]] = ["backlash_eol", "short_eol", "magnet_eol"]

    default_parameters: ClassVar[dict] = {
        "x0": {
            "backlash_m": 0.0,
            "backlash_rate_m_s": 0.0,
            "shorted_fraction": 0.0,
            "tts_k_ref_per_s": 0.0,
            "magnet": 0.0,
            "magnet_rate_per_s": 0.0,
        },
        "b_max_m": 0.002,  # faults.backlash_max_m
        "W_max": 0.3,  # faults.tts_max_fraction
        "Ea_ev": 0.9,  # faults.tts_activation_energy_ev
        "T_ref_k": 428.15,  # faults.tts_reference_temperature_k
        "thresholds": {"backlash_m": 2e-4, "shorted_fraction": 0.12, "magnet": 0.2},
        # health feature = offset + gain x state (calibrate())
        "gains": {"lin_resid_m": 1.0, "i0_rms": 1.0, "iq_err_mean": 1.0},
        "offsets": {"lin_resid_m": 0.0, "i0_rms": 0.0, "iq_err_mean": 0.0},
        "process_noise": 0.0,
        "measurement_noise": 0.0,
    }

    def dx(self, x, u):
        p = self.parameters
        tw = max(float(u["winding_temperature_k"]), 150.0)
        arr = math.exp(-p["Ea_ev"] / K_BOLTZMANN_EV * (1.0 / tw - 1.0 / p["T_ref_k"]))
        db = x["backlash_rate_m_s"] if x["backlash_m"] < p["b_max_m"] else 0.0
        dw = max(x["tts_k_ref_per_s"], 0.0) * arr if x["shorted_fraction"] < p["W_max"] else 0.0
        return self.StateContainer(
            {
                "backlash_m": db,
                "backlash_rate_m_s": 0.0,
                "shorted_fraction": dw,
                "tts_k_ref_per_s": 0.0,
                "magnet": x["magnet_rate_per_s"],
                "magnet_rate_per_s": 0.0,
            }
        )

    def output(self, x):
        g, o = self.parameters["gains"], self.parameters["offsets"]
        return self.OutputContainer(
            {
                "lin_resid_m": o["lin_resid_m"] + g["lin_resid_m"] * x["backlash_m"],
                "i0_rms": o["i0_rms"] + g["i0_rms"] * x["shorted_fraction"],
                "iq_err_mean": o["iq_err_mean"] + g["iq_err_mean"] * x["magnet"],
            }
        )

    def event_state(self, x) -> dict:
        th = self.parameters["thresholds"]
        return {EVENT_OF[s]: float(np.clip(1.0 - x[s] / th[s], 0.0, 1.0)) for s in th}

    def threshold_met(self, x) -> dict:
        th = self.parameters["thresholds"]
        return {EVENT_OF[s]: bool(x[s] >= th[s]) for s in th}


def calibrate(samples: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[dict, dict, dict]:
    """(gains, offsets, residual std) of each health feature from (true state, feature) samples
    (a least-squares line per feature)."""
    gains, offsets, sd = {}, {}, {}
    for feat, (s, f) in samples.items():
        a = np.column_stack([s, np.ones_like(s)])
        (g, o), *_ = np.linalg.lstsq(a, f, rcond=None)
        gains[feat], offsets[feat] = float(g), float(o)
        sd[feat] = float(np.std(f - a @ np.array([g, o]))) or 1e-12
    return gains, offsets, sd


def track_unit(
    model: EMAWear,
    ts,
    temps,
    feats: dict,
    state: str,
    t_start: float,
    feat_sd: dict,
    horizon_s: float = 60.0,
    predict_every: int = 1,
    n_samples: int = 40,
    dt_predict: float = 0.1,
):
    """ProgPy's UKF over a unit's windows (``feats``: health feature -> values at ``ts``) and its
    Monte-Carlo predictor (``n_samples`` states drawn from the filter's estimate, propagated to
    the event) from every ``predict_every``-th window at or after ``t_start``: a list of
    [t, RUL median, 5th percentile, 95th percentile] for ``state``'s event, and the filtered
    state means.  (ProgPy's unscented-transform predictor returns NaN event times for this
    model's clipped event state, so the Monte-Carlo one is used.)"""
    from progpy.predictors import MonteCarlo
    from progpy.state_estimators import UnscentedKalmanFilter
    from progpy.uncertain_data import MultivariateNormalDist

    x0 = dict(model.parameters["x0"])
    sd0 = {
        "backlash_m": 2e-5,
        "backlash_rate_m_s": 1e-4,
        "shorted_fraction": 0.02,
        "tts_k_ref_per_s": 0.05,
        "magnet": 0.02,
        "magnet_rate_per_s": 0.05,
    }
    q = {
        "backlash_m": 1e-6,
        "backlash_rate_m_s": 2e-5,
        "shorted_fraction": 2e-3,
        "tts_k_ref_per_s": 1e-2,
        "magnet": 2e-3,
        "magnet_rate_per_s": 1e-2,
    }
    names = model.states
    dist = MultivariateNormalDist(names, [x0[k] for k in names], np.diag([sd0[k] ** 2 for k in names]))
    dt = float(np.median(np.diff(ts))) if len(ts) > 1 else 0.1
    filt = UnscentedKalmanFilter(
        model,
        dist,
        t0=float(ts[0]) - dt,
        Q=np.diag([(q[k] ** 2) * dt for k in names]),
        R=np.diag([feat_sd[f] ** 2 for f in model.outputs]),
    )
    pred = MonteCarlo(model)
    event = EVENT_OF[state]
    out, means = [], []
    for k, t in enumerate(ts):
        u = model.InputContainer({"winding_temperature_k": float(temps[k])})
        z = model.OutputContainer({f: float(feats[f][k]) for f in model.outputs})
        filt.estimate(float(t), u, z)
        means.append(dict(filt.x.mean))
        if t < t_start or (k % predict_every):
            continue
        temp = float(temps[k])

        def future(_t, _x=None, temp=temp):
            return model.InputContainer({"winding_temperature_k": temp})

        res = pred.predict(
            filt.x, future, dt=dt_predict, horizon=horizon_s, events=[event], t0=float(t), n_samples=n_samples
        )
        toe = np.array(
            [np.nan if e.get(event) is None else float(e[event]) for e in res.time_of_event], float
        )
        if np.mean(np.isfinite(toe)) < 0.5:  # most samples never reach it within the horizon
            continue
        q = np.nanpercentile(toe, [5.0, 50.0, 95.0]) - float(t)
        out.append([float(t), max(0.0, float(q[1])), max(0.0, float(q[0])), max(0.0, float(q[2]))])
    return out, means
