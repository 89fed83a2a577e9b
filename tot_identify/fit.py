"""Output-error identification of the yaw model ``r' = a r|r| + b r + u/alpha`` from logs.

See ``docs/identification.md`` for the formulation: multiple shooting over the log's samples
with an RK4 discretisation inside the NLP (sub-steps chosen so that its error is far below the
residuals, verified by an independent CVODES re-simulation), scaled parameters, residuals and
constraints, standard errors from the Gauss-Newton Jacobian, and what an active bound means.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_positive,
)
from tot_closedform.model import YawModel
from tot_numeric._common import ipopt_converged, validate_ipopt_options

from .log import Log, validate_arrays
from .trajectory import FittedTrajectory, unwrap_heading

__all__ = ["Coefficients", "IdentificationResult", "LogResiduals", "PARAMETERS",
           "fit_logs", "fit_yaw_model"]

PARAMETERS = ("a", "b", "alpha")
"""The order of the rows and columns of :attr:`IdentificationResult.correlation`."""

METHODS = ("output-error", "equation-error")

_SPLIT = 8            # sub-intervals of an interval in which the yaw rate changes sign
_MAX_ROUNDS = 8       # NLP solves (weight update, refinements) before giving up
_AT_BOUND = 1e-7      # a scaled parameter this close to its bound is on it
_IPOPT = {"print_level": 0, "sb": "yes", "tol": 1e-12, "constr_viol_tol": 1e-12,
          "acceptable_tol": 1e-9, "acceptable_constr_viol_tol": 1e-10, "max_iter": 300,
          "mu_strategy": "adaptive", "bound_relax_factor": 0.0, "mumps_scaling": 8}


@dataclass(frozen=True)
class Coefficients:
    """The three coefficients of the yaw model (or their standard errors).

    Attributes
    ----------
    a : float
        Quadratic damping ``N_|r|r / alpha`` (1/rad).
    b : float
        Linear damping ``N_r / alpha`` (1/s).
    alpha : float
        Inertia ``Iz - N_rdot``, in the input's units per rad/s^2 (kg m^2 for a torque input,
        s^2 for a rudder-angle input).
    """

    a: float
    b: float
    alpha: float

    def as_array(self) -> np.ndarray:
        """``[a, b, alpha]``."""
        return np.array([self.a, self.b, self.alpha])


@dataclass(frozen=True, eq=False)
class LogResiduals:
    """Measured minus fitted, at one log's samples (continuous heading).

    Attributes
    ----------
    name : str
        The log's name.
    t : (N,) ndarray
        Sample times (s, from the log's start).
    psi : (N,) ndarray
        Heading residual (rad).
    r : (N,) ndarray
        Yaw-rate residual (rad/s).
    rms_psi, rms_r : float
        Their root mean squares (rad, rad/s).
    """

    name: str
    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    rms_psi: float
    rms_r: float


@dataclass(frozen=True, eq=False, kw_only=True)
class IdentificationResult:
    """The fitted yaw model and how well it is determined (``docs/identification.md``).

    Attributes
    ----------
    model : YawModel
        The fitted model with the given input bounds, ready for :func:`tot_closedform.plan`.
        Its input is ``input_sign * u`` (and its bounds those of that input).
    success : bool
        True only when Ipopt converged, the fitted trajectory was confirmed by an independent
        CVODES re-simulation (the NLP's discretisation error far below the residuals), no bound
        on ``a, b, alpha`` binds significantly, and the coefficients are determined by the data
        (relative standard errors of ``alpha`` and of the damping at the largest logged rate at
        most ``max_relative_stderr``, a log at least one time constant long).
    status : str
        Ipopt's return status (``"equation-error"`` for that method).
    message : str
        What was fitted and checked, and every reason for ``success=False``.
    method : str
        ``"output-error"`` or ``"equation-error"``.
    coefficients : Coefficients
        The estimates of ``a, b, alpha``.
    stderr : Coefficients
        Their standard errors (Gauss-Newton: ``s^2 (J^T J)^-1`` with the residual variance
        ``s^2``, the initial states included as nuisance parameters; ``alpha``'s through
        ``1/k`` to first order).
    covariance, correlation : (3, 3) ndarray
        Of ``(a, b, alpha)`` (:data:`PARAMETERS` order).
    rms_psi, rms_r : float
        Root-mean-square residuals over all logs (rad, rad/s).
    residuals : tuple of LogResiduals
        Per log.
    trajectories : tuple of FittedTrajectory
        The fitted model re-simulated over each log (``at(t)``).
    active_bounds : tuple of str
        The bounds ``a <= 0``, ``b <= 0`` the estimate sits on (whether or not significant).
    unconstrained : Coefficients or None
        When a bound is active: the fit with it released (a positive ``a`` or ``b`` is
        anti-damping, which the planner rejects).
    input_sign : int
        +1, or -1 when the logged input moves the heading the other way (e.g. a rudder with
        ``N_uud < 0``): the model's input is then ``-u`` and its bounds ``(-u_min, -u_max)``.
    input_kind : str
        ``"torque"``, ``"rudder"`` or ``""`` (not given): what the logged input is.
    r_weight : float
        The weight (s^2) of the squared rate residuals relative to the heading's.
    time_constant : float
        ``1 / (|b| + 2 |a| max|r|)`` (s): the fitted model's fastest time constant over the
        logged rates.
    substeps : int
        RK4 sub-steps per sample interval in the NLP (``8x`` more where ``r`` changes sign).
    discretisation_error : float
        Largest NLP-vs-CVODES difference at the samples, relative to its target (``<= 1``).
    iterations : int
        Ipopt iterations (summed over every solve).
    solve_time_s : float
        Wall time of the fit (s).
    samples : int
        Samples over all logs.
    names : tuple of str
        The logs' names.
    info : dict
        Details: the equation-error start, the scales, every solve's status.
    """

    model: YawModel
    success: bool
    status: str
    message: str
    method: str
    coefficients: Coefficients
    stderr: Coefficients
    covariance: np.ndarray
    correlation: np.ndarray
    rms_psi: float
    rms_r: float
    residuals: tuple[LogResiduals, ...]
    trajectories: tuple[FittedTrajectory, ...]
    active_bounds: tuple[str, ...] = ()
    unconstrained: Coefficients | None = None
    input_sign: int = 1
    input_kind: str = ""
    r_weight: float = 0.0
    time_constant: float = 0.0
    substeps: int = 0
    discretisation_error: float = 0.0
    iterations: int = 0
    solve_time_s: float = 0.0
    samples: int = 0
    names: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def trajectory(self) -> FittedTrajectory:
        """The first (or only) log's fitted trajectory."""
        return self.trajectories[0]

    def __repr__(self) -> str:
        c, s = self.coefficients, self.stderr
        return (f"IdentificationResult(success={self.success}, a={c.a:.6g}+-{s.a:.2g}, "
                f"b={c.b:.6g}+-{s.b:.2g}, alpha={c.alpha:.6g}+-{s.alpha:.2g}, "
                f"rms_psi={self.rms_psi:.3g}, rms_r={self.rms_r:.3g}, "
                f"message={self.message!r})")


# ---------------------------------------------------------------------------------- helpers
@dataclass(frozen=True, eq=False)
class _Data:
    """One log prepared for the fit: relative times, continuous heading, model input."""

    name: str
    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    u: np.ndarray          # as logged

    @property
    def h(self) -> np.ndarray:
        return np.diff(self.t)


def _prepare(t: Any, psi: Any, r: Any, u: Any, names: Sequence[str]) -> list[_Data]:
    many = isinstance(t, list | tuple) and len(t) > 0 and np.ndim(t[0]) == 1
    ts, ps, rs, us = ((t, psi, r, u) if many else ([t], [psi], [r], [u]))
    if not (len(ts) == len(ps) == len(rs) == len(us)):
        raise InvalidParameterError("logs", (len(ts), len(ps), len(rs), len(us)),
                                    "as many t, psi, r and u arrays")
    if len(ts) == 0:
        raise InvalidParameterError("logs", 0, "at least one log")
    out = []
    for i, arrs in enumerate(zip(ts, ps, rs, us, strict=True)):
        name = names[i] if i < len(names) else f"log {i + 1}"
        tt, pp, rr, uu = validate_arrays(*arrs, source=None,
                                         row_label=f"sample (log {name!r})")
        out.append(_Data(name=name, t=tt - tt[0], psi=unwrap_heading(tt, pp, rr), r=rr, u=uu))
    return out


def _equation_error(data: list[_Data], sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Least squares of the integral form ``r[k+1] - r[k] = a I(r|r|) + b I(r) + k u[k] h``
    (trapezoidal integrals of the measured rate): returns ``[a, b, k]`` and their covariance.
    Biased with noisy rates: a starting point, not an estimate (``docs/identification.md``)."""
    rows, rhs = [], []
    for d in data:
        h = d.h
        q = d.r * np.abs(d.r)
        rows.append(np.column_stack([0.5 * h * (q[1:] + q[:-1]), 0.5 * h * (d.r[1:] + d.r[:-1]),
                                     sign * d.u[:-1] * h]))
        rhs.append(np.diff(d.r))
    A = np.vstack(rows)
    y = np.concatenate(rhs)
    scale = np.sqrt(np.sum(A * A, axis=0))
    scale[scale == 0.0] = 1.0
    As = A / scale
    theta_s, *_ = np.linalg.lstsq(As, y, rcond=None)
    theta = theta_s / scale
    res = y - A @ theta
    dof = max(y.size - 3, 1)
    cov_s = np.linalg.pinv(As.T @ As) * float(res @ res) / dof
    return theta, cov_s / np.outer(scale, scale)


def _noise_level(t: np.ndarray, x: np.ndarray) -> float:
    """Rough white-noise level of a sampled signal: each interior sample's deviation from the
    straight line through its neighbours (normalised for uneven spacing to the noise's
    standard deviation), robustly by the median; the signal's curvature adds a little."""
    if x.size < 3:
        return 0.0
    lam = (t[2:] - t[1:-1]) / (t[2:] - t[:-2])
    e = x[1:-1] - (lam * x[:-2] + (1.0 - lam) * x[2:])
    e = e / np.sqrt(1.0 + lam**2 + (1.0 - lam) ** 2)
    return float(np.median(np.abs(e)) / 0.6745)


class _Grid:
    """The NLP's node grid for one log: the samples plus ``_SPLIT - 1`` extra nodes inside each
    interval in which the yaw rate changes sign (the kink of ``r|r|`` costs RK4 its order)."""

    def __init__(self, d: _Data, split: np.ndarray) -> None:
        h = d.h
        reps = np.where(split, _SPLIT, 1)
        self.h = np.repeat(h / reps, reps)
        self.u = np.repeat(d.u[:-1], reps)
        self.meas = np.concatenate([[0], np.cumsum(reps)])  # node index of each sample
        self.nodes = int(self.meas[-1]) + 1
        self.split = split.copy()


def rk4(f: Any, x: Any, h: Any, nsub: int) -> Any:
    """``nsub`` equal steps of the classical Runge-Kutta method for ``x' = f(x)`` over ``h``
    (symbolic: the NLP's discretisation, ``docs/identification.md`` section 2)."""
    step = h / nsub
    z = x
    for _ in range(nsub):
        k1 = f(z)
        k2 = f(z + 0.5 * step * k1)
        k3 = f(z + 0.5 * step * k2)
        k4 = f(z + step * k3)
        z = z + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return z


def run_ipopt(solver: Any, **kwargs: Any) -> tuple[dict[str, Any], str, int]:
    """Call a CasADi Ipopt ``solver``: its solution, return status and iteration count.
    ``User_Requested_Stop`` is re-raised as ``KeyboardInterrupt``: no callback is installed, so
    only Ctrl-C stops Ipopt this way (CasADi swallows it and returns as if the solve failed)."""
    sol = solver(**kwargs)
    st = solver.stats()
    status = str(st["return_status"])
    if status == "User_Requested_Stop":
        raise KeyboardInterrupt
    return sol, status, int(st["iter_count"])


def ipopt_settings(ipopt_options: dict[str, Any] | None) -> dict[str, Any]:
    """The fits' Ipopt options: the defaults (``_IPOPT``: ``max_iter`` 300 per solve) updated
    with the caller's, which :func:`tot_numeric._common.validate_ipopt_options` checks first
    (an unknown option or a bad value is an :class:`InvalidParameterError` before any NLP is
    built; an ``ipopt.`` prefix is accepted)."""
    user = validate_ipopt_options(ipopt_options)
    out = dict(_IPOPT)
    out.update({(k[6:] if k.startswith("ipopt.") else k): v for k, v in user.items()})
    return out


def _interval_function(nsub: int) -> ca.Function:
    """``x(h)`` of RK4 with ``nsub`` equal steps on ``[0, h]`` under a held input ``c``, for
    the parameters ``theta = (a, b, k)`` (``k = 1/alpha``), the dynamics of
    :func:`tot_closedform.dynamics.yaw_acceleration` with the input ``k c`` per unit inertia."""
    x = ca.SX.sym("x", 2)
    c = ca.SX.sym("c")
    h = ca.SX.sym("h")
    th = ca.SX.sym("theta", 3)

    def f(z: ca.SX) -> ca.SX:
        return ca.vertcat(z[1], yaw_acceleration(z[1], th[2] * c, th[0], th[1], 1.0))

    return ca.Function("rk4_interval", [x, c, h, th], [rk4(f, x, h, nsub)])


class _NLP:
    """Multiple shooting over every log: nodes ``X`` (scaled by ``(Ps, R)``), parameters
    ``theta / S``; continuity defects scaled like the nodes; the objective
    ``(sum e_psi^2 + w sum e_r^2) / (n Ps^2)`` with the weight ``w`` an NLP parameter."""

    def __init__(self, data: list[_Data], grids: list[_Grid], nsub: int, S: np.ndarray,
                 Ps: float, R: float, sign: float, ipopt: dict[str, Any]) -> None:
        self.grids = grids
        self.S, self.Ps, self.R = S, Ps, R
        F = _interval_function(nsub)
        n_nodes = sum(g.nodes for g in grids)
        self.n_nodes = n_nodes
        th_s = ca.MX.sym("theta_s", 3)
        Xs = ca.MX.sym("X_s", 2, n_nodes)
        w = ca.MX.sym("w")
        xscale = ca.DM([Ps, R])
        X = Xs * ca.repmat(xscale, 1, n_nodes)
        frm, to, cin, hh, meas, psi_d, r_d = [], [], [], [], [], [], []
        off = 0
        for d, g in zip(data, grids, strict=True):
            idx = np.arange(off, off + g.nodes)
            frm.append(idx[:-1])
            to.append(idx[1:])
            cin.append(sign * g.u)
            hh.append(g.h)
            meas.append(off + g.meas)
            psi_d.append(d.psi)
            r_d.append(d.r)
            off += g.nodes
        frm_i = np.concatenate(frm).tolist()
        to_i = np.concatenate(to).tolist()
        meas_i = np.concatenate(meas).tolist()
        self.meas = np.concatenate(meas)
        n_int = len(frm_i)
        theta = th_s * ca.DM(S)
        Fm = F.map(n_int, "serial")
        xn = Fm(X[:, frm_i], ca.DM(np.concatenate(cin)).T, ca.DM(np.concatenate(hh)).T,
                ca.repmat(theta, 1, n_int))
        g_def = (xn - X[:, to_i]) / ca.repmat(xscale, 1, n_int)
        e_psi = (X[0, meas_i] - ca.DM(np.concatenate(psi_d)).T) / Ps
        e_r = (X[1, meas_i] - ca.DM(np.concatenate(r_d)).T) / Ps
        n = len(meas_i)
        fscale = ca.MX.sym("fscale")
        obj = fscale * (ca.sumsqr(e_psi) + w * ca.sumsqr(e_r)) / n
        zsym = ca.vertcat(th_s, ca.vec(Xs))
        pars = ca.vertcat(w, fscale)
        self.objective = ca.Function("objective", [zsym, pars], [obj])
        nlp = {"x": zsym, "f": obj, "g": ca.vec(g_def), "p": pars}
        opts = {"ipopt": ipopt, "print_time": False, "show_eval_warnings": False}
        self.solver = ca.nlpsol("output_error", "ipopt", nlp, opts)
        self.n_g = 2 * n_int

    def solve(self, z0: np.ndarray, w: float, lb_theta: np.ndarray, ub_theta: np.ndarray,
              f_scale: float) -> tuple[np.ndarray, str, int]:
        """Solve from ``z0`` with the objective divided by ``f_scale`` (its expected value at
        the optimum: Ipopt's stopping test is absolute). Ipopt's
        ``Search_Direction_Becomes_Too_Small`` on a feasible point (the step below the
        rounding of the variables: a nearly noise-free log) is reported as
        ``"Solve_Succeeded"``; the CVODES verification follows in any case."""
        nx = 3 + 2 * self.n_nodes
        lbx = np.full(nx, -np.inf)
        ubx = np.full(nx, np.inf)
        lbx[:3], ubx[:3] = lb_theta, ub_theta
        sol, status, iters = run_ipopt(self.solver, x0=z0, p=[w, 1.0 / f_scale], lbx=lbx,
                                       ubx=ubx, lbg=0.0, ubg=0.0)
        z = np.asarray(sol["x"]).ravel()
        if status == "Search_Direction_Becomes_Too_Small":
            viol = float(np.max(np.abs(np.asarray(sol["g"])))) if self.n_g else 0.0
            if viol <= 1e-10:
                status = "Solve_Succeeded"
        return z, status, iters

    def initial(self, data: list[_Data], theta: np.ndarray) -> np.ndarray:
        """Start: the parameters, the nodes at the measured states (interpolated inside the
        split intervals)."""
        cols = []
        for d, g in zip(data, self.grids, strict=True):
            tn = np.concatenate([[0.0], np.cumsum(g.h)])
            cols.append(np.vstack([np.interp(tn, d.t, d.psi) / self.Ps,
                                   np.interp(tn, d.t, d.r) / self.R]))
        return np.concatenate([theta / self.S, np.hstack(cols).ravel(order="F")])

    def remap(self, z: np.ndarray, new: _NLP) -> np.ndarray:
        """A solution on this grid as a start on ``new``'s (interpolating the nodes)."""
        X = z[3:].reshape(2, self.n_nodes, order="F")
        cols = []
        off_old = 0
        for g_old, g_new in zip(self.grids, new.grids, strict=True):
            t_old = np.concatenate([[0.0], np.cumsum(g_old.h)])
            t_new = np.concatenate([[0.0], np.cumsum(g_new.h)])
            Xo = X[:, off_old:off_old + g_old.nodes]
            cols.append(np.vstack([np.interp(t_new, t_old, Xo[0]),
                                   np.interp(t_new, t_old, Xo[1])]))
            off_old += g_old.nodes
        return np.concatenate([z[:3], np.hstack(cols).ravel(order="F")])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical ``theta = (a, b, k)`` and the nodes ``(2, n_nodes)`` (rad, rad/s)."""
        X = z[3:].reshape(2, self.n_nodes, order="F") * np.array([[self.Ps], [self.R]])
        return z[:3] * self.S, X


def _shooting(grid: _Grid, nsub: int, sign: float) -> ca.Function:
    """Single shooting with the NLP's RK4 over one log's grid: ``(x0, theta) -> (2, N)``
    states at the samples."""
    F = _interval_function(nsub)
    x0 = ca.MX.sym("x0", 2)
    th = ca.MX.sym("theta", 3)
    n_int = grid.h.size
    xs = F.mapaccum("chain", n_int)(x0, ca.DM(sign * grid.u).T, ca.DM(grid.h).T,
                                    ca.repmat(th, 1, n_int))
    sel = ca.horzcat(x0, xs)[:, grid.meas.tolist()]
    return ca.Function("shoot", [x0, th], [sel, ca.jacobian(ca.vec(sel.T),
                                                             ca.vertcat(th, x0))])


def _jacobian(grids: list[_Grid], nsub: int, theta: np.ndarray, x0s: list[np.ndarray],
              sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of the fitted heading and rate at every sample of every log (rows) with
    respect to ``(a, b, k)`` and each log's ``(psi0, r0)`` (columns), by single shooting with
    the NLP's RK4."""
    n_logs = len(grids)
    jp, jr = [], []
    for j, g in enumerate(grids):
        _, Jv = _shooting(g, nsub, sign)(x0s[j], theta)
        Jv = np.asarray(Jv)
        n = g.meas.size
        full = np.zeros((2 * n, 3 + 2 * n_logs))
        full[:, :3] = Jv[:, :3]
        full[:, 3 + 2 * j:5 + 2 * j] = Jv[:, 3:]
        jp.append(full[:n])
        jr.append(full[n:])
    return np.vstack(jp), np.vstack(jr)


def _covariance(Jp: np.ndarray, Jr: np.ndarray, ssr_psi: float, ssr_r: float, w: float
                ) -> tuple[np.ndarray, float, bool]:
    """:func:`covariance_of_groups` of the heading (weight 1) and rate (weight ``w``)
    residuals."""
    return covariance_of_groups([(Jp, ssr_psi, 1.0), (Jr, ssr_r, w)])


def covariance_of_groups(groups: Sequence[tuple[np.ndarray, float, float]]
                         ) -> tuple[np.ndarray, float, bool]:
    """Covariance of a weighted least-squares estimate with several residual groups
    ``(J_g, SSR_g, w_g)`` (``docs/identification.md``, section 5): ``H^-1 M H^-1`` with
    ``H = sum w_g J_g^T J_g`` and ``M = sum w_g^2 s_g^2 J_g^T J_g``, each group's variance
    ``s_g^2`` from its own residuals (with the ``n / (n - p)`` correction); this is ``s^2 H^-1``
    when the weights are the inverse variances and stays right when they are not. Computed with
    column scaling and an SVD; returns it, the condition number of the scaled weighted Jacobian
    and whether that is numerically rank deficient.

    Raises
    ------
    DivergenceError
        When a Jacobian or residual sum is not finite (a fit that ran away: the sensitivities
        of a diverging simulation overflow), or the covariance is not finite: the standard
        errors are then not determined.
    """
    p = groups[0][0].shape[1]
    n = sum(J.shape[0] for J, _, _ in groups)
    corr = n / max(n - p, 1)
    if not all(np.all(np.isfinite(J)) and math.isfinite(ssr) for J, ssr, _ in groups):
        raise DivergenceError("the fit diverged: the Jacobian of the fitted trajectory is not "
                              "finite (the standard errors are not determined)")
    Jw = np.vstack([math.sqrt(w) * J for J, _, w in groups])
    big = np.max(np.abs(Jw), axis=0)          # column norms without overflow
    big[big == 0.0] = 1.0
    D = big * np.sqrt(np.sum((Jw / big) ** 2, axis=0))
    D[D == 0.0] = 1.0
    try:
        _, sv, Vt = np.linalg.svd(Jw / D, full_matrices=False)
    except np.linalg.LinAlgError as exc:
        raise DivergenceError(f"the fit diverged: the SVD of the Jacobian failed ({exc}): the "
                              "standard errors are not determined") from None
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
    keep = sv > sv[0] * 1e-10
    deficient = not bool(np.all(keep))
    Hinv = (Vt.T * np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)) @ Vt
    M = np.zeros((p, p))
    for J, ssr, w in groups:
        Js = J / D
        M += w * w * (ssr / J.shape[0] * corr) * (Js.T @ Js)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        cov = (Hinv @ M @ Hinv) / np.outer(D, D)
    if not np.all(np.isfinite(cov)):
        raise DivergenceError("the fit diverged: the covariance of the estimate is not finite "
                              "(the standard errors are not determined)")
    return cov, cond, deficient


def _choose_substeps(grids: list[_Grid], trajectories: list[FittedTrajectory], nsub: int,
                     max_substeps: int, theta: np.ndarray, sign: float, target_psi: float,
                     target_r: float) -> int:
    """The fewest RK4 sub-steps (from ``nsub`` up, doubling) whose single-shooting trajectory
    at ``theta`` stays within the targets of the CVODES one over every log."""
    n = nsub
    while n < max_substeps:
        n = min(max_substeps, 2 * n)
        ok = True
        for g, tr in zip(grids, trajectories, strict=True):
            X, _ = _shooting(g, n, sign)(np.array([tr.psi[0], tr.r[0]]), theta)
            X = np.asarray(X)
            if (np.max(np.abs(X[0] - tr.psi)) > target_psi
                    or np.max(np.abs(X[1] - tr.r)) > target_r):
                ok = False
                break
        if ok:
            return n
    return n


def _to_alpha(theta: np.ndarray, cov_k: np.ndarray) -> tuple[Coefficients, Coefficients,
                                                             np.ndarray, np.ndarray]:
    """From ``(a, b, k)`` and its covariance to ``(a, b, alpha = 1/k)`` (first order)."""
    a, b, k = theta
    G = np.diag([1.0, 1.0, -1.0 / (k * k)])
    cov = G @ cov_k @ G
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr = np.where(np.outer(se, se) > 0.0, corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    return (Coefficients(float(a), float(b), float(1.0 / k)),
            Coefficients(float(se[0]), float(se[1]), float(se[2])), cov, corr)


# ---------------------------------------------------------------------------------- the fit
def check_fit_options(accuracy: Any, max_substeps: Any, max_relative_stderr: Any
                      ) -> tuple[float, float]:
    """The options both output-error fits share, checked: ``accuracy`` in (0, 1e-2),
    ``max_substeps`` an integer >= 1, ``max_relative_stderr`` > 0; returns ``(accuracy,
    max_relative_stderr)`` as floats."""
    accuracy = check_finite("accuracy", accuracy)
    if not 0.0 < accuracy < 1e-2:
        raise InvalidParameterError("accuracy", accuracy, "in (0, 1e-2)")
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, int | np.integer) \
            or max_substeps < 1:
        raise InvalidParameterError("max_substeps", max_substeps, "an integer >= 1")
    return accuracy, check_positive("max_relative_stderr", max_relative_stderr)


def fit_logs(logs: Sequence[Log], *, u_max: float, u_min: float, **options: Any
             ) -> IdentificationResult:
    """:func:`fit_yaw_model` on :class:`~tot_identify.log.Log` records (shared coefficients,
    each log its own initial state). All logs must have the same ``input_kind``."""
    logs = list(logs)
    if not logs:
        raise InvalidParameterError("logs", 0, "at least one log")
    kinds = {lg.input_kind for lg in logs}
    if len(kinds) != 1:
        raise InvalidParameterError("logs", sorted(kinds), "logs with one input kind "
                                    "(all torque or all rudder)")
    options.setdefault("names", [lg.name or f"log {i + 1}" for i, lg in enumerate(logs)])
    options.setdefault("input_kind", logs[0].input_kind)
    return fit_yaw_model([lg.t for lg in logs], [lg.psi for lg in logs],
                         [lg.r for lg in logs], [lg.u for lg in logs],
                         u_max=u_max, u_min=u_min, **options)


def fit_yaw_model(t: Any, psi: Any, r: Any, u: Any, *, u_max: float, u_min: float,
                  r_weight: float | str = "auto", method: str = "output-error",
                  input_sign: int | str = "auto", name: str = "identified",
                  names: Sequence[str] = (), input_kind: str = "", accuracy: float = 1e-9,
                  max_substeps: int = 64, max_relative_stderr: float = 0.3,
                  ipopt_options: dict[str, Any] | None = None) -> IdentificationResult:
    """Fit ``r' = a r|r| + b r + u/alpha`` to logged manoeuvres by output error.

    Parameters
    ----------
    t, psi, r, u : array_like, or sequences of them (several logs)
        Sample times (s, strictly increasing, possibly uneven), heading (rad, wrapped or
        continuous), yaw rate (rad/s) and the logged input (a torque in N m or a rudder angle
        in rad: the model's input units), each input held until the next sample. Several logs
        share ``a, b, alpha`` and have their own initial states.
    u_max, u_min : float
        Bounds of the input (``u_min < 0 < u_max``, in the logged input's units and sign): the
        fitted :class:`YawModel`'s bounds.
    r_weight : float or "auto"
        Weight ``w`` (s^2) of the rate residuals: the fit minimises
        ``sum (psi_m - psi)^2 + w sum (r_m - r)^2``. ``"auto"`` (default) re-weights once with
        the ratio of the heading and rate residual variances of a first fit (the maximum
        likelihood weight for white measurement noise).
    method : {"output-error", "equation-error"}
        ``"equation-error"`` returns the least-squares start only (biased with noisy rates; on
        coupled data it can return anti-damping): for comparison, never for planning.
    input_sign : {"auto", 1, -1}
        ``"auto"`` takes the sign of the equation-error input gain: a rudder whose positive
        angle turns the vehicle to negative headings (``N_uud < 0``) gives -1, and the model's
        input is then ``-u`` with bounds ``(-u_min, -u_max)``.
    name : str
        The fitted model's name.
    names : sequence of str
        The logs' names (for messages and residuals).
    input_kind : {"", "torque", "rudder"}
        What the input is (recorded in the result, for labels).
    accuracy : float
        Floor of the NLP discretisation's error target, relative to the logged heading range
        and largest rate (the target is otherwise 5 % of the rms residuals).
    max_substeps : int
        Largest RK4 sub-step count per sample interval.
    max_relative_stderr : float
        ``success`` needs the relative standard errors of ``alpha`` and of the damping at the
        largest logged rate below this.
    ipopt_options : dict, optional
        Ipopt options overriding the defaults.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InvalidParameterError
        For bad arrays (see :func:`tot_identify.log.validate_arrays`: too few samples, NaN,
        non-increasing time, a constant input), bad bounds or options, or a yaw rate that
        never moves.
    """
    t_begin = time.perf_counter()
    if method not in METHODS:
        raise InvalidParameterError("method", method, f"one of {METHODS}")
    u_max = check_finite("u_max", u_max)
    u_min = check_finite("u_min", u_min)
    if not u_max > 0.0:
        raise InvalidParameterError("u_max", u_max, "> 0 (in the logged input's units)")
    if not u_min < 0.0:
        raise InvalidParameterError("u_min", u_min, "< 0 (in the logged input's units)")
    if not (isinstance(r_weight, str) and r_weight == "auto"):
        r_weight = check_finite("r_weight", r_weight)
        if not r_weight > 0.0:
            raise InvalidParameterError("r_weight", r_weight, "> 0 s^2, or 'auto'")
    if not (input_sign == "auto" or (not isinstance(input_sign, bool)
                                     and input_sign in (1, -1))):
        raise InvalidParameterError("input_sign", input_sign, "'auto', 1 or -1")
    if input_kind not in ("", "torque", "rudder"):
        raise InvalidParameterError("input_kind", input_kind, "'', 'torque' or 'rudder'")
    accuracy, max_relative_stderr = check_fit_options(accuracy, max_substeps,
                                                      max_relative_stderr)
    ipopt = ipopt_settings(ipopt_options)

    data = _prepare(t, psi, r, u, list(names))
    R = max(float(np.max(np.abs(d.r))) for d in data)
    if not R > 0.0:
        raise InvalidParameterError("r", 0.0, "a yaw rate that moves",
                                    detail="the logged yaw rate is zero throughout")
    Umax = max(float(np.max(np.abs(d.u))) for d in data)
    Ps = max(max(float(np.ptp(d.psi)) for d in data), R * max(float(d.t[-1]) for d in data)
             * 1e-3, 1e-6)

    theta_ee, cov_ee = _equation_error(data)
    if input_sign == "auto":
        sign = 1.0 if theta_ee[2] >= 0.0 else -1.0
    else:
        sign = float(input_sign)
    theta_ee = theta_ee * np.array([1.0, 1.0, sign])
    info: dict[str, Any] = {
        "input_kind": input_kind,
        "equation_error": {"a": float(theta_ee[0]), "b": float(theta_ee[1]),
                           "k": float(theta_ee[2]), "stderr_k": float(math.sqrt(cov_ee[2, 2]))}}
    # magnitudes of the parameters from the data: the input's acceleration K*U balances
    # a R^2 or b R at the largest rate
    K = abs(theta_ee[2]) if theta_ee[2] != 0.0 else R / (Umax * max(d.t[-1] for d in data))
    S = np.array([K * Umax / R**2, K * Umax / R, K])
    info["scales"] = {"a": float(S[0]), "b": float(S[1]), "k": float(S[2]), "psi": Ps, "r": R}
    bm = (u_max, u_min) if sign > 0 else (-u_min, -u_max)
    lb = np.array([-np.inf, -np.inf, 0.0])
    ub = np.array([0.0, 0.0, np.inf])

    if method == "equation-error":
        return _equation_error_result(data, theta_ee, cov_ee, sign, bm, name, info, t_begin,
                                      max_relative_stderr)

    # start: the equation-error estimate pushed inside the bounds
    th0 = np.array([min(theta_ee[0], -0.01 * S[0]), min(theta_ee[1], -0.01 * S[1]),
                    max(theta_ee[2], 0.01 * S[2])])
    tau0 = 1.0 / (abs(th0[1]) + 2.0 * abs(th0[0]) * R)
    hmax = max(float(np.max(d.h)) for d in data)
    nsub = int(min(max_substeps, max(1, math.ceil(4.0 * hmax / tau0))))
    noise_psi = max(max(_noise_level(d.t, d.psi) for d in data), accuracy * Ps)
    noise_r = max(max(_noise_level(d.t, d.r) for d in data), accuracy * R)
    if r_weight == "auto":
        w = (noise_psi / noise_r) ** 2
        reweight = True
    else:
        w = float(r_weight)
        reweight = False
    # the objective's expected value at the optimum (white noise of these levels)
    f_expected = (noise_psi**2 + w * noise_r**2) / Ps**2
    # split where the logged rate changes sign or is within its noise of 0
    splits = [((d.r[1:] * d.r[:-1]) < 0.0)
              | (np.minimum(np.abs(d.r[1:]), np.abs(d.r[:-1])) < 2.0 * noise_r) for d in data]

    solves: list[dict[str, Any]] = []
    iterations = 0
    nlp = None
    z = None
    status = "not solved"
    verdict: dict[str, Any] = {}
    nlp_key: tuple = ()
    for _round in range(_MAX_ROUNDS):
        grids = [_Grid(d, s) for d, s in zip(data, splits, strict=True)]
        key = (nsub, tuple(g.split.tobytes() for g in grids))
        if nlp is None or nlp_key != key:
            new = _NLP(data, grids, nsub, S, Ps, R, sign, ipopt)
            z = new.initial(data, th0) if nlp is None else nlp.remap(z, new)
            nlp, nlp_key = new, key
        # the objective's scale: never below (1e-6 of the signals)^2, where Ipopt's linear
        # algebra would start to fight the rounding of the nodes (the optimum is unchanged)
        f_floor = 1e-12 * (Ps**2 + w * R**2) / Ps**2
        f_scale = max(f_expected if _round == 0 else float(nlp.objective(z, [w, 1.0])),
                      f_floor)
        z, status, its = nlp.solve(z, w, lb, ub, f_scale)
        iterations += its
        solves.append({"status": status, "iterations": its, "substeps": nsub,
                       "split_intervals": int(sum(int(g.split.sum()) for g in grids)),
                       "r_weight": w})
        theta, X = nlp.unpack(z)
        verdict = _verify(data, nlp, theta, X, sign, bm, accuracy, Ps, R)
        if verdict.get("error") or not ipopt_converged(status):
            break
        again = False
        if reweight:
            # the maximum-likelihood weight from the residual variances
            reweight = False
            w_new = (max(verdict["rms_psi"], accuracy * Ps)
                     / max(verdict["rms_r"], accuracy * R)) ** 2
            if abs(math.log(w_new / w)) > math.log(1.5):
                w = w_new
                again = True
        # crossings of the fitted rate that the grid does not split yet
        new_splits = [s | ((tr.r[1:] * tr.r[:-1]) < 0.0)
                      for s, tr in zip(splits, verdict["trajectories"], strict=True)]
        if any(np.any(a != b) for a, b in zip(new_splits, splits, strict=True)):
            splits = new_splits
            again = True
        if verdict["disc"] > 1.0 and nsub < max_substeps:
            nsub = _choose_substeps(grids, verdict["trajectories"], nsub, max_substeps,
                                    np.array([verdict["model"].a, verdict["model"].b,
                                              1.0 / verdict["model"].alpha]), sign,
                                    verdict["target_psi"], verdict["target_r"])
            again = True
        if not again:
            break
    info["solves"] = solves
    return _assemble(data, nlp, z, status, verdict, sign, bm, name, info, w, nsub, iterations,
                     t_begin, lb, ub, max_relative_stderr, R)


def _residuals(d: _Data, tr: FittedTrajectory) -> LogResiduals:
    """Measured minus fitted over one log."""
    e_psi, e_r = d.psi - tr.psi, d.r - tr.r
    return LogResiduals(name=d.name, t=d.t, psi=e_psi, r=e_r,
                        rms_psi=float(np.sqrt(np.mean(e_psi**2))),
                        rms_r=float(np.sqrt(np.mean(e_r**2))))


def _rms(res: Sequence[LogResiduals]) -> tuple[float, float]:
    """Root-mean-square heading and rate residuals over every log."""
    allp = np.concatenate([x.psi for x in res])
    allr = np.concatenate([x.r for x in res])
    return float(np.sqrt(np.mean(allp**2))), float(np.sqrt(np.mean(allr**2)))


def _verify(data: list[_Data], nlp: _NLP, theta: np.ndarray, X: np.ndarray, sign: float,
            bm: tuple[float, float], accuracy: float, Ps: float, R: float) -> dict[str, Any]:
    """Re-simulate the fit with CVODES from each log's fitted initial state; residuals and the
    NLP's discretisation error relative to its target."""
    a, b, k = theta
    # an estimate on its bound (within Ipopt's interior-point distance) is the bound
    a = 0.0 if a / nlp.S[0] > -_AT_BOUND else a
    b = 0.0 if b / nlp.S[1] > -_AT_BOUND else b
    try:
        model = YawModel.from_coefficients(a, b, 1.0 / k, bm[0], bm[1])
    except (InvalidParameterError, ZeroDivisionError) as exc:
        return {"error": f"the fitted coefficients are not a model: {exc}"}
    trs, res = [], []
    dpsi = dr = 0.0
    off = 0
    for d, g in zip(data, nlp.grids, strict=True):
        Xl = X[:, off + g.meas]
        off += g.nodes
        try:
            tr = FittedTrajectory.simulate(model, int(sign), d.t, d.u, float(Xl[0, 0]),
                                           float(Xl[1, 0]), name=d.name)
        except (FloatingPointError, RuntimeError) as exc:
            return {"error": f"the CVODES re-simulation failed on {d.name}: {exc}"}
        trs.append(tr)
        dpsi = max(dpsi, float(np.max(np.abs(tr.psi - Xl[0]))))
        dr = max(dr, float(np.max(np.abs(tr.r - Xl[1]))))
        res.append(_residuals(d, tr))
    rms_psi, rms_r = _rms(res)
    target_psi = max(0.05 * rms_psi, accuracy * Ps)
    target_r = max(0.05 * rms_r, accuracy * R)
    return {"model": model, "trajectories": trs, "residuals": res, "rms_psi": rms_psi,
            "rms_r": rms_r, "delta_psi": dpsi, "delta_r": dr, "target_psi": target_psi,
            "target_r": target_r,
            "disc": max(dpsi / target_psi, dr / target_r)}


def _assemble(data, nlp, z, status, verdict, sign, bm, name, info, w, nsub, iterations,
              t_begin, lb, ub, max_rse, R) -> IdentificationResult:
    theta, X = nlp.unpack(z)
    reasons: list[str] = []
    notes: list[str] = []
    converged = ipopt_converged(status)
    if not converged:
        reasons.append(f"Ipopt did not converge ({status})")

    def failed(reason: str, start: np.ndarray) -> IdentificationResult:
        """A fit whose standard errors are not determined: ``nan`` (never 0), the reason in
        the message; the model from ``start`` (the estimate, or the start when that is not
        finite) pushed inside the bounds."""
        reasons.append(reason)
        th = theta if np.all(np.isfinite(theta)) else start
        a, b, k = float(min(th[0], 0.0)), float(min(th[1], 0.0)), float(max(th[2], 1e-300))
        model = YawModel.from_coefficients(a, b, 1.0 / k, bm[0], bm[1], name=name)
        nan = Coefficients(math.nan, math.nan, math.nan)
        return IdentificationResult(
            model=model, success=False, status=status,
            message="NOT a success: " + "; ".join(reasons) + "; the standard errors are not "
            "determined (nan)",
            method="output-error", coefficients=Coefficients(a, b, 1.0 / k), stderr=nan,
            covariance=np.full((3, 3), math.nan), correlation=np.full((3, 3), math.nan),
            rms_psi=verdict.get("rms_psi", math.nan), rms_r=verdict.get("rms_r", math.nan),
            residuals=(), trajectories=(), input_sign=int(sign), input_kind=info["input_kind"],
            r_weight=w, substeps=nsub,
            iterations=iterations, solve_time_s=time.perf_counter() - t_begin,
            samples=sum(d.t.size for d in data), names=tuple(d.name for d in data), info=info)

    if verdict.get("error"):
        return failed(verdict["error"], nlp.S * np.array([-1.0, -1.0, 1.0]))
    model = verdict["model"]
    theta = np.array([model.a, model.b, 1.0 / model.alpha])
    x0s = [np.array([tr.psi[0], tr.r[0]]) for tr in verdict["trajectories"]]
    Jp, Jr = _jacobian(nlp.grids, nsub, theta, x0s, sign)
    ssr_psi = float(sum(np.sum(x.psi**2) for x in verdict["residuals"]))
    ssr_r = float(sum(np.sum(x.r**2) for x in verdict["residuals"]))
    try:
        cov_full, cond, deficient = _covariance(Jp, Jr, ssr_psi, ssr_r, w)
    except DivergenceError as exc:
        theta = np.array([model.a, model.b, 1.0 / model.alpha])
        return failed(str(exc), theta)
    coef, se, cov, corr = _to_alpha(theta, cov_full[:3, :3])
    info["jacobian_condition"] = cond
    if deficient:
        reasons.append(f"the coefficients are not identifiable from these logs (the scaled "
                       f"Gauss-Newton Jacobian has condition number {cond:.3g})")
    disc = float(verdict["disc"])
    if disc > 1.0:
        reasons.append(f"the NLP's RK4 discretisation ({nsub} sub-steps) differs from the "
                       f"CVODES re-simulation by {disc:.3g} x its target (heading "
                       f"{verdict['delta_psi']:.3g} rad, rate {verdict['delta_r']:.3g} rad/s)")

    # active bounds: a <= 0, b <= 0 (k > 0 cannot bind at a finite alpha)
    scaled = theta / nlp.S
    active = [(i, nm) for i, nm in ((0, "a <= 0"), (1, "b <= 0")) if scaled[i] > -_AT_BOUND]
    unconstrained = None
    if active and converged:
        lb2, ub2 = lb.copy(), ub.copy()
        for i, _ in active:
            ub2[i] = np.inf
        z2, st2, its2 = nlp.solve(z, w, lb2, ub2, max(float(nlp.objective(z, [w, 1.0])),
                                                      1e-300))
        iterations += its2
        th2, X2 = nlp.unpack(z2)
        info["unconstrained"] = {"status": st2, "a": float(th2[0]), "b": float(th2[1]),
                                 "alpha": float(1.0 / th2[2]) if th2[2] > 0 else math.inf}
        if ipopt_converged(st2) and th2[2] > 0.0:
            x0u = [X2[:, off] for off in np.cumsum([0] + [g.nodes for g in nlp.grids[:-1]])]
            Jpu, Jru = _jacobian(nlp.grids, nsub, th2, x0u, sign)
            try:
                covu, _, _ = _covariance(Jpu, Jru, ssr_psi, ssr_r, w)
                seu = np.sqrt(np.maximum(np.diag(covu)[:3], 0.0))
            except DivergenceError:
                seu = None
                reasons.append(f"the bounds {', '.join(nm for _, nm in active)} are active "
                               "and the fit with them released has no determined standard "
                               "errors (its Jacobian is not finite)")
            unconstrained = Coefficients(float(th2[0]), float(th2[1]), float(1.0 / th2[2]))
            for i, nm in active if seu is not None else ():
                sym = PARAMETERS[i]
                val = float(th2[i])
                if val > 2.0 * seu[i] and val > _AT_BOUND * nlp.S[i]:
                    reasons.append(
                        f"the bound {nm} binds: released, the fit gives {sym} = {val:.6g} "
                        f"(+- {seu[i]:.3g}, anti-damping), so the model structure does not fit "
                        f"the data (coupled or unstable dynamics, actuator lag, or a wrong "
                        f"input sign)")
                else:
                    notes.append(f"{sym} is at its bound 0 (released: {sym} = {val:.3g} "
                                 f"+- {seu[i]:.2g}, consistent with 0)")
        else:
            reasons.append(f"the bounds {', '.join(nm for _, nm in active)} are active and "
                           f"the fit with them released did not converge ({st2})")

    if scaled[2] < _AT_BOUND:
        reasons.append(f"alpha = {coef.alpha:.6g} is at its bound (k = 1/alpha = 0): the fitted "
                       "model ignores the input, so the data do not fit the model structure "
                       f"(or the input sign {int(sign):+d} is wrong: try input_sign="
                       f"{-int(sign)})")
    # identifiability
    tau = 1.0 / (abs(coef.b) + 2.0 * abs(coef.a) * R)
    longest = max(float(d.t[-1]) for d in data)
    if longest < tau:
        reasons.append(f"the longest log ({longest:.3g} s) is shorter than the fitted time "
                       f"constant ({tau:.3g} s): the damping cannot be told from the inertia")
    rse_alpha = se.alpha / coef.alpha
    g = np.array([R * R, R])   # damping |a| R^2 + |b| R at the largest rate
    damp = abs(coef.a) * R * R + abs(coef.b) * R
    se_damp = math.sqrt(max(float(g @ cov[:2, :2] @ g), 0.0))
    rse_damp = se_damp / damp if damp > 0.0 else math.inf
    info.update(relative_stderr_alpha=rse_alpha, relative_stderr_damping=rse_damp)
    if not rse_alpha <= max_rse:
        reasons.append(f"alpha is poorly determined (relative standard error {rse_alpha:.3g} "
                       f"> {max_rse:g})")
    if not rse_damp <= max_rse:
        reasons.append(f"the damping is poorly determined (relative standard error "
                       f"{rse_damp:.3g} at the largest logged rate > {max_rse:g})")

    model = YawModel.from_coefficients(coef.a, coef.b, coef.alpha, bm[0], bm[1], name=name)
    trs = tuple(FittedTrajectory(model=model, input_sign=tr.input_sign, t_start=tr.t_start,
                                 sample_times=tr.sample_times, u=tr.u, psi=tr.psi, r=tr.r,
                                 name=tr.name) for tr in verdict["trajectories"])
    success = not reasons
    head = (f"output-error fit of {len(data)} log(s), {sum(d.t.size for d in data)} samples: "
            f"a = {coef.a:.6g} +- {se.a:.2g} 1/rad, b = {coef.b:.6g} +- {se.b:.2g} 1/s, "
            f"alpha = {coef.alpha:.6g} +- {se.alpha:.2g}; rms residuals "
            f"{verdict['rms_psi']:.3g} rad, {verdict['rms_r']:.3g} rad/s; CVODES "
            f"re-simulation confirms the NLP to {disc:.2g} x its target")
    if sign < 0:
        notes.append("input sign flipped: the model's input is minus the logged input")
    msg = head
    if notes:
        msg += "; " + "; ".join(notes)
    msg += ("; success" if success else "; NOT a success: " + "; ".join(reasons))
    return IdentificationResult(
        model=model, success=success, status=status, message=msg, method="output-error",
        coefficients=coef, stderr=se, covariance=cov, correlation=corr,
        rms_psi=verdict["rms_psi"], rms_r=verdict["rms_r"],
        residuals=tuple(verdict["residuals"]), trajectories=trs,
        active_bounds=tuple(nm for _, nm in active), unconstrained=unconstrained,
        input_sign=int(sign), input_kind=info["input_kind"], r_weight=float(w),
        time_constant=float(tau), substeps=nsub,
        discretisation_error=disc, iterations=iterations,
        solve_time_s=time.perf_counter() - t_begin, samples=sum(d.t.size for d in data),
        names=tuple(d.name for d in data), info=info)


def _equation_error_result(data, theta, cov_k, sign, bm, name, info, t_begin, max_rse
                           ) -> IdentificationResult:
    reasons = ["equation error is biased by noise on the rate and folds coupling into a "
               "and b: a starting point, not an estimate for planning"]
    a, b, k = (float(x) for x in theta)
    if a > 0.0:
        reasons.append(f"a = {a:.6g} > 0 (anti-damping), clipped to 0 in the model")
    if b > 0.0:
        reasons.append(f"b = {b:.6g} > 0 (anti-damping), clipped to 0 in the model")
    if not k > 0.0:
        reasons.append(f"k = 1/alpha = {k:.6g} is not positive: the input does not move the "
                       "rate")
        k = abs(k) or 1.0
    coef, se, cov, corr = _to_alpha(np.array([a, b, k]), cov_k)
    model = YawModel.from_coefficients(min(a, 0.0), min(b, 0.0), 1.0 / k, bm[0], bm[1],
                                       name=name)
    trs, res = [], []
    for d in data:
        tr = FittedTrajectory.simulate(model, int(sign), d.t, d.u, float(d.psi[0]),
                                       float(d.r[0]), name=d.name)
        trs.append(tr)
        res.append(_residuals(d, tr))
    rms_psi, rms_r = _rms(res)
    msg = (f"equation-error fit: a = {a:.6g}, b = {b:.6g}, alpha = {1.0 / k:.6g}; "
           "NOT a success: " + "; ".join(reasons))
    return IdentificationResult(
        model=model, success=False, status="equation-error", message=msg,
        method="equation-error", coefficients=coef, stderr=se, covariance=cov,
        correlation=corr, rms_psi=rms_psi, rms_r=rms_r, residuals=tuple(res),
        trajectories=tuple(trs),
        input_sign=int(sign), input_kind=info["input_kind"],
        solve_time_s=time.perf_counter() - t_begin,
        samples=sum(d.t.size for d in data), names=tuple(d.name for d in data), info=info)
