"""The benchmark manoeuvres: the default set (per vehicle, scaled to its terminal rate) and the
vehicles (the TOML presets of :mod:`tot_closedform` plus user files).

A :class:`Case` is one manoeuvre of one vehicle: ``psi0 = 0`` to ``psi3 = dpsi`` from yaw rate
``r0`` to ``r3`` with an optional rate limit ``r_max``. Every number is in SI units (rad, rad/s).

Scaling. Each vehicle has a *reference rate* ``r_ref``: the smaller of its two terminal rates
(the yaw rate full torque approaches asymptotically, ``docs/model.md``), or, for a vehicle
without damping (``a = b = 0``, infinite terminal rate), ``sqrt(c_max * 1 rad)``. Rate limits
and boundary rates are fractions of ``r_ref``; headings are multiples of ``D``, the heading
change of accelerating from rest to ``0.8 r_ref`` and braking back to rest (the paper's
``psi1* + dpsi3*``, the threshold between its "short" and "long" moves at that cruise rate).
A case label reads ``<k>D<sign>[ lim][ r0r3]``: ``k`` multiples of ``D``, the direction, ``lim``
for ``r_max = 0.8 r_ref``, ``r0r3`` for ``r0 = 0.3 r_ref``, ``r3 = 0.2 r_ref`` (signed like the
move; without it rest to rest).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

__all__ = [
    "Case",
    "DEFAULT_DISTANCES",
    "LIMIT_FRACTION",
    "RATE_FRACTIONS",
    "default_cases",
    "reference_rate",
    "long_move_distance",
]

#: Heading changes of the default set, in units of ``D`` (< 1: short, > 1: long move).
DEFAULT_DISTANCES: tuple[float, ...] = (0.4, 1.5, 5.0)
#: Rate limit of the rate-limited cases, as a fraction of ``r_ref``.
LIMIT_FRACTION: float = 0.8
#: Boundary rates ``(r0, r3)`` of the "moving" cases, as fractions of ``r_ref``.
RATE_FRACTIONS: tuple[float, float] = (0.3, 0.2)


@dataclass(frozen=True)
class Case:
    """One manoeuvre of one vehicle: ``(0, r0) -> (dpsi, r3)``, ``|r| <= r_max``.

    ``label`` is a short human name (``"long+ lim r0r3"``); ``key`` a unique, stable string used
    to resume interrupted runs; ``vehicle`` names the model in the run's model table;
    ``intervals`` lists the collocation sizes ``N`` to solve, ``multiphase`` and ``paper``
    select the other methods."""

    vehicle: str
    dpsi: float
    r0: float = 0.0
    r3: float = 0.0
    r_max: float | None = None
    label: str = ""
    intervals: tuple[int, ...] = (25, 50, 100, 200)
    multiphase: bool = True
    paper: bool = True
    move: str = ""  # "short" / "long" in units of D (informative)
    guess: str = "plan"  # numeric initial guess: "plan" (warm start) or "search" (cold)
    ipopt: tuple[tuple[str, Any], ...] = ()  # Ipopt options (name, value) of the numeric solves

    @property
    def key(self) -> str:
        rm = "none" if self.r_max is None else f"{self.r_max:.10g}"
        ns = ",".join(str(n) for n in self.intervals)
        g = "" if self.guess == "plan" else f"|guess={self.guess}"
        ip = "" if not self.ipopt else "|ipopt=" + ";".join(f"{k}={v!r}" for k, v in self.ipopt)
        return (f"{self.vehicle}|dpsi={self.dpsi:.10g}|r0={self.r0:.10g}|r3={self.r3:.10g}"
                f"|rmax={rm}|N={ns}|mp={int(self.multiphase)}|paper={int(self.paper)}{g}{ip}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["intervals"] = list(self.intervals)
        d["ipopt"] = [list(kv) for kv in self.ipopt]
        d["key"] = self.key
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Case:
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        if "intervals" in fields:
            fields["intervals"] = tuple(int(n) for n in fields["intervals"])
        if "ipopt" in fields:
            fields["ipopt"] = tuple((str(k), v) for k, v in fields["ipopt"])
        return cls(**fields)


def reference_rate(model: Any) -> float:
    """``r_ref`` (rad/s): the smaller terminal rate, or ``sqrt(c_max * 1 rad)`` when infinite."""
    r = min(abs(model.terminal_rate_max), abs(model.terminal_rate_min))
    if not math.isfinite(r):
        r = math.sqrt(min(model.c_max, -model.c_min))
    return r


def long_move_distance(model: Any, r1: float) -> float:
    """Heading change (rad) of accelerating from rest to ``r1`` with ``u_max`` and braking back
    to rest with ``u_min``: the shortest rest-to-rest move that cruises at the limit ``r1``.

    Computed from :func:`tot_closedform.plan` with ``r_max = r1`` on a move long enough to
    cruise (the non-cruise phases' heading changes)."""
    from tot_closedform import plan

    dpsi = 1.0
    for _ in range(60):
        tr = plan(model, 0.0, dpsi, r_max=r1)
        if tr.cruises:
            return sum(p.psi_end - p.psi_start for p in tr.phases if p.role != "cruise")
        dpsi *= 2.0
    raise RuntimeError(f"no cruise found for r1 = {r1} rad/s")  # pragma: no cover


def default_cases(name: str, model: Any, distances: tuple[float, ...] = DEFAULT_DISTANCES,
                  intervals: tuple[int, ...] = (25, 50, 100, 200)) -> list[Case]:
    """The default manoeuvres of one vehicle: ``len(distances)`` heading changes x both
    directions x {no limit, ``r_max = 0.8 r_ref``} x {rest to rest, ``r0 = 0.3 r_ref``,
    ``r3 = 0.2 r_ref`` (signed like the move)}: 24 cases for the 3 default distances."""
    rr = reference_rate(model)
    r_lim = LIMIT_FRACTION * rr
    D = long_move_distance(model, r_lim)
    out: list[Case] = []
    for k in distances:
        move = "short" if k < 1.0 else "long"
        for sgn in (1.0, -1.0):
            for r_max in (None, r_lim):
                for moving in (False, True):
                    r0 = sgn * RATE_FRACTIONS[0] * rr if moving else 0.0
                    r3 = sgn * RATE_FRACTIONS[1] * rr if moving else 0.0
                    label = (f"{k:g}D{'+' if sgn > 0 else '-'}"
                             f"{' lim' if r_max is not None else ''}"
                             f"{' r0r3' if moving else ''}")
                    out.append(Case(vehicle=name, dpsi=sgn * k * D, r0=r0, r3=r3, r_max=r_max,
                                    label=label, intervals=tuple(intervals), move=move))
    return out
