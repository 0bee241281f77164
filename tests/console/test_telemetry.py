"""The loop's side of the console (rt.telemetry): the ring carries every frame exactly, the
publisher changes nothing in the models, the mailbox's commands are validated again in the loop
(refused ones are counted and never reach a model), accepted ones are applied as scheduled.

Every run is on the virtual clock: counts of frames, overruns and skipped frames are exact."""

import math

import numpy as np
import pytest
from console_helpers import small_rig as _rig

from ironbird.core import layout as L
from ironbird.core.drivers import timed as T
from ironbird.rt import Executive
from ironbird.rt import telemetry as TM
from ironbird.rt.timebase import VirtualClock

PERIOD_S = 0.002


def _run(duration_s, publisher=True, hook=None, slots=TM.DEFAULT_SLOTS, before=None):
    """(report, runtime, publisher or None, reader segment or None) of a virtual-clock run."""
    rt = _rig().build()
    pub = TM.TelemetryPublisher(rt, slots=slots) if publisher else None
    clock = VirtualClock(read_ns=1_000)
    holder = {}

    def start(rep):
        if pub is not None:
            pub.attach(rep, holder["ex"].period_num, holder["ex"].period_den)

    h = None if hook is None else (lambda k, r: hook(k, r, clock, pub))
    stepped = pub.wrap(rt) if pub is not None else rt
    ex = Executive(stepped, realtime=False, clock=clock, start_hook=start, frame_hook=h)
    holder["ex"] = ex
    seg = TM.Segment.attach(pub.name) if pub is not None else None
    if before is not None:
        before(seg, rt)
    rep = ex.run(duration_s)
    return rep, rt, pub, seg


@pytest.fixture
def closing():
    made = []
    yield made
    for pub, seg in made:
        if seg is not None:
            seg.close()
        if pub is not None:
            pub.close()


def _col(sig, a=0):
    return TM.N_FRAME + a * len(TM.EMA_SIGNALS) + TM.EMA_SIGNALS.index(sig)


def test_every_frame_is_published_once_in_order_with_the_models_values(closing):
    rep, rt, pub, seg = _run(0.4)
    closing.append((pub, seg))
    rows = TM.RingReader(seg).read()
    assert rep.frames == 200 and rows.shape[0] == 200
    assert np.array_equal(rows[:, TM.F_SEQ], np.arange(200))
    assert np.array_equal(rows[:, TM.F_K], np.arange(200))
    assert np.allclose(rows[:, TM.F_T], (np.arange(200) + 1) * PERIOD_S, rtol=0, atol=1e-12)
    # the last block holds the models' frame-end outputs and inputs exactly
    last = rows[-1]
    for a in range(3):
        for s in TM.EMA_OUTPUTS:
            assert last[_col(s, a)] == rt.batch.Y[a, L.OUTPUT_NAMES.index(s)]
        for s in TM.EMA_INPUTS:
            assert last[_col(s, a)] == rt.batch.U[a, L.INPUT_NAMES.index(s)]
    base = TM.N_FRAME + 3 * len(TM.EMA_SIGNALS)
    for j in range(2):
        assert last[base + 5 * j] == rt.servos.Y[j, 0]  # position
        assert last[base + 5 * j + 4] == rt.servos.U[j, 0]  # command
    # block w carries the timing record of frame w-1, as the executive recorded it
    k, rec = rep.records()
    assert np.array_equal(rows[1:, TM.F_KPREV], k[:-1])
    assert np.array_equal(rows[1:, TM.F_REC0 : TM.F_REC0 + 5], rec[:-1])
    assert rows[0, TM.F_KPREV] == -1
    # the step-TET histogram the compiled frame fills lives in the segment
    assert int(seg.hist_acc[T.A_COUNT]) == rep.tet_step_us["count"] == 3 * 24 * 200
    assert rows[:, TM.F_STEP_MAX].min() > 0 and np.all(rows[:, TM.F_STEP_MEAN] <= rows[:, TM.F_STEP_MAX])
    assert rows[:, TM.F_LINK].max() == 0.0  # no link server here


def test_the_publisher_changes_nothing_in_the_models(closing):
    rep_a, rt_a, pub, seg = _run(0.3)
    closing.append((pub, seg))
    rep_b, rt_b, _, _ = _run(0.3, publisher=False)
    assert rep_a.frames == rep_b.frames == 150 and rep_a.overruns == rep_b.overruns == 0
    for name in ("X", "KS", "U", "Y"):
        assert np.array_equal(getattr(rt_a.batch, name), getattr(rt_b.batch, name)), name
    assert np.array_equal(rt_a.servos.Y, rt_b.servos.Y)


def test_overruns_and_skipped_frames_in_the_ring_match_the_executive(closing):
    def hook(k, rt, clock, pub):
        if k in (20, 60, 100):
            clock.advance(5_000_000)  # 5 ms of work in a 2 ms frame: overrun, frames skipped

    rep, _rt, pub, seg = _run(0.3, hook=hook)
    closing.append((pub, seg))
    rows = TM.RingReader(seg).read()
    assert rep.overruns == 3 and rep.skipped > 0
    assert rows.shape[0] == rep.frames  # sequence numbers contiguous, frames jump where skipped
    assert np.array_equal(rows[:, TM.F_SEQ], np.arange(rep.frames))
    assert np.all(np.diff(rows[:, TM.F_K]) >= 1) and rows[-1, TM.F_K] == rep.frames_total - 1
    # the last block counts overruns up to the previous frame and every skip up to this one
    assert rows[-1, TM.F_OVERRUNS] == rep.overruns
    assert rows[-1, TM.F_SKIPPED] == rep.skipped
    assert int(np.diff(rows[:, TM.F_K]).sum()) - (rep.frames - 1) == rep.skipped


def _send(seg, *rec):
    mb = TM.MailboxWriter(seg)
    return mb, mb.send(*rec)


def test_a_ramped_fault_reaches_the_model_as_scheduled(closing):
    sent = {}

    def before(seg, rt):
        # EMDMD (index 0) on ema_0: 0 -> 0.3 over 0.1 s from t = 0.1 s; MTEL 0.2 on ema_1 now
        mb = TM.MailboxWriter(seg)
        sent["a"] = mb.send(TM.KIND_SET, 0, 0, 0.3, 0.1, 0.1)
        sent["b"] = mb.send(TM.KIND_SET, 1, TM.FAULT_CODES.index("MTEL"), 0.2, math.nan, 0.0)
        sent["mb"] = mb

    _rep, rt, pub, seg = _run(0.4, before=before)
    closing.append((pub, seg))
    rows = TM.RingReader(seg).read()
    mb = sent["mb"]
    assert mb.result(sent["a"]) == (TM.OK, 0, 0.0) and mb.result(sent["b"]) == (TM.OK, 0, 0.0)
    t = rows[:, TM.F_K] * PERIOD_S  # the frame's start time: the time the inputs were set for
    expect = np.clip((t - 0.1) / 0.1, 0.0, 1.0) * 0.3
    assert np.allclose(rows[:, _col("magnet_degradation", 0)], expect, rtol=0, atol=1e-12)
    assert np.all(rows[:, _col("efficiency_loss", 1)] == 0.2)
    assert np.all(rows[:, _col("magnet_degradation", 1)] == 0.0)
    assert rows[-1, TM.F_ACCEPTED] == 2 and rows[-1, TM.F_REFUSED] == 0
    # the degraded magnet needs more q current for the same torque: the model saw the fault
    assert rt.batch.U[0, L.IN_MAGNET_DEGRADATION] == 0.3


BAD = [
    ((TM.KIND_SET, 0, 0, 0.96, math.nan, 0.0), TM.R_RANGE),  # EMDMD above 0.95
    ((TM.KIND_SET, 0, 0, -0.1, math.nan, 0.0), TM.R_RANGE),
    ((TM.KIND_SET, 0, 0, math.nan, math.nan, 0.0), TM.R_NONFINITE),
    ((TM.KIND_SET, 0, 0, math.inf, math.nan, 0.0), TM.R_NONFINITE),
    ((TM.KIND_SET, 7, 0, 0.1, math.nan, 0.0), TM.R_ACTUATOR),
    ((TM.KIND_SET, 0.5, 0, 0.1, math.nan, 0.0), TM.R_ACTUATOR),
    ((TM.KIND_SET, 0, 7, 0.1, math.nan, 0.0), TM.R_FAULT),
    ((9.0, 0, 0, 0.1, math.nan, 0.0), TM.R_KIND),
    ((TM.KIND_SET, 0, TM.FAULT_CODES.index("MBDO"), 2.5, math.nan, 0.0), TM.R_WHOLE),
    ((TM.KIND_SET, 0, TM.FAULT_CODES.index("MBDO"), 7.0, math.nan, 0.0), TM.R_RANGE),
    ((TM.KIND_SET, 0, TM.FAULT_CODES.index("EMTTS"), 1.0, math.nan, 0.5), TM.R_RAMP_KIND),
    ((TM.KIND_SET, 0, 0, 0.1, -1.0, 0.0), TM.R_ONSET),
    ((TM.KIND_SET, 0, 0, 0.1, math.nan, -0.1), TM.R_RAMP),
    ((TM.KIND_SET, 0, 0, 0.1, math.nan, 1e9), TM.R_RAMP),
    # ema_1 is level lean, ema_2 reference: eccentricity needs full, efficiency loss V7
    ((TM.KIND_SET, 1, TM.FAULT_CODES.index("EMSE"), 0.2, math.nan, 0.0), TM.R_LEVEL),
    ((TM.KIND_SET, 2, TM.FAULT_CODES.index("MTEL"), 0.2, math.nan, 0.0), TM.R_LEVEL),
]


def test_bad_commands_written_straight_into_the_mailbox_are_refused_and_counted_by_the_loop(closing):
    ids = {}

    def before(seg, rt):
        mb = TM.MailboxWriter(seg)
        ids["mb"] = mb
        ids["bad"] = [(mb.send(*rec), code) for rec, code in BAD]

    _rep, rt, pub, seg = _run(0.2, before=before)
    closing.append((pub, seg))
    rows = TM.RingReader(seg).read()
    mb = ids["mb"]
    # four per frame at most: 16 commands over the first 4 frames
    for i, (cid, code) in enumerate(ids["bad"]):
        assert mb.result(cid) == (code, i // TM.MAX_COMMANDS_PER_FRAME, i // 4 * PERIOD_S)
    assert rows[-1, TM.F_REFUSED] == len(BAD) and rows[-1, TM.F_ACCEPTED] == 0
    assert pub.stats()["commands_refused"] == len(BAD)
    # nothing reached a model: every fault input of every EMA stayed 0 in every frame
    for a in range(3):
        for s in TM.FAULT_INPUTS:
            assert np.all(rows[:, _col(s, a)] == 0.0), (a, s)
    assert not np.any(rt.batch.U[:, [L.INPUT_NAMES.index(s) for s in TM.FAULT_INPUTS]])


def test_backlash_variants_share_their_input_and_clear_all_resets_every_fault(closing):
    ids = {}
    mt, re_ = TM.FAULT_CODES.index("MTBCKL"), TM.FAULT_CODES.index("REBCKL")

    def hook(k, rt, clock, pub):
        mb = ids.setdefault("mb", TM.MailboxWriter(TM.Segment.attach(pub.name)))
        if k == 1:
            ids["on"] = mb.send(TM.KIND_SET, 0, mt, 1.0)
            ids["sw"] = mb.send(TM.KIND_SET, 0, TM.FAULT_CODES.index("MBDO"), 3.0)
        if k == 3:
            ids["other"] = mb.send(TM.KIND_SET, 0, re_, 1.0)  # MTBCKL holds backlash_fault = 1
        if k == 5:
            ids["clear"] = mb.send(TM.KIND_CLEAR)

    _rep, _rt, pub, seg = _run(0.03, hook=hook)
    closing.append((pub, seg))
    closing.append((None, ids["mb"].seg))
    rows = TM.RingReader(seg).read()
    mb = ids["mb"]
    assert mb.result(ids["on"])[0] == TM.OK and mb.result(ids["sw"])[0] == TM.OK
    assert mb.result(ids["other"])[0] == TM.R_CONFLICT
    assert mb.result(ids["clear"])[0] == TM.OK
    bk, sw = rows[:, _col("backlash_fault")], rows[:, _col("switch_open")]
    assert list(bk[:7]) == [0, 1, 1, 1, 1, 0, 0]  # MTBCKL = backlash_fault 1 from frame 1, cleared at 5
    assert list(sw[:7]) == [0, 3, 3, 3, 3, 0, 0]
    assert np.all(bk[5:] == 0) and np.all(sw[5:] == 0)


def test_the_mailbox_is_bounded_and_a_reader_that_falls_behind_counts_what_it_lost(closing):
    rt = _rig().build()
    pub = TM.TelemetryPublisher(rt, slots=128)
    seg = TM.Segment.attach(pub.name)
    closing.append((pub, seg))
    mb = TM.MailboxWriter(seg)
    ids = [mb.send(TM.KIND_CLEAR) for _ in range(TM.MAILBOX_SLOTS + 3)]
    assert all(i is not None for i in ids[: TM.MAILBOX_SLOTS]) and ids[TM.MAILBOX_SLOTS :] == [None] * 3
    pub.attach(type("R", (), {"record_k": None})(), 2_000_000, 1)
    stepped = pub.wrap(rt)
    for k in range(300):
        stepped.frame(k * PERIOD_S)
    r = TM.RingReader(seg)
    rows = r.read()
    # 300 written into 128 slots: the reader keeps the newest it can read safely, counts the rest
    assert r.lost + rows.shape[0] == 300 and rows.shape[0] == 128 - TM.reader_margin(128) == 124
    assert np.array_equal(rows[:, TM.F_SEQ], np.arange(300 - 124, 300))
    # a slot being written (odd sequence word) is not handed out
    stepped.frame(300 * PERIOD_S)
    seg.seq[300 % 128] = 2 * 300 + 1
    assert r.read().shape[0] == 0 and r.lost == 300 - 124 + 1


def test_serve_publishes_the_link_counters_and_its_safe_state(tmp_path):
    """The link server on the virtual clock with no peer: after the peer timeout (0.1 s) the
    link enters its safe state once; the ring shows it, frame by frame."""
    from ironbird.link.demo import free_udp_port
    from ironbird.link.server import serve

    got = {}

    def telemetry(runtime, server):
        pub = TM.TelemetryPublisher(runtime, link=server.telemetry_link())
        got["seg"] = TM.Segment.attach(pub.name)
        return pub

    rig = _rig()
    rep = serve(
        rig,
        bind=("127.0.0.1", 0),
        peer=("127.0.0.1", free_udp_port()),
        duration_s=0.3,
        realtime=False,
        clock=VirtualClock(read_ns=1_000),
        telemetry=telemetry,
    )
    seg = got["seg"]
    try:
        assert seg.header[TM.H_STATE] == TM.STATE_ENDED
        rows = TM.RingReader(seg).read()
        link = rep.link
        assert rows.shape[0] == rep.executive.frames == 150
        assert np.all(rows[:, TM.F_LINK] == 1.0)
        last = rows[-1]
        assert last[TM.F_LINK0 + 6] == link["safe_entries"] == 1  # link_safe_entries
        assert last[TM.F_LINK0 + 7] == link["safe_frames"]
        # one output datagram per frame; the block is published inside the models' compiled frame,
        # before that frame's own datagram goes out: frame k's block counts the k sent before it
        assert link["sent"] == 150 and np.array_equal(rows[:, TM.F_LINK0 + 5], np.arange(0, 150))
        assert last[TM.F_LINK0 + 0] == link["received"] == 0
        safe = rows[:, TM.F_LINK_SAFE]
        first = int(np.argmax(safe))
        assert safe[first - 1] == 0 and np.all(safe[first:] == 1)
        assert link["console"]["published"] == 150
    finally:
        seg.close()


# ---- the 12 kHz probe and the DC bus ------------------------------------------------------------------
def _probe_block(rows, seg, steps=24):
    meta = seg.meta()
    off = TM.bus_offset(len(meta["actuators"]), len(meta["servos"])) + TM.N_BUS
    n = len(TM.PROBE_SIGNALS)
    return rows[:, off : off + steps * n].reshape(rows.shape[0], steps, n)


def _probe_run(kernel, closing, frames=60, on=10, off=40, actuator=1):
    """A virtual-clock run whose probe is switched on EMA ``actuator`` at frame ``on`` and off at
    ``off`` through the mailbox (as the console does); with a bad probe command in between."""
    rt = _rig().build(kernel=kernel)
    pub = TM.TelemetryPublisher(rt)
    seg = TM.Segment.attach(pub.name)
    closing.append((pub, seg))
    mb = TM.MailboxWriter(seg)
    ids = {}

    def hook(k, r):
        if k == on:
            ids["on"] = mb.send(TM.KIND_PROBE, actuator=float(actuator))
        if k == on + 2:
            ids["bad"] = mb.send(TM.KIND_PROBE, actuator=3.0)  # 3 EMAs: 0 ... 2 (or -1)
        if k == off:
            ids["off"] = mb.send(TM.KIND_PROBE, actuator=-1.0)

    holder = {}

    def start(rep):
        pub.attach(rep, holder["ex"].period_num, holder["ex"].period_den)

    clock = VirtualClock(read_ns=1_000)
    ex = Executive(pub.wrap(rt), realtime=False, clock=clock, frame_hook=hook, start_hook=start)
    holder["ex"] = ex
    rep = ex.run(frames * PERIOD_S)
    rows = TM.RingReader(seg).read()
    return rep, rt, rows, seg, mb, ids


def test_the_probe_carries_every_step_of_one_actuator_between_its_on_and_off_commands(closing):
    rep, _rt, rows, seg, mb, ids = _probe_run("lanes", closing)
    assert rep.frames == rows.shape[0] == 60
    assert mb.result(ids["on"])[:2] == (TM.OK, 10) and mb.result(ids["off"])[:2] == (TM.OK, 40)
    assert mb.result(ids["bad"])[0] == TM.R_ACTUATOR  # refused: the probe stays on EMA 1
    probe = rows[:, TM.F_PROBE]
    assert np.all(probe[:10] == -1) and np.all(probe[10:40] == 1) and np.all(probe[40:] == -1)
    assert np.all(rows[10:40, TM.F_PROBE_STEPS] == 24) and np.all(rows[40:, TM.F_PROBE_STEPS] == 0)
    block = _probe_block(rows, seg)
    # the last step of each probed frame is the frame-end output the block carries for EMA 1
    for j, s in enumerate(TM.PROBE_SIGNALS):
        assert np.array_equal(block[10:40, -1, j], rows[10:40, _col(s, 1)]), s
    # and the steps in between are the model's trajectory: the rod moves a little every step
    x = block[10:40, :, TM.PROBE_SIGNALS.index("rod_position_m")].ravel()
    dx = np.diff(x)
    assert np.all(np.abs(dx) < 1e-4) and np.count_nonzero(dx) > 0.9 * dx.size
    # steps before the probe was switched on were never written
    assert not np.any(block[:10])


def test_the_probe_gives_the_same_bits_through_the_lanes_and_the_rows_and_changes_no_model(closing):
    _, rt_l, rows_l, seg_l, _, _ = _probe_run("lanes", closing, frames=30, on=2, off=20)
    _, _rt_r, rows_r, seg_r, _, _ = _probe_run("rows", closing, frames=30, on=2, off=20)
    assert np.array_equal(_probe_block(rows_l, seg_l), _probe_block(rows_r, seg_r))
    rep_n, rt_n, _, _ = _run(0.06, publisher=False)
    assert rep_n.frames == 30
    for name in ("X", "KS", "U", "Y"):
        assert np.array_equal(getattr(rt_l.batch, name), getattr(rt_n.batch, name)), name


def test_the_dc_bus_of_a_rig_network_is_in_the_ring(closing):
    from ironbird.core.physics import dc_network as DC
    from ironbird.rt import parse_rig

    doc = {
        "rig": {"name": "dc"},
        "dc_network": {"source_voltage_v": 270.0},
        "actuator": [
            {"name": f"ema_{i}", "rod_position_m": 0.0, "command_amplitude_m": 0.006,
             "hinge_moment_amplitude_nm": 150.0, "feeder_resistance_ohm": 0.05 * (i + 1)}
            for i in range(2)
        ],
    }  # fmt: skip
    rt = parse_rig(doc, "<test>").build()
    pub = TM.TelemetryPublisher(rt)
    seg = TM.Segment.attach(pub.name)
    closing.append((pub, seg))
    meta = seg.meta()
    assert meta["dc_network"] is True and [b[0] for b in meta["bus_signals"]] == list(TM.BUS_NAMES)
    ex = Executive(pub.wrap(rt), realtime=False, clock=VirtualClock(read_ns=1_000))
    ex.run(0.2)
    rows = TM.RingReader(seg).read()
    off = TM.bus_offset(2, 0)
    bus = rows[:, off : off + TM.N_BUS]
    assert rows.shape[0] == 100
    # the last block is the network's state at the end of the frame, exactly
    assert np.array_equal(bus[-1], rt.net_y) and np.array_equal(bus[-1], rt.net_rec[-1])
    # the bus load is the sum of the EMAs' DC power at the last step, frame by frame
    p = rows[:, _col("dc_power_w", 0)] + rows[:, _col("dc_power_w", 1)]
    assert np.allclose(bus[:, DC.NY_PLOAD], p, rtol=1e-12, atol=1e-9)
    # where the source is not at a current limit it is its EMF behind its resistance:
    # v_bus = E - R_s i_s (a hand calculation)
    r_s = float(rt.net_p[DC.NP_RS])
    v, free = bus[:, DC.NY_V], bus[:, DC.NY_LIMIT] == 0.0
    assert np.all((v > 200.0) & (v < 300.0)) and free.sum() > 50
    assert np.allclose(v[free], 270.0 - r_s * bus[free, DC.NY_IS], rtol=0, atol=1e-6)


def test_a_rig_without_a_network_publishes_a_zero_bus(closing):
    _rep, _rt, pub, seg = _run(0.02)
    closing.append((pub, seg))
    rows = TM.RingReader(seg).read()
    off = TM.bus_offset(3, 2)
    assert seg.meta()["dc_network"] is False and not np.any(rows[:, off : off + TM.N_BUS])
