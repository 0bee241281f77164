import json

import numpy as np
import pytest

from ironbird.results import Results


def make(n=101, meta=None):
    t = np.linspace(0.0, 1.0, n)
    cmd = np.where(t >= 0.2, 0.01, 0.0)
    pos = 0.01 * np.sin(2 * np.pi * t)
    speed = 2 * np.pi * np.cos(2 * np.pi * t)
    return Results(
        t,
        {"position_cmd_m": cmd, "rod_position_m": pos, "speed_rad_s": speed},
        {"position_cmd_m": "m", "rod_position_m": "m", "speed_rad_s": "rad/s"},
        meta if meta is not None else {"scenario": "sine", "level": 1},
    )


def test_basic_access():
    r = make()
    assert r.names == ("position_cmd_m", "rod_position_m", "speed_rad_s")
    assert len(r) == 101
    assert r.duration_s == pytest.approx(1.0)
    assert r.unit("speed_rad_s") == "rad/s"
    assert "rod_position_m" in r and "nope" not in r
    assert r["rod_position_m"].dtype == np.float64
    assert r.final("position_cmd_m") == 0.01
    assert r.time_s.dtype == np.float64


def test_arrays_are_copied_and_readonly():
    t = np.arange(3.0)
    x = np.array([1.0, 2.0, 3.0])
    r = Results(t, {"x": x}, {"x": "1"})
    x[0] = 99.0
    assert r["x"][0] == 1.0
    with pytest.raises(ValueError):
        r["x"][0] = 5.0


def test_length_mismatch_names_signal():
    with pytest.raises(ValueError, match=r"rod_position_m.*length 4.*length 5"):
        Results(np.arange(5.0), {"rod_position_m": np.zeros(4)}, {"rod_position_m": "m"})


def test_missing_unit_names_signal():
    with pytest.raises(ValueError, match=r"motor_current_a.*no unit"):
        Results(np.arange(3.0), {"x": np.zeros(3), "motor_current_a": np.zeros(3)}, {"x": "m"})


def test_2d_signal_names_signal():
    with pytest.raises(ValueError, match=r"winding_temp_k.*1-D.*shape"):
        Results(np.arange(3.0), {"winding_temp_k": np.zeros((3, 2))}, {"winding_temp_k": "K"})


def test_time_validation():
    with pytest.raises(ValueError, match=r"time_s.*non-finite"):
        Results(np.array([0.0, np.nan, 2.0]), {}, {})
    with pytest.raises(ValueError, match=r"time_s.*increasing"):
        Results(np.array([0.0, 2.0, 1.0]), {}, {})
    with pytest.raises(ValueError, match=r"time_s.*1-D"):
        Results(np.zeros((2, 2)), {}, {})


def test_other_validation():
    with pytest.raises(ValueError, match=r"unknown signal 'rod_positon_m'.*did you mean 'rod_position_m'"):
        Results(
            np.arange(2.0), {"rod_position_m": np.zeros(2)}, {"rod_position_m": "m", "rod_positon_m": "m"}
        )
    with pytest.raises(ValueError, match=r"'x'.*invalid unit"):
        Results(np.arange(2.0), {"x": np.zeros(2)}, {"x": ""})
    with pytest.raises(ValueError, match="reserved"):
        Results(np.arange(2.0), {"time_s": np.zeros(2)}, {"time_s": "s"})
    with pytest.raises(ValueError, match="name 'a b'"):
        Results(np.arange(2.0), {"a b": np.zeros(2)}, {"a b": "m"})
    with pytest.raises(ValueError, match="metadata is not JSON"):
        Results(np.arange(2.0), {}, {}, {"obj": object()})


def test_numpy_metadata_is_accepted():
    r = Results(np.arange(2.0), {}, {}, {"rate_hz": np.float64(1000.0), "n": np.int64(3)})
    assert r.metadata["rate_hz"] == 1000.0


def test_mistyped_name_suggests():
    r = make()
    with pytest.raises(KeyError, match="did you mean 'rod_position_m'"):
        r["rod_positon_m"]
    with pytest.raises(KeyError, match="did you mean 'speed_rad_s'"):
        r.unit("sped_rad_s")
    with pytest.raises(KeyError, match="unknown signal 'zzz'"):
        r["zzz"]


def test_at_interpolation_hand_checked():
    r = Results([0.0, 1.0, 3.0], {"x": [0.0, 10.0, 30.0], "y": [1.0, -1.0, 3.0]}, {"x": "m", "y": "A"})
    assert r.at("x", 0.5) == pytest.approx(5.0)
    assert r.at("x", 2.0) == pytest.approx(20.0)
    assert r.at("y", 0.25) == pytest.approx(0.5)  # 1 + 0.25 * (-2)
    assert r.at("y", 2.5) == pytest.approx(2.0)  # -1 + 0.75 * 4
    assert r.at("y", 3.0) == 3.0
    assert isinstance(r.at("x", 1.0), float)
    np.testing.assert_allclose(r.at("x", [0.0, 1.5]), [0.0, 15.0])
    with pytest.raises(ValueError, match="outside"):
        r.at("x", 3.5)


def test_select_and_decimate():
    r = make()
    s = r.select(["speed_rad_s", "position_cmd_m"])
    assert s.names == ("speed_rad_s", "position_cmd_m")
    assert s.unit("speed_rad_s") == "rad/s"
    assert s.metadata == r.metadata
    with pytest.raises(KeyError, match="did you mean"):
        r.select(["speed_rad"])
    d = r.decimate(10)
    assert len(d) == 11
    np.testing.assert_array_equal(d.time_s, r.time_s[::10])
    np.testing.assert_array_equal(d["rod_position_m"], r["rod_position_m"][::10])
    assert d.names == r.names
    assert r.decimate(1) is not r and len(r.decimate(1)) == len(r)
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="positive integer"):
            r.decimate(bad)


def test_to_pandas():
    r = make()
    df = r.to_pandas()
    assert list(df.columns) == ["time_s", *r.names]
    assert df.attrs["units"]["speed_rad_s"] == "rad/s"
    assert df.attrs["units"]["time_s"] == "s"
    np.testing.assert_array_equal(df["rod_position_m"].to_numpy(), r["rod_position_m"])


def test_summary():
    r = make()
    s = r.summary()
    assert s["position_cmd_m"] == {"min": 0.0, "max": 0.01, "final": 0.01, "unit": "m"}
    assert s["rod_position_m"]["max"] == pytest.approx(0.01)
    assert s["rod_position_m"]["min"] == pytest.approx(-0.01)
    json.dumps(s)


# ---- jsonable: the one JSON cleaner of the package (results metadata, writers, campaign manifests,
# rt / serve / peer / bench / calibrate --json) ---------------------------------------------------------
SAMPLE = {
    "a": np.float64(1.5),
    "b": np.int64(3),
    "c": np.float32(0.1),
    "d": np.bool_(True),
    "e": np.array([[1.0, np.nan], [np.inf, 2.0]]),
    "f": (1, np.int32(2), [np.float64(-np.inf)]),
    "g": {"h": float("nan"), "i": "txt", "j": None},
    "k": np.arange(3, dtype=np.int16),
    "s": {3},
}


def test_jsonable_writes_strict_json_with_nonfinite_as_null():
    from ironbird.results import jsonable

    assert json.dumps(jsonable(SAMPLE), allow_nan=False) == (
        '{"a": 1.5, "b": 3, "c": 0.10000000149011612, "d": true, "e": [[1.0, null], [null, 2.0]], '
        '"f": [1, 2, [null]], "g": {"h": null, "i": "txt", "j": null}, "k": [0, 1, 2], "s": [3]}'
    )


def test_jsonable_keeps_nonfinite_floats_when_asked():
    from ironbird.results import jsonable

    assert json.dumps(jsonable(SAMPLE, finite=False)) == (
        '{"a": 1.5, "b": 3, "c": 0.10000000149011612, "d": true, "e": [[1.0, NaN], [Infinity, 2.0]], '
        '"f": [1, 2, [-Infinity]], "g": {"h": NaN, "i": "txt", "j": null}, "k": [0, 1, 2], "s": [3]}'
    )


def test_jsonable_leaves_unknown_objects_to_json_to_refuse():
    from ironbird.results import jsonable

    with pytest.raises(TypeError):
        json.dumps(jsonable({"x": object()}))
    with pytest.raises(ValueError, match="not JSON-serialisable"):
        make(meta={"x": object()})


def test_the_json_documents_of_writers_campaign_and_bench_use_it():
    from ironbird.bench.step import to_json
    from ironbird.campaign.dataset import dumps
    from ironbird.io.writers import _dumps

    assert _dumps({"b": np.int64(3), "a": [np.nan]}) == '{"b":3,"a":[NaN]}'
    assert dumps({"b": np.int64(3), "a": {2, 1}}) == '{"a":[1,2],"b":3}'
    assert to_json({"levels": [{"x": np.float64(np.inf), "_sample_us": np.arange(2.0)}]}) == {
        "levels": [{"x": None}]
    }
