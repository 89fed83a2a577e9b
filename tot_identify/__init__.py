"""Identification of the planning model from logged manoeuvres (``docs/identification.md``).

:func:`fit_yaw_model` fits ``r' = a r|r| + b r + u/alpha`` (the yaw model of
:mod:`tot_closedform`) to logs of heading, yaw rate and input by output error: the model is
simulated from the logged input and the heading and rate errors are minimised over
``a <= 0``, ``b <= 0``, ``alpha > 0`` and the initial states, by multiple shooting with CasADi
and Ipopt. The result's ``model`` is a :class:`~tot_closedform.YawModel` ready for
:func:`tot_closedform.plan`. Logs are CSV files (:func:`load_log`, :func:`write_log`) or
synthetic (:func:`synthesize_log` with a :class:`ZigZag`, :class:`Turn`, :class:`PRBS` or
:class:`Schedule` on any plant of ``tot_control``'s plant protocol: the yaw model, the coupled
vehicle of ``tot_vehicle``, a function of your own).

:func:`fit_vehicle` fits the coupled model of ``tot_vehicle`` itself (a chosen subset of its
sway and yaw coefficients, the rigid-body and added-mass terms held at a prior vehicle's) to
logs that also carry the sway and surge velocities; its result's ``vehicle`` is ready for
:func:`tot_numeric.solve_min_time_turn` (``docs/identification.md``, section 13).
"""

from .excitation import (
    PRBS,
    Excitation,
    ExcitationState,
    Schedule,
    Turn,
    ZigZag,
    as_plant,
    input_kind_of,
    sample_times,
    synthesize_log,
)
from .fit import PARAMETERS, fit_logs, fit_yaw_model
from .log import MIN_SAMPLES, OPTIONAL_COLUMNS, VELOCITY_COLUMNS, Log, load_log, write_log
from .result import IdentificationResult, LogResiduals
from .trajectory import FittedTrajectory, unwrap_heading
from .uncertainty import TurnTimeUncertainty, turn_time_uncertainty
from .vehicle_fit import (
    DEFAULT_COEFFICIENTS,
    FITTABLE_COEFFICIENTS,
    LINEAR_COEFFICIENTS,
    OUTPUTS,
    QUADRATIC_COEFFICIENTS,
    SURGE_COEFFICIENTS,
    FittedVehicleTrajectory,
    fit_vehicle,
)

__all__ = [
    "DEFAULT_COEFFICIENTS",
    "TurnTimeUncertainty",
    "turn_time_uncertainty",
    "FITTABLE_COEFFICIENTS",
    "LINEAR_COEFFICIENTS",
    "MIN_SAMPLES",
    "OPTIONAL_COLUMNS",
    "OUTPUTS",
    "QUADRATIC_COEFFICIENTS",
    "SURGE_COEFFICIENTS",
    "VELOCITY_COLUMNS",
    "PARAMETERS",
    "PRBS",
    "Excitation",
    "ExcitationState",
    "FittedTrajectory",
    "FittedVehicleTrajectory",
    "IdentificationResult",
    "Log",
    "LogResiduals",
    "Schedule",
    "Turn",
    "ZigZag",
    "as_plant",
    "input_kind_of",
    "fit_logs",
    "fit_vehicle",
    "fit_yaw_model",
    "load_log",
    "sample_times",
    "synthesize_log",
    "unwrap_heading",
    "write_log",
]
