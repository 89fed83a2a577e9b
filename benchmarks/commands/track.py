"""``tot-bench track``: closed-loop simulations of tot_control with figures."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from .options import EXIT_OK, EXIT_USAGE, Parents, describe, say

NAME = "track"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="closed-loop simulations of tot_control with figures",
        parents=[parents.out, parents.progress],
        description=describe(
            "The paper's Simulations 1-3 (SMC and ST-SMC tracking a time-optimal "
                    "reference) with the comparisons (PID, printed gains, noise, sampling) and, "
                    "unless --no-sweep, the derating sweep; figures and metrics in OUT/track. "
                    "Measurements only: no pass/fail check."))
    p.add_argument("--no-sweep", action="store_true",
                   help="skip the derating and sampling-noise sweeps (faster)")
    return p


def _metric_cell(k: str, v: Any) -> str:
    return f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"


def run(args: argparse.Namespace, console: Any) -> int:
    from rich.table import Table
    from rich.text import Text

    from .. import interrupt
    from ..report import environment, write_report

    try:
        from tot_control.figures import write_paper_figures
    except ImportError as exc:
        say(console, f"tot_control.figures is not available: {exc}", "red")
        return EXIT_USAGE
    t0 = time.perf_counter()
    out = args.out / "track"
    what = ("track: simulating the paper's Simulations 1-3 and the comparisons"
            + ("" if args.no_sweep else ", then the derating and noise sweeps"))
    if args.no_progress or not console.is_terminal:
        say(console, what + " ...")
        paths = write_paper_figures(out, sweep=not args.no_sweep)
    else:
        with console.status(Text(what + " ... 0 s"), spinner="dots") as st:
            import threading

            stop = threading.Event()

            def tick() -> None:  # the elapsed time, so that a long run visibly progresses
                while not stop.wait(1.0):
                    st.update(Text(f"{what} ... {time.perf_counter() - t0:.0f} s"))

            th = threading.Thread(target=tick, daemon=True)
            th.start()
            try:
                paths = write_paper_figures(out, sweep=not args.no_sweep)
            finally:
                stop.set()
    interrupt.checkpoint()
    t = Table(title=Text("Closed-loop tracking (tot_control, paper Simulations 1-3)"),
              header_style="bold")
    t.add_column("run")
    t.add_column("metrics (the first six; all in tot_control_metrics.json)")
    js = [Path(p) for p in paths if str(p).endswith(".json")]
    if js:
        data = json.loads(js[0].read_text())
        runs = data.get("runs", data)
        for k, v in runs.items():
            if isinstance(v, dict):
                t.add_row(Text(k), Text(", ".join(_metric_cell(kk, vv)
                                                  for kk, vv in list(v.items())[:6])))
    console.print(t)
    figs = [Path(p) for p in paths if str(p).endswith(".png")]
    wall = time.perf_counter() - t0
    write_report(out, title="tot-bench track", env=environment(), command=args.command_line,
                 wall_s=wall, summary=None, figures=figs, tables=js, failures=[], checks=[])
    say(console, f"wrote {len(paths)} files and report.md to {out}  ({wall:.1f} s)")
    return EXIT_OK
