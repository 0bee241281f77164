"""``ironbird demo``: the half-wing rig served in a subprocess, the virtual flight peer in this
process, on loopback, in real time; then a report folder.

The server is ``python -m ironbird serve`` (its own process: on a 2-core machine the
executive gets a core to itself, SCHED_FIFO and pinned when permitted); the peer waits for the
server's first output frame, flies the manoeuvre with a live status line on stderr, then stops the
server with SIGINT and reads its JSON statistics.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

from ironbird.errors import InputError

DEFAULT_REPORT_DIR = "ironbird_demo"


def free_udp_port(host: str = "127.0.0.1") -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    port = s.getsockname()[1]
    s.close()
    return port


def server_command(rig: str, icd_path, bind: str, peer: str, realtime: bool = True, extra=()) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "ironbird",
        "serve",
        "--rig",
        str(rig),
        "--icd",
        str(icd_path),
        "--bind",
        bind,
        "--peer",
        peer,
        "--json",
        "--quiet",
    ]
    if not realtime:
        cmd.append("--no-realtime")
    return cmd + list(extra)


def subprocess_env() -> dict:
    """This process's environment with the ironbird package importable (source checkouts too)."""
    from ironbird import _version  # a module of the package (not the namespace, a layer above)

    src = str(Path(_version.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def start_server(
    rig, icd_path, server_port: int, peer_port: int, realtime: bool = True, extra=(), env=None
) -> subprocess.Popen:
    cmd = server_command(rig, icd_path, f"127.0.0.1:{server_port}", f"127.0.0.1:{peer_port}", realtime, extra)
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**subprocess_env(), **(env or {})},
    )


def stop_server(proc: subprocess.Popen, timeout_s: float = 30.0) -> dict:
    """SIGINT, wait, parse the JSON statistics it prints."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    lines = [ln for ln in (out or "").splitlines() if ln.strip().startswith("{")]
    if not lines:
        raise RuntimeError(f"the server printed no statistics (exit {proc.returncode}):\n{err}")
    return json.loads(lines[-1])


def run_demo(
    duration_s: float = 20.0,
    report_dir=DEFAULT_REPORT_DIR,
    status=None,
    manoeuvre: str = "demo",
    realtime: bool = True,
    rig: str = "half_wing",
    fmt: str | None = None,
    vectorize: int | None = None,
    console: tuple | None = None,
) -> dict:
    from ironbird.link.icd import generate_icd, with_link, write_icd
    from ironbird.link.manoeuvres import get_manoeuvre
    from ironbird.link.peer import FlightPlayer, Peer, fly
    from ironbird.link.server import open_socket
    from ironbird.rt.rig import load_rig

    man = get_manoeuvre(manoeuvre)
    # the operator console beside the server: (server options, environment, URL), from link.cli
    console_extra, console_env, console_url = console if console is not None else ((), {}, None)
    rig_obj = load_rig(rig)
    icd = with_link(generate_icd(rig_obj), format=fmt, vectorize=vectorize)
    out_dir = Path(report_dir) if report_dir else None
    tmp = None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        icd_path = out_dir / "icd.toml"
    else:
        tmp = tempfile.TemporaryDirectory(prefix="ironbird-demo-")
        icd_path = Path(tmp.name) / "icd.toml"
    write_icd(icd, icd_path)
    sock = open_socket(("127.0.0.1", 0), option="peer")
    peer_port = sock.getsockname()[1]
    server_port = free_udp_port()
    peer = Peer(icd, server=("127.0.0.1", server_port), sock=sock)
    player = FlightPlayer(man, rig_obj, icd)
    if status is not None:
        status.write(
            f"[demo] starting the server: rig {rig_obj.name} ({len(rig_obj.actuators)} EMAs, "
            f"{len(rig_obj.servos)} servos), {icd.summary()}, 127.0.0.1:{server_port} <-> "
            f"127.0.0.1:{peer_port}\n"
        )
        status.flush()
    proc = start_server(rig, icd_path, server_port, peer_port, realtime, console_extra, console_env)
    if console_url is not None:
        print(f"demo: operator console: {console_url}", file=status or sys.stderr, flush=True)
    extra = _status_extra(icd, player)
    try:
        try:
            flight = fly(
                peer,
                player,
                duration_s,
                record=out_dir is not None,
                status=status,
                realtime=realtime,
                alive=lambda: proc.poll() is None,
                status_extra=extra,
                first_timeout_s=180.0,  # the server compiles its kernels first on a cold cache
            )
        except InputError:
            if proc.poll() is not None:
                err = proc.stderr.read() if proc.stderr else ""
                raise RuntimeError(f"the server exited (code {proc.returncode}):\n{err}") from None
            raise
    finally:
        peer.close()
        server = stop_server(proc)
        if tmp is not None:
            tmp.cleanup()
    link = server["link"]
    ex = server["executive"]
    rtt = flight.peer["rtt_us"]
    summary = {
        "format": icd.link.format,
        "vectorize": int(icd.link.vectorize),
        "frames_sent": int(flight.peer["sent"]),
        "frames_received": int(link["received"]),
        "lost": int(link["lost"]),
        "malformed": int(link["malformed"]),
        "overruns": int(ex["overruns"]),
        "rtt_us": {k: rtt.get(k) for k in ("p50", "p99", "max")},
        "tet_frame_us": {k: ex["tet_frame_us"].get(k) for k in ("mean", "p99", "max")},
    }
    report_path = None
    if out_dir is not None:
        from ironbird.io import write_results
        from ironbird.link.report import write_report

        write_results(flight.results, out_dir / "flight.parquet")
        (out_dir / "server.json").write_text(json.dumps(server, indent=1))
        report_path = write_report(out_dir, flight, server, rig_obj, icd, summary)
    text = _format(summary, flight, server, report_path)
    return {"summary": summary, "flight": flight, "server": server, "report": report_path, "text": text}


def _status_extra(icd, player):
    from ironbird.link import icd as I

    i_bus = icd.find("outputs", I.BUS, "dc_power")
    fault = player.faults[0] if player.faults else None
    i_fault = icd.find("outputs", fault[3].actuator, "i_q") if fault else None

    def extra(peer):
        parts = []
        if i_bus is not None:
            parts.append(f"bus {peer.outputs[i_bus] / 1e3:5.2f} kW")
        if fault is not None and i_fault is not None:
            ev = fault[3]
            on = "ON " if player._next_fault > 0 else f"at {ev.time_s:g} s"
            parts.append(f"{ev.actuator} i_q {peer.outputs[i_fault]:6.2f} A ({ev.signal} {on})")
        return "  ".join(parts)

    return extra


def _format(summary, flight, server, report_path) -> str:
    link = server["link"]
    ex = server["executive"]
    r = summary["rtt_us"]
    t = summary["tet_frame_us"]
    lines = [
        f"demo: {flight.manoeuvre} flown for {flight.elapsed_s:.1f} s against rig "
        f"{ex['rig']} ({ex['actuators']} EMAs + {ex['servos']} servos) over UDP loopback, "
        f"{summary['format']}"
        + (f", {summary['vectorize']} samples per output datagram" if summary["vectorize"] > 1 else ""),
        f"  input frames: sent {summary['frames_sent']}, received {summary['frames_received']}, lost "
        f"{summary['lost']}, late {link['late']}, malformed {summary['malformed']}, "
        f"foreign {link['foreign']}",
        f"  output frames: sent {link['sent']}, received by the peer {flight.peer['received']}",
        f"  round trip us: p50 {r['p50']:.0f}  p99 {r['p99']:.0f}  max {r['max']:.0f}",
        f"  executive: {ex['frames']} frames, overruns {summary['overruns']}, TET per frame us mean "
        f"{t['mean']:.0f}  p99 {t['p99']:.0f}  max {t['max']:.0f}; {ex['scheduler']}",
    ]
    for f in flight.faults:
        lines.append(f"  fault at {f.time_s:g} s: {f.actuator}.{f.signal} = {f.value:g}")
    if report_path is not None:
        lines.append(f"  wrote {report_path}")
    return "\n".join(lines)


def realtime_check(duration_s: float = 4.0, n_actuators: int = 20, realtime: bool = True) -> list[dict]:
    """Wall-clock goals of the link on loopback (``ironbird bench``; the tests run the link on a
    virtual clock or assert only load-independent identities): ``ironbird serve`` with
    ``n_actuators`` full-level EMAs in a subprocess, the sweep flown for ``duration_s`` by the
    peer in this process.  Goals: >= 99 % of the input frames received, >= 90 % of the server's
    output frames back at the peer, round trip p50 < 20 ms, and the rods follow their commands
    within 2 mm over the second half (a 3 Hz chirp of 2.4 mm amplitude, ~30 ms of lag)."""
    import numpy as np

    from ironbird.link.icd import generate_icd, write_icd
    from ironbird.link.manoeuvres import get_manoeuvre
    from ironbird.link.peer import FlightPlayer, Peer, fly
    from ironbird.link.server import open_socket
    from ironbird.rt.rig import load_rig

    with tempfile.TemporaryDirectory(prefix="ironbird-link-check-") as tmp:
        rig_path = Path(tmp) / "check.toml"
        lines = ['[rig]\nname = "link_check"\nframe_rate_hz = 500.0\n']
        for i in range(n_actuators):
            lines.append(
                f'[[actuator]]\nname = "ema_{i:02d}"\nlevel = "full"\n'
                f"rod_position_m = 0.0\ncommand_amplitude_m = 0.004\n"
            )
        rig_path.write_text("\n".join(lines))
        rig = load_rig(rig_path)
        icd = generate_icd(rig)
        icd_path = write_icd(icd, Path(tmp) / "icd.toml")
        sock = open_socket(("127.0.0.1", 0), option="peer")
        server_port = free_udp_port()
        proc = start_server(rig_path, icd_path, server_port, sock.getsockname()[1], realtime)
        peer = Peer(icd, server=("127.0.0.1", server_port), sock=sock)
        player = FlightPlayer(get_manoeuvre("sweep"), rig, icd)
        try:
            flight = fly(
                peer, player, duration_s, record=True, realtime=realtime, alive=lambda: proc.poll() is None
            )
        finally:
            peer.close()
            server = stop_server(proc)
    link, ex = server["link"], server["executive"]
    sent = max(flight.peer["sent"], 1)
    half = flight.frames // 2
    res = flight.results
    err = max(
        float(np.nanmax(np.abs(res[f"{a.name}.rod_position"][half:] - res[f"{a.name}.position_cmd"][half:])))
        for a in rig.actuators
    )
    rtt = flight.peer["rtt_us"].get("p50", float("nan"))
    back = flight.peer["received"] / max(ex["frames"], 1)
    return [
        {
            "goal": f"link: share of the input frames received ({n_actuators} EMAs, loopback)",
            "value": link["received"] / sent,
            "met": link["received"] >= 0.99 * sent,
        },
        {
            "goal": "link: share of the server's output frames back at the peer",
            "value": back,
            "met": back >= 0.9,
        },
        {"goal": "link: round trip p50 < 20 ms [us]", "value": rtt, "met": 0 < rtt < 20_000},
        {
            "goal": "link: rods follow the sweep within 2 mm over the second half [m]",
            "value": err,
            "met": err < 0.002,
        },
    ]
