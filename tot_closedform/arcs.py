"""Scalar closed-form arc integrals of ``r' = q(r) = A r^2 + b r + c`` (``docs/arcs.md``).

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
checked against each other and against numerical integration in the tests. It is public (other
packages call :func:`seg`); ``tot_closedform._arcs`` is a deprecated alias of it.
"""

from __future__ import annotations

import math
from math import atan2, copysign, cos, log, log1p, sin, sqrt, tanh

SERIES_RHO = 0.05
"""Root magnitude below which the power series is used (truncation < 1e-17)."""
SERIES_TERMS = 16


def seg(rb: float, re: float, A: float, b: float, c: float) -> tuple[float, float]:
    """Time and heading change of the arc from rate ``rb`` to ``re`` on ``r' = A r^2 + b r + c``.

    Parameters
    ----------
    rb, re : float
        Start and end rate (rad/s): one sign (zero allowed), no root of ``q`` between them.
    A : float
        ``s a`` for the arc's rate sign ``s`` (1/rad).
    b : float
        Linear damping coefficient (1/s).
    c : float
        Torque per unit inertia ``u/alpha`` (rad/s^2).

    Returns
    -------
    t : float
        Duration (s), negative when the rate would have to run backwards.
    psi : float
        Heading change (rad).
    """
    return seg_dx(rb, re - rb, A, b, c)


def seg_dx(rb: float, x: float, A: float, b: float, c: float) -> tuple[float, float]:
    """:func:`seg` from ``rb`` to ``rb + x`` (rad/s), with the rate change ``x`` given exactly
    (an arc ending within rounding of a terminal rate keeps its digits); ``docs/arcs.md``."""
    if x == 0.0:
        return 0.0, 0.0
    sgn = 1.0
    if x * (2.0 * rb + x) < 0.0:  # |rb + x| < |rb|: base at the smaller |r|, so that r_b t
        rb, x, sgn = rb + x, -x, -1.0  # and the J term add with one sign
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


def lag(rb: float, x: float, A: float, b: float, c: float, r_eq: float) -> float:
    """The lag ``int_rb^(rb+x) (r - r_eq)/q(r) dr`` (rad): the heading of the arc from ``rb``
    to ``rb + x`` (rad/s) less ``r_eq`` (rad/s) times its duration, regular at the root
    ``r_eq`` of ``q`` (``docs/arcs.md``, "Heading near a terminal rate"); ``A, b, c`` as
    :func:`seg`."""
    q0 = c + rb * (b + A * rb)
    K = q0 / (rb - r_eq)  # = A (rb - other root), finite as A -> 0
    w = A * x / K
    return x / K * (log1p(w) / w if w != 0.0 else 1.0)  # log1p_ratio(w), inlined


def advance(rb: float, A: float, b: float, c: float, tau: float, r_eq: float,
            rate_only: bool = False) -> tuple[float, float] | float:
    """Rate (rad/s) and heading change (rad) after ``tau`` s from ``rb`` (``docs/arcs.md``);
    ``r_eq`` is the terminal rate the arc approaches (``inf`` when it approaches none).

    The rate change is the Riccati solution ``x = q0 T/(1 - h T)``, ``T = tanh(mu tau)/mu``
    (``sin``/``cos`` for ``mu^2 < 0``); the heading is ``r_eq tau + lag`` where
    :func:`near_terminal` says so, else that of :func:`seg_dx`. ``rate_only``: return the
    rate change ``x`` alone (:func:`rate_change`)."""
    if tau == 0.0:
        x = 0.0
    else:
        q0 = c + rb * (b + A * rb)
        hq1 = A * rb + 0.5 * b
        z2 = (0.25 * b * b - A * c) * tau * tau
        if z2 > 0.0:
            z = sqrt(z2)
            T = tau * tanh(z) / z
            x = q0 * T / (1.0 - hq1 * T)
        elif z2 < 0.0:
            z = sqrt(-z2)
            T = tau * sin(z) / z
            x = q0 * T / (cos(z) - hq1 * T)
        else:
            x = q0 * tau / (1.0 - hq1 * tau)
    if rate_only:
        return x
    r = rb + x
    if near_terminal(rb, r, r_eq):
        return r, r_eq * tau + lag(rb, x, A, b, c, r_eq)
    return r, seg_dx(rb, x, A, b, c)[1]


def rate_change(rb: float, A: float, b: float, c: float, tau: float) -> float:
    """Change of rate ``r(tau) - rb`` (rad/s) after ``tau`` s from ``rb``, to full relative
    precision: :func:`advance`'s Riccati solution."""
    return advance(rb, A, b, c, tau, math.inf, True)


def near_terminal(rb, r, r_eq):
    """Whether the heading of an arc from ``rb`` to ``r`` (rad/s) that approaches the terminal
    rate ``r_eq`` (rad/s) is taken as ``r_eq tau + lag`` (:func:`advance`): from beyond
    ``r_eq`` always (both terms of one sign), from inside once ``r`` has covered half the gap
    (the lag then cancels ``r_eq tau`` by at most a factor 2). Never for ``r_eq = inf``.
    Floats or numpy arrays alike (the rule of both :mod:`_arcs` and :mod:`_batch`)."""
    d0 = r_eq - rb
    d = r_eq - r
    # |d| <= |d0|/2, or rb beyond r_eq (same sign); never for an infinite r_eq
    return ((d * d <= 0.25 * d0 * d0) | (d0 * r_eq < 0.0)) & (abs(r_eq) < math.inf)
