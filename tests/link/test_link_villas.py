"""`ironbird icd --villas-config`: the VILLASnode gateway configuration parses as libconfig (the
``libconf`` parser villas-node itself depends on) and as JSON, and lists every ICD signal in order."""

import json

import pytest

from ironbird.cli import main
from ironbird.link import icd as I
from ironbird.link.villas import villas_config, write_villas_config
from ironbird.rt.rig import load_rig

libconf = pytest.importorskip("libconf", reason="libconf (with villas-node, the test extra) not installed")


def _plain(x):
    """libconf's AttrDicts and tuples as plain dicts and lists."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


@pytest.fixture(scope="module")
def half_wing():
    rig = load_rig("half_wing")
    return rig, I.generate_icd(rig, "EMA_{ACTUATOR}_{SIGNAL}", I.LinkSettings(format="protobuf", vectorize=4))


def _check(cfg, icd):
    irb, sim = cfg["nodes"]["ironbird"], cfg["nodes"]["simulator"]
    for node in (irb, sim):
        assert (node["type"], node["layer"]) == ("socket", "udp")
    assert irb["format"] == "protobuf" and irb["in"]["vectorize"] == 4
    assert [s["name"] for s in irb["in"]["signals"]] == [s.name for s in icd.outputs]
    assert [s["type"] for s in irb["in"]["signals"]] == icd.output_types
    assert [s["unit"] for s in irb["in"]["signals"]] == [s.unit for s in icd.outputs]
    assert [s["name"] for s in sim["in"]["signals"]] == [s.name for s in icd.inputs]
    assert [s["type"] for s in sim["in"]["signals"]] == icd.input_types
    assert len(irb["in"]["signals"]) == 308 and len(sim["in"]["signals"]) == 184
    assert {(p["in"], p["out"]) for p in cfg["paths"]} == {
        ("ironbird", "simulator"),
        ("simulator", "ironbird"),
    }


def test_libconfig_and_json_parse_and_list_every_signal_in_order(half_wing, tmp_path):
    _rig, icd = half_wing
    cfg = villas_config(icd, server=("::1", 12000), gateway=("::1", 12001), simulator=("127.0.0.1", 13000))
    _check(cfg, icd)
    assert cfg["nodes"]["ironbird"]["out"]["address"] == "[::1]:12000"
    assert cfg["nodes"]["simulator"]["out"]["address"] == "127.0.0.1:13000"
    text = write_villas_config(icd, tmp_path / "gw.conf")
    parsed = _plain(libconf.loads(text))
    assert parsed == villas_config(icd)  # the commented file says exactly what the dict says
    _check(parsed, icd)
    js = json.loads(write_villas_config(icd, tmp_path / "gw.json"))
    assert js == villas_config(icd)
    assert json.loads((tmp_path / "gw.json").read_text()) == js


def test_command_line(tmp_path, capsys):
    out = tmp_path / "gw.conf"
    argv = ["icd", "--rig", "single", "--format", "villas.human", "--villas-config", str(out)]
    assert main(argv + ["--gateway", "127.0.0.5:12001", "--simulator-format", "protobuf"]) == 0
    assert "VILLASnode gateway" in capsys.readouterr().err
    cfg = _plain(libconf.loads(out.read_text()))
    icd = I.generate_icd(load_rig("single"))
    assert cfg["nodes"]["ironbird"]["format"] == "villas.human"
    assert cfg["nodes"]["simulator"]["format"] == "protobuf"
    assert cfg["nodes"]["ironbird"]["in"]["address"] == "127.0.0.5:12001"
    assert [s["name"] for s in cfg["nodes"]["ironbird"]["in"]["signals"]] == [s.name for s in icd.outputs]
    # from an existing (edited) ICD: its own signals, in its own order
    p = tmp_path / "small.toml"
    small = I.Icd(
        icd.rig,
        icd.frame_rate_hz,
        [I.IcdSignal(0, "CMD", "aileron_inboard", "position_cmd", "m", "float")],
        [
            I.IcdSignal(0, "POS", "aileron_inboard", "rod_position", "m", "float"),
            I.IcdSignal(1, "ST", "aileron_inboard", "status", "1", "integer"),
        ],
    )
    I.write_icd(small, p)
    assert main(["icd", "--rig", "single", "--check", str(p), "--villas-config", "-"]) == 0
    text = capsys.readouterr().out
    cfg = _plain(libconf.loads(text[text.index("# VILLASnode") :]))
    assert cfg["nodes"]["ironbird"]["in"]["signals"] == [
        {"name": "POS", "type": "float", "unit": "m"},
        {"name": "ST", "type": "integer", "unit": "1"},
    ]
    assert cfg["nodes"]["simulator"]["in"]["signals"] == [{"name": "CMD", "type": "float", "unit": "m"}]
    assert main(["icd", "--rig", "single", "--vectorize", "0", "--villas-config", "-"]) == 2
    assert "--vectorize: out of range; got 0" in capsys.readouterr().err
