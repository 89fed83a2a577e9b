"""Your own vehicle from a TOML file: a yaw model for the planner, and the same numbers read
back exactly.

The [model] table takes either the hydrodynamic set (Iz, N_rdot, N_r, N_rr, u_max, u_min; SI,
N_rr the coefficient of r|r|) or the reduced one (a, b, alpha, u_max, u_min); nothing else
(unknown keys are errors that name the file and the key). docs/model.md has the format;
tot_vehicle.Vehicle.from_toml reads the coupled model's own files (docs/vehicle.md).

Run: python examples/06_your_own_vehicle.py
"""

import math
import tempfile
from pathlib import Path

from tot_closedform import InvalidFileError, YawModel, load_vehicle, plan

TOML = """\
name = "my_auv"
description = "a 2 m survey AUV (illustrative numbers)"
source = "examples/06_your_own_vehicle.py"

[model]
Iz = 12.0       # rigid-body yaw inertia, kg m^2
N_rdot = -6.0   # added inertia, kg m^2
N_r = -20.0     # linear yaw damping, N m s
N_rr = -8.0     # quadratic yaw damping (r|r|), N m s^2
u_max = 25.0    # yaw torque limits, N m
u_min = -25.0
"""

with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "my_auv.toml"
    path.write_text(TOML)
    m = load_vehicle(path)  # or YawModel.from_toml(path)
    # a typo is an error naming the file and the key, never a silent default
    bad = Path(tmp) / "typo.toml"
    bad.write_text(TOML.replace("N_rr", "N_rrr"))
    try:
        load_vehicle(bad)
    except InvalidFileError as exc:
        print(f"a typo is refused: {exc}")

print(f"\n{m.name}: alpha = Iz - N_rdot = {m.alpha:g} kg m^2, a = N_rr/alpha = {m.a:.6g} 1/rad, "
      f"b = N_r/alpha = {m.b:.6g} 1/s")
print(f"terminal rate under full torque: {m.terminal_rate_max:.6f} rad/s "
      f"({math.degrees(m.terminal_rate_max):.2f} deg/s)")
for deg in (10.0, 90.0, 180.0):
    tr = plan(m, 0.0, math.radians(deg))
    print(f"  T*({deg:3.0f} deg) = {tr.duration:.6f} s, switch at {tr.switch_times[0]:.6f} s")

text = m.to_toml()  # the model written back: from_toml reads the same model
with tempfile.TemporaryDirectory() as tmp:
    back = Path(tmp) / "back.toml"
    back.write_text(text)
    print(f"\nwritten back and read again, the same model: {YawModel.from_toml(back) == m}")
