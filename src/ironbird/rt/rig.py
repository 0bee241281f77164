"""Rig configuration (TOML): which actuators the executive runs, at which fidelity, from where.

A rig file::

    [rig]
    name = "half_wing"                 # default: file name without .toml
    description = "..."
    frame_rate_hz = 500.0              # data exchange rate; step rate / frame rate must be an integer

    [manoeuvre]                        # the built-in scripted manoeuvre of `ironbird rt` (optional)
    frequency_hz = 0.5                 # phase-shifted smooth sines, one phase per unit
    ramp_s = 1.0                       # amplitudes ramp in smoothly over this time

    [[actuator]]                       # a full EMA model (ironbird.sim.model.Model)
    name = "aileron_inboard"           # unique, letters/digits/underscore
    params = "reference"               # "reference" or a parameter file (relative to this file)
    set = ["motor.resistance_ohm=0.4"] # optional overrides of that parameter set
    level = "full"                     # a fidelity level of ironbird.sim.levels.LEVELS (or V1/V11/V14)
    rod_position_m = 0.0               # initial rod position (at rest), inside the rod endstops
    command_amplitude_m = 0.004        # manoeuvre: rod command amplitude around rod_position_m
    hinge_moment_amplitude_nm = 100.0  # manoeuvre: hinge-moment amplitude
    phase_deg = 0.0                    # manoeuvre phase (default: spread evenly over the units)

    feeder_resistance_ohm = 0.08       # its feeder from the DC bus (default: [dc_network]'s)

    [dc_network]                       # optional: the rig's HVDC network (core.physics.dc_network);
    source_voltage_v = 270.0           # without it every EMA sees its ideal supply.voltage_v
    source_resistance_ohm = 0.05       # output impedance of the source
    source_current_limit_a = 200.0     # the source delivers at most this current
    source_can_sink = false            # false: a rectifier that cannot take regenerated energy
    bus_capacitance_f = 0.002          # the bus capacitor
    feeder_resistance_ohm = 0.1        # default feeder resistance per actuator
    chopper = true                     # brake chopper across the bus
    chopper_on_v = 310.0               # switches its resistor on at this bus voltage ...
    chopper_off_v = 300.0              # ... and off again at this one
    chopper_resistance_ohm = 4.0
    min_terminal_voltage_v = 20.0      # lowest V_dc handed to an inverter (a collapsed bus)

    [[servo]]                          # a simplified rate-limited position servo (core.physics.servo)
    name = "elevator_left"
    order = 2                          # 1 or 2
    bandwidth_hz = 4.0                 # first order: 1/(2 pi tau); second order: natural frequency
    damping_ratio = 0.7                # second order only
    rate_limit_m_s = 0.08
    stroke_min_m = -0.03
    stroke_max_m = 0.03
    position_m = 0.0                   # initial position
    efficiency = 0.7                   # overall electrical-to-mechanical efficiency
    idle_power_w = 15.0                # electronics and holding draw
    load_max_n = 20000.0               # load-force input clamp
    command_amplitude_m = 0.01         # manoeuvre
    load_amplitude_n = 5000.0          # manoeuvre (positive opposes extension)
    phase_deg = 0.0

Errors name the file, the key (``actuator[2] (spoiler_1).level``), the value, the unit and the
allowed range or choices, suggest close matches for unknown keys, and all problems of a file are
raised together (:class:`ironbird.errors.InputErrors`).

Shipped rigs (``ironbird/rt/rigs/*.toml``): ``half_wing`` (14 full-level EMAs of a regional
turboprop half wing plus simplified servos for the other surfaces and the landing gear) and
``single`` (one full-level EMA, for step pacing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ironbird.config.fields import Errors, Field, read_table, table_schema
from ironbird.config.toml import read_toml
from ironbird.core.catalog import FRAME_RATE_HZ
from ironbird.errors import InputError, InputErrors, close_match, cut
from ironbird.sim import levels

RIGS_DIR = Path(__file__).with_name("rigs")


# ---- specs -------------------------------------------------------------------------------------------
@dataclass
class ActuatorSpec:
    name: str
    params: str = "reference"
    overrides: tuple[str, ...] = ()
    level: str = "full"
    rod_position_m: float = 0.0
    command_amplitude_m: float = 0.004
    hinge_moment_amplitude_nm: float = 100.0
    phase_deg: float | None = None
    feeder_resistance_ohm: float | None = None
    label: str = field(default="", repr=False)  # "actuator[2] (spoiler_1)", for messages


@dataclass
class ServoSpec:
    name: str
    order: int = 2
    bandwidth_hz: float = 4.0
    damping_ratio: float = 0.7
    rate_limit_m_s: float = 0.1
    stroke_min_m: float = -0.05
    stroke_max_m: float = 0.05
    position_m: float = 0.0
    efficiency: float = 0.7
    idle_power_w: float = 15.0
    load_max_n: float = 1e5
    command_amplitude_m: float = 0.01
    load_amplitude_n: float = 0.0
    phase_deg: float | None = None
    label: str = field(default="", repr=False)


@dataclass
class DCNetworkSpec:
    """The ``[dc_network]`` section (units in the names; ``core.physics.dc_network``)."""

    source_voltage_v: float = 270.0
    source_resistance_ohm: float = 0.05
    source_current_limit_a: float = 200.0
    source_can_sink: bool = False
    bus_capacitance_f: float = 0.002
    feeder_resistance_ohm: float = 0.1
    chopper: bool = True
    chopper_on_v: float = 310.0
    chopper_off_v: float = 300.0
    chopper_resistance_ohm: float = 4.0
    min_terminal_voltage_v: float = 20.0

    def parameter_row(self, dt: float):
        """The ``core.physics.dc_network`` parameter vector at step dt [s]."""
        import numpy as np

        from ironbird.core.physics import dc_network as DC

        p = np.zeros(DC.N_NP)
        p[DC.NP_VS] = self.source_voltage_v
        p[DC.NP_RS] = self.source_resistance_ohm
        p[DC.NP_GS] = 1.0 / self.source_resistance_ohm
        p[DC.NP_IMAX] = self.source_current_limit_a
        p[DC.NP_IMIN] = -self.source_current_limit_a if self.source_can_sink else 0.0
        p[DC.NP_C] = self.bus_capacitance_f
        p[DC.NP_CDT] = self.bus_capacitance_f / dt
        p[DC.NP_VON] = self.chopper_on_v
        p[DC.NP_VOFF] = self.chopper_off_v
        p[DC.NP_GCH] = 1.0 / self.chopper_resistance_ohm if self.chopper else 0.0
        p[DC.NP_DT] = dt
        p[DC.NP_VFLOOR] = self.min_terminal_voltage_v
        return p


@dataclass
class Rig:
    name: str
    source: str
    description: str = ""
    frame_rate_hz: float = FRAME_RATE_HZ
    frequency_hz: float = 0.5
    ramp_s: float = 1.0
    actuators: list[ActuatorSpec] = field(default_factory=list)
    servos: list[ServoSpec] = field(default_factory=list)
    dc_network: DCNetworkSpec | None = None
    # resolved at load time
    param_sets: dict = field(default_factory=dict, repr=False)  # actuator name -> ParameterSet
    step_rate_hz: float = 12000.0

    @property
    def steps_per_frame(self) -> int:
        return int(round(self.step_rate_hz / self.frame_rate_hz))

    def build(self, kernel: str = "lanes"):
        """The runtime arrays of this rig (:class:`ironbird.rt.runtime.RigRuntime`); ``kernel``
        "lanes" (the lane kernel, default) or "rows" (one actuator after the other)."""
        from ironbird.rt.runtime import RigRuntime

        return RigRuntime.from_rig(self, kernel)


# ---- fields ----------------------------------------------------------------------------------------
#: every name a level may be given by: the levels and the paper versions (V1, V11, V14)
LEVEL_NAMES = tuple(levels.LEVELS) + tuple(levels._ALIASES)


def _f(name, lo, hi, default, unit="1", meaning="") -> Field:
    return Field(name, "float", unit, lo, hi, meaning, default)


RIG_FIELDS = {
    f.name: f
    for f in (
        Field("name", "str", meaning="rig name (default: the file name without .toml)", default=None),
        Field("description", "str", meaning="free text", default=""),
        _f(
            "frame_rate_hz",
            1.0,
            100000.0,
            FRAME_RATE_HZ,
            "Hz",
            "data exchange rate; the step rate divided by it must be an integer",
        ),
    )
}
MANOEUVRE_FIELDS = {
    f.name: f
    for f in (
        _f("frequency_hz", 0.001, 50.0, 0.5, "Hz", "frequency of the phase-shifted manoeuvre sines"),
        _f("ramp_s", 0.0, 3600.0, 1.0, "s", "the amplitudes ramp in smoothly over this time"),
    )
}
ACTUATOR_FIELDS = {
    f.name: f
    for f in (
        Field("name", "name", meaning="unique name of the unit"),
        Field(
            "params",
            "str",
            meaning='"reference" or a parameter file (relative to the rig file)',
            default="reference",
        ),
        Field("set", "strlist", meaning='overrides "group.key=value" of that parameter set', default=()),
        Field("level", "choice", choices=LEVEL_NAMES, meaning="fidelity level", default="full"),
        _f("rod_position_m", -2.0, 2.0, 0.0, "m", "initial rod position (at rest), inside the rod endstops"),
        _f(
            "command_amplitude_m",
            0.0,
            2.0,
            0.004,
            "m",
            "manoeuvre: rod command amplitude around rod_position_m",
        ),
        _f("hinge_moment_amplitude_nm", 0.0, 1e6, 100.0, "N*m", "manoeuvre: hinge-moment amplitude"),
        _f(
            "phase_deg", -360.0, 360.0, None, "deg", "manoeuvre phase (default: spread evenly over the units)"
        ),
        _f(
            "feeder_resistance_ohm",
            0.0,
            100.0,
            None,
            "ohm",
            "resistance of its feeder from the DC bus ([dc_network] only; default: "
            "dc_network.feeder_resistance_ohm)",
        ),
    )
}
DC_NETWORK_FIELDS = {
    f.name: f
    for f in (
        _f("source_voltage_v", 10.0, 2000.0, 270.0, "V", "EMF of the DC source"),
        Field(
            "source_resistance_ohm",
            "float",
            "ohm",
            0.0,
            100.0,
            "output resistance of the source",
            0.05,
            lo_open=True,
        ),
        Field(
            "source_current_limit_a",
            "float",
            "A",
            0.0,
            1e5,
            "the source delivers at most this current (and sinks at most this much when it can)",
            200.0,
            lo_open=True,
        ),
        Field(
            "source_can_sink",
            "bool",
            meaning="false: the source cannot take current back (regenerated energy goes to the "
            "bus capacitor and the chopper)",
            default=False,
        ),
        Field("bus_capacitance_f", "float", "F", 1e-6, 100.0, "DC bus capacitance", 0.002),
        _f("feeder_resistance_ohm", 0.0, 100.0, 0.1, "ohm", "default feeder resistance per actuator"),
        Field("chopper", "bool", meaning="a brake chopper (switched resistor) across the bus", default=True),
        _f("chopper_on_v", 1.0, 5000.0, 310.0, "V", "bus voltage at which the chopper switches on"),
        _f("chopper_off_v", 1.0, 5000.0, 300.0, "V", "bus voltage at which it switches off again"),
        Field(
            "chopper_resistance_ohm",
            "float",
            "ohm",
            0.01,
            1e4,
            "resistance of the brake chopper",
            4.0,
        ),
        _f(
            "min_terminal_voltage_v",
            0.1,
            1000.0,
            20.0,
            "V",
            "lowest DC voltage handed to an inverter (a collapsed bus is held there and counted)",
        ),
    )
}
SERVO_FIELDS = {
    f.name: f
    for f in (
        Field("name", "name", meaning="unique name of the unit"),
        Field("order", "choice", choices=(1, 2), meaning="order of the servo (1 or 2)", default=2),
        _f(
            "bandwidth_hz",
            0.01,
            500.0,
            4.0,
            "Hz",
            "first order: 1/(2 pi tau); second order: natural frequency",
        ),
        _f("damping_ratio", 0.05, 10.0, 0.7, "1", "second order only"),
        _f("rate_limit_m_s", 1e-6, 100.0, 0.1, "m/s", "rate limit of the position"),
        _f("stroke_min_m", -100.0, 100.0, -0.05, "m", "lower end of the stroke"),
        _f("stroke_max_m", -100.0, 100.0, 0.05, "m", "upper end of the stroke"),
        _f("position_m", -100.0, 100.0, 0.0, "m", "initial position"),
        _f("efficiency", 0.01, 1.0, 0.7, "1", "overall electrical-to-mechanical efficiency"),
        _f("idle_power_w", 0.0, 1e5, 15.0, "W", "electronics and holding draw"),
        _f("load_max_n", 0.0, 1e8, 1e5, "N", "load-force input clamp"),
        _f("command_amplitude_m", 0.0, 100.0, 0.01, "m", "manoeuvre: command amplitude"),
        _f("load_amplitude_n", 0.0, 1e8, 0.0, "N", "manoeuvre: load amplitude (positive opposes extension)"),
        _f(
            "phase_deg", -360.0, 360.0, None, "deg", "manoeuvre phase (default: spread evenly over the units)"
        ),
    )
}
_TOP = {"rig": "table", "manoeuvre": "table", "dc_network": "table", "actuator": "array", "servo": "array"}


def _fmt(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _label(kind: str, i: int, table) -> str:
    name = table.get("name") if isinstance(table, dict) else None
    return f"{kind}[{i}] ({cut(name)})" if isinstance(name, str) and name else f"{kind}[{i}]"


def json_schema() -> dict:
    """JSON Schema (draft 2020-12 body) of a rig file."""

    def units(fields, what):
        return {"type": "array", "items": table_schema(fields), "description": what}

    return {
        "type": "object",
        "additionalProperties": False,
        "description": "ironbird rig: the actuators the real-time executive runs",
        "properties": {
            "rig": table_schema(RIG_FIELDS),
            "manoeuvre": table_schema(MANOEUVRE_FIELDS, "the built-in scripted manoeuvre"),
            "dc_network": table_schema(DC_NETWORK_FIELDS, "the rig's HVDC network (optional)"),
            "actuator": units(ACTUATOR_FIELDS, "full EMA models"),
            "servo": units(SERVO_FIELDS, "simplified rate-limited position servos"),
        },
        "anyOf": [{"required": ["actuator"]}, {"required": ["servo"]}],
    }


def _check_network(ctx: Errors, net: DCNetworkSpec) -> None:
    """Relations between the [dc_network] keys (each key's own range is checked by its Field)."""
    if net.chopper:
        if net.chopper_off_v >= net.chopper_on_v:
            ctx.err(
                "dc_network.chopper_off_v",
                "must be below chopper_on_v (the hysteresis band)",
                value=net.chopper_off_v,
                unit="V",
                allowed=f"< {net.chopper_on_v:g}",
            )
        if net.chopper_off_v <= net.source_voltage_v:
            ctx.err(
                "dc_network.chopper_off_v",
                "must be above source_voltage_v (else the chopper would burn the source's power at no load)",
                value=net.chopper_off_v,
                unit="V",
                allowed=f"> {net.source_voltage_v:g}",
            )
    if net.min_terminal_voltage_v >= net.source_voltage_v:
        ctx.err(
            "dc_network.min_terminal_voltage_v",
            "must be below source_voltage_v",
            value=net.min_terminal_voltage_v,
            unit="V",
            allowed=f"< {net.source_voltage_v:g}",
        )


# ---- generated rigs ---------------------------------------------------------------------------------
def fleet_text(n_actuators: int, template: str = "half_wing") -> str:
    """A rig file of ``n_actuators`` EMAs: copies of the shipped ``template`` rig's actuators
    (a fleet of half wings, ``hw<k>_<name>``), each copy with its own manoeuvre phase; no servos.
    ``rt/rigs/fleet_1000.toml`` is ``fleet_text(1000)`` (``tests/rt/test_rt_lanes.py``)."""
    if isinstance(n_actuators, bool) or int(n_actuators) != n_actuators or n_actuators < 1:
        raise InputError("fleet", "n_actuators", "must be a positive integer", value=n_actuators)
    doc = _read_doc(RIGS_DIR / f"{template}.toml", template)
    acts = doc.get("actuator", [])
    lines = [
        f"# generated by ironbird.rt.rig.fleet_text({int(n_actuators)}): {int(n_actuators)} EMAs, copies of",
        f"# the {template} rig's actuators (a fleet of half wings), each with its own manoeuvre phase",
        "[rig]",
        f'name = "fleet_{int(n_actuators)}"',
        f'description = "{int(n_actuators)} full-level EMAs: a fleet of {template} rigs without servos"',
        f"frame_rate_hz = {float(doc.get('rig', {}).get('frame_rate_hz', FRAME_RATE_HZ))!r}",
        "",
        "[manoeuvre]",
    ]
    for k, v in doc.get("manoeuvre", {}).items():
        lines.append(f"{k} = {v!r}")
    for i in range(int(n_actuators)):
        a = acts[i % len(acts)]
        lines += ["", "[[actuator]]", f'name = "hw{i // len(acts)}_{a["name"]}"']
        for k, v in a.items():
            if k in ("name", "phase_deg"):
                continue
            lines.append(f"{k} = " + (f'"{v}"' if isinstance(v, str) else repr(v)))
        lines.append(f"phase_deg = {round((360.0 * i / n_actuators) % 360.0 - 180.0, 6)!r}")
    return "\n".join(lines) + "\n"


# ---- loading ------------------------------------------------------------------------------------------
def rig_names() -> list[str]:
    return sorted(p.stem for p in RIGS_DIR.glob("*.toml"))


def resolve_rig_path(name_or_path) -> Path:
    """A shipped rig name or a path; InputError naming the choices otherwise."""
    p = Path(name_or_path)
    if p.suffix == "" and not p.exists():
        shipped = RIGS_DIR / f"{name_or_path}.toml"
        if shipped.exists():
            return shipped
        names = rig_names()
        raise InputError(
            "--rig",
            "rig",
            "unknown rig (not a shipped rig name nor a file)",
            value=str(name_or_path),
            allowed=", ".join(names) + " or a .toml file",
            suggestion=close_match(str(name_or_path), names),
        )
    return p


def _read_doc(path: Path, source: str) -> dict:
    return read_toml(path, "rig", source)


def load_rig(name_or_path="half_wing") -> Rig:
    """Read and check a rig (shipped name or .toml path); all errors raised together."""
    path = resolve_rig_path(name_or_path)
    source = str(path)
    doc = _read_doc(path, source)
    return parse_rig(doc, source, path.parent, default_name=path.stem)


def parse_rig(doc: dict, source: str, base_dir: Path | None = None, default_name: str = "rig") -> Rig:
    """A rig from an already parsed TOML document."""
    from ironbird.params import load_params

    ctx = Errors(source)
    for key, val in doc.items():
        if key not in _TOP:
            ctx.err(
                key,
                "unknown top-level key or table",
                value=val if not isinstance(val, (dict, list)) else None,
                allowed="[rig], [manoeuvre], [dc_network], [[actuator]], [[servo]]",
                suggestion=close_match(key, _TOP),
            )
    rig_t = doc.get("rig", {})
    if not isinstance(rig_t, dict):
        ctx.err("rig", "must be a table [rig]", value=rig_t)
        rig_t = {}
    rig_v = read_table(ctx, "rig", rig_t, RIG_FIELDS)
    man_t = doc.get("manoeuvre", {})
    if not isinstance(man_t, dict):
        ctx.err("manoeuvre", "must be a table [manoeuvre]", value=man_t)
        man_t = {}
    man_v = read_table(ctx, "manoeuvre", man_t, MANOEUVRE_FIELDS)
    net = None
    if "dc_network" in doc:
        net_t = doc["dc_network"]
        if not isinstance(net_t, dict):
            ctx.err("dc_network", "must be a table [dc_network]", value=net_t)
        else:
            net = DCNetworkSpec(**read_table(ctx, "dc_network", net_t, DC_NETWORK_FIELDS))
            _check_network(ctx, net)

    def array_of_tables(kind):
        raw = doc.get(kind, [])
        if isinstance(raw, dict):
            ctx.err(kind, f"must be an array of tables [[{kind}]] (write [[{kind}]], not [{kind}])")
            return []
        if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
            ctx.err(kind, f"must be an array of tables [[{kind}]]", value=raw)
            return []
        return raw

    actuators: list[ActuatorSpec] = []
    servos: list[ServoSpec] = []
    seen: dict[str, str] = {}
    for kind, tables, fields, cls, out in (
        ("actuator", array_of_tables("actuator"), ACTUATOR_FIELDS, ActuatorSpec, actuators),
        ("servo", array_of_tables("servo"), SERVO_FIELDS, ServoSpec, servos),
    ):
        for i, table in enumerate(tables):
            label = _label(kind, i, table)
            vals = read_table(ctx, label, table, fields)
            if "name" not in vals:
                continue
            if "level" in vals:
                vals["level"] = levels.get_level(vals["level"]).name
            name = vals["name"]
            if name in seen:
                ctx.err(f"{label}.name", f"duplicate name (already used by {seen[name]})", value=name)
                continue
            seen[name] = label
            if "set" in vals:
                vals["overrides"] = vals.pop("set")
            out.append(cls(**vals, label=label))
    if not doc.get("actuator") and not doc.get("servo") and "actuator" not in [e.key for e in ctx.errors]:
        ctx.err("actuator", "a rig needs at least one [[actuator]] or [[servo]]")

    rig = Rig(
        name=rig_v.get("name", default_name),
        source=source,
        description=rig_v.get("description", ""),
        frame_rate_hz=rig_v.get("frame_rate_hz", FRAME_RATE_HZ),
        frequency_hz=man_v.get("frequency_hz", 0.5),
        ramp_s=man_v.get("ramp_s", 1.0),
        actuators=actuators,
        servos=servos,
        dc_network=net,
    )
    if net is None:
        for a in actuators:
            if a.feeder_resistance_ohm is not None:
                ctx.err(
                    f"{a.label}.feeder_resistance_ohm",
                    "a feeder needs a DC network: add a [dc_network] section or remove the key",
                    value=a.feeder_resistance_ohm,
                    unit="ohm",
                )

    # parameter sets (loaded once per distinct file + overrides) and physical consistency
    cache: dict = {}
    rates: dict[float, str] = {}
    for a in actuators:
        key_p = f"{a.label}.params"
        if a.params == "reference":
            ppath = None
        else:
            ppath = Path(a.params)
            if not ppath.is_absolute() and base_dir is not None:
                ppath = base_dir / ppath
            if not ppath.exists():
                ctx.err(
                    key_p,
                    f"no such parameter file ({ppath})",
                    value=a.params,
                    allowed='"reference" or a parameter .toml file (relative to the rig file)',
                )
                continue
        ck = (str(ppath), a.overrides)
        if ck not in cache:
            try:
                cache[ck] = load_params(ppath, a.overrides)
            except (InputError, InputErrors) as exc:
                inner = exc.errors if isinstance(exc, InputErrors) else [exc]
                for e in inner:
                    from_set = a.overrides and str(e.source).startswith("--set")
                    ctx.err(
                        f"{a.label}.set" if from_set else key_p,
                        f"invalid parameter set: {e}",
                        value=list(a.overrides) if from_set else a.params,
                    )
                cache[ck] = None
        ps = cache[ck]
        if ps is None:
            continue
        rig.param_sets[a.name] = ps
        rate = float(ps["controller.step_rate_hz"])
        rates.setdefault(rate, a.label)
        lo, hi = float(ps["endstops.rod_min_m"]), float(ps["endstops.rod_max_m"])
        if not lo <= a.rod_position_m <= hi:
            ctx.err(
                f"{a.label}.rod_position_m",
                "outside the rod endstops of its parameter set",
                value=a.rod_position_m,
                unit="m",
                allowed=f"[{_fmt(lo)}, {_fmt(hi)}]",
            )
        else:
            amax = min(a.rod_position_m - lo, hi - a.rod_position_m)
            if a.command_amplitude_m > amax:
                ctx.err(
                    f"{a.label}.command_amplitude_m",
                    "the manoeuvre would command the rod beyond an endstop",
                    value=a.command_amplitude_m,
                    unit="m",
                    allowed=f"[0, {amax:.6g}]",
                )
    if len(rates) > 1:
        desc = ", ".join(f"{r:g} Hz ({lab})" for r, lab in rates.items())
        ctx.err("actuator", "all actuators of a rig must share one step rate", value=desc)
    if rates:
        rig.step_rate_hz = next(iter(rates))
    spf = rig.step_rate_hz / rig.frame_rate_hz
    if "frame_rate_hz" in rig_v and (spf < 1.0 or abs(spf - round(spf)) > 1e-9):  # else reported
        step = rig.step_rate_hz
        divisors = [d for d in (1000, 500, 250, 200, 100, 50) if (step / d).is_integer()]
        ctx.err(
            "rig.frame_rate_hz",
            f"the step rate {step:g} Hz is not an integer multiple of it",
            value=rig.frame_rate_hz,
            unit="Hz",
            allowed=f"{step:g} Hz divided by an integer"
            + (f", e.g. {', '.join(map(str, divisors))}" if divisors else ""),
        )
    for s in servos:
        if s.stroke_min_m >= s.stroke_max_m:
            ctx.err(
                f"{s.label}.stroke_max_m",
                "must be greater than stroke_min_m",
                value=s.stroke_max_m,
                unit="m",
                allowed=f"> {s.stroke_min_m:g}",
            )
            continue
        if not s.stroke_min_m <= s.position_m <= s.stroke_max_m:
            ctx.err(
                f"{s.label}.position_m",
                "outside the stroke",
                value=s.position_m,
                unit="m",
                allowed=f"[{s.stroke_min_m:g}, {s.stroke_max_m:g}]",
            )
            continue
        amax = min(s.position_m - s.stroke_min_m, s.stroke_max_m - s.position_m)
        if s.command_amplitude_m > amax:
            ctx.err(
                f"{s.label}.command_amplitude_m",
                "the manoeuvre would command the servo beyond its stroke",
                value=s.command_amplitude_m,
                unit="m",
                allowed=f"[0, {amax:.6g}]",
            )
        if s.load_amplitude_n > s.load_max_n:
            ctx.err(
                f"{s.label}.load_amplitude_n",
                "exceeds load_max_n",
                value=s.load_amplitude_n,
                unit="N",
                allowed=f"[0, {s.load_max_n:g}]",
            )
    ctx.raise_if_any()
    return rig
