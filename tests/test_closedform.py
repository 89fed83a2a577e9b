"""Cross-validation of the closed-form planner against independent numerical integration,
textbook limits and optimality conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import integrate_phases
from scipy.integrate import solve_ivp

import tot_closedform as tc
from tot_closedform import YawModel, plan, plan_many

PAPER = YawModel.paper()
ASYM = YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, 30.0, -10.0, name="asym")
ASYM2 = YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, 8.0, -30.0, name="asym2")
D2POS = YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, 30.0, -20.0, name="D2>=0")
A0 = YawModel.from_coefficients(0.0, -1.4, 13.0, 30.0, -30.0, name="a=0")
B0 = YawModel.from_coefficients(-0.27, 0.0, 13.0, 30.0, -30.0, name="b=0")
DI = YawModel.from_coefficients(0.0, 0.0, 13.0, 30.0, -30.0, name="a=b=0")
DI_ASYM = YawModel.from_coefficients(0.0, 0.0, 2.0, 3.0, -1.0, name="a=b=0 asym")
TINY = YawModel.from_coefficients(-1e-12, -1e-12, 13.0, 30.0, -30.0, name="tiny")
PRESTERO = tc.load_vehicle("remus100_prestero")
FOSSEN = tc.load_vehicle("remus100_fossen")
RI = PAPER.terminal_rate_max
# anti-damping b > 0 (unstable in straight running; docs/model.md, "Anti-damping"): a REMUS-like
# rudder model (0.26 rad rudder, b = +0.8 1/s: the slowest brake at b/(2|a|) = 0.089 rad/s), an
# asymmetric one whose weak brake keeps 29 % of its torque there, and a thin brake margin (2 %)
UNSTABLE = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.26, -0.26, name="unstable")
UNSTABLE_ASYM = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.5, -0.05, name="unstable-asym")
UNSTABLE_THIN = YawModel.from_coefficients(-1.0, 2.0, 1.0, 1.5, -1.02, name="unstable-thin")
RU = UNSTABLE.terminal_rate_max

# the fixed cases by name: (model, psi0, psi3, r0, r3, r_max)
NAMED = {
    "paper-quarter-turn": (PAPER, 0.0, math.pi / 4, 0.0, 0.0, None),
    "paper-half-turn-pi/2": (PAPER, 0.0, math.pi / 2, 0.0, 0.0, None),
    "paper-pi": (PAPER, 0.0, math.pi, 0.0, 0.0, None),
    "paper-2pi": (PAPER, 0.0, 2 * math.pi, 0.0, 0.0, None),
    "paper-20rad-from-1": (PAPER, 1.0, 21.0, 0.0, 0.0, None),
    "paper-1000rad": (PAPER, 0.0, 1e3, 0.0, 0.0, None),
    "paper-minus-1000rad": (PAPER, 0.0, -1e3, 0.0, 0.0, None),
    "paper-1e-9rad": (PAPER, 0.0, 1e-9, 0.0, 0.0, None),
    "paper-minus-1e-9rad": (PAPER, 0.0, -1e-9, 0.0, 0.0, None),
    "paper-negative-2.3rad": (PAPER, 0.3, -2.0, 0.0, 0.0, None),
    "paper-zero-move": (PAPER, 0.0, 0.0, 0.0, 0.0, None),
    "paper-same-heading-turning-go-back": (PAPER, 0.0, 0.0, 0.8, 0.0, None),
    "paper-same-heading-same-rate-full-loop": (PAPER, 0.0, 0.0, 0.5, 0.5, None),
    "paper-from-moving": (PAPER, 0.0, 2.0, 0.5, 0.0, None),
    "paper-to-moving": (PAPER, 0.0, 2.0, 0.0, 0.7, None),
    "paper-moving-to-moving": (PAPER, 0.0, 2.0, 1.0, 1.0, None),
    "paper-overshoot-through-zero": (PAPER, 0.0, 0.1, 1.2, 0.0, None),  # overshoot: r crosses zero
    "paper-reversal": (PAPER, 0.0, -1.0, 1.0, 0.0, None),  # reversal
    "paper-reversal-other-way": (PAPER, 0.0, 1.0, -1.0, 0.0, None),  # reversal, other way
    "paper-both-ends-moving-opposite": (PAPER, 0.0, -0.5, 0.5, -0.5, None),
    "paper-negative-to-positive": (PAPER, 0.0, 3.0, -1.0, 1.2, None),
    "paper-both-negative": (PAPER, 0.0, -3.0, -1.0, -1.0, None),
    "paper-both-negative-short": (PAPER, 0.0, -0.05, -1.0, -1.0, None),
    "paper-both-positive-short": (PAPER, 0.0, 0.05, 1.0, 1.0, None),
    "paper-limit-0.5": (PAPER, 0.0, 2 * math.pi, 0.0, 0.0, 0.5),
    "paper-limit-0.9-terminal": (PAPER, 0.0, 2 * math.pi, 0.0, 0.0, 0.9 * RI),
    "paper-limit-0.9-terminal-negative": (PAPER, 0.0, -2 * math.pi, 0.0, 0.0, 0.9 * RI),
    "paper-limit-slack": (PAPER, 0.0, 0.3, 0.0, 0.0, 0.5),  # limit does not bind
    "paper-start-at-limit": (PAPER, 0.0, 5.0, 0.5, 0.2, 0.5),  # start at the limit
    "paper-limit-moving-negative": (PAPER, 0.0, -5.0, 0.4, -0.5, 0.5),
    "paper-limit-1000rad": (PAPER, 0.0, 1e3, 0.0, 0.0, 1.0),
    "asym-3rad": (ASYM, 0.0, 3.0, 0.0, 0.0, None),
    "asym-minus-3rad": (ASYM, 0.0, -3.0, 0.0, 0.0, None),
    "asym-short-moving": (ASYM, 0.0, 0.2, 1.0, -0.3, None),
    "asym2-3rad": (ASYM2, 0.0, 3.0, 0.0, 0.0, None),
    "asym2-limit-moving": (ASYM2, 0.0, -3.0, 0.2, 0.0, 0.8),
    "d2pos-pi": (D2POS, 0.0, math.pi, 0.0, 0.0, None),
    "d2pos-minus-pi-moving": (D2POS, 0.0, -math.pi, 0.3, 0.0, None),
    "a0-4rad": (A0, 0.0, 4.0, 0.0, 0.0, None),
    "a0-minus-4rad-moving": (A0, 0.0, -4.0, 1.0, 0.5, None),
    "b0-4rad": (B0, 0.0, 4.0, 0.0, 0.0, None),
    "b0-short-moving": (B0, 0.0, 0.3, 2.0, -1.0, None),
    "di-4rad": (DI, 0.0, 4.0, 0.0, 0.0, None),
    "di-minus-4rad-moving": (DI, 0.0, -4.0, 1.0, -2.0, None),
    "di-limit": (DI, 0.0, 4.0, 0.0, 0.0, 1.0),
    "di-asym-2rad": (DI_ASYM, 0.0, 2.0, 0.0, 0.0, None),
    "tiny-damping-4rad": (TINY, 0.0, 4.0, 0.0, 0.0, None),
    "prestero-pi/2": (PRESTERO, 0.0, math.pi / 2, 0.0, 0.0, None),
    "prestero-minus-pi-limit": (PRESTERO, 0.0, -math.pi, 0.2, 0.0, 0.4),
    "fossen-pi/2": (FOSSEN, 0.0, math.pi / 2, 0.0, 0.0, None),
    "fossen-10rad-moving": (FOSSEN, 0.0, 10.0, 0.1, -0.1, None),
    "unstable-10deg": (UNSTABLE, 0.0, math.radians(10), 0.0, 0.0, None),
    "unstable-90deg": (UNSTABLE, 0.0, math.pi / 2, 0.0, 0.0, None),
    "unstable-minus-180deg": (UNSTABLE, 0.0, -math.pi, 0.0, 0.0, None),
    "unstable-100rad": (UNSTABLE, 0.0, 100.0, 0.0, 0.0, None),
    "unstable-1e-6rad": (UNSTABLE, 0.0, 1e-6, 0.0, 0.0, None),
    "unstable-reversal": (UNSTABLE, 0.0, -0.5, 0.2, 0.0, None),
    "unstable-overshoot-through-zero": (UNSTABLE, 0.0, 0.01, 0.3, 0.0, None),
    "unstable-both-ends-moving": (UNSTABLE, 0.0, 0.3, 0.1, -0.05, None),
    "unstable-from-beyond-terminal": (UNSTABLE, 0.0, 2.0, 1.5 * RU, 0.0, None),
    "unstable-limit-below-peak": (UNSTABLE, 0.0, 1.0, 0.0, 0.0, 0.05),  # an unstable cruise
    "unstable-limit-above-peak": (UNSTABLE, 0.0, -2.0, 0.0, 0.0, 0.2),
    "unstable-limit-recover": (UNSTABLE, 0.0, 0.5, 0.3, 0.0, 0.05),
    "unstable-limit-moving": (UNSTABLE, 0.0, 0.3, 0.01, -0.004, 0.06),
    "unstable-asym-3rad": (UNSTABLE_ASYM, 0.0, 3.0, 0.0, 0.0, None),
    "unstable-asym-minus-3rad": (UNSTABLE_ASYM, 0.0, -3.0, 0.0, 0.0, None),
    "unstable-asym-limit-moving": (UNSTABLE_ASYM, 0.0, 0.3, 0.01, -0.004, 0.065),
    "unstable-thin-pi": (UNSTABLE_THIN, 0.0, math.pi, 0.0, 0.0, None),
    "unstable-thin-minus-pi-moving": (UNSTABLE_THIN, 0.0, -math.pi, 1.2, 0.5, None),
}
CASES = list(NAMED.values())
IDS = list(NAMED)


def _pick(*names):
    """The named cases, for parametrize (ids are their names)."""
    return {"argvalues": [NAMED[n] for n in names], "ids": list(names)}


def _ids(case):
    m, p0, p3, r0, r3, rm = case
    return f"{m.name}-d{p3 - p0:.3g}-r{r0:g}>{r3:g}-lim{rm}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_final_state_matches_integration(case):
    model, psi0, psi3, r0, r3, r_max = case
    tr = plan(model, psi0, psi3, r0, r3, r_max)
    y, _ = integrate_phases(model, psi0, r0, tr.phases)
    scale = max(1.0, abs(psi3 - psi0) * 1e-3)  # DOP853 rtol 1e-12 over 1e3 rad
    assert abs(y[0] - psi3) <= 1e-9 * scale
    assert abs(y[1] - r3) <= 1e-9
    # structure: at most one switch without a limit, at most two with one
    assert len(tr.switch_times) <= (1 if r_max is None else 2)
    assert all(0.0 < s < tr.duration for s in tr.switch_times)
    for ph in tr.phases:
        assert model.u_min <= ph.u <= model.u_max
        assert (ph.kind == "hold") == (ph.role == "cruise")  # the only input inside the bounds
        if ph.kind == "hold":
            assert abs(ph.r_start) == pytest.approx(r_max, rel=1e-15)
            assert ph.u == pytest.approx(model.holding_torque(ph.r_start), rel=1e-12)
            assert ph.u not in (model.u_max, model.u_min)
            assert (ph.u != 0.0) == (model.a != 0.0 or model.b != 0.0)
        else:
            assert ph.u in (model.u_max, model.u_min)
    if r_max is not None:
        t = np.linspace(0.0, tr.duration, 2001)
        inside = np.abs(tr.at(t).r) <= r_max * (1 + 1e-12)
        # (a start beyond the limit recovers first: back inside, it stays inside)
        assert inside[0] or abs(r0) > r_max
        assert np.all(inside[np.argmax(inside):])


@pytest.mark.parametrize("case", **_pick(
    "paper-quarter-turn",
    "paper-2pi",
    "paper-minus-1000rad",
    "paper-negative-2.3rad",
    "paper-same-heading-same-rate-full-loop",
    "paper-moving-to-moving",
    "paper-reversal-other-way",
    "paper-both-negative",
    "paper-limit-0.5",
    "paper-limit-slack",
    "paper-limit-1000rad",
    "asym-short-moving",
    "d2pos-pi",
    "a0-minus-4rad-moving",
    "di-4rad",
    "di-asym-2rad",
    "prestero-minus-pi-limit",
    "unstable-90deg",
    "unstable-reversal",
    "unstable-limit-below-peak",
    "unstable-limit-recover",
    "unstable-asym-minus-3rad",
    "unstable-thin-minus-pi-moving"))
def test_states_at_random_times_match_integration(case):
    model, psi0, psi3, r0, r3, r_max = case
    tr = plan(model, psi0, psi3, r0, r3, r_max)
    if tr.duration == 0.0:
        return
    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0.0, tr.duration, 50))
    _, states = integrate_phases(model, psi0, r0, tr.phases, t_eval=list(times))
    st = tr.at(times)
    ref = np.array([states[t] for t in times])
    scale = max(1.0, abs(psi3 - psi0) * 1e-3)
    assert np.max(np.abs(st.psi - ref[:, 0])) <= 1e-9 * scale
    assert np.max(np.abs(st.r - ref[:, 1])) <= 1e-9
    np.testing.assert_allclose(st.rdot, model.f(st.r, st.u), rtol=0, atol=1e-12)


def test_paper_reference_values():
    # docs/model.md (6 significant digits) and an independent shooting solution below
    for dpsi, T in ((math.pi / 2, 1.93756), (math.pi, 3.17714), (2 * math.pi, 5.61815)):
        assert plan(PAPER, 0.0, dpsi).duration == pytest.approx(T, abs=6e-6)
    tr = plan(PAPER, 0.0, math.pi / 2)
    assert tr.switch_rate == pytest.approx(1.23035, abs=6e-6)
    assert tr.switch_rate / RI == pytest.approx(0.955, abs=5e-4)


def test_shooting_agrees_with_closed_form():
    """Independent solution: integrate u_max for t1, then u_min until r = 0, root-find t1."""
    from scipy.optimize import brentq

    dpsi = math.pi / 2

    def miss(t1):
        def f(u):
            return lambda t, y: [y[1], PAPER.f(y[1], u)]
        s1 = solve_ivp(f(PAPER.u_max), (0, t1), [0, 0], method="DOP853", rtol=1e-13, atol=1e-14)

        def stop(t, y):
            return y[1]
        stop.terminal, stop.direction = True, -1
        s2 = solve_ivp(f(PAPER.u_min), (t1, t1 + 50), s1.y[:, -1], method="DOP853", rtol=1e-13,
                       atol=1e-14, events=stop)
        return s2.y_events[0][0][0] - dpsi, s2.t_events[0][0]

    t1 = brentq(lambda t: miss(t)[0], 0.5, 3.0, xtol=1e-14)
    tr = plan(PAPER, 0.0, dpsi)
    assert tr.switch_times[0] == pytest.approx(t1, abs=1e-9)
    assert tr.duration == pytest.approx(miss(t1)[1], abs=1e-9)


# ---------------------------------------------------------------------------- limits
@pytest.mark.parametrize("dpsi", [1e-6, 0.3, 4.0, 100.0])
def test_double_integrator_limit(dpsi):
    A = DI.u_max / DI.alpha
    assert plan(DI, 0.0, dpsi).duration == pytest.approx(2 * math.sqrt(dpsi / A), rel=1e-12)
    # asymmetric: accelerate with A1, brake with A2: T = sqrt(2 d (A1 + A2) / (A1 A2))
    A1, A2 = DI_ASYM.c_max, -DI_ASYM.c_min
    T = math.sqrt(2 * dpsi * (A1 + A2) / (A1 * A2))
    assert plan(DI_ASYM, 0.0, dpsi).duration == pytest.approx(T, rel=1e-12)
    # rate limited: T = d/V + V/A when the limit binds (d > V^2/A)
    V = 0.5
    Tl = dpsi / V + V / A if dpsi > V * V / A else 2 * math.sqrt(dpsi / A)
    assert plan(DI, 0.0, dpsi, r_max=V).duration == pytest.approx(Tl, rel=1e-12)
    Tla = dpsi / V + V / (2 * A1) + V / (2 * A2) if dpsi > V * V * (1 / A1 + 1 / A2) / 2 else T
    assert plan(DI_ASYM, 0.0, dpsi, r_max=V).duration == pytest.approx(Tla, rel=1e-12)


@pytest.mark.parametrize("dpsi", [0.01, 1.0, 10.0])
@pytest.mark.parametrize("r0,r3", [(0.0, 0.0), (0.5, -0.3), (-0.4, 0.2)])
def test_tiny_damping_agrees_with_limit(dpsi, r0, r3):
    for eps_a, eps_b in ((1e-12, 1e-12), (1e-12, 0.0), (0.0, 1e-12)):
        m = YawModel.from_coefficients(-eps_a, -eps_b, DI.alpha, DI.u_max, DI.u_min)
        assert plan(m, 0, dpsi, r0, r3).duration == pytest.approx(
            plan(DI, 0, dpsi, r0, r3).duration, rel=1e-9)
    # a -> 0 with b fixed, and b -> 0 with a fixed
    for m_lim, make in ((A0, lambda e: (-e, A0.b)), (B0, lambda e: (B0.a, -e))):
        a, b = make(1e-12)
        m = YawModel.from_coefficients(a, b, m_lim.alpha, m_lim.u_max, m_lim.u_min)
        assert plan(m, 0, dpsi, r0, r3).duration == pytest.approx(
            plan(m_lim, 0, dpsi, r0, r3).duration, rel=1e-9)


def test_smooth_across_the_limit():
    """T(a) is smooth through a = 0: second differences over a log-spaced sweep stay tiny."""
    eps = np.logspace(-14, -2, 25)
    T = np.array([plan(YawModel.from_coefficients(-e, -1.0, 10.0, 5.0, -5.0), 0, 3.0).duration
                  for e in eps])
    T0 = plan(YawModel.from_coefficients(0.0, -1.0, 10.0, 5.0, -5.0), 0, 3.0).duration
    # first-order behaviour: (T - T0)/eps tends to a constant
    slope = (T - T0) / eps
    assert np.all(np.isfinite(slope))
    assert np.ptp(slope[8:16]) < 1e-3 * abs(slope[12])


# ---------------------------------------------------------------------------- optimality
@pytest.mark.parametrize("case", **_pick("paper-half-turn-pi/2", "paper-2pi", "paper-to-moving",
                                         "paper-reversal", "asym-short-moving",
                                         "unstable-90deg", "unstable-reversal",
                                         "unstable-asym-3rad", "unstable-thin-pi"))
def test_dT_ddpsi_is_inverse_switch_rate(case):
    model, psi0, psi3, r0, r3, _ = case
    h = 1e-6
    Tp = plan(model, psi0, psi3 + h, r0, r3).duration
    Tm = plan(model, psi0, psi3 - h, r0, r3).duration
    rs = plan(model, psi0, psi3, r0, r3).switch_rate
    assert (Tp - Tm) / (2 * h) == pytest.approx(1.0 / rs, rel=1e-6)


@pytest.mark.parametrize("case", **_pick("paper-half-turn-pi/2", "paper-overshoot-through-zero",
                                         "paper-reversal", "asym-short-moving", "a0-4rad",
                                         "unstable-90deg", "unstable-overshoot-through-zero",
                                         "unstable-reversal", "unstable-asym-minus-3rad",
                                         "unstable-thin-minus-pi-moving"))
def test_costate_signs(case):
    """docs/structure.md: l1 = -1/r_s, l2(t1) = 0; l2' = -l1 - l2 (2a|r| + b) integrated
    along the plan must be < 0 under u_max and > 0 under u_min (H = 0 at the switch)."""
    model, psi0, psi3, r0, r3, _ = case
    tr = plan(model, psi0, psi3, r0, r3)
    (t1,) = tr.switch_times
    l1 = -1.0 / tr.switch_rate

    def rhs(t, l2):
        r = tr.at(np.array(t)).r
        return -l1 - l2 * (2 * model.a * abs(r) + model.b)

    for t_end in (0.0, tr.duration):
        sol = solve_ivp(rhs, (t1, t_end), [0.0], method="DOP853", rtol=1e-10, atol=1e-14,
                        dense_output=True)
        ts = np.linspace(t1, t_end, 60)[1:]
        l2 = sol.sol(ts)[0]
        u = tr.at(ts - np.sign(ts - t1) * 1e-12).u
        # u = u_max where l2 < 0, u_min where l2 > 0
        assert np.all(np.sign(l2) == np.where(u == model.u_max, -1.0, 1.0))


@pytest.mark.parametrize("case", **_pick("paper-pi", "paper-overshoot-through-zero",
                                         "paper-reversal-other-way", "asym-3rad", "b0-4rad",
                                         "unstable-90deg", "unstable-reversal",
                                         "unstable-asym-3rad"))
def test_perturbed_switch_misses_target(case):
    """Switching earlier undershoots and later overshoots the heading when r reaches r3, so no
    schedule of this order reaches the target but the planned one; the other order is slower."""
    model, psi0, psi3, r0, r3, _ = case
    tr = plan(model, psi0, psi3, r0, r3)
    (t1,) = tr.switch_times
    u1, u2 = tr.phases[0].u, tr.phases[-1].u
    sgn = 1.0 if u1 == model.u_max else -1.0

    def land(ts):
        f1 = lambda t, y: [y[1], model.f(y[1], u1)]  # noqa: E731
        f2 = lambda t, y: [y[1], model.f(y[1], u2)]  # noqa: E731
        s1 = solve_ivp(f1, (0, ts), [psi0, r0], method="DOP853", rtol=1e-12, atol=1e-13)

        def hit(t, y):
            return y[1] - r3
        hit.terminal = True
        s2 = solve_ivp(f2, (ts, ts + 100), s1.y[:, -1], method="DOP853", rtol=1e-12,
                       atol=1e-13, events=hit)
        return s2.y_events[0][0][0]

    for d in (1e-3, 1e-2, 1e-1):
        if t1 - d > 0:
            assert sgn * (land(t1 - d) - psi3) < -1e-9
        assert sgn * (land(t1 + d) - psi3) > 1e-9


def _extremals(model, dpsi, r0, r3):
    """Every one-switch bang-bang extremal (both torque orders) that reaches the target, by
    brute force: a grid over the switch rate, sign changes of the heading miss refined by
    brentq. Returns a list of (arrival time, first torque)."""
    from scipy.optimize import brentq

    from tot_closedform._plan_scalar import _arc

    out = []
    for u1, u2 in ((model.u_max, model.u_min), (model.u_min, model.u_max)):
        c1, c2 = u1 / model.alpha, u2 / model.alpha
        up = u1 > 0
        edge = max(r0, r3) if up else min(r0, r3)
        end = model.terminal_rate_max if up else model.terminal_rate_min
        if not math.isfinite(end):
            end = edge + math.copysign(100.0, end)
        grid = end + (edge - end) * np.logspace(0, -10, 600)

        def miss(rs, c1=c1, c2=c2):
            return _arc(r0, rs, model.a, model.b, c1)[1] + _arc(rs, r3, model.a, model.b,
                                                                 c2)[1] - dpsi

        vals = np.array([miss(rs) for rs in grid])
        for i in np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]:
            rs = brentq(miss, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
            T = _arc(r0, rs, model.a, model.b, c1)[0] + _arc(rs, r3, model.a, model.b, c2)[0]
            out.append((T, u1))
    return out


def _resolvable(c):
    """A switch rate within 1e-9 of a terminal rate cannot be bracketed on a rate grid (the
    reason plan() iterates on a duration instead); nor can the brute force's arrival time be
    compared at 1e-9 where a switch rate resolved to 1e-15 moves it by more than 1e-10:
    ``dT/dr_s = 1/q_1(r_s) - 1/q_2(r_s)`` (the two arcs' ``r'`` at the switch), large next
    to a terminal rate."""
    m = c[0]
    tr = plan(m, c[1], c[2], c[3], c[4])
    end = m.terminal_rate_max if tr.switch_rate > 0 else m.terminal_rate_min
    if math.isfinite(end) and not abs(end - tr.switch_rate) > 1e-9 * abs(end):
        return False
    if not tr.switch_times:
        return True
    rs, u1, u2 = tr.switch_rate, tr.phases[0].u, tr.phases[-1].u
    return 1e-15 * abs(rs) * abs(1 / m.f(rs, u1) - 1 / m.f(rs, u2)) <= 1e-10 * tr.duration


EXTREMAL_CASES = [c for c in CASES if c[5] is None and c[2] != c[1] and _resolvable(c)] + [
    (PAPER, 0.0, 0.05, 1.0, 1.0, None), (PAPER, 0.0, -0.05, -1.0, -1.0, None),
    (PAPER, 0.0, 0.3, 0.8, 0.8, None), (ASYM, 0.0, 0.1, 0.5, 0.4, None),
    (A0, 0.0, -0.1, -1.0, -0.8, None), (PRESTERO, 0.0, 0.02, 0.2, 0.2, None),
    (UNSTABLE, 0.0, 0.02, 0.2, 0.2, None), (UNSTABLE, 0.0, -0.02, -0.05, -0.05, None),
    (UNSTABLE, 0.0, 0.001, 0.0, 0.0, None), (UNSTABLE_ASYM, 0.0, 0.5, 0.3, -0.1, None),
    (UNSTABLE_THIN, 0.0, 0.5, -1.0, 0.3, None),
]


@pytest.mark.parametrize("case", EXTREMAL_CASES, ids=[_ids(c) for c in EXTREMAL_CASES])
def test_plan_is_the_fastest_extremal(case):
    """Pontryagin: the optimum is a one-switch bang-bang extremal. Enumerate them all by
    brute force, both torque orders: the fastest must be plan()'s, and no other is faster."""
    model, psi0, psi3, r0, r3, _ = case
    tr = plan(model, psi0, psi3, r0, r3)
    ext = _extremals(model, psi3 - psi0, r0, r3)
    assert ext, "the brute force found no extremal at all"
    T_best, u_best = min(ext)
    assert T_best == pytest.approx(tr.duration, rel=1e-9)
    assert u_best == tr.phases[0].u


def test_brute_force_sees_both_orders_somewhere():
    """The enumeration above is not vacuous: some cases have extremals of both orders."""
    both = 0
    for case in EXTREMAL_CASES:
        model, psi0, psi3, r0, r3, _ = case
        orders = {u for _, u in _extremals(model, psi3 - psi0, r0, r3)}
        both += len(orders) == 2
    assert both >= 4


# ---------------------------------------------------------------------------- batch
def test_plan_many_equals_plan():
    rng = np.random.default_rng(3)
    n = 400
    for model in (PAPER, ASYM, A0, B0, DI, PRESTERO, UNSTABLE, UNSTABLE_ASYM, UNSTABLE_THIN):
        lo, hi = model.terminal_rate_min, model.terminal_rate_max
        lo, hi = max(lo, -3.0), min(hi, 3.0)
        r0 = rng.uniform(lo, hi, n) * 0.98
        r3 = rng.uniform(lo, hi, n) * 0.98
        r0[: n // 4] = 0.0
        r3[: n // 4] = 0.0
        dpsi = rng.normal(0, 1, n) * 10 ** rng.uniform(-6, 2.5, n)
        rm = np.where(rng.uniform(size=n) < 0.3,
                      np.maximum(np.abs(r0), np.abs(r3)) * rng.uniform(1.0, 1.5, n) + 1e-3,
                      np.inf)
        bp = plan_many(model, dpsi, r0, r3, rm)
        for i in range(n):
            tr = plan(model, 0.0, dpsi[i], r0[i], r3[i],
                      None if not np.isfinite(rm[i]) else rm[i])
            T = tr.duration
            assert bp.duration[i] == pytest.approx(T, rel=1e-12, abs=1e-15)
            t_sw = tr.phases[0].t_end if tr.phases else 0.0
            assert bp.switch_rate[i] == pytest.approx(tr.switch_rate, rel=1e-12, abs=1e-15)
            assert bp.n_switches[i] == len(tr.switch_times)
            assert len(bp.switch_times[i]) == len(tr.switch_times)
            for x, y in zip(bp.switch_times[i], tr.switch_times, strict=True):
                assert x == pytest.approx(y, rel=1e-12, abs=1e-15)
            if tr.switch_times:
                assert bp.t_switch[i] == pytest.approx(t_sw, rel=1e-12, abs=1e-15)
                assert bp.t_brake[i] == pytest.approx(tr.switch_times[-1], rel=1e-12,
                                                      abs=1e-15)
            # the phase skeleton: each non-empty phase of the batch is the scalar's; a brake's
            # duration comes from its end rates, to ~eps |r|/|r'| (docs/planner.md, "Accuracy":
            # small |r'| where a thin brake margin slows it near b/(2|a|))
            durs = {"accelerate": bp.accelerate_duration[i], "cruise": bp.cruise_duration[i],
                    "brake": bp.brake_duration[i]}
            for ph in tr.phases:
                t_res = 1e-15
                if ph.role == "brake":
                    t_res += 8 * 2.2e-16 * abs(ph.r_start) / abs(model.f(ph.r_start, ph.u))
                assert durs[ph.role] == pytest.approx(ph.duration, rel=1e-12, abs=t_res)
            assert sum(v > 0.0 for v in durs.values()) == len(tr.phases)


def test_plan_many_broadcasts_and_matches_scalar_shapes():
    d = np.linspace(-3, 3, 12).reshape(3, 4)
    bp = plan_many(PAPER, d, r0=0.1)
    assert bp.duration.shape == (3, 4)
    assert bp.switch_times.shape == (3, 4)
    for i, j in ((0, 0), (1, 2), (2, 3)):  # switch times per manoeuvre, as plan()'s
        assert bp.switch_times[i, j] == pytest.approx(
            plan(PAPER, 0.0, float(d[i, j]), 0.1).switch_times, rel=1e-12)
    assert bp.n_switches.shape == (3, 4) and np.all(bp.n_switches == 1)
    assert len(bp) == 12
    assert repr(plan_many(PAPER, [])) == "BatchPlan(n=0, shape=(0,))"


# ---------------------------------------------------------------------------- API
def test_mirror_symmetry_and_shortest_turn():
    a = plan(ASYM, 0.0, 2.0, 0.3, -0.1)
    b = plan(ASYM.mirrored(), 0.0, -2.0, -0.3, 0.1)
    assert a.duration == pytest.approx(b.duration, rel=1e-13)
    assert tc.shortest_turn(0.0, 3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert tc.shortest_turn(1.0, 1.0 + math.pi) == pytest.approx(1.0 + math.pi)
    assert tc.shortest_turn(0.0, -math.pi) == pytest.approx(math.pi)
    assert tc.shortest_turn(10.0, 10.0 + 4 * math.pi + 0.5) == pytest.approx(10.5)


def test_at_outside_and_sample():
    tr = plan(PAPER, 0.2, 2.0, 0.3, -0.2)
    st = tr.at(np.array([-1.0, tr.duration, tr.duration + 5.0]))
    assert st.psi[0] == 0.2 and st.r[0] == 0.3
    assert st.psi[2] == 2.0 and st.r[2] == -0.2
    assert st.psi[1] == pytest.approx(2.0, abs=1e-12)
    t, s = tr.sample(11)
    assert t.shape == (11,) and s.psi.shape == (11,)
    assert s.psi[0] == pytest.approx(0.2) and s.r[0] == pytest.approx(0.3)
    assert tr.at(0.5).psi.shape == ()
    # continuity across phase boundaries
    for ph in tr.phases:
        e = tr.at(np.array([ph.t_end - 1e-9, ph.t_end + 1e-9]))
        assert abs(e.psi[1] - e.psi[0]) < 1e-8 and abs(e.r[1] - e.r[0]) < 1e-7


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs,err", [
    ({"psi3": math.nan}, tc.InvalidParameterError),
    ({"psi0": math.inf}, tc.InvalidParameterError),
    ({"r0": math.nan}, tc.InvalidParameterError),
    ({"r3": RI}, tc.UnreachableStateError),
    ({"r3": -RI * 1.01}, tc.UnreachableStateError),
    ({"r_max": 0.0}, tc.InvalidParameterError),
    ({"r_max": -1.0}, tc.InvalidParameterError),
    ({"r_max": math.nan}, tc.InvalidParameterError),
    ({"r3": 0.6, "r_max": 0.5}, tc.UnreachableStateError),
    ({"r3": -0.6, "r_max": 0.5}, tc.UnreachableStateError),
    ({"psi3": 1 + 2j}, tc.InvalidParameterError),
    ({"r0": True}, tc.InvalidParameterError),
])
def test_bad_requests_raise(kwargs, err):
    args = {"psi0": 0.0, "psi3": 1.0, "r0": 0.0, "r3": 0.0, "r_max": None} | kwargs
    with pytest.raises(err) as exc:
        plan(PAPER, **args)
    assert isinstance(exc.value, ValueError)
    name = next(iter(kwargs)) if "r_max" not in kwargs or len(kwargs) == 1 else None
    if name:
        assert exc.value.name == name and name in str(exc.value)


@pytest.mark.parametrize("kwargs", [
    {"N_r": 200.0}, {"N_r": 1.0, "N_rr": 0.0}, {"N_rr": 0.5}, {"u_max": 0.0}, {"u_min": 1.0},
    {"Iz": math.nan}, {"N_rdot": 10.0}, {"u_max": math.inf},
])
def test_bad_models_raise(kwargs):
    base = {"Iz": 4.0, "N_rdot": -9.0, "N_r": -18.0, "N_rr": -3.5, "u_max": 30.0,
            "u_min": -30.0} | kwargs
    with pytest.raises(tc.InvalidParameterError):
        YawModel(**base)
    with pytest.raises(tc.InvalidParameterError, match="a = 1"):
        YawModel.from_coefficients(1.0, -1.0, 1.0, 1.0, -1.0)
    with pytest.raises(tc.InvalidParameterError, match="k"):
        PAPER.derated(1.5)
    with pytest.raises(tc.InvalidParameterError):
        plan("paper", 0, 1)  # type: ignore[arg-type]


def test_plan_many_bad_input():
    with pytest.raises(tc.InvalidParameterError, match=r"dpsi\[1\]"):
        plan_many(PAPER, [1.0, math.nan])
    with pytest.raises(tc.UnreachableStateError, match=r"r3\[0\]"):
        plan_many(PAPER, [1.0, 2.0], r3=[2.0, 0.0])
    with pytest.raises(tc.InvalidParameterError, match=r"r_max\[0\]"):
        plan_many(PAPER, [1.0], r_max=[-1.0])
    # complex and boolean input are refused as by plan(), not silently cast
    for kw in ({"dpsi": [1 + 5j]}, {"dpsi": [1.0], "r0": [0.1j]}, {"dpsi": [True]},
               {"dpsi": ["1.0"]}):
        with pytest.raises(tc.InvalidParameterError):
            plan_many(PAPER, **kw)


def test_model_properties():
    m = PAPER
    assert m.alpha == pytest.approx(13.16127, abs=1e-5)
    assert m.a == pytest.approx(-0.269643, abs=1e-6)
    assert m.b == pytest.approx(-1.422701, abs=1e-6)
    assert m.c_max == pytest.approx(2.279416, abs=1e-6)
    assert m.terminal_rate_max == pytest.approx(1.287836, abs=1e-6)
    assert m.f(m.terminal_rate_max, m.u_max) == pytest.approx(0.0, abs=1e-14)
    assert m.f(m.terminal_rate_min, m.u_min) == pytest.approx(0.0, abs=1e-14)
    assert m.f(0.7, m.holding_torque(0.7)) == pytest.approx(0.0, abs=1e-15)
    assert m.derated(0.8).u_max == pytest.approx(24.0)
    assert DI.terminal_rate_max == math.inf
    assert set(tc.vehicle_names()) >= {"paper", "remus100_prestero", "remus100_fossen"}
    assert PRESTERO.a == pytest.approx(-11.28, abs=0.01)
    assert FOSSEN.b == pytest.approx(-1.0, abs=1e-6)


def test_infinite_rate_limit_means_none():
    a = plan(PAPER, 0.0, 3.0, 0.2, 0.0, r_max=math.inf)
    b = plan(PAPER, 0.0, 3.0, 0.2, 0.0)
    assert a.r_max is None and a.duration == b.duration


def test_at_sorted_and_unsorted_times_agree():
    """at() has a fast path for sorted times (slices) and a general one (masks)."""
    tr = plan(PAPER, 0.0, 5.0, 0.4, -0.3, r_max=1.0)
    t = np.linspace(-1.0, tr.duration + 1.0, 5001)
    perm = np.random.default_rng(0).permutation(t.size)
    a = tr.at(t)
    b = tr.at(t[perm])
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[perm], y)
    assert tr.at(t[:5000].reshape(50, 100)).psi.shape == (50, 100)
