"""Vectorised (numpy) twin of :mod:`tot_closedform._arcs`, and trajectory segment evaluation.

Same formulas as the scalar module (see its docstring), written over arrays with masks; each
branch is evaluated only on the elements that take it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._arcs import SERIES_RHO, SERIES_TERMS


def log1p_ratio(w: np.ndarray) -> np.ndarray:
    """``log1p(w)/w``, 1 at ``w = 0``."""
    w = np.asarray(w, dtype=float)
    out = np.ones_like(w)
    nz = w != 0.0
    out[nz] = np.log1p(w[nz]) / w[nz]
    return out


def _arrays(*xs: object) -> list[np.ndarray]:
    return [np.array(x, dtype=float) for x in np.broadcast_arrays(*xs)]


def seg(rb, re, A, b, c) -> tuple[np.ndarray, np.ndarray]:
    """Time and heading change from ``rb`` to ``re`` on ``r' = A r^2 + b r + c`` (elementwise)."""
    rb, re = _arrays(rb, re)
    return seg_dx(rb, re - rb, A, b, c)


def seg_dx(rb, x, A, b, c) -> tuple[np.ndarray, np.ndarray]:
    """:func:`seg` from ``rb`` to ``rb + x`` with the rate change ``x`` given exactly."""
    rb, x, A, b, c = _arrays(rb, x, A, b, c)
    shape = rb.shape
    rb, x, A, b, c = (v.ravel() for v in (rb, x, A, b, c))
    re = rb + x
    swap = np.abs(re) < np.abs(rb)  # base at the smaller |r|
    base = np.where(swap, re, rb)
    dx = np.where(swap, -x, x)
    t = np.zeros_like(base)
    p = np.zeros_like(base)
    k = np.nonzero(dx != 0.0)[0]
    if k.size:
        if k.size == dx.size:
            tk, pk = _seg_core(base, dx, A, b, c)
        else:
            tk, pk = _seg_core(base[k], dx[k], A[k], b[k], c[k])
        sgn = np.where(swap[k], -1.0, 1.0)
        t[k] = sgn * tk
        p[k] = sgn * pk
    return t.reshape(shape), p.reshape(shape)


def _seg_core(rb, x, A, b, c):
    q0 = c + rb * (b + A * rb)
    g = x / q0
    beta = (2.0 * A * rb + b) * g
    gam = A * x * g
    s1 = (A * (2.0 * rb + x) + b) * g
    m = 0.5 * beta
    e = m * m - gam
    real = e >= 0.0
    sq = np.sqrt(np.abs(e))
    l1 = m + np.copysign(sq, m)
    rho = np.where(real, np.abs(l1), np.sqrt(np.abs(gam)))
    ser = rho < SERIES_RHO
    I = np.empty_like(x)
    J = np.empty_like(x)

    k = np.nonzero(ser)[0]
    if k.size:
        bk, gk = beta[k], gam[k]
        h_prev = np.zeros_like(bk)
        h = np.ones_like(bk)
        Ik = np.zeros_like(bk)
        Jk = np.zeros_like(bk)
        sign = 1.0
        for n in range(SERIES_TERMS):
            Ik += (sign / (n + 1)) * h
            Jk += (sign / (n + 2)) * h
            h_prev, h = h, bk * h - gk * h_prev
            sign = -sign
        I[k] = Ik
        J[k] = Jk

    k = np.nonzero(real & ~ser)[0]
    if k.size:
        l1k = l1[k]
        gk = gam[k]
        l2 = gk / l1k
        p1 = 1.0 + s1[k]
        f1 = 1.0 + l1k
        f2 = 1.0 + l2
        lf2 = np.log1p(l2)
        first = f1 <= f2
        # the factor nearer 0 (an arc ending near a terminal rate) comes from p(1) = f1 f2
        f1 = np.where(first & (f1 < 0.5), p1 / f2, f1)
        fix2 = ~first & (f2 < 0.5)
        f2 = np.where(fix2, p1 / f1, f2)
        with np.errstate(divide="ignore", invalid="ignore"):
            lf2 = np.where(fix2, np.log(np.where(fix2, f2, 1.0)), lf2)
        small = np.where(first, f1, f2)
        diff = np.where(first, l2 - l1k, l1k - l2)
        Ik = log1p_ratio(diff / small) / small
        with np.errstate(divide="ignore", invalid="ignore"):
            L2 = np.where(l2 == 0.0, 1.0, lf2 / np.where(l2 == 0.0, 1.0, l2))
        I[k] = Ik
        J[k] = (L2 - Ik) / l1k

    k = np.nonzero(~real & ~ser)[0]
    if k.size:
        kk = sq[k]
        Ik = np.arctan2(kk, 1.0 + m[k]) / kk
        I[k] = Ik
        J[k] = (np.log1p(s1[k]) - beta[k] * Ik) / (2.0 * gam[k])
    t = g * I
    return t, rb * t + x * g * J


def rate_after(rb, A, b, c, tau) -> np.ndarray:
    """Rate after ``tau`` s from ``rb`` on ``r' = A r^2 + b r + c`` (elementwise Riccati)."""
    rb = np.asarray(rb, dtype=float)
    return rb + rate_change(rb, A, b, c, tau)


def rate_change(rb, A, b, c, tau) -> np.ndarray:
    """``r(tau) - rb`` (rad/s) to full relative precision (elementwise)."""
    rb, A, b, c, tau = _arrays(rb, A, b, c, tau)
    q0 = c + rb * (b + A * rb)
    hq1 = A * rb + 0.5 * b
    z2 = (0.25 * b * b - A * c) * tau * tau
    z = np.sqrt(np.abs(z2))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        zs = np.where(z == 0.0, 1.0, z)
        hyp = z2 >= 0.0
        ratio = np.where(hyp, np.tanh(zs), np.sin(zs)) / zs
        ratio = np.where(z == 0.0, 1.0, ratio)
        T = tau * ratio
        den = np.where(hyp, 1.0, np.cos(z)) - hq1 * T
        x = q0 * T / den
    return np.where(tau == 0.0, 0.0, x)


def lag(rb, x, A, b, c, r_eq) -> np.ndarray:
    """``int_rb^(rb+x) (r - r_eq)/q dr``, regular at the equilibrium ``r_eq`` (elementwise)."""
    q0 = c + rb * (b + A * rb)
    K = q0 / (rb - r_eq)
    return x / K * log1p_ratio(A * x / K)


def advance(rb, A, b, c, tau, r_eq) -> tuple[np.ndarray, np.ndarray]:
    """Rate and heading change after ``tau`` s from ``rb`` (``r_eq``: approached terminal rate,
    ``inf`` for none)."""
    rb, A, b, c, tau, r_eq = _arrays(rb, A, b, c, tau, r_eq)
    x = rate_change(rb, A, b, c, tau)
    r = rb + x
    with np.errstate(invalid="ignore"):
        near = np.abs(r_eq - r) < 0.5 * np.abs(r_eq - rb)  # False where r_eq = inf
    if near.all():
        return r, r_eq * tau + lag(rb, x, A, b, c, r_eq)
    if not near.any():
        return r, seg_dx(rb, x, A, b, c)[1]
    psi = np.empty_like(r)
    k = np.nonzero(near.ravel())[0]
    f = [v.ravel()[k] for v in (rb, x, A, b, c, r_eq, tau)]
    psi.ravel()[k] = f[5] * f[6] + lag(*f[:6])
    k = np.nonzero(~near.ravel())[0]
    f = [v.ravel()[k] for v in (rb, x, A, b, c)]
    psi.ravel()[k] = seg_dx(*f)[1]
    return r, psi


@dataclass(frozen=True)
class Segments:
    """Piecewise description of a trajectory for vectorised evaluation.

    One entry per constant-torque, one-sign arc (or cruise): start time ``t0`` (s), start rate
    ``rb`` (rad/s), start heading ``psib`` (rad), ``A = s a``, ``b``, ``c = u/alpha``, torque
    ``u`` (N m), approached terminal rate ``req`` (``inf`` for none), ``cruise`` flag. ``t_end``
    is the trajectory's duration; ``final`` the (psi, r, u) held after it and ``initial`` the
    (psi, r, u) before 0."""

    t0: np.ndarray
    rb: np.ndarray
    psib: np.ndarray
    A: np.ndarray
    b: float
    c: np.ndarray
    u: np.ndarray
    req: np.ndarray
    cruise: np.ndarray
    t_end: float
    initial: tuple[float, float, float, float]
    final: tuple[float, float, float, float]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        shape = t.shape
        tf = t.ravel()
        psi = np.empty_like(tf)
        r = np.empty_like(tf)
        rdot = np.empty_like(tf)
        u = np.empty_like(tf)
        before = tf < 0.0
        after = tf >= self.t_end
        for arr, k in ((psi, 0), (r, 1), (rdot, 2), (u, 3)):
            arr[before] = self.initial[k]
            arr[after] = self.final[k]
        inside = np.nonzero(~before & ~after)[0]
        if inside.size and self.t0.size:
            ti = tf[inside]
            j = np.clip(np.searchsorted(self.t0, ti, side="right") - 1, 0, self.t0.size - 1)
            tau = ti - self.t0[j]
            rr = np.empty_like(ti)
            pp = np.empty_like(ti)
            cr = self.cruise[j]
            rr[cr] = self.rb[j[cr]]
            pp[cr] = self.psib[j[cr]] + self.rb[j[cr]] * tau[cr]
            ar = ~cr
            if ar.any():
                jj = j[ar]
                ra, pa = advance(self.rb[jj], self.A[jj], self.b, self.c[jj], tau[ar],
                                 self.req[jj])
                rr[ar] = ra
                pp[ar] = self.psib[jj] + pa
            rd = np.where(cr, 0.0, self.c[j] + rr * (self.b + self.A[j] * rr))
            psi[inside] = pp
            r[inside] = rr
            rdot[inside] = rd
            u[inside] = self.u[j]
        return tuple(a.reshape(shape) for a in (psi, r, rdot, u))
