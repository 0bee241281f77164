"""ironbird: real-time simulator of aircraft flight-control electromechanical actuators.

The public API, in one namespace (``import ironbird as ib``)::

    ib.simulate(scenario, params=None, level="full") -> Results   # the real-time model, offline
    ib.Model(level="full", params=None)                            # stepping API: step_n(n)
    ib.simulate_hifi(scenario, params=None) -> Results             # the high-fidelity reference
    ib.load_params(path=None, overrides=()) -> ParameterSet        # None: the shipped reference set
    ib.load_scenario(name_or_path) -> Scenario                     # built-in name or .toml file
    ib.Results                                                     # time_s, named signals, units
    ib.LEVELS, ib.get_level(name) -> Level                         # the fidelity levels V1 ... V22
    ib.validate(scenarios=None, params=None) -> dict               # real-time vs high fidelity
    ib.calibrate(data, stages=..., params=None, out=None) -> dict  # fit parameters to records
    ib.load_campaign(path) -> CampaignData                         # a PHM campaign dataset
    ib.run_campaign(spec) -> dict                                  # run a campaign spec
    ib.write_results(results, path)                                # Parquet, CSV or MATLAB .mat
    ib.InputError, ib.InputErrors                                  # bad input, naming key and range

Every name is imported on first use (``__getattr__``), so that ``import ironbird`` loads neither
NumPy nor Numba; the real homes of the names are listed in ``_LAZY``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ironbird._version import __version__

if TYPE_CHECKING:  # for type checkers and documentation tools: at run time loaded by __getattr__
    from ironbird.analysis.calibration import calibrate
    from ironbird.analysis.validate import run_validation as validate
    from ironbird.campaign.dataset import CampaignData
    from ironbird.campaign.dataset import load as load_campaign
    from ironbird.campaign.execute import run_campaign
    from ironbird.errors import InputError, InputErrors
    from ironbird.hifi.model import simulate_hifi
    from ironbird.io.writers import write_results
    from ironbird.params.loader import load_params
    from ironbird.params.paramset import ParameterSet
    from ironbird.results import Results
    from ironbird.scenarios.scenario import Scenario, load_scenario
    from ironbird.sim.levels import LEVELS, Level, get_level
    from ironbird.sim.model import Model
    from ironbird.sim.simulate import simulate, simulate_stream

#: public name -> (module, attribute) it is loaded from on first use
_LAZY: dict[str, tuple[str, str]] = {
    "simulate": ("ironbird.sim.simulate", "simulate"),
    "simulate_stream": ("ironbird.sim.simulate", "simulate_stream"),
    "Model": ("ironbird.sim.model", "Model"),
    "LEVELS": ("ironbird.sim.levels", "LEVELS"),
    "Level": ("ironbird.sim.levels", "Level"),
    "get_level": ("ironbird.sim.levels", "get_level"),
    "Results": ("ironbird.results", "Results"),
    "load_params": ("ironbird.params.loader", "load_params"),
    "ParameterSet": ("ironbird.params.paramset", "ParameterSet"),
    "load_scenario": ("ironbird.scenarios.scenario", "load_scenario"),
    "Scenario": ("ironbird.scenarios.scenario", "Scenario"),
    "simulate_hifi": ("ironbird.hifi.model", "simulate_hifi"),
    "validate": ("ironbird.analysis.validate", "run_validation"),
    "calibrate": ("ironbird.analysis.calibration", "calibrate"),
    "load_campaign": ("ironbird.campaign.dataset", "load"),
    "CampaignData": ("ironbird.campaign.dataset", "CampaignData"),
    "run_campaign": ("ironbird.campaign.execute", "run_campaign"),
    "write_results": ("ironbird.io.writers", "write_results"),
    "InputError": ("ironbird.errors", "InputError"),
    "InputErrors": ("ironbird.errors", "InputErrors"),
}

# the same names, spelled out for linters and documentation tools (tests/docs/test_public_api.py)
__all__ = [
    "LEVELS",
    "CampaignData",
    "InputError",
    "InputErrors",
    "Level",
    "Model",
    "ParameterSet",
    "Results",
    "Scenario",
    "__version__",
    "calibrate",
    "get_level",
    "load_campaign",
    "load_params",
    "load_scenario",
    "run_campaign",
    "simulate",
    "simulate_hifi",
    "simulate_stream",
    "validate",
    "write_results",
]


def __getattr__(name: str) -> Any:
    """Load a public name from its module on first use and keep it in the namespace."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'ironbird' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names (``dir(ironbird)`` and tab completion list the lazy ones too)."""
    return sorted(set(globals()) | set(__all__))
