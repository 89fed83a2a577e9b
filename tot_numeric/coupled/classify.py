"""Interval classification: the phase sequence and duration guesses read from the discovery
collocation's control (``docs/vehicle.md``, section 6, "Method" 1)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .discovery import Collocation
from .request import Request

__all__ = ["classify"]

Phases = list[tuple[str, float, bool]]  # (kind, duration guess (s), inserted pulse)


def classify(req: Request, coll: Collocation, sol: dict[str, Any], tol: float = 1e-4
             ) -> tuple[Phases, str]:
    """Phase sequence and duration guesses from a collocation solution; ``""`` or the reason
    the structure could not be read (a suspected singular arc).

    Each interval's control is labelled by the bound it is on. An interior interval holds a
    switch: it is split between its neighbours' labels in the proportion its control implies
    (each label's nominal control, in the control's units); when both neighbours agree (or it
    is the first or last interval), it may hide a short pulse of the opposite bang, which is
    inserted (the refinement removes it if it collapses)."""
    if req.kind in ("none", "lag"):
        labels, nominal, opposite = _bang_labels(req, sol["U"], tol)
    else:
        labels, nominal, opposite = _rate_labels(req, coll, sol, tol)
    if all(lab is None for lab in labels):
        return [], "no control of the collocation is on a bound"
    return _sequence(labels, nominal, opposite, sol["U"], sol["T"] / coll.N)


def _bang_labels(req: Request, U: np.ndarray, tol: float
                 ) -> tuple[list[str | None], list[dict[str, float]], dict[str, str]]:
    """Labels of a control that is the rudder (``bang``) or the lag's command (``lag``)."""
    base = "bang" if req.kind == "none" else "lag"
    up, down = base + "+", base + "-"
    labels = [up if u > req.hi * (1 - tol) else down if u < req.lo * (1 - tol) else None
              for u in U]
    nominal = [{up: req.hi, down: req.lo}] * len(labels)
    return labels, nominal, {up: down, down: up}


def _rate_labels(req: Request, coll: Collocation, sol: dict[str, Any], tol: float
                 ) -> tuple[list[str | None], list[dict[str, float]], dict[str, str]]:
    """Labels of a control that is the rudder rate (a rate limit, with or without a lag)."""
    dstart = sol["X"][4, ::coll.d + 1]
    dend = np.append(dstart[1:], sol["XN"][4])
    labels: list[str | None] = []
    nominal: list[dict[str, float]] = []
    for k, u in enumerate(sol["U"]):
        nom = {"ramp+": req.R, "ramp-": -req.R, "bang+": 0.0, "bang-": 0.0}
        if req.kind == "ratelag":
            nom["lag+"] = (req.hi - dstart[k]) / req.Td
            nom["lag-"] = (req.lo - dstart[k]) / req.Td
        nominal.append(nom)
        labels.append(_rate_label(req, float(u), float(dstart[k]), float(dend[k]), tol))
    return labels, nominal, {"ramp+": "ramp-", "ramp-": "ramp+"}


def _rate_label(req: Request, u: float, d0: float, d1: float, tol: float) -> str | None:
    """One interval of a rate-limited rudder: its rate ``u`` (rad/s), the rudder at its ends."""
    if req.kind == "ratelag":
        command = req.Td * u + d1
        if command > req.hi * (1 - tol):
            return "lag+"
        if command < req.lo * (1 - tol):
            return "lag-"
    if u > req.R * (1 - tol):
        return "ramp+"
    if u < -req.R * (1 - tol):
        return "ramp-"
    if req.kind != "rate" or abs(u) >= tol * req.R:
        return None
    if d0 > req.hi * (1 - tol):
        return "bang+"
    if d0 < req.lo * (1 - tol):
        return "bang-"
    return None


class _Builder:
    """The phase list under construction: neighbours of equal kind merge."""

    def __init__(self) -> None:
        self.items: list[list[Any]] = []  # [name, duration, inserted pulse]

    def put(self, name: str, dur: float, pulse: bool = False) -> None:
        if dur <= 0.0:
            return
        if self.items and self.items[-1][0] == name:
            self.items[-1][1] += dur
            self.items[-1][2] = self.items[-1][2] and pulse
        else:
            self.items.append([name, dur, pulse])


def _sequence(labels: list[str | None], nominal: list[dict[str, float]],
              opposite: dict[str, str], U: np.ndarray, h: float) -> tuple[Phases, str]:
    """The phases of labelled intervals of length ``h`` (s); runs of at most two interior
    intervals are split between their neighbours."""
    N = len(labels)
    out = _Builder()
    k = 0
    while k < N:
        if labels[k] is not None:
            out.put(labels[k], h)
            k += 1
            continue
        j = k
        while j < N and labels[j] is None:
            j += 1
        if j - k > 2:
            return [], (f"the collocation control is interior on {j - k} consecutive "
                        f"intervals ({k} to {j - 1} of {N}): a singular arc or an unresolved "
                        "structure")
        prev = labels[k - 1] if k > 0 else None
        nxt = labels[j] if j < N else None
        for i in range(k, j):
            _interior(out, prev, nxt, float(U[i]), nominal[i], opposite, h)
        k = j
    return [(n, float(t), bool(ins)) for n, t, ins in out.items], ""


def _interior(out: _Builder, prev: str | None, nxt: str | None, u: float,
              nom: dict[str, float], opposite: dict[str, str], h: float) -> None:
    """Split an interior interval (control ``u``) between its neighbours' labels."""
    A = prev if prev is not None else opposite.get(nxt, nxt)
    B = nxt if nxt is not None else opposite.get(prev, prev)
    if A != B:
        den = nom[A] - nom[B]
        th = float(np.clip((u - nom[B]) / den, 0.0, 1.0)) if den != 0 else 0.5
        out.put(A, th * h)
        out.put(B, (1 - th) * h)
        return
    opp = opposite.get(A)
    if opp is None:
        out.put(A, h)
        return
    th = float(np.clip((u - nom[opp]) / (nom[A] - nom[opp]), 0.0, 1.0))
    if nxt is None:  # the last interval: A then the pulse
        out.put(A, th * h)
        out.put(opp, (1 - th) * h, True)
    elif prev is None:
        out.put(opp, (1 - th) * h, True)
        out.put(A, th * h)
    else:
        out.put(A, 0.5 * th * h)
        out.put(opp, (1 - th) * h, True)
        out.put(A, 0.5 * th * h)
