"""A time-optimal heading autopilot: proximate time-optimal feedback on the yaw model.

The minimum-time feedback law of ``r' = a r|r| + b r + u/alpha`` is full input until the state
reaches the switching curve through the target, then full opposite input along it
(``docs/structure.md``). :class:`TimeOptimalAutopilot` makes it robust in the way of Workman's
proximate time-optimal servomechanism (PTOS, 1987), derived for this model in
``docs/autopilot.md``:

* the switching curve is the braking curve of a *derated* brake: the heading ``D(rho)`` a
  braking arc covers from rate ``rho`` to rest with the fraction ``braking_fraction`` of the
  braking input (and, when an uncertainty is declared, the weakest admissible plant), from the
  closed-form arc integrals (:func:`tot_closedform._arcs.seg`);
* a rate reference ``r_ref(d)`` of the heading still to go ``d`` follows the inverse ``R`` of
  that curve, ``r_ref = R(d) - Delta`` far from the target and ``r_ref = omega d`` in a small
  zone ``|d| <= d_l`` around it, joined with the same value *and* slope (so the command is
  continuous): ``R'(d_l) = omega`` gives ``R(d_l)`` as the smaller root of
  ``|a| R^2 + (|b| - omega) R + c = 0`` and ``Delta = R(d_l) - omega d_l``;
* a rate loop inverts the model: ``u = alpha (a_des - a r|r| - b r)`` with
  ``a_des = -r_ref'(d) r + k (r_ref(d) - r)``, clipped to ``[u_min, u_max]``. Far from the curve
  it saturates (full input: the time-optimal arc); on the curve it brakes with the derated
  authority plus a correction; near the target the closed loop of the model is linear with
  poles ``-omega`` and ``-k``.

Every measurement is handled without an exception: headings are unwrapped internally and
targets taken modulo 2 pi (shortest turn from the stopping point by default), a non-finite
measurement or a time that does not advance is replaced by the model's prediction, rates beyond
the model's terminal rates are just large rates (the braking arc exists from any rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from tot_closedform._arcs import seg
from tot_closedform.dynamics import holding_torque, yaw_acceleration
from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel

__all__ = ["AutopilotState", "BrakingCurve", "TimeOptimalAutopilot"]

_TWO_PI = 2.0 * math.pi
_PREDICTION_HORIZON = 50
"""Longest prediction over missed samples, in sample periods (beyond it the estimate waits)."""


def _wrap(x: float) -> float:
    """``x`` wrapped to ``(-pi, pi]`` (0 for a non-finite ``x``)."""
    if not math.isfinite(x):
        return 0.0
    y = math.fmod(x + math.pi, _TWO_PI)
    if y <= 0.0:
        y += _TWO_PI
    return y - math.pi


@dataclass(frozen=True)
class BrakingCurve:
    """One side of the PTOS rate reference (``docs/autopilot.md``), for positive rates.

    The braking arc ``rho' = -(A rho^2 + B rho + C)`` (``A = |a|``, ``B = |b|`` of the braking
    model, ``C`` its braking input over its inertia, rad/s^2) covers the heading
    ``D(rho) = int_0^rho x dx / (A x^2 + B x + C)`` from rate ``rho`` to rest. The reference is
    ``r_ref(d) = omega d`` for ``0 <= d <= d_l`` and ``R(d) - Delta`` beyond, ``R = D^-1``,
    capped at ``R_cap - Delta`` from ``d_cap = D(R_cap)`` on.

    Parameters
    ----------
    A : float
        Quadratic damping magnitude (1/rad), ``>= 0``.
    B : float
        Linear damping magnitude (1/s), ``>= 0``.
    C : float
        Braking acceleration at zero rate (rad/s^2), ``> 0``.
    omega : float
        Slope of the linear zone (1/s); must exceed ``B + 2 sqrt(A C)``.
    r_cap : float
        Largest rate of the curve (rad/s); ``inf`` only when ``A = B = 0``.
    """

    A: float
    B: float
    C: float
    omega: float
    r_cap: float
    r_l: float = field(init=False)
    d_l: float = field(init=False)
    delta: float = field(init=False)
    d_cap: float = field(init=False)

    def __post_init__(self) -> None:
        A, B, C, w = self.A, self.B, self.C, self.omega
        if not (A >= 0.0 and B >= 0.0 and C > 0.0):
            raise InvalidParameterError("C", C, "> 0 with A, B >= 0 (a braking arc)")
        w_min = self.omega_min(A, B, C)
        if not w > w_min:
            raise InvalidParameterError(
                "heading_bandwidth", w, f"> {w_min:.6g} 1/s = |b| + 2 sqrt(|a| c) of the "
                "braking model", detail="below it the linear zone cannot join the braking "
                "curve with a continuous slope (docs/autopilot.md)")
        p = w - B
        r_l = 2.0 * C / (p + math.sqrt(max(p * p - 4.0 * A * C, 0.0)))
        object.__setattr__(self, "r_l", r_l)
        d_l = self.distance(r_l)
        object.__setattr__(self, "d_l", d_l)
        object.__setattr__(self, "delta", r_l - w * d_l)
        object.__setattr__(self, "d_cap", self.distance(self.r_cap) if math.isfinite(
            self.r_cap) else math.inf)

    @staticmethod
    def omega_min(A: float, B: float, C: float) -> float:
        """Smallest linear-zone slope (1/s) that touches the curve: ``min g(x)/x``."""
        return B + 2.0 * math.sqrt(A * C)

    def g(self, rho: float) -> float:
        """Braking deceleration magnitude ``A rho^2 + B rho + C`` (rad/s^2) at ``rho >= 0``."""
        return (self.A * rho + self.B) * rho + self.C

    def distance(self, rho: float) -> float:
        """Heading (rad) covered by the braking arc from ``rho >= 0`` to rest."""
        if rho <= 0.0:
            return 0.0
        return seg(rho, 0.0, -self.A, -self.B, -self.C)[1]

    def inverse(self, d: float) -> float:
        """``R(d)``: the rate (rad/s) whose braking arc covers ``d >= 0`` rad."""
        if d <= 0.0:
            return 0.0
        if d >= self.d_cap:
            return self.r_cap
        C = self.C
        if self.A == 0.0 and self.B == 0.0:
            return math.sqrt(2.0 * C * d)
        lo, hi = 0.0, self.r_cap
        rho = min(math.sqrt(2.0 * C * d), 0.5 * hi)  # D(rho) <= rho^2/(2C): a lower bound
        for _ in range(100):
            F = self.distance(rho) - d
            if F > 0.0:
                hi = rho
            else:
                lo = rho
            if abs(F) <= 1e-14 * d:
                break
            new = rho - F * self.g(rho) / rho  # Newton: D'(rho) = rho / g(rho)
            if not lo < new < hi:
                new = 0.5 * (lo + hi)
            if abs(new - rho) <= 1e-15 * rho:
                rho = new
                break
            rho = new
        return rho

    def reference(self, d: float) -> tuple[float, float]:
        """``(r_ref, dr_ref/dd)`` (rad/s, 1/s) at ``d >= 0`` rad to go."""
        if d <= self.d_l:
            return self.omega * d, self.omega
        R = self.inverse(d)
        if R >= self.r_cap:
            return self.r_cap - self.delta, 0.0
        return R - self.delta, self.g(R) / R


class AutopilotState(NamedTuple):
    """The autopilot's memory between samples (see :meth:`TimeOptimalAutopilot.update`)."""

    started: bool
    """False before the first sample."""
    t: float
    """Time of the last sample (s)."""
    psi_raw: float
    """Last heading as measured (rad, possibly wrapped)."""
    psi: float
    """Last heading, unwrapped (rad), measured or predicted."""
    r: float
    """Last yaw rate (rad/s), measured or predicted."""
    target_raw: float
    """Target as last given (rad)."""
    target: float
    """Unwrapped target the turn is steering to (rad)."""
    u: float
    """Last command (input units)."""
    missed: int
    """Consecutive samples without a valid measurement."""


_FRESH = AutopilotState(False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)


@dataclass(frozen=True)
class TimeOptimalAutopilot:
    """Proximate time-optimal heading autopilot for a :class:`~tot_closedform.model.YawModel`
    (``docs/autopilot.md``).

    The command is in the model's input units (N m, or a rudder angle in rad when the model was
    identified from rudder logs), always a finite float in ``[u_min, u_max]``.

    Parameters
    ----------
    model : YawModel
        The planning model (``alpha, a, b`` and the input bounds).
    sample_time : float
        Nominal sample period (s), ``> 0``: sets the default rate-loop bandwidth and replaces
        a time step that is missing or does not advance.
    braking_fraction : float
        Fraction ``beta`` of the braking input the switching curve is computed with, in
        ``(0, 1]`` (default 0.9): the reserve ``1 - beta`` absorbs model errors.
    uncertainty : UncertaintyBounds, optional
        Declared model errors (``tot_control.controllers.UncertaintyBounds``): the curve then
        uses the weakest admissible brake (largest inertia, least damping, the disturbance
        against the brake), still with ``braking_fraction``.
    rate_bandwidth : float, optional
        Rate-loop bandwidth ``k`` (1/s); default ``min(0.3/sample_time, 0.45/T, 30)`` with
        ``T`` the actuator's lag plus the equivalent lag of its rate limit.
    heading_bandwidth : float, optional
        Slope ``omega`` of the linear zone (1/s), the slower closed-loop pole near the target;
        default ``max(k/2, 1.1 omega_min)`` with ``omega_min = |b| + 2 sqrt(|a| c)`` of the
        braking model (the smallest slope that joins the curve smoothly).
    actuator_lag : float
        Time constant of the actuator (s, ``>= 0``) the rate loop must stay below.
    actuator_rate_limit : float, optional
        Slew limit of the actuator (input units/s, ``> 0``). It counts as a further lag of
        ``(u_max - u_min) / (4 R)`` seconds in the default rate-loop bandwidth
        (``docs/autopilot.md``).
    turn : {"shortest", "positive", "negative"}
        Direction of a new turn: the shortest from the point where a full brake would stop
        (default), or always positive / negative.
    r_max : float, optional
        Yaw-rate limit (rad/s, ``> 0``): the rate reference is capped at it (bang, cruise at
        ``r_max``, brake along the curve, as the rate-limited optimum).
    """

    model: YawModel
    sample_time: float
    braking_fraction: float = 0.9
    uncertainty: Any = None
    rate_bandwidth: float | None = None
    heading_bandwidth: float | None = None
    actuator_lag: float = 0.0
    actuator_rate_limit: float | None = None
    turn: str = "shortest"
    r_max: float | None = None
    curves: tuple[BrakingCurve, BrakingCurve] = field(init=False, repr=False)
    _stop: tuple[BrakingCurve, BrakingCurve] = field(init=False, repr=False, compare=False)
    _memory: list[AutopilotState] = field(init=False, repr=False, compare=False)

    name = "TO-autopilot"

    def __post_init__(self) -> None:
        m = self.model
        if not isinstance(m, YawModel):
            raise InvalidParameterError("model", m, "a YawModel")
        h = check_finite("sample_time", self.sample_time)
        if not h > 0.0:
            raise InvalidParameterError("sample_time", self.sample_time, "> 0 s")
        beta = check_finite("braking_fraction", self.braking_fraction)
        if not 0.0 < beta <= 1.0:
            raise InvalidParameterError("braking_fraction", beta, "in (0, 1]")
        lag = check_finite("actuator_lag", self.actuator_lag)
        if lag < 0.0:
            raise InvalidParameterError("actuator_lag", lag, ">= 0 s")
        if self.turn not in ("shortest", "positive", "negative"):
            raise InvalidParameterError("turn", self.turn, "'shortest', 'positive' or "
                                        "'negative'")
        if self.r_max is not None:
            rm = check_finite("r_max", self.r_max)
            if not rm > 0.0:
                raise InvalidParameterError("r_max", self.r_max, "> 0 rad/s (None for none)")
            object.__setattr__(self, "r_max", rm)
        if self.actuator_rate_limit is not None:
            R = check_finite("actuator_rate_limit", self.actuator_rate_limit)
            if not R > 0.0:
                raise InvalidParameterError("actuator_rate_limit", R, "> 0 (None for none)")
            object.__setattr__(self, "actuator_rate_limit", R)
            lag_eq = lag + (m.u_max - m.u_min) / (4.0 * R)
        else:
            lag_eq = lag
        if self.rate_bandwidth is None:
            k = min(0.3 / h, 30.0, 0.45 / lag_eq if lag_eq > 0.0 else math.inf)
        else:
            k = check_finite("rate_bandwidth", self.rate_bandwidth)
            if not k > 0.0:
                raise InvalidParameterError("rate_bandwidth", k, "> 0 1/s")
        # the braking model of each side: (A, B, C) for a positive turn (brake with u_min)
        # and for a negative one (brake with u_max, seen mirrored)
        unc = self.uncertainty
        Om = getattr(unc, "Omega", 0.0) if unc is not None else 0.0
        if Om >= m.alpha:
            raise InvalidParameterError("uncertainty.Omega", Om, f"< alpha = {m.alpha}")
        Dd = getattr(unc, "D", 0.0) if unc is not None else 0.0
        A = max(abs(m.a) - (getattr(unc, "Delta_a", 0.0) if unc is not None else 0.0), 0.0)
        B = max(abs(m.b) - (getattr(unc, "Delta_b", 0.0) if unc is not None else 0.0), 0.0)
        sides = []
        for ub in (-m.u_min, m.u_max):
            Cb = beta * (ub - Dd) / (m.alpha + Om)
            if not Cb > 0.0:
                raise InvalidParameterError("uncertainty.D", Dd, f"< the braking input {ub}")
            sides.append((A, B, Cb))
        w_min = max(BrakingCurve.omega_min(*s) for s in sides)
        if self.heading_bandwidth is None:
            w = max(0.5 * k, 1.1 * w_min)
        else:
            w = check_finite("heading_bandwidth", self.heading_bandwidth)
        r_inf = max(m.terminal_rate_max, -m.terminal_rate_min)
        if math.isfinite(r_inf):
            cap = max(4.0 * r_inf, r_inf + 3.0 * (m.u_max - m.u_min) / (m.alpha * k))
        else:
            cap = math.inf
        curves = tuple(BrakingCurve(Aa, Bb, Cc, w, cap) for Aa, Bb, Cc in sides)
        stops = tuple(BrakingCurve(abs(m.a), abs(m.b), ub / m.alpha,
                                   BrakingCurve.omega_min(abs(m.a), abs(m.b), ub / m.alpha) + 1.0,
                                   cap) for ub in (-m.u_min, m.u_max))
        object.__setattr__(self, "sample_time", h)
        object.__setattr__(self, "braking_fraction", beta)
        object.__setattr__(self, "actuator_lag", lag)
        object.__setattr__(self, "rate_bandwidth", k)
        object.__setattr__(self, "heading_bandwidth", w)
        object.__setattr__(self, "curves", curves)
        object.__setattr__(self, "_stop", stops)
        object.__setattr__(self, "_memory", [_FRESH])

    # ------------------------------------------------------------------ the law
    @property
    def model_hat(self) -> YawModel:
        """The model (the name the other controllers use)."""
        return self.model

    def rate_reference(self, d: float) -> tuple[float, float]:
        """``(r_ref, dr_ref/dd)`` (rad/s, 1/s) with ``d`` (rad) still to go (signed)."""
        if d >= 0.0:
            r, s = self.curves[0].reference(d)
        else:
            r, s = self.curves[1].reference(-d)
        if self.r_max is not None and r > self.r_max:
            r, s = self.r_max, 0.0
        return (r, s) if d >= 0.0 else (-r, s)

    def stopping_heading(self, r: float) -> float:
        """Heading change (rad, signed) of a full brake from rate ``r`` to rest."""
        if r >= 0.0:
            return self._stop[0].distance(r)
        return -self._stop[1].distance(-r)

    def law(self, d: float, r: float) -> tuple[float, float]:
        """The command (input units, clipped) and the rate error ``r - r_ref`` (rad/s) with
        ``d`` (rad) to go at rate ``r`` (rad/s)."""
        m = self.model
        rr, slope = self.rate_reference(d)
        a_des = -slope * r + self.rate_bandwidth * (rr - r)
        u = m.alpha * a_des + holding_torque(r, m.a, m.b, m.alpha)
        if u != u:  # inf - inf for absurd rates: brake against the rate
            u = m.u_min if r > 0.0 else m.u_max
        return min(max(u, m.u_min), m.u_max), r - rr

    def _choose_target(self, psi: float, r: float, target: float) -> float:
        """The unwrapped heading to steer to for a new (raw) target."""
        if self.turn == "positive":
            return psi + math.fmod(target - psi, _TWO_PI) % _TWO_PI
        if self.turn == "negative":
            return psi - math.fmod(psi - target, _TWO_PI) % _TWO_PI
        stop = psi + self.stopping_heading(r)
        return stop + _wrap(target - stop)

    def _predict(self, psi: float, r: float, u: float, dt: float) -> tuple[float, float]:
        """Heading and rate ``dt`` s ahead on the model under the held ``u`` (Euler steps of
        at most one sample period: a predictor for a missed measurement, not a simulation)."""
        m = self.model
        dt = min(dt, _PREDICTION_HORIZON * self.sample_time)
        n = max(1, math.ceil(dt / self.sample_time))
        h = dt / n
        for _ in range(n):
            rn = r + h * yaw_acceleration(r, u, m.a, m.b, m.alpha)
            pn = psi + 0.5 * h * (r + rn)
            if not (math.isfinite(rn) and math.isfinite(pn)):
                break
            psi, r = pn, rn
        return psi, r

    # ------------------------------------------------------------------ the protocols
    def initial_state(self) -> AutopilotState:
        """Memory before the first sample."""
        return _FRESH

    def step(self, state: AutopilotState, t: float, psi: float, r: float, target: float
             ) -> tuple[float, float, AutopilotState]:
        """One sample, a pure function: ``(u, r - r_ref, next_state)``.

        ``t`` (s), ``psi`` (rad, wrapped or not), ``r`` (rad/s), ``target`` (rad, any
        multiple of 2 pi). Non-finite or missing values are replaced as described in the
        module docstring; nothing here raises."""
        try:
            t = float(t)
            psi = float(psi)
            r = float(r)
            target = float(target)
        except (TypeError, ValueError, OverflowError):
            t = psi = r = target = math.nan
        if not state.started:
            if not (math.isfinite(psi) and math.isfinite(r)):
                psi = 0.0 if not math.isfinite(psi) else psi
                r = 0.0 if not math.isfinite(r) else r
            tgt_raw = target if math.isfinite(target) else psi
            t0 = t if math.isfinite(t) else 0.0
            tgt = self._choose_target(psi, r, tgt_raw)
            u, err = self.law(tgt - psi, r)
            return u, err, AutopilotState(True, t0, psi, psi, r, tgt_raw, tgt, u, 0)
        dt = t - state.t if math.isfinite(t) else math.nan
        if not dt > 0.0:  # a repeated, backward or missing time stamp
            dt = self.sample_time
        t_new = state.t + dt
        if math.isfinite(psi) and math.isfinite(r):
            psi_u = state.psi + _wrap(psi - state.psi_raw)
            psi_raw, missed = psi, 0
        else:  # a missed sample: the model's prediction under the command held
            psi_u, r = self._predict(state.psi, state.r, state.u, dt)
            psi_raw = state.psi_raw + (psi_u - state.psi)
            missed = state.missed + 1
        tgt_raw, tgt = state.target_raw, state.target
        if math.isfinite(target) and abs(_wrap(target - state.target_raw)) > 1e-12:
            tgt_raw = target
            tgt = self._choose_target(psi_u, r, target)
        u, err = self.law(tgt - psi_u, r)
        return u, err, AutopilotState(True, t_new, psi_raw, psi_u, r, tgt_raw, tgt, u, missed)

    def update(self, state: AutopilotState, psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, AutopilotState]:
        """The controller protocol of :func:`tot_control.simulate`: ``psi_d`` is the target
        (a step command; for a trajectory reference the autopilot steers to ``psi_d`` of
        each sample), ``r_d`` and ``rdot_d`` are not used."""
        t = state.t + dt if state.started else 0.0
        return self.step(state, t, psi, r, psi_d)

    # ------------------------------------------------------------------ stateful use
    def command(self, t: float, psi: float, r: float, psi_target: float) -> float:
        """The command (input units) for the measurement at time ``t`` (s): heading ``psi``
        (rad), rate ``r`` (rad/s) and the target ``psi_target`` (rad, modulo 2 pi). Keeps its
        memory in the object; :meth:`reset` clears it."""
        u, _, st = self.step(self._memory[0], t, psi, r, psi_target)
        self._memory[0] = st
        return u

    def reset(self) -> None:
        """Forget the previous samples (the next :meth:`command` starts a new run)."""
        self._memory[0] = _FRESH

    @property
    def state(self) -> AutopilotState:
        """The memory :meth:`command` keeps."""
        return self._memory[0]
