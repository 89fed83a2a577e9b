"""Candidates: the structures to refine, derived from the discovered one
(``docs/vehicle.md``, section 6, "Method" 2)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .request import Request

__all__ = ["candidates", "complete_ramps", "merged", "mesh_interval", "n_equalities"]

Candidate = tuple[tuple[str, ...], np.ndarray, str]  # structure, durations (s), label


def merged(structure: tuple[str, ...], durations: np.ndarray, keep: np.ndarray
           ) -> tuple[tuple[str, ...], np.ndarray]:
    """Drop the phases not kept and merge neighbours of equal kind."""
    new: list[str] = []
    newd: list[float] = []
    for n, t, k in zip(structure, durations, keep, strict=True):
        if not k:
            continue
        if new and new[-1] == n:
            newd[-1] += float(t)
        else:
            new.append(n)
            newd.append(float(t))
    return tuple(new), np.array(newd)


def n_equalities(kind: str, terminal: str, structure: tuple[str, ...]) -> int:
    """The equality conditions a structure must meet: the terminal ones, and with a rudder
    state one per bang (the rudder must be at its bound when the bang starts)."""
    n = 2 + (terminal == "straight") + (terminal == "straight" and kind != "none")
    return n + (sum(1 for s in structure if s.startswith("bang")) if kind != "none" else 0)


def mesh_interval(info: dict[str, Any], durations: np.ndarray) -> float | None:
    """The discovery collocation's interval (s), or None when none ran (a warm start)."""
    n = info.get("collocation", {}).get("intervals")
    return float(np.sum(durations)) / n if n else None


def _complete_bang(req: Request, name: str, T: float, c: float,
                   out: list[tuple[str, float]]) -> float:
    """A bang (the rudder held at a bound), preceded by the ramp to its bound when the rudder
    ``c`` is not there; returns the rudder at its end."""
    sign = 1.0 if name.endswith("+") else -1.0
    target = req.bound(sign)
    gap = abs(target - c)
    if gap > 1e-9 * req.dmax:
        t_ramp = gap / req.R
        out.append((f"ramp{'+' if target > c else '-'}", t_ramp))
        T = max(T - t_ramp, 0.5 * T)
    out.append((name, T))
    return target


def _complete_ramp(req: Request, name: str, T: float, c: float,
                   out: list[tuple[str, float]]) -> float:
    """A ramp, split into the ramp to its bound and a bang when it would run past it; returns
    the rudder at its end."""
    sign = 1.0 if name.endswith("+") else -1.0
    t_bound = sign * (req.bound(sign) - c) / req.R  # time to the bound it ramps towards
    if T > t_bound:
        out.append((name, t_bound))
        out.append((f"bang{name[-1]}", T - t_bound))
        return req.bound(sign)
    out.append((name, T))
    return c + sign * req.R * T


def complete_ramps(req: Request, structure: tuple[str, ...], durations: np.ndarray
                   ) -> tuple[tuple[str, ...], np.ndarray]:
    """A rate-limited sequence in which the rudder moves at ``+-R`` between the bounds: a
    ramp is inserted before a bang whose bound the rudder is not at (its time taken from the
    bang), a ramp that would run past a bound is split into the ramp to it and a bang for the
    rest, and a turn that ends straight ends with the ramp back to 0."""
    if not structure or any(not n.startswith(("bang", "ramp")) for n in structure):
        return structure, durations  # (nothing to complete, or not a rate-limited sequence)
    c = float(req.z0[4])  # the rudder angle (rad)
    out: list[tuple[str, float]] = []
    for name, T in zip(structure, durations, strict=True):
        step = _complete_bang if name.startswith("bang") else _complete_ramp
        c = step(req, name, float(T), c, out)
    if req.terminal == "straight" and abs(c) > 1e-9 * req.dmax:
        t_back = abs(c) / req.R
        last, T = out[-1]
        if last.startswith("bang"):
            out[-1] = (last, max(T - t_back, 0.5 * T))
        out.append((f"ramp{'-' if c > 0 else '+'}", t_back))
    keep = np.ones(len(out), dtype=bool)
    return merged(tuple(n for n, _ in out), np.array([t for _, t in out]), keep)


def lag_end(req: Request, structure: tuple[str, ...], durations: np.ndarray) -> np.ndarray:
    """Ending straight under a fin lag alone, the last phase lasts until the rudder crosses 0:
    its guess from the rudder's own history (``delta' = (c - delta)/T_delta`` depends on the
    commands alone), ``T_delta ln((c - delta)/c)`` from the rudder ``delta`` the earlier
    phases leave. (The discovery's guess of that phase is an interval's fraction: where the lag
    is much shorter than an interval, ten or a hundred times too long, and the rudder's end
    condition is then flat in it: ``exp(-T/T_delta)``.)"""
    if (req.kind != "lag" or req.terminal != "straight" or not structure
            or any(not n.startswith("lag") for n in structure)):
        return durations
    d = float(req.z0[4])
    for name, T in zip(structure[:-1], durations[:-1], strict=True):
        c = req.bound(1.0 if name.endswith("+") else -1.0)
        d = c + (d - c) * math.exp(-float(T) / req.Td)
    c = req.bound(1.0 if structure[-1].endswith("+") else -1.0)
    if not (c - d) / c > 1.0:
        return durations
    out = np.array(durations, dtype=float)
    out[-1] = req.Td * math.log((c - d) / c)
    return out


def _completed(req: Request, structure: tuple[str, ...], durations: np.ndarray,
               info: dict[str, Any]) -> list[Candidate]:
    """A rudder faster than the mesh: ramps shorter than an interval are not seen (two bangs
    of opposite sign meet), a short bang at a bound between two ramps is missed (a ramp runs
    past the bound). The discovered sequence completed so that the rudder moves continuously
    at +-R between the bounds; then the same without the phases shorter than 1.5 mesh
    intervals (the mesh's chatter)."""
    out: list[Candidate] = []
    h = mesh_interval(info, durations)
    variants = [(structure, durations, "ramps completed")]
    if h is not None:
        st, du = merged(structure, durations, durations >= 1.5 * h)
        variants.append((st, du, "ramps completed without the mesh's chatter"))
    for st, du, label in variants:
        st, du = complete_ramps(req, st, du)
        if (st != structure and st and len(st) >= n_equalities(req.kind, req.terminal, st)
                and not any(c[0] == st for c in out)):
            out.append((st, du, label))
    return out


def candidates(req: Request, structure: tuple[str, ...], durations: np.ndarray,
               pulses: np.ndarray | None, info: dict[str, Any] | None = None
               ) -> list[Candidate]:
    """Structures to refine, in order.

    Bang-bang kinds (no rudder state, fin lag alone), whose result Pontryagin's conditions
    verify: for a structure with more phases than conditions, first without the pulses the
    discovery inserted, then without each of its three shortest phases (square structures,
    solved by Newton), then as discovered (Ipopt). Rate-limited kinds (a rudder rate limit
    alone), where only the collocation bound verifies the result: the discovered sequence with
    its ramps completed (:func:`complete_ramps`), the same without the mesh's chatter, then
    as discovered; the caller refines them all and keeps the shortest verified one
    (``docs/vehicle.md``)."""
    info = info or {}
    total = float(np.sum(durations))
    out: list[Candidate] = _completed(req, structure, durations, info) if req.kind == "rate" \
        else []

    def add(keep: np.ndarray, label: str) -> None:
        s2, d2 = merged(structure, durations, keep)
        if not s2 or len(s2) < n_equalities(req.kind, req.terminal, s2):
            return
        if any(c[0] == s2 for c in out):
            return
        out.append((s2, d2 * (total / max(float(np.sum(d2)), 1e-300)), label))

    P = len(structure)
    if req.kind in ("none", "lag") and P > n_equalities(req.kind, req.terminal, structure):
        if pulses is not None and pulses.any():
            add(~pulses, "without the discovery's inserted pulses")
        for i in np.argsort(durations)[:3]:
            keep = np.ones(P, dtype=bool)
            keep[i] = False
            add(keep, f"without phase {int(i)} ({structure[int(i)]})")
    add(np.ones(P, dtype=bool), "as discovered")
    return [(s, lag_end(req, s, d), label) for s, d, label in out]
