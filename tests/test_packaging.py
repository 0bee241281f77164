"""The package data: every non-Python file in the package is shipped by pyproject's package-data.

An editable install reads the source tree, so a file missing from the globs works in development
and is lost in a wheel (as ``fmu/fmu_host_os.h`` was: the FMU benchmark's C host includes it)."""

import fnmatch
import tomllib
from pathlib import Path

import ironbird

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(ironbird.__file__).resolve().parent


def _globs() -> list[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return cfg["tool"]["setuptools"]["package-data"]["ironbird"]


def _data_files() -> list[str]:
    return sorted(
        p.relative_to(PACKAGE).as_posix()
        for p in PACKAGE.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".py", ".pyc")
    )


def test_every_package_file_is_shipped():
    globs = _globs()
    files = _data_files()
    assert "fmu/ib_fmu_common.h" in files and "fmu/fmu_host_os.h" in files  # the walk sees them
    missing = [f for f in files if not any(fnmatch.fnmatchcase(f, g) for g in globs)]
    assert missing == [], f"pyproject.toml [tool.setuptools.package-data] misses {missing}"


def test_every_glob_matches_a_file():
    files = _data_files()
    stale = [g for g in _globs() if not any(fnmatch.fnmatchcase(f, g) for f in files)]
    assert stale == [], f"package-data globs that match nothing: {stale}"
