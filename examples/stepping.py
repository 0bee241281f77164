"""Stepping API: one actuator advanced frame by frame, as the real-time executive does.

Each 2 ms frame (the 500 Hz rig exchange) writes the newest commands into the model's input
view, advances 24 steps of 1/12000 s inside compiled code and reads the outputs.
"""

from ironbird.sim.model import Model

model = Model(level="full")  # reference parameter set, final model V14
model.inputs["position_cmd_m"] = 0.002  # FCC: extend the rod by 2 mm
model.inputs["hinge_moment_nm"] = 80.0  # flight mechanics: aerodynamic hinge moment

for frame in range(250):  # 0.5 s of 2 ms frames
    model.step_n(24)  # 24 steps: no allocation, no Python inside
    if frame == 100:
        model.inputs["efficiency_loss"] = 0.3  # inject an MTEL fault while running

out = model.outputs
print(f"rod position  {out['rod_position_m'] * 1e3:8.4f} mm")
print(f"surface angle {out['surface_angle_rad']:8.5f} rad")
print(f"DC power      {out['dc_power_w']:8.2f} W")
print(f"status        {model.status_counts()}")
assert abs(out["rod_position_m"] - 0.002) < 2e-5
