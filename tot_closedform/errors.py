"""Exceptions raised by the tot suite.

Every bad input raises a subclass of :class:`ValueError` that names the parameter, its value
and the allowed range, so a caller can catch ``ValueError`` or the precise class.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "InvalidParameterError",
    "UnreachableStateError",
    "check_finite",
]


class InvalidParameterError(ValueError):
    """A parameter is NaN, infinite, of the wrong sign or outside its allowed range.

    Attributes
    ----------
    name : str
        The parameter's name as the caller spelled it.
    value : Any
        The offending value.
    allowed : str
        The allowed range, in words or interval notation.
    """

    def __init__(self, name: str, value: Any, allowed: str, detail: str = "") -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        msg = f"{name} = {value!r} is not allowed: must be {allowed}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class UnreachableStateError(InvalidParameterError):
    """A requested yaw rate cannot be reached or held (at or beyond a terminal rate or r_max)."""


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise :class:`InvalidParameterError` if it is not finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, "a finite real number") from None
    if not math.isfinite(v):
        raise InvalidParameterError(name, value, "a finite real number")
    return v
