"""The package version, in the lowest layer so that any module can record it without importing
the package namespace (``ironbird.__version__`` is this value)."""

__version__ = "0.1.0"
