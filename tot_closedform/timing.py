"""The one timing helper of tot: :func:`time_call`, one statistic (the median).

Every speed figure of the suite (``tot-bench speed``, the benchmark's per-case ``plan()`` time,
``tot-bench coupled --speed``, ``tot-bench identify speed``, :func:`tot_numeric.bench.
speed_figures`, ``python -m benchmarks.readme_figures``) is taken by :func:`time_call`: the
median, over ``repeats`` samples, of the wall-clock (``time.perf_counter``) and CPU
(``time.process_time``) time of ``number`` calls divided by ``number``. The median, not the
minimum: on a shared machine the best run measures a machine with nobody else on it; the
median is what a user sees, and it moves little when a few samples are disturbed.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import check_count

__all__ = ["Timing", "time_call"]


@dataclass(frozen=True)
class Timing:
    """What :func:`time_call` measured.

    Attributes
    ----------
    wall_s : float
        Median wall-clock time of one call (s).
    cpu_s : float
        Median CPU time of one call (s), this process's (all its threads).
    samples : tuple of float
        Wall-clock time of one call (s) in each sample, in order (for a spread, e.g. a
        percentile; the figure is :attr:`wall_s`).
    number : int
        Calls per sample.
    results : tuple
        What the last call of each sample returned (``keep=True``), else empty.
    """

    wall_s: float
    cpu_s: float
    samples: tuple[float, ...]
    number: int
    results: tuple[Any, ...] = ()

    @property
    def repeats(self) -> int:
        """The number of samples."""
        return len(self.samples)


def time_call(fn: Callable[[], Any], *, repeats: int = 5, number: int = 1,
              before: Callable[[], Any] | None = None,
              after: Callable[[Any], Any] | None = None, keep: bool = False) -> Timing:
    """Time ``fn()``: ``repeats`` samples of ``number`` calls each; the median per call.

    Parameters
    ----------
    fn : callable
        The call to time (no arguments; a closure over a counter gives each call new input).
    repeats : int
        Samples (>= 1).
    number : int
        Calls per sample (>= 1): many for a call of microseconds, so that the clock's
        resolution does not matter.
    before : callable, optional
        Called before each sample, not timed (e.g. clearing a cache for a cold start).
    after : callable, optional
        Called with the last result of each sample, not timed (e.g. a check, or
        :func:`benchmarks.interrupt.checkpoint`).
    keep : bool
        Keep the last result of each sample in :attr:`Timing.results`.

    Returns
    -------
    Timing
        ``wall_s`` and ``cpu_s``: the medians per call (s).
    """
    repeats = check_count("repeats", repeats, 1)
    number = check_count("number", number, 1)
    walls: list[float] = []
    cpus: list[float] = []
    results: list[Any] = []
    for _ in range(repeats):
        if before is not None:
            before()
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(number):
            out = fn()
        walls.append((time.perf_counter() - w0) / number)
        cpus.append((time.process_time() - c0) / number)
        if after is not None:
            after(out)
        if keep:
            results.append(out)
    return Timing(wall_s=statistics.median(walls), cpu_s=statistics.median(cpus),
                  samples=tuple(walls), number=number, results=tuple(results))
