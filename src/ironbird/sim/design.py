"""Offline design: everything decided before a run and handed to the kernel as numbers.

* the cubic lever-arm fit of the 3-bar linkage (eq. 5, least squares over the working range),
* the discrete anti-aliasing and smoothing filters (scipy.signal, section 5.4 / V9), the speed
  response of the resolver-to-digital converter (V12+),
* the zero-order-hold discretisation of the loading-actuator dynamics (section 5.1 / V7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ironbird.core.physics.kinematics import lever_arm_exact, rod_length


@dataclass(frozen=True)
class LeverArmFit:
    """Cubic fit l_a(beta) = p1 + p2 beta + p3 beta^2 + p4 beta^3 [m] and its error over the range."""

    coefficients: tuple[float, float, float, float]
    beta_min_rad: float
    beta_max_rad: float
    max_relative_error: float
    rms_error_m: float
    lever_arm_ratio: float  # max/min of the exact lever arm over the range


def exact_lever_arm(beta, es, rs, beta0):
    """Eq. 2 evaluated on an array of angles [rad] -> lever arm [m]."""
    return np.array([lever_arm_exact(float(b), es, rs, beta0) for b in np.atleast_1d(beta)])


def exact_rod_position(beta, es, rs, beta0):
    """x_s(beta) = L(beta) - L(0) [m] (eq. 3) on an array of angles."""
    l0 = rod_length(0.0, es, rs, beta0)
    return np.array([rod_length(float(b), es, rs, beta0) - l0 for b in np.atleast_1d(beta)])


def fit_lever_arm(
    es: float, rs: float, beta0: float, beta_min: float, beta_max: float, points: int = 401
) -> LeverArmFit:
    """Least-squares cubic fit of the exact lever arm over [beta_min, beta_max] (section 4.1)."""
    beta = np.linspace(beta_min, beta_max, points)
    la = exact_lever_arm(beta, es, rs, beta0)
    vander = np.vander(beta, 4, increasing=True)
    coef, *_ = np.linalg.lstsq(vander, la, rcond=None)
    err = vander @ coef - la
    return LeverArmFit(
        tuple(float(v) for v in coef),
        beta_min,
        beta_max,
        float(np.max(np.abs(err) / la)),
        float(np.sqrt(np.mean(err**2))),
        float(la.max() / la.min()),
    )


def anti_alias_filter(cutoff_hz: float, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """2nd-order Butterworth low-pass (b, a), a[0] = 1, run at the step rate on the speed feedback."""
    b, a = signal.butter(2, cutoff_hz, btype="low", fs=sample_rate_hz)
    return b / a[0], a / a[0]


def smoothing_filter(cutoff_hz: float, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """1st-order Butterworth low-pass (b, a), run at the speed-loop rate on the speed command."""
    b, a = signal.butter(1, cutoff_hz, btype="low", fs=sample_rate_hz)
    return b / a[0], a / a[0]


def resolver_speed_filter(
    bandwidth_hz: float, damping_ratio: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Speed output of the resolver-to-digital converter's type-II tracking loop (b, a), a[0] = 1.

    Linearised loop (state eps = theta - theta_res, speed estimate w_res):
    d eps/dt = w - w_res - 2 zeta w_n eps, d w_res/dt = w_n^2 eps, so
    w_res / w = w_n^2 / (s^2 + 2 zeta w_n s + w_n^2), discretised with a zero-order hold on the
    rotor speed at the step dt (b[0] = 0: the sample sees the speeds of the steps before)."""
    wn = 2.0 * np.pi * bandwidth_hz
    tf = ([wn * wn], [1.0, 2.0 * damping_ratio * wn, wn * wn])
    num, den, _ = signal.cont2discrete(tf, dt, method="zoh")
    b = np.ravel(num)
    b = np.concatenate([np.zeros(3 - b.size), b])
    return b / den[0], np.asarray(den) / den[0]


def loading_actuator(natural_frequency_hz: float, damping_ratio: float, dt: float):
    """ZOH-discretised M'' + 2 zeta wn M' + wn^2 M = wn^2 M_sp, states (M, M'/wn): (A_d, B_d)."""
    wn = 2.0 * np.pi * natural_frequency_hz
    a = np.array([[0.0, wn], [-wn, -2.0 * damping_ratio * wn]])
    b = np.array([[0.0], [wn]])
    ad, bd, *_ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method="zoh")
    return ad, bd[:, 0]
