"""The result objects of the numeric minimum-time solvers (:class:`ManoeuvreResult`,
:class:`MinTimeResult`) and the control history they carry (:class:`ControlHistory`).

See ``docs/numeric.md`` for what ``success`` means and ``docs/api.md`` for the trajectory
interface every result implements.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.errors import POINTS_MAX, check_count, check_times
from tot_closedform.model import YawModel
from tot_closedform.trajectory import TrajectoryState

__all__ = ["ControlHistory", "ManoeuvreResult", "MinTimeResult"]


@dataclass(frozen=True, eq=False, kw_only=True)
class ManoeuvreResult:
    """Fields and behaviour shared by every numeric optimum of one manoeuvre, in the style of
    scipy's ``OptimizeResult`` (``success``, ``status``, ``message``, a short repr); it
    implements the trajectory interface of ``docs/api.md`` (``duration``, ``switch_times``,
    ``phases``, ``at(t)``). Like every result of the suite it is a frozen dataclass read by
    attribute (no dictionary access: ``dataclasses.asdict`` gives a dict).

    Subclasses: :class:`MinTimeResult` (the decoupled yaw model) and the coupled-vehicle turn
    of :mod:`tot_numeric.coupled`. They add the solution arrays and implement :meth:`at`.

    Attributes
    ----------
    success : bool
        True only when the solver converged **and** the result was verified at the problem's
        own scale: the independent re-integration :attr:`defect` is within :attr:`defect_tol`
        and, where an exact optimum is known, the duration is not shorter than it allows
        (``docs/numeric.md``, "What success means").
    status : str
        The solver's return status (e.g. Ipopt's ``"Solve_Succeeded"``), or one of tot's own:
        ``"Trivial_Zero_Move"`` (nothing to solve) and ``"Solved_To_Double_Precision"`` (Ipopt
        stopped because its step fell below what double precision resolves, and the point
        passed every verification; Ipopt's own status is in ``info["ipopt_status"]``).
    message : str
        Human-readable summary: what converged, what was checked, why not a success.
    duration : float
        Arrival time ``T`` (s).
    switch_times : tuple of float
        Times (s, from the start) at which the input changes, inside ``(0, duration)``; a
        split of an arc at ``r = 0`` is not a switch.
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
        Dimensionless verification defect: the largest error of the independent
        re-integration of the returned input (final state, path limits), each component
        divided by its scale (heading span, rate scale, torque range; ``docs/numeric.md``).
        The absolute components are in ``info["defect_components"]``.
    defect_tol : float
        The relative tolerance :attr:`defect` was held to.
    structure : tuple of str
        The kinds of the phases, ``tuple(p.kind for p in phases)`` (``docs/api.md``: the one
        phase vocabulary; the multiphase NLP's own arc codes are in ``info["subphases"]``).
    info : dict
        Extra details (candidates tried, solver statistics, scales, the exact bound).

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


@dataclass(frozen=True, eq=False)
class ControlHistory:
    """The input a numeric solver returned, as the re-integration and :meth:`MinTimeResult.at`
    apply it: consecutive segments, each with a torque that is constant (no slew limit) or
    linear in time (slew limit).

    Attributes
    ----------
    durations : (M,) ndarray
        Segment durations (s), ``>= 0``.
    u : (M,) ndarray
        Torque at the start of each segment (N m), within ``[u_min, u_max]``.
    du_dt : (M,) ndarray or None
        Torque rate on each segment (N m/s), or ``None`` for a piecewise-constant torque.
    """

    durations: np.ndarray
    u: np.ndarray
    du_dt: np.ndarray | None = None

    @property
    def slew(self) -> bool:
        """True for a continuous, piecewise-linear torque."""
        return self.du_dt is not None

    @cached_property
    def edges(self) -> np.ndarray:
        """Segment boundaries (s from the start), ``M + 1`` values from 0."""
        return np.append(0.0, np.cumsum(self.durations))


@dataclass(frozen=True, eq=False, kw_only=True)
class MinTimeResult(ManoeuvreResult):
    """Outcome of one numeric minimum-time solve of the decoupled yaw model.

    The fields of :class:`ManoeuvreResult`, plus:

    Attributes
    ----------
    t, psi, r, u : numpy.ndarray
        Time (s), heading (rad), yaw rate (rad/s) and torque (N m) on the solution grid (mesh
        and collocation points, increasing ``t``; a time is repeated at a phase boundary so that
        a torque step shows as a step). These are the NLP's values at its nodes.
    model : YawModel
        The vehicle solved for.
    psi0, psi3, r0, r3 : float
        Boundary conditions (rad, rad/s).
    control : ControlHistory or None
        The returned input, as re-integrated (``None`` only for a result with no solution).

    Notes
    -----
    :meth:`at` is the motion of the exact model under :attr:`control`, integrated by CVODES
    from ``(psi0, r0)`` at the problem's scale (``docs/numeric.md``, "The trajectory of a
    result"): not an interpolation of the nodes. It arrives at ``(psi3, r3)`` up to the
    :attr:`defect`. On a cruise at a rate limit that anti-damping makes an unstable
    equilibrium the rate is held, as the re-integration holds it (``docs/numeric.md``,
    "Anti-damping"). Phases of a multiphase result have the solved arc durations; those of a
    collocation result are estimates from its switch-time estimates.
    """

    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    u: np.ndarray
    model: YawModel | None = field(default=None, repr=False)
    psi0: float = 0.0
    psi3: float = 0.0
    r0: float = 0.0
    r3: float = 0.0
    control: ControlHistory | None = field(default=None, repr=False)
    #: re-integrated (psi - psi0, r[, u]) at the segment boundaries, (M + 1, 2 or 3)
    _knots: np.ndarray | None = field(default=None, repr=False)
    #: heading and rate scales of the re-integration (rad, rad/s)
    _scale: tuple[float, float] = field(default=(1.0, 1.0), repr=False)
    #: segments on which the re-integration held the rate at an unstable rate limit, or None
    _held: np.ndarray | None = field(default=None, repr=False)

    def at(self, t: float | np.ndarray) -> TrajectoryState:
        """State at time(s) ``t`` (s from the start), vectorised over numpy arrays.

        The exact model integrated under the returned input (CVODES, relative tolerance 1e-12
        at the problem's scale). Outside ``[0, duration)`` the boundary state is held, as by
        :meth:`tot_closedform.Trajectory.at` (``docs/api.md``): before the start
        ``(psi0, r0)``, from the end on ``(psi3, r3)``, both with ``rdot = 0`` and the holding
        torque of that rate.

        Parameters
        ----------
        t : float or ndarray
            Time(s) (s from the start of the manoeuvre), finite.

        Returns
        -------
        TrajectoryState
            ``psi`` (rad), ``r`` (rad/s), ``rdot`` (rad/s^2), ``u`` (N m), shaped like ``t``.

        Raises
        ------
        InvalidParameterError
            ``t`` is not finite.
        """
        from .verify import dense_states

        tt = check_times(t)
        m = self.model
        flat = tt.ravel()
        psi = np.empty(flat.size)
        r = np.empty(flat.size)
        u = np.empty(flat.size)
        before = flat < 0.0
        after = flat >= self.duration
        inside = ~(before | after)
        psi[before], r[before], u[before] = self.psi0, self.r0, float(m.holding_torque(self.r0))
        psi[after], r[after], u[after] = self.psi3, self.r3, float(m.holding_torque(self.r3))
        if np.any(inside) and self.control is not None and self._knots is not None:
            dp, rr, uu = dense_states(m, self.control, self._knots, self._scale, flat[inside],
                                      self._held)
            psi[inside] = self.psi0 + dp
            r[inside] = rr
            u[inside] = uu
        elif np.any(inside):  # pragma: no cover - a result without a solution has duration 0
            psi[inside], r[inside], u[inside] = self.psi0, self.r0, m.holding_torque(self.r0)
        rdot = np.where(inside, yaw_acceleration(r, u, m.a, m.b, m.alpha), 0.0)
        shape = tt.shape
        return TrajectoryState(psi.reshape(shape), r.reshape(shape), rdot.reshape(shape),
                               u.reshape(shape))

    def sample(self, n: int = 200) -> tuple[np.ndarray, TrajectoryState]:
        """``n`` equally spaced times over ``[0, duration]`` (s) and the state at them."""
        n = check_count("n", n, 2, POINTS_MAX)  # tot_closedform.errors.POINTS_MAX
        t = np.linspace(0.0, self.duration, n)
        return t, self.at(t)
