"""Physics features of the measured channels, per window (the baseline's inputs).

Every feature comes from the input files only (:data:`ironbird.phm.channels.INPUT_COLUMNS`) and
the nominal (catalogue) data of the actuator type -- pole pairs and screw lead -- never from a
unit's dispersed parameters or any truth.  Per window of ``window_s`` (hop ``hop_s``):

* dq0 currents: the measured phase currents through Clarke and Park with the electrical angle
  ``p x`` unwrapped resolver angle (``core.physics.motor.park``); ``i0 = (ia + ib + ic) / 3``,
  the zero-sequence current (EMTTS: the common-node current appears on every phase);
* q/d-current harmonics at electrical orders 1, 2 and the mechanical order 1 (the amplitude of
  ``i e^{-j k theta}`` over the window, after removing the mean; EMSE: 2 f_e ripple);
* phase asymmetry: each phase's mean over its rms and (max + min) / (max - min), the negative
  sequence current (MBDO: one half-wave suppressed);
* current-to-torque and friction: least squares ``i_q = a domega/dt + b omega + c sign(omega)
  + d`` (``a`` ~ J / k_t: up with magnet loss; ``c`` Coulomb friction current: up with
  efficiency loss), and ``i_dc = e (i_q omega) + f i_q^2 + g`` (the DC power split into
  mechanical power and copper loss);
* tracking: command minus LVDT, rms overall and in speed reversals;
* backlash dead zone: the LVDT position minus ``lead / 2 pi`` x rotor angle (a fitted offset),
  its mean while moving out minus while moving in (MTBCKL: the ball-screw gap sits between the
  rotor and the LVDT; REBCKL is downstream of the LVDT: it leaves this feature at zero);
* thermal: winding temperature rise rate per i_q^2 (EMTTS: extra dissipation heats the winding);
* current-loop error: the EACU's q-current demand minus the measured i_q, its mean, rms and
  projection on the speed (the back-EMF feedforward assumes the nominal flux: EMDMD).
"""

from __future__ import annotations

import numpy as np

POLE_PAIRS = 3  # the reference actuator's catalogue data (params/sets/reference.toml)
LEAD_M = 0.005
SQRT3 = np.sqrt(3.0)

FEATURES = (
    "iq_mean",
    "iq_std",
    "id_mean",
    "id_std",
    "i0_rms",
    "i0_ratio",
    "i0_ac_ratio",
    "iq_h1e",
    "iq_h2e",
    "id_h2e",
    "iq_h1m",
    "idq_h2e_ratio",
    "asym_mean_max",
    "asym_peak_max",
    "asym_peak_sum",
    "neg_seq_ratio",
    "fit_inertia",
    "fit_viscous",
    "fit_coulomb",
    "fit_offset",
    "fit_resid",
    "dc_mech",
    "dc_copper",
    "dc_offset",
    "dc_resid",
    "track_rms",
    "track_rev_rms",
    "dead_zone_m",
    "lin_resid_m",
    "temp_rate_per_i2",
    "speed_rms",
    "cmd_rate_rms",
    "idc_mean",
    "iq_err_mean",
    "iq_err_rms",
    "iq_err_per_speed",
)


def dq0(ia, ib, ic, theta_e):
    alpha = (2.0 * ia - ib - ic) / 3.0
    beta = (ib - ic) / SQRT3
    c, s = np.cos(theta_e), np.sin(theta_e)
    return alpha * c + beta * s, -alpha * s + beta * c, (ia + ib + ic) / 3.0


def unit_signals(df) -> dict:
    """The per-record derived signals of one unit's input table (a pandas DataFrame)."""
    t = df["t_s"].to_numpy()
    th = np.unwrap(df["resolver_angle_rad"].to_numpy())
    the = POLE_PAIRS * th
    ia, ib, ic = (df[f"phase_current_{p}_a"].to_numpy() for p in "abc")
    i_d, i_q, i0 = dq0(ia, ib, ic, the)
    w = df["resolver_speed_rad_s"].to_numpy()
    dt = float(np.median(np.diff(t)))
    k = 9
    ws = np.convolve(w, np.ones(k) / k, mode="same")
    acc = np.gradient(ws, dt)
    neg = (ia + np.exp(2j * np.pi / 3) * ib + np.exp(-2j * np.pi / 3) * ic) * (2.0 / 3.0)
    return {
        "t": t,
        "dt": dt,
        "th": th,
        "the": the,
        "ia": ia,
        "ib": ib,
        "ic": ic,
        "id": i_d,
        "iq": i_q,
        "i0": i0,
        "neg": neg * np.exp(1j * the),  # the negative sequence turned to a constant
        "w": w,
        "ws": ws,
        "acc": acc,
        "idc": df["dc_bus_current_a"].to_numpy(),
        "tw": df["winding_temp_sensor_k"].to_numpy(),
        "x": df["lvdt_rod_position_m"].to_numpy(),
        "xc": df["position_command_m"].to_numpy(),
        "iqd": df["q_current_demand_a"].to_numpy(),
    }


def _harm(x, ang, k):
    x = x - x.mean()
    return float(np.abs(np.mean(x * np.exp(-1j * k * ang))) * 2.0)


def _lstsq(a, y):
    try:
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    except np.linalg.LinAlgError:
        coef = np.zeros(a.shape[1])
    r = y - a @ coef
    return coef, float(np.sqrt(np.mean(r * r)))


def window_features(s: dict, i0: int, i1: int) -> np.ndarray:
    """The :data:`FEATURES` of records ``i0:i1`` of :func:`unit_signals` ``s``."""
    sl = slice(i0, i1)
    iq, idd, z = s["iq"][sl], s["id"][sl], s["i0"][sl]
    the, th = s["the"][sl], s["th"][sl]
    w, acc, idc = s["ws"][sl], s["acc"][sl], s["idc"][sl]
    eps = 1e-3
    idq_rms = float(np.sqrt(np.mean(iq * iq + idd * idd))) + eps
    f = {}
    f["iq_mean"] = float(iq.mean())
    f["iq_std"] = float(iq.std())
    f["id_mean"] = float(idd.mean())
    f["id_std"] = float(idd.std())
    f["i0_rms"] = float(np.sqrt(np.mean(z * z)))
    f["i0_ratio"] = f["i0_rms"] / idq_rms
    f["i0_ac_ratio"] = float(z.std()) / idq_rms
    f["iq_h1e"] = _harm(iq, the, 1) / idq_rms
    f["iq_h2e"] = _harm(iq, the, 2) / idq_rms
    f["id_h2e"] = _harm(idd, the, 2) / idq_rms
    f["iq_h1m"] = _harm(iq, th, 1) / idq_rms
    f["idq_h2e_ratio"] = (_harm(iq, the, 2) + _harm(idd, the, 2)) / (float(iq.std() + idd.std()) + eps)
    means, peaks = [], []
    for p in ("ia", "ib", "ic"):
        x = s[p][sl]
        rms = float(np.sqrt(np.mean(x * x))) + eps
        means.append(float(x.mean()) / rms)
        span = float(x.max() - x.min()) + eps
        peaks.append(float(x.max() + x.min()) / span)
    f["asym_mean_max"] = float(np.max(np.abs(means)))
    f["asym_peak_max"] = float(np.max(np.abs(peaks)))
    f["asym_peak_sum"] = float(np.sum(np.abs(peaks)))
    f["neg_seq_ratio"] = float(np.abs(np.mean(s["neg"][sl]))) / idq_rms
    sgn = np.tanh(w / 2.0)
    a = np.column_stack([acc * 1e-3, w * 1e-2, sgn, np.ones_like(w)])
    (fi, fv, fc, fo), f["fit_resid"] = _lstsq(a, iq)
    f["fit_inertia"], f["fit_viscous"], f["fit_coulomb"], f["fit_offset"] = fi, fv, fc, fo
    a = np.column_stack([iq * w * 1e-2, iq * iq * 1e-2, np.ones_like(w)])
    (dm, dc, do), f["dc_resid"] = _lstsq(a, idc)
    f["dc_mech"], f["dc_copper"], f["dc_offset"] = dm, dc, do
    e = s["xc"][sl] - s["x"][sl]
    f["track_rms"] = float(np.sqrt(np.mean(e * e)))
    ws_all = s["ws"]
    rev = np.zeros(i1 - i0, dtype=bool)
    flips = np.nonzero(np.diff(np.sign(ws_all[sl])) != 0)[0]
    for k in flips:
        rev[max(0, k - 20) : k + 20] = True
    f["track_rev_rms"] = float(np.sqrt(np.mean(e[rev] ** 2))) if rev.any() else 0.0
    # backlash dead zone: LVDT vs rotor angle
    xm = s["x"][sl]
    r = xm - LEAD_M / (2.0 * np.pi) * th
    r = r - r.mean()
    mv = np.abs(w) > 2.0
    up, dn = mv & (w > 0), mv & (w < 0)
    if up.sum() > 5 and dn.sum() > 5:
        f["dead_zone_m"] = float(np.median(r[dn]) - np.median(r[up]))
    else:
        f["dead_zone_m"] = 0.0
    f["lin_resid_m"] = float(r.std())
    tw = s["tw"][sl]
    tt = s["t"][sl]
    slope = float(np.polyfit(tt - tt[0], tw, 1)[0]) if tt.size > 2 else 0.0
    f["temp_rate_per_i2"] = slope / (float(np.mean(iq * iq + idd * idd)) + 1.0)
    f["speed_rms"] = float(np.sqrt(np.mean(w * w)))
    f["cmd_rate_rms"] = float(np.sqrt(np.mean(np.gradient(s["xc"][sl], s["dt"]) ** 2)))
    f["idc_mean"] = float(idc.mean())
    # the current loop's error: the EACU's feedforward assumes the nominal flux linkage, so a
    # weaker magnet (EMDMD) or a short (EMTTS) leaves a speed-dependent q-current error
    err = s["iqd"][sl] - iq
    f["iq_err_mean"] = float(err.mean())
    f["iq_err_rms"] = float(np.sqrt(np.mean(err * err)))
    f["iq_err_per_speed"] = float(np.sum(err * w) / (np.sum(w * w) + 1.0))
    return np.array([f[k] for k in FEATURES])


def windows(n: int, rate_hz: float, window_s: float, hop_s: float) -> list[tuple[int, int]]:
    w = max(8, int(round(window_s * rate_hz)))
    h = max(1, int(round(hop_s * rate_hz)))
    return [(i, i + w) for i in range(0, n - w + 1, h)]


def unit_features(df, rate_hz: float, window_s: float = 0.25, hop_s: float = 0.125):
    """(window end times [s], features (n_windows, len(FEATURES))) of one unit."""
    s = unit_signals(df)
    wins = windows(len(df), rate_hz, window_s, hop_s)
    feats = np.array([window_features(s, a, b) for a, b in wins])
    ends = np.array([s["t"][b - 1] for _, b in wins])
    return ends, feats, np.array([s["t"][a] for a, _ in wins])
