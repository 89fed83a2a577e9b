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
