"""Campaigns end to end: dataset layout, labels of the injected faults, determinism, failed runs,
the command line and its JSON summary, resume after a kill, a Dask cluster."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from campaign_helpers import REPO, TINY, dataset_digest, manifest, tiny_text, write_spec

from ironbird.campaign import load, load_spec, run_campaign
from ironbird.campaign.spec import FAULT_TYPES
from ironbird.errors import InputError

FRAME = 1 / 500.0


def _frame_t(t):
    return np.floor(t * 500.0 + 1e-6) * FRAME


def test_tiny_campaign_layout_and_summary(tiny_reference):
    _spec, out, s = tiny_reference
    assert (s["planned"], s["done"], s["failed"], s["pending"]) == (8, 8, 0, 0)
    assert s["bytes"] > 0 and s["sim_seconds_per_wall_second"] > 0
    assert s["simulated_s"] == pytest.approx(8 * 0.3)
    assert sorted(p.name for p in out.glob("fault=*")) == sorted(f"fault={t}" for t in FAULT_TYPES)
    for t in FAULT_TYPES:
        files = list((out / f"fault={t}").iterdir())
        assert len(files) == 1 and files[0].suffix == ".parquet"
    assert not list(out.rglob("*.tmp")) and not (out / "failed").exists()
    m = manifest(out)
    assert m["complete"] and m["planned"] == 8 and [r["status"] for r in m["runs"]] == ["done"] * 8
    assert m["bytes"] == s["bytes"]
    # each run file is a standalone table with units and the run's metadata
    f = out / "fault=EMDMD" / "run-000001.parquet"
    schema = pq.read_schema(f)
    assert schema.field("i_q_a").metadata[b"unit"] == b"A"
    meta = json.loads(schema.metadata[b"ironbird.campaign.run"])
    assert meta["run_id"] == "000001" and meta["seed"] == [7, 1] and meta["level"] == "full"
    assert meta["fault"]["type"] == "EMDMD" and meta["fault"]["onset_s"] == 0.1
    assert "thermal.ambient_temperature_k" in meta["params"]
    assert meta["status_counts"]["steps"] == 3600 and meta["energy_balance"] < 0.01


def test_labels_match_the_injected_faults(tiny_reference):
    _spec, out, _s = tiny_reference
    records, runs = load(out)
    assert list(records.columns[:3]) == ["run_id", "fault", "t_s"]
    assert list(records.columns[-3:]) == ["label_fault", "label_fault_active", "label_severity"]
    assert len(records) == 8 * 300 and (runs.status == "done").all()
    by = dict(iter(records.groupby("fault", observed=True)))  # (pandas 3: no dict(GroupBy))
    info = runs.set_index("fault")
    for fault, g in by.items():
        t, active, sev = g.t_s.to_numpy(), g.label_fault_active.to_numpy(), g.label_severity.to_numpy()
        assert (g.label_fault[~active] == "healthy").all() and (g.label_fault[active] == fault).all()
        assert (sev[~active] == 0).all()
        if fault == "healthy":
            assert not active.any()
            continue
        onset = info.loc[fault, "onset_s"]
        np.testing.assert_array_equal(active, _frame_t(t) >= onset - 1e-12)
        assert active.sum() > 100
        if fault == "EMDMD":  # 0.3 at 0.1 s, growing 0.5/s
            np.testing.assert_allclose(
                sev[active], 0.3 + 0.5 * (_frame_t(t[active]) - 0.1), atol=1e-12, rtol=0
            )
        elif fault in ("MTEL", "EMSE"):  # step faults, MTEL's severity sampled
            np.testing.assert_array_equal(sev[active], info.loc[fault, "severity"])
        elif fault == "MBDO":
            assert (sev[active] == 1.0).all() and info.loc[fault, "switch"] == 1
        elif fault == "EMTTS":  # the recorded shorted fraction, growing from its onset
            np.testing.assert_array_equal(sev[active], g.tts_fraction.to_numpy()[active])
            assert np.abs(g.tts_fraction.to_numpy()[~active]).max() == 0.0
            assert sev[-1] > 0.02 and np.all(np.diff(sev[active][20:]) >= 0)
        else:  # MTBCKL, REBCKL: the wear of the gap
            np.testing.assert_array_equal(sev[active], g.backlash_m.to_numpy()[active])
            assert sev[-1] > 1e-7
    # other faults' label signals stay healthy
    assert np.abs(by["healthy"].tts_fraction).max() == 0 and np.abs(by["EMDMD"].backlash_m).max() == 0
    assert records.attrs["units"]["i_q_a"] == "A"
    assert info.loc["MTBCKL", "label_severity_unit"] == "m"


def test_loader_filters_and_pyarrow_backend(tiny_reference):
    _spec, out, _s = tiny_reference
    records, runs = load(out, faults=["MBDO", "healthy"], columns=["i_a_a"], backend="pyarrow")
    assert records.column_names == [
        "run_id",
        "fault",
        "t_s",
        "i_a_a",
        "label_fault",
        "label_fault_active",
        "label_severity",
    ]
    assert set(records.column("fault").to_pylist()) == {"MBDO", "healthy"}
    assert runs.num_rows == 2
    import pyarrow.dataset as ds  # the folder is also a hive-partitioned dataset

    d = ds.dataset(out, format="parquet", partitioning="hive", exclude_invalid_files=True)
    assert d.count_rows() == 8 * 300 and "fault" in d.schema.names


def test_same_seed_same_dataset_other_seed_other_samples(tiny_reference, tmp_path):
    _spec, out, _s = tiny_reference
    again = run_campaign(load_spec(TINY, output_dir=tmp_path / "again"), workers=0, progress=False)
    assert again["done"] == 8
    assert dataset_digest(tmp_path / "again") == dataset_digest(out)
    spec8 = load_spec(write_spec(tmp_path, tiny_text(seed="8")), output_dir=tmp_path / "seed8")
    run_campaign(spec8, workers=0, progress=False)
    d7, d8 = dataset_digest(out), dataset_digest(tmp_path / "seed8")
    assert d7.keys() == d8.keys() and all(d7[k] != d8[k] for k in d7)


def test_a_failing_run_is_recorded_with_its_reason(tmp_path):
    text = tiny_text(("healthy", "EMDMD"), runs_per_case="3")
    text = text.replace(
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 273.15, high = 313.15 }',
        '"motor.resistance_ohm" = { kind = "normal", mean = 0.0004, std = 0.0004 }',
    )
    spec = load_spec(write_spec(tmp_path, text), output_dir=tmp_path / "out")
    s = run_campaign(spec, workers=0, progress=False)
    assert s["planned"] == 6 and s["done"] + s["failed"] == 6 and 0 < s["failed"] < 6
    out = tmp_path / "out"
    recs = sorted((out / "failed").glob("run-*.json"))
    assert len(recs) == s["failed"]
    for p in recs:
        rec = json.loads(p.read_text())
        assert "motor.resistance_ohm: out of range" in rec["reason"]
        assert "allowed: [0.0001, 100.0] ohm" in rec["reason"] and not rec["retryable"]
        assert rec["run"]["params"]["motor.resistance_ohm"] < 1e-4
        assert not list(out.glob(f"fault=*/{p.stem}.parquet"))
    _records, runs = load(out)
    failed = runs[runs.status == "failed"]
    assert len(failed) == s["failed"] and failed.reason.str.contains("motor.resistance_ohm").all()
    assert (runs[runs.status == "done"]["param.motor.resistance_ohm"] >= 1e-4).all()
    assert {f["run_id"] for f in s["failures"]} == set(failed.run_id)
    # a resume does not run recorded failures again: the dataset is complete
    again = run_campaign(spec, workers=0, progress=False, resume=True)
    assert again["executed"] == 0 and again["failed"] == s["failed"]


def test_cli_json_summary_and_output_folder_rules(tmp_path, capsys):
    from ironbird.cli import main

    spec = write_spec(tmp_path, tiny_text(("healthy", "MBDO")))
    out = tmp_path / "cli"
    assert main(["campaign", str(spec), "--workers", "0", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert {"planned", "done", "failed", "sim_seconds_per_wall_second", "bytes"} <= s.keys()
    assert (s["planned"], s["done"], s["failed"]) == (2, 2, 0)
    assert isinstance(s["sim_seconds_per_wall_second"], float) and s["sim_seconds_per_wall_second"] > 0
    assert isinstance(s["bytes"], int) and s["bytes"] == manifest(out)["bytes"]
    # where the time went: every phase ran, the kernel's throughput is that of its seconds
    ts = s["time_split"]
    assert set(ts["worker_s"]) == set(ts["worker_cpu_s"]) == {"startup", "maps", "kernel", "writing"}
    assert all(ts["worker_s"][k] > 0 for k in ("maps", "kernel", "writing")) and ts["workers"] == 1
    assert ts["kernel_sim_s_per_s"] == pytest.approx(s["simulated_s"] / ts["worker_s"]["kernel"])
    assert ts["kernel_share"] == pytest.approx(s["sim_seconds_per_wall_second"] / ts["kernel_sim_s_per_s"])
    assert sum(ts["worker_s"].values()) <= ts["wall_s"] and ts["campaign_process_s"]["writing"] > 0
    # the same folder again: refused without --resume; with it, nothing left to do
    assert main(["campaign", str(spec), "--workers", "0", "--out", str(out)]) == 2
    assert "already holds a campaign dataset; resume it with --resume" in capsys.readouterr().err
    assert main(["campaign", str(spec), "--workers", "0", "--out", str(out), "--resume", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["executed"] == 0
    # a changed spec is refused on resume, naming what changed
    changed = write_spec(tmp_path, tiny_text(("healthy", "MBDO"), switch="3"), "changed.toml")
    assert main(["campaign", str(changed), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "differs from the spec the dataset" in err and "faults.MBDO.switch" in err


def test_resume_removes_leftovers_and_reruns_only_what_is_missing(tiny_reference, tmp_path):
    _spec, ref, _s = tiny_reference
    out = tmp_path / "partial"
    shutil.copytree(ref, out)
    (out / "fault=EMSE" / "run-000003.parquet").unlink()
    corrupt = out / "fault=MTEL" / "run-000002.parquet"
    corrupt.write_bytes(corrupt.read_bytes()[:1000])  # a torn file (not by us)
    stray = out / "fault=MBDO" / ".run-000005.parquet.999.deadbeef.tmp"
    stray.write_bytes(b"partial")
    (out / "fault=REBCKL" / "run-000007.parquet").unlink()
    (out / "failed").mkdir()
    (out / "failed" / "run-000007.json").write_text(
        json.dumps({"run_id": "000007", "reason": "worker: BrokenProcessPool", "retryable": True})
    )
    s = run_campaign(load_spec(TINY, output_dir=out), workers=0, progress=False, resume=True)
    assert s["executed"] == 3 and s["skipped"] == 5 and s["done"] == 8 and s["failed"] == 0
    assert {
        "fault=MBDO/.run-000005.parquet.999.deadbeef.tmp",
        "fault=MTEL/run-000002.parquet",
        "failed/run-000007.json",
    } <= set(s["removed"])
    assert dataset_digest(out) == dataset_digest(ref)
    assert not stray.exists() and manifest(out)["complete"]
    assert len(manifest(out)["sessions"]) == 2


KILL_RUNS = 32


def _kill_spec(folder: Path) -> Path:
    return write_spec(folder, tiny_text(runs_per_case=str(KILL_RUNS // 8), batch_size="2"), "kill.toml")


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_gives_the_uninterrupted_dataset(tmp_path):
    spec_path = _kill_spec(tmp_path)
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "ironbird",
        "campaign",
        str(spec_path),
        "--workers",
        "2",
        "--out",
        str(out),
        "--quiet",
    ]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list(out.glob("fault=*/run-*.parquet")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no run file within 120 s"
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(1.0)  # the workers die with the campaign: nothing changes now
    before = sorted(p.name for p in out.rglob("*"))
    time.sleep(0.5)
    assert sorted(p.name for p in out.rglob("*")) == before
    finished = len(list(out.glob("fault=*/run-*.parquet")))
    assert 0 < finished < KILL_RUNS, finished
    done = subprocess.run(
        cmd + ["--resume", "--json"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    assert (s["planned"], s["done"], s["failed"]) == (KILL_RUNS, KILL_RUNS, 0)
    assert s["skipped"] == finished and s["executed"] == KILL_RUNS - finished
    # the uninterrupted campaign, in this process, gives the same files
    ref = run_campaign(load_spec(spec_path, output_dir=tmp_path / "uninterrupted"), workers=0, progress=False)
    assert ref["done"] == KILL_RUNS
    assert dataset_digest(out) == dataset_digest(tmp_path / "uninterrupted")
    assert not list(out.rglob("*.tmp"))
    assert len(list(out.glob("fault=*/run-*.parquet"))) == KILL_RUNS


@pytest.mark.slow
def test_dask_scheduler_gives_the_local_dataset(tiny_reference, tmp_path, capsys):
    distributed = pytest.importorskip("dask.distributed")
    from ironbird.cli import main

    spec_path, ref, _s = tiny_reference
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        code = main(
            [
                "campaign",
                str(spec_path),
                "--scheduler",
                cluster.scheduler_address,
                "--out",
                str(out),
                "--json",
                "--quiet",
            ]
        )
        s = json.loads(capsys.readouterr().out)
    assert code == 0 and (s["done"], s["failed"]) == (8, 0)
    assert s["executor"].startswith(f"Dask scheduler {cluster.scheduler_address}")
    assert dataset_digest(out) == dataset_digest(ref)


def test_bad_scheduler_and_workers_arguments(tmp_path):
    from ironbird.campaign.execute import make_executor

    with pytest.raises(InputError, match="not a scheduler address"):
        make_executor(None, "localhost:8786")
    with pytest.raises(InputError, match="applies to the local executor"):
        make_executor(2, "tcp://127.0.0.1:1")
    with pytest.raises(InputError, match="cannot connect to the Dask scheduler"):
        make_executor(None, "tcp://127.0.0.1:9")


def test_example_spec_is_valid_and_balanced():
    from ironbird.campaign import plan
    from ironbird.campaign.plan import count_by_fault

    spec = load_spec(REPO / "examples" / "campaigns" / "balanced.toml")
    runs = plan(spec)
    counts = count_by_fault(runs)
    assert set(counts) == set(FAULT_TYPES) and len(set(counts.values())) == 1
    assert all(r.invalid is None for r in runs)
    assert sum(r.duration_s for r in runs) <= 120


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_with_a_consistent_manifest(tmp_path):
    spec_path = _kill_spec(tmp_path)
    out = tmp_path / "interrupted"
    cmd = [
        sys.executable,
        "-m",
        "ironbird",
        "campaign",
        str(spec_path),
        "--workers",
        "2",
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(
        cmd,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not list(out.glob("fault=*/run-*.parquet")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no run file within 120 s"
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    # the summary on stdout, one line on stderr saying what was kept, no traceback
    assert "campaign" in stdout and "Traceback" not in stderr
    (line,) = [ln for ln in stderr.splitlines() if "interrupted" in ln]
    assert "continue with" in line and "--resume" in line and "the dataset keeps the" in line
    m = manifest(out)
    files = {p.stem[len("run-") :] for p in out.glob("fault=*/run-*.parquet")}
    assert {r["run_id"] for r in m["runs"] if r["status"] == "done"} == files
    assert 0 < m["done"] < KILL_RUNS and m["failed"] == 0 and not m["complete"]
    assert not list(out.rglob("*.tmp"))


def test_kernel_errors_fail_only_their_run_and_resume_retries_the_retryable(
    tiny_reference, tmp_path, monkeypatch
):
    """A batch whose kernel call raises is rerun run by run: only the culprit fails, and a kernel
    error (not the run's fault) is retryable.  A run whose state turns non-finite is not a
    failure: the kernel's guard resets the actuator, the run is recorded in full with the reset
    counted in its metadata."""
    import ironbird.sim.batch as B
    from ironbird.campaign import plan
    from ironbird.core import layout as L

    _spec, ref, _s = tiny_reference
    spec = load_spec(TINY, output_dir=tmp_path / "out")
    runs = plan(spec)
    amb = "thermal.ambient_temperature_k"
    explode = runs[2].params[amb]  # MTEL: the kernel raises
    corrupt = runs[5].params[amb]  # MBDO: a state made non-finite before the run
    real, real_prepared = B.simulate_batch, B.Prepared.__init__

    def fake(instances, *args, **kw):
        if any(i.params[amb] == explode for i in instances):
            raise RuntimeError("kernel exploded")
        return real(instances, *args, **kw)

    def prepared(self, inst):
        real_prepared(self, inst)
        if inst.params[amb] == corrupt:
            self.model.x[L.S_IQ] = np.nan

    monkeypatch.setattr(B, "simulate_batch", fake)
    monkeypatch.setattr(B.Prepared, "__init__", prepared)
    s = run_campaign(spec, workers=0, progress=False)
    assert (s["done"], s["failed"]) == (7, 1)
    (why,) = s["failures"]
    assert why["run_id"] == "000002" and why["retryable"]
    assert "RuntimeError: kernel exploded" in why["reason"]
    f = tmp_path / "out" / "fault=MBDO" / "run-000005.parquet"
    meta = json.loads(pq.read_schema(f).metadata[b"ironbird.campaign.run"])
    assert meta["status_counts"]["nonfinite_resets"] == 1 and meta["records"] == 300
    assert all(np.isfinite(c.to_numpy()).all() for c in pq.read_table(f, columns=["i_q_a", "i_a_a"]).columns)
    monkeypatch.setattr(B, "simulate_batch", real)
    monkeypatch.setattr(B.Prepared, "__init__", real_prepared)
    again = run_campaign(spec, workers=0, progress=False, resume=True)
    assert again["executed"] == 1 and (again["done"], again["failed"]) == (8, 0)
    d, r = dataset_digest(tmp_path / "out"), dataset_digest(ref)
    assert {k: v for k, v in d.items() if "000005" not in k} == {
        k: v for k, v in r.items() if "000005" not in k
    }
    assert d["fault=MBDO/run-000005.parquet"] != r["fault=MBDO/run-000005.parquet"]
