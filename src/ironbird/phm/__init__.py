"""An open EMA health-monitoring (PHM) benchmark built on the data campaigns.

``ironbird phm make-benchmark NAME --out DIR`` expands a shipped benchmark spec
(``examples/benchmarks/NAME.toml``: a campaign spec plus a ``[benchmark]`` table) into a campaign,
runs it (:func:`ironbird.campaign.run_campaign`) and converts every run into

* ``inputs/<split>/unit-<id>.parquet``: only what a rig or an aircraft could measure
  (:data:`ironbird.phm.channels.CHANNELS`: LVDT rod position, resolver angle and speed, the three
  phase-current sensors, the DC-bus current, the winding temperature sensor and the commands),
  quantised to each sensor's LSB with seeded PRBS noise;
* ``labels/<split>/unit-<id>.parquet``: the truths (fault class and activity, severity at every
  record, true rod position, surface angle, dq currents, common-node current, shorted fraction,
  backlash, ...) and ``labels/units.json``: per unit the class, onset, grid values, the growth law
  with its parameters and the exact end-of-life time of the prognosis threshold;
* ``splits.json`` (train / validation / test, by unit, stratified) and ``manifest.json`` (spec
  digests, ironbird version, sha256 of every file).

``ironbird phm score PREDICTIONS --benchmark DIR`` scores detection, diagnosis, severity and
prognosis (:mod:`ironbird.phm.score`); ``ironbird phm baseline --benchmark DIR`` trains and scores
the physics-feature baseline (:mod:`ironbird.phm.baseline`, needs scikit-learn: ``ironbird[phm]``).
:mod:`ironbird.phm.progpy_model` is the EMA ``PrognosticsModel`` for NASA's ProgPy (optional).
The format and every metric: ``docs/phm.md``.
"""
