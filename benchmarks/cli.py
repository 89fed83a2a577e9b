"""The ``tot-bench`` command.

``tot-bench`` with no arguments runs the default suite: every bundled vehicle x 24 manoeuvres,
each solved by the closed form ``plan()``, the paper's equations, multiphase Ipopt and
collocation at N = 25, 50, 100, 200, plus a quick speed comparison, the errata table, the
quick coupled part (``coupled --quick``) and the quick autopilot part (``autopilot --quick``);
it writes CSV, JSON, PNG figures and ``report.md`` to ``--out`` (default
``./tot-bench-results``) and exits non-zero when a check fails. ``docs/cli.md`` describes the
commands, the exit statuses and the output files.

Subcommands: ``compare`` (the suite, with filters), ``sweep`` (a resumable grid on a process
pool or Dask), ``speed``, ``plot`` (one manoeuvre, like the paper's Fig. 2), ``track``
(closed-loop simulations of tot_control), ``errata`` (the paper's errata, printed vs corrected
vs integrated), ``coupled`` (the closed form against the coupled vehicle's minimum-time turn),
``identify`` (fit the planning model to logs; the excitation study), ``autopilot`` (the
time-optimal autopilot against SMC / ST-SMC tracking).

Exit statuses: 0 every check passed, 1 a check failed (a closed-form/numeric disagreement
beyond its tolerance, ...), 2 usage error (one line on stderr), 130 interrupted.

Adding a subcommand
-------------------
Each subcommand is a module ``benchmarks/commands/<name>.py`` listed in
:data:`benchmarks.commands.COMMANDS`. The module defines:

``NAME``
    The subcommand's name.
``register(subparsers, parents) -> argparse.ArgumentParser``
    Adds the subparser: ``subparsers.add_parser(NAME, help=..., description=...,
    parents=[parents.out, parents.vehicle, ...])``, then its own options. Shared options come
    from the parents (:class:`benchmarks.commands.options.Parents`: ``out``, ``vehicles``,
    ``vehicle``, ``progress``, ``tolerances``, ``numeric``, ``batch``, ``figures``, ``quick``,
    ``speed``, ``coupled``, ``degrees``), never re-declared, so that an option has one name
    and one meaning everywhere (a default that differs per command is ``None`` in the parent
    and resolved by the command, its help saying so). Every value is validated by a
    ``type=`` function of :mod:`benchmarks.commands.options` (``positive_int``,
    ``number_list(...)``, ``vehicle_spec``, ...): a bad value is a one-line usage error, exit 2.
    Every option has a help text; defaults are shown automatically.
``run(args, console) -> int``
    Does the work and returns the exit status (``EXIT_OK``, ``EXIT_DISAGREE``). ``console`` is
    a Rich console: print user text and messages verbatim with
    :func:`~benchmarks.commands.options.say` or ``rich.text.Text``, never through markup.
    ``args.command_line`` is the command as typed (for reports). A ``ValueError`` or
    ``OSError`` (bad input found late, e.g. an impossible manoeuvre) becomes a one-line usage
    error, exit 2. Long work shows progress; a report states only what was checked.
``interrupted(args) -> str`` (optional)
    The message after Ctrl-C, e.g. where the finished results are kept.

:func:`main` installs the SIGINT handler of :mod:`benchmarks.interrupt` around ``run``: a
``KeyboardInterrupt`` ends the command with exit status 130. Code that runs Ipopt calls
:func:`benchmarks.interrupt.checkpoint` after each solve (CasADi swallows interrupts), and
nothing is written after an interrupt.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys
from typing import Any

from .commands import COMMANDS
from .commands.options import (
    EXIT_DISAGREE,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    UNITS_TEXT,
    Parser,
    describe,
    error_line,
    make_parents,
)

__all__ = ["main", "module_main", "build_parser", "COMMANDS", "EXIT_DISAGREE", "EXIT_USAGE",
           "EXIT_INTERRUPTED"]

#: What ``tot-bench`` with no command runs (options after it go to ``compare``).
DEFAULT_SUITE = ["compare", "--with-speed", "--with-errata", "--with-coupled", "--with-autopilot"]

EPILOG = """\
With no COMMAND: the default suite, 'compare --with-speed --with-errata --with-coupled
--with-autopilot' (options after it go to compare; leave a part out by running compare with
the others). 'tot-bench COMMAND --help' lists each command's options and defaults.

Exit status: 0 every check passed; 1 a check failed (a closed-form/numeric disagreement beyond
its tolerance); 2 usage error (a bad option value, vehicle file or manoeuvre: one line on
stderr); 130 interrupted (compare and sweep keep every finished case: re-run the same command
to resume; coupled, autopilot and identify study keep their finished rows).

""" + describe(UNITS_TEXT)


def _build() -> tuple[argparse.ArgumentParser, dict[str, Any]]:
    ap = Parser(prog="tot-bench",
                description="Time-optimal heading manoeuvres: the closed form against the "
                            "CasADi/Ipopt optimum (arrival times, accuracy, speed, figures).",
                epilog=EPILOG)
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    parents = make_parents()
    modules: dict[str, Any] = {}
    for name in COMMANDS:
        mod = importlib.import_module(f"{__package__}.commands.{name}")
        modules[mod.NAME] = (mod, mod.register(sub, parents))
    return ap, modules


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``tot-bench`` with every subcommand."""
    return _build()[0]


def _console() -> Any:
    """The Rich console of a command: markup and emoji codes off, so that every string is
    printed verbatim (vehicle names, paths, messages: ``[u_min, u_max]`` stays), whoever
    prints it; styles go through ``rich.text.Text``. On a terminal its tables fit the
    terminal's width; otherwise (a pipe, a file) they are plain aligned text and nothing is
    wrapped (:func:`benchmarks.report.plain_console`)."""
    from rich.console import Console

    kw: dict[str, Any] = {"markup": False, "emoji": False, "highlight": False}
    if sys.stdout.isatty():  # tables fit the terminal (Rich wraps their cells)
        return Console(**kw)
    from .report import plain_console

    return plain_console(**kw)  # a pipe or a file: plain tables, no wrapping


def _select_backend() -> None:
    """Agg unless the user chose a backend (MPLBACKEND) or pyplot is already in use."""
    if "MPLBACKEND" not in os.environ and "matplotlib.pyplot" not in sys.modules:
        import matplotlib

        matplotlib.use("Agg")


def main(argv: list[str] | None = None, *, deadline: bool | None = None) -> int:
    """Entry point of ``tot-bench``; returns the exit status (usage errors too: 2).

    ``deadline`` (default: ``argv is None``, i.e. the command line itself): a command still
    running 1 s after Ctrl-C is ended at once with exit status 130
    (:mod:`benchmarks.interrupt`); a test that calls ``main([...])`` in-process is never ended
    that way."""
    from . import interrupt

    hard = argv is None if deadline is None else deadline
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        interrupt.check_environment()
    except ValueError as exc:
        error_line("tot-bench", str(exc))
        return EXIT_USAGE
    with interrupt.guard(deadline=hard):  # first: Ctrl-C at any moment is exit 130
        try:
            rc = _main(argv, interrupt)
        except KeyboardInterrupt:  # the options were being read: nothing has started
            interrupt.report("tot-bench: interrupted")
            rc = EXIT_INTERRUPTED
        except Exception:  # after Ctrl-C, an error is its consequence (an import that turns
            if not interrupt.interrupted():  # the KeyboardInterrupt into ImportError)
                raise
            interrupt.report("tot-bench: interrupted")
            rc = EXIT_INTERRUPTED
        if hard and rc == EXIT_INTERRUPTED:  # the line is printed, every result on disk: now
            interrupt.exit_now(rc)  # (no teardown that could hang or end by SIGINT)
    return rc


def _main(argv: list[str], interrupt: Any) -> int:
    typed = "tot-bench " + shlex.join(argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = DEFAULT_SUITE + argv
    parser, modules = _build()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # said by the subcommand, whose options these are not
            sub = modules[args.command][1] if args.command in modules else parser
            sub.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # --help (0) or a usage error (2): argparse printed it
        interrupt.checkpoint()  # an interrupt while the options were checked wins
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    interrupt.checkpoint()  # e.g. swallowed while an --ipopt option was tried
    if args.command is None:  # pragma: no cover - argv[0] is always a command here
        parser.print_help()
        return 0
    module = modules[args.command][0]
    command = "tot-bench " + shlex.join(argv)
    args.command_line = command if command == typed.rstrip() else f"{typed}  (= {command})"
    prog = " ".join(["tot-bench", args.command, *([args.mode] if getattr(args, "mode", None)
                                                  else [])])

    def message() -> str:
        try:
            msg = module.interrupted(args) if hasattr(module, "interrupted") else "interrupted"
        except Exception:  # the deadline must print something
            msg = "interrupted"
        return f"{prog}: {msg}"

    interrupt.set_message(message)
    _select_backend()
    console = _console()
    try:
        rc = int(module.run(args, console))
        interrupt.finishing()  # the test hook (TOT_BENCH_SIGINT_AFTER) fires by now
        interrupt.checkpoint()  # an interrupt swallowed at the very end still counts
    except Exception as exc:
        if not interrupt.interrupted():
            if isinstance(exc, ValueError | OSError):  # bad input found late: usage
                error_line(prog, str(exc) or type(exc).__name__)
                return EXIT_USAGE
            raise
        # after Ctrl-C, an error is its consequence (e.g. CasADi's CVODES reports an
        # interrupted right-hand side as CV_RHSFUNC_FAIL): the run was interrupted
        rc = EXIT_INTERRUPTED
    except KeyboardInterrupt:
        rc = EXIT_INTERRUPTED
    if rc == EXIT_INTERRUPTED:
        interrupt.acknowledge()
        interrupt.report(message())
    return rc


def module_main(name: str, argv: list[str] | None = None) -> int:
    """``python -m benchmarks.<name> ARGS`` is ``tot-bench <name> ARGS`` (``argv`` default
    ``sys.argv[1:]``): the modules of the work call this, and have no parser of their own."""
    return main([name, *(sys.argv[1:] if argv is None else argv)], deadline=argv is None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
