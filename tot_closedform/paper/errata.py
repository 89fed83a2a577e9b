"""The paper's errata as a table: each row's printed and corrected forms, and how to check them.

:data:`ERRATA` lists every erratum (``docs/errata.md`` gives each with its evidence) as an
:class:`Erratum`. A row that changes a number names a vehicle case, an arc to evaluate it on
(a *setup*) and one or more comparisons; :meth:`Erratum.evaluate` is the one evaluator of the
table: it builds the vehicle and the arc, evaluates the printed and the corrected forms of
:mod:`tot_closedform.paper.equations` on it, and returns :class:`ErratumCase` records with the
constant-torque :class:`Reference` arcs whose integration is the truth. The library does not
integrate them itself: ``tests/test_paper.py`` does with scipy's DOP853, ``tot-bench errata``
(``benchmarks/errata.py``) with CasADi's CVODES.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidParameterError
from ..model import YawModel
from .equations import (
    _c3_a17,
    _rate_a16,
    accel_roots,
    c3_constant,
    cruise_rate,
    decel_roots,
    decel_time,
    delta2,
    delta4,
    dpsi3_star,
    is_long_move,
    long_move_threshold,
    psi1_star,
    psi_cruise,
    psi_decel_tan,
    r_accel,
    r_accel_b,
    r_decel,
    r_decel_a31,
    r_decel_tan,
    r_under_cruise_torque,
    rdot_decel,
    rdot_decel_tan,
    t1_star,
    u_cruise,
)

__all__ = ["ERRATA", "Erratum", "ErratumCase", "Reference"]

UNITS = {"psi": "rad", "r": "rad/s", "rdot": "rad/s^2", "duration": "s", "distance": "rad",
         "threshold": "rad", "long_move": "1 = long, 0 = short"}
"""Unit of each :attr:`ErratumCase.quantity`."""


@dataclass(frozen=True)
class Reference:
    """An arc of constant torque whose integration is the truth of an :class:`ErratumCase`.

    Integrate ``psi' = r``, ``r' = a r|r| + b r + torque/alpha`` (eq. 7) from
    ``(t0, psi0, r0)``. For a curve (``quantity`` ``"psi"``, ``"r"``, ``"rdot"``) take the
    state at the case's times ``x``; otherwise stop when ``r`` reaches ``stop_rate`` and take
    the time ``t - t0`` (s) or the heading change (rad) there, ``inf`` if it is never reached.

    Attributes
    ----------
    t0 : float
        Start time (s, on the case's clock).
    psi0 : float
        Heading at ``t0`` (rad).
    r0 : float
        Yaw rate at ``t0`` (rad/s).
    torque : float
        The constant torque (N m).
    stop_rate : float or None
        The yaw rate (rad/s) at which the arc ends, for the scalar quantities.
    """

    t0: float
    psi0: float
    r0: float
    torque: float
    stop_rate: float | None = None


@dataclass(frozen=True)
class ErratumCase:
    """One printed-vs-corrected comparison of an erratum.

    Attributes
    ----------
    key : str
        The erratum's key in :data:`ERRATA`.
    model : YawModel
        The vehicle of the comparison (``model.name`` says when a torque bound was moved to
        reach the erratum's braking case).
    quantity : str
        What is compared, in :data:`UNITS`: ``"psi"`` (rad), ``"r"`` (rad/s) or ``"rdot"``
        (rad/s^2) at the times ``x``; the scalar ``"duration"`` (s) or ``"distance"`` (rad)
        of the reference arc; the scalar ``"threshold"`` (rad), the target heading at which
        the long-move test changes its verdict; or ``"long_move"``, the test's verdicts
        (1.0 long, 0.0 short) at the target headings ``x``.
    unit : str
        The unit of ``printed`` and ``corrected``.
    x : numpy.ndarray
        Abscissa: times (s) for curves, ``[0.0]`` for scalars, target headings ``psi3`` (rad)
        for ``"long_move"``.
    xlabel : str
        Axis label of ``x`` with its unit (empty for scalars).
    printed, corrected : numpy.ndarray
        The printed and the corrected forms at ``x`` (NaN where the printed form is undefined,
        ``inf`` where it is infinite).
    reference : tuple of Reference
        The truth of the corrected form: one arc for curves, ``"duration"`` and
        ``"distance"``; for ``"threshold"`` and ``"long_move"`` the two arcs (accelerate to
        ``r1``, brake from it) whose heading changes add up to the critical distance
        ``D(r1)``: the true threshold is ``reference[0].psi0 + D(r1)``, and a target is a long
        move iff it lies beyond it.
    reference_printed : tuple of Reference
        The arc the printed form describes when it is not ``reference`` (the cruise torque 0,
        the cruise rate ``r_inf``): integrating it reproduces ``printed``, showing that the
        printed number is what the printed claim gives. Empty otherwise.
    note : str
        What ``printed`` and ``corrected`` are, in words.
    """

    key: str
    model: YawModel
    quantity: str
    unit: str
    x: np.ndarray
    xlabel: str
    printed: np.ndarray
    corrected: np.ndarray
    reference: tuple[Reference, ...]
    reference_printed: tuple[Reference, ...] = ()
    note: str = ""


# --------------------------------------------------------------------------- the vehicles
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
    wanted sign, else ``m`` with that torque bound moved to 1.25 (or 0.8) times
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


_VEHICLES: dict[str, Callable[[YawModel | None], YawModel]] = {
    "any": lambda m: m or YawModel.paper(),
    "D2>=0": lambda m: _with_case(m, "u_min", False) if m else _log_model(),
    "D2<0": lambda m: _with_case(m or YawModel.paper(), "u_min", True),
    "D4>=0": lambda m: _with_case(m, "u_max", False) if m else _neg_model(),
    "D4<0": lambda m: _with_case(m or YawModel.paper(), "u_max", True),
}
"""The vehicle of an erratum's braking case: given the user's vehicle (or ``None``, the
erratum's default), the one to evaluate on."""


# ----------------------------------------------------------------------------- the setups
@dataclass(frozen=True)
class _Setup:
    """The arc an erratum's comparisons are evaluated on: the vehicle, the abscissa, the
    reference arcs, and the arc's start ``(t, psi, r)`` and rates ``r1``, ``r3``."""

    model: YawModel
    x: np.ndarray
    xlabel: str
    reference: tuple[Reference, ...]
    t: float = 0.0
    psi: float = 0.0
    r: float = 0.0
    r1: float = math.nan
    r3: float = 0.0
    domain: int = 1


def _accel(m: YawModel) -> _Setup:
    """Acceleration under ``u_max`` from ``r0 = 0.2 r_inf`` at ``t0 = 0.5 s``, over 3 s."""
    r0, t0 = 0.2 * m.terminal_rate_max, 0.5
    return _Setup(m, np.linspace(t0, t0 + 3.0, 61), "t (s)", (Reference(t0, 0.0, r0, m.u_max),),
                  t=t0, r=r0)


def _accel_b(m: YawModel) -> _Setup:
    """Negative-domain acceleration under ``u_min`` from rest at ``t = 0``, over 3 s."""
    return _Setup(m, np.linspace(0.0, 3.0, 61), "t (s)", (Reference(0.0, 0.0, 0.0, m.u_min),),
                  domain=-1)


def _reach(m: YawModel) -> _Setup:
    """Acceleration under ``u_max`` from rest to ``r1 = 0.9 r_inf`` (scalars)."""
    r1 = 0.9 * m.terminal_rate_max
    return _Setup(m, np.zeros(1), "", (Reference(0.0, 0.0, 0.0, m.u_max, r1),), r1=r1)


def _cruise(m: YawModel) -> _Setup:
    """The cruise at ``r1 = 0.9 r_inf`` from ``t1*`` (eq. 23), ``psi1*`` (eq. 25), over 2 s."""
    r1 = 0.9 * m.terminal_rate_max
    t1, p1 = t1_star(m, r1), psi1_star(m, r1)
    return _Setup(m, np.linspace(t1, t1 + 2.0, 41), "t (s)",
                  (Reference(t1, p1, r1, u_cruise(m, r1)),), t=t1, psi=p1, r=r1, r1=r1)


def _brake(domain: int) -> Callable[[YawModel], _Setup]:
    def make(m: YawModel) -> _Setup:
        """Braking from ``r1 = 0.8`` times the terminal rate of the domain at ``t2 = 1 s``,
        ``psi2 = 0.5 rad``, to rest (``domain = -1``: Appendix B)."""
        r1 = domain * 0.8 * abs(accel_roots(m, domain)[1])
        t2, psi2 = 1.0, 0.5
        t = np.linspace(t2, t2 + decel_time(m, r1, 0.0, domain), 41)
        u = m.u_min if domain == 1 else m.u_max
        return _Setup(m, t, "t (s)", (Reference(t2, psi2, r1, u),), t=t2, psi=psi2, r=r1, r1=r1,
                      domain=domain)
    return make


def _brake_to(m: YawModel) -> _Setup:
    """Braking under ``u_min`` from ``r1 = 0.8 r_inf`` to ``r3 = 0.1 rad/s`` (scalars)."""
    r1, r3 = 0.8 * m.terminal_rate_max, 0.1
    return _Setup(m, np.zeros(1), "", (Reference(0.0, 0.0, r1, m.u_min, r3),), r=r1, r1=r1,
                  r3=r3)


def _long(m: YawModel) -> _Setup:
    """The long-move test with ``psi0 = -1 rad`` and ``r1 = 0.9 r_inf``, for 60 targets from
    0.025 to 2.975 times the critical distance ``D(r1)`` beyond ``psi0`` (none at 1: exactly
    on the threshold the verdict is decided by rounding)."""
    r1, psi0 = 0.9 * m.terminal_rate_max, -1.0
    D = psi1_star(m, r1, psi0) - psi0 + dpsi3_star(m, r1)
    return _Setup(m, psi0 + D * np.linspace(0.025, 2.975, 60), "psi3 (rad), psi0 = -1 rad",
                  (Reference(0.0, psi0, 0.0, m.u_max, r1), Reference(0.0, 0.0, r1, m.u_min, 0.0)),
                  psi=psi0, r1=r1)


_SETUPS: dict[str, Callable[[YawModel], _Setup]] = {
    "accel": _accel, "accel_b": _accel_b, "reach": _reach, "cruise": _cruise,
    "brake": _brake(1), "brake_b": _brake(-1), "brake_to": _brake_to, "long": _long,
}


# ------------------------------------------------------------------------ the comparisons
Form = Callable[[_Setup], Any]


@dataclass(frozen=True)
class _Compare:
    """One comparison of an erratum: the quantity, the printed and the corrected forms as
    functions of the setup, and the arc the printed form claims when it is not the setup's."""

    quantity: str
    printed: Form
    corrected: Form
    note: str = ""
    printed_arc: Callable[[_Setup], Reference] | None = None


def _p1(s: _Setup) -> float:
    return psi1_star(s.model, s.r1, s.psi)


def _d3(s: _Setup) -> float:
    return dpsi3_star(s.model, s.r1)


def _section33_printed(s: _Setup) -> np.ndarray:
    """A16 (A.3.1's real log form) with A15's roots: NaN when ``Delta2 < 0`` (complex)."""
    s1, s2 = decel_roots(s.model)
    return _rate_a16(s.x, s.model.a, s1, s2, _c3_a17(s.model.a, s1, s2, s.r1, s.t))


def _verdicts(s: _Setup, printed: bool) -> np.ndarray:
    p1, d3 = _p1(s), _d3(s)
    return np.array([float(is_long_move(s.psi, x, p1, d3, printed=printed)) for x in s.x])


@dataclass(frozen=True)
class Erratum:
    """One row of the errata table (``docs/errata.md``).

    Attributes
    ----------
    key : str
        Short name of the erratum.
    equation : str
        The equations or sections concerned.
    printed, corrected : str
        The printed and the corrected forms, in words.
    vehicle : str
        The braking case the evaluation needs: ``"any"``, ``"D2>=0"``, ``"D2<0"``,
        ``"D4>=0"``, ``"D4<0"`` (see :meth:`evaluate`).
    setup : str or None
        The arc it is evaluated on (``None`` for errata of notation or labels).
    cases : tuple
        The comparisons; empty for errata that change no number.
    """

    key: str
    equation: str
    printed: str
    corrected: str
    vehicle: str = "any"
    setup: str | None = None
    cases: tuple[_Compare, ...] = field(default=(), repr=False)

    @property
    def changes_numbers(self) -> bool:
        """False for errata of notation or labels only (:meth:`evaluate` returns ``()``)."""
        return bool(self.cases)

    def evaluate(self, model: YawModel | None = None) -> tuple[ErratumCase, ...]:
        """The printed and the corrected forms on this erratum's arc, with the references.

        Parameters
        ----------
        model : YawModel, optional
            The vehicle; ``None`` for the erratum's default: the paper's vehicle, or it with
            ``u_min = -20 N m`` (``Delta2 >= 0``) or ``u_max = 20 N m`` (``Delta4 >= 0``) for
            the errata of those braking cases. A vehicle of the other braking case is used
            with that torque bound moved to 0.8 (``Delta >= 0``) or 1.25 (``Delta < 0``) times
            ``alpha b^2/(4|a|)``; ``case.model.name`` says so.

        Returns
        -------
        tuple of ErratumCase
            One per comparison; ``()`` for errata that change no number.

        Raises
        ------
        InvalidParameterError
            The vehicle cannot be brought to the erratum's case (``a = 0`` or ``b = 0``), or
            the paper's forms do not apply to it (``a = 0``).
        """
        if not self.cases:
            return ()
        s = _SETUPS[self.setup](_VEHICLES[self.vehicle](model))
        out = []
        for c in self.cases:
            with np.errstate(all="ignore"):  # a printed form may be undefined (NaN) or inf
                pr = np.asarray(c.printed(s), dtype=float)
            out.append(ErratumCase(
                key=self.key, model=s.model, quantity=c.quantity, unit=UNITS[c.quantity],
                x=s.x, xlabel=s.xlabel, printed=np.broadcast_to(pr, s.x.shape).copy(),
                corrected=np.broadcast_to(np.asarray(c.corrected(s), dtype=float),
                                          s.x.shape).copy(),
                reference=s.reference,
                reference_printed=(c.printed_arc(s),) if c.printed_arc else (), note=c.note))
        return tuple(out)


def _arc_to(rate: Callable[[YawModel], float]) -> Callable[[_Setup], Reference]:
    """The printed claim "accelerate from rest under u_max to ``rate``"."""
    return lambda s: Reference(0.0, 0.0, 0.0, s.model.u_max, rate(s.model))


ERRATA: tuple[Erratum, ...] = (
    Erratum("root-labels", "A2, A15, 10-12, 23-33",
            "x1 = (-b + sqrt(D1))/(2a) > 0, x2 < 0; s1 > 0",
            "x1 < 0 < x2 = r_inf; for Delta2 >= 0 both s1 <= s2 <= 0 (labels only: the formulas "
            "are symmetric in them)"),
    Erratum("6", "6", "a = N_r|r| / (Iz - N_rdot)",
            "a = N_|r|r / alpha, the quadratic damping coefficient (notation)"),
    Erratum("10/A4", "10, A4", "r = (x1 - x2)/(exp(a (x2 - x1)(t + C1)) + 1) + x2",
            "r = x2 + (x1 - x2)/(exp(a (x1 - x2)(t + C1)) + 1)", "any", "accel", (
                _Compare("r", lambda s: r_accel(s.x, s.model, s.r, s.t, printed=True),
                         lambda s: r_accel(s.x, s.model, s.r, s.t),
                         "acceleration from r0 = 0.2 r_inf at t0 = 0.5 s: eq. 10 as printed "
                         "(r(t0) != r0) vs corrected"),)),
    Erratum("13-15/A9", "13-15, A9, 23, 25", "cruise at r1* = root of a r^2 + b r + c1 "
            "(the terminal rate): t1*, psi1* infinite",
            "cruise at a rate limit r1* < r_inf", "any", "reach", (
                _Compare("duration", lambda s: t1_star(s.model, cruise_rate(s.model,
                                                                            printed=True)),
                         lambda s: t1_star(s.model, s.r1),
                         "time to reach the cruise rate from rest (eq. 23): printed r1* = r_inf "
                         "(never reached: inf), corrected r1 = 0.9 r_inf",
                         _arc_to(lambda m: cruise_rate(m, printed=True))),
                _Compare("distance", lambda s: psi1_star(s.model, cruise_rate(s.model,
                                                                              printed=True)),
                         lambda s: psi1_star(s.model, s.r1),
                         "psi1* from rest (eq. 25): printed r1* = r_inf (inf), corrected "
                         "r1 = 0.9 r_inf", _arc_to(lambda m: cruise_rate(m, printed=True))))),
    Erratum("cruise-torque", "Section 3 (text), Figure 2a",
            "cruise torque 0 (the periods' torques listed as 'T_max, T_min, 0')",
            "holding torque -alpha (a r1*^2 + b r1*); order T_max, hold, T_min", "any",
            "cruise", (
                _Compare("r", lambda s: r_under_cruise_torque(s.x, s.model, s.r1, s.t,
                                                              printed=True),
                         lambda s: r_under_cruise_torque(s.x, s.model, s.r1, s.t),
                         "rate from r1* = 0.9 r_inf at t1* under the cruise torque: printed "
                         "torque 0 (A16 with c = 0: r decays), corrected holding torque "
                         "(r = r1*, eq. 13)",
                         lambda s: Reference(s.t, s.psi, s.r1, u_cruise(s.model, s.r1,
                                                                        printed=True))),)),
    Erratum("A11", "A11", "C5 = psi1* - r1* t", "C5 = psi1* - r1* t1*", "any", "cruise", (
        _Compare("psi", lambda s: psi_cruise(s.x, s.r1, s.psi, s.t, printed=True),
                 lambda s: psi_cruise(s.x, s.r1, s.psi, s.t),
                 "cruise heading (eq. 14): printed C5 freezes psi at psi1*"),)),
    Erratum("A12", "A12", "u1, u2", "x1, x2 (labels; with u1 = r1* the log is ln 0, see 13)"),
    Erratum("16", "16", "r = (s1 - s2)/(exp(a (s1 - s2)(t + C3)) - 1) + s2; 'dpsi_d2/dt'",
            "A16: r = (s2 - s1)/(exp(a (s1 - s2)(t + C3)) - 1) + s2; dpsi_d3/dt", "D2>=0",
            "brake", (
                _Compare("r", lambda s: r_decel(s.x, s.model, s.r1, s.t, printed=True),
                         lambda s: r_decel(s.x, s.model, s.r1, s.t),
                         "braking from 0.8 r_inf to rest (Delta2 >= 0): eq. 16 vs A16"),)),
    Erratum("A17", "A17", "C3 = ln((r1* - s1 - 1)/(r1* - s2))/(a (s1 - s2)) - t2",
            "C3 = ln((r1* - s1)/(r1* - s2))/(a (s1 - s2)) - t2", "D2>=0", "brake", (
                _Compare("r", lambda s: r_decel(s.x, s.model, s.r1, s.t, c3=c3_constant(
                    s.model, s.r1, s.t, printed=True)),
                         lambda s: r_decel(s.x, s.model, s.r1, s.t),
                         "A16 (corrected) evaluated with the printed and the corrected C3"),)),
    Erratum("18/A20", "18, A20", "r' = -a (s2 - s1)^2 G/(G - 1)^2 (positive while braking)",
            "r' = a (s2 - s1)^2 G/(G - 1)^2", "D2>=0", "brake", (
                _Compare("rdot", lambda s: rdot_decel(s.x, s.model, s.r1, s.t, printed=True),
                         lambda s: rdot_decel(s.x, s.model, s.r1, s.t),
                         "yaw acceleration of the braking (Delta2 >= 0)"),)),
    Erratum("3.3", "Section 3.3", "only the Delta2 >= 0 case (A.3.1)",
            "A.3.2 (corrected) when Delta2 < 0, the paper's own vehicle (|u_min| > alpha b^2/"
            "(4|a|) = 24.70 N m)", "D2<0", "brake", (
                _Compare("r", _section33_printed, lambda s: r_decel_tan(s.x, s.model, s.r1, s.t),
                         "Section 3.3 prints only A.3.1 (Delta2 >= 0); for Delta2 < 0 its "
                         "real forms are undefined (NaN: A15's roots are complex) and A.3.2 "
                         "(corrected) applies"),)),
    Erratum("A22-A23", "A22, A23", "r = (-2a/sqrt(-D2)) tan(-(sqrt(-D2)/2)(t + C3)) - b/(2a); "
            "C3 = -(2/sqrt(-D2)) atan(-sqrt(-D2)(r1* + b/(2a))/(2a)) - t2",
            "r = sqrt(-D2/(4a^2)) tan(-(sqrt(-D2)/2)(t + C3)) - b/(2a); "
            "C3 = -(2/sqrt(-D2)) atan(-2a (r1* + b/(2a))/sqrt(-D2)) - t2", "D2<0", "brake", (
                _Compare("r", lambda s: r_decel_tan(s.x, s.model, s.r1, s.t, printed=True),
                         lambda s: r_decel_tan(s.x, s.model, s.r1, s.t),
                         "braking from 0.8 r_inf to rest (Delta2 < 0)"),)),
    Erratum("A24-A25", "A24, A25", "psi = -(4a/D2) ln|cos(...)| - (b/(2a)) t + C4",
            "psi = -(1/a) ln|cos(...)| - (b/(2a)) t + C4", "D2<0", "brake", (
                _Compare("psi", lambda s: psi_decel_tan(s.x, s.model, s.psi, s.r1, s.t,
                                                        printed=True),
                         lambda s: psi_decel_tan(s.x, s.model, s.psi, s.r1, s.t),
                         "heading of the braking (Delta2 < 0), C3 corrected in both"),)),
    Erratum("A26", "A26", "r' = a (1 + tan^2(-(sqrt(-D2)/2)(t + C3)))^2",
            "r' = (-D2/(4a)) (1 + tan^2(-(sqrt(-D2)/2)(t + C3)))", "D2<0", "brake", (
                _Compare("rdot", lambda s: rdot_decel_tan(s.x, s.model, s.r1, s.t,
                                                          printed=True),
                         lambda s: rdot_decel_tan(s.x, s.model, s.r1, s.t),
                         "yaw acceleration of the braking (Delta2 < 0), C3 corrected in "
                         "both"),)),
    Erratum("27-30,33", "27-30, 33", "real logs of the A.3.1 roots (undefined when D2 < 0)",
            "t3 - t2 = (2/sqrt(-D2)) (atan y1 - atan y3), dpsi3* = -(1/(2a)) ln((1 + y1^2)/"
            "(1 + y3^2)) - (b/(2a))(t3 - t2), y = -2a (r + b/(2a))/sqrt(-D2)", "D2<0",
            "brake_to", (
                _Compare("duration",
                         lambda s: decel_time(s.model, s.r1, s.r3, printed=True),
                         lambda s: decel_time(s.model, s.r1, s.r3),
                         "braking time from r1 = 0.8 r_inf to r3 = 0.1 rad/s: eq. 33's last "
                         "term (real logs, NaN) vs the atan form"),
                _Compare("distance",
                         lambda s: dpsi3_star(s.model, s.r1, s.r3, printed=True),
                         lambda s: dpsi3_star(s.model, s.r1, s.r3),
                         "dpsi3* from r1 = 0.8 r_inf to r3 = 0.1 rad/s: eq. 30 (real logs, "
                         "NaN) vs the atan/log form"))),
    Erratum("long-move", "Section 3.4", "psi3 - psi0 > psi1* + dpsi3*",
            "psi3 - psi1* > dpsi3* (psi1* is absolute)", "any", "long", (
                _Compare("threshold",
                         lambda s: long_move_threshold(s.psi, _p1(s), _d3(s), printed=True),
                         lambda s: long_move_threshold(s.psi, _p1(s), _d3(s)),
                         "the target psi3 beyond which the test says 'long' (psi0 = -1 rad, "
                         "r1 = 0.9 r_inf): printed psi0 + psi1* + dpsi3*, corrected "
                         "psi1* + dpsi3*; the truth is psi0 + D(r1)"),
                _Compare("long_move", lambda s: _verdicts(s, True),
                         lambda s: _verdicts(s, False),
                         "the test's verdict (1 = long move) for 60 targets psi3"))),
    Erratum("B/A27", "A27", "Delta3 = b^2 + 4 a c1", "Delta3 = b^2 + 4 a c2", "D4>=0",
            "accel_b", (
                _Compare("r", lambda s: r_accel_b(s.x, s.model, printed_delta3=True),
                         lambda s: r_accel(s.x, s.model, 0.0, 0.0, domain=-1),
                         "negative-domain acceleration from rest (A4 with a -> -a) with the "
                         "printed Delta3 = b^2 + 4 a c1 and the corrected b^2 + 4 a c2"),)),
    Erratum("B-quadratic", "A28, B.3 (A30)", "a (r - x1)(r - x2), the quadratic of r > 0",
            "-a r^2 + b r + c for r < 0 (eq. 8's minus sign): Appendix A with a -> -a", "any",
            "accel_b", (
                _Compare("r", lambda s: r_accel_b(s.x, s.model, printed_quadratic=True),
                         lambda s: r_accel(s.x, s.model, 0.0, 0.0, domain=-1),
                         "negative-domain acceleration from rest: A28's a (r - x1)(r - x2) "
                         "(the quadratic of r > 0) vs -a r^2 + b r + c2"),)),
    Erratum("A31", "A31", "(1/a) int dr/((r - s1) + (r - s2))",
            "(1/(-a)) int dr/((r + b/(2(-a)))^2 - D4/(4a^2)), as A21 with a -> -a", "D4<0",
            "brake_b", (
                _Compare("r", lambda s: r_decel_a31(s.x, s.model, s.r1, s.t),
                         lambda s: r_decel_tan(s.x, s.model, s.r1, s.t, domain=-1),
                         "negative-domain braking (Delta4 < 0): the literal A31 integral vs "
                         "the corrected A22 with a -> -a"),)),
    Erratum("Section 5", "Section 5", "'N_r = -0.00136 (rho L^5/2)'",
            "that is N_rdot; N_r is per unit surge speed and no speed or heading change is "
            "given"),
)
"""Every erratum of the paper, in the paper's order (``docs/errata.md``)."""
