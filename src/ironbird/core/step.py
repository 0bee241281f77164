"""The assembled real-time step: controller -> inverter -> motor -> screw/friction -> rod/compliance
-> surface -> sensors -> energy, at a fixed step dt (12 kHz) with discrete forward-Euler integrators
(section 4.3).

Integration: electrical states (currents, filters, temperatures) are forward-Euler.  Each
mechanical degree of freedom (rotor, surface) updates its speed from the torques of the current
step and then its position from the new speed (semi-implicit Euler, the usual real-time choice:
still explicit, but it keeps the undamped structural mode bounded).  Functional constraints --
Karnopp sticking, the engaged brake, endstops, a blocked or speed-imposed rotor -- reset the speed
integrators as the paper does (sections 4.2, 5.2, 5.3).  From the full level on (``F_ELASTIC``) the
endstops are elastic instead: a spring-damper past each stop, the spring explicit and the damper
implicit (``physics.endstops.integrate_elastic``, stable for omega_c dt < 2 at any damping), and the
rod compliance k_t is in series with the screw's axial compliance (coefficients C_KT, C_BT and the
stop coefficients from ``sim.coefficients.drivetrain``; docs/model.md).

The fidelity level is a set of runtime flags ``fl`` (``layout.F_*``), constant during a run, so the
branches they guard are perfectly predicted and a disabled feature costs a compare per step; there
is one compiled variant for all levels.

Energy: every step adds the energy of each loss, of the DC source and of the external loads to
integrators in ``x``; kinetic energies use the mean speed of the step so that a speed reset shows up
as the energy a constraint absorbed.  ``stored_energy`` gives the kinetic, magnetic, elastic and
cogging energy of a state, so that  E_dc = losses + delta(stored) + W_load  holds up to the
integration error of forward Euler.

The step never allocates, never raises and has no loop without a fixed bound.  Non-finite inputs
keep their last valid value, out-of-range inputs are clamped; both are counted in ``ks``.  A state
that turns non-finite anyway (a diverging parameter set, a corrupted state) is caught by ``guard``,
which the drivers apply to the outputs that leave the model.
"""

import math

from ironbird.core import layout as L
from ironbird.core.jit import kernel
from ironbird.core.physics.controller import biquad
from ironbird.core.physics.eacu import (
    cascade,
    current_demand,
    current_integrate,
    limit_current,
    sample_clock,
    speed_feedback,
)
from ironbird.core.physics.endstops import integrate_elastic, integrate_with_stops, penetration
from ironbird.core.physics.faults import (
    common_node_current,
    eccentricity_flux,
    eccentricity_zero_flux_rate,
    open_switch_correction,
    tts_gains,
    tts_growth_rate,
)
from ironbird.core.physics.friction import karnopp
from ironbird.core.physics.inverter import (
    ONE_THIRD,
    dc_power,
    dead_time_dq,
    leg_error_third,
    limit_circle,
    stator_hold,
)
from ironbird.core.physics.kinematics import compliance_force, lever_arm_exact, linkage_poly
from ironbird.core.physics.loading import loader_step
from ironbird.core.physics.motor import (
    cogging,
    dq_derivatives,
    dq_trapezoid_rates,
    inverse_park,
    park,
    torque,
)
from ironbird.core.physics.sensors import prbs_next, quantize
from ironbird.core.physics.surface import pivot_friction
from ironbird.core.physics.thermal import (
    stator_derivatives,
    temperature_factor,
    thermal_derivatives,
    viscosity_step,
)
from ironbird.core.trig import sincos


@kernel
def _sanitize_inputs(x, ks, u, c):
    """Copy valid inputs into the held-input slots of x; NaN/inf keep the last value, values out
    of range are clamped.  Returns True if any input was rejected or clamped."""
    rejected = False
    for i in range(L.N_INPUTS):
        v = u[i]
        lo = c[L.C_IN_LO + i]
        hi = c[L.C_IN_HI + i]
        if v >= lo and v <= hi:  # the common case; NaN fails both comparisons
            x[L.S_U0 + i] = v
            continue
        rejected = True
        if not math.isfinite(v):
            ks[L.K_NONFINITE] += 1
            continue
        ks[L.K_CLAMPED] += 1
        x[L.S_U0 + i] = lo if v < lo else hi
    return rejected


@kernel
def _kinematics(x, c, poly):
    """Lever arm and kinematic rod-end position at the current surface angle."""
    beta = x[L.S_BETA_S]
    if poly:
        return linkage_poly(beta, c[L.C_P1], c[L.C_P2], c[L.C_P3], c[L.C_P4], c[L.C_BETA_LO], c[L.C_BETA_HI])
    return lever_arm_exact(beta, c[L.C_ES], c[L.C_RS], c[L.C_BETA0]), x[L.S_XS]


@kernel
def states_finite(x):
    """True if the float states x[i], i < S_U0 (every integrated, filtered and accumulated
    quantity) are all finite.  v - v is 0 for a finite v and NaN for inf or NaN, so one sum
    decides (no overflow, unlike a sum of the values); four partial sums over contiguous states
    let LLVM pack the loads and subtractions into vector instructions."""
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    for i in range(0, L.S_U0, 4):
        v0 = x[i]
        v1 = x[i + 1]
        v2 = x[i + 2]
        v3 = x[i + 3]
        a0 += v0 - v0
        a1 += v1 - v1
        a2 += v2 - v2
        a3 += v3 - v3
    return (a0 + a1) + (a2 + a3) == 0.0


@kernel
def safe_state(x, base, stride, t_amb, theta0, beta0, xs0):
    """The last line of defence after a state turned non-finite: the drive restarts from rest at
    the positions of the start of the step (theta0, beta0, xs0: rotor angle, surface angle and
    kinematic rod position; zero where not finite).  Currents, speeds, controller integrators,
    filters and demands go to zero; every other state keeps its value if finite and goes to zero
    otherwise, temperatures to ambient."""
    for i in range(L.S_U0):
        k = base + i * stride
        v = x[k]
        if i == L.S_THETA_M:
            x[k] = theta0 if math.isfinite(theta0) else 0.0
        elif i == L.S_BETA_S:
            x[k] = beta0 if math.isfinite(beta0) else 0.0
        elif i == L.S_XS:
            x[k] = xs0 if math.isfinite(xs0) else 0.0
        elif (
            i in (L.S_ID, L.S_IQ, L.S_OMEGA_M, L.S_OMEGA_S)
            or L.S_INT_POS <= i <= L.S_SM1
            or L.S_SPD_CMD <= i <= L.S_IQ_CMD
            or L.S_IA_F <= i <= L.S_IC_F
            or L.S_RDC1 <= i <= L.S_RDC2
            or i == L.S_I0Z
        ):
            x[k] = 0.0
        elif not math.isfinite(v):
            if L.S_TW <= i <= L.S_TP or i == L.S_TM or i == L.S_TS:
                x[k] = t_amb
            else:  # the lubricant viscosity ratio restarts at its reference value
                x[k] = 1.0 if i == L.S_VISC else 0.0


@kernel
def guard(x, ks, y, c, theta0, beta0, xs0):
    """The last line of defence, applied by the drivers (``core.drivers``) after the steps whose
    outputs leave the model: after every step of an offline run, after every frame of ``step_n``
    (the real-time frame, the FMU step), so that its cost is paid once per frame there.  If a
    state is not finite, the actuator goes to its safe state (``safe_state``, at the positions
    theta0, beta0, xs0 from before those steps), the reset is counted, every non-finite output
    is replaced by 0 and the status word carries ``ST_RESET``.  Returns True on a reset."""
    reset = not states_finite(x)
    if reset:
        safe_state(x, 0, 1, c[L.C_TAMB], theta0, beta0, xs0)
        ks[L.K_RESET] += 1
        for i in range(L.N_OUTPUTS):
            if not math.isfinite(y[i]):
                y[i] = 0.0
        y[L.Y_STATUS] = float(int(y[L.Y_STATUS]) | L.ST_RESET)
    return reset


@kernel
def stored_energy(x, c, fl):
    """Kinetic + magnetic + elastic (compliance and, at F_ELASTIC, the stops' k d^2 / 2) + cogging
    potential energy [J] of state x."""
    w = x[L.S_OMEGA_M]
    ws = x[L.S_OMEGA_S]
    e = 0.5 * c[L.C_JE] * w * w + 0.5 * c[L.C_JS] * ws * ws
    e += 0.75 * (c[L.C_LD] * x[L.S_ID] * x[L.S_ID] + c[L.C_LQ] * x[L.S_IQ] * x[L.S_IQ])
    e += 1.5 * c[L.C_LQ] * x[L.S_I0Z] * x[L.S_I0Z]  # zero sequence: L_0 = L_q (no mutual coupling)
    _la, x_s = _kinematics(x, c, fl[L.F_POLY] != 0)
    half_gap = 0.5 * x[L.S_BACKLASH] if fl[L.F_STOPS] != 0 else 0.0
    x_r = x[L.S_THETA_M] * c[L.C_LEADK]
    _, e_el, _ = compliance_force(x_r - x_s, 0.0, half_gap, c[L.C_KT], 0.0)
    # leapfrog elastic energy k e_n e_(n-1) / 2: the energy the semi-implicit Euler update of the
    # two inertias conserves exactly, so the balance shows losses rather than integrator ripple
    e += 0.5 * c[L.C_KT] * e_el * x[L.S_EL_PREV]
    if fl[L.F_ELASTIC] != 0:  # elastic endstops: k d^2 / 2 of the rod stop and the surface stop
        d_r = penetration(x[L.S_THETA_M], c[L.C_THMIN], c[L.C_THMAX])
        d_s = penetration(x[L.S_BETA_S], c[L.C_BSMIN], c[L.C_BSMAX])
        e += 0.5 * (c[L.C_KSTOP_R] * d_r * d_r + c[L.C_KSTOP_S] * d_s * d_s)
    if fl[L.F_DQ] != 0 and c[L.C_TCOG] > 0.0:
        _, u_cog = cogging(x[L.S_THETA_M], c[L.C_TCOG], c[L.C_NCOG])
        e += u_cog
    return e


@kernel
def step(x, ks, u, c, fl, y):
    """Advance one actuator by one step dt. Writes the outputs of the step into y."""
    dt = c[L.C_DT]
    status = 0
    if _sanitize_inputs(x, ks, u, c):
        status |= L.ST_INPUT

    poly = fl[L.F_POLY] != 0
    loaddep = fl[L.F_LOADDEP] != 0
    stops = fl[L.F_STOPS] != 0
    sampled = fl[L.F_SAMPLED] != 0
    dq = fl[L.F_DQ] != 0
    abc = fl[L.F_ABC] != 0
    elastic = fl[L.F_ELASTIC] != 0

    # multi-rate sampling as step countdowns (no division in the step)
    pos_tick, spd_tick = sample_clock(x, L.S_EACU, ks, L.K_EACU, c, x[L.S_U0 + L.IN_POSITION_CMD], sampled)

    mode = int(x[L.S_U0 + L.IN_MODE] + 0.5)
    rotor = int(x[L.S_U0 + L.IN_ROTOR_CONDITION] + 0.5)
    brake = stops and x[L.S_U0 + L.IN_BRAKE_RELEASE] < 0.5
    # thermal feedback (core.physics.thermal): skipped, at one compare, while all its
    # coefficients are 0 (then every factor below would be exactly 1.0 anyway)
    tfb = c[L.C_TFB] != 0.0
    flux_scale = 1.0 - x[L.S_U0 + L.IN_MAGNET_DEGRADATION]  # EMDMD
    r_cu = c[L.C_R]
    t_nld = c[L.C_TNLD]
    t_ndb = c[L.C_TNDB]
    if tfb:  # the magnet temperature; the copper resistance at the winding temperature; the
        # lubricant's drag at the screw temperature (the no-load torques scale with its viscosity)
        flux_scale = flux_scale * temperature_factor(c[L.C_ALPHA_BR], x[L.S_TM], c[L.C_TREF])
        r_cu = r_cu * temperature_factor(c[L.C_ALPHA_CU], x[L.S_TW], c[L.C_TREF])
        t_nld = t_nld * x[L.S_VISC]
        t_ndb = t_ndb * x[L.S_VISC]
    psi = c[L.C_PSI] * flux_scale
    eff = 1.0 - x[L.S_U0 + L.IN_EFFICIENCY_LOSS]  # MTEL
    bk_fault = int(x[L.S_U0 + L.IN_BACKLASH_FAULT] + 0.5) if stops else 0
    eta_d = c[L.C_ETAD] * eff
    eta_i = c[L.C_ETAI] * eff
    lead_k = c[L.C_LEADK]
    p = c[L.C_P]

    # ---- imposed rotor conditions act on the state before the step (current-loop test rig) ----
    j_e = c[L.C_JE]
    w = x[L.S_OMEGA_M]
    if rotor != L.ROTOR_FREE:
        w_imp = 0.0 if rotor == L.ROTOR_BLOCKED else x[L.S_U0 + L.IN_IMPOSED_SPEED]
        x[L.S_E_LOAD] -= 0.5 * j_e * (w_imp * w_imp - w * w)
        w = w_imp
        x[L.S_OMEGA_M] = w
    th = x[L.S_THETA_M]
    i_d = x[L.S_ID] if dq else 0.0
    i_q = x[L.S_IQ]
    beta = x[L.S_BETA_S]
    ws = x[L.S_OMEGA_S]

    # ---- rod / surface kinematics and compliance --------------------------------------------
    la, x_s = _kinematics(x, c, poly)
    if beta < c[L.C_BETA_LO] or beta > c[L.C_BETA_HI]:
        ks[L.K_LINKAGE] += 1
        status |= L.ST_LINKAGE
    x_r = th * lead_k
    v_r = w * lead_k
    v_s = la * ws
    half_gap = 0.5 * x[L.S_BACKLASH] if stops else 0.0
    f_rod, e_el, f_damp = compliance_force(x_r - x_s, v_r - v_s, half_gap, c[L.C_KT], c[L.C_BT])
    x[L.S_EL_PREV] = e_el
    t_ds = f_rod * lead_k

    # ---- sensors ------------------------------------------------------------------------------
    th_e = p * th
    cos_e = 1.0
    sin_e = 0.0
    if dq:
        sin_e, cos_e = sincos(th_e)
    # ---- failure modes on the electrical side (full level; nothing is evaluated when off) -----
    i0 = 0.0
    dp_fault = 0.0
    node = False  # EMTTS: the common node connected, a path for the zero-sequence current
    i_z = 0.0
    psi_d = psi
    psi_q = 0.0
    dpsi_d = 0.0
    dpsi_q = 0.0
    dpsi_0 = 0.0  # d psi_0 / d theta_e [Wb/rad], the zero-sequence magnet flux (EMSE)
    if abc:
        ecc = x[L.S_U0 + L.IN_ECCENTRICITY]
        if ecc > 0.0:  # EMSE
            e_d, e_q, de_d, de_q = eccentricity_flux(c, L.C_ECC_MAP, ecc, cos_e, sin_e)
            psi_d += flux_scale * e_d
            psi_q = flux_scale * e_q
            dpsi_d = flux_scale * de_d
            dpsi_q = flux_scale * de_q
            dpsi_0 = flux_scale * eccentricity_zero_flux_rate(c, L.C_ECC_Z, ecc, cos_e, sin_e)
        if x[L.S_U0 + L.IN_TTS_ONSET] >= 0.5:  # EMTTS
            wf = x[L.S_TTS]
            g = L.S_TTS_G
            if wf <= 0.0:  # onset
                wf = c[L.C_TTS_WINIT]
                spd_tick = True
            # the map gains vary with W and the speed only: refreshed at the speed-loop rate;
            # the Arrhenius growth integrated at the position-loop rate (thermal time scale)
            if spd_tick:
                (x[g], x[g + 1], x[g + 2], x[g + 3], x[g + 4], x[g + 5], x[g + 6], x[g + 7]) = tts_gains(
                    c, L.C_TTS_MAP, wf, c[L.C_TTS_WMAX], p * w, c[L.C_TTS_WEMAX]
                )
            i0, dp_fault = common_node_current(
                x[g],
                x[g + 1],
                x[g + 2],
                x[g + 3],
                x[g + 4],
                x[g + 5],
                x[g + 6],
                x[g + 7],
                i_d,
                i_q,
                p * w * psi,
                cos_e,
                sin_e,
            )
            node = True
            i_z = x[L.S_I0Z]
            i0 += i_z
            if pos_tick:
                wf += (
                    dt
                    * c[L.C_NPOS]
                    * tts_growth_rate(x[L.S_TW], c[L.C_TTS_KREF], c[L.C_TTS_EA], c[L.C_TTS_TREF])
                )
            x[L.S_TTS] = min(wf, c[L.C_TTS_WMAX])
        else:
            x[L.S_TTS] = 0.0
            # the node opens: the zero-sequence current stops, its field energy goes to the fault
            x[L.S_E_FAULT] += 1.5 * c[L.C_LQ] * x[L.S_I0Z] * x[L.S_I0Z]
            x[L.S_I0Z] = 0.0
    # the LVDT reads the rod upstream of the backlash, or downstream with a ball-screw backlash
    x_lvdt = x_s if bk_fault == 1 else x_r

    ia = 0.0
    ib = 0.0
    ic = 0.0
    if sampled:
        amp = c[L.C_NOISE]
        n_lvdt = 0.0
        n_spd = 0.0
        n_res = 0.0
        n_a = 0.0
        n_b = 0.0
        n_c = 0.0
        if amp > 0.0:
            reg = ks[L.K_PRBS]
            reg, n_lvdt = prbs_next(reg)
            reg, n_spd = prbs_next(reg)
            reg, n_res = prbs_next(reg)
            reg, n_a = prbs_next(reg)
            reg, n_b = prbs_next(reg)
            reg, n_c = prbs_next(reg)
            ks[L.K_PRBS] = reg
        lsb = c[L.C_LVDT_LSB]
        x_meas = quantize(x_lvdt + amp * n_lvdt * lsb, lsb)
        lsb = c[L.C_SPD_LSB]
        w_rdc = w
        if abc:  # the speed output of the resolver-to-digital converter's tracking loop
            w_rdc, x[L.S_RDC1], x[L.S_RDC2] = biquad(
                w,
                x[L.S_RDC1],
                x[L.S_RDC2],
                c[L.C_RDC_B0],
                c[L.C_RDC_B1],
                c[L.C_RDC_B2],
                c[L.C_RDC_A1],
                c[L.C_RDC_A2],
            )
        w_meas = quantize(w_rdc + amp * n_spd * lsb, lsb)
        lsb = c[L.C_CUR_LSB]
        if abc:
            # resolver angle: quantised; its electrical angle differs from the true one by
            # |d| <= p * lsb / 2 (< 1e-3 rad), so cos/sin follow from a 3rd-order expansion
            lsb_r = c[L.C_RES_LSB]
            d = p * (quantize(th + amp * n_res * lsb_r, lsb_r) - th)
            cd = 1.0 - 0.5 * d * d
            sd = d - d * d * d / 6.0
            cos_m = cos_e * cd - sin_e * sd
            sin_m = sin_e * cd + cos_e * sd
            ia, ib, ic = inverse_park(i_d, i_q, cos_e, sin_e)
            ia += i0  # common-node current of a turn-to-turn short
            ib += i0
            ic += i0
            # three phase-current sensors; the zero-sequence part does not reach dq control
            ia_m = quantize(ia + amp * n_a * lsb, lsb)
            ib_m = quantize(ib + amp * n_b * lsb, lsb)
            ic_m = quantize(ic + amp * n_c * lsb, lsb)
            id_m, iq_m, _ = park(ia_m, ib_m, ic_m, cos_m, sin_m)
        else:
            cd = 1.0
            sd = 0.0
            cos_m = cos_e
            sin_m = sin_e
            id_m = quantize(i_d + amp * n_a * lsb, lsb)
            iq_m = quantize(i_q + amp * n_b * lsb, lsb)
    else:
        x_meas = x_lvdt
        w_meas = w
        id_m = i_d
        iq_m = i_q
        cd = 1.0
        sd = 0.0
        cos_m = cos_e
        sin_m = sin_e

    # ---- EACU: position -> speed -> current cascade ------------------------------------------
    w_fb = speed_feedback(x, L.S_EACU, c, w_meas, sampled)
    if cascade(
        x,
        L.S_EACU,
        c,
        mode,
        brake,
        sampled,
        pos_tick,
        spd_tick,
        x[L.S_U0 + L.IN_SPEED_CMD],
        x[L.S_U0 + L.IN_CURRENT_CMD],
        x_meas,
        w_fb,
    ):
        ks[L.K_ISAT] += 1
        status |= L.ST_ISAT
    # current loop, every step (d axis regulated to zero: 90 degree torque angle); the hard current
    # limit on the measured speed, then the voltage limit |v_dq| <= v_max
    vd_c, vq_c, e_d, e_q = current_demand(x, L.S_EACU, c, id_m, iq_m, w_fb, dq)
    vd_c, vq_c, ilim = limit_current(c, vd_c, vq_c, id_m, iq_m, w_meas, dq, abc)
    if ilim:
        status |= L.ST_ISAT
    v_max = c[L.C_VMAX]
    if dq:
        vd_c, vq_c, vsat = limit_circle(vd_c, vq_c, v_max)
    else:  # the DC-equivalent motor: a clamp of v_q
        v_q = min(max(vq_c, -v_max), v_max)
        vsat = v_q != vq_c
        vq_c = v_q
    v_dev_d = 0.0
    v_dev_q = 0.0
    v_0 = 0.0  # zero-sequence voltage across the phases (only with the common node connected)
    v_dev_0 = 0.0
    h_a = 1.0  # the stator-frame hold of the step's phase voltages (abc levels)
    h_b = 0.0
    if abc:
        h_a, h_b = stator_hold(p * w * dt)
        # the motor sees the phase voltages in its true frame, rotated from the controller's
        # (resolver) frame by d = theta_meas - theta_true: v_true = v_cmd * exp(j d)
        v_d = vd_c * cd - vq_c * sd
        v_q = vd_c * sd + vq_c * cd
        sw = int(x[L.S_U0 + L.IN_SWITCH_OPEN] + 0.5)
        if sw != 0:  # MBDO
            # the clamp on the current predicted at the end of the step, from the step's own
            # dq integration (the rates at the mean of the uncorrected voltages over the step)
            r_sw = r_cu + c[L.C_RC]
            did0, diq0 = dq_derivatives(
                h_a * v_d + h_b * v_q,
                h_a * v_q - h_b * v_d,
                i_d,
                i_q,
                w,
                r_sw,
                c[L.C_LD],
                c[L.C_LQ],
                psi_d,
                psi_q,
                dpsi_d,
                dpsi_q,
                p,
                c[L.C_INV_LD],
                c[L.C_INV_LQ],
            )
            v_a, v_b, v_c = inverse_park(vd_c, vq_c, cos_m, sin_m)  # the commanded legs
            dv_d, dv_q, _, _, _, dv_0 = open_switch_correction(
                v_a,
                v_b,
                v_c,
                ia,
                ib,
                ic,
                sw,
                c[L.C_VDC],
                cos_e,
                sin_e,
                i_d,
                i_q,
                did0,
                diq0,
                abs(p * w) > c[L.C_WE_FE],
                p * w,
                r_sw,
                c[L.C_LD],
                c[L.C_LQ],
                c[L.C_INV_LD],
                c[L.C_INV_LQ],
                dt,
                node,
                -dt * (r_sw * i_z + (p * w * dpsi_0 if node else 0.0)) * c[L.C_INV_LQ],
                dt * ONE_THIRD * c[L.C_INV_LQ] if node else 0.0,
                h_a,
                h_b,
            )
            v_d += dv_d
            v_q += dv_q
            v_0 += dv_0
        # dead time and device drops: a voltage error per leg from the sign of its current
        if c[L.C_VERR] > 0.0:
            v3 = c[L.C_VERR] * ONE_THIRD
            e_a = leg_error_third(
                ia,
                c[L.C_DT_N0],
                c[L.C_DT_N1],
                c[L.C_DT_N2],
                c[L.C_DT_N3],
                c[L.C_DT_D0],
                c[L.C_DT_D1],
                c[L.C_DT_D2],
                c[L.C_DT_D3],
                c[L.C_DT_IHI],
                c[L.C_DT_ILO],
                v3,
            )
            e_b = leg_error_third(
                ib,
                c[L.C_DT_N0],
                c[L.C_DT_N1],
                c[L.C_DT_N2],
                c[L.C_DT_N3],
                c[L.C_DT_D0],
                c[L.C_DT_D1],
                c[L.C_DT_D2],
                c[L.C_DT_D3],
                c[L.C_DT_IHI],
                c[L.C_DT_ILO],
                v3,
            )
            e_c = leg_error_third(
                ic,
                c[L.C_DT_N0],
                c[L.C_DT_N1],
                c[L.C_DT_N2],
                c[L.C_DT_N3],
                c[L.C_DT_D0],
                c[L.C_DT_D1],
                c[L.C_DT_D2],
                c[L.C_DT_D3],
                c[L.C_DT_IHI],
                c[L.C_DT_ILO],
                v3,
            )
            dv_d, dv_q, _, _, _ = dead_time_dq(e_a, e_b, e_c, cos_e, sin_e)
            v_d += dv_d
            v_q += dv_q
            v_dev_d = c[L.C_DEVSHARE] * dv_d
            v_dev_q = c[L.C_DEVSHARE] * dv_q
            if node:  # the node takes the zero sequence of the leg errors across the phases
                dv_0 = e_a + e_b + e_c
                v_0 += dv_0
                v_dev_0 = c[L.C_DEVSHARE] * dv_0
    else:
        v_d = vd_c
        v_q = vq_c
    if vsat:
        ks[L.K_VSAT] += 1
        status |= L.ST_VSAT
    elif not ilim:
        current_integrate(x, L.S_EACU, c, e_d, e_q, dq)

    # ---- motor electrical dynamics (forward Euler; trapezoidal past its stability) --------------
    # abc levels: the phase voltages are held over the step in the stator frame; the dq step uses
    # their mean in the rotor frame (the outputs keep the terminal voltage at the step's start)
    vm_d = v_d
    vm_q = v_q
    if abc:
        vm_d = h_a * v_d + h_b * v_q
        vm_q = h_a * v_q - h_b * v_d
        v_dev_d, v_dev_q = h_a * v_dev_d + h_b * v_dev_q, h_a * v_dev_q - h_b * v_dev_d
    r_tot = r_cu + c[L.C_RC]  # thermal feedback: R(T_winding)
    did, diq = dq_derivatives(
        vm_d,
        vm_q,
        i_d,
        i_q,
        w,
        r_tot,
        c[L.C_LD],
        c[L.C_LQ],
        psi_d,
        psi_q,
        dpsi_d,
        dpsi_q,
        p,
        c[L.C_INV_LD],
        c[L.C_INV_LQ],
    )
    trap = dq and abs(p * w) > c[L.C_WE_FE]
    if trap:
        did, diq = dq_trapezoid_rates(
            did, diq, p * w, r_tot, c[L.C_LD], c[L.C_LQ], c[L.C_INV_LD], c[L.C_INV_LQ], dt
        )
    i_d1 = i_d + dt * did if dq else 0.0
    i_q1 = i_q + dt * diq
    im_d = 0.5 * (i_d + i_d1)
    im_q = 0.5 * (i_q + i_q1)
    p_dc, p_fe = dc_power(vm_d, vm_q, im_d, im_q, c[L.C_VDC], c[L.C_KFE])
    # the device drops are dissipated in the PDU: the source delivers them on top of v_dq i
    p_dev = -1.5 * (v_dev_d * im_d + v_dev_q * im_q)
    p_dc += dp_fault + p_dev  # the drive supplies the extra dissipation of a short
    # resistive losses at the current the rates were evaluated at (start or mean of the step)
    ie_d = im_d if trap else i_d
    ie_q = im_q if trap else i_q
    i2 = 1.5 * (ie_d * im_d + ie_q * im_q)
    p_cu = r_cu * i2
    p_cond = c[L.C_RC] * i2 + p_dev
    # torque from the mean current of the step: the electrical energy converted (back-EMF times
    # mean current) then equals the mechanical work up to the speed change within the step
    t_em = torque(im_d, im_q, c[L.C_LD], c[L.C_LQ], psi_d, psi_q, dpsi_d, dpsi_q, p)
    if node:
        # the zero-sequence circuit L_0 di_0/dt = v_0 - R_tot i_0 - e_0 [V] (L_0 = L_q, the phases
        # carry no mutual coupling; a balanced machine's EMFs have no zero sequence, an eccentric
        # one's have e_0 = p w d psi_0/d theta_e), forward Euler as the dq currents; its power
        # 3 v_0 i_0 from the source, 3 R i_0^2 in each resistance, 3 e_0 i_0 converted: the torque
        # 3 p d psi_0/d theta_e i_0 [N*m] at the step's mean i_0 (added here, off the healthy path)
        i_z1 = i_z + dt * (v_0 - r_tot * i_z - p * w * dpsi_0) * c[L.C_INV_LQ]
        p_z = 3.0 * (0.5 * (i_z + i_z1))
        t_em += p * dpsi_0 * p_z
        p_dev_z = -v_dev_0 * p_z
        p_dc += v_0 * p_z + p_dev_z
        iz2 = i_z * p_z
        p_cu += c[L.C_R] * iz2
        p_cond += c[L.C_RC] * iz2 + p_dev_z
        x[L.S_I0Z] = i_z1
    x[L.S_ID] = i_d1
    x[L.S_IQ] = i_q1

    if dq and c[L.C_TCOG] > 0.0:
        t_cog, _ = cogging(th, c[L.C_TCOG], c[L.C_NCOG])
        t_em += t_cog

    # ---- rotor: screw friction, brake, rod endstops ---------------------------------------------
    t_load = x[L.S_U0 + L.IN_MOTOR_LOAD]
    pen_r = 0.0
    if elastic:
        # elastic rod stop at the nut: its force loads the screw like the rod force does
        # (t_ds = (F_rod - F_stop) * lead / 2 pi, as in the hifi model); spring explicit here,
        # damper implicit in integrate_elastic
        pen_r = penetration(th, c[L.C_THMIN], c[L.C_THMAX])
        t_ds = t_ds + c[L.C_KSTOP_R] * pen_r
    t_a = t_em - t_ds - t_load
    t_brake = c[L.C_BRAKET] if brake else 0.0
    t_f, stick, fmode = karnopp(
        w,
        t_a,
        t_ds,
        c[L.C_W0],
        eta_d,
        eta_i,
        t_nld,
        t_ndb,
        c[L.C_STICTION],
        t_brake,
        loaddep,
    )
    if rotor != L.ROTOR_FREE:
        w1 = w
        th1 = th + dt * w
    elif stick:
        w1 = 0.0
        th1 = th
        ks[L.K_STICK] += 1
        status |= L.ST_STICK
    else:
        if elastic:
            acc = (t_a - t_f) * c[L.C_INV_JE]
            th1, w1, at_stop = integrate_elastic(th, w, acc, dt, pen_r, c[L.C_DSTOP_R])
        else:
            th1, w1, at_stop = integrate_with_stops(
                th, w, (t_a - t_f) * c[L.C_INV_JE], dt, c[L.C_THMIN], c[L.C_THMAX], stops
            )
        if at_stop:
            ks[L.K_ENDSTOP] += 1
            status |= L.ST_ROD_STOP
    wm = 0.5 * (w + w1)
    # energy of the rotor degree of freedom: forces at the mean speed, reset work by constraint
    d_ke = 0.5 * j_e * (w1 * w1 - w * w)
    w_forces = dt * (t_a - t_f) * wm
    w_reset = d_ke - w_forces
    if rotor != L.ROTOR_FREE:
        x[L.S_E_LOAD] -= w_reset
    elif stick:
        if brake:
            x[L.S_E_BRAKE] -= w_reset
        else:
            x[L.S_E_SCREW] -= w_reset
    else:
        x[L.S_E_STOP] -= w_reset
    e_f = dt * t_f * wm
    if brake:
        e_b = dt * t_brake * abs(wm)
        x[L.S_E_BRAKE] += e_b
        x[L.S_E_SCREW] += e_f - e_b
        ks[L.K_BRAKE] += 1
        status |= L.ST_BRAKE
    else:
        x[L.S_E_SCREW] += e_f
    x[L.S_E_LOAD] += dt * t_load * wm
    x[L.S_OMEGA_M] = w1
    x[L.S_THETA_M] = th1

    # ---- loading actuator and surface -------------------------------------------------------------
    m_sp = x[L.S_U0 + L.IN_HINGE_MOMENT]
    if fl[L.F_LOADER] != 0:
        m_app = x[L.S_MLOAD]
        x[L.S_MLOAD], x[L.S_MLOAD2] = loader_step(
            m_sp,
            x[L.S_MLOAD],
            x[L.S_MLOAD2],
            c[L.C_LDA11],
            c[L.C_LDA12],
            c[L.C_LDA21],
            c[L.C_LDA22],
            c[L.C_LDB1],
            c[L.C_LDB2],
        )
    else:
        m_app = m_sp
    t_piv = pivot_friction(ws, c[L.C_PIVB], c[L.C_PIVC], c[L.C_PIVW0]) if stops else 0.0
    t_net_s = la * f_rod - m_app - t_piv
    if elastic:
        pen_s = penetration(beta, c[L.C_BSMIN], c[L.C_BSMAX])
        t_net_s -= c[L.C_KSTOP_S] * pen_s
        beta1, ws1, at_stop = integrate_elastic(beta, ws, t_net_s * c[L.C_INV_JS], dt, pen_s, c[L.C_DSTOP_S])
    else:
        beta1, ws1, at_stop = integrate_with_stops(
            beta, ws, t_net_s * c[L.C_INV_JS], dt, c[L.C_BSMIN], c[L.C_BSMAX], stops
        )
    if at_stop:
        ks[L.K_ENDSTOP] += 1
        status |= L.ST_SURF_STOP
    wsm = 0.5 * (ws + ws1)
    js = c[L.C_JS]
    x[L.S_E_STOP] -= 0.5 * js * (ws1 * ws1 - ws * ws) - dt * t_net_s * wsm
    x[L.S_E_PIVOT] += dt * t_piv * wsm
    x[L.S_E_LOAD] += dt * m_app * wsm
    if not poly:
        x[L.S_XS] += dt * la * ws1
    x[L.S_OMEGA_S] = ws1
    x[L.S_BETA_S] = beta1
    # compliance damping dissipates f_damp * (relative speed) over the step
    x[L.S_E_DAMP] += dt * f_damp * (wm * lead_k - la * wsm)

    # ---- electrical energy and heat ------------------------------------------------------------
    x[L.S_E_DC] += dt * p_dc
    x[L.S_E_CU] += dt * p_cu
    x[L.S_E_COND] += dt * p_cond
    x[L.S_E_FE] += dt * p_fe
    x[L.S_E_FAULT] += dt * dp_fault
    if bk_fault != 0:  # MTBCKL / REBCKL wear
        x[L.S_BACKLASH] = min(x[L.S_BACKLASH] + dt * c[L.C_BK_RATE] * abs(v_r * f_rod), c[L.C_BK_MAX])

    # ---- abc outputs, output filter, thermal network (full level) -------------------------------
    if abc:
        a = c[L.C_OFA]  # output filter on the phase currents of the step
        x[L.S_IA_F] += a * (ia - x[L.S_IA_F])
        x[L.S_IB_F] += a * (ib - x[L.S_IB_F])
        x[L.S_IC_F] += a * (ic - x[L.S_IC_F])
        if tfb:  # the five-node network with the rotor and screw nodes
            dtw, dth, dtp, dtm, dts = thermal_derivatives(
                x[L.S_TW],
                x[L.S_TH],
                x[L.S_TP],
                x[L.S_TM],
                x[L.S_TS],
                p_cu + dp_fault,
                p_fe,
                p_cond,
                t_f * wm - t_brake * abs(wm),  # the screw's share of the friction power
                c[L.C_TAMB],
                c[L.C_INV_CW],
                c[L.C_G_WH],
                c[L.C_INV_CH],
                c[L.C_G_HA],
                c[L.C_INV_CP],
                c[L.C_G_PA],
                c[L.C_INV_CM],
                c[L.C_G_MW],
                c[L.C_G_MH],
                c[L.C_ROTOR_SHARE],
                c[L.C_INV_CS],
                c[L.C_G_SA],
            )
            x[L.S_TW] += dt * dtw
            x[L.S_TH] += dt * dth
            x[L.S_TP] += dt * dtp
            x[L.S_TM] += dt * dtm
            x[L.S_TS] += dt * dts
            x[L.S_VISC] = viscosity_step(x[L.S_VISC], c[L.C_VISC_B], dt * dts)
        else:  # the paper's network
            dtw, dth, dtp = stator_derivatives(
                x[L.S_TW],
                x[L.S_TH],
                x[L.S_TP],
                p_cu + dp_fault,
                p_fe,
                p_cond,
                c[L.C_TAMB],
                c[L.C_INV_CW],
                c[L.C_G_WH],
                c[L.C_INV_CH],
                c[L.C_G_HA],
                c[L.C_INV_CP],
                c[L.C_G_PA],
            )
            x[L.S_TW] += dt * dtw
            x[L.S_TH] += dt * dth
            x[L.S_TP] += dt * dtp
        # the phase-voltage outputs: the terminal voltage at the step's start (with its dead-time
        # and open-switch parts, in the true frame), plus the zero sequence across the phases
        # that a connected common node lets through
        v_a, v_b, v_c = inverse_park(v_d, v_q, cos_e, sin_e)
        if node:
            v_a += v_0
            v_b += v_0
            v_c += v_0
    else:
        v_a = 0.0
        v_b = 0.0
        v_c = 0.0

    ks[L.K_STEP] += 1

    # ---- outputs ---------------------------------------------------------------------------------
    y[L.Y_XR] = x_r
    y[L.Y_XR_MEAS] = x_meas
    y[L.Y_POS_CMD] = x[L.S_POS_SP]
    y[L.Y_BETA] = beta
    y[L.Y_OMEGA_S] = ws
    y[L.Y_OMEGA_M] = w
    y[L.Y_OMEGA_MEAS] = w_meas
    y[L.Y_THETA] = th
    y[L.Y_SPD_REF] = x[L.S_SPD_REF]
    y[L.Y_IQ_CMD] = x[L.S_IQ_CMD]
    y[L.Y_ID] = i_d
    y[L.Y_IQ] = i_q
    y[L.Y_VD] = v_d
    y[L.Y_VQ] = v_q
    y[L.Y_IA] = x[L.S_IA_F]
    y[L.Y_IB] = x[L.S_IB_F]
    y[L.Y_IC] = x[L.S_IC_F]
    y[L.Y_VA] = v_a
    y[L.Y_VB] = v_b
    y[L.Y_VC] = v_c
    y[L.Y_TM] = t_em
    y[L.Y_TF] = t_f
    y[L.Y_F] = f_rod
    y[L.Y_MLOAD] = m_app
    y[L.Y_LA] = la
    y[L.Y_IDC] = p_dc * c[L.C_INV_VDC]
    y[L.Y_PDC] = p_dc
    y[L.Y_TW] = x[L.S_TW]
    y[L.Y_TH] = x[L.S_TH]
    y[L.Y_TP] = x[L.S_TP]
    y[L.Y_FMODE] = fmode
    y[L.Y_STATUS] = status
    y[L.Y_I0] = i0
    y[L.Y_TTS] = x[L.S_TTS]
    y[L.Y_BACKLASH] = x[L.S_BACKLASH]
    y[L.Y_TMAG] = x[L.S_TM]
    y[L.Y_TSCR] = x[L.S_TS]


@kernel
def energy_outputs(x, c, fl, y):
    """Write the energy integrators and the stored energy of state x into y."""
    y[L.Y_EDC] = x[L.S_E_DC]
    y[L.Y_ELOSS] = (
        x[L.S_E_CU]
        + x[L.S_E_COND]
        + x[L.S_E_FE]
        + x[L.S_E_SCREW]
        + x[L.S_E_BRAKE]
        + x[L.S_E_PIVOT]
        + x[L.S_E_DAMP]
        + x[L.S_E_STOP]
        + x[L.S_E_FAULT]
    )
    y[L.Y_ELOAD] = x[L.S_E_LOAD]
    y[L.Y_ESTORED] = stored_energy(x, c, fl)
