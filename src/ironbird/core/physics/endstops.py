"""Mechanical endstops as functional saturations (section 5.2, Table 4, Figs. 11-12).

At an endstop the acceleration pushing further into it is zeroed (Table 4), the speed integrator is
hard-reset when the speed points into the stop and the position integrator saturates at the
limit.  Impact dynamics are neglected; the kinetic energy lost in the reset is reported.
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
