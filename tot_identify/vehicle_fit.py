"""Output-error identification of the coupled vehicle's sway and yaw coefficients from logs.

:func:`fit_vehicle` fits a chosen subset of the hydrodynamic coefficients of
:class:`tot_vehicle.Vehicle` (the sway and yaw damping and rudder terms) to logs of heading,
yaw rate, sway and surge velocity under a logged rudder angle, by multiple shooting with the
ONE dynamics definition of :mod:`tot_vehicle.dynamics` (its parameter vector carries the free
coefficients as NLP variables). See ``docs/identification.md``, section 13, for the NLP, what
is identifiable and why (the rigid-body and added-mass terms are held at the prior's values),
the bounds, the standard errors and what ``success`` means.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import DivergenceError, InvalidParameterError, check_positive
from tot_closedform.trajectory import Phase
from tot_numeric._common import ipopt_converged
from tot_vehicle import Vehicle, VehicleState
from tot_vehicle.dynamics import PARAMETER_NAMES, body_accelerations, coefficients_from_vector

from .fit import (
    _noise_level,
    check_fit_options,
    covariance_of_groups,
    ipopt_settings,
    rk4,
    run_ipopt,
)
from .log import Log
from .trajectory import hold_phases, hold_switch_times, unwrap_heading, within_log

__all__ = ["FITTABLE_COEFFICIENTS", "LINEAR_COEFFICIENTS", "OUTPUTS",
           "QUADRATIC_COEFFICIENTS", "FittedVehicleTrajectory", "VehicleIdentificationResult",
           "VehicleResiduals", "fit_vehicle"]

LINEAR_COEFFICIENTS = ("Y_uv", "Y_ur", "N_uv", "N_ur", "Y_uud", "N_uud")
"""The default free set: the linear sway and yaw damping and the rudder terms."""
QUADRATIC_COEFFICIENTS = ("Y_vv", "Y_rr", "N_vv", "N_rr")
"""The quadratic cross-flow terms, free on request."""
FITTABLE_COEFFICIENTS = LINEAR_COEFFICIENTS + QUADRATIC_COEFFICIENTS
"""Every coefficient :func:`fit_vehicle` can free (the others are held at the prior's)."""
OUTPUTS = ("psi", "r", "v", "surge")
"""The measured outputs, in the order of the residual groups."""

# the sign rules of tot_vehicle.Vehicle's validation: name -> ("<= 0" | ">= 0")
_NONPOSITIVE = ("Y_uv", "Y_vv", "N_rr", "N_ur")
_STATE = ("u", "v", "r", "psi")           # the NLP's state order (tot_vehicle.dynamics)
_OUT_ROW = {"psi": 3, "r": 2, "v": 1, "surge": 0}
_AT_BOUND = 1e-7
_KINK = 8             # the sub-step factor on an interval in which r or v changes sign
_MAX_ROUNDS = 6
_STALLED = ("Search_Direction_Becomes_Too_Small", "Restoration_Failed")
_PRIOR_FACTOR = 10.0  # a fitted coefficient this far from the prior's is worth a warning
_GN_STEP = 0.05       # a stalled solve is an optimum when its Gauss-Newton step is below this
                      # fraction of every standard error


@dataclass(frozen=True, eq=False)
class VehicleResiduals:
    """Measured minus fitted at one log's samples.

    Attributes
    ----------
    name : str
        The log's name.
    t : (N,) ndarray
        Sample times (s, from the log's start).
    psi, r, v, surge : (N,) ndarray
        Heading (rad, continuous), yaw rate (rad/s), sway and surge velocity (m/s) residuals.
    rms : dict of str to float
        Their root mean squares, by :data:`OUTPUTS` name.
    """

    name: str
    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    v: np.ndarray
    surge: np.ndarray
    rms: Mapping[str, float]


@dataclass(frozen=True, eq=False)
class FittedVehicleTrajectory:
    """The fitted vehicle simulated over one log from its fitted initial state under the
    logged rudder angle (zero-order hold): the trajectory interface of ``docs/api.md``, with
    :class:`tot_vehicle.VehicleState` from :meth:`at` (as ``tot_numeric``'s coupled results).

    The states come from :func:`tot_vehicle.simulate` (CVODES, tolerances 1e-12), independent
    of the NLP's discretisation.

    Attributes
    ----------
    simulation : tot_vehicle.Simulation
        The CVODES simulation (exact ``at``).
    t_start : float
        The log's first sample time (s, the log's clock).
    sample_times : (N,) ndarray
        Sample times (s, from the start).
    delta : (N,) ndarray
        The logged rudder angle (rad), held from each sample to the next.
    surge, v, r, psi : (N,) ndarray
        The fitted states at the samples (m/s, m/s, rad/s, rad continuous).
    name : str
        The log's name.
    """

    simulation: Any
    t_start: float
    sample_times: np.ndarray
    delta: np.ndarray
    surge: np.ndarray
    v: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    name: str = ""

    @property
    def vehicle(self) -> Vehicle:
        """The vehicle simulated (the fit, without an actuator: the logged angle is applied)."""
        return self.simulation.vehicle

    @property
    def duration(self) -> float:
        """The log's length (s)."""
        return float(self.sample_times[-1])

    @cached_property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s, from the start) at which the logged rudder angle changes."""
        return hold_switch_times(self.sample_times, self.delta)

    @cached_property
    def phases(self) -> tuple[Phase, ...]:
        """One ``"hold"`` phase per run of constant logged rudder angle (``u`` in rad)."""
        return hold_phases(self.sample_times, self.delta, self.r, self.psi)

    def at(self, t: float | np.ndarray) -> VehicleState:
        """State at time(s) ``t`` (s from the start, within ``[0, duration]``), vectorised,
        exact (CVODES); ``delta`` is the logged rudder angle in force.

        Raises
        ------
        InvalidParameterError
            For a time outside the log (the input is unknown there).
        """
        tq = np.asarray(t, dtype=float)
        return self.simulation.at(within_log(tq.ravel(), self.sample_times).reshape(tq.shape))


@dataclass(frozen=True, eq=False, kw_only=True)
class VehicleIdentificationResult:
    """The fitted coupled vehicle and how well it is determined (``docs/identification.md``,
    section 13).

    Attributes
    ----------
    vehicle : tot_vehicle.Vehicle
        The prior with the fitted coefficients (its actuator, speed and rudder limit kept):
        ready for :func:`tot_numeric.solve_min_time_turn`. The prior itself when the fitted
        numbers are not a valid vehicle (then ``success`` is False).
    prior : tot_vehicle.Vehicle
        The vehicle given (the start, and every coefficient not fitted).
    success : bool
        True only when Ipopt converged, the CVODES re-simulation of ``vehicle`` from each log's
        input confirms the NLP's trajectory (relative to the residuals and the signals), no
        bound is active, the Jacobian has full rank and every relative standard error is at
        most ``max_relative_stderr``.
    status : str
        Ipopt's return status (of the last solve).
    message : str
        What was fitted and checked, and every reason for ``success=False``.
    free : tuple of str
        The fitted coefficients: the order of ``correlation`` and ``covariance``.
    coefficients, stderr : dict of str to float
        Estimates (SI units of :class:`tot_vehicle.Vehicle`) and their Gauss-Newton standard
        errors, by name.
    covariance, correlation : (n, n) ndarray
        Of the free coefficients (``free`` order; the initial states are nuisance parameters).
    rms : dict of str to float
        Root-mean-square residuals over all logs by output: ``psi`` (rad), ``r`` (rad/s),
        ``v``, ``surge`` (m/s).
    rms_psi, rms_r, rms_v : float
        The same, as attributes.
    residuals : tuple of VehicleResiduals
        Per log.
    trajectories : tuple of FittedVehicleTrajectory
        The fitted vehicle re-simulated over each log (``at(t)``).
    active_bounds : tuple of str
        The sign bounds the estimate sits on (each one a reason for ``success=False``).
    weights : dict of str to float
        The weight of each output's squared residuals (its inverse noise variance).
    substeps : int
        RK4 sub-steps per sample interval in the NLP.
    discretisation_error : float
        Largest NLP-vs-CVODES difference at the samples relative to its target (``<= 1``).
    iterations : int
        Ipopt iterations (summed over every solve).
    solve_time_s : float
        Wall time of the fit (s).
    samples : int
        Samples over all logs.
    names : tuple of str
        The logs' names.
    info : dict
        Details: every solve's status, the scales, the Jacobian's condition number.
    """

    vehicle: Vehicle
    prior: Vehicle
    success: bool
    status: str
    message: str
    free: tuple[str, ...]
    coefficients: Mapping[str, float]
    stderr: Mapping[str, float]
    covariance: np.ndarray
    correlation: np.ndarray
    rms: Mapping[str, float]
    residuals: tuple[VehicleResiduals, ...]
    trajectories: tuple[FittedVehicleTrajectory, ...]
    active_bounds: tuple[str, ...] = ()
    weights: Mapping[str, float] = field(default_factory=dict)
    substeps: int = 0
    discretisation_error: float = 0.0
    iterations: int = 0
    solve_time_s: float = 0.0
    samples: int = 0
    names: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def rms_psi(self) -> float:
        """Heading rms residual (rad)."""
        return self.rms.get("psi", 0.0)

    @property
    def rms_r(self) -> float:
        """Yaw-rate rms residual (rad/s)."""
        return self.rms.get("r", 0.0)

    @property
    def rms_v(self) -> float:
        """Sway rms residual (m/s)."""
        return self.rms.get("v", 0.0)

    @property
    def trajectory(self) -> FittedVehicleTrajectory:
        """The first (or only) log's fitted trajectory."""
        return self.trajectories[0]

    def __repr__(self) -> str:
        est = ", ".join(f"{n}={self.coefficients[n]:.6g}+-{self.stderr[n]:.2g}"
                        for n in self.free)
        return (f"VehicleIdentificationResult(success={self.success}, {est}, "
                f"message={self.message!r})")


# ---------------------------------------------------------------------------------- helpers
@dataclass(frozen=True, eq=False)
class _Data:
    name: str
    t: np.ndarray
    y: np.ndarray          # (4, N) measured (surge, v, r, psi continuous): the state order
    delta: np.ndarray
    t0: float = 0.0        # the log's first sample time (its own clock)


def _prepare(logs: Any) -> list[_Data]:
    if isinstance(logs, Log):
        logs = [logs]
    try:
        logs = list(logs)
    except TypeError:
        raise InvalidParameterError("logs", type(logs).__name__,
                                    "a tot_identify.Log or a sequence of them") from None
    if not logs:
        raise InvalidParameterError("logs", 0, "at least one log")
    out = []
    for i, lg in enumerate(logs):
        if not isinstance(lg, Log):
            raise InvalidParameterError(f"logs[{i}]", type(lg).__name__, "a tot_identify.Log "
                                        "(load_log or synthesize_log)")
        src = lg.source or lg.name or f"logs[{i}]"
        name = lg.name or f"log {i + 1}"
        if lg.input_kind != "rudder":
            raise InvalidParameterError(
                "input_kind", lg.input_kind, "'rudder' (a delta [rad] column: the coupled "
                "model's input is the rudder angle)", source=src)
        missing = [c for c in ("v", "surge") if getattr(lg, c) is None]
        if missing:
            raise InvalidParameterError(
                "columns", f"no {' and no '.join(c + ' [m/s]' for c in missing)}",
                "a log with the sway v [m/s] and surge [m/s] columns",
                detail="the coupled fit compares the sway velocity and needs the surge speed; "
                "fit a log without them with fit_yaw_model", source=src)
        bad = np.flatnonzero(~(lg.surge > 0.0))
        if bad.size:
            k = int(bad[0])
            where = f"sample {k}" if lg.lines is None else f"line {lg.lines[k]}"
            raise InvalidParameterError(f"surge at {where}", float(lg.surge[k]),
                                        "> 0 m/s (the model needs way on)", source=src)
        t = lg.t - lg.t[0]
        psi = unwrap_heading(lg.t, lg.psi, lg.r)
        out.append(_Data(name=name, t=t, y=np.vstack([lg.surge, lg.v, lg.r, psi]),
                         delta=np.asarray(lg.u, dtype=float), t0=float(lg.t[0])))
    return out


def _check_free(free: Any, prior: Vehicle) -> tuple[str, ...]:
    if isinstance(free, str):
        free = (free,)
    try:
        names = tuple(free)
    except TypeError:
        raise InvalidParameterError("free", free, f"a sequence of names among "
                                    f"{list(FITTABLE_COEFFICIENTS)}") from None
    if not names:
        raise InvalidParameterError("free", names, "at least one coefficient")
    for n in names:
        if n not in FITTABLE_COEFFICIENTS:
            raise InvalidParameterError("free", n, f"names among {list(FITTABLE_COEFFICIENTS)}",
                                        detail="the rigid-body and added-mass terms are held "
                                        "at the prior's values (docs/identification.md)")
    if len(set(names)) != len(names):
        raise InvalidParameterError("free", names, "each name once")
    return names


def _bounds(names: Sequence[str], prior: Vehicle) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Physical bounds (``tot_vehicle.Vehicle``'s sign rules; ``N_uud`` keeps the prior's
    sign) and their labels."""
    lb = np.full(len(names), -np.inf)
    ub = np.full(len(names), np.inf)
    labels = [""] * len(names)
    for i, n in enumerate(names):
        if n in _NONPOSITIVE:
            ub[i] = 0.0
            labels[i] = f"{n} <= 0"
        elif n == "N_uud":
            if prior.N_uud < 0.0:
                ub[i], labels[i] = 0.0, "N_uud < 0"
            else:
                lb[i], labels[i] = 0.0, "N_uud > 0"
    return lb, ub, labels


def _scales(names: Sequence[str], prior: Vehicle, data: list[_Data]) -> np.ndarray:
    """The magnitude of each free coefficient: the prior's, or (a zero prior) the value whose
    term balances the largest linear term of its equation at the logged extremes."""
    U = max(float(np.max(d.y[0])) for d in data)
    V = max(max(float(np.max(np.abs(d.y[1]))) for d in data), 1e-6 * U)
    R = max(max(float(np.max(np.abs(d.y[2]))) for d in data), 1e-6)
    D = max(float(np.max(np.abs(d.delta))) for d in data)
    regress = {"Y_uv": U * V, "Y_ur": U * R, "N_uv": U * V, "N_ur": U * R, "Y_uud": U * U * D,
               "N_uud": U * U * D, "Y_vv": V * V, "Y_rr": R * R, "N_vv": V * V, "N_rr": R * R}
    force_y = max(abs(prior.Y_uv) * U * V, abs(prior.Y_ur - prior.m) * U * R,
                  abs(prior.Y_uud) * U * U * D)
    force_n = max(abs(prior.N_uv) * U * V, abs(prior.N_ur) * U * R,
                  abs(prior.N_uud) * U * U * D)
    out = []
    for n in names:
        val = abs(getattr(prior, n))
        out.append(val if val > 0.0 else (force_y if n[0] == "Y" else force_n) / regress[n])
    return np.array(out)


def _interval_function(nsub: int, prior_vec: np.ndarray, idx: Sequence[int]) -> ca.Function:
    """``x(h)`` of RK4 with ``nsub`` equal steps under a held rudder ``d`` for the state
    ``(u, v, r, psi)``, the dynamics of :func:`tot_vehicle.dynamics.body_accelerations` with
    the parameter vector of the prior whose entries ``idx`` are the free ``theta``."""
    x = ca.SX.sym("x", 4)
    d = ca.SX.sym("d")
    h = ca.SX.sym("h")
    th = ca.SX.sym("theta", len(idx))
    p: list[Any] = [float(q) for q in prior_vec]
    for j, i in enumerate(idx):
        p[i] = th[j]
    c = coefficients_from_vector(p)

    def f(z: ca.SX) -> ca.SX:
        ud, vd, rd = body_accelerations(z[0], z[1], z[2], d, c)
        return ca.vertcat(ud, vd, rd, z[2])

    return ca.Function("vehicle_rk4_interval", [x, d, h, th], [rk4(f, x, h, nsub)])


class _NLP:
    """Multiple shooting: a node ``(u, v, r, psi)`` (scaled by ``xs``) at every sample of every
    log, the free coefficients scaled by ``S``; continuity defects scaled like the nodes; the
    objective ``fscale * sum_g w_g sum e_g^2 / n`` with the weights ``w_g`` (inverse noise
    variances, NLP parameters)."""

    def __init__(self, data: list[_Data], F: ca.Function, Fk: ca.Function,
                 kinks: list[np.ndarray], S: np.ndarray, xs: np.ndarray,
                 ipopt: dict[str, Any]) -> None:
        self.S, self.xs = S, xs
        nf = S.size
        self.nf = nf
        self.sizes = [d.t.size for d in data]
        N = sum(self.sizes)
        self.N = N
        th_s = ca.MX.sym("theta_s", nf)
        Xs = ca.MX.sym("X_s", 4, N)
        w = ca.MX.sym("w", 4)
        fscale = ca.MX.sym("fscale")
        xscale = ca.DM(xs)
        X = Xs * ca.repmat(xscale, 1, N)
        frm, to, dd, hh = [], [], [], []
        off = 0
        for d in data:
            n = d.t.size
            frm.append(np.arange(off, off + n - 1))
            to.append(np.arange(off + 1, off + n))
            dd.append(d.delta[:-1])
            hh.append(np.diff(d.t))
            off += n
        frm_a = np.concatenate(frm)
        to_a = np.concatenate(to)
        d_a = np.concatenate(dd)
        h_a = np.concatenate(hh)
        k_a = np.concatenate(kinks)
        theta = th_s * ca.DM(S)
        defects = []
        for Fx, sel in ((F, ~k_a), (Fk, k_a)):
            m = int(np.sum(sel))
            if m == 0:
                continue
            xn = Fx.map(m, "serial")(X[:, frm_a[sel].tolist()], ca.DM(d_a[sel]).T,
                                     ca.DM(h_a[sel]).T, ca.repmat(theta, 1, m))
            defects.append((xn - X[:, to_a[sel].tolist()]) / ca.repmat(xscale, 1, m))
        g_def = ca.horzcat(*defects)
        n_int = frm_a.size
        Y = np.hstack([d.y for d in data])
        obj = 0
        for j, out in enumerate(OUTPUTS):
            row = _OUT_ROW[out]
            obj = obj + w[j] * ca.sumsqr(X[row, :] - ca.DM(Y[row]).T)
        obj = fscale * obj / N
        zsym = ca.vertcat(th_s, ca.vec(Xs))
        pars = ca.vertcat(w, fscale)
        self.objective = ca.Function("objective", [zsym, pars], [obj])
        nlp = {"x": zsym, "f": obj, "g": ca.vec(g_def), "p": pars}
        # the constrained Gauss-Newton Hessian: the objective's own (constant, diagonal in the
        # nodes), without the constraints' curvature (docs/identification.md, section 13)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", g_def.numel())
        hess = ca.triu(ca.hessian(lam_f * obj, zsym)[0])
        opts = {"ipopt": ipopt, "print_time": False, "show_eval_warnings": False,
                "hess_lag": ca.Function("gauss_newton", [zsym, pars, lam_f, lam_g], [hess],
                                        ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
        self._nlp, self._opts = nlp, opts
        self._wall = math.inf
        self.solver: Any = None          # created by solve() (with the remaining budget)
        self.n_g = 4 * n_int

    def initial(self, data: list[_Data], theta: np.ndarray) -> np.ndarray:
        """The parameters and the nodes at the measured states."""
        Y = np.hstack([d.y for d in data]) / self.xs[:, None]
        return np.concatenate([theta / self.S, Y.ravel(order="F")])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical ``theta`` and the nodes ``(4, N)``."""
        X = z[self.nf:].reshape(4, self.N, order="F") * self.xs[:, None]
        return z[:self.nf] * self.S, X

    def solve(self, z0: np.ndarray, w: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              f_scale: float, wall: float = math.inf) -> tuple[np.ndarray, str, int]:
        """Solve from ``z0``; Ipopt stops after ``wall`` seconds (its ``max_wall_time``, the
        fit's remaining budget; the solver is re-created when that shrinks by a fifth)."""
        if self.solver is None or wall < 0.8 * self._wall:
            ipopt = dict(self._opts["ipopt"])
            if math.isfinite(wall):
                ipopt["max_wall_time"] = max(float(wall), 1e-3)
            self.solver = ca.nlpsol("vehicle_output_error", "ipopt", self._nlp,
                                    {**self._opts, "ipopt": ipopt})
            self._wall = wall
        nx = self.nf + 4 * self.N
        lbx = np.full(nx, -np.inf)
        ubx = np.full(nx, np.inf)
        lbx[:self.nf], ubx[:self.nf] = lb / self.S, ub / self.S
        sol, status, iters = run_ipopt(self.solver, x0=z0, p=np.append(w, 1.0 / f_scale),
                                       lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        z = np.asarray(sol["x"]).ravel()
        self.violation = float(np.max(np.abs(np.asarray(sol["g"])))) if self.n_g else 0.0
        return z, status, iters

    def stalled(self, status: str) -> bool:
        """Ipopt stopped without its convergence test at a feasible point (defects <= 1e-10 of
        the signals): on a nearly noise-free log the step falls below the rounding of the
        variables. Such a point is accepted only if the Gauss-Newton step there is negligible
        against the standard errors (checked in the result)."""
        return status in _STALLED and self.violation <= 1e-10


def _shooting(F: ca.Function, Fk: ca.Function, d: _Data, kink: np.ndarray, nf: int,
              jacobian: bool = True) -> ca.Function:
    """Single shooting with the NLP's RK4 over one log (``Fk`` on the intervals ``kink``):
    ``(x0, theta) -> (4, N)`` states at the samples (and their Jacobian with respect to
    ``(theta, x0)``)."""
    x0 = ca.MX.sym("x0", 4)
    th = ca.MX.sym("theta", nf)
    h = np.diff(d.t)
    cols = [x0]
    x = x0
    for k in range(h.size):
        x = (Fk if kink[k] else F)(x, float(d.delta[k]), float(h[k]), th)
        cols.append(x)
    sel = ca.horzcat(*cols)
    outs = [sel, ca.jacobian(ca.vec(sel.T), ca.vertcat(th, x0))] if jacobian else [sel]
    return ca.Function("shoot", [x0, th], outs)


def _warnings(data: list[_Data], prior: Vehicle, names: Sequence[str],
              theta: np.ndarray, coefficients: bool = True) -> list[str]:
    """Signs of a unit mistake that the fit itself cannot see (notes, not failures: a gentle
    manoeuvre or a poor prior is legitimate): a logged rudder that never reaches a tenth of
    the prior's ``delta_max`` (radians under a ``[deg]`` header are 1/57 of it), and a fitted
    coefficient more than a factor :data:`_PRIOR_FACTOR` from the prior's (either way; only
    with ``coefficients``: a failed fit's numbers mean nothing)."""
    out = []
    dmax = max(float(np.max(np.abs(d.delta))) for d in data)
    if dmax < 0.1 * prior.delta_max:
        ratio = (f"1/{prior.delta_max / dmax:.3g} of" if dmax > 0.0 else "none of")
        out.append(f"warning: the logged rudder never exceeds {math.degrees(dmax):.3g} deg, "
                   f"{ratio} delta_max = {math.degrees(prior.delta_max):.3g} deg: check the "
                   "delta column's unit")
    for n, val in (zip(names, theta, strict=True) if coefficients else ()):
        ref = float(getattr(prior, n))
        if ref != 0.0 and math.isfinite(val) and val != 0.0:
            f = abs(float(val) / ref)
            if not 1.0 / _PRIOR_FACTOR <= f <= _PRIOR_FACTOR:
                out.append(f"warning: {n} = {float(val):.6g} is {f:.3g} x the prior's "
                           f"{ref:.6g}: check the logs' units and the prior")
    return out


def _fitted_vehicle(prior: Vehicle, names: Sequence[str], theta: np.ndarray, name: str,
                    source: str) -> Vehicle:
    return prior.replace(**{n: float(v) for n, v in zip(names, theta, strict=True)},
                         name=name, source=source)


def _simulate(vehicle: Vehicle, d: _Data, x0: np.ndarray) -> FittedVehicleTrajectory:
    """CVODES (:func:`tot_vehicle.simulate`) over one log's samples under its rudder."""
    plain = vehicle.replace(delta_rate_max=None, T_delta=None,
                            delta_max=max(vehicle.delta_max,
                                          float(np.max(np.abs(d.delta))) * (1.0 + 1e-12)))
    keep = np.concatenate([[0], np.flatnonzero(np.diff(d.delta[:-1]) != 0.0) + 1])
    sched = [(float(d.t[k]), float(d.delta[k])) for k in keep]
    sim = plain.simulate(sched, float(d.t[-1]), x0=[float(q) for q in x0], schedule="times")
    st = sim.at(d.t)
    arr = np.vstack([st.surge, st.v, st.r, st.psi])
    if not np.all(np.isfinite(arr)):
        raise DivergenceError("the re-simulation of the fitted vehicle is not finite")
    return FittedVehicleTrajectory(simulation=sim, t_start=d.t0, sample_times=d.t,
                                   delta=d.delta, surge=arr[0], v=arr[1], r=arr[2],
                                   psi=arr[3], name=d.name)


def _residuals(d: _Data, tr: FittedVehicleTrajectory) -> VehicleResiduals:
    e = {"psi": d.y[3] - tr.psi, "r": d.y[2] - tr.r, "v": d.y[1] - tr.v,
         "surge": d.y[0] - tr.surge}
    return VehicleResiduals(name=d.name, t=d.t, psi=e["psi"], r=e["r"], v=e["v"],
                            surge=e["surge"],
                            rms={k: float(np.sqrt(np.mean(x**2))) for k, x in e.items()})


def _verify(data: list[_Data], nlp: _NLP, theta: np.ndarray, X: np.ndarray, prior: Vehicle,
            names: Sequence[str], targets_floor: np.ndarray) -> dict[str, Any]:
    """Re-simulate the fit by CVODES from each log's fitted initial state; residuals and the
    NLP's discretisation error relative to its target (5 % of each output's rms residual,
    floored at ``accuracy`` times the signal)."""
    try:
        veh = _fitted_vehicle(prior, names, theta, prior.name, prior.source)
    except InvalidParameterError as exc:
        return {"error": f"the fitted coefficients are not a vehicle: {exc}"}
    trs, res = [], []
    off = 0
    dev = np.zeros(4)
    for d in data:
        n = d.t.size
        Xl = X[:, off:off + n]
        off += n
        try:
            tr = _simulate(veh, d, Xl[:, 0])
        except (DivergenceError, InvalidParameterError, RuntimeError) as exc:
            return {"error": f"the CVODES re-simulation failed on {d.name}: {exc}"}
        trs.append(tr)
        sim = np.vstack([tr.surge, tr.v, tr.r, tr.psi])
        dev = np.maximum(dev, np.max(np.abs(sim - Xl), axis=1))
        res.append(_residuals(d, tr))
    rms = _rms(res)
    target = np.maximum(0.05 * np.array([rms["surge"], rms["v"], rms["r"], rms["psi"]]),
                        targets_floor)
    return {"vehicle": veh, "trajectories": trs, "residuals": res, "rms": rms,
            "deviation": dev, "target": target, "disc": float(np.max(dev / target))}


def _rms(res: Sequence[VehicleResiduals]) -> dict[str, float]:
    return {k: float(np.sqrt(np.mean(np.concatenate([getattr(x, k) for x in res]) ** 2)))
            for k in OUTPUTS}


def _choose_substeps(F_of: Any, data: list[_Data], kinks: list[np.ndarray],
                     trs: list[FittedVehicleTrajectory], nsub: int, max_substeps: int,
                     theta: np.ndarray, target: np.ndarray) -> int:
    """The fewest RK4 sub-steps (doubling from ``nsub``) whose single-shooting trajectory at
    ``theta`` stays within ``target`` of the CVODES one over every log."""
    n = nsub
    while n < max_substeps:
        n = min(max_substeps, 2 * n)
        ok = True
        for d, kink, tr in zip(data, kinks, trs, strict=True):
            ref = np.vstack([tr.surge, tr.v, tr.r, tr.psi])
            X = _shooting(F_of(n), F_of(_KINK * n), d, kink, theta.size,
                          jacobian=False)(ref[:, 0], theta)
            if np.any(np.max(np.abs(np.asarray(X) - ref), axis=1) > target):
                ok = False
                break
        if ok:
            return n
    return n


def _crossings(y: np.ndarray, band: np.ndarray) -> np.ndarray:
    """Intervals in which the sway or the rate changes sign or is within ``band`` of 0
    (``v|v|`` and ``r|r|`` have a kink there that costs RK4 its order)."""
    out = np.zeros(y.shape[1] - 1, dtype=bool)
    for i in (1, 2):
        a, b = y[i, :-1], y[i, 1:]
        out |= (a * b < 0.0) | (np.minimum(np.abs(a), np.abs(b)) < band[i])
    return out


def _polish(data: list[_Data], kinks: list[np.ndarray], F: ca.Function, Fk: ca.Function,
            theta: np.ndarray, X: np.ndarray, w: np.ndarray, lb: np.ndarray, ub: np.ndarray,
            max_steps: int = 4) -> tuple[np.ndarray, np.ndarray, int]:
    """Gauss-Newton steps on the NLP's own RK4 residuals by single shooting from each log's
    initial state (after Ipopt stalled near the optimum of a nearly noise-free log): each step
    is kept only if it stays within the bounds ``lb <= theta <= ub`` and lowers the weighted
    sum of squares. Returns ``theta``, the nodes (now exactly continuous) and the number of
    steps kept."""
    nf = theta.size
    shoots = [_shooting(F, Fk, d, k, nf) for d, k in zip(data, kinks, strict=True)]
    offs = np.cumsum([0] + [d.t.size for d in data])
    x0s = [X[:, offs[j]].copy() for j in range(len(data))]
    sw = np.sqrt(np.array([w[OUTPUTS.index(o)] for o in ("surge", "v", "r", "psi")]))

    def evaluate(th, xs0):
        rows, jac, states = [], [], []
        for j, (d, sh) in enumerate(zip(data, shoots, strict=True)):
            Xs, J = (np.asarray(a) for a in sh(xs0[j], th))
            states.append(Xs)
            n = d.t.size
            rows.append(((d.y - Xs) * sw[:, None]).ravel())   # state-major, like vec(X^T)
            full = np.zeros((4 * n, nf + 4 * len(data)))
            full[:, :nf] = J[:, :nf]
            full[:, nf + 4 * j:nf + 4 * j + 4] = J[:, nf:]
            jac.append(full * np.repeat(sw, n)[:, None])
        return np.concatenate(rows), np.vstack(jac), states

    e, J, states = evaluate(theta, x0s)
    kept = 0
    for _ in range(max_steps):
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(e))):
            break             # a run-away start: nothing to polish (the result says why)
        try:
            step = np.linalg.lstsq(J, e, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
        th_new = theta + step[:nf]
        if np.any(th_new < lb) or np.any(th_new > ub):
            break
        x_new = [x0s[j] + step[nf + 4 * j:nf + 4 * j + 4] for j in range(len(data))]
        e_new, J_new, st_new = evaluate(th_new, x_new)
        if not (np.all(np.isfinite(e_new)) and e_new @ e_new < e @ e):
            break
        theta, x0s, e, J, states = th_new, x_new, e_new, J_new, st_new
        kept += 1
    return theta, np.hstack(states), kept


# ---------------------------------------------------------------------------------- the fit
def fit_vehicle(logs: Any, vehicle: Vehicle, *, free: Sequence[str] = LINEAR_COEFFICIENTS,
                name: str | None = None, accuracy: float = 1e-8, max_substeps: int = 64,
                max_relative_stderr: float = 0.3, max_wall_time: float = 120.0,
                ipopt_options: dict[str, Any] | None = None) -> VehicleIdentificationResult:
    """Fit the coupled model's sway and yaw coefficients ``free`` to logs by output error.

    The model is :mod:`tot_vehicle.dynamics` with every coefficient not in ``free`` held at
    ``vehicle``'s value; the state ``(u, v, r, psi)`` is simulated from the logged rudder angle
    (held between samples) and the weighted squared errors of the heading, yaw rate, sway and
    surge velocity are minimised over the free coefficients and each log's initial state, by
    multiple shooting (``docs/identification.md``, section 13).

    Parameters
    ----------
    logs : Log or sequence of Log
        Rudder-input logs (``delta`` column, rad) with the ``v [m/s]`` and ``surge [m/s]``
        columns (:func:`load_log`, or :func:`synthesize_log` of a :class:`tot_vehicle.Vehicle`).
        Several logs share the coefficients, each has its own initial state. The logged angle
        is taken as the rudder angle applied (log the actual angle when the fin lags).
    vehicle : tot_vehicle.Vehicle
        The prior: the start of the fit, and the value of every coefficient not fitted (the
        rigid-body and added-mass terms: from ``v, r`` data only ``M^-1 D`` and ``M^-1 B`` are
        identifiable, so ``M`` must be known). Its speed, rudder limit and actuator are kept.
    free : sequence of str
        The coefficients to fit, among :data:`FITTABLE_COEFFICIENTS`; default
        :data:`LINEAR_COEFFICIENTS` (``Y_uv, Y_ur, N_uv, N_ur, Y_uud, N_uud``).
    name : str, optional
        The fitted vehicle's name (default the prior's with ``"-identified"``).
    accuracy : float
        Floor of the NLP discretisation's error target relative to each logged signal's
        magnitude (the target is otherwise 5 % of the rms residuals).
    max_substeps : int
        Largest RK4 sub-step count per sample interval.
    max_relative_stderr : float
        ``success`` needs every free coefficient's relative standard error below this.
    max_wall_time : float
        The fit's time budget (s, > 0): each Ipopt solve is stopped when the budget is spent
        (Ipopt's ``max_wall_time``) and no further solve (re-weighting, re-solve, sub-step
        refinement) starts after it; the result is then ``success=False`` and says so. The
        rounds are capped as well (at most 6 solves, 4 Gauss-Newton polish steps, sub-steps
        doubled up to ``max_substeps``), and each solve at Ipopt's ``max_iter`` (300 unless
        ``ipopt_options`` says otherwise): the fit ends within about the budget plus the
        final covariance (``docs/identification.md``, section 13).
    ipopt_options : dict, optional
        Ipopt options overriding the defaults (checked by
        :func:`tot_numeric._common.validate_ipopt_options` before any NLP is built).

    Returns
    -------
    VehicleIdentificationResult

    Raises
    ------
    InvalidParameterError
        An unknown or repeated name in ``free``; a log that is not a rudder log, lacks the
        ``v``/``surge`` columns or has a surge speed ``<= 0`` (naming the log's file); bad
        options.
    """
    t_begin = time.perf_counter()
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", type(vehicle).__name__, "a tot_vehicle.Vehicle")
    names = _check_free(free, vehicle)
    accuracy, max_relative_stderr = check_fit_options(accuracy, max_substeps,
                                                      max_relative_stderr)
    max_wall_time = check_positive("max_wall_time", max_wall_time, "s")
    ipopt = ipopt_settings(ipopt_options)
    data = _prepare(logs)
    name = f"{vehicle.name or 'vehicle'}-identified" if name is None else str(name)

    idx = [PARAMETER_NAMES.index(n) for n in names]
    prior_vec = vehicle.parameter_vector()
    S = _scales(names, vehicle, data)
    lb, ub, labels = _bounds(names, vehicle)
    theta0 = np.array([getattr(vehicle, n) for n in names], dtype=float)
    # a prior on a bound starts 1 % of the scale inside it
    theta0 = np.minimum(np.maximum(theta0, lb + 0.01 * S * np.isfinite(lb)),
                        ub - 0.01 * S * np.isfinite(ub))
    # state scales: the largest surge, sway, rate, the heading range
    mag = np.array([max(float(np.max(np.abs(d.y[i]))) for d in data) for i in range(3)])
    Ps = max(max(float(np.ptp(d.y[3])) for d in data), 1e-6)
    xs = np.array([mag[0], max(mag[1], 1e-6 * mag[0]), max(mag[2], 1e-6), Ps])
    floor = accuracy * xs
    noise = np.array([max(max(_noise_level(d.t, d.y[i]) for d in data), floor[i])
                      for i in range(4)])      # state order
    w_state = 1.0 / noise**2
    # the fastest time constant of the prior at the logged extremes: the first sub-step
    m11, m12, m21, m22 = vehicle.mass_matrix.ravel()
    lam = np.abs(np.linalg.eigvals(np.linalg.solve(vehicle.mass_matrix,
                                                   vehicle.linear_sway_yaw())))
    rate = max(float(np.max(lam)) * mag[0] / vehicle.U0,
               2.0 * abs(vehicle.Y_vv) * mag[1] / m11, 2.0 * abs(vehicle.N_rr) * mag[2] / m22,
               2.0 * abs(vehicle.X_uu) * mag[0] / (vehicle.m - vehicle.X_udot))
    hmax = max(float(np.max(np.diff(d.t))) for d in data)
    nsub = int(min(max_substeps, max(1, math.ceil(4.0 * hmax * rate))))
    info: dict[str, Any] = {"scales": dict(zip(names, S.tolist(), strict=True)),
                            "state_scales": dict(zip(_STATE, xs.tolist(), strict=True)),
                            "noise_estimates": dict(zip(_STATE, noise.tolist(), strict=True))}

    functions: dict[int, ca.Function] = {}

    def F_of(n: int) -> ca.Function:
        if n not in functions:
            functions[n] = _interval_function(n, prior_vec, idx)
        return functions[n]

    def wvec(ws: np.ndarray) -> np.ndarray:   # state-order weights -> OUTPUTS order
        return np.array([ws[_OUT_ROW[o]] for o in OUTPUTS])

    solves: list[dict[str, Any]] = []
    iterations = 0
    nlp: _NLP | None = None
    nlp_key: tuple = ()
    kinks = [_crossings(d.y, 2.0 * noise) for d in data]
    z: np.ndarray | None = None
    status = "not solved"
    verdict: dict[str, Any] = {}
    reweight = True
    retried = False
    deadline = t_begin + max_wall_time
    out_of_time = False
    for _round in range(_MAX_ROUNDS):
        if time.perf_counter() >= deadline:
            out_of_time = True    # a refinement was still due: the estimate is unfinished
            break
        key = (nsub, tuple(k.tobytes() for k in kinks))
        if nlp is None or nlp_key != key:
            new = _NLP(data, F_of(nsub), F_of(_KINK * nsub), kinks, S, xs, ipopt)
            z = new.initial(data, theta0) if nlp is None else z
            nlp, nlp_key = new, key
        # the objective scaled by its expected value at the optimum (each output's mean
        # squared residual over its noise variance is ~1), a re-solve by its value at the start
        # (the previous optimum): Ipopt's tests are absolute
        f_here = float(nlp.objective(z, np.append(wvec(w_state), 1.0)))
        f_scale = max(4.0 if _round == 0 else f_here, 1e-12)
        z, status, its = nlp.solve(z, wvec(w_state), lb, ub, f_scale,
                                   wall=deadline - time.perf_counter())
        out_of_time = status == "Maximum_WallTime_Exceeded"
        iterations += its
        solves.append({"status": status, "iterations": its, "substeps": nsub,
                       "weights": wvec(w_state).tolist()})
        theta, X = nlp.unpack(z)
        verdict = _verify(data, nlp, theta, X, vehicle, names, floor)
        if verdict.get("error"):
            break
        again = False
        if not (ipopt_converged(status) or nlp.stalled(status)):
            # once: re-solve from here, scaled by the objective here (a start far from the
            # optimum of a nearly noise-free log leaves Ipopt badly scaled at its end)
            if retried:
                break
            retried = again = True
        if reweight:
            reweight = False
            rms = verdict["rms"]
            sd = np.maximum(np.array([rms["surge"], rms["v"], rms["r"], rms["psi"]]), floor)
            w_new = 1.0 / sd**2
            if np.any(np.abs(np.log(w_new / w_state)) > math.log(1.5)):
                w_state = w_new
                again = True
        new_kinks = [k | _crossings(np.vstack([tr.surge, tr.v, tr.r, tr.psi]), np.zeros(4))
                     for k, tr in zip(kinks, verdict["trajectories"], strict=True)]
        if any(np.any(a != b) for a, b in zip(new_kinks, kinks, strict=True)):
            kinks = new_kinks
            again = True
        if verdict["disc"] > 1.0 and nsub < max_substeps:
            nsub = _choose_substeps(F_of, data, kinks, verdict["trajectories"], nsub,
                                    max_substeps, theta, verdict["target"])
            again = True
        if not again:
            break
    if (nlp is not None and not verdict.get("error") and nlp.stalled(status)
            and not ipopt_converged(status)):
        theta, X = nlp.unpack(z)
        theta_p, X_p, kept = _polish(data, kinks, F_of(nsub), F_of(_KINK * nsub), theta, X,
                                     wvec(w_state), lb, ub)
        if kept:
            z = np.concatenate([theta_p / S, (X_p / xs[:, None]).ravel(order="F")])
            nlp.violation = 0.0
            verdict = _verify(data, nlp, theta_p, X_p, vehicle, names, floor)
        info["gauss_newton_polish_steps"] = kept
    info["solves"] = solves
    if out_of_time:
        info["out_of_time"] = max_wall_time
    info["kink_intervals"] = int(sum(int(k.sum()) for k in kinks))
    return _assemble(data, nlp, z, status, verdict, vehicle, names, labels, S, F_of, kinks,
                     nsub, wvec(w_state), iterations, t_begin, name, max_relative_stderr, info)


def _assemble(data, nlp, z, status, verdict, prior, names, labels, S, F_of, kinks, nsub, w,
              iterations, t_begin, name, max_rse, info) -> VehicleIdentificationResult:
    theta, X = nlp.unpack(z)
    nf = len(names)
    reasons: list[str] = []
    notes: list[str] = []
    converged = ipopt_converged(status)
    stalled = not converged and nlp.stalled(status)
    if not (converged or stalled):
        reasons.append(f"Ipopt did not converge ({status})")
    if "out_of_time" in info:
        reasons.append(f"the fit's time budget (max_wall_time = {info['out_of_time']:g} s) "
                       "ran out before it finished: the estimate is unfinished")
    src = (f"tot_identify.fit_vehicle: output-error fit of {', '.join(names)} to "
           f"{', '.join(d.name for d in data)}; every other coefficient from the prior "
           f"{prior.name or 'vehicle'} ({' '.join(prior.source.split())[:200]})")
    common = dict(prior=prior, status=status, free=tuple(names),
                  weights=dict(zip(OUTPUTS, w.tolist(), strict=True)), substeps=nsub,
                  samples=sum(d.t.size for d in data), names=tuple(d.name for d in data),
                  info=info)

    def failed(extra: str) -> VehicleIdentificationResult:
        """A fit whose standard errors are not determined: ``nan`` (never 0), the reasons
        in the message, the prior as the vehicle."""
        reasons.append(extra)
        undetermined = dict.fromkeys(names, math.nan)
        return VehicleIdentificationResult(
            vehicle=prior, success=False,
            message=("NOT a success: " + "; ".join(reasons)
                     + "; the standard errors are not determined (nan)"
                     + "".join("; " + w for w in _warnings(data, prior, names, theta, False))),
            coefficients=dict(zip(names, theta.tolist(), strict=True)), stderr=undetermined,
            covariance=np.full((nf, nf), math.nan), correlation=np.full((nf, nf), math.nan),
            rms=verdict.get("rms", {}), residuals=tuple(verdict.get("residuals", ())),
            trajectories=tuple(verdict.get("trajectories", ())), iterations=iterations,
            solve_time_s=time.perf_counter() - t_begin, **common)

    if verdict.get("error"):
        return failed(verdict["error"])
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(X))):
        return failed("the fit diverged: the NLP's estimate is not finite")
    scaled = theta / S
    lb, ub, _ = _bounds(names, prior)
    active = [labels[i] for i in range(nf)
              if (np.isfinite(ub[i]) and scaled[i] > ub[i] / S[i] - _AT_BOUND)
              or (np.isfinite(lb[i]) and scaled[i] < lb[i] / S[i] + _AT_BOUND)]
    for lab in active:
        reasons.append(f"the bound {lab} is active: the data want the other sign (or no such "
                       "term), so the model with the prior's fixed terms does not fit the "
                       "data (wrong mass or added-mass terms, unmodelled dynamics such as fin "
                       "lag, or too little excitation)")
    # Gauss-Newton covariance from single shooting with the NLP's RK4 at the estimate
    F, Fk = F_of(nsub), F_of(_KINK * nsub)
    blocks = {o: [] for o in OUTPUTS}
    rk4_res = {o: [] for o in OUTPUTS}
    n_logs = len(data)
    for j, (d, tr) in enumerate(zip(data, verdict["trajectories"], strict=True)):
        x0 = np.array([tr.surge[0], tr.v[0], tr.r[0], tr.psi[0]])
        Xr, Jv = _shooting(F, Fk, d, kinks[j], nf)(x0, theta)
        Xr, Jv = np.asarray(Xr), np.asarray(Jv)
        n = d.t.size
        full = np.zeros((4 * n, nf + 4 * n_logs))
        full[:, :nf] = Jv[:, :nf]
        full[:, nf + 4 * j:nf + 4 * j + 4] = Jv[:, nf:]
        for o in OUTPUTS:
            r0 = _OUT_ROW[o] * n
            blocks[o].append(full[r0:r0 + n])
            rk4_res[o].append(d.y[_OUT_ROW[o]] - Xr[_OUT_ROW[o]])
    res = verdict["residuals"]
    groups = [(np.vstack(blocks[o]), float(sum(np.sum(getattr(x, o) ** 2) for x in res)),
               float(w[k])) for k, o in enumerate(OUTPUTS)]
    try:
        cov_full, cond, deficient = covariance_of_groups(groups)
    except DivergenceError as exc:
        return failed(str(exc))
    cov = cov_full[:nf, :nf]
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(np.outer(se, se) > 0.0, cov / np.outer(se, se), 0.0)
    np.fill_diagonal(corr, 1.0)
    info["jacobian_condition"] = cond
    if deficient:
        reasons.append(f"the coefficients are not identifiable from these logs (the scaled "
                       f"Gauss-Newton Jacobian has condition number {cond:.3g})")
    # the Gauss-Newton step at the estimate of the problem Ipopt solved (the NLP's RK4 by
    # single shooting from the fitted initial states): ~0 at its optimum
    Jw = np.vstack([math.sqrt(wg) * J for J, _, wg in groups])
    ew = np.concatenate([math.sqrt(float(w[k])) * np.concatenate(rk4_res[o])
                         for k, o in enumerate(OUTPUTS)])
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            step = np.linalg.lstsq(Jw, ew, rcond=None)[0][:nf]
    except np.linalg.LinAlgError as exc:
        return failed(f"the fit diverged: the Gauss-Newton step failed ({exc})")
    if deficient:
        # the pseudo-inverse drops the undetermined directions: its numbers are no errors
        se = np.full(nf, math.nan)
        corr = np.full((nf, nf), math.nan)
        reasons.append("the standard errors are not determined (nan)")
    with np.errstate(invalid="ignore"):
        gn = float(np.max(np.abs(step) / np.maximum(se, 1e-300)))
    if not (math.isfinite(gn) or deficient):
        return failed("the fit diverged: the Gauss-Newton step at the estimate is not finite")
    info["gauss_newton_step_over_stderr"] = gn
    if deficient:
        pass                  # no step test without standard errors (already a failure)
    elif stalled:
        if gn <= _GN_STEP:
            kept = info.get("gauss_newton_polish_steps", 0)
            notes.append(f"Ipopt stopped with {status} at a feasible point"
                         + (f", polished by {kept} Gauss-Newton step(s)" if kept else "")
                         + f"; the Gauss-Newton step there is {gn:.2g} x the standard errors: "
                         "accepted as the optimum")
        else:
            reasons.append(f"Ipopt stopped with {status} and the Gauss-Newton step there is "
                           f"{gn:.3g} x the standard errors (not an optimum)")
    elif gn > _GN_STEP:
        reasons.append(f"the Gauss-Newton step at the estimate is {gn:.3g} x the standard "
                       "errors: not a stationary point of the CVODES residuals")
    rse = se / np.maximum(np.abs(theta), 1e-300)
    for i, n in enumerate(names):
        if not deficient and not rse[i] <= max_rse:
            reasons.append(f"{n} is poorly determined (relative standard error {rse[i]:.3g} "
                           f"> {max_rse:g})")
    disc = float(verdict["disc"])
    if disc > 1.0:
        dev = verdict["deviation"]
        reasons.append(f"the NLP's RK4 discretisation ({nsub} sub-steps) differs from the "
                       f"CVODES re-simulation by {disc:.3g} x its target (surge {dev[0]:.3g} "
                       f"m/s, sway {dev[1]:.3g} m/s, rate {dev[2]:.3g} rad/s, heading "
                       f"{dev[3]:.3g} rad)")
    veh = _fitted_vehicle(prior, names, theta, name, src)
    trs = verdict["trajectories"]
    rms = verdict["rms"]
    success = not reasons
    est = ", ".join(f"{n} = {theta[i]:.6g} +- {se[i]:.2g}" for i, n in enumerate(names))
    big = [(names[i], names[j], corr[i, j]) for i in range(nf) for j in range(i + 1, nf)
           if abs(corr[i, j]) > 0.95]
    msg = (f"output-error fit of the coupled vehicle to {len(data)} log(s), "
           f"{sum(d.t.size for d in data)} samples: {est}; rms residuals {rms['psi']:.3g} rad, "
           f"{rms['r']:.3g} rad/s, v {rms['v']:.3g} m/s, surge {rms['surge']:.3g} m/s; CVODES "
           f"re-simulation confirms the NLP to {disc:.2g} x its target")
    if big:
        msg += "; strongly correlated: " + ", ".join(f"{a}/{b} {c:+.3f}" for a, b, c in big)
    notes += _warnings(data, prior, names, theta)
    if notes:
        msg += "; " + "; ".join(notes)
    if prior.has_rudder_state:
        msg += ("; the prior's actuator is kept in the fitted vehicle but not used in the fit "
                "(the logged angle is taken as the applied one)")
    msg += ("; success" if success else "; NOT a success: " + "; ".join(reasons))
    return VehicleIdentificationResult(
        vehicle=veh, success=success, message=msg,
        coefficients=dict(zip(names, theta.tolist(), strict=True)),
        stderr=dict(zip(names, se.tolist(), strict=True)), covariance=cov, correlation=corr,
        rms=rms, residuals=tuple(res), trajectories=tuple(trs), active_bounds=tuple(active),
        discretisation_error=disc, iterations=iterations,
        solve_time_s=time.perf_counter() - t_begin, **common)
