"""Long runs in bounded memory: the chunked driver, decimation through the anti-alias filter,
streaming to Parquet/CSV."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from scipy import signal

from ironbird.errors import InputError
from ironbird.io import read_csv, read_parquet, write_stream
from ironbird.scenarios import load_scenario
from ironbird.sim.recording import anti_alias_sos
from ironbird.sim.simulate import simulate, simulate_stream

DISCRETE = {"friction_mode", "status", "input_mode", "input_brake_release"}


@pytest.fixture(scope="module")
def full_position_loop():
    return simulate("position_loop")


def test_full_rate_stream_is_simulate_sample_for_sample(full_position_loop):
    full = full_position_loop
    for chunk_s in (0.07, 1.0):  # chunk boundaries cut the run anywhere: no trace in the record
        st = simulate_stream("position_loop", chunk_s=chunk_s)
        res = st.collect()
        assert res.names == full.names and st.n_dec == 1 and st.anti_alias_order == 0
        np.testing.assert_array_equal(res.time_s, full.time_s)
        for n in full.names:
            np.testing.assert_array_equal(res[n], full[n], err_msg=n)
        md = res.metadata
        assert md["complete"] and md["steps"] == full.metadata["steps"]
        assert md["status_counts"] == full.metadata["status_counts"]
        assert md["energy_j"] == full.metadata["energy_j"]
        assert md["energy_balance_relative_error"] == pytest.approx(
            full.metadata["energy_balance_relative_error"], rel=1e-9
        )


def _offline_decimation(x, sos5, n_dec):
    """scipy's filter (not ours) from steady state at the first sample, then every n_dec-th."""
    sos = np.column_stack([sos5[:, :3], np.ones(len(sos5)), sos5[:, 3:]])
    zi = signal.sosfilt_zi(sos) * x[0]
    y, _ = signal.sosfilt(sos, x, zi=zi)
    return y[::n_dec]


def test_long_run_record_is_the_decimation_of_a_full_rate_run_over_the_overlap():
    sc = load_scenario("flight_profile")
    long = dataclasses.replace(sc, duration_s=3.0)
    short = dataclasses.replace(sc, duration_s=1.2)
    names = ["rod_position_m", "i_q_a", "rotor_speed_rad_s", "winding_temperature_k", "status",
             "friction_mode", "input_position_cmd_m", "input_hinge_moment_nm", "input_mode"]  # fmt: skip
    rec = simulate_stream(long, record_rate_hz=1000, signals=names, chunk_s=0.25).collect()
    full = simulate(short)
    n_dec = 12
    assert rec.metadata["record_decimation"] == n_dec and len(rec) == 3000
    np.testing.assert_array_equal(rec.time_s[:1200], full.time_s[::n_dec])
    sos = anti_alias_sos(4, 1000.0, 12000.0)
    for n in names:
        x = full[n]
        got = rec[n][:1200]
        if n in DISCRETE:  # whole-valued: sampled, never filtered
            np.testing.assert_array_equal(got, x[::n_dec], err_msg=n)
        else:
            want = _offline_decimation(x, sos, n_dec)
            scale = max(np.max(np.abs(x)), 1e-30)
            assert np.max(np.abs(got - want)) <= 1e-9 * scale, n
    # a filter that did not start at steady state would show its start-up transient here
    assert rec["winding_temperature_k"][0] == pytest.approx(full["winding_temperature_k"][0], rel=1e-14)
    assert rec["rod_position_m"][0] == pytest.approx(full["rod_position_m"][0], abs=1e-15)
    # the filtered record is smoother than the raw samples, but follows the slow signal
    raw = full["i_q_a"][::n_dec]
    assert np.std(np.diff(rec["i_q_a"][:1200])) < np.std(np.diff(raw))
    # the same 3 s run again, another chunk size, and its first 1.2 s from a 1.2 s run: identical
    again = simulate_stream(short, record_rate_hz=1000, signals=names, chunk_s=0.1).collect()
    for n in names:
        np.testing.assert_array_equal(again[n], rec[n][:1200], err_msg=n)


def test_stream_to_parquet_in_row_groups_with_the_metadata_at_the_end(tmp_path):
    st = simulate_stream(
        "position_loop", record_rate_hz=2000, signals=["rod_position_m", "status"], chunk_s=0.05
    )
    path = write_stream(st, tmp_path / "s.parquet", row_group_rows=300)
    f = pq.ParquetFile(path)
    assert f.num_row_groups == 4 and f.metadata.num_rows == 1200
    schema = pq.read_schema(path)
    assert schema.field("rod_position_m").metadata[b"unit"] == b"m"
    md = json.loads(schema.metadata[b"ironbird.metadata"])
    assert md["complete"] and md["steps"] == 7200 and md["record_rate_hz"] == 2000.0
    df = pd.read_parquet(path)
    assert df.attrs["units"]["rod_position_m"] == "m" and df.attrs["metadata"]["complete"]
    back = read_parquet(path)
    assert back.metadata["status_counts"]["steps"] == 7200
    assert back["rod_position_m"][-1] == pytest.approx(0.0005, abs=5e-6)


def test_an_interrupted_stream_keeps_what_ran(tmp_path):
    st = simulate_stream("position_loop", record_rate_hz=1000, signals=["rod_position_m"], chunk_s=0.1)

    def stop(stream, chunk):
        if stream.steps_done >= 3600:
            raise KeyboardInterrupt

    for suffix in (".parquet", ".csv"):
        st = simulate_stream("position_loop", record_rate_hz=1000, signals=["rod_position_m"], chunk_s=0.1)
        with pytest.raises(KeyboardInterrupt):
            write_stream(st, tmp_path / f"cut{suffix}", on_chunk=stop)
        back = (read_parquet if suffix == ".parquet" else read_csv)(tmp_path / f"cut{suffix}")
        assert len(back) == 300 and back.time_s[-1] == pytest.approx(0.299)
        assert back.metadata["complete"] is False and "status_counts" not in back.metadata


def test_bad_record_rate_and_signal_names():
    with pytest.raises(InputError, match=r"--record-rate.*must divide the step rate 12000 Hz.*700"):
        simulate_stream("position_loop", record_rate_hz=700)
    with pytest.raises(InputError, match="did you mean 'rod_position_m'"):
        simulate_stream("position_loop", signals=["rod_positon_m"])
    with pytest.raises(ValueError, match="chunk_s"):
        simulate_stream("position_loop", chunk_s=0)
    st = simulate_stream("position_loop", signals=["i_q_a"])
    list(st)
    with pytest.raises(RuntimeError, match="runs once"):
        list(st)
