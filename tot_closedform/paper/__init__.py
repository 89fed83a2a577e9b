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
from . import construction, equations, errata
from .construction import *  # noqa: F403  (the public names of each part, listed there)
from .equations import *  # noqa: F403
from .errata import *  # noqa: F403

__all__ = ["ShortMoveError", *equations.__all__, *construction.__all__, *errata.__all__]
