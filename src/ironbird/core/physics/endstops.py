"""Mechanical endstops: functional saturations (section 5.2, Table 4, Figs. 11-12) or elastic
contacts (full level and above, ``layout.F_ELASTIC``).

Rigid (the paper's levels V8-V11): at an endstop the acceleration pushing further into it is
zeroed (Table 4), the speed integrator is hard-reset when the speed points into the stop and the
position integrator saturates at the limit.  Impact dynamics are neglected; the kinetic energy
lost in the reset is reported.

Elastic (full and above): past a stop at ``hi`` (or ``lo``) the body of inertia J meets a linear
spring-damper, the same law as the high-fidelity stops (``hifi.contact``, without its smoothing):

    penetration  d = pos - hi > 0   (or pos - lo < 0)                         [m or rad]
    force        F = -k d - b v      in contact, 0 outside                    [N or N*m]
    energy       k d^2 / 2 stored, b v^2 dissipated                          [J, W]

integrated semi-implicitly: the spring from the position at the start of the step, the damper
implicitly at the new speed,

    v1 = (v + dt (a - k d / J)) / (1 + dt b / J),     pos1 = pos + dt v1,

so the damper is unconditionally stable and the step is stable iff (derivation:
docs/model.md, "Elastic endstops")

    omega_c dt < 2 zeta + 2 sqrt(1 + zeta^2)  (>= 2),   omega_c = sqrt(k / J),  zeta = b / (2 J omega_c);

the parameter rule (``params.checks``) keeps the contact mode, coupled with the rod compliance,
at omega dt <= 1.  1 / (1 + dt b / J) is a coefficient (``den``), so the step has no division.
"""

from ironbird.core.jit import kernel


@kernel
def limit_acceleration(pos, acc, pos_min, pos_max):
    """Table 4: returns (transmitted acceleration, contact: +1 positive, -1 negative, 0 none)."""
    contact = 0
    if pos >= pos_max:
        contact = 1
        if acc > 0.0:
            acc = 0.0
    elif pos <= pos_min:
        contact = -1
        if acc < 0.0:
            acc = 0.0
    return acc, contact


@kernel
def saturate_motion(pos, vel, pos_min, pos_max):
    """Saturating position integrator with speed hard reset. Returns (pos, vel)."""
    if pos > pos_max:
        vel = min(vel, 0.0)
        pos = pos_max
    elif pos < pos_min:
        vel = max(vel, 0.0)
        pos = pos_min
    return pos, vel


@kernel
def integrate_with_stops(pos, vel, acc, dt, pos_min, pos_max, stops):
    """One semi-implicit Euler step of a degree of freedom, with its endstops when ``stops``:
    Table 4 on the acceleration, speed hard reset into a stop, saturating position.
    Returns (position, speed, in contact with a stop)."""
    contact = 0
    if stops:
        acc, contact = limit_acceleration(pos, acc, pos_min, pos_max)
    vel1 = vel + dt * acc
    if contact > 0 and vel1 > 0.0:
        vel1 = 0.0
    elif contact < 0 and vel1 < 0.0:
        vel1 = 0.0
    pos1 = pos + dt * vel1
    at_stop = False
    if stops:
        pos1, vel1 = saturate_motion(pos1, vel1, pos_min, pos_max)
        at_stop = contact != 0 or pos1 >= pos_max or pos1 <= pos_min
    return pos1, vel1, at_stop


@kernel
def penetration(pos, pos_min, pos_max):
    """Signed penetration into an elastic stop [m or rad]: pos - pos_max > 0 past the upper
    stop, pos - pos_min < 0 past the lower one, 0 between them."""
    if pos > pos_max:
        return pos - pos_max
    if pos < pos_min:
        return pos - pos_min
    return 0.0


@kernel
def integrate_elastic(pos, vel, acc, dt, pen, den):
    """One semi-implicit Euler step of a degree of freedom against an elastic stop.

    ``acc`` holds every acceleration including the stop spring's -k pen / J; ``pen`` the
    penetration at the start of the step; ``den`` = 1 / (1 + dt b / J).  In contact the damper
    acts implicitly at the new speed.  Returns (position, speed, in contact)."""
    vel1 = vel + dt * acc
    contact = pen != 0.0
    if contact:
        vel1 *= den
    return pos + dt * vel1, vel1, contact
