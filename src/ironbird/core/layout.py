"""Named indices of the flat arrays a compiled step works on.

One place defines the layout of every array the kernels read or write:

* ``u``  per-step inputs (``INPUTS``), float64[N_INPUTS]
* ``x``  float state: physical states, controller states, held inputs, energy integrators
* ``ks`` int64 state: step counter, PRBS register, event counters
* ``c``  float coefficients derived offline from a parameter set (``ironbird.sim.coefficients``)
* ``fl`` int64 feature flags of the fidelity level
* ``y``  recorded outputs (``OUTPUTS``)

Kernels use the integer constants; Python code uses the ``*_NAMES``/``*_UNITS`` tuples to build
named views.  Inputs and outputs are the tables of ``core.catalog`` (names, units, ranges,
defaults, meanings): the tuples here and the ``IN_*``/``Y_*`` indices (looked up by name, plain
ints the compiled code folds in) are derived from them.  Sign conventions: rod position ``x_r``
positive = extension; surface angle ``beta_s`` positive in the direction an extending rod drives
it; external loads (shaft torque, hinge moment) positive = opposing positive motion.
"""

from ironbird.core import catalog

# --- inputs: one row per step (the table is core.catalog.INPUTS) ----------------------------------
INPUTS = tuple((s.name, s.unit, s.meaning) for s in catalog.INPUTS)  # (name, unit, meaning)
INPUT_NAMES = tuple(s.name for s in catalog.INPUTS)
INPUT_UNITS = tuple(s.unit for s in catalog.INPUTS)
N_INPUTS = len(INPUTS)

IN_MODE = INPUT_NAMES.index("mode")
IN_POSITION_CMD = INPUT_NAMES.index("position_cmd_m")
IN_SPEED_CMD = INPUT_NAMES.index("speed_cmd_rad_s")
IN_CURRENT_CMD = INPUT_NAMES.index("current_cmd_a")
IN_BRAKE_RELEASE = INPUT_NAMES.index("brake_release")
IN_HINGE_MOMENT = INPUT_NAMES.index("hinge_moment_nm")
IN_MOTOR_LOAD = INPUT_NAMES.index("motor_load_torque_nm")
IN_ROTOR_CONDITION = INPUT_NAMES.index("rotor_condition")
IN_IMPOSED_SPEED = INPUT_NAMES.index("imposed_speed_rad_s")
IN_MAGNET_DEGRADATION = INPUT_NAMES.index("magnet_degradation")
IN_EFFICIENCY_LOSS = INPUT_NAMES.index("efficiency_loss")
IN_ECCENTRICITY = INPUT_NAMES.index("eccentricity")
IN_TTS_ONSET = INPUT_NAMES.index("tts_onset")
IN_SWITCH_OPEN = INPUT_NAMES.index("switch_open")
IN_BACKLASH_FAULT = INPUT_NAMES.index("backlash_fault")

MODE_POSITION = 0
MODE_SPEED = 1
MODE_CURRENT = 2
ROTOR_FREE = 0
ROTOR_BLOCKED = 1
ROTOR_IMPOSED = 2

# Allowed closed range of each input; outside it the step clamps and counts (status word).
INPUT_RANGES = {s.name: s.range for s in catalog.INPUTS}
# Values an input holds before any valid sample arrived (the others start at 0).
INPUT_DEFAULTS = {s.name: s.default for s in catalog.INPUTS if s.default != 0.0}

# --- float state ---------------------------------------------------------------------------------
# (name, unit, meaning).  Physical and controller states first, then bookkeeping.
STATES = (
    ("i_d", "A", "d-axis stator current"),
    ("i_q", "A", "q-axis stator current (the DC-equivalent motor current below V10)"),
    ("omega_m", "rad/s", "rotor speed"),
    ("theta_m", "rad", "rotor (screw) angle; rod position x_r = theta_m * lead / (2 pi)"),
    ("beta_s", "rad", "surface deflection"),
    ("omega_s", "rad/s", "surface angular rate"),
    ("x_s", "m", "kinematic rod-end position at the surface (integrated only with the exact lever arm)"),
    ("int_pos", "m/s", "position PI integrator (rod speed)"),
    ("int_spd", "A", "speed PI integrator (q current)"),
    ("int_iq", "V", "q current PI integrator"),
    ("int_id", "V", "d current PI integrator"),
    ("aa_z1", "rad/s", "anti-aliasing filter state 1 (speed feedback)"),
    ("aa_z2", "rad/s", "anti-aliasing filter state 2 (speed feedback)"),
    ("sm_z1", "rad/s", "smoothing filter state (speed command)"),
    ("pos_sp", "m", "position setpoint held from the last FCC sample"),
    ("spd_cmd", "rad/s", "speed command held from the last position-loop sample"),
    ("spd_ref", "rad/s", "smoothed speed reference held from the last speed-loop sample"),
    ("iq_cmd", "A", "q current demand held from the last speed-loop sample"),
    ("m_load", "N*m", "loading actuator applied moment (state 1 of 2)"),
    ("m_load2", "N*m", "loading actuator state 2 of 2"),
    ("ia_f", "A", "abc output filter, phase a"),
    ("ib_f", "A", "abc output filter, phase b"),
    ("ic_f", "A", "abc output filter, phase c"),
    ("t_winding", "K", "winding temperature"),
    ("t_housing", "K", "motor housing temperature"),
    ("t_pdu", "K", "power drive unit temperature"),
    ("backlash", "m", "equivalent rod-end backlash (dead-band width)"),
    ("e_el_prev", "m", "elastic deflection of the rod/surface compliance at the previous step"),
    ("tts_fraction", "1", "EMTTS shorted-turn fraction of phase a"),
    ("tts_g0", "1", "EMTTS map gains held from the last speed-loop sample (8 values)"),
    ("tts_g1", "1", ""),
    ("tts_g2", "A/V", ""),
    ("tts_g3", "A/V", ""),
    ("tts_g4", "W/A^2", ""),
    ("tts_g5", "W/V^2", ""),
    ("tts_g6", "W/(A*V)", ""),
    ("tts_g7", "W/(A*V)", ""),
    ("rdc_z1", "rad/s", "resolver-to-digital speed output filter state 1 (abc levels)"),
    ("rdc_z2", "rad/s", "resolver-to-digital speed output filter state 2 (abc levels)"),
    # thermal feedback (core.physics.thermal): rotor/magnet node, screw node, lubricant viscosity
    ("t_magnet", "K", "rotor magnet temperature"),
    ("t_screw", "K", "ball screw / nut temperature"),
    ("visc_ratio", "1", "lubricant viscosity ratio nu(T_screw)/nu(T_ref), scales the screw drag torques"),
    ("i_zero", "A", "zero-sequence current through the connected common node (EMTTS): its own circuit"),
    # energy integrators, J
    ("e_dc", "J", "energy drawn from the DC source"),
    ("e_copper", "J", "winding copper losses"),
    ("e_conduction", "J", "inverter conduction losses"),
    ("e_iron", "J", "iron losses"),
    ("e_screw_friction", "J", "nut/screw friction losses (incl. stick resets)"),
    ("e_brake", "J", "brake dissipation"),
    ("e_pivot_friction", "J", "surface pivot friction losses"),
    ("e_damping", "J", "rod/surface compliance damping losses"),
    ("e_endstop", "J", "kinetic energy absorbed by endstop impacts"),
    ("e_fault", "J", "change of dissipation caused by a turn-to-turn short (EMTTS)"),
    ("e_load", "J", "work done on the external loads (shaft torque, hinge moment, speed-imposing rig)"),
)
STATE_NAMES = tuple(n for n, _, _ in STATES)
STATE_UNITS = tuple(u for _, u, _ in STATES)
S_ID, S_IQ, S_OMEGA_M, S_THETA_M, S_BETA_S, S_OMEGA_S, S_XS = 0, 1, 2, 3, 4, 5, 6
S_EACU = 7  # the EACU's state block, in core.physics.eacu's E_* order
S_INT_POS, S_INT_SPD, S_INT_IQ, S_INT_ID = 7, 8, 9, 10
S_AA1, S_AA2, S_SM1 = 11, 12, 13
S_POS_SP, S_SPD_CMD, S_SPD_REF, S_IQ_CMD = 14, 15, 16, 17
S_MLOAD, S_MLOAD2 = 18, 19
S_IA_F, S_IB_F, S_IC_F = 20, 21, 22
S_TW, S_TH, S_TP = 23, 24, 25
S_BACKLASH = 26
S_EL_PREV = 27
S_TTS = 28
S_TTS_G = 29  # 8 held map gains
S_RDC1, S_RDC2 = 37, 38
S_TM, S_TS, S_VISC = 39, 40, 41  # thermal feedback: magnet, screw temperatures, viscosity ratio
S_I0Z = 42
(
    S_E_DC,
    S_E_CU,
    S_E_COND,
    S_E_FE,
    S_E_SCREW,
    S_E_BRAKE,
    S_E_PIVOT,
    S_E_DAMP,
    S_E_STOP,
    S_E_FAULT,
    S_E_LOAD,
) = range(43, 54)
S_U0 = 54  # last valid value of each input (N_INPUTS entries)
N_STATES = S_U0 + N_INPUTS
N_ENERGY_FIRST, N_ENERGY_LAST = S_E_DC, S_E_LOAD

# --- integer state ---------------------------------------------------------------------------------
K_STEP = 0  # steps taken
K_PRBS = 1  # PRBS shift register (31-bit LFSR)
K_NONFINITE = 2  # inputs replaced by their last valid value (NaN/inf)
K_CLAMPED = 3  # inputs clamped into INPUT_RANGES
K_VSAT = 4  # steps with the inverter voltage limit active
K_ISAT = 5  # speed-loop samples with the current demand saturated
K_STICK = 6  # steps with the screw sticking
K_ENDSTOP = 7  # steps in contact with an endstop (rod or surface)
K_BRAKE = 8  # steps with the brake engaged
K_EACU = 9  # the EACU's countdown block, in core.physics.eacu's EK_* order
K_SP_CNT = 9  # steps until the next FCC setpoint sample
K_POS_CNT = 10  # steps until the next position-loop sample
K_SPD_CNT = 11  # steps until the next speed-loop sample
K_LINKAGE = 12  # steps with the surface outside the linkage's working range
K_RESET = 13  # safe-state resets after a state turned non-finite
N_KSTATES = 14
KSTATE_NAMES = (
    "steps",
    "prbs",
    "nonfinite_inputs",
    "clamped_inputs",
    "voltage_saturated_steps",
    "current_saturated_samples",
    "stick_steps",
    "endstop_steps",
    "brake_engaged_steps",
    "setpoint_countdown",
    "position_countdown",
    "speed_countdown",
    "linkage_range_steps",
    "nonfinite_resets",
)

# --- level flags ---------------------------------------------------------------------------------
F_POLY = 0  # V2+: polynomial lever arm (eq. 5-6) instead of exact 3-bar (eq. 2-4)
F_LOADDEP = 1  # V7+: load-dependent Karnopp friction (Table 3) instead of constant friction
F_LOADER = 2  # V7+: iron-bird loading actuator dynamics
F_STOPS = 3  # V8+: endstops, brake, rod-end backlash, pivot friction
F_SAMPLED = 4  # V9+: multi-rate sampled loops, quantisation, anti-alias and smoothing filters
F_DQ = 5  # V10+: dq PMSM, inverter vector limit, cogging, Clarke/Park, dq control
F_ABC = 6  # V12+: abc PDU (dead time, device drops), abc phase outputs and output filter, thermal
F_ELASTIC = 7  # full+: elastic endstops, screw axial compliance in series with the rod's
N_FLAGS = 8

# --- coefficients (built by ironbird.sim.coefficients from a parameter set) ---------------------------------
COEFFS = (
    "dt",
    "v_dc",
    "r_c",
    "k_fe",
    "v_max",
    "p",
    "r",
    "l_d",
    "l_q",
    "psi",
    "j_e",
    "t_cog",
    "n_cog",
    "n_sp",
    "n_pos",
    "n_spd",
    "k_x",
    "ki_x",
    "dt_pos",
    "kp_w",
    "ki_w",
    "dt_spd",
    "kp_i",
    "ki_i",
    "w_lim",
    "i_lim",
    "aa_b0",
    "aa_b1",
    "aa_b2",
    "aa_a1",
    "aa_a2",
    "sm_b0",
    "sm_b1",
    "sm_a1",
    "lvdt_lsb",
    "res_lsb",
    "spd_lsb",
    "cur_lsb",
    "noise",
    "lead_k",
    "eta_d",
    "eta_i",
    "t_nld",
    "t_ndb",
    "stiction",
    "w0",
    "es",
    "rs",
    "beta0",
    "len0",
    "p1",
    "p2",
    "p3",
    "p4",
    "k_t",
    "b_t",
    "j_s",
    "piv_b",
    "piv_c",
    "piv_w0",
    "ld_a11",
    "ld_a12",
    "ld_a21",
    "ld_a22",
    "ld_b1",
    "ld_b2",
    "xr_min",
    "xr_max",
    "bs_min",
    "bs_max",
    "k_stop_r",
    "b_stop_r",
    "den_stop_r",
    "k_stop_s",
    "b_stop_s",
    "den_stop_s",
    "brake_t",
    "t_amb",
    "inv_cw",
    "g_wh",
    "inv_ch",
    "g_ha",
    "inv_cp",
    "g_pa",
    "of_a",
    # reciprocals and derived limits, so that the step multiplies instead of dividing
    "inv_ld",
    "inv_lq",
    "inv_je",
    "inv_js",
    "inv_vdc",
    "th_min",
    "th_max",
    "ff",  # 1.0: dq decoupling / back-EMF feedforward in the current loop
    "we_fe",  # electrical speed [rad/s] above which the currents integrate trapezoidally
    # averaged dead time and device drops of the abc PDU (core.physics.inverter.device_errors)
    "v_err",  # per-phase voltage error at full current sign: V_dc t_dead f_pwm + V_f [V]
    "dev_share",  # share V_f / v_err of that error that the devices dissipate (0..1)
    # the smoothed sign of a phase current, tanh(i / i_band) as core.physics.inverter's fraction
    # in i itself (leg_error_third): numerator and denominator coefficients, saturation currents
    "dt_n0",  # -135135 / i_band [1/A]
    "dt_n1",  # -17325 / i_band^3 [1/A^3]
    "dt_n2",  # -378 / i_band^5 [1/A^5]
    "dt_n3",  # -1 / i_band^7 [1/A^7]
    "dt_d0",  # 135135 [1]
    "dt_d1",  # 62370 / i_band^2 [1/A^2]
    "dt_d2",  # 3150 / i_band^4 [1/A^4]
    "dt_d3",  # 28 / i_band^6 [1/A^6]
    "dt_ihi",  # +TANH_SAT_X i_band [A]: the sign is +1 from here
    "dt_ilo",  # -TANH_SAT_X i_band [A]: the sign is -1 from here
    "v_fw",  # steady-state voltage [V] above which the current loop weakens the field
    "rdc_b0",  # resolver-to-digital speed output (sim.design.resolver_speed_filter), abc levels
    "rdc_b1",
    "rdc_b2",
    "rdc_a1",
    "rdc_a2",
    "beta_lo",
    "beta_hi",  # the linkage's working range [rad] (kinematics.min/max_surface_angle)
    # faults: Arrhenius growth of the short, its map grid, backlash wear
    "tts_k_ref",
    "tts_ea_ev",
    "tts_t_ref",
    "tts_w_init",
    "tts_w_max",
    "tts_we_max",
    "bk_rate",
    "bk_max",
    # thermal feedback (core.physics.thermal; 0 coefficients: the isothermal model, bit for bit)
    "t_ref",  # temperature [K] at which motor.resistance_ohm, flux_linkage_wb, the screw drags hold
    "alpha_cu",  # copper resistance temperature coefficient [1/K]
    "alpha_br",  # magnet remanence (flux linkage) temperature coefficient [1/K]
    "visc_b",  # lubricant viscosity-temperature coefficient [1/K]: nu = nu_ref exp(-b (T - T_ref))
    "inv_cm",  # 1 / rotor (magnet) heat capacity [K/J]
    "g_mw",  # magnet -> winding conductance across the air gap [W/K]
    "g_mh",  # magnet -> housing conductance through shaft and bearings [W/K]
    "rotor_share",  # share of the iron losses dissipated in the rotor (magnet eddy currents)
    "inv_cs",  # 1 / screw heat capacity [K/J]
    "g_sa",  # screw -> ambient conductance [W/K]
    "tfb",  # 1.0: some feedback coefficient or rotor coupling is not 0 (the magnet/screw nodes run)
)
(
    C_DT,
    C_VDC,
    C_RC,
    C_KFE,
    C_VMAX,
    C_P,
    C_R,
    C_LD,
    C_LQ,
    C_PSI,
    C_JE,
    C_TCOG,
    C_NCOG,
    C_NSP,
    C_NPOS,
    C_NSPD,
    C_KX,
    C_KIX,
    C_DTPOS,
    C_KPW,
    C_KIW,
    C_DTSPD,
    C_KPI,
    C_KII,
    C_WLIM,
    C_ILIM,
    C_AA_B0,
    C_AA_B1,
    C_AA_B2,
    C_AA_A1,
    C_AA_A2,
    C_SM_B0,
    C_SM_B1,
    C_SM_A1,
    C_LVDT_LSB,
    C_RES_LSB,
    C_SPD_LSB,
    C_CUR_LSB,
    C_NOISE,
    C_LEADK,
    C_ETAD,
    C_ETAI,
    C_TNLD,
    C_TNDB,
    C_STICTION,
    C_W0,
    C_ES,
    C_RS,
    C_BETA0,
    C_LEN0,
    C_P1,
    C_P2,
    C_P3,
    C_P4,
    C_KT,
    C_BT,
    C_JS,
    C_PIVB,
    C_PIVC,
    C_PIVW0,
    C_LDA11,
    C_LDA12,
    C_LDA21,
    C_LDA22,
    C_LDB1,
    C_LDB2,
    C_XRMIN,
    C_XRMAX,
    C_BSMIN,
    C_BSMAX,
    C_KSTOP_R,
    C_BSTOP_R,
    C_DSTOP_R,
    C_KSTOP_S,
    C_BSTOP_S,
    C_DSTOP_S,
    C_BRAKET,
    C_TAMB,
    C_INV_CW,
    C_G_WH,
    C_INV_CH,
    C_G_HA,
    C_INV_CP,
    C_G_PA,
    C_OFA,
    C_INV_LD,
    C_INV_LQ,
    C_INV_JE,
    C_INV_JS,
    C_INV_VDC,
    C_THMIN,
    C_THMAX,
    C_FF,
    C_WE_FE,
    C_VERR,
    C_DEVSHARE,
    C_DT_N0,
    C_DT_N1,
    C_DT_N2,
    C_DT_N3,
    C_DT_D0,
    C_DT_D1,
    C_DT_D2,
    C_DT_D3,
    C_DT_IHI,
    C_DT_ILO,
    C_VFW,
    C_RDC_B0,
    C_RDC_B1,
    C_RDC_B2,
    C_RDC_A1,
    C_RDC_A2,
    C_BETA_LO,
    C_BETA_HI,
    C_TTS_KREF,
    C_TTS_EA,
    C_TTS_TREF,
    C_TTS_WINIT,
    C_TTS_WMAX,
    C_TTS_WEMAX,
    C_BK_RATE,
    C_BK_MAX,
    C_TREF,
    C_ALPHA_CU,
    C_ALPHA_BR,
    C_VISC_B,
    C_INV_CM,
    C_G_MW,
    C_G_MH,
    C_ROTOR_SHARE,
    C_INV_CS,
    C_G_SA,
    C_TFB,
) = range(len(COEFFS))
C_IN_LO = len(COEFFS)  # N_INPUTS lower input bounds
C_IN_HI = C_IN_LO + N_INPUTS  # N_INPUTS upper input bounds
C_TTS_MAP = C_IN_HI + N_INPUTS  # EMTTS map (core.physics.faults.TTS_NF x TTS_NW x TTS_NV)
C_ECC_MAP = C_TTS_MAP + 16 * 32 * 8  # EMSE map in Fourier form (ECC_NE x 6)
C_ECC_Z = C_ECC_MAP + 10 * 6  # EMSE zero-sequence magnet flux in Fourier form (ECC_NE x 2)
N_COEFFS = C_ECC_Z + 10 * 2

# --- recorded outputs (the table is core.catalog.OUTPUTS) ---------------------------------------
OUTPUTS = tuple((s.name, s.unit, s.meaning) for s in catalog.OUTPUTS)  # (name, unit, meaning)
OUTPUT_NAMES = tuple(s.name for s in catalog.OUTPUTS)
OUTPUT_UNITS = tuple(s.unit for s in catalog.OUTPUTS)
N_OUTPUTS = len(OUTPUTS)
(
    Y_XR,
    Y_XR_MEAS,
    Y_POS_CMD,
    Y_BETA,
    Y_OMEGA_S,
    Y_OMEGA_M,
    Y_OMEGA_MEAS,
    Y_THETA,
    Y_SPD_REF,
    Y_IQ_CMD,
    Y_ID,
    Y_IQ,
    Y_VD,
    Y_VQ,
    Y_IA,
    Y_IB,
    Y_IC,
    Y_VA,
    Y_VB,
    Y_VC,
    Y_TM,
    Y_TF,
    Y_F,
    Y_MLOAD,
    Y_LA,
    Y_IDC,
    Y_PDC,
    Y_TW,
    Y_TH,
    Y_TP,
    Y_FMODE,
    Y_STATUS,
    Y_EDC,
    Y_ELOSS,
    Y_ESTORED,
    Y_ELOAD,
    Y_I0,
    Y_TTS,
    Y_BACKLASH,
    Y_TMAG,
    Y_TSCR,
) = (
    OUTPUT_NAMES.index(n)
    for n in (
        "rod_position_m",
        "rod_position_measured_m",
        "position_setpoint_m",
        "surface_angle_rad",
        "surface_rate_rad_s",
        "rotor_speed_rad_s",
        "rotor_speed_measured_rad_s",
        "rotor_angle_rad",
        "speed_reference_rad_s",
        "current_demand_a",
        "i_d_a",
        "i_q_a",
        "v_d_v",
        "v_q_v",
        "i_a_a",
        "i_b_a",
        "i_c_a",
        "v_a_v",
        "v_b_v",
        "v_c_v",
        "motor_torque_nm",
        "friction_torque_nm",
        "rod_force_n",
        "hinge_moment_applied_nm",
        "lever_arm_m",
        "dc_current_a",
        "dc_power_w",
        "winding_temperature_k",
        "housing_temperature_k",
        "pdu_temperature_k",
        "friction_mode",
        "status",
        "energy_dc_j",
        "energy_losses_j",
        "energy_stored_j",
        "energy_load_j",
        "common_node_current_a",
        "tts_fraction",
        "backlash_m",
        "magnet_temperature_k",
        "screw_temperature_k",
    )
)

# status word bits (catalog.STATUS_BITS): ST_LINKAGE, the surface is outside the linkage's working
# range; ST_RESET, a state turned non-finite and the actuator was reset to its safe state
_BITS = {name: bit for name, bit, _ in catalog.STATUS_BITS}
(ST_VSAT, ST_ISAT, ST_STICK, ST_ROD_STOP, ST_SURF_STOP, ST_BRAKE, ST_INPUT, ST_LINKAGE, ST_RESET) = (
    _BITS[n]
    for n in (
        "voltage_saturated",
        "current_saturated",
        "stick",
        "rod_endstop",
        "surface_endstop",
        "brake",
        "input_rejected",
        "linkage_range",
        "nonfinite_reset",
    )
)
