"""Nut/screw friction: modified Karnopp model with true sticking (paper section 4.2, Table 3, Fig. 10).

Torques are at the screw (motor shaft), N*m; speeds in rad/s.  ``t_ds`` is the downstream torque:
the torque the rod force creates at the screw, ``t_ds = F_r * lead / (2 pi)``, positive when it
opposes positive rotation.  With ``s = sign(omega)`` and ``tau = t_ds * s`` (the load component
that opposes the motion), Table 3 gives the dynamic friction torque ``T_fd`` (always returned with
the sign of the motion, so that it opposes it):

    opposing    tau > 0            T_fd = s * [(1/eta_d - 1) tau + T_NLD]
    aiding      tau < -T_NDB       T_fd = s * [(eta_i - 1) tau + T_NDB eta_i]
    transition  -T_NDB <= tau <= 0 T_fd = s * [T_NLD + (T_NLD/T_NDB - 1) tau]

The three branches join continuously (T_NLD at tau = 0, T_NDB at tau = -T_NDB).  In steady
motion the motor supplies ``t_ds/eta_d + T_NLD`` against an opposing load and receives
``eta_i (|t_ds| - T_NDB)`` from an aiding one (catalogue direct/indirect efficiencies).

Inside the Karnopp window ``|omega| < omega_0`` the screw is a sticking candidate.  The static
limit is the same Table 3 torque evaluated in the direction of the net active torque ``t_a``
(motor side minus load side), scaled by ``stiction_ratio``: a screw with no motor torque is
back-driven exactly when the load exceeds T_NDB, and driven when the motor torque exceeds
T_NLD.  While ``|t_a|`` stays below the limit the friction equals ``t_a`` (reactive, never
propulsive) and the speed is reset to zero; beyond it the screw breaks away with the limit
torque opposing ``t_a``.  The stick/slip test is done once per step, the branches are a nested
if (Fig. 10).
"""

from ironbird.core.jit import inline_kernel, kernel

MODE_STICK = 0
MODE_OPPOSING = 1
MODE_AIDING = 2
MODE_TRANSITION = 3


@kernel
def dynamic_friction(s, t_ds, eta_d, eta_i, t_nld, t_ndb):
    """Table 3 friction magnitude for motion in direction ``s`` (+1/-1): returns (T_f, mode)."""
    tau = t_ds * s
    if tau > 0.0:
        t_f = s * ((1.0 / eta_d - 1.0) * tau + t_nld)
        mode = MODE_OPPOSING
    elif tau < -t_ndb:
        t_f = s * ((eta_i - 1.0) * tau + t_ndb * eta_i)
        mode = MODE_AIDING
    else:
        t_f = s * (t_nld + (t_nld / t_ndb - 1.0) * tau)
        mode = MODE_TRANSITION
    return t_f, mode


@inline_kernel
def karnopp(omega, t_a, t_ds, omega0, eta_d, eta_i, t_nld, t_ndb, stiction, extra_coulomb, load_dependent):
    """Friction torque at the screw, Karnopp stick/slip with load-dependent friction.

    omega   rotor speed [rad/s];  t_a  net active torque without friction [N*m]
    t_ds    downstream (load) torque at the screw [N*m]
    extra_coulomb  a Coulomb torque acting with the screw friction (the engaged brake) [N*m]
    load_dependent  False: constant friction T_NLD (reference model, section 3.4)

    Returns (t_f, stick, mode): t_f opposes motion (or equals t_a when sticking); stick True
    means the caller must hold the speed at zero for this step.
    """
    # sliding: friction opposes the motion; inside the Karnopp window: static limit in the
    # direction of the net active torque
    sliding = omega >= omega0 or omega <= -omega0
    if sliding:
        s = 1.0 if omega > 0.0 else -1.0
    else:
        s = 1.0 if t_a >= 0.0 else -1.0
    if load_dependent:
        t_x, mode = dynamic_friction(s, t_ds, eta_d, eta_i, t_nld, t_ndb)
    else:
        t_x = s * t_nld
        mode = MODE_OPPOSING
    stick = False
    if sliding:
        t_f = t_x + s * extra_coulomb
    else:
        t_f = stiction * t_x + s * extra_coulomb
        if t_a * s <= t_f * s:
            t_f = t_a
            stick = True
            mode = MODE_STICK
    return t_f, stick, mode
