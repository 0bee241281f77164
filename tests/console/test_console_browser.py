"""The operator console in a real browser (headless chromium, Selenium), against a running
``ironbird demo --console`` (the half wing served on loopback, flown by the demo's peer): the
tiles live, a fault injected from the page reaching the loop, an out-of-range value refused on
the page, a recording from the page, the token rule of a non-loopback console."""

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


@pytest.fixture(scope="module")
def page(demo, browser_factory):
    d = browser_factory()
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
    from selenium.webdriver.support.ui import Select

    Select(d.find_element("id", elem_id)).select_by_value(value)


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
    assert len(res) >= 500  # 2 s at 500 Hz, on a loaded machine at least one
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


def test_a_non_loopback_console_needs_a_token_to_start_and_on_every_request(demo, browser_factory):
    env = subprocess_env()
    env.pop(TOKEN_ENV, None)
    port = free_tcp_port("0.0.0.0")
    base = [
        sys.executable,
        "-m",
        "ironbird",
        "console",
        "--attach",
        demo["segment"],
        "--bind",
        f"0.0.0.0:{port}",
    ]
    r = subprocess.run(base, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "needs a token" in r.stderr
    token = "s3cret-token-for-the-test"
    proc = subprocess.Popen(base, env={**env, TOKEN_ENV: token}, stderr=subprocess.PIPE, text=True)
    try:
        line = _wait(lambda: proc.stderr.readline(), timeout_s=60, what="the console's URL")
        assert f"?token={token}" in line and "token required" in line
        url = f"http://127.0.0.1:{port}/"
        _wait(lambda: _get(url + f"api/meta?token={token}"), what="the console with the token")
        for path in ("", "api/meta", "api/state", "static/console.js", f"api/meta?token={token[:-1]}"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(url + path, timeout=5)
            assert err.value.code == 401, path
        req = urllib.request.Request(url + "api/meta", headers={"Authorization": f"Bearer {token}"})
        assert urllib.request.urlopen(req, timeout=5).status == 200
        # the live channel: refused without the token, open with it
        from websockets.exceptions import InvalidStatus
        from websockets.sync.client import connect

        with pytest.raises(InvalidStatus) as err:
            connect(f"ws://127.0.0.1:{port}/ws", open_timeout=10)
        assert err.value.response.status_code == 403
        with connect(f"ws://127.0.0.1:{port}/ws?token={token}", open_timeout=10) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        # a browser without the token gets the refusal, with it the page
        d = browser_factory()
        d.get(url)
        assert "token is required" in d.find_element("tag name", "body").text
        d.get(url + f"?token={token}")
        _wait(lambda: d.find_elements("css selector", "#tiles .tile"), what="the page with the token")
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
