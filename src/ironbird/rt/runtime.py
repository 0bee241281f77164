"""A rig turned into preallocated arrays and one compiled frame call.

:class:`RigRuntime` holds the stacked EMA models (:class:`ModelBatch`), the simplified servos
(:class:`ServoBank`), the manoeuvre coefficients, the per-step cycle buffer and the step-TET
histogram.  ``frame(t_s, n)`` runs one frame of n steps for everything; the executive calls it
on its time grid.

Kernels (``kernel=``): ``"lanes"`` (default) steps the EMAs through the lane kernel
(``core.soa``, blocks of up to ``core.soa.W`` actuators of one level, ``core.drivers.rig``),
``"rows"`` one actuator after the other (``core.step.step``); both give the same bits.  The rows
of ``batch`` (``X, KS, U, C, FL, Y``) stay the interface either way: inputs are read from ``U`` at
the start of every frame, states, counters and outputs written back at its end.

DC network (``network=``, a :class:`ironbird.rt.rig.DCNetworkSpec` or None): the rig's HVDC
network of ``core.physics.dc_network`` stepped with every EMA step; ``net_y`` holds its outputs
(bus voltage, source current, chopper power, ...), ``net_s`` its state and energies.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ironbird.core import layout as L
from ironbird.core import soa as SOA
from ironbird.core.drivers import rig as DR
from ironbird.core.physics import dc_network as DC
from ironbird.errors import InputError, InputErrors
from ironbird.rt import frame as F
from ironbird.rt.batch import ModelBatch, ServoBank, servo_params_row
from ironbird.rt.stats import Histogram
from ironbird.rt.timebase import calibrate


class RigRuntime:
    def __init__(
        self,
        batch: ModelBatch,
        servos: ServoBank,
        man: np.ndarray,
        sman: np.ndarray,
        step_rate_hz: float,
        steps_per_frame: int,
        ramp_s: float = 1.0,
        name: str = "rig",
        source: str = "<memory>",
        kernel: str = "lanes",
        network=None,
        supply_rows: np.ndarray | None = None,
        feeder_ohm: np.ndarray | None = None,
    ):
        if kernel not in KERNELS:
            from ironbird.errors import close_match

            raise InputError(
                "--kernel",
                "kernel",
                "unknown kernel",
                value=kernel,
                allowed=", ".join(KERNELS),
                suggestion=close_match(kernel, KERNELS),
            )
        self.batch = batch
        self.servos = servos
        self.man = np.ascontiguousarray(man, dtype=np.float64).reshape(len(batch), F.N_MAN)
        self.sman = np.ascontiguousarray(sman, dtype=np.float64).reshape(len(servos), F.N_MAN)
        self.step_rate_hz = float(step_rate_hz)
        self.dt = 1.0 / self.step_rate_hz
        self.steps_per_frame = int(steps_per_frame)
        self.ramp_s = float(ramp_s)
        self.name = name
        self.source = source
        self.drive = True  # False: inputs come from elsewhere (U, servos.U)
        self.col_pos = L.INPUT_NAMES.index("position_cmd_m")
        self.col_hinge = L.INPUT_NAMES.index("hinge_moment_nm")
        self.kernel = kernel
        self.lanes = kernel == "lanes"
        self._args = None
        self._setup_network(network, supply_rows, feeder_ohm)
        self._setup_lanes()
        rows = self.A0.shape[0] if self.lanes else len(batch)
        self.cyc = np.zeros((max(rows, 1), self.steps_per_frame), dtype=np.int64)
        self.step_hist = Histogram()
        # the operator console (rt.telemetry): its compiled frame and arguments, the probed EMA
        # and its per-step outputs (0 rows: no probe); set by a TelemetryPublisher
        self.telemetry = None
        self._pargs = None
        self.probe_row = -1
        self.probe_rec = np.zeros((0, L.N_OUTPUTS))
        cal = calibrate()
        self.calibration = cal
        self.ns_per_tick = cal.ns_per_tick if cal.ok else 0.0

    # ---- construction ---------------------------------------------------------------------------
    def _setup_network(self, network, supply_rows, feeder_ohm) -> None:
        n = len(self.batch)
        self.network = network
        self.net = 0 if network is None else 1
        self.net_p = np.zeros(DC.N_NP)
        self.net_s = np.zeros(DC.N_NS)
        self.net_y = np.zeros(DC.N_NY)
        self.net_rf = np.zeros(n)
        self.net_kv = np.zeros((n, DC.N_KV))
        self.net_vt = np.zeros(n)
        self.net_ia = np.zeros(n)
        self.net_pa = np.zeros(n)
        # the network outputs after every step of the last frame (row k: step k; core.physics.dc_network NY)
        self.net_rec = np.zeros((self.steps_per_frame if network is not None else 0, DC.N_NY))
        if network is None:
            return
        self.net_p[:] = network.parameter_row(self.dt)
        if supply_rows is not None:
            self.net_kv[:] = supply_rows
        if feeder_ohm is not None:
            self.net_rf[:] = feeder_ohm
        self.reset_network()

    def reset_network(self) -> None:
        """The network at its no-load steady state (bus and terminals at the source EMF, energies
        0) and every EMA's supply coefficients at that voltage."""
        if not self.net:
            return
        DC.network_reset(self.net_p, self.net_s, self.net_y, self.net_rf, self.net_vt, self.net_ia)
        DR.set_supply_rows(self.batch.C, self.net_vt, self.net_kv)
        if getattr(self, "BB", None) is not None:
            self.load_lanes()

    def _setup_lanes(self) -> None:
        """Blocks of the lane kernel: runs of consecutive rows with the same level flags, cut into
        blocks of at most ``core.soa.W`` lanes."""
        b = self.batch
        a0s, nls = [], []
        a, n = 0, len(b)
        while a < n:
            e = a + 1
            while e < n and e - a < SOA.W and np.array_equal(b.FL[e], b.FL[a]):
                e += 1
            a0s.append(a)
            nls.append(e - a)
            a = e
        self.A0 = np.array(a0s, dtype=np.int64)
        self.NL = np.array(nls, dtype=np.int64)
        nb = len(a0s) if self.lanes else 0
        self.BB = aligned_zeros((nb, SOA.N_ROWS * SOA.W))
        self.UB = aligned_zeros((nb, L.N_INPUTS * SOA.W))
        self.CB = aligned_zeros((nb, SOA.N_SCALAR_COEFFS * SOA.W))
        if not self.lanes:
            self.A0 = self.A0[:0]
            self.NL = self.NL[:0]
        self.load_lanes()

    def load_lanes(self) -> None:
        """Reload the lane blocks from the rows (after ``batch.X``, ``KS``, ``Y`` or ``C`` were
        changed from outside the frame calls)."""
        if self.lanes:
            b = self.batch
            DR.lanes_pack(b.X, b.KS, b.Y, b.U, b.C, self.A0, self.NL, self.BB, self.UB, self.CB)

    @classmethod
    def from_rig(cls, rig, kernel: str = "lanes") -> RigRuntime:
        from ironbird.sim.model import Model

        units = len(rig.actuators) + len(rig.servos)
        w = 2.0 * math.pi * rig.frequency_hz
        models, names, man = [], [], []
        errors = []
        protos: dict = {}  # one coefficient build per (parameter set, level)
        for i, a in enumerate(rig.actuators):
            ps = rig.param_sets[a.name]
            try:
                key = (id(ps), a.level)
                if key not in protos:
                    protos[key] = Model(ps, a.level, rod_position_m=0.0)
                proto = protos[key]
                # a copy shares the (immutable) parameter set and level, owns its arrays
                m = copy.deepcopy(proto, {id(proto.params): proto.params, id(proto.level): proto.level})
                m.reset(a.rod_position_m)
            except ValueError as exc:
                errors.append(
                    InputError(
                        rig.source, f"{a.label}.rod_position_m", str(exc), value=a.rod_position_m, unit="m"
                    )
                )
                continue
            models.append(m)
            names.append(a.name)
            phase = math.radians(a.phase_deg) if a.phase_deg is not None else 2 * math.pi * i / units
            man.append((a.rod_position_m, a.command_amplitude_m, a.hinge_moment_amplitude_nm, w, phase))
        if errors:
            raise errors[0] if len(errors) == 1 else InputErrors(errors)
        rows, x0s, sman = [], [], []
        for j, s in enumerate(rig.servos):
            rows.append(
                servo_params_row(
                    s.order,
                    s.bandwidth_hz,
                    s.damping_ratio,
                    s.rate_limit_m_s,
                    s.stroke_min_m,
                    s.stroke_max_m,
                    s.efficiency,
                    s.idle_power_w,
                    1.0 / rig.step_rate_hz,
                    s.load_max_n,
                )
            )
            x0s.append(s.position_m)
            i = len(rig.actuators) + j
            phase = math.radians(s.phase_deg) if s.phase_deg is not None else 2 * math.pi * i / units
            sman.append((s.position_m, s.command_amplitude_m, s.load_amplitude_n, w, phase))
        batch = ModelBatch.from_models(models, names) if models else _empty_batch()
        servos = ServoBank(rows, x0s, [s.name for s in rig.servos])
        net = getattr(rig, "dc_network", None)
        supply = feeders = None
        if net is not None:
            supply = np.array([supply_row(rig.param_sets[a.name]) for a in rig.actuators]).reshape(
                -1, DC.N_KV
            )
            feeders = np.array(
                [
                    net.feeder_resistance_ohm if a.feeder_resistance_ohm is None else a.feeder_resistance_ohm
                    for a in rig.actuators
                ],
                dtype=np.float64,
            )
        return cls(
            batch,
            servos,
            np.array(man, dtype=np.float64).reshape(-1, F.N_MAN),
            np.array(sman, dtype=np.float64).reshape(-1, F.N_MAN),
            rig.step_rate_hz,
            rig.steps_per_frame,
            rig.ramp_s,
            rig.name,
            rig.source,
            kernel=kernel,
            network=net,
            supply_rows=supply,
            feeder_ohm=feeders,
        )

    # ---- the frame ---------------------------------------------------------------------------------
    def frame(self, t_s: float, n: int | None = None) -> int:
        """One frame of n steps (default steps_per_frame) at scenario time t_s; returns the
        cycle-counter ticks of the EMA stepping."""
        a = self._args
        if a is None or a[1][1] is not self.step_hist.bins:  # (the console moves the histogram)
            a = self._args = self._frame_args()
            self._pargs = None
        tel = self.telemetry
        if tel is not None:
            # the console attached: the same frame and the telemetry copy in one compiled call
            # (rt.telemetry.published_frame), its arguments after t and n one prebuilt tuple
            pa = self._pargs
            if pa is None or pa[0] is not tel or pa[1] != self.drive:
                args = (*a[0], self.ramp_s, self.col_pos, self.col_hinge, self.drive, *a[1], self.net, *a[2])
                pa = self._pargs = (tel, self.drive, (*args, *tel[1]))
            return tel[0](t_s, self.steps_per_frame if n is None else n, *pa[2])
        return F.rig_frame(
            *a[0],
            t_s,
            self.ramp_s,
            self.col_pos,
            self.col_hinge,
            self.drive,
            self.steps_per_frame if n is None else n,
            *a[1],
            self.net,
            *a[2],
        )

    def _frame_args(self, rows: int | None = None, srows: int | None = None):
        """The array arguments of ``frame.rig_frame`` (the first rows/srows units), built once:
        the Python side of a frame is one call (the arrays are changed in place, never
        replaced)."""
        b = self.batch
        s = self.servos
        rows = len(b) if rows is None else rows
        srows = len(s) if srows is None else srows
        nb = self.A0.shape[0] if rows else 0
        head = (
            b.X[:rows],
            b.KS[:rows],
            b.U[:rows],
            b.C[:rows],
            b.FL[:rows],
            b.Y[:rows],
            s.S[:srows],
            s.KS[:srows],
            s.P[:srows],
            s.U[:srows],
            s.Y[:srows],
            self.man[:rows],
            self.sman[:srows],
        )
        mid = (
            self.cyc,
            self.step_hist.bins,
            self.step_hist.acc,
            self.ns_per_tick,
            1 if self.lanes else 0,
            self.A0[:nb],
            self.NL[:nb],
            self.BB[:nb],
            self.UB[:nb],
            self.CB[:nb],
        )
        tail = (
            self.net_p,
            self.net_s,
            self.net_y,
            self.net_rf[:rows],
            self.net_kv[:rows],
            self.net_vt[:rows],
            self.net_ia[:rows],
            self.net_pa[:rows],
            self.net_rec,
            self.probe_rec,
            self.probe_row,
        )
        return head, mid, tail

    def warm(self) -> None:
        """Compile and touch the frame kernel without changing any model (a zero-row call)."""
        head, mid, tail = self._frame_args(0, 0)
        F.rig_frame(
            *head,
            0.0,
            self.ramp_s,
            self.col_pos,
            self.col_hinge,
            self.drive,
            self.steps_per_frame,
            *mid,
            0,
            *tail,
        )

    # ---- reporting -----------------------------------------------------------------------------------
    @property
    def n_actuators(self) -> int:
        return len(self.batch)

    @property
    def n_servos(self) -> int:
        return len(self.servos)

    def input_counts(self) -> dict[str, int]:
        """Rejected inputs over all units: non-finite (held) and out-of-range (clamped)."""
        m = self.batch.status_totals() if len(self.batch) else {}
        s = self.servos.status_totals()
        return {
            "nonfinite_inputs": m.get("nonfinite_inputs", 0) + s["nonfinite_inputs"],
            "clamped_inputs": m.get("clamped_inputs", 0) + s["clamped_inputs"],
        }

    def network_summary(self) -> dict:
        """The DC network since its last reset: bus voltage range, peaks, energies (empty without
        a network)."""
        if not self.net:
            return {}
        s, y = self.net_s, self.net_y
        e_cap = 0.5 * self.net_p[DC.NP_C] * s[DC.NS_V] ** 2 - s[DC.NS_E_CAP0]
        return {
            "bus_voltage_v": float(y[DC.NY_V]),
            "source_current_a": float(y[DC.NY_IS]),
            "chopper_power_w": float(y[DC.NY_PCH]),
            "min_bus_voltage_v": float(s[DC.NS_V_MIN]),
            "max_bus_voltage_v": float(s[DC.NS_V_MAX]),
            "peak_source_power_w": float(s[DC.NS_P_SRC_MAX]),
            "peak_load_power_w": float(s[DC.NS_P_LOAD_MAX]),
            "peak_regenerated_power_w": float(max(0.0, -s[DC.NS_P_LOAD_MIN])),
            "peak_chopper_power_w": float(s[DC.NS_P_CH_MAX]),
            "source_energy_j": float(s[DC.NS_E_SRC]),
            "load_energy_j": float(s[DC.NS_E_LOAD]),
            "regenerated_energy_j": float(s[DC.NS_E_REGEN]),
            "feeder_loss_j": float(s[DC.NS_E_FEED]),
            "chopper_energy_j": float(s[DC.NS_E_CH]),
            "capacitor_energy_change_j": float(e_cap),
            "source_limited_steps": int(s[DC.NS_LIMIT_STEPS]),
            "chopper_on_steps": int(s[DC.NS_CH_STEPS]),
            "undervoltage_steps": int(s[DC.NS_FLOOR_STEPS]),
            "steps": int(s[DC.NS_STEPS]),
        }

    def health_counts(self) -> dict[str, int]:
        """Model events over all EMAs that a test engineer must see: safe-state resets after a
        non-finite state, steps with a surface outside its linkage's working range."""
        m = self.batch.status_totals() if len(self.batch) else {}
        return {k: m.get(k, 0) for k in ("nonfinite_resets", "linkage_range_steps")}

    def snapshot(self) -> dict:
        """Final positions and power of every unit."""
        out = {}
        ix = L.OUTPUT_NAMES.index("rod_position_m")
        ip = L.OUTPUT_NAMES.index("dc_power_w")
        for a, name in enumerate(self.batch.names):
            out[name] = {
                "kind": "ema",
                "level": self.batch.levels[a],
                "rod_position_m": float(self.batch.Y[a, ix]),
                "dc_power_w": float(self.batch.Y[a, ip]),
            }
        from ironbird.core.physics import servo as SV

        for j, name in enumerate(self.servos.names):
            out[name] = {
                "kind": "servo",
                "position_m": float(self.servos.Y[j, SV.SY_POS]),
                "power_w": float(self.servos.Y[j, SV.SY_POWER]),
            }
        return out


KERNELS = ("lanes", "rows")
ALIGN_BYTES = 64  # a cache line, the width of an AVX-512 register


def aligned_zeros(shape) -> np.ndarray:
    """A C-ordered float64 array of zeros starting on a 64-byte boundary (each row of a lane block
    is a multiple of 64 bytes long, so every row starts on one too): the lane kernel's vector
    loads and stores then never split a cache line (numpy alone aligns to 16 bytes)."""
    n = int(np.prod(shape))
    raw = np.zeros(n + ALIGN_BYTES // 8)
    off = (-raw.ctypes.data % ALIGN_BYTES) // 8
    return raw[off : off + n].reshape(shape)


def supply_row(ps) -> np.ndarray:
    """``core.physics.dc_network`` supply constants (KV row) of a parameter set."""
    g = ps.__getitem__
    row = np.zeros(DC.N_KV)
    row[DC.KV_MOD] = g("inverter.max_modulation")
    row[DC.KV_TDEAD] = g("inverter.dead_time_s")
    row[DC.KV_FPWM] = g("inverter.pwm_frequency_hz")
    row[DC.KV_VF] = g("inverter.device_drop_v")
    row[DC.KV_FWSHARE] = g("controller.field_weakening_voltage_share")
    row[DC.KV_FW] = 1.0 if g("controller.field_weakening") else 0.0
    return row


def _empty_batch() -> ModelBatch:
    z = lambda w, dt=np.float64: np.zeros((0, w), dtype=dt)  # noqa: E731
    return ModelBatch(
        z(L.N_STATES),
        z(L.N_KSTATES, np.int64),
        z(L.N_INPUTS),
        z(L.N_COEFFS),
        z(L.N_FLAGS, np.int64),
        z(L.N_OUTPUTS),
        [],
        [],
    )
