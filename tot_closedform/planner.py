"""The exact minimum-time heading planner: :func:`plan` (one manoeuvre) and :func:`plan_many`
(vectorised).

Structure (Pontryagin, ``docs/structure.md``): at most one torque switch. Let ``G`` be the
heading change of the single arc that takes ``r0`` to ``r3`` (``u_max`` if ``r3 > r0``, else
``u_min``): the switching curve through the target. If ``dpsi > G`` the optimum is ``u_max``
then ``u_min``; if ``dpsi < G`` it is the mirror image (``u_min`` then ``u_max``), solved in
the frame ``r -> -r``, ``u -> -u`` (:class:`~tot_closedform.model.TorqueOrder`); if equal,
the single arc. Without a rate limit there is no cruise; with ``|r| <= r_max`` binding,
bang - cruise at ``r_max`` (holding torque) - bang. A start beyond ``r_max`` first recovers
(full torque against the rate until ``|r| = r_max``).

The switch is found by Halley's iteration (Newton's where Halley's denominator fails, bisection
or bracket growth where a step leaves the bracket) on the duration ``sigma`` of the
positive-rate part of the first arc, not on the switch rate: for long moves the switch rate is
indistinguishable from the terminal rate in floating point, its duration is not
(``docs/planner.md``). The miss ``F(sigma)`` (heading reached minus target) has
``F' = r_s (1 - q_up(r_s)/q_down(r_s)) > 0``.

Every formula the scalar and the batch paths share has one home here (the constants, the
rate-limit slack test, the double integrator's switch rate, the blend weight of the initial
guess, the slopes of ``F``, the stopping rule) or in :mod:`tot_closedform._arcs` (the arc
integrals and their batch twin :mod:`tot_closedform._batch`); the tests hold the two paths
against each other formula by formula.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _arcs, _batch
from .dynamics import holding_torque
from .errors import (
    ConvergenceError,
    InvalidParameterError,
    OutOfRangeError,
    UnreachableStateError,
    check_finite,
)
from .model import TorqueOrder, YawModel
from .trajectory import Phase, Trajectory

__all__ = ["BatchPlan", "ConvergenceError", "HEADING_MAX", "RATE_MAX", "RATE_LIMIT_MIN",
           "plan", "plan_many", "shortest_turn", "validate_request"]

# ---------------------------------------------------------------------------- constants
_MAX_ITER = 100
_RTOL = 2e-16
"""Bisection stops once the bracket is this narrow relative to its upper end."""
_CHUNK = 1 << 16
_HALLEY_STOP = 1e-6
"""A Halley step below this fraction of ``sigma`` leaves an error ~ its cube: ~1e-18."""
_NEWTON_STOP = 1e-9
"""A Newton step below this fraction of ``sigma`` leaves an error ~ its square: ~1e-18.
(Newton's step replaces Halley's where Halley's denominator ``1 - f F''/(2 F'^2)`` is outside
``[0.5, 2]``.)"""
_PREDICTED = 1e-16
"""Accepted predicted relative error ``step (step/prev)^2 / sigma`` of the next iterate."""
_PREDICTED_STEP = 1e-3
"""... for a step below this fraction of ``sigma`` only (the prediction assumes the asymptotic
regime; a wild first step from a poor guess says nothing)."""
_BLEND_FROM = 0.25
_BLEND_X = 0.725
_BLEND_P = 2.53
"""The initial guess blends towards the long-move asymptote with the weight
``1 - exp(-(x/0.725)^2.53)`` of ``x`` = the double integrator's switch rate over the terminal
rate, for ``x > 0.25`` (fitted on the bundled vehicles, ``docs/planner.md``)."""
_SLACK = 1e-9
"""Relative margin of the rate-limit slack test."""
_RESOLUTION = 1e-9
"""Largest heading change (relative) that one ulp of the switch time may cause
(:func:`resolvable`); beyond it a plan would miss its target by more, so the planner raises."""
_TAYLOR_MAX = 1e-5
"""The converged step ``d`` is applied by Taylor expansion only where ``|d q'(r_s)|``, the step
in units of the arc's time constant, is below this (the remainder is then ~1e-20 relative)."""

HEADING_MAX = 1e50
"""Largest supported ``|psi0|``, ``|psi3|`` (rad), ``docs/planner.md`` "Supported ranges"."""
RATE_MAX = 1e50
"""Largest supported ``|r0|`` (rad/s)."""
RATE_LIMIT_MIN = 1e-50
"""Smallest supported rate limit ``r_max`` (rad/s)."""

_OUT_OF_RANGE = "the range the closed-form planner supports in double precision " \
                "(docs/planner.md)"


# ---------------------------------------------------------------------------- shared formulas
# Each works on python floats and on numpy arrays alike (scalar and batch paths).
def limit_slack(a, b, cu, cd, rp, r_end, r_max, need):
    """Whether the rate limit surely does not bind (``docs/planner.md``, "Cruise test").

    ``need`` (rad) is below a lower bound of the heading of accelerating from ``rp >= 0`` to
    ``r_max`` under ``cu`` and braking to ``r_end`` under ``cd`` (rad/s, rad/s^2). On positive
    rates ``q_up <= cu`` and ``|q_down| <= -cd - b r_max - a r_max^2``, so the double
    integrator's distances with those accelerations bound it from below (no arc needed). Never
    true for ``r_end < 0``."""
    q_brake = -cd - r_max * (b + a * r_max)
    bound = (r_max * r_max - rp * rp) / (2.0 * cu) + (r_max * r_max - r_end * r_end) / (
        2.0 * q_brake)
    return (r_end >= 0.0) & (need < bound * (1.0 - _SLACK))


def cruise_excess(target, p_acc, p_brake, p_tail):
    """Heading (rad) left for a cruise at the limit: ``target`` minus the headings of
    accelerating to ``r_max``, braking from it to ``r_end`` and the negative-rate tail; a
    cruise exists where it is ``>= 0`` and lasts ``excess / r_max``."""
    return target - p_acc - p_brake - p_tail


def di_switch_rate_sq(cu, cd, rp, r3, target):
    """The double integrator's switch (the initial guess's short-move end): from ``rp`` to
    ``r3`` (rad/s) over ``target`` (rad) with accelerations ``cu > 0 > cd`` (rad/s^2) (the
    planner passes the positive-rate part: ``r_end = max(r3, 0)`` and the target less the
    negative-rate tail's heading), the
    square of its switch rate ``r_s^2`` and ``r_s^2 - rp^2`` (rad^2/s^2), the latter without
    cancellation (the first arc then lasts ``(r_s^2 - rp^2)/((r_s + rp) cu)``)."""
    gap = cu * (r3 * r3 - rp * rp - 2.0 * cd * target) / (cu - cd)
    return gap + rp * rp, gap


def blend_weight(x, expm1=math.expm1):
    """Weight ``1 - exp(-(x/0.725)^2.53)`` of the long-move asymptote in the initial guess
    (``expm1``: ``math.expm1`` or ``numpy.expm1``)."""
    return -expm1(-((x / _BLEND_X) ** _BLEND_P))


def miss(arcs, a, b, cu, cd, req, rp, r_end, miss0, s):
    """The heading miss ``F(sigma)`` (rad) and its first two derivatives (rad/s, rad/s^2) at
    ``sigma = s`` (``docs/planner.md``, "The miss function").

    ``F = psi_up(rp -> r_s) + psi_down(r_s -> r_end) + miss0`` with ``r_s`` the rate after
    ``s`` s of the first arc (from ``rp >= 0`` under ``cu``, approaching ``req``), the brake
    under ``cd``, and ``miss0`` (rad) the fixed rest (the negative-rate tail minus the
    target); ``F' = r_s (1 - q_u/q_d) = r_s (cd - cu)/q_d``,
    ``F'' = q_u (F'/r_s) (1 - r_s q'(r_s)/q_d)``. ``arcs`` is
    :mod:`tot_closedform._arcs` (floats) or :mod:`tot_closedform._batch` (arrays). Returns
    ``f, df, d2f, r_s, psi_up, t_b, p_b, q_u, q_d, q'`` with ``t_b, p_b`` the brake's time and
    heading negated (the arc from ``r_end`` up to ``r_s``, based at ``r_end``) and
    ``q_u, q_d, q'`` at ``r_s`` (rad/s^2, 1/s)."""
    rs, ps = arcs.advance(rp, a, b, cu, s, req)
    t_b, p_b = arcs.seg_dx(r_end, rs - r_end, a, b, cd)
    q = rs * (b + a * rs)
    qu = cu + q
    qd = cd + q
    dq = 2.0 * a * rs + b
    one_m = (cd - cu) / qd  # 1 - q_u/q_d, without cancellation (q_d - q_u = cd - cu)
    return (ps - p_b + miss0, rs * one_m, qu * one_m * (1.0 - rs * dq / qd), rs, ps, t_b, p_b,
            qu, qd, dq)


def converged(step, small, prev, tol):
    """The stopping rule for a step of length ``step`` (s) between two iterates the smaller of
    which is ``small`` (s): the step is below ``tol`` (``_HALLEY_STOP`` or ``_NEWTON_STOP``)
    times ``small``, or it is clearly shorter than the previous step ``prev`` and below
    ``_PREDICTED_STEP`` times ``small``, with a predicted next error ``step (step/prev)^2``
    below ``_PREDICTED`` times ``small`` (``prev = inf``: no previous step). Relative to the
    smaller iterate: a step to near 0 is not "small"."""
    ok = step <= tol * small
    if ok is True or (isinstance(prev, float) and prev == math.inf):
        return ok  # (python floats: the usual exit; no previous step)
    return ok | (
        (step < 0.1 * prev) & (prev < math.inf) & (step <= _PREDICTED_STEP * small)
        & (step * (step / prev) ** 2 <= _PREDICTED * small))


def resolvable(df, s, heading_scale, spacing=math.ulp):
    """Whether double precision resolves the switch: one ulp of ``sigma = s`` (s) moves the
    heading by ``df ulp(s)`` (rad), which must stay below ``_RESOLUTION`` times the headings
    involved (``heading_scale``, rad). ``spacing``: ``math.ulp`` or ``numpy.spacing``."""
    return df * spacing(s) <= _RESOLUTION * heading_scale


def taylor_exit(d, rs, ps, t_b, p_b, a, qu, qd, dq):
    """The state one converged step ``d`` (s) further, by Taylor expansion (``docs/planner.md``,
    "The Taylor exit").

    From the switch rate ``rs`` (rad/s) and first-arc heading ``ps`` (rad) at ``sigma``, the
    brake's time ``t_b`` (s) and heading ``p_b`` (rad) from ``rs`` to its end, ``a`` (1/rad),
    and ``q_u, q_d, q'`` at ``rs`` (as :func:`miss` returns them), return the four at
    ``sigma + d``: ``r`` to third order in ``d`` (``r' = q_u``, ``r'' = q' q_u``,
    ``r''' = (2 a q_u + q'^2) q_u``), the heading to fourth, and the brake to third order in
    the rate change. Used for ``|d q'| <= 1e-5`` (the step a tiny fraction of the arc's time
    constant), where the remainder is below rounding."""
    r3d = qu * (2.0 * a * qu + dq * dq) * d * d / 6.0
    ps = ps + d * (rs + 0.5 * d * qu * (1.0 + d * dq / 3.0) + 0.25 * r3d * d)
    D = d * (qu * (1.0 + 0.5 * dq * d) + r3d)  # the change of rs
    iq = 1.0 / qd
    # the brake rs -> r_end at rs + D (Q = q_d(rs) < 0): dt/dr = -1/Q, d2t = Q'/Q^2,
    # d3t = 2a/Q^2 - 2 Q'^2/Q^3; dp/dr = r dt/dr
    t_b = t_b + D * iq * (-1.0 + D * iq * (0.5 * dq + D * (a / 3.0 - dq * dq * iq / 3.0)))
    p_b = p_b + D * iq * (-rs + D * (0.5 * (-1.0 + rs * dq * iq) + D * iq * (
        dq / 3.0 + rs * a / 3.0 - rs * dq * dq * iq / 3.0)))
    return rs + D, ps, t_b, p_b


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
        Start and target headings (rad), ``|psi| <= HEADING_MAX``.
    r0, r3 : float
        Start and target yaw rates (rad/s).
    r_max : float or None
        Yaw-rate limit (rad/s), ``>= RATE_LIMIT_MIN``; ``None`` or ``inf`` for none.
    any_r0 : bool, optional
        ``True`` (what :func:`plan` does): any start rate with ``|r0| <= RATE_MAX``, also at
        or beyond a terminal rate or beyond ``r_max`` (a measured state;
        ``docs/structure.md``). ``False`` (the default, what the numeric formulations
        support): ``r0`` obeys the same bounds as ``r3``.

    Raises
    ------
    InvalidParameterError
        ``model`` is not a :class:`YawModel`, a number is not a finite real number,
        ``r_max <= 0``.
    OutOfRangeError
        A heading, ``|r0|`` or ``r_max`` outside the supported range (``docs/planner.md``).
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
    for name, v in (("psi0", psi0), ("psi3", psi3)):
        if not abs(v) <= HEADING_MAX:
            raise OutOfRangeError(name, v, f"|{name}| <= {HEADING_MAX:g} rad", _OUT_OF_RANGE)
    if not abs(r0) <= RATE_MAX:
        raise OutOfRangeError("r0", r0, f"|r0| <= {RATE_MAX:g} rad/s", _OUT_OF_RANGE)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    if r_max is not None:
        if isinstance(r_max, bool | complex | str | bytes):
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s")
        try:
            rm = float(r_max)
        except (TypeError, ValueError):
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s") from None
        if not rm > 0.0:  # also NaN
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s")
        if rm < RATE_LIMIT_MIN:
            raise OutOfRangeError("r_max", rm, f">= {RATE_LIMIT_MIN:g} rad/s (or None)",
                                  _OUT_OF_RANGE)
        r_max = None if math.isinf(rm) else rm
    for name, r in ((("r3", r3),) if any_r0 else (("r0", r0), ("r3", r3))):
        if not lo < r < hi:
            raise UnreachableStateError(
                name, r, f"strictly between the terminal rates ({lo:.12g}, {hi:.12g}) rad/s",
                "no torque in [u_min, u_max] can reach or hold it" if name == "r3" else
                "the numeric formulations start inside the terminal rates; "
                "tot_closedform.plan() plans from any measured start rate")
        if r_max is not None and abs(r) > r_max:
            raise UnreachableStateError(
                name, r, f"within +-r_max = {r_max!r} rad/s",
                "" if name == "r3" else "the numeric formulations start within the rate "
                "limit; tot_closedform.plan() plans from any measured start rate")
    return psi0, psi3, r0, r3, r_max


# ---------------------------------------------------------------------------- scalar core
def _arc(rf: float, rt: float, a: float, b: float, c: float) -> tuple[float, float]:
    """Time (s) and heading change (rad) of one constant-torque arc from rate ``rf`` to ``rt``
    (rad/s), split at ``r = 0`` where it crosses zero (``A = a`` for ``r >= 0``, ``-a`` for
    ``r <= 0``); ``c = u/alpha`` (rad/s^2)."""
    if rf * rt < 0.0:
        t1, p1 = _arcs.seg(rf, 0.0, a if rf > 0 else -a, b, c)
        t2, p2 = _arcs.seg(0.0, rt, a if rt > 0 else -a, b, c)
        return t1 + t2, p1 + p2
    return _arcs.seg(rf, rt, a if (rf > 0 or rt > 0) else -a, b, c)


def _rest_offset(o: TorqueOrder) -> float:
    """The heading (rad) a long rest-to-rest move needs beyond ``r_up sigma``: the lag of the
    first arc from rest to ``r_up`` and the brake from ``r_up`` to rest (cached on ``o``)."""
    off = o.rest_offset
    if off is None:
        off = _arcs.lag(0.0, o.r_up, o.a, o.b, o.cu, o.r_up) + _arcs.seg(o.r_up, 0.0, o.a, o.b,
                                                                         o.cd)[1]
        o.rest_offset = off
    return off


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
                if step * abs(dq) <= _TAYLOR_MAX:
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
        else:
            done = False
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
        raise _unresolvable(df, s, math.ulp(s), r0, r3, target)
    if t_b is None:  # the brake rs -> r_end = seg(rs, r_end), negated
        t_b, p_b = _arcs.seg_dx(r_end, rs - r_end, a, b, cd)
        t_b, p_b = -t_b, -p_b
    return t_neg, p_neg, s, rs, ps, 0.0, t_b, p_b, t_tail, p_tail


def _unresolvable(df, s, ulp, r0, r3, target) -> OutOfRangeError:
    return OutOfRangeError(
        "manoeuvre", (r0, r3, target), "one whose switch time double precision resolves",
        f"one ulp of the switch time ({ulp:.3g} s of {s:.6g} s) moves the heading by "
        f"{df * ulp:.3g} rad, more than {_RESOLUTION:g} of the headings involved: rates or "
        "torques too far apart for double precision (docs/planner.md, 'Supported ranges'; "
        "rates and target in the frame of the first torque)")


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
        rs_di = math.sqrt(max(rs2, 0.0))
        s = gap / ((rs_di + rp) * cu) if rs_di > 0.0 else 0.0
        # how far the double integrator's switch goes towards the terminal rate: (rs - rp) /
        # (req - rp), rs - rp = s cu without cancellation; 0 for req = inf
        x = s * cu / (req - rp)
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
        return _rest_offset(o)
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
        ``"recover"`` phase, or the start of the first phase when that has the same torque)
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
    rs_o = sg * rs
    t = 0.0
    psi = psi0
    phases = []
    sw = []  # the switch times: the start of every phase but the first
    if rec is not None:
        t_rec, rb, re, _, _, u_rec, dp = rec
        phases.append(new(Phase, ("recover", 0.0, t_rec, u_rec, rb, re, psi0, psi0 + dp)))
        t = t_rec
        psi = psi0 + dp
    d = t_neg + sigma
    if d > 0.0:
        dp = sg * (p_neg + p_acc)
        if rec is not None and u_rec == o.u_acc:  # the recovery continues as this phase
            phases[0] = new(Phase, ("accelerate", 0.0, t_rec + d, u_rec, r0_in, rs_o, psi0,
                                    psi + dp))
        else:
            if phases:
                sw.append(t)
            phases.append(new(Phase, ("accelerate", t, d, o.u_acc, r0, rs_o, psi,
                                      psi + dp)))
        t += d
        psi += dp
    if t_cr > 0.0:
        dp = rs_o * t_cr
        u = holding_torque(rs_o, a, b, model.alpha)
        if phases:
            sw.append(t)
        phases.append(new(Phase, ("cruise", t, t_cr, u, rs_o, rs_o, psi, psi + dp)))
        t += t_cr
        psi += dp
    d = t_b + t_tail
    if d > 0.0:
        dp = sg * (p_b + p_tail)
        if len(phases) == 1 and rec is not None and u_rec == o.u_brk and phases[0][0] \
                == "recover":  # the recovery continues as the single brake arc
            phases[0] = new(Phase, ("brake", 0.0, t_rec + d, u_rec, r0_in, r3, psi0, psi + dp))
        else:
            if phases:
                sw.append(t)
            phases.append(new(Phase, ("brake", t, d, o.u_brk, rs_o, r3, psi, psi + dp)))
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
            except OverflowError:
                raise OutOfRangeError(name, v, "real numbers of magnitude below 1.8e308",
                                      _OUT_OF_RANGE) from None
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
        Initial and final rates (rad/s), broadcast against ``dpsi``; ``r0`` anywhere with
        ``|r0| <= RATE_MAX`` (as for :func:`plan`), ``r3`` strictly between the terminal rates
        and within ``r_max``.
    r_max : array_like or None, optional
        Rate limits (rad/s), ``>= RATE_LIMIT_MIN``; ``None`` (or ``inf`` entries) for none.

    Returns
    -------
    BatchPlan
        Durations, phase durations and switch rates equal to :func:`plan`'s to ~1e-13.

    Raises
    ------
    InvalidParameterError, OutOfRangeError, UnreachableStateError
        As :func:`plan` (``|dpsi| <= 2 HEADING_MAX``), naming the first offending element
        (``dpsi[3]``).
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
        out[:, c] = _plan_chunk(model, dpsi[c], r0[c], r3[c], rm[c], r_max is None)
    return BatchPlan(model, *(v.reshape(shape) for v in out))


def _plan_chunk(model, dpsi, r0, r3, rm, no_limit=False):
    """Rows: duration, recover, accelerate, cruise and brake durations, switch rate,
    recover, accelerate and brake torques (the fields of :class:`BatchPlan`)."""
    a, b = model.a, model.b
    c_hi, c_lo = model.c_max, model.c_min
    # a start beyond the rate limit: full torque against the rate back to it (as plan())
    rec = np.zeros(0, dtype=np.intp) if no_limit else np.nonzero(np.abs(r0) > rm)[0]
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
    for flip, o in ((False, model._order_max_first), (True, model._order_min_first)):
        k = np.nonzero(mirror == flip)[0]
        if k.size == 0:
            continue
        sg = o.sign
        res = _solve_plus_many(o, sg * r0[k], sg * r3[k], sg * dpsi[k], rm[k], dpsi[k])
        out[0, k] = res[0]
        out[2:5, k] = res[1:4]
        out[5, k] = sg * res[4]
    if rec.size:
        out[1, rec] = t_rec
        out[0, rec] += t_rec
    return out


def _initial_sigma_many(o, r0, r3, rp, target, s_lo, s_hi, r_end, p_tail):
    """Vectorised :func:`_initial_sigma` (the same start, element by element): arrays, ``rp``
    a scalar 0 when every start rate is non-positive."""
    a, b, cu, cd, req = o.a, o.b, o.cu, o.cd, o.r_up
    rest = (isinstance(rp, float) and not r_end.any() and not p_tail.any()
            and not r0.any() and not r3.any())  # every move rest to rest
    h = np.sqrt(2.0 * np.abs(target) / cu)
    if rest:
        r_end = 0.0
        tgp = target
    else:
        h += (np.abs(r0) + np.abs(r3)) / cu
        tgp = target - p_tail
    with np.errstate(divide="ignore", invalid="ignore"):
        rs2, gap = di_switch_rate_sq(cu, cd, rp, r_end, tgp)
        rs_di = np.sqrt(np.maximum(rs2, 0.0))
        s = gap / ((rs_di + rp) * cu)  # (NaN for rs_di = rp = 0: the fallback below)
        x = s * cu / (req - rp)
    above = None if isinstance(rp, float) else rp > req
    if above is not None and above.any():  # r0 beyond the terminal rate: the asymptote
        x[above] = 0.0
        k = np.nonzero((x > _BLEND_FROM) | above)[0]
    else:
        above = None
        k = np.nonzero(x > _BLEND_FROM)[0]
    if k.size:
        if rest:
            off = _rest_offset(o)
        else:
            rpk = _batch._sub(rp, k)
            off = (_batch.lag(rpk, req - rpk, a, b, cu, req)
                   + _batch.seg(np.full(k.size, req), _batch._sub(r_end, k), a, b, cd)[1])
        s_as = (tgp[k] - off) / req
        sk = s[k]
        sk += np.maximum(s_as - sk, 0.0) * blend_weight(x[k], np.expm1)
        s[k] = sk if above is None else np.where(above[k], s_as, sk)
    s = np.where(s > s_lo, s, s_lo + h)
    if np.isfinite(s_hi).any():
        s = np.where(np.isfinite(s_hi) & ~(s < s_hi), 0.5 * (s_lo + s_hi), s)
    return s, h


def _solve_plus_many(o, R0, R3, D, rm, dpsi_in):
    """Vectorised :func:`_solve_plus` in the canonical frame of the torque order ``o``.

    Returns the duration, the accelerate, cruise and brake durations (s) and the switch rate
    (rad/s, in the frame)."""
    a, b, cu, cd, req = o.a, o.b, o.cu, o.cd, o.r_up
    n = D.size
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
    limited = k.size > 0
    if limited:
        t_acc, p_acc = _batch.seg(rp[k], rm[k], a, b, cu)
        p_brk = _batch.seg(rm[k], r_end[k], a, b, cd)[1] + p_tail[k]  # (with the tail)
        excess = cruise_excess(target[k], p_acc, p_brk, 0.0)
        cruise = excess >= 0.0
        kc = k[cruise]
        sigma[kc] = t_acc[cruise]
        t_cr[kc] = excess[cruise] / rm[kc]
        rs[kc] = rm[kc]
        todo[kc] = False
        s_hi[k[~cruise]] = t_acc[~cruise]

    idx = np.nonzero(todo)[0]
    if idx.size:  # a single arc when the lower end of the bracket already reaches the target
        f_lo = (p_lo[idx] + _batch.seg(rs_lo[idx], r_end[idx], a, b, cd)[1] + p_tail[idx]
                - target[idx])
        done = f_lo >= 0.0
        if limited:  # (a rate limit that binds: the bracket's upper end is finite)
            done |= ~(s_hi[idx] > s_lo[idx])
        sigma[idx[done]] = s_lo[idx[done]]
        idx = idx[~done]
    if idx.size and rp.any():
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
        rei, pti = r_end[idx], p_tail[idx]
        # a start (end) rate 0 for all: a scalar, one q0 per arc in the batch kernels
        rpi = 0.0 if not rpi.any() else rpi
        s, h = _initial_sigma_many(o, R0i, R3i, rpi, tg, lo, hi, rei, pti)
        act = None  # None: every element of idx is still iterating (no gathers)
        prev = math.inf  # (a scalar on the first pass: no previous step)
        missi = pti - tg
        rei = 0.0 if isinstance(rei, float) or not rei.any() else rei
        for _ in range(_MAX_ITER):
            if act is None:
                sa, la, ha, hh, pa = s, lo, hi, h, prev
                f, df, d2f = miss(_batch, a, b, cu, cd, req, rpi, rei, missi, sa)[:3]
                dfl = df  # F' at each element's last iterate (the resolution check)
            else:
                sa, la, ha, hh, pa = s[act], lo[act], hi[act], h[act], prev[act]
                f, df, d2f = miss(_batch, a, b, cu, cd, req, _batch._sub(rpi, act),
                                  _batch._sub(rei, act), missi[act], sa)[:3]
                dfl[act] = df
            la = np.where(f < 0.0, sa, la)
            ha = np.where(f > 0.0, sa, ha)
            # Halley's step, Newton's where its denominator fails (as _solve_plus)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                nt = f / df
                den = 1.0 - 0.5 * nt * (d2f / df)
                halley = (df > 0.0) & (den >= 0.5) & (den <= 2.0)
                all_halley = bool(halley.all())
                if all_halley:
                    nt /= den
                    s_new = sa - nt
                else:
                    s_new = np.where(halley, sa - nt / den, np.where(df > 0.0, sa - nt, np.nan))
            open_ = ~np.isfinite(ha)
            step = np.abs(s_new - sa)
            # the stopping rule of _solve_plus
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                tiny = converged(step, np.minimum(sa, s_new), pa, _HALLEY_STOP if all_halley else
                                 np.where(halley, _HALLEY_STOP, _NEWTON_STOP))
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
                # a converged step that leaves the bracket by rounding ends at the bracket end
                s_new = np.where(f == 0.0, sa, np.where(tiny, np.clip(s_new, la, ha), s_new))
                conv = (f == 0.0) | (newton & tiny) | (
                    bad & ~open_ & ((ha - la) <= 4 * _RTOL * ha))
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
        ok = resolvable(dfl, s, np.abs(tg) + np.abs(p_neg[idx]) + np.abs(p_tail[idx]),
                        np.spacing)
        if not ok.all():
            j = int(np.argmin(ok))
            raise _unresolvable(float(dfl[j]), float(s[j]), float(np.spacing(s[j])),
                                float(R0[idx[j]]), float(R3[idx[j]]), float(tg[j]))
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
    """:func:`validate_request` (``any_r0``) over arrays, naming the first bad element."""
    for name, v, lim, unit in (("dpsi", dpsi, 2.0 * HEADING_MAX, "rad"),
                               ("r0", r0, RATE_MAX, "rad/s")):
        bad = ~(np.abs(v) <= lim)  # (also NaN and inf)
        if bad.any():
            i = int(np.argmax(bad))
            if not np.isfinite(v[i]):
                raise InvalidParameterError(f"{name}[{i}]", float(v[i]),
                                            "a finite real number")
            raise OutOfRangeError(f"{name}[{i}]", float(v[i]), f"|{name}| <= {lim:g} {unit}",
                                  _OUT_OF_RANGE)
    if not no_limit:
        bad = ~(rm >= RATE_LIMIT_MIN)  # (also NaN)
        if bad.any():
            i = int(np.argmax(bad))
            if not rm[i] > 0.0:
                raise InvalidParameterError(f"r_max[{i}]", float(rm[i]),
                                            "> 0 rad/s (inf for no limit)")
            raise OutOfRangeError(f"r_max[{i}]", float(rm[i]),
                                  f">= {RATE_LIMIT_MIN:g} rad/s (inf for no limit)",
                                  _OUT_OF_RANGE)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    bad = ~((lo < r3) & (r3 < hi))  # (also NaN; inf where the terminal rates are finite)
    if not math.isfinite(hi):
        bad |= ~np.isfinite(r3)
    if bad.any():
        i = int(np.argmax(bad))
        if not np.isfinite(r3[i]):
            raise InvalidParameterError(f"r3[{i}]", float(r3[i]), "a finite real number")
        raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                    f"strictly between the terminal rates ({lo:.12g}, "
                                    f"{hi:.12g}) rad/s")
    if not no_limit:
        bad = np.abs(r3) > rm
        if bad.any():
            i = int(np.argmax(bad))
            raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                        f"within +-r_max = {float(rm[i])!r} rad/s")
