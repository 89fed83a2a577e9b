"""``tot-bench sweep``: a resumable grid dpsi x vehicle x r_max x N, on a pool or Dask."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    UNITS_TEXT,
    Parents,
    dask_address,
    describe,
    heading_list,
    kept_message,
    models_of,
    results_file,
    rmax_fraction_list,
    say,
)

NAME = "sweep"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="grid dpsi x vehicle x r_max x N, resumable, parallel",
        parents=[parents.out, parents.vehicles, parents.batch, parents.tolerances,
                 parents.numeric, parents.progress],
        description=describe(
            "A grid of rest-to-rest moves: every heading change x vehicle x rate limit "
                    "x collocation N, each solved by plan(), the paper's equations, multiphase "
                    "and collocation at that N.",
                    "Results are appended to the JSONL file as each case finishes. A run "
                    "resumes by default: the cases already in the file (solved by the same "
                    "software for the same vehicle numbers) are kept and only the others are "
                    "solved; the checks are evaluated afresh. --fresh starts over. After "
                    "Ctrl-C (exit status 130) re-run the same command to resume.", UNITS_TEXT))
    p.add_argument("--dpsi", type=heading_list, default="15,30,60,120,240,480,-60,-240",
                   metavar="LIST",
                   help="heading changes psi3 - psi0 (deg), comma separated")
    p.add_argument("--rmax-fraction", type=rmax_fraction_list, default="none,0.8,0.95",
                   metavar="LIST",
                   help="rate limits r_max as fractions > 0 of each vehicle's reference rate "
                        "r_ref (its smaller terminal rate), comma separated; 'none' for no "
                        "limit")
    p.add_argument("--dask", type=dask_address, default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler (tcp://host:port; needs tot[dask]) instead "
                        "of --jobs")
    p.add_argument("--jsonl", type=results_file, default=None, metavar="FILE",
                   help="results file (.jsonl, in an existing folder); without it "
                        "OUT/sweep.jsonl")
    return p


def _jsonl(args: argparse.Namespace) -> Path:
    return args.jsonl or args.out / "sweep.jsonl"


def interrupted(args: argparse.Namespace) -> str:
    return kept_message(_jsonl(args))


def run(args: argparse.Namespace, console: Any) -> int:
    from .. import plots
    from ..compare import checks_done, failures_of, summary_table
    from ..engine import execute
    from ..report import environment, summarize, write_csv, write_json, write_report
    from ..sweep import grid_cases
    from .compare import preflight, tolerances_of
    from .options import print_failures

    t0 = time.perf_counter()
    models = models_of(args)
    tasks = grid_cases(models, args.dpsi, args.rmax_fraction, args.intervals,
                       guess="search" if args.cold else "plan", ipopt=tuple(args.ipopt or ()))
    tol, inject = tolerances_of(args)
    preflight(tasks, lambda c: f"--dpsi, --rmax-fraction: case {c.label} on {c.vehicle}")
    out: Path = args.out
    jsonl = _jsonl(args)
    rec = execute(tasks, jsonl, jobs=args.jobs, dask=args.dask, resume=not args.fresh,
                  tolerances=tol, inject=inject, console=console,
                  description=f"sweep: {len(tasks)} cases on {len(models)} vehicle(s)",
                  progress=not args.no_progress)
    rows = rec.rows
    summary = summarize(rows)
    console.print(summary_table(summary, title=f"Sweep summary ({len(rows)} cases)"))
    if rec.resumed:
        say(console, f"{rec.resumed} of {len(rows)} cases resumed from {jsonl} "
                     "(--fresh solves them again)")
    env = environment()
    tables = [write_csv(out / "sweep.csv", rows, env)]
    figs = []
    if not args.no_figures and rows:
        merged: dict[tuple, dict[str, Any]] = {}
        for r in rows:
            k = (r["vehicle"], r["dpsi"], r.get("r_max"))
            merged.setdefault(k, {}).update(r)
        figs.append(plots.plot_convergence(list(merged.values()), out / "sweep_convergence.png"))
    fails = failures_of(rows)
    wall = time.perf_counter() - t0
    tables.append(write_json(out / "sweep.json", {
        "command": args.command_line, "wall_time_s": wall, "environment": env,
        "tolerances": tol.to_dict(), "summary": summary, "failures": fails,
        "jsonl": str(jsonl), "cases": len(rows), "cases_solved": rec.solved,
        "cases_resumed": rec.resumed}))
    extra = [f"Cases: {len(rows)}; solved by this run: {rec.solved}; resumed from "
             f"`{jsonl.name}` (solved earlier by the same software for the same vehicles): "
             f"{rec.resumed}." + (f" {rec.stale} stale line(s) were solved again."
                                  if rec.stale else "")]
    write_report(out, title="tot-bench sweep", env=env, command=args.command_line, wall_s=wall,
                 summary=summary, figures=figs, tables=tables + [Path(jsonl)], failures=fails,
                 checks=checks_done(tol, rows), extra=extra)
    say(console, f"wrote {jsonl} ({len(rows)} cases), {out}/sweep.csv, sweep.json, report.md")
    if fails:
        print_failures(console, fails, "sweep.json")
        return EXIT_DISAGREE
    return EXIT_OK
