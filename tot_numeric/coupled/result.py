"""The result of a coupled minimum-time turn: :class:`CoupledTurnResult` and its phases
(:class:`TurnPhase`), built from a refined structure and its re-integration."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.trajectory import TrajectoryState
from tot_vehicle.model import Vehicle, VehicleState
from tot_vehicle.simulate import Simulation

from ..result import ManoeuvreResult
from .request import Request

__all__ = ["CoupledTurnResult", "TurnPhase", "make_result", "phases_of"]


class TurnPhase(NamedTuple):
    """One phase of a coupled minimum-time turn, control fixed (``docs/vehicle.md``).

    ``kind`` (the phase vocabulary of ``docs/api.md``): ``"bang+"``/``"bang-"`` the rudder at
    its upper/lower bound (set at once, or held there behind a rate limit); ``"ramp+"``/
    ``"ramp-"`` the rudder slewing at its rate limit; ``"lag+"``/``"lag-"`` the fin lag
    approaching the upper/lower bound. ``command``: the rudder angle the actuator drives to in
    the phase (rad, the rudder's own sign; the commands themselves, in the actuator's command
    units, are :attr:`CoupledTurnResult.rudder_schedule`); ``delta_start``, ``delta_end``: the
    rudder angle (rad); rates in rad/s, headings in rad, sway in m/s, times in s from the
    start. ``duration`` is stored exactly; ``t_end`` is derived."""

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
        The discovery collocation's ``T`` (s), ``nan`` when it was not run (warm re-solve).
    simulation : Simulation
        The re-integration; :meth:`at` and :meth:`state_at` evaluate it exactly.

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
        """``[(duration, command), ...]`` of the phases: pass it to
        ``vehicle.simulate(schedule, ...)`` to replay the turn."""
        return [(p.duration, p.command) for p in self.phases]


def phases_of(req: Request, structure: tuple[str, ...], durations: np.ndarray,
            sim: Simulation) -> tuple[TurnPhase, ...]:
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    ends = starts + durations
    a = _recorded(sim, starts, right=True)
    b = _recorded(sim, np.minimum(ends, sim.t_end), right=False)
    out = []
    for i, name in enumerate(structure):
        cmd = req.phase_controls(name)[3]
        jump = name.startswith("bang") and req.kind == "none"  # (the rudder is no state)
        d0 = cmd if jump else float(a.delta[i])
        d1 = cmd if jump else float(b.delta[i])
        out.append(TurnPhase(name, float(starts[i]), float(durations[i]), cmd, d0, d1,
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


def make_result(req: Request, structure: tuple[str, ...], durations: np.ndarray, *,
            success: bool, status: str, message: str, iterations: int, build: float,
            solve: float, method: str, defect: float, defect_tol: float, sim: Simulation | None,
            coll_T: float, info: dict[str, Any], duration: float | None = None
            ) -> CoupledTurnResult:
    if sim is None or not len(durations):
        empty = np.zeros(0)
        arrays = dict(t=empty, surge=empty, v=empty, r=empty, psi=empty, x=empty, y=empty,
                      delta=empty)
        if sim is not None:
            arrays = dict(t=sim.t, surge=sim.surge, v=sim.v, r=sim.r, psi=sim.psi, x=sim.x, y=sim.y,
                          delta=sim.delta)
        phases: tuple[TurnPhase, ...] = ()
        if sim is None:  # no trajectory: nothing to describe (the message says what was tried)
            duration, structure = float("nan"), ()
        elif duration is None:
            duration = float(np.sum(durations)) if len(durations) else float("nan")
        sw: tuple[float, ...] = ()
    else:
        arrays = dict(t=sim.t, surge=sim.surge, v=sim.v, r=sim.r, psi=sim.psi, x=sim.x, y=sim.y,
                      delta=sim.delta)
        phases = phases_of(req, structure, durations, sim)
        duration = float(np.sum(durations))
        sw = tuple(p.t_start for p in phases[1:])
    return CoupledTurnResult(
        success=success, status=status, message=message, duration=duration, switch_times=sw,
        phases=phases, iterations=iterations, build_time_s=build, solve_time_s=solve,
        method=method, defect=defect, defect_tol=defect_tol, structure=tuple(structure),
        info=info, vehicle=req.sim_vehicle, psi0=float(req.z0[3]), psi3=req.psi3,
        terminal=req.terminal, collocation_duration=coll_T, simulation=sim, **arrays)

