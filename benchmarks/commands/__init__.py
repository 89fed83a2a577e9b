"""The subcommands of ``tot-bench``, one module each (see :mod:`benchmarks.cli` for the
pattern a module follows). :data:`COMMANDS` lists them in the order of the help."""

from __future__ import annotations

#: Modules of the subcommands (``benchmarks.commands.<name>``), in the order of ``--help``.
COMMANDS: tuple[str, ...] = ("compare", "sweep", "speed", "plot", "track", "errata", "coupled",
                             "identify", "autopilot")
