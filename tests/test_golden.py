"""Every fidelity level x every built-in scenario reproduces the recorded fingerprints.

The guard of refactorings that must not change a result (``tests/golden.py`` says how the
fingerprints are made and recorded)."""

import json

import numpy as np
import pytest

from golden import GOLDEN, environment_key, fingerprint

_DATA = json.loads(GOLDEN.read_text())
_SAME_ENV = _DATA["environment"] == environment_key()


@pytest.mark.parametrize("run", sorted(_DATA["runs"]))
def test_level_x_scenario_unchanged(run):
    level, scenario = run.split("/")
    want = _DATA["runs"][run]
    got = fingerprint(level, scenario)
    assert sorted(got["sums"]) == sorted(want["sums"]), "the set of output signals changed"
    if _SAME_ENV:
        assert got["sha256"] == want["sha256"], f"{run}: not bit-identical to the recorded run"
    else:  # another libm / compiler: the same physics to rounding
        for name, (s, s2) in want["sums"].items():
            np.testing.assert_allclose(
                got["sums"][name], [s, s2], rtol=1e-9, atol=1e-12, err_msg=f"{run}: {name}"
            )
