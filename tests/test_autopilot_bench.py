"""benchmarks.autopilot (``tot-bench autopilot``): outputs, checks, Ctrl-C."""

from __future__ import annotations

import csv
import json

import pytest

import benchmarks.autopilot as bench


def test_quick_paper_run_writes_rows_and_checks(tmp_path, capsys):
    code = bench.main(["--quick", "--coupled-presets", "none", "--degrees", "45", "--no-figures",
                       "--no-progress", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "autopilot" / "autopilot.csv").open()))
    assert len(rows) == 3 * len(bench.CONTROLLERS)  # 3 paper plants x 4 controllers
    data = json.loads((tmp_path / "autopilot" / "autopilot.json").read_text())
    assert data["meta"]["interrupted"] is False and len(data["rows"]) == len(rows)
    ap = [r for r in rows if r["controller"] == "autopilot"]
    smc = {r["plant"]: float(r["arrival_s"]) for r in rows if r["controller"] == "SMC plan"}
    for r in ap:  # the numbers behind the printed check
        assert float(r["arrival_s"]) <= smc[r["plant"]]
        assert float(r["t_star_s"]) > 0.0 and float(r["ratio"]) == pytest.approx(
            float(r["arrival_s"]) / float(r["t_star_s"]))
    assert "check PASS: paper corners" in out
    assert code == 0


def test_ctrl_c_keeps_finished_rows_and_exits_130(tmp_path, monkeypatch):
    real = bench._run_case
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(bench, "_run_case", flaky)
    code = bench.main(["--quick", "--coupled-presets", "none", "--degrees", "45", "--no-progress",
                       "--out", str(tmp_path)])
    assert code == 130
    rows = list(csv.DictReader((tmp_path / "autopilot" / "autopilot.csv").open()))
    assert len(rows) == 2
    data = json.loads((tmp_path / "autopilot" / "autopilot.json").read_text())
    assert data["meta"]["interrupted"] is True
    assert not (tmp_path / "autopilot" / "autopilot_paper.png").exists()


@pytest.mark.parametrize("argv", [["--degrees", "0"], ["--degrees", "x"], ["--degrees", "400"],
                                  ["--sample-time", "-1"], ["--band", "nan"]])
def test_usage_errors_exit_2(argv, tmp_path):
    with pytest.raises(SystemExit) as e:
        bench.main([*argv, "--out", str(tmp_path)])
    assert e.value.code == 2


def test_unknown_coupled_preset_is_a_usage_error(tmp_path):
    assert bench.main(["--coupled-presets", "nope", "--no-paper", "--out", str(tmp_path)]) == 2


def test_register_adds_the_subcommand():
    import argparse

    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="command")
    bench.register(sub, object())
    args = ap.parse_args(["autopilot", "--quick", "--no-figures"])
    assert args.func is bench.run and args.quick and args.degrees is None
