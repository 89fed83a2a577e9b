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

The ``r|r|`` kink at ``r = 0``: multiphase splits every arc whose rate changes sign at
``r = 0`` (imposed as a constraint), so each subphase has the smooth dynamics
``s a r^2 + b r + c`` of its own sign ``s`` (sign-bounded nodes); collocation uses
``r sqrt(r^2 + eps^2)`` (``eps = 1e-4`` rad/s, error below ``eps^2/2``). The re-integration
that gives the defect always uses the exact ``r|r|``.

Measured (paper vehicle unless stated, CasADi 3.8.2, 2-core machine under load): multiphase
relative arrival-time error against ``plan()`` at most 2.4e-11 on the 42 test cases (3.7e-11
without the closed form), switch times within 1.4e-10 s; re-solve median about 3.5 to 4 ms
(1 to 3 Ipopt iterations from the closed form), build about 80 ms per phase structure.
Collocation: mean relative error 6.4e-3, 1.4e-3, 2.5e-4, 4.9e-5, 1.7e-5 at N = 12, 25, 50,
100, 200 (observed rate N^-2.2), never shorter than ``T*``; N = 100 re-solve about 30 ms.
"""

from .coupled import CoupledTurnResult, TurnPhase, solve_min_time_turn
from .result import ManoeuvreResult, MinTimeResult
from .solver import DEFAULTS, MinTimeSolver, clear_cache, solve_min_time
from .verify import resimulate

__all__ = ["DEFAULTS", "CoupledTurnResult", "ManoeuvreResult", "MinTimeResult", "MinTimeSolver",
           "TurnPhase", "clear_cache", "resimulate", "solve_min_time", "solve_min_time_turn"]
