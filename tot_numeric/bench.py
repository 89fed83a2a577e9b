"""Speed figures of the numeric solvers, for the ``tot-bench speed`` command (not a test).

Targets: multiphase re-solve median <= 5 ms, collocation (N = 100) re-solve median <= 60 ms,
with the build times beside them (``docs/numeric.md``, "Measured accuracy and speed": about
3 ms, 150 ms to build, and 25 ms on a 2-core machine). Every time is taken with
:func:`tot_closedform.timing.time_call`, the suite's one timing helper (one call per sample,
so that each sample is one solve; the figures are medians, the 90th percentile of the samples
shows their spread).
"""

from __future__ import annotations

import itertools
import math
import platform
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.model import YawModel
from tot_closedform.timing import time_call

from .solver import MinTimeSolver

__all__ = ["speed_figures"]


def _moves(repeats: int) -> list[float]:
    """Rest-to-rest moves (rad) cycled over during the timing: pi/4 .. 2 pi, both ways."""
    base = np.linspace(math.pi / 4, 2 * math.pi, 7)
    moves = np.concatenate([base, -base])
    return [float(moves[i % moves.size]) for i in range(repeats)]


def _time_solves(solver: MinTimeSolver, model: YawModel, moves: list[float]
                 ) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall time (s) of each re-solve (one solve per sample), Ipopt's own time (s) of each,
    and the number of solves that were not a success."""
    cycle = itertools.cycle(moves)
    tm = time_call(lambda: solver.solve(model, 0.0, next(cycle)), repeats=len(moves),
                   keep=True)
    results, wall = tm.results, tm.samples
    ipopt = [r.info.get("ipopt_time_s", math.nan) for r in results]
    failures = sum(not r.success for r in results)
    return np.array(wall), np.array(ipopt), failures


def speed_figures(repeats: int = 50, model: YawModel | None = None,
                  collocation_intervals: int = 100) -> dict[str, Any]:
    """Measure build and re-solve times of :class:`~tot_numeric.MinTimeSolver`.

    Parameters
    ----------
    repeats : int
        Re-solves per method (after one warm-up solve), cycling over rest-to-rest moves
        from pi/4 to 2 pi rad in both directions (so the boundary conditions change at
        every solve).
    model : YawModel, optional
        The vehicle (default: the paper's).
    collocation_intervals : int
        ``N`` of the collocation solver (the target is stated for 100).

    Returns
    -------
    dict
        ``multiphase`` and ``collocation`` entries, each with ``build_ms`` (NLP
        construction, per structure for multiphase), ``first_solve_ms``,
        ``resolve_median_ms``, ``resolve_p90_ms`` (the whole :meth:`MinTimeSolver.solve`:
        closed-form guess, Ipopt, CVODES re-integration), ``ipopt_median_ms`` (the Ipopt
        call alone), ``failures``, ``repeats``; plus ``environment``.
    """
    model = YawModel.paper() if model is None else model
    repeats = max(int(repeats), 1)
    moves = _moves(repeats)
    out: dict[str, Any] = {}
    for method, kwargs in (("multiphase", {}),
                           ("collocation", {"intervals": collocation_intervals})):
        tb = time_call(lambda m=method, k=kwargs: MinTimeSolver(m, **k), repeats=1, keep=True)
        build, solver = tb.wall_s, tb.results[0]
        tf = time_call(lambda s=solver: s.solve(model, 0.0, math.pi / 2), repeats=1, keep=True)
        first_ms, first = 1e3 * tf.wall_s, tf.results[0]
        wall, ipopt, failures = _time_solves(solver, model, moves)
        per_nlp = {"+".join(k) if isinstance(k, tuple) else ("slew" if k else "plain"): v * 1e3
                   for k, v in solver.build_times.items()}
        out[method] = {
            "build_ms": build * 1e3,
            "build_per_nlp_ms": per_nlp,
            "first_solve_ms": first_ms,
            "resolve_median_ms": float(np.median(wall) * 1e3),  # == time_call's wall_s
            "resolve_p90_ms": float(np.percentile(wall, 90) * 1e3),
            "ipopt_median_ms": float(np.nanmedian(ipopt) * 1e3),
            "iterations_first": first.iterations,
            "failures": int(failures),
            "repeats": repeats,
            "intervals": solver.intervals,
            "degree": solver.degree,
        }
    out["environment"] = {"casadi": ca.__version__, "python": platform.python_version(),
                          "machine": platform.machine(), "model": model.name or "custom"}
    return out


if __name__ == "__main__":  # python -m tot_numeric.bench [repeats]
    import json
    import sys

    print(json.dumps(speed_figures(int(sys.argv[1]) if len(sys.argv) > 1 else 50), indent=1))
