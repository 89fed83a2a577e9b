"""Check the exact plan with CasADi + Ipopt (tot_numeric), and solve what only the numeric
solver answers: a torque slew limit.

Run: python examples/02_check_with_ipopt.py
"""

import math

from tot_closedform import YawModel, plan
from tot_numeric import solve_min_time

model = YawModel.paper()
psi3 = math.pi / 2
exact = plan(model, 0.0, psi3)
print(f"plan():                  T* = {exact.duration:.10f} s")

# one phase per arc, the torque fixed at its bound: accurate to ~1e-11
mp = solve_min_time(model, 0.0, psi3, method="multiphase")
print(f"Ipopt multiphase:        T  = {mp.duration:.10f} s  success = {mp.success}  "
      f"relative difference {abs(mp.duration - exact.duration) / exact.duration:.1e}")
print(f"  {mp.message}")

# one phase, free final time, bounded torque: converges like N^-2, never shorter than T*
coll = solve_min_time(model, 0.0, psi3, method="collocation", intervals=100)
print(f"Ipopt collocation N=100: T  = {coll.duration:.10f} s  success = {coll.success}  "
      f"excess {coll.duration - exact.duration:.1e} s")

# a torque slew limit |u'| <= 300 N m/s: no closed form
slew = solve_min_time(model, 0.0, psi3, method="collocation", intervals=100, u_rate_max=300.0)
print(f"with |u'| <= 300 N m/s:  T  = {slew.duration:.6f} s  success = {slew.success}  "
      f"({(slew.duration / exact.duration - 1) * 100:.1f} % longer than without)")
