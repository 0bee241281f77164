"""The link server, frame by frame (no executive): fuzzing, peer timeout and recovery, faults,
in every wire format (villas.binary, protobuf, villas.human) and with several samples per datagram.

The server's per-frame work is ``rx`` (drain + apply), one frame of the models, ``tx``; the
executive calls the same two functions (``frame_hook`` and the wrapped runtime), here
``LinkServer.frame_once`` does it synchronously, on a virtual clock, and a frame that expects a
datagram waits for it (an event, not a time), so every count is deterministic whatever the load.
"""

import select
import socket

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.errors import InputError, InputErrors
from ironbird.link import codec as C
from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.link.server import SEQ_WINDOW, LinkServer
from ironbird.rt.rig import load_rig
from ironbird.rt.timebase import VirtualClock

FORMATS = pytest.mark.parametrize("fmt", FM.FORMATS)


class Wire:
    """One direction of the link as a test peer sees it: ``values`` of the next sample, encoded
    in the ICD's format (one or several samples per datagram); decoding keeps the newest sample."""

    def __init__(self, fmt, types):
        self.fmt = fmt
        self.types = list(types)
        self.codec = FM.Codec(fmt, types)
        self.values = np.zeros(len(types))
        self.view = self.codec.view

    def encode(self, seq, sec=0, nsec=0, values=None):
        v = self.values if values is None else values
        return self.codec.encode_bytes([(seq, sec, nsec, v)])

    def encode_many(self, seqs, sec=0, nsec=0):
        return self.codec.encode_bytes([(s, sec, nsec, self.values) for s in seqs])

    def decode(self, data_or_nbytes):
        r, m = self.codec.decode(data_or_nbytes)
        if r == C.OK:
            self.values[:] = self.codec.vals[m - 1]
        return r


RIG = """
[rig]
name = "{name}"
frame_rate_hz = 500.0
[[actuator]]
name = "left"
level = "{level}"
rod_position_m = 0.0
[[actuator]]
name = "right"
level = "{level}"
rod_position_m = 0.0
[[servo]]
name = "gear"
position_m = 0.0
"""


def make(tmp_path, level="full", name="pair", fmt=FM.BINARY, vectorize=1, **kw):
    p = tmp_path / f"{name}.toml"
    p.write_text(RIG.format(name=name, level=level))
    rig = load_rig(p)
    icd = I.generate_icd(rig, link=I.LinkSettings(format=fmt, vectorize=vectorize))
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.setblocking(False)
    srv = LinkServer(icd, rig.build(), ("127.0.0.1", 0), peer.getsockname(), clock=VirtualClock(), **kw)
    tx = Wire(fmt, icd.input_types)
    for s in icd.inputs:  # the server's initial inputs: brake released, at rest
        tx.values[s.index] = 1.0 if s.signal == "brake_release" else 0.0
    rx = Wire(fmt, icd.output_types)
    return rig, icd, srv, peer, tx, rx


def drain_outputs(peer, rx):
    """The newest output frame the server sent (decoded into rx.values); count of frames."""
    n = 0
    while True:
        try:
            nbytes = peer.recv_into(rx.view)
        except BlockingIOError:
            return n
        assert rx.decode(nbytes) == C.OK
        n += 1


def total_seen(srv):
    s = srv.stats()
    return s["datagrams"]


def run_until_seen(srv, k, expected):
    """Frame k (rx, the models, tx) once the server has taken every datagram sent so far: rx waits
    for the socket and is repeated within the frame while loopback has not delivered them all,
    so how many frames run never depends on how fast the datagrams arrive."""
    while True:
        if total_seen(srv) < expected:
            r, _, _ = select.select([srv.sock], [], [], 30.0)  # only against a hang
            assert r, "datagrams not delivered within 30 s"
        srv.rx(k)
        if total_seen(srv) >= expected:
            break
    assert total_seen(srv) == expected
    srv.runtime.frame(k * srv.period_s)
    srv.tx()
    return k + 1


def out(icd, rx, actuator, signal):
    return rx.values[icd.find("outputs", actuator, signal)]


class Oracle:
    """The sequence rules of docs/link.md, written independently (sets instead of a ring): lost =
    the numbers between the lowest and the highest received that were never received."""

    def __init__(self):
        self.highest = self.lowest = None
        self.seen = set()
        self.received = self.late = self.lost = self.duplicate = self.stale = 0

    def valid(self, s):
        if self.highest is None:
            self.highest = self.lowest = s
            self.seen = {s}
            self.received += 1
            return "new"
        if s > self.highest:
            self.lost += s - self.highest - 1
            self.highest = s
            self.seen.add(s)
            self.received += 1
            return "new"
        if self.highest - s >= SEQ_WINDOW:  # too old to tell: stale
            self.stale += 1
            return "stale"
        if s in self.seen:
            self.duplicate += 1
            return "dup"
        self.seen.add(s)
        self.late += 1
        if s < self.lowest:  # before the first received: never counted lost
            self.lost += self.lowest - s - 1
            self.lowest = s
        else:
            self.lost -= 1
        return "late"


def _corruptions(fmt, rng, tx, icd, n_in, valid_bytes):
    """A function giving (a malformed datagram of ``fmt``, its reason)."""
    fl = [s.index for s in icd.inputs if s.type == "float"]
    ints = [s.index for s in icd.inputs if s.type == "integer"]

    def other_count():
        k = int(rng.integers(1, 4))
        types = tx.types[:-k] if rng.random() < 0.5 else tx.types + ["float"] * k
        w = Wire(fmt, types)
        w.values[: min(len(types), n_in)] = tx.values[: min(len(types), n_in)]
        return w.encode(int(rng.integers(0, 2**32)), 1_700_000_000, 0), "count"

    def nonfinite():
        v = tx.values.copy()
        v[int(rng.choice(fl))] = float(rng.choice([np.nan, np.inf, -np.inf]))
        return tx.encode(int(rng.integers(0, 2**32)), 1_700_000_000, 0, values=v), "nonfinite"

    def timestamp():
        nsec = int(rng.integers(10**9, 2**32))
        return tx.encode(int(rng.integers(0, 2**32)), 1_700_000_000, nsec), "timestamp"

    def value():  # a fractional value in an integer slot (a float on the wire)
        types = list(tx.types)
        i = int(rng.choice(ints))
        types[i] = "float"
        w = Wire(fmt, types)
        w.values[:] = tx.values
        w.values[i] = 0.5
        return w.encode(int(rng.integers(0, 2**32)), 1_700_000_000, 0), "value"

    if fmt == FM.BINARY:
        n_ok = C.frame_bytes(n_in)

        def binary():
            b = bytearray(valid_bytes(int(rng.integers(0, 2**32))))
            kind = rng.integers(0, 6)
            if kind == 0:
                b[0] = int(rng.choice([0, 1, 3, 15])) << 4
                return bytes(b), "version"
            if kind == 1:
                b[0] |= int(rng.integers(1, 4)) << 2
                return bytes(b), "type"
            if kind == 2:
                b[0] |= int(rng.integers(1, 4))
                return bytes(b), "reserved"
            if kind == 3:
                return bytes(b[: int(rng.integers(16, n_ok))]), "size"
            if kind == 4:
                return bytes(b) + bytes(int(rng.integers(1, 16))), "size"
            return bytes(b[: int(rng.integers(0, 16))]), "size"

        makers = [binary, binary, other_count, nonfinite, timestamp]
    elif fmt == FM.PROTOBUF:

        def sample_type():
            b = bytearray(valid_bytes(int(rng.integers(0, 2**32))))
            i = 1
            while b[i] & 0x80:
                i += 1
            assert b[i + 1 : i + 3] == b"\x08\x01"  # Sample.type = DATA
            b[i + 2] = int(rng.choice([FM.PB_START, FM.PB_STOP]))
            return bytes(b), "type"

        def truncated():
            b = valid_bytes(int(rng.integers(0, 2**32)))
            return b[: int(rng.integers(1, len(b)))], "encoding"

        def empty():
            return b"", "size"

        makers = [sample_type, truncated, empty, other_count, nonfinite, timestamp, value]
    else:

        def header():
            b = bytearray(valid_bytes(int(rng.integers(0, 2**32))))
            i = int(rng.integers(0, 3))  # "-" or "+" after a digit would read as a time offset
            b[i] = ord(str(rng.choice(list("x(#" if i == 0 else "x("))))
            return bytes(b), ("size" if b[0] == ord("#") else "encoding")

        def non_ascii():
            b = bytearray(valid_bytes(int(rng.integers(0, 2**32))))
            b[int(rng.integers(0, len(b)))] = int(rng.integers(128, 256))
            return bytes(b), "encoding"

        def empty():
            return b"\n" * int(rng.integers(0, 3)), "size"

        makers = [header, non_ascii, empty, other_count, nonfinite, timestamp, value]
    return lambda: makers[int(rng.integers(0, len(makers)))]()


@FORMATS
def test_fuzz_ten_thousand_datagrams_survived_and_counted_exactly(tmp_path, fmt):
    _rig, icd, srv, peer, tx, rx = make(tmp_path, level="V8", name="fuzz", fmt=fmt, timeout_s=3600.0)
    f1 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    f1.bind(("127.0.0.2", 0))  # another loopback address
    f2 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    f2.bind(("127.0.0.1", 0))  # the peer's address, another port
    dest = srv.bind
    rng = np.random.default_rng(2024)
    oracle = Oracle()
    expect_reason = dict.fromkeys(C.REASONS[1:], 0)
    garbage = foreign = 0
    seq = 0
    withheld = []  # sequence numbers skipped, maybe sent late
    sent = 0
    vectorized = 0
    applied = 0
    k = 0

    def valid_bytes(s, values=None):
        if values is not None:
            tx.values[:] = values
        return tx.encode(s, 1_700_000_000, 0)

    corrupt = _corruptions(fmt, rng, tx, icd, srv.n_in, valid_bytes)

    while sent < 10_500:
        received_before = oracle.received
        batch = []  # (bytes, socket, kind)
        # 1-3 new frames in order, sometimes after a gap (withheld for later, or lost for good)
        for _ in range(int(rng.integers(1, 4))):
            if rng.random() < 0.15:
                gap = int(rng.integers(1, 4))
                withheld.extend(range(seq, seq + gap))
                seq += gap
            if rng.random() < 0.2:  # several new samples in one datagram (VILLASnode vectorize)
                seqs = list(range(seq, seq + int(rng.integers(2, 5))))
                batch.append((tx.encode_many(seqs, 1_700_000_000, 0), peer, "valid", seqs))
                seq += len(seqs)
                vectorized += 1
            else:
                batch.append((valid_bytes(seq), peer, "valid", [seq]))
                seq += 1
        # at most 3 duplicates / stale per round (the server resynchronises after 8 in a row)
        others = []
        for _ in range(int(rng.integers(0, 3))):
            if oracle.seen and rng.random() < 0.7:
                s = int(rng.choice(sorted(oracle.seen)[-200:]))
                others.append((valid_bytes(s), peer, "valid", [s]))
            elif seq > SEQ_WINDOW + 10:
                s = int(rng.integers(0, seq - SEQ_WINDOW - 8))
                others.append((valid_bytes(s), peer, "valid", [s]))
        if withheld and rng.random() < 0.3:  # a late one, inside the window
            s = withheld.pop(int(rng.integers(0, len(withheld))))
            if seq - s < SEQ_WINDOW - 10:
                others.append((valid_bytes(s), peer, "valid", [s]))
        for _ in range(int(rng.integers(5, 25))):
            r = rng.random()
            if r < 0.25:
                n = int(rng.integers(1, 3000))
                others.append((rng.bytes(n), peer, "garbage", None))
            elif r < 0.75:
                b, reason = corrupt()
                others.append((b, peer, reason, None))
            else:
                s = seq + int(rng.integers(-5, 5))
                others.append((valid_bytes(max(s, 0)), f1 if r < 0.87 else f2, "foreign", None))
        order = rng.permutation(len(others))
        items = batch[:1] + [others[i] for i in order] + batch[1:]
        for data, sock, kind, seqs in items:
            sock.sendto(data, dest)
            sent += 1
            if kind == "valid":
                for s in seqs:
                    oracle.valid(s)
            elif kind == "garbage":
                garbage += 1
            elif kind == "foreign":
                foreign += 1
            else:
                expect_reason[kind] += 1
        k = run_until_seen(srv, k, sent)
        applied += oracle.received > received_before
        drain_outputs(peer, rx)

    st = srv.stats()
    assert sent >= 10_000
    assert st["received"] == oracle.received
    assert st["late"] == oracle.late
    assert st["lost"] == oracle.lost
    assert st["foreign"] == foreign
    r = st["malformed_reasons"]
    assert r["duplicate"] == oracle.duplicate and r["stale"] == oracle.stale
    assert st["malformed"] == sum(expect_reason.values()) + garbage + oracle.duplicate + oracle.stale
    for reason, n in expect_reason.items():
        if reason != "size":  # random garbage lands in any header reason
            assert r[reason] >= n
    assert st["resyncs"] == 0
    assert st["received"] + st["late"] + st["lost"] == oracle.highest + 1  # every sequence number
    assert oracle.late > 50 and oracle.duplicate > 100 and oracle.stale > 50 and oracle.lost > 50
    # the newest new sample of a frame is applied, the others (of one datagram or several) superseded
    assert vectorized > 200 and st["applied"] == applied and st["superseded"] == st["received"] - applied
    for reason, n in expect_reason.items():
        assert n == 0 or n > 50, (reason, n)

    # still serving: a new command goes through and comes back
    tx.values[icd.find("inputs", "left", "position_cmd")] = 0.002
    for j in range(60):
        peer.sendto(valid_bytes(seq), dest)
        seq += 1
        k = run_until_seen(srv, k, st["datagrams"] + j + 1)
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "state") == I.STATE_OK
    assert out(icd, rx, "left", "rod_position") == pytest.approx(0.002, abs=3e-4)
    assert out(icd, rx, "link", "received") == srv.stats()["received"]
    srv.close()


@FORMATS
def test_peer_timeout_safe_state_and_recovery(tmp_path, fmt):
    _rig, icd, srv, peer, tx, rx = make(tmp_path, fmt=fmt, timeout_s=0.02)  # 10 frames
    assert srv.timeout_frames == 10
    i_cmd = icd.find("inputs", "left", "position_cmd")
    i_brake = icd.find("inputs", "left", "brake_release")
    tx.values[i_cmd] = 0.003
    ib = L.INPUT_NAMES.index("brake_release")
    seq = 0
    k = 0
    for _ in range(120):  # 0.24 s of normal operation
        peer.sendto(tx.encode(seq, 0, 0), srv.bind)
        seq += 1
        k = run_until_seen(srv, k, seq)
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "state") == I.STATE_OK and out(icd, rx, "left", "flags") == 0
    assert out(icd, rx, "left", "rod_position") == pytest.approx(0.003, abs=2e-4)
    assert int(out(icd, rx, "left", "status")) & L.ST_BRAKE == 0
    # the peer goes silent: 10 frames later every actuator is in the safe state
    for _ in range(10):
        srv.frame_once(k)
        k += 1
    assert srv.state == I.STATE_OK
    srv.frame_once(k)
    k += 1
    assert srv.state == I.STATE_SAFE
    for _ in range(40):
        srv.frame_once(k)
        k += 1
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "state") == I.STATE_SAFE
    for a in ("left", "right", "gear"):
        assert int(out(icd, rx, a, "flags")) & I.FLAG_SAFE
    assert np.all(srv.runtime.batch.U[:, ib] == 0.0)  # brakes engaged
    assert int(out(icd, rx, "left", "status")) & L.ST_BRAKE  # and the model says so
    assert srv.runtime.batch.U[0, L.IN_POSITION_CMD] == pytest.approx(0.003)  # last command held
    assert out(icd, rx, "left", "rod_position") == pytest.approx(0.003, abs=2e-4)
    # valid frames return: normal operation resumes with the peer's inputs
    tx.values[i_cmd] = 0.001
    assert tx.values[i_brake] == 1.0
    for _ in range(120):
        peer.sendto(tx.encode(seq, 0, 0), srv.bind)
        seq += 1
        k = run_until_seen(srv, k, seq)
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "state") == I.STATE_OK
    assert int(out(icd, rx, "left", "flags")) == 0
    assert np.all(srv.runtime.batch.U[:, ib] == 1.0)
    assert int(out(icd, rx, "left", "status")) & L.ST_BRAKE == 0
    assert out(icd, rx, "left", "rod_position") == pytest.approx(0.001, abs=2e-4)
    st = srv.stats()
    assert st["safe_entries"] == 1 and st["safe_frames"] == 40 + 1
    assert st["received"] == seq and st["lost"] == 0
    srv.close()


@FORMATS
def test_safe_state_neutral_returns_to_the_rig_positions(tmp_path, fmt):
    _rig, icd, srv, peer, tx, rx = make(
        tmp_path, fmt=fmt, timeout_s=0.02, safe_state="neutral", name="neutral"
    )
    tx.values[icd.find("inputs", "left", "position_cmd")] = 0.003
    tx.values[icd.find("inputs", "left", "hinge_moment")] = 100.0
    k = 0
    for seq in range(60):
        peer.sendto(tx.encode(seq, 0, 0), srv.bind)
        k = run_until_seen(srv, k, seq + 1)
    for _ in range(150):
        srv.frame_once(k)
        k += 1
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "state") == I.STATE_SAFE
    assert srv.runtime.batch.U[0, L.IN_HINGE_MOMENT] == 0.0
    assert out(icd, rx, "left", "rod_position") == pytest.approx(0.0, abs=2e-4)
    srv.close()


@FORMATS
def test_fault_injected_through_the_link_raises_q_current_and_dc_power(tmp_path, fmt):
    _rig, icd, srv, peer, tx, rx = make(tmp_path, fmt=fmt, timeout_s=1.0, name="fault")
    for a in ("left", "right"):
        tx.values[icd.find("inputs", a, "position_cmd")] = 0.0005
        tx.values[icd.find("inputs", a, "hinge_moment")] = 160.0  # held by the motor
    i_fault = icd.find("inputs", "left", "magnet_degradation")

    def run(frames, seq, k):
        iq = {"left": [], "right": []}
        p = {"left": [], "right": []}
        for _ in range(frames):
            peer.sendto(tx.encode(seq, 0, 0), srv.bind)
            seq += 1
            k = run_until_seen(srv, k, seq)
            drain_outputs(peer, rx)
            for a in iq:
                iq[a].append(out(icd, rx, a, "i_q"))
                p[a].append(out(icd, rx, a, "dc_power"))
        return (
            seq,
            k,
            {a: np.mean(v[-50:]) for a, v in iq.items()},
            {a: np.mean(v[-50:]) for a, v in p.items()},
        )

    seq, k, iq0, _p0 = run(200, 0, 0)
    assert iq0["left"] == pytest.approx(iq0["right"], rel=1e-6)  # identical while healthy
    tx.values[i_fault] = 0.2  # EMDMD 20 % on "left" only
    seq, k, iq1, p1 = run(200, seq, k)
    assert srv.runtime.batch.U[0, L.IN_MAGNET_DEGRADATION] == pytest.approx(0.2)
    assert srv.runtime.batch.U[1, L.IN_MAGNET_DEGRADATION] == 0.0
    assert iq1["left"] / iq1["right"] == pytest.approx(1 / 0.8, rel=0.05)  # as tests/faults expect
    assert p1["left"] > 1.02 * p1["right"]  # more copper loss
    srv.close()


@FORMATS
def test_overrun_flag_and_input_age_on_the_virtual_clock(tmp_path, fmt):
    _rig, icd, srv, peer, tx, rx = make(tmp_path, fmt=fmt, timeout_s=1.0, name="clocked")
    clock = srv.clock
    t0 = clock.t
    srv.attach_grid(t0, 2_000_000, 1)  # frame k ends at t0 + (k + 1) * 2 ms
    srv.max_age_ns = 3_000_000  # older input frames count as late

    def send(seq, age_ns):
        w = clock.wall_ns() - age_ns
        peer.sendto(tx.encode(seq, w // 1_000_000_000, w % 1_000_000_000), srv.bind)

    send(0, 1_000_000)  # 1 ms old: fresh
    k = run_until_seen(srv, 0, 1)
    drain_outputs(peer, rx)
    assert out(icd, rx, "link", "overrun") == 0 and srv.stats()["received"] == 1
    # frame 1 "takes" until 0.5 ms after its deadline (t0 + 4 ms): flagged at send time
    clock.advance(t0 + 4_500_000 - clock.t)
    send(1, 5_000_000)  # 5 ms old: late, not applied
    k = run_until_seen(srv, k, 2)
    drain_outputs(peer, rx)
    st = srv.stats()
    assert out(icd, rx, "link", "overrun") == 1 and int(out(icd, rx, "link", "flags")) & I.FLAG_OVERRUN
    assert st["overruns_at_send"] == 1 and st["late"] == 1 and st["received"] == 1
    assert st["applied"] == 1 and out(icd, rx, "link", "echo_sequence") == 0
    # the input age of the applied frame: its stamp to the rx reading (1 ms + one clock read)
    assert st["input_age_us"]["max"] == pytest.approx(1000.0 + clock.read_ns * 1e-3)
    srv.close()


def _send_and_frame(srv, peer, data, k):
    peer.sendto(data, srv.bind)
    return run_until_seen(srv, k, total_seen(srv) + 1)


def test_lost_never_below_zero_frames_older_than_the_first_are_late(tmp_path):
    """1000, 999, 998: two late frames, nothing lost (it was -2); the accounted range grows down to
    998 so that received + late + lost = last - first + 1 still holds; then 990 makes 991..997
    skipped numbers: lost 7, and 995 arriving after all is late and no longer lost."""
    _rig, icd, srv, peer, tx, _rx = make(tmp_path, name="lost", timeout_s=3600.0)
    i_lost = icd.find("outputs", I.LINK, "lost")
    ints = [s.index for s in icd.outputs if s.type == "integer"]
    k = 0
    expect = [  # sequence sent -> (received, late, lost, first)
        (1000, (1, 0, 0, 1000)),
        (999, (1, 1, 0, 999)),
        (998, (1, 2, 0, 998)),
        (990, (1, 3, 7, 990)),
        (995, (1, 4, 6, 990)),
        (1003, (2, 4, 8, 990)),
    ]
    for seq, (received, late, lost, first) in expect:
        k = _send_and_frame(srv, peer, tx.encode(seq), k)
        st = srv.stats()
        assert (st["received"], st["late"], st["lost"], st["first_sequence"]) == (received, late, lost, first)
        assert st["received"] + st["late"] + st["lost"] == st["last_sequence"] - st["first_sequence"] + 1
        # on the wire: every integer output non-negative (a VILLASnode peer reads them unsigned)
        while True:
            try:
                raw = peer.recv(65536)
            except BlockingIOError:
                break
        ((_, _, _, vals),) = FM.decode_samples(FM.BINARY, raw, icd.output_types)
        assert vals[i_lost] == lost
        assert np.all(np.frombuffer(raw, ">i4", offset=16)[ints] >= 0)
    srv.close()


@FORMATS
def test_several_input_samples_per_datagram_the_newest_is_applied(tmp_path, fmt):
    _rig, icd, srv, peer, tx, _rx = make(tmp_path, name="vecin", fmt=fmt, timeout_s=3600.0)
    i_cmd = icd.find("inputs", "left", "position_cmd")
    samples = []
    for s in range(5):
        v = tx.values.copy()
        v[i_cmd] = 0.001 * (s + 1)
        samples.append((s, 0, 0, v))
    k = _send_and_frame(srv, peer, tx.codec.encode_bytes(samples), 0)
    st = srv.stats()
    assert (st["datagrams"], st["received"], st["applied"], st["superseded"]) == (1, 5, 1, 4)
    assert srv.runtime.batch.U[0, L.IN_POSITION_CMD] == pytest.approx(0.005)
    assert srv.G[I.G_ECHO_SEQ] == 4
    # a datagram with a duplicate inside: the new samples count, the duplicate is dropped
    k = _send_and_frame(srv, peer, tx.codec.encode_bytes([samples[4], (5, 0, 0, samples[0][3])]), k)
    st = srv.stats()
    assert (st["received"], st["malformed_reasons"]["duplicate"], st["superseded"]) == (6, 1, 4)
    assert srv.runtime.batch.U[0, L.IN_POSITION_CMD] == pytest.approx(0.001)
    srv.close()


@FORMATS
@pytest.mark.parametrize("vectorize", [1, 3])
def test_vectorized_output_datagrams(tmp_path, fmt, vectorize):
    """`[link] vectorize = N`: one datagram every N frames carrying those N frames, in order."""
    _rig, icd, srv, peer, _tx, _rx = make(tmp_path, name="vecout", fmt=fmt, vectorize=vectorize)
    i_frame = icd.find("outputs", I.LINK, "frame")
    for k in range(12):
        srv.frame_once(k)
    got = []
    while len(got) < 12:
        r, _, _ = select.select([peer], [], [], 30.0)
        assert r
        samples = FM.decode_samples(fmt, peer.recv(65536), icd.output_types)
        assert len(samples) == vectorize
        got += samples
    assert [s[0] for s in got] == list(range(12))  # sequence numbers
    assert [int(s[3][i_frame]) for s in got] == list(range(12))
    assert srv.stats()["sent"] == 12 // vectorize
    srv.close()


def test_vectorize_and_format_checked_in_the_icd(tmp_path):
    rig, icd, srv, _peer, _tx, _rx = make(tmp_path, name="checked")
    srv.close()
    text = I.format_icd(icd)
    assert 'format = "villas.binary"' in text and "vectorize = 1" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace('format = "villas.binary"', 'format = "protobuff"').replace(
            "vectorize = 1 ", "vectorize = 65"
        )
    )
    with pytest.raises(InputErrors) as e:
        I.load_icd(bad, rig)
    msg = str(e.value)
    assert "link.format: unknown choice; got 'protobuff'" in msg and "did you mean 'protobuf'?" in msg
    assert "link.vectorize: out of range; got 65" in msg
    # the datagram limit: 2000 values of villas.binary (8016 bytes) fit 8 to one UDP datagram;
    # 57 outputs in villas.human (<= 1468 bytes) 44
    assert FM.max_vectorize("villas.binary", 2000) == 8
    assert FM.max_vectorize("villas.human", len(icd.outputs)) == 44
    assert I.with_link(icd, format="villas.human", vectorize=44).link.vectorize == 44
    with pytest.raises(InputError, match=r"--vectorize: 64 samples of 57 values do not fit"):
        I.with_link(icd, format="villas.human", vectorize=64)
    # an older ICD with the format in [icd] still loads, and a conflict is the [link] one's
    old = tmp_path / "old.toml"
    old.write_text(
        text.replace("[icd]\n", '[icd]\nformat = "villas.human"\n').replace(
            'format = "villas.binary"   #', "#"
        )
    )
    assert I.load_icd(old, rig).link.format == "villas.human"
