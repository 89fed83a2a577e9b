"""Shared pieces of the numeric solvers: input checks, collocation coefficients, and access to
the closed-form planner of :mod:`tot_closedform` (optional at run time). The Ipopt helpers
live in the public :mod:`tot_numeric.ipopt` (re-exported here for the modules that still
import them from this one)."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.planner import validate_request as validate_plan_request

from .ipopt import (
    IPOPT_DEFAULTS,
    captured_stderr,
    ipopt_converged,
    merge_ipopt_options,
    scaled_dual_infeasibility,
    validate_ipopt_options,
)

__all__ = [
    "BoundaryConditions",
    "IPOPT_DEFAULTS",
    "captured_stderr",
    "collocation_coefficients",
    "get_plan",
    "ipopt_converged",
    "merge_ipopt_options",
    "scaled_dual_infeasibility",
    "validate_ipopt_options",
    "validate_request",
]

def get_plan() -> Callable[..., Any] | None:
    """``tot_closedform.plan`` if it can be imported, else ``None`` (the numeric solver then
    searches over the torque orders on its own)."""
    try:
        from tot_closedform import plan
    except ImportError:  # pragma: no cover - only while the planner is missing
        return None
    return plan


class BoundaryConditions:
    """Validated request: boundary conditions (rad, rad/s), rate limit and slew limit."""

    __slots__ = ("psi0", "psi3", "r0", "r3", "r_max", "u_rate_max")

    def __init__(self, psi0: float, psi3: float, r0: float, r3: float,
                 r_max: float | None, u_rate_max: float | None) -> None:
        self.psi0 = psi0
        self.psi3 = psi3
        self.r0 = r0
        self.r3 = r3
        self.r_max = r_max
        self.u_rate_max = u_rate_max

    @property
    def r_max_value(self) -> float:
        """``r_max`` or ``inf``."""
        return math.inf if self.r_max is None else self.r_max


def validate_request(model: Any, psi0: float, psi3: float, r0: float, r3: float,
                     r_max: float | None, u_rate_max: float | None = None) -> BoundaryConditions:
    """Check a request before any solve and raise on bad input.

    Raises
    ------
    InvalidParameterError
        ``model`` is not a :class:`~tot_closedform.model.YawModel`, a number is not finite,
        ``r_max <= 0`` or ``u_rate_max <= 0``.
    UnreachableStateError
        ``r0`` or ``r3`` is not strictly between the terminal rates under ``u_min`` and
        ``u_max`` (no trajectory can start or end there, ``docs/structure.md``), or exceeds
        ``r_max``.
    """
    psi0, psi3, r0, r3, r_max = validate_plan_request(model, psi0, psi3, r0, r3, r_max)
    if u_rate_max is not None:
        try:
            ur = float(u_rate_max)
        except (TypeError, ValueError):
            raise InvalidParameterError("u_rate_max", u_rate_max,
                                        "None or a number > 0 N m/s") from None
        if math.isnan(ur) or not ur > 0.0:
            raise InvalidParameterError("u_rate_max", u_rate_max, "None or a number > 0 N m/s")
        u_rate_max = None if math.isinf(ur) else ur
    return BoundaryConditions(psi0, psi3, r0, r3, r_max, u_rate_max)


@lru_cache(maxsize=32)
def collocation_coefficients(degree: int, scheme: str) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray, np.ndarray]:
    """Lagrange collocation data on the unit interval.

    Returns
    -------
    tau : (d+1,) array
        ``0`` followed by the ``d`` collocation points (Radau IIA or Gauss-Legendre).
    C : (d+1, d+1) array
        ``C[j, k]``: derivative of basis polynomial ``j`` at point ``k``.
    D : (d+1,) array
        Basis values at ``tau = 1`` (continuity).
    B : (d+1,) array
        Quadrature weights (integral of each basis polynomial over [0, 1]).
    """
    if scheme not in ("radau", "legendre"):
        raise InvalidParameterError("scheme", scheme, "'radau' or 'legendre'")
    if int(degree) != degree or not 1 <= degree <= 9:
        raise InvalidParameterError("degree", degree, "an integer in 1..9")
    d = int(degree)
    tau = np.append(0.0, ca.collocation_points(d, scheme))
    C = np.zeros((d + 1, d + 1))
    D = np.zeros(d + 1)
    B = np.zeros(d + 1)
    for j in range(d + 1):
        p = np.poly1d([1.0])
        for k in range(d + 1):
            if k != j:
                p *= np.poly1d([1.0, -tau[k]]) / (tau[j] - tau[k])
        D[j] = p(1.0)
        dp = np.polyder(p)
        for k in range(d + 1):
            C[j, k] = dp(tau[k])
        B[j] = np.polyint(p)(1.0)
    return tau, C, D, B
