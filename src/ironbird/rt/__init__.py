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

from ironbird.rt.batch import ModelBatch, ServoBank
from ironbird.rt.executive import Executive, OverrunPolicy, RunReport, run_rig
from ironbird.rt.rig import Rig, load_rig, parse_rig, rig_names
from ironbird.rt.sched import RealtimeSettings
from ironbird.rt.stats import Histogram, summarize
from ironbird.rt.timebase import AbsoluteSleeper, calibrate, now_ns

__all__ = ["AbsoluteSleeper", "Executive", "Histogram", "ModelBatch", "OverrunPolicy",
           "RealtimeSettings", "Rig", "RunReport", "ServoBank", "calibrate", "load_rig", "now_ns",
           "parse_rig", "rig_names", "run_rig", "summarize"]
