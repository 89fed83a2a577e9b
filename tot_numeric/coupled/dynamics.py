"""The coupled model as the turn's NLPs and integrators see it (``docs/vehicle.md``, section 6).

State ``z = (u, v, r, psi, delta)`` (surge, sway, yaw rate, heading, rudder angle); a phase's
rudder law is ``delta' = w + k (c - delta)`` (``w = k = 0``: constant; ``k = 0``: a ramp at
``w``; ``w = 0``, ``k = 1/T_delta``: the fin lag towards ``c``). Every CasADi function is built
once and kept in :data:`CACHE` (with the NLPs of the other stages), keyed by what shapes it.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from tot_vehicle.dynamics import PARAMETER_NAMES, body_accelerations, coefficients_from_vector

__all__ = ["CACHE", "I_DHI", "I_DLO", "I_EPS", "I_PSI3", "I_R", "I_TD", "I_Z0", "NC", "NPAR",
           "SMOOTH_EPS", "Deadline", "clear_coupled_cache", "grid_integrator", "phase_rhs",
           "pmp_functions", "rhs", "shoot_integrator", "variational"]

NC = len(PARAMETER_NAMES)  # 22 coefficients
# NLP parameter vector: coefficients, z0 = (u, v, r, psi0, delta0), psi3, the rudder's upper
# and lower bound, R, T_delta, eps
I_Z0 = NC
I_PSI3 = NC + 5
I_DHI = NC + 6
I_DLO = NC + 7
I_R = NC + 8
I_TD = NC + 9
I_EPS = NC + 10
NPAR = NC + 11

SMOOTH_EPS = 1e-4
"""The collocation's smoothing of ``|.|`` as ``sqrt(z^2 + eps^2)``."""

CACHE: dict[Any, Any] = {}
"""Every built NLP, integrator and CasADi function, and the reachability verdicts."""

_CVODES = {"max_num_steps": 100000, "linear_multistep_method": "adams",
           "disable_internal_warnings": True}


class Deadline(ca.Callback):
    """An Ipopt iteration callback that stops the solve (``User_Requested_Stop``) once
    ``time.perf_counter()`` passes :attr:`deadline` (s; set before each solve): the time
    budget of a solve, for NLPs that are built once and solved many times."""

    def __init__(self, nx: int, ng: int, npar: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.npar = nx, ng, npar
        self.deadline = math.inf
        self.construct("tot_coupled_deadline", {"enable_fd": False})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = ca.nlpsol_out(i)
        sizes = {"x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng,
                 "lam_p": self.npar}
        if n == "f":
            return ca.Sparsity.scalar()
        return ca.Sparsity.dense(sizes[n]) if n in sizes else ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[float]:
        return [1.0 if time.perf_counter() > self.deadline else 0.0]


def clear_coupled_cache() -> None:
    """Forget every built NLP and integrator (the next solve builds them again)."""
    CACHE.clear()


def rhs(z: Any, delta: Any, ddelta: Any, cf: Any, absf: Any) -> Any:
    """``(u', v', r', psi'[, delta'])`` for the NLPs (5 entries when ``ddelta`` is given)."""
    ud, vd, rd = body_accelerations(z[0], z[1], z[2], delta, cf, absf)
    parts = [ud, vd, rd, z[2]]
    if ddelta is not None:
        parts.append(ddelta)
    return ca.vertcat(*parts)


def _phase_ode() -> tuple[Any, Any, Any]:
    """``(z, p, h f(z))`` of a phase in scaled time, ``p = (coefficients, h, w, c, k)``."""
    z = ca.SX.sym("z", 5)
    p = ca.SX.sym("p", NC + 4)
    cf = coefficients_from_vector(p)
    h, w, c, k = p[NC], p[NC + 1], p[NC + 2], p[NC + 3]
    return z, p, h * rhs(z, z[4], w + k * (c - z[4]), cf, ca.fabs)


def shoot_integrator() -> ca.Function:
    """CVODES over a phase in scaled time: ``z = (u, v, r, psi, delta)``, parameters
    ``(coefficients, h, w, c, k)``, ``delta' = w + k (c - delta)``; exact ``|.|``: the
    :func:`grid_integrator` with its one output at the phase's end."""
    return grid_integrator(1)


def variational(n_grid: int, tol: float = 1e-12) -> ca.Function:
    """CVODES of the state and its transition matrix ``Phi`` (``Phi' = A Phi``) on a grid of
    ``n_grid`` points of one phase (scaled time), parameters as :func:`shoot_integrator`."""
    key = ("var", n_grid, tol)
    F = CACHE.get(key)
    if F is None:
        z, p, f = _phase_ode()
        P = ca.SX.sym("Phi", 5, 5)
        A = ca.jacobian(f, z)
        ode = ca.vertcat(f, ca.vec(A @ P))
        opts = {"abstol": tol, "reltol": tol, **_CVODES}
        grid = np.linspace(0.0, 1.0, n_grid + 1)[1:]
        F = ca.integrator("tot_coupled_var", "cvodes",
                          {"x": ca.vertcat(z, ca.vec(P)), "p": p, "ode": ode}, 0.0, grid, opts)
        CACHE[key] = F
    return F


def grid_integrator(n_grid: int) -> ca.Function:
    """CVODES over a phase in scaled time (state and parameters as :func:`shoot_integrator`)
    with ``n_grid`` equally spaced outputs over the phase."""
    key = ("grid", n_grid)
    F = CACHE.get(key)
    if F is None:
        z, p, ode = _phase_ode()
        opts = {"abstol": 1e-12, "reltol": 1e-12, **_CVODES}
        F = ca.integrator(f"tot_coupled_grid{n_grid}", "cvodes",
                          {"x": z, "p": p, "ode": ode}, 0.0,
                          np.linspace(0.0, 1.0, n_grid + 1)[1:], opts)
        CACHE[key] = F
    return F


def phase_rhs() -> ca.Function:
    """The unscaled right-hand side ``f(z, p)`` of a phase (``p`` as :func:`shoot_integrator`
    with ``h`` ignored): ``dz_end/dT = f(z_end)`` for an autonomous phase."""
    F = CACHE.get("phase_rhs")
    if F is None:
        z = ca.SX.sym("z", 5)
        p = ca.SX.sym("p", NC + 4)
        cf = coefficients_from_vector(p)
        w, c, k = p[NC + 1], p[NC + 2], p[NC + 3]
        F = ca.Function("tot_coupled_phase_rhs", [z, p],
                        [rhs(z, z[4], w + k * (c - z[4]), cf, ca.fabs)])
        CACHE["phase_rhs"] = F
    return F


def pmp_functions() -> ca.Function:
    """``(f(z, control), g = df/dcontrol)`` of the 5-state model for the two PMP cases:
    the rudder as the control (no rudder state) and the lag command."""
    F = CACHE.get("pmp")
    if F is None:
        z = ca.SX.sym("z", 5)
        d = ca.SX.sym("d")
        p = ca.SX.sym("p", NC + 1)  # coefficients, 1/T_delta
        cf = coefficients_from_vector(p)
        f_none = rhs(z, d, 0.0 * d, cf, ca.fabs)
        f_lag = rhs(z, z[4], p[NC] * (d - z[4]), cf, ca.fabs)
        F = ca.Function("tot_coupled_pmp", [z, d, p],
                        [f_none, ca.jacobian(f_none, d), f_lag, ca.jacobian(f_lag, d)])
        CACHE["pmp"] = F
    return F
