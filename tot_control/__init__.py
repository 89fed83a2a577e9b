"""Closed-loop control of the heading: SMC / super-twisting SMC tracking of time-optimal
references (paper Sections 4-5), the time-optimal autopilot, and a simulator for any plant.

Modules: :mod:`~tot_control.plants` (the plant protocol, a user's own plant, the coupled
vehicle as a plant, actuator dynamics), :mod:`~tot_control.plant` (the uncertain 1-DOF plant:
parameter errors, disturbance), :mod:`~tot_control.controllers` (SMC eq. 37-38/41, ST-SMC
eq. 39 with the implicit discretisation, PID, gains eq. 44-45 corrected and checked against
the actuator), :mod:`~tot_control.autopilot` (proximate time-optimal feedback),
:mod:`~tot_control.tuning` (the autopilot's braking reserve verified on a plant),
:mod:`~tot_control.mpc` (time-optimal nonlinear MPC of the coupled vehicle, ``docs/mpc.md``),
:mod:`~tot_control.simulate` (CasADi integration, zero-order-hold controller, metrics),
:mod:`~tot_control.scenarios` (the paper's Simulations 1-3), :mod:`~tot_control.plots` and
:mod:`~tot_control.figures` (figures like the paper's Fig. 4-8). See ``docs/control.md`` and
``docs/autopilot.md``.
"""

from .autopilot import TimeOptimalAutopilot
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
from .mpc import MPCStatistics, TimeOptimalMPC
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
    PlantIntegrator,
    SimulationResult,
    simulate,
    wrap_angle,
)
from .tuning import BrakingFractionResult, BrakingTrial, tune_braking_fraction

__all__ = [
    "TimeOptimalAutopilot",
    "TimeOptimalMPC",
    "BrakingFractionResult",
    "BrakingTrial",
    "tune_braking_fraction",
    "MPCStatistics",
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
    "PlantIntegrator",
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
