"""``tot-bench autopilot`` (benchmarks/commands/autopilot.py, benchmarks/autopilot.py): outputs,
checks, Ctrl-C, usage errors, the part of the default suite. The SIGINT subprocess test is in
tests/test_cli.py."""

from __future__ import annotations

import csv
import json

import pytest

import benchmarks.autopilot as bench
from benchmarks.cli import main
from benchmarks.report import SuitePart

PAPER_ONLY = ["autopilot", "--quick", "--coupled-presets", "none", "--degrees", "45",
              "--no-progress"]


def test_quick_paper_run_writes_rows_and_checks(tmp_path, capsys):
    code = main(PAPER_ONLY + ["--no-figures", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    d = tmp_path / "autopilot"
    rows = list(csv.DictReader((d / "autopilot.csv").open()))
    assert len(rows) == 3 * len(bench.CONTROLLERS)  # 3 paper plants x 4 controllers
    data = json.loads((d / "autopilot.json").read_text())
    assert len(data["rows"]) == len(rows) and data["meta"]["environment"]["casadi"]
    assert len((d / "autopilot.jsonl").read_text().splitlines()) == len(rows)
    ap = [r for r in rows if r["controller"] == "autopilot"]
    smc = {r["plant"]: float(r["arrival_s"]) for r in rows if r["controller"] == "SMC plan"}
    for r in ap:  # the numbers behind the printed check
        assert float(r["arrival_s"]) <= smc[r["plant"]]
        assert float(r["t_star_s"]) > 0.0 and float(r["ratio"]) == pytest.approx(
            float(r["arrival_s"]) / float(r["t_star_s"]))
    # every plant run has its criteria, listed per plant (issue 20, defect 10)
    for plant in ("paper time-varying", "paper alpha+ a- b-", "paper alpha- a+ b+"):
        assert f"checks of {plant}:" in out
        for crit in bench.PAPER_CRITERIA:
            assert f"check PASS: {crit}" in out
    rep = (d / "report.md").read_text()
    assert "## Checks, per plant" in rep and "- paper time-varying: the autopilot arrives" in rep
    assert "Every check listed above passed." in rep
    assert code == 0


def test_a_check_that_cannot_be_evaluated_fails(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "_checks",
                        lambda rows: [("plant x", "the thing holds", None, "no T*")])
    assert main(PAPER_ONLY + ["--no-figures", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "check not evaluated: the thing holds: no T*" in out
    rep = (tmp_path / "autopilot" / "report.md").read_text()
    assert "FAIL: plant x: the thing holds: no T* (not evaluated)" in rep


def _row(plant, group, turn, controller, arrival, t_star, overshoot=0.0, hold=0.1,
         model="a model identified from one zig-zag log"):
    return bench.Row(plant=plant, plant_group=group, turn_deg=turn, controller=controller,
                     model=model, t_star_s=t_star, t_star_source="", command_units="deg",
                     sample_time_s=0.02, plan_derating=float("nan"), arrival_s=arrival,
                     ratio=arrival / t_star, overshoot_deg=overshoot, hold_variation=hold,
                     peak_command=1.0, settling_s=arrival, settling_ratio=arrival / t_star,
                     hold_rudder_variation=hold, notes="")


def test_every_coupled_plant_has_the_criteria_not_remus_only():
    """The checks covered REMUS only: the NPS AUV overshot 1.57 deg with a 1.04 deg/s hold
    variation and the run said "every check passed". Any coupled plant (a preset or a file)
    is held to the coupled criteria; each check names its plant."""
    rows = [_row("npsauv_healey", "npsauv_healey", 90.0, "autopilot", 20.8, 28.9, 0.08, 1.04),
            _row("npsauv_healey", "npsauv_healey", 180.0, "autopilot", 45.2, 51.1, 1.57, 0.9),
            _row("my_auv", "my_auv", 10.0, "autopilot", 2.0, 1.0, 0.1, 0.2)]
    checks = bench._checks(rows)
    by = {(p, c.split(" (")[0]): (ok, n) for p, c, ok, n in checks}
    assert {p for p, *_ in checks} == {"npsauv_healey", "my_auv"}
    assert len(checks) == 2 * len(bench.COUPLED_CRITERIA)
    assert by[("npsauv_healey", "overshoot <= 1 deg")] == (False, "largest 1.570 deg (180 deg "
                                                                   "turn)")
    assert by[("npsauv_healey", "rudder variation in the hold < 1 deg/s")][0] is False
    assert by[("npsauv_healey", "the autopilot settles")][0] is True
    # a 10 deg turn only: the settling criterion does not apply; the others do
    assert by[("my_auv", "the autopilot settles")] == (
        True, "not applicable: no turn of 45 deg or more")
    assert by[("my_auv", "overshoot <= 1 deg")][0] is True


def test_a_plant_whose_numbers_are_missing_is_not_evaluated():
    nan = float("nan")
    rows = [_row("v", "v", 90.0, "autopilot", nan, 10.0, nan, nan)]
    assert all(ok is None for _, _, ok, _ in bench._checks(rows))


def test_ctrl_c_keeps_finished_rows_and_exits_130(tmp_path, monkeypatch, capsys):
    real = bench._run_case
    calls = {"n": 0}

    def interrupting(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(bench, "_run_case", interrupting)
    assert main(PAPER_ONLY + ["--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted: 2 finished simulation(s) are kept in" in err
    d = tmp_path / "autopilot"
    rows = [json.loads(x) for x in (d / "autopilot.jsonl").read_text().splitlines()]
    assert [r["controller"] for r in rows] == ["autopilot", "SMC plan"]
    assert sorted(p.name for p in d.iterdir()) == ["autopilot.jsonl"]  # nothing after Ctrl-C


@pytest.mark.parametrize("argv, needle", [
    (["--degrees", "0"], "--degrees"), (["--degrees", "x"], "--degrees"),
    (["--degrees", "400"], "(0, 360]"), (["--sample-time", "-1"], "--sample-time"),
    (["--band", "nan"], "--band"), (["--coupled-presets", "nope"], "unknown coupled preset"),
    (["--no-paper", "--coupled-presets", "none", "--no-truths"], "nothing to simulate"),
    (["--sample-time", "5"], "(0, 1] s"), (["--sample-time", "1e9"], "--sample-time"),
    (["--band", "100"], "half the smallest turn"), (["--band", "1e6"], "(0, 180)"),
    (["--out", ""], "empty folder name")])
def test_usage_errors_are_one_line_exit_2(argv, needle, tmp_path, capsys):
    assert main(["autopilot", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tot-bench autopilot: error:"), err
    assert needle in err[0]


def test_settings_of_the_options():
    from benchmarks.cli import build_parser
    from benchmarks.commands.autopilot import settings_of

    p = build_parser()
    quick = settings_of(p.parse_args(["autopilot", "--quick"]))
    assert list(quick.coupled) == ["remus100_prestero"] and quick.turns == bench.QUICK_TURNS
    assert quick.quick and quick.paper
    full = settings_of(p.parse_args(["autopilot", "--coupled-presets", "all",
                                     "--degrees", "30,60"]))
    assert set(full.coupled) == {"remus100_prestero", "npsauv_healey"}
    assert full.turns == (30.0, 60.0) and not full.quick
    assert quick.truths == () and full.truths == bench.TRUTH_PLANTS  # the full run only
    assert settings_of(p.parse_args(["autopilot", "--no-truths"])).truths == ()
    assert settings_of(p.parse_args(["autopilot", "--coupled-presets", "none"])).coupled == {}


def test_python_m_is_the_subcommand(capsys):
    assert bench.main(["--band", "nan"]) == 2
    assert capsys.readouterr().err.startswith("tot-bench autopilot: error:")


def test_the_default_suite_counts_the_autopilot_part(tmp_path, monkeypatch, capsys):
    def part(out, console, command, progress=True):
        return SuitePart("autopilot", checks=("lands",), failures=("REMUS: late",))

    monkeypatch.setattr(bench, "default_suite_part", part)
    argv = ["compare", "--presets", "paper", "--label", "5D+", "--N", "25", "--with-autopilot",
            "--no-figures", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 1
    rep = (tmp_path / "report.md").read_text()
    assert "- autopilot: lands" in rep and "FAIL: autopilot: REMUS: late" in rep


def test_a_diverging_closed_loop_is_a_failed_row_not_a_traceback(tmp_path, monkeypatch, capsys):
    """A simulation that blows up (DivergenceError) is recorded with the reason and fails the
    checks (exit 1); the run goes on and prints no traceback."""
    import tot_control
    from tot_closedform.errors import DivergenceError

    def diverging(*args, **kwargs):
        raise DivergenceError("the simulation diverged at t = 4 s (test)")

    monkeypatch.setattr(tot_control, "simulate", diverging)
    assert main(PAPER_ONLY + ["--no-figures", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    rows = [json.loads(x) for x in
            (tmp_path / "autopilot" / "autopilot.jsonl").read_text().splitlines()]
    assert rows and all("diverged: the simulation diverged" in r["notes"] for r in rows)


def test_mpc_rows_are_held_to_issue_19s_criteria_behind_its_fin_only():
    """The MPC's rows behind the 0.1 s, 30 deg/s fin against issue 19's acceptance, each
    criterion over every turn: a 99th percentile of 15.7 ms, one fallback and a row without a
    settling fail with their numbers; on another fin the same rows are not checked."""
    import dataclasses

    fin = bench.fin_label("remus100_prestero", 0.1, 30.0, -1)
    other = bench.fin_label("remus100_prestero", 0.3, None, -1)
    nan = float("nan")

    def mpc(group, turn, settle, p99, fallbacks):
        r = _row(group, group, turn, "MPC", 0.8 * settle, settle / 1.004, 0.14, 0.5)
        return dataclasses.replace(r, settling_s=settle, settling_ratio=1.004 if settle == settle
                                   else nan, median_ms=1.9, p99_ms=p99, max_ms=20.0,
                                   warm_up_ms=70.0, fallbacks=fallbacks, calls=500)

    rows = []
    for g in (fin, other):
        rows += [_row(g, g, 45.0, "autopilot", 4.5, 5.27), _row(g, g, 90.0, "autopilot", 8.0,
                                                                 8.72),
                 mpc(g, 45.0, 5.29, 4.95, 0), mpc(g, 90.0, 8.71, 15.7, 1)]
    checks = bench._checks(rows)
    mine = {c: (ok, n) for p, c, ok, n in checks if p == fin}
    assert [c for p, c, *_ in checks if p == other] == list(bench.COUPLED_CRITERIA)
    crit = {c[0]: c for c in bench.MPC_CRITERIA}
    assert set(crit) <= set(mine)
    assert mine["the MPC's 99th percentile time per call <= 15 ms"] == (
        False, "largest 15.700 (90 deg turn); over: 90 deg: 15.700")
    assert mine["the MPC never falls back to the PTOS command"][0] is False
    assert mine["the MPC's median time per call <= 5 ms"][0] is True
    assert mine["the MPC settles (0.05 deg, 0.05 deg/s) within 1.05 T*"][0] is True
    rows[2] = dataclasses.replace(rows[2], settling_s=nan, settling_ratio=nan, arrival_s=nan)
    mine = {c: (ok, n) for p, c, ok, n in bench._checks(rows) if p == fin}
    assert mine["the MPC arrives within the band and stays"] == (
        False, "not within the band at the end: 45 deg")
    assert mine["the MPC settles (0.05 deg, 0.05 deg/s) within 1.05 T*"][0] is None


@pytest.mark.parametrize("argv", [["--mpc", "--matrix"], ["--mpc", "--no-mpc"],
                                  ["--mpc", "--coupled-presets", "none"]])
def test_mpc_usage_errors(argv, capsys):
    from benchmarks.cli import main

    assert main(["autopilot", *argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err


def test_mpc_mode_is_the_run_behind_issue_19s_fin():
    from benchmarks.cli import build_parser
    from benchmarks.commands.autopilot import mpc_settings_of

    cfg = mpc_settings_of(build_parser().parse_args(["autopilot", "--mpc", "--quick"]))
    assert not cfg.paper and cfg.fins == () and cfg.mpc is True
    assert cfg.turns == bench.QUICK_TURNS
    assert set(cfg.coupled) == {"remus100_prestero", "npsauv_healey"}
    for v in cfg.coupled.values():
        a = v.actuator
        assert (a.time_constant, a.rate_limit, a.sign) == (0.1, pytest.approx(0.5235988), -1)


def test_mpc_rows_beside_the_other_controllers_with_a_figure_per_plant(tmp_path, monkeypatch,
                                                                      saved_figures):
    """`tot-bench autopilot`'s execute on REMUS with its ideal fin and behind issue 19's fin
    (0.1 s, 30 deg/s, sign -1), a 10 deg turn: MPC rows beside the autopilot, SMC and ST-SMC,
    finite timing columns for the MPC only, issue 19's checks where they apply (behind that
    fin), one figure per plant with the MPC's trace; the MPC's settling against the plant's
    own optimum solved here (tot_numeric.solve_min_time_turn with the -1 sign, not the
    bench's +1). The solver is CasADi's virtual machine with a 0.3 s budget (no minute-long
    first compile; the plan's quality not tied to the machine's load): the times per call
    against the 20 ms period are the benchmark's, not asserted here. The autopilot's model
    behind the fin is fitted from the log with its actual rudder angle."""
    import functools
    import io
    import math

    from rich.console import Console

    from benchmarks import autopilot_matrix
    from tot_closedform import Actuator
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    monkeypatch.setattr(bench, "HOLD", 3.0)
    monkeypatch.setattr(bench, "MPC_OPTIONS", {"compile": False, "time_budget": 0.3})
    # the autopilot's model behind the fin from the log with the actual rudder angle (a yaw
    # fit of seconds; the command-only chain's coupled fit, a minute and more, is
    # test_autopilot_coupled's)
    monkeypatch.setattr(autopilot_matrix, "identified_model",
                        functools.partial(autopilot_matrix.identified_model, actual_rudder=True,
                                          log_settings={"duration": 30.0, "rate": 25.0}))
    figs = saved_figures
    veh = Vehicle.preset("remus100_prestero")
    cfg = bench.AutopilotRun(coupled={"remus100_prestero": veh}, turns=(10.0,), paper=False,
                             progress=False, fins=((0.1, 30.0, -1),))
    part = bench.execute(cfg, tmp_path, Console(file=io.StringIO(), width=200), "test")
    fin = bench.fin_label("remus100_prestero", 0.1, 30.0, -1)
    rows = list(csv.DictReader((tmp_path / "autopilot" / "autopilot.csv").open()))
    by = {(r["plant"], r["controller"]): r for r in rows}
    assert set(by) == {("remus100_prestero", k) for k in (*bench.CONTROLLERS, bench.MPC)} | {
        (fin, "autopilot"), (fin, bench.MPC)}
    for (_, kind), r in by.items():
        timing = [r[k] for k in ("median_ms", "p99_ms", "max_ms", "warm_up_ms")]
        if kind == bench.MPC:
            assert all(0.0 < float(x) < 1e3 for x in timing), timing
            assert int(r["calls"]) > 200 and int(r["fallbacks"]) == 0
            assert float(r["median_ms"]) <= float(r["p99_ms"]) <= float(r["max_ms"])
            assert "coupled vehicle itself" in r["model"]
        else:  # the other controllers' timing columns are empty
            assert all(math.isnan(float(x)) for x in timing) and r["fallbacks"] == ""
    # the MPC's settling against the actuator-aware optimum of the plant itself
    psi3 = math.radians(10.0)
    fv = veh.replace(actuator=Actuator(sign=-1, time_constant=0.1, rate_limit=math.radians(30)))
    T = solve_min_time_turn(fv, psi3, terminal="straight")
    T_h = solve_min_time_turn(fv, psi3, terminal="heading")  # r = 0 only: a lower bound
    assert T.success and T_h.success
    m = by[(fin, bench.MPC)]
    assert float(m["t_star_s"]) == pytest.approx(T.duration, rel=1e-6)
    settle = float(m["settling_s"])
    assert settle >= 0.95 * T_h.duration  # no settling well before the r = 0 optimum
    assert 0.95 * T.duration <= settle <= 1.05 * T.duration  # measured 0.984 T* (2.67 s)
    assert float(m["overshoot_deg"]) <= 0.5
    # issue 19's checks behind its fin only; those that do not hang on the machine's speed pass
    checks = {c for c in part.checks}
    fails = " ".join(part.failures)
    for what, *_ in bench.MPC_CRITERIA:
        assert f"{fin}: {what}" in checks
        assert f"remus100_prestero: {what}" not in checks
    for what in ("arrives within the band", "settles", "overshoots", "never falls back"):
        assert f"{fin}: the MPC {what}" not in fails
    # one figure per plant, the MPC's trace in it, a unit on every axis
    assert len(part.figures) == len(figs) == 2 and all(p.exists() for p in part.figures)
    for fig in figs:
        heading = fig.axes[0]
        assert bench.MPC in [ln.get_label() for ln in heading.get_lines()]
        for ax in fig.axes:
            if ax.axison and ax.get_xlabel():
                assert "(" in ax.get_xlabel() and "(" in ax.get_ylabel(), ax.get_ylabel()
        assert sum(1 for ax in fig.axes if ax.get_ylabel()) >= 6


def test_the_truths_group_rows_against_the_truths_own_optimum(tmp_path, monkeypatch,
                                                              saved_figures):
    """The stalling-fin REMUS tot did not write (benchmarks.truths), a 45 deg turn, in `tot-bench
    autopilot`'s execute: the autopilot on the yaw model fitted from its command-only zig-zag log
    (SMC and ST-SMC too) and the MPC on the vehicle fit_vehicle fits from a zig-zag and a turn log,
    both flown on the truth itself; their settling over the truth's own T*, solved here again by
    collocation on the truth's own equations (refined by shooting, verified by DOP853); the MPC
    within issue 19's 1.10 T* on the truths, the autopilot within the coupled 1.15 T*; the truth's
    checks, one figure. The MPC on CasADi's virtual machine with a 0.3 s budget (no compile; the
    plan's quality not tied to the machine's load)."""
    import io
    import math

    from rich.console import Console

    from benchmarks.truths import min_time_turn, truth

    monkeypatch.setattr(bench, "HOLD", 3.0)
    monkeypatch.setattr(bench, "MPC_OPTIONS", {"compile": False, "time_budget": 0.3})
    cfg = bench.AutopilotRun(coupled={}, turns=(45.0,), paper=False, progress=False, fins=(),
                             truths=("stalling_remus",))
    part = bench.execute(cfg, tmp_path, Console(file=io.StringIO(), width=200), "test")
    label = bench.truth_label("stalling_remus")
    rows = list(csv.DictReader((tmp_path / "autopilot" / "autopilot.csv").open()))
    by = {r["controller"]: r for r in rows}
    assert set(by) == {*bench.CONTROLLERS, bench.MPC} and {r["plant"] for r in rows} == {label}
    opt = min_time_turn(truth("stalling_remus"), math.radians(45.0))
    assert opt.success, opt.message
    for r in by.values():
        assert float(r["t_star_s"]) == pytest.approx(opt.duration, rel=1e-9)
        assert float(r["overshoot_deg"]) <= 1.0
    for kind in ("autopilot", bench.MPC):
        r = by[kind]
        assert float(r["settling_ratio"]) == pytest.approx(
            float(r["settling_s"]) / opt.duration, rel=1e-12)
    for kind in ("SMC plan", "ST-SMC plan", "SMC step"):  # no settling before the optimum
        assert not float(by[kind]["settling_s"]) <= opt.duration  # (nan: not in this 3 s hold)
    mpc, ap = by[bench.MPC], by["autopilot"]
    assert "fit_vehicle" in mpc["model"] and "identified" in ap["model"]
    assert 0.9 <= float(mpc["settling_ratio"]) <= 1.10, mpc  # measured 0.958 (5.59 s)
    assert 0.9 <= float(ap["settling_ratio"]) <= 1.15, ap  # measured 0.957
    assert int(mpc["calls"]) > 200 and int(mpc["fallbacks"]) == 0
    checks = set(part.checks)
    for what, *_ in bench.TRUTH_MPC_CRITERIA:
        assert f"{label}: {what}" in checks
        assert f"{label}: {what}" not in " ".join(part.failures)
    assert not any("median time" in c for c in checks)  # issue 19's fin criteria: not here
    for what in bench.COUPLED_CRITERIA:  # the autopilot's, as on every coupled plant
        assert f"{label}: {what}" in checks
    fails = " ".join(part.failures)
    assert "settles" not in fails and "overshoot" not in fails
    # (the 3 s hold here is mostly the arrival's tail: the hold checks are the full run's)
    assert len(part.figures) == len(saved_figures) == 1
    assert bench.MPC in [ln.get_label() for ln in saved_figures[0].axes[0].get_lines()]


def test_the_truths_without_scipy_are_a_usage_error(tmp_path, monkeypatch, capsys):
    """The truths' T* is verified by DOP853 of scipy (a test dependency): without it the full
    run is a one-line usage error naming --no-truths, before anything is simulated."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "scipy" else real(name, *a))
    assert main(["autopilot", "--no-paper", "--no-progress", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--no-truths" in err[0] and "scipy" in err[0], err
    assert not (tmp_path / "autopilot").exists()
