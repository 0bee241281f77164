"""Reading a TOML input file with the project's error messages (parameter, rig and ICD files)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from ironbird.errors import InputError


def read_toml(path: str | Path, kind: str, source: str | None = None) -> dict:
    """The parsed document of a ``kind`` file ("parameter", "rig", "ICD"); an InputError naming
    the file for a missing or unreadable file, a directory, a TOML syntax error or non-UTF-8 text."""
    source = str(path) if source is None else source
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(source, "(file)", f"no such {kind} file") from None
    except IsADirectoryError:
        raise InputError(source, "(file)", f"is a directory, not a {kind} file") from None
    except OSError as exc:
        raise InputError(source, "(file)", f"cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "(syntax)", f"TOML syntax error: {exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError(source, "(syntax)", f"not UTF-8 text: {exc}") from None
