"""The coupled vehicle of :mod:`tot_vehicle` as a plant for synthetic logs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tot_vehicle.model import Vehicle
from tot_vehicle.simulate import simulate, state_vector

__all__ = ["VehiclePlant", "is_vehicle"]


def is_vehicle(obj: Any) -> bool:
    """True for a :class:`tot_vehicle.Vehicle`."""
    return isinstance(obj, Vehicle)


@dataclass(frozen=True)
class VehiclePlant:
    """The coupled surge-sway-yaw vehicle, driven by its rudder command (rad).

    Each sample interval is one exact :func:`tot_vehicle.simulate` run (CVODES, tolerances
    1e-12) under the held command, from the state at the sample. The state is the 7-vector
    ``(u, v, r, psi, x, y, delta)``; the logged input is the rudder *command* (with an actuator
    the rudder angle lags it, and the actual angle is logged as ``"delta_actual [rad]"``).

    Parameters
    ----------
    vehicle : tot_vehicle.Vehicle
    x0 : optional
        Initial state (:func:`tot_vehicle.simulate.state_vector`); default straight running at
        ``U0``.
    """

    vehicle: Vehicle
    x0: Any = None
    input_kind: str = "rudder"

    def initial_state(self) -> np.ndarray:
        return state_vector(self.vehicle, self.x0)

    def step(self, state: np.ndarray, u: float, h: float) -> np.ndarray:
        sim = simulate(self.vehicle, float(u), float(h), x0=np.asarray(state, dtype=float),
                       output_dt=float(h))
        return np.array(sim.final, dtype=float)

    def measure(self, state: np.ndarray) -> tuple[float, float]:
        return float(state[3]), float(state[2])

    def extra(self, state: np.ndarray) -> dict[str, float]:
        out = {"surge [m/s]": float(state[0]), "v [m/s]": float(state[1]),
               "x [m]": float(state[4]), "y [m]": float(state[5])}
        if self.vehicle.has_rudder_state:
            out["delta_actual [rad]"] = float(state[6])
        return out
