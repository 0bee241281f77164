"""The loops over the step: a whole scenario (``run``), n held steps (``step_n``), and a run that
records nothing (``run_silent``).  Each is one compiled call; nothing is allocated."""

from ironbird.core.jit import kernel
from ironbird.core.step import energy_outputs, step


@kernel
def run(x, ks, inputs, c, fl, out):
    """Whole scenario inside compiled code: row k of ``inputs`` drives step k; row k of ``out``
    records the signals of step k (states and energies at the start of the step)."""
    for k in range(inputs.shape[0]):
        energy_outputs(x, c, fl, out[k])
        step(x, ks, inputs[k], c, fl, out[k])


@kernel
def step_n(x, ks, u, c, fl, y, n):
    """Advance n steps with the same (held) input vector u.  y holds the signals of the last
    step, its energy entries those after it."""
    for _ in range(n):
        step(x, ks, u, c, fl, y)
    energy_outputs(x, c, fl, y)


@kernel
def run_silent(x, ks, inputs, c, fl, y):
    """Like ``run`` but without recording: y receives each step's outputs in turn (benchmarks,
    batch runs that only need the final state)."""
    for k in range(inputs.shape[0]):
        step(x, ks, inputs[k], c, fl, y)
