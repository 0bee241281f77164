"""The operator console in real browsers (headless chromium through Selenium, headless Firefox ESR
through Marionette; every page test runs in both), against one running ``ironbird demo --console``
for the module (the half wing served on loopback, flown by the demo's peer): the tiles live, a
fault injected from the page reaching the loop, an out-of-range value refused on the page, a
recording from the page (at the frame rate, and at the step rate for one actuator), the DC bus
signals of a rig with a network, the token rule of a non-loopback console."""

import json
import math
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import BROWSERS
from console_helpers import get_json as _get
from console_helpers import wait as _wait

from ironbird.console.launch import TOKEN_ENV, free_tcp_port, subprocess_env
from ironbird.rt import telemetry as TM

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    rec_dir = tmp_path_factory.mktemp("console_records")
    port = free_tcp_port()
    cmd = [sys.executable, "-m", "ironbird", "demo", "--duration", "600", "--no-report", "--no-realtime",
           "--quiet", "--console", f"127.0.0.1:{port}", "--console-record-dir", str(rec_dir)]  # fmt: skip
    env = subprocess_env()
    env.pop(TOKEN_ENV, None)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = f"http://127.0.0.1:{port}/"
    try:
        state = _wait(
            lambda: (s := _get(url + "api/state")) and s["running"] and s["tiles"].get("frame", 0) > 50 and s,
            timeout_s=240,
            what="the demo's console",
        )
        yield {"url": url, "proc": proc, "segment": state["telemetry"], "records": rec_dir}
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


@pytest.fixture(scope="module", params=BROWSERS)
def page(request, demo, browser_factory):
    d = browser_factory(request.param)
    d.get(demo["url"])
    _wait(lambda: d.find_elements("css selector", "#tiles .tile"), what="the tiles")
    return d


def _tile_value(d, tile, sig):
    return d.find_element("css selector", f"#tile-{tile} [data-sig={sig}]").text


_TILE_JS = """
const out = {};
for (const t of document.querySelectorAll('#tiles .tile')) {
  out[t.id.slice(5)] = ['x', 'x_cmd', 'beta', 'force', 'iq', 'power', 'tw'].map(
    (s) => t.querySelector('[data-sig=' + s + ']').textContent);
}
return out;
"""


def _all_tiles(d):
    """Every EMA tile's shown values, read from the DOM in one call."""
    return {k: tuple(v) for k, v in d.execute_script(_TILE_JS).items()}


def test_every_rig_tile_appears_with_live_values(demo, page):
    meta = _get(demo["url"] + "api/meta")
    names = [a["name"] for a in meta["actuators"]] + meta["servos"]
    assert len(meta["actuators"]) == 14 and len(meta["servos"]) == 8
    tiles = [e.get_attribute("id") for e in page.find_elements("css selector", ".tile")]
    assert tiles == [f"tile-{n}" for n in names]
    # every EMA tile shows numbers, and they move: the demo rolls with the ailerons and spoilers
    # (their rods travel) and loads every surface with a gusty hinge moment (currents and forces)
    emas = names[:14]
    first = _all_tiles(page)
    assert sorted(first) == sorted(emas)
    assert all(math.isfinite(float(v)) for vals in first.values() for v in vals), first
    rollers = [n for n in emas if n.startswith(("aileron", "spoiler"))]
    changed = set()

    def moved():
        now = _all_tiles(page)
        changed.update(n for n in emas if now[n] != first[n])
        return len(changed) == 14 and all(now[n][0] != first[n][0] for n in rollers)

    _wait(moved, timeout_s=60, what="every EMA tile to change and the roll surfaces' rods to move")
    t0 = float(page.find_element("id", "rig-time").text)
    _wait(lambda: float(page.find_element("id", "rig-time").text) > t0 + 0.5, what="rig time to advance")
    # the loop's health is shown: a frame TET and the link's counters
    health = page.find_element("id", "health").text
    assert "TET per frame" in health and "no link" not in health


def _select(d, elem_id, value):
    """Choose an option as a user does (a click on it: the browser fires the select's change)."""
    d.find_element("css selector", f"#{elem_id} option[value='{value}']").click()


def _type(d, elem_id, text):
    e = d.find_element("id", elem_id)
    e.clear()
    e.send_keys(text)


def _ring_value(segment, actuator_index, signal):
    seg = TM.Segment.attach(segment)
    try:
        r = TM.RingReader(seg)
        r.next = max(0, r.written() - 50)
        rows = r.read()
        return rows[:, TM.N_FRAME + actuator_index * len(TM.EMA_SIGNALS) + TM.EMA_SIGNALS.index(signal)]
    finally:
        seg.close()


def test_a_fault_set_on_the_page_reaches_the_loop_and_the_event_log(demo, page):
    act, a = "flap_outboard_aft", 9
    _select(page, "f-actuator", act)
    _select(page, "f-fault", "MTEL")
    _type(page, "f-value", "0.35")
    _select(page, "f-onset-mode", "now")
    _select(page, "f-shape", "step")
    page.find_element("id", "f-apply").click()
    msg = _wait(lambda: (m := page.find_element("id", "fault-msg")).text and m, what="the answer")
    assert "accepted at frame" in msg.text and "ok" in msg.get_attribute("class"), msg.text
    # the loop's telemetry: the input in force on that actuator, and the tile shows it
    _wait(lambda: np.all(_ring_value(demo["segment"], a, "efficiency_loss") == 0.35), what="MTEL in the ring")
    assert np.all(_ring_value(demo["segment"], a - 1, "efficiency_loss") == 0.0)
    _wait(lambda: "MTEL 0.350" in _tile_value(page, act, "faults"), what="the tile's fault line")
    # the event log, on the page and from the API: time, actuator, fault, value, origin
    _wait(lambda: "MTEL" in page.find_element("id", "events").text, what="the event log row")
    ev = [e for e in _get(demo["url"] + "api/events") if e.get("fault") == "MTEL"][-1]
    assert ev["result"] == "accepted" and ev["actuator"] == act and ev["value"] == 0.35
    assert ev["origin"].startswith("page 127.0.0.1:") and ev["rig_time_s"] > 0 and ev["wall_time"]


def test_an_out_of_range_severity_typed_into_the_page_is_refused_with_a_message(demo, page):
    act, a = "aileron_outboard", 1
    before = _get(demo["url"] + "api/state")["health"]
    _select(page, "f-actuator", act)
    _select(page, "f-fault", "EMDMD")
    _type(page, "f-value", "1.5")
    page.find_element("id", "f-apply").click()
    msg = _wait(
        lambda: (m := page.find_element("id", "fault-msg")).text.startswith("\u2718") and m, what="refusal"
    )
    assert "severity out of range" in msg.text and "0 ... 0.95" in msg.text
    assert "err" in msg.get_attribute("class")
    _type(page, "f-value", "lots")  # malformed
    page.find_element("id", "f-apply").click()
    _wait(lambda: "not a number" in page.find_element("id", "fault-msg").text, what="malformed refusal")
    after = _get(demo["url"] + "api/state")["health"]
    assert after["console_refused"] == before["console_refused"] + 2
    assert after["commands_refused"] == before["commands_refused"]  # never sent to the loop
    assert np.all(_ring_value(demo["segment"], a, "magnet_degradation") == 0.0)
    ev = [e for e in _get(demo["url"] + "api/events") if e["kind"] == "command"][-2:]
    assert [e["result"] for e in ev] == ["refused by the console"] * 2


def test_a_recording_started_and_stopped_on_the_page_has_every_frame(demo, page):
    from ironbird.io.writers import read_parquet

    page.find_element("id", "rec-start").click()
    _wait(lambda: "recording" in page.find_element("id", "rec-msg").text, what="recording started")
    time.sleep(2.0)
    page.find_element("id", "rec-stop").click()
    msg = _wait(
        lambda: (t := page.find_element("id", "rec-msg").text).startswith("\u2714 wrote") and t, what="stop"
    )
    path = Path(msg.split("wrote ", 1)[1].split(":", 1)[0])
    assert path.parent == demo["records"]
    res = read_parquet(path)
    meta = _get(demo["url"] + "api/meta")
    acts = [a["name"] for a in meta["actuators"]]
    chosen = ["rod_position_m", "position_cmd_m", "surface_angle_rad", "rod_force_n", "i_q_a"]
    assert set(res.names) == {"sequence", "frame"} | {f"{a}.{s}" for a in acts for s in chosen}
    assert res.units["aileron_inboard.rod_force_n"] == "N" and res.units["aileron_inboard.i_q_a"] == "A"
    seq, frame = res["sequence"], res["frame"]
    assert len(res) >= 100  # 2 s of rig time at 500 Hz; a loaded machine skips frames (no timing here)
    assert np.all(np.diff(seq) == 1)  # no gap in the telemetry sequence
    # at the frame rate: one row per executed frame, 2 ms apart (more only where the loop skipped)
    dt = np.diff(res.time_s)
    assert np.allclose(dt, np.diff(frame) * 0.002, rtol=0, atol=1e-9)
    assert np.median(dt) == pytest.approx(0.002, abs=1e-12)
    m = res.metadata
    assert m["sequence_gaps"] == 0 and m["frames"] == len(res) and m["rig"] == "half_wing"
    assert any(e.get("fault") == "MTEL" for e in m["events"])  # the event log is saved with it
    side = json.loads(Path(str(path) + ".events.json").read_text())
    assert side == m["events"]


def test_a_recording_at_the_step_rate_of_one_actuator_has_every_step(demo, page):
    from ironbird.io.writers import read_parquet

    act = "spoiler_2"
    _select(page, "rec-rate", "step")
    _select(page, "rec-actuator", act)
    page.find_element("id", "rec-start").click()
    _wait(lambda: "at 12000 Hz" in page.find_element("id", "rec-msg").text, what="recording started")
    time.sleep(1.5)
    page.find_element("id", "rec-stop").click()
    msg = _wait(
        lambda: (t := page.find_element("id", "rec-msg").text).startswith("\u2714 wrote") and t, what="stop"
    )
    _select(page, "rec-rate", "frame")  # as it was, for the tests after this one
    path = Path(msg.split("wrote ", 1)[1].split(":", 1)[0])
    res = read_parquet(path)
    chosen = ["rod_position_m", "surface_angle_rad", "rod_force_n", "i_q_a"]  # the outputs checked
    assert set(res.names) == {"sequence", "frame", "step"} | {f"{act}.{s}" for s in chosen}
    assert res.units[f"{act}.rod_force_n"] == "N" and res.units[f"{act}.i_q_a"] == "A"
    m = res.metadata
    assert m["record_rate_hz"] == 12000.0 and m["sequence_gaps"] == 0 and m["rows"] == len(res)
    assert len(res) == 24 * m["frames"] and m["frames"] >= 50  # 1.5 s of 500 Hz frames, loaded machine
    seq, frame, step = res["sequence"], res["frame"], res["step"]
    assert np.array_equal(step, np.tile(np.arange(24.0), m["frames"]))
    assert np.all(np.diff(seq[::24]) == 1)  # every frame from the first probed one on
    # every step, 1/12000 s apart (more only where the loop skipped a frame)
    assert np.allclose(res.time_s, frame * 0.002 + (step + 1) / 12000, rtol=0, atol=1e-9)
    dt = np.diff(res.time_s)
    assert np.all(dt > 0) and np.median(dt) == pytest.approx(1 / 12000, abs=1e-12)
    # the rod's trajectory through the steps: it moves (the demo rolls with the spoilers), by less
    # than 0.1 mm a step (1.2 m/s, far above any rod speed of the rig), force and current finite
    x = res[f"{act}.rod_position_m"]
    assert np.ptp(x) > 0 and np.max(np.abs(np.diff(x)[np.diff(frame) == 0])) < 1e-4
    assert np.all(np.isfinite(res[f"{act}.rod_force_n"])) and np.all(np.isfinite(res[f"{act}.i_q_a"]))
    # the loop took the probe off again: the ring's blocks carry no probe
    seg = TM.Segment.attach(demo["segment"])
    try:
        _wait(lambda: (r := TM.RingReader(seg)) and (setattr(r, "next", r.written() - 5) or True)
              and np.all(r.read()[:, TM.F_PROBE] == -1), what="the probe off")  # fmt: skip
    finally:
        seg.close()


TOKEN = "s3cret-token-for-the-test"


@pytest.fixture(scope="module")
def token_console(demo):
    """A second console on the demo's loop, on 0.0.0.0 with a token (one for the module)."""
    env = subprocess_env()
    env.pop(TOKEN_ENV, None)
    port = free_tcp_port("0.0.0.0")
    base = [sys.executable, "-m", "ironbird", "console", "--attach", demo["segment"],
            "--bind", f"0.0.0.0:{port}"]  # fmt: skip
    proc = subprocess.Popen(base, env={**env, TOKEN_ENV: TOKEN}, stderr=subprocess.PIPE, text=True)
    try:
        line = _wait(lambda: proc.stderr.readline(), timeout_s=120, what="the console's URL")
        url = f"http://127.0.0.1:{port}/"
        _wait(lambda: _get(url + f"api/meta?token={TOKEN}"), timeout_s=120, what="the console with the token")
        yield {"url": url, "port": port, "line": line, "base": base, "env": env}
    finally:
        proc.kill()  # (how a console ends is not this fixture's subject: test_console_kill.py)
        proc.wait()


def test_a_non_loopback_console_needs_a_token_to_start_and_on_every_request(token_console):
    tc = token_console
    r = subprocess.run(tc["base"], env=tc["env"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "needs a token" in r.stderr
    assert f"?token={TOKEN}" in tc["line"] and "token required" in tc["line"]
    url, port = tc["url"], tc["port"]
    for path in ("", "api/meta", "api/state", "static/console.js", f"api/meta?token={TOKEN[:-1]}"):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(url + path, timeout=10)
        assert err.value.code == 401, path
    req = urllib.request.Request(url + "api/meta", headers={"Authorization": f"Bearer {TOKEN}"})
    assert urllib.request.urlopen(req, timeout=10).status == 200
    # the live channel: refused without the token, open with it
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    with pytest.raises(InvalidStatus) as err:
        connect(f"ws://127.0.0.1:{port}/ws", open_timeout=30)
    assert err.value.response.status_code == 403
    with connect(f"ws://127.0.0.1:{port}/ws?token={TOKEN}", open_timeout=30) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "hello"


def test_a_browser_without_the_token_is_refused_and_with_it_gets_the_page(demo, token_console, page):
    url = token_console["url"]
    try:
        page.get(url)
        assert "token is required" in page.find_element("tag name", "body").text
        page.get(url + f"?token={TOKEN}")
        _wait(lambda: page.find_elements("css selector", "#tiles .tile"), what="the page with the token")
    finally:
        page.get(demo["url"])  # back to the demo's console for the tests after this one
        _wait(lambda: page.find_elements("css selector", "#tiles .tile"), what="the tiles")


@pytest.fixture(scope="module")
def dc_console():
    """``ironbird rt --rig half_wing_dc --console``: the half wing on its shared DC network."""
    port = free_tcp_port()
    cmd = [sys.executable, "-m", "ironbird", "rt", "--rig", "half_wing_dc", "--duration", "600",
           "--no-realtime", "--quiet", "--console", f"127.0.0.1:{port}"]  # fmt: skip
    env = subprocess_env()
    env.pop(TOKEN_ENV, None)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    try:
        state = _wait(
            lambda: (s := _get(url + "api/state")) and s["running"] and s["tiles"].get("frame", 0) > 50 and s,
            timeout_s=240,
            what="the DC rig's console",
        )
        yield {"url": url, "segment": state["telemetry"]}
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_the_dc_bus_signals_of_a_rig_network_plot_on_the_page(demo, dc_console, page):
    from websockets.sync.client import connect

    meta = _get(dc_console["url"] + "api/meta")
    assert meta["dc_network"] is True and meta["bus_signals"][0][:2] == ["bus_voltage_v", "V"]
    page.get(dc_console["url"])
    try:
        _wait(lambda: page.find_elements("css selector", "#tiles .tile"), what="the DC rig's tiles")
        _select(page, "p-signal", "bus:bus_voltage_v")
        page.find_element("id", "p-add").click()
        plot = _wait(lambda: page.find_elements("css selector", "#plots .plot"), what="the plot")[-1]
        assert "bus_voltage_v [V]" in plot.text and "DC bus" in plot.text
        # the samples the page gets for it: the bus voltage of the ring (270 V source, loaded)
        port = dc_console["url"].rsplit(":", 1)[1].strip("/")
        with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=10) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
            ws.send(json.dumps({"subscribe": ["bus_voltage_v", "bus_load_power_w"]}))
            got = []
            t_end = time.monotonic() + 30
            while len(got) < 20 and time.monotonic() < t_end:
                msg = json.loads(ws.recv(timeout=10))
                if msg.get("type") == "tick" and msg["chart"]["t"]:
                    got += list(zip(*msg["chart"]["y"]))
        v = np.array([g[0] for g in got])
        p = np.array([g[1] for g in got])
        assert len(got) >= 20 and np.all((v > 200.0) & (v < 320.0)) and np.ptp(p) > 0
    finally:
        page.get(demo["url"])
        _wait(lambda: page.find_elements("css selector", "#tiles .tile"), what="the tiles")
