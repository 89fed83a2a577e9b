"""Exact closed-form time-optimal heading trajectories (TOT) for underwater vehicles.

``plan(model, psi0, psi3, r0, r3, r_max)`` returns the minimum-time :class:`Trajectory` of the
decoupled yaw model ``psi' = r``, ``r' = a r|r| + b r + u/alpha``, ``u in [u_min, u_max]``:
bang-bang with one switch and no cruise without a rate limit, bang-cruise-bang with one
(``docs/structure.md``; the algorithm: ``docs/planner.md``). ``plan_many`` is the vectorised
batch version. The paper's own equations, as printed and corrected, its three-period
construction and its errata live in :mod:`tot_closedform.paper`
(``import tot_closedform.paper as P``; not re-exported here).
"""

from .actuator import Actuator
from .errors import (
    ConvergenceError,
    DivergenceError,
    InvalidFileError,
    InvalidParameterError,
    OutOfRangeError,
    ShortMoveError,
    UnreachableStateError,
)
from .model import YawModel, load_vehicle, terminal_rate, vehicle_names
from .planner import BatchPlan, plan, plan_many, shortest_turn
from .trajectory import ManoeuvreTrajectory, Phase, Trajectory, TrajectoryState

__all__ = [
    "Actuator",
    "BatchPlan",
    "ConvergenceError",
    "DivergenceError",
    "InvalidFileError",
    "ShortMoveError",
    "InvalidParameterError",
    "ManoeuvreTrajectory",
    "OutOfRangeError",
    "Phase",
    "Trajectory",
    "TrajectoryState",
    "UnreachableStateError",
    "YawModel",
    "load_vehicle",
    "plan",
    "plan_many",
    "shortest_turn",
    "terminal_rate",
    "vehicle_names",
]
