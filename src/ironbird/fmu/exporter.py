"""``export_fmu``: one actuator as an FMI 2.0 or 3.0 co-simulation FMU (Linux and Windows x86_64).

The FMU is the compiled step of this process's kernel (``ironbird.fmu.build``) with a parameter
set, a level and fault start values baked in:

* ``modelDescription.xml``: every input of ``core.catalog.INPUTS`` (causality input, start value)
  and every output of ``core.catalog.OUTPUTS`` (causality output), named and with units, ranges,
  variability (discrete: the whole-valued ones) and descriptions as in the catalogue --
  the names of the iron-bird ICD; the supply voltage as a fixed parameter; UnitDefinitions;
  ModelStructure (outputs and initial unknowns, no direct feedthrough: an output after doStep is
  the signal of the last kernel step of that communication step).  FMI 2.0: every variable
  Real; FMI 3.0: typed (:func:`fmi3_type`: Float64, Int32, Boolean), the same names and value
  references, plus ``time`` and, with ``scheduled``, the input clock ``frame_clock``.
* ``binaries/linux64/ironbird_ema.so`` (FMI 3.0: ``binaries/x86_64-linux``) and, with MinGW-w64,
  ``binaries/win64/ironbird_ema.dll`` (FMI 3.0: ``binaries/x86_64-windows``)
* ``resources/parameters.toml`` (the parameter set, ``ParameterSet.to_toml()``) and
  ``resources/ironbird.json`` (level, faults, start values, step, versions, coefficient digest,
  how the kernel's external symbols were resolved).

Semantics: ``fmi2DoStep(t, h)`` / ``fmi3DoStep`` runs ``h * 12000`` kernel steps (``step_n``) with the
inputs held, exactly like ``Model.step_n``; the initial state is ``Model(params, level, rod_position_m)``'s.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import tempfile
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ironbird._version import __version__
from ironbird.core import catalog as C
from ironbird.core import layout as L
from ironbird.errors import InputError, close_match
from ironbird.fmu import build
from ironbird.fmu.references import (
    FMI3_TYPES,
    VR_CLOCK,
    VR_INPUT0,
    VR_OUTPUT0,
    VR_PARAM0,
    VR_TIME,
    fmi3_type,
    fmi3_types,
)

MODEL_IDENTIFIER = "ironbird_ema"
DEFAULT_STEP_S = 0.002
MAX_SECONDS_PER_CALL = 60.0  # bound of one doStep (the kernel loop runs h * rate steps)

#: inputs that only take whole values (modes, switches) -> variability "discrete"
DISCRETE_INPUTS = tuple(s.name for s in C.INPUTS if s.kind != "continuous")
#: the inputs that inject a fault (core.catalog.FAULTS), in input order
FAULT_INPUTS = tuple(n for n in L.INPUT_NAMES if any(f.input == n for f in C.FAULTS))


# ---- variable names ---------------------------------------------------------------------------------
def variable_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """FMI names of the inputs and of the outputs: the catalogue's names (``core.catalog``).

    FMI names must be unique; the catalogue keeps input and output names apart (``tests/test_catalog.py``),
    and an export stops here if a future entry breaks that."""
    clash = sorted(set(L.INPUT_NAMES) & set(L.OUTPUT_NAMES))
    if clash:
        raise InputError(
            "export-fmu",
            "variable names",
            "an input and an output share a name, which FMI forbids; rename one in core/catalog.py",
            value=", ".join(clash),
        )
    return L.INPUT_NAMES, L.OUTPUT_NAMES


# ---- units ------------------------------------------------------------------------------------------
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_DERIVED = {
    "1": {},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "A": {"A": 1},
    "K": {"K": 1},
    "rad": {"rad": 1},
    "Hz": {"s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "Wb": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
}


def si_exponents(unit: str) -> dict[str, int]:
    """SI base exponents of a layout unit string such as ``N*m``, ``rad/s``, ``W/(A*V)``."""
    tokens = re.findall(r"[A-Za-z]+|\d+|[*/^()]", unit.replace(" ", ""))
    pos = 0

    def peek():
        return tokens[pos] if pos < len(tokens) else None

    def take():
        nonlocal pos
        pos += 1
        return tokens[pos - 1]

    def factor():
        t = take()
        if t == "(":
            e = product()
            if take() != ")":
                raise ValueError(unit)
        elif t == "1":
            e = {}
        elif t in _DERIVED:
            e = dict(_DERIVED[t])
        else:
            raise ValueError(unit)
        if peek() == "^":
            take()
            k = int(take())
            e = {b: v * k for b, v in e.items()}
        return e

    def product():
        e = factor()
        while peek() in ("*", "/"):
            op = take()
            f = factor()
            for b, v in f.items():
                e[b] = e.get(b, 0) + (v if op == "*" else -v)
        return {b: v for b, v in e.items() if v}

    try:
        e = product()
        if pos != len(tokens):
            raise ValueError(unit)
    except (ValueError, IndexError):
        raise InputError(
            "export-fmu",
            "unit",
            "cannot express this unit in SI base units for the modelDescription's UnitDefinitions",
            value=unit,
            allowed=", ".join(_DERIVED) + " combined with * / ^ ( )",
        ) from None
    return e


# ---- faults and step ------------------------------------------------------------------------------
def parse_faults(faults, level) -> dict[str, float]:
    """``--fault NAME=SEVERITY`` items (strings, pairs or a mapping) -> {input name: start value}.

    NAME is an input (``eccentricity``) or a fault code (``EMSE``, ``core.catalog.FAULTS``).
    For the codes whose input selects one of several faults (MTBCKL -> backlash_fault 1,
    REBCKL -> 2) SEVERITY is 0 (off) or 1 (on); for the others it is the input's value (MBDO:
    the open switch 1..6, EMTTS: the onset 0/1).  A fault is refused below its ``min_level``.
    """
    if faults is None:
        return {}
    items = list(faults.items()) if isinstance(faults, Mapping) else list(faults)
    codes = {f.code: f for f in C.FAULTS}
    codes_upper = {k.upper(): k for k in codes}
    out: dict[str, float] = {}
    origin: dict[str, str] = {}
    for item in items:
        if isinstance(item, str):
            if "=" not in item:
                raise InputError(
                    "--fault",
                    item,
                    "expected NAME=SEVERITY",
                    value=item,
                    allowed="an input name ("
                    + ", ".join(FAULT_INPUTS)
                    + ") or a fault code ("
                    + ", ".join(codes)
                    + ")",
                )
            name, text = (s.strip() for s in item.split("=", 1))
            try:
                severity = float(text)
            except ValueError:
                raise InputError("--fault", name, "severity is not a number", value=text) from None
        else:
            name, severity = item
            name = str(name)
            severity = float(severity)
        if name.upper() in codes_upper:
            code = codes_upper[name.upper()]
            fault = codes[code]
            inp = fault.input
            if sum(f.input == inp for f in C.FAULTS) > 1:
                if severity not in (0.0, 1.0):
                    raise InputError(
                        "--fault",
                        code,
                        f"selects a {inp} variant: 0 off, 1 on",
                        value=severity,
                        allowed="0 or 1",
                    )
                severity *= fault.on_value
            label = code
        elif name in FAULT_INPUTS:
            inp, label = name, name
        else:
            raise InputError(
                "--fault",
                name,
                "unknown fault",
                value=name,
                allowed=", ".join(FAULT_INPUTS) + ", " + ", ".join(codes),
                suggestion=close_match(name, list(FAULT_INPUTS) + list(codes)),
            )
        lo, hi = L.INPUT_RANGES[inp]
        if not (math.isfinite(severity) and lo <= severity <= hi):
            raise InputError(
                "--fault",
                label,
                f"severity of {inp} out of range",
                value=severity,
                allowed=f"[{lo:g}, {hi:g}]",
            )
        if inp in DISCRETE_INPUTS and severity != round(severity):
            raise InputError(
                "--fault",
                label,
                f"{inp} takes whole values",
                value=severity,
                allowed=f"{int(lo)} ... {int(hi)}",
            )
        if inp in origin:
            raise InputError(
                "--fault", label, f"sets {inp} again (already set by {origin[inp]})", value=severity
            )
        need = _min_level(inp)
        if severity != 0.0 and any(a < b for a, b in zip(level.flags, need.flags)):
            raise InputError(
                "--fault",
                label,
                f"has no effect at level {level.name} "
                f"({level.version}): {inp} is modelled from level {need.name} on",
                value=severity,
                allowed=f"--level {need.name} or above (V15-V22: full with a fault)",
            )
        origin[inp] = label
        out[inp] = severity
    return out


def _min_level(inp: str):
    """The lowest level that models every fault ``inp`` injects (its kernel flags)."""
    from ironbird.sim.levels import get_level

    levels = [get_level(f.min_level) for f in C.FAULTS if f.input == inp]
    return max(levels, key=lambda lev: sum(lev.flags))


def steps_per_call(step_s: float, rate_hz: float) -> int:
    """Model steps per communication step; InputError unless step_s is a whole multiple."""
    try:
        step_s = float(step_s)
    except (TypeError, ValueError):
        raise InputError("--step", "step", "not a number", value=step_s, unit="s") from None
    exact = step_s * rate_hz if math.isfinite(step_s) else 0.0
    n = round(exact)
    max_n = int(round(MAX_SECONDS_PER_CALL * rate_hz))
    if not (1 <= n <= max_n and abs(exact - n) <= 1e-9 * n):
        near = sorted({min(max(k, 1), max_n) for k in (math.floor(exact), math.ceil(exact))})
        nearest = ", ".join(f"{k / rate_hz:.9g} ({k} steps)" for k in near)
        raise InputError(
            "--step",
            "communication step",
            f"must be a whole multiple of the model step 1/{rate_hz:g} s",
            value=step_s,
            unit="s",
            allowed=f"k/{rate_hz:g} with k = 1 ... {max_n}, e.g. "
            f"{24 / rate_hz:g} (24 steps, the default); nearest: {nearest}",
        )
    return n


# ---- exported parameters -----------------------------------------------------------------------------
def _supply_voltage_parameter(ps, level, c_base):
    """The supply voltage as an FMI parameter, if it enters only v_dc, v_max and 1/v_dc.

    Checked against ``build_coefficients`` for two other voltages: the C recomputation must give
    the very coefficient vector (bit for bit) that the parameter set with that voltage gives.
    Returns (parameter dict or None, reason).
    """
    from ironbird.params import load_schema
    from ironbird.sim.coefficients import build_coefficients

    spec = load_schema()["supply.voltage_v"]
    v0 = ps["supply.voltage_v"]
    m = ps["inverter.max_modulation"]
    # the voltage's other coefficients (sim/coefficients.py), in its operation order:
    # v_err = V t_dead f_pwm + V_f, dev_share = V_f / v_err, v_fw = share m V / sqrt(3) (or 1e300)
    inv = {}
    if hasattr(L, "C_VERR"):
        inv = {
            "td": ps["inverter.dead_time_s"],
            "fpwm": ps["inverter.pwm_frequency_hz"],
            "vf": ps["inverter.device_drop_v"],
            "fw": bool(ps["controller.field_weakening"]),
            "share": ps["controller.field_weakening_voltage_share"],
        }

    def recompute(expect, v):
        expect[L.C_VDC] = v
        expect[L.C_VMAX] = m * v / math.sqrt(3.0)
        expect[L.C_INV_VDC] = 1.0 / v
        if inv:
            v_err = v * inv["td"] * inv["fpwm"] + inv["vf"]
            expect[L.C_VERR] = v_err
            expect[L.C_DEVSHARE] = inv["vf"] / v_err if v_err > 0.0 else 0.0
            if inv["fw"]:
                expect[L.C_VFW] = inv["share"] * m * v / math.sqrt(3.0)

    for v in (0.8 * v0, 1.1 * v0):
        v = float(np.clip(v, spec.min, spec.max))
        try:
            c = build_coefficients(ps.with_overrides([f"supply.voltage_v={v!r}"]), level)
        except ValueError:
            continue
        expect = c_base.copy()
        recompute(expect, v)
        if not np.array_equal(c, expect):
            changed = [L.COEFFS[i] if i < len(L.COEFFS) else str(i) for i in np.nonzero(c != expect)[0]]
            return None, (
                "supply.voltage_v enters coefficients the FMU does not recompute: " + ", ".join(changed)
            )
    apply = [
        f"    c[{L.C_VDC}] = p[0];",
        f"    c[{L.C_VMAX}] = {_c_double(m)} * p[0] / sqrt(3.0);",
        f"    c[{L.C_INV_VDC}] = 1.0 / p[0];",
    ]
    if inv:
        apply += [
            f"    c[{L.C_VERR}] = p[0] * {_c_double(inv['td'])} * {_c_double(inv['fpwm'])}"
            f" + {_c_double(inv['vf'])};",
            f"    c[{L.C_DEVSHARE}] = c[{L.C_VERR}] > 0.0 ? {_c_double(inv['vf'])} / c[{L.C_VERR}] : 0.0;",
        ]
        if inv["fw"]:
            apply.append(f"    c[{L.C_VFW}] = {_c_double(inv['share'])} * {_c_double(m)} * p[0] / sqrt(3.0);")
    return {
        "name": "supply_voltage_v",
        "key": "supply.voltage_v",
        "unit": "V",
        "start": float(v0),
        "min": float(spec.min),
        "max": float(spec.max),
        "description": spec.meaning
        + " (recomputes v_dc, v_max, 1/v_dc"
        + (", the dead-time error and the field-weakening threshold" if inv else "")
        + " at fmi2ExitInitializationMode)",
        "apply": apply,
    }, "ok"


# ---- generated C ------------------------------------------------------------------------------------
def _c_double(v: float) -> str:
    v = float(v)
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "HUGE_VAL" if v > 0 else "-HUGE_VAL"
    return v.hex()


def _c_array(ctype: str, name: str, values, per_line: int = 4) -> str:
    if ctype == "double":
        items = [_c_double(v) for v in values]
    else:
        items = [f"INT64_C({int(v)})" for v in values]
    if not items:
        items = ["0"]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return f"const {ctype} {name}[{len(items)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _config_h(guid, model_name, rate_hz, n_sub, step_s, params, status_ok, scheduled=False) -> str:
    from ironbird.core.drivers import export

    proto = ", ".join(
        ["void **retptr", "void **excinfo"]
        + [f"{ctype} {'*' if size is not None else ''}{name}" for name, ctype, size in export.ARGUMENTS]
    )
    n_params = len(params)
    return "\n".join(
        [
            "/* generated by ironbird.fmu.exporter: do not edit */",
            "#ifndef IRONBIRD_FMU_CONFIG_H",
            "#define IRONBIRD_FMU_CONFIG_H",
            "#include <stdint.h>",
            f"#define IB_GUID {_c_string(guid)}",
            f"#define IB_MODEL_NAME {_c_string(model_name)}",
            f"#define IB_N_STATES {L.N_STATES}",
            f"#define IB_N_KSTATES {L.N_KSTATES}",
            f"#define IB_N_INPUTS {L.N_INPUTS}u",
            f"#define IB_N_COEFFS {L.N_COEFFS}",
            f"#define IB_N_FLAGS {L.N_FLAGS}",
            f"#define IB_N_OUTPUTS {L.N_OUTPUTS}u",
            f"#define IB_N_PARAMS {n_params}u",
            f"#define IB_N_PARAMS_ALLOC {max(n_params, 1)}",
            f"#define IB_VR_INPUT0 {VR_INPUT0}u",
            f"#define IB_VR_OUTPUT0 {VR_OUTPUT0}u",
            f"#define IB_VR_PARAM0 {VR_PARAM0}u",
            f"#define IB_VR_TIME {VR_TIME}u",
            f"#define IB_VR_CLOCK {VR_CLOCK}u",
            f"#define IB_SCHEDULED {int(scheduled)}",
            f"#define IB_STEP_RATE_HZ {_c_double(rate_hz)}",
            f"#define IB_N_SUB {n_sub}",
            f"#define IB_COMMUNICATION_STEP_S {_c_double(step_s)}",
            f"#define IB_MAX_STEPS_PER_CALL {int(round(MAX_SECONDS_PER_CALL * rate_hz))}",
            "/* FMI 3.0 types of the inputs and outputs: 0 Float64, 1 Int32, 2 Boolean */",
            "#define IB_INPUT_TYPES {" + ", ".join(map(str, fmi3_types()[0])) + "}",
            "#define IB_OUTPUT_TYPES {" + ", ".join(map(str, fmi3_types()[1])) + "}",
            f"#define IB_STATUS_OK {status_ok[0]}",
            f"#define IB_STATUS_NONE {status_ok[1]}",
            "extern const double ib_coefficients[IB_N_COEFFS];",
            "extern const int64_t ib_flags[IB_N_FLAGS];",
            "extern const double ib_x0[IB_N_STATES];",
            "extern const int64_t ib_ks0[IB_N_KSTATES];",
            "extern const double ib_u0[IB_N_INPUTS];",
            "extern const double ib_p0[IB_N_PARAMS_ALLOC];",
            "extern const double ib_param_min[IB_N_PARAMS_ALLOC];",
            "extern const double ib_param_max[IB_N_PARAMS_ALLOC];",
            "extern const char *const ib_param_names[IB_N_PARAMS_ALLOC];",
            "void ib_apply_parameters(double *c, const double *p);",
            "/* the kernel: core.drivers.export's entry, Numba's native calling convention,"
            " from its LLVM IR */",
            f"int32_t {build.ENTRY}({proto});",
            "#endif",
            "",
        ]
    )


def _data_c(c, flags, x0, ks0, u0, params) -> str:
    names = ", ".join(_c_string(p["name"]) for p in params) or '""'
    body = [line for p in params for line in p["apply"]]
    return "".join(
        [
            "/* generated by ironbird.fmu.exporter: the baked model data, do not edit */\n",
            '#include <math.h>\n#include <stdint.h>\n#include "ironbird_fmu_config.h"\n\n',
            _c_array("double", "ib_coefficients", c),
            _c_array("int64_t", "ib_flags", flags),
            _c_array("double", "ib_x0", x0),
            _c_array("int64_t", "ib_ks0", ks0),
            _c_array("double", "ib_u0", u0),
            _c_array("double", "ib_p0", [p["start"] for p in params]),
            _c_array("double", "ib_param_min", [p["min"] for p in params]),
            _c_array("double", "ib_param_max", [p["max"] for p in params]),
            f"const char *const ib_param_names[IB_N_PARAMS_ALLOC] = {{{names}}};\n\n",
            "void ib_apply_parameters(double *c, const double *p)\n{\n",
            "    (void)c;\n    (void)p;\n" if not body else "",
            "\n".join(body) + ("\n" if body else ""),
            "}\n",
        ]
    )


# ---- modelDescription.xml ---------------------------------------------------------------------------
def _num(v: float) -> str:
    return repr(float(v))


def _model_description(guid, model_name, description, u0, step_s, params) -> str:
    units = sorted(set(L.INPUT_UNITS + L.OUTPUT_UNITS) | {p["unit"] for p in params})
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiModelDescription fmiVersion="2.0"'
        f" modelName={quoteattr(model_name)} guid={quoteattr(guid)}"
        f" description={quoteattr(description)}"
        f" generationTool={quoteattr('ironbird ' + __version__)}"
        ' variableNamingConvention="flat" numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"'
        ' canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"'
        ' maxOutputDerivativeOrder="0" canRunAsynchronuously="false"'
        ' canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"'
        ' canGetAndSetFMUstate="false" canSerializeFMUstate="false"'
        ' providesDirectionalDerivative="false"/>',
        "  <UnitDefinitions>",
    ]
    for u in units:
        e = si_exponents(u)
        attrs = "".join(f' {b}="{e[b]}"' for b in _BASE if b in e)
        x.append(f"    <Unit name={quoteattr(u)}><BaseUnit{attrs}/></Unit>")
    x += [
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors: bad calls, rejected values"/>',
        '    <Category name="logAll" description="information (with debug logging on)"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0.0" stepSize="{_num(step_s)}"/>',
        "  <ModelVariables>",
    ]
    index = 0
    outputs = []

    def var(name, vr, causality, variability, desc, real, initial=None):
        nonlocal index
        index += 1
        init = f' initial="{initial}"' if initial else ""
        x.append(f"    <!-- index {index} -->")
        x.append(
            f'    <ScalarVariable name={quoteattr(name)} valueReference="{vr}"'
            f' description={quoteattr(desc)} causality="{causality}"'
            f' variability="{variability}"{init}>'
        )
        x.append(f"      <Real {real}/>")
        x.append("    </ScalarVariable>")
        return index

    for i, s in enumerate(C.INPUTS):
        lo, hi = s.range
        var(
            s.name,
            VR_INPUT0 + i,
            "input",
            "continuous" if s.kind == "continuous" else "discrete",
            s.meaning + " (out-of-range values are clamped, non-finite ones hold the last value)",
            f'unit={quoteattr(s.unit)} min="{_num(lo)}" max="{_num(hi)}" start="{_num(u0[i])}"',
        )
    out_names = variable_names()[1]
    for i, s in enumerate(C.OUTPUTS):
        outputs.append(
            var(
                out_names[i],
                VR_OUTPUT0 + i,
                "output",
                "continuous" if s.kind == "continuous" else "discrete",
                s.meaning,
                f"unit={quoteattr(s.unit)}",
                initial="calculated",
            )
        )
    for k, p in enumerate(params):
        var(
            p["name"],
            VR_PARAM0 + k,
            "parameter",
            "fixed",
            p["description"],
            f'unit={quoteattr(p["unit"])} min="{_num(p["min"])}" max="{_num(p["max"])}"'
            f' start="{_num(p["start"])}"',
            initial="exact",
        )
    x += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    # co-simulation outputs at a communication point come from the steps before it: no direct
    # feedthrough from the inputs set at that point (dependencies empty)
    x += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    x += ["    </Outputs>", "    <InitialUnknowns>"]
    x += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    x += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(x)


def _model_description3(guid, model_name, description, u0, step_s, params, rate_hz, scheduled=False) -> str:
    """modelDescription.xml of FMI 3.0: the same variables, value references and names as
    :func:`_model_description` (FMI 2.0), typed (:func:`fmi3_type`)."""
    units = sorted(
        {"s"}
        | {s.unit for s in C.INPUTS if fmi3_type(s, True) == "Float64"}
        | {s.unit for s in C.OUTPUTS if fmi3_type(s, False) == "Float64"}
        | {p["unit"] for p in params}
    )
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiModelDescription fmiVersion="3.0"'
        f" modelName={quoteattr(model_name)} instantiationToken={quoteattr(guid)}"
        f" description={quoteattr(description)}"
        f" generationTool={quoteattr('ironbird ' + __version__)}"
        ' variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"'
        ' canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false"'
        ' canSerializeFMUState="false" providesDirectionalDerivatives="false"'
        ' providesAdjointDerivatives="false" providesPerElementDependencies="false"'
        ' canHandleVariableCommunicationStepSize="true"'
        f' fixedInternalStepSize="{_num(1.0 / rate_hz)}" maxOutputDerivativeOrder="0"'
        ' providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false"'
        ' canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"'
        ' providesEvaluateDiscreteStates="false"/>',
    ]
    if scheduled:
        x.append(
            f'  <ScheduledExecution modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"'
            ' canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false"'
            ' canSerializeFMUState="false" providesDirectionalDerivatives="false"'
            ' providesAdjointDerivatives="false" providesPerElementDependencies="false"/>'
        )
    x += [
        "  <UnitDefinitions>",
    ]
    for u in units:
        e = si_exponents(u)
        attrs = "".join(f' {b}="{e[b]}"' for b in _BASE if b in e)
        x.append(f"    <Unit name={quoteattr(u)}><BaseUnit{attrs}/></Unit>")
    x += [
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors: bad calls, rejected values"/>',
        '    <Category name="logAll" description="information (with debug logging on)"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0.0" stepSize="{_num(step_s)}"/>',
        "  <ModelVariables>",
    ]
    outputs = []

    def var(kind, name, vr, causality, variability, desc, attrs, initial=None):
        init = f' initial="{initial}"' if initial else ""
        x.append(
            f'    <{kind} name={quoteattr(name)} valueReference="{vr}"'
            f' description={quoteattr(desc)} causality="{causality}"'
            f' variability="{variability}"{init}{attrs}/>'
        )

    def typed(s, kind, start=None):
        if kind == "Float64":
            a = f" unit={quoteattr(s.unit)}"
            if s.range is not None:
                a += f' min="{_num(s.range[0])}" max="{_num(s.range[1])}"'
            return a + (f' start="{_num(start)}"' if start is not None else "")
        if kind == "Boolean":
            return "" if start is None else f' start="{"true" if start else "false"}"'
        a = "" if s.range is None else f' min="{int(s.range[0])}" max="{int(s.range[1])}"'
        return a + ("" if start is None else f' start="{int(start)}"')

    names_in, names_out = variable_names()
    var("Float64", "time", VR_TIME, "independent", "continuous", "simulation time", ' unit="s"')
    if scheduled:
        # Scheduled Execution: one periodic input clock, the frame; its model partition runs the
        # communication step's kernel steps (fmi3ActivateModelPartition)
        var(
            "Clock",
            "frame_clock",
            VR_CLOCK,
            "input",
            "discrete",
            f"periodic frame clock ({1.0 / step_s:g} Hz): each activation runs "
            f"{round(step_s * rate_hz)} kernel steps of 1/{rate_hz:g} s with the inputs held",
            f' intervalVariability="constant" intervalDecimal="{_num(step_s)}" priority="0"',
        )
    for i, s in enumerate(C.INPUTS):
        kind = fmi3_type(s, True)
        var(
            kind,
            names_in[i],
            VR_INPUT0 + i,
            "input",
            "continuous" if kind == "Float64" else "discrete",
            s.meaning + " (out-of-range values are clamped, non-finite ones hold the last value)",
            typed(s, kind, u0[i]),
        )
    for i, s in enumerate(C.OUTPUTS):
        kind = fmi3_type(s, False)
        var(
            kind,
            names_out[i],
            VR_OUTPUT0 + i,
            "output",
            "continuous" if kind == "Float64" else "discrete",
            s.meaning,
            typed(s, kind),
            initial="calculated",
        )
        outputs.append(VR_OUTPUT0 + i)
    for k, p in enumerate(params):
        var(
            "Float64",
            p["name"],
            VR_PARAM0 + k,
            "parameter",
            "fixed",
            p["description"].replace("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"),
            f' unit={quoteattr(p["unit"])} min="{_num(p["min"])}" max="{_num(p["max"])}"'
            f' start="{_num(p["start"])}"',
            initial="exact",
        )
    x += ["  </ModelVariables>", "  <ModelStructure>"]
    # as for FMI 2.0: an output at a communication point comes from the kernel steps before it
    x += [f'    <Output valueReference="{vr}" dependencies=""/>' for vr in outputs]
    x += [f'    <InitialUnknown valueReference="{vr}" dependencies=""/>' for vr in outputs]
    x += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(x)


# ---- export -------------------------------------------------------------------------------------------
def _params(params):
    from ironbird.params import ParameterSet, load_params

    if isinstance(params, ParameterSet):
        return params
    return load_params(params)


def _zip_write(zf: zipfile.ZipFile, name: str, data: bytes, executable: bool = False) -> None:
    info = zipfile.ZipInfo(name, date_time=(2000, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o755 if executable else 0o644) << 16
    zf.writestr(info, data)


def export_fmu(
    params=None,
    level: str = "full",
    faults=None,
    step_s: float = DEFAULT_STEP_S,
    out_path="ironbird_ema.fmu",
    *,
    rod_position_m: float = 0.0,
    cpu: str = build.DEFAULT_CPU,
    supply_voltage_parameter: bool = True,
    fmi_version: int = 2,
    windows: bool | None = None,
    scheduled: bool = False,
) -> Path:
    """Build an FMI 2.0 co-simulation FMU of one actuator; returns its path.

    ``params``: ParameterSet, parameter file path or None (reference).  ``level``: a level name
    (``ironbird levels``; V15-V22 set their fault inputs' start values).  ``faults``:
    ``NAME=SEVERITY`` items (see :func:`parse_faults`), start values on top of the level's.
    ``step_s``: the communication step, a whole multiple of the model step (default 2 ms = 24
    steps); the FMU also accepts other whole multiples at run time.  ``rod_position_m``: the
    initial rod position (the state is at rest there, as ``Model(..., rod_position_m)``).
    ``cpu``: LLVM target CPU of the kernel object (default the x86-64 baseline).
    ``fmi_version``: 2 (FMI 2.0, every variable Real) or 3 (FMI 3.0: Float64, Int32 and Boolean
    variables, :func:`fmi3_type`), with the same names and value references.  ``windows``: also
    build the Windows x86-64 DLL (``binaries/win64`` / ``binaries/x86_64-windows``) with MinGW-w64;
    None (default): when ``x86_64-w64-mingw32-gcc`` is on PATH, True: required.  ``scheduled``
    (FMI 3.0 only): also offer Scheduled Execution, one periodic input clock ``frame_clock`` of
    the communication step whose model partition runs that step's kernel steps.
    """
    from ironbird.core.drivers import export
    from ironbird.sim.levels import get_level
    from ironbird.sim.model import Model

    out_path = Path(out_path)
    if out_path.suffix != ".fmu":
        raise InputError("--out", "out", "an FMU file name ends in .fmu", value=str(out_path))
    if fmi_version not in (2, 3):
        raise InputError(
            "--fmi", "FMI version", "writes FMI 2.0 and 3.0", value=fmi_version, allowed="2 or 3"
        )
    if scheduled and fmi_version != 3:
        raise InputError(
            "--scheduled",
            "Scheduled Execution",
            "is an FMI 3.0 interface",
            value=f"--fmi {fmi_version}",
            allowed="--fmi 3",
        )
    build.check_platform()
    build.find_c_compiler()
    build.fmi_headers(fmi_version)
    if windows is None:
        windows = build.has_mingw()
    elif windows:
        build.find_mingw()
    ps = _params(params)
    lev = get_level(level)
    fault_values = parse_faults(faults, lev)
    try:
        model = Model(ps, lev.name, rod_position_m=float(rod_position_m))
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(
            "--rod-position", "initial rod position", str(err), value=rod_position_m, unit="m"
        ) from None
    rate = model.step_rate_hz
    n_sub = steps_per_call(step_s, rate)
    step_s = n_sub / rate
    for name, value in fault_values.items():
        model.u[L.INPUT_NAMES.index(name)] = value
    model.x[L.S_U0 : L.S_U0 + L.N_INPUTS] = model.u  # held inputs = start values
    c = model.coefficients
    param_list = []
    reason = "not requested"
    if supply_voltage_parameter:
        p, reason = _supply_voltage_parameter(ps, lev, c)
        if p is None:
            warnings.warn(f"export-fmu: supply voltage not exported as a parameter: {reason}", stacklevel=2)
        else:
            param_list.append(p)

    obj, native = build.kernel_object(cpu)
    win_obj, win_native = build.kernel_object(cpu, "windows") if windows else (b"", None)
    start_values = {n: float(v) for n, v in zip(L.INPUT_NAMES, model.u)}
    model_name = f"ironbird EMA, level {lev.name} ({lev.version})"
    active = {k: v for k, v in start_values.items() if k in FAULT_INPUTS and v}
    description = (
        f"ironbird {__version__} real-time EMA model, level {lev.name} ({lev.version}): "
        f"{lev.description}; {rate:g} Hz kernel, {n_sub} steps per {step_s:g} s "
        "communication step" + (f"; fault start values {active}" if active else "")
    )
    data_c = _data_c(c, model.flags, model.x, model.ks, model.u, param_list)
    digest = hashlib.sha256()
    parts = [
        data_c.encode(),
        obj,
        build.WRAPPERS_C[fmi_version].read_bytes(),
        build.COMMON_H.read_bytes(),
        model_name.encode(),
        description.encode(),
        repr(step_s).encode(),
    ]
    if fmi_version != 2:
        parts.append(f"fmi{fmi_version}{' scheduled' if scheduled else ''}".encode())
    if windows:
        parts.append(win_obj)
    for part in parts:
        digest.update(hashlib.sha256(part).digest())
    h = digest.hexdigest()
    guid = "{" + f"{h[0:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"
    if fmi_version == 3:
        xml = _model_description3(guid, model_name, description, model.u, step_s, param_list, rate, scheduled)
    else:
        xml = _model_description(guid, model_name, description, model.u, step_s, param_list)
    binaries = {}
    for target in ("linux", "windows") if windows else ("linux",):
        spec = build.TARGETS[target]
        binaries[target] = f"binaries/{spec[fmi_version]}/{MODEL_IDENTIFIER}{spec['suffix']}"
    config_h = _config_h(guid, model_name, rate, n_sub, step_s, param_list, export.STATUS_OK, scheduled)
    meta = {
        "ironbird_version": __version__,
        "fmi_version": f"{fmi_version}.0",
        "interfaces": ["CoSimulation"] + (["ScheduledExecution"] if scheduled else []),
        "binaries": binaries,
        "fmu_type": "CoSimulation",
        "model_identifier": MODEL_IDENTIFIER,
        "guid": guid,
        "level": lev.name,
        "version": lev.version,
        "level_description": lev.description,
        "level_fault_inputs": dict(lev.fault_inputs),
        "faults": fault_values,
        "start_values": start_values,
        "initial_rod_position_m": float(rod_position_m),
        "step_rate_hz": rate,
        "communication_step_s": step_s,
        "steps_per_communication_step": n_sub,
        "parameter_source": str(ps.source),
        "parameter_overrides": list(ps.overrides),
        "coefficients_sha256": hashlib.sha256(np.ascontiguousarray(c).tobytes()).hexdigest(),
        "n_coefficients": int(c.size),
        "fmi_parameters": [{k: v for k, v in p.items() if k != "apply"} for p in param_list],
        "supply_voltage_parameter": reason,
        "value_references": {"inputs": VR_INPUT0, "outputs": VR_OUTPUT0, "parameters": VR_PARAM0}
        | ({"time": VR_TIME} if fmi_version == 3 else {})
        | ({"frame_clock": VR_CLOCK} if scheduled else {}),
        "native": native,
    }
    if fmi_version == 3:
        ins, outs = fmi3_types()
        meta["fmi3_types"] = {
            n: FMI3_TYPES[k] for n, k in zip(L.INPUT_NAMES + L.OUTPUT_NAMES, ins + outs) if k != 0
        }
    if windows:
        meta["native_windows"] = win_native
    with tempfile.TemporaryDirectory(prefix="ironbird_fmu_") as tmp:
        work = Path(tmp)
        so = work / f"{MODEL_IDENTIFIER}.so"
        cmd = build.link_shared_library(work, config_h, data_c, obj, so, fmi_version)

        def portable(cmd, folder):
            return [
                a.replace(str(folder), "<build>")
                .replace(str(build.WRAPPER_C.parent), "<ironbird/fmu>")
                .replace(str(build.fmi_headers(fmi_version)), "<fmpy/c-code>")
                for a in [Path(cmd[0]).name] + cmd[1:]
            ]

        meta["link_command"] = portable(cmd, work)
        glibc = build.glibc_versions(so)
        meta["glibc_symbols"] = glibc
        meta["requires_glibc"] = max(
            (g.split("@GLIBC_")[1] for g in glibc),
            key=lambda v: tuple(int(p) for p in v.split(".")),
            default=None,
        )
        files = {binaries["linux"]: so.read_bytes()}
        if windows:
            dll = work / "win" / f"{MODEL_IDENTIFIER}.dll"
            wcmd = build.link_shared_library(
                work / "win", config_h, data_c, win_obj, dll, fmi_version, "windows"
            )
            meta["windows_link_command"] = portable(wcmd, work / "win")
            meta["windows_imports"] = build.windows_imports(dll)
            files[binaries["windows"]] = dll.read_bytes()
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            _zip_write(zf, "modelDescription.xml", xml.encode())
            for name, data in files.items():
                _zip_write(zf, name, data, True)
            _zip_write(zf, "resources/parameters.toml", ps.to_toml().encode())
            _zip_write(
                zf, "resources/ironbird.json", (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode()
            )
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_bytes(buf.getvalue())
    return out_path


def fmu_metadata(fmu_path) -> dict:
    """``resources/ironbird.json`` of an exported FMU."""
    with zipfile.ZipFile(fmu_path) as zf:
        return json.loads(zf.read("resources/ironbird.json"))


__all__ = [
    "DEFAULT_STEP_S",
    "FMI3_TYPES",
    "MODEL_IDENTIFIER",
    "VR_INPUT0",
    "VR_OUTPUT0",
    "VR_PARAM0",
    "export_fmu",
    "fmi3_type",
    "fmi3_types",
    "fmu_metadata",
    "parse_faults",
    "si_exponents",
    "steps_per_call",
    "variable_names",
]
