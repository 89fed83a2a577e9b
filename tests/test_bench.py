"""CLI tests of tot-bench: in-process on tiny case sets, checking the files written and the
numbers in them against independent references (DOP853 integration of the recorded switch
times, textbook formulas, Ipopt), the disagreement exit status (injected wrong results),
resuming after a simulated and a real kill, the process pool and the Dask path.

Usage errors, markup, interrupts and report wording: tests/test_cli.py."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from benchmarks import runner
from benchmarks.cli import main
from tot_closedform import load_vehicle
from tot_closedform.verify import final_miss

TINY = ["--presets", "paper", "--direction", "pos", "--rates", "rest", "--distances", "0.4,1.5",
        "--N", "25,50", "--no-progress"]

DI_TOML = """name = "double_integrator"
source = "test vehicle: no damping (a = b = 0), A = u_max/alpha = 1.5 rad/s^2"
[model]
a = 0.0
b = 0.0
alpha = 2.0
u_max = 3.0
u_min = -3.0
"""


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


class _Phase:
    def __init__(self, t_start: float, t_end: float, u: float) -> None:
        self.t_start, self.t_end, self.u = t_start, t_end, u


def _recorded_schedule_miss(model, row: dict[str, str]) -> float:
    """Largest final-state miss (rad, rad/s) of the bang(-cruise)-bang torque schedule built
    from a results.csv row (``T_plan``, ``plan_switch_times``, ``r_max``), integrated by DOP853:
    independent of the planner's arithmetic, it checks the numbers the file records."""
    dpsi, T = float(row["dpsi"]), float(row["T_plan"])
    r3 = float(row["r3"])
    sw = [float(x) for x in row["plan_switch_times"].split(";") if x]
    first = model.u_max if dpsi > 0 else model.u_min
    last = model.u_min if dpsi > 0 else model.u_max
    if len(sw) == 1:
        phases = [_Phase(0.0, sw[0], first), _Phase(sw[0], T, last)]
    else:  # accelerate, cruise at the limit on the holding torque, brake
        rc = math.copysign(float(row["r_max"]), dpsi)
        hold = -model.alpha * (model.a * rc * abs(rc) + model.b * rc)
        phases = [_Phase(0.0, sw[0], first), _Phase(sw[0], sw[1], hold),
                  _Phase(sw[1], T, last)]
    return max(final_miss(model, 0.0, float(row["r0"]), dpsi, r3, phases))


def _jsonl(path: Path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


@pytest.fixture(scope="module")
def default_tiny(tmp_path_factory):
    """The default suite's comparison, quick speed run and errata (``compare --with-speed
    --with-errata``, what the default suite runs before its coupled and autopilot parts) on 4
    cases of the paper vehicle. The two quick parts have their own tests (and their wiring
    into the default suite: tests/test_coupled_bench.py, tests/test_autopilot_bench.py); the
    whole default suite runs in .ci/run."""
    out = tmp_path_factory.mktemp("default") / "res"
    rc = main(["compare", "--with-speed", "--with-errata", *TINY, "--out", str(out)])
    return rc, out


def test_help_does_not_crash(capsys):
    assert main(["--help"]) == 0
    assert "sweep" in capsys.readouterr().out


def test_default_suite_files_and_numbers(default_tiny):
    rc, out = default_tiny
    assert rc == 0
    for name in ("results.csv", "results.json", "compare.jsonl", "report.md", "speed.csv",
                 "convergence.png", "accuracy.png", "paper_vs_optimum.png", "trajectory.png",
                 "speed.png", "errata.csv", "errata.png"):
        assert (out / name).exists() and (out / name).stat().st_size > 0, name
    rows = _csv(out / "results.csv")
    assert len(rows) == 4  # 2 distances x {no limit, limit}, positive, rest to rest
    assert rows[0]["env_ipopt"][0].isdigit() and rows[0]["env_casadi"] and rows[0]["env_cpu"]
    m = load_vehicle("paper")
    for r in rows:
        # the recorded arrival time and switch times, integrated by DOP853, land on the target
        assert _recorded_schedule_miss(m, r) <= 1e-9
        # and Ipopt (multiphase) finds the same minimum time
        T = float(r["T_plan"])
        assert abs(float(r["T_multiphase"]) - T) / T <= 1e-8
        for n in (25, 50):
            rel = float(r[f"rel_coll{n}"])
            assert -2.0 / n**2 <= rel <= 5.0 / n**2
        if r["r_max"] == "":
            assert r["paper_source"].startswith("numeric")
        elif r["move"] == "long":
            assert r["paper_source"] == "paper eq. 23-33"
            assert abs(float(r["rel_paper"])) <= 1e-12
        else:
            assert r["paper_source"] == "numeric (short move)"
    data = json.loads((out / "results.json").read_text())
    env = data["environment"]
    for k in ("python", "numpy", "casadi", "ipopt", "machine"):
        assert env[k], k
    assert env["ipopt"][0].isdigit()  # e.g. "3.14.19"
    assert data["failures"] == []
    assert len(data["rows"]) == 4
    rep = (out / "report.md").read_text()
    for name in ("convergence.png", "paper_vs_optimum.png", "trajectory.png", "results.csv"):
        assert f"({name})" in rep
    # the speed table reports ratios, Ruckig among them
    sp = {r["name"]: r for r in _csv(out / "speed.csv")}
    assert float(sp["closed form plan() (scalar)"]["ratio"]) == 1.0
    rk = [v for k, v in sp.items() if k.startswith("Ruckig")]
    assert rk and float(rk[0]["ratio"]) > 0
    # paper against the optimum, measured facts (integration of the paper's construction and
    # Ipopt): pi/2 at k = 0.5: +41 %, 0.9: +0.72 %
    pen = [r for r in _csv(out / "paper_vs_optimum.csv") if r["vehicle"] == "paper"
           and abs(float(r["dpsi"]) - math.pi / 2) < 1e-12]
    byk = {float(r["k"]): float(r["penalty"]) for r in pen}
    assert byk[0.5] == pytest.approx(0.41, abs=0.01)
    assert byk[0.9] == pytest.approx(0.0072, abs=0.0005)


def test_cold_start_independent_of_plan(tmp_path):
    """--cold: the numeric solvers get no help from plan() and must still agree with it."""
    out = tmp_path / "cold"
    rc = main(["compare"] + TINY + ["--N", "25", "--no-figures", "--out", str(out), "--cold",
                                    "--limit", "yes"])
    assert rc == 0
    rows = _csv(out / "results.csv")
    assert len(rows) == 2 and all(r["guess"] == "search" for r in rows)
    assert all("guess=search" in r["key"] for r in rows)
    for r in rows:
        assert abs(float(r["rel_multiphase"])) <= 1e-8


def test_double_integrator_against_formula(tmp_path):
    """For a = b = 0 the closed form must be T = 2 sqrt(dpsi/A) (no limit) and
    dpsi/V + V/A (limit V, long move)."""
    f = tmp_path / "di.toml"
    f.write_text(DI_TOML)
    out = tmp_path / "di"
    rc = main(["compare", "--presets", "none", "--vehicle", str(f), "--rates", "rest",
               "--N", "25", "--no-figures", "--no-progress", "--out", str(out)])
    assert rc == 0
    rows = _csv(out / "results.csv")
    assert len(rows) == 12 and {r["vehicle"] for r in rows} == {"double_integrator"}
    A = 1.5
    for r in rows:
        d = abs(float(r["dpsi"]))
        if r["r_max"] == "":
            T = 2.0 * math.sqrt(d / A)
        else:
            V = float(r["r_max"])
            T = d / V + V / A if d >= V * V / A else 2.0 * math.sqrt(d / A)
            assert r["paper_source"].startswith("n/a")  # the paper divides by a
        assert float(r["T_plan"]) == pytest.approx(T, rel=1e-12)
        assert float(r["T_multiphase"]) == pytest.approx(T, rel=1e-8)


@pytest.mark.parametrize("spec, needle", [
    ("multiphase=1e-6", "multiphase |rel err|"),
    ("paper=1e-9", "paper eq. 23-33 |rel err|"),
    ("coll25=-0.01", "collocation N=25 shorter than T*"),
])
def test_injected_disagreement_exit_status(tmp_path, monkeypatch, spec, needle):
    out = tmp_path / "inj"
    monkeypatch.setenv(runner.INJECT_ENV, spec)  # a test hook: the environment, no option
    rc = main(["compare"] + TINY + ["--N", "25", "--no-figures", "--out", str(out)])
    assert rc == 1
    data = json.loads((out / "results.json").read_text())
    assert data["failures"] and any(needle in f for f in data["failures"])
    assert "FAIL" in (out / "report.md").read_text()


def test_injection_below_tolerance_passes_and_env(tmp_path, monkeypatch):
    out = tmp_path / "ok"
    # 1e-10 is within the multiphase tolerance 1e-8: still a pass
    monkeypatch.setenv(runner.INJECT_ENV, "multiphase=1e-10")
    assert main(["compare"] + TINY + ["--N", "25", "--no-figures", "--out", str(out)]) == 0
    monkeypatch.setenv(runner.INJECT_ENV, "multiphase=-1e-7")
    # the re-run resumes every case and evaluates the checks afresh: the injection counts
    assert main(["compare"] + TINY + ["--N", "25", "--no-figures", "--out", str(out)]) == 1
    data = json.loads((out / "results.json").read_text())
    assert data["cases_resumed"] == 4 and data["cases_solved"] == 0
    assert any("multiphase |rel err|" in f for f in data["failures"])
    # the record itself holds what was measured, never the injected perturbation
    for r in _jsonl(out / "compare.jsonl"):
        assert abs(r["T_multiphase"] - r["T_plan"]) / r["T_plan"] <= 1e-8


SWEEP = ["sweep", "--presets", "paper", "--dpsi", "30,120", "--rmax-fraction", "none,0.8",
         "--N", "25", "--no-progress", "--no-figures"]  # --dpsi in deg


def test_sweep_resumes_after_simulated_interrupt(tmp_path, monkeypatch):
    out = tmp_path / "sw"
    real = runner.measure_case
    calls = {"n": 0}

    def dying(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt  # Ctrl-C while solving the 3rd case
        return real(*a, **k)

    monkeypatch.setattr(runner, "measure_case", dying)
    assert main(SWEEP + ["--out", str(out)]) == 130
    jl = out / "sweep.jsonl"
    first = _jsonl(jl)
    assert len(first) == 2
    with open(jl, "a") as fh:  # a line cut short by a kill
        fh.write('{"key": "paper|dpsi=2|trunc')

    calls["n"] = 0

    def counting(*a, **k):
        calls["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(runner, "measure_case", counting)
    assert main(SWEEP + ["--out", str(out)]) == 0
    assert calls["n"] == 2  # only the 2 missing cases were solved
    rows = _jsonl(jl)
    keys = [r["key"] for r in rows]
    assert len(keys) == 4 and len(set(keys)) == 4
    assert rows[:2] == first  # nothing lost or rewritten
    assert len(_csv(out / "sweep.csv")) == 4
    # a third run has nothing left to do; --fresh solves everything again
    calls["n"] = 0
    assert main(SWEEP + ["--out", str(out)]) == 0
    assert calls["n"] == 0
    assert main(SWEEP + ["--out", str(out), "--fresh"]) == 0
    assert calls["n"] == 4 and len(_jsonl(jl)) == 4


def test_sweep_resolves_stale_lines(tmp_path, monkeypatch):
    """A line written by other software (another code digest) or for other vehicle numbers
    is never reused: its case is solved again."""
    out = tmp_path / "stale"
    args = SWEEP + ["--dpsi", "30", "--rmax-fraction", "none", "--out", str(out)]
    assert main(args) == 0
    jl = out / "sweep.jsonl"
    (row,) = _jsonl(jl)
    row["code"] = "0" * 16
    jl.write_text(json.dumps(row) + "\n")
    calls = {"n": 0}
    real = runner.measure_case

    def counting(*a, **k):
        calls["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(runner, "measure_case", counting)
    assert main(args) == 0
    assert calls["n"] == 1
    assert "1 stale line(s)" in (out / "report.md").read_text()


def test_sweep_process_pool_matches_sequential(tmp_path):
    seq, par = tmp_path / "seq", tmp_path / "par"
    args = ["sweep", "--presets", "paper", "--dpsi", "60,-170", "--rmax-fraction", "0.8",
            "--N", "25", "--no-progress", "--no-figures"]
    assert main(args + ["--out", str(seq)]) == 0
    assert main(args + ["--out", str(par), "--jobs", "2"]) == 0
    a = {r["key"]: r for r in _jsonl(seq / "sweep.jsonl")}
    b = {r["key"]: r for r in _jsonl(par / "sweep.jsonl")}
    assert a.keys() == b.keys() and len(a) == 2
    for k in a:
        assert a[k]["T_plan"] == b[k]["T_plan"]
        assert b[k]["T_multiphase"] == pytest.approx(a[k]["T_multiphase"], rel=1e-9)


@pytest.mark.parametrize("processes", [False, True], ids=["inprocess", "worker-process"])
def test_sweep_on_dask_local_cluster(tmp_path, processes):
    import distributed  # (in the test extra: a missing install fails, never skips)

    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=processes,
                                  dashboard_address=None) as cluster:
        rc = main(SWEEP + ["--out", str(out), "--dask", cluster.scheduler_address])
    assert rc == 0
    rows = _jsonl(out / "sweep.jsonl")
    assert len(rows) == 4 and len({r["key"] for r in rows}) == 4
    for r in rows:  # solved on the Dask worker: Ipopt agrees with the closed form
        assert r["multiphase_success"] and r["coll25_status"] == "Solve_Succeeded"
        assert abs(r["T_multiphase"] - r["T_plan"]) / r["T_plan"] <= 1e-8


def test_plot_command(tmp_path):
    out = tmp_path / "plot"
    assert main(["plot", "--vehicle", "remus100_prestero", "--out", str(out),
                 "--name", "fig2.png"]) == 0
    assert (out / "fig2.png").stat().st_size > 10_000


def test_track_command(tmp_path):
    """`tot-bench track --no-sweep`: the paper's Simulations 1-3 through
    tot_control.figures.write_paper_figures (its figures and metrics checked here, one run for
    both), and a report that states only what happened."""
    import json

    out = tmp_path / "trk"
    assert main(["track", "--no-sweep", "--out", str(out)]) == 0
    pngs = list((out / "track").glob("*.png"))
    assert len(pngs) >= 10
    for p in pngs:
        assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {"fig4_sim1_smc.png", "fig6_sim2_sliding.png", "fig8_sim3_sliding.png"} <= {
        p.name for p in pngs}
    (js,) = list((out / "track").glob("*.json"))
    data = json.loads(js.read_text())
    runs = data["runs"]
    assert runs["sim1_smc"]["max_heading_error"] <= 1e-3
    assert runs["sim2_smc"]["max_abs_s"] < 0.06
    assert runs["sim3_stsmc"]["max_abs_s"] < 0.055
    assert data["chattering_ratio_smc_sign_over_stsmc"] >= 10.0
    assert "sim2_pid" in runs and "derating_sweep" not in data
    assert data["choices"]["derating"] == 0.4
    rep = (out / "track" / "report.md").read_text()
    # the report states only what happened: a real wall time, and that nothing was checked
    wall = float(rep.split("Wall time of this run: ")[1].split(" s")[0])
    assert wall > 0.0
    assert "This command runs no pass/fail check" in rep
    assert "passed" not in rep


def test_bad_vehicle_file_is_usage_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\na = 0.5\nb = -1.0\nalpha = 1.0\nu_max = 1.0\nu_min = -1.0\n")
    assert main(["compare", "--presets", "none", "--vehicle", str(bad), "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2  # a > 0 is not a damped vehicle
    assert main(["compare", "--presets", "none", "--vehicle", str(tmp_path / "missing.toml"),
                 "--no-progress", "--out", str(tmp_path / "o")]) == 2


def test_no_case_matches_is_usage_error(tmp_path):
    assert main(["compare", "--presets", "paper", "--label", "nope", "--no-progress",
                 "--out", str(tmp_path)]) == 2


@pytest.mark.serial
def test_sweep_survives_sigkill(tmp_path):
    """A real kill -9 of a running sweep, after exactly 3 finished cases are on disk, loses no
    finished case; the re-run completes it. The sweep holds after its 3rd line (the test hook
    ``TOT_BENCH_HOLD_AFTER``), so that it is still running when it is killed, whatever the
    machine's speed."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "kill"
    args = ["sweep", "--presets", "paper", "--dpsi", "30,60,90,120,150,180,210,240,270,300",
            "--rmax-fraction", "none,0.8", "--N", "200", "--no-progress", "--no-figures",
            "--out", str(out)]
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root), "TOT_BENCH_HOLD_AFTER": "3"}
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=root,
                            env=env)
    jl = out / "sweep.jsonl"
    try:
        while proc.poll() is None and not (jl.exists() and len(_jsonl(jl)) >= 3):
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it held at 3 cases"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    before = _jsonl(jl)
    assert len(before) == 3
    assert main(args) == 0
    rows = _jsonl(jl)
    assert len({r["key"] for r in rows}) == 20 and len(rows) == 20
    assert rows[: len(before)] == before


def test_result_rows_take_numpy_scalars():
    """A row holding numpy scalars (np.bool_ from a comparison, np.float64) is written as plain
    JSON: the actuator matrix stopped after 70 of 108 rows on an np.bool_."""
    import json

    import numpy as np

    from benchmarks.engine import _clean

    row = {"stays": np.False_, "x": [np.float64(1.5), np.float64("nan")], "n": np.int64(3)}
    assert json.loads(json.dumps(_clean(row))) == {"stays": False, "x": [1.5, None], "n": 3}
