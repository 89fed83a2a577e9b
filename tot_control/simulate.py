"""Fixed-step closed-loop simulation: RK4 plant, sampled controller with zero-order hold.

The plant (:class:`~tot_control.plant.Plant`) is integrated with the classical 4th-order
Runge-Kutta method at step ``dt`` (1 ms by default); the controller runs every
``controller_dt`` (an integer multiple of ``dt``), sees the (optionally noisy) state at its
sample instant, and its command is saturated at the true torque bounds and held until the next
sample. The reference is evaluated once, vectorised, on the whole grid; it starts at
``t_ref_start`` and holds its final state afterwards, so after the manoeuvre the controller
holds the target heading.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tot_closedform.errors import DivergenceError, InvalidParameterError, check_finite

from .controllers import Controller
from .plant import Plant

__all__ = ["MeasurementNoise", "Metrics", "SimulationResult", "simulate", "compute_metrics",
           "arrival_time", "chattering_index"]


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
class Metrics:
    """Scalar figures of merit of one simulation (SI units).

    Attributes
    ----------
    arrival_time : float
        Time (s, from the start of the manoeuvre) at which the heading enters the band
        ``|psi - psi_target| <= band`` and stays inside it until the end; ``nan`` if it is
        outside at the end.
    reference_duration : float
        Duration ``T*`` of the reference (s).
    max_abs_s : float
        ``max |s|`` over the whole run (rad/s), from the true (noise-free) state.
    max_abs_s_window : float
        ``max |s|`` inside the metric window (the disturbance window by default), ``nan`` if none.
    rms_heading_error, max_heading_error : float
        Of ``psi - psi_d`` (rad).
    peak_abs_u : float
        Largest applied ``|u|`` (N m).
    peak_abs_u_cmd : float
        Largest commanded ``|u|`` before saturation (N m).
    time_in_saturation : float
        Time (s) during which the command was clipped at a torque bound.
    chattering_index : float
        Total variation of the applied torque per second, ``sum |du| / T`` (N m/s).
    control_energy : float
        ``int u^2 dt`` (N^2 m^2 s).
    """

    arrival_time: float
    reference_duration: float
    max_abs_s: float
    max_abs_s_window: float
    rms_heading_error: float
    max_heading_error: float
    peak_abs_u: float
    peak_abs_u_cmd: float
    time_in_saturation: float
    chattering_index: float
    control_energy: float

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
        derivative at ``t[i]`` under the torque applied on ``[t[i], t[i+1])``.
    u : ndarray
        Applied (saturated, held) torque (N m); ``u[-1]`` repeats ``u[-2]``.
    u_cmd : ndarray
        Commanded torque before saturation (N m), held like ``u``.
    psi_d, r_d, rdot_d, u_ref : ndarray
        Reference heading, rate, acceleration and its (planned) torque.
    s : ndarray
        Sliding variable of eq. 34 from the true state (rad/s).
    d : ndarray
        Disturbance torque (N m).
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
    metrics: Metrics
    label: str = ""
    info: dict[str, Any] | None = None

    @property
    def heading_error(self) -> np.ndarray:
        """``psi - psi_d`` (rad)."""
        return self.psi - self.psi_d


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
                    band: float = 0.01) -> Metrics:
    """Metrics of :class:`Metrics` from time series on a uniform grid ``t`` (s)."""
    dt = float(t[1] - t[0])
    e = psi - psi_d
    at = arrival_time(t, psi, target, band)
    if window is not None:
        sel = (t >= window[0]) & (t <= window[1])
        sw = float(np.max(np.abs(s[sel]))) if sel.any() else math.nan
    else:
        sw = math.nan
    clipped = np.abs(u_cmd[:-1] - u[:-1]) > 1e-9 * max(1.0, float(np.max(np.abs(u))))
    return Metrics(
        arrival_time=at - t_ref_start if math.isfinite(at) else math.nan,
        reference_duration=float(reference_duration),
        max_abs_s=float(np.max(np.abs(s))),
        max_abs_s_window=sw,
        rms_heading_error=float(np.sqrt(np.mean(e * e))),
        max_heading_error=float(np.max(np.abs(e))),
        peak_abs_u=float(np.max(np.abs(u))),
        peak_abs_u_cmd=float(np.max(np.abs(u_cmd))),
        time_in_saturation=float(np.count_nonzero(clipped) * dt),
        chattering_index=chattering_index(t, u),
        control_energy=float(np.sum(u[:-1] ** 2) * dt),
    )


def simulate(plant: Plant, controller: Controller, reference: Any, t_end: float, *,
             dt: float = 1e-3, controller_dt: float | None = None, t_ref_start: float = 0.0,
             psi0: float | None = None, r0: float | None = None,
             noise: MeasurementNoise | None = None,
             metric_window: tuple[float, float] | None | str = "disturbance",
             band: float = 0.01, label: str = "") -> SimulationResult:
    """Simulate ``controller`` tracking ``reference`` on ``plant``.

    Parameters
    ----------
    plant : Plant
        True dynamics, disturbance and torque bounds.
    controller : Controller
        :class:`~tot_control.controllers.SMC`, :class:`~tot_control.controllers.STSMC`,
        :class:`~tot_control.controllers.PID` or anything with the same two methods.
    reference : Trajectory
        Anything with ``duration`` (s) and a vectorised ``at(t) -> (psi, r, rdot, u)``, time
        from the start of the manoeuvre (``tot_closedform.plan``).
    t_end : float
        Simulated time (s), ``> 0``.
    dt : float
        RK4 step (s), ``> 0``; default 1 ms.
    controller_dt : float, optional
        Controller sample period (s), an integer multiple of ``dt``; default ``dt``.
    t_ref_start : float
        Simulation time (s) at which the manoeuvre starts.
    psi0, r0 : float, optional
        Initial true state (rad, rad/s); default: the reference's initial state.
    noise : MeasurementNoise, optional
        Measurement noise seen by the controller.
    metric_window : (float, float), None or "disturbance"
        Window (s) for ``max_abs_s_window``; "disturbance" uses the plant's disturbance window.
    band : float
        Arrival band (rad), default 0.01.
    label : str
        Name of the run.
    """
    t_end = check_finite("t_end", t_end)
    dt = check_finite("dt", dt)
    if not dt > 0.0:
        raise InvalidParameterError("dt", dt, "> 0 s")
    if not t_end > 0.0:
        raise InvalidParameterError("t_end", t_end, "> 0 s")
    cdt = dt if controller_dt is None else check_finite("controller_dt", controller_dt)
    ratio = cdt / dt
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
        raise InvalidParameterError("controller_dt", controller_dt,
                                    f"a positive integer multiple of dt = {dt}")
    band = check_finite("band", band)
    if not band > 0.0:
        raise InvalidParameterError("band", band, "> 0 rad")
    t_ref_start = check_finite("t_ref_start", t_ref_start)
    n = int(round(t_end / dt))
    if n < 1:
        raise InvalidParameterError("t_end", t_end, f">= dt = {dt}")

    t = np.arange(n + 1) * dt
    ref = reference.at(t - t_ref_start)
    psi_d = np.asarray(ref.psi, dtype=float)
    r_d = np.asarray(ref.r, dtype=float)
    rdot_d = np.asarray(ref.rdot, dtype=float)
    u_ref = np.asarray(ref.u, dtype=float)

    # Time-dependent plant data at the RK4 stages: start and middle of each step from the
    # half-step grid, the end of step i just before t[i+1] (left limit), so that a disturbance
    # switching on or off on a grid point acts on whole steps (no first-order error).
    th = np.arange(2 * n + 1) * (0.5 * dt)
    al, aa, bb = plant.coefficients(th)
    dd = plant.disturbance(th)
    te = t[1:] - 1e-9 * dt
    ale, aae, bbe = plant.coefficients(te)
    dde = plant.disturbance(te)
    A = aa.tolist()
    B = bb.tolist()
    IA = (1.0 / al).tolist()
    Dl = dd.tolist()
    Ae, Be, IAe, De = aae.tolist(), bbe.tolist(), (1.0 / ale).tolist(), dde.tolist()

    nk = n // m + 1
    if noise is not None and (noise.psi_std > 0.0 or noise.r_std > 0.0):
        rng = np.random.default_rng(noise.seed)
        npsi = (rng.standard_normal(nk) * noise.psi_std).tolist()
        nr = (rng.standard_normal(nk) * noise.r_std).tolist()
    else:
        npsi = nr = [0.0] * nk

    psid_l, rd_l, rdd_l = psi_d.tolist(), r_d.tolist(), rdot_d.tolist()
    psi = float(psid_l[0]) if psi0 is None else check_finite("psi0", psi0)
    r = float(rd_l[0]) if r0 is None else check_finite("r0", r0)
    umax, umin = plant.u_max, plant.u_min
    cdt_eff = m * dt

    PSI = [0.0] * (n + 1)
    R = [0.0] * (n + 1)
    U = [0.0] * (n + 1)
    UC = [0.0] * (n + 1)
    state = controller.initial_state()
    update = controller.update
    h = dt
    h2 = 0.5 * dt
    h6 = dt / 6.0
    u = uc = 0.0
    k = 0
    for i in range(n):
        PSI[i] = psi
        R[i] = r
        if i % m == 0:
            uc, _, state = update(state, psi + npsi[k], r + nr[k], psid_l[i], rd_l[i], rdd_l[i],
                                  cdt_eff)
            k += 1
            u = umax if uc > umax else (umin if uc < umin else uc)
        U[i] = u
        UC[i] = uc
        j = 2 * i
        a0, b0, i0, d0 = A[j], B[j], IA[j], Dl[j]
        a1, b1, i1, d1 = A[j + 1], B[j + 1], IA[j + 1], Dl[j + 1]
        a2, b2, i2, d2 = Ae[i], Be[i], IAe[i], De[i]
        k1 = a0 * r * abs(r) + b0 * r + (u + d0) * i0
        r2 = r + h2 * k1
        k2 = a1 * r2 * abs(r2) + b1 * r2 + (u + d1) * i1
        r3 = r + h2 * k2
        k3 = a1 * r3 * abs(r3) + b1 * r3 + (u + d1) * i1
        r4 = r + h * k3
        k4 = a2 * r4 * abs(r4) + b2 * r4 + (u + d2) * i2
        psi += h6 * (r + 2.0 * r2 + 2.0 * r3 + r4)
        r += h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not (math.isfinite(psi) and math.isfinite(r)):
            raise DivergenceError(f"the simulation diverged at t = {t[i + 1]:.4g} s")
    PSI[n], R[n], U[n], UC[n] = psi, r, u, uc

    psi_a = np.asarray(PSI)
    r_a = np.asarray(R)
    u_a = np.asarray(U)
    uc_a = np.asarray(UC)
    al0, a0v, b0v = al[::2], aa[::2], bb[::2]
    d_a = dd[::2]
    rdot_a = a0v * r_a * np.abs(r_a) + b0v * r_a + (u_a + d_a) / al0
    s = (r_a - r_d) + controller.lam * (psi_a - psi_d)

    if metric_window == "disturbance":
        win = plant.disturbance.window
    elif metric_window is None:
        win = None
    else:
        win = (float(metric_window[0]), float(metric_window[1]))  # type: ignore[index]
    target = float(psi_d[-1]) if t[-1] >= t_ref_start + reference.duration else float(
        reference.at(np.asarray([reference.duration])).psi[0])
    metrics = compute_metrics(t, psi_a, psi_d, s, u_a, uc_a, target, t_ref_start,
                              float(reference.duration), win, band)
    info = {"controller": getattr(controller, "name", type(controller).__name__),
            "dt": dt, "controller_dt": cdt_eff, "t_end": float(t[-1]),
            "t_ref_start": t_ref_start, "lam": controller.lam}
    for g in ("K", "K1", "K2", "phi", "Kp", "Ki", "Kd"):
        if hasattr(controller, g) and getattr(controller, g) is not None:
            info[g] = float(getattr(controller, g))
    return SimulationResult(t=t, psi=psi_a, r=r_a, rdot=rdot_a, u=u_a, u_cmd=uc_a, psi_d=psi_d,
                            r_d=r_d, rdot_d=rdot_d, u_ref=u_ref, s=s, d=d_a, metrics=metrics,
                            label=label, info=info)
