"""The actuator fitted from a logged command and the logged actual angle
(``docs/identification.md``, "The actuator"): the lag ``T >= 0`` and the rate limit ``R`` of

    y' = clip((s c - y)/T, -R, R),

by output error on the engine of :mod:`tot_identify.engine`. The sign ``s`` is the sign of the
least-squares gain from the command to the angle. Under a held command the angle's history is
a closed form (a ramp at ``R`` while ``|s c - y| > T R``, then the lag), so the step is exact;
the rate limit is fitted as its inverse ``rho = 1/R >= 0`` (``rho = 0``: no rate limit, the
answer when the logged angle never slews at a limit).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from . import engine
from .engine import LogData, OutputErrorModel, Parameter
from .result import IdentificationResult, frozen_mapping

__all__ = ["fit_actuator"]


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


def _numeric(y0: np.ndarray, q: np.ndarray, h: np.ndarray, T: float, rho: float) -> np.ndarray:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _closed_form(y0, q, h, T, rho, np.maximum, np.minimum, np.exp, np.where, np.abs,
                            np.sign)


class _Actuator(OutputErrorModel):
    state_names = ("y",)
    output_names = ("delta",)
    output_states = (0,)

    def __init__(self, parameters: tuple[Parameter, ...], sign: float, scale: float) -> None:
        self.parameters = parameters
        self.sign = sign
        self._scale = scale

    def step(self, nsub: int) -> ca.Function:
        x = ca.SX.sym("x", 1)
        u = ca.SX.sym("u", 1)
        h = ca.SX.sym("h")
        th = ca.SX.sym("theta", 2)
        y = _closed_form(x[0], self.sign * u[0], h, th[0], th[1], ca.fmax, ca.fmin, ca.exp,
                         ca.if_else, ca.fabs, ca.sign)
        return ca.Function("actuator_step", [x, u, h, th], [y])

    def simulate(self, theta: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        """The closed form in floating point (exact: no discretisation), sample by sample."""
        y = np.empty(log.t.size)
        y[0] = x0[0]
        q = self.sign * log.u[0]
        h = log.h
        for k in range(h.size):
            y[k + 1] = float(_numeric(np.array(y[k]), np.array(q[k]), np.array(h[k]),
                                      float(theta[0]), float(theta[1])))
        if not np.all(np.isfinite(y)):
            from tot_closedform.errors import DivergenceError

            raise DivergenceError("the actuator's re-simulation is not finite")
        return y[None, :]

    def state_scales(self, logs: Sequence[LogData]) -> np.ndarray:
        return np.array([self._scale])

    def initial_nodes(self, log: LogData, theta: np.ndarray) -> np.ndarray:
        return log.y.copy()


def fit_actuator(data: Sequence[LogData], actuals: Sequence[np.ndarray], *, accuracy: float,
                 max_rse: float, budget: float, ipopt: dict[str, Any]) -> IdentificationResult:
    """Fit the lag and the rate limit from each log's command (``data[i].u[0]``) and actual
    angle (``actuals[i]``). ``coefficients``: ``sign`` (+1/-1), ``time_constant`` (s) and
    ``rate_limit`` (the command's units per s; absent when the logs show none)."""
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
    pars = (Parameter("time_constant", 2.0 * hmin, max(hmin, 1e-3), lower=0.0,
                      label="time_constant >= 0"),
            Parameter("rho", 0.5 / max(fastest, 1e-12), 1.0 / max(fastest, 1e-12), lower=0.0,
                      label="1/rate_limit >= 0"))
    model = _Actuator(pars, sign, max(span, 1e-9))
    left = budget - time.perf_counter()
    est = engine.fit(model, logs, accuracy=accuracy, max_substeps=1,
                     max_wall_time=max(left, 1e-3), ipopt=ipopt)
    T, rho = (float(v) for v in est.theta)
    sT, srho = (float(v) for v in est.stderr)
    reasons = list(est.reasons)
    notes = list(est.notes)
    no_rate = rho <= max(2.0 * srho, 1e-12 / max(fastest, 1e-12)) if math.isfinite(srho) \
        else any(i == 1 for i, _ in est.active)
    rate = None if no_rate else 1.0 / rho
    if no_rate:
        notes.append("no rate limit shows in the logs (1/rate_limit consistent with 0)")
    elif est.determined and not srho <= max_rse * rho:
        reasons.append(f"the rate limit is poorly determined (1/R = {rho:.4g} +- {srho:.2g})")
    if est.determined and not sT <= max_rse * max(T, hmin):
        reasons.append(f"the lag is poorly determined (T = {T:.4g} +- {sT:.2g} s)")
    keys = ["sign", "time_constant"] + ([] if rate is None else ["rate_limit"])
    vals = [sign, T] + ([] if rate is None else [rate])
    errs = [0.0, sT] + ([] if rate is None else [srho / rho**2])
    text = (f"sign {int(sign):+d}, lag {T:.4g} +- {sT:.2g} s, "
            + ("no rate limit" if rate is None else
               f"rate limit {rate:.4g} +- {srho / rho**2:.2g} /s")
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
