"""Real-time executive: runs one or many actuator models synchronised to wall-clock time.

API::

    load_rig(name_or_path="half_wing") -> Rig           # rig TOML -> checked specs (rig.py)
    Rig.build() -> RigRuntime                           # preallocated arrays, one compiled frame call
    Executive(runtime, pacing="frame"|"step", policy=OverrunPolicy("skip"|"catchup", stop_after),
              realtime=True, spin_us=None, status=None, frame_hook=None).run(duration_s) -> RunReport
    run_rig(rig, duration_s, pacing, **executive_kw) -> RunReport
    ModelBatch.from_models(models), ServoBank             # batched arrays (batch.py)
    RealtimeSettings                                    # SCHED_FIFO / affinity / mlockall (sched.py)
    calibrate(), AbsoluteSleeper, now_ns()              # time base (timebase.py)
    Histogram, summarize                                # statistics (stats.py)

The documentation with measured figures: docs/realtime.md.
"""

import importlib

_EXPORTS = {
    "AbsoluteSleeper": "timebase",
    "calibrate": "timebase",
    "now_ns": "timebase",
    "Executive": "executive",
    "OverrunPolicy": "executive",
    "RunReport": "executive",
    "run_rig": "executive",
    "Histogram": "stats",
    "summarize": "stats",
    "ModelBatch": "batch",
    "ServoBank": "batch",
    "RealtimeSettings": "sched",
    "Rig": "rig",
    "load_rig": "rig",
    "parse_rig": "rig",
    "rig_names": "rig",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    """The names above, imported on first use, so that ``import ironbird.rt.rig`` (a
    configuration parser) does not load Numba."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"ironbird.rt.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ironbird.rt' has no attribute {name!r}")
