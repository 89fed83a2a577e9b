"""``tot-bench autopilot``: the time-optimal autopilot against SMC / ST-SMC tracking and a step
(the work is :mod:`benchmarks.autopilot`)."""

from __future__ import annotations

import argparse
import math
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
    from .. import autopilot as A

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
            "model identified by tot_identify from one zig-zag log; then the autopilot alone on "
            "each coupled vehicle behind a lagged (and rate-limited) fin of the flipped command "
            "sign "
            f"({_fins(A.FINS)}; --quick: {_fins(A.QUICK_FINS)}), its model fitted from one "
            "command-only log and flown with the fitted model's actuator (its sign, lag and "
            "rate limit, fitted with the coupled vehicle: fit_vehicle(..., actuator='rate'); "
            "nothing declared by hand). Beside them on every coupled plant the nonlinear MPC "
            "(tot_control.TimeOptimalMPC, docs/mpc.md), given the coupled vehicle itself with "
            "the plant's fin (its design; the others get the fitted yaw model), warmed up "
            "before each run (its cold solve) so that every call in the loop is warm "
            "(--no-mpc: without it; the first run compiles each vehicle's solver, about 1 min, "
            "then cached in ~/.cache/tot/mpc). Without --quick also the two truths tot did not "
            f"write ({', '.join(A.TRUTH_PLANTS)}: benchmarks.truths; --no-truths: without "
            "them), flown as the plants themselves: the autopilot, SMC and ST-SMC on the yaw "
            "model fitted from one command-only zig-zag log of each, the MPC on the vehicle "
            "tot_identify.fit_vehicle fits from a zig-zag and a turn log, T* the truth's own "
            "optimum by "
            "collocation on its own equations; needs scipy. Per turn: "
            "the arrival (into --band) and the settling (0.05 deg and 0.05 deg/s) as ratios to "
            "the plant's own optimum T* that ends exactly at rest (actuator-aware), overshoot, "
            "command and rudder variation in the hold, and for the MPC its wall time per call "
            "(median, 99th percentile), its warm-up and its fallbacks. Tables, CSV/JSON, one "
            "figure per plant and report.md in OUT/autopilot.",
            f"--degrees without it: {degs(A.DEFAULT_TURNS)}. --quick (the default suite's "
            f"part): --degrees {degs(A.QUICK_TURNS)} (unless given), the paper's time-varying "
            "plant and two corners, and of the coupled vehicles "
            f"{', '.join(A.QUICK_COUPLED)} (unless --coupled-presets is given); the MPC on one "
            f"plant only ({'; '.join(A.QUICK_MPC)}: its first compilation is the quick run's "
            "largest cost).",
            "Checks (exit status 1 when one fails or cannot be evaluated), applied to every "
            "plant run and listed per plant: on each of the paper's plants the autopilot "
            "arrives no later than SMC tracking the derated plan and holds without a limit "
            "cycle; on each coupled plant (a preset or a file, behind its own fin or a lagged, "
            "rate-limited one) at 45, 90, 180 deg it settles within 1.15 T*, overshoots at "
            "most 1 deg and its rudder varies by less than 1 deg/s in the hold; behind the "
            "0.1 s, 30 deg/s fin (issue 19) the MPC on every turn arrives and stays, settles "
            "within 1.05 T*, overshoots at most 0.5 deg, its rudder varies by less than 1 deg/s "
            "in the hold, its median call takes at most 5 ms and its 99th percentile at most "
            "15 ms (wall time, in the run) and it never falls back; on each truth the "
            "autopilot is held to the coupled criteria above and the MPC arrives and stays and "
            "settles within 1.1 times the truth's own T* on every turn (its overshoot, hold, "
            "times and fallbacks reported); on the other plants the MPC's rows are reported, "
            "not checked. --matrix runs "
            "issue 17's actuator matrix instead (each coupled preset, or those of "
            "--coupled-presets, behind every fin of lag 0, 0.1, 0.3 s, rate limit none, 30, "
            "10 deg/s and sign +1, -1; turns --degrees or 45, 90, 180): OUT/autopilot/matrix.*, "
            "one check per preset (every case). Ctrl-C: exit 130, the finished simulations are "
            "in OUT/autopilot/autopilot.jsonl (matrix.jsonl).", UNITS_TEXT))
    p.add_argument("--sample-time", type=sample_period, default=0.02, metavar="S",
                   help="controller sample period (s), in (0, 1]")
    p.add_argument("--band", type=bounded_float(0.0, 180.0, "an arrival band in deg",
                                                lo_open=True, hi_open=True),
                   default=0.5, metavar="DEG",
                   help="arrival band (deg; below half the smallest turn)")
    p.add_argument("--no-paper", action="store_true", help="leave out the paper's vehicle")
    p.add_argument("--no-fins", action="store_true",
                   help="leave out the coupled plants behind a lagged, rate-limited fin")
    p.add_argument("--no-truths", action="store_true",
                   help="leave out the truths tot did not write (benchmarks.truths; --quick "
                        "leaves them out)")
    p.add_argument("--no-mpc", action="store_true",
                   help="leave out the nonlinear MPC (tot_control.TimeOptimalMPC)")
    p.add_argument("--matrix", action="store_true",
                   help="issue 17's actuator matrix instead (see above)")
    p.add_argument("--actual-rudder", action="store_true",
                   help="with --matrix: the logs also hold the actual rudder angle "
                        "(delta_actual), from which the fit identifies the lag and the rate "
                        "limit (the default logs hold the command only)")
    p.add_argument("--mpc", action="store_true",
                   help="issue 19's MPC acceptance run instead: the autopilot and the MPC "
                        "(tot_control.TimeOptimalMPC) on each coupled vehicle (REMUS 100, NPS "
                        "AUV, or --coupled-presets/--coupled-vehicle) behind a 0.1 s, 30 "
                        "deg/s fin of sign -1 only, turns --degrees (default 10, 45, 90, "
                        "180; --quick 45, 90), no paper plants; the same tables, checks and "
                        "files as without it")
    return p


def _fins(fins: tuple[tuple[float, float | None, int], ...]) -> str:
    return "; ".join(f"{lag:g} s, " + ("no rate limit" if rate is None else f"{rate:g} deg/s")
                     + f", sign {sign:+d}" for lag, rate, sign in fins)


def sample_period(text: str) -> float:
    """A controller sample period (s) in (0, 1]: a heading autopilot samples well inside the
    vehicle's yaw time constants (a longer period diverges on REMUS at 5 s)."""
    return _checked(text, lambda v: 0.0 < v <= 1.0, "a period in (0, 1] s")


def interrupted(args: argparse.Namespace) -> str:
    from .options import kept_message

    return kept_message(args.out / NAME / "autopilot.jsonl", "simulation(s)", resumes=False)


def settings_of(args: argparse.Namespace) -> Any:
    """The :class:`benchmarks.autopilot.AutopilotRun` of the parsed options."""
    from ..autopilot import (
        DEFAULT_TURNS,
        FINS,
        QUICK_COUPLED,
        QUICK_FINS,
        QUICK_MPC,
        QUICK_TURNS,
        TRUTH_PLANTS,
        AutopilotRun,
    )

    default = list(QUICK_COUPLED) if args.quick else None
    return AutopilotRun(
        coupled=coupled_vehicles_of(args, default) if args.coupled_presets != [] or
        args.coupled_vehicle else {},
        turns=tuple(args.degrees or (QUICK_TURNS if args.quick else DEFAULT_TURNS)),
        paper=not args.no_paper, quick=args.quick, sample_time=args.sample_time,
        band_deg=args.band, figures=not args.no_figures, progress=not args.no_progress,
        fins=() if args.no_fins else (QUICK_FINS if args.quick else FINS),
        mpc=False if args.no_mpc else (QUICK_MPC if args.quick else True),
        truths=() if args.quick or args.no_truths else TRUTH_PLANTS)


def run(args: argparse.Namespace, console: Any) -> int:
    from ..autopilot import execute

    if args.matrix and args.mpc:
        raise ValueError("--matrix and --mpc are two runs: give one")
    if args.actual_rudder and not args.matrix:
        raise ValueError("--actual-rudder is a --matrix option: give --matrix too")
    if args.matrix:
        return _run_matrix(args, console)
    cfg = mpc_settings_of(args) if args.mpc else settings_of(args)
    if not cfg.paper and not cfg.coupled and not cfg.truths:
        raise ValueError("nothing to simulate: " + (
            "--mpc with --coupled-presets none" if args.mpc else
            "--no-paper and --coupled-presets none" + ("" if args.quick else " and --no-truths")))
    if cfg.truths:
        import importlib.util

        if importlib.util.find_spec("scipy") is None:
            raise ValueError("the truths' T* is verified with scipy, which is not installed: "
                             "pip install 'tot[test]', or give --no-truths")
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


def _run_matrix(args: argparse.Namespace, console: Any) -> int:
    from ..autopilot_matrix import TURNS_DEG, execute_matrix

    if args.coupled_vehicle:
        raise ValueError("--coupled-vehicle is not allowed with --matrix: the matrix runs "
                         "presets (--coupled-presets)")
    if args.sample_time != 0.02 or args.band != 0.5:
        raise ValueError("--sample-time and --band are not allowed with --matrix: it runs "
                         "at 20 ms with the 0.5 deg band of issue 17")
    presets = ("remus100_prestero", "npsauv_healey")
    if args.coupled_presets:
        presets = tuple(args.coupled_presets)
    if not presets:
        raise ValueError("nothing to simulate: --matrix with --coupled-presets none")
    part = execute_matrix(presets, tuple(args.degrees or TURNS_DEG), args.out, console,
                          args.command_line, progress=not args.no_progress,
                          actual_rudder=args.actual_rudder)
    if part.failures:
        print_failures(console, list(part.failures))
        return EXIT_DISAGREE
    say(console, "every check passed", "bold green")
    return EXIT_OK


def mpc_settings_of(args: argparse.Namespace) -> Any:
    """The :class:`benchmarks.autopilot.AutopilotRun` of ``--mpc``: issue 19's acceptance run,
    each coupled vehicle (``--coupled-presets``, default REMUS 100 and the NPS AUV, and
    ``--coupled-vehicle``) behind the
    0.1 s, 30 deg/s fin of sign -1 only, the autopilot and the MPC on each, no paper plants."""
    from tot_closedform import Actuator

    from ..autopilot import DEFAULT_TURNS, MPC_FIN, QUICK_TURNS, AutopilotRun

    if args.no_mpc:
        raise ValueError("--mpc and --no-mpc contradict each other: give one")
    fin = Actuator(sign=-1, time_constant=MPC_FIN[0], rate_limit=math.radians(MPC_FIN[1]))
    presets = coupled_vehicles_of(args, ["remus100_prestero", "npsauv_healey"])
    return AutopilotRun(coupled={n: v.replace(actuator=fin) for n, v in presets.items()},
                        turns=tuple(args.degrees or (QUICK_TURNS if args.quick
                                                     else DEFAULT_TURNS)),
                        paper=False, quick=args.quick, sample_time=args.sample_time,
                        band_deg=args.band, figures=not args.no_figures,
                        progress=not args.no_progress, fins=(), mpc=True)
