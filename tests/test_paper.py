"""The paper's equations (tot_closedform.paper) against an independent integration of the ODE.

One test per erratum of ``docs/errata.md`` that changes a number: the printed form must miss
the integrated solution (by a clear margin, or be undefined) and the corrected form must match
it (~1e-9). The integration is scipy's DOP853 at rtol = atol = 1e-12 of
``psi' = r, r' = a r|r| + b r + u/alpha`` (``tot_closedform.dynamics.yaw_acceleration``, the
model written once) with piecewise-constant torque; it shares no code with the equations under
test. Then: the ERRATA table's records against the same integration, the long-move
construction's trajectory interface against ``tot_closedform.plan(..., r_max=r1)`` (1e-12),
and the cost-of-cruise reference figures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import tot_closedform
import tot_closedform.paper as P
from tot_closedform import errors
from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel, load_vehicle
from tot_closedform.trajectory import Phase, TrajectoryState

TOL = 1e-9  # corrected form vs integration
MISS = 1e-2  # the printed form must miss by more than this (or be undefined)


# ------------------------------------------------------------------------ reference integrator
def _rhs(a: float, b: float, alpha: float, u: float):
    def f(_t, y):
        return [y[1], yaw_acceleration(y[1], u, a, b, alpha)]

    return f


def integrate(model: YawModel, t0: float, psi0: float, r0: float, u: float, t: np.ndarray):
    """(psi, r, rdot) at times ``t >= t0`` under the constant torque ``u`` (N m)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    a, b, al = model.a, model.b, model.alpha  # the raw coefficients only
    sol = solve_ivp(_rhs(a, b, al, u), (t0, max(float(t.max()), t0 + 1e-9)), [psi0, r0],
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    psi, r = sol.sol(t)
    return psi, r, yaw_acceleration(r, u, a, b, al)


def integrate_until(model: YawModel, psi0: float, r0: float, u: float, r_stop: float,
                    t_max: float = 60.0) -> tuple[float, float]:
    """(time, heading change) until ``r`` reaches ``r_stop`` under ``u``; (inf, inf) if never."""
    def ev(_t, y):
        return y[1] - r_stop

    ev.terminal = True
    sol = solve_ivp(_rhs(model.a, model.b, model.alpha, u), (0.0, t_max), [psi0, r0],
                    method="DOP853", rtol=1e-12, atol=1e-12, events=ev)
    if len(sol.t_events[0]) == 0:
        return math.inf, math.inf
    return float(sol.t_events[0][0]), float(sol.y_events[0][0][0] - psi0)


def integrate_pieces(model: YawModel, psi0: float, r0: float, pieces, t: np.ndarray):
    """(psi, r) at ``t`` for torque pieces ``[(t_start, t_end, u), ...]`` (contiguous)."""
    t = np.asarray(t, dtype=float)
    psi = np.full_like(t, np.nan)
    r = np.full_like(t, np.nan)
    y = [psi0, r0]
    for i, (ta, tb, u) in enumerate(pieces):
        if tb <= ta:
            continue
        sol = solve_ivp(_rhs(model.a, model.b, model.alpha, u), (ta, tb), y, method="DOP853",
                        rtol=1e-12, atol=1e-12, dense_output=True)
        last = i == len(pieces) - 1
        sel = (t >= ta) & ((t <= tb) if last else (t < tb))
        if sel.any():
            psi[sel], r[sel] = sol.sol(t[sel])
        y = list(sol.y[:, -1])
    return psi, r, np.array(y)


# ------------------------------------------------------------------------------- vehicles
PAPER = YawModel.paper()
R_INF = PAPER.terminal_rate_max


def with_bounds(u_max: float, u_min: float) -> YawModel:
    return YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, u_max, u_min)


LOG = with_bounds(30.0, -20.0)  # Delta2 >= 0: |u_min| <= alpha b^2/(4|a|) = 24.70 N m
NEG = with_bounds(20.0, -30.0)  # Delta4 >= 0, printed Delta3 > 0
ASYM = with_bounds(22.0, -33.0)  # asymmetric, Delta2 < 0 and Delta4 > 0 (mixed branches)


def miss(printed, truth) -> float:
    """Largest miss; inf when the printed form is undefined (NaN/inf) anywhere."""
    printed = np.asarray(printed, dtype=float)
    if not np.all(np.isfinite(printed)):
        return math.inf
    return float(np.max(np.abs(printed - truth)))


def err(corrected, truth) -> float:
    return float(np.max(np.abs(np.asarray(corrected, dtype=float) - truth)))


# ------------------------------------------------------------------------------ model facts
def test_paper_vehicle_numbers():
    assert PAPER.alpha == pytest.approx(13.16127, abs=1e-5)
    assert PAPER.a == pytest.approx(-0.269643, abs=1e-6)
    assert PAPER.b == pytest.approx(-1.422701, abs=1e-6)
    assert R_INF == pytest.approx(1.287836, abs=1e-6)
    assert P.delta1(PAPER) == pytest.approx(4.4826, abs=1e-4)
    assert P.delta2(PAPER) == pytest.approx(-0.4344, abs=1e-4)
    # Delta2 >= 0 iff |u_min| <= alpha b^2/(4|a|) = 24.70 N m
    u_crit = PAPER.alpha * PAPER.b ** 2 / (4 * abs(PAPER.a))
    assert u_crit == pytest.approx(24.70, abs=5e-3)
    assert P.delta2(with_bounds(30.0, -(u_crit - 1e-6))) > 0 > P.delta2(
        with_bounds(30.0, -(u_crit + 1e-6)))
    assert P.delta2(LOG) > 0 and P.delta4(NEG) > 0 and P.delta4(PAPER) < 0


def test_root_labels_are_swapped_but_harmless():
    x1, x2 = P.accel_roots(PAPER)
    assert x1 < 0 < x2 and x2 == pytest.approx(R_INF, rel=1e-15)  # paper: x1 > 0 > x2
    s1, s2 = P.decel_roots(LOG)
    assert s1 <= s2 <= 0  # paper: s1 > 0
    # every rate formula is symmetric in the labels
    t = np.linspace(0.0, 2.0, 9)
    _, r_ref, _ = integrate(PAPER, 0.0, 0.0, 0.0, PAPER.u_max, t)
    C1 = math.log(abs((x2 - x1) / (0.0 - x1) - 1.0)) / (PAPER.a * (x2 - x1))
    swapped = (x2 - x1) / (np.exp(PAPER.a * (x2 - x1) * (t + C1)) + 1.0) + x1
    assert err(swapped, r_ref) < TOL


# ------------------------------------------------------------- eq. 10-12 / A4-A8 acceleration
@pytest.mark.parametrize("model", [PAPER, ASYM], ids=["paper", "asym"])
def test_eq10_A4_exponent_sign(model):
    r0, t0, psi0 = 0.3, 0.5, 0.2
    t = np.linspace(t0, t0 + 3.0, 31)
    psi, r, rd = integrate(model, t0, psi0, r0, model.u_max, t)
    printed = P.r_accel(t, model, r0, t0, printed=True)
    assert abs(printed[0] - r0) > 0.1  # as printed, r(t0) != r0
    assert miss(printed, r) > 0.5
    assert err(P.r_accel(t, model, r0, t0), r) < TOL
    # eq. 11 (with C2, eq. 26) and eq. 12 are printed correctly
    assert err(P.psi_accel(t, model, psi0, r0, t0), psi) < TOL
    assert err(P.rdot_accel(t, model, r0, t0), rd) < TOL


def test_eq23_25_t1_star_psi1_star():
    for model in (PAPER, ASYM):
        r1 = 0.85 * model.terminal_rate_max
        t_hit, d_hit = integrate_until(model, 0.3, 0.1, model.u_max, r1)
        assert abs(P.t1_star(model, r1, r0=0.1) - t_hit) < TOL
        assert abs(P.psi1_star(model, r1, psi0=0.3, r0=0.1) - (0.3 + d_hit)) < TOL


# ---------------------------------------------------------- eq. 13-15 / A9-A12 the cruise
def test_eq13_A9_cruise_at_terminal_rate_is_never_reached():
    r_star = P.cruise_rate(PAPER, printed=True)  # A9: the root of a r^2 + b r + c1
    assert r_star == pytest.approx(R_INF, rel=1e-15)
    assert P.t1_star(PAPER, r_star) == math.inf  # eq. 23 at the printed r1*
    assert P.psi1_star(PAPER, r_star) == math.inf  # eq. 25
    # the integrated rate stays below r_inf ...
    t = np.linspace(0.0, 8.0, 81)
    _, r, _ = integrate(PAPER, 0.0, 0.0, 0.0, PAPER.u_max, t)
    assert np.all(R_INF - r > 1e-8) and R_INF - r[10] > 1e-2
    # ... and the time to get within eps of it grows like ln(1/eps)/sqrt(Delta1): unbounded
    times = []
    for eps in (1e-2, 1e-3, 1e-4):
        r1 = (1.0 - eps) * R_INF
        t_hit, _ = integrate_until(PAPER, 0.0, 0.0, PAPER.u_max, r1)
        # corrected: finite and right (the event time is only as good as atol / r'(r1))
        assert abs(P.t1_star(PAPER, r1) - t_hit) < 1e-8
        times.append(t_hit)
    steps = np.diff(times)
    assert np.allclose(steps, math.log(10.0) / math.sqrt(P.delta1(PAPER)), rtol=1e-3)
    # the construction refuses the printed cruise rate, naming r1
    with pytest.raises(InvalidParameterError) as ei:
        P.paper_trajectory(PAPER, 0.0, 10.0, r1=R_INF)
    assert ei.value.name == "r1" and "terminal rate" in str(ei.value)
    assert "infinite" in str(ei.value)


def test_section3_cruise_torque_is_the_holding_torque():
    r1 = 0.9 * R_INF
    t = np.linspace(0.0, 2.0, 21)
    _, r_zero, _ = integrate(PAPER, 0.0, 0.0, r1, P.u_cruise(PAPER, r1, printed=True), t)
    assert P.u_cruise(PAPER, r1, printed=True) == 0.0
    assert miss(P.r_cruise(t, r1), r_zero) > 0.5  # eq. 13's r = r1* does not hold with u = 0
    u_hold = P.u_cruise(PAPER, r1)
    assert u_hold == pytest.approx(-PAPER.alpha * (PAPER.a * r1 ** 2 + PAPER.b * r1), rel=1e-14)
    assert 0.0 < u_hold < PAPER.u_max
    _, r_hold, rd = integrate(PAPER, 0.0, 0.0, r1, u_hold, t)
    assert err(P.r_cruise(t, r1), r_hold) < TOL
    assert err(P.rdot_cruise(t), rd) < TOL  # eq. 15
    tr = P.paper_trajectory(PAPER, 0.0, 4.0, r1=r1)
    assert tr.u_cruise == u_hold
    cruise = next(p for p in tr.phases if p.kind == "hold")
    assert cruise.u == u_hold
    assert np.all(tr.at(np.linspace(cruise.t_start, cruise.t_end, 5)[1:-1]).u == u_hold)
    # what the printed torque 0 gives (the paper's own A16 with c = 0): r decays, integrated
    r_printed = P.r_under_cruise_torque(t, PAPER, r1, 0.0, printed=True)
    assert err(r_printed, r_zero) < TOL
    assert miss(r_printed, r_hold) > 0.5
    assert err(P.r_under_cruise_torque(t, PAPER, r1, 0.0), r_hold) < TOL
    # b = 0 (a double root of r' at 0): r = r1/(1 - a r1 t)
    b0 = YawModel.from_coefficients(-0.3, 0.0, 2.0, 1.0, -1.0)
    _, r_b0, _ = integrate(b0, 0.0, 0.0, 0.8, 0.0, t)
    assert err(P.r_under_cruise_torque(t, b0, 0.8, 0.0, printed=True), r_b0) < TOL


def test_A11_C5():
    r1 = 0.9 * R_INF
    t1, p1 = P.t1_star(PAPER, r1), P.psi1_star(PAPER, r1)
    t = np.linspace(t1, t1 + 2.0, 21)
    psi, _, _ = integrate(PAPER, t1, p1, r1, P.u_cruise(PAPER, r1), t)
    printed = P.psi_cruise(t, r1, p1, t1, printed=True)
    assert np.allclose(printed, p1)  # C5 = psi1* - r1* t freezes the heading
    assert miss(printed, psi) > 1.0
    assert err(P.psi_cruise(t, r1, p1, t1), psi) < TOL


# ------------------------------------------------ eq. 16-18 / A16-A20 braking, Delta2 >= 0
def _brake(model, domain=1, frac=0.8):
    x2 = P.accel_roots(model, domain)[1]
    r1 = domain * frac * abs(x2)
    t2, psi2 = 1.0, 0.5
    T = P.decel_time(model, r1, 0.0, domain)
    t = np.linspace(t2, t2 + T, 31)
    u = model.u_min if domain == 1 else model.u_max
    psi, r, rd = integrate(model, t2, psi2, r1, u, t)
    return r1, t2, psi2, t, psi, r, rd


def test_eq16_A16_sign_of_first_term():
    r1, t2, psi2, t, psi, r, _ = _brake(LOG)
    assert miss(P.r_decel(t, LOG, r1, t2, printed=True), r) > 1.0
    assert err(P.r_decel(t, LOG, r1, t2), r) < TOL
    # eq. 17 / A18-A19 are printed correctly
    assert err(P.psi_decel(t, LOG, psi2, r1, t2), psi) < TOL


def test_A17_C3():
    r1, t2, _, t, _, r, _ = _brake(LOG)
    c3p = P.c3_constant(LOG, r1, t2, printed=True)
    c3 = P.c3_constant(LOG, r1, t2)
    assert abs(c3p - c3) > 0.05
    A, (s1, s2) = LOG.a, P.decel_roots(LOG)

    def a16(C3):  # A16 (corrected) with a given C3
        return (s2 - s1) / (np.exp(A * (s1 - s2) * (t + C3)) - 1.0) + s2

    assert miss(a16(c3p), r) > 0.1
    assert err(a16(c3), r) < TOL
    assert err(P.r_decel(t, LOG, r1, t2, c3=c3p), a16(c3p)) < 1e-12  # the table's printed form
    assert miss(P.r_decel(t, LOG, r1, t2, c3=c3p), r) > 0.1
    # eq. 29 is the corrected A17
    assert t2 + c3 == pytest.approx(math.log(abs((r1 - s1) / (r1 - s2))) / (A * (s1 - s2)),
                                    abs=1e-14)


def test_eq18_A20_sign():
    r1, t2, _, t, _, _, rd = _brake(LOG)
    printed = P.rdot_decel(t, LOG, r1, t2, printed=True)
    assert np.all(printed > 0) and np.all(rd < 0)  # printed r' is positive while braking
    assert miss(printed, rd) > 1.0
    assert err(P.rdot_decel(t, LOG, r1, t2), rd) < TOL


def test_eq30_33_log_case_printed_correctly():
    r1, r3 = 0.8 * LOG.terminal_rate_max, 0.1
    t_hit, d_hit = integrate_until(LOG, 0.0, r1, LOG.u_min, r3)
    assert abs(P.decel_time(LOG, r1, r3) - t_hit) < TOL
    assert abs(P.dpsi3_star(LOG, r1, r3) - d_hit) < TOL
    assert P.decel_time(LOG, r1, r3, printed=True) == P.decel_time(LOG, r1, r3)
    # eq. 27: dpsi3* = psi_d3(t3) - psi_d3(t2) (eq. 17), with t3 + C3 of eq. 28
    t2 = 0.7
    t3 = P.t3_time(t2, LOG, r1, r3)
    s1, s2 = P.decel_roots(LOG)
    c3 = P.c3_constant(LOG, r1, t2)
    assert t3 + c3 == pytest.approx(math.log(abs((r3 - s1) / (r3 - s2))) / (LOG.a * (s1 - s2)),
                                    abs=1e-14)
    psi = P.psi_decel(np.array([t2, t3]), LOG, 0.0, r1, t2)
    assert psi[1] - psi[0] == pytest.approx(P.dpsi3_star(LOG, r1, r3), abs=1e-14)
    assert P.r_decel(t3, LOG, r1, t2) == pytest.approx(r3, abs=1e-14)


# --------------------------------------------- Section 3.3 / A21-A26 braking, Delta2 < 0
def test_section33_printed_case_does_not_apply_to_the_paper_vehicle():
    assert P.delta2(PAPER) < 0
    assert all(math.isnan(s) for s in P.decel_roots(PAPER))  # A15's roots are complex
    r1, t2, _, t, _, r, _ = _brake(PAPER)
    with pytest.raises(InvalidParameterError):
        P.r_decel(t, PAPER, r1, t2)  # the A.3.1 forms are refused, not silently NaN
    assert err(P.r_decel_tan(t, PAPER, r1, t2), r) < TOL


def test_A22_A23_coefficient():
    r1, t2, _, t, _, r, _ = _brake(PAPER)
    assert miss(P.r_decel_tan(t, PAPER, r1, t2, printed=True), r) > 0.1
    assert err(P.r_decel_tan(t, PAPER, r1, t2), r) < TOL
    assert P.r_decel_tan(t2, PAPER, r1, t2) == pytest.approx(r1, abs=1e-14)


def test_A24_A25_coefficient():
    r1, t2, psi2, t, psi, _, _ = _brake(PAPER)
    assert miss(P.psi_decel_tan(t, PAPER, psi2, r1, t2, printed=True), psi) > 0.5
    assert err(P.psi_decel_tan(t, PAPER, psi2, r1, t2), psi) < TOL


def test_A26():
    r1, t2, _, t, _, _, rd = _brake(PAPER)
    assert miss(P.rdot_decel_tan(t, PAPER, r1, t2, printed=True), rd) > 1.0
    assert err(P.rdot_decel_tan(t, PAPER, r1, t2), rd) < TOL


def test_eq27_30_33_atan_forms_when_delta2_negative():
    r1, r3 = 0.8 * R_INF, 0.1
    assert math.isnan(P.decel_time(PAPER, r1, r3, printed=True))  # real logs undefined
    assert math.isnan(P.dpsi3_star(PAPER, r1, r3, printed=True))
    t_hit, d_hit = integrate_until(PAPER, 0.0, r1, PAPER.u_min, r3)
    assert abs(P.decel_time(PAPER, r1, r3) - t_hit) < TOL
    assert abs(P.dpsi3_star(PAPER, r1, r3) - d_hit) < TOL


# ------------------------------------------------------------------ Section 3.4 long move
def _critical_distance(model, r1):
    """D(r1) by integration: accelerate from rest to r1, brake from r1 to rest."""
    _, d_up = integrate_until(model, 0.0, 0.0, model.u_max, r1)
    _, d_dn = integrate_until(model, 0.0, r1, model.u_min, 0.0)
    return d_up + d_dn


def test_long_move_test_with_nonzero_psi0():
    r1 = 0.9 * R_INF
    D = _critical_distance(PAPER, r1)
    for psi0 in (-1.0, 1.0):
        p1 = P.psi1_star(PAPER, r1, psi0)
        d3 = P.dpsi3_star(PAPER, r1)
        assert abs((p1 - psi0) + d3 - D) < TOL
        assert abs(P.long_move_threshold(psi0, p1, d3) - (psi0 + D)) < TOL
        assert abs(P.long_move_threshold(psi0, p1, d3, printed=True) - (2 * psi0 + D)) < TOL
        # psi0 = -1: a short move the printed test calls long; psi0 = +1: the reverse
        psi3 = psi0 + D + (-0.05 if psi0 < 0 else 0.05)
        truth = psi3 - psi0 > D
        assert P.is_long_move(psi0, psi3, p1, d3) == truth
        assert P.is_long_move(psi0, psi3, p1, d3, printed=True) != truth
        if not truth:
            # the printed test would send it to eq. 32: a negative cruise
            t1 = P.t1_star(PAPER, r1)
            assert P.t2_time(t1, psi3, p1, d3, r1) < t1
            with pytest.raises(P.ShortMoveError) as ei:
                P.paper_trajectory(PAPER, psi0, psi3, r1=r1)
            e = ei.value
            assert isinstance(e, InvalidParameterError) and isinstance(e, ValueError)
            assert e.critical_distance == pytest.approx(D, abs=TOL)
            assert e.psi1_star == p1 and e.dpsi3_star == d3
            assert f"{e.critical_distance:.12g}" in str(e)
        else:
            tr = P.paper_trajectory(PAPER, psi0, psi3, r1=r1)
            _, _, y_end = integrate_pieces(PAPER, psi0, 0.0, _pieces(tr),
                                           np.array([tr.duration]))
            assert abs(y_end[0] - psi3) < TOL and abs(y_end[1]) < TOL


# --------------------------------------------------------------- Appendix B (r < 0)
def test_B_A27_delta3():
    # symmetric bounds: the printed Delta3 = b^2 + 4 a c1 is negative, against A27's "> 0"
    assert P.delta3(PAPER, printed=True) < 0 < P.delta3(PAPER)
    # the negative terminal rate under u_min, integrated, is the root of -a r^2 + b r + c2
    t = np.array([40.0])
    for model in (NEG, ASYM):
        _, r_end, _ = integrate(model, 0.0, 0.0, 0.0, model.u_min, t)
        A = -model.a
        d3p = P.delta3(model, printed=True)  # < 0 for u_max > 24.70 N m: no real root at all
        printed_root = (-model.b - math.sqrt(d3p)) / (2 * A) if d3p >= 0 else math.nan
        assert not abs(printed_root - r_end[0]) <= 0.2
        assert abs(P.accel_roots(model, -1)[1] - r_end[0]) < TOL
        assert P.accel_roots(model, -1)[1] == pytest.approx(model.terminal_rate_min, rel=1e-14)
    # the negative-domain acceleration from rest with the printed and the corrected Delta3
    t = np.linspace(0.0, 3.0, 31)
    _, r, _ = integrate(NEG, 0.0, 0.0, 0.0, NEG.u_min, t)
    assert P.delta3(NEG, printed=True) > 0  # real printed roots: the printed form is defined
    assert miss(P.r_accel_b(t, NEG, printed_delta3=True), r) > 1.0
    assert err(P.r_accel_b(t, NEG), r) < TOL


def test_B_quadratic_sign():
    t = np.linspace(0.0, 3.0, 31)
    for model in (PAPER, NEG):
        psi, r, rd = integrate(model, 0.0, 0.2, -0.1, model.u_min, t)
        x1p, x2p = P.accel_roots(model, -1, printed=True)  # A27-A28 as printed: a (r-x1)(r-x2)
        assert np.all(np.isnan([x1p, x2p])) or min(abs(x1p - r[-1]), abs(x2p - r[-1])) > 0.2
        assert err(P.r_accel(t, model, -0.1, 0.0, domain=-1), r) < TOL
        assert err(P.psi_accel(t, model, 0.2, -0.1, 0.0, domain=-1), psi) < TOL
        assert err(P.rdot_accel(t, model, -0.1, 0.0, domain=-1), rd) < TOL
    _, r, _ = integrate(PAPER, 0.0, 0.0, -0.1, PAPER.u_min, t)
    assert miss(P.r_accel_b(t, PAPER, -0.1, printed_quadratic=True), r) > 0.5
    assert err(P.r_accel_b(t, PAPER, -0.1), r) < TOL
    (case,) = _erratum("B-quadratic").evaluate()
    _, r, _ = integrate(PAPER, 0.0, 0.0, 0.0, PAPER.u_min, case.x)
    assert miss(case.printed, r) > 1.0 and err(case.corrected, r) < TOL


def test_A31_and_B3_braking():
    # Delta4 < 0 (paper vehicle): A22-A26 with a -> -a
    r1, t2, psi2, t, psi, r, rd = _brake(PAPER, domain=-1)
    assert r1 < 0 and P.delta4(PAPER) < 0
    assert err(P.r_decel_tan(t, PAPER, r1, t2, domain=-1), r) < TOL
    assert err(P.psi_decel_tan(t, PAPER, psi2, r1, t2, domain=-1), psi) < TOL
    assert err(P.rdot_decel_tan(t, PAPER, r1, t2, domain=-1), rd) < TOL
    # the literal A31 integral, (1/a) int dr/((r - s1) + (r - s2)), misses
    S = -PAPER.b / PAPER.a  # s1 + s2 of A30
    literal = 0.5 * S + (r1 - 0.5 * S) * np.exp(2 * PAPER.a * (t - t2))
    assert miss(literal, r) > 0.5
    assert err(P.r_decel_a31(t, PAPER, r1, t2), literal) < 1e-12  # the table's printed form
    # Delta4 >= 0: A16-A20 with a -> -a
    r1, t2, psi2, t, psi, r, rd = _brake(NEG, domain=-1)
    assert err(P.r_decel(t, NEG, r1, t2, domain=-1), r) < TOL
    assert err(P.psi_decel(t, NEG, psi2, r1, t2, domain=-1), psi) < TOL
    assert err(P.rdot_decel(t, NEG, r1, t2, domain=-1), rd) < TOL


# ------------------------------------------------------------- the three-period profile
# (model, psi0, psi3, r1 / r_inf, r0, r3), named
CASES = {
    "paper-quarter-turn": (PAPER, 0.0, math.pi / 2, 0.9, 0.0, 0.0),
    "paper-full-turn-moving-ends": (PAPER, 0.7, 0.7 + 2 * math.pi, 0.5, 0.2, 0.1),
    "log-braking-r3": (LOG, -0.4, 3.0, 0.8, 0.0, 0.3),
    "negative-log-braking": (ASYM, 1.0, -3.0, 0.85, -0.2, 0.0),  # Appendix B, Delta4 > 0
    "negative-tan-braking": (PAPER, 0.0, -5.0, 0.95, 0.0, -0.5),  # Appendix B, Delta4 < 0
}
CASE_PARAMS = [pytest.param(c, id=name) for name, c in CASES.items()]


def _build(case):
    model, psi0, psi3, k, r0, r3 = case
    domain = 1 if psi3 >= psi0 else -1
    rinf = model.terminal_rate_max if domain > 0 else -model.terminal_rate_min
    return P.paper_trajectory(model, psi0, psi3, r0, r3, r1=k * rinf)


def _pieces(tr):
    """Torque pieces ``(t_start, t_end, u)`` of the trajectory's phases (s from the start)."""
    return [(p.t_start, p.t_end, p.u) for p in tr.phases]


def _sample_times(tr, n=61):
    t = np.linspace(0.0, tr.duration, n)[:-1]  # from the end on, the final state is held
    keep = np.min(np.abs(t[:, None] - np.array(tr.switch_times)[None, :]), axis=1) > 1e-9
    return t[keep]


@pytest.mark.parametrize("case", CASE_PARAMS)
def test_paper_trajectory_forward_integration(case):
    model, psi0, psi3, _, r0, r3 = case
    tr = _build(case)
    domain = 1 if psi3 >= psi0 else -1
    assert tr.domain == domain and tr.t0 < tr.t1 < tr.t2 < tr.t3
    bangs = ["bang+", "bang-"][::domain]
    assert [p.kind for p in tr.phases] == [bangs[0], "hold", bangs[1]]
    assert [p.role for p in tr.phases] == ["accelerate", "cruise", "brake"]
    assert [p.u for p in tr.phases] == [tr.u_accel, tr.u_cruise, tr.u_brake]
    t = _sample_times(tr)
    psi, r, y_end = integrate_pieces(model, psi0, r0, _pieces(tr), t)
    st = tr.at(t)
    assert err(st.psi, psi) < TOL and err(st.r, r) < TOL
    assert err(st.rdot, model.f(r, st.u)) < TOL
    assert abs(y_end[0] - psi3) < TOL and abs(y_end[1] - r3) < TOL
    end = tr.at(tr.duration)
    assert end.psi == pytest.approx(psi3, abs=1e-12) and end.r == pytest.approx(r3, abs=1e-12)
    # each phase's recorded end state is the integrated one
    for p in tr.phases:
        _, _, y = integrate_pieces(model, p.psi_start, p.r_start, [(0.0, p.duration, p.u)],
                                   np.array([p.duration]))
        assert abs(y[0] - p.psi_end) < TOL and abs(y[1] - p.r_end) < TOL


def test_negative_move_equals_mirrored_positive_move():
    tn = P.paper_trajectory(ASYM, 0.3, -4.0, -0.1, -0.2, r1=0.9)
    tp = P.paper_trajectory(ASYM.mirrored(), -0.3, 4.0, 0.1, 0.2, r1=0.9)
    for x, y in ((tn.t1, tp.t1), (tn.t2, tp.t2), (tn.t3, tp.t3)):
        assert x == pytest.approx(y, abs=1e-12)
    assert tn.duration == pytest.approx(tp.duration, abs=1e-12)
    assert tn.switch_times == pytest.approx(tp.switch_times, abs=1e-12)
    t = _sample_times(tn)
    sn, sp = tn.at(t), tp.at(t)
    for q in ("psi", "r", "rdot", "u"):
        assert err(getattr(sn, q), -getattr(sp, q)) < 1e-11
    assert tn.branch == "log" and P.paper_trajectory(ASYM, 0.0, 4.0, r1=0.9).branch == "tan"


def test_invalid_inputs():
    with pytest.raises(InvalidParameterError) as ei:
        P.paper_trajectory(PAPER, 0.0, 5.0, r1=1.01 * R_INF)
    assert ei.value.name == "r1"
    with pytest.raises(InvalidParameterError) as ei:
        P.paper_trajectory(PAPER, 0.0, 5.0, r0=0.6, r1=0.5)
    assert ei.value.name == "r0"
    with pytest.raises(InvalidParameterError) as ei:
        P.paper_trajectory(PAPER, 0.0, 5.0, r3=-0.1, r1=0.5)
    assert ei.value.name == "r3"
    with pytest.raises(InvalidParameterError):
        P.paper_trajectory(PAPER, 0.0, 5.0, r1=-0.5)
    with pytest.raises(InvalidParameterError):
        P.paper_trajectory(PAPER, 0.0, math.nan, r1=0.5)
    with pytest.raises(InvalidParameterError):
        P.paper_trajectory(YawModel.from_coefficients(0.0, -1.0, 1.0, 1.0, -1.0), 0.0, 5.0,
                           r1=0.5)
    with pytest.raises(P.ShortMoveError):
        P.paper_trajectory(PAPER, 0.0, 0.0, r1=0.5)
    with pytest.raises(InvalidParameterError) as ei:
        P.t1_star(PAPER, 1.1 * R_INF)
    assert ei.value.name == "r1"
    with pytest.raises(InvalidParameterError) as ei:
        P.r_accel(0.0, PAPER, r0=1.1 * R_INF)
    assert ei.value.name == "r0"
    with pytest.raises(InvalidParameterError):
        P.r_accel(0.0, PAPER, domain=0)


def test_argument_order_r1_is_keyword_only():
    # model, psi0, psi3, r0, r3 like plan(); the old positional (..., r1, r0, r3) is refused
    with pytest.raises(TypeError):
        P.paper_trajectory(PAPER, 0.0, 5.0, 0.5, 0.0, 0.0)
    with pytest.raises(TypeError):
        P.paper_trajectory(PAPER, 0.0, 5.0)  # r1 is required
    tr = P.paper_trajectory(PAPER, 0.0, 5.0, 0.1, 0.2, r1=0.5)
    assert (tr.r0, tr.r3, tr.r1) == (0.1, 0.2, 0.5)


# ------------------------------------------------------------------- against plan()
def _assert_same_trajectory(tr, ref, tol=1e-12):
    """``tr`` (the paper's construction) and ``ref`` (plan()) share the trajectory interface:
    the same duration, switch times (relative), phases (kind, exact durations, torques, end
    states) and states at(t), to ``tol``."""
    assert abs(tr.duration - ref.duration) < tol
    assert len(tr.switch_times) == len(ref.switch_times)
    assert np.allclose(tr.switch_times, ref.switch_times, rtol=0.0, atol=tol)
    assert [p.kind for p in tr.phases] == [p.kind for p in ref.phases]
    assert [p.role for p in tr.phases] == [p.role for p in ref.phases]
    for p, q in zip(tr.phases, ref.phases, strict=True):
        assert isinstance(p, Phase)
        for f in ("t_start", "duration", "r_start", "r_end", "psi_start", "psi_end"):
            assert abs(getattr(p, f) - getattr(q, f)) < tol, f
        assert abs(p.u - q.u) < 1e-9 * max(1.0, abs(q.u))
    T = ref.duration
    edges = np.array([0.0, T, *ref.switch_times])
    t = np.concatenate([np.linspace(-0.5, T + 0.5, 2001), edges + 1e-6, edges - 1e-6])
    t = t[np.min(np.abs(t[:, None] - edges[None, :]), axis=1) > 1e-9]  # not on a jump of u
    sp, sr = tr.at(t), ref.at(t)
    assert isinstance(sp, TrajectoryState)
    for q in ("psi", "r", "rdot", "u"):
        assert getattr(sp, q).shape == t.shape
        assert err(getattr(sp, q), getattr(sr, q)) < (1e-9 * max(1.0, abs(tr.u_accel))
                                                      if q == "u" else tol), q
    # on the jumps themselves psi and r are continuous; the vectorised at() of a 2-d array
    te = np.stack([edges, edges])
    se, sre = tr.at(te), ref.at(te)
    assert se.psi.shape == te.shape
    assert err(se.psi, sre.psi) < tol and err(se.r, sre.r) < tol
    assert tr.at(0.5 * T).psi.shape == ()


@pytest.mark.parametrize("case", CASE_PARAMS)
def test_agrees_with_plan(case):
    from tot_closedform import plan

    model, psi0, psi3, _, r0, r3 = case
    tr = _build(case)
    ref = plan(model, psi0, psi3, r0, r3, r_max=abs(tr.r1))
    assert len(ref.switch_times) == 2
    assert abs(tr.t1 - ref.switch_times[0]) < 1e-12
    assert abs(tr.t2 - ref.switch_times[1]) < 1e-12
    assert abs(tr.t3 - ref.duration) < 1e-12
    assert abs(tr.r1 - ref.switch_rate) < 1e-12
    assert [p[:1] + p[-1:] for p in ref.phases] == [p[:1] + p[-1:] for p in tr.phases]
    assert [p.role for p in ref.phases] == ["accelerate", "cruise", "brake"]
    assert [p.u for p in ref.phases] == pytest.approx([tr.u_accel, tr.u_cruise, tr.u_brake],
                                                      abs=1e-9)
    t = _sample_times(tr)
    sp, sr = tr.at(t), ref.at(t)
    for q in ("psi", "r", "rdot", "u"):
        assert err(getattr(sp, q), getattr(sr, q)) < 1e-12, q
    _assert_same_trajectory(tr, ref)


@pytest.mark.parametrize("psi3, r0, r3", [(6.0, 1.0, 0.0), (6.0, 0.0, 1.0), (-6.0, -1.0, -1.0)],
                         ids=["starts-at-r1", "ends-at-r1", "negative-both-at-r1"])
def test_zero_duration_periods_are_dropped_like_plan(psi3, r0, r3):
    """``r0`` or ``r3`` equal to the cruise rate: that acceleration or braking has zero
    duration; like plan(), the phase is absent and there is one switch fewer."""
    from tot_closedform import plan

    tr = P.paper_trajectory(PAPER, 0.0, psi3, r0, r3, r1=1.0)
    ref = plan(PAPER, 0.0, psi3, r0, r3, r_max=1.0)
    assert all(p.duration > 0.0 for p in tr.phases)
    _assert_same_trajectory(tr, ref)


def test_phase_durations_are_exact_on_a_late_clock():
    """The durations come from the paper's terms (eq. 23-24, 32, 33), not from differences of
    the absolute t1, t2, t3: a start time t0 = 1e6 s changes the absolute times only."""
    a = P.paper_trajectory(PAPER, 0.0, 6.0, r1=1.0)
    b = P.paper_trajectory(PAPER, 0.0, 6.0, r1=1.0, t0=1e6)
    assert a.phases == b.phases and a.duration == b.duration
    assert a.switch_times == b.switch_times
    assert b.t0 == 1e6 and b.t1 - b.t0 == pytest.approx(a.phases[0].duration, abs=1e-9)
    assert b.t3 - b.t0 == pytest.approx(a.duration, abs=1e-9)
    t = np.linspace(0.0, a.duration, 101)
    for q in ("psi", "r", "rdot", "u"):
        assert np.array_equal(getattr(a.at(t), q), getattr(b.at(t), q))


def test_public_names():
    """The paper's names live in tot_closedform.paper, not at the package's top level."""
    for name in ("ERRATA", "Erratum", "ErratumCase", "PaperState", "PaperTrajectory",
                 "Reference", "paper_trajectory"):
        assert not hasattr(tot_closedform, name), name
        assert name == "PaperState" or name in P.__all__
    assert P.ShortMoveError is errors.ShortMoveError is tot_closedform.ShortMoveError
    for sub in ("equations", "construction", "errata"):
        mod = getattr(P, sub)
        for name in mod.__all__:
            assert getattr(P, name) is getattr(mod, name)


@pytest.mark.parametrize("dpsi, expected", [
    (math.pi / 2, {0.5: "41", 0.8: "4.7", 0.9: "0.72"}),
    (2 * math.pi, {0.5: "79", 0.8: "17.5", 0.9: "7.1", 0.99: "0.45"}),
])
def test_cost_of_cruising_below_the_terminal_rate(dpsi, expected):
    from tot_closedform import plan

    t_star = plan(PAPER, 0.0, dpsi, 0.0, 0.0).duration
    if dpsi == math.pi / 2:
        assert t_star == pytest.approx(1.93756, abs=1e-5)
    for k, pct in expected.items():  # docs/errata.md, percent to the digits given
        tr = P.paper_trajectory(PAPER, 0.0, dpsi, r1=k * R_INF)
        half_digit = 0.5 * 10.0 ** -(len(pct.split(".")[1]) if "." in pct else 0)
        assert abs(100.0 * (tr.duration / t_star - 1.0) - float(pct)) <= half_digit, k


# ----------------------------------------------------------------------- the ERRATA records
KEYS = {"root-labels", "6", "10/A4", "13-15/A9", "cruise-torque", "A11", "A12", "16", "A17",
        "18/A20", "3.3", "A22-A23", "A24-A25", "A26", "27-30,33", "long-move", "B/A27",
        "B-quadratic", "A31", "Section 5"}
NOTATION = {"root-labels", "6", "A12", "Section 5"}


def _erratum(key):
    return next(e for e in P.ERRATA if e.key == key)


def test_errata_table_complete():
    assert {e.key for e in P.ERRATA} == KEYS and len(P.ERRATA) == len(KEYS)
    for e in P.ERRATA:
        assert e.equation and e.printed and e.corrected
        assert e.changes_numbers == (e.key not in NOTATION)
        assert (e.evaluate() == ()) == (e.key in NOTATION)


def _truth(case, refs):
    """DOP853 along the case's reference arcs (see ErratumCase.reference)."""
    m = case.model
    if case.quantity in ("psi", "r", "rdot"):
        (ref,) = refs
        psi, r, rd = integrate(m, ref.t0, ref.psi0, ref.r0, ref.torque, case.x)
        return {"psi": psi, "r": r, "rdot": rd}[case.quantity]
    if case.quantity in ("duration", "distance"):
        (ref,) = refs
        t_hit, d_hit = integrate_until(m, ref.psi0, ref.r0, ref.torque, ref.stop_rate,
                                       t_max=30.0)
        return np.array([t_hit if case.quantity == "duration" else d_hit])
    D = sum(integrate_until(m, 0.0, ref.r0, ref.torque, ref.stop_rate)[1] for ref in refs)
    threshold = refs[0].psi0 + D
    return np.array([threshold]) if case.quantity == "threshold" else case.x > threshold


@pytest.mark.parametrize("vehicle", [None, "remus100_prestero", "remus100_fossen"])
@pytest.mark.parametrize("erratum", [e for e in P.ERRATA if e.changes_numbers],
                         ids=lambda e: e.key)
def test_errata_records_printed_misses_corrected_matches(erratum, vehicle):
    model = None if vehicle is None else load_vehicle(vehicle)
    cases = erratum.evaluate(model)
    assert cases
    for case in cases:
        assert case.key == erratum.key
        assert case.printed.shape == case.corrected.shape == case.x.shape
        assert case.unit == P.errata.UNITS[case.quantity]
        if model is not None:
            assert (case.model.a, case.model.b) == (model.a, model.b)
        if case.quantity == "long_move":  # verdicts, against D(r1) integrated
            r1 = 0.9 * case.model.terminal_rate_max
            truth = (case.x - (-1.0)) > _critical_distance(case.model, r1)
            assert np.array_equal(_truth(case, case.reference), truth)
            assert np.array_equal(case.corrected.astype(bool), truth)
            assert not np.array_equal(case.printed.astype(bool), truth)
            continue
        if case.quantity in ("duration", "distance") and case.reference_printed:
            # printed cruise rate r_inf: never reached (reference_printed), t1* and psi1* inf
            assert np.all(np.isinf(case.printed))
            assert case.reference_printed[0].stop_rate == pytest.approx(
                case.model.terminal_rate_max, rel=1e-14)
            assert err(case.corrected, _truth(case, case.reference)) < 1e-8
            continue
        assert miss(case.printed, _truth(case, case.reference)) > MISS
        assert err(case.corrected, _truth(case, case.reference)) < TOL
        if case.reference_printed:  # the printed value is what the printed claim gives
            assert err(case.printed, _truth(case, case.reference_printed)) < TOL


def test_cruise_torque_record_shows_what_torque_zero_gives():
    """Issue: the row showed printed = corrected = integrated = r1 yet said "printed wrong".
    The printed claim is the torque 0: its value is the rate that torque gives."""
    (case,) = _erratum("cruise-torque").evaluate()
    (claim,) = case.reference_printed
    assert claim.torque == 0.0
    assert case.reference[0].torque == P.u_cruise(PAPER, 0.9 * R_INF)  # the holding torque
    _, r_zero, _ = integrate(PAPER, claim.t0, claim.psi0, claim.r0, 0.0, case.x)
    assert err(case.printed, r_zero) < TOL
    assert case.printed[-1] < 0.1 * case.corrected[-1]  # decayed from r1 = 1.159 rad/s
    assert np.all(case.corrected == 0.9 * R_INF)


def test_long_move_threshold_record():
    threshold, verdicts = _erratum("long-move").evaluate()
    assert (threshold.quantity, verdicts.quantity) == ("threshold", "long_move")
    D = _critical_distance(PAPER, 0.9 * R_INF)
    assert abs(threshold.corrected[0] - (-1.0 + D)) < TOL
    assert abs(threshold.printed[0] - (-2.0 + D)) < TOL  # off by psi0 = -1 rad
