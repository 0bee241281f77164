"""Lumped thermal network (winding, housing, PDU) -- the real-time network of
``ironbird.core.physics.thermal`` -- here with feedback: the winding temperature sets the copper
resistance (``ironbird.hifi.motor.winding_resistance``)."""

from ironbird.core.physics.thermal import thermal_derivatives

__all__ = ["thermal_derivatives"]
