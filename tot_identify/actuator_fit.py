"""The actuator fitted from a logged command and the logged actual angle
(``docs/identification.md``, "The actuator"): the lag ``T >= 0`` and the rate limit ``R`` of

    y' = clip((s c - y)/T, -R, R),

by output error on the engine of :mod:`tot_identify.engine`. The sign ``s`` is the sign of the
least-squares gain from the command to the angle. Under a held command the angle's history is
a closed form (a ramp at ``R`` while ``|s c - y| > T R``, then the lag), so the step is exact;
the rate limit is fitted as its inverse ``rho = 1/R >= 0`` (``rho = 0``: no rate limit, the
answer when the logged angle never slews at a limit). A dead time (on request) splits each
interval where the delayed command changes (:mod:`tot_identify.delay`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from . import engine
from .delay import (
    best_shift,
    delayed_grid,
    delayed_log,
    shifted,
    split_step,
    window_of,
    window_search,
)
from .engine import LogData, OutputErrorModel, Parameter
from .result import IdentificationResult, frozen_mapping

__all__ = ["fit_actuator", "held", "response"]

_F_CRITICAL = 10.83
"""The F statistic (one added parameter, many samples: chi-square with one degree of freedom at
0.1 %) above which the rate limit's residual reduction is taken as real."""


def _closed_form(y0: Any, q: Any, h: Any, T: Any, rho: Any, fmax: Any, fmin: Any, exp: Any,
                 where: Any, absf: Any, sgn: Any) -> Any:
    """``y(h)`` from ``y0`` under the held target ``q`` (module docstring), for any backend
    (the functions passed in)."""
    gap = q - y0
    g = absf(gap)
    s = sgn(gap)
    ramp = fmax(g * rho - T, 0.0)            # the ramp's duration
    lag_start = where(g * rho <= T, g, T / fmax(rho, 1e-300))   # |q - y| when the lag starts
    Tg = fmax(T, 1e-300)
    after = q - s * lag_start * exp(-fmax(h - ramp, 0.0) / Tg)
    during = y0 + s * h / fmax(rho, 1e-300)
    return where(h < ramp, during, where(T > 0.0, after, q))


def y_after(y0: Any, q: Any, h: Any, T: Any, rho: Any) -> Any:
    """The actuator's angle ``h`` s after ``y0`` under the held target ``q`` (the lag ``T``, the
    rate limit ``1/rho``): the closed form of the module docstring, symbolic (CasADi) or in
    floating point (NumPy), by the type of ``y0``."""
    if isinstance(y0, ca.SX | ca.MX | ca.DM):
        return _closed_form(y0, q, h, T, rho, ca.fmax, ca.fmin, ca.exp, ca.if_else, ca.fabs,
                            ca.sign)
    return _numeric(np.asarray(y0, float), np.asarray(q, float), np.asarray(h, float),
                    float(T), float(rho))


def _numeric(y0: np.ndarray, q: np.ndarray, h: np.ndarray, T: float, rho: float) -> np.ndarray:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _closed_form(y0, q, h, T, rho, np.maximum, np.minimum, np.exp, np.where, np.abs,
                            np.sign)


def response(t: np.ndarray, command: np.ndarray, actuator: Any, y0: float) -> np.ndarray:
    """The angle of a known ``actuator`` (:class:`tot_closedform.Actuator`: its sign, lag, rate
    limit and dead time) at the sample times ``t`` (s) under the ``command`` held from each
    sample to the next, starting at the angle ``y0`` (the model input's units): the closed
    form of the module docstring on the grid refined by the delayed command's switch
    instants, so exact (no discretisation). Before ``t[0] + delay`` the command acting is
    ``command[0]``."""
    t = np.asarray(t, float)
    tt, c, idx = delayed_grid(t, np.asarray(command, float), float(actuator.delay))
    if actuator.command_min is not None:
        c = np.clip(c, actuator.command_min, actuator.command_max)
    rho = 0.0 if actuator.rate_limit is None else 1.0 / float(actuator.rate_limit)
    return held(float(y0), actuator.to_input(c), np.diff(tt), float(actuator.time_constant),
                rho)[idx]


def held(y0: float, q: np.ndarray, h: np.ndarray, T: float, rho: float) -> np.ndarray:
    """The angle from ``y0`` at the end of each interval ``h[k]`` (s) under the held target
    ``q[k]`` (the lag ``T``, the rate limit ``1/rho``): the closed form of the module docstring
    in floating point, step after step; ``h.size + 1`` values, ``y0`` first."""
    y = np.empty(h.size + 1)
    y[0] = y0
    for k in range(h.size):
        y[k + 1] = float(_numeric(np.array(y[k]), np.array(q[k]), np.array(h[k]), T, rho))
    return y


class _Actuator(OutputErrorModel):
    state_names = ("y",)
    output_names = ("delta",)
    output_states = (0,)

    def __init__(self, parameters: tuple[Parameter, ...], sign: float, scale: float,
                 delay: float | None = 0.0, window: int = 0) -> None:
        self.parameters = parameters
        #: whether ``rho = 1/R`` is a parameter (else no rate limit: ``rho = 0``)
        self.rate = any(q.name == "rho" for q in parameters)
        self.sign = sign
        self._scale = scale
        self.delay = delay                  # known (s), or None: the parameter ``delay``
        self.delayed = delay is None or delay > 0.0
        self.window = window

    def data(self, log: LogData) -> LogData:
        return delayed_log(log, self.window) if self.delayed else log

    def step(self, nsub: int) -> ca.Function:
        x = ca.SX.sym("x", 1)
        u = ca.SX.sym("u", 4 if self.delayed else 1)
        h = ca.SX.sym("h")
        th = ca.SX.sym("theta", len(self.parameters))

        rho = th[1] if self.rate else 0.0

        def base(y0: Any, c: Any, tau: Any) -> Any:
            return _closed_form(y0, self.sign * c, tau, th[0], rho, ca.fmax, ca.fmin,
                                ca.exp, ca.if_else, ca.fabs, ca.sign)

        if self.delayed:
            y = split_step(base, x[0], u, h, th[-1] if self.delay is None else self.delay)
        else:
            y = base(x[0], u[0], h)
        return ca.Function("actuator_step", [x, u, h, th], [y])

    def simulate(self, theta: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        """The closed form in floating point (exact: no discretisation), on the sample grid
        refined by the delayed command's switch instants."""
        t, c, idx = log.t, log.u[0], None
        rho = float(theta[1]) if self.rate else 0.0
        if self.delayed:
            d = float(theta[-1]) if self.delay is None else float(self.delay)
            t, c, idx = delayed_grid(log.t, log.u[-1], d)
        y = held(float(x0[0]), self.sign * c, np.diff(t), float(theta[0]), rho)
        if not np.all(np.isfinite(y)):
            from tot_closedform.errors import DivergenceError

            raise DivergenceError("the actuator's re-simulation is not finite")
        return (y if idx is None else y[idx])[None, :]

    def state_scales(self, logs: Sequence[LogData]) -> np.ndarray:
        return np.array([self._scale])

    def initial_nodes(self, log: LogData, theta: np.ndarray) -> np.ndarray:
        return log.y.copy()


def _first_delay(logs: Sequence[LogData], sign: float, h: float) -> float:
    """The whole-sample shift of the command that best explains the angle by a first-order
    recursion ``y[k+1] = p y[k] + q c[k-j]`` (least squares), up to 2 s."""
    nmin = min(lg.t.size for lg in logs)
    J = int(max(min(nmin // 4, math.ceil(2.0 / h)), 1))

    def design(j: int) -> tuple[np.ndarray, np.ndarray]:
        A = [np.column_stack([lg.y[0, :-1], sign * shifted(lg.u[0], j)[:-1]]) for lg in logs]
        return np.vstack(A), np.concatenate([lg.y[0, 1:] for lg in logs])

    return best_shift(J, design) * h


def fit_actuator(data: Sequence[LogData], actuals: Sequence[np.ndarray], *, accuracy: float,
                 max_rse: float, budget: float, ipopt: dict[str, Any],
                 delay: float | str = 0.0) -> IdentificationResult:
    """Fit the lag and the rate limit (and the dead time, ``delay="fit"``; a number is a known
    one) from each log's command (``data[i].u[0]``) and actual angle (``actuals[i]``).
    ``coefficients``: ``sign`` (+1/-1), ``time_constant`` (s), ``rate_limit`` (the command's
    units per s; absent when the logs show none) and ``delay`` (s, when fitted or given)."""
    import time

    logs = [LogData(name=d.name, t=d.t, y=np.asarray(a, dtype=float)[None, :], u=d.u[:1],
                    t0=d.t0) for d, a in zip(data, actuals, strict=True)]
    c = np.concatenate([lg.u[0, :-1] for lg in logs])
    y = np.concatenate([lg.y[0, 1:] for lg in logs])
    sign = 1.0 if float(c @ y) >= 0.0 else -1.0
    span = max(float(np.max(np.abs(lg.y[0]))) for lg in logs)
    h = np.concatenate([lg.h for lg in logs])
    slew = np.abs(np.concatenate([np.diff(lg.y[0]) for lg in logs])) / h
    fastest = float(np.max(slew)) if slew.size else 1.0
    hmin = float(np.min(h))
    hmed = float(np.median(h))
    fit_delay = delay == "fit"
    known = None if fit_delay else float(delay)
    lag = Parameter("time_constant", 2.0 * hmin, max(hmin, 1e-3), lower=0.0,
                    label="time_constant >= 0")
    rho0 = Parameter("rho", 0.5 / max(fastest, 1e-12), 1.0 / max(fastest, 1e-12), lower=0.0,
                     label="1/rate_limit >= 0")

    def run(mdl: _Actuator, **kw: Any) -> engine.Estimate:
        left = budget - time.perf_counter()
        return engine.fit(mdl, [mdl.data(lg) for lg in logs], accuracy=accuracy,
                          max_substeps=1, max_wall_time=max(left, 1e-3), ipopt=ipopt, **kw)

    def fit_with(first: tuple[Parameter, ...], d_start: float | None = None
                 ) -> tuple[_Actuator, engine.Estimate, bool]:
        def in_window(m: int, lo: float, hi: float, start: float, prev: Any
                      ) -> tuple[_Actuator, engine.Estimate]:
            base = first if prev is None else tuple(
                Parameter(q.name, float(v), q.scale, q.lower, q.upper, q.label)
                for q, v in zip(first, prev[1].theta, strict=False))
            mdl = _Actuator((*base, Parameter("delay", start, hmed, lower=lo, upper=hi,
                                              label=f"{lo:.4g} <= delay <= {hi:.4g}")),
                            sign, max(span, 1e-9), delay=None, window=m)
            return mdl, run(mdl, **({} if prev is None else {"nodes": prev[1].trajectories}))

        if fit_delay:
            d0 = _first_delay(logs, sign, hmed) if d_start is None else d_start
            mdl, est, kink, _ = window_search(in_window, d0, hmed, len(first))
            return mdl, est, kink
        mdl = _Actuator(first, sign, max(span, 1e-9), delay=known,
                        window=window_of(known, hmed)[0] if known else 0)
        return mdl, run(mdl), False

    # the lag alone, then with a rate limit: the rate limit only where the logs show it (its
    # 1/R has no effect at all below T / max|s c - y|, so "no rate limit" is a model choice,
    # an F test on the residuals, not a bound)
    model, est, kink = fit_with((lag,))
    ssr0 = sum(float(np.sum(r**2)) for r in est.residuals)
    n = sum(lg.t.size for lg in logs)
    rate_est = None
    # an instantaneous fin (y_k = s c_{k-1}, the angle logged as the left limit): "no lag" is
    # the answer when the lag does not lower the residuals significantly (the lag's effect
    # vanishes like exp(-h/T), so T -> 0 is a dead zone too, not a bound to bind)
    instant = None
    if not fit_delay and not known:
        ssr_i = sum(float(np.sum((lg.y[0, 1:] - sign * lg.u[0, :-1]) ** 2)) for lg in logs)
        dof0 = max(n - len(logs), 1)
        if (ssr_i - ssr0) / max(ssr0 / max(n - 1, 1), 1e-300) <= _F_CRITICAL:
            sigma = max(math.sqrt(ssr_i / dof0), 1e-12 * max(span, 1e-9))
            gap = max(float(np.max(np.abs(lg.y[0, 1:] - lg.y[0, :-1]))) for lg in logs)
            bound = hmin / math.log(max(gap / (2.0 * sigma), math.e))
            instant = (bound, math.sqrt(ssr_i / max(n - len(logs), 1)))
    if (est.converged or len(est.residuals) == len(logs)) and instant is None:
        # two starts: the lag found with the rate limit at twice the fastest logged slew, and
        # a short lag with the rate limit at the fastest slew (a lag fitted to a slewing
        # rudder is long, and behind it the rate limit would start in its dead zone). Also
        # when the lag alone did not converge: a lag that mimics seconds of slewing can run
        # out of iterations (NPS AUV behind 10 deg/s: a 2.1 s lag, rms 2.4 deg), and its
        # residuals then bound those of the lag alone from above
        d_first = float(est.theta[-1]) if fit_delay else None
        starts = ((Parameter(lag.name, float(est.theta[0]), lag.scale, lag.lower, lag.upper,
                             lag.label), rho0),
                  (lag, Parameter(rho0.name, 1.0 / max(fastest, 1e-12), rho0.scale,
                                  rho0.lower, rho0.upper, rho0.label)))
        dof = max(n - len(starts[0]), 1)
        for first in starts:
            m1, e1, k1 = fit_with(first, d_first)
            if not e1.converged:
                continue
            ssr1 = sum(float(np.sum(r**2)) for r in e1.residuals)
            F = (ssr0 - ssr1) / max(ssr1 / dof, 1e-300)
            # a rate limit above the fastest logged slew (x 1.2 for the noise) is not shown
            # by the logs, however it lowers the residuals
            if (F > _F_CRITICAL and float(e1.theta[1]) * fastest >= 1.0 / 1.2
                    and (rate_est is None or F > rate_est[3])):
                rate_est = (m1, e1, k1, F)
    if rate_est is not None:
        model, est, kink, F = rate_est
    T = float(est.theta[0])
    sT = float(est.stderr[0])
    reasons = list(est.reasons)
    notes = list(est.notes)
    if instant is not None:
        # the lag's standard error: half the largest lag the logs cannot tell from none
        T, sT = 0.0, instant[0] / 2.0
        reasons = [q for q in reasons if "Gauss-Newton" not in q and "Ipopt" not in q]
        notes.append(f"no lag (an instantaneous fin fits the actual angle to rms "
                     f"{instant[1]:.3g}; a lag below {instant[0]:.2g} s cannot be told from "
                     "none)")
    rate = None
    if rate_est is None:
        notes.append("no rate limit shows in the logs (a rate limit does not lower the "
                     "residuals significantly)")
    else:
        rho, srho = float(est.theta[1]), float(est.stderr[1])
        rate = 1.0 / rho
        if est.determined and not srho <= max_rse * rho:
            reasons.append(f"the rate limit is poorly determined (1/R = {rho:.4g} +- "
                           f"{srho:.2g})")
    if est.determined and not sT <= max_rse * max(T, hmin):
        reasons.append(f"the lag is poorly determined (T = {T:.4g} +- {sT:.2g} s)")
    keys = ["sign", "time_constant"] + ([] if rate is None else ["rate_limit"])
    vals = [sign, T] + ([] if rate is None else [rate])
    errs = [0.0, sT] + ([] if rate is None else [float(est.stderr[1]) * rate**2])
    iD = len(model.parameters) - 1
    D, sD = (float(est.theta[iD]), float(est.stderr[iD])) if fit_delay else (known, 0.0)
    if fit_delay:
        edge = [] if kink else [side for i, side in est.active if i == iD]
        if kink:
            notes.append(f"the dead time is a whole number of samples ({D:.4g} s)")
        if edge and not (edge == ["lower"] and model.window == 0):
            reasons.append(f"the dead time stays on the edge of its search window ({D:.4g} s)")
        elif edge or D <= 2.0 * sD:
            notes.append(f"no dead time (delay {D:.3g} +- {sD:.2g} s, consistent with 0)")
            D = 0.0
        elif est.determined and not sD <= max_rse * max(D, hmin):
            reasons.append(f"the dead time is poorly determined (delay = {D:.4g} +- {sD:.2g} s)")
    if fit_delay or known:
        keys, vals, errs = keys + ["delay"], vals + [D], errs + [sD]
    text = (f"sign {int(sign):+d}, lag {T:.4g} +- {sT:.2g} s, "
            + ("no rate limit" if rate is None else f"rate limit {rate:.4g} +- {errs[2]:.2g} /s")
            + (f", dead time {D:.4g} +- {sD:.2g} s" if fit_delay or known else "")
            + f" (rms {est.rms.get('delta', math.nan):.3g})")
    return IdentificationResult(
        model=None, success=not reasons, status=est.status,
        message=text + ("" if not reasons else "; NOT a success: " + "; ".join(reasons))
        + ("; " + "; ".join(notes) if notes else ""),
        parameters=tuple(keys), coefficients=frozen_mapping(keys, vals),
        stderr=frozen_mapping(keys, errs), covariance=est.covariance,
        correlation=est.correlation, rms=frozen_mapping(est.rms.keys(), est.rms.values()),
        iterations=est.iterations, samples=int(sum(lg.t.size for lg in logs)),
        names=tuple(lg.name for lg in logs), info=dict(est.info))
