"""``tot-bench errata``: each paper erratum, printed vs corrected vs integrated.

The command's body (``cmd_errata``, ``_errata_outputs``) belongs to the errata module; this
module registers it and finds it (in :mod:`benchmarks.errata`, or in :mod:`benchmarks.cli`
until it moves there)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from .options import Parents, describe, vehicle_spec

NAME = "errata"


def _find(*names: str) -> Callable[..., Any]:
    from .. import cli, errata

    for mod in (errata, cli):
        for n in names:
            f = getattr(mod, n, None)
            if callable(f):
                return f
    raise ImportError(f"none of {names} in benchmarks.errata or benchmarks.cli")


def errata_outputs() -> Callable[..., Any]:
    """``(out, model, console, command) -> (figures, tables, failures)``."""
    return _find("errata_outputs", "_errata_outputs")


def register(subparsers: Any, parents: Parents) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        NAME, help="each paper erratum: printed vs corrected vs integrated",
        parents=[parents.out],
        description=describe(
            "Each erratum of the paper: the printed form, the corrected form and an "
                    "independent integration of the model, side by side (errata.csv, "
                    "errata.json, errata.png). Check: every corrected form agrees with the "
                    "integration."))
    p.add_argument("--vehicle", type=vehicle_spec, default=None, metavar="NAME|FILE",
                   help="a bundled preset name or a vehicle TOML file to evaluate the errata "
                        "on (default: each erratum's own vehicle)")
    return p


def run(args: argparse.Namespace, console: Any) -> int:
    args.vehicle_name = None if args.vehicle is None else args.vehicle.spec  # cmd_errata's name
    return int(_find("cmd_errata")(args, console, args.command_line))
