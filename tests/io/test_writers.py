import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import scipy.io

from ironbird.io import read_csv, read_parquet, write_results
from ironbird.io.writers import matlab_names
from ironbird.results import Results

META = {
    "scenario": {"name": "step_and_sine", "source": "builtin"},
    "parameter_set": "params/sets/reference.toml",
    "parameters": {"motor": {"kt_nm_per_a": 0.12, "poles": 4}, "screw": {"lead_m": 0.005}},
    "level": 2,
    "step_rate_hz": 10000.0,
    "ironbird_version": "0.1.0",
    "status_counts": {"clamped_inputs": 0, "overruns": 3},
}


@pytest.fixture
def results():
    rng = np.random.default_rng(1)
    t = np.arange(0, 2001) * 1e-4
    cmd = np.where(t >= 0.05, 0.02, 0.0)
    pos = 0.02 * np.sin(2 * np.pi * 5 * t) + rng.normal(0, 1e-9, t.size)
    cur = rng.normal(0, 3.0, t.size) * np.pi  # full-mantissa values
    return Results(
        t,
        {"position_cmd_m": cmd, "rod_position_m": pos, "motor_current_a": cur, "status": np.ones_like(t)},
        {"position_cmd_m": "m", "rod_position_m": "m", "motor_current_a": "A", "status": "1"},
        META,
    )


def test_parquet_round_trip_exact(results, tmp_path):
    path = write_results(results, tmp_path / "run.parquet")
    back = read_parquet(path)
    assert back.names == results.names
    np.testing.assert_array_equal(back.time_s, results.time_s)
    for n in results.names:
        np.testing.assert_array_equal(back[n], results[n])
        assert back.unit(n) == results.unit(n)
    assert back.metadata == META


def test_parquet_readable_by_pyarrow_and_pandas(results, tmp_path):
    path = write_results(results, tmp_path / "run.parquet")
    schema = pq.read_schema(path)
    units = json.loads(schema.metadata[b"ironbird.units"])
    assert units == {
        "time_s": "s",
        "position_cmd_m": "m",
        "rod_position_m": "m",
        "motor_current_a": "A",
        "status": "1",
    }
    assert json.loads(schema.metadata[b"ironbird.metadata"]) == META
    assert schema.field("motor_current_a").metadata[b"unit"] == b"A"
    assert schema.field("time_s").metadata[b"unit"] == b"s"
    table = pq.read_table(path)
    assert table.column_names == ["time_s", *results.names]
    assert all(str(f.type) == "double" for f in table.schema)
    df = pd.read_parquet(path)
    assert list(df.columns) == ["time_s", *results.names]
    assert df.attrs["units"]["rod_position_m"] == "m"
    assert df.attrs["metadata"]["scenario"]["name"] == "step_and_sine"
    np.testing.assert_array_equal(df["rod_position_m"].to_numpy(), results["rod_position_m"])


def test_csv_round_trip(results, tmp_path):
    path = write_results(results, tmp_path / "out" / "run.csv")  # creates the directory
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# ironbird")
    meta_lines = [ln for ln in lines if ln.startswith("# ironbird metadata:")]
    assert len(meta_lines) == 1
    assert json.loads(meta_lines[0].split(":", 1)[1]) == META
    header = next(ln for ln in lines if not ln.startswith("#"))
    assert header.split(",") == [
        "time_s [s]",
        "position_cmd_m [m]",
        "rod_position_m [m]",
        "motor_current_a [A]",
        "status [1]",
    ]
    back = read_csv(path)
    assert back.metadata == META
    np.testing.assert_allclose(back.time_s, results.time_s, rtol=1e-15, atol=0)
    for n in results.names:
        assert back.unit(n) == results.unit(n)
        np.testing.assert_allclose(back[n], results[n], rtol=1e-15, atol=0)
        np.testing.assert_array_equal(back[n], results[n])  # %.17g is exact in fact
    # independent reader: pandas with comment lines skipped
    df = pd.read_csv(path, comment="#", float_precision="round_trip")
    assert list(df.columns)[2] == "rod_position_m [m]"
    np.testing.assert_allclose(df["motor_current_a [A]"], results["motor_current_a"], rtol=1e-15, atol=0)


def test_mat_round_trip(results, tmp_path):
    path = write_results(results, tmp_path / "run.mat")
    m = scipy.io.loadmat(path, squeeze_me=True, chars_as_strings=True)
    np.testing.assert_array_equal(m["time_s"], results.time_s)
    for n in results.names:
        np.testing.assert_array_equal(np.ravel(m[n]), results[n])
    units = m["units"]
    assert str(units["rod_position_m"]) == "m"
    assert str(units["motor_current_a"]) == "A"
    assert str(units["time_s"]) == "s"
    assert json.loads(str(m["metadata_json"])) == META
    # column vectors for MATLAB
    raw = scipy.io.loadmat(path)
    assert raw["rod_position_m"].shape == (len(results), 1)


def test_mat_names_made_valid(tmp_path):
    t = np.arange(3.0)
    names = ["1st.signal", "units", "a-b", "a_b", "x" * 80]
    r = Results(t, {n: t * i for i, n in enumerate(names)}, dict.fromkeys(names, "m"))
    mapping = matlab_names(r.names)
    assert len(set(mapping.values())) == len(names)
    assert all(len(v) <= 63 and v[0].isalpha() for v in mapping.values())
    assert mapping["units"] != "units"
    path = write_results(r, tmp_path / "odd.mat")
    m = scipy.io.loadmat(path, squeeze_me=True)
    for i, n in enumerate(names):
        np.testing.assert_array_equal(m[mapping[n]], t * i)
        assert str(m["signal_names"][mapping[n]]) == n


def test_bad_suffix_names_path(results, tmp_path):
    bad = tmp_path / "run.txt"
    with pytest.raises(ValueError) as err:
        write_results(results, bad)
    msg = str(err.value)
    assert str(bad) in msg
    assert ".parquet" in msg and ".csv" in msg and ".mat" in msg
    with pytest.raises(ValueError, match="none"):
        write_results(results, tmp_path / "noext")
    assert not bad.exists()


def test_uppercase_suffix_accepted(results, tmp_path):
    path = write_results(results, tmp_path / "RUN.CSV")
    assert path.exists()


def test_empty_signals_round_trip(tmp_path):
    r = Results(np.linspace(0, 1, 5), {}, {}, {"scenario": "idle"})
    back = read_parquet(write_results(r, tmp_path / "e.parquet"))
    assert back.names == () and len(back) == 5 and back.metadata == {"scenario": "idle"}
    back = read_csv(write_results(r, tmp_path / "e.csv"))
    np.testing.assert_array_equal(back.time_s, r.time_s)
