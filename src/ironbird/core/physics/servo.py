"""Simplified position servo for the surfaces a rig does not model in full (elevators, rudder,
landing gear, ...): a rate-limited first- or second-order position loop with a power-draw estimate.

Per servo (rows of 2-D arrays, like ``core.drivers.batch``):

* ``S`` float state  (``SV_*``): position, velocity, held valid inputs, energy drawn
* ``KS`` int64 counters (``SK_*``): steps, non-finite inputs, clamped inputs, rate-limited steps
* ``P`` parameters   (``SP_*``): order, natural frequency, damping, rate limit, stroke, power model
* ``U`` inputs       (``SU_*``): position command [m], load force [N] (positive opposes extension)
* ``Y`` outputs      (``SY_*``): position, velocity, electrical power, load force

First order:  v = (cmd - x) * wn, limited to +-rate_limit;  x += v dt.
Second order: a = wn^2 (cmd - x) - 2 zeta wn v;  v += a dt limited to +-rate_limit;  x += v dt
(semi-implicit Euler).  The stroke is a hard stop (position clamped, speed reset).

Power drawn: ``P = idle + max(F v, 0) / efficiency`` -- the mechanical power delivered against an
opposing load divided by an overall efficiency, plus a constant electronics/holding draw; aiding
loads are assumed dissipated (no regeneration).  An estimate for bus sizing, not a motor model.

Like the EMA step: no allocation, non-finite inputs keep their last valid value and the command is
clamped into the stroke; both are counted.
"""

import math

from ironbird.core.jit import kernel

SV_POS, SV_VEL, SV_CMD, SV_LOAD, SV_ENERGY = 0, 1, 2, 3, 4
N_SV_STATES = 5
SK_STEPS, SK_NONFINITE, SK_CLAMPED, SK_RATE = 0, 1, 2, 3
N_SV_KSTATES = 4
SERVO_KSTATE_NAMES = ("steps", "nonfinite_inputs", "clamped_inputs", "rate_limited_steps")
(SP_ORDER, SP_WN, SP_ZETA, SP_RATE, SP_MIN, SP_MAX, SP_ETA, SP_IDLE, SP_DT, SP_LOAD_MAX) = range(10)
N_SV_PARAMS = 10
SU_CMD, SU_LOAD = 0, 1
N_SV_INPUTS = 2
SY_POS, SY_VEL, SY_POWER, SY_LOAD = 0, 1, 2, 3
N_SV_OUTPUTS = 4


@kernel
def servo_step(s, ks, p, u, y):
    """One step of one servo."""
    dt = p[SP_DT]
    cmd = u[SU_CMD]
    if math.isfinite(cmd):
        lo = p[SP_MIN]
        hi = p[SP_MAX]
        if cmd < lo:
            cmd = lo
            ks[SK_CLAMPED] += 1
        elif cmd > hi:
            cmd = hi
            ks[SK_CLAMPED] += 1
        s[SV_CMD] = cmd
    else:
        ks[SK_NONFINITE] += 1
    load = u[SU_LOAD]
    if math.isfinite(load):
        lmax = p[SP_LOAD_MAX]
        if load > lmax:
            load = lmax
            ks[SK_CLAMPED] += 1
        elif load < -lmax:
            load = -lmax
            ks[SK_CLAMPED] += 1
        s[SV_LOAD] = load
    else:
        ks[SK_NONFINITE] += 1
    cmd = s[SV_CMD]
    load = s[SV_LOAD]
    x = s[SV_POS]
    v = s[SV_VEL]
    wn = p[SP_WN]
    rate = p[SP_RATE]
    if p[SP_ORDER] < 1.5:
        v = (cmd - x) * wn
    else:
        v += dt * (wn * wn * (cmd - x) - 2.0 * p[SP_ZETA] * wn * v)
    if v > rate:
        v = rate
        ks[SK_RATE] += 1
    elif v < -rate:
        v = -rate
        ks[SK_RATE] += 1
    x += dt * v
    if x > p[SP_MAX]:
        x = p[SP_MAX]
        v = 0.0
    elif x < p[SP_MIN]:
        x = p[SP_MIN]
        v = 0.0
    p_mech = load * v
    power = p[SP_IDLE] + (p_mech / p[SP_ETA] if p_mech > 0.0 else 0.0)
    s[SV_POS] = x
    s[SV_VEL] = v
    s[SV_ENERGY] += dt * power
    ks[SK_STEPS] += 1
    y[SY_POS] = x
    y[SY_VEL] = v
    y[SY_POWER] = power
    y[SY_LOAD] = load


@kernel
def servo_batch_step_n(S, KS, P, U, Y, n):
    """n steps of every servo (rows of the 2-D arrays) with held inputs."""
    for a in range(S.shape[0]):
        s = S[a]
        ks = KS[a]
        p = P[a]
        u = U[a]
        y = Y[a]
        for _ in range(n):
            servo_step(s, ks, p, u, y)
