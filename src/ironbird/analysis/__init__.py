"""Analyses built on simulation results: Table 2 dynamics, validation against the high-fidelity model
or measurements, calibration, metrics."""
