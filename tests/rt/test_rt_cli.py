"""``ironbird rt`` and ``ironbird bench``: ``ironbird.rt.cli.register`` through ``ironbird.cli.main``.

``ironbird rt`` runs here on a virtual clock (the executive's default clock is patched), so the
frame counts and the status lines are exact whatever the machine's load."""

import argparse
import json

import pytest

from ironbird.cli import main
from ironbird.rt import executive
from ironbird.rt.cli import register
from ironbird.rt.timebase import VirtualClock


@pytest.fixture
def virtual_time(monkeypatch):
    monkeypatch.setattr(executive, "system_clock", VirtualClock)


ONE = """
[rig]
name = "one"
[[actuator]]
name = "a1"
level = "lean"
[[servo]]
name = "s1"
"""


def test_register_adds_rt_and_bench():
    p = argparse.ArgumentParser(prog="ironbird")
    sub = p.add_subparsers(dest="command", required=True)
    register(sub)
    a = p.parse_args(["rt", "--rig", "single", "--duration", "2", "--pacing", "step", "--json"])
    assert a.command == "rt" and a.duration == 2.0 and a.pacing == "step" and callable(a.func)
    b = p.parse_args(["bench", "--levels", "full", "V2", "--runs", "3", "--plot", "x.png"])
    assert b.levels == ["full", "V2"] and b.runs == 3 and callable(b.func)
    with pytest.raises(SystemExit):
        p.parse_args(["rt", "--duration", "-1"])


def test_rt_json(tmp_path, capsys, virtual_time):
    rig = tmp_path / "one.toml"
    rig.write_text(ONE)
    code = main(["rt", "--rig", str(rig), "--duration", "0.2", "--json", "--no-realtime", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    d = json.loads(out)
    for key in ("frames", "overruns", "skipped", "cpu_utilisation", "scheduler"):
        assert key in d
    for key in ("tet_step_us", "tet_frame_us", "lateness_us"):
        assert set(d[key]) >= {"mean", "p50", "p99", "max"}
    assert d["frames"] == 100 and d["skipped"] == d["overruns"] == d["not_run"] == 0
    assert d["actuators"] == 1 and d["servos"] == 1 and d["sleep_method"] == "virtual clock"
    assert d["elapsed_s"] == pytest.approx(0.198, abs=1e-5)
    assert isinstance(d["frames"], int) and isinstance(d["scheduler"], str)


def test_rt_text_and_status_line(tmp_path, capsys, virtual_time):
    rig = tmp_path / "one.toml"
    rig.write_text(ONE)
    assert main(["rt", "--rig", str(rig), "--duration", "0.6", "--no-realtime"]) == 0
    cap = capsys.readouterr()
    assert "frames" in cap.out and "TET per step" in cap.out and "scheduler" in cap.out
    # a status line every 0.5 s of executed frames (250 of the 300)
    assert cap.err.count("[rt one]") == 1 and "overruns 0" in cap.err
    assert "frames 300 of 300 executed" in cap.out


def test_rt_errors_exit_2(tmp_path, capsys):
    assert main(["rt", "--rig", "nowhere_rig"]) == 2
    assert "unknown rig" in capsys.readouterr().err
    rig = tmp_path / "one.toml"
    rig.write_text(ONE)
    assert main(["rt", "--rig", str(rig), "--pacing", "step", "--duration", "0.1"]) == 2
    assert "step pacing runs one model" in capsys.readouterr().err


def test_bench_quick_json(capsys):
    assert main(["bench", "--quick", "--levels", "V2", "full", "--runs", "1", "--json", "--no-realtime"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["level"] for r in d["levels"]] == ["V2", "full"]
    r = d["levels"][1]
    for key in ("tet_mean_us", "tet_p99_us", "tet_max_us", "cycles_per_step", "states", "paper_tet_us"):
        assert key in r
    assert r["paper_tet_us"] == 1.675 and r["states"] >= 23
    assert d["ablations"] == [] and d["interpreted_ratio"] is None
    assert d["capacity_actuators_per_core"] is None


def test_bench_unknown_level_exit_2(capsys):
    assert main(["bench", "--quick", "--levels", "V99", "--runs", "1"]) == 2
    assert "unknown fidelity level" in capsys.readouterr().err
