"""Reading and writing :class:`ironbird.results.Results` (Parquet, CSV, MATLAB .mat) and streaming
long runs to Parquet/CSV as they go (:func:`write_stream`)."""

from ironbird.io.writers import (
    STREAM_SUFFIXES,
    SUFFIXES,
    check_output,
    csv_sidecar,
    read_csv,
    read_mat,
    read_parquet,
    write_csv,
    write_mat,
    write_parquet,
    write_results,
    write_stream,
)

__all__ = [
    "STREAM_SUFFIXES",
    "SUFFIXES",
    "check_output",
    "csv_sidecar",
    "read_csv",
    "read_mat",
    "read_parquet",
    "write_csv",
    "write_mat",
    "write_parquet",
    "write_results",
    "write_stream",
]
