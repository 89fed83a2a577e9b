"""Every exception the tot suite raises, in one module.

Bad input raises a subclass of :class:`ValueError` that names the parameter, its value and the
allowed range (and the file, when the value came from one), so a caller can catch
``ValueError`` or the precise class. A computation that cannot deliver a correct answer raises
a :class:`RuntimeError` subclass (or, for a diverging simulation, :class:`FloatingPointError`):
never a silent wrong result, never NaN or inf in a returned object.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "ActuatorLimitError",
    "ActuatorLimitWarning",
    "ConvergenceError",
    "DivergenceError",
    "InvalidFileError",
    "InvalidParameterError",
    "OutOfRangeError",
    "ShortMoveError",
    "UnreachableStateError",
    "POINTS_MAX",
    "check_count",
    "check_finite",
    "check_positive",
    "check_points",
    "check_times",
]

#: Most time points (samples, integration steps, recorded points) one call computes: 1e7, about
#: 80 MB per recorded signal. Beyond it a call is refused (OutOfRangeError) before it allocates,
#: instead of failing with MemoryError or swapping (a longer horizon needs a larger step).
POINTS_MAX = 10_000_000


class InvalidParameterError(ValueError):
    """A parameter is NaN, infinite, of the wrong sign or outside its allowed range.

    Parameters
    ----------
    name : str
        The parameter's name as the caller spelled it (a file key for values read from files).
    value : Any
        The offending value.
    allowed : str
        The allowed range, in words or interval notation.
    detail : str, optional
        Why, when the range alone does not say it.
    source : str, optional
        The file (or other source) the value came from; the message starts with it.

    Attributes
    ----------
    name, value, allowed, detail, source
        As given.
    """

    def __init__(self, name: str, value: Any, allowed: str, detail: str = "",
                 source: str | None = None) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        self.detail = detail
        self.source = None if source is None else str(source)
        msg = f"{name} = {_short_repr(value)} is not allowed: must be {allowed}"
        if detail:
            msg += f" ({detail})"
        if self.source:
            msg = f"{self.source}: {msg}"
        super().__init__(msg)


def _plain(value: Any) -> Any:
    """A NumPy scalar as its Python number (``item()``), tuples and lists element-wise;
    anything else unchanged."""
    if isinstance(value, tuple | list):
        return type(value)(_plain(v) for v in value)
    return value.item() if isinstance(value, np.generic) else value


def _short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)``, shortened in the middle beyond ``limit`` characters (a 400-digit
    integer, a long array). A NumPy scalar is shown as the plain Python number it holds
    (``-0.285``, not ``np.float64(-0.285)``), also inside a tuple or list."""
    r = repr(_plain(value))
    return r if len(r) <= limit else f"{r[: limit // 2]}...{r[-limit // 4:]} ({len(r)} chars)"


class UnreachableStateError(InvalidParameterError):
    """A requested yaw rate cannot be reached or held (beyond a terminal rate or ``r_max``)."""


class OutOfRangeError(InvalidParameterError):
    """A finite, physically valid number outside the range the closed form supports in double
    precision (``docs/planner.md``, "Supported ranges"): a model coefficient, a heading or a
    rate so large or so small that the planner's intermediate quantities would overflow or
    underflow. ``allowed`` states the supported range."""


class InvalidFileError(InvalidParameterError):
    """A file (vehicle TOML, manoeuvre log) is malformed: a missing, unknown or mistyped key,
    or a bad row. ``name`` is the key, column or row, ``source`` the file.

    Parameters
    ----------
    name, value, allowed, detail, source
        As :class:`InvalidParameterError`.
    message : str, optional
        The message instead of ``"name = value is not allowed: must be allowed"`` (for a
        missing key, which has no value); still prefixed with ``source``.
    """

    def __init__(self, name: str, value: Any, allowed: str, detail: str = "",
                 source: str | None = None, *, message: str | None = None) -> None:
        super().__init__(name, value, allowed, detail, source)
        if message is not None:
            msg = f"{self.source}: {message}" if self.source else message
            self.args = (msg,)


class ShortMoveError(InvalidParameterError):
    """The move is too short for the paper's three-period construction (a "short move").

    The corrected long-move test (``docs/errata.md``, erratum to Section 3.4) is
    ``psi3 - psi1* > dpsi3*`` (for a negative move ``psi3 - psi1* < dpsi3*``); when it fails,
    the cruise of eq. 32 would have a negative duration and, as the paper prescribes, the move
    must be solved numerically (``tot_numeric``) or by the exact planner without a cruise.

    Attributes
    ----------
    psi0, psi3 : float
        Start and target headings (rad).
    psi1_star : float
        Heading at the end of the acceleration, eq. 25 (rad, absolute).
    dpsi1_star : float
        ``psi1* - psi0``: heading change of the acceleration to ``r1`` (rad, signed).
    dpsi3_star : float
        Heading change of the braking from ``r1`` to ``r3``, eq. 30 (rad, signed).
    critical_distance : float
        ``|dpsi1* + dpsi3*|``: the shortest ``|psi3 - psi0|`` that is a long move (rad).
    r1 : float
        Cruise rate (rad/s, signed).
    """

    def __init__(self, psi0: float, psi3: float, psi1_star: float, dpsi3_star: float,
                 r1: float) -> None:
        self.psi0 = psi0
        self.psi3 = psi3
        self.psi1_star = psi1_star
        self.dpsi1_star = psi1_star - psi0
        self.dpsi3_star = dpsi3_star
        self.critical_distance = abs(self.dpsi1_star + dpsi3_star)
        self.r1 = r1
        op = ">" if r1 >= 0.0 else "<"
        super().__init__(
            "psi3", psi3,
            f"a long move, psi3 - psi1* {op} dpsi3* (here {psi3 - psi1_star:.12g} vs "
            f"{dpsi3_star:.12g} rad), i.e. |psi3 - psi0| > D(r1) = "
            f"{self.critical_distance:.12g} rad for the cruise rate r1 = {r1:.12g} rad/s",
            detail=f"short move: |psi3 - psi0| = {abs(psi3 - psi0):.12g} rad; "
                   f"psi1* = {psi1_star:.12g} rad, dpsi1* = {self.dpsi1_star:.12g} rad, "
                   f"dpsi3* = {dpsi3_star:.12g} rad. As the paper prescribes, solve it "
                   "numerically (tot_numeric), or exactly with tot_closedform.plan",
        )


class ConvergenceError(RuntimeError):
    """An iteration failed to converge: a bug to report, never a silent wrong result."""


class DivergenceError(FloatingPointError):
    """A simulation's state became non-finite (the closed loop or the plant diverged)."""


class ActuatorLimitWarning(UserWarning):
    """A controller gain asks for more input than the actuator can give (``tot_control``'s
    gain helpers; the reaching condition then holds only where the command is not clipped)."""


class ActuatorLimitError(InvalidParameterError):
    """A controller gain exceeds what the actuator can give, and the caller asked for an error
    (``on_excess="raise"`` in ``tot_control``'s gain helpers)."""


def check_finite(name: str, value: Any, source: str | None = None) -> float:
    """Return ``float(value)`` or raise :class:`InvalidParameterError` if it is not a finite
    real number (booleans, complex numbers and text are refused too: ``"1.0"`` is a string,
    not a number), :class:`OutOfRangeError` if it is too large for a float (an integer beyond
    1.8e308)."""
    if isinstance(value, bool | complex | str | bytes | bytearray):
        raise InvalidParameterError(name, value, "a finite real number", source=source)
    try:
        v = float(value)
    except OverflowError:
        raise OutOfRangeError(name, value, "a real number of magnitude below 1.8e308 (a "
                              "float)", source=source) from None
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, "a finite real number",
                                    source=source) from None
    if not math.isfinite(v):
        raise InvalidParameterError(name, value, "a finite real number", source=source)
    return v


def check_count(name: str, value: Any, minimum: int = 1, maximum: int | None = None,
                source: str | None = None) -> int:
    """Return ``int(value)`` or raise :class:`InvalidParameterError` unless it is an integer
    (an ``int`` or an integral float; booleans and text are refused) in
    ``[minimum, maximum]``."""
    v: int | None = None
    if not isinstance(value, bool | str | bytes | bytearray | complex):
        try:
            v = int(value)
        except (TypeError, ValueError, OverflowError):
            v = None
    what = (f"an integer >= {minimum}" if maximum is None
            else f"an integer in [{minimum}, {maximum:g}]")
    if v is None or v != value:
        raise InvalidParameterError(name, value, what, source=source)
    if v < minimum or (maximum is not None and v > maximum):
        err = OutOfRangeError if v > minimum else InvalidParameterError
        raise err(name, value, what, source=source)
    return v


def check_points(name: str, value: Any, points: float, what: str) -> None:
    """Raise :class:`OutOfRangeError` naming ``name`` (its ``value``) when a call would compute
    ``points`` time points, more than :data:`POINTS_MAX`; ``what`` says how they arise (e.g.
    ``"t_end/dt steps"``)."""
    if not points <= POINTS_MAX:
        raise OutOfRangeError(name, value, f"at most {POINTS_MAX:g} {what} (here {points:.3g})",
                              "a longer horizon needs a larger step, or pieces")


def check_positive(name: str, value: Any, unit: str = "", *, strict: bool = True,
                   source: str | None = None) -> float:
    """:func:`check_finite`, and ``> 0`` (``strict``) or ``>= 0``; ``unit`` goes into the
    message (e.g. ``"s"``)."""
    v = check_finite(name, value, source=source)
    if v < 0.0 or (strict and v == 0.0):
        bound = "> 0" if strict else ">= 0"
        raise InvalidParameterError(name, value, f"{bound} {unit}".rstrip(), source=source)
    return v


def check_times(t: Any, name: str = "t") -> np.ndarray:
    """Query time(s) of a trajectory's ``at(t)`` as a float array (the shape of ``t``), or
    :class:`InvalidParameterError` for a NaN or infinite time (or one that is not a real
    number): a reference is never evaluated to a silent number there (``docs/api.md``)."""
    if isinstance(t, bool | complex | str | bytes | bytearray):  # "0.5" is text, not a time
        raise InvalidParameterError(name, t, "finite real time(s) (s)")
    tt = np.asarray(t)
    if tt.dtype.kind not in "iuf":  # text, booleans, objects: not times
        raise InvalidParameterError(name, t, "finite real time(s) (s)")
    tt = tt.astype(float, copy=False)
    if not np.isfinite(tt).all():
        bad = tt if tt.ndim == 0 else tt.ravel()[np.argmin(np.isfinite(tt.ravel()))]
        raise InvalidParameterError(name, float(bad), "finite time(s) (s)")
    return tt
