"""The braking geometry of the time-optimal autopilot (``docs/autopilot.md``).

* :class:`InputDynamics`: the model's actuator in the model's input units (lag ``T``, rate
  limit ``R``, the input bounds): its exact response to a held command over a sample, the
  command that places the input at a chosen value one sample later, and the fastest motion of
  the input from one value to another (the **transition**: a ramp at ``R``, then the lag);
* :func:`transition_state`: the heading and rate at the end of a transition, integrated along
  the exact input profile (RK4);
* :class:`Release`: the end of a braking manoeuvre behind a slow actuator, the input brought
  back from the braking level to zero (derated) so that the rate reaches zero with it,
  tabulated once by integrating backwards from rest;
* :class:`BrakingCurve`: one side of the PTOS rate reference: the braking arc (closed form,
  :func:`tot_closedform.arcs.seg`), the release before rest, the linear zone near the target.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from tot_closedform.arcs import seg
from tot_closedform.errors import InvalidParameterError

__all__ = ["BrakingCurve", "InputDynamics", "Release", "transition_state"]

_TRANSITION_STEP = 0.05
"""Longest RK4 step (s) of a transition's integration (a quarter of the lag at most)."""


@dataclass(frozen=True)
class InputDynamics:
    """``y' = clip((c - y)/T, -R, R)`` with the applied input ``y`` and its target ``c`` in
    ``[lo, hi]`` (the model's input units: the actuator's sign already applied).

    ``T = 0`` and ``R = inf``: ideal (``y = c``); ``T = 0`` with a finite ``R``: a pure rate
    limiter (the input slews at ``R`` towards ``c`` and stops there).

    Parameters
    ----------
    T : float
        Lag (s), ``>= 0``.
    R : float
        Rate limit (input units/s), ``> 0``; ``inf`` for none.
    lo, hi : float
        The input bounds, ``lo < 0 < hi``.
    """

    T: float
    R: float
    lo: float
    hi: float

    @property
    def ideal(self) -> bool:
        """True when the input follows the command at once."""
        return self.T == 0.0 and math.isinf(self.R)

    def response(self, y: float, c: float, h: float) -> float:
        """The input ``h >= 0`` s after ``y`` under the held target ``c`` (closed form)."""
        g = c - y
        T, R = self.T, self.R
        if T == 0.0:
            if math.isinf(R):
                return c
            s = R * h
            return y + (s if g > s else (-s if g < -s else g))
        if math.isinf(R) or abs(g) <= T * R:
            return c - g * math.exp(-h / T)
        t_r = (abs(g) - T * R) / R  # the ramp lasts until the gap is T R
        if t_r >= h:
            return y + math.copysign(R * h, g)
        return c - math.copysign(T * R * math.exp(-(h - t_r) / T), g)

    def place(self, y: float, y_next: float, h: float) -> float:
        """The target ``c`` in ``[lo, hi]`` whose response over ``h`` s brings ``y`` to
        ``y_next`` (the bound nearest to it when out of reach). ``response`` is continuous
        and non-decreasing in ``c``: a closed form for the lag alone, bisection otherwise."""
        lo, hi = self.lo, self.hi
        if self.ideal or h <= 0.0:
            return min(max(y_next, lo), hi)
        if y_next >= self.response(y, hi, h):
            return min(hi, y + self._full_ramp(h))
        if y_next <= self.response(y, lo, h):
            return max(lo, y - self._full_ramp(h))
        T = self.T
        if T == 0.0:  # a rate limiter within reach: the target itself
            return y_next
        e = math.exp(-h / T)
        c = (y_next - y * e) / (1.0 - e)  # the lag alone
        if math.isinf(self.R) or abs(c - y) <= T * self.R:
            return min(max(c, lo), hi)
        a, b = (y, hi) if y_next > y else (lo, y)
        for _ in range(80):
            m = 0.5 * (a + b)
            if self.response(y, m, h) < y_next:
                a = m
            else:
                b = m
            if b - a <= 1e-15 * (hi - lo):
                break
        return 0.5 * (a + b)

    def advance_towards(self, y: float, u: float, h: float) -> float:
        """The input after ``h`` s of the fastest motion from ``y`` towards ``u``
        (:meth:`transition`; ``u`` itself once reached)."""
        t_left = h
        for dur, y0, c, _kind in self.transition(y, u):
            if dur >= t_left:
                return self.response(y0, c, t_left)
            t_left -= dur
        return u

    def _full_ramp(self, h: float) -> float:
        """The smallest gap to the target that ramps the input at ``R`` over all of a sample
        of ``h`` s (``inf`` without a rate limit): a larger command moves it no faster."""
        if math.isinf(self.R):
            return math.inf
        return self.T * self.R + self.R * h

    def transition(self, y: float, y_t: float) -> list[tuple[float, float, float, float]]:
        """The fastest motion of the input from ``y`` to ``y_t`` (strictly inside
        ``[lo, hi]``, or a bound when ``T = 0``): the target at the bound beyond ``y_t``, a
        ramp at ``R`` while the gap exceeds ``T R``, then the lag, until ``y = y_t``. Phases
        ``(duration, y_start, c, kind)`` with ``kind`` 0 for a ramp, 1 for the lag (``c`` the
        target); empty when ``y = y_t`` or the actuator is ideal."""
        if y_t == y or self.ideal:
            return []
        c = self.hi if y_t > y else self.lo
        T, R = self.T, self.R
        out: list[tuple[float, float, float, float]] = []
        if T == 0.0:
            return [(abs(y_t - y) / R, y, c, 0.0)]
        gap = abs(c - y)
        if not math.isinf(R) and gap > T * R:  # the ramp: until the gap is T R, or y_t
            y_end = c - math.copysign(T * R, c - y)
            if (y_t - y_end) * (y_t - y) <= 0.0:  # y_t is on the ramp
                return [(abs(y_t - y) / R, y, c, 0.0)]
            out.append((abs(y_end - y) / R, y, c, 0.0))
            y, gap = y_end, T * R
        rest = abs(c - y_t)
        if rest <= 0.0:  # (a bound as the target with a lag: not reached; callers avoid it)
            rest = 1e-12 * (self.hi - self.lo)
        out.append((T * math.log(gap / rest), y, c, 1.0))
        return out


    def excess(self, y0: float, y_t: float) -> float:
        """``int (y(t) - y_t) dt`` (input units x s) over the fastest transition from ``y0`` to
        ``y_t`` (:meth:`transition`), closed form: the input the transition applies beyond its
        end value, which divided by the inertia is the rate it adds on the way."""
        out = 0.0
        T, R = self.T, self.R
        for dur, ys, c, kind in self.transition(y0, y_t):
            if kind == 0.0:
                out += (ys - y_t) * dur + math.copysign(0.5 * R * dur * dur, c - ys)
            else:
                out += (c - y_t) * dur + (ys - c) * T * -math.expm1(-dur / T)
        return out

    def excess_inverse(self, e: float, y_t: float) -> float:
        """The input offset ``x`` (input units, the sign of ``e``) whose fastest transition
        back to ``y_t`` has :meth:`excess` ``e`` (input units x s), within the bounds; the
        largest offset to the bound when even that has less."""
        if e == 0.0:
            return 0.0
        top = (self.hi if e > 0.0 else self.lo) - y_t
        if abs(self.excess(y_t + top, y_t)) <= abs(e):
            return top
        a, b = 0.0, top
        if not math.isinf(self.R) and self.T == 0.0:  # a pure rate limiter: x^2/(2R) = |e|
            return math.copysign(math.sqrt(2.0 * self.R * abs(e)), e)
        for _ in range(60):
            m = 0.5 * (a + b)
            if abs(self.excess(y_t + m, y_t)) < abs(e):
                a = m
            else:
                b = m
            if abs(b - a) <= 1e-12 * (self.hi - self.lo):
                break
        return 0.5 * (a + b)


def _profile(phase: tuple[float, float, float, float], R: float, T: float, t: float) -> float:
    _, y0, c, kind = phase
    if kind == 0.0:
        return y0 + math.copysign(R * t, c - y0)
    return c + (y0 - c) * math.exp(-t / T)


def transition_state(act: InputDynamics, a: float, b: float, alpha: float, r: float, y: float,
                     y_t: float) -> tuple[float, float, float]:
    """Heading change (rad), rate (rad/s) and duration (s) of the fastest transition of the
    input from ``y`` to ``y_t`` (:meth:`InputDynamics.transition`) on
    ``r' = a r|r| + b r + y(t)/alpha`` from rate ``r``, by RK4 along the exact input profile
    (steps of at most 0.05 s and a quarter of the lag)."""
    phases = act.transition(y, y_t)
    psi = 0.0
    tau = 0.0
    R, T = act.R, act.T
    hmax = _TRANSITION_STEP if T == 0.0 else min(_TRANSITION_STEP, 0.25 * T)
    for ph in phases:
        dur = ph[0]
        if not dur > 0.0:
            continue
        n = max(2, math.ceil(dur / hmax))
        h = dur / n
        for i in range(n):
            dpsi, r, _ = _rk4(-a, -b, alpha, ph, R, T, i * h, h, r)
            psi += dpsi
            if not (math.isfinite(r) and math.isfinite(psi)):
                return psi, r, tau
        tau += dur
    return psi, r, tau


@dataclass(frozen=True)
class Release:
    """The release at the end of a braking manoeuvre, for positive rates (``docs/autopilot.md``).

    On the braking arc the input is ``y_b < 0`` (the derated brake). Before rest it must return
    to zero, which takes time behind a lag or a rate limit; the release brings it back along the
    fastest motion of the actuator scaled by ``beta`` (targets ``beta`` times the bounds, rate
    limit ``beta R``) and reaches ``y = 0`` exactly when the rate reaches 0. Integrated once
    backwards from rest (``r' = -(A r^2 + B r) + y/alpha``), from ``y = 0`` down to the full
    brake ``lo`` (a release may start from any input on the way: the same trajectory, later);
    tabulated by the time to go ``tau``.

    Attributes
    ----------
    tau, d, r, y : tuple of float
        Time to go (s), heading to go (rad), rate (rad/s) and input on the release, from rest
        (index 0) to the full brake (the last entry).
    k_b : int
        The index where the input is the braking input ``y_b``: the start of the release after
        a braking arc (``d_start``, ``r_start``).
    """

    tau: tuple[float, ...]
    d: tuple[float, ...]
    r: tuple[float, ...]
    y: tuple[float, ...]
    k_b: int
    A: float
    B: float
    alpha: float

    @classmethod
    def build(cls, act: InputDynamics, A: float, B: float, alpha: float, y_b: float,
              n: int = 400) -> Release | None:
        """The release through the braking input ``y_b < 0`` (positive rates) by the fastest
        motion of ``act`` (the actuator in the frame where the brake is negative, derated by
        the caller), or None for an ideal actuator."""
        if act.ideal:
            return None
        scaled = act
        y_full = min(act.lo * (1.0 - 1e-9), y_b)
        phases = scaled.transition(y_full, 0.0)
        total = sum(p[0] for p in phases)
        t_b = sum(p[0] for p in scaled.transition(y_b, 0.0))  # from y_b to rest
        if not total > 0.0:
            return None

        def y_of(t: float) -> float:  # the input t s after the release left y_full
            for ph in phases:
                if t <= ph[0]:
                    return _profile(ph, scaled.R, scaled.T, t)
                t -= ph[0]
            return 0.0

        taus = [t_b * (k / n) ** 2 for k in range(n + 1)]  # dense near rest
        m_extra = max(0, math.ceil(n * (total - t_b) / max(t_b, 1e-300) / 4.0)) if (
            total > t_b) else 0
        m_extra = min(m_extra, 4 * n)
        taus += [t_b + (total - t_b) * (k / m_extra) for k in range(1, m_extra + 1)]
        d, r = 0.0, 0.0
        ds, rs, ys = [0.0], [0.0], [0.0]

        def f(rr: float, tt: float) -> float:  # backwards: dr/dtau = A r^2 + B r - y/alpha
            return (A * rr + B) * rr - y_of(total - tt) / alpha

        for k in range(len(taus) - 1):
            t0, t1 = taus[k], taus[k + 1]
            h = (t1 - t0) / 4
            for j in range(4):
                ta = t0 + j * h
                k1 = f(r, ta)
                k2 = f(r + 0.5 * h * k1, ta + 0.5 * h)
                k3 = f(r + 0.5 * h * k2, ta + 0.5 * h)
                k4 = f(r + h * k3, ta + h)
                d += h * (r + h * (k1 + k2 + k3) / 6.0)
                r += h * (k1 + 2.0 * (k2 + k3) + k4) / 6.0
            ds.append(d)
            rs.append(r)
            ys.append(y_of(total - t1))
        ys[n] = y_b
        return cls(tuple(taus), tuple(ds), tuple(rs), tuple(ys), n, A, B, alpha)

    @property
    def d_start(self) -> float:
        """Heading (rad) the release from the braking input covers."""
        return self.d[self.k_b]

    @property
    def r_start(self) -> float:
        """Rate (rad/s) at which the release from the braking input starts."""
        return self.r[self.k_b]

    def at(self, d: float) -> tuple[float, float]:
        """Rate (rad/s) and input on the release ``d`` rad before rest, ``0 <= d <= d_start``
        (linear interpolation on the table, which is dense near rest)."""
        ds = self.d
        kb = self.k_b
        if d <= 0.0:
            return 0.0, 0.0
        if d >= ds[kb]:
            return self.r[kb], self.y[kb]
        i = bisect.bisect_right(ds, d, 0, kb + 1) - 1
        w = (d - ds[i]) / (ds[i + 1] - ds[i])
        return (self.r[i] + w * (self.r[i + 1] - self.r[i]),
                self.y[i] + w * (self.y[i + 1] - self.y[i]))

    def by_input(self, y: float) -> tuple[float, float]:
        """Rate (rad/s) and heading to go (rad) on the release where the input is ``y``
        (``lo <= y <= 0``; 0 above, the full brake's below)."""
        ys = self.y
        if y >= 0.0:
            return 0.0, 0.0
        if y <= ys[-1]:
            return self.r[-1], self.d[-1]
        lo, hi = 0, len(ys) - 1  # ys decreases with the index
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ys[mid] > y:
                lo = mid
            else:
                hi = mid
        w = (y - ys[lo]) / (ys[hi] - ys[lo])
        return (self.r[lo] + w * (self.r[hi] - self.r[lo]),
                self.d[lo] + w * (self.d[hi] - self.d[lo]))

    def _at_rate(self, r: float, values: tuple[float, ...]) -> float:
        """``values`` of the table, linear between its rates: 0 at ``r <= 0``, the last value
        beyond the last rate."""
        rs = self.r
        if r <= 0.0:
            return 0.0
        if r >= rs[-1]:
            return values[-1]
        i = bisect.bisect_right(rs, r) - 1
        w = (r - rs[i]) / (rs[i + 1] - rs[i])
        return values[i] + w * (values[i + 1] - values[i])

    def distance_at_rate(self, r: float) -> float:
        """Heading to go (rad) on the release where the rate is ``r >= 0`` (an upper bound of
        what a release from a state below it covers: that one stops sooner)."""
        return self._at_rate(r, self.d)

    def input_at_rate(self, r: float) -> float:
        """The input on the release where the rate is ``r >= 0``: the most braking input from
        which the release still ends at rest, not before (the full brake beyond the table)."""
        return self._at_rate(r, self.y)

    def slope(self, r: float, y: float) -> float:
        """``dr/dd`` (1/s) of the release at rate ``r > 0`` and input ``y``: the deceleration
        over the rate."""
        return ((self.A * r + self.B) * r - y / self.alpha) / r


@dataclass(frozen=True)
class BrakingCurve:
    """One side of the PTOS rate reference (``docs/autopilot.md``), for positive rates.

    The braking arc ``rho' = -g(rho)``, ``g(x) = A x^2 + B x + C`` (``A = |a|``, ``B = -b`` of
    the braking model, signed: ``B < 0`` is anti-damping, ``C`` its braking input over its
    inertia, rad/s^2, with ``g > 0`` on ``x >= 0``) covers the heading
    ``D(rho) = int_0^rho x dx / g(x)`` from rate ``rho`` to rest. Behind a slow actuator the
    arc ends at the start of the :class:`Release` instead, and the curve is the release below
    it: the heading to go ``D_c(rho) = d_rel + D(rho) - D(r_rel)`` on the arc. The reference
    is ``r_ref(d) = omega d`` for ``0 <= d <= d_l`` and ``R(d) - Delta`` beyond, ``R = D_c^-1``
    joined with the same value and slope, capped at ``R_cap - Delta`` from ``d_cap`` on.

    Parameters
    ----------
    A : float
        Quadratic damping magnitude (1/rad), ``>= 0``.
    B : float
        Linear damping (1/s), ``-b``: negative for an anti-damped model, then
        ``B^2 < 4 A C`` (the brake stops every rate).
    C : float
        Braking acceleration at zero rate (rad/s^2), ``> 0``.
    omega : float
        Slope of the linear zone (1/s); must exceed the smallest slope of the curve.
    r_cap : float
        Largest rate of the curve (rad/s); ``inf`` only when ``A = B = 0``.
    release : Release, optional
        The release before rest (a slow actuator); None: the arc reaches rest.
    """

    A: float
    B: float
    C: float
    omega: float
    r_cap: float
    release: Release | None = None
    r_l: float = field(init=False)
    d_l: float = field(init=False)
    delta: float = field(init=False)
    d_cap: float = field(init=False)
    _offset: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        A, B, C, w = self.A, self.B, self.C, self.omega
        if not (A >= 0.0 and C > 0.0 and math.isfinite(B)
                and (B >= 0.0 or B * B < 4.0 * A * C * (1.0 - 1e-9))):
            raise InvalidParameterError("C", C, "> 0 with A >= 0 and B >= 0, or B^2 < 4 A C "
                                        "(a braking arc that stops every rate)")
        rel = self.release
        r0 = 0.0 if rel is None else rel.r_start
        object.__setattr__(self, "_offset", 0.0 if rel is None else rel.d_start
                           - self._arc(r0))
        w_min = self.curve_slope_min(A, B, C, rel)
        if not w > w_min:
            raise InvalidParameterError(
                "heading_bandwidth", w, f"> {w_min:.6g} 1/s, the smallest slope of the "
                "braking curve (|b| + 2 sqrt(|a| c) without a release)",
                detail="below it the linear zone cannot join the braking curve with a "
                "continuous slope (docs/autopilot.md)")
        p = w - B
        r_l = 2.0 * C / (p + math.sqrt(max(p * p - 4.0 * A * C, 0.0)))
        if rel is not None and r_l < r0:  # the hand-over is on the release
            r_l, d_l = self._release_hand_over(w)
        else:
            d_l = self.distance(r_l)
        object.__setattr__(self, "r_l", r_l)
        object.__setattr__(self, "d_l", d_l)
        object.__setattr__(self, "delta", r_l - w * d_l)
        object.__setattr__(self, "d_cap", self.distance(self.r_cap) if math.isfinite(
            self.r_cap) else math.inf)

    @staticmethod
    def omega_min(A: float, B: float, C: float) -> float:
        """Smallest slope ``min g(x)/x`` (1/s) of a braking arc: ``B + 2 sqrt(A C)``."""
        return B + 2.0 * math.sqrt(A * C)

    def slope_min(self) -> float:
        """Smallest slope (1/s) of this curve (:meth:`curve_slope_min`)."""
        return self.curve_slope_min(self.A, self.B, self.C, self.release)

    @classmethod
    def curve_slope_min(cls, A: float, B: float, C: float, rel: Release | None) -> float:
        """Smallest slope ``dR/dd`` (1/s) of a braking curve: of the arc above the release
        (``min g(x)/x`` over its rates), and of the release (steeper near rest)."""
        x_min = math.sqrt(C / A) if A > 0.0 else math.inf
        if rel is None:
            return cls.omega_min(A, B, C)
        r0 = rel.r_start
        x = max(x_min, r0)
        s_arc = ((A * x + B) * x + C) / x if math.isfinite(x) else B
        s_rel = min(rel.slope(rel.r[i], rel.y[i]) for i in range(1, rel.k_b + 1))
        return min(s_arc, s_rel)

    def _release_hand_over(self, w: float) -> tuple[float, float]:
        """``(r_l, d_l)`` on the release where its slope is ``w``: the last table point from
        rest whose slope is still above ``w``, refined linearly."""
        rel = self.release
        assert rel is not None
        prev = None
        for i in range(1, rel.k_b + 1):
            s = rel.slope(rel.r[i], rel.y[i])
            if s <= w:
                if prev is None:
                    return rel.r[i], rel.d[i]
                j, sj = prev
                f = (sj - w) / (sj - s)
                return (rel.r[j] + f * (rel.r[i] - rel.r[j]),
                        rel.d[j] + f * (rel.d[i] - rel.d[j]))
            prev = (i, s)
        return rel.r_start, rel.d_start

    def g(self, rho: float) -> float:
        """Braking deceleration magnitude ``A rho^2 + B rho + C`` (rad/s^2) at ``rho >= 0``."""
        return (self.A * rho + self.B) * rho + self.C

    def _arc(self, rho: float) -> float:
        if rho <= 0.0:
            return 0.0
        return seg(rho, 0.0, -self.A, -self.B, -self.C)[1]

    def distance(self, rho: float) -> float:
        """Heading (rad) the braking manoeuvre covers from ``rho >= 0`` to rest (the arc, and
        the release below its start rate)."""
        rel = self.release
        if rho <= 0.0:
            return 0.0
        if rel is not None and rho <= rel.r_start:
            rs = rel.r
            i = bisect.bisect_right(rs, rho, 0, rel.k_b + 1) - 1
            if i >= rel.k_b:
                return rel.d_start
            w = (rho - rs[i]) / (rs[i + 1] - rs[i])
            return rel.d[i] + w * (rel.d[i + 1] - rel.d[i])
        return self._offset + self._arc(rho)

    def inverse(self, d: float) -> float:
        """``R(d)``: the rate (rad/s) from which the braking manoeuvre covers ``d >= 0`` rad."""
        if d <= 0.0:
            return 0.0
        if d >= self.d_cap:
            return self.r_cap
        rel = self.release
        if rel is not None and d <= rel.d_start:
            return rel.at(d)[0]
        d = d - self._offset  # the arc's own distance
        C = self.C
        if self.A == 0.0 and self.B == 0.0:
            return math.sqrt(2.0 * C * d)
        lo, hi = (0.0 if rel is None else rel.r_start), self.r_cap
        rho = max(min(math.sqrt(2.0 * C * d), 0.5 * hi), lo)
        if self.B < 0.0:  # anti-damped: D(rho) <= rho^2/(2C) no longer holds
            rho = 0.5 * (lo + min(hi, max(4.0 * rho, 1.0)))
        for _ in range(100):
            F = self._arc(rho) - d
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

    def nominal_input(self, d: float, alpha: float) -> float:
        """The input (input units, negative) the braking manoeuvre applies ``d`` rad before
        rest: ``-C alpha`` on the arc, the release's below its start."""
        rel = self.release
        if rel is not None and d <= rel.d_start:
            return rel.at(d)[1]
        return -self.C * alpha

    def reference(self, d: float) -> tuple[float, float]:
        """``(r_ref, dr_ref/dd)`` (rad/s, 1/s) at ``d >= 0`` rad to go."""
        if d <= self.d_l:
            return self.omega * d, self.omega
        R = self.inverse(d)
        if R >= self.r_cap:
            return self.r_cap - self.delta, 0.0
        rel = self.release
        if rel is not None and d <= rel.d_start:
            r, y = rel.at(d)
            return r - self.delta, rel.slope(r, y) if r > 0.0 else self.omega
        return R - self.delta, self.g(R) / R



def _rk4(A: float, B: float, alpha: float, ph: tuple[float, float, float, float], R: float,
         T: float, t0: float, h: float, r: float) -> tuple[float, float, float]:
    """One RK4 step of ``r' = -(A |r| + B) r + y(t)/alpha`` (the yaw model with ``a = -A``,
    ``b = -B``, for rates of either sign) along the phase's exact input from ``t0`` over
    ``h``: ``(heading change, rate, input at the end)``."""
    u0 = _profile(ph, R, T, t0)
    um = _profile(ph, R, T, t0 + 0.5 * h)
    u1 = _profile(ph, R, T, t0 + h)
    k1 = -(A * abs(r) + B) * r + u0 / alpha
    r2 = r + 0.5 * h * k1
    k2 = -(A * abs(r2) + B) * r2 + um / alpha
    r3 = r + 0.5 * h * k2
    k3 = -(A * abs(r3) + B) * r3 + um / alpha
    r4 = r + h * k3
    k4 = -(A * abs(r4) + B) * r4 + u1 / alpha
    return h * (r + h * (k1 + k2 + k3) / 6.0), r + h * (k1 + 2.0 * (k2 + k3) + k4) / 6.0, u1


def braking_distance(curve: BrakingCurve, act: InputDynamics, alpha: float, r: float,
                     y: float) -> float:
    """Heading (rad) the braking manoeuvre covers from rate ``r`` and applied input ``y``
    (the frame of ``curve``: positive rates, the brake negative; ``docs/autopilot.md``): the
    input moves as fast as ``act`` allows towards the curve's braking input ``y_b``; if the
    state meets the release on the way (``r <= Gamma(y)``) the release follows from there
    (the crossing refined by bisection within its RK4 step), else the braking arc from the
    rate reached, then the release. Zero for ``r <= 0``."""
    if r <= 0.0:
        return 0.0
    rel = curve.release
    A, B = curve.A, curve.B
    if rel is None:
        y_b = -curve.C * alpha
        if act.ideal:
            return curve.distance(r)
    else:
        y_b = rel.y[rel.k_b]
    psi = 0.0
    R, T = act.R, act.T
    hmax = _TRANSITION_STEP if T == 0.0 else min(_TRANSITION_STEP, 0.25 * T)
    for ph in act.transition(y, y_b):
        dur = ph[0]
        if not dur > 0.0:
            continue
        n = max(2, math.ceil(dur / hmax))
        h = dur / n
        for i in range(n):
            t0 = i * h
            dpsi, rn, u1 = _rk4(A, B, alpha, ph, R, T, t0, h, r)
            if rel is not None and u1 <= 0.0:
                g1, p1 = rel.by_input(u1)
                if rn <= g1:  # met the release during this step
                    u0 = _profile(ph, R, T, t0)
                    g0 = rel.by_input(u0)[0] if u0 <= 0.0 else 0.0
                    if r - g0 <= 0.0:  # below the release already: it starts now, from r
                        return psi + rel.distance_at_rate(r)
                    lo, hi = 0.0, 1.0
                    for _ in range(40):
                        mid = 0.5 * (lo + hi)
                        dm, rm, um = _rk4(A, B, alpha, ph, R, T, t0, mid * h, r)
                        if rm > (rel.by_input(um)[0] if um <= 0.0 else 0.0):
                            lo = mid
                        else:
                            hi = mid
                        if hi - lo < 1e-9:
                            break
                    dm, rm, um = _rk4(A, B, alpha, ph, R, T, t0, hi * h, r)
                    return psi + dm + (rel.by_input(um)[1] if um <= 0.0 else 0.0)
            if rn <= 0.0:  # stopped while the input still reverses
                w = r / (r - rn)
                return psi + w * dpsi
            psi += dpsi
            r = rn
    return psi + curve.distance(r)
