"""Scenario.inputs() returns the array the compiled model reads: shape, dtype, layout, defaults; and
a scenario survives to_dict()/from_dict() (metadata) unchanged."""

import dataclasses
import json
import textwrap

import numpy as np
import pytest

from ironbird.core import layout
from ironbird.errors import InputErrors
from ironbird.scenarios import DEFAULTS, Constant, Scenario, Sine, load_scenario

COL = {name: i for i, name in enumerate(layout.INPUT_NAMES)}


@pytest.mark.parametrize("rate", [12000.0, 1000.0, 24000])
def test_inputs_shape_dtype_and_contiguity(rate):
    sc = load_scenario("position_loop")
    x = sc.inputs(rate)
    assert x.shape == (round(0.6 * rate), layout.N_INPUTS)
    assert x.dtype == np.float64 and x.flags["C_CONTIGUOUS"]
    assert sc.n_steps(rate) == x.shape[0]


def test_row_k_holds_the_inputs_at_k_over_rate():
    sc = load_scenario("speed_loop")
    rate = 12000.0
    x = sc.inputs(rate)
    t = sc.times(rate)
    assert t[0] == 0.0 and t[1] == 1 / rate and t[-1] == (x.shape[0] - 1) / rate
    np.testing.assert_array_equal(x[:, COL["speed_cmd_rad_s"]], sc.signal("speed_cmd_rad_s", t))
    assert x[239, COL["speed_cmd_rad_s"]] == 0.0 and x[240, COL["speed_cmd_rad_s"]] == 209.44
    np.testing.assert_array_equal(sc.inputs_at(t[100:200]), x[100:200])


def test_undriven_inputs_keep_their_defaults(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("[scenario]\nduration_s = 0.01\n")
    sc = load_scenario(path)
    assert sc.name == "empty" and sc.key_signals == () and sc.initial == {"rod_position_m": 0.0}
    x = sc.inputs(12000.0)
    expected = np.zeros(layout.N_INPUTS)
    expected[COL["mode"]] = layout.MODE_POSITION
    expected[COL["brake_release"]] = 1.0
    expected[COL["rotor_condition"]] = layout.ROTOR_FREE
    np.testing.assert_array_equal(x, np.broadcast_to(expected, x.shape))
    assert DEFAULTS["brake_release"] == 1.0 and DEFAULTS["magnet_degradation"] == 0.0


def test_columns_follow_the_layout_order():
    sc = load_scenario("current_loop")
    x = sc.inputs(12000.0)
    for name, i in COL.items():
        np.testing.assert_array_equal(x[:, i], sc.signal(name, sc.times(12000.0)))


def test_scenario_is_frozen():
    sc = load_scenario("position_loop")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.duration_s = 1.0
    with pytest.raises(TypeError):
        sc.initial["rod_position_m"] = 1.0
    with pytest.raises(TypeError):
        sc.signals["mode"] = ()


def test_inputs_rechecks_the_generated_rows():
    # the constructor does not validate; inputs() still refuses out-of-range rows
    sc = Scenario(
        name="x",
        description="",
        duration_s=1.0,
        key_signals=(),
        initial={},
        source="<test>",
        signals={"position_cmd_m": (Sine(3.0, 1.0, end_s=1.0),), "mode": (Constant(1.5),)},
    )
    with pytest.raises(InputErrors) as info:
        sc.inputs(1000.0)
    keys = {e.key for e in info.value.errors}
    assert keys == {"inputs.position_cmd_m", "inputs.mode"}
    pos = next(e for e in info.value.errors if e.key == "inputs.position_cmd_m")
    assert pos.value == pytest.approx(3.0) and pos.unit == "m" and pos.allowed == "[-2, 2]"


@pytest.mark.parametrize(
    "name", ["current_loop", "speed_loop", "position_loop", "flight_profile", "full_stroke", "tet_sequence"]
)
def test_to_dict_is_json_ready_and_round_trips(name):
    sc = load_scenario(name)
    d = json.loads(json.dumps(sc.to_dict()))
    assert d["source"] == f"builtin:{name}" and d["scenario"]["format_version"] == 1
    back = Scenario.from_dict(d)
    assert back.source == f"builtin:{name}"
    assert back.signals == sc.signals and back.initial == sc.initial
    assert (back.name, back.duration_s, back.key_signals, back.description) == (
        sc.name,
        sc.duration_s,
        sc.key_signals,
        sc.description,
    )
    np.testing.assert_array_equal(back.inputs(12000.0), sc.inputs(12000.0))


def test_csv_scenario_round_trips_from_another_directory(tmp_path, monkeypatch):
    (tmp_path / "profile.csv").write_text("time_s,cmd\n0,0\n0.5,0.002\n1,0\n")
    path = tmp_path / "csv_case.toml"
    path.write_text(
        textwrap.dedent("""
        [scenario]
        duration_s = 1.0
        [inputs.position_cmd_m]
        kind = "csv"
        file = "profile.csv"
        column = "cmd"
    """)
    )
    sc = load_scenario(path)
    monkeypatch.chdir(tmp_path.parent)
    back = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    np.testing.assert_array_equal(back.inputs(1000.0), sc.inputs(1000.0))
    assert back.signal("position_cmd_m", np.array([0.25]))[0] == pytest.approx(0.001)


def test_summary_is_the_first_line_of_the_description():
    sc = load_scenario("tet_sequence")
    assert sc.summary == sc.description.splitlines()[0]
    assert "\n" not in sc.summary
