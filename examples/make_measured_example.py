"""Generate the SYNTHETIC "measured" full-stroke record shipped in examples/data/.

There is no test-bench record of the reference actuator, so this stands in for one: the
high-fidelity model (ironbird.hifi) runs the full_stroke scenario, the surface deflection and rod
position are kept at the 500 Hz rig exchange rate, and white measurement noise is added (0.2 mrad
on the deflection, 5 um on the rod), seeded.  The file is labelled synthetic in its header and
metadata.  Compare it with the real-time model:

    ironbird validate --measured examples/data/full_stroke_synthetic.csv --scenario full_stroke
"""

import sys
from pathlib import Path

import numpy as np

from ironbird.hifi import simulate_hifi
from ironbird.io import write_csv
from ironbird.params import load_params
from ironbird.results import Results

# the shipped record, or the folder given as first argument (the tests write to a temporary one)
OUT = (
    Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "data"
) / "full_stroke_synthetic.csv"

ps = load_params(None, ["hifi.rtol=1e-5"])  # a little looser: the example runs in tests
res = simulate_hifi("full_stroke", ps)
every = 24  # 12 kHz -> 500 Hz
rng = np.random.default_rng(20240601)
t = res.time_s[::every]
beta = res["surface_angle_rad"][::every] + rng.normal(0.0, 2e-4, t.size)
x_r = res["rod_position_m"][::every] + rng.normal(0.0, 5e-6, t.size)
meas = Results(
    t,
    {"surface_angle_rad": beta, "rod_position_m": x_r},
    {"surface_angle_rad": "rad", "rod_position_m": "m"},
    {
        "synthetic": True,
        "scenario_name": "full_stroke",
        "description": "SYNTHETIC measured record: ironbird.hifi full_stroke run, 500 Hz, "
        "white noise 0.2 mrad / 5 um; not test-bench data",
        "generator": "examples/make_measured_example.py",
    },
)
write_csv(meas, OUT)
print(f"wrote {OUT} ({t.size} samples, synthetic)")
