"""Component physics: one module per component of the actuator, each a set of small compiled
functions on SI floats (the paper's equations in their docstrings)."""
