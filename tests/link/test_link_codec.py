"""villas.binary codec: bit-exact round trips for every type, the header, every rejection reason."""

import numpy as np
import pytest

from ironbird.link import codec as C


def _bits(values_f32):
    return np.asarray(values_f32, dtype=np.float32).view(np.uint32)


def test_float_round_trip_is_bit_exact_and_matches_the_numpy_reference():
    rng = np.random.default_rng(7)
    special = np.array(
        [
            0.0,
            -0.0,
            1.0,
            -1.0,
            np.finfo(np.float32).max,
            -np.finfo(np.float32).max,
            np.finfo(np.float32).tiny,
            1e-45,
            -1e-45,
            3.4e38,
            1.0 / 3.0,
        ],
        dtype=np.float32,
    )
    rand = rng.integers(0, 2**32, 1989, dtype=np.uint64).astype(np.uint32).view(np.float32)
    rand = rand[np.isfinite(rand)]
    vals32 = np.concatenate([special, rand])
    types = ["float"] * vals32.size
    f = C.Frame(types)
    f.values[:] = vals32.astype(np.float64)  # exact: every float32 is a float64
    dgram = bytes(f.encode(sequence=12345, sec=1_700_000_000, nsec=999_999_999))
    assert dgram == C.encode_numpy(vals32.astype(np.float64), types, 12345, 1_700_000_000, 999_999_999)
    # the payload is the big-endian binary32 of each value
    assert np.array_equal(np.frombuffer(dgram, ">u4", offset=16), _bits(vals32))
    g = C.Frame(types)
    assert g.decode(dgram) == C.OK
    assert np.array_equal(_bits(g.values.astype(np.float32)), _bits(vals32))
    _, ref = C.decode_numpy(dgram, types)
    assert np.array_equal(_bits(ref.astype(np.float32)), _bits(vals32))


def test_float64_is_rounded_to_nearest_binary32_like_numpy():
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 1e3, 500)
    f = C.Frame(["float"] * v.size)
    f.values[:] = v
    got = np.frombuffer(bytes(f.encode(0, 0, 0)), ">f4", offset=16)
    assert np.array_equal(_bits(got), _bits(v.astype(np.float32)))


def test_integer_round_trip_is_bit_exact_over_32_bits_read_unsigned_like_villasnode():
    rng = np.random.default_rng(11)
    ints = np.concatenate(
        [[0, 1, -1, 2**31 - 1, -(2**31), 255, -256], rng.integers(-(2**31), 2**31, 1993)]
    ).astype(np.int64)
    types = ["integer"] * ints.size
    f = C.Frame(types)
    f.values[:] = ints
    dgram = bytes(f.encode(7, 8, 9))
    assert dgram == C.encode_numpy(ints, types, 7, 8, 9)
    assert np.array_equal(np.frombuffer(dgram, ">i4", offset=16), ints.astype(np.int32))
    g = C.Frame(types)
    assert g.decode(dgram) == C.OK
    # read back as VILLASnode reads them: the 32 bits as an unsigned integer (uint32_t -> int64),
    # so a negative value arrives as 2**32 + value (which is why ironbird sends none)
    assert np.array_equal(g.values, (ints % 2**32).astype(np.float64))
    assert np.array_equal(C.decode_numpy(dgram, types)[1], g.values)
    # uint32 quantities (sequence numbers) travel modulo 2**32 and come back whole
    f2 = C.Frame(["integer"])
    f2.values[0] = 2**32 - 5
    g2 = C.Frame(["integer"])
    g2.decode(f2.encode(0, 0, 0))
    assert int(g2.values[0]) == 2**32 - 5


def test_mixed_types_header_fields_and_numpy_views():
    types = ["float", "integer", "float", "integer"]
    vals = [0.5, -7, 1e-3, 123456]
    f = C.Frame(types, source_index=200)
    f.values[:] = vals
    dgram = bytes(f.encode(sequence=2**32 - 1, sec=2**32 - 1, nsec=123))
    assert dgram == C.encode_numpy(vals, types, 2**32 - 1, 2**32 - 1, 123, source_index=200)
    h = C.unpack_header(dgram)
    assert h == C.Header(
        version=2,
        type=C.TYPE_DATA,
        reserved=0,
        source_index=200,
        count=4,
        sequence=2**32 - 1,
        sec=2**32 - 1,
        nsec=123,
    )
    assert f.f4[0] == 0.5 and f.i4[1] == -7 and f.i4[3] == 123456
    header, out = C.decode(dgram, types)
    assert header.sequence == 2**32 - 1
    assert out[1] == 2**32 - 7 and out[3] == 123456 and out[0] == 0.5
    assert len(dgram) == C.frame_bytes(4) == 32


def test_hex_example_of_the_documentation():
    # docs/link.md, "Byte layout": 3 values (float 0.5, integer -1, float 1.0), sequence 42,
    # timestamp 1700000000.123456789 s, source index 0
    d = C.encode([0.5, -1, 1.0], ["float", "integer", "float"], 42, 1_700_000_000, 123_456_789)
    assert d.hex(" ", 4) == "20000003 0000002a 6553f100 075bcd15 3f000000 ffffffff 3f800000"


def _valid(n=3):
    types = ["float"] * (n - 1) + ["integer"]
    f = C.Frame(types)
    f.values[:] = np.arange(n)
    return types, bytearray(f.encode(5, 6, 7))


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda b: b[:10], "size"),
        (lambda b: b[:-4], "size"),
        (lambda b: b + b"\0\0\0\0", "size"),
        (lambda b: b[:-1], "size"),
        (lambda b: bytes([0x10 | (b[0] & 0x0F)]) + b[1:], "version"),
        (lambda b: bytes([0x30]) + b[1:], "version"),
        (lambda b: bytes([b[0] | (C.TYPE_START << 2)]) + b[1:], "type"),
        (lambda b: bytes([b[0] | (C.TYPE_STOP << 2)]) + b[1:], "type"),
        (lambda b: bytes([b[0] | 1]) + b[1:], "reserved"),
        (lambda b: b[:2] + (4).to_bytes(2, "big") + b[4:] + b"\0\0\0\0", "count"),
        (lambda b: b[:12] + (10**9).to_bytes(4, "big") + b[16:], "timestamp"),
        (lambda b: b[:16] + bytes.fromhex("7fc00000") + b[20:], "nonfinite"),
        (lambda b: b[:20] + bytes.fromhex("ff800000") + b[24:], "nonfinite"),
    ],
)
def test_every_rejection_reason(mutate, reason):
    types, good = _valid()
    g = C.Frame(types)
    assert g.decode(bytes(good)) == C.OK
    bad = bytes(mutate(bytes(good)))
    assert C.REASONS[g.decode(bad)] == reason
    with pytest.raises(C.FrameError, match=reason):
        C.decode(bad, types)


def test_source_index_filter_and_integer_slots_never_nonfinite():
    types, good = _valid()
    g = C.Frame(types)
    assert g.decode(bytes(good), want_source=0) == C.OK
    assert C.REASONS[g.decode(bytes(good), want_source=3)] == "source"
    # an integer slot with the bit pattern of a NaN float is a valid integer
    b = bytes(good[:24]) + bytes.fromhex("7fc00000")
    assert g.decode(b) == C.OK and g.values[2] == 0x7FC00000


def test_too_many_values_refused():
    with pytest.raises(ValueError, match="at most"):
        C.Frame(["float"] * (C.MAX_VALUES + 1))
    C.Frame(["float"] * C.MAX_VALUES)  # 2000 values, 8016 bytes: fine
