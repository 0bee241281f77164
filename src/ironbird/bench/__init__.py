"""Benchmarks: what ``ironbird bench`` and ``ironbird bench-batch`` run, and the benchmark-only
kernels (the section-4 ablations).  Nothing of the model imports this package."""
