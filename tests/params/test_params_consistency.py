"""Cross-parameter rules: each violation names both keys and both values, the file, unit and limit."""

import math

import pytest
from params_helpers import assert_mentions, error_text

from ironbird.params import load_params
from ironbird.params.checks import lever_arm, rod_position


@pytest.fixture(scope="module")
def ref():
    return load_params()


def test_reference_set_is_consistent_and_its_rod_endstops_lie_inside_the_linkage_stroke(ref):
    k = ref.group("kinematics")
    es, rs, b0 = k["hinge_to_airframe_m"], k["hinge_to_rod_end_m"], k["neutral_angle_rad"]
    lo = rod_position(es, rs, b0, k["min_surface_angle_rad"])
    hi = rod_position(es, rs, b0, k["max_surface_angle_rad"])
    assert lo <= ref["endstops.rod_min_m"] < ref["endstops.rod_max_m"] <= hi


def test_rod_position_is_zero_at_neutral_and_its_slope_is_the_lever_arm():
    es, rs, b0 = 0.30, 0.06, 1.08
    assert rod_position(es, rs, b0, 0.0) == 0.0
    h = 1e-6
    slope = (rod_position(es, rs, b0, h) - rod_position(es, rs, b0, -h)) / (2 * h)
    assert slope == pytest.approx(lever_arm(es, rs, b0, 0.0), rel=1e-8)
    # hand computation: L(0) = sqrt(0.09 + 0.0036 - 0.036 cos 1.08)
    l0 = math.sqrt(0.09 + 0.0036 - 2 * 0.30 * 0.06 * math.cos(1.08))
    assert lever_arm(es, rs, b0, 0.0) == pytest.approx(0.30 * 0.06 * math.sin(1.08) / l0)


def test_rod_min_endstop_must_be_below_rod_max(write_params, ref):
    path = write_params({"endstops.rod_min_m": "0.0", "endstops.rod_max_m": "-0.001"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "endstops.rod_min_m",
        "must be below endstops.rod_max_m = -0.001 m",
        "got 0.0 m",
        "allowed: < -0.001 m",
    )


def test_surface_min_endstop_must_be_below_surface_max(write_params):
    path = write_params({"endstops.surface_min_rad": "0.1", "endstops.surface_max_rad": "0.05"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "endstops.surface_min_rad",
        "endstops.surface_max_rad = 0.05 rad",
        "got 0.1 rad",
        "< 0.05 rad",
    )


def test_kinematic_range_min_must_be_below_its_max(write_params):
    path = write_params({"kinematics.min_surface_angle_rad": "0.35"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "kinematics.min_surface_angle_rad",
        "kinematics.max_surface_angle_rad = 0.35 rad",
        "got 0.35 rad",
        "< 0.35 rad",
    )


def test_surface_endstops_must_lie_inside_the_kinematic_range(write_params, ref):
    path = write_params({"endstops.surface_min_rad": "-0.4", "endstops.surface_max_rad": "0.4"})
    msg = error_text(load_params, path)
    lo, hi = ref["kinematics.min_surface_angle_rad"], ref["kinematics.max_surface_angle_rad"]
    assert_mentions(
        msg,
        str(path),
        f"endstops.surface_min_rad: must be at least kinematics.min_surface_angle_rad = {lo!r} rad",
        "got -0.4 rad",
        f">= {lo!r} rad",
        f"endstops.surface_max_rad: must be at most kinematics.max_surface_angle_rad = {hi!r} rad",
        "got 0.4 rad",
        f"<= {hi!r} rad",
    )


def test_rod_endstops_must_lie_inside_the_stroke_the_linkage_produces(write_params, ref):
    path = write_params({"endstops.rod_min_m": "-0.05", "endstops.rod_max_m": "0.05"})
    msg = error_text(load_params, path)
    k = ref.group("kinematics")
    es, rs, b0 = k["hinge_to_airframe_m"], k["hinge_to_rod_end_m"], k["neutral_angle_rad"]
    stroke = (
        f"[{rod_position(es, rs, b0, k['min_surface_angle_rad']):.6g}, "
        f"{rod_position(es, rs, b0, k['max_surface_angle_rad']):.6g}]"
    )
    assert_mentions(
        msg,
        str(path),
        "endstops.rod_min_m",
        "endstops.rod_max_m",
        "got -0.05 m",
        "got 0.05 m",
        f"rod stroke {stroke} m",
        f"allowed: {stroke} m",
        "kinematics.hinge_to_airframe_m = ",
    )


def test_linkage_must_keep_the_rod_length_monotonic_over_the_kinematic_range(write_params):
    path = write_params({"kinematics.neutral_angle_rad": "2.9"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "kinematics.max_surface_angle_rad",
        "kinematics.neutral_angle_rad = 2.9 rad",
        "below pi",
        f"< {math.pi - 2.9!r} rad",
    )
    path = write_params({"kinematics.neutral_angle_rad": "0.2"}, name="low.toml")
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "kinematics.min_surface_angle_rad",
        "kinematics.neutral_angle_rad = 0.2 rad",
        "above 0",
        "> -0.2 rad",
    )


def test_hinge_to_airframe_must_be_longer_than_hinge_to_rod_end(write_params):
    path = write_params({"kinematics.hinge_to_rod_end_m": "0.4", "kinematics.hinge_to_airframe_m": "0.3"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "kinematics.hinge_to_airframe_m",
        "kinematics.hinge_to_rod_end_m = 0.4 m",
        "got 0.3 m",
        "> 0.4 m",
    )


def test_loop_rates_must_divide_the_step_rate_into_whole_steps(write_params):
    path = write_params({"controller.speed_loop_rate_hz": "1400.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "controller.speed_loop_rate_hz",
        "controller.step_rate_hz = 12000.0 Hz",
        "8.57143",
        "not a whole number",
        "got 1400.0 Hz",
        "1500 or 1333.33 Hz",
    )


def test_loop_rate_ratio_tolerates_rounding_below_1e_9(write_params):
    ps = load_params(write_params({"controller.speed_loop_rate_hz": repr(12000.0 / 8 * (1 + 1e-12))}))
    assert ps["controller.speed_loop_rate_hz"] == pytest.approx(1500.0)


def test_loop_rates_must_be_ordered_setpoint_position_speed_step(write_params):
    path = write_params({"controller.position_loop_rate_hz": "2000.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "controller.position_loop_rate_hz",
        "must be at most controller.speed_loop_rate_hz = 1500.0 Hz",
        "got 2000.0 Hz",
        "<= 1500.0 Hz",
    )


def test_loop_rate_above_the_step_rate_is_rejected(write_params):
    path = write_params({"controller.speed_loop_rate_hz": "24000.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "controller.speed_loop_rate_hz",
        "controller.step_rate_hz = 12000.0 Hz",
        "got 24000.0 Hz",
    )


def test_current_limit_must_not_exceed_the_motor_rating(write_params, ref):
    path = write_params({"controller.current_limit_a": "25.0"})
    msg = error_text(load_params, path)
    imax = ref["motor.max_current_a"]
    assert_mentions(
        msg,
        str(path),
        "controller.current_limit_a",
        f"motor.max_current_a = {imax!r} A",
        "got 25.0 A",
        f"<= {imax!r} A",
    )


def test_speed_limit_must_not_exceed_the_motor_max_speed(write_params, ref):
    path = write_params({"controller.speed_limit_rad_s": "300.0"})
    msg = error_text(load_params, path)
    wmax = ref["motor.max_speed_rad_s"]
    assert_mentions(
        msg,
        str(path),
        "controller.speed_limit_rad_s",
        f"motor.max_speed_rad_s = {wmax!r} rad/s",
        "got 300.0 rad/s",
        f"<= {wmax!r} rad/s",
    )


@pytest.mark.parametrize("key", ["controller.speed_filter_cutoff_hz", "controller.command_filter_cutoff_hz"])
def test_filter_cutoffs_must_be_below_the_speed_loop_nyquist_frequency(write_params, key):
    path = write_params({key: "750.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        key,
        "Nyquist",
        "controller.speed_loop_rate_hz = 1500.0 Hz",
        "got 750.0 Hz",
        "< 750.0 Hz",
    )


def test_current_sensor_range_must_cover_the_motor_max_current(write_params, ref):
    path = write_params({"sensors.current_range_a": "10.0"})
    msg = error_text(load_params, path)
    imax = ref["motor.max_current_a"]
    assert_mentions(
        msg,
        str(path),
        "sensors.current_range_a",
        f"motor.max_current_a = {imax!r} A",
        "got 10.0 A",
        f">= {imax!r} A",
    )


def test_indirect_efficiency_above_direct_efficiency_is_allowed(write_params):
    ps = load_params(write_params({"screw.direct_efficiency": "0.8", "screw.indirect_efficiency": "0.9"}))
    assert ps["screw.indirect_efficiency"] > ps["screw.direct_efficiency"]


def test_consistency_is_checked_even_when_other_keys_are_bad(write_params):
    path = write_params({"motor.resistance_ohm": '"x"', "controller.current_limit_a": "25.0"})
    msg = error_text(load_params, path)
    assert_mentions(msg, "motor.resistance_ohm", "controller.current_limit_a")


def test_lever_arm_equals_the_papers_equation_2_over_the_kinematic_range():
    es, rs, b0 = 0.30, 0.06, 1.08
    for beta in (-0.35, -0.1, 0.0, 0.2, 0.35):
        l0 = math.sqrt(es**2 + rs**2 - 2 * es * rs * math.cos(beta + b0))  # eq. 3
        paper = math.sqrt(es**2 - ((es**2 - rs**2 + l0**2) / (2 * l0)) ** 2)  # eq. 2
        assert lever_arm(es, rs, b0, beta) == pytest.approx(paper, rel=1e-9)


def test_backlash_contact_must_be_stiffer_than_the_whole_attachment(write_params, ref):
    """The high-fidelity model's rule is a parameter rule: `params check` and every load apply it."""
    path = write_params(
        {"kinematics.stiffness_n_per_m": "5e8", "hifi.backlash_contact_stiffness_n_per_m": "4e8"}
    )
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "hifi.backlash_contact_stiffness_n_per_m",
        "must exceed kinematics.stiffness_n_per_m = 500000000.0 N/m",
        "got 400000000.0 N/m",
        "allowed: > 500000000.0 N/m",
    )
    from ironbird.params import check_file

    assert_mentions(error_text(check_file, path), "hifi.backlash_contact_stiffness_n_per_m")
    msg = error_text(ref.with_overrides, ["kinematics.stiffness_n_per_m=1e10"])
    assert_mentions(msg, "--set kinematics.stiffness_n_per_m=1e10", "must exceed")


def test_validation_modules_do_not_import_the_loader():
    """loader imports paramset and checks; neither imports the loader back (no import cycle)."""
    import ast
    from pathlib import Path

    import ironbird.params as P

    for name in ("paramset.py", "checks.py", "schema.py"):
        tree = ast.parse((Path(P.__file__).parent / name).read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert "ironbird.params.loader" not in imported, name
