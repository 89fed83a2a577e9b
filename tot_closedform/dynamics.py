"""The decoupled yaw dynamics, written once for every backend (paper eq. 5-7).

``psi' = r``,  ``r' = a r|r| + b r + (u + d)/alpha``  (see ``docs/model.md``).

Every package of the suite evaluates the model through :func:`yaw_acceleration`: the closed
form's reference integration, the CasADi NLPs (collocation with a smoothed ``|r|``, multiphase
arcs on which the sign of ``r`` is fixed), the CVODES re-simulation, the closed-loop plants and
the controllers' model inversion. The backend is chosen by the arguments, never by this module:

- python floats and numpy arrays: the default ``absf=abs`` (``abs`` dispatches to
  ``ndarray.__abs__``);
- CasADi ``SX``/``MX``: the default ``abs`` is ``fabs`` there too;
- a smoothed kink for collocation: ``absf=lambda r: ca.sqrt(r * r + eps * eps)``;
- a sign-split arc (``r`` of one sign ``s`` on the arc): ``absf=lambda r: s * r``, which makes
  the right-hand side the smooth quadratic ``s a r^2 + b r + c`` of ``docs/arcs.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["clip", "damping", "holding_torque", "rk4", "rk4t", "yaw_acceleration"]


def damping(r: Any, a: Any, b: Any, absf: Callable[[Any], Any] = abs) -> Any:
    """Hydrodynamic yaw damping per unit inertia ``a r|r| + b r`` (rad/s^2), eq. 5.

    Parameters
    ----------
    r : float, ndarray or CasADi expression
        Yaw rate (rad/s).
    a : float or the same kind as ``r``
        Quadratic coefficient ``N_|r|r / alpha`` (1/rad), ``<= 0``.
    b : float or the same kind as ``r``
        Linear coefficient ``N_r / alpha`` (1/s), ``<= 0``.
    absf : callable, optional
        The absolute value to use for ``|r|`` (see the module docstring).
    """
    return a * r * absf(r) + b * r


def yaw_acceleration(r: Any, u: Any, a: Any, b: Any, alpha: Any, d: Any = 0.0,
                     absf: Callable[[Any], Any] = abs) -> Any:
    """Yaw acceleration ``r' = a r|r| + b r + (u + d)/alpha`` (rad/s^2), paper eq. 5.

    Parameters
    ----------
    r : float, ndarray or CasADi expression
        Yaw rate (rad/s).
    u : like ``r``
        Control torque (N m), or the model's input in its own units: for a model whose input
        is the rudder angle (rad), ``alpha`` is in s^2 and ``u/alpha`` still in rad/s^2.
    a, b : like ``r``
        Quadratic (1/rad) and linear (1/s) damping coefficients, eq. 6 (corrected).
    alpha : like ``r``
        Total yaw inertia ``Iz - N_rdot`` (kg m^2), ``> 0``.
    d : like ``r``, optional
        External disturbance torque (N m), eq. 5; 0 in the planning model (eq. 7).
    absf : callable, optional
        The absolute value to use for ``|r|``.
    """
    return damping(r, a, b, absf) + (u + d) / alpha


def holding_torque(r: Any, a: Any, b: Any, alpha: Any, absf: Callable[[Any], Any] = abs) -> Any:
    """Torque that holds the yaw rate ``r`` constant: ``-alpha (a r|r| + b r)`` (N m).

    The torque of the cruise of a rate-limited time-optimal trajectory (``docs/structure.md``),
    neither a torque bound nor 0."""
    return -alpha * damping(r, a, b, absf)


def clip(x: Any, lo: Any, hi: Any) -> Any:
    """``x`` clipped to ``[lo, hi]`` for every backend: CasADi expressions (``fmin``/``fmax``,
    chosen by the argument's type, so that this module does not import CasADi), numpy arrays
    and floats (``numpy.clip``; a float stays a float)."""
    if type(x).__module__.split(".")[0] == "casadi":
        import casadi as ca

        return ca.fmin(ca.fmax(x, lo), hi)
    if isinstance(x, float | int):
        return min(max(x, lo), hi)
    import numpy as np

    return np.clip(x, lo, hi)


# ------------------------------------------------- fixed-step RK4, for every backend
def rk4(f: Callable[[Any], Any], x: Any, h: Any, nsub: int) -> Any:
    """``nsub`` equal steps of the classical Runge-Kutta method for ``x' = f(x)`` over ``h``
    (any backend: floats, numpy, CasADi; symbolic, it is the body of one interval's step
    function: the fits' steps, ``docs/identification.md`` section 2, and the MPC's stages,
    ``docs/mpc.md``)."""
    step = h / nsub
    z = x
    for _ in range(nsub):
        k1 = f(z)
        k2 = f(z + 0.5 * step * k1)
        k3 = f(z + 0.5 * step * k2)
        k4 = f(z + step * k3)
        z = z + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return z


def rk4t(f: Callable[[Any, Any], Any], x: Any, h: Any, nsub: int) -> Any:
    """Classical RK4 with ``nsub`` equal steps for the non-autonomous ``x' = f(tau, x)`` on
    ``[0, h]`` (any backend; symbolic: an interval's step whose input varies along it)."""
    step = h / nsub
    z = x
    for i in range(nsub):
        t0 = i * step
        k1 = f(t0, z)
        k2 = f(t0 + 0.5 * step, z + 0.5 * step * k1)
        k3 = f(t0 + 0.5 * step, z + 0.5 * step * k2)
        k4 = f(t0 + step, z + step * k3)
        z = z + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return z
