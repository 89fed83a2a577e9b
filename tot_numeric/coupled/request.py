"""The request of a coupled minimum-time turn: the arguments checked and resolved into one
:class:`Request` (``docs/vehicle.md``, section 6), and the reachability check that runs before
any NLP is built."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.actuator import Actuator
from tot_closedform.errors import InvalidParameterError, check_finite
from tot_vehicle.model import Vehicle
from tot_vehicle.simulate import state_vector

from .dynamics import CACHE, SMOOTH_EPS

__all__ = ["T_DELTA_MIN", "Request", "actuator_kind", "after_dead_time", "reachability",
           "validate"]

T_DELTA_MIN = 1e-3
"""The shortest fin lag (s) :func:`~tot_numeric.solve_min_time_turn` accepts
(``docs/vehicle.md``)."""


class Request(NamedTuple):
    """A checked request (``docs/vehicle.md``, section 6).

    The turn is solved in the rudder's own units: the NLPs see the rudder angle ``delta``
    within ``[lo, hi]`` (``+-delta_max``, or the actuator's command limits mapped through its
    sign), its rate limit ``R`` (rad/s) and lag ``Td`` (s) in the actuator kind (``"none"``,
    ``"rate"``, ``"lag"``, ``"ratelag"``), from ``z0 = (u, v, r, psi0, delta0)``: the state
    when the first command acts, ``delay`` seconds after the start ``x_start`` (the vehicle
    drifts under its held rudder meanwhile: :func:`after_dead_time`). The actuator's sign maps
    a rudder angle to its command (:meth:`command`); ``sim_vehicle`` has the whole actuator
    (the re-integration replays the commands through it), ``core_vehicle`` only the rate
    limit and the lag (the initial guess)."""

    vehicle: Vehicle
    kind: str  # "none", "rate", "lag", "ratelag"
    terminal: str
    z0: np.ndarray  # u, v, r, psi0, delta0 when the first command acts
    psi3: float
    dmax: float
    R: float | None
    Td: float | None
    sim_vehicle: Vehicle  # the whole actuator, with the overrides of R and Td
    hi: float
    lo: float
    sign: int = 1
    delay: float = 0.0
    x_start: np.ndarray | None = None  # the 7-state at t = 0 (u, v, r, psi, x, y, delta)
    core_vehicle: Vehicle | None = None  # the rate limit and the lag only

    def command(self, rudder: float) -> float:
        """The command (command units) whose rudder angle is ``rudder`` (rad)."""
        return float(self.sign * rudder)

    def replay(self, schedule: list[tuple[float, float]], *, vehicle: Vehicle | None = None,
               output_dt: float | None = None) -> Any:
        """``schedule`` (``[(duration, rudder angle)]``, s and rad) given as the actuator's
        commands from ``t = 0`` to ``vehicle`` (default :attr:`sim_vehicle`, the whole
        actuator: sign, command limits, rate limit, lag and dead time), simulated from the
        initial state for the dead time plus the schedule: a
        :class:`~tot_vehicle.simulate.Simulation`."""
        from tot_vehicle.simulate import simulate

        sched = [(float(T), self.command(d)) for T, d in schedule]
        t_end = self.delay + float(sum(T for T, _ in sched))
        x0 = self.x_start
        if x0 is None:
            x0 = np.array([*self.z0[:4], 0.0, 0.0, self.z0[4]])
        return simulate(self.sim_vehicle if vehicle is None else vehicle, sched, t_end, x0=x0,
                        output_dt=output_dt)

    @property
    def psi_start(self) -> float:
        """The heading at ``t = 0`` (rad), before any dead time."""
        return float(self.z0[3] if self.x_start is None else self.x_start[3])

    def params(self, eps: float = SMOOTH_EPS) -> np.ndarray:
        """The NLP parameter vector (:mod:`.dynamics`)."""
        return np.concatenate([self.vehicle.parameter_vector(), self.z0,
                               [self.psi3, self.hi, self.lo, self.R or 1.0, self.Td or 1.0,
                                eps]])

    @property
    def dpsi(self) -> float:
        """The heading change (rad)."""
        return self.psi3 - self.z0[3]

    @property
    def turn_sign(self) -> float:
        """+1 for a turn to positive headings, -1 otherwise."""
        return 1.0 if self.dpsi >= 0.0 else -1.0

    def bound(self, sign: float) -> float:
        """The rudder's bound on the side of ``sign`` (rad): ``hi`` or ``lo``."""
        return self.hi if sign > 0 else self.lo

    def phase_controls(self, name: str) -> tuple[float, float, float, float]:
        """``(w, c, k, rudder)`` of a phase kind (``bang``, ``ramp``, ``lag``): the rudder law
        ``delta' = w + k (c - delta)`` and the rudder angle the phase drives to (rad)."""
        typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
        b = self.bound(s)
        if typ == "bang":  # the rudder at the bound (set, or held there by a rate limit)
            return 0.0, b, 0.0, b
        if typ == "ramp":
            return s * self.R, 0.0, 0.0, b
        return 0.0, b, 1.0 / self.Td, b


def actuator_kind(R: float | None, Td: float | None) -> str:
    """``"none"``, ``"rate"``, ``"lag"`` or ``"ratelag"``."""
    if R is None and Td is None:
        return "none"
    if Td is None:
        return "rate"
    return "lag" if R is None else "ratelag"


def _rate_limit(vehicle: Vehicle, delta_rate_max: Any) -> float | None:
    R = vehicle.delta_rate_max if delta_rate_max is None else delta_rate_max
    if R is None:
        return None
    R = check_finite("delta_rate_max", R)
    if not R > 0.0:
        raise InvalidParameterError("delta_rate_max", R, "None or > 0 rad/s")
    return None if math.isinf(R) else R


def _fin_lag(vehicle: Vehicle, T_delta: Any) -> float | None:
    Td = vehicle.T_delta if T_delta is None else T_delta
    if Td is None:
        return None
    Td = check_finite("T_delta", Td)
    if not Td >= T_DELTA_MIN:
        raise InvalidParameterError(
            "T_delta", Td, f"None or >= {T_DELTA_MIN:g} s",
            "a shorter fin lag is stiffer than the refinement's (Adams) integrators are "
            "efficient at (measured on REMUS 60 deg: 1e-3 s verifies in 2 s, 1e-4 s in 4 s); "
            "the turn without a lag differs from it by about T_delta: solve "
            "vehicle.replace(T_delta=None)")
    return Td


def _rudder_bounds(vehicle: Vehicle) -> tuple[float, float]:
    """The rudder's travel ``(lo, hi)`` (rad): ``+-delta_max``, narrowed by the actuator's
    command limits (mapped through its sign)."""
    dmax = vehicle.delta_max
    act = vehicle.actuator
    ib = None if act is None else act.input_bounds()
    if ib is None:
        return -dmax, dmax
    return max(-dmax, ib[0]), min(dmax, ib[1])


def validate(vehicle: Any, psi3: Any, x0: Any, terminal: Any, delta_rate_max: Any,
             T_delta: Any) -> Request:
    """Check the arguments of :func:`~tot_numeric.solve_min_time_turn` (before any NLP).

    Raises
    ------
    InvalidParameterError
        A bad argument, or a target the vehicle is already at.
    """
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", vehicle, "a tot_vehicle.Vehicle")
    if terminal not in ("straight", "heading"):
        raise InvalidParameterError("terminal", terminal, "'straight' or 'heading'")
    psi3 = check_finite("psi3", psi3)
    R = _rate_limit(vehicle, delta_rate_max)
    Td = _fin_lag(vehicle, T_delta)
    kind = actuator_kind(R, Td)
    simv = vehicle.replace(delta_rate_max=R, T_delta=Td)
    act = simv.actuator or Actuator()
    core = Actuator(rate_limit=R, time_constant=Td or 0.0)
    corev = simv.replace(actuator=None if core == Actuator() else core)
    z = state_vector(simv, x0)
    z0 = np.array([z[0], z[1], z[2], z[3], z[6] if kind != "none" else 0.0])
    dpsi = psi3 - z0[3]
    if abs(dpsi) > 2.0 * math.pi:
        raise InvalidParameterError("psi3", psi3, f"within 2 pi rad of psi0 = {float(z0[3])!r} "
                                    "(at most one full turn)")
    if _at_target(z0, dpsi, terminal, kind):
        raise InvalidParameterError("psi3", psi3, "a target the vehicle is not already at "
                                    f"(psi0 = {float(z0[3])!r}, r0 = {float(z0[2])!r}, "
                                    f"v0 = {float(z0[1])!r})")
    lo, hi = _rudder_bounds(simv)
    return Request(vehicle, kind, terminal, z0, psi3, vehicle.delta_max, R, Td, simv, hi, lo,
                   sign=act.sign, delay=act.delay, x_start=z, core_vehicle=corev)


def after_dead_time(req: Request) -> Request:
    """The request from the state at which the first command acts.

    A command given at ``t`` acts at ``t + delay``: whatever is commanded, the vehicle runs
    the first ``delay`` seconds under the rudder it holds at the start (``x_start``'s rudder;
    with a rudder state it stays there, its target being itself). So the minimum-time turn with
    a dead time is that drift followed by the minimum-time turn without one from where the
    drift ends, and ``T* = delay + T*(drifted state)`` (``docs/vehicle.md``); from straight
    running (which the drift keeps) that is ``delay + T*`` of the same turn without a delay.

    Raises
    ------
    DivergenceError
        The drift could not be integrated (the caller makes a failed result of it).
    """
    if req.delay == 0.0 or req.x_start is None:
        return req
    x = req.x_start
    st = req.core_vehicle.simulate(float(x[6]), req.delay, x0=x).final
    z0 = np.array([st.surge, st.v, st.r, st.psi, st.delta if req.kind != "none" else 0.0])
    return req._replace(z0=z0)


def _at_target(z0: np.ndarray, dpsi: float, terminal: str, kind: str) -> bool:
    if abs(dpsi) > 1e-12 or abs(z0[2]) > 1e-12:
        return False
    if terminal == "heading":
        return True
    return abs(z0[1]) <= 1e-12 and (kind == "none" or abs(z0[4]) <= 1e-12)


def reachability(req: Request) -> dict[str, Any]:
    """Whether ``r = 0`` can be reached at all, decided before any NLP is built.

    A vehicle unstable in straight running settles, rudder at 0, into a turn of its own. If the
    full opposite rudder cannot reverse that turn (a simulation from it stays on the same side),
    the turn is a trap from which ``r = 0`` is unreachable: ``{"trap": True, "message": ...}``.
    The simulations last :func:`tot_vehicle.card.settle_time` (40 of the vehicle's slowest time
    constants, from the eigenvalues of its linearisation); a vehicle whose slowest mode is more
    than :data:`~tot_vehicle.card.SETTLE_SPAN_MAX` times its fastest, or whose simulation
    fails, is not decided here (``"trap": False`` and why in ``"message"``): the NLPs and the
    verification then decide. Cached per vehicle and rudder bounds."""
    v = req.vehicle
    key = ("reachable", v.parameter_vector().tobytes(), req.lo, req.hi)
    verdict = CACHE.get(key)
    if verdict is None:
        verdict = CACHE[key] = _own_turn_verdict(v, req.bound(-math.copysign(1.0, v.N_uud)))
    return verdict


def _own_turn_verdict(vehicle: Vehicle, back: float) -> dict[str, Any]:
    """The own turn of ``vehicle`` (rudder at 0) and its end under the rudder ``back`` (rad),
    the bound that turns it towards ``-r``."""
    from tot_vehicle.card import SETTLE_SPAN_MAX, response_times, settle_time

    plain = vehicle.replace(actuator=None)
    if _stable_straight(plain):
        return {"trap": False, "message": "stable in straight running"}
    taus = response_times(plain)
    if taus[0] > SETTLE_SPAN_MAX * taus[-1]:
        return {"trap": False, "message": f"reachability not decided: time constants from "
                f"{taus[-1]:.3g} s to {taus[0]:.3g} s"}
    t_long = settle_time(plain)
    try:  # rudder at 0 from a small yaw rate: the vehicle's own turn (to +r)
        own = plain.simulate(0.0, t_long, x0=(plain.U0, 0.0, 1e-3, 0.0),
                             output_dt=t_long / 8).final
        if not own.r > 1e-6:
            return {"trap": False, "message": "no turn of its own"}
        f = plain.simulate(back, t_long, x0=(own.surge, own.v, own.r, 0.0),
                           output_dt=t_long / 8).final
    except (ArithmeticError, ValueError) as exc:  # DivergenceError, a refused simulation
        return {"trap": False, "message": f"reachability not decided: {exc}"}
    if not f.r > 0.0:
        return {"trap": False, "message": "the opposite rudder reverses its own turn"}
    return {"trap": True, "own": own.r, "back": f.r, "message":
            f"the rudder cannot reverse the vehicle's own turn: with the rudder at 0 it settles "
            f"into a turn at {math.degrees(own.r):.4g} deg/s, and the full opposite rudder "
            f"cannot stop it (it settles at {math.degrees(f.r):.4g} deg/s on the same side "
            f"within {t_long:.4g} s, 40 of its slowest time constants): r = 0 cannot be "
            "reached from that turn"}


def _stable_straight(vehicle: Vehicle) -> bool:
    A = np.linalg.solve(vehicle.mass_matrix, vehicle.linear_sway_yaw())
    return bool(np.all(np.linalg.eigvals(A).real < 0.0))  # straight running at U0
