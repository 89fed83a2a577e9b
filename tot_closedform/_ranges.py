"""Validation of a plan request and the supported numeric ranges of the planner
(``docs/planner.md``, "Supported ranges"): :func:`validate_request` for :func:`plan`,
:func:`check_many` and :func:`as_float_array` for :func:`plan_many`.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidParameterError, OutOfRangeError, UnreachableStateError, check_finite
from .model import YawModel

HEADING_MAX = 1e50
"""Largest supported ``|psi0|``, ``|psi3|`` (rad), ``docs/planner.md`` "Supported ranges"."""
RATE_MAX = 1e50
"""Largest supported ``|r0|`` (rad/s)."""
RATE_LIMIT_MIN = 1e-50
"""Smallest supported rate limit ``r_max`` (rad/s)."""

_OUT_OF_RANGE = "the range the closed-form planner supports in double precision " \
                "(docs/planner.md)"


def validate_request(model: YawModel, psi0: float, psi3: float, r0: float, r3: float,
                     r_max: float | None, *, any_r0: bool = False
                     ) -> tuple[float, float, float, float, float | None]:
    """Check a manoeuvre request; return it as floats (``r_max = inf`` becomes ``None``).

    Parameters
    ----------
    model : YawModel
        The yaw model.
    psi0, psi3 : float
        Start and target headings (rad), ``|psi| <= HEADING_MAX``.
    r0, r3 : float
        Start and target yaw rates (rad/s).
    r_max : float or None
        Yaw-rate limit (rad/s), ``>= RATE_LIMIT_MIN``; ``None`` or ``inf`` for none.
    any_r0 : bool, optional
        ``True`` (what :func:`plan` does): any start rate with ``|r0| <= RATE_MAX``, also at
        or beyond a terminal rate or beyond ``r_max`` (a measured state;
        ``docs/structure.md``). ``False`` (the default, what the numeric formulations
        support): ``r0`` obeys the same bounds as ``r3``.

    Raises
    ------
    InvalidParameterError
        ``model`` is not a :class:`YawModel`, a number is not a finite real number,
        ``r_max <= 0``.
    OutOfRangeError
        A heading, ``|r0|`` or ``r_max`` outside the supported range (``docs/planner.md``).
    UnreachableStateError
        ``r3`` (and, unless ``any_r0``, ``r0``) not strictly between the terminal rates under
        ``u_min`` and ``u_max`` (no torque can hold it), or beyond ``r_max``.
    """
    if not isinstance(model, YawModel):
        raise InvalidParameterError("model", model, "a tot_closedform.YawModel")
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    r0 = check_finite("r0", r0)
    r3 = check_finite("r3", r3)
    for name, v in (("psi0", psi0), ("psi3", psi3)):
        if not abs(v) <= HEADING_MAX:
            raise OutOfRangeError(name, v, f"|{name}| <= {HEADING_MAX:g} rad", _OUT_OF_RANGE)
    if not abs(r0) <= RATE_MAX:
        raise OutOfRangeError("r0", r0, f"|r0| <= {RATE_MAX:g} rad/s", _OUT_OF_RANGE)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    if r_max is not None:
        if isinstance(r_max, bool | complex | str | bytes):
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s")
        try:
            rm = float(r_max)
        except (TypeError, ValueError):
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s") from None
        if not rm > 0.0:  # also NaN
            raise InvalidParameterError("r_max", r_max, "None or a number > 0 rad/s")
        if rm < RATE_LIMIT_MIN:
            raise OutOfRangeError("r_max", rm, f">= {RATE_LIMIT_MIN:g} rad/s (or None)",
                                  _OUT_OF_RANGE)
        r_max = None if math.isinf(rm) else rm
    for name, r in ((("r3", r3),) if any_r0 else (("r0", r0), ("r3", r3))):
        if not lo < r < hi:
            raise UnreachableStateError(
                name, r, f"strictly between the terminal rates ({lo:.12g}, {hi:.12g}) rad/s",
                "no torque in [u_min, u_max] can reach or hold it" if name == "r3" else
                "the numeric formulations start inside the terminal rates; "
                "tot_closedform.plan() plans from any measured start rate")
        if r_max is not None and abs(r) > r_max:
            raise UnreachableStateError(
                name, r, f"within +-r_max = {r_max!r} rad/s",
                "" if name == "r3" else "the numeric formulations start within the rate "
                "limit; tot_closedform.plan() plans from any measured start rate")
    return psi0, psi3, r0, r3, r_max


def as_float_array(name: str, v) -> np.ndarray:
    """``v`` as a float array; complex, boolean and non-numeric input raise like :func:`plan`."""
    arr = np.asarray(v)
    if arr.dtype.kind not in "iuf":
        if arr.dtype.kind == "O":
            try:
                arr = arr.astype(float)
            except OverflowError:
                raise OutOfRangeError(name, v, "real numbers of magnitude below 1.8e308",
                                      _OUT_OF_RANGE) from None
            except (TypeError, ValueError):
                raise InvalidParameterError(name, v, "real numbers (an array of floats)") \
                    from None
        else:
            raise InvalidParameterError(name, v, "real numbers (an array of floats)",
                                        f"got an array of dtype {arr.dtype}")
    return arr


def check_many(model, dpsi, r0, r3, rm, no_limit):
    """:func:`validate_request` (``any_r0``) over arrays, naming the first bad element."""
    for name, v, lim, unit in (("dpsi", dpsi, 2.0 * HEADING_MAX, "rad"),
                               ("r0", r0, RATE_MAX, "rad/s")):
        bad = ~(np.abs(v) <= lim)  # (also NaN and inf)
        if bad.any():
            i = int(np.argmax(bad))
            if not np.isfinite(v[i]):
                raise InvalidParameterError(f"{name}[{i}]", float(v[i]),
                                            "a finite real number")
            raise OutOfRangeError(f"{name}[{i}]", float(v[i]), f"|{name}| <= {lim:g} {unit}",
                                  _OUT_OF_RANGE)
    if not no_limit:
        bad = ~(rm >= RATE_LIMIT_MIN)  # (also NaN)
        if bad.any():
            i = int(np.argmax(bad))
            if not rm[i] > 0.0:
                raise InvalidParameterError(f"r_max[{i}]", float(rm[i]),
                                            "> 0 rad/s (inf for no limit)")
            raise OutOfRangeError(f"r_max[{i}]", float(rm[i]),
                                  f">= {RATE_LIMIT_MIN:g} rad/s (inf for no limit)",
                                  _OUT_OF_RANGE)
    lo, hi = model.terminal_rate_min, model.terminal_rate_max
    bad = ~((lo < r3) & (r3 < hi))  # (also NaN; inf where the terminal rates are finite)
    if not math.isfinite(hi):
        bad |= ~np.isfinite(r3)
    if bad.any():
        i = int(np.argmax(bad))
        if not np.isfinite(r3[i]):
            raise InvalidParameterError(f"r3[{i}]", float(r3[i]), "a finite real number")
        raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                    f"strictly between the terminal rates ({lo:.12g}, "
                                    f"{hi:.12g}) rad/s")
    if not no_limit:
        bad = np.abs(r3) > rm
        if bad.any():
            i = int(np.argmax(bad))
            raise UnreachableStateError(f"r3[{i}]", float(r3[i]),
                                        f"within +-r_max = {float(rm[i])!r} rad/s")
