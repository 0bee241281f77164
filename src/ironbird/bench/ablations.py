"""Variants of model parts for the section-4 ablations of ``ironbird bench`` (never used by the step).

* ``karnopp_masked``: the screw friction of ``core.physics.friction.karnopp`` written like the paper's
  first implementation (Figure 9): the static limit and all three dynamic branches (opposing,
  aiding, transition) are computed every call, the slip condition is evaluated several times,
  and the result is a sum of branches multiplied by 0/1 masks.  It returns the same numbers as
  the nested-if version (Figure 10) -- tests/bench/test_ablations.py checks it on a trace.
* ``friction_trace_*``: friction alone over a recorded input trace, timed with the cycle counter.
* ``ode_trace_euler`` / ``ode_trace_rk4``: the electrical + mechanical ODE subset (q-axis
  current, rotor speed, rotor angle of the DC-equivalent motor; no friction, constraints or
  controllers) integrated with discrete forward Euler (what the step does) or with classic RK4
  (what a continuous-time solver at the same fixed step would cost), driven by a recorded voltage
  and load-torque trace.  This compares the cost of the integration scheme on a 3-state subset,
  not of the whole model.

Trace columns (``TR_*``): rotor speed, net active torque, downstream torque, extra Coulomb
(brake) torque, direct and indirect efficiency; q voltage and load torque for the ODE.
"""

from ironbird.core.clock import read_cycles
from ironbird.core.jit import kernel
from ironbird.core.physics.friction import karnopp

TR_OMEGA, TR_TA, TR_TDS, TR_EXTRA, TR_ETAD, TR_ETAI, TR_VQ, TR_TLOAD = range(8)
N_TRACE = 8


@kernel
def karnopp_masked(
    omega, t_a, t_ds, omega0, eta_d, eta_i, t_nld, t_ndb, stiction, extra_coulomb, load_dependent
):
    """Figure 9 style: every branch evaluated, combined with masks. Returns (t_f, stick, mode)."""
    ld = 1.0 if load_dependent else 0.0
    # slip condition, evaluated where each block needs it (as in the first block diagram)
    slip_dyn = 1.0 if (omega >= omega0 or omega <= -omega0) else 0.0
    s_d = 1.0 if omega > 0.0 else -1.0
    s_s = 1.0 if t_a >= 0.0 else -1.0
    # dynamic friction: three Table 3 rows in the direction of motion
    tau_d = t_ds * s_d
    f_opp = s_d * ((1.0 / eta_d - 1.0) * tau_d + t_nld)
    f_aid = s_d * ((eta_i - 1.0) * tau_d + t_ndb * eta_i)
    f_tr = s_d * (t_nld + (t_nld / t_ndb - 1.0) * tau_d)
    m_opp = 1.0 if tau_d > 0.0 else 0.0
    m_aid = 1.0 if tau_d < -t_ndb else 0.0
    m_tr = 1.0 - m_opp - m_aid
    f_dyn = ld * (m_opp * f_opp + m_aid * f_aid + m_tr * f_tr) + (1.0 - ld) * (s_d * t_nld)
    f_dyn = f_dyn + s_d * extra_coulomb
    mode_dyn = ld * (m_opp * 1.0 + m_aid * 2.0 + m_tr * 3.0) + (1.0 - ld) * 1.0
    # static limit: the same three rows in the direction of the net active torque
    tau_s = t_ds * s_s
    g_opp = s_s * ((1.0 / eta_d - 1.0) * tau_s + t_nld)
    g_aid = s_s * ((eta_i - 1.0) * tau_s + t_ndb * eta_i)
    g_tr = s_s * (t_nld + (t_nld / t_ndb - 1.0) * tau_s)
    n_opp = 1.0 if tau_s > 0.0 else 0.0
    n_aid = 1.0 if tau_s < -t_ndb else 0.0
    n_tr = 1.0 - n_opp - n_aid
    f_lim = ld * (n_opp * g_opp + n_aid * g_aid + n_tr * g_tr) + (1.0 - ld) * (s_s * t_nld)
    f_lim = stiction * f_lim + s_s * extra_coulomb
    mode_lim = ld * (n_opp * 1.0 + n_aid * 2.0 + n_tr * 3.0) + (1.0 - ld) * 1.0
    # stick/slip logic, evaluated again for each contribution
    in_window = 1.0 - (1.0 if (omega >= omega0 or omega <= -omega0) else 0.0)
    holds = 1.0 if t_a * s_s <= f_lim * s_s else 0.0
    stick = in_window * holds
    breakaway = in_window * (1.0 - holds)
    t_f = slip_dyn * f_dyn + stick * t_a + breakaway * f_lim
    mode = slip_dyn * mode_dyn + breakaway * mode_lim  # stick contributes mode 0
    return t_f, stick > 0.5, int(mode + 0.5)


@kernel
def friction_trace_nested(trace, omega0, t_nld, t_ndb, stiction, load_dependent, out):
    """Nested-if friction (the step's) over every trace row; out[k] = t_f. Returns ticks."""
    t0 = read_cycles()
    for k in range(trace.shape[0]):
        r = trace[k]
        t_f, stick, mode = karnopp(
            r[TR_OMEGA],
            r[TR_TA],
            r[TR_TDS],
            omega0,
            r[TR_ETAD],
            r[TR_ETAI],
            t_nld,
            t_ndb,
            stiction,
            r[TR_EXTRA],
            load_dependent,
        )
        out[k] = t_f + (1e-300 * mode if stick else 0.0)
    return read_cycles() - t0


@kernel
def friction_trace_masked(trace, omega0, t_nld, t_ndb, stiction, load_dependent, out):
    """Masked friction over every trace row; out[k] = t_f. Returns ticks."""
    t0 = read_cycles()
    for k in range(trace.shape[0]):
        r = trace[k]
        t_f, stick, mode = karnopp_masked(
            r[TR_OMEGA],
            r[TR_TA],
            r[TR_TDS],
            omega0,
            r[TR_ETAD],
            r[TR_ETAI],
            t_nld,
            t_ndb,
            stiction,
            r[TR_EXTRA],
            load_dependent,
        )
        out[k] = t_f + (1e-300 * mode if stick else 0.0)
    return read_cycles() - t0


@kernel
def friction_trace_compare(trace, omega0, t_nld, t_ndb, stiction, load_dependent):
    """Number of trace rows where the masked and nested versions disagree (t_f, stick or mode)."""
    bad = 0
    for k in range(trace.shape[0]):
        r = trace[k]
        a = karnopp(
            r[TR_OMEGA],
            r[TR_TA],
            r[TR_TDS],
            omega0,
            r[TR_ETAD],
            r[TR_ETAI],
            t_nld,
            t_ndb,
            stiction,
            r[TR_EXTRA],
            load_dependent,
        )
        b = karnopp_masked(
            r[TR_OMEGA],
            r[TR_TA],
            r[TR_TDS],
            omega0,
            r[TR_ETAD],
            r[TR_ETAI],
            t_nld,
            t_ndb,
            stiction,
            r[TR_EXTRA],
            load_dependent,
        )
        if a[0] != b[0] or a[1] != b[1] or a[2] != b[2]:
            bad += 1
    return bad


# ---- integration scheme on the electrical + mechanical subset ------------------------------------------
@kernel
def _ode(i, w, v, t_load, r, inv_l, kt, ke, inv_j):
    """(di/dt, dw/dt, dtheta/dt) of the DC-equivalent motor with a rotor inertia."""
    return (v - r * i - ke * w) * inv_l, (kt * i - t_load) * inv_j, w


@kernel
def ode_trace_euler(trace, dt, r, l, kt, ke, j, state):
    """Forward Euler over the trace (one derivative per step); state = [i, w, theta] in/out."""
    inv_l = 1.0 / l
    inv_j = 1.0 / j
    i = state[0]
    w = state[1]
    th = state[2]
    t0 = read_cycles()
    for k in range(trace.shape[0]):
        v = trace[k, TR_VQ]
        tl = trace[k, TR_TLOAD]
        di, dw, dth = _ode(i, w, v, tl, r, inv_l, kt, ke, inv_j)
        i += dt * di
        w += dt * dw
        th += dt * dth
    t1 = read_cycles()
    state[0] = i
    state[1] = w
    state[2] = th
    return t1 - t0


@kernel
def ode_trace_rk4(trace, dt, r, l, kt, ke, j, state):
    """Classic RK4 over the trace (four derivatives per step, inputs held over the step)."""
    inv_l = 1.0 / l
    inv_j = 1.0 / j
    i = state[0]
    w = state[1]
    th = state[2]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    t0 = read_cycles()
    for k in range(trace.shape[0]):
        v = trace[k, TR_VQ]
        tl = trace[k, TR_TLOAD]
        a1, b1, c1 = _ode(i, w, v, tl, r, inv_l, kt, ke, inv_j)
        a2, b2, c2 = _ode(i + h2 * a1, w + h2 * b1, v, tl, r, inv_l, kt, ke, inv_j)
        a3, b3, c3 = _ode(i + h2 * a2, w + h2 * b2, v, tl, r, inv_l, kt, ke, inv_j)
        a4, b4, c4 = _ode(i + dt * a3, w + dt * b3, v, tl, r, inv_l, kt, ke, inv_j)
        i += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        w += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        th += h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    t1 = read_cycles()
    state[0] = i
    state[1] = w
    state[2] = th
    return t1 - t0
