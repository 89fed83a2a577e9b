"""Ipopt helpers shared by every CasADi + Ipopt problem of the suite (the minimum-time solvers
of :mod:`tot_numeric` and the output-error fits of :mod:`tot_identify`): the default options,
the converged statuses, Ipopt's scaled dual infeasibility, and the check of a caller's options
before any NLP is built (the message names the option, the value and Ipopt's allowed range)."""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import re
import tempfile
from collections.abc import Iterator
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError

__all__ = [
    "captured_stderr",
    "IPOPT_DEFAULTS",
    "ipopt_converged",
    "merge_ipopt_options",
    "scaled_dual_infeasibility",
    "validate_ipopt_options",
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
def _captured(fd: int, redirect: Any) -> Iterator[dict[str, str]]:
    """Capture what is written to the file descriptor ``fd`` during the block, at the
    file-descriptor level (C and C++ output) and through the Python stream that ``redirect``
    (``contextlib.redirect_stdout`` or ``redirect_stderr``) replaces (where CasADi routes its
    output); the yielded dict gets the text as ``"text"`` at the exit."""
    out = {"text": ""}
    py = io.StringIO()
    with tempfile.TemporaryFile(mode="w+b") as tmp, redirect(py):
        try:
            saved = os.dup(fd)
        except OSError:  # pragma: no cover - no such fd (embedded interpreter)
            saved = None
        if saved is not None:
            os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            with contextlib.suppress(Exception):  # flush C stdio before switching back
                ctypes.CDLL(None).fflush(None)
            if saved is not None:
                os.dup2(saved, fd)
                os.close(saved)
            tmp.seek(0)
            out["text"] = tmp.read().decode("utf-8", "replace") + py.getvalue()


def captured_stderr() -> Any:
    """Capture stderr during the block (:func:`_captured`): CasADi dumps a failing CVODES
    call's function and inputs there, hundreds of lines for one failure; the failure itself is
    raised as usual."""
    return _captured(2, contextlib.redirect_stderr)


def _captured_stdout() -> Any:
    """Capture stdout during the block (:func:`_captured`): Ipopt's C++ output."""
    return _captured(1, contextlib.redirect_stdout)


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
