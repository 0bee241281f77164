"""A rig turned into preallocated arrays and one compiled frame call.

:class:`RigRuntime` holds the stacked EMA models (:class:`ModelBatch`), the simplified servos
(:class:`ServoBank`), the manoeuvre coefficients, the per-step cycle buffer and the step-TET
histogram.  ``frame(t_s, n)`` runs one frame of n steps for everything; the executive calls it
on its time grid.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ironbird.core import layout as L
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
    ):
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
        self.cyc = np.zeros((max(len(batch), 1), self.steps_per_frame), dtype=np.int64)
        self.step_hist = Histogram()
        cal = calibrate()
        self.calibration = cal
        self.ns_per_tick = cal.ns_per_tick if cal.ok else 0.0

    # ---- construction ---------------------------------------------------------------------------
    @classmethod
    def from_rig(cls, rig) -> RigRuntime:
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
        )

    # ---- the frame ---------------------------------------------------------------------------------
    def frame(self, t_s: float, n: int | None = None) -> int:
        """One frame of n steps (default steps_per_frame) at scenario time t_s; returns the
        cycle-counter ticks of the EMA stepping."""
        b = self.batch
        s = self.servos
        return F.rig_frame(
            b.X,
            b.KS,
            b.U,
            b.C,
            b.FL,
            b.Y,
            s.S,
            s.KS,
            s.P,
            s.U,
            s.Y,
            self.man,
            self.sman,
            t_s,
            self.ramp_s,
            self.col_pos,
            self.col_hinge,
            self.drive,
            self.steps_per_frame if n is None else n,
            self.cyc,
            self.step_hist.bins,
            self.step_hist.acc,
            self.ns_per_tick,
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
