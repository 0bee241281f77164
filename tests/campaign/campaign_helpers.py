"""Helpers of the campaign tests: the tiny spec, edited copies of it, dataset comparison."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

DATA = Path(__file__).with_name("data")
TINY = DATA / "tiny.toml"
REPO = Path(__file__).resolve().parents[2]


def tiny_text(only: tuple[str, ...] | None = None, **replace: str) -> str:
    """The tiny spec with ``key = ...`` lines replaced: ``tiny_text(seed="8")`` (first match);
    ``only``: keep just these fault classes (types and tables)."""
    text = TINY.read_text()
    if only is not None:
        replace["types"] = "[" + ", ".join(f'"{t}"' for t in only) + "]"
        head, _, rest = text.partition("[faults.")
        blocks = re.split(r"(?m)^(?=\[faults\.|\[dispersion\])", "[faults." + rest)
        keep = [
            b for b in blocks if not b.startswith("[faults.") or b[len("[faults.") : b.index("]")] in only
        ]
        text = head + "".join(keep)
    for key, value in replace.items():
        text, n = re.subn(rf"(?m)^{re.escape(key)} = .*$", f"{key} = {value}", text, count=1)
        assert n == 1, key
    return text


def write_spec(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path


def dataset_digest(out: Path) -> dict[str, str]:
    """sha256 of every run file and failure record (relative path -> digest): the dataset's
    content, without the manifest (which logs wall-clock sessions)."""
    out = Path(out)
    files = sorted([*out.glob("fault=*/run-*.parquet"), *out.glob("failed/run-*.json")])
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def manifest(out: Path) -> dict:
    return json.loads((Path(out) / "manifest.json").read_text())
