"""Interface control document (ICD): which value sits at which index of the link's datagrams.

An ICD is a TOML file generated from a rig (``ironbird icd --rig F --out F.toml``) and editable:

    [icd]
    version = 1                      # of this ICD layout
    rig = "half_wing"                # the rig it was made for (checked when loaded)
    pattern = "{actuator}.{signal}"  # how the names below were made (informative once written)
    frame_rate_hz = 500.0            # one datagram per frame and direction

    [link]
    format = "villas.binary"         # the wire format: villas.binary | protobuf | villas.human
    vectorize = 1                    # samples per output datagram (VILLASnode out.vectorize)
    timeout_s = 0.1                  # peer silence beyond this -> safe state
    safe_state = "hold_brake"        # hold_brake | hold | neutral
    max_age_s = 0.0                  # > 0: frames whose peer timestamp is older are late (same clock)
    peer_source_index = -1           # accept only this VILLAS source index (-1: any)
    source_index = 0                 # source index of the server's frames

    [inputs]                         # peer -> server, one datagram per frame
    signals = [
      { index = 0, name = "aileron_inboard.position_cmd", actuator = "aileron_inboard",
        signal = "position_cmd", unit = "m", type = "float" },
      ...
    ]

    [outputs]                        # server -> peer
    signals = [ ... ]

``index`` is the position in the datagram (0 .. count-1, each once); ``name`` is free (unique over
both directions; the generator makes it from ``pattern``, e.g. ``"EMA_{ACTUATOR}_{SIGNAL}"``);
``actuator`` + ``signal`` say what the value is: an EMA's signals are the step's inputs and
outputs of ``core.catalog`` under their ICD names (``Signal.icd``; ``Signal.slot`` orders the
generated ones), whole-valued ones also as integers.  A signal left out of the ICD is not exchanged
(an input keeps its initial value).  Loading checks every entry against the rig and reports every
problem of the file at once, each naming the file, the key, the value, what is allowed and the
closest match.
"""

from __future__ import annotations

import json
import re
import string
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ironbird.config.fields import Errors, Field, finite_float, read_table, table_schema
from ironbird.config.toml import read_toml
from ironbird.core import catalog as C
from ironbird.core.physics import servo as SV
from ironbird.errors import InputError, close_match
from ironbird.link.codec import MAX_VALUES, TYPE_CODES
from ironbird.link.formats import FORMATS, MAX_SAMPLES, max_sample_bytes, max_vectorize

ICD_VERSION = 1
FORMAT = "villas.binary"
DEFAULT_PATTERN = "{actuator}.{signal}"
PLACEHOLDERS = ("actuator", "ACTUATOR", "signal", "SIGNAL")
SAFE_STATES = ("hold_brake", "hold", "neutral")
LINK, BUS = "link", "bus"  # pseudo actuators of the global outputs

KIND_EMA, KIND_SERVO, KIND_GLOBAL = 0, 1, 2

# global output slots (server.py fills them every frame)
(
    G_FRAME,
    G_TIME,
    G_STATE,
    G_FLAGS,
    G_ECHO_SEQ,
    G_ECHO_SEC,
    G_ECHO_NSEC,
    G_OVERRUNS,
    G_OVERRUN,
    G_RECEIVED,
    G_LOST,
    G_LATE,
    G_MALFORMED,
    G_FOREIGN,
    G_BUS_POWER,
    G_BUS_CURRENT,
    G_BUS_VOLTAGE,
    G_SOURCE_CURRENT,
    G_SOURCE_POWER,
    G_CHOPPER_POWER,
) = range(20)
N_GLOBALS = 20

# link state (link.state) and flag bits (link.flags and every unit's "flags")
STATE_OK, STATE_SAFE, STATE_WAITING = 0, 1, 2
FLAG_SAFE, FLAG_WAITING, FLAG_OVERRUN, FLAG_STALE = 1, 2, 4, 8

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.:/\-]*$")


@dataclass(frozen=True)
class SignalDef:
    signal: str
    unit: str
    types: tuple[str, ...]  # allowed wire types, the first is the generator's choice
    kind: int  # KIND_EMA / KIND_SERVO: a row of the unit; KIND_GLOBAL
    column: int
    description: str


def _types(sig) -> tuple[str, ...]:
    """Wire types of a catalogue signal: whole values also as integers (the first is generated)."""
    return ("float",) if sig.kind == "continuous" else ("integer", "float")


def _catalogs():
    ema_in = {
        s.icd: SignalDef(s.icd, s.unit, _types(s), KIND_EMA, i, s.meaning) for i, s in enumerate(C.INPUTS)
    }
    ema_out = {
        s.icd: SignalDef(s.icd, s.unit, _types(s), KIND_EMA, i, s.meaning) for i, s in enumerate(C.OUTPUTS)
    }
    flags = SignalDef(
        "flags",
        "1",
        ("integer", "float"),
        KIND_GLOBAL,
        G_FLAGS,
        "link flags: 1 safe state (peer timeout), 2 waiting for the first peer frame, "
        "4 this frame overran its deadline, 8 no new input this frame",
    )
    ema_out["flags"] = flags
    servo_in = {
        "position_cmd": SignalDef(
            "position_cmd", "m", ("float",), KIND_SERVO, SV.SU_CMD, "position command of the simplified servo"
        ),
        "load": SignalDef(
            "load",
            "N",
            ("float",),
            KIND_SERVO,
            SV.SU_LOAD,
            "load force on the servo; positive opposes extension",
        ),
    }
    servo_out = {
        "position": SignalDef("position", "m", ("float",), KIND_SERVO, SV.SY_POS, "servo position"),
        "velocity": SignalDef("velocity", "m/s", ("float",), KIND_SERVO, SV.SY_VEL, "servo velocity"),
        "power": SignalDef(
            "power",
            "W",
            ("float",),
            KIND_SERVO,
            SV.SY_POWER,
            "electrical power drawn (estimate: idle + mechanical / efficiency)",
        ),
        "load_applied": SignalDef(
            "load_applied",
            "N",
            ("float",),
            KIND_SERVO,
            SV.SY_LOAD,
            "load force applied (after the input clamp)",
        ),
        "flags": flags,
    }
    i_ = ("integer",)
    link_out = {
        "frame": SignalDef(
            "frame", "1", i_, KIND_GLOBAL, G_FRAME, "server frame index (the executive's time grid)"
        ),
        "time": SignalDef(
            "time", "s", ("float",), KIND_GLOBAL, G_TIME, "simulated time at the end of this frame"
        ),
        "state": SignalDef(
            "state",
            "1",
            i_,
            KIND_GLOBAL,
            G_STATE,
            "0 normal, 1 safe state (peer timeout), 2 waiting for the first peer frame",
        ),
        "flags": flags,
        "echo_sequence": SignalDef(
            "echo_sequence",
            "1",
            i_,
            KIND_GLOBAL,
            G_ECHO_SEQ,
            "sequence number of the last input frame applied (uint32 as int32)",
        ),
        "echo_ts_sec": SignalDef(
            "echo_ts_sec", "s", i_, KIND_GLOBAL, G_ECHO_SEC, "its header timestamp, seconds (uint32 as int32)"
        ),
        "echo_ts_nsec": SignalDef(
            "echo_ts_nsec", "ns", i_, KIND_GLOBAL, G_ECHO_NSEC, "its header timestamp, nanoseconds"
        ),
        "overruns": SignalDef(
            "overruns", "1", i_, KIND_GLOBAL, G_OVERRUNS, "frames sent after their deadline so far"
        ),
        "overrun": SignalDef(
            "overrun", "1", i_, KIND_GLOBAL, G_OVERRUN, "1: this frame is sent after its deadline"
        ),
        "received": SignalDef("received", "1", i_, KIND_GLOBAL, G_RECEIVED, "valid input frames received"),
        "lost": SignalDef("lost", "1", i_, KIND_GLOBAL, G_LOST, "input sequence numbers never received"),
        "late": SignalDef(
            "late", "1", i_, KIND_GLOBAL, G_LATE, "input frames received out of order or too old"
        ),
        "malformed": SignalDef(
            "malformed", "1", i_, KIND_GLOBAL, G_MALFORMED, "datagrams from the peer dropped as malformed"
        ),
        "foreign": SignalDef(
            "foreign", "1", i_, KIND_GLOBAL, G_FOREIGN, "datagrams from other addresses dropped"
        ),
    }
    bus_out = {
        "dc_power": SignalDef(
            "dc_power",
            "W",
            ("float",),
            KIND_GLOBAL,
            G_BUS_POWER,
            "total power drawn: every EMA's DC power + every servo's power",
        ),
        "dc_current": SignalDef(
            "dc_current", "A", ("float",), KIND_GLOBAL, G_BUS_CURRENT, "total DC current of the EMAs"
        ),
    }
    # the rig's DC network ([dc_network] of the rig file, core.physics.dc_network)
    bus_out.update(
        {
            "bus_voltage": SignalDef(
                "bus_voltage",
                "V",
                ("float",),
                KIND_GLOBAL,
                G_BUS_VOLTAGE,
                "DC bus voltage (needs [dc_network])",
            ),
            "source_current": SignalDef(
                "source_current",
                "A",
                ("float",),
                KIND_GLOBAL,
                G_SOURCE_CURRENT,
                "current of the DC source (needs [dc_network])",
            ),
            "source_power": SignalDef(
                "source_power",
                "W",
                ("float",),
                KIND_GLOBAL,
                G_SOURCE_POWER,
                "power delivered at the DC source terminals (needs [dc_network])",
            ),
            "chopper_power": SignalDef(
                "chopper_power",
                "W",
                ("float",),
                KIND_GLOBAL,
                G_CHOPPER_POWER,
                "power dissipated by the brake chopper (needs [dc_network])",
            ),
        }
    )
    return ema_in, ema_out, servo_in, servo_out, link_out, bus_out


EMA_INPUTS, EMA_OUTPUTS, SERVO_INPUTS, SERVO_OUTPUTS, LINK_OUTPUTS, BUS_OUTPUTS = _catalogs()
assert len(EMA_INPUTS) == len(C.INPUTS) and len(EMA_OUTPUTS) == len(C.OUTPUTS) + 1


def _generated(signals) -> tuple[str, ...]:
    """ICD names of the catalogue signals with a ``slot``, in slot order."""
    return tuple(s.icd for s in sorted((s for s in signals if s.slot is not None), key=lambda s: s.slot))


# what the generator writes, in this order (the EMA's: core.catalog's ``slot``)
DEFAULT_EMA_INPUTS = _generated(C.INPUTS)
DEFAULT_EMA_OUTPUTS = _generated(C.OUTPUTS) + ("flags",)
DEFAULT_SERVO_INPUTS = ("position_cmd", "load")
DEFAULT_SERVO_OUTPUTS = ("position", "velocity", "power", "load_applied", "flags")
DEFAULT_LINK_OUTPUTS = tuple(LINK_OUTPUTS)
NETWORK_OUTPUTS = ("bus_voltage", "source_current", "source_power", "chopper_power")
DEFAULT_BUS_OUTPUTS = tuple(k for k in BUS_OUTPUTS if k not in NETWORK_OUTPUTS)  # + NETWORK_OUTPUTS
# for a rig with a DC network


# ---- the document --------------------------------------------------------------------------------
@dataclass
class IcdSignal:
    index: int
    name: str
    actuator: str
    signal: str
    unit: str
    type: str


@dataclass
class LinkSettings:
    format: str = FORMAT
    vectorize: int = 1
    timeout_s: float = 0.1
    safe_state: str = "hold_brake"
    max_age_s: float = 0.0
    peer_source_index: int = -1
    source_index: int = 0


@dataclass
class Icd:
    rig: str
    frame_rate_hz: float
    inputs: list[IcdSignal]
    outputs: list[IcdSignal]
    pattern: str = DEFAULT_PATTERN
    link: LinkSettings = field(default_factory=LinkSettings)
    source: str = "<generated>"

    @property
    def input_types(self) -> list[str]:
        return [s.type for s in self.inputs]

    @property
    def output_types(self) -> list[str]:
        return [s.type for s in self.outputs]

    def input_index(self, name: str) -> int:
        return _find(self.inputs, name, "input")

    def output_index(self, name: str) -> int:
        return _find(self.outputs, name, "output")

    def find(self, direction: str, actuator: str, signal: str) -> int | None:
        """Index of (actuator, signal) in "inputs" or "outputs", None when not in the ICD."""
        for s in getattr(self, direction):
            if s.actuator == actuator and s.signal == signal:
                return s.index
        return None

    def summary(self) -> str:
        f = self.link.format
        v = self.link.vectorize
        if f == FORMAT and v == 1:  # sizes exact
            return (
                f"{len(self.inputs)} inputs ({max_sample_bytes(f, len(self.inputs))} bytes per datagram), "
                f"{len(self.outputs)} outputs ({max_sample_bytes(f, len(self.outputs))} bytes)"
            )
        return (
            f"{len(self.inputs)} inputs (<= {max_sample_bytes(f, len(self.inputs))} bytes per sample), "
            f"{len(self.outputs)} outputs (<= {max_sample_bytes(f, len(self.outputs))} bytes), {f}"
            + (f", {v} samples per output datagram" if v > 1 else "")
        )

    def resolve(self, runtime) -> IcdMap:
        """Row/column arrays of the signals in a RigRuntime (its batch and servo names)."""
        ema = {n: i for i, n in enumerate(runtime.batch.names)}
        srv = {n: i for i, n in enumerate(runtime.servos.names)}

        if not getattr(runtime, "net", 0):
            for s in self.outputs:
                if s.actuator == BUS and s.signal in NETWORK_OUTPUTS:
                    raise InputError(
                        self.source,
                        f"output {s.name}",
                        f"rig {runtime.name!r} has no DC network",
                        value=s.signal,
                        allowed="add a [dc_network] section to the rig file, or drop the signal",
                    )

        def arrays(signals, direction):
            n = len(signals)
            kind = np.zeros(n, np.int64)
            row = np.zeros(n, np.int64)
            col = np.zeros(n, np.int64)
            for s in signals:
                d = catalog_for(self._kind_of(s.actuator, ema, srv), direction)[s.signal]
                kind[s.index] = d.kind
                row[s.index] = ema.get(s.actuator, srv.get(s.actuator, 0))
                col[s.index] = d.column
            types = np.array([TYPE_CODES[s.type] for s in signals], dtype=np.int64)
            return kind, row, col, types

        ik, ir, ic, it = arrays(self.inputs, "inputs")
        ok, orow, oc, ot = arrays(self.outputs, "outputs")
        return IcdMap(ik, ir, ic, it, ok, orow, oc, ot)

    @staticmethod
    def _kind_of(actuator, ema, srv) -> str:
        if actuator in ema:
            return "ema"
        if actuator in srv:
            return "servo"
        if actuator in (LINK, BUS):
            return actuator
        raise KeyError(f"actuator {actuator!r} is not in the rig")


@dataclass
class IcdMap:
    in_kind: np.ndarray
    in_row: np.ndarray
    in_col: np.ndarray
    in_types: np.ndarray
    out_kind: np.ndarray
    out_row: np.ndarray
    out_col: np.ndarray
    out_types: np.ndarray


def _find(signals, name, what) -> int:
    for s in signals:
        if s.name == name:
            return s.index
    hint = close_match(name, [s.name for s in signals])
    raise KeyError(f"unknown {what} signal {name!r}" + (f"; did you mean {hint!r}?" if hint else ""))


def catalog_for(kind: str, direction: str) -> dict[str, SignalDef]:
    """The signals an actuator of ``kind`` (ema, servo, link, bus) offers in ``direction``."""
    if direction == "inputs":
        return {"ema": EMA_INPUTS, "servo": SERVO_INPUTS}.get(kind, {})
    return {"ema": EMA_OUTPUTS, "servo": SERVO_OUTPUTS, LINK: LINK_OUTPUTS, BUS: BUS_OUTPUTS}[kind]


# ---- generation --------------------------------------------------------------------------------------
def check_pattern(pattern: str, source: str = "--pattern") -> None:
    try:
        fields = [f for _, f, _, _ in string.Formatter().parse(pattern) if f is not None]
    except ValueError as exc:
        raise InputError(
            source,
            "pattern",
            f"invalid pattern ({exc})",
            value=pattern,
            allowed="text with {actuator} or {ACTUATOR} and {signal} or {SIGNAL}",
        ) from None
    for f in fields:
        if f not in PLACEHOLDERS:
            raise InputError(
                source,
                "pattern",
                "unknown placeholder",
                value="{" + f + "}",
                allowed=", ".join("{" + p + "}" for p in PLACEHOLDERS),
                suggestion="{" + (close_match(f, PLACEHOLDERS) or "signal") + "}",
            )
    if not ({"actuator", "ACTUATOR"} & set(fields)) or not ({"signal", "SIGNAL"} & set(fields)):
        raise InputError(
            source,
            "pattern",
            "must contain an actuator and a signal placeholder",
            value=pattern,
            allowed='e.g. "{actuator}.{signal}" or "EMA_{ACTUATOR}_{SIGNAL}"',
        )


def make_name(pattern: str, actuator: str, signal: str) -> str:
    return pattern.format(actuator=actuator, ACTUATOR=actuator.upper(), signal=signal, SIGNAL=signal.upper())


def generate_icd(rig, pattern: str = DEFAULT_PATTERN, link: LinkSettings | None = None) -> Icd:
    """The ICD of every actuator and servo of a rig (``ironbird.rt.rig.Rig`` or name/path)."""
    rig = _as_rig(rig)
    check_pattern(pattern)
    for a in [*rig.actuators, *rig.servos]:
        if a.name in (LINK, BUS):
            raise InputError(
                rig.source,
                f"{a.label}.name",
                "reserved name (global outputs of the link)",
                value=a.name,
                allowed=f"any name but {LINK!r} and {BUS!r}",
            )
    inputs: list[IcdSignal] = []
    outputs: list[IcdSignal] = []

    def add(lst, actuator, catalog, names):
        for sig in names:
            d = catalog[sig]
            lst.append(
                IcdSignal(len(lst), make_name(pattern, actuator, sig), actuator, sig, d.unit, d.types[0])
            )

    for a in rig.actuators:
        add(inputs, a.name, EMA_INPUTS, DEFAULT_EMA_INPUTS)
    for s in rig.servos:
        add(inputs, s.name, SERVO_INPUTS, DEFAULT_SERVO_INPUTS)
    add(outputs, LINK, LINK_OUTPUTS, DEFAULT_LINK_OUTPUTS)
    add(outputs, BUS, BUS_OUTPUTS, DEFAULT_BUS_OUTPUTS)
    if getattr(rig, "dc_network", None) is not None:
        add(outputs, BUS, BUS_OUTPUTS, NETWORK_OUTPUTS)
    for a in rig.actuators:
        add(outputs, a.name, EMA_OUTPUTS, DEFAULT_EMA_OUTPUTS)
    for s in rig.servos:
        add(outputs, s.name, SERVO_OUTPUTS, DEFAULT_SERVO_OUTPUTS)
    icd = Icd(rig.name, rig.frame_rate_hz, inputs, outputs, pattern, link or LinkSettings())
    names = [s.name for s in inputs + outputs]
    dup = _first_duplicate(names)
    if dup is not None:
        raise InputError(
            "--pattern",
            "pattern",
            f"makes two signals named {dup!r}",
            value=pattern,
            allowed=f"a pattern that keeps actuator and signal apart, e.g. {DEFAULT_PATTERN!r}",
        )
    bad = next((n for n in names if not _NAME_RE.match(n)), None)
    if bad is not None:
        raise InputError(
            "--pattern",
            "pattern",
            f"makes an invalid signal name {bad!r}",
            value=pattern,
            allowed="letters, digits and _ . : / - (no spaces)",
        )
    for direction, sigs in (("inputs", inputs), ("outputs", outputs)):
        if len(sigs) > MAX_VALUES:
            raise InputError(
                rig.source,
                direction,
                f"the rig needs {len(sigs)} values per frame",
                allowed=f"at most {MAX_VALUES} per direction (fewer actuators)",
            )
    return icd


def _first_duplicate(items):
    seen = set()
    for x in items:
        if x in seen:
            return x
        seen.add(x)
    return None


def _as_rig(rig):
    from ironbird.rt.rig import Rig, load_rig

    return rig if isinstance(rig, Rig) else load_rig(rig)


# ---- writing ---------------------------------------------------------------------------------------------
def _q(s: str) -> str:
    return json.dumps(s)


def format_icd(icd: Icd) -> str:
    lines = [
        "# Interface control document of the ironbird link (ironbird.link, docs/link.md).",
        "# Datagrams are VILLASnode samples in the wire format given below (villas.binary: 16-byte",
        "# header + one 32-bit big-endian value per signal, at its index).  Edit freely: rename,",
        "# reorder (keep every index 0..count-1 once), drop signals, or add others of the same",
        "# actuator (ironbird icd --list shows them all).",
        "[icd]",
        f"version = {ICD_VERSION}",
        f"rig = {_q(icd.rig)}",
        f"pattern = {_q(icd.pattern)}",
        f"frame_rate_hz = {float(icd.frame_rate_hz)!r}",
        "",
        "[link]",
        f"format = {_q(icd.link.format)}   # {' | '.join(FORMATS)}",
        f"vectorize = {int(icd.link.vectorize)}            # samples per output datagram (VILLASnode "
        "out.vectorize)",
        f"timeout_s = {float(icd.link.timeout_s)!r}          # peer silence beyond this -> safe state",
        f"safe_state = {_q(icd.link.safe_state)}   # {' | '.join(SAFE_STATES)}",
        f"max_age_s = {float(icd.link.max_age_s)!r}          # > 0: input frames whose timestamp is "
        "older count as late",
        f"peer_source_index = {int(icd.link.peer_source_index)}      # VILLAS source index accepted "
        "(-1: any)",
        f"source_index = {int(icd.link.source_index)}            # VILLAS source index of the "
        "server's frames",
    ]
    for direction, sigs, note in (
        ("inputs", icd.inputs, "peer -> server"),
        ("outputs", icd.outputs, "server -> peer"),
    ):
        lines += [
            "",
            f"[{direction}]   # {note}: {len(sigs)} values, <= "
            f"{max_sample_bytes(icd.link.format, len(sigs))} bytes per sample",
            "signals = [",
        ]
        wn = max((len(_q(s.name)) for s in sigs), default=0)
        wa = max((len(_q(s.actuator)) for s in sigs), default=0)
        ws = max((len(_q(s.signal)) for s in sigs), default=0)
        wu = max((len(_q(s.unit)) for s in sigs), default=0)
        for s in sorted(sigs, key=lambda s: s.index):
            lines.append(
                f"  {{ index = {s.index:4d}, name = {_q(s.name):{wn}s}, actuator = "
                f"{_q(s.actuator):{wa}s}, signal = {_q(s.signal):{ws}s}, unit = "
                f"{_q(s.unit):{wu}s}, type = {_q(s.type):9s} }},"
            )
        lines.append("]")
    return "\n".join(lines) + "\n"


def write_icd(icd: Icd, path) -> Path:
    p = Path(path)
    p.write_text(format_icd(icd))
    return p


def describe_catalog() -> str:
    """Every signal an ICD may carry, per actuator kind and direction (``ironbird icd --list``)."""
    out = []
    for title, cat in (
        ("EMA inputs", EMA_INPUTS),
        ("EMA outputs", EMA_OUTPUTS),
        ("servo inputs", SERVO_INPUTS),
        ("servo outputs", SERVO_OUTPUTS),
        (f'global outputs, actuator = "{LINK}"', LINK_OUTPUTS),
        (f'global outputs, actuator = "{BUS}"', BUS_OUTPUTS),
    ):
        out.append(f"{title}:")
        for d in cat.values():
            out.append(f"  {d.signal:26s} {d.unit:6s} {'/'.join(d.types):14s} {d.description}")
    return "\n".join(out)


# ---- loading -------------------------------------------------------------------------------------------
#: [icd] keys; rig and frame_rate_hz are checked against the rig the ICD is loaded with
ICD_FIELDS = {
    f.name: f
    for f in (
        Field(
            "format",
            "choice",
            choices=FORMATS,
            default=FORMAT,
            meaning="the wire format (older ICDs; now [link] format, which wins when both are given)",
        ),
        Field(
            "version",
            "choice",
            choices=(ICD_VERSION,),
            default=ICD_VERSION,
            meaning="version of this ICD layout",
        ),
        Field("rig", "str", meaning="the rig it was made for (checked when loaded)"),
        Field("pattern", "str", default=DEFAULT_PATTERN, meaning="how the signal names were made"),
        Field(
            "frame_rate_hz",
            "float",
            "Hz",
            0.0,
            None,
            "one datagram per frame and direction; the rig's frame rate",
            None,
            lo_open=True,
        ),
    )
}
#: [link] keys
LINK_FIELDS = {
    f.name: f
    for f in (
        Field(
            "format",
            "choice",
            choices=FORMATS,
            default=FORMAT,
            meaning="the wire format of both directions (VILLASnode format names)",
        ),
        Field(
            "vectorize",
            "int",
            min=1,
            max=MAX_SAMPLES,
            default=1,
            meaning="samples per output datagram (VILLASnode out.vectorize); inputs may carry any "
            f"number up to {MAX_SAMPLES}",
        ),
        Field("timeout_s", "float", "s", 0.002, 3600.0, "peer silence beyond this -> safe state", 0.1),
        Field(
            "safe_state",
            "choice",
            choices=SAFE_STATES,
            default="hold_brake",
            meaning="what the actuators do in the safe state",
        ),
        Field(
            "max_age_s",
            "float",
            "s",
            0.0,
            3600.0,
            "> 0: input frames whose peer timestamp is older are late (same clock)",
            0.0,
        ),
        Field(
            "peer_source_index",
            "int",
            min=-1,
            max=255,
            default=-1,
            meaning="accept only this VILLAS source index (-1: any)",
        ),
        Field(
            "source_index",
            "int",
            min=0,
            max=255,
            default=0,
            meaning="VILLAS source index of the server's frames",
        ),
    )
}
#: keys of one entry of [inputs] / [outputs] signals (checked against the rig and the catalogue)
SIGNAL_FIELDS = {
    f.name: f
    for f in (
        Field(
            "index",
            "int",
            min=0,
            max=MAX_VALUES - 1,
            meaning="position in the datagram, each of 0 .. count-1 once",
        ),
        Field("name", "name", pattern=_NAME_RE.pattern, meaning="free, unique over both directions"),
        Field("actuator", "str", meaning="an actuator or servo of the rig (outputs also: link, bus)"),
        Field("signal", "str", meaning="a signal of that actuator (ironbird icd --list)"),
        Field("unit", "str", meaning="the signal's unit"),
        Field("type", "choice", choices=tuple(TYPE_CODES), meaning="wire type"),
        Field("description", "description", default=None, meaning="free text", schema={"type": "string"}),
    )
}
_SIGNAL_KEYS = ("index", "name", "actuator", "signal", "unit", "type")
_TOP = ("icd", "link", "inputs", "outputs")


def json_schema() -> dict:
    """JSON Schema (draft 2020-12 body) of an ICD file.  The loader checks more: each index once,
    the actuators and signals against the rig, units and types against the catalogue."""
    signal = table_schema(SIGNAL_FIELDS, required=_SIGNAL_KEYS)
    signal["properties"]["unit"] = {"type": "string", "description": "the signal's unit"}
    direction = {
        "type": "object",
        "additionalProperties": False,
        "required": ["signals"],
        "properties": {"signals": {"type": "array", "minItems": 1, "maxItems": MAX_VALUES, "items": signal}},
    }
    return {
        "type": "object",
        "additionalProperties": False,
        "description": "ironbird interface control document: the values of the link's datagrams",
        "required": ["icd", "inputs", "outputs"],
        "properties": {
            "icd": table_schema(ICD_FIELDS),
            "link": table_schema(LINK_FIELDS),
            "inputs": {**direction, "description": "peer -> server"},
            "outputs": {**direction, "description": "server -> peer"},
        },
    }


def _read_file(path: Path, source: str) -> dict:
    return read_toml(path, "ICD", source)


def load_icd(path, rig) -> Icd:
    """Read an ICD file and check it against ``rig`` (Rig, shipped name or rig file)."""
    p = Path(path)
    return parse_icd(_read_file(p, str(p)), str(p), rig)


def parse_icd(doc: dict, source: str, rig) -> Icd:
    rig = _as_rig(rig)
    ctx = Errors(source)
    for key in doc:
        if key not in _TOP:
            ctx.err(
                key,
                "unknown top-level table",
                allowed=", ".join(f"[{t}]" for t in _TOP),
                suggestion=close_match(key, _TOP),
            )
    head = _table(ctx, doc, "icd")
    for key, val in head.items():
        if key not in ICD_FIELDS:
            ctx.err(
                f"icd.{key}",
                "unknown key",
                value=val,
                allowed=", ".join(ICD_FIELDS),
                suggestion=close_match(key, ICD_FIELDS),
            )
    fmt = head.get("format")
    if fmt is not None:
        ICD_FIELDS["format"].read(ctx, "icd.format", fmt)
    ver = head.get("version", ICD_VERSION)
    if ver != ICD_VERSION or isinstance(ver, bool):
        ctx.err("icd.version", "unsupported ICD version", value=ver, allowed=str(ICD_VERSION))
    rig_name = head.get("rig")
    if rig_name is None:
        ctx.err("icd.rig", "missing key", allowed=f"the rig name, {_q(rig.name)}")
    elif rig_name != rig.name:
        ctx.err(
            "icd.rig",
            "the ICD was made for another rig",
            value=rig_name,
            allowed=_q(rig.name) + f" (the rig {rig.source})",
        )
    pattern = head.get("pattern", DEFAULT_PATTERN)
    if not isinstance(pattern, str):
        ctx.err("icd.pattern", "must be a string", value=pattern)
        pattern = DEFAULT_PATTERN
    rate = head.get("frame_rate_hz", rig.frame_rate_hz)
    if finite_float(rate) is None:
        ctx.err(
            "icd.frame_rate_hz",
            "must be a number",
            value=rate,
            unit="Hz",
            allowed=f"{rig.frame_rate_hz:g} (the rig's)",
        )
        rate = rig.frame_rate_hz
    elif abs(float(rate) - rig.frame_rate_hz) > 1e-9:
        ctx.err(
            "icd.frame_rate_hz",
            "differs from the rig's frame rate",
            value=rate,
            unit="Hz",
            allowed=f"{rig.frame_rate_hz:g}",
        )

    link_table = _table(ctx, doc, "link")
    link = LinkSettings(**read_table(ctx, "link", link_table, LINK_FIELDS))
    if "format" not in link_table and fmt in FORMATS:
        link = replace(link, format=fmt)  # an older ICD: the format in [icd]

    units = {a.name: "ema" for a in rig.actuators}
    units.update({s.name: "servo" for s in rig.servos})
    names_seen: dict[str, str] = {}
    lists = {}
    for direction in ("inputs", "outputs"):
        lists[direction] = _read_signals(ctx, doc, direction, units, names_seen)
    for direction in ("inputs", "outputs"):
        n = len(lists[direction])
        if direction == "outputs" and n and link.vectorize > max_vectorize(link.format, n):
            ctx.err(
                "link.vectorize",
                f"{link.vectorize} samples of {n} values do not fit one UDP datagram in {link.format}",
                value=link.vectorize,
                allowed=f"1 .. {max_vectorize(link.format, n)}",
            )
    ctx.raise_if_any()
    return Icd(rig.name, float(rate), lists["inputs"], lists["outputs"], pattern, link, source)


def _table(ctx, doc, name) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        ctx.err(name, f"must be a table [{name}]", value=t)
        return {}
    return t


def _read_signals(ctx, doc, direction, units, names_seen) -> list[IcdSignal]:
    t = _table(ctx, doc, direction)
    for key in t:
        if key != "signals":
            ctx.err(
                f"{direction}.{key}",
                "unknown key",
                allowed="signals",
                suggestion=close_match(key, ["signals"]),
            )
    raw = t.get("signals")
    if raw is None:
        ctx.err(
            f"{direction}.signals",
            "missing key",
            allowed="an array of { index, name, actuator, signal, unit, type } tables",
        )
        return []
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        ctx.err(
            f"{direction}.signals",
            "must be an array of inline tables",
            allowed='{ index = 0, name = "...", actuator = "...", signal = "...", '
            'unit = "...", type = "float" }',
        )
        return []
    n = len(raw)
    if n == 0:
        ctx.err(f"{direction}.signals", "no signals", allowed="at least one")
    if n > MAX_VALUES:
        ctx.err(
            f"{direction}.signals", "too many signals for one frame", value=n, allowed=f"at most {MAX_VALUES}"
        )
    out: list[IcdSignal] = []
    by_index: dict[int, str] = {}
    pairs: dict[tuple[str, str], str] = {}
    kinds_allowed = ("ema", "servo") if direction == "inputs" else ("ema", "servo", LINK, BUS)
    choices = [u for u, k in units.items()] + ([LINK, BUS] if direction == "outputs" else [])
    for i, e in enumerate(raw):
        label = f"{direction}.signals[{i}]" + (f" ({e['name']})" if isinstance(e.get("name"), str) else "")
        ok = True
        for key in e:
            if key not in SIGNAL_FIELDS:
                ctx.err(
                    f"{label}.{key}",
                    "unknown key",
                    value=e[key],
                    allowed=", ".join(_SIGNAL_KEYS),
                    suggestion=close_match(key, _SIGNAL_KEYS),
                )
        for key in _SIGNAL_KEYS:
            if key not in e:
                ctx.err(f"{label}.{key}", "missing key")
                ok = False
        if not ok:
            continue
        idx, name, act, sig, unit, typ = (e[k] for k in _SIGNAL_KEYS)
        if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < n:
            ctx.err(f"{label}.index", "invalid index", value=idx, allowed=f"an integer in [0, {n - 1}]")
            ok = False
        elif idx in by_index:
            ctx.err(
                f"{label}.index",
                f"duplicate index (already used by {by_index[idx]})",
                value=idx,
                allowed=f"each of 0..{n - 1} once",
            )
            ok = False
        else:
            by_index[idx] = label
        if not isinstance(name, str) or not _NAME_RE.match(name):
            ctx.err(
                f"{label}.name",
                "invalid signal name",
                value=name,
                allowed="a letter or _ then letters, digits and _ . : / - (no spaces)",
            )
            ok = False
        elif name in names_seen:
            ctx.err(f"{label}.name", f"duplicate name (already used by {names_seen[name]})", value=name)
            ok = False
        else:
            names_seen[name] = label
        if not isinstance(act, str):
            ctx.err(f"{label}.actuator", "must be a string", value=act, allowed=", ".join(choices))
            continue
        kind = units.get(act) or (act if act in (LINK, BUS) else None)
        if kind not in kinds_allowed:
            problem = (
                "global outputs cannot be inputs"
                if act in (LINK, BUS)
                else "no such actuator or servo in the rig"
            )
            ctx.err(
                f"{label}.actuator",
                problem,
                value=act,
                allowed=", ".join(choices),
                suggestion=close_match(act, choices),
            )
            continue
        cat = catalog_for(kind, direction)
        if not isinstance(sig, str) or sig not in cat:
            ctx.err(
                f"{label}.signal",
                f"unknown {direction[:-1]} signal of {'an EMA' if kind == 'ema' else 'a ' + kind}",
                value=sig,
                allowed=", ".join(cat),
                suggestion=close_match(str(sig), cat),
            )
            continue
        d = cat[sig]
        if unit != d.unit:
            ctx.err(f"{label}.unit", f"wrong unit for {sig}", value=unit, allowed=_q(d.unit))
            ok = False
        if typ not in d.types:
            ctx.err(
                f"{label}.type",
                f"wrong type for {sig}",
                value=typ,
                allowed=", ".join(_q(t) for t in d.types),
                suggestion=close_match(str(typ), d.types),
            )
            ok = False
        if (act, sig) in pairs:
            ctx.err(
                f"{label}.signal", f"{act}.{sig} appears twice (already at {pairs[(act, sig)]})", value=sig
            )
            ok = False
        else:
            pairs[(act, sig)] = label
        if ok:
            out.append(IcdSignal(idx, name, act, sig, unit, typ))
    out.sort(key=lambda s: s.index)
    return out


def with_link(icd: Icd, **changes) -> Icd:
    """A copy with some link settings changed (CLI overrides), checked."""
    for key, val in changes.items():
        if val is None:
            continue
        ctx = Errors("command line")
        flag = {"timeout_s": "--timeout", "safe_state": "--safe-state"}.get(key, "--" + key)
        v = LINK_FIELDS[key].read(ctx, flag, val)
        if ctx.errors:
            raise ctx.errors[0]
        icd = replace(icd, link=replace(icd.link, **{key: v}))
    limit = max_vectorize(icd.link.format, len(icd.outputs))
    if icd.link.vectorize > limit:
        raise InputError(
            "command line",
            "--vectorize",
            f"{icd.link.vectorize} samples of {len(icd.outputs)} values do not fit one UDP datagram "
            f"in {icd.link.format}",
            value=icd.link.vectorize,
            allowed=f"1 .. {limit}",
        )
    return icd
