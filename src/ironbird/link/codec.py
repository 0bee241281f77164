"""VILLASnode binary message format (``villas.binary``): encode and decode UDP datagrams.

One datagram carries one message: a 16-byte header and ``count`` 32-bit values, every field in
network byte order (big-endian), as VILLASnode's ``struct Message`` (``villas/formats/msg_format.h``)::

    byte  0      version (bits 7..4) = 2 | type (bits 3..2) 0 data, 1 start, 2 stop | reserved (bits 1..0) = 0
    byte  1      source index (uint8)
    bytes 2-3    count: number of values (uint16)
    bytes 4-7    sequence number (uint32), +1 per message
    bytes 8-11   timestamp, seconds since the Unix epoch (uint32)
    bytes 12-15  timestamp, nanoseconds of that second (uint32, < 1e9)
    bytes 16-    count values, 4 bytes each: IEEE 754 binary32 ("float") or a 32-bit integer
                 ("integer"), as the interface control document says per index; integers are
                 sent modulo 2**32 and read unsigned, as VILLASnode reads them (its ``uint32_t``
                 widened to int64): ironbird's integer outputs are never negative

The hot path (:class:`Frame`, used by the server loop and the peer) runs in compiled kernels on
preallocated buffers: no allocation per datagram.  :func:`encode_numpy` / :func:`decode_numpy`
are the same format written with ``struct`` and ``np.frombuffer(..., '>f4' / '>i4')``: the
reference the kernels are tested against bit for bit, and a readable spec.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

import numpy as np

from ironbird.core.jit import kernel

FORMAT_NAME = "villas.binary"
HEADER_BYTES = 16
VERSION = 2
TYPE_DATA, TYPE_START, TYPE_STOP = 0, 1, 2
MAX_VALUES = 2000  # the ICD limit per direction (uint16 would allow 65535)
RX_BUFFER_BYTES = 65536  # larger than any UDP datagram: truncation cannot hide a size error

# value types (per index, from the ICD)
T_FLOAT, T_INT = 0, 1
TYPE_CODES = {"float": T_FLOAT, "integer": T_INT}
TYPE_NAMES = {T_FLOAT: "float", T_INT: "integer"}

# decode verdicts (0 = valid); the server counts each reason
OK = 0
R_SIZE, R_VERSION, R_TYPE, R_RESERVED, R_COUNT, R_SOURCE, R_TIMESTAMP, R_NONFINITE = range(1, 9)
# the other formats (formats.py): not parseable in the format (protobuf wire errors, villas.human
# syntax), a value of the wrong kind for its slot, more samples in one datagram than accepted
R_ENCODING, R_VALUE, R_VECTORIZE = range(9, 12)
REASONS = (
    "ok",
    "size",
    "version",
    "type",
    "reserved",
    "count",
    "source",
    "timestamp",
    "nonfinite",
    "encoding",
    "value",
    "vectorize",
)

# meta slots written by the decoder
M_SEQ, M_SEC, M_NSEC, M_SOURCE, M_COUNT, M_VERSION, M_TYPE = range(7)
N_META = 7

_HDR = struct.Struct(">BBHIII")


class Header(NamedTuple):
    version: int
    type: int
    reserved: int
    source_index: int
    count: int
    sequence: int
    sec: int
    nsec: int


class FrameError(ValueError):
    """A datagram that is not a valid message for the expected layout; ``reason`` names why."""

    def __init__(self, reason: str, detail: str = "", fmt: str = "villas.binary"):
        self.reason = reason
        super().__init__(f"malformed {fmt} message: {reason}" + (f" ({detail})" if detail else ""))


def frame_bytes(count: int) -> int:
    """Size in bytes of a message of ``count`` values."""
    return HEADER_BYTES + 4 * int(count)


def type_codes(types) -> np.ndarray:
    """int64 codes from names ("float"/"integer") or codes."""
    out = np.empty(len(types), dtype=np.int64)
    for i, t in enumerate(types):
        out[i] = TYPE_CODES[t] if isinstance(t, str) else int(t)
        if out[i] not in (T_FLOAT, T_INT):
            raise ValueError(f"value type {t!r} at index {i}: allowed float, integer")
    return out


# ---- compiled kernels ----------------------------------------------------------------------------
@kernel
def _put_u32(b, o, x):
    b[o] = (x >> 24) & 0xFF
    b[o + 1] = (x >> 16) & 0xFF
    b[o + 2] = (x >> 8) & 0xFF
    b[o + 3] = x & 0xFF


@kernel
def _get_u32(b, o):
    return (
        (np.int64(b[o]) << 24) | (np.int64(b[o + 1]) << 16) | (np.int64(b[o + 2]) << 8) | np.int64(b[o + 3])
    )


@kernel
def write_header(b, msg_type, source, count, seq, sec, nsec):
    """The 16 header bytes (version 2, reserved bits 0)."""
    b[0] = (VERSION << 4) | ((msg_type & 3) << 2)
    b[1] = source & 0xFF
    b[2] = (count >> 8) & 0xFF
    b[3] = count & 0xFF
    _put_u32(b, 4, seq & 0xFFFFFFFF)
    _put_u32(b, 8, sec & 0xFFFFFFFF)
    _put_u32(b, 12, nsec & 0xFFFFFFFF)


@kernel
def encode_values(b, values, types, n, scratch):
    """values[0:n] (float64) into the payload: float -> binary32 (round to nearest), integer ->
    nearest int64 taken modulo 2**32 (so uint32 quantities such as sequence numbers survive)."""
    sf = scratch.view(np.float32)
    su = scratch.view(np.uint32)
    for i in range(n):
        v = values[i]
        o = HEADER_BYTES + 4 * i
        if types[i] == T_FLOAT:
            sf[0] = v
            _put_u32(b, o, np.int64(su[0]))
        else:
            if not math.isfinite(v):
                iv = np.int64(0)
            elif v >= 9.2e18 or v <= -9.2e18:
                iv = np.int64(0)
            else:
                iv = np.int64(round(v))
            _put_u32(b, o, iv & 0xFFFFFFFF)


@kernel
def encode_frame(b, values, types, n, scratch, msg_type, source, seq, sec, nsec):
    """A whole message into b[0:16+4n]; returns its length in bytes."""
    write_header(b, msg_type, source, n, seq, sec, nsec)
    encode_values(b, values, types, n, scratch)
    return HEADER_BYTES + 4 * n


@kernel
def decode_frame(b, nbytes, n_expected, types, out, meta, scratch, want_source):
    """Check a received datagram b[0:nbytes] against the expected layout and decode its values
    into out[0:n] (float64; integers as unsigned uint32, as VILLASnode reads them).  Returns OK
    or the first R_* reason found (in the order size < 16, version, type, reserved, count, size,
    source, timestamp, non-finite).
    ``meta`` gets sequence, seconds, nanoseconds, source index, count, version, type.
    ``want_source`` < 0 accepts any source index."""
    if nbytes < HEADER_BYTES:
        return R_SIZE
    b0 = np.int64(b[0])
    meta[M_VERSION] = b0 >> 4
    meta[M_TYPE] = (b0 >> 2) & 3
    meta[M_SOURCE] = np.int64(b[1])
    meta[M_COUNT] = (np.int64(b[2]) << 8) | np.int64(b[3])
    meta[M_SEQ] = _get_u32(b, 4)
    meta[M_SEC] = _get_u32(b, 8)
    meta[M_NSEC] = _get_u32(b, 12)
    if meta[M_VERSION] != VERSION:
        return R_VERSION
    if meta[M_TYPE] != TYPE_DATA:
        return R_TYPE
    if (b0 & 3) != 0:
        return R_RESERVED
    if meta[M_COUNT] != n_expected:
        return R_COUNT
    if nbytes != HEADER_BYTES + 4 * n_expected:
        return R_SIZE
    if want_source >= 0 and meta[M_SOURCE] != want_source:
        return R_SOURCE
    if meta[M_NSEC] >= 1000000000:
        return R_TIMESTAMP
    sf = scratch.view(np.float32)
    su = scratch.view(np.uint32)
    bad = False
    for i in range(n_expected):
        x = _get_u32(b, HEADER_BYTES + 4 * i)
        if types[i] == T_FLOAT:
            su[0] = np.uint32(x)
            v = np.float64(sf[0])
            if not math.isfinite(v):
                bad = True
            out[i] = v
        else:
            out[i] = np.float64(x)  # unsigned, as VILLASnode reads it (uint32_t widened to int64)
    if bad:
        return R_NONFINITE
    return OK


# ---- Python API ----------------------------------------------------------------------------------
class Frame:
    """A preallocated message of ``len(types)`` values: ``values`` (float64) in, datagram out, and
    back.  Nothing is allocated per call beyond Python's own small objects.

    >>> f = Frame(["float", "integer"])
    >>> f.values[:] = (0.25, 7)
    >>> dgram = f.encode(sequence=1, sec=0, nsec=0)      # memoryview of f.buffer
    >>> g = Frame(["float", "integer"]); g.decode(dgram)
    0
    """

    def __init__(self, types, source_index: int = 0):
        self.types = type_codes(types)
        self.n = int(self.types.size)
        if self.n > MAX_VALUES:
            raise ValueError(f"{self.n} values: a frame carries at most {MAX_VALUES}")
        self.nbytes = frame_bytes(self.n)
        self.source_index = int(source_index)
        self.buffer = bytearray(max(self.nbytes, RX_BUFFER_BYTES))
        self.view = memoryview(self.buffer)
        self.datagram = self.view[: self.nbytes]
        self.u8 = np.frombuffer(self.buffer, dtype=np.uint8)
        self.values = np.zeros(self.n)
        self.meta = np.zeros(N_META, dtype=np.int64)
        self._scratch = np.zeros(4, dtype=np.uint8)
        # big-endian views of the payload, for inspection (the wire format, as numpy sees it)
        self.f4 = np.frombuffer(self.buffer, dtype=">f4", count=self.n, offset=HEADER_BYTES)
        self.i4 = np.frombuffer(self.buffer, dtype=">i4", count=self.n, offset=HEADER_BYTES)

    # sending
    def encode(self, sequence: int, sec: int, nsec: int, msg_type: int = TYPE_DATA) -> memoryview:
        encode_frame(
            self.u8,
            self.values,
            self.types,
            self.n,
            self._scratch,
            msg_type,
            self.source_index,
            sequence,
            sec,
            nsec,
        )
        return self.datagram

    # receiving: into self.buffer (recv_into(frame.view)) then decode(nbytes), or decode(bytes)
    def decode(self, data_or_nbytes, want_source: int = -1) -> int:
        """OK (0) or an R_* reason; values and meta are filled as far as the checks went."""
        if isinstance(data_or_nbytes, (int, np.integer)):
            nbytes = int(data_or_nbytes)
        else:
            data = memoryview(data_or_nbytes).cast("B")
            nbytes = data.nbytes
            if nbytes > len(self.buffer):
                return R_SIZE
            self.view[:nbytes] = data
        return decode_frame(
            self.u8, nbytes, self.n, self.types, self.values, self.meta, self._scratch, want_source
        )

    @property
    def sequence(self) -> int:
        return int(self.meta[M_SEQ])

    @property
    def timestamp_ns(self) -> int:
        return int(self.meta[M_SEC]) * 1_000_000_000 + int(self.meta[M_NSEC])


def encode(
    values,
    types,
    sequence: int,
    sec: int = 0,
    nsec: int = 0,
    source_index: int = 0,
    msg_type: int = TYPE_DATA,
) -> bytes:
    """One message as bytes (convenience; allocates)."""
    f = Frame(types, source_index)
    f.values[:] = values
    return bytes(f.encode(sequence, sec, nsec, msg_type))


def decode(data, types, want_source: int = -1) -> tuple[Header, np.ndarray]:
    """(header, float64 values) of one message; FrameError when it is not valid for ``types``."""
    f = Frame(types)
    r = f.decode(data, want_source)
    if r != OK:
        raise FrameError(REASONS[r])
    return unpack_header(data), f.values.copy()


def unpack_header(data) -> Header:
    """The header fields of a datagram (no checks beyond its length)."""
    mv = memoryview(data).cast("B")
    if mv.nbytes < HEADER_BYTES:
        raise FrameError("size", f"{mv.nbytes} bytes, the header alone is {HEADER_BYTES}")
    b0, src, count, seq, sec, nsec = _HDR.unpack_from(mv, 0)
    return Header(b0 >> 4, (b0 >> 2) & 3, b0 & 3, src, count, seq, sec, nsec)


# ---- the numpy/struct reference ---------------------------------------------------------------------
def encode_numpy(
    values,
    types,
    sequence: int,
    sec: int = 0,
    nsec: int = 0,
    source_index: int = 0,
    msg_type: int = TYPE_DATA,
) -> bytes:
    """The same message as :func:`encode`, written with struct and '>f4'/'>i4' arrays."""
    codes = type_codes(types)
    v = np.asarray(values, dtype=np.float64)
    n = codes.size
    buf = bytearray(frame_bytes(n))
    _HDR.pack_into(
        buf,
        0,
        (VERSION << 4) | ((msg_type & 3) << 2),
        source_index & 0xFF,
        n,
        sequence & 0xFFFFFFFF,
        sec & 0xFFFFFFFF,
        nsec & 0xFFFFFFFF,
    )
    f4 = np.frombuffer(buf, dtype=">f4", count=n, offset=HEADER_BYTES)
    u4 = np.frombuffer(buf, dtype=">u4", count=n, offset=HEADER_BYTES)
    fl = codes == T_FLOAT
    f4[fl] = v[fl].astype(np.float32)
    ints = np.rint(v[~fl]).astype(np.int64) & 0xFFFFFFFF
    u4[~fl] = ints.astype(np.uint32)
    return bytes(buf)


def decode_numpy(data, types) -> tuple[Header, np.ndarray]:
    """Reference decoder: header by struct, payload by '>f4' / '>u4' views (no validation)."""
    codes = type_codes(types)
    hdr = unpack_header(data)
    n = codes.size
    f4 = np.frombuffer(data, dtype=">f4", count=n, offset=HEADER_BYTES)
    u4 = np.frombuffer(data, dtype=">u4", count=n, offset=HEADER_BYTES)
    fl = codes == T_FLOAT
    out = np.empty(n)
    out[fl] = f4[fl]
    out[~fl] = u4[~fl]
    return hdr, out


def warm() -> None:
    """Compile (or load from the cache) every kernel of this module."""
    f = Frame(["float", "integer"])
    f.values[:] = (1.0, 2.0)
    g = Frame(["float", "integer"])
    g.decode(f.encode(1, 2, 3))
