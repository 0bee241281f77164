"""The link's wire formats and their framing: ``villas.binary``, ``protobuf`` and ``villas.human``,
each with one or several samples per datagram (VILLASnode's ``vectorize``).

A *sample* is one frame's values (float64 in memory) with a sequence number and a timestamp; a
datagram carries 1 .. ``MAX_SAMPLES`` of them, as a VILLASnode ``socket`` node with
``out.vectorize = N`` writes them:

* ``villas.binary`` (``codec.py``): N messages (16-byte header + 4 bytes per value, big-endian)
  back to back.  Floats travel as binary32, integers as 32 bits that VILLASnode reads as an
  *unsigned* integer (``uint32_t`` widened to int64): ironbird decodes them the same way.
* ``protobuf``: one ``villas.node.Message`` with N ``Sample``\\ s (VILLASnode's ``villas.proto``)::

      message Message   { repeated Sample samples = 1; }
      message Sample    { required Type type = 1 [default = DATA];   // DATA = 1, START = 2, STOP = 3
                          optional uint64 sequence = 2; optional Timestamp ts_origin = 3;
                          optional Timestamp ts_received = 4; optional bool new_frame = 5;
                          repeated Value values = 100; }
      message Timestamp { required uint32 sec = 1; required uint32 nsec = 2; }
      message Value     { oneof value { double f = 1; int64 i = 2; bool b = 3; Complex z = 4; } }

  written and read by compiled kernels here (protobuf wire format: varints, little-endian
  fixed64, length-delimited sub-messages; unknown fields skipped).  Floats travel as float64,
  integers as int64: nothing is rounded.  The writer emits the fields in the order and with the
  presence that villas-node's own Python encoder uses (``tests/link/test_link_formats.py``
  compares the bytes).
* ``villas.human``: one line per sample, ``SEC.NSEC(SEQUENCE)`` then a tab and each value, a
  newline at the end (floats as the shortest text that reads back to the same float64, integers
  in decimal).  Text, so it is written and parsed in Python (it allocates per datagram).

A datagram is accepted whole or dropped whole: one bad sample makes it malformed, with the
reason of the first problem found (``codec.REASONS``).
"""

from __future__ import annotations

import math
import re
import sys

import numpy as np

from ironbird.core.jit import kernel
from ironbird.link import codec as C

FORMATS = ("villas.binary", "protobuf", "villas.human")
BINARY, PROTOBUF, HUMAN = FORMATS
FORMAT_CODES = {f: i for i, f in enumerate(FORMATS)}
F_BINARY, F_PROTOBUF, F_HUMAN = 0, 1, 2

#: samples one datagram may carry (received or sent); more is malformed ("vectorize")
MAX_SAMPLES = 64
#: the largest UDP payload over IPv4 (65535 - 8 UDP - 20 IP header bytes)
MAX_DATAGRAM = 65507

_LITTLE = sys.byteorder == "little"

# protobuf: Sample.Type
PB_DATA, PB_START, PB_STOP = 1, 2, 3
# wire types
_WT_VARINT, _WT_I64, _WT_LEN, _WT_I32 = 0, 1, 2, 5


def max_sample_bytes(fmt: str, n: int) -> int:
    """An upper bound of one sample of ``n`` values in ``fmt``, in bytes."""
    if fmt == BINARY:
        return C.frame_bytes(n)
    if fmt == PROTOBUF:
        # type 2, sequence 1 + 10, ts_origin 2 + 12, new_frame 2; per value tag 2 + len 1 + 11
        body = 2 + 11 + 14 + 2 + 14 * n
        return 1 + 3 + body
    # "SEC.NNNNNNNNN(SEQ)" <= 10 + 1 + 9 + 22; per value a tab and <= 24 characters; the newline
    return 42 + 25 * n + 1


def max_vectorize(fmt: str, n: int) -> int:
    """The most samples of ``n`` values one datagram can carry in ``fmt`` (at most MAX_SAMPLES)."""
    return max(0, min(MAX_SAMPLES, MAX_DATAGRAM // max_sample_bytes(fmt, n)))


# ---- villas.binary, several messages per datagram ---------------------------------------------------------
@kernel
def decode_binary(b, nbytes, n_expected, types, vals, meta, scratch, want_source):
    """Messages back to back in b[0:nbytes] into vals[j], meta[j]; returns (reason, samples)."""
    off = 0
    m = 0
    cap = vals.shape[0]
    while True:
        rem = nbytes - off
        if rem < C.HEADER_BYTES:
            return C.R_SIZE, m
        if m >= cap:
            return C.R_VECTORIZE, m
        count = (np.int64(b[off + 2]) << 8) | np.int64(b[off + 3])
        size = C.HEADER_BYTES + 4 * count
        r = C.decode_frame(b[off:], min(size, rem), n_expected, types, vals[m], meta[m], scratch, want_source)
        if r != C.OK:
            return r, m
        m += 1
        off += size
        if off == nbytes:
            return C.OK, m


@kernel
def encode_binary(b, vals, meta, m, types, n, scratch, source):
    """m messages (vals[j], meta[j]'s sequence and timestamp) back to back; returns the size."""
    off = 0
    for j in range(m):
        off += C.encode_frame(
            b[off:],
            vals[j],
            types,
            n,
            scratch,
            C.TYPE_DATA,
            source,
            meta[j, C.M_SEQ],
            meta[j, C.M_SEC],
            meta[j, C.M_NSEC],
        )
    return off


# ---- protobuf ------------------------------------------------------------------------------------------
@kernel
def _varint_len(x):
    """Bytes of the varint of int64 x (negative: its two's complement, 10 bytes)."""
    if x < 0:
        return 10
    n = 1
    while x >= 128:
        x >>= 7
        n += 1
    return n


@kernel
def _put_varint(b, o, x):
    if x < 0:
        for i in range(9):
            b[o + i] = ((x >> (7 * i)) & 0x7F) | 0x80
        b[o + 9] = 1
        return o + 10
    while x >= 128:
        b[o] = (x & 0x7F) | 0x80
        x >>= 7
        o += 1
    b[o] = x
    return o + 1


@kernel
def _get_varint(b, o, end, out):
    """The varint at b[o:end] into out[0] (int64, two's complement); returns the next offset,
    -1 when it runs past ``end`` or is longer than 10 bytes."""
    v = np.int64(0)
    shift = 0
    while True:
        if o >= end or shift > 63:
            return -1
        c = np.int64(b[o])
        o += 1
        v |= (c & 0x7F) << shift
        if c < 128:
            out[0] = v
            return o
        shift += 7


@kernel
def _get_tag(b, o, end, tmp):
    """A field's tag (field number << 3 | wire type) into tmp[0]; -1 when it does not parse or
    is not a valid tag (field number 0, or above 2**29 - 1), as the protobuf library rejects."""
    o = _get_varint(b, o, end, tmp)
    if o < 0 or tmp[0] < 8 or tmp[0] > 0xFFFFFFFF:
        return -1
    return o


@kernel
def _put_f64(b, o, x, scratch):
    d = scratch.view(np.float64)
    d[0] = x
    for i in range(8):
        b[o + i] = scratch[i] if _LITTLE else scratch[7 - i]
    return o + 8


@kernel
def _get_f64(b, o, scratch):
    for i in range(8):
        scratch[i] = b[o + i] if _LITTLE else b[o + 7 - i]
    return scratch.view(np.float64)[0]


@kernel
def _skip(b, o, end, wt, tmp):
    """Skip an unknown field's value of wire type ``wt`` at b[o:]; -1 when it cannot."""
    if wt == _WT_VARINT:
        return _get_varint(b, o, end, tmp)
    if wt == _WT_I64:
        return o + 8 if o + 8 <= end else -1
    if wt == _WT_I32:
        return o + 4 if o + 4 <= end else -1
    if wt == _WT_LEN:
        o = _get_varint(b, o, end, tmp)
        if o < 0 or tmp[0] < 0 or tmp[0] > end - o:  # no overflow of o + length
            return -1
        return o + tmp[0]
    return -1  # groups (3, 4) and 6, 7: not in villas.proto


@kernel
def _pb_value(b, o, end, typ, tmp, scratch, out, j):
    """One Value message b[o:end] into out[j] for a slot of type ``typ``: reason code."""
    kind = -1
    v = 0.0
    while o < end:
        o = _get_tag(b, o, end, tmp)
        if o < 0:
            return C.R_ENCODING
        field = tmp[0] >> 3
        wt = tmp[0] & 7
        if field == 1 and wt == _WT_I64:
            if o + 8 > end:
                return C.R_ENCODING
            v = _get_f64(b, o, scratch)
            o += 8
            kind = 1
        elif (field == 2 or field == 3) and wt == _WT_VARINT:
            o = _get_varint(b, o, end, tmp)
            if o < 0:
                return C.R_ENCODING
            v = np.float64(tmp[0]) if field == 2 else (1.0 if tmp[0] != 0 else 0.0)
            kind = field
        elif field == 4:
            o = _skip(b, o, end, wt, tmp)
            if o < 0:
                return C.R_ENCODING
            kind = 4  # complex: no ICD slot takes one
        else:
            o = _skip(b, o, end, wt, tmp)
            if o < 0:
                return C.R_ENCODING
    if typ == C.T_FLOAT:
        if kind != 1:
            return C.R_VALUE
        if not math.isfinite(v):
            out[j] = v
            return C.R_NONFINITE
    elif kind != 2 and kind != 3:
        return C.R_VALUE
    out[j] = v
    return C.OK


@kernel
def _pb_timestamp(b, o, end, tmp, meta):
    has_sec = False
    has_nsec = False
    while o < end:
        o = _get_tag(b, o, end, tmp)
        if o < 0:
            return C.R_ENCODING
        field = tmp[0] >> 3
        wt = tmp[0] & 7
        if (field == 1 or field == 2) and wt == _WT_VARINT:
            o = _get_varint(b, o, end, tmp)
            if o < 0:
                return C.R_ENCODING
            if field == 1:
                meta[C.M_SEC] = tmp[0] & 0xFFFFFFFF
                has_sec = True
            else:
                meta[C.M_NSEC] = tmp[0] & 0xFFFFFFFF
                has_nsec = True
        else:
            o = _skip(b, o, end, wt, tmp)
            if o < 0:
                return C.R_ENCODING
    if not (has_sec and has_nsec):
        return C.R_ENCODING  # required fields
    if meta[C.M_NSEC] >= 1000000000:
        return C.R_TIMESTAMP
    return C.OK


@kernel
def _pb_sample(b, o, end, n_expected, types, out, meta, tmp, scratch):
    """One Sample message b[o:end]: values into out, sequence/timestamp into meta; reason."""
    meta[C.M_SEQ] = 0  # absent: 0 (villas-node's Python encoder leaves a 0 out)
    meta[C.M_SEC] = 0
    meta[C.M_NSEC] = 0
    meta[C.M_SOURCE] = 0
    meta[C.M_VERSION] = 0
    meta[C.M_TYPE] = -1
    count = 0
    first_bad = C.OK
    while o < end:
        o = _get_tag(b, o, end, tmp)
        if o < 0:
            return C.R_ENCODING
        field = tmp[0] >> 3
        wt = tmp[0] & 7
        if wt == _WT_LEN and (field == 3 or field == 100):
            o = _get_varint(b, o, end, tmp)
            ln = tmp[0]
            if o < 0 or ln < 0 or ln > end - o:
                return C.R_ENCODING
            if field == 3:
                r = _pb_timestamp(b, o, o + ln, tmp, meta)
                if r != C.OK:
                    return r
            else:
                if count < n_expected:
                    r = _pb_value(b, o, o + ln, types[count], tmp, scratch, out, count)
                    if r != C.OK and first_bad == C.OK:
                        first_bad = r
                count += 1
            o += ln
        elif wt == _WT_VARINT and (field == 1 or field == 2 or field == 5):
            o = _get_varint(b, o, end, tmp)
            if o < 0:
                return C.R_ENCODING
            if field == 1:
                meta[C.M_TYPE] = tmp[0]
            elif field == 2:
                meta[C.M_SEQ] = tmp[0] & 0xFFFFFFFF
        else:
            o = _skip(b, o, end, wt, tmp)
            if o < 0:
                return C.R_ENCODING
    meta[C.M_COUNT] = count
    if meta[C.M_TYPE] == -1:
        return C.R_ENCODING  # the required type is missing
    if meta[C.M_TYPE] != PB_DATA:
        return C.R_TYPE
    if count != n_expected:
        return C.R_COUNT
    return first_bad


@kernel
def decode_protobuf(b, nbytes, n_expected, types, vals, meta, scratch, tmp):
    """A ``Message`` in b[0:nbytes]: its samples into vals[j], meta[j]; (reason, samples)."""
    o = 0
    m = 0
    cap = vals.shape[0]
    while o < nbytes:
        o = _get_tag(b, o, nbytes, tmp)
        if o < 0:
            return C.R_ENCODING, m
        field = tmp[0] >> 3
        wt = tmp[0] & 7
        if field == 1 and wt == _WT_LEN:
            o = _get_varint(b, o, nbytes, tmp)
            ln = tmp[0]
            if o < 0 or ln < 0 or ln > nbytes - o:
                return C.R_ENCODING, m
            if m >= cap:
                return C.R_VECTORIZE, m
            r = _pb_sample(b, o, o + ln, n_expected, types, vals[m], meta[m], tmp, scratch)
            if r != C.OK:
                return r, m
            m += 1
            o += ln
        else:
            o = _skip(b, o, nbytes, wt, tmp)
            if o < 0:
                return C.R_ENCODING, m
    if m == 0:
        return C.R_SIZE, 0  # no sample
    return C.OK, m


@kernel
def _pb_int(v):
    """The int64 an integer slot sends: the nearest integer (0 when not finite or out of range)."""
    if not math.isfinite(v) or v >= 9.2e18 or v <= -9.2e18:
        return np.int64(0)
    return np.int64(round(v))


@kernel
def _pb_value_len(v, typ):
    if typ == C.T_FLOAT:
        return 9
    return 1 + _varint_len(_pb_int(v))


@kernel
def _pb_ts_len(sec, nsec):
    return 2 + _varint_len(sec) + _varint_len(nsec)


@kernel
def _pb_sample_len(vals, types, n, seq, sec, nsec):
    ln = 2  # type = DATA
    if seq != 0:
        ln += 1 + _varint_len(seq)
    t = _pb_ts_len(sec, nsec)
    ln += 1 + _varint_len(t) + t
    ln += 2  # new_frame = false
    for i in range(n):
        vl = _pb_value_len(vals[i], types[i])
        ln += 2 + _varint_len(vl) + vl
    return ln


@kernel
def encode_protobuf(b, vals, meta, m, types, n, scratch):
    """A ``Message`` of m samples; fields in villas-node's order and presence; returns its size."""
    o = 0
    for j in range(m):
        seq = meta[j, C.M_SEQ] & 0xFFFFFFFF
        sec = meta[j, C.M_SEC] & 0xFFFFFFFF
        nsec = meta[j, C.M_NSEC] & 0xFFFFFFFF
        row = vals[j]
        b[o] = 0x0A  # Message.samples (1, LEN)
        o = _put_varint(b, o + 1, _pb_sample_len(row, types, n, seq, sec, nsec))
        b[o] = 0x08  # type (1, VARINT) = DATA
        b[o + 1] = PB_DATA
        o += 2
        if seq != 0:
            b[o] = 0x10  # sequence (2, VARINT)
            o = _put_varint(b, o + 1, seq)
        b[o] = 0x1A  # ts_origin (3, LEN)
        o = _put_varint(b, o + 1, _pb_ts_len(sec, nsec))
        b[o] = 0x08
        o = _put_varint(b, o + 1, sec)
        b[o] = 0x10
        o = _put_varint(b, o + 1, nsec)
        b[o] = 0x28  # new_frame (5, VARINT) = false
        b[o + 1] = 0
        o += 2
        for i in range(n):
            b[o] = 0xA2  # values (100, LEN): tag 802 as a varint
            b[o + 1] = 0x06
            o += 2
            if types[i] == C.T_FLOAT:
                b[o] = 9
                b[o + 1] = 0x09  # f (1, I64)
                o = _put_f64(b, o + 2, row[i], scratch)
            else:
                iv = _pb_int(row[i])
                o = _put_varint(b, o, 1 + _varint_len(iv))
                b[o] = 0x10  # i (2, VARINT)
                o = _put_varint(b, o + 1, iv)
    return o


# ---- villas.human ------------------------------------------------------------------------------------------
_HUMAN_HEADER = re.compile(r"(\d+)(?:\.(\d+))?([-+]\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)?(?:\((\d+)\))?(F)?$")
_INT_TEXT = re.compile(r"[-+]?\d+$")


def human_lines(vals, meta, m, int_mask) -> str:
    """m samples as villas.human lines."""
    lines = []
    for j in range(m):
        row = vals[j].tolist()
        parts = [
            f"{int(meta[j, C.M_SEC]) & 0xFFFFFFFF}.{int(meta[j, C.M_NSEC]) & 0xFFFFFFFF:09d}"
            f"({int(meta[j, C.M_SEQ]) & 0xFFFFFFFF})"
        ]
        for v, is_int in zip(row, int_mask):
            if is_int:
                parts.append(str(int(_pb_int(v))))
            else:
                parts.append(repr(float(v)))
        lines.append("\t".join(parts) + "\n")
    return "".join(lines)


def decode_human(data, n_expected, types, vals, meta) -> tuple[int, int]:
    """villas.human text (one sample a line, ``#`` lines skipped) into vals[j], meta[j]."""
    try:
        text = bytes(data).decode("ascii")
    except UnicodeDecodeError:
        return C.R_ENCODING, 0
    m = 0
    cap = vals.shape[0]
    for line in text.split("\n"):
        line = line.rstrip("\r")
        if not line or line.startswith("#"):
            continue
        if m >= cap:
            return C.R_VECTORIZE, m
        fields = line.split("\t")
        h = _HUMAN_HEADER.match(fields[0])
        if h is None:
            return C.R_ENCODING, m
        sec = int(h.group(1))
        nsec = int(h.group(2).ljust(9, "0")) if h.group(2) else 0  # a fraction of a second
        if h.group(2) and len(h.group(2)) > 9:
            return C.R_TIMESTAMP, m
        if sec >= 2**32:
            return C.R_TIMESTAMP, m
        row = meta[m]
        row[C.M_SEC] = sec
        row[C.M_NSEC] = nsec
        row[C.M_SEQ] = int(h.group(4)) & 0xFFFFFFFF if h.group(4) else 0
        row[C.M_COUNT] = len(fields) - 1
        row[C.M_TYPE] = C.TYPE_DATA
        if len(fields) - 1 != n_expected:
            return C.R_COUNT, m
        out = vals[m]
        for i in range(n_expected):
            t = fields[i + 1].strip()
            if types[i] == C.T_FLOAT:
                try:
                    v = float(t)
                except ValueError:
                    return C.R_VALUE, m
                if not math.isfinite(v):
                    return C.R_NONFINITE, m
            else:
                if not _INT_TEXT.match(t):
                    return C.R_VALUE, m
                v = float(int(t))
            out[i] = v
        m += 1
    if m == 0:
        return C.R_SIZE, 0
    return C.OK, m


# ---- the codec the server and the peer use ----------------------------------------------------------------
class Codec:
    """One direction of the link in one format: preallocated sample rows, a datagram buffer.

    Sending: write a sample's values into ``row()`` (or pass them), then :meth:`queue` it with its
    sequence number and time stamp; every ``vectorize`` samples it returns the datagram to send
    (a memoryview of ``buffer``), else None.  Receiving: ``recvfrom_into(codec.view)`` then
    :meth:`decode` (reason, samples): the samples in ``vals[:m]``, their header fields in
    ``meta[:m]`` (``codec.M_*`` columns).
    """

    def __init__(self, fmt: str, types, vectorize: int = 1, source_index: int = 0):
        if fmt not in FORMAT_CODES:
            raise ValueError(f"wire format {fmt!r}: allowed {', '.join(FORMATS)}")
        self.format = fmt
        self.code = FORMAT_CODES[fmt]
        self.types = C.type_codes(types)
        self.n = int(self.types.size)
        if self.n > C.MAX_VALUES:
            raise ValueError(f"{self.n} values: a sample carries at most {C.MAX_VALUES}")
        self.vectorize = int(vectorize)
        limit = max_vectorize(fmt, self.n)
        if not 1 <= self.vectorize <= limit:
            raise ValueError(
                f"vectorize {self.vectorize}: {fmt} datagrams of {self.n} values carry 1 .. {limit} samples"
            )
        self.source_index = int(source_index)
        self.buffer = bytearray(C.RX_BUFFER_BYTES)
        self.view = memoryview(self.buffer)
        self.u8 = np.frombuffer(self.buffer, dtype=np.uint8)
        self.vals = np.zeros((MAX_SAMPLES, self.n))
        self.meta = np.zeros((MAX_SAMPLES, C.N_META), dtype=np.int64)
        self.queued = 0
        self.nbytes = 0
        self._scratch = np.zeros(8, dtype=np.uint8)
        self._scratch4 = np.zeros(4, dtype=np.uint8)
        self._tmp = np.zeros(1, dtype=np.int64)
        self._int_mask = [bool(t == C.T_INT) for t in self.types]

    def row(self) -> np.ndarray:
        """The values of the next sample to queue (write into it)."""
        return self.vals[self.queued]

    def queue(self, sequence: int, sec: int, nsec: int, values=None):
        """Queue the next sample; the datagram (memoryview) once ``vectorize`` are queued."""
        j = self.queued
        if values is not None:
            self.vals[j] = values
        mrow = self.meta[j]
        mrow[C.M_SEQ] = sequence & 0xFFFFFFFF
        mrow[C.M_SEC] = sec
        mrow[C.M_NSEC] = nsec
        self.queued = j + 1
        if self.queued < self.vectorize:
            return None
        return self.flush()

    def flush(self):
        """The datagram of the samples queued so far (None when none is)."""
        m = self.queued
        if m == 0:
            return None
        self.queued = 0
        self.nbytes = self.encode(m)
        return self.view[: self.nbytes]

    def encode(self, m: int) -> int:
        """vals[:m], meta[:m] into the buffer; its size in bytes."""
        if self.code == F_BINARY:
            return int(
                encode_binary(
                    self.u8, self.vals, self.meta, m, self.types, self.n, self._scratch4, self.source_index
                )
            )
        if self.code == F_PROTOBUF:
            return int(encode_protobuf(self.u8, self.vals, self.meta, m, self.types, self.n, self._scratch))
        data = human_lines(self.vals, self.meta, m, self._int_mask).encode("ascii")
        self.buffer[: len(data)] = data
        return len(data)

    def encode_bytes(self, samples) -> bytes:
        """[(sequence, sec, nsec, values), ...] as one datagram (convenience; allocates)."""
        for j, (seq, sec, nsec, values) in enumerate(samples):
            self.vals[j] = values
            self.meta[j, C.M_SEQ] = seq & 0xFFFFFFFF
            self.meta[j, C.M_SEC] = sec
            self.meta[j, C.M_NSEC] = nsec
        return bytes(self.view[: self.encode(len(samples))])

    def decode(self, data_or_nbytes, want_source: int = -1) -> tuple[int, int]:
        """(OK or an R_* reason, samples decoded) of a datagram: in ``buffer[:nbytes]`` or given."""
        if isinstance(data_or_nbytes, (int, np.integer)):
            nbytes = int(data_or_nbytes)
        else:
            data = memoryview(data_or_nbytes).cast("B")
            nbytes = data.nbytes
            if nbytes > len(self.buffer):
                return C.R_SIZE, 0
            self.view[:nbytes] = data
        if self.code == F_BINARY:
            r, m = decode_binary(
                self.u8, nbytes, self.n, self.types, self.vals, self.meta, self._scratch4, want_source
            )
        elif self.code == F_PROTOBUF:
            r, m = decode_protobuf(
                self.u8, nbytes, self.n, self.types, self.vals, self.meta, self._scratch, self._tmp
            )
        else:
            r, m = decode_human(self.view[:nbytes], self.n, self.types, self.vals, self.meta)
        return int(r), int(m)


def decode_samples(fmt: str, data, types) -> list[tuple[int, int, int, np.ndarray]]:
    """[(sequence, sec, nsec, float64 values), ...] of one datagram; FrameError when malformed."""
    c = Codec(fmt, types)
    r, m = c.decode(data)
    if r != C.OK:
        raise C.FrameError(C.REASONS[r], fmt=fmt)
    return [
        (int(c.meta[j, C.M_SEQ]), int(c.meta[j, C.M_SEC]), int(c.meta[j, C.M_NSEC]), c.vals[j].copy())
        for j in range(m)
    ]


def encode_samples(fmt: str, samples, types, source_index: int = 0) -> bytes:
    """[(sequence, sec, nsec, values), ...] as one datagram of ``fmt``."""
    return Codec(fmt, types, source_index=source_index).encode_bytes(samples)


def warm(formats=(BINARY, PROTOBUF)) -> None:
    """Compile (or load from the cache) the kernels of these formats (villas.human has none)."""
    C.warm()
    for fmt in formats:
        if fmt == HUMAN:
            continue
        c = Codec(fmt, ["float", "integer"])
        d = c.encode_bytes([(1, 2, 3, (1.0, 2.0))])
        c.decode(d)
