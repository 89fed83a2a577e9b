"""Every script of ``examples/`` runs (a subprocess, ``MPLBACKEND=Agg``, exit 0) and prints
the right values: each is checked against an independent reference where that is cheap (the
printed switch times integrated by scipy's DOP853, the coefficients of the file a script
writes, the truth a synthetic log was made from)."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
from test_vehicle_reference import dop853, reference_rhs

from tot_closedform import YawModel, load_vehicle
from tot_closedform.verify import integrate_phases
from tot_vehicle import Vehicle

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
Seg = namedtuple("Seg", "t_start duration u")
FLOAT = r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"


def run(name: str, tmp_path: Path) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, str(EXAMPLES / name)], capture_output=True,
                          text=True, cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def grab(pattern: str, text: str) -> tuple[float, ...]:
    m = re.search(pattern.replace("#", f"({FLOAT})"), text)
    assert m, f"{pattern!r} not in the output:\n{text}"
    return tuple(float(g) for g in m.groups())


def test_every_example_is_tested():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert scripts == sorted(EXPECTED), scripts
    assert [s[:2] for s in scripts] == [f"{k:02d}" for k in range(1, len(scripts) + 1)]


def test_01_plan_a_turn(tmp_path):
    out = run("01_plan_a_turn.py", tmp_path)
    m = YawModel.paper()
    T, ts, rs = grab(r"T\* = # s, switch at # s, switch rate # rad/s", out)
    y, _ = integrate_phases(m, 0.0, 0.0, [Seg(0.0, ts, m.u_max), Seg(ts, T - ts, m.u_min)])
    # printed to 1e-6 s: the end state to the motion over that time
    assert abs(y[0] - math.pi / 2) < 1e-5 and abs(y[1]) < 1e-5
    y, _ = integrate_phases(m, 0.0, 0.0, [Seg(0.0, ts, m.u_max)])
    assert abs(y[1] - rs) < 2e-6
    # the rate-limited full turn: accelerate, cruise on the holding torque, brake
    r_max = 0.9 * m.terminal_rate_max
    T2, t1, t2 = grab(r"T\* = # s, switches at #, # s", out)
    hold = -m.alpha * (m.a * r_max * r_max + m.b * r_max)
    y, _ = integrate_phases(m, 0.0, 0.0, [Seg(0.0, t1, m.u_max), Seg(t1, t2 - t1, hold),
                                          Seg(t2, T2 - t2, m.u_min)])
    assert abs(y[0] - 2 * math.pi) < 1e-5 and abs(y[1]) < 1e-5
    assert f"u = {hold:+8.3f} N m" in out
    # the phases' kinds (where the input is) and roles (their part in the plan)
    assert re.search(r"bang\+ \(accelerate\) +1\.549669 s", out)
    assert re.search(r"bang- \(brake +\) +0\.387888 s", out)
    assert re.search(r"hold +\(cruise +\) +4\.481", out)


def test_02_check_with_ipopt(tmp_path):
    out = run("02_check_with_ipopt.py", tmp_path)
    (exact,) = grab(r"plan\(\): +T\* = # s", out)
    (mp,) = grab(r"multiphase: +T  = # s  success = True", out)
    (coll,) = grab(r"collocation N=100: T  = # s  success = True", out)
    (slew,) = grab(r"300 N m/s:  T  = # s  success = True", out)
    assert exact == pytest.approx(1.9375569714, abs=1e-10)  # T*(pi/2), docs/planner.md
    assert abs(mp - exact) <= 2e-10  # two methods, printed to 1e-10
    assert exact <= coll < exact + 1e-3
    assert slew > exact + 0.05  # the slew limit costs time


def test_03_coupled_turn(tmp_path):
    out = run("03_coupled_turn.py", tmp_path)
    v = Vehicle.preset("remus100_prestero")
    T, s1, s2 = grab(r"T\* = # s, success = True\n  structure bang- bang\+ bang-, switches at "
                     r"#, # s", out)
    # the printed schedule in the coupled equations written out again (DOP853): it lands
    # straight on 90 deg (switch times printed to 1e-4 s)
    y = np.array([v.U0, 0, 0, 0, 0, 0], dtype=float)
    for a, b, d in ((0.0, s1, -v.delta_max), (s1, s2, v.delta_max), (s2, T, -v.delta_max)):
        y = dop853(reference_rhs(v, lambda t, d=d: d), y, a, b).y[:, -1]
    assert abs(y[3] - math.radians(90)) < 2e-4
    assert abs(y[2]) < 2e-3 and abs(y[1]) < 2e-3
    (t_fs,) = grab(r"frozen sway\): T = # s", out)
    assert t_fs > T


def test_04_fit_from_a_csv_log(tmp_path):
    out = run("04_fit_from_a_csv_log.py", tmp_path)
    truth = load_vehicle("paper")
    assert "success = True" in out and "columns t [s],psi [rad],r [rad/s],u [N m]" in out
    for name in ("a", "b", "alpha"):
        est, err, tru = grab(rf"\n  {name} +# +# +#\n", out)
        assert tru == pytest.approx(getattr(truth, name), rel=1e-5)
        assert abs(est - getattr(truth, name)) <= 4.0 * err  # within the standard errors
    t_fit, t_true = grab(r"fitted model # s, truth # s", out)
    assert abs(t_fit / t_true - 1.0) < 1e-3
    assert "[model]" in out  # the fitted model as a vehicle file


def test_05_autopilot_on_the_coupled_vehicle(tmp_path):
    out = run("05_autopilot_on_the_coupled_vehicle.py", tmp_path)
    assert "input sign -1" in out
    for deg in (45, 90, 180):
        T, arr, ratio, over, err = grab(rf"\n +{deg}° +# s +# s +# +#° +#°", out)
        assert ratio == pytest.approx(arr / T, abs=2e-3)
        assert 0.7 < ratio < 1.0  # the 0.5 deg band before the coupled T* (which ends straight)
        assert over < 1.0 and err < 0.5


def test_06_your_own_vehicle(tmp_path):
    out = run("06_your_own_vehicle.py", tmp_path)
    # the numbers of the script's own file, reduced by hand
    alpha = 12.0 + 6.0
    a, b = -8.0 / alpha, -20.0 / alpha
    got = grab(r"alpha = Iz - N_rdot = # kg m\^2, a = N_rr/alpha = # 1/rad, "
               r"b = N_r/alpha = # 1/s", out)
    assert got == pytest.approx((alpha, a, b), rel=1e-5)
    m = YawModel.from_coefficients(a, b, alpha, 25.0, -25.0)
    T, ts = grab(r"T\*\( 90 deg\) = # s, switch at # s", out)
    y, _ = integrate_phases(m, 0.0, 0.0, [Seg(0.0, ts, 25.0), Seg(ts, T - ts, -25.0)])
    assert abs(y[0] - math.pi / 2) < 1e-5 and abs(y[1]) < 1e-5
    assert "unknown key 'N_rrr'" in out and "did you mean 'N_rr'" in out
    assert "the same model: True" in out


EXPECTED = [n + ".py" for n in (
    "01_plan_a_turn", "02_check_with_ipopt", "03_coupled_turn", "04_fit_from_a_csv_log",
    "05_autopilot_on_the_coupled_vehicle", "06_your_own_vehicle")]
