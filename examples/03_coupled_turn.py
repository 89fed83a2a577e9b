"""The minimum-time turn of the coupled (surge-sway-yaw) REMUS 100, against the paper's
decoupled model of the same vehicle.

Run: python examples/03_coupled_turn.py
"""

import math

from tot_closedform import plan
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

v = Vehicle.preset("remus100_prestero")  # Prestero (2001): unstable in straight running
card = v.manoeuvring_card()
print(f"vehicle: {v.name}, fins +-{math.degrees(v.delta_max):.1f} deg, "
      f"stability index {card.stability_index:.0f} (< 0: unstable in straight running)")

psi3 = math.radians(90.0)
turn = solve_min_time_turn(v, psi3)  # ends straight: heading psi3, r = 0, sway v = 0
print(f"\ncoupled 90 deg turn ending straight: T* = {turn.duration:.4f} s, "
      f"success = {turn.success}")
print(f"  structure {' '.join(turn.structure)}, switches at "
      + ", ".join(f"{s:.4f}" for s in turn.switch_times) + " s")
for ph in turn.phases:
    print(f"  {ph.kind:6s} {ph.duration:7.4f} s  rudder {math.degrees(ph.delta_start):+6.2f} -> "
          f"{math.degrees(ph.delta_end):+6.2f} deg  r {math.degrees(ph.r_end):+7.3f} deg/s "
          f"at its end")
print(f"  {turn.message}")

fs = v.reduce("frozen-sway", input="rudder")  # the paper's decoupled model of this vehicle
t_fs = plan(fs, 0.0, psi3).duration
print(f"\nthe paper's model of this vehicle (frozen sway): T = {t_fs:.4f} s, "
      f"{(t_fs / turn.duration - 1) * 100:.0f} % longer than the coupled optimum")
