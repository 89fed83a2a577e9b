"""Tests of the log format (tot_identify.load_log / write_log), the heading unwrapping, the
synthetic generators' options and the ``identify`` command (benchmarks/identify.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.identify import main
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
    out = tmp_path / "fitted.toml"
    rc = main([str(csv), "--out", str(out), "--u-max", "30", "--u-min", "-30",
               "--no-progress"])
    text = capsys.readouterr().out
    assert rc == 0, text
    m = load_vehicle(out)
    assert m.name == "fitted" and (m.u_max, m.u_min) == (30.0, -30.0)
    assert m.a == pytest.approx(PAPER.a, rel=0.1) and m.alpha == pytest.approx(PAPER.alpha,
                                                                               rel=0.01)
    assert str(csv) in out.read_text()  # the log is the source
    assert (tmp_path / "fitted_zz.png").stat().st_size > 10_000
    assert "alpha" in text and "success" in text


def test_cli_exit_statuses(tmp_path, capsys):
    assert main([]) == 2
    capsys.readouterr()
    assert main([str(tmp_path / "missing.csv"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "missing.csv" in err and len(err.strip().splitlines()) == 1  # one line
    assert main(["--study", "--speed"]) == 2
    assert main(["x.csv", "--r-weight", "heavy"]) == 2
    # a fit that is not a success (the anti-damping of an unstable vehicle): no TOML unless
    # --force, exit status 1
    from tot_vehicle import Vehicle

    v = Vehicle.preset("remus100_prestero")
    log = synthesize_log(v, ZigZag(v.delta_max, D(20)), 30.0, rate=10, noise_psi=D(0.1),
                         noise_r=D(0.05), seed=1, name="remus")
    csv = write_log(log, tmp_path / "remus.csv")
    out = tmp_path / "remus.toml"
    args = [str(csv), "--out", str(out), "--no-figures", "--no-progress",
            "--u-max", str(v.delta_max), "--u-min", str(-v.delta_max)]
    assert main(args) == 1 and not out.exists()
    assert "not written" in capsys.readouterr().out
    assert main(args + ["--force"]) == 1 and out.exists()
    m = load_vehicle(out)
    assert m.b == 0.0  # on its bound
    assert "MINUS" in out.read_text()  # the input-sign flip is recorded
