"""docs/reference-actuator.md is what tools/refdoc.py writes from the reference set and the models."""

import importlib.util
import math
from pathlib import Path

import pytest

from ironbird.params import load_params
from ironbird.params.schema import format_number

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "reference-actuator.md"
REGENERATE = "regenerate: python tools/refdoc.py docs/reference-actuator.md"


@pytest.fixture(scope="module")
def refdoc():
    spec = importlib.util.spec_from_file_location("refdoc", ROOT / "tools" / "refdoc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rendered(refdoc):
    return refdoc.render(load_params())


def test_refdoc_gives_every_parameter_a_row_with_value_unit_and_reason(rendered):
    ps = load_params()
    for name in ps:
        _group, _, key = name.partition(".")
        row = f"| `{key}` | {format_number(ps[name])} | {ps.unit(name)} | "
        assert row in rendered, name
    assert "| Sampling period of the current control loop |" in rendered


def test_committed_reference_doc_is_what_the_generator_writes(rendered):
    assert DOC.read_text(encoding="utf-8") == rendered, REGENERATE


def test_the_design_time_constant_is_one_step_over_the_table2_ratio(refdoc):
    assert refdoc.design_tau(load_params()) == pytest.approx(1 / 12000 / 3.65e-3, rel=1e-12)


def test_the_doubling_interval_comes_from_the_arrhenius_law_of_the_step(refdoc):
    ps = load_params()
    k_b, ea, t = 8.617333262e-5, ps["faults.tts_activation_energy_ev"], 423.15
    closed_form = 1 / (1 / t - k_b * math.log(2) / ea) - t
    assert refdoc.doubling_interval_k(ps, t) == pytest.approx(closed_form, rel=1e-6)
