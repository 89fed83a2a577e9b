"""Tests of the log format (tot_identify.load_log / write_log), the heading unwrapping, the
synthetic generators' options and the ``identify`` command (benchmarks/identify.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from benchmarks.cli import main
from tot_closedform import load_vehicle
from tot_closedform.errors import InvalidFileError, InvalidParameterError
from tot_identify import (
    PRBS,
    Log,
    Schedule,
    Turn,
    ZigZag,
    load_log,
    sample_times,
    synthesize_log,
    unwrap_heading,
    write_log,
)

D = math.radians
PAPER = load_vehicle("paper")

GOOD = ["t [s],psi [deg],r [deg/s],delta [deg],depth [m]"] + [
    f"{0.1 * k:.1f},{0.5 * k},{5.0},{10.0 if k < 6 else -10.0},{2.0}" for k in range(12)]


def _write(tmp_path, lines, name="log.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def test_load_converts_units_and_keeps_extra_columns(tmp_path):
    p = _write(tmp_path, ["# a comment", *GOOD])
    log = load_log(p)
    assert log.input_kind == "rudder" and log.input_column == "delta"
    assert log.name == "log" and log.source == str(p)
    assert len(log) == 12
    assert log.psi[3] == pytest.approx(D(1.5)) and log.r[0] == pytest.approx(D(5.0))
    assert log.u[0] == pytest.approx(D(10.0)) and log.u[-1] == pytest.approx(D(-10.0))
    assert list(log.extra) == ["depth [m]"] and np.all(log.extra["depth [m]"] == 2.0)


def test_write_then_load_round_trips_exactly(tmp_path):
    log = synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 5.0, rate=20, noise_psi=0.01,
                         seed=3, jitter=0.5, name="zz")
    p = write_log(log, tmp_path / "zz.csv")
    back = load_log(p)
    assert back.input_kind == "torque"
    for key in ("t", "psi", "r", "u"):
        assert np.array_equal(getattr(back, key), getattr(log, key))


@pytest.mark.parametrize("lines, needle", [
    (["t [s],psi [rad],r [rad/s]", *[f"{k},0,0" for k in range(12)]], "input column"),
    (["t [s],r [rad/s],u [N m]", *[f"{k},0,{k % 2}" for k in range(12)]], "missing psi"),
    (["t,psi,r,u", "0,0,0,1"], "NAME [UNIT]"),
    (["t [s],psi [grad],r [rad/s],u [N m]", "0,0,0,1"], "unit of psi"),
    (["t [s],psi [rad],r [rad/s],u [N m],delta [rad]", "0,0,0,1,1"], "exactly one"),
    ([GOOD[0], *GOOD[1:5], "0.4,nan,5,10,2", *GOOD[6:]], "line 6"),
    ([GOOD[0], *GOOD[1:5], "0.4,abc,5,10,2", *GOOD[6:]], "line 6"),
    ([GOOD[0], *GOOD[1:5], "0.4,2,5,10", *GOOD[6:]], "line 6"),
    ([GOOD[0], *GOOD[1:7], "0.2,3,5,-10,2", *GOOD[8:]], "line 8"),
    (GOOD[:6], "samples"),
    ([GOOD[0], *[f"{0.1 * k},{k},5,3,2" for k in range(12)]], "changes at least once"),
    (["# only a comment"], "header"),
])
def test_malformed_logs_name_the_file_and_the_line(tmp_path, lines, needle):
    p = _write(tmp_path, lines)
    with pytest.raises(InvalidFileError) as exc:
        load_log(p)
    msg = str(exc.value)
    assert str(p) in msg
    assert needle in msg, msg


# Class: a finite value so large that the fit's products overflow (1e200: LAPACK printed
# "DLASCL parameter number 4 had an illegal value" on stdout, then "SVD did not converge").
SI_LOG = "t [s],psi [rad],r [rad/s],u [N m],v [m/s],surge [m/s]"


def _si_row(k: int, **big: float) -> str:
    vals = {"t": 0.1 * k, "psi": 0.01 * k, "r": 0.1, "u": 1.0 if k < 6 else -1.0, "v": 0.0,
            "surge": 1.5}
    return ",".join(repr(big.get(c, v)) for c, v in vals.items())


@pytest.mark.parametrize("lines, needle", [
    ([GOOD[0], *GOOD[1:4], "0.3,1e200,5,10,2", *GOOD[5:]],
     "psi [deg] at line 5 = 1e+200 is not allowed: must be a magnitude at most 5.72958e+51"),
    ([GOOD[0], *GOOD[1:4], "0.3,2,-1e60,10,2", *GOOD[5:]], "r [deg/s] at line 5 = -1e+60"),
    ([GOOD[0], *GOOD[1:4], "0.3,2,5,1e300,2", *GOOD[5:]], "delta [deg] at line 5 = 1e+300"),
    ([SI_LOG, *[_si_row(k, u=1e51) if k == 3 else _si_row(k) for k in range(12)]],
     "u [N m] at line 5 = 1e+51"),
    ([SI_LOG, *[_si_row(k, v=-1e80) if k == 7 else _si_row(k) for k in range(12)]],
     "v [m/s] at line 9 = -1e+80"),
    ([SI_LOG, *[_si_row(k, surge=1e99) if k == 2 else _si_row(k) for k in range(12)]],
     "surge [m/s] at line 4"),
])
def test_absurd_values_name_the_file_column_and_line(tmp_path, lines, needle):
    p = _write(tmp_path, lines)
    with pytest.raises(InvalidFileError) as exc:
        load_log(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and needle in msg, msg
    assert "check the column's unit" in msg


def test_absurd_arrays_are_refused_by_the_fit_before_it_runs():
    from tot_identify import fit_yaw_model

    t = np.arange(40) * 0.1
    r = np.full(40, 0.1)
    r[17] = 1e200
    with pytest.raises(InvalidParameterError, match=r"r at sample .*17 = 1e\+200 is not allowed"):
        fit_yaw_model(t, 0.1 * t, r, np.where(t < 2, 1.0, -1.0), u_max=1.0, u_min=-1.0)


def test_cli_absurd_log_is_one_line_without_lapack_noise(tmp_path, capfd):
    """The whole command: exit 2, one line naming the file and the column; nothing on stdout
    from LAPACK (written at the C level, hence capfd)."""
    p = _write(tmp_path, [GOOD[0], *[f"{0.1 * k:.1f},{1e200 * (k % 3)},5,"
                                     f"{10.0 if k < 6 else -10.0},2" for k in range(12)]])
    assert main(["identify", "fit", str(p), "--no-figures", "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2
    out, err = capfd.readouterr()
    assert "DLASCL" not in out + err and "SVD" not in out + err and "overflow" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"{p}: psi [deg] at line 3 = 1e+200" in lines[0], err


def test_missing_file(tmp_path):
    with pytest.raises(InvalidFileError, match="an existing file"):
        load_log(tmp_path / "nope.csv")


def test_unwrap_heading_restores_a_continuous_heading():
    t = np.linspace(0.0, 30.0, 601)
    r = 0.8 * np.sin(0.3 * t) + 0.5
    psi = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (r[1:] + r[:-1]))])
    wrapped = psi - 2 * np.pi * np.round(psi / (2 * np.pi))
    assert np.ptp(psi) > 10.0
    assert np.allclose(unwrap_heading(t, wrapped, r), psi, atol=1e-12)
    assert np.array_equal(unwrap_heading(t, psi, r), psi)  # a continuous heading is kept


def test_generators_options():
    t = sample_times(2.0, 10.0, jitter=0.9, rng=np.random.default_rng(1))
    assert t[0] == 0.0 and t[-1] == 2.0 and np.all(np.diff(t) > 0) and t.size == 21
    assert not np.allclose(np.diff(t), 0.1)
    a = synthesize_log(PAPER, PRBS(10.0, 0.5, seed=1), 3.0, noise_psi=0.01, seed=9)
    b = synthesize_log(PAPER, PRBS(10.0, 0.5, seed=1), 3.0, noise_psi=0.01, seed=9)
    assert np.array_equal(a.psi, b.psi) and np.array_equal(a.u, b.u)
    assert set(np.unique(a.u)) <= {-10.0, 10.0}
    turn = synthesize_log(PAPER, Turn(D(45), PAPER.u_max, settle=0.5), 60.0, rate=20)
    assert turn.duration < 60.0  # ended 0.5 s after the turn stopped
    assert turn.u[-1] == 0.0 and turn.u[0] == PAPER.u_max
    sched = synthesize_log(PAPER, Schedule([0.0, 1.0], [5.0, -5.0]), 2.0, rate=10)
    assert np.all(sched.u[:10] == 5.0) and np.all(sched.u[10:] == -5.0)
    for bad in (lambda: ZigZag(-1.0, 0.1), lambda: Turn(0.0, 1.0),
                lambda: PRBS(1.0, 0.0), lambda: Schedule([1.0, 0.5], [1, 2]),
                lambda: sample_times(1.0, 10.0, jitter=1.0)):
        with pytest.raises(InvalidParameterError):
            bad()
    with pytest.raises(InvalidParameterError):
        Log(t=np.arange(20.0), psi=np.zeros(20), r=np.zeros(20), u=np.ones(20))


def test_cli_fits_writes_a_loadable_vehicle_and_figures(tmp_path, capsys):
    log = synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 20.0, rate=10, noise_psi=D(0.2),
                         noise_r=D(0.1), seed=2, name="zz")
    csv = write_log(log, tmp_path / "zz.csv")
    toml = tmp_path / "fitted.toml"
    rc = main(["identify", "fit", str(csv), "--toml", str(toml), "--u-max", "30", "--u-min",
               "-30",
               "--no-progress", "--out", str(tmp_path / "out")])
    text = capsys.readouterr().out
    assert rc == 0, text
    m = load_vehicle(toml)
    assert m.name == "fitted" and (m.u_max, m.u_min) == (30.0, -30.0)
    assert m.a == pytest.approx(PAPER.a, rel=0.1) and m.alpha == pytest.approx(PAPER.alpha,
                                                                               rel=0.01)
    assert str(csv) in toml.read_text()  # the log is the source
    d = tmp_path / "out" / "identify"
    assert (d / "fitted_zz.png").stat().st_size > 10_000  # --out: the figures' folder
    fit = json.loads((d / "identify_fit.json").read_text())
    assert fit["coefficients"]["alpha"] == m.alpha and fit["success"] is True
    rep = (d / "report.md").read_text()
    assert "the fit is a success" in rep and "Every check listed above passed." in rep
    assert "alpha" in text and "success" in text
    # without --toml: OUT/identify/vehicle.toml, named after its stem
    assert main(["identify", "fit", str(csv), "--no-figures", "--no-progress", "--out",
                 str(tmp_path / "o2")]) == 0
    assert load_vehicle(tmp_path / "o2" / "identify" / "vehicle.toml").name == "vehicle"


def _usage(capsys, argv: list[str]) -> str:
    assert main(["identify", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tot-bench identify"), err
    assert ": error: " in err[0], err
    return err[0]


def test_cli_usage_errors_are_one_line(tmp_path, capsys):
    assert "required: MODE" in _usage(capsys, [])
    assert "invalid choice: 'x.csv'" in _usage(capsys, ["x.csv"])  # the mode comes first
    assert "required: LOG.csv" in _usage(capsys, ["fit", "--out", str(tmp_path)])
    assert "missing.csv" in _usage(capsys, ["fit", str(tmp_path / "missing.csv")])
    assert "is a directory" in _usage(capsys, ["fit", str(tmp_path)])
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],psi [rad]\n0,0\n")
    assert "bad.csv" in _usage(capsys, ["fit", str(bad), "--out", str(tmp_path)])  # load_log
    good = write_log(synthesize_log(PAPER, ZigZag(PAPER.u_max, D(20)), 5.0, rate=10),
                     tmp_path / "g.csv")
    assert "--r-weight" in _usage(capsys, ["fit", str(good), "--r-weight", "heavy"])
    assert "--r-weight" in _usage(capsys, ["fit", str(good), "--r-weight", "-1"])
    assert "--r-weight" in _usage(capsys, ["fit", str(good), "--r-weight", "1e300"])
    assert "--u-max" in _usage(capsys, ["fit", str(good), "--u-max", "-1"])
    assert "--u-min" in _usage(capsys, ["fit", str(good), "--u-min", "1e60"])
    assert "--toml" in _usage(capsys, ["fit", str(good), "--toml", str(tmp_path)])
    assert "--seed" in _usage(capsys, ["study", "--seed", "-1"])
    assert "--noise-deg" in _usage(capsys, ["speed", "--noise-deg", "nan"])
    assert "--noise-deg" in _usage(capsys, ["study", "--noise-deg", "1e9"])
    assert "unknown coupled preset" in _usage(capsys, ["study", "--coupled-presets", "x"])
    # a mode's options are its own: no other mode takes them (no cross-checks to police)
    for argv in (["study", "--toml", "x.toml"], ["fit", str(good), "--degrees", "45"],
                 ["speed", "--coupled-presets", "remus100_prestero"],
                 ["fit", str(good), "--prior", "remus100_prestero"],
                 ["coupled", str(good), "--prior", "remus100_prestero", "--u-max", "0.2"]):
        assert "unrecognized arguments" in _usage(capsys, [*argv, "--out", str(tmp_path)])
    rudder = Log(t=log_times(), psi=np.zeros(12), r=np.zeros(12),
                 u=np.where(np.arange(12) < 6, 0.1, -0.1), input_kind="rudder")
    mixed = [str(good), str(write_log(rudder, tmp_path / "rudder.csv"))]
    assert "input kind" in _usage(capsys, ["fit", *mixed, "--out", str(tmp_path)])


def log_times() -> np.ndarray:
    return np.arange(12) * 0.1


def test_cli_a_fit_that_is_not_a_success(tmp_path, capsys):
    """The anti-damping of an unstable vehicle: exit status 1, no TOML unless --force."""
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero")
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 30.0, rate=10, noise_psi=D(0.1),
                         noise_r=D(0.05), seed=1, name="remus")
    csv = write_log(log, tmp_path / "remus.csv")
    toml = tmp_path / "remus.toml"
    args = ["identify", "fit", str(csv), "--toml", str(toml), "--no-figures", "--no-progress",
            "--u-max", str(math.degrees(v.delta_max)), "--u-min",  # a rudder log: deg
            str(-math.degrees(v.delta_max)), "--out", str(tmp_path)]
    assert main(args) == 1 and not toml.exists()
    out = capsys.readouterr().out
    assert "not written" in out and "1 check(s) failed" in out
    assert "FAIL: the fit is not a success" in (tmp_path / "identify" / "report.md").read_text()
    assert main(args + ["--force"]) == 1 and toml.exists()
    m = load_vehicle(toml)
    assert m.u_max == pytest.approx(v.delta_max, rel=1e-12)  # given in deg, stored in rad
    assert m.b == 0.0  # on its bound
    assert "MINUS" in toml.read_text()  # the input-sign flip is recorded


def test_cli_study_on_two_turns(tmp_path, capsys):
    """identify study with --degrees: T* of each held-out turn and of 90 deg (the zig-zag's length),
    the ratios against plan() of each fitted model, rows recorded as they finish."""
    import math

    from tot_closedform import plan
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    assert main(["identify", "study", "--coupled-presets", "remus100_prestero", "--degrees",
                 "45", "--no-progress", "--out", str(tmp_path)]) == 0
    d = tmp_path / "identify"
    data = json.loads((d / "identify_study.json").read_text())
    rows = data["rows"]
    assert len(rows) == 9 and data["turns_deg"] == [45.0] and data["failures"] == []
    assert len((d / "identify_study.jsonl").read_text().splitlines()) == 9
    v = Vehicle.preset("remus100_prestero")
    tstar = solve_min_time_turn(v, math.radians(45)).duration
    assert data["optimum"]["remus100_prestero"]["45.0"] == pytest.approx(tstar, rel=1e-8)
    red = next(r for r in rows if r["excitation"] == "reduction: steady-turn")
    T = plan(v.reduce("steady-turn", input="rudder"), 0.0, math.radians(45)).duration
    assert red["ratios"]["45"] == pytest.approx(T / tstar, rel=1e-8)
    # the coupled fit's row: the fitted vehicle's own T* against the truth's, within 3 % (its
    # propagated standard deviation at 45 deg is about 0.3 %, tests/test_identify_vehicle.py)
    cf = rows[-1]
    assert cf["excitation"].startswith("coupled fit") and cf["success"], cf["message"]
    assert abs(cf["ratios"]["45"] - 1.0) < 0.03
    assert data["best"]["remus100_prestero"] != cf["excitation"]
    assert (d / "identify_study.png").stat().st_size > 10_000
    assert "best excitation for planning" in capsys.readouterr().out
