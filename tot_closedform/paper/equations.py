"""The paper's closed-form equations (eq. 10-33, Appendices A and B), as printed and corrected.

Every function is named after the equation it evaluates and cites it. Where the paper prints a
wrong form, the function has a ``printed`` switch: ``printed=False`` (the default) is the
corrected form, ``printed=True`` evaluates the formula *as the paper prints it* (NaN or inf
where the printed form is undefined), so that each erratum can be shown against an independent
integration of the ODE. The errata, their evidence and how it is produced are in
``docs/errata.md``; the arc integrals these closed forms are special cases of in
``docs/arcs.md``.

Conventions
-----------
- The model is eq. 7: ``r' = a r|r| + b r + c``, ``c = u/alpha``, ``a, b <= 0`` (1/rad, 1/s);
  the paper's formulas need ``a != 0`` (they divide by ``a``).
- ``domain = +1`` is Appendix A (``r >= 0``: accelerate with ``c1 = u_max/alpha``, brake with
  ``c2 = u_min/alpha``, quadratic ``a r^2 + b r + c``); ``domain = -1`` is Appendix B
  (``r <= 0``: accelerate with ``c2``, brake with ``c1``, quadratic ``-a r^2 + b r + c``, eq. 8's
  minus sign, erratum "B-quadratic"). Internally both use the signed quadratic coefficient
  ``A = domain*a`` (``docs/arcs.md``): Appendix B's formulas are Appendix A's with ``a -> -a``.
- Root labels (erratum "root-labels"): the paper claims ``x1 > 0 > x2``; with ``a < 0`` it is
  ``x1 < 0 < x2`` (``x2`` is the terminal rate), and for ``Delta2 >= 0`` both
  ``s1 <= s2 <= 0``. We keep the paper's definitions ``x1 = (-b + sqrt(D))/(2A)``,
  ``x2 = (-b - sqrt(D))/(2A)``; every formula is symmetric in the labels, so this changes no
  result.
- Times in s (on the paper's absolute clock: ``t0`` is the start time of eq. 19-20), headings
  in rad, rates in rad/s, accelerations in rad/s^2, torques in N m. Functions of ``t`` accept
  floats or numpy arrays and return the same kind. The closed forms are the paper's, not
  conditioned for ``a -> 0``; :func:`tot_closedform.plan` is.

Parameters shared by the functions
----------------------------------
t : float or numpy.ndarray
    Time(s) on the paper's clock (s).
model : YawModel
    The vehicle: ``a`` (1/rad), ``b`` (1/s), ``alpha`` (kg m^2), ``u_max``, ``u_min`` (N m);
    ``c1 = u_max/alpha``, ``c2 = u_min/alpha`` (rad/s^2).
psi0, r0, t0 : float
    Heading (rad), yaw rate (rad/s) and time (s) at the start of the acceleration (eq. 19-20).
r1 : float
    The cruise rate ``r1*`` (rad/s, signed like the domain): the end of the acceleration, the
    start of the braking.
t1s, psi1s : float
    ``t1*`` (s) and ``psi1*`` (rad, absolute) at the end of the acceleration (eq. 23, 25).
t2, psi2 : float
    Time (s) and heading (rad) at the start of the braking (eq. 32, eq. 14 at ``t2``).
r3 : float
    The final yaw rate (rad/s, eq. 21).
domain : int
    ``+1`` (Appendix A, ``r >= 0``) or ``-1`` (Appendix B, ``r <= 0``).
printed : bool
    ``True`` evaluates the form as the paper prints it (the erratum named in the docstring).

Returns are in the units named in each docstring; functions of ``t`` return a float for a
float ``t`` and an array shaped like ``t`` otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InvalidParameterError, check_finite
from ..model import YawModel

__all__ = [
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
    "long_move_threshold",
    "psi1_star",
    "psi_accel",
    "psi_cruise",
    "psi_decel",
    "psi_decel_tan",
    "r_accel",
    "r_accel_b",
    "r_cruise",
    "r_decel",
    "r_decel_a31",
    "r_decel_tan",
    "r_under_cruise_torque",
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


def _rate_a4(tt: np.ndarray, A: float, x1: float, x2: float, C1: float,
             printed: bool = False) -> np.ndarray:
    """Eq. A4 for the quadratic ``A (r - x1)(r - x2)``: ``x2 + (x1 - x2)/(exp(k (t + C1)) + 1)``
    with ``k = A (x1 - x2)`` (corrected) or ``A (x2 - x1)`` (printed), rad/s."""
    k = A * (x2 - x1) if printed else A * (x1 - x2)
    with np.errstate(over="ignore"):
        E = np.exp(k * (tt + C1))
    return (x1 - x2) / (E + 1.0) + x2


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
    return _ret(_rate_a4(tt, A, x1, x2, C1, printed), sc)


def r_accel_b(t: Array, model: YawModel, r0: float = 0.0, t0: float = 0.0, *,
              printed_delta3: bool = False, printed_quadratic: bool = False) -> Array:
    """Yaw rate of the negative-domain acceleration (Appendix B.1: A4 with A27-A28), rad/s.

    Appendix B.1 says the solution is "similar to (A4)", with the roots of A28 and the
    discriminant of A27. Both are printed wrong, and each switch evaluates one as printed:

    - ``printed_delta3``: A27's ``Delta3 = b^2 + 4 a c1`` instead of ``b^2 + 4 a c2``
      (erratum "B/A27"); NaN where it is negative (no real roots);
    - ``printed_quadratic``: A28's ``a (r - x1)(r - x2)``, i.e. the roots over ``2a`` of the
      positive-domain quadratic, instead of ``-a r^2 + b r + c2`` (eq. 8's minus sign, erratum
      "B-quadratic").

    ``C1`` from A5 with the logarithm of the modulus (A2 integrates to ``ln|.|``). With both
    switches off this is :func:`r_accel` with ``domain = -1``."""
    A = model.a if printed_quadratic else -model.a
    _need_a(model)
    x1, x2 = _roots(A, model.b, delta3(model, printed=printed_delta3))
    tt, sc = _arr(t)
    with np.errstate(all="ignore"):
        C1 = float(np.log(np.abs((x1 - x2) / (r0 - x2) - 1.0))) / (A * (x1 - x2)) - t0
        out = _rate_a4(tt, A, x1, x2, C1)
    return _ret(out, sc)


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
                   "asymptotically (docs/errata.md, erratum 13-15/A9)")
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

    Erratum "cruise-torque" (Section 3, text before Figure 2): the paper lists the torques of
    the acceleration, constant-velocity and deceleration periods as ``T_max, T_min, 0``; read
    as the torques of Figure 2a (accelerate, brake, cruise) the cruise torque is 0
    (``printed=True`` returns 0). The torque that holds ``r = r1*`` is the holding torque
    ``-alpha (a r1*|r1*| + b r1*)`` (``printed=False``), strictly inside the bounds for
    ``0 < |r1*| <`` the terminal rate. (Sections 3.2 and A.2 head the cruise with
    ``c = T_max/alpha``: that holds only the printed ``r1* = r_inf``, erratum 13-15/A9.)"""
    return 0.0 if printed else float(model.holding_torque(float(r1)))


def r_under_cruise_torque(t: Array, model: YawModel, r1: float, t1: float, domain: int = 1,
                          printed: bool = False) -> Array:
    """Yaw rate from ``r(t1) = r1*`` under the cruise torque of :func:`u_cruise`, rad/s.

    Corrected (the holding torque): ``r = r1*``, eq. 13. Printed (torque 0): the unforced arc
    ``r' = A r^2 + b r`` (``A = domain*a``), whose closed form is the paper's own A16 with
    ``c = 0``: ``Delta = b^2 >= 0``, roots ``s1 = -b/A``, ``s2 = 0`` (Vieta), ``C3`` of A17
    (corrected) from ``r(t1) = r1*``; for ``b = 0`` (a double root at 0),
    ``r = r1*/(1 - A r1* (t - t1))``. This is the rate the printed torque 0 gives: it decays
    from ``r1*`` instead of cruising (erratum "cruise-torque")."""
    domain = _domain(domain)
    tt, sc = _arr(t)
    if not printed:
        return _ret(np.full_like(tt, float(r1)), sc)
    _need_a(model)
    A, b = domain * model.a, model.b
    if b == 0.0:
        return _ret(r1 / (1.0 - A * r1 * (tt - t1)), sc)
    s1, s2 = _roots(A, b, b * b)
    return _ret(_rate_a16(tt, A, s1, s2, _c3_a17(A, s1, s2, r1, t1)), sc)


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


def _c3_a17(A: float, s1: float, s2: float, r1: float, t2: float,
            printed: bool = False) -> float:
    """Eq. A17 for the quadratic ``A (r - s1)(r - s2)`` from ``r(t2) = r1``, s (NaN where the
    printed logarithm's argument is not positive)."""
    num = r1 - s1 - 1.0 if printed else r1 - s1
    arg = num / (r1 - s2)
    return (math.log(arg) if arg > 0 else math.nan) / (A * (s1 - s2)) - t2


def _rate_a16(tt: np.ndarray, A: float, s1: float, s2: float, C3: float,
              printed: bool = False) -> np.ndarray:
    """Eq. A16 (``printed=False``) or eq. 16 (``printed=True``, first factor ``s1 - s2``) for
    the quadratic ``A (r - s1)(r - s2)``, rad/s."""
    with np.errstate(over="ignore"):
        G = np.exp(A * (s1 - s2) * (tt + C3))
    num = (s1 - s2) if printed else (s2 - s1)
    return num / (G - 1.0) + s2


def c3_constant(model: YawModel, r1: float, t2: float, domain: int = 1,
                printed: bool = False) -> float:
    """``C3`` of the braking with ``Delta >= 0`` (eq. A17, = eq. 29), s.

    Corrected: ``C3 = ln((r1* - s1)/(r1* - s2))/(a (s1 - s2)) - t2``. Erratum A17: printed
    ``ln((r1* - s1 - 1)/(r1* - s2))`` (NaN where that argument is negative)."""
    domain = _domain(domain)
    A, s1, s2, D = _decel_consts(model, domain)
    _log_case(D, "A16-A20")
    return _c3_a17(A, s1, s2, r1, t2, printed)


def r_decel(t: Array, model: YawModel, r1: float, t2: float, domain: int = 1,
            printed: bool = False, *, c3: float | None = None) -> Array:
    """Yaw rate of the braking, ``Delta >= 0`` (eq. 16 / A16), rad/s.

    Corrected (A16): ``r = (s2 - s1)/(exp(a (s1 - s2)(t + C3)) - 1) + s2``, ``C3`` of A17
    (corrected). Erratum eq. 16: the paper's main text prints ``(s1 - s2)`` for the first
    factor (and ``dpsi_d2/dt`` for ``dpsi_d3/dt``). ``c3`` evaluates the formula with a given
    ``C3`` instead (e.g. the printed A17, erratum "A17")."""
    domain = _domain(domain)
    A, s1, s2, _ = _decel_consts(model, domain)
    C3 = c3_constant(model, r1, t2, domain) if c3 is None else c3
    tt, sc = _arr(t)
    return _ret(_rate_a16(tt, A, s1, s2, C3, printed), sc)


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
    (``docs/errata.md``). Erratum A22-A23: the printed argument ``-sqrt(-D)(r1* + b/(2a))/(2a)`` has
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


def r_decel_a31(t: Array, model: YawModel, r1: float, t2: float) -> Array:
    """Yaw rate of the negative-domain braking from the *literal* A31 (printed form), rad/s.

    A31 prints ``(1/a) int dr/((r - s1) + (r - s2)) = t + C3`` (Appendix B.3.2, ``Delta4 < 0``).
    Taken literally, with ``s1 + s2 = -b/a`` (the roots of A30) and ``r(t2) = r1*``, it
    integrates to ``r = S/2 + (r1* - S/2) exp(2a (t - t2))``, ``S = -b/a``: an exponential, not
    the tan arc of the true braking (erratum "A31"; the corrected form is
    :func:`r_decel_tan` with ``domain = -1``, A21-A22 with ``a -> -a``)."""
    _need_a(model)
    tt, sc = _arr(t)
    S = -model.b / model.a
    return _ret(0.5 * S + (r1 - 0.5 * S) * np.exp(2.0 * model.a * (tt - t2)), sc)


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


def long_move_threshold(psi0: float, psi1s: float, dpsi3s: float,
                        printed: bool = False) -> float:
    """The target heading at which Section 3.4's test changes its verdict, rad (absolute).

    Corrected: ``psi1* + dpsi3*`` (a move is long iff ``psi3`` is beyond it, i.e.
    ``|psi3 - psi0| > D(r1*) = (psi1* - psi0) + dpsi3*``, the distance of accelerating to
    ``r1*`` and braking from it). Printed: ``psi0 + psi1* + dpsi3*``, off by ``psi0`` because
    ``psi1*`` (eq. 25) is absolute (erratum "long-move")."""
    return (psi0 + psi1s + dpsi3s) if printed else (psi1s + dpsi3s)


def t2_time(t1: float, psi3: float, psi1s: float, dpsi3s: float, r1: float) -> float:
    """``t2 = t1 + (psi3 - psi1* - dpsi3*)/r1*`` (eq. 32), s."""
    return t1 + (psi3 - psi1s - dpsi3s) / r1


def t3_time(t2: float, model: YawModel, r1: float, r3: float = 0.0, domain: int = 1) -> float:
    """``t3 = t2 + (braking time)`` (eq. 33; atan form when ``Delta < 0``), s."""
    return t2 + decel_time(model, r1, r3, domain)

