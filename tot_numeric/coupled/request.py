"""The request of a coupled minimum-time turn: the arguments checked and resolved into one
:class:`Request` (``docs/vehicle.md``, section 6), and the reachability check that runs before
any NLP is built."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.errors import InvalidParameterError, UnreachableStateError, check_finite
from tot_vehicle.model import Vehicle
from tot_vehicle.simulate import state_vector

from .dynamics import CACHE, SMOOTH_EPS

__all__ = ["T_DELTA_MIN", "Request", "actuator_kind", "validate"]

T_DELTA_MIN = 1e-3
"""The shortest fin lag (s) :func:`~tot_numeric.solve_min_time_turn` accepts
(``docs/vehicle.md``)."""


class Request(NamedTuple):
    """A checked request: the vehicle, the actuator kind (``"none"``, ``"rate"``, ``"lag"``,
    ``"ratelag"``), the terminal condition, the initial state ``z0 = (u, v, r, psi0, delta0)``,
    the target heading and the rudder's bounds ``lo < 0 < hi`` (rad), rate limit ``R`` (rad/s)
    and lag ``Td`` (s)."""

    vehicle: Vehicle
    kind: str  # "none", "rate", "lag", "ratelag"
    terminal: str
    z0: np.ndarray  # u, v, r, psi0, delta0
    psi3: float
    dmax: float
    R: float | None
    Td: float | None
    sim_vehicle: Vehicle  # with the actuator of the problem
    hi: float
    lo: float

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
        """``(w, c, k, rudder)`` of a phase kind: the rudder law ``delta' = w + k (c - delta)``
        and the rudder angle the phase drives to (rad)."""
        typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
        b = self.bound(s)
        if typ == "bang":
            return 0.0, b, 0.0, b
        if typ == "ramp":
            return s * self.R, 0.0, 0.0, b
        if typ == "hold":
            return 0.0, 0.0, 0.0, b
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
            "a shorter fin lag is stiffer than the discovery and the refinement resolve "
            "(measured on REMUS: 0.01 s verifies, 0.003 s does not read, 1e-6 s does not "
            "finish); the turn without a lag differs from it by about T_delta: solve "
            "vehicle.replace(T_delta=None)")
    return Td


def validate(vehicle: Any, psi3: Any, x0: Any, terminal: Any, delta_rate_max: Any,
             T_delta: Any) -> Request:
    """Check the arguments of :func:`~tot_numeric.solve_min_time_turn` (before any NLP).

    Raises
    ------
    InvalidParameterError
        A bad argument, or a target the vehicle is already at.
    UnreachableStateError
        The rudder cannot reverse the vehicle's own turn.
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
    _check_reversible(vehicle)
    dmax = vehicle.delta_max
    return Request(vehicle, kind, terminal, z0, psi3, dmax, R, Td, simv, dmax, -dmax)


def _at_target(z0: np.ndarray, dpsi: float, terminal: str, kind: str) -> bool:
    if abs(dpsi) > 1e-12 or abs(z0[2]) > 1e-12:
        return False
    if terminal == "heading":
        return True
    return abs(z0[1]) <= 1e-12 and (kind == "none" or abs(z0[4]) <= 1e-12)


def _check_reversible(vehicle: Vehicle) -> None:
    """A vehicle unstable in straight running settles, rudder at 0, into a turn of its own. If
    the full opposite rudder cannot reverse that turn (a simulation from it stays on the same
    side), the turn is a trap from which ``r = 0`` is unreachable and the problem is refused
    (UnreachableStateError), before any NLP is built."""
    key = ("reversible", vehicle.parameter_vector().tobytes()
           + np.float64(vehicle.delta_max).tobytes())
    rates = CACHE.get(key)
    if rates is None:
        rates = _own_turn_rates(vehicle)
        CACHE[key] = rates
    if rates[0] > 0.0 and rates[1] > 0.0:
        raise UnreachableStateError(
            "vehicle", vehicle.name or "vehicle", "a rudder that can reverse the vehicle's own "
            "turn", detail=f"with the rudder at 0 it settles into a turn at "
                           f"{math.degrees(rates[0]):.4g} deg/s, and the full opposite rudder "
                           f"cannot stop it (it settles at {math.degrees(rates[1]):.4g} deg/s "
                           "on the same side): r = 0 cannot be reached from that turn")


def _own_turn_rates(vehicle: Vehicle) -> tuple[float, float]:
    from tot_vehicle.card import settle_time

    plain = vehicle.replace(delta_rate_max=None, T_delta=None)
    if _stable_straight(plain):
        return 0.0, 0.0
    t_long = settle_time(plain)
    # rudder at 0 from a small yaw rate: the vehicle's own turn (to +r)
    own = plain.simulate(0.0, t_long, x0=(plain.U0, 0.0, 1e-3, 0.0),
                         output_dt=t_long / 8).final
    if not own.r > 1e-6:
        return 0.0, 0.0
    back = -math.copysign(plain.delta_max, plain.N_uud)  # the rudder towards -r
    f = plain.simulate(back, t_long, x0=(own.surge, own.v, own.r, 0.0),
                       output_dt=t_long / 8).final
    return own.r, f.r


def _stable_straight(vehicle: Vehicle) -> bool:
    A = np.linalg.solve(vehicle.mass_matrix, vehicle.linear_sway_yaw())
    return bool(np.all(np.linalg.eigvals(A).real < 0.0))  # straight running at U0
