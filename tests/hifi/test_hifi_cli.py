"""``ironbird simulate SCENARIO --model hifi``: the high-fidelity model from the command line,
with the outputs, units and writers of the real-time model (issue "Credible physics", 6)."""

import json

import numpy as np
import pyarrow.parquet as pq

from ironbird.cli import main
from ironbird.hifi.model import simulate_hifi
from ironbird.sim.simulate import simulate


def test_hifi_from_the_command_line_equals_the_library_and_writes_the_same_columns(tmp_path, capsys):
    out = tmp_path / "hifi.parquet"
    assert main(["simulate", "current_loop", "--model", "hifi", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["level"] == "hifi" and summary["steps"] == 120
    table = pq.read_table(out)
    lib = simulate_hifi("current_loop")
    for name in ("i_q_a", "rod_position_m", "motor_torque_nm", "dc_power_w"):
        np.testing.assert_array_equal(table.column(name).to_numpy(), lib[name])
    # the columns both models produce carry the same units as the real-time model's
    rt = simulate("current_loop")
    units = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    shared = [n for n in rt.names if n in lib.names]
    assert len(shared) > 20
    for name in shared:
        assert units[name] == lib.unit(name) == rt.unit(name), name


def test_a_level_with_the_hifi_model_is_a_clear_error(capsys):
    assert main(["simulate", "current_loop", "--model", "hifi", "--level", "V7"]) == 2
    err = capsys.readouterr().err
    assert "--level" in err and "real-time model only" in err and "'V7'" in err
