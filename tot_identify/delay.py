"""A dead time between the logged command and the actuator (``docs/identification.md``,
"The dead time").

A command ``c_j`` logged at ``t_j`` acts from ``t_j + d`` to ``t_{j+1} + d`` (before the log
starts the command is taken as ``c_0``: the log starts at rest on its first command). On the
sample interval ``[t_k, t_k+1]`` of length ``h_k``, for ``d`` in the window
``[t_k - t_{k-m}, t_k - t_{k-m-1}]`` (on a uniform grid ``[m h, (m + 1) h]``) the applied
command is

    c_{k-m-1} on [0, s],  c_{k-m} on [s, h_k],   s = clip(d - (t_k - t_{k-m}), 0, h_k),

so the step of the fit is the model's held-input step composed twice (a zero-length piece is
the identity). Inside a window the sampled outputs are smooth in ``d``; where ``d`` crosses a
whole number of samples every switch crosses a sample time at once and the outputs have a kink
(a sample taken just after a switch depends on its instant, one just before does not). The fit
therefore searches one window at a time: an estimate on the window's edge moves the window and
refits, and an estimate on the edge between two windows both visited is the kink itself (a
dead time of a whole number of samples, the common case of a digital loop). The clip is
written so that its derivative at the window's edges is the interior one. The re-simulation is
exact: each command's delayed switch instant is added to the integration grid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from .description import LogData

__all__ = ["delayed_grid", "delayed_rows", "initial_shift", "split_step", "window_of"]


def _past_times(t: np.ndarray, n: int) -> np.ndarray:
    """The sample times extended ``n`` samples before the log (at its first interval)."""
    h0 = float(t[1] - t[0])
    return np.concatenate([t[0] - h0 * np.arange(n, 0, -1), t])


def delayed_rows(t: np.ndarray, c: np.ndarray, m: int) -> np.ndarray:
    """The engine's input rows for the window ``m``: per sample ``k``
    ``(c_{k-m-1}, c_{k-m}, t_k - t_{k-m})`` (commands before the log are ``c_0``)."""
    n = m + 1
    tt = _past_times(t, n)
    cc = np.concatenate([np.full(n, c[0]), c])
    k = np.arange(t.size) + n
    return np.vstack([cc[k - m - 1], cc[k - m], tt[k] - tt[k - m]])



def delayed_log(log: LogData, m: int) -> LogData:
    """The engine's log of a delayed model in the window ``m``: the rows of
    :func:`delayed_rows` and the command itself (the last row, for the exact re-simulation)."""
    c = log.u[0]
    return LogData(name=log.name, t=log.t, y=log.y,
                   u=np.vstack([delayed_rows(log.t, c, m), c]), t0=log.t0)


def window_of(d: float, h: float, side: str = "") -> tuple[int, float, float]:
    """The window ``m`` holding ``d`` and its bounds ``[m h, (m + 1) h]``; on an edge, the
    window beyond it (``side="upper"``) or before it (``"lower"``)."""
    q = d / h
    m = int(math.floor(q + 1e-9)) if side != "lower" else int(math.ceil(q - 1e-9)) - 1
    m = max(m, 0)
    return m, m * h, (m + 1) * h


def _clip(x: Any, hi: Any) -> Any:
    """``clip(x, 0, hi)`` whose derivative at ``0`` and ``hi`` is the interior one."""
    return ca.if_else(x < 0.0, 0.0, ca.if_else(x > hi, hi, x))


def split_step(base: Callable[[Any, Any, Any], Any], x: Any, u: Any, h: Any, d: Any) -> Any:
    """One interval under the delayed command: ``base(x, c, tau)`` advances the state by
    ``tau`` under the held command ``c``; ``u`` the rows of :func:`delayed_rows`."""
    s = _clip(d - u[2], h)
    return base(base(x, u[0], s), u[1], h - s)


def delayed_grid(t: np.ndarray, c: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    """The exact integration grid of the delayed command: the sample times and each command's
    switch instant ``t_j + d`` inside the log, the command held on each of its intervals, and
    the indices of the sample times in it."""
    if d <= 0.0:
        return t, c, np.arange(t.size)
    span = float(t[-1] - t[0])
    eps = 1e-12 * max(span, 1.0)
    shifted = t[1:] + d            # c_j acts from t_j + d: a change of command at t_j + d
    shifted = shifted[shifted < t[-1] - eps]
    grid = np.union1d(t, shifted)
    keep = np.concatenate([[True], np.diff(grid) > eps])
    grid = grid[keep]
    # the command acting at the start of each fine interval: c_j with t_j + d <= tau
    j = np.searchsorted(t + d, grid + eps, side="right") - 1
    cf = c[np.clip(j, 0, c.size - 1)]
    idx = np.searchsorted(grid, t - eps)
    if not np.allclose(grid[idx], t, rtol=0.0, atol=2 * eps):
        raise AssertionError("the delayed grid lost a sample time")  # pragma: no cover
    return grid, cf, idx


def best_shift(J: int, design: Callable[[int], tuple[np.ndarray, np.ndarray]]) -> int:
    """The whole-sample shift ``j`` in ``0..J`` whose least-squares regression
    ``design(j) = (A, y)`` leaves the smallest residual (the first found on a tie)."""
    best, best_j = math.inf, 0
    for j in range(J + 1):
        A, y = design(j)
        sol, *_ = np.linalg.lstsq(A, y, rcond=None)
        res = float(np.sum((y - A @ sol) ** 2))
        if res < best:
            best, best_j = res, j
    return best_j


def shifted(c: np.ndarray, j: int) -> np.ndarray:
    """The command ``c`` delayed by ``j`` whole samples (its first value held before it)."""
    return np.concatenate([np.full(j, c[0]), c])[: c.size]


def initial_shift(t_list: list[np.ndarray], r_list: list[np.ndarray],
                  c_list: list[np.ndarray], sign: float, longest: float) -> float:
    """A first dead time: the command shift (in whole samples, up to a quarter of the shortest
    log or 2 s) whose equation-error regression ``r[k+1] - r[k] ~ r|r|, r, c[k - j]`` fits
    best."""
    h = float(np.median(np.concatenate([np.diff(t) for t in t_list])))
    nmin = min(t.size for t in t_list)
    J = int(max(min(nmin // 4, math.ceil(min(2.0, longest) / h)), 1))

    def design(j: int) -> tuple[np.ndarray, np.ndarray]:
        rows, rhs = [], []
        for t, r, c in zip(t_list, r_list, c_list, strict=True):
            hh = np.diff(t)
            q = r * np.abs(r)
            cs = shifted(c, j)
            rows.append(np.column_stack([0.5 * hh * (q[1:] + q[:-1]),
                                         0.5 * hh * (r[1:] + r[:-1]), sign * cs[:-1] * hh]))
            rhs.append(np.diff(r))
        return np.vstack(rows), np.concatenate(rhs)

    return best_shift(J, design) * h


def window_search(run: Callable[[int, float, float, float, Any], tuple[Any, Any]], d0: float,
                  h: float, index: int, max_moves: int = 50) -> tuple[Any, Any, bool, int]:
    """Fit the dead time one window at a time (module docstring). ``run(m, lo, hi, start,
    previous)`` fits in the window ``m = [lo, hi]`` from ``start`` (and the previous
    ``(model, estimate)`` or None) and returns ``(model, estimate)``; ``index`` is the dead
    time's position in ``estimate.theta``. Returns the last ``(model, estimate)``, whether it
    is the kink between two visited windows, and the number of moves."""
    m, lo, hi = window_of(d0, h)
    model, est = run(m, lo, hi, 0.5 * (lo + hi), None)
    visited = {m}
    for _ in range(max_moves):
        sides = [side for i, side in est.active if i == index]
        if not est.converged or not sides or (sides[0] == "lower" and m == 0):
            return model, est, False, len(visited) - 1
        m2 = m + 1 if sides[0] == "upper" else m - 1
        if m2 in visited:
            return model, est, True, len(visited) - 1
        m = m2
        model, est = run(m, m * h, (m + 1) * h, float(est.theta[index]), (model, est))
        visited.add(m)
    return model, est, False, len(visited) - 1
