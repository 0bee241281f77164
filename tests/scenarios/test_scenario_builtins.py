"""The built-in scenarios load and command the paper's magnitudes at the paper's times (6.1-6.2)."""

import numpy as np
import pytest

from ironbird.core import layout
from ironbird.scenarios import BUILTIN_DIR, builtin_names, describe_builtins, load_scenario

RATE_HZ = 12000.0
POS = layout.INPUT_NAMES.index("position_cmd_m")
HINGE = layout.INPUT_NAMES.index("hinge_moment_nm")
BRAKE = layout.INPUT_NAMES.index("brake_release")
EXPECTED = [
    "current_loop",
    "flight_profile",
    "full_stroke",
    "loaded_chirp",
    "position_loop",
    "speed_loop",
    "tet_sequence",
]


def sig(name, key, *times):
    return load_scenario(name).signal(key, np.array(times, dtype=float))


def test_every_builtin_is_listed_and_named_after_its_file():
    assert builtin_names() == EXPECTED
    for name in EXPECTED:
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.source == f"builtin:{name}"
        assert (BUILTIN_DIR / f"{name}.toml").is_file()
        assert sc.key_signals and sc.summary and sc.description.startswith(sc.summary)


def test_key_signals_of_every_builtin_are_recorded_outputs():
    for name in EXPECTED:
        keys = list(load_scenario(name).key_signals)
        assert keys and len(set(keys)) == len(keys), name
        missing = set(keys) - set(layout.OUTPUT_NAMES)
        assert not missing, (name, missing)


def test_describe_builtins_gives_name_duration_and_one_line_description():
    rows = describe_builtins()
    assert [r[0] for r in rows] == EXPECTED
    durations = {name: d for name, d, _ in rows}
    assert durations == {
        "current_loop": 0.01,
        "flight_profile": 10.0,
        "full_stroke": 1.5,
        "loaded_chirp": 4.0,
        "position_loop": 0.6,
        "speed_loop": 0.2,
        "tet_sequence": 3.0,
    }
    for name, _, desc in rows:
        assert desc and "\n" not in desc and load_scenario(name).description.startswith(desc)


def test_builtin_prefix_selects_a_builtin():
    assert load_scenario("builtin:speed_loop").name == "speed_loop"


@pytest.mark.parametrize("name", EXPECTED)
def test_every_builtin_generates_in_range_inputs_at_12_khz(name):
    sc = load_scenario(name)
    x = sc.inputs(RATE_HZ)
    assert x.shape == (round(sc.duration_s * RATE_HZ), layout.N_INPUTS)
    for i, key in enumerate(layout.INPUT_NAMES):
        lo, hi = layout.INPUT_RANGES[key]
        assert lo <= x[:, i].min() and x[:, i].max() <= hi, key


def test_current_loop_blocks_the_rotor_steps_1_a_and_imposes_1000_rpm_from_5_ms():
    n = "current_loop"
    assert load_scenario(n).duration_s == 0.01
    assert sig(n, "mode", 0.0, 0.009).tolist() == [layout.MODE_CURRENT] * 2
    assert sig(n, "current_cmd_a", 0.0, 0.00049, 0.0005, 0.0051).tolist() == [0.0, 0.0, 1.0, 1.0]
    assert sig(n, "rotor_condition", 0.0, 0.00499, 0.005, 0.0099).tolist() == [
        layout.ROTOR_BLOCKED,
        layout.ROTOR_BLOCKED,
        layout.ROTOR_IMPOSED,
        layout.ROTOR_IMPOSED,
    ]
    assert sig(n, "imposed_speed_rad_s", 0.006)[0] == pytest.approx(1000 * 2 * np.pi / 60, abs=1e-3)
    assert load_scenario(n).key_signals == ("i_q_a", "motor_torque_nm", "current_demand_a")


def test_speed_loop_pulses_2000_rpm_and_a_2_5_nm_shaft_load():
    n = "speed_loop"
    assert sig(n, "mode", 0.1)[0] == layout.MODE_SPEED
    v = sig(n, "speed_cmd_rad_s", 0.0199, 0.020, 0.1, 0.1699, 0.170, 0.19)
    assert v.tolist() == [0.0, 209.44, 209.44, 209.44, 0.0, 0.0]
    assert v[1] == pytest.approx(2000 * 2 * np.pi / 60, abs=1e-3)
    assert sig(n, "motor_load_torque_nm", 0.0999, 0.1, 0.1499, 0.15).tolist() == [0.0, 2.5, 2.5, 0.0]
    assert load_scenario(n).key_signals[0] == "rotor_speed_rad_s"


def test_speed_loop_starts_retracted_so_the_commanded_travel_stays_inside_the_stroke():
    sc = load_scenario("speed_loop")
    t = sc.times(RATE_HZ)
    travel_m = np.sum(sc.signal("speed_cmd_rad_s", t)) / RATE_HZ * 0.005 / (2 * np.pi)
    assert travel_m == pytest.approx(0.025, rel=0.01)  # ~5 screw revolutions
    end_m = sc.initial["rod_position_m"] + travel_m
    assert -0.0180 < sc.initial["rod_position_m"] < end_m < 0.0202  # rod endstops


def test_position_loop_steps_half_a_millimetre_at_0_1_s_and_160_nm_at_0_3_s():
    n = "position_loop"
    sc = load_scenario(n)
    assert sc.duration_s == 0.6 and sc.initial == {"rod_position_m": 0.0}
    assert sig(n, "mode", 0.0)[0] == layout.MODE_POSITION
    assert sig(n, "position_cmd_m", 0.0999, 0.1001, 0.59).tolist() == [0.0, 0.0005, 0.0005]
    assert sig(n, "hinge_moment_nm", 0.2999, 0.3001, 0.59).tolist() == [0.0, 160.0, 160.0]
    # on the 12 kHz grid, row 1200 is t = 0.1 s exactly: the step is there
    x = sc.inputs(RATE_HZ)
    assert x[1199, POS] == 0.0 and x[1200, POS] == 0.0005
    assert x[3599, HINGE] == 0.0 and x[3600, HINGE] == 160.0
    assert set(sc.key_signals) >= {
        "rod_position_m",
        "speed_reference_rad_s",
        "rotor_speed_rad_s",
        "rod_force_n",
    }


def test_flight_profile_is_smooth_within_12_mm_with_hinge_moment_up_to_250_nm():
    sc = load_scenario("flight_profile")
    assert sc.duration_s == 10.0
    x = sc.inputs(RATE_HZ)
    pos = x[:, POS]
    hinge = x[:, HINGE]
    assert np.abs(pos).max() <= 0.012 and np.abs(pos).max() > 0.010
    assert 150.0 < np.abs(hinge).max() <= 250.0
    assert hinge.min() < -100.0 and hinge.max() > 100.0  # both signs
    # continuous demand (no jumps), rates far below the ~0.23 m/s rod speed limit
    assert np.abs(np.diff(pos)).max() * RATE_HZ < 0.06
    # the hinge moment follows the deflection: positively correlated with the demand
    assert np.corrcoef(pos, hinge)[0, 1] > 0.8
    assert sc.key_signals == ("surface_angle_rad", "rod_position_m", "i_q_a")


def test_full_stroke_steps_both_ways_inside_the_endstops():
    n = "full_stroke"
    v = sig(n, "position_cmd_m", 0.0999, 0.1, 0.5999, 0.6, 1.0999, 1.1, 1.49)
    assert v.tolist() == [0.0, 0.017, 0.017, -0.016, -0.016, 0.0, 0.0]
    x = load_scenario(n).inputs(RATE_HZ)[:, POS]
    assert -0.0180 < x.min() and x.max() < 0.0202  # rod endstops of the reference actuator
    assert load_scenario(n).key_signals == ("surface_angle_rad", "rod_position_m")


def test_tet_sequence_lasts_3_s_and_visits_every_configuration():
    sc = load_scenario("tet_sequence")
    assert sc.duration_s == 3.0
    t = sc.times(RATE_HZ)
    x = sc.inputs(RATE_HZ)
    pos = x[:, POS]
    hinge = x[:, HINGE]
    brake = x[:, BRAKE]
    rod_speed = np.gradient(pos, t)
    motor_speed = rod_speed * 2 * np.pi / 0.005  # 5 mm screw lead

    # stick and slip: slow creep inside the 1 rad/s Karnopp window, holds, and reversals
    assert np.any((np.abs(motor_speed) > 0.1) & (np.abs(motor_speed) < 1.0))
    holds = np.abs(rod_speed) < 1e-9
    assert holds[(t > 0.401) & (t < 0.499)].all() and holds[t > 2.7].all()
    assert np.any(np.diff(np.sign(rod_speed[np.abs(rod_speed) > 0])) != 0)  # reversals
    # aiding and opposing loads while moving both ways (positive hinge opposes positive motion)
    moving = np.abs(rod_speed) > 1e-3
    power = np.sign(rod_speed) * np.sign(hinge)
    for direction in (1, -1):
        same_dir = moving & (np.sign(rod_speed) == direction)
        assert np.any(same_dir & (power > 0)) and np.any(same_dir & (power < 0))
    # both endstops: commands beyond -18.0 mm and +20.2 mm
    assert pos.max() > 0.0202 and pos.min() < -0.0180
    # brake engaged for some hundreds of ms while loaded, then released while loaded
    engaged = brake == 0.0
    assert 0.2 < engaged.sum() / RATE_HZ < 0.6
    k_engage = np.nonzero(np.diff(brake) < 0)[0][0] + 1
    k_release = np.nonzero(np.diff(brake) > 0)[0][0] + 1
    assert abs(hinge[k_engage]) > 100.0 and abs(hinge[k_release]) > 100.0
    assert hinge[engaged].max() > 200.0 and hinge[engaged].min() < -200.0  # reverses on the brake
    # speed saturation: steps far larger than the ~5 mm error that saturates the speed demand
    # (the table's steps are 1 ms ramps; the FCC setpoint is sampled every 5 ms)
    n_1ms = int(RATE_HZ / 1000)
    assert np.abs(pos[n_1ms:] - pos[:-n_1ms]).max() > 0.02
    # current saturation: a 600 N*m opposing load step during a fast positive move
    assert hinge.max() == pytest.approx(600.0)
    k_load = int(np.argmax(hinge >= 599.999))  # first row at the full load ...
    assert hinge[k_load - n_1ms - 1] < 1.0  # ... reached by a step (within 1 ms)
    k_cmd = np.nonzero(np.abs(pos[n_1ms:] - pos[:-n_1ms]) > 0.02)[0]
    k_cmd = k_cmd[k_cmd < k_load][-1] + n_1ms  # the last large step before the load step
    travel_m = pos[k_cmd] - pos[k_cmd - n_1ms - 1]
    assert travel_m > 0.02  # a large positive move, opposed by +600 N*m ...
    assert t[k_load] - t[k_cmd] < travel_m / 0.23  # ... applied before a max-speed rod could arrive
    # the description documents which window exercises what
    for word in ("stick", "aiding", "opposing", "endstop", "brake", "speed saturation", "current saturation"):
        assert word in sc.description


def test_loaded_chirp_sweeps_4_mm_from_0_1_to_20_hz_under_200_nm():
    n = "loaded_chirp"
    sc = load_scenario(n)
    assert sig(n, "mode", 0.0, 3.99).tolist() == [layout.MODE_POSITION] * 2
    assert sig(n, "hinge_moment_nm", 0.0, 0.1, 0.2, 3.9).tolist() == [0.0, 100.0, 200.0, 200.0]
    t = np.arange(0.0, 4.0, 1.0 / RATE_HZ)
    x = sc.signal("position_cmd_m", t)
    assert np.max(np.abs(x)) == pytest.approx(0.004, rel=1e-4)
    assert np.all(x[(t < 0.3) | (t >= 3.9)] == 0.0)
    # the instantaneous frequency from the zero crossings: 0.1 Hz at the start, 20 Hz at the end
    up = t[1:][(x[:-1] < 0.0) & (x[1:] >= 0.0)]
    f = 1.0 / np.diff(up)
    f_start, f_end = 0.1 + 19.9 * (up[:-1] - 0.3) / 3.6, 0.1 + 19.9 * (up[1:] - 0.3) / 3.6
    assert np.all((f >= 0.97 * f_start) & (f <= 1.03 * f_end))
    assert f[-1] > 19.0
