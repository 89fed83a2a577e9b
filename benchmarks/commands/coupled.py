"""``tot-bench coupled``: the closed form against the minimum-time turn of the coupled vehicle
(the work is :mod:`benchmarks.coupled`)."""

from __future__ import annotations

import argparse
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    RUDDER_RATE_RANGE,
    UNITS_TEXT,
    Parents,
    bounded_float,
    coupled_vehicles_of,
    degree_list,
    describe,
    number_list,
    or_none,
)

NAME = "coupled"


def _degrees(xs: tuple[float, ...]) -> str:
    return ",".join(f"{x:g}" for x in xs)


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    from ..coupled import DEFAULT_DEGREES, DEFAULT_RATES_DEG_S, FIGURE_DEGREES, QUICK, RATE_DEGREES

    p = subparsers.add_parser(
        NAME, help="the closed form against the minimum-time turn of the coupled vehicle",
        parents=[parents.out, parents.coupled, parents.degrees, parents.quick, parents.speed,
                 parents.figures, parents.progress],
        description=describe(
            "For each coupled vehicle of tot_vehicle (docs/vehicle.md) and each heading "
            "change: the coupled optimum T* (tot_numeric.solve_min_time_turn, ending straight "
            "with r = v = 0, and ending on the heading with r = 0) and its structure; the "
            "closed form's T (plan()) on the frozen-sway and steady-turn reductions (rudder "
            "input) and its ratio to T*; that rudder plan run open loop on the coupled model "
            "(heading, rate and sway at its T, where it settles); with rudder rate limits, "
            "how T* grows. Tables, figures and report.md in OUT/coupled.",
            f"--degrees without it: {_degrees(DEFAULT_DEGREES)}. --quick (the default "
            f"suite's part): --degrees {_degrees(QUICK['degrees'])} (unless given), one rate "
            f"limit {_degrees(QUICK['rates'])} deg/s at {_degrees(QUICK['rate_degrees'])} "
            "deg, figures at 90 deg; --speed: also the solver's time from cold, with the "
            "NLPs cached and re-solved warm with a new target (OUT/coupled/"
            "coupled_speed.json).",
            "Check (exit status 1 when one fails): every coupled optimum is verified by "
            "tot_numeric (independent re-integration of its rudder schedule, Pontryagin's "
            "switching function, not above the discovery collocation). Ctrl-C: exit 130, "
            "the finished rows are in OUT/coupled/coupled.jsonl.", UNITS_TEXT))
    lo, hi = RUDDER_RATE_RANGE
    rate = bounded_float(lo, hi, "a rudder rate limit in deg/s")
    p.add_argument("--rudder-rates", dest="rates", default=None, metavar="LIST",
                   type=or_none(number_list(rate, f"rudder rates in deg/s in [{lo:g}, {hi:g}]")),
                   help=f"rudder rate limits (deg/s, each in [{lo:g}, {hi:g}]) of the "
                        "rudder-rate table, comma separated, or 'none'; without it "
                        f"{_degrees(DEFAULT_RATES_DEG_S)} (--quick: {_degrees(QUICK['rates'])})")
    p.add_argument("--rudder-rate-degrees", dest="rate_degrees", type=degree_list,
                   default=None, metavar="LIST",
                   help="heading changes (deg) of the rudder-rate table; without it "
                        f"{_degrees(RATE_DEGREES)} (--quick: {_degrees(QUICK['rate_degrees'])})")
    p.add_argument("--figure-degrees", type=or_none(degree_list), default=None, metavar="LIST",
                   help="heading changes (deg) with trajectory and path figures, or 'none'; "
                        f"without it {_degrees(FIGURE_DEGREES)}")
    return p


def interrupted(args: argparse.Namespace) -> str:
    from .options import kept_message

    return kept_message(args.out / NAME / "coupled.jsonl", "row(s)", resumes=False)


def settings_of(args: argparse.Namespace) -> Any:
    """The :class:`benchmarks.coupled.CoupledRun` of the parsed options."""
    from ..coupled import QUICK, CoupledRun

    base = CoupledRun(vehicles={}, **(QUICK if args.quick else {}))
    return CoupledRun(
        vehicles=coupled_vehicles_of(args),
        degrees=args.degrees if args.degrees is not None else base.degrees,
        rates=args.rates if args.rates is not None else base.rates,
        rate_degrees=args.rate_degrees if args.rate_degrees is not None else base.rate_degrees,
        figure_degrees=(args.figure_degrees if args.figure_degrees is not None
                        else base.figure_degrees),
        speed=args.speed, figures=not args.no_figures, progress=not args.no_progress)


def run(args: argparse.Namespace, console: Any) -> int:
    from ..coupled import execute
    from .options import print_failures, say

    part = execute(settings_of(args), args.out, console, args.command_line)
    if part.failures:
        print_failures(console, list(part.failures))
        return EXIT_DISAGREE
    say(console, "every coupled optimum verified", "bold green")
    return EXIT_OK
