"""ironbird: real-time simulator of aircraft flight-control electromechanical actuators.

``ironbird.simulate(scenario, params=None, level="full") -> Results`` and ``ironbird.Model`` are
the entry points (imported lazily, so that ``import ironbird`` does not load Numba).
"""

from ironbird._version import __version__

__all__ = ["Model", "simulate", "__version__"]


def __getattr__(name):
    if name in ("Model", "simulate"):
        from ironbird.sim import model, simulate
        return model.Model if name == "Model" else simulate.simulate
    raise AttributeError(f"module 'ironbird' has no attribute {name!r}")
