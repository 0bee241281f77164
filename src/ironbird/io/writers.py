"""Writers (and readers) for :class:`ironbird.results.Results`: Parquet, CSV and MATLAB ``.mat``.

* Parquet: ``time_s`` then one float64 column per signal; each field's metadata carries ``unit``;
  the schema metadata carries ``ironbird.units`` (JSON name -> unit, including ``time_s``),
  ``ironbird.metadata`` (JSON of ``Results.metadata``) and ``PANDAS_ATTRS`` so that
  ``pandas.read_parquet`` fills ``df.attrs["units"]`` and ``df.attrs["metadata"]``.
* CSV: ``# ironbird ...`` comment lines (metadata as JSON on one line), a ``name [unit]`` header and
  values written with ``%.17g`` (exact float64 round trip).
* MAT: one column vector per signal (names made MATLAB-valid), ``time_s``, a struct ``units``, a
  struct ``signal_names`` (MATLAB name -> original name) and a ``metadata_json`` string.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ironbird._version import __version__
from ironbird.results import TIME_NAME, TIME_UNIT, Results, jsonable

SUFFIXES = (".parquet", ".csv", ".mat")

_KEY_UNITS = b"ironbird.units"
_KEY_META = b"ironbird.metadata"
_KEY_VERSION = b"ironbird.version"
_KEY_PANDAS_ATTRS = b"PANDAS_ATTRS"


def _dumps(obj) -> str:
    return json.dumps(jsonable(obj, finite=False), separators=(",", ":"))


def _all_units(results: Results) -> dict[str, str]:
    return {TIME_NAME: TIME_UNIT, **results.units}


def _prepare(path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_results(results: Results, path) -> Path:
    """Write ``results`` to ``path``; the format follows the suffix (.parquet, .csv or .mat)."""
    suffix = Path(path).suffix.lower()
    writer = {".parquet": write_parquet, ".csv": write_csv, ".mat": write_mat}.get(suffix)
    if writer is None:
        raise ValueError(
            f"cannot write results to {str(path)!r}: unsupported suffix "
            f"{suffix or '(none)'!r}; allowed: {', '.join(SUFFIXES)}"
        )
    return writer(results, path)


# --- Parquet --------------------------------------------------------------------------------------
def write_parquet(results: Results, path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = _prepare(path)
    units = _all_units(results)
    columns = {TIME_NAME: results.time_s, **{n: results[n] for n in results.names}}
    fields = [
        pa.field(n, pa.float64(), nullable=False, metadata={b"unit": units[n].encode()}) for n in columns
    ]
    schema = pa.schema(
        fields,
        metadata={
            _KEY_UNITS: _dumps(units).encode(),
            _KEY_META: _dumps(results.metadata).encode(),
            _KEY_VERSION: __version__.encode(),
            _KEY_PANDAS_ATTRS: _dumps({"units": units, "metadata": results.metadata}).encode(),
        },
    )
    table = pa.Table.from_arrays([pa.array(v, type=pa.float64()) for v in columns.values()], schema=schema)
    pq.write_table(table, path)
    return path


def read_parquet(path) -> Results:
    """Read a Parquet file written by :func:`write_parquet` back into :class:`Results`."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    schema = table.schema
    meta = schema.metadata or {}
    if TIME_NAME not in schema.names:
        raise ValueError(f"{str(path)!r}: no {TIME_NAME!r} column; not an ironbird results file")
    if _KEY_UNITS in meta:
        units = json.loads(meta[_KEY_UNITS])
    else:  # fall back to per-field metadata
        units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    metadata = json.loads(meta[_KEY_META]) if _KEY_META in meta else {}
    data = {n: table.column(n).to_numpy().astype(np.float64, copy=False) for n in schema.names}
    time = data.pop(TIME_NAME)
    units.pop(TIME_NAME, None)
    try:
        return Results(time, data, units, metadata)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r}: {exc}") from None


# --- CSV ------------------------------------------------------------------------------------------
def write_csv(results: Results, path) -> Path:
    path = _prepare(path)
    units = _all_units(results)
    names = [TIME_NAME, *results.names]
    data = (
        np.column_stack([results.time_s, *(results[n] for n in results.names)])
        if len(results)
        else np.empty((0, len(names)))
    )
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(f"# ironbird {__version__} results: {len(results)} samples, {len(results.names)} signals\n")
        fh.write(f"# ironbird metadata: {_dumps(results.metadata)}\n")
        fh.write(",".join(f"{n} [{units[n]}]" for n in names) + "\n")
        np.savetxt(fh, data, fmt="%.17g", delimiter=",")
    return path


_HEADER = re.compile(r"^(?P<name>.+?) \[(?P<unit>.+)\]$")


def read_csv(path) -> Results:
    """Read a CSV file written by :func:`write_csv` back into :class:`Results`."""
    metadata: dict = {}
    with open(path, encoding="utf-8") as fh:
        line = fh.readline()
        while line.startswith("#"):
            if line.startswith("# ironbird metadata:"):
                metadata = json.loads(line.split(":", 1)[1])
            line = fh.readline()
        names, units = [], {}
        for col in line.rstrip("\r\n").split(","):
            m = _HEADER.match(col.strip())
            if m is None:
                raise ValueError(f"{str(path)!r}: header column {col!r} is not 'name [unit]'")
            names.append(m["name"])
            units[m["name"]] = m["unit"]
        data = np.loadtxt(fh, delimiter=",", dtype=np.float64, ndmin=2)
    if not names or names[0] != TIME_NAME:
        raise ValueError(f"{str(path)!r}: first column must be {TIME_NAME!r}")
    data = data.reshape(-1, len(names))
    units.pop(TIME_NAME)
    try:
        return Results(data[:, 0], {n: data[:, i] for i, n in enumerate(names) if i}, units, metadata)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r}: {exc}") from None


# --- MATLAB ---------------------------------------------------------------------------------------
_MAT_RESERVED = {TIME_NAME, "units", "signal_names", "metadata_json"}
_MAT_MAX = 63


def matlab_names(names) -> dict[str, str]:
    """Map each original signal name to a unique, MATLAB-valid variable name."""
    taken = set(_MAT_RESERVED)
    out = {}
    for name in names:
        base = re.sub(r"\W", "_", name, flags=re.ASCII)
        if not base[:1].isalpha():
            base = "s_" + base
        base = base[:_MAT_MAX]
        cand, k = base, 1
        while cand in taken:
            tail = f"_{k}"
            cand = base[: _MAT_MAX - len(tail)] + tail
            k += 1
        taken.add(cand)
        out[name] = cand
    return out


def write_mat(results: Results, path) -> Path:
    import scipy.io

    path = _prepare(path)
    mnames = matlab_names(results.names)
    variables: dict = {TIME_NAME: results.time_s}
    for name, mname in mnames.items():
        variables[mname] = results[name]
    variables["units"] = {TIME_NAME: TIME_UNIT, **{mnames[n]: results.unit(n) for n in mnames}}
    variables["signal_names"] = {TIME_NAME: TIME_NAME, **{m: n for n, m in mnames.items()}}
    variables["metadata_json"] = _dumps(results.metadata)
    scipy.io.savemat(path, variables, oned_as="column", long_field_names=True, do_compression=True)
    return path
