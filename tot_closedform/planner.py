"""The exact minimum-time heading planner: :func:`plan` (one manoeuvre) and :func:`plan_many`
(vectorised).

Structure (Pontryagin, ``docs/structure.md``): at most one torque switch. Let ``G`` be the
heading change of the single arc that takes ``r0`` to ``r3`` (``u_max`` if ``r3 > r0``, else
``u_min``): the switching curve through the target. If ``dpsi > G`` the optimum is ``u_max``
then ``u_min``; if ``dpsi < G`` it is the mirror image (``u_min`` then ``u_max``), solved in
the frame ``r -> -r``, ``u -> -u`` (:class:`~tot_closedform.model.TorqueOrder`); if equal,
the single arc. Without a rate limit there is no cruise; with ``|r| <= r_max`` binding,
bang - cruise at ``r_max`` (holding torque) - bang. A start beyond ``r_max`` first recovers
(full torque against the rate until ``|r| = r_max``).

The switch is found by Halley's iteration (Newton's where Halley's denominator fails, bisection
or bracket growth where a step leaves the bracket) on the duration ``sigma`` of the
positive-rate part of the first arc, not on the switch rate: for long moves the switch rate is
indistinguishable from the terminal rate in floating point, its duration is not
(``docs/planner.md``). The miss ``F(sigma)`` (heading reached minus target) has
``F' = r_s (1 - q_up(r_s)/q_down(r_s)) > 0``.

This module is the planner's public face; the code lives in four private modules:

- :mod:`tot_closedform._switch`: every formula the scalar and the batch paths share (the
  constants, the rate-limit slack test, the double integrator's switch rate, the blend weight
  of the initial guess, the miss function and its slopes, the stopping rule, the Taylor exit),
  on floats and arrays alike; the arc integrals are :mod:`tot_closedform.arcs` and its batch
  twin :mod:`tot_closedform._batch`. The tests hold the two paths against each other formula
  by formula.
- :mod:`tot_closedform._plan_scalar`: :func:`plan`;
- :mod:`tot_closedform._plan_batch`: :func:`plan_many` and :class:`BatchPlan`;
- :mod:`tot_closedform._ranges`: request validation and the supported ranges.
"""

from __future__ import annotations

import math

from ._plan_batch import BatchPlan, plan_many
from ._plan_scalar import plan
from ._ranges import HEADING_MAX, RATE_LIMIT_MIN, RATE_MAX, validate_request
from ._switch import (
    blend_weight,
    converged,
    cruise_excess,
    di_switch_rate_sq,
    limit_slack,
    miss,
    resolvable,
    taylor_exit,
)
from .errors import ConvergenceError, check_finite

__all__ = ["BatchPlan", "ConvergenceError", "HEADING_MAX", "RATE_MAX", "RATE_LIMIT_MIN",
           "blend_weight", "converged", "cruise_excess", "di_switch_rate_sq", "limit_slack",
           "miss", "plan", "plan_many", "resolvable", "shortest_turn", "taylor_exit",
           "validate_request"]


def shortest_turn(psi0: float, psi3: float) -> float:
    """Target heading equivalent to ``psi3`` modulo ``2 pi`` with ``psi3' - psi0`` in
    ``(-pi, pi]`` (rad): pass it as ``psi3`` to :func:`plan` for the usual shortest turn."""
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    d = math.remainder(psi3 - psi0, 2.0 * math.pi)
    if d == -math.pi:
        d = math.pi
    return psi0 + d
