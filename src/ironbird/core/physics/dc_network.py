"""The rig's HVDC network: one source, a bus capacitor, a brake chopper and a feeder per actuator.

Circuit (SI units: V, A, ohm, F, s, W, J)::

    V_s --[R_s]--+-- i_s (limited) --+---------+--[R_f,1]-- actuator 1 (draws P_1 at V_1)
                 source terminals     |         |
                                    C_bus    chopper    ...
                                      |     (R_ch when on)
                                     ---        |       +--[R_f,n]-- actuator n
                                                ---

* source: EMF ``V_s`` [V] behind ``R_s`` [ohm]; its current ``i_s = (V_s - v) / R_s`` is limited to
  ``[i_min, i_max]`` [A] (``i_min = -i_max`` for a source that sinks, 0 for one that cannot, e.g. a
  transformer-rectifier unit): in the limit it is a current source;
* bus capacitor ``C`` [F] at the bus voltage ``v`` [V] (the state);
* brake chopper: a resistor ``R_ch`` [ohm] switched across the bus with hysteresis: on when
  ``v >= V_on`` [V], off again when ``v <= V_off`` [V] (a chopper whose PWM is averaged over the
  step: the step's dissipation is ``v^2 / R_ch``);
* feeder a: resistance ``R_f,a`` [ohm] from the bus to actuator a's inverter, which draws its DC
  power ``P_a`` [W] (negative while it regenerates) at its terminal voltage ``V_a``:
  ``I_a = P_a / V_a``, ``V_a = v - R_f,a I_a``.

Discretisation at the rig step dt (12 kHz: 83.3 us)
    Step k of every actuator runs with ``V_a^k`` (its ``V_dc`` for that step) and gives ``P_a^k``;
    then the network takes ``I_a^k = P_a^k / V_a^k`` as the load of step k and integrates the bus
    node with backward Euler::

        C (v1 - v0) / dt = i_s(v1) - sum_a I_a^k - g_ch v1,     g_ch = 1/R_ch (on) or 0 (off)

    solved in closed form: ``v1 = (C/dt v0 + G_s V_s - I_L) / (C/dt + G_s + g_ch)`` with
    ``G_s = 1/R_s``; if the resulting ``i_s = G_s (V_s - v1)`` leaves ``[i_min, i_max]`` the source
    current is pinned at the limit and ``v1 = (C/dt v0 + i_lim - I_L) / (C/dt + g_ch)``.  The
    chopper state for the step is decided from ``v0`` (hysteresis).  Finally the terminal voltages
    of the next step are ``V_a^{k+1} = v1 - R_f,a I_a^k`` (never below ``V_floor``, counted).

Stability at 12 kHz
    The bus node is linear in v1 and implicit: its amplification per step is
    ``1 / (1 + dt/tau)`` with ``tau = C / (G_s + g_ch)`` (or ``C / g_ch`` in the current limit),
    in (0, 1) for every tau > 0 -- unconditionally stable and without the sign flip of explicit
    Euler (which needs dt < 2 tau: a 1 mF bus behind 50 mohm has tau = 50 us < dt).  The loads are
    explicit (one step behind, like an inverter that samples V_dc once per control period); a
    constant-power load feeds back through its incremental conductance ``-P/V^2``: the coupled
    loop is stable for ``sum_a P_a / V_a^2 < C/dt + G_s`` (bus) and ``R_f,a P_a / V_a^2 < 1``
    (feeder).  For the half wing (P < 20 kW at 270 V: 0.27 S against C/dt + G_s = 24 + 20 S; a
    50 mohm feeder at 5 kW: 0.003) the margins are two orders of magnitude.

Energies (accumulated in the state vector; the rig-level balance of ``tests/rt``)
    ``E_src = sum v1 i_s dt`` (at the source terminals), ``E_load = sum_a sum P_a dt`` (what the
    actuators' ``e_dc`` integrate), ``E_feed = sum_a sum R_f,a I_a^2 dt``,
    ``E_ch = sum g_ch v1^2 dt``, ``E_cap = C v^2 / 2``.  Backward Euler makes
    ``C (v1 - v0) v1 = dE_cap + C (v1 - v0)^2 / 2``, and the loads see V_a^k rather than
    ``v1 - R_f I_a^k``: ``E_src = E_load + E_feed + E_ch + dE_cap`` holds up to these two
    discretisation terms, of the order of ``dv^2`` per step (well below 0.1 % of the throughput
    at 12 kHz).  ``E_emf = sum V_s i_s dt`` and ``E_rs = sum R_s i_s^2 dt`` (the source's own
    loss) are kept beside them.
"""

import math

from ironbird.core.jit import inline_kernel, kernel

# parameters (NP)
(
    NP_VS,  # source EMF [V]
    NP_RS,  # source resistance [ohm]
    NP_GS,  # 1 / R_s [S]
    NP_IMAX,  # source current limit (delivering) [A]
    NP_IMIN,  # most negative source current [A] (-i_max, or 0: cannot sink)
    NP_C,  # bus capacitance [F]
    NP_CDT,  # C / dt [S]
    NP_VON,  # chopper on threshold [V]
    NP_VOFF,  # chopper off threshold [V]
    NP_GCH,  # chopper conductance when on [S] (0: no chopper)
    NP_DT,  # step [s]
    NP_VFLOOR,  # lowest terminal voltage handed to an inverter [V]
) = range(12)
N_NP = 12

# state and accumulators (NS)
(
    NS_V,  # bus voltage [V]
    NS_CH,  # chopper on (1) / off (0)
    NS_E_SRC,  # energy delivered at the source terminals [J]
    NS_E_EMF,  # energy of the source EMF [J]
    NS_E_RS,  # loss in the source resistance [J]
    NS_E_FEED,  # loss in the feeders [J]
    NS_E_CH,  # energy dissipated by the chopper [J]
    NS_E_LOAD,  # sum of the actuators' DC energy [J]
    NS_E_REGEN,  # energy returned by regenerating actuators (sum of -P_a dt where P_a < 0) [J]
    NS_E_CAP0,  # capacitor energy at the start [J]
    NS_V_MIN,  # lowest bus voltage [V]
    NS_V_MAX,  # highest bus voltage [V]
    NS_P_SRC_MAX,  # peak source power [W]
    NS_P_LOAD_MAX,  # peak total actuator power [W]
    NS_P_LOAD_MIN,  # most negative total actuator power (peak regeneration) [W]
    NS_P_CH_MAX,  # peak chopper power [W]
    NS_STEPS,  # network steps
    NS_LIMIT_STEPS,  # steps with the source at its current limit i_max
    NS_CH_STEPS,  # steps with the chopper on
    NS_FLOOR_STEPS,  # steps with a terminal voltage held at V_floor
    NS_SINK_STEPS,  # steps with the source at i_min (for a source that cannot sink: blocking)
) = range(21)
N_NS = 21

# outputs of the last step (NY)
(
    NY_V,  # bus voltage [V]
    NY_IS,  # source current [A]
    NY_PS,  # source power at its terminals [W]
    NY_PCH,  # chopper power [W]
    NY_PLOAD,  # total actuator DC power [W]
    NY_ILOAD,  # total feeder current [A]
    NY_LIMIT,  # source current limited: +1 at i_max, -1 at i_min, 0 free
    NY_CH,  # chopper on
) = range(8)
N_NY = 8

# per-actuator supply constants (rows of KV): the coefficients that scale with V_dc
KV_MOD, KV_TDEAD, KV_FPWM, KV_VF, KV_FWSHARE, KV_FW = range(6)
N_KV = 6
NO_FIELD_WEAKENING = 1e300  # sim.coefficients: the v_fw of a controller without field weakening


@inline_kernel
def supply_coefficients(v, kv):
    """The supply coefficients of an inverter at DC voltage v [V] (the formulas and the operand
    order of ``sim.coefficients``): v_dc, 1/v_dc, the voltage limit ``m v / sqrt 3``, the leg
    error ``v t_d f_pwm + V_f`` and its device share ``V_f / v_err``, the field-weakening
    threshold ``share m v / sqrt 3`` (1e300 without field weakening)."""
    v_err = v * kv[KV_TDEAD] * kv[KV_FPWM] + kv[KV_VF]
    share = kv[KV_VF] / v_err if v_err > 0.0 else 0.0
    v_fw = kv[KV_FWSHARE] * kv[KV_MOD] * v / math.sqrt(3.0) if kv[KV_FW] != 0.0 else NO_FIELD_WEAKENING
    return v, 1.0 / v, kv[KV_MOD] * v / math.sqrt(3.0), v_err, share, v_fw


@kernel
def network_reset(NP, NS, NY, RF, VT, IA):
    """Steady state at no load: the bus and every terminal at V_s, chopper off, energies 0."""
    v = NP[NP_VS]
    for i in range(NS.shape[0]):
        NS[i] = 0.0
    for i in range(NY.shape[0]):
        NY[i] = 0.0
    NS[NS_V] = v
    NS[NS_E_CAP0] = 0.5 * NP[NP_C] * v * v
    NS[NS_V_MIN] = v
    NS[NS_V_MAX] = v
    NY[NY_V] = v
    for a in range(VT.shape[0]):
        VT[a] = v
        IA[a] = 0.0


@kernel
def network_step(NP, NS, NY, RF, P, VT, IA, n):
    """One step: loads ``P[0:n]`` [W] drawn at the terminal voltages ``VT`` of this step; updates
    the bus, the energies, the outputs, the feeder currents ``IA`` [A] and the terminal voltages
    ``VT`` of the next step (see the module text)."""
    dt = NP[NP_DT]
    i_load = 0.0
    p_load = 0.0
    e_feed = 0.0
    e_regen = 0.0
    for a in range(n):
        i = P[a] / VT[a]
        IA[a] = i
        i_load += i
        p_load += P[a]
        e_feed += RF[a] * i * i
        if P[a] < 0.0:
            e_regen -= P[a]
    v0 = NS[NS_V]
    # chopper hysteresis, decided from the bus voltage at the start of the step
    if NP[NP_GCH] > 0.0:
        if v0 >= NP[NP_VON]:
            NS[NS_CH] = 1.0
        elif v0 <= NP[NP_VOFF]:
            NS[NS_CH] = 0.0
    g = NP[NP_GCH] if NS[NS_CH] != 0.0 else 0.0
    cdt = NP[NP_CDT]
    gs = NP[NP_GS]
    v1 = (cdt * v0 + gs * NP[NP_VS] - i_load) / (cdt + gs + g)
    i_s = gs * (NP[NP_VS] - v1)
    lim = 0.0
    if i_s > NP[NP_IMAX]:
        i_s = NP[NP_IMAX]
        lim = 1.0
    elif i_s < NP[NP_IMIN]:
        i_s = NP[NP_IMIN]
        lim = -1.0
    if lim != 0.0:
        v1 = (cdt * v0 + i_s - i_load) / (cdt + g)
    floor = NP[NP_VFLOOR]
    floored = 0
    for a in range(n):
        vt = v1 - RF[a] * IA[a]
        if not vt >= floor:  # also NaN
            vt = floor
            floored = 1
        VT[a] = vt
    p_ch = g * v1 * v1
    p_s = v1 * i_s
    NS[NS_V] = v1
    NS[NS_E_SRC] += p_s * dt
    NS[NS_E_EMF] += NP[NP_VS] * i_s * dt
    NS[NS_E_RS] += NP[NP_RS] * i_s * i_s * dt
    NS[NS_E_FEED] += e_feed * dt
    NS[NS_E_CH] += p_ch * dt
    NS[NS_E_LOAD] += p_load * dt
    NS[NS_E_REGEN] += e_regen * dt
    if v1 < NS[NS_V_MIN]:
        NS[NS_V_MIN] = v1
    if v1 > NS[NS_V_MAX]:
        NS[NS_V_MAX] = v1
    if p_s > NS[NS_P_SRC_MAX]:
        NS[NS_P_SRC_MAX] = p_s
    if p_load > NS[NS_P_LOAD_MAX]:
        NS[NS_P_LOAD_MAX] = p_load
    if p_load < NS[NS_P_LOAD_MIN]:
        NS[NS_P_LOAD_MIN] = p_load
    if p_ch > NS[NS_P_CH_MAX]:
        NS[NS_P_CH_MAX] = p_ch
    NS[NS_STEPS] += 1.0
    if lim > 0.0:
        NS[NS_LIMIT_STEPS] += 1.0
    elif lim < 0.0:
        NS[NS_SINK_STEPS] += 1.0
    if g > 0.0:
        NS[NS_CH_STEPS] += 1.0
    NS[NS_FLOOR_STEPS] += floored
    NY[NY_V] = v1
    NY[NY_IS] = i_s
    NY[NY_PS] = p_s
    NY[NY_PCH] = p_ch
    NY[NY_PLOAD] = p_load
    NY[NY_ILOAD] = i_load
    NY[NY_LIMIT] = lim
    NY[NY_CH] = 1.0 if g > 0.0 else 0.0


@kernel
def network_run(NP, NS, NY, RF, VT, IA, loads, as_current, P, out_v, out_vt):
    """Steps with prescribed loads, row k of ``loads`` per actuator at step k: DC powers [W], or
    with ``as_current`` currents [A] (the power of step k is then ``I V_a^k``).  The bus voltage
    after each step goes to ``out_v``, actuator 0's next terminal voltage to ``out_vt`` (tests of
    the network alone against hand calculations).  ``P`` is scratch (one entry per actuator)."""
    n = loads.shape[1]
    for k in range(loads.shape[0]):
        for a in range(n):
            P[a] = loads[k, a] * VT[a] if as_current else loads[k, a]
        network_step(NP, NS, NY, RF, P, VT, IA, n)
        out_v[k] = NS[NS_V]
        out_vt[k] = VT[0]
