"""ironbird: real-time simulator of aircraft flight-control electromechanical actuators.

``ironbird.simulate(scenario, params=None, level="full") -> Results`` and ``ironbird.Model`` are
the entry points (imported lazily, so that ``import ironbird`` does not load Numba).
"""

from typing import TYPE_CHECKING, Any

from ironbird._version import __version__

if TYPE_CHECKING:  # for type checkers only: at run time both are loaded lazily by __getattr__
    from ironbird.sim.model import Model
    from ironbird.sim.simulate import simulate

__all__ = ["Model", "__version__", "simulate"]


def __getattr__(name: str) -> Any:
    if name in ("Model", "simulate"):
        from ironbird.sim import model, simulate

        return model.Model if name == "Model" else simulate.simulate
    raise AttributeError(f"module 'ironbird' has no attribute {name!r}")
