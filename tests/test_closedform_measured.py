"""Planning from any measured state (issue 12): a start rate at or beyond a terminal rate, or
beyond the rate limit (``docs/structure.md``, "Starting from any measured state").

Checked against DOP853 integration of the returned phases (the target to 1e-9 relative), the
brute-force enumeration of every one-switch extremal (optimality, no limit), the structure of
the recovery from beyond ``r_max``, and ``plan_many`` against ``plan``."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_closedform import A0, ASYM, B0, D2POS, PAPER, PRESTERO, _extremals, _resolvable

import tot_closedform as tc
from tot_closedform import YawModel, plan, plan_many
from tot_closedform.verify import final_miss

RI = PAPER.terminal_rate_max
RL = PAPER.terminal_rate_min


class Case(NamedTuple):
    name: str
    model: YawModel
    dpsi: float
    r0: float
    r3: float
    r_max: float | None = None


BEYOND = [
    Case("2x-terminal-ahead", PAPER, 3.0, 2 * RI, 0.0),
    Case("2x-terminal-short", PAPER, 0.5, 2 * RI, 0.0),
    Case("2x-terminal-turn-back", PAPER, -1.0, 2 * RI, 0.0),
    Case("2x-terminal-to-moving", PAPER, 2.0, 2 * RI, 0.6),
    Case("2x-terminal-to-reverse", PAPER, 2.5, 2 * RI, -0.6),
    Case("10x-terminal-long", PAPER, 100.0, 10 * RI, 0.0),
    Case("10x-terminal-medium", PAPER, 12.0, 10 * RI, 0.0),
    Case("just-beyond", PAPER, 2.0, RI * (1 + 1e-12), 0.0),
    Case("negative-3x", PAPER, 2.0, -3 * RI, 0.5),
    Case("negative-1.5x-ahead", PAPER, -4.0, 1.5 * RL, 0.0),
    Case("negative-1.5x-turn-back", PAPER, 1.0, 1.5 * RL, 0.0),
    Case("asym-beyond-weak-side", ASYM, 1.0, 1.2 * ASYM.terminal_rate_min, 0.0),
    Case("asym-beyond-strong-side", ASYM, -1.0, 1.2 * ASYM.terminal_rate_max, 0.3),
    Case("d2pos", D2POS, math.pi, 1.5 * D2POS.terminal_rate_max, 0.0),
    Case("a=0", A0, 3.0, 2 * A0.terminal_rate_max, 0.0),
    Case("b=0", B0, -2.0, 2 * B0.terminal_rate_max, 0.0),
    Case("prestero", PRESTERO, 0.2, 3 * PRESTERO.terminal_rate_max, 0.0),
]
AT_TERMINAL = [
    Case("at-terminal-long", PAPER, 5.0, RI, 0.0),
    Case("at-terminal-short", PAPER, 0.3, RI, 0.0),
    Case("at-terminal-turn-back", PAPER, -0.5, RI, 0.0),
    Case("at-negative-terminal", PAPER, -5.0, RL, 0.2),
]
BEYOND_LIMIT = [
    Case("limit-cruise", PAPER, 5.0, 1.0, 0.0, 0.5),
    Case("limit-short", PAPER, 0.2, 1.0, 0.0, 0.5),
    Case("limit-turn-back", PAPER, -2.0, 1.0, 0.0, 0.5),
    Case("limit-and-terminal", PAPER, 10.0, 3.0, 0.2, 0.8),
    Case("limit-negative", PAPER, 10.0, -3.0, 0.2, 0.8),
    Case("limit-above-terminal", PAPER, 4.0, 3 * RI, 0.0, 1.5 * RI),
    Case("limit-single-arc", PAPER, 0.5, 1.0, 0.3, 0.5),
]
ALL = BEYOND + AT_TERMINAL + BEYOND_LIMIT


def _ids(cases):
    return [c.name for c in cases]


@pytest.mark.parametrize("case", ALL, ids=_ids(ALL))
def test_lands_on_target_by_integration(case):
    tr = plan(case.model, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
    e_psi, e_r = final_miss(case.model, 0.0, case.r0, case.dpsi, case.r3, tr.phases)
    scale = max(1.0, abs(case.dpsi), abs(case.r0) * tr.duration)
    assert e_psi <= 1e-9 * scale
    assert e_r <= 1e-9 * max(1.0, abs(case.r0))
    assert math.isfinite(tr.duration) and tr.duration > 0.0
    assert len(tr.switch_times) <= (1 if case.r_max is None else 2)
    assert tr.phases[0].r_start == case.r0 and tr.r0 == case.r0
    for p, q in zip(tr.phases[:-1], tr.phases[1:], strict=True):
        assert p.u != q.u  # phases change torque: every boundary is a switch
    # the exact state: at(t) against the phases' own end states
    for p in tr.phases:
        st_ = tr.at(np.array([p.t_start]))
        assert st_.r[0] == pytest.approx(p.r_start, rel=1e-12, abs=1e-14)
        assert st_.psi[0] == pytest.approx(p.psi_start, rel=1e-12, abs=1e-12)


RESOLVABLE = [c for c in BEYOND if _resolvable((c.model, 0.0, c.dpsi, c.r0, c.r3))]


def test_most_beyond_cases_are_resolvable():
    assert len(RESOLVABLE) >= len(BEYOND) - 2


@pytest.mark.parametrize("case", RESOLVABLE, ids=_ids(RESOLVABLE))
def test_beyond_terminal_is_the_fastest_extremal(case):
    """Pontryagin's one-switch argument holds from any start (docs/structure.md): the
    fastest of every one-switch extremal, both torque orders, found by brute force, is
    plan()'s."""
    tr = plan(case.model, 0.0, case.dpsi, case.r0, case.r3)
    ext = _extremals(case.model, case.dpsi, case.r0, case.r3)
    assert ext
    T_best, u_best = min(ext)
    assert T_best == pytest.approx(tr.duration, rel=1e-9)
    assert u_best == tr.phases[0].u


@pytest.mark.parametrize("case", AT_TERMINAL, ids=_ids(AT_TERMINAL))
def test_at_terminal_is_continuous(case):
    """At the terminal rate the first arc may hold the rate at full torque (an explicit
    switch time): the duration is continuous with starts just inside and just beyond."""
    T = plan(case.model, 0.0, case.dpsi, case.r0, case.r3).duration
    for f in (1 - 1e-9, 1 + 1e-9):
        Tn = plan(case.model, 0.0, case.dpsi, case.r0 * f, case.r3).duration
        assert Tn == pytest.approx(T, rel=1e-7)


@pytest.mark.parametrize("case", BEYOND_LIMIT, ids=_ids(BEYOND_LIMIT))
def test_recovery_from_beyond_the_limit(case):
    """Beyond r_max: full torque against the rate until |r| = r_max (the only control that
    gets back inside the limit soonest), then the plan from there within the limit."""
    m = case.model
    tr = plan(m, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
    first = tr.phases[0]
    assert first.u == (m.u_min if case.r0 > 0 else m.u_max)
    # the recovery is the first phase's start: the time to |r| = r_max at that torque
    rec = plan(m, 0.0, case.dpsi, math.copysign(case.r_max, case.r0), case.r3, case.r_max)
    t = np.linspace(0.0, tr.duration, 4001)
    s = tr.at(t)
    inside = np.abs(s.r) <= case.r_max * (1 + 1e-12)
    k = int(np.argmax(inside))  # the first sample back inside the limit
    assert np.all(inside[k:])
    assert np.all(np.diff(np.abs(s.r[: k + 1])) < 0.0)  # the rate only falls until then
    # after the recovery: the usual plan from the limit (composition, same arrival)
    from tot_closedform import arcs

    A, c = (m.a, m.c_min) if case.r0 > 0 else (-m.a, m.c_max)
    t_rec, p_rec = arcs.seg(case.r0, math.copysign(case.r_max, case.r0), A, m.b, c)
    rest = plan(m, p_rec, case.dpsi, math.copysign(case.r_max, case.r0), case.r3, case.r_max)
    assert tr.duration == pytest.approx(t_rec + rest.duration, rel=1e-13)
    assert rec.duration != tr.duration


@pytest.mark.parametrize("kwargs,name", [
    ({"r3": RI}, "r3"), ({"r3": 2 * RI}, "r3"), ({"r3": 1.5 * RL}, "r3"),
    ({"r3": 0.6, "r_max": 0.5}, "r3"),
])
def test_unreachable_target_rate_still_raises(kwargs, name):
    args = {"psi0": 0.0, "psi3": 1.0, "r0": 2 * RI, "r3": 0.0, "r_max": None} | kwargs
    with pytest.raises(tc.UnreachableStateError) as exc:
        plan(PAPER, **args)
    assert exc.value.name == name
    with pytest.raises(tc.UnreachableStateError, match=r"r3\[0\]"):
        plan_many(PAPER, [1.0], args["r0"], args["r3"],
                  np.inf if args["r_max"] is None else args["r_max"])


def test_plan_many_equals_plan_from_any_state():
    rng = np.random.default_rng(12)
    for model in (PAPER, ASYM, A0, PRESTERO):
        n = 300
        hi, lo = model.terminal_rate_max, model.terminal_rate_min
        r0 = np.where(rng.uniform(size=n) < 0.5, hi, lo) * rng.uniform(0.5, 4.0, n)
        r0[:10] = hi
        r0[10:20] = lo
        r3 = rng.uniform(lo, hi, n) * 0.9
        r3[: n // 3] = 0.0
        dpsi = rng.normal(0, 1, n) * 10 ** rng.uniform(-4, 2.5, n)
        rm = np.where(rng.uniform(size=n) < 0.4, np.abs(r3) * rng.uniform(1.0, 3.0, n) + 1e-3,
                      np.inf)
        bp = plan_many(model, dpsi, r0, r3, rm)
        for i in range(n):
            tr = plan(model, 0.0, dpsi[i], r0[i], r3[i], rm[i] if np.isfinite(rm[i]) else None)
            assert bp.duration[i] == pytest.approx(tr.duration, rel=1e-12, abs=1e-15)
            assert bp.switch_rate[i] == pytest.approx(tr.switch_rate, rel=1e-12, abs=1e-15)
            assert bp.n_switches[i] == len(tr.switch_times)
            np.testing.assert_allclose(bp.switch_times[i], tr.switch_times, rtol=1e-12,
                                       atol=1e-15)


@st.composite
def measured(draw):
    model = draw(st.sampled_from([PAPER, ASYM, A0, B0, D2POS, PRESTERO]))
    side = draw(st.sampled_from([model.terminal_rate_max, model.terminal_rate_min]))
    r0 = side * draw(st.one_of(st.just(1.0), st.floats(1.0, 1.5), st.floats(1.5, 50.0)))
    f = draw(st.floats(-0.95, 0.95))
    r3 = f * model.terminal_rate_max if f >= 0.0 else -f * model.terminal_rate_min
    r_max = None
    if draw(st.booleans()):
        r_max = abs(r3) * draw(st.floats(1.0, 3.0)) + 1e-3
    dpsi = draw(st.sampled_from([1.0, -1.0])) * 10.0 ** draw(st.floats(-6.0, 2.0))
    return model, dpsi, r0, r3, r_max


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(measured())
def test_random_measured_states_land_on_target(m):
    model, dpsi, r0, r3, r_max = m
    tr = plan(model, 0.0, dpsi, r0, r3, r_max)
    assert math.isfinite(tr.duration) and tr.duration >= 0.0
    e_psi, e_r = final_miss(model, 0.0, r0, dpsi, r3, tr.phases)
    travelled = max(1.0, abs(dpsi), float(np.max(np.abs(tr.sample(64)[1].psi))))
    assert e_psi <= 1e-9 * travelled
    assert e_r <= 1e-9 * max(1.0, abs(r0))
    bp = plan_many(model, [dpsi], [r0], [r3], [math.inf if r_max is None else r_max])
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-11, abs=1e-15)
