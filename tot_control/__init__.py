"""SMC and super-twisting SMC tracking of time-optimal heading trajectories (paper Section 4-5).

Modules: :mod:`~tot_control.plant` (true plant: parameter errors, disturbance, saturation),
:mod:`~tot_control.controllers` (SMC eq. 37-38/41, ST-SMC eq. 39, PID, gains eq. 44-45
corrected), :mod:`~tot_control.simulate` (RK4 + zero-order-hold controller, metrics),
:mod:`~tot_control.scenarios` (the paper's Simulations 1-3), :mod:`~tot_control.plots` and
:mod:`~tot_control.figures` (figures like the paper's Fig. 4-8).
"""

from .controllers import (
    PID,
    SMC,
    STSMC,
    Controller,
    GainCheck,
    STSMCGains,
    UncertaintyBounds,
    equivalent_control,
    paper_smc_gain,
    paper_stsmc_gains,
    perturbation_rate_bound,
    sampled_boundary_layer,
    sat,
    smc_gain,
    smc_gain_check,
    stsmc_gains,
)
from .plant import Disturbance, ParameterVariation, Plant, corner_plants
from .plants import Actuator, CallablePlant, ControlledPlant, VehiclePlant
from .scenarios import (
    PAPER_DERATING,
    PAPER_LAMBDA,
    PAPER_MANOEUVRE,
    Manoeuvre,
    feasible_derating,
    paper_bounds,
    paper_plant,
    paper_reference,
    paper_simulation,
)
from .simulate import (
    HeadingCommand,
    MeasurementNoise,
    Metrics,
    SimulationResult,
    simulate,
    wrap_angle,
)

__all__ = [
    "Actuator",
    "CallablePlant",
    "ControlledPlant",
    "VehiclePlant",
    "HeadingCommand",
    "wrap_angle",
    "PID",
    "SMC",
    "STSMC",
    "Controller",
    "Disturbance",
    "Manoeuvre",
    "MeasurementNoise",
    "Metrics",
    "PAPER_DERATING",
    "PAPER_LAMBDA",
    "PAPER_MANOEUVRE",
    "ParameterVariation",
    "Plant",
    "SimulationResult",
    "UncertaintyBounds",
    "corner_plants",
    "feasible_derating",
    "paper_bounds",
    "paper_plant",
    "paper_reference",
    "paper_simulation",
    "paper_smc_gain",
    "paper_stsmc_gains",
    "GainCheck",
    "STSMCGains",
    "equivalent_control",
    "sampled_boundary_layer",
    "smc_gain_check",
    "perturbation_rate_bound",
    "sat",
    "simulate",
    "smc_gain",
    "stsmc_gains",
]
