"""The demo report maps rod commands to surface angles through a cubic fit of the recorded pairs:
exact on a cubic linkage, and without numpy's RankWarning when a unit held only a few positions
(a short demo: np.polyfit of degree 3 on three distinct positions is rank-deficient)."""

import warnings

import numpy as np
import pytest

from ironbird.link.report import command_angle


def _linkage(x):
    return 12.0 * x - 300.0 * x**2 + 4.0e4 * x**3  # rad, x in m (a cubic, like eq. 5)


@pytest.mark.parametrize("stroke_m", [0.017, 0.002, 1e-5])
def test_cubic_fit_is_exact_and_silent(stroke_m):
    rod = np.linspace(-stroke_m, stroke_m, 2000)
    cmd = np.linspace(-0.8 * stroke_m, 0.8 * stroke_m, 50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RankWarning fails the test
        got = command_angle(cmd, rod, _linkage(rod))
    np.testing.assert_allclose(got, _linkage(cmd), rtol=1e-9, atol=1e-15)


def test_few_distinct_positions_lower_the_degree():
    # the cause of the demo's warning, shown with the fit it replaced
    with (
        warnings.catch_warnings(),
        # numpy >= 2: numpy.exceptions.RankWarning; numpy 1.x (the lowest pass): numpy.RankWarning
        pytest.raises(getattr(np.exceptions, "RankWarning", None) or getattr(np, "RankWarning")),  # noqa: B009
    ):
        warnings.simplefilter("error")
        np.polyfit(np.repeat([0.0, 0.001, 0.002], 100), np.repeat([0.0, 0.01, 0.02], 100), 3)
    rod = np.repeat([0.0, 0.001, 0.002], 100)  # a unit that sat at three positions
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = command_angle(np.array([0.0005]), rod, 10.0 * rod)
    assert got[0] == pytest.approx(0.005, rel=1e-9)
