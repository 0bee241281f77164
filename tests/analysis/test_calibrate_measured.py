"""A bench log in TDMS and in MDF4, made with npTDMS and asammdf from a hifi record, imported and
calibrated: the rotor inertia J_e is recovered from a start 30 % off.

The "bench" is the high-fidelity speed_loop (dead time and the PRBS sensor noise on) logged at
10 kHz (the model runs at 12 kHz) in bench units: rotor speed in rpm, q current in mA with a
+40 mA sensor offset, rod position in mm; TDMS as waveform channels (wf_increment), MDF4 with
its master channel.  The map converts the units and the calibration fits the offset as a
nuisance parameter.  Tolerance: 5 % on J_e (the issue's goal); the offset: see the test.
"""

import numpy as np
import pytest

from ironbird.analysis.calibration import calibrate
from ironbird.io.measured import import_measured
from ironbird.params import load_params
from ironbird.results import Results

TRUE = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891"])
OFFSET_A = 0.04
MAP = """
[time]
{time}
[resample]
rate_hz = 12000.0
[record]
scenario = "speed_loop"
[signals.rotor_speed_rad_s]
channel = "{p}n_motor"
unit = "rpm"
[signals.i_q_a]
channel = "{p}Iq"
unit = "mA"
[signals.motor_torque_nm]
channel = "{p}T_motor"
unit = "N*m"
[signals.rod_position_m]
channel = "{p}x_rod"
unit = "mm"
"""


@pytest.fixture(scope="module")
def bench():
    from ironbird.hifi import simulate_hifi

    hifi = simulate_hifi("speed_loop", TRUE)
    t = np.arange(0.0, hifi.time_s[-1], 1e-4)  # 10 kHz
    raw = {
        "n_motor": np.interp(t, hifi.time_s, hifi["rotor_speed_rad_s"]) * 60 / (2 * np.pi),
        "Iq": 1e3 * (np.interp(t, hifi.time_s, hifi["i_q_a"]) + OFFSET_A),
        "T_motor": np.interp(t, hifi.time_s, hifi["motor_torque_nm"]),
        "x_rod": 1e3 * np.interp(t, hifi.time_s, hifi["rod_position_m"]),
    }
    return hifi, t, raw


def write_tdms(path, t, raw):
    from nptdms import ChannelObject, TdmsWriter

    props = {"wf_start_offset": 0.0, "wf_increment": 1e-4}
    with TdmsWriter(path) as w:
        w.write_segment([ChannelObject("EMA1", k, v, properties=props) for k, v in raw.items()])


def write_mdf(path, t, raw):
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.append([Signal(v, t, name=k) for k, v in raw.items()])
    mdf.save(path, overwrite=True)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["tdms", "mf4"])
def test_bench_log_is_imported_and_calibrated(bench, kind, tmp_path):
    hifi, t, raw = bench
    f = tmp_path / f"bench.{kind}"
    (write_tdms if kind == "tdms" else write_mdf)(f, t, raw)
    m = tmp_path / "map.toml"
    m.write_text(MAP.format(time="", p="EMA1/" if kind == "tdms" else ""), encoding="utf-8")
    rec = import_measured(f, m)
    # units: back in SI, the offset still in (the calibration fits it)
    grid = rec.time_s
    assert np.allclose(grid[1] - grid[0], 1 / 12000.0)
    x = np.interp(grid, hifi.time_s, hifi["rod_position_m"])
    assert np.max(np.abs(rec["rod_position_m"] - x)) < 1e-3 * np.ptp(x)
    iq = np.interp(grid, hifi.time_s, hifi["i_q_a"])
    assert np.median(rec["i_q_a"] - iq) == pytest.approx(OFFSET_A, rel=0.05)

    start = TRUE.with_overrides([f"motor.ema_inertia_kg_m2={1.3 * TRUE['motor.ema_inertia_kg_m2']!r}"])

    def fit(record):
        rep = calibrate(
            [("speed_loop", record)],
            stages="mechanical",
            params=start,
            parameters=["motor.ema_inertia_kg_m2"],
            offsets=["i_q_a"],
            n_noise=20,
        )
        return {p["name"]: p for p in rep["stages"][0]["parameters"]}

    rows = fit(rec)
    j = rows["motor.ema_inertia_kg_m2"]
    assert j["verdict"] == "identifiable"
    assert j["value"] == pytest.approx(TRUE["motor.ema_inertia_kg_m2"], rel=0.05)
    # the fitted offset also takes up the hifi/real-time mismatch of i_q (measured: 24 mA for the
    # 40 mA put in); the same record without the bench offset tells that part apart: the two
    # offsets differ by the bench's 40 mA and J_e does not move
    sig = {n: rec[n] - (OFFSET_A if n == "i_q_a" else 0.0) for n in rec.names}
    clean = fit(Results(rec.time_s, sig, rec.units, rec.metadata))
    assert rows["offset:i_q_a"]["value"] - clean["offset:i_q_a"]["value"] == pytest.approx(OFFSET_A, rel=0.02)
    assert j["value"] == pytest.approx(clean["motor.ema_inertia_kg_m2"]["value"], rel=5e-3)
