"""A simple aerodynamic hinge-moment model of each control surface (the virtual flight peer's loads).

Hinge moment of a surface of area S and chord c at dynamic pressure q = rho V^2 / 2:

    H = q S c (Ch_delta (delta - delta_0) + Ch_alpha alpha)

with delta the surface deflection (the angle the server returns; delta_0 the angle at the
actuator's neutral rod position), alpha the angle of attack (gusts included) and the hinge-moment
coefficients Ch_delta, Ch_alpha per radian.  Sign convention of the EMA model: a positive hinge
moment opposes positive deflection, so an aerodynamically restoring surface has Ch_delta > 0.
Linear, quasi-steady: no Mach, no stall, no unsteady lag -- loads of the right size and shape for
exercising the actuators, not a flight-mechanics model.

The surfaces of a rig are recognised by the start of their names (``aileron``, ``spoiler``,
``flap``, ``winglet``, ``wingtip``, ...); anything else gets ``generic``.  Servos get a load force
``F = F_max (q / q_ref) u`` with u their deflection relative to the stroke amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SurfaceAero:
    area_m2: float
    chord_m: float
    ch_delta_per_rad: float
    ch_alpha_per_rad: float


# regional turboprop class (wing area ~61 m^2); per actuated surface segment
SURFACES = {
    "aileron": SurfaceAero(0.90, 0.36, 0.80, 0.30),
    "spoiler": SurfaceAero(0.55, 0.30, 0.70, 0.10),
    "flap": SurfaceAero(1.60, 0.55, 0.50, 0.10),
    "winglet": SurfaceAero(0.30, 0.25, 0.60, 0.20),
    "wingtip": SurfaceAero(0.50, 0.40, 0.55, 0.25),
    "generic": SurfaceAero(0.70, 0.35, 0.60, 0.20),
}
Q_REF_PA = 6600.0  # servo loads are scaled by q / Q_REF_PA


def surface_kind(name: str) -> str:
    n = name.lower()
    for kind in ("aileron", "spoiler", "flap", "winglet", "wingtip"):
        if n.startswith(kind):
            return kind
    return "generic"


def surface_for(name: str) -> SurfaceAero:
    return SURFACES[surface_kind(name)]


def dynamic_pressure(rho_kg_m3, airspeed_m_s):
    return 0.5 * rho_kg_m3 * airspeed_m_s * airspeed_m_s


class HingeMoments:
    """Vectorised hinge moments of a list of surfaces (one numpy call per frame)."""

    def __init__(self, names):
        surf = [surface_for(n) for n in names]
        self.names = list(names)
        self.k = np.array([s.area_m2 * s.chord_m for s in surf])
        self.ch_d = np.array([s.ch_delta_per_rad for s in surf])
        self.ch_a = np.array([s.ch_alpha_per_rad for s in surf])

    def __call__(self, q_pa, delta_rad, alpha_rad, out=None):
        return np.multiply(q_pa * self.k, self.ch_d * delta_rad + self.ch_a * alpha_rad, out=out)
