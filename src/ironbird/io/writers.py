"""Writers (and readers) for :class:`ironbird.results.Results`: Parquet, CSV and MATLAB ``.mat``.

* Parquet: ``time_s`` then one float64 column per signal; each field's metadata carries ``unit``;
  the schema metadata carries ``ironbird.units`` (JSON name -> unit, including ``time_s``),
  ``ironbird.metadata`` (JSON of ``Results.metadata``) and ``PANDAS_ATTRS`` so that
  ``pandas.read_parquet`` fills ``df.attrs["units"]`` and ``df.attrs["metadata"]``.
* CSV: a plain CSV that ``pandas.read_csv(path)`` reads with its defaults: one header row of
  ``name [unit]`` (``time_s [s]`` first) and values written with ``%.17g`` (exact float64 round
  trip); the metadata goes to a sidecar JSON file beside it (``run.csv`` -> ``run.csv.json``:
  ``ironbird_version``, ``columns`` with name and unit, ``metadata``).
* MAT (MATLAB 5, ``scipy.io.loadmat``): a Simulink "structure with time" per record: ``time``
  (column), ``signals`` (a 1 x n struct array, ``values`` an N x 1 column, ``label`` the signal
  name, ``dimensions`` 1, ``unit`` its SI unit) and ``blockName``.  A run of one actuator is the
  variable ``record``; a rig record (``metadata["signal_groups"]``: signal -> actuator) gives one
  such variable per actuator, named after it.  Beside them: ``units`` (struct, MATLAB-valid name ->
  unit), ``ironbird_version`` and ``metadata_json``.
* Streams (:class:`ironbird.sim.simulate.Stream`, long runs in bounded memory): Parquet in row
  groups as the run goes and CSV row by row (:func:`write_stream`); the metadata is written when
  the run ends.
"""

from __future__ import annotations

import base64
import json
import os
import re
from pathlib import Path

import numpy as np

from ironbird._version import __version__
from ironbird.results import TIME_NAME, TIME_UNIT, Results, jsonable

SUFFIXES = (".parquet", ".csv", ".mat")
#: the suffixes a Stream is written to as it runs (a .mat file is written whole at the end)
STREAM_SUFFIXES = (".parquet", ".csv")
#: Parquet row group of a streamed run: records buffered before they are written
ROW_GROUP_ROWS = 65536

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


def check_output(path, option: str = "--out", suffixes=SUFFIXES, create_folder: bool = False) -> Path:
    """Check an output path before a run: its suffix must be one of ``suffixes`` and its folder must
    exist (unless ``create_folder``); raises ``InputError`` naming ``option``, the value and the
    allowed suffixes (the command line calls it before simulating, so that a wrong name costs
    nothing)."""
    from ironbird.errors import InputError

    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise InputError(
            option,
            "file",
            f"unsupported file type {p.suffix or '(no suffix)'!r}",
            value=str(path),
            allowed=", ".join(suffixes),
        )
    parent = p.parent
    if not create_folder and not parent.is_dir():
        raise InputError(
            option,
            "folder",
            "the folder does not exist (it is not created: make it first, e.g. mkdir -p)"
            if not parent.exists()
            else "is not a folder",
            value=str(parent),
        )
    return p


def write_results(results: Results, path: str | os.PathLike[str]) -> Path:
    """Write ``results`` to ``path``; the format follows the suffix (.parquet, .csv or .mat).
    A missing parent folder is created (the command line refuses one instead: ``check_output``)."""
    suffix = Path(path).suffix.lower()
    writer = {".parquet": write_parquet, ".csv": write_csv, ".mat": write_mat}.get(suffix)
    if writer is None:
        raise ValueError(
            f"cannot write results to {str(path)!r}: unsupported suffix "
            f"{suffix or '(none)'!r}; allowed: {', '.join(SUFFIXES)}"
        )
    return writer(results, path)


# --- Parquet --------------------------------------------------------------------------------------
def _parquet_schema(units: dict[str, str], metadata: dict | None):
    import pyarrow as pa

    fields = [
        pa.field(n, pa.float64(), nullable=False, metadata={b"unit": u.encode()}) for n, u in units.items()
    ]
    meta = {_KEY_UNITS: _dumps(units).encode(), _KEY_VERSION: __version__.encode()}
    if metadata is not None:
        meta.update(_parquet_metadata(units, metadata))
    return pa.schema(fields, metadata=meta)


def _parquet_metadata(units: dict[str, str], metadata: dict) -> dict[bytes, bytes]:
    return {
        _KEY_META: _dumps(metadata).encode(),
        _KEY_PANDAS_ATTRS: _dumps({"units": units, "metadata": metadata}).encode(),
    }


def _parquet_table(results: Results, schema):
    import pyarrow as pa

    columns = [results.time_s, *(results[n] for n in results.names)]
    return pa.Table.from_arrays([pa.array(v, type=pa.float64()) for v in columns], schema=schema)


def write_parquet(results: Results, path) -> Path:
    import pyarrow.parquet as pq

    path = _prepare(path)
    schema = _parquet_schema(_all_units(results), results.metadata)
    pq.write_table(_parquet_table(results, schema), path)
    return path


def read_parquet(path) -> Results:
    """Read a Parquet file written by :func:`write_parquet` back into :class:`Results`."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    schema = table.schema
    # the file's key-value metadata too: a streamed file adds the final metadata there at the end
    meta = {**(pq.ParquetFile(path).metadata.metadata or {}), **(schema.metadata or {})}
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
def csv_sidecar(path) -> Path:
    """The metadata file beside a CSV file: ``run.csv`` -> ``run.csv.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def _csv_header(units: dict[str, str]) -> str:
    return ",".join(f"{n} [{u}]" for n, u in units.items()) + "\n"


def _csv_rows(fh, results: Results) -> None:
    if len(results):
        data = np.column_stack([results.time_s, *(results[n] for n in results.names)])
        np.savetxt(fh, data, fmt="%.17g", delimiter=",")


def _write_sidecar(path: Path, units: dict[str, str], rows: int, metadata: dict) -> None:
    side = {
        "ironbird_version": __version__,
        "format": "ironbird results CSV: one header row 'name [unit]', one row per sample",
        "data_file": path.name,
        "rows": rows,
        "columns": [{"name": n, "unit": u} for n, u in units.items()],
        "metadata": metadata,
    }
    csv_sidecar(path).write_text(json.dumps(jsonable(side, finite=False), indent=1) + "\n", encoding="utf-8")


def write_csv(results: Results, path) -> Path:
    """Plain CSV (``pandas.read_csv(path)`` reads it as is) and the sidecar ``path + ".json"``."""
    path = _prepare(path)
    units = _all_units(results)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(_csv_header(units))
        _csv_rows(fh, results)
    _write_sidecar(path, units, len(results), results.metadata)
    return path


_HEADER = re.compile(r"^(?P<name>.+?) \[(?P<unit>.+)\]$")


def read_csv(path) -> Results:
    """Read a CSV file written by :func:`write_csv` back into :class:`Results` (the metadata from
    its sidecar JSON when there is one)."""
    metadata: dict = {}
    side = csv_sidecar(path)
    if side.is_file():
        try:
            metadata = json.loads(side.read_text(encoding="utf-8")).get("metadata", {})
        except (ValueError, AttributeError) as exc:
            raise ValueError(f"{str(side)!r}: not an ironbird CSV sidecar ({exc})") from None
    with open(path, encoding="utf-8") as fh:
        line = fh.readline()
        while line.startswith("#"):  # files of ironbird < 0.3 began with '#' comment lines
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
_MAT_RESERVED = {"units", "metadata_json", "ironbird_version"}
_MAT_MAX = 63


def _matlab_name(name: str, taken: set[str]) -> str:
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
    return cand


def matlab_names(names, reserved=frozenset(_MAT_RESERVED)) -> dict[str, str]:
    """Map each original name to a unique, MATLAB-valid identifier (at most 63 characters)."""
    taken = set(reserved)
    return {name: _matlab_name(name, taken) for name in names}


def signal_groups(results: Results) -> dict[str, list[str]]:
    """Group -> signal names of a record: ``metadata["signal_groups"]`` (signal -> actuator, rig
    records) when given, each signal it does not name in the group ``"record"``; else one group
    ``"record"`` with every signal."""
    given = results.metadata.get("signal_groups")
    groups: dict[str, list[str]] = {}
    for name in results.names:
        g = given.get(name, "record") if isinstance(given, dict) else "record"
        groups.setdefault(str(g), []).append(name)
    return groups


def _structure_with_time(time: np.ndarray, names, results: Results, block: str, short) -> dict:
    sig = np.zeros(
        (1, len(names)),
        dtype=[("values", object), ("dimensions", object), ("label", object), ("unit", object)],
    )
    for i, name in enumerate(names):
        sig[0, i]["values"] = np.asarray(results[name], dtype=np.float64).reshape(-1, 1)
        sig[0, i]["dimensions"] = np.float64(1.0)
        sig[0, i]["label"] = short(name)
        sig[0, i]["unit"] = results.unit(name)
    return {"time": time.reshape(-1, 1), "signals": sig, "blockName": block}


def write_mat(results: Results, path) -> Path:
    """MATLAB file: a Simulink structure with time per record (per actuator for a rig record)."""
    import scipy.io

    path = _prepare(path)
    groups = signal_groups(results)
    vnames = matlab_names(groups)
    t = np.asarray(results.time_s, dtype=np.float64)
    variables: dict = {}
    for group, names in groups.items():
        prefix = group + "."

        def short(name: str, prefix=prefix) -> str:
            return name[len(prefix) :] if name.startswith(prefix) else name

        variables[vnames[group]] = _structure_with_time(t, names, results, f"ironbird/{group}", short)
    units_taken: set[str] = set()
    variables["units"] = {_matlab_name(n, units_taken): u for n, u in _all_units(results).items()}
    variables["ironbird_version"] = __version__
    variables["metadata_json"] = _dumps(results.metadata)
    scipy.io.savemat(path, variables, oned_as="column", long_field_names=True, do_compression=True)
    return path


def read_mat(path) -> Results:
    """Read a ``.mat`` file written by :func:`write_mat` back into :class:`Results`."""
    import scipy.io

    m = scipy.io.loadmat(path, squeeze_me=False, chars_as_strings=True, simplify_cells=True)
    metadata = json.loads(m["metadata_json"]) if "metadata_json" in m else {}
    given = metadata.get("signal_groups") if isinstance(metadata.get("signal_groups"), dict) else {}
    time = None
    signals: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for var, rec in m.items():
        if var.startswith("__") or not isinstance(rec, dict) or "signals" not in rec:
            continue
        time = np.asarray(rec["time"], dtype=np.float64).reshape(-1)
        sigs = rec["signals"]
        sigs = [sigs] if isinstance(sigs, dict) else list(sigs)
        group = str(rec.get("blockName", "")).removeprefix("ironbird/")
        full = {n[len(group) + 1 :]: n for n, g in given.items() if g == group and n.startswith(group + ".")}
        for s in sigs:
            label = str(s["label"])
            name = full.get(label, label)
            signals[name] = np.asarray(s["values"], dtype=np.float64).reshape(-1)
            units[name] = str(s["unit"])
    if time is None:
        raise ValueError(f"{str(path)!r}: no structure with time; not an ironbird results file")
    try:
        return Results(time, signals, units, metadata)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r}: {exc}") from None


# --- streams --------------------------------------------------------------------------------------
def write_stream(stream, path, *, row_group_rows: int = ROW_GROUP_ROWS, on_chunk=None) -> Path:
    """Run a :class:`ironbird.sim.simulate.Stream` and write it as it goes: Parquet in row groups
    of ``row_group_rows`` records, CSV row by row (metadata in the sidecar at the end), MAT whole at
    the end (memory: the decimated record).  ``on_chunk(stream, chunk)`` is called after each
    chunk (progress).  If the run stops early (KeyboardInterrupt, an error), the file holds every
    chunk run so far, its metadata says ``"complete": false``, and the exception propagates."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"cannot write results to {str(path)!r}: unsupported suffix "
            f"{suffix or '(none)'!r}; allowed: {', '.join(SUFFIXES)}"
        )
    path = _prepare(path)
    if suffix == ".mat":
        chunks = []
        for chunk in stream:
            chunks.append(chunk)
            if on_chunk is not None:
                on_chunk(stream, chunk)
        write_mat(_join(chunks, stream), path)
        return path
    units = {TIME_NAME: TIME_UNIT, **stream.units}
    rows = 0
    if suffix == ".csv":
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(_csv_header(units))
            try:
                for chunk in stream:
                    _csv_rows(fh, chunk)
                    rows += len(chunk)
                    if on_chunk is not None:
                        on_chunk(stream, chunk)
            finally:
                _write_sidecar(path, units, rows, stream.metadata)
        return path
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _parquet_schema(units, None)
    buffered: list = []
    n_buf = 0
    with pq.ParquetWriter(path, schema) as writer:

        def flush():
            nonlocal buffered, n_buf
            if buffered:
                writer.write_table(pa.concat_tables(buffered), row_group_size=max(n_buf, 1))
                buffered, n_buf = [], 0

        try:
            for chunk in stream:
                buffered.append(_parquet_table(chunk, schema))
                n_buf += len(chunk)
                if n_buf >= row_group_rows:
                    flush()
                if on_chunk is not None:
                    on_chunk(stream, chunk)
        finally:
            flush()
            # the metadata known at the end (status counts, energies, "complete"): in the file's
            # key-value metadata, and in the Arrow schema stored there (which pyarrow and pandas
            # read: df.attrs), replaced by the schema with the full metadata
            final = {**(schema.metadata or {}), **_parquet_metadata(units, stream.metadata)}
            arrow = base64.b64encode(schema.with_metadata(final).serialize().to_pybytes())
            kv = {k.decode(): v.decode() for k, v in final.items()}
            writer.add_key_value_metadata({**kv, "ARROW:schema": arrow.decode()})
    return path


def _join(chunks, stream) -> Results:
    t = np.concatenate([c.time_s for c in chunks]) if chunks else np.empty(0)
    sig = {s: np.concatenate([c[s] for c in chunks]) if chunks else np.empty(0) for s in stream.signals}
    return Results(t, sig, stream.units, stream.metadata)
