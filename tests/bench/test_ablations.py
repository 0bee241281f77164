"""The section-4 ablation kernels of ``ironbird bench`` compute what the model computes."""

import numpy as np

from ironbird.bench.ablations import (
    N_TRACE,
    TR_ETAD,
    TR_ETAI,
    TR_EXTRA,
    TR_OMEGA,
    TR_TA,
    TR_TDS,
    friction_trace_compare,
    karnopp_masked,
)
from ironbird.core.physics.friction import karnopp


def test_masked_friction_equals_nested_if():
    rng = np.random.default_rng(3)
    n = 20000
    tr = np.zeros((n, N_TRACE))
    tr[:, TR_OMEGA] = rng.choice([-1.0, 1.0], n) * rng.choice([0.0, 0.3, 0.99, 1.0, 5.0, 300.0], n)
    tr[:, TR_TA] = rng.normal(0, 0.4, n)
    tr[:, TR_TDS] = rng.normal(0, 0.6, n)
    tr[:, TR_EXTRA] = rng.choice([0.0, 5.0], n)
    tr[:, TR_ETAD] = 0.9
    tr[:, TR_ETAI] = 0.8
    for ld in (True, False):
        assert friction_trace_compare(tr, 1.0, 0.05, 0.08, 1.2, ld) == 0
    r = tr[7]
    assert karnopp_masked(r[0], r[1], r[2], 1.0, 0.9, 0.8, 0.05, 0.08, 1.2, 0.0, True) == karnopp(
        r[0], r[1], r[2], 1.0, 0.9, 0.8, 0.05, 0.08, 1.2, 0.0, True
    )
