"""``tot-bench errata``: each paper erratum, printed vs corrected vs integrated (the work is
:func:`benchmarks.errata.errata_command`)."""

from __future__ import annotations

import argparse
from typing import Any

from .options import EXIT_DISAGREE, EXIT_OK, Parents, describe, one_vehicle

NAME = "errata"


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="each paper erratum: printed vs corrected vs integrated",
        parents=[parents.out, parents.vehicle],
        description=describe(
            "Each erratum of the paper: the printed form, the corrected form and an "
            "independent integration of the model (CVODES), side by side (errata.csv, "
            "errata.json, errata.png, report.md; docs/errata.md explains every column). "
            "Check: every corrected form agrees with the integration.",
            "--vehicle: evaluate the errata on that vehicle; without it each erratum's own."))
    return p


def run(args: argparse.Namespace, console: Any) -> int:
    from ..errata import errata_command

    veh = one_vehicle(args, default=None)
    model = None if veh is None else veh.model
    bad = errata_command(args.out, model, console, args.command_line)
    return EXIT_DISAGREE if bad else EXIT_OK
