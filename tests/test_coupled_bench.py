"""Tests of ``tot-bench coupled`` (benchmarks/coupled.py): outputs, their numbers against the
solvers called directly, Ctrl-C, usage errors."""

from __future__ import annotations

import csv
import json
import math

import pytest

import benchmarks.coupled as bench
from tot_closedform import plan
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

ARGS = ["--coupled-presets", "remus100_prestero", "--degrees", "20,60", "--rates", "",
        "--figure-degrees", "60", "--no-progress"]


def test_outputs_and_numbers(tmp_path):
    assert bench.main(ARGS + ["--out", str(tmp_path)]) == 0
    for name in ("coupled.csv", "coupled_rate.csv", "coupled.json", "coupled_ratio.png",
                 "coupled_trajectory_remus100_prestero_60.png",
                 "coupled_path_remus100_prestero_60.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    with open(tmp_path / "coupled.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["dpsi_deg"]) for r in rows] == [20.0, 60.0]
    veh = Vehicle.preset("remus100_prestero")
    r = rows[1]
    ref = solve_min_time_turn(veh, math.radians(60))
    assert float(r["T_star_s"]) == pytest.approx(ref.duration, rel=1e-8)
    assert r["structure"] == "-".join(ref.structure)
    tf = plan(veh.reduce("frozen-sway", input="rudder"), 0.0, math.radians(60)).duration
    assert float(r["T_frozen_sway_s"]) == pytest.approx(tf, rel=1e-12)
    assert float(r["ratio_frozen_sway"]) == pytest.approx(tf / ref.duration, rel=1e-8)
    meta = json.loads((tmp_path / "coupled.json").read_text())
    assert meta["interrupted"] is False and len(meta["rows"]) == 2
    assert "Pontryagin" in meta["checked"]


def test_ctrl_c_keeps_finished_rows(tmp_path, monkeypatch):
    calls = {"n": 0}
    real = bench._open_loop

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:  # the first row (two reductions) is done
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(bench, "_open_loop", flaky)
    assert bench.main(ARGS + ["--out", str(tmp_path)]) == bench.EXIT_INTERRUPTED
    with open(tmp_path / "coupled.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1 and float(rows[0]["dpsi_deg"]) == 20.0
    assert json.loads((tmp_path / "coupled.json").read_text())["interrupted"] is True


@pytest.mark.parametrize("bad", [["--degrees", "ten"], ["--degrees", "-5"],
                                 ["--coupled-presets", "none"]])
def test_usage_errors_exit_2(tmp_path, bad, capsys):
    with pytest.raises(SystemExit) as info:
        bench.main(["--out", str(tmp_path), "--no-progress"] + bad)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tot-bench coupled: error:")


def test_register_adds_the_subcommand():
    import argparse

    ap = argparse.ArgumentParser()
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out")
    sub = ap.add_subparsers(dest="command")
    bench.register(sub, [common])
    args = ap.parse_args(["coupled", "--quick", "--out", "x"])
    assert args.func is bench.run and args.quick and args.out == "x"
