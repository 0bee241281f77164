"""The model: one actuator with preallocated state, input and output arrays and named views,
advanced by the compiled step (``step_n``, ``run``) for real-time use.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from ironbird.core import layout as L
from ironbird.core.drivers import run as D
from ironbird.core.physics.kinematics import rod_position_poly
from ironbird.core.step import stored_energy
from ironbird.sim.coefficients import FAULT_MAPS, build_coefficients
from ironbird.sim.design import exact_rod_position
from ironbird.sim.levels import get_level

if TYPE_CHECKING:
    from ironbird.params import ParameterSet


class NamedView:
    """Named access to a preallocated float array: ``view["i_q"]``, ``view["i_q"] = 1.0``."""

    __slots__ = ("_index", "array", "units")

    def __init__(self, array: np.ndarray, names: Iterable[str], units: Iterable[str]) -> None:
        self.array = array
        self._index = {n: i for i, n in enumerate(names)}
        self.units = dict(zip(names, units))

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            from ironbird.errors import close_match

            hint = close_match(name, self._index)
            raise KeyError(
                f"unknown signal {name!r}" + (f"; did you mean {hint!r}?" if hint else "")
            ) from None

    def __getitem__(self, name: str) -> float:
        return float(self.array[self.index(name)])

    def __setitem__(self, name: str, value: float) -> None:
        self.array[self.index(name)] = value

    def names(self) -> tuple[str, ...]:
        return tuple(self._index)


# ---- the model -------------------------------------------------------------------------------------------
class Model:
    """One actuator with preallocated arrays, advanced by the compiled step.

    >>> m = Model(level="full")
    >>> m.inputs["position_cmd_m"] = 0.001
    >>> m.step_n(240)                      # 20 ms inside compiled code
    >>> m.outputs["rod_position_m"]         # doctest: +SKIP
    """

    def __init__(
        self,
        params: ParameterSet | None = None,
        level: str = "full",
        rod_position_m: float = 0.0,
        fault_maps: Iterable[str] = FAULT_MAPS,
    ) -> None:
        from ironbird.params import load_params

        self.params = params if params is not None else load_params()
        self.level = get_level(level)
        self.coefficients = build_coefficients(self.params, self.level, fault_maps)
        self.flags = np.array(self.level.flags, dtype=np.int64)
        self.x = np.zeros(L.N_STATES)
        self.ks = np.zeros(L.N_KSTATES, dtype=np.int64)
        self.u = np.zeros(L.N_INPUTS)
        self.y = np.zeros(L.N_OUTPUTS)
        self.inputs = NamedView(self.u, L.INPUT_NAMES, L.INPUT_UNITS)
        self.outputs = NamedView(self.y, L.OUTPUT_NAMES, L.OUTPUT_UNITS)
        self.state = NamedView(self.x, L.STATE_NAMES, L.STATE_UNITS)
        self.reset(rod_position_m)

    @property
    def step_rate_hz(self) -> float:
        """The fixed step rate [Hz] of the compiled model (12 kHz for the shipped sets)."""
        return 1.0 / self.coefficients[L.C_DT]

    def reset(self, rod_position_m: float = 0.0) -> None:
        """At rest at ``rod_position_m`` with the surface in equilibrium, brake released."""
        c = self.coefficients
        self.x[:] = 0.0
        self.ks[:] = 0
        self.ks[L.K_PRBS] = int(self.params["sensors.noise_seed"])
        beta = self._surface_angle_for(rod_position_m)
        self.x[L.S_THETA_M] = rod_position_m / c[L.C_LEADK]
        self.x[L.S_BETA_S] = beta
        self.x[L.S_XS] = rod_position_m
        self.x[L.S_POS_SP] = rod_position_m
        self.x[L.S_BACKLASH] = self.params["kinematics.rod_end_backlash_m"]
        self.x[L.S_EL_PREV] = 0.0  # at rest: the attachment is unloaded
        t_amb = self.params["thermal.ambient_temperature_k"]
        for s in (L.S_TW, L.S_TH, L.S_TP, L.S_TM, L.S_TS):
            self.x[s] = t_amb
        # the lubricant viscosity ratio at the screw temperature (core.physics.thermal)
        self.x[L.S_VISC] = math.exp(
            -self.params["thermal.lubricant_viscosity_coefficient_per_k"]
            * (t_amb - self.params["thermal.reference_temperature_k"])
        )
        self.u[:] = 0.0
        self.u[L.IN_POSITION_CMD] = rod_position_m
        for name, value in L.INPUT_DEFAULTS.items():
            self.u[L.INPUT_NAMES.index(name)] = value
        for name, value in self.level.fault_inputs:
            self.u[L.INPUT_NAMES.index(name)] = value
        self.x[L.S_U0 : L.S_U0 + L.N_INPUTS] = self.u
        self.y[:] = 0.0

    def _surface_angle_for(self, x_r: float) -> float:
        c = self.coefficients
        lo, hi = (
            self.params["kinematics.min_surface_angle_rad"],
            self.params["kinematics.max_surface_angle_rad"],
        )
        if self.level.flags[L.F_POLY]:

            def f(b: float) -> float:
                return float(rod_position_poly(b, c[L.C_P1], c[L.C_P2], c[L.C_P3], c[L.C_P4]) - x_r)
        else:

            def f(b: float) -> float:
                return float(exact_rod_position(b, c[L.C_ES], c[L.C_RS], c[L.C_BETA0])[0]) - x_r

        if f(lo) * f(hi) > 0:
            raise ValueError(f"initial rod position {x_r!r} m is outside the linkage range")
        return brentq(f, lo, hi, xtol=1e-15)

    def step_n(self, n: int) -> None:
        """Advance n steps (n/12000 s) inside compiled code with the current inputs held."""
        D.step_n(self.x, self.ks, self.u, self.coefficients, self.flags, self.y, int(n))

    def run(self, inputs: np.ndarray) -> np.ndarray:
        """Run one step per row of ``inputs`` (n, N_INPUTS); returns the (n, N_OUTPUTS) record."""
        out = np.empty((inputs.shape[0], L.N_OUTPUTS))
        D.run(
            self.x,
            self.ks,
            np.ascontiguousarray(inputs, dtype=np.float64),
            self.coefficients,
            self.flags,
            out,
        )
        return out

    def stored_energy(self) -> float:
        """Energy stored in the present state [J]: kinetic, magnetic, elastic, cogging potential."""
        return float(stored_energy(self.x, self.coefficients, self.flags))

    def status_counts(self) -> dict[str, int]:
        """Event counters of the run (steps, rejected inputs, saturations, contacts)."""
        return {
            n: int(self.ks[i])
            for i, n in enumerate(L.KSTATE_NAMES)
            if n != "prbs" and not n.endswith("_countdown")
        }

    def energy_breakdown(self) -> dict[str, float]:
        """The energy integrators since the last reset [J], by state name (DC input, each loss, load work)."""
        return {n: float(self.x[i]) for i, n in enumerate(L.STATE_NAMES) if L.S_E_DC <= i <= L.S_E_LOAD}
