"""``tot-bench errata`` (benchmarks/errata.py): its CVODES integration against scipy's DOP853,
and the truthfulness of every row, column, axis and exit status of its report."""

from __future__ import annotations

import csv
import dataclasses
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import integrate_phases
from scipy.integrate import solve_ivp

import benchmarks.errata as BE
import tot_closedform.paper as P
from benchmarks.cli import main
from tot_closedform import YawModel
from tot_closedform.dynamics import yaw_acceleration

PAPER = YawModel.paper()
R_INF = PAPER.terminal_rate_max


def _dop853_until(model, r0, u, r_stop, t_max=60.0):
    """(time, heading change) from ``r0`` until ``r = r_stop`` under ``u``; inf if never."""
    def rhs(_t, y):
        return [y[1], yaw_acceleration(y[1], u, model.a, model.b, model.alpha)]

    def ev(_t, y):
        return y[1] - r_stop

    ev.terminal = True
    sol = solve_ivp(rhs, (0.0, t_max), [0.0, r0], method="DOP853", rtol=1e-12, atol=1e-12,
                    events=ev)
    if not len(sol.t_events[0]):
        return math.inf, math.inf
    return float(sol.t_events[0][0]), float(sol.y_events[0][0][0])


@pytest.fixture(scope="module")
def rows():
    return BE.evaluate_errata()


def _rows(rows, key):
    return [r for r in rows if r.key == key]


# ------------------------------------------------------------------------- the integrators
def test_integrate_arc_matches_dop853():
    ref = P.Reference(t0=0.5, psi0=0.2, r0=0.3, torque=PAPER.u_max)
    t = np.linspace(0.5, 3.5, 31)
    got = BE.integrate_arc(PAPER, ref, t)
    phase = SimpleNamespace(t_start=0.5, t_end=3.5, u=PAPER.u_max)
    _, states = integrate_phases(PAPER, 0.2, 0.3, [phase], t_eval=t)
    psi, r = np.array([states[float(x)] for x in t]).T
    assert np.max(np.abs(got["psi"] - psi)) < 1e-9
    assert np.max(np.abs(got["r"] - r)) < 1e-9
    assert np.max(np.abs(got["rdot"] - PAPER.f(r, PAPER.u_max))) < 1e-9
    with pytest.raises(ValueError):
        BE.integrate_arc(PAPER, ref, np.array([0.4]))  # before the arc's start


@pytest.mark.parametrize("r0, r_stop, u", [(0.0, 0.9 * R_INF, PAPER.u_max),
                                           (0.8 * R_INF, 0.1, PAPER.u_min),
                                           (0.0, -0.7, PAPER.u_min)],
                         ids=["accelerate", "brake", "negative"])
def test_arc_to_rate_matches_dop853(r0, r_stop, u):
    T, dpsi = BE.arc_to_rate(PAPER, r0, r_stop, u)
    T_ref, d_ref = _dop853_until(PAPER, r0, u, r_stop)
    assert abs(T - T_ref) < 1e-8 and abs(dpsi - d_ref) < 1e-8


def test_arc_to_rate_never_reached():
    # the terminal rate: r' = 0 there, the time integral diverges
    assert BE.arc_to_rate(PAPER, 0.0, R_INF, PAPER.u_max) == (math.inf, math.inf)
    # braking cannot raise the rate; beyond the terminal rate it is never reached either
    assert BE.arc_to_rate(PAPER, 0.5, 0.9, PAPER.u_min)[0] == math.inf
    assert BE.arc_to_rate(PAPER, 0.0, 1.1 * R_INF, PAPER.u_max)[0] == math.inf
    # ... while just below it the time is finite: DOP853's event time (only as good as
    # atol / r', so not at 1e-6 of r_inf) and eq. 23 (corrected, exact) agree
    for k in (2, 4, 6):
        r = (1 - 10.0 ** -k) * R_INF
        T = BE.arc_to_rate(PAPER, 0.0, r, PAPER.u_max)[0]
        if k < 6:
            assert T == pytest.approx(_dop853_until(PAPER, 0.0, PAPER.u_max, r)[0], abs=1e-7)
        assert T == pytest.approx(P.t1_star(PAPER, r), abs=1e-7)


# ------------------------------------------------------------------------------ the rows
def test_every_number_changing_erratum_has_rows_and_the_corrected_forms_agree(rows):
    numeric = [e.key for e in P.ERRATA if e.changes_numbers]
    assert {r.key for r in rows if r.quantity not in ("(notation)", "(not applicable)")} == \
        set(numeric)
    for r in rows:
        if r.quantity == "(notation)":
            assert r.corrected_ok is None and "no number changes" in r.verdict
            continue
        assert r.corrected_ok is True, r.key
        assert r.printed_wrong is True, r.key  # every printed form misses on its arc
        assert r.verdict.startswith("corrected = integrated; printed wrong")


def test_cruise_torque_row_is_truthful(rows):
    """Issue 9 item 11: printed = corrected = integrated = 1.15905 yet "printed wrong". The
    printed claim is the torque 0; the row's printed value is what that torque gives."""
    (r,) = _rows(rows, "cruise-torque")
    c = r.case
    phase = SimpleNamespace(t_start=c.x[0], t_end=c.x[-1], u=0.0)
    _, states = integrate_phases(PAPER, c.reference[0].psi0, 0.9 * R_INF, [phase],
                                 t_eval=[c.x[-1]])
    r_zero = states[float(c.x[-1])][1]
    assert r.printed == pytest.approx(r_zero, abs=1e-9)  # DOP853 under torque 0
    assert r.integrated_printed_claim == pytest.approx(r_zero, abs=1e-9)  # CVODES, same
    assert r.corrected == pytest.approx(0.9 * R_INF, rel=1e-15)
    assert r.integrated == pytest.approx(0.9 * R_INF, abs=1e-9)  # the holding torque holds it
    assert r.printed < 0.1 * r.corrected
    assert r.printed_is_its_claim is True and r.printed_wrong is True
    assert r.printed_miss.endswith("rad/s (max over 41 times)")


def test_cruise_rate_rows_explain_the_infinity(rows):
    for r in _rows(rows, "13-15/A9"):
        assert r.printed == math.inf and r.integrated_printed_claim == math.inf
        assert math.isfinite(r.corrected) and r.corrected_ok
        assert "logarithmic divergence" in r.printed_miss
        steps = [float(x) for x in re.findall(r"after ([^ ]+), ([^ ]+), ([^ ]+) ",
                                              r.printed_miss)[0]]
        # the closed form (eq. 23, 25, corrected) 1e-2, 1e-4, 1e-6 short of r_inf
        fn = P.t1_star if r.quantity == "duration" else P.psi1_star
        exact = [fn(PAPER, (1 - 10.0 ** -k) * R_INF) for k in (2, 4, 6)]
        assert steps == pytest.approx(exact, rel=1e-5)  # printed to 6 digits
        # and the step per factor 1e-2 tends to ln(100)/sqrt(Delta1) (times r_inf for psi)
        per = 2 * math.log(10) / math.sqrt(P.delta1(PAPER)) * (
            1.0 if r.quantity == "duration" else R_INF)
        assert steps[2] - steps[1] == pytest.approx(per, rel=1e-3)


def test_long_move_rows_say_what_the_miss_is(rows):
    threshold, verdicts = _rows(rows, "long-move")
    assert threshold.quantity == "threshold" and threshold.unit == "rad"
    assert threshold.printed - threshold.corrected == pytest.approx(-1.0, abs=1e-12)  # psi0
    assert threshold.integrated == pytest.approx(threshold.corrected, abs=1e-8)
    assert threshold.printed_miss == "1 rad"
    D = _dop853_until(PAPER, 0.0, PAPER.u_max, 0.9 * R_INF)[1] + \
        _dop853_until(PAPER, 0.9 * R_INF, PAPER.u_min, 0.0)[1]
    x = verdicts.case.x
    wrong = int(np.sum((x > -1.0 + D) != verdicts.case.printed.astype(bool)))
    assert wrong > 0
    assert verdicts.printed_miss.startswith(f"wrong verdict for {wrong} of {x.size} targets")
    assert verdicts.integrated == float(np.sum(x > -1.0 + D))  # number of long moves
    assert verdicts.compared.endswith("number of long moves")


def test_undefined_printed_forms_say_so(rows):
    for key in ("3.3", "27-30,33"):
        for r in _rows(rows, key):
            assert r.printed_miss.startswith("undefined (NaN)")
            assert math.isnan(r.printed)


def test_table_cells_have_no_unexplained_dash(rows):
    cells = [c for r in rows for c in BE._cells(r)]
    assert "-" not in cells and "" not in cells
    assert "n/a" in cells and "n/a: not applicable" in BE.LEGEND
    md = "\n".join(BE.markdown_table(rows))
    assert "What was checked" in md and BE.LEGEND in md
    lines = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len(lines) == len(rows) + 2  # header, rule, one line per row
    for ln in lines:  # every line has the columns' cells: no unescaped "|" inside a cell
        assert len(re.split(r"(?<!\\)\|", ln)) == len(BE._COLUMNS) + 2, ln


def test_figure_axes_have_units(rows):
    fig = BE.errata_figure(rows)
    shown = [ax for ax in fig.axes if ax.axison]
    assert len(shown) == sum(r.quantity in ("psi", "r", "rdot", "long_move") for r in rows)
    for ax in shown:
        assert re.search(r"\(.+\)", ax.get_ylabel()), ax.get_title()
        assert re.search(r"\((s|rad)\)", ax.get_xlabel()), ax.get_title()


def test_other_vehicle_moves_the_bound_and_still_agrees():
    from tot_closedform import load_vehicle

    rows = BE.evaluate_errata(load_vehicle("remus100_prestero"))
    assert all(r.corrected_ok for r in rows if r.quantity != "(notation)")
    assert any("u_min=" in r.vehicle for r in rows)  # a braking case reached by moving u_min


# ------------------------------------------------------------------------------- the CLI
def test_errata_command_writes_a_truthful_report(tmp_path):
    out = tmp_path / "err"
    assert main(["errata", "--out", str(out)]) == 0
    with open(out / "errata.csv", newline="") as fh:
        recs = list(csv.DictReader(fh))
    byk = {(r["key"], r["quantity"]): r for r in recs}
    assert byk[("cruise-torque", "r")]["printed_wrong"] == "True"
    assert float(byk[("cruise-torque", "r")]["printed"]) < 0.1  # what torque 0 gives
    report = (out / "report.md").read_text()
    assert "What was checked" in report and "errata.png" in report
    assert "FAIL" not in report


def test_errata_command_fails_when_a_corrected_form_disagrees(tmp_path, monkeypatch):
    e = next(e for e in P.ERRATA if e.key == "10/A4")
    broken = dataclasses.replace(e, cases=tuple(dataclasses.replace(c, corrected=c.printed)
                                                for c in e.cases))
    monkeypatch.setattr(BE, "ERRATA", tuple(broken if x is e else x for x in P.ERRATA))
    out = tmp_path / "bad"
    assert main(["errata", "--out", str(out)]) == 1
    assert "FAIL: erratum 10/A4 (r): corrected form disagrees" in (out / "report.md").read_text()


def test_errata_command_never_succeeds_having_checked_nothing(tmp_path):
    """A vehicle with a = 0: the paper's forms divide by a, no erratum applies."""
    veh = tmp_path / "linear.toml"
    veh.write_text('name = "linear"\n[model]\na = 0.0\nb = -1.0\nalpha = 1.0\n'
                   'u_max = 1.0\nu_min = -1.0\n')
    out = tmp_path / "lin"
    assert main(["errata", "--vehicle", str(veh), "--out", str(out)]) == 1
    report = (out / "report.md").read_text()
    assert "FAIL: no erratum applies to this vehicle: nothing was checked" in report
    assert "not applicable to this vehicle" in report
