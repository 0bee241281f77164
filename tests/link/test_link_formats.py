"""The wire formats against VILLASnode's own Python encoders and decoders (the ``villas-node``
package: ``villas.node.formats.Protobuf`` on VILLASnode's villas.proto, ``VillasHuman``), several
samples per datagram, and every rejection reason of the protobuf and villas.human decoders."""

import math
import struct

import numpy as np
import pytest

from ironbird.link import codec as C
from ironbird.link import formats as FM

vn_formats = pytest.importorskip("villas.node.formats", reason="villas-node (the test extra) not installed")
vn_sample = pytest.importorskip("villas.node.sample")
pb = pytest.importorskip("villas.node.villas_pb2")

TYPES = ["float", "integer", "float", "float", "integer", "integer", "float"]


def _random_samples(rng, m, types=TYPES):
    """m samples: float64 values of every magnitude, integers over 0 .. 2**32 and some negative."""
    out = []
    for j in range(m):
        vals = []
        for t in types:
            if t == "float":
                vals.append(float(rng.choice([0.0, -0.0, 1.0 / 3.0, 1e-300, -2.5e300])) * rng.normal())
            else:
                vals.append(int(rng.choice([0, 1, 255, 2**31 - 1, 2**32 - 1, -1, -(2**31)])))
        seq = int(rng.integers(0, 2**32)) if j else 0  # 0: a field villas-node leaves out
        out.append((seq, int(rng.integers(0, 2**32)), int(rng.integers(0, 10**9)), vals))
    return out


def _vn(samples):
    return [
        vn_sample.Sample(ts_origin=vn_sample.Timestamp(sec, nsec), sequence=seq, data=list(vals))
        for seq, sec, nsec, vals in samples
    ]


def _same(ours, samples):
    assert len(ours) == len(samples)
    for (seq, sec, nsec, vals), (s2, sec2, nsec2, v2) in zip(samples, ours):
        assert (seq, sec, nsec) == (s2, sec2, nsec2)
        assert np.array_equal(np.asarray(vals, dtype=np.float64), v2)  # float64 exactly


@pytest.mark.parametrize("m", [1, 2, 7, FM.MAX_SAMPLES])
def test_protobuf_bytes_equal_villas_node_and_read_back_both_ways(m):
    rng = np.random.default_rng(m)
    samples = _random_samples(rng, m)
    ours = FM.encode_samples(FM.PROTOBUF, samples, TYPES)
    theirs = vn_formats.Protobuf().dumpb(_vn(samples))
    assert ours == theirs  # the same bytes: field order, presence, varints, doubles
    back = vn_formats.Protobuf().loadb(ours)
    for (seq, sec, nsec, vals), smp in zip(samples, back):
        assert smp.data == vals and [type(v) for v in smp.data] == [type(v) for v in vals]
        assert (smp.ts_origin.seconds, smp.ts_origin.nanoseconds) == (sec, nsec)
        assert (smp.sequence or 0) == seq
    _same(FM.decode_samples(FM.PROTOBUF, theirs, TYPES), samples)


def test_protobuf_reads_what_villasnode_may_add_or_reorder():
    """ts_received, new_frame, booleans in integer slots, unknown fields, fields out of order."""
    s = pb.Sample()
    s.values.add().f = 0.25
    s.values.add().b = True
    s.new_frame = True
    s.ts_received.sec, s.ts_received.nsec = 5, 6
    s.ts_origin.sec, s.ts_origin.nsec = 7, 8
    s.sequence = 2**40 + 9  # uint64 in villas.proto: ironbird keeps the low 32 bits
    s.type = pb.Sample.Type.DATA
    body = s.SerializeToString()
    unknown = b"\x38\x05" + b"\x45" + struct.pack("<f", 1.0) + b"\x49" + bytes(8) + b"\x52\x02ab"
    msg = b"\x0a" + bytes([len(body) + len(unknown)]) + unknown + body  # unknown fields first
    ((seq, sec, nsec, vals),) = FM.decode_samples(FM.PROTOBUF, msg, ["float", "integer"])
    assert (seq, sec, nsec) == (9, 7, 8) and list(vals) == [0.25, 1.0]
    # an unknown field of the outer Message is skipped too
    assert FM.decode_samples(FM.PROTOBUF, b"\x10\x01" + msg, ["float", "integer"])[0][0] == 9


def _len_prefixed(sample_body: bytes) -> bytes:
    """A Message of one Sample with this body (shorter than 128 bytes)."""
    return b"\x0a" + bytes([len(sample_body)]) + sample_body


def _pb_message(*samples):
    m = pb.Message()
    for s in samples:
        m.samples.append(s)
    return m.SerializePartialToString()


def _pb_sample(values=(("f", 1.0), ("i", 2)), typ=pb.Sample.Type.DATA, sec=1, nsec=2):
    s = pb.Sample()
    if typ is not None:
        s.type = typ
    s.sequence = 3
    s.ts_origin.sec, s.ts_origin.nsec = sec, nsec
    for kind, v in values:
        val = s.values.add()
        if kind == "z":
            val.z.real, val.z.imag = v
        elif kind:
            setattr(val, kind, v)
    return s


@pytest.mark.parametrize(
    "data, reason",
    [
        (lambda: _pb_message(_pb_sample(typ=pb.Sample.Type.START)), "type"),
        (lambda: _pb_message(_pb_sample(typ=pb.Sample.Type.STOP)), "type"),
        (lambda: _pb_message(_pb_sample(typ=None)), "encoding"),  # the required type missing
        (lambda: _pb_message(_pb_sample(values=(("f", 1.0),))), "count"),
        (lambda: _pb_message(_pb_sample(values=(("f", 1.0), ("i", 2), ("f", 3.0)))), "count"),
        (lambda: _pb_message(_pb_sample(values=(("i", 1), ("i", 2)))), "value"),  # int in a float slot
        (lambda: _pb_message(_pb_sample(values=(("f", 1.0), ("f", 2.0)))), "value"),  # float in an int slot
        (lambda: _pb_message(_pb_sample(values=(("z", (1.0, 2.0)), ("i", 2)))), "value"),
        (lambda: _pb_message(_pb_sample(values=(("", 0), ("i", 2)))), "value"),  # an empty Value
        (lambda: _pb_message(_pb_sample(values=(("f", math.nan), ("i", 2)))), "nonfinite"),
        (lambda: _pb_message(_pb_sample(values=(("f", -math.inf), ("i", 2)))), "nonfinite"),
        (lambda: _pb_message(_pb_sample(nsec=10**9)), "timestamp"),
        (lambda: _pb_message(_pb_sample())[:-1], "encoding"),  # truncated
        (lambda: b"\x0a\x80", "encoding"),  # a length that never ends
        (lambda: b"\x0b\x00", "encoding"),  # a group: not in villas.proto
        # lengths near 2**63 (a sum with the offset would overflow): sample, value, unknown field
        (lambda: b"\x0a" + b"\xff" * 8 + b"\x7f" + bytes(16), "encoding"),
        (lambda: _len_prefixed(b"\x08\x01\xa2\x06" + b"\xfe" * 8 + b"\x7f" + bytes(8)), "encoding"),
        (lambda: _len_prefixed(b"\x08\x01\x3a" + b"\xfd" * 8 + b"\x7f" + bytes(8)), "encoding"),
        (lambda: b"", "size"),  # no sample
        (lambda: _pb_message(*[_pb_sample()] * (FM.MAX_SAMPLES + 1)), "vectorize"),
    ],
)
def test_protobuf_rejections(data, reason):
    types = ["float", "integer"]
    good = _pb_message(_pb_sample(), _pb_sample())
    assert len(FM.decode_samples(FM.PROTOBUF, good, types)) == 2
    c = FM.Codec(FM.PROTOBUF, types)
    assert C.REASONS[c.decode(data())[0]] == reason
    with pytest.raises(C.FrameError, match=f"malformed protobuf message: {reason}"):
        FM.decode_samples(FM.PROTOBUF, data(), types)


@pytest.mark.parametrize("m", [1, 3, FM.MAX_SAMPLES])
def test_villas_human_round_trips_with_villas_node(m):
    rng = np.random.default_rng(10 + m)
    samples = _random_samples(rng, m)
    ours = FM.encode_samples(FM.HUMAN, samples, TYPES)
    vh = vn_formats.VillasHuman(
        signal_list=vn_formats.SignalList([float if t == "float" else int for t in TYPES])
    )
    back = vh.loads(ours.decode())
    for (seq, sec, nsec, vals), smp in zip(samples, back, strict=True):
        assert smp.data == vals  # float64 exactly: the shortest text that reads back the same
        assert (smp.ts_origin.seconds, smp.ts_origin.nanoseconds, smp.sequence) == (sec, nsec, seq)
    theirs = vh.dumps(_vn(samples)).encode()
    assert ours == theirs  # the same text (villas-node leaves out a ".000000000"; no nsec is 0 here)
    _same(FM.decode_samples(FM.HUMAN, theirs, TYPES), samples)


def test_villas_human_reads_offsets_new_frame_flags_and_comments():
    vh = vn_formats.VillasHuman(signal_list=vn_formats.SignalList("1f1i"))
    smp = vn_sample.Sample(
        ts_origin=vn_sample.Timestamp(100, 5),
        ts_received=vn_sample.Timestamp(101, 5),
        sequence=17,
        new_frame=True,
        data=[2.5, 3],
    )
    text = "# a comment line\n" + vh.dump_sample(smp)
    assert "+1.0(17)F" in text
    ((seq, sec, nsec, vals),) = FM.decode_samples(FM.HUMAN, text.encode(), ["float", "integer"])
    assert (seq, sec, nsec, list(vals)) == (17, 100, 5, [2.5, 3.0])
    # a fraction of a second shorter than 9 digits is a fraction, not nanoseconds
    assert FM.decode_samples(FM.HUMAN, b"100.5(1)\t1\t2\n", ["float", "integer"])[0][2] == 500_000_000


@pytest.mark.parametrize(
    "text, reason",
    [
        (b"1.000000002(3)\t1.0\n", "count"),
        (b"1.000000002(3)\t1.0\t2\t3\n", "count"),
        (b"1.000000002(3)\tone\t2\n", "value"),
        (b"1.000000002(3)\t1.0\t2.5\n", "value"),
        (b"1.000000002(3)\tnan\t2\n", "nonfinite"),
        (b"1.000000002(3)\t-inf\t2\n", "nonfinite"),
        (b"1.0000000002(3)\t1.0\t2\n", "timestamp"),
        (b"4294967296.0(3)\t1.0\t2\n", "timestamp"),
        (b"x1.000000002(3)\t1.0\t2\n", "encoding"),
        (b"1.000000002(3)\t1.0\t\xff\n", "encoding"),
        (b"", "size"),
        (b"# only a comment\n", "size"),
        (b"1(1)\t1.0\t2\n" * (FM.MAX_SAMPLES + 1), "vectorize"),
    ],
)
def test_villas_human_rejections(text, reason):
    c = FM.Codec(FM.HUMAN, ["float", "integer"])
    assert c.decode(b"1.000000002(3)\t1.0\t2\n") == (C.OK, 1)
    assert C.REASONS[c.decode(text)[0]] == reason


def test_binary_several_messages_per_datagram():
    types = ["float", "integer", "float"]
    rng = np.random.default_rng(5)
    samples = [(s, 1_700_000_000 + s, s * 7, [float(rng.normal()), s, 0.5]) for s in range(5)]
    d = FM.encode_samples(FM.BINARY, samples, types, source_index=3)
    # exactly the concatenation of single messages, as a VILLASnode socket node with vectorize 5
    assert d == b"".join(
        C.encode_numpy(v, types, s, sec, nsec, source_index=3) for s, sec, nsec, v in samples
    )
    got = FM.decode_samples(FM.BINARY, d, types)
    assert [g[:3] for g in got] == [s[:3] for s in samples]
    assert np.array_equal(got[2][3], np.float32(samples[2][3]).astype(np.float64))
    c = FM.Codec(FM.BINARY, types)
    assert C.REASONS[c.decode(d + d[:10])[0]] == "size"  # a torn last message
    assert C.REASONS[c.decode(d[:-4])[0]] == "size"
    bad = bytearray(d)
    bad[2 * 28 + 3] = 2  # the count of the third message
    assert C.REASONS[c.decode(bytes(bad))[0]] == "count"
    assert C.REASONS[c.decode(d[:28] * (FM.MAX_SAMPLES + 1))[0]] == "vectorize"
    assert c.decode(d[:28] * FM.MAX_SAMPLES) == (C.OK, FM.MAX_SAMPLES)
    assert C.REASONS[c.decode(bytes(d), want_source=4)[0]] == "source"


@pytest.mark.parametrize("fmt", FM.FORMATS)
def test_vectorized_sending_and_the_datagram_limit(fmt):
    types = ["float"] * 300 + ["integer"] * 8
    limit = FM.max_vectorize(fmt, len(types))
    assert 1 <= limit <= FM.MAX_SAMPLES
    c = FM.Codec(fmt, types, vectorize=limit)
    rng = np.random.default_rng(1)
    worst = np.concatenate([rng.normal(0, 1e-300, 300) * -1, np.full(8, 2**32 - 1)])  # longest texts
    for j in range(limit - 1):
        assert c.queue(j, 1, 2, worst) is None
    d = c.queue(limit - 1, 1, 2, worst)
    assert d is not None and len(d) <= FM.MAX_DATAGRAM and len(d) <= limit * FM.max_sample_bytes(fmt, 308)
    assert FM.Codec(fmt, types).decode(d) == (C.OK, limit)
    with pytest.raises(ValueError, match=r"carry 1 \.\."):
        FM.Codec(fmt, types, vectorize=limit + 1)


def test_protobuf_differential_fuzz_against_the_protobuf_library():
    """Random bit flips, byte changes, cuts and insertions in valid protobuf datagrams: ironbird's
    decoder always returns a verdict, and whenever it accepts a datagram, villas-node's decoder
    (the protobuf library) parses it to the same samples."""
    rng = np.random.default_rng(99)
    types = ["float", "integer", "float"]
    accepted = rejected = 0
    c = FM.Codec(FM.PROTOBUF, types)
    for trial in range(4000):
        samples = _random_samples(rng, int(rng.integers(1, 4)), types)
        b = bytearray(FM.encode_samples(FM.PROTOBUF, samples, types))
        for _ in range(int(rng.integers(1, 4))):
            kind = rng.integers(0, 4)
            i = int(rng.integers(0, len(b)))
            if kind == 0:
                b[i] ^= 1 << int(rng.integers(0, 8))
            elif kind == 1:
                b[i] = int(rng.integers(0, 256))
            elif kind == 2:
                del b[i:]
            else:
                b[i:i] = rng.bytes(int(rng.integers(1, 4)))
            if not b:
                break
        r, m = c.decode(bytes(b))
        if r != C.OK:
            rejected += 1
            continue
        accepted += 1
        theirs = vn_formats.Protobuf().loadb(bytes(b))
        assert len(theirs) == m, trial
        for j, smp in enumerate(theirs):
            assert [float(v) for v in smp.data] == list(c.vals[j]), trial
            assert (smp.sequence or 0) & 0xFFFFFFFF == c.meta[j, C.M_SEQ], trial
            ts = smp.ts_origin or vn_sample.Timestamp(0, 0)  # absent: 0 s (docs/link.md)
            assert (ts.seconds, ts.nanoseconds) == (c.meta[j, C.M_SEC], c.meta[j, C.M_NSEC]), trial
    assert accepted > 300 and rejected > 2000  # both sides exercised (measured: 524 / 3476)
