"""Result objects of the closed-form planner: :class:`Phase`, :class:`Trajectory`."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple, Protocol

import numpy as np

from . import _batch
from .errors import POINTS_MAX, check_count, check_times
from .model import YawModel

__all__ = ["PHASE_KINDS", "ManoeuvreTrajectory", "Phase", "Trajectory", "TrajectoryState",
           "phase_kind"]

#: The phase kinds of every manoeuvre result (``docs/api.md``): the input at its upper / lower
#: bound, a constant input strictly inside the bounds, the input slewing at its rate limit (up /
#: down), the input's lag approaching the upper / lower bound.
PHASE_KINDS = ("bang+", "bang-", "hold", "ramp+", "ramp-", "lag+", "lag-")


def phase_kind(u: float, u_min: float, u_max: float, tol: float = 0.0) -> str:
    """The kind of a phase of constant input ``u`` with the bounds ``[u_min, u_max]``:
    ``"bang+"`` within ``tol`` of ``u_max``, ``"bang-"`` within ``tol`` of ``u_min``, else
    ``"hold"`` (input units)."""
    if u >= u_max - tol:
        return "bang+"
    if u <= u_min + tol:
        return "bang-"
    return "hold"


class TrajectoryState(NamedTuple):
    """State of a trajectory at given times (arrays shaped like the query times)."""

    psi: np.ndarray
    """Heading (rad)."""
    r: np.ndarray
    """Yaw rate (rad/s)."""
    rdot: np.ndarray
    """Yaw acceleration (rad/s^2)."""
    u: np.ndarray
    """Torque (N m)."""


class Phase(NamedTuple):
    """One constant-input phase of a manoeuvre (an immutable record); the phase record of every
    yaw trajectory of the suite (closed form, the paper's construction, numeric optima, a
    fitted log).

    ``kind`` is one of :data:`PHASE_KINDS`, the one vocabulary of the suite (``docs/api.md``):
    ``"bang+"`` / ``"bang-"`` for the input at its upper / lower bound, ``"hold"`` for a
    constant input strictly inside the bounds (the cruise's holding torque, a logged input held
    between samples). ``role`` is the phase's part in the closed form's skeleton
    (``docs/structure.md``) where it is known: ``"recover"`` (full torque against a start rate
    beyond the rate limit), ``"accelerate"``, ``"cruise"`` (at the rate limit) or ``"brake"``;
    ``""`` otherwise (a collocation estimate, a log). Each phase is a maximal interval of
    constant input: consecutive phases differ in input. Times in s from the start of the
    manoeuvre, headings in rad, rates in rad/s, torque in N m (or the model's input units).

    Attributes
    ----------
    kind : str
        ``"bang+"``, ``"bang-"`` or ``"hold"`` (:data:`PHASE_KINDS`).
    t_start : float
        Start (s, from the start of the manoeuvre).
    duration : float
        Duration (s), stored exactly.
    u : float
        Torque (N m), constant over the phase.
    r_start, r_end : float
        Yaw rate at the start and the end (rad/s).
    psi_start, psi_end : float
        Heading at the start and the end (rad).
    role : str
        ``"recover"``, ``"accelerate"``, ``"cruise"``, ``"brake"`` or ``""``.

    ``duration`` is stored exactly as computed, not as a difference of absolute times: a brake
    of 1e-13 s at the end of a 1e6 s move keeps all its digits (``t_end`` is derived).
    """

    kind: str
    t_start: float
    duration: float
    u: float
    r_start: float
    r_end: float
    psi_start: float
    psi_end: float
    role: str = ""

    @property
    def t_end(self) -> float:
        """``t_start + duration`` (s), rounded like any sum of absolute times."""
        return self.t_start + self.duration


class ManoeuvreTrajectory(Protocol):
    """What every result that describes one manoeuvre offers (``docs/api.md``).

    :class:`Trajectory` (closed form), :class:`~tot_closedform.paper.PaperTrajectory`,
    :class:`tot_numeric.MinTimeResult` and the coupled-vehicle optimum implement it;
    :func:`tot_control.simulate` accepts any of them as the reference.
    """

    @property
    def duration(self) -> float:
        """Arrival time (s)."""

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s, from the start) at which the input changes, inside ``(0, duration)``."""

    @property
    def phases(self) -> tuple[Any, ...]:
        """Phases in order, each with ``kind``, ``t_start``, ``duration`` and ``t_end``."""

    def at(self, t: Any) -> Any:
        """State at time(s) ``t`` (s from the start), vectorised; for yaw trajectories a
        :class:`TrajectoryState` (``psi, r, rdot, u``). Outside ``[0, duration)`` the boundary
        state is held (before the start the start state, from ``duration`` on the end state,
        with ``rdot = 0`` and the input that holds that rate); a NaN or infinite time raises
        :class:`~tot_closedform.errors.InvalidParameterError`."""


@dataclass(frozen=True)
class Trajectory:
    """The exact minimum-time heading trajectory returned by :func:`tot_closedform.plan`.

    Attributes
    ----------
    model : YawModel
        The model it was planned for.
    psi0, psi3, r0, r3 : float
        Boundary conditions (rad, rad/s).
    r_max : float or None
        Yaw-rate limit (rad/s) the plan respects (after the recovery when ``|r0| > r_max``),
        ``None`` for none.
    duration : float
        Minimum arrival time ``T*`` (s).
    switch_times : tuple of float
        Times (s, from the start) at which the torque changes, inside ``(0, duration)``: one
        for bang-bang, two for bang-cruise-bang (or a recovery followed by a bang-bang plan),
        none for a single arc; the starts of every phase but the first.
    switch_rate : float
        Yaw rate at the torque switch, or the cruise rate (rad/s, signed).
    phases : tuple of Phase
        The phases of non-zero duration, in order.
    """

    model: YawModel
    psi0: float
    psi3: float
    r0: float
    r3: float
    r_max: float | None
    duration: float
    switch_times: tuple[float, ...]
    switch_rate: float
    phases: tuple[Phase, ...]
    _arcs: tuple = field(repr=False, compare=False)
    """The one-sign constant-torque arcs for :meth:`at`, or ``(builder, args)`` that builds
    them on first use."""

    @classmethod
    def _make(cls, model, psi0, psi3, r0, r3, r_max, duration, switch_times, switch_rate,
              phases, arcs) -> Trajectory:
        """The constructor without the frozen dataclass's per-field ``__setattr__`` (plan()'s
        hot path); the same object."""
        obj = object.__new__(cls)
        d = obj.__dict__
        d["model"] = model
        d["psi0"] = psi0
        d["psi3"] = psi3
        d["r0"] = r0
        d["r3"] = r3
        d["r_max"] = r_max
        d["duration"] = duration
        d["switch_times"] = switch_times
        d["switch_rate"] = switch_rate
        d["phases"] = phases
        d["_arcs"] = arcs
        return obj

    @cached_property
    def _segments(self) -> _batch.Segments:
        m = self.model
        arcs = self._arcs
        if arcs and callable(arcs[0]):
            arcs = arcs[0](*arcs[1])
        ends = ()
        if arcs and self.phases:  # the end of each arc: the next one's start, the plan's end
            ends = tuple((nxt[1], nxt[2]) for nxt in arcs[1:]) + (
                (self.phases[-1].r_end, self.phases[-1].psi_end),)
        return _batch.Segments(arcs=arcs, b=m.b, t_end=self.duration,
                               initial=(self.psi0, self.r0, 0.0, m.holding_torque(self.r0)),
                               final=(self.psi3, self.r3, 0.0, m.holding_torque(self.r3)),
                               ends=ends)

    @property
    def cruises(self) -> bool:
        """True when the plan has a cruise phase at the rate limit."""
        return any(p.role == "cruise" for p in self.phases)

    def at(self, t: float | np.ndarray) -> TrajectoryState:
        """State at time(s) ``t`` (s from the start), vectorised over numpy arrays.

        Outside ``[0, duration)`` the boundary state is held (``docs/api.md``, the same for
        every manoeuvre result): before the start ``(psi0, r0)``, from the end on
        ``(psi3, r3)``, both with ``rdot = 0`` and the holding torque of that rate (a
        reference for a tracking controller, not a trajectory of the vehicle when the boundary
        rate is non-zero).

        Raises
        ------
        InvalidParameterError
            A NaN or infinite time.
        """
        psi, r, rdot, u = self._segments.evaluate(check_times(t))
        return TrajectoryState(psi, r, rdot, u)

    def sample(self, n: int = 200) -> tuple[np.ndarray, TrajectoryState]:
        """``n`` equally spaced times over ``[0, duration]`` and the state at them (``n`` an
        integer in ``[2, POINTS_MAX]``, :data:`tot_closedform.errors.POINTS_MAX`)."""
        n = check_count("n", n, 2, POINTS_MAX)
        t = np.linspace(0.0, self.duration, n)
        return t, self.at(t)
