"""Fixtures of the campaign tests."""

from __future__ import annotations

import pytest
from campaign_helpers import TINY, write_spec


@pytest.fixture(scope="session")
def tiny_reference(tmp_path_factory):
    """The tiny campaign, run once in this process: (spec path, output folder, summary)."""
    from ironbird.campaign import load_spec, run_campaign

    folder = tmp_path_factory.mktemp("tiny_reference")
    spec_path = write_spec(folder, TINY.read_text())
    spec = load_spec(spec_path, output_dir=folder / "dataset")
    summary = run_campaign(spec, workers=0, progress=False)
    return spec_path, folder / "dataset", summary
