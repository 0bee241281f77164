"""Ball screw: compliance between rotor and nut, smoothed load-dependent friction, smooth brake.

Two inertias instead of the real-time J_e: the rotor side J_r = share * J_e (rotor, coupling) and
the screw/nut side J_n = (1 - share) * J_e, joined by a torsional spring-damper that lumps the
axial compliance of screw shaft, bearings and balls: k_th = k_ax (lead / 2 pi)^2,
c_th = 2 zeta sqrt(k_th J_r J_n / (J_r + J_n)).

Friction (Table 3 with engineering parameters) acts at the screw/nut contact, on the nut-side
speed omega_n, with the downstream torque t_ds of the rod (and endstop) force.  The real-time
Karnopp model (``ironbird.core.physics.friction``) is replaced by a smooth law a variable-step solver can
integrate:

    M_+ , M_-  = |Table 3| for motion in + / - direction at load t_ds          (>= 0)
    M          = M_+ (1 + tanh(w/w_e))/2 + M_- (1 - tanh(w/w_e))/2
    T_f        = tanh(w / w_e) * M * (1 + (stiction - 1) exp(-(w/w_s)^2))

For |w| >> w_e the friction is exactly the real-time dynamic friction (Table 3); the Stribeck
term makes the breakaway torque stiction_ratio times the dynamic one at low speed, as the
Karnopp static limit does.  T_f always opposes the motion and is zero at rest (never propulsive);
sticking becomes a stiff viscous region of slope M / w_e.

The normally-closed brake on the rotor: T_b = e_b T_hold tanh(omega_m / w_b), with the
engagement e_b following the brake command through a first-order lag.
"""

import math

from ironbird.core.jit import python_error_kernel
from ironbird.core.physics.friction import MODE_STICK, dynamic_friction


@python_error_kernel
def screw_friction(w, t_ds, eta_d, eta_i, t_nld, t_ndb, stiction, w_eps, w_strib):
    """Smoothed Table 3 friction torque [N*m] at screw speed w; returns (T_f, mode)."""
    m_pos, mode_pos = dynamic_friction(1.0, t_ds, eta_d, eta_i, t_nld, t_ndb)
    m_neg, mode_neg = dynamic_friction(-1.0, t_ds, eta_d, eta_i, t_nld, t_ndb)
    m_neg = -m_neg
    th = math.tanh(w / w_eps)
    mag = 0.5 * (1.0 + th) * m_pos + 0.5 * (1.0 - th) * m_neg
    r = w / w_strib
    strib = 1.0 + (stiction - 1.0) * math.exp(-r * r)
    if abs(w) < 3.0 * w_eps:
        mode = MODE_STICK
    else:
        mode = mode_pos if w > 0.0 else mode_neg
    return th * mag * strib, mode


@python_error_kernel
def compliance_torque(twist, twist_rate, k_th, c_th):
    """Torque [N*m] the screw compliance transmits from rotor to nut, and its elastic energy."""
    return k_th * twist + c_th * twist_rate, 0.5 * k_th * twist * twist


@python_error_kernel
def brake_torque(w, engagement, t_hold, w_brake):
    """Smooth brake friction torque on the rotor [N*m] (same sign as w)."""
    return engagement * t_hold * math.tanh(w / w_brake)
