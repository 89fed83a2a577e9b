"""tot_numeric on vehicles with anti-damping ``b > 0`` (``docs/numeric.md``, "A cruise at an
unstable rate limit"; ``docs/structure.md``, "Anti-damping"): Ipopt multiphase against the
closed form, collocation and the slew variant never shorter than it, the CVODES re-simulation
holding a cruise at an unstable rate limit (and not a torque that does not hold it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_closedform import YawModel, plan
from tot_numeric import MinTimeSolver, resimulate
from tot_numeric.result import ControlHistory
from tot_numeric.verify import verify

REMUS = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.26, -0.26, name="REMUS-like b > 0")
ASYM = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.5, -0.05, name="weak brake, margin 0.29")
THIN = YawModel.from_coefficients(-1.0, 2.0, 1.0, 1.5, -1.02, name="margin 0.02")

# (id, model, dpsi, r0, r3, r_max)
CASES = [
    ("remus-45deg", REMUS, math.radians(45), 0.0, 0.0, None),
    ("remus-90deg", REMUS, math.radians(90), 0.0, 0.0, None),
    ("remus-minus-180deg", REMUS, -math.pi, 0.0, 0.0, None),
    ("remus-reversal", REMUS, -0.5, 0.2, 0.0, None),
    ("remus-cross", REMUS, 2.0, -0.2, 0.1, None),
    ("remus-unstable-cruise", REMUS, 1.0, 0.0, 0.0, 0.05),  # 0.05 < b/(2|a|) = 0.089
    ("remus-stable-cruise", REMUS, -2.0, 0.0, 0.0, 0.2),
    ("remus-unstable-cruise-moving", REMUS, 0.3, 0.01, -0.004, 0.06),
    ("asym-90deg", ASYM, math.radians(90), 0.0, 0.0, None),  # two time scales: refined mesh
    ("asym-minus-180deg", ASYM, -math.pi, 0.0, 0.0, None),
    ("asym-unstable-cruise", ASYM, 1.0, 0.0, 0.0, 0.05),
    ("thin-moving", THIN, 0.5, 0.2, 0.0, None),
    ("thin-unstable-cruise", THIN, 1.0, 0.0, 0.0, 0.5),
    ("thin-cross", THIN, 2.0, -0.2, 0.1, None),
]
IDS = [c[0] for c in CASES]
_MULTI = MinTimeSolver("multiphase", prebuild=False)
_COLL = MinTimeSolver("collocation", prebuild=False)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_multiphase_matches_plan_on_anti_damped_models(case):
    _, model, dpsi, r0, r3, r_max = case
    ref = plan(model, 0.0, dpsi, r0, r3, r_max)
    res = _MULTI.solve(model, 0.0, dpsi, r0, r3, r_max)
    assert res.success, res.message
    assert abs(res.duration - ref.duration) <= 1e-9 * ref.duration
    assert len(res.switch_times) == len(ref.switch_times)
    np.testing.assert_allclose(res.switch_times, ref.switch_times, rtol=0, atol=1e-6)
    assert res.defect <= 1e-8
    unstable = r_max is not None and 2 * model.a * r_max + model.b > 0.0
    assert ("hold" in res.info["defect_components"]) == unstable
    if unstable:  # the re-simulation held the cruise, and says so
        assert "held" in res.message and res.info["defect_components"]["hold"] <= 1e-9
    # at() is the re-simulated motion: on the plan's trajectory
    t = np.linspace(0.0, res.duration, 41)
    a, b = res.at(t), ref.at(t)
    assert np.max(np.abs(a.psi - b.psi)) <= 1e-7 * max(1.0, abs(dpsi))
    assert np.max(np.abs(a.r - b.r)) <= 1e-7 * model.terminal_rate_max


@pytest.mark.parametrize("case", [CASES[i] for i in (1, 3, 5, 8, 12)],
                         ids=[IDS[i] for i in (1, 3, 5, 8, 12)])
def test_multiphase_search_without_plan_on_anti_damped_models(case):
    _, model, dpsi, r0, r3, r_max = case
    ref = plan(model, 0.0, dpsi, r0, r3, r_max)
    res = _MULTI.solve(model, 0.0, dpsi, r0, r3, r_max, initial_guess="search")
    assert res.success, res.message
    assert abs(res.duration - ref.duration) <= 1e-9 * ref.duration


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_collocation_is_never_shorter_and_verified(case):
    _, model, dpsi, r0, r3, r_max = case
    ref = plan(model, 0.0, dpsi, r0, r3, r_max)
    res = _COLL.solve(model, 0.0, dpsi, r0, r3, r_max)
    assert res.success, res.message
    assert ref.duration * (1 - 1e-10) <= res.duration <= ref.duration * 1.02
    assert res.defect <= res.defect_tol


@pytest.mark.parametrize("model", [REMUS, ASYM, THIN], ids=lambda m: m.name)
def test_slew_limit_lengthens_the_anti_damped_optimum(model):
    """A full torque reversal takes 2 s (slow) or 2 ms (fast): the slow one is longer, both
    at least T*."""
    ref = plan(model, 0.0, math.radians(90))
    span = model.u_max - model.u_min
    res = _COLL.solve(model, 0.0, math.radians(90), u_rate_max=0.5 * span)
    assert res.success, res.message
    assert res.duration > ref.duration * (1 + 1e-3)
    res_fast = _COLL.solve(model, 0.0, math.radians(90), u_rate_max=500.0 * span)
    assert res_fast.success and ref.duration * (1 - 1e-10) <= res_fast.duration < res.duration


def test_slew_limit_at_an_unstable_rate_limit_is_honest():
    """Slew limit and a rate limit below b/(2|a|): the collocation optimum rings at the
    cruise's ends and its defect does not fall with N (2e-2, 3e-3, 5e-3 at N = 50, 100, 200);
    reported as such, never as a success it is not."""
    ref = plan(REMUS, 0.0, 1.0, r_max=0.05)
    res = _COLL.solve(REMUS, 0.0, 1.0, r_max=0.05, u_rate_max=3.0)
    assert res.duration >= ref.duration * (1 - 1e-10)
    assert res.success == (res.defect <= res.defect_tol)
    if not res.success:
        assert "exceeds" in res.message


def test_the_hold_is_checked_not_assumed():
    """The closed form's control re-simulated by CVODES: the cruise at 0.05 rad/s (unstable)
    is held and lands; with the cruise torque 1e-6 of the range off it is not a hold, is
    integrated open loop, and misses by far more than the tolerance; without the hold the
    exact control misses too (the amplification the hold avoids)."""
    tr = plan(REMUS, 0.0, 3.0, r_max=0.05)
    durations = np.array([p.duration for p in tr.phases])
    torques = np.array([p.u for p in tr.phases])
    control = ControlHistory(durations=durations, u=torques)
    ver = verify(REMUS, 3.0, 0.0, 0.0, 0.05, control, np.array([0.0, 3.0]),
                 np.array([0.0, 0.05]), hold_tol=1e-8)
    assert ver.defect <= 1e-10 and ver.held is not None and ver.held.tolist() == [0, 1, 0]
    off = torques.copy()
    off[1] += 1e-6 * (REMUS.u_max - REMUS.u_min)
    bad = verify(REMUS, 3.0, 0.0, 0.0, 0.05, ControlHistory(durations=durations, u=off),
                 np.array([0.0, 3.0]), np.array([0.0, 0.05]), hold_tol=1e-8)
    assert bad.held is None and bad.defect > 1e-3
    open_loop = verify(REMUS, 3.0, 0.0, 0.0, 0.05, control, np.array([0.0, 3.0]),
                       np.array([0.0, 0.05]))
    assert open_loop.held is None and open_loop.defect > 1e-8
    # resimulate() (no rate limit given) integrates open loop, as documented
    end = resimulate(REMUS, 0.0, 0.0, durations, torques)[-1]
    assert abs(end[1]) > 1e-9
