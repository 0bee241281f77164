"""The tables of the docs that list signals and faults, generated from ``core.catalog``.

A generated table sits in its Markdown file between two marker lines::

    <!-- generated: NAME (python tools/doctables.py; edit src/ironbird/core/catalog.py) -->
    | ... |
    <!-- end generated: NAME -->

``python tools/doctables.py`` rewrites every such block of ``docs/*.md`` from the catalogue;
``--check`` only reports the blocks that differ (exit code 1).  ``tests/test_catalog.py`` checks
that the committed docs equal the generated ones.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from ironbird.core import catalog as C

_BEGIN = "<!-- generated: {name} (python tools/doctables.py; edit src/ironbird/core/catalog.py) -->"
_END = "<!-- end generated: {name} -->"
#: generated table -> the docs file it lives in
FILES = {
    "signals": "model.md",
    "faults": "faults.md",
    "icd": "link.md",
    "fmu": "fmu.md",
    "campaign_faults": "campaign.md",
}


def _row(*cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def _table(header, rows) -> str:
    return "\n".join([_row(*header), "|" + "---|" * len(header), *rows])


def _range(lo, hi) -> str:
    return f"{lo:g} … {hi:g}"


def _level(name: str) -> str:
    return "all" if name == "reference" else "full" if name == "full" else f"{name}+"


def signals_table() -> str:
    """Every input and output of the step: name, unit, range, kind, ICD name, meaning."""
    rows = [
        _row(
            f"input {i}",
            f"`{s.name}`",
            s.unit,
            _range(*s.range),
            s.kind,
            f"{s.default:g}",
            f"`{s.icd}`",
            s.meaning,
        )
        for i, s in enumerate(C.INPUTS)
    ]
    rows += [
        _row(
            f"output {i}",
            f"`{s.name}`",
            s.unit,
            "",
            s.kind + ("" if s.recordable else " (not in campaigns)"),
            "",
            f"`{s.icd}`",
            s.meaning,
        )
        for i, s in enumerate(C.OUTPUTS)
    ]
    return _table(("index", "name", "unit", "range", "kind", "initial", "ICD signal", "meaning"), rows)


def _injected(f) -> str:
    lo, hi = next(s.range for s in C.INPUTS if s.name == f.input)
    if f.injection == "scale":
        return f"`{f.input}` {_range(lo, hi)}"
    if f.injection == "switch":
        return f"`{f.input}` {_range(1.0, hi)} (0 off)"
    return f"`{f.input}` = {f.on_value:g}"


def faults_table() -> str:
    """The faults: code, Table-5 level, input, the level that models it, model and signature."""
    rows = [
        _row(
            f"{f.code} {f.name}",
            f"{f.level}: {f.text}",
            _injected(f),
            _level(f.min_level),
            f.model,
            f.signature,
        )
        for f in C.FAULTS
    ]
    return _table(("fault", "Table 5 level", "input", "modelled from", "model", "where it shows"), rows)


def icd_table() -> str:
    """Every signal an ICD may carry, per actuator kind and direction (``ironbird icd --list``)."""
    from ironbird.link import icd as I

    groups = (
        ("inputs", "EMA", I.EMA_INPUTS, I.DEFAULT_EMA_INPUTS),
        ("inputs", "servo", I.SERVO_INPUTS, I.DEFAULT_SERVO_INPUTS),
        ("outputs", "EMA", I.EMA_OUTPUTS, I.DEFAULT_EMA_OUTPUTS),
        ("outputs", "servo", I.SERVO_OUTPUTS, I.DEFAULT_SERVO_OUTPUTS),
        ("outputs", f"`{I.LINK}`", I.LINK_OUTPUTS, I.DEFAULT_LINK_OUTPUTS),
        ("outputs", f"`{I.BUS}`", I.BUS_OUTPUTS, I.DEFAULT_BUS_OUTPUTS),
    )
    rows = [
        _row(
            direction,
            unit,
            f"`{d.signal}`",
            d.unit,
            " / ".join(d.types),
            "yes" if d.signal in generated else "",
            d.description,
        )
        for direction, unit, cat, generated in groups
        for d in cat.values()
    ]
    return _table(("direction", "unit", "signal", "unit of value", "type", "generated", "meaning"), rows)


def fmu_table() -> str:
    """The FMU's variables: value references, causality, names and variability."""
    from ironbird.fmu import exporter as E
    from ironbird.params.schema import load_schema

    volts = load_schema()["supply.voltage_v"]
    ins, outs = E.variable_names()
    discrete_in = ", ".join(f"`{s.name}`" for s in C.INPUTS if s.kind != "continuous")
    discrete_out = ", ".join(f"`{n}`" for s, n in zip(C.OUTPUTS, outs) if s.kind != "continuous")

    def typed(signals, names, is_input):
        by_type = {}
        for s, n in zip(signals, names):
            by_type.setdefault(E.fmi3_type(s, is_input), []).append(f"`{n}`")
        parts = [f"{', '.join(v)} `{k}`" for k, v in by_type.items() if k != "Float64"]
        return "FMI 3.0: " + "; ".join(parts) + ", the others `Float64`"

    rows = [
        _row(
            f"{E.VR_INPUT0} … {E.VR_INPUT0 + len(ins) - 1}",
            "input",
            "`core.catalog.INPUTS` in order: names, units, meanings and `min`/`max` (the input "
            "ranges) as in the catalogue; `start` = the model's defaults (brake released) with "
            f"the level's and `--fault` fault values.  {discrete_in} are `discrete`, the others "
            f"`continuous`.  {typed(C.INPUTS, ins, True)}",
        ),
        _row(
            f"{E.VR_OUTPUT0} … {E.VR_OUTPUT0 + len(outs) - 1}",
            "output",
            "`core.catalog.OUTPUTS` in order, with the catalogue's names (no output shares an "
            "input's name, as FMI requires: the sampled setpoint, speed reference and current "
            "demand are `position_setpoint_m`, `speed_reference_rad_s`, `current_demand_a`).  "
            f"{discrete_out} are `discrete`, the others `continuous`.  {typed(C.OUTPUTS, outs, False)}",
        ),
        _row(
            E.VR_PARAM0,
            "parameter (fixed)",
            f"`supply_voltage_v` [V], {_range(volts.min, volts.max)} V: set before "
            "`fmi2ExitInitializationMode` / `fmi3ExitInitializationMode`, which recomputes the "
            "coefficients it enters (`v_dc`, `v_max = max_modulation·V/√3`, `1/v_dc`, the "
            "inverter's `v_err = V t_dead f_pwm + V_f`, `dev_share`, `v_fw`) at no per-step cost.  "
            "The exporter "
            "checks against `build_coefficients` that the recomputed vector equals, bit for bit, "
            "the one of the parameter set with that voltage; if a future model makes the voltage "
            "enter other coefficients, the parameter is left out (with a warning).",
        ),
        _row(
            E.VR_TIME,
            "independent (FMI 3.0 only)",
            "`time` [s], the independent variable FMI 3.0 requires; read-only (`fmi3GetFloat64` gives the "
            "time of the last communication point)",
        ),
    ]
    return _table(("value reference", "causality", "names"), rows)


def campaign_faults_table() -> str:
    """The keys of ``[faults.<TYPE>]`` of a campaign spec, per fault class."""
    from ironbird.campaign.spec import FAULTS, _fault_settings
    from ironbird.params.schema import load_schema

    schema = load_schema()
    rows = []
    for code in FAULTS:
        for key, s in _fault_settings(code, None, schema, None).items():
            if key == "onset_s" and code != next(iter(FAULTS)):
                continue
            default = "required" if s.required else "base set" if s.param else f"{s.default:g}"
            allowed = (
                "[0, shortest simulated duration)"
                if key == "onset_s"
                else f"{s.allowed()} (the parameter's)"
                if s.param
                else s.allowed()
            )
            rows.append(
                _row("all" if key == "onset_s" else code, f"`{key}`", s.unit, allowed, default, s.meaning)
            )
    return _table(("fault", "key", "unit", "allowed", "default", "meaning"), rows)


TABLES = {
    "signals": signals_table,
    "faults": faults_table,
    "icd": icd_table,
    "fmu": fmu_table,
    "campaign_faults": campaign_faults_table,
}


def docs_dir() -> Path:
    """``docs/`` of the source tree this module belongs to."""
    return Path(__file__).resolve().parents[1] / "docs"


def render(text: str, name: str, table: str, source: str = "<text>") -> str:
    """``text`` with the block of table ``name`` replaced by ``table``."""
    begin, end = _BEGIN.format(name=name), _END.format(name=name)
    pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{source}: expected one block '{begin}' ... '{end}'")
    return pattern.sub(lambda _m: f"{begin}\n{table}\n{end}", text)


def update(docs: Path | None = None, check: bool = False) -> list[str]:
    """Regenerate every table in ``docs`` (default: the source tree's); returns the names of the
    tables that differed (with ``check``, nothing is written)."""
    docs = docs or docs_dir()
    changed = []
    for name, fname in FILES.items():
        path = docs / fname
        old = path.read_text(encoding="utf-8")
        new = render(old, name, TABLES[name](), str(path))
        if new != old:
            changed.append(name)
            if not check:
                path.write_text(new, encoding="utf-8")
    return changed


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    changed = update(check=check)
    for name in changed:
        print(f"{'differs' if check else 'rewrote'}: docs/{FILES[name]} table {name!r}")
    return 1 if check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
