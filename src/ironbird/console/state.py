"""The console's view of a running loop: the telemetry ring read every tick, loop health and its
alarms, the fault commands (validated here, then again by the loop), the event log, the recorder.

Nothing here runs in the real-time process: it reads the ring (``rt.telemetry.RingReader``) and
writes the mailbox (``rt.telemetry.MailboxWriter``).
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np

from ironbird.core.drivers import timed as T
from ironbird.rt import telemetry as TM
from ironbird.rt.stats import Histogram

CHART_DECIMATION = 10  # 500 Hz frames -> 50 Hz chart samples
TET_EDGES_US = np.linspace(0.0, 2000.0, 101)  # the frame TET histogram on the page (20 us bins)
DRAIN_S = 0.01  # the drain thread empties the ring this often (the ring holds ~0.5 s)
WINDOW_FRAMES = 2500  # the p99 / CPU-share window: 5 s of 500 Hz frames
ALARM_HOLD_S = 5.0  # at most one alarm event per counter in this time
ALARM_COUNTERS = (
    ("overruns", "overruns"),
    ("skipped", "skipped frames"),
    ("link_lost", "link: input frames lost"),
    ("link_late", "link: input frames late"),
    ("link_malformed", "link: malformed datagrams"),
    ("link_foreign", "link: foreign datagrams"),
    ("link_safe_entries", "link: safe-state entries"),
    ("commands_refused", "commands refused by the loop"),
)


class ConsoleError(Exception):
    """A command the console refuses (the message goes back to the page)."""


class ConsoleState:
    def __init__(self, seg: TM.Segment, record_dir: str | Path = "ironbird_console"):
        self.seg = seg
        self.meta = seg.meta()
        self.reader = TM.RingReader(seg)
        self.mailbox = TM.MailboxWriter(seg)
        m = self.meta
        self.actuators = [a["name"] for a in m["actuators"]]
        self.servos = list(m["servos"])
        self.n_ema, self.n_servo = len(self.actuators), len(self.servos)
        self.ema_signals = list(m["ema_signals"])
        self.ema_units = dict(zip(m["ema_signals"], m["ema_units"]))
        self.servo_signals = list(m["servo_signals"])
        self.servo_units = dict(zip(m["servo_signals"], m["servo_units"]))
        self.bus_signals = [b[0] for b in m.get("bus_signals", [])]
        self.bus_units = {b[0]: b[1] for b in m.get("bus_signals", [])}
        self.bus_off = TM.bus_offset(len(m["actuators"]), len(m["servos"]))
        self.probe_signals = list(m.get("probe_signals", []))
        self.probe_units = dict(zip(self.probe_signals, m.get("probe_units", [])))
        self.probe_off = self.bus_off + len(self.bus_signals)
        self.step_rate_hz = float(m["step_rate_hz"])
        self.frame_names = [f[0] for f in m["frame_fields"]]
        self.frame_units = {f[0]: f[1] for f in m["frame_fields"]}
        self.nse = len(self.ema_signals)
        self.faults = m["faults"]
        self.supported = m["supported"]
        self.period_s = float(m["period_s"])
        self.record_dir = Path(record_dir)
        self.latest: np.ndarray | None = None
        self.events: list[dict] = []
        self.console_refused = 0
        self.frames_read = 0
        self.started_wall = time.time()
        # loop health
        self._tet = np.zeros(WINDOW_FRAMES)
        self._late = np.zeros(WINDOW_FRAMES)
        self._nwin = 0
        self._pos = 0
        self.tet_hist = np.zeros(len(TET_EDGES_US) - 1, np.int64)
        self.tet_over = 0
        self.tet_max_us = 0.0
        self.late_max_us = 0.0
        self._prev_counters: dict[str, float] | None = None
        self._alarm_t: dict[str, float] = {}
        self._resets_seen: set[int] = set()
        self._lost_seen = 0
        self._chart_phase = 0
        self.recorder: Recorder | None = None
        self.last_recording: dict | None = None
        self._step_hist = Histogram(seg.hist_bins, seg.hist_acc)
        self._lock = threading.Lock()
        self._pending: list[np.ndarray] = []
        self._drain: threading.Thread | None = None
        self._stop = threading.Event()

    def start_drain(self) -> None:
        """A thread that empties the ring every DRAIN_S into a queue that :meth:`poll` takes: the
        ring is small (it stays in the loop core's cache) and the page's tick may be late on a
        loaded machine; the thread keeps the console from falling a ring behind."""
        if self._drain is not None:
            return

        def loop():
            while not self._stop.wait(DRAIN_S):
                with self._lock:
                    rows = self.reader.read()
                    if rows.shape[0]:
                        self._pending.append(rows)

        self._drain = threading.Thread(target=loop, name="ironbird-console-drain", daemon=True)
        self._drain.start()

    def stop_drain(self) -> None:
        self._stop.set()
        if self._drain is not None:
            self._drain.join(timeout=1.0)
            self._drain = None

    # ---- columns ----------------------------------------------------------------------------------
    def ema_col(self, a: int, signal: str) -> int:
        return TM.N_FRAME + a * self.nse + self.ema_signals.index(signal)

    def servo_col(self, j: int, signal: str) -> int:
        return (
            TM.N_FRAME
            + self.n_ema * self.nse
            + j * len(self.servo_signals)
            + self.servo_signals.index(signal)
        )

    def column(self, key: str) -> tuple[int, str, str | None]:
        """``actuator.signal``, ``servo.signal`` or a frame field -> (column, unit, group)."""
        if key in self.frame_units:
            return self.frame_names.index(key), self.frame_units[key], None
        unit_name, _, sig = key.rpartition(".")
        if unit_name in self.actuators and sig in self.ema_units:
            return self.ema_col(self.actuators.index(unit_name), sig), self.ema_units[sig], unit_name
        if unit_name in self.servos and sig in self.servo_units:
            return self.servo_col(self.servos.index(unit_name), sig), self.servo_units[sig], unit_name
        if key in self.bus_units:
            return self.bus_off + self.bus_signals.index(key), self.bus_units[key], "dc_network"
        raise ConsoleError(
            f"unknown signal {key!r} (ACTUATOR.SIGNAL, SERVO.SIGNAL, a bus_* signal or a loop field)"
        )

    # ---- the tick ---------------------------------------------------------------------------------
    def poll(self) -> np.ndarray:
        """Read every new frame: health, alarms, the recorder.  Returns the new rows."""
        with self._lock:
            parts = self._pending
            self._pending = []
            rows = self.reader.read()
        if parts:
            rows = np.concatenate([*parts, rows]) if rows.shape[0] else np.concatenate(parts)
        if rows.shape[0]:
            self.latest = rows[-1]
            self.frames_read += rows.shape[0]
            self._health(rows)
            if self.recorder is not None:
                self.recorder.add(rows)
        self._alarms()
        return rows

    def running(self) -> bool:
        return self.reader.state() == TM.STATE_RUNNING

    def _health(self, rows: np.ndarray) -> None:
        valid = rows[:, TM.F_KPREV] >= 0
        tet = rows[valid, TM.F_REC0 + 1] * 1e-3
        late = rows[valid, TM.F_REC0] * 1e-3
        if tet.size:
            h, _ = np.histogram(tet, bins=TET_EDGES_US)
            self.tet_hist += h
            self.tet_over += int((tet >= TET_EDGES_US[-1]).sum())
            self.tet_max_us = max(self.tet_max_us, float(tet.max()))
            self.late_max_us = max(self.late_max_us, float(late.max()))
            for arr_src, arr in ((tet, self._tet), (late, self._late)):
                n = min(arr_src.size, WINDOW_FRAMES)
                idx = (self._pos + np.arange(n)) % WINDOW_FRAMES
                arr[idx] = arr_src[-n:]
            self._pos = (self._pos + min(tet.size, WINDOW_FRAMES)) % WINDOW_FRAMES
            self._nwin = min(self._nwin + tet.size, WINDOW_FRAMES)
        # safe-state resets of a model (status bit) appear as alarms too
        bit = next(v for n, v, _ in self.meta["status_bits"] if n == "nonfinite_reset")
        for a in range(self.n_ema):
            st = rows[:, self.ema_col(a, "status")].astype(np.int64)
            if (st & bit).any() and a not in self._resets_seen:
                self._resets_seen.add(a)
                self.log("alarm", actuator=self.actuators[a], message="non-finite state: actuator reset")

    def _counters(self) -> dict[str, float]:
        r = self.latest
        out = {name: float(r[self.frame_names.index(name)]) for name, _ in ALARM_COUNTERS}
        return out

    def _alarms(self) -> None:
        if self.reader.lost > self._lost_seen:
            self.log(
                "alarm",
                message=f"console fell behind: telemetry frames lost {self._lost_seen} -> {self.reader.lost} "
                "(the loop is not affected)",
            )
            self._lost_seen = self.reader.lost
        if self.latest is None:
            return
        now = self._counters()
        if self._prev_counters is None:
            self._prev_counters = now  # what happened before the console attached is no alarm
            return
        t = time.monotonic()
        for key, label in ALARM_COUNTERS:
            # one event per counter and ALARM_HOLD_S at most (a counter that moves every frame
            # would flood the log), carrying the whole change since the last one
            if now[key] > self._prev_counters[key] and t - self._alarm_t.get(key, -1e9) >= ALARM_HOLD_S:
                self.log(
                    "alarm",
                    counter=key,
                    message=f"{label}: {int(self._prev_counters[key])} -> {int(now[key])}",
                )
                self._prev_counters[key] = now[key]
                self._alarm_t[key] = t

    def health(self) -> dict:
        r = self.latest
        n = self._nwin
        win = self._tet[:n] if n < WINDOW_FRAMES else self._tet
        lat = self._late[:n] if n < WINDOW_FRAMES else self._late
        out = {
            "frames_read": self.frames_read,
            "telemetry_lost": self.reader.lost,
            "console_refused": self.console_refused,
            "tet_frame_us": {
                "mean": float(win.mean()) if n else None,
                "p99": float(np.percentile(win, 99)) if n else None,
                "max": float(win.max()) if n else None,
                "max_all": self.tet_max_us,
            },
            "lateness_us": {
                "p99": float(np.percentile(lat, 99)) if n else None,
                "max": float(lat.max()) if n else None,
                "max_all": self.late_max_us,
            },
            "cpu_share": float(win.sum() * 1e-6 / (n * self.period_s)) if n else None,
        }
        sh = self._step_hist
        if sh.count:
            out["tet_step_us"] = {
                "mean": sh.mean * 1e-3,
                "p99": sh.quantile(0.99) * 1e-3,
                "max": sh.max * 1e-3,
                "count": sh.count,
            }
        if r is not None:
            for name in self.frame_names:
                if name.startswith(("link", "commands", "overruns", "skipped", "step_")):
                    out[name] = float(r[self.frame_names.index(name)])
        return out

    def histograms(self) -> dict:
        step = {}
        sh = self._step_hist
        if sh.count:
            bins = sh.bins.copy()
            nz = np.nonzero(bins)[0]
            lo, hi = int(nz[0]), int(nz[-1]) + 1
            edges = np.array([T.hist_bin_edges(i)[0] for i in range(lo, hi)] + [T.hist_bin_edges(hi - 1)[1]])
            # at most 60 bars on the page
            g = max(1, math.ceil((hi - lo) / 60))
            counts = [int(bins[lo + i : lo + i + g].sum()) for i in range(0, hi - lo, g)]
            step = {"edges_us": [float(edges[i]) * 1e-3 for i in range(0, hi - lo + 1, g)], "counts": counts}
        return {
            "tet_frame": {
                "edges_us": TET_EDGES_US.tolist(),
                "counts": self.tet_hist.tolist(),
                "over": self.tet_over,
            },
            "tet_step": step,
        }

    def tiles(self) -> dict:
        r = self.latest
        if r is None:
            return {}
        emas = []
        for a in range(self.n_ema):
            base = TM.N_FRAME + a * self.nse
            v = {s: float(r[base + i]) for i, s in enumerate(self.ema_signals)}
            arm = v["lever_arm_m"]
            # the surface-angle command: the rod command through the linkage's local lever arm
            beta_cmd = v["surface_angle_rad"] + (
                (v["position_cmd_m"] - v["rod_position_measured_m"]) / arm if abs(arm) > 1e-9 else 0.0
            )
            emas.append(
                {
                    "x": v["rod_position_m"],
                    "x_cmd": v["position_cmd_m"],
                    "beta": v["surface_angle_rad"],
                    "beta_cmd": beta_cmd,
                    "force": v["rod_force_n"],
                    "iq": v["i_q_a"],
                    "tw": v["winding_temperature_k"],
                    "power": v["dc_power_w"],
                    "status": int(v["status"]),
                    "faults": [v[f] for f in self.meta["fault_inputs"]],
                }
            )
        servos = []
        for j in range(self.n_servo):
            servos.append(
                {
                    "x": float(r[self.servo_col(j, "position_m")]),
                    "x_cmd": float(r[self.servo_col(j, "position_cmd_m")]),
                    "power": float(r[self.servo_col(j, "power_w")]),
                }
            )
        return {
            "t": float(r[TM.F_T]),
            "frame": int(r[TM.F_K]),
            "link": bool(r[TM.F_LINK]),
            "safe": bool(r[TM.F_LINK_SAFE]),
            "emas": emas,
            "servos": servos,
        }

    def chart(self, rows: np.ndarray, cols: list[int]) -> dict:
        """Every CHART_DECIMATION-th frame of ``rows`` (the phase kept across ticks)."""
        if not cols or not rows.shape[0]:
            return {"t": [], "y": [[] for _ in cols]}
        seq = rows[:, TM.F_SEQ].astype(np.int64)
        pick = rows[seq % CHART_DECIMATION == 0]
        return {"t": pick[:, TM.F_T].tolist(), "y": [pick[:, c].tolist() for c in cols]}

    # ---- the event log ----------------------------------------------------------------------------
    def log(self, kind: str, **fields) -> dict:
        r = self.latest
        ev = {
            "wall_time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())
            + f".{int(time.time() * 1000) % 1000:03d}Z",
            "rig_time_s": float(r[TM.F_T]) if r is not None else None,
            "kind": kind,
            **fields,
        }
        self.events.append(ev)
        return ev

    # ---- fault commands ----------------------------------------------------------------------------
    def parse_command(self, body: dict) -> tuple[np.ndarray, dict]:
        """A page's request -> a mailbox record (MB_* layout) and its description; ConsoleError
        with the reason for a malformed one."""
        if not isinstance(body, dict):
            raise ConsoleError("malformed request: expected a JSON object")
        kind = body.get("kind", "set")
        rec = np.zeros(TM.MB_LEN)
        rec[TM.MB_ONSET] = math.nan
        if kind == "clear":
            rec[TM.MB_KIND] = TM.KIND_CLEAR
            return rec, {"command": "clear all"}
        if kind != "set":
            raise ConsoleError(f"unknown command kind {kind!r} (allowed: set, clear)")
        act = body.get("actuator")
        if act not in self.actuators:
            raise ConsoleError(f"unknown actuator {act!r}")
        codes = [f["code"] for f in self.faults]
        fault = body.get("fault")
        if fault not in codes:
            raise ConsoleError(f"unknown fault {fault!r} (allowed: {', '.join(codes)})")
        f = self.faults[codes.index(fault)]
        value = _number(body.get("value"), "severity")
        onset = body.get("onset", "now")
        onset_s = math.nan if onset in (None, "", "now") else _number(onset, "onset time")
        ramp = body.get("ramp_s", 0.0)
        ramp_s = 0.0 if ramp in (None, "") else _number(ramp, "ramp time")
        rec[TM.MB_KIND] = TM.KIND_SET
        rec[TM.MB_ACT] = self.actuators.index(act)
        rec[TM.MB_FAULT] = f["index"]
        rec[TM.MB_VALUE] = value
        rec[TM.MB_ONSET] = onset_s
        rec[TM.MB_RAMP] = ramp_s
        desc = {
            "command": "set",
            "actuator": act,
            "fault": fault,
            "value": value,
            "onset_s": None if math.isnan(onset_s) else onset_s,
            "ramp_s": ramp_s,
        }
        return rec, desc

    def refusal(self, rec: np.ndarray) -> str | None:
        """The console's own check of a record (the loop checks it again)."""
        cur = None
        if self.latest is not None and self.n_ema:
            cur = [
                [float(self.latest[self.ema_col(a, s)]) for s in self.meta["fault_inputs"]]
                for a in range(self.n_ema)
            ]
        code = TM.check_command(rec, self.n_ema, self.supported, cur)
        if code == TM.OK:
            return None
        msg = TM.REASONS[code]
        if code in (TM.R_RANGE, TM.R_WHOLE):
            f = self.faults[int(rec[TM.MB_FAULT])]
            msg += (
                f": {rec[TM.MB_VALUE]:g} for {f['code']} ({f['input']}); allowed "
                f"{f['min']:g} ... {f['max']:g}{' (whole values)' if f['whole'] else ''}"
            )
        elif code == TM.R_LEVEL:
            a = int(rec[TM.MB_ACT])
            msg += f" ({self.actuators[a]} is level {self.meta['actuators'][a]['level']})"
        elif code == TM.R_RAMP:
            msg += f": {rec[TM.MB_RAMP]:g} s; allowed 0 ... {TM.MAX_RAMP_S:g} s"
        elif code == TM.R_ONSET:
            msg += f": {rec[TM.MB_ONSET]:g} s; allowed 0 ... {TM.MAX_ONSET_S:g} s of rig time"
        return msg

    def refuse(self, desc: dict, message: str, origin: str) -> dict:
        self.console_refused += 1
        return self.log("command", origin=origin, result="refused by the console", message=message, **desc)

    # ---- the recorder -------------------------------------------------------------------------------
    def start_recording(self, signals: list[str], path: str | None = None, rate: str = "frame") -> dict:
        """Record ``signals``: at the frame rate (any signal, every frame), or at the step rate
        (``rate="step"``: the signals of one EMA, every step of every frame, through the loop's
        probe: the console asks the loop for it through the mailbox and stops it at the end)."""
        if self.recorder is not None:
            raise ConsoleError(f"already recording to {self.recorder.path}")
        if not signals:
            raise ConsoleError("choose at least one signal to record")
        if rate not in ("frame", "step"):
            raise ConsoleError(f"unknown record rate {rate!r} (allowed: frame, step)")
        if rate == "frame":
            cols = [(s, *self.column(s)) for s in signals]
        else:
            cols = self._probe_columns(signals)
        self.record_dir.mkdir(parents=True, exist_ok=True)
        if path is None:
            stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
            tag = "" if rate == "frame" else f"_{cols[0][3]}_steps"
            path = self.record_dir / f"{self.meta['rig']}{tag}_{stamp}.parquet"
        if rate == "frame":
            self.recorder = Recorder(Path(path), cols, self.meta)
        else:
            a = self.actuators.index(cols[0][3])
            if self.mailbox.send(TM.KIND_PROBE, actuator=float(a)) is None:
                raise ConsoleError("the loop's mailbox is full: try again")
            self.recorder = StepRecorder(Path(path), cols, self.meta, a)
        hz = 1.0 / self.period_s if rate == "frame" else self.step_rate_hz
        self.log("record", message=f"recording started: {len(cols)} signal(s) at {hz:g} Hz to {path}")
        return {"path": str(path), "signals": [c[0] for c in cols], "rate_hz": hz}

    def _probe_columns(self, signals: list[str]):
        """(name, offset in a step's probe row, unit, actuator) of step-rate signals: one EMA's."""
        cols, owner = [], None
        for key in signals:
            unit_name, _, sig = key.rpartition(".")
            if unit_name not in self.actuators or sig not in self.probe_units:
                raise ConsoleError(
                    f"{key!r} cannot be recorded at the step rate: ACTUATOR.SIGNAL of an EMA, SIGNAL one of "
                    f"{', '.join(self.probe_signals)}"
                )
            if owner is not None and unit_name != owner:
                raise ConsoleError(
                    f"the step rate records one actuator: {owner!r} and {unit_name!r} were chosen"
                )
            owner = unit_name
            cols.append((key, self.probe_signals.index(sig), self.probe_units[sig], unit_name))
        return cols

    def stop_recording(self) -> dict:
        if self.recorder is None:
            raise ConsoleError("not recording")
        rec = self.recorder
        self.recorder = None
        if isinstance(rec, StepRecorder):
            self.mailbox.send(TM.KIND_PROBE, actuator=-1.0)
        self.log("record", message=f"recording stopped: {rec.rows} rows to {rec.path}")
        info = rec.close(self.events, lost=self.reader.lost)
        self.last_recording = info
        return info


def _number(v, what: str) -> float:
    if isinstance(v, bool):
        raise ConsoleError(f"malformed {what}: {v!r} is not a number")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ConsoleError(f"malformed {what}: {v!r} is not a number") from None
    if not math.isfinite(x):
        raise ConsoleError(f"{what} must be finite, not {v!r}")
    return x


class Recorder:
    """The chosen signals of every frame (500 Hz) into Parquet, the ``simulate --out`` format
    (``io.writers``: ``time_s`` then float64 columns with units, metadata in the schema), written
    in row groups as the frames come; ``sequence`` and ``frame`` columns let a reader check that no
    frame is missing.  The event log goes into the metadata and a ``.events.json`` beside it."""

    def __init__(self, path: Path, cols, meta: dict, extra=()):
        import pyarrow.parquet as pq

        from ironbird.io.writers import _parquet_schema

        self.path = path
        self.cols = cols
        self.meta = meta
        self.rate_hz = 1.0 / float(meta["period_s"])
        self.names = ["sequence", "frame", *extra, *[c[0] for c in cols]]
        self.units = {
            "time_s": "s",
            "sequence": "1",
            "frame": "1",
            **dict.fromkeys(extra, "1"),
            **{c[0]: c[2] for c in cols},
        }
        self.schema = _parquet_schema(self.units, None)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = pq.ParquetWriter(path, self.schema)
        self.idx = np.array([TM.F_T, TM.F_SEQ, TM.F_K, *[c[1] for c in cols]], np.int64)
        self.buf: list[np.ndarray] = []
        self.nbuf = 0
        self.rows = 0
        self.frames = 0
        self.first_seq: int | None = None
        self.last_seq: int | None = None
        self.gaps = 0
        self.started = time.time()

    def add(self, rows: np.ndarray) -> None:
        part = rows[:, self.idx]
        self._sequence(part[:, 1].astype(np.int64))
        self._append(part)

    def _sequence(self, seq: np.ndarray) -> None:
        self.frames += seq.size
        if self.first_seq is None:
            self.first_seq = int(seq[0])
        elif seq[0] != self.last_seq + 1:
            self.gaps += 1
        self.gaps += int((np.diff(seq) != 1).sum())
        self.last_seq = int(seq[-1])

    def _append(self, part: np.ndarray) -> None:
        self.buf.append(part)
        self.nbuf += part.shape[0]
        self.rows += part.shape[0]
        if self.nbuf >= 2500:
            self._flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if not self.buf:
            return
        data = np.concatenate(self.buf)
        arrays = [pa.array(data[:, i]) for i in range(data.shape[1])]
        self.writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        self.buf, self.nbuf = [], 0

    def close(self, events: list[dict], lost: int = 0) -> dict:
        import base64

        from ironbird._version import __version__
        from ironbird.io.writers import _parquet_metadata

        self._flush()
        groups = {c[0]: c[3] for c in self.cols if c[3] is not None}
        metadata = {
            "source": "ironbird console",
            "ironbird_version": __version__,
            "rig": self.meta["rig"],
            "rig_source": self.meta["source"],
            "record_rate_hz": self.rate_hz,
            "frames": self.frames,
            "rows": self.rows,
            "first_sequence": self.first_seq,
            "last_sequence": self.last_seq,
            "sequence_gaps": self.gaps,
            "telemetry_lost_frames": lost,
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(self.started)),
            "complete": True,
            "signal_groups": groups,
            "events": events,
        }
        final = {**(self.schema.metadata or {}), **_parquet_metadata(self.units, metadata)}
        arrow = base64.b64encode(self.schema.with_metadata(final).serialize().to_pybytes())
        kv = {k.decode(): v.decode() for k, v in final.items()}
        self.writer.add_key_value_metadata({**kv, "ARROW:schema": arrow.decode()})
        self.writer.close()
        side = self.path.with_name(self.path.name + ".events.json")
        side.write_text(json.dumps(events, indent=1), encoding="utf-8")
        return {
            "path": str(self.path),
            "events_path": str(side),
            "frames": self.frames,
            "rows": self.rows,
            "rate_hz": self.rate_hz,
            "signals": [c[0] for c in self.cols],
            "sequence_gaps": self.gaps,
            "first_sequence": self.first_seq,
            "last_sequence": self.last_seq,
        }


class StepRecorder(Recorder):
    """One EMA's signals after every step (the step rate, 12 kHz on the half wing), from the
    probe block of each frame the loop published with that EMA probed: rows ``time_s`` (the end of
    the step: ``k * period + (s + 1) * dt``), ``sequence``, ``frame``, ``step`` (s, 0 ...
    steps_per_frame - 1), then the signals; frames before the loop took the probe on are skipped
    (``sequence_gaps`` counts a frame missing between the first and the last)."""

    def __init__(self, path: Path, cols, meta: dict, actuator: int):
        super().__init__(path, cols, meta, extra=("step",))
        self.actuator = actuator
        n_ema, n_servo = len(meta["actuators"]), len(meta["servos"])
        self.off = TM.bus_offset(n_ema, n_servo) + len(meta.get("bus_signals", []))
        self.nps = len(meta["probe_signals"])
        self.steps = int(meta["steps_per_frame"])
        self.dt = 1.0 / float(meta["step_rate_hz"])
        self.rate_hz = float(meta["step_rate_hz"])
        self.pick = np.array([c[1] for c in cols], np.int64)

    def add(self, rows: np.ndarray) -> None:
        on = (rows[:, TM.F_PROBE] == self.actuator) & (rows[:, TM.F_PROBE_STEPS] == self.steps)
        rows = rows[on]
        if not rows.shape[0]:
            return
        seq = rows[:, TM.F_SEQ].astype(np.int64)
        self._sequence(seq)
        n, m = rows.shape[0], self.steps
        block = rows[:, self.off : self.off + m * self.nps].reshape(n, m, self.nps)[:, :, self.pick]
        k = rows[:, TM.F_K]
        s = np.arange(m, dtype=np.float64)
        part = np.empty((n * m, 4 + len(self.cols)))
        part[:, 0] = (k[:, None] * (m * self.dt) + (s[None, :] + 1.0) * self.dt).ravel()
        part[:, 1] = np.repeat(rows[:, TM.F_SEQ], m)
        part[:, 2] = np.repeat(k, m)
        part[:, 3] = np.tile(s, n)
        part[:, 4:] = block.reshape(n * m, len(self.cols))
        self._append(part)
