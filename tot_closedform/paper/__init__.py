"""The paper's closed-form time-optimal heading trajectory, as printed and corrected.

``import tot_closedform.paper as P`` gives the three parts (they are not re-exported at the
top level of :mod:`tot_closedform`):

- :mod:`~tot_closedform.paper.equations`: eq. 10-33 and Appendices A and B, each function
  named after the equation it evaluates, with a ``printed`` switch where the paper prints a
  wrong form (``P.r_accel``, ``P.decel_time``, ...);
- :mod:`~tot_closedform.paper.construction`: Section 3.4's three-period long move,
  :func:`paper_trajectory` ``(model, psi0, psi3, r0=0, r3=0, *, r1)`` returning a
  :class:`PaperTrajectory` with the suite's trajectory interface (``docs/api.md``);
- :mod:`~tot_closedform.paper.errata`: the errata table :data:`ERRATA` (:class:`Erratum`,
  :class:`ErratumCase`, :class:`Reference`), one table-driven evaluator for every row.

The errata and their evidence (printed vs corrected vs integrated, the tests and the
``tot-bench errata`` command that produce it) are in ``docs/errata.md``.
"""

from ..errors import ShortMoveError
from .construction import PaperTrajectory, paper_trajectory
from .equations import (
    accel_roots,
    c1_constant,
    c2_constant,
    c3_constant,
    c3_constant_tan,
    c4_constant,
    c4_constant_tan,
    c5_constant,
    cruise_rate,
    decel_roots,
    decel_time,
    delta1,
    delta2,
    delta3,
    delta4,
    dpsi3_star,
    is_long_move,
    long_move_threshold,
    psi1_star,
    psi_accel,
    psi_cruise,
    psi_decel,
    psi_decel_tan,
    r_accel,
    r_accel_b,
    r_cruise,
    r_decel,
    r_decel_a31,
    r_decel_tan,
    r_under_cruise_torque,
    rdot_accel,
    rdot_cruise,
    rdot_decel,
    rdot_decel_tan,
    t1_star,
    t2_time,
    t3_time,
    u_cruise,
)
from .errata import ERRATA, Erratum, ErratumCase, Reference

__all__ = [
    "ERRATA",
    "Erratum",
    "ErratumCase",
    "PaperTrajectory",
    "Reference",
    "ShortMoveError",
    "accel_roots",
    "c1_constant",
    "c2_constant",
    "c3_constant",
    "c3_constant_tan",
    "c4_constant",
    "c4_constant_tan",
    "c5_constant",
    "cruise_rate",
    "decel_roots",
    "decel_time",
    "delta1",
    "delta2",
    "delta3",
    "delta4",
    "dpsi3_star",
    "is_long_move",
    "long_move_threshold",
    "paper_trajectory",
    "psi1_star",
    "psi_accel",
    "psi_cruise",
    "psi_decel",
    "psi_decel_tan",
    "r_accel",
    "r_accel_b",
    "r_cruise",
    "r_decel",
    "r_decel_a31",
    "r_decel_tan",
    "r_under_cruise_torque",
    "rdot_accel",
    "rdot_cruise",
    "rdot_decel",
    "rdot_decel_tan",
    "t1_star",
    "t2_time",
    "t3_time",
    "u_cruise",
]
