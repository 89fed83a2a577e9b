"""The paper's Simulations 1-3 (Section 5) and the choices the paper leaves open.

Choices (the paper gives neither the heading change nor ``lambda``):

* Manoeuvre (:data:`PAPER_MANOEUVRE`): rest to rest from 0 to ``3 pi`` rad (one and a half
  turns, 540 deg) with the yaw rate limited to ``r_max = 0.5`` rad/s (39 % of the terminal rate
  1.288 rad/s), simulated for 25 s. The reference is bang-cruise-bang; its cruise covers the
  whole disturbance window 10-15 s. ``r_max = 0.5`` is chosen so that every plant in the
  uncertainty box can hold the cruise with the disturbance at its bound (the heaviest, most
  damped corner needs 26.1 N m of the 30 N m).
* Surface slope ``lambda = 2`` 1/s (:data:`PAPER_LAMBDA`): heading error time constant 0.5 s.
* Derating (:data:`PAPER_DERATING` = 0.4) of the torque bounds the reference is planned with in
  Simulations 2 and 3. :func:`feasible_derating` gives the largest ``k`` for which the torque
  that *every* admissible plant needs to follow the reference stays inside the true bounds
  (0.449 for the paper's numbers with ``D = 4`` N m); 0.4 keeps ~1.8 N m in reserve.
  Simulation 1 (exact model) uses the full torque, as in the paper's Fig. 4a.
* Uncertainty realisation (:func:`paper_plant`): time-varying, as the paper describes
  ("since the uncertainties were sinusoidal"), at the full size of Section 5:
  ``alpha = alpha_hat (1 + 0.2 sin 0.5t)``, ``a = a_hat (1 + 0.8 sin(0.7t + 1))``,
  ``b = b_hat (1 + 0.8 sin(0.3t + 2))``; the gains are designed for any variation in the same
  box that is no faster than 1 rad/s. :func:`tot_control.plant.corner_plants` gives the eight
  constant worst-case corners (tested as well).
* Gains: the corrected bounds of :mod:`tot_control.controllers` (eq. 44-45 as printed are not
  sufficient; see :func:`paper_simulation` with ``gains="paper"``). The ST-SMC is sampled with
  the implicit discretisation (``docs/control.md``); ``discretization="explicit"`` gives the
  forward-Euler law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel

from .controllers import (
    PID,
    SMC,
    STSMC,
    UncertaintyBounds,
    paper_smc_gain,
    paper_stsmc_gains,
    smc_gain,
    smc_gain_check,
    stsmc_gains,
)
from .plant import Disturbance, ParameterVariation, Plant
from .simulate import MeasurementNoise, SimulationResult, simulate

__all__ = [
    "Manoeuvre",
    "PAPER_MANOEUVRE",
    "PAPER_LAMBDA",
    "PAPER_DERATING",
    "PAPER_ETA",
    "PAPER_BOUND_OMEGA",
    "CONTROLLER_KINDS",
    "paper_model",
    "paper_bounds",
    "paper_plant",
    "paper_reference",
    "paper_controller",
    "paper_simulation",
    "feasible_derating",
    "derating_sweep",
    "PAPER_NOISE",
    "sampling_noise_study",
]


@dataclass(frozen=True)
class Manoeuvre:
    """A rest-to-rest heading change.

    Parameters
    ----------
    psi0, psi3 : float
        Initial and target heading (rad).
    r_max : float or None
        Yaw-rate limit of the reference (rad/s).
    t_end : float
        Simulated time (s).
    t_ref_start : float
        Time (s) at which the manoeuvre starts in the simulation.
    """

    psi0: float = 0.0
    psi3: float = 3.0 * math.pi
    r_max: float | None = 0.5
    t_end: float = 25.0
    t_ref_start: float = 0.0


PAPER_MANOEUVRE = Manoeuvre()
PAPER_LAMBDA = 2.0
PAPER_DERATING = 0.4
PAPER_ETA = {1: 0.5, 2: 0.5, 3: 3.0}
PAPER_BOUND_OMEGA = 1.0
"""Design bound (rad/s) on the frequency of the time-varying parameter errors."""

CONTROLLER_KINDS = ("smc", "smc-sat", "stsmc", "pid", "pid-ff")
PAPER_NOISE = MeasurementNoise(psi_std=1e-3, r_std=5e-3, seed=1)
"""Measurement noise of the sensitivity study: 1 mrad (0.06 deg) heading, 5 mrad/s rate."""


def _plan(*args: Any, **kwargs: Any) -> Any:
    from tot_closedform import plan  # imported lazily: the planner is a separate module

    return plan(*args, **kwargs)


def paper_model() -> YawModel:
    """The Section 5 vehicle (also the controller's estimate ``alpha_hat, a_hat, b_hat``)."""
    return YawModel.paper()


def paper_bounds(model: YawModel | None = None, uncertain: bool = True) -> UncertaintyBounds:
    """Eq. 46 bounds of Section 5: ``Omega = 0.2 alpha_hat``, ``Delta_a = 0.8 |a_hat|``,
    ``Delta_b = 0.8 |b_hat|``, ``D = 4`` N m (``|d'| <= 20`` N m/s), variations no faster than
    :data:`PAPER_BOUND_OMEGA`; all zero when ``uncertain`` is False (Simulation 1)."""
    m = paper_model() if model is None else model
    if not uncertain:
        return UncertaintyBounds()
    return UncertaintyBounds.relative(m, 0.2, 0.8, 0.8, D=4.0, D_rate=20.0,
                                      omega=PAPER_BOUND_OMEGA)


def paper_plant(model: YawModel | None = None, uncertain: bool = True,
                disturbance: Disturbance | None = None) -> Plant:
    """The true plant of Simulations 2-3 (time-varying errors at the full Section 5 size and
    the wave disturbance ``4 sin 5t`` on 10-15 s), or the exact model (Simulation 1)."""
    m = paper_model() if model is None else model
    if not uncertain:
        return Plant.exact(m) if disturbance is None else Plant(m, disturbance=disturbance)
    return Plant(
        m,
        alpha=ParameterVariation(amplitude=0.2, omega=0.5),
        a=ParameterVariation(amplitude=0.8, omega=0.7, phase=1.0),
        b=ParameterVariation(amplitude=0.8, omega=0.3, phase=2.0),
        disturbance=Disturbance() if disturbance is None else disturbance,
    )


def feasible_derating(model_hat: YawModel, bounds: UncertaintyBounds, r_max: float) -> float:
    """Largest torque derating ``k`` for which every admissible plant can follow the reference.

    A reference planned on ``model_hat.derated(k)`` satisfies
    ``rdot_d = a_hat r|r| + b_hat r + u_ref/alpha_hat``; a plant with ``alpha, a, b`` follows it
    exactly with ``u* = (alpha/alpha_hat) u_ref + alpha ((a_hat - a) r|r| + (b_hat - b) r) - d``.
    On the bang arcs ``|u_ref| = k |u_bound|`` and ``|r| <= r_max``, so the requirement
    ``|u*| <= |u_bound|`` for all plants gives
    ``k <= alpha_hat (|u_bound| - (alpha_hat + Omega)(Delta_a r_max^2 + Delta_b r_max) - D)
    / ((alpha_hat + Omega) |u_bound|)`` (the smaller over both bounds; 0 if none is feasible).
    """
    r_max = check_finite("r_max", r_max)
    if not r_max > 0.0:
        raise InvalidParameterError("r_max", r_max, "> 0 rad/s")
    am = model_hat.alpha + bounds.Omega
    hydro = am * (bounds.Delta_a * r_max**2 + bounds.Delta_b * r_max) + bounds.D
    ks = [model_hat.alpha * (ub - hydro) / (am * ub)
          for ub in (model_hat.u_max, -model_hat.u_min)]
    return max(0.0, min(1.0, *ks))


def paper_reference(derating: float = 1.0, manoeuvre: Manoeuvre = PAPER_MANOEUVRE,
                    model: YawModel | None = None) -> Any:
    """The time-optimal reference of the manoeuvre, planned with the torque bounds scaled by
    ``derating`` (``tot_closedform.plan``)."""
    m = paper_model() if model is None else model
    mm = m if derating == 1.0 else m.derated(derating)
    return _plan(mm, manoeuvre.psi0, manoeuvre.psi3, r_max=manoeuvre.r_max)


def paper_controller(kind: str, reference: Any, eta: float, bounds: UncertaintyBounds,
                     model_hat: YawModel | None = None, lam: float = PAPER_LAMBDA,
                     gains: str = "corrected", phi: float = 0.02, pid_omega: float = 2.0,
                     discretization: str = "implicit") -> SMC | STSMC | PID:
    """A controller of :data:`CONTROLLER_KINDS` with its gains from the bounds.

    ``gains="corrected"`` uses :func:`~tot_control.controllers.smc_gain` /
    :func:`~tot_control.controllers.stsmc_gains`; ``gains="paper"`` the printed eq. 44 / 45
    (eq. 45 evaluated at ``|s| = 0.055``). ``phi`` (rad/s) is the boundary layer of
    ``"smc-sat"``; the PID has a triple pole at ``-pid_omega`` (rad/s); ``discretization`` is
    the ST-SMC's (:class:`~tot_control.controllers.STSMC`).

    The paper's gains ask for more than the actuator leaves beside the reference torque (the
    paper does not check it): the helpers are called with ``on_excess="ignore"`` here and
    :func:`paper_simulation` records the check in its ``info``."""
    m = paper_model() if model_hat is None else model_hat
    if gains not in ("corrected", "paper"):
        raise InvalidParameterError("gains", gains, "'corrected' or 'paper'")
    if kind in ("smc", "smc-sat"):
        K = (smc_gain(m, bounds, eta, reference, on_excess="ignore") if gains == "corrected"
             else paper_smc_gain(bounds, eta, reference))
        return SMC(m, lam, K, phi=phi if kind == "smc-sat" else None)
    if kind == "stsmc":
        if gains == "corrected":
            K1, K2 = stsmc_gains(m, bounds, max(eta, 1e-9), reference, on_excess="ignore")
        else:
            K1, K2 = paper_stsmc_gains(bounds, eta, reference, 0.055)
        return STSMC(m, lam, K1, K2, discretization=discretization)
    if kind in ("pid", "pid-ff"):
        return PID.pole_placement(m, pid_omega, lam=lam, feedforward=kind == "pid-ff")
    raise InvalidParameterError("kind", kind, f"one of {CONTROLLER_KINDS}")


def paper_simulation(n: int, *, controller: str | None = None, gains: str = "corrected",
                     plant: Plant | None = None, derating: float | None = None,
                     eta: float | None = None, lam: float = PAPER_LAMBDA,
                     manoeuvre: Manoeuvre = PAPER_MANOEUVRE, dt: float = 1e-3,
                     controller_dt: float | None = None, noise: MeasurementNoise | None = None,
                     discretization: str = "implicit") -> SimulationResult:
    """Reproduce the paper's Simulation ``n`` (Section 5).

    1. SMC (sign, eq. 37-38), exact model, no disturbance, ``eta = 0.5``, reference at full
       torque.
    2. SMC (sign), uncertainties and the 10-15 s wave disturbance, ``eta = 0.5``, derated
       reference.
    3. ST-SMC (eq. 39), same conditions as 2, ``eta = 3``.

    Keyword arguments override the defaults: ``controller`` (one of :data:`CONTROLLER_KINDS`,
    e.g. ``paper_simulation(3, controller="smc")`` is SMC-sign under Simulation 3's conditions),
    ``gains`` ("corrected" or "paper"), ``plant`` (e.g. a corner of
    :func:`~tot_control.plant.corner_plants`; the gains are still designed from
    :func:`paper_bounds`), ``derating``, ``eta``, ``lam`` (1/s), ``manoeuvre``, ``dt``,
    ``controller_dt`` (s), ``noise``, ``discretization`` (the ST-SMC's, "implicit" or
    "explicit").
    """
    if n not in (1, 2, 3):
        raise InvalidParameterError("n", n, "1, 2 or 3")
    m = paper_model()
    uncertain = n != 1
    k = (1.0 if n == 1 else PAPER_DERATING) if derating is None else derating
    e = PAPER_ETA[n] if eta is None else eta
    kind = ("stsmc" if n == 3 else "smc") if controller is None else controller
    ref = paper_reference(k, manoeuvre, m)
    bounds = paper_bounds(m, uncertain)
    ctrl = paper_controller(kind, ref, e, bounds, m, lam=lam, gains=gains,
                            discretization=discretization)
    p = paper_plant(m, uncertain) if plant is None else plant
    label = f"Sim {n}: {ctrl.name}" + (" (paper gains)" if gains == "paper" else "")
    res = simulate(p, ctrl, ref, manoeuvre.t_end, dt=dt, controller_dt=controller_dt,
                   t_ref_start=manoeuvre.t_ref_start, noise=noise,
                   metric_window=(10.0, 15.0), label=label)
    info = dict(res.info or {})
    info.update({"simulation": n, "derating": k, "eta": e, "gains": gains,
                 "psi0": manoeuvre.psi0, "psi3": manoeuvre.psi3, "r_max": manoeuvre.r_max,
                 "uncertain": uncertain,
                 "actuator_headroom": _headroom_info(ctrl, ref, bounds),
                 "reference_switch_times": [float(x) for x in ref.switch_times]})
    return replace(res, info=info)


def _headroom_info(ctrl: Any, ref: Any, bounds: UncertaintyBounds) -> dict[str, float]:
    """What the controller's switching part asks against the actuator's headroom along the
    reference (input units)."""
    m = ctrl.model_hat
    if isinstance(ctrl, SMC):
        chk = smc_gain_check(m, ctrl.K, ref)
    else:  # the perturbation the integral (or the PID) must cancel
        chk = smc_gain_check(m, smc_gain(m, bounds, 0.0, ref, on_excess="ignore"), ref)
    return {"demand": chk.demand, "headroom": chk.headroom}


def derating_sweep(ks: Any, kind: str = "smc", n: int = 2) -> dict[float, float]:
    """``max |s|`` (rad/s) of Simulation ``n`` for each derating in ``ks`` (worst over the
    time-varying plant and the eight constant corners)."""
    from .plant import corner_plants

    out: dict[float, float] = {}
    m = paper_model()
    plants = [paper_plant(m), *corner_plants(m).values()]
    for k in np.atleast_1d(np.asarray(ks, dtype=float)).tolist():
        out[k] = max(paper_simulation(n, controller=kind, derating=k, plant=p).metrics.max_abs_s
                     for p in plants)
    return out


def sampling_noise_study(controller_dts: Any = (1e-3, 2e-3, 5e-3, 1e-2),
                         noise: MeasurementNoise = PAPER_NOISE,
                         kinds: Any = ("smc", "stsmc", "smc-sat")) -> dict[str, list[dict]]:
    """Simulation 3's conditions at several controller sample periods (s), without and with
    measurement noise: ``{kind: [{"controller_dt", "noise", "max_abs_s", "chattering_index",
    "rms_heading_error", "time_in_saturation"}, ...]}``. The gains are those of Simulation 3
    (continuous-time design), unchanged with the sample period."""
    out: dict[str, list[dict]] = {}
    for kind in kinds:
        rows = []
        for cdt in np.atleast_1d(np.asarray(controller_dts, dtype=float)).tolist():
            for nz in (None, noise):
                m = paper_simulation(3, controller=kind, controller_dt=cdt, noise=nz).metrics
                rows.append({"controller_dt": cdt, "noise": nz is not None,
                             "max_abs_s": m.max_abs_s, "chattering_index": m.chattering_index,
                             "rms_heading_error": m.rms_heading_error,
                             "time_in_saturation": m.time_in_saturation})
        out[kind] = rows
    return out
