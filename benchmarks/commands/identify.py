"""``tot-bench identify``: fit the planning model to logs; the excitation study; the fit's speed
(the work is :mod:`benchmarks.identify`, ``docs/identification.md``).

Four subcommands, each with only its own options (no option that applies to one mode only and
must be policed in the others): ``identify fit LOG.csv ...`` (the yaw model), ``identify
coupled LOG.csv ... --prior VEHICLE`` (the coupled vehicle), ``identify study`` (which
excitation plans best), ``identify speed`` (the fit's time)."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    NOISE_DEG_MAX,
    UNITS_TEXT,
    Parents,
    Parser,
    bounded_float,
    coupled_vehicle_spec,
    coupled_vehicles_of,
    describe,
    nonnegative_int,
    output_file,
    print_failures,
    readable_file,
    say,
)

NAME = "identify"
#: The subcommands of ``identify`` (``args.mode``).
MODES = ("fit", "coupled", "study", "speed")
#: The rate residuals' weight (s^2): beyond these, one output's residuals vanish next to the
#: other's (and their squares leave the floating-point range).
R_WEIGHT_RANGE = (1e-12, 1e12)


def r_weight(text: str) -> float | str:
    """The weight of the rate residuals: a number in :data:`R_WEIGHT_RANGE` (s^2) or
    ``'auto'``."""
    if text.strip().lower() == "auto":
        return "auto"
    return bounded_float(*R_WEIGHT_RANGE, "a weight in s^2")(text)


def input_bound(sign: int) -> Any:
    """``--u-max`` (``sign`` +1, > 0) or ``--u-min`` (-1, < 0): N m for a torque log, deg for
    a rudder log (the units convention), at most the logs' range 1e50 (SI) in magnitude."""
    from tot_identify.log import VALUE_MAX

    def parse(text: str) -> float:
        lo, hi = (0.0, VALUE_MAX) if sign > 0 else (-VALUE_MAX, 0.0)
        return bounded_float(lo, hi, "an input bound (N m, or deg for a rudder)",
                             lo_open=sign > 0, hi_open=sign < 0)(text)

    parse.__name__ = "input bound"
    return parse


#: ``--toml``: the fitted vehicle's file (in an existing folder).
toml_file = output_file(".toml")


def coupled_prior(text: str) -> Any:
    """A coupled vehicle: a ``tot_vehicle`` preset name, else a vehicle TOML file (loaded
    now)."""
    from tot_vehicle import Vehicle, preset_names

    if text in preset_names():
        return Vehicle.preset(text)
    if not text.lower().endswith(".toml"):
        raise argparse.ArgumentTypeError(f"{text!r} is neither a coupled preset "
                                         f"({', '.join(preset_names())}) nor a .toml file")
    return coupled_vehicle_spec(text).model


def free_list(text: str) -> tuple[str, ...]:
    """Comma-separated coefficient names among ``tot_identify.FITTABLE_COEFFICIENTS``."""
    from tot_identify import FITTABLE_COEFFICIENTS

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in FITTABLE_COEFFICIENTS]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"{text!r}: give distinct names among {','.join(FITTABLE_COEFFICIENTS)}")
    return names


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    from ..identify import STUDY_TURNS_DEG

    common = [parents.out, parents.figures, parents.progress]
    p = subparsers.add_parser(
        NAME, help="fit the planning model to logs (fit, coupled); the study; the fit's speed",
        description=describe(
            "identify fit LOG.csv ...: the yaw model's fit. identify coupled LOG.csv ... "
            "--prior VEHICLE: the coupled vehicle's fit. identify study: which excitation "
            "plans best. identify speed: the fit's time. 'tot-bench identify MODE --help' "
            "lists each one's options (they follow MODE). Everything goes to OUT/identify "
            "with report.md.",
            UNITS_TEXT))
    sub = p.add_subparsers(dest="mode", metavar="MODE", parser_class=Parser, required=True)
    logs_help = "logs to fit together (shared coefficients; docs/identification.md)"
    toml_help = ("the fitted vehicle's TOML (in an existing folder); without it "
                 "OUT/identify/vehicle.toml")
    force_help = "write the TOML even when the fit is not a success"

    fit = sub.add_parser(
        "fit", parents=common, help="the yaw model's output-error fit",
        description=describe(
            "LOG.csv ... (columns t [s], psi [rad|deg], r [rad/s|deg/s], u [N m] or delta "
            "[rad|deg]) -> the output-error fit of r' = a r|r| + b r + u/alpha with shared "
            "coefficients: the coefficients with their standard errors, a vehicle TOML that "
            "tot-bench --vehicle and tot_closedform.load_vehicle read (--toml; written only "
            "for a successful fit unless --force), one figure per log.",
            "Checks (exit status 1 when one fails): the fit is a success by tot_identify's "
            "criteria and its TOML reads back.", UNITS_TEXT))
    fit.add_argument("logs", nargs="+", type=readable_file("log file"), metavar="LOG.csv",
                     help=logs_help)
    fit.add_argument("--toml", type=toml_file, default=None, metavar="FILE", help=toml_help)
    name_help = "the fitted model's (vehicle's) name; without it the TOML's file stem"
    fit.add_argument("--model-name", default=None, metavar="NAME", help=name_help)
    fit.add_argument("--u-max", type=input_bound(1), default=None, metavar="U",
                     help="upper input bound, > 0: N m for torque logs, deg for rudder logs; "
                          "without it max |u| logged")
    fit.add_argument("--u-min", type=input_bound(-1), default=None, metavar="U",
                     help="lower input bound, < 0 (units as --u-max); without it -max |u| "
                          "logged")
    fit.add_argument("--r-weight", type=r_weight, default="auto", metavar="W",
                     help=f"weight of the rate residuals (s^2, in [{R_WEIGHT_RANGE[0]:g}, "
                          f"{R_WEIGHT_RANGE[1]:g}]) or 'auto'")
    fit.add_argument("--fit-method", choices=("output-error", "equation-error"),
                     default="output-error", help="the fit (equation error: a fast start only)")
    fit.add_argument("--input-sign", choices=("auto", "1", "-1"), default="auto",
                     help="sign of the model's input relative to the logged one")
    fit.add_argument("--force", action="store_true", help=force_help)

    cpl = sub.add_parser(
        "coupled", parents=common, help="the coupled vehicle's output-error fit",
        description=describe(
            "LOG.csv ... with v [m/s] and surge [m/s] columns and a delta input -> "
            "tot_identify.fit_vehicle with --prior (a tot_vehicle preset or vehicle TOML) as "
            "the prior; --free chooses the coefficients: the coefficients with their standard "
            "errors and the fitted vehicle's TOML (--toml) that tot_vehicle.Vehicle.from_toml "
            "reads.", "Checks: the fit is a success; the TOML reads back to the fitted "
            "coefficients."))
    cpl.add_argument("logs", nargs="+", type=readable_file("log file"), metavar="LOG.csv",
                     help=logs_help)
    cpl.add_argument("--prior", type=coupled_prior, required=True, metavar="PRESET_OR_TOML",
                     help="the prior vehicle: a tot_vehicle preset name or vehicle TOML")
    cpl.add_argument("--free", type=free_list, default=None, metavar="LIST",
                     help="comma-separated coefficients to fit; without it "
                          "Y_uv,Y_ur,N_uv,N_ur,Y_uud,N_uud (also Y_vv,Y_rr,N_vv,N_rr)")
    cpl.add_argument("--toml", type=toml_file, default=None, metavar="FILE", help=toml_help)
    cpl.add_argument("--model-name", default=None, metavar="NAME", help=name_help)
    cpl.add_argument("--force", action="store_true", help=force_help)

    noise_help = ("heading noise of the synthetic logs (deg, in [0, "
                  f"{NOISE_DEG_MAX:g}]; the rate gets half of it in deg/s)")
    noise = bounded_float(0.0, NOISE_DEG_MAX, "a noise in deg")
    study = sub.add_parser(
        "study", parents=[*common, parents.coupled, parents.degrees],
        help="which excitation plans best (synthetic logs of the coupled vehicles)",
        description=describe(
            "On the coupled vehicles (--coupled-presets, --coupled-vehicle), fits from "
            "zig-zags and full-rudder turns (logs at 20 Hz with --noise-deg noise), and each "
            "fitted model's planned time against the coupled optimum T* on held-out turns "
            "(--degrees; without it " + ",".join(f"{g:g}" for g in STUDY_TURNS_DEG) + "); "
            "last, per vehicle, the coupled fit and its own T* over the truth's.",
            "Check: every T* verified. Ctrl-C: exit 130; the finished rows are in "
            "OUT/identify/identify_study.jsonl.", UNITS_TEXT))
    for q in (study, sub.add_parser(
            "speed", parents=common, help="the fit's wall and CPU time (a measurement)",
            description=describe("Fits of 60 s logs at 20 Hz on each yaw preset: wall and "
                                 "CPU time (a measurement, no check; target 2 s)."))):
        q.add_argument("--noise-deg", type=noise, default=0.1, metavar="DEG", help=noise_help)
        q.add_argument("--seed", type=nonnegative_int, default=0, help="the noise seed")
    return p


def interrupted(args: argparse.Namespace) -> str:
    from .options import kept_message

    jsonl = args.out / NAME / "identify_study.jsonl"
    if args.mode == "study" and jsonl.exists():
        return kept_message(jsonl, "study row(s)", resumes=False)
    return "interrupted (nothing is written after Ctrl-C)"


def run(args: argparse.Namespace, console: Any) -> int:
    from tot_identify import load_log

    from ..identify import STUDY_TURNS_DEG, fit_part, speed_part, study_part, vehicle_fit_part
    from ..report import environment, write_report

    t0 = time.perf_counter()
    d = args.out / NAME
    if args.mode in ("fit", "coupled"):
        logs = [load_log(p) for p in args.logs]  # a malformed log: a usage error, now
        toml = args.toml or d / "vehicle.toml"
        name = args.model_name or toml.stem
    if args.mode == "coupled":
        part = vehicle_fit_part(logs, args.prior, d, console, toml=toml, name=name,
                                free=args.free, force=args.force, figures=not args.no_figures,
                                progress=not args.no_progress)
    elif args.mode == "fit":
        sign: Any = args.input_sign if args.input_sign == "auto" else int(args.input_sign)
        rudder = all(lg.input_kind == "rudder" for lg in logs)
        u_max, u_min = args.u_max, args.u_min
        if rudder:  # the bounds were given in deg (the units convention), the logs hold rad
            u_max = None if u_max is None else math.radians(u_max)
            u_min = None if u_min is None else math.radians(u_min)
        part = fit_part(logs, d, console, toml=toml, name=name, u_max=u_max, u_min=u_min,
                        r_weight=args.r_weight, method=args.fit_method, input_sign=sign,
                        force=args.force, figures=not args.no_figures,
                        progress=not args.no_progress)
    elif args.mode == "study":
        part = study_part(coupled_vehicles_of(args), d, console, args.command_line,
                          noise_deg=args.noise_deg, seed=args.seed,
                          turns_deg=tuple(args.degrees or STUDY_TURNS_DEG),
                          figures=not args.no_figures, progress=not args.no_progress)
    else:
        part = speed_part(d, console, args.command_line, noise_deg=args.noise_deg,
                          seed=args.seed)
    wall = time.perf_counter() - t0
    write_report(d, title=f"tot-bench identify {args.mode}", env=environment(),
                 command=args.command_line, wall_s=wall, summary=None, figures=part.figures,
                 tables=part.tables, failures=part.failures, checks=part.checks,
                 extra=list(part.summary))
    say(console, f"wrote {d}/report.md, " + ", ".join(p.name for p in [*part.tables,
                                                                       *part.figures])
        + f"  ({wall:.1f} s)")
    if part.failures:
        print_failures(console, list(part.failures))
        return EXIT_DISAGREE
    return EXIT_OK
