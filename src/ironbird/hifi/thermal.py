"""Lumped thermal network (winding, housing, PDU, rotor magnets, ball screw) -- the real-time
network of ``ironbird.core.physics.thermal`` -- and its feedback in the hifi model: the winding
temperature sets the copper resistance (``ironbird.hifi.motor.winding_resistance``), the magnet
temperature the flux linkage, the screw temperature the lubricant drags (``hifi.rhs``).

The real-time step integrates the viscosity ratio along the screw temperature (three flops per
step); the hifi model evaluates the law itself, so that the two agree only if both are right."""

import math

from ironbird.core.jit import python_error_kernel
from ironbird.core.physics.thermal import thermal_derivatives

__all__ = ["lubricant_viscosity_ratio", "thermal_derivatives"]


@python_error_kernel
def lubricant_viscosity_ratio(b, t_s, t_ref):
    """nu(T_s) / nu(T_ref) = exp(-b (T_s - T_ref)) (Reynolds' exponential law); 1 at b = 0."""
    return math.exp(-b * (t_s - t_ref))
