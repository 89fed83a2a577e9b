"""The ``tot-bench`` command.

``tot-bench`` with no arguments runs the default suite: every bundled vehicle x 24 manoeuvres,
each solved by the closed form ``plan()``, the paper's equations, multiphase Ipopt and
collocation at N = 25, 50, 100, 200, plus a quick speed comparison; it writes CSV, JSON, PNG
figures and ``report.md`` to ``--out`` (default ``./tot-bench-results``) and exits non-zero
when a closed-form/numeric disagreement exceeds its tolerance.

Subcommands: ``compare`` (the suite, with filters), ``sweep`` (a resumable grid on a process
pool or Dask), ``speed``, ``plot`` (one manoeuvre, like the paper's Fig. 2), ``track``
(closed-loop simulations of tot_control), ``errata`` (the paper's errata, printed vs corrected
vs integrated).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["main", "build_parser"]

COMMANDS = ("compare", "sweep", "speed", "plot", "track", "errata")
EXIT_DISAGREE = 1
EXIT_INTERRUPTED = 130


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in text.split(",") if x.strip())


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(",") if x.strip())


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("tot-bench-results"),
                   help="output folder (default: ./tot-bench-results)")
    p.add_argument("--presets", default="all",
                   help="bundled vehicles, comma separated, 'all' (default) or 'none'")
    p.add_argument("--vehicle", action="append", default=[], metavar="FILE",
                   help="a vehicle TOML file of your own (repeatable), added to the presets")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_tolerances(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tol-multiphase", type=float, default=1e-8,
                   help="max |rel err| of multiphase vs plan() (default 1e-8)")
    p.add_argument("--tol-paper", type=float, default=1e-12,
                   help="max |rel err| of the paper's equations vs plan(r_max=r1) (1e-12)")
    p.add_argument("--tol-collocation", type=float, default=2.0, metavar="C",
                   help="collocation may be shorter than T* by at most C/N^2 (default 2)")
    # hidden: perturb a method's result to test the exit status (also env TOT_BENCH_INJECT)
    p.add_argument("--inject", default=None, help=argparse.SUPPRESS)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="tot-bench",
        description="Time-optimal heading manoeuvres: the closed form against the CasADi/Ipopt "
                    "optimum (arrival times, accuracy, speed, figures). With no subcommand: "
                    "the default suite (compare + a quick speed run).",
        epilog="Exit status: 0 all checks passed, 1 a closed-form/numeric disagreement beyond "
               "its tolerance, 2 usage error, 130 interrupted (re-run to resume).")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    c = sub.add_parser("compare", help="every method on the default cases, with filters")
    _add_common(c)
    _add_tolerances(c)
    c.add_argument("--direction", choices=("both", "pos", "neg"), default="both")
    c.add_argument("--limit", choices=("both", "yes", "no"), default="both",
                   help="with / without a yaw-rate limit")
    c.add_argument("--move", choices=("both", "short", "long"), default="both")
    c.add_argument("--rates", choices=("both", "rest", "moving"), default="both",
                   help="rest to rest, or r0/r3 non-zero")
    c.add_argument("--label", default=None, help="substring of the case label (e.g. '5D+')")
    c.add_argument("--N", dest="intervals", type=_ints, default=(25, 50, 100, 200),
                   help="collocation intervals, comma separated (default 25,50,100,200)")
    c.add_argument("--distances", type=_floats, default=None,
                   help="heading changes in units of D (default 0.4,1.5,5)")
    c.add_argument("--max-cases", type=int, default=None, help="at most this many cases")
    c.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    c.add_argument("--resume", action="store_true",
                   help="keep the cases already in compare.jsonl")
    c.add_argument("--no-figures", action="store_true")
    c.add_argument("--with-speed", action="store_true", help="add the quick speed run")
    c.add_argument("--with-errata", action="store_true", help="add the errata table/figure")
    c.add_argument("--cold", action="store_true",
                   help="numeric solves without the closed-form warm start (structure search "
                        "and heuristic guess: independent of plan(), about 10x slower)")
    c.set_defaults(func=cmd_compare)

    s = sub.add_parser("sweep", help="grid dpsi x vehicle x r_max x N, resumable, parallel")
    _add_common(s)
    _add_tolerances(s)
    s.add_argument("--dpsi", default="0.25,0.5,1,2,4,8,-1,-4",
                   help="heading changes (rad), comma separated")
    s.add_argument("--rmax", default="none,0.8,0.95",
                   help="rate limits as fractions of each vehicle's reference rate; 'none'")
    s.add_argument("--N", dest="intervals", default="25,50,100,200",
                   help="collocation intervals, comma separated")
    s.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    s.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler (tcp://host:port); needs tot[dask]")
    s.add_argument("--jsonl", type=Path, default=None,
                   help="results file (default OUT/sweep.jsonl); existing cases are kept")
    s.add_argument("--fresh", action="store_true", help="start the JSONL file afresh")
    s.add_argument("--cold", action="store_true",
                   help="numeric solves without the closed-form warm start")
    s.add_argument("--no-figures", action="store_true")
    s.set_defaults(func=cmd_sweep)

    p = sub.add_parser("speed", help="closed form vs numeric re-solves vs Ruckig, as ratios")
    p.add_argument("--out", type=Path, default=Path("tot-bench-results"))
    p.add_argument("--vehicle-name", default="paper", help="preset name or TOML path")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--N", dest="coll_n", type=int, default=50, help="collocation N")
    p.set_defaults(func=cmd_speed)

    q = sub.add_parser("plot", help="one manoeuvre: torque, rate, acceleration, heading")
    q.add_argument("--out", type=Path, default=Path("tot-bench-results"))
    q.add_argument("--vehicle-name", default="paper", help="preset name or TOML path")
    q.add_argument("--psi0", type=float, default=0.0)
    q.add_argument("--psi3", type=float, default=None,
                   help="target heading (rad); default: a long move with all three periods")
    q.add_argument("--r0", type=float, default=0.0)
    q.add_argument("--r3", type=float, default=0.0)
    q.add_argument("--rmax", default="auto",
                   help="rate limit (rad/s), 'none', or 'auto' (0.8 x reference rate)")
    q.add_argument("--method", choices=("multiphase", "collocation"), default="multiphase")
    q.add_argument("--N", dest="coll_n", type=int, default=50)
    q.add_argument("--name", default="plot.png", help="file name in OUT")
    q.set_defaults(func=cmd_plot)

    t = sub.add_parser("track", help="closed-loop simulations of tot_control with figures")
    t.add_argument("--out", type=Path, default=Path("tot-bench-results"))
    t.add_argument("--no-sweep", action="store_true", help="skip the derating sweep")
    t.set_defaults(func=cmd_track)

    e = sub.add_parser("errata", help="each paper erratum: printed vs corrected vs integrated")
    e.add_argument("--out", type=Path, default=Path("tot-bench-results"))
    e.add_argument("--vehicle-name", default=None,
                   help="evaluate on this vehicle (default: each erratum's own)")
    e.set_defaults(func=cmd_errata)
    return ap


def _console() -> Any:
    from rich.console import Console

    return Console(width=200) if not sys.stdout.isatty() else Console()


def _models(args: argparse.Namespace) -> dict[str, Any]:
    from .cases import load_models

    pre = None if args.presets == "all" else (
        [] if args.presets == "none" else [x for x in args.presets.split(",") if x])
    models = load_models(pre, args.vehicle)
    if not models:
        raise SystemExit("no vehicle selected (--presets none and no --vehicle FILE)")
    return models


def _tolerances(args: argparse.Namespace) -> Any:
    from .runner import Tolerances

    return Tolerances(args.tol_multiphase, args.tol_paper, args.tol_collocation)


def _inject(args: argparse.Namespace) -> dict[str, float]:
    from .runner import env_inject, parse_inject

    return parse_inject(args.inject) if args.inject else env_inject()


def _model_arg(spec: str) -> Any:
    from tot_closedform import load_vehicle

    return load_vehicle(spec)


# --------------------------------------------------------------------------- commands
def cmd_compare(args: argparse.Namespace, console: Any, command: str) -> int:
    from .compare import failures_of, rich_table, select_cases, summary_table, write_outputs
    from .engine import execute
    from .report import environment, summarize

    t0 = time.perf_counter()
    models = _models(args)
    tasks = select_cases(models, direction=args.direction, limit=args.limit, move=args.move,
                         rates=args.rates, label=args.label, intervals=args.intervals,
                         distances=args.distances, max_cases=args.max_cases,
                         guess="search" if args.cold else "plan")
    if not tasks:
        console.print("[red]no case matches the filters[/]")
        return 2
    tol = _tolerances(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    rows = execute(tasks, out / "compare.jsonl", jobs=args.jobs, resume=args.resume,
                   tolerances=tol, inject=_inject(args), console=console,
                   description=f"compare: {len(tasks)} cases x {len(models)} vehicles",
                   progress=not args.no_progress)
    console.print(rich_table(rows, title="Arrival times: closed form vs paper vs Ipopt"))
    console.print(summary_table(summarize(rows)))
    speed = None
    if args.with_speed:
        from .speed import run_speed

        name = next(iter(models))
        console.print(f"speed (quick) on {name} ...")
        speed = run_speed(models[name], quick=True)
        console.print(speed_table(speed))
    efigs: list[Path] = []
    etabs: list[Path] = []
    efails: list[str] = []
    if args.with_errata:
        efigs, etabs, efails = _errata_outputs(out, None, console, command)
    env = environment()
    write_outputs(out, rows, models, env=env, tol=tol, command=command, t_start=t0,
                  figures=not args.no_figures, speed=speed, console=console,
                  extra_figures=efigs, extra_tables=etabs, extra_failures=efails)
    fails = failures_of(rows) + efails
    wall = time.perf_counter() - t0
    console.print(f"wrote {out}/report.md, results.csv, results.json, compare.jsonl"
                  + ("" if args.no_figures else ", *.png") + f"  ({wall:.1f} s)")
    if fails:
        console.print(f"[bold red]{len(fails)} check(s) failed:[/]")
        for f in fails[:30]:
            console.print(f"  [red]{f}[/]")
        return EXIT_DISAGREE
    console.print("[bold green]all closed-form/numeric checks passed[/]")
    return 0


def speed_table(speed: dict[str, Any]) -> Any:
    from rich.table import Table

    t = Table(title=f"Speed on {speed['checks'].get('vehicle')} (medians)", header_style="bold")
    for c in ("what", "per call", "ratio to plan()", "note"):
        t.add_column(c, justify="left" if c in ("what", "note") else "right")
    for e in speed["entries"]:
        v = e["median_s"]
        per = "-" if not math.isfinite(v) else (f"{v * 1e9:.1f} ns" if v < 1e-6 else
                                                f"{v * 1e6:.2f} us" if v < 1e-3 else
                                                f"{v * 1e3:.2f} ms")
        r = e.get("ratio")
        t.add_row(e["name"], per, "-" if r is None or not math.isfinite(r) else f"{r:.3g}",
                  e.get("note", ""))
    return t


def cmd_sweep(args: argparse.Namespace, console: Any, command: str) -> int:
    from . import plots
    from .compare import failures_of, summary_table
    from .engine import execute
    from .report import environment, summarize, write_csv, write_json, write_report
    from .sweep import grid_cases, parse_floats, parse_rmax

    t0 = time.perf_counter()
    models = _models(args)
    tasks = grid_cases(models, parse_floats(args.dpsi), parse_rmax(args.rmax),
                       [int(x) for x in args.intervals.split(",") if x.strip()],
                       guess="search" if args.cold else "plan")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    jsonl = args.jsonl or out / "sweep.jsonl"
    tol = _tolerances(args)
    rows = execute(tasks, jsonl, jobs=args.jobs, dask=args.dask, resume=not args.fresh,
                   tolerances=tol, inject=_inject(args), console=console,
                   description=f"sweep: {len(tasks)} cases", progress=not args.no_progress)
    summary = summarize(rows)
    console.print(summary_table(summary, title=f"Sweep summary ({len(rows)} cases)"))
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
        "command": command, "wall_time_s": wall, "environment": env, "tolerances":
        tol.to_dict(), "summary": summary, "failures": fails, "jsonl": str(jsonl),
        "cases": len(rows)}))
    write_report(out, title="tot-bench sweep", env=env, command=command, wall_s=wall,
                 summary=summary, figures=figs, tables=tables + [Path(jsonl)], failures=fails)
    console.print(f"wrote {jsonl} ({len(rows)} cases), {out}/sweep.csv, sweep.json, report.md")
    if fails:
        console.print(f"[bold red]{len(fails)} check(s) failed[/]")
        for f in fails[:30]:
            console.print(f"  [red]{f}[/]")
        return EXIT_DISAGREE
    return 0


def cmd_speed(args: argparse.Namespace, console: Any, command: str) -> int:
    from . import plots
    from .report import environment, write_csv, write_json, write_report
    from .speed import run_speed

    t0 = time.perf_counter()
    m = _model_arg(args.vehicle_name)
    sp = run_speed(m, repeats=args.repeats, quick=args.quick, coll_n=args.coll_n)
    console.print(speed_table(sp))
    out: Path = args.out
    env = environment()
    tables = [write_csv(out / "speed.csv", sp["entries"]),
              write_json(out / "speed.json", {"command": command, "environment": env, **sp})]
    fig = plots.plot_speed(sp["entries"], out / "speed.png")
    write_report(out, title="tot-bench speed", env=env, command=command,
                 wall_s=time.perf_counter() - t0, summary=None, figures=[fig], tables=tables,
                 failures=[], speed=sp["entries"])
    console.print(f"wrote {out}/speed.csv, speed.json, speed.png, report.md")
    return 0


def cmd_plot(args: argparse.Namespace, console: Any, command: str) -> int:
    from . import plots
    from .cases import long_move_distance, reference_rate
    from .runner import get_solver

    m = _model_arg(args.vehicle_name)
    rr = reference_rate(m)
    rm = (0.8 * rr if args.rmax == "auto" else None if args.rmax.lower() == "none"
          else float(args.rmax))
    psi3 = args.psi3
    if psi3 is None:
        psi3 = args.psi0 + 3.0 * long_move_distance(m, rm if rm is not None else 0.8 * rr)
    solver = get_solver(args.method, args.coll_n if args.method == "collocation" else None)
    res = solver.solve(m, args.psi0, psi3, args.r0, args.r3, rm)
    pt = None
    if rm is not None:
        try:
            from tot_closedform.paper import paper_trajectory

            pt = paper_trajectory(m, args.psi0, psi3, rm, args.r0, args.r3)
        except Exception:
            pt = None
    path = plots.plot_trajectory(m, args.psi0, psi3, args.r0, args.r3, rm, res,
                                 args.out / args.name, paper=pt)
    from tot_closedform import plan

    T = plan(m, args.psi0, psi3, args.r0, args.r3, rm).duration
    console.print(f"{m.name}: T* = {T:.12g} s (plan), Ipopt {args.method} {res.duration:.12g} s "
                  f"(rel {(res.duration - T) / T:+.2e}, {res.status})"
                  + (f", paper {pt.duration:.12g} s" if pt is not None else ""))
    console.print(f"wrote {path}")
    return 0


def cmd_track(args: argparse.Namespace, console: Any, command: str) -> int:
    import json

    try:
        from tot_control.figures import write_paper_figures
    except ImportError as exc:
        console.print(f"[red]tot_control.figures is not available: {exc}[/]")
        return 2
    out = args.out / "track"
    paths = write_paper_figures(out, sweep=not args.no_sweep)
    from rich.table import Table

    t = Table(title="Closed-loop tracking (tot_control, paper Simulations 1-3)",
              header_style="bold")
    t.add_column("run")
    t.add_column("metrics")
    js = [p for p in paths if str(p).endswith(".json")]
    if js:
        data = json.loads(Path(js[0]).read_text())
        runs = data.get("runs", data)
        for k, v in runs.items():
            if isinstance(v, dict):
                t.add_row(k, ", ".join(f"{kk}={vv:.4g}" if isinstance(vv, float) else
                                       f"{kk}={vv}" for kk, vv in list(v.items())[:6]))
    console.print(t)
    from .report import environment, write_report

    figs = [Path(p) for p in paths if str(p).endswith(".png")]
    write_report(out, title="tot-bench track", env=environment(), command=command, wall_s=0.0,
                 summary=None, figures=figs, tables=[Path(p) for p in js], failures=[])
    console.print(f"wrote {len(paths)} files to {out}")
    return 0


def _errata_outputs(out: Path, model: Any, console: Any, command: str, table: bool = True
                    ) -> tuple[list[Path], list[Path], list[str]]:
    """Evaluate the errata, print the table, write errata.csv/json/png; return (figures,
    tables, failures) (:func:`benchmarks.errata.write_errata`)."""
    from .errata import write_errata

    return write_errata(out, model, console, command, table)


def cmd_errata(args: argparse.Namespace, console: Any, command: str) -> int:
    from .errata import errata_command

    m = _model_arg(args.vehicle_name) if args.vehicle_name else None
    return EXIT_DISAGREE if errata_command(args.out, m, console, command) else 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tot-bench``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    typed = "tot-bench " + " ".join(shlex.quote(a) for a in argv)
    if not any(a in COMMANDS for a in argv) and not any(a in ("-h", "--help") for a in argv):
        argv = ["compare", "--with-speed", "--with-errata"] + argv  # the default suite
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    console = _console()
    command = "tot-bench " + " ".join(shlex.quote(a) for a in argv)
    if command != typed.rstrip():
        command = f"{typed.rstrip()}  (= {command})"
    try:
        return int(args.func(args, console, command))
    except KeyboardInterrupt:
        console.print("[yellow]interrupted: finished cases are saved; re-run to resume[/]")
        return EXIT_INTERRUPTED
    except (ValueError, OSError) as exc:  # bad vehicle file, bad parameter, unreadable path
        console.print(f"[bold red]tot-bench: error:[/] {type(exc).__name__}: {exc}")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
