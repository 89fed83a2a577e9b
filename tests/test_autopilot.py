"""tot_control.autopilot: the PTOS law against independent references (DOP853, plan()'s T*,
Pontryagin's switching curve) and against hostile measurements (it never raises)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from tot_closedform import Actuator, plan
from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel, load_vehicle
from tot_control import (
    SMC,
    CallablePlant,
    MeasurementNoise,
    ParameterVariation,
    Plant,
    corner_plants,
    simulate,
    smc_gain,
)
from tot_control.autopilot import BrakingCurve, TimeOptimalAutopilot
from tot_control.scenarios import paper_bounds

M = YawModel.paper()
PRESTERO = load_vehicle("remus100_prestero")
# these tests are about the ideal actuator: a model without one warns (tested separately)
pytestmark = pytest.mark.filterwarnings("ignore::tot_closedform.errors.ActuatorModelWarning")
_LAGGED = PRESTERO.with_actuator(Actuator(sign=-1, time_constant=0.3, rate_limit=3.0))
TS = 0.02  # the 20 ms sample period of issue 12
BAND = math.radians(0.5)


# ------------------------------------------------------------------ the braking curve
@pytest.mark.parametrize("A,B,C", [(0.27, 1.42, 2.05), (11.3, 0.37, 0.37), (0.0, 1.0, 0.5),
                                   (0.5, 0.0, 1.0), (0.0, 0.0, 2.0)])
def test_braking_distance_is_the_integral_and_inverse_inverts_it(A, B, C):
    w = BrakingCurve.omega_min(A, B, C) + 3.0
    cap = 50.0 if A + B > 0 else math.inf
    cur = BrakingCurve(A, B, C, w, cap)
    for rho in (1e-4, 0.05, 0.7, 3.0, 20.0):
        ref = quad(lambda x: x / (A * x * x + B * x + C), 0.0, rho, epsabs=0, epsrel=1e-13)[0]
        assert cur.distance(rho) == pytest.approx(ref, rel=1e-12)
        assert cur.inverse(cur.distance(rho)) == pytest.approx(rho, rel=1e-11)


@pytest.mark.parametrize("model", [M, PRESTERO], ids=["paper", "prestero"])
def test_full_brake_from_the_curve_stops_on_the_target(model):
    """The curve is the switching curve: from rate rho at D(rho) before the target, the full
    brake on the exact model (DOP853) reaches rest on the target."""
    cur = BrakingCurve(abs(model.a), abs(model.b), -model.u_min / model.alpha,
                       BrakingCurve.omega_min(abs(model.a), abs(model.b),
                                              -model.u_min / model.alpha) + 1.0, 100.0)
    rho = 0.9 * model.terminal_rate_max
    d = cur.distance(rho)

    def rhs(t, y):
        return [y[1], model.f(y[1], model.u_min)]

    def stop(t, y):
        return y[1]

    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 100.0), [0.0, rho], method="DOP853", rtol=1e-12, atol=1e-14,
                    events=stop)
    assert sol.y_events[0][0][0] == pytest.approx(d, rel=1e-9)


def test_rate_reference_is_continuous_in_value_and_slope_at_the_hand_over():
    ap = TimeOptimalAutopilot(M, sample_time=TS, actuator=None)
    w = ap.design.heading_bandwidth
    for cur, sgn in zip(ap.design.curves, (1.0, -1.0), strict=True):
        dl = cur.d_l
        assert cur.g(cur.r_l) == pytest.approx(w * cur.r_l, rel=1e-12)
        for eps in (1e-7, 1e-9):
            lo = ap.rate_reference(sgn * (dl - eps))
            hi = ap.rate_reference(sgn * (dl + eps))
            assert abs(hi[0] - lo[0]) < 10 * eps * w
            assert hi[1] == pytest.approx(lo[1], rel=1e-5)
        # the command too, at a state on the reference
        r = sgn * cur.r_l
        ua = ap.law(sgn * (dl - 1e-9), r)[0]
        ub = ap.law(sgn * (dl + 1e-9), r)[0]
        assert abs(ua - ub) < 1e-6 * M.u_max
    assert ap.rate_reference(0.0) == (0.0, w)


# ------------------------------------------------------------------ on the exact model
@pytest.mark.parametrize("model", [M, PRESTERO], ids=["paper", "prestero"])
@pytest.mark.parametrize("deg,slack", [(10, 1.22), (90, 1.08), (180, 1.05)])
def test_arrives_near_the_minimum_time_without_overshoot_on_the_exact_model(model, deg, slack):
    """At 1 kHz with the whole braking authority the law is the time-optimal feedback up to
    the rate loop (k = 30/s, asked for: the default is at most ten times the model's own
    bandwidth) and the linear zone (omega = 15/s): they cost about 0.1 s, so the band of 1 mrad
    is reached within 22 % of plan()'s T* for 10 deg, 8 % for 90 deg, 5 % for 180 deg
    (characterisation, docs/autopilot.md)."""
    psi3 = math.radians(deg)
    T = plan(model, 0.0, psi3).duration
    ap = TimeOptimalAutopilot(model, sample_time=1e-3, braking_fraction=1.0, actuator=None,
                              rate_bandwidth=30.0)
    res = simulate(Plant.exact(model), ap, psi3, T + 3.0, band=1e-3)
    m = res.metrics
    assert 0.95 * T < m.arrival_time < slack * T
    assert m.overshoot < 1e-3
    assert abs(res.psi[-1] - psi3) < 1e-5 and abs(res.r[-1]) < 1e-5
    # it commands the full input on the way (time-optimal arcs), within the bounds
    assert np.max(res.u_cmd) == pytest.approx(model.u_max)
    assert np.min(res.u_cmd) >= model.u_min and np.max(res.u_cmd) <= model.u_max


def test_derated_brake_costs_little_and_holds_without_a_limit_cycle_at_20ms():
    psi3 = math.pi / 2
    T = plan(M, 0.0, psi3).duration
    res = simulate(Plant.exact(M), TimeOptimalAutopilot(M, sample_time=TS), psi3, 25.0,
                   controller_dt=TS, band=BAND)
    m = res.metrics
    assert m.arrival_time < 1.10 * T
    assert m.overshoot < math.radians(0.1)
    hold = res.t > m.arrival_time + 2.0
    assert np.ptp(res.u_cmd[hold]) < 1e-3 * M.u_max  # at rest, nothing moves


# ------------------------------------------------------------------ paper vehicle, Sim 2
@pytest.mark.parametrize("corner", sorted(corner_plants(M)))
def test_arrives_before_smc_tracking_the_derated_plan_on_every_sim2_corner(corner):
    """Simulation 2's uncertainty (eq. 46 box, 4 sin 5t on 10-15 s): the autopilot sized for
    the declared bounds arrives no later than SMC tracking the 0.4-derated plan, with no limit
    cycle in the hold (after the disturbance window)."""
    plant = corner_plants(M)[corner]
    psi3 = math.pi / 2
    bnd = paper_bounds(M)
    ref = plan(M.derated(0.4), 0.0, psi3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        K = smc_gain(M, bnd, 0.5, ref)
    smc = simulate(plant, SMC(M, 2.0, K), ref, 20.0, controller_dt=TS, band=BAND)
    ap = simulate(plant, TimeOptimalAutopilot(M, sample_time=TS, uncertainty=bnd), psi3, 20.0,
                  controller_dt=TS, band=BAND)
    assert math.isfinite(ap.metrics.arrival_time)
    if math.isfinite(smc.metrics.arrival_time):
        assert ap.metrics.arrival_time <= smc.metrics.arrival_time
    late = ap.t > 15.5
    tv = float(np.sum(np.abs(np.diff(ap.u_cmd[late]))) / (ap.t[-1] - 15.5))
    assert tv < 0.05  # N m/s
    assert ap.metrics.overshoot < math.radians(1.0)


# ------------------------------------------------------------------ hostile measurements
@settings(max_examples=300, deadline=None)
@given(t=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(0.0)),
       psi=st.floats(allow_nan=True, allow_infinity=True),
       r=st.floats(allow_nan=True, allow_infinity=True),
       target=st.floats(allow_nan=True, allow_infinity=True),
       t2=st.floats(allow_nan=True, allow_infinity=True),
       psi2=st.floats(allow_nan=True, allow_infinity=True),
       r2=st.floats(allow_nan=True, allow_infinity=True))
def test_command_never_raises_and_stays_in_bounds(t, psi, r, target, t2, psi2, r2):
    for model in (PRESTERO, _LAGGED):
        ap = TimeOptimalAutopilot(model, sample_time=TS).session()
        lo, hi = model.command_bounds
        for args in ((t, psi, r, target), (t2, psi2, r2, target), (t2, psi, r2, target + 1.0)):
            u = ap.command(*args)
            assert isinstance(u, float) and math.isfinite(u)
            assert lo <= u <= hi
        ap.reset()
        assert not ap.state.started


def test_targets_are_taken_modulo_two_pi_and_by_the_shortest_turn():
    a = TimeOptimalAutopilot(M, sample_time=TS).session()
    b = TimeOptimalAutopilot(M, sample_time=TS).session()
    for k, (p, r) in enumerate([(0.0, 0.0), (0.01, 0.3), (0.03, 0.5)]):
        assert a.command(k * TS, p, r, -0.4) == b.command(k * TS, p + 4 * math.pi, r,
                                                          -0.4 + 6 * math.pi)
    res = simulate(Plant.exact(M), TimeOptimalAutopilot(M, sample_time=TS),
                   2 * math.pi - math.radians(10), 8.0, controller_dt=TS, band=BAND)
    assert res.psi[-1] == pytest.approx(-math.radians(10), abs=1e-3)  # turned -10 deg
    pos = simulate(Plant.exact(M), TimeOptimalAutopilot(M, sample_time=TS, turn="positive"),
                   -math.radians(10), 12.0, controller_dt=TS)
    assert pos.x[-1, 0] == pytest.approx(2 * math.pi - math.radians(10), abs=1e-3)


def test_wrapped_heading_measurements_give_the_same_run():
    """A compass that reports psi in [0, 2 pi) must not change anything."""
    def f(t, x, u):
        r = x[1]
        return [r, M.a * r * abs(r) + M.b * r + u / M.alpha]

    class Compass(CallablePlant):
        def outputs(self, x):
            return np.mod(x[0], 2 * math.pi), x[1]

    plain = CallablePlant(f, u_min=M.u_min, u_max=M.u_max)
    wrapped = Compass(f, u_min=M.u_min, u_max=M.u_max)
    ra = simulate(plain, TimeOptimalAutopilot(M, sample_time=TS), 3.0, 6.0, controller_dt=TS,
                  psi0=-0.5)
    rb = simulate(wrapped, TimeOptimalAutopilot(M, sample_time=TS), 3.0, 6.0,
                  controller_dt=TS, psi0=-0.5)
    assert np.allclose(ra.u_cmd, rb.u_cmd, rtol=0, atol=1e-9 * M.u_max)  # rounding only
    assert np.allclose(ra.x, rb.x, rtol=0, atol=1e-10)
    assert abs(rb.x[-1, 0] - (3.0 - 2 * math.pi)) < 1e-3  # the shortest turn: -2.78 rad


class _Flaky:
    """Wraps a controller: every ``every``-th measurement is NaN (a missed sample), and the
    target steps to ``new_target`` after ``switch`` s."""

    def __init__(self, inner, every=4, switch=None, new_target=0.0):
        self.inner, self.every, self.switch, self.new_target = inner, every, switch, new_target
        self.name = inner.name

    def initial_state(self):
        return (0, 0.0, self.inner.initial_state())

    def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
        k, t, s = state
        if k % self.every == self.every - 1:
            psi, r = math.nan, math.inf
        if self.switch is not None and t >= self.switch:
            psi_d = self.new_target
        u, e, s = self.inner.update(s, psi, r, psi_d, r_d, rdot_d, dt)
        return u, e, (k + 1, t + dt, s)


def test_hostile_plant_missed_samples_noise_fast_rate_and_a_target_step():
    """Heavier, less damped than the model, a disturbance, noisy and missing measurements, a
    start at three times the terminal rate the wrong way, and a new target mid-turn: no
    exception, every command finite and inside the model's bounds, and it ends on the new
    target."""
    plant = Plant(M, alpha=ParameterVariation(offset=0.2), a=ParameterVariation(offset=-0.8),
                  b=ParameterVariation(offset=-0.8, amplitude=0.1, omega=2.0),
                  disturbance=__import__("tot_control").Disturbance(amplitude=3.0, t_on=1.0,
                                                                     t_off=4.0))
    ap = TimeOptimalAutopilot(M, sample_time=TS)
    ctrl = _Flaky(ap, every=5, switch=2.0, new_target=-2.0)
    r0 = -3.0 * M.terminal_rate_max
    res = simulate(plant, ctrl, 1.0, 16.0, controller_dt=TS, r0=r0,
                   noise=MeasurementNoise(psi_std=2e-3, r_std=1e-2, seed=3))
    assert np.all(np.isfinite(res.u_cmd))
    assert np.min(res.u_cmd) >= M.u_min and np.max(res.u_cmd) <= M.u_max
    late = res.t > 10.0
    assert np.max(np.abs(res.psi[late] + 2.0)) < 0.01  # on the new target, within the noise


def test_irregular_and_repeated_time_stamps_are_handled():
    ap = TimeOptimalAutopilot(M, sample_time=TS).session()
    us = [ap.command(t, 0.0, 0.0, 1.0) for t in (0.0, 0.0, -1.0, 0.5, float("nan"), 0.52)]
    assert all(math.isfinite(u) for u in us)
    assert ap.state.t > 0.5


def test_rate_limit_caps_the_reference():
    ap = TimeOptimalAutopilot(M, sample_time=1e-3, r_max=0.5)
    res = simulate(Plant.exact(M), ap, 3.0, 12.0)
    assert np.max(res.r) < 0.5 + 0.01
    assert abs(res.psi[-1] - 3.0) < 1e-4
    T = plan(M, 0.0, 3.0, r_max=0.5).duration
    assert res.metrics.arrival_time < 1.05 * T


@pytest.mark.parametrize("kw", [{"sample_time": 0.0}, {"braking_fraction": 0.0},
                                {"braking_fraction": 1.5}, {"heading_bandwidth": 1.0},
                                {"turn": "left"}, {"actuator_lag": -1.0},
                                {"rate_bandwidth": -2.0}, {"r_max": 0.0}])
def test_invalid_settings_raise(kw):
    args = {"sample_time": TS}
    args.update(kw)
    with pytest.raises(InvalidParameterError):
        TimeOptimalAutopilot(M, **args)
    with pytest.raises(InvalidParameterError):
        TimeOptimalAutopilot("paper", sample_time=TS)


def test_the_model_actuator_keeps_the_coupled_loop_free_of_limit_cycles():
    """The coupled REMUS 100 with a 0.1 s fin lag and a 30 deg/s rudder rate limit: with an
    ideal actuator assumed, the 15/s rate loop drives the rudder into a full-range limit cycle
    (and simulate warns of the slower plant); with the fin in the model, the law lands the turn
    and holds it (the model is the vehicle's steady-turn reduction; its actuator maps the
    vehicle's own command to the reduced input, sign(N_uud) x rudder)."""
    from tot_closedform.errors import ActuatorModelWarning
    from tot_control import VehiclePlant
    from tot_vehicle import Vehicle

    base = Vehicle.preset("remus100_prestero")
    model = base.reduce("steady-turn", input="rudder")
    fin = {"time_constant": 0.1, "rate_limit": math.radians(30.0)}
    veh = base.replace(actuator=Actuator(**fin))
    told = model.with_actuator(Actuator(sign=int(model.rudder_per_input), **fin))
    naive = TimeOptimalAutopilot(model, sample_time=TS, actuator=None)
    with pytest.warns(ActuatorModelWarning, match="slower"):
        bad = simulate(VehiclePlant.for_model(veh, model), naive, math.pi / 2, 25.0, dt=2e-3,
                       controller_dt=TS, band=BAND)
    good = simulate(VehiclePlant.for_model(veh, told), TimeOptimalAutopilot(told,
                    sample_time=TS), math.pi / 2, 25.0, dt=2e-3, controller_dt=TS, band=BAND)
    late = bad.t > 18.0
    assert np.ptp(bad.u[late]) > 0.9 * (model.u_max - model.u_min)  # the limit cycle
    late = good.t > 18.0
    assert np.ptp(good.u[late]) < 1e-3 * model.u_max
    assert good.metrics.arrival_time < 11.0  # measured 9.6 s
    # the steady-turn reduction over-estimates the coupled vehicle's braking (docs/vehicle.md):
    # the switch comes late for the true vehicle, 2.0 deg beyond (an identified model: 0.005)
    assert good.metrics.overshoot < math.radians(2.5)
