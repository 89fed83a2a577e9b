"""Exact integration of the coupled model: :func:`simulate` and its result :class:`Simulation`.

The integrator is CasADi's CVODES (Adams, relative and absolute tolerance ``1e-12`` by
default) on the exact right-hand side of :mod:`tot_vehicle.dynamics` (with ``|.|``, no
smoothing). It is restarted at every discontinuity of the rudder's right-hand side: each change
of the command and, with an actuator, the instant a rate-limited ramp reaches its target or
hands over to the fin lag. Those instants are known in closed form for a constant command
(``docs/vehicle.md``, "Actuator"), so no event location is needed and no step straddles a kink:

- no actuator: ``delta = sat(command)`` is constant between command changes;
- rate limit ``R`` only: ``delta`` ramps at ``+-R`` to ``sat(command)`` then holds;
- fin lag ``T`` only: ``delta' = (sat(command) - delta) / T``;
- both: ``delta' = sat((sat(command) - delta) / T, R)``: a ramp at ``+-R`` while
  ``|command - delta| > T R``, then the lag.

The vehicle's actuator (:class:`tot_closedform.Actuator`) maps a command ``c`` to the rudder's
target ``sign x sat(c)`` (``sat``: its command limits, or ``+-delta_max``), applied ``delay``
seconds later; every instant a delayed command takes effect is a restart too.

A feedback law ``command(t, state)`` is sampled with a zero-order hold every ``sample_time``
seconds (default :data:`DEFAULT_SAMPLE_TIME`). A finite state never raises inside the loop: the
command is saturated; only a non-finite command (a bug in the law) is an
:class:`~tot_closedform.errors.InvalidParameterError`, and a state that stops being finite (or
an integrator failure) a :class:`~tot_closedform.errors.DivergenceError`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_points,
    check_positive,
)

from .dynamics import PARAMETER_NAMES, coefficients_from_vector, derivatives
from .model import Vehicle, VehicleState

__all__ = ["DEFAULT_SAMPLE_TIME", "Simulation", "simulate", "state_vector"]

#: Default sample period (s) of a feedback ``command(t, state)`` (zero-order hold): 50 Hz.
DEFAULT_SAMPLE_TIME = 0.02
_K = 8  # recorded points per integration chunk
_BLOCK = 64  # query block of the mapped single-step integrator used by Simulation.at
_NP = len(PARAMETER_NAMES)


@lru_cache(maxsize=8)
def _integrators(rtol: float, atol: float) -> tuple[ca.Function, ca.Function]:
    """(chunk integrator with ``_K`` outputs on the unit interval, mapped single-output one).

    State ``z = (u, v, r, psi, x, y, delta)``; parameters ``(coefficients, h, w, c, k)``: scaled
    time ``s = t/h`` on ``[0, 1]`` and the rudder ``delta' = w + k (c - delta)`` (``w = k = 0``:
    constant rudder; ``k = 0``: ramp at ``w``; ``w = 0``, ``k = 1/T``: fin lag to ``c``)."""
    z = ca.SX.sym("z", 7)
    p = ca.SX.sym("p", _NP + 4)
    c = coefficients_from_vector(p)
    h, w, cmd, k = p[_NP], p[_NP + 1], p[_NP + 2], p[_NP + 3]
    d = derivatives(z[0], z[1], z[2], z[3], z[6], c)
    ode = h * ca.vertcat(*d, w + k * (cmd - z[6]))
    dae = {"x": z, "p": p, "ode": ode}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000,
            "linear_multistep_method": "adams"}
    grid = np.linspace(0.0, 1.0, _K + 1)[1:]
    chunk = ca.integrator("tot_vehicle_chunk", "cvodes", dae, 0.0, grid, opts)
    one = ca.integrator("tot_vehicle_step", "cvodes", dae, 0.0, [1.0], opts)
    return chunk, one


@lru_cache(maxsize=32)
def _mapped(rtol: float, atol: float, n: int) -> ca.Function:
    """The single-step integrator mapped over ``n`` queries (sizes 1, 4, 16, 64)."""
    return _integrators(rtol, atol)[1].map(n)


def state_vector(vehicle: Vehicle, x0: Any) -> np.ndarray:
    """The 7-vector ``(u, v, r, psi, x, y, delta)`` of an initial state.

    ``x0``: ``None`` (straight running at ``U0``), a :class:`~tot_vehicle.VehicleState`, a
    mapping with some of its field names (the others from straight running), or a sequence of
    4, 6 or 7 numbers ``surge, v, r, psi[, x, y[, delta]]``.

    Raises
    ------
    InvalidParameterError
        A value is not finite, ``surge <= 0``, or ``|delta| > delta_max``.
    """
    base = list(vehicle.straight_running())
    if x0 is None:
        vals = base
    elif isinstance(x0, dict):
        unknown = set(x0) - set(VehicleState._fields)
        if unknown:
            raise InvalidParameterError("x0", sorted(unknown),
                                        f"keys among {list(VehicleState._fields)}")
        vals = [x0.get(n, b) for n, b in zip(VehicleState._fields, base, strict=True)]
    else:
        try:
            seq = list(x0)
        except TypeError:
            raise InvalidParameterError("x0", x0, "None, a VehicleState, a mapping or a "
                                        "sequence of 4, 6 or 7 numbers") from None
        if len(seq) not in (4, 6, 7):
            raise InvalidParameterError("x0", x0, "a sequence of 4, 6 or 7 numbers "
                                        "(surge, v, r, psi[, x, y[, delta]])")
        vals = seq + base[len(seq):]
    out = np.array([check_finite(f"x0.{n}", v) for n, v in
                    zip(VehicleState._fields, vals, strict=True)])
    if not out[0] > 0.0:
        raise InvalidParameterError("x0.surge", out[0], "> 0 m/s (the rudder needs way on)")
    if abs(out[6]) > vehicle.delta_max * (1.0 + 1e-12):
        raise InvalidParameterError("x0.delta", out[6],
                                    f"within +-delta_max = {vehicle.delta_max!r} rad")
    return out


@dataclass(frozen=True, eq=False)
class Simulation:
    """The result of :func:`simulate`: recorded arrays and exact evaluation at any time.

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle simulated (with its actuator).
    t : ndarray
        Recorded times (s), non-decreasing; a time is repeated where the rudder jumps.
    surge, v, r, psi, x, y, delta : ndarray
        The state at ``t`` (m/s, m/s, rad/s, rad, m, m, rad): ``delta`` is the rudder angle
        actually applied (saturated, rate-limited and lagged).
    delta_command : ndarray
        The rudder angle the actuator drives to at ``t`` (rad): ``sign x sat(command)`` of the
        command in force (after the actuator's delay).
    t_end : float
        Final time (s).
    command_times : tuple of float
        Times at which the command changed (s).
    rtol, atol : float
        The CVODES tolerances used.
    """

    vehicle: Vehicle
    t: np.ndarray
    surge: np.ndarray
    v: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    x: np.ndarray
    y: np.ndarray
    delta: np.ndarray
    delta_command: np.ndarray
    t_end: float
    command_times: tuple[float, ...]
    rtol: float
    atol: float
    _chunks: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)

    @property
    def duration(self) -> float:
        """``t_end`` (s)."""
        return self.t_end

    @property
    def final(self) -> VehicleState:
        """The state at ``t_end``."""
        return VehicleState(*(float(a[-1]) for a in (self.surge, self.v, self.r, self.psi,
                                                     self.x, self.y, self.delta)))

    def at(self, t: Any) -> VehicleState:
        """The state at time(s) ``t`` in ``[0, t_end]`` (s), vectorised.

        Exact to the integrator tolerance: each time is re-integrated with CVODES from the
        start of the integration chunk that contains it (no interpolation). Right-continuous
        where the rudder jumps."""
        tt = np.asarray(t, dtype=float)
        flat = tt.ravel()
        if flat.size and (not np.all(np.isfinite(flat)) or flat.min() < 0.0
                          or flat.max() > self.t_end * (1.0 + 1e-12) + 1e-300):
            raise InvalidParameterError("t", t, f"finite times in [0, t_end = {self.t_end!r}] s")
        starts, z0, pr = self._chunks
        j = np.clip(np.searchsorted(starts, flat, side="right") - 1, 0, starts.size - 1)
        h = flat - starts[j]
        out = np.empty((7, flat.size))
        for b0 in range(0, flat.size, _BLOCK):
            sl = slice(b0, min(b0 + _BLOCK, flat.size))
            n = sl.stop - sl.start
            size = next(k for k in (1, 4, 16, _BLOCK) if k >= n)
            F = _mapped(self.rtol, self.atol, size)
            Z = np.zeros((7, size))
            P = np.zeros((_NP + 4, size))
            Z[:, :] = z0[:, [j[sl.start]]]  # harmless padding
            P[:, :] = pr[:, [j[sl.start]]]
            P[_NP, :] = 0.0
            Z[:, :n] = z0[:, j[sl]]
            P[:, :n] = pr[:, j[sl]]
            P[_NP, :n] = h[sl]
            res = np.asarray(F(x0=Z, p=P)["xf"]).reshape(7, size)
            out[:, sl] = res[:, :n]
        shaped = [out[i].reshape(tt.shape) for i in range(7)]
        if tt.ndim == 0:
            shaped = [float(s) for s in shaped]
        return VehicleState(*shaped)


class _Recorder:
    def __init__(self, vehicle: Vehicle, z0: np.ndarray, rtol: float, atol: float) -> None:
        self.vehicle = vehicle
        self.pvec = vehicle.parameter_vector()
        self.chunk, _ = _integrators(rtol, atol)
        self.t = [0.0]
        self.z = [z0.copy()]
        self.cmd = [z0[6]]
        self.starts: list[float] = []
        self.zs: list[np.ndarray] = []
        self.ps: list[np.ndarray] = []

    def run(self, t0: float, dur: float, z: np.ndarray, w: float, c: float, k: float,
            cmd: float, max_chunk: float) -> np.ndarray:
        """Integrate ``dur`` seconds from ``(t0, z)`` with rudder law ``(w, c, k)``."""
        if dur <= 0.0:
            return z
        n = max(1, math.ceil(dur / max_chunk - 1e-9))
        hs = np.full(n, dur / n)
        tc = t0
        for i in range(n):
            p = np.concatenate([self.pvec, [hs[i], w, c, k]])
            if self.z[-1][6] != z[6] or self.cmd[-1] != cmd:  # a jump: record both sides
                self.t.append(tc)
                self.z.append(z.copy())
                self.cmd.append(cmd)
            try:
                xs = np.asarray(self.chunk(x0=z, p=p)["xf"])
            except RuntimeError as exc:
                raise DivergenceError(
                    f"the integration from t = {tc:.6g} s failed (state {z.tolist()}): "
                    f"{str(exc).splitlines()[-1] if str(exc) else exc!r}") from None
            if not np.all(np.isfinite(xs)):
                raise DivergenceError(f"the state became non-finite after t = {tc:.6g} s "
                                      f"(from {z.tolist()})")
            self.starts.append(tc)
            self.zs.append(z.copy())
            self.ps.append(p)
            grid = tc + hs[i] * np.linspace(0.0, 1.0, _K + 1)[1:]
            self.t.extend(grid.tolist())
            self.z.extend(xs.T)
            self.cmd.extend([cmd] * _K)
            z = xs[:, -1].copy()
            tc = t0 + hs[:i + 1].sum()
        return z


def _segment(rec: _Recorder, v: Vehicle, t0: float, dur: float, z: np.ndarray, cmd: float,
             max_chunk: float) -> np.ndarray:
    """Hold the (saturated) command ``cmd`` for ``dur`` seconds from ``(t0, z)``: split at the
    closed-form instants where the rudder's right-hand side changes form."""
    R, T = v.delta_rate_max, v.T_delta
    if R is None and T is None:
        z = z.copy()
        z[6] = cmd
        return rec.run(t0, dur, z, 0.0, cmd, 0.0, cmd, max_chunk)
    t = t0
    left = dur
    if R is not None:
        gap = cmd - z[6]
        band = 0.0 if T is None else T * R
        if abs(gap) > band:
            ramp = (abs(gap) - band) / R
            s = math.copysign(R, gap)
            if ramp >= left:
                return rec.run(t, left, z, s, cmd, 0.0, cmd, max_chunk)
            z = rec.run(t, ramp, z, s, cmd, 0.0, cmd, max_chunk)
            z[6] = cmd - math.copysign(band, gap)  # exact end of the ramp
            t += ramp
            left -= ramp
    if T is None:
        z = z.copy()
        z[6] = cmd
        return rec.run(t, left, z, 0.0, cmd, 0.0, cmd, max_chunk)
    return rec.run(t, left, z, 0.0, cmd, 1.0 / T, cmd, max_chunk)


def _schedule(command: Any, mode: str, t_end: float) -> list[tuple[float, float]]:
    """(start time, rudder) pairs of a schedule, ending with rudder 0 after its end."""
    if isinstance(command, int | float) and not isinstance(command, bool):
        return [(0.0, check_finite("command", command))]
    try:
        pairs = [tuple(p) for p in command]
    except TypeError:
        raise InvalidParameterError("command", command, "a number, a sequence of (duration, "
                                    "delta) pairs or a callable(t, state)") from None
    if not pairs:
        raise InvalidParameterError("command", command, "a non-empty schedule")
    out: list[tuple[float, float]] = []
    t = 0.0
    for i, p in enumerate(pairs):
        if len(p) != 2:
            raise InvalidParameterError(f"command[{i}]", p, "a (duration, delta) pair"
                                        if mode == "durations" else "a (time, delta) pair")
        a = check_finite(f"command[{i}][0]", p[0])
        d = check_finite(f"command[{i}][1]", p[1])
        if mode == "durations":
            if a < 0.0:
                raise InvalidParameterError(f"command[{i}][0]", a, ">= 0 s (a duration)")
            out.append((t, d))
            t += a
        else:
            if (i == 0 and a != 0.0) or (i > 0 and a < out[-1][0]):
                raise InvalidParameterError(f"command[{i}][0]", a, "0 for the first entry, "
                                            "then non-decreasing times (s)")
            out.append((a, d))
    if mode == "durations":
        out.append((t, 0.0))
    return out


def simulate(vehicle: Vehicle, command: Any, t_end: float, x0: Any = None, *,
             schedule: str = "durations", sample_time: float = DEFAULT_SAMPLE_TIME,
             output_dt: float | None = None, rtol: float = 1e-12,
             atol: float = 1e-12) -> Simulation:
    """Integrate the coupled model from ``x0`` for ``t_end`` seconds.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (its ``delta_rate_max`` and ``T_delta`` set the actuator).
    command : float, sequence of pairs, or callable
        - a number: a constant rudder command (rad);
        - a schedule, piecewise constant: ``[(duration, delta), ...]`` (s, rad), the rudder
          command returning to 0 after the last pair; or with ``schedule="times"``,
          ``[(t_start, delta), ...]`` with ``t_start`` from 0, non-decreasing, each held until
          the next (the last until ``t_end``);
        - a feedback law ``command(t, state) -> delta`` (``state`` a
          :class:`~tot_vehicle.VehicleState` of floats), sampled every ``sample_time`` s with
          a zero-order hold.
        Commands beyond ``+-delta_max`` are saturated.
    t_end : float
        Duration (s), ``> 0``.
    x0 : optional
        Initial state (see :func:`state_vector`); default straight running at ``U0``.
    schedule : {"durations", "times"}
        How the pairs of a schedule are read.
    sample_time : float
        Sample period of a feedback law (s), default :data:`DEFAULT_SAMPLE_TIME`.
    output_dt : float, optional
        Spacing of the recorded points (s); default ``t_end / 400``, and at most
        ``sample_time / 8`` for a feedback law (8 points per integration chunk).
    rtol, atol : float
        CVODES tolerances.

    Returns
    -------
    Simulation

    Raises
    ------
    InvalidParameterError
        Bad arguments, or a feedback law returned a non-finite command.
    DivergenceError
        The state became non-finite or CVODES failed.
    """
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", vehicle, "a tot_vehicle.Vehicle")
    t_end = check_positive("t_end", t_end, "s")
    if schedule not in ("durations", "times"):
        raise InvalidParameterError("schedule", schedule, "'durations' or 'times'")
    rtol = check_finite("rtol", rtol)
    atol = check_finite("atol", atol)
    if not (0.0 < rtol < 1.0 and 0.0 < atol):
        raise InvalidParameterError("rtol, atol", (rtol, atol), "0 < rtol < 1, atol > 0")
    z = state_vector(vehicle, x0)
    dmax = vehicle.delta_max
    act = vehicle.actuator
    sign = 1 if act is None else act.sign
    delay = 0.0 if act is None else act.delay
    c_lo, c_hi = (-dmax, dmax) if act is None else act.command_bounds(-dmax, dmax)
    feedback = callable(command)
    if feedback:
        sample_time = check_positive("sample_time", sample_time, "s")
    if output_dt is None:
        output_dt = t_end / 400.0
        if feedback:
            output_dt = min(output_dt, sample_time / _K)
    else:
        output_dt = check_positive("output_dt", output_dt, "s")
    check_points("t_end", t_end, t_end / output_dt, f"recorded points of output_dt = "
                 f"{output_dt:g} s")
    if feedback:
        check_points("t_end", t_end, t_end / sample_time, f"samples of sample_time = "
                     f"{sample_time:g} s")
    max_chunk = output_dt * _K
    if not vehicle.has_rudder_state:
        z[6] = 0.0 if x0 is None else z[6]
    rec = _Recorder(vehicle, z, rtol, atol)
    times: list[float] = []

    def target(c: float) -> float:
        """The rudder angle a command drives to: ``sign x sat(c)`` within the travel."""
        return min(dmax, max(-dmax, sign * min(c_hi, max(c_lo, c))))

    # commands take effect `delay` s after they are given: a queue of (time, target)
    pending: deque[tuple[float, float]] = deque()
    if feedback:
        law: Callable[[float, VehicleState], Any] = command
        n = max(1, math.ceil(t_end / sample_time - 1e-9))
        lag_steps = delay / sample_time
        whole = round(lag_steps)
        aligned = abs(lag_steps - whole) <= 1e-9 * max(1.0, lag_steps)

        def given(i: int, state: np.ndarray) -> None:
            t0 = i * sample_time
            try:
                raw = float(law(t0, VehicleState(*(float(q) for q in state))))
            except (TypeError, ValueError):
                raise InvalidParameterError("command(t, state)", "not a number",
                                            f"a finite rudder angle (rad) at t = {t0!r} s"
                                            ) from None
            if not math.isfinite(raw):
                raise InvalidParameterError("command(t, state)", raw,
                                            f"a finite rudder angle (rad) at t = {t0!r} s")
            pending.append(((i + whole) * sample_time if aligned else t0 + delay, target(raw)))

        samples = [i * sample_time for i in range(n)]
    else:
        for ts, d in _schedule(command, schedule, t_end):
            if pending and pending[-1][0] == ts + delay:
                pending.pop()            # a zero-length entry: the later one is in force
            pending.append((ts + delay, target(d)))
        samples = []
    held = z[6]                          # the target before the first command takes effect
    t = 0.0
    k = 0                                # next sample
    while t < t_end:
        if k < len(samples) and samples[k] <= t:
            given(k, z)
            k += 1
        while pending and pending[0][0] <= t:
            new = pending.popleft()[1]
            if not times or new != held:
                times.append(t)
            held = new
        t_next = min(samples[k] if k < len(samples) else math.inf,
                     pending[0][0] if pending else math.inf, t_end)
        z = _segment(rec, vehicle, t, t_next - t, z, held, max_chunk)
        t = t_next
    Z = np.array(rec.z).T
    chunks = (np.array(rec.starts), np.array(rec.zs).T, np.array(rec.ps).T)
    return Simulation(vehicle=vehicle, t=np.array(rec.t), surge=Z[0], v=Z[1], r=Z[2], psi=Z[3],
                      x=Z[4], y=Z[5], delta=Z[6], delta_command=np.array(rec.cmd), t_end=t_end,
                      command_times=tuple(times), rtol=rtol, atol=atol, _chunks=chunks)
