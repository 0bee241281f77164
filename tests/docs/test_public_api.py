"""The public namespace: ``import ironbird as ib`` gives the whole user API, lazily, documented and typed."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import ironbird as ib

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import api_coverage  # noqa: E402  (tools/ is no package)

#: what the issue names, spelled as the namespace spells it
REQUIRED = {
    "simulate",
    "Model",
    "load_params",
    "load_scenario",
    "Results",
    "LEVELS",
    "simulate_hifi",
    "validate",
    "calibrate",
    "load_campaign",
}

#: names of the API that miss a docstring or a type hint: none (the test fails when one appears)
KNOWN_DOC_GAPS: set[str] = set()
KNOWN_TYPE_GAPS: set[str] = set()


def test_the_namespace_holds_the_user_api():
    assert REQUIRED <= set(ib.__all__)
    assert set(ib.__all__) == set(ib._LAZY) | {"__version__"}
    assert set(ib.__all__) <= set(dir(ib))


@pytest.mark.parametrize("name", sorted(ib._LAZY))
def test_each_name_is_the_object_of_its_home_module(name):
    module, attr = ib._LAZY[name]
    assert getattr(ib, name) is getattr(importlib.import_module(module), attr)


def test_the_names_are_what_they_say():
    from ironbird.analysis.calibration import calibrate
    from ironbird.analysis.validate import run_validation
    from ironbird.campaign import load
    from ironbird.hifi import simulate_hifi

    assert ib.validate is run_validation and ib.calibrate is calibrate
    assert ib.load_campaign is load and ib.simulate_hifi is simulate_hifi
    assert ib.LEVELS["full"].version == "V14" and ib.get_level("V1") is ib.LEVELS["reference"]
    assert ib.load_params()["supply.voltage_v"] == 270.0
    assert ib.load_scenario("position_loop").duration_s == pytest.approx(0.6)


def test_an_unknown_name_is_an_attribute_error_naming_it():
    with pytest.raises(AttributeError, match="'simulat'"):
        ib.simulat  # noqa: B018


def test_import_ironbird_loads_neither_numpy_nor_numba():
    code = "import sys, ironbird; print(sorted(m for m in ('numpy', 'numba', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_public_name_has_a_docstring_and_type_hints_but_the_known_gaps():
    cov = api_coverage.api_coverage()
    assert set(cov["docstring_missing"]) == KNOWN_DOC_GAPS
    assert set(cov["type_hints_missing"]) == KNOWN_TYPE_GAPS


def test_the_coverage_counter_sees_a_missing_docstring_and_a_missing_hint():
    def documented(x: int) -> int:
        """Doc."""
        return x

    def bare(x):
        return x

    assert api_coverage._fn_typed(documented) and not api_coverage._fn_typed(bare)
    tree = ast.parse("def a(): pass\ndef _b(): pass")
    assert [n.name for n in api_coverage._defs(tree.body)] == ["a"]
