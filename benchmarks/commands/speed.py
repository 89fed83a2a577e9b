"""``tot-bench speed``: closed form vs numeric re-solves vs Ruckig, as ratios."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from .options import (
    EXIT_OK,
    REPEATS_MAX,
    Parents,
    describe,
    one_vehicle,
    repeat_count,
    say,
)

NAME = "speed"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="closed form vs numeric re-solves vs Ruckig, as ratios",
        parents=[parents.out, parents.vehicle, parents.quick, parents.intervals],
        description=describe(
            "Median time per call of the closed form (scalar and batch), trajectory "
                    "evaluation, the numeric re-solves and Ruckig on the double-integrator "
                    "limit, side by side in one run, as ratios to plan(). Measurements only: "
                    "no pass/fail check.",
            "--quick (the default suite's part): fewer manoeuvres and repeats."))
    p.add_argument("--repeats", type=repeat_count, default=7,
                   help=f"timing repeats (the median is reported; at most {REPEATS_MAX})")
    return p


def speed_table(speed: dict[str, Any]) -> Any:
    """The speed entries as a Rich table (plain-text cells)."""
    from ..report import text_table

    rows = []
    for e in speed["entries"]:
        v = e["median_s"]
        per = "-" if not math.isfinite(v) else (f"{v * 1e9:.1f} ns" if v < 1e-6 else
                                                f"{v * 1e6:.2f} us" if v < 1e-3 else
                                                f"{v * 1e3:.2f} ms")
        r = e.get("ratio")
        rows.append((e["name"], per, "-" if r is None or not math.isfinite(r) else f"{r:.3g}",
                     str(e.get("note", ""))))
    return text_table(f"Speed on {speed['checks'].get('vehicle')} (medians)",
                      ("what", ("per call", "right"), ("ratio to plan()", "right"), "note"),
                      rows)


def run(args: argparse.Namespace, console: Any) -> int:
    from .. import interrupt, plots
    from ..report import environment, write_csv, write_json, write_report
    from ..speed import run_speed

    t0 = time.perf_counter()
    veh = one_vehicle(args)
    m = veh.model
    say(console, f"speed: timing every method on {m.name or veh.spec} "
                 f"({'quick' if args.quick else f'{args.repeats} repeats'}) ...")
    sp = run_speed(m, repeats=args.repeats, quick=args.quick, coll_n=args.intervals)
    interrupt.checkpoint()
    console.print(speed_table(sp))
    out = args.out
    env = environment()
    tables = [write_csv(out / "speed.csv", sp["entries"]),
              write_json(out / "speed.json", {"command": args.command_line, "environment": env,
                                              **sp})]
    fig = plots.plot_speed(sp["entries"], out / "speed.png")
    ch = sp.get("checks", {})
    extra = ["Measured side by side (not checked): "
             + "; ".join(f"`{k}` = {v:.3g}" for k, v in ch.items() if isinstance(v, float))
             + " (relative differences of the arrival times)."] if any(
                 isinstance(v, float) for v in ch.values()) else []
    write_report(out, title="tot-bench speed", env=env, command=args.command_line,
                 wall_s=time.perf_counter() - t0, summary=None, figures=[fig], tables=tables,
                 failures=[], speed=sp["entries"], checks=[], extra=extra)
    say(console, f"wrote {out}/speed.csv, speed.json, speed.png, report.md")
    return EXIT_OK
