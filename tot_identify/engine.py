"""The output-error engine every fit of :mod:`tot_identify` runs on (``docs/identification.md``,
section 2).

A model to fit is described by an :class:`OutputErrorModel`: its states, the measured outputs
(each a state), its parameters (start, scale, bounds), the per-interval step (one CasADi
``Function`` ``x_next = F(x, u, h, theta)`` for a held input: RK4 sub-steps, or a closed form),
where its right-hand side has kinks, and an independent re-simulation (CVODES) of the fitted
model. :func:`fit` does the rest, the same for every model:

- **multiple shooting**: a node per sample of every log, the defects ``F(x_k) - x_{k+1}`` as
  equality constraints, built with ``F.map`` over all intervals (intervals with a kink get
  :data:`KINK` x more sub-steps), never a symbolic chain;
- the weighted least-squares objective of the outputs (weights: inverse noise variances,
  estimated from the data, re-estimated once from the residuals: the maximum-likelihood
  weights for white noise), scaled by its expected value at the optimum, with the constant
  Gauss-Newton Hessian of the objective;
- Ipopt, stopped by the call's time budget (``max_wall_time`` bounds the whole call: every
  stage checks the deadline, and Ipopt gets what is left);
- verification of the NLP's trajectory by the model's own re-simulation (the discretisation
  error relative to its target, 5 % of the rms residuals floored at ``accuracy`` times the
  signal), with sub-step refinement when it fails;
- a stalled Ipopt (its step below the rounding of the variables on a nearly noise-free log)
  polished by Gauss-Newton steps and accepted only when the Gauss-Newton step there is
  negligible against the standard errors;
- standard errors from the Gauss-Newton Jacobian of single shooting with the NLP's step
  (sensitivities propagated interval by interval from one mapped Jacobian evaluation), each
  output group's variance from its own residuals (:func:`covariance_of_groups`).

What the estimate means for the model (which bound may bind, which relative errors matter, the
fitted model itself) is the front end's: :func:`tot_identify.fit_yaw_model` and
:func:`tot_identify.fit_vehicle` are thin layers over this engine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import DivergenceError, InvalidParameterError, check_finite
from tot_numeric.ipopt import ipopt_converged

from .description import (
    CvodesChain,
    LogData,
    OutputErrorModel,
    Parameter,
    covariance_of_groups,
    ipopt_settings,
    noise_level,
    rk4,
    rk4t,
    run_ipopt,
    serial_meat,
)

__all__ = ["KINK", "Budget", "CvodesChain", "Estimate", "LogData", "OutputErrorModel",
           "Parameter", "Steps", "check_fit_options", "covariance_of_groups", "fit",
           "ipopt_settings", "jacobian", "noise_level", "output_misfit", "rk4", "rk4t",
           "run_ipopt",
           "serial_meat"]

KINK = 8
"""Sub-step factor on an interval that contains a kink of the right-hand side (``|r|``
changing sign): RK4 loses its order there."""

_MAX_ROUNDS = 6        # NLP solves (re-weighting, kink and sub-step refinements)
_AT_BOUND = 1e-7       # a scaled parameter this close to its bound is on it
_STEP_FLOOR = 1e-8
_GN_STEP = 0.05        # a stalled solve is accepted when its Gauss-Newton step is below this
                       # fraction of every standard error
_STALLED = ("Search_Direction_Becomes_Too_Small", "Restoration_Failed",
            "Maximum_Iterations_Exceeded", "Error_In_Step_Computation")
"""Ipopt stops after which the point is kept only when it is feasible and the Gauss-Newton
step there is below ``_GN_STEP`` standard errors (an exactly fitting log stalls Ipopt: its
relative tolerance cannot be met at a residual near zero)."""


# ---------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Estimate:
    """What :func:`fit` found (the front ends turn it into an ``IdentificationResult``).

    Attributes
    ----------
    theta : (p,) ndarray
        The estimate (physical units).
    stderr : (p,) ndarray
        Standard errors (``nan`` when not determined).
    covariance, correlation : (p, p) ndarray
        Of ``theta`` (``nan`` when not determined).
    x0 : list of (nx,) ndarray
        Each log's fitted initial state.
    trajectories : list of (nx, N) ndarray
        The model's re-simulation over each log (``simulate``).
    residuals : list of (n_out, N) ndarray
        Measured minus re-simulated outputs.
    rms : dict of str to float
        Root-mean-square residual per output over every log.
    weights : dict of str to float
        The weight of each output (its inverse noise variance).
    status : str
        Ipopt's status of the last solve.
    converged : bool
        Ipopt converged (or stalled at a feasible point with a negligible Gauss-Newton step).
    reasons : list of str
        Why the estimate cannot be a success (generic checks); the front end adds its own.
    notes : list of str
        Facts worth saying that are no failure.
    active : list of (int, str)
        Parameters on a bound: ``(index, "lower" | "upper")``.
    substeps : int
        RK4 sub-steps per interval at the end.
    discretisation_error : float
        Largest NLP-vs-re-simulation difference relative to its target (``<= 1`` passes).
    iterations : int
        Ipopt iterations over every solve.
    deficient : bool
        The Jacobian is numerically rank deficient.
    singular_values : (p,) ndarray
        Singular values of the column-scaled weighted Jacobian restricted to ``theta`` (after
        eliminating the initial states): which directions the data determine.
    singular_vectors : (p, p) ndarray
        Their right singular vectors (rows, in ``theta``'s scaled coordinates).
    info : dict
        Details: every solve, scales, noise estimates, the Jacobian's condition number.
    """

    theta: np.ndarray
    stderr: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    x0: list[np.ndarray]
    trajectories: list[np.ndarray]
    residuals: list[np.ndarray]
    rms: dict[str, float]
    weights: dict[str, float]
    status: str
    converged: bool
    reasons: list[str]
    notes: list[str]
    active: list[tuple[int, str]]
    substeps: int
    discretisation_error: float
    iterations: int
    deficient: bool
    singular_values: np.ndarray
    singular_vectors: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def determined(self) -> bool:
        """The standard errors are numbers (the fit got that far and the Jacobian has full
        rank)."""
        return bool(np.all(np.isfinite(self.stderr)))


@dataclass
class Budget:
    """The call's time budget: every stage asks :meth:`left` before it starts."""

    deadline: float
    spent: bool = False

    def left(self) -> float:
        return self.deadline - time.perf_counter()

    def over(self) -> bool:
        if self.left() <= 0.0:
            self.spent = True
        return self.spent


# ---------------------------------------------------------------------------------- the NLP
class Steps:
    """The step functions of one model by sub-step count (built once each), their Jacobians
    with respect to the state and the parameters, and single shooting with them."""

    def __init__(self, model: OutputErrorModel) -> None:
        self.model = model
        self._F: dict[int, ca.Function] = {}
        self._J: dict[int, ca.Function] = {}

    def F(self, n: int) -> ca.Function:
        if n not in self._F:
            self._F[n] = self.model.step(n)
        return self._F[n]

    @property
    def H(self) -> ca.Function | None:
        """``(x0, u0, theta) -> (h, dh/dx0, dh/dtheta)`` of the model's initial relation."""
        if not hasattr(self, "_H"):
            rel = self.model.initial_relation()
            if rel is None:
                self._H = None
            else:
                x = ca.SX.sym("x0", rel.size1_in(0))
                u = ca.SX.sym("u0", rel.size1_in(1))
                th = ca.SX.sym("theta", rel.size1_in(2))
                hv = rel(x, u, th)
                self._H = ca.Function("initial_relation", [x, u, th],
                                      [hv, ca.jacobian(hv, x), ca.jacobian(hv, th)])
        return self._H

    def complete(self, log: LogData, theta: np.ndarray, x0: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """``x0`` with its dependent components from the relation, and their derivatives with
        respect to ``x0`` and ``theta`` (None without a relation)."""
        dep = list(self.model.dependent_initial)
        if not dep or self.H is None:
            return x0, None, None
        hv, dx, dth = (np.asarray(a, dtype=float) for a in self.H(x0, log.u[:, 0], theta))
        x = np.asarray(x0, dtype=float).copy()
        x[dep] = hv.ravel()
        return x, dx.reshape(len(dep), x.size), dth.reshape(len(dep), theta.size)

    def J(self, n: int) -> ca.Function:
        """``(x, u, h, theta) -> (x_next, dx_next/dx, dx_next/dtheta)``."""
        if n not in self._J:
            F = self.F(n)
            x = ca.SX.sym("x", F.size1_in(0))
            u = ca.SX.sym("u", F.size1_in(1))
            h = ca.SX.sym("h")
            th = ca.SX.sym("theta", F.size1_in(3))
            xn = F(x, u, h, th)
            self._J[n] = ca.Function("step_jacobian", [x, u, h, th],
                                     [xn, ca.jacobian(xn, x), ca.jacobian(xn, th)])
        return self._J[n]

    def shoot(self, log: LogData, kink: np.ndarray, nsub: int, theta: np.ndarray,
              x0: np.ndarray, sensitivities: bool = False
              ) -> tuple[np.ndarray, np.ndarray | None]:
        """Single shooting over one log with the NLP's step (``KINK x nsub`` sub-steps on the
        kink intervals) from ``x0`` (its dependent components recomputed): the states
        ``(nx, N)`` and, with ``sensitivities``, their Jacobian ``(N, nx, p + nx)`` with
        respect to ``(theta, x0)`` (zero columns for the dependent components)."""
        x0, dhx, dht = self.complete(log, theta, np.asarray(x0, dtype=float))
        nx = x0.size
        N = log.t.size
        h = log.h
        X = np.empty((nx, N))
        X[:, 0] = x0
        Fs = (self.F(nsub), self.F(KINK * nsub))
        x = x0
        th = ca.DM(theta)
        for k in range(N - 1):
            x = np.asarray(Fs[int(kink[k])](x, log.u[:, k], h[k], th)).ravel()
            X[:, k + 1] = x
        if not sensitivities:
            return X, None
        p = theta.size
        S = np.zeros((N, nx, p + nx))
        S[0, :, p:] = np.eye(nx)
        dep = list(self.model.dependent_initial)
        if dep and dhx is not None:
            S[0, dep, :] = 0.0
            S[0, dep, :p] = dht
            S[0, dep, p:] = dhx
            S[0, :, [p + i for i in dep]] = 0.0
        A = np.empty((N - 1, nx, nx))
        B = np.empty((N - 1, nx, p))
        for flag in (False, True):
            sel = np.flatnonzero(kink == flag)
            if sel.size == 0:
                continue
            Jm = self.J(KINK * nsub if flag else nsub).map(int(sel.size))
            _, a, b = Jm(X[:, sel], log.u[:, sel], h[sel][None, :], ca.repmat(th, 1, sel.size))
            A[sel] = np.asarray(a).reshape(nx, sel.size, nx).transpose(1, 0, 2)
            B[sel] = np.asarray(b).reshape(nx, sel.size, p).transpose(1, 0, 2)
        for k in range(N - 1):
            S[k + 1] = A[k] @ S[k]
            S[k + 1, :, :p] += B[k]
        return X, S


class _NLP:
    """Multiple shooting over every log: a node per sample (scaled by the state scales), the
    parameters scaled by their scales, the continuity defects scaled like the nodes, and the
    objective ``fscale * sum_o w_o sum_k e_ok^2 / N`` (weights and ``fscale`` NLP
    parameters), with the constant Gauss-Newton Hessian of the objective."""

    def __init__(self, model: OutputErrorModel, steps: Steps, logs: Sequence[LogData],
                 kinks: list[np.ndarray], nsub: int, S: np.ndarray, xs: np.ndarray,
                 ipopt: dict[str, Any]) -> None:
        self.S, self.xs = S, xs
        self.p = S.size
        self.nx = xs.size
        self.N = sum(lg.t.size for lg in logs)
        nx, N, p = self.nx, self.N, self.p
        th_s = ca.MX.sym("theta_s", p)
        Xs = ca.MX.sym("X_s", nx, N)
        n_out = len(model.output_states)
        w = ca.MX.sym("w", n_out)
        fscale = ca.MX.sym("fscale")
        xscale = ca.DM(xs)
        X = Xs * ca.repmat(xscale, 1, N)
        frm, to, uu, hh = [], [], [], []
        off = 0
        for lg in logs:
            n = lg.t.size
            frm.append(np.arange(off, off + n - 1))
            to.append(np.arange(off + 1, off + n))
            uu.append(lg.u[:, :-1])
            hh.append(lg.h)
            off += n
        frm_a, to_a = np.concatenate(frm), np.concatenate(to)
        u_a, h_a = np.hstack(uu), np.concatenate(hh)
        k_a = np.concatenate(kinks)
        theta = th_s * ca.DM(S)
        defects = []
        # the constraint Jacobian from the mapped per-interval Jacobians (a few times cheaper
        # than CasADi's coloured forward sweeps through the mapped step): triplets in the
        # natural order (interval by interval: d/dX_from, d/dX_to = -I, d/dtheta)
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        vals: list[Any] = []
        j0 = 0
        for n_sub, sel in ((nsub, ~k_a), (KINK * nsub, k_a)):
            m = int(np.sum(sel))
            if m == 0:
                continue
            Xf = X[:, frm_a[sel].tolist()]
            args = (Xf, ca.DM(u_a[:, sel]), ca.DM(h_a[sel]).T, ca.repmat(theta, 1, m))
            xn = steps.F(n_sub).map(m, "serial")(*args)
            defects.append((xn - X[:, to_a[sel].tolist()]) / ca.repmat(xscale, 1, m))
            _, dA, dB = steps.J(n_sub).map(m, "serial")(*args)
            # scaled: diag(1/xs) A diag(xs), diag(1/xs) B diag(S)
            sa = np.tile(np.outer(1.0 / xs, xs), (1, m))
            sb = np.tile(np.outer(1.0 / xs, S), (1, m))
            vals += [ca.vec(dA * ca.DM(sa)), ca.vec(dB * ca.DM(sb))]
            j = np.arange(j0, j0 + m)
            i = np.arange(nx)
            # A: interval k, state column c, row r -> (nx j_k + r, p + nx from_k + c)
            fr = frm_a[sel]
            rows.append((nx * j[:, None, None] + i[None, None, :]
                         + 0 * i[None, :, None]).ravel())
            cols.append((p + nx * fr[:, None, None] + i[None, :, None]
                         + 0 * i[None, None, :]).ravel())
            # B: interval k, parameter column c, row r -> (nx j_k + r, c)
            pc = np.arange(p)
            rows.append((nx * j[:, None, None] + i[None, None, :]
                         + 0 * pc[None, :, None]).ravel())
            cols.append((0 * j[:, None, None] + pc[None, :, None]
                         + 0 * i[None, None, :]).ravel())
            # -I on the next node
            tt = to_a[sel]
            rows.append((nx * j[:, None] + i[None, :]).ravel())
            cols.append((p + nx * tt[:, None] + i[None, :]).ravel())
            vals.append(ca.DM(-np.ones(m * nx)))
            j0 += m
        g_def = ca.vec(ca.horzcat(*defects)) if defects else ca.MX(0, 1)
        # each log's dependent initial components: x0[dep] = h(x0, u0, theta), scaled rows
        dep = list(model.dependent_initial)
        rel = steps.H if dep else None
        if rel is not None:
            starts = np.cumsum([0] + [lg.t.size for lg in logs[:-1]])
            g0, nrow0 = [], int(g_def.numel())
            for k, lg in zip(starts, logs, strict=True):
                x0 = X[:, int(k)]
                hv, dx, dth = rel(x0, ca.DM(lg.u[:, 0]), theta)
                g0.append((x0[dep] - hv) / ca.DM(xs[dep]))
                # d/dX0s: (e_dep - dh/dx0) diag(xs) / xs_dep; d/dtheta_s: -dh/dth diag(S) / xs_dep
                E = np.zeros((len(dep), nx))
                E[np.arange(len(dep)), dep] = 1.0
                dX = (ca.DM(E) - dx) * ca.DM(np.outer(1.0 / xs[dep], xs))
                dT = -dth * ca.DM(np.outer(1.0 / xs[dep], S))
                rr = nrow0 + np.arange(len(dep))
                rows.append(np.repeat(rr[None, :], nx, axis=0).ravel())      # vec: col-major
                cols.append(np.repeat(p + nx * int(k) + np.arange(nx), len(dep)))
                vals.append(ca.vec(dX))
                rows.append(np.repeat(rr[None, :], p, axis=0).ravel())
                cols.append(np.repeat(np.arange(p), len(dep)))
                vals.append(ca.vec(dT))
                nrow0 += len(dep)
            g_def = ca.vertcat(g_def, *g0)
        jac_g = None
        if defects:
            r_all, c_all = np.concatenate(rows), np.concatenate(cols)
            sp, mapping = ca.Sparsity.triplet(int(g_def.numel()), p + nx * N,
                                              r_all.tolist(), c_all.tolist(), True)
            perm = np.empty(len(mapping), dtype=np.int64)
            perm[np.asarray(mapping, dtype=np.int64)] = np.arange(len(mapping))
            nat = ca.vertcat(*vals)
            jac_g = (sp, nat[perm.tolist()])
        Y = np.hstack([lg.y for lg in logs])
        obj = 0
        for j, row in enumerate(model.output_states):
            obj = obj + w[j] * ca.sumsqr(X[row, :] - ca.DM(Y[j]).T)
        pr = model.prior_residuals
        if pr is not None:
            mu, sd = (np.asarray(a, dtype=float) for a in pr)
            on = np.isfinite(sd)
            for i in np.flatnonzero(on):
                obj = obj + ((theta[int(i)] - mu[i]) / sd[i]) ** 2
        obj = fscale * obj / N
        z = ca.vertcat(th_s, ca.vec(Xs))
        pars = ca.vertcat(w, fscale)
        self.objective = ca.Function("objective", [z, pars], [obj])
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", g_def.numel())
        hess = ca.triu(ca.hessian(lam_f * obj, z)[0])
        self._nlp = {"x": z, "f": obj, "g": g_def, "p": pars}
        self._opts = {"ipopt": ipopt, "print_time": False, "show_eval_warnings": False,
                      "hess_lag": ca.Function("gauss_newton", [z, pars, lam_f, lam_g], [hess],
                                              ["x", "p", "lam_f", "lam_g"],
                                              ["triu_hess_gamma_x_x"])}
        if jac_g is not None:
            self._opts["jac_g"] = ca.Function("jac_g", [z, pars],
                                              [g_def, ca.MX(jac_g[0], jac_g[1])],
                                              ["x", "p"], ["g", "jac_g_x"])
        self._wall = math.inf
        self.solver: Any = None
        self.n_g = int(g_def.numel())
        self.violation = math.inf
        self._xlo = np.full((nx, N), -np.inf)
        self._xhi = np.full((nx, N), np.inf)
        starts = np.cumsum([0] + [lg.t.size for lg in logs[:-1]])
        for k, (lo, hi) in zip(starts, model.initial_bounds(logs), strict=True):
            self._xlo[:, k] = np.asarray(lo, dtype=float) / xs
            self._xhi[:, k] = np.asarray(hi, dtype=float) / xs
        self._xlo = self._xlo.ravel(order="F")
        self._xhi = self._xhi.ravel(order="F")

    def initial(self, logs: Sequence[LogData], model: OutputErrorModel,
                theta: np.ndarray) -> np.ndarray:
        X = np.hstack([model.initial_nodes(lg, theta) for lg in logs]) / self.xs[:, None]
        return np.concatenate([theta / self.S, X.ravel(order="F")])

    def pack(self, theta: np.ndarray, X: np.ndarray) -> np.ndarray:
        return np.concatenate([theta / self.S, (X / self.xs[:, None]).ravel(order="F")])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = z[self.p:].reshape(self.nx, self.N, order="F") * self.xs[:, None]
        return z[:self.p] * self.S, X

    def solve(self, z0: np.ndarray, w: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              f_scale: float, wall: float) -> tuple[np.ndarray, str, int]:
        """Solve from ``z0``; Ipopt stops after ``wall`` seconds (its ``max_wall_time``: the
        solver is re-created when the budget left shrinks by a fifth)."""
        if self.solver is None or wall < 0.8 * self._wall:
            ipopt = dict(self._opts["ipopt"])
            if math.isfinite(wall):
                ipopt["max_wall_time"] = max(float(wall), 1e-3)
            self.solver = ca.nlpsol("output_error", "ipopt", self._nlp,
                                    {**self._opts, "ipopt": ipopt})
            self._wall = wall
        lbx = np.concatenate([lb / self.S, self._xlo])
        ubx = np.concatenate([ub / self.S, self._xhi])
        sol, status, iters = run_ipopt(self.solver, x0=z0, p=np.append(w, 1.0 / f_scale),
                                       lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        z = np.asarray(sol["x"]).ravel()
        self.violation = (float(np.max(np.abs(np.asarray(sol["g"])))) if self.n_g else 0.0)
        return z, status, iters

    def stalled(self, status: str) -> bool:
        """Ipopt stopped without its convergence test at a feasible point (defects at most
        1e-10 of the signals)."""
        return status in _STALLED and self.violation <= 1e-10


# ---------------------------------------------------------------------------------- the fit
def output_misfit(est: Estimate, logs: Sequence[LogData], j: int) -> float:
    """Output ``j``'s residuals (rms) over its logged noise (:func:`noise_level`), the worst
    log; ``inf`` when the estimate has no residuals for every log."""
    if len(est.residuals) != len(logs):
        return math.inf
    return max(float(np.sqrt(np.mean(e[j] ** 2))) / max(noise_level(lg.t, lg.y[j]), 1e-300)
               for e, lg in zip(est.residuals, logs, strict=True))


def check_fit_options(accuracy: Any, max_substeps: Any, max_relative_stderr: Any,
                      max_wall_time: Any) -> tuple[float, int, float, float]:
    """The options every fit shares, checked: ``accuracy`` in (0, 1e-2), ``max_substeps`` an
    integer >= 1, ``max_relative_stderr`` > 0 and ``max_wall_time`` > 0 s (finite)."""
    from tot_closedform.errors import check_positive

    accuracy = check_finite("accuracy", accuracy)
    if not 0.0 < accuracy < 1e-2:
        raise InvalidParameterError("accuracy", accuracy, "in (0, 1e-2)")
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, int | np.integer) \
            or max_substeps < 1:
        raise InvalidParameterError("max_substeps", max_substeps, "an integer >= 1")
    return (accuracy, int(max_substeps),
            check_positive("max_relative_stderr", max_relative_stderr),
            check_positive("max_wall_time", max_wall_time, "s"))


def fit(model: OutputErrorModel, logs: Sequence[LogData], *, accuracy: float,
        max_substeps: int, max_wall_time: float, ipopt: dict[str, Any],
        weights: np.ndarray | None = None, started: float | None = None,
        nodes: Sequence[np.ndarray] | None = None) -> Estimate:
    """Fit ``model``'s parameters to ``logs`` by output error (module docstring).

    Parameters
    ----------
    model : OutputErrorModel
        The model.
    logs : sequence of LogData
        The logs (shared parameters, each its own initial state).
    accuracy : float
        Floor of the discretisation target relative to each state's scale.
    max_substeps : int
        Largest sub-step count per interval.
    max_wall_time : float
        The whole call's budget (s), counted from ``started`` (default: now).
    ipopt : dict
        Ipopt options (:func:`ipopt_settings`).
    weights : (n_out,) ndarray, optional
        Fixed output weights; default: the inverse noise variances, re-estimated once.
    started : float, optional
        ``time.perf_counter()`` at the start of the caller's work (its budget includes it).
    nodes : sequence of (nx, N) ndarray, optional
        The nodes' start per log (a warm start: a previous fit's trajectories); default the
        model's :meth:`~OutputErrorModel.initial_nodes`.
    """
    t_begin = time.perf_counter() if started is None else started
    budget = Budget(t_begin + max_wall_time)
    pars = model.parameters
    S = np.array([q.scale for q in pars], dtype=float)
    lb = np.array([q.lower for q in pars], dtype=float)
    ub = np.array([q.upper for q in pars], dtype=float)
    theta0 = np.array([q.start for q in pars], dtype=float)
    # off the bounds by 1 % of the scale where they are that far apart; a parameter with
    # lower == upper is held there (Ipopt's fixed variable)
    apart = ub - lb > 0.02 * S
    theta0 = np.where(apart, np.minimum(np.maximum(theta0, lb + 0.01 * S * np.isfinite(lb)),
                                        ub - 0.01 * S * np.isfinite(ub)),
                      np.minimum(np.maximum(theta0, lb), ub))
    xs = np.asarray(model.state_scales(logs), dtype=float)
    floor = accuracy * xs
    rows = list(model.output_states)
    names = list(model.output_names)
    noise = np.array([max(max(noise_level(lg.t, lg.y[j]) for lg in logs), floor[row])
                      for j, row in enumerate(rows)])
    reweight = weights is None
    w = (1.0 / noise**2) if weights is None else np.asarray(weights, dtype=float)
    band = np.zeros(xs.size)
    band[rows] = 2.0 * noise
    kinks = [model.kinks(lg, model.initial_nodes(lg, theta0), band) for lg in logs]
    nsub = int(min(max_substeps, max(1, model.first_substeps(theta0, logs))))
    steps = Steps(model)
    info: dict[str, Any] = {
        "scales": {q.name: float(s) for q, s in zip(pars, S, strict=True)},
        "state_scales": dict(zip(model.state_names, xs.tolist(), strict=True)),
        "noise_estimates": dict(zip(names, noise.tolist(), strict=True))}
    solves: list[dict[str, Any]] = []
    iterations = 0
    nlp: _NLP | None = None
    key: tuple = ()
    z: np.ndarray | None = None
    status = "not solved"
    verdict: dict[str, Any] = {}
    retried = False
    for rnd in range(_MAX_ROUNDS):
        if budget.over():
            break
        new_key = (nsub, tuple(k.tobytes() for k in kinks))
        if nlp is None or new_key != key:
            new = _NLP(model, steps, logs, kinks, nsub, S, xs, ipopt)
            if nlp is None:
                z = (new.initial(logs, model, theta0) if nodes is None
                     else new.pack(theta0, np.hstack([np.asarray(x) for x in nodes])))
            nlp, key = new, new_key
        if budget.over():
            break
        f_here = float(nlp.objective(z, np.append(w, 1.0)))
        f_scale = max(float(len(rows)) if rnd == 0 and reweight else f_here, 1e-12)
        z, status, its = nlp.solve(z, w, lb, ub, f_scale, budget.left())
        iterations += its
        solves.append({"status": status, "iterations": its, "substeps": nsub,
                       "kink_intervals": int(sum(int(k.sum()) for k in kinks)),
                       "weights": w.tolist()})
        theta, X = nlp.unpack(z)
        verdict = _verify(model, logs, nlp, theta, X, floor)
        if verdict.get("error") or status == "Maximum_WallTime_Exceeded":
            break
        again = False
        if not (ipopt_converged(status) or nlp.stalled(status)):
            if retried:
                break
            retried = again = True      # once more from here, scaled by the objective here
        if reweight:
            reweight = False
            sd = np.maximum(np.array([verdict["rms"][n] for n in names]), floor[rows])
            w_new = 1.0 / sd**2
            if np.any(np.abs(np.log(w_new / w)) > math.log(1.5)):
                w = w_new
                again = True
        new_kinks = [k | model.kinks(lg, tr, np.zeros(xs.size))
                     for k, lg, tr in zip(kinks, logs, verdict["trajectories"], strict=True)]
        if any(np.any(a != b) for a, b in zip(new_kinks, kinks, strict=True)):
            kinks = new_kinks
            again = True
        if verdict["disc"] > 1.0 and nsub < max_substeps and not budget.over():
            nsub = _choose_substeps(steps, logs, kinks, verdict, nsub, max_substeps, theta,
                                    budget)
            again = True
        if not again:
            break
    info["solves"] = solves
    info["kink_intervals"] = int(sum(int(k.sum()) for k in kinks))
    return _estimate(model, logs, steps, nlp, z, status, verdict, kinks, nsub, w, iterations,
                     budget, max_wall_time, S, lb, ub, floor, info)


def _verify(model: OutputErrorModel, logs: Sequence[LogData], nlp: _NLP, theta: np.ndarray,
            X: np.ndarray, floor: np.ndarray) -> dict[str, Any]:
    """Re-simulate the fit from each log's fitted initial state; residuals and the NLP's
    discretisation error on the outputs relative to its target (5 % of each output's rms
    residual, floored at ``accuracy`` times the state's scale)."""
    rows = list(model.output_states)
    trs, res = [], []
    off = 0
    dev = np.zeros(len(rows))
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(X))):
        return {"error": "the fit diverged: the NLP's estimate is not finite"}
    for lg in logs:
        n = lg.t.size
        Xl = X[:, off:off + n]
        off += n
        try:
            tr = np.asarray(model.simulate(theta, lg, Xl[:, 0].copy()), dtype=float)
        except (DivergenceError, InvalidParameterError, RuntimeError) as exc:
            return {"error": f"the re-simulation of the fit failed on {lg.name}: {exc}"}
        if not np.all(np.isfinite(tr)):
            return {"error": f"the re-simulation of the fit on {lg.name} is not finite"}
        trs.append(tr)
        dev = np.maximum(dev, np.max(np.abs(tr[rows] - Xl[rows]), axis=1))
        res.append(lg.y - tr[rows])
    rms = {n: float(np.sqrt(np.mean(np.concatenate([r[j] for r in res]) ** 2)))
           for j, n in enumerate(model.output_names)}
    target = np.maximum(0.05 * np.array([rms[n] for n in model.output_names]), floor[rows])
    return {"trajectories": trs, "residuals": res, "rms": rms, "deviation": dev,
            "target": target, "disc": float(np.max(dev / target))}


def _choose_substeps(steps: Steps, logs: Sequence[LogData], kinks: list[np.ndarray],
                     verdict: dict[str, Any], nsub: int, max_substeps: int, theta: np.ndarray,
                     budget: Budget) -> int:
    """The fewest sub-steps (doubling from ``nsub``) whose single shooting at ``theta`` stays
    within the target of the re-simulation over every log."""
    rows = list(steps.model.output_states)
    n = nsub
    while n < max_substeps and not budget.over():
        n = min(max_substeps, 2 * n)
        ok = True
        for lg, kink, tr in zip(logs, kinks, verdict["trajectories"], strict=True):
            X, _ = steps.shoot(lg, kink, n, theta, tr[:, 0])
            if np.any(np.max(np.abs(X[rows] - tr[rows]), axis=1) > verdict["target"]):
                ok = False
                break
        if ok:
            return n
    return n


def jacobian(steps: Steps, logs: Sequence[LogData], kinks: list[np.ndarray], nsub: int,
             theta: np.ndarray, x0s: list[np.ndarray]
             ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[np.ndarray]]:
    """Per output: the Jacobian (rows: every sample of every log) with respect to
    ``(theta, x0 of each log)`` (the free components of each initial state) and the
    single-shooting residuals, with the NLP's step."""
    model = steps.model
    p = theta.size
    nx = x0s[0].size
    n_logs = len(logs)
    blocks: list[list[np.ndarray]] = [[] for _ in model.output_states]
    resid: list[list[np.ndarray]] = [[] for _ in model.output_states]
    free = [i for i in range(nx) if i not in model.dependent_initial]
    nf = len(free)
    for j, (lg, kink) in enumerate(zip(logs, kinks, strict=True)):
        X, Sens = steps.shoot(lg, kink, nsub, theta, x0s[j], sensitivities=True)
        n = lg.t.size
        for o, row in enumerate(model.output_states):
            full = np.zeros((n, p + nf * n_logs))
            full[:, :p] = Sens[:, row, :p]
            full[:, p + nf * j:p + nf * (j + 1)] = Sens[:, row, [p + i for i in free]]
            blocks[o].append(full)
            resid[o].append(lg.y[o] - X[row])
    return ([(np.vstack(b), np.concatenate(r)) for b, r in zip(blocks, resid, strict=True)],
            [np.concatenate(r) for r in resid])


def _polish(steps: Steps, logs: Sequence[LogData], kinks: list[np.ndarray], nsub: int,
            theta: np.ndarray, x0s: list[np.ndarray], w: np.ndarray, lb: np.ndarray,
            ub: np.ndarray, budget: Budget, max_steps: int = 4
            ) -> tuple[np.ndarray, list[np.ndarray], int]:
    """Gauss-Newton steps on the NLP's own single-shooting residuals (after Ipopt stalled near
    the optimum of a nearly noise-free log): each kept only if it stays within the bounds and
    lowers the weighted sum of squares. Returns ``theta``, the initial states and the number
    of steps kept."""
    p = theta.size
    free = [i for i in range(x0s[0].size) if i not in steps.model.dependent_initial]
    nf = len(free)
    sw = np.sqrt(w)

    def evaluate(th: np.ndarray, xs0: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        groups, _ = jacobian(steps, logs, kinks, nsub, th, xs0)
        e = np.concatenate([sw[o] * r for o, (_, r) in enumerate(groups)])
        J = np.vstack([sw[o] * Jo for o, (Jo, _) in enumerate(groups)])
        pg = _prior_group(steps.model, th, J.shape[1])
        if pg is not None:
            e, J = np.concatenate([e, pg[1]]), np.vstack([J, pg[0]])
        return e, J

    e, J = evaluate(theta, x0s)
    kept = 0
    for _ in range(max_steps):
        if budget.over() or not (np.all(np.isfinite(J)) and np.all(np.isfinite(e))):
            break
        try:
            step = np.linalg.lstsq(J, e, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
        th_new = theta + step[:p]
        if np.any(th_new < lb) or np.any(th_new > ub):
            break
        x_new = []
        for j in range(len(logs)):
            xj = np.asarray(x0s[j], dtype=float).copy()
            xj[free] += step[p + nf * j:p + nf * (j + 1)]
            x_new.append(xj)
        e_new, J_new = evaluate(th_new, x_new)
        if not (np.all(np.isfinite(e_new)) and e_new @ e_new < e @ e):
            break
        theta, x0s, e, J = th_new, x_new, e_new, J_new
        kept += 1
    return theta, x0s, kept


def _undetermined(p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nan = np.full(p, math.nan)
    return nan, np.full((p, p), math.nan), np.full((p, p), math.nan)


def _estimate(model: OutputErrorModel, logs: Sequence[LogData], steps: Steps, nlp: _NLP | None,
              z: np.ndarray | None, status: str, verdict: dict[str, Any],
              kinks: list[np.ndarray], nsub: int, w: np.ndarray, iterations: int,
              budget: Budget, max_wall_time: float, S: np.ndarray, lb: np.ndarray,
              ub: np.ndarray, floor: np.ndarray, info: dict[str, Any]) -> Estimate:
    """The estimate, its covariance and the generic checks."""
    pars = model.parameters
    p = len(pars)
    reasons: list[str] = []
    notes: list[str] = []
    names = list(model.output_names)
    converged = ipopt_converged(status)
    stalled = nlp is not None and not converged and nlp.stalled(status)
    out_of_time = budget.spent or status == "Maximum_WallTime_Exceeded"

    def early(reason: str, theta: np.ndarray) -> Estimate:
        if out_of_time:
            reasons.append(f"the fit's time budget (max_wall_time = {max_wall_time:g} s) ran "
                           "out before it finished: the estimate is unfinished")
        reasons.append(reason)
        se, cov, corr = _undetermined(p)
        return Estimate(theta=theta, stderr=se, covariance=cov, correlation=corr,
                        x0=[], trajectories=list(verdict.get("trajectories", [])),
                        residuals=list(verdict.get("residuals", [])),
                        rms=dict(verdict.get("rms", {})),
                        weights=dict(zip(names, w.tolist(), strict=True)), status=status,
                        converged=False, reasons=reasons, notes=notes, active=[],
                        substeps=nsub, discretisation_error=float(verdict.get("disc", math.nan)),
                        iterations=iterations, deficient=True,
                        singular_values=np.full(p, math.nan),
                        singular_vectors=np.full((p, p), math.nan), info=info)

    start = np.array([q.start for q in pars], dtype=float)
    if nlp is None or z is None:
        return early("no NLP was solved", start)
    theta, X = nlp.unpack(z)
    if verdict.get("error"):
        return early(verdict["error"], theta if np.all(np.isfinite(theta)) else start)
    offs = np.cumsum([0] + [lg.t.size for lg in logs])
    x0s = [X[:, offs[j]].copy() for j in range(len(logs))]
    if stalled and not budget.over():
        theta_p, x0_p, kept = _polish(steps, logs, kinks, nsub, theta, x0s, w, lb, ub, budget)
        if kept:
            theta, x0s = theta_p, x0_p
            Xn = np.hstack([steps.shoot(lg, k, nsub, theta, x0)[0]
                            for lg, k, x0 in zip(logs, kinks, x0s, strict=True)])
            nlp.violation = 0.0
            verdict = _verify(model, logs, nlp, theta, Xn, floor)
            if verdict.get("error"):
                return early(verdict["error"], theta)
        info["gauss_newton_polish_steps"] = kept
    if budget.over():
        return early("no time was left for the standard errors", theta)
    if not (converged or stalled):
        reasons.append(f"Ipopt did not converge ({status})")
    # active bounds
    scaled = theta / S
    active = [(i, "upper") for i in range(p)
              if np.isfinite(ub[i]) and scaled[i] > ub[i] / S[i] - _AT_BOUND]
    active += [(i, "lower") for i in range(p)
               if np.isfinite(lb[i]) and scaled[i] < lb[i] / S[i] + _AT_BOUND]
    # covariance from single shooting with the NLP's step at the estimate
    x0_sim = [tr[:, 0] for tr in verdict["trajectories"]]
    try:
        groups, resid = jacobian(steps, logs, kinks, nsub, theta, x0_sim)
    except RuntimeError as exc:
        return early(f"the fit diverged: the Jacobian could not be evaluated ({exc})", theta)
    res = verdict["residuals"]
    gro: list[tuple[np.ndarray, float | None, float]] = [
        (J, float(sum(np.sum(r[o] ** 2) for r in res)), float(w[o]))
        for o, (J, _) in enumerate(groups)]
    pgroup = _prior_group(model, theta, groups[0][0].shape[1])
    if pgroup is not None:
        gro.append((pgroup[0], None, 1.0))
        groups = [*groups, (pgroup[0], pgroup[1])]
    resid_rows: list[np.ndarray | None] = [np.concatenate([r[o] for r in res])
                                           for o in range(len(model.output_states))]
    if pgroup is not None:
        resid_rows.append(None)
    starts = list(np.cumsum([0] + [lg.t.size for lg in logs[:-1]]))
    try:
        cov_full, cond, deficient = covariance_of_groups(gro, resid_rows, starts)
    except DivergenceError as exc:
        return early(str(exc), theta)
    info["jacobian_condition"] = cond
    cov = cov_full[:p, :p]
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(np.outer(se, se) > 0.0, cov / np.outer(se, se), 0.0)
    np.fill_diagonal(corr, 1.0)
    sv, vt = _determined_directions(gro, p, S)
    # the Gauss-Newton step at the estimate (zero at a stationary point of the NLP's problem),
    # with the parameters on a bound held there
    free = np.array([not any(i == a for a, _ in active) for i in range(p)])
    # initial states on their bounds are held too
    held0 = []
    keep0 = [i for i in range(x0_sim[0].size) if i not in model.dependent_initial]
    for x0, (lo0, hi0) in zip(x0_sim, model.initial_bounds(logs), strict=True):
        lo0, hi0 = np.asarray(lo0, dtype=float), np.asarray(hi0, dtype=float)
        tol0 = 1e-7 * np.where(np.isfinite(lo0) & np.isfinite(hi0), hi0 - lo0, 0.0)
        held0.append((~((x0 <= lo0 + tol0) | (x0 >= hi0 - tol0)))[keep0])
    x_free = np.concatenate(held0)
    ew = np.concatenate([math.sqrt(wg) * r for (_, r), (_, _, wg) in zip(groups, gro,
                                                                          strict=True)])
    step = np.zeros(p)
    for _ in range(2):    # a step through a bound: hold that parameter on it, once more
        cols = np.concatenate([free, x_free])
        Jw = np.vstack([math.sqrt(wg) * J[:, cols] for J, _, wg in gro])
        step = np.zeros(p)
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                # column-scaled, directions below 1e-10 of the largest dropped (a nuisance
                # state with almost no effect, an actuator's start behind a vanishing lag,
                # must not turn the optimality tolerance into a step)
                cn = np.linalg.norm(Jw, axis=0)
                cn[cn == 0.0] = 1.0
                sol = np.linalg.lstsq(Jw / cn, ew, rcond=1e-10)[0] / cn
                step[free] = sol[:int(free.sum())]
        except np.linalg.LinAlgError as exc:
            return early(f"the fit diverged: the Gauss-Newton step failed ({exc})", theta)
        through = free & ((theta + step < lb) | (theta + step > ub))
        if not np.any(through):
            break
        free = free & ~through
    if deficient:
        se, cov, corr = _undetermined(p)
        reasons.append(f"the parameters are not identifiable from these logs (the scaled "
                       f"Gauss-Newton Jacobian has condition number {cond:.3g}); the standard "
                       "errors are not determined (nan)")
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.abs(step) / np.maximum(se, 1e-300)
        # a step below the parameters' rounding floor (1e-8 of their scale) is stationary
        # whatever the standard errors: a noise-free log has standard errors near 1e-16
        ratio[np.abs(step) <= _STEP_FLOOR * np.maximum(np.abs(theta), S)] = 0.0
        gn = float(np.max(ratio[free])) if np.any(free) else 0.0
        info["gauss_newton_step_over_stderr"] = gn
        if not math.isfinite(gn):
            return early("the fit diverged: the Gauss-Newton step at the estimate is not "
                         "finite", theta)
        if stalled:
            if gn <= _GN_STEP:
                kept = info.get("gauss_newton_polish_steps", 0)
                notes.append(f"Ipopt stopped with {status} at a feasible point"
                             + (f", polished by {kept} Gauss-Newton step(s)" if kept else "")
                             + f"; the Gauss-Newton step there is {gn:.2g} x the standard "
                             "errors: accepted as the optimum")
            else:
                reasons.append(f"Ipopt stopped with {status} and the Gauss-Newton step there "
                               f"is {gn:.3g} x the standard errors (not an optimum)")
        elif gn > _GN_STEP and not out_of_time:
            reasons.append(f"the Gauss-Newton step at the estimate is {gn:.3g} x the standard "
                           "errors: not a stationary point of the re-simulated residuals")
    disc = float(verdict["disc"])
    if disc > 1.0:
        dev = ", ".join(f"{n} {d:.3g}" for n, d in zip(names, verdict["deviation"],
                                                        strict=True))
        reasons.append(f"the NLP's discretisation ({nsub} sub-steps) differs from the "
                       f"re-simulation by {disc:.3g} x its target ({dev})")
    if out_of_time:
        reasons.append(f"the fit's time budget (max_wall_time = {max_wall_time:g} s) ran out "
                       "before it finished: the estimate is unfinished")
    return Estimate(theta=theta, stderr=se, covariance=cov, correlation=corr, x0=x0_sim,
                    trajectories=list(verdict["trajectories"]), residuals=list(res),
                    rms=dict(verdict["rms"]), weights=dict(zip(names, w.tolist(), strict=True)),
                    status=status, converged=converged or stalled, reasons=reasons,
                    notes=notes, active=active, substeps=nsub, discretisation_error=disc,
                    iterations=iterations, deficient=deficient, singular_values=sv,
                    singular_vectors=vt, info=info)


def _prior_group(model: OutputErrorModel, theta: np.ndarray, ncol: int
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """The declared prior as a residual group ``(J, residual)``: a row ``1/sd`` per parameter
    with a prior, residual ``(mean - theta)/sd``."""
    pr = model.prior_residuals
    if pr is None:
        return None
    mu, sd = (np.asarray(a, dtype=float) for a in pr)
    on = np.flatnonzero(np.isfinite(sd))
    J = np.zeros((on.size, ncol))
    J[np.arange(on.size), on] = 1.0 / sd[on]
    return J, (mu[on] - theta[on]) / sd[on]


def _determined_directions(groups: Sequence[tuple[np.ndarray, float, float]], p: int,
                           S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and right singular vectors of the weighted Jacobian's parameter part
    after eliminating the initial states (the Schur complement of the Gauss-Newton matrix),
    in the parameters' scaled coordinates: a small singular value is a direction the logs
    do not determine."""
    Jw = np.vstack([math.sqrt(w) * J for J, _, w in groups])
    Jt = Jw[:, :p] * S                    # scaled parameters
    Jx = Jw[:, p:]
    if Jx.shape[1]:
        Q, _ = np.linalg.qr(Jx)
        Jt = Jt - Q @ (Q.T @ Jt)
    _, sv, vt = np.linalg.svd(Jt, full_matrices=False)
    return sv, vt
