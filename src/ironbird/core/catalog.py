"""The catalogue: every input, output and fault of the actuator model, once.

Three tables and one rate, plain data (no kernel code):

* ``INPUTS``  -- one :class:`Signal` per step input, in the order of the ``u`` array;
* ``OUTPUTS`` -- one :class:`Signal` per recorded output, in the order of the ``y`` array;
* ``FAULTS``  -- one :class:`Fault` per degradation of Table 5 (V15-V21), in level order;
* ``FRAME_RATE_HZ`` -- the data-exchange rate: one input row per frame (rig link, campaigns).

``core.layout`` derives its name/unit tuples, ranges, defaults and index constants from the
signal tables; ``sim.levels`` derives the fault levels V15-V22 from the fault table; the ICD
generator (``link.icd``), the FMU model description (``fmu.exporter``), the campaign spec and
schedule (``campaign``), the batch simulator (``sim.batch``) and the generated tables of the docs
(``tools/doctables.py``) read these tables.

Adding a signal or a fault
--------------------------
*An input or output*: append a :class:`Signal` to ``INPUTS`` or ``OUTPUTS`` (the array order is
the table order), add its index constant in ``core/layout.py`` (``IN_*`` / ``Y_*``, looked up by
name) and the kernel code that reads or writes it (``core/step.py`` and the lane kernel
``core/soa.py``).  It then appears in ``ironbird icd --list`` (``slot`` puts it into generated
ICDs), in the FMU model description, in ``sim.batch.RECORDABLE`` (outputs with ``recordable``),
in campaign ``[record] signals`` and ``[inputs.*]`` modifiers (continuous inputs that inject no
fault) and in the generated docs tables (``python tools/doctables.py``).

*A fault*: its kernel input must exist (above); append a :class:`Fault` with the next Table-5
level.  It then is a level (``ironbird levels``), a ``--fault CODE=...`` of ``export-fmu``, a
campaign fault class with its settings, schedule and labels, and a row of ``docs/faults.md``.
``tests/test_catalog.py`` checks the tables against the kernel layout and that a new entry reaches
every consumer.
"""

#: data-exchange rate of the rig link and of campaign runs: one input row per 2 ms frame
FRAME_RATE_HZ = 500.0

#: signal kinds: a real value; a whole value (mode, selector; never filtered, an FMI "discrete"
#: variable, an ICD integer); a bit word of flags (as discrete)
KINDS = ("continuous", "discrete", "status")

#: how a fault's input carries it: the input is the severity (graded, may ramp); the input
#: selects one of 1..max (a switch); the input steps to ``on_value`` at the onset
INJECTIONS = ("scale", "switch", "step")


#: the bits of the ``status`` output word: (name, value, meaning); ``core.layout.ST_*`` are these
STATUS_BITS = (
    ("voltage_saturated", 1, "voltage sat"),
    ("current_saturated", 2, "current sat"),
    ("stick", 4, "stick"),
    ("rod_endstop", 8, "rod endstop"),
    ("surface_endstop", 16, "surface endstop"),
    ("brake", 32, "brake engaged"),
    ("input_rejected", 64, "input rejected"),
    ("linkage_range", 128, "surface outside the linkage's working range"),
    ("nonfinite_reset", 256, "safe-state reset after a non-finite state"),
)


class Signal:
    """One input or output of the step.

    ``range``: closed range of an input, the step clamps into it (None for outputs);
    ``default``: value of an input before any valid sample arrived; ``icd``: its signal name in a
    link ICD (unique per direction); ``slot``: its position among an actuator's signals in a
    generated ICD (None: offered, not generated); ``recordable``: an output the lane kernel
    computes, so a campaign may record it.
    """

    __slots__ = ("default", "icd", "kind", "meaning", "name", "range", "recordable", "slot", "unit")

    def __init__(self, name, unit, kind, range, meaning, *, icd, slot=None, default=0.0, recordable=True):
        self.name = name
        self.unit = unit
        self.kind = kind
        self.range = range
        self.meaning = meaning
        self.default = default
        self.icd = icd
        self.slot = slot
        self.recordable = recordable

    def __repr__(self):
        return f"Signal({self.name!r}, {self.unit!r}, {self.kind!r})"


class Fault:
    """One degradation of Table 5.

    ``level``: the Table-5 level holding it on (V15-V21); ``text``: that level's description;
    ``input``: the step input that injects it; ``on_value``: the input's value at that level (for
    ``switch`` and ``step`` faults the value that switches it on); ``injection``: one of
    ``INJECTIONS``; ``severity_unit``: unit of a campaign's ``label_severity``; ``label``: the
    output a campaign labels the severity with (None: the frame's input for ``scale`` faults, 1
    otherwise) and ``label_baseline`` the parameter subtracted from it (the healthy value);
    ``fault_map``: the offline map the kernel reads while it is on (``"tts"``, ``"ecc"``, None);
    ``min_level``: the lowest level that models it (its kernel flags); ``states``: float states
    its level integrates on top of ``full``'s; ``settings``: (campaign key, parameter name) of the
    fault-model parameters a campaign may set; ``model`` and ``signature``: how it is modelled and
    where it shows (docs).
    """

    __slots__ = (
        "code",
        "fault_map",
        "injection",
        "input",
        "label",
        "label_baseline",
        "level",
        "min_level",
        "model",
        "name",
        "on_value",
        "settings",
        "severity_unit",
        "signature",
        "states",
        "text",
    )

    def __init__(
        self,
        code,
        name,
        level,
        text,
        input,
        on_value,
        injection,
        severity_unit,
        *,
        min_level,
        model,
        signature,
        label=None,
        label_baseline=None,
        fault_map=None,
        states=(),
        settings=(),
    ):
        self.code = code
        self.name = name
        self.level = level
        self.text = text
        self.input = input
        self.on_value = on_value
        self.injection = injection
        self.severity_unit = severity_unit
        self.label = label
        self.label_baseline = label_baseline
        self.fault_map = fault_map
        self.min_level = min_level
        self.states = states
        self.settings = settings
        self.model = model
        self.signature = signature

    def __repr__(self):
        return f"Fault({self.code!r}, {self.input!r}, {self.on_value!r})"


_C, _D, _S = KINDS

INPUTS = (
    Signal(
        "mode",
        "1",
        _D,
        (0.0, 2.0),
        "control mode: 0 position, 1 speed, 2 current (q-axis)",
        icd="mode",
        slot=2,
    ),
    Signal(
        "position_cmd_m",
        "m",
        _C,
        (-2.0, 2.0),
        "rod position setpoint from the flight control computer",
        icd="position_cmd",
        slot=0,
    ),
    Signal(
        "speed_cmd_rad_s",
        "rad/s",
        _C,
        (-5000.0, 5000.0),
        "rotor speed demand (speed mode)",
        icd="speed_cmd",
        slot=3,
    ),
    Signal(
        "current_cmd_a",
        "A",
        _C,
        (-1000.0, 1000.0),
        "q-axis current demand (current mode)",
        icd="current_cmd",
        slot=4,
    ),
    Signal(
        "brake_release",
        "1",
        _D,
        (0.0, 1.0),
        "1 = brake coil energised (released), 0 = normally-closed brake engaged",
        icd="brake_release",
        slot=1,
        default=1.0,
    ),
    Signal(
        "hinge_moment_nm",
        "N*m",
        _C,
        (-1e6, 1e6),
        "hinge-moment setpoint of the loading actuator; positive opposes positive deflection",
        icd="hinge_moment",
        slot=5,
    ),
    Signal(
        "motor_load_torque_nm",
        "N*m",
        _C,
        (-1e4, 1e4),
        "external torque on the motor shaft; positive opposes positive rotation",
        icd="motor_load_torque",
    ),
    Signal(
        "rotor_condition",
        "1",
        _D,
        (0.0, 2.0),
        "0 free rotor, 1 blocked rotor, 2 imposed rotor speed",
        icd="rotor_condition",
    ),
    Signal(
        "imposed_speed_rad_s",
        "rad/s",
        _C,
        (-5000.0, 5000.0),
        "rotor speed when rotor_condition = 2",
        icd="imposed_speed",
    ),
    Signal(
        "magnet_degradation",
        "1",
        _C,
        (0.0, 0.95),
        "EMDMD severity 0..0.95 (flux scaled by 1 - severity)",
        icd="magnet_degradation",
        slot=6,
    ),
    Signal(
        "efficiency_loss",
        "1",
        _C,
        (0.0, 0.95),
        "MTEL severity 0..0.95 (screw efficiencies scaled by 1 - severity)",
        icd="efficiency_loss",
        slot=7,
    ),
    Signal(
        "eccentricity",
        "1",
        _C,
        (0.0, 0.9),
        "EMSE relative static eccentricity 0..0.9",
        icd="eccentricity",
        slot=8,
    ),
    Signal(
        "tts_onset",
        "1",
        _D,
        (0.0, 1.0),
        "EMTTS: 1 = turn-to-turn short present in phase a (grows with temperature), 0 = healthy",
        icd="tts_onset",
        slot=9,
    ),
    Signal(
        "switch_open",
        "1",
        _D,
        (0.0, 6.0),
        "MBDO: open inverter switch 0 none, 1/2 phase a upper/lower, 3/4 b, 5/6 c",
        icd="switch_open",
        slot=10,
    ),
    Signal(
        "backlash_fault",
        "1",
        _D,
        (0.0, 2.0),
        "backlash wear: 0 none, 1 MTBCKL (ball screw), 2 REBCKL (rod end)",
        icd="backlash_fault",
        slot=11,
    ),
)

OUTPUTS = (
    Signal(
        "rod_position_m",
        "m",
        _C,
        None,
        "rod position x_r (upstream of the rod-end compliance)",
        icd="rod_position",
        slot=0,
    ),
    Signal(
        "rod_position_measured_m",
        "m",
        _C,
        None,
        "LVDT reading (quantised, optional noise)",
        icd="rod_position_measured",
    ),
    Signal(
        "position_setpoint_m",
        "m",
        _C,
        None,
        "position setpoint as sampled from the FCC",
        icd="position_setpoint",
    ),
    Signal("surface_angle_rad", "rad", _C, None, "surface deflection", icd="surface_angle", slot=1),
    Signal("surface_rate_rad_s", "rad/s", _C, None, "surface angular rate", icd="surface_rate", slot=2),
    Signal("rotor_speed_rad_s", "rad/s", _C, None, "rotor speed", icd="rotor_speed", slot=3),
    Signal(
        "rotor_speed_measured_rad_s", "rad/s", _C, None, "resolver speed reading", icd="rotor_speed_measured"
    ),
    Signal("rotor_angle_rad", "rad", _C, None, "rotor mechanical angle", icd="rotor_angle"),
    Signal(
        "speed_reference_rad_s",
        "rad/s",
        _C,
        None,
        "speed reference of the speed loop (after smoothing)",
        icd="speed_reference",
    ),
    Signal("current_demand_a", "A", _C, None, "q current demand", icd="current_demand"),
    Signal("i_d_a", "A", _C, None, "d-axis current", icd="i_d", slot=7),
    Signal("i_q_a", "A", _C, None, "q-axis current", icd="i_q", slot=8),
    Signal("v_d_v", "V", _C, None, "d-axis voltage applied", icd="v_d"),
    Signal("v_q_v", "V", _C, None, "q-axis voltage applied", icd="v_q"),
    Signal("i_a_a", "A", _C, None, "phase a current (after the abc output filter)", icd="i_a", slot=4),
    Signal("i_b_a", "A", _C, None, "phase b current (after the abc output filter)", icd="i_b", slot=5),
    Signal("i_c_a", "A", _C, None, "phase c current (after the abc output filter)", icd="i_c", slot=6),
    Signal("v_a_v", "V", _C, None, "phase a voltage (zero-sequence free)", icd="v_a"),
    Signal("v_b_v", "V", _C, None, "phase b voltage", icd="v_b"),
    Signal("v_c_v", "V", _C, None, "phase c voltage", icd="v_c"),
    Signal("motor_torque_nm", "N*m", _C, None, "electromagnetic plus cogging torque", icd="motor_torque"),
    Signal("friction_torque_nm", "N*m", _C, None, "nut/screw friction torque", icd="friction_torque"),
    Signal(
        "rod_force_n",
        "N",
        _C,
        None,
        "rod/surface attachment force (positive pushes the surface)",
        icd="rod_force",
        slot=15,
    ),
    Signal(
        "hinge_moment_applied_nm",
        "N*m",
        _C,
        None,
        "moment applied by the loading actuator",
        icd="hinge_moment_applied",
        slot=14,
    ),
    Signal("lever_arm_m", "m", _C, None, "lever arm of the 3-bar linkage", icd="lever_arm"),
    Signal("dc_current_a", "A", _C, None, "current drawn from the DC source", icd="dc_current", slot=9),
    Signal("dc_power_w", "W", _C, None, "power drawn from the DC source", icd="dc_power", slot=10),
    Signal("winding_temperature_k", "K", _C, None, "winding temperature", icd="winding_temperature", slot=11),
    Signal(
        "housing_temperature_k",
        "K",
        _C,
        None,
        "motor housing temperature",
        icd="housing_temperature",
        slot=12,
    ),
    Signal(
        "pdu_temperature_k", "K", _C, None, "power drive unit temperature", icd="pdu_temperature", slot=13
    ),
    Signal(
        "friction_mode",
        "1",
        _D,
        None,
        "0 stick, 1 opposing, 2 aiding, 3 transition (Table 3)",
        icd="friction_mode",
    ),
    Signal(
        "status",
        "1",
        _S,
        None,
        "bit flags: " + ", ".join(f"{bit} {text}" for _, bit, text in STATUS_BITS),
        icd="status",
        slot=16,
    ),
    Signal(
        "energy_dc_j", "J", _C, None, "energy drawn from the DC source", icd="energy_dc", recordable=False
    ),
    Signal(
        "energy_losses_j",
        "J",
        _C,
        None,
        "all losses (copper, conduction, iron, friction, brake, damping, endstops)",
        icd="energy_losses",
        recordable=False,
    ),
    Signal(
        "energy_stored_j",
        "J",
        _C,
        None,
        "kinetic + magnetic + elastic + cogging energy",
        icd="energy_stored",
        recordable=False,
    ),
    Signal(
        "energy_load_j", "J", _C, None, "work done on the external loads", icd="energy_load", recordable=False
    ),
    Signal(
        "common_node_current_a",
        "A",
        _C,
        None,
        "EMTTS common-node current i_0 added to each phase current",
        icd="common_node_current",
    ),
    Signal("tts_fraction", "1", _C, None, "EMTTS shorted-turn fraction of phase a", icd="tts_fraction"),
    Signal("backlash_m", "m", _C, None, "equivalent rod-end/ball-screw backlash", icd="backlash"),
    Signal("magnet_temperature_k", "K", _C, None, "rotor magnet temperature", icd="magnet_temperature"),
    Signal("screw_temperature_k", "K", _C, None, "ball screw / nut temperature", icd="screw_temperature"),
)

_WEAR = (("wear_rate_m_per_j", "faults.backlash_wear_rate_m_per_j"),)

FAULTS = (
    Fault(
        "EMDMD",
        "magnet degradation",
        "V15",
        "distributed magnet degradation, flux -20 %",
        "magnet_degradation",
        0.2,
        "scale",
        "1",
        min_level="reference",
        model="flux linkage × (1 − s)",
        signature="more i_q for the same torque, more copper loss, lower back-EMF (the "
        "controller's feedforward keeps the nominal flux, so a current error appears)",
    ),
    Fault(
        "EMSE",
        "static eccentricity",
        "V16",
        "static eccentricity 30 % of the air gap",
        "eccentricity",
        0.3,
        "scale",
        "1",
        min_level="full",
        fault_map="ecc",
        model="dq magnet-flux perturbation map (severity × angle)",
        signature="ripple at 2 f_e on i_d, i_q; torque ripple; speed ripple",
    ),
    Fault(
        "EMTTS",
        "turn-to-turn short",
        "V17",
        "turn-to-turn short in phase a from t = 0, growing with temperature",
        "tts_onset",
        1.0,
        "step",
        "1",
        min_level="full",
        fault_map="tts",
        label="tts_fraction",
        states=("tts_fraction",),
        settings=(
            ("growth_per_s", "faults.tts_reference_growth_per_s"),
            ("initial_fraction", "faults.tts_initial_fraction"),
        ),
        model="shorted fraction W(t) grows at an Arrhenius rate of the winding temperature; "
        "common-node current map (W × speed)",
        signature="i_0 on every phase (the phase currents no longer sum to zero), extra "
        "dissipation drawn from the DC source, winding heating that accelerates the "
        "growth",
    ),
    Fault(
        "MBDO",
        "open base drive",
        "V18",
        "base-drive open circuit of the phase-a upper switch",
        "switch_open",
        1.0,
        "switch",
        "1",
        min_level="full",
        model="the leg of the open switch moves towards the opposite rail as far as keeps the "
        "end-of-step phase current from crossing zero through the switch, or onto the rail "
        "while the diode conducts",
        signature="one phase's current half-wave suppressed, voltage distortion, current-loop "
        "effort and voltage saturation",
    ),
    Fault(
        "MTBCKL",
        "ball-screw backlash",
        "V19",
        "ball-screw backlash wear (LVDT downstream)",
        "backlash_fault",
        1.0,
        "step",
        "m",
        min_level="V8",
        label="backlash_m",
        label_baseline="kinematics.rod_end_backlash_m",
        settings=_WEAR,
        model="backlash grows by k_w ∫ abs(v_rod F_rod) dt; LVDT reads downstream of it",
        signature="dead zone between rod and surface; the position loop sees it (limit "
        "cycling, LVDT error vs rod)",
    ),
    Fault(
        "MTEL",
        "efficiency loss",
        "V20",
        "screw efficiency loss 20 % (bearing jamming onset)",
        "efficiency_loss",
        0.2,
        "scale",
        "1",
        min_level="V7",
        model="η_d, η_i × (1 − s) in Table 3",
        signature="more current and DC power under load, less back-drive",
    ),
    Fault(
        "REBCKL",
        "rod-end backlash",
        "V21",
        "rod-end backlash wear (LVDT upstream)",
        "backlash_fault",
        2.0,
        "step",
        "m",
        min_level="V8",
        label="backlash_m",
        label_baseline="kinematics.rod_end_backlash_m",
        settings=_WEAR,
        model="same wear; LVDT reads upstream of it",
        signature="dead zone the position loop cannot see: surface angle error with a perfect LVDT",
    ),
)
