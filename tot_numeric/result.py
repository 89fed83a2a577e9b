"""The result objects of the numeric minimum-time solvers (:class:`ManoeuvreResult`,
:class:`MinTimeResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ManoeuvreResult", "MinTimeResult"]


@dataclass(frozen=True, eq=False, kw_only=True)
class ManoeuvreResult:
    """Fields and behaviour shared by every numeric optimum of one manoeuvre, in the style of
    scipy's ``OptimizeResult``; it implements the trajectory interface of ``docs/api.md``
    (``duration``, ``switch_times``, ``phases``, ``at(t)``).

    Subclasses: :class:`MinTimeResult` (the decoupled yaw model) and the coupled-vehicle turn
    of :mod:`tot_numeric.coupled`. They add the solution arrays and implement :meth:`at`.

    Attributes
    ----------
    success : bool
        True only when the solver converged **and** the result was verified at the problem's
        own scale: the independent re-integration :attr:`defect` is within :attr:`defect_tol`
        and, where an exact optimum is known, the duration is not shorter than it allows
        (``docs/numeric.md``).
    status : str
        The solver's return status (e.g. Ipopt's ``"Solve_Succeeded"``).
    message : str
        Human-readable summary: what converged, what was checked, why not a success.
    duration : float
        Arrival time ``T`` (s).
    switch_times : tuple of float
        Times (s, from the start) at which the input changes, inside ``(0, duration)``.
    phases : tuple
        The phases in order (:class:`tot_closedform.Phase` for yaw results), each with its
        duration stored exactly.
    iterations : int
        Solver iterations (summed over everything tried).
    build_time_s, solve_time_s : float
        Wall time (s) spent building NLPs during this call, and solving (guess, solves,
        re-integration).
    method : str
        The formulation (``"multiphase"``, ``"collocation"``, ...).
    defect : float
        Final-state error of the independent re-integration of the returned input.
    defect_tol : float
        The tolerance :attr:`defect` was held to (at the problem's scale).
    structure : tuple of str
        The phase sequence solved.
    info : dict
        Extra details (candidates tried, solver statistics, parameters).

    Results compare by identity (``eq=False``): they hold numpy arrays.
    """

    success: bool
    status: str
    message: str
    duration: float
    switch_times: tuple[float, ...]
    phases: tuple[Any, ...] = ()
    iterations: int = 0
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    method: str = ""
    defect: float = float("nan")
    defect_tol: float = 0.0
    structure: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def at(self, t: Any) -> Any:  # pragma: no cover - every subclass implements it
        """State at time(s) ``t`` (s from the start), vectorised."""
        raise NotImplementedError

    def __repr__(self) -> str:  # short, like OptimizeResult
        return (f"{type(self).__name__}(success={self.success}, status={self.status!r}, "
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


@dataclass(frozen=True, eq=False, kw_only=True)
class MinTimeResult(ManoeuvreResult):
    """Outcome of one numeric minimum-time solve of the decoupled yaw model.

    The fields of :class:`ManoeuvreResult`, plus:

    Attributes
    ----------
    t, psi, r, u : numpy.ndarray
        Time (s), heading (rad), yaw rate (rad/s) and torque (N m) on the solution grid (mesh
        and collocation points, increasing ``t``; a time is repeated at a phase boundary so that
        a torque step shows as a step).
    """

    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    u: np.ndarray
