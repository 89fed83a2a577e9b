"""Fly the time-optimal heading autopilot on the coupled REMUS 100, with a yaw model identified
from one zig-zag log of it, and compare the arrival with the coupled minimum time T*.

Run: python examples/05_autopilot_on_the_coupled_vehicle.py
"""

import math

from tot_control import TimeOptimalAutopilot, VehiclePlant, simulate
from tot_identify import ZigZag, fit_yaw_model, synthesize_log
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

v = Vehicle.preset("remus100_prestero")
log = synthesize_log(v, ZigZag(v.delta_max, math.radians(20.0)), 60.0, rate=20.0)
fit = fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=v.delta_max, u_min=-v.delta_max)
m = fit.model
print(f"identified from a {log.t[-1]:.0f} s zig-zag log: a = {m.a:.4g} 1/rad, "
      f"b = {m.b:.4g} 1/s, alpha = {m.alpha:.4g} s^2 (rad of rudder per rad/s^2), "
      f"input sign {fit.input_sign:+d}")
print(f"  {fit.message}")

sample_time = 0.02  # the autopilot runs at 50 Hz
ap = TimeOptimalAutopilot(m, sample_time=sample_time)
plant = VehiclePlant(v, input="rudder", rudder_per_input=fit.input_sign)
band = math.radians(0.5)
print(f"\n{'turn':>6s} {'T* coupled':>11s} {'arrival':>9s} {'ratio':>6s} "
      f"{'overshoot':>10s} {'final error':>12s}")
for deg in (45.0, 90.0, 180.0):
    psi3 = math.radians(deg)
    opt = solve_min_time_turn(v, psi3)  # the coupled optimum, ending straight
    sim = simulate(plant, ap, psi3, opt.duration + 15.0, dt=sample_time / 10,
                   controller_dt=sample_time, band=band)
    arr = sim.metrics.arrival_time
    print(f"{deg:5.0f}° {opt.duration:10.4f} s {arr:7.3f} s {arr / opt.duration:6.3f} "
          f"{math.degrees(sim.metrics.overshoot):8.4f}° "
          f"{math.degrees(abs(sim.psi[-1] - psi3)):10.5f}°")
print(f"(arrival: the heading enters the {math.degrees(band):.1f} deg band and stays; "
      "T* ends exactly straight)")
