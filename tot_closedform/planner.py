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

import numpy as np

from . import _arcs, _batch
from .errors import InvalidParameterError, UnreachableStateError, check_finite
from .model import YawModel, terminal_rate
from .trajectory import Phase, Trajectory

__all__ = ["plan", "plan_many", "shortest_turn", "BatchPlan", "ConvergenceError"]


class ConvergenceError(RuntimeError):
    """The switch iteration failed to converge: a bug, never a silent wrong trajectory."""

_MAX_ITER = 100
_RTOL = 2e-16
_NEWTON_STOP = 1e-9  # relative Newton step after which the error is ~1e-18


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
def _check_request(model: YawModel, r0: float, r3: float, r_max: float | None):
    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a tot_closedform.YawModel")
    r0 = check_finite("r0", r0)
    r3 = check_finite("r3", r3)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    if r_max is not None:
        r_max = check_finite("r_max", r_max)
        if not r_max > 0.0:
            raise InvalidParameterError("r_max", r_max, "> 0 rad/s, or None for no limit")
    for name, r in (("r0", r0), ("r3", r3)):
        if not lo < r < hi:
            raise UnreachableStateError(
                name, r, f"strictly between the terminal rates ({lo:.12g}, {hi:.12g}) rad/s",
                "the rate cannot be reached or held with the torque bounds")
        if r_max is not None and abs(r) > r_max:
            raise UnreachableStateError(name, r, f"within +-r_max = {r_max!r} rad/s")
    return r0, r3, r_max


# ---------------------------------------------------------------------------- scalar core
def _arc(rf: float, rt: float, a: float, b: float, c: float) -> tuple[float, float]:
    """Time and heading change of one constant-torque arc from rate ``rf`` to ``rt``, split at
    ``r = 0`` where it crosses zero (``A = a`` for ``r >= 0``, ``-a`` for ``r <= 0``)."""
    if rf * rt < 0.0:
        t1, p1 = _arcs.seg(rf, 0.0, a if rf > 0 else -a, b, c)
        t2, p2 = _arcs.seg(0.0, rt, a if rt > 0 else -a, b, c)
        return t1 + t2, p1 + p2
    return _arcs.seg(rf, rt, a if (rf > 0 or rt > 0) else -a, b, c)


def _solve_plus(a, b, cu, cd, r0, r3, dpsi, r_max):
    """Canonical branch: torque ``cu > 0`` then ``cd < 0`` (per unit alpha), ``dpsi >= G``.

    Returns ``(t_neg, sigma, t_cruise, r_s)``: time of the negative-rate part of the first arc,
    duration of its positive part, cruise duration, switch (or cruise) rate."""
    req = terminal_rate(a, b, cu)
    if r0 < 0.0:
        t_neg, p_neg = _arcs.seg(r0, 0.0, -a, b, cu)
        rp = 0.0
    else:
        t_neg = p_neg = 0.0
        rp = r0
    target = dpsi - p_neg
    s_lo = _arcs.seg(rp, r3, a, b, cu)[0] if r3 > rp else 0.0
    s_hi = math.inf
    if r_max is not None and r_max < req:
        t_acc, p_acc = _arcs.seg(rp, r_max, a, b, cu)
        p_brk = _arc(r_max, r3, a, b, cd)[1]
        excess = target - p_acc - p_brk
        if excess >= 0.0:
            return t_neg, t_acc, excess / r_max, r_max
        s_hi = t_acc

    def F(s: float) -> tuple[float, float, float]:
        rs, ps = _arcs.advance(rp, a, b, cu, s, req)
        pb = _arc(rs, r3, a, b, cd)[1]
        qu = cu + rs * (b + a * rs)
        qd = cd + rs * (b + a * rs)
        return ps + pb - target, rs * (1.0 - qu / qd), rs

    f_lo, _, rs = F(s_lo)
    if f_lo >= 0.0:
        return t_neg, s_lo, 0.0, rs
    s, h = _initial_sigma(a, b, cu, cd, r0, r3, rp, req, target, s_lo, s_hi)
    lo, hi = s_lo, s_hi
    for _ in range(_MAX_ITER):
        f, df, rs = F(s)
        if f == 0.0:
            break
        if f < 0.0:
            lo = s
        else:
            hi = s
        s_new = s - f / df if df > 0.0 else math.nan
        if abs(s_new - s) <= _NEWTON_STOP * s:
            # a Newton step this small: quadratic convergence, its error is ~ its size squared
            s = s_new if lo <= s_new <= hi else s
            break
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
            break
    else:
        raise ConvergenceError(
            f"switch-time iteration did not converge in {_MAX_ITER} steps (bracket [{lo!r}, "
            f"{hi!r}] s); please report this manoeuvre: r0={r0!r}, r3={r3!r}, target={target!r}")
    rs = _arcs.rate_after(rp, a, b, cu, s)
    return t_neg, s, 0.0, rs


def _initial_sigma(a, b, cu, cd, r0, r3, rp, req, target, s_lo, s_hi):
    """Starting point of the Newton iteration and a time scale ``h`` (s) for bracket expansion.

    Short moves (the double integrator's switch rate below half the terminal rate): the double
    integrator's switch; longer ones: the long-move asymptote
    ``req sigma + lag(req) + brake(req) = target`` (exact up to ``exp(-2 mu sigma)``); kept
    strictly inside the bracket."""
    h = math.sqrt(2.0 * abs(target) / cu) + (abs(r0) + abs(r3)) / cu
    rs_di = math.sqrt(max((cu * r3 * r3 - cd * max(r0, 0.0) ** 2 - 2.0 * cu * cd * target)
                          / (cu - cd), 0.0))
    if math.isfinite(req):
        if rs_di < 0.5 * (rp + req):
            s = (rs_di - rp) / cu
        else:
            s = (target - _arcs.lag(rp, req - rp, a, b, cu, req) - _arc(req, r3, a, b, cd)[1]) / req
    else:
        s = (rs_di - rp) / cu
    if not s > s_lo:
        s = s_lo + h
    if s_hi < math.inf and not s < s_hi:
        s = 0.5 * (s_lo + s_hi)
    return s, h


def _single(model, r0, r3, dpsi, r_max):
    """Decide the branch and solve; returns canonical numbers and the mirror flag."""
    a, b = model.a, model.b
    c_hi, c_lo = model.c_max, model.c_min
    G = _arc(r0, r3, a, b, c_hi if r3 >= r0 else c_lo)[1]
    mirror = dpsi < G
    if mirror:
        sol = _solve_plus(a, b, -c_lo, -c_hi, -r0, -r3, -dpsi, r_max)
    else:
        sol = _solve_plus(a, b, c_hi, c_lo, r0, r3, dpsi, r_max)
    return mirror, sol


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
    r0, r3 : float
        Initial and final yaw rate (rad/s), strictly between the terminal rates and within
        ``r_max``.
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
        NaN or infinite input, ``r_max <= 0``, a model that is not a YawModel.
    UnreachableStateError
        ``r0`` or ``r3`` at or beyond a terminal rate, or beyond ``r_max``.
    """
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    r0, r3, r_max = _check_request(model, r0, r3, r_max)
    dpsi = psi3 - psi0
    mirror, (t_neg, sigma, t_cr, rs) = _single(model, r0, r3, dpsi, r_max)
    return _build(model, psi0, psi3, r0, r3, r_max, mirror, t_neg, sigma, t_cr, rs)


def _build(model, psi0, psi3, r0, r3, r_max, mirror, t_neg, sigma, t_cr, rs) -> Trajectory:
    a, b = model.a, model.b
    sg = -1.0 if mirror else 1.0
    u_first, u_second = (model.u_min, model.u_max) if mirror else (model.u_max, model.u_min)
    cf, cs = u_first / model.alpha, u_second / model.alpha
    # segments in the original frame: (duration, start rate, domain sign, c, u, kind, req)
    req_first = sg * terminal_rate(a, b, sg * cf)
    # (duration, start rate, end rate or None, domain sign, c, u, kind, approached rate)
    pieces: list[tuple] = []
    r_s = sg * rs
    if t_neg > 0.0:
        pieces.append((t_neg, r0, 0.0, -sg, cf, u_first, "accelerate", math.inf))
    if sigma > 0.0:
        pieces.append((sigma, r0 if t_neg == 0.0 else 0.0, None, sg, cf, u_first, "accelerate",
                       req_first))
    if t_cr > 0.0:
        pieces.append((t_cr, r_s, r_s, sg, 0.0, model.holding_torque(r_s), "cruise", math.inf))
    # brake: r_s down (canonical) to r3, split at 0
    req_second = -sg * terminal_rate(a, b, -sg * cs)
    if r3 * sg < 0.0:
        t1 = _arcs.seg(rs, 0.0, a, b, sg * cs)[0]
        t2 = _arcs.seg(0.0, sg * r3, -a, b, sg * cs)[0]
        if t1 > 0.0:
            pieces.append((t1, r_s, 0.0, sg, cs, u_second, "brake", math.inf))
        if t2 > 0.0:
            pieces.append((t2, 0.0, r3, -sg, cs, u_second, "brake", req_second))
    else:
        t1 = _arcs.seg(rs, sg * r3, a, b, sg * cs)[0]
        if t1 > 0.0:
            pieces.append((t1, r_s, r3, sg, cs, u_second, "brake", math.inf))
    t0s, rbs, psibs, As, cs_, us, reqs, cr = [], [], [], [], [], [], [], []
    t = 0.0
    psi = psi0
    phases: list[Phase] = []
    for dur, rb, r_end, s, c, u, kind, req in pieces:
        A = s * a
        t0s.append(t)
        rbs.append(rb)
        psibs.append(psi)
        As.append(A)
        cs_.append(c)
        us.append(u)
        reqs.append(req)
        cr.append(kind == "cruise")
        if kind == "cruise":
            re, dp = rb, rb * dur
        elif r_end is None:
            re, dp = _arcs.advance(rb, A, b, c, dur, req)
        else:
            re, dp = r_end, _arcs.seg(rb, r_end, A, b, c)[1]
        if phases and phases[-1].kind == kind:
            last = phases.pop()
            phases.append(Phase(kind, last.t_start, t + dur, u, last.r_start, re,
                                last.psi_start, psi + dp))
        else:
            phases.append(Phase(kind, t, t + dur, u, rb, re, psi, psi + dp))
        t += dur
        psi += dp
    duration = t
    switches = []
    for ph in phases[:-1]:
        switches.append(ph.t_end)
    segs = _batch.Segments(
        t0=np.array(t0s), rb=np.array(rbs), psib=np.array(psibs), A=np.array(As), b=b,
        c=np.array(cs_), u=np.array(us), req=np.array(reqs), cruise=np.array(cr, dtype=bool),
        t_end=duration,
        initial=(psi0, r0, 0.0, model.holding_torque(r0)),
        final=(psi3, r3, 0.0, model.holding_torque(r3)),
    )
    return Trajectory(model=model, psi0=psi0, psi3=psi3, r0=r0, r3=r3, r_max=r_max,
                      duration=duration, switch_times=tuple(switches), switch_rate=r_s,
                      phases=tuple(phases), _segments=segs)


# ---------------------------------------------------------------------------- batch
class BatchPlan:
    """Result of :func:`plan_many`: arrays shaped like the broadcast inputs.

    Attributes
    ----------
    duration : ndarray
        Minimum arrival times (s).
    t_switch : ndarray
        End of the first bang phase (s).
    t_brake : ndarray
        Start of the second bang phase (s); equals ``t_switch`` when there is no cruise.
    switch_rate : ndarray
        Signed rate at the switch or of the cruise (rad/s).
    first_torque : ndarray
        Torque of the first phase (N m): ``u_max`` or ``u_min``.
    """

    __slots__ = ("duration", "t_switch", "t_brake", "switch_rate", "first_torque")

    def __init__(self, duration, t_switch, t_brake, switch_rate, first_torque):
        self.duration = duration
        self.t_switch = t_switch
        self.t_brake = t_brake
        self.switch_rate = switch_rate
        self.first_torque = first_torque

    @property
    def switch_times(self) -> np.ndarray:
        """``(..., 2)`` array of ``(t_switch, t_brake)`` (s)."""
        return np.stack([self.t_switch, self.t_brake], axis=-1)

    def __len__(self) -> int:
        return int(self.duration.size)

    def __repr__(self) -> str:
        return f"BatchPlan(n={self.duration.size}, duration=[{self.duration.min():.6g}, " \
               f"{self.duration.max():.6g}] s)"


def _barc(rf, rt, a, b, c):
    """Vectorised :func:`_arc`."""
    cross = rf * rt < 0.0
    pos_f = rf > 0.0
    t1, p1 = _batch.seg(rf, np.where(cross, 0.0, rt), np.where(pos_f | (rt > 0.0) & ~cross,
                                                                 a, -a), b, c)
    t = t1
    p = p1
    k = np.nonzero(cross)[0]
    if k.size:
        t2, p2 = _batch.seg(0.0, rt[k], np.where(rt[k] > 0.0, a, -a), b, c[k])
        t = t1.copy()
        p = p1.copy()
        t[k] += t2
        p[k] += p2
    return t, p


def plan_many(model: YawModel, dpsi, r0=0.0, r3=0.0, r_max=None) -> BatchPlan:
    """Vectorised minimum-time plans of many manoeuvres of one vehicle.

    Parameters
    ----------
    model : YawModel
    dpsi : array_like
        Heading changes ``psi3 - psi0`` (rad).
    r0, r3 : array_like, optional
        Initial and final rates (rad/s), broadcast against ``dpsi``.
    r_max : array_like or None, optional
        Rate limits (rad/s); ``None`` (or ``inf`` entries) for none.

    Returns
    -------
    BatchPlan
        Durations, switch times and switch rates equal to :func:`plan`'s to ~1e-13.
    """
    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a tot_closedform.YawModel")
    rm_in = np.inf if r_max is None else r_max
    dpsi, r0, r3, rm = (np.array(v, dtype=float) for v in np.broadcast_arrays(dpsi, r0, r3,
                                                                              rm_in))
    shape = dpsi.shape
    dpsi, r0, r3, rm = (v.ravel() for v in (dpsi, r0, r3, rm))
    _check_many(model, dpsi, r0, r3, rm, r_max is None)
    a, b = model.a, model.b
    c_hi, c_lo = model.c_max, model.c_min
    n = dpsi.size
    G = _barc(r0, r3, a, b, np.where(r3 >= r0, c_hi, c_lo))[1]
    mirror = dpsi < G
    sg = np.where(mirror, -1.0, 1.0)
    cu = np.where(mirror, -c_lo, c_hi)
    cd = np.where(mirror, -c_hi, c_lo)
    R0, R3, D = sg * r0, sg * r3, sg * dpsi
    req = np.where(mirror, terminal_rate(a, b, -c_lo), terminal_rate(a, b, c_hi))
    neg = R0 < 0.0
    t_neg, p_neg = _batch.seg(np.where(neg, R0, 0.0), 0.0, -a, b, cu)
    rp = np.where(neg, 0.0, R0)
    target = D - p_neg
    up = R3 > rp
    s_lo = np.where(up, _batch.seg(rp, np.where(up, R3, rp), a, b, cu)[0], 0.0)
    s_hi = np.full(n, np.inf)
    t_cr = np.zeros(n)
    rs = np.zeros(n)
    sigma = np.zeros(n)
    todo = np.ones(n, dtype=bool)
    lim = rm < req
    k = np.nonzero(lim)[0]
    if k.size:
        t_acc, p_acc = _batch.seg(rp[k], rm[k], a, b, cu[k])
        p_brk = _barc(rm[k], R3[k], a, b, cd[k])[1]
        excess = target[k] - p_acc - p_brk
        cruise = excess >= 0.0
        kc = k[cruise]
        sigma[kc] = t_acc[cruise]
        t_cr[kc] = excess[cruise] / rm[kc]
        rs[kc] = rm[kc]
        todo[kc] = False
        s_hi[k[~cruise]] = t_acc[~cruise]

    def F(idx, s):
        r_s, ps = _batch.advance(rp[idx], a, b, cu[idx], s, req[idx])
        pb = _barc(r_s, R3[idx], a, b, cd[idx])[1]
        qu = cu[idx] + r_s * (b + a * r_s)
        qd = cd[idx] + r_s * (b + a * r_s)
        return ps + pb - target[idx], r_s * (1.0 - qu / qd), r_s

    idx = np.nonzero(todo)[0]
    if idx.size:
        f_lo, _, r_lo = F(idx, s_lo[idx])
        done = f_lo >= 0.0
        sigma[idx[done]] = s_lo[idx[done]]
        rs[idx[done]] = r_lo[done]
        idx = idx[~done]
    if idx.size:
        cui, cdi, tg = cu[idx], cd[idx], target[idx]
        rq, rpi, R0i, R3i = req[idx], rp[idx], R0[idx], R3[idx]
        lo = s_lo[idx].copy()
        hi = s_hi[idx].copy()
        h = np.sqrt(2.0 * np.abs(tg) / cui) + (np.abs(R0i) + np.abs(R3i)) / cui
        rs_di = np.sqrt(np.maximum((cui * R3i ** 2 - cdi * np.maximum(R0i, 0.0) ** 2
                                    - 2.0 * cui * cdi * tg) / (cui - cdi), 0.0))
        fin = np.isfinite(rq)
        s = (rs_di - rpi) / cui
        k = np.nonzero(fin & (rs_di >= 0.5 * (rpi + rq)))[0]
        if k.size:
            rk = rq[k]
            lag_k = _batch.lag(rpi[k], rk - rpi[k], a, b, cui[k], rk)
            s[k] = (tg[k] - lag_k - _barc(rk, R3i[k], a, b, cdi[k])[1]) / rk
        s = np.where(s > lo, s, lo + h)
        s = np.where(np.isfinite(hi) & ~(s < hi), 0.5 * (lo + hi), s)
        act = np.arange(idx.size)
        for _ in range(_MAX_ITER):
            sa, la, ha, hh = s[act], lo[act], hi[act], h[act]
            f, df, _r = F(idx[act], sa)
            la = np.where(f < 0.0, sa, la)
            ha = np.where(f > 0.0, sa, ha)
            lo[act], hi[act] = la, ha
            with np.errstate(divide="ignore", invalid="ignore"):
                s_new = np.where(df > 0.0, sa - f / df, np.nan)
            open_ = ~np.isfinite(ha)
            tiny = np.abs(s_new - sa) <= _NEWTON_STOP * sa
            bad = ~tiny & ~((la < s_new) & (s_new < ha))
            grow = open_ & ~bad & (s_new > 2.0 * sa + hh)
            newton = ~bad & ~grow
            s_new = np.where(bad, np.where(open_, 2.0 * sa + hh, 0.5 * (la + ha)),
                             np.where(grow, 2.0 * sa + hh, s_new))
            s_new = np.where((f == 0.0) | (tiny & ~((la <= s_new) & (s_new <= ha))), sa,
                             s_new)
            conv = (f == 0.0) | (newton & tiny) | (
                bad & ~open_ & ((ha - la) <= 4 * _RTOL * ha))
            s[act] = s_new
            act = act[~conv]
            if act.size == 0:
                break
        else:
            i = int(idx[act[0]])
            raise ConvergenceError(
                f"switch-time iteration did not converge in {_MAX_ITER} steps for manoeuvre "
                f"{i}: dpsi={float(dpsi[i])!r}, r0={float(r0[i])!r}, r3={float(r3[i])!r}")
        sigma[idx] = s
        rs[idx] = _batch.rate_after(rpi, a, b, cui, s)
    t_brk = _barc(rs, R3, a, b, cd)[0]
    t1 = t_neg + sigma
    t2 = t1 + t_cr
    out = [v.reshape(shape) for v in (t2 + t_brk, t1, t2, sg * rs,
                                      np.where(mirror, model.u_min, model.u_max))]
    return BatchPlan(*out)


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
    for name, v in (("r0", r0), ("r3", r3)):
        bad = ~((lo < v) & (v < hi))
        if bad.any():
            i = int(np.argmax(bad))
            raise UnreachableStateError(f"{name}[{i}]", float(v[i]),
                                        f"strictly between the terminal rates ({lo:.12g}, "
                                        f"{hi:.12g}) rad/s")
        bad = np.abs(v) > rm
        if bad.any():
            i = int(np.argmax(bad))
            raise UnreachableStateError(f"{name}[{i}]", float(v[i]),
                                        f"within +-r_max = {float(rm[i])!r} rad/s")
