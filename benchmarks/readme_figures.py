"""Regenerate the measured figures the README states, with the machine they were measured on
(a maintenance script, not a test; issue 20, defect 12).

    python -m benchmarks.readme_figures [--out DIR] [--no-suite] [--no-test-count] [--quick]

Writes ``DIR/readme_figures.json`` and ``DIR/readme_figures.md`` (default DIR:
``./readme-figures``): each figure with its value, unit, how it was measured (the call or the
command) and the README sentence it backs, and once for all the machine (CPU model, cores,
the load average before and after: a shared machine is said to be one), the versions and the
date. The figures:

- the default suite's wall and CPU time (``tot-bench --out TMP --no-progress`` in a
  subprocess; its exit status must be 0) and its worst multiphase relative error over the
  default cases (from its ``results.json``);
- the speed figures of ``tot-bench speed`` (``benchmarks.speed.run_speed``, every time by the
  one timing helper :func:`tot_closedform.timing.time_call`, medians): ``plan()`` on
  rest-to-rest turns of 0.05-3 rad, ``plan_many()`` per manoeuvre over 1e6 (rest to rest and
  moving), ``Trajectory.at()`` per time, the multiphase and collocation N = 100 re-solves, Ruckig
  on the ``a = b = 0`` limit;
- the coupled turn from cold (``benchmarks.coupled.speed_figures``, median of 3);
- the number of tests (``pytest --collect-only -q``).

``--quick`` measures the speed figures with fewer repeats and a batch of 1e4 (the numbers
then are not the README's: the file says so). Nothing here edits the README: the lead copies
the figures it states from the Markdown file.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["machine", "measure", "main"]

#: Entry names of ``run_speed`` -> (the figure's key, what the README says it is).
SPEED_FIGURES = {
    "closed form plan() rest-to-rest turns 0.05-3 rad":
        ("plan_rest_to_rest_us", "plan(): median over rest-to-rest turns of 0.05-3 rad"),
    "closed form plan_many() (batch of": ("plan_many_us", "plan_many(): per manoeuvre, rest "
                                          "to rest"),
    "closed form plan_many(r0, r3) (batch of": ("plan_many_moving_us", "plan_many(): per "
                                                "manoeuvre, moving boundary rates"),
    "Trajectory.at() (": ("trajectory_at_ns", "Trajectory.at(): per time"),
    "MinTimeSolver multiphase re-solve (tot_numeric.bench)": ("multiphase_resolve_ms",
                                                              "Ipopt multiphase re-solve"),
    "MinTimeSolver collocation N=100 re-solve (tot_numeric.bench)":
        ("collocation100_resolve_ms", "collocation N = 100 re-solve"),
    "Ruckig calculate() on a = b = 0": ("ruckig_us", "Ruckig on the a = b = 0 limit"),
}
_SCALE = {"us": 1e6, "ns": 1e9, "ms": 1e3, "s": 1.0}


def machine() -> dict[str, Any]:
    """The machine and its load (the 1, 5, 15 minute load averages), the versions, the date."""
    from .report import environment

    env = environment()
    env["load_average"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    env["date"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    return env


def _figure(key: str, value: float, unit: str, what: str, how: str) -> dict[str, Any]:
    return {"key": key, "value": value, "unit": unit, "what": what, "how": how}


def _suite() -> list[dict[str, Any]]:
    """The default suite in a subprocess: wall and CPU time, its worst multiphase error."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "suite"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "benchmarks.cli", "--out", str(out),
                            "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0:
            raise RuntimeError(f"the default suite exited {r.returncode}: {r.stderr[-500:]}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        data = json.loads((out / "results.json").read_text())
        rels = [abs(row["rel_multiphase"]) for row in data["rows"]
                if isinstance(row.get("rel_multiphase"), float)
                and row.get("T_plan", 0) not in (0, 0.0)]
    how = "tot-bench --out TMP --no-progress (a subprocess; wall clock, CPU of the process tree)"
    return [_figure("default_suite_wall_s", wall, "s", "the default suite's wall time", how),
            _figure("default_suite_cpu_s", cpu, "s", "the default suite's CPU time", how),
            _figure("default_suite_multiphase_worst_rel", max(rels), "-",
                    f"worst |T - T*|/T* of multiphase Ipopt over the {len(rels)} default "
                    "cases", how + ", results.json")]


def _speed(quick: bool, **sizes: Any) -> list[dict[str, Any]]:
    """The speed figures (``sizes``: ``run_speed``'s ``n_at``, ``batch``, for a test)."""
    from tot_closedform import load_vehicle

    from .speed import run_speed

    sp = run_speed(load_vehicle("paper"), quick=quick, **sizes)
    how = ("benchmarks.speed.run_speed(paper" + (", quick=True" if quick else "")
           + "): medians of tot_closedform.timing.time_call")
    out = []
    for e in sp["entries"]:
        for prefix, (key, what) in SPEED_FIGURES.items():
            if e["name"].startswith(prefix):
                unit = key.rsplit("_", 1)[1]
                out.append(_figure(key, e["median_s"] * _SCALE[unit], unit,
                                   f"{what} ({e['name']})", how))
    return out


def _coupled() -> list[dict[str, Any]]:
    from .coupled import speed_figures

    sf = speed_figures(repeats=3)
    how = "benchmarks.coupled.speed_figures(repeats=3): REMUS 100, 90 deg, ending straight"
    return [_figure("coupled_cold_s", sf["cold"]["median_wall_s"], "s",
                    "the coupled turn from cold (every NLP built)", how),
            _figure("coupled_warm_s", sf["warm"]["median_wall_s"], "s",
                    "the coupled turn re-solved warm with a new target", how)]


def _test_count() -> list[dict[str, Any]]:
    r = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p",
                        "no:cacheprovider"], cwd=ROOT, capture_output=True, text=True)
    m = re.search(r"(\d+) tests? collected", r.stdout)
    if m is None:
        raise RuntimeError(f"pytest --collect-only said: {r.stdout[-300:]} {r.stderr[-300:]}")
    return [_figure("tests", int(m.group(1)), "tests", "the test suite's size",
                    "pytest --collect-only -q")]


def measure(*, suite: bool = True, tests: bool = True, quick: bool = False) -> dict[str, Any]:
    """Every figure (see the module docstring) and the machine, before and after."""
    env = machine()
    figures: list[dict[str, Any]] = []
    if suite:
        figures += _suite()
    figures += _speed(quick)
    figures += _coupled()
    if tests:
        figures += _test_count()
    return {"machine": env, "load_average_after": machine()["load_average"],
            "quick": quick, "figures": figures}


def _fmt(v: float) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def markdown(data: dict[str, Any]) -> str:
    """The figures as a Markdown page: a table, the machine."""
    env, mach = data["machine"], data["machine"]["machine"]
    load = data["machine"].get("load_average")
    lines = ["# Measured figures for the README", "",
             f"Measured {env['date']} by `python -m benchmarks.readme_figures`"
             + (" --quick (NOT the README's settings)" if data["quick"] else "") + ".", "",
             f"Machine: {mach.get('cpu')}, {mach.get('cpu_count')} CPUs "
             f"({mach.get('affinity')} usable), {mach.get('platform')}; load average "
             f"{', '.join(f'{x:.2f}' for x in load or [])} before, "
             f"{', '.join(f'{x:.2f}' for x in data.get('load_average_after') or [])} after"
             + (" (a shared machine: the times are what a user sees on it)"
                if load and load[0] > 0.5 * (mach.get("cpu_count") or 1) else "") + ".",
             f"Versions: Python {env['python']}, numpy {env['numpy']}, CasADi {env['casadi']}, "
             f"Ipopt {env.get('ipopt')}.", "",
             "| figure | value | unit | how |", "|---|---:|---|---|"]
    lines += [f"| {f['what']} | {_fmt(f['value'])} | {f['unit']} | {f['how']} |"
              for f in data["figures"]]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.readme_figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="readme-figures", help="output folder")
    ap.add_argument("--no-suite", action="store_true", help="skip the default suite's run")
    ap.add_argument("--no-test-count", action="store_true", help="skip counting the tests")
    ap.add_argument("--quick", action="store_true",
                    help="fewer repeats, a batch of 1e4 (not the README's figures)")
    args = ap.parse_args(argv)
    data = measure(suite=not args.no_suite, tests=not args.no_test_count, quick=args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "readme_figures.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    (out / "readme_figures.md").write_text(markdown(data), encoding="utf-8")
    sys.stdout.write(markdown(data))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
