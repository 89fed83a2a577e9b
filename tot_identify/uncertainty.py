"""How well a fit determines the minimum-time turn it will plan: :func:`turn_time_uncertainty`
(``docs/identification.md``, "From the fit to the plan").

The fitted model's ``T*`` for each heading change, and its standard deviation propagated from
the fit's covariance to first order, ``sd(T*) = sqrt(g^T C g)`` with ``g = dT*/dtheta`` by
central differences: of :func:`tot_closedform.plan` for a yaw model (exact), of
:func:`tot_numeric.solve_min_time_turn` (warm-started from the fitted optimum) for a coupled
vehicle. With the sandwich covariance of :mod:`tot_identify.engine` (robust to residuals
correlated in time) the interval ``T* +- 3 sd`` accounts for the misfit of a vehicle whose
equations differ from tot's as well as for the noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite

from .result import IdentificationResult

__all__ = ["TurnTimeUncertainty", "turn_time_uncertainty"]


@dataclass(frozen=True)
class TurnTimeUncertainty:
    """``T*`` of a fitted model and its propagated standard deviation, per heading change.

    Attributes
    ----------
    headings : tuple of float
        The heading changes (rad).
    durations : tuple of float
        The fitted model's ``T*`` (s); ``nan`` where its solve failed.
    stderr : tuple of float
        Their standard deviations (s); ``nan`` where not determined.
    success : tuple of bool
        Every solve (the nominal and the perturbed ones) succeeded.
    messages : tuple of str
        Why not, where a solve failed.
    """

    headings: tuple[float, ...]
    durations: tuple[float, ...]
    stderr: tuple[float, ...]
    success: tuple[bool, ...]
    messages: tuple[str, ...]

    def contains(self, durations: Sequence[float], k: float = 3.0) -> tuple[bool, ...]:
        """Whether each of ``durations`` (s) lies within ``k`` standard deviations."""
        return tuple(bool(abs(d - t) <= k * s) for d, t, s in
                     zip(durations, self.durations, self.stderr, strict=True))


def _perturbed(model: Any, name: str, value: float) -> Any:
    """``model`` with one fitted parameter changed (a yaw model's ``a``, ``b``, ``alpha``, the
    lag; a vehicle's coefficient, ``U0``, the lag)."""
    from tot_closedform import YawModel

    if isinstance(model, YawModel):
        if name == "time_constant":
            return model.with_actuator(model.actuator.replace(time_constant=max(value, 0.0)))
        kw = {"a": model.a, "b": model.b, "alpha": model.alpha, name: value}
        return YawModel.from_coefficients(kw["a"], kw["b"], kw["alpha"], model.u_max,
                                          model.u_min, actuator=model.actuator,
                                          speed=model.speed)
    if name == "time_constant":
        return model.replace(T_delta=value if value > 0.0 else None)
    return model.replace(**{name: value})


def turn_time_uncertainty(result: IdentificationResult, headings: Sequence[float], *,
                          step: float = 1e-3, **turn_options: Any) -> TurnTimeUncertainty:
    """``T*`` of ``result.model`` for each heading change (rad) and its standard deviation
    (module docstring).

    Parameters
    ----------
    result : IdentificationResult
        A fit (yaw model or coupled vehicle) with determined standard errors.
    headings : sequence of float
        Heading changes (rad, non-zero).
    step : float
        The central differences' relative step (of ``max(|theta|, sd)``).
    **turn_options
        Passed to :func:`tot_numeric.solve_min_time_turn` (a vehicle).

    Raises
    ------
    InvalidParameterError
        A result whose standard errors are not determined, or a bad heading or step.
    """
    from tot_closedform import YawModel, plan

    if not isinstance(result, IdentificationResult):
        raise InvalidParameterError("result", type(result).__name__,
                                    "an IdentificationResult (fit_yaw_model, fit_vehicle)")
    names = [n for n in result.parameters]
    se = np.array([result.stderr[n] for n in names])
    if not np.all(np.isfinite(se)):
        raise InvalidParameterError("result", "standard errors not determined",
                                    "a fit with determined standard errors")
    step = check_finite("step", step)
    if not 0.0 < step < 0.1:
        raise InvalidParameterError("step", step, "in (0, 0.1)")
    hs = [check_finite(f"headings[{i}]", h) for i, h in enumerate(headings)]
    if not hs or any(h == 0.0 for h in hs):
        raise InvalidParameterError("headings", list(headings), "non-zero heading changes")
    model = result.model
    is_yaw = isinstance(model, YawModel)
    cov = np.asarray(result.covariance, dtype=float)

    def solve(m: Any, h: float, guess: Any = None) -> tuple[float, Any, str]:
        if is_yaw:
            return plan(m, 0.0, h).duration, None, ""
        from tot_numeric import solve_min_time_turn

        res = solve_min_time_turn(m, h, guess=guess, **turn_options)
        return (res.duration if res.success else math.nan), res, res.message

    durs, sds, oks, msgs = [], [], [], []
    for h in hs:
        T0, base, msg = solve(model, h)
        if not math.isfinite(T0):
            durs.append(math.nan)
            sds.append(math.nan)
            oks.append(False)
            msgs.append(msg)
            continue
        g = np.zeros(len(names))
        ok, why = True, ""
        for i, n in enumerate(names):
            val = float(result.coefficients[n])
            d = step * max(abs(val), float(se[i]))
            lo = val - d
            if n == "time_constant" and lo < 0.0:
                lo = val            # one-sided at the lag's bound
            try:
                up, _, m_up = solve(_perturbed(model, n, val + d), h, base)
                dn, _, m_dn = solve(_perturbed(model, n, lo), h, base)
            except InvalidParameterError as exc:
                ok, why = False, f"{n} perturbed is not a model: {exc}"
                break
            if not (math.isfinite(up) and math.isfinite(dn)):
                ok, why = False, f"{n} perturbed: {m_up or m_dn}"
                break
            g[i] = (up - dn) / (val + d - lo)
        durs.append(T0)
        sds.append(math.sqrt(max(float(g @ cov @ g), 0.0)) if ok else math.nan)
        oks.append(ok)
        msgs.append(why)
    return TurnTimeUncertainty(headings=tuple(hs), durations=tuple(durs), stderr=tuple(sds),
                               success=tuple(oks), messages=tuple(msgs))
