"""The position-loop time constant over the phases of the sampling (issue "Credible physics", 5).

A step arriving between FCC setpoint samples (200 Hz) waits for the next one and then for the
next position-loop sample (500 Hz): a pure wait d, uniform over the setpoint period T_sp, shifts
the 63 % time by d.  So the loop alone (stepped on a sample instant) is the fastest phase, the
mean over phases is about T_sp / 2 slower, and the spread is at most T_sp + T_pos.
"""

import numpy as np
import pytest

from ironbird.analysis.dynamics import dynamics_report, phase_time_constants
from ironbird.params import load_params

PS = load_params()


@pytest.fixture(scope="module")
def taus():
    return phase_time_constants(PS)


def test_one_value_per_step_of_the_common_sampling_period(taus):
    f = PS["controller.step_rate_hz"]
    n = np.lcm.reduce(
        [
            round(f / PS[k])
            for k in (
                "controller.setpoint_rate_hz",
                "controller.position_loop_rate_hz",
                "controller.speed_loop_rate_hz",
            )
        ]
    )
    assert taus.size == n == 120


def test_the_loop_alone_is_the_fastest_phase_and_the_wait_bounds_the_spread(taus):
    t_sp = 1.0 / PS["controller.setpoint_rate_hz"]
    t_pos = 1.0 / PS["controller.position_loop_rate_hz"]
    assert taus[0] == pytest.approx(taus.min(), abs=1e-9)
    assert taus.max() - taus.min() <= t_sp + t_pos
    assert 0.8 * t_sp / 2 <= taus.mean() - taus[0] <= t_sp / 2 + t_pos / 2


def test_report_gives_the_loop_alone_and_the_phase_statistics(taus):
    rep = dynamics_report(PS)
    ph = rep["tau_position_phases_s"]
    assert rep["tau_position_s"] == taus[0]
    assert (ph["mean"], ph["min"], ph["max"], ph["phases"]) == (
        pytest.approx(taus.mean()),
        taus.min(),
        taus.max(),
        taus.size,
    )
    assert rep["rows"][3]["seconds"] == rep["tau_position_s"]  # Table 2's base: the loop alone
