"""The three calibration stages of the paper (section 6.2), in its order.

Each stage fits its parameters on the scenarios where they show, with every parameter of an
earlier stage fixed at what that stage found:

===========  ==================================  =================================================
stage        scenarios (signals compared)        parameters (default; ``optional`` on request)
===========  ==================================  =================================================
electrical   current_loop, electrical_fw (i_q,   R, L_d, L_q, psi; the inverter's dead-time /
             i_d, v_q, v_d, motor torque)        device-drop voltage when the parameter set has one
mechanical   speed_loop, friction_4q (rotor      J_e, the four Table 3 friction parameters
             speed, i_q, motor torque)           (eta_d, eta_i, T_NLD, T_NDB), pivot friction
                                                 (viscous, Coulomb); optional: stiction ratio,
                                                 cogging torque
structural   position_loop (rod position, rod    k_t, b_t, loading-actuator natural frequency and
             force, surface angle, rotor speed)  damping ratio; optional: surface inertia J_s
===========  ==================================  =================================================

``electrical_fw`` is the calibration's own scenario (``scenarios/electrical_fw.toml``, see its
description): current_loop excites the d axis only through the cross-coupling transient after its
speed step, so L_d rests there on a 0.15 A transient that the real-time model's forward-Euler
cross-coupling misses by 0.02 A rms (L_d -19 % on a hifi record); electrical_fw holds i_d at -3 to
-4 A by field weakening, where L_d shows in the steady v_q.

``friction_4q`` (``scenarios/friction_4q.toml``) is its friction run: speed plateaus of +-40, 80
and 120 rad/s, each under hinge moments of +6, +120 and -40 N*m, so that both directions of
rotation are seen driving (eta_d) and driven (eta_i) at two load levels and the driving quadrant at
three speeds (the pivot's viscous torque apart from the constant ones).  speed_loop alone (one
speed, no hinge moment) leaves eta_i +17 %, T_NDB -61 % on a hifi record.  The pivot Coulomb torque
stays aliased with T_NLD and T_NDB (a constant torque opposing the motion, reflected through the
lead and the lever arm); the identifiability table names the combinations.

The dead-time / device-drop voltage of the real-time inverter: every ``inverter.*`` key whose name
holds ``dead`` or ``drop`` joins the electrical stage (the parameter set's schema decides, so a new
inverter parameter plugs in without a change here).  The old stage names ``current``, ``speed``
and ``position`` are accepted for ``electrical``, ``mechanical`` and ``structural``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

#: the calibration's own scenarios (files next to this module): runs designed for identification
#: that the validation set does not have; ``electrical_fw`` excites the d axis (field weakening),
#: ``friction_4q`` the four quadrants of speed and load
SCENARIO_DIR = Path(__file__).parent / "scenarios"
CALIBRATION_SCENARIOS = {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def scenario_file(name: str) -> Path:
    """The file of one of the calibration's own scenarios (``electrical_fw``, ``friction_4q``): what
    ``ironbird simulate FILE --model hifi`` runs to make its reference record."""
    return CALIBRATION_SCENARIOS[name]


def scenario_source(name: str):
    """What ``load_scenario`` needs for a record's scenario name: a calibration scenario's file,
    else the name itself (a built-in or a path)."""
    return CALIBRATION_SCENARIOS.get(name, name)


@dataclass(frozen=True)
class Stage:
    name: str
    title: str
    scenarios: tuple[str, ...]
    signals: tuple[str, ...]
    params: tuple[str, ...]
    optional: tuple[str, ...] = ()
    extra_from_schema: tuple[tuple[str, tuple[str, ...]], ...] = field(default=())

    def parameters(self, ps) -> tuple[str, ...]:
        """The default parameters of this stage in the parameter set ``ps`` (schema-found keys
        such as the inverter's dead-time voltage included)."""
        out = [p for p in self.params if p in ps]
        for group, words in self.extra_from_schema:
            for k in ps:
                if k.startswith(group + ".") and any(w in k.rpartition(".")[2] for w in words):
                    if k not in out and isinstance(ps[k], float):
                        out.append(k)
        return tuple(out)

    def candidates(self, ps) -> tuple[str, ...]:
        return self.parameters(ps) + tuple(p for p in self.optional if p in ps)


STAGES = {
    "electrical": Stage(
        "electrical",
        "electrical (motor and inverter)",
        ("current_loop", "electrical_fw"),
        ("i_q_a", "i_d_a", "v_q_v", "v_d_v", "motor_torque_nm"),
        ("motor.resistance_ohm", "motor.d_inductance_h", "motor.q_inductance_h", "motor.flux_linkage_wb"),
        (),
        (("inverter", ("dead", "drop")),),
    ),
    "mechanical": Stage(
        "mechanical",
        "mechanical and friction",
        ("speed_loop", "friction_4q"),
        ("rotor_speed_rad_s", "i_q_a", "motor_torque_nm"),
        (
            "motor.ema_inertia_kg_m2",
            "screw.direct_efficiency",
            "screw.indirect_efficiency",
            "screw.no_load_driving_torque_nm",
            "screw.no_drive_backdriving_torque_nm",
            "surface.pivot_viscous_nm_s_per_rad",
            "surface.pivot_coulomb_nm",
        ),
        ("screw.stiction_ratio", "motor.cogging_torque_nm"),
    ),
    "structural": Stage(
        "structural",
        "structural and loading",
        ("position_loop",),
        ("rod_position_m", "rod_force_n", "surface_angle_rad", "rotor_speed_rad_s"),
        (
            "kinematics.stiffness_n_per_m",
            "kinematics.damping_n_s_per_m",
            "loading_actuator.natural_frequency_hz",
            "loading_actuator.damping_ratio",
        ),
        ("surface.inertia_kg_m2",),
    ),
}
ORDER = ("electrical", "mechanical", "structural")
ALIASES = {"current": "electrical", "speed": "mechanical", "position": "structural"}
SCENARIO_STAGE = {sc: name for name, st in STAGES.items() for sc in st.scenarios}

#: the model of a fit has no sensor noise (it cannot know the bench's noise sequence)
NOISE_OFF = ("sensors.noise_enabled=false",)
#: the smooth model of the first pass: no quantisation either (a smooth objective)
SMOOTH = (
    "sensors.current_bits=32",
    "sensors.lvdt_bits=32",
    "sensors.resolver_bits=32",
    "sensors.speed_lsb_rad_s=1e-06",
    "sensors.noise_enabled=false",
)
