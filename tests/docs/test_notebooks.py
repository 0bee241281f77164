"""The tutorials (docs/tutorials/*.ipynb) execute from top to bottom without an error.

Each notebook runs in a fresh folder on a Jupyter kernel of this interpreter (nbclient), so that
the tutorials cannot rot; the assertions inside them check what they show.  nbclient and ipykernel
are in the ``test`` extra; the lowest-versions pass (``make test-lowest``) installs the library's
lower bounds and pytest only, so the notebooks run in the newest pass (they test the tutorials,
not the library's lower bounds, which the rest of the suite covers there).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "docs" / "tutorials").glob("*.ipynb"))
#: the link tutorial serves a rig on the real clock over UDP loopback
REALTIME = {"04_realtime_link.ipynb"}


def test_there_are_the_five_tutorials():
    assert [p.name[:3] for p in NOTEBOOKS] == ["01_", "02_", "03_", "04_", "05_"]


def test_the_committed_notebooks_carry_no_outputs():
    """Outputs are made by running them (here and in the docs build): none are stored to go stale."""
    for path in NOTEBOOKS:
        book = nbformat.read(path, as_version=4)
        code = [(i, c) for i, c in enumerate(book.cells) if c.cell_type == "code"]
        stale = [i for i, c in code if c.outputs or c.execution_count]
        assert stale == [], f"{path.name}: cells {stale} have outputs (clear them before committing)"


@pytest.mark.slow
@pytest.mark.parametrize(
    "path",
    [
        pytest.param(p, id=p.name, marks=[pytest.mark.realtime] if p.name in REALTIME else [])
        for p in NOTEBOOKS
    ],
)
def test_tutorial_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYTHONPATH", str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    book = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        book, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError naming the cell and the traceback
    errors = [o for c in book.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert errors == []
