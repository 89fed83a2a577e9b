"""``tot-bench plot``: one manoeuvre, like the paper's Fig. 2."""

from __future__ import annotations

import argparse
from typing import Any

from .options import (
    EXIT_OK,
    UNITS_TEXT,
    Parents,
    describe,
    figure_name,
    heading_deg,
    one_vehicle,
    rate_deg,
    rate_limit,
    say,
)

NAME = "plot"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="one manoeuvre: torque, rate, acceleration, heading",
        parents=[parents.out, parents.vehicle, parents.numeric, parents.intervals],
        description=describe(
            "One manoeuvre (psi0, r0) -> (psi3, r3) with |r| <= r_max: the closed form "
                    "plan() against the Ipopt solution (and the paper's three-period equations "
                    "when the move is long for the rate limit), as torque (N m), yaw rate "
                    "(rad/s), yaw acceleration (rad/s^2) and heading (rad) against time (s).",
            UNITS_TEXT))
    p.add_argument("--psi0", type=heading_deg, default=0.0, metavar="DEG",
                   help="start heading (deg)")
    p.add_argument("--psi3", type=heading_deg, default=None, metavar="DEG",
                   help="target heading (deg); without it psi0 + 3 D, a long move with all "
                        "three periods (D: see 'tot-bench compare --help')")
    p.add_argument("--r0", type=rate_deg, default=0.0, metavar="DEG_PER_S",
                   help="start yaw rate (deg/s)")
    p.add_argument("--r3", type=rate_deg, default=0.0, metavar="DEG_PER_S",
                   help="final yaw rate (deg/s)")
    p.add_argument("--rmax", type=rate_limit, default="auto", metavar="DEG_PER_S",
                   help="yaw-rate limit r_max in deg/s (> 0), 'none', or 'auto' "
                        "(0.8 x the vehicle's reference rate r_ref, its smaller terminal rate)")
    p.add_argument("--method", choices=("multiphase", "collocation"), default="multiphase",
                   help="the numeric method to draw")
    p.add_argument("--name", type=figure_name, default="plot.png",
                   help="figure file name in OUT (.png, .pdf or .svg)")
    return p


def run(args: argparse.Namespace, console: Any) -> int:
    from tot_closedform import plan

    from .. import interrupt, plots
    from ..cases import long_move_distance, reference_rate
    from ..runner import _rel, get_solver, paper_construction

    veh = one_vehicle(args)
    m = veh.model
    rr = reference_rate(m)
    rm = 0.8 * rr if args.rmax == "auto" else args.rmax
    psi3 = args.psi3
    if psi3 is None:
        psi3 = args.psi0 + 3.0 * long_move_distance(m, rm if rm is not None else 0.8 * rr)
    if psi3 == args.psi0 and args.r3 == args.r0:
        raise ValueError("nothing to plot: the start state is the target (psi3 = psi0 and "
                         "r3 = r0, T* = 0)")
    solver = get_solver(args.method, args.intervals if args.method == "collocation" else None,
                        tuple(args.ipopt or ()))
    try:  # bad input (a rate beyond a terminal rate...) raises here, before any solve
        T = plan(m, args.psi0, psi3, args.r0, args.r3, rm).duration
        res = solver.solve(m, args.psi0, psi3, args.r0, args.r3, rm,
                           initial_guess="search" if args.cold else None)
    except ValueError as exc:
        raise ValueError(f"{_option_of(exc)}: {exc} (rad, rad/s)") from None
    interrupt.checkpoint()
    if interrupt.is_interrupt_status(str(res.status), str(res.message)):
        raise KeyboardInterrupt
    pt = None
    if rm is not None:
        try:
            pt = paper_construction(m, args.psi0, psi3, args.r0, args.r3, rm)
        except ValueError:  # a short move (the paper hands it to a solver), or a = 0
            pt = None
    path = plots.plot_trajectory(m, args.psi0, psi3, args.r0, args.r3, rm, res,
                                 args.out / args.name, paper=pt)
    say(console, f"{m.name or veh.spec}: T* = {T:.12g} s (plan), Ipopt {args.method} "
                 f"{res.duration:.12g} s (rel {_rel(res.duration, T):+.2e}, {res.status})"
                 + (f", paper {pt.duration:.12g} s" if pt is not None else ""))
    if not res.success:
        say(console, f"note: the Ipopt solution did not succeed: {res.message}", "yellow")
    say(console, f"wrote {path}")
    return EXIT_OK


def _option_of(exc: Exception) -> str:
    """The option behind a planner error (its parameter: psi0, psi3, r0, r3, r_max)."""
    import math

    name = str(getattr(exc, "name", "") or "")
    opt = {"psi0": ("--psi0", "deg"), "psi3": ("--psi3", "deg"), "r0": ("--r0", "deg/s"),
           "r3": ("--r3", "deg/s"), "r_max": ("--rmax", "deg/s")}.get(name)
    if opt is None:
        return "the manoeuvre (--psi0, --psi3, --r0, --r3, --rmax)"
    try:
        return f"{opt[0]} {math.degrees(float(exc.value)):g} {opt[1]}"
    except (TypeError, ValueError, AttributeError):
        return opt[0]
