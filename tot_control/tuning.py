"""The autopilot's braking reserve verified on a plant: :func:`tune_braking_fraction`.

:class:`~tot_control.TimeOptimalAutopilot` brakes along the curve of a *derated* brake, the
fraction ``beta`` of the model's (``braking_fraction``, default 0.9): the reserve ``1 - beta``
absorbs the model's errors. Where the yaw model cannot represent the vehicle, 10 % is not
enough. The NPS AUV is the measured case (``docs/autopilot.md`` section 9): its sway mode makes
it brake faster than its fitted yaw model at first and more weakly at the end, so a long turn
arrives with the rudder still at the brake and swings it back inside the hold.

:func:`tune_braking_fraction` flies the autopilot on a plant the user trusts more than the yaw
model (an identified coupled vehicle: ``tot_identify.fit_vehicle``) over a turn (default the
longest a shortest-turn autopilot flies, 180 deg) for fractions from 0.9 down, and returns the
first (largest) one whose turn lands without overshoot beyond ``overshoot_max`` and with the
actuator's output varying by less than ``hold_variation_max`` per second over the ``hold``
after the arrival. Each fraction is flown, not interpolated: the flights are not monotonic in
``beta`` (on REMUS behind a 10 deg/s fin 0.9 and 0.55 hold cleanly, 0.7 does not).
``YawModel.replace(braking_fraction=...)`` (``dataclasses.replace``) carries it; the vehicle
file keeps it and the autopilot takes it by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel

__all__ = ["FRACTIONS", "BrakingFractionResult", "BrakingTrial", "tune_braking_fraction"]

FRACTIONS = (0.9, 0.7, 0.55, 0.45, 0.35, 0.25)
"""The fractions tried, largest first (0.9 is the autopilot's default)."""


@dataclass(frozen=True)
class BrakingTrial:
    """One flight of :func:`tune_braking_fraction`.

    Attributes
    ----------
    braking_fraction : float
        ``beta`` flown.
    arrival_time : float
        First time (s) after which the heading stays within ``band`` of the target (``nan``:
        never).
    overshoot : float
        Largest heading beyond the target (rad).
    hold_variation : float
        Total variation of the actuator's output (the plant's ``delta`` or ``torque`` state,
        else the command) over the ``hold`` after the arrival, per second (its units/s; rad/s
        for a rudder); ``nan`` without an arrival.
    passed : bool
        Landed and stayed, overshoot and hold variation within the limits.
    """

    braking_fraction: float
    arrival_time: float
    overshoot: float
    hold_variation: float
    passed: bool


@dataclass(frozen=True)
class BrakingFractionResult:
    """What :func:`tune_braking_fraction` found (``scipy.optimize`` style).

    Attributes
    ----------
    braking_fraction : float or None
        The largest fraction verified; ``None`` when none was.
    success : bool
        A fraction was verified.
    status : int
        0 verified, 1 none of :data:`FRACTIONS` verified.
    message : str
        What was flown and decided.
    trials : tuple of BrakingTrial
        The flights, in the order flown.
    turn : float
        The turn flown (rad).
    """

    braking_fraction: float | None
    success: bool
    status: int
    message: str
    trials: tuple[BrakingTrial, ...]
    turn: float

    def model(self, model: YawModel) -> YawModel:
        """``model`` carrying the verified fraction (unchanged when none was verified)."""
        if self.braking_fraction is None:
            return model
        return replace(model, braking_fraction=self.braking_fraction)


def _output(res: Any) -> np.ndarray:
    """The actuator's output over a simulation: its state, else the command."""
    for name in ("delta", "torque"):
        if name in res.state_names:
            return res.x[:, res.state_names.index(name)]
    return np.asarray(res.u, dtype=float)


def tune_braking_fraction(model: YawModel, plant: Any, *, sample_time: float,
                          turn: float = math.pi, fractions: tuple[float, ...] = FRACTIONS,
                          overshoot_max: float = math.radians(0.3),
                          hold_variation_max: float = math.radians(0.9), hold: float = 20.0,
                          band: float = math.radians(0.5), **autopilot: Any
                          ) -> BrakingFractionResult:
    """The largest braking fraction of ``fractions`` with which
    :class:`~tot_control.TimeOptimalAutopilot` on ``model`` flies ``plant`` through ``turn``
    cleanly (module docstring; ``docs/autopilot.md`` section 9): tried from the largest down,
    the first that passes.

    Parameters
    ----------
    model : YawModel
        The autopilot's model (its actuator included).
    plant : plant
        What the autopilot flies (:mod:`tot_control.plants`: ``VehiclePlant`` of an identified
        coupled vehicle, driven by the command).
    sample_time : float
        The autopilot's sample period (s).
    turn : float
        Heading change flown from rest (rad, default pi: the longest shortest turn).
    fractions : tuple of float
        Fractions to try, each in ``(0, 1]``, tried largest first.
    overshoot_max : float
        Largest overshoot accepted (rad; default 0.3 deg).
    hold_variation_max : float
        Largest total variation per second of the actuator's output over the hold (its
        units/s; default 0.9 deg/s for a rudder angle in rad: give yours for a torque).
    hold : float
        Length (s) of the hold after the arrival, all of it simulated.
    band : float
        The arrival band (rad, default 0.5 deg).
    **autopilot
        Further arguments of :class:`~tot_control.TimeOptimalAutopilot` (not
        ``braking_fraction``).

    Returns
    -------
    BrakingFractionResult
    """
    from tot_closedform import plan

    from .autopilot import TimeOptimalAutopilot
    from .simulate import _fastest_lag, simulate

    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a YawModel")
    h = check_finite("sample_time", sample_time)
    if not h > 0.0:
        raise InvalidParameterError("sample_time", sample_time, "> 0 s")
    turn = check_finite("turn", turn)
    if turn == 0.0:
        raise InvalidParameterError("turn", turn, "a non-zero heading change (rad)")
    fr = tuple(sorted((check_finite("fractions", f) for f in fractions), reverse=True))
    if not fr or not all(0.0 < f <= 1.0 for f in fr):
        raise InvalidParameterError("fractions", list(fractions), "fractions in (0, 1]")
    for name, v in (("overshoot_max", overshoot_max), ("hold_variation_max",
                                                       hold_variation_max), ("hold", hold),
                    ("band", band)):
        if not check_finite(name, v) > 0.0:
            raise InvalidParameterError(name, v, "> 0")
    if "braking_fraction" in autopilot:
        raise InvalidParameterError("braking_fraction", autopilot["braking_fraction"],
                                    "not given: it is what is tuned")
    sg = 1.0 if turn > 0.0 else -1.0
    # long enough for the slowest fraction: the ideal-actuator optimum, slowed by the derating,
    # plus the fin's reversal and the hold
    t_plan = float(plan(model, 0.0, turn).duration)
    # the plant's integration step: a tenth of the sample, no longer than the plant's fastest
    # actuator lag (simulate's RK4 limit), a whole fraction of the sample
    step = h / 10.0
    lag = _fastest_lag(plant)
    if lag is not None:
        step = min(step, lag)
    dt = h / math.ceil(h / step - 1e-9)
    trials: list[BrakingTrial] = []

    def fly(beta: float) -> BrakingTrial:
        ap = TimeOptimalAutopilot(model, sample_time=h, braking_fraction=beta, **autopilot)
        t_end = t_plan / beta + 10.0 + hold
        res = simulate(plant, ap, turn, t_end, dt=dt, controller_dt=h, band=band,
                       metric_window=None)
        arr = float(res.metrics.arrival_time)
        over = float(res.metrics.overshoot)
        var = math.nan
        ok = False
        if math.isfinite(arr) and res.t[-1] - arr >= hold - 1e-9:
            sel = (res.t >= arr) & (res.t <= arr + hold)
            var = float(np.sum(np.abs(np.diff(_output(res)[sel])))) / hold
            stays = bool(np.max(np.abs(sg * (res.psi[res.t >= arr] - turn))) <= band)
            ok = stays and over <= overshoot_max and var < hold_variation_max
        trial = BrakingTrial(beta, arr, over, var, ok)
        trials.append(trial)
        return trial

    chosen = next((beta for beta in fr if fly(beta).passed), None)
    flown = ", ".join(f"{t.braking_fraction:g}: overshoot {math.degrees(t.overshoot):.3f} deg, "
                      f"hold {t.hold_variation:.4g}/s{'' if t.passed else ' (fails)'}"
                      for t in trials)
    lim = (f"overshoot <= {math.degrees(overshoot_max):g} deg, hold variation < "
           f"{hold_variation_max:.4g}/s over {hold:g} s, a {math.degrees(turn):g} deg turn")
    if chosen is None:
        return BrakingFractionResult(None, False, 1, f"no braking fraction verified ({lim}): "
                                     + flown, tuple(trials), turn)
    return BrakingFractionResult(chosen, True, 0, f"braking fraction {chosen:g} verified "
                                 f"({lim}): " + flown, tuple(trials), turn)
