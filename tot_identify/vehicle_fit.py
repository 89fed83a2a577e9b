"""Output-error identification of the coupled vehicle from logs: :func:`fit_vehicle`, a front
end of the engine of :mod:`tot_identify.engine` (``docs/identification.md``, section 13).

The model is :mod:`tot_vehicle.dynamics` (the ONE dynamics definition) with a chosen subset of
the hydrodynamic coefficients free and every other one held at a prior vehicle's; the rigid-body
and added-mass terms are always the prior's (from ``v, r`` data only ``M^-1 D`` and ``M^-1 B``
are identifiable). What the logs say directly is taken from them, not from the prior: the
operating speed (the logged surge), the rudder limit (the logged rudder), the sign of the
rudder (its effect on the yaw rate) and the fin's lag. Free coefficients the logs do not
determine (small singular values of the scaled Jacobian) are held at the prior's values and
named, or, with a declared prior uncertainty, estimated by maximum a posteriori.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.actuator import Actuator
from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_times,
)
from tot_closedform.trajectory import Phase, TrajectoryState
from tot_numeric.ipopt import captured_stderr
from tot_vehicle import Vehicle, VehicleState
from tot_vehicle.dynamics import (
    PARAMETER_NAMES,
    body_accelerations,
    coefficients_from_vector,
    mass_matrix,
    rudder_force_moment,
)

from . import engine
from .engine import CvodesChain, LogData, OutputErrorModel, Parameter, rk4t
from .fit import _AT_NOISE, _MISFIT
from .log import Log
from .result import IdentificationResult, LogResiduals, frozen_mapping
from .trajectory import hold_phases, hold_switch_times, unwrap_heading

__all__ = ["DEFAULT_COEFFICIENTS", "FITTABLE_COEFFICIENTS", "LINEAR_COEFFICIENTS", "OUTPUTS",
           "QUADRATIC_COEFFICIENTS", "SURGE_COEFFICIENTS", "FittedVehicleTrajectory",
           "fit_vehicle"]

LINEAR_COEFFICIENTS = ("Y_uv", "Y_ur", "N_uv", "N_ur", "Y_uud", "N_uud")
"""The default free set: the linear sway and yaw damping and the rudder terms."""
QUADRATIC_COEFFICIENTS = ("Y_vv", "Y_rr", "N_vv", "N_rr")
"""The quadratic cross-flow terms, free on request."""
SURGE_COEFFICIENTS = ("X_uu", "X_vr", "X_rr")
"""The surge equation's terms, free on request (the trim thrust follows ``X_uu`` at the
operating speed)."""
FITTABLE_COEFFICIENTS = LINEAR_COEFFICIENTS + QUADRATIC_COEFFICIENTS + SURGE_COEFFICIENTS
"""Every coefficient :func:`fit_vehicle` can free (the others are held at the prior's)."""
DEFAULT_COEFFICIENTS = LINEAR_COEFFICIENTS + ("Y_vv", "N_rr") + SURGE_COEFFICIENTS
"""The default free set: the linear terms, the pure sway and yaw cross-flow terms and the surge
equation (with the speed and the lag, what a vehicle whose equations differ from tot's needs
for planning; what the logs do not determine is held, ``hold="auto"``)."""
OUTPUTS = ("psi", "r", "v", "surge")
"""The measured outputs (``surge`` only when its equation is fitted, ``surge="model"``)."""
SURGE_MODES = ("model", "measured")
ACTUATOR_CHOICES = ("auto", "ideal", "lag", "rate")

# the sign rules of tot_vehicle.Vehicle's validation: name -> ("<= 0" | ">= 0")
_NONPOSITIVE = ("Y_uv", "Y_vv", "N_rr", "N_ur", "X_uu")
_PRIOR_FACTOR = 10.0  # a fitted coefficient this far from the prior's is worth a warning


# ---------------------------------------------------------------------------------- the model
class _VehicleModel(OutputErrorModel):
    """The coupled model's step with the free coefficients as ``theta`` (and the fin's lag
    as its last entry when fitted). States ``(surge, v, r, psi)`` (the surge an output) or
    ``(v, r, psi)`` with the logged surge as an input (linear between the samples); with a lag
    the applied rudder ``delta`` is the last state."""

    def __init__(self, prior: Vehicle, free: tuple[str, ...], parameters: tuple[Parameter, ...],
                 sign: float, lag: bool, surge_measured: bool, scales: np.ndarray,
                 first: int) -> None:
        self.prior = prior
        self.free = free
        self.parameters = parameters
        self.sign = sign
        self.lag = lag
        names = [q.name for q in parameters]
        self._iT = names.index("time_constant") if lag else None
        # the rate limit as rho = 1/R >= 0 (after the lag): fit_vehicle(actuator="rate")
        self._iR = names.index("rho") if lag and "rho" in names else None
        self.measured = surge_measured
        base = ("v", "r", "psi") if surge_measured else ("surge", "v", "r", "psi")
        self.state_names = (*base, "delta") if lag else base
        self.dependent_initial = (len(self.state_names) - 1,) if lag else ()
        self.output_names = ("psi", "r", "v") if surge_measured else OUTPUTS
        ix = {n: i for i, n in enumerate(self.state_names)}
        self.output_states = tuple(ix[o] for o in self.output_names)
        self._scales = scales
        self._first = first
        self._prior_vec = prior.parameter_vector()
        self._sim_chain: CvodesChain | None = None

    # the coefficients as symbols ------------------------------------------------------------
    def _coefficients(self, th: Any) -> Any:
        p: list[Any] = [float(q) for q in self._prior_vec]
        for j, n in enumerate(self.free):
            p[PARAMETER_NAMES.index(n)] = th[j]
        names = [q.name for q in self.parameters]
        if "X_uu" in self.free or "U0" in names:   # the trim thrust: straight running at U0
            U0 = th[names.index("U0")] if "U0" in names else self.prior.U0
            X_uu = th[self.free.index("X_uu")] if "X_uu" in self.free else self.prior.X_uu
            p[PARAMETER_NAMES.index("X_prop")] = -X_uu * U0 * U0
        return coefficients_from_vector(p)

    def step(self, nsub: int) -> ca.Function:
        nx = len(self.state_names)
        x = ca.SX.sym("x", nx)
        u = ca.SX.sym("u", 3)            # command (held); surge at both ends (measured)
        h = ca.SX.sym("h")
        th = ca.SX.sym("theta", len(self.parameters))
        c = self._coefficients(th)
        q = self.sign * u[0]             # the rudder the command drives to
        meas = self.measured

        def surge_at(tau: Any, z: Any) -> Any:
            return u[1] + (u[2] - u[1]) * tau / h if meas else z[0]

        if not self.lag:
            def f(tau: Any, z: Any) -> Any:
                us = surge_at(tau, z)
                v, r = (z[0], z[1]) if meas else (z[1], z[2])
                ud, vd, rd = body_accelerations(us, v, r, q, c)
                return ca.vertcat(vd, rd, r) if meas else ca.vertcat(ud, vd, rd, r)

            return ca.Function("vehicle_step", [x, u, h, th], [rk4t(f, x, h, nsub)])
        # the fin's lag, exactly: delta(tau) = q + d0 E(tau); with the rudder's gain G(surge)
        # on (v', r'), W = (v, r) + T G (delta - q) has the smooth derivative
        # acc(surge, v, r; q) + T G'(surge) surge' d0 E (docs/identification.md, "The
        # actuator's lag")
        T = th[self._iT]
        Tg = ca.fmax(T, 1e-12)
        m11, m12, m21, m22 = mass_matrix(c)
        det = m11 * m22 - m12 * m21
        Yd, Nd = rudder_force_moment(1.0, 1.0, c)       # per unit u^2 and rudder
        g1 = ca.vertcat((m22 * Yd - m12 * Nd) / det, (m11 * Nd - m21 * Yd) / det)

        def G(us: Any) -> Any:          # the rudder's gain on (v', r'): u^2 M^-1 (Y, N)_delta
            return us * us * g1

        def dG(us: Any) -> Any:
            return 2.0 * us * g1
        off = 0 if meas else 1          # where (v, r) sit in the RK4 state

        def lagged(xs: Any, t0: Any, tau: Any) -> Any:
            """The lag's piece from the full state ``xs`` at ``t0`` over ``tau``."""
            d0 = xs[-1] - q
            us0 = surge_at(t0, xs)
            g0r = G(us0)[1]

            def fw(s: Any, z: Any) -> Any:
                us = surge_at(t0 + s, z)
                E = ca.exp(-s / Tg)
                Gs = G(us)
                vr = z[off:off + 2] - T * Gs * d0 * E
                ud, vd, rd = body_accelerations(us, vr[0], vr[1], q, c)
                usd = (u[2] - u[1]) / h if meas else ud
                Wd = ca.vertcat(vd, rd) + T * dG(us) * usd * d0 * E
                head = [] if meas else [ud]
                # psi' = r: the part of the boundary layer with the gain at the piece's start
                # is integrated exactly below, the rest (small where E is steep) by RK4
                return ca.vertcat(*head, Wd, z[off + 1] - T * (Gs[1] - g0r) * d0 * E)

            vr0 = xs[off:off + 2] + T * G(us0) * d0
            z0 = ca.vertcat(*([] if meas else [xs[0]]), vr0, xs[off + 2])
            zh = rk4t(fw, z0, tau, nsub)
            Eh = ca.exp(-tau / Tg)
            ush = surge_at(t0 + tau, zh)
            vrh = zh[off:off + 2] - T * G(ush) * d0 * Eh
            psih = zh[off + 2] - T * d0 * g0r * T * (1.0 - Eh)
            return ca.vertcat(*([] if meas else [zh[0]]), vrh, psih, q + d0 * Eh)

        if self._iR is None:
            out = lagged(x, 0.0, h)
        else:
            # the rate limit: while |q - delta| > T R the rudder ramps at R (delta linear in
            # time), then the lag; the interval is split exactly where the ramp ends, so each
            # piece is smooth (docs/identification.md, "The rate limit from the command")
            rho = th[self._iR]
            Rg = 1.0 / ca.fmax(rho, 1e-12)
            dk = x[-1]
            gap = q - dk
            sg = ca.sign(gap)
            t1 = ca.fmin(ca.fmax(ca.fabs(gap) * rho - T, 0.0), h)

            def fr(s: Any, z: Any) -> Any:
                us = surge_at(s, z)
                v, r = (z[0], z[1]) if meas else (z[1], z[2])
                ud, vd, rd = body_accelerations(us, v, r, dk + sg * Rg * s, c)
                return ca.vertcat(vd, rd, r) if meas else ca.vertcat(ud, vd, rd, r)

            z1 = rk4t(fr, x[:-1], t1, nsub)
            out = lagged(ca.vertcat(z1, dk + sg * Rg * t1), t1, h - t1)
        return ca.Function("vehicle_lag_step", [x, u, h, th], [out])

    # the independent re-simulation -----------------------------------------------------------
    def vehicle(self, theta: np.ndarray) -> Vehicle:
        """The prior with ``theta``'s coefficients (and actuator: sign, lag)."""
        vals = {n: float(v) for n, v in zip(self.free, theta, strict=False)}
        names = [q.name for q in self.parameters]
        if "U0" in names:
            vals["U0"] = float(theta[names.index("U0")])
        T = float(theta[self._iT]) if self.lag else 0.0
        T = T if T >= 1e-9 else 0.0      # below: no lag (the re-simulation's stiffness)
        rho = float(theta[self._iR]) if self._iR is not None else 0.0
        act = Actuator(sign=int(self.sign), time_constant=T,
                       rate_limit=1.0 / rho if rho > 0.0 else None)
        return self.prior.replace(**vals, actuator=None if act == Actuator() else act)

    def simulate(self, theta: np.ndarray, log: LogData, x0: np.ndarray) -> np.ndarray:
        """:func:`tot_vehicle.simulate` (CVODES restarted at every command change and actuator
        instant) of the fitted vehicle under the logged commands; with the surge measured, CVODES
        of the sway-yaw equations under the logged surge (linear between the samples)."""
        try:
            veh = self.vehicle(theta)
        except InvalidParameterError as exc:
            raise DivergenceError(f"the fitted coefficients are not a vehicle: {exc}") from None
        if self.measured:
            return self._measured_chain(veh, log, x0)
        keep = np.concatenate([[0], np.flatnonzero(np.diff(log.u[0, :-1]) != 0.0) + 1])
        sched = [(float(log.t[k]), float(log.u[0, k])) for k in keep]
        dmax = max(veh.delta_max, float(np.max(np.abs(log.u[0]))) * (1.0 + 1e-12))
        plain = veh.replace(delta_max=dmax)
        full = [float(x0[0]), float(x0[1]), float(x0[2]), float(x0[3]), 0.0, 0.0,
                float(x0[4]) if self.lag else 0.0]
        if plain.has_rudder_state:
            full[6] = min(max(full[6], -dmax), dmax)
        # (CVODES warns on stderr when a restart at a ramp's end falls within ulps of a
        # sample, "t + h = t", and goes on: the verification judges the result)
        with captured_stderr():
            sim = plain.simulate(sched, float(log.t[-1]), x0=full, schedule="times")
        st = sim.at(log.t)
        rows = [st.surge, st.v, st.r, st.psi] + ([st.delta] if self.lag else [])
        return np.vstack(rows)

    def _measured_chain(self, veh: Vehicle, log: LogData, x0: np.ndarray) -> np.ndarray:
        if self._sim_chain is None:
            nx = len(self.state_names)
            x = ca.SX.sym("x", nx)
            u = ca.SX.sym("u", 3)
            p = ca.SX.sym("p", len(PARAMETER_NAMES) + 2)     # coefficients, sign, 1/T
            s = ca.SX.sym("s")
            c = coefficients_from_vector(p)
            us = u[1] + (u[2] - u[1]) * s
            q = p[-2] * u[0]
            d = x[3] if self.lag else q
            _, vd, rd = body_accelerations(us, x[0], x[1], d, c)
            rows = [vd, rd, x[1]] + ([p[-1] * (q - x[3])] if self.lag else [])
            self._sim_chain = CvodesChain(ca.Function("sway_yaw", [x, u, p, s],
                                                      [ca.vertcat(*rows)]))
        T = veh.T_delta or 0.0
        if self.lag and T < 1e-9:
            raise DivergenceError("a lag below 1e-9 s with the surge measured: fit with "
                                  "actuator='ideal'")
        pv = np.concatenate([veh.parameter_vector(), [float(self.sign),
                                                      1.0 / T if self.lag else 0.0]])
        return self._sim_chain(log.t, log.u, pv, x0)

    # the rest -------------------------------------------------------------------------------
    def state_scales(self, logs: Sequence[LogData]) -> np.ndarray:
        return self._scales

    def initial_nodes(self, log: LogData, theta: np.ndarray) -> np.ndarray:
        rows = {o: log.y[j] for j, o in enumerate(self.output_names)}
        out = [rows[n] for n in self.state_names if n != "delta"]
        if self.lag:
            y = self.sign * log.u[0]
            if self._iR is None:
                out.append(np.concatenate([[y[0]], y[:-1]]))
            else:   # the fin's angle under the start's lag and rate limit (closed form)
                from .actuator_fit import held

                out.append(held(float(y[0]), y[:-1], log.h, float(theta[self._iT]),
                                float(theta[self._iR])))
        return np.vstack(out)

    def initial_relation(self) -> ca.Function | None:
        """The fin at rest at the log's start, on the rudder that holds the initial yaw rate
        (``r' = 0``; 0 in straight running): a free start would trade against a vanishing lag
        (docs/identification.md, "The actuator's lag")."""
        if not self.lag:
            return None
        nx = len(self.state_names)
        x = ca.SX.sym("x0", nx)
        u = ca.SX.sym("u0", 3)
        th = ca.SX.sym("theta", len(self.parameters))
        c = self._coefficients(th)
        us = u[1] if self.measured else x[0]
        v, r = (x[0], x[1]) if self.measured else (x[1], x[2])
        _, _, r0 = body_accelerations(us, v, r, 0.0, c)
        _, _, r1 = body_accelerations(us, v, r, 1.0, c)
        return ca.Function("at_rest", [x, u, th], [-r0 / (r1 - r0)])

    def kinks(self, log: LogData, X: np.ndarray, band: np.ndarray) -> np.ndarray:
        out = np.zeros(X.shape[1] - 1, dtype=bool)
        for name in ("v", "r"):
            i = self.state_names.index(name)
            a, b = X[i, :-1], X[i, 1:]
            out |= (a * b < 0.0) | (np.minimum(np.abs(a), np.abs(b)) < band[i])
        return out

    def first_substeps(self, theta: np.ndarray, logs: Sequence[LogData]) -> int:
        return self._first


# ---------------------------------------------------------------------------------- trajectory
@dataclass(frozen=True, eq=False)
class FittedVehicleTrajectory:
    """The fitted vehicle simulated over one log from its fitted initial state under the
    logged commands (zero-order hold): the trajectory interface of ``docs/api.md``. ``at(t)``
    is the yaw reference (``psi, r, rdot`` and the rudder angle), :meth:`state_at` the vehicle's
    full state; both from the re-simulation (CVODES), independent of the NLP's discretisation.

    Attributes
    ----------
    vehicle : tot_vehicle.Vehicle
        The fitted vehicle (with its actuator).
    t_start : float
        The log's first sample time (s, the log's clock).
    sample_times : (N,) ndarray
        Sample times (s, from the start).
    command : (N,) ndarray
        The logged rudder command (rad), held from each sample to the next.
    surge, v, r, psi : (N,) ndarray
        The fitted states at the samples (m/s, m/s, rad/s, rad continuous).
    delta : (N,) ndarray
        The applied rudder angle at the samples (rad).
    name : str
        The log's name.
    """

    vehicle: Vehicle
    t_start: float
    sample_times: np.ndarray
    command: np.ndarray
    surge: np.ndarray
    v: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    delta: np.ndarray
    name: str = ""

    @property
    def duration(self) -> float:
        """The log's length (s)."""
        return float(self.sample_times[-1])

    @cached_property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s, from the start) at which the logged command changes."""
        return hold_switch_times(self.sample_times, self.command)

    @cached_property
    def phases(self) -> tuple[Phase, ...]:
        """One ``"hold"`` phase per run of constant logged command (``u`` in rad)."""
        return hold_phases(self.sample_times, self.command, self.r, self.psi)

    @cached_property
    def _simulation(self) -> Any:
        ts = self.sample_times
        keep = np.concatenate([[0], np.flatnonzero(np.diff(self.command[:-1]) != 0.0) + 1])
        sched = [(float(ts[k]), float(self.command[k])) for k in keep]
        dmax = max(self.vehicle.delta_max, float(np.max(np.abs(self.command))) * (1 + 1e-12))
        veh = self.vehicle.replace(delta_max=dmax)
        x0 = [float(self.surge[0]), float(self.v[0]), float(self.r[0]), float(self.psi[0]),
              0.0, 0.0, float(self.delta[0]) if veh.has_rudder_state else 0.0]
        return veh.simulate(sched, float(ts[-1]), x0=x0, schedule="times")

    def state_at(self, t: float | np.ndarray) -> VehicleState:
        """The vehicle's state at time(s) ``t`` (s from the start), vectorised and exact;
        held at the boundary state outside the log.

        Raises
        ------
        InvalidParameterError
            For a time that is not finite."""
        tq = check_times(t)
        return self._simulation.at(np.clip(tq, 0.0, self.duration))

    def at(self, t: float | np.ndarray) -> TrajectoryState:
        """The yaw reference at time(s) ``t``: ``psi, r``, the yaw acceleration ``rdot``
        and the rudder angle applied ``u``; outside ``[0, duration)`` the boundary state is
        held with ``rdot = 0`` and the boundary rudder (``docs/api.md``)."""
        tq = check_times(t)
        st = self.state_at(tq)
        d = self.vehicle.derivatives(st, st.delta)
        inside = (tq >= 0.0) & (tq < self.duration)
        rdot = np.where(inside, np.asarray(d[2], dtype=float), 0.0)
        u = np.where(tq < 0.0, self.delta[0], np.where(inside, np.asarray(st.delta, float),
                                                        self.delta[-1]))
        shape = tq.shape
        return TrajectoryState(np.asarray(st.psi, dtype=float).reshape(shape),
                               np.asarray(st.r, dtype=float).reshape(shape),
                               np.asarray(rdot, dtype=float).reshape(shape),
                               np.asarray(u, dtype=float).reshape(shape))


# ---------------------------------------------------------------------------------- helpers
def _prepare(logs: Any, measured: bool) -> list[tuple[LogData, Log]]:
    if isinstance(logs, Log):
        logs = [logs]
    try:
        logs = list(logs)
    except TypeError:
        raise InvalidParameterError("logs", type(logs).__name__,
                                    "a tot_identify.Log or a sequence of them") from None
    if not logs:
        raise InvalidParameterError("logs", 0, "at least one log")
    out = []
    for i, lg in enumerate(logs):
        if not isinstance(lg, Log):
            raise InvalidParameterError(f"logs[{i}]", type(lg).__name__, "a tot_identify.Log "
                                        "(load_log or synthesize_log)")
        src = lg.source or lg.name or f"logs[{i}]"
        name = lg.name or f"log {i + 1}"
        if lg.input_kind != "rudder":
            raise InvalidParameterError(
                "input_kind", lg.input_kind, "'rudder' (a delta [rad] column: the coupled "
                "model's input is the rudder command)", source=src)
        missing = [c for c in ("v", "surge") if getattr(lg, c) is None]
        if missing:
            raise InvalidParameterError(
                "columns", f"no {' and no '.join(c + ' [m/s]' for c in missing)}",
                "a log with the sway v [m/s] and surge [m/s] columns",
                detail="the coupled fit compares the sway velocity and needs the surge speed; "
                "fit a log without them with fit_yaw_model", source=src)
        bad = np.flatnonzero(~(lg.surge > 0.0))
        if bad.size:
            k = int(bad[0])
            where = f"sample {k}" if lg.lines is None else f"line {lg.lines[k]}"
            raise InvalidParameterError(f"surge at {where}", float(lg.surge[k]),
                                        "> 0 m/s (the model needs way on)", source=src)
        t = lg.t - lg.t[0]
        psi = unwrap_heading(lg.t, lg.psi, lg.r)
        c = np.asarray(lg.u, dtype=float)
        s = np.asarray(lg.surge, dtype=float)
        u = np.vstack([c, s, np.append(s[1:], s[-1])])
        y = (np.vstack([psi, lg.r, lg.v]) if measured
             else np.vstack([psi, lg.r, lg.v, lg.surge]))
        out.append((LogData(name=name, t=t, y=y, u=u, t0=float(lg.t[0])), lg))
    return out


def _check_free(free: Any) -> tuple[str, ...]:
    if isinstance(free, str):
        free = (free,)
    try:
        names = tuple(free)
    except TypeError:
        raise InvalidParameterError("free", free, f"a sequence of names among "
                                    f"{list(FITTABLE_COEFFICIENTS)}") from None
    if not names:
        raise InvalidParameterError("free", names, "at least one coefficient")
    for n in names:
        if n not in FITTABLE_COEFFICIENTS:
            raise InvalidParameterError("free", n, f"names among {list(FITTABLE_COEFFICIENTS)}",
                                        detail="the rigid-body and added-mass terms are held "
                                        "at the prior's values (docs/identification.md)")
    if len(set(names)) != len(names):
        raise InvalidParameterError("free", names, "each name once")
    return names


def _bounds(n: str, prior: Vehicle) -> tuple[float, float, str]:
    """Physical bounds (``tot_vehicle.Vehicle``'s sign rules; ``N_uud`` keeps the prior's
    sign: the actuator's sign says which way the rudder turns the vehicle)."""
    if n in _NONPOSITIVE:
        return -math.inf, 0.0, f"{n} <= 0"
    if n == "N_uud":
        return ((-math.inf, 0.0, "N_uud < 0") if prior.N_uud < 0.0
                else (0.0, math.inf, "N_uud > 0"))
    return -math.inf, math.inf, ""


def _scale(n: str, prior: Vehicle, U: float, V: float, R: float, D: float) -> float:
    """The magnitude of a free coefficient: the prior's, or (a zero prior) the value whose term
    balances the largest linear term of its equation at the logged extremes."""
    val = abs(getattr(prior, n))
    if val > 0.0:
        return val
    regress = {"Y_uv": U * V, "Y_ur": U * R, "N_uv": U * V, "N_ur": U * R, "Y_uud": U * U * D,
               "N_uud": U * U * D, "Y_vv": V * V, "Y_rr": R * R, "N_vv": V * V, "N_rr": R * R,
               "X_uu": U * U, "X_vr": V * R, "X_rr": R * R}
    force_y = max(abs(prior.Y_uv) * U * V, abs(prior.Y_ur - prior.m) * U * R,
                  abs(prior.Y_uud) * U * U * D)
    force_n = max(abs(prior.N_uv) * U * V, abs(prior.N_ur) * U * R,
                  abs(prior.N_uud) * U * U * D)
    force_x = abs(prior.X_uu) * U * U
    f = {"Y": force_y, "N": force_n, "X": force_x}[n[0]]
    return f / max(regress[n], 1e-300)


def _rudder_sign(datas: list[LogData], prior: Vehicle) -> float:
    """The sign that maps the logged command onto the prior's rudder: +1 when the command
    turns the vehicle the way the prior's rudder does, else -1 (from the equation-error gain of
    the yaw rate on the command, against the sign of the prior's yaw acceleration per unit
    rudder)."""
    from .fit import _equation_error

    yaw = [LogData(name=d.name, t=d.t, y=d.y[:2], u=d.u[:1]) for d in datas]
    k = _equation_error(yaw)[0][2]
    U = prior.U0
    _, _, g1 = body_accelerations(U, 0.0, 0.0, 1.0, prior)
    _, _, g0 = body_accelerations(U, 0.0, 0.0, 0.0, prior)
    return 1.0 if (k >= 0.0) == (float(g1 - g0) >= 0.0) else -1.0


# ---------------------------------------------------------------------------------- the fit
def fit_vehicle(logs: Any, vehicle: Vehicle, *, free: Sequence[str] | None = None,
                input_sign: int | str = "auto", speed: float | str = "auto",
                delta_max: float | str = "auto", surge: str = "model",
                actuator: str = "auto", prior_uncertainty: float | Mapping[str, float] | None
                = None, hold: str = "auto", name: str | None = None, accuracy: float = 1e-8,
                max_substeps: int = 64, max_relative_stderr: float = 0.3,
                max_wall_time: float | None = None,
                ipopt_options: dict[str, Any] | None = None) -> IdentificationResult:
    """Fit the coupled model's coefficients ``free`` (and the fin's lag) to logs by output
    error (``docs/identification.md``, section 13).

    Parameters
    ----------
    logs : Log or sequence of Log
        Rudder-command logs (``delta`` column, rad) with the ``v [m/s]`` and ``surge [m/s]``
        columns. Several logs share the coefficients, each has its own initial state.
    vehicle : tot_vehicle.Vehicle
        The prior: the start, and every coefficient not fitted (the rigid-body and added-mass
        terms always).
    free : sequence of str, optional
        The coefficients to fit, among :data:`FITTABLE_COEFFICIENTS`; default
        :data:`DEFAULT_COEFFICIENTS` (without the surge terms when the surge is measured).
    input_sign : {"auto", 1, -1}
        The sign between the logged command and the prior's rudder: ``"auto"`` reads it from
        the logs (the yaw rate's response); it becomes the fitted vehicle's actuator sign.
    speed : float or "auto"
        The operating speed ``U0`` (m/s): ``"auto"`` takes the logged straight-running speed
        (the 95th percentile of the logged surge).
    delta_max : float or "auto"
        The rudder limit (rad): ``"auto"`` takes the largest logged command (never below it).
    surge : {"model", "measured"}
        ``"model"``: the surge equation (the prior's, or its fitted ``X_`` terms) is simulated
        and the logged surge is an output; ``"measured"``: the logged surge is an input of the
        sway-yaw fit (its equation is not used; the fitted vehicle keeps the prior's).
    actuator : {"auto", "ideal", "lag", "rate"}
        ``"lag"`` (and ``"auto"``) fits the fin's lag (``time_constant >= 0``, 0 the answer
        "no lag"); ``"rate"`` fits the lag and the fin's rate limit from the command
        (``docs/identification.md`` section 13, "The fin's rate limit": the rate limit
        ``1/rho`` with ``rho >= 0``, a limit the fitted fin never reaches the answer "no rate
        limit"; with the surge equation, without a prior); ``"ideal"`` takes the command as
        the rudder angle (after the sign). The prior's actuator is replaced by the fitted one
        (its sign, the lag, the rate limit). ``"auto"`` never adds a rate limit: behind one
        the lag fit does not converge or leaves the heading above 3 x the logged noise, and
        the message suggests ``"rate"`` (on a vehicle whose equations differ from tot's, a
        rate limit absorbs what the model lacks: measured 1.8 x the noise with a 329 deg/s
        "limit" on the stalling-fin REMUS, where the truth has none).
    prior_uncertainty : float or mapping, optional
        The prior's relative standard deviation (one for all, or per coefficient): the fit is
        then maximum a posteriori (the prior as extra residuals), and nothing is held.
    hold : {"auto", "none"}
        ``"auto"``: free coefficients in directions the logs do not determine (the scaled
        Jacobian's singular values at the prior) are held at the prior's values and named.
    name : str, optional
        The fitted vehicle's name (default the prior's with ``"-identified"``).
    accuracy, max_substeps, max_relative_stderr, ipopt_options
        As for :func:`tot_identify.fit_yaw_model`.
    max_wall_time : float, optional
        The whole call's time budget (s); default 60 s, 180 s with ``actuator="rate"``
        (measured 35-90 s on 60 s logs at 50 Hz, docs/identification.md section 13).

    Returns
    -------
    IdentificationResult
        ``model`` the fitted :class:`tot_vehicle.Vehicle`: the prior with the fitted
        coefficients, the logged speed and rudder limit, and the actuator (sign, lag).

    Raises
    ------
    InvalidParameterError
        Bad names in ``free``, a log without the columns, a surge ``<= 0``, bad options.
    """
    t_begin = time.perf_counter()
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", type(vehicle).__name__, "a tot_vehicle.Vehicle")
    if surge not in SURGE_MODES:
        raise InvalidParameterError("surge", surge, f"one of {SURGE_MODES}")
    if free is None:
        free = tuple(n for n in DEFAULT_COEFFICIENTS
                     if surge == "model" or n not in SURGE_COEFFICIENTS)
    names = _check_free(free)
    if actuator not in ACTUATOR_CHOICES:
        raise InvalidParameterError("actuator", actuator, f"one of {ACTUATOR_CHOICES}")
    if hold not in ("auto", "none"):
        raise InvalidParameterError("hold", hold, "'auto' or 'none'")
    if not (input_sign == "auto" or (not isinstance(input_sign, bool)
                                     and input_sign in (1, -1))):
        raise InvalidParameterError("input_sign", input_sign, "'auto', 1 or -1")
    if surge == "measured" and set(names) & set(SURGE_COEFFICIENTS):
        raise InvalidParameterError("free", sorted(set(names) & set(SURGE_COEFFICIENTS)),
                                    "no surge terms with surge='measured' (their equation is "
                                    "not simulated)")
    if max_wall_time is None:
        max_wall_time = 180.0 if actuator == "rate" else 60.0
    accuracy, max_substeps, max_rse, max_wall_time = engine.check_fit_options(
        accuracy, max_substeps, max_relative_stderr, max_wall_time)
    ipopt = engine.ipopt_settings(ipopt_options)
    measured = surge == "measured"
    pairs = _prepare(logs, measured)
    datas = [d for d, _ in pairs]
    notes: list[str] = []
    # what the logs show: the speed, the rudder limit, the sign
    logged_dmax = max(float(np.max(np.abs(d.u[0]))) for d in datas)
    fit_speed = speed == "auto" and not measured
    if speed == "auto":   # the straight-running speed: fitted (surge="model"), else the
        U0 = float(np.max(np.concatenate([d.u[1] for d in datas])))   # largest logged
    else:
        U0 = check_finite("speed", speed)
    if delta_max == "auto":
        dmax = logged_dmax
    else:
        dmax = check_finite("delta_max", delta_max)
        if dmax < logged_dmax * (1.0 - 1e-12):
            raise InvalidParameterError("delta_max", dmax, f">= {logged_dmax!r} rad, the "
                                        "largest logged command")
    try:
        prior = vehicle.replace(U0=U0, delta_max=dmax)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"the logs' {exc.name}", exc.value, exc.allowed,
                                    detail="from the logs (pass speed= or delta_max=)"
                                    ) from None
    sign = (_rudder_sign(datas, prior) if input_sign == "auto" else float(input_sign))
    lag = actuator in ("auto", "lag", "rate")
    fit_rate = actuator == "rate"
    if fit_rate and (measured or prior_uncertainty is not None):
        raise InvalidParameterError("actuator", actuator, "'auto', 'ideal' or 'lag' with "
                                    + ("surge='measured'" if measured else
                                       "prior_uncertainty") + " (the rate limit is fitted "
                                    "with the surge equation and without a prior)")
    prior = prior.replace(actuator=None)
    name = f"{vehicle.name or 'vehicle'}-identified" if name is None else str(name)
    # scales of the signals and the coefficients
    U = max(float(np.max(d.u[1])) for d in datas)
    V = max(max(float(np.max(np.abs(d.y[2]))) for d in datas), 1e-6 * U)
    R = max(max(float(np.max(np.abs(d.y[1]))) for d in datas), 1e-6)
    Ps = max(max(float(np.ptp(d.y[0])) for d in datas), 1e-6)
    S = np.array([_scale(n, prior, U, V, R, logged_dmax) for n in names])
    pars = []
    for n, sc in zip(names, S, strict=True):
        lo, hi, lab = _bounds(n, prior)
        pars.append(Parameter(n, float(getattr(prior, n)), float(sc), lo, hi, lab))
    hmax = max(float(np.max(d.h)) for d in datas)
    if fit_speed:
        from tot_vehicle.model import U0_MAX, U0_MIN

        pars.append(Parameter("U0", U0, U0, U0_MIN, U0_MAX, "U0 > 0"))
    if lag:
        pars.append(Parameter("time_constant", 2.0 * hmax, max(hmax, 1e-3), 0.0, math.inf,
                              "time_constant >= 0"))
    base_scales = [V, R, Ps] if measured else [U, V, R, Ps]
    scales = np.array(base_scales + ([logged_dmax] if lag else []))
    m11, _, _, m22 = prior.mass_matrix.ravel()
    lam = np.abs(np.linalg.eigvals(np.linalg.solve(prior.mass_matrix,
                                                   prior.linear_sway_yaw())))
    rate = max(float(np.max(lam)) * U / prior.U0, 2.0 * abs(prior.Y_vv) * V / m11,
               2.0 * abs(prior.N_rr) * R / m22, 2.0 * abs(prior.X_uu) * U / (prior.m
                                                                              - prior.X_udot))
    first = int(min(max_substeps, max(1, math.ceil(4.0 * hmax * rate))))
    model = _VehicleModel(prior, names, tuple(pars), sign, lag, measured, scales, first)
    held: tuple[str, ...] = ()
    sigma = _prior_sigma(prior_uncertainty, names)
    if hold == "auto" and sigma is None:
        held = _undetermined(model, datas, max_rse, accuracy)
        if held:
            keep = tuple(n for n in names if n not in held)
            if not keep:
                raise InvalidParameterError("free", names, "coefficients the logs determine",
                                            detail=f"none of {', '.join(names)} is determined "
                                            "by these logs at the prior (more excitation?)")
            pars = [q for q in pars if q.name not in held]
            names = keep
            model = _VehicleModel(prior, names, tuple(pars), sign, lag, measured, scales, first)
    if sigma is not None:
        model.prior_residuals = (
            np.array([float(getattr(prior, q.name, 0.0)) if q.name in sigma else 0.0
                      for q in model.parameters]),
            np.array([sigma[q.name] * max(abs(getattr(prior, q.name)), 1e-300)
                      if q.name in sigma else math.inf for q in model.parameters]))
    if fit_rate:
        model, est = _rate_limit_fit(model, datas, notes, accuracy, max_substeps, ipopt,
                                     t_begin, max_wall_time)
    else:
        est = engine.fit(model, datas, accuracy=accuracy, max_substeps=max_substeps,
                         max_wall_time=max_wall_time, ipopt=ipopt, started=t_begin)
    # a coefficient the fit leaves poorly determined is held at the prior's value too, the
    # worst first, and the rest re-fitted from the estimate (hold="auto", no declared prior)
    while (hold == "auto" and sigma is None and est.determined and est.trajectories
           and time.perf_counter() < t_begin + max_wall_time):
        rse = {q.name: float(se) / max(abs(float(th)), 1e-300) for q, th, se in
               zip(model.parameters, est.theta, est.stderr, strict=True)
               if q.name in FITTABLE_COEFFICIENTS}
        vague = [n for n, v in rse.items() if v > max_rse]
        if not vague or len(names) <= 1:
            break
        worst = max(vague, key=lambda n: rse[n])
        held = (*held, worst)
        keep = [i for i, q in enumerate(model.parameters) if q.name != worst]
        pars = [Parameter(model.parameters[i].name, float(est.theta[i]),
                          model.parameters[i].scale, model.parameters[i].lower,
                          model.parameters[i].upper, model.parameters[i].label) for i in keep]
        names = tuple(n for n in names if n != worst)
        nodes, weights = est.trajectories, np.array([est.weights[o]
                                                      for o in model.output_names])
        model = _VehicleModel(prior, names, tuple(pars), sign, lag, measured, scales, first)
        est = engine.fit(model, datas, accuracy=accuracy, max_substeps=max_substeps,
                         max_wall_time=max_wall_time, ipopt=ipopt, started=t_begin,
                         nodes=nodes, weights=weights)
    if model._iR is not None and est.trajectories:
        model, est = _without_an_idle_rate_limit(model, est, datas, notes, accuracy,
                                                 max_substeps, ipopt, t_begin, max_wall_time)
    elif lag and not fit_rate and est.converged and (
            misfit := _psi_misfit(est, datas, model)) > _MISFIT:
        notes.append(f"the heading residuals are {misfit:.3g} x the "
                     "logged noise: a rate-limited fin (actuator='rate'), or dynamics the "
                     "model lacks")
    elif lag and not fit_rate and not est.converged:
        notes.append("a fin whose rate is limited makes the lag fit wander (a ramp is not an "
                     "exponential): try actuator='rate'")
    return _assemble(model, est, datas, vehicle, prior, name, held, notes, max_rse, t_begin,
                     logged_dmax)


_RATE_MAX_ITER = 30
_LAG_SHARE = 0.15
"""``actuator="rate"``: the lag-only fit's share of ``max_wall_time`` before the rate limit."""
_SWING_TIMES = (0.25, 0.5, 1.0, 2.0, 4.0)
"""The rate limit's candidate starts (``actuator="rate"``, :func:`_rate_starts`): the largest
logged command step slewed in these times (s)."""


def _psi_misfit(est: engine.Estimate, datas: list[LogData], model: _VehicleModel) -> float:
    """The heading residuals' rms over the logged heading noise (the worst log)."""
    return engine.output_misfit(est, datas, model.output_names.index("psi"))


def _restarted(model: _VehicleModel, theta: Any, drop: str | None = None) -> _VehicleModel:
    """``model`` with its parameters started at ``theta`` (``drop`` one of them)."""
    pars = tuple(Parameter(q.name, float(v), q.scale, q.lower, q.upper, q.label)
                 for q, v in zip(model.parameters, theta, strict=True) if q.name != drop)
    return _VehicleModel(model.prior, model.free, pars, model.sign, model.lag, model.measured,
                         model._scales, model._first)


def _fin_started(model: _VehicleModel, T0: float, rho0: float, *, held: bool,
                 theta: Any = None) -> _VehicleModel:
    """``model`` (a lag-only fin) with the rate limit: the fin started at ``(T0, rho0)``
    (``held``: held there, its bounds equal), the coefficients at the prior's, or all at
    ``theta`` (a fit of this model's parameters)."""
    pars = []
    for i, q in enumerate(q for q in model.parameters if q.name != "rho"):
        v = (float(theta[i]) if theta is not None else T0 if q.name == "time_constant"
             else q.start)
        lo, hi = (v, v) if held and q.name == "time_constant" else (q.lower, q.upper)
        pars.append(Parameter(q.name, v, q.scale, lo, hi, q.label))
    r0 = rho0 if theta is None else float(theta[-1])
    pars.append(Parameter("rho", r0, rho0, r0 if held else 0.0, r0 if held else math.inf,
                          "rho = 1/rate_limit >= 0"))
    return _VehicleModel(model.prior, model.free, tuple(pars), model.sign, True, False,
                         model._scales, model._first)


def _rate_limit_fit(model: _VehicleModel, datas: list[LogData], notes: list[str],
                    accuracy: float, max_substeps: int, ipopt: dict[str, Any], t_begin: float,
                    max_wall_time: float) -> tuple[_VehicleModel, engine.Estimate]:
    """``actuator="rate"``: the fin's lag and rate limit ``R = 1/rho`` fitted with the rest.

    A grid of fins is ranked without the coefficients (:func:`_rate_starts`). Where a fin
    without a rate limit ranks best, the lag alone first (within :data:`_LAG_SHARE` of the
    budget; polished from where it stopped when it is at the noise): where it fits the
    heading within 1.5 x the logged noise the answer is "no rate limit". Otherwise the rate
    limit, from the grid's two best rate-limited fins (below ``rho = T/|step|`` it changes
    nothing and its gradient vanishes, so it is started where it acts): the coefficients
    first with the fin held at the start, then all. Near the optimum the ramp's end (a kink
    of the step) keeps Ipopt from its test, so each solve stops after
    :data:`_RATE_MAX_ITER` iterations and the engine accepts a feasible point whose
    Gauss-Newton step is negligible; a start stopped near the noise is polished from where
    it stopped. When no start fits to the noise, the lag alone (if not yet fitted) may be
    the answer. The converged start with the least residuals is kept; a rate limit the
    fitted fin hardly reaches is dropped by
    :func:`_without_an_idle_rate_limit` (docs/identification.md section 13, "The fin's rate
    limit")."""
    swing = max(float(np.max(np.abs(np.diff(d.u[0])))) for d in datas)
    hmax = max(float(np.max(d.h)) for d in datas)
    if swing <= 0.0:
        raise InvalidParameterError("actuator", "rate", "logs with a command step (no step: no "
                                    "rate limit to see)")
    best = None
    tried = []
    # near the optimum the ramp's end (a kink of the step) keeps Ipopt from its 1e-12 test:
    # it stops after _RATE_MAX_ITER iterations, and the engine accepts the point where it is
    # feasible and the Gauss-Newton step is negligible (docs/identification.md section 2)
    from .description import IPOPT_DEFAULTS

    lag_ipopt = ipopt
    if ipopt.get("max_iter") == IPOPT_DEFAULTS["max_iter"]:   # (not the caller's)
        ipopt = {**ipopt, "max_iter": _RATE_MAX_ITER}

    def lag_alone(budget: float) -> tuple[_VehicleModel, engine.Estimate, float]:
        """The lag alone within ``budget`` s (polished from where it stopped when it is at
        the noise): where it fits to the noise a rate limit cannot lower the residuals
        significantly, and the answer is "none"; behind a rate limit it does not converge
        there (a ramp is not an exponential)."""
        lagged = model
        e = engine.fit(lagged, datas, accuracy=accuracy, max_substeps=max_substeps,
                       max_wall_time=budget, ipopt=lag_ipopt)
        m = _psi_misfit(e, datas, lagged)
        if not e.converged and m <= _AT_NOISE and e.trajectories:
            lagged = _restarted(lagged, e.theta)
            e = engine.fit(lagged, datas, accuracy=accuracy, max_substeps=max_substeps,
                           max_wall_time=t_begin + max_wall_time - time.perf_counter(),
                           ipopt=ipopt, nodes=e.trajectories, weights=np.array(
                               [e.weights[o] for o in lagged.output_names]))
            m = _psi_misfit(e, datas, lagged)
        tried.append(f"the lag alone: heading {m:.3g} x the noise"
                     + ("" if e.converged else f" ({e.status})"))
        return lagged, e, m

    def no_rate_limit(e: engine.Estimate, m: float) -> bool:
        if e.converged and m <= _AT_NOISE:
            notes.append(f"no rate limit: the lag alone fits the heading to {m:.3g} x the "
                         "logged noise")
            return True
        return False

    # the fins of a grid ranked without the coefficients: the lag alone first where a fin
    # without a rate limit ranks best (within _LAG_SHARE of the budget), else the rate limit
    # first and the lag alone only when no start of it fits to the noise
    starts, limited = _rate_starts(datas, model.output_names, swing, hmax)
    e0 = None
    if not limited:
        lagged, e0, m0 = lag_alone(_LAG_SHARE * max_wall_time
                                   - (time.perf_counter() - t_begin))
        if no_rate_limit(e0, m0):
            return lagged, e0
    for T0, rho0 in starts:
        left = t_begin + max_wall_time - time.perf_counter()
        if left <= 0.0:
            break
        t0 = time.perf_counter()
        try:
            # the coefficients first with the fin held at the start (from a prior far off,
            # the fin and the coefficients fitted together wander: measured on the NPS AUV
            # behind 10 deg/s from 20-40 % off, the fin to 2.9 deg/s and a 4 s lag), then all
            held = _fin_started(model, T0, rho0, held=True)
            eh = engine.fit(held, datas, accuracy=accuracy, max_substeps=max_substeps,
                            max_wall_time=min(left, 0.25 * max_wall_time), ipopt=lag_ipopt)
            oe = _fin_started(model, T0, rho0, held=False,
                              theta=eh.theta if eh.trajectories else None)
            e1 = engine.fit(oe, datas, accuracy=accuracy, max_substeps=max_substeps,
                            max_wall_time=t_begin + max_wall_time - time.perf_counter(),
                            ipopt=ipopt, **({"nodes": eh.trajectories, "weights": np.array(
                                [eh.weights[o] for o in held.output_names])}
                                if eh.trajectories else {}))
            if not e1.converged and e1.trajectories and _psi_misfit(e1, datas, oe) <= _MISFIT:
                oe = _restarted(oe, e1.theta)
                e1 = engine.fit(oe, datas, accuracy=accuracy, max_substeps=max_substeps,
                                max_wall_time=t_begin + max_wall_time - time.perf_counter(),
                                ipopt=ipopt, nodes=e1.trajectories, weights=np.array(
                                    [e1.weights[o] for o in oe.output_names]))
        except DivergenceError as exc:
            tried.append(f"from {math.degrees(1.0 / rho0):.3g} deg/s: diverged ({exc})")
            continue
        rho = float(e1.theta[oe._iR])
        m1 = _psi_misfit(e1, datas, oe)
        if m1 <= _MISFIT and _hardly_reached(oe, e1, datas):
            return oe, e1     # a limit the fin hardly reaches: fit_vehicle drops it
        tried.append(f"from {math.degrees(1.0 / rho0):.3g} deg/s "
                     f"({time.perf_counter() - t0:.3g} s): "
                     + (f"{math.degrees(1.0 / rho):.4g} deg/s" if rho > 0.0 else "none")
                     + f", heading {m1:.3g} x the noise"
                     + ("" if e1.converged else f" ({e1.status})"))
        w = np.array([e1.weights[o] for o in oe.output_names])
        ssr = float(sum(np.sum(w[:, None] * e ** 2) for e in e1.residuals)) \
            if e1.residuals else math.inf
        key = (not e1.converged, ssr)
        if best is None or key < best[2]:
            best = (oe, e1, key, e1.converged and m1 <= _AT_NOISE)
        if best[3]:
            break   # at the noise: no start does better
    if e0 is None and (best is None or not best[3]):
        lagged, e0, m0 = lag_alone(max(t_begin + max_wall_time - time.perf_counter(), 1.0))
        if no_rate_limit(e0, m0):
            return lagged, e0
        model = lagged
    notes.append("rate limit starts: " + "; ".join(tried))
    if best is None:   # no start ran (the budget) or every one diverged: the lag fit's result
        notes.append("no rate limit fitted: no start of the rate limit "
                     + ("ran within the time budget" if len(tried) == 1 else "converged"))
        return model, e0
    return best[0], best[1]


def _rate_starts(datas: list[LogData], outputs: Sequence[str], swing: float, hmax: float
                 ) -> tuple[list[tuple[float, float]], bool]:
    """The rate limit's ``(T, rho)`` starts, and whether a fin with a rate limit ranks best.

    A grid of fins (the largest command step slewed in :data:`_SWING_TIMES`, or no rate
    limit; lags of 0.05 s or two sample intervals and 0.3 s, and none without a rate limit)
    is ranked without the coefficients: each fin's rudder (its exact response to the logged
    command, :func:`tot_identify.actuator_fit.response`) in the least-squares regression of
    the logged yaw rate's increments on the trapezoidal integrals of ``r|r|``, ``r``, the
    sway ``v`` (when logged) and the rudder over each interval. The starts: the rate-limited
    fin leaving the least residual, and the best of another slew time. (Ranked by
    re-simulating the prior's coefficients instead, a prior 20-40 % off picked 80 and
    40 deg/s on the NPS AUV behind 10 deg/s, and both starts diverged.) Started far from the
    truth's slew rate the fit finds another minimum (measured: from 13.6 deg/s on a fin
    without a rate limit, 14.8 deg/s at 261 x the noise)."""
    from .actuator_fit import response

    jr = list(outputs).index("r")
    jv = list(outputs).index("v") if "v" in outputs else None
    lags = (max(0.05, 2.0 * hmax), 0.3)

    def integral(d: LogData, x: np.ndarray) -> np.ndarray:
        return 0.5 * d.h * (x[1:] + x[:-1])

    # the columns without the fin, and the yaw rate's increments, once
    fixed = [np.column_stack([integral(d, d.y[jr] * np.abs(d.y[jr])), integral(d, d.y[jr]),
                              *([integral(d, d.y[jv])] if jv is not None else [])])
             for d in datas]
    y = np.concatenate([np.diff(d.y[jr]) for d in datas])
    scored = []
    for t_swing in (None, *_SWING_TIMES):
        for T0 in ((0.0, *lags) if t_swing is None else lags):
            fin = Actuator(time_constant=T0,
                           rate_limit=None if t_swing is None else swing / t_swing)
            A = np.vstack([np.column_stack([f[:, :2], integral(d, response(d.t, d.u[0], fin,
                                                                              0.0)), f[:, 2:]])
                           for f, d in zip(fixed, datas, strict=True)])
            sol, *_ = np.linalg.lstsq(A, y, rcond=None)
            e = y - A @ sol
            scored.append((float(e @ e), t_swing, T0))
    scored.sort(key=lambda x: x[0])
    limited = [x for x in scored if x[1] is not None]
    best = limited[0]
    other = next((x for x in limited if x[1] != best[1]), None)
    picks = [best] if other is None else [best, other]
    return [(T0, ts / swing) for _, ts, T0 in picks], scored[0][1] is not None


def _hardly_reached(model: _VehicleModel, est: engine.Estimate, datas: list[LogData]
                   ) -> bool:
    """Whether the fitted fin's longest ramp at the samples, ``max |q - delta| rho - T``, is
    shorter than the median sample interval (the logs cannot see such a rate limit)."""
    if not est.trajectories:
        return False
    T, rho = float(est.theta[model._iT]), float(est.theta[model._iR])
    k = model.state_names.index("delta")
    ramp = max(float(np.max(np.abs(model.sign * d.u[0][:-1] - tr[k][:-1]))) * rho - T
               for d, tr in zip(datas, est.trajectories, strict=True))
    return ramp <= float(np.median(np.concatenate([d.h for d in datas])))


def _without_an_idle_rate_limit(model: _VehicleModel, est: engine.Estimate,
                                datas: list[LogData], notes: list[str], accuracy: float,
                                max_substeps: int, ipopt: dict[str, Any], t_begin: float,
                                max_wall_time: float) -> tuple[_VehicleModel, engine.Estimate]:
    """A fitted rate limit the fitted fin hardly reaches (its longest ramp,
    ``max |q - delta| rho - T``, shorter than the median sample interval: the logs cannot
    see it) is the answer "no rate limit": the lag fit from there."""
    rho = float(est.theta[model._iR])
    if not _hardly_reached(model, est, datas):
        return model, est
    lagged = _restarted(model, est.theta, drop="rho")
    e2 = engine.fit(lagged, datas, accuracy=accuracy, max_substeps=max_substeps,
                    max_wall_time=max_wall_time, ipopt=ipopt, started=t_begin,
                    nodes=est.trajectories, weights=np.array(
                        [est.weights[o] for o in lagged.output_names]))
    notes.append(f"no rate limit: the fitted fin never reaches it (rho = {rho:.3g} s/rad, "
                 "no ramp in the logs); the lag alone fitted")
    return lagged, e2


def _prior_sigma(unc: Any, names: Sequence[str]) -> dict[str, float] | None:
    if unc is None:
        return None
    if isinstance(unc, Mapping):
        out = {}
        for n in names:
            if n not in unc:
                raise InvalidParameterError("prior_uncertainty", sorted(unc), f"a value for "
                                            f"every free coefficient (missing {n})")
            out[n] = check_finite(f"prior_uncertainty[{n!r}]", unc[n])
    else:
        v = check_finite("prior_uncertainty", unc)
        out = dict.fromkeys(names, v)
    for n, v in out.items():
        if not v > 0.0:
            raise InvalidParameterError(f"prior_uncertainty[{n!r}]", v, "> 0 (relative)")
    return out


def _undetermined(model: _VehicleModel, datas: list[LogData], max_rse: float,
                  accuracy: float) -> tuple[str, ...]:
    """The free coefficients the logs do not determine at the prior (docs/identification.md,
    section 13): the Jacobian of the outputs at the prior, each output weighted by its
    estimated noise, the initial states eliminated, the coefficients scaled by their
    magnitudes; a direction whose singular value ``s`` gives a relative standard error
    ``1/s`` above ``max_rse`` is not determined. A column-pivoted Gram-Schmidt keeps the
    coefficients that span the determined directions; the rest are held."""
    steps = engine.Steps(model)
    theta = np.array([q.start for q in model.parameters], dtype=float)
    S = np.array([q.scale for q in model.parameters], dtype=float)
    x0s = [model.initial_nodes(d, theta)[:, 0] for d in datas]
    kinks = [model.kinks(d, model.initial_nodes(d, theta), np.zeros(len(model.state_names)))
             for d in datas]
    try:
        groups, _ = engine.jacobian(steps, datas, kinks, model.first_substeps(theta, datas),
                                    theta, x0s)
    except (RuntimeError, DivergenceError):
        return ()
    scales = model.state_scales(datas)
    rows = []
    for j, ((Jo, _), row) in enumerate(zip(groups, model.output_states, strict=True)):
        noise = max(max(engine.noise_level(d.t, d.y[j]) for d in datas),
                    accuracy * scales[row])
        rows.append(Jo / noise)
    J = np.vstack(rows)
    if not np.all(np.isfinite(J)):
        return ()
    p = theta.size
    Jt = J[:, :p] * S
    Q, _ = np.linalg.qr(J[:, p:])
    Jt = Jt - Q @ (Q.T @ Jt)
    sv = np.linalg.svd(Jt, compute_uv=False)
    rank = int(np.sum(sv * max_rse >= 1.0))
    order: list[int] = []
    A = Jt.copy()
    for _ in range(rank):
        k = int(np.argmax(np.linalg.norm(A, axis=0)))
        order.append(k)
        qk = A[:, k] / np.linalg.norm(A[:, k])
        A = A - np.outer(qk, qk @ A)
    return tuple(n for i, n in enumerate(model.free) if i not in order)


def _warnings(datas: list[LogData], prior: Vehicle, names: Sequence[str],
              theta: np.ndarray) -> list[str]:
    """Signs of a unit mistake the fit cannot see (notes, not failures): a logged rudder
    beyond 90 deg (degrees under a radian header) or below a tenth of the prior's limit
    (radians under a degree header), and a coefficient more than a factor
    :data:`_PRIOR_FACTOR` from the prior's."""
    out = []
    dmax = max(float(np.max(np.abs(d.u[0]))) for d in datas)
    if dmax < 0.1 * prior.delta_max:
        ratio = (f"1/{prior.delta_max / dmax:.3g} of" if dmax > 0.0 else "none of")
        out.append(f"warning: the logged rudder never exceeds {math.degrees(dmax):.3g} deg, "
                   f"{ratio} the prior's delta_max = {math.degrees(prior.delta_max):.3g} deg: "
                   "check the delta column's unit")
    if dmax > math.pi / 2:
        out.append(f"warning: the logged rudder reaches {dmax:.4g} rad ({math.degrees(dmax):.4g}"
                   " deg), beyond 90 deg: it looks like degrees under a radian header (check "
                   "the delta column's unit)")
    for n, val in zip(names, theta, strict=False):
        if n not in FITTABLE_COEFFICIENTS:
            continue
        ref = float(getattr(prior, n))
        if ref != 0.0 and math.isfinite(val) and val != 0.0:
            f = abs(float(val) / ref)
            if not 1.0 / _PRIOR_FACTOR <= f <= _PRIOR_FACTOR:
                out.append(f"warning: {n} = {float(val):.6g} is {f:.3g} x the prior's "
                           f"{ref:.6g}: check the logs' units and the prior")
    return out


def _assemble(model: _VehicleModel, est: engine.Estimate, datas: list[LogData],
              given: Vehicle, prior: Vehicle, name: str, held: tuple[str, ...],
              notes: list[str], max_rse: float, t_begin: float,
              logged_dmax: float) -> IdentificationResult:
    keys = [q.name for q in model.parameters]
    theta = est.theta.copy()
    reasons = list(est.reasons)
    notes = list(notes) + list(est.notes)
    labels = []
    hmin = min(float(np.min(d.h)) for d in datas)
    iT = model._iT
    if model.lag and (any(i == iT for i, _ in est.active)
                      or theta[iT] < 1e-3 * hmin
                      or (est.determined and theta[iT] <= 2.0 * float(est.stderr[iT]))):
        # at its bound, far below the sample interval, or within 2 standard errors of 0
        notes.append(f"no lag: the fin's time constant {theta[iT]:.3g} s is consistent with 0 "
                     f"(+- {float(est.stderr[iT]):.2g} s; the answer, not a binding bound)")
        theta[iT] = 0.0
    # behind a rate limit a lag acts only within T R of the target: its first-order effect
    # vanishes at T = 0, so there "no lag" is the answer whatever its standard error (as the
    # yaw fit's, docs/identification.md section 4)
    no_lag_behind_rate = model.lag and theta[iT] == 0.0 and model._iR is not None
    for i, side in est.active:
        q = model.parameters[i]
        if q.name in ("time_constant", "rho"):
            continue
        theta[i] = q.upper if side == "upper" else q.lower
        labels.append(q.label)
        reasons.append(f"the bound {q.label} is active (the estimate is on it up to rounding): "
                       "the data want the other sign or no such term, so the model with the "
                       "prior's fixed terms does not fit the data (mass or added-mass terms, "
                       "dynamics tot's model lacks, or too little excitation)")
    se = est.stderr
    if est.determined:
        for i, n in enumerate(keys):
            if n == "time_constant":
                hmin = min(float(np.min(d.h)) for d in datas)
                if not (no_lag_behind_rate or se[i] <= max_rse * max(theta[i], hmin)):
                    reasons.append(f"the lag is poorly determined (time_constant = "
                                   f"{theta[i]:.4g} +- {se[i]:.2g} s)")
                continue
            if n == "rho":   # fitted by _rate_limit_fit
                if not (theta[i] > 0.0 and se[i] <= max_rse * theta[i]):
                    reasons.append(f"the rate limit is poorly determined (rho = 1/rate_limit "
                                   f"= {theta[i]:.4g} +- {se[i]:.2g} s/rad)")
                continue
            rel = se[i] / max(abs(theta[i]), 1e-300)
            if not rel <= max_rse:
                reasons.append(f"{n} is poorly determined (relative standard error {rel:.3g} "
                               f"> {max_rse:g})")
    src = (f"tot_identify.fit_vehicle: output-error fit of {', '.join(keys)} to "
           f"{', '.join(d.name for d in datas)}; every other coefficient from the prior "
           f"{given.name or 'vehicle'} ({' '.join(given.source.split())[:200]})")
    try:
        veh = model.vehicle(theta).replace(name=name, source=src)
    except InvalidParameterError as exc:
        reasons.append(f"the fitted coefficients are not a vehicle: {exc}")
        veh = prior.replace(name=name, source=src)
    trs = []
    for d, tr in zip(datas, est.trajectories, strict=False):
        rows = dict(zip(model.state_names, tr, strict=True))
        surge = rows["surge"] if "surge" in rows else d.u[1]
        delta = rows["delta"] if "delta" in rows else model.sign * d.u[0]
        trs.append(FittedVehicleTrajectory(vehicle=veh, t_start=d.t0, sample_times=d.t,
                                           command=d.u[0], surge=surge, v=rows["v"],
                                           r=rows["r"], psi=rows["psi"], delta=delta,
                                           name=d.name))
    residuals = tuple(LogResiduals.of(d.name, d.t, model.output_names, e)
                      for d, e in zip(datas, est.residuals, strict=False))
    corr = est.correlation
    big = [(keys[i], keys[j], corr[i, j]) for i in range(len(keys))
           for j in range(i + 1, len(keys)) if abs(corr[i, j]) > 0.95]
    success = not reasons
    est_txt = ", ".join(f"{n} = {theta[i]:.6g} +- {se[i]:.2g}" for i, n in enumerate(keys))
    rms = est.rms
    msg = (f"output-error fit of the coupled vehicle to {len(datas)} log(s), "
           f"{sum(d.t.size for d in datas)} samples: {est_txt}; rms residuals "
           + ", ".join(f"{o} {rms.get(o, math.nan):.3g}" for o in model.output_names)
           + f"; re-simulation confirms the NLP to {est.discretisation_error:.2g} x its target"
           f"; from the logs: U0 = {veh.U0:.4g} m/s, delta_max = "
           f"{math.degrees(veh.delta_max):.4g} deg, rudder sign {int(model.sign):+d}")
    if held:
        msg += (f"; held at the prior's values (not determined by these logs): "
                f"{', '.join(held)}")
    if big:
        msg += "; strongly correlated: " + ", ".join(f"{a}/{b} {c:+.3f}" for a, b, c in big)
    notes += _warnings(datas, given, keys, theta)
    if notes:
        msg += "; " + "; ".join(notes)
    msg += "; success" if success else "; NOT a success: " + "; ".join(reasons)
    info = dict(est.info)
    info["singular_values"] = est.singular_values.tolist()
    return IdentificationResult(
        model=veh, success=success, status=est.status, message=msg, parameters=tuple(keys),
        coefficients=frozen_mapping(keys, theta), stderr=frozen_mapping(keys, se),
        covariance=est.covariance, correlation=corr,
        rms=frozen_mapping(rms.keys(), rms.values()), residuals=residuals,
        trajectories=tuple(trs), active_bounds=tuple(labels), held=held,
        input_sign=int(model.sign), input_kind="rudder",
        weights=frozen_mapping(est.weights.keys(), est.weights.values()),
        substeps=est.substeps, discretisation_error=est.discretisation_error,
        iterations=est.iterations, solve_time_s=time.perf_counter() - t_begin,
        samples=sum(d.t.size for d in datas), names=tuple(d.name for d in datas),
        prior=given, info=info)
