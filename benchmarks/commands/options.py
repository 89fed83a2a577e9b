"""What every ``tot-bench`` subcommand shares: the parser class (usage errors: one line, exit
2), the help formatter (defaults shown), the validating ``type=`` functions, the parent parsers
of the shared options, and verbatim printing.

Each option has one name and one meaning in every subcommand that takes it (it is declared
once, in a parent parser, when several commands take it). Values are checked where argparse
parses them (``type=``), against the range the library supports (:data:`UNITS_TEXT` says the
units), so that a bad value is a clean one-line usage error (exit status 2) before any work
starts; what depends on several options or a vehicle is checked by the command before its
first solve (``ValueError``: also a usage error). Output options are checked the same way and
create nothing: ``--out`` is created by the first file written into it, a file option
(``--jsonl``, ``--toml``) needs an existing folder.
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
    "finite_float", "positive_float", "nonnegative_float", "positive_int", "nonnegative_int",
    "number_list",
    "rmax_fraction_list", "rate_limit", "vehicle_spec", "preset_list", "output_dir",
    "results_file", "output_file", "ipopt_option", "dask_address", "figure_name",
    "turn_degrees", "degree_list", "or_none", "coupled_preset_list", "coupled_vehicle_spec",
    "readable_file", "bounded_float", "interval_count", "interval_list", "job_count",
    "repeat_count", "heading_deg", "heading_list", "rate_deg", "UNITS_TEXT",
    "say", "error_line", "models_of", "coupled_vehicles_of", "describe", "kept_message",
    "print_failures", "one_vehicle", "relative_tolerance",
]

EXIT_OK = 0
#: A closed-form/numeric disagreement beyond its tolerance (or another failed check).
EXIT_DISAGREE = 1
#: A usage error: a bad option value, a bad vehicle file, an impossible manoeuvre.
EXIT_USAGE = 2
#: Interrupted (Ctrl-C, SIGINT).
EXIT_INTERRUPTED = 130

_T = argparse.ArgumentTypeError

#: The units convention of every command's options (said in ``tot-bench --help``).
UNITS_TEXT = ("Units: every angle given on the command line is in degrees and every yaw or "
              "rudder rate in deg/s (--dpsi, --psi0, --psi3, --r0, --r3, --rmax, --degrees, "
              "--band, --noise-deg, --rudder-rates); times in s; distances in D and rate-limit "
              "fractions (--distances, --rmax-fraction) have no unit. Tables, CSV and JSON "
              "files are in SI units (rad, rad/s) unless a column's name says deg.")

#: Most worker processes per CPU (``--jobs``): beyond it a pool only adds memory and start-up.
JOBS_PER_CPU = 4
#: Most timing repeats of ``speed`` (the median of 1000 is as good as it gets).
REPEATS_MAX = 1000
#: Rudder rate limits the coupled solver is run with (deg/s): fins move at 5-60 deg/s; beyond
#: 1000 deg/s a limit no longer binds, below 1 deg/s the turn takes minutes and the solver's
#: discovery collocation does not converge (measured on REMUS 100: fails at 0.1 deg/s).
RUDDER_RATE_RANGE = (1.0, 1000.0)
#: The synthetic logs' heading noise (deg, standard deviation): beyond 10 deg it is no heading
#: sensor and every fit fails.
NOISE_DEG_MAX = 10.0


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


def _checked(text: str, ok: Callable[[float], bool], what: str, why: str = "") -> float:
    """A finite number for which ``ok`` holds; ``what`` it must be, ``why`` the message when it
    does not hold (default: must be ``what``)."""
    v = _float(text, what)
    if not ok(v):
        raise _T(f"{text!r} is not allowed: {why or 'must be ' + what}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    return _checked(text, lambda v: v > 0.0, "a finite number > 0")


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    return _checked(text, lambda v: v >= 0.0, "a finite number >= 0")


def bounded_float(lo: float, hi: float, what: str, *, lo_open: bool = False,
                  hi_open: bool = False) -> Callable[[str], float]:
    """A finite number in ``[lo, hi]`` (``lo_open``/``hi_open``: that end excluded); ``what``
    describes it (with its unit) in the message."""
    lb, hb = "(" if lo_open else "[", ")" if hi_open else "]"
    rng = f"{what} in {lb}{lo:g}, {hi:g}{hb}"

    def parse(text: str) -> float:
        return _checked(text, lambda v: (v > lo if lo_open else v >= lo)
                        and (v < hi if hi_open else v <= hi), rng)

    parse.__name__ = what
    return parse


def _int(text: str, lowest: int, highest: int | None = None) -> int:
    what = (f"an integer >= {lowest}" if highest is None
            else f"an integer in [{lowest}, {highest}]")
    try:
        v = int(text)
    except ValueError:
        raise _T(f"{text!r} is not an integer (must be {what})") from None
    if v < lowest or (highest is not None and v > highest):
        raise _T(f"{text!r} is not allowed: must be {what}")
    return v


def relative_tolerance(text: str) -> float:
    """A relative tolerance in ``(0, 1)``: at 1 (100 %) or more a check can no longer fail."""
    return _checked(text, lambda v: 0.0 < v < 1.0, "a relative tolerance in (0, 1) (at 1 or "
                    "more the check could not fail)")


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _int(text, 1)


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (e.g. a seed)."""
    return _int(text, 0)


def interval_count(text: str) -> int:
    """Collocation intervals ``N``: an integer in ``[1, tot_numeric.INTERVALS_MAX]``."""
    from tot_numeric.solver import INTERVALS_MAX

    return _int(text, 1, INTERVALS_MAX)


def job_count(text: str) -> int:
    """Worker processes: an integer in ``[1, JOBS_PER_CPU x the CPU count]``."""
    return _int(text, 1, JOBS_PER_CPU * (os.cpu_count() or 1))


def repeat_count(text: str) -> int:
    """Timing repeats: an integer in ``[1, REPEATS_MAX]``."""
    return _int(text, 1, REPEATS_MAX)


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
    return _checked(text, lambda v: v > 0.0, "a fraction > 0 of r_ref, or 'none'",
                    "a rate limit is a fraction > 0 of r_ref ('none' for no limit)")


rmax_fraction_list = number_list(_fraction_or_none, "fractions > 0 of r_ref or 'none'")
#: ``--N``: collocation intervals, a list (compare, sweep; one meaning everywhere).
interval_list = number_list(interval_count, "integers in [1, 10000]")


def _heading_deg(text: str) -> float:
    from tot_closedform.planner import HEADING_MAX

    lim = math.degrees(HEADING_MAX)
    return _checked(text, lambda v: abs(v) <= lim, f"a heading in deg, |value| <= {lim:.3g} "
                    "(the planner's range, 1e50 rad)")


def heading_deg(text: str) -> float:
    """A heading or heading change (deg), within the planner's range ``|psi| <= 1e50 rad``;
    returned in rad."""
    return math.radians(_heading_deg(text))


#: ``sweep --dpsi``: heading changes in deg (returned in rad).
heading_list = number_list(heading_deg, "heading changes in deg")


def rate_deg(text: str) -> float:
    """A yaw rate (deg/s), within the planner's range ``|r| <= 1e50 rad/s``; returned in
    rad/s."""
    from tot_closedform.planner import RATE_MAX

    lim = math.degrees(RATE_MAX)
    return math.radians(_checked(text, lambda v: abs(v) <= lim, f"a yaw rate in deg/s, "
                                 f"|value| <= {lim:.3g} (the planner's range, 1e50 rad/s)"))


def rate_limit(text: str) -> float | str | None:
    """A yaw-rate limit in deg/s (within the planner's range ``[1e-50, 1e50]`` rad/s; returned
    in rad/s), ``'none'`` (no limit) or ``'auto'`` (0.8 r_ref)."""
    from tot_closedform.planner import RATE_LIMIT_MIN, RATE_MAX

    low = text.strip().lower()
    if low in ("none", "auto"):
        return None if low == "none" else "auto"
    lo, hi = math.degrees(RATE_LIMIT_MIN), math.degrees(RATE_MAX)
    return math.radians(_checked(
        text, lambda v: lo <= v <= hi, f"a rate limit in deg/s in [{lo:.3g}, {hi:.3g}] "
        "(the planner's range), 'none' or 'auto'"))


def turn_degrees(text: str) -> float:
    """A heading change in degrees, in ``(0, 360]``."""
    return _checked(text, lambda v: 0.0 < v <= 360.0, "a heading change in deg, in (0, 360]",
                    "a heading change is in (0, 360] deg")


#: ``--degrees`` (and the other lists of heading changes): deg, each in (0, 360].
degree_list = number_list(turn_degrees, "heading changes in deg, each in (0, 360]")


def or_none(parse: Callable[[str], tuple[Any, ...]]) -> Callable[[str], tuple[Any, ...]]:
    """A list parser that also takes ``'none'`` (the empty tuple)."""

    def parse_or_none(text: str) -> tuple[Any, ...]:
        return () if text.strip().lower() == "none" else parse(text)

    parse_or_none.__name__ = f"{parse.__name__} or 'none'"
    return parse_or_none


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
    if not p.is_file():  # a FIFO or a device: reading it could block or never end
        raise _T(f"{what} {text!r} is not a regular file")
    if not os.access(p, os.R_OK):
        raise _T(f"{what} {text!r} is not readable")
    return p


def readable_file(what: str) -> Callable[[str], Path]:
    """A regular file that exists and is readable; ``what`` names it in messages."""

    def parse(text: str) -> Path:
        return _readable_file(text, what)

    parse.__name__ = what
    return parse


def vehicle_spec(text: str) -> VehicleArg:
    """A bundled preset name or a vehicle TOML file (checked and loaded now)."""
    from tot_closedform import load_vehicle, vehicle_names

    if not text.endswith(".toml"):
        if os.sep in text or (os.altsep and os.altsep in text) or text not in vehicle_names():
            raise _T(f"{text!r} is neither a bundled preset ({', '.join(vehicle_names())}) "
                     "nor a vehicle file ending in .toml")
    else:
        _readable_file(text, "vehicle file")
    return _loaded(text, load_vehicle)


def _loaded(text: str, load: Callable[[str], Any]) -> VehicleArg:
    """``load(text)`` as a :class:`VehicleArg`; a malformed file: one line naming it and why."""
    try:
        return VehicleArg(text, load(text))
    except Exception as exc:
        kind = "" if isinstance(exc, ValueError) else f"{type(exc).__name__}: "
        msg = " ".join(str(exc).split())
        raise _T(msg if text in msg else f"{text}: {kind}{msg}") from None


def _preset_names(text: str, known: list[str], what: str) -> list[str] | None:
    """``'all'`` (None), ``'none'`` (``[]``) or comma-separated names among ``known``."""
    low = text.strip().lower()
    if low in ("all", "none"):
        return None if low == "all" else []
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise _T(f"{text!r}: unknown {what}(s) {', '.join(map(repr, bad))}; the presets are "
                 f"{', '.join(known)} (or 'all', 'none')")
    return list(dict.fromkeys(names))


def preset_list(text: str) -> list[str] | None:
    """``'all'`` (None: every preset), ``'none'`` (``[]``) or comma-separated preset names."""
    from tot_closedform import vehicle_names

    return _preset_names(text, list(vehicle_names()), "preset")


def coupled_preset_list(text: str) -> list[str]:
    """Coupled vehicles of ``tot_vehicle``: comma-separated preset names, ``'all'`` or
    ``'none'`` (``[]``)."""
    from tot_vehicle import preset_names

    names = _preset_names(text, list(preset_names()), "coupled preset")
    return list(preset_names()) if names is None else names


def coupled_vehicle_spec(text: str) -> VehicleArg:
    """A coupled-vehicle TOML file (``tot_vehicle.Vehicle.from_toml``), checked and loaded
    now."""
    from tot_vehicle import Vehicle

    _readable_file(text, "coupled vehicle file")
    return _loaded(text, Vehicle.from_toml)


def _nearest_existing(p: Path) -> Path:
    q = p.absolute()
    while not q.exists():
        q = q.parent
    return q


def _can_create_in(folder: Path) -> str | None:
    """Why nothing can be created in the existing directory ``folder`` (None: it can), found
    by creating and removing a temporary file there: ``os.access`` says yes for /proc and
    /sys, which take no new files."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def output_dir(text: str) -> Path:
    """A folder to write into: an existing directory in which files can be created, or one
    that can be created (checked by creating and removing a temporary folder next to where it
    would be; the folder itself is created by the first file the command writes, so that a
    usage error or an early Ctrl-C leaves nothing behind)."""
    import tempfile

    if not text.strip():
        raise _T("an empty folder name")
    p = Path(text)
    if p.exists():
        if not p.is_dir():
            raise _T(f"{text!r} exists and is not a directory")
        why = _can_create_in(p)
        if why is not None or not os.access(p, os.W_OK | os.X_OK):
            raise _T(f"cannot write into {text!r}: {why or 'not writable'}")
        return p
    q = _nearest_existing(p)
    if not q.is_dir():
        raise _T(f"cannot create {text!r}: {str(q)!r} is not a directory")
    try:
        os.rmdir(tempfile.mkdtemp(dir=q, prefix=".tot-bench-"))
    except OSError as exc:
        raise _T(f"cannot create {text!r}: {exc.strerror or exc} in {str(q)!r}") from None
    return p


def output_file(suffix: str | None = None, *, append: bool = False) -> Callable[[str], Path]:
    """A file to write (``append``: to read and append to): not a directory, in a folder that
    EXISTS (a file option creates no folders, unlike ``--out``) and in which a file can be
    created (tried with a temporary file, removed at once), or, when the file exists, one that
    opens for writing (nothing is written now); ``suffix`` its required ending (e.g.
    ``.toml``)."""

    def parse(text: str) -> Path:
        p = Path(text)
        if not text.strip():
            raise _T("an empty file name")
        if p.is_dir():
            raise _T(f"{text!r} is a directory, not a file")
        if suffix is not None and not text.lower().endswith(suffix):
            raise _T(f"{text!r} is not a {suffix} file name")
        folder = p.parent
        if not folder.is_dir():
            raise _T(f"cannot write {text!r}: the folder {str(folder)!r} does not exist "
                     "(create it first)")
        if p.exists():
            if not p.is_file():  # a FIFO or a device: writing could block
                raise _T(f"{text!r} is not a regular file")
            mode = os.R_OK | os.W_OK if append else os.W_OK
            if not os.access(p, mode):
                raise _T(f"{text!r} is not {'readable and ' if append else ''}writable")
            try:
                with open(p, "ab"):
                    pass
            except OSError as exc:
                raise _T(f"cannot write {text!r}: {exc.strerror or exc}") from None
            return p
        why = _can_create_in(folder)
        if why is not None:
            raise _T(f"cannot write {text!r}: {why} in {str(folder)!r}")
        return p

    parse.__name__ = f"{suffix or ''} file to write".strip()
    return parse


#: ``sweep --jsonl``: a results file to read and append to.
results_file = output_file(".jsonl", append=True)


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
    vehicles : ``--presets LIST`` and ``vehicle``: several vehicles (:func:`models_of`)
    vehicle : ``--vehicle NAME|FILE`` (repeatable), declared once for every command: the
        commands of one vehicle take one (:func:`one_vehicle`)
    progress : ``--no-progress``
    tolerances : ``--tol-multiphase``, ``--tol-paper``, ``--tol-collocation``
    numeric : ``--cold``, ``--ipopt NAME=VALUE`` (repeatable)
    batch : ``--N LIST``, ``--jobs``, ``--fresh``, ``--no-figures``: resumable runs of many
        cases (``compare``, ``sweep``)
    figures : ``--no-figures``
    quick : ``--quick``: the subset the default suite runs
    speed : ``--speed``: also time the command's solver
    coupled : ``--coupled-presets LIST``, ``--coupled-vehicle FILE`` (repeatable): coupled
        vehicles of ``tot_vehicle`` (:func:`coupled_vehicles_of`)
    degrees : ``--degrees LIST``: heading changes (deg); without it the command's own set
    intervals : ``--intervals N``: the intervals of one collocation solve (plot, speed; not
        ``--N``, the list of ``compare`` and ``sweep``)
    """

    out: argparse.ArgumentParser
    vehicles: argparse.ArgumentParser
    vehicle: argparse.ArgumentParser
    progress: argparse.ArgumentParser
    tolerances: argparse.ArgumentParser
    numeric: argparse.ArgumentParser
    batch: argparse.ArgumentParser
    figures: argparse.ArgumentParser
    quick: argparse.ArgumentParser
    speed: argparse.ArgumentParser
    coupled: argparse.ArgumentParser
    degrees: argparse.ArgumentParser
    intervals: argparse.ArgumentParser


VEHICLE_HELP = ("a bundled preset name or a vehicle TOML file (yaw model); compare and sweep "
                "take several (repeat it; they add to --presets), plot, speed and errata one")


def make_parents() -> Parents:
    """Build the parent parsers (fresh ones for each :func:`benchmarks.cli.build_parser`)."""

    def parent(*parents: argparse.ArgumentParser) -> argparse.ArgumentParser:
        return argparse.ArgumentParser(add_help=False, allow_abbrev=False,
                                       parents=list(parents))

    out = parent()
    out.add_argument("--out", type=output_dir, default="tot-bench-results", metavar="DIR",
                     help="output folder (created by the first file written into it)")

    vehicle = parent()  # the one declaration of --vehicle
    vehicle.add_argument("--vehicle", type=vehicle_spec, action="append", default=None,
                         metavar="NAME|FILE", help=VEHICLE_HELP)

    vehicles = parent(vehicle)
    vehicles.add_argument("--presets", type=preset_list, default="all", metavar="LIST",
                          help="bundled vehicles: comma-separated names, 'all' or 'none'")

    progress = parent()
    progress.add_argument("--no-progress", action="store_true", help="no progress display")

    tolerances = parent()
    tolerances.add_argument("--tol-multiphase", type=relative_tolerance, default=1e-8,
                            metavar="REL",
                            help="max |T - T*|/T* of multiphase (and of the paper's short "
                                 "moves, which it solves) against plan()")
    tolerances.add_argument("--tol-paper", type=relative_tolerance, default=1e-12,
                            metavar="REL",
                            help="max |T - T*|/T* of the paper's equations against "
                                 "plan(r_max = r1) (long moves)")
    tolerances.add_argument("--tol-collocation", type=nonnegative_float, default=2.0,
                            metavar="C", help="collocation may be shorter than T* by at most "
                                              "C/N^2 (relative; C/N^2 < 1 for every N)")

    numeric = parent()
    numeric.add_argument("--cold", action="store_true",
                         help="numeric solves without the closed-form warm start (structure "
                              "search and heuristic guess: independent of plan(), slower)")
    numeric.add_argument("--ipopt", type=ipopt_option, action="append", default=None,
                         metavar="NAME=VALUE",
                         help="an Ipopt option for every numeric solve, e.g. max_iter=500 "
                              "(repeatable; checked before the run)")

    figures = parent()
    figures.add_argument("--no-figures", action="store_true", help="write no PNG figures")

    quick = parent()
    quick.add_argument("--quick", action="store_true",
                       help="the quick subset the default suite runs (see the description)")

    speed = parent()
    speed.add_argument("--speed", action="store_true",
                       help="also time this command's solver: median wall and CPU time (see "
                            "the description)")

    coupled = parent()
    coupled.add_argument("--coupled-presets", type=coupled_preset_list, default=None,
                         metavar="LIST",
                         help="coupled vehicles (tot_vehicle presets): comma-separated names, "
                              "'all' or 'none'; without it every preset (autopilot --quick: "
                              "remus100_prestero only)")
    coupled.add_argument("--coupled-vehicle", type=coupled_vehicle_spec, action="append",
                         default=None, metavar="FILE",
                         help="a coupled vehicle TOML file (tot_vehicle format), added to the "
                              "presets (repeatable)")

    degrees = parent()
    degrees.add_argument("--degrees", type=degree_list, default=None, metavar="LIST",
                         help="heading changes (deg, each in (0, 360]), comma separated; "
                              "without it the command's own set (see the description)")

    batch = parent(figures)
    batch.add_argument("--N", dest="intervals", type=interval_list,
                       default="25,50,100,200", metavar="LIST",
                       help="collocation intervals N, comma separated (each in [1, 10000])")
    batch.add_argument("--jobs", type=job_count, default=1, metavar="COUNT",
                       help=f"worker processes (at most {JOBS_PER_CPU} per CPU)")
    batch.add_argument("--fresh", action="store_true",
                       help="start the results file afresh (by default a run resumes: the "
                            "cases already in it, solved by the same software, are kept)")
    intervals = parent()
    intervals.add_argument("--intervals", type=interval_count, default=50, metavar="N",
                           help="intervals N of the one collocation solve (plot: with --method "
                                "collocation; not compare's --N, a list)")
    return Parents(out=out, vehicles=vehicles, vehicle=vehicle, progress=progress,
                   tolerances=tolerances, numeric=numeric, batch=batch, figures=figures,
                   quick=quick, speed=speed, coupled=coupled, degrees=degrees,
                   intervals=intervals)


def describe(*paragraphs: str) -> str:
    """A subcommand's description: the paragraphs, each wrapped to 92 columns."""
    import textwrap

    return "\n\n".join(textwrap.fill(" ".join(p.split()), 92) for p in paragraphs)


# --------------------------------------------------------------------------- printing
def say(console: Any, text: str, style: str | None = None) -> None:
    """Print ``text`` verbatim (no Rich markup, no emoji codes), optionally styled."""
    from rich.text import Text

    console.print(Text(str(text), style=style or ""))


def kept_message(jsonl: Path, what: str = "case(s)", resumes: bool = True) -> str:
    """What Ctrl-C leaves behind in a run that records each finished item in ``jsonl`` (and,
    for a resumable run, how to resume)."""
    from ..engine import read_jsonl

    n = len(read_jsonl(jsonl)) if Path(jsonl).exists() else 0
    return (f"interrupted: {n} finished {what} are kept in {jsonl}"
            + ("; re-run the same command to resume (--fresh starts over)" if resumes
               else " (nothing else is written after Ctrl-C)"))


def print_failures(console: Any, fails: list[str], listed_in: str = "report.md") -> None:
    """The failed checks, the first 30 of them (all are in ``listed_in``)."""
    say(console, f"{len(fails)} check(s) failed:", "bold red")
    for f in fails[:30]:
        say(console, f"  {f}", "red")
    if len(fails) > 30:
        say(console, f"  ... and {len(fails) - 30} more ({listed_in} lists them all)", "red")


def coupled_vehicles_of(args: argparse.Namespace,
                        default: list[str] | None = None) -> dict[str, Any]:
    """``{name: tot_vehicle.Vehicle}`` of ``--coupled-presets`` (without it ``default``, else
    every preset) and ``--coupled-vehicle`` (by the file's ``name``, else its stem; a repeated
    name gets a prime).

    Raises
    ------
    InvalidParameterError
        No vehicle at all (``--coupled-presets none`` without ``--coupled-vehicle``).
    """
    from tot_vehicle import Vehicle, preset_names

    names = args.coupled_presets
    if names is None:
        names = list(preset_names()) if default is None else default
    return _add_files({n: Vehicle.preset(n) for n in names}, args.coupled_vehicle,
                      "--coupled-presets", "--coupled-vehicle")


def _add_files(out: dict[str, Any], files: list[VehicleArg] | None, option: str,
               file_option: str) -> dict[str, Any]:
    """The presets ``out`` and the vehicles of ``files`` by their ``name`` field or file stem
    (a repeated name gets a prime); at least one."""
    from tot_closedform.errors import InvalidParameterError

    for v in files or []:
        name = v.model.name or Path(v.spec).stem
        while name in out:
            name += "'"
        out[name] = v.model
    if not out:
        raise InvalidParameterError(option, "none", f"at least one vehicle when no "
                                    f"{file_option} is given")
    return out


def error_line(prog: str, message: str) -> None:
    """One usage-error line on stderr, verbatim."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    sys.stderr.flush()


def one_vehicle(args: argparse.Namespace, default: str | None = "paper") -> Any:
    """The one yaw model of ``--vehicle`` (a command of one vehicle); without it the preset
    ``default`` (``None``: ``None``).

    Raises
    ------
    InvalidParameterError
        ``--vehicle`` given more than once.
    """
    from tot_closedform import load_vehicle
    from tot_closedform.errors import InvalidParameterError

    given = args.vehicle or []
    if len(given) > 1:
        raise InvalidParameterError("--vehicle", ", ".join(v.spec for v in given),
                                    f"one vehicle: tot-bench {args.command} runs on one")
    if given:
        return given[0]
    return None if default is None else VehicleArg(default, load_vehicle(default))


def models_of(args: argparse.Namespace) -> dict[str, Any]:
    """``{name: YawModel}`` of ``--presets`` and ``--vehicle``: the presets by name, the other
    vehicles by their ``name`` field or file stem (a repeated name gets a prime).

    Raises
    ------
    InvalidParameterError
        No vehicle at all (``--presets none`` without ``--vehicle``).
    """
    from tot_closedform import load_vehicle, vehicle_names

    out = {n: load_vehicle(n) for n in (vehicle_names() if args.presets is None
                                        else args.presets)}
    files = [v for v in args.vehicle or []  # a preset named twice counts once
             if not (v.spec in out and v.spec in vehicle_names())]
    return _add_files(out, files, "--presets", "--vehicle")
