"""The batch planner :func:`plan_many` (numpy arrays; ``docs/planner.md``, "Batch").

The steps of :func:`~tot_closedform.plan` over arrays in cache-sized chunks: the branch choice
by the switching curve, the recovery, the cruise test, the single arcs, then one vectorised
Halley iteration on the formulas of :mod:`tot_closedform._switch`, in which only the
still-iterating elements are evaluated. The result is a :class:`BatchPlan`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _batch
from ._ranges import as_float_array, check_many
from ._switch import (
    _BLEND_FROM,
    _HALLEY_STOP,
    _MAX_ITER,
    _NEWTON_STOP,
    _RTOL,
    blend_weight,
    converged,
    cruise_excess,
    di_switch_rate_sq,
    miss,
    resolvable,
    rest_offset,
    unresolvable,
)
from .errors import ConvergenceError, InvalidParameterError
from .model import YawModel

_CHUNK = 1 << 16
"""Manoeuvres per chunk (cache-sized: ~2x faster than one array of 1e6)."""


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
    arrays = [as_float_array(n, v) for n, v in (("dpsi", dpsi), ("r0", r0), ("r3", r3),
                                                 ("r_max", rm_in))]
    dpsi, r0, r3, rm = (np.array(v, dtype=float) for v in np.broadcast_arrays(*arrays))
    shape = dpsi.shape
    dpsi, r0, r3, rm = (v.ravel() for v in (dpsi, r0, r3, rm))
    check_many(model, dpsi, r0, r3, rm, r_max is None)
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
        ce = cu
        if b > 0.0:  # again with the accelerations at the middle of each arc's rates
            rm = np.minimum(np.sqrt(np.maximum(rs2, 0.0)), req)  # (as _initial_sigma)
            r1 = 0.5 * (rp + rm)
            r2 = 0.5 * (r_end + rm)
            ce = cu + r1 * (b + a * r1)
            rs2, gap = di_switch_rate_sq(ce, cd + r2 * (b + a * r2), rp, r_end, tgp)
        rs_di = np.sqrt(np.maximum(rs2, 0.0))
        s = gap / ((rs_di + rp) * ce)  # (NaN for rs_di = rp = 0: the fallback below)
        x = s * ce / (req - rp)
    above = None if isinstance(rp, float) else rp > req
    if above is not None and above.any():  # r0 beyond the terminal rate: the asymptote
        x[above] = 0.0
        k = np.nonzero((x > _BLEND_FROM) | above)[0]
    else:
        above = None
        k = np.nonzero(x > _BLEND_FROM)[0]
    if k.size:
        if rest:
            off = rest_offset(o)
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
        # F at the previous iterate, for the elements still iterating: f_last[keep_last]
        # (gathered only where a Newton step needs it; None: no previous iterate)
        f_last = keep_last = None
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
                # Newton zig-zagging across an inflection of F: bisect (as _solve_plus)
                if f_last is not None and not all_halley:
                    zig = newton & ~tiny & ~halley
                    if bool(zig.any()):
                        fpa = f_last if keep_last is None else f_last[keep_last]
                        zig &= (f * fpa < 0.0) & (f * f > 0.25 * (fpa * fpa))
                        bad |= zig
                        s_new = np.where(zig, 0.5 * (la + ha), s_new)
                # a converged step that leaves the bracket by rounding ends at the bracket end
                s_new = np.where(f == 0.0, sa, np.where(tiny, np.clip(s_new, la, ha), s_new))
                conv = (f == 0.0) | (newton & tiny) | (
                    bad & ~open_ & ((ha - la) <= 4 * _RTOL * ha))
            f_last = f
            if act is None:
                lo, hi, prev, s = la, ha, step, s_new
                keep_last = None
                if bool(conv.any()):
                    keep_last = ~conv
                    act = np.nonzero(keep_last)[0]
            else:
                lo[act], hi[act], prev[act] = la, ha, step
                s[act] = s_new
                keep_last = ~conv
                act = act[keep_last]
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
            raise unresolvable(float(dfl[j]), float(s[j]), float(np.spacing(s[j])),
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
