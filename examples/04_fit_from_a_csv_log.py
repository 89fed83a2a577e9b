"""Fit the planning model to a logged manoeuvre (tot_identify): a CSV log in, a YawModel out.

The log here is synthetic (a 20/20 zig-zag of a known vehicle, with sensor noise), written to
a temporary CSV file first, so the fit can be compared with the truth. With your own log, start
at load_log (columns t [s], psi [rad or deg], r [rad/s or deg/s], torque [N m] or delta [rad or
deg]: docs/identification.md).

Run: python examples/04_fit_from_a_csv_log.py
"""

import math
import tempfile
from pathlib import Path

from tot_closedform import load_vehicle, plan
from tot_identify import ZigZag, fit_logs, load_log, synthesize_log, write_log

truth = load_vehicle("paper")  # the vehicle that made the log (torque in N m)
zigzag = ZigZag(truth.u_max, math.radians(20.0))
with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "zigzag.csv"
    log = synthesize_log(truth, zigzag, 40.0, rate=20.0, noise_psi=math.radians(0.1),
                         noise_r=math.radians(0.05), seed=1, name="zigzag 20/20")
    write_log(log, path)
    header = next(ln for ln in path.read_text().splitlines() if not ln.startswith("#"))
    print(f"wrote {path.name}: {log.t.size} samples over {log.t[-1]:.1f} s, columns {header}")
    loaded = load_log(path)

fit = fit_logs([loaded], u_max=truth.u_max, u_min=truth.u_min)
print(f"\nfit: success = {fit.success}, rms heading residual "
      f"{math.degrees(fit.rms_psi):.3f} deg (the noise: 0.1 deg)")
print("  coefficient     fitted        stderr      truth")
for name in ("a", "b", "alpha"):
    est = getattr(fit.coefficients, name)
    err = getattr(fit.stderr, name)
    print(f"  {name:8s} {est:14.6g} {err:12.3g} {getattr(truth, name):12.6g}")

psi3 = math.radians(90.0)
t_fit = plan(fit.model, 0.0, psi3).duration
t_true = plan(truth, 0.0, psi3).duration
print(f"\nT*(90 deg): fitted model {t_fit:.6f} s, truth {t_true:.6f} s "
      f"({(t_fit / t_true - 1) * 100:+.3f} %)")
print(fit.model.to_toml(comments=["fitted by examples/04_fit_from_a_csv_log.py"]))
