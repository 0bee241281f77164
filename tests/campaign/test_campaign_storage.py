"""The errors an unattended campaign meets on its output folder: a full disk and a read-only file
system.  Each gives one clear message naming the folder (no traceback), exit code 3, and leaves a
dataset that ``--resume`` completes into the uninterrupted one.

The file systems are real: a small tmpfs (full disk: filled up to a few run files' worth) and a
tmpfs remounted read-only (``chmod`` does not stop root).  Mounting needs root (CI runs as root);
elsewhere these tests are skipped."""

from __future__ import annotations

import contextlib
import errno
import io
import os
import pickle
import shutil
import subprocess
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from campaign_helpers import TINY, dataset_digest, manifest, write_spec

from ironbird.campaign.dataset import StorageError, atomic_write_bytes

PAGE = 4096


def _pages(n: int) -> int:
    return -(-n // PAGE)


@pytest.fixture
def tmpfs(tmp_path):
    """A fresh 1 MiB tmpfs at tmp_path/mnt (root only), unmounted afterwards; yields (mount
    point, remount function)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a test file system needs root")
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m,mode=0755", "ironbird-test", str(mnt)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")

    def remount(opts: str) -> None:
        subprocess.run(["mount", "-o", f"remount,{opts}", str(mnt)], check=True)

    try:
        yield mnt, remount
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _campaign(spec: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    """``ironbird campaign`` in this process: (exit code, stdout, stderr)."""
    from ironbird.cli import main

    o, e = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        code = main(["campaign", str(spec), "--workers", "0", "--out", str(out), "--quiet", *extra])
    return code, o.getvalue(), e.getvalue()


def test_storage_error_names_the_folder_and_survives_pickling(tmp_path):
    """A worker's error reaches the campaign process intact (local pool and Dask pickle it)."""
    e = StorageError.from_os_error(tmp_path, OSError(errno.ENOSPC, "No space left on device"), "write x")
    back = pickle.loads(pickle.dumps(e))
    assert (back.folder, back.errno, str(back)) == (str(tmp_path), errno.ENOSPC, str(e))
    assert str(e) == f"{tmp_path}: cannot write x: no space left on the file system (full disk) (ENOSPC)"
    # a file that cannot be written: the error names the dataset folder and the file
    blocker = tmp_path / "fault=EMDMD"
    blocker.write_text("a file where a folder should be")
    with pytest.raises(StorageError) as info:
        atomic_write_bytes(blocker / "run-000001.parquet", b"data")
    assert info.value.folder == str(tmp_path) and "fault=EMDMD/run-000001.parquet" in str(info.value)


def test_full_disk_stops_with_a_clear_message_and_resume_completes(tiny_reference, tmpfs, tmp_path):
    _spec, ref, _s = tiny_reference
    mnt, _remount = tmpfs
    spec = write_spec(tmp_path, TINY.read_text())
    out = mnt / "dataset"
    # leave room for campaign.json, two copies of the manifest (it is replaced atomically) and
    # about three run files: the fourth run finds the disk full
    runs = sorted(ref.glob("fault=*/run-*.parquet"))
    room = (
        _pages((ref / "campaign.json").stat().st_size)
        + 2 * _pages((ref / "manifest.json").stat().st_size + 1024)
        + sum(_pages(p.stat().st_size) for p in runs[:3])
        + 1
    ) * PAGE
    st = os.statvfs(mnt)
    filler = mnt / "filler"
    filler.write_bytes(b"\0" * (st.f_bavail * st.f_frsize - room))
    code, stdout, stderr = _campaign(spec, out)
    assert code == 3, (stdout, stderr)
    assert "Traceback" not in stderr
    (line,) = [ln for ln in stderr.splitlines() if "error" in ln]
    assert f"{out}: cannot write " in line and "no space left on the file system (full disk) (ENOSPC)" in line
    assert "the campaign stopped: the dataset keeps the" in line and "is resumable" in line
    assert "free space on its file system" in line and "--resume" in line
    # nothing torn: every run file present is complete, no temporary file is left
    assert not list(out.rglob("*.tmp"))
    kept = sorted(out.glob("fault=*/run-*.parquet"))
    assert 0 < len(kept) < 8, kept
    for p in kept:
        assert pq.read_metadata(p).num_rows == 300
    # space again: --resume runs only what is missing and gives the uninterrupted dataset
    filler.unlink()
    code, stdout, stderr = _campaign(spec, out, "--resume")
    assert code == 0, stderr
    assert f"({len(kept)} already in the dataset)" in stdout
    assert dataset_digest(out) == dataset_digest(ref) and manifest(out)["complete"]


def test_read_only_folder_is_refused_at_start_and_the_dataset_stays_resumable(
    tiny_reference, tmpfs, tmp_path
):
    _spec, ref, _s = tiny_reference
    mnt, remount = tmpfs
    spec = write_spec(tmp_path, TINY.read_text())
    # a partly finished dataset on the file system, which then turns read-only
    part = mnt / "partial"
    shutil.copytree(ref, part)
    for p in sorted(part.glob("fault=*/run-*.parquet"))[:3]:
        p.unlink()
    before = dataset_digest(part)
    remount("ro")
    # a new campaign cannot create its folder
    code, _o, stderr = _campaign(spec, mnt / "new")
    assert code == 3 and "Traceback" not in stderr
    assert f"{mnt / 'new'}: cannot create the output folder: the file system is read-only (EROFS)" in stderr
    assert "make it writable (or choose another --out), then run  ironbird campaign" in stderr
    # resuming the partial dataset: refused at the start, nothing changed
    code, _o, stderr = _campaign(spec, part, "--resume")
    assert code == 3 and "Traceback" not in stderr
    assert f"{part}: cannot write into the output folder: the file system is read-only (EROFS)" in stderr
    assert "then continue with  ironbird campaign" in stderr and "--resume" in stderr
    assert dataset_digest(part) == before
    # writable again: the resume completes it
    remount("rw")
    code, stdout, stderr = _campaign(spec, part, "--resume")
    assert code == 0, stderr
    assert "(5 already in the dataset)" in stdout
    assert dataset_digest(part) == dataset_digest(ref)
