"""Minimum-time heading manoeuvres solved numerically with CasADi + Ipopt.

The independent check of :func:`tot_closedform.plan`, and the fallback where no closed form
applies (a torque slew limit, or only the paper's equations at hand). The formulations, their
tolerances and what ``success`` means are derived in ``docs/numeric.md``.

- :func:`solve_min_time` and :class:`MinTimeSolver` (build once, solve many);
  ``method="multiphase"`` (one phase per arc, bang torque fixed, accurate to ~1e-11) or
  ``method="collocation"`` (one phase, free final time, bounded torque, optional rate and
  torque-slew limits; arrival-time error ~N^-2).
- :class:`MinTimeResult` (a :class:`ManoeuvreResult`): scipy-``OptimizeResult``-style outcome
  with the trajectory interface of ``docs/api.md`` (``duration``, ``switch_times``,
  ``phases``, vectorised ``at(t)``), so that it can be the reference of
  :func:`tot_control.simulate`; ``success`` only when verified at the problem's scale (the
  re-integration of :mod:`tot_numeric.verify`) and not shorter than plan()'s exact minimum.
- :func:`solve_min_time_turn` (:mod:`tot_numeric.coupled`): the minimum-time turn of the
  coupled surge-sway-yaw vehicle, a :class:`CoupledTurnResult` (``docs/vehicle.md``).
- :func:`tot_numeric.bench.speed_figures`: re-solve and build times.
- :mod:`tot_numeric.ipopt`: the Ipopt helpers every CasADi + Ipopt problem of the suite shares
  (default options, converged statuses, the check of a caller's ``ipopt_options``).

The ``r|r|`` kink at ``r = 0``: multiphase splits every arc whose rate changes sign at
``r = 0`` (imposed as a constraint), so each subphase has the smooth dynamics
``s a r^2 + b r + u/alpha`` of its own sign ``s``; collocation uses ``r sqrt(r^2 + eps^2)``
(``eps = 1e-4`` rad/s, error below ``eps^2/2``). Both are
:func:`tot_closedform.dynamics.yaw_acceleration` with a different ``absf``; the re-integration
uses the exact ``|r|``.
"""

from .coupled import CoupledTurnResult, TurnPhase, solve_min_time_turn
from .result import ControlHistory, ManoeuvreResult, MinTimeResult
from .solver import BOUND_MARGIN, DEFAULTS, MinTimeSolver, clear_cache, solve_min_time
from .verify import resimulate

__all__ = ["BOUND_MARGIN", "DEFAULTS", "ControlHistory", "CoupledTurnResult", "ManoeuvreResult",
           "MinTimeResult", "MinTimeSolver", "TurnPhase", "clear_cache", "resimulate",
           "solve_min_time", "solve_min_time_turn"]
