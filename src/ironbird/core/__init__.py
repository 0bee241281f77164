"""Compiled kernels.

Everything under ``ironbird.core`` takes SI floats and flat NumPy arrays and imports only
``numpy``, ``numba``, ``math`` and other ``ironbird.core`` modules -- never parameters, scenarios,
I/O or the CLI (the compile policy ``jit`` also reads the sources for its cache digest:
``hashlib``, ``pathlib``).  ``tests/core/test_boundary.py`` enforces this.
"""
