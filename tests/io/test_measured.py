"""``import-measured``: every format, units, offsets, time bases, resampling, and every bad input.

The files are written with the formats' own libraries (npTDMS, asammdf, scipy.io, pyarrow) from a
known signal, so the expected record is computed by hand: SI = (raw * scale + offset) [unit].
"""

import math

import numpy as np
import pytest

from ironbird.errors import InputError, InputErrors
from ironbird.io.measured import fill_gaps, import_measured, load_map, resample_to

FS = 10_000.0  # the bench's rate
T = np.arange(0, 2000) / FS  # 0.2 s
POS_M = 1e-3 * np.sin(2 * np.pi * 5 * T)  # rod position [m]
SPEED = 100.0 * np.cos(2 * np.pi * 3 * T)  # rotor speed [rad/s]
I_Q = 2.0 + 0.5 * np.sin(2 * np.pi * 7 * T)  # q current [A]


def write_map(tmp_path, body, name="map.toml"):
    p = tmp_path / name
    p.write_text(body, encoding="utf-8")
    return p


STD_MAP = """
[time]
channel = "{time}"
unit = "{tunit}"
[resample]
rate_hz = 12000.0
[record]
scenario = "speed_loop"
[signals.rod_position_m]
channel = "{pos}"
unit = "mm"
offset = 0.25
[signals.rotor_speed_rad_s]
channel = "{spd}"
unit = "rpm"
[signals.i_q_a]
channel = "{iq}"
unit = "mA"
scale = 2.0
"""


def raw_channels():
    """The bench's raw values: mm with a +0.25 mm offset removed by the map, rpm, mA / 2."""
    return (1e3 * POS_M - 0.25, SPEED * 60 / (2 * np.pi), 1e3 * I_Q / 2.0)


def check_record(rec, rate=12000.0):
    assert rec.metadata["scenario_name"] == "speed_loop"
    assert rec.units == {"rod_position_m": "m", "rotor_speed_rad_s": "rad/s", "i_q_a": "A"}
    dt = np.diff(rec.time_s)
    assert np.allclose(dt, 1.0 / rate, rtol=1e-9)
    assert rec.time_s[0] == pytest.approx(0.0, abs=1e-12)
    assert rec.time_s[-1] <= T[-1] + 1e-12
    # 10 kHz -> 12 kHz: up-sampling, linear interpolation of smooth signals (error ~ h^2 f'' / 8)
    for name, ref in (("rod_position_m", POS_M), ("rotor_speed_rad_s", SPEED), ("i_q_a", I_Q)):
        exact = np.interp(rec.time_s, T, ref)
        assert np.max(np.abs(rec[name] - exact)) <= 1e-9 * max(1.0, np.max(np.abs(ref))), name


def test_csv_with_semicolons_header_rows_and_comments(tmp_path):
    pos, spd, iq = raw_channels()
    lines = ["# bench log, rig 3", "Zeit;LVDT;Speed;Iq", "ms;mm;rpm;mA", "# a comment between"]
    lines += [";".join(repr(float(x)) for x in row) for row in zip(1e3 * T, pos, spd, iq)]
    f = tmp_path / "log.csv"
    f.write_text("\n".join(lines) + "\n")
    m = write_map(
        tmp_path,
        '[source]\ndelimiter = ";"\nheader_rows = 2\nnames_row = 1\n'
        + STD_MAP.format(time="Zeit", tunit="ms", pos="LVDT", spd="Speed", iq="Iq"),
    )
    check_record(import_measured(f, m))


def test_parquet_columns(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pos, spd, iq = raw_channels()
    f = tmp_path / "log.parquet"
    pq.write_table(pa.table({"t": T, "x": pos, "n": spd, "i": iq}), f)
    m = write_map(tmp_path, STD_MAP.format(time="t", tunit="s", pos="x", spd="n", iq="i"))
    check_record(import_measured(f, m))


def test_mat_structure_with_time_and_timeseries_struct(tmp_path):
    import scipy.io

    pos, spd, iq = raw_channels()
    sig = np.zeros((2,), dtype=[("values", object), ("label", object), ("dimensions", object)])
    sig[0] = (pos, "LVDT", 1)
    sig[1] = (spd, "Speed", 1)
    swt = {"time": T, "signals": sig, "blockName": "model/To Workspace"}
    ts = {"Time": T, "Data": iq, "Name": "Iq"}
    f = tmp_path / "log.mat"
    scipy.io.savemat(f, {"logsout": swt, "iq_ts": ts})
    body = STD_MAP.format(time="x", tunit="s", pos="logsout.LVDT", spd="logsout.signals[1]", iq="iq_ts")
    body = body.replace('channel = "x"\n', "")  # each structure has its own time
    check_record(import_measured(f, write_map(tmp_path, body)))


def test_tdms_waveform_channels_with_offset_mm_units_and_10khz(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    pos, spd, iq = raw_channels()
    props = {"wf_start_offset": 0.0, "wf_increment": 1.0 / FS, "unit_string": "mm"}
    f = tmp_path / "veristand.tdms"
    with TdmsWriter(f) as w:
        w.write_segment(
            [
                ChannelObject("EMA", "LVDT", pos, properties=props),
                ChannelObject("EMA", "Speed", spd, properties=props),
                ChannelObject("EMA", "Iq", iq, properties=props),
            ]
        )
    body = STD_MAP.format(time="x", tunit="s", pos="EMA/LVDT", spd="Speed", iq="EMA/Iq").replace(
        'channel = "x"\n', ""
    )
    check_record(import_measured(f, write_map(tmp_path, body)))


def test_mdf4_channels_with_their_own_masters(tmp_path):
    from asammdf import MDF, Signal

    pos, spd, iq = raw_channels()
    mdf = MDF(version="4.10")
    mdf.append([Signal(pos, T, name="LVDT", unit="mm"), Signal(spd, T, name="Speed", unit="rpm")])
    mdf.append([Signal(iq, T, name="Iq", unit="mA")])
    f = tmp_path / "bench.mf4"
    mdf.save(f, overwrite=True)
    body = STD_MAP.format(time="x", tunit="s", pos="LVDT", spd="Speed", iq="Iq").replace(
        'channel = "x"\n', ""
    )
    check_record(import_measured(f, write_map(tmp_path, body)))


def test_units_deg_knm_and_delay(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    f = tmp_path / "log.parquet"
    beta = 0.1 * np.sin(2 * np.pi * 2 * T)
    hm = 1500.0 * np.cos(2 * np.pi * 2 * T)
    delay = 3e-4
    # the hinge-moment channel is logged 0.3 ms late: its sample at t holds the value of t - delay
    pq.write_table(pa.table({"t": T, "b": np.degrees(beta), "m": np.interp(T - delay, T, hm) / 1e3}), f)
    m = write_map(
        tmp_path,
        '[time]\nchannel = "t"\n[resample]\nrate_hz = 5000.0\n'
        '[signals.surface_angle_rad]\nchannel = "b"\nunit = "deg"\n'
        f'[signals.hinge_moment_nm]\nchannel = "m"\nunit = "kN·m"\ndelay_s = {delay!r}\n',
    )
    rec = import_measured(f, m)
    # 10 kHz -> 5 kHz: low-passed at 2 kHz, far above the 2 Hz content: unchanged within 1e-6
    assert np.allclose(rec["surface_angle_rad"], 0.1 * np.sin(2 * np.pi * 2 * rec.time_s), atol=1e-6 * 0.1)
    inner = rec.time_s > 0.01
    assert np.allclose(
        rec["hinge_moment_nm"][inner], (1500 * np.cos(2 * np.pi * 2 * rec.time_s))[inner], atol=1e-3 * 1500
    )


def test_anti_aliasing_removes_content_above_the_new_nyquist():
    fs, fs_new = 48_000.0, 12_000.0
    t = np.arange(0, 24_000) / fs
    slow = np.sin(2 * np.pi * 50 * t)
    tone = 0.5 * np.sin(2 * np.pi * 11_000 * t)  # would alias to 1 kHz at 12 kHz
    grid = np.arange(0, 6000) / fs_new
    out = resample_to(t, slow + tone, grid)
    inner = slice(200, -200)
    assert np.max(np.abs(out - np.sin(2 * np.pi * 50 * grid))[inner]) < 1e-3
    aliased = resample_to(t, slow + tone, grid, anti_alias=False)
    assert np.max(np.abs(aliased - np.sin(2 * np.pi * 50 * grid))[inner]) > 0.4  # what it prevents


def test_short_gaps_are_filled_long_runs_are_errors():
    t = np.arange(10.0)
    v = t.copy()
    v[[3, 6, 7]] = np.nan
    out, n = fill_gaps("f", "sig", t, v, 2)
    assert n == 3 and np.allclose(out, t)
    with pytest.raises(InputError, match=r"sig: 2 missing \(NaN\) samples in a row from sample 6"):
        fill_gaps("f", "sig", t, v, 1)
    v = t.copy()
    v[0] = np.nan
    with pytest.raises(InputError, match="at the start"):
        fill_gaps("f", "sig", t, v, 5)


# ---- bad input ---------------------------------------------------------------------------------
def csv_file(tmp_path, time=T, n=None):
    pos, spd, iq = raw_channels()
    rows = ["t,x,n,i"] + [",".join(repr(float(x)) for x in row) for row in zip(time, pos, spd, iq)]
    if n is not None:
        rows[n] = rows[n].rsplit(",", 1)[0] + ",nan"
    f = tmp_path / "log.csv"
    f.write_text("\n".join(rows) + "\n")
    return f


def test_bad_maps_name_the_key_and_suggest(tmp_path):
    bad = STD_MAP.format(time="t", tunit="s", pos="x", spd="n", iq="i")
    cases = [
        (
            bad.replace("[signals.i_q_a]", "[signals.i_qq_a]"),
            r"signals.i_qq_a: unknown ironbird signal.*i_q_a",
        ),
        (bad.replace('unit = "mA"', 'unit = "furlongs_per_fish"'), r"signals.i_q_a.unit: unknown unit"),
        (bad.replace('unit = "mA"', 'unit = "mm"'), r"signals.i_q_a.unit: unit of the wrong dimension"),
        (
            bad.replace("scale = 2.0", "scael = 2.0"),
            r"signals.i_q_a.scael: unknown key.*did you mean 'scale'",
        ),
        (bad.replace("[resample]", "[resampel]"), r"resampel: unknown table.*did you mean 'resample'"),
        (bad.replace("rate_hz = 12000.0", "rate_hz = -1.0"), r"resample.rate_hz: out of range"),
    ]
    for k, (body, msg) in enumerate(cases):
        with pytest.raises((InputError, InputErrors), match=msg):
            load_map(write_map(tmp_path, body, f"m{k}.toml"))


def test_bad_data_names_the_channel(tmp_path):
    m = write_map(tmp_path, STD_MAP.format(time="t", tunit="s", pos="x", spd="n", iq="i"))
    with pytest.raises(InputError, match=r"i_q_a \(channel 'i'\): 1 missing \(NaN\) samples in a row"):
        import_measured(csv_file(tmp_path, n=50), m)
    back = T.copy()
    back[100] = back[98]
    with pytest.raises(InputError, match=r"t: time is not strictly increasing at sample 100"):
        import_measured(csv_file(tmp_path, time=back), m)
    m2 = write_map(tmp_path, STD_MAP.format(time="t", tunit="s", pos="xx", spd="n", iq="i"), "m2.toml")
    with pytest.raises(
        InputError, match=r"rod_position_m \(channel 'xx'\): no such channel.*did you mean 'x'"
    ):
        import_measured(csv_file(tmp_path), m2)


def test_mismatched_lengths_name_the_channel(tmp_path):
    import scipy.io

    f = tmp_path / "v.mat"
    scipy.io.savemat(f, {"t": T, "x": np.zeros(T.size - 5), "n": np.zeros(T.size), "i": np.zeros(T.size)})
    m = write_map(tmp_path, STD_MAP.format(time="t", tunit="s", pos="x", spd="n", iq="i"))
    with pytest.raises(InputError, match=r"rod_position_m \(channel 'x'\): channel length differs.*1995"):
        import_measured(f, m)


def test_cli_writes_a_parquet_record(tmp_path, capsys):
    from ironbird.cli import main
    from ironbird.io import read_parquet

    m = write_map(tmp_path, STD_MAP.format(time="t", tunit="s", pos="x", spd="n", iq="i"))
    out = tmp_path / "rec.parquet"
    assert main(["import-measured", str(csv_file(tmp_path)), "--map", str(m), "--out", str(out)]) == 0
    rec = read_parquet(out)
    assert rec.metadata["channels"]["i_q_a"]["unit"] == "mA"
    assert math.isclose(float(np.max(rec["i_q_a"])), 2.5, rel_tol=1e-6)
    assert main(["import-measured", str(tmp_path / "none.csv"), "--map", str(m), "--out", str(out)]) == 2
    assert "no such measured-data file" in capsys.readouterr().err
