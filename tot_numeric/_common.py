"""Shared pieces of the numeric solvers: input checks, collocation coefficients, Ipopt options
(and their validation), and access to the closed-form planner of :mod:`tot_closedform`
(optional at run time)."""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.planner import validate_request as validate_plan_request

__all__ = [
    "BoundaryConditions",
    "IPOPT_DEFAULTS",
    "collocation_coefficients",
    "get_plan",
    "ipopt_converged",
    "scaled_dual_infeasibility",
    "validate_ipopt_options",
    "validate_request",
]

#: Ipopt options used unless overridden: silent, tight tolerances (the multiphase target is a
#: relative arrival-time error of 1e-8, ``docs/numeric.md``).
IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-12,
    "constr_viol_tol": 1e-11,
    "acceptable_tol": 1e-9,
    "acceptable_constr_viol_tol": 1e-9,
    "max_iter": 200,
    "mu_strategy": "adaptive",
}

_CONVERGED = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


def ipopt_converged(status: str) -> bool:
    """True for Ipopt's two converged return statuses."""
    return status in _CONVERGED


def scaled_dual_infeasibility(stats: dict[str, Any], sol: dict[str, Any]) -> float:
    """Ipopt's dual infeasibility at its last iterate, scaled as Ipopt scales it in its own
    optimality error: divided by ``s_d = max(s_max, mean |multiplier|) / s_max`` with
    ``s_max = 100`` (the multipliers of a slow vehicle's constraints are large, and with them
    the unscaled value). ``inf`` when Ipopt did not report it."""
    try:
        inf_du = float(stats["iterations"]["inf_du"][-1])
    except (KeyError, IndexError, TypeError):
        return math.inf
    lam = np.concatenate([np.abs(np.asarray(sol["lam_g"], dtype=float).ravel()),
                          np.abs(np.asarray(sol["lam_x"], dtype=float).ravel())])
    s_d = max(100.0, float(lam.sum()) / max(lam.size, 1)) / 100.0
    return inf_du / s_d


def get_plan() -> Callable[..., Any] | None:
    """``tot_closedform.plan`` if it can be imported, else ``None`` (the numeric solver then
    searches over the torque orders on its own)."""
    try:
        from tot_closedform import plan
    except ImportError:  # pragma: no cover - only while the planner is missing
        return None
    return plan


class BoundaryConditions:
    """Validated request: boundary conditions (rad, rad/s), rate limit and slew limit."""

    __slots__ = ("psi0", "psi3", "r0", "r3", "r_max", "u_rate_max")

    def __init__(self, psi0: float, psi3: float, r0: float, r3: float,
                 r_max: float | None, u_rate_max: float | None) -> None:
        self.psi0 = psi0
        self.psi3 = psi3
        self.r0 = r0
        self.r3 = r3
        self.r_max = r_max
        self.u_rate_max = u_rate_max

    @property
    def r_max_value(self) -> float:
        """``r_max`` or ``inf``."""
        return math.inf if self.r_max is None else self.r_max


def validate_request(model: Any, psi0: float, psi3: float, r0: float, r3: float,
                     r_max: float | None, u_rate_max: float | None = None) -> BoundaryConditions:
    """Check a request before any solve and raise on bad input.

    Raises
    ------
    InvalidParameterError
        ``model`` is not a :class:`~tot_closedform.model.YawModel`, a number is not finite,
        ``r_max <= 0`` or ``u_rate_max <= 0``.
    UnreachableStateError
        ``r0`` or ``r3`` is not strictly between the terminal rates under ``u_min`` and
        ``u_max`` (no trajectory can start or end there, ``docs/structure.md``), or exceeds
        ``r_max``.
    """
    psi0, psi3, r0, r3, r_max = validate_plan_request(model, psi0, psi3, r0, r3, r_max)
    if u_rate_max is not None:
        try:
            ur = float(u_rate_max)
        except (TypeError, ValueError):
            raise InvalidParameterError("u_rate_max", u_rate_max,
                                        "None or a number > 0 N m/s") from None
        if math.isnan(ur) or not ur > 0.0:
            raise InvalidParameterError("u_rate_max", u_rate_max, "None or a number > 0 N m/s")
        u_rate_max = None if math.isinf(ur) else ur
    return BoundaryConditions(psi0, psi3, r0, r3, r_max, u_rate_max)


@lru_cache(maxsize=32)
def collocation_coefficients(degree: int, scheme: str) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray, np.ndarray]:
    """Lagrange collocation data on the unit interval.

    Returns
    -------
    tau : (d+1,) array
        ``0`` followed by the ``d`` collocation points (Radau IIA or Gauss-Legendre).
    C : (d+1, d+1) array
        ``C[j, k]``: derivative of basis polynomial ``j`` at point ``k``.
    D : (d+1,) array
        Basis values at ``tau = 1`` (continuity).
    B : (d+1,) array
        Quadrature weights (integral of each basis polynomial over [0, 1]).
    """
    if scheme not in ("radau", "legendre"):
        raise InvalidParameterError("scheme", scheme, "'radau' or 'legendre'")
    if int(degree) != degree or not 1 <= degree <= 9:
        raise InvalidParameterError("degree", degree, "an integer in 1..9")
    d = int(degree)
    tau = np.append(0.0, ca.collocation_points(d, scheme))
    C = np.zeros((d + 1, d + 1))
    D = np.zeros(d + 1)
    B = np.zeros(d + 1)
    for j in range(d + 1):
        p = np.poly1d([1.0])
        for k in range(d + 1):
            if k != j:
                p *= np.poly1d([1.0, -tau[k]]) / (tau[j] - tau[k])
        D[j] = p(1.0)
        dp = np.polyder(p)
        for k in range(d + 1):
            C[j, k] = dp(tau[k])
        B[j] = np.polyint(p)(1.0)
    return tau, C, D, B


def merge_ipopt_options(user: dict[str, Any] | None) -> dict[str, Any]:
    """Ipopt defaults updated with the caller's options (keys with or without ``ipopt.``;
    check them first with :func:`validate_ipopt_options`)."""
    opts = dict(IPOPT_DEFAULTS)
    given = {(k[6:] if k.startswith("ipopt.") else k): v for k, v in (user or {}).items()}
    opts.update(given)
    opts["_user"] = given  # kept so that warm-start presets cannot override the caller
    return opts


# ---------------------------------------------------------------------- Ipopt option checks
_VALID_OPTION_SETS: set[tuple[tuple[str, str], ...]] = set()


@contextlib.contextmanager
def _captured_stdout() -> Iterator[dict[str, str]]:
    """Capture what is printed during the block, both at the file-descriptor level (Ipopt's
    C++ output) and through Python's ``sys.stdout`` (where CasADi may route it); the yielded
    dict gets the text as ``"text"`` at the exit."""
    out = {"text": ""}
    py = io.StringIO()
    with tempfile.TemporaryFile(mode="w+b") as tmp, contextlib.redirect_stdout(py):
        try:
            saved = os.dup(1)
        except OSError:  # pragma: no cover - no fd 1 (embedded interpreter)
            saved = None
        if saved is not None:
            os.dup2(tmp.fileno(), 1)
        try:
            yield out
        finally:
            with contextlib.suppress(Exception):  # flush C stdio before switching back
                ctypes.CDLL(None).fflush(None)
            if saved is not None:
                os.dup2(saved, 1)
                os.close(saved)
            tmp.seek(0)
            out["text"] = tmp.read().decode("utf-8", "replace") + py.getvalue()


def _probe(options: dict[str, Any]) -> tuple[str | None, str]:
    """Build and run a one-variable Ipopt problem with ``options``; ``(error or None, what
    Ipopt printed)``. ``error`` is CasADi's message, or ``"Invalid_Option"`` when Ipopt
    accepted the options at build time but refused them at the solve (e.g. an unavailable
    linear solver)."""
    x = ca.SX.sym("x")
    error: str | None = None
    with _captured_stdout() as printed:
        try:
            solver = ca.nlpsol("ipopt_option_probe", "ipopt", {"x": x, "f": (x - 1.0) ** 2},
                               {"ipopt": options, "print_time": False, "error_on_fail": False})
            solver(x0=0.0)
            if solver.stats().get("return_status") == "Invalid_Option":
                error = "Invalid_Option"
        except RuntimeError as exc:
            error = str(exc)
    return error, printed["text"]


def _allowed_from_ipopt(name: str, printed: str) -> str:
    """The allowed values of option ``name`` from Ipopt's own documentation text."""
    m = re.search(r"###\s*" + re.escape(name) + r"\s*\(([^)]*)\)\s*###(.*?)(?:\n\s*\n|\Z)",
                  printed, re.S)
    if not m:
        return "a value of the type and range Ipopt expects for this option"
    kind, body = m.group(1).strip(), m.group(2)
    rng = re.search(r"^\s*(\S+\s*<=?\s*\(.*?\)\s*<=?\s*\S+)\s*$", body, re.M)
    if rng:
        return f"{kind.lower()} in {rng.group(1)} (default in parentheses)"
    settings = re.findall(r"^\t(\S+)(?: \(|$)", body, re.M)
    if settings:
        return f"one of {', '.join(settings)}"
    return f"a valid {kind.lower()}"


def validate_ipopt_options(user: dict[str, Any] | None) -> dict[str, Any]:
    """Check the caller's Ipopt options before any NLP is built; return them as given.

    Every option set is tried once on a one-variable problem (with Ipopt's output captured);
    when Ipopt or CasADi refuses it, each option is tried on its own to name the culprit.

    Raises
    ------
    InvalidParameterError
        ``ipopt_options`` is not a dict with string keys, names an option Ipopt does not have,
        or gives one a value of the wrong type or out of its range (the message names the
        option, the value and Ipopt's allowed range).
    """
    if user is None:
        return {}
    if not isinstance(user, dict):
        raise InvalidParameterError("ipopt_options", user, "None or a dict of Ipopt options")
    for key in user:
        if not isinstance(key, str) or not key or key.startswith("_"):
            raise InvalidParameterError("ipopt_options", user,
                                        "a dict whose keys are Ipopt option names",
                                        f"bad key {key!r}")
    given = {(k[6:] if k.startswith("ipopt.") else k): v for k, v in user.items()}
    frozen = tuple(sorted((k, repr(v)) for k, v in given.items()))
    if not given or frozen in _VALID_OPTION_SETS:
        return dict(user)
    base = {**IPOPT_DEFAULTS, "max_iter": 3}
    error, _ = _probe({**base, **given})
    if error is None:
        _VALID_OPTION_SETS.add(frozen)
        return dict(user)
    for key, value in given.items():
        err, printed = _probe({**base, key: value})
        if err is None:
            continue
        if "No such IPOPT option" in err:
            raise InvalidParameterError(f"ipopt_options[{key!r}]", value,
                                        "the name of an Ipopt option",
                                        f"Ipopt has no option {key!r}") from None
        if err == "Invalid_Option":
            raise InvalidParameterError(f"ipopt_options[{key!r}]", value,
                                        "a setting this Ipopt build supports",
                                        "Ipopt refused it at the solve (Invalid_Option)") from None
        detail = "type mismatch" if "type mismatch" in err else "Ipopt refused the value"
        raise InvalidParameterError(f"ipopt_options[{key!r}]", value,
                                    _allowed_from_ipopt(key, printed), detail) from None
    raise InvalidParameterError("ipopt_options", user, "a combination of options Ipopt accepts",
                                f"refused together: {error.splitlines()[-1][:200]}")
