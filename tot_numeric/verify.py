"""Independent re-simulation of a numeric torque history (DESIGN.md section 5: collocation
constraints hold only at the nodes, so every result is re-integrated and its defect reported).

The integrator is CasADi's CVODES (Adams method, restarted at every torque discontinuity,
relative and absolute tolerance 1e-12) on the *exact* model ``r' = a r|r| + b r + u/alpha``
(with ``|r|``, not the smoothed or sign-split forms the NLPs use).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from tot_closedform.model import YawModel

__all__ = ["resimulate", "final_defect"]

_RTOL = 1e-12
_ATOL = 1e-12


@lru_cache(maxsize=64)
def _integrator(n_segments: int, slew: bool) -> ca.Function:
    """CVODES over ``n_segments`` unit segments of scaled time; per segment the controls are
    ``(h, c)`` (duration in s, torque/alpha in rad/s^2, piecewise constant) or, with ``slew``,
    ``(h, w)`` with ``c`` a state and ``dc/dt = w``."""
    psi = ca.SX.sym("psi")
    r = ca.SX.sym("r")
    a = ca.SX.sym("a")
    b = ca.SX.sym("b")
    h = ca.SX.sym("h")
    if slew:
        c = ca.SX.sym("c")
        w = ca.SX.sym("w")
        x = ca.vertcat(psi, r, c)
        ode = h * ca.vertcat(r, a * r * ca.fabs(r) + b * r + c, w)
        u = ca.vertcat(h, w)
    else:
        c = ca.SX.sym("c")
        x = ca.vertcat(psi, r)
        ode = h * ca.vertcat(r, a * r * ca.fabs(r) + b * r + c)
        u = ca.vertcat(h, c)
    dae = {"x": x, "u": u, "p": ca.vertcat(a, b), "ode": ode}
    # Adams (the problem is not stiff): 2.5x cheaper than BDF here, and as accurate
    opts = {"abstol": _ATOL, "reltol": _RTOL, "max_num_steps": 100000,
            "linear_multistep_method": "adams"}
    step = ca.integrator("resim_step", "cvodes", dae, 0.0, 1.0, opts)
    # one CVODES run per segment (restarted at each torque discontinuity), chained in C++
    x0 = ca.MX.sym("x0", x.size1())
    us = ca.MX.sym("u", 2, n_segments)
    ps = ca.MX.sym("p", 2)
    xs = []
    xk = x0
    for k in range(n_segments):
        xk = step(x0=xk, u=us[:, k], p=ps)["xf"]
        xs.append(xk)
    return ca.Function("resim", [x0, us, ps], [ca.horzcat(*xs)], ["x0", "u", "p"], ["xf"])


def resimulate(model: YawModel, psi0: float, r0: float, durations: np.ndarray,
               torques: np.ndarray, *, slew_rates: np.ndarray | None = None) -> np.ndarray:
    """Integrate the exact model under a piecewise torque history.

    Parameters
    ----------
    model : YawModel
        The vehicle.
    psi0, r0 : float
        Initial heading (rad) and yaw rate (rad/s).
    durations : (M,) array
        Segment durations (s), ``>= 0``.
    torques : (M,) array
        Piecewise-constant torque (N m) on each segment; with ``slew_rates``, only
        ``torques[0]`` is used, as the initial torque of a continuous, piecewise-linear torque.
    slew_rates : (M,) array, optional
        Torque rate ``du/dt`` (N m/s) on each segment.

    Returns
    -------
    (M, 2) or (M, 3) array
        State ``(psi, r[, u])`` at the end of each segment.
    """
    h = np.asarray(durations, dtype=float).ravel()
    m = h.size
    alpha = model.alpha
    if slew_rates is None:
        c = np.asarray(torques, dtype=float).ravel() / alpha
        F = _integrator(m, False)
        out = F(x0=[psi0, r0], u=np.vstack([h, c]), p=[model.a, model.b])
        return np.asarray(out["xf"]).T
    w = np.asarray(slew_rates, dtype=float).ravel() / alpha
    c0 = float(np.asarray(torques, dtype=float).ravel()[0]) / alpha
    F = _integrator(m, True)
    out = F(x0=[psi0, r0, c0], u=np.vstack([h, w]), p=[model.a, model.b])
    xf = np.asarray(out["xf"]).T
    xf[:, 2] *= alpha
    return xf


def final_defect(final_state: np.ndarray, psi3: float, r3: float) -> float:
    """``max(|psi - psi3|, |r - r3|)`` of a re-integrated final state (rad, rad/s)."""
    return float(max(abs(final_state[0] - psi3), abs(final_state[1] - r3)))
