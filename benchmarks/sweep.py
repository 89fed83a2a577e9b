"""``tot-bench sweep``: a grid dpsi x vehicle x r_max x N, resumable (JSONL), on a process pool
(``--jobs``) or a Dask cluster (``--dask ADDRESS``).

Each grid point is one :class:`~benchmarks.cases.Case` (rest to rest) solved by ``plan()``,
the paper's equations (or tot_numeric for short moves), multiphase and collocation at that
``N``; its row is appended to ``sweep.jsonl`` as soon as it is done (see
:mod:`benchmarks.engine`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .cases import Case, reference_rate

__all__ = ["grid_cases"]


def grid_cases(models: dict[str, Any], dpsis: Sequence[float],
               rmax_fractions: Sequence[float | None], intervals: Sequence[int],
               guess: str = "plan", ipopt: tuple[tuple[str, Any], ...] = ()
               ) -> list[tuple[Case, Any]]:
    """Every combination; ``dpsi`` in rad (signed; labelled in deg, as ``--dpsi`` gives it),
    ``r_max = fraction * r_ref`` (rad/s, ``None``: no limit), ``guess`` and ``ipopt`` as in
    :class:`~benchmarks.cases.Case`."""
    out = []
    for name, m in models.items():
        rr = reference_rate(m)
        for d in dpsis:
            for f in rmax_fractions:
                rm = None if f is None else f * rr
                for n in intervals:
                    lab = (f"dpsi={math.degrees(d):.6g}deg "
                           f"rmax={'none' if f is None else f'{f:g}r'} N={n}")
                    out.append((Case(vehicle=name, dpsi=d, r_max=rm, label=lab,
                                     intervals=(int(n),), guess=guess, ipopt=tuple(ipopt)), m))
    return out
