"""The campaign dataset on disk: atomic run files, failure records, manifest, resume scan, loader.

Layout of an output folder::

    campaign.json                    the validated spec (canonical form + digest) and its text
    manifest.json                    every planned run with its status; counts; sessions
    fault=<TYPE>/run-<id>.parquet    one file per finished run (TYPE: healthy, EMDMD, ...)
    failed/run-<id>.json             one record per failed run, with the reason

A run file has the columns ``run_id`` (dictionary string), ``t_s``, the recorded signals
(float64, each field's metadata carries its ``unit``), ``label_fault`` (dictionary string),
``label_fault_active`` (bool) and ``label_severity`` (float64); its schema metadata carries
``ironbird.campaign.run`` (JSON: seed, scenario, level, fault labels and schedule, grid and
sampled values, parameters set, units, status counts, energy balance) and ``ironbird.units``.
Nothing in a run file depends on the wall clock, so the same spec and seed give byte-identical
files.  Every file is written under a temporary name (``.<name>.<pid>.tmp``) in its final folder,
flushed to disk and renamed over the final name (``os.replace``), so a file that exists under
its final name is complete.
"""

from __future__ import annotations

import errno
import json
import os
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

from ironbird.campaign.plan import Run
from ironbird.errors import InputError
from ironbird.results import jsonable

RUN_META_KEY = b"ironbird.campaign.run"
UNITS_KEY = b"ironbird.units"
RUN_FORMAT = "ironbird-campaign-run/1"
MANIFEST_FORMAT = "ironbird-campaign-manifest/1"
CAMPAIGN_FILE = "campaign.json"
MANIFEST_FILE = "manifest.json"
FAILED_DIR = "failed"
TMP_SUFFIX = ".tmp"
LABEL_COLUMNS = ("label_fault", "label_fault_active", "label_severity")


def dumps(obj, indent=None) -> str:
    return json.dumps(
        jsonable(obj, finite=False),
        sort_keys=True,
        indent=indent,
        separators=(",", ":") if indent is None else (",", ": "),
    )


# --- storage errors ----------------------------------------------------------------------------------
_PLAIN = {
    errno.ENOSPC: "no space left on the file system (full disk)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied (the folder is not writable by this user)",
    errno.EPERM: "operation not permitted (the folder is not writable by this user)",
}


class StorageError(Exception):
    """The output folder cannot be written (read-only, full, no permission, gone).  ``str(err)``
    names the folder, the file and the cause; the dataset on disk stays resumable (every file under
    its final name is complete).  Picklable, so a worker's error reaches the campaign process."""

    def __init__(self, folder: str, problem: str, errno_code: int | None = None, path: str | None = None):
        self.folder = str(folder)
        self.problem = problem
        self.errno = errno_code
        self.path = path
        super().__init__(f"{self.folder}: {problem}")

    def __reduce__(self):
        return (type(self), (self.folder, self.problem, self.errno, self.path))

    @classmethod
    def from_os_error(cls, folder, exc: OSError, doing: str, path=None) -> StorageError:
        code = exc.errno
        name = errno.errorcode.get(code, str(code)) if code is not None else type(exc).__name__
        cause = _PLAIN.get(code, exc.strerror or str(exc))
        return cls(folder, f"cannot {doing}: {cause} ({name})", code, None if path is None else str(path))


def _root(path: Path) -> Path:
    """The dataset folder of a file in it (``fault=X/`` and ``failed/`` are one level down)."""
    parent = path.parent
    return parent.parent if parent.name == FAILED_DIR or parent.name.startswith("fault=") else parent


# --- atomic files ------------------------------------------------------------------------------------
def atomic_write_bytes(path: Path, data: bytes) -> int:
    """Write ``data`` to ``path`` through a temporary file in the same folder, fsync, rename.
    Raises :class:`StorageError` (naming the dataset folder and the file) when the folder cannot
    be written; nothing is left behind under the final name or the temporary one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}{TMP_SUFFIX}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        if isinstance(e, OSError):
            root = _root(path)
            raise StorageError.from_os_error(root, e, f"write {path.relative_to(root)}", path) from None
        raise
    return len(data)


def check_writable(out: Path) -> None:
    """Create and remove a probe file in ``out``: a read-only or inaccessible folder fails here,
    at the start, with a :class:`StorageError` naming it."""
    probe = Path(out) / f".probe.{os.getpid()}.{uuid.uuid4().hex[:8]}{TMP_SUFFIX}"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"ironbird")
        probe.unlink()
    except OSError as e:
        try:
            probe.unlink()
        except OSError:
            pass
        raise StorageError.from_os_error(out, e, "write into the output folder") from None


def _unlink(out: Path, p: Path) -> None:
    try:
        p.unlink(missing_ok=True)
    except OSError as e:
        raise StorageError.from_os_error(out, e, f"remove {p.relative_to(out)}", p) from None


def run_path(out: Path, run: Run) -> Path:
    return Path(out) / f"fault={run.fault}" / f"run-{run.run_id}.parquet"


def failure_path(out: Path, run: Run) -> Path:
    return Path(out) / FAILED_DIR / f"run-{run.run_id}.json"


def _categorical(values):
    """A string column as a dictionary array, its dictionary in the order of first appearance
    (what ``pyarrow.Array.dictionary_encode`` gives), without a Python string per row for the
    label columns, which hold one or two values."""
    import numpy as np
    import pyarrow as pa

    if isinstance(values, tuple):  # (codes, categories): schedule.labels(categorical=True)
        codes, categories = values
        return pa.DictionaryArray.from_arrays(pa.array(codes, pa.int32()), pa.array(categories, pa.string()))
    v = np.asarray(values)
    if v.size and v.dtype.kind == "U":
        first = v[0]
        other = v != first
        if not other.any():
            zeros = pa.array(np.zeros(v.size, np.int32))
            return pa.DictionaryArray.from_arrays(zeros, pa.array([str(first)]))
        second = v[int(np.argmax(other))]
        if np.all(other == (v == second)):  # exactly two values
            codes = pa.array(other.astype(np.int32))
            return pa.DictionaryArray.from_arrays(codes, pa.array([str(first), str(second)]))
    return pa.array(v.tolist(), pa.string()).dictionary_encode()


def encode_run(t_s, signals: dict, units: dict, labels: dict, meta: dict, run_id: str) -> bytes:
    """One finished run as the bytes of its Parquet file."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = len(t_s)
    all_units = {
        "t_s": "s",
        **{k: units[k] for k in signals},
        "label_severity": meta["fault"]["label_severity_unit"],
    }
    dict_str = pa.dictionary(pa.int32(), pa.string())
    fields = [
        pa.field("run_id", dict_str, nullable=False),
        pa.field("t_s", pa.float64(), nullable=False, metadata={b"unit": b"s"}),
    ]
    arrays = [
        pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array([run_id], pa.string())),
        pa.array(t_s, pa.float64()),
    ]
    for name, v in signals.items():
        fields.append(pa.field(name, pa.float64(), nullable=False, metadata={b"unit": units[name].encode()}))
        arrays.append(pa.array(v, pa.float64()))
    fields += [
        pa.field("label_fault", dict_str, nullable=False),
        pa.field("label_fault_active", pa.bool_(), nullable=False),
        pa.field(
            "label_severity",
            pa.float64(),
            nullable=False,
            metadata={b"unit": all_units["label_severity"].encode()},
        ),
    ]
    arrays += [
        _categorical(labels["label_fault"]),
        pa.array(labels["label_fault_active"], pa.bool_()),
        pa.array(labels["label_severity"], pa.float64()),
    ]
    schema = pa.schema(
        fields, metadata={RUN_META_KEY: dumps(meta).encode(), UNITS_KEY: dumps(all_units).encode()}
    )
    table = pa.Table.from_arrays(arrays, schema=schema)
    sink = pa.BufferOutputStream()
    # dictionary pages only for the categorical columns (on float signals they cost more than
    # half the encoding time and make larger files)
    # statistics for the time and label columns (a reader's filters), not for every signal
    stats = ["run_id", "t_s", *LABEL_COLUMNS]
    pq.write_table(table, sink, use_dictionary=["run_id", "label_fault"], write_statistics=stats)
    return sink.getvalue().to_pybytes()


def write_run(
    out: Path, run: Run, t_s, signals: dict, units: dict, labels: dict, meta: dict
) -> tuple[Path, int, int]:
    """Write one finished run; returns (path, bytes, rows)."""
    path = run_path(out, run)
    nbytes = atomic_write_bytes(path, encode_run(t_s, signals, units, labels, meta, run.run_id))
    return path, nbytes, len(t_s)


def write_failure(out: Path, run: Run, reason: str, retryable: bool, meta: dict | None = None) -> Path:
    """Record a failed run with its reason (``retryable``: not the run's fault, e.g. a worker
    that died; ``--resume`` runs those again)."""
    rec = {
        "format": RUN_FORMAT,
        "run_id": run.run_id,
        "index": run.index,
        "fault": run.fault,
        "scenario": run.scenario,
        "status": "failed",
        "reason": reason,
        "retryable": bool(retryable),
        "run": run.to_dict(),
        "meta": meta or {},
    }
    path = failure_path(out, run)
    atomic_write_bytes(path, (dumps(rec, indent=1) + "\n").encode())
    return path


# --- the output folder -------------------------------------------------------------------------------
def _flat(d, prefix="") -> dict:
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        for i, v in enumerate(d):
            out.update(_flat(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = d
    return out


def spec_changes(old: dict, new: dict, limit: int = 8) -> list[str]:
    """The dotted keys whose values differ between two canonical specs."""
    a, b = _flat(old), _flat(new)
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k, "<absent>") != b.get(k, "<absent>")]
    return keys[:limit] + ([f"... ({len(keys) - limit} more)"] if len(keys) > limit else [])


def read_campaign_file(out: Path) -> dict | None:
    p = Path(out) / CAMPAIGN_FILE
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise InputError(str(p), "(file)", f"unreadable campaign file: {e}") from None


def prepare_output(spec, resume: bool) -> bool:
    """Create the output folder for ``spec`` or check it for a resume.  Returns True when an
    existing dataset is resumed.  Raises InputError for a folder that holds something else, an
    existing dataset without ``resume``, or a resume with a changed spec."""
    from ironbird._version import __version__

    out = Path(spec.output_dir)
    canonical = json.loads(dumps(spec.canonical()))
    stored = read_campaign_file(out) if out.is_dir() else None
    if stored is not None:
        if not resume:
            raise InputError(
                str(out),
                "(output_dir)",
                "already holds a campaign dataset; resume it with --resume or choose another output folder",
            )
        if stored.get("digest") != spec.digest:
            changed = spec_changes(stored.get("spec", {}), canonical)
            raise InputError(
                spec.source,
                "(spec)",
                f"differs from the spec the dataset in {out} "
                f"was built from ({out / CAMPAIGN_FILE}); changed: "
                f"{', '.join(changed) or 'format'}",
                allowed="the same spec for --resume (a different spec needs a new output folder)",
            )
        check_writable(out)
        return True
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(
            str(out),
            "(output_dir)",
            "exists and is not an empty folder; a campaign writes into a new or empty folder",
            allowed="a new path, an empty folder, or a campaign dataset with --resume",
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise StorageError.from_os_error(out, e, "create the output folder") from None
    check_writable(out)
    doc = {
        "format": "ironbird-campaign/1",
        "name": spec.name,
        "digest": spec.digest,
        "source": spec.source,
        "ironbird_version": __version__,
        "spec": canonical,
        "spec_text": spec.text,
    }
    atomic_write_bytes(out / CAMPAIGN_FILE, (dumps(doc, indent=1) + "\n").encode())
    return False


def clean_temporaries(out: Path) -> list[Path]:
    """Delete the temporary files a killed campaign left behind; returns them."""
    out = Path(out)
    gone = []
    for p in [*out.glob(f".*{TMP_SUFFIX}"), *out.glob(f"*/.*{TMP_SUFFIX}")]:
        if p.exists():
            _unlink(out, p)
            gone.append(p)
    return gone


def read_run_meta(path: Path) -> dict:
    """The ``ironbird.campaign.run`` metadata of a run file (reads the footer only)."""
    import pyarrow.parquet as pq

    md = pq.read_schema(path).metadata or {}
    if RUN_META_KEY not in md:
        raise ValueError(f"{path}: no {RUN_META_KEY.decode()} metadata; not a campaign run file")
    return json.loads(md[RUN_META_KEY])


def scan(out: Path, runs: list[Run], digest: str, clean: bool = True) -> tuple[dict, list[Path]]:
    """Status of every planned run from the files present: ``{run_id: {"status": "done" |
    "failed" | "pending", ...}}``, and the files removed (unreadable run files, retryable
    failure records, failure records of runs that have a run file; ``clean=False``: nothing is
    removed, those runs are pending)."""
    import pyarrow.parquet as pq

    status, removed = {}, []
    for run in runs:
        p, f = run_path(out, run), failure_path(out, run)
        st = {"status": "pending"}
        if p.exists():
            try:
                meta = read_run_meta(p)
                if meta.get("run_id") != run.run_id or meta.get("spec_digest") != digest:
                    raise ValueError("belongs to another run or spec")
                rows = pq.read_metadata(p).num_rows
                st = {
                    "status": "done",
                    "file": str(p.relative_to(out)),
                    "bytes": p.stat().st_size,
                    "rows": rows,
                }
            except Exception:  # unreadable or foreign: run it again
                if clean:
                    _unlink(out, p)
                    removed.append(p)
        if f.exists():
            try:
                rec = json.loads(f.read_text(encoding="utf-8"))
                bad = rec.get("run_id") != run.run_id
            except (OSError, ValueError):
                rec, bad = {}, True
            if st["status"] == "done" or bad or rec.get("retryable", True):
                if clean:
                    _unlink(out, f)
                    removed.append(f)
            else:
                st = {"status": "failed", "file": str(f.relative_to(out)), "reason": rec["reason"]}
        status[run.run_id] = st
    return status, removed


def dataset_bytes(out: Path) -> int:
    total = 0
    for root, _dirs, files in os.walk(out):
        for name in files:
            try:
                total += os.path.getsize(os.path.join(root, name))
            except OSError:
                pass
    return total


def write_manifest(spec, runs: list[Run], status: dict, sessions: list[dict]) -> dict:
    """Write ``manifest.json`` (atomically) and return it."""
    from ironbird._version import __version__

    out = Path(spec.output_dir)
    by_fault: dict[str, dict[str, int]] = {}
    rows = []
    for run in runs:
        st = status.get(run.run_id, {"status": "pending"})
        c = by_fault.setdefault(run.fault, {"planned": 0, "done": 0, "failed": 0, "pending": 0})
        c["planned"] += 1
        c[st["status"]] += 1
        rows.append(
            {"run_id": run.run_id, "index": run.index, "fault": run.fault, "scenario": run.scenario, **st}
        )
    counts = {k: sum(c[k] for c in by_fault.values()) for k in ("done", "failed", "pending")}
    doc = {
        "format": MANIFEST_FORMAT,
        "campaign": spec.name,
        "spec_digest": spec.digest,
        "ironbird_version": __version__,
        "planned": len(runs),
        **counts,
        "complete": counts["pending"] == 0,
        "by_fault": by_fault,
        "signals": list(spec.signals),
        "record_rate_hz": spec.rate_hz,
        "sessions": sessions,
        "runs": rows,
    }
    doc["bytes"] = dataset_bytes(out)
    atomic_write_bytes(out / MANIFEST_FILE, (dumps(doc, indent=1) + "\n").encode())
    return doc


# --- loading -----------------------------------------------------------------------------------------
class CampaignData(NamedTuple):
    """What :func:`load` returns: ``records`` (one row per record of every finished run) and
    ``runs`` (one row per planned run: status, reason, labels, seed, grid/sampled values)."""

    records: object
    runs: object


def _run_row(entry: dict, meta: dict | None, rec: dict | None) -> dict:
    row = {
        "run_id": entry["run_id"],
        "index": entry["index"],
        "fault": entry["fault"],
        "scenario": entry["scenario"],
        "status": entry["status"],
        "reason": entry.get("reason"),
        "rows": entry.get("rows", 0),
        "file": entry.get("file"),
    }
    run = None
    if meta is not None:
        run = meta.get("run", {})
        f = meta.get("fault", {})
        row.update(
            {
                "onset_s": f.get("onset_s"),
                "severity": f.get("severity"),
                "rate_per_s": f.get("rate_per_s"),
                "switch": f.get("switch"),
                "label_severity_unit": f.get("label_severity_unit"),
                "energy_balance": meta.get("energy_balance"),
            }
        )
    elif rec is not None:
        run = rec.get("run", {})
    if run:
        fs = run.get("fault_settings", {})
        for k in ("onset_s", "severity", "rate_per_s", "switch"):
            row.setdefault(k, fs.get(k))
        row["seed"] = dumps(run.get("seed"))
        row["duration_s"] = run.get("duration_s")
        row["repeat"] = run.get("repeat")
        for k, v in run.get("params", {}).items():
            row[f"param.{k}"] = v
        for name, mods in run.get("inputs", {}).items():
            for k, v in mods.items():
                row[f"inputs.{name}.{k}"] = v
        row["sampled"] = dumps(run.get("sampled", {}))
        row["case"] = dumps(run.get("case", {}))
    return row


def load(
    path: str | os.PathLike[str],
    *,
    faults: Iterable[str] | None = None,
    columns: Iterable[str] | None = None,
    backend: str = "pandas",
) -> CampaignData:
    """Load a campaign dataset folder.

    Returns ``CampaignData(records, runs)`` (unpack as ``records, runs = load(path)``):

    * ``records``: the records of every finished run in plan order, columns ``run_id``,
      ``fault`` (the run's fault type), ``t_s``, the recorded signals, ``label_fault``,
      ``label_fault_active``, ``label_severity``;
    * ``runs``: one row per planned run: ``run_id``, ``index``, ``fault``, ``scenario``,
      ``status`` (done / failed / pending), ``reason``, ``onset_s``, ``severity``, ``rate_per_s``,
      ``switch``, ``seed``, ``param.<name>``, ``inputs.<name>.<scale|offset>``, ...

    ``faults`` keeps only those fault types; ``columns`` only those signal columns (the label
    and id columns are always read).  ``backend`` "pandas" gives DataFrames (``run_id``,
    ``fault`` and ``label_fault`` categorical; ``records.attrs["units"]``), "pyarrow" gives
    ``pyarrow.Table`` objects (no pandas needed).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if backend not in ("pandas", "pyarrow"):
        raise InputError("load", "backend", "unknown backend", value=backend, allowed="pandas, pyarrow")
    out = Path(path)
    mpath = out / MANIFEST_FILE
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(str(out), "(folder)", f"not a campaign dataset: no {MANIFEST_FILE}") from None
    except (OSError, ValueError) as e:
        raise InputError(str(mpath), "(file)", f"unreadable manifest: {e}") from None
    if faults is not None:
        faults = [faults] if isinstance(faults, str) else list(faults)
    tables, rows, units = [], [], {}
    for entry in manifest["runs"]:
        if faults is not None and entry["fault"] not in faults:
            continue
        p = out / f"fault={entry['fault']}" / f"run-{entry['run_id']}.parquet"
        f = out / FAILED_DIR / f"run-{entry['run_id']}.json"
        entry = dict(entry)
        meta = rec = None
        if p.exists():  # files are the truth (the manifest may predate a kill)
            names = None
            if columns is not None:
                names = ["run_id", "t_s", *columns, *LABEL_COLUMNS]
            t = pq.read_table(p, columns=names, partitioning=None)
            meta = json.loads(t.schema.metadata[RUN_META_KEY])
            units.update(
                {k: v for k, v in json.loads(t.schema.metadata[UNITS_KEY]).items() if k != "label_severity"}
            )  # per run: runs.label_severity_unit
            t = t.replace_schema_metadata(None)
            fault = pa.DictionaryArray.from_arrays(pa.array([0] * t.num_rows, pa.int32()), [entry["fault"]])
            t = t.add_column(1, pa.field("fault", fault.type, nullable=False), fault)
            tables.append(t)
            entry.update(status="done", rows=t.num_rows, file=str(p.relative_to(out)), reason=None)
        elif f.exists():
            rec = json.loads(f.read_text(encoding="utf-8"))
            entry.update(status="failed", reason=rec.get("reason"), file=str(f.relative_to(out)))
        else:
            entry.update(status="pending", reason=None, file=None)
        rows.append(_run_row(entry, meta, rec))
    if tables:
        records = pa.concat_tables(tables, promote_options="default")
    else:
        records = pa.table(
            {
                "run_id": pa.array([], pa.string()),
                "fault": pa.array([], pa.string()),
                "t_s": pa.array([], pa.float64()),
            }
        )
    keys = list(dict.fromkeys(k for r in rows for k in r))
    runs = pa.table({k: _column([r.get(k) for r in rows]) for k in keys}) if rows else pa.table({})
    if backend == "pyarrow":
        return CampaignData(records, runs)
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            "ironbird.campaign.load(backend='pandas') needs pandas "
            "(pip install pandas), or use backend='pyarrow'"
        ) from None
    df = records.to_pandas()
    for c in ("run_id", "fault", "label_fault"):
        if c in df and df[c].dtype == object:
            df[c] = df[c].astype(pd.CategoricalDtype())
    df.attrs["units"] = units
    return CampaignData(df, runs.to_pandas())


def _column(values):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        if all(isinstance(v, int) for v in present):
            return pa.array(values, pa.int64())
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array(
        [None if v is None else (v if isinstance(v, str) else dumps(v)) for v in values], pa.string()
    )
