"""Single-phase direct collocation with free final time (``docs/numeric.md``, "Collocation").

Scaled time ``tau = t / T`` on ``[0, 1]``, ``N`` uniform intervals, Radau IIA or Gauss-Legendre
collocation of degree ``d`` for the state ``(psi, r)``; the torque is piecewise constant per
interval, bounded by ``[u_min, u_max]``. Optional: ``|r| <= r_max`` at every node, and a torque
slew limit ``|du/dt| <= u_rate_max``, for which the torque becomes a state
(``du/dt = w`` piecewise constant per interval, ``|w| <= u_rate_max``) that starts and ends at
the holding torque of ``r0`` and ``r3`` (the vehicle is in equilibrium before and after the
manoeuvre). No closed form exists with a slew limit: this is the case where the numeric solver
is the only answer.

The quadratic damping ``r|r|`` is not twice differentiable at ``r = 0``; the model
(:func:`tot_closedform.dynamics.yaw_acceleration`) is evaluated with ``absf(r) =
sqrt(r^2 + eps^2)``, i.e. ``r|r|`` becomes ``r sqrt(r^2 + eps^2)`` (``eps`` = ``smooth_eps``,
default ``1e-4`` rad/s), which is smooth, odd, and differs from ``r|r|`` by less than
``eps^2 / 2`` everywhere (5e-9 rad^2/s^2 by default, far below the discretisation error), so
Ipopt converges on overshoot and reversal manoeuvres where ``r`` crosses zero. The
re-integration that verifies the result uses the exact ``|r|``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import holding_torque, yaw_acceleration
from tot_closedform.model import YawModel

from ._common import BoundaryConditions, collocation_coefficients
from .ipopt import ipopt_converged, scaled_dual_infeasibility
from .result import ControlHistory

__all__ = ["CollocationNLP"]

_N_PARAMS = 8  # a, b, alpha, psi0, psi3, r0, r3, eps


class CollocationNLP:
    """The single-phase NLP, built once; :meth:`solve` re-solves for any model, boundary
    conditions and limits (model numbers and boundary conditions are NLP parameters; torque
    bounds, ``r_max`` and ``u_rate_max`` are variable bounds given at solve time).

    Parameters
    ----------
    intervals : int
        Number ``N`` of collocation intervals.
    degree : int
        Collocation degree ``d``.
    scheme : {"radau", "legendre"}
        Collocation points.
    slew : bool
        Build the slew-limited variant (torque as a state).
    ipopt_options : dict
        Complete Ipopt options.
    smooth_eps : float
        ``eps`` of the smoothed ``r|r|`` (rad/s).
    """

    def __init__(self, intervals: int, degree: int, scheme: str, slew: bool,
                 ipopt_options: dict[str, Any], smooth_eps: float = 1e-4) -> None:
        t_start = time.perf_counter()
        self.intervals = N = int(intervals)
        self.degree = d = int(degree)
        self.scheme = scheme
        self.slew = bool(slew)
        self.smooth_eps = float(smooth_eps)
        tau, C, D, _ = collocation_coefficients(d, scheme)
        self.tau = tau
        p = ca.SX.sym("p", _N_PARAMS)
        a, b, alpha, psi0, psi3, r0, r3, eps = (p[i] for i in range(_N_PARAMS))
        nx = 3 if slew else 2
        T = ca.SX.sym("T")
        X = ca.SX.sym("X", nx, N * (d + 1))  # column k*(d+1)+m: interval k, point m
        XN = ca.SX.sym("XN", nx)
        U = ca.SX.sym("U", N)  # c_k = u_k/alpha (no slew) or w_k = (du/dt)_k/alpha (slew)
        h = 1.0 / N

        def smooth_abs(r: ca.SX) -> ca.SX:
            return ca.sqrt(r * r + eps * eps)

        def rdot(r: ca.SX, c: ca.SX) -> ca.SX:  # c = u/alpha, the NLP's torque variable
            return yaw_acceleration(r, alpha * c, a, b, alpha, absf=smooth_abs)

        g = []
        g.append(X[0, 0] - psi0)
        g.append(X[1, 0] - r0)
        if slew:  # the torque starts and ends at the holding torque (exact |r|: parameters)
            g.append(X[2, 0] - holding_torque(r0, a, b, alpha) / alpha)
        for k in range(N):
            cols = [X[:, k * (d + 1) + m] for m in range(d + 1)]
            for m in range(1, d + 1):
                xp = sum(C[j, m] * cols[j] for j in range(d + 1))
                xm = cols[m]
                if slew:
                    f = ca.vertcat(xm[1], rdot(xm[1], xm[2]), U[k])
                else:
                    f = ca.vertcat(xm[1], rdot(xm[1], U[k]))
                g.append(xp - h * T * f)
            nxt = X[:, (k + 1) * (d + 1)] if k + 1 < N else XN
            g.append(nxt - sum(D[j] * cols[j] for j in range(d + 1)))
        g.append(XN[0] - psi3)
        g.append(XN[1] - r3)
        if slew:
            g.append(XN[2] - holding_torque(r3, a, b, alpha) / alpha)
        x = ca.vertcat(T, ca.vec(X), XN, U)
        gg = ca.vertcat(*g)
        self.n_x = x.size1()
        self._nx = nx
        self._iX = 1
        self._iXN = 1 + nx * N * (d + 1)
        self._iU = self._iXN + nx
        self.solver = ca.nlpsol("collocation", "ipopt", {"x": x, "p": p, "f": T, "g": gg},
                                {"expand": True, "print_time": False,
                                 "ipopt": {k: v for k, v in ipopt_options.items()
                                           if not k.startswith("_")},
                                 "error_on_fail": False})
        self.build_time_s = time.perf_counter() - t_start

    # ------------------------------------------------------------------ helpers
    def node_times(self, T: float) -> np.ndarray:
        """Scaled times of all state points, shape ``(N, d+1)``, times ``T`` (s)."""
        N = self.intervals
        return (np.arange(N)[:, None] + self.tau[None, :]) / N * T

    def bounds(self, model: YawModel, bc: BoundaryConditions) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds for a model and request."""
        N, d, nx = self.intervals, self.degree, self._nx
        lbx = np.full(self.n_x, -math.inf)
        ubx = np.full(self.n_x, math.inf)
        lbx[0] = 0.0
        rm = bc.r_max_value
        states_lb = np.full((nx, N * (d + 1) + 1), -math.inf)
        states_ub = np.full((nx, N * (d + 1) + 1), math.inf)
        states_lb[1] = -rm
        states_ub[1] = rm
        if self.slew:
            states_lb[2] = model.c_min
            states_ub[2] = model.c_max
            wmax = (math.inf if bc.u_rate_max is None else bc.u_rate_max) / model.alpha
            lbx[self._iU:] = -wmax
            ubx[self._iU:] = wmax
        else:
            lbx[self._iU:] = model.c_min
            ubx[self._iU:] = model.c_max
        lbx[self._iX:self._iU] = np.concatenate([states_lb[:, :-1].T.ravel(), states_lb[:, -1]])
        ubx[self._iX:self._iU] = np.concatenate([states_ub[:, :-1].T.ravel(), states_ub[:, -1]])
        return lbx, ubx

    def initial_vector(self, model: YawModel, bc: BoundaryConditions, T: float,
                       state: Any) -> np.ndarray:
        """Variable vector from a guess: duration ``T`` and ``state(t) -> (psi, r, u)``."""
        N, d, nx = self.intervals, self.degree, self._nx
        tt = self.node_times(T)
        psi, r, u = state(np.append(tt.ravel(), T))
        psi, r, u = (np.asarray(v, dtype=float) for v in (psi, r, u))
        X = np.vstack([psi, r] + ([u / model.alpha] if self.slew else []))
        x0 = np.zeros(self.n_x)
        x0[0] = T
        x0[self._iX:self._iXN] = X[:, :-1].T.ravel()
        x0[self._iXN:self._iU] = X[:, -1]
        if self.slew:
            c_nodes = np.append(X[2, :-1].reshape(N, d + 1)[:, 0], X[2, -1])
            x0[self._iU:] = np.diff(c_nodes) / max(T / N, 1e-300)
        else:
            mids = (np.arange(N) + 0.5) / N * T
            x0[self._iU:] = np.asarray(state(mids)[2], dtype=float) / model.alpha
        del nx
        return x0

    # ------------------------------------------------------------------ solving
    def solve(self, model: YawModel, bc: BoundaryConditions, T_guess: float,
              state: Any) -> dict[str, Any]:
        """Solve for one model and request from a guess; returns a dict of raw results."""
        t0 = time.perf_counter()
        lbx, ubx = self.bounds(model, bc)
        x0 = np.clip(self.initial_vector(model, bc, T_guess, state), lbx, ubx)
        p = [model.a, model.b, model.alpha, bc.psi0, bc.psi3, bc.r0, bc.r3, self.smooth_eps]
        t_ip = time.perf_counter()
        sol = self.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        t_ip = time.perf_counter() - t_ip
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        out = self._extract(model, bc, x)
        out.update(status=status, converged=ipopt_converged(status) and bool(stats["success"]),
                   iterations=int(stats.get("iter_count", 0)),
                   inf_du=scaled_dual_infeasibility(stats, sol),
                   solve_time_s=time.perf_counter() - t0, ipopt_time_s=t_ip,
                   structure=("collocation",), x=x)
        return out

    def _extract(self, model: YawModel, bc: BoundaryConditions, x: np.ndarray
                 ) -> dict[str, Any]:
        N, d, nx = self.intervals, self.degree, self._nx
        T = float(x[0])
        X = x[self._iX:self._iXN].reshape(N * (d + 1), nx).T
        XN = x[self._iXN:self._iU]
        U = x[self._iU:]
        keep = self.tau < 1.0
        tt = self.node_times(T)[:, keep].ravel()
        Xk = X.reshape(nx, N, d + 1)[:, :, keep].reshape(nx, -1)
        t = np.append(tt, T)
        psi = np.append(Xk[0], XN[0])
        r = np.append(Xk[1], XN[1])
        h = np.full(N, T / N)
        if self.slew:
            u = np.append(Xk[2], XN[2]) * model.alpha
            c_nodes = np.append(X.reshape(nx, N, d + 1)[2, :, 0], XN[2])
            u_nodes = np.clip(c_nodes * model.alpha, model.u_min, model.u_max)
            u_iv = 0.5 * (u_nodes[:-1] + u_nodes[1:])  # interval mean torque
            control = ControlHistory(durations=h, u=u_nodes[:-1],
                                     du_dt=np.diff(u_nodes) / max(T / N, 1e-300))
        else:
            u_iv = np.clip(U * model.alpha, model.u_min, model.u_max)
            u = np.append(np.repeat(u_iv, int(keep.sum())), u_iv[-1])
            control = ControlHistory(durations=h, u=u_iv)
        u_range = model.u_max - model.u_min
        if self.slew:
            switches = estimate_ramp_switch_times(u_nodes, T / N, bc.u_rate_max or math.inf,
                                                  u_range)
        else:
            switches = estimate_switch_times(u_iv, T / N, u_range)
        return {
            "duration": T,
            "switch_times": switches,
            "t": t,
            "psi": psi,
            "r": r,
            "u": u,
            "interval_torque": u_iv,
            "control": control,
        }


def estimate_switch_times(u: np.ndarray, h: float, u_range: float, jump: float = 0.05
                          ) -> tuple[float, ...]:
    """Torque-change times (s) of a piecewise-constant torque ``u`` (N m per interval) on a
    uniform mesh of step ``h`` (s).

    Boundaries where the torque jumps by more than ``jump * u_range`` are grouped into runs;
    each run between plateau levels ``u_before`` and ``u_after`` gives one switch time, placed
    so that a single step at it has the same torque integral as the run's intermediate values
    (:func:`_area_equivalent`). These are estimates (``docs/numeric.md``): within about 0.06
    ``h`` of the exact switch, measured on bang-bang manoeuvres."""
    big = np.flatnonzero(np.abs(np.diff(u)) > jump * u_range)  # jump between k and k+1
    out = []
    for first, last in _runs(big):  # plateau intervals first and last + 1 around the run
        out.append(_area_equivalent(u, h, first + 1, last, u[first], u[last + 1]))
    return tuple(out)


def estimate_ramp_switch_times(u_nodes: np.ndarray, h: float, rate_max: float,
                               u_range: float, jump: float = 0.05) -> tuple[float, ...]:
    """Switch times (s) of a continuous, piecewise-linear torque (slew limit): node values
    ``u_nodes`` (N m, ``N + 1``) on a uniform mesh of step ``h`` (s).

    A *ramp* is a run of intervals on which the torque changes (at more than half the slew
    limit ``rate_max``, N m/s, or by more than ``jump * u_range`` in one interval), split where
    the torque turns (its rate changes sign: a ramp up to ``u_max`` and straight back down has
    no plateau between). Each ramp between two levels gives one switch at its area-equivalent
    step; the first ramp from the initial holding torque at ``t = 0`` and the last one to the
    final holding torque at ``t = T`` are not switches. In the limit of a fast slew this is the
    switch of the bang-bang optimum."""
    du = np.diff(u_nodes)
    changing = (np.abs(du) > 0.5 * rate_max * h) | (np.abs(du) > jump * u_range)
    n = du.size
    u_iv = 0.5 * (u_nodes[:-1] + u_nodes[1:])
    out = []
    for first, last in _runs(np.flatnonzero(changing)):
        # split the run where the torque turns
        cuts = [k + 1 for k in range(first, last) if du[k] * du[k + 1] < 0.0]
        bounds = [first, *cuts, last + 1]
        for p, q in zip(bounds[:-1], bounds[1:], strict=True):  # ramp intervals p .. q-1
            if p == 0 or q == n:
                continue  # from the initial or to the final holding torque
            out.append(_area_equivalent(u_iv, h, p, q - 1, u_nodes[p], u_nodes[q]))
    return tuple(out)


def _area_equivalent(u: np.ndarray, h: float, i: int, j: int, ub: float, ua: float) -> float:
    """Switch time (s) from level ``ub`` to ``ua`` through the intervals ``i .. j`` (torques
    ``u``, step ``h``): the step that has the same torque integral, ``i h`` plus the
    intervals' fractions of the way still at ``ub``."""
    t_sw = i * h
    if ub != ua:
        for k in range(i, j + 1):
            t_sw += h * float(np.clip((u[k] - ua) / (ub - ua), 0.0, 1.0))
    return t_sw


def _runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """Runs of consecutive integers in the sorted ``idx``: ``[(first, last), ...]``."""
    out: list[tuple[int, int]] = []
    i = 0
    while i < idx.size:
        j = i
        while j + 1 < idx.size and idx[j + 1] == idx[j] + 1:
            j += 1
        out.append((int(idx[i]), int(idx[j])))
        i = j + 1
    return out
