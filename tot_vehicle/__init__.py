"""The coupled horizontal-plane (surge-sway-yaw) model of an underwater vehicle.

See ``docs/vehicle.md``.

- :class:`Vehicle`: the coefficients (SNAME names), cruise speed, rudder limit and actuator,
  bundled presets (:func:`preset_names`, ``Vehicle.preset("remus100_prestero")``) with their
  sources, strict validation;
- :mod:`tot_vehicle.dynamics`: the equations, written once for numpy and CasADi;
- :func:`simulate` (``vehicle.simulate``): exact CVODES integration of a rudder schedule or a
  feedback law;
- :func:`reduce` (``vehicle.reduce``): the paper's yaw model for this vehicle
  (``"frozen-sway"``, ``"steady-turn"``), with its input (moment or rudder) stated;
- :func:`manoeuvring_card`, :func:`steady_turn`: straight-line stability and steady turns.

The minimum-time turn on this model is :func:`tot_numeric.solve_min_time_turn`.
"""

from tot_closedform.actuator import Actuator

from .card import ManoeuvringCard, SteadyTurn, manoeuvring_card, steady_turn
from .dynamics import COEFFICIENT_NAMES, PARAMETER_NAMES, body_accelerations, derivatives
from .model import PRESET_DIR, Vehicle, VehicleState, preset_names
from .reduce import METHODS, ReducedYawModel, reduce
from .simulate import DEFAULT_SAMPLE_TIME, Simulation, simulate

__all__ = [
    "Actuator",
    "COEFFICIENT_NAMES",
    "DEFAULT_SAMPLE_TIME",
    "METHODS",
    "ManoeuvringCard",
    "PARAMETER_NAMES",
    "PRESET_DIR",
    "ReducedYawModel",
    "Simulation",
    "SteadyTurn",
    "Vehicle",
    "VehicleState",
    "body_accelerations",
    "derivatives",
    "manoeuvring_card",
    "preset_names",
    "reduce",
    "simulate",
    "steady_turn",
]
