"""The paper's own closed-form equations (eq. 10-33, Appendices A and B), errata corrected.

Every function is named after the paper's equation it evaluates and cites it. Where the paper
prints a wrong form, the function has a ``printed`` switch: ``printed=False`` (the default) is
the corrected form of ``shared/DESIGN.md`` section 4, ``printed=True`` evaluates the formula
*as the paper prints it* (with NaN or inf where the printed form is undefined), so that the
errata can be shown against an independent integration of the ODE (``tests/test_paper.py``,
``tot-bench errata``). :data:`ERRATA` lists every erratum with an evaluator for a figure.

Conventions
-----------
- The model is eq. 7: ``r' = a r|r| + b r + c``, ``c = u/alpha``, ``a, b <= 0`` (1/rad, 1/s);
  the paper's formulas need ``a != 0`` (they divide by ``a``).
- ``domain = +1`` is Appendix A (``r >= 0``: accelerate with ``c1 = u_max/alpha``, brake with
  ``c2 = u_min/alpha``, quadratic ``a r^2 + b r + c``); ``domain = -1`` is Appendix B
  (``r <= 0``: accelerate with ``c2``, brake with ``c1``, quadratic ``-a r^2 + b r + c``, eq. 8's
  minus sign, erratum B). Internally both use the signed quadratic coefficient ``A = domain*a``
  (DESIGN.md section 3): Appendix B's formulas are Appendix A's with ``a -> -a``. A
  negative-direction move is therefore built **by the paper's Appendix B (corrected)**, not by
  mirroring; the tests check that it equals the mirrored positive move.
- Root labels (erratum "root labels"): the paper claims ``x1 > 0 > x2``; with ``a < 0`` it is
  ``x1 < 0 < x2`` (``x2`` is the terminal rate), and for ``Delta2 >= 0`` both ``s1 <= s2 <= 0``.
  We keep the paper's definitions ``x1 = (-b + sqrt(D))/(2A)``, ``x2 = (-b - sqrt(D))/(2A)``;
  every formula is symmetric in the labels, so this changes no result.
- Times in s, headings in rad, rates in rad/s, accelerations in rad/s^2, torques in N m.
  Functions of ``t`` accept floats or numpy arrays. The closed forms are the paper's, not
  conditioned for ``a -> 0``; :func:`tot_closedform.plan` is (and agrees with
  :func:`paper_trajectory` to ~1e-14 on the paper vehicle).

The long move
-------------
:func:`paper_trajectory` builds Section 3.4's accelerate / cruise / brake profile with the cruise
at a given rate ``r1`` below the terminal rate and returns a :class:`PaperTrajectory` (switch
times ``t1, t2, t3`` of eq. 31-33, ``psi1*``, ``dpsi3*``, ``at(t)``); a short move raises
:class:`ShortMoveError`. It is the minimum-time solution of the rate-limited problem and equals
``plan(model, psi0, psi3, r0, r3, r_max=r1)``.

Errata API
----------
:data:`ERRATA` is a tuple of :class:`Erratum` ``(key, equation, printed, corrected,
evaluate)``; ``evaluate(model=None)`` (``None`` for notation-only errata) returns a tuple of
:class:`ErratumCase`: abscissa ``x`` (times, s), ``printed`` and ``corrected`` arrays of a
``quantity`` (``"psi"``, ``"r"``, ``"rdot"``, or scalar ``"duration"``/``"distance"``, or the
``"long_move"`` verdict), and a :class:`Reference` arc (initial state, constant torque, stop
rate) to integrate for the "integrated" curve (``reference_printed`` when the printed form
claims a different arc, e.g. the cruise torque 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .errors import InvalidParameterError, ShortMoveError, check_finite
from .model import YawModel

__all__ = [
    "ERRATA",
    "Erratum",
    "ErratumCase",
    "PaperState",
    "Reference",
    "PaperTrajectory",
    "ShortMoveError",
    "accel_roots",
    "c1_constant",
    "c2_constant",
    "c3_constant",
    "c3_constant_tan",
    "c4_constant",
    "c4_constant_tan",
    "c5_constant",
    "cruise_rate",
    "decel_roots",
    "decel_time",
    "delta1",
    "delta2",
    "delta3",
    "delta4",
    "dpsi3_star",
    "is_long_move",
    "paper_trajectory",
    "psi1_star",
    "psi_accel",
    "psi_cruise",
    "psi_decel",
    "psi_decel_tan",
    "r_accel",
    "r_cruise",
    "r_decel",
    "r_decel_tan",
    "rdot_accel",
    "rdot_cruise",
    "rdot_decel",
    "rdot_decel_tan",
    "t1_star",
    "t2_time",
    "t3_time",
    "u_cruise",
]

Array = Any  # float or numpy array


# ---------------------------------------------------------------------------------- helpers
def _arr(t: Array) -> tuple[np.ndarray, bool]:
    x = np.asarray(t, dtype=float)
    return x, x.ndim == 0


def _ret(x: np.ndarray, scalar: bool) -> Array:
    return float(x) if scalar else x


def _domain(domain: int) -> int:
    if domain not in (1, -1):
        raise InvalidParameterError("domain", domain, "+1 (Appendix A, r >= 0) or -1 "
                                    "(Appendix B, r <= 0)")
    return int(domain)


def _need_a(model: YawModel) -> None:
    if model.a == 0.0:
        raise InvalidParameterError("a", model.a, "< 0: the paper's closed forms divide by a "
                                    "(use tot_closedform.plan for a = 0)")


def _accel_c(model: YawModel, domain: int) -> float:
    """``c`` of the acceleration period: ``c1 = u_max/alpha`` (A.1), ``c2`` in B.1."""
    return model.c_max if domain == 1 else model.c_min


def _decel_c(model: YawModel, domain: int) -> float:
    """``c`` of the deceleration period: ``c2 = u_min/alpha`` (A.3), ``c1`` in B.3."""
    return model.c_min if domain == 1 else model.c_max


def _roots(A: float, b: float, D: float) -> tuple[float, float]:
    """``((-b + sqrt(D))/(2A), (-b - sqrt(D))/(2A))``, NaN if ``D < 0``.

    The second root is evaluated as ``(b^2 - D)/(2A (-b + sqrt(D)))`` (Vieta, no cancellation
    for ``b <= 0``); it is the same number."""
    if not D >= 0.0:
        return math.nan, math.nan
    sq = math.sqrt(D)
    p = -b + sq
    first = p / (2.0 * A)
    second = (b * b - D) / (2.0 * A * p) if p != 0.0 else (-b - sq) / (2.0 * A)
    return first, second


# ---------------------------------------------------------------------------- discriminants
def delta1(model: YawModel) -> float:
    """``Delta1 = b^2 - 4 a c1`` (eq. A1), ``c1 = u_max/alpha``; > 0 (1/s^2)."""
    return model.b ** 2 - 4.0 * model.a * model.c_max


def delta2(model: YawModel) -> float:
    """``Delta2 = b^2 - 4 a c2`` (eq. A14), ``c2 = u_min/alpha`` (1/s^2).

    ``Delta2 >= 0`` (Appendix A.3.1, the case Section 3.3 prints) iff
    ``|u_min| <= alpha b^2/(4|a|)``; the paper's own vehicle has ``Delta2 < 0`` (A.3.2,
    erratum "Section 3.3")."""
    return model.b ** 2 - 4.0 * model.a * model.c_min


def delta3(model: YawModel, printed: bool = False) -> float:
    """``Delta3`` of Appendix B.1 (eq. A27), the negative-domain acceleration (1/s^2).

    Erratum B/A27: printed ``b^2 + 4 a c1``; correct ``b^2 + 4 a c2`` (the discriminant of
    ``-a r^2 + b r + c2``)."""
    c = model.c_max if printed else model.c_min
    return model.b ** 2 + 4.0 * model.a * c


def delta4(model: YawModel) -> float:
    """``Delta4 = b^2 + 4 a c1`` (eq. A29), negative-domain braking (printed correctly)."""
    return model.b ** 2 + 4.0 * model.a * model.c_max


def accel_roots(model: YawModel, domain: int = 1, printed: bool = False) -> tuple[float, float]:
    """Roots ``x1, x2`` of the acceleration quadratic (eq. A2 / A28), rad/s.

    ``domain = +1``: ``a r^2 + b r + c1``, ``x1 = (-b + sqrt(Delta1))/(2a) < 0``,
    ``x2 = (-b - sqrt(Delta1))/(2a) = r_inf > 0`` (root-label erratum: the paper swaps the signs).
    ``domain = -1``: ``-a r^2 + b r + c2`` with ``Delta3 = b^2 + 4 a c2`` (corrected);
    ``printed=True`` takes A27-A28 as printed: ``Delta3 = b^2 + 4 a c1`` and the quadratic
    ``a (r - x1)(r - x2)`` (roots over ``2a``). Returns NaN where the discriminant is negative.
    """
    domain = _domain(domain)
    _need_a(model)
    if domain == 1:
        return _roots(model.a, model.b, delta1(model))
    A = model.a if printed else -model.a
    return _roots(A, model.b, delta3(model, printed=printed))


def decel_roots(model: YawModel, domain: int = 1) -> tuple[float, float]:
    """Roots ``s1, s2`` of the braking quadratic (eq. A15 / A30), rad/s; NaN if ``Delta < 0``.

    ``domain = +1``: ``a r^2 + b r + c2``; both roots are ``<= 0`` when ``Delta2 >= 0``
    (root-label erratum: the paper says ``s1 > 0``). ``domain = -1``: ``-a r^2 + b r + c1``
    (``Delta4``), both roots ``>= 0``."""
    domain = _domain(domain)
    _need_a(model)
    if domain == 1:
        return _roots(model.a, model.b, delta2(model))
    return _roots(-model.a, model.b, delta4(model))


# ------------------------------------------------------------ A.1 / B.1 acceleration period
def _accel_consts(model: YawModel, domain: int) -> tuple[float, float, float]:
    x1, x2 = accel_roots(model, domain)
    return domain * model.a, x1, x2


def c1_constant(model: YawModel, r0: float = 0.0, t0: float = 0.0, domain: int = 1) -> float:
    """``C1 = ln((x1 - x2)/(r0 - x2) - 1) / (a (x1 - x2)) - t0`` (eq. 24 / A5), s.

    From ``r(t0) = r0`` in eq. A3; ``r0`` must lie strictly between the roots."""
    A, x1, x2 = _accel_consts(model, _domain(domain))
    arg = (x1 - x2) / (r0 - x2) - 1.0 if r0 != x2 else -1.0
    if not arg > 0.0:
        raise InvalidParameterError("r0", r0, f"strictly between {min(x1, x2)!r} and "
                                    f"{max(x1, x2)!r} rad/s (the roots x1, x2 of eq. A2/A28)")
    return math.log(arg) / (A * (x1 - x2)) - t0


def r_accel(t: Array, model: YawModel, r0: float = 0.0, t0: float = 0.0, domain: int = 1,
            printed: bool = False) -> Array:
    """Yaw rate of the acceleration period (eq. 10 / A4), rad/s.

    Corrected: ``r = x2 + (x1 - x2)/(exp(a (x1 - x2)(t + C1)) + 1)``. Erratum eq. 10/A4: the
    paper prints the exponent ``a (x2 - x1)(t + C1)``, so that ``r(t0) != r0``.
    ``C1`` from eq. 24. Appendix B (``domain = -1``): the same with ``a -> -a``, ``c1 -> c2``."""
    domain = _domain(domain)
    A, x1, x2 = _accel_consts(model, domain)
    C1 = c1_constant(model, r0, t0, domain)
    tt, sc = _arr(t)
    k = A * (x2 - x1) if printed else A * (x1 - x2)
    with np.errstate(over="ignore"):
        E = np.exp(k * (tt + C1))
    return _ret((x1 - x2) / (E + 1.0) + x2, sc)


def c2_constant(model: YawModel, psi0: float = 0.0, r0: float = 0.0, t0: float = 0.0,
                domain: int = 1) -> float:
    """``C2 = psi0 + ln(exp(a (x2 - x1)(t0 + C1)) + 1)/a - x2 t0`` (eq. 26 / A7), rad."""
    A, x1, x2 = _accel_consts(model, _domain(domain))
    C1 = c1_constant(model, r0, t0, domain)
    return psi0 + math.log1p(math.exp(A * (x2 - x1) * (t0 + C1))) / A - x2 * t0


def psi_accel(t: Array, model: YawModel, psi0: float = 0.0, r0: float = 0.0, t0: float = 0.0,
              domain: int = 1) -> Array:
    """Heading of the acceleration period (eq. 11 / A6), rad.

    ``psi = -ln(exp(a (x2 - x1)(t + C1)) + 1)/a + x2 t + C2`` with ``C2`` of eq. 26; printed
    correctly (its derivative is the *corrected* eq. 10)."""
    domain = _domain(domain)
    A, x1, x2 = _accel_consts(model, domain)
    C1 = c1_constant(model, r0, t0, domain)
    C2 = c2_constant(model, psi0, r0, t0, domain)
    tt, sc = _arr(t)
    F = np.exp(A * (x2 - x1) * (tt + C1))
    return _ret(-np.log1p(F) / A + x2 * tt + C2, sc)


def rdot_accel(t: Array, model: YawModel, r0: float = 0.0, t0: float = 0.0,
               domain: int = 1) -> Array:
    """Yaw acceleration of the acceleration period (eq. 12 / A8), rad/s^2.

    ``r' = -a (x1 - x2)^2 F/(F + 1)^2``, ``F = exp(a (x2 - x1)(t + C1))``; printed correctly
    (it is the derivative of the corrected eq. 10)."""
    domain = _domain(domain)
    A, x1, x2 = _accel_consts(model, domain)
    C1 = c1_constant(model, r0, t0, domain)
    tt, sc = _arr(t)
    with np.errstate(over="ignore", invalid="ignore"):
        F = np.exp(A * (x2 - x1) * (tt + C1))
        out = -A * (x1 - x2) ** 2 * F / (F + 1.0) ** 2
    return _ret(out, sc)


def t1_star(model: YawModel, r1: float, r0: float = 0.0, t0: float = 0.0,
            domain: int = 1) -> float:
    """End of the acceleration, ``t1 = t1* = ln((x1 - x2)/(r1* - x2) - 1)/(a (x1 - x2)) - C1``
    (eq. 23 / A12 with eq. 24), s.

    Erratum A12: it prints ``u1, u2`` for ``x1, x2`` (labels only). Erratum eq. 13/A9: the
    paper's ``r1*`` is the terminal rate ``x2``, where the log is ``ln 0`` and ``t1*`` is
    infinite; this returns ``inf`` for ``r1 = x2`` (the printed construction), a finite time for
    ``|r1| < |x2|`` (the corrected one)."""
    domain = _domain(domain)
    A, x1, x2 = _accel_consts(model, domain)
    C1 = c1_constant(model, r0, t0, domain)
    if r1 == x2:
        return math.inf
    arg = (x1 - x2) / (r1 - x2) - 1.0
    if not arg > 0.0:
        raise InvalidParameterError("r1", r1, f"strictly between {min(x1, x2)!r} and "
                                    f"{max(x1, x2)!r} rad/s: beyond the terminal rate the "
                                    "acceleration never reaches it")
    return math.log(arg) / (A * (x1 - x2)) - C1


def psi1_star(model: YawModel, r1: float, psi0: float = 0.0, r0: float = 0.0, t0: float = 0.0,
              domain: int = 1) -> float:
    """``psi1* = psi_d1(t1*)`` (eq. 25 / A13 with eq. 26), rad (absolute, not ``psi1* - psi0``:
    see the long-move erratum). Infinite for the printed ``r1* = x2`` (erratum eq. 13/A9)."""
    t1 = t1_star(model, r1, r0, t0, domain)
    if not math.isfinite(t1):
        return math.copysign(math.inf, domain)
    return psi_accel(t1, model, psi0, r0, t0, domain)


# ---------------------------------------------------------------- A.2 / B.2 constant velocity
def cruise_rate(model: YawModel, r1: float | None = None, domain: int = 1,
                printed: bool = False) -> float:
    """Cruise rate ``r1*`` (eq. 13 / A9), rad/s, signed like the domain.

    ``printed=True``: as A9 prints it, the root of ``a r^2 + b r + c1 = 0`` (the terminal rate
    ``x2``), which the acceleration reaches only as ``t -> inf`` (erratum eq. 13-15/A9).
    ``printed=False``: the given rate limit ``r1`` (magnitude), which must satisfy
    ``0 < |r1| < |x2|``."""
    domain = _domain(domain)
    x2 = accel_roots(model, domain)[1]
    if printed:
        return x2
    if r1 is None:
        raise InvalidParameterError("r1", r1, f"a cruise rate in (0, {abs(x2)!r}) rad/s")
    r1 = abs(check_finite("r1", r1))
    if not 0.0 < r1 < abs(x2):
        raise InvalidParameterError(
            "r1", r1, f"in (0, {abs(x2)!r}) rad/s, strictly below the terminal rate",
            detail="cruising at the terminal rate itself, as eq. 13/A9 print, makes t1* "
                   "(eq. 23) and psi1* (eq. 25) infinite: the rate is reached only "
                   "asymptotically (DESIGN.md section 4)")
    return domain * r1


def r_cruise(t: Array, r1: float) -> Array:
    """``r_d2 = r1*`` (eq. 13 / A9), rad/s, with ``r1*`` the cruise rate (see
    :func:`cruise_rate`)."""
    tt, sc = _arr(t)
    return _ret(np.full_like(tt, r1), sc)


def c5_constant(psi1s: float, r1: float, t1s: float, t: Array | None = None,
                printed: bool = False) -> Array:
    """``C5`` of eq. 14 / A10-A11, rad.

    Corrected: ``C5 = psi1* - r1* t1*``. Erratum A11: printed ``C5 = psi1* - r1* t`` (with the
    running time ``t``, so that eq. 14 collapses to ``psi = psi1*``); ``printed=True`` needs
    ``t``."""
    if printed:
        tt, sc = _arr(t)
        return _ret(psi1s - r1 * tt, sc)
    return psi1s - r1 * t1s


def psi_cruise(t: Array, r1: float, psi1s: float, t1s: float, printed: bool = False) -> Array:
    """Heading of the cruise, ``psi_d2 = r1* t + C5`` (eq. 14 / A10, ``C5`` of A11), rad.

    ``printed=True`` uses the printed A11 (erratum: ``psi`` stays at ``psi1*``)."""
    tt, sc = _arr(t)
    C5 = c5_constant(psi1s, r1, t1s, tt, printed=printed)
    return _ret(r1 * tt + C5, sc)


def rdot_cruise(t: Array) -> Array:
    """``r'_d2 = 0`` (eq. 15), rad/s^2."""
    tt, sc = _arr(t)
    return _ret(np.zeros_like(tt), sc)


def u_cruise(model: YawModel, r1: float, printed: bool = False) -> float:
    """Torque of the cruise, N m.

    Erratum Section 3 (text before Figure 2): the paper gives the torques of the three periods
    as ``T_max, T_min, 0`` and the cruise torque as 0; the torque that holds ``r = r1*`` is the
    holding torque ``-alpha (a r1*|r1*| + b r1*)`` (``printed=True`` returns 0)."""
    return 0.0 if printed else float(model.holding_torque(float(r1)))


# ------------------------------------------------------- A.3.1 / B.3.1 deceleration, D >= 0
def _decel_consts(model: YawModel, domain: int) -> tuple[float, float, float, float]:
    s1, s2 = decel_roots(model, domain)
    D = delta2(model) if domain == 1 else delta4(model)
    return domain * model.a, s1, s2, D


def _log_case(D: float, what: str) -> None:
    if not D >= 0.0:
        raise InvalidParameterError("Delta2", D, ">= 0 for the log forms of " + what,
                                    detail="use the tan/atan forms of Appendix A.3.2 "
                                           "(r_decel_tan, psi_decel_tan, ...)")


def c3_constant(model: YawModel, r1: float, t2: float, domain: int = 1,
                printed: bool = False) -> float:
    """``C3`` of the braking with ``Delta >= 0`` (eq. A17, = eq. 29), s.

    Corrected: ``C3 = ln((r1* - s1)/(r1* - s2))/(a (s1 - s2)) - t2``. Erratum A17: printed
    ``ln((r1* - s1 - 1)/(r1* - s2))`` (NaN where that argument is negative)."""
    domain = _domain(domain)
    A, s1, s2, D = _decel_consts(model, domain)
    _log_case(D, "A16-A20")
    num = r1 - s1 - 1.0 if printed else r1 - s1
    arg = num / (r1 - s2)
    return (math.log(arg) if arg > 0 else math.nan) / (A * (s1 - s2)) - t2


def r_decel(t: Array, model: YawModel, r1: float, t2: float, domain: int = 1,
            printed: bool = False) -> Array:
    """Yaw rate of the braking, ``Delta >= 0`` (eq. 16 / A16), rad/s.

    Corrected (A16): ``r = (s2 - s1)/(exp(a (s1 - s2)(t + C3)) - 1) + s2``, ``C3`` of A17
    (corrected). Erratum eq. 16: the paper's main text prints ``(s1 - s2)`` for the first
    factor (and ``dpsi_d2/dt`` for ``dpsi_d3/dt``)."""
    domain = _domain(domain)
    A, s1, s2, _ = _decel_consts(model, domain)
    C3 = c3_constant(model, r1, t2, domain)
    tt, sc = _arr(t)
    G = np.exp(A * (s1 - s2) * (tt + C3))
    num = (s1 - s2) if printed else (s2 - s1)
    return _ret(num / (G - 1.0) + s2, sc)


def c4_constant(model: YawModel, psi2: float, r1: float, t2: float, domain: int = 1) -> float:
    """``C4 = psi2 + ln|1 - exp(a (s2 - s1)(t2 + C3))|/a - s2 t2`` (eq. A19), rad."""
    domain = _domain(domain)
    A, s1, s2, _ = _decel_consts(model, domain)
    C3 = c3_constant(model, r1, t2, domain)
    return psi2 + math.log(abs(1.0 - math.exp(A * (s2 - s1) * (t2 + C3)))) / A - s2 * t2


def psi_decel(t: Array, model: YawModel, psi2: float, r1: float, t2: float,
              domain: int = 1) -> Array:
    """Heading of the braking, ``Delta >= 0`` (eq. 17 / A18 with A19), rad.

    ``psi = -ln|1 - exp(a (s2 - s1)(t + C3))|/a + s2 t + C4``; printed correctly (its
    derivative is A16)."""
    domain = _domain(domain)
    A, s1, s2, _ = _decel_consts(model, domain)
    C3 = c3_constant(model, r1, t2, domain)
    C4 = c4_constant(model, psi2, r1, t2, domain)
    tt, sc = _arr(t)
    H = np.exp(A * (s2 - s1) * (tt + C3))
    return _ret(-np.log(np.abs(1.0 - H)) / A + s2 * tt + C4, sc)


def rdot_decel(t: Array, model: YawModel, r1: float, t2: float, domain: int = 1,
               printed: bool = False) -> Array:
    """Yaw acceleration of the braking, ``Delta >= 0`` (eq. 18 / A20), rad/s^2.

    Corrected: ``r' = a (s2 - s1)^2 G/(G - 1)^2``, ``G = exp(a (s1 - s2)(t + C3))`` (negative
    while braking). Erratum eq. 18/A20: printed with a leading minus sign (positive)."""
    domain = _domain(domain)
    A, s1, s2, _ = _decel_consts(model, domain)
    C3 = c3_constant(model, r1, t2, domain)
    tt, sc = _arr(t)
    G = np.exp(A * (s1 - s2) * (tt + C3))
    out = A * (s2 - s1) ** 2 * G / (G - 1.0) ** 2
    return _ret(-out if printed else out, sc)


# -------------------------------------------------------- A.3.2 / B.3.2 deceleration, D < 0
def _tan_consts(model: YawModel, domain: int) -> tuple[float, float, float]:
    """``A = domain*a``, ``D < 0``, ``w = sqrt(-D)/2``."""
    domain = _domain(domain)
    _need_a(model)
    D = delta2(model) if domain == 1 else delta4(model)
    if not D < 0.0:
        raise InvalidParameterError("Delta2" if domain == 1 else "Delta4", D,
                                    "< 0 for the tan forms of Appendix A.3.2",
                                    detail="use r_decel, psi_decel, ... (A16-A20)")
    return domain * model.a, D, 0.5 * math.sqrt(-D)


def c3_constant_tan(model: YawModel, r1: float, t2: float, domain: int = 1,
                    printed: bool = False) -> float:
    """``C3`` of the braking with ``Delta < 0`` (eq. A23), s.

    Corrected: ``C3 = -(2/sqrt(-D)) atan(y1) - t2``, ``y1 = -2a (r1* + b/(2a))/sqrt(-D)``
    (DESIGN.md). Erratum A22-A23: the printed argument ``-sqrt(-D)(r1* + b/(2a))/(2a)`` has
    the coefficient inverted. Appendix B (``A = -a > 0``): the sign in front flips,
    ``C3 = +(2/sqrt(-D)) atan(y1) - t2`` with ``y = 2|A| (r + b/(2A))/sqrt(-D)``."""
    A, D, w = _tan_consts(model, domain)
    sq = 2.0 * w
    h = r1 + model.b / (2.0 * A)
    if printed:
        return (-2.0 / sq) * math.atan(-sq * h / (2.0 * A)) - t2
    y1 = 2.0 * abs(A) * h / sq
    return math.copysign(1.0, A) * (2.0 / sq) * math.atan(y1) - t2


def r_decel_tan(t: Array, model: YawModel, r1: float, t2: float, domain: int = 1,
                printed: bool = False) -> Array:
    """Yaw rate of the braking, ``Delta < 0`` (eq. A22), rad/s.

    Corrected: ``r = sqrt(-D/(4a^2)) tan(-(sqrt(-D)/2)(t + C3)) - b/(2a)``, ``C3`` from
    ``r(t2) = r1*`` (A23 corrected). Erratum A22-A23: printed coefficient ``-2a/sqrt(-D)``
    (inverted) and the inverted A23; ``printed=True`` evaluates both as printed.
    Appendix B: ``a -> -a`` and the argument's sign flips (``tan(+(sqrt(-D)/2)(t + C3))``)."""
    A, D, w = _tan_consts(model, domain)
    tt, sc = _arr(t)
    C3 = c3_constant_tan(model, r1, t2, domain, printed=printed)
    if printed:
        out = (-2.0 * A / (2.0 * w)) * np.tan(-w * (tt + C3)) - model.b / (2.0 * A)
    else:
        sgn = math.copysign(1.0, A)
        out = math.sqrt(-D / (4.0 * A * A)) * np.tan(sgn * w * (tt + C3)) - model.b / (2.0 * A)
    return _ret(out, sc)


def c4_constant_tan(model: YawModel, psi2: float, r1: float, t2: float, domain: int = 1,
                    printed: bool = False) -> float:
    """``C4 = psi2 + ln|cos((sqrt(-D)/2)(t2 + C3))|/a + (b/(2a)) t2`` (eq. A25), rad.

    Erratum A24-A25: printed coefficient ``4a/D`` for ``1/a``."""
    A, D, w = _tan_consts(model, domain)
    C3 = c3_constant_tan(model, r1, t2, domain)
    k = 4.0 * A / D if printed else 1.0 / A
    return psi2 + k * math.log(abs(math.cos(w * (t2 + C3)))) + model.b / (2.0 * A) * t2


def psi_decel_tan(t: Array, model: YawModel, psi2: float, r1: float, t2: float,
                  domain: int = 1, printed: bool = False) -> Array:
    """Heading of the braking, ``Delta < 0`` (eq. A24 with A25), rad.

    Corrected: ``psi = -ln|cos((sqrt(-D)/2)(t + C3))|/a - (b/(2a)) t + C4``. Erratum A24-A25:
    printed coefficient ``-4a/D`` for ``-1/a`` (``printed=True``: both A24 and A25 as printed,
    ``C3`` corrected)."""
    A, D, w = _tan_consts(model, domain)
    tt, sc = _arr(t)
    C3 = c3_constant_tan(model, r1, t2, domain)
    C4 = c4_constant_tan(model, psi2, r1, t2, domain, printed=printed)
    k = -4.0 * A / D if printed else -1.0 / A
    out = k * np.log(np.abs(np.cos(w * (tt + C3)))) - model.b / (2.0 * A) * tt + C4
    return _ret(out, sc)


def rdot_decel_tan(t: Array, model: YawModel, r1: float, t2: float, domain: int = 1,
                   printed: bool = False) -> Array:
    """Yaw acceleration of the braking, ``Delta < 0`` (eq. A26), rad/s^2.

    Corrected: ``r' = (-D/(4a)) (1 + tan^2(-(sqrt(-D)/2)(t + C3)))``. Erratum A26: printed
    ``a (1 + tan^2(...))^2`` (``C3`` corrected in both)."""
    A, D, w = _tan_consts(model, domain)
    tt, sc = _arr(t)
    C3 = c3_constant_tan(model, r1, t2, domain)
    sgn = math.copysign(1.0, A)
    tn = np.tan(sgn * w * (tt + C3))
    out = A * (1.0 + tn ** 2) ** 2 if printed else (-D / (4.0 * A)) * (1.0 + tn ** 2)
    return _ret(out, sc)


# ----------------------------------------------------------- distances and schedule, 27-33
def decel_time(model: YawModel, r1: float, r3: float = 0.0, domain: int = 1,
               printed: bool = False) -> float:
    """Braking time ``t3 - t2`` from ``r1*`` to ``r3`` (last term of eq. 33, from eq. 28-29), s.

    ``Delta >= 0``: ``ln|(r3 - s1)(r1* - s2)/((r3 - s2)(r1* - s1))|/(a (s1 - s2))``.
    ``Delta < 0`` (erratum "27-30, 33": the real logs are undefined): corrected
    ``(2/sqrt(-D)) (atan y1 - atan y3)`` (Appendix B: ``atan y3 - atan y1``),
    ``y = 2|A| (r + b/(2A))/sqrt(-D)``. ``printed=True`` always evaluates the real-log form
    (NaN when ``Delta < 0``). (Evaluated in complex arithmetic with the principal log, the
    printed eq. 30 and 33 do give the right real numbers for the paper vehicle, to 1e-15; the
    erratum is that the paper's real forms are undefined, and the atan form needs no branch.)"""
    domain = _domain(domain)
    _need_a(model)
    A = domain * model.a
    D = delta2(model) if domain == 1 else delta4(model)
    if D >= 0.0 or printed:
        s1, s2 = decel_roots(model, domain)
        with np.errstate(invalid="ignore", divide="ignore"):
            arg = abs((r3 - s1) * (r1 - s2) / ((r3 - s2) * (r1 - s1))) if D >= 0 else math.nan
        return float(np.log(arg)) / (A * (s1 - s2)) if arg == arg else math.nan
    sq = math.sqrt(-D)
    y1 = 2.0 * abs(A) * (r1 + model.b / (2.0 * A)) / sq
    y3 = 2.0 * abs(A) * (r3 + model.b / (2.0 * A)) / sq
    return -math.copysign(1.0, A) * (2.0 / sq) * (math.atan(y1) - math.atan(y3))


def dpsi3_star(model: YawModel, r1: float, r3: float = 0.0, domain: int = 1,
               printed: bool = False) -> float:
    """Heading change of the braking, ``dpsi3* = psi_d3(t3) - psi_d3(t2)`` (eq. 27-30), rad.

    ``Delta >= 0``: eq. 30, ``-ln|(1 - (r3 - s2)/(r3 - s1))/(1 - (r1* - s2)/(r1* - s1))|/a
    + s2 (t3 - t2)``. ``Delta < 0`` (erratum "27-30, 33"): corrected
    ``-ln((1 + y1^2)/(1 + y3^2))/(2a) - (b/(2a)) (t3 - t2)``; ``printed=True`` evaluates the
    real-log eq. 30 (NaN when ``Delta < 0``)."""
    domain = _domain(domain)
    _need_a(model)
    A = domain * model.a
    D = delta2(model) if domain == 1 else delta4(model)
    dt = decel_time(model, r1, r3, domain, printed=printed)
    if D >= 0.0 or printed:
        if not D >= 0.0:
            return math.nan
        s1, s2 = decel_roots(model, domain)
        num = 1.0 - (r3 - s2) / (r3 - s1)
        den = 1.0 - (r1 - s2) / (r1 - s1)
        return -math.log(abs(num / den)) / A + s2 * dt
    sq = math.sqrt(-D)
    y1 = 2.0 * abs(A) * (r1 + model.b / (2.0 * A)) / sq
    y3 = 2.0 * abs(A) * (r3 + model.b / (2.0 * A)) / sq
    return -math.log((1.0 + y1 * y1) / (1.0 + y3 * y3)) / (2.0 * A) - model.b / (2.0 * A) * dt


def is_long_move(psi0: float, psi3: float, psi1s: float, dpsi3s: float, domain: int = 1,
                 printed: bool = False) -> bool:
    """The long-move test of Section 3.4.

    Corrected: ``psi3 - psi1* > dpsi3*`` (``<`` in Appendix B). Erratum: the paper prints
    ``psi3 - psi0 > psi1* + dpsi3*``, wrong when ``psi0 != 0`` because ``psi1*`` (eq. 25) is
    absolute."""
    domain = _domain(domain)
    if printed:
        return bool(domain * (psi3 - psi0) > domain * (psi1s + dpsi3s))
    return bool(domain * (psi3 - psi1s) > domain * dpsi3s)


def t2_time(t1: float, psi3: float, psi1s: float, dpsi3s: float, r1: float) -> float:
    """``t2 = t1 + (psi3 - psi1* - dpsi3*)/r1*`` (eq. 32), s."""
    return t1 + (psi3 - psi1s - dpsi3s) / r1


def t3_time(t2: float, model: YawModel, r1: float, r3: float = 0.0, domain: int = 1) -> float:
    """``t3 = t2 + (braking time)`` (eq. 33; atan form when ``Delta < 0``), s."""
    return t2 + decel_time(model, r1, r3, domain)


# ----------------------------------------------------------------- the three-period profile
class PaperState(NamedTuple):
    """State of a :class:`PaperTrajectory` (arrays shaped like the query times)."""

    psi: Array
    """Heading (rad)."""
    r: Array
    """Yaw rate (rad/s)."""
    rdot: Array
    """Yaw acceleration (rad/s^2)."""
    u: Array
    """Torque (N m)."""


@dataclass(frozen=True)
class PaperTrajectory:
    """The paper's three-period long move (Section 3.4, eq. 10-33), errata corrected.

    Accelerate with full torque from ``r0`` to the cruise rate ``r1`` (eq. 10-12, 23-26),
    cruise at ``r1`` with the holding torque (eq. 13-15, A11 corrected), brake with the opposite
    full torque to ``r3`` (eq. 16-18 / A16-A20 if ``Delta >= 0``, A22-A26 corrected if
    ``Delta < 0``), switch times by eq. 31-33. Negative moves use Appendix B (corrected).

    Attributes
    ----------
    model : YawModel
    psi0, psi3 : float
        Start and target heading (rad).
    r0, r3 : float
        Start and final yaw rate (rad/s, signed; of the move's sign or zero).
    r1 : float
        Cruise rate (rad/s, signed like the move).
    t0 : float
        Start time (s).
    t1, t2, t3 : float
        End of acceleration, start of braking, arrival (s), eq. 31-33.
    psi1_star : float
        Heading at ``t1`` (rad, eq. 25).
    dpsi3_star : float
        Heading change of the braking (rad, eq. 27-30 or their atan/log forms).
    domain : int
        +1 (Appendix A) or -1 (Appendix B).
    branch : str
        ``"log"`` (``Delta >= 0``, A16-A20) or ``"tan"`` (``Delta < 0``, A22-A26) braking.
    u_accel, u_cruise, u_brake : float
        Torques of the three periods (N m); ``u_cruise`` is the holding torque.
    psi2 : float
        Heading at ``t2``, the start of the braking (rad).
    """

    model: YawModel
    psi0: float
    psi3: float
    r0: float
    r3: float
    r1: float
    t0: float
    t1: float
    t2: float
    t3: float
    psi1_star: float
    dpsi3_star: float
    domain: int
    branch: str
    u_accel: float
    u_cruise: float
    u_brake: float
    psi2: float = field(repr=False, default=math.nan)

    @property
    def duration(self) -> float:
        """Arrival time ``t3 - t0`` (s)."""
        return self.t3 - self.t0

    @property
    def switch_times(self) -> tuple[float, float]:
        """``(t1, t2)`` (s): the ends of the acceleration and of the cruise."""
        return (self.t1, self.t2)

    def at(self, t: Array) -> PaperState:
        """State ``(psi, r, rdot, u)`` at time(s) ``t`` (s), from eq. 10-18 / A4-A26
        (corrected).

        Periods: ``[t0, t1)`` acceleration, ``[t1, t2)`` cruise, ``[t2, t3)`` braking; as
        :func:`tot_closedform.plan`'s ``Trajectory.at`` does, the boundary states are held
        outside: ``(psi0, r0)`` before ``t0`` and ``(psi3, r3)`` from ``t3`` on, with
        ``rdot = 0`` and the holding torque of ``r0`` resp. ``r3``."""
        m, d = self.model, self.domain
        tt, sc = _arr(t)
        psi = np.empty_like(tt)
        r = np.empty_like(tt)
        rd = np.empty_like(tt)
        u = np.empty_like(tt)
        pre = tt < self.t0
        acc = (tt >= self.t0) & (tt < self.t1)
        cru = (tt >= self.t1) & (tt < self.t2)
        brk = (tt >= self.t2) & (tt < self.t3)
        post = tt >= self.t3
        if pre.any():
            psi[pre], r[pre], rd[pre] = self.psi0, self.r0, 0.0
            u[pre] = m.holding_torque(self.r0)
        if acc.any():
            ta = tt[acc]
            psi[acc] = psi_accel(ta, m, self.psi0, self.r0, self.t0, d)
            r[acc] = r_accel(ta, m, self.r0, self.t0, d)
            rd[acc] = rdot_accel(ta, m, self.r0, self.t0, d)
            u[acc] = self.u_accel
        if cru.any():
            tc = tt[cru]
            psi[cru] = psi_cruise(tc, self.r1, self.psi1_star, self.t1)
            r[cru] = r_cruise(tc, self.r1)
            rd[cru] = rdot_cruise(tc)
            u[cru] = self.u_cruise
        if brk.any():
            tb = tt[brk]
            if self.branch == "log":
                psi[brk] = psi_decel(tb, m, self.psi2, self.r1, self.t2, d)
                r[brk] = r_decel(tb, m, self.r1, self.t2, d)
                rd[brk] = rdot_decel(tb, m, self.r1, self.t2, d)
            else:
                psi[brk] = psi_decel_tan(tb, m, self.psi2, self.r1, self.t2, d)
                r[brk] = r_decel_tan(tb, m, self.r1, self.t2, d)
                rd[brk] = rdot_decel_tan(tb, m, self.r1, self.t2, d)
            u[brk] = self.u_brake
        if post.any():
            psi[post], r[post], rd[post] = self.psi3, self.r3, 0.0
            u[post] = m.holding_torque(self.r3)
        if sc:
            return PaperState(float(psi), float(r), float(rd), float(u))
        return PaperState(psi, r, rd, u)


def paper_trajectory(model: YawModel, psi0: float, psi3: float, r1: float, r0: float = 0.0,
                     r3: float = 0.0, t0: float = 0.0) -> PaperTrajectory:
    """The paper's long-move construction (Section 3.4, eq. 10-33) with the cruise at ``r1``.

    Parameters
    ----------
    model : YawModel
        The vehicle (needs ``a < 0``: the paper's closed forms divide by ``a``).
    psi0, psi3 : float
        Start and target heading (rad). ``psi3 >= psi0`` is a positive move (Appendix A),
        ``psi3 < psi0`` a negative one (Appendix B, corrected).
    r1 : float
        Cruise rate magnitude (rad/s), ``0 < |r1| <`` the terminal rate of the move's direction
        (a signed value must have the move's sign). Erratum eq. 13/A9: the paper cruises at the
        terminal rate itself, where ``t1*`` is infinite.
    r0, r3 : float
        Start and final yaw rate (rad/s), of the move's sign (or zero) and ``|r0|, |r3| <= |r1|``.
    t0 : float
        Start time (s).

    Returns
    -------
    PaperTrajectory

    Raises
    ------
    ShortMoveError
        ``psi3 - psi1* <= dpsi3*`` (corrected long-move test): no cruise fits.
    InvalidParameterError
        ``r1`` at or beyond the terminal rate, boundary rates outside the paper's one-sign
        domain or above ``|r1|``, non-finite input, ``a = 0``.
    """
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    r0 = check_finite("r0", r0)
    r3 = check_finite("r3", r3)
    t0 = check_finite("t0", t0)
    r1 = check_finite("r1", r1)
    _need_a(model)
    domain = 1 if psi3 >= psi0 else -1
    if r1 < 0.0 and domain > 0:
        raise InvalidParameterError("r1", r1, "> 0 (a magnitude, or signed like the move) "
                                    "for a positive move psi3 >= psi0")
    r1s = cruise_rate(model, r1, domain)  # validates 0 < |r1| < terminal rate
    for name, val in (("r0", r0), ("r3", r3)):
        if domain * val < 0.0 or abs(val) > abs(r1s):
            raise InvalidParameterError(
                name, val, f"in [0, {r1s!r}] rad/s" if domain > 0 else f"in [{r1s!r}, 0] rad/s",
                detail="the paper's construction stays in one sign domain (Appendix A or B) "
                       "and accelerates to, then brakes from, the cruise rate r1")
    t1 = t1_star(model, r1s, r0, t0, domain)
    p1 = psi1_star(model, r1s, psi0, r0, t0, domain)
    d3 = dpsi3_star(model, r1s, r3, domain)
    if not is_long_move(psi0, psi3, p1, d3, domain):
        raise ShortMoveError(psi0, psi3, p1, d3, r1s)
    t2 = t2_time(t1, psi3, p1, d3, r1s)
    t3 = t3_time(t2, model, r1s, r3, domain)
    D = delta2(model) if domain == 1 else delta4(model)
    psi2 = float(psi_cruise(t2, r1s, p1, t1))
    u_acc = model.u_max if domain == 1 else model.u_min
    u_brk = model.u_min if domain == 1 else model.u_max
    return PaperTrajectory(model=model, psi0=psi0, psi3=psi3, r0=r0, r3=r3, r1=r1s, t0=t0,
                           t1=t1, t2=t2, t3=t3, psi1_star=p1, dpsi3_star=d3, domain=domain,
                           branch="log" if D >= 0.0 else "tan", u_accel=u_acc,
                           u_cruise=u_cruise(model, r1s), u_brake=u_brk, psi2=psi2)


# ------------------------------------------------------------------------------- the errata
@dataclass(frozen=True)
class Reference:
    """An arc of constant torque to integrate as the reference of an :class:`ErratumCase`.

    Integrate ``psi' = r``, ``r' = model.f(r, torque)`` from ``(t0, psi0, r0)``. For a curve,
    compare the state at the case's times ``x``; for a scalar (``quantity`` ``"duration"`` or
    ``"distance"``), stop when ``r`` reaches ``stop_rate`` and take ``t - t0`` (s) or
    ``psi - psi0`` (rad) there (``inf`` if it is never reached)."""

    t0: float
    psi0: float
    r0: float
    torque: float
    stop_rate: float | None = None


@dataclass(frozen=True)
class ErratumCase:
    """One printed-vs-corrected comparison of an erratum, for the errata figure and tests.

    Attributes
    ----------
    key : str
        The erratum's key in :data:`ERRATA`.
    model : YawModel
        The vehicle of the comparison.
    quantity : str
        ``"psi"`` (rad), ``"r"`` (rad/s), ``"rdot"`` (rad/s^2) at the times ``x`` (s); or a
        scalar ``"duration"`` (s), ``"distance"`` (rad) of the reference arc; or
        ``"long_move"`` (1.0/0.0 verdict at the target headings ``x``, rad).
    unit : str
    x : numpy.ndarray
        Abscissa: times (s) for curves, ``[0.0]`` for scalars, ``psi3`` (rad) for
        ``"long_move"``.
    xlabel : str
    printed, corrected : numpy.ndarray
        The printed and corrected forms at ``x`` (NaN where the printed form is undefined,
        ``inf`` where it is infinite).
    reference : Reference or None
        What to integrate to get the true value for the corrected form (``None``: no single-arc
        reference, see ``note``).
    reference_printed : Reference or None
        The arc the printed form claims to describe when it differs from ``reference`` (e.g.
        cruise torque 0), else ``None`` (same as ``reference``).
    note : str
    """

    key: str
    model: YawModel
    quantity: str
    unit: str
    x: np.ndarray
    xlabel: str
    printed: np.ndarray
    corrected: np.ndarray
    reference: Reference | None
    reference_printed: Reference | None = None
    note: str = ""


@dataclass(frozen=True)
class Erratum:
    """One row of the errata table (DESIGN.md section 4).

    ``evaluate(model=None)`` returns a tuple of :class:`ErratumCase` (``model=None``: the
    erratum's default vehicle; the paper's, or it with ``u_min = -20`` / ``u_max = 20 N m``
    for the ``Delta >= 0`` errata). An erratum of one braking case (``Delta2`` or ``Delta4``
    of a given sign) evaluated for a vehicle of the other case uses that vehicle with the
    torque bound moved to 0.8 (1.25) times ``alpha b^2/(4|a|)``; ``case.model.name`` says so.
    ``evaluate`` is ``None`` for errata of notation or labels that change no number."""

    key: str
    equation: str
    printed: str
    corrected: str
    evaluate: Callable[..., tuple[ErratumCase, ...]] | None = None


_U = {"psi": "rad", "r": "rad/s", "rdot": "rad/s^2", "duration": "s", "distance": "rad"}


def _log_model() -> YawModel:
    """Paper vehicle with ``u_min = -20 N m``: ``Delta2 >= 0`` (``|u_min| <= 24.70 N m``)."""
    p = YawModel.paper()
    return YawModel.from_coefficients(p.a, p.b, p.alpha, 30.0, -20.0, name="paper, u_min=-20")


def _neg_model() -> YawModel:
    """Paper vehicle with ``u_max = 20 N m``: ``Delta4 >= 0`` and the printed ``Delta3 > 0``."""
    p = YawModel.paper()
    return YawModel.from_coefficients(p.a, p.b, p.alpha, 20.0, -30.0, name="paper, u_max=20")


def _with_case(m: YawModel, bound: str, negative: bool) -> YawModel:
    """``m`` itself if its ``Delta2`` (``bound = "u_min"``) or ``Delta4`` (``"u_max"``) has the
    wanted sign, else ``m`` with that torque bound moved to 0.8 (or 1.25) times
    ``alpha b^2/(4|a|)``, the bound at which the discriminant changes sign."""
    D = delta2(m) if bound == "u_min" else delta4(m)
    if (D < 0.0) == negative:
        return m
    crit = m.alpha * m.b ** 2 / (4.0 * abs(m.a)) if m.a != 0.0 else math.inf
    if not 0.0 < crit < math.inf:
        raise InvalidParameterError("model", m.name or m, f"a vehicle whose {bound} can give "
                                    f"Delta {'<' if negative else '>='} 0 (needs a, b != 0)")
    u = (1.25 if negative else 0.8) * crit
    u_max, u_min = (m.u_max, -u) if bound == "u_min" else (u, m.u_min)
    moved = u_max if bound == "u_max" else u_min
    return YawModel.from_coefficients(m.a, m.b, m.alpha, u_max, u_min,
                                      name=f"{m.name or 'model'}, {bound}={moved:.4g} N m")


def _curve(key: str, model: YawModel, q: str, t: np.ndarray, pr: Any, co: Any,
           ref: Reference, note: str = "", ref_p: Reference | None = None) -> ErratumCase:
    return ErratumCase(key, model, q, _U[q], np.asarray(t, float), "t (s)",
                       np.asarray(pr, float), np.asarray(co, float), ref, ref_p, note)


def _ev_10(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    r0, t0 = 0.2 * m.terminal_rate_max, 0.5
    t = np.linspace(t0, t0 + 3.0, 61)
    with np.errstate(all="ignore"):
        pr = r_accel(t, m, r0, t0, printed=True)
    return (_curve("10/A4", m, "r", t, pr, r_accel(t, m, r0, t0),
                   Reference(t0, 0.0, r0, m.u_max)),)


def _ev_13(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    rp = cruise_rate(m, printed=True)
    rc = cruise_rate(m, 0.9 * m.terminal_rate_max)
    z = np.zeros(1)
    return (
        ErratumCase("13-15/A9", m, "duration", "s", z, "", np.array([t1_star(m, rp)]),
                    np.array([t1_star(m, rc)]), Reference(0.0, 0.0, 0.0, m.u_max, rc),
                    Reference(0.0, 0.0, 0.0, m.u_max, rp),
                    "time to reach the cruise rate from rest: printed r1* = r_inf (inf), "
                    "corrected r1 = 0.9 r_inf"),
        ErratumCase("13-15/A9", m, "distance", "rad", z, "", np.array([psi1_star(m, rp)]),
                    np.array([psi1_star(m, rc)]), Reference(0.0, 0.0, 0.0, m.u_max, rc),
                    Reference(0.0, 0.0, 0.0, m.u_max, rp), "psi1* from rest (eq. 25)"),
    )


def _cruise_setup(m: YawModel) -> tuple[float, float, float]:
    r1 = 0.9 * m.terminal_rate_max
    t1 = t1_star(m, r1)
    return r1, t1, psi1_star(m, r1)


def _ev_torque(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    r1, t1, p1 = _cruise_setup(m)
    t = np.linspace(t1, t1 + 2.0, 41)
    return (_curve("cruise-torque", m, "r", t, r_cruise(t, r1), r_cruise(t, r1),
                   Reference(t1, p1, r1, u_cruise(m, r1)),
                   "eq. 13 claims r = r1* during the cruise; the printed torque 0 does not hold "
                   "it (reference_printed), the holding torque does",
                   Reference(t1, p1, r1, u_cruise(m, r1, printed=True))),)


def _ev_a11(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    r1, t1, p1 = _cruise_setup(m)
    t = np.linspace(t1, t1 + 2.0, 41)
    return (_curve("A11", m, "psi", t, psi_cruise(t, r1, p1, t1, printed=True),
                   psi_cruise(t, r1, p1, t1), Reference(t1, p1, r1, u_cruise(m, r1))),)


def _brake_setup(m: YawModel, domain: int = 1) -> tuple[float, float, float, np.ndarray]:
    r1 = domain * 0.8 * abs(accel_roots(m, domain)[1])
    t2, psi2 = 1.0, 0.5
    t = np.linspace(t2, t2 + decel_time(m, r1, 0.0, domain), 41)
    return r1, t2, psi2, t


def _ev_16(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model, "u_min", False) if model else _log_model()
    r1, t2, p2, t = _brake_setup(m)
    return (_curve("16", m, "r", t, r_decel(t, m, r1, t2, printed=True), r_decel(t, m, r1, t2),
                   Reference(t2, p2, r1, m.u_min)),)


def _ev_a17(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model, "u_min", False) if model else _log_model()
    r1, t2, p2, t = _brake_setup(m)
    A, s1, s2, _ = _decel_consts(m, 1)
    C3p = c3_constant(m, r1, t2, printed=True)
    with np.errstate(all="ignore"):
        pr = (s2 - s1) / (np.exp(A * (s1 - s2) * (t + C3p)) - 1.0) + s2  # A16 with printed A17
    return (_curve("A17", m, "r", t, pr, r_decel(t, m, r1, t2), Reference(t2, p2, r1, m.u_min),
                   "A16 (corrected) evaluated with the printed and the corrected C3"),)


def _ev_18(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model, "u_min", False) if model else _log_model()
    r1, t2, p2, t = _brake_setup(m)
    return (_curve("18/A20", m, "rdot", t, rdot_decel(t, m, r1, t2, printed=True),
                   rdot_decel(t, m, r1, t2), Reference(t2, p2, r1, m.u_min)),)


def _ev_33(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_min", True)
    r1, t2, p2, t = _brake_setup(m)
    pr = np.full_like(t, math.nan)  # s1, s2 of A15 are complex: the real A16 is undefined
    if delta2(m) >= 0.0:
        pr = r_decel(t, m, r1, t2)
        co = pr
    else:
        co = r_decel_tan(t, m, r1, t2)
    return (_curve("3.3", m, "r", t, pr, co, Reference(t2, p2, r1, m.u_min),
                   "Section 3.3 prints only A.3.1 (Delta2 >= 0); for Delta2 < 0 its real forms "
                   "are undefined (NaN) and A.3.2 (corrected) applies"),)


def _ev_a22(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_min", True)
    r1, t2, p2, t = _brake_setup(m)
    return (_curve("A22-A23", m, "r", t, r_decel_tan(t, m, r1, t2, printed=True),
                   r_decel_tan(t, m, r1, t2), Reference(t2, p2, r1, m.u_min)),)


def _ev_a24(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_min", True)
    r1, t2, p2, t = _brake_setup(m)
    return (_curve("A24-A25", m, "psi", t, psi_decel_tan(t, m, p2, r1, t2, printed=True),
                   psi_decel_tan(t, m, p2, r1, t2), Reference(t2, p2, r1, m.u_min)),)


def _ev_a26(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_min", True)
    r1, t2, p2, t = _brake_setup(m)
    return (_curve("A26", m, "rdot", t, rdot_decel_tan(t, m, r1, t2, printed=True),
                   rdot_decel_tan(t, m, r1, t2), Reference(t2, p2, r1, m.u_min)),)


def _ev_27(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_min", True)
    r1, r3 = 0.8 * m.terminal_rate_max, 0.1
    ref = Reference(0.0, 0.0, r1, m.u_min, r3)
    z = np.zeros(1)
    out = []
    for q, fn in (("duration", decel_time), ("distance", dpsi3_star)):
        out.append(ErratumCase("27-30,33", m, q, _U[q], z, "",
                               np.array([fn(m, r1, r3, printed=True)]),
                               np.array([fn(m, r1, r3)]), ref,
                               note="braking from r1 = 0.8 r_inf to r3 = 0.1 rad/s: eq. 33's "
                                    "last term and eq. 30 (real logs) vs the atan/log forms"))
    return tuple(out)


def _ev_long(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    r1, psi0 = 0.9 * m.terminal_rate_max, -1.0
    p1 = psi1_star(m, r1, psi0)
    d3 = dpsi3_star(m, r1)
    x = psi0 + (p1 - psi0 + d3) * np.linspace(0.05, 3.0, 60)  # |psi3 - psi0| / D(r1)
    pr = [float(is_long_move(psi0, s, p1, d3, printed=True)) for s in x]
    co = [float(is_long_move(psi0, s, p1, d3)) for s in x]
    return (ErratumCase("long-move", m, "long_move", "", x, "psi3 (rad), psi0 = -1 rad",
                        np.array(pr), np.array(co), None,
                        note="1 = long move. The truth: a cruise of non-negative duration exists "
                             "iff |psi3 - psi0| >= D(r1) = (psi1* - psi0) + dpsi3*, D(r1) from "
                             "integrating the acceleration and the braking arcs"),)


def _ev_b27(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model, "u_max", False) if model else _neg_model()
    t = np.linspace(0.0, 3.0, 61)
    A = -m.a
    with np.errstate(all="ignore"):
        x1, x2 = _roots(A, m.b, delta3(m, printed=True))
        # A5 with the log of the modulus (A2 integrates to ln|.|): both printed roots are > 0
        C1 = math.log(abs((x1 - x2) / (0.0 - x2) - 1.0)) / (A * (x1 - x2))
        pr = (x1 - x2) / (np.exp(A * (x1 - x2) * (t + C1)) + 1.0) + x2
    return (_curve("B/A27", m, "r", t, pr, r_accel(t, m, 0.0, 0.0, domain=-1),
                   Reference(0.0, 0.0, 0.0, m.u_min),
                   "negative-domain acceleration from rest (A4 corrected, a -> -a) with the "
                   "printed Delta3 = b^2 + 4 a c1 and the corrected b^2 + 4 a c2"),)


def _ev_bquad(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = model or YawModel.paper()
    t = np.linspace(0.0, 3.0, 61)
    A = m.a  # A28 as printed: a (r - x1)(r - x2), roots over 2a
    with np.errstate(all="ignore"):
        x1, x2 = _roots(A, m.b, delta3(m))
        C1 = math.log((x1 - x2) / (0.0 - x2) - 1.0) / (A * (x1 - x2))
        pr = (x1 - x2) / (np.exp(A * (x1 - x2) * (t + C1)) + 1.0) + x2
    return (_curve("B-quadratic", m, "r", t, pr, r_accel(t, m, 0.0, 0.0, domain=-1),
                   Reference(0.0, 0.0, 0.0, m.u_min),
                   "negative-domain acceleration from rest: A28's a (r - x1)(r - x2) (the "
                   "quadratic of r > 0) vs -a r^2 + b r + c2"),)


def _ev_a31(model: YawModel | None = None) -> tuple[ErratumCase, ...]:
    m = _with_case(model or YawModel.paper(), "u_max", True)
    r1, t2, p2, t = _brake_setup(m, -1)
    # A31 as printed: (1/a) int dr/((r - s1) + (r - s2)) = t + C3, s1 + s2 = -b/a (A30)
    S = -m.b / m.a
    pr = 0.5 * S + (r1 - 0.5 * S) * np.exp(2.0 * m.a * (t - t2))
    return (_curve("A31", m, "r", t, pr, r_decel_tan(t, m, r1, t2, domain=-1),
                   Reference(t2, p2, r1, m.u_max),
                   "negative-domain braking (Delta4 < 0): the literal A31 integral vs the "
                   "corrected A22 with a -> -a"),)


ERRATA: tuple[Erratum, ...] = (
    Erratum("root-labels", "A2, A15, 10-12, 23-33",
            "x1 = (-b + sqrt(D1))/(2a) > 0, x2 < 0; s1 > 0",
            "x1 < 0 < x2 = r_inf; for Delta2 >= 0 both s1 <= s2 <= 0 (labels only: the formulas "
            "are symmetric in them)"),
    Erratum("6", "6", "a = N_r|r| / (Iz - N_rdot)",
            "a = N_|r|r / alpha, the quadratic damping coefficient (notation)"),
    Erratum("10/A4", "10, A4", "r = (x1 - x2)/(exp(a (x2 - x1)(t + C1)) + 1) + x2",
            "r = x2 + (x1 - x2)/(exp(a (x1 - x2)(t + C1)) + 1)", _ev_10),
    Erratum("13-15/A9", "13-15, A9, 23, 25", "cruise at r1* = root of a r^2 + b r + c1 "
            "(the terminal rate): t1*, psi1* infinite",
            "cruise at a rate limit r1* < r_inf", _ev_13),
    Erratum("cruise-torque", "Section 3 (text), Figure 2a",
            "cruise torque 0 (periods' torques 'T_max, T_min, 0')",
            "holding torque -alpha (a r1*^2 + b r1*); order T_max, hold, T_min", _ev_torque),
    Erratum("A11", "A11", "C5 = psi1* - r1* t", "C5 = psi1* - r1* t1*", _ev_a11),
    Erratum("A12", "A12", "u1, u2", "x1, x2 (labels; with u1 = r1* the log is ln 0, see 13)"),
    Erratum("16", "16", "r = (s1 - s2)/(exp(a (s1 - s2)(t + C3)) - 1) + s2; 'dpsi_d2/dt'",
            "A16: r = (s2 - s1)/(exp(a (s1 - s2)(t + C3)) - 1) + s2; dpsi_d3/dt", _ev_16),
    Erratum("A17", "A17", "C3 = ln((r1* - s1 - 1)/(r1* - s2))/(a (s1 - s2)) - t2",
            "C3 = ln((r1* - s1)/(r1* - s2))/(a (s1 - s2)) - t2", _ev_a17),
    Erratum("18/A20", "18, A20", "r' = -a (s2 - s1)^2 G/(G - 1)^2 (positive while braking)",
            "r' = a (s2 - s1)^2 G/(G - 1)^2", _ev_18),
    Erratum("3.3", "Section 3.3", "only the Delta2 >= 0 case (A.3.1)",
            "A.3.2 (corrected) when Delta2 < 0, the paper's own vehicle (|u_min| > alpha b^2/"
            "(4|a|) = 24.70 N m)", _ev_33),
    Erratum("A22-A23", "A22, A23", "r = (-2a/sqrt(-D2)) tan(-(sqrt(-D2)/2)(t + C3)) - b/(2a); "
            "C3 = -(2/sqrt(-D2)) atan(-sqrt(-D2)(r1* + b/(2a))/(2a)) - t2",
            "r = sqrt(-D2/(4a^2)) tan(-(sqrt(-D2)/2)(t + C3)) - b/(2a); "
            "C3 = -(2/sqrt(-D2)) atan(-2a (r1* + b/(2a))/sqrt(-D2)) - t2", _ev_a22),
    Erratum("A24-A25", "A24, A25", "psi = -(4a/D2) ln|cos(...)| - (b/(2a)) t + C4",
            "psi = -(1/a) ln|cos(...)| - (b/(2a)) t + C4", _ev_a24),
    Erratum("A26", "A26", "r' = a (1 + tan^2(-(sqrt(-D2)/2)(t + C3)))^2",
            "r' = (-D2/(4a)) (1 + tan^2(-(sqrt(-D2)/2)(t + C3)))", _ev_a26),
    Erratum("27-30,33", "27-30, 33", "real logs of the A.3.1 roots (undefined when D2 < 0)",
            "t3 - t2 = (2/sqrt(-D2)) (atan y1 - atan y3), dpsi3* = -(1/(2a)) ln((1 + y1^2)/"
            "(1 + y3^2)) - (b/(2a))(t3 - t2), y = -2a (r + b/(2a))/sqrt(-D2)", _ev_27),
    Erratum("long-move", "Section 3.4", "psi3 - psi0 > psi1* + dpsi3*",
            "psi3 - psi1* > dpsi3* (psi1* is absolute)", _ev_long),
    Erratum("B/A27", "A27", "Delta3 = b^2 + 4 a c1", "Delta3 = b^2 + 4 a c2", _ev_b27),
    Erratum("B-quadratic", "A28, B.3 (A30)", "a (r - x1)(r - x2), the quadratic of r > 0",
            "-a r^2 + b r + c for r < 0 (eq. 8's minus sign): Appendix A with a -> -a",
            _ev_bquad),
    Erratum("A31", "A31", "(1/a) int dr/((r - s1) + (r - s2))",
            "(1/(-a)) int dr/((r + b/(2(-a)))^2 - D4/(4a^2)), as A21 with a -> -a", _ev_a31),
    Erratum("Section 5", "Section 5", "'N_r = -0.00136 (rho L^5/2)'",
            "that is N_rdot; N_r is per unit surge speed and no speed or heading change is "
            "given"),
)
"""The errata of DESIGN.md section 4, in the paper's order; see :class:`Erratum`."""
