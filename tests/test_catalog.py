"""The catalogue (core/catalog.py): it agrees with the kernel layout, every consumer derives from
it (a new signal or fault reaches the ICD, the FMU model description and the campaign spec), and
the committed docs tables are the generated ones."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ironbird.core import catalog as C
from ironbird.core import layout as L
from ironbird.sim.levels import LEVELS, get_level


def _doctables():
    """tools/doctables.py, the generator of the docs tables (outside the package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "tools" / "doctables.py"
    spec = importlib.util.spec_from_file_location("doctables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_SUFFIX_UNITS = {
    "_rad_s": "rad/s",
    "_nm": "N*m",
    "_rad": "rad",
    "_m": "m",
    "_a": "A",
    "_v": "V",
    "_n": "N",
    "_w": "W",
    "_k": "K",
    "_j": "J",
}


def _constants(prefix):
    return {k: v for k, v in vars(L).items() if k.startswith(prefix) and isinstance(v, int)}


def test_layout_indices_names_units_ranges_come_from_the_catalogue():
    assert L.INPUT_NAMES == tuple(s.name for s in C.INPUTS)
    assert L.OUTPUT_NAMES == tuple(s.name for s in C.OUTPUTS)
    assert L.INPUT_UNITS == tuple(s.unit for s in C.INPUTS)
    assert L.OUTPUT_UNITS == tuple(s.unit for s in C.OUTPUTS)
    assert L.INPUT_RANGES == {s.name: s.range for s in C.INPUTS}
    assert L.INPUT_DEFAULTS == {"brake_release": 1.0}
    # every signal has exactly one index constant, a plain int
    for prefix, n in (("IN_", L.N_INPUTS), ("Y_", L.N_OUTPUTS)):
        consts = _constants(prefix)
        assert all(type(v) is int for v in consts.values())
        assert sorted(consts.values()) == list(range(n)), prefix
    assert L.INPUT_NAMES[L.IN_BRAKE_RELEASE] == "brake_release"
    assert L.OUTPUT_NAMES[L.Y_BACKLASH] == "backlash_m"
    assert L.N_STATES == L.S_U0 + len(C.INPUTS)
    assert L.C_IN_HI - L.C_IN_LO == len(C.INPUTS)


def test_signal_entries_are_complete_and_consistent():
    from ironbird.fmu.exporter import si_exponents

    # one name space for inputs and outputs (FMI variable names are unique; Results, plots and
    # campaign records name a signal without saying which table it is in)
    clash = {s.name for s in C.INPUTS} & {s.name for s in C.OUTPUTS}
    assert not clash, clash
    for table in (C.INPUTS, C.OUTPUTS):
        assert len({s.name for s in table}) == len(table)
        assert len({s.icd for s in table}) == len(table)
        slots = sorted(s.slot for s in table if s.slot is not None)
        assert slots == list(range(len(slots)))
        for s in table:
            assert s.kind in C.KINDS and s.meaning and s.icd
            si_exponents(s.unit)  # an SI unit the FMU can declare
            suffix = next((k for k in _SUFFIX_UNITS if s.name.endswith(k)), None)
            if suffix is not None:  # the unit in the name is the unit
                assert s.unit == _SUFFIX_UNITS[suffix], s.name
    # ICD names are unique over both directions (an ICD's names are, whatever the pattern)
    assert not {s.icd for s in C.INPUTS} & {s.icd for s in C.OUTPUTS}
    for s in C.INPUTS:
        lo, hi = s.range
        assert lo < hi and lo <= s.default <= hi
        if s.kind != "continuous":
            assert lo == round(lo) and hi == round(hi)
    assert all(s.range is None for s in C.OUTPUTS)


def test_kernel_clamps_every_input_into_its_catalogue_range():
    from ironbird.sim.model import Model

    m = Model(level="full", fault_maps=())
    assert np.array_equal(m.coefficients[L.C_IN_LO : L.C_IN_HI], [s.range[0] for s in C.INPUTS])
    assert np.array_equal(m.coefficients[L.C_IN_HI : L.C_IN_HI + L.N_INPUTS], [s.range[1] for s in C.INPUTS])
    assert [m.inputs[s.name] for s in C.INPUTS] == [s.default for s in C.INPUTS]
    for i, s in enumerate(C.INPUTS):
        for bound, beyond in ((s.range[0], -1e3), (s.range[1], 1e3)):
            m.reset()
            m.u[i] = bound + beyond
            m.step_n(1)
            assert m.x[L.S_U0 + i] == bound, s.name  # held input: clamped to the bound


def test_fault_entries_are_complete_and_consistent():
    from ironbird.params.schema import load_schema
    from ironbird.sim.coefficients import FAULT_MAPS

    schema = load_schema()
    outputs = {s.name: s for s in C.OUTPUTS}
    inputs = {s.name: s for s in C.INPUTS}
    assert len({f.code for f in C.FAULTS}) == len(C.FAULTS)
    assert [f.level for f in C.FAULTS] == [f"V{15 + i}" for i in range(len(C.FAULTS))]
    for f in C.FAULTS:
        lo, hi = inputs[f.input].range
        assert f.injection in C.INJECTIONS and lo < f.on_value <= hi
        assert f.min_level in LEVELS and f.fault_map in FAULT_MAPS + (None,)
        assert all(p in schema for _key, p in f.settings)
        assert f.label_baseline is None or f.label_baseline in schema
        assert set(f.states) <= set(L.STATE_NAMES)
        if f.label is not None:
            assert outputs[f.label].recordable and f.severity_unit == outputs[f.label].unit
        else:
            assert f.severity_unit == inputs[f.input].unit
        lev = get_level(f.level)  # the Table-5 level holds it on
        assert lev.fault_inputs == ((f.input, f.on_value),)
        assert lev.flags == get_level("full").flags
    v22 = dict(get_level("V22").fault_inputs)
    assert v22 == {
        "magnet_degradation": 0.2,
        "eccentricity": 0.3,
        "tts_onset": 1.0,
        "switch_open": 1.0,
        "backlash_fault": 1.0,
        "efficiency_loss": 0.2,
    }


def test_consumers_use_the_catalogue():
    from ironbird.campaign import schedule, spec
    from ironbird.fmu import exporter
    from ironbird.link import icd
    from ironbird.rt.rig import Rig
    from ironbird.sim import batch

    assert spec.FAULT_TYPES == ("healthy",) + tuple(f.code for f in C.FAULTS)
    assert spec.MODIFIABLE_INPUTS == (
        "position_cmd_m",
        "speed_cmd_rad_s",
        "current_cmd_a",
        "hinge_moment_nm",
        "motor_load_torque_nm",
        "imposed_speed_rad_s",
    )
    assert schedule.SEVERITY_UNITS["MTBCKL"] == "m" and schedule.LABEL_SIGNALS["EMTTS"] == "tts_fraction"
    assert batch.DISCRETE == ("friction_mode", "status")
    assert "energy_dc_j" not in batch.RECORDABLE and len(batch.RECORDABLE) == L.N_OUTPUTS - 4
    assert batch.FRAME_RATE_HZ == Rig("r", "s").frame_rate_hz == C.FRAME_RATE_HZ == 500.0
    assert exporter.DISCRETE_INPUTS == (
        "mode",
        "brake_release",
        "rotor_condition",
        "tts_onset",
        "switch_open",
        "backlash_fault",
    )
    assert icd.EMA_INPUTS["tts_onset"].types == ("integer", "float")
    assert icd.DEFAULT_EMA_INPUTS[:3] == ("position_cmd", "brake_release", "mode")


def test_fault_codes_in_the_fmu_exporter_follow_the_catalogue():
    from ironbird.errors import InputError
    from ironbird.fmu.exporter import parse_faults

    full = get_level("full")
    assert parse_faults(["REBCKL=1", "EMSE=0.3"], full) == {"backlash_fault": 2.0, "eccentricity": 0.3}
    with pytest.raises(InputError, match="backlash_fault variant"):
        parse_faults(["MTBCKL=2"], full)
    # a fault is refused below the catalogue's min_level, accepted from it on
    with pytest.raises(InputError, match="modelled from level V7 on"):
        parse_faults(["MTEL=0.1"], get_level("V2"))
    assert parse_faults(["MTEL=0.1"], get_level("V7")) == {"efficiency_loss": 0.1}


# a new output, a new input and a new fault on it, added to the catalogue before anything else
# is imported: as if core/catalog.py had been edited
_DUMMY = """
import ironbird.core.catalog as C
C.INPUTS = C.INPUTS + (C.Signal("dummy_severity", "1", "continuous", (0.0, 0.5),
                                 "DUMMY severity", icd="dummy_severity", slot=12),)
C.OUTPUTS = C.OUTPUTS + (C.Signal("dummy_voltage_v", "V", "continuous", None, "a dummy output",
                                  icd="dummy_voltage", slot=17),)
C.FAULTS = C.FAULTS + (C.Fault("DUMMY", "dummy fault", "V23", "dummy degradation 10 %",
                               "dummy_severity", 0.1, "scale", "1", min_level="V8",
                               model="m", signature="s"),)
import json, sys
from pathlib import Path
import numpy as np
from ironbird.core import layout as L
from ironbird.link import icd as I
from ironbird.fmu import exporter as E
from ironbird.sim.levels import get_level
from ironbird.campaign.spec import parse_spec
from ironbird.campaign.plan import plan
from ironbird.campaign.schedule import frame_inputs
from ironbird.scenarios import load_scenario

out = {}
icd = I.generate_icd("single")
out["icd_in"] = [(s.signal, s.unit) for s in icd.inputs]
out["icd_out"] = [(s.signal, s.unit) for s in icd.outputs]
u0 = np.zeros(L.N_INPUTS)
xml = E._model_description("{g}", "m", "d", u0, 0.002, [])
out["fmu_has_output"] = 'name="dummy_voltage_v" valueReference="%d"' % (1000 + L.N_OUTPUTS - 1) in xml
out["fmu_has_input"] = 'name="dummy_severity" valueReference="%d"' % (L.N_INPUTS - 1) in xml
out["fmu_fault"] = E.parse_faults(["DUMMY=0.25"], get_level("full"))
try:
    E.parse_faults(["DUMMY=0.25"], get_level("V7"))
except Exception as e:
    out["fmu_refused"] = str(e)
doc = {"campaign": {"seed": 1, "output_dir": sys.argv[1], "scenarios": ["position_loop"],
                    "duration_s": 0.1},
       "record": {"signals": ["rod_position_m", "dummy_voltage_v"], "rate_hz": 1000.0},
       "faults": {"types": ["healthy", "DUMMY"],
                  "DUMMY": {"onset_s": 0.05, "severity": 0.2, "rate_per_s": 1.0}}}
spec = parse_spec(doc, "dummy.toml", Path("."))
out["types"] = list(spec.fault_types)
out["settings"] = sorted(spec.fault_settings["DUMMY"])
out["signals"] = list(spec.signals)
run = next(r for r in plan(spec) if r.fault == "DUMMY")
u = frame_inputs(run, load_scenario("position_loop"))
out["schedule"] = [float(u[k, L.INPUT_NAMES.index("dummy_severity")]) for k in (24, 25, 49)]
out["level_V22"] = dict(get_level("V22").fault_inputs)
print(json.dumps(out))
"""


def test_a_new_signal_and_fault_reach_icd_fmu_and_campaign(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_DUMMY), str(tmp_path / "d")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    # ICD: the slots put both into a generated ICD, at their place, with their units
    assert [s for s, _ in out["icd_in"]][12] == "dummy_severity"
    assert ["dummy_voltage", "V"] in out["icd_out"]
    assert [s for s, _ in out["icd_out"]].index("dummy_voltage") == [s for s, _ in out["icd_out"]].index(
        "status"
    ) + 1
    # FMU: an input and an output variable; the code is a --fault accepted from its min_level
    assert out["fmu_has_output"] and out["fmu_has_input"]
    assert out["fmu_fault"] == {"dummy_severity": 0.25}
    assert "modelled from level V8 on" in out["fmu_refused"]
    # campaign: a fault class with the scale settings, its schedule, and the output recordable
    assert out["types"] == ["healthy", "DUMMY"]
    assert out["settings"] == ["onset_s", "rate_per_s", "severity"]
    assert out["signals"] == ["rod_position_m", "dummy_voltage_v"]
    assert out["schedule"] == [0.0, pytest.approx(0.2), pytest.approx(0.2 + 24 * 0.002)]
    assert out["level_V22"]["dummy_severity"] == 0.1


def test_committed_docs_tables_are_the_generated_ones():
    doctables = _doctables()
    assert doctables.update(check=True) == [], "run: python tools/doctables.py"


def test_doctables_rewrites_a_block_and_refuses_a_missing_one():
    doctables = _doctables()
    begin = doctables._BEGIN.format(name="faults")
    end = doctables._END.format(name="faults")
    text = f"intro\n{begin}\n| old |\n{end}\nrest\n"
    new = doctables.render(text, "faults", doctables.faults_table())
    assert new.startswith(f"intro\n{begin}\n| fault |") and new.endswith(f"{end}\nrest\n")
    assert all(f"| {f.code} {f.name} |" in new for f in C.FAULTS)
    with pytest.raises(ValueError, match="expected one block"):
        doctables.render("no block\n", "faults", "| x |", "docs/faults.md")
