"""The "true" yaw plant a tracking controller acts on (paper eq. 5 with eq. 46 uncertainties).

The controller knows an estimated :class:`~tot_closedform.model.YawModel` (``alpha_hat``,
``a_hat``, ``b_hat``); the plant integrates

``psi' = r``,  ``r' = a(t) r|r| + b(t) r + (sat(u) + d(t)) / alpha(t)``

(:func:`tot_closedform.dynamics.yaw_acceleration`) with true coefficients that differ from the
estimates by a constant offset or a sinusoidal variation (:class:`ParameterVariation`), an
external torque ``d(t)`` (:class:`Disturbance`, paper Section 5: ``4 sin(5 t)`` N m from 10 s
to 15 s), the actuator saturation at the true torque bounds ``[u_min, u_max]`` and, optionally,
actuator dynamics (:class:`tot_closedform.Actuator`). :class:`Plant` implements the plant
protocol of :mod:`tot_control.plants` (``docs/control.md``). Measurement noise is added by the
simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import holding_torque, yaw_acceleration
from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel

from .plants import Actuator, _check_actuator, actuator_rhs, is_symbolic

__all__ = ["ParameterVariation", "Disturbance", "Plant", "corner_plants"]


def _nonneg(name: str, value: float) -> float:
    v = check_finite(name, value)
    if v < 0.0:
        raise InvalidParameterError(name, value, ">= 0")
    return v


@dataclass(frozen=True)
class ParameterVariation:
    """Relative deviation of one true coefficient from its estimate.

    ``p(t) = p_hat * (1 + offset + amplitude * sin(omega * t + phase))``.

    Parameters
    ----------
    offset : float
        Constant relative offset (dimensionless), e.g. ``+0.2`` for a 20 % larger value.
    amplitude : float
        Relative amplitude of the sinusoidal part (dimensionless, ``>= 0``).
    omega : float
        Angular frequency of the sinusoidal part (rad/s, ``>= 0``).
    phase : float
        Phase of the sinusoidal part (rad).
    """

    offset: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", check_finite("offset", self.offset))
        object.__setattr__(self, "amplitude", _nonneg("amplitude", self.amplitude))
        object.__setattr__(self, "omega", _nonneg("omega", self.omega))
        object.__setattr__(self, "phase", check_finite("phase", self.phase))

    @property
    def max_relative(self) -> float:
        """Largest ``|p/p_hat - 1|`` over time (dimensionless)."""
        return abs(self.offset) + self.amplitude

    @property
    def max_relative_rate(self) -> float:
        """Largest ``|d/dt (p/p_hat)|`` (1/s)."""
        return self.amplitude * self.omega

    def factor(self, t: Any) -> Any:
        """``p(t)/p_hat`` (dimensionless), vectorised over ``t`` (s); CasADi ``t`` too."""
        if is_symbolic(t):
            if self.amplitude == 0.0:
                return 1.0 + self.offset
            return 1.0 + self.offset + self.amplitude * ca.sin(self.omega * t + self.phase)
        t = np.asarray(t, dtype=float)
        return 1.0 + self.offset + self.amplitude * np.sin(self.omega * t + self.phase)


@dataclass(frozen=True)
class Disturbance:
    """External yaw torque ``d(t) = amplitude * sin(omega * t + phase)`` on ``[t_on, t_off)``.

    The default is the paper's wave disturbance (Section 5): ``4 sin(5 t)`` N m from 10 s to
    15 s. The sine is of absolute time, as printed, so it switches on at ``4 sin(50) = -1.05``
    N m and off at ``4 sin(75) = -1.55`` N m (two small torque steps).

    Parameters
    ----------
    amplitude : float
        N m, ``>= 0`` (0: no disturbance).
    omega : float
        rad/s.
    t_on, t_off : float
        Window (s); ``t_off`` may be ``inf``.
    phase : float
        rad.
    """

    amplitude: float = 4.0
    omega: float = 5.0
    t_on: float = 10.0
    t_off: float = 15.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _nonneg("amplitude", self.amplitude))
        object.__setattr__(self, "omega", _nonneg("omega", self.omega))
        object.__setattr__(self, "phase", check_finite("phase", self.phase))
        t_on = float(self.t_on)
        t_off = float(self.t_off)
        if math.isnan(t_on) or math.isnan(t_off) or not t_off >= t_on:
            raise InvalidParameterError("t_off", self.t_off, f">= t_on = {self.t_on}")
        object.__setattr__(self, "t_on", t_on)
        object.__setattr__(self, "t_off", t_off)

    @classmethod
    def none(cls) -> Disturbance:
        """No disturbance."""
        return cls(amplitude=0.0)

    @property
    def bound(self) -> float:
        """``D >= |d(t)|`` (N m), eq. 46."""
        return self.amplitude

    @property
    def rate_bound(self) -> float:
        """``|d'(t)|`` bound inside the window (N m/s); the on/off steps are not included."""
        return self.amplitude * self.omega

    @property
    def window(self) -> tuple[float, float] | None:
        """``(t_on, t_off)``, or ``None`` when the amplitude is zero."""
        return None if self.amplitude == 0.0 else (self.t_on, self.t_off)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """``d(t)`` (N m), vectorised over ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        return np.where(self.active(t), self.wave(t), 0.0)

    def active(self, t: np.ndarray) -> np.ndarray:
        """True where ``t`` (s) is inside the window ``[t_on, t_off)``."""
        t = np.asarray(t, dtype=float)
        return (t >= self.t_on) & (t < self.t_off) & (self.amplitude > 0.0)

    def wave(self, t: Any) -> Any:
        """``amplitude sin(omega t + phase)`` (N m) regardless of the window; CasADi ``t``
        too."""
        if self.amplitude == 0.0:
            return 0.0 * t
        sin = ca.sin if is_symbolic(t) else np.sin
        return self.amplitude * sin(self.omega * t + self.phase)


@dataclass(frozen=True)
class Plant:
    """The true yaw dynamics seen by a controller that was designed on ``nominal``.

    Parameters
    ----------
    nominal : YawModel
        The estimated model (``alpha_hat, a_hat, b_hat``) and the *true* torque bounds.
    alpha, a, b : ParameterVariation
        Deviation of the true ``alpha`` (kg m^2), ``a`` (1/rad), ``b`` (1/s) from the estimates.
    disturbance : Disturbance
        External torque ``d(t)`` (N m).
    actuator : Actuator, optional
        Actuator dynamics between the (clipped) command and the torque the vehicle feels; the
        state is then ``(psi, r, torque)``.
    name : str
        A label for tables.
    """

    nominal: YawModel
    alpha: ParameterVariation = field(default_factory=ParameterVariation)
    a: ParameterVariation = field(default_factory=ParameterVariation)
    b: ParameterVariation = field(default_factory=ParameterVariation)
    disturbance: Disturbance = field(default_factory=Disturbance.none)
    actuator: Actuator | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.nominal, YawModel):
            raise InvalidParameterError("nominal", self.nominal, "a YawModel")
        _check_actuator(self.actuator)
        if self.alpha.max_relative >= 1.0:
            raise InvalidParameterError("alpha", self.alpha, "a variation with |offset| + "
                                        "amplitude < 1 (alpha must stay positive)")
        for name in ("a", "b"):
            if getattr(self, name).max_relative > 1.0:
                raise InvalidParameterError(name, getattr(self, name), "a variation with "
                                            "|offset| + amplitude <= 1 (damping must not "
                                            "change sign)")

    @classmethod
    def exact(cls, model: YawModel) -> Plant:
        """The plant equals the model: no parameter error, no disturbance (Simulation 1), and
        the model's actuator (``model.actuator``; none for an ideal one): a controller's
        command goes through its sign, limits, lag, rate limit and dead time, as the model
        says. (What :func:`tot_control.simulate` and ``tot_identify.synthesize_log`` fly when
        given a ``YawModel``.)"""
        return cls(nominal=model, actuator=model.actuator)

    @property
    def u_max(self) -> float:
        """True upper torque bound (N m)."""
        return self.nominal.u_max

    @property
    def u_min(self) -> float:
        """True lower torque bound (N m)."""
        return self.nominal.u_min

    def coefficients(self, t: Any) -> tuple[Any, Any, Any]:
        """True ``(alpha, a, b)`` at time(s) ``t`` (s), vectorised."""
        m = self.nominal
        return (m.alpha * self.alpha.factor(t), m.a * self.a.factor(t), m.b * self.b.factor(t))

    def saturate(self, u: float) -> float:
        """Clip a commanded torque to ``[u_min, u_max]`` (N m)."""
        return min(max(u, self.u_min), self.u_max)

    # ------------------------------------------------------------- the plant protocol
    @property
    def state_names(self) -> tuple[str, ...]:
        """``("psi", "r")``, and ``"torque"`` (the actuator's output) with an actuator."""
        return ("psi", "r") if self.actuator is None else ("psi", "r", "torque")

    def initial_state(self, psi0: float, r0: float) -> list[float]:
        """``[psi0, r0]`` (and the actuator at the torque that holds ``r0`` at ``t = 0``)."""
        x = [float(psi0), float(r0)]
        if self.actuator is not None:
            al, a, b = (float(v) for v in self.coefficients(np.asarray(0.0)))
            x.append(self.saturate(float(holding_torque(float(r0), a, b, al))))
        return x

    def outputs(self, x: Any) -> tuple[Any, Any]:
        """Heading (rad) and yaw rate (rad/s): the first two state components."""
        return x[0], x[1]

    def initial_command(self, x: Any) -> float:
        """The command that holds the actuator's torque where it is in ``x`` (what acts before
        the first command of a dead-time actuator arrives); 0 without an actuator."""
        if self.actuator is None:
            return 0.0
        return float(self.actuator.to_command(x[2]))

    def exogenous(self, t_mid: np.ndarray) -> np.ndarray:
        """The disturbance window as a per-step switch (1 on, 0 off) at the steps' midpoints
        ``t_mid`` (s), shape ``(1, len(t_mid))``: a window edge on a grid point acts on whole
        steps."""
        return self.disturbance.active(t_mid).astype(float)[None, :]

    def disturbance_torque(self, t: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """``d(t)`` (N m) at the grid times ``t``, switched by the per-step window ``w``."""
        on = self.disturbance.active(t) if w is None else np.asarray(w)[0] > 0.5
        return np.where(on, self.disturbance.wave(np.asarray(t, dtype=float)), 0.0)

    def derivative(self, t: Any, x: Any, u: Any, w: Any) -> list[Any]:
        """``(psi', r'[, torque'])`` of eq. 5 with the true coefficients at ``t`` (s), the
        clipped command ``u`` (N m) and the disturbance switched by ``w[0]``; any backend."""
        r = x[1]
        m = self.nominal
        al = m.alpha * self.alpha.factor(t)
        a = m.a * self.a.factor(t)
        b = m.b * self.b.factor(t)
        d = w[0] * self.disturbance.wave(t)
        if self.actuator is None:
            return [r, yaw_acceleration(r, u, a, b, al, d)]
        tq = x[2]
        return [r, yaw_acceleration(r, tq, a, b, al, d),
                actuator_rhs(self.actuator, tq, self.actuator.to_input(u))]

    def bounds(self) -> tuple[float, float, float, float]:
        """The eq. 46 bounds this plant satisfies: ``(Omega, D, Delta_a, Delta_b)``.

        ``Omega >= |alpha - alpha_hat|`` (kg m^2), ``D >= |d|`` (N m),
        ``Delta_a >= |a - a_hat|`` (1/rad), ``Delta_b >= |b - b_hat|`` (1/s)."""
        m = self.nominal
        return (m.alpha * self.alpha.max_relative, self.disturbance.bound,
                abs(m.a) * self.a.max_relative, abs(m.b) * self.b.max_relative)


def corner_plants(nominal: YawModel, rel_alpha: float = 0.2, rel_a: float = 0.8,
                  rel_b: float = 0.8, disturbance: Disturbance | None = None
                  ) -> dict[str, Plant]:
    """The eight constant-offset corners of the uncertainty box of eq. 46.

    Keys like ``"alpha+ a- b+"`` (``+``: the true value is larger in magnitude). ``a`` and ``b``
    are negative, so ``a+`` means more quadratic damping."""
    dist = Disturbance() if disturbance is None else disturbance
    out: dict[str, Plant] = {}
    for sa in (+1, -1):
        for sq in (+1, -1):
            for sl in (+1, -1):
                key = "alpha{} a{} b{}".format(*("+" if x > 0 else "-" for x in (sa, sq, sl)))
                out[key] = Plant(nominal, alpha=ParameterVariation(offset=sa * rel_alpha),
                                 a=ParameterVariation(offset=sq * rel_a),
                                 b=ParameterVariation(offset=sl * rel_b), disturbance=dist)
    return out
