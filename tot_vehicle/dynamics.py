"""The coupled horizontal-plane (surge-sway-yaw) dynamics, written once for every backend.

SNAME notation, body frame, centre of gravity at ``x_g`` on the longitudinal axis, rudder angle
``delta`` (rad); see ``docs/vehicle.md`` for the derivation and the sign conventions::

    (m - X_udot) u'                         = X_uu u|u| + (m + X_vr) v r + (X_rr + m x_g) r^2
                                              + X_prop
    (m - Y_vdot) v' + (m x_g - Y_rdot) r'   = Y_vv v|v| + Y_rr r|r| + Y_uv u v + (Y_ur - m) u r
                                              + Y_uud u^2 delta
    (m x_g - N_vdot) v' + (Iz - N_rdot) r'  = N_vv v|v| + N_rr r|r| + N_uv u v + (N_ur - m x_g) u r
                                              + N_uud u^2 delta
    psi' = r,   x' = u cos psi - v sin psi,   y' = u sin psi + v cos psi

The 2x2 sway-yaw mass matrix is solved explicitly (Cramer's rule), so the same expression is a
float, a numpy array (broadcast) or a CasADi ``SX``/``MX`` expression, chosen by the arguments:

- ``c`` is any object with the coefficients as attributes (a :class:`~tot_vehicle.Vehicle`, or
  :func:`coefficients_from_vector` of a CasADi symbol vector, so that the numbers are NLP
  parameters);
- ``absf`` is the absolute value (default ``abs``: ``ndarray.__abs__`` for numpy, ``fabs`` for
  CasADi); pass a smoothed one (``lambda z: sqrt(z*z + eps*eps)``) for collocation;
- ``cos``/``sin`` default to numpy's for numbers and arrays and to CasADi's for CasADi types.

Every package uses these functions: the simulator's CVODES right-hand side, the steady-turn
Newton solve, the linearisation, the coupled minimum-time NLPs and their re-integration.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "COEFFICIENT_NAMES",
    "PARAMETER_NAMES",
    "body_accelerations",
    "coefficients_from_vector",
    "derivatives",
    "mass_matrix",
    "rudder_force_moment",
]

#: The hydrodynamic and rigid-body coefficients of the model, in the order of parameter vectors.
COEFFICIENT_NAMES: tuple[str, ...] = (
    "m", "Iz", "x_g",
    "X_udot", "X_uu", "X_vr", "X_rr",
    "Y_vdot", "Y_rdot", "Y_vv", "Y_rr", "Y_uv", "Y_ur", "Y_uud",
    "N_vdot", "N_rdot", "N_vv", "N_rr", "N_uv", "N_ur", "N_uud",
)
#: :data:`COEFFICIENT_NAMES` plus the trim thrust ``X_prop``: what the dynamics read.
PARAMETER_NAMES: tuple[str, ...] = COEFFICIENT_NAMES + ("X_prop",)

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def coefficients_from_vector(p: Any) -> SimpleNamespace:
    """An attribute view of a parameter vector ordered as :data:`PARAMETER_NAMES` (a CasADi
    symbol vector of length 22, or any indexable), for :func:`derivatives`."""
    return SimpleNamespace(**{name: p[i] for i, name in enumerate(PARAMETER_NAMES)})


def mass_matrix(c: Any) -> tuple[Any, Any, Any, Any]:
    """Entries ``(m11, m12, m21, m22)`` of the sway-yaw mass matrix
    ``[[m - Y_vdot, m x_g - Y_rdot], [m x_g - N_vdot, Iz - N_rdot]]`` (kg, kg m, kg m, kg m^2)."""
    return (c.m - c.Y_vdot, c.m * c.x_g - c.Y_rdot, c.m * c.x_g - c.N_vdot, c.Iz - c.N_rdot)


def rudder_force_moment(u: Any, delta: Any, c: Any) -> tuple[Any, Any]:
    """Rudder side force ``Y_uud u^2 delta`` (N) and yaw moment ``N_uud u^2 delta`` (N m)."""
    return c.Y_uud * u * u * delta, c.N_uud * u * u * delta


def body_accelerations(u: Any, v: Any, r: Any, delta: Any, c: Any,
                       absf: Callable[[Any], Any] = abs) -> tuple[Any, Any, Any]:
    """Surge, sway and yaw accelerations ``(u', v', r')`` (m/s^2, m/s^2, rad/s^2).

    Parameters
    ----------
    u, v : float, ndarray or CasADi expression
        Surge and sway velocity (m/s).
    r : like ``u``
        Yaw rate (rad/s).
    delta : like ``u``
        Rudder angle (rad).
    c : object
        The coefficients as attributes (:data:`PARAMETER_NAMES`).
    absf : callable, optional
        The absolute value used in ``u|u|``, ``v|v|``, ``r|r|``.
    """
    X = c.X_uu * u * absf(u) + (c.m + c.X_vr) * v * r + (c.X_rr + c.m * c.x_g) * r * r + c.X_prop
    Yr, Nr = rudder_force_moment(u, delta, c)
    Y = (c.Y_vv * v * absf(v) + c.Y_rr * r * absf(r) + c.Y_uv * u * v + (c.Y_ur - c.m) * u * r
         + Yr)
    N = (c.N_vv * v * absf(v) + c.N_rr * r * absf(r) + c.N_uv * u * v
         + (c.N_ur - c.m * c.x_g) * u * r + Nr)
    m11, m12, m21, m22 = mass_matrix(c)
    det = m11 * m22 - m12 * m21
    vdot = (m22 * Y - m12 * N) / det
    rdot = (m11 * N - m21 * Y) / det
    udot = X / (c.m - c.X_udot)
    return udot, vdot, rdot


def derivatives(u: Any, v: Any, r: Any, psi: Any, delta: Any, c: Any,
                absf: Callable[[Any], Any] = abs, cos: Callable[[Any], Any] | None = None,
                sin: Callable[[Any], Any] | None = None) -> tuple[Any, Any, Any, Any, Any, Any]:
    """Time derivatives ``(u', v', r', psi', x', y')`` of the state ``(u, v, r, psi, x, y)``.

    ``x, y`` (m) are the position in the earth frame (``x`` along ``psi = 0``); they do not
    enter the dynamics. See :func:`body_accelerations` for the arguments; ``cos``/``sin``
    default to CasADi's for CasADi arguments and numpy's otherwise.
    """
    if cos is None or sin is None:
        symbolic = isinstance(psi, _CASADI_TYPES) or isinstance(u, _CASADI_TYPES)
        cos = cos or (ca.cos if symbolic else np.cos)
        sin = sin or (ca.sin if symbolic else np.sin)
    udot, vdot, rdot = body_accelerations(u, v, r, delta, c, absf)
    cp, sp = cos(psi), sin(psi)
    return udot, vdot, rdot, r, u * cp - v * sp, u * sp + v * cp
