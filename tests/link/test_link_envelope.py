"""The worst allowed inputs through the link never put a non-finite value on the wire.

Every EMA input of the ICD (rotor condition and imposed speed included) is driven to the ends of
its allowed range, frame after frame, with the fault inputs on; the server's output datagrams,
decoded by the peer, stay finite (issue "Credible physics", 1).  Frame by frame (``frame_once``),
no executive: nothing depends on the machine's timing.
"""

import socket
import time
from dataclasses import replace

import numpy as np

from ironbird.core import layout as L
from ironbird.link import codec as C
from ironbird.link import icd as I
from ironbird.link.server import LinkServer
from ironbird.rt.rig import load_rig

RIG = """
[rig]
name = "worst"
frame_rate_hz = 500.0
[[actuator]]
name = "a"
level = "full"
[[actuator]]
name = "b"
level = "lean"
[[actuator]]
name = "c"
level = "V7"
"""


def test_every_input_at_the_edges_of_its_range_gives_finite_outputs(tmp_path):
    p = tmp_path / "worst.toml"
    p.write_text(RIG)
    rig = load_rig(p)
    base = I.generate_icd(rig)
    names = list(I.EMA_INPUTS)  # every EMA input, not only the defaults
    inputs = [
        I.IcdSignal(i, f"{a.name}.{s}", a.name, s, I.EMA_INPUTS[s].unit, I.EMA_INPUTS[s].types[0])
        for i, (a, s) in enumerate((a, s) for a in rig.actuators for s in names)
    ]
    icd = replace(base, inputs=inputs)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(5.0)
    srv = LinkServer(icd, rig.build(), ("127.0.0.1", 0), peer.getsockname())
    tx = C.Frame(icd.input_types)
    rx = C.Frame(icd.output_types)
    lo_hi = {n: L.INPUT_RANGES[full] for n, full in zip(names, L.INPUT_NAMES)}
    rng = np.random.default_rng(7)
    try:
        for k in range(300):  # 0.6 s: imposed speed, faults, loads at the edges
            for s in inputs:
                lo, hi = lo_hi[s.signal]
                if s.signal == "rotor_condition":
                    v = 2.0 if k >= 10 else 0.0
                elif s.signal == "imposed_speed":
                    v = hi if (k // 50) % 2 == 0 else lo
                else:
                    v = (lo, hi)[rng.integers(2)]
                tx.values[s.index] = v
            peer.sendto(tx.encode(k, 0, 0), srv.bind)
            end = time.monotonic() + 5.0  # loopback: wait for the datagram, not a count
            while srv.stats()["datagrams"] < k + 1 and time.monotonic() < end:
                srv.rx(k)
            srv.runtime.frame(k * srv.period_s)
            srv.tx()
            got = peer.recv_into(rx.view)
            assert rx.decode(got) == C.OK
            assert np.all(np.isfinite(rx.values[: len(icd.outputs)])), k
        assert srv.stats()["applied"] == 300
        assert np.all(np.isfinite(srv.runtime.batch.X))
    finally:
        srv.close()
        peer.close()
