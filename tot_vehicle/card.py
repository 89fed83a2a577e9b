"""The manoeuvring card: straight-line stability and the steady turn at each rudder angle.

- Straight-line stability (``docs/vehicle.md``, "Stability"): the sway-yaw equations linearised
  about straight running at ``U0`` are ``M [v', r']^T = D [v, r]^T`` with
  ``D = [[Y_v, Y_r - m U0], [N_v, N_r - m x_g U0]]`` (``Y_v = Y_uv U0``, ...). Since
  ``det M > 0``, both eigenvalues of ``M^-1 D`` have negative real parts iff
  ``C = det D > 0`` and ``trace(M^-1 D) < 0``.
- Steady turn at rudder ``delta``: ``u' = v' = r' = 0``, solved for ``(u, v, r)`` by Newton's
  method (CasADi ``rootfinder``) on the exact equations of :mod:`tot_vehicle.dynamics`, from a
  long simulation's end state or by continuation along the rudder angles; each is checked by a
  long simulation from straight running (the miss is recorded; an unstable steady turn is not
  reached by it, and says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import ConvergenceError, InvalidParameterError, check_finite

from .dynamics import PARAMETER_NAMES, body_accelerations, coefficients_from_vector
from .model import Vehicle

__all__ = ["SETTLE_FACTOR", "SETTLE_SPAN_MAX", "ManoeuvringCard", "SteadyTurn", "manoeuvring_card",
           "response_times", "settle_time", "steady_turn"]

_NP = len(PARAMETER_NAMES)


@dataclass(frozen=True)
class SteadyTurn:
    """A steady turn of the coupled model at a constant rudder angle.

    Attributes
    ----------
    delta : float
        Rudder angle (rad).
    surge, v, r : float
        Surge (m/s), sway (m/s) and yaw rate (rad/s) of the turn.
    speed : float
        ``sqrt(surge^2 + v^2)`` (m/s).
    radius : float
        Turning radius ``speed / |r|`` (m); ``inf`` for straight running.
    sideslip : float
        Sideslip angle ``atan2(v, u)`` (rad): the angle of the velocity to the body axis,
        positive when the velocity points to starboard of the bow.
    eigenvalues : ndarray
        Eigenvalues of the Jacobian of ``(u', v', r')`` at the turn (1/s).
    stable : bool
        All eigenvalues have negative real parts.
    residual : float
        ``max |(u', v', r')|`` at the solution (m/s^2, rad/s^2).
    simulation_miss : float or None
        ``max(|u - u_sim|, |v - v_sim|, |r - r_sim|)`` after a long simulation from straight
        running at ``U0`` (``None`` when not checked).
    simulation_time : float or None
        Length of that simulation (s).
    """

    delta: float
    surge: float
    v: float
    r: float
    speed: float
    radius: float
    sideslip: float
    eigenvalues: np.ndarray = field(repr=False)
    stable: bool = True
    residual: float = 0.0
    simulation_miss: float | None = None
    simulation_time: float | None = None


@dataclass(frozen=True)
class ManoeuvringCard:
    """Stability and steady turns of one vehicle (:func:`manoeuvring_card`).

    Attributes
    ----------
    vehicle : Vehicle
    stability_index : float
        ``C = det D`` (kg^2 m^2/s^2).
    straight_line_stable : bool
        Both eigenvalues of the linearised sway-yaw system have negative real parts.
    eigenvalues : ndarray
        Eigenvalues of ``M^-1 D`` (1/s), sorted by real part.
    linear_derivatives : dict
        ``Y_v, Y_r, N_v, N_r`` at ``U0``.
    turns : tuple of SteadyTurn
        Steady turns at the card's rudder angles (the branch reached from straight running).
    zero_rudder_turn : SteadyTurn or None
        For a vehicle unstable in straight running: the turn it settles into with the rudder
        at 0 (continued from the smallest rudder angle); ``None`` for a stable one.
    """

    vehicle: Vehicle
    stability_index: float
    straight_line_stable: bool
    eigenvalues: np.ndarray
    linear_derivatives: dict[str, float]
    turns: tuple[SteadyTurn, ...]
    zero_rudder_turn: SteadyTurn | None

    def rows(self) -> list[dict[str, Any]]:
        """The turns as plain dicts in display units (deg, deg/s, m/s, m)."""
        out = []
        for s in self.turns + ((self.zero_rudder_turn,) if self.zero_rudder_turn else ()):
            out.append({"delta_deg": math.degrees(s.delta), "r_deg_s": math.degrees(s.r),
                        "v_m_s": s.v, "u_m_s": s.surge, "speed_m_s": s.speed,
                        "radius_m": s.radius, "sideslip_deg": math.degrees(s.sideslip),
                        "stable": s.stable, "simulation_miss": s.simulation_miss})
        return out


@lru_cache(maxsize=4)
def _newton() -> tuple[ca.Function, ca.Function]:
    y = ca.SX.sym("y", 3)
    p = ca.SX.sym("p", _NP + 1)
    c = coefficients_from_vector(p)
    acc = ca.vertcat(*body_accelerations(y[0], y[1], y[2], p[_NP], c))
    rf = ca.rootfinder("tot_vehicle_steady", "newton", {"x": y, "p": p, "g": acc},
                       {"abstol": 1e-13, "max_iter": 60, "error_on_fail": False})
    jac = ca.Function("tot_vehicle_steady_jac", [y, p], [acc, ca.jacobian(acc, y)])
    return rf, jac


SETTLE_FACTOR = 40.0
"""A response has settled after this many of its slowest time constants."""
SETTLE_SPAN_MAX = 1e3
"""The slowest time constant :func:`settle_time` waits for, in units of the fastest."""


def response_times(vehicle: Vehicle) -> tuple[float, ...]:
    """The time constants (s) of straight running at ``U0``, slowest first: ``1/|Re lambda|``
    of the eigenvalues of the linearised sway-yaw matrix ``M^-1 D`` and the surge's
    ``(m - X_udot) / (2 |X_uu| U0)`` (``inf`` for a marginal eigenvalue)."""
    A = np.linalg.solve(vehicle.mass_matrix, vehicle.linear_sway_yaw())
    rates = np.abs(np.linalg.eigvals(A).real)
    taus = [(vehicle.m - vehicle.X_udot) / (2.0 * abs(vehicle.X_uu) * vehicle.U0)]
    taus += [1.0 / q if q > 0.0 else math.inf for q in rates.tolist()]
    return tuple(sorted(taus, reverse=True))


def settle_time(vehicle: Vehicle) -> float:
    """A time (s) after which a constant-rudder response has settled: :data:`SETTLE_FACTOR`
    times the slowest of :func:`response_times`, capped at :data:`SETTLE_SPAN_MAX` times the
    fastest (a vehicle with a nearly marginal mode would otherwise ask for an unbounded
    simulation; the eigenvalues, not the diagonal damping terms: with a sway damping near 0
    those would give millions of seconds for a vehicle whose modes take a few)."""
    taus = response_times(vehicle)
    return SETTLE_FACTOR * min(taus[0], SETTLE_SPAN_MAX * taus[-1])


def _solve(vehicle: Vehicle, delta: float, guess: np.ndarray) -> SteadyTurn:
    rf, jac = _newton()
    p = np.append(vehicle.parameter_vector(), delta)
    sol = np.asarray(rf(guess, p)).ravel()
    acc, J = jac(sol, p)
    res = float(np.max(np.abs(np.asarray(acc))))
    scale = max(1e-10, 1e-9 * vehicle.U0)
    if not np.all(np.isfinite(sol)) or not res < scale or not sol[0] > 0.0:
        raise ConvergenceError(f"steady turn at delta = {delta!r} rad: Newton did not converge "
                               f"from {guess.tolist()} (residual {res:.3g})")
    ev = np.linalg.eigvals(np.asarray(J))
    ev = ev[np.argsort(ev.real)]
    u, v, r = (float(q) for q in sol)
    speed = math.hypot(u, v)
    return SteadyTurn(delta=float(delta), surge=u, v=v, r=r, speed=speed,
                      radius=math.inf if r == 0.0 else speed / abs(r),
                      sideslip=math.atan2(v, u), eigenvalues=ev,
                      stable=bool(np.all(ev.real < 0.0)), residual=res)


def _simulated(vehicle: Vehicle, delta: float, t_long: float) -> np.ndarray:
    from .simulate import simulate

    plain = vehicle.replace(delta_rate_max=None, T_delta=None)
    f = simulate(plain, delta, t_long, output_dt=t_long / 16.0).final
    return np.array([f.surge, f.v, f.r])


def steady_turn(vehicle: Vehicle, delta: float, guess: Any = None, check: bool = True,
                t_long: float | None = None) -> SteadyTurn:
    """The steady turn at rudder angle ``delta`` (rad), by Newton's method.

    Parameters
    ----------
    vehicle : Vehicle
    delta : float
        Rudder angle (rad), ``|delta| <= delta_max``.
    guess : (u, v, r), optional
        Starting point; default the end of a long simulation from straight running (which is
        also the check).
    check : bool
        Record the miss of a long simulation from straight running (``t_long``, default
        :func:`settle_time`).

    Raises
    ------
    InvalidParameterError
        ``delta`` not finite or beyond ``delta_max``.
    ConvergenceError
        Newton's method did not converge.
    """
    delta = check_finite("delta", delta)
    if abs(delta) > vehicle.delta_max * (1.0 + 1e-12):
        raise InvalidParameterError("delta", delta, f"|delta| <= delta_max = "
                                    f"{vehicle.delta_max!r} rad")
    t_long = settle_time(vehicle) if t_long is None else check_finite("t_long", t_long)
    sim = _simulated(vehicle, delta, t_long) if check else None
    if guess is not None:
        turn = _solve(vehicle, delta, np.asarray(guess, dtype=float).ravel())
    else:
        try:  # a crude start, independent of the simulation that checks the result
            turn = _solve(vehicle, delta, _crude_guess(vehicle, delta))
        except ConvergenceError:
            turn = _solve(vehicle, delta, _simulated(vehicle, delta, 0.25 * t_long))
    if sim is not None:
        miss = float(np.max(np.abs(sim - [turn.surge, turn.v, turn.r])))
        turn = _with_check(turn, miss, t_long)
    return turn


def _crude_guess(vehicle: Vehicle, delta: float) -> np.ndarray:
    """(U0, 0, r) with ``r`` the frozen-sway terminal rate at ``delta``."""
    alpha = vehicle.Iz - vehicle.N_rdot
    a = vehicle.N_rr / alpha
    b = vehicle.N_ur * vehicle.U0 / alpha
    c = vehicle.N_uud * vehicle.U0 ** 2 * delta / alpha
    from tot_closedform.model import terminal_rate

    r = math.copysign(terminal_rate(a, b, abs(c)), c) if c != 0.0 else 0.0
    return np.array([vehicle.U0, 0.0, r])


def _with_check(turn: SteadyTurn, miss: float, t_long: float) -> SteadyTurn:
    from dataclasses import replace

    return replace(turn, simulation_miss=miss, simulation_time=t_long)


def manoeuvring_card(vehicle: Vehicle, deltas: Any = None, check: bool = True) -> ManoeuvringCard:
    """Straight-line stability and the steady turns of ``vehicle``.

    Parameters
    ----------
    vehicle : Vehicle
    deltas : sequence of float, optional
        Rudder angles (rad) of the turns; default 12 angles from ``delta_max / 12`` to
        ``delta_max``, of the sign that turns the vehicle to positive ``r``
        (``sign(N_uud)``: negative for a stern rudder).
    check : bool
        Check every turn by a long simulation from straight running (:func:`steady_turn`).
    """
    sgn = math.copysign(1.0, vehicle.N_uud)
    if deltas is None:
        deltas = sgn * vehicle.delta_max * np.arange(1, 13) / 12.0
    ds = [check_finite("deltas", d) for d in np.atleast_1d(np.asarray(deltas, dtype=float))]
    D = vehicle.linear_sway_yaw()
    A = np.linalg.solve(vehicle.mass_matrix, D)
    ev = np.linalg.eigvals(A)
    ev = ev[np.argsort(ev.real)]
    C = vehicle.stability_index
    stable = bool(np.all(ev.real < 0.0))
    t_long = settle_time(vehicle)
    # continuation from the largest |delta| of each sign down to the smallest
    order = sorted(range(len(ds)), key=lambda i: -abs(ds[i]))
    found: dict[int, SteadyTurn] = {}
    prev: dict[float, np.ndarray] = {}
    for i in order:
        d = ds[i]
        s = math.copysign(1.0, d)
        g = prev.get(s)
        if g is None:
            found[i] = steady_turn(vehicle, d, check=check, t_long=t_long)
        else:
            turn = _solve(vehicle, d, g)
            if check:
                sim = _simulated(vehicle, d, t_long)
                turn = _with_check(turn, float(np.max(np.abs(sim - [turn.surge, turn.v, turn.r]))),
                                   t_long)
            found[i] = turn
        prev[s] = np.array([found[i].surge, found[i].v, found[i].r])
    zero = None
    if not stable and prev:
        smallest = min(found.values(), key=lambda t: abs(t.delta))
        try:
            zero = _solve(vehicle, 0.0, np.array([smallest.surge, smallest.v, smallest.r]))
        except ConvergenceError:
            zero = None
        if zero is not None and abs(zero.r) < 1e-9:
            zero = None  # continuation fell back to straight running
    return ManoeuvringCard(vehicle=vehicle, stability_index=C, straight_line_stable=stable,
                           eigenvalues=ev, linear_derivatives=vehicle.linear_derivatives(),
                           turns=tuple(found[i] for i in range(len(ds))),
                           zero_rudder_turn=zero)
