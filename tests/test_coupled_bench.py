"""Tests of ``tot-bench coupled`` (benchmarks/commands/coupled.py, benchmarks/coupled.py):
outputs, their numbers against the solvers called directly, Ctrl-C, usage errors, the part of
the default suite. The SIGINT subprocess test is in tests/test_cli.py."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

import benchmarks.coupled as bench
from benchmarks.cli import DEFAULT_SUITE, main
from benchmarks.report import SuitePart
from tot_closedform import plan
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

ARGS = ["coupled", "--coupled-presets", "remus100_prestero", "--degrees", "20,60",
        "--rudder-rates", "none", "--figure-degrees", "60", "--no-progress"]


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def test_outputs_and_numbers(tmp_path):
    assert main(ARGS + ["--out", str(tmp_path)]) == 0
    d = tmp_path / "coupled"
    for name in ("coupled.csv", "coupled.json", "coupled.jsonl",
                 "coupled_ratio.png", "report.md",
                 "coupled_trajectory_remus100_prestero_60.png",
                 "coupled_path_remus100_prestero_60.png"):
        assert (d / name).stat().st_size > 0, name
    # --rudder-rates none: no rate table, and the report claims no rate-limited check
    assert not (d / "coupled_rate.csv").exists()
    assert "rudder rate limit" not in (d / "report.md").read_text().split("## Checks")[1].split(
        "##")[0]
    rows = _csv(d / "coupled.csv")
    assert [float(r["dpsi_deg"]) for r in rows] == [20.0, 60.0]
    veh = Vehicle.preset("remus100_prestero")
    r = rows[1]
    ref = solve_min_time_turn(veh, math.radians(60))
    assert float(r["T_star_s"]) == pytest.approx(ref.duration, rel=1e-8)
    assert r["structure"] == " ".join(ref.structure)
    assert json.loads(r["switch_times_s"]) == pytest.approx(list(ref.switch_times), rel=1e-6)
    tf = plan(veh.reduce("frozen-sway", input="rudder"), 0.0, math.radians(60)).duration
    assert float(r["T_frozen_sway_s"]) == pytest.approx(tf, rel=1e-12)
    assert float(r["ratio_frozen_sway"]) == pytest.approx(tf / ref.duration, rel=1e-8)
    meta = json.loads((d / "coupled.json").read_text())
    assert len(meta["rows"]) == 2 and "Pontryagin" in meta["checked"][0]
    assert meta["environment"]["casadi"] and meta["command"].startswith("tot-bench coupled")
    assert [x["key"] for x in _jsonl(d / "coupled.jsonl")] == ["remus100_prestero 20",
                                                               "remus100_prestero 60"]
    rep = (d / "report.md").read_text()
    assert "Every check listed above passed." in rep and "| remus100_prestero | 60 |" in rep
    assert "Not checked: global optimality" in rep


def test_an_unverified_optimum_fails_the_exit_status(tmp_path, monkeypatch, capsys):
    from dataclasses import replace

    import tot_numeric

    real = tot_numeric.solve_min_time_turn

    def failing(*a, **k):
        res = real(*a, **k)
        return replace(res, success=False, message="injected: not verified")

    monkeypatch.setattr(tot_numeric, "solve_min_time_turn", failing)
    assert main(ARGS + ["--degrees", "20", "--no-figures", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "20 deg: coupled optimum not verified: injected: not verified" in out
    rep = (tmp_path / "coupled" / "report.md").read_text()
    assert "FAIL: remus100_prestero 20 deg" in rep and "passed" not in rep


def test_ctrl_c_keeps_finished_rows_and_writes_nothing_else(tmp_path, monkeypatch, capsys):
    calls = {"n": 0}
    real = bench._open_loop

    def interrupting(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:  # the first row (two reductions) is done
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(bench, "_open_loop", interrupting)
    assert main(ARGS + ["--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted: 1 finished row(s) are kept in" in err and "coupled.jsonl" in err
    d = tmp_path / "coupled"
    (row,) = _jsonl(d / "coupled.jsonl")
    assert row["dpsi_deg"] == 20.0 and row["success"] is True
    assert sorted(p.name for p in d.iterdir()) == ["coupled.jsonl"]  # nothing after Ctrl-C


@pytest.mark.parametrize("bad, needle", [
    (["--degrees", "ten"], "--degrees"), (["--degrees", "-5"], "--degrees"),
    (["--degrees", "400"], "(0, 360]"), (["--rudder-rates", "0"], "--rudder-rates"),
    (["--figure-degrees", "x"], "--figure-degrees"),
    (["--coupled-presets", "nope"], "unknown coupled preset"),
    (["--coupled-vehicle", "missing.toml"], "does not exist"),
    (["--coupled-presets", "none"], "--coupled-presets")])
def test_usage_errors_are_one_line_exit_2(tmp_path, bad, needle, capsys):
    assert main(["coupled", "--out", str(tmp_path), "--no-progress"] + bad) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tot-bench coupled: error:"), err
    assert needle in err[0] and "Traceback" not in err[0]


def test_a_malformed_coupled_vehicle_file_is_a_usage_error(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text((Path(bench.__file__).parents[1] / "tot_vehicle" / "vehicles" /
                  "remus100_prestero.toml").read_text().replace("Iz = 3.45", "Iz = -3.45"))
    assert main(["coupled", "--coupled-vehicle", str(f), "--out", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "bad.toml" in line and "Iz" in line


def test_python_m_is_the_subcommand(tmp_path, capsys):
    assert bench.main(["--coupled-presets", "nope"]) == 2
    assert capsys.readouterr().err.startswith("tot-bench coupled: error:")


def test_the_default_suite_runs_and_counts_the_coupled_part(tmp_path, monkeypatch, capsys):
    """compare --with-coupled (as the default suite runs it): the part's failures fail the
    exit status, its checks and tables are in the suite's report.md."""
    assert "--with-coupled" in DEFAULT_SUITE and "--with-autopilot" in DEFAULT_SUITE
    seen = {}

    def part(out, console, command, progress=True):
        seen["args"] = (out, command, progress)
        rep = out / "coupled" / "report.md"
        rep.parent.mkdir(parents=True, exist_ok=True)
        rep.write_text("x")
        return SuitePart("coupled", checks=("optimum verified",),
                         failures=("npsauv 90 deg: injected",), report=rep,
                         summary=("| a table |",), wall_s=1.0)

    monkeypatch.setattr(bench, "default_suite_part", part)
    argv = ["compare", "--presets", "paper", "--label", "5D+", "--N", "25", "--with-coupled",
            "--no-figures", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 1
    assert seen["args"] == (tmp_path, "tot-bench " + " ".join(argv), False)
    assert "coupled: npsauv 90 deg: injected" in capsys.readouterr().out
    rep = (tmp_path / "report.md").read_text()
    assert "- coupled: optimum verified" in rep and "FAIL: coupled: npsauv 90 deg" in rep
    assert "| a table |" in rep and "[coupled/report.md](coupled/report.md)" in rep
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["failures"] == ["coupled: npsauv 90 deg: injected"]


def test_ctrl_c_in_the_default_suite_part_says_what_is_kept(tmp_path, monkeypatch, capsys):
    from benchmarks.engine import append_jsonl, start_jsonl

    def part(out, console, command, progress=True):
        jl = start_jsonl(out / "coupled" / "coupled.jsonl")
        append_jsonl(jl, {"key": "v 10", "dpsi_deg": 10.0})
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "default_suite_part", part)
    argv = ["compare", "--presets", "paper", "--label", "5D+", "--N", "25", "--with-coupled",
            "--with-autopilot", "--no-figures", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "1 finished case(s) are kept in" in err and "compare.jsonl" in err
    assert "coupled: 1 finished row(s) are kept in" in err
    assert "autopilot" not in err  # it had not started
    assert not (tmp_path / "report.md").exists()


def test_user_text_is_printed_verbatim(tmp_path, capsys):
    src = (Path(bench.__file__).parents[1] / "tot_vehicle" / "vehicles" /
           "remus100_prestero.toml").read_text()
    f = tmp_path / "v[x].toml"
    f.write_text(src.replace('name = "remus100_prestero"', 'name = "[bold]evil[/] :smile:"'))
    assert main(["coupled", "--coupled-presets", "none", "--coupled-vehicle", str(f),
                 "--degrees", "30", "--rudder-rates", "none", "--no-figures", "--no-progress",
                 "--out", str(tmp_path / "o[/]")]) == 0
    out = capsys.readouterr().out
    assert "[bold]evil[/] :smile:: closed form vs coupled minimum-time turn" in out
    assert f"wrote {tmp_path / 'o[/]'}/coupled/report.md" in out
