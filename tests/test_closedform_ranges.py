"""Extreme inputs (issue 9 item 6) and short final phases (item 7): inside the supported ranges
of ``docs/planner.md`` every plan is finite and lands on the target, outside them a documented
:class:`~tot_closedform.OutOfRangeError` says which range is supported; never inf or NaN.

One regression test per class: huge headings, huge integers, extreme models (tiny and huge
``alpha``, ``|a|``, ``|b|``, torques, torque ratios), extreme start rates and rate limits,
tiny and subnormal moves; then a property test over the whole supported box, and the
reproductions of item 7 integrated phase by phase for each phase's own duration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import tot_closedform as tc
from tot_closedform import OutOfRangeError, YawModel, plan, plan_many
from tot_closedform.model import BRAKE_MARGIN_MIN, COEFFICIENT_RANGE, TORQUE_RATIO_MAX
from tot_closedform.planner import HEADING_MAX, RATE_LIMIT_MIN, RATE_MAX
from tot_closedform.verify import final_miss

PAPER = YawModel.paper()
A_SLOW = YawModel.from_coefficients(a=-0.27, b=-1.42, alpha=13.16, u_max=1e-6, u_min=-1e6)
LO, HI = COEFFICIENT_RANGE


def _assert_finite_plan(tr):
    assert math.isfinite(tr.duration) and tr.duration >= 0.0
    assert math.isfinite(tr.switch_rate)
    for ph in tr.phases:
        assert all(math.isfinite(v) for v in ph[1:8]), ph  # the numbers (not kind, role)
        assert ph.duration > 0.0
    assert all(math.isfinite(s) for s in tr.switch_times)
    if tr.duration > 0.0:
        st_ = tr.at(np.linspace(0.0, tr.duration, 33))
        for arr in st_:
            assert np.all(np.isfinite(arr))


def _rate_scale(tr):
    return max([abs(tr.r0), abs(tr.r3)] + [abs(p.r_end) for p in tr.phases])


def _margin(model):
    """The brake margin ``1 - b^2/(4|a| c_brake)`` of anti-damping (1 for ``b <= 0``)."""
    if model.b <= 0.0:
        return 1.0
    return 1.0 - (0.5 * model.b / math.sqrt(-model.a)) ** 2 / min(model.c_max, -model.c_min)


def _time_resolution(model, tr):
    """What the rounding of the rates allows (docs/planner.md, "Accuracy"): an arc whose time
    comes from its end rates has it to ~eps |r| / |r'| at those ends (the accelerate phase's
    duration is the iteration variable itself, a cruise's comes from its heading); with
    anti-damping a brake through the slow rates near b/(2|a|) is conditioned as eps/margin."""
    eps = 2.2e-16
    res = 8 * eps / _margin(model) * tr.duration if model.b > 0.0 else 0.0
    for ph in tr.phases:
        if ph.role == "cruise":
            continue
        ends = (ph.r_start,) if ph.role == "accelerate" else (ph.r_start, ph.r_end)
        for r in ends:
            q = abs(float(model.f(r, ph.u)))
            if q > 0.0:
                res = max(res, 8 * eps * _rate_scale(tr) / q)
    return res


def _method(model, tr):
    """DOP853 (the reference) unless the plan spans many of the model's time constants
    ``1/|2 a r + b|``: an explicit method is stability-limited there, Radau is not."""
    stiff = abs(model.b) + 2.0 * abs(model.a) * _rate_scale(tr)
    return "Radau" if tr.duration * stiff > 1e3 else "DOP853"


# ---------------------------------------------------------------------------- classes
@pytest.mark.parametrize("psi3", [1e300, -1e300, 1.7e308, 3 * HEADING_MAX, 10 ** 400,
                                  -(10 ** 400)],
                         ids=["1e300", "-1e300", "1.7e308", "3e50", "10**400", "-10**400"])
def test_huge_headings_raise_out_of_range(psi3):
    with pytest.raises(OutOfRangeError) as exc:
        plan(PAPER, 0.0, psi3)
    assert exc.value.name == "psi3" and isinstance(exc.value, ValueError)
    assert "docs/planner.md" in str(exc.value) or "float" in str(exc.value)
    assert len(str(exc.value)) < 400  # a 400-digit integer is shortened in the message
    with pytest.raises(OutOfRangeError, match=r"psi0"):
        plan(PAPER, psi3, 0.0)
    with pytest.raises(OutOfRangeError, match=r"dpsi"):
        plan_many(PAPER, [1.0, psi3])


@pytest.mark.parametrize("dpsi", [HEADING_MAX, -HEADING_MAX, 1e16, 1e12])
def test_largest_supported_headings_plan_exactly(dpsi):
    tr = plan(PAPER, 0.0, dpsi)
    _assert_finite_plan(tr)
    # the long-move asymptote: T = dpsi/r_inf + (time constants), the brake from r_inf
    assert tr.duration == pytest.approx(abs(dpsi) / PAPER.terminal_rate_max, rel=1e-12)
    assert tr.phases[-1].psi_end == pytest.approx(dpsi, rel=1e-15)
    bp = plan_many(PAPER, [dpsi])
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-13)


@pytest.mark.parametrize("kwargs,name", [
    ({"alpha": 1e-160}, "c_max"), ({"alpha": 1e200}, "c_max"),
    ({"u_max": 1e60}, "c_max"), ({"u_min": -1e-60}, "-c_min"),
    ({"a": -1e60}, "|a|"), ({"a": -1e-60}, "|a|"), ({"b": -1e60}, "|b|"),
    ({"b": -1e-60}, "|b|"),
    ({"a": 0.0, "b": -1e-45, "u_max": 1e50, "u_min": -1e40}, "terminal_rate_max"),
    ({"a": 0.0, "b": -1e40, "u_max": 1.316e-4, "u_min": -1.316e-16}, "-terminal_rate_min"),
    ({"u_max": 1e-6, "u_min": -1.0001e6}, "-u_min/u_max"),
    ({"u_max": 1e7, "u_min": -1e-6}, "u_max/-u_min"),
])
def test_extreme_models_raise_out_of_range(kwargs, name):
    args = {"a": -0.27, "b": -1.42, "alpha": 13.16, "u_max": 30.0, "u_min": -30.0} | kwargs
    with pytest.raises(OutOfRangeError) as exc:
        YawModel.from_coefficients(**args)
    assert exc.value.name.startswith(name)
    bound = "1e+12" if "/" in name else "1e+50"
    assert bound in str(exc.value) and "docs/planner.md" in str(exc.value)


@pytest.mark.parametrize("a,b,u_max,u_min", [
    (-1e50, -1.0, 1e50, -1e50),        # huge quadratic damping
    (-1e-50, 0.0, 1.0, -1.0),          # nearly a double integrator (a tiny)
    (0.0, -1e-50, 1.0, -1.0),          # nearly a double integrator (b tiny)
    (-1.0, -1.0, 1e-6, -1e6),          # torque ratio 1e12 (the largest), weak side first
    (-1.0, -1.0, 1e6, -1e-6),          # torque ratio 1e12, strong side first
    (-0.27, -1.42, 1e-44, -1e-32),     # torque ratio 1e12 at tiny torques
    (0.0, 0.0, 1e-50, -1e-50),         # a tiny double integrator
    (0.0, 0.0, 1e50, -1e50),           # a huge double integrator
    (-1e-40, -1e-40, 1e-40, -1e-40),   # every coefficient tiny
    (-1e50, 1e50, 1e50, -1e50),        # anti-damping b > 0 (margin 0.75), huge
    (-1e-40, 1e-40, 1e-40, -1e-40),    # anti-damping, tiny
    (-1.0, 1e-3, 1e-6, -1e6),          # anti-damping at the torque ratio 1e12
    (-1.0, 1e-3, 1e6, -1e-6),
])
def test_extreme_models_inside_the_range_land(a, b, u_max, u_min):
    m = YawModel.from_coefficients(a, b, 1.0, u_max, u_min)
    for dpsi in (1e-3, 1.0, -5.0):
        tr = plan(m, 0.0, dpsi)
        _assert_finite_plan(tr)
        scale = _rate_scale(tr)
        e_psi, e_r = final_miss(m, 0.0, 0.0, dpsi, 0.0, tr.phases, rate_scale=scale,
                                method=_method(m, tr))
        assert e_psi <= 1e-9 * abs(dpsi)
        assert e_r <= 1e-9 * scale
        assert plan_many(m, [dpsi]).duration[0] == pytest.approx(tr.duration, rel=1e-11)


@pytest.mark.parametrize("r0", [1e40, -1e40, RATE_MAX, 1e10])
def test_huge_start_rates_plan(r0):
    tr = plan(PAPER, 0.0, 1.0, r0)
    _assert_finite_plan(tr)
    assert tr.phases[0].r_start == r0
    bp = plan_many(PAPER, [1.0], [r0])
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-11)
    if abs(r0) <= 1e10:  # DOP853 resolves the fast initial decay
        e_psi, e_r = final_miss(PAPER, 0.0, r0, 1.0, 0.0, tr.phases, rate_scale=abs(r0))
        travelled = max(abs(p.psi_end) for p in tr.phases)
        assert e_psi <= 1e-9 * max(1.0, travelled)
        assert e_r <= 1e-9 * abs(r0)


@pytest.mark.parametrize("kwargs,name", [
    ({"r0": 1e60}, "r0"), ({"r0": -1.0001 * RATE_MAX}, "r0"),
    ({"r_max": 1e-60}, "r_max"), ({"r_max": 0.5 * RATE_LIMIT_MIN}, "r_max"),
])
def test_extreme_rates_raise_out_of_range(kwargs, name):
    args = {"psi0": 0.0, "psi3": 1.0, "r0": 0.0, "r3": 0.0, "r_max": None} | kwargs
    with pytest.raises(OutOfRangeError) as exc:
        plan(PAPER, **args)
    assert exc.value.name == name
    with pytest.raises(OutOfRangeError, match=rf"{name}\[0\]"):
        plan_many(PAPER, [1.0], args["r0"], 0.0,
                  np.inf if args["r_max"] is None else args["r_max"])


@pytest.mark.parametrize("r_max,dpsi", [(RATE_LIMIT_MIN, 1.0), (RATE_LIMIT_MIN, HEADING_MAX),
                                        (1e-9, 1.0), (1e-9, 1e12)])
def test_tiny_rate_limits_cruise_exactly(r_max, dpsi):
    tr = plan(PAPER, 0.0, dpsi, r_max=r_max)
    _assert_finite_plan(tr)
    kinds = [p.kind for p in tr.phases]
    assert kinds == ["bang+", "hold", "bang-"]
    assert [p.role for p in tr.phases] == ["accelerate", "cruise", "brake"]
    # the textbook limit: T = dpsi / r_max + O(r_max / c)
    assert tr.duration == pytest.approx(dpsi / r_max, rel=1e-12)
    for ph in (tr.phases[0], tr.phases[-1]):  # the short bang phases keep their digits
        assert ph.duration == pytest.approx(r_max / PAPER.c_max, rel=1e-6)


@pytest.mark.parametrize("dpsi", [1e-300, 5e-324, 1e-200, -1e-250])
def test_tiny_and_subnormal_moves(dpsi):
    """The double-integrator limit: T = 2 sqrt(|dpsi|/c) for a move too short for damping."""
    tr = plan(PAPER, 0.0, dpsi)
    _assert_finite_plan(tr)
    assert tr.duration == pytest.approx(2.0 * math.sqrt(abs(dpsi) / PAPER.c_max), rel=1e-9)
    assert plan_many(PAPER, [dpsi]).duration[0] == pytest.approx(tr.duration, rel=1e-12)


# ---------------------------------------------------------------------------- the box
coefficient = st.one_of(st.floats(math.log10(LO), math.log10(HI)).map(lambda e: 10.0 ** e))


@st.composite
def box(draw):
    a = -draw(st.one_of(st.just(0.0), coefficient))
    b = -draw(st.one_of(st.just(0.0), coefficient))
    u_max = draw(coefficient)
    u_min = -draw(coefficient)
    assume(max(u_max / -u_min, -u_min / u_max) <= TORQUE_RATIO_MAX)
    if a < 0.0 and draw(st.booleans()):
        # anti-damping b > 0 with a brake margin from the supported 1e-6 to 1 (docs/model.md)
        margin = 10.0 ** draw(st.floats(math.log10(1.01 * BRAKE_MARGIN_MIN), -1e-3))
        b = 2.0 * math.sqrt(-a) * math.sqrt(min(u_max, -u_min) * (1.0 - margin))
    try:
        model = YawModel.from_coefficients(a, b, 1.0, u_max, u_min)
    except OutOfRangeError:  # a terminal rate (or |b|) outside the range
        assume(False)
    hi, lo = model.terminal_rate_max, model.terminal_rate_min
    scale = min(hi, -lo) if math.isfinite(hi) else 10.0 ** draw(st.floats(-20, 20))
    r3 = draw(st.sampled_from([0.0, 0.5, -0.5, 0.99, -0.99])) * (hi if math.isfinite(hi)
                                                                  else scale)
    r3 = min(max(r3, 0.99 * lo), 0.99 * hi)
    r0 = draw(st.sampled_from([0.0, 0.3, -0.7, 1.0, 3.0, -5.0])) * scale
    r0 = max(min(r0, RATE_MAX), -RATE_MAX)
    r_max = None
    if draw(st.booleans()):
        r_max = max(abs(r3) * draw(st.floats(1.0, 4.0)), RATE_LIMIT_MIN, scale * 1e-3)
    dpsi = draw(st.sampled_from([1.0, -1.0])) * 10.0 ** draw(st.floats(-300.0, 50.0))
    dpsi = max(min(dpsi, HEADING_MAX), -HEADING_MAX)
    return model, dpsi, r0, r3, r_max


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.filter_too_much])
@given(box())
def test_every_plan_in_the_supported_box_is_finite(m):
    model, dpsi, r0, r3, r_max = m
    try:
        tr = plan(model, 0.0, dpsi, r0, r3, r_max)
    except OutOfRangeError as exc:  # a switch time double precision cannot resolve
        assert exc.name == "manoeuvre" and "resolves" in str(exc)
        with pytest.raises(OutOfRangeError, match="resolves"):
            plan_many(model, [dpsi], [r0], [r3], [math.inf if r_max is None else r_max])
        return
    _assert_finite_plan(tr)
    end = tr.phases[-1] if tr.phases else None
    if end is not None:
        # headings add up along the plan: the error scales with the largest one traversed
        travelled = max(max(abs(p.psi_end) for p in tr.phases),
                        float(np.max(np.abs(tr.at(np.linspace(0, tr.duration, 257)).psi))))
        # the rates' own rounding resolves a phase's time only to ~eps |r| / c, its heading
        # to ~eps r^2 / c (docs/planner.md, "Accuracy")
        r2 = max(r0 * r0, r3 * r3, tr.switch_rate ** 2)
        psi_res = 8 * 2.2e-16 * r2 / min(model.c_max, -model.c_min)
        # (and with anti-damping, a brake through its slow rates to ~eps/margin)
        psi_res += 8 * 2.2e-16 / _margin(model) * travelled if model.b > 0.0 else 0.0
        assert abs(end.psi_end - dpsi) <= 1e-9 * abs(dpsi) + 1e-12 * travelled + psi_res
        assert end.r_end == r3
    bp = plan_many(model, [dpsi], [r0], [r3], [math.inf if r_max is None else r_max])
    for arr in (bp.duration, bp.switch_rate, bp.accelerate_duration, bp.cruise_duration,
                bp.brake_duration, bp.recover_duration):
        assert np.all(np.isfinite(arr))
    assert abs(bp.duration[0] - tr.duration) <= 1e-11 * tr.duration + _time_resolution(
        model, tr)


# 12 random models a run besides the explicit examples below, which always run (25 took 15 s
# of the tests' 6-minute budget; a wider search: raise max_examples locally)
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.filter_too_much])
@given(box())
# found by the dev profile: the kink crossing at r' = -1000 rad/s^2 before a 40 s cruise; the
# reference integration restarted from solve_ivp's dense output (7e-9 rad/s off) and missed
# by 2e-7 rad; it restarts from an error-controlled step end now
@example((YawModel(Iz=1.0, N_rdot=0.0, N_r=0.0, N_rr=-1e-4, u_max=1.0, u_min=-1000.0),
          1.0, 100.0, 0.0, 0.1))
# found by the dev profile: a 3.2e29 s accelerate arc over 1.6e64 time constants, where Radau at
# the tighter of final_miss's two tolerances asks for a step below the floats' spacing; the
# pass that fails is left out (the other lands to 1e-16 rad)
@example((YawModel(Iz=1.0, N_rdot=0.0, N_r=-4.949719165133846e+34, N_rr=0.0,
                   u_max=10 ** 5.1875, u_min=-1.0), 1.0, 0.0, 0.0, None))
# and a 1e-294 rad move at rates of 1e-147 rad/s: DOP853's error norm overflows at atol 1e-309
@example((YawModel(Iz=1.0, N_rdot=0.0, N_r=0.0, N_rr=0.0, u_max=1e8, u_min=-1.0),
          1e-294, 0.0, 0.0, None))
# found by the dev profile: anti-damping, a recovery from -12 rad/s through the slow braking
# rates (margin 1.3e-3) into a 37000 s cruise at 0.0024 rad/s, an unstable equilibrium: the
# reference integrated the cruise open loop (1e-10 rad/s off grew as exp(2 t)); it holds it now
@example((YawModel(Iz=1.0, N_rdot=0.0, N_r=1.9987265658615871, N_rr=-1.0, u_max=1.0,
                   u_min=-1.0), 1.0, -12.06563345018087, 0.0, 0.0024131266900361743))
def test_plans_in_the_supported_box_land_on_target(m):
    """Integration of the returned phases (DOP853, or Radau for plans spanning many time
    constants) lands on the target to 1e-8 of the headings and rates involved, beyond what the
    rounding of the rates allows."""
    model, dpsi, r0, r3, r_max = m
    try:
        tr = plan(model, 0.0, dpsi, r0, r3, r_max)
    except OutOfRangeError:
        return  # (the finite test checks that this is the resolution check, consistently)
    assume(tr.phases)
    scale = _rate_scale(tr)
    travelled = max(max(abs(p.psi_end) for p in tr.phases), abs(dpsi),
                    float(np.max(np.abs(tr.sample(257)[1].psi))))
    e_psi, e_r = final_miss(model, 0.0, r0, dpsi, r3, tr.phases, rate_scale=scale,
                            heading_scale=travelled, method=_method(model, tr))
    r2 = max(r0 * r0, r3 * r3, tr.switch_rate ** 2)
    psi_res = 8 * 2.2e-16 * r2 / min(model.c_max, -model.c_min)
    if model.b > 0.0:  # the reference's own error through the slow braking rates: ~1/margin
        assume(_margin(model) >= 1e-3)
    assert e_psi <= 1e-8 * travelled + psi_res
    assert e_r <= 1e-8 * scale


# ---------------------------------------------------------------------------- item 7
SHORT_FINAL = [
    pytest.param(A_SLOW, 1.0, None, id="slow-vehicle-1rad"),
    pytest.param(A_SLOW, 1e-6, None, id="slow-vehicle-1urad"),
    pytest.param(PAPER, 1.0, 1e-9, id="rate-limit-1e-9"),
    pytest.param(PAPER, 1e16, None, id="paper-1e16"),
    pytest.param(PAPER, 1e12, None, id="paper-1e12"),
]


@pytest.mark.parametrize("model,dpsi,r_max", SHORT_FINAL)
def test_short_final_phases_land_on_target(model, dpsi, r_max):
    """Each phase integrated over its own duration (the model is autonomous) lands on the
    target: a 7e-13 s brake after a 1.9e7 s turn keeps its digits. Radau (A-stable) steps over
    the long equilibrated arcs, where DOP853 would take ~T |b| steps; DOP853 checks the
    short ones."""
    tr = plan(model, 0.0, dpsi, 0.0, 0.0, r_max)
    assert all(p.duration > 0.0 for p in tr.phases)
    assert tr.phases[-1].kind == "bang-" and tr.phases[-1].role == "brake"
    scale = _rate_scale(tr)
    methods = ["Radau"] + (["DOP853"] if tr.duration < 1e3 else [])
    for method in methods:
        e_psi, e_r = final_miss(model, 0.0, 0.0, dpsi, 0.0, tr.phases, rate_scale=scale,
                                method=method)
        assert e_psi <= 1e-9 * max(abs(dpsi), 1.0) + 4 * math.ulp(dpsi)
        assert e_r <= 1e-9 * scale
    # the short brake is not lost in the absolute times: its duration is stored, t_end derived
    last = tr.phases[-1]
    assert last.duration > 0.0 and last.t_end - last.t_start <= last.duration + math.ulp(
        last.t_end)


def _brake_from_terminal_rate(model):
    """Time (s) to brake from the terminal rate to rest under u_min, by DOP853 with an event
    at r = 0 (independent of the closed form)."""
    def rhs(t, y):
        return [model.f(y[0], model.u_min)]

    def stop(t, y):
        return y[0]

    stop.terminal, stop.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 10.0), [model.terminal_rate_max], method="DOP853", rtol=1e-13,
                    atol=1e-15, events=stop)
    return float(sol.t_events[0][0])


def test_paper_brake_at_1e12_is_exact():
    """At 1e12 rad the switch rate equals the terminal rate to double precision, so the brake
    is the brake from the terminal rate to rest: 0.40067 s (not 0.40063 s, the difference of
    two 7.8e11 s absolute times)."""
    tr = plan(PAPER, 0.0, 1e12)
    brake = tr.phases[-1]
    ref = _brake_from_terminal_rate(PAPER)
    assert ref == pytest.approx(0.40067, abs=5e-6)
    assert brake.duration == pytest.approx(ref, rel=1e-10)
    assert plan_many(PAPER, [1e12]).brake_duration[0] == pytest.approx(ref, rel=1e-10)


def test_out_of_range_is_a_value_error_subclass():
    assert issubclass(tc.OutOfRangeError, tc.InvalidParameterError)
    assert issubclass(tc.OutOfRangeError, ValueError)
