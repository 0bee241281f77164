import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import scipy.io

from ironbird._version import __version__
from ironbird.io import csv_sidecar, read_csv, read_mat, read_parquet, write_results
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


def test_csv_is_plain_for_pandas_with_metadata_in_a_sidecar(results, tmp_path):
    path = write_results(results, tmp_path / "out" / "run.csv")  # creates the directory
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == [
        "time_s [s]",
        "position_cmd_m [m]",
        "rod_position_m [m]",
        "motor_current_a [A]",
        "status [1]",
    ]
    assert not any(ln.startswith("#") for ln in lines) and len(lines) == 1 + len(results)
    # an independent reader with its defaults: one header row, every column float
    df = pd.read_csv(path)
    assert list(df.columns)[2] == "rod_position_m [m]" and len(df) == len(results)
    assert all(dt == np.float64 for dt in df.dtypes[:4])
    # the values round-trip exactly (17 significant digits); pandas' default C parser is itself
    # accurate to ~1 ulp only, so the exact check reads with its round-trip parser
    exact = pd.read_csv(path, float_precision="round_trip")
    np.testing.assert_array_equal(exact["motor_current_a [A]"], results["motor_current_a"])
    side = json.loads(csv_sidecar(path).read_text())
    assert csv_sidecar(path).name == "run.csv.json"
    assert side["metadata"] == META and side["rows"] == len(results) and side["data_file"] == "run.csv"
    assert side["columns"][2] == {"name": "rod_position_m", "unit": "m"}
    assert side["ironbird_version"] == __version__
    back = read_csv(path)
    assert back.metadata == META
    for n in results.names:
        assert back.unit(n) == results.unit(n)
        np.testing.assert_array_equal(back[n], results[n])  # %.17g is exact
    # without the sidecar the data and units still read back
    csv_sidecar(path).unlink()
    assert read_csv(path).metadata == {} and read_csv(path).unit("motor_current_a") == "A"


def test_csv_of_earlier_versions_still_reads(results, tmp_path):
    old = tmp_path / "old.csv"
    body = write_results(results, tmp_path / "x.csv").read_text()
    old.write_text(f"# ironbird 0.1.0 results\n# ironbird metadata: {json.dumps(META)}\n" + body)
    assert read_csv(old).metadata == META


def _struct_fields(rec):
    return {k: rec[k] for k in rec.dtype.names}


def test_mat_is_a_simulink_structure_with_time(results, tmp_path):
    path = write_results(results, tmp_path / "run.mat")
    m = scipy.io.loadmat(path)
    assert {k for k in m if not k.startswith("__")} == {
        "record",
        "units",
        "ironbird_version",
        "metadata_json",
    }
    rec = m["record"][0, 0]
    assert set(rec.dtype.names) == {"time", "signals", "blockName"}
    assert rec["time"].shape == (len(results), 1)  # a column, as From Workspace wants it
    np.testing.assert_array_equal(rec["time"][:, 0], results.time_s)
    sig = rec["signals"]
    assert sig.shape == (1, len(results.names))  # a 1 x n struct array: signals(i)
    labels = [str(sig[0, i]["label"][0]) for i in range(sig.shape[1])]
    assert labels == list(results.names)
    for i, n in enumerate(results.names):
        s = sig[0, i]
        assert s["values"].shape == (len(results), 1)
        np.testing.assert_array_equal(s["values"][:, 0], results[n])
        assert float(s["dimensions"][0, 0]) == 1.0 and str(s["unit"][0]) == results.unit(n)
    assert json.loads(str(m["metadata_json"][0])) == META
    assert str(m["ironbird_version"][0]) == __version__
    back = read_mat(path)
    assert back.names == results.names and back.metadata == META
    np.testing.assert_array_equal(back["motor_current_a"], results["motor_current_a"])


def test_mat_groups_a_rig_record_per_actuator(tmp_path):
    t = np.arange(4.0) * 0.002
    names = [
        "aileron_inboard.position_cmd",
        "aileron_inboard.rod_position",
        "spoiler_3.rod_position",
        "rtt_us",
    ]
    groups = {names[0]: "aileron_inboard", names[1]: "aileron_inboard", names[2]: "spoiler_3"}
    r = Results(t, {n: t * (i + 1) for i, n in enumerate(names)}, dict(zip(names, ["m", "m", "m", "us"])),
                {"signal_groups": groups})  # fmt: skip
    m = scipy.io.loadmat(write_results(r, tmp_path / "rig.mat"), simplify_cells=True)
    assert {k for k in m if not k.startswith("__")} == {
        "aileron_inboard", "spoiler_3", "record", "units", "ironbird_version", "metadata_json"
    }  # fmt: skip
    ail = m["aileron_inboard"]
    assert [s["label"] for s in ail["signals"]] == ["position_cmd", "rod_position"]
    np.testing.assert_array_equal(ail["signals"][1]["values"], t * 2)
    assert ail["blockName"] == "ironbird/aileron_inboard"
    sp = m["spoiler_3"]["signals"]
    assert sp["label"] == "rod_position" and sp["unit"] == "m"  # one signal: a scalar struct
    assert m["record"]["signals"]["label"] == "rtt_us"
    back = read_mat(tmp_path / "rig.mat")
    assert sorted(back.names) == sorted(names)
    np.testing.assert_array_equal(back["spoiler_3.rod_position"], t * 3)


def test_mat_names_made_valid(tmp_path):
    t = np.arange(3.0)
    names = ["1st.signal", "units", "a-b", "a_b", "x" * 80]
    mapping = matlab_names(names)
    assert len(set(mapping.values())) == len(names)
    assert all(len(v) <= 63 and v[0].isalpha() for v in mapping.values())
    assert mapping["units"] != "units"
    r = Results(t, {n: t * i for i, n in enumerate(names)}, dict.fromkeys(names, "m"),
                {"signal_groups": dict(zip(names, names))})  # fmt: skip
    m = scipy.io.loadmat(write_results(r, tmp_path / "odd.mat"), simplify_cells=True)
    for i, n in enumerate(names):
        np.testing.assert_array_equal(m[mapping[n]]["signals"]["values"], t * i)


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
