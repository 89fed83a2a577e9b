"""The pieces of the output-error engine (:mod:`tot_identify.engine`) and the description of a
model to fit: integrators (fixed-step RK4 for the NLP's per-interval step, CVODES chains for
the independent re-simulation), the Ipopt settings, the noise level and the covariance of
grouped residuals (``docs/identification.md`` sections 2 and 5), and :class:`Parameter`,
:class:`LogData`, :class:`OutputErrorModel`: what a front end hands to
:func:`tot_identify.engine.fit`."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import rk4, rk4t
from tot_closedform.errors import DivergenceError
from tot_numeric.ipopt import validate_ipopt_options

__all__ = ["CvodesChain", "IPOPT_DEFAULTS", "LogData", "OutputErrorModel", "Parameter",
           "covariance_of_groups", "ipopt_settings", "noise_level", "rk4", "rk4t", "run_ipopt",
           "serial_meat"]

IPOPT_DEFAULTS = {"print_level": 0, "sb": "yes", "tol": 1e-12, "constr_viol_tol": 1e-12,
                  "acceptable_tol": 1e-9, "acceptable_constr_viol_tol": 1e-10, "max_iter": 300,
                  "mu_strategy": "adaptive", "bound_relax_factor": 0.0, "mumps_scaling": 8}
"""Ipopt's settings for the output-error NLP (overridden by a front end's ``ipopt_options``)."""

# ---------------------------------------------------------------------------------- pieces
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
    """The fits' Ipopt options: the defaults (``max_iter`` 300 per solve) updated with the
    caller's, which :func:`tot_numeric.ipopt.validate_ipopt_options` checks first (an
    unknown option or a bad value is an :class:`InvalidParameterError` before any NLP is built;
    an ``ipopt.`` prefix is accepted)."""
    user = validate_ipopt_options(ipopt_options)
    out = dict(IPOPT_DEFAULTS)
    out.update({(k[6:] if k.startswith("ipopt.") else k): v for k, v in user.items()})
    return out


def noise_level(t: np.ndarray, x: np.ndarray) -> float:
    """Rough white-noise level of a sampled signal: each interior sample's deviation from the
    straight line through its neighbours (normalised for uneven spacing to the noise's
    standard deviation), robustly by the median; the signal's curvature adds a little."""
    if x.size < 3:
        return 0.0
    lam = (t[2:] - t[1:-1]) / (t[2:] - t[:-2])
    e = x[1:-1] - (lam * x[:-2] + (1.0 - lam) * x[2:])
    e = e / np.sqrt(1.0 + lam**2 + (1.0 - lam) ** 2)
    return float(np.median(np.abs(e)) / 0.6745)


def serial_meat(Js: np.ndarray, e: np.ndarray, starts: Sequence[int]) -> np.ndarray:
    """``sum_k e_k^2 J_k^T J_k`` plus the Bartlett-weighted lagged cross terms of the scores
    ``e_k J_k`` within each log (Newey and West, 1987): the middle of a sandwich covariance
    that stays right when the residuals are correlated in time (a model structure that does
    not fit the vehicle exactly: ``docs/identification.md``, section 5). The bandwidth of each
    log is the first lag at which the residuals' autocorrelation falls below 0.05 (0 for
    white residuals: then this is White's heteroskedasticity-robust middle), at most a tenth
    of the log."""
    S = Js * e[:, None]
    M = S.T @ S
    bounds = [*starts, e.size]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        seg = e[a:b]
        n = seg.size
        if n < 4:
            continue
        c0 = float(seg @ seg)
        if not c0 > 0.0:
            continue
        cap = max(1, n // 10)
        L = 0
        for lag in range(1, cap + 1):
            if float(seg[:-lag] @ seg[lag:]) / c0 < 0.05:
                break
            L = lag
        Sg = S[a:b]
        for lag in range(1, L + 1):
            G = Sg[:-lag].T @ Sg[lag:]
            M += (1.0 - lag / (L + 1.0)) * (G + G.T)
    return M


def covariance_of_groups(groups: Sequence[tuple[np.ndarray, float | None, float]],
                         residuals: Sequence[np.ndarray | None] | None = None,
                         starts: Sequence[int] = (0,)) -> tuple[np.ndarray, float, bool]:
    """Covariance of a weighted least-squares estimate with several residual groups
    ``(J_g, SSR_g, w_g)`` (``docs/identification.md``, section 5): ``H^-1 M H^-1`` with
    ``H = sum w_g J_g^T J_g`` and ``M = sum w_g^2 s_g^2 J_g^T J_g``, each group's variance
    ``s_g^2`` from its own residuals (with the ``n / (n - p)`` correction), or ``1/w_g`` for a
    group of known variance (``SSR_g = None``: a declared prior); this is ``s^2 H^-1``
    when the weights are the inverse variances and stays right when they are not. With
    ``residuals`` (each group's residual per row, the logs starting at the rows ``starts``),
    the middle ``M`` is :func:`serial_meat`'s (corrected by ``n / (n - p)``), robust to
    residuals correlated in time. Computed with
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
    n = sum(J.shape[0] for J, ssr, _ in groups if ssr is not None)
    corr = n / max(n - p, 1)
    if not all(np.all(np.isfinite(J)) and (ssr is None or math.isfinite(ssr))
               for J, ssr, _ in groups):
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
    for g, (J, ssr, w) in enumerate(groups):
        Js = J / D
        e = None if residuals is None or ssr is None else residuals[g]
        if e is not None:
            M += w * w * corr * serial_meat(Js, np.asarray(e, dtype=float), starts)
            continue
        var = 1.0 / w if ssr is None else ssr / J.shape[0] * corr
        M += w * w * var * (Js.T @ Js)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        cov = (Hinv @ M @ Hinv) / np.outer(D, D)
    if not np.all(np.isfinite(cov)):
        raise DivergenceError("the fit diverged: the covariance of the estimate is not finite "
                              "(the standard errors are not determined)")
    return cov, cond, deficient


class CvodesChain:
    """CVODES over a log's sample intervals for ``x' = f(x, u, theta)`` with the input held
    on each interval (the independent re-simulation of a fit): one integrator on the interval's
    time scaled to ``[0, 1]`` (Adams, tolerances 1e-12), chained over the intervals by
    ``mapaccum`` (one call per log); the right-hand side must be smooth inside an interval
    (the kinks of ``|r|`` CVODES resolves by its step control).

    Parameters
    ----------
    rhs : casadi.Function
        ``(x, u, theta) -> x'``, or ``(x, u, theta, s) -> x'`` with ``s`` in ``[0, 1]`` the
        time across the interval (an input that varies along it, e.g. linearly between the
        samples).
    """

    def __init__(self, rhs: ca.Function, rtol: float = 1e-12, atol: float = 1e-12) -> None:
        nx, nu, npar = rhs.size1_in(0), rhs.size1_in(1), rhs.size1_in(2)
        x = ca.SX.sym("x", nx)
        q = ca.SX.sym("q", nu + 1 + npar)
        s = ca.SX.sym("s")
        u, h, th = q[:nu], q[nu], q[nu + 1:]
        f = rhs(x, u, th, s) if rhs.n_in() == 4 else rhs(x, u, th)
        dae = {"x": x, "p": q, "t": s, "ode": h * f}
        self.one = ca.integrator("resimulate", "cvodes", dae, 0.0, [1.0],
                                 {"abstol": atol, "reltol": rtol, "max_num_steps": 200000,
                                  "linear_multistep_method": "adams"})
        self.nu = nu
        self._chains: dict[int, ca.Function] = {}

    def __call__(self, t: np.ndarray, U: np.ndarray, theta: np.ndarray,
                 x0: np.ndarray) -> np.ndarray:
        """The states ``(nx, N)`` at the samples ``t`` under the held inputs ``U``
        (``(nu, N)``, the last column unused) from ``x0``.

        Raises
        ------
        DivergenceError
            When CVODES fails or the state stops being finite."""
        n = t.size - 1
        if n not in self._chains:
            self._chains[n] = self.one.mapaccum("resimulate_chain", n)
        P = np.vstack([np.asarray(U, dtype=float).reshape(self.nu, -1)[:, :n],
                       np.diff(t)[None, :], np.repeat(np.asarray(theta, float)[:, None], n, 1)])
        try:
            X = np.asarray(self._chains[n](x0=np.asarray(x0, dtype=float), p=P)["xf"])
        except RuntimeError as exc:
            raise DivergenceError(f"the re-simulation failed: "
                                  f"{str(exc).splitlines()[-1] if str(exc) else exc!r}"
                                  ) from None
        out = np.hstack([np.asarray(x0, dtype=float).reshape(-1, 1), X])
        if not np.all(np.isfinite(out)):
            raise DivergenceError("the re-simulation is not finite")
        return out


# ---------------------------------------------------------------------------------- the model
@dataclass(frozen=True)
class Parameter:
    """One parameter of a model to fit (physical units).

    Attributes
    ----------
    name : str
        Its name (the key of the result's ``coefficients``).
    start : float
        The first guess (moved 1 % of ``scale`` inside a bound it sits on).
    scale : float
        Its magnitude (``> 0``): the NLP works with ``value / scale``.
    lower, upper : float
        Bounds (``-inf``/``inf`` for none; equal: the parameter held at that value).
    label : str
        The bound in words for messages (``"a <= 0"``).
    """

    name: str
    start: float
    scale: float
    lower: float = -math.inf
    upper: float = math.inf
    label: str = ""


@dataclass(frozen=True, eq=False)
class LogData:
    """One log as the engine sees it.

    Attributes
    ----------
    name : str
        Its name (messages, residuals).
    t : (N,) ndarray
        Sample times (s, from the log's start).
    y : (n_out, N) ndarray
        The measured outputs, in the model's output order (continuous heading).
    u : (n_in, N) ndarray
        The inputs, each held from its sample to the next (the last column is not used).
    t0 : float
        The log's first sample time in its own clock (s).
    """

    name: str
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    t0: float = 0.0

    @property
    def h(self) -> np.ndarray:
        """Sample intervals (s)."""
        return np.diff(self.t)


class OutputErrorModel(ABC):
    """What :func:`fit` needs to know of a model (``docs/identification.md``, section 2).

    Attributes
    ----------
    state_names : tuple of str
        The states of the step function, in order.
    output_names : tuple of str
        The measured outputs.
    output_states : tuple of int
        The state index of each output.
    parameters : tuple of Parameter
        The free parameters.
    """

    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    output_states: tuple[int, ...]
    parameters: tuple[Parameter, ...]
    prior_residuals: tuple[np.ndarray, np.ndarray] | None = None
    """A declared prior ``(mean, sd)`` per parameter (physical units; ``sd = inf`` for none):
    the fit is then maximum a posteriori, the prior entering as residuals of known variance."""
    dependent_initial: tuple[int, ...] = ()
    """State indices of each log's initial state that follow from the others and the
    parameters (:meth:`initial_relation`; an actuator at rest at the log's start): no free
    nuisance parameters of their own."""

    def initial_relation(self) -> ca.Function | None:
        """``h(x0, u0, theta)``: the :attr:`dependent_initial` components of the initial state
        from the rest of it, the first input and the parameters (SX). Default: none."""
        return None

    @abstractmethod
    def step(self, nsub: int) -> ca.Function:
        """``F(x, u, h, theta) -> x_next``: one sample interval of ``h`` s under the held
        input ``u`` with ``nsub`` sub-steps (SX inside; the engine maps it)."""

    @abstractmethod
    def simulate(self, theta: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        """The model with ``theta`` re-simulated over ``log`` from ``x0``, independently of
        the NLP's discretisation (CVODES): the states ``(nx, N)`` at the samples.

        Raises
        ------
        DivergenceError
            When it stops being finite (or the integrator fails)."""

    @abstractmethod
    def state_scales(self, logs: Sequence[LogData]) -> np.ndarray:
        """A magnitude per state (``> 0``) from the logs: the nodes' scaling and the floor of
        the discretisation target."""

    @abstractmethod
    def initial_nodes(self, log: LogData, theta: np.ndarray) -> np.ndarray:
        """The nodes' start ``(nx, N)`` (the measured outputs, the rest guessed)."""

    def kinks(self, log: LogData, X: np.ndarray, band: np.ndarray) -> np.ndarray:
        """The intervals (``N - 1`` booleans) whose right-hand side has a kink, given the
        states ``X`` (``(nx, N)``) and a band per state within which a value counts as 0.
        Default: none."""
        return np.zeros(X.shape[1] - 1, dtype=bool)

    def first_substeps(self, theta: np.ndarray, logs: Sequence[LogData]) -> int:
        """The first sub-step count (before verification refines it). Default 1."""
        return 1

    def initial_bounds(self, logs: Sequence[LogData]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Bounds ``(lower, upper)`` (``(nx,)`` each) on each log's initial state (one pair per
        log; equal bounds fix it): a state no output pins down at the start (an actuator's
        output: free, it would trade a huge start against a vanishing lag). The later nodes
        follow from the dynamics. Default: none."""
        n = len(self.state_names)
        return [(np.full(n, -np.inf), np.full(n, np.inf)) for _ in logs]
