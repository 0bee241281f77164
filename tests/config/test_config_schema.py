"""``ironbird schema KIND``: every shipped file is valid against its JSON Schema, bad files are not."""

import json
import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from ironbird.cli import main
from ironbird.config.schema import KINDS, json_schema

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "src" / "ironbird"
SHIPPED = {
    "params": sorted((PKG / "params" / "sets").glob("*.toml")),
    "scenario": sorted((PKG / "scenarios" / "builtin").glob("*.toml")),
    "rig": sorted((PKG / "rt" / "rigs").glob("*.toml")),
    # examples/data holds the measured-data channel maps (io/measured.py: checked by its own tests)
    "campaign": sorted(ROOT.glob("examples/campaigns/**/*.toml"))
    + sorted((ROOT / "tests" / "campaign" / "data").glob("*.toml")),
}


@pytest.fixture(scope="module")
def validators():
    out = {}
    for kind in KINDS:
        schema = json_schema(kind)
        Draft202012Validator.check_schema(schema)
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        out[kind] = Draft202012Validator(schema)
    return out


def problems(validator, doc):
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in validator.iter_errors(doc)]


@pytest.mark.parametrize(
    "kind, path",
    [(k, p) for k, paths in SHIPPED.items() for p in paths],
    ids=lambda x: x if isinstance(x, str) else x.name,
)
def test_every_shipped_file_is_valid(validators, kind, path):
    assert problems(validators[kind], tomllib.loads(path.read_text())) == []


def test_every_kind_has_shipped_files():
    assert all(SHIPPED[k] for k in ("params", "scenario", "rig", "campaign"))


@pytest.mark.parametrize("rig", ["half_wing", "single"])
def test_generated_icds_are_valid(validators, rig):
    from ironbird.link.icd import format_icd, generate_icd

    doc = tomllib.loads(format_icd(generate_icd(rig)))
    assert problems(validators["icd"], doc) == []


def _reference():
    return tomllib.loads((PKG / "params" / "sets" / "reference.toml").read_text())


def _bad_params():
    doc = _reference()
    doc["motor"]["resistance_ohm"] = 250.0  # out of range
    doc["motor"]["pole_pairs"] = 3.5  # a float for an int
    doc["motor"]["resistnce_ohm"] = 1.0  # unknown key
    del doc["supply"]  # missing group
    return doc, ("motor/resistance_ohm", "motor/pole_pairs", "resistnce_ohm", "supply")


def _bad_scenario():
    doc = tomllib.loads((PKG / "scenarios" / "builtin" / "position_loop.toml").read_text())
    doc["scenario"]["duration_s"] = -1.0
    doc["inputs"]["position_cmd_m"] = {"kind": "stepp", "time_s": 0.1, "final": 0.001}
    doc["initial"] = {"rod_positon_m": 0.0}
    return doc, ("duration_s", "position_cmd_m", "rod_positon_m")


def _bad_rig():
    doc = tomllib.loads((PKG / "rt" / "rigs" / "single.toml").read_text())
    doc["actuator"][0]["levl"] = "full"
    doc["rig"]["frame_rate_hz"] = "fast"
    return doc, ("levl", "frame_rate_hz")


def _bad_icd():
    from ironbird.link.icd import format_icd, generate_icd

    doc = tomllib.loads(format_icd(generate_icd("single")))
    doc["link"]["safe_state"] = "hold_brakes"
    doc["inputs"]["signals"][0]["type"] = "int"
    del doc["outputs"]["signals"][0]["index"]
    return doc, ("safe_state", "type", "index")


def _bad_campaign():
    doc = tomllib.loads((ROOT / "examples" / "campaigns" / "balanced.toml").read_text())
    doc["campaign"]["seed"] = -1
    doc["faults"]["types"].append("EMDMDX")
    doc["dispersion"]["motor.resistance_ohm"] = {"kind": "gaussian", "std": 0.1}
    return doc, ("seed", "EMDMDX", "resistance_ohm")


@pytest.mark.parametrize(
    "kind, make",
    [
        ("params", _bad_params),
        ("scenario", _bad_scenario),
        ("rig", _bad_rig),
        ("icd", _bad_icd),
        ("campaign", _bad_campaign),
    ],
)
def test_known_bad_files_are_rejected_where_they_are_bad(validators, kind, make):
    doc, where = make()
    found = problems(validators[kind], doc)
    text = "\n".join(found)
    for part in where:
        assert part in text, f"{part} not reported:\n{text}"


def test_schema_command_writes_each_kind(tmp_path, capsys):
    for kind in KINDS:
        out = tmp_path / f"{kind}.schema.json"
        assert main(["schema", kind, "--out", str(out)]) == 0
        Draft202012Validator.check_schema(json.loads(out.read_text()))
    capsys.readouterr()
    assert main(["schema", "rig"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["properties"]["actuator"]["items"]["properties"]["rod_position_m"]["maximum"] == 2.0


def test_schema_carries_units_ranges_defaults_and_meanings():
    params = json_schema("params")
    r = params["properties"]["motor"]["properties"]["resistance_ohm"]
    assert r["type"] == "number" and r["minimum"] == 1e-4 and r["maximum"] == 100.0
    assert "[ohm]" in r["description"] and "resistance" in r["description"]
    assert params["properties"]["motor"]["additionalProperties"] is False
    rig = json_schema("rig")["properties"]["servo"]["items"]["properties"]
    assert rig["order"] == {"enum": [1, 2], "description": "order of the servo (1 or 2)", "default": 2}
