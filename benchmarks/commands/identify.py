"""``tot-bench identify``: fit the planning model to logs; the excitation study; the fit's speed
(the work is :mod:`benchmarks.identify`, ``docs/identification.md``)."""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from .options import (
    EXIT_DISAGREE,
    EXIT_OK,
    Parents,
    coupled_vehicle_spec,
    coupled_vehicles_of,
    describe,
    finite_float,
    nonnegative_float,
    nonnegative_int,
    print_failures,
    readable_file,
    say,
)

NAME = "identify"


def toml_file(text: str) -> Path:
    """The fit's TOML (``--toml``), checked before the fit: not a directory, in a folder that
    EXISTS (a file option creates no folders, unlike ``--out``) and in which a file can be
    created (tried with a temporary file, removed at once: ``/proc`` passes ``os.access``)
    or, when the file exists, one that opens for writing (nothing is written now)."""
    p = Path(text)
    if not text.lower().endswith(".toml"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a .toml file name")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
    folder = p.parent
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: the folder {str(folder)!r} does not exist (create it "
            "first)")
    try:
        if p.exists():
            with open(p, "ab"):
                pass
        else:
            with tempfile.TemporaryFile(dir=folder):
                pass
    except OSError as exc:
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: {exc.strerror or exc} in {str(folder)!r}") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not writable")
    return p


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

    p = subparsers.add_parser(
        NAME, help="fit the planning model (a, b, alpha) to logs; --study, --speed",
        parents=[parents.out, parents.coupled, parents.degrees, parents.speed,
                 parents.figures, parents.progress],
        description=describe(
            "Fit: LOG.csv ... (docs/identification.md: columns t [s], psi [rad|deg], r "
            "[rad/s|deg/s], u [N m] or delta [rad|deg]) -> the output-error fit of r' = a r|r| "
            "+ b r + u/alpha with shared coefficients: the coefficients with their standard "
            "errors, a vehicle TOML that tot-bench --vehicle and tot_closedform.load_vehicle "
            "read (--toml; written only for a successful fit unless --force), one figure per "
            "log (measured vs fitted heading and rate, residuals, input).",
            "--coupled PRESET_OR_TOML: fit the coupled vehicle of tot_vehicle instead "
            "(tot_identify.fit_vehicle: logs with v [m/s] and surge [m/s] columns and a delta "
            "input; the given vehicle is the prior; --free chooses the coefficients): the "
            "coefficients with their standard errors and the fitted vehicle's TOML (--toml) "
            "that tot_vehicle.Vehicle.from_toml reads.",
            "--study: on the coupled vehicles (--coupled-presets, --coupled-vehicle), fits from "
            "zig-zags and full-rudder turns (logs at 20 Hz with --noise-deg noise), and each "
            "fitted model's planned time against the coupled optimum T* on held-out turns "
            "(--degrees; without it " + ",".join(f"{g:g}" for g in STUDY_TURNS_DEG) + ").",
            "--speed: the fit's wall and CPU time on 60 s logs at 20 Hz (a measurement).",
            "Everything goes to OUT/identify with report.md. Checks (exit status 1 when one "
            "fails): the fit is a success by tot_identify's criteria and its TOML reads back; "
            "the study's coupled optima are verified. Ctrl-C: exit 130; the study's finished "
            "rows are in OUT/identify/identify_study.jsonl."))
    p.add_argument("logs", nargs="*", type=readable_file("log file"), metavar="LOG.csv",
                   help="logs to fit together (shared coefficients)")
    p.add_argument("--toml", type=toml_file, default=None, metavar="FILE",
                   help="the vehicle TOML of the fit; without it OUT/identify/vehicle.toml")
    p.add_argument("--model-name", default=None, metavar="NAME",
                   help="the fitted model's name; without it the TOML's file stem")
    p.add_argument("--u-max", type=finite_float, default=None, metavar="U",
                   help="upper input bound in the logs' units; without it max |u| logged")
    p.add_argument("--u-min", type=finite_float, default=None, metavar="U",
                   help="lower input bound in the logs' units; without it -max |u| logged")
    p.add_argument("--fit-method", choices=("output-error", "equation-error"),
                   default="output-error", help="the fit (equation error: a fast start only)")
    p.add_argument("--input-sign", choices=("auto", "1", "-1"), default="auto",
                   help="sign of the model's input relative to the logged one")
    p.add_argument("--coupled", type=coupled_prior, default=None, metavar="PRESET_OR_TOML",
                   help="fit the coupled vehicle (tot_identify.fit_vehicle; logs with v [m/s] "
                        "and surge [m/s] columns and a delta input) with this tot_vehicle "
                        "preset or vehicle TOML as the prior; --toml writes the fitted vehicle")
    p.add_argument("--free", type=free_list, default=None, metavar="LIST",
                   help="--coupled: comma-separated coefficients to fit (default "
                        "Y_uv,Y_ur,N_uv,N_ur,Y_uud,N_uud; also Y_vv,Y_rr,N_vv,N_rr)")
    p.add_argument("--force", action="store_true",
                   help="write the TOML even when the fit is not a success")
    p.add_argument("--study", action="store_true",
                   help="the excitation study on the coupled vehicles (needs no logs)")
    p.add_argument("--noise-deg", type=nonnegative_float, default=0.1, metavar="DEG",
                   help="--study, --speed: heading noise of the synthetic logs (deg; the rate "
                        "gets half of it in deg/s)")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="--study, --speed: the noise seed")
    return p


def interrupted(args: argparse.Namespace) -> str:
    from .options import kept_message

    jsonl = args.out / NAME / "identify_study.jsonl"
    if args.study and jsonl.exists():
        return kept_message(jsonl, "study row(s)", resumes=False)
    return "interrupted (nothing is written after Ctrl-C)"


def run(args: argparse.Namespace, console: Any) -> int:
    from tot_identify import load_log

    from ..identify import STUDY_TURNS_DEG, fit_part, speed_part, study_part, vehicle_fit_part
    from ..report import environment, write_report

    if not (args.logs or args.study or args.speed):
        raise ValueError("nothing to do: give log files to fit, --study or --speed")
    if not args.logs:
        for opt, given in (("--toml", args.toml), ("--force", args.force),
                           ("--model-name", args.model_name), ("--u-max", args.u_max),
                           ("--u-min", args.u_min), ("--coupled", args.coupled),
                           ("--free", args.free)):
            if given not in (None, False):
                raise ValueError(f"{opt} applies to a fit: give the log files to fit")
    if not args.study:
        for opt, given in (("--degrees", args.degrees),
                           ("--coupled-presets", args.coupled_presets),
                           ("--coupled-vehicle", args.coupled_vehicle)):
            if given is not None:
                raise ValueError(f"{opt} applies to --study")
    if args.coupled is None and args.free is not None:
        raise ValueError("--free applies to the coupled fit: give --coupled PRESET_OR_TOML")
    if args.coupled is not None:
        for opt, given in (("--u-max", args.u_max), ("--u-min", args.u_min),
                           ("--fit-method",
                            None if args.fit_method == "output-error" else 1),
                           ("--input-sign", None if args.input_sign == "auto" else 1)):
            if given is not None:
                raise ValueError(f"{opt} applies to the yaw-model fit, not to --coupled")
    t0 = time.perf_counter()
    d = args.out / NAME
    d.mkdir(parents=True, exist_ok=True)
    parts = []
    if args.logs:
        logs = [load_log(p) for p in args.logs]  # a malformed log: a usage error, now
        toml = args.toml or d / "vehicle.toml"
    if args.logs and args.coupled is not None:
        parts.append(vehicle_fit_part(logs, args.coupled, d, console, toml=toml,
                                      name=args.model_name or toml.stem, free=args.free,
                                      force=args.force, figures=not args.no_figures,
                                      progress=not args.no_progress))
    elif args.logs:
        sign: Any = args.input_sign if args.input_sign == "auto" else int(args.input_sign)
        parts.append(fit_part(logs, d, console, toml=toml, name=args.model_name or toml.stem,
                              u_max=args.u_max, u_min=args.u_min,
                              method=args.fit_method, input_sign=sign, force=args.force,
                              figures=not args.no_figures, progress=not args.no_progress))
    if args.study:
        parts.append(study_part(coupled_vehicles_of(args), d, console, args.command_line,
                                noise_deg=args.noise_deg, seed=args.seed,
                                turns_deg=tuple(args.degrees or STUDY_TURNS_DEG),
                                figures=not args.no_figures, progress=not args.no_progress))
    if args.speed:
        parts.append(speed_part(d, console, args.command_line, noise_deg=args.noise_deg,
                                seed=args.seed))
    checks = [c for p in parts for c in p.checks]
    fails = [f for p in parts for f in p.failures]
    tables = [t for p in parts for t in p.tables]
    figs = [f for p in parts for f in p.figures]
    wall = time.perf_counter() - t0
    write_report(d, title="tot-bench identify", env=environment(), command=args.command_line,
                 wall_s=wall, summary=None, figures=figs, tables=tables, failures=fails,
                 checks=checks, extra=[line for p in parts for line in p.summary])
    say(console, f"wrote {d}/report.md, " + ", ".join(p.name for p in tables + figs)
        + f"  ({wall:.1f} s)")
    if fails:
        print_failures(console, fails)
        return EXIT_DISAGREE
    return EXIT_OK
