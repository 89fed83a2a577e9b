"""The result object of the numeric minimum-time solvers (:class:`MinTimeResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["MinTimeResult"]


@dataclass(frozen=True, eq=False)
class MinTimeResult:
    """Outcome of one numeric minimum-time solve, in the style of scipy's ``OptimizeResult``.

    Attributes
    ----------
    success : bool
        True only when Ipopt converged (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``)
        **and** the re-integration :attr:`defect` is within :attr:`defect_tol`.
    status : str
        Ipopt's return status (e.g. ``"Solve_Succeeded"``, ``"Maximum_Iterations_Exceeded"``).
    message : str
        Human-readable summary.
    duration : float
        Arrival time ``T`` (s).
    switch_times : tuple of float
        Times (s) at which the torque changes. Multiphase: exact phase boundaries (a split at
        ``r = 0`` is not a torque change and is not listed). Collocation: estimates from the
        discrete torque (one per crossing between the bounds or to/from a cruise).
    t, psi, r, u : numpy.ndarray
        Time (s), heading (rad), yaw rate (rad/s) and torque (N m) on the solution grid (mesh
        and collocation points, increasing ``t``; a time is repeated at a phase boundary so that
        a torque step shows as a step).
    iterations : int
        Ipopt iterations (summed over all candidate structures tried).
    build_time_s : float
        Wall time (s) spent building NLPs during this call (0 when every NLP was cached).
    solve_time_s : float
        Wall time (s) of the Ipopt solve(s), the initial guess and the re-integration.
    method : str
        ``"multiphase"`` or ``"collocation"``.
    defect : float
        Final-state error ``max(|psi(T) - psi3| (rad), |r(T) - r3| (rad/s))`` when the returned
        torque is re-integrated with CasADi's CVODES integrator and the exact model
        ``r' = a r|r| + b r + u/alpha`` (DESIGN.md section 5: constraints hold only at nodes).
    defect_tol : float
        Tolerance used for :attr:`success`.
    structure : tuple of str
        Multiphase: the phase sequence solved (e.g. ``("max+", "min+")``, ``"cruise+"``);
        collocation: ``("collocation",)``.
    info : dict
        Extra details (candidates tried, Ipopt statistics, parameters).

    Results compare by identity (``eq=False``): they hold numpy arrays.
    """

    success: bool
    status: str
    message: str
    duration: float
    switch_times: tuple[float, ...]
    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    u: np.ndarray
    iterations: int
    build_time_s: float
    solve_time_s: float
    method: str
    defect: float
    defect_tol: float = 1e-6
    structure: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __repr__(self) -> str:  # short, like OptimizeResult
        return (f"MinTimeResult(success={self.success}, status={self.status!r}, "
                f"duration={self.duration!r}, switch_times={self.switch_times!r}, "
                f"iterations={self.iterations}, defect={self.defect:.3g}, "
                f"method={self.method!r}, structure={self.structure!r})")

    def __getitem__(self, key: str) -> Any:
        """Dictionary-style access, as for scipy's ``OptimizeResult``."""
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def keys(self) -> list[str]:
        """Names of the result fields."""
        return [f for f in self.__dataclass_fields__ if f != "info"]
