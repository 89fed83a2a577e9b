"""What every ``tot-bench`` subcommand shares: the parser class (usage errors: one line, exit
2), the help formatter (defaults shown), the validating ``type=`` functions, the parent parsers
of the shared options, and verbatim printing.

Each option has one name and one meaning in every subcommand that takes it. Values are checked
where argparse parses them (``type=``), so that a bad value is a clean one-line usage error
(exit status 2) before any work starts.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "EXIT_OK", "EXIT_DISAGREE", "EXIT_USAGE", "EXIT_INTERRUPTED",
    "Parser", "HelpFormatter", "Parents", "VehicleArg", "make_parents",
    "finite_float", "positive_float", "nonnegative_float", "positive_int", "number_list",
    "rmax_fraction_list", "rate_limit", "vehicle_spec", "preset_list", "output_dir",
    "results_file", "ipopt_option", "inject_spec", "dask_address", "figure_name",
    "say", "error_line", "models_of", "describe", "kept_message",
]

EXIT_OK = 0
#: A closed-form/numeric disagreement beyond its tolerance (or another failed check).
EXIT_DISAGREE = 1
#: A usage error: a bad option value, a bad vehicle file, an impossible manoeuvre.
EXIT_USAGE = 2
#: Interrupted (Ctrl-C, SIGINT).
EXIT_INTERRUPTED = 130

_T = argparse.ArgumentTypeError


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose usage errors are one line on stderr (the
    message and where to find help), exit status 2. Abbreviated option names are refused:
    ``--rmax`` must never silently mean ``--rmax-fraction``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> Any:  # noqa: D102 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions and epilogs as written; every option's default shown, except for flags and
    for options without a default (whose help says what happens without them)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        h = action.help or ""
        if (action.nargs == 0 or action.default in (None, [], (), argparse.SUPPRESS)
                or "%(default)" in h):
            return h
        return h + " (default: %(default)s)"


# --------------------------------------------------------------------------- value types
def _float(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise _T(f"{text!r} is not a number (must be {what})") from None
    if not math.isfinite(v):
        raise _T(f"{text!r} is not allowed: must be {what}")
    return v


def finite_float(text: str) -> float:
    """A finite real number."""
    return _float(text, "a finite number")


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = _float(text, "a finite number > 0")
    if not v > 0.0:
        raise _T(f"{text!r} is not allowed: must be a finite number > 0")
    return v


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    v = _float(text, "a finite number >= 0")
    if not v >= 0.0:
        raise _T(f"{text!r} is not allowed: must be a finite number >= 0")
    return v


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise _T(f"{text!r} is not an integer (must be an integer >= 1)") from None
    if v < 1:
        raise _T(f"{text!r} is not allowed: must be an integer >= 1")
    return v


def number_list(item: Callable[[str], Any], what: str) -> Callable[[str], tuple[Any, ...]]:
    """The one list parser: ``"a,b,c"`` -> a tuple of ``item(x)``, in order, repeats dropped,
    at least one value; ``what`` describes an item in error messages."""

    def parse(text: str) -> tuple[Any, ...]:
        out: list[Any] = []
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            try:
                v = item(part)
            except _T as exc:
                raise _T(f"in {text!r}: {exc}" if "," in text else str(exc)) from None
            if v not in out:
                out.append(v)
        if not out:
            raise _T(f"{text!r}: expected a comma-separated list of {what}")
        return tuple(out)

    parse.__name__ = f"list of {what}"
    return parse


def _fraction_or_none(text: str) -> float | None:
    if text.lower() == "none":
        return None
    v = _float(text, "a fraction > 0 of r_ref, or 'none'")
    if not v > 0.0:
        raise _T(f"{text!r} is not allowed: a rate limit is a fraction > 0 of r_ref "
                 "('none' for no limit)")
    return v


rmax_fraction_list = number_list(_fraction_or_none, "fractions > 0 of r_ref or 'none'")


def rate_limit(text: str) -> float | str | None:
    """A yaw-rate limit in rad/s (> 0), ``'none'`` (no limit) or ``'auto'`` (0.8 r_ref)."""
    low = text.strip().lower()
    if low in ("none", "auto"):
        return None if low == "none" else "auto"
    v = _float(text, "a rate limit > 0 rad/s, 'none' or 'auto'")
    if not v > 0.0:
        raise _T(f"{text!r} is not allowed: a rate limit is > 0 rad/s ('none' for no limit)")
    return v


@dataclass(frozen=True)
class VehicleArg:
    """A ``--vehicle`` value: as typed (``spec``) and the loaded model."""

    spec: str
    model: Any

    def __str__(self) -> str:
        return self.spec


def _readable_file(text: str, what: str) -> Path:
    p = Path(text)
    if not p.exists():
        raise _T(f"{what} {text!r} does not exist")
    if p.is_dir():
        raise _T(f"{what} {text!r} is a directory, not a file")
    if not os.access(p, os.R_OK):
        raise _T(f"{what} {text!r} is not readable")
    return p


def vehicle_spec(text: str) -> VehicleArg:
    """A bundled preset name or a vehicle TOML file (checked and loaded now)."""
    from tot_closedform import load_vehicle, vehicle_names

    if not text.endswith(".toml"):
        if os.sep in text or (os.altsep and os.altsep in text) or text not in vehicle_names():
            raise _T(f"{text!r} is neither a bundled preset ({', '.join(vehicle_names())}) "
                     "nor a vehicle file ending in .toml")
    else:
        _readable_file(text, "vehicle file")
    try:
        model = load_vehicle(text)
    except Exception as exc:  # a malformed file: name it and say why, in one line
        kind = "" if isinstance(exc, ValueError) else f"{type(exc).__name__}: "
        msg = str(exc)
        raise _T(msg if text in msg else f"{text}: {kind}{msg}") from None
    return VehicleArg(text, model)


def preset_list(text: str) -> list[str] | None:
    """``'all'`` (None: every preset), ``'none'`` (``[]``) or comma-separated preset names."""
    from tot_closedform import vehicle_names

    low = text.strip().lower()
    if low == "all":
        return None
    if low == "none":
        return []
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in vehicle_names()]
    if bad or not names:
        raise _T(f"{text!r}: unknown preset(s) {', '.join(map(repr, bad))}; the presets are "
                 f"{', '.join(vehicle_names())} (or 'all', 'none')")
    return list(dict.fromkeys(names))


def _nearest_existing(p: Path) -> Path:
    q = p.absolute()
    while not q.exists():
        q = q.parent
    return q


def output_dir(text: str) -> Path:
    """A folder to write into: an existing writable directory, or one that can be created."""
    p = Path(text)
    if p.exists():
        if not p.is_dir():
            raise _T(f"{text!r} exists and is not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise _T(f"directory {text!r} is not writable")
        return p
    q = _nearest_existing(p)
    if not q.is_dir():
        raise _T(f"cannot create {text!r}: {str(q)!r} is not a directory")
    if not os.access(q, os.W_OK | os.X_OK):
        raise _T(f"cannot create {text!r}: {str(q)!r} is not writable")
    return p


def results_file(text: str) -> Path:
    """A results file to read and append to: a readable and writable regular file, or one that
    can be created."""
    p = Path(text)
    if p.exists():
        if p.is_dir():
            raise _T(f"{text!r} is a directory, not a file")
        if not os.access(p, os.R_OK | os.W_OK):
            raise _T(f"{text!r} is not readable and writable")
        return p
    q = _nearest_existing(p)
    if not q.is_dir() or not os.access(q, os.W_OK | os.X_OK):
        raise _T(f"cannot create {text!r}: {str(q)!r} is not a writable directory")
    return p


def _option_value(v: str) -> Any:
    for conv in (int, float):
        try:
            return conv(v)
        except ValueError:
            pass
    return v


def ipopt_option(text: str) -> tuple[str, Any]:
    """``NAME=VALUE``: one Ipopt option (VALUE read as an integer, a number or a string),
    checked now by building a one-interval solver with it."""
    name, eq, value = text.partition("=")
    name = name.strip()
    if name.startswith("ipopt."):
        name = name[len("ipopt."):]
    if not eq or not name or not value.strip():
        raise _T(f"{text!r}: expected NAME=VALUE, e.g. max_iter=500")
    val = _option_value(value.strip())
    from tot_numeric import MinTimeSolver

    try:
        MinTimeSolver("collocation", intervals=1, prebuild=True, ipopt_options={name: val})
    except Exception as exc:  # CasADi: RuntimeError with a C++ trace; keep its last line
        lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
        why = lines[-1].split(": ", 1)[-1] if lines else type(exc).__name__
        if "type mismatch" in why or "is_" in why:
            why = f"wrong type of value ({type(val).__name__} {val!r})"
        raise _T(f"invalid Ipopt option {text!r}: {why}") from None
    return name, val


def inject_spec(text: str) -> dict[str, float]:
    """``METHOD=REL,...`` (test drills: see :func:`benchmarks.runner.parse_inject`)."""
    from ..runner import parse_inject

    try:
        return parse_inject(text)
    except ValueError as exc:
        raise _T(str(exc)) from None


def dask_address(text: str) -> str:
    """A Dask scheduler address; needs the optional extra ``tot[dask]``."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise _T("--dask needs the optional extra: pip install 'tot[dask]'") from None
    if not text.strip():
        raise _T("an address is needed, e.g. tcp://127.0.0.1:8786")
    return text


def figure_name(text: str) -> str:
    """A figure file name (no folder) ending in .png, .pdf or .svg."""
    p = Path(text)
    if p.name != text or p.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise _T(f"{text!r}: expected a file name without a folder, ending in .png, .pdf or "
                 ".svg (the folder is --out)")
    return text


# --------------------------------------------------------------------------- parents
@dataclass(frozen=True)
class Parents:
    """The parent parsers of the shared options (``parents=[...]`` of ``add_parser``).

    Attributes
    ----------
    out : ``--out DIR``
    vehicles : ``--presets LIST``, ``--vehicle NAME|FILE`` (repeatable): several vehicles
    vehicle : ``--vehicle NAME|FILE``: one vehicle (default ``paper``)
    progress : ``--no-progress``
    tolerances : ``--tol-multiphase``, ``--tol-paper``, ``--tol-collocation`` (and the hidden
        ``--inject``)
    numeric : ``--cold``, ``--ipopt NAME=VALUE`` (repeatable)
    batch : ``--N LIST``, ``--jobs``, ``--fresh``, ``--no-figures``: resumable runs of many
        cases (``compare``, ``sweep``)
    """

    out: argparse.ArgumentParser
    vehicles: argparse.ArgumentParser
    vehicle: argparse.ArgumentParser
    progress: argparse.ArgumentParser
    tolerances: argparse.ArgumentParser
    numeric: argparse.ArgumentParser
    batch: argparse.ArgumentParser


VEHICLE_HELP = "a bundled preset name or a vehicle TOML file"


def make_parents() -> Parents:
    """Build the parent parsers (fresh ones for each :func:`benchmarks.cli.build_parser`)."""

    def parent() -> argparse.ArgumentParser:
        return argparse.ArgumentParser(add_help=False, allow_abbrev=False)

    out = parent()
    out.add_argument("--out", type=output_dir, default="tot-bench-results", metavar="DIR",
                     help="output folder (created if needed)")

    vehicles = parent()
    vehicles.add_argument("--presets", type=preset_list, default="all", metavar="LIST",
                          help="bundled vehicles: comma-separated names, 'all' or 'none'")
    vehicles.add_argument("--vehicle", type=vehicle_spec, action="append", default=None,
                          metavar="NAME|FILE",
                          help=f"{VEHICLE_HELP}, added to the presets (repeatable)")

    vehicle = parent()
    vehicle.add_argument("--vehicle", type=vehicle_spec, default="paper", metavar="NAME|FILE",
                         help=VEHICLE_HELP)

    progress = parent()
    progress.add_argument("--no-progress", action="store_true", help="no progress display")

    tolerances = parent()
    tolerances.add_argument("--tol-multiphase", type=positive_float, default=1e-8,
                            metavar="REL",
                            help="max |T - T*|/T* of multiphase (and of the paper's short "
                                 "moves, which it solves) against plan()")
    tolerances.add_argument("--tol-paper", type=positive_float, default=1e-12, metavar="REL",
                            help="max |T - T*|/T* of the paper's equations against "
                                 "plan(r_max = r1) (long moves)")
    tolerances.add_argument("--tol-collocation", type=nonnegative_float, default=2.0,
                            metavar="C", help="collocation may be shorter than T* by at most "
                                              "C/N^2 (relative)")
    # hidden: perturb a method's result to test the exit status (also env TOT_BENCH_INJECT)
    tolerances.add_argument("--inject", type=inject_spec, default=None, help=argparse.SUPPRESS)

    numeric = parent()
    numeric.add_argument("--cold", action="store_true",
                         help="numeric solves without the closed-form warm start (structure "
                              "search and heuristic guess: independent of plan(), slower)")
    numeric.add_argument("--ipopt", type=ipopt_option, action="append", default=None,
                         metavar="NAME=VALUE",
                         help="an Ipopt option for every numeric solve, e.g. max_iter=500 "
                              "(repeatable; checked before the run)")

    batch = parent()
    batch.add_argument("--N", dest="intervals", type=number_list(positive_int, "integers >= 1"),
                       default="25,50,100,200", metavar="LIST",
                       help="collocation intervals N, comma separated")
    batch.add_argument("--jobs", type=positive_int, default=1, metavar="COUNT",
                       help="worker processes")
    batch.add_argument("--fresh", action="store_true",
                       help="start the results file afresh (by default a run resumes: the "
                            "cases already in it, solved by the same software, are kept)")
    batch.add_argument("--no-figures", action="store_true", help="write no PNG figures")
    return Parents(out=out, vehicles=vehicles, vehicle=vehicle, progress=progress,
                   tolerances=tolerances, numeric=numeric, batch=batch)


def describe(*paragraphs: str) -> str:
    """A subcommand's description: the paragraphs, each wrapped to 92 columns."""
    import textwrap

    return "\n\n".join(textwrap.fill(" ".join(p.split()), 92) for p in paragraphs)


# --------------------------------------------------------------------------- printing
def say(console: Any, text: str, style: str | None = None) -> None:
    """Print ``text`` verbatim (no Rich markup, no emoji codes), optionally styled."""
    from rich.text import Text

    console.print(Text(str(text), style=style or ""))


def kept_message(jsonl: Path) -> str:
    """What Ctrl-C leaves behind in a resumable run, and how to resume."""
    from ..engine import read_jsonl

    return (f"interrupted: {len(read_jsonl(jsonl))} finished case(s) are kept in {jsonl}; "
            "re-run the same command to resume (--fresh starts over)")


def error_line(prog: str, message: str) -> None:
    """One usage-error line on stderr, verbatim."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    sys.stderr.flush()


def models_of(args: argparse.Namespace) -> dict[str, Any]:
    """``{name: YawModel}`` of ``--presets`` and ``--vehicle``: the presets by name, the other
    vehicles by their ``name`` field or file stem (a repeated name gets a prime).

    Raises
    ------
    InvalidParameterError
        No vehicle at all (``--presets none`` without ``--vehicle``).
    """
    from tot_closedform import load_vehicle, vehicle_names
    from tot_closedform.errors import InvalidParameterError

    out: dict[str, Any] = {}
    for n in vehicle_names() if args.presets is None else args.presets:
        out[n] = load_vehicle(n)
    for v in args.vehicle or []:
        if v.spec in out and v.spec in vehicle_names():
            continue  # a preset named twice
        name = v.model.name or Path(v.spec).stem
        while name in out:
            name += "'"
        out[name] = v.model
    if not out:
        raise InvalidParameterError("--presets", "none", "at least one vehicle when no "
                                    "--vehicle is given")
    return out
