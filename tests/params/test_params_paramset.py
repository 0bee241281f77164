"""ParameterSet access, immutability, construction from values, and the to_toml round trip."""

import pytest

from ironbird.errors import InputError, InputErrors
from ironbird.params import ParameterSet, load_params, load_schema


@pytest.fixture(scope="module")
def ref():
    return load_params()


def test_item_unit_and_meaning_access(ref):
    assert ref["motor.resistance_ohm"] == 1.0
    assert ref.unit("motor.resistance_ohm") == "ohm"
    assert ref.unit("motor.pole_pairs") == "1"
    assert "resistance" in ref.meaning("motor.resistance_ohm")
    assert "motor.resistance_ohm" in ref and "motor.nothing" not in ref
    assert len(ref) == len(load_schema()) == len(list(ref))


def test_unknown_key_raises_key_error_with_suggestion(ref):
    with pytest.raises(KeyError, match=r"did you mean 'motor.resistance_ohm'"):
        ref["motor.resistanse_ohm"]
    with pytest.raises(KeyError):
        ref.unit("motor.nothing_like_it_at_all")


def test_group_returns_the_bare_keys_of_one_component(ref):
    motor = ref.group("motor")
    assert motor["pole_pairs"] == 3
    assert set(motor) == {s.key for s in load_schema().values() if s.group == "motor"}
    with pytest.raises(KeyError, match="did you mean 'motor'"):
        ref.group("motr")


def test_to_nested_has_toml_nesting_in_schema_order(ref):
    nested = ref.to_nested()
    assert list(nested)[:3] == ["supply", "inverter", "motor"]
    assert nested["motor"]["resistance_ohm"] == 1.0
    assert sum(len(t) for t in nested.values()) == len(ref)


def test_values_is_a_copy_so_the_set_cannot_be_changed_through_it(ref):
    values = ref.values
    values["motor.resistance_ohm"] = 99.0
    assert ref["motor.resistance_ohm"] == 1.0
    with pytest.raises(AttributeError):
        ref.source = "elsewhere"


def test_constructor_validates_values_like_a_file(ref):
    assert ParameterSet(ref.values) == ref
    bad = ref.values
    bad["motor.resistance_ohm"] = -1.0
    del bad["screw.lead_m"]
    with pytest.raises(InputErrors) as info:
        ParameterSet(bad, source="mine")
    assert {e.key for e in info.value.errors} == {"motor.resistance_ohm", "screw.lead_m"}
    assert all(e.source == "mine" for e in info.value.errors)


def test_to_toml_round_trip_gives_identical_values_and_types(ref, tmp_path):
    ps = ref.with_overrides(
        [
            "motor.resistance_ohm=0.30000000000000004",
            "inverter.pwm_timer_resolution_s=1e-9",
            "kinematics.stiffness_n_per_m=1e10",
            "hifi.backlash_contact_stiffness_n_per_m=4e10",
            "sensors.noise_enabled=true",
        ]
    )
    path = tmp_path / "dump.toml"
    path.write_text(ps.to_toml())
    back = load_params(path)
    assert back.values == ps.values
    assert [type(v) for v in back.values.values()] == [type(v) for v in ps.values.values()]
    assert back.source == str(path)
    text = ps.to_toml()
    assert "# override: motor.resistance_ohm=0.30000000000000004" in text
    assert "resistance_ohm = 0.30000000000000004  # ohm;" in text


def test_to_toml_of_the_reference_set_round_trips(ref, tmp_path):
    path = tmp_path / "ref.toml"
    path.write_text(ref.to_toml())
    assert load_params(path) == ref


def test_sets_compare_by_values_and_are_hashable(ref):
    other = load_params(overrides=["motor.resistance_ohm=1.0"])
    assert other == ref and hash(other) == hash(ref)
    assert ref.with_overrides(["motor.resistance_ohm=0.9"]) != ref
    assert "reference" in repr(ref)


def test_single_error_raises_input_error_not_a_list(ref):
    with pytest.raises(InputError):
        ParameterSet({**ref.values, "motor.resistance_ohm": -1.0})
