"""Keep the on-disk Numba cache of kernels that call the step consistent with ``core/`` sources.

Numba validates a cached function only against the modification stamp of the file that defines
it.  A kernel that calls ``core.step.step`` (``core.drivers.timed``, ``core.drivers.batch``, ``rt.frame``, ...)
embeds the machine code of the step it was compiled with, so after an edit of ``core/step.py``
(or of any component it calls) its cache would keep running the *old* step -- the bench would
time it and the executive would run it.  :func:`bind_cache_to_core` extends the cache stamp of
every cached kernel of the given modules with a digest of all ``ironbird/core/*.py`` sources
(and the Numba version): any change there invalidates those entries, and the next call compiles
and caches them again.  It must run before the kernels are first called: ``ironbird.model``
does it on import for every core kernel, ``ironbird.rt`` for its own.  It touches only Numba's in-memory cache objects, never a file.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
from numba.core.dispatcher import Dispatcher

_DIGEST: str | None = None


def core_sources_digest() -> str:
    """sha256 of the Numba version and of the names and contents of ``ironbird/core/*.py``."""
    global _DIGEST
    if _DIGEST is None:
        import ironbird.core
        h = hashlib.sha256(numba.__version__.encode())
        root = Path(ironbird.core.__file__).parent
        for p in sorted(root.rglob("*.py")):
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
        _DIGEST = h.hexdigest()
    return _DIGEST


def core_modules():
    """Every module of ``ironbird.core`` (imported)."""
    import importlib
    import pkgutil

    import ironbird.core
    return tuple(importlib.import_module(m.name)
                 for m in pkgutil.walk_packages(ironbird.core.__path__, "ironbird.core."))


def bind_cache_to_core(modules=None) -> int:
    """Bind the cache entries of the cached kernels defined in ``modules`` (default: every
    module of ``ironbird.core``) to the current core sources.  Returns the number of kernels
    bound (0 where Numba's internals differ: then nothing changes)."""
    if modules is None:
        modules = core_modules()
    digest = core_sources_digest()
    bound = 0
    for mod in modules:
        for obj in list(vars(mod).values()):
            if not isinstance(obj, Dispatcher) or obj.py_func.__module__ != mod.__name__:
                continue
            cache_file = getattr(getattr(obj, "_cache", None), "_cache_file", None)
            if cache_file is None or not hasattr(cache_file, "_source_stamp"):
                continue
            if getattr(cache_file, "_ironbird_core_digest", None) == digest:
                bound += 1
                continue
            base = getattr(cache_file, "_ironbird_base_stamp", cache_file._source_stamp)
            cache_file._ironbird_base_stamp = base
            cache_file._source_stamp = (base, "ironbird.core", digest)
            cache_file._ironbird_core_digest = digest
            bound += 1
    return bound
