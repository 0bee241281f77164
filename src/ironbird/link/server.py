"""The link server: a rig on the real-time executive, exchanging one UDP datagram per frame and
direction with one peer (``ironbird serve``).

Per frame k of the executive's time grid (2 ms at 500 Hz):

1. ``rx`` (the executive's ``frame_hook``, at the frame's release): drain the non-blocking socket
   (at most ``max_drain`` datagrams); drop and count every datagram not from the configured peer
   (*foreign*) and every malformed one (size, version, type, reserved bits, count, source index,
   timestamp, non-finite value, duplicate or stale sequence); of the valid ones keep the newest.
   Apply it to the models' inputs, or, after ``timeout_s`` without a valid frame, put every unit in
   the safe state (until valid frames return).
2. the executive steps every model (one compiled call).
3. ``tx`` (after the step, :class:`LinkedRuntime`): gather the outputs, encode, ``sendto`` the peer.

Sequence accounting (input direction), with W = 1024 the window of remembered sequence numbers:
a valid frame with a sequence newer than every one before is *received* (the newest received in a
frame is *applied*, the others are *superseded*); the numbers skipped over are counted *lost*; a
frame older than the newest but inside W and not seen before is *late* (and no longer lost); one
seen before is a *duplicate*, one older than W *stale* (both malformed).  So for every sequence
number between the first and the last received: received + late + lost = sent.  A peer restart is
recognised (the sequence base is reset, *resyncs*) after 8 duplicate/stale frames in a row, or at
the first one while in the safe state.

Nothing here allocates per frame beyond what the socket API forces (``recvfrom_into`` returns a
new address tuple, ``sendto`` takes a preallocated memoryview); counters and sequence state live
in preallocated arrays handled by compiled kernels.
"""

from __future__ import annotations

import json
import math
import socket
from dataclasses import dataclass, field

import numpy as np

from ironbird.core import layout as L
from ironbird.core.drivers import timed as T
from ironbird.core.jit import kernel
from ironbird.core.physics import servo as SV
from ironbird.core.physics.dc_network import NY_IS, NY_PCH, NY_PS, NY_V
from ironbird.errors import InputError
from ironbird.link import codec as C
from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.results import jsonable
from ironbird.rt.stats import Histogram
from ironbird.rt.timebase import system_clock

DEFAULT_BIND = ("127.0.0.1", 12000)
DEFAULT_PEER = ("127.0.0.1", 12001)
SEQ_WINDOW = 1024
RESYNC_AFTER = 8
MAX_DRAIN = 512

# counters (int64 array; also copied into the global outputs)
(
    K_DATAGRAMS,
    K_RECEIVED,
    K_APPLIED,
    K_SUPERSEDED,
    K_LOST,
    K_LATE,
    K_MALFORMED,
    K_FOREIGN,
    K_DUPLICATE,
    K_STALE,
    K_RESYNCS,
    K_SENT,
    K_SEND_ERRORS,
    K_RECV_ERRORS,
    K_SAFE_ENTRIES,
    K_SAFE_FRAMES,
    K_OVERRUNS,
    K_FIRST_SEQ,
    K_LAST_SEQ,
) = range(19)
K_REASON0 = 19  # + codec reason code (size .. nonfinite)
N_COUNTERS = K_REASON0 + len(C.REASONS)
# sequence state
Q_HAS, Q_HIGHEST, Q_BAD_RUN, Q_SAFE, Q_PENDING, Q_P_SEQ, Q_P_SEC, Q_P_NSEC, Q_FIRST = range(9)
N_SEQ_STATE = 9
# verdicts of one datagram
V_NEW, V_LATE, V_MALFORMED = 0, 1, 2


@kernel
def _clear_window(seen):
    for i in range(seen.shape[0]):
        seen[i] = 0


@kernel
def rx_samples(r, m, vals, metas, n_in, pending, q, seen, cnt, now_ns, max_age_ns):
    """Count one datagram from the peer and classify its samples (``formats.Codec.decode``
    verdict ``r`` and ``m`` samples in vals[:m], metas[:m]); a new valid sample is copied into
    ``pending`` (q[Q_PENDING] = 1): the newest of a datagram, as of a frame, is applied, the
    others are superseded.  Returns the number of new samples."""
    cnt[K_DATAGRAMS] += 1
    if r != C.OK:
        cnt[K_MALFORMED] += 1
        cnt[K_REASON0 + r] += 1
        return 0
    new = 0
    for j in range(m):
        if rx_sample(vals[j], metas[j], n_in, pending, q, seen, cnt, now_ns, max_age_ns) == V_NEW:
            new += 1
    return new


@kernel
def rx_sample(stage, meta, n_in, pending, q, seen, cnt, now_ns, max_age_ns):
    """The sequence accounting of one valid sample; returns V_NEW, V_LATE or V_MALFORMED."""
    s = meta[C.M_SEQ]
    w = seen.shape[0]
    mask = w - 1
    fresh = True
    if max_age_ns > 0:
        ts = meta[C.M_SEC] * 1000000000 + meta[C.M_NSEC]
        if now_ns - ts > max_age_ns:
            fresh = False
    if q[Q_HAS] == 0:
        q[Q_HAS] = 1
        q[Q_HIGHEST] = s
        q[Q_FIRST] = s
        _clear_window(seen)
        seen[s & mask] = 1
        cnt[K_FIRST_SEQ] = s
    else:
        d = (s - q[Q_HIGHEST]) & 0xFFFFFFFF
        if d >= 2147483648:
            d -= 4294967296
        if d > 0:
            if d >= w:
                _clear_window(seen)
            else:
                for j in range(1, d):
                    seen[(q[Q_HIGHEST] + j) & mask] = 0
            seen[s & mask] = 1
            cnt[K_LOST] += d - 1
            q[Q_HIGHEST] = s
        elif d < 0 and -d < w and seen[s & mask] == 0:
            seen[s & mask] = 1
            cnt[K_LATE] += 1
            q[Q_BAD_RUN] = 0
            b = (s - q[Q_FIRST]) & 0xFFFFFFFF
            if b >= 2147483648:
                # older than the first sample received: it was never counted lost; the numbers
                # between it and the first are skipped ones now (the accounted range grows)
                cnt[K_LOST] += 4294967296 - b - 1
                q[Q_FIRST] = s
                cnt[K_FIRST_SEQ] = s
            else:
                cnt[K_LOST] -= 1  # a number skipped before, counted lost until now
            return V_LATE
        else:
            # seen before (d == 0 or inside the window) or older than the window
            q[Q_BAD_RUN] += 1
            cnt[K_MALFORMED] += 1
            if d == 0 or -d < w:
                cnt[K_DUPLICATE] += 1
            else:
                cnt[K_STALE] += 1
            if q[Q_BAD_RUN] >= RESYNC_AFTER or q[Q_SAFE] != 0:
                # a restarted peer: its next frame starts a new sequence base
                q[Q_HAS] = 0
                q[Q_BAD_RUN] = 0
                cnt[K_RESYNCS] += 1
            return V_MALFORMED
    q[Q_BAD_RUN] = 0
    cnt[K_LAST_SEQ] = q[Q_HIGHEST]
    if not fresh:
        cnt[K_LATE] += 1
        return V_LATE
    cnt[K_RECEIVED] += 1
    if q[Q_PENDING] != 0:
        cnt[K_SUPERSEDED] += 1
    for i in range(n_in):
        pending[i] = stage[i]
    q[Q_PENDING] = 1
    q[Q_P_SEQ] = s
    q[Q_P_SEC] = meta[C.M_SEC]
    q[Q_P_NSEC] = meta[C.M_NSEC]
    return V_NEW


@kernel
def scatter_inputs(vals, kind, row, col, U, SU):
    for i in range(vals.shape[0]):
        if kind[i] == I.KIND_EMA:
            U[row[i], col[i]] = vals[i]
        else:
            SU[row[i], col[i]] = vals[i]


@kernel
def gather_outputs(vals, kind, row, col, Y, SY, G):
    """Bus totals into G, then every output of the ICD into vals (one sample)."""
    p = 0.0
    i_dc = 0.0
    for a in range(Y.shape[0]):
        p += Y[a, L.Y_PDC]
        i_dc += Y[a, L.Y_IDC]
    for s in range(SY.shape[0]):
        p += SY[s, SV.SY_POWER]
    G[I.G_BUS_POWER] = p
    G[I.G_BUS_CURRENT] = i_dc
    for i in range(vals.shape[0]):
        k = kind[i]
        if k == I.KIND_EMA:
            vals[i] = Y[row[i], col[i]]
        elif k == I.KIND_SERVO:
            vals[i] = SY[row[i], col[i]]
        else:
            vals[i] = G[col[i]]


@kernel
def tx_frame(b, vals, kind, row, col, types, Y, SY, G, scratch, source, seq, sec, nsec):
    """Gather (``gather_outputs``) and encode one villas.binary message; returns its size (the
    one-sample binary path in one call, for other programs and ``tests/core/test_jit.py``)."""
    gather_outputs(vals, kind, row, col, Y, SY, G)
    return C.encode_frame(b, vals, types, vals.shape[0], scratch, C.TYPE_DATA, source, seq, sec, nsec)


# ---- addresses ----------------------------------------------------------------------------------------
def parse_address(text: str, option: str) -> tuple[str, int]:
    """HOST:PORT or [IPv6]:PORT -> (numeric host, port); InputError naming the option."""
    t = text.strip()
    if t.startswith("["):
        host, sep, port = t[1:].partition("]:")
    else:
        host, sep, port = t.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(
            option,
            "address",
            "must be HOST:PORT (IPv6: [HOST]:PORT)",
            value=text,
            allowed="e.g. 127.0.0.1:12000",
        )
    try:
        infos = socket.getaddrinfo(host, int(port), type=socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise InputError(option, "address", f"cannot resolve host ({exc.strerror})", value=text) from None
    _fam, _, _, _, sa = infos[0]
    return sa[0], int(sa[1])


def format_address(addr) -> str:
    host, port = addr[0], addr[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _numeric(host: str) -> tuple[int, str] | None:
    """(family, the host as the kernel writes it) of a numeric address, None for a name."""
    for fam in (socket.AF_INET, socket.AF_INET6):
        try:
            return fam, socket.inet_ntop(fam, socket.inet_pton(fam, host.split("%")[0]))
        except (OSError, ValueError):
            continue
    return None


def open_socket(bind: tuple[str, int], rcvbuf: int = 4 << 20, option: str = "--bind") -> socket.socket:
    """A non-blocking UDP socket bound to ``bind``.  An IPv6 address gives an AF_INET6 socket that
    also takes IPv4 traffic when bound to ``::`` (dual stack: IPV6_V6ONLY off, IPv4 peers appear
    as ``::ffff:a.b.c.d``)."""
    fam = socket.AF_INET6 if ":" in bind[0] else socket.AF_INET
    sock = socket.socket(fam, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    except OSError:
        pass
    if fam == socket.AF_INET6:
        try:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)
        except (OSError, AttributeError):
            pass
    try:
        sock.bind(bind)
    except OSError as exc:
        sock.close()
        raise InputError(
            option, "address", f"cannot bind: {exc.strerror or exc}", value=format_address(bind)
        ) from None
    sock.setblocking(False)
    return sock


def peer_address(sock: socket.socket, peer, option: str = "--peer", bind_option: str = "--bind"):
    """The one peer as ``sock`` sends to it and as ``recvfrom`` reports it: ``(host, port)`` with
    the host written as the kernel writes it.  An IPv4 peer of a dual-stack socket (bound to ``::``
    or to an IPv4-mapped address) becomes ``::ffff:a.b.c.d``; an IPv4-mapped peer of an IPv4
    socket becomes ``a.b.c.d``.  A peer the socket cannot reach (IPv4 peer, IPv6-only bind; IPv6
    peer, IPv4 bind) is an InputError naming both options."""
    host, port = str(peer[0]), int(peer[1])
    num = _numeric(host)
    if num is None:  # a name: resolved in the socket's family
        try:
            infos = socket.getaddrinfo(host, port, sock.family, socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise InputError(
                option, "address", f"cannot resolve host ({exc.strerror})", value=f"{host}:{port}"
            ) from None
        num = _numeric(infos[0][4][0])
        assert num is not None
    fam, text = num
    bound = sock.getsockname()
    bound_text = format_address(bound)
    if sock.family == socket.AF_INET6:
        if fam == socket.AF_INET6:
            return text, port
        bhost = _numeric(bound[0])[1]
        if bhost == "::" or (bhost.startswith("::ffff:") and "." in bhost):
            return "::ffff:" + text, port
        raise InputError(
            option,
            "address",
            f"an IPv4 peer cannot reach a socket bound to the IPv6 address {bound_text} ({bind_option})",
            value=format_address((host, port)),
            allowed=f"an IPv6 peer, or {bind_option} [::]:{bound[1]} (IPv4 and IPv6) or "
            f"{bind_option} 127.0.0.1:{bound[1]}",
        )
    if fam == socket.AF_INET:
        return text, port
    if text.startswith("::ffff:") and "." in text:
        return text[7:], port
    raise InputError(
        option,
        "address",
        f"an IPv6 peer cannot reach a socket bound to the IPv4 address {bound_text} ({bind_option})",
        value=format_address((host, port)),
        allowed=f"an IPv4 peer, or {bind_option} [::]:{bound[1]} (IPv4 and IPv6) or "
        f"{bind_option} [::1]:{bound[1]}",
    )


# ---- the server --------------------------------------------------------------------------------------------
class LinkServer:
    """The link logic around a :class:`ironbird.rt.runtime.RigRuntime`.

    Under the executive: ``frame_hook=server.rx`` and the runtime wrapped in
    :class:`LinkedRuntime` (``server.linked``), see :func:`serve`.  Without it (tests, offline):
    ``server.frame_once(k)`` does rx, one frame of the models and tx.  ``clock`` (``now()``
    monotonic ns for the overrun flag and the link TET, ``wall_ns()`` for the time stamps and the
    input age; default the real one) is the executive's, so that a virtual clock drives both.
    """

    def __init__(
        self,
        icd: I.Icd,
        runtime,
        bind=DEFAULT_BIND,
        peer=DEFAULT_PEER,
        timeout_s: float | None = None,
        safe_state: str | None = None,
        max_drain: int = MAX_DRAIN,
        status=None,
        status_interval_s: float = 0.5,
        clock=None,
    ):
        self.icd = icd
        self.clock = system_clock() if clock is None else clock
        self.runtime = runtime
        runtime.drive = False  # inputs come from the link, not the script
        self.map = icd.resolve(runtime)
        self.n_in = len(icd.inputs)
        self.n_out = len(icd.outputs)
        self.timeout_s = icd.link.timeout_s if timeout_s is None else float(timeout_s)
        self.safe_state = icd.link.safe_state if safe_state is None else safe_state
        if self.safe_state not in I.SAFE_STATES:
            raise InputError(
                "--safe-state",
                "safe_state",
                "unknown safe state",
                value=safe_state,
                allowed=", ".join(I.SAFE_STATES),
            )
        self.period_s = runtime.steps_per_frame / runtime.step_rate_hz
        self.timeout_frames = max(1, int(math.ceil(self.timeout_s / self.period_s - 1e-9)))
        self.max_age_ns = int(icd.link.max_age_s * 1e9)
        self.want_source = int(icd.link.peer_source_index)
        self.source_index = int(icd.link.source_index)
        self.max_drain = int(max_drain)
        self.format = icd.link.format
        self.vectorize = int(icd.link.vectorize)
        self.sock = open_socket(bind)
        self.bind = self.sock.getsockname()[:2]
        try:
            self.peer = peer_address(self.sock, peer)
        except InputError:
            self.sock.close()
            raise
        self._peer_host, self._peer_port = self.peer
        # preallocated buffers: a codec per direction (formats.Codec), the sample to apply
        self.rxc = FM.Codec(self.format, icd.input_types)
        self.txc = FM.Codec(self.format, icd.output_types, self.vectorize, self.source_index)
        self.pending = np.zeros(self.n_in)
        self.q = np.zeros(N_SEQ_STATE, dtype=np.int64)
        self.seen = np.zeros(SEQ_WINDOW, dtype=np.uint8)
        self.cnt = np.zeros(N_COUNTERS, dtype=np.int64)
        self.cnt[K_FIRST_SEQ] = -1
        self.cnt[K_LAST_SEQ] = -1
        self.G = np.zeros(I.N_GLOBALS)
        self.age = Histogram()
        self.state = I.STATE_WAITING
        self.flags = I.FLAG_WAITING
        self.last_valid_k = 0
        self.k = 0
        self.out_seq = 0
        self.t0_ns = None  # the executive's grid, once attached
        self._grid_report = None
        self.period_num = self.period_den = 1
        self.tet = Histogram()  # rx start -> datagram sent, per frame
        self._t_rx = 0
        self.status = status
        self.status_every = max(1, int(round(status_interval_s / self.period_s)))
        # safe state: what it overwrites, saved on entry and restored on exit
        b, s = runtime.batch, runtime.servos
        self._saved_u = np.zeros_like(b.U)
        self._saved_su = np.zeros_like(s.U)
        self._x0 = b.U[:, L.IN_POSITION_CMD].copy()
        self._sx0 = s.U[:, SV.SU_CMD].copy()
        self.linked = LinkedRuntime(runtime, self)
        self._warm()

    # -- setup ----------------------------------------------------------------------------------------
    def _warm(self) -> None:
        FM.warm((self.format,))
        m = self.map
        rt = self.runtime
        scatter_inputs(self.pending[:0], m.in_kind[:0], m.in_row[:0], m.in_col[:0], rt.batch.U, rt.servos.U)
        gather_outputs(
            np.zeros(0),
            m.out_kind[:0],
            m.out_row[:0],
            m.out_col[:0],
            rt.batch.Y,
            rt.servos.Y,
            np.zeros(I.N_GLOBALS),
        )
        # a rejected datagram and a valid sample through the classifier, on scratch counters
        c = FM.Codec(FM.BINARY, ["float"])
        q = np.zeros(N_SEQ_STATE, np.int64)
        cnt = np.zeros(N_COUNTERS, np.int64)
        for r, n in ((C.R_SIZE, 0), (C.OK, 1)):
            rx_samples(r, n, c.vals, c.meta, 1, np.zeros(1), q, np.zeros(2, np.uint8), cnt, 0, 0)
        T.hist_add(self.age.bins, self.age.acc, 0.0)
        self.age.reset()

    def attach_grid(self, t0_ns: int | None, period_num: int, period_den: int, report=None) -> None:
        """The executive's time grid (frame k ends at t0 + (k+1) * num / den ns): overrun flags.
        With ``report`` (the executive's RunReport), t0 is read from ``report.t0_ns`` at the
        first frame (the executive sets it just before its loop starts)."""
        self.t0_ns = None if t0_ns is None else int(t0_ns)
        self._grid_report = report
        self.period_num = int(period_num)
        self.period_den = int(period_den)

    def close(self) -> None:
        self.sock.close()

    def telemetry_link(self):
        """The link's counters as ``rt.telemetry.TelemetryPublisher(link=...)`` reads them: the
        counter and sequence-state arrays (updated in place), the picks in the ``link_*`` order of
        ``rt.telemetry.FRAME_FIELDS`` (received, lost, late, malformed, foreign, sent, safe
        entries, safe frames; then the safe flag in the sequence state) and the input-age
        accumulators."""
        picks = [
            K_RECEIVED,
            K_LOST,
            K_LATE,
            K_MALFORMED,
            K_FOREIGN,
            K_SENT,
            K_SAFE_ENTRIES,
            K_SAFE_FRAMES,
            Q_SAFE,
        ]
        return self.cnt, self.q, np.array(picks, np.int64), self.age.acc

    # -- per frame -------------------------------------------------------------------------------------
    def rx(self, k: int, rt=None) -> None:
        """Drain the socket, apply the newest valid input frame or handle the peer timeout."""
        self._t_rx = self.clock.now()
        self.k = k
        if self.t0_ns is None and self._grid_report is not None:
            t0 = getattr(self._grid_report, "t0_ns", 0)
            if t0:
                self.t0_ns = int(t0)
        sock = self.sock
        rxc = self.rxc
        buf = rxc.view
        cnt = self.cnt
        q = self.q
        now = self.clock.wall_ns()
        for _ in range(self.max_drain):
            try:
                nbytes, addr = sock.recvfrom_into(buf)
            except BlockingIOError:
                break
            except InterruptedError:
                continue
            except OSError:
                cnt[K_RECV_ERRORS] += 1  # e.g. ICMP errors reported on the socket
                continue
            if addr[1] != self._peer_port or addr[0] != self._peer_host:
                cnt[K_FOREIGN] += 1
                continue
            r, m = rxc.decode(nbytes, self.want_source)
            rx_samples(
                r,
                m,
                rxc.vals,
                rxc.meta,
                self.n_in,
                self.pending,
                q,
                self.seen,
                cnt,
                now,
                self.max_age_ns,
            )
        runtime = self.runtime
        if q[Q_PENDING]:
            q[Q_PENDING] = 0
            if self.state == I.STATE_SAFE:
                self._leave_safe()
            m = self.map
            scatter_inputs(self.pending, m.in_kind, m.in_row, m.in_col, runtime.batch.U, runtime.servos.U)
            cnt[K_APPLIED] += 1
            self.G[I.G_ECHO_SEQ] = q[Q_P_SEQ]
            self.G[I.G_ECHO_SEC] = q[Q_P_SEC]
            self.G[I.G_ECHO_NSEC] = q[Q_P_NSEC]
            T.hist_add(self.age.bins, self.age.acc, float(now - (q[Q_P_SEC] * 1_000_000_000 + q[Q_P_NSEC])))
            self.state = I.STATE_OK
            self.last_valid_k = k
            self.flags = 0
        else:
            self.flags |= I.FLAG_STALE
            if self.state != I.STATE_SAFE and k - self.last_valid_k > self.timeout_frames:
                self._enter_safe()
        if self.state == I.STATE_SAFE:
            cnt[K_SAFE_FRAMES] += 1

    def _enter_safe(self) -> None:
        b, s = self.runtime.batch, self.runtime.servos
        np.copyto(self._saved_u, b.U)
        np.copyto(self._saved_su, s.U)
        b.U[:, L.IN_MODE] = L.MODE_POSITION
        if self.safe_state == "hold_brake":
            b.U[:, L.IN_BRAKE_RELEASE] = 0.0
        elif self.safe_state == "neutral":
            b.U[:, L.IN_POSITION_CMD] = self._x0
            b.U[:, L.IN_HINGE_MOMENT] = 0.0
            b.U[:, L.IN_BRAKE_RELEASE] = 1.0
            s.U[:, SV.SU_CMD] = self._sx0
            s.U[:, SV.SU_LOAD] = 0.0
        self.state = I.STATE_SAFE
        self.flags = (self.flags & ~I.FLAG_WAITING) | I.FLAG_SAFE
        self.q[Q_SAFE] = 1
        self.cnt[K_SAFE_ENTRIES] += 1

    def _leave_safe(self) -> None:
        b, s = self.runtime.batch, self.runtime.servos
        for col in (L.IN_MODE, L.IN_BRAKE_RELEASE, L.IN_POSITION_CMD, L.IN_HINGE_MOMENT):
            b.U[:, col] = self._saved_u[:, col]
        s.U[:, SV.SU_CMD] = self._saved_su[:, SV.SU_CMD]
        s.U[:, SV.SU_LOAD] = self._saved_su[:, SV.SU_LOAD]
        self.q[Q_SAFE] = 0

    def tx(self) -> None:
        """Outputs of the frame just stepped -> one datagram to the peer."""
        k = self.k
        G = self.G
        cnt = self.cnt
        end = self.clock.now()
        over = 0
        if self.t0_ns is not None and end > self.t0_ns + ((k + 1) * self.period_num) // self.period_den:
            over = 1
            cnt[K_OVERRUNS] += 1
        flags = self.flags | (I.FLAG_OVERRUN if over else 0)
        G[I.G_FRAME] = k
        G[I.G_TIME] = (k + 1) * self.period_s
        G[I.G_STATE] = self.state
        G[I.G_FLAGS] = flags
        G[I.G_OVERRUNS] = cnt[K_OVERRUNS]
        G[I.G_OVERRUN] = over
        G[I.G_RECEIVED] = cnt[K_RECEIVED]
        G[I.G_LOST] = cnt[K_LOST]
        G[I.G_LATE] = cnt[K_LATE]
        G[I.G_MALFORMED] = cnt[K_MALFORMED]
        G[I.G_FOREIGN] = cnt[K_FOREIGN]
        m = self.map
        rt = self.runtime
        txc = self.txc
        if rt.net:  # the rig's DC network (core.physics.dc_network)
            ny = rt.net_y
            G[I.G_BUS_VOLTAGE] = ny[NY_V]
            G[I.G_SOURCE_CURRENT] = ny[NY_IS]
            G[I.G_SOURCE_POWER] = ny[NY_PS]
            G[I.G_CHOPPER_POWER] = ny[NY_PCH]
        gather_outputs(txc.row(), m.out_kind, m.out_row, m.out_col, rt.batch.Y, rt.servos.Y, G)
        now = self.clock.wall_ns()
        dgram = txc.queue(self.out_seq, now // 1_000_000_000, now % 1_000_000_000)
        n = 0
        if dgram is not None:  # every ``vectorize`` frames
            n = txc.nbytes
            try:
                self.sock.sendto(dgram, self.peer)
                cnt[K_SENT] += 1
            except OSError:  # BlockingIOError, InterruptedError, unreachable, ...
                cnt[K_SEND_ERRORS] += 1
        self.out_seq += 1
        done = self.clock.now()
        T.hist_add(self.tet.bins, self.tet.acc, float(done - self._t_rx))
        if self.status is not None and k % self.status_every == 0:
            self._status_line(k)
        return n

    def frame_once(self, k: int) -> None:
        """rx, one frame of every model, tx -- without the executive (tests, offline use)."""
        self.rx(k)
        self.runtime.frame(k * self.period_s)
        self.tx()

    # -- reporting -------------------------------------------------------------------------------------------
    def _status_line(self, k: int) -> None:
        c = self.cnt
        state = {I.STATE_OK: "ok", I.STATE_SAFE: "SAFE", I.STATE_WAITING: "waiting"}[self.state]
        tet = self.tet.mean * 1e-3 if self.tet.count else math.nan
        self.status.write(
            f"\r[serve {self.runtime.name}] {(k + 1) * self.period_s:8.2f} s  link {state:7s} "
            f"rx {c[K_RECEIVED]} lost {c[K_LOST]} late {c[K_LATE]} bad {c[K_MALFORMED]} "
            f"foreign {c[K_FOREIGN]}  tx {c[K_SENT]}  TET {tet:6.1f} us  overruns {c[K_OVERRUNS]} "
            + (f" MODEL RESETS {resets} " if (resets := self.model_resets()) else "")
        )
        self.status.flush()

    def model_resets(self) -> int:
        """Safe-state resets of the EMA models after a non-finite state (``core.step``)."""
        b = self.runtime.batch
        return int(b.KS[:, L.K_RESET].sum()) if len(b) else 0

    def stats(self) -> dict:
        c = self.cnt
        reasons = {C.REASONS[r]: int(c[K_REASON0 + r]) for r in range(1, len(C.REASONS))}
        reasons["duplicate"] = int(c[K_DUPLICATE])
        reasons["stale"] = int(c[K_STALE])
        return {
            "bind": format_address(self.bind),
            "peer": format_address(self.peer),
            "inputs": self.n_in,
            "outputs": self.n_out,
            "format": self.format,
            "vectorize": self.vectorize,
            "input_bytes": FM.max_sample_bytes(self.format, self.n_in),
            "output_bytes": FM.max_sample_bytes(self.format, self.n_out),
            "timeout_s": self.timeout_s,
            "timeout_frames": self.timeout_frames,
            "safe_state_mode": self.safe_state,
            "datagrams": int(c[K_DATAGRAMS] + c[K_FOREIGN]),
            "received": int(c[K_RECEIVED]),
            "applied": int(c[K_APPLIED]),
            "superseded": int(c[K_SUPERSEDED]),
            "lost": int(c[K_LOST]),
            "late": int(c[K_LATE]),
            "malformed": int(c[K_MALFORMED]),
            "malformed_reasons": reasons,
            "foreign": int(c[K_FOREIGN]),
            "resyncs": int(c[K_RESYNCS]),
            "first_sequence": int(c[K_FIRST_SEQ]),
            "last_sequence": int(c[K_LAST_SEQ]),
            "sent": int(c[K_SENT]),
            "send_errors": int(c[K_SEND_ERRORS]),
            "recv_errors": int(c[K_RECV_ERRORS]),
            "safe_entries": int(c[K_SAFE_ENTRIES]),
            "safe_frames": int(c[K_SAFE_FRAMES]),
            "state": {I.STATE_OK: "ok", I.STATE_SAFE: "safe", I.STATE_WAITING: "waiting"}[self.state],
            "overruns_at_send": int(c[K_OVERRUNS]),
            "input_age_us": self.age.summary(1e-3),
            "link_tet_us": self.tet.summary(1e-3),
            "model_resets": self.model_resets(),
        }


class LinkedRuntime:
    """A RigRuntime whose ``frame`` also sends the link's output datagram after stepping; every
    other attribute is the wrapped runtime's (what the executive reads)."""

    def __init__(self, runtime, server: LinkServer):
        self._rt = runtime
        self._server = server

    def __getattr__(self, name):
        return getattr(self._rt, name)

    def frame(self, t_s: float, n: int | None = None) -> int:
        ticks = self._rt.frame(t_s, n)
        self._server.tx()
        return ticks


@dataclass
class ServeReport:
    link: dict
    executive: object  # ironbird.rt.executive.RunReport
    tet_frame_hist: dict = field(default_factory=dict)

    def to_json_dict(self) -> dict:
        return {
            "link": self.link,
            "executive": self.executive.to_json_dict(),
            "tet_frame_hist": self.tet_frame_hist,
        }

    def format(self) -> str:
        s = self.link
        r = s["malformed_reasons"]
        bad = ", ".join(f"{k} {v}" for k, v in r.items() if v) or "none"
        age = s["input_age_us"]
        if s["format"] == C.FORMAT_NAME and s["vectorize"] == 1:  # sizes exact
            head = (
                f"link {s['bind']} <-> peer {s['peer']}: {s['inputs']} inputs ({s['input_bytes']} B), "
                f"{s['outputs']} outputs ({s['output_bytes']} B) per frame"
            )
            sent = "output frames sent"
        else:
            head = (
                f"link {s['bind']} <-> peer {s['peer']}, {s['format']}: {s['inputs']} inputs "
                f"(<= {s['input_bytes']} B), {s['outputs']} outputs (<= {s['output_bytes']} B) per "
                f"sample, {s['vectorize']} output sample(s) per datagram"
            )
            sent = "output datagrams sent"
        lines = [
            head,
            f"  input frames: received {s['received']} (applied {s['applied']}, superseded "
            f"{s['superseded']}), lost {s['lost']}, late {s['late']}; sequence "
            f"{s['first_sequence']}..{s['last_sequence']}",
            f"  dropped: malformed {s['malformed']} ({bad}), foreign {s['foreign']}; resyncs {s['resyncs']}",
            f"  {sent} {s['sent']} (errors {s['send_errors']})",
            f"  peer timeout {s['timeout_s'] * 1e3:g} ms ({s['timeout_frames']} frames): safe state "
            f"'{s['safe_state_mode']}' entered {s['safe_entries']} time(s), {s['safe_frames']} frames;"
            f" state now {s['state']}",
            f"  input age (peer stamp -> applied, same clock) us: p50 {age['p50']:.1f}  p99 "
            f"{age['p99']:.1f}  max {age['max']:.1f}",
        ]
        return "\n".join(lines) + "\n" + self.executive.format()


def serve(
    rig,
    icd=None,
    bind=DEFAULT_BIND,
    peer=DEFAULT_PEER,
    duration_s: float | None = None,
    timeout_s: float | None = None,
    safe_state: str | None = None,
    status=None,
    realtime: bool = True,
    policy=None,
    cpu=None,
    priority: int = 50,
    spin_us: float | None = None,
    lock_memory: bool = True,
    on_ready=None,
    frame_hook=None,
    clock=None,
    telemetry=None,
) -> ServeReport:
    """Run ``rig`` on the executive with the link; until ``duration_s`` or Ctrl-C.

    ``clock``: the executive's and the link's (default the real one); ``frame_hook(k, server)``
    runs at the start of each frame, before the link's ``rx`` (a peer in the same process, tests).
    ``telemetry(runtime, server)``: returns an ``rt.telemetry.TelemetryPublisher`` (the operator
    console's ring and mailbox) whose hooks then wrap the linked runtime; closed at the end.
    """
    from ironbird.rt.executive import Executive
    from ironbird.rt.rig import Rig, load_rig

    if not isinstance(rig, Rig):
        rig = load_rig(rig)
    if icd is None:
        icd = I.generate_icd(rig)
    elif not isinstance(icd, I.Icd):
        icd = I.load_icd(icd, rig)
    runtime = rig.build()
    server = LinkServer(icd, runtime, bind, peer, timeout_s, safe_state, status=status, clock=clock)
    rx = server.rx
    if frame_hook is not None:

        def rx(k, rt=None):
            frame_hook(k, server)
            server.rx(k, rt)

    pub = None  # console: the telemetry ring and the command mailbox (ironbird.rt.telemetry)
    stepped = server.linked
    if telemetry is not None:
        pub = telemetry(runtime, server)
        stepped = pub.wrap(server.linked)

    def start(rep):
        server.attach_grid(None, ex.period_num, ex.period_den, report=rep)
        if pub is not None:
            pub.attach(rep, ex.period_num, ex.period_den)

    try:
        ex = Executive(
            stepped,
            pacing="frame",
            policy=policy,
            realtime=realtime,
            priority=priority,
            cpu=cpu,
            lock_memory=lock_memory,
            spin_us=spin_us,
            status=None,
            frame_hook=rx,
            clock=server.clock,
            start_hook=start,
        )
        if on_ready is not None:
            on_ready(server)
        rep = ex.run(duration_s if duration_s else 1e7)
        if status is not None:
            status.write("\n")
            status.flush()
    finally:
        server.close()
        if pub is not None:
            pub.close()
    out = ServeReport(server.stats(), rep, _tet_histogram(rep))
    if pub is not None:
        out.link["console"] = pub.stats()
    return out


def _tet_histogram(rep) -> dict:
    """Histogram of the executive's per-frame TET (its frame records), for the report."""
    try:
        from ironbird.rt import frame as F

        if getattr(rep, "record", None) is None or not rep.frames:
            return {}
        _, rec = rep.records()
        tet_us = rec[:, F.R_TET] * 1e-3
    except (AttributeError, ImportError, IndexError, TypeError):
        return {}
    counts, edges = np.histogram(tet_us, bins=60)
    return {"edges_us": edges.tolist(), "counts": counts.tolist(), "frames_recorded": int(tet_us.size)}


def dumps(report: ServeReport) -> str:
    return json.dumps(jsonable(report.to_json_dict()))
