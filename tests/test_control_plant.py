"""tot_control: plant integration (against scipy), zero-order hold, saturation, metrics, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel
from tot_control import (
    PID,
    SMC,
    STSMC,
    Disturbance,
    MeasurementNoise,
    ParameterVariation,
    Plant,
    UncertaintyBounds,
    sat,
    simulate,
)
from tot_control.simulate import arrival_time, chattering_index, compute_metrics

M = YawModel.paper()


class _Rest:
    """A reference that stays at rest at psi = 0 (for open-loop tests)."""

    duration = 0.0

    def at(self, t):
        from tot_closedform import TrajectoryState

        z = np.zeros_like(np.asarray(t, dtype=float))
        return TrajectoryState(z, z, z, z)


class _OpenLoop:
    """Open-loop torque u(k * cdt) = 40 sin(1.3 t) + 5 (sometimes beyond the bounds)."""

    lam = 1.0
    model_hat = M

    def __init__(self) -> None:
        self.name = "open loop"

    def initial_state(self):
        return (0.0,)

    def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
        (t,) = state
        return 40.0 * math.sin(1.3 * t) + 5.0, 0.0, (t + dt,)


def _tv_plant() -> Plant:
    return Plant(M, alpha=ParameterVariation(offset=0.1, amplitude=0.1, omega=0.9),
                 a=ParameterVariation(amplitude=0.8, omega=0.7, phase=1.0),
                 b=ParameterVariation(offset=-0.3, amplitude=0.5, omega=0.4),
                 disturbance=Disturbance(amplitude=4.0, omega=5.0, t_on=2.0, t_off=3.0))


def _scipy_reference(plant: Plant, cdt: float, t_end: float, psi0: float, r0: float):
    """Integrate the same ZOH torque interval by interval with a tight-tolerance DOP853."""
    y = np.array([psi0, r0])
    out = [y.copy()]
    nk = int(round(t_end / cdt))
    for k in range(nk):
        t0 = k * cdt
        u = plant.saturate(40.0 * math.sin(1.3 * t0) + 5.0)

        # the disturbance window edges are interval edges: decide on/off per interval
        dist_on = plant.disturbance.t_on <= t0 + 0.5 * cdt < plant.disturbance.t_off

        def rhs(t, yy, u=u, on=dist_on):
            al, a, b = plant.coefficients(t)
            d = plant.disturbance.amplitude * math.sin(plant.disturbance.omega * t) if on else 0.0
            return [yy[1], float(a * yy[1] * abs(yy[1]) + b * yy[1] + (u + d) / al)]

        sol = solve_ivp(rhs, (t0, t0 + cdt), y, method="DOP853", rtol=1e-12, atol=1e-13)
        y = sol.y[:, -1]
        out.append(y.copy())
    return np.array(out)


def test_rk4_matches_solve_ivp_with_time_varying_plant_and_zoh():
    plant = _tv_plant()
    cdt, t_end = 0.05, 5.0
    res = simulate(plant, _OpenLoop(), _Rest(), t_end, dt=1e-3, controller_dt=cdt,
                   psi0=0.3, r0=-0.2, metric_window=None)
    ref = _scipy_reference(plant, cdt, t_end, 0.3, -0.2)
    idx = np.arange(0, res.t.size, int(round(cdt / 1e-3)))
    assert np.max(np.abs(res.psi[idx] - ref[:, 0])) < 1e-9
    assert np.max(np.abs(res.r[idx] - ref[:, 1])) < 1e-9
    # the saturation was active (the command reaches 45 N m) and the disturbance was on
    assert res.metrics.time_in_saturation > 0.5
    assert np.max(res.u) == pytest.approx(M.u_max)
    assert np.min(res.u) >= M.u_min


def test_rk4_is_fourth_order():
    plant = _tv_plant()
    ref = _scipy_reference(plant, 0.05, 2.0, 0.0, 0.5)[-1]
    errs = []
    for dt in (0.01, 0.005):
        res = simulate(plant, _OpenLoop(), _Rest(), 2.0, dt=dt, controller_dt=0.05, r0=0.5,
                       metric_window=None)
        errs.append(abs(res.r[-1] - ref[1]))
    assert 10.0 < errs[0] / errs[1] < 22.0  # 2^4 = 16


def test_zero_order_hold_and_recorded_acceleration():
    plant = Plant.exact(M)
    res = simulate(plant, _OpenLoop(), _Rest(), 1.0, dt=1e-3, controller_dt=1e-2,
                   metric_window=None)
    blocks = res.u[:-1].reshape(-1, 10)
    assert np.all(blocks == blocks[:, :1])
    assert not np.all(blocks[1:, 0] == blocks[:-1, 0])
    assert np.allclose(res.rdot, M.f(res.r, res.u))


def test_controller_sees_noisy_state_metrics_use_true_state():
    from tot_control.scenarios import paper_reference

    ref = paper_reference(0.4)
    c = SMC(M, 2.0, 10.0)
    noise = MeasurementNoise(psi_std=1e-3, r_std=1e-2, seed=7)
    a = simulate(Plant.exact(M), c, ref, 3.0, noise=noise)
    b = simulate(Plant.exact(M), c, ref, 3.0, noise=noise)
    clean = simulate(Plant.exact(M), c, ref, 3.0)
    assert np.array_equal(a.u, b.u)
    assert not np.array_equal(a.u, clean.u)
    assert np.allclose(a.s, (a.r - a.r_d) + 2.0 * (a.psi - a.psi_d))


def test_disturbance_window_and_bounds():
    d = Disturbance()
    t = np.array([9.999, 10.0, 12.0, 15.0, 15.001])
    assert np.allclose(d(t), [0.0, 4 * math.sin(50.0), 4 * math.sin(60.0), 0.0, 0.0])
    assert d(14.999) == pytest.approx(4 * math.sin(5 * 14.999))
    assert d.bound == 4.0 and d.rate_bound == 20.0 and d.window == (10.0, 15.0)
    assert Disturbance.none().window is None
    p = _tv_plant()
    Om, D, Da, Db = p.bounds()
    al, a, b = p.coefficients(np.linspace(0, 50, 20001))
    assert np.max(np.abs(al - M.alpha)) <= Om + 1e-12
    assert np.max(np.abs(a - M.a)) <= Da + 1e-12
    assert np.max(np.abs(b - M.b)) <= Db + 1e-12
    ub = UncertaintyBounds.from_plant(p)
    assert ub.Omega == pytest.approx(Om) and ub.D_rate == 20.0


def test_metric_helpers_on_known_signals():
    t = np.linspace(0.0, 10.0, 10001)
    psi = np.where(t < 3.0, 0.0, 1.0)
    psi[5000] = 0.98  # leaves the band once at t = 5
    assert arrival_time(t, psi, 1.0, 0.01) == pytest.approx(t[5001])
    assert math.isnan(arrival_time(t, np.zeros_like(t), 1.0, 0.01))
    sq = np.where((np.arange(t.size) // 10) % 2 == 0, 1.0, -1.0)  # flips every 10 samples
    assert chattering_index(t, sq) == pytest.approx(2.0 * 1000 / 10.0, rel=1e-3)
    u = np.full_like(t, 3.0)
    m = compute_metrics(t, psi, psi, np.zeros_like(t), u, u, 1.0, 0.0, 3.0, (2.0, 4.0))
    assert m.control_energy == pytest.approx(90.0, rel=1e-3)
    assert m.time_in_saturation == 0.0 and m.max_abs_s_window == 0.0


def test_sat_eq41():
    assert sat(0.5, 1.0) == 0.5 and sat(3.0, 1.0) == 1.0 and sat(-3.0, 2.0) == -1.0
    assert np.allclose(sat(np.array([-2.0, 0.1, 2.0]), 0.2), [-1.0, 0.5, 1.0])
    with pytest.raises(InvalidParameterError):
        sat(1.0, 0.0)


@pytest.mark.parametrize("make", [
    lambda: SMC(M, 2.0, -1.0),
    lambda: SMC(M, 0.0, 1.0),
    lambda: SMC(M, float("nan"), 1.0),
    lambda: SMC(M, 2.0, 1.0, phi=-0.1),
    lambda: STSMC(M, 2.0, 1.0, -2.0),
    lambda: PID(M, Kp=-1.0, Ki=0.0, Kd=0.0),
    lambda: PID.pole_placement(M, 0.0),
    lambda: UncertaintyBounds(Omega=-1.0),
    lambda: ParameterVariation(amplitude=-0.1),
    lambda: Plant(M, alpha=ParameterVariation(offset=1.0)),
    lambda: Plant(M, a=ParameterVariation(offset=0.5, amplitude=0.6)),
    lambda: Disturbance(t_on=5.0, t_off=1.0),
])
def test_invalid_parameters_raise(make):
    with pytest.raises(InvalidParameterError):
        make()


@pytest.mark.parametrize("kw", [{"dt": 0.0}, {"dt": -1e-3}, {"dt": float("nan")},
                                {"controller_dt": 1.5e-3}, {"controller_dt": 0.0},
                                {"band": 0.0}])
def test_invalid_simulation_settings_raise(kw):
    with pytest.raises(InvalidParameterError):
        simulate(Plant.exact(M), SMC(M, 1.0, 1.0), _Rest(), 1.0, **kw)
    with pytest.raises(InvalidParameterError):
        simulate(Plant.exact(M), SMC(M, 1.0, 1.0), _Rest(), -1.0)


# ------------------------------------------------------------------ the plant protocol
from tot_control import CallablePlant, HeadingCommand  # noqa: E402
from tot_control.plants import Actuator  # noqa: E402


def _yaw_f(t, x, u):
    """The paper vehicle written by a user, with operators only (traceable)."""
    r = x[1]
    return [r, M.a * r * abs(r) + M.b * r + u / M.alpha]


def test_callable_plant_is_traced_and_equals_the_builtin_plant():
    ref = __import__("tot_control.scenarios", fromlist=["paper_reference"]).paper_reference(0.4)
    c = SMC(M, 2.0, 5.0)
    user = CallablePlant(_yaw_f, u_min=M.u_min, u_max=M.u_max)
    a = simulate(user, c, ref, 4.0)
    b = simulate(Plant.exact(M), c, ref, 4.0)
    assert a.info["plant_rhs"] == "traced"
    assert np.max(np.abs(a.psi - b.psi)) < 1e-12 and np.max(np.abs(a.r - b.r)) < 1e-12
    assert np.allclose(a.rdot, M.f(a.r, a.u), rtol=0, atol=1e-12)


def test_untraceable_callable_plant_runs_through_a_callback_and_matches_scipy():
    """math.sin and an if on the value cannot be traced with CasADi symbols (math.sin of a
    symbol even returns nan silently): the trace check notices and the simulator calls the
    function numerically; the result matches DOP853 to the RK4 accuracy."""
    def f(t, x, u):
        r = x[1]
        gust = 0.5 * math.sin(3.0 * t) if t >= 0.0 else 0.0
        return [r, M.a * r * abs(r) + M.b * r + (u + gust) / M.alpha]

    user = CallablePlant(f, u_min=M.u_min, u_max=M.u_max)
    res = simulate(user, _OpenLoop(), _Rest(), 1.0, dt=1e-3, controller_dt=0.05, r0=0.1,
                   metric_window=None)
    assert res.info["plant_rhs"] == "callback"
    y = np.array([0.0, 0.1])
    for k in range(20):
        t0 = 0.05 * k
        u = min(max(40.0 * math.sin(1.3 * t0) + 5.0, M.u_min), M.u_max)
        sol = solve_ivp(lambda t, yy, u=u: f(t, yy, u), (t0, t0 + 0.05), y, method="DOP853",
                        rtol=1e-12, atol=1e-13, max_step=0.01)
        y = sol.y[:, -1]
    assert abs(res.psi[-1] - y[0]) < 1e-7 and abs(res.r[-1] - y[1]) < 1e-6


def test_step_only_plant_is_advanced_by_its_own_step():
    """A user's own simulator (exact discretisation of r' = -r + u): the simulator calls
    step() once per integration step and records what it returns."""
    class Exact:
        state_names = ("psi", "r")
        u_min, u_max = -1.0, 1.0

        def initial_state(self, psi0, r0):
            return [psi0, r0]

        def outputs(self, x):
            return x[0], x[1]

        def step(self, t, x, u, h):
            e = math.exp(-h)
            r1 = u + (x[1] - u) * e
            return [x[0] + u * h + (x[1] - u) * (1.0 - e), r1]

    class Const:
        lam = 1.0

        def initial_state(self):
            return ()

        def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
            return 0.5, 0.0, state

    res = simulate(Exact(), Const(), _Rest(), 2.0, dt=1e-2)
    assert res.info["plant_rhs"] == "step"
    t = res.t
    assert np.allclose(res.r, 0.5 * (1.0 - np.exp(-t)), atol=1e-14)
    assert np.allclose(res.psi, 0.5 * (t - 1.0 + np.exp(-t)), atol=1e-13)


def test_cvodes_and_rk_agree_with_scipy():
    plant = _tv_plant()
    ref = _scipy_reference(plant, 0.05, 3.0, 0.3, -0.2)
    idx = np.arange(0, 3001, 50)
    for method, tol in (("rk", 1e-9), ("cvodes", 1e-8)):
        res = simulate(plant, _OpenLoop(), _Rest(), 3.0, dt=1e-3, controller_dt=0.05,
                       psi0=0.3, r0=-0.2, metric_window=None, method=method)
        assert np.max(np.abs(res.psi[idx] - ref[:, 0])) < tol
        assert np.max(np.abs(res.r[idx] - ref[:, 1])) < tol


def test_actuator_lag_and_rate_limit_match_scipy():
    """Plant with a first-order, rate-limited actuator: the state gains the delivered torque,
    which follows y' = clip((u - y)/T, -R, R)."""
    act = Actuator(time_constant=0.2, rate_limit=50.0)
    plant = Plant(M, actuator=act)
    assert plant.state_names == ("psi", "r", "torque")
    res = simulate(plant, _OpenLoop(), _Rest(), 2.0, dt=1e-3, controller_dt=0.05,
                   metric_window=None)
    y = np.array(plant.initial_state(0.0, 0.0))
    for k in range(40):
        t0 = 0.05 * k
        u = plant.saturate(40.0 * math.sin(1.3 * t0) + 5.0)

        def rhs(t, s, u=u):
            return [s[1], M.a * s[1] * abs(s[1]) + M.b * s[1] + s[2] / M.alpha,
                    min(max((u - s[2]) / 0.2, -50.0), 50.0)]

        y = solve_ivp(rhs, (t0, t0 + 0.05), y, method="DOP853", rtol=1e-12, atol=1e-13,
                      max_step=0.005).y[:, -1]
    assert np.max(np.abs(res.x[-1] - y)) < 1e-6
    dq = np.diff(res.x[:, 2]) / 1e-3
    assert np.max(np.abs(dq)) <= 50.0 + 1e-6  # the rate limit binds ...
    assert np.max(np.abs(dq)) > 49.0  # ... and is reached
    with pytest.raises(InvalidParameterError):  # a step longer than the lag
        simulate(plant, _OpenLoop(), _Rest(), 1.0, dt=0.5)


def test_divergence_raises_divergence_error():
    from tot_closedform.errors import DivergenceError

    user = CallablePlant(lambda t, x, u: [x[1], x[1] * x[1]], u_min=-1.0, u_max=1.0)
    with pytest.raises(DivergenceError, match="diverged"):
        simulate(user, _OpenLoop(), _Rest(), 5.0, r0=2.0, metric_window=None)


def test_heading_command_takes_the_shortest_turn_and_reports_metrics():
    cmd = HeadingCommand(0.1, 2.0 * math.pi - 0.1)
    assert cmd.target == pytest.approx(-0.1)
    assert HeadingCommand(0.0, math.pi).target == pytest.approx(math.pi)  # half turn: +
    st = cmd.at(np.array([-1.0, 0.0, 5.0]))
    assert np.allclose(st.psi, [0.1, -0.1, -0.1]) and not np.any(st.r)
    res = simulate(Plant.exact(M), PID.pole_placement(M, 2.0), 2.0 * math.pi - 0.1, 8.0,
                   psi0=0.1, t_ref_start=0.5)
    assert res.target == pytest.approx(-0.1)
    assert abs(res.psi[-1] + 0.1) < 1e-3
    m = res.metrics
    assert m.reference_duration == 0.0 and m.arrival_time > 0.0
    assert m.overshoot >= 0.0 and m.hold_max_heading_error <= 0.01
    assert math.isnan(m.max_abs_s) is False  # the PID reports s (it has lam)


@pytest.mark.parametrize("bad", [
    {"reference": "north"},
    {"plant": object()},
    {"x0": [0.0, 0.0, 0.0]},
    {"method": "euler"},
])
def test_bad_simulate_arguments_raise(bad):
    kw = {"plant": Plant.exact(M), "reference": _Rest()}
    kw.update(bad)
    p, r = kw.pop("plant"), kw.pop("reference")
    with pytest.raises(InvalidParameterError):
        simulate(p, SMC(M, 1.0, 1.0), r, 1.0, **kw)


@pytest.mark.parametrize("make", [
    lambda: CallablePlant("not callable"),
    lambda: CallablePlant(_yaw_f, state_names=("psi",)),
    lambda: CallablePlant(_yaw_f, r_index=0),
    lambda: CallablePlant(_yaw_f, u_min=1.0, u_max=-1.0),
    lambda: Actuator(time_constant=-0.1),
    lambda: Actuator(time_constant=0.1, rate_limit=0.0),
    lambda: Actuator(sign=2),
    lambda: Actuator(delay=float("nan")),
])
def test_invalid_plants_raise(make):
    with pytest.raises(InvalidParameterError):
        make()
