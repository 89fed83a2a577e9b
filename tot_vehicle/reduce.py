"""Reductions of the coupled vehicle to the paper's yaw model ``r' = a r|r| + b r + u/alpha``.

Each reduction returns a :class:`ReducedYawModel`: a :class:`tot_closedform.YawModel` (so
:func:`tot_closedform.plan` and every other tool accept it) that also records which input it
has (``docs/vehicle.md``, "Reductions"):

- ``input="moment"``: ``u`` is the rudder's yaw moment ``N_uud U0^2 delta`` (N m), bounds
  ``+-|N_uud| U0^2 delta_max``; the rudder angle is ``delta = u / (N_uud U0^2)``. With
  ``N_uud < 0`` a positive moment is a negative rudder angle.
- ``input="rudder"``: ``u`` is the rudder angle in the turning sense, ``u = sign(N_uud) delta``
  (rad; ``u = -delta`` for a stern rudder), bounds ``+-delta_max``, and ``alpha`` (s^2) is
  ``1/k`` with ``k`` the yaw acceleration per radian. ``plan()`` then gives rudder angles
  directly, up to that sign: ``delta = sign(N_uud) u``.

In both cases :attr:`ReducedYawModel.rudder_per_input` is the factor with
``delta = rudder_per_input * u`` (:meth:`ReducedYawModel.rudder`).

Methods:

``"frozen-sway"``
    ``v = 0``, ``u = U0`` in the yaw equation: ``alpha = Iz - N_rdot``, ``a = N_rr/alpha``,
    ``b = N_ur U0/alpha``, moment bound ``|N_uud| U0^2 delta_max``.
``"steady-turn"``
    Matches the coupled vehicle's own response: the input gain ``k`` (rad/s^2 per rad) is the
    exact initial yaw acceleration of a rudder step from straight running at ``U0``
    (``[M^-1 (Y_uud, N_uud)]_r U0^2``, sway coupling included); ``a`` and ``b`` fit the coupled
    steady turns over rudder angles (least squares in rudder angle of
    ``k delta = -(a r|r| + b r)``, with ``a, b <= 0``), constrained to give the coupled
    full-rudder steady rate exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel

from .model import Vehicle

__all__ = ["METHODS", "ReducedYawModel", "reduce"]

METHODS = ("frozen-sway", "steady-turn")
INPUTS = ("moment", "rudder")


@dataclass(frozen=True)
class ReducedYawModel(YawModel):
    """A :class:`~tot_closedform.YawModel` reduced from a coupled :class:`~tot_vehicle.Vehicle`.

    The fields of ``YawModel`` (its ``name`` states the method and the input), plus:

    Attributes
    ----------
    input : {"moment", "rudder"}
        What the model's input ``u`` is: the yaw moment (N m) or the rudder angle in the
        turning sense (rad).
    rudder_per_input : float
        ``delta = rudder_per_input * u`` (rad per N m, or +-1).
    method : str
        The reduction (``"frozen-sway"``, ``"steady-turn"``).
    vehicle_name : str
        The coupled vehicle's name.
    U0 : float
        The cruise speed it was reduced at (m/s).
    fit : dict
        Details of the fit (``"steady-turn"``): rudder angles and rates used, RMS residual.
    """

    input: str = "moment"
    rudder_per_input: float = 1.0
    method: str = ""
    vehicle_name: str = ""
    U0: float = 0.0
    fit: Any = field(default=None, compare=False, repr=False)

    def rudder(self, u: Any) -> Any:
        """The rudder angle(s) (rad) of model input(s) ``u``: ``rudder_per_input * u``."""
        return self.rudder_per_input * np.asarray(u, dtype=float)


def _initial_gain(vehicle: Vehicle) -> float:
    """Yaw acceleration per radian of rudder at the instant of a step from straight running at
    ``U0`` (rad/s^2 per rad), sway coupling included."""
    m11, m12, m21, m22 = vehicle.mass_matrix.ravel()
    det = m11 * m22 - m12 * m21
    return (m11 * vehicle.N_uud - m21 * vehicle.Y_uud) / det * vehicle.U0 ** 2


def _steady_fit(vehicle: Vehicle, k: float, n: int) -> tuple[float, float, dict[str, Any]]:
    """``(a, b)`` of the steady-turn fit, and its details (rates in rad/s)."""
    from .card import manoeuvring_card

    sgn = math.copysign(1.0, vehicle.N_uud)
    thetas = vehicle.delta_max * np.arange(1, n + 1) / n  # rudder magnitudes (turning sense)
    card = manoeuvring_card(vehicle, sgn * thetas, check=False)
    r = np.array([t.r for t in card.turns])
    if not np.all(r > 0.0):
        raise InvalidParameterError(
            "vehicle", vehicle.name, "a vehicle whose rudder turns it the way N_uud says",
            detail=f"steady rates {np.degrees(r).round(3).tolist()} deg/s at rudder "
                   f"{np.degrees(sgn * thetas).round(3).tolist()} deg are not all positive")
    kk = abs(k)
    R = r[-1]  # full-rudder steady rate, matched exactly: a R^2 + b R + kk delta_max = 0
    g = r - r * r / R
    h = kk * (thetas - vehicle.delta_max * r * r / (R * R))
    den = float(g @ g)
    b = -float(g @ h) / den if den > 0.0 else 0.0
    b = min(0.0, max(b, -kk * vehicle.delta_max / R))  # b <= 0 and a <= 0
    a = -(kk * vehicle.delta_max + b * R) / (R * R)
    resid = (a * r * r + b * r) / kk + thetas  # rudder-angle misfit (rad)
    info = {"rudder_rad": (sgn * thetas).tolist(), "rate_rad_s": r.tolist(),
            "rms_rudder_misfit_rad": float(np.sqrt(np.mean(resid ** 2))),
            "max_rudder_misfit_rad": float(np.max(np.abs(resid))),
            "full_rudder_rate_rad_s": float(R), "initial_gain_rad_s2": float(k)}
    return a, b, info


def reduce(vehicle: Vehicle, method: str = "frozen-sway", input: str = "moment",
           points: int = 12) -> ReducedYawModel:
    """The paper's yaw model for ``vehicle`` (see the module docstring for the methods).

    Parameters
    ----------
    vehicle : Vehicle
    method : {"frozen-sway", "steady-turn"}
    input : {"moment", "rudder"}
        The model's input: the yaw moment (N m) or the rudder angle (rad, turning sense).
    points : int
        Number of rudder angles of the steady-turn fit.

    Returns
    -------
    ReducedYawModel
        Named ``"<vehicle> <method> (input: moment N m)"`` or ``"... (input: rudder rad)"``.
    """
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", vehicle, "a tot_vehicle.Vehicle")
    if method not in METHODS:
        raise InvalidParameterError("method", method, f"one of {list(METHODS)}")
    if input not in INPUTS:
        raise InvalidParameterError("input", input, f"one of {list(INPUTS)}")
    U0 = vehicle.U0
    sgn = math.copysign(1.0, vehicle.N_uud)
    moment_per_rad = abs(vehicle.N_uud) * U0 * U0  # N m per rad (turning sense)
    fit = None
    if method == "frozen-sway":
        alpha = vehicle.Iz - vehicle.N_rdot
        a = vehicle.N_rr / alpha
        b = vehicle.N_ur * U0 / alpha
        k = moment_per_rad / alpha  # rad/s^2 per rad
    else:
        if int(points) != points or points < 3:
            raise InvalidParameterError("points", points, "an integer >= 3")
        k = abs(_initial_gain(vehicle))
        a, b, fit = _steady_fit(vehicle, _initial_gain(vehicle), int(points))
    if input == "moment":
        alpha_in = moment_per_rad / k
        bound = moment_per_rad * vehicle.delta_max
        per = 1.0 / (vehicle.N_uud * U0 * U0)
        label = "moment N m"
    else:
        alpha_in = 1.0 / k
        bound = vehicle.delta_max
        per = sgn
        label = "rudder rad, u = -delta" if sgn < 0 else "rudder rad, u = delta"
    name = f"{vehicle.name or 'vehicle'} {method} (input: {label})"
    extra = {"input": input, "rudder_per_input": per, "method": method,
             "vehicle_name": vehicle.name, "U0": U0, "fit": fit}
    if method == "frozen-sway" and input == "moment":  # the coefficients exactly as printed
        return ReducedYawModel(Iz=vehicle.Iz, N_rdot=vehicle.N_rdot, N_r=vehicle.N_ur * U0,
                               N_rr=vehicle.N_rr, u_max=bound, u_min=-bound, name=name, **extra)
    return ReducedYawModel(Iz=alpha_in, N_rdot=0.0, N_r=b * alpha_in, N_rr=a * alpha_in,
                           u_max=bound, u_min=-bound, name=name, **extra)
