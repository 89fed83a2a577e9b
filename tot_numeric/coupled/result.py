"""The result of a coupled minimum-time turn: :class:`CoupledTurnResult` and its phases
(:class:`TurnPhase`), built from a refined structure and its re-integration."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.trajectory import TrajectoryState
from tot_vehicle.model import Vehicle, VehicleState
from tot_vehicle.simulate import Simulation

from ..result import ManoeuvreResult
from .request import Request

__all__ = ["CoupledTurnResult", "Run", "TurnPhase", "make_result", "phases_of", "pieces"]


class TurnPhase(NamedTuple):
    """One phase of a coupled minimum-time turn, control fixed (``docs/vehicle.md``).

    ``kind`` (the phase vocabulary of ``docs/api.md``): ``"bang+"``/``"bang-"`` the rudder at
    its upper/lower bound (set at once, or held there behind a rate limit); ``"ramp+"``/
    ``"ramp-"`` the rudder slewing at its rate limit; ``"lag+"``/``"lag-"`` the fin lag
    approaching the upper/lower bound; ``"hold"`` the rudder held inside its bounds (the drift
    during a dead time; a sampled command between the bounds).

    ``command``: the rudder angle the actuator drives to in the phase (rad, the rudder's own
    sign; the commands themselves, in the actuator's command units, are
    :attr:`CoupledTurnResult.rudder_schedule`); ``delta_start``, ``delta_end``: the rudder
    angle (rad); rates in rad/s, headings in rad, sway in m/s, times in s from the start.
    ``duration`` is stored exactly; ``t_end`` is derived."""

    kind: str
    t_start: float
    duration: float
    command: float
    delta_start: float
    delta_end: float
    r_start: float
    r_end: float
    psi_start: float
    psi_end: float
    v_start: float
    v_end: float

    @property
    def t_end(self) -> float:
        """``t_start + duration`` (s)."""
        return self.t_start + self.duration


@dataclass(frozen=True, eq=False, kw_only=True)
class CoupledTurnResult(ManoeuvreResult):
    """A minimum-time turn of the coupled vehicle (:func:`solve_min_time_turn`).

    The fields of :class:`~tot_numeric.ManoeuvreResult` (``phases`` are :class:`TurnPhase`,
    ``structure == tuple(p.kind for p in phases)``), plus:

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle, with the actuator used.
    psi0, psi3 : float
        Start and target heading (rad).
    terminal : {"straight", "heading"}
    t, surge, v, r, psi, x, y, delta : ndarray
        The independent re-integration of the returned rudder schedule on its recording grid
        (s, m/s, m/s, rad/s, rad, m, m, rad).
    collocation_duration : float
        The discovery collocation's ``T`` (s), ``nan`` when it was not run (warm re-solve);
        without the dead time.
    simulation : Simulation
        The re-integration; :meth:`at` and :meth:`state_at` evaluate it exactly.
    dead_time : float
        The actuator's delay (s): the first phase is then the drift under the rudder held
        at the start (``"hold"``, or a ``"bang"`` at a bound), and ``duration`` is the delay
        plus the turn.

    Notes
    -----
    A yaw reference (``docs/api.md``): :meth:`at` gives ``TrajectoryState(psi, r, rdot, u)``
    with ``u`` the rudder angle applied (rad), so ``tot_control.simulate`` takes the result as
    its reference; :meth:`state_at` gives the full :class:`~tot_vehicle.VehicleState`.
    """

    vehicle: Vehicle
    psi0: float
    psi3: float
    terminal: str
    t: np.ndarray
    surge: np.ndarray
    v: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    x: np.ndarray
    y: np.ndarray
    delta: np.ndarray
    collocation_duration: float = float("nan")
    simulation: Simulation | None = field(default=None, repr=False)
    dead_time: float = 0.0

    def _query(self, t: Any) -> tuple[np.ndarray, Simulation]:
        tt = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(tt)):
            raise InvalidParameterError("t", t, "finite times (s)")
        if self.simulation is None:
            raise InvalidParameterError("result", self.status, "a result with a trajectory",
                                        f"this one has none: {self.message[:300]}")
        return tt, self.simulation

    def state_at(self, t: Any) -> VehicleState:
        """The vehicle's state at time(s) ``t`` (s from the start), vectorised and exact
        (CVODES re-integration of the rudder schedule). Outside ``[0, duration]`` the boundary
        state is held (``docs/api.md``): the initial state before 0, the final one after.

        Raises
        ------
        InvalidParameterError
            ``t`` is not finite, or the result has no trajectory (its message says why).
        """
        tt, sim = self._query(t)
        return sim.at(np.clip(tt, 0.0, sim.t_end))

    def at(self, t: Any) -> TrajectoryState:
        """The yaw reference at time(s) ``t`` (s from the start), vectorised: heading (rad),
        yaw rate (rad/s), yaw acceleration (rad/s^2) and the rudder angle applied (rad),
        shaped like ``t``.

        Inside ``[0, duration]`` the exact re-integration (:meth:`state_at`; ``rdot`` from the
        coupled equations at that state). Outside it the boundary state is held with
        ``rdot = 0`` (``docs/api.md``): before 0 the initial heading and rate with the rudder
        of the initial state; after ``duration`` the final heading and rate with the rudder
        that holds them: 0 ending straight (straight running is an equilibrium), and ending on
        the heading the rudder at ``duration`` (no rudder holds ``r = 0`` while the vehicle
        still sways).

        Raises
        ------
        InvalidParameterError
            ``t`` is not finite, or the result has no trajectory (its message says why).
        """
        tt, sim = self._query(t)
        flat = tt.ravel()
        st = sim.at(np.clip(flat, 0.0, sim.t_end))
        u = np.array(st.delta, dtype=float)
        rdot = np.asarray(self.vehicle.derivatives(st, u)[2], dtype=float)
        before, after = flat < 0.0, flat > sim.t_end
        u[before] = sim.delta[0]
        u[after] = 0.0 if self.terminal == "straight" else sim.delta[-1]
        rdot = np.where(before | after, 0.0, rdot)
        shape = tt.shape
        return TrajectoryState(np.asarray(st.psi, dtype=float).reshape(shape),
                               np.asarray(st.r, dtype=float).reshape(shape),
                               rdot.reshape(shape), u.reshape(shape))

    @property
    def rudder_schedule(self) -> list[tuple[float, float]]:
        """``[(duration, command), ...]``: the commands of the turn (s, the actuator's command
        units: ``sign`` x the rudder angle each phase drives to), given from ``t = 0``. Pass it
        to ``vehicle.simulate(schedule, duration, x0)`` to replay the turn; with a dead time
        the commands act ``dead_time`` seconds later, and the first phase (the rudder held
        during the dead time) is no command of its own."""
        sign = self.vehicle.rudder_sign
        turn = self.phases[1:] if self.dead_time > 0.0 else self.phases
        return [(p.duration, sign * p.command) for p in turn]


def _drift_kind(req: Request, rudder: float) -> str:
    """The kind of the phase in which the rudder is held during the dead time."""
    if rudder >= req.hi:
        return "bang+"
    return "bang-" if rudder <= req.lo else "hold"


def pieces(req: Request, structure: tuple[str, ...], durations: np.ndarray,
           rudders: np.ndarray | None = None) -> list[tuple[str, float, float]]:
    """``(kind, duration, rudder)`` of every phase of the turn from ``t = 0``: the drift during
    the dead time (if any), then the turn's phases with the rudder angle each drives to (rad;
    ``rudders``, or from the phase kinds)."""
    out: list[tuple[str, float, float]] = []
    if req.delay > 0.0 and req.x_start is not None:
        held = float(req.x_start[6])
        out.append((_drift_kind(req, held), req.delay, held))
    if rudders is None:
        rudders = np.array([req.phase_controls(n)[3] for n in structure])
    out.extend((n, float(T), float(d)) for n, T, d in zip(structure, durations, rudders,
                                                         strict=True))
    return out


def phases_of(req: Request, parts: list[tuple[str, float, float]], sim: Simulation
              ) -> tuple[TurnPhase, ...]:
    """The phases of ``parts`` (:func:`pieces`) with the states of the re-integration at
    their ends."""
    durations = np.array([T for _, T, _ in parts])
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    ends = starts + durations
    a = _recorded(sim, starts, right=True)
    b = _recorded(sim, np.minimum(ends, sim.t_end), right=False)
    out = []
    for i, (name, T, cmd) in enumerate(parts):
        jump = req.kind == "none"  # the rudder is no state: it is the command
        d0 = cmd if jump else float(a.delta[i])
        d1 = cmd if jump else float(b.delta[i])
        out.append(TurnPhase(name, float(starts[i]), float(T), cmd, d0, d1,
                             float(a.r[i]), float(b.r[i]), float(a.psi[i]), float(b.psi[i]),
                             float(a.v[i]), float(b.v[i])))
    return tuple(out)


def _recorded(sim: Simulation, times: np.ndarray, right: bool) -> VehicleState:
    """The state at phase boundaries: the simulation records every command change (both
    sides of a rudder jump), so the recorded point is exact; :meth:`Simulation.at` otherwise."""
    idx = []
    for t in times:
        k = int(np.searchsorted(sim.t, t, side="right" if right else "left"))
        k = k - 1 if right else k
        k = min(max(k, 0), sim.t.size - 1)
        if abs(sim.t[k] - t) > 1e-12 * max(1.0, sim.t_end):
            return sim.at(times)
        idx.append(k)
    ii = np.array(idx)
    return VehicleState(sim.surge[ii], sim.v[ii], sim.r[ii], sim.psi[ii], sim.x[ii], sim.y[ii],
                        sim.delta[ii])


def _arrays(sim: Simulation | None) -> dict[str, np.ndarray]:
    if sim is None:
        empty = np.zeros(0)
        return dict(t=empty, surge=empty, v=empty, r=empty, psi=empty, x=empty, y=empty,
                    delta=empty)
    return dict(t=sim.t, surge=sim.surge, v=sim.v, r=sim.r, psi=sim.psi, x=sim.x, y=sim.y,
                delta=sim.delta)


def make_result(req: Request, structure: tuple[str, ...], durations: np.ndarray, *,
                success: bool, status: str, message: str, iterations: int, build: float,
                solve: float, method: str, defect: float, defect_tol: float,
                sim: Simulation | None, coll_T: float, info: dict[str, Any],
                duration: float | None = None, rudders: np.ndarray | None = None
                ) -> CoupledTurnResult:
    """The result of a turn (``structure``, ``durations``: the turn after any dead time;
    ``sim``: its re-integration from ``t = 0``). Without a trajectory or a structure, no phases:
    the duration is ``nan`` without ``sim``, else ``duration`` (a collocation's own ``T``)."""
    phases: tuple[TurnPhase, ...] = ()
    sw: tuple[float, ...] = ()
    if sim is None:  # no trajectory: nothing to describe (the message says what was tried)
        duration, structure = float("nan"), ()
    elif not len(durations):
        duration = (req.delay + duration) if duration is not None else float("nan")
    else:
        phases = phases_of(req, pieces(req, structure, durations, rudders), sim)
        duration = req.delay + float(np.sum(durations))
        sw = tuple(p.t_start for p in phases[1:])
        structure = tuple(p.kind for p in phases)
    return CoupledTurnResult(
        success=success, status=status, message=message, duration=duration, switch_times=sw,
        phases=phases, iterations=iterations, build_time_s=build, solve_time_s=solve,
        method=method, defect=defect, defect_tol=defect_tol, structure=tuple(structure),
        info=info, vehicle=req.sim_vehicle, psi0=req.psi_start, psi3=req.psi3,
        terminal=req.terminal, collocation_duration=coll_T, simulation=sim,
        dead_time=req.delay, **_arrays(sim))


@dataclass
class Run:
    """The bookkeeping of one call of :func:`~tot_numeric.solve_min_time_turn`: the start
    time, the ``info`` mapping of the result (its ``"timings"``), the time spent building NLPs
    and the solver iterations so far, the defect tolerance and Ipopt options asked for,
    whether this is a warm re-solve (Newton only), and the time budget (s)."""

    t_start: float
    info: dict[str, Any]
    defect_tol: float | None = None
    user: tuple[tuple[str, Any], ...] = ()
    build: float = 0.0
    iterations: int = 0
    warm: bool = False
    max_wall_time: float = math.inf

    @property
    def deadline(self) -> float:
        """When the time budget runs out (``time.perf_counter()`` s)."""
        return self.t_start + self.max_wall_time

    def out_of_time(self) -> bool:
        """True once the time budget has run out."""
        return time.perf_counter() > self.deadline

    def add_time(self, key: str, seconds: float) -> None:
        """Add ``seconds`` to ``info["timings"][key]``."""
        timings = self.info["timings"]
        timings[key] = timings.get(key, 0.0) + seconds

    def result(self, req: Request, structure: tuple[str, ...], durations: np.ndarray,
               **kw: Any) -> CoupledTurnResult:
        """:func:`make_result` with this run's iterations, build and solve times and info."""
        return make_result(req, structure, durations, iterations=self.iterations,
                           build=self.build,
                           solve=time.perf_counter() - self.t_start - self.build,
                           info=self.info, **kw)

    def failure(self, req: Request, status: str, message: str, *, method: str = "coupled",
                coll_T: float = math.nan, structure: tuple[str, ...] = ()
                ) -> CoupledTurnResult:
        """A result with no trajectory: ``success=False``, the status and the reason."""
        return self.result(req, structure, np.zeros(0), success=False, status=status,
                           message=message, method=method, defect=math.nan, defect_tol=0.0,
                           sim=None, coll_T=coll_T)
