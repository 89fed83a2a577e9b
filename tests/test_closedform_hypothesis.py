"""Property-based checks of the planner over random valid models and manoeuvres."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tot_closedform import YawModel, plan, plan_many
from tot_closedform.verify import final_miss

coef = st.one_of(st.just(0.0), st.floats(1e-12, 1e-6), st.floats(1e-6, 20.0))


@st.composite
def manoeuvres(draw, anti_damping=False, margin_min=1e-2):
    """A model and a manoeuvre. ``anti_damping``: ``b > 0`` with the brake margin
    ``1 - b^2/(4|a| min(c_max, -c_min))`` drawn log-uniformly from ``[margin_min, 1)``
    (docs/model.md, "Anti-damping")."""
    alpha = draw(st.floats(0.1, 100.0))
    u_max = draw(st.floats(0.01, 100.0))
    u_min = -draw(st.floats(0.01, 100.0))
    if anti_damping:
        a = -draw(st.floats(1e-6, 20.0))
        margin = 10.0 ** draw(st.floats(math.log10(margin_min), -1e-3))
        c_brake = min(u_max, -u_min) / alpha
        b = 2.0 * math.sqrt(-a * c_brake * (1.0 - margin))
    else:
        a = -draw(coef)
        b = -draw(coef)
    model = YawModel.from_coefficients(a, b, alpha, u_max, u_min)
    hi = min(model.terminal_rate_max, 10.0)
    lo = max(model.terminal_rate_min, -10.0)
    limit = draw(st.booleans())
    # rates of 0 or above 1e-9 of the terminal rate (products of smaller ones go subnormal)
    frac = st.one_of(st.just(0.0), st.floats(1e-9, 0.999), st.floats(-0.999, -1e-9))
    r0 = draw(frac) * (hi if draw(st.booleans()) else -lo)
    r3 = draw(frac) * (hi if draw(st.booleans()) else -lo)
    r0 = min(max(r0, 0.999 * lo), 0.999 * hi)
    r3 = min(max(r3, 0.999 * lo), 0.999 * hi)
    r_max = None
    if limit:
        r_max = max(abs(r0), abs(r3)) * draw(st.floats(1.0, 3.0)) + 1e-3
    dpsi = draw(st.one_of(st.just(0.0), st.floats(-9.0, 3.0).map(lambda e: 10.0 ** e)))
    dpsi *= draw(st.sampled_from([1.0, -1.0]))
    return model, dpsi, r0, r3, r_max


def _check(model, dpsi, r0, r3, r_max, integrate):
    tr = plan(model, 0.0, dpsi, r0, r3, r_max)
    assert math.isfinite(tr.duration) and tr.duration >= 0.0
    assert len(tr.switch_times) <= 2
    t = np.linspace(0.0, tr.duration, 64)
    s = tr.at(t)
    for arr in s:
        assert np.all(np.isfinite(arr))
    end = tr.phases[-1] if tr.phases else None
    if end is not None:
        # headings add up over the phases: the error scales with the largest one traversed
        travelled = max(max(abs(p.psi_start) for p in tr.phases), np.max(np.abs(s.psi)))
        assert abs(end.psi_end - dpsi) <= 1e-9 * max(1.0, abs(dpsi)) + 1e-12 * travelled
        assert abs(end.r_end - r3) <= 1e-9 * max(1.0, abs(r3))
    if r_max is not None:
        assert np.all(np.abs(s.r) <= r_max * (1 + 1e-9))
    bp = plan_many(model, [dpsi], [r0], [r3], [r_max if r_max is not None else math.inf])
    # rounding of the rates themselves resolves time only to ~eps |r| / |u/alpha|
    t_res = 8 * 2.2e-16 * (abs(r0) + abs(r3)) / min(model.c_max, -model.c_min)
    rel = 1e-11
    if model.b > 0.0:  # a brake through the slow rates near b/(2|a|): conditioned as
        # eps/margin (docs/arcs.md, "Anti-damping")
        margin = 1.0 - model.b ** 2 / (4.0 * -model.a * min(model.c_max, -model.c_min))
        rel += 8 * 2.2e-16 / margin
        # and the time resolution of a rate: dt/dr = 1/g(r) >= 1/g_min on a brake, with
        # g_min = margin x |c| (a 1e-3 rad move 0.002 rad/s from the slowest braking rate,
        # margin 1e-3: plan and plan_many 6.8e-14 s apart on 4.6e-4 s)
        t_res /= margin
    assert abs(bp.duration[0] - tr.duration) <= rel * tr.duration + t_res
    if integrate and tr.phases and tr.duration < 1e3:
        e_psi, e_r = final_miss(model, 0.0, r0, dpsi, r3, tr.phases)
        travelled = max(1.0, abs(dpsi), float(np.max(np.abs(s.psi))))
        assert e_psi <= 1e-9 * travelled
        assert e_r <= 1e-9 * max(1.0, abs(r3))


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(manoeuvres())
def test_random_manoeuvres_plan_cleanly(m):
    _check(*m, integrate=False)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(manoeuvres())
def test_random_manoeuvres_reach_target_by_integration(m):
    _check(*m, integrate=True)


# ---------------------------------------------------------------------------- anti-damping
@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(manoeuvres(anti_damping=True, margin_min=1.01e-6))
def test_random_unstable_manoeuvres_plan_cleanly(m):
    """b > 0 down to the supported brake margin: finite, on target, plan_many == plan."""
    _check(*m, integrate=False)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(manoeuvres(anti_damping=True))
def test_random_unstable_manoeuvres_reach_target_by_integration(m):
    """b > 0 with brake margins of 1e-2 and more (below, DOP853's own error through the slow
    braking rates grows like 1/margin; the thin margins are checked against quadrature in
    test_closedform_unstable.py): DOP853 lands within 1e-9."""
    _check(*m, integrate=True)
