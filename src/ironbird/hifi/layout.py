"""Named indices of the high-fidelity model's arrays (continuous state, hifi coefficients, the
held vector of the zero-order holds, the digital EACU state, recorded hifi-only signals).

Continuous state ``y`` (integrated by the variable-step solver), in this order:

====  ==============  =======  ==========================================================
 #    name            unit     meaning
====  ==============  =======  ==========================================================
 0-2  i_a, i_b, i_c   A        phase currents of the star-connected abc PMSM
 3    twist           rad      screw compliance deflection theta_m - theta_n (rotor minus nut angle)
 4    omega_m         rad/s    motor rotor speed
 5    theta_n         rad      screw angle at the nut (rod position x_r = theta_n * lead/2pi)
 6    omega_n         rad/s    screw speed at the nut
 7    beta_s          rad      surface deflection
 8    omega_s         rad/s    surface rate
 9    d_struct        m        structural deflection x_r - x_pin (x_pin: massless rod-end pin node
                               between the structure and the pin/bore contact)
10-11 m_load, m_load_d N*m     loading actuator moment and its rate / w_n
12-14 t_winding, t_housing, t_pdu   K   thermal network
15    x_lvdt          m        LVDT demodulator output
16-17 res_err, omega_res       resolver tracking-loop error theta_m - theta_res and speed
18-20 is_a, is_b, is_c A       current sensor outputs
21-23 if_a, if_b, if_c A       abc output filter sent to the rig (as the real-time V13 filter)
24    brake_eng       1        brake engagement 0 (released) .. 1 (engaged)
25    i_short         A        EMTTS: current in the shorted section of phase a (0 when healthy)
26    tts_fraction    1        EMTTS: shorted-turn fraction W of phase a (0 when healthy)
27    backlash        m        equivalent rod-end / ball-screw backlash b (the contact dead band)
28-29 t_magnet, t_screw  K     thermal feedback: rotor magnet and ball screw nodes
30-41 energy integrators, J: DC source, copper, conduction, iron, screw friction, screw damping,
      brake, pivot friction, structural damping, endstops, work on the loads, fault dissipation
      (the EMTTS breakdown path R_f i_f^2 and the elastic energy removed by backlash wear)
====  ==============  =======  ==========================================================

Digital EACU state ``cs`` (changes only at sample instants; zero-order hold in between): the
position/speed/current integrators, the anti-alias and smoothing filter states, the held
setpoint, speed command, speed reference and current demand, and the three held phase-voltage
commands.  Integer state ``ks``: PRBS register, loop countdowns, event counters.
"""

# --- continuous state ---------------------------------------------------------------------------
Y_STATES = (
    ("i_a", "A", 1.0),
    ("i_b", "A", 1.0),
    ("i_c", "A", 1.0),
    ("twist", "rad", 1e-3),
    ("omega_m", "rad/s", 1.0),
    ("theta_n", "rad", 1.0),
    ("omega_n", "rad/s", 1.0),
    ("beta_s", "rad", 1e-3),
    ("omega_s", "rad/s", 1e-3),
    ("d_struct", "m", 1e-6),
    ("m_load", "N*m", 1.0),
    ("m_load_d", "N*m", 1.0),
    ("t_winding", "K", 1.0),
    ("t_housing", "K", 1.0),
    ("t_pdu", "K", 1.0),
    ("x_lvdt", "m", 1e-3),
    ("res_err", "rad", 1e-4),
    ("omega_res", "rad/s", 1.0),
    ("is_a", "A", 1.0),
    ("is_b", "A", 1.0),
    ("is_c", "A", 1.0),
    ("if_a", "A", 1.0),
    ("if_b", "A", 1.0),
    ("if_c", "A", 1.0),
    ("brake_eng", "1", 1.0),
    ("i_short", "A", 1.0),
    ("tts_fraction", "1", 1e-3),
    ("backlash", "m", 1e-6),
    ("t_magnet", "K", 1.0),
    ("t_screw", "K", 1.0),
    ("e_dc", "J", 1.0),
    ("e_copper", "J", 1.0),
    ("e_conduction", "J", 1.0),
    ("e_iron", "J", 1.0),
    ("e_screw_friction", "J", 1.0),
    ("e_screw_damping", "J", 1.0),
    ("e_brake", "J", 1.0),
    ("e_pivot_friction", "J", 1.0),
    ("e_damping", "J", 1.0),
    ("e_endstop", "J", 1.0),
    ("e_load", "J", 1.0),
    ("e_fault", "J", 1.0),
)
Y_NAMES = tuple(n for n, _, _ in Y_STATES)
Y_UNITS = tuple(u for _, u, _ in Y_STATES)
Y_SCALES = tuple(s for _, _, s in Y_STATES)
N_Y = len(Y_STATES)
(
    Y_IA,
    Y_IB,
    Y_IC,
    Y_PHI,
    Y_W,
    Y_THN,
    Y_WN,
    Y_BETA,
    Y_WS,
    Y_DS,
    Y_ML,
    Y_MLD,
    Y_TW,
    Y_THH,
    Y_TP,
    Y_XL,
    Y_EPS,
    Y_WR,
    Y_ISA,
    Y_ISB,
    Y_ISC,
    Y_IFA,
    Y_IFB,
    Y_IFC,
    Y_BRK,
    Y_ISH,
    Y_TTS,
    Y_BKL,
    Y_TMAG,
    Y_TSCR,
    Y_EDC,
    Y_ECU,
    Y_ECOND,
    Y_EFE,
    Y_ESCREW,
    Y_ESDAMP,
    Y_EBRAKE,
    Y_EPIV,
    Y_EDAMP,
    Y_ESTOP,
    Y_ELOAD,
    Y_EFAULT,
) = range(N_Y)
Y_ENERGY_FIRST = Y_EDC
LOSS_STATES = (Y_ECU, Y_ECOND, Y_EFE, Y_ESCREW, Y_ESDAMP, Y_EBRAKE, Y_EPIV, Y_EDAMP, Y_ESTOP, Y_EFAULT)

# --- hifi coefficients (built from the [hifi] group and the shared parameters) -----------------
H_COEFFS = (
    "v_dead",
    "i_dead",
    "dev_share",
    "j_r",
    "j_n",
    "inv_jr",
    "inv_jn",
    "k_th",
    "c_th",
    "k_struct",
    "b_struct",
    "k_contact",
    "k_stop",
    "b_stop",
    "w_contact",
    "k_stop_s",
    "b_stop_s",
    "w_contact_s",
    "la0",
    "w_fric",
    "w_strib",
    "w_brake",
    "inv_tau_brake",
    "w_lvdt",
    "wn_res",
    "z_res",
    "w_cur",
    "w_of",
    "x_s0",
    "r_fa",
    "r_fb",
    "r_fc",
    "l_fa",
    "l_fb",
    "l_fc",
    "w_ld",
    "z_ld",
    "piv_w",
    "half_gap",
    "ecc_gain",
    "tts_r_f",
    "tts_k_ref",
    "tts_ea_ev",
    "tts_t_ref",
    "tts_w_init",
    "tts_w_max",
    "bk_rate",
    "bk_max",
    "bk_init",
)
(
    H_VDEAD,
    H_IDEAD,
    H_DEVSHARE,
    H_JR,
    H_JN,
    H_INV_JR,
    H_INV_JN,
    H_KTH,
    H_CTH,
    H_KS,
    H_BS,
    H_KC,
    H_KSTOP,
    H_BSTOP,
    H_WC,
    H_KSTOP_S,
    H_BSTOP_S,
    H_WC_S,
    H_LA0,
    H_WFRIC,
    H_WSTRIB,
    H_WBRAKE,
    H_INV_TAUB,
    H_WLVDT,
    H_WNRES,
    H_ZRES,
    H_WCUR,
    H_WOF,
    H_XS0,
    H_RFA,
    H_RFB,
    H_RFC,
    H_LFA,
    H_LFB,
    H_LFC,
    H_WLD,
    H_ZLD,
    H_PIVW,
    H_HGAP,
    H_ECCK,
    H_RF,
    H_TTS_KREF,
    H_TTS_EA,
    H_TTS_TREF,
    H_TTS_WINIT,
    H_TTS_WMAX,
    H_BK_RATE,
    H_BK_MAX,
    H_BK_INIT,
) = range(len(H_COEFFS))
N_H = len(H_COEFFS)

# --- held vector (zero-order hold over one current-loop period) ----------------------------------
# the fault inputs of core.catalog (held like every input): eccentricity, tts_onset, switch_open,
# backlash_fault; Q_SA..Q_SC the EMSE per-phase flux scales evaluated from the eccentricity
(
    Q_VA,
    Q_VB,
    Q_VC,
    Q_MSP,
    Q_TLOAD,
    Q_BRAKE,
    Q_ROTOR,
    Q_WIMP,
    Q_MAGDEG,
    Q_EFFLOSS,
    Q_ECC,
    Q_TTS,
    Q_SWITCH,
    Q_BKF,
    Q_SA,
    Q_SB,
    Q_SC,
) = range(17)
N_Q = 17

# --- digital EACU state -----------------------------------------------------------------------------
(
    CS_INT_POS,
    CS_INT_SPD,
    CS_INT_IQ,
    CS_INT_ID,
    CS_AA1,
    CS_AA2,
    CS_SM1,
    CS_POS_SP,
    CS_SPD_CMD,
    CS_SPD_REF,
    CS_IQ_CMD,
    CS_X_MEAS,
    CS_W_MEAS,
    CS_ID_M,
    CS_IQ_M,
) = range(15)
CS_EACU = CS_INT_POS  # the EACU state block (core.physics.eacu E_* order) starts here
N_CS = 15
CS_NAMES = (
    "int_pos",
    "int_spd",
    "int_iq",
    "int_id",
    "aa_z1",
    "aa_z2",
    "sm_z1",
    "pos_sp",
    "spd_cmd",
    "spd_ref",
    "iq_cmd",
)  # the digital states (the rest are sample values)

(
    KS_PRBS,
    KS_SP_CNT,
    KS_POS_CNT,
    KS_SPD_CNT,
    KS_VSAT,
    KS_ISAT,
    KS_ROD_STOP,
    KS_SURF_STOP,
    KS_BRAKE,
    KS_STEPS,
) = range(10)
KS_EACU = KS_SP_CNT  # the EACU countdown block (core.physics.eacu EK_* order) starts here
N_KS = 10

# --- recorded hifi-only signals (besides the real-time OUTPUTS names) -------------------------------
EXTRA_OUTPUTS = (
    ("phase_current_a_a", "A", "phase a current (unfiltered)"),
    ("phase_current_b_a", "A", "phase b current (unfiltered)"),
    ("phase_current_c_a", "A", "phase c current (unfiltered)"),
    ("phase_current_sum_a", "A", "i_a + i_b + i_c (0 for a healthy star connection)"),
    ("neutral_voltage_v", "V", "star-point voltage against the DC midpoint"),
    ("dead_time_voltage_a_v", "V", "dead-time voltage error of leg a"),
    ("nut_speed_rad_s", "rad/s", "screw speed at the nut (downstream of the screw compliance)"),
    ("screw_twist_rad", "rad", "rotor angle minus screw angle at the nut"),
    ("rod_end_pin_position_m", "m", "rod-end pin position (between structure and pin/bore contact)"),
    ("lever_arm_rate_m_s", "m/s", "d l_a / dt from eq. 4"),
    ("endstop_force_n", "N", "elastic rod endstop force on the rod (positive pushes it to extend)"),
    ("brake_torque_nm", "N*m", "brake friction torque on the rotor"),
    ("brake_engagement", "1", "brake engagement 0..1"),
    ("winding_resistance_ohm", "ohm", "phase a winding resistance at the winding temperature"),
    ("lvdt_output_m", "m", "LVDT demodulator output before the ADC"),
    ("resolver_angle_rad", "rad", "resolver tracking-loop angle before the ADC"),
    ("resolver_speed_rad_s", "rad/s", "resolver tracking-loop speed before the ADC"),
    ("solver_steps", "1", "accepted solver steps within the current-loop period"),
    ("short_current_a", "A", "EMTTS: current in the shorted section of phase a"),
    ("fault_current_a", "A", "EMTTS: current in the insulation-breakdown path R_f (i_a - i_short)"),
    ("rod_end_deflection_m", "m", "x_r - x_s: rod minus surface-side position through the exact linkage"),
)
EXTRA_NAMES = tuple(n for n, _, _ in EXTRA_OUTPUTS)
(
    X_IA,
    X_IB,
    X_IC,
    X_ISUM,
    X_VN,
    X_DVA,
    X_WN,
    X_TWIST,
    X_XP,
    X_DLA,
    X_FSTOP,
    X_TBRAKE,
    X_BRK,
    X_RA,
    X_XL,
    X_THR,
    X_WR,
    X_NSTEPS,
    X_ISH,
    X_IFLT,
    X_DEFL,
) = range(len(EXTRA_OUTPUTS))
N_X = len(EXTRA_OUTPUTS)
