"""Tests of tot_identify.fit_yaw_model: the yaw model and its actuator from logs.

References: the logs of the noise-free tests are integrated by scipy's DOP853 (rtol 1e-12,
restarted at r = 0: ``tot_closedform.verify.integrate_phases``, or scipy directly with the
actuator's state), independently of the CVODES generator and of the NLP's discretisation; the
noisy tests check the estimates against the known truth by the chi-square law of the
Mahalanobis distances (fixed seeds: deterministic); the coupled test compares the fitted
model's planned times with the coupled optimum T* of ``tot_numeric``.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import chi2

from tot_closedform import Actuator, YawModel, load_vehicle, plan
from tot_closedform.errors import InvalidParameterError
from tot_closedform.verify import integrate_phases
from tot_control import CallablePlant, Plant
from tot_identify import (
    PARAMETERS,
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


def dop853_lagged(model: YawModel, T: float, sign: int, t: np.ndarray, c: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The yaw model behind a first-order lag ``y' = (sign c - y)/T`` from rest (``r = 0``,
    the actuator at the input that holds it, 0), by DOP853 of the equations written here."""
    a, b, alpha = model.a, model.b, model.alpha
    y = np.array([0.0, 0.0, 0.0])
    out = [y]
    for k in range(t.size - 1):
        def f(_t, z, q=sign * c[k]):
            return [z[1], a * z[1] * abs(z[1]) + b * z[1] + z[2] / alpha, (q - z[2]) / T]
        y = solve_ivp(f, (t[k], t[k + 1]), y, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        out.append(y)
    X = np.array(out)
    return X[:, 0], X[:, 1]


def dop853_delayed(model: YawModel, T: float, d: float, t: np.ndarray, c: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The yaw model behind a dead time ``d`` and a lag ``T`` (``T = 0``: none) from rest, the
    command before the log 0: heading, rate and applied input at the samples, by DOP853 over
    the union of the sample times and the delayed switch instants ``t_k + d``."""
    a, b, alpha = model.a, model.b, model.alpha
    grid = np.union1d(t, t[1:] + d)
    grid = grid[grid <= t[-1] + 1e-12]
    x = np.zeros(3)
    out = {0.0: x}
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        j = np.searchsorted(t + d, lo + 1e-12, side="right") - 1
        q = c[j] if j >= 0 else 0.0

        def f(_t, z, q=q):
            y = z[2] if T > 0.0 else q
            return [z[1], a * z[1] * abs(z[1]) + b * z[1] + y / alpha,
                    (q - z[2]) / T if T > 0.0 else 0.0]
        x = solve_ivp(f, (lo, hi), x, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        out[hi] = x
    X = np.array([out[min(out, key=lambda g: abs(g - tk))] for tk in t])
    return X[:, 0], X[:, 1], X[:, 2]


def coef(res) -> np.ndarray:
    return np.array([res.coefficients[k] for k in PARAMETERS])


def rel_err(res, model: YawModel) -> np.ndarray:
    truth = np.array([model.a, model.b, model.alpha])
    return np.abs(coef(res) - truth) / np.abs(truth)


# ---------------------------------------------------------------------------------- logs
def test_generator_is_exact_against_dop853():
    log = synthesize_log(PRESTERO, ZigZag(PRESTERO.u_max, D(20)), 10.0, rate=20, jitter=0.6,
                         seed=4)
    psi, r = dop853(PRESTERO, log.t, log.u)
    assert np.max(np.abs(log.psi - psi)) < 1e-9
    assert np.max(np.abs(log.r - r)) < 1e-9
    assert np.max(np.abs(np.diff(log.u[:-1]))) > 0


@pytest.mark.parametrize("actuator", [None, Actuator(time_constant=0.15, sign=-1)],
                         ids=["rudder", "fin-lag-flipped"])
def test_vehicle_log_is_exact_against_tot_vehicle_simulate(actuator):
    """The coupled vehicle through tot_control's plant (VehiclePlant, the vehicle's own
    command) against tot_vehicle's CVODES integration of the logged command schedule, on
    uneven samples; the actual angle is logged only when asked."""
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero").replace(actuator=actuator)
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 30.0, rate=20, jitter=0.5, seed=6,
                         actual_rudder=actuator is not None)
    assert log.input_kind == "rudder"
    sim = v.simulate([(float(t), float(u)) for t, u in zip(log.t, log.u, strict=True)],
                     float(log.t[-1]), schedule="times")
    st = sim.at(log.t)
    assert np.max(np.abs(st.psi - log.psi)) < 1e-9 and np.max(np.abs(st.r - log.r)) < 1e-9
    assert np.max(np.abs(st.v - log.v)) < 1e-9
    assert np.max(np.abs(st.surge - log.surge)) < 1e-9
    if actuator:  # the fin lags the command and turns it around
        assert np.max(np.abs(st.delta - log.delta_actual)) < 1e-9
        assert np.max(np.abs(log.delta_actual + log.u)) > D(5)
    else:
        assert log.delta_actual is None
    assert log.u[0] == v.delta_max and set(np.unique(log.u)) == {-v.delta_max, v.delta_max}


def test_untraceable_user_plant_is_exact_against_dop853():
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
    assert np.ptp(log.u) == 2.0


def test_excitations_are_controllers_of_tot_control_simulate():
    from tot_control import simulate

    for exc in (ZigZag(PAPER.u_max, D(20)), Turn(D(30), PAPER.u_max, settle=None),
                PRBS(PAPER.u_max, 1.0, seed=3),
                Schedule([0.0, 2.0, 5.0], [PAPER.u_max, -PAPER.u_max, 0.5 * PAPER.u_max])):
        log = synthesize_log(PAPER, exc, 12.0, rate=10)
        res = simulate(PAPER, exc, 0.0, 12.0, dt=0.1, controller_dt=0.1, method="cvodes")
        assert np.array_equal(res.u[:-1], log.u[:-1]), exc
        assert np.max(np.abs(res.psi - log.psi)) < 1e-7 and np.max(np.abs(res.r - log.r)) < 1e-7


# ---------------------------------------------------------------------------------- the fit
@pytest.mark.parametrize("case", ["paper-zigzag-uneven-wrapped", "fossen-prbs",
                                  "prestero-schedule-two-logs"])
def test_noise_free_fit_recovers_coefficients_and_no_lag(case):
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
    assert res.input_sign == 1 and res.parameters == (*PARAMETERS, "time_constant")
    assert np.all(rel_err(res, m) < 1e-6), (rel_err(res, m), res.message)
    # an ideal actuator: the lag comes out 0, the answer "no lag" (not a binding bound)
    assert res.coefficients["time_constant"] < 1e-6 and res.model.actuator.time_constant == 0
    assert "no lag" in res.message and not res.active_bounds
    assert res.model.u_max == m.u_max and res.model.u_min == m.u_min
    assert plan(res.model, 0.0, 1.0).duration == pytest.approx(plan(m, 0.0, 1.0).duration,
                                                               rel=1e-6)


@pytest.mark.parametrize("T, sign", [(0.25, 1), (0.08, -1)])
def test_noise_free_lag_and_sign_are_recovered_from_a_command_only_log(T, sign):
    """A torque behind a first-order lag, the command logged with the opposite sign: the fit
    finds the sign, the lag and the coefficients (DOP853 of the lagged equations)."""
    m = PAPER
    t = np.arange(0.0, 20.0 + 1e-9, 0.05)
    c = np.where((t // 2.5) % 2 == 0, 1.0, -1.0) * m.u_max * sign
    psi, r = dop853_lagged(m, T, sign, t, c)
    res = fit_yaw_model(t, psi, r, c)
    assert res.success, res.message
    assert res.input_sign == sign and res.model.actuator.sign == sign
    assert res.coefficients["time_constant"] == pytest.approx(T, rel=1e-5)
    assert np.all(rel_err(res, m) < 1e-5), res.message
    assert res.model.actuator.time_constant == pytest.approx(T, rel=1e-5)
    # limits from the log: the model's input spans the logged command's range, signed
    assert res.model.command_bounds == (-m.u_max, m.u_max)


def _noisy_fits(m: YawModel, t_end: float, seeds: range, actuator: str = "ideal"):
    out = []
    for seed in seeds:
        log = synthesize_log(m, ZigZag(m.u_max, D(20)), t_end, rate=10, jitter=0.3,
                             noise_psi=D(0.5), noise_r=D(0.25), seed=seed)
        res = fit_logs([log], u_max=m.u_max, u_min=m.u_min, actuator=actuator)
        assert res.success, res.message
        out.append(res)
    return out


def test_noisy_estimates_follow_their_covariance_chi_square():
    """The Mahalanobis distances of the estimates from the truth, summed over independent
    fits, follow chi^2 with (fits x parameters) degrees of freedom: inside its central 99 %
    (a covariance off by a factor 2 in the standard errors lands outside)."""
    m = PAPER
    fits = _noisy_fits(m, 30.0, range(8))
    truth = np.array([m.a, m.b, m.alpha])
    d2 = [float((coef(f) - truth) @ np.linalg.solve(f.covariance, coef(f) - truth))
          for f in fits]
    dof = 3 * len(fits)
    lo, hi = chi2.ppf([0.005, 0.995], dof)
    assert lo < sum(d2) < hi, (sum(d2), lo, hi)
    # the same statistic with the standard errors halved or doubled is rejected
    assert not lo < 4.0 * sum(d2) < hi and not lo < 0.25 * sum(d2) < hi


def test_standard_errors_shrink_like_one_over_sqrt_n():
    short = _noisy_fits(PAPER, 15.0, range(3))
    long = _noisy_fits(PAPER, 60.0, range(3))   # 4x the samples: half the standard error
    se = [np.array([f.stderr[k] for k in PARAMETERS]) for f in (*short, *long)]
    ratio = np.mean(se[:3], axis=0) / np.mean(se[3:], axis=0)
    assert np.all((ratio > 1.6) & (ratio < 2.5)), ratio


def test_the_lag_of_a_noisy_log_is_within_its_standard_error_of_the_truth():
    m = PAPER
    plant = Plant(nominal=m, actuator=Actuator(time_constant=0.2))
    z = []
    for seed in range(3):
        log = synthesize_log(plant, ZigZag(m.u_max, D(20)), 30.0, rate=20,
                             noise_psi=D(0.2), noise_r=D(0.1), seed=seed)
        res = fit_logs([log])
        assert res.success, res.message
        z.append((res.coefficients["time_constant"] - 0.2) / res.stderr["time_constant"])
        assert (res.coefficients["time_constant"] == pytest.approx(0.2, rel=0.2))
    assert np.all(np.abs(z) < 3.0), z


def _delayed_log(d: float, T: float, t_end: float = 20.0, h: float = 0.05):
    m = PAPER
    t = np.arange(0.0, t_end + 1e-9, h)
    c = np.where((t // 2.5) % 2 == 0, 1.0, -1.0) * m.u_max
    c[t < 1.0] = 0.0          # the log starts at rest
    return m, t, c, dop853_delayed(m, T, d, t, c)


@pytest.mark.parametrize("d, T", [(0.13, 0.0), (0.23, 0.1), (0.1, 0.1)])
def test_noise_free_dead_time_is_recovered_on_request(d, T):
    """A dead time of 2.6 and 4.6 samples (and of exactly 2: the kink between two windows)
    with and without a lag, fitted with ``delay="fit"`` (DOP853 of the delayed equations)."""
    m, t, c, (psi, r, _) = _delayed_log(d, T)
    res = fit_yaw_model(t, psi, r, c, delay="fit", actuator="lag" if T else "ideal")
    assert res.success, res.message
    assert res.coefficients["delay"] == pytest.approx(d, rel=1e-5), res.message
    assert res.model.actuator.delay == pytest.approx(d, rel=1e-5)
    if T:
        assert res.coefficients["time_constant"] == pytest.approx(T, rel=1e-4), res.message
    assert np.all(rel_err(res, m) < 1e-4), res.message
    if d == 0.1:
        assert "whole number of samples" in res.message


def test_a_known_dead_time_is_applied_and_none_is_the_answer_zero():
    """``delay=0.13`` given: the coefficients exactly; a log without a dead time fitted with
    ``delay="fit"``: "no dead time", a success; the delay ignored costs the fit its success
    or its accuracy (the coefficients absorb it)."""
    m, t, c, (psi, r, _) = _delayed_log(0.13, 0.0)
    res = fit_yaw_model(t, psi, r, c, delay=0.13, actuator="ideal")
    assert res.success and "delay" not in res.coefficients, res.message
    assert res.model.actuator.delay == 0.13
    assert np.all(rel_err(res, m) < 1e-6), res.message
    ignored = fit_yaw_model(t, psi, r, c, actuator="ideal")
    assert not ignored.success or np.max(rel_err(ignored, m)) > 1e-3
    m, t, c, (psi, r, _) = _delayed_log(0.0, 0.0)
    res = fit_yaw_model(t, psi, r, c, delay="fit", actuator="ideal")
    assert res.success and res.coefficients["delay"] == 0.0, res.message
    assert "no dead time" in res.message


def test_the_dead_time_from_an_actual_rudder_column():
    """With the applied angle logged (``delta_actual``), the dead time and the lag come from
    the command and the angle."""
    m, t, c, (psi, r, y) = _delayed_log(0.23, 0.1)
    res = fit_yaw_model(t, psi, r, c, delta_actual=y, delay="fit")
    act = res.model.actuator
    assert res.success, res.message
    assert act.delay == pytest.approx(0.23, rel=1e-5), res.message
    assert act.time_constant == pytest.approx(0.1, rel=1e-4), res.message


def test_a_known_actuator_is_applied_exactly():
    """``actuator=Actuator(...)`` known (a lag and a dead time): its response to the command is
    the applied angle of DOP853's delayed, lagged equations, and the yaw model fitted through
    it is accurate on the noise-free log (the angle taken as the line between its samples, as a
    logged one: 0.3 % at 20 Hz behind a 0.1 s lag, the logged angle's fit 0.7 %); the first
    ~0.7 s (where the response still depends on the unknown initial angle) left out and
    said; a wrong lag given costs the success or the accuracy; a
    known actuator with a logged angle or a dead time of its own is refused."""
    from tot_identify.actuator_fit import response

    m, t, c, (psi, r, y) = _delayed_log(0.23, 0.1)
    act = Actuator(time_constant=0.1, delay=0.23)
    assert np.max(np.abs(response(t, c, act, 0.0) - y)) < 1e-9 * m.u_max
    res = fit_yaw_model(t, psi, r, c, actuator=act)
    assert res.success, res.message
    assert np.all(rel_err(res, m) < 5e-3), res.message   # measured 0.28 %
    got = res.model.actuator
    assert (got.time_constant, got.delay, got.rate_limit, got.sign) == (0.1, 0.23, None, 1)
    assert "actuator given" in res.message and "left out" in res.message
    wrong = fit_yaw_model(t, psi, r, c, actuator=Actuator(time_constant=0.3, delay=0.23))
    assert not wrong.success or np.max(rel_err(wrong, m)) > 0.05
    with pytest.raises(InvalidParameterError, match="delta_actual"):
        fit_yaw_model(t, psi, r, c, actuator=act, delta_actual=y)
    with pytest.raises(InvalidParameterError, match="delay"):
        fit_yaw_model(t, psi, r, c, actuator=act, delay=0.1)
    with pytest.raises(InvalidParameterError, match="first half"):
        fit_yaw_model(t, psi, r, c, actuator=Actuator(time_constant=5.0))
    with pytest.raises(InvalidParameterError, match="an Actuator"):
        fit_yaw_model(t, psi, r, c, actuator="rate")


def test_a_known_rate_limited_actuator_reproduces_the_plants_rudder():
    """The response of a reversed, lagged, rate-limited fin to a zig-zag command is the
    actual rudder angle of the coupled plant's own CVODES integration (synthesize_log's
    delta_actual), from the rudder at rest at the start."""
    from tot_identify.actuator_fit import response
    from tot_vehicle import Vehicle

    fin = Actuator(sign=-1, time_constant=0.3, rate_limit=D(10.0))
    v = Vehicle.preset("npsauv_healey").replace(actuator=fin)
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 30.0, rate=20, actual_rudder=True)
    assert np.max(np.abs(response(log.t, log.u, fin, 0.0) - log.delta_actual)) < 1e-8
    assert np.max(np.abs(response(log.t, log.u, fin.replace(rate_limit=D(12.0)), 0.0)
                         - log.delta_actual)) > D(0.5)


def test_the_actual_rudder_column_gives_the_rate_limit_and_the_lag():
    """A vehicle behind a lagged, rate-limited, reversed fin, logged with its actual angle:
    the actuator is fitted from the command and the angle, the yaw model from the angle."""
    from tot_vehicle import Vehicle

    R = D(20.0)
    v = Vehicle.preset("npsauv_healey").replace(
        actuator=Actuator(sign=-1, time_constant=0.1, rate_limit=R))
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 40.0, rate=20, actual_rudder=True)
    res = fit_logs([log])
    act = res.model.actuator
    assert act.rate_limit == pytest.approx(R, rel=1e-4), res.message
    assert act.time_constant == pytest.approx(0.1, rel=1e-4), res.message
    # the model's input turns the vehicle positive: the actual angle times the sign of its
    # yaw moment, times the fin's own -1 from the command: input_sign is the product
    gain = math.copysign(1.0, v.N_uud)
    assert res.input_sign == act.sign == -gain


@pytest.mark.parametrize("lag,rate_deg", [(0.3, 10.0), (0.0, None)], ids=["slewing", "ideal"])
def test_the_actual_rudder_of_a_slewing_or_an_ideal_fin(lag, rate_deg):
    """A fin that slews at its rate limit for seconds (0.3 s, 10 deg/s behind a 20/20
    zig-zag: a long lag alone fits it to 0.03 rad) gives its exact lag and rate limit; an
    instantaneous fin gives "no lag" and no rate limit, a success (the lag's effect vanishes
    like exp(-h/T): T -> 0 is a dead zone, not a bound)."""
    from tot_vehicle import Vehicle

    R = None if rate_deg is None else D(rate_deg)
    v = Vehicle.preset("remus100_prestero").replace(
        actuator=Actuator(sign=1, time_constant=lag, rate_limit=R))
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 60.0, rate=20, actual_rudder=True)
    res = fit_logs([log])
    act = res.model.actuator
    assert res.success, res.message
    assert act.time_constant == pytest.approx(lag, abs=1e-6), res.message
    if R is None:
        assert act.rate_limit is None, res.message
        assert "no lag" in res.message
    else:
        assert act.rate_limit == pytest.approx(R, rel=1e-6), res.message


def test_coupled_remus_yaw_fit_is_a_success_with_anti_damping():
    """REMUS is unstable in straight running: the yaw fit gives b > 0, which the model class
    now holds; its plans are within 3 % of the coupled optimum T* (ending straight) at 90 and
    180 deg, 5 % at 45 deg."""
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero")
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 60.0, rate=20, noise_psi=D(0.05),
                         noise_r=D(0.1), seed=1)
    res = fit_logs([log])
    assert res.success, res.message
    assert res.input_sign == -1 and res.coefficients["b"] > 0.0
    guess = None
    for deg, tol in ((45, 0.05), (90, 0.03), (180, 0.03)):
        opt = solve_min_time_turn(v, D(deg), guess=guess)
        assert opt.success, opt.message
        guess = opt
        T = plan(res.model, 0.0, D(deg)).duration
        # a yaw model has no sway: the short turn, which ends cancelling it, plans shortest
        assert abs(T / opt.duration - 1.0) < tol, (deg, T, opt.duration)


def test_anti_damping_plant_is_fitted_exactly():
    a, b, alpha = -0.5, 0.3, 2.0   # b > 0 with a brake that stops every rate: in the class

    def f(t, x, u):  # the user's own plant
        r = x[1]
        return [r, a * r * abs(r) + b * r + u / alpha]

    log = synthesize_log(f, ZigZag(1.0, D(20)), 20.0, rate=20)
    res = fit_logs([log], u_max=1.0, u_min=-1.0, actuator="ideal")
    assert res.success, res.message
    assert res.model.b == pytest.approx(b, rel=1e-6) and res.model.a == pytest.approx(a, rel=1e-6)


def test_equation_error_is_only_a_starting_point():
    log = synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 20.0, rate=10, noise_psi=D(0.5),
                         noise_r=D(0.25), seed=0)
    ee = fit_logs([log], u_max=PAPER.u_max, u_min=PAPER.u_min, method="equation-error")
    assert not ee.success and ee.method == "equation-error"
    assert "starting point" in ee.message
    oe = fit_logs([log], u_max=PAPER.u_max, u_min=PAPER.u_min, actuator="ideal")
    truth = np.array([PAPER.a, PAPER.b, PAPER.alpha])
    assert np.linalg.norm((coef(oe) - truth) / truth) < np.linalg.norm(
        (coef(ee) - truth) / truth)


def test_negative_gain_flips_the_input_sign():
    m = YawModel.from_coefficients(PAPER.a, PAPER.b, PAPER.alpha, 30.0, -20.0)
    log = synthesize_log(m, ZigZag(20.0, D(20)), 15.0, rate=10)
    res = fit_yaw_model(log.t, log.psi, log.r, -log.u, u_max=20.0, u_min=-30.0,
                        actuator="ideal")
    assert res.success, res.message
    assert res.input_sign == -1 and "input sign flipped" in res.message
    # the model's input is -u: its bounds are (-u_min, -u_max) of the logged command, and its
    # actuator carries the sign and the command limits
    assert (res.model.u_max, res.model.u_min) == (30.0, -20.0)
    assert res.model.actuator.sign == -1 and res.model.command_bounds == (-30.0, 20.0)
    assert np.all(rel_err(res, m) < 1e-6)
    forced = fit_yaw_model(log.t, log.psi, log.r, -log.u, u_max=20.0, u_min=-30.0,
                           input_sign=1, actuator="ideal")
    assert not forced.success  # the wrong sign cannot fit


def test_fitted_model_file_round_trip_is_exact(tmp_path):
    plant = Plant(nominal=PAPER, actuator=Actuator(time_constant=0.2))
    log = synthesize_log(plant, ZigZag(PAPER.u_max, D(20)), 20.0, rate=20, noise_psi=D(0.1),
                         noise_r=D(0.05), seed=3)
    res = fit_logs([log], speed=1.5)
    p = tmp_path / "fit.toml"
    res.model.to_toml(p)
    back = YawModel.from_toml(p)
    assert back == res.model and back.actuator == res.model.actuator and back.speed == 1.5


# ---------------------------------------------------------------------------------- honesty
def test_limits_that_contradict_the_log_are_an_error():
    log = synthesize_log(PRESTERO, ZigZag(PRESTERO.u_max, D(20)), 10.0, rate=10)
    with pytest.raises(InvalidParameterError, match="largest logged command") as info:
        fit_logs([log], u_max=0.5 * PRESTERO.u_max)
    assert info.value.name == "u_max"
    with pytest.raises(InvalidParameterError, match="smallest logged command"):
        fit_logs([log], u_min=-0.5 * PRESTERO.u_max)


def test_a_rudder_in_degrees_under_a_radian_header_is_a_warning():
    from tot_vehicle import Vehicle

    v = Vehicle.preset("npsauv_healey")
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 20.0, rate=10)
    deg = np.degrees(log.u)
    with pytest.warns(UserWarning, match="looks like degrees"):
        res = fit_yaw_model(log.t, log.psi, log.r, deg, input_kind="rudder", actuator="ideal",
                            max_wall_time=30)
    assert "looks like degrees" in res.message


def test_a_poorly_determined_parameter_is_never_a_plain_success():
    """Small rudder steps keep the rate low: the quadratic damping is not determined; the fit
    says so and names it."""
    m = PRESTERO
    log = synthesize_log(m, ZigZag(0.05 * m.u_max, D(2)), 30.0, rate=10, noise_psi=D(0.3),
                         noise_r=D(0.3), seed=2)
    res = fit_logs([log], u_max=m.u_max, u_min=m.u_min, actuator="ideal")
    assert not res.success
    vague = [n for n in ("a", "b") if res.relative_stderr(n) > 0.3]
    assert vague, res.message
    for n in vague:   # each one named, with its numbers
        assert f"{n} is poorly determined ({n} = " in res.message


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
    res = fit_logs([log], u_max=m.u_max, u_min=m.u_min, actuator="ideal")
    assert not res.success
    assert ("shorter than the fitted time constant" in res.message
            or "poorly determined" in res.message), res.message


def test_input_without_effect_is_not_a_success():
    def f(t, x, u):
        return [x[1], -x[1]]

    log = synthesize_log(CallablePlant(f), PRBS(1.0, 0.5, seed=2), 10.0, rate=20,
                         noise_psi=D(0.1), noise_r=D(0.05), seed=3, r0=0.3)
    res = fit_logs([log], u_max=1.0, u_min=-1.0, actuator="ideal")
    assert not res.success, res.message


def test_the_time_budget_bounds_the_whole_call():
    """``max_wall_time`` ends the fit with an honest failure, its standard errors undetermined
    (the wall time itself is measured by ``tot-bench identify --budget``)."""
    log = synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 60.0, rate=50, noise_psi=D(0.2),
                         noise_r=D(0.1), seed=5)
    res = fit_logs([log], max_wall_time=1e-3)
    assert not res.success and "time budget" in res.message
    assert all(math.isnan(v) for v in res.stderr.values())


def test_fitted_trajectory_interface_and_exactness():
    m = PAPER
    log = synthesize_log(m, Turn(D(90), m.u_max, settle=2.0), 30.0, rate=10,
                         noise_psi=D(0.2), noise_r=D(0.1), seed=7)
    res = fit_logs([log], u_max=m.u_max, u_min=m.u_min, actuator="ideal")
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
    assert np.allclose(res.residuals[0].values["psi"], log.psi - tr.psi)
    assert 0.6 * D(0.2) < res.rms["psi"] < 1.1 * D(0.2)  # the noise, less the fitted part


@pytest.mark.parametrize("kwargs, name", [
    ({"u_max": 0.0, "u_min": -1.0}, "u_max"),
    ({"u_max": 1.0, "u_min": 1.0}, "u_min"),
    ({"u_max": 1.0, "u_min": -1.0, "method": "magic"}, "method"),
    ({"u_max": 1.0, "u_min": -1.0, "input_sign": 0}, "input_sign"),
    ({"actuator": "slow"}, "actuator"),
    ({"speed": -1.0}, "speed"),
    ({"delay": -0.1}, "delay"),
    ({"delay": "guess"}, "delay"),
    ({"delay": math.nan}, "delay"),
    ({"max_wall_time": 0.0}, "max_wall_time"),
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


def dop853_rate_limited(model: YawModel, T: float, R: float, t: np.ndarray, c: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The yaw model behind ``y' = clip((c - y)/T, -R, R)`` from rest, by DOP853 of the
    equations written here (the clip's kink resolved by the step control)."""
    a, b, alpha = model.a, model.b, model.alpha
    y = np.array([0.0, 0.0, 0.0])
    out = [y]
    for k in range(t.size - 1):
        def f(_t, z, q=c[k]):
            return [z[1], a * z[1] * abs(z[1]) + b * z[1] + z[2] / alpha,
                    min(max((q - z[2]) / T, -R), R)]
        y = solve_ivp(f, (t[k], t[k + 1]), y, method="DOP853", rtol=1e-11,
                      atol=1e-12).y[:, -1]
        out.append(y)
    X = np.array(out)
    return X[:, 0], X[:, 1]


@pytest.mark.parametrize("rate_s", [1.0, None])
def test_the_rate_limit_from_a_command_only_log(rate_s):
    """REMUS's yaw model behind a 0.1 s lag and a rate limit that takes ``rate_s`` seconds for
    a full swing of the torque (or none), a square-wave command, 50 Hz, 0.05 deg / 0.1 deg/s
    noise: from the command alone the fit finds the rate limit (within 3 standard errors and
    2 % of the truth) and the lag (within 20 %), or, without one, answers "no rate limit"."""
    m = PRESTERO
    t = np.arange(0.0, 40.0 + 1e-9, 0.02)
    c = np.where((t // 5.0) % 2 == 0, 1.0, -1.0) * m.u_max
    R = math.inf if rate_s is None else 2.0 * m.u_max / rate_s
    psi, r = dop853_rate_limited(m, 0.1, R, t, c)
    rng = np.random.default_rng(3)
    psi = psi + rng.normal(0.0, D(0.05), t.size)
    r = r + rng.normal(0.0, D(0.1), t.size)
    res = fit_yaw_model(t, psi, r, c)
    assert res.success, res.message
    act = res.model.actuator
    assert act.time_constant == pytest.approx(0.1, rel=0.2), res.message
    assert np.all(np.abs(coef(res) - [m.a, m.b, m.alpha])
                  <= 4.0 * np.array([res.stderr[n] for n in PARAMETERS])), res.message
    if rate_s is None:
        assert act.rate_limit is None and "no rate limit" in res.message
        assert "rate_limit" not in res.coefficients
    else:
        est, se = res.coefficients["rate_limit"], res.stderr["rate_limit"]
        assert abs(est - R) <= 3.0 * se and est == pytest.approx(R, rel=0.02), res.message
        assert act.rate_limit == est
