"""Property tests: the multiphase solver agrees with ``tot_closedform.plan`` on random requests
(the vehicles of ``docs/model.md``, degenerate and anti-damped models; moves from 1e-3 to 20
rad scale; random boundary rates, with and without a rate limit), and no numeric ``success`` is ever
shorter than the exact minimum or lands off the target at the problem's scale.

Note: recent Hypothesis versions seed generation with constants found in the code under test,
so the examples drawn change when the library's constants do; the assertions hold for any.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_numeric_success import assert_honest

from tot_closedform import YawModel, load_vehicle, plan
from tot_numeric import MinTimeSolver

P = YawModel.paper()
MODELS = [
    P,
    load_vehicle("remus100_prestero"),
    load_vehicle("remus100_fossen"),
    YawModel.from_coefficients(P.a, P.b, P.alpha, 30.0, -15.0),
    YawModel.from_coefficients(0.0, P.b, P.alpha, 30.0, -30.0),
    YawModel.from_coefficients(P.a, 0.0, P.alpha, 30.0, -30.0),
    YawModel.from_coefficients(0.0, 0.0, P.alpha, 30.0, -30.0),
    # anti-damping b > 0 (docs/model.md): REMUS-like, and a weak brake (margin 0.29)
    YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.26, -0.26),
    YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.5, -0.05),
]
_SOLVER = MinTimeSolver("multiphase")


@st.composite
def requests(draw):
    model = MODELS[draw(st.integers(0, len(MODELS) - 1))]
    hi, lo = model.terminal_rate_max, model.terminal_rate_min
    if not math.isfinite(hi):
        hi, lo = 2.0, -2.0
    r_max = None
    if draw(st.booleans()):
        r_max = draw(st.floats(0.3, 1.0)) * min(hi, -lo)
    top = min(hi, r_max if r_max is not None else hi)
    bottom = max(lo, -r_max if r_max is not None else lo)
    frac = st.floats(0.05, 0.95)
    r0 = draw(st.sampled_from([0.0, None]))
    r0 = bottom + (top - bottom) * draw(frac) if r0 is None else 0.0
    r3 = draw(st.sampled_from([0.0, None]))
    r3 = bottom + (top - bottom) * draw(frac) if r3 is None else 0.0
    dpsi = draw(st.sampled_from([-1.0, 1.0])) * 10 ** draw(st.floats(-3.0, 1.3)) * max(hi, 0.1)
    return model, dpsi, r0, r3, r_max


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(requests())
def test_multiphase_agrees_with_plan(req):
    model, dpsi, r0, r3, r_max = req
    ref = plan(model, 0.0, dpsi, r0, r3, r_max)
    res = _SOLVER.solve(model, 0.0, dpsi, r0, r3, r_max)
    assert res.success, res.message
    assert abs(res.duration - ref.duration) <= 1e-8 * ref.duration
    assert len(res.switch_times) == len(ref.switch_times)
    miss = np.abs(np.subtract(res.switch_times, ref.switch_times))
    assert np.all(miss <= _switch_tol(ref, model)), (res.switch_times, ref.switch_times)


def _switch_tol(ref, model) -> np.ndarray:
    """1e-6 s, plus the switch time's conditioning: an arc's end is placed where its rate
    reaches the switch rate, so a rate error ``dr`` moves it by ``dr / |r'|``. When the rate
    creeps towards a limit just below the terminal rate (``r'`` -> 0 there), the switch time is
    ill-conditioned, while the duration is not (measured: switch 2.7e-6 s off with ``r_max``
    at 0.99999 of the terminal rate, duration 1.8e-12 relative). ``dr`` = 1e-10 of the rate
    scale: the multiphase arcs' measured accuracy."""
    rate = max(abs(p.r_start) for p in ref.phases) + max(abs(p.r_end) for p in ref.phases)
    tol = []
    for ts in ref.switch_times:
        st = ref.at(np.array([ts * (1 - 1e-12) - 1e-300]))
        slope = abs(float(model.f(st.r[0], st.u[0])))
        tol.append(1e-6 + (1e-10 * rate / slope if slope > 0 else np.inf))
    return np.array(tol)


# ---------------------------------------------------------------------- no false success, ever
_ANY_SOLVERS: dict[tuple, MinTimeSolver] = {}


def _any_solver(method: str, n: int | None) -> MinTimeSolver:
    if (method, n) not in _ANY_SOLVERS:
        _ANY_SOLVERS[(method, n)] = MinTimeSolver(method, intervals=n, prebuild=False)
    return _ANY_SOLVERS[(method, n)]


@st.composite
def any_requests(draw):
    """Requests across every false-success class: moves from 1e-9 to 1e3 rad, inertia scaled
    by 1e-6 to 1e6, boundary rates up to 0.999 of the terminal rates, rate limits from 1e-3
    of the terminal rate, collocation down to 3 intervals, slew limits."""
    base = MODELS[draw(st.integers(0, len(MODELS) - 1))]
    k = 10.0 ** draw(st.sampled_from([0.0, 0.0, -6.0, 6.0]))
    # (an anti-damped model is scaled in time as a whole: b ~ 1/s ~ sqrt(u/alpha), which keeps
    # its brake margin b^2/(4|a| c))
    b = base.b / math.sqrt(k) if base.b > 0.0 else base.b
    model = YawModel.from_coefficients(base.a, b, base.alpha * k, base.u_max, base.u_min)
    hi, lo = model.terminal_rate_max, model.terminal_rate_min
    if not math.isfinite(hi):
        hi, lo = 2.0 / k, -2.0 / k
    r_max = None
    if draw(st.booleans()):
        r_max = 10.0 ** draw(st.floats(-3.0, 0.0)) * min(hi, -lo)
    top = min(hi, r_max) if r_max is not None else hi
    bottom = max(lo, -r_max) if r_max is not None else lo
    frac = st.floats(0.001, 0.999)
    r0 = 0.0 if draw(st.booleans()) else bottom + (top - bottom) * draw(frac)
    r3 = 0.0 if draw(st.booleans()) else bottom + (top - bottom) * draw(frac)
    dpsi = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.floats(-9.0, 3.0))
    method = draw(st.sampled_from(["multiphase", "collocation"]))
    n = None if method == "multiphase" else draw(st.sampled_from([3, 6, 12, 25]))
    rate = None
    if method == "collocation" and draw(st.booleans()):
        rate = 10.0 ** draw(st.floats(0.0, 5.0)) * (model.u_max - model.u_min)
    return model, dpsi, r0, r3, r_max, method, n, rate


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(any_requests())
def test_no_request_gives_a_false_success(req):
    model, dpsi, r0, r3, r_max, method, n, rate = req
    res = _any_solver(method, n).solve(model, 0.0, dpsi, r0, r3, r_max, u_rate_max=rate)
    assert_honest(res, r_max, rate)
