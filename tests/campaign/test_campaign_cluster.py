"""A real Dask cluster on loopback, as on a multi-host cluster: ``dask scheduler`` and ``dask
worker`` in their own processes (not LocalCluster), the campaign submitted through ``--scheduler``.

* a worker killed (SIGKILL) mid-campaign: the campaign finishes on the other one, every planned run
  is in the dataset exactly once and the dataset is byte-identical to a local run of the spec;
* workers that cannot run the campaign are refused at the start, each named: one that runs
  another ironbird version, one that cannot see the output folder (a worker in its own mount
  namespace with an empty tmpfs over the folder; root only)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from campaign_helpers import dataset_digest, manifest, tiny_text, write_spec

from ironbird.campaign import load_spec, run_campaign

distributed = pytest.importorskip("dask.distributed")

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes started by the test (own sessions, so that
    each is killed by its own process group and nothing else)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs: dict[str, subprocess.Popen] = {}
        self.env = dict(os.environ, PYTHONUNBUFFERED="1", DASK_DISTRIBUTED__WORKER__DAEMON="False")
        self._start(
            "scheduler",
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(self.port)]
            + ["--no-dashboard"],
        )
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                break
            except OSError:
                assert self.procs["scheduler"].poll() is None, self._log("scheduler")
                assert time.monotonic() < deadline, "the scheduler did not start in 60 s"
                time.sleep(0.1)

    def _start(self, name: str, cmd: list[str], prefix: list[str] | None = None) -> None:
        log = open(self.folder / f"{name}.log", "wb")
        self.procs[name] = subprocess.Popen(
            (prefix or []) + cmd,
            cwd=self.folder,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def _log(self, name: str) -> str:
        return (self.folder / f"{name}.log").read_text(errors="replace")[-3000:]

    def worker(self, name: str, *extra: str, prefix: list[str] | None = None) -> None:
        cmd = [sys.executable, "-m", "dask", "worker", self.address, "--name", name, "--nthreads", "1"]
        cmd += ["--no-nanny", "--no-dashboard", "--local-directory", str(self.folder / name), *extra]
        self._start(name, cmd, prefix)

    def wait_for(self, names: set[str], timeout: float = 120) -> None:
        with distributed.Client(self.address, timeout="30s") as client:
            deadline = time.monotonic() + timeout
            while True:
                have = {w.get("name") for w in client.scheduler_info()["workers"].values()}
                if names <= have:
                    return
                for n in names:
                    assert self.procs[n].poll() is None, self._log(n)
                assert time.monotonic() < deadline, f"workers {names - have} did not join"
                time.sleep(0.2)

    def busy(self) -> dict[str, int]:
        """Tasks being processed by (assigned to) each worker, by name."""
        with distributed.Client(self.address, timeout="30s") as client:
            names = {a: w.get("name") for a, w in client.scheduler_info()["workers"].items()}
            return {names[a]: len(keys) for a, keys in client.processing().items() if a in names}

    def kill(self, name: str) -> None:
        p = self.procs.pop(name)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)

    def close(self) -> None:
        for name in list(self.procs):
            self.kill(name)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.close()


KILL_RUNS = 32


def test_a_worker_killed_mid_campaign_loses_and_duplicates_nothing(cluster, tmp_path):
    cluster.worker("w1")
    cluster.worker("w2")
    spec_path = write_spec(
        tmp_path, tiny_text(runs_per_case=str(KILL_RUNS // 8), batch_size="1"), "kill.toml"
    )
    out = tmp_path / "cluster"
    cluster.wait_for({"w1", "w2"})
    cmd = [sys.executable, "-m", "ironbird", "campaign", str(spec_path), "--scheduler", cluster.address]
    cmd += ["--out", str(out), "--json", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180
        while not list(out.glob("fault=*/run-*.parquet")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no run file within 180 s"
            time.sleep(0.005)
        busy = cluster.busy()
        victim = max(busy, key=busy.get)
        cluster.kill(victim)  # SIGKILL, with its tasks in flight
        at_kill = len(list(out.glob("fault=*/run-*.parquet")))
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert busy[victim] > 0 and at_kill < KILL_RUNS  # the kill came mid-campaign, mid-task
    assert proc.returncode == 0, stderr
    s = json.loads(stdout)
    assert s["executor"] == f"Dask scheduler {cluster.address} (2 workers)"
    assert (s["planned"], s["done"], s["failed"], s["pending"]) == (KILL_RUNS, KILL_RUNS, 0, 0)
    assert s["failures"] == []
    # every planned run exactly once, nothing half-written, the same bytes as a local run
    files = sorted(p.name for p in out.glob("fault=*/run-*.parquet"))
    assert files == [f"run-{i:06d}.parquet" for i in range(KILL_RUNS)]
    assert not list(out.rglob("*.tmp")) and manifest(out)["complete"]
    local = tmp_path / "local"
    assert (
        run_campaign(load_spec(spec_path, output_dir=local), workers=0, progress=False)["done"] == KILL_RUNS
    )
    assert dataset_digest(out) == dataset_digest(local)


def _campaign(spec: Path, out: Path, address: str) -> tuple[int, str]:
    from ironbird.cli import main

    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["campaign", str(spec), "--scheduler", address, "--out", str(out), "--quiet"])
    return code, err.getvalue()


def test_workers_of_another_version_or_blind_to_the_folder_are_refused_at_start(cluster, tmp_path):
    from ironbird import __version__

    spec = write_spec(tmp_path, tiny_text(("healthy",)))
    # a worker whose ironbird is another release (its version patched before it joins)
    preload = tmp_path / "other_version.py"
    preload.write_text("import ironbird._version as v\nv.__version__ = '0.0.0+other'\n")
    cluster.worker("good")
    cluster.worker("other", "--preload", str(preload))
    cluster.wait_for({"good", "other"})
    out = tmp_path / "refused"
    code, err = _campaign(spec, out, cluster.address)
    assert code == 2 and "Traceback" not in err
    assert "--scheduler: ADDR: 1 of 2 workers cannot run this campaign: worker tcp://" in err
    assert f"runs ironbird 0.0.0+other, this client {__version__}" in err
    assert "shared storage; docs/campaign.md" in err
    assert not (out / "campaign.json").exists()  # nothing half-made: the same command works later
    cluster.kill("other")
    # a worker that cannot see the output folder (its own mount namespace: an empty tmpfs on top)
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("a worker blind to the folder needs root (unshare --mount)")
    probe = subprocess.run(["unshare", "--mount", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"unshare --mount: {probe.stderr.decode().strip()}")
    script = f'mount -t tmpfs ironbird-test {tmp_path} && exec "$@"'
    cluster.worker(
        "blind", prefix=["unshare", "--mount", "--propagation", "private", "sh", "-c", script, "sh"]
    )
    cluster.wait_for({"good", "blind"})
    code, err = _campaign(spec, out, cluster.address)
    assert code == 2 and "Traceback" not in err
    assert "1 of 2 workers cannot run this campaign: worker tcp://" in err
    assert f"cannot see the output folder {out} (no campaign.json there)" in err
    assert not (out / "campaign.json").exists()
    cluster.kill("blind")
    # the good worker alone runs it
    code, err = _campaign(spec, out, cluster.address)
    assert code == 0, err
    assert len(list(out.glob("fault=healthy/run-*.parquet"))) == 1
