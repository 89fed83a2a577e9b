"""The exact minimum-time heading planner (DESIGN.md sections 2 and 3).

Structure (Pontryagin, DESIGN.md section 2): at most one torque switch. Let ``G`` be the heading
change of the single arc that takes ``r0`` to ``r3`` (``u_max`` if ``r3 > r0``, else
``u_min``): the switching curve through the target. If ``dpsi > G`` the optimum is ``u_max``
then ``u_min``; if ``dpsi < G`` it is the mirror image (``u_min`` then ``u_max``), solved by the
symmetry ``r -> -r``, ``u -> -u``; if equal, the single arc. Without a rate limit there is no
cruise; with ``|r| <= r_max`` binding, bang - cruise at ``r_max`` (holding torque) - bang.

The switch is found by a safeguarded Newton iteration on the duration ``sigma`` of the
positive-rate part of the first arc (not on the switch rate: for long moves the switch rate is
indistinguishable from the terminal rate in floating point, its duration is not). With
``F(sigma)`` the heading reached minus the target, ``F' = r_s (1 - q_up(r_s)/q_down(r_s)) > 0``
(DESIGN.md section 3, ``dDist/dr_s`` times ``dr_s/dsigma``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _arcs, _batch
from .errors import (
    ConvergenceError,
    InvalidParameterError,
    UnreachableStateError,
    check_finite,
)
from .model import YawModel, terminal_rate
from .trajectory import Phase, Trajectory

__all__ = ["plan", "plan_many", "shortest_turn", "validate_request", "BatchPlan",
           "ConvergenceError"]


_MAX_ITER = 100
_RTOL = 2e-16
_CHUNK = 1 << 16
_NEWTON_STOP = 1e-9  # relative Newton step after which the error is ~1e-18
_HALLEY_STOP = 1e-6  # relative Halley step after which the error is ~1e-18


def shortest_turn(psi0: float, psi3: float) -> float:
    """Target heading equivalent to ``psi3`` modulo ``2 pi`` with ``psi3' - psi0`` in
    ``(-pi, pi]`` (rad): pass it as ``psi3`` to :func:`plan` for the usual shortest turn."""
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    d = math.remainder(psi3 - psi0, 2.0 * math.pi)
    if d == -math.pi:
        d = math.pi
    return psi0 + d


# ---------------------------------------------------------------------------- validation
def validate_request(model: YawModel, psi0: float, psi3: float, r0: float, r3: float,
                     r_max: float | None, *, any_r0: bool = False
                     ) -> tuple[float, float, float, float, float | None]:
    """Check a manoeuvre request; return it as floats (``r_max = inf`` becomes ``None``).

    Parameters
    ----------
    model : YawModel
        The yaw model.
    psi0, psi3 : float
        Start and target headings (rad).
    r0, r3 : float
        Start and target yaw rates (rad/s).
    r_max : float or None
        Yaw-rate limit (rad/s); ``None`` or ``inf`` for none.
    any_r0 : bool, optional
        ``True`` (what :func:`plan` does): any finite start rate, also at or beyond a terminal
        rate or beyond ``r_max`` (a measured state; ``docs/structure.md``). ``False`` (the
        default, what the numeric formulations support): ``r0`` obeys the same bounds as
        ``r3``.

    Raises
    ------
    InvalidParameterError
        ``model`` is not a :class:`YawModel`, a number is NaN or infinite, ``r_max <= 0``.
    UnreachableStateError
        ``r3`` (and, unless ``any_r0``, ``r0``) not strictly between the terminal rates under
        ``u_min`` and ``u_max`` (no torque can hold it), or beyond ``r_max``.
    """
    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a tot_closedform.YawModel")
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    r0 = check_finite("r0", r0)
    r3 = check_finite("r3", r3)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    if r_max is not None:
        try:
            rm = float(r_max)
        except (TypeError, ValueError):
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s") from None
        if not rm > 0.0:  # also NaN
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s")
        r_max = None if math.isinf(rm) else rm
    for name, r in ((("r3", r3),) if any_r0 else (("r0", r0), ("r3", r3))):
        if not lo < r < hi:
            raise UnreachableStateError(
                name, r, f"strictly between the terminal rates ({lo:.12g}, {hi:.12g}) rad/s",
                "no torque in [u_min, u_max] can reach or hold it")
        if r_max is not None and abs(r) > r_max:
            raise UnreachableStateError(name, r, f"within +-r_max = {r_max!r} rad/s")
    return psi0, psi3, r0, r3, r_max


# ---------------------------------------------------------------------------- scalar core
def _arc(rf: float, rt: float, a: float, b: float, c: float) -> tuple[float, float]:
    """Time and heading change of one constant-torque arc from rate ``rf`` to ``rt``, split at
    ``r = 0`` where it crosses zero (``A = a`` for ``r >= 0``, ``-a`` for ``r <= 0``)."""
    if rf * rt < 0.0:
        t1, p1 = _arcs.seg(rf, 0.0, a if rf > 0 else -a, b, c)
        t2, p2 = _arcs.seg(0.0, rt, a if rt > 0 else -a, b, c)
        return t1 + t2, p1 + p2
    return _arcs.seg(rf, rt, a if (rf > 0 or rt > 0) else -a, b, c)


def _limit_slack(a, b, cu, cd, rp, r_end, r_max, need) -> bool:
    """True when the rate limit surely does not bind: ``need`` (rad) is below a lower bound of
    the heading of accelerating from ``rp >= 0`` to ``r_max`` and braking to ``r_end >= 0``.

    On positive rates ``q_up <= cu`` and ``|q_down| <= -cd - b r_max - a r_max^2``, so the
    double-integrator distances with those accelerations bound it from below (no arc needed)."""
    if r_end < 0.0:
        return False
    q_brake = -cd - r_max * (b + a * r_max)
    bound = (r_max * r_max - rp * rp) / (2.0 * cu) + (r_max * r_max - r_end * r_end) / (
        2.0 * q_brake)
    return need < bound * (1.0 - 1e-9)


def _solve_plus(a, b, cu, cd, r0, r3, dpsi, r_max, req=None, req_d=None, pre=None):
    """Canonical branch: torque ``cu > 0`` then ``cd < 0`` (per unit alpha), ``dpsi >= G``.

    ``req``, ``req_d`` (optional): the terminal rates ``terminal_rate(a, b, cu)`` and
    ``-terminal_rate(a, b, -cd)``. Returns the arcs ``(duration, r_start, r_end, domain sign,
    c, kind, approached rate, heading change)`` of the plan in the canonical frame, and the
    switch (or cruise) rate. ``pre``: the rate-limit check's ``seg(r0, r_max)`` and
    ``seg_dx(r3, r_max - r3)`` when already computed (``r0, r3 >= 0``)."""
    if req is None:
        req = terminal_rate(a, b, cu)
    arcs = []
    if r0 < 0.0:
        t_neg, p_neg = _arcs.seg(r0, 0.0, -a, b, cu)
        arcs.append((t_neg, r0, 0.0, -1.0, cu, "accelerate", math.inf, p_neg))
        rp = 0.0
    else:
        p_neg = 0.0
        rp = r0
    target = dpsi - p_neg
    # the brake's negative-rate tail 0 -> r3 < 0 does not depend on the switch
    if r3 < 0.0:
        tail = (*_arcs.seg(0.0, r3, -a, b, cd), 0.0)
        r_end = 0.0
    else:
        tail = (0.0, 0.0, r3)
        r_end = r3
    p_tail = tail[1]

    def finish(sigma, rs, p_acc, t_cruise, t_b=None, p_b=None):
        """The arcs of the plan; ``t_b, p_b``: the brake rs -> r_end if already known."""
        if sigma > 0.0:
            arcs.append((sigma, rp, rs, 1.0, cu, "accelerate", req, p_acc))
        if t_cruise > 0.0:
            arcs.append((t_cruise, rs, rs, 1.0, 0.0, "cruise", math.inf, rs * t_cruise))
        if t_b is None:
            t_b, p_b = _arcs.seg_dx(r_end, rs - r_end, a, b, cd)  # = seg(rs, r_end), negated
            t_b, p_b = -t_b, -p_b
        if t_b > 0.0:
            arcs.append((t_b, rs, r_end, 1.0, cd, "brake", math.inf, p_b))
        if tail[0] > 0.0:
            arcs.append((tail[0], 0.0, r3, -1.0, cd, "brake",
                         -terminal_rate(a, b, -cd) if req_d is None else req_d, tail[1]))
        return arcs, rs

    s_lo, p_lo = _arcs.seg(rp, r3, a, b, cu) if r3 > rp else (0.0, 0.0)
    s_hi = math.inf
    q0u = cu + rp * (b + a * rp)
    if q0u == 0.0 or rp == req:
        # rp is the first arc's equilibrium (r0 at the terminal rate): the first arc holds rp
        # at full torque, its heading rp sigma is linear and the switch time is explicit
        t_b, p_b = _arcs.seg_dx(r_end, rp - r_end, a, b, cd) if rp != r_end else (0.0, 0.0)
        sig = max((target + p_b - p_tail) / rp, 0.0)
        return finish(sig, rp, rp * sig, 0.0, -t_b, -p_b)
    if r_max is not None and r_max < req and not _limit_slack(a, b, cu, cd, rp, r_end, r_max,
                                                              target - p_tail):
        if pre is None:
            t_acc, p_acc = _arcs.seg(rp, r_max, a, b, cu)
            t_b, p_b = _arcs.seg_dx(r_end, r_max - r_end, a, b, cd)  # seg(r_max, r_end), negated
        else:
            t_acc, p_acc, t_b, p_b = pre
        excess = target - p_acc + p_b - p_tail
        if excess >= 0.0:
            return finish(t_acc, r_max, p_acc, excess / r_max, -t_b, -p_b)
        s_hi = t_acc

    # the first arc's Riccati constants (positive rates, u_max: D = b^2 - 4 a cu >= 0)
    hq1 = a * rp + 0.5 * b
    mu = math.sqrt(0.25 * b * b - a * cu)
    near_eq = 0.5 * abs(req - rp)
    above = rp > req  # r0 beyond the terminal rate, decaying to it: always the lag form
    K = q0u / (rp - req) if math.isfinite(req) else 0.0

    seg_dx = _arcs.seg_dx
    tanh, log1p = math.tanh, math.log1p
    miss0 = p_tail - target

    if s_lo > 0.0:
        rs_lo = r3
        f_lo = p_lo + (_arcs.seg(r3, r_end, a, b, cd)[1] if r3 != r_end else 0.0) + p_tail \
            - target
    else:
        rs_lo = rp
        f_lo = (_arcs.seg(rp, r_end, a, b, cd)[1] if rp != r_end else 0.0) + p_tail - target
    if f_lo >= 0.0 or not s_hi > s_lo:
        return finish(s_lo, rs_lo, p_lo, 0.0)
    s, h = _initial_sigma(a, b, cu, cd, r0, r3, rp, req, target, s_lo, s_hi, r_end, p_tail)
    lo, hi = s_lo, s_hi
    prev = math.inf
    has_eq = math.isfinite(req)
    dcu = cd - cu
    for _ in range(_MAX_ITER):
        # F: the heading miss f and its first two derivatives in sigma at s; the rate and
        # heading after sigma = s are _arcs.advance with this arc's constants hoisted
        z = mu * s
        T = s * tanh(z) / z if z != 0.0 else s
        x = q0u * T / (1.0 - hq1 * T)
        rs = rp + x
        if has_eq and (above or abs(req - rs) <= near_eq):  # _arcs.near_terminal
            w = a * x / K
            ps = req * s + x / K * (log1p(w) / w if w != 0.0 else 1.0)
        else:
            ps = seg_dx(rp, x, a, b, cu)[1]
        q = rs * (b + a * rs)
        qu = cu + q
        qd = cd + q
        one_m = 1.0 - qu / qd
        # the brake rs -> r_end (0 <= r_end <= rs), based at r_end as seg() would
        t_b, p_b = seg_dx(r_end, rs - r_end, a, b, cd)  # (negated)
        f = ps - p_b + miss0
        df = rs * one_m
        # dr_s/dsigma = q_up(r_s); d/dr (q_up/q_down) = q'(cd - cu)/q_down^2
        dq = 2.0 * a * rs + b
        d2f = qu * (one_m - rs * dq * dcu / (qd * qd))
        if f == 0.0:
            return finish(s, rs, ps, 0.0, -t_b, -p_b)
        if f < 0.0:
            lo = s
        else:
            hi = s
        # Halley's step (cubic convergence), Newton's where its denominator fails
        den = 2.0 * df * df - f * d2f
        if df > 0.0 and den > 0.0:
            s_new = s - 2.0 * f * df / den
            stop = _HALLEY_STOP
        else:
            s_new = s - f / df if df > 0.0 else math.nan
            stop = _NEWTON_STOP
        step = abs(s_new - s)
        # the error left after this step is ~ its size cubed (Halley) or squared (Newton)
        if step <= stop * s or (
                step < 0.1 * prev < math.inf and step ** 3 <= 1e-16 * s * prev ** 2):
            if lo <= s_new <= hi and step > 4e-16 * s:  # else rs, ps of s are as good
                # rs, ps at s_new by Taylor from s (r' = q_up, r'' = q_up' q_up): the step is
                # below 5e-6 s, the d^3 (rate) and d^4 (heading) terms below rounding
                # (with the third derivative of the rate, q_up (2 a q_up + q_up_r^2), too)
                d = s_new - s
                s = s_new
                r3d = qu * (2.0 * a * qu + dq * dq) * d * d / 6.0
                ps += d * (rs + 0.5 * d * qu * (1.0 + d * dq / 3.0) + 0.25 * r3d * d)
                D = d * (qu * (1.0 + 0.5 * dq * d) + r3d)  # the change of rs
                # the brake rs -> r_end at rs + D by Taylor in D (Q = q_down(rs) < 0):
                # dt/dr = -1/Q, d2t = Q_r/Q^2, d3t = 2a/Q^2 - 2 Q_r^2/Q^3; dp/dr = r dt/dr
                iq = 1.0 / qd
                t_b = -t_b + D * iq * (-1.0 + D * iq * (0.5 * dq + D * (
                    a / 3.0 - dq * dq * iq / 3.0)))
                p_b = -p_b + D * iq * (-rs + D * (0.5 * (-1.0 + rs * dq * iq) + D * iq * (
                    dq / 3.0 + rs * a / 3.0 - rs * dq * dq * iq / 3.0)))
                rs += D
                return finish(s, rs, ps, 0.0, t_b, p_b)
            return finish(s, rs, ps, 0.0, -t_b, -p_b)
        prev = step
        if not lo < s_new < hi:  # (also NaN) bisect, or expand an open bracket
            s_new = 0.5 * (lo + hi) if hi < math.inf else 2.0 * s + h
            done = hi - lo <= 4.0 * _RTOL * hi
        elif hi == math.inf and s_new > 2.0 * s + h:
            s_new = 2.0 * s + h
            done = False
        else:
            done = False
        s = s_new
        if done:
            rs, ps = _arcs.advance(rp, a, b, cu, s, req)
            break
    else:
        raise ConvergenceError(
            f"switch-time iteration did not converge in {_MAX_ITER} steps (bracket [{lo!r}, "
            f"{hi!r}] s); please report this manoeuvre: r0={r0!r}, r3={r3!r}, target={target!r}")
    return finish(s, rs, ps, 0.0)


_OFFSETS: dict[tuple[float, ...], float] = {}


def _asymptote_offset(a, b, cu, cd, rp, r_end, req) -> float:
    """``lag(rp -> req) + brake(req -> r_end)`` (rad): the heading a long move needs beyond
    ``req * sigma``. Rest-to-rest values are cached per vehicle and torque order."""
    rest = rp == 0.0 and r_end == 0.0
    if rest:
        key = (a, b, cu, cd)
        off = _OFFSETS.get(key)
        if off is not None:
            return off
    off = _arcs.lag(rp, req - rp, a, b, cu, req) + _arcs.seg(req, r_end, a, b, cd)[1]
    if rest and len(_OFFSETS) < 256:
        _OFFSETS[key] = off
    return off


def _initial_sigma(a, b, cu, cd, r0, r3, rp, req, target, s_lo, s_hi, r_end, p_tail):
    """Starting point of the Newton iteration and a time scale ``h`` (s) for bracket expansion.

    The optimum lies between the double integrator's switch (short moves) and the long-move
    asymptote ``req sigma + lag(req) + brake(req) = target`` (exact up to
    ``exp(-2 mu sigma)``); the guess blends them by the double integrator's switch rate over
    the terminal rate, and is kept strictly inside the bracket."""
    h = math.sqrt(2.0 * abs(target) / cu) + (abs(r0) + abs(r3)) / cu
    if rp > req:  # r0 beyond the terminal rate: the asymptote alone
        s = (target - _asymptote_offset(a, b, cu, cd, rp, r_end, req) - p_tail) / req
        x = 0.0
    else:
        rs_di = math.sqrt(max((cu * r3 * r3 - cd * max(r0, 0.0) ** 2
                               - 2.0 * cu * cd * target) / (cu - cd), 0.0))
        s = (rs_di - rp) / cu
        x = rs_di / req  # (0 for req = inf)
    if x > 0.25:
        # blend towards the long-move asymptote, w = 1 - exp(-(x/0.725)^2.53): fitted to the
        # optimum's sigma on the bundled vehicles (within ~15 % of the gap between the two)
        s_as = (target - _asymptote_offset(a, b, cu, cd, rp, r_end, req) - p_tail) / req
        if s_as > s:
            s += (s_as - s) * -math.expm1(-((x / 0.725) ** 2.53))
    if not s > s_lo:
        s = s_lo + h
    if s_hi < math.inf and not s < s_hi:
        s = 0.5 * (s_lo + s_hi)
    return s, h


def plan(model: YawModel, psi0: float, psi3: float, r0: float = 0.0, r3: float = 0.0,
         r_max: float | None = None) -> Trajectory:
    """Exact minimum-time heading trajectory from ``(psi0, r0)`` to ``(psi3, r3)``.

    Parameters
    ----------
    model : YawModel
        The yaw model (paper eq. 5-7).
    psi0, psi3 : float
        Initial and target heading (rad). The change ``psi3 - psi0`` is taken literally
        (multi-turn manoeuvres allowed); use :func:`shortest_turn` to wrap it.
    r0 : float
        Initial yaw rate (rad/s): any finite value, a measured state. At or beyond a terminal
        rate the rate decays towards it under either torque and the plan is still the
        minimum-time one with at most one switch; beyond ``r_max`` the plan first applies
        full torque against the rate until ``|r| = r_max`` (a ``"recover"`` phase, or the
        start of the first phase when that has the same torque) and is the minimum-time plan
        from there (``docs/structure.md``).
    r3 : float
        Final yaw rate (rad/s), strictly between the terminal rates and within ``r_max``.
    r_max : float, optional
        Yaw-rate limit ``|r| <= r_max`` (rad/s). ``None``: no limit, the plan is bang-bang with
        one switch and no cruise.

    Returns
    -------
    Trajectory
        Duration, switch times, phases and the exact state ``at(t)``.

    Raises
    ------
    InvalidParameterError
        NaN or infinite input, ``r_max <= 0``, a model that is not a YawModel
        (``r_max = inf`` means no limit).
    UnreachableStateError
        ``r3`` at or beyond a terminal rate (no torque holds it), or beyond ``r_max``.
    """
    d = model._derived if type(model) is YawModel else None
    if not (d is not None and type(psi0) is float and type(psi3) is float
            and type(r0) is float and type(r3) is float and d[6] < r0 < d[5]
            and d[6] < r3 < d[5] and -math.inf < psi0 < math.inf
            and -math.inf < psi3 < math.inf
            and (r_max is None or (type(r_max) is float and 0.0 < r_max < math.inf
                                   and abs(r0) <= r_max and abs(r3) <= r_max))):
        # not the common all-float valid request: the full validation (and its errors)
        psi0, psi3, r0, r3, r_max = validate_request(model, psi0, psi3, r0, r3, r_max,
                                                     any_r0=True)
        d = model._derived
    dpsi = psi3 - psi0
    alpha, a, b, c_hi, c_lo, req_hi, req_lo = d
    r0_in = r0
    rec = None
    if r_max is not None and abs(r0) > r_max:
        # r0 beyond the rate limit: full torque against the rate until |r| = r_max, then the
        # usual plan from there (docs/structure.md, "Starting beyond the rate limit")
        r_in = math.copysign(r_max, r0)
        A, c, u_rec = (a, c_lo, model.u_min) if r0 > 0.0 else (-a, c_hi, model.u_max)
        t_rec, p_rec = _arcs.seg(r0, r_in, A, b, c)
        rec = (t_rec, r0, r_in, A, c, u_rec, p_rec)
        r0 = r_in
        dpsi -= p_rec
    # the switching curve: the heading G of the single arc r0 -> r3 (none when r0 == r3)
    pre = None
    mirror = None
    if r_max is not None and r0 != r3:
        # a cruise first: with r0, r3 >= 0 (in the frame of the move) G is at most the heading
        # of the cruise threshold (the single arc is part of accelerate-to-r_max-and-brake),
        # so a move beyond the threshold needs no G; the check is _solve_plus's own
        sgn = 1.0 if r0 >= 0.0 and r3 >= 0.0 and dpsi >= 0.0 else (
            -1.0 if r0 <= 0.0 and r3 <= 0.0 and dpsi <= 0.0 else 0.0)
        if sgn != 0.0:
            cu, cd, ru = (c_hi, c_lo, req_hi) if sgn > 0.0 else (-c_lo, -c_hi, -req_lo)
            if r_max < ru and not _limit_slack(a, b, cu, cd, sgn * r0, sgn * r3, r_max,
                                               sgn * dpsi):
                R0, R3 = sgn * r0, sgn * r3
                t_acc, p_acc = _arcs.seg(R0, r_max, a, b, cu)
                t_b, p_b = _arcs.seg_dx(R3, r_max - R3, a, b, cd)
                pre = (t_acc, p_acc, t_b, p_b)
                if sgn * dpsi - p_acc + p_b - 0.0 >= 0.0:
                    mirror = sgn < 0.0
                pre_mirror = sgn < 0.0
    if mirror is None:
        mirror = dpsi < (_arc(r0, r3, a, b, c_hi if r3 >= r0 else c_lo)[1] if r0 != r3 else 0.0)
    if pre is not None and mirror != pre_mirror:
        pre = None
    if mirror:
        arcs, rs = _solve_plus(a, b, -c_lo, -c_hi, -r0, -r3, -dpsi, r_max, -req_lo, -req_hi,
                               pre)
        sg = -1.0
        u_acc, u_brk = model.u_min, model.u_max
    else:
        arcs, rs = _solve_plus(a, b, c_hi, c_lo, r0, r3, dpsi, r_max, req_hi, req_lo, pre)
        sg = 1.0
        u_acc, u_brk = model.u_max, model.u_min
    t = 0.0
    psi = psi0
    phases: list[Phase] = []
    seg_list = []
    new = tuple.__new__
    last_kind = None
    last_u = None
    if rec is not None:  # the recovery arc, already in the original frame
        t_rec, rb, re, A, c, u, dp = rec
        seg_list.append((0.0, rb, psi, A, c, u, math.inf, False))
        phases.append(new(Phase, ("recover", 0.0, t_rec, u, rb, re, psi, psi + dp)))
        last_kind, last_u = "recover", u
        t, psi = t_rec, psi + dp
    for dur, rb, re, s, c, kind, req, dp in arcs:  # back to the original frame
        if mirror:
            rb, re, c, dp, req, s = -rb, -re, -c, -dp, -req, -s
        if kind == "cruise":
            u = -alpha * (a * rb * abs(rb) + b * rb)  # model.holding_torque(rb)
        else:
            u = u_acc if kind == "accelerate" else u_brk
        # (an arc that holds its rate, r0 at the terminal rate, is evaluated as a cruise)
        seg_list.append((t, rb, psi, s * a, c, u, req, kind == "cruise" or rb == re))
        if u == last_u and kind != "cruise" and last_kind != "cruise":
            # one torque phase: the two one-sign parts of an arc, or a recovery and the arc
            # that continues it (which names the phase)
            last = phases.pop()
            phases.append(new(Phase, (kind, last[1], last[2] + dur, u, last[4], re, last[6],
                                      psi + dp)))
        else:
            phases.append(new(Phase, (kind, t, dur, u, rb, re, psi, psi + dp)))
            last_kind = kind
        last_u = u
        t += dur
        psi += dp
    return Trajectory._make(model, psi0, psi3, r0_in, r3, r_max, t,
                            tuple([ph[1] + ph[2] for ph in phases[:-1]]), sg * rs, tuple(phases),
                            tuple(seg_list))


# ---------------------------------------------------------------------------- batch
@dataclass(frozen=True, eq=False, repr=False)
class BatchPlan:
    """Result of :func:`plan_many`: arrays shaped like the broadcast inputs.

    Every plan is the phase skeleton *recover - accelerate - cruise - brake*
    (``docs/structure.md``): the recovery from a start beyond the rate limit (full torque
    against the rate until ``|r| = r_max``), the first full-torque phase of the plan, the
    cruise at the rate limit (holding torque) and the last full-torque phase. Each duration is
    stored exactly and is 0 where the phase is absent. The phases of non-zero duration, with
    neighbours of equal torque joined, are the ``phases`` of the :class:`Trajectory` that
    :func:`plan` returns for the same manoeuvre.

    Attributes
    ----------
    model : YawModel
        The vehicle planned for.
    duration : ndarray
        Minimum arrival times (s).
    recover_duration, accelerate_duration, cruise_duration, brake_duration : ndarray
        Durations of the four phases (s), 0 where absent.
    switch_rate : ndarray
        Signed yaw rate at the switch, or of the cruise (rad/s).
    recover_torque : ndarray
        Torque against the start rate (N m): ``u_min`` where ``r0 > 0``, else ``u_max``; the
        torque of the recovery where ``recover_duration > 0``.
    accelerate_torque, brake_torque : ndarray
        Torques of the first and the last full-torque phase of the plan (N m), ``u_max`` and
        ``u_min`` or the reverse.
    """

    model: YawModel
    duration: np.ndarray
    recover_duration: np.ndarray
    accelerate_duration: np.ndarray
    cruise_duration: np.ndarray
    brake_duration: np.ndarray
    switch_rate: np.ndarray
    recover_torque: np.ndarray
    accelerate_torque: np.ndarray
    brake_torque: np.ndarray

    @property
    def t_switch(self) -> np.ndarray:
        """End of the accelerate phase (s from the start), ``recover_duration +
        accelerate_duration``: the (first) switch of a plan without a cruise."""
        return self.recover_duration + self.accelerate_duration

    @property
    def t_brake(self) -> np.ndarray:
        """Start of the brake phase (s from the start), ``t_switch + cruise_duration``: equal
        to :attr:`t_switch` when there is no cruise."""
        return self.t_switch + self.cruise_duration

    def _switch_flags(self) -> list[np.ndarray]:
        """For each phase boundary (end of recover, accelerate, cruise): does the torque change
        there, i.e. is the phase non-empty and the next non-empty one of another torque."""
        hold = np.zeros(())  # stands for the cruise's torque: never a bound (u_min < 0 < u_max)
        durs = (self.recover_duration, self.accelerate_duration, self.cruise_duration,
                self.brake_duration)
        torques = (self.recover_torque, self.accelerate_torque, hold, self.brake_torque)
        flags = []
        for j in range(3):
            has_next = np.zeros(self.duration.shape, dtype=bool)
            nxt_u = np.zeros(self.duration.shape)
            for k in range(3, j, -1):  # the first non-empty phase after j
                nxt_u = np.where(durs[k] > 0.0, torques[k], nxt_u)
                has_next |= durs[k] > 0.0
            flags.append((durs[j] > 0.0) & has_next & (nxt_u != torques[j]))
        return flags

    @property
    def n_switches(self) -> np.ndarray:
        """Number of torque changes of each manoeuvre (0, 1 or 2): ``len`` of its
        :attr:`switch_times`."""
        return sum(f.astype(np.int8) for f in self._switch_flags())

    @cached_property
    def switch_times(self) -> np.ndarray:
        """Object array shaped like :attr:`duration`: for each manoeuvre the tuple of times
        (s, from its start) at which the torque changes, exactly as
        :attr:`Trajectory.switch_times` (``docs/api.md``)."""
        flags = self._switch_flags()
        ends = (self.recover_duration, self.t_switch, self.t_brake)
        out = np.empty(self.duration.shape, dtype=object)
        flat = out.reshape(-1)
        cols = [e.ravel().tolist() for e in ends] + [f.ravel().tolist() for f in flags]
        for i, (e1, e2, e3, f1, f2, f3) in enumerate(zip(*cols, strict=True)):
            flat[i] = tuple(e for e, f in ((e1, f1), (e2, f2), (e3, f3)) if f)
        return out

    def __len__(self) -> int:
        return int(self.duration.size)

    def __repr__(self) -> str:
        if self.duration.size == 0:
            return f"BatchPlan(n=0, shape={self.duration.shape})"
        return (f"BatchPlan(n={self.duration.size}, duration=[{self.duration.min():.6g}, "
                f"{self.duration.max():.6g}] s)")


def _barc(rf, rt, a, b, c):
    """Vectorised :func:`_arc` (``c`` a scalar or an array like ``rf``)."""
    cross = rf * rt < 0.0
    A1 = np.where((rf > 0.0) | (rt > 0.0) & ~cross, a, -a)
    t, p = _batch.seg(rf, np.where(cross, 0.0, rt), A1, b, c)
    k = np.nonzero(cross)[0]
    if k.size:
        t2, p2 = _batch.seg(0.0, rt[k], np.where(rt[k] > 0.0, a, -a), b, _batch._sub(c, k))
        t[k] += t2
        p[k] += p2
    return t, p


def _as_float_array(name: str, v) -> np.ndarray:
    """``v`` as a float array; complex, boolean and non-numeric input raise like :func:`plan`."""
    arr = np.asarray(v)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "O":
            try:
                arr = arr.astype(float)
            except (TypeError, ValueError):
                raise InvalidParameterError(name, v, "real numbers (an array of floats)") \
                    from None
        else:
            raise InvalidParameterError(name, v, "real numbers (an array of floats)",
                                        f"got an array of dtype {arr.dtype}")
    return arr


def plan_many(model: YawModel, dpsi, r0=0.0, r3=0.0, r_max=None) -> BatchPlan:
    """Vectorised minimum-time plans of many manoeuvres of one vehicle.

    Parameters
    ----------
    model : YawModel
        The vehicle.
    dpsi : array_like
        Heading changes ``psi3 - psi0`` (rad).
    r0, r3 : array_like, optional
        Initial and final rates (rad/s), broadcast against ``dpsi``; ``r0`` anywhere (as for
        :func:`plan`), ``r3`` strictly between the terminal rates and within ``r_max``.
    r_max : array_like or None, optional
        Rate limits (rad/s); ``None`` (or ``inf`` entries) for none.

    Returns
    -------
    BatchPlan
        Durations, phase durations and switch rates equal to :func:`plan`'s to ~1e-13.

    Raises
    ------
    InvalidParameterError, UnreachableStateError
        As :func:`plan`, naming the first offending element (``dpsi[3]``).
    """
    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a tot_closedform.YawModel")
    rm_in = np.inf if r_max is None else r_max
    arrays = [_as_float_array(n, v) for n, v in (("dpsi", dpsi), ("r0", r0), ("r3", r3),
                                                 ("r_max", rm_in))]
    dpsi, r0, r3, rm = (np.array(v, dtype=float) for v in np.broadcast_arrays(*arrays))
    shape = dpsi.shape
    dpsi, r0, r3, rm = (v.ravel() for v in (dpsi, r0, r3, rm))
    _check_many(model, dpsi, r0, r3, rm, r_max is None)
    out = np.empty((9, dpsi.size))
    for i in range(0, dpsi.size, _CHUNK):  # chunks that stay in cache: ~2x faster than 1e6
        c = slice(i, i + _CHUNK)
        out[:, c] = _plan_chunk(model, dpsi[c], r0[c], r3[c], rm[c])
    return BatchPlan(model, *(v.reshape(shape) for v in out))


def _plan_chunk(model, dpsi, r0, r3, rm):
    """Rows: duration, recover, accelerate, cruise and brake durations, switch rate,
    recover, accelerate and brake torques (the fields of :class:`BatchPlan`)."""
    a, b = model.a, model.b
    c_hi, c_lo = model.c_max, model.c_min
    # a start beyond the rate limit: full torque against the rate back to it (as plan())
    rec = np.nonzero(np.abs(r0) > rm)[0]
    if rec.size:
        r0 = r0.copy()
        dpsi = dpsi.copy()
        pos = r0[rec] > 0.0
        r_in = np.copysign(rm[rec], r0[rec])
        t_rec, p_rec = _batch.seg(r0[rec], r_in, np.where(pos, a, -a), b,
                                  np.where(pos, c_lo, c_hi))
        r0[rec] = r_in
        dpsi[rec] -= p_rec
    G = np.empty_like(dpsi)
    upward = r3 >= r0
    for sel, c in ((upward, c_hi), (~upward, c_lo)):
        k = np.nonzero(sel)[0]
        if k.size:
            G[k] = _barc(r0[k], r3[k], a, b, c)[1]
    mirror = dpsi < G
    out = np.empty((9, dpsi.size))
    out[1] = 0.0
    out[6] = np.where(r0 > 0.0, model.u_min, model.u_max)
    out[7] = np.where(mirror, model.u_min, model.u_max)
    out[8] = np.where(mirror, model.u_max, model.u_min)
    for flip, cu, cd in ((False, c_hi, c_lo), (True, -c_lo, -c_hi)):
        k = np.nonzero(mirror == flip)[0]
        if k.size == 0:
            continue
        sg = -1.0 if flip else 1.0
        res = _solve_plus_many(a, b, cu, cd, sg * r0[k], sg * r3[k], sg * dpsi[k], rm[k],
                               dpsi[k])
        out[0, k] = res[0]
        out[2:5, k] = res[1:4]
        out[5, k] = sg * res[4]
    if rec.size:
        out[1, rec] = t_rec
        out[0, rec] += t_rec
    return out


def _solve_plus_many(a, b, cu, cd, R0, R3, D, rm, dpsi_in):
    """Vectorised :func:`_solve_plus` for one torque order (scalars ``cu > 0 > cd``).

    Returns the duration, the accelerate, cruise and brake durations and the switch rate."""
    n = D.size
    req = terminal_rate(a, b, cu)
    neg = R0 < 0.0
    t_neg, p_neg = _batch.seg(np.where(neg, R0, 0.0), 0.0, -a, b, cu)
    rp = np.where(neg, 0.0, R0)
    target = D - p_neg
    up = R3 > rp
    rs_lo = np.where(up, R3, rp)  # the switch rate at the lower end of the bracket
    s_lo, p_lo = _batch.seg(rp, rs_lo, a, b, cu)
    # the brake's negative-rate tail 0 -> R3 < 0 does not depend on the switch
    tail = R3 < 0.0
    t_tail, p_tail = _batch.seg(0.0, np.where(tail, R3, 0.0), -a, b, cd)
    r_end = np.where(tail, 0.0, R3)
    s_hi = np.full(n, np.inf)
    t_cr = np.zeros(n)
    rs = np.zeros(n)
    sigma = np.zeros(n)
    todo = np.ones(n, dtype=bool)
    k = np.nonzero(rm < req)[0]
    if k.size:
        t_acc, p_acc = _batch.seg(rp[k], rm[k], a, b, cu)
        p_brk = _batch.seg(rm[k], r_end[k], a, b, cd)[1] + p_tail[k]
        excess = target[k] - p_acc - p_brk
        cruise = excess >= 0.0
        kc = k[cruise]
        sigma[kc] = t_acc[cruise]
        t_cr[kc] = excess[cruise] / rm[kc]
        rs[kc] = rm[kc]
        todo[kc] = False
        s_hi[k[~cruise]] = t_acc[~cruise]

    def F(rpa, rea, missa, s):
        """Heading miss and its first two derivatives in sigma (``missa``: p_tail - target)."""
        r_s, ps = _batch.advance(rpa, a, b, cu, s, req)
        if isinstance(rea, float):  # every brake ends at rest: seg(r_s, 0), based at 0
            pb = _batch.seg_dx(0.0, r_s, a, b, cd)[1]
            np.negative(pb, out=pb)
        else:
            pb = _batch.seg(r_s, rea, a, b, cd)[1]
        pb += missa
        pb += ps
        q = r_s * (b + a * r_s)
        qu = cu + q
        qd = cd + q
        one_m = qu / qd
        np.subtract(1.0, one_m, out=one_m)
        d2f = r_s * (2.0 * a * r_s + b)
        d2f *= (cd - cu)
        d2f /= qd * qd
        np.subtract(one_m, d2f, out=d2f)
        d2f *= qu
        one_m *= r_s
        return pb, one_m, d2f

    idx = np.nonzero(todo)[0]
    if idx.size:  # a single arc when the lower end of the bracket already reaches the target
        f_lo = (p_lo[idx] + _batch.seg(rs_lo[idx], r_end[idx], a, b, cd)[1] + p_tail[idx]
                - target[idx])
        done = (f_lo >= 0.0) | ~(s_hi[idx] > s_lo[idx])
        sigma[idx[done]] = s_lo[idx[done]]
        idx = idx[~done]
    if idx.size:
        # a start at the first arc's equilibrium (r0 at the terminal rate): the first arc
        # holds the rate, the switch time is explicit (as _solve_plus)
        stat = (cu + rp[idx] * (b + a * rp[idx]) == 0.0) | (rp[idx] == req)
        if stat.any():
            ks = idx[stat]
            p_b = _batch.seg(rp[ks], r_end[ks], a, b, cd)[1]
            sigma[ks] = np.maximum((target[ks] - p_b - p_tail[ks]) / rp[ks], 0.0)
            idx = idx[~stat]
    if idx.size:
        tg, rpi, R0i, R3i = target[idx], rp[idx], R0[idx], R3[idx]
        lo = s_lo[idx].copy()
        hi = s_hi[idx].copy()
        h = np.sqrt(2.0 * np.abs(tg) / cu) + (np.abs(R0i) + np.abs(R3i)) / cu
        rs_di = np.sqrt(np.maximum((cu * R3i ** 2 - cd * np.maximum(R0i, 0.0) ** 2
                                    - 2.0 * cu * cd * tg) / (cu - cd), 0.0))
        s = (rs_di - rpi) / cu
        # the same start as _initial_sigma: blended towards the long-move asymptote
        x = rs_di / req  # (0 for req = inf)
        above = rpi > req  # r0 beyond the terminal rate: the asymptote alone
        x[above] = 0.0
        k = np.nonzero(x > 0.25)[0]
        if k.size:
            if not (rpi[k].any() or r_end[idx[k]].any()):  # all rest to rest
                off = _asymptote_offset(a, b, cu, cd, 0.0, 0.0, req)
            else:
                off = (_batch.lag(rpi[k], req - rpi[k], a, b, cu, req)
                       + _batch.seg(np.full(k.size, req), r_end[idx[k]], a, b, cd)[1])
            s_as = (tg[k] - off - p_tail[idx[k]]) / req
            w = -np.expm1(-((x[k] / 0.725) ** 2.53))
            s[k] += np.maximum(s_as - s[k], 0.0) * w
        k = np.nonzero(above)[0]
        if k.size:
            off = (_batch.lag(rpi[k], req - rpi[k], a, b, cu, req)
                   + _batch.seg(np.full(k.size, req), r_end[idx[k]], a, b, cd)[1])
            s[k] = (tg[k] - off - p_tail[idx[k]]) / req
        s = np.where(s > lo, s, lo + h)
        s = np.where(np.isfinite(hi) & ~(s < hi), 0.5 * (lo + hi), s)
        act = None  # None: every element of idx is still iterating (no gathers)
        prev = np.full(idx.size, np.inf)
        rei, missi = r_end[idx], p_tail[idx] - tg
        # a start (end) rate 0 for all: a scalar, one q0 per arc in the batch kernels
        rpi = 0.0 if not rpi.any() else rpi
        rei = 0.0 if not rei.any() else rei
        first = True
        for _ in range(_MAX_ITER):
            if act is None:
                sa, la, ha, hh, pa = s, lo, hi, h, prev
                f, df, d2f = F(rpi, rei, missi, sa)
            else:
                sa, la, ha, hh, pa = s[act], lo[act], hi[act], h[act], prev[act]
                f, df, d2f = F(_batch._sub(rpi, act), _batch._sub(rei, act), missi[act], sa)
            la = np.where(f < 0.0, sa, la)
            ha = np.where(f > 0.0, sa, ha)
            den = 2.0 * df * df - f * d2f
            halley = (df > 0.0) & (den > 0.0)
            all_halley = bool(halley.all())
            with np.errstate(divide="ignore", invalid="ignore"):
                if all_halley:
                    s_new = 2.0 * f * df
                    s_new /= den
                    np.subtract(sa, s_new, out=s_new)
                else:
                    s_new = np.where(halley, sa - 2.0 * f * df / den,
                                     np.where(df > 0.0, sa - f / df, np.nan))
            open_ = ~np.isfinite(ha)
            step = np.abs(s_new - sa)
            # as in _solve_plus: a Halley (Newton) step below 1e-6 (1e-9), or a predicted
            # remaining error step^3/prev^2 below 1e-16
            with np.errstate(invalid="ignore", over="ignore"):
                if all_halley:
                    tiny = step <= _HALLEY_STOP * sa
                else:
                    tiny = step <= np.where(halley, _HALLEY_STOP, _NEWTON_STOP) * sa
                if not first:  # (prev = inf on the first pass)
                    tiny |= (step < 0.1 * pa) & np.isfinite(pa) & (
                        step ** 3 <= 1e-16 * sa * pa ** 2)
            inside = (la < s_new) & (s_new < ha)
            if all_halley and bool(inside.all()) and not bool(
                    (open_ & (s_new > 2.0 * sa + hh)).any()):
                # the usual pass: every step a Halley step inside the bracket (bad, grow
                # all False below; f == 0 gives s_new == sa)
                conv = tiny | (f == 0.0)
            else:
                bad = ~tiny & ~inside
                grow = open_ & ~bad & (s_new > 2.0 * sa + hh)
                newton = ~bad & ~grow
                s_new = np.where(bad, np.where(open_, 2.0 * sa + hh, 0.5 * (la + ha)),
                                 np.where(grow, 2.0 * sa + hh, s_new))
                s_new = np.where((f == 0.0) | (tiny & ~((la <= s_new) & (s_new <= ha))), sa,
                                 s_new)
                conv = (f == 0.0) | (newton & tiny) | (
                    bad & ~open_ & ((ha - la) <= 4 * _RTOL * ha))
            first = False
            if act is None:
                lo, hi, prev, s = la, ha, step, s_new
                if bool(conv.any()):
                    act = np.nonzero(~conv)[0]
            else:
                lo[act], hi[act], prev[act] = la, ha, step
                s[act] = s_new
                act = act[~conv]
            if act is not None and act.size == 0:
                break
        else:
            i = int(idx[act[0]] if act is not None else idx[0])
            raise ConvergenceError(
                f"switch-time iteration did not converge in {_MAX_ITER} steps for a "
                f"manoeuvre with dpsi={float(dpsi_in[i])!r}")
        sigma[idx] = s
    k = np.nonzero(todo)[0]
    rs[k] = _batch.rate_after(rp[k], a, b, cu, sigma[k])
    if r_end.any():
        t_brk = _batch.seg(rs, r_end, a, b, cd)[0] + t_tail
    else:  # every brake ends at rest: seg(rs, 0), based at 0
        t_brk = t_tail - _batch.seg_dx(0.0, rs, a, b, cd)[0]
    t1 = t_neg + sigma
    return t1 + t_cr + t_brk, t1, t_cr, t_brk, rs


def _check_many(model, dpsi, r0, r3, rm, no_limit):
    for name, v in (("dpsi", dpsi), ("r0", r0), ("r3", r3)):
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidParameterError(f"{name}[{i}]", float(v[i]), "a finite real number")
    if not no_limit:
        bad = np.isnan(rm) | (rm <= 0.0)
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidParameterError(f"r_max[{i}]", float(rm[i]),
                                        "> 0 rad/s (inf for no limit)")
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    bad = ~((lo < r3) & (r3 < hi))
    if bad.any():
        i = int(np.argmax(bad))
        raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                    f"strictly between the terminal rates ({lo:.12g}, "
                                    f"{hi:.12g}) rad/s")
    bad = np.abs(r3) > rm
    if bad.any():
        i = int(np.argmax(bad))
        raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                    f"within +-r_max = {float(rm[i])!r} rad/s")
