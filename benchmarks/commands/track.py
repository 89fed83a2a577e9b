"""``tot-bench track``: closed-loop simulations of tot_control with figures."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from .options import EXIT_OK, Parents, describe, say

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
    from tot_control.figures import write_paper_figures

    from .. import interrupt
    from ..engine import status_display
    from ..report import environment, text_table, write_report

    t0 = time.perf_counter()
    out = args.out / "track"
    what = ("track: simulating the paper's Simulations 1-3 and the comparisons"
            + ("" if args.no_sweep else ", then the derating and noise sweeps"))
    with status_display(console, what, not args.no_progress):
        paths = write_paper_figures(out, sweep=not args.no_sweep)
    interrupt.checkpoint()
    rows = []
    js = [Path(p) for p in paths if str(p).endswith(".json")]
    if js:
        data = json.loads(js[0].read_text())
        runs = data.get("runs", data)
        rows = [(k, ", ".join(_metric_cell(kk, vv) for kk, vv in list(v.items())[:6]))
                for k, v in runs.items() if isinstance(v, dict)]
    console.print(text_table("Closed-loop tracking (tot_control, paper Simulations 1-3)",
                             ("run", "metrics (the first six; all in tot_control_metrics.json)"),
                             rows))
    figs = [Path(p) for p in paths if str(p).endswith(".png")]
    wall = time.perf_counter() - t0
    write_report(out, title="tot-bench track", env=environment(), command=args.command_line,
                 wall_s=wall, summary=None, figures=figs, tables=js, failures=[], checks=[])
    say(console, f"wrote {len(paths)} files and report.md to {out}  ({wall:.1f} s)")
    return EXIT_OK
