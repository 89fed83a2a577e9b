"""Deprecated alias of :mod:`tot_closedform.arcs` (the arc integrals are public there); kept
so that existing ``from tot_closedform._arcs import seg`` imports keep working."""

from .arcs import (  # noqa: F401
    SERIES_RHO,
    SERIES_TERMS,
    advance,
    lag,
    near_terminal,
    rate_change,
    seg,
    seg_dx,
)
