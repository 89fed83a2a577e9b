"""Output-error identification of the yaw model ``r' = a r|r| + b r + u/alpha`` and of its
actuator from logs: :func:`fit_yaw_model` and :func:`fit_logs`, front ends of the engine of
:mod:`tot_identify.engine` (``docs/identification.md``).

The model's input is ``u = sign x y`` with ``y`` the actuator's output: the logged command
itself (an ideal actuator), the command through a first-order lag fitted with the rest (from a
command-only log), or the logged actual rudder angle (a ``delta_actual`` column: then the lag
and the rate limit of the actuator are fitted from the command and the actual angle, and the
yaw model from the actual angle).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.actuator import Actuator
from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
)
from tot_closedform.model import YawModel

from . import engine
from .delay import (
    delayed_grid,
    delayed_log,
    initial_shift,
    split_step,
    window_of,
    window_search,
)
from .engine import CvodesChain, LogData, OutputErrorModel, Parameter, rk4t
from .log import Log, validate_arrays
from .result import IdentificationResult, LogResiduals, frozen_mapping
from .trajectory import FittedTrajectory, unwrap_heading

__all__ = ["IdentificationResult", "LogResiduals", "PARAMETERS", "fit_logs", "fit_yaw_model"]

PARAMETERS = ("a", "b", "alpha")
"""The yaw model's coefficients, first in :attr:`IdentificationResult.parameters`; a fitted lag
adds ``"time_constant"`` (s)."""

METHODS = ("output-error", "equation-error")
ACTUATOR_CHOICES = ("auto", "ideal", "lag")
_MISFIT = 3.0
"""Heading residuals (rms) above this multiple of the logged noise: the model structure does not
fit the data, and no F test of an added actuator term is valid."""
_AT_NOISE = 1.5
_NO_SEARCH = 10.0
"""Heading residuals of the lag fit above this multiple of the logged noise: no rate limit is
sought (measured: 11-52 x on the coupled REMUS and NPS AUV behind every fin, where a rate
limit never brought them within 3 x; 2.4-5.4 x on a yaw model behind rate limits of 1-3 s per
full swing, which the search recovers)."""
_DEG_LIKE = math.pi / 2   # a rudder angle beyond 90 deg is no rudder angle in radians


# ---------------------------------------------------------------------------------- the model
class _YawModel(OutputErrorModel):
    """``psi' = r``, ``r' = a r|r| + b r + k u`` with ``theta = (a, b, k[, T])``, ``k =
    1/alpha``. Inputs per interval ``(c_k, c_k+1)``: the model's input ``u = sign c`` held
    (ZOH, an ideal actuator), through a lag ``T`` (then a third state, the applied input ``y``),
    or linear between the samples (FOH, a logged actual angle)."""

    def __init__(self, parameters: tuple[Parameter, ...], sign: float, lag: bool, foh: bool,
                 scales: np.ndarray, tau0: float, hmax: float, delay: float | None = 0.0,
                 window: int = 0) -> None:
        self.parameters = parameters
        self.sign = sign
        self.lag = lag
        self.foh = foh
        #: a known dead time (s), or None when it is the parameter ``delay``
        self.delay = delay
        self.delayed = delay is None or delay > 0.0
        self.window = window
        self.state_names = ("psi", "r", "y") if lag else ("psi", "r")
        self.dependent_initial = (2,) if lag else ()
        self.output_names = ("psi", "r")
        self.output_states = (0, 1)
        self._scales = scales
        self._tau0, self._hmax = tau0, hmax
        self._chains: dict[Any, CvodesChain] = {}
        names = [q.name for q in parameters]
        self._iT = names.index("time_constant") if "time_constant" in names else None
        #: the rate limit's inverse ``rho = 1/R`` (s/rad) is a parameter (only with the lag)
        self._iR = names.index("rho") if "rho" in names else None
        self._id = names.index("delay") if "delay" in names else None
        self.kink = False       # the dead time settled between two windows (fit_yaw_model)

    def data(self, log: LogData) -> LogData:
        """The engine's log: with a dead time the rows of
        :func:`tot_identify.delay.delayed_rows` and the command itself (the last row)."""
        return delayed_log(log, self.window) if self.delayed else log

    # the step --------------------------------------------------------------------------
    def step(self, nsub: int) -> ca.Function:
        nx = 3 if self.lag else 2
        x = ca.SX.sym("x", nx)
        u = ca.SX.sym("u", 4 if self.delayed else 2)
        h = ca.SX.sym("h")
        th = ca.SX.sym("theta", len(self.parameters))
        a, b, k = th[0], th[1], th[2]
        s = self.sign
        if self.foh:
            def f(tau: Any, z: Any) -> Any:
                c = u[0] + (u[1] - u[0]) * tau / h
                return ca.vertcat(z[1], yaw_acceleration(z[1], k * s * c, a, b, 1.0))

            return ca.Function("yaw_step", [x, u, h, th], [rk4t(f, x, h, nsub)])
        if not self.lag:
            def base(z0: Any, c: Any, tau: Any) -> Any:
                return rk4t(lambda _t, z: ca.vertcat(
                    z[1], yaw_acceleration(z[1], k * s * c, a, b, 1.0)), z0, tau, nsub)
        else:
            # the lag: y(tau) = q + (y0 - q) E(tau), E = exp(-tau/T), exactly; the rate is
            # carried as w = r + k T (y - q), whose derivative f(r) + k q is smooth as T -> 0
            # (docs/identification.md, "The actuator's lag")
            T = th[self._iT]
            Tg = ca.fmax(T, 1e-12)

            def base(z0: Any, c: Any, tau: Any) -> Any:
                q = s * c
                d0 = z0[2] - q
                kTd = k * T * d0

                def fw(t: Any, z: Any) -> Any:
                    r = z[1] - kTd * ca.exp(-t / Tg)
                    return ca.vertcat(z[1], yaw_acceleration(r, k * q, a, b, 1.0))

                zh = rk4t(fw, ca.vertcat(z0[0], z0[1] + kTd), tau, nsub)
                E = ca.exp(-tau / Tg)
                return ca.vertcat(zh[0] - kTd * T * (1.0 - E), zh[1] - kTd * E, q + d0 * E)

            if self._iR is not None:
                # the rate limit: while |q - y| > T R the input ramps at R (y linear in time),
                # then the lag; the interval is split exactly where the ramp ends, so each
                # piece is smooth (docs/identification.md, "The rate limit from the command")
                rho = th[self._iR]
                Rg = 1.0 / ca.fmax(rho, 1e-12)
                lagged = base

                def base(z0: Any, c: Any, tau: Any) -> Any:
                    gap = s * c - z0[2]
                    sg = ca.sign(gap)
                    t1 = ca.fmin(ca.fmax(ca.fabs(gap) * rho - T, 0.0), tau)
                    y0 = z0[2]
                    z1 = rk4t(lambda t, z: ca.vertcat(z[1], yaw_acceleration(
                        z[1], k * (y0 + sg * Rg * t), a, b, 1.0)), z0[:2], t1, nsub)
                    return lagged(ca.vertcat(z1, y0 + sg * Rg * t1), c, tau - t1)
        if self.delayed:
            d = th[self._id] if self.delay is None else self.delay
            xn = split_step(base, x, u, h, d)
        else:
            xn = base(x, u[0], h)
        return ca.Function("yaw_step", [x, u, h, th], [xn])

    # the independent re-simulation --------------------------------------------------------
    def _rhs(self, lag: bool) -> ca.Function:
        """The exact equations for CVODES: ``(x, (c_k, c_k+1), (a, b, k, 1/T), s)``."""
        x = ca.SX.sym("x", 3 if lag else 2)
        u = ca.SX.sym("u", 2)
        th = ca.SX.sym("theta", 4)
        s = ca.SX.sym("s")
        a, b, k = th[0], th[1], th[2]
        c = u[0] + (u[1] - u[0]) * s if self.foh else u[0]
        if not lag:
            xd = ca.vertcat(x[1], yaw_acceleration(x[1], k * self.sign * c, a, b, 1.0))
        else:
            xd = ca.vertcat(x[1], yaw_acceleration(x[1], k * x[2], a, b, 1.0),
                            th[3] * (self.sign * c - x[2]))
        return ca.Function("yaw_rhs", [x, u, th, s], [xd])

    def _rhs_rate(self) -> ca.Function:
        """The exact equations for CVODES behind a rate-limited lag: ``(x, (q_k, y_k, h_k),
        (a, b, k, T, rho), s)`` with the applied input ``y`` the actuator's closed form from
        ``y_k`` under the held ``q_k = sign c_k`` (:func:`tot_identify.actuator_fit.y_after`)."""
        from .actuator_fit import y_after

        x = ca.SX.sym("x", 2)
        u = ca.SX.sym("u", 3)
        th = ca.SX.sym("theta", 5)
        s = ca.SX.sym("s")
        y = y_after(u[1], u[0], s * u[2], th[3], th[4])
        return ca.Function("yaw_rhs_rate", [x, u, th, s],
                           [ca.vertcat(x[1], yaw_acceleration(x[1], th[2] * y, th[0], th[1],
                                                              1.0))])

    def _simulate_rate(self, th: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        from .actuator_fit import held

        q = self.sign * log.u[0]
        h = np.diff(log.t)
        y = held(float(x0[2]), q, h, float(th[self._iT]), float(th[self._iR]))
        if "rate" not in self._chains:
            self._chains["rate"] = CvodesChain(self._rhs_rate())
        U = np.vstack([q, y, np.append(h, h[-1])])
        X = self._chains["rate"](log.t, U, th[[0, 1, 2, self._iT, self._iR]], x0[:2])
        return np.vstack([X, y])

    def simulate(self, theta: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        """CVODES of the exact equations: with a lag the applied input is a state
        (``y' = (sign c - y)/T``), a lag below 1e-9 s is none (``y = sign c``); behind a rate
        limit the applied input is the actuator's closed form (exact); a logged actual angle
        is applied as the line between its samples; a dead time adds each command's delayed
        switch instant to the grid (:func:`tot_identify.delay.delayed_grid`).
        """
        th = np.asarray(theta, dtype=float)
        if self._iR is not None and not self.delayed:
            return self._simulate_rate(th, log, x0)
        T = float(th[self._iT]) if self.lag else 0.0
        lag = T >= 1e-9
        if lag not in self._chains:
            self._chains[lag] = CvodesChain(self._rhs(lag))
        p = np.array([th[0], th[1], th[2], 1.0 / T if lag else 0.0])
        t, U, idx = log.t, log.u, None
        if self.delayed:
            d = float(th[self._id]) if self.delay is None else float(self.delay)
            t, cf, idx = delayed_grid(log.t, log.u[-1], d)
            U = np.vstack([cf, cf])
        if not self.lag or lag:
            X = self._chains[lag](t, U, p, x0)
        else:
            X = self._chains[False](t, U, p, x0[:2])
            y = self.sign * U[0]
            X = np.vstack([X, np.concatenate([[x0[2]], y[:-1]])])
        return X if idx is None else X[:, idx]

    # the rest ---------------------------------------------------------------------------
    def state_scales(self, logs: Sequence[LogData]) -> np.ndarray:
        return self._scales

    def initial_nodes(self, log: LogData, theta: np.ndarray) -> np.ndarray:
        X = log.y.copy()
        if self.lag:   # the applied input: the command held one sample (and the dead time)
            y = self.sign * log.u[1 if self.delayed else 0]
            X = np.vstack([X, np.concatenate([[y[0]], y[:-1]])])
        return X

    def initial_relation(self) -> ca.Function | None:
        """The actuator at rest at the log's start, on the input that holds the initial rate:
        ``y0 = -(a r0|r0| + b r0)/k`` (a free start would trade against a vanishing lag;
        docs/identification.md, "The actuator's lag")."""
        if not self.lag:
            return None
        x = ca.SX.sym("x0", 3)
        u = ca.SX.sym("u0", 4 if self.delayed else 2)
        th = ca.SX.sym("theta", len(self.parameters))
        r = x[1]
        return ca.Function("at_rest", [x, u, th],
                           [-(th[0] * r * ca.fabs(r) + th[1] * r) / ca.fmax(th[2], 1e-300)])

    def kinks(self, log: LogData, X: np.ndarray, band: np.ndarray) -> np.ndarray:
        r = X[1]
        return (r[1:] * r[:-1] < 0.0) | (np.minimum(np.abs(r[1:]), np.abs(r[:-1])) < band[1])

    def first_substeps(self, theta: np.ndarray, logs: Sequence[LogData]) -> int:
        return int(math.ceil(4.0 * self._hmax / self._tau0))


# ---------------------------------------------------------------------------------- helpers
def _equation_error(data: list[LogData], sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Least squares of the integral form ``r[k+1] - r[k] = a I(r|r|) + b I(r) + k u[k] h``
    (trapezoidal integrals of the measured rate): returns ``[a, b, k]`` and their covariance.
    Biased with noisy rates: a starting point, not an estimate (``docs/identification.md``)."""
    rows, rhs = [], []
    for d in data:
        h = d.h
        r = d.y[1]
        q = r * np.abs(r)
        rows.append(np.column_stack([0.5 * h * (q[1:] + q[:-1]), 0.5 * h * (r[1:] + r[:-1]),
                                     sign * d.u[0, :-1] * h]))
        rhs.append(np.diff(r))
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


def _as_logs(t: Any, psi: Any, r: Any, u: Any, names: Sequence[str],
             actual: Any) -> tuple[list[LogData], list[np.ndarray | None]]:
    """The arrays of one or several logs, validated, as engine logs (continuous heading, the
    command as the input) and each log's actual angle (or None)."""
    many = isinstance(t, list | tuple) and len(t) > 0 and np.ndim(t[0]) == 1
    ts, ps, rs, us = ((t, psi, r, u) if many else ([t], [psi], [r], [u]))
    acts = (actual if many else [actual]) if actual is not None else [None] * len(ts)
    if not (len(ts) == len(ps) == len(rs) == len(us) == len(acts)):
        raise InvalidParameterError("logs", (len(ts), len(ps), len(rs), len(us)),
                                    "as many t, psi, r and u arrays")
    if len(ts) == 0:
        raise InvalidParameterError("logs", 0, "at least one log")
    out, actuals = [], []
    for i, arrs in enumerate(zip(ts, ps, rs, us, strict=True)):
        name = names[i] if i < len(names) else f"log {i + 1}"
        tt, pp, rr, uu = validate_arrays(*arrs, source=None,
                                         row_label=f"sample (log {name!r})")
        out.append(LogData(name=name, t=tt - tt[0],
                           y=np.vstack([unwrap_heading(tt, pp, rr), rr]),
                           u=np.vstack([uu, np.append(uu[1:], uu[-1])]), t0=float(tt[0])))
        a = acts[i]
        if a is not None:
            a = np.asarray(a, dtype=float)
            if a.shape != tt.shape or not np.all(np.isfinite(a)):
                raise InvalidParameterError(f"delta_actual (log {name!r})", a.shape,
                                            f"{tt.size} finite values (one per sample)")
        actuals.append(a)
    return out, actuals


def _through(act: Actuator, data: list[LogData], u_min: float, u_max: float
             ) -> tuple[list[LogData], list[np.ndarray], list[float]]:
    """The logs from where a known actuator's response to their command no longer depends on
    its unknown initial angle, and that response (the actual angle): the responses from the
    two extreme initial angles (the command limits through the actuator) are computed, and a
    log starts at the first sample after which they differ by at most 0.1 % of the range.
    Returns ``(logs, angles, seconds dropped per log)``."""
    from .actuator_fit import response

    lo, hi = sorted((float(act.to_input(u_min)), float(act.to_input(u_max))))
    tol = 1e-3 * (hi - lo)
    out, angles, dropped = [], [], []
    for d in data:
        y_lo = response(d.t, d.u[0], act, lo)
        y_hi = response(d.t, d.u[0], act, hi)
        apart = np.nonzero(np.abs(y_hi - y_lo) > tol)[0]
        k = 0 if apart.size == 0 else int(apart[-1]) + 1
        if d.t.size - k < max(10, d.t.size // 2):
            raise InvalidParameterError(
                "actuator", act.describe(),
                "an actuator whose initial angle the log forgets within its first half",
                detail=f"log {d.name!r}: its response to the command still depends on the "
                f"unknown initial angle after {float(d.t[min(k, d.t.size - 1)]):.3g} s of "
                f"{float(d.t[-1]):.3g} s")
        out.append(LogData(name=d.name, t=d.t[k:] - d.t[k], y=d.y[:, k:], u=d.u[:, k:],
                           t0=d.t0 + float(d.t[k])))
        angles.append(0.5 * (y_lo + y_hi)[k:])
        dropped.append(float(d.t[k]))
    return out, angles, dropped


def _bounds_from_log(data: list[LogData], u_max: Any, u_min: Any, input_kind: str
                     ) -> tuple[float, float, list[str]]:
    """The command limits: given (checked against the log: a logged command beyond them is an
    error), or the logged extremes; and the warnings a rudder log's unit deserves."""
    lo = min(float(np.min(d.u[0])) for d in data)
    hi = max(float(np.max(d.u[0])) for d in data)
    notes: list[str] = []
    tol = 1e-9 * max(abs(lo), abs(hi))
    if u_max is None:
        if not hi > 0.0:
            raise InvalidParameterError("u_max", None, "given: the logged command is never "
                                        f"positive (largest {hi!r})")
        u_max = hi
    else:
        u_max = check_finite("u_max", u_max)
        if not u_max > 0.0:
            raise InvalidParameterError("u_max", u_max, "> 0 (in the logged input's units)")
        if hi > u_max + tol:
            raise InvalidParameterError(
                "u_max", u_max, f">= {hi!r}, the largest logged command",
                detail="the log's command goes beyond the limit given: the limit or the "
                "input's unit is wrong (leave u_max out to take it from the log)")
    if u_min is None:
        if not lo < 0.0:
            raise InvalidParameterError("u_min", None, "given: the logged command is never "
                                        f"negative (smallest {lo!r})")
        u_min = lo
    else:
        u_min = check_finite("u_min", u_min)
        if not u_min < 0.0:
            raise InvalidParameterError("u_min", u_min, "< 0 (in the logged input's units)")
        if lo < u_min - tol:
            raise InvalidParameterError(
                "u_min", u_min, f"<= {lo!r}, the smallest logged command",
                detail="the log's command goes beyond the limit given: the limit or the "
                "input's unit is wrong (leave u_min out to take it from the log)")
    if input_kind == "rudder":
        big = max(abs(lo), abs(hi))
        if big > _DEG_LIKE:
            notes.append(f"warning: the logged rudder reaches {big:.4g} rad "
                         f"({math.degrees(big):.4g} deg), beyond 90 deg: it looks like degrees "
                         "under a radian header (check the delta column's unit)")
        span = max(u_max, -u_min)
        if 0.0 < big < 0.1 * span:
            notes.append(f"warning: the logged rudder never exceeds {big:.3g} rad, 1/"
                         f"{span / big:.3g} of its limit {span:.3g} rad: check the delta "
                         "column's unit")
    return float(u_max), float(u_min), notes


# ---------------------------------------------------------------------------------- front end
def fit_logs(logs: Sequence[Log], **options: Any) -> IdentificationResult:
    """:func:`fit_yaw_model` on :class:`~tot_identify.log.Log` records (shared coefficients,
    each log its own initial state). All logs must have the same ``input_kind``; their
    ``delta_actual`` columns (all or none) are used, and the median logged surge speed, when
    logged, is the model's :attr:`~tot_closedform.YawModel.speed`."""
    logs = list(logs)
    if not logs:
        raise InvalidParameterError("logs", 0, "at least one log")
    for i, lg in enumerate(logs):
        if not isinstance(lg, Log):
            raise InvalidParameterError(f"logs[{i}]", type(lg).__name__, "a tot_identify.Log")
    kinds = {lg.input_kind for lg in logs}
    if len(kinds) != 1:
        raise InvalidParameterError("logs", sorted(kinds), "logs with one input kind "
                                    "(all torque or all rudder)")
    has = {lg.delta_actual is not None for lg in logs}
    if len(has) != 1:
        raise InvalidParameterError("logs", "some with a delta_actual column",
                                    "all logs with the actual rudder angle, or none")
    options.setdefault("names", [lg.name or f"log {i + 1}" for i, lg in enumerate(logs)])
    options.setdefault("input_kind", logs[0].input_kind)
    if "speed" not in options:
        surge = [lg.surge for lg in logs if lg.surge is not None]
        options["speed"] = float(np.median(np.concatenate(surge))) if surge else None
    actual = [lg.delta_actual for lg in logs] if has == {True} else None
    return fit_yaw_model([lg.t for lg in logs], [lg.psi for lg in logs],
                         [lg.r for lg in logs], [lg.u for lg in logs],
                         delta_actual=actual, **options)


def fit_yaw_model(t: Any, psi: Any, r: Any, u: Any, *, u_max: float | None = None,
                  u_min: float | None = None, actuator: str = "auto",
                  delay: float | str = 0.0, delta_actual: Any = None, method: str = "output-error",
                  input_sign: int | str = "auto", name: str = "identified",
                  names: Sequence[str] = (), input_kind: str = "",
                  speed: float | None = None, accuracy: float = 1e-9,
                  max_substeps: int = 64, max_relative_stderr: float = 0.3,
                  max_wall_time: float = 120.0,
                  ipopt_options: dict[str, Any] | None = None) -> IdentificationResult:
    """Fit ``r' = a r|r| + b r + u/alpha`` and the actuator to logged manoeuvres by output error.

    Parameters
    ----------
    t, psi, r, u : array_like, or sequences of them (several logs)
        Sample times (s, strictly increasing, possibly uneven), heading (rad, wrapped or
        continuous), yaw rate (rad/s) and the logged command (a torque in N m or a rudder angle
        in rad), each held until the next sample. Several logs share the parameters and have
        their own initial states.
    u_max, u_min : float, optional
        The command limits (``u_min < 0 < u_max``, the logged command's units and sign);
        default: the logged extremes. A logged command beyond a given limit is an error.
    actuator : {"auto", "ideal", "lag"} or Actuator
        ``"lag"`` fits a first-order lag between the command and the model's input with the
        rest (its time constant ``T >= 0``; ``T = 0`` is the answer "no lag"); ``"ideal"``
        takes the command as the input; ``"auto"`` (default) is ``"lag"``. With
        ``delta_actual`` the actuator is fitted from the command and the actual angle
        (lag and rate limit) and the yaw model from the actual angle. A known
        :class:`~tot_closedform.Actuator` (from the command to the actual angle: its sign,
        lag, rate limit and dead time, e.g. ``fit_vehicle(..., actuator="rate").model.actuator``
        of the same logs) is applied: the actual angle at the samples is its response to the
        logged command (exact: the closed form of the lag and the ramp) and the yaw model is
        fitted from that as from a logged angle (the line between samples). Each log's first
        seconds, where the response still depends on the fin's unknown initial angle (by more
        than 0.1 % of the command range between the limits' extremes), are left out
        (``docs/identification.md``, "A known actuator"); its parameters are taken as exact
        (the standard errors are conditional on them).
    delay : float or "fit"
        The dead time between the command and the actuator (s, ``>= 0``; default 0): a known
        value is applied exactly, ``"fit"`` estimates it with the rest (``0`` is the answer
        "no dead time"; docs/identification.md, "The dead time"). Needs near-uniform
        sampling (the fit's switch instants assume the median interval; the CVODES
        re-simulation is exact and says when they do not hold). With ``delta_actual`` the
        actual angle carries the dead time and it is fitted with the actuator.
    delta_actual : array_like, or a sequence of them, optional
        The logged actual rudder angle (rad, same sign convention as the command).
    method : {"output-error", "equation-error"}
        ``"equation-error"`` returns the least-squares start only (biased with noisy rates).
    input_sign : {"auto", 1, -1}
        ``"auto"`` takes the sign of the equation-error input gain: a rudder whose positive
        angle turns the vehicle to negative headings gives -1; the model's input is then minus
        the command (its actuator says so).
    name : str
        The fitted model's name.
    names : sequence of str
        The logs' names (messages, residuals).
    input_kind : {"", "torque", "rudder"}
        What the input is (labels, and the unit warnings of a rudder).
    speed : float, optional
        The surge speed the logs were taken at (m/s): the model's ``speed``.
    accuracy : float
        Floor of the NLP discretisation's error target, relative to the logged heading range
        and largest rate (the target is otherwise 5 % of the rms residuals).
    max_substeps : int
        Largest RK4 sub-step count per sample interval.
    max_relative_stderr : float
        ``success`` needs every parameter determined to this relative standard error
        (``docs/identification.md`` section 7 for the rule of each).
    max_wall_time : float
        The whole call's time budget (s).
    ipopt_options : dict, optional
        Ipopt options overriding the defaults.

    Returns
    -------
    IdentificationResult
        ``model`` a :class:`~tot_closedform.YawModel` with its ``actuator`` (sign, command
        limits, the fitted lag and rate limit) and ``speed``.

    Raises
    ------
    InvalidParameterError
        Bad arrays (too few samples, NaN, non-increasing time, a constant input), bad limits
        (a logged command beyond them) or options, a yaw rate that never moves.
    """
    t_begin = time.perf_counter()
    if method not in METHODS:
        raise InvalidParameterError("method", method, f"one of {METHODS}")
    known_actuator = actuator if isinstance(actuator, Actuator) else None
    if known_actuator is None and actuator not in ACTUATOR_CHOICES:
        raise InvalidParameterError("actuator", actuator,
                                    f"one of {ACTUATOR_CHOICES} or an Actuator")
    if known_actuator is not None and (delta_actual is not None or delay != 0.0):
        raise InvalidParameterError(
            "delta_actual" if delta_actual is not None else "delay",
            "given" if delta_actual is not None else delay,
            "not given with a known actuator (its response is the actual angle, its "
            "own dead time the delay)")
    if not (input_sign == "auto" or (not isinstance(input_sign, bool)
                                     and input_sign in (1, -1))):
        raise InvalidParameterError("input_sign", input_sign, "'auto', 1 or -1")
    if input_kind not in ("", "torque", "rudder"):
        raise InvalidParameterError("input_kind", input_kind, "'', 'torque' or 'rudder'")
    fit_delay = isinstance(delay, str)
    if fit_delay and delay != "fit":
        raise InvalidParameterError("delay", delay, "a dead time >= 0 s or 'fit'")
    if not fit_delay:
        delay = check_finite("delay", delay)
        if not delay >= 0.0:
            raise InvalidParameterError("delay", delay, ">= 0 s, or 'fit'")
    if speed is not None:
        speed = check_finite("speed", speed)
        if not speed > 0.0:
            raise InvalidParameterError("speed", speed, "> 0 m/s, or None if unknown")
    accuracy, max_substeps, max_rse, max_wall_time = engine.check_fit_options(
        accuracy, max_substeps, max_relative_stderr, max_wall_time)
    ipopt = engine.ipopt_settings(ipopt_options)
    data, actuals = _as_logs(t, psi, r, u, list(names), delta_actual)
    R = max(float(np.max(np.abs(d.y[1]))) for d in data)
    if not R > 0.0:
        raise InvalidParameterError("r", 0.0, "a yaw rate that moves",
                                    detail="the logged yaw rate is zero throughout")
    u_max, u_min, notes = _bounds_from_log(data, u_max, u_min, input_kind)
    for n in notes:
        warnings.warn(n.removeprefix("warning: "), UserWarning, stacklevel=2)
    fitted_actuator: dict[str, Any] = {}
    actuator_result = None
    if known_actuator is not None:
        data, actuals, dropped = _through(known_actuator, data, u_min, u_max)
        fitted_actuator = {"sign": float(known_actuator.sign),
                           "time_constant": float(known_actuator.time_constant),
                           "delay": float(known_actuator.delay)}
        if known_actuator.rate_limit is not None:
            fitted_actuator["rate_limit"] = float(known_actuator.rate_limit)
        notes.append(f"actuator given ({known_actuator.describe()}): the actual angle is its "
                     "response to the command, the yaw model fitted from it"
                     + (f"; the first {max(dropped):.3g} s of a log left out (the fin's "
                        "unknown initial angle)" if max(dropped) > 0.0 else ""))
    if actuals[0] is not None and known_actuator is None:
        from .actuator_fit import fit_actuator

        actuator_result = fit_actuator(data, actuals, accuracy=accuracy, max_rse=max_rse,
                                       budget=t_begin + max_wall_time, ipopt=ipopt,
                                       delay=delay)
        fitted_actuator = dict(actuator_result.coefficients)
    if actuals[0] is not None:
        data = [LogData(name=d.name, t=d.t, y=d.y,
                        u=np.vstack([a, np.append(a[1:], a[-1])]), t0=d.t0)
                for d, a in zip(data, actuals, strict=True)]
    theta_ee, cov_ee = _equation_error(data)
    sign = (1.0 if theta_ee[2] >= 0.0 else -1.0) if input_sign == "auto" else float(input_sign)
    hmed = float(np.median(np.concatenate([d.h for d in data])))
    d0 = 0.0
    if actuals[0] is None and (fit_delay or delay > 0.0):
        # the start for a dead time: the equation error of the command shifted by whole samples
        d0 = initial_shift([d.t for d in data], [d.y[1] for d in data],
                           [d.u[0] for d in data], sign,
                           max(float(d.t[-1]) for d in data)) if fit_delay else delay
        j = int(round(d0 / hmed))
        if j > 0:
            shifted = [LogData(name=d.name, t=d.t, y=d.y, u=np.vstack(
                [np.concatenate([np.full(j, d.u[0, 0]), d.u[0]])[: d.t.size]] * 2), t0=d.t0)
                for d in data]
            theta_ee, cov_ee = _equation_error(shifted)
            sign = ((1.0 if theta_ee[2] >= 0.0 else -1.0) if input_sign == "auto"
                    else float(input_sign))
    theta_ee = theta_ee * np.array([1.0, 1.0, sign])
    # the command's sign to the model's input: the fitted one, times the actuator's own
    # (command to actual angle) when the actual angle was logged
    total = sign * (actuator_result.coefficients["sign"] if actuator_result else
                    fitted_actuator.get("sign", 1.0))
    info: dict[str, Any] = {
        "input_kind": input_kind,
        "equation_error": {"a": float(theta_ee[0]), "b": float(theta_ee[1]),
                           "k": float(theta_ee[2]), "stderr_k": float(math.sqrt(cov_ee[2, 2]))}}
    Umax = max(float(np.max(np.abs(d.u[0]))) for d in data)
    longest = max(float(d.t[-1]) for d in data)
    K = abs(theta_ee[2]) if theta_ee[2] != 0.0 else R / (Umax * longest)
    Ps = max(max(float(np.ptp(d.y[0])) for d in data), R * longest * 1e-3, 1e-6)
    S = np.array([K * Umax / R**2, K * Umax / R, K])
    bm = (u_max, u_min) if total > 0 else (-u_min, -u_max)
    ctx = _Context(data=data, sign=total, input_sign=sign, bm=bm, limits=(u_min, u_max), name=name,
                   speed=speed, input_kind=input_kind, R=R, Ps=Ps, max_rse=max_rse,
                   t_begin=t_begin, notes=notes, info=info, actuator_fit=actuator_result,
                   fitted_actuator=fitted_actuator,
                   delay=0.0 if fit_delay or actuals[0] is not None else delay)
    if method == "equation-error":
        return _equation_error_result(ctx, theta_ee, cov_ee)
    lag = actuals[0] is None and actuator in ("auto", "lag")
    hmax = max(float(np.max(d.h)) for d in data)
    th0 = np.array([min(theta_ee[0], -0.01 * S[0]), theta_ee[1], max(theta_ee[2], 0.01 * S[2])])
    tau0 = 1.0 / (abs(th0[1]) + 2.0 * abs(th0[0]) * R)
    pars = [Parameter("a", th0[0], S[0], upper=0.0, label="a <= 0"),
            Parameter("b", th0[1], S[1]),
            Parameter("k", th0[2], S[2], lower=0.0, label="k = 1/alpha >= 0")]
    scales = np.array([Ps, R])
    if lag:
        pars.append(Parameter("time_constant", min(0.5 * tau0, 0.1), max(hmax, 0.05 * tau0),
                              lower=0.0, label="time_constant >= 0"))
        scales = np.append(scales, Umax)
    info["scales"] = {"a": float(S[0]), "b": float(S[1]), "k": float(S[2]), "psi": Ps, "r": R}
    # a dead time of the yaw model: none behind a logged actual angle (it carries it)
    known = 0.0 if actuals[0] is not None else (None if fit_delay else delay)

    def build(ps: list[Parameter], m: int) -> _YawModel:
        return _YawModel(tuple(ps), sign, lag, actuals[0] is not None, scales, tau0, hmax,
                         delay=known, window=m)

    def run(oe: _YawModel, budget: float | None = None, **kw: Any) -> engine.Estimate:
        """One engine fit within the call's budget (and within ``budget`` s from now)."""
        left = t_begin + max_wall_time - time.perf_counter()
        return engine.fit(oe, [oe.data(d) for d in data], accuracy=accuracy,
                          max_substeps=max_substeps, ipopt=ipopt,
                          max_wall_time=left if budget is None else min(left, budget), **kw)

    def in_window(m: int, lo: float, hi: float, start: float, prev: Any
                  ) -> tuple[_YawModel, engine.Estimate]:
        base = pars if prev is None else [
            Parameter(q.name, float(v), q.scale, q.lower, q.upper, q.label)
            for q, v in zip(prev[0].parameters, prev[1].theta, strict=True)][:-1]
        oe = build([*base, Parameter("delay", start, hmed, lower=lo, upper=hi,
                                     label=f"{lo:.4g} <= delay <= {hi:.4g}")], m)
        return oe, run(oe, **({} if prev is None else {"nodes": prev[1].trajectories}))

    moves, kink = 0, False
    if fit_delay and actuals[0] is None:
        model, est, kink, moves = window_search(in_window, d0, hmed, len(pars))
    else:
        model = build(pars, window_of(known, hmed)[0] if known else 0)
        est = run(model)
    model.kink = kink
    info["delay_windows_moved"] = moves
    if lag and actuator == "auto" and not fit_delay and not known:
        model, est = _with_rate_limit(build, run, model, est, data, ctx, hmed)
    unconstrained = None
    if any(model.parameters[i].name == "a" for i, _ in est.active) and est.converged \
            and est.determined:
        released = build([Parameter(q.name, float(v), q.scale, q.lower,
                                    math.inf if q.name == "a" else q.upper, q.label)
                          for q, v in zip(model.parameters, est.theta, strict=True)],
                         model.window)
        unconstrained = run(released,
                            weights=np.array([est.weights[o] for o in ("psi", "r")]),
                            nodes=est.trajectories)
    return _assemble(ctx, model, est, unconstrained)


def _weighted_ssr(est: engine.Estimate) -> float:
    w = np.array([est.weights[o] for o in ("psi", "r")])
    return float(sum(np.sum(w[:, None] * e**2) for e in est.residuals))


def _with_rate_limit(build: Any, run: Any, model: _YawModel, est: engine.Estimate,
                     data: list[LogData], ctx: Any, hmed: float
                     ) -> tuple[_YawModel, engine.Estimate]:
    """The lag fit, or the fit with a rate limit too when the logs show one.

    Behind a rate limit a lag alone is the wrong shape (a ramp, not an exponential), and the
    fitted lag grows to mimic it. The rate limit enters as ``rho = 1/R >= 0`` (``rho = 0``:
    none); below ``rho = T/|step|`` it changes nothing, so it is started where the lag fit
    points (the ramp of the largest command step taking 2.8, then 1.4 x the fitted lag, the
    lag 0.3 x). It is sought only when the lag alone leaves the heading residuals above 1.5 x
    the logged noise, and kept only when the fit with it is at most 3 x the noise, lowers the
    weighted residuals by more than an F test at 0.1 % allows
    (:data:`tot_identify.actuator_fit._F_CRITICAL`) and is determined
    (``docs/identification.md``, "The rate limit from the command")."""
    from .actuator_fit import _F_CRITICAL

    iT = model._iT
    T_lag = float(est.theta[iT])
    swing = max(float(np.max(np.abs(np.diff(d.u[0])))) for d in data)
    if not (est.converged and est.determined) or T_lag < hmed or swing <= 0.0:
        ctx.notes.append("no rate limit sought (the lag fit "
                         + ("did not converge" if not est.converged else
                            "is not determined" if not est.determined else
                            f"found a lag {T_lag:.3g} s below the sample interval"
                            if T_lag < hmed else "saw no command step") + ")")
        return model, est
    # the F test needs a model that fits to the noise: a rate limit is kept only where the
    # model with it leaves residuals at the logged noise; on a coupled vehicle fitted by the
    # yaw model the residuals are the structure's, and an actuator term would absorb the
    # vehicle's own dynamics, not the fin's
    ctx.info["misfit_psi"] = engine.output_misfit(est, data, 0)
    if ctx.info["misfit_psi"] <= _AT_NOISE:
        ctx.notes.append("no rate limit sought: the lag alone fits the heading to the logged "
                         f"noise ({ctx.info['misfit_psi']:.3g} x)")
        return model, est
    if ctx.info["misfit_psi"] > _NO_SEARCH:
        ctx.notes.append(
            f"no rate limit sought: the heading residuals are {ctx.info['misfit_psi']:.3g} x "
            "the logged noise, so the yaw model does not fit the vehicle (a coupled vehicle?) "
            "and an actuator term would absorb the vehicle's own dynamics: log the actual "
            "rudder angle (delta_actual) to fit the rate limit, or fit the coupled vehicle "
            "with its fin's rate limit (fit_vehicle(..., actuator='rate'))")
        return model, est
    w = np.array([est.weights[o] for o in ("psi", "r")])
    ssr0 = _weighted_ssr(est)
    n = sum(2 * d.t.size for d in data)
    best = None
    lag_time = time.perf_counter() - ctx.t_begin
    for f_ramp in (2.8, 1.4):
        T0 = 0.3 * T_lag
        rho0 = f_ramp * T_lag / swing
        pars = [Parameter(q.name, float(v) if q.name != "time_constant" else T0, q.scale,
                          q.lower, q.upper, q.label)
                for q, v in zip(model.parameters, est.theta, strict=True)]
        pars.append(Parameter("rho", rho0, rho0, lower=0.0, label="rho = 1/rate_limit >= 0"))
        oe = build(pars, 0)
        try:
            e1 = run(oe, weights=w, nodes=est.trajectories, budget=max(1.5 * lag_time, 3.0))
        except DivergenceError:
            continue
        ssr1 = _weighted_ssr(e1)
        F = (ssr0 - ssr1) / max(ssr1 / max(n - len(pars), 1), 1e-300)
        iR = oe._iR
        rho = float(e1.theta[iR])
        m1 = engine.output_misfit(e1, data, 0)
        ok = (e1.converged and e1.determined and not any(i == iR for i, _ in e1.active)
              and rho > 0.0 and float(e1.stderr[iR]) <= ctx.max_rse * rho)
        ctx.info.setdefault("rate_limit_search", []).append(
            {"rho_start": rho0, "rho": rho, "F": F, "misfit_psi": m1,
             "converged": bool(e1.converged), "status": e1.status})
        if ok and F > _F_CRITICAL and m1 <= _MISFIT and (best is None or ssr1 < best[2]):
            best = (oe, e1, ssr1, F)
        if best is not None and m1 <= _AT_NOISE:
            break   # at the noise: no start can do better
        if m1 > _MISFIT and m1 > 0.5 * ctx.info["misfit_psi"]:
            break   # the rate limit does not bring the structure near the noise
    if best is None:
        fits = min(r["misfit_psi"] for r in ctx.info["rate_limit_search"])
        if fits > _MISFIT and ctx.info["misfit_psi"] > _MISFIT:
            ctx.notes.append(
                f"no rate limit: with or without it the heading residuals stay "
                f"{min(fits, ctx.info['misfit_psi']):.3g} x the logged noise, so the yaw model "
                "does not fit the vehicle (a coupled vehicle?) and its actuator absorbs the "
                "vehicle's own dynamics: log the actual rudder angle (delta_actual) to fit "
                "the rate limit, or fit the coupled vehicle with its fin's rate limit "
                "(fit_vehicle(..., actuator='rate'))")
        else:
            ctx.notes.append("no rate limit: a rate limit does not lower the residuals "
                             "significantly (F test at 0.1 %), the lag alone explains the "
                             "command")
        return model, est
    oe, e1, _, F = best
    rho = float(e1.theta[oe._iR])
    ctx.fitted_actuator["rate_limit"] = 1.0 / rho
    ctx.notes.append(f"rate limit fitted from the command: {1.0 / rho:.4g} command units/s "
                     f"(F = {F:.3g} against the lag alone)")
    return oe, e1


class _Context:
    """What the result needs besides the estimate."""

    def __init__(self, **kw: Any) -> None:
        self.__dict__.update(kw)


def _model_of(ctx: _Context, a: float, b: float, k: float, T: float,
              D: float = 0.0) -> YawModel:
    """The fitted :class:`YawModel` (its actuator: the sign, the command limits, the lag, the
    dead time and a fitted rate limit)."""
    rate = ctx.fitted_actuator.get("rate_limit")
    T = ctx.fitted_actuator.get("time_constant", T)
    D = ctx.fitted_actuator.get("delay", D)
    act = Actuator(sign=int(ctx.sign), command_min=ctx.limits[0], command_max=ctx.limits[1],
                   time_constant=max(T, 0.0), rate_limit=rate, delay=max(D, 0.0))
    return YawModel.from_coefficients(a, b, 1.0 / k, ctx.bm[0], ctx.bm[1], name=ctx.name,
                                      actuator=act, speed=ctx.speed)


def _trajectories(ctx: _Context, model: YawModel, est: engine.Estimate
                  ) -> tuple[FittedTrajectory, ...]:
    out = []
    for d, tr in zip(ctx.data, est.trajectories, strict=False):
        out.append(FittedTrajectory(model=model, input_sign=int(ctx.input_sign),
                                    t_start=d.t0, sample_times=d.t, u=d.u[0], psi=tr[0],
                                    r=tr[1], name=d.name))
    return tuple(out)


def _assemble(ctx: _Context, oe: _YawModel, est: engine.Estimate,
              released: engine.Estimate | None) -> IdentificationResult:
    names = [q.name for q in oe.parameters]
    th = dict(zip(names, est.theta.tolist(), strict=True))
    reasons = list(est.reasons)
    notes = [n for n in ctx.notes] + list(est.notes)
    a, b, k = th["a"], th["b"], th["k"]
    T = th.get("time_constant", 0.0)
    if any(i == 0 for i, _ in est.active):
        a = 0.0
    hmin = min(float(np.min(d.h)) for d in ctx.data)
    iT, iD = oe._iT, oe._id
    no_lag_behind_rate = False
    if iT is not None and (any(i == iT for i, _ in est.active) or T < 1e-3 * hmin
                           or (est.determined and T <= 2.0 * float(est.stderr[iT]))):
        # at its bound, far below the sample interval, or within 2 standard errors of 0
        if oe._iR is not None:   # behind a rate limit a lag acts only within T R of the
            notes.append(        # target: its first-order effect vanishes at T = 0
                f"no lag: the time constant {T:.3g} s is consistent with 0 behind the fitted "
                "rate limit (a lag there acts only within T x rate limit of the target, so "
                f"its effect is of second order at 0 and its standard error, "
                f"{float(est.stderr[iT]):.2g} s, says nothing; the answer, not a bound)")
            no_lag_behind_rate = True
        else:
            notes.append(f"no lag: the time constant {T:.3g} s is consistent with 0 (+- "
                         f"{float(est.stderr[iT]):.2g} s; the answer, not a binding bound)")
        T = 0.0
    D = th.get("delay", ctx.delay)
    if iD is not None:
        edge = [side for i, side in est.active if i == iD]
        if oe.kink:
            notes.append(f"the dead time is a whole number of samples ({D:.4g} s: the fit "
                         "settles on the edge between two windows from both sides)")
            edge = []
        if edge and not (edge == ["lower"] and oe.window == 0):
            reasons.append(f"the dead time stays on the edge of its search window ({D:.4g} s, "
                           f"window {oe.parameters[iD].label})")
        elif edge or D < 1e-3 * hmin or (est.determined and D <= 2.0 * float(est.stderr[iD])):
            notes.append(f"no dead time: the delay {D:.3g} s is consistent with 0 (+- "
                         f"{float(est.stderr[iD]):.2g} s; the answer, not a binding bound)")
            D = 0.0
    # the coefficients and their covariance in (a, b, alpha[, T])
    G = np.eye(len(names))
    if k > 0.0:
        G[2, 2] = -1.0 / (k * k)
    iR = oe._iR
    rate = 0.0
    if iR is not None:   # the rate limit R = 1/rho (rad/s)
        rate = 1.0 / float(est.theta[iR])
        G[iR, iR] = -rate * rate
    cov = G @ est.covariance @ G
    se = np.sqrt(np.maximum(np.diag(cov), 0.0)) if est.determined else est.stderr
    if iR is not None and not est.determined:
        se = se.copy()
        se[iR] = float(est.stderr[iR]) * rate * rate
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(np.outer(se, se) > 0.0, cov / np.outer(se, se), 0.0)
    np.fill_diagonal(corr, 1.0)
    if not est.determined:
        corr = np.full_like(cov, math.nan)
    alpha = 1.0 / k if k > 0.0 else math.inf
    keys = ["a", "b", "alpha"] + (["time_constant"] if oe.lag else []) \
        + (["rate_limit"] if iR is not None else []) + (["delay"] if iD is not None else [])
    values = [a, b, alpha] + ([T] if oe.lag else []) + ([rate] if iR is not None else []) \
        + ([D] if iD is not None else [])
    coef = dict(zip(keys, values, strict=True))
    err = dict(zip(keys, se.tolist(), strict=True))
    unconstrained = None
    # a on its bound: does the bound bind?
    if any(i == 0 for i, _ in est.active):
        if released is None or not released.converged or not released.determined:
            reasons.append("the bound a <= 0 is active and the fit with it released did not "
                           "converge" if released is not None else
                           "the bound a <= 0 is active (no standard errors to test it)")
        else:
            a_free, s_free = float(released.theta[0]), float(released.stderr[0])
            unconstrained = frozen_mapping(["a", "b", "alpha"],
                                           [a_free, float(released.theta[1]),
                                            1.0 / float(released.theta[2])])
            if a_free > 2.0 * s_free:
                reasons.append(
                    f"the bound a <= 0 binds: released, the fit gives a = {a_free:.6g} "
                    f"(+- {s_free:.3g}, anti-damping growing with the rate), so the model "
                    "structure does not fit the data (coupled dynamics, an actuator the model "
                    "lacks, or a wrong input sign)")
            else:
                notes.append(f"a is at its bound 0 (released: a = {a_free:.3g} +- "
                             f"{s_free:.2g}, consistent with 0)")
    if any(i == 2 for i, _ in est.active) or not k > 0.0:
        reasons.append(f"alpha is at its bound (k = 1/alpha = 0): the fitted model ignores the "
                       f"input, so the data do not fit the model structure (or the input sign "
                       f"{int(ctx.sign):+d} is wrong: try input_sign={-int(ctx.sign)})")
        k = max(k, 1e-300)
    # identifiability (docs/identification.md, section 7)
    R = ctx.R
    tau = 1.0 / (abs(b) + 2.0 * abs(a) * R) if (abs(b) + abs(a)) > 0.0 else math.inf
    longest = max(float(d.t[-1]) for d in ctx.data)
    if longest < tau:
        reasons.append(f"the longest log ({longest:.3g} s) is shorter than the fitted time "
                       f"constant ({tau:.3g} s): the damping cannot be told from the inertia")
    if est.determined:
        for nm in ("a", "b"):
            rel = err[nm] / abs(coef[nm]) if coef[nm] != 0.0 else math.inf
            if not rel <= ctx.max_rse and not (nm == "a" and a == 0.0):
                reasons.append(f"{nm} is poorly determined ({nm} = {coef[nm]:.4g} +- "
                               f"{err[nm]:.2g}: relative standard error {rel:.3g} > "
                               f"{ctx.max_rse:g})")
        rse_alpha = err["alpha"] / alpha
        if not rse_alpha <= ctx.max_rse:
            reasons.append(f"alpha is poorly determined (relative standard error "
                           f"{rse_alpha:.3g} > {ctx.max_rse:g})")
        if oe.lag and not no_lag_behind_rate:
            ref = max(T, tau)     # a lag short against the vehicle's own time constant is
            if not err["time_constant"] <= ctx.max_rse * ref:   # determined well enough
                reasons.append(f"the lag is poorly determined (time_constant = {T:.4g} +- "
                               f"{err['time_constant']:.2g} s, more than {ctx.max_rse:g} x "
                               f"max(T, the fitted time constant {tau:.3g} s))")
        if iD is not None and not err["delay"] <= ctx.max_rse * max(D, tau):
            reasons.append(f"the dead time is poorly determined (delay = {D:.4g} +- "
                           f"{err['delay']:.2g} s, more than {ctx.max_rse:g} x max(delay, the "
                           f"fitted time constant {tau:.3g} s))")
        if iR is not None and not err["rate_limit"] <= ctx.max_rse * rate:
            reasons.append(f"the rate limit is poorly determined (rate_limit = {rate:.4g} +- "
                           f"{err['rate_limit']:.2g})")
        ctx.info.update(relative_stderr_alpha=rse_alpha)
    if ctx.actuator_fit is not None and not ctx.actuator_fit.success:
        reasons.append("the actuator fit from the actual angle is not a success: "
                       + ctx.actuator_fit.message)
    # the brake must stop every rate (b > 0: |c_brake| > b^2 / (4 |a|))
    model = None
    try:
        model = _model_of(ctx, a, b, k, T, D)
    except InvalidParameterError as exc:
        reasons.append(f"the fitted coefficients are not a yaw model of the class tot plans "
                       f"for: {exc}")
        model = _model_of(ctx, min(a, -1e-12), min(b, 0.0), k, T, D)
    trs = _trajectories(ctx, model, est)
    residuals = tuple(LogResiduals.of(d.name, d.t, ("psi", "r"), e)
                      for d, e in zip(ctx.data, est.residuals, strict=False))
    success = not reasons
    est_txt = ", ".join(f"{n} = {coef[n]:.6g} +- {err[n]:.2g}" for n in keys)
    rms = est.rms
    head = (f"output-error fit of {len(ctx.data)} log(s), "
            f"{sum(d.t.size for d in ctx.data)} samples: {est_txt}; rms residuals "
            f"{rms.get('psi', math.nan):.3g} rad, {rms.get('r', math.nan):.3g} rad/s; "
            f"re-simulation confirms the NLP to {est.discretisation_error:.2g} x its target")
    if ctx.sign < 0:
        notes.append("input sign flipped: the model's input is minus the logged command "
                     "(its actuator's sign is -1)")
    if not oe.lag and ctx.actuator_fit is None and not ctx.fitted_actuator:
        notes.append("ideal actuator assumed (the command is the input)")
    if ctx.actuator_fit is not None:
        notes.append("actuator from the actual angle: " + ctx.actuator_fit.message)
    msg = head + ("; " + "; ".join(notes) if notes else "")
    msg += "; success" if success else "; NOT a success: " + "; ".join(reasons)
    info = dict(ctx.info)
    info.update(est.info)
    info["singular_values"] = est.singular_values.tolist()
    return IdentificationResult(
        model=model, success=success, status=est.status, message=msg, method="output-error",
        parameters=tuple(keys), coefficients=frozen_mapping(keys, values),
        stderr=frozen_mapping(keys, [err[n] for n in keys]), covariance=cov,
        correlation=corr, rms=frozen_mapping(rms.keys(), rms.values()), residuals=residuals,
        trajectories=trs,
        active_bounds=tuple(oe.parameters[i].label for i, _ in est.active
                            if oe.parameters[i].name not in ("time_constant", "delay", "rho")),
        unconstrained=unconstrained, input_sign=int(ctx.sign), input_kind=ctx.input_kind,
        weights=frozen_mapping(est.weights.keys(), est.weights.values()),
        substeps=est.substeps, discretisation_error=est.discretisation_error,
        iterations=est.iterations, solve_time_s=time.perf_counter() - ctx.t_begin,
        samples=sum(d.t.size for d in ctx.data), names=tuple(d.name for d in ctx.data),
        info=info)


def _equation_error_result(ctx: _Context, theta: np.ndarray, cov_k: np.ndarray
                           ) -> IdentificationResult:
    reasons = ["equation error is biased by noise on the rate and folds coupling into a "
               "and b: a starting point, not an estimate for planning"]
    a, b, k = (float(x) for x in theta)
    if a > 0.0:
        reasons.append(f"a = {a:.6g} > 0 (anti-damping growing with the rate), clipped to 0 "
                       "in the model")
    if not k > 0.0:
        reasons.append(f"k = 1/alpha = {k:.6g} is not positive: the input does not move the "
                       "rate")
        k = abs(k) or 1.0
    G = np.diag([1.0, 1.0, -1.0 / (k * k)])
    cov = G @ cov_k @ G
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(np.outer(se, se) > 0.0, cov / np.outer(se, se), 0.0)
    np.fill_diagonal(corr, 1.0)
    try:
        model = _model_of(ctx, min(a, 0.0), b, k, 0.0, ctx.delay)
    except InvalidParameterError:
        model = _model_of(ctx, min(a, -1e-12), min(b, 0.0), k, 0.0, ctx.delay)
        reasons.append(f"b = {b:.6g} > 0 with too weak a brake for the planner's class, "
                       "clipped to 0 in the model")
    plain = _YawModel((Parameter("a", model.a, 1.0), Parameter("b", model.b, 1.0),
                       Parameter("k", 1.0 / model.alpha, 1.0)), ctx.input_sign, False, False,
                      np.array([ctx.Ps, ctx.R]), 1.0, 1.0)
    trs, res = [], []
    for d in ctx.data:
        try:
            X = plain.simulate(np.array([model.a, model.b, 1.0 / model.alpha]), d,
                               d.y[:, 0].copy())
        except DivergenceError as exc:
            reasons.append(f"the equation-error model diverges on {d.name}: {exc}")
            X = np.full((2, d.t.size), math.nan)
        trs.append(FittedTrajectory(model=model, input_sign=int(ctx.input_sign), t_start=d.t0,
                                    sample_times=d.t, u=d.u[0], psi=X[0], r=X[1], name=d.name))
        res.append(LogResiduals.of(d.name, d.t, ("psi", "r"), d.y - X))
    allp = np.concatenate([x.values["psi"] for x in res])
    allr = np.concatenate([x.values["r"] for x in res])
    rms = frozen_mapping(("psi", "r"), (math.sqrt(float(np.mean(allp**2))),
                                        math.sqrt(float(np.mean(allr**2)))))
    msg = (f"equation-error fit: a = {a:.6g}, b = {b:.6g}, alpha = {1.0 / k:.6g}; "
           "NOT a success: " + "; ".join(reasons))
    keys = ("a", "b", "alpha")
    return IdentificationResult(
        model=model, success=False, status="equation-error", message=msg,
        method="equation-error", parameters=keys,
        coefficients=frozen_mapping(keys, (a, b, 1.0 / k)),
        stderr=frozen_mapping(keys, se), covariance=cov, correlation=corr, rms=rms,
        residuals=tuple(res), trajectories=tuple(trs), input_sign=int(ctx.sign),
        input_kind=ctx.input_kind, solve_time_s=time.perf_counter() - ctx.t_begin,
        samples=sum(d.t.size for d in ctx.data), names=tuple(d.name for d in ctx.data),
        info=ctx.info)
