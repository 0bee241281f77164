"""Ctrl-C (SIGINT) and SIGTERM stop every long command cleanly: exit 130 / 143, no traceback, one
line on stderr saying what was kept.  Deterministic: the signal is sent after the command's first
progress line, never after a sleep."""

import signal
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

LONG = """
[scenario]
name = "long_sine"
duration_s = 3600.0
[inputs.mode]
kind = "constant"
value = "position"
[inputs.position_cmd_m]
kind = "sine"
amplitude = 0.004
frequency_hz = 0.5
"""


def _interrupt(argv, marker, sig, cwd):
    """Start ``ironbird argv``, wait for a stderr line holding ``marker``, send ``sig``; returns
    (exit code, the stderr lines after the marker, stdout)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ironbird", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if marker in line:
            break
    else:
        proc.wait(timeout=60)
        pytest.fail(f"no {marker!r} line before the command ended ({proc.returncode}): {''.join(seen)}")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return proc.returncode, err.splitlines(), out


@pytest.mark.parametrize(
    ("sig", "code", "name"), [(signal.SIGINT, 130, "Ctrl-C"), (signal.SIGTERM, 143, "SIGTERM")]
)
def test_simulate_keeps_the_record_so_far(tmp_path, sig, code, name):
    from ironbird.io import read_parquet

    (tmp_path / "long.toml").write_text(LONG)
    out = tmp_path / "long.parquet"
    argv = [
        "simulate",
        "long.toml",
        "--record-rate",
        "100",
        "--signals",
        "rod_position_m,i_q_a",
        "--out",
        str(out),
    ]
    rc, err, stdout = _interrupt(argv, "s simulated (", sig, tmp_path)
    assert rc == code, err
    assert not any("Traceback" in ln for ln in err) and stdout == ""
    (line,) = [ln for ln in err if "interrupted" in ln]
    assert line.startswith(f"ironbird simulate: interrupted ({name}): kept {out}: the first ")
    assert "of 3600 s" in line and "complete: false" in line
    rec = read_parquet(out)
    assert 0 < len(rec) < 360000 and rec.names == ("rod_position_m", "i_q_a")
    assert rec.metadata["complete"] is False and rec.metadata["record_rate_hz"] == 100.0
    kept_s = float(line.split("the first ")[1].split(" of")[0])
    assert rec.time_s[-1] == pytest.approx(kept_s - 0.01, abs=1e-9)  # every chunk run is in the file


@pytest.mark.parametrize(
    ("argv", "marker"),
    [
        (["validate", "--scenario", "flight_profile"], "[validate]"),
        (["bench", "--quick", "--runs", "50"], "[bench]"),
    ],
)
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_long_commands_stop_with_one_line(tmp_path, argv, marker, sig, code):
    rc, err, _stdout = _interrupt(argv, marker, sig, tmp_path)
    assert rc == code, err
    assert not any("Traceback" in ln for ln in err), err
    assert [ln for ln in err if "interrupted" in ln] == [
        f"ironbird {argv[0]}: interrupted ({'Ctrl-C' if code == 130 else 'SIGTERM'}): "
        "stopped before anything was written"
    ]
    assert list(tmp_path.iterdir()) == []
