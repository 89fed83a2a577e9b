"""``tot-bench compare`` (and the default suite): every method on the default cases."""

from __future__ import annotations

import argparse
import importlib
import time
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    Parents,
    describe,
    kept_message,
    models_of,
    nonnegative_float,
    number_list,
    positive_int,
    print_failures,
    say,
)

NAME = "compare"

DISTANCE_TEXT = ("""\
Distances are in units of D, per vehicle: D is the heading change (rad) of accelerating from
rest to 0.8 r_ref with u_max and braking back to rest with u_min, where r_ref is the vehicle's
smaller terminal rate (the yaw rate full torque approaches). A move shorter than 1 D never
reaches the rate limit 0.8 r_ref ("short"); a longer one cruises at it ("long").""", """\
Case labels read <k>D<sign>[ lim][ r0r3], e.g. "1.5D- lim r0r3": k multiples of D, the
direction, "lim" for the rate limit r_max = 0.8 r_ref, "r0r3" for r0 = 0.3 r_ref and
r3 = 0.2 r_ref (signed like the move; without it rest to rest). Per distance: 2 directions x
{no limit, lim} x {rest to rest, r0r3} = 8 cases per vehicle.""")

RESUME_TEXT = """\
Results are appended to OUT/compare.jsonl as each case finishes. A run resumes by default: the
cases already in that file (solved by the same software for the same vehicle numbers) are
kept and only the others are solved; the checks are evaluated afresh. --fresh starts over.
After Ctrl-C (exit status 130) re-run the same command to resume."""


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="every method on the default cases, with filters",
        parents=[parents.out, parents.vehicles, parents.batch, parents.tolerances,
                 parents.numeric, parents.progress],
        description=describe(
            "Every bundled vehicle (or yours) x the default manoeuvres, each solved by "
                    "the closed form plan(), the paper's equations, multiphase Ipopt and "
                    "collocation at each N; tables, figures, report.md; the exit status says "
                    "whether every check passed.", *DISTANCE_TEXT, RESUME_TEXT))
    p.add_argument("--direction", choices=("both", "pos", "neg"), default="both",
                   help="positive moves, negative moves or both")
    p.add_argument("--limit", choices=("both", "yes", "no"), default="both",
                   help="with / without the yaw-rate limit 0.8 r_ref")
    p.add_argument("--move", choices=("both", "short", "long"), default="both",
                   help="moves shorter / longer than 1 D")
    p.add_argument("--rates", choices=("both", "rest", "moving"), default="both",
                   help="rest to rest, or r0/r3 non-zero (r0r3)")
    p.add_argument("--label", default=None, metavar="PATTERN",
                   help="only the cases whose whole label matches this shell pattern: '5D+' "
                        "is that one case, '5D+*' every positive 5 D move, '*lim*' every "
                        "rate-limited case")
    p.add_argument("--distances", type=number_list(nonnegative_float, "numbers >= 0"),
                   default="0.4,1.5,5", metavar="LIST",
                   help="heading changes in units of D (see above), comma separated; 0 is a "
                        "zero move (rest to rest: T* = 0)")
    p.add_argument("--max-cases", type=positive_int, default=None, metavar="COUNT",
                   help="only the first COUNT matching cases (default: all)")
    p.add_argument("--with-speed", action="store_true", help="add the quick speed run")
    p.add_argument("--with-errata", action="store_true", help="add the errata table/figure")
    p.add_argument("--with-coupled", action="store_true",
                   help="add the quick coupled part ('tot-bench coupled --quick', in "
                        "OUT/coupled)")
    p.add_argument("--with-autopilot", action="store_true",
                   help="add the quick autopilot part ('tot-bench autopilot --quick', in "
                        "OUT/autopilot)")
    return p


#: The parts of the default suite after the cases: (option, command, its record of rows).
PARTS = (("with_coupled", "coupled", "coupled.jsonl", "row(s)"),
         ("with_autopilot", "autopilot", "autopilot.jsonl", "simulation(s)"))


def interrupted(args: argparse.Namespace) -> str:
    msg = kept_message(args.out / "compare.jsonl")
    for _, name, record, what in PARTS:  # the parts that had started
        if name in getattr(args, "parts_started", ()):
            msg += "; " + kept_message(args.out / name / record, what, resumes=False).replace(
                "interrupted: ", f"{name}: ")
    return msg


def tolerances_of(args: argparse.Namespace) -> Any:
    """The tolerances (and the test hook's injection) of the checks; a collocation tolerance
    that no N could fail is a usage error."""
    from ..runner import Tolerances, env_inject

    n = min(args.intervals)
    if not args.tol_collocation < n * n:
        raise ValueError(f"--tol-collocation {args.tol_collocation:g} is not allowed: C/N^2 "
                         f"must be < 1 for every --N (N = {n}: C < {n * n}), or the check "
                         "could not fail")
    tol = Tolerances(args.tol_multiphase, args.tol_paper, args.tol_collocation)
    return tol, env_inject()  # the test hook TOT_BENCH_INJECT (environment, never an option)


def preflight(tasks: list[tuple[Any, Any]], what: Any) -> None:
    """Every case planned by ``plan()`` before any solve (microseconds each): a manoeuvre the
    planner refuses (beyond its supported range) is a usage error naming the option
    (``what(case)``), not a row of failed checks."""
    from tot_closedform import plan

    for c, m in tasks:
        try:
            plan(m, 0.0, c.dpsi, c.r0, c.r3, c.r_max)
        except ValueError as exc:
            raise ValueError(f"{what(c)}: {exc}") from None


def run(args: argparse.Namespace, console: Any) -> int:
    from .. import interrupt, plots  # noqa: F401 - imported before the cases (runner.preload)
    from ..compare import failures_of, rich_table, select_cases, summary_table, write_outputs
    from ..engine import execute
    from ..report import environment, summarize

    t0 = time.perf_counter()
    for flag, name, _, _ in PARTS:  # before the cases (runner.preload says why)
        if getattr(args, flag):
            importlib.import_module(f"..{name}", __package__).preload()
    models = models_of(args)
    tasks = select_cases(models, direction=args.direction, limit=args.limit, move=args.move,
                         rates=args.rates, label=args.label, intervals=args.intervals,
                         distances=args.distances, max_cases=args.max_cases,
                         guess="search" if args.cold else "plan", ipopt=tuple(args.ipopt or ()))
    if not tasks:
        raise ValueError("no case matches the filters (--direction, --limit, --move, --rates, "
                         "--label)")
    tol, inject = tolerances_of(args)
    preflight(tasks, lambda c: f"--distances: case {c.label} on {c.vehicle}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rec = execute(tasks, out / "compare.jsonl", jobs=args.jobs, resume=not args.fresh,
                  tolerances=tol, inject=inject, console=console,
                  description=f"compare: {len(tasks)} cases on {len(models)} vehicle(s)",
                  progress=not args.no_progress)
    rows = rec.rows
    console.print(rich_table(rows, title="Arrival times: closed form vs paper vs Ipopt"))
    console.print(summary_table(summarize(rows)))
    if rec.resumed:
        say(console, f"{rec.resumed} of {len(rows)} cases resumed from {rec.jsonl} "
                     "(--fresh solves them again)")
    speed = None
    if args.with_speed:
        from ..speed import run_speed
        from .speed import speed_table

        name = next(iter(models))
        say(console, f"speed (quick) on {name} ...")
        speed = run_speed(models[name], quick=True)
        interrupt.checkpoint()
        console.print(speed_table(speed))
    efigs, etabs, efails, echecks = [], [], [], []
    if args.with_errata:
        from ..errata import write_errata

        efigs, etabs, efails = write_errata(out, None, console, args.command_line)
        echecks = ["each erratum's corrected form against an independent integration of the "
                   "model"]
    parts = []
    args.parts_started = []
    for flag, name, _, _ in PARTS:
        if getattr(args, flag):
            args.parts_started.append(name)
            mod = importlib.import_module(f"..{name}", __package__)
            say(console, f"{name} (quick; 'tot-bench {name} --quick' runs it alone) ...")
            parts.append(mod.default_suite_part(out, console, args.command_line,
                                                progress=not args.no_progress))
    efigs += [f for p in parts for f in p.figures]
    etabs += [t for p in parts for t in (p.report, *p.tables) if t is not None]
    efails += [f"{p.name}: {f}" for p in parts for f in p.failures]
    echecks += [f"{p.name}: {c}" for p in parts for c in p.checks]
    ereport = [line for p in parts for line in (
        f"## {p.name} (quick, {p.wall_s:.1f} s"
        + (f"; its own report: `{p.report.relative_to(out)}`)" if p.report else ")"), "",
        *p.summary, "")]
    env = environment()
    write_outputs(out, rows, models, env=env, tol=tol, command=args.command_line, t_start=t0,
                  figures=not args.no_figures, speed=speed, console=console,
                  extra_figures=efigs, extra_tables=etabs, extra_failures=efails,
                  extra_checks=echecks, extra_report=ereport, record=rec)
    fails = failures_of(rows) + efails
    wall = time.perf_counter() - t0
    say(console, f"wrote {out}/report.md, results.csv, results.json, compare.jsonl"
                 + ("" if args.no_figures else ", *.png")
                 + "".join(f", {p.name}/" for p in parts) + f"  ({wall:.1f} s)")
    if fails:
        print_failures(console, fails, "results.json")
        return EXIT_DISAGREE
    say(console, "all closed-form/numeric checks passed" if not parts else
        "every check passed (closed form/numeric, " + ", ".join(p.name for p in parts) + ")",
        "bold green")
    return EXIT_OK
