"""The real-time side of the operator console: a telemetry ring and a command mailbox in shared
memory (``ironbird serve/rt/demo --console``; the console itself is ``ironbird.console``, another
process).

Per frame the loop does exactly two things for the console, both bounded and lock-free:

* **publish**, inside the runtime's compiled frame call: the publisher installs
  :func:`published_frame` as ``RigRuntime.telemetry``, the runtime's ``rt.frame.rig_frame`` with
  the console's work in the same call: the fault overrides into the inputs before the models'
  frame, then the copy of the frame's decimated telemetry block (the frame-end outputs of every
  EMA and servo, their commands and fault inputs, the DC bus, the previous frame's timing record,
  the step TETs of this frame, the link counters, and the probe block of one EMA's every step
  while a 12 kHz recording runs) into slot ``w % slots`` of a ring in shared memory (256 slots by
  default: the ring stays in the loop core's L2).  Each slot has a sequence word (seqlock):
  ``2w+1`` while it is written, ``2w+2`` when done; the header's ``written`` counter is set to
  ``w+1`` last; the compiled copy stores them itself (release stores, :func:`store_release`).  A
  reader copies the slots it wants and keeps only those whose word reads ``2w+2`` before and after
  the copy.  The writer never waits: a reader that falls more than ``slots`` frames behind loses
  frames (it counts them); nothing in the loop depends on it.
* **poll**: one integer read of the mailbox's head, from Python before the frame.  The console
  writes a command record, then advances ``head``; when ``head != tail`` the loop takes at most
  :data:`MAX_COMMANDS_PER_FRAME` records, validates each again (:func:`check_command`, the same
  rules the console applies before sending; a refused one is counted and never reaches the
  model), answers in the result ring and advances ``tail``.  Accepted fault commands become
  *overrides* of the fault inputs, re-applied every frame after the link's inputs (onset at a
  time, step or linear ramp); a probe command switches the per-step record of one EMA on or off.

The step-TET histogram of the runtime lives in the shared segment too (the compiled frame adds
to it there at no extra cost), so the console reads it without a copy.

The loop never blocks on the console: a console that hangs, crashes or disconnects leaves the
ring's writer and the models exactly as they were (tests/console).
"""

from __future__ import annotations

import json
import math
import os
import secrets
from multiprocessing import shared_memory

import numpy as np
from numba import literal_unroll, types
from numba.core import cgutils
from numba.extending import intrinsic

from ironbird.core import catalog
from ironbird.core import layout as L
from ironbird.core.drivers import timed as T
from ironbird.core.jit import kernel
from ironbird.core.physics import servo as SV
from ironbird.rt import frame as F
from ironbird.rt.stats import Histogram

MAGIC = 0x1B1D_C0DE
VERSION = 2
DEFAULT_SLOTS = 256  # 0.51 s of 500 Hz frames, 0.96 MB on the half wing: the ring stays in L2
MAILBOX_SLOTS = 64
MAX_COMMANDS_PER_FRAME = 4
META_BYTES = 1 << 16

# ---- header (int64) ------------------------------------------------------------------------------
(
    H_MAGIC,
    H_VERSION,
    H_SLOTS,
    H_SLOT_LEN,
    H_WRITTEN,
    H_STATE,
    H_META_LEN,
    H_PID,
    H_MB_SLOTS,
    H_MB_HEAD,
    H_MB_TAIL,
    H_REFUSED,
    H_ACCEPTED,
    H_N_EMA,
    H_N_SERVO,
    H_PERIOD_NUM,
    H_PERIOD_DEN,
) = range(17)
CTL_OFF = 64  # the publisher's control words (CT_*) live in the header from here
N_HEADER = 128
STATE_READY, STATE_RUNNING, STATE_ENDED = 0, 1, 2

# ---- frame block (float64 per slot): frame fields, link fields, then the units -------------------
FRAME_FIELDS = (
    ("sequence", "1", "telemetry sequence number (frames published, from 0)"),
    ("frame", "1", "executive frame index k"),
    ("time_s", "s", "rig time at the end of the frame, (k + 1) * period"),
    ("prev_frame", "1", "frame index of the timing record below (the previous executed frame)"),
    ("prev_lateness_ns", "ns", "wake-up lateness of the previous frame"),
    ("prev_tet_ns", "ns", "TET of the previous frame"),
    ("prev_idle_ns", "ns", "idle time of the previous frame"),
    ("prev_work_ns", "ns", "compiled work of the previous frame"),
    ("prev_sleep_ns", "ns", "sleep overshoot of the previous frame (-1: did not sleep)"),
    ("overruns", "1", "overruns so far (up to the previous frame)"),
    ("skipped", "1", "frames skipped so far"),
    ("step_tet_max_ns", "ns", "largest step TET of this frame (any EMA)"),
    ("step_tet_mean_ns", "ns", "mean step TET of this frame"),
    ("commands_accepted", "1", "console commands accepted by the loop"),
    ("commands_refused", "1", "console commands refused by the loop"),
    ("link", "1", "1 when a link server runs (the link fields below are its counters)"),
    ("link_received", "1", "input frames received"),
    ("link_lost", "1", "input frames lost"),
    ("link_late", "1", "input frames late"),
    ("link_malformed", "1", "datagrams malformed"),
    ("link_foreign", "1", "datagrams from a foreign address"),
    ("link_sent", "1", "output datagrams sent before this frame's own"),
    ("link_safe_entries", "1", "safe-state entries"),
    ("link_safe_frames", "1", "frames spent in the safe state"),
    ("link_safe", "1", "1 while the link holds the safe state"),
    ("link_age_mean_ns", "ns", "input age (peer stamp to applied), mean so far"),
    ("link_age_max_ns", "ns", "input age, max so far"),
    ("probe", "1", "EMA whose every step is in the probe block (-1: none; the 12 kHz recorder)"),
    ("probe_steps", "1", "steps in the probe block of this frame"),
)
FRAME_NAMES = tuple(n for n, _, _ in FRAME_FIELDS)
_FI = {n: i for i, n in enumerate(FRAME_NAMES)}
F_SEQ, F_K, F_T, F_KPREV = _FI["sequence"], _FI["frame"], _FI["time_s"], _FI["prev_frame"]
F_REC0 = _FI["prev_lateness_ns"]  # 5 values in rt.frame's R_* order
F_OVERRUNS, F_SKIPPED = _FI["overruns"], _FI["skipped"]
F_STEP_MAX, F_STEP_MEAN = _FI["step_tet_max_ns"], _FI["step_tet_mean_ns"]
F_ACCEPTED, F_REFUSED = _FI["commands_accepted"], _FI["commands_refused"]
F_LINK = _FI["link"]
F_LINK0 = _FI["link_received"]  # 8 counters, then safe flag, age mean, age max
N_LINK_COUNTERS = 8
F_LINK_SAFE, F_AGE_MEAN, F_AGE_MAX = _FI["link_safe"], _FI["link_age_mean_ns"], _FI["link_age_max_ns"]
F_PROBE, F_PROBE_STEPS = _FI["probe"], _FI["probe_steps"]
N_FRAME = len(FRAME_FIELDS)

#: the fault inputs, in catalogue order (MTBCKL and REBCKL share backlash_fault)
FAULT_INPUTS = tuple(dict.fromkeys(f.input for f in catalog.FAULTS))
FAULTS = catalog.FAULTS
FAULT_CODES = tuple(f.code for f in FAULTS)
#: per EMA: outputs (frame-end values), then inputs (the commands and faults in force)
EMA_OUTPUTS = (
    "rod_position_m",
    "rod_position_measured_m",
    "surface_angle_rad",
    "lever_arm_m",
    "rotor_speed_rad_s",
    "i_d_a",
    "i_q_a",
    "motor_torque_nm",
    "rod_force_n",
    "hinge_moment_applied_nm",
    "dc_current_a",
    "dc_power_w",
    "winding_temperature_k",
    "housing_temperature_k",
    "pdu_temperature_k",
    "status",
    "common_node_current_a",
    "tts_fraction",
    "backlash_m",
)
EMA_INPUTS = ("position_cmd_m", "hinge_moment_nm", "brake_release", *FAULT_INPUTS)
EMA_SIGNALS = EMA_OUTPUTS + EMA_INPUTS
_OUT_UNITS = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
_IN_UNITS = dict(zip(L.INPUT_NAMES, L.INPUT_UNITS))
EMA_UNITS = tuple(_OUT_UNITS[n] for n in EMA_OUTPUTS) + tuple(_IN_UNITS[n] for n in EMA_INPUTS)
SERVO_SIGNALS = ("position_m", "velocity_m_s", "power_w", "load_n", "position_cmd_m")
SERVO_UNITS = ("m", "m/s", "W", "N", "m")
_SERVO_Y = (SV.SY_POS, SV.SY_VEL, SV.SY_POWER, SV.SY_LOAD)
#: the rig's DC network (``core.physics.dc_network`` NY, ``[dc_network]`` in a rig file) at the end
#: of the frame, after the servos (zeros on a rig without one)
BUS_SIGNALS = (
    ("bus_voltage_v", "V", "bus voltage"),
    ("bus_source_current_a", "A", "source current"),
    ("bus_source_power_w", "W", "source power at its terminals"),
    ("bus_chopper_power_w", "W", "chopper (braking resistor) power"),
    ("bus_load_power_w", "W", "total actuator DC power"),
    ("bus_load_current_a", "A", "total feeder current"),
    ("bus_source_limit", "1", "source current limited: +1 at i_max, -1 at i_min, 0 free"),
    ("bus_chopper_on", "1", "chopper on"),
)
BUS_NAMES = tuple(n for n, _, _ in BUS_SIGNALS)
N_BUS = len(BUS_SIGNALS)
#: the probe block: the probed EMA's ``EMA_OUTPUTS`` after every step of the frame (step-major)
PROBE_SIGNALS = EMA_OUTPUTS

# ---- command mailbox (float64 records) -----------------------------------------------------------
MB_ID, MB_KIND, MB_ACT, MB_FAULT, MB_VALUE, MB_ONSET, MB_RAMP = range(7)
MB_LEN = 8
KIND_SET, KIND_CLEAR, KIND_PROBE = 1.0, 2.0, 3.0  # probe: MB_ACT the EMA (-1: off)
RES_ID, RES_CODE, RES_FRAME, RES_TIME = range(4)
RES_LEN = 4
MAX_ONSET_S = 1e7
MAX_RAMP_S = 3600.0

# verdicts of a command (the result ring's code; 0 = accepted)
(
    OK,
    R_KIND,
    R_ACTUATOR,
    R_FAULT,
    R_NONFINITE,
    R_RANGE,
    R_WHOLE,
    R_LEVEL,
    R_ONSET,
    R_RAMP,
    R_RAMP_KIND,
    R_CONFLICT,
    R_FULL,
) = range(13)
REASONS = (
    "accepted",
    "unknown command kind",
    "unknown actuator",
    "unknown fault",
    "non-finite value",
    "severity out of range",
    "severity must be a whole number",
    "the actuator's level does not model this fault",
    "onset time out of range",
    "ramp time out of range",
    "this fault steps on or off: no ramp",
    "the other backlash fault holds backlash_fault",
    "mailbox full",
)

# override table: per EMA and fault input: active, from, to, onset time, ramp time
O_ACTIVE, O_FROM, O_TO, O_ONSET, O_RAMP = range(5)
N_OVR = 5


def fault_range(code_index: int) -> tuple[float, float, bool, bool]:
    """(low, high, whole, ramp allowed) of a fault's severity as the console sets it."""
    f = FAULTS[code_index]
    lo, hi = L.INPUT_RANGES[f.input]
    shared = sum(g.input == f.input for g in FAULTS) > 1
    if f.injection == "scale":
        return lo, hi, False, True
    if f.injection == "switch":
        return lo, hi, True, False
    if shared or f.injection == "step":  # on/off: 0 or 1 (x on_value into the input)
        return 0.0, 1.0, True, False
    return lo, hi, False, False


def severity_to_input(code_index: int, severity: float) -> float:
    f = FAULTS[code_index]
    if f.injection == "scale" or f.injection == "switch":
        return float(severity)
    return float(severity) * float(f.on_value)


def fault_table() -> list[dict]:
    """The seven faults as the console offers them (code, name, input, unit, range, ramp)."""
    out = []
    for i, f in enumerate(FAULTS):
        lo, hi, whole, ramp = fault_range(i)
        out.append(
            {
                "index": i,
                "code": f.code,
                "name": f.name,
                "input": f.input,
                "unit": f.severity_unit,
                "min": lo,
                "max": hi,
                "whole": whole,
                "ramp": ramp,
                "injection": f.injection,
                "on_value": f.on_value,
                "text": f.text,
            }
        )
    return out


def level_support(levels) -> list[list[bool]]:
    """supported[a][f]: the level of EMA a models fault f (its kernel flags include the fault's
    ``min_level``'s)."""
    from ironbird.sim.levels import get_level

    need = [get_level(f.min_level).flags for f in FAULTS]
    out = []
    for name in levels:
        have = get_level(name).flags
        out.append([all(a >= b for a, b in zip(have, nf)) for nf in need])
    return out


def check_command(rec, n_ema: int, supported, current_inputs=None) -> int:
    """The verdict (``OK`` or an ``R_*`` code) of one command record (``MB_*`` layout).

    ``supported[a][f]``: :func:`level_support`; ``current_inputs[a][j]``: the fault inputs in force
    (``FAULT_INPUTS`` order) for the backlash-variant check, or None.  Used by the console before it
    sends and by the loop when it takes the command (the mailbox is shared memory: its content is
    not trusted)."""
    vals = [float(rec[i]) for i in range(MB_LEN)]
    kind = vals[MB_KIND]
    if kind == KIND_CLEAR:
        return OK
    if kind == KIND_PROBE:
        a = vals[MB_ACT]
        if not math.isfinite(a) or a != int(a) or not -1 <= a < n_ema:
            return R_ACTUATOR
        return OK
    if kind != KIND_SET:
        return R_KIND
    for i in (MB_ACT, MB_FAULT, MB_VALUE, MB_RAMP):
        if not math.isfinite(vals[i]):
            return R_NONFINITE
    a, f = vals[MB_ACT], vals[MB_FAULT]
    if a != int(a) or not 0 <= a < n_ema:
        return R_ACTUATOR
    if f != int(f) or not 0 <= f < len(FAULTS):
        return R_FAULT
    a, f = int(a), int(f)
    lo, hi, whole, ramp_ok = fault_range(f)
    v = vals[MB_VALUE]
    if not lo <= v <= hi:
        return R_RANGE
    if whole and v != int(v):
        return R_WHOLE
    if v != 0.0 and not supported[a][f]:
        return R_LEVEL
    onset = vals[MB_ONSET]
    if not math.isnan(onset) and not (math.isfinite(onset) and 0.0 <= onset <= MAX_ONSET_S):
        return R_ONSET
    ramp = vals[MB_RAMP]
    if not 0.0 <= ramp <= MAX_RAMP_S:
        return R_RAMP
    if ramp > 0.0 and not ramp_ok:
        return R_RAMP_KIND
    fault = FAULTS[f]
    if current_inputs is not None and sum(g.input == fault.input for g in FAULTS) > 1:
        held = float(current_inputs[a][FAULT_INPUTS.index(fault.input)])
        if held != 0.0 and held != float(fault.on_value):
            return R_CONFLICT
    return OK


# ---- compiled per-frame work ------------------------------------------------------------------------
@kernel
def apply_overrides(U, ovr, cols, t):
    """Every active override into the fault inputs for time t (step at the onset, or a linear
    ramp from the onset over the ramp time)."""
    for a in range(ovr.shape[0]):
        for j in range(ovr.shape[1]):
            if ovr[a, j, O_ACTIVE] != 0.0:
                t_on = ovr[a, j, O_ONSET]
                v0 = ovr[a, j, O_FROM]
                v1 = ovr[a, j, O_TO]
                r = ovr[a, j, O_RAMP]
                if t < t_on:
                    v = v0
                elif r > 0.0 and t < t_on + r:
                    v = v0 + (v1 - v0) * (t - t_on) / r
                else:
                    v = v1
                U[a, cols[j]] = v


# the publisher's control words (int64): its counters, then the constants of the copy
(
    CT_OVERRUNS,
    CT_SKIPPED,
    CT_LAST_K,
    CT_ACCEPTED,
    CT_REFUSED,
    CT_ACTIVE,
    CT_NF,
    CT_NUM,
    CT_DEN,
    CT_LINK,
) = range(10)
CT_COLS = 10  # then the link's 9 picks, then the fault input columns
N_YCOLS, N_UCOLS = len(EMA_OUTPUTS), len(EMA_INPUTS)
CT_FCOLS = CT_COLS + N_LINK_COUNTERS + 1  # the fault input columns (overrides)
#: the columns of Y and U the block carries (compile-time constants of the copy: no loads of
#: control words inside its loops)
YCOLS = tuple(L.OUTPUT_NAMES.index(n) for n in EMA_OUTPUTS)
UCOLS = tuple(L.INPUT_NAMES.index(n) for n in EMA_INPUTS)
assert CT_FCOLS + len(FAULT_INPUTS) <= N_HEADER - CTL_OFF
# the publisher's float controls (one private float64 array): 1 / period, then the override table
FO_INV_PERIOD = 0
FO_OVR = 8


@intrinsic
def store_release(typingctx, arr, idx, val):
    """``arr[idx] = val`` as an atomic store with release ordering: every load and store before it
    in program order is visible to another core before this one (the seqlock writer's rule; on
    x86-64 a plain ``mov`` that the compiler may not move earlier)."""
    sig = types.void(arr, idx, val)

    def codegen(context, builder, signature, args):
        aryty, idxty, valty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [i], wraparound=False)
        v = context.cast(builder, args[2], valty, aryty.dtype)
        builder.store_atomic(v, ptr, "release", aryty.dtype.bitwidth // 8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def fence_release(typingctx):
    """A release fence: no store after it becomes visible before the stores ahead of it (the
    seqlock's odd word before the slot's values)."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        builder.fence("release")
        return context.get_dummy_value()

    return sig, codegen


@kernel
def publish_frame(data, hi, t, n, Y, U, SY, SU, NY, PREC, pa, cyc, ns_tick, rec_k, rec, fo, lcnt, lq, lage):
    """Frame block ``w = hi[H_WRITTEN]`` into its slot of ``data`` (``FRAME_FIELDS``, then per EMA
    ``EMA_SIGNALS``, per servo ``SERVO_SIGNALS``, the ``BUS_SIGNALS``, then the probe block), at the
    end of the frame of n steps that started at t.  The counters in ``ctl`` (overruns, skipped, k
    of the previous block) are updated here from the executive's frame records ``rec_k``/``rec``;
    the link's counters are ``lcnt``/``lq`` at the picks in ``ctl`` (when ``ctl[CT_LINK]``), its
    input-age accumulators ``lage``; the probe block is EMA ``pa``'s outputs after each step
    (``PREC``, when it has rows).  ``hi``: the segment's int64 words (the header, the control
    words ``CT_*`` from ``CTL_OFF``, the slots' sequence words from ``N_HEADER``).  The seqlock:
    the slot's word ``2w+1`` (then a release fence) before its values, ``2w+2`` after them and
    then ``written = w+1``, both as release stores."""
    ctl = hi[CTL_OFF:N_HEADER]
    w = hi[H_WRITTEN]
    slot = w % data.shape[0]
    store_release(hi, N_HEADER + slot, 2 * w + 1)
    fence_release()
    row = data[slot]
    inv_period = fo[FO_INV_PERIOD]
    k = int(math.floor(t * inv_period + 0.5))
    row[F_SEQ] = w
    row[F_K] = k
    if w > 0:
        ctl[CT_SKIPPED] += k - ctl[CT_LAST_K] - 1
    if w > 0 and rec_k.shape[0] > 0:
        i = (w - 1) % rec_k.shape[0]
        kp = rec_k[i]
        row[F_KPREV] = kp
        for c in range(5):
            row[F_REC0 + c] = rec[i, c]
        num = ctl[CT_NUM]
        den = ctl[CT_DEN]
        span = ((kp + 1) * num) // den - (kp * num) // den
        if rec[i, 0] + rec[i, 1] > span:
            ctl[CT_OVERRUNS] += 1
    else:
        row[F_KPREV] = -1
        for c in range(5):
            row[F_REC0 + c] = 0.0
    ctl[CT_LAST_K] = k
    row[F_T] = (k + 1) / inv_period
    row[F_OVERRUNS] = ctl[CT_OVERRUNS]
    row[F_SKIPPED] = ctl[CT_SKIPPED]
    row[F_ACCEPTED] = ctl[CT_ACCEPTED]
    row[F_REFUSED] = ctl[CT_REFUSED]
    mx = 0.0
    tot = 0.0
    cnt = 0
    for a in range(cyc.shape[0] if Y.shape[0] > 0 else 0):
        for s in range(n):
            v = cyc[a, s] * ns_tick
            tot += v
            cnt += 1
            if v > mx:
                mx = v
    row[F_STEP_MAX] = mx
    row[F_STEP_MEAN] = tot / cnt if cnt > 0 else 0.0
    pk = CT_COLS
    if ctl[CT_LINK] != 0:
        row[F_LINK] = 1.0
        for c in range(N_LINK_COUNTERS):
            row[F_LINK0 + c] = lcnt[ctl[pk + c]]
        row[F_LINK_SAFE] = lq[ctl[pk + N_LINK_COUNTERS]]
        row[F_AGE_MEAN] = lage[T.A_SUM] / lage[T.A_COUNT] if lage[T.A_COUNT] > 0 else 0.0
        row[F_AGE_MAX] = lage[T.A_MAX] if lage[T.A_COUNT] > 0 else 0.0
    else:
        row[F_LINK] = 0.0
        for c in range(N_LINK_COUNTERS + 3):
            row[F_LINK0 + c] = 0.0
    p = N_FRAME
    for a in range(Y.shape[0]):
        ya = Y[a]
        ua = U[a]
        for c in literal_unroll(YCOLS):  # unrolled: constant columns
            row[p] = ya[c]
            p += 1
        for c in literal_unroll(UCOLS):
            row[p] = ua[c]
            p += 1
    for s in range(SY.shape[0]):
        row[p] = SY[s, 0]
        row[p + 1] = SY[s, 1]
        row[p + 2] = SY[s, 2]
        row[p + 3] = SY[s, 3]
        row[p + 4] = SU[s, 0]
        p += 5
    for c in range(N_BUS):
        row[p + c] = NY[c] if c < NY.shape[0] else 0.0
    p += N_BUS
    m = min(n, PREC.shape[0]) if Y.shape[0] > 0 else 0
    row[F_PROBE] = pa if m > 0 else -1
    row[F_PROBE_STEPS] = m
    for s in range(m):  # the probe block: written only while a probe is on
        ps = PREC[s]
        for c in literal_unroll(YCOLS):
            row[p] = ps[c]
            p += 1
    store_release(hi, N_HEADER + slot, 2 * w + 2)
    store_release(hi, H_WRITTEN, w + 1)


@kernel
def published_frame(
    t,
    n,
    X,
    KS,
    U,
    C,
    FL,
    Y,
    SS,
    SK,
    SP,
    SU,
    SY,
    man,
    sman,
    ramp,
    col_pos,
    col_hinge,
    drive,
    cyc,
    h_step,
    a_step,
    ns_per_tick,
    lanes,
    A0,
    NL,
    BB,
    UB,
    CB,
    net,
    NP,
    NS,
    NY,
    RF,
    KV,
    VT,
    IA,
    PA,
    NREC,
    PREC,
    pa,
    data,
    hi,
    fo,
    rec_k,
    rec,
    lcnt,
    lq,
    lage,
):
    """``rt.frame.rig_frame`` with the console's per-frame work in the same compiled call: the
    fault overrides (when the control word ``CT_ACTIVE`` is set) into the inputs before the
    models' frame, the frame block into the ring after it (:func:`publish_frame`).  The arguments
    are ``rig_frame``'s (t and n first: the rest is one prebuilt tuple on the Python side), then
    the publisher's few arrays (the ring, the segment's int64 words, the
    float controls with the override table, the executive's frame records, the link's counters):
    each argument costs its dispatch.  Nothing is allocated.  Returns the ticks of the EMA
    stepping."""
    ctl = hi[CTL_OFF:N_HEADER]
    if ctl[CT_ACTIVE] != 0:
        nf = ctl[CT_NF]
        ovr = fo[FO_OVR : FO_OVR + U.shape[0] * nf * N_OVR].reshape((U.shape[0], nf, N_OVR))
        apply_overrides(U, ovr, ctl[CT_FCOLS : CT_FCOLS + nf], t)
    ticks = F.rig_frame(X, KS, U, C, FL, Y, SS, SK, SP, SU, SY, man, sman, t, ramp, col_pos, col_hinge,
                        drive, n, cyc, h_step, a_step, ns_per_tick, lanes, A0, NL, BB, UB, CB, net, NP,
                        NS, NY, RF, KV, VT, IA, PA, NREC, PREC, pa)  # fmt: skip
    publish_frame(
        data, hi, t, n, Y, U, SY, SU, NY, PREC, pa, cyc, ns_per_tick, rec_k, rec, fo, lcnt, lq, lage
    )
    return ticks


# ---- the shared segment ------------------------------------------------------------------------------
def slot_length(n_ema: int, n_servo: int, steps: int = 0) -> int:
    """float64 values of one slot: the frame fields, the EMAs, the servos, the bus, then the probe
    block of ``steps`` steps (written only while a probe is on)."""
    return bus_offset(n_ema, n_servo) + N_BUS + steps * len(PROBE_SIGNALS)


def bus_offset(n_ema: int, n_servo: int) -> int:
    return N_FRAME + n_ema * len(EMA_SIGNALS) + n_servo * len(SERVO_SIGNALS)


class Segment:
    """Numpy views of one shared-memory segment (creator or attached reader)."""

    def __init__(self, shm: shared_memory.SharedMemory, owner: bool):
        self.shm = shm
        self.owner = owner
        buf = shm.buf
        self.header = np.ndarray((N_HEADER,), np.int64, buf, 0)
        self.ints = self.header  # (the header and the sequence words, once the views are made)
        if owner:
            return
        if self.header[H_MAGIC] != MAGIC or self.header[H_VERSION] != VERSION:
            raise ValueError(f"shared memory {shm.name!r} is not an ironbird telemetry segment")
        self._views()

    def _views(self) -> None:
        h = self.header
        slots, slot_len, mbn = int(h[H_SLOTS]), int(h[H_SLOT_LEN]), int(h[H_MB_SLOTS])
        buf = self.shm.buf
        off = N_HEADER * 8
        self.ints = np.ndarray((N_HEADER + slots,), np.int64, buf, 0)  # header, then the words
        self.seq = self.ints[N_HEADER:]
        off += slots * 8
        self.data = np.ndarray((slots, slot_len), np.float64, buf, off)
        off += slots * slot_len * 8
        self.mailbox = np.ndarray((mbn, MB_LEN), np.float64, buf, off)
        off += mbn * MB_LEN * 8
        self.results = np.ndarray((mbn, RES_LEN), np.float64, buf, off)
        off += mbn * RES_LEN * 8
        self.hist_bins = np.ndarray((T.N_HIST_BINS,), np.int64, buf, off)
        off += T.N_HIST_BINS * 8
        self.hist_acc = np.ndarray((T.N_ACC,), np.float64, buf, off)
        off += T.N_ACC * 8
        self.meta_off = off
        self.slots = slots
        self.slot_len = slot_len

    @staticmethod
    def nbytes(slots: int, slot_len: int, mbn: int) -> int:
        return (
            N_HEADER * 8
            + slots * 8
            + slots * slot_len * 8
            + mbn * (MB_LEN + RES_LEN) * 8
            + T.N_HIST_BINS * 8
            + T.N_ACC * 8
            + META_BYTES
        )

    @classmethod
    def create(cls, n_ema: int, n_servo: int, meta: dict, slots: int = DEFAULT_SLOTS, name=None, steps=0):
        slot_len = slot_length(n_ema, n_servo, steps)
        size = cls.nbytes(slots, slot_len, MAILBOX_SLOTS)
        name = name or f"ironbird-{os.getpid()}-{secrets.token_hex(3)}"
        shm = shared_memory.SharedMemory(name=name, create=True, size=size)
        seg = cls(shm, owner=True)
        h = seg.header
        h[:] = 0
        h[H_VERSION] = VERSION
        h[H_SLOTS] = slots
        h[H_SLOT_LEN] = slot_len
        h[H_MB_SLOTS] = MAILBOX_SLOTS
        h[H_N_EMA] = n_ema
        h[H_N_SERVO] = n_servo
        h[H_PID] = os.getpid()
        seg._views()
        seg.seq[:] = 0
        seg.data[:] = 0.0  # touch every page now: no page fault in the loop's first lap
        blob = json.dumps(meta).encode()
        if len(blob) > META_BYTES:
            shm.close()
            shm.unlink()
            raise ValueError(f"telemetry layout description too long ({len(blob)} > {META_BYTES} B)")
        seg.shm.buf[seg.meta_off : seg.meta_off + len(blob)] = blob
        h[H_META_LEN] = len(blob)
        h[H_MAGIC] = MAGIC  # last: a reader attaching now sees a complete segment
        return seg

    @classmethod
    def attach(cls, name: str):
        shm = shared_memory.SharedMemory(name=name, create=False)
        seg = cls(shm, owner=False)
        if int(seg.header[H_PID]) != os.getpid():
            try:  # a reader must not unlink the writer's segment when it exits (Python < 3.13)
                from multiprocessing import resource_tracker

                resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
            except Exception:
                pass
        return seg

    @property
    def name(self) -> str:
        return self.shm.name

    def meta(self) -> dict:
        n = int(self.header[H_META_LEN])
        return json.loads(bytes(self.shm.buf[self.meta_off : self.meta_off + n]).decode())

    def close(self) -> None:
        for a in ("seq", "data", "mailbox", "results", "hist_bins", "hist_acc", "ints", "header"):
            if hasattr(self, a):
                delattr(self, a)
        try:
            self.shm.close()
        except BufferError:
            pass
        if self.owner:
            try:
                self.shm.unlink()
            except FileNotFoundError:
                pass


# ---- the loop's side -------------------------------------------------------------------------------
class TelemetryPublisher:
    """The console's hooks in the loop around a :class:`~ironbird.rt.runtime.RigRuntime`.

    ``wrap(runtime_like)`` returns the object the executive steps: its ``frame`` polls the
    mailbox, marks the slot being written (seqlock), runs the wrapped frame and marks the slot
    done.  The work on the telemetry itself happens inside the runtime's compiled frame call: the
    publisher installs :func:`published_frame` and its arguments as ``runtime.telemetry``, so the
    fault overrides, the models' frame and the copy of the frame block into the ring are one
    compiled call.  ``attach(report, num, den)`` (the executive's ``start_hook``) gives it the
    executive's frame records; ``close()`` marks the segment ended, removes it and the hook.
    ``link``: ``(counters, seq_state, picks, age_acc)`` of a link server (its int64 arrays,
    updated in place by the server; ``picks``: 8 indices into the counters, in the ``link_*``
    order of ``FRAME_FIELDS``, then the safe flag's index into ``seq_state``) or None.
    """

    def __init__(self, runtime, link=None, slots: int = DEFAULT_SLOTS, name=None, extra_meta=None):
        self.runtime = runtime
        b, s = runtime.batch, runtime.servos
        self.n_ema, self.n_servo = len(b), len(s)
        self.supported = level_support(b.levels)
        self.period_s = runtime.steps_per_frame / runtime.step_rate_hz
        self.steps = int(runtime.steps_per_frame)
        meta = {
            "rig": runtime.name,
            "source": str(runtime.source),
            "period_s": self.period_s,
            "steps_per_frame": runtime.steps_per_frame,
            "step_rate_hz": runtime.step_rate_hz,
            "frame_fields": [list(f) for f in FRAME_FIELDS],
            "actuators": [{"name": n, "level": lv} for n, lv in zip(b.names, b.levels)],
            "servos": list(s.names),
            "ema_signals": list(EMA_SIGNALS),
            "ema_units": list(EMA_UNITS),
            "servo_signals": list(SERVO_SIGNALS),
            "servo_units": list(SERVO_UNITS),
            "bus_signals": [list(f) for f in BUS_SIGNALS],
            "dc_network": bool(getattr(runtime, "net", 0)),
            "probe_signals": list(PROBE_SIGNALS),
            "probe_units": [_OUT_UNITS[n] for n in PROBE_SIGNALS],
            "faults": fault_table(),
            "fault_inputs": list(FAULT_INPUTS),
            "supported": self.supported,
            "status_bits": [[n, v, t] for n, v, t in catalog.STATUS_BITS],
            "reasons": list(REASONS),
            "hist": {"bins": T.N_HIST_BINS},
            **(extra_meta or {}),
        }
        self.seg = Segment.create(self.n_ema, self.n_servo, meta, slots=slots, name=name, steps=self.steps)
        seg = self.seg
        self.name = seg.name
        # the runtime's step-TET histogram lives in the segment from now on
        runtime.step_hist = Histogram(seg.hist_bins, seg.hist_acc)
        runtime.step_hist.reset()
        self._hdr = seg.header
        self._data = seg.data
        self._slots = seg.slots
        self._fcols = np.array([L.INPUT_NAMES.index(n) for n in FAULT_INPUTS], np.int64)
        nf = len(FAULT_INPUTS)
        self._fo = np.zeros(FO_OVR + self.n_ema * nf * N_OVR)
        self._fo[FO_INV_PERIOD] = 1.0 / self.period_s
        self._ovr = self._fo[FO_OVR:].reshape(self.n_ema, nf, N_OVR)  # a view: the table in _fo
        if link is None:
            self._lcnt = self._lq = np.zeros(0, np.int64)
            self._lage = np.zeros(T.N_ACC)
            picks = [0] * (N_LINK_COUNTERS + 1)
        else:
            self._lcnt, self._lq, picks, self._lage = link
            picks = [int(p) for p in picks]
        words = [0] * CT_COLS + picks + list(self._fcols)
        assert len(words) == CT_FCOLS + nf
        self._ints = seg.ints
        self._ctl = seg.header[CTL_OFF:]  # the control words live in the shared header
        self._ctl[: len(words)] = words
        self._ctl[CT_LAST_K] = -1
        self._ctl[CT_NF] = len(FAULT_INPUTS)
        self._ctl[CT_NUM] = self._ctl[CT_DEN] = 1
        self._ctl[CT_LINK] = 0 if link is None else 1
        self._prec = np.zeros((self.steps, L.N_OUTPUTS))  # the probe's per-step outputs
        self.probe = -1
        self._tail = 0
        self._inv_period = 1.0 / self.period_s
        self._rec_k = np.zeros(0, np.int64)
        self._rec = np.zeros((0, 5))
        # the header as a memoryview: the cheapest read of the mailbox's head from Python
        self._hmv = seg.shm.buf[: N_HEADER * 8].cast("q")
        self._inner = None
        self._inner_frame = None
        self.refused = {}
        self._warm()
        self._install()
        self._hdr[H_STATE] = STATE_RUNNING

    def _extra(self):
        return (self._data, self._ints, self._fo, self._rec_k, self._rec, self._lcnt, self._lq, self._lage)

    def _install(self) -> None:
        """The runtime's frame call becomes :func:`published_frame` with the publisher's arrays."""
        self.runtime.telemetry = (published_frame, self._extra())
        self.runtime._args = None

    def _warm(self) -> None:
        """Compile and touch :func:`published_frame` with zero rows (no model, no slot of the ring
        is changed: the block goes into a scratch slot)."""
        rt = self.runtime
        head, mid, tail = rt._frame_args(0, 0)
        ints = self._ints[: N_HEADER + 1].copy()  # a scratch header and one sequence word
        ints[H_WRITTEN] = 0
        data = np.zeros((1, self._data.shape[1]))
        published_frame(0.0, 0, *head, rt.ramp_s, rt.col_pos, rt.col_hinge, False, *mid, 0, *tail[:-2],
                        self._prec[:0], -1, data, ints, self._fo, self._rec_k, self._rec, self._lcnt,
                        self._lq, self._lage)  # fmt: skip

    # -- wiring -----------------------------------------------------------------------------------------
    def wrap(self, inner):
        """The object the executive steps: ``inner`` (the runtime, or a wrapper of it such as the
        link's) with the publisher's frame."""
        self._inner = inner
        self._inner_frame = inner.frame
        return _Published(inner, self)

    def attach(self, report, period_num: int, period_den: int) -> None:
        """The executive's frame records (``report.record_k``/``record``) and its grid."""
        if getattr(report, "record_k", None) is not None:
            self._rec_k = report.record_k
            self._rec = report.record
            self._install()
        self._ctl[CT_NUM], self._ctl[CT_DEN] = int(period_num), int(period_den)
        self._hdr[H_PERIOD_NUM] = int(period_num)
        self._hdr[H_PERIOD_DEN] = int(period_den)

    def close(self) -> None:
        if getattr(self, "seg", None) is None:
            return
        self._final = self.stats()  # the counters live in the segment: kept for after the run
        self._hdr[H_STATE] = STATE_ENDED
        self.runtime.telemetry = None
        self.runtime.probe_row = -1
        self.runtime.probe_rec = self.runtime.probe_rec[:0]
        self.runtime._args = None
        self._hmv.release()
        self._hdr = self._data = self._hmv = self._ints = self._ctl = None
        self.runtime.step_hist = Histogram(
            self.runtime.step_hist.bins.copy(), self.runtime.step_hist.acc.copy()
        )
        self.seg.close()
        self.seg = None

    # -- per frame --------------------------------------------------------------------------------------
    def frame(self, t_s: float, n: int | None = None) -> int:
        """Poll the mailbox (one integer read; the commands when it moved), then the wrapped
        frame, whose compiled call applies the overrides, runs the models and publishes."""
        if self._hmv[H_MB_HEAD] != self._tail:
            self._commands(t_s)
        return self._inner_frame(t_s, n)

    def _commands(self, t_s: float) -> None:
        """Take at most MAX_COMMANDS_PER_FRAME commands from the mailbox (bounded work)."""
        seg = self.seg
        head = int(self._hdr[H_MB_HEAD])
        m = seg.mailbox.shape[0]
        k = int(math.floor(t_s * self._inv_period + 0.5))
        done = 0
        U = self.runtime.batch.U
        while self._tail < head and done < MAX_COMMANDS_PER_FRAME:
            i = self._tail % m
            rec = seg.mailbox[i].copy()
            cur = U[:, self._fcols] if self.n_ema else None
            code = check_command(rec, self.n_ema, self.supported, cur)
            if code == OK:
                self._apply(rec, t_s)
                self._ctl[CT_ACCEPTED] += 1
            else:
                self._ctl[CT_REFUSED] += 1
                self.refused[REASONS[code]] = self.refused.get(REASONS[code], 0) + 1
            res = seg.results[i]
            res[RES_FRAME] = k
            res[RES_TIME] = t_s
            res[RES_CODE] = code
            res[RES_ID] = rec[MB_ID]  # last: the console waits for its id
            self._tail += 1
            self._hdr[H_MB_TAIL] = self._tail
            self._hdr[H_ACCEPTED] = self._ctl[CT_ACCEPTED]
            self._hdr[H_REFUSED] = self._ctl[CT_REFUSED]
            done += 1

    def set_probe(self, actuator: int) -> None:
        """Every step of EMA ``actuator`` into the probe block from the next frame on (-1: off)."""
        rt = self.runtime
        self.probe = int(actuator)
        rt.probe_row = self.probe
        rt.probe_rec = self._prec if self.probe >= 0 else self._prec[:0]
        rt._args = None  # the frame's arguments are built again (once)

    def _apply(self, rec, t_s: float) -> None:
        U = self.runtime.batch.U
        onset = float(rec[MB_ONSET])
        t_on = t_s if math.isnan(onset) else max(onset, 0.0)
        if rec[MB_KIND] == KIND_PROBE:
            self.set_probe(int(rec[MB_ACT]))
            return
        if rec[MB_KIND] == KIND_CLEAR:
            for a in range(self.n_ema):
                for j, col in enumerate(self._fcols):
                    self._ovr[a, j] = (1.0, U[a, col], 0.0, t_on, 0.0)
        else:
            a, f = int(rec[MB_ACT]), int(rec[MB_FAULT])
            j = FAULT_INPUTS.index(FAULTS[f].input)
            target = severity_to_input(f, float(rec[MB_VALUE]))
            self._ovr[a, j] = (1.0, U[a, self._fcols[j]], target, t_on, float(rec[MB_RAMP]))
        self._ctl[CT_ACTIVE] = 1 if self.n_ema > 0 else 0

    # -- after the run ----------------------------------------------------------------------------------
    def stats(self) -> dict:
        if self._hdr is None:
            return dict(self._final)
        return {
            "name": self.name,
            "published": int(self._hdr[H_WRITTEN]),
            "commands_accepted": int(self._ctl[CT_ACCEPTED]),
            "commands_refused": int(self._ctl[CT_REFUSED]),
            "refused_reasons": dict(self.refused),
        }


class _Published:
    """The runtime as the executive sees it with the console's hooks: ``frame`` is the
    publisher's, every other attribute the wrapped runtime's."""

    def __init__(self, inner, pub: TelemetryPublisher):
        self._inner = inner
        self._pub = pub
        self.frame = pub.frame

    def __getattr__(self, name):
        return getattr(self._inner, name)


# ---- a reader (the console process) ---------------------------------------------------------------
def reader_margin(slots: int) -> int:
    """Slots behind the writer that a reader leaves alone (it may write them during the copy)."""
    return max(2, min(64, slots // 32))


class RingReader:
    """Reads the frames published since the last call, every one once, in order."""

    def __init__(self, seg: Segment):
        self.seg = seg
        self.next = 0
        self.lost = 0

    def written(self) -> int:
        return int(self.seg.header[H_WRITTEN])

    def state(self) -> int:
        return int(self.seg.header[H_STATE])

    def read(self, limit: int | None = None) -> np.ndarray:
        """The new frame blocks (rows, ``sequence`` contiguous); frames overwritten before they
        were read are counted in ``lost`` (and skipped)."""
        seg = self.seg
        w = self.written()
        # keep clear of the slots the writer may reach while this copy runs (the seqlock words
        # catch any it does reach)
        start = max(self.next, w - seg.slots + reader_margin(seg.slots))
        if start > self.next:
            self.lost += start - self.next
        if limit is not None:
            w = min(w, start + limit)
        if w <= start:
            self.next = max(self.next, start)
            return np.zeros((0, seg.slot_len))
        seqs = np.arange(start, w, dtype=np.int64)
        idx = seqs % seg.slots
        s1 = seg.seq[idx].copy()
        rows = seg.data[idx].copy()
        s2 = seg.seq[idx].copy()
        ok = (s1 == 2 * seqs + 2) & (s2 == s1)
        if not ok.all():  # overwritten while copied (the reader is a ring behind): lost
            self.lost += int((~ok).sum())
            rows = rows[ok]
        self.next = w
        return rows


class MailboxWriter:
    """The console's end of the mailbox (one writer at a time: an exclusive lock file beside the
    segment's name serialises consoles attached to the same loop)."""

    def __init__(self, seg: Segment):
        self.seg = seg
        self._lock_path = os.path.join("/tmp", f"{seg.name}.mailbox.lock")
        self._next_id = int(secrets.randbits(20)) * 1000 + 1

    def send(self, kind: float, actuator=0.0, fault=0.0, value=0.0, onset=math.nan, ramp=0.0):
        """Enqueue one command; returns its id, or None when the mailbox is full."""
        import fcntl

        h = self.seg.header
        with open(self._lock_path, "a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            head, tail = int(h[H_MB_HEAD]), int(h[H_MB_TAIL])
            m = self.seg.mailbox.shape[0]
            if head - tail >= m:
                return None
            cid = float(self._next_id)
            self._next_id += 1
            i = head % m
            self.seg.results[i, RES_ID] = -1.0
            self.seg.mailbox[i] = (cid, kind, actuator, fault, value, onset, ramp, 0.0)
            h[H_MB_HEAD] = head + 1  # last: the loop reads the record after it sees the head move
        return cid

    def result(self, cid: float):
        """(code, frame, time) of command ``cid`` once the loop has taken it, else None."""
        r = self.seg.results
        hit = np.nonzero(r[:, RES_ID] == cid)[0]
        if hit.size == 0:
            return None
        row = r[hit[0]].copy()
        if row[RES_ID] != cid:
            return None
        return int(row[RES_CODE]), int(row[RES_FRAME]), float(row[RES_TIME])
