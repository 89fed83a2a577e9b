"""What ``success`` of a numeric minimum-time result means, and the false successes it must
never report (issue 9, item 1, and its sibling classes).

A success must be verified at the problem's own scale: an independent re-integration of the
returned input (scipy DOP853 here, CVODES in the library) lands on the target within the
tolerance *relative to the heading span and the rates of the manoeuvre*, and the duration is
never shorter than the exact minimum ``T*`` of :func:`tot_closedform.plan` (a proven lower
bound, with or without a slew limit) beyond ``BOUND_MARGIN``. Each class below is a family of
requests on which an absolute tolerance once reported, or could report, a false success.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tot_closedform import YawModel, plan
from tot_numeric import BOUND_MARGIN, MinTimeResult, MinTimeSolver, solve_min_time
from tot_numeric.solver import _Request
from tot_numeric.verify import verify

P = YawModel.paper()
#: the stiff, weak vehicle of the issue's reproduction: terminal rate 1e-3 rad/s, time
#: constant 5e-4 s
STIFF = YawModel.from_coefficients(a=-1e6, b=-1.0, alpha=1.0, u_max=1.0, u_min=-1.0)


# ---------------------------------------------------------------------- independent reference
def dop853_states(res: MinTimeResult, t: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate ``psi' = r``, ``r' = a r|r| + b r + u/alpha`` (paper eq. 5, written here
    independently of the library) under ``res.control`` with scipy's DOP853 (rtol 1e-12),
    segment by segment in each segment's own time (no absolute-time rounding), restarting at
    ``r = 0`` (the kink of ``|r|``). A segment that is stiff for an explicit method (longer
    than 1e4 time constants, e.g. a 3e8 s cruise) is integrated by scipy's Radau instead.

    Returns ``(psi - psi0 at the end, r at the end, psi - psi0 at t, r at t)``; ``t`` (s, inside
    ``[0, T)``) optional. Also the largest ``|r|`` seen is in ``dop853_states.peak``."""
    m, c = res.model, res.control
    a, b, alpha = m.a, m.b, m.alpha
    t = np.zeros(0) if t is None else np.asarray(t, dtype=float)
    edges = np.append(0.0, np.cumsum(c.durations))
    seg = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, max(c.durations.size - 1, 0))
    psi_t = np.full(t.size, np.nan)
    r_t = np.full(t.size, np.nan)
    scale_r = max(abs(res.r0), abs(res.r3), float(np.max(np.abs(res.r))), 1e-300)
    scale_psi = max(abs(res.psi3 - res.psi0), scale_r * res.duration, 1e-300)
    y = np.array([0.0, res.r0])
    peak = abs(res.r0)

    def cross(s, yy, *args):
        return yy[1]

    cross.terminal = True
    for k, h in enumerate(c.durations):
        u0 = float(c.u[k])
        w = float(c.du_dt[k]) if c.slew else 0.0

        def rhs(s, yy, u0=u0, w=w):
            r = yy[1]
            return [r, a * r * abs(r) + b * r + (u0 + w * s) / alpha]

        local = t[seg == k] - edges[k]
        lam = abs(b) + 2.0 * abs(a) * scale_r  # the largest decay rate of the rate (1/s)
        method = "DOP853" if h * lam < 1e4 else "Radau"
        s0 = 0.0
        while s0 < h:
            sol = solve_ivp(rhs, (s0, h), y, method=method, rtol=1e-12,
                            atol=[1e-14 * scale_psi, 1e-14 * scale_r],
                            events=cross if y[1] != 0.0 else None, dense_output=True)
            assert sol.status >= 0, sol.message
            s1 = float(sol.t[-1])
            sel = (local >= s0) & (local <= s1)
            if np.any(sel):
                yy = sol.sol(local[sel])
                idx = np.flatnonzero(seg == k)[sel]
                psi_t[idx], r_t[idx] = yy[0], yy[1]
            peak = max(peak, float(np.max(np.abs(sol.y[1]))))
            y = sol.y[:, -1].copy()
            if sol.status == 1:
                y[1] = 0.0
            s0 = s1
    dop853_states.peak = peak
    return y[0], y[1], psi_t, r_t


def assert_honest(res: MinTimeResult, r_max: float | None = None,
                  u_rate_max: float | None = None) -> None:
    """A success is verified at the problem's own scale by an independent integration, and
    not shorter than plan()'s exact minimum; a failure says why and never carries tot's
    verified-stall status."""
    assert isinstance(res.message, str) and res.message
    if not res.success:
        assert res.status != "Solved_To_Double_Precision", res.message
        return
    dpsi = res.psi3 - res.psi0
    try:
        T_star = plan(res.model, 0.0, dpsi, res.r0, res.r3, r_max).duration
    except Exception:  # noqa: BLE001 - no exact bound for this request
        T_star = math.nan
    if math.isfinite(T_star):
        assert res.duration >= T_star * (1.0 - BOUND_MARGIN), (
            "a success shorter than the exact minimum", res.duration, T_star, res.message)
    t = np.linspace(0.0, res.duration, 401)[:-1]
    psi_end, r_end, psi_t, r_t = dop853_states(res, t)
    peak = dop853_states.peak
    span = max(abs(dpsi), float(np.nanmax(psi_t) - np.nanmin(psi_t)) if t.size else 0.0,
               abs(psi_end))
    rate = max(abs(res.r0), abs(res.r3), peak, abs(dpsi) / res.duration)
    miss = max(abs(psi_end - dpsi) / span, abs(r_end - res.r3) / rate)
    # the library's CVODES and DOP853 agree to ~1e-11; allow 10x the tolerance and 1e-9
    assert miss <= 10.0 * res.defect_tol + 1e-9, (
        "independent re-integration misses the target", miss, res.defect_tol, res.message)
    if r_max is not None:
        assert peak <= r_max * (1.0 + 10.0 * res.defect_tol) + 1e-12 * rate, (peak, r_max)
    u = res.control.u
    assert np.all(u <= res.model.u_max + 1e-12 * abs(res.model.u_max))
    assert np.all(u >= res.model.u_min - 1e-12 * abs(res.model.u_min))
    if u_rate_max is not None:
        assert np.all(np.abs(res.control.du_dt) <= u_rate_max * (1 + 1e-6))


# ---------------------------------------------------------------------- the issue's reproductions
def test_issue_repro_search_is_not_a_false_success():
    """Was: success=True with T 7.4e-5 shorter than plan()'s optimum (absolute defect 7.4e-8
    on a 1e-3 rad move, i.e. 7.4e-5 of it)."""
    ref = plan(STIFF, 0.0, 1e-3)
    res = solve_min_time(STIFF, 0.0, 1e-3, initial_guess="search")
    assert_honest(res)
    if not res.success:
        assert "defect" in res.message or "shorter than the exact minimum" in res.message
    else:  # should the search ever get it right, it must be right
        assert abs(res.duration / ref.duration - 1.0) <= 1e-8


def test_issue_repro_coarse_collocation_is_not_a_false_success():
    """Was: success=True, +4.3 %, with a re-integration defect of 10 % of the move."""
    res = solve_min_time(STIFF, 0.0, 1e-3, method="collocation", intervals=25)
    assert res.status == "Solve_Succeeded"  # Ipopt converged ...
    assert not res.success  # ... but the input misses the target at the problem's scale
    assert "defect" in res.message and "exceeds" in res.message
    assert res.defect > 1e-2  # ~10 % of the move / of the rate scale


def test_issue_repro_plan_guided_multiphase_is_verified():
    """The same stiff request from the closed form: a verified success, to 1e-10 of T*."""
    ref = plan(STIFF, 0.0, 1e-3)
    res = solve_min_time(STIFF, 0.0, 1e-3)
    assert res.success, res.message
    assert abs(res.duration / ref.duration - 1.0) <= 1e-10
    assert_honest(res)


def test_huge_move_converged_to_double_precision_is_said_honestly():
    """1000 rad: Ipopt stops with Search_Direction_Becomes_Too_Small although the point matches
    plan() to ~1e-12. Reported as a success with tot's own status, Ipopt's kept in info."""
    ref = plan(P, 0.0, 1000.0)
    res = solve_min_time(P, 0.0, 1000.0)
    assert res.success, res.message
    assert abs(res.duration / ref.duration - 1.0) <= 1e-10
    assert_honest(res)
    if res.info["ipopt_status"] == "Search_Direction_Becomes_Too_Small":
        assert res.status == "Solved_To_Double_Precision"
        assert "double precision" in res.message and "verified" in res.message
    else:
        assert res.status == res.info["ipopt_status"]


def _raw_and_request(dpsi: float) -> tuple[MinTimeSolver, dict[str, Any], _Request]:
    solver = MinTimeSolver("multiphase", prebuild=False)
    from tot_numeric._common import validate_request
    from tot_numeric.multiphase import plan_guess, structure_from_plan

    req = _Request(P, validate_request(P, 0.0, dpsi, 0.0, 0.0, None))
    structure = structure_from_plan(req.exact, P)
    nlp, _ = solver._nlp(structure)
    raw = nlp.solve(P, req.bc, plan_guess(req.exact, structure), warm=True)
    return solver, raw, req


def test_stalled_ipopt_is_a_success_only_when_verified():
    """The verdict on a stalled Ipopt step (status Search_Direction_Becomes_Too_Small): a
    success, with status Solved_To_Double_Precision, when the point passes every check; a
    failure with Ipopt's status when it does not (here: arcs 1 % too long)."""
    solver, raw, req = _raw_and_request(2.0)
    good = dict(raw, status="Search_Direction_Becomes_Too_Small", converged=False)
    good.pop("assessment", None)
    verdict = solver._assess(good, req)
    assert verdict["success"] and verdict["status"] == "Solved_To_Double_Precision"
    from tot_numeric.result import ControlHistory

    bad = dict(good, control=ControlHistory(durations=raw["control"].durations * 1.01,
                                            u=raw["control"].u))
    bad.pop("assessment", None)
    verdict = solver._assess(bad, req)
    assert not verdict["success"]
    assert verdict["status"] == "Search_Direction_Becomes_Too_Small"
    assert "exceeds" in verdict["message"]
    stalled_dual = dict(good, inf_du=1.0)  # not stationary: not accepted either
    stalled_dual.pop("assessment", None)
    assert not solver._assess(stalled_dual, req)["success"]


def test_a_verified_point_shorter_than_the_exact_minimum_is_a_failure():
    """Arcs shortened by 1e-6 of T: the re-integration misses by ~1e-6 relative, which a
    loose tolerance (here 1e-3) accepts; the exact bound does not."""
    _, raw, req = _raw_and_request(2.0)
    loose = MinTimeSolver("multiphase", prebuild=False, defect_tol=1e-3)
    from tot_numeric.result import ControlHistory

    short = dict(raw, duration=raw["duration"] * (1 - 1e-6),
                 control=ControlHistory(durations=raw["control"].durations * (1 - 1e-6),
                                        u=raw["control"].u))
    short.pop("assessment", None)
    verdict = loose._assess(short, req)
    assert verdict["verification"].defect <= 1e-3
    assert not verdict["success"]
    assert "shorter than the exact minimum" in verdict["message"]


def test_verifier_is_scale_aware_on_a_tiny_move():
    """A 1e-9 rad move with the switch moved by 1e-3 of the duration: an absolute tolerance of
    1e-6 rad would accept it (the miss is ~1e-12 rad); relative to the move it is ~1e-3."""
    ref = plan(P, 0.0, 1e-9)
    from tot_numeric.result import ControlHistory

    d = np.array([ph.duration for ph in ref.phases])
    u = np.array([ph.u for ph in ref.phases])
    r_nodes = np.array([abs(ph.r_end) for ph in ref.phases[:1]])
    exact = verify(P, 1e-9, 0.0, 0.0, None, ControlHistory(d, u), np.array([0.0, 1e-9]),
                   r_nodes)
    assert exact.defect < 1e-9, exact
    shift = 1e-3 * ref.duration
    wrong = verify(P, 1e-9, 0.0, 0.0, None,
                   ControlHistory(d + np.array([shift, -shift]), u),
                   np.array([0.0, 1e-9]), r_nodes)
    assert max(wrong.components.values()) < 1e-6  # what an absolute 1e-6 would have passed
    assert wrong.defect > 1e-4


# ---------------------------------------------------------------------- sibling classes
_SOLVERS: dict[tuple, MinTimeSolver] = {}


def _solver(method: str, intervals: int | None = None) -> MinTimeSolver:
    key = (method, intervals)
    if key not in _SOLVERS:
        _SOLVERS[key] = MinTimeSolver(method, intervals=intervals, prebuild=False)
    return _SOLVERS[key]


def _model(alpha: float) -> YawModel:
    return YawModel.from_coefficients(P.a, P.b, alpha, 30.0, -30.0, name=f"alpha {alpha:g}")


#: (id, model, psi0, psi3, r0, r3, r_max, method, N, u_rate_max, expected success)
#: ``expected`` is each row's measured outcome, required: True a verified success, False an
#: honest failure (some rows were false successes of the absolute tolerance before it became
#: relative). 18 rows once said None ("either, but honest") and passed whether the solver
#: succeeded or failed (issue 20, defect 14); their outcomes were measured (CasADi 3.8.2,
#: Ipopt 3.14) and are required now: 15 succeed, 3 fail honestly (huge-1e6-mp,
#: alpha-1e-8-coll50, coll2-pi). A change of outcome is a change of the solver to explain.
CLASSES = [
    # tiny moves: an absolute tolerance in rad says nothing below 1e-6 rad
    ("tiny-1e-9-mp", P, 0.0, 1e-9, 0.0, 0.0, None, "multiphase", None, None, True),
    ("tiny-1e-12-mp", P, 0.0, 1e-12, 0.0, 0.0, None, "multiphase", None, None, True),
    ("tiny-1e-9-coll12", P, 0.0, 1e-9, 0.0, 0.0, None, "collocation", 12, None, True),
    ("tiny-1e-12-coll3", P, 0.0, -1e-12, 0.0, 0.0, None, "collocation", 3, None, True),
    # huge moves
    ("huge-1e4-mp", P, 0.0, 1e4, 0.0, 0.0, None, "multiphase", None, None, True),
    ("huge-1e6-mp", P, 0.0, 1e6, 0.0, 0.0, None, "multiphase", None, None, False),
    ("huge-1e6-coll50", P, 0.0, -1e6, 0.0, 0.0, None, "collocation", 50, None, True),
    # tiny and huge inertia (time scales 1e-5 s and 1e6 s)
    ("alpha-1e-8-mp", _model(1e-8), 0.0, 1.0, 0.0, 0.0, None, "multiphase", None, None, True),
    ("alpha-1e-8-coll50", _model(1e-8), 0.0, 1.0, 0.0, 0.0, None, "collocation", 50, None,
     False),
    ("alpha-1e8-mp", _model(1e8), 0.0, 1.0, 0.0, 0.0, None, "multiphase", None, None, True),
    ("alpha-1e8-coll50", _model(1e8), 0.0, 1.0, 0.0, 0.0, None, "collocation", 50, None,
     True),
    # collocation at small N
    ("coll2-pi", P, 0.0, math.pi, 0.0, 0.0, None, "collocation", 2, None, False),
    ("coll3-overshoot", P, 0.0, 0.2, 1.0, 0.0, None, "collocation", 3, None, True),
    ("coll5-pi", P, 0.0, math.pi, 0.0, 0.0, None, "collocation", 5, None, True),
    # slew-limited solves (no closed form; plan()'s T* is still a lower bound)
    ("slew-1-coll5", P, 0.0, 1.0, 0.0, 0.0, None, "collocation", 5, 1.0, False),
    ("slew-1-coll5-rates", P, 0.0, 1.0, 0.5, -0.3, None, "collocation", 5, 1.0, False),
    ("slew-10-coll20", P, 0.0, 1.0, 0.0, 0.0, None, "collocation", 20, 10.0, True),
    ("slew-1e5-coll20-rates", P, 0.0, 1.0, 0.5, -0.3, None, "collocation", 20, 1e5, True),
    # moving boundary rates, near the terminal rates
    ("rates-near-terminal-mp", P, 0.0, 0.0, 1.287, -1.287, None, "multiphase", None, None,
     True),
    ("rates-near-terminal-coll50", P, 0.0, 0.0, 1.287, -1.287, None, "collocation", 50, None,
     True),
    ("rates-tiny-move-coll50", P, 0.0, 1e-6, -1.28, 1.28, None, "collocation", 50, None, True),
    # rate limits: small limits make every absolute tolerance loose
    ("rmax-1e-3-coll50", P, 0.0, 1.0, 0.0, 0.0, 1e-3, "collocation", 50, None, False),
    ("rmax-1e-3-mp", P, 0.0, 1.0, 0.0, 0.0, 1e-3, "multiphase", None, None, True),
    ("rmax-1e-6-mp", P, 0.0, 1.0, 0.0, 0.0, 1e-6, "multiphase", None, None, True),
    ("rmax-near-terminal-mp", P, 0.0, 20.0, 0.0, 0.0, 1.28783, "multiphase", None, None, True),
    # stiff model, large absolute heading offset
    ("stiff-coll50", STIFF, 0.0, 1e-3, 0.0, 0.0, None, "collocation", 50, None, False),
    ("offset-1e12-mp", P, 1e12, 1e12 + 1.0, 0.0, 0.0, None, "multiphase", None, None, True),
    ("offset-1e8-coll12", P, 1e8, 1e8 + 1e-3, 0.0, 0.0, None, "collocation", 12, None, True),
]


@pytest.mark.parametrize("case", CLASSES, ids=[c[0] for c in CLASSES])
def test_no_false_success(case):
    name, model, psi0, psi3, r0, r3, r_max, method, n, rate, expected = case
    res = _solver(method, n).solve(model, psi0, psi3, r0, r3, r_max, u_rate_max=rate)
    assert_honest(res, r_max, rate)
    assert res.success is expected, (name, res.message)
    if name == "rates-near-terminal-mp":
        # the end rate is 7e-4 rad/s from the terminal rate, where the arc creeps: on the
        # default mesh a rate error of 5e-12 (the discretisation's) moves the arrival 5.6e-10
        # earlier than T*, a failure; the same structure on the refined mesh (12 intervals per
        # arc) is verified
        first, *rest = res.info["candidates"]
        assert not first["success"] and first["duration"] < (1 - 1e-10) * plan(
            model, psi0, psi3, r0, r3).duration
        assert res.info["intervals"] == 12 and rest[-1]["success"]
    if name.startswith("offset"):  # headings come back absolute, every digit of the move kept
        assert res.psi[0] == psi0 and res.at(0.0).psi == psi0
        assert res.phases[-1].psi_end == pytest.approx(psi3, rel=0, abs=1e-9 * abs(psi3))


def test_every_class_row_has_a_required_outcome():
    """No row passes whatever the solver does: each states its outcome; 21 of the 28 succeed
    (verified), 7 fail honestly."""
    outcomes = [c[-1] for c in CLASSES]
    assert all(isinstance(o, bool) for o in outcomes)
    assert (len(outcomes), sum(outcomes)) == (28, 21)


def test_defect_is_relative_to_the_problem_scale():
    """``defect`` is the largest final-state error over its scale; the components and the
    scales are in info."""
    res = solve_min_time(P, 0.0, 0.5, 0.2, -0.1, method="collocation", intervals=30)
    comp, sc = res.info["defect_components"], res.info["scale"]
    assert res.defect == pytest.approx(max(comp["heading"] / sc.heading, comp["rate"] / sc.rate),
                                       rel=1e-12)
    assert sc.heading >= 0.5 and sc.rate >= 0.2
    assert res.success == (res.defect <= res.defect_tol)
