"""The autopilot behind a lag, a rate limit and a dead time (docs/autopilot.md, sections 4-7):
the braking geometry against independent DOP853 integrations, the closed loop on the exact
model against the actuator-aware minimum time found by shooting, the configuration and the
warnings."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from tot_closedform import Actuator, YawModel
from tot_closedform.errors import ActuatorModelWarning, InvalidParameterError
from tot_control import Plant, TimeOptimalAutopilot, simulate
from tot_control.braking import BrakingCurve, InputDynamics, braking_distance, transition_state

TS = 0.02
DEG = math.pi / 180.0
# a REMUS-like yaw model with the rudder (rad) as its input
M1 = YawModel.from_coefficients(-4.5, 0.0, 0.95, 13.6 * DEG, -13.6 * DEG, name="remus-like")
ACTUATORS = {"lag 0.1 s, 30 deg/s": (0.1, 30 * DEG), "lag 0.3 s, 10 deg/s": (0.3, 10 * DEG),
             "lag 0.3 s": (0.3, math.inf), "10 deg/s": (0.0, 10 * DEG)}


def _ydot(y, c, T, R):
    """The actuator written again: y' = clip((c - y)/T, -R, R), T > 0."""
    return min(max((c - y) / T, -R), R)


def _phase(T, R, c, z0, t_end, rhs, event=None, direction=0):
    """Integrate ``z = [y, *rest]`` for at most ``t_end`` s under the actuator target ``c``:
    ``y' = clip((c - y)/T, -R, R)`` (T > 0: DOP853 of the ODE; T = 0, a rate limiter: the ramp
    at R until y = c, then y held, each piece by DOP853), ``rest' = rhs(y, rest)``; stops at
    the first zero of ``event(z)``. Returns ``(t, z)`` at the stop or the end."""
    def run(ydot, span, z):
        def f(t, w):
            return [ydot(w[0]), *rhs(w[0], w[1:])]

        ev = None
        if event is not None:
            def ev(t, w):
                return event(w)

            ev.terminal = True
            ev.direction = direction
        sol = solve_ivp(f, span, z, method="DOP853", rtol=1e-11, atol=1e-13, events=ev,
                        max_step=0.01)
        if ev is not None and sol.t_events[0].size:
            return sol.t_events[0][0], sol.y_events[0][0], True
        return sol.t[-1], sol.y[:, -1], False

    if T > 0.0:
        t, z, _ = run(lambda y: _ydot(y, c, T, R), (0.0, t_end), list(z0))
        return t, z
    sgn = 1.0 if c > z0[0] else -1.0
    tc = abs(c - z0[0]) / R
    t, z, hit = (run(lambda y: sgn * R, (0.0, min(tc, t_end)), list(z0)) if tc > 0.0
                 else (0.0, np.asarray(z0, dtype=float), False))
    if hit or tc >= t_end:
        return t, z
    z = np.array(z, dtype=float)
    z[0] = c
    t2, z, _ = run(lambda y: 0.0, (0.0, t_end - tc), z)
    return tc + t2, z


def _settling(t, psi, r, target, band=0.05 * DEG, rband=0.05 * DEG):
    out = (np.abs(psi - target) > band) | (np.abs(r) > rband)
    if out[-1]:
        return math.nan
    idx = np.nonzero(out)[0]
    return float(t[0] if idx.size == 0 else t[idx[-1] + 1])


# ------------------------------------------------------------------ the actuator's maps
@pytest.mark.parametrize("T,R", [(0.1, 0.5), (0.3, 0.17), (0.3, math.inf), (0.0, 0.17)])
def test_response_is_the_actuator_integrated_and_place_inverts_it(T, R):
    act = InputDynamics(T, R, -0.24, 0.24)
    for y, c, h in [(0.0, 0.2, 0.02), (0.2, -0.24, 0.02), (-0.1, -0.09, 0.05), (0.1, 0.24, 1.0)]:
        _, z = _phase(T, R, c, [y], h, lambda y, rest: [])
        assert act.response(y, c, h) == pytest.approx(z[0], abs=1e-10)
        target = act.response(y, c, h)
        c2 = act.place(y, target, h)
        assert act.lo <= c2 <= act.hi
        assert act.response(y, c2, h) == pytest.approx(target, abs=1e-12)
    # out of reach: the smallest command that moves the input as fast as it can
    c3 = act.place(0.0, 1.0, 0.02)
    assert act.response(0.0, c3, 0.02) == pytest.approx(act.response(0.0, act.hi, 0.02))
    if math.isfinite(R):
        assert c3 <= act.hi and c3 == pytest.approx(min(act.hi, T * R + R * 0.02))


@pytest.mark.parametrize("T,R", [(0.1, 0.5), (0.3, 0.17), (0.3, math.inf), (0.0, 0.17)])
def test_excess_and_transition_against_dop853(T, R):
    """The fastest transition y0 -> y_t (command at the bound beyond y_t until y = y_t): the
    input it applies beyond y_t (excess) and the heading and rate it leaves on the model."""
    lo, hi = -0.24, 0.24
    act = InputDynamics(T, R, lo, hi)
    a, b, alpha = -4.5, -0.3, 0.95
    for y0, yt, r0 in [(0.24 * 0.999, -0.2, 0.2), (-0.1, 0.1, -0.05), (0.05, 0.0, 0.1)]:
        c = hi if yt > y0 else lo
        t_end, end = _phase(T, R, c, [y0, r0, 0.0, 0.0], 20.0,
                            lambda y, w, yt=yt: [a * w[0] * abs(w[0]) + b * w[0] + y / alpha,
                                                 w[0], y - yt], event=lambda z, yt=yt: z[0] - yt)
        assert act.excess(y0, yt) == pytest.approx(end[3], rel=1e-6, abs=1e-9)
        psi, r1, tau = transition_state(act, a, b, alpha, r0, y0, yt)
        assert tau == pytest.approx(t_end, rel=1e-6, abs=1e-6)
        # RK4 of 0.05 s (a quarter of the lag) along the exact input profile; the kink of |r|
        # where the rate changes sign costs its order: measured 2e-7
        assert r1 == pytest.approx(end[1], abs=1e-6)
        assert psi == pytest.approx(end[2], abs=1e-6)
        e = act.excess(y0, yt)
        assert act.excess(yt + act.excess_inverse(e, yt), yt) == pytest.approx(e, rel=1e-8)


# ------------------------------------------------------------------ the braking manoeuvre
def _curve(T, R, beta=0.9):
    ap = TimeOptimalAutopilot(M1.with_actuator(Actuator(time_constant=T, rate_limit=None if
                              math.isinf(R) else R)), sample_time=TS, braking_fraction=beta)
    return ap, ap.design.curves[0]


@pytest.mark.parametrize("name", sorted(ACTUATORS))
def test_release_reaches_rest_with_the_input(name):
    """From its start (the braking input, at r_start) the fastest release of the exact model
    (DOP853) ends with the rate at zero when the input is, d_start later."""
    T, R = ACTUATORS[name]
    ap, cur = _curve(T, R)
    rel = cur.release
    yb = rel.y[rel.k_b]
    A, B, alpha = cur.A, cur.B, ap.design.alpha_c
    _, end = _phase(T, R, M1.u_max, [yb, rel.r_start, 0.0], 10.0,
                    lambda y, w: [-(A * w[0] + B) * w[0] + y / alpha, w[0]],
                    event=lambda z: z[0], direction=1)
    assert abs(end[1]) < 2e-4 * rel.r_start
    assert end[2] == pytest.approx(rel.d_start, rel=2e-3)


@pytest.mark.parametrize("name", sorted(ACTUATORS))
def test_braking_distance_is_the_manoeuvre_integrated(name):
    """D(r, y): the input reverses (derated: lag T/beta, rate beta R) towards the braking
    input; the release (the actuator's fastest) starts where releasing ends exactly at rest.
    The reference finds that instant by bisection on DOP853 runs of the two phases."""
    T, R = ACTUATORS[name]
    ap, cur = _curve(T, R)
    side = ap.design.sides[0]
    yb = cur.release.y[cur.release.k_b]
    A, B, alpha = cur.A, cur.B, ap.design.alpha_c
    Td, Rd = side.T, side.R

    def rhs(y, w):
        return [-(A * w[0] + B) * w[0] + y / alpha, w[0]]

    def release(z):
        return _phase(T, R, M1.u_max, z, 20.0, rhs, event=lambda q: q[0], direction=1)[1]

    def after(t1, z0):  # the derated reversal towards yb, then yb held
        if t1 == 0.0:
            return list(z0)
        c = M1.u_min if z0[0] > yb else M1.u_max
        t, z = _phase(Td, Rd, c, z0, t1, rhs, event=lambda q: q[0] - yb)
        if t < t1:
            z = np.array(z, dtype=float)
            z[0] = yb
            z = solve_ivp(lambda t, w: [0.0, *rhs(yb, w[1:])], (0.0, t1 - t), z,
                          method="DOP853", rtol=1e-11, atol=1e-13, max_step=0.01).y[:, -1]
        return z

    # the input at the brake's side, reversing through zero, at the far side (a fourth, 8 deg/s
    # from 0, passed too: three keep the tests' budget)
    for r0, y0 in [(13.3 * DEG, 13.5 * DEG), (5 * DEG, -5 * DEG), (3 * DEG, 13 * DEG)]:
        z0 = [y0, r0, 0.0]
        lo, hi = 0.0, 15.0
        if release(after(0.0, z0))[1] > 0.0:
            for _ in range(32):
                mid = 0.5 * (lo + hi)
                if release(after(mid, z0))[1] > 0.0:
                    lo = mid
                else:
                    hi = mid
        end = release(after(0.5 * (lo + hi), z0))
        got = braking_distance(cur, side, alpha, r0, y0)
        assert got == pytest.approx(end[2], rel=2e-3, abs=2e-5)  # measured <= 2e-4 relative


@pytest.mark.parametrize("A,B,C", [(4.5, -0.6, 0.25), (1.0, -1.5, 0.7), (0.3, -0.05, 2.0)])
def test_braking_curve_of_an_anti_damped_model(A, B, C):
    """b > 0 (B = -b < 0) with B^2 < 4 A C: the arc g(x) = A x^2 + B x + C > 0 still stops every
    rate; D is the integral, R its inverse, the full brake stops on the target (DOP853)."""
    w = BrakingCurve.omega_min(A, B, C) + 2.0
    assert BrakingCurve.omega_min(A, B, C) == pytest.approx(
        min(((A * x + B) * x + C) / x for x in np.linspace(1e-3, 20.0, 200001)), rel=1e-6)
    cur = BrakingCurve(A, B, C, w, 50.0)
    for rho in (1e-3, 0.1, 0.7, 3.0):
        ref = quad(lambda x: x / (A * x * x + B * x + C), 0.0, rho, epsabs=0, epsrel=1e-13)[0]
        assert cur.distance(rho) == pytest.approx(ref, rel=1e-11)
        assert cur.inverse(cur.distance(rho)) == pytest.approx(rho, rel=1e-10)

    def stop(t, y):
        return y[1]

    stop.terminal = True
    rho = 0.8
    sol = solve_ivp(lambda t, y: [y[1], -(A * y[1] + B) * y[1] - C], (0.0, 100.0), [0.0, rho],
                    method="DOP853", rtol=1e-12, atol=1e-14, events=stop)
    assert sol.y_events[0][0][0] == pytest.approx(cur.distance(rho), rel=1e-9)
    with pytest.raises(InvalidParameterError):
        BrakingCurve(A, -2.0 * math.sqrt(A * C), C, w, 50.0)  # B^2 = 4 A C: a rate it holds
    with pytest.raises(InvalidParameterError):
        BrakingCurve(A, -2.1 * math.sqrt(A * C), C, w, 50.0)


# ------------------------------------------------------------------ the closed loop, exact
def _optimum(T, R, psi3, model=None):
    """The minimum time of the exact model and its actuator at rest to rest (the input back to
    0), a reference written independently of the law: commands u_max for t1, then u_min until
    the state meets the release curve (from which u_max brings the input back to 0 exactly when
    the rate is: integrated backwards from rest by DOP853), then the release; t1 by brentq on
    the final heading."""
    mdl = M1 if model is None else model
    a, b, alpha = mdl.a, mdl.b, mdl.alpha

    def fwd(y, w):
        return [a * w[0] * abs(w[0]) + b * w[0] + y / alpha, w[0]]

    # the release curve: backwards from rest, y falls as the release's input rose
    def back(tau, z):
        y, r, d = z
        ydot = R if T == 0.0 else _ydot(y, M1.u_max, T, R)
        return [-ydot, -(a * r * abs(r) + b * r + y / alpha), r]

    def full(tau, z):
        return z[0] - M1.u_min

    full.terminal = True
    rel = solve_ivp(back, (0.0, 30.0), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-14, events=full, dense_output=True, max_step=0.005)
    taus = np.linspace(0.0, rel.t[-1], 20001)
    yt, rt, dt_ = rel.sol(taus)
    order = np.argsort(yt)

    def gamma(y):  # rate, heading to go and time to go on the release at input y <= 0
        return (np.interp(y, yt[order], rt[order]), np.interp(y, yt[order], dt_[order]),
                np.interp(y, yt[order], taus[order]))

    def end(t1):
        z = _phase(T, R, M1.u_max, [0.0, 0.0, 0.0], t1, fwd)[1]
        t2, z = _phase(T, R, M1.u_min, z, 30.0, fwd,
                       event=lambda q: q[1] if q[0] > 0.0 else q[1] - gamma(q[0])[0])
        _, d_rel, tau = gamma(z[0])
        return z[2] + d_rel, t1 + t2 + tau

    t1 = brentq(lambda t: end(t)[0] - psi3, 1e-3, 20.0, xtol=1e-10)
    return end(t1)[1]


# the same vehicle anti-damped at small rates (b = +0.8 1/s, the released fit of REMUS)
M1U = YawModel.from_coefficients(-4.5, 0.8, 0.95, 13.6 * DEG, -13.6 * DEG, name="anti-damped")


@pytest.mark.parametrize("name,model", [(n, M1) for n in sorted(ACTUATORS)]
                         + [("lag 0.3 s, 10 deg/s", M1U), ("lag 0.1 s, 30 deg/s", M1U)],
                         ids=[*sorted(ACTUATORS), "anti-damped, lag 0.3 s, 10 deg/s",
                              "anti-damped, lag 0.1 s, 30 deg/s"])
@pytest.mark.parametrize("deg", [45, 90])
def test_settles_near_the_actuator_aware_minimum_time_on_the_exact_model(name, model, deg):
    T, R = ACTUATORS[name]
    act = Actuator(time_constant=T, rate_limit=None if math.isinf(R) else R)
    psi3 = deg * DEG
    Tstar = _optimum(T, R, psi3, model)
    ap = TimeOptimalAutopilot(model.with_actuator(act), sample_time=TS)
    res = simulate(Plant(model, actuator=act), ap, psi3, Tstar + 10.0, dt=TS / 10,
                   controller_dt=TS)
    ts = _settling(res.t, res.psi, res.r, psi3)
    # measured 1.016-1.064 for the damped model; the anti-damped one behind the slower fins
    # 1.107-1.153 since the loop's bandwidth is capped by the rate limit (7.2 and 10.3 1/s
    # instead of 15: docs/autopilot.md section 3), the price of a hold that does not cycle on
    # the coupled vehicle this model was fitted to
    assert Tstar < ts < (1.10 if model.b <= 0.0 else 1.16) * Tstar
    assert res.metrics.overshoot < 0.01 * DEG
    hold = res.t > ts
    y = res.x[hold, 2]
    # it settles, no cycle (monotone for the damped model; the anti-damped one goes once past
    # zero to stop the drift it starts: measured 1.4 x the input at settling)
    assert np.sum(np.abs(np.diff(y))) <= (1.05 if model.b <= 0.0 else 2.0) * abs(y[0]) + 1e-6
    assert abs(y[-1]) < 1e-6


def test_a_declared_dead_time_is_bridged_by_prediction():
    """A 0.1 s dead time on top of the lag and the rate limit: declared, the autopilot settles
    one dead time later than without it, with no overshoot; undeclared, it is warned of and
    the loop is much worse."""
    psi3 = 90 * DEG
    base = Actuator(time_constant=0.1, rate_limit=30 * DEG)
    slow = base.replace(delay=0.1)
    runs = {}
    for key, model_act in (("none", base), ("declared", slow), ("undeclared", base)):
        plant = Plant(M1, actuator=base if key == "none" else slow)
        ap = TimeOptimalAutopilot(M1.with_actuator(model_act), sample_time=TS)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = simulate(plant, ap, psi3, 16.0, dt=TS / 10, controller_dt=TS)
        runs[key] = (res, [w for w in caught if issubclass(w.category, ActuatorModelWarning)])
    t0 = _settling(runs["none"][0].t, runs["none"][0].psi, runs["none"][0].r, psi3)
    t1 = _settling(runs["declared"][0].t, runs["declared"][0].psi, runs["declared"][0].r, psi3)
    assert t0 < t1 < 1.2 * t0  # the default rate loop is slower with a dead time (0.2/delay)
    assert runs["declared"][0].metrics.overshoot < 0.01 * DEG and not runs["declared"][1]
    assert runs["undeclared"][1] and "dead time" in str(runs["undeclared"][1][0].message)
    bad = runs["undeclared"][0]
    assert bad.metrics.overshoot > 10 * max(runs["declared"][0].metrics.overshoot, 1e-4)
    # with the rate loop of the run without the dead time, the prediction makes it exact:
    # the same run, one dead time later
    k = TimeOptimalAutopilot(M1.with_actuator(base), sample_time=TS).design.rate_bandwidth
    ap = TimeOptimalAutopilot(M1.with_actuator(slow), sample_time=TS, rate_bandwidth=k)
    res = simulate(Plant(M1, actuator=slow), ap, psi3, 16.0, dt=TS / 10, controller_dt=TS)
    assert _settling(res.t, res.psi, res.r, psi3) == pytest.approx(t0 + 0.1, abs=2 * TS)
    late = res.t >= 0.1
    early = np.interp(res.t[late] - 0.1, runs["none"][0].t, runs["none"][0].psi)
    assert np.max(np.abs(res.psi[late] - early)) < 1e-6  # measured 3e-9 rad


# ------------------------------------------------------------------ configuration (issue 16)
def test_the_configuration_stays_as_given_and_the_design_holds_the_resolved_values():
    act = Actuator(sign=-1, time_constant=0.1, rate_limit=30 * DEG)
    model = M1.with_actuator(act)
    ap = TimeOptimalAutopilot(model, sample_time=TS)
    assert ap.rate_bandwidth is None and ap.heading_bandwidth is None  # as given
    assert ap.actuator == "model" and ap.actuator_lag is None
    d = ap.design
    assert d.actuator == act and d.sign == -1 and d.command_bounds == model.command_bounds
    # the rate limit's bound on the loop (docs/autopilot.md section 3), below 0.3/h here
    k_rate = (2.0 * act.rate_limit / (M1.alpha * 1e-3)) ** (1.0 / 3.0)
    assert k_rate < 0.3 / TS
    assert d.rate_bandwidth == pytest.approx(min(0.3 / TS, 30.0, k_rate))
    assert d.heading_bandwidth > 0.0
    assert ap == TimeOptimalAutopilot(model, sample_time=TS)  # compared by configuration
    with pytest.raises(AttributeError):
        ap.rate_bandwidth = 3.0  # frozen
    # an explicit argument overrides the model's actuator, field by field or whole
    assert TimeOptimalAutopilot(model, sample_time=TS, actuator_lag=0.3).design.actuator == \
        act.replace(time_constant=0.3)
    assert TimeOptimalAutopilot(model, sample_time=TS, actuator=None).design.actuator is None
    # the state is explicit: step is pure, a session keeps it
    s0 = ap.initial_state()
    u1, _, s1 = ap.step(s0, 0.0, 0.0, 0.0, 1.0)
    assert ap.step(s0, 0.0, 0.0, 0.0, 1.0) == (u1, _, s1)
    sess = ap.session()
    assert sess.command(0.0, 0.0, 0.0, 1.0) == u1 and sess.state == s1
    sess.reset()
    assert sess.state == s0


def test_the_output_is_the_command_through_the_sign():
    """The same manoeuvre with the actuator's sign flipped: the commands are opposite and the
    plant (its actuator applying the sign) turns the same way."""
    act = Actuator(time_constant=0.1, rate_limit=30 * DEG)
    runs = []
    for sign in (1, -1):
        a = act.replace(sign=sign)
        res = simulate(Plant(M1, actuator=a), TimeOptimalAutopilot(M1.with_actuator(a),
                       sample_time=TS), 45 * DEG, 8.0, dt=TS / 10, controller_dt=TS)
        runs.append(res)
    assert np.allclose(runs[0].u, -runs[1].u, atol=1e-12)
    assert np.allclose(runs[0].psi, runs[1].psi, atol=1e-12)
    assert np.max(runs[0].u) == pytest.approx(M1.u_max)


def test_a_model_without_actuator_warns_once():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ap = TimeOptimalAutopilot(M1, sample_time=TS)
        ap.step(ap.initial_state(), 0.0, 0.0, 0.0, 1.0)
        simulate(Plant.exact(M1), ap, 0.3, 1.0, dt=2e-3, controller_dt=TS)
    ours = [w for w in caught if issubclass(w.category, ActuatorModelWarning)]
    assert len(ours) == 1 and "ideal" in str(ours[0].message)
    assert ours[0].filename == __file__  # it points at the caller
    with warnings.catch_warnings():
        warnings.simplefilter("error", ActuatorModelWarning)
        TimeOptimalAutopilot(M1, sample_time=TS, actuator=None)  # declared ideal: no warning


def test_simulate_warns_when_the_plant_actuator_is_slower_than_the_model():
    model_act = Actuator(time_constant=0.1, rate_limit=30 * DEG)
    ap = TimeOptimalAutopilot(M1.with_actuator(model_act), sample_time=TS)
    cases = {"lag 0.2 s > 0.1 s": model_act.replace(time_constant=0.2),
             "rate limit": model_act.replace(rate_limit=10 * DEG),
             "dead time": model_act.replace(delay=0.05)}
    for needle, plant_act in cases.items():
        with pytest.warns(ActuatorModelWarning, match=needle):
            simulate(Plant(M1, actuator=plant_act), ap, 0.1, 0.5, dt=2e-3, controller_dt=TS)
    with warnings.catch_warnings():  # as fast, or faster: no warning
        warnings.simplefilter("error", ActuatorModelWarning)
        for plant_act in (model_act, model_act.replace(time_constant=0.05, rate_limit=1.0),
                          # within an identification's few per cent: the same fin
                          model_act.replace(time_constant=0.105, rate_limit=29 * DEG)):
            simulate(Plant(M1, actuator=plant_act), ap, 0.1, 0.5, dt=2e-3, controller_dt=TS)
