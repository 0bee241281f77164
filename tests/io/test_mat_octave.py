"""The MATLAB lines of docs/files.md, run in GNU Octave (code we did not write) on a file written by
``simulate --out run.mat``: they find the signal, plot the record's time against its values with
its unit on the axis and decode the metadata.  ``plot``/``xlabel``/``ylabel`` are replaced by stubs
that save what they were given (a headless machine has no graphics toolkit to draw with).
Skipped where Octave is not installed (``apt-get install octave``)."""

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from ironbird.cli import main
from ironbird.io import read_mat

DOC = Path(__file__).resolve().parents[2] / "docs" / "files.md"
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("octave") is None, reason="GNU Octave is not installed"),
]

_LABEL = "function {0}(t)\n  fid = fopen('labels.txt', 'a'); fprintf(fid, '%s\\n', t); fclose(fid);\nend\n"
STUBS = {
    "plot.m": "function plot(x, y)\n  save('-mat7-binary', 'plotted.mat', 'x', 'y');\nend\n",
    "xlabel.m": _LABEL.format("xlabel"),
    "ylabel.m": _LABEL.format("ylabel"),
}


def test_the_documented_matlab_lines_plot_the_record(tmp_path, capsys):
    (block,) = re.findall(r"```matlab\n(.*?)```", DOC.read_text(), flags=re.S)
    assert main(["-q", "simulate", "position_loop", "--out", str(tmp_path / "run.mat")]) == 0
    capsys.readouterr()
    for name, text in STUBS.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "documented.m").write_text(block + "\nprintf('level=%s\\n', meta.level);\n")
    proc = subprocess.run(
        ["octave", "--no-gui", "--quiet", "--no-init-file", "--eval", "addpath(pwd); documented"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "level=full" in proc.stdout
    rec = read_mat(tmp_path / "run.mat")
    plotted = scipy.io.loadmat(tmp_path / "plotted.mat")
    np.testing.assert_array_equal(plotted["x"][:, 0], rec.time_s)
    np.testing.assert_array_equal(plotted["y"][:, 0], rec["rod_position_m"])
    assert (tmp_path / "labels.txt").read_text().splitlines() == ["time [s]", "rod\\_position\\_m [m]"]
