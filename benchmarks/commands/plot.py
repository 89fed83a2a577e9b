"""``tot-bench plot``: one manoeuvre, like the paper's Fig. 2."""

from __future__ import annotations

import argparse
from typing import Any

from .options import (
    EXIT_OK,
    Parents,
    describe,
    figure_name,
    finite_float,
    positive_int,
    rate_limit,
    say,
)

NAME = "plot"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="one manoeuvre: torque, rate, acceleration, heading",
        parents=[parents.out, parents.vehicle, parents.numeric],
        description=describe(
            "One manoeuvre (psi0, r0) -> (psi3, r3) with |r| <= r_max: the closed form "
                    "plan() against the Ipopt solution (and the paper's three-period equations "
                    "when the move is long for the rate limit), as torque (N m), yaw rate "
                    "(rad/s), yaw acceleration (rad/s^2) and heading (rad) against time (s)."))
    p.add_argument("--psi0", type=finite_float, default=0.0, help="start heading (rad)")
    p.add_argument("--psi3", type=finite_float, default=None,
                   help="target heading (rad); default: psi0 + 3 D, a long move with all three "
                        "periods (D: see 'tot-bench compare --help')")
    p.add_argument("--r0", type=finite_float, default=0.0, help="start yaw rate (rad/s)")
    p.add_argument("--r3", type=finite_float, default=0.0, help="final yaw rate (rad/s)")
    p.add_argument("--rmax", type=rate_limit, default="auto", metavar="RAD_PER_S",
                   help="yaw-rate limit r_max in rad/s (> 0), 'none', or 'auto' "
                        "(0.8 x the vehicle's reference rate r_ref, its smaller terminal rate)")
    p.add_argument("--method", choices=("multiphase", "collocation"), default="multiphase",
                   help="the numeric method to draw")
    p.add_argument("--N", dest="intervals", type=positive_int, default=50, metavar="N",
                   help="collocation intervals N (with --method collocation)")
    p.add_argument("--name", type=figure_name, default="plot.png",
                   help="figure file name in OUT (.png, .pdf or .svg)")
    return p


def run(args: argparse.Namespace, console: Any) -> int:
    from tot_closedform import plan

    from .. import interrupt, plots
    from ..cases import long_move_distance, reference_rate
    from ..runner import _rel, get_solver, paper_construction

    m = args.vehicle.model
    rr = reference_rate(m)
    rm = 0.8 * rr if args.rmax == "auto" else args.rmax
    psi3 = args.psi3
    if psi3 is None:
        psi3 = args.psi0 + 3.0 * long_move_distance(m, rm if rm is not None else 0.8 * rr)
    if psi3 == args.psi0 and args.r3 == args.r0:
        raise ValueError("nothing to plot: the start state is the target (psi3 = psi0 and "
                         "r3 = r0, T* = 0)")
    T = plan(m, args.psi0, psi3, args.r0, args.r3, rm).duration  # bad input raises here
    solver = get_solver(args.method, args.intervals if args.method == "collocation" else None,
                        tuple(args.ipopt or ()))
    res = solver.solve(m, args.psi0, psi3, args.r0, args.r3, rm,
                       initial_guess="search" if args.cold else None)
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
    say(console, f"{m.name or args.vehicle.spec}: T* = {T:.12g} s (plan), Ipopt {args.method} "
                 f"{res.duration:.12g} s (rel {_rel(res.duration, T):+.2e}, {res.status})"
                 + (f", paper {pt.duration:.12g} s" if pt is not None else ""))
    if not res.success:
        say(console, f"note: the Ipopt solution did not succeed: {res.message}", "yellow")
    say(console, f"wrote {path}")
    return EXIT_OK
