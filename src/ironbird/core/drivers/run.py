"""The loops over the step: a whole scenario (``run``), n held steps (``step_n``), and a run that
records nothing (``run_silent``).  Each is one compiled call; nothing is allocated.  The
non-finite guard (``core.step.guard``) follows every recorded step of ``run`` and every call of
``step_n`` (one real-time frame)."""

from ironbird.core import layout as L
from ironbird.core.jit import kernel
from ironbird.core.step import energy_outputs, guard, step


@kernel
def run(x, ks, inputs, c, fl, out):
    """Whole scenario inside compiled code: row k of ``inputs`` drives step k; row k of ``out``
    records the signals of step k (states and energies at the start of the step)."""
    for k in range(inputs.shape[0]):
        energy_outputs(x, c, fl, out[k])
        th0 = x[L.S_THETA_M]
        b0 = x[L.S_BETA_S]
        xs0 = x[L.S_XS]
        step(x, ks, inputs[k], c, fl, out[k])
        guard(x, ks, out[k], c, th0, b0, xs0)


@kernel
def step_n(x, ks, u, c, fl, y, n):
    """Advance n steps with the same (held) input vector u.  y holds the signals of the last
    step, its energy entries those after it."""
    th0 = x[L.S_THETA_M]
    b0 = x[L.S_BETA_S]
    xs0 = x[L.S_XS]
    for _ in range(n):
        step(x, ks, u, c, fl, y)
    energy_outputs(x, c, fl, y)
    guard(x, ks, y, c, th0, b0, xs0)


@kernel
def run_silent(x, ks, inputs, c, fl, y):
    """Like ``run`` but without recording: y receives each step's outputs in turn (benchmarks,
    batch runs that only need the final state)."""
    for k in range(inputs.shape[0]):
        step(x, ks, inputs[k], c, fl, y)
