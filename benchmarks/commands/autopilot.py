"""``tot-bench autopilot``: the time-optimal autopilot against SMC / ST-SMC tracking and a step
(the work is :mod:`benchmarks.autopilot`)."""

from __future__ import annotations

import argparse
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    UNITS_TEXT,
    Parents,
    _checked,
    bounded_float,
    coupled_vehicles_of,
    describe,
    print_failures,
    say,
)

NAME = "autopilot"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    from ..autopilot import DEFAULT_TURNS, QUICK_COUPLED, QUICK_TURNS

    def degs(xs: tuple[float, ...]) -> str:
        return ",".join(f"{x:g}" for x in xs)

    p = subparsers.add_parser(
        NAME, help="the time-optimal autopilot against SMC / ST-SMC tracking",
        parents=[parents.out, parents.coupled, parents.degrees, parents.quick,
                 parents.figures, parents.progress],
        description=describe(
            "The time-optimal autopilot (tot_control.autopilot, docs/autopilot.md) against "
            "SMC and ST-SMC tracking a derated plan and SMC on a step command, all sampled at "
            "--sample-time, on the paper's vehicle under the Simulation 2-3 uncertainty (the "
            "time-varying plant and the eight corners) and on each coupled vehicle with a "
            "model identified by tot_identify from one zig-zag log: arrival time and its ratio "
            "to the plant's own optimum T*, overshoot, command variation in the hold. Tables, "
            "CSV/JSON, one figure per plant group and report.md in OUT/autopilot.",
            f"--degrees without it: {degs(DEFAULT_TURNS)}. --quick (the default suite's "
            f"part): --degrees {degs(QUICK_TURNS)} (unless given), the paper's time-varying "
            "plant and two corners, and of the coupled vehicles "
            f"{', '.join(QUICK_COUPLED)} (unless --coupled-presets is given).",
            "Checks (exit status 1 when one fails or cannot be evaluated), applied to every "
            "plant run and listed per plant: on each of the paper's plants the autopilot "
            "arrives no later than SMC tracking the derated plan and holds without a limit "
            "cycle; on each coupled vehicle (a preset or a file) it arrives within 1.10 T* on "
            "turns of 45 deg or more, overshoots at most 1 deg and its rudder varies by less "
            "than 1 deg/s in the hold. Ctrl-C: exit "
            "130, the finished simulations are in OUT/autopilot/autopilot.jsonl.", UNITS_TEXT))
    p.add_argument("--sample-time", type=sample_period, default=0.02, metavar="S",
                   help="controller sample period (s), in (0, 1]")
    p.add_argument("--band", type=bounded_float(0.0, 180.0, "an arrival band in deg",
                                                lo_open=True, hi_open=True),
                   default=0.5, metavar="DEG",
                   help="arrival band (deg; below half the smallest turn)")
    p.add_argument("--no-paper", action="store_true", help="leave out the paper's vehicle")
    return p


def sample_period(text: str) -> float:
    """A controller sample period (s) in (0, 1]: a heading autopilot samples well inside the
    vehicle's yaw time constants (a longer period diverges on REMUS at 5 s)."""
    return _checked(text, lambda v: 0.0 < v <= 1.0, "a period in (0, 1] s")


def interrupted(args: argparse.Namespace) -> str:
    from .options import kept_message

    return kept_message(args.out / NAME / "autopilot.jsonl", "simulation(s)", resumes=False)


def settings_of(args: argparse.Namespace) -> Any:
    """The :class:`benchmarks.autopilot.AutopilotRun` of the parsed options."""
    from ..autopilot import DEFAULT_TURNS, QUICK_COUPLED, QUICK_TURNS, AutopilotRun

    default = list(QUICK_COUPLED) if args.quick else None
    return AutopilotRun(
        coupled=coupled_vehicles_of(args, default) if args.coupled_presets != [] or
        args.coupled_vehicle else {},
        turns=tuple(args.degrees or (QUICK_TURNS if args.quick else DEFAULT_TURNS)),
        paper=not args.no_paper, quick=args.quick, sample_time=args.sample_time,
        band_deg=args.band, figures=not args.no_figures, progress=not args.no_progress)


def run(args: argparse.Namespace, console: Any) -> int:
    from ..autopilot import execute

    cfg = settings_of(args)
    if not cfg.paper and not cfg.coupled:
        raise ValueError("nothing to simulate: --no-paper and --coupled-presets none")
    if not cfg.band_deg < 0.5 * min(cfg.turns):
        raise ValueError(f"--band {cfg.band_deg:g} deg is not allowed: must be below half the "
                         f"smallest turn ({0.5 * min(cfg.turns):g} deg), or arrival means "
                         "nothing")
    part = execute(cfg, args.out, console, args.command_line)
    if part.failures:
        print_failures(console, list(part.failures))
        return EXIT_DISAGREE
    say(console, "every check passed", "bold green")
    return EXIT_OK
