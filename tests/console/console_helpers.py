"""Helpers of the console tests (imported by module name: pytest puts this folder on the path)."""

import json
import time
import urllib.request

from ironbird.rt import parse_rig


def get_json(url, timeout=5.0):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return json.loads(r.read())


def wait(cond, timeout_s=60.0, every_s=0.2, what="condition"):
    t_end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < t_end:
        try:
            last = cond()
            if last:
                return last
        except Exception as exc:
            last = exc
        time.sleep(every_s)
    raise AssertionError(f"timed out waiting for {what} (last: {last!r})")


def small_rig():
    doc = {
        "rig": {"name": "console3"},
        "actuator": [
            {"name": f"ema_{i}", "level": lvl, "rod_position_m": 0.001 * i, "command_amplitude_m": 0.003}
            for i, lvl in enumerate(["full", "lean", "reference"])
        ],
        "servo": [{"name": f"servo_{j}"} for j in range(2)],
    }
    return parse_rig(doc, "<test>")
