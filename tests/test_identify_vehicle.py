"""tot_identify.fit_vehicle: the coupled vehicle's coefficients, speed, rudder sign and fin lag
from logs.

References: the truth's coefficients; logs whose states are integrated by scipy's DOP853
(rtol 1e-12) of the reference equations written again in tests/test_vehicle_reference.py
(independent of ``tot_vehicle.dynamics``); the truth's coupled optimum ``T*`` (Ipopt,
verified); the chi-square law of the estimates' Mahalanobis distances over noise seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2
from test_vehicle_reference import dop853 as ref_dop853  # tests/ is on sys.path
from test_vehicle_reference import reference_rhs

from tot_closedform import Actuator
from tot_closedform.errors import InvalidFileError, InvalidParameterError
from tot_identify import (
    DEFAULT_COEFFICIENTS,
    LINEAR_COEFFICIENTS,
    Log,
    Turn,
    ZigZag,
    fit_vehicle,
    load_log,
    synthesize_log,
    write_log,
)
from tot_vehicle import Vehicle

D = math.radians
REMUS = Vehicle.preset("remus100_prestero")
NPS = Vehicle.preset("npsauv_healey")
# the start: every free coefficient 20-40 % off the truth
FACTORS = (1.3, 0.7, 1.25, 0.65, 1.4, 0.8)
NOISE = {"noise_psi": D(0.1), "noise_r": D(0.05), "noise_v": 0.002, "noise_surge": 0.001}


def prior_of(v: Vehicle, names=LINEAR_COEFFICIENTS, factors=FACTORS) -> Vehicle:
    return v.replace(**{n: getattr(v, n) * f for n, f in zip(names, factors, strict=True)})


def dop853(v: Vehicle, t: np.ndarray, delta: np.ndarray, x0=None) -> np.ndarray:
    """(surge, v, r, psi) at the samples ``t`` under the held rudder ``delta`` (the angle
    applied), DOP853 of the reference equations restarted at every sample."""
    x = np.array([v.U0, 0.0, 0.0, 0.0, 0.0, 0.0] if x0 is None else x0, dtype=float)
    out = [x[:4]]
    for k in range(t.size - 1):
        x = ref_dop853(reference_rhs(v, lambda _t, d=float(delta[k]): d), x, t[k],
                       t[k + 1]).y[:, -1]
        out.append(x[:4])
    return np.array(out).T


def exact_log(v: Vehicle, excitation, t_end: float, rate: float, seed: int, name: str) -> Log:
    """A log whose rudder schedule comes from ``synthesize_log`` and whose states are
    DOP853's of the reference equations (an ideal fin)."""
    base = synthesize_log(v, excitation, t_end, rate=rate, jitter=0.4, seed=seed)
    X = dop853(v, base.t, base.u)
    assert np.max(np.abs(X[2] - base.r)) < 1e-8   # the generator agrees with DOP853
    return Log(t=base.t, psi=X[3], r=X[2], u=base.u, input_kind="rudder", name=name,
               source=f"DOP853 of {v.name}", v=X[1], surge=X[0])


def rel_err(res, truth: Vehicle, names=LINEAR_COEFFICIENTS) -> np.ndarray:
    return np.array([res.coefficients[n] / getattr(truth, n) - 1.0 for n in names])


# ---------------------------------------------------------------------------------- logs
def test_velocity_columns_round_trip_and_validation(tmp_path):
    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    assert log.v is not None and log.surge is not None and log.has_velocities
    X = dop853(REMUS, log.t, log.u)
    assert np.max(np.abs(log.v - X[1])) < 1e-9 and np.max(np.abs(log.surge - X[0])) < 1e-9
    p = write_log(log, tmp_path / "zz.csv")
    header = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")][0]
    assert header.startswith("t [s],psi [rad],r [rad/s],delta [rad],v [m/s],surge [m/s]")
    back = load_log(p)
    assert np.array_equal(back.v, log.v) and np.array_equal(back.surge, log.surge)
    text = p.read_text()
    bad = tmp_path / "unit.csv"
    bad.write_text(text.replace("v [m/s]", "v [km/h]"))
    with pytest.raises(InvalidFileError, match="unit of v"):
        load_log(bad)
    with pytest.raises(InvalidParameterError, match="surge"):
        Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder", surge=log.surge[:-1])
    # the actual rudder column round-trips too
    lagged = synthesize_log(REMUS.replace(T_delta=0.2), ZigZag(REMUS.delta_max, D(20)), 5.0,
                            rate=10, actual_rudder=True)
    back = load_log(write_log(lagged, tmp_path / "lag.csv"))
    assert np.array_equal(back.delta_actual, lagged.delta_actual)


# ------------------------------------------------------------------------ noise-free fits
@pytest.fixture(scope="module")
def remus_logs():
    v = REMUS
    return [exact_log(v, ZigZag(v.delta_max, D(20)), 25.0, 10, 1, "zigzag"),
            exact_log(v, Turn(D(90), v.delta_max, direction=-1), 25.0, 10, 2, "turn")]


@pytest.mark.parametrize("case", ["remus", "nps"])
def test_noise_free_fit_recovers_the_coefficients_and_the_speed(case, remus_logs):
    """Zig-zag and turn logs, uneven sampling, DOP853 states; the start 20-40 % off, the
    speed from the logs."""
    if case == "remus":
        v, logs = REMUS, remus_logs
    else:
        v = NPS
        logs = [exact_log(v, ZigZag(v.delta_max, D(20)), 80.0, 5, 1, "zigzag"),
                exact_log(v, Turn(D(90), v.delta_max, settle=5.0), 60.0, 5, 2, "turn")]
    prior = prior_of(v).replace(U0=1.1 * v.U0)   # the prior's speed is not the logs'
    res = fit_vehicle(logs, prior, actuator="ideal")
    assert res.success, res.message
    fitted = tuple(n for n in DEFAULT_COEFFICIENTS if n not in res.held)
    assert res.parameters == (*fitted, "U0")
    assert set(LINEAR_COEFFICIENTS) <= set(fitted)
    assert np.all(np.abs(rel_err(res, v, fitted)) < 1e-6), (rel_err(res, v, fitted),
                                                            res.message)
    assert res.model.U0 == pytest.approx(v.U0, rel=1e-8)
    # the fitted vehicle: the fitted numbers, the logged limit, everything else the prior's
    for n in LINEAR_COEFFICIENTS:
        assert getattr(res.model, n) == res.coefficients[n]
    for n in ("m", "Iz", "Y_vdot", "N_rdot", "Y_rr", "N_vv", *res.held):
        assert getattr(res.model, n) == getattr(prior, n)
    assert res.model.delta_max == pytest.approx(v.delta_max, rel=1e-12)
    assert res.discretisation_error <= 1.0
    assert res.rms["psi"] < 1e-7 and res.rms["r"] < 1e-7 and res.rms["v"] < 1e-7
    # the fitted trajectory: the log's initial state; at(t) is the yaw reference, state_at the
    # vehicle's state, between the samples against DOP853 of the truth
    tr = res.trajectories[1]
    lg = logs[1]
    assert tr.t_start == lg.t[0] and tr.duration == pytest.approx(lg.duration, rel=1e-15)
    assert len(tr.phases) == len(tr.switch_times) + 1 and tr.phases[0].kind == "hold"
    k = 7
    tm = 0.5 * (lg.t[k] + lg.t[k + 1])
    ref = dop853(v, np.array([lg.t[k], tm]), lg.u[k:k + 1].repeat(2),
                 [lg.surge[k], lg.v[k], lg.r[k], lg.psi[k], 0.0, 0.0])
    st = tr.state_at(tm - lg.t[0])
    assert abs(st.r - ref[2, 1]) < 1e-8 and abs(st.v - ref[1, 1]) < 1e-8
    assert abs(tr.at(tm - lg.t[0]).psi - ref[3, 1]) < 1e-7
    # outside the log the boundary state is held, with no acceleration
    end = tr.at(np.array([tr.duration + 1.0]))
    assert end.psi[0] == pytest.approx(tr.psi[-1], abs=1e-9) and end.rdot[0] == 0.0


def test_a_flipped_lagged_fin_is_found_from_command_only_logs():
    """The truth's fin reverses the command and lags it by 0.15 s; the logs hold the command
    only. The fit with actuator="rate" finds the sign and the lag and answers "no rate limit"
    (the lag alone fits the heading to the noise), and the fitted vehicle replays the log."""
    truth = REMUS.replace(actuator=Actuator(sign=-1, time_constant=0.15))
    logs = [synthesize_log(truth, ZigZag(truth.delta_max, D(20)), 25.0, rate=10, seed=1),
            synthesize_log(truth, Turn(D(90), truth.delta_max), 25.0, rate=10, seed=2)]
    res = fit_vehicle(logs, prior_of(REMUS), free=LINEAR_COEFFICIENTS, max_wall_time=600,
                      actuator="rate")
    assert res.success, res.message
    act = res.model.actuator
    assert act.rate_limit is None and "rho" not in res.coefficients
    assert "no rate limit" in res.message
    assert act.sign == -1 and res.input_sign == -1
    assert act.time_constant == pytest.approx(0.15, rel=1e-5), res.message
    assert np.all(np.abs(rel_err(res, REMUS)) < 1e-5), res.message
    sim = res.model.simulate([(float(t), float(u)) for t, u in zip(logs[0].t, logs[0].u,
                                                                   strict=True)],
                             float(logs[0].t[-1]), schedule="times")
    assert np.max(np.abs(sim.at(logs[0].t).psi - logs[0].psi)) < 1e-6


def test_the_fins_rate_limit_from_command_only_logs():
    """actuator="rate" on REMUS behind a reversed fin with a 0.1 s lag and a 30 deg/s rate
    limit (which a lag alone fits only as a longer lag), command-only logs with noise (25 s
    zig-zag and turn at 10 Hz): the rate limit within 3 of its standard errors and 2 % of the
    truth, the lag within 20 %, a success."""
    def logs_of(act):
        truth = REMUS.replace(actuator=act)
        return [synthesize_log(truth, ZigZag(truth.delta_max, D(20)), 25.0, rate=10, seed=1,
                               name="zigzag", **NOISE),
                synthesize_log(truth, Turn(D(90), truth.delta_max), 25.0, rate=10, seed=2,
                               name="turn", **NOISE)]

    R = D(30.0)
    res = fit_vehicle(logs_of(Actuator(sign=-1, time_constant=0.1, rate_limit=R)),
                      prior_of(REMUS), free=LINEAR_COEFFICIENTS, actuator="rate",
                      max_wall_time=60.0)
    assert res.success, res.message
    act = res.model.actuator
    assert act.sign == -1 and act.rate_limit is not None, res.message
    rho, se = res.coefficients["rho"], res.stderr["rho"]     # rho = 1/R (s/rad)
    assert abs(rho - 1.0 / R) <= 3.0 * se and se <= 0.02 * rho, (rho, se)
    assert act.rate_limit == pytest.approx(1.0 / rho, rel=1e-12)
    assert act.rate_limit == pytest.approx(R, rel=0.02)
    assert act.time_constant == pytest.approx(0.1, rel=0.2), res.message
    # (behind a lag-only fin the answer "no rate limit":
    # test_a_flipped_lagged_fin_is_found_from_command_only_logs)


def test_the_rate_limit_starts_are_ranked_without_the_prior():
    """actuator="rate"'s starts (vehicle_fit._rate_starts) come from the logs alone: behind a
    10 deg/s fin of the NPS AUV (whose starts, ranked by re-simulating a prior 20-40 % off,
    were 80 and 40 deg/s, and both fits diverged) the best start is the grid's slew time
    nearest the truth's (a 40 deg swing in 4 s); behind a lag-only fin a fin without a rate
    limit ranks best."""
    from tot_identify.engine import LogData
    from tot_identify.vehicle_fit import _rate_starts

    def ranked(act):
        v = NPS.replace(actuator=act)
        lg = synthesize_log(v, ZigZag(D(20), D(20)), 40.0, rate=20, seed=3, name="zz",
                            **NOISE)
        d = LogData(name="zz", t=lg.t, y=np.vstack([lg.psi, lg.r, lg.v]),
                    u=np.vstack([lg.u, lg.u]), t0=0.0)
        swing = float(np.max(np.abs(np.diff(lg.u))))
        return _rate_starts([d], ("psi", "r", "v"), swing, 0.05), swing

    (starts, limited), swing = ranked(Actuator(sign=-1, time_constant=0.1, rate_limit=D(10)))
    assert limited
    assert swing * starts[0][1] == pytest.approx(swing / D(10), rel=1e-9)   # 4 s: 10 deg/s
    assert starts[1][1] != starts[0][1]
    (starts, limited), _ = ranked(Actuator(time_constant=0.3))
    assert not limited


# ----------------------------------------------------------------------------- with noise
def noisy_fit(seed: int, v: Vehicle = REMUS):
    logs = [synthesize_log(v, ZigZag(v.delta_max, D(20)), 25.0, rate=10, jitter=0.3, seed=seed,
                           name="zigzag", **NOISE),
            synthesize_log(v, Turn(D(90), v.delta_max, direction=-1), 25.0, rate=10,
                           jitter=0.3, seed=100 + seed, name="turn", **NOISE)]
    return fit_vehicle(logs, prior_of(v), free=LINEAR_COEFFICIENTS, actuator="ideal",
                       speed=v.U0, hold="none")


@pytest.fixture(scope="module")
def noisy_fits():
    return [noisy_fit(seed) for seed in range(5)]


def test_noisy_estimates_follow_their_covariance_chi_square(noisy_fits):
    d2 = 0.0
    for res in noisy_fits:
        assert res.success, res.message
        e = rel_err(res, REMUS) * np.array([getattr(REMUS, n) for n in LINEAR_COEFFICIENTS])
        d2 += float(e @ np.linalg.solve(res.covariance, e))
        c = res.correlation
        assert np.allclose(c, c.T) and np.allclose(np.diag(c), 1.0)
    dof = len(LINEAR_COEFFICIENTS) * len(noisy_fits)
    lo, hi = chi2.ppf([0.005, 0.995], dof)
    assert lo < d2 < hi, (d2, lo, hi)
    assert not lo < 4.0 * d2 < hi and not lo < 0.25 * d2 < hi
    # sway damping and sway-rate coupling are nearly collinear (v follows r in a turn)
    i = {n: k for k, n in enumerate(noisy_fits[0].parameters)}
    c = noisy_fits[0].correlation
    assert c[i["Y_uv"], i["Y_ur"]] > 0.95 and c[i["N_uv"], i["N_ur"]] > 0.95


def test_fitted_remus_plans_like_the_truth(noisy_fits):
    """T* of the fitted REMUS within 3 standard deviations of the truth's, the deviation
    propagated from the fit's covariance through dT*/dtheta (central differences)."""
    from tot_numeric import solve_min_time_turn

    res = noisy_fits[0]
    names = res.parameters
    deg = 90
    truth = solve_min_time_turn(REMUS, D(deg))
    assert truth.success, truth.message
    fitted = solve_min_time_turn(res.model, D(deg), guess=truth)
    assert fitted.success, fitted.message
    grad = []
    for n in names:
        h = 1e-3 * abs(getattr(REMUS, n))
        up = solve_min_time_turn(REMUS.replace(**{n: getattr(REMUS, n) + h}), D(deg),
                                 guess=truth)
        dn = solve_min_time_turn(REMUS.replace(**{n: getattr(REMUS, n) - h}), D(deg),
                                 guess=truth)
        assert up.success and dn.success
        grad.append((up.duration - dn.duration) / (2.0 * h))
    g = np.array(grad)
    sd = math.sqrt(float(g @ res.covariance @ g))
    dT = abs(fitted.duration - truth.duration)
    assert dT < 3.0 * sd + 1e-6 * truth.duration, (dT, sd)
    assert 3.0 * sd < 0.05 * truth.duration, sd


# ------------------------------------------------------------------ what the logs decide
def test_what_the_logs_do_not_determine_is_held_and_named():
    """A single gentle turn cannot tell the six linear terms apart: the undetermined ones are
    held at the prior's values and named; with a declared prior uncertainty the fit is a
    maximum a posteriori estimate of all six instead."""
    v = REMUS
    lg = synthesize_log(v, Turn(D(30), 0.3 * v.delta_max), 12.0, rate=10, seed=3, **NOISE)
    held = fit_vehicle(lg, prior_of(v), free=LINEAR_COEFFICIENTS, actuator="ideal",
                       speed=v.U0)
    assert held.held, held.message
    assert "held at the prior's values" in held.message
    for n in held.held:
        assert n not in held.parameters and getattr(held.model, n) == getattr(prior_of(v), n)
    mapped = fit_vehicle(lg, prior_of(v), free=LINEAR_COEFFICIENTS, actuator="ideal",
                         speed=v.U0, prior_uncertainty=0.5)
    assert not mapped.held and set(LINEAR_COEFFICIENTS) <= set(mapped.parameters)
    # the prior's information bounds every standard error by its own
    for n in LINEAR_COEFFICIENTS:
        assert mapped.stderr[n] <= 0.5 * abs(getattr(prior_of(v), n)) * (1 + 1e-9)


def test_the_measured_surge_can_be_an_input():
    v = REMUS
    logs = [synthesize_log(v, ZigZag(v.delta_max, D(20)), 25.0, rate=10, seed=4, **NOISE)]
    res = fit_vehicle(logs, prior_of(v), surge="measured", actuator="ideal", speed=v.U0)
    assert res.success, res.message
    assert not set(res.parameters) & {"X_uu", "X_vr", "X_rr", "U0"}
    assert "surge" not in res.rms and set(res.rms) == {"psi", "r", "v"}
    assert np.all(np.abs(rel_err(res, v, [n for n in LINEAR_COEFFICIENTS
                                         if n in res.parameters])) < 0.15)


def test_an_active_bound_is_not_a_success():
    """A truth without linear yaw damping (N_ur = 0): the estimate sits on N_ur <= 0."""
    truth = REMUS.replace(N_ur=0.0)
    logs = [exact_log(truth, ZigZag(truth.delta_max, D(20)), 15.0, 10, 3, "zigzag")]
    res = fit_vehicle(logs, truth.replace(N_ur=-2.0, N_uv=-20.0), free=LINEAR_COEFFICIENTS,
                      actuator="ideal", speed=truth.U0, hold="none")
    assert not res.success
    assert "N_ur <= 0" in res.active_bounds
    assert "the bound N_ur <= 0 is active" in res.message
    assert res.coefficients["N_ur"] == 0.0


def test_bad_input(tmp_path):
    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    with pytest.raises(InvalidParameterError, match="free = 'm'"):
        fit_vehicle(log, REMUS, free=("Y_uv", "m"))
    with pytest.raises(InvalidParameterError, match="free"):
        fit_vehicle(log, REMUS, free=())
    with pytest.raises(InvalidParameterError, match="free"):
        fit_vehicle(log, REMUS, free=("Y_uv", "Y_uv"))
    with pytest.raises(InvalidParameterError, match="vehicle"):
        fit_vehicle(log, "remus100_prestero")
    for kw in ({"surge": "guessed"}, {"actuator": "slow"}, {"hold": "some"},
               {"input_sign": 2}, {"prior_uncertainty": -0.1}, {"delta_max": 1e-3},
               {"max_wall_time": 0.0}):
        with pytest.raises(InvalidParameterError):
            fit_vehicle(log, REMUS, **kw)
    p = write_log(Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder",
                      surge=log.surge), tmp_path / "nosway.csv")
    with pytest.raises(InvalidParameterError, match=r"nosway\.csv.*v \[m/s\]"):
        fit_vehicle(load_log(p), REMUS)
    torque = Log(t=log.t, psi=log.psi, r=log.r, u=log.u * 10.0, input_kind="torque",
                 v=log.v, surge=log.surge, name="torque-log")
    with pytest.raises(InvalidParameterError, match="input_kind = 'torque'"):
        fit_vehicle(torque, REMUS)
    astern = Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder", v=log.v,
                 surge=-log.surge, name="astern")
    with pytest.raises(InvalidParameterError, match="surge at sample 0"):
        fit_vehicle(astern, REMUS)


# ------------------------------------------------------------------------- the command
def test_cli_coupled_fit_writes_a_vehicle_that_reads_back(tmp_path, capsys):
    import json

    from benchmarks.cli import main

    csvs = []
    for lg, nm in ((synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 25.0, rate=10,
                                   seed=1, name="zz", **NOISE), "zz.csv"),
                   (synthesize_log(REMUS, Turn(D(90), REMUS.delta_max, direction=-1), 25.0,
                                   rate=10, seed=2, name="turn", **NOISE), "turn.csv")):
        csvs.append(str(write_log(lg, tmp_path / nm)))
    # the prior's sway and rudder terms 20-40 % off; Y_ur and N_ur at the truth's: these
    # short logs do not determine them and the fit holds them at the prior's values (the
    # fitted coefficients are then conditional on those, and with a wrong held value they are
    # biased beyond their standard errors: the message names what it held)
    perturbed = ("Y_uv", "N_uv", "Y_uud", "N_uud")
    start = prior_of(REMUS, perturbed, [f for n, f in zip(LINEAR_COEFFICIENTS, FACTORS,
                                                            strict=True) if n in perturbed])
    prior = tmp_path / "prior.toml"
    prior.write_text(start.to_toml())
    toml = tmp_path / "fitted.toml"
    rc = main(["identify", "coupled", *csvs, "--prior", str(prior), "--toml", str(toml),
               "--no-progress", "--out", str(tmp_path / "out")])
    text = capsys.readouterr().out
    assert rc == 0, text
    fitted = Vehicle.from_toml(toml)
    d = tmp_path / "out" / "identify"
    fit = json.loads((d / "identify_vehicle_fit.json").read_text())
    assert fit["success"] is True
    fitted_names = [n for n in fit["parameters"] if n in DEFAULT_COEFFICIENTS]
    assert set(fitted_names) | set(fit["held"]) == set(DEFAULT_COEFFICIENTS)
    for n in fitted_names:
        assert getattr(fitted, n) == fit["coefficients"][n]
        # within 3 standard errors of the truth
        assert abs(fit["coefficients"][n] - getattr(REMUS, n)) < 3.0 * fit["stderr"][n], n
        assert n in text
    assert set(perturbed) <= set(fitted_names)
    for n in fit["held"]:
        assert getattr(fitted, n) == getattr(start, n)
        assert n in fit["message"]
    for n in ("m", "Iz", "Y_vdot", "N_rdot", "delta_max"):
        assert getattr(fitted, n) == getattr(REMUS, n)
    assert fitted.name == "fitted" and "success" in text
    assert (d / "fitted_zz.png").stat().st_size > 10_000
    assert "reads back with tot_vehicle.Vehicle.from_toml" in (d / "report.md").read_text()


def test_cli_coupled_usage_errors(tmp_path, capsys):
    from benchmarks.cli import main

    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    good = str(write_log(log, tmp_path / "g.csv"))
    nosway = str(write_log(Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder"),
                           tmp_path / "nosway.csv"))

    def usage(argv):
        assert main(["identify", *argv, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("tot-bench identify"), err
        assert ": error: " in err[0], err
        return err[0]

    prior = ["--prior", "remus100_prestero"]
    assert "nosway.csv" in usage(["coupled", nosway, *prior])
    assert "--prior" in usage(["coupled", good, "--prior", "no_such_vehicle"])
    assert "--prior" in usage(["coupled", good])  # required
    assert "--free" in usage(["coupled", good, *prior, "--free", "m,Y_uv"])
    assert "unrecognized arguments: --free" in usage(["fit", good, "--free", "Y_uv"])
    assert "unrecognized arguments: --u-max" in usage(["coupled", good, *prior, "--u-max",
                                                       "0.2"])
    assert "unrecognized arguments: --prior" in usage(["study", *prior])
    # --toml is checked before the fit (coupled and yaw-model paths): a folder that does not
    # exist is not created, and /proc takes no files although os.access says it does
    missing = tmp_path / "no" / "such" / "x.toml"
    for argv in (["coupled", good, *prior], ["fit", good]):
        err = usage([*argv, "--toml", str(missing)])
        assert "--toml" in err and "does not exist" in err
        assert not (tmp_path / "no").exists()
        err = usage([*argv, "--toml", "/proc/x.toml"])
        assert "--toml" in err and "cannot write '/proc/x.toml'" in err


def test_a_discretisation_cvodes_does_not_confirm_is_not_a_success():
    """One RK4 step per 0.1 s sample on a noise-free log: the NLP's trajectory differs from
    the CVODES re-simulation by more than its target, and the result says so."""
    v = REMUS
    logs = [exact_log(v, ZigZag(v.delta_max, D(20)), 15.0, 10, 4, "zigzag")]
    res = fit_vehicle(logs, prior_of(v), max_substeps=1, actuator="ideal", speed=v.U0)
    assert res.substeps == 1 and res.discretisation_error > 1.0
    assert not res.success
    assert "differs from the re-simulation" in res.message


def test_a_run_away_fit_is_an_honest_failure(tmp_path, capsys):
    """A rudder column of zeros but one 1e-3 rad pulse: the fit cannot determine anything;
    it ends as a failure with undetermined (nan) standard errors and says why, with the
    unit warning (through the command)."""
    import json

    from benchmarks.cli import main

    lg = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 25.0, rate=10, seed=0,
                        **NOISE)
    u = np.zeros(len(lg))
    u[3] = 1e-3
    p = write_log(Log(t=lg.t, psi=lg.psi, r=lg.r, u=u, input_kind="rudder", v=lg.v,
                      surge=lg.surge, name="pulse"), tmp_path / "pulse.csv")
    rc = main(["identify", "coupled", str(p), "--prior", "remus100_prestero", "--no-progress",
               "--no-figures", "--max-wall-time", "4", "--out", str(tmp_path / "out")])
    cap = capsys.readouterr()
    assert rc == 1, cap.err
    assert "SVD" not in cap.out + cap.err and "usage" not in cap.err.lower()
    fit = json.loads((tmp_path / "out" / "identify" / "identify_vehicle_fit.json").read_text())
    assert fit["success"] is False
    fitted = [n for n in LINEAR_COEFFICIENTS if n in fit["stderr"]]
    assert fitted and all(fit["stderr"][n] is None for n in fitted), fit["stderr"]
    assert "not determined" in fit["message"] and "not determined" in cap.out
    ratio = REMUS.delta_max / 1e-3
    assert (f"never exceeds {math.degrees(1e-3):.3g} deg, 1/{ratio:.3g} of the prior's "
            "delta_max") \
        in fit["message"]
    assert "np.float64" not in fit["message"]
    assert not (tmp_path / "out" / "identify" / "vehicle.toml").exists()


def test_covariance_of_a_non_finite_or_huge_jacobian():
    from tot_closedform.errors import DivergenceError
    from tot_identify.engine import covariance_of_groups

    rng = np.random.default_rng(0)
    J = rng.normal(size=(40, 3))
    cov, cond, deficient = covariance_of_groups([(J, 2.0, 1.0)])
    c = 1e137
    cov_big, cond_big, _ = covariance_of_groups([(J * c, 2.0, 1.0)])
    assert not deficient and cond_big == pytest.approx(cond, rel=1e-9)
    assert np.allclose(cov_big * c * c, cov, rtol=1e-9, atol=0.0)
    for bad in (np.inf, np.nan):
        Jb = J.copy()
        Jb[5, 1] = bad
        with pytest.raises(DivergenceError, match="not finite"):
            covariance_of_groups([(Jb, 2.0, 1.0)])
    with pytest.raises(DivergenceError):
        covariance_of_groups([(J, math.inf, 1.0)])
    # a group of known variance (a declared prior) adds its information exactly
    P = np.eye(3) * 4.0
    cov_p, _, _ = covariance_of_groups([(P, None, 1.0)])
    assert np.allclose(cov_p, np.eye(3) / 16.0)


def test_ipopt_options_are_checked_before_any_nlp():
    from tot_closedform import YawModel
    from tot_identify import fit_logs, fit_yaw_model

    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    ym = YawModel.from_coefficients(-1.0, -0.5, 2.0, 1.0, -1.0)
    plain = synthesize_log(ym, ZigZag(1.0, D(10)), 5.0, rate=10)
    for bad, key in (({"nonsense_opt": 3}, "nonsense_opt"), ({"max_iter": "x"}, "max_iter")):
        with pytest.raises(InvalidParameterError, match=f"ipopt_options\\['{key}'\\]"):
            fit_vehicle(log, REMUS, ipopt_options=bad)
        with pytest.raises(InvalidParameterError, match=key):
            fit_yaw_model(plain.t, plain.psi, plain.r, plain.u, ipopt_options=bad)
        with pytest.raises(InvalidParameterError, match=key):
            fit_logs([plain], ipopt_options=bad)


def test_a_hopeless_log_ends_in_the_time_budget_or_max_iter():
    v = REMUS
    lg = synthesize_log(v, ZigZag(v.delta_max, D(20)), 25.0, rate=10.0, noise_psi=0.5,
                        noise_r=0.2, noise_v=0.5, noise_surge=0.3, seed=0)
    res = fit_vehicle(lg, v, max_wall_time=1.0)
    assert not res.success
    assert "time budget (max_wall_time = 1 s) ran out" in res.message, res.message
    short = synthesize_log(v, ZigZag(v.delta_max, D(20)), 8.0, rate=10.0, seed=1, **NOISE)
    res = fit_vehicle(short, prior_of(v), ipopt_options={"max_iter": 2}, actuator="ideal")
    assert not res.success
    assert "Maximum_Iterations_Exceeded" in res.message


def test_radians_under_a_degree_header_are_flagged(tmp_path):
    v = REMUS
    lg = synthesize_log(v, ZigZag(v.delta_max, D(20)), 15.0, rate=10, seed=3, **NOISE)
    p = write_log(lg, tmp_path / "zz.csv")
    q = tmp_path / "deg.csv"
    q.write_text(p.read_text().replace("delta [rad]", "delta [deg]"))
    res = fit_vehicle(load_log(q), v, actuator="ideal", speed=v.U0)
    ratio = 180.0 / math.pi
    assert f"1/{ratio:.3g} of the prior's delta_max" in res.message, res.message
    ok = fit_vehicle(load_log(p), v, actuator="ideal", speed=v.U0)
    assert ok.success, ok.message
    assert "warning" not in ok.message
