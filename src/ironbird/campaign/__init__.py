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

from ironbird.campaign.plan import Run, plan
from ironbird.campaign.spec import FAULT_TYPES, CampaignSpec, load_spec, parse_spec

_LAZY = {"CampaignData": "dataset", "load": "dataset", "run_campaign": "execute"}
__all__ = [
    "FAULT_TYPES",
    "CampaignData",
    "CampaignSpec",
    "Run",
    "load",
    "load_spec",
    "parse_spec",
    "plan",
    "run_campaign",
]


def __getattr__(name):
    """The dataset and executor names, imported on first use, so that the spec parser and the
    planner (``ironbird.campaign.spec``, ``.plan``) do not load the compiled model."""
    if name in _LAZY:
        value = getattr(importlib.import_module(f"ironbird.campaign.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ironbird.campaign' has no attribute {name!r}")
