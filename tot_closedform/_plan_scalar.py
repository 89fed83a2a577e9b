"""The scalar planner :func:`plan` (one manoeuvre, python floats; ``docs/planner.md``).

Choose the torque order by the switching curve, map the manoeuvre into that order's canonical
frame (:class:`~tot_closedform.model.TorqueOrder`), solve for the first arc's duration
(:func:`_solve_plus`: Halley's iteration on the shared formulas of
:mod:`tot_closedform._switch`) and build the phases and the trajectory's arcs in the original
frame.
"""

from __future__ import annotations

import math

from . import arcs as _arcs
from ._ranges import HEADING_MAX, RATE_LIMIT_MIN, RATE_MAX, validate_request
from ._switch import (
    _BLEND_FROM,
    _HALLEY_STOP,
    _MAX_ITER,
    _NEWTON_STOP,
    _RTOL,
    _TAYLOR_MAX,
    _TAYLOR_MAX_SQ,
    blend_weight,
    converged,
    cruise_excess,
    di_switch_rate_sq,
    limit_slack,
    miss,
    resolvable,
    rest_offset,
    taylor_exit,
    unresolvable,
)
from .dynamics import holding_torque
from .errors import ConvergenceError
from .model import TorqueOrder, YawModel
from .trajectory import Phase, Trajectory


def _arc(rf: float, rt: float, a: float, b: float, c: float) -> tuple[float, float]:
    """Time (s) and heading change (rad) of one constant-torque arc from rate ``rf`` to ``rt``
    (rad/s), split at ``r = 0`` where it crosses zero (``A = a`` for ``r >= 0``, ``-a`` for
    ``r <= 0``); ``c = u/alpha`` (rad/s^2)."""
    if rf * rt < 0.0:
        t1, p1 = _arcs.seg(rf, 0.0, a if rf > 0 else -a, b, c)
        t2, p2 = _arcs.seg(0.0, rt, a if rt > 0 else -a, b, c)
        return t1 + t2, p1 + p2
    return _arcs.seg(rf, rt, a if (rf > 0 or rt > 0) else -a, b, c)


def _solve_plus(o: TorqueOrder, r0: float, r3: float, dpsi: float, r_max: float | None,
                pre: tuple[float, float, float, float] | None = None):
    """The plan in the canonical frame of ``o``: torque ``cu > 0`` then ``cd < 0``,
    ``dpsi >= G``; rates (rad/s) and heading (rad) in that frame.

    Returns the pieces ``(t_neg, p_neg, sigma, r_s, p_acc, t_cruise, t_b, p_b, t_tail,
    p_tail)``: time (s) and heading (rad) of the first arc's negative-rate part ``r0 < 0 -> 0``,
    the duration ``sigma`` of its positive-rate part, the switch (or cruise) rate ``r_s``
    (rad/s) and that part's heading, the cruise's duration, the brake ``r_s -> max(r3, 0)``
    and its negative-rate tail ``0 -> r3 < 0``; each duration computed directly, 0 where
    absent. ``pre``: the rate-limit check's ``seg(r0, r_max)`` and ``seg_dx(r3, r_max - r3)``
    when already computed (``r0, r3 >= 0``)."""
    a, b, cu, cd, req = o.a, o.b, o.cu, o.cd, o.r_up
    if r0 < 0.0:
        t_neg, p_neg = _arcs.seg(r0, 0.0, -a, b, cu)
        rp = 0.0
    else:
        t_neg = p_neg = 0.0
        rp = r0
    target = dpsi - p_neg
    # the brake's negative-rate tail 0 -> r3 < 0 does not depend on the switch
    if r3 < 0.0:
        t_tail, p_tail = _arcs.seg(0.0, r3, -a, b, cd)
        r_end = 0.0
    else:
        t_tail = p_tail = 0.0
        r_end = r3

    s_lo, p_lo = _arcs.seg(rp, r3, a, b, cu) if r3 > rp else (0.0, 0.0)
    s_hi = math.inf
    if r_max is not None and r_max < req and not limit_slack(a, b, cu, cd, rp, r_end, r_max,
                                                             target - p_tail):
        if pre is None:
            t_acc, p_acc = _arcs.seg(rp, r_max, a, b, cu)
            t_b, p_b = _arcs.seg_dx(r_end, r_max - r_end, a, b, cd)  # seg(r_max, r_end), negated
        else:
            t_acc, p_acc, t_b, p_b = pre
        excess = cruise_excess(target, p_acc, -p_b, p_tail)
        if excess >= 0.0:
            return t_neg, p_neg, t_acc, r_max, p_acc, excess / r_max, -t_b, -p_b, t_tail, p_tail
        s_hi = t_acc

    if s_lo > 0.0:
        rs_lo = r3
        f_lo = p_lo + (_arcs.seg(r3, r_end, a, b, cd)[1] if r3 != r_end else 0.0) + p_tail \
            - target
    else:
        rs_lo = rp
        f_lo = (_arcs.seg(rp, r_end, a, b, cd)[1] if rp != r_end else 0.0) + p_tail - target
    if f_lo >= 0.0 or not s_hi > s_lo:  # a single arc: the first to rs_lo, the brake from it
        t_b, p_b = _arcs.seg_dx(r_end, rs_lo - r_end, a, b, cd)
        return t_neg, p_neg, s_lo, rs_lo, p_lo, 0.0, -t_b, -p_b, t_tail, p_tail
    if rp == req or cu + rp * (b + a * rp) == 0.0:
        # rp is the first arc's equilibrium (r0 at the terminal rate): the first arc holds rp
        # at full torque, its heading rp sigma is linear and the switch time is explicit
        t_b, p_b = _arcs.seg_dx(r_end, rp - r_end, a, b, cd) if rp != r_end else (0.0, 0.0)
        sig = max((target + p_b - p_tail) / rp, 0.0)
        return t_neg, p_neg, sig, rp, rp * sig, 0.0, -t_b, -p_b, t_tail, p_tail

    s, h = _initial_sigma(o, r0, r3, rp, target, s_lo, s_hi, r_end, p_tail)
    lo, hi = s_lo, s_hi
    prev = math.inf
    f_prev = 0.0
    miss0 = p_tail - target
    t_b = p_b = None  # the brake at the final s, when known
    for _ in range(_MAX_ITER):
        f, df, d2f, rs, ps, t_b, p_b, qu, qd, dq = miss(_arcs, a, b, cu, cd, req, rp, r_end,
                                                        miss0, s)
        t_b, p_b = -t_b, -p_b
        if f == 0.0:
            break
        if f < 0.0:
            lo = s
        else:
            hi = s
        # Halley's step (cubic convergence), Newton's where Halley's correction is not within
        # a factor 2 (far from the root, or F'' rounding noise at a terminal rate); both from
        # the Newton step f/df, which cannot underflow as f df can
        if df > 0.0:
            nt = f / df
            den = 1.0 - 0.5 * nt * (d2f / df)  # Halley: s - nt / den
            if 0.5 <= den <= 2.0:
                s_new = s - nt / den
                tol = _HALLEY_STOP
            else:
                s_new = s - nt
                tol = _NEWTON_STOP
        else:
            s_new = math.nan
            tol = _NEWTON_STOP
        step = abs(s_new - s)
        if converged(step, s if s < s_new else s_new, prev, tol):
            # the converged iterate, inside the bracket (a root at a bracket end: a step that
            # leaves it by rounding ends there)
            s_new = min(max(s_new, lo), hi)
            step = abs(s_new - s)
            if step > 4e-16 * s:  # (else rs, ps of s are as good)
                # the step in units of the first arc's time scale (1/max(mu, |q'|/2)) and the
                # rate change in units of the distance to the brake's nearest root of q_d, at
                # most twice the former where |q_u| <= |q_d| (docs/planner.md, "The Taylor
                # exit"; a qd >= 0: a <= 0 and the brake's qd < 0 on positive rates)
                if step * (o.mu + abs(dq)) <= _TAYLOR_MAX and (
                        abs(qu) <= -qd
                        or (step * qu) * (step * qu) * (dq * dq + a * qd)
                        <= _TAYLOR_MAX_SQ * (qd * qd)):
                    rs, ps, t_b, p_b = taylor_exit(s_new - s, rs, ps, t_b, p_b, a, qu, qd, dq)
                else:
                    rs, ps = _arcs.advance(rp, a, b, cu, s_new, req)
                    t_b = p_b = None
                s = s_new
            break
        prev = step
        if not lo < s_new < hi:  # (also NaN) bisect, or expand an open bracket
            s_new = 0.5 * (lo + hi) if hi < math.inf else 2.0 * s + h
            done = hi - lo <= 4.0 * _RTOL * hi
        elif hi == math.inf and s_new > 2.0 * s + h:
            s_new = 2.0 * s + h
            done = False
        elif f * f_prev < 0.0 and f * f > 0.25 * (f_prev * f_prev) and tol == _NEWTON_STOP:
            # Newton zig-zagging across an inflection of F (a brake through the slow rates of
            # anti-damping): F changed sign without halving; bisect (docs/planner.md)
            s_new = 0.5 * (lo + hi)
            done = hi - lo <= 4.0 * _RTOL * hi
        else:
            done = False
        f_prev = f
        s = s_new
        if done:
            rs, ps = _arcs.advance(rp, a, b, cu, s, req)
            t_b = p_b = None
            break
    else:
        raise ConvergenceError(
            f"switch-time iteration did not converge in {_MAX_ITER} steps (bracket [{lo!r}, "
            f"{hi!r}] s); please report this manoeuvre: r0={r0!r}, r3={r3!r}, target={target!r}")
    if not resolvable(df, s, abs(target) + abs(p_neg) + abs(p_tail)):
        raise unresolvable(df, s, math.ulp(s), r0, r3, target)
    if t_b is None:  # the brake rs -> r_end = seg(rs, r_end), negated
        t_b, p_b = _arcs.seg_dx(r_end, rs - r_end, a, b, cd)
        t_b, p_b = -t_b, -p_b
    return t_neg, p_neg, s, rs, ps, 0.0, t_b, p_b, t_tail, p_tail


def _initial_sigma(o, r0, r3, rp, target, s_lo, s_hi, r_end, p_tail):
    """Starting point (s) of the switch iteration and a time scale ``h`` (s) for bracket
    expansion (``docs/planner.md``, "Initial guess").

    The optimum lies between the double integrator's switch (short moves) and the long-move
    asymptote ``req sigma + lag(req) + brake(req) = target`` (exact up to
    ``exp(-2 mu sigma)``); the guess blends them by the double integrator's switch rate over
    the terminal rate (:func:`blend_weight`), and is kept strictly inside the bracket. From
    beyond the terminal rate the asymptote alone."""
    cu, req = o.cu, o.r_up
    h = math.sqrt(2.0 * abs(target) / cu) + (abs(r0) + abs(r3)) / cu
    if rp > req:
        s = (target - _asymptote_offset(o, rp, r_end) - p_tail) / req
    else:  # (the cached rest-to-rest offset read directly: the common case)
        rs2, gap = di_switch_rate_sq(cu, o.cd, rp, r_end, target - p_tail)
        ce = cu
        b = o.b
        if b > 0.0:
            # anti-damping: again with each arc's acceleration at the middle of its rates
            # (capped at req), where the damping term (b + a r) r is positive (docs/planner.md,
            # "Initial guess")
            a = o.a
            rm = math.sqrt(max(rs2, 0.0))
            if rm > req:
                rm = req
            r1 = 0.5 * (rp + rm)
            r2 = 0.5 * (r_end + rm)
            ce = cu + r1 * (b + a * r1)
            rs2, gap = di_switch_rate_sq(ce, o.cd + r2 * (b + a * r2), rp, r_end,
                                         target - p_tail)
        rs_di = math.sqrt(max(rs2, 0.0))
        s = gap / ((rs_di + rp) * ce) if rs_di > 0.0 else 0.0
        # how far the double integrator's switch goes towards the terminal rate: (rs - rp) /
        # (req - rp), rs - rp = s ce without cancellation; 0 for req = inf
        x = s * ce / (req - rp)
        if x > _BLEND_FROM:
            off = o.rest_offset
            if off is None or rp != 0.0 or r_end != 0.0:
                off = _asymptote_offset(o, rp, r_end)
            s_as = (target - off - p_tail) / req
            if s_as > s:
                s += (s_as - s) * blend_weight(x)
    if not s > s_lo:
        s = s_lo + h
    if s_hi < math.inf and not s < s_hi:
        s = 0.5 * (s_lo + s_hi)
    return s, h


def _asymptote_offset(o: TorqueOrder, rp: float, r_end: float) -> float:
    """``lag(rp -> req) + brake(req -> r_end)`` (rad): the heading a long move needs beyond
    ``req sigma``."""
    if rp == 0.0 and r_end == 0.0:
        return rest_offset(o)
    req = o.r_up
    return _arcs.lag(rp, req - rp, o.a, o.b, o.cu, req) + _arcs.seg(req, r_end, o.a, o.b,
                                                                   o.cd)[1]


def plan(model: YawModel, psi0: float, psi3: float, r0: float = 0.0, r3: float = 0.0,
         r_max: float | None = None) -> Trajectory:
    """Exact minimum-time heading trajectory from ``(psi0, r0)`` to ``(psi3, r3)``.

    Parameters
    ----------
    model : YawModel
        The yaw model (paper eq. 5-7).
    psi0, psi3 : float
        Initial and target heading (rad), ``|psi| <= HEADING_MAX`` (1e50). The change
        ``psi3 - psi0`` is taken literally (multi-turn manoeuvres allowed); use
        :func:`shortest_turn` to wrap it.
    r0 : float
        Initial yaw rate (rad/s): any value with ``|r0| <= RATE_MAX`` (1e50), a measured
        state. At or beyond a terminal rate the rate decays towards it under either torque and
        the plan is still the minimum-time one with at most one switch; beyond ``r_max`` the
        plan first applies full torque against the rate until ``|r| = r_max`` (a
        phase of role ``"recover"``, or the start of the first phase when that has the same
        torque)
        and is the minimum-time plan from there (``docs/structure.md``).
    r3 : float
        Final yaw rate (rad/s), strictly between the terminal rates and within ``r_max``.
    r_max : float, optional
        Yaw-rate limit ``|r| <= r_max`` (rad/s), ``>= RATE_LIMIT_MIN`` (1e-50). ``None`` (or
        ``inf``): no limit, the plan is bang-bang with one switch and no cruise.

    Returns
    -------
    Trajectory
        Duration, switch times, phases (each with its duration computed directly) and the
        exact state ``at(t)``.

    Raises
    ------
    InvalidParameterError
        NaN, infinite, complex or boolean input, ``r_max <= 0``, a model that is not a
        YawModel.
    OutOfRangeError
        A heading, ``r0`` or ``r_max`` outside the supported range (``docs/planner.md``,
        "Supported ranges"; the model's own range is checked when it is built).
    UnreachableStateError
        ``r3`` at or beyond a terminal rate (no torque holds it), or beyond ``r_max``.
    """
    if not (type(model) is YawModel and type(psi0) is float and type(psi3) is float
            and type(r0) is float and type(r3) is float
            and -HEADING_MAX <= psi0 <= HEADING_MAX and -HEADING_MAX <= psi3 <= HEADING_MAX
            and -RATE_MAX <= r0 <= RATE_MAX
            and model.terminal_rate_min < r3 < model.terminal_rate_max
            and (r_max is None or (type(r_max) is float and RATE_LIMIT_MIN <= r_max < math.inf
                                   and abs(r3) <= r_max))):
        # not the common all-float valid request: the full validation (and its errors)
        psi0, psi3, r0, r3, r_max = validate_request(model, psi0, psi3, r0, r3, r_max,
                                                     any_r0=True)
    dpsi = psi3 - psi0
    a, b = model.a, model.b
    r0_in = r0
    rec = None
    if r_max is not None and abs(r0) > r_max:
        # r0 beyond the rate limit: full torque against the rate until |r| = r_max, then the
        # usual plan from there (docs/structure.md, "Starting beyond the rate limit")
        r_in = math.copysign(r_max, r0)
        A, c, u_rec = (a, model.c_min, model.u_min) if r0 > 0.0 else (-a, model.c_max,
                                                                       model.u_max)
        t_rec, p_rec = _arcs.seg(r0, r_in, A, b, c)
        rec = (t_rec, r0, r_in, A, c, u_rec, p_rec)
        r0 = r_in
        dpsi -= p_rec
    # the switching curve: the heading G of the single arc r0 -> r3 (none when r0 == r3)
    op, om = model._order_max_first, model._order_min_first
    pre = None
    mirror = None
    if r_max is not None and r0 != r3:
        # a cruise first: with r0, r3 >= 0 (in the frame of the move) G is at most the heading
        # of the cruise threshold (the single arc is part of accelerate-to-r_max-and-brake),
        # so a move beyond the threshold needs no G; the check is _solve_plus's own
        o = op if r0 >= 0.0 and r3 >= 0.0 and dpsi >= 0.0 else (
            om if r0 <= 0.0 and r3 <= 0.0 and dpsi <= 0.0 else None)
        if o is not None:
            sg = o.sign
            R0, R3 = sg * r0, sg * r3
            if r_max < o.r_up and not limit_slack(a, b, o.cu, o.cd, R0, R3, r_max, sg * dpsi):
                t_acc, p_acc = _arcs.seg(R0, r_max, a, b, o.cu)
                t_b, p_b = _arcs.seg_dx(R3, r_max - R3, a, b, o.cd)
                pre = (t_acc, p_acc, t_b, p_b)
                if cruise_excess(sg * dpsi, p_acc, -p_b, 0.0) >= 0.0:
                    mirror = sg < 0.0
                pre_mirror = sg < 0.0
    if mirror is None:
        mirror = dpsi < (_arc(r0, r3, a, b, model.c_max if r3 >= r0 else model.c_min)[1]
                         if r0 != r3 else 0.0)
    if pre is not None and mirror != pre_mirror:
        pre = None
    o = om if mirror else op
    sg = o.sign
    pieces = _solve_plus(o, sg * r0, sg * r3, sg * dpsi, r_max, pre)
    t_neg, p_neg, sigma, rs, p_acc, t_cr, t_b, p_b, t_tail, p_tail = pieces
    # the phases in the original frame, one per constant torque, each duration computed
    # directly (the sum of its parts' durations, never a difference of absolute times)
    new = tuple.__new__
    # the kinds of the phases at a torque bound (docs/api.md)
    k_acc, k_brk = ("bang+", "bang-") if o.u_acc == model.u_max else ("bang-", "bang+")
    rs_o = sg * rs
    t = 0.0
    psi = psi0
    phases = []
    sw = []  # the switch times: the start of every phase but the first
    if rec is not None:
        t_rec, rb, re, _, _, u_rec, dp = rec
        k_rec = "bang+" if u_rec == model.u_max else "bang-"
        phases.append(new(Phase, (k_rec, 0.0, t_rec, u_rec, rb, re, psi0, psi0 + dp,
                                  "recover")))
        t = t_rec
        psi = psi0 + dp
    d = t_neg + sigma
    if d > 0.0:
        dp = sg * (p_neg + p_acc)
        if rec is not None and u_rec == o.u_acc:  # the recovery continues as this phase
            phases[0] = new(Phase, (k_rec, 0.0, t_rec + d, u_rec, r0_in, rs_o, psi0,
                                    psi + dp, "accelerate"))
        else:
            if phases:
                sw.append(t)
            phases.append(new(Phase, (k_acc, t, d, o.u_acc, r0, rs_o, psi,
                                      psi + dp, "accelerate")))
        t += d
        psi += dp
    if t_cr > 0.0:
        dp = rs_o * t_cr
        u = holding_torque(rs_o, a, b, model.alpha)
        if phases:
            sw.append(t)
        phases.append(new(Phase, ("hold", t, t_cr, u, rs_o, rs_o, psi, psi + dp, "cruise")))
        t += t_cr
        psi += dp
    d = t_b + t_tail
    if d > 0.0:
        dp = sg * (p_b + p_tail)
        if len(phases) == 1 and rec is not None and u_rec == o.u_brk and phases[0][8] \
                == "recover":  # the recovery continues as the single brake arc
            phases[0] = new(Phase, (k_rec, 0.0, t_rec + d, u_rec, r0_in, r3, psi0,
                                    psi + dp, "brake"))
        else:
            if phases:
                sw.append(t)
            phases.append(new(Phase, (k_brk, t, d, o.u_brk, rs_o, r3, psi, psi + dp,
                                      "brake")))
        t += d
    return Trajectory._make(model, psi0, psi3, r0_in, r3, r_max, t, tuple(sw), rs_o,
                            tuple(phases), (_trajectory_arcs, (model, o, sg * r0, pieces, rec,
                                                                psi0)))


def _trajectory_arcs(model: YawModel, o: TorqueOrder, r0: float, pieces: tuple,
                     rec: tuple | None, psi0: float) -> tuple:
    """The one-sign constant-torque arcs of a plan, for :meth:`Trajectory.at` (built on first
    use): ``(t0, r_b, psi_b, A, c, u, approached rate, holds its rate)`` each, in the original
    frame (``r0``: the start rate in the canonical frame of ``o``, after any recovery)."""
    a = o.a
    sg = o.sign
    t_neg, p_neg, sigma, rs, p_acc, t_cr, t_b, p_b, t_tail, p_tail = pieces
    out = []
    t, psi = 0.0, psi0
    if rec is not None:
        t_rec, rb, _, A, c, u, dp = rec
        out.append((0.0, rb, psi, A, c, u, math.inf, False))
        t, psi = t_rec, psi + dp
    if t_neg > 0.0:
        out.append((t, sg * r0, psi, -sg * a, sg * o.cu, o.u_acc, math.inf, False))
        t, psi = t + t_neg, psi + sg * p_neg
    if sigma > 0.0:
        rp = max(r0, 0.0)
        # (an arc that holds its rate, r0 at the terminal rate, is evaluated as a cruise)
        out.append((t, sg * rp, psi, sg * a, sg * o.cu, o.u_acc, sg * o.r_up, rp == rs))
        t, psi = t + sigma, psi + sg * p_acc
    if t_cr > 0.0:
        out.append((t, sg * rs, psi, sg * a, 0.0, holding_torque(sg * rs, a, o.b, model.alpha),
                    math.inf, True))
        t, psi = t + t_cr, psi + sg * rs * t_cr
    if t_b > 0.0:
        out.append((t, sg * rs, psi, sg * a, sg * o.cd, o.u_brk, math.inf, False))
        t, psi = t + t_b, psi + sg * p_b
    if t_tail > 0.0:
        out.append((t, 0.0, psi, -sg * a, sg * o.cd, o.u_brk, sg * o.r_down, False))
    return tuple(out)
