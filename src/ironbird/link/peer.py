"""The peer side of the link: a :class:`Peer` for Python users, and the virtual flight peer
(``ironbird peer --manoeuvre NAME``) that flies a scripted manoeuvre against ``ironbird serve``.

``Peer`` owns a bound UDP socket and two preallocated frames: ``inputs`` (the values it sends,
float64, by ICD index or name) and ``outputs`` (the newest valid output frame received).  ``send()``
stamps the header with the sequence number and the time (CLOCK_REALTIME, as VILLASnode does);
``poll()`` drains the socket, checks every datagram like the server does, keeps the newest and
measures the round trip: the server echoes the sequence number and timestamp of the last input
frame it applied (``link.echo_sequence``, ``link.echo_ts_sec``, ``link.echo_ts_nsec``), and the
first output frame carrying a new echo gives RTT = arrival time (kernel receive timestamp,
``SO_TIMESTAMPNS``) - the send time of that input frame.

The virtual flight (:func:`fly`) runs on its own 500 Hz grid of absolute deadlines and, by
default, phase-locks it to the server's frames: it sends each input frame ``lead_us`` before the
server's next frame starts (estimated from the arrival of the server's output frames), so the
round trip is about lead + server frame time instead of a random 0..2 ms wait.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from ironbird.core import layout as L
from ironbird.errors import InputError
from ironbird.link import codec as C
from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.link.aero import Q_REF_PA, HingeMoments, dynamic_pressure
from ironbird.link.manoeuvres import GROUPS, FaultEvent, Manoeuvre, group_of
from ironbird.link.server import DEFAULT_BIND, DEFAULT_PEER, format_address, open_socket, peer_address
from ironbird.rt.stats import Histogram

RING = 4096
_TS = struct.Struct("@qq")


class Peer:
    """One end of the link.

    >>> peer = Peer(icd, server=("127.0.0.1", 12000), bind=("127.0.0.1", 12001))   # doctest: +SKIP
    >>> peer["aileron_inboard.position_cmd"] = 0.002
    >>> peer.send(); peer.poll(); peer.output("aileron_inboard.rod_position")
    """

    def __init__(
        self,
        icd: I.Icd,
        server=DEFAULT_BIND,
        bind=DEFAULT_PEER,
        source_index: int = 0,
        sock: socket.socket | None = None,
        clock=None,
        vectorize: int = 1,
    ):
        self.icd = icd
        # the time stamps (CLOCK_REALTIME): ``clock.wall_ns()`` when a clock is given (a virtual
        # one in tests: send and arrival times on the server's clock, no kernel time stamps)
        self.clock = clock
        self._wall = time.time_ns if clock is None else clock.wall_ns
        self.sock = sock if sock is not None else open_socket(bind, option="--bind")
        self.sock.setblocking(False)
        self.bind = self.sock.getsockname()[:2]
        self.server = peer_address(self.sock, server, "--server")
        self._kernel_ts = False
        if hasattr(socket, "SO_TIMESTAMPNS") and clock is None:
            try:
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_TIMESTAMPNS, 1)
                self._kernel_ts = True
            except OSError:
                pass
        self._anc = socket.CMSG_SPACE(_TS.size) if self._kernel_ts else 0
        # the ICD's format; ``vectorize`` input samples per datagram (the server takes the newest)
        try:
            self.tx = FM.Codec(icd.link.format, icd.input_types, vectorize, source_index)
        except ValueError as exc:
            if sock is None:
                self.sock.close()
            raise InputError("--vectorize", "vectorize", str(exc), value=vectorize) from None
        self.inputs = np.zeros(len(icd.inputs))
        self.rx = FM.Codec(icd.link.format, icd.output_types)
        self.outputs = np.zeros(len(icd.outputs))
        self._in_index = {s.name: s.index for s in icd.inputs}
        self._out_index = {s.name: s.index for s in icd.outputs}
        self.seq = 0
        self._sent_ns = np.zeros(RING, dtype=np.int64)
        self._sent_seq = np.full(RING, -1, dtype=np.int64)
        self.i_echo = icd.find("outputs", I.LINK, "echo_sequence")
        self.last_echo = -1
        self.rtt = Histogram()
        self.last_rtt_ns = math.nan
        self.last_arrival_ns = 0  # CLOCK_REALTIME of the newest valid output frame
        self.rx_highest = -1
        self.counts = {
            "sent": 0,
            "received": 0,
            "lost": 0,
            "late": 0,
            "malformed": 0,
            "foreign": 0,
            "send_errors": 0,
        }
        self.server_seq = -1

    # -- values ----------------------------------------------------------------------------------------
    def __setitem__(self, name: str, value: float) -> None:
        self.inputs[self._index(self._in_index, name, "input")] = value

    def __getitem__(self, name: str) -> float:
        return float(self.inputs[self._index(self._in_index, name, "input")])

    def output(self, name: str) -> float:
        return float(self.outputs[self._index(self._out_index, name, "output")])

    @staticmethod
    def _index(table, name, what) -> int:
        try:
            return table[name]
        except KeyError:
            from ironbird.errors import close_match

            hint = close_match(name, table)
            raise KeyError(
                f"unknown {what} signal {name!r}" + (f"; did you mean {hint!r}?" if hint else "")
            ) from None

    def set_defaults(self, rig) -> None:
        """Every input at the value the server starts with: rod at its rig position, brake
        released, position mode, no fault; servos at their position, no load."""
        rod = {a.name: a.rod_position_m for a in rig.actuators}
        srv = {s.name: s.position_m for s in rig.servos}
        for s in self.icd.inputs:
            v = 0.0
            if s.actuator in rod:
                if s.signal == "position_cmd":
                    v = rod[s.actuator]
                else:
                    col = I.EMA_INPUTS[s.signal].column
                    v = L.INPUT_DEFAULTS.get(L.INPUT_NAMES[col], 0.0)
            elif s.actuator in srv and s.signal == "position_cmd":
                v = srv[s.actuator]
            self.inputs[s.index] = v

    # -- traffic -------------------------------------------------------------------------------------------
    def send(self) -> int:
        """Send ``inputs`` as the next input frame; returns its sequence number."""
        seq = self.seq
        now = self._wall()
        dgram = self.tx.queue(seq, now // 1_000_000_000, now % 1_000_000_000, self.inputs)
        slot = seq % RING
        self._sent_ns[slot] = now
        self._sent_seq[slot] = seq
        self.seq = (seq + 1) & 0xFFFFFFFF
        if dgram is None:  # queued: sent with the next ones (vectorize > 1)
            return seq
        try:
            self.sock.sendto(dgram, self.server)
            self.counts["sent"] += self.tx.vectorize
        except OSError:
            self.counts["send_errors"] += 1
        return seq

    def poll(self) -> int:
        """Drain the socket; returns how many new valid output frames arrived (the newest is in
        ``outputs``)."""
        new = 0
        buf = self.rx.view
        c = self.counts
        while True:
            try:
                if self._kernel_ts:
                    nbytes, anc, _flags, addr = self.sock.recvmsg_into([buf], self._anc)
                else:
                    nbytes, addr = self.sock.recvfrom_into(buf)
                    anc = ()
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            arrival = 0
            for level, kind, data in anc:
                if level == socket.SOL_SOCKET and kind == getattr(socket, "SCM_TIMESTAMPNS", -1):
                    sec, nsec = _TS.unpack_from(data)
                    arrival = sec * 1_000_000_000 + nsec
            if not arrival:
                arrival = self._wall()
            if addr[1] != self.server[1] or addr[0] != self.server[0]:
                c["foreign"] += 1
                continue
            r, m = self.rx.decode(nbytes)
            if r != C.OK:
                c["malformed"] += 1
                continue
            for j in range(m):
                new += self._sample(j, arrival)
        return new

    def _sample(self, j: int, arrival: int) -> int:
        """Sample j of the datagram just decoded: 1 when it is newer than every one before."""
        c = self.counts
        s = int(self.rx.meta[j, C.M_SEQ])
        if self.rx_highest >= 0:
            d = (s - self.rx_highest) & 0xFFFFFFFF
            if d == 0 or d >= 2**31:
                c["late"] += 1
                return 0
            c["lost"] += d - 1
        self.rx_highest = s
        self.server_seq = s
        c["received"] += 1
        np.copyto(self.outputs, self.rx.vals[j])
        self.last_arrival_ns = arrival
        if self.i_echo is not None:
            echo = int(self.outputs[self.i_echo]) & 0xFFFFFFFF
            if echo != self.last_echo and self._sent_seq[echo % RING] == echo and self.server_seq >= 0:
                rtt = arrival - int(self._sent_ns[echo % RING])
                self.last_rtt_ns = rtt
                self.rtt.add(float(rtt))
                self.last_echo = echo
        return 1

    def wait_first(self, timeout_s: float = 60.0, alive=None) -> bool:
        """Wait until the server's first output frame arrives (it sends every frame)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if alive is not None and not alive():
                return False
            r, _, _ = select.select([self.sock], [], [], 0.05)
            if r and self.poll():
                return True
        return False

    def stats(self) -> dict:
        d = dict(self.counts)
        d["rtt_us"] = self.rtt.summary(1e-3)
        d["kernel_timestamps"] = self._kernel_ts
        return d

    def close(self) -> None:
        self.sock.close()


# ---- the virtual flight ------------------------------------------------------------------------------------
class FlightPlayer:
    """Manoeuvre + aerodynamics + fault events -> the peer's input values, every frame."""

    def __init__(self, manoeuvre: Manoeuvre, rig, icd: I.Icd, extra_faults=()):
        self.m = manoeuvre
        self.rig = rig
        self.icd = icd
        acts = list(rig.actuators)
        srvs = list(rig.servos)
        gidx = {g: i for i, g in enumerate(GROUPS)}

        def find(direction, name, sig):
            return icd.find(direction, name, sig)

        # EMAs with a position command in the ICD
        e = [(a, find("inputs", a.name, "position_cmd")) for a in acts]
        e = [(a, i) for a, i in e if i is not None]
        self.e_names = [a.name for a, _ in e]
        self.e_pos = np.array([i for _, i in e], dtype=np.int64)
        self.e_x0 = np.array([a.rod_position_m for a, _ in e])
        self.e_amp = np.array([a.command_amplitude_m for a, _ in e])
        self.e_group = np.array([gidx[group_of(a.name)] for a, _ in e], dtype=np.int64)
        n_units = max(1, len(acts) + len(srvs))
        self.e_phase = np.array([2 * math.pi * acts.index(a) / n_units for a, _ in e])
        self.e_other = self.e_group == gidx["other"]
        # hinge moments: need the moment input and, for the deflection, the surface angle output
        h = [
            (a.name, find("inputs", a.name, "hinge_moment"), find("outputs", a.name, "surface_angle"))
            for a in acts
        ]
        h = [x for x in h if x[1] is not None]
        self.h_in = np.array([x[1] for x in h], dtype=np.int64)
        self.h_out = np.array([x[2] if x[2] is not None else -1 for x in h], dtype=np.int64)
        self.h_aero = HingeMoments([x[0] for x in h])
        self.h_beta0 = np.zeros(len(h))
        # servos
        s = [(sv, find("inputs", sv.name, "position_cmd")) for sv in srvs]
        s = [(sv, i) for sv, i in s if i is not None]
        self.s_pos = np.array([i for _, i in s], dtype=np.int64)
        self.s_x0 = np.array([sv.position_m for sv, _ in s])
        self.s_amp = np.array([sv.command_amplitude_m for sv, _ in s])
        self.s_group = np.array([gidx[group_of(sv.name)] for sv, _ in s], dtype=np.int64)
        self.s_phase = np.array([2 * math.pi * (len(acts) + srvs.index(sv)) / n_units for sv, _ in s])
        self.s_other = self.s_group == gidx["other"]
        ld = [(sv, find("inputs", sv.name, "load"), find("outputs", sv.name, "position")) for sv in srvs]
        ld = [x for x in ld if x[1] is not None]
        self.l_in = np.array([x[1] for x in ld], dtype=np.int64)
        self.l_out = np.array([x[2] if x[2] is not None else -1 for x in ld], dtype=np.int64)
        self.l_fmax = np.array([x[0].load_amplitude_n for x in ld])
        self.l_x0 = np.array([x[0].position_m for x in ld])
        self.l_amp = np.array([max(x[0].command_amplitude_m, 1e-9) for x in ld])
        # faults
        self.faults = self._resolve_faults(list(manoeuvre.faults) + list(extra_faults))
        self._next_fault = 0
        self.flight = manoeuvre.flight(0.0)

    def _resolve_faults(self, events):
        out = []
        first = self.rig.actuators[0].name if self.rig.actuators else None
        names = {a.name for a in self.rig.actuators} | {s.name for s in self.rig.servos}
        for ev in sorted(events, key=lambda e: e.time_s):
            act = ev.actuator
            if act not in names:
                if ev in self.m.faults and first is not None:
                    act = first  # a manoeuvre's default target missing: first EMA
                else:
                    from ironbird.errors import close_match

                    raise InputError(
                        "--fault",
                        "actuator",
                        "no such actuator in the rig",
                        value=act,
                        allowed=", ".join(sorted(names)),
                        suggestion=close_match(act, names),
                    )
            idx = self.icd.find("inputs", act, ev.signal)
            if idx is None:
                from ironbird.errors import close_match

                sigs = [s.signal for s in self.icd.inputs if s.actuator == act]
                raise InputError(
                    "--fault",
                    "signal",
                    f"{act}.{ev.signal} is not an input of the ICD",
                    value=ev.signal,
                    allowed=", ".join(sigs),
                    suggestion=close_match(ev.signal, sigs),
                )
            out.append((ev.time_s, idx, float(ev.value), FaultEvent(ev.time_s, act, ev.signal, ev.value)))
        return out

    def start(self, outputs: np.ndarray) -> None:
        """Reference deflections from the first output frame (units at rest at x0)."""
        ok = self.h_out >= 0
        self.h_beta0[ok] = outputs[self.h_out[ok]]

    def fill(self, t: float, inputs: np.ndarray, outputs: np.ndarray) -> None:
        m = self.m
        fl = m.flight(t)
        self.flight = fl
        u = np.asarray(m.group_commands(t, fl))
        ue = u[self.e_group]
        if self.e_other.any():
            ue = ue.copy()
            ue[self.e_other] = [m.other(t, p) for p in self.e_phase[self.e_other]]
        inputs[self.e_pos] = self.e_x0 + self.e_amp * ue
        q = dynamic_pressure(fl.rho_kg_m3, fl.airspeed_m_s)
        if self.h_in.size:
            ok = self.h_out >= 0
            delta = np.where(ok, outputs[np.maximum(self.h_out, 0)] - self.h_beta0, 0.0)
            inputs[self.h_in] = self.h_aero(q, delta, fl.alpha_rad)
        us = u[self.s_group]
        if self.s_other.any():
            us = us.copy()
            us[self.s_other] = [m.other(t, p) for p in self.s_phase[self.s_other]]
        inputs[self.s_pos] = self.s_x0 + self.s_amp * us
        if self.l_in.size:
            ok = self.l_out >= 0
            defl = np.where(ok, (outputs[np.maximum(self.l_out, 0)] - self.l_x0) / self.l_amp, 0.0)
            inputs[self.l_in] = self.l_fmax * (q / Q_REF_PA) * np.clip(defl, -1.5, 1.5)
        while self._next_fault < len(self.faults) and self.faults[self._next_fault][0] <= t:
            _, idx, value, _ = self.faults[self._next_fault]
            inputs[idx] = value
            self._next_fault += 1


@dataclass
class FlightResult:
    results: object  # ironbird.results.Results (None when not recorded)
    peer: dict
    server_view: dict  # the server's counters from its last output frame
    frames: int
    elapsed_s: float
    faults: list = field(default_factory=list)
    manoeuvre: str = ""
    send_late_us: dict = field(default_factory=dict)

    def to_json_dict(self) -> dict:
        return {
            "manoeuvre": self.manoeuvre,
            "frames": self.frames,
            "elapsed_s": self.elapsed_s,
            "peer": self.peer,
            "server_view": self.server_view,
            "send_late_us": self.send_late_us,
            "faults": [
                {"time_s": f.time_s, "actuator": f.actuator, "signal": f.signal, "value": f.value}
                for f in self.faults
            ],
        }

    def format(self) -> str:
        p = self.peer
        r = p["rtt_us"]
        sv = self.server_view
        lines = [
            f"flight {self.manoeuvre}: {self.frames} frames in {self.elapsed_s:.2f} s",
            f"  sent {p['sent']} input frames; received {p['received']} output frames (lost "
            f"{p['lost']}, late {p['late']}, malformed {p['malformed']}, foreign {p['foreign']})",
            f"  round trip us: p50 {r['p50']:.1f}  p99 {r['p99']:.1f}  max {r['max']:.1f}  "
            f"({r['count']} echoes)",
        ]
        if sv:
            lines.append("  server (last output frame): " + ", ".join(f"{k} {v}" for k, v in sv.items()))
        for f in self.faults:
            lines.append(f"  fault at {f.time_s:g} s: {f.actuator}.{f.signal} = {f.value:g}")
        return "\n".join(lines)


def fly(
    peer: Peer,
    player: FlightPlayer,
    duration_s: float,
    record: bool = True,
    align: bool = True,
    lead_us: float = 500.0,
    status=None,
    status_interval_s: float = 0.25,
    realtime: bool = False,
    first_timeout_s: float = 60.0,
    alive=None,
    status_extra=None,
    stop_after_s: float | None = None,
) -> FlightResult:
    """Fly ``player``'s manoeuvre for ``duration_s`` against the server; record what comes back."""
    from ironbird.rt.sched import RealtimeSettings
    from ironbird.rt.timebase import set_timer_slack_ns

    icd = peer.icd
    rate = icd.frame_rate_hz
    period_ns = int(round(1e9 / rate))
    n = max(1, int(round(duration_s * rate)))
    n_in, n_out = len(icd.inputs), len(icd.outputs)
    extra = ("peer.rtt_us", "peer.send_late_us", "peer.output_frames")
    rec = np.full((n, n_in + n_out + len(extra)), np.nan) if record else None
    late = np.zeros(n)
    peer.set_defaults(player.rig)
    if not peer.wait_first(first_timeout_s, alive):
        raise InputError(
            "peer",
            "server",
            f"no output frame from {format_address(peer.server)} "
            f"within {first_timeout_s:g} s (is `ironbird serve` running with "
            f"--peer {format_address(peer.bind)}?)",
        )
    player.start(peer.outputs)
    off = time.time_ns() - time.monotonic_ns()  # realtime - monotonic, for the phase lock
    lead_ns = int(lead_us * 1000)
    mono = time.monotonic_ns
    import os

    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    settings = RealtimeSettings(
        realtime, priority=40, cpu=cpus[0] if len(cpus) > 1 else -1, lock_memory=False
    )
    status_every = max(1, int(round(status_interval_s * rate)))
    sock = peer.sock
    phase = 0
    t_start = mono()
    k = -1
    with settings:
        set_timer_slack_ns(1)
        t0 = mono() + period_ns
        try:
            for k in range(n):
                t = k * period_ns / 1e9
                player.fill(t, peer.inputs, peer.outputs)
                target = t0 + k * period_ns + phase
                while True:
                    rem = target - mono()
                    if rem <= 0:
                        break
                    r, _, _ = select.select([sock], [], [], rem * 1e-9)
                    if r:
                        peer.poll()
                late[k] = (mono() - target) * 1e-3
                peer.send()
                peer.poll()
                if align and peer.last_arrival_ns:
                    arrival = peer.last_arrival_ns - off
                    want = arrival + period_ns - lead_ns
                    nxt = t0 + (k + 1) * period_ns + phase
                    e = (nxt - want) % period_ns
                    if e > period_ns // 2:
                        e -= period_ns
                    phase -= int(0.2 * max(-period_ns / 4, min(period_ns / 4, e)))
                if rec is not None:
                    row = rec[k]
                    row[:n_in] = peer.inputs
                    row[n_in : n_in + n_out] = peer.outputs
                    row[n_in + n_out] = peer.last_rtt_ns * 1e-3
                    row[n_in + n_out + 1] = late[k]
                    row[n_in + n_out + 2] = peer.counts["received"]
                    peer.last_rtt_ns = math.nan
                if status is not None and k % status_every == 0:
                    _status(status, peer, player, t, duration_s, status_extra)
                if stop_after_s is not None and t >= stop_after_s:
                    break
        except KeyboardInterrupt:
            pass
    frames = k + 1
    elapsed = (mono() - t_start) * 1e-9
    if status is not None:
        _status(status, peer, player, frames / rate, duration_s, status_extra)
        status.write("\n")
        status.flush()
    # a last look for the outputs of the final frames
    end = time.monotonic() + 3 * period_ns * 1e-9
    while time.monotonic() < end:
        peer.poll()
        time.sleep(period_ns * 1e-9 / 2)
    server_view = {}
    for sig in ("received", "lost", "late", "malformed", "foreign", "overruns", "state"):
        i = icd.find("outputs", I.LINK, sig)
        if i is not None:
            server_view[sig] = int(peer.outputs[i])
    from ironbird.rt.stats import summarize

    res = None
    if rec is not None:
        res = _results(icd, rec[:frames], extra, rate, player, peer, server_view)
    return FlightResult(
        res,
        peer.stats(),
        server_view,
        frames,
        elapsed,
        [f[3] for f in player.faults if f[0] <= frames / rate],
        player.m.name,
        summarize(late[:frames]),
    )


def _status(stream, peer, player, t, duration, extra) -> None:
    c = peer.counts
    r = peer.rtt
    p50 = r.quantile(0.5) * 1e-6 if r.count else math.nan
    fl = player.flight
    text = (
        f"\r[peer {player.m.name}] {t:6.2f}/{duration:.2f} s  sent {c['sent']}  rx {c['received']}"
        f"  lost {c['lost']}  rtt p50 {p50:5.2f} ms  V {fl.airspeed_m_s:5.1f} m/s"
    )
    if extra is not None:
        text += "  " + extra(peer)
    stream.write(text + " ")
    stream.flush()


def _results(icd, rec, extra, rate, player, peer, server_view):
    from ironbird.results import Results

    n = rec.shape[0]
    names = [s.name for s in icd.inputs] + [s.name for s in icd.outputs] + list(extra)
    units = [s.unit for s in icd.inputs] + [s.unit for s in icd.outputs] + ["us", "us", "1"]
    signals = {name: rec[:, j] for j, name in enumerate(names)}
    meta = {
        "kind": "ironbird.link flight record",
        "rig": icd.rig,
        "manoeuvre": player.m.name,
        "description": player.m.description,
        "frame_rate_hz": rate,
        "inputs": [s.name for s in icd.inputs],
        "outputs": [s.name for s in icd.outputs],
        # the actuator of each signal: one Simulink structure with time per actuator in a .mat file
        "signal_groups": {s.name: s.actuator for s in (*icd.inputs, *icd.outputs)},
        "faults": [
            {"time_s": f[0], "actuator": f[3].actuator, "signal": f[3].signal, "value": f[2]}
            for f in player.faults
        ],
        "peer": peer.stats(),
        "server_view": server_view,
        "note": "row k: the inputs sent at t = k / frame_rate and the newest outputs received "
        "by then (held between frames)",
    }
    return Results(np.arange(n) / rate, signals, dict(zip(names, units)), meta)
