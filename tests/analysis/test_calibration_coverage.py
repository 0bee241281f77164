"""Coverage of the calibration's 95 % intervals on 100 noisy synthetic records with known truth.

Each record is the real-time model's current_loop (10 ms, the cheapest stage) with the sensor
chain's PRBS noise on (+-2 LSB on every ADC, a different well-mixed 31-bit seed per record) and
12-bit quantisation; the truth is the reference motor. Each fit starts from the four electrical
parameters perturbed by a random factor in [0.9, 1.1] (the inverter's dead time and device drop at
their true values, not fitted) and knows nothing of the record's noise sequence; each record's
bootstrap draws its own replicates (``seed=k``: records sharing one set of 50 replicate seeds are
not independent trials, and one unlucky set made every interval of the old test too wide alike).
Over the records, the 95 % interval of every identifiable parameter must contain the truth in
90-99 % of the cases (100 records: a count of 90 ... 99).

Measured (``pytest -s`` prints the figures): 98, 91, 97, 97 of 100 for R, L_d, L_q, psi (the
Jacobian interval: 54, 47, 48, 65), error sd 0.92, 3.41, 0.23, 0.082 % against the interval's
half-width / 1.96 of 1.04, 3.20, 0.24, 0.084 %; on another set of 100 records (``noise_seeds(100,
seed=78)``) 91, 94, 92, 93.  The old interval (+-1.96 standard deviations of the noise bootstrap,
one shared replicate set) covered R in 100 of 100: the PRBS noise has heavy tails (a register
that runs long acts as an offset), which inflate a standard deviation; the interval is now the
basic bootstrap's percentiles.  The Jacobian interval of the former calibrate is counted beside
it and must fall short, which is what the bootstrap fixes.
"""

import numpy as np
import pytest

from ironbird.analysis.calibration import fit_stage
from ironbird.analysis.calibration.fit import noise_seeds
from ironbird.params import load_params
from ironbird.sim.simulate import simulate

TRUE = load_params()
NAMES = ("motor.resistance_ohm", "motor.d_inductance_h", "motor.q_inductance_h", "motor.flux_linkage_wb")
N_RECORDS = 100


@pytest.mark.slow
def test_95_percent_intervals_cover_the_truth_in_90_to_99_percent_of_records():
    rng = np.random.default_rng(1)
    hits = dict.fromkeys(NAMES, 0)
    hits_jac = dict.fromkeys(NAMES, 0)
    verdicts = {n: set() for n in NAMES}
    errors = {n: [] for n in NAMES}
    for k, seed in enumerate(noise_seeds(N_RECORDS, seed=77)):
        rec = simulate(
            "current_loop", TRUE.with_overrides(["sensors.noise_enabled=true", f"sensors.noise_seed={seed}"])
        )
        start = TRUE.with_overrides([f"{n}={float(TRUE[n] * rng.uniform(0.9, 1.1))!r}" for n in NAMES])
        rep, _ = fit_stage(
            "electrical", [("current_loop", rec)], start, parameters=NAMES, n_boot=200, n_noise=100, seed=k
        )
        for p in rep["parameters"]:
            truth = TRUE[p["name"]]
            verdicts[p["name"]].add(p["verdict"])
            assert p["fitted"]
            hits[p["name"]] += p["ci95_low"] <= truth <= p["ci95_high"]
            lo, hi = p["ci95_jacobian"]
            hits_jac[p["name"]] += lo <= truth <= hi
            errors[p["name"]].append(p["value"] / truth - 1.0)
    summary = {
        n: f"{hits[n]}/{N_RECORDS} (Jacobian {hits_jac[n]}), error sd {100 * np.std(errors[n]):.3g} %"
        for n in NAMES
    }
    print("coverage of the 95 % intervals:", summary)  # pytest -s shows the figures
    for n in NAMES:
        assert verdicts[n] <= {"identifiable", "weakly"}, (n, verdicts[n])
        assert 0.90 * N_RECORDS <= hits[n] <= 0.99 * N_RECORDS, summary
    # the Jacobian interval of the old calibrate is too narrow here (what the bootstrap fixes)
    assert min(hits_jac.values()) < 0.90 * N_RECORDS, summary
