"""Tests of tot_identify.fit_yaw_model (issue 11).

References: the logs of the noise-free tests are integrated by scipy's DOP853 (rtol 1e-12,
restarted at r = 0: ``tot_closedform.verify.integrate_phases``), independently of the CVODES
generator and of the NLP's RK4; the noisy tests check the estimates against the known truth in
units of the reported standard errors (fixed seeds: deterministic); the coupled test compares
the fitted model's planned times with the coupled optimum T* of ``tot_numeric``.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
import pytest

from tot_closedform import YawModel, load_vehicle, plan
from tot_closedform.errors import InvalidParameterError
from tot_closedform.verify import integrate_phases
from tot_control import CallablePlant
from tot_identify import (
    PRBS,
    Schedule,
    Turn,
    ZigZag,
    fit_logs,
    fit_yaw_model,
    synthesize_log,
)

Seg = namedtuple("Seg", "t_start t_end u")
D = math.radians
PAPER = load_vehicle("paper")
FOSSEN = load_vehicle("remus100_fossen")
PRESTERO = load_vehicle("remus100_prestero")


def dop853(model: YawModel, t: np.ndarray, u: np.ndarray, psi0: float = 0.0,
           r0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Heading and rate at the samples ``t`` under the held input ``u``, by DOP853."""
    y = np.array([psi0, r0])
    out = [y]
    for k in range(t.size - 1):
        y, _ = integrate_phases(model, y[0], y[1], [Seg(t[k], t[k + 1], u[k])])
        out.append(y)
    X = np.array(out)
    return X[:, 0], X[:, 1]


def rel_err(res, model: YawModel) -> np.ndarray:
    truth = np.array([model.a, model.b, model.alpha])
    return np.abs(res.coefficients.as_array() - truth) / np.abs(truth)


def test_generator_is_exact_against_dop853():
    log = synthesize_log(PRESTERO, ZigZag(PRESTERO.u_max, D(20)), 10.0, rate=20, jitter=0.6,
                         seed=4)
    psi, r = dop853(PRESTERO, log.t, log.u)
    assert np.max(np.abs(log.psi - psi)) < 1e-9
    assert np.max(np.abs(log.r - r)) < 1e-9
    # the zig-zag reversed at +-20 deg (sampled: within one sample's heading change)
    assert np.max(np.abs(np.diff(log.u[:-1]))) > 0
    assert 20.0 <= np.degrees(np.max(np.abs(log.psi))) < 20.0 + np.degrees(
        PRESTERO.terminal_rate_max * 0.05) + 10.0


@pytest.mark.parametrize("actuator", [None, {"T_delta": 0.15}], ids=["rudder", "fin-lag"])
def test_vehicle_log_is_exact_against_tot_vehicle_simulate(actuator):
    """The coupled vehicle through tot_control's plant (VehiclePlant) and PlantIntegrator,
    against tot_vehicle's own CVODES integration (restarted at every command change) of the
    logged rudder schedule, on uneven samples."""
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero")
    if actuator:
        v = v.with_actuator(**actuator)
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 30.0, rate=20, jitter=0.5, seed=6)
    assert log.input_kind == "rudder"
    sim = v.simulate([(float(t), float(u)) for t, u in zip(log.t, log.u, strict=True)],
                     float(log.t[-1]), schedule="times")
    st = sim.at(log.t)
    assert np.max(np.abs(st.psi - log.psi)) < 1e-9 and np.max(np.abs(st.r - log.r)) < 1e-9
    assert np.max(np.abs(st.v - log.v)) < 1e-9
    assert np.max(np.abs(st.surge - log.surge)) < 1e-9
    if actuator:  # the fin lags the command: the actual angle is logged too
        assert np.max(np.abs(st.delta - log.extra["delta_actual [rad]"])) < 1e-9
        assert np.max(np.abs(log.extra["delta_actual [rad]"] - log.u)) > D(5)
    else:
        assert "delta_actual [rad]" not in log.extra
    # the rudder command is logged as commanded: +delta_max first, whichever way it turns
    assert log.u[0] == v.delta_max and set(np.unique(log.u)) == {-v.delta_max, v.delta_max}


def test_untraceable_user_plant_is_exact_against_dop853():
    """A user's f(t, x, u) with an ``if`` on a value cannot be traced by CasADi: it runs
    through tot_control's callback, still exact on uneven samples."""
    from scipy.integrate import solve_ivp

    def f(t, x, u):
        r = float(x[1])
        quad = -0.5 * r * r if r > 0 else 0.5 * r * r  # an if: not traceable
        return [r, quad - r + u / 2.0]

    log = synthesize_log(f, ZigZag(1.0, D(20)), 10.0, rate=10, jitter=0.5, seed=1)
    y = np.zeros(2)
    for k in range(log.t.size - 1):
        assert abs(y[0] - log.psi[k]) < 1e-9 and abs(y[1] - log.r[k]) < 1e-9, k
        y = solve_ivp(lambda t, x, u=log.u[k]: [x[1], -0.5 * x[1] * abs(x[1]) - x[1] + u / 2],
                      (log.t[k], log.t[k + 1]), y, method="DOP853", rtol=1e-12,
                      atol=1e-12).y[:, -1]
    assert np.ptp(log.u) == 2.0  # it zig-zagged


def test_excitations_are_controllers_of_tot_control_simulate():
    """An excitation is a sampled feedback law with the controller protocol: tot_control's
    simulate on a uniform grid gives the log's inputs and states."""
    from tot_control import simulate

    for exc in (ZigZag(PAPER.u_max, D(20)), Turn(D(30), PAPER.u_max, settle=None),
                PRBS(PAPER.u_max, 1.0, seed=3),
                Schedule([0.0, 2.0, 5.0], [PAPER.u_max, -PAPER.u_max, 0.5 * PAPER.u_max])):
        log = synthesize_log(PAPER, exc, 12.0, rate=10)
        res = simulate(PAPER, exc, 0.0, 12.0, dt=0.1, controller_dt=0.1, method="cvodes")
        assert np.array_equal(res.u[:-1], log.u[:-1]), exc
        assert np.max(np.abs(res.psi - log.psi)) < 1e-7 and np.max(np.abs(res.r - log.r)) < 1e-7


@pytest.mark.parametrize("case", ["paper-zigzag-uneven-wrapped", "fossen-prbs",
                                  "prestero-schedule-two-logs"])
def test_noise_free_fit_recovers_coefficients(case):
    if case.startswith("paper"):
        m = PAPER
        base = synthesize_log(m, ZigZag(m.u_max, D(20)), 20.0, rate=10, jitter=0.5,
                              seed=2, psi0=3.0)
        psi, r = dop853(m, base.t, base.u, psi0=3.0)
        wrapped = psi - 2 * np.pi * np.round(psi / (2 * np.pi))
        assert np.max(np.abs(wrapped - psi)) > 1.0  # the heading does wrap
        res = fit_yaw_model(base.t, wrapped, r, base.u, u_max=m.u_max, u_min=m.u_min)
    elif case.startswith("fossen"):
        m = FOSSEN
        base = synthesize_log(m, PRBS(m.u_max, 1.5, seed=5), 20.0, rate=10)
        psi, r = dop853(m, base.t, base.u)
        res = fit_yaw_model(base.t, psi, r, base.u, u_max=m.u_max, u_min=m.u_min)
    else:
        m = PRESTERO
        sched = Schedule([0.0, 1.5, 3.0, 6.0, 7.0], [m.u_max, -m.u_max, 0.3 * m.u_max,
                                                     -0.6 * m.u_max, m.u_max])
        logs = [synthesize_log(m, sched, 10.0, rate=20, psi0=p0, r0=r0)
                for p0, r0 in ((0.0, 0.0), (1.0, -0.2))]
        ts, ps, rs, us = [], [], [], []
        for lg, (p0, r0) in zip(logs, ((0.0, 0.0), (1.0, -0.2)), strict=True):
            psi, r = dop853(m, lg.t, lg.u, p0, r0)
            ts.append(lg.t)
            ps.append(psi)
            rs.append(r)
            us.append(lg.u)
        res = fit_yaw_model(ts, ps, rs, us, u_max=m.u_max, u_min=m.u_min)
        assert len(res.trajectories) == 2
        tr = res.trajectories[1]
        assert abs(tr.psi[0] - 1.0) < 1e-7 and abs(tr.r[0] + 0.2) < 1e-7
    assert res.success, res.message
    assert res.input_sign == 1
    assert np.all(rel_err(res, m) < 1e-6), (rel_err(res, m), res.message)
    assert res.model.u_max == m.u_max and res.model.u_min == m.u_min
    # the fitted model plans like the truth
    assert plan(res.model, 0.0, 1.0).duration == pytest.approx(plan(m, 0.0, 1.0).duration,
                                                               rel=1e-6)


def _noisy_fits(m: YawModel, t_end: float, seeds: range):
    out = []
    for seed in seeds:
        log = synthesize_log(m, ZigZag(m.u_max, D(20)), t_end, rate=10, jitter=0.3,
                             noise_psi=D(0.5), noise_r=D(0.25), seed=seed)
        res = fit_logs([log], u_max=m.u_max, u_min=m.u_min)
        assert res.success, res.message
        out.append(res)
    return out


@pytest.mark.parametrize("m", [PAPER, PRESTERO], ids=["paper", "prestero"])
def test_noisy_estimates_within_three_standard_errors(m):
    fits = _noisy_fits(m, 30.0, range(6))
    truth = np.array([m.a, m.b, m.alpha])
    z = np.array([(f.coefficients.as_array() - truth) / f.stderr.as_array() for f in fits])
    assert np.all(np.abs(z) < 3.0), z
    # the standard errors are neither inflated nor optimistic: rms z near 1
    rms = np.sqrt(np.mean(z**2))
    assert 0.4 < rms < 1.8, z


def test_standard_errors_shrink_like_one_over_sqrt_n():
    short = _noisy_fits(PAPER, 15.0, range(3))
    long = _noisy_fits(PAPER, 60.0, range(3))   # 4x the samples: half the standard error
    ratio = (np.mean([f.stderr.as_array() for f in short], axis=0)
             / np.mean([f.stderr.as_array() for f in long], axis=0))
    assert np.all((ratio > 1.6) & (ratio < 2.5)), ratio
    # and the long logs' estimates stay within 3 of their smaller standard errors
    truth = np.array([PAPER.a, PAPER.b, PAPER.alpha])
    for f in long:
        assert np.all(np.abs(f.coefficients.as_array() - truth) < 3.0 * f.stderr.as_array())


def test_coupled_remus_plans_within_8_percent_of_the_coupled_optimum():
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero")
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 60.0, rate=20, noise_psi=D(0.1),
                         noise_r=D(0.05), seed=1)
    res = fit_logs([log], u_max=v.delta_max, u_min=-v.delta_max)
    # N_uud < 0: a positive rudder turns to negative headings, so the model's input is -delta
    assert res.input_sign == -1
    # straight running is unstable: the fit wants anti-damping, the bound b <= 0 binds, and the
    # result says so instead of claiming success
    assert not res.success
    assert "b <= 0" in res.active_bounds and res.unconstrained is not None
    assert res.unconstrained.b > 0.0
    assert "binds" in res.message
    guess = None
    for deg in (45, 90, 180):
        opt = solve_min_time_turn(v, D(deg), guess=guess)
        assert opt.success, opt.message
        guess = opt
        T = plan(res.model, 0.0, D(deg)).duration
        assert abs(T / opt.duration - 1.0) < 0.08, (deg, T, opt.duration)


def test_equation_error_is_only_a_starting_point():
    log = synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 20.0, rate=10, noise_psi=D(0.5),
                         noise_r=D(0.25), seed=0)
    ee = fit_logs([log], u_max=PAPER.u_max, u_min=PAPER.u_min, method="equation-error")
    assert not ee.success and ee.method == "equation-error"
    assert "starting point" in ee.message
    oe = fit_logs([log], u_max=PAPER.u_max, u_min=PAPER.u_min)
    truth = np.array([PAPER.a, PAPER.b, PAPER.alpha])
    # output error is closer to the truth than equation error on noisy rates
    assert np.linalg.norm((oe.coefficients.as_array() - truth) / truth) < np.linalg.norm(
        (ee.coefficients.as_array() - truth) / truth)


def test_constant_input_is_an_error():
    t = np.linspace(0.0, 10.0, 101)
    with pytest.raises(InvalidParameterError, match="u = 30.0"):
        fit_yaw_model(t, 0.1 * t, np.full_like(t, 0.1), np.full_like(t, 30.0), u_max=30.0,
                      u_min=-30.0)


@pytest.mark.parametrize("noise", [0.0, 0.2])
def test_log_shorter_than_the_time_constant_is_not_a_success(noise):
    m = FOSSEN  # time constant ~1 s at small rates
    log = synthesize_log(m, Schedule([0.0, 0.2], [m.u_max, -m.u_max]), 0.4, rate=50,
                         noise_psi=D(noise), noise_r=D(noise / 2), seed=1)
    res = fit_logs([log], u_max=m.u_max, u_min=m.u_min)
    assert not res.success
    assert ("shorter than the fitted time constant" in res.message
            or "poorly determined" in res.message), res.message


def test_input_without_effect_is_not_a_success():
    # the heading and rate ignore the input: a free decay (a user's own plant)
    def f(t, x, u):
        return [x[1], -x[1]]

    log = synthesize_log(CallablePlant(f), PRBS(1.0, 0.5, seed=2), 10.0, rate=20,
                         noise_psi=D(0.1), noise_r=D(0.05), seed=3, r0=0.3)
    assert log.r[0] == pytest.approx(0.3, abs=0.01)  # r0 (noise sd 9e-4 rad/s)
    res = fit_logs([log], u_max=1.0, u_min=-1.0)
    assert not res.success, res.message


def test_anti_damping_plant_reports_the_binding_bound():
    a, b, alpha = -0.5, 0.3, 2.0   # b > 0: no YawModel can hold it

    def f(t, x, u):  # the user's own plant
        r = x[1]
        return [r, a * r * abs(r) + b * r + u / alpha]

    log = synthesize_log(f, ZigZag(1.0, D(20)), 20.0, rate=20)
    res = fit_logs([log], u_max=1.0, u_min=-1.0)
    assert not res.success
    assert res.active_bounds == ("b <= 0",)
    assert res.model.b == 0.0
    assert res.unconstrained is not None and res.unconstrained.b == pytest.approx(b, abs=1e-3)
    assert "b <= 0 binds" in res.message


def test_negative_gain_flips_the_input_sign():
    m = YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, 30.0, -20.0)
    log = synthesize_log(m, ZigZag(20.0, D(20)), 15.0, rate=10)
    res = fit_yaw_model(log.t, log.psi, log.r, -log.u, u_max=20.0, u_min=-30.0)
    assert res.success, res.message
    assert res.input_sign == -1 and "input sign flipped" in res.message
    # the model's input is -u: its bounds are (-u_min, -u_max) of the logged input
    assert (res.model.u_max, res.model.u_min) == (30.0, -20.0)
    assert np.all(rel_err(res, m) < 1e-6)
    forced = fit_yaw_model(log.t, log.psi, log.r, -log.u, u_max=20.0, u_min=-30.0,
                           input_sign=1)
    assert not forced.success  # the wrong sign cannot fit


def test_fitted_trajectory_interface_and_exactness():
    m = PAPER
    log = synthesize_log(m, Turn(D(90), m.u_max, settle=2.0), 30.0, rate=10,
                         noise_psi=D(0.2), noise_r=D(0.1), seed=7)
    res = fit_logs([log], u_max=m.u_max, u_min=m.u_min)
    assert res.success, res.message
    tr = res.trajectory
    assert tr.duration == pytest.approx(log.t[-1])
    assert len(tr.switch_times) == 2 and all(0 < s < tr.duration for s in tr.switch_times)
    assert [p.kind for p in tr.phases] == ["hold"] * 3
    assert tr.phases[0].t_start == 0.0 and tr.phases[-1].t_end == pytest.approx(tr.duration)
    # at(t) between the samples, against DOP853 of the fitted model from its initial state
    tq = np.array([0.05, 1.234, 0.777 * tr.duration, tr.duration])
    st = tr.at(tq)
    fitted = res.model
    for tk, p, r in zip(tq, st.psi, st.r, strict=True):
        segs = [Seg(log.t[k], min(log.t[k + 1], tk), log.u[k])
                for k in range(log.t.size - 1) if log.t[k] < tk]
        y, _ = integrate_phases(fitted, tr.psi[0], tr.r[0], segs)
        assert abs(p - y[0]) < 1e-9 and abs(r - y[1]) < 1e-9
    assert st.rdot.shape == tq.shape
    # outside the log the boundary state is held with the boundary input (docs/api.md)
    out = tr.at(np.array([-1.0, tr.duration + 1.0]))
    assert list(out.psi) == [tr.psi[0], tr.psi[-1]] and list(out.r) == [tr.r[0], tr.r[-1]]
    assert list(out.u) == [log.u[0], log.u[-1]] and list(out.rdot) == [0.0, 0.0]
    with pytest.raises(InvalidParameterError):
        tr.at(math.nan)
    # residuals are measured minus fitted
    assert np.allclose(res.residuals[0].psi, log.psi - tr.psi)
    assert 0.6 * D(0.2) < res.rms_psi < 1.1 * D(0.2)  # the noise, less the fitted part


@pytest.mark.parametrize("kwargs, name", [
    ({"u_max": 0.0, "u_min": -1.0}, "u_max"),
    ({"u_max": 1.0, "u_min": 1.0}, "u_min"),
    ({"u_max": 1.0, "u_min": -1.0, "r_weight": -1.0}, "r_weight"),
    ({"u_max": 1.0, "u_min": -1.0, "method": "magic"}, "method"),
    ({"u_max": 1.0, "u_min": -1.0, "input_sign": 0}, "input_sign"),
])
def test_bad_arguments(kwargs, name):
    t = np.linspace(0.0, 5.0, 51)
    u = np.where(t < 2.0, 1.0, -1.0)
    with pytest.raises(InvalidParameterError) as exc:
        fit_yaw_model(t, 0.01 * t, np.full_like(t, 0.01), u, **kwargs)
    assert exc.value.name == name


def test_bad_arrays_name_the_sample():
    t = np.linspace(0.0, 5.0, 51)
    u = np.where(t < 2.0, 1.0, -1.0)
    r = np.full_like(t, 0.01)
    r[17] = np.nan
    with pytest.raises(InvalidParameterError, match="sample"):
        fit_yaw_model(t, 0.01 * t, r, u, u_max=1.0, u_min=-1.0)
    t2 = t.copy()
    t2[30] = t2[29]
    with pytest.raises(InvalidParameterError, match="strictly increasing"):
        fit_yaw_model(t2, 0.01 * t, np.full_like(t, 0.01), u, u_max=1.0, u_min=-1.0)
    with pytest.raises(InvalidParameterError, match="samples"):
        fit_yaw_model(t[:5], t[:5], t[:5], u[:5], u_max=1.0, u_min=-1.0)
