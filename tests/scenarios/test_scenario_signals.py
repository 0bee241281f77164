"""Each signal generator gives the hand-computed value at hand-chosen times."""

import math
import textwrap

import numpy as np
import pytest

from ironbird.core import layout
from ironbird.scenarios import Chirp, Csv, Ramp, Sine, Step, Table, load_scenario


def scenario(tmp_path, inputs: str, duration=1.0, name="s"):
    path = tmp_path / f"{name}.toml"
    path.write_text(f"[scenario]\nduration_s = {duration}\n" + textwrap.dedent(inputs))
    return load_scenario(path)


def at(sc, name, *times):
    return sc.signal(name, np.array(times, dtype=float))


def test_constant_holds_its_value_everywhere(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.speed_cmd_rad_s]
        kind = "constant"
        value = 12.5
    """,
    )
    assert at(sc, "speed_cmd_rad_s", 0.0, 0.3, 1.0).tolist() == [12.5, 12.5, 12.5]


def test_bare_number_is_a_constant(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs]
        imposed_speed_rad_s = 104.72
        mode = "speed"
    """,
    )
    assert at(sc, "imposed_speed_rad_s", 0.0, 0.9).tolist() == [104.72, 104.72]
    assert at(sc, "mode", 0.5).tolist() == [layout.MODE_SPEED]


def test_step_is_final_exactly_at_its_time_and_initial_just_before(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "step"
        time_s = 0.1
        initial = -0.001
        final = 0.0005
    """,
    )
    assert at(sc, "position_cmd_m", 0.0, 0.0999, 0.1, 0.1001, 1.0).tolist() == [
        -0.001,
        -0.001,
        0.0005,
        0.0005,
        0.0005,
    ]
    assert isinstance(sc.signals["position_cmd_m"][0], Step)


def test_step_initial_defaults_to_zero(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.current_cmd_a]
        kind = "step"
        time_s = 0.5
        final = 1.0
    """,
    )
    assert at(sc, "current_cmd_a", 0.4999, 0.5).tolist() == [0.0, 1.0]


def test_step_on_the_brake_starts_from_released_unless_initial_is_given(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.brake_release]
        kind = "step"
        time_s = 0.2
        end_time_s = 0.5
        final = "engaged"
    """,
    )
    assert at(sc, "brake_release", 0.0, 0.2, 0.4999, 0.5).tolist() == [1.0, 0.0, 0.0, 1.0]


def test_step_with_end_time_is_a_pulse_back_to_initial_at_end_time(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.speed_cmd_rad_s]
        kind = "step"
        time_s = 0.2
        end_time_s = 0.7
        initial = 5.0
        final = 100.0
    """,
    )
    assert at(sc, "speed_cmd_rad_s", 0.1999, 0.2, 0.6999, 0.7, 0.9).tolist() == [5.0, 100.0, 100.0, 5.0, 5.0]


def test_ramp_holds_before_and_after_and_is_halfway_at_its_midpoint(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "ramp"
        start_s = 0.2
        end_s = 0.6
        initial = 10.0
        final = 50.0
    """,
    )
    v = at(sc, "hinge_moment_nm", 0.0, 0.2, 0.3, 0.4, 0.6, 0.9)
    np.testing.assert_allclose(v, [10.0, 10.0, 20.0, 30.0, 50.0, 50.0], rtol=0, atol=1e-12)
    assert isinstance(sc.signals["hinge_moment_nm"][0], Ramp)


def test_sine_peaks_at_quarter_period_after_start_and_is_offset_outside_window(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "sine"
        amplitude = 20.0
        frequency_hz = 5.0
        offset = 3.0
        start_s = 0.2
        end_s = 0.8
    """,
    )
    # period 0.2 s: quarter period after start = peak, half = offset, three quarters = trough
    v = at(sc, "hinge_moment_nm", 0.1, 0.2, 0.25, 0.3, 0.35, 0.8, 0.9)
    np.testing.assert_allclose(v, [3.0, 3.0, 23.0, 3.0, -17.0, 3.0, 3.0], atol=1e-9)
    sine = sc.signals["hinge_moment_nm"][0]
    assert isinstance(sine, Sine) and sine.end_s == 0.8


def test_sine_phase_shifts_the_wave_and_end_defaults_to_the_duration(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.speed_cmd_rad_s]
        kind = "sine"
        amplitude = 2.0
        frequency_hz = 1.0
        phase_rad = 1.5707963267948966
    """,
        duration=2.0,
    )
    np.testing.assert_allclose(
        at(sc, "speed_cmd_rad_s", 0.0, 0.25, 0.5, 1.999),
        [2.0, 0.0, -2.0, 2.0 * math.cos(2 * math.pi * 1.999)],
        atol=1e-9,
    )
    assert sc.signals["speed_cmd_rad_s"][0].end_s == 2.0


def test_chirp_instantaneous_frequency_sweeps_linearly(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "chirp"
        amplitude = 10.0
        f0_hz = 1.0
        f1_hz = 9.0
        start_s = 1.0
        end_s = 3.0
        offset = 2.0
    """,
        duration=4.0,
    )
    chirp = sc.signals["hinge_moment_nm"][0]
    assert isinstance(chirp, Chirp)
    t, h = np.array([1.0, 2.0, 3.0]), 1e-6  # instantaneous frequency: phase rate / (2 pi)
    np.testing.assert_allclose(
        (chirp.phase(t + h) - chirp.phase(t - h)) / (4 * math.pi * h), [1.0, 5.0, 9.0], rtol=1e-6
    )
    # hand phase at tau = 0.5 s: 2*pi*(1*0.5 + 4*0.25/2) = 2*pi -> value = offset
    # at tau = 0.25: 2*pi*(0.25 + 4*0.0625/2) = 2*pi*0.375 -> sin = sin(0.75*pi)
    v = at(sc, "hinge_moment_nm", 0.5, 1.0, 1.25, 1.5, 3.0, 3.5)
    np.testing.assert_allclose(v, [2.0, 2.0, 2.0 + 10.0 * math.sin(0.75 * math.pi), 2.0, 2.0, 2.0], atol=1e-9)
    # measured: the period between the zero crossings around t = 2 s is that of 5 Hz
    t = np.linspace(1.7, 2.3, 600001)
    w = sc.signal("hinge_moment_nm", t) - 2.0
    crossings = t[1:][np.diff(np.signbit(w)) != 0]
    j = int(np.argmin(abs(crossings - 2.0)))
    measured_hz = 1.0 / (crossings[j + 1] - crossings[j - 1])
    assert measured_hz == pytest.approx(5.0, rel=0.01)


def test_table_interpolates_linearly_and_holds_its_end_values(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "table"
        times_s = [0.2, 0.4, 0.8]
        values = [0.001, 0.003, -0.001]
    """,
    )
    v = at(sc, "position_cmd_m", 0.0, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)
    np.testing.assert_allclose(v, [0.001, 0.001, 0.002, 0.003, 0.001, -0.001, -0.001], atol=1e-15)
    assert isinstance(sc.signals["position_cmd_m"][0], Table)


def test_table_previous_interpolation_is_a_zero_order_hold(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "table"
        interpolation = "previous"
        times_s = [0.0, 0.1, 0.6]
        values = [0.0, 0.017, -0.016]
    """,
    )
    assert at(sc, "position_cmd_m", 0.0, 0.0999, 0.1, 0.5999, 0.6, 1.0).tolist() == [
        0.0,
        0.0,
        0.017,
        0.017,
        -0.016,
        -0.016,
    ]


def test_table_smooth_interpolation_is_raised_cosine_with_flat_ends(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "table"
        interpolation = "smooth"
        times_s = [0.2, 0.6]
        values = [0.0, 0.01]
    """,
    )
    v = at(sc, "position_cmd_m", 0.1, 0.2, 0.3, 0.4, 0.6, 0.9)
    np.testing.assert_allclose(
        v, [0.0, 0.0, 0.01 * (1 - math.cos(math.pi / 4)) / 2, 0.005, 0.01, 0.01], atol=1e-15
    )
    # zero slope at the points
    eps = 1e-6
    slope = (at(sc, "position_cmd_m", 0.2 + eps) - at(sc, "position_cmd_m", 0.2))[0] / eps
    assert abs(slope) < 1e-6


def test_table_on_a_discrete_input_defaults_to_previous_and_accepts_names(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [inputs.rotor_condition]
        kind = "table"
        times_s = [0.0, 0.3, 0.6]
        values = ["blocked", "imposed", "free"]
    """,
    )
    assert sc.signals["rotor_condition"][0].interpolation == "previous"
    assert at(sc, "rotor_condition", 0.0, 0.2999, 0.3, 0.6, 0.9).tolist() == [
        layout.ROTOR_BLOCKED,
        layout.ROTOR_BLOCKED,
        layout.ROTOR_IMPOSED,
        layout.ROTOR_FREE,
        layout.ROTOR_FREE,
    ]


def test_array_of_tables_components_are_summed(tmp_path):
    sc = scenario(
        tmp_path,
        """
        [[inputs.hinge_moment_nm]]
        kind = "step"
        time_s = 0.3
        final = 160.0

        [[inputs.hinge_moment_nm]]
        kind = "ramp"
        start_s = 0.0
        end_s = 1.0
        final = 10.0

        [[inputs.hinge_moment_nm]]
        kind = "constant"
        value = -1.0
    """,
    )
    assert len(sc.signals["hinge_moment_nm"]) == 3
    np.testing.assert_allclose(
        at(sc, "hinge_moment_nm", 0.0, 0.2, 0.3, 0.5), [-1.0, 1.0, 162.0, 164.0], atol=1e-12
    )


def test_csv_column_is_a_piecewise_linear_table_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "load.csv").write_text(
        "# recorded hinge moment\n"
        "time_s, hinge_moment_nm, other\n"
        "0.0, 0.0, 1\n"
        "0.5, 100.0, 2\n"
        "\n"
        "1.0, -50.0, 3\n"
    )
    sc = scenario(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "data/load.csv"
        column = "hinge_moment_nm"
    """,
        duration=2.0,
    )
    sig = sc.signals["hinge_moment_nm"][0]
    assert isinstance(sig, Csv) and sig.times_s == (0.0, 0.5, 1.0)
    np.testing.assert_allclose(
        at(sc, "hinge_moment_nm", 0.0, 0.25, 0.5, 0.75, 1.0, 1.5), [0.0, 50.0, 100.0, 25.0, -50.0, -50.0]
    )


def test_csv_custom_time_column_and_digest_are_used(tmp_path):
    import hashlib

    body = "t,cmd\n0,0\n0.2,0.004\n"
    (tmp_path / "cmd.csv").write_text(body)
    digest = hashlib.sha256(body.encode()).hexdigest()
    sc = scenario(
        tmp_path,
        f"""
        [inputs.position_cmd_m]
        kind = "csv"
        file = "cmd.csv"
        column = "cmd"
        time_column = "t"
        sha256 = "{digest}"
    """,
    )
    np.testing.assert_allclose(at(sc, "position_cmd_m", 0.1, 0.5), [0.002, 0.004])
    assert sc.to_dict()["inputs"]["position_cmd_m"]["sha256"] == digest
