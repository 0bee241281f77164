"""Reading a TOML input file with the project's error messages (every configuration file kind).

A hostile file gives one :class:`ironbird.errors.InputError`, never a traceback: an integer of
thousands of digits, arrays or tables nested thousands deep and files larger than
:data:`MAX_FILE_BYTES` are refused with the file named.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from ironbird.errors import InputError

MAX_FILE_BYTES = 64 * 1024 * 1024  # a configuration file is text a person edits
MAX_DEPTH = 64  # arrays and tables nested deeper than this are refused


def depth(value, limit: int = MAX_DEPTH) -> int:
    """Nesting depth of arrays and tables in ``value`` (a scalar is 0), counted up to ``limit + 1``
    without recursion."""
    deepest = 0
    stack = [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (list, dict)):
            level += 1
            deepest = max(deepest, level)
            if level > limit:
                return level
            stack.extend((v, level) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def parse_toml(data: bytes, source: str) -> dict:
    """The parsed document of TOML bytes; an InputError naming ``source`` for anything unusable."""
    if len(data) > MAX_FILE_BYTES:
        raise InputError(
            source, "(file)", f"file too large ({len(data)} bytes)", allowed=f"at most {MAX_FILE_BYTES} bytes"
        )
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(source, "(syntax)", f"not UTF-8 text: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "(syntax)", f"TOML syntax error: {exc}") from None
    except RecursionError:
        raise InputError(
            source,
            "(syntax)",
            "arrays or tables nested too deeply to read",
            allowed=f"at most {MAX_DEPTH} levels",
        ) from None
    except ValueError:  # an integer beyond Python's digit limit of int(str)
        raise InputError(
            source,
            "(syntax)",
            "an integer too long to read",
            allowed=f"at most {sys.get_int_max_str_digits()} digits",
        ) from None
    if depth(doc) > MAX_DEPTH:
        raise InputError(
            source, "(syntax)", "arrays or tables nested too deeply", allowed=f"at most {MAX_DEPTH} levels"
        )
    return doc


def read_toml(path: str | Path, kind: str, source: str | None = None) -> dict:
    """The parsed document of a ``kind`` file ("parameter", "scenario", "rig", "ICD", "campaign
    spec"); an InputError naming the file for a missing or unreadable file, a directory, a TOML
    syntax error, non-UTF-8 text or a hostile document (see :func:`parse_toml`)."""
    source = str(path) if source is None else source
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise InputError(source, "(file)", f"no such {kind} file") from None
    except IsADirectoryError:
        raise InputError(source, "(file)", f"is a directory, not a {kind} file") from None
    except OSError as exc:
        raise InputError(source, "(file)", f"cannot read: {exc.strerror or exc}") from None
    return parse_toml(data, source)
