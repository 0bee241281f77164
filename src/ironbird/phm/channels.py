"""What goes into a benchmark's inputs (measurable channels) and what goes into its labels (truths).

Each input channel is a sensor a rig or an aircraft has, read from one recorded model output:

========================  ===========================  ==============================================
input column              model output                 sensor model
========================  ===========================  ==============================================
lvdt_rod_position_m       rod_position_measured_m      the model's LVDT: ADC quantised (sensors.lvdt_*)
                                                       with its PRBS when sensors.noise_enabled
resolver_angle_rad        rotor_angle_rad              wrapped to [0, 2 pi), resolver_bits LSB, PRBS
resolver_speed_rad_s      rotor_speed_measured_rad_s   the model's resolver-to-digital speed (tracking
                                                       loop, speed_lsb_rad_s, its PRBS)
phase_current_{a,b,c}_a   i_{a,b,c}_a                  current_bits over +-current_range_a, PRBS
dc_bus_current_a          dc_current_a                 benchmark.sensors.dc_current_lsb_a, PRBS
winding_temp_sensor_k     winding_temperature_k        benchmark.sensors.temperature_lsb_k, PRBS
position_command_m        position_setpoint_m          the FCC command as the EACU samples it (exact)
q_current_demand_a        current_demand_a             the EACU's own q-current demand (exact)
========================  ===========================  ==============================================

PRBS noise: ``+- prbs_lsb`` LSB from a 31-bit Fibonacci LFSR (taps 31, 28, the model's
``core.physics.sensors.prbs_next``), one bit per record, seeded per unit and channel, added
before the quantisation.  The DC-bus voltage is not a channel: the model's supply is an ideal
source (``supply.voltage_v``, constant), so its reading would carry no information.

The truths (:data:`TRUTHS`) go to the label files only.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Channel:
    name: str
    source: str
    unit: str
    sensor: str  # "model" (quantised by the model), "adc", "angle" (wrapped adc), "exact"


CHANNELS = (
    Channel("lvdt_rod_position_m", "rod_position_measured_m", "m", "model"),
    Channel("resolver_angle_rad", "rotor_angle_rad", "rad", "angle"),
    Channel("resolver_speed_rad_s", "rotor_speed_measured_rad_s", "rad/s", "model"),
    Channel("phase_current_a_a", "i_a_a", "A", "adc"),
    Channel("phase_current_b_a", "i_b_a", "A", "adc"),
    Channel("phase_current_c_a", "i_c_a", "A", "adc"),
    Channel("dc_bus_current_a", "dc_current_a", "A", "adc"),
    Channel("winding_temp_sensor_k", "winding_temperature_k", "K", "adc"),
    Channel("position_command_m", "position_setpoint_m", "m", "exact"),
    Channel("q_current_demand_a", "current_demand_a", "A", "exact"),
)
INPUT_COLUMNS = ("t_s",) + tuple(c.name for c in CHANNELS)
#: model outputs that are truths: label files only
TRUTHS = (
    "rod_position_m",
    "surface_angle_rad",
    "rotor_speed_rad_s",
    "rotor_angle_rad",
    "i_d_a",
    "i_q_a",
    "motor_torque_nm",
    "friction_torque_nm",
    "rod_force_n",
    "hinge_moment_applied_nm",
    "common_node_current_a",
    "tts_fraction",
    "backlash_m",
    "winding_temperature_k",
    "dc_power_w",
)
LABEL_COLUMNS = ("t_s", "fault", "fault_active", "severity") + TRUTHS

#: what these input channels cannot observe: class -> (the manoeuvres on which it is unobservable,
#: the physics of why, the sensor that would reveal it).  The scorer reports the diagnosis over all
#: units and, stated as such, without these (class, manoeuvre) units; ``ironbird phm baseline``
#: checks the claim on the validation split (docs/phm.md, "Unobservable").
UNOBSERVABLE = {
    "REBCKL": (
        ("flight_profile",),
        "the rod-end gap lies downstream of every sensor: the LVDT reads the rod upstream of the "
        "rod end, the resolver and the phase currents see the motor and screw, and the position "
        "loop holds the rod on the command whatever the surface does; under the flight profile's "
        "one-sided hinge moment the gap stays closed on one face (the rod force passes through zero "
        "only in brief passages soon after the onset, before the gap has worn open: at most 0.3 um "
        "of wear at a sign change of the rod force on the small benchmark's REBCKL test units), so "
        "the force path -- and the motor current -- is that of a healthy actuator.  The maintenance "
        "test reverses the load with the gap worn open (up to 0.4 mm): there the surface's travel "
        "across the gap shows in the current loop's error",
        "a surface-angle sensor (an RVDT on the hinge) with the load direction (a rod-end load "
        "cell, or the loading actuator's command on a rig): the surface angle against the rod "
        "position jumps by the gap's angular width when the rod force changes sign",
    ),
}


def unobservable(fault: str, scenario: str) -> bool:
    """True when the input channels cannot observe ``fault`` on the manoeuvre ``scenario``."""
    return fault in UNOBSERVABLE and scenario in UNOBSERVABLE[fault][0]


def record_signals() -> tuple[str, ...]:
    """The campaign signals a benchmark records: every channel's source and every truth."""
    out = []
    for s in [c.source for c in CHANNELS] + list(TRUTHS):
        if s not in out:
            out.append(s)
    return tuple(out)


def lsb_of(ch: Channel, params, sensors: dict) -> float:
    """The channel's least significant bit (0: not quantised here)."""
    if ch.sensor == "angle":
        return 2.0 * np.pi / 2 ** int(params["sensors.resolver_bits"])
    if ch.sensor == "adc":
        if ch.source.startswith("i_"):
            return 2.0 * params["sensors.current_range_a"] / 2 ** int(params["sensors.current_bits"])
        if ch.source == "dc_current_a":
            return sensors["dc_current_lsb_a"]
        if ch.source == "winding_temperature_k":
            return sensors["temperature_lsb_k"]
    return 0.0


def prbs_signs(seed: int, n: int) -> np.ndarray:
    """``n`` values +-1.0 of the 31-bit Fibonacci LFSR of ``core.physics.sensors.prbs_next``
    (bit = r30 ^ r27; r = (r << 1 | bit) & 0x7FFFFFFF) from register ``seed`` (nonzero): the same
    sequence as calling prbs_next n times, generated 28 bits at a time."""
    reg = int(seed) & 0x7FFFFFFF or 1
    hist = np.array([(reg >> k) & 1 for k in range(30, -1, -1)], dtype=np.uint8)  # oldest first
    b = np.empty(31 + n, dtype=np.uint8)
    b[:31] = hist
    i = 31
    while i < 31 + n:
        m = min(28, 31 + n - i)
        b[i : i + m] = b[i - 31 : i - 31 + m] ^ b[i - 28 : i - 28 + m]
        i += m
    return np.where(b[31:] == 1, 1.0, -1.0)


def channel_seed(campaign_seed: int, run_index: int, channel: str) -> int:
    """The PRBS register of one unit's channel (nonzero, 31 bits)."""
    h = zlib.crc32(f"{campaign_seed}:{run_index}:{channel}".encode())
    return (h & 0x7FFFFFFF) or 1


def measure(ch: Channel, x: np.ndarray, params, sensors: dict, seed: int) -> np.ndarray:
    """The channel's reading of the recorded model output ``x``."""
    x = np.asarray(x, dtype=np.float64)
    if ch.sensor in ("model", "exact"):
        return x.copy()
    lsb = lsb_of(ch, params, sensors)
    v = np.mod(x, 2.0 * np.pi) if ch.sensor == "angle" else x
    v = v + sensors["prbs_lsb"] * lsb * prbs_signs(seed, x.size)
    q = lsb * np.floor(v / lsb + 0.5)
    if ch.sensor == "angle":
        q = np.mod(q, 2.0 * np.pi)
    return q
