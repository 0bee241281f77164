"""Reading and writing :class:`ironbird.results.Results` (Parquet, CSV, MATLAB .mat)."""

from ironbird.io.writers import (
    SUFFIXES,
    read_csv,
    read_parquet,
    write_csv,
    write_mat,
    write_parquet,
    write_results,
)

__all__ = ["SUFFIXES", "read_csv", "read_parquet", "write_csv", "write_mat", "write_parquet", "write_results"]
