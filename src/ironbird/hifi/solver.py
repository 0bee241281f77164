"""Piecewise integration between the EACU sample instants (every 1/12000 s).

The controller output is a zero-order hold, so the right-hand side is smooth inside each
current-loop period and jumps at its ends: the integration must restart at every sample instant
(120 000 restarts for the 10 s flight profile).  Measured on this model (reference parameters,
rtol = 1e-6, first 80 ms of speed_loop -- acceleration at the current limit --, 2 cores, warm;
``tools/hifi_solver_methods.py`` and a rtol = 1e-9 Radau run as the accuracy reference):

======================  ===========  =====================  ===================
method                  ms / period  max |speed error|      max |i_q error|
======================  ===========  =====================  ===================
ZohRadau (adopted)      1.9          1.6e-7 rad/s           1.1e-7 A
Radau, fresh per period 1.9          (same as ZohRadau)
BDF, fresh per period   2.0          4.8e-3 rad/s           8.8e-3 A
LSODA, fresh per period 0.39         2.3e-3 rad/s           5.8e-3 A
======================  ===========  =====================  ===================

(at rest, position_loop first 80 ms: ZohRadau 0.39, fresh Radau 0.51, BDF 0.81, LSODA 0.36.)
LSODA is fastest but, like BDF, restarts its multistep history at order 1 every period, and at
the same tolerance it is four orders of magnitude less accurate than Radau IIA (order 5,
L-stable, one-step); reaching Radau's accuracy with it would need a far tighter rtol.  Radau is
the reference integrator.  ``ZohRadau`` keeps one scipy ``Radau`` stepper across the periods:
being one-step, Radau carries no history but its step size, Jacobian and a Newton predictor, so a
restart at a discontinuity only needs a fresh f(t, y) and a dropped predictor; the warm step size
and Jacobian are reused (the held voltages enter the right-hand side additively).  That saves
the start-up of a fresh solver (20-25 % when the actuator is quiet, nothing in dynamic phases,
where the step count dominates; scipy's Python overhead is ~0.3 ms per step).

The right-hand side and a finite-difference Jacobian are single compiled (numba) calls.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import Radau, solve_ivp

from ironbird.hifi import layout as H
from ironbird.hifi.rhs import jacobian, rhs


class ZohRadau:
    """A persistent Radau stepper advanced period by period with held inputs ``q``."""

    def __init__(self, y0, c, h, q, rtol, atol_scaled, first_step=1e-6):
        self.c, self.h, self.q = c, h, q
        self.scale = np.asarray(H.Y_SCALES, dtype=np.float64)
        fun = lambda t, y: rhs(y, c, h, q)  # noqa: E731
        jac = lambda t, y: jacobian(y, c, h, q, self.scale)  # noqa: E731
        self.fun = fun
        self.solver = Radau(
            fun,
            0.0,
            np.array(y0, dtype=np.float64),
            np.inf,
            rtol=rtol,
            atol=atol_scaled,
            jac=jac,
            first_step=first_step,
        )
        self.steps = 0

    @property
    def y(self) -> np.ndarray:
        return self.solver.y

    def set_state(self, y) -> None:
        """Replace the state at the current time (a constraint applied at a sample instant)."""
        s = self.solver
        s.y = np.array(y, dtype=np.float64)

    def advance(self, t1: float) -> int:
        """Integrate to t1 with the current held inputs; returns the accepted steps."""
        s = self.solver
        s.t_bound = t1
        s.status = "running"
        s.f = self.fun(s.t, s.y)  # the right-hand side jumped at the sample instant
        s.sol = None  # no Newton predictor across the discontinuity
        n = 0
        while s.t < t1:
            s.step()
            n += 1
            if s.status == "failed":
                raise RuntimeError(
                    f"hifi solver failed at t = {s.t:.9g} s (step size "
                    f"{s.h_abs:.3g} s); loosen hifi.rtol/atol or check parameters"
                )
        s.t = t1
        self.steps += n
        return n


class FreshSolveIvp:
    """A fresh ``solve_ivp`` per period (for the method comparison only)."""

    def __init__(self, y0, c, h, q, rtol, atol_scaled, method="Radau"):
        self.c, self.h, self.q = c, h, q
        self.scale = np.asarray(H.Y_SCALES, dtype=np.float64)
        self._y = np.array(y0, dtype=np.float64)
        self.t = 0.0
        self.method, self.rtol, self.atol = method, rtol, atol_scaled
        self.steps = 0
        self.h_last = None

    @property
    def y(self):
        return self._y

    def set_state(self, y):
        self._y = np.array(y, dtype=np.float64)

    def advance(self, t1):
        c, h, q, sc = self.c, self.h, self.q, self.scale
        kw = {}
        if self.method in ("Radau", "BDF"):
            kw["jac"] = lambda t, y: jacobian(y, c, h, q, sc)
        if self.h_last is not None:
            kw["first_step"] = min(self.h_last, t1 - self.t)
        sol = solve_ivp(
            lambda t, y: rhs(y, c, h, q),
            (self.t, t1),
            self._y,
            method=self.method,
            rtol=self.rtol,
            atol=self.atol,
            **kw,
        )
        if not sol.success:
            raise RuntimeError(sol.message)
        self._y = sol.y[:, -1].copy()
        if sol.t.size > 1:
            self.h_last = float(sol.t[-1] - sol.t[-2])
        self.t = t1
        n = sol.t.size - 1
        self.steps += n
        return n
