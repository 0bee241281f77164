"""`register(subparsers)` and the argument errors of serve / peer (no server is started)."""

import argparse

import pytest

from ironbird.cli import main
from ironbird.errors import InputError
from ironbird.link.cli import register
from ironbird.link.manoeuvres import get_manoeuvre, parse_fault
from ironbird.link.server import parse_address


def test_register_adds_the_four_commands():
    p = argparse.ArgumentParser(prog="ironbird")
    register(p.add_subparsers(dest="command", required=True))
    for argv in (
        ["icd", "--rig", "single"],
        ["serve", "--timeout", "0.2"],
        ["peer", "--manoeuvre", "roll"],
        ["demo", "--duration", "5", "--json"],
    ):
        args = p.parse_args(argv)
        assert callable(args.func) and args.command == argv[0]
    assert p.parse_args(["serve"]).bind == "127.0.0.1:12000"
    assert p.parse_args(["demo"]).duration == 20.0


def test_addresses():
    assert parse_address("127.0.0.1:12000", "--bind") == ("127.0.0.1", 12000)
    assert parse_address("localhost:5", "--peer")[1] == 5
    assert parse_address("[::1]:7000", "--peer") == ("::1", 7000)
    for bad in ("127.0.0.1", "127.0.0.1:70000", ":12", "host:port"):
        with pytest.raises(InputError, match="--peer: address"):
            parse_address(bad, "--peer")


def test_serve_and_peer_report_bad_arguments(capsys):
    assert main(["serve", "--rig", "single", "--bind", "nowhere"]) == 2
    assert "--bind: address: must be HOST:PORT" in capsys.readouterr().err
    assert main(["serve", "--rig", "halfwing"]) == 2
    assert "did you mean 'half_wing'" in capsys.readouterr().err
    assert main(["peer", "--manoeuvre", "rol"]) == 2
    assert "unknown manoeuvre; got 'rol'" in capsys.readouterr().err
    assert main(["peer", "--fault", "soon:x.y=1"]) == 2
    assert "--fault: fault: cannot parse" in capsys.readouterr().err
    assert main(["peer", "--list"]) == 0
    assert "approach" in capsys.readouterr().out


def test_fault_syntax_and_manoeuvres_stay_in_range():
    ev = parse_fault("8.5:flap_inboard_fwd.efficiency_loss=0.3")
    assert (ev.time_s, ev.actuator, ev.signal, ev.value) == (8.5, "flap_inboard_fwd", "efficiency_loss", 0.3)
    m = get_manoeuvre("demo")
    for k in range(0, 10000, 7):
        t = k / 500
        assert all(-1.0 <= u <= 1.0 for u in m.group_commands(t, m.flight(t)))
