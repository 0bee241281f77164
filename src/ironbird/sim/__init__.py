"""The simulation stage: levels, coefficient packing, the model, ``simulate`` and batch runs.

Data flows one way: a validated parameter set and a level are packed into flat arrays
(``coefficients``), a ``Model`` owns them and advances them with the kernels of ``ironbird.core``,
``simulate`` runs a scenario and returns ``Results``; ``batch`` and ``lanes`` record many runs at
once for campaigns.  Submodules are imported on demand so that ``import ironbird.sim.levels`` does
not load Numba.
"""
