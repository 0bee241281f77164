"""The real-time step for many actuators in lanes: structure of arrays, vectorised across lanes.

A block of up to ``W`` lanes (actuators) is held in flat float64 arrays, row r of lane l at index
``r * W + l``: ``B`` the states, the counters (as exact float integers), the scratch rows carried
between the phases and the outputs (``N_ROWS`` rows); ``U`` the inputs (``N_INPUTS`` rows); ``C``
the scalar coefficients and input bounds (``N_SCALAR_COEFFS`` rows); ``CA (n, N_COEFFS)`` keeps
each lane's whole coefficient vector for the fault maps.  The level flags are the same for all
lanes of a call.

The step is ``core.step.step`` reorganised, not re-derived: the same component functions in the
same order with the same operands, so every lane gives the bit pattern the single-instance step
gives (``tests/core/test_soa.py``).  What changes is the loop order: each phase is one loop over
the lanes whose body has no inner loop, no call that is not inlined and only branches LLVM can
turn into selects or masked stores, so it compiles to AVX-512/AVX2 code that steps 8 (4) lanes
per instruction.  The parts that do not pay as selects -- the fault maps of EMSE and EMTTS and the
open-switch correction of MBDO -- run lane by lane, and only on the lanes where that fault is on
(the count comes out of the vector phase).

Per-block specialisation: ``soa_step`` checks whether the block is at the full level with no lane
having sensor noise or thermal feedback on (the reference parameter set) and then runs the phases
with constant flags (``_phases`` is inlined at Numba level, the phases at LLVM level), so LLVM
removes the loop-invariant branches, the PRBS draws and the thermal-factor selects that the
general path computes and discards.  Both paths do the same operations on the selected values:
the bits are the same (``tests/core/test_soa.py``).  It is one compiled signature with two copies
of the phases in it, not a variant per level.

Phases of one step (the line numbers of the single step follow the same order)::

    _inputs      sanitise inputs, sample clock, imposed rotor, kinematics, compliance, sin/cos
    _faults_em   EMSE flux perturbation, EMTTS map and growth          (lanes with the fault)
    _control     sensors, quantisation, EACU cascade, current loop, current and voltage limits
    _faults_sw   MBDO open-switch correction                           (lanes with the fault)
    _devices     dead time and device drops of the abc PDU             (abc levels)
    _plant       motor, torque, friction, rotor, loading actuator, surface, energy, thermal, y
"""

import math

import numpy as np

from ironbird.core import layout as L
from ironbird.core.jit import inline_kernel, kernel, parallel_kernel, prange
from ironbird.core.physics.controller import biquad
from ironbird.core.physics.eacu import (
    cascade_update,
    countdown,
    current_limit,
    field_weakening,
    voltage_demand,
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
    HOLD_SERIES_MAX,
    ONE_THIRD,
    dc_power,
    dead_time_dq,
    leg_error_third,
    limit_circle,
    stator_hold,
)
from ironbird.core.physics.kinematics import (
    compliance_force,
    lever_arm_exact,
    lever_arm_poly,
    linkage_poly,
    rod_position_poly,
)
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
from ironbird.core.physics.thermal import temperature_factor, thermal_derivatives, viscosity_step
from ironbird.core.step import safe_state
from ironbird.core.trig import sincos

N_SCALAR_COEFFS = L.C_TTS_MAP  # rows of C: coefficients and input bounds, no fault maps

# float scratch rows (T) carried between the phases of a step
(
    T_LA,
    T_XS,
    T_FROD,
    T_FDAMP,
    T_SIN,
    T_COS,
    T_I0,
    T_DP,
    T_PSID,
    T_PSIQ,
    T_DPSID,
    T_DPSIQ,
    T_IA,
    T_IB,
    T_IC,
    T_VA,
    T_VB,
    T_VC,
    T_VD,
    T_VQ,
    T_ED,
    T_EQ,
    T_XMEAS,
    T_WMEAS,
    T_CHK,
    T_TH0,
    T_BETA0,
    T_XS0,
    T_VDEVD,
    T_VDEVQ,
    T_V0,
    T_VDEV0,
    T_DPSI0,
    T_FW,
    T_IDREF,
    T_IQREF,
    T_WFB,
    T_IDM,
    T_IQM,
    T_CD,
    T_SD,
    T_COSM,
    T_SINM,
    T_LIM,
    T_VDC,
    T_VQC,
    T_HA,
    T_HB,
) = range(48)
N_T = 48
# int scratch rows (TI)
TI_STATUS, TI_POS, TI_SPD, TI_VSAT, TI_FINITE = range(5)
N_TI = 5

# One block of up to W lanes is one flat float64 array: row r of lane l at B[r * W + l].  The row
# stride W is a compile-time constant, so LLVM knows that rows never overlap and vectorises the
# lane loops without run-time alias checks.  Rows: states, counters (as exact float integers),
# float scratch, int scratch (as floats), outputs.  Every lane loop runs over range(min(n, W)):
# with the trip count bounded, LLVM folds Numba's negative-index wraparound away and the accesses
# are affine (docs/step-lanes.md).  32 lanes (4 AVX-512 vectors of float64): a block's rows take
# half the cache of 64 lanes; measured 1.68x against 1.44x CPU-time gain for 64 (docs/step-lanes.md).
W = 32
R_K = L.N_STATES
R_T = R_K + L.N_KSTATES
R_TI = R_T + N_T
R_Y = R_TI + N_TI
N_ROWS = R_Y + L.N_OUTPUTS


@kernel
def _inputs(B, U, C, n, poly, stops, sampled, dq, abc, tfb):
    """Inputs, sampling clock, imposed rotor, kinematics, compliance, electrical angle.
    Returns the number of lanes with an electromagnetic fault (EMSE or EMTTS) on."""
    for l in range(min(n, W)):  # the held-input update of core.step._sanitize_inputs
        n_nonfinite = 0.0  # the counts and the status in registers, the input rows unrolled
        n_clamped = 0.0
        rejected = False
        for i in range(L.N_INPUTS):
            v = U[(i) * W + l]
            lo = C[(L.C_IN_LO + i) * W + l]
            hi = C[(L.C_IN_HI + i) * W + l]
            ok = v >= lo and v <= hi
            fin = math.isfinite(v)
            old = B[(L.S_U0 + i) * W + l]
            B[(L.S_U0 + i) * W + l] = v if ok else (old if not fin else (lo if v < lo else hi))
            n_nonfinite += 0.0 if (ok or fin) else 1.0
            n_clamped += 1.0 if (fin and not ok) else 0.0
            rejected |= not ok
        B[(R_K + L.K_NONFINITE) * W + l] += n_nonfinite
        B[(R_K + L.K_CLAMPED) * W + l] += n_clamped
        B[(R_TI + TI_STATUS) * W + l] = float(L.ST_INPUT) if rejected else 0.0
    for l in range(min(n, W)):
        # sample_clock
        pos_cmd = B[(L.S_U0 + L.IN_POSITION_CMD) * W + l]
        old = B[(L.S_POS_SP) * W + l]
        if not sampled:
            B[(L.S_POS_SP) * W + l] = pos_cmd
            B[(R_TI + TI_POS) * W + l] = 1
            B[(R_TI + TI_SPD) * W + l] = 1
        else:
            sp_tick, B[(R_K + L.K_SP_CNT) * W + l] = countdown(
                int(B[(R_K + L.K_SP_CNT) * W + l]), int(C[(L.C_NSP) * W + l])
            )
            B[(L.S_POS_SP) * W + l] = pos_cmd if sp_tick else old
            pos_tick, B[(R_K + L.K_POS_CNT) * W + l] = countdown(
                int(B[(R_K + L.K_POS_CNT) * W + l]), int(C[(L.C_NPOS) * W + l])
            )
            spd_tick, B[(R_K + L.K_SPD_CNT) * W + l] = countdown(
                int(B[(R_K + L.K_SPD_CNT) * W + l]), int(C[(L.C_NSPD) * W + l])
            )
            B[(R_TI + TI_POS) * W + l] = 1 if pos_tick else 0
            B[(R_TI + TI_SPD) * W + l] = 1 if spd_tick else 0
    if poly:  # kinematics: one loop per form (the exact one calls libm)
        for l in range(min(n, W)):
            beta = B[(L.S_BETA_S) * W + l]
            B[(R_T + T_LA) * W + l] = lever_arm_poly(
                beta, C[(L.C_P1) * W + l], C[(L.C_P2) * W + l], C[(L.C_P3) * W + l], C[(L.C_P4) * W + l]
            )
            B[(R_T + T_XS) * W + l] = rod_position_poly(
                beta, C[(L.C_P1) * W + l], C[(L.C_P2) * W + l], C[(L.C_P3) * W + l], C[(L.C_P4) * W + l]
            )
    else:
        for l in range(min(n, W)):
            B[(R_T + T_LA) * W + l] = lever_arm_exact(
                B[(L.S_BETA_S) * W + l], C[(L.C_ES) * W + l], C[(L.C_RS) * W + l], C[(L.C_BETA0) * W + l]
            )
            B[(R_T + T_XS) * W + l] = B[(L.S_XS) * W + l]
    n_out = 0
    for l in range(min(n, W)):  # the surface outside the linkage's working range
        beta = B[(L.S_BETA_S) * W + l]
        B[(R_T + T_BETA0) * W + l] = beta  # start-of-step positions for _guard
        B[(R_T + T_TH0) * W + l] = B[(L.S_THETA_M) * W + l]
        B[(R_T + T_XS0) * W + l] = B[(L.S_XS) * W + l]
        out = beta < C[(L.C_BETA_LO) * W + l] or beta > C[(L.C_BETA_HI) * W + l]
        n_out += 1 if out else 0
        B[(R_K + L.K_LINKAGE) * W + l] += 1 if out else 0
        st = B[(R_TI + TI_STATUS) * W + l]
        B[(R_TI + TI_STATUS) * W + l] = float(int(st) | L.ST_LINKAGE) if out else st
    if poly and n_out > 0:  # the lever arm held beyond the cubic's range
        for l in range(min(n, W)):
            beta = B[(L.S_BETA_S) * W + l]
            if beta < C[(L.C_BETA_LO) * W + l] or beta > C[(L.C_BETA_HI) * W + l]:
                B[(R_T + T_LA) * W + l], B[(R_T + T_XS) * W + l] = linkage_poly(
                    beta,
                    C[(L.C_P1) * W + l],
                    C[(L.C_P2) * W + l],
                    C[(L.C_P3) * W + l],
                    C[(L.C_P4) * W + l],
                    C[(L.C_BETA_LO) * W + l],
                    C[(L.C_BETA_HI) * W + l],
                )
    n_em = 0
    for l in range(min(n, W)):
        # imposed rotor: rotor_condition 0 free, 1 blocked, 2 imposed (int(v + 0.5) as compares)
        rc = B[(L.S_U0 + L.IN_ROTOR_CONDITION) * W + l] + 0.5
        imposed = rc >= 1.0
        blocked = rc < 2.0
        lead_k = C[(L.C_LEADK) * W + l]
        j_e = C[(L.C_JE) * W + l]
        w0 = B[(L.S_OMEGA_M) * W + l]
        w_imp = 0.0 if blocked else B[(L.S_U0 + L.IN_IMPOSED_SPEED) * W + l]
        e_load = B[(L.S_E_LOAD) * W + l]
        B[(L.S_E_LOAD) * W + l] = e_load - 0.5 * j_e * (w_imp * w_imp - w0 * w0) if imposed else e_load
        w = w_imp if imposed else w0
        B[(L.S_OMEGA_M) * W + l] = w
        th = B[(L.S_THETA_M) * W + l]
        la = B[(R_T + T_LA) * W + l]
        x_s = B[(R_T + T_XS) * W + l]
        x_r = th * lead_k
        v_r = w * lead_k
        v_s = la * B[(L.S_OMEGA_S) * W + l]
        half_gap = 0.5 * B[(L.S_BACKLASH) * W + l] if stops else 0.0
        f_rod, e_el, f_damp = compliance_force(
            x_r - x_s, v_r - v_s, half_gap, C[(L.C_KT) * W + l], C[(L.C_BT) * W + l]
        )
        B[(L.S_EL_PREV) * W + l] = e_el
        th_e = C[(L.C_P) * W + l] * th
        sin_e, cos_e = sincos(th_e)
        B[(R_T + T_FROD) * W + l] = f_rod
        B[(R_T + T_FDAMP) * W + l] = f_damp
        B[(R_T + T_SIN) * W + l] = sin_e if dq else 0.0
        B[(R_T + T_COS) * W + l] = cos_e if dq else 1.0
        B[(R_T + T_I0) * W + l] = 0.0
        B[(R_T + T_DP) * W + l] = 0.0
        B[(R_T + T_PSID) * W + l] = C[(L.C_PSI) * W + l] * (
            (1.0 - B[(L.S_U0 + L.IN_MAGNET_DEGRADATION) * W + l])
            * _tfactor(C, l, L.C_ALPHA_BR, B[(L.S_TM) * W + l], tfb)
        )  # thermal feedback: psi(T_magnet)
        B[(R_T + T_PSIQ) * W + l] = 0.0
        B[(R_T + T_DPSID) * W + l] = 0.0
        B[(R_T + T_DPSIQ) * W + l] = 0.0
        B[(R_T + T_DPSI0) * W + l] = 0.0
        tts_on = B[(L.S_U0 + L.IN_TTS_ONSET) * W + l] >= 0.5
        old = B[(L.S_TTS) * W + l]
        B[(L.S_TTS) * W + l] = 0.0 if (abc and not tts_on) else old
        # the node opens: the zero-sequence current stops, its field energy goes to the fault
        iz = B[(L.S_I0Z) * W + l]
        e_open = B[(L.S_E_FAULT) * W + l] + 1.5 * C[(L.C_LQ) * W + l] * iz * iz
        B[(L.S_E_FAULT) * W + l] = e_open if (abc and not tts_on) else B[(L.S_E_FAULT) * W + l]
        B[(L.S_I0Z) * W + l] = 0.0 if (abc and not tts_on) else iz
        n_em += 1 if (abc and (tts_on or B[(L.S_U0 + L.IN_ECCENTRICITY) * W + l] > 0.0)) else 0
    return n_em


@inline_kernel
def _tfactor(C, l, k_alpha, t, tfb):
    """The thermal-feedback factor 1 + alpha (T - T_ref) of lane l (coefficient row k_alpha), or
    exactly 1.0 while the lane's feedback is off (as ``core.step`` skips it: a non-finite
    temperature then leaves the factor finite, as there).  ``tfb`` False: no lane of the block has
    the feedback on (the factor is 1.0 without the select)."""
    if not tfb:
        return 1.0
    f = temperature_factor(C[k_alpha * W + l], t, C[(L.C_TREF) * W + l])
    return f if C[(L.C_TFB) * W + l] != 0.0 else 1.0


@kernel
def _faults_em(B, C, CA, n, dq):
    """EMSE flux perturbation and the EMTTS common-node current, lane by lane where they are on."""
    for l in range(min(n, W)):
        ecc = B[(L.S_U0 + L.IN_ECCENTRICITY) * W + l]
        tts_on = B[(L.S_U0 + L.IN_TTS_ONSET) * W + l] >= 0.5
        if not (ecc > 0.0 or tts_on):
            continue
        c = CA[l]
        t_br = temperature_factor(c[L.C_ALPHA_BR], B[(L.S_TM) * W + l], c[L.C_TREF])
        flux_scale = (1.0 - B[(L.S_U0 + L.IN_MAGNET_DEGRADATION) * W + l]) * (
            t_br if c[L.C_TFB] != 0.0 else 1.0
        )  # thermal feedback: psi(T_magnet)
        psi = c[L.C_PSI] * flux_scale
        cos_e = B[(R_T + T_COS) * W + l]
        sin_e = B[(R_T + T_SIN) * W + l]
        if ecc > 0.0:  # EMSE
            e_d, e_q, de_d, de_q = eccentricity_flux(c, L.C_ECC_MAP, ecc, cos_e, sin_e)
            B[(R_T + T_PSID) * W + l] += flux_scale * e_d
            B[(R_T + T_PSIQ) * W + l] = flux_scale * e_q
            B[(R_T + T_DPSID) * W + l] = flux_scale * de_d
            B[(R_T + T_DPSIQ) * W + l] = flux_scale * de_q
            B[(R_T + T_DPSI0) * W + l] = flux_scale * eccentricity_zero_flux_rate(
                c, L.C_ECC_Z, ecc, cos_e, sin_e
            )
        if tts_on:  # EMTTS
            p = c[L.C_P]
            w = B[(L.S_OMEGA_M) * W + l]
            i_d = B[(L.S_ID) * W + l] if dq else 0.0
            i_q = B[(L.S_IQ) * W + l]
            g = L.S_TTS_G
            wf = B[(L.S_TTS) * W + l]
            if wf <= 0.0:
                wf = c[L.C_TTS_WINIT]
                B[(R_TI + TI_SPD) * W + l] = 1
            if B[(R_TI + TI_SPD) * W + l] != 0:
                (
                    B[(g) * W + l],
                    B[(g + 1) * W + l],
                    B[(g + 2) * W + l],
                    B[(g + 3) * W + l],
                    B[(g + 4) * W + l],
                    B[(g + 5) * W + l],
                    B[(g + 6) * W + l],
                    B[(g + 7) * W + l],
                ) = tts_gains(c, L.C_TTS_MAP, wf, c[L.C_TTS_WMAX], p * w, c[L.C_TTS_WEMAX])
            i0m, B[(R_T + T_DP) * W + l] = common_node_current(
                B[(g) * W + l],
                B[(g + 1) * W + l],
                B[(g + 2) * W + l],
                B[(g + 3) * W + l],
                B[(g + 4) * W + l],
                B[(g + 5) * W + l],
                B[(g + 6) * W + l],
                B[(g + 7) * W + l],
                i_d,
                i_q,
                p * w * psi,
                cos_e,
                sin_e,
            )
            B[(R_T + T_I0) * W + l] = i0m + B[(L.S_I0Z) * W + l]  # + the zero-sequence state
            if B[(R_TI + TI_POS) * W + l] != 0:
                wf += (
                    c[L.C_DT]
                    * c[L.C_NPOS]
                    * tts_growth_rate(B[(L.S_TW) * W + l], c[L.C_TTS_KREF], c[L.C_TTS_EA], c[L.C_TTS_TREF])
                )
            B[(L.S_TTS) * W + l] = min(wf, c[L.C_TTS_WMAX])


@kernel
def _control(B, C, n, stops, sampled, dq, abc, noise):
    """Sensors, EACU cascade, current loop and voltage limit.  Returns the number of lanes with
    an open switch (MBDO).  Three lane loops: sensors and the cascade; the current loop's demand
    and the current limit's test; the voltage limit and the integrators.  Between them, lane by
    lane on the lanes that need it, the roots of field weakening and the limited voltage (in a
    vector loop every lane would pay their divisions, square roots and sine)."""
    n_fw = 0
    for l in range(min(n, W)):
        dt = C[(L.C_DT) * W + l]
        mf = B[(L.S_U0 + L.IN_MODE) * W + l] + 0.5  # int(mode + 0.5) == 0 / == 2 as compares
        position_mode = mf < 1.0
        current_mode = mf >= 2.0
        brake = stops and B[(L.S_U0 + L.IN_BRAKE_RELEASE) * W + l] < 0.5
        bf = B[(L.S_U0 + L.IN_BACKLASH_FAULT) * W + l] + 0.5
        ball_screw_backlash = stops and bf >= 1.0 and bf < 2.0  # MTBCKL: LVDT downstream
        p = C[(L.C_P) * W + l]
        lead_k = C[(L.C_LEADK) * W + l]
        w = B[(L.S_OMEGA_M) * W + l]
        th = B[(L.S_THETA_M) * W + l]
        i_d = B[(L.S_ID) * W + l] if dq else 0.0
        i_q = B[(L.S_IQ) * W + l]
        x_r = th * lead_k
        x_lvdt = B[(R_T + T_XS) * W + l] if ball_screw_backlash else x_r
        cos_e = B[(R_T + T_COS) * W + l]
        sin_e = B[(R_T + T_SIN) * W + l]
        i0 = B[(R_T + T_I0) * W + l]
        ia = 0.0
        ib = 0.0
        ic = 0.0
        if sampled:
            amp = C[(L.C_NOISE) * W + l]
            n_lvdt = 0.0
            n_spd = 0.0
            n_res = 0.0
            n_a = 0.0
            n_b = 0.0
            n_c = 0.0
            if noise:  # else no lane of the block is noisy: no draws, the register kept
                noisy = amp > 0.0
                reg0 = int(B[(R_K + L.K_PRBS) * W + l])
                reg, n_lvdt = prbs_next(reg0)
                reg, n_spd = prbs_next(reg)
                reg, n_res = prbs_next(reg)
                reg, n_a = prbs_next(reg)
                reg, n_b = prbs_next(reg)
                reg, n_c = prbs_next(reg)
                B[(R_K + L.K_PRBS) * W + l] = reg if noisy else reg0
                n_lvdt = n_lvdt if noisy else 0.0
                n_spd = n_spd if noisy else 0.0
                n_res = n_res if noisy else 0.0
                n_a = n_a if noisy else 0.0
                n_b = n_b if noisy else 0.0
                n_c = n_c if noisy else 0.0
            lsb = C[(L.C_LVDT_LSB) * W + l]
            x_meas = quantize(x_lvdt + amp * n_lvdt * lsb, lsb)
            lsb = C[(L.C_SPD_LSB) * W + l]
            r1 = B[(L.S_RDC1) * W + l]
            r2 = B[(L.S_RDC2) * W + l]
            w_rdc, r1n, r2n = biquad(
                w,
                r1,
                r2,
                C[(L.C_RDC_B0) * W + l],
                C[(L.C_RDC_B1) * W + l],
                C[(L.C_RDC_B2) * W + l],
                C[(L.C_RDC_A1) * W + l],
                C[(L.C_RDC_A2) * W + l],
            )
            B[(L.S_RDC1) * W + l] = r1n if abc else r1
            B[(L.S_RDC2) * W + l] = r2n if abc else r2
            w_meas = quantize((w_rdc if abc else w) + amp * n_spd * lsb, lsb)
            lsb = C[(L.C_CUR_LSB) * W + l]
            if abc:
                lsb_r = C[(L.C_RES_LSB) * W + l]
                d = p * (quantize(th + amp * n_res * lsb_r, lsb_r) - th)
                cd = 1.0 - 0.5 * d * d
                sd = d - d * d * d / 6.0
                cos_m = cos_e * cd - sin_e * sd
                sin_m = sin_e * cd + cos_e * sd
                ia, ib, ic = inverse_park(i_d, i_q, cos_e, sin_e)
                ia += i0
                ib += i0
                ic += i0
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

        # EACU: speed feedback, position/speed cascade, current demand
        aa1 = B[(L.S_AA1) * W + l]
        aa2 = B[(L.S_AA2) * W + l]
        w_aa, aa1n, aa2n = biquad(
            w_meas,
            aa1,
            aa2,
            C[(L.C_AA_B0) * W + l],
            C[(L.C_AA_B1) * W + l],
            C[(L.C_AA_B2) * W + l],
            C[(L.C_AA_A1) * W + l],
            C[(L.C_AA_A2) * W + l],
        )
        w_fb = w_aa if sampled else w_meas
        B[(L.S_AA1) * W + l] = aa1n if sampled else aa1
        B[(L.S_AA2) * W + l] = aa2n if sampled else aa2
        (
            B[(L.S_INT_POS) * W + l],
            B[(L.S_INT_SPD) * W + l],
            B[(L.S_SM1) * W + l],
            B[(L.S_SPD_CMD) * W + l],
            B[(L.S_SPD_REF) * W + l],
            B[(L.S_IQ_CMD) * W + l],
            isat,
        ) = cascade_update(
            B[(L.S_INT_POS) * W + l],
            B[(L.S_INT_SPD) * W + l],
            B[(L.S_SM1) * W + l],
            B[(L.S_POS_SP) * W + l],
            B[(L.S_SPD_CMD) * W + l],
            B[(L.S_SPD_REF) * W + l],
            B[(L.S_IQ_CMD) * W + l],
            position_mode,
            current_mode,
            brake,
            sampled,
            B[(R_TI + TI_POS) * W + l] != 0,
            B[(R_TI + TI_SPD) * W + l] != 0,
            B[(L.S_U0 + L.IN_SPEED_CMD) * W + l],
            B[(L.S_U0 + L.IN_CURRENT_CMD) * W + l],
            x_meas,
            w_fb,
            C[(L.C_WLIM) * W + l],
            C[(L.C_ILIM) * W + l],
            lead_k,
            C[(L.C_KX) * W + l],
            C[(L.C_KIX) * W + l],
            C[(L.C_DTPOS) * W + l],
            C[(L.C_KPW) * W + l],
            C[(L.C_KIW) * W + l],
            C[(L.C_DTSPD) * W + l],
            C[(L.C_SM_B0) * W + l],
            C[(L.C_SM_B1) * W + l],
            C[(L.C_SM_A1) * W + l],
        )
        B[(R_K + L.K_ISAT) * W + l] += 1 if isat else 0
        status = int(B[(R_TI + TI_STATUS) * W + l]) | (L.ST_ISAT if isat else 0)
        # field weakening (core.physics.eacu.field_weakening): here its test of the voltage at
        # i_d = 0; its roots lane by lane below, on the lanes where it acts (rare: high speed)
        iq_cmd = B[(L.S_IQ_CMD) * W + l]
        fw = dq and _weakening(
            iq_cmd,
            w_fb,
            C[(L.C_VFW) * W + l],
            C[(L.C_R) * W + l] + C[(L.C_RC) * W + l],
            C[(L.C_LQ) * W + l],
            C[(L.C_PSI) * W + l],
            p,
        )
        n_fw += 1 if fw else 0
        B[(R_T + T_FW) * W + l] = 1.0 if fw else 0.0
        B[(R_T + T_IDREF) * W + l] = 0.0
        B[(R_T + T_IQREF) * W + l] = iq_cmd
        B[(R_T + T_WFB) * W + l] = w_fb
        B[(R_T + T_IDM) * W + l] = id_m
        B[(R_T + T_IQM) * W + l] = iq_m
        B[(R_T + T_CD) * W + l] = cd
        B[(R_T + T_SD) * W + l] = sd
        B[(R_T + T_COSM) * W + l] = cos_m
        B[(R_T + T_SINM) * W + l] = sin_m
        B[(R_TI + TI_STATUS) * W + l] = status
        B[(R_T + T_IA) * W + l] = ia
        B[(R_T + T_IB) * W + l] = ib
        B[(R_T + T_IC) * W + l] = ic
        B[(R_T + T_XMEAS) * W + l] = x_meas
        B[(R_T + T_WMEAS) * W + l] = w_meas
    if n_fw > 0:
        for l in range(min(n, W)):
            if B[(R_T + T_FW) * W + l] != 0.0:
                B[(R_T + T_IDREF) * W + l], B[(R_T + T_IQREF) * W + l] = field_weakening(
                    B[(L.S_IQ_CMD) * W + l],
                    B[(R_T + T_WFB) * W + l],
                    dq,
                    C[(L.C_ILIM) * W + l],
                    C[(L.C_VFW) * W + l],
                    C[(L.C_R) * W + l] + C[(L.C_RC) * W + l],
                    C[(L.C_LD) * W + l],
                    C[(L.C_LQ) * W + l],
                    C[(L.C_PSI) * W + l],
                    C[(L.C_P) * W + l],
                )
    n_lim = 0
    for l in range(min(n, W)):
        p = C[(L.C_P) * W + l]
        id_m = B[(R_T + T_IDM) * W + l]
        iq_m = B[(R_T + T_IQM) * W + l]
        vd_c, vq_c, e_d, e_q = voltage_demand(
            B[(R_T + T_IDREF) * W + l],
            B[(R_T + T_IQREF) * W + l],
            B[(L.S_INT_IQ) * W + l],
            B[(L.S_INT_ID) * W + l],
            id_m,
            iq_m,
            B[(R_T + T_WFB) * W + l],
            dq,
            C[(L.C_KPI) * W + l],
            C[(L.C_FF) * W + l],
            p,
            C[(L.C_PSI) * W + l],
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
        )
        # the hard current limit (core.physics.eacu.current_limit): here its prediction test;
        # the limited voltage lane by lane below, on the lanes over the limit
        lim = _over_limit(
            vd_c,
            vq_c,
            id_m,
            iq_m,
            B[(R_T + T_WMEAS) * W + l],
            dq,
            C[(L.C_ILIM) * W + l],
            C[(L.C_R) * W + l] + C[(L.C_RC) * W + l],
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
            C[(L.C_INV_LD) * W + l],
            C[(L.C_INV_LQ) * W + l],
            C[(L.C_PSI) * W + l],
            p,
            C[(L.C_DT) * W + l],
        )
        n_lim += 1 if lim else 0
        B[(R_T + T_LIM) * W + l] = 1.0 if lim else 0.0
        B[(R_T + T_VDC) * W + l] = vd_c
        B[(R_T + T_VQC) * W + l] = vq_c
        B[(R_T + T_ED) * W + l] = e_d
        B[(R_T + T_EQ) * W + l] = e_q
    if n_lim > 0:
        for l in range(min(n, W)):
            if B[(R_T + T_LIM) * W + l] != 0.0:
                B[(R_T + T_VDC) * W + l], B[(R_T + T_VQC) * W + l], _ = current_limit(
                    B[(R_T + T_VDC) * W + l],
                    B[(R_T + T_VQC) * W + l],
                    B[(R_T + T_IDM) * W + l],
                    B[(R_T + T_IQM) * W + l],
                    B[(R_T + T_WMEAS) * W + l],
                    dq,
                    C[(L.C_ILIM) * W + l],
                    C[(L.C_VMAX) * W + l],
                    C[(L.C_R) * W + l] + C[(L.C_RC) * W + l],
                    C[(L.C_LD) * W + l],
                    C[(L.C_LQ) * W + l],
                    C[(L.C_INV_LD) * W + l],
                    C[(L.C_INV_LQ) * W + l],
                    C[(L.C_PSI) * W + l],
                    C[(L.C_P) * W + l],
                    C[(L.C_DT) * W + l],
                    abc,
                )
    n_sw = 0
    for l in range(min(n, W)):
        dt = C[(L.C_DT) * W + l]
        ilim = B[(R_T + T_LIM) * W + l] != 0.0  # current_limit returns limited on that path
        vd_c = B[(R_T + T_VDC) * W + l]
        vq_c = B[(R_T + T_VQC) * W + l]
        e_d = B[(R_T + T_ED) * W + l]
        e_q = B[(R_T + T_EQ) * W + l]
        cd = B[(R_T + T_CD) * W + l]
        sd = B[(R_T + T_SD) * W + l]
        status = int(B[(R_TI + TI_STATUS) * W + l])
        status |= L.ST_ISAT if ilim else 0
        v_max = C[(L.C_VMAX) * W + l]
        vd_l, vq_l, vsat_c = limit_circle(vd_c, vq_c, v_max)
        vq_k = min(max(vq_c, -v_max), v_max)
        vsat = vsat_c if dq else vq_k != vq_c
        vd_c = vd_l if dq else vd_c
        vq_c = vq_l if dq else vq_k
        va_c, vb_c, vc_c = inverse_park(vd_c, vq_c, B[(R_T + T_COSM) * W + l], B[(R_T + T_SINM) * W + l])
        v_a = va_c if abc else 0.0
        v_b = vb_c if abc else 0.0
        v_c = vc_c if abc else 0.0
        v_d = vd_c * cd - vq_c * sd if abc else vd_c
        v_q = vd_c * sd + vq_c * cd if abc else vq_c
        # the conditional integration of the current loop (core.physics.eacu.current_integrate)
        kii_dt = C[(L.C_KII) * W + l]
        old_q = B[(L.S_INT_IQ) * W + l]
        old_d = B[(L.S_INT_ID) * W + l]
        hold = vsat or ilim
        B[(L.S_INT_IQ) * W + l] = old_q if hold else old_q + kii_dt * e_q * dt
        B[(L.S_INT_ID) * W + l] = old_d if (hold or not dq) else old_d + kii_dt * e_d * dt
        B[(R_K + L.K_VSAT) * W + l] += 1 if vsat else 0
        n_sw += 1 if (abc and B[(L.S_U0 + L.IN_SWITCH_OPEN) * W + l] + 0.5 >= 1.0) else 0
        B[(R_TI + TI_STATUS) * W + l] = status | (L.ST_VSAT if vsat else 0)
        B[(R_T + T_VA) * W + l] = v_a
        B[(R_T + T_VB) * W + l] = v_b
        B[(R_T + T_VC) * W + l] = v_c
        B[(R_T + T_VD) * W + l] = v_d
        B[(R_T + T_VQ) * W + l] = v_q
        B[(R_T + T_VDEVD) * W + l] = 0.0
        B[(R_T + T_VDEVQ) * W + l] = 0.0
        B[(R_T + T_V0) * W + l] = 0.0
        B[(R_T + T_VDEV0) * W + l] = 0.0
    return n_sw


@inline_kernel
def _hold_series(psi):
    """``core.physics.inverter.stator_hold``'s Taylor series (its result for |psi| < 0.1), the
    same operations."""
    s2 = psi * psi
    a = 1.0 - s2 * (1.0 / 6.0 - s2 * (1.0 / 120.0 - s2 * (1.0 / 5040.0)))
    b = psi * (0.5 - s2 * (1.0 / 24.0 - s2 * (1.0 / 720.0 - s2 * (1.0 / 40320.0))))
    return a, b


@inline_kernel
def _weakening(iq_cmd, w_fb, v_fw, r, l_q, psi, p):
    """True where ``core.physics.eacu.field_weakening`` (dq) leaves its first return: the voltage
    of (0, iq_cmd) at w_fb does not fit in v_fw (c <= 0 false, NaN included).  The same operations
    as its first lines, so the test is its own."""
    we = p * w_fb
    xq = we * l_q
    e_q = r * iq_cmd + we * psi
    c = xq * xq * iq_cmd * iq_cmd + e_q * e_q - v_fw * v_fw
    return not (c <= 0.0)


@inline_kernel
def _over_limit(vd_c, vq_c, id_m, iq_m, w_m, dq, i_max, r, l_d, l_q, inv_ld, inv_lq, psi, p, dt):
    """True where ``core.physics.eacu.current_limit`` limits: its predicted end-of-step current
    is not within i_max (m2 <= i_max^2 false, NaN included); the same operations as its lines."""
    we = p * w_m
    gd = dt * inv_ld
    gq = dt * inv_lq
    fd = id_m + gd * (we * l_q * iq_m - r * id_m) if dq else 0.0
    fq = iq_m - gq * (r * iq_m + we * (l_d * id_m + psi))
    pd = fd + gd * vd_c if dq else 0.0
    pq = fq + gq * vq_c
    m2 = pd * pd + pq * pq
    return not (m2 <= i_max * i_max)


@kernel
def _faults_sw(B, C, n):
    """MBDO: the open-switch correction of the applied voltages, lane by lane where it is on."""
    for l in range(min(n, W)):
        sw = int(B[(L.S_U0 + L.IN_SWITCH_OPEN) * W + l] + 0.5)
        if sw == 0:
            continue
        # the clamp on the current predicted at the end of the step (core.step)
        p = C[(L.C_P) * W + l]
        w = B[(L.S_OMEGA_M) * W + l]
        i_d = B[(L.S_ID) * W + l]
        i_q = B[(L.S_IQ) * W + l]
        r_sw = (
            C[(L.C_R) * W + l] * _tfactor(C, l, L.C_ALPHA_CU, B[(L.S_TW) * W + l], True) + C[(L.C_RC) * W + l]
        )  # thermal feedback: R(T_winding)
        # the rates at the mean of the step's stator-frame hold (core.step)
        h_a, h_b = stator_hold(p * w * C[(L.C_DT) * W + l])
        v_d = B[(R_T + T_VD) * W + l]
        v_q = B[(R_T + T_VQ) * W + l]
        did0, diq0 = dq_derivatives(
            h_a * v_d + h_b * v_q,
            h_a * v_q - h_b * v_d,
            i_d,
            i_q,
            w,
            r_sw,
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
            B[(R_T + T_PSID) * W + l],
            B[(R_T + T_PSIQ) * W + l],
            B[(R_T + T_DPSID) * W + l],
            B[(R_T + T_DPSIQ) * W + l],
            p,
            C[(L.C_INV_LD) * W + l],
            C[(L.C_INV_LQ) * W + l],
        )
        node = B[(L.S_U0 + L.IN_TTS_ONSET) * W + l] >= 0.5
        dt = C[(L.C_DT) * W + l]
        inv_lq = C[(L.C_INV_LQ) * W + l]
        dv_d, dv_q, dv_a, dv_b, dv_c, dv_0 = open_switch_correction(
            B[(R_T + T_VA) * W + l],
            B[(R_T + T_VB) * W + l],
            B[(R_T + T_VC) * W + l],
            B[(R_T + T_IA) * W + l],
            B[(R_T + T_IB) * W + l],
            B[(R_T + T_IC) * W + l],
            sw,
            C[(L.C_VDC) * W + l],
            B[(R_T + T_COS) * W + l],
            B[(R_T + T_SIN) * W + l],
            i_d,
            i_q,
            did0,
            diq0,
            abs(p * w) > C[(L.C_WE_FE) * W + l],
            p * w,
            r_sw,
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
            C[(L.C_INV_LD) * W + l],
            inv_lq,
            dt,
            node,
            -dt
            * (r_sw * B[(L.S_I0Z) * W + l] + (p * w * B[(R_T + T_DPSI0) * W + l] if node else 0.0))
            * inv_lq,
            dt * ONE_THIRD * inv_lq if node else 0.0,
            h_a,
            h_b,
        )
        B[(R_T + T_V0) * W + l] += dv_0
        B[(R_T + T_VD) * W + l] += dv_d
        B[(R_T + T_VQ) * W + l] += dv_q
        B[(R_T + T_VA) * W + l] += dv_a
        B[(R_T + T_VB) * W + l] += dv_b
        B[(R_T + T_VC) * W + l] += dv_c


@kernel
def _devices(B, C, n):
    """Dead time and device drops of the abc PDU (core.physics.inverter.device_errors), after the
    MBDO correction as in the single step."""
    for l in range(min(n, W)):
        on = C[(L.C_VERR) * W + l] > 0.0
        cos_e = B[(R_T + T_COS) * W + l]
        sin_e = B[(R_T + T_SIN) * W + l]
        v3 = C[(L.C_VERR) * W + l] * ONE_THIRD
        n0 = C[(L.C_DT_N0) * W + l]
        n1 = C[(L.C_DT_N1) * W + l]
        n2 = C[(L.C_DT_N2) * W + l]
        n3 = C[(L.C_DT_N3) * W + l]
        d0 = C[(L.C_DT_D0) * W + l]
        d1 = C[(L.C_DT_D1) * W + l]
        d2 = C[(L.C_DT_D2) * W + l]
        d3 = C[(L.C_DT_D3) * W + l]
        i_hi = C[(L.C_DT_IHI) * W + l]
        i_lo = C[(L.C_DT_ILO) * W + l]
        e_a = leg_error_third(B[(R_T + T_IA) * W + l], n0, n1, n2, n3, d0, d1, d2, d3, i_hi, i_lo, v3)
        e_b = leg_error_third(B[(R_T + T_IB) * W + l], n0, n1, n2, n3, d0, d1, d2, d3, i_hi, i_lo, v3)
        e_c = leg_error_third(B[(R_T + T_IC) * W + l], n0, n1, n2, n3, d0, d1, d2, d3, i_hi, i_lo, v3)
        dv_d, dv_q, _, _, _ = dead_time_dq(e_a, e_b, e_c, cos_e, sin_e)
        v_d = B[(R_T + T_VD) * W + l]
        v_q = B[(R_T + T_VQ) * W + l]
        v_d = v_d + dv_d if on else v_d
        v_q = v_q + dv_q if on else v_q
        B[(R_T + T_VD) * W + l] = v_d
        B[(R_T + T_VQ) * W + l] = v_q
        # the common node connected (EMTTS): the zero sequence of the errors across the phases
        node = B[(L.S_U0 + L.IN_TTS_ONSET) * W + l] >= 0.5
        zn = on and node
        z = e_a + e_b + e_c
        v0 = B[(R_T + T_V0) * W + l]
        v0 = v0 + z if zn else v0
        B[(R_T + T_V0) * W + l] = v0
        # the phase-voltage outputs (core.step): the terminal voltage in the true frame, plus the
        # zero sequence a connected node lets through
        v_a, v_b, v_c = inverse_park(v_d, v_q, cos_e, sin_e)
        B[(R_T + T_VA) * W + l] = v_a + v0 if node else v_a
        B[(R_T + T_VB) * W + l] = v_b + v0 if node else v_b
        B[(R_T + T_VC) * W + l] = v_c + v0 if node else v_c
        share = C[(L.C_DEVSHARE) * W + l]
        B[(R_T + T_VDEVD) * W + l] = share * dv_d if on else 0.0
        B[(R_T + T_VDEVQ) * W + l] = share * dv_q if on else 0.0
        B[(R_T + T_VDEV0) * W + l] = share * z if zn else 0.0


@kernel
def _plant(B, C, n, poly, loaddep, loader, stops, dq, abc, elastic, tfb):
    """Motor, torque, friction, rotor and surface motion, loads, energy, thermal, outputs.  The
    stator-frame hold first: its series in a vector loop, its exact form (a sine and two
    divisions) lane by lane on the lanes past the series' range (|p w dt| >= 0.1, fast rotors)."""
    if abc:
        n_big = 0
        for l in range(min(n, W)):
            psi = C[(L.C_P) * W + l] * B[(L.S_OMEGA_M) * W + l] * C[(L.C_DT) * W + l]
            B[(R_T + T_HA) * W + l], B[(R_T + T_HB) * W + l] = _hold_series(psi)
            n_big += 1 if abs(psi) >= HOLD_SERIES_MAX else 0
        if n_big > 0:
            for l in range(min(n, W)):
                psi = C[(L.C_P) * W + l] * B[(L.S_OMEGA_M) * W + l] * C[(L.C_DT) * W + l]
                if abs(psi) >= HOLD_SERIES_MAX:
                    B[(R_T + T_HA) * W + l], B[(R_T + T_HB) * W + l] = stator_hold(psi)
    for l in range(min(n, W)):
        dt = C[(L.C_DT) * W + l]
        status = int(B[(R_TI + TI_STATUS) * W + l])
        free = B[(L.S_U0 + L.IN_ROTOR_CONDITION) * W + l] + 0.5 < 1.0
        brake = stops and B[(L.S_U0 + L.IN_BRAKE_RELEASE) * W + l] < 0.5
        eff = 1.0 - B[(L.S_U0 + L.IN_EFFICIENCY_LOSS) * W + l]
        wear = stops and B[(L.S_U0 + L.IN_BACKLASH_FAULT) * W + l] + 0.5 >= 1.0
        eta_d = C[(L.C_ETAD) * W + l] * eff
        eta_i = C[(L.C_ETAI) * W + l] * eff
        lead_k = C[(L.C_LEADK) * W + l]
        p = C[(L.C_P) * W + l]
        j_e = C[(L.C_JE) * W + l]
        w = B[(L.S_OMEGA_M) * W + l]
        th = B[(L.S_THETA_M) * W + l]
        i_d = B[(L.S_ID) * W + l] if dq else 0.0
        i_q = B[(L.S_IQ) * W + l]
        beta = B[(L.S_BETA_S) * W + l]
        ws = B[(L.S_OMEGA_S) * W + l]
        la = B[(R_T + T_LA) * W + l]
        f_rod = B[(R_T + T_FROD) * W + l]
        f_damp = B[(R_T + T_FDAMP) * W + l]
        t_ds = f_rod * lead_k
        x_r = th * lead_k
        v_r = w * lead_k
        psi_d = B[(R_T + T_PSID) * W + l]
        psi_q = B[(R_T + T_PSIQ) * W + l]
        dpsi_d = B[(R_T + T_DPSID) * W + l]
        dpsi_q = B[(R_T + T_DPSIQ) * W + l]
        dp_fault = B[(R_T + T_DP) * W + l]
        v_d = B[(R_T + T_VD) * W + l]
        v_q = B[(R_T + T_VQ) * W + l]
        vdev_d = B[(R_T + T_VDEVD) * W + l]
        vdev_q = B[(R_T + T_VDEVQ) * W + l]
        # abc levels: the mean of the stator-frame hold over the step (core.step)
        vm_d = v_d
        vm_q = v_q
        if abc:
            h_a = B[(R_T + T_HA) * W + l]
            h_b = B[(R_T + T_HB) * W + l]
            vm_d = h_a * v_d + h_b * v_q
            vm_q = h_a * v_q - h_b * v_d
            vdev_d, vdev_q = h_a * vdev_d + h_b * vdev_q, h_a * vdev_q - h_b * vdev_d

        # motor electrical dynamics (forward Euler; trapezoidal past its stability)
        # thermal feedback: copper resistance at the winding temperature
        r_cu = C[(L.C_R) * W + l] * _tfactor(C, l, L.C_ALPHA_CU, B[(L.S_TW) * W + l], tfb)
        r_tot = r_cu + C[(L.C_RC) * W + l]
        did, diq = dq_derivatives(
            vm_d,
            vm_q,
            i_d,
            i_q,
            w,
            r_tot,
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
            psi_d,
            psi_q,
            dpsi_d,
            dpsi_q,
            p,
            C[(L.C_INV_LD) * W + l],
            C[(L.C_INV_LQ) * W + l],
        )
        trap = dq and abs(p * w) > C[(L.C_WE_FE) * W + l]
        td, tq = dq_trapezoid_rates(
            did,
            diq,
            p * w,
            r_tot,
            C[(L.C_LD) * W + l],
            C[(L.C_LQ) * W + l],
            C[(L.C_INV_LD) * W + l],
            C[(L.C_INV_LQ) * W + l],
            dt,
        )
        did = td if trap else did
        diq = tq if trap else diq
        i_d1 = i_d + dt * did if dq else 0.0
        i_q1 = i_q + dt * diq
        im_d = 0.5 * (i_d + i_d1)
        im_q = 0.5 * (i_q + i_q1)
        p_dc, p_fe = dc_power(vm_d, vm_q, im_d, im_q, C[(L.C_VDC) * W + l], C[(L.C_KFE) * W + l])
        p_dev = -1.5 * (vdev_d * im_d + vdev_q * im_q)
        p_dc += dp_fault + p_dev
        ie_d = im_d if trap else i_d
        ie_q = im_q if trap else i_q
        i2 = 1.5 * (ie_d * im_d + ie_q * im_q)
        p_cu = r_cu * i2
        p_cond = C[(L.C_RC) * W + l] * i2 + p_dev
        # the zero-sequence circuit with the common node connected (core.step)
        node = abc and B[(L.S_U0 + L.IN_TTS_ONSET) * W + l] >= 0.5
        i_z = B[(L.S_I0Z) * W + l]
        v_0 = B[(R_T + T_V0) * W + l]
        dpsi_0 = B[(R_T + T_DPSI0) * W + l]  # the EMSE zero-sequence EMF p w dpsi_0 (core.step)
        i_z1 = i_z + dt * (v_0 - r_tot * i_z - p * w * dpsi_0) * C[(L.C_INV_LQ) * W + l]
        p_z = 3.0 * (0.5 * (i_z + i_z1))
        t_z = p * dpsi_0 * p_z if node else 0.0
        p_dev_z = -B[(R_T + T_VDEV0) * W + l] * p_z
        p_dc = p_dc + (v_0 * p_z + p_dev_z) if node else p_dc
        iz2 = i_z * p_z
        p_cu = p_cu + C[(L.C_R) * W + l] * iz2 if node else p_cu
        p_cond = p_cond + (C[(L.C_RC) * W + l] * iz2 + p_dev_z) if node else p_cond
        B[(L.S_I0Z) * W + l] = i_z1 if node else i_z
        B[(L.S_ID) * W + l] = i_d1
        B[(L.S_IQ) * W + l] = i_q1
        t_em = t_z + torque(
            im_d, im_q, C[(L.C_LD) * W + l], C[(L.C_LQ) * W + l], psi_d, psi_q, dpsi_d, dpsi_q, p
        )
        t_cog, _ = cogging(th, C[(L.C_TCOG) * W + l], C[(L.C_NCOG) * W + l])
        t_em = t_em + t_cog if (dq and C[(L.C_TCOG) * W + l] > 0.0) else t_em

        # rotor: screw friction, brake, rod endstops (elastic: the stop force loads the screw)
        t_load = B[(L.S_U0 + L.IN_MOTOR_LOAD) * W + l]
        pen_r = penetration(th, C[(L.C_THMIN) * W + l], C[(L.C_THMAX) * W + l]) if elastic else 0.0
        t_ds = t_ds + C[(L.C_KSTOP_R) * W + l] * pen_r if elastic else t_ds
        t_a = t_em - t_ds - t_load
        t_brake = C[(L.C_BRAKET) * W + l] if brake else 0.0
        t_f, stick, fmode = karnopp(
            w,
            t_a,
            t_ds,
            C[(L.C_W0) * W + l],
            eta_d,
            eta_i,
            C[(L.C_TNLD) * W + l] * B[(L.S_VISC) * W + l],  # thermal feedback: lubricant drags
            C[(L.C_TNDB) * W + l] * B[(L.S_VISC) * W + l],
            C[(L.C_STICTION) * W + l],
            t_brake,
            loaddep,
        )
        if elastic:
            th_free, w_free, at_stop = integrate_elastic(
                th, w, (t_a - t_f) * C[(L.C_INV_JE) * W + l], dt, pen_r, C[(L.C_DSTOP_R) * W + l]
            )
        else:
            th_free, w_free, at_stop = integrate_with_stops(
                th,
                w,
                (t_a - t_f) * C[(L.C_INV_JE) * W + l],
                dt,
                C[(L.C_THMIN) * W + l],
                C[(L.C_THMAX) * W + l],
                stops,
            )
        if not free:
            w1 = w
            th1 = th + dt * w
        elif stick:
            w1 = 0.0
            th1 = th
        else:
            w1 = w_free
            th1 = th_free
        stuck = free and stick
        rod_stop = free and (not stick) and at_stop
        B[(R_K + L.K_STICK) * W + l] += 1 if stuck else 0
        B[(R_K + L.K_ENDSTOP) * W + l] += 1 if rod_stop else 0
        status |= (L.ST_STICK if stuck else 0) | (L.ST_ROD_STOP if rod_stop else 0)
        wm = 0.5 * (w + w1)
        d_ke = 0.5 * j_e * (w1 * w1 - w * w)
        w_forces = dt * (t_a - t_f) * wm
        w_reset = d_ke - w_forces
        e_load = B[(L.S_E_LOAD) * W + l]
        e_brake = B[(L.S_E_BRAKE) * W + l]
        e_screw = B[(L.S_E_SCREW) * W + l]
        e_stop = B[(L.S_E_STOP) * W + l]
        e_load = e_load - w_reset if not free else e_load
        e_brake = e_brake - w_reset if (stuck and brake) else e_brake
        e_screw = e_screw - w_reset if (stuck and not brake) else e_screw
        e_stop = e_stop - w_reset if (free and not stick) else e_stop
        e_f = dt * t_f * wm
        e_b = dt * t_brake * abs(wm)
        e_brake = e_brake + e_b if brake else e_brake
        e_screw = e_screw + (e_f - e_b) if brake else e_screw + e_f
        B[(R_K + L.K_BRAKE) * W + l] += 1 if brake else 0
        status |= L.ST_BRAKE if brake else 0
        e_load += dt * t_load * wm
        B[(L.S_OMEGA_M) * W + l] = w1
        B[(L.S_THETA_M) * W + l] = th1

        # loading actuator and surface
        m_sp = B[(L.S_U0 + L.IN_HINGE_MOMENT) * W + l]
        m1 = B[(L.S_MLOAD) * W + l]
        m2 = B[(L.S_MLOAD2) * W + l]
        m1n, m2n = loader_step(
            m_sp,
            m1,
            m2,
            C[(L.C_LDA11) * W + l],
            C[(L.C_LDA12) * W + l],
            C[(L.C_LDA21) * W + l],
            C[(L.C_LDA22) * W + l],
            C[(L.C_LDB1) * W + l],
            C[(L.C_LDB2) * W + l],
        )
        m_app = m1 if loader else m_sp
        B[(L.S_MLOAD) * W + l] = m1n if loader else m1
        B[(L.S_MLOAD2) * W + l] = m2n if loader else m2
        t_piv = (
            pivot_friction(ws, C[(L.C_PIVB) * W + l], C[(L.C_PIVC) * W + l], C[(L.C_PIVW0) * W + l])
            if stops
            else 0.0
        )
        t_net_s = la * f_rod - m_app - t_piv
        if elastic:
            pen_s = penetration(beta, C[(L.C_BSMIN) * W + l], C[(L.C_BSMAX) * W + l])
            t_net_s -= C[(L.C_KSTOP_S) * W + l] * pen_s
            beta1, ws1, s_stop = integrate_elastic(
                beta, ws, t_net_s * C[(L.C_INV_JS) * W + l], dt, pen_s, C[(L.C_DSTOP_S) * W + l]
            )
        else:
            beta1, ws1, s_stop = integrate_with_stops(
                beta,
                ws,
                t_net_s * C[(L.C_INV_JS) * W + l],
                dt,
                C[(L.C_BSMIN) * W + l],
                C[(L.C_BSMAX) * W + l],
                stops,
            )
        B[(R_K + L.K_ENDSTOP) * W + l] += 1 if s_stop else 0
        status |= L.ST_SURF_STOP if s_stop else 0
        wsm = 0.5 * (ws + ws1)
        js = C[(L.C_JS) * W + l]
        e_stop -= 0.5 * js * (ws1 * ws1 - ws * ws) - dt * t_net_s * wsm
        B[(L.S_E_PIVOT) * W + l] += dt * t_piv * wsm
        e_load += dt * m_app * wsm
        B[(L.S_E_LOAD) * W + l] = e_load
        B[(L.S_E_BRAKE) * W + l] = e_brake
        B[(L.S_E_SCREW) * W + l] = e_screw
        B[(L.S_E_STOP) * W + l] = e_stop
        xs = B[(L.S_XS) * W + l]
        B[(L.S_XS) * W + l] = xs if poly else xs + dt * la * ws1
        B[(L.S_OMEGA_S) * W + l] = ws1
        B[(L.S_BETA_S) * W + l] = beta1
        B[(L.S_E_DAMP) * W + l] += dt * f_damp * (wm * lead_k - la * wsm)

        # electrical energy and heat
        B[(L.S_E_DC) * W + l] += dt * p_dc
        B[(L.S_E_CU) * W + l] += dt * p_cu
        B[(L.S_E_COND) * W + l] += dt * p_cond
        B[(L.S_E_FE) * W + l] += dt * p_fe
        B[(L.S_E_FAULT) * W + l] += dt * dp_fault
        gap = B[(L.S_BACKLASH) * W + l]
        B[(L.S_BACKLASH) * W + l] = (
            min(gap + dt * C[(L.C_BK_RATE) * W + l] * abs(v_r * f_rod), C[(L.C_BK_MAX) * W + l])
            if wear
            else gap
        )
        ia = B[(R_T + T_IA) * W + l]
        ib = B[(R_T + T_IB) * W + l]
        ic = B[(R_T + T_IC) * W + l]
        a = C[(L.C_OFA) * W + l]
        fa = B[(L.S_IA_F) * W + l]
        fb = B[(L.S_IB_F) * W + l]
        fc = B[(L.S_IC_F) * W + l]
        B[(L.S_IA_F) * W + l] = fa + a * (ia - fa) if abc else fa
        B[(L.S_IB_F) * W + l] = fb + a * (ib - fb) if abc else fb
        B[(L.S_IC_F) * W + l] = fc + a * (ic - fc) if abc else fc
        tw = B[(L.S_TW) * W + l]
        th_h = B[(L.S_TH) * W + l]
        tp = B[(L.S_TP) * W + l]
        tm = B[(L.S_TM) * W + l]  # thermal feedback: magnet and screw nodes, viscosity ratio
        ts = B[(L.S_TS) * W + l]
        nu = B[(L.S_VISC) * W + l]
        dtw, dth, dtp, dtm, dts = thermal_derivatives(
            tw,
            th_h,
            tp,
            tm,
            ts,
            p_cu + dp_fault,
            p_fe,
            p_cond,
            t_f * wm - t_brake * abs(wm),
            C[(L.C_TAMB) * W + l],
            C[(L.C_INV_CW) * W + l],
            C[(L.C_G_WH) * W + l],
            C[(L.C_INV_CH) * W + l],
            C[(L.C_G_HA) * W + l],
            C[(L.C_INV_CP) * W + l],
            C[(L.C_G_PA) * W + l],
            C[(L.C_INV_CM) * W + l],
            C[(L.C_G_MW) * W + l],
            C[(L.C_G_MH) * W + l],
            C[(L.C_ROTOR_SHARE) * W + l],
            C[(L.C_INV_CS) * W + l],
            C[(L.C_G_SA) * W + l],
        )
        B[(L.S_TW) * W + l] = tw + dt * dtw if abc else tw
        B[(L.S_TH) * W + l] = th_h + dt * dth if abc else th_h
        B[(L.S_TP) * W + l] = tp + dt * dtp if abc else tp
        on = tfb and abc and C[(L.C_TFB) * W + l] != 0.0  # the feedback's nodes run (core.step)
        B[(L.S_TM) * W + l] = tm + dt * dtm if on else tm
        B[(L.S_TS) * W + l] = ts + dt * dts if on else ts
        B[(L.S_VISC) * W + l] = viscosity_step(nu, C[(L.C_VISC_B) * W + l], dt * dts) if on else nu
        B[(R_K + L.K_STEP) * W + l] += 1

        B[(R_Y + L.Y_XR) * W + l] = x_r
        B[(R_Y + L.Y_BETA) * W + l] = beta
        B[(R_Y + L.Y_OMEGA_S) * W + l] = ws
        B[(R_Y + L.Y_OMEGA_M) * W + l] = w
        B[(R_Y + L.Y_THETA) * W + l] = th
        B[(R_Y + L.Y_ID) * W + l] = i_d
        B[(R_Y + L.Y_IQ) * W + l] = i_q
        B[(R_Y + L.Y_VD) * W + l] = v_d
        B[(R_Y + L.Y_VQ) * W + l] = v_q
        B[(R_Y + L.Y_TM) * W + l] = t_em
        B[(R_Y + L.Y_TF) * W + l] = t_f
        B[(R_Y + L.Y_F) * W + l] = f_rod
        B[(R_Y + L.Y_MLOAD) * W + l] = m_app
        B[(R_Y + L.Y_LA) * W + l] = la
        B[(R_Y + L.Y_IDC) * W + l] = p_dc * C[(L.C_INV_VDC) * W + l]
        B[(R_Y + L.Y_PDC) * W + l] = p_dc
        B[(R_Y + L.Y_FMODE) * W + l] = fmode
        B[(R_Y + L.Y_STATUS) * W + l] = status


@kernel
def _outputs(B, n):
    """The outputs that are copies of state and scratch rows (a separate loop: one loop with all
    of them has more memory dependences than LLVM's loop vectoriser analyses)."""
    for l in range(min(n, W)):
        B[(R_Y + L.Y_XR_MEAS) * W + l] = B[(R_T + T_XMEAS) * W + l]
        B[(R_Y + L.Y_POS_CMD) * W + l] = B[(L.S_POS_SP) * W + l]
        B[(R_Y + L.Y_OMEGA_MEAS) * W + l] = B[(R_T + T_WMEAS) * W + l]
        B[(R_Y + L.Y_SPD_REF) * W + l] = B[(L.S_SPD_REF) * W + l]
        B[(R_Y + L.Y_IQ_CMD) * W + l] = B[(L.S_IQ_CMD) * W + l]
        B[(R_Y + L.Y_IA) * W + l] = B[(L.S_IA_F) * W + l]
        B[(R_Y + L.Y_IB) * W + l] = B[(L.S_IB_F) * W + l]
        B[(R_Y + L.Y_IC) * W + l] = B[(L.S_IC_F) * W + l]
        B[(R_Y + L.Y_VA) * W + l] = B[(R_T + T_VA) * W + l]
        B[(R_Y + L.Y_VB) * W + l] = B[(R_T + T_VB) * W + l]
        B[(R_Y + L.Y_VC) * W + l] = B[(R_T + T_VC) * W + l]
        B[(R_Y + L.Y_TW) * W + l] = B[(L.S_TW) * W + l]
        B[(R_Y + L.Y_TH) * W + l] = B[(L.S_TH) * W + l]
        B[(R_Y + L.Y_TP) * W + l] = B[(L.S_TP) * W + l]
        B[(R_Y + L.Y_I0) * W + l] = B[(R_T + T_I0) * W + l]
        B[(R_Y + L.Y_TTS) * W + l] = B[(L.S_TTS) * W + l]
        B[(R_Y + L.Y_BACKLASH) * W + l] = B[(L.S_BACKLASH) * W + l]
        B[(R_Y + L.Y_TMAG) * W + l] = B[(L.S_TM) * W + l]
        B[(R_Y + L.Y_TSCR) * W + l] = B[(L.S_TS) * W + l]


@kernel
def soa_step(B, U, C, CA, n, fl):
    """One step of lanes 0..n-1 of block B (``core.step.step`` for each lane)."""
    poly = fl[L.F_POLY] != 0
    loaddep = fl[L.F_LOADDEP] != 0
    loader = fl[L.F_LOADER] != 0
    stops = fl[L.F_STOPS] != 0
    sampled = fl[L.F_SAMPLED] != 0
    dq = fl[L.F_DQ] != 0
    abc = fl[L.F_ABC] != 0
    elastic = fl[L.F_ELASTIC] != 0
    quiet = True  # no lane with sensor noise or thermal feedback
    for l in range(min(n, W)):
        quiet &= not (C[(L.C_NOISE) * W + l] > 0.0 or C[(L.C_TFB) * W + l] != 0.0)
    if quiet and poly and loaddep and loader and stops and sampled and dq and abc and elastic:
        # the full level without noise and thermal feedback: the flags are constants here, so
        # LLVM drops the branches and selects of the disabled features (the same operations)
        _phases(B, U, C, CA, n, True, True, True, True, True, True, True, True, False, False)
    else:
        _phases(B, U, C, CA, n, poly, loaddep, loader, stops, sampled, dq, abc, elastic, True, True)
    _outputs(B, n)
    _guard(B, C, n)


@inline_kernel
def _phases(B, U, C, CA, n, poly, loaddep, loader, stops, sampled, dq, abc, elastic, noise, tfb):
    """The phases up to the plant, for ``soa_step``'s two paths (inlined there, so that the
    constant flags of its fast path reach LLVM as constants)."""
    if _inputs(B, U, C, n, poly, stops, sampled, dq, abc, tfb) > 0:
        _faults_em(B, C, CA, n, dq)
    if _control(B, C, n, stops, sampled, dq, abc, noise) > 0:
        _faults_sw(B, C, n)
    if abc:
        _devices(B, C, n)
    _plant(B, C, n, poly, loaddep, loader, stops, dq, abc, elastic, tfb)


@kernel
def _guard(B, C, n):
    """``core.step``'s non-finite guard for each lane (``states_finite``, row by row across the
    lanes): the safe state and clean outputs on the lanes with a non-finite state."""
    bad = 0
    for l in range(min(n, W)):  # the sum in a register, the state rows unrolled
        chk = 0.0
        for i in range(L.S_U0):  # v - v: 0 if finite, NaN otherwise (as the step)
            v = B[i * W + l]
            chk += v - v
        B[(R_T + T_CHK) * W + l] = chk
        bad += 0 if chk == 0.0 else 1
    if bad > 0:
        for l in range(min(n, W)):
            if B[(R_T + T_CHK) * W + l] != 0.0:
                safe_state(
                    B,
                    l,
                    W,
                    C[(L.C_TAMB) * W + l],
                    B[(R_T + T_TH0) * W + l],
                    B[(R_T + T_BETA0) * W + l],
                    B[(R_T + T_XS0) * W + l],
                )
                B[(R_K + L.K_RESET) * W + l] += 1
                for i in range(L.N_OUTPUTS):
                    if not math.isfinite(B[(R_Y + i) * W + l]):
                        B[(R_Y + i) * W + l] = 0.0
                B[(R_Y + L.Y_STATUS) * W + l] = float(int(B[(R_Y + L.Y_STATUS) * W + l]) | L.ST_RESET)


@kernel
def _filter_outputs(B, n, sig, flt, sos, Z, first):
    """The anti-alias sections (``core.drivers.record.sos_filter``) on the recorded output rows;
    ``first``: the run's first step, which sets each section to the steady state of its input
    (``core.drivers.record.sos_steady``).  The row offsets come from ``sig`` at run time, so the
    indices are unsigned (``np.uint64``): Numba then emits no negative-index wraparound and LLVM
    sees affine accesses it vectorises."""
    n_sec = sos.shape[0]
    m = np.uint64(min(n, W))
    for j in range(sig.shape[0]):
        if flt[j] == 0:
            continue
        row = np.uint64((R_Y + sig[j]) * W)
        for s in range(n_sec):
            b0 = sos[s, 0]
            b1 = sos[s, 1]
            b2 = sos[s, 2]
            a1 = sos[s, 3]
            a2 = sos[s, 4]
            z1 = np.uint64(((j * n_sec + s) * 2) * W)
            z2 = z1 + np.uint64(W)
            if first:  # outside the lane loop: the loop of every other step has no select
                g = (b0 + b1 + b2) / (1.0 + a1 + a2)
                for l in range(m):
                    v = B[row + l]
                    yv = g * v
                    Z[z2 + l] = b2 * v - a2 * yv
                    Z[z1 + l] = yv - b0 * v
            for l in range(m):
                v = B[row + l]
                y = b0 * v + Z[z1 + l]
                Z[z1 + l] = b1 * v - a1 * y + Z[z2 + l]
                Z[z2 + l] = b2 * v - a2 * y
                B[row + l] = y


@kernel
def soa_record_block(B, F, C, CA, n, fl, sig, flt, sos, Z, OUT, n_frame, n_dec, ACC, WRITTEN):
    """``core.drivers.record.record_run`` for lanes 0..n-1 of block B: frame f's inputs ``F[f]``
    (flat N_INPUTS x W) held ``n_frame`` steps; records ``OUT[r, j, l]``; a lane whose state
    turns non-finite stops recording (``WRITTEN[l]`` records) but keeps stepping with the others.
    ``Z`` holds the filter states (flat n_sig x n_sec x 2 x W)."""
    n_rec = OUT.shape[0]
    n_sig = sig.shape[0]
    for l in range(min(n, W)):
        WRITTEN[l] = -1
    r = 0
    left = n_dec
    first = True
    for f in range(F.shape[0]):
        U = F[f]
        for _ in range(n_frame):
            soa_step(B, U, C, CA, n, fl)
            for l in range(min(n, W)):
                ACC[l] += abs(B[(R_Y + L.Y_PDC) * W + l]) * C[L.C_DT * W + l]
            _filter_outputs(B, n, sig, flt, sos, Z, first)
            first = False
            left -= 1
            if left == 0:
                left = n_dec
                if r < n_rec:
                    for l in range(min(n, W)):  # the states' finite check, vectorised as _guard's
                        chk = 0.0
                        for i in range(L.N_STATES):
                            v = B[i * W + l]
                            chk += v - v
                        WRITTEN[l] = r if (WRITTEN[l] < 0 and chk != 0.0) else WRITTEN[l]
                    for j in range(n_sig):
                        row = (R_Y + sig[j]) * W
                        for l in range(min(n, W)):
                            OUT[r, j, l] = B[row + l]
                    r += 1
    for l in range(min(n, W)):
        if WRITTEN[l] < 0:
            WRITTEN[l] = r


@parallel_kernel
def soa_record(BB, FB, CB, CAB, NL, fl, sig, flt, sos, ZB, OUTB, n_frame, n_dec, ACCB, WB):
    """Blocks of lanes in parallel across cores (Numba threads); block b has NL[b] lanes."""
    for b in prange(BB.shape[0]):
        soa_record_block(
            BB[b],
            FB[b],
            CB[b],
            CAB[b],
            NL[b],
            fl,
            sig,
            flt,
            sos,
            ZB[b],
            OUTB[b],
            n_frame,
            n_dec,
            ACCB[b],
            WB[b],
        )
