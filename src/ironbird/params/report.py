"""Human-readable output for ``ironbird params show`` and ``ironbird params check FILE``."""

from __future__ import annotations

from pathlib import Path

from ironbird.params.loader import load_params
from ironbird.params.paramset import ParameterSet
from ironbird.params.schema import format_number


def format_params(ps: ParameterSet) -> str:
    """A table grouped by component: key, value, unit, meaning.  Overridden values are marked ``*``."""
    overridden = {text.partition("=")[0].strip() for text in ps.overrides}
    header = f"parameter set: {ps.source} ({len(ps)} parameters"
    header += f"; overrides: {', '.join(ps.overrides)})" if ps.overrides else ")"
    rows = [
        (k, format_number(v) + (" *" if k in overridden else ""), ps.unit(k), ps.meaning(k))
        for k, v in ps.items()
    ]
    wk = max(len(k.partition(".")[2]) for k, *_ in rows)
    wv = max(len(v) for _, v, *_ in rows)
    wu = max(len(u) for _, _, u, _ in rows)
    lines = [header]
    group = None
    for name, value, unit, meaning in rows:
        g, _, key = name.partition(".")
        if g != group:
            group = g
            lines += ["", f"[{g}]", f"  {'key':<{wk}}  {'value':>{wv}}  {'unit':<{wu}}  meaning"]
        lines.append(f"  {key:<{wk}}  {value:>{wv}}  {unit:<{wu}}  {meaning}")
    if overridden:
        lines += ["", "* set by --set"]
    return "\n".join(lines) + "\n"


def check_file(path: str | Path) -> str:
    """``"OK: <path>: N parameters valid"``, or raise the file's InputError / InputErrors."""
    ps = load_params(path)
    return f"OK: {path}: {len(ps)} parameters valid"
