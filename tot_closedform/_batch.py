"""Vectorised (numpy) twin of :mod:`tot_closedform.arcs`, and trajectory segment evaluation.

Same formulas as the scalar module (``docs/arcs.md``), written over arrays with masks; each
branch is evaluated only on the elements that take it. Units as in :mod:`arcs`: rates rad/s,
``A`` 1/rad, ``b`` 1/s, ``c`` rad/s^2, times s, headings rad. ``tests/test_closedform_formulas``
holds every function here against its scalar twin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arcs import SERIES_RHO, SERIES_TERMS, near_terminal


def log1p_ratio(w: np.ndarray) -> np.ndarray:
    """``log1p(w)/w``, 1 at ``w = 0``."""
    w = np.asarray(w, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.log1p(w) / w
    return np.where(w == 0.0, 1.0, out)


def _flat(v) -> np.ndarray | float:
    """A python float stays a scalar (cheap broadcasting); anything else becomes 1-D float."""
    if isinstance(v, float | int):
        return float(v)
    return np.ascontiguousarray(v, dtype=float).ravel()


def _sub(v, k):
    """``v[k]`` for arrays, ``v`` for scalars; ``k is None`` means all elements."""
    return v if k is None or isinstance(v, float) else v[k]


def _where_idx(mask: np.ndarray):
    """Indices of ``mask`` (``None`` when all are set, an empty array when none)."""
    if mask.all():
        return None
    return np.nonzero(mask)[0]


def _n(k, size: int) -> int:
    return size if k is None else k.size


def _put(out: np.ndarray, k, val) -> None:
    if k is None:
        out[...] = val
    else:
        out[k] = val


def seg(rb, re, A, b, c) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and heading change (rad) from ``rb`` to ``re`` (rad/s) on
    ``r' = A r^2 + b r + c``, elementwise (:func:`tot_closedform.arcs.seg`).

    ``rb`` and ``re`` broadcast to one shape; ``A``, ``b``, ``c`` are scalars or arrays of it."""
    rb, re = (np.asarray(v, dtype=float) for v in np.broadcast_arrays(rb, re))
    t, p = seg_dx(rb.ravel(), (re - rb).ravel(), _flat(A), _flat(b), _flat(c))
    return t.reshape(rb.shape), p.reshape(rb.shape)


def seg_dx(rb, x, A, b, c) -> tuple[np.ndarray, np.ndarray]:
    """:func:`seg` from ``rb`` to ``rb + x`` (1-D arrays) with the rate change ``x`` exact."""
    if np.ndim(rb) == 0:  # one start rate (an arc of a trajectory): stays a scalar
        rb = float(rb)
    re = rb + x
    swap = x * (2.0 * rb + x) < 0.0  # |re| < |rb|: base at the smaller |r| (as arcs.seg_dx)
    if not swap.any():  # one orientation for all (the usual case along one arc)
        base, dx, sgn = rb, x, 1.0
    elif swap.all():
        base, dx, sgn = re, -x, -1.0
    else:
        base, dx, sgn = np.where(swap, re, rb), np.where(swap, -x, x), np.where(swap, -1.0, 1.0)
    k = _where_idx(dx != 0.0)
    if k is None and isinstance(sgn, float):  # no zero-length arc: no copies
        tk, pk = _seg_core(base, dx, A, b, c)
        if sgn < 0.0:
            np.negative(tk, out=tk)
            np.negative(pk, out=pk)
        return tk, pk
    t = np.zeros_like(dx)
    p = np.zeros_like(dx)
    if _n(k, dx.size):
        tk, pk = _seg_core(_sub(base, k), _sub(dx, k), _sub(A, k), _sub(b, k), _sub(c, k))
        sk = sgn if isinstance(sgn, float) else sgn[k] if k is not None else sgn
        _put(t, k, sk * tk)
        _put(p, k, sk * pk)
    return t, p


def _seg_core(rb, x, A, b, c):
    q0 = c + rb * (b + A * rb)
    g = x / q0
    beta = (2.0 * A * rb + b) * g
    gam = A * x * g
    m = 0.5 * beta
    # the discriminant m^2 - gamma = g^2 mu^2 (mu^2 = b^2/4 - A c), without cancellation; its
    # sign is that of mu^2: one per arc when the coefficients are scalars
    mu2 = 0.25 * b * b - A * c
    n = x.size
    I = np.empty_like(x)
    J = np.empty_like(x)
    if isinstance(mu2, float):
        if mu2 >= 0.0 and isinstance(rb, float) and isinstance(A, float):
            # one arc from a fixed rate: l1 = m + copysign(|g| mu, m) = g (kb/2 +- mu)
            kb = 2.0 * A * rb + b
            sq = None
            l1 = (0.5 * kb + math.copysign(math.sqrt(mu2), kb)) * g
        else:
            sq = np.abs(g) * np.sqrt(abs(mu2))
        if mu2 >= 0.0:
            if sq is not None:
                l1 = m + np.copysign(sq, m)
            ser = np.abs(l1) < SERIES_RHO
            fn = _real_branch
        else:
            l1 = None
            ser = np.abs(gam) < SERIES_RHO * SERIES_RHO
            fn = _complex_branch
        k = _where_idx(~ser)
        if _n(k, n):
            with np.errstate(all="ignore"):
                Ik, Jk = fn(k, rb, x, A, b, g, beta, gam, m, sq, l1)
            _put(I, k, Ik)
            _put(J, k, Jk)
    else:
        e = g * g * mu2
        real = e >= 0.0
        sq = np.sqrt(np.abs(e))
        l1 = m + np.copysign(sq, m)
        rho = np.where(real, np.abs(l1), np.sqrt(np.abs(gam)))
        ser = rho < SERIES_RHO
        # the most common closed-form branch is evaluated on all elements (no gathers); the
        # others then overwrite their elements
        n_real = int(np.count_nonzero(real & ~ser))
        n_cplx = int(np.count_nonzero(~real & ~ser))
        branches = [(_real_branch, real & ~ser, n_real), (_complex_branch, ~real & ~ser, n_cplx)]
        branches.sort(key=lambda br: -br[2])
        with np.errstate(all="ignore"):
            for i, (fn, mask, count) in enumerate(branches):
                if count == 0:
                    continue
                k = None if i == 0 or count == n else np.nonzero(mask)[0]
                Ik, Jk = fn(k, rb, x, A, b, g, beta, gam, m, sq, l1)
                _put(I, k, Ik)
                _put(J, k, Jk)
    k = _where_idx(ser)
    if _n(k, n):
        bk, gk = _sub(beta, k), _sub(gam, k)
        h_prev = np.zeros_like(bk)
        h = np.ones_like(bk)
        Ik = np.zeros_like(bk)
        Jk = np.zeros_like(bk)
        sign = 1.0
        for j in range(SERIES_TERMS):
            Ik += (sign / (j + 1)) * h
            Jk += (sign / (j + 2)) * h
            h_prev, h = h, bk * h - gk * h_prev
            if j % 4 == 3 and float(np.max(np.abs(h) + np.abs(h_prev))) <= 1e-17 * 0.9:
                break  # the rest is below rounding for every element (I > 0.9)
            sign = -sign
        _put(I, k, Ik)
        _put(J, k, Jk)
    t = g * I
    J *= x
    J *= g
    if not (isinstance(rb, float) and rb == 0.0):
        J += rb * t
    return t, J


def _real_branch(k, rb, x, A, b, g, beta, gam, m, sq, l1):
    """I and J for real roots ``l1, l2`` (log forms), on the elements ``k``."""
    l1k = _sub(l1, k)
    l2 = _sub(gam, k) / l1k
    f1 = 1.0 + l1k
    f2 = 1.0 + l2
    small = np.minimum(f1, f2)
    if not bool((small < 0.5).any()):  # the usual case: no factor near 0
        L2 = np.log1p(l2)
        L2 /= l2
        if not (isinstance(A, float) and A != 0.0):  # else l2 = gamma/l1 != 0 here
            L2[l2 == 0.0] = 1.0
        w = np.abs(l2 - l1k)  # (l2 - l1 if f1 <= f2, else l1 - l2)
        w /= small
        Ik = log1p_ratio(w)
        Ik /= small
        L2 -= Ik
        L2 /= l1k
        return Ik, L2
    p1 = 1.0 + (_sub(A, k) * (2.0 * _sub(rb, k) + _sub(x, k)) + _sub(b, k)) * _sub(g, k)
    first = f1 <= f2
    # the factor nearer 0 (an arc ending near a terminal rate) comes from p(1) = f1 f2
    f1 = np.where(first & (f1 < 0.5), p1 / f2, f1)
    fix2 = ~first & (f2 < 0.5)
    f2 = np.where(fix2, p1 / f1, f2)
    lf2 = np.where(fix2, np.log(f2), np.log1p(l2))
    L2 = np.where(l2 == 0.0, 1.0, lf2 / l2)
    small = np.where(first, f1, f2)
    diff = np.where(first, l2 - l1k, l1k - l2)
    Ik = log1p_ratio(diff / small) / small
    return Ik, (L2 - Ik) / l1k


def _complex_branch(k, rb, x, A, b, g, beta, gam, m, sq, l1):
    """I and J for complex roots (atan forms, the paper's Appendix A.3.2 case)."""
    kk = _sub(sq, k)
    Ik = np.arctan2(kk, 1.0 + _sub(m, k)) / kk
    s1 = _sub(beta, k) + _sub(gam, k)  # = (A (2 rb + x) + b) g = p(1) - 1
    return Ik, (np.log1p(s1) - _sub(beta, k) * Ik) / (2.0 * _sub(gam, k))


def rate_after(rb, A, b, c, tau) -> np.ndarray:
    """Rate (rad/s) after ``tau`` s from ``rb`` on ``r' = A r^2 + b r + c`` (elementwise
    Riccati)."""
    return rb + rate_change(rb, A, b, c, tau)


def rate_change(rb, A, b, c, tau) -> np.ndarray:
    """``r(tau) - rb`` (rad/s) to full relative precision (elementwise; 1-D or scalars)."""
    q0 = c + rb * (b + A * rb)
    hq1 = A * rb + 0.5 * b
    mu2 = 0.25 * b * b - A * c
    if isinstance(mu2, float) and isinstance(tau, np.ndarray):  # one arc: T = tanh(mu tau)/mu
        if mu2 > 0.0:
            mu = mu2 ** 0.5
            T = np.tanh(mu * tau)
            T /= mu
            den = 1.0 - hq1 * T
        elif mu2 < 0.0:
            k = (-mu2) ** 0.5
            z = k * tau
            T = np.sin(z)
            T /= k
            den = np.cos(z)
            den -= hq1 * T
        else:
            T = tau
            den = 1.0 - hq1 * T
        with np.errstate(divide="ignore", invalid="ignore"):
            T = q0 * T
            T /= den
        return T
    z2 = mu2 * tau * tau
    z = np.sqrt(np.abs(z2))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        hyp = z2 >= 0.0
        if np.all(hyp):
            ratio = np.tanh(z) / z
            den_c = 1.0
        else:
            ratio = np.where(hyp, np.tanh(z), np.sin(z)) / z
            den_c = np.where(hyp, 1.0, np.cos(z))
        T = tau * np.where(z == 0.0, 1.0, ratio)
        x = q0 * T / (den_c - hq1 * T)
    return np.where(tau == 0.0, 0.0, x)


def lag(rb, x, A, b, c, r_eq) -> np.ndarray:
    """The lag ``int_rb^(rb+x) (r - r_eq)/q dr`` (rad), regular at the root ``r_eq``,
    elementwise (:func:`tot_closedform.arcs.lag`)."""
    q0 = c + rb * (b + A * rb)
    K = q0 / (rb - r_eq)
    return x / K * log1p_ratio(A * x / K)


def advance(rb, A, b, c, tau, r_eq) -> tuple[np.ndarray, np.ndarray]:
    """Rate and heading change after ``tau`` s from ``rb`` (``r_eq``: approached terminal rate,
    ``inf`` for none). ``tau`` is 1-D; the others are scalars or arrays like it."""
    tau = _flat(tau)
    rb, A, b, c, r_eq = (_flat(v) for v in (rb, A, b, c, r_eq))
    x = rate_change(rb, A, b, c, tau)
    r = rb + x
    if isinstance(r_eq, float) and abs(r_eq) == np.inf:  # approaches no terminal rate
        psi = seg_dx(rb, x, A, b, c)[1]
        return r, psi
    with np.errstate(invalid="ignore"):
        near = near_terminal(rb, r, r_eq)
    psi = np.empty_like(r)
    k = _where_idx(near)
    if _n(k, r.size):
        _put(psi, k, _sub(r_eq, k) * _sub(tau, k)
             + lag(_sub(rb, k), _sub(x, k), _sub(A, k), _sub(b, k), _sub(c, k), _sub(r_eq, k)))
    k = _where_idx(~near)
    if _n(k, r.size):
        _put(psi, k, seg_dx(_sub(rb, k), _sub(x, k), _sub(A, k), _sub(b, k), _sub(c, k))[1])
    return r, psi


@dataclass(frozen=True)
class Segments:
    """Piecewise description of a trajectory for vectorised evaluation.

    ``arcs``: one ``(t0, rb, psib, A, c, u, req, cruise)`` per constant-torque, one-sign arc
    (or cruise): start time (s), start rate (rad/s), start heading (rad), ``A = s a``,
    ``c = u/alpha``, torque (N m), approached terminal rate (``inf`` for none), cruise flag.
    ``t_end`` is the duration; ``initial``/``final`` the (psi, r, rdot, u) held outside."""

    arcs: tuple[tuple[float, float, float, float, float, float, float, bool], ...]
    b: float
    t_end: float
    initial: tuple[float, float, float, float]
    final: tuple[float, float, float, float]
    ends: tuple = ()
    """Optional ``(r, psi)`` at the end of each arc: an arc towards smaller ``|r|`` then takes
    its heading from its end (the base of its integrals, one per arc)."""

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        shape = t.shape
        tf = t.ravel()
        out = np.empty((4, tf.size))
        if tf.size > 1 and bool(np.all(tf[1:] >= tf[:-1])):
            # sorted times (the usual sampling grid): every arc is a contiguous slice
            edges = np.searchsorted(tf, [0.0, *(arc[0] for arc in self.arcs[1:]), self.t_end])
            out[:, : edges[0]] = np.array(self.initial)[:, None]
            out[:, edges[-1]:] = np.array(self.final)[:, None]
            for n, arc in enumerate(self.arcs):
                if edges[n + 1] > edges[n]:
                    self._arc(arc, tf, slice(edges[n], edges[n + 1]), out, n)
            return tuple(v.reshape(shape) for v in out)
        before = tf < 0.0
        after = tf >= self.t_end
        out[:, before] = np.array(self.initial)[:, None]
        out[:, after] = np.array(self.final)[:, None]
        if self.arcs:
            starts = np.array([arc[0] for arc in self.arcs])
            j = np.searchsorted(starts, tf, side="right") - 1
            j[before | after] = -1
            for n, arc in enumerate(self.arcs):
                k = np.nonzero(j == n)[0]
                if k.size:
                    self._arc(arc, tf, k, out, n)
        return tuple(v.reshape(shape) for v in out)

    def _arc(self, arc, tf: np.ndarray, k, out: np.ndarray, n: int = -1) -> None:
        """Fill ``out[:, k]`` with the states of one arc (number ``n``) at the times
        ``tf[k]``."""
        t0, rb, psib, A, c, u, req, cruise = arc
        from_end = None
        if not cruise and self.ends and abs(req) == np.inf:
            re, psie = self.ends[n]
            if abs(re) < abs(rb) and re * rb >= 0.0:
                from_end = re, psie
        ch = 1 << 15  # cache-sized chunks
        if isinstance(k, slice):
            parts = [slice(i, min(i + ch, k.stop)) for i in range(k.start, k.stop, ch)]
        else:
            parts = [k[i:i + ch] for i in range(0, k.size, ch)]
        for sl in parts:
            tau = tf[sl] - t0
            if cruise:
                out[0, sl] = psib + rb * tau
                out[1, sl] = rb
                out[2, sl] = 0.0
            elif from_end is not None:
                # an arc towards smaller |r|: psi = psi_end - (heading from r down to r_end),
                # based at r_end like seg(); r within the arc's range (rb + x rounded can pass
                # r_end by an ulp of rb, which would cross the kink at r = 0)
                re, psie = from_end
                r = rb + rate_change(rb, A, self.b, c, tau)
                np.clip(r, min(rb, re), max(rb, re), out=r)
                out[0, sl] = psie + seg_dx(re, r - re, A, self.b, c)[1]
                out[1, sl] = r
                out[2, sl] = c + r * (self.b + A * r)
            else:
                r, dpsi = advance(rb, A, self.b, c, tau, req)
                out[0, sl] = psib + dpsi
                out[1, sl] = r
                out[2, sl] = c + r * (self.b + A * r)
            out[3, sl] = u
