"""The one result type of every fit (:class:`IdentificationResult`) and its residuals
(:class:`LogResiduals`); ``docs/identification.md``, section 7."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

__all__ = ["IdentificationResult", "LogResiduals", "frozen_mapping"]


def frozen_mapping(keys: Sequence[str], values: Any) -> Mapping[str, float]:
    """A read-only mapping ``name -> float`` (NumPy scalars made plain floats)."""
    return MappingProxyType({str(k): float(v) for k, v in zip(keys, values, strict=True)})


@dataclass(frozen=True, eq=False)
class LogResiduals:
    """Measured minus fitted at one log's samples.

    Attributes
    ----------
    name : str
        The log's name.
    t : (N,) ndarray
        Sample times (s, from the log's start).
    values : mapping of str to (N,) ndarray
        The residual of each output, by name (``psi`` rad continuous, ``r`` rad/s, ``v`` and
        ``surge`` m/s, ``delta`` rad for a logged actual rudder).
    rms : mapping of str to float
        Their root mean squares, by the same names.
    """

    name: str
    t: np.ndarray
    values: Mapping[str, np.ndarray]
    rms: Mapping[str, float]

    @classmethod
    def of(cls, name: str, t: np.ndarray, outputs: Sequence[str],
           residual: np.ndarray) -> LogResiduals:
        """From the ``(n_out, N)`` residual array of the outputs ``outputs``."""
        vals = {o: np.asarray(residual[j], dtype=float) for j, o in enumerate(outputs)}
        return cls(name=name, t=t, values=MappingProxyType(vals),
                   rms=frozen_mapping(outputs, [math.sqrt(float(np.mean(v**2)))
                                                for v in vals.values()]))


@dataclass(frozen=True, eq=False, kw_only=True)
class IdentificationResult:
    """A fitted model and how well the logs determine it (``docs/identification.md``), the
    result of :func:`tot_identify.fit_yaw_model` (a :class:`~tot_closedform.YawModel`) and of
    :func:`tot_identify.fit_vehicle` (a :class:`~tot_vehicle.Vehicle`).

    Attributes
    ----------
    model : YawModel or Vehicle
        The fitted model, with its actuator and the operating speed the logs show: ready for
        :func:`tot_closedform.plan` (a yaw model), :func:`tot_numeric.solve_min_time_turn`
        (a vehicle) and the controllers of ``tot_control``.
    success : bool
        True only when every check of ``docs/identification.md`` section 7 passed: Ipopt
        converged, the independent re-simulation confirms the NLP's trajectory, no bound binds,
        the Jacobian has full rank and the parameters are determined to
        ``max_relative_stderr``.
    status : str
        Ipopt's return status of the last solve.
    message : str
        What was fitted and checked, and every reason for ``success=False``.
    method : str
        ``"output-error"`` (or ``"equation-error"``, a starting point only).
    parameters : tuple of str
        The fitted parameters: the keys of ``coefficients`` and ``stderr``, the order of
        ``covariance`` and ``correlation``.
    coefficients, stderr : mapping of str to float
        The estimates (SI units) and their Gauss-Newton standard errors by name (``nan``
        when not determined, never 0).
    covariance, correlation : (p, p) ndarray
        Of the fitted parameters (the initial states are nuisance parameters).
    rms : mapping of str to float
        Root-mean-square residuals over every log, by output.
    residuals : tuple of LogResiduals
        Per log.
    trajectories : tuple
        The fitted model re-simulated over each log (the trajectory interface, ``at(t)``).
    active_bounds : tuple of str
        The bounds an estimate sits on.
    held : tuple of str
        Parameters held at the prior's values because the logs do not determine them.
    unconstrained : mapping of str to float or None
        With an active bound that may bind: the fit with it released.
    input_sign : int
        +1, or -1 when the model's input is minus the logged command (the model's actuator
        carries it too).
    input_kind : str
        ``"torque"``, ``"rudder"`` or ``""``: what the logged input is.
    weights : mapping of str to float
        The weight of each output's squared residuals (its inverse noise variance).
    substeps : int
        RK4 sub-steps per sample interval in the NLP.
    discretisation_error : float
        Largest NLP-vs-re-simulation difference relative to its target (``<= 1``).
    iterations : int
        Ipopt iterations over every solve.
    solve_time_s : float
        Wall time of the fit (s).
    samples : int
        Samples over all logs.
    names : tuple of str
        The logs' names.
    prior : Vehicle or None
        The coupled fit's prior.
    info : dict
        Details: every solve, the scales, the noise estimates, the Jacobian's condition number
        and singular values.
    """

    model: Any
    success: bool
    status: str
    message: str
    method: str = "output-error"
    parameters: tuple[str, ...]
    coefficients: Mapping[str, float]
    stderr: Mapping[str, float]
    covariance: np.ndarray
    correlation: np.ndarray
    rms: Mapping[str, float]
    residuals: tuple[LogResiduals, ...] = ()
    trajectories: tuple[Any, ...] = ()
    active_bounds: tuple[str, ...] = ()
    held: tuple[str, ...] = ()
    unconstrained: Mapping[str, float] | None = None
    input_sign: int = 1
    input_kind: str = ""
    weights: Mapping[str, float] = field(default_factory=dict)
    substeps: int = 0
    discretisation_error: float = math.nan
    iterations: int = 0
    solve_time_s: float = 0.0
    samples: int = 0
    names: tuple[str, ...] = ()
    prior: Any = None
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def trajectory(self) -> Any:
        """The first (or only) log's fitted trajectory."""
        return self.trajectories[0]

    def relative_stderr(self, name: str) -> float:
        """``stderr / |estimate|`` of one parameter (``inf`` for an estimate of 0)."""
        v = abs(self.coefficients[name])
        return self.stderr[name] / v if v > 0.0 else math.inf

    def __repr__(self) -> str:
        est = ", ".join(f"{n}={self.coefficients[n]:.6g}+-{self.stderr[n]:.2g}"
                        for n in self.parameters)
        return (f"IdentificationResult(success={self.success}, {est}, "
                f"message={self.message!r})")
