"""Hostile input files give a one-screen error and exit code 2 through every command, never a
traceback: integers of hundreds and thousands of digits, arrays nested thousands deep, values of
thousands of characters, an initial rod position beyond the endstops, a duration too long to hold."""

from pathlib import Path

import pytest

from ironbird.cli import main
from ironbird.errors import MAX_LISTED

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "src" / "ironbird" / "params" / "sets" / "reference.toml"
TINY = ROOT / "tests" / "campaign" / "data" / "tiny.toml"

PAYLOADS = {
    "digits_400": ("9" * 400, ("number too large", "must be positive")),
    "digits_5000": ("9" * 5000, ("(syntax): an integer too long to read",)),
    "nested_5000": ("[" * 5000 + "]" * 5000, ("(syntax): arrays or tables nested too deeply",)),
    "nested_100": ("[" * 100 + "]" * 100, ("(syntax): arrays or tables nested too deeply",)),
    "chars_5000": ('"' + "x" * 5000 + '"', ("(5002 characters)",)),
}


def _icd_text():
    from ironbird.link.icd import format_icd, generate_icd

    return format_icd(generate_icd("single"))


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


# file kind -> (a valid file with a slot for the payload, the command that reads it)
def _case(kind, tmp_path, payload):
    if kind == "params":
        text = REFERENCE.read_text().replace("resistance_ohm = 1.0\n", f"resistance_ohm = {payload}\n", 1)
        path = _write(tmp_path, "p.toml", text)
        return path, [["params", "check", str(path)], ["simulate", "current_loop", "--params", str(path)]]
    if kind == "scenario":
        path = _write(
            tmp_path,
            "s.toml",
            f'[scenario]\nname = "h"\nduration_s = 0.1\n[inputs]\nposition_cmd_m = {payload}\n',
        )
        return path, [["simulate", str(path)]]
    if kind == "rig":
        path = _write(tmp_path, "r.toml", f'[[actuator]]\nname = "a1"\nrod_position_m = {payload}\n')
        return path, [["rt", "--rig", str(path), "--duration", "0.1", "--no-realtime", "--quiet"]]
    if kind == "icd":
        text = _icd_text()
        assert "timeout_s = 0.1 " in text
        path = _write(tmp_path, "i.toml", text.replace("timeout_s = 0.1 ", f"timeout_s = {payload} ", 1))
        return path, [
            ["serve", "--rig", "single", "--icd", str(path), "--duration", "0.1", "--no-realtime", "--quiet"]
        ]
    text = TINY.read_text().replace("duration_s = 0.3\n", f"duration_s = {payload}\n", 1)
    path = _write(tmp_path, "c.toml", text)
    return path, [["campaign", str(path), "--dry-run", "--quiet", "--out", str(tmp_path / "out")]]


def run(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.err


def assert_one_screen(err, path):
    lines = err.splitlines()
    assert err.startswith("ironbird: error: ") and str(path) in err
    assert "Traceback" not in err
    assert len(lines) <= MAX_LISTED + 1 and all(len(line) < 1200 for line in lines), err[:2000]


@pytest.mark.parametrize("payload", list(PAYLOADS))
@pytest.mark.parametrize("kind", ["params", "scenario", "rig", "icd", "campaign"])
def test_hostile_value_gives_one_screen_error_and_exit_code_2(kind, payload, tmp_path, capsys):
    text, expected = PAYLOADS[payload]
    path, commands = _case(kind, tmp_path, text)
    for argv in commands:
        code, err = run(argv, capsys)
        assert code == 2, err
        assert_one_screen(err, path)
        assert any(e in err for e in expected), err


def test_hostile_key_and_thousands_of_errors_stay_on_one_screen(tmp_path, capsys):
    keys = "".join(f"k{i} = 1\n" for i in range(2000))  # unknown keys of the last group
    path = _write(tmp_path, "p.toml", REFERENCE.read_text() + keys + "[" + "g" * 5000 + "]\n")
    code, err = run(["params", "check", str(path)], capsys)
    assert code == 2
    assert_one_screen(err, path)
    assert "more errors in the same input" in err and "(5000 characters)" in err


def test_initial_rod_position_beyond_the_endstops(tmp_path, capsys):
    path = _write(
        tmp_path, "s.toml", '[scenario]\nname = "h"\nduration_s = 0.1\n[initial]\nrod_position_m = 0.5\n'
    )
    code, err = run(["simulate", str(path)], capsys)
    assert code == 2
    assert_one_screen(err, path)
    assert "initial.rod_position_m: outside the rod endstops" in err and "got 0.5 m" in err
    assert "allowed: [-0.018, 0.0202] m" in err
    spec = _write(
        tmp_path,
        "c.toml",
        TINY.read_text().replace('scenarios = ["position_loop"]', f'scenarios = ["{path}"]'),
    )
    code, err = run(["campaign", str(spec), "--dry-run", "--quiet"], capsys)
    assert code == 2 and "initial.rod_position_m: outside the rod endstops" in err


def test_duration_too_long_to_hold_is_refused_before_any_allocation(tmp_path, capsys):
    """A whole-run input array (``Scenario.inputs``, ``ironbird.simulate``) that would not fit is
    refused; ``ironbird simulate`` streams such a run in chunks instead (docs/files.md)."""
    from ironbird.errors import InputError
    from ironbird.scenarios import load_scenario
    from ironbird.sim.simulate import simulate, simulate_stream

    path = _write(tmp_path, "s.toml", '[scenario]\nname = "day"\nduration_s = 86400.0\n')
    with pytest.raises(InputError) as exc:
        simulate(path)
    err = f"ironbird: error: {exc.value}"
    assert_one_screen(err, path)
    assert "scenario.duration_s" in err and "input values" in err and "got 86400.0 s" in err
    assert "allowed: (0, 745.654] s" in err
    with pytest.raises(InputError, match=r"745\.654"):
        load_scenario(path).inputs(12000.0)
    stream = simulate_stream(path, record_rate_hz=1000, signals=["rod_position_m"])
    assert stream.records == 86_400_000 and stream.steps_done == 0  # nothing allocated or run yet
