"""A time-optimal heading autopilot: proximate time-optimal feedback on the yaw model and its
actuator.

The minimum-time feedback law of ``r' = a r|r| + b r + u/alpha`` is full input until the state
reaches the switching curve through the target, then full opposite input along it
(``docs/structure.md``). :class:`TimeOptimalAutopilot` makes it robust in the way of Workman's
proximate time-optimal servomechanism (PTOS, 1987) and extends it to the actuator of the model
(lag, rate limit, dead time), derived in ``docs/autopilot.md``:

* the switching curve is the braking curve of a *derated* brake (``braking_fraction``; with a
  declared uncertainty the weakest admissible plant), from the closed-form arc integrals, ending
  behind a slow actuator with the release of the input to zero
  (:class:`~tot_control.braking.BrakingCurve`);
* a rate reference ``r_ref(d)`` of the heading still to go ``d`` follows the inverse of that
  curve far from the target and is linear, ``omega d``, near it, joined with the same value
  and slope;
* the actuator's reversal is accounted for by evaluating the law at the state the vehicle
  reaches when the input has moved, as fast as the actuator allows, from its present value
  to the curve's braking input (:func:`~tot_control.braking.transition_state`): the switching
  surface of the third-order system (heading, rate, input);
* a rate loop inverts the model, ``u = alpha (a_des - a r|r| - b r)``,
  ``a_des = -r_ref'(d) r + k (r_ref(d) - r)``, and the command is the one that places the
  actuator's input at ``u`` one sample later (:meth:`~tot_control.braking.InputDynamics.place`);
  the applied input is estimated from the past commands through the actuator model (or
  measured), a dead time is bridged by predicting the state over it.

The output is the *command* (the actuator's command units: its sign applied, within
``model.command_bounds``). Every measurement is handled without an exception: headings are
unwrapped internally and targets taken modulo 2 pi (shortest turn from the stopping point by
default), a non-finite measurement or a time that does not advance is replaced by the model's
prediction, rates beyond the model's terminal rates are just large rates.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from tot_closedform.actuator import Actuator
from tot_closedform.dynamics import holding_torque
from tot_closedform.errors import ActuatorModelWarning, InvalidParameterError, check_finite
from tot_closedform.model import YawModel

from .braking import BrakingCurve, InputDynamics, Release, braking_distance, transition_state

__all__ = ["AutopilotDesign", "AutopilotSession", "AutopilotState", "BrakingCurve",
           "TimeOptimalAutopilot"]

_TWO_PI = 2.0 * math.pi
_PREDICTION_HORIZON = 50
"""Longest prediction over missed samples, in sample periods (beyond it the estimate waits)."""
_MODEL = "model"
DEFAULT_BRAKING_FRACTION = 0.9
"""``braking_fraction`` without an argument or a verified fraction on the model."""
_KAPPA = 10.0
"""Largest rate-loop bandwidth by default, as a multiple of the model's own bandwidth
(``docs/autopilot.md``, "Defaults")."""
_DELAY_GAIN = 0.2
_HOLD_SCALE = 1e-3
"""Heading error (rad, 0.057 deg: the scale of a tight settling band) up to which the linear
hold loop's input step is reached by the actuator's rate limit within the loop's time constant
``1/k`` (``docs/autopilot.md`` section 3: ``k <= (2 R / (alpha d_s))^(1/3)``)."""
"""Largest product of the default rate-loop bandwidth and a declared dead time."""


def _wrap(x: float) -> float:
    """``x`` wrapped to ``(-pi, pi]`` (0 for a non-finite ``x``)."""
    if not math.isfinite(x):
        return 0.0
    y = math.fmod(x + math.pi, _TWO_PI)
    if y <= 0.0:
        y += _TWO_PI
    return y - math.pi


class AutopilotState(NamedTuple):
    """The autopilot's memory between samples (see :meth:`TimeOptimalAutopilot.step`)."""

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
    """Target of the actuator in force after the last sample (model input units: the last
    command mapped through the actuator's sign)."""
    missed: int
    """Consecutive samples without a valid measurement."""
    y: float = 0.0
    """Applied input at ``t`` (model input units), estimated through the actuator model or
    measured."""
    pending: tuple[tuple[float, float], ...] = ()
    """Commands given but not yet acting (a dead time): ``(time it acts, input target)``."""


_FRESH = AutopilotState(False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)


@dataclass(frozen=True)
class AutopilotDesign:
    """The values a :class:`TimeOptimalAutopilot` runs with, resolved from its configuration
    (defaults computed, the actuator taken from the model or the arguments).

    Attributes
    ----------
    actuator : Actuator or None
        The actuator the law accounts for (None: ideal, the command is the input).
    input : InputDynamics
        Its lag and rate limit in the model's input units, with the model's input bounds.
    sign : int
        The command is ``sign`` times the model's input.
    command_bounds : (float, float)
        The command interval (command units).
    delay : float
        Dead time (s) bridged by prediction.
    rate_bandwidth : float
        ``k`` (1/s).
    heading_bandwidth : float
        ``omega`` (1/s).
    curves : (BrakingCurve, BrakingCurve)
        The rate reference's two sides: positive turns (brake with ``u_min``), negative turns
        (brake with ``u_max``, seen mirrored).
    stops : (BrakingCurve, BrakingCurve)
        The full brakes (no derating) that choose a turn's direction.
    """

    actuator: Actuator | None
    input: InputDynamics
    sign: int
    command_bounds: tuple[float, float]
    delay: float
    rate_bandwidth: float
    heading_bandwidth: float
    curves: tuple[BrakingCurve, BrakingCurve]
    stops: tuple[BrakingCurve, BrakingCurve]
    sample_time: float
    r_max: float | None
    sides: tuple[InputDynamics, InputDynamics]
    alpha_c: float
    braking_fraction: float = DEFAULT_BRAKING_FRACTION
    """``beta`` in force (the argument, else the model's verified fraction, else 0.9)."""


@dataclass(frozen=True)
class TimeOptimalAutopilot:
    """Proximate time-optimal heading autopilot for a :class:`~tot_closedform.model.YawModel`
    and its actuator (``docs/autopilot.md``).

    The configuration stays as given; :attr:`design` holds the values it resolves to. The
    object is immutable: :meth:`step` and :meth:`update` are pure functions of an explicit
    :class:`AutopilotState`, and :meth:`session` gives a stateful ``command()`` interface.

    The output is the command in the actuator's command units (``actuator.to_command`` of the
    model's input), always a finite float in ``model.command_bounds`` (the actuator's).

    Parameters
    ----------
    model : YawModel
        The planning model (``alpha, a, b``, the input bounds and ``model.actuator``).
    sample_time : float
        Nominal sample period (s), ``> 0``: sets the default rate-loop bandwidth, the sample
        over which the command places the input, and replaces a time step that is missing or
        does not advance.
    braking_fraction : float, optional
        Fraction ``beta`` of the braking input the switching curve is computed with, in
        ``(0, 1]``: the reserve ``1 - beta`` absorbs model errors. Behind a slow actuator the
        release of the input before rest is derated by the same fraction. Default: the
        model's verified :attr:`~tot_closedform.YawModel.braking_fraction` when it has one
        (:func:`~tot_control.tune_braking_fraction`), else 0.9.
    uncertainty : UncertaintyBounds, optional
        Declared model errors (``tot_control.controllers.UncertaintyBounds``): the curve then
        uses the weakest admissible brake (largest inertia, least damping, the disturbance
        against the brake), still with ``braking_fraction``.
    rate_bandwidth : float, optional
        Rate-loop bandwidth ``k`` (1/s); default ``min(0.3/sample_time, 30)``.
    heading_bandwidth : float, optional
        Slope ``omega`` of the linear zone (1/s), the slower closed-loop pole near the target;
        default ``max(k/2, 1.1 omega_min)`` with ``omega_min`` the smallest slope of the
        braking curve (``|b| + 2 sqrt(|a| c)`` without an actuator).
    actuator : Actuator or None, optional
        The actuator to account for; default the model's (``model.actuator``; a model without
        one is taken as ideal, with a warning). ``None`` declares an ideal actuator.
    actuator_lag : float, optional
        Overrides the actuator's lag (s, ``>= 0``).
    actuator_rate_limit : float, optional
        Overrides the actuator's rate limit (model input units/s, ``> 0``; ``inf`` for none).
    turn : {"shortest", "positive", "negative"}
        Direction of a new turn: the shortest from the point where a full brake would stop
        (default), or always positive / negative.
    r_max : float, optional
        Yaw-rate limit (rad/s, ``> 0``): the rate reference is capped at it (bang, cruise at
        ``r_max``, brake along the curve, as the rate-limited optimum).

    Warns
    -----
    ActuatorModelWarning
        Once, at construction, when the actuator comes from a model that has none.
    """

    model: YawModel
    sample_time: float
    braking_fraction: float | None = None
    uncertainty: Any = None
    rate_bandwidth: float | None = None
    heading_bandwidth: float | None = None
    actuator: Any = _MODEL
    actuator_lag: float | None = None
    actuator_rate_limit: float | None = None
    turn: str = "shortest"
    r_max: float | None = None
    design: AutopilotDesign = field(init=False, repr=False, compare=False)

    name = "TO-autopilot"

    def __post_init__(self) -> None:
        object.__setattr__(self, "design", _resolve(self))

    # ------------------------------------------------------------------ the law
    @property
    def model_hat(self) -> YawModel:
        """The model (the name the other controllers use)."""
        return self.model

    def rate_reference(self, d: float) -> tuple[float, float]:
        """``(r_ref, dr_ref/dd)`` (rad/s, 1/s) with ``d`` (rad) still to go (signed)."""
        des = self.design
        if d >= 0.0:
            r, s = des.curves[0].reference(d)
        else:
            r, s = des.curves[1].reference(-d)
        if des.r_max is not None and r > des.r_max:
            r, s = des.r_max, 0.0
        return (r, s) if d >= 0.0 else (-r, s)

    def stopping_heading(self, r: float, y: float | None = None) -> float:
        """Heading change (rad, signed) of a full brake from rate ``r`` (and the applied input
        ``y``, model input units: its reversal first) to rest."""
        des = self.design
        m = self.model
        psi = 0.0
        if y is not None and r != 0.0 and not des.input.ideal:
            # the input reverses to the full brake first (to within 0.1 % of the range)
            yb = (m.u_min if r > 0.0 else m.u_max) * 0.999
            psi, r1, _ = transition_state(des.input, m.a, m.b, m.alpha, r, y, yb)
            if r1 * r <= 0.0:  # stopped during the reversal (approximately there)
                return psi
            r = r1
        if r >= 0.0:
            return psi + des.stops[0].distance(r)
        return psi - des.stops[1].distance(-r)

    def rate_loop(self, d: float, r: float) -> tuple[float, float]:
        """The input of the PTOS rate loop (model input units, clipped) with ``d`` (rad) to go
        at rate ``r`` (rad/s), and the rate error ``r - r_ref``: the curve's input
        ``u_c = alpha (-r_ref' r) + holding_torque(r)`` plus ``alpha k (r_ref - r)``, the latter
        no larger than the excess the actuator can remove before the rate meets the reference
        (``InputDynamics.excess_inverse``; ``docs/autopilot.md``)."""
        m = self.model
        des = self.design
        act = des.input
        rr, slope = self.rate_reference(d)
        e = rr - r
        u_c = m.alpha * (-slope * r) + holding_torque(r, m.a, m.b, m.alpha)
        lin = m.alpha * des.rate_bandwidth * e
        if act.ideal:
            u = u_c + lin
        else:
            span = m.u_max - m.u_min
            u_c = min(max(u_c, m.u_min + 0.01 * span), m.u_max - 0.01 * span)
            x = act.excess_inverse(m.alpha * e, u_c)
            u = u_c + (lin if abs(lin) < abs(x) else x)
        if u != u:  # inf - inf for absurd rates: brake against the rate
            u = m.u_min if r > 0.0 else m.u_max
        return min(max(u, m.u_min), m.u_max), -e

    def switching_input(self, d: float, r: float) -> float:
        """The largest input (model input units; the smallest for ``d < 0``) from which the
        braking manoeuvre still stops at the target (``docs/autopilot.md``): the switching
        surface ``d = D(r, y)`` solved for ``y`` by bisection (``D`` increases with ``y``);
        the full brake when even that overshoots, the full opposite input when nothing
        does."""
        des = self.design
        sg = 1.0 if d >= 0.0 else -1.0
        k = 0 if sg > 0 else 1
        curve, side = des.curves[k], des.sides[k]
        D, Rr = sg * d, sg * r
        lo, hi = side.lo * (1.0 - 1e-6), side.hi * (1.0 - 1e-6)

        def sigma(u: float) -> float:
            return braking_distance(curve, side, des.alpha_c, Rr, u) - D

        if sigma(hi) <= 0.0:
            return sg * side.hi
        if sigma(lo) >= 0.0:
            return sg * side.lo
        tol = 1e-7 * (side.hi - side.lo)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if sigma(mid) > 0.0:
                hi = mid
            else:
                lo = mid
        return sg * lo

    def release_input(self, d: float, r: float) -> float:
        """The most braking input (model input units, signed like the brake) from which the
        fastest release still ends at rest, not before, at rate ``r`` towards ``d``; no bound
        (``-inf`` / ``inf``) when the vehicle is not moving towards the target."""
        des = self.design
        sg = 1.0 if d >= 0.0 else -1.0
        rel = des.curves[0 if sg > 0 else 1].release
        Rr = sg * r
        if rel is None or not Rr > 0.0:
            return -sg * math.inf
        return sg * rel.input_at_rate(Rr)

    def law(self, d: float, r: float, y: float = 0.0) -> tuple[float, float, float]:
        """``(u, c, r - r_ref)`` with ``d`` (rad) to go at rate ``r`` (rad/s) and the applied
        input ``y`` (model input units): the input the law asks (clipped), the actuator
        target that moves the input towards it over one sample as fast as the actuator
        allows (model input units) and the rate error (rad/s).

        Without actuator dynamics this is the PTOS rate loop. Behind a lag or a rate limit,
        outside the linear zone, the rate loop's input is bounded above by the switching input
        and below by the release input of the state one sample ahead (``docs/autopilot.md``):
        ``u = max(u_release, min(u_loop, u_switch))``."""
        des = self.design
        act = des.input
        h = des.sample_time
        u, err = self.rate_loop(d, r)
        if act.ideal:
            return u, u, err
        k = 0 if d >= 0.0 else 1
        m = self.model
        outside = abs(d) > des.curves[k].d_l
        # an anti-damped model is unstable near rest: there the switching input bounds the
        # linear zone too (docs/autopilot.md, section 5)
        if outside or m.b > 0.0:
            sg = 1.0 if d >= 0.0 else -1.0
            # the state one sample ahead under the input held: the decision acts for a sample
            acc = m.a * r * abs(r) + m.b * r + y / m.alpha
            r1 = r + h * acc
            d1 = d - h * (r + 0.5 * h * acc)
            if sg * d1 > 0.0:
                u_sw = self.switching_input(d1, r1)
                u_rel = self.release_input(d1, r1) if outside else -sg * math.inf
                if sg > 0.0:
                    u = max(u_rel, min(u, u_sw))
                else:
                    u = min(u_rel, max(u, u_sw))
        c = act.place(y, act.advance_towards(y, u, h), h)
        return u, c, err

    def _choose_target(self, psi: float, r: float, target: float, y: float) -> float:
        """The unwrapped heading to steer to for a new (raw) target."""
        if self.turn == "positive":
            return psi + math.fmod(target - psi, _TWO_PI) % _TWO_PI
        if self.turn == "negative":
            return psi - math.fmod(psi - target, _TWO_PI) % _TWO_PI
        stop = psi + self.stopping_heading(r, y)
        return stop + _wrap(target - stop)

    def _advance(self, psi: float, r: float, y: float, u: float,
                 pending: tuple[tuple[float, float], ...], t0: float, t1: float
                 ) -> tuple[float, float, float, float, tuple[tuple[float, float], ...]]:
        """The model and its actuator from ``t0`` to ``t1`` (s): heading, rate, applied input,
        the actuator target in force and the commands still pending at ``t1``. RK4 steps of at
        most a sample period (and a quarter of the lag), the input exact on each step; beyond
        :data:`_PREDICTION_HORIZON` samples the heading and rate wait and the input settles on
        the last target."""
        span = t1 - t0
        span_max = _PREDICTION_HORIZON * self.design.sample_time
        # commands by their time from t0 (relative: a time stamp of any size keeps its steps)
        rel = [(ta - t0, c) for ta, c in pending]
        psi, r, y, u, left = self._integrate(psi, r, y, u, rel, min(span, span_max))
        if span > span_max:
            while left and left[0][0] <= span:
                u = left.pop(0)[1]
            y = self.design.input.response(y, u, span - span_max)
        return psi, r, y, u, tuple((ta + t0, c) for ta, c in left)

    def _integrate(self, psi: float, r: float, y: float, u: float,
                   pend: list[tuple[float, float]], span: float
                   ) -> tuple[float, float, float, float, list[tuple[float, float]]]:
        """:meth:`_advance` over ``span`` s, the pending commands' times relative."""
        des = self.design
        m = self.model
        act = des.input
        hmax = des.sample_time if act.T == 0.0 else min(des.sample_time, 0.25 * act.T)
        t = 0.0
        while t < span:
            t_next = span
            if pend and pend[0][0] < span:
                t_next = max(pend[0][0], t)
            if t_next > t:
                n = max(1, math.ceil((t_next - t) / hmax - 1e-9))
                h = (t_next - t) / n
                for _ in range(n):
                    ym = act.response(y, u, 0.5 * h)
                    y1 = act.response(y, u, h)
                    k1 = m.a * r * abs(r) + m.b * r + y / m.alpha
                    r2 = r + 0.5 * h * k1
                    k2 = m.a * r2 * abs(r2) + m.b * r2 + ym / m.alpha
                    r3 = r + 0.5 * h * k2
                    k3 = m.a * r3 * abs(r3) + m.b * r3 + ym / m.alpha
                    r4 = r + h * k3
                    k4 = m.a * r4 * abs(r4) + m.b * r4 + y1 / m.alpha
                    pn = psi + h * (r + h * (k1 + k2 + k3) / 6.0)
                    rn = r + h * (k1 + 2.0 * (k2 + k3) + k4) / 6.0
                    if not (math.isfinite(rn) and math.isfinite(pn)):
                        return psi, r, y, u, pend
                    psi, r, y = pn, rn, y1
                t = t_next
            while pend and pend[0][0] <= t:
                u = pend.pop(0)[1]
        return psi, r, y, u, pend

    # ------------------------------------------------------------------ the protocols
    def initial_state(self) -> AutopilotState:
        """Memory before the first sample."""
        return _FRESH

    def step(self, state: AutopilotState, t: float, psi: float, r: float, target: float,
             applied: float | None = None) -> tuple[float, float, AutopilotState]:
        """One sample, a pure function: ``(command, r1 - r_ref, next_state)``.

        ``t`` (s), ``psi`` (rad, wrapped or not), ``r`` (rad/s), ``target`` (rad, any
        multiple of 2 pi); ``applied``: the measured applied input (model input units), if
        any, else it is estimated from the past commands. Non-finite or missing values are
        replaced as described in the module docstring; nothing here raises."""
        des = self.design
        m = self.model
        try:
            t = float(t)
            psi = float(psi)
            r = float(r)
            target = float(target)
        except (TypeError, ValueError, OverflowError):
            t = psi = r = target = math.nan
        meas_y = None
        if applied is not None:
            try:
                meas_y = float(applied)
            except (TypeError, ValueError, OverflowError):
                meas_y = None
            if meas_y is not None and not math.isfinite(meas_y):
                meas_y = None
        if not state.started:
            if not (math.isfinite(psi) and math.isfinite(r)):
                psi = 0.0 if not math.isfinite(psi) else psi
                r = 0.0 if not math.isfinite(r) else r
            tgt_raw = target if math.isfinite(target) else psi
            t0 = t if math.isfinite(t) else 0.0
            # the input before the first command: measured, or the one that holds the rate
            y0 = meas_y if meas_y is not None else (
                0.0 if des.input.ideal else min(max(holding_torque(r, m.a, m.b, m.alpha),
                                                    m.u_min), m.u_max))
            st = AutopilotState(True, t0, psi, psi, r, tgt_raw, psi, y0, 0, y0, ())
            tgt = self._choose_target(psi, r, tgt_raw, y0)
            return self._command(st._replace(target=tgt))
        dt = t - state.t if math.isfinite(t) else math.nan
        if not dt > 0.0:  # a repeated, backward or missing time stamp
            dt = des.sample_time
        t_new = state.t + dt
        pp, pr, y, u_in, pend = self._advance(state.psi, state.r, state.y, state.u,
                                              state.pending, state.t, t_new)
        if meas_y is not None:
            y = meas_y
        if math.isfinite(psi) and math.isfinite(r):
            psi_u = state.psi + _wrap(psi - state.psi_raw)
            psi_raw, missed = psi, 0
        elif state.missed < _PREDICTION_HORIZON:  # a missed sample: the model's prediction
            psi_u, r = pp, pr
            psi_raw = state.psi_raw + (psi_u - state.psi)
            missed = state.missed + 1
        else:  # too long without a measurement: the estimate waits
            psi_u, r, psi_raw, missed = state.psi, state.r, state.psi_raw, state.missed + 1
        tgt_raw, tgt = state.target_raw, state.target
        if math.isfinite(target) and abs(_wrap(target - state.target_raw)) > 1e-12:
            tgt_raw = target
            tgt = self._choose_target(psi_u, r, target, y)
        st = AutopilotState(True, t_new, psi_raw, psi_u, r, tgt_raw, tgt, u_in, missed, y, pend)
        return self._command(st)

    def _command(self, st: AutopilotState) -> tuple[float, float, AutopilotState]:
        """The command for the state ``st`` (the measurement folded in), and the next state."""
        des = self.design
        psi, r, y, u_in, pend = st.psi, st.r, st.y, st.u, st.pending
        if des.delay > 0.0:  # the state when the new command will act
            psi, r, y, u_in, _ = self._advance(psi, r, y, u_in, pend, st.t, st.t + des.delay)
        _, c, err = self.law(st.target - psi, r, y)
        if des.delay > 0.0:
            pend = (*pend, (st.t + des.delay, c))
            nxt = st._replace(pending=pend)
        else:
            nxt = st._replace(u=c)
        cmd = c if des.sign > 0 else -c
        lo, hi = des.command_bounds
        return min(max(cmd, lo), hi), err, nxt

    def update(self, state: AutopilotState, psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, AutopilotState]:
        """The controller protocol of :func:`tot_control.simulate`: ``psi_d`` is the target
        (a step command; for a trajectory reference the autopilot steers to ``psi_d`` of
        each sample), ``r_d`` and ``rdot_d`` are not used."""
        t = state.t + dt if state.started else 0.0
        return self.step(state, t, psi, r, psi_d)

    def session(self) -> AutopilotSession:
        """A stateful interface: ``session.command(t, psi, r, target)``."""
        return AutopilotSession(self)


class AutopilotSession:
    """The stateful use of a :class:`TimeOptimalAutopilot`: :meth:`command` keeps the
    autopilot's memory in :attr:`state` (explicit and replaceable), :meth:`reset` clears it."""

    def __init__(self, autopilot: TimeOptimalAutopilot) -> None:
        self.autopilot = autopilot
        self.state: AutopilotState = autopilot.initial_state()

    def command(self, t: float, psi: float, r: float, psi_target: float,
                applied: float | None = None) -> float:
        """The command (command units) for the measurement at time ``t`` (s): heading ``psi``
        (rad), rate ``r`` (rad/s), the target ``psi_target`` (rad, modulo 2 pi) and, if
        measured, the applied input (model input units)."""
        u, _, self.state = self.autopilot.step(self.state, t, psi, r, psi_target, applied)
        return u

    def reset(self) -> None:
        """Forget the previous samples (the next :meth:`command` starts a new run)."""
        self.state = self.autopilot.initial_state()


# ---------------------------------------------------------------------- resolution
def _resolve_actuator(ap: TimeOptimalAutopilot) -> Actuator | None:
    m = ap.model
    act = ap.actuator
    if isinstance(act, str) and act == _MODEL:
        act = m.actuator
        if act is None and ap.actuator_lag is None and ap.actuator_rate_limit is None:
            warnings.warn(f"the model {m.name or ''!s} has no actuator: the autopilot assumes an "
                          "ideal one (the command is the input at once); declare the lag and "
                          "rate limit (YawModel.actuator) or pass actuator=None",
                          ActuatorModelWarning, stacklevel=5)
    elif act is not None and not isinstance(act, Actuator):
        raise InvalidParameterError("actuator", act, "a tot_closedform.Actuator, None (ideal) "
                                    "or omitted (the model's)")
    changes: dict[str, Any] = {}
    if ap.actuator_lag is not None:
        lag = check_finite("actuator_lag", ap.actuator_lag)
        if lag < 0.0:
            raise InvalidParameterError("actuator_lag", lag, ">= 0 s")
        changes["time_constant"] = lag
    if ap.actuator_rate_limit is not None:
        R = ap.actuator_rate_limit
        if not (isinstance(R, int | float) and not isinstance(R, bool) and R == math.inf):
            R = check_finite("actuator_rate_limit", R)
            if not R > 0.0:
                raise InvalidParameterError("actuator_rate_limit", R, "> 0 (inf for none)")
        changes["rate_limit"] = None if math.isinf(R) else R
    if changes:
        act = (act or Actuator()).replace(**changes)
    if act is not None:
        ib = act.input_bounds()
        tol = 1e-12 * max(abs(m.u_max), abs(m.u_min))
        if ib is not None and not (ib[0] <= m.u_min + tol and m.u_max - tol <= ib[1]):
            raise InvalidParameterError("actuator", act.describe(), "command limits whose "
                                        f"inputs contain the model's bounds [{m.u_min:.6g}, "
                                        f"{m.u_max:.6g}]")
    return act


def _model_bandwidth(m: YawModel) -> float:
    """``1/tau`` (1/s): the model's damping rate at its larger terminal rate,
    ``-(b + 2 a r_inf)`` (``|b| + 2 |a| r_inf`` for a damped model): the inverse time constant
    of its rate response there."""
    r_inf = max(m.terminal_rate_max, -m.terminal_rate_min)
    if not math.isfinite(r_inf):
        return math.inf
    return max(-(m.b + 2.0 * m.a * r_inf), 0.0)


def _resolve(ap: TimeOptimalAutopilot) -> AutopilotDesign:
    m = ap.model
    if not isinstance(m, YawModel):
        raise InvalidParameterError("model", m, "a YawModel")
    h = check_finite("sample_time", ap.sample_time)
    if not h > 0.0:
        raise InvalidParameterError("sample_time", ap.sample_time, "> 0 s")
    beta_in = ap.braking_fraction
    if beta_in is None:
        beta_in = (DEFAULT_BRAKING_FRACTION if m.braking_fraction is None
                   else m.braking_fraction)
    beta = check_finite("braking_fraction", beta_in)
    if not 0.0 < beta <= 1.0:
        raise InvalidParameterError("braking_fraction", beta, "in (0, 1]")
    if ap.turn not in ("shortest", "positive", "negative"):
        raise InvalidParameterError("turn", ap.turn, "'shortest', 'positive' or 'negative'")
    rm = None
    if ap.r_max is not None:
        rm = check_finite("r_max", ap.r_max)
        if not rm > 0.0:
            raise InvalidParameterError("r_max", ap.r_max, "> 0 rad/s (None for none)")
    act = _resolve_actuator(ap)
    T = 0.0 if act is None else act.time_constant
    R = math.inf if act is None or act.rate_limit is None else act.rate_limit
    inp = InputDynamics(T, R, m.u_min, m.u_max)
    delay = 0.0 if act is None else act.delay
    if ap.rate_bandwidth is None:
        k = min(0.3 / h, 30.0, _KAPPA * _model_bandwidth(m),
                _DELAY_GAIN / delay if delay > 0.0 else math.inf,
                (2.0 * R / (m.alpha * _HOLD_SCALE)) ** (1.0 / 3.0))
    else:
        k = check_finite("rate_bandwidth", ap.rate_bandwidth)
        if not k > 0.0:
            raise InvalidParameterError("rate_bandwidth", k, "> 0 1/s")
    # the braking model of each side: (A, B, C) for a positive turn (brake with u_min) and
    # for a negative one (brake with u_max, seen mirrored); B = -b is signed
    unc = ap.uncertainty
    Om = getattr(unc, "Omega", 0.0) if unc is not None else 0.0
    if Om >= m.alpha:
        raise InvalidParameterError("uncertainty.Omega", Om, f"< alpha = {m.alpha}")
    Dd = getattr(unc, "D", 0.0) if unc is not None else 0.0
    A = max(abs(m.a) - (getattr(unc, "Delta_a", 0.0) if unc is not None else 0.0), 0.0)
    B = -m.b - (getattr(unc, "Delta_b", 0.0) if unc is not None else 0.0)
    if m.b <= 0.0:
        B = max(B, 0.0)
    # the reversal of the braking manoeuvre is derated (lag T/beta, rate limit beta R): the
    # reserve the feedback uses; the release is the actuator's fastest (docs/autopilot.md)
    derated = (InputDynamics(T / beta, beta * R, m.u_min, m.u_max),
               InputDynamics(T / beta, beta * R, -m.u_max, -m.u_min))
    full = (inp, InputDynamics(T, R, -m.u_max, -m.u_min))
    sides = []
    releases: list[Release | None] = []
    for ub, full_act in ((-m.u_min, full[0]), (m.u_max, full[1])):
        Cb = beta * (ub - Dd) / (m.alpha + Om)
        if not Cb > 0.0:
            raise InvalidParameterError("uncertainty.D", Dd, f"< the braking input {ub}")
        if B < 0.0 and not B * B < 4.0 * A * Cb:
            raise InvalidParameterError("braking_fraction", beta, "a derated brake that still "
                                        f"stops every rate of the anti-damped model (b = "
                                        f"{m.b:.6g} 1/s: b^2 < 4 |a| c_brake)")
        sides.append((A, B, Cb))
        releases.append(Release.build(full_act, A, B, m.alpha + Om, -Cb * (m.alpha + Om)))
    r_inf = max(m.terminal_rate_max, -m.terminal_rate_min)
    if math.isfinite(r_inf):
        cap = max(4.0 * r_inf, r_inf + 3.0 * (m.u_max - m.u_min) / (m.alpha * k))
    else:
        cap = math.inf
    w_min = max(BrakingCurve.curve_slope_min(*s, rel)
                for s, rel in zip(sides, releases, strict=True))
    if ap.heading_bandwidth is None:
        w = max(0.5 * k, 1.1 * w_min)
    else:
        w = check_finite("heading_bandwidth", ap.heading_bandwidth)
    curves = tuple(BrakingCurve(Aa, Bb, Cc, w, cap, rel)
                   for (Aa, Bb, Cc), rel in zip(sides, releases, strict=True))
    sa, sb = abs(m.a), -m.b
    stops = tuple(BrakingCurve(sa, sb, c, BrakingCurve.omega_min(sa, sb, c) + 1.0, cap)
                  for c in (-m.u_min / m.alpha, m.u_max / m.alpha))
    cb = m.command_bounds if act is None else act.command_bounds(m.u_min, m.u_max)
    return AutopilotDesign(actuator=act, input=inp, sign=1 if act is None else act.sign,
                           command_bounds=cb, delay=delay,
                           rate_bandwidth=k, heading_bandwidth=w, curves=curves, stops=stops,
                           sample_time=h, r_max=rm, sides=derated, alpha_c=m.alpha + Om,
                           braking_fraction=beta)

