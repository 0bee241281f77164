"""Data campaigns for prognostics and health management (PHM): many labelled runs.

A campaign spec (TOML, ``docs/campaign.md``) names scenarios, fault classes (the seven failure
modes and healthy) with grids or sampled distributions of severity, onset time and wear rate,
seeded parameter dispersions, load modifiers, the signals to record and their rate.  The runs are
simulated in batches (:mod:`ironbird.sim.batch`) on local processes or a Dask cluster and written
as a Parquet dataset partitioned by fault type, one file per run, with ground-truth labels::

    from ironbird.campaign import load_spec, run_campaign, load

    summary = run_campaign("examples/campaigns/balanced.toml", workers=2)
    records, runs = load(summary["output"])      # pandas DataFrames
    records.groupby("fault").label_severity.max()

Modules: :mod:`~ironbird.campaign.spec` (format, validation), :mod:`~ironbird.campaign.plan`
(the deterministic run list), :mod:`~ironbird.campaign.schedule` (frame inputs and labels),
:mod:`~ironbird.campaign.dataset` (files, resume scan, manifest, loader),
:mod:`~ironbird.campaign.execute` (tasks and executors), :mod:`~ironbird.campaign.progress`,
:mod:`~ironbird.campaign.cli` (``ironbird campaign``).
"""

import importlib

_EXPORTS = {"CampaignData": "dataset", "load": "dataset", "run_campaign": "execute",
            "Run": "plan", "plan": "plan", "FAULT_TYPES": "spec", "CampaignSpec": "spec",
            "load_spec": "spec", "parse_spec": "spec"}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    """The names above, imported on first use, so that the spec parser
    (``ironbird.campaign.spec``) does not load the compiled model."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"ironbird.campaign.{_EXPORTS[name]}"), name)
        globals()[name] = value   # also over a submodule of the same name (plan)
        return value
    raise AttributeError(f"module 'ironbird.campaign' has no attribute {name!r}")
