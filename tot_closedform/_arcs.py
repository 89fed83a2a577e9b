"""Scalar closed-form arc integrals of ``r' = q(r) = A r^2 + b r + c`` (DESIGN.md section 3).

On an arc of constant torque whose rate keeps one sign ``s`` (``A = s a``, ``c = u/alpha``) the
time and the heading change from ``r_b`` to ``r_b + x`` are ``int dr/q`` and ``int r dr/q``. With
``q(r_b + x xi) = q0 p(xi)``, ``p(xi) = 1 + beta xi + gamma xi^2 = (1 + l1 xi)(1 + l2 xi)``::

    t   = (x / q0) I,          I = int_0^1 d xi / p    (divided difference of log1p at l1, l2)
    psi = r_b t + (x^2/q0) J,  J = int_0^1 xi d xi / p = (L(l2) - I)/l1,  L(l) = log1p(l)/l

Small roots (``max |l| < 0.05``: short arcs, the limits ``a -> 0``, ``b -> 0``, ``a = b = 0``) use
the power series ``1/p = sum (-1)^n h_n xi^n`` with ``h_n = beta h_(n-1) - gamma h_(n-2)``,
which is real for real and complex roots alike. Everywhere else the closed forms above (real
roots: log; complex roots: atan, the paper's Appendix A.3.2 case) lose at most a factor 20 to
cancellation. The base point is always the endpoint of smaller ``|r|`` so that ``r_b t`` and
the ``J`` term add with one sign.

The rate after a time ``tau`` is the Riccati solution ``x = q0 T / (1 - q1 T / 2)`` with
``T = tanh(mu tau)/mu`` (``mu^2 = D/4 > 0``) or the sin/cos form (``D < 0``), exact and
overflow-free. For an arc that approaches its terminal rate ``r_e`` the heading is taken as
``r_e tau + int (r - r_e)/q dr``: the integrand has no singularity at ``r_e``, so huge moves
(the rate indistinguishable from ``r_e`` in floating point) stay exact.

This module is the scalar (pure ``math``) twin of :mod:`tot_closedform._batch`; the two are
checked against each other and against numerical integration in the tests.
"""

from __future__ import annotations

import math
from math import atan2, copysign, log, log1p, sqrt

SERIES_RHO = 0.05
"""Root magnitude below which the power series is used (truncation < 1e-17)."""
SERIES_TERMS = 16


def log1p_ratio(w: float) -> float:
    """``log1p(w)/w`` with its limit 1 at ``w = 0``."""
    return 1.0 if w == 0.0 else math.log1p(w) / w


def seg(rb: float, re: float, A: float, b: float, c: float) -> tuple[float, float]:
    """Time (s) and heading change (rad) from rate ``rb`` to ``re`` on ``r' = A r^2 + b r + c``.

    ``rb`` and ``re`` must have one sign (zero allowed) and ``q`` no root between them."""
    return seg_dx(rb, re - rb, A, b, c)


def seg_dx(rb: float, x: float, A: float, b: float, c: float) -> tuple[float, float]:
    """:func:`seg` from ``rb`` to ``rb + x``, with the rate change ``x`` given exactly."""
    if x == 0.0:
        return 0.0, 0.0
    sgn = 1.0
    if abs(rb + x) < abs(rb):  # base at the smaller |r|: r_b t and the J term add with one sign
        rb, x, sgn = rb + x, -x, -1.0
    q0 = c + rb * (b + A * rb)
    g = x / q0
    beta = (2.0 * A * rb + b) * g
    gam = A * x * g
    m = 0.5 * beta
    e = m * m - gam
    if e >= 0.0:
        l1 = m + copysign(sqrt(e), m)
        rho = abs(l1)
    else:
        rho = sqrt(gam)
    if rho < SERIES_RHO:
        # power series of 1/p: h_n = beta h_{n-1} - gamma h_{n-2}
        h_prev, h = 0.0, 1.0
        I = J = 0.0
        sign = 1.0
        for n in range(SERIES_TERMS):
            I += sign * h / (n + 1)
            J += sign * h / (n + 2)
            h_prev, h = h, beta * h - gam * h_prev
            if abs(h) + abs(h_prev) <= 1e-17 * I:  # the rest is below rounding (I > 0.9)
                break
            sign = -sign
    elif e >= 0.0:
        l2 = gam / l1
        f1 = 1.0 + l1
        f2 = 1.0 + l2
        # the factor nearer 0 (an arc ending near a terminal rate) comes from
        # p(1) = q(rb + x)/q0 = f1 f2, computed without cancellation of the q's
        lf2 = log1p(l2)
        if f1 <= f2:
            if f1 < 0.5:
                f1 = (1.0 + (A * (2.0 * rb + x) + b) * g) / f2
            w = (l2 - l1) / f1
            I = (log1p(w) / w if w != 0.0 else 1.0) / f1
        else:
            if f2 < 0.5:
                f2 = (1.0 + (A * (2.0 * rb + x) + b) * g) / f1
                lf2 = log(f2)
            w = (l1 - l2) / f2
            I = (log1p(w) / w if w != 0.0 else 1.0) / f2
        J = ((lf2 / l2 if l2 != 0.0 else 1.0) - I) / l1
    else:
        k = sqrt(-e)
        I = atan2(k, 1.0 + m) / k
        J = (log1p((A * (2.0 * rb + x) + b) * g) - beta * I) / (2.0 * gam)
    t = g * I
    return sgn * t, sgn * (rb * t + x * g * J)


def rate_change(rb: float, A: float, b: float, c: float, tau: float) -> float:
    """Change of rate ``r(tau) - rb`` (rad/s), to full relative precision."""
    if tau == 0.0:
        return 0.0
    q0 = c + rb * (b + A * rb)
    hq1 = A * rb + 0.5 * b
    mu2 = 0.25 * b * b - A * c
    z2 = mu2 * tau * tau
    if z2 > 0.0:
        z = math.sqrt(z2)
        T = tau * math.tanh(z) / z
        return q0 * T / (1.0 - hq1 * T)
    if z2 < 0.0:
        z = math.sqrt(-z2)
        S = tau * math.sin(z) / z
        return q0 * S / (math.cos(z) - hq1 * S)
    return q0 * tau / (1.0 - hq1 * tau)


def lag(rb: float, x: float, A: float, b: float, c: float, r_eq: float) -> float:
    """``int_rb^(rb+x) (r - r_eq)/q(r) dr`` (rad - rad/s * s), regular at the equilibrium
    ``r_eq``."""
    q0 = c + rb * (b + A * rb)
    K = q0 / (rb - r_eq)  # = A (rb - other root), finite as A -> 0
    return x / K * log1p_ratio(A * x / K)


def advance(rb: float, A: float, b: float, c: float, tau: float,
            r_eq: float) -> tuple[float, float]:
    """Rate and heading change after ``tau`` s from ``rb``; ``r_eq`` is the terminal rate the arc
    approaches (``inf`` when it approaches none)."""
    x = rate_change(rb, A, b, c, tau)
    r = rb + x
    if near_terminal(rb, r, r_eq):
        return r, r_eq * tau + lag(rb, x, A, b, c, r_eq)
    return r, seg_dx(rb, x, A, b, c)[1]


def near_terminal(rb, r, r_eq):
    """Whether the heading of an arc from ``rb`` to ``r`` that approaches the terminal rate
    ``r_eq`` is taken as ``r_eq tau + lag`` (:func:`advance`): from beyond ``r_eq`` always
    (both terms of one sign), from inside once ``r`` has covered half the gap (the lag then
    cancels ``r_eq tau`` by at most a factor 2). Never for ``r_eq = inf``. Floats or numpy
    arrays alike."""
    return ((abs(r_eq - r) <= 0.5 * abs(r_eq - rb)) | (abs(rb) > abs(r_eq))) & (
        abs(r_eq) < math.inf)
