"""Synthetic logs: excitation signals and the plants they drive (``docs/identification.md``).

An *excitation* decides the input at each sample from the time and the measured heading and
rate (:class:`ZigZag`, :class:`Turn`, :class:`PRBS`, or an open-loop :class:`Schedule`): a
sampled feedback law with the controller protocol of :func:`tot_control.simulate`
(``initial_state``/``update``), so ``tot_control.simulate`` runs it as it runs any controller.
A *plant* is any plant of the protocol of :mod:`tot_control.plants`: the yaw model (its exact
:class:`tot_control.Plant`), the coupled vehicle of ``tot_vehicle``
(:class:`tot_control.VehiclePlant`, rudder in), a user's ``f(t, x, u)``
(:class:`tot_control.CallablePlant`), or a plant of your own; :func:`as_plant` picks the
adapter. :func:`synthesize_log` samples the plant at the log's times (possibly uneven), asks
the excitation for the input, holds it to the next sample while
:class:`tot_control.PlantIntegrator` integrates the plant exactly (CVODES, 1e-12), and returns
a :class:`~tot_identify.log.Log`, optionally with white noise on the heading and rate and a
wrapped heading.

The input changes only at the samples (an autopilot that acts on what it logs), so the log's
zero-order-hold input is exactly the input the plant saw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.errors import (
    DivergenceError,
    InvalidParameterError,
    check_finite,
    check_points,
    check_positive,
)
from tot_closedform.model import YawModel
from tot_control.plant import Plant
from tot_control.plants import CallablePlant, VehiclePlant
from tot_control.simulate import PlantIntegrator

from .log import INPUT_KINDS, Log

__all__ = ["PRBS", "Excitation", "ExcitationState", "Schedule", "Turn", "ZigZag", "as_plant",
           "input_kind_of", "sample_times", "synthesize_log"]


def _positive(name: str, value: Any) -> float:
    return check_positive(name, value)


def _sign(name: str, value: Any) -> int:
    if isinstance(value, bool) or value not in (1, -1):
        raise InvalidParameterError(name, value, "+1 or -1")
    return int(value)


# ------------------------------------------------------------------------------ excitations
class ExcitationState(NamedTuple):
    """What an excitation remembers between samples (immutable: ``update`` is a pure step).

    ``t`` the time of the last sample (s), ``started`` whether one was seen, ``psi0`` the
    heading at the first sample (rad), ``u`` the last input, ``mode``/``side``/``mark`` the
    excitation's own memory (see each class), ``done`` the log should end here."""

    t: float = 0.0
    started: bool = False
    psi0: float = 0.0
    u: float = 0.0
    mode: int = 0
    side: float = 0.0
    mark: float = 0.0
    done: bool = False


class Excitation:
    """Base of the excitations: a sampled law ``(t, psi, r) -> input`` with an immutable state.

    A subclass implements :meth:`step`; :meth:`update` is the controller protocol of
    :func:`tot_control.simulate` (the time advances by ``dt`` per sample, the reference is not
    used) and :meth:`finished` says when a log should end.
    """

    def initial_state(self) -> ExcitationState:
        """The state before the first sample."""
        return ExcitationState()

    def step(self, state: ExcitationState, t: float, psi: float, r: float
             ) -> tuple[float, ExcitationState]:
        """The input for the sample at time ``t`` (s) with heading ``psi`` (rad) and rate
        ``r`` (rad/s), and the next state. Samples come in time order."""
        raise NotImplementedError

    def update(self, state: ExcitationState, psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, ExcitationState]:
        """The controller protocol of :func:`tot_control.simulate`: ``(u, nan, state)``; the
        first sample is at ``t = 0``, each next one ``dt`` (s) later."""
        t = state.t + dt if state.started else 0.0
        u, st = self.step(state, t, psi, r)
        return u, math.nan, st

    def finished(self, state: ExcitationState) -> bool:
        """True once the log should end (at the sample that returned this state)."""
        return state.done

    @staticmethod
    def _first(state: ExcitationState, t: float, psi: float) -> ExcitationState:
        return state._replace(t=t) if state.started else state._replace(t=t, started=True,
                                                                        psi0=psi)


@dataclass(frozen=True)
class ZigZag(Excitation):
    """The ``m/n`` zig-zag (Kempf) manoeuvre: input ``+-amplitude``, reversed each time the
    heading passes ``heading`` beyond the initial heading on the side it is turning to.

    Parameters
    ----------
    amplitude : float
        The input's magnitude ``m`` (the input's units: N m, or rad for a rudder).
    heading : float
        The switching heading ``n`` (rad) relative to the initial heading.
    first : {+1, -1}
        The sign of the first input.

    For a rudder, ``ZigZag(radians(20), radians(20))`` is the 20/20 zig-zag. The switching
    side is learned from the heading (the first time ``|psi - psi0| >= n``), so it works
    whichever way the input turns the vehicle.
    """

    amplitude: float
    heading: float
    first: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _positive("amplitude", self.amplitude))
        object.__setattr__(self, "heading", _positive("heading", self.heading))
        object.__setattr__(self, "first", _sign("first", self.first))

    def step(self, state: ExcitationState, t: float, psi: float, r: float
             ) -> tuple[float, ExcitationState]:
        if not state.started:
            state = self._first(state, t, psi)._replace(u=self.first * self.amplitude)
        else:
            state = state._replace(t=t)
        d = psi - state.psi0
        u, side = state.u, state.side
        if side == 0.0 and abs(d) >= self.heading:
            side = math.copysign(1.0, d)
        if side != 0.0 and side * d >= self.heading:
            u, side = -u, -side
        return u, state._replace(u=u, side=side)


@dataclass(frozen=True)
class Turn(Excitation):
    """A full-input turn of a given size: ``direction * amplitude`` until the heading has
    changed by ``size``, then the opposite input until the yaw rate reverses (the turn is
    stopped), then 0.

    Parameters
    ----------
    size : float
        Heading change (rad) at which the input reverses.
    amplitude : float
        Input magnitude (N m or rad).
    direction : {+1, -1}
        Sign of the first input.
    settle : float or None
        The log ends ``settle`` seconds (default 1) after the turn has stopped; ``None``
        holds the input at 0 until ``t_end`` (so does :func:`tot_control.simulate`, which runs
        to its own end). (On a vehicle that is unstable in straight running, a long tail at
        zero input is a turn the yaw model cannot produce.)
    """

    size: float
    amplitude: float
    direction: int = 1
    settle: float | None = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", _positive("size", self.size))
        object.__setattr__(self, "amplitude", _positive("amplitude", self.amplitude))
        object.__setattr__(self, "direction", _sign("direction", self.direction))
        if self.settle is not None:
            v = check_finite("settle", self.settle)
            if v < 0.0:
                raise InvalidParameterError("settle", v, ">= 0 s, or None")
            object.__setattr__(self, "settle", v)

    def step(self, state: ExcitationState, t: float, psi: float, r: float
             ) -> tuple[float, ExcitationState]:
        # mode 0: turning; 1: braking (side: the sign of r when it began); 2: stopped at mark
        state = self._first(state, t, psi)
        mode, side, mark = state.mode, state.side, state.mark
        if mode == 0 and abs(psi - state.psi0) >= self.size:
            mode, side = 1, math.copysign(1.0, r)
        if mode == 1 and r * side <= 0.0:
            mode, mark = 2, t
        done = mode == 2 and self.settle is not None and t >= mark + self.settle - 1e-9
        u = self.direction * self.amplitude
        u = (u, -u, 0.0)[mode]
        return u, state._replace(u=u, mode=mode, side=side, mark=mark, done=done)


@lru_cache(maxsize=64)
def _prbs_bits(seed: int, n: int) -> tuple[float, ...]:
    """The first ``n`` signs of the sequence of ``seed`` (one draw each, in order)."""
    rng = np.random.default_rng(seed)
    return tuple(float(rng.choice((-1.0, 1.0))) for _ in range(n))


@dataclass(frozen=True)
class PRBS(Excitation):
    """A pseudo-random binary sequence ``+-amplitude``: a new random sign every ``bit_time``
    (s), from the seed (reproducible).

    Parameters
    ----------
    amplitude : float
        Input magnitude (N m or rad).
    bit_time : float
        Duration of one bit (s); choose it near the vehicle's time constant.
    seed : int
        Seed of ``numpy.random.default_rng``.
    """

    amplitude: float
    bit_time: float
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _positive("amplitude", self.amplitude))
        object.__setattr__(self, "bit_time", _positive("bit_time", self.bit_time))

    def step(self, state: ExcitationState, t: float, psi: float, r: float
             ) -> tuple[float, ExcitationState]:
        k = max(int(math.floor(t / self.bit_time + 1e-9)), 0)
        n = 1 << (k + 1).bit_length()  # draws in blocks: the same signs whatever the log
        u = self.amplitude * _prbs_bits(int(self.seed), n)[k]
        return u, self._first(state, t, psi)._replace(u=u)


@dataclass(frozen=True, eq=False)
class Schedule(Excitation):
    """An open-loop piecewise-constant input: ``values[i]`` from ``times[i]`` (s) on (before
    ``times[0]``: ``values[0]``)."""

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(self.times, dtype=float).ravel()
        v = np.array(self.values, dtype=float).ravel()
        if t.size == 0 or t.size != v.size:
            raise InvalidParameterError("values", v.size, f"as many values as times ({t.size})"
                                        ", at least one")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise InvalidParameterError("times/values", "non-finite", "finite numbers")
        if np.any(np.diff(t) <= 0.0):
            raise InvalidParameterError("times", t.tolist(), "strictly increasing")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    def step(self, state: ExcitationState, t: float, psi: float, r: float
             ) -> tuple[float, ExcitationState]:
        # 1e-9 s: a switch time reached by summing sample periods still switches on time
        i = int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1
        u = float(self.values[max(i, 0)])
        return u, self._first(state, t, psi)._replace(u=u)


# ------------------------------------------------------------------------------------ plants
def as_plant(obj: Any, **kwargs: Any) -> Any:
    """A plant of the protocol of :mod:`tot_control.plants` for :func:`synthesize_log`.

    - a :class:`~tot_closedform.YawModel`: its exact plant, :class:`tot_control.Plant`
      (``Plant.exact``; input a torque, N m, or the command of the model's actuator, behind
      it);
    - a :class:`tot_vehicle.Vehicle`: :class:`tot_control.VehiclePlant` driven by the
      vehicle's own command (``input="command"``: the log's ``delta`` is the rudder command,
      rad, whichever way it turns the vehicle), behind the vehicle's actuator (its sign, lag
      and rate limit);
    - a callable ``f(t, x, u) -> dx/dt``: :class:`tot_control.CallablePlant` (``kwargs``:
      ``state_names``, ``u_min``, ``u_max``, ...);
    - a plant (anything with ``state_names``, ``u_min``, ``u_max``, ``initial_state`` and
      ``outputs``): returned as is.
    """
    if isinstance(obj, YawModel):
        return Plant.exact(obj)
    if all(hasattr(obj, m) for m in ("state_names", "u_min", "u_max", "initial_state",
                                     "outputs")):
        return obj
    from tot_vehicle import Vehicle

    if isinstance(obj, Vehicle):
        return VehiclePlant(obj, input="command", **kwargs)
    if callable(obj):
        return CallablePlant(obj, **kwargs)
    raise InvalidParameterError("plant", type(obj).__name__,
                                "a YawModel, a tot_vehicle.Vehicle, a callable f(t, x, u) or a "
                                "plant of tot_control.plants")


def input_kind_of(plant: Any) -> str:
    """What a plant's input is for a log: ``"rudder"`` for a vehicle driven by its rudder, else
    the plant's ``input_kind`` attribute, else ``"torque"``."""
    if isinstance(plant, VehiclePlant):
        return "torque" if plant.input == "moment" else "rudder"
    return str(getattr(plant, "input_kind", "torque"))


#: Extra log columns of state components (name -> column header) where the state name would
#: read as another column (``u``, ``delta``) or needs a unit; other names get ``[-]``.
_STATE_COLUMNS = {"surge": "surge [m/s]", "v": "v [m/s]", "x": "x [m]", "y": "y [m]",
                  "delta": "delta_actual [rad]", "torque": "torque_actual [N m]"}


def _extra_columns(plant: Any) -> list[tuple[int, str]]:
    """(index, header) of the state components other than the heading and the rate."""
    names = tuple(plant.state_names)
    probe = np.arange(len(names), dtype=float)
    psi_i, r_i = (int(v) for v in plant.outputs(probe))
    return [(i, _STATE_COLUMNS.get(n, f"{n} [-]")) for i, n in enumerate(names)
            if i not in (psi_i, r_i)]


# ---------------------------------------------------------------------------------- the log
def sample_times(t_end: float, rate: float, jitter: float = 0.0,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """``0, 1/rate, ..., t_end`` (s), each interior time moved by up to ``+-jitter/2``
    sample periods (uniformly at random, ``0 <= jitter < 1``: still strictly increasing)."""
    t_end = _positive("t_end", t_end)
    rate = _positive("rate", rate)
    jitter = check_finite("jitter", jitter)
    if not 0.0 <= jitter < 1.0:
        raise InvalidParameterError("jitter", jitter, "in [0, 1) sample periods")
    check_points("t_end", t_end, t_end * rate, f"samples at rate = {rate:g} Hz")
    n = int(round(t_end * rate))
    if n < 1:
        raise InvalidParameterError("t_end", t_end, f">= one sample period (1/rate = "
                                    f"{1.0 / rate:.6g} s)")
    t = np.arange(n + 1) / rate
    t[-1] = t_end
    if jitter > 0.0:
        rng = rng if rng is not None else np.random.default_rng()
        t[1:-1] += (rng.random(n - 1) - 0.5) * jitter / rate
    return t


def synthesize_log(plant: Any, excitation: Excitation, t_end: float, *, rate: float = 20.0,
                   times: Any = None, jitter: float = 0.0, noise_psi: float = 0.0,
                   noise_r: float = 0.0, seed: int | None = None, wrap: bool = False,
                   name: str = "", input_kind: str | None = None, psi0: float = 0.0,
                   r0: float = 0.0, x0: Any = None, noise_v: float = 0.0,
                   noise_surge: float = 0.0, actual_rudder: bool = False) -> Log:
    """Drive ``plant`` by ``excitation`` and log it.

    At each sample time the excitation sees the plant's (noise-free) heading and rate and
    returns the input; the input, clipped to the plant's ``[u_min, u_max]`` as
    :func:`tot_control.simulate` clips it, is held to the next sample while
    :class:`tot_control.PlantIntegrator` integrates the plant exactly (CVODES, tolerances
    1e-12) over that interval, whatever its length.

    Parameters
    ----------
    plant : YawModel, tot_vehicle.Vehicle, callable or plant
        See :func:`as_plant`.
    excitation : Excitation
        :class:`ZigZag`, :class:`Turn`, :class:`PRBS`, :class:`Schedule` or your own.
    t_end : float
        Log length (s).
    rate : float
        Sample rate (Hz) when ``times`` is not given.
    times : array_like, optional
        The sample times (s) instead.
    jitter : float
        Uneven sampling: see :func:`sample_times`.
    noise_psi, noise_r : float
        Standard deviations of white Gaussian noise added to the logged heading (rad) and rate
        (rad/s); the excitation acts on the noise-free state.
    noise_v, noise_surge : float
        The same for the sway and surge velocities (m/s) of a coupled vehicle's log.
    seed : int, optional
        Seed for the noise and the jitter.
    wrap : bool
        Log the heading wrapped to ``[-pi, pi]``.
    name : str
        The log's name.
    input_kind : {"torque", "rudder"}, optional
        Overrides the plant's (:func:`input_kind_of`).
    psi0, r0 : float
        Initial heading (rad) and yaw rate (rad/s): ``plant.initial_state(psi0, r0)``.
    x0 : sequence of float, optional
        The plant's full initial state instead (``plant.state_names``).
    actual_rudder : bool
        Log the actual rudder angle behind a vehicle's actuator (the ``delta_actual`` column);
        default False: a command-only log, as most autopilots record.

    Returns
    -------
    Log
        ``source`` says how it was made. For the coupled vehicle
        (:class:`tot_control.VehiclePlant`) the sway and surge velocities are the log's ``v``
        and ``surge`` (what :func:`tot_identify.fit_vehicle` fits) and, with
        ``actual_rudder``, the actual rudder angle ``delta_actual``; the plant's other state
        components (position, a user plant's states) are extra columns.

    Raises
    ------
    InvalidParameterError
        Bad settings (negative noise, bad sample times, an input kind not known, ...).
    DivergenceError
        The plant's state became non-finite.
    """
    p = as_plant(plant)
    kind = input_kind or input_kind_of(p)
    if kind not in INPUT_KINDS:
        raise InvalidParameterError("input_kind", kind, f"one of {sorted(INPUT_KINDS)}")
    noise_psi = check_finite("noise_psi", noise_psi)
    noise_r = check_finite("noise_r", noise_r)
    noise_v = check_finite("noise_v", noise_v)
    noise_surge = check_finite("noise_surge", noise_surge)
    if min(noise_psi, noise_r, noise_v, noise_surge) < 0.0:
        raise InvalidParameterError("noise", (noise_psi, noise_r, noise_v, noise_surge), ">= 0")
    rng = np.random.default_rng(seed)
    if times is None:
        t = sample_times(t_end, rate, jitter, rng)
    else:
        t = np.array(times, dtype=float).ravel()
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise InvalidParameterError("times", f"{t.size} values", "finite, strictly "
                                        "increasing, at least 2")
    if x0 is None:
        x = np.asarray(p.initial_state(check_finite("psi0", psi0), check_finite("r0", r0)),
                       dtype=float).reshape(-1)
    else:
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.size != len(p.state_names) or not np.all(np.isfinite(x)):
            raise InvalidParameterError("x0", x0, f"{len(p.state_names)} finite numbers "
                                        f"({', '.join(p.state_names)})")
    integrator = PlantIntegrator(p)
    columns = _extra_columns(p)
    lo, hi = float(p.u_min), float(p.u_max)
    state = excitation.initial_state()
    n = t.size
    X = np.empty((n, x.size))
    u = np.empty(n)
    for k in range(n):
        X[k] = x
        ps, rs = (float(v) for v in p.outputs(x))
        cmd, state = excitation.step(state, float(t[k]), ps, rs)
        if excitation.finished(state):  # the excitation ends the log here
            if k < 2:
                raise InvalidParameterError("excitation", "ended", "a log of >= 2 samples",
                                            detail=f"it ended at t = {t[k]:.6g} s")
            u[k] = u[k - 1]
            n = k + 1
            t, X, u = t[:n], X[:n], u[:n]
            break
        cmd = float(cmd)
        if not math.isfinite(cmd):
            raise InvalidParameterError("excitation", cmd, "a finite input",
                                        detail=f"at t = {t[k]:.6g} s")
        u[k] = min(max(cmd, lo), hi)
        if k < n - 1:
            x = integrator.advance(float(t[k]), x, u[k], float(t[k + 1] - t[k]))
            if not np.all(np.isfinite(x)):
                raise DivergenceError(f"the plant's state is not finite at t = "
                                         f"{t[k + 1]:.6g} s")
    psi, r = (np.array(v, dtype=float) for v in p.outputs(X.T))
    if noise_psi > 0.0:
        psi = psi + noise_psi * rng.standard_normal(n)
    if noise_r > 0.0:
        r = r + noise_r * rng.standard_normal(n)
    if wrap:
        psi = psi - 2.0 * np.pi * np.round(psi / (2.0 * np.pi))
    vel: dict[str, np.ndarray] = {}
    names = tuple(p.state_names)
    if {"v", "surge"} <= set(names):    # a coupled vehicle (VehiclePlant or a user's own)
        for key, state, sd in (("v", "v", noise_v), ("surge", "surge", noise_surge)):
            col = X[:, names.index(state)].copy()
            vel[key] = col + sd * rng.standard_normal(n) if sd > 0.0 else col
        if "delta" in names:
            if actual_rudder:
                vel["delta_actual"] = X[:, names.index("delta")].copy()
        elif actual_rudder and isinstance(p, VehiclePlant):
            # an instantaneous fin: the angle at t_k is the one acting over the interval
            # before it (the left limit, as a fin's state is logged), the first 0
            held = np.concatenate([[0.0], u[:-1]])
            vel["delta_actual"] = p.rudder_per_input * held
        columns = [(i, c) for i, c in columns if names[i] not in ("surge", "v", "delta")]
        noise = (f"noise psi {noise_psi:g} rad, r {noise_r:g} rad/s, v {noise_v:g} m/s, "
                 f"surge {noise_surge:g} m/s")
    else:
        noise = f"noise psi {noise_psi:g} rad, r {noise_r:g} rad/s"
    src = (f"synthetic: {type(p).__name__}, {excitation!r}, {n} samples over {t[-1]:.6g} s, "
           f"{noise}, seed {seed}")
    extra = {col: X[:, i].copy() for i, col in columns}
    return Log(t=t, psi=psi, r=r, u=u, input_kind=kind, name=name, source=src, extra=extra,
               **vel)
