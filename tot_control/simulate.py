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

import numpy as np

from tot_closedform.errors import (
    ActuatorModelWarning,
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_points,
    check_positive,
    check_times,
)
from tot_closedform.trajectory import TrajectoryState

from .integrate import PlantIntegrator, _as_plant, _Stepper, delay_of, initial_command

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
        a :class:`~tot_control.plants.VehiclePlant`; a bare ``YawModel`` is its exact plant
        (``Plant.exact``: behind the model's actuator).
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
    _warn_if_slower(plant, controller)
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
    # a dead time: the command given at grid step g acts from g dt + delay = (g + q) dt + rho
    delay = delay_of(plant)
    q_steps = int(math.floor(delay / dt + 1e-9))
    rho = delay - q_steps * dt
    if rho <= 1e-9 * dt:
        rho = 0.0
    elif dt - rho <= 1e-9 * dt:
        q_steps, rho = q_steps + 1, 0.0
    stepper = _Stepper(plant, dt, method, split=rho)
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
    # the input acting on every step: Ub on [s dt + rho, (s + 1) dt), Ua before the split
    held0 = initial_command(plant, x) if delay > 0.0 else 0.0
    Ub = np.full(n + 1, held0)
    Ua = np.full(n + 1, held0)
    UCs: list[float] = []
    step_only = stepper.use_step
    if not step_only:
        ev, xin, uin, tin, win, xout = stepper.bind(m)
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
            ev, xin, uin, tin, win, xout = stepper.bind(mm)
            xin[:] = x_last
            cur = xin
        ps, rs = outputs(cur)
        uc, _, state = update(state, float(ps) + npsi[k], float(rs) + nr[k], psid_l[i],
                              rd_l[i], rdd_l[i], cdt_eff)
        uc = float(uc)
        u = umax if uc > umax else (umin if uc < umin else uc)
        if u != u:  # a NaN command: nothing to apply (recorded as NaN in u_cmd)
            u = 0.0
        UCs.append(uc)
        s0 = i + q_steps  # the steps this command acts on (until the next one acts)
        last = k == nk - 1
        Ub[s0:None if last else s0 + m] = u
        if rho > 0.0:
            Ua[s0 + 1:None if last else s0 + 1 + m] = u
        if not rho > 0.0:
            Ua[i:i + mm] = Ub[i:i + mm]
        if step_only:
            chunk = stepper.step_chunk(t_l[i], cur, Ua[i:i + mm], Ub[i:i + mm], mm)
            Xf[(i + 1) * nx:(i + 1 + mm) * nx] = chunk.reshape(-1)
            cur = chunk[-1]
        else:
            uin[0::2] = Ua[i:i + mm]
            uin[1::2] = Ub[i:i + mm]
            tin[0] = t_l[i]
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
    U = Ub.copy()  # the command acting on each step (after the dead time)
    U[-1] = U[-2]
    UC = np.append(np.repeat(UCs, reps), UCs[-1])
    U_first = Ua if rho > 0.0 else U  # acting just after each grid point

    psi_a, r_a = (np.asarray(v, dtype=float) for v in outputs(X.T))
    D = stepper.derivatives(t, X, U_first, W if W is None else np.hstack([W, W[:, -1:]]))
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


def controller_actuator(controller: Any) -> tuple[bool, Any]:
    """``(known, actuator)``: the actuator a controller accounts for (a
    ``TimeOptimalAutopilot``'s resolved one, else its model's ``actuator``; None: ideal);
    ``known`` is False for a controller that exposes no model."""
    design = getattr(controller, "design", None)
    if design is not None and hasattr(design, "actuator"):
        return True, design.actuator
    model = getattr(controller, "model_hat", None)
    if model is None:
        return False, None
    return True, getattr(model, "actuator", None)


def _warn_if_slower(plant: Any, controller: Any) -> None:
    """Warn (``ActuatorModelWarning``) when the plant's actuator is slower than the
    controller's model of it (``tot_control.plants.actuator_slower``)."""
    from tot_closedform.actuator import Actuator

    from .plants import actuator_slower

    act = getattr(plant, "actuator", None)
    if not isinstance(act, Actuator):
        return
    known, model_act = controller_actuator(controller)
    if not known:
        return
    why = actuator_slower(act, model_act, float(getattr(plant, "rudder_per_input", 1.0)))
    if why:
        warnings.warn(f"the plant's actuator is slower than the controller's model of it: "
                      f"{why}", ActuatorModelWarning, stacklevel=3)


def _fastest_lag(plant: Any) -> float | None:
    """The shortest actuator time constant (s) the plant declares, if any."""
    from tot_closedform.actuator import Actuator

    from .plants import actuator_lag

    act = getattr(plant, "actuator", None)
    return actuator_lag(act) if isinstance(act, Actuator) else None
