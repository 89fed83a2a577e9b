"""``tot-bench sweep``: a grid dpsi x vehicle x r_max x N, resumable (JSONL), on a process pool
(``--jobs``) or a Dask cluster (``--dask ADDRESS``).

Each grid point is one :class:`~benchmarks.cases.Case` (rest to rest) solved by ``plan()``,
the paper's equations (or tot_numeric for short moves), multiphase and collocation at that
``N``; its row is appended to ``sweep.jsonl`` as soon as it is done (see
:mod:`benchmarks.engine`)."""

from __future__ import annotations

from typing import Any

from .cases import Case, reference_rate

__all__ = ["grid_cases", "parse_floats", "parse_rmax"]


def parse_floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def parse_rmax(text: str) -> list[float | None]:
    """``"none,0.8,0.9"``: fractions of each vehicle's reference rate; ``none`` = no limit."""
    out: list[float | None] = []
    for x in text.split(","):
        x = x.strip().lower()
        if not x:
            continue
        out.append(None if x in ("none", "inf", "0") else float(x))
    return out


def grid_cases(models: dict[str, Any], dpsis: list[float], rmax_fractions: list[float | None],
               intervals: list[int], guess: str = "plan") -> list[tuple[Case, Any]]:
    """Every combination; ``dpsi`` in rad (signed), ``r_max`` as ``fraction * r_ref``."""
    out = []
    for name, m in models.items():
        rr = reference_rate(m)
        for d in dpsis:
            for f in rmax_fractions:
                rm = None if f is None else f * rr
                for n in intervals:
                    lab = f"dpsi={d:g} rmax={'none' if f is None else f'{f:g}r'} N={n}"
                    out.append((Case(vehicle=name, dpsi=d, r_max=rm, label=lab,
                                     intervals=(int(n),), guess=guess), m))
    return out
