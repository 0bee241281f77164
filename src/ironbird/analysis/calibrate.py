"""``ironbird calibrate``: kept for imports; the code is :mod:`ironbird.analysis.calibration`."""

from ironbird.analysis.calibration import (
    ORDER,
    SMOOTH,
    STAGES,
    calibrate,
    fit_stage,
    format_calibration,
    load_data,
)

__all__ = ["ORDER", "SMOOTH", "STAGES", "calibrate", "fit_stage", "format_calibration", "load_data"]
