"""Many actuators stepped in one compiled call.

The arrays of a batch are the per-actuator arrays of ``core.step`` stacked as rows (C order):
``X (n_act, N_STATES)``, ``KS (n_act, N_KSTATES)`` int64, ``U (n_act, N_INPUTS)``,
``C (n_act, N_COEFFS)``, ``FL (n_act, N_FLAGS)`` int64, ``Y (n_act, N_OUTPUTS)``.  Each row has its
own parameter set and fidelity level.  A row of a C-ordered 2-D array is a contiguous 1-D view, so
actuator a runs exactly the code ``Model.step_n`` runs and gives bit-identical results; nothing is
allocated.  A real-time frame is ``batch_step_n(..., 24)`` (2 ms at 12 kHz).
"""

from ironbird.core.drivers.run import step_n
from ironbird.core.jit import kernel


@kernel
def batch_step_n(X, KS, U, C, FL, Y, n):
    """Advance every actuator of the batch by n steps with its held input row."""
    for a in range(X.shape[0]):
        step_n(X[a], KS[a], U[a], C[a], FL[a], Y[a], n)
