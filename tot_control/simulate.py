"""Closed-loop simulation of a sampled controller on any plant (``docs/control.md``).

The plant (anything implementing the plant protocol of :mod:`tot_control.plants`) is
integrated by a CasADi integrator: by default the fixed-step ``rk`` plugin (classical RK4) at
step ``dt`` (1 ms), or CVODES (``method="cvodes"``, adaptive, output on the same grid). The
controller runs every ``controller_dt`` (an integer multiple of ``dt``), sees the (optionally
noisy) measured heading and rate at its sample instant; its command is clipped at the plant's
actuator limits and held until the next sample (zero-order hold), so one integrator call
covers one sample interval.

The reference is either a trajectory (anything with ``duration`` and a vectorised
``at(t) -> (psi, r, rdot, u)``: every :class:`~tot_closedform.trajectory.ManoeuvreTrajectory`
of the suite) or a plain target heading (a step command, reached by the shortest turn). It is
evaluated once, vectorised, on the whole grid; it starts at ``t_ref_start`` and holds its final
state afterwards.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_points,
    check_positive,
    check_times,
)
from tot_closedform.model import YawModel
from tot_closedform.trajectory import TrajectoryState

from .plant import Plant

__all__ = ["HeadingCommand", "MeasurementNoise", "Metrics", "PlantIntegrator", "SimulationResult",
           "simulate", "compute_metrics", "arrival_time", "chattering_index", "wrap_angle"]


def wrap_angle(x: Any) -> Any:
    """Angle(s) wrapped to ``(-pi, pi]`` (rad), floats or numpy arrays."""
    y = np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)
    return float(y) if np.ndim(y) == 0 else y


@dataclass(frozen=True)
class MeasurementNoise:
    """White Gaussian measurement noise added at each controller sample.

    Parameters
    ----------
    psi_std : float
        Heading noise standard deviation (rad).
    r_std : float
        Yaw-rate noise standard deviation (rad/s).
    seed : int
        Seed of ``numpy.random.default_rng``.
    """

    psi_std: float = 0.0
    r_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for n in ("psi_std", "r_std"):
            v = check_finite(n, getattr(self, n))
            if v < 0.0:
                raise InvalidParameterError(n, v, ">= 0")
            object.__setattr__(self, n, v)


@dataclass(frozen=True)
class HeadingCommand:
    """A step command to a target heading, with the trajectory interface (``docs/api.md``).

    Before the start (``t < 0``) the reference is ``psi0``, from ``t = 0`` on it is ``target``;
    the rate, acceleration and reference input are 0 throughout. ``target`` is taken by the
    shortest turn from ``psi0`` (``psi0 + wrap(target - psi0)``, a half turn counts as
    positive), so every controller sees the same unwrapped target.

    Parameters
    ----------
    psi0 : float
        Heading before the command (rad).
    target : float
        Commanded heading (rad), any multiple of 2 pi.
    """

    psi0: float
    target: float

    def __post_init__(self) -> None:
        p0 = check_finite("psi0", self.psi0)
        tg = check_finite("target", self.target)
        object.__setattr__(self, "psi0", p0)
        object.__setattr__(self, "target", p0 + wrap_angle(tg - p0))

    duration = 0.0
    switch_times: tuple[float, ...] = ()
    phases: tuple[Any, ...] = ()

    def at(self, t: Any) -> TrajectoryState:
        """``(psi, r, rdot, u)`` at time(s) ``t`` (s from the command), vectorised: the
        boundary states of a manoeuvre of zero duration, held as every manoeuvre result holds
        them (``docs/api.md``).

        Raises
        ------
        InvalidParameterError
            A NaN or infinite time.
        """
        t = check_times(t)
        z = np.zeros_like(t)
        return TrajectoryState(np.where(t < 0.0, self.psi0, self.target), z, z, z)


@dataclass(frozen=True)
class Metrics:
    """Scalar figures of merit of one simulation (SI units; the input's units for ``u``).

    Attributes
    ----------
    arrival_time : float
        Time (s, from the start of the manoeuvre) at which the heading enters the band
        ``|psi - psi_target| <= band`` and stays inside it until the end; ``nan`` if it is
        outside at the end.
    reference_duration : float
        Duration ``T*`` of the reference (s); 0 for a step command.
    overshoot : float
        Largest excursion beyond the target in the direction of the turn (rad, ``>= 0``);
        for a zero move, the largest ``|psi - psi_target|``.
    max_abs_s : float
        ``max |s|`` over the whole run (rad/s), from the true (noise-free) state; ``nan`` for a
        controller without a sliding surface (no ``lam``).
    max_abs_s_window : float
        ``max |s|`` inside the metric window (the disturbance window by default), ``nan`` if none.
    rms_heading_error, max_heading_error : float
        Of ``psi - psi_d`` (rad).
    peak_abs_u : float
        Largest applied ``|u|`` (input units).
    peak_abs_u_cmd : float
        Largest commanded ``|u|`` before clipping (input units): what the controller asked.
    time_in_saturation : float
        Time (s) during which the command was clipped at an actuator limit.
    command_variation : float
        Total variation ``sum |du|`` of the applied command (input units).
    chattering_index : float
        ``command_variation`` per second over the run (input units/s).
    control_energy : float
        ``int u^2 dt`` (input units^2 s).
    hold_start : float
        Simulation time (s) from which the hold metrics are taken: the later of the
        reference's end and the arrival (the reference's end if it never arrives).
    hold_command_variation : float
        Total variation of the applied command per second in the hold (input units/s): a limit
        cycle shows here; ``nan`` if the hold is empty.
    hold_max_heading_error : float
        ``max |psi - psi_target|`` in the hold (rad); ``nan`` if the hold is empty.
    """

    arrival_time: float
    reference_duration: float
    overshoot: float
    max_abs_s: float
    max_abs_s_window: float
    rms_heading_error: float
    max_heading_error: float
    peak_abs_u: float
    peak_abs_u_cmd: float
    time_in_saturation: float
    command_variation: float
    chattering_index: float
    control_energy: float
    hold_start: float
    hold_command_variation: float
    hold_max_heading_error: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class SimulationResult:
    """Time series (on the integration grid) and metrics of one closed-loop run.

    Attributes
    ----------
    t : ndarray
        Time (s), ``N + 1`` points.
    psi, r, rdot : ndarray
        True heading (rad), rate (rad/s) and acceleration (rad/s^2); ``rdot[i]`` is the
        derivative at ``t[i]`` under the command applied on ``[t[i], t[i+1])``.
    u : ndarray
        Applied (clipped, held) command (input units); ``u[-1]`` repeats ``u[-2]``.
    u_cmd : ndarray
        Command before clipping (input units), held like ``u``.
    psi_d, r_d, rdot_d, u_ref : ndarray
        Reference heading, rate, acceleration and its (planned) input.
    s : ndarray
        Sliding variable of eq. 34 from the true state (rad/s); ``nan`` for a controller
        without ``lam``.
    d : ndarray
        Disturbance torque (N m) of a :class:`~tot_control.plant.Plant`, else zeros.
    x : ndarray
        The plant's full state, shape ``(N + 1, len(state_names))``.
    state_names : tuple of str
        Names of the columns of ``x``.
    target : float
        Final (unwrapped) target heading (rad).
    metrics : Metrics
        Figures of merit.
    label : str
        A name for plots and tables.
    info : dict
        Settings of the run (controller, gains, dt ...), JSON-friendly.
    """

    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    psi_d: np.ndarray
    r_d: np.ndarray
    rdot_d: np.ndarray
    u_ref: np.ndarray
    s: np.ndarray
    d: np.ndarray
    x: np.ndarray
    state_names: tuple[str, ...]
    target: float
    metrics: Metrics
    label: str = ""
    info: dict[str, Any] | None = None

    @property
    def heading_error(self) -> np.ndarray:
        """``psi - psi_d`` (rad)."""
        return self.psi - self.psi_d


# ---------------------------------------------------------------------------- metrics
def arrival_time(t: np.ndarray, psi: np.ndarray, target: float, band: float = 0.01) -> float:
    """First time (s) after which ``|psi - target| <= band`` holds until the end; ``nan`` if the
    last sample is outside the band."""
    out = np.abs(np.asarray(psi) - target) > band
    if out[-1]:
        return math.nan
    idx = np.nonzero(out)[0]
    return float(t[0] if idx.size == 0 else t[idx[-1] + 1])


def chattering_index(t: np.ndarray, u: np.ndarray) -> float:
    """Total variation of ``u`` per unit time, ``sum |diff(u)| / (t[-1] - t[0])`` (units of u/s)."""
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def compute_metrics(t: np.ndarray, psi: np.ndarray, psi_d: np.ndarray, s: np.ndarray,
                    u: np.ndarray, u_cmd: np.ndarray, target: float, t_ref_start: float,
                    reference_duration: float, window: tuple[float, float] | None,
                    band: float = 0.01, psi_start: float | None = None) -> Metrics:
    """Metrics of :class:`Metrics` from time series on a uniform grid ``t`` (s).

    ``psi_start`` (rad) is the heading the move starts from (default ``psi_d[0]``): it sets
    the direction in which ``overshoot`` is measured."""
    dt = float(t[1] - t[0])
    e = psi - psi_d
    at = arrival_time(t, psi, target, band)
    if window is not None:
        sel = (t >= window[0]) & (t <= window[1])
        sw = float(np.max(np.abs(s[sel]))) if sel.any() and np.isfinite(s).all() else math.nan
    else:
        sw = math.nan
    clipped = np.abs(u_cmd[:-1] - u[:-1]) > 1e-9 * max(1.0, float(np.max(np.abs(u))))
    p0 = float(psi_d[0]) if psi_start is None else float(psi_start)
    moving = t >= t_ref_start
    dev = psi[moving] - target
    move = target - p0
    if move != 0.0:
        over = max(0.0, float(np.max(math.copysign(1.0, move) * dev))) if dev.size else 0.0
    else:
        over = float(np.max(np.abs(dev))) if dev.size else 0.0
    t_hold = t_ref_start + max(reference_duration, at - t_ref_start if math.isfinite(at) else 0.0)
    hold = t >= t_hold - 1e-12 * max(1.0, abs(t_hold))
    if np.count_nonzero(hold) >= 2:
        th = t[hold]
        hold_tv = float(np.sum(np.abs(np.diff(u[hold]))) / (th[-1] - th[0]))
        hold_err = float(np.max(np.abs(psi[hold] - target)))
    else:
        hold_tv = hold_err = math.nan
    tv = float(np.sum(np.abs(np.diff(u))))
    return Metrics(
        arrival_time=at - t_ref_start if math.isfinite(at) else math.nan,
        reference_duration=float(reference_duration),
        overshoot=over,
        max_abs_s=float(np.max(np.abs(s))) if np.isfinite(s).all() else math.nan,
        max_abs_s_window=sw,
        rms_heading_error=float(np.sqrt(np.mean(e * e))),
        max_heading_error=float(np.max(np.abs(e))),
        peak_abs_u=float(np.max(np.abs(u))),
        peak_abs_u_cmd=float(np.max(np.abs(u_cmd))),
        time_in_saturation=float(np.count_nonzero(clipped) * dt),
        command_variation=tv,
        chattering_index=tv / float(t[-1] - t[0]),
        control_energy=float(np.sum(u[:-1] ** 2) * dt),
        hold_start=float(t_hold),
        hold_command_variation=hold_tv,
        hold_max_heading_error=hold_err,
    )


# ---------------------------------------------------------------------------- the plant
class _Stepper:
    """A plant compiled for the simulator: one call advances it over one sample interval.

    For a plant with ``derivative``, the right-hand side is traced with CasADi symbols (and
    checked against a numeric call); a CasADi integrator over the ``m`` steps of a sample
    (``rk``: RK4 at ``dt``; ``cvodes``: adaptive) is called through CasADi's low-overhead
    buffer interface. A plant with only ``step`` is called once per integration step.
    """

    def __init__(self, plant: Any, dt: float, method: str) -> None:
        self.plant = plant
        self.dt = dt
        self.method = method
        self.nx = len(plant.state_names)
        self.has_w = hasattr(plant, "exogenous")
        self.nw = int(np.shape(plant.exogenous(np.zeros(1)))[0]) if self.has_w else 0
        self._cache: dict[int, tuple[Any, ...]] = {}
        self._scaled: Any = None
        self.use_step = not hasattr(plant, "derivative")
        if self.use_step:
            if not hasattr(plant, "step"):
                raise InvalidParameterError("plant", plant, "an object with derivative(t, x, u)"
                                            " or step(t, x, u, h) (see tot_control.plants)")
            self.rhs = None
            self.kind = "step"
            return
        self.x = ca.SX.sym("x", self.nx)
        self.u = ca.SX.sym("u")
        self.t = ca.SX.sym("t")
        self.t0 = ca.SX.sym("t0")
        self.w = ca.SX.sym("w", self.nw)
        self.traced = self._trace()
        self.kind = "callback" if self.traced is None else "traced"
        if self.traced is None:  # not traceable: the numeric function through a callback
            self._cb = _NumericRhs(plant, self.nx, self.nw)
            xm, um, tm, t0m = (ca.MX.sym("x", self.nx), ca.MX.sym("u"), ca.MX.sym("t"),
                               ca.MX.sym("t0"))
            wm = ca.MX.sym("w", self.nw)
            ode = self._cb(tm + t0m, xm, um, wm)
            self.dae = {"x": xm, "p": ca.vertcat(um, t0m), "t": tm, "ode": ode}
            if self.nw:
                self.dae["u"] = wm
            self.rhs = ca.Function("rhs", [tm, xm, um, wm], [self._cb(tm, xm, um, wm)])
        else:
            ode = self.traced
            self.dae = {"x": self.x, "p": ca.vertcat(self.u, self.t0), "t": self.t,
                        "ode": ca.substitute(ode, self.t, self.t + self.t0)}
            if self.nw:
                self.dae["u"] = self.w
            self.rhs = ca.Function("rhs", [self.t, self.x, self.u, self.w], [ode])

    def _call_rhs(self, t: Any, x: Any, u: Any, w: Any) -> Any:
        if self.has_w:
            return self.plant.derivative(t, x, u, w)
        return self.plant.derivative(t, x, u)

    def _trace(self) -> Any:
        """The symbolic right-hand side, or None if tracing fails or disagrees numerically."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out = self._call_rhs(self.t, self.x, self.u, self.w)
                expr = ca.vertcat(*[ca.SX(e) if not isinstance(e, ca.SX) else e for e in out])
        except Exception:  # noqa: BLE001 - anything a user's function raises on symbols
            return None
        if expr.shape != (self.nx, 1):
            raise InvalidParameterError("plant.derivative", f"{expr.shape[0]} components",
                                        f"{self.nx} (one per state name)")
        f = ca.Function("rhs_check", [self.t, self.x, self.u, self.w], [expr])
        rng = np.random.default_rng(12345)
        x0 = np.asarray(self.plant.initial_state(0.3, 0.1), dtype=float)
        lo, hi = float(self.plant.u_min), float(self.plant.u_max)
        for k in range(3):
            t = 0.37 + 1.9 * k
            x = x0 + 0.05 * rng.standard_normal(self.nx)
            u = lo + (hi - lo) * (0.2 + 0.3 * k)
            w = (np.asarray(self.plant.exogenous(np.array([t])), dtype=float).reshape(-1)
                 if self.has_w else np.zeros(0))
            try:
                num = np.asarray(self._call_rhs(t, x, u, w), dtype=float).reshape(-1)
            except Exception:  # noqa: BLE001
                return None
            sym = np.asarray(f(t, x, u, w), dtype=float).reshape(-1)
            if num.shape != sym.shape or not np.allclose(sym, num, rtol=1e-9, atol=1e-12):
                return None
        return expr

    def bind(self, m: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The integrator over ``m`` steps through CasADi's buffer interface (cached):
        ``(evaluate, x_in, p_in, w_in, x_out)``; ``p_in = (u, t0)``, ``w_in`` the exogenous
        inputs step by step, ``x_out`` the states at ``t0 + dt, ..., t0 + m dt`` (step-major)."""
        got = self._cache.get(m)
        if got is not None:
            return got[1:]
        xin = np.zeros(self.nx)
        pin = np.zeros(2)
        win = np.zeros(max(self.nw * m, 1))
        xout = np.zeros(self.nx * m)
        if self.method == "rk":
            # one RK4 step of dt as a function, chained over the m steps of a sample by
            # mapaccum (linear in m; an integrator with an output grid and "simplify" rebuilds
            # every output from the start), as one SX function when the plant was traced
            F1 = ca.integrator("plant_step", "rk", self.dae, 0.0, [self.dt],
                               {"number_of_finite_elements": 1, "simplify": True})
            sym = ca.SX if self.traced is not None else ca.MX
            if self.traced is not None:
                F1 = F1.expand()
            x = sym.sym("x", self.nx)
            p = sym.sym("p", 2)
            w = sym.sym("w", self.nw)
            args = {"x0": x, "p": p}
            if self.nw:
                args["u"] = w
            step = ca.Function("plant_step", [x, p, w], [F1(**args)["xf"]])
            X0 = sym.sym("x0", self.nx)
            q = sym.sym("q", 2)
            W = sym.sym("W", self.nw, m)
            P = ca.vertcat(ca.repmat(q[0], 1, m), q[1] + self.dt * ca.DM(np.arange(m)).T)
            F = ca.Function("plant_chunk", [X0, q, W], [step.mapaccum("acc", m)(X0, P, W)])
            buf, ev = F.buffer()
            buf.set_arg(0, memoryview(xin))
            buf.set_arg(1, memoryview(pin))
            if self.nw:
                buf.set_arg(2, memoryview(win))
        else:
            grid = self.dt * np.arange(1, m + 1)
            F = ca.integrator("plant", "cvodes", self.dae, 0.0, grid,
                              {"abstol": 1e-12, "reltol": 1e-10, "max_num_steps": 100000})
            buf, ev = F.buffer()
            buf.set_arg(0, memoryview(xin))
            buf.set_arg(2, memoryview(pin))
            if self.nw:
                buf.set_arg(3, memoryview(win))
        buf.set_res(0, memoryview(xout))
        self._cache[m] = (buf, ev, xin, pin, win, xout)  # buf keeps the memory bound
        return ev, xin, pin, win, xout

    def advance(self, t0: float, x: np.ndarray, u: float, h: float) -> np.ndarray:
        """The state ``h`` seconds (any length > 0) after ``x`` at time ``t0`` under the held
        input ``u``: one CVODES run on the interval's time scaled to ``[0, 1]`` (tolerances
        1e-12, Adams; one integrator serves every ``h``), the exogenous inputs evaluated at the
        interval's middle; a step-only plant: one ``plant.step(t0, x, u, h)``."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if self.use_step:
            return np.asarray(self.plant.step(t0, x, u, h), dtype=float).reshape(-1)
        if self._scaled is None:
            self._scaled = self._scaled_integrator()
        w = (np.asarray(self.plant.exogenous(np.array([t0 + 0.5 * h])), dtype=float).reshape(-1)
             if self.nw else np.zeros(0))
        out = self._scaled(x0=x, p=np.concatenate([[u, t0, h], w]))
        return np.asarray(out["xf"], dtype=float).reshape(-1)

    def _scaled_integrator(self) -> Any:
        """CVODES on ``tau in [0, 1]``: ``dx/dtau = h f(t0 + h tau, x, u, w)``, parameters
        ``(u, t0, h, w)``."""
        sym = ca.SX if self.traced is not None else ca.MX
        x = sym.sym("x", self.nx)
        tau = sym.sym("tau")
        q = sym.sym("q", 3 + self.nw)
        u, t0, h, w = q[0], q[1], q[2], q[3:]
        dae = {"x": x, "p": q, "t": tau, "ode": h * self.rhs(t0 + h * tau, x, u, w)}
        return ca.integrator("plant_interval", "cvodes", dae, 0.0, [1.0],
                             {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 200000,
                              "linear_multistep_method": "adams"})

    def step_chunk(self, t0: float, x: np.ndarray, u: float, m: int) -> np.ndarray:
        """A step-only plant: ``m`` calls of ``plant.step``, states shape ``(m, nx)``."""
        out = np.empty((m, self.nx))
        xx = x
        for j in range(m):
            xx = np.asarray(self.plant.step(t0 + j * self.dt, xx, u, self.dt),
                            dtype=float).reshape(-1)
            out[j] = xx
        return out

    def derivatives(self, t: np.ndarray, X: np.ndarray, U: np.ndarray, W: np.ndarray
                    ) -> np.ndarray | None:
        """``dx/dt`` at every grid point, shape ``(N, nx)``; None for a step-only plant."""
        if self.rhs is None:
            return None
        n = t.size
        out = self.rhs.map(n)(t[None, :], X.T, U[None, :],
                              W if self.nw else np.zeros((0, n)))
        return np.asarray(out, dtype=float).T


class _NumericRhs(ca.Callback):
    """A plant's numeric ``derivative`` as a CasADi function (for untraceable functions)."""

    def __init__(self, plant: Any, nx: int, nw: int) -> None:
        ca.Callback.__init__(self)
        self.plant, self.nx, self.nw = plant, nx, nw
        # finite differences where an integrator asks for a Jacobian (CVODES' Newton
        # iteration: PlantIntegrator); the fixed-step path never does
        self.construct("plant_rhs", {"enable_fd": True})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> Any:
        return ca.Sparsity.dense((1, self.nx, 1, self.nw)[i], 1)

    def get_sparsity_out(self, i: int) -> Any:
        return ca.Sparsity.dense(self.nx, 1)

    def eval(self, arg: Any) -> list[Any]:
        t = float(arg[0])
        x = np.asarray(arg[1], dtype=float).reshape(-1)
        u = float(arg[2])
        if self.nw:
            w = np.asarray(arg[3], dtype=float).reshape(-1)
            out = self.plant.derivative(t, x, u, w)
        else:
            out = self.plant.derivative(t, x, u)
        return [ca.DM(np.asarray(out, dtype=float).reshape(-1))]


class PlantIntegrator:
    """A plant (the protocol of :mod:`tot_control.plants`, or a ``YawModel``: its exact plant)
    compiled once for exact steps of any length under a held input: the sampling loop of a
    caller whose samples are not on one grid (``tot_identify.synthesize_log``: uneven
    sampling, a log that ends when its excitation says so).

    :meth:`advance` integrates the plant's ``derivative`` by CVODES (tolerances 1e-12) on the
    interval's time scaled to ``[0, 1]``, so one integrator serves every interval length (a
    step-only plant: one ``step(t0, x, u, h)`` call). The input is applied as given: clip it to
    ``[plant.u_min, plant.u_max]`` first, as :func:`simulate` does.
    """

    def __init__(self, plant: Any) -> None:
        self.plant = _as_plant(plant)
        self._stepper = _Stepper(self.plant, 1.0, "cvodes")

    def advance(self, t0: float, x: Any, u: float, h: float) -> np.ndarray:
        """The state after ``h`` seconds (``> 0``) from ``x`` at time ``t0`` (s) under the held
        input ``u`` (the plant's input units).

        Raises
        ------
        DivergenceError
            The state became non-finite, or CVODES gave up on the interval (a state that
            diverges, as :func:`tot_vehicle.simulate` reports it).
        """
        try:
            xn = self._stepper.advance(float(t0), x, float(u), float(h))
        except RuntimeError as exc:
            raise DivergenceError(f"the integration failed on [{t0:.6g}, {t0 + h:.6g}] s "
                                  "(CVODES gave up: the plant's state diverges or is too "
                                  f"stiff): {str(exc).strip().splitlines()[-1]}") from None
        if not np.all(np.isfinite(xn)):
            raise DivergenceError(f"the plant's state is not finite at t = {t0 + h:.6g} s")
        return xn


def _as_plant(plant: Any) -> Any:
    if isinstance(plant, YawModel):
        return Plant.exact(plant)
    for attr in ("state_names", "u_min", "u_max", "initial_state", "outputs"):
        if not hasattr(plant, attr):
            raise InvalidParameterError("plant", plant, "a plant (the protocol of "
                                        f"tot_control.plants; missing {attr!r}) or a YawModel")
    return plant


def _as_reference(reference: Any, psi0: float | None) -> Any:
    if isinstance(reference, int | float | np.floating | np.integer) and not isinstance(
            reference, bool):
        return HeadingCommand(0.0 if psi0 is None else psi0, check_finite("reference",
                                                                          reference))
    if not (hasattr(reference, "at") and hasattr(reference, "duration")):
        raise InvalidParameterError("reference", reference, "a trajectory (duration and "
                                    "at(t), docs/api.md) or a target heading in rad")
    return reference


# ---------------------------------------------------------------------------- the loop
def simulate(plant: Any, controller: Any, reference: Any, t_end: float, *,
             dt: float = 1e-3, controller_dt: float | None = None, t_ref_start: float = 0.0,
             psi0: float | None = None, r0: float | None = None,
             x0: Any = None, noise: MeasurementNoise | None = None,
             metric_window: tuple[float, float] | None | str = "disturbance",
             band: float = 0.01, method: str = "rk", label: str = "") -> SimulationResult:
    """Simulate ``controller`` acting on ``plant`` to follow ``reference``.

    Parameters
    ----------
    plant : plant or YawModel
        Anything implementing the plant protocol (:mod:`tot_control.plants`): the uncertain
        1-DOF :class:`~tot_control.plant.Plant`, a :class:`~tot_control.plants.CallablePlant`,
        a :class:`~tot_control.plants.VehiclePlant`; a bare ``YawModel`` is its exact plant.
    controller : controller
        :class:`~tot_control.controllers.SMC`, :class:`~tot_control.controllers.STSMC`,
        :class:`~tot_control.controllers.PID`, :class:`~tot_control.autopilot.
        TimeOptimalAutopilot` or anything with ``initial_state()`` and
        ``update(state, psi, r, psi_d, r_d, rdot_d, dt) -> (u, s, state)``.
    reference : trajectory or float
        A trajectory (``duration`` in s and a vectorised ``at(t)`` with ``psi, r, rdot, u``,
        time from the start of the manoeuvre: any result of ``tot_closedform.plan``,
        ``tot_numeric``, ...) or a target heading (rad): a step command at ``t_ref_start``,
        taken by the shortest turn (:class:`HeadingCommand`).
    t_end : float
        Simulated time (s), ``> 0``.
    dt : float
        Integration step (s), ``> 0``; default 1 ms.
    controller_dt : float, optional
        Controller sample period (s), an integer multiple of ``dt``; default ``dt``.
    t_ref_start : float
        Simulation time (s) at which the manoeuvre starts.
    psi0, r0 : float, optional
        Initial true heading and rate (rad, rad/s); default: the reference's initial state
        (a step command: ``psi0 = 0``, ``r0 = 0``).
    x0 : sequence of float, optional
        The plant's full initial state (overrides ``psi0``, ``r0``).
    noise : MeasurementNoise, optional
        Measurement noise seen by the controller.
    metric_window : (float, float), None or "disturbance"
        Window (s) for ``max_abs_s_window``; "disturbance" uses the plant's disturbance window
        (a :class:`~tot_control.plant.Plant`'s), if any.
    band : float
        Arrival band (rad), default 0.01.
    method : {"rk", "cvodes"}
        CasADi integrator: fixed-step RK4 at ``dt`` (default) or adaptive CVODES.
    label : str
        Name of the run.

    Raises
    ------
    InvalidParameterError
        Bad settings (non-positive ``dt``, a ``controller_dt`` that is not a multiple of it, a
        plant that does not implement the protocol, ...).
    DivergenceError
        The plant's state became non-finite (or CVODES gave up on it).
    """
    plant = _as_plant(plant)
    t_end = check_finite("t_end", t_end)
    dt = check_positive("dt", dt, "s")
    if not t_end > 0.0:
        raise InvalidParameterError("t_end", t_end, "> 0 s")
    cdt = dt if controller_dt is None else check_finite("controller_dt", controller_dt)
    ratio = cdt / dt
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
        raise InvalidParameterError("controller_dt", controller_dt,
                                    f"a positive integer multiple of dt = {dt}")
    band = check_positive("band", band, "rad")
    if method not in ("rk", "cvodes"):
        raise InvalidParameterError("method", method, "'rk' or 'cvodes'")
    t_ref_start = check_finite("t_ref_start", t_ref_start)
    check_points("t_end", t_end, t_end / dt, f"steps of dt = {dt:g} s")
    n = int(round(t_end / dt))
    if n < 1:
        raise InvalidParameterError("t_end", t_end, f">= dt = {dt}")
    lag = _fastest_lag(plant)
    if method == "rk" and lag is not None and dt > lag:
        raise InvalidParameterError("dt", dt, f"<= the actuator time constant {lag} s "
                                    "(explicit RK4 is unstable beyond)")
    if x0 is not None:
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.size != len(plant.state_names) or not np.all(np.isfinite(x)):
            raise InvalidParameterError("x0", x0, f"{len(plant.state_names)} finite numbers "
                                        f"({', '.join(plant.state_names)})")
        psi0 = float(plant.outputs(x)[0])
    reference = _as_reference(reference, psi0)

    t = np.arange(n + 1) * dt
    ref = reference.at(t - t_ref_start)
    psi_d = np.asarray(ref.psi, dtype=float)
    r_d = np.asarray(ref.r, dtype=float)
    rdot_d = np.asarray(ref.rdot, dtype=float)
    u_ref = np.asarray(ref.u, dtype=float)

    if x0 is None:
        if psi0 is not None:
            p0 = check_finite("psi0", psi0)
        else:  # the reference's initial heading (a step command's heading before the step)
            p0 = reference.psi0 if isinstance(reference, HeadingCommand) else float(
                reference.at(np.asarray([0.0])).psi[0])
        v0 = (0.0 if isinstance(reference, HeadingCommand) else float(
            reference.at(np.asarray([0.0])).r[0])) if r0 is None else check_finite("r0", r0)
        x = np.asarray(plant.initial_state(p0, v0), dtype=float).reshape(-1)
    stepper = _Stepper(plant, dt, method)
    nx = stepper.nx
    W = (np.asarray(plant.exogenous(t[:-1] + 0.5 * dt), dtype=float).reshape(stepper.nw, n)
         if stepper.nw else None)

    nk = (n + m - 1) // m
    if noise is not None and (noise.psi_std > 0.0 or noise.r_std > 0.0):
        rng = np.random.default_rng(noise.seed)
        npsi = (rng.standard_normal(nk) * noise.psi_std).tolist()
        nr = (rng.standard_normal(nk) * noise.r_std).tolist()
    else:
        npsi = nr = [0.0] * nk

    umax, umin = float(plant.u_max), float(plant.u_min)
    psid_l, rd_l, rdd_l, t_l = psi_d.tolist(), r_d.tolist(), rdot_d.tolist(), t.tolist()
    outputs = plant.outputs
    state = controller.initial_state()
    update = controller.update
    cdt_eff = m * dt
    nw = stepper.nw
    Wf = None if W is None else W.T.reshape(-1)  # step-major: the w of step i at i*nw
    Xf = np.empty((n + 1) * nx)  # the states, time-major
    Xf[:nx] = x
    Us: list[float] = []
    UCs: list[float] = []
    step_only = stepper.use_step
    if not step_only:
        ev, xin, pin, win, xout = stepper.bind(m)
        xin[:] = x
        cur = xin
    else:
        cur = x

    def check(upto: int) -> None:  # the state is finite up to grid point ``upto``
        block = Xf[:(upto + 1) * nx].reshape(-1, nx)
        ok = np.all(np.isfinite(block), axis=1)
        if not ok.all():
            bad = int(np.argmin(ok))
            raise DivergenceError(f"the simulation diverged at t = {t_l[bad]:.4g} s (the "
                                  "plant's state became non-finite)")

    for k in range(nk):
        i = k * m
        mm = m if i + m <= n else n - i
        if not step_only and mm != m:  # the last, shorter sample interval
            x_last = xin.copy()
            ev, xin, pin, win, xout = stepper.bind(mm)
            xin[:] = x_last
            cur = xin
        ps, rs = outputs(cur)
        uc, _, state = update(state, float(ps) + npsi[k], float(rs) + nr[k], psid_l[i],
                              rd_l[i], rdd_l[i], cdt_eff)
        uc = float(uc)
        u = umax if uc > umax else (umin if uc < umin else uc)
        if u != u:  # a NaN command: nothing to apply (recorded as NaN in u_cmd)
            u = 0.0
        Us.append(u)
        UCs.append(uc)
        if step_only:
            chunk = stepper.step_chunk(t_l[i], cur, u, mm)
            Xf[(i + 1) * nx:(i + 1 + mm) * nx] = chunk.reshape(-1)
            cur = chunk[-1]
        else:
            pin[0] = u
            pin[1] = t_l[i]
            if nw:
                win[:] = Wf[i * nw:(i + mm) * nw]
            try:
                ev()
            except RuntimeError as exc:  # CVODES gave up (a diverging state)
                raise DivergenceError(f"the simulation diverged after t = {t_l[i]:.4g} s "
                                      "(the integrator failed: "
                                      f"{str(exc).strip().splitlines()[-1]})") from None
            Xf[(i + 1) * nx:(i + 1 + mm) * nx] = xout
            xin[:] = xout[-nx:]
        if k % 64 == 63:  # a non-finite state propagates: checking now and then suffices
            check(i + mm)
    check(n)
    X = Xf.reshape(n + 1, nx)
    reps = np.full(nk, m)
    reps[-1] = n - (nk - 1) * m
    U = np.append(np.repeat(Us, reps), Us[-1])
    UC = np.append(np.repeat(UCs, reps), UCs[-1])

    psi_a, r_a = (np.asarray(v, dtype=float) for v in outputs(X.T))
    D = stepper.derivatives(t, X, U, W if W is None else np.hstack([W, W[:, -1:]]))
    if D is None:
        rdot_a = np.gradient(r_a, t)
    else:
        rdot_a = np.asarray(outputs(D.T)[1], dtype=float)
    lam = getattr(controller, "lam", None)
    s = ((r_a - r_d) + lam * (psi_a - psi_d)) if lam is not None else np.full(n + 1, math.nan)
    d_a = (np.asarray(plant.disturbance_torque(t, None if W is None else np.hstack(
        [W, W[:, -1:]])), dtype=float) if hasattr(plant, "disturbance_torque")
        else np.zeros(n + 1))

    if metric_window == "disturbance":
        win = getattr(getattr(plant, "disturbance", None), "window", None)
    elif metric_window is None:
        win = None
    else:
        win = (float(metric_window[0]), float(metric_window[1]))  # type: ignore[index]
    duration = float(reference.duration)
    target = float(reference.at(np.asarray([duration])).psi[0])
    start = float(reference.at(np.asarray([-1.0 if duration == 0.0 else 0.0])).psi[0])
    metrics = compute_metrics(t, psi_a, psi_d, s, U, UC, target, t_ref_start, duration, win,
                              band, psi_start=start)
    info: dict[str, Any] = {"controller": getattr(controller, "name",
                                                  type(controller).__name__),
                            "plant": getattr(plant, "name", "") or type(plant).__name__,
                            "dt": dt, "controller_dt": cdt_eff, "t_end": float(t[-1]),
                            "t_ref_start": t_ref_start, "method": method,
                            "plant_rhs": stepper.kind}
    if lam is not None:
        info["lam"] = float(lam)
    for g in ("K", "K1", "K2", "phi", "Kp", "Ki", "Kd"):
        if getattr(controller, g, None) is not None:
            info[g] = float(getattr(controller, g))
    return SimulationResult(t=t, psi=psi_a, r=r_a, rdot=rdot_a, u=U, u_cmd=UC, psi_d=psi_d,
                            r_d=r_d, rdot_d=rdot_d, u_ref=u_ref, s=s, d=d_a, x=X,
                            state_names=tuple(plant.state_names), target=target,
                            metrics=metrics, label=label, info=info)


def _fastest_lag(plant: Any) -> float | None:
    """The shortest actuator time constant (s) the plant declares, if any."""
    from tot_closedform.actuator import Actuator

    from .plants import actuator_lag

    act = getattr(plant, "actuator", None)
    return actuator_lag(act) if isinstance(act, Actuator) else None
