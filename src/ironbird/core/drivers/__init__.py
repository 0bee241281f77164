"""Drivers: the compiled loops that advance the step (scenario runs, held steps, batches of rows,
timed loops, recorded campaign runs, the C-callable entry of the FMU)."""
