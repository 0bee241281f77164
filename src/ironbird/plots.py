"""Quick-look plots of :class:`ironbird.results.Results`, as matplotlib Figures.

:func:`plot_results` and :func:`plot_overlay` return a ``matplotlib.figure.Figure`` and save it
only when given a path, in the format its suffix names (``.png``, ``.svg`` or ``.pdf``,
:data:`SUFFIXES`).  In a notebook the returned Figure shows itself.  One panel per unit
(signals sharing a unit, e.g. a command and its response, are overlaid), panels stacked on a
shared time axis.  Figures are built with the object-oriented API on the Agg canvas, so
plotting works headless and never touches (or leaks into) pyplot's figure registry.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ironbird.errors import close_match
from ironbird.results import Results

FIG_WIDTH_IN = 10.0
PANEL_HEIGHT_IN = 2.2
DPI = 120
DEFAULT_SIGNAL_COUNT = 4
#: the file types a plot is saved as (the suffix chooses the format)
SUFFIXES = (".png", ".svg", ".pdf")


def _use_agg():
    import matplotlib

    # Select Agg unless pyplot is already in use (switching then would close the user's figures).
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    return matplotlib


def _check_signals(func: str, signals, *results: Results) -> list[str]:
    if isinstance(signals, str):
        signals = [signals]
    names = list(dict.fromkeys(signals))
    if not names:
        raise ValueError(f"{func}: no signals to plot")
    for res in results:
        for name in names:
            if name not in res:
                match = close_match(name, res.names)
                raise ValueError(
                    f"{func}: unknown signal {name!r}"
                    + (f"; did you mean {match!r}?" if match else "")
                    + f" (available: {', '.join(res.names)})"
                )
    return names


def _group_by_unit(results: Results, names: list[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(results.unit(name), []).append(name)
    return groups


def scenario_title(results: Results) -> str | None:
    meta = results.metadata
    scen = meta.get("scenario")
    if isinstance(scen, dict):
        scen = scen.get("name")
    if not scen:
        scen = meta.get("scenario_name")
    return str(scen) if scen else None


def _new_figure(n_panels: int, title: str | None):
    _use_agg()
    from matplotlib.figure import Figure

    fig = Figure(figsize=(FIG_WIDTH_IN, PANEL_HEIGHT_IN * n_panels), dpi=DPI, layout="constrained")
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    if title:
        fig.suptitle(title)
    return fig, list(axes)


def _finish_axes(ax, unit: str, names: list[str], last: bool):
    ax.set_ylabel(f"{names[0]} [{unit}]" if len(names) == 1 else f"[{unit}]")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize="small")  # "best" is slow on long runs
    if last:
        ax.set_xlabel("time [s]")


def save_figure(fig, path) -> Path:
    """Save ``fig`` to ``path`` in the format its suffix names (:data:`SUFFIXES`); a missing
    parent folder is created.  Returns the path."""
    import matplotlib

    path = Path(path)
    fmt = path.suffix.lower()
    if fmt not in SUFFIXES:
        raise ValueError(
            f"cannot save a plot to {str(path)!r}: unsupported suffix {fmt or '(none)'!r}; "
            f"allowed: {', '.join(SUFFIXES)}"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"agg.path.chunksize": 20000, "svg.hashsalt": "ironbird"}):  # long runs
        fig.savefig(path, dpi=DPI, format=fmt[1:], metadata=_file_metadata(fmt))
    return path


def _file_metadata(fmt: str) -> dict:
    from ironbird._version import __version__

    creator = f"ironbird {__version__}"
    if fmt == ".png":
        return {"Software": creator}
    return {"Creator": creator}


def _results_figure(results: Results, signals: list[str] | None = None, title: str | None = None):
    if len(results) == 0:
        raise ValueError("plot_results: results are empty")
    if signals is None:
        signals = results.metadata.get("key_signals") or list(results.names[:DEFAULT_SIGNAL_COUNT])
    names = _check_signals("plot_results", signals, results)
    groups = _group_by_unit(results, names)
    fig, axes = _new_figure(len(groups), title if title is not None else scenario_title(results))
    t = results.time_s
    for i, (ax, (unit, group)) in enumerate(zip(axes, groups.items())):
        for name in group:
            ax.plot(t, results[name], label=name, linewidth=1.3)
        _finish_axes(ax, unit, group, i == len(axes) - 1)
    if t[-1] > t[0]:
        axes[0].set_xlim(t[0], t[-1])
    return fig


def plot_results(results: Results, path=None, signals: list[str] | None = None, title: str | None = None):
    """A Figure of ``signals`` (default: ``metadata["key_signals"]`` or the first 4), one panel per
    unit; saved to ``path`` (.png, .svg or .pdf) when given.  Returns the Figure."""
    fig = _results_figure(results, signals, title)
    if path is not None:
        save_figure(fig, path)
    return fig


def _overlay_figure(
    reference: Results,
    other: Results,
    signals: list[str],
    labels=("reference", "model"),
    title: str | None = None,
):
    if len(reference) == 0 or len(other) == 0:
        raise ValueError("plot_overlay: results are empty")
    names = _check_signals("plot_overlay", signals, reference, other)
    for name in names:
        if reference.unit(name) != other.unit(name):
            raise ValueError(
                f"plot_overlay: signal {name!r}: unit {reference.unit(name)!r} in "
                f"{labels[0]} but {other.unit(name)!r} in {labels[1]}"
            )
    groups = _group_by_unit(reference, names)
    fig, axes = _new_figure(len(groups), title if title is not None else scenario_title(reference))
    for i, (ax, (unit, group)) in enumerate(zip(axes, groups.items())):
        for k, name in enumerate(group):
            color = f"C{k % 10}"
            ax.plot(
                reference.time_s, reference[name], color=color, linewidth=1.6, label=f"{name} ({labels[0]})"
            )
            ax.plot(
                other.time_s,
                other[name],
                color=color,
                linewidth=1.2,
                linestyle="--",
                label=f"{name} ({labels[1]})",
            )
        _finish_axes(ax, unit, group, i == len(axes) - 1)
    t0 = min(reference.time_s[0], other.time_s[0])
    t1 = max(reference.time_s[-1], other.time_s[-1])
    if t1 > t0:
        axes[0].set_xlim(t0, t1)
    return fig


def plot_overlay(
    reference: Results,
    other: Results,
    path=None,
    signals: list[str] | None = None,
    labels=("reference", "model"),
    title: str | None = None,
):
    """A Figure overlaying ``signals`` of ``reference`` (solid) and ``other`` (dashed); saved to
    ``path`` (.png, .svg or .pdf) when given.  Returns the Figure."""
    if signals is None:
        raise ValueError("plot_overlay: signals: name the signals to overlay")
    fig = _overlay_figure(reference, other, signals, labels, title)
    if path is not None:
        save_figure(fig, path)
    return fig
