import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure

from ironbird.plots import _overlay_figure, _results_figure, plot_overlay, plot_results
from ironbird.results import Results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make(meta=None, scale=1.0):
    t = np.linspace(0.0, 2.0, 2001)
    cmd = np.where(t >= 0.5, 0.01, 0.0)
    pos = scale * 0.01 * (1 - np.exp(-np.clip(t - 0.5, 0, None) / 0.05))
    cur = 5.0 * np.sin(2 * np.pi * 3 * t)
    temp = 300.0 + t
    return Results(
        t,
        {
            "position_cmd_m": cmd,
            "rod_position_m": pos,
            "motor_current_a": cur,
            "winding_temp_k": temp,
            "speed_rad_s": 10 * np.cos(t),
        },
        {
            "position_cmd_m": "m",
            "rod_position_m": "m",
            "motor_current_a": "A",
            "winding_temp_k": "K",
            "speed_rad_s": "rad/s",
        },
        meta if meta is not None else {"scenario": "step_response"},
    )


def check_png(path, panels):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000
    img = matplotlib.image.imread(path)
    assert img.shape[:2] == (round(2.2 * panels * 120), 1200)


def test_plot_results_groups_by_unit(tmp_path):
    r = make()
    fig = plot_results(r, tmp_path / "r.png", signals=["position_cmd_m", "rod_position_m", "motor_current_a"])
    assert isinstance(fig, Figure) and len(fig.get_axes()) == 2
    check_png(tmp_path / "r.png", panels=2)
    fig = _results_figure(r, ["position_cmd_m", "rod_position_m", "motor_current_a"])
    axes = fig.get_axes()
    assert len(axes) == 2
    assert len(axes[0].get_lines()) == 2  # command and response overlaid
    assert axes[0].get_ylabel() == "[m]"
    assert axes[1].get_ylabel() == "motor_current_a [A]"
    assert axes[1].get_xlabel() == "time [s]"
    assert axes[0].get_legend() is not None
    assert fig._suptitle.get_text() == "step_response"


def test_default_signals_first_four(tmp_path):
    r = make()
    fig = _results_figure(r)
    assert len(fig.get_axes()) == 3  # m (2 signals), A, K
    plot_results(r, tmp_path / "d.png", title="custom")
    check_png(tmp_path / "d.png", panels=3)
    assert _results_figure(r, title="custom")._suptitle.get_text() == "custom"


def test_key_signals_from_metadata(tmp_path):
    r = make({"scenario": {"name": "sc"}, "key_signals": ["speed_rad_s", "winding_temp_k"]})
    fig = _results_figure(r)
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["speed_rad_s [rad/s]", "winding_temp_k [K]"]
    assert fig._suptitle.get_text() == "sc"
    plot_results(r, tmp_path / "k.png")
    check_png(tmp_path / "k.png", panels=2)


def test_unknown_signal_suggests(tmp_path):
    with pytest.raises(ValueError, match="did you mean 'rod_position_m'"):
        plot_results(make(), tmp_path / "x.png", signals=["rod_positon_m"])
    assert not (tmp_path / "x.png").exists()


def test_plot_overlay(tmp_path):
    ref, model = make(), make(scale=0.95)
    sigs = ["rod_position_m", "motor_current_a"]
    plot_overlay(ref, model, tmp_path / "o.png", sigs, labels=("rig", "sim"))
    check_png(tmp_path / "o.png", panels=2)
    fig = _overlay_figure(ref, model, sigs, labels=("rig", "sim"))
    axes = fig.get_axes()
    assert len(axes) == 2 and all(len(ax.get_lines()) == 2 for ax in axes)
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert labels == ["rod_position_m (rig)", "rod_position_m (sim)"]


def test_overlay_unit_mismatch(tmp_path):
    ref = make()
    other = Results(ref.time_s, {"rod_position_m": ref["rod_position_m"] * 1000}, {"rod_position_m": "mm"})
    with pytest.raises(ValueError, match=r"rod_position_m.*'m'.*'mm'"):
        plot_overlay(ref, other, tmp_path / "o.png", ["rod_position_m"])
    with pytest.raises(ValueError, match="unknown signal 'motor_current_a'"):
        plot_overlay(ref, other, tmp_path / "o.png", ["motor_current_a"])


def test_figures_are_returned_and_saved_only_when_asked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = make()
    fig = plot_results(r)
    assert isinstance(fig, Figure) and len(fig.get_axes()) == 3
    fig = r.plot(["rod_position_m", "motor_current_a"])
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["rod_position_m [m]", "motor_current_a [A]"]
    assert isinstance(plot_overlay(r, make(scale=0.9), signals=["rod_position_m"]), Figure)
    assert list(tmp_path.iterdir()) == []  # nothing written without a path
    with pytest.raises(ValueError, match="did you mean 'rod_position_m'"):
        r.plot("rod_positon_m")


def test_the_suffix_chooses_the_format(tmp_path):
    r = make()
    r.plot(path=tmp_path / "a.svg")
    r.plot(path=tmp_path / "a.pdf")
    r.plot("rod_position_m", path=tmp_path / "a.png")
    svg = (tmp_path / "a.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert (tmp_path / "a.pdf").read_bytes()[:5] == b"%PDF-"
    check_png(tmp_path / "a.png", panels=1)
    with pytest.raises(ValueError, match=r"unsupported suffix '\.jpg'; allowed: \.png, \.svg, \.pdf"):
        r.plot(path=tmp_path / "a.jpg")
    assert not (tmp_path / "a.jpg").exists()
