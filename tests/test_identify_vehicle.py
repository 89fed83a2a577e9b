"""tot_identify.fit_vehicle: the coupled vehicle's sway and yaw coefficients from logs.

References: the truth's coefficients, logs whose states are integrated by scipy's DOP853
(rtol 1e-12) from the logged rudder, the truth's coupled optimum ``T*`` (Ipopt, verified), and
the standard errors' own prediction over several noise seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tot_closedform.errors import InvalidFileError, InvalidParameterError
from tot_identify import (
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


def prior_of(v: Vehicle, names=LINEAR_COEFFICIENTS, factors=FACTORS) -> Vehicle:
    return v.replace(**{n: getattr(v, n) * f for n, f in zip(names, factors, strict=True)})


def dop853(v: Vehicle, t: np.ndarray, delta: np.ndarray, x0=None) -> np.ndarray:
    """(u, v, r, psi) at the samples ``t`` under the held rudder ``delta``, restarted at every
    sample (rtol 1e-12)."""
    x = np.array([v.U0, 0.0, 0.0, 0.0] if x0 is None else x0, dtype=float)
    out = [x]
    for k in range(t.size - 1):
        def f(_t, z, d=float(delta[k])):
            return np.array(v.derivatives(z, d)[:4], dtype=float)
        sol = solve_ivp(f, (t[k], t[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out).T


def exact_log(v: Vehicle, excitation, t_end: float, rate: float, seed: int, name: str) -> Log:
    """A log whose rudder schedule comes from ``synthesize_log`` and whose states are
    DOP853's."""
    base = synthesize_log(v, excitation, t_end, rate=rate, jitter=0.4, seed=seed)
    X = dop853(v, base.t, base.u)
    assert np.max(np.abs(X[2] - base.r)) < 1e-8   # the generator agrees with DOP853
    return Log(t=base.t, psi=X[3], r=X[2], u=base.u, input_kind="rudder", name=name,
               source=f"DOP853 of {v.name}", v=X[1], surge=X[0])


def rel_err(res, truth: Vehicle) -> np.ndarray:
    return np.array([res.coefficients[n] / getattr(truth, n) - 1.0 for n in res.free])


# ---------------------------------------------------------------------------------- logs
@pytest.mark.parametrize("v", [REMUS, NPS.with_actuator(delta_rate_max=0.3, T_delta=0.2)],
                         ids=["remus", "nps-actuator"])
def test_vehicle_toml_round_trip(tmp_path, v):
    p = tmp_path / "v.toml"
    p.write_text(v.to_toml(["a comment", "another"]))
    back = Vehicle.from_toml(p)
    assert back == v
    assert p.read_text().startswith("# a comment\n# another\n")



def test_velocity_columns_round_trip_and_validation(tmp_path):
    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    assert log.v is not None and log.surge is not None and log.has_velocities
    assert "v [m/s]" not in log.extra and "surge [m/s]" not in log.extra
    X = dop853(REMUS, log.t, log.u)
    assert np.max(np.abs(log.v - X[1])) < 1e-9 and np.max(np.abs(log.surge - X[0])) < 1e-9
    p = write_log(log, tmp_path / "zz.csv")
    header = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")][0]
    assert header.startswith("t [s],psi [rad],r [rad/s],delta [rad],v [m/s],surge [m/s]")
    back = load_log(p)
    assert np.array_equal(back.v, log.v) and np.array_equal(back.surge, log.surge)
    # a yaw-model log has neither, and still loads
    from tot_closedform import YawModel

    ym = YawModel.from_coefficients(-1.0, -0.5, 2.0, 1.0, -1.0)
    plain = synthesize_log(ym, ZigZag(1.0, D(10)), 5.0, rate=10)
    assert plain.v is None and plain.surge is None and not plain.has_velocities
    assert load_log(write_log(plain, tmp_path / "plain.csv")).v is None
    # strict: a wrong unit, a non-number, a NaN (naming the file and the line)
    text = p.read_text()
    bad = tmp_path / "unit.csv"
    bad.write_text(text.replace("v [m/s]", "v [km/h]"))
    with pytest.raises(InvalidFileError, match="unit of v"):
        load_log(bad)
    lines = text.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("t [s]")) + 3
    cells = lines[k].split(",")
    cells[4] = "nan"
    lines[k] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(InvalidFileError, match=rf"unit.csv.*v at line {k + 1}"):
        load_log(bad)
    with pytest.raises(InvalidParameterError, match="surge"):
        Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder", surge=log.surge[:-1])


# ------------------------------------------------------------------------ noise-free fits
@pytest.fixture(scope="module")
def remus_logs():
    v = REMUS
    return [exact_log(v, ZigZag(v.delta_max, D(20)), 25.0, 10, 1, "zigzag"),
            exact_log(v, Turn(D(90), v.delta_max, direction=-1), 25.0, 10, 2, "turn")]


@pytest.mark.parametrize("case", ["remus", "nps"])
def test_noise_free_fit_recovers_the_free_coefficients(case, remus_logs):
    """Zig-zag and turn logs, uneven sampling, DOP853 states; the start 20-40 % off."""
    if case == "remus":
        v = REMUS
        logs = remus_logs
    else:
        v = NPS
        logs = [exact_log(v, ZigZag(v.delta_max, D(20)), 80.0, 5, 1, "zigzag"),
                exact_log(v, Turn(D(90), v.delta_max, settle=5.0), 60.0, 5, 2, "turn")]
    prior = prior_of(v)
    res = fit_vehicle(logs, prior)
    assert res.success, res.message
    assert res.free == LINEAR_COEFFICIENTS
    assert np.all(np.abs(rel_err(res, v)) < 1e-6), (rel_err(res, v), res.message)
    # the fitted vehicle: the fitted numbers, everything else the prior's
    for n in LINEAR_COEFFICIENTS:
        assert getattr(res.vehicle, n) == res.coefficients[n]
    for n in ("m", "Iz", "Y_vdot", "N_rdot", "X_uu", "Y_vv", "N_rr", "U0", "delta_max"):
        assert getattr(res.vehicle, n) == getattr(prior, n)
    assert res.discretisation_error <= 1.0
    # the residuals are at the floor of the discretisation, not the prior's misfit
    assert res.rms_psi < 1e-7 and res.rms_r < 1e-7 and res.rms_v < 1e-7
    # the fitted trajectory: its initial state is the log's, and at(t) between the samples
    # agrees with DOP853 of the truth
    tr = res.trajectories[1]
    lg = logs[1]
    assert tr.t_start == lg.t[0] and tr.duration == pytest.approx(lg.duration, rel=1e-15)
    assert len(tr.phases) == len(tr.switch_times) + 1 and tr.phases[0].kind == "hold"
    with pytest.raises(InvalidParameterError):
        tr.at(tr.duration + 1.0)
    assert abs(tr.psi[0] - lg.psi[0]) < 1e-7 and abs(tr.v[0] - lg.v[0]) < 1e-8
    k = 7
    tm = 0.5 * (lg.t[k] + lg.t[k + 1])
    ref = dop853(v, np.array([lg.t[k], tm]), lg.u[k:k + 1].repeat(2),
                 [lg.surge[k], lg.v[k], lg.r[k], lg.psi[k]])
    st = tr.at(tm - lg.t[0])
    assert abs(st.r - ref[2, 1]) < 1e-8 and abs(st.v - ref[1, 1]) < 1e-8
    assert abs(st.psi - ref[3, 1]) < 1e-7


def test_quadratic_terms_on_request(remus_logs):
    """The quadratic cross-flow terms are free on request (REMUS, noise free)."""
    v = REMUS
    logs = remus_logs
    free = LINEAR_COEFFICIENTS + ("Y_vv", "N_rr")
    res = fit_vehicle(logs, prior_of(v, free, FACTORS + (1.25, 0.75)), free=free)
    assert res.success, res.message
    assert np.all(np.abs(rel_err(res, v)) < 1e-5), rel_err(res, v)
    assert res.correlation.shape == (8, 8)


# ----------------------------------------------------------------------------- with noise
NOISE = {"noise_psi": D(0.1), "noise_r": D(0.05), "noise_v": 0.002, "noise_surge": 0.001}


def noisy_fit(seed: int, v: Vehicle = REMUS):
    logs = [synthesize_log(v, ZigZag(v.delta_max, D(20)), 25.0, rate=10, jitter=0.3, seed=seed,
                           name="zigzag", **NOISE),
            synthesize_log(v, Turn(D(90), v.delta_max, direction=-1), 25.0, rate=10,
                           jitter=0.3, seed=100 + seed, name="turn", **NOISE)]
    return fit_vehicle(logs, prior_of(v))


@pytest.fixture(scope="module")
def noisy_fits():
    return [noisy_fit(seed) for seed in range(6)]


def test_noisy_estimates_within_three_standard_errors(noisy_fits):
    z = []
    for res in noisy_fits:
        assert res.success, res.message
        z.append([(res.coefficients[n] - getattr(REMUS, n)) / res.stderr[n]
                  for n in res.free])
        c = res.correlation
        assert np.allclose(c, c.T) and np.allclose(np.diag(c), 1.0)
        assert np.all(np.abs(c) <= 1.0 + 1e-12)
    z = np.array(z)
    assert np.all(np.abs(z) < 3.0), z
    rms = float(np.sqrt(np.mean(z**2)))
    assert 0.4 < rms < 1.8, z
    # the finding of docs/identification.md: sway damping and sway-rate coupling are nearly
    # collinear (v follows r in a turn), the rudder terms much less so
    i = {n: k for k, n in enumerate(noisy_fits[0].free)}
    c = noisy_fits[0].correlation
    assert c[i["Y_uv"], i["Y_ur"]] > 0.95 and c[i["N_uv"], i["N_ur"]] > 0.95


def test_fitted_remus_plans_like_the_truth(noisy_fits):
    """T* of the fitted REMUS within 3 standard deviations of the truth's, the deviation
    propagated from the fit's covariance through dT*/dtheta (central differences)."""
    from tot_numeric import solve_min_time_turn

    res = noisy_fits[0]
    names = res.free
    cov = res.covariance
    for deg in (45, 90):
        truth = solve_min_time_turn(REMUS, D(deg))
        assert truth.success, truth.message
        fitted = solve_min_time_turn(res.vehicle, D(deg), guess=truth)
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
        sd = math.sqrt(float(g @ cov @ g))
        assert sd > 0.0
        dT = abs(fitted.duration - truth.duration)
        assert dT < 3.0 * sd + 1e-6 * truth.duration, (deg, dT, sd)
        # and the tolerance is a few per cent at most: the fit is useful for planning
        assert 3.0 * sd < 0.05 * truth.duration, (deg, sd)


# ------------------------------------------------------------------------- what fails
def test_an_active_bound_is_not_a_success():
    """A truth without linear yaw damping (N_ur = 0): the estimate sits on N_ur <= 0."""
    truth = REMUS.replace(N_ur=0.0)
    logs = [exact_log(truth, ZigZag(truth.delta_max, D(20)), 15.0, 10, 3, "zigzag")]
    res = fit_vehicle(logs, truth.replace(N_ur=-2.0, N_uv=-20.0))
    assert not res.success
    assert "N_ur <= 0" in res.active_bounds
    assert "the bound N_ur <= 0 is active" in res.message
    assert res.coefficients["N_ur"] <= 0.0


def test_bad_input(tmp_path):
    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    with pytest.raises(InvalidParameterError, match="free = 'm'"):
        fit_vehicle(log, REMUS, free=("Y_uv", "m"))
    with pytest.raises(InvalidParameterError, match="free = 'X_bogus'"):
        fit_vehicle(log, REMUS, free=("X_bogus",))
    with pytest.raises(InvalidParameterError, match="free"):
        fit_vehicle(log, REMUS, free=())
    with pytest.raises(InvalidParameterError, match="free"):
        fit_vehicle(log, REMUS, free=("Y_uv", "Y_uv"))
    with pytest.raises(InvalidParameterError, match="vehicle"):
        fit_vehicle(log, "remus100_prestero")
    # a log without the sway column: the error names its file
    p = write_log(Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder",
                      surge=log.surge), tmp_path / "nosway.csv")
    with pytest.raises(InvalidParameterError, match=r"nosway\.csv.*v \[m/s\]"):
        fit_vehicle(load_log(p), REMUS)
    # a torque log
    torque = Log(t=log.t, psi=log.psi, r=log.r, u=log.u * 10.0, input_kind="torque",
                 v=log.v, surge=log.surge, name="torque-log")
    with pytest.raises(InvalidParameterError, match="input_kind = 'torque'"):
        fit_vehicle(torque, REMUS)
    # no way on
    astern = Log(t=log.t, psi=log.psi, r=log.r, u=log.u, input_kind="rudder", v=log.v,
                 surge=-log.surge, name="astern")
    with pytest.raises(InvalidParameterError, match="surge at sample 0"):
        fit_vehicle(astern, REMUS)
    with pytest.raises(InvalidParameterError, match="logs"):
        fit_vehicle([], REMUS)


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
    prior = tmp_path / "prior.toml"
    prior.write_text(prior_of(REMUS).to_toml())
    toml = tmp_path / "fitted.toml"
    rc = main(["identify", "coupled", *csvs, "--prior", str(prior), "--toml", str(toml),
               "--no-progress", "--out", str(tmp_path / "out")])
    text = capsys.readouterr().out
    assert rc == 0, text
    fitted = Vehicle.from_toml(toml)
    d = tmp_path / "out" / "identify"
    fit = json.loads((d / "identify_vehicle_fit.json").read_text())
    assert fit["success"] is True and fit["free"] == list(LINEAR_COEFFICIENTS)
    for n in LINEAR_COEFFICIENTS:
        assert getattr(fitted, n) == fit["coefficients"][n]
        # within 3 standard errors of the truth (the prior was 20-40 % off)
        assert abs(fit["coefficients"][n] - getattr(REMUS, n)) < 3.0 * fit["stderr"][n]
        assert n in text
    for n in ("m", "Iz", "Y_vdot", "N_rdot", "U0", "delta_max"):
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
    res = fit_vehicle(logs, prior_of(v), max_substeps=1)
    assert res.substeps == 1 and res.discretisation_error > 1.0
    assert not res.success
    assert "differs from the CVODES re-simulation" in res.message


# --------------------------------------------------------- run-away fits, bounds, messages
def _with_column(text: str, col: int, values) -> str:
    """``text`` (a log CSV) with cell ``col`` of every data row replaced by ``values``."""
    out, k = [], 0
    for ln in text.splitlines():
        if ln.startswith("#") or ln.startswith("t [s]"):
            out.append(ln)
            continue
        cells = ln.split(",")
        cells[col] = repr(float(values[k]))
        out.append(",".join(cells))
        k += 1
    return "\n".join(out) + "\n"


def test_a_run_away_fit_is_an_honest_failure_not_a_linalg_error(tmp_path, capsys):
    """A rudder column of zeros but one 1e-3 rad pulse (REMUS zig-zag states): the fit runs
    away (its single-shooting Jacobian overflows). The command reports a failure (exit 1, not
    a usage error), every standard error is undetermined (null in the JSON, 'not determined'
    in the table: never 0), and the message says the rudder is 1/237 of delta_max."""
    import json

    from benchmarks.cli import main

    lg = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 25.0, rate=10, seed=0,
                        **NOISE)
    u = np.zeros(len(lg))
    u[3] = 1e-3
    p = write_log(Log(t=lg.t, psi=lg.psi, r=lg.r, u=u, input_kind="rudder", v=lg.v,
                      surge=lg.surge, name="pulse"), tmp_path / "pulse.csv")
    rc = main(["identify", "coupled", str(p), "--prior", "remus100_prestero", "--no-progress",
               "--no-figures", "--out", str(tmp_path / "out")])
    cap = capsys.readouterr()
    assert rc == 1, cap.err
    assert "SVD" not in cap.out + cap.err and "usage" not in cap.err.lower()
    fit = json.loads((tmp_path / "out" / "identify" / "identify_vehicle_fit.json").read_text())
    assert fit["success"] is False
    assert all(fit["stderr"][n] is None for n in LINEAR_COEFFICIENTS), fit["stderr"]
    assert "not determined" in fit["message"] and "not determined" in cap.out
    ratio = REMUS.delta_max / 1e-3
    assert f"never exceeds {math.degrees(1e-3):.3g} deg, 1/{ratio:.3g} of delta_max" \
        in fit["message"]
    assert "np.float64" not in fit["message"]
    assert not (tmp_path / "out" / "identify" / "vehicle.toml").exists()


def test_covariance_of_a_non_finite_or_huge_jacobian():
    """A non-finite Jacobian is a DivergenceError (never numpy's LinAlgError); a finite one of
    1e137 is scaled without overflow: the covariance of J*c is cov(J)/c^2."""
    from tot_closedform.errors import DivergenceError
    from tot_identify.fit import covariance_of_groups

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


def test_ipopt_options_are_checked_before_any_nlp():
    from tot_closedform import YawModel
    from tot_identify import fit_logs, fit_yaw_model

    log = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10)
    for bad, key in (({"nonsense_opt": 3}, "nonsense_opt"), ({"max_iter": "x"}, "max_iter")):
        with pytest.raises(InvalidParameterError, match=f"ipopt_options\\['{key}'\\]"):
            fit_vehicle(log, REMUS, ipopt_options=bad)
        ym = YawModel.from_coefficients(-1.0, -0.5, 2.0, 1.0, -1.0)
        plain = synthesize_log(ym, ZigZag(1.0, D(10)), 5.0, rate=10)
        with pytest.raises(InvalidParameterError, match=key):
            fit_yaw_model(plain.t, plain.psi, plain.r, plain.u, u_max=1.0, u_min=-1.0,
                          ipopt_options=bad)
        with pytest.raises(InvalidParameterError, match=key):   # also the equation error
            fit_yaw_model(plain.t, plain.psi, plain.r, plain.u, u_max=1.0, u_min=-1.0,
                          method="equation-error", ipopt_options=bad)
        with pytest.raises(InvalidParameterError, match=key):
            fit_logs([plain], u_max=1.0, u_min=-1.0, ipopt_options=bad)
    with pytest.raises(InvalidParameterError, match="max_wall_time"):
        fit_vehicle(log, REMUS, max_wall_time=0.0)


def test_a_hopeless_log_ends_in_the_time_budget_or_max_iter():
    """A very noisy zig-zag (heading noise 0.5 rad) that Ipopt would chew on for minutes:
    with a 1 s budget the fit ends with success=False and says the budget ran out. And
    max_iter = 2 from a prior 20-40 % off ends and says Ipopt did not converge."""
    v = REMUS
    lg = synthesize_log(v, ZigZag(v.delta_max, D(20)), 25.0, rate=10.0, noise_psi=0.5,
                        noise_r=0.2, noise_v=0.5, noise_surge=0.3, seed=0)
    res = fit_vehicle(lg, v, max_wall_time=1.0)
    assert not res.success
    assert "time budget (max_wall_time = 1 s) ran out" in res.message, res.message
    short = synthesize_log(v, ZigZag(v.delta_max, D(20)), 8.0, rate=10.0, seed=1, **NOISE)
    res = fit_vehicle(short, prior_of(v), ipopt_options={"max_iter": 2})
    assert not res.success
    assert "Maximum_Iterations_Exceeded" in res.message
    assert res.iterations <= 2 * 6            # 2 per solve, at most 6 solves


def test_file_errors_name_the_line_and_the_column_as_written(tmp_path):
    lg = synthesize_log(REMUS, ZigZag(REMUS.delta_max, D(20)), 5.0, rate=10, seed=0)
    text = write_log(lg, tmp_path / "zz.csv").read_text()
    lines = text.splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.startswith("t [s]")) + 2  # 1-based
    surge = np.array(lg.surge)
    surge[5] = -1.5
    p = tmp_path / "astern.csv"
    p.write_text(_with_column(text, 5, surge))
    assert p.read_text().splitlines()[first + 5 - 1].split(",")[5] == "-1.5"
    with pytest.raises(InvalidParameterError, match=rf"astern\.csv: surge at line "
                                                    rf"{first + 5} = -1.5"):
        fit_vehicle(load_log(p), REMUS)
    # a constant rudder column in degrees: named as written, the value as written
    q = tmp_path / "const.csv"
    q.write_text(_with_column(text, 3, np.full(len(lg), 5.0)).replace("delta [rad]",
                                                                      "delta [deg]"))
    with pytest.raises(InvalidFileError, match=r"const\.csv: delta \[deg\] = 5\.0 is not"):
        load_log(q)
    with pytest.raises(InvalidParameterError, match=r"^delta = 0\.1 is not allowed"):
        Log(t=lg.t, psi=lg.psi, r=lg.r, u=np.full(len(lg), 0.1), input_kind="rudder")


def test_radians_under_a_degree_header_are_flagged(tmp_path):
    """delta logged in rad but labelled [deg]: the fit reads 1/57.3 of the angle, so the rudder
    terms come out ~57.3 x the truth's (Y_uud delta is what the data fix). The message says
    both, and the fit with the correct header has neither warning."""
    v = REMUS
    lg = synthesize_log(v, ZigZag(v.delta_max, D(20)), 15.0, rate=10, seed=3, **NOISE)
    p = write_log(lg, tmp_path / "zz.csv")
    q = tmp_path / "deg.csv"
    q.write_text(p.read_text().replace("delta [rad]", "delta [deg]"))
    res = fit_vehicle(load_log(q), v)
    ratio = 180.0 / math.pi
    assert f"1/{ratio:.3g} of delta_max" in res.message, res.message
    for n in ("Y_uud", "N_uud"):
        f = res.coefficients[n] / getattr(v, n)
        assert abs(f / ratio - 1.0) < 0.1, (n, f)
        assert f"warning: {n} = " in res.message
    ok = fit_vehicle(load_log(p), v)
    assert ok.success, ok.message
    assert "warning" not in ok.message


def test_messages_print_plain_floats():
    """A NumPy scalar in an error is printed as the number (the run-away fit's re-simulation
    once said 'x0.u = np.float64(-0.285...)')."""
    err = InvalidParameterError("x0.u", np.float64(-0.285), "> 0 m/s")
    assert str(err).startswith("x0.u = -0.285 is not allowed")
    err = InvalidParameterError("pair", (np.float64(1.5), np.int64(3)), "anything")
    assert str(err).startswith("pair = (1.5, 3) is not")
