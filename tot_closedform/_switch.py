"""The formulas of the switch-time iteration that :func:`~tot_closedform.plan` and
:func:`~tot_closedform.plan_many` share (``docs/planner.md``).

Each function works on python floats and on numpy arrays alike, so the scalar path
(:mod:`tot_closedform._plan_scalar`) and the batch path (:mod:`tot_closedform._plan_batch`)
evaluate one formula, held against each other by ``tests/test_closedform_formulas.py``: the
constants of the iteration, the rate-limit slack test, the cruise excess, the double
integrator's switch rate and the blend weight of the initial guess, the miss function and its
slopes, the stopping rule, the resolution check and the Taylor exit.
"""

from __future__ import annotations

import math

from . import arcs as _arcs
from .errors import OutOfRangeError
from .model import TorqueOrder

# ---------------------------------------------------------------------------- constants
_MAX_ITER = 100
_RTOL = 2e-16
"""Bisection stops once the bracket is this narrow relative to its upper end."""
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
"""The converged step ``d`` is applied by Taylor expansion only where ``d (mu + |q'(r_s)|)``,
the step in units of the first arc's time scale, and ``|d q_u| sqrt(q'^2 + |a q_d|)/|q_d|``,
the rate change in units of the distance from ``r_s`` to the nearest root of the brake's
``q_d``, are below this (the remainder is then ~1e-20 relative; ``docs/planner.md``)."""
_TAYLOR_MAX_SQ = _TAYLOR_MAX * _TAYLOR_MAX


# Each works on python floats and on numpy arrays alike (scalar and batch paths).
def limit_slack(a, b, cu, cd, rp, r_end, r_max, need):
    """Whether the rate limit surely does not bind (``docs/planner.md``, "Cruise test").

    ``need`` (rad) is below a lower bound of the heading of accelerating from ``rp >= 0`` to
    ``r_max`` under ``cu`` and braking to ``r_end`` under ``cd`` (rad/s, rad/s^2). On the rates
    ``[0, r_max]`` the damping term ``d(r) = (b + a r) r`` gives ``q_up = cu + d <= cu + max d``
    and ``|q_down| = -cd - d <= -cd - min d``, so the double integrator's distances with those
    accelerations bound it from below (no arc needed). With ``b <= 0``, ``d`` falls from 0:
    ``max d = 0``, ``min d = d(r_max)``; with anti-damping ``b > 0`` it is concave with its
    peak ``b^2/(4|a|)`` at ``b/(2|a|)``: ``max d = d(min(r_max, b/(2|a|)))``,
    ``min d = min(0, d(r_max))``. Never true for ``r_end < 0``."""
    d = r_max * (b + a * r_max)  # the damping term at r_max (rad/s^2)
    if b > 0.0:  # anti-damping (python float b: the model's)
        rc = -0.5 * b / a  # the rate of the largest anti-damping
        rt = r_max - (r_max - rc) * (r_max > rc)  # min(r_max, rc), floats and arrays alike
        q_acc = cu + rt * (b + a * rt)
        q_brake = -cd - 0.5 * (d - abs(d))  # -cd - min(0, d)
    else:
        q_acc = cu
        q_brake = -cd - d
    bound = (r_max * r_max - rp * rp) / (2.0 * q_acc) + (r_max * r_max - r_end * r_end) / (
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


def unresolvable(df, s, ulp, r0, r3, target) -> OutOfRangeError:
    return OutOfRangeError(
        "manoeuvre", (r0, r3, target), "one whose switch time double precision resolves",
        f"one ulp of the switch time ({ulp:.3g} s of {s:.6g} s) moves the heading by "
        f"{df * ulp:.3g} rad, more than {_RESOLUTION:g} of the headings involved: rates or "
        "torques too far apart for double precision (docs/planner.md, 'Supported ranges'; "
        "rates and target in the frame of the first torque)")


def rest_offset(o: TorqueOrder) -> float:
    """The heading (rad) a long rest-to-rest move needs beyond ``r_up sigma``: the lag of the
    first arc from rest to ``r_up`` and the brake from ``r_up`` to rest (cached on ``o``)."""
    off = o.rest_offset
    if off is None:
        off = _arcs.lag(0.0, o.r_up, o.a, o.b, o.cu, o.r_up) + _arcs.seg(o.r_up, 0.0, o.a, o.b,
                                                                         o.cd)[1]
        o.rest_offset = off
    return off
