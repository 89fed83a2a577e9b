"""Minimum-time heading manoeuvres solved numerically with CasADi + Ipopt (issue 3).

The independent check of :func:`tot_closedform.plan`, and the fallback where no closed form
applies (a torque slew limit, or only the paper's equations at hand). DESIGN.md section 5.

- :func:`solve_min_time` and :class:`MinTimeSolver` (build once, solve many);
  ``method="multiphase"`` (one phase per arc, bang torque fixed, accurate to ~1e-10) or
  ``method="collocation"`` (one phase, free final time, bounded torque, optional rate and
  torque-slew limits).
- :class:`MinTimeResult`: scipy-``OptimizeResult``-style outcome, with the re-integration
  ``defect`` of :mod:`tot_numeric.verify`.
- :func:`tot_numeric.bench.speed_figures`: re-solve and build times.
"""

from .result import MinTimeResult
from .solver import DEFAULTS, MinTimeSolver, clear_cache, solve_min_time
from .verify import resimulate

__all__ = ["DEFAULTS", "MinTimeResult", "MinTimeSolver", "clear_cache", "resimulate",
           "solve_min_time"]
