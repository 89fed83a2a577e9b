"""Plan the minimum-time heading turn of the paper's vehicle, exactly (tot_closedform.plan).

Run: python examples/01_plan_a_turn.py
"""

import math

import numpy as np

from tot_closedform import YawModel, plan

model = YawModel.paper()  # the vehicle of the paper's Section 5 (alpha = 13.16, +-30 N m)
print(f"vehicle: {model.name}, a = {model.a:.6g} 1/rad, b = {model.b:.6g} 1/s, "
      f"alpha = {model.alpha:.6g} kg m^2, torque in [{model.u_min:g}, {model.u_max:g}] N m")
print(f"terminal rate (full torque, forever): {model.terminal_rate_max:.6f} rad/s")

# a 90 degree turn from rest to rest: one switch, no cruise
tr = plan(model, psi0=0.0, psi3=math.pi / 2)
print("\n90 deg turn, rest to rest, no rate limit")
print(f"  T* = {tr.duration:.6f} s, switch at {tr.switch_times[0]:.6f} s, "
      f"switch rate {tr.switch_rate:.6f} rad/s")
for ph in tr.phases:  # kind: where the input is (bang+, bang-, hold); role: its part in the plan
    print(f"  {ph.kind:5s} ({ph.role:10s}) {ph.duration:9.6f} s  u = {ph.u:+8.3f} N m  "
          f"r {ph.r_start:+.4f} -> {ph.r_end:+.4f} rad/s")

# the state at any times (vectorised), e.g. as a reference for a controller
t = np.linspace(0.0, tr.duration, 5)
s = tr.at(t)
print("  t [s]   psi [deg]  r [rad/s]")
for ti, p, r in zip(t, s.psi, s.r, strict=True):
    print(f"  {ti:5.3f}  {math.degrees(p):9.4f}  {r:9.5f}")

# a full turn with a yaw-rate limit: accelerate, cruise at the limit, brake
r_max = 0.9 * model.terminal_rate_max
lim = plan(model, 0.0, 2 * math.pi, r_max=r_max)
print(f"\n360 deg turn with |r| <= {r_max:.4f} rad/s")
print(f"  T* = {lim.duration:.6f} s, switches at "
      + ", ".join(f"{x:.6f}" for x in lim.switch_times) + " s")
for ph in lim.phases:
    print(f"  {ph.kind:5s} ({ph.role:10s}) {ph.duration:9.6f} s  u = {ph.u:+8.3f} N m")
