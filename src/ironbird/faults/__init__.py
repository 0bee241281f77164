"""Failure modes for PHM (paper section 5.6): offline maps and their generators.

The run-time effects live in the compiled step (``ironbird.core.physics.faults``); this package builds,
offline, the maps the step interpolates:

* ``tts_map``  -- EMTTS: common-node current and extra dissipation of a turn-to-turn short, from a
  three-phase model with reduced resistance and inductance in the faulty phase;
* ``eccentricity_map`` -- EMSE: dq flux-linkage perturbation of a static eccentricity versus
  severity and rotor angle, from an air-gap permeance model.

Each generator is deterministic; the tables for the reference actuator are shipped under
``data/`` and ``tests/faults`` regenerates and compares them.
"""
