"""End to end on loopback.

* ``serve`` (the rig on the executive, the link's rx/tx) with 20 EMAs and the virtual flight
  peer in this process, 10 s of 500 Hz frames on a :class:`VirtualClock`: the peer sends each
  input frame at the start of the server's frame and the server takes it before it steps (the test
  waits for the datagram, not for a time), so every count is exact, whatever the machine's load.
* ``ironbird serve`` in a subprocess and the demo, on the real clock (``realtime``): only what no
  load can change (accounting identities, nothing malformed, the files).  How many frames a real
  run may lose, its round trip and how closely the rods follow are goals of ``ironbird bench``
  (``link.demo.realtime_check``), not assertions here.
"""

import json
import select
import subprocess
import sys

import numpy as np
import pytest

from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.link.demo import free_udp_port, start_server, stop_server, subprocess_env
from ironbird.link.manoeuvres import get_manoeuvre
from ironbird.link.peer import FlightPlayer, Peer, fly
from ironbird.link.server import open_socket, serve
from ironbird.rt.rig import load_rig
from ironbird.rt.timebase import VirtualClock

RATE = 500.0


def _twenty(tmp_path, fmt=FM.BINARY):
    rig_path = tmp_path / "twenty.toml"
    lines = ['[rig]\nname = "twenty"\nframe_rate_hz = 500.0\n']
    for i in range(20):
        lines.append(
            f'[[actuator]]\nname = "ema_{i:02d}"\nlevel = "full"\nrod_position_m = 0.0\n'
            f"command_amplitude_m = 0.004\n"
        )
    rig_path.write_text("\n".join(lines))
    rig = load_rig(rig_path)
    return rig_path, rig, I.generate_icd(rig, link=I.LinkSettings(format=fmt))


def _wait_readable(sock):
    # an event, not a time bound: the timeout only keeps a broken run from hanging
    r, _, _ = select.select([sock], [], [], 30.0)
    assert r, "no datagram within 30 s"


@pytest.mark.slow
@pytest.mark.parametrize("fmt", FM.FORMATS)
def test_ten_seconds_twenty_actuators_on_virtual_time_every_frame_accounted_for(tmp_path, fmt):
    _, rig, icd = _twenty(tmp_path, fmt)
    n = 5000
    clock = VirtualClock(read_ns=1_000)
    peer = Peer(icd, server=("127.0.0.1", free_udp_port()), sock=open_socket(("127.0.0.1", 0)), clock=clock)
    player = FlightPlayer(get_manoeuvre("sweep"), rig, icd)
    peer.set_defaults(rig)
    i_cmd = icd.find("inputs", "ema_07", "position_cmd")
    i_rod = icd.find("outputs", "ema_07", "rod_position")
    i_state = icd.find("outputs", I.LINK, "state")
    cmd, rod, state = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)

    def peer_frame(k, server):
        # the outputs of frame k - 1 are in; then this frame's inputs, taken by this frame's rx
        if k > 0:
            _wait_readable(peer.sock)
            assert peer.poll() == 1
            rod[k - 1], state[k - 1] = peer.outputs[i_rod], peer.outputs[i_state]
            if k == 1:
                player.start(peer.outputs)
            player.fill((k - 1) / RATE, peer.inputs, peer.outputs)
        cmd[k] = peer.inputs[i_cmd]
        peer.send()
        _wait_readable(server.sock)

    try:
        rep = serve(
            rig,
            icd,
            bind=peer.server,
            peer=peer.bind,
            duration_s=n / RATE,
            realtime=False,
            frame_hook=peer_frame,
            clock=clock,
        )
        rtt = peer.rtt.summary(1e-3)  # the echoes read at frames 1 .. n - 1
        _wait_readable(peer.sock)  # the output frame of the last frame
        assert peer.poll() == 1
        rod[n - 1], state[n - 1] = peer.outputs[i_rod], peer.outputs[i_state]
    finally:
        peer.close()
    link, ex = rep.link, rep.executive
    assert ex.frames == ex.frames_total == n and ex.overruns == ex.skipped == 0
    # every input frame received and applied in its own frame; nothing lost, late or dropped
    assert peer.counts["sent"] == n
    assert link["received"] == link["applied"] == n and link["superseded"] == 0
    assert link["lost"] == link["late"] == link["malformed"] == link["foreign"] == 0
    assert (link["first_sequence"], link["last_sequence"]) == (0, n - 1)
    assert link["sent"] == n and link["overruns_at_send"] == 0 and link["safe_entries"] == 0
    # every output frame came back; the echo gives the round trip: sent at the release of frame
    # k, answered at its end, read at the release of frame k + 1: exactly one frame period
    p = peer.stats()
    assert p["received"] == n and p["lost"] == p["late"] == p["malformed"] == p["foreign"] == 0
    assert rtt["count"] == n - 1 and p["rtt_us"]["count"] == n
    assert rtt["min"] == rtt["max"] == pytest.approx(1e6 / RATE)
    # input age: stamped by the peer at the release, read one clock reading later by rx
    assert link["input_age_us"]["max"] == pytest.approx(1.0)
    assert np.all(state == I.STATE_OK)
    # the physics: the chirp command moved the rod, and it followed (within a 30 ms lag)
    assert np.ptp(cmd) > 0.004
    assert np.max(np.abs(rod[-2500:] - cmd[-2500:])) < 0.002


@pytest.mark.slow
@pytest.mark.realtime
def test_served_subprocess_on_the_real_clock_accounts_for_every_frame(tmp_path):
    rig_path, rig, icd = _twenty(tmp_path)
    icd_path = I.write_icd(icd, tmp_path / "twenty_icd.toml")
    sock = open_socket(("127.0.0.1", 0))
    server_port = free_udp_port()
    proc = start_server(rig_path, icd_path, server_port, sock.getsockname()[1])
    peer = Peer(icd, server=("127.0.0.1", server_port), sock=sock)
    player = FlightPlayer(get_manoeuvre("sweep"), rig, icd)
    try:
        flight = fly(peer, player, 4.0, record=True, realtime=False, alive=lambda: proc.poll() is None)
    finally:
        peer.close()
        server = stop_server(proc)
    link, ex = server["link"], server["executive"]
    assert flight.peer["sent"] == flight.frames == 2000
    # every input frame between the first and the last the server took is received, late or lost
    assert link["first_sequence"] == 0
    assert link["received"] + link["late"] + link["lost"] == link["last_sequence"] + 1 <= 2000
    assert link["malformed"] == 0 and link["foreign"] == 0 and link["resyncs"] == 0
    assert link["applied"] + link["superseded"] == link["received"]
    assert flight.peer["received"] >= 1 and flight.peer["malformed"] == 0
    assert ex["actuators"] == 20 and ex["frames"] >= 1
    # an output flagged late at send time is a frame the executive counts as an overrun
    assert link["overruns_at_send"] <= ex["overruns"]
    assert np.ptp(flight.results["ema_07.position_cmd"]) > 0.004


@pytest.mark.slow
@pytest.mark.realtime
def test_demo_json_and_report(tmp_path):
    out = tmp_path / "report"
    cmd = [
        sys.executable,
        "-m",
        "ironbird",
        "demo",
        "--duration",
        "3",
        "--report",
        str(out),
        "--json",
        "--quiet",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=subprocess_env())
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(summary) == {
        "format",
        "vectorize",
        "ironbird_version",
        "frames_sent",
        "frames_received",
        "lost",
        "malformed",
        "overruns",
        "rtt_us",
        "tet_frame_us",
    }
    assert set(summary["rtt_us"]) == {"p50", "p99", "max"}
    assert set(summary["tet_frame_us"]) == {"mean", "p99", "max"}
    assert summary["frames_sent"] == 1500 and (summary["format"], summary["vectorize"]) == (
        "villas.binary",
        1,
    )
    assert 0 < summary["frames_received"] and summary["frames_received"] + summary["lost"] <= 1500
    assert summary["malformed"] == 0
    for name in (
        "report.md",
        "surfaces.png",
        "currents.png",
        "power.png",
        "timing.png",
        "flight.parquet",
        "server.json",
        "icd.toml",
    ):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    assert "![DC power](power.png)" in md and "round trip" in md
    from ironbird.io import read_parquet

    rec = read_parquet(out / "flight.parquet")
    assert rec.unit("aileron_inboard.dc_power") == "W" and len(rec) == 1500
