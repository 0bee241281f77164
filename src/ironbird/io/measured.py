"""Measured data in the formats test benches write, as an ironbird record (``import-measured``).

``ironbird import-measured FILE --map MAP.toml --out record.parquet`` reads a test-bench log and
writes an ironbird record (:class:`ironbird.results.Results`) on the model's time base, with the
catalogue's signal names and SI units, ready for ``ironbird calibrate`` and ``ironbird validate
--measured``.  Formats (by suffix, or ``[source] format``):

* CSV / text (``.csv``, ``.txt``, ``.tsv``, ``.dat``): any one-character delimiter, any number of
  header rows (the channel names are in row ``names_row``), comment lines (``comment``);
* Parquet (``.parquet``): one column per channel;
* MATLAB ``.mat`` (scipy.io): plain vectors or matrices (``name`` or ``name[k]`` for column k),
  Simulink "structure with time" (``time`` + ``signals(k).values/label``: channel
  ``var.label`` or ``var.signals[k]``) and timeseries exported as a struct (``Time``/``Data``
  fields, MATLAB ``struct(ts)``: channel ``var``; each with its own time);
* NI TDMS (``.tdms``, npTDMS; VeriStand and LabVIEW logs): channel ``group/channel``, or the bare
  channel name when it is unique; the time from a time channel or the waveform properties
  ``wf_start_offset`` / ``wf_increment``;
* ASAM MDF4 (``.mf4``, ``.mdf``, asammdf): each channel with its own master time.

The map file (TOML, :func:`load_map`) says which channel is which ironbird signal::

    [source]                       # all optional
    format = "csv"                 # csv|parquet|mat|tdms|mdf (default: from the suffix)
    delimiter = ";"                # CSV: default ","
    header_rows = 2                # CSV: rows before the data (default 1)
    names_row = 1                  # CSV: the row (1-based) holding the channel names (default 1)
    comment = "#"                  # CSV: lines starting with this are skipped (default "#")

    [time]
    channel = "Time"               # the time channel (required for CSV, Parquet, plain .mat)
    unit = "ms"                    # its unit (default s)
    offset_s = 0.0                 # added to every time stamp (the rig's t0 -> scenario time)

    [resample]
    rate_hz = 12000.0              # the model's step rate (default: controller.step_rate_hz)
    anti_alias = true              # low-pass before down-sampling (default true)
    max_gap_samples = 0            # longest run of missing (NaN) samples filled by interpolation

    [record]
    scenario = "current_loop"      # the scenario the record is a run of (metadata scenario_name)

    [signals.rod_position_m]       # an ironbird signal (core/catalog.py)
    channel = "LVDT1"              # its channel in the file
    unit = "mm"                    # the channel's unit (pint): converted to the signal's SI unit
    scale = 1.0                    # raw * scale + offset, in the channel's unit, before conversion
    offset = 0.0
    delay_s = 0.0                  # this channel's time stamps are late by delay_s (subtracted)

The conversion is ``SI = to_SI((raw * scale + offset) [unit])`` with pint (``mm``, ``deg``,
``rpm``, ``kN*m`` or ``kN·m``, ``mA``, ``degC`` ...).  Resampling: every channel is brought onto
one uniform grid at ``rate_hz`` over the time span all channels cover; a channel sampled faster
than that is first low-passed (zero-phase Butterworth, order 8, at 0.4 x the new rate: an
anti-aliasing filter without delay) on its own uniform grid, then interpolated linearly.
Nothing is guessed: an unknown key, signal, channel or unit, a unit of the wrong dimension, a
time vector that is not strictly increasing, a channel whose length differs from its time, a run
of missing samples longer than ``max_gap_samples`` and channels that do not overlap in time are
errors naming the channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ironbird.config.fields import Errors, Field, read_table
from ironbird.config.toml import read_toml
from ironbird.core import catalog
from ironbird.errors import InputError, close_match
from ironbird.results import Results

FORMATS = ("csv", "parquet", "mat", "tdms", "mdf")
SUFFIX_FORMAT = {
    ".csv": "csv",
    ".txt": "csv",
    ".tsv": "csv",
    ".dat": "csv",
    ".parquet": "parquet",
    ".mat": "mat",
    ".tdms": "tdms",
    ".mf4": "mdf",
    ".mdf": "mdf",
}
#: every signal a record may hold: the model's outputs and inputs (name -> SI unit)
SIGNALS = {s.name: s.unit for s in catalog.OUTPUTS + catalog.INPUTS}

SOURCE_FIELDS = {
    f.key: f
    for f in (
        Field("source.format", "choice", choices=FORMATS, default=None, meaning="file format"),
        Field("source.delimiter", "str", default=",", meaning="CSV delimiter (one character)"),
        Field("source.header_rows", "int", min=0, max=1000, default=1, meaning="rows before the data"),
        Field("source.names_row", "int", min=0, max=1000, default=1, meaning="row of the channel names"),
        Field("source.comment", "str", default="#", meaning="prefix of comment lines"),
    )
}
TIME_FIELDS = {
    f.key: f
    for f in (
        Field("time.channel", "str", default=None, meaning="time channel"),
        Field("time.unit", "str", default="s", meaning="unit of the time channel"),
        Field("time.offset_s", "float", unit="s", default=0.0, meaning="added to every time stamp"),
    )
}
RESAMPLE_FIELDS = {
    f.key: f
    for f in (
        Field("resample.rate_hz", "float", unit="Hz", min=1.0, max=1e7, default=None, meaning="new rate"),
        Field("resample.anti_alias", "bool", default=True, meaning="low-pass before down-sampling"),
        Field("resample.max_gap_samples", "int", min=0, max=1_000_000, default=0, meaning="NaN fill"),
    )
}
RECORD_FIELDS = {
    f.key: f for f in (Field("record.scenario", "str", default=None, meaning="scenario of the record"),)
}
SIGNAL_FIELDS = {
    f.key: f
    for f in (
        Field("channel", "str", meaning="channel name in the file"),
        Field("unit", "str", meaning="unit of the channel (pint)"),
        Field("scale", "float", default=1.0, meaning="raw * scale + offset"),
        Field("offset", "float", default=0.0, meaning="raw * scale + offset"),
        Field("delay_s", "float", unit="s", min=-10.0, max=10.0, default=0.0, meaning="channel delay"),
    )
}
TABLES = ("source", "time", "resample", "record", "signals")


@dataclass(frozen=True)
class SignalMap:
    name: str
    channel: str
    unit: str
    scale: float
    offset: float
    delay_s: float


@dataclass(frozen=True)
class ChannelMap:
    source: str
    format: str | None
    delimiter: str
    header_rows: int
    names_row: int
    comment: str
    time_channel: str | None
    time_unit: str
    time_offset_s: float
    rate_hz: float | None
    anti_alias: bool
    max_gap_samples: int
    scenario: str | None
    signals: tuple[SignalMap, ...]


# ---- units ---------------------------------------------------------------------------------------
_UREG = None


def _ureg():
    global _UREG
    if _UREG is None:
        import pint

        _UREG = pint.UnitRegistry()
    return _UREG


def _unit_text(unit: str) -> str:
    return unit.replace("·", "*").replace("⋅", "*").replace("µ", "u").replace("μ", "u").strip()


def converter(unit: str, si_unit: str, source: str, key: str):
    """``f(values) -> values in si_unit`` for values in ``unit`` (pint); an InputError naming
    ``key`` for an unknown unit or one of another dimension."""
    import pint

    ureg = _ureg()
    try:
        u = ureg.Unit(_unit_text(unit))
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, ValueError, TypeError) as exc:
        raise InputError(source, key, f"unknown unit ({exc})", value=unit, allowed="a pint unit") from None
    target = ureg.Unit(_unit_text(si_unit))
    try:
        factor_check = ureg.Quantity(1.0, u).to(target)
    except pint.errors.DimensionalityError:
        raise InputError(
            source,
            key,
            f"unit of the wrong dimension for a signal in {si_unit}",
            value=unit,
            allowed=f"a unit convertible to {si_unit} ({ureg.Quantity(1.0, target).dimensionality})",
        ) from None
    del factor_check

    def convert(values):
        return np.asarray(ureg.Quantity(np.asarray(values, dtype=np.float64), u).to(target).magnitude)

    return convert


# ---- the map file --------------------------------------------------------------------------------
def load_map(path) -> ChannelMap:
    """The channel map of a TOML file; every problem of the file in one InputError(s)."""
    source = str(path)
    doc = read_toml(path, "channel map")
    return parse_map(doc, source)


def parse_map(doc: dict, source: str) -> ChannelMap:
    errors = Errors(source)
    errors.unknown_keys("", doc, TABLES, what="table")
    tabs = {}
    for name, fields in (
        ("source", SOURCE_FIELDS),
        ("time", TIME_FIELDS),
        ("resample", RESAMPLE_FIELDS),
        ("record", RECORD_FIELDS),
    ):
        raw = doc.get(name, {})
        if not isinstance(raw, dict):
            errors.err(name, "must be a table")
            raw = {}
        tabs[name] = read_table(errors, name, raw, fields)
    src = tabs["source"]
    if len(src.get("delimiter", ",")) != 1:
        errors.err("source.delimiter", "must be one character", value=src.get("delimiter"))
    if src.get("names_row", 1) > src.get("header_rows", 1):
        errors.err(
            "source.names_row",
            "names row after the header rows",
            value=src.get("names_row"),
            allowed=f"0 (no names) ... header_rows = {src.get('header_rows')}",
        )
    sigs = []
    raw_sigs = doc.get("signals")
    if not isinstance(raw_sigs, dict) or not raw_sigs:
        errors.err("signals", "no [signals.NAME] table", allowed="one table per ironbird signal")
        raw_sigs = {}
    for name, tab in raw_sigs.items():
        key = f"signals.{name}"
        if name not in SIGNALS:
            errors.err(
                key,
                "unknown ironbird signal",
                allowed="a signal of core/catalog.py (ironbird icd --list)",
                suggestion=close_match(str(name), SIGNALS),
            )
            continue
        if not isinstance(tab, dict):
            errors.err(key, "must be a table", allowed="channel, unit, scale, offset, delay_s")
            continue
        vals = read_table(errors, key, tab, SIGNAL_FIELDS)
        if "channel" not in vals or "unit" not in vals:
            continue
        try:
            converter(vals["unit"], SIGNALS[name], source, f"{key}.unit")
        except InputError as exc:
            errors.extend([exc])
            continue
        if vals["scale"] == 0.0:
            errors.err(f"{key}.scale", "must not be zero", value=0.0)
            continue
        sigs.append(
            SignalMap(name, vals["channel"], vals["unit"], vals["scale"], vals["offset"], vals["delay_s"])
        )
    tu = tabs["time"].get("unit", "s")
    try:
        converter(tu, "s", source, "time.unit")
    except InputError as exc:
        errors.extend([exc])
    errors.raise_if_any()
    return ChannelMap(
        source=source,
        format=src.get("format"),
        delimiter=src.get("delimiter", ","),
        header_rows=src.get("header_rows", 1),
        names_row=src.get("names_row", 1),
        comment=src.get("comment", "#"),
        time_channel=tabs["time"].get("channel"),
        time_unit=tu,
        time_offset_s=tabs["time"].get("offset_s", 0.0),
        rate_hz=tabs["resample"].get("rate_hz"),
        anti_alias=tabs["resample"].get("anti_alias", True),
        max_gap_samples=tabs["resample"].get("max_gap_samples", 0),
        scenario=tabs["record"].get("scenario"),
        signals=tuple(sigs),
    )


# ---- readers: {channel: (time or None, values, unit or None)} ---------------------------------
class _Channels:
    """The channels of one file: ``get(name) -> (time_s or None, values)``; ``names`` for the
    close-match suggestion."""

    def __init__(self, path: str, names, getter):
        self.path = path
        self.names = list(names)
        self._get = getter

    def get(self, name: str, key: str):
        if name not in self.names:
            raise InputError(
                self.path,
                key,
                "no such channel in the file",
                value=name,
                allowed=", ".join(self.names[:30]) + (" ..." if len(self.names) > 30 else ""),
                suggestion=close_match(name, self.names),
            )
        return self._get(name)


def _read_csv(path: str, m: ChannelMap) -> _Channels:
    try:
        with open(path, encoding="utf-8-sig", errors="strict") as fh:
            lines = fh.read().splitlines()
    except UnicodeDecodeError as exc:
        raise InputError(path, "(file)", f"not UTF-8 text: {exc}") from None
    rows = [ln for ln in lines if ln.strip() and not (m.comment and ln.lstrip().startswith(m.comment))]
    if len(rows) <= m.header_rows:
        raise InputError(
            path, "(data)", "no data rows after the header", allowed=f"{m.header_rows} header rows"
        )
    head = rows[: m.header_rows]
    body = rows[m.header_rows :]
    ncol = len(body[0].split(m.delimiter))
    if m.names_row:
        names = [h.strip().strip('"') for h in head[m.names_row - 1].split(m.delimiter)]
    else:
        names = [f"column{k + 1}" for k in range(ncol)]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(path, dup, "channel name appears twice in the header")
    data = np.full((len(body), len(names)), np.nan)
    for r, line in enumerate(body):
        cells = line.split(m.delimiter)
        if len(cells) != len(names):
            raise InputError(
                path,
                f"line {r + 1} of the data",
                "wrong number of columns",
                value=len(cells),
                allowed=f"{len(names)} (as the header)",
            )
        for c, cell in enumerate(cells):
            s = cell.strip().strip('"')
            if s == "" or s.lower() in ("nan", "na", "null"):
                continue  # a missing sample
            try:
                data[r, c] = float(s)
            except ValueError:
                raise InputError(
                    path, names[c], f"not a number in data line {r + 1}", value=s, allowed="a decimal number"
                ) from None
    cols = {n: data[:, k] for k, n in enumerate(names)}
    return _Channels(path, names, lambda n: (None, cols[n]))


def _read_parquet(path: str) -> _Channels:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise InputError(path, "(file)", f"cannot read as Parquet: {exc}") from None
    names = table.column_names

    def get(n):
        col = table.column(n)
        try:
            return None, np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(path, n, f"column is not numeric ({exc})") from None

    return _Channels(path, names, get)


def _mat_fields(obj) -> dict:
    """Fields of a scipy.io struct (``mat_struct`` with squeeze_me/struct_as_record=False)."""
    return {k: getattr(obj, k) for k in getattr(obj, "_fieldnames", ())}


def _read_mat(path: str) -> _Channels:
    import scipy.io

    try:
        doc = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except NotImplementedError:
        raise InputError(
            path, "(file)", "MATLAB v7.3 (HDF5) files are not read", allowed="save with -v7 (or -v6/-v4)"
        ) from None
    except (ValueError, OSError, TypeError) as exc:
        raise InputError(path, "(file)", f"cannot read as MATLAB .mat: {exc}") from None
    chans: dict = {}
    for var, obj in doc.items():
        if var.startswith("__"):
            continue
        if isinstance(obj, scipy.io.matlab.MatlabOpaque) or type(obj).__name__ == "MatlabOpaque":
            chans[var] = ("opaque", None)
            continue
        f = _mat_fields(obj)
        if {"time", "signals"} <= set(f):  # Simulink structure with time
            t = np.atleast_1d(np.asarray(f["time"], dtype=np.float64))
            sigs = np.atleast_1d(f["signals"])
            for k, s in enumerate(sigs):
                sf = _mat_fields(s)
                vals = np.asarray(sf.get("values"), dtype=np.float64)
                vals = vals.reshape(vals.shape[0], -1) if vals.ndim > 1 else vals[:, None]
                label = str(sf.get("label") or "").strip()
                for c in range(vals.shape[1]):
                    suffix = f"[{c}]" if vals.shape[1] > 1 else ""
                    chans[f"{var}.signals[{k}]{suffix}"] = (t, vals[:, c])
                    if label:
                        chans[f"{var}.{label}{suffix}"] = (t, vals[:, c])
        elif {"Time", "Data"} <= set(f):  # a timeseries saved as struct(ts)
            t = np.atleast_1d(np.asarray(f["Time"], dtype=np.float64))
            vals = np.asarray(f["Data"], dtype=np.float64)
            vals = vals.reshape(vals.shape[0], -1) if vals.ndim > 1 else vals[:, None]
            for c in range(vals.shape[1]):
                chans[var + (f"[{c}]" if vals.shape[1] > 1 else "")] = (t, vals[:, c])
        elif isinstance(obj, np.ndarray) and obj.dtype.kind in "fiu" and obj.ndim in (1, 2):
            a = obj.astype(np.float64)
            if a.ndim == 1:
                chans[var] = (None, a)
            else:
                if a.shape[0] < a.shape[1]:
                    a = a.T
                for c in range(a.shape[1]):
                    chans[f"{var}[{c}]"] = (None, a[:, c])
                if a.shape[1] == 1:
                    chans[var] = (None, a[:, 0])

    def get(n):
        t, v = chans[n]
        if isinstance(t, str):
            raise InputError(
                path,
                n,
                "a MATLAB object (e.g. a timeseries object) scipy cannot read",
                allowed="save it as a struct: s = struct(ts); save(file, 's', '-v7'), or as vectors",
            )
        return t, v

    return _Channels(path, chans, get)


def _read_tdms(path: str, m: ChannelMap) -> _Channels:
    from nptdms import TdmsFile

    try:
        f = TdmsFile.read(path)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(path, "(file)", f"cannot read as TDMS: {exc}") from None
    chans = {}
    bare: dict = {}
    for g in f.groups():
        for ch in g.channels():
            full = f"{g.name}/{ch.name}"
            chans[full] = ch
            bare.setdefault(ch.name, []).append(full)
    names = list(chans) + [b for b, fulls in bare.items() if len(fulls) == 1 and b not in chans]

    def get(n):
        ch = chans[n] if n in chans else chans[bare[n][0]]
        vals = np.asarray(ch[:], dtype=np.float64)
        props = ch.properties
        if m.time_channel is None and "wf_increment" in props:
            dt = float(props["wf_increment"])
            t0 = float(props.get("wf_start_offset", 0.0))
            return t0 + dt * np.arange(vals.size), vals
        return None, vals

    return _Channels(path, names, get)


def _read_mdf(path: str, m: ChannelMap) -> _Channels:
    from asammdf import MDF

    try:
        mdf = MDF(path)
    except Exception as exc:  # asammdf raises many kinds for a file that is not MDF
        raise InputError(path, "(file)", f"cannot read as ASAM MDF: {exc}") from None
    names = [n for n in mdf.channels_db if n and not n.startswith("$")]

    def get(n):
        occ = mdf.channels_db[n]
        if len(occ) > 1:
            # the master (time) channel of each group has the same name: take the data channel
            occ = [o for o in occ if mdf.groups[o[0]].channel_group.cycles_nr] or occ
        group, index = occ[0]
        sig = mdf.get(n, group=group, index=index, raw=False)
        vals = np.asarray(sig.samples, dtype=np.float64)
        t = np.asarray(sig.timestamps, dtype=np.float64)
        return (None if m.time_channel is not None else t), vals

    return _Channels(path, names, get)


def open_channels(path, m: ChannelMap) -> _Channels:
    p = Path(path)
    if not p.exists():
        raise InputError(str(path), "(file)", "no such measured-data file")
    if p.is_dir():
        raise InputError(str(path), "(file)", "is a directory, not a measured-data file")
    fmt = m.format or SUFFIX_FORMAT.get(p.suffix.lower())
    if fmt is None:
        raise InputError(
            str(path),
            "(file)",
            "unknown measured-data format",
            value=p.suffix or "(no suffix)",
            allowed=", ".join(SUFFIX_FORMAT) + ", or [source] format in the map",
        )
    if fmt == "csv":
        return _read_csv(str(p), m)
    if fmt == "parquet":
        return _read_parquet(str(p))
    if fmt == "mat":
        return _read_mat(str(p))
    if fmt == "tdms":
        return _read_tdms(str(p), m)
    return _read_mdf(str(p), m)


# ---- checks and resampling -----------------------------------------------------------------------
def _check_time(path: str, key: str, t: np.ndarray) -> None:
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputError(
            path, key, f"time is missing or not finite at sample {k}", allowed="finite time stamps"
        )
    d = np.diff(t)
    if d.size and not np.all(d > 0.0):
        k = int(np.flatnonzero(d <= 0.0)[0])
        raise InputError(
            path,
            key,
            f"time is not strictly increasing at sample {k + 1} ({t[k]!r} s then {t[k + 1]!r} s)",
            allowed="strictly increasing time stamps",
        )


def fill_gaps(path: str, key: str, t: np.ndarray, v: np.ndarray, max_gap: int) -> tuple[np.ndarray, int]:
    """``v`` with its runs of NaN up to ``max_gap`` samples filled by linear interpolation in
    time, and the number filled; a longer run, or one at either end, is an error naming ``key``."""
    bad = ~np.isfinite(v)
    if not bad.any():
        return v, 0
    edges = np.diff(np.concatenate(([0], bad.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    longest = int(np.max(stops - starts))
    k = int(starts[np.argmax(stops - starts)])
    if longest > max_gap or starts[0] == 0 or stops[-1] == v.size:
        where = "at the start" if starts[0] == 0 else "at the end" if stops[-1] == v.size else ""
        raise InputError(
            path,
            key,
            f"{longest} missing (NaN) samples in a row from sample {k} (t = {t[k]!r} s) {where}".rstrip(),
            value=int(bad.sum()),
            allowed=f"runs of at most [resample] max_gap_samples = {max_gap} inside the record",
        )
    out = v.copy()
    out[bad] = np.interp(t[bad], t[~bad], v[~bad])
    return out, int(bad.sum())


def resample_to(t: np.ndarray, v: np.ndarray, grid: np.ndarray, anti_alias: bool = True) -> np.ndarray:
    """``v(t)`` on the uniform ``grid``: when ``t`` is denser than the grid, low-passed first
    (zero-phase 8th-order Butterworth at 0.4 x the grid rate, on a uniform copy of the source at
    its own mean rate), then linear interpolation."""
    from scipy import signal

    fs_new = 1.0 / (grid[1] - grid[0]) if grid.size > 1 else math.inf
    fs_src = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 else 0.0
    if anti_alias and fs_src > 1.05 * fs_new:
        tu = np.linspace(t[0], t[-1], t.size)
        vu = np.interp(tu, t, v)
        sos = signal.butter(8, 0.4 * fs_new, fs=fs_src, output="sos")
        pad = min(3 * 30, vu.size - 1)
        vu = signal.sosfiltfilt(sos, vu, padlen=pad) if vu.size > 30 else vu
        t, v = tu, vu
    return np.interp(grid, t, v)


def import_measured(path, channel_map, rate_hz: float | None = None, progress=None) -> Results:
    """The record of a measured-data file under a channel map (a :class:`ChannelMap` or a map
    file); see the module docstring."""
    m = channel_map if isinstance(channel_map, ChannelMap) else load_map(channel_map)
    path = str(path)
    chans = open_channels(path, m)
    rate = rate_hz or m.rate_hz
    if rate is None:
        from ironbird.params import load_params

        rate = float(load_params()["controller.step_rate_hz"])
    t_conv = converter(m.time_unit, "s", m.source, "time.unit")
    shared_t = None
    if m.time_channel is not None:
        _t, raw_t = chans.get(m.time_channel, "time.channel")
        shared_t = t_conv(raw_t) + m.time_offset_s
        _check_time(path, m.time_channel, shared_t)
    series = {}
    filled = {}
    for s in m.signals:
        key = f"{s.name} (channel {s.channel!r})"
        own_t, raw = chans.get(s.channel, key)
        if own_t is not None:
            t = t_conv(own_t) + m.time_offset_s  # a channel's own time, in [time] unit (default s)
        elif shared_t is not None:
            t = shared_t
        else:
            raise InputError(
                m.source,
                "time.channel",
                f"channel {s.channel!r} has no time of its own and the map names no time channel",
                allowed="[time] channel = NAME",
            )
        if raw.size != t.size:
            raise InputError(
                path,
                key,
                "channel length differs from its time base",
                value=f"{raw.size} samples",
                allowed=f"{t.size} samples (as the time)",
            )
        if raw.size < 2:
            raise InputError(path, key, "fewer than two samples", value=raw.size)
        t = t - s.delay_s
        _check_time(path, key, t)
        raw, n = fill_gaps(path, key, t, np.asarray(raw, dtype=np.float64), m.max_gap_samples)
        filled[s.name] = n
        conv = converter(s.unit, SIGNALS[s.name], m.source, f"signals.{s.name}.unit")
        series[s.name] = (t, conv(raw * s.scale + s.offset))
    t0 = max(t[0] for t, _ in series.values())
    t1 = min(t[-1] for t, _ in series.values())
    if not t1 > t0:
        spans = ", ".join(f"{n}: [{t[0]:.6g}, {t[-1]:.6g}] s" for n, (t, _) in series.items())
        raise InputError(path, "(time)", f"the channels do not overlap in time ({spans})")
    n = int(math.floor((t1 - t0) * rate * (1 + 1e-12))) + 1
    grid = t0 + np.arange(n) / rate
    grid = grid[grid <= t1]
    out = {name: resample_to(t, v, grid, m.anti_alias) for name, (t, v) in series.items()}
    src_rates = {name: float((t.size - 1) / (t[-1] - t[0])) for name, (t, _) in series.items()}
    meta = {
        "source": path,
        "channel_map": m.source,
        "synthetic": False,
        "imported_by": "ironbird import-measured",
        "channels": {
            s.name: {
                "channel": s.channel,
                "unit": s.unit,
                "scale": s.scale,
                "offset": s.offset,
                "delay_s": s.delay_s,
            }
            for s in m.signals
        },
        "source_rate_hz": src_rates,
        "rate_hz": rate,
        "filled_samples": filled,
        "anti_alias": m.anti_alias,
    }
    if m.scenario:
        meta["scenario_name"] = m.scenario
    if progress is not None:
        print(
            f"[import-measured] {path}: {len(out)} signals, {grid.size} samples at {rate:g} Hz "
            f"from t = {grid[0]:.6g} s to {grid[-1]:.6g} s",
            file=progress,
            flush=True,
        )
    return Results(grid, out, {k: SIGNALS[k] for k in out}, meta)
