"""Synthetic logs: excitation signals and the plants they drive (``docs/identification.md``).

An *excitation* decides the input at each sample from the time and the measured heading and
rate (:class:`ZigZag`, :class:`Turn`, :class:`PRBS`, or an open-loop :class:`Schedule`). A
*plant* advances its state over one sample interval under a held input (:class:`YawPlant`: the
yaw model, integrated exactly by CVODES; :class:`FunctionPlant`: a callable of your own; the
coupled vehicle of ``tot_vehicle`` through :func:`as_plant`). :func:`synthesize_log` runs one
on the other at the sample times and returns a :class:`~tot_identify.log.Log`, optionally with
white noise on the heading and rate, uneven sampling and a wrapped heading.

The input changes only at the samples (an autopilot that acts on what it logs), so the log's
zero-order-hold input is exactly the input the plant saw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel
from tot_numeric.verify import resimulate

from .log import INPUT_KINDS, Log

__all__ = ["PRBS", "Excitation", "FunctionPlant", "Plant", "Schedule", "Turn", "YawPlant",
           "ZigZag", "as_plant", "sample_times", "synthesize_log"]

Controller = Callable[[float, float, float], 'float | None']


def _positive(name: str, value: Any) -> float:
    v = check_finite(name, value)
    if not v > 0.0:
        raise InvalidParameterError(name, v, "> 0")
    return v


def _sign(name: str, value: Any) -> int:
    if isinstance(value, bool) or value not in (1, -1):
        raise InvalidParameterError(name, value, "+1 or -1")
    return int(value)


# ------------------------------------------------------------------------------ excitations
@runtime_checkable
class Excitation(Protocol):
    """What :func:`synthesize_log` needs of an excitation."""

    def controller(self) -> Controller:
        """A fresh, stateful ``(t, psi, r) -> input`` (s, rad, rad/s), called once per sample
        in time order; returning ``None`` ends the log at that sample (its input is then the
        previous one)."""


@dataclass(frozen=True)
class ZigZag:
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

    def controller(self) -> Controller:
        state = {"u": self.first * self.amplitude, "side": 0.0, "psi0": None}

        def ctrl(t: float, psi: float, r: float) -> float:
            if state["psi0"] is None:
                state["psi0"] = psi
            d = psi - state["psi0"]
            if state["side"] == 0.0 and abs(d) >= self.heading:
                state["side"] = math.copysign(1.0, d)
            if state["side"] != 0.0 and state["side"] * d >= self.heading:
                state["u"] = -state["u"]
                state["side"] = -state["side"]
            return state["u"]

        return ctrl


@dataclass(frozen=True)
class Turn:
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
        holds the input at 0 until ``t_end``. (On a vehicle that is unstable in straight
        running, a long tail at zero input is a turn the yaw model cannot produce.)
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

    def controller(self) -> Controller:
        state: dict[str, Any] = {"phase": 0, "psi0": None, "r_sign": 0.0, "t_stop": None}

        def ctrl(t: float, psi: float, r: float) -> float | None:
            if state["psi0"] is None:
                state["psi0"] = psi
            u = self.direction * self.amplitude
            if state["phase"] == 0 and abs(psi - state["psi0"]) >= self.size:
                state["phase"] = 1
                state["r_sign"] = math.copysign(1.0, r)
            if state["phase"] == 1 and r * state["r_sign"] <= 0.0:
                state["phase"] = 2
                state["t_stop"] = t
            if (state["phase"] == 2 and self.settle is not None
                    and t >= state["t_stop"] + self.settle - 1e-9):
                return None
            return (u, -u, 0.0)[state["phase"]]

        return ctrl


@dataclass(frozen=True)
class PRBS:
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

    def controller(self) -> Controller:
        rng = np.random.default_rng(self.seed)
        bits: list[float] = []

        def ctrl(t: float, psi: float, r: float) -> float:
            k = int(math.floor(t / self.bit_time + 1e-9))
            while len(bits) <= k:
                bits.append(float(rng.choice((-1.0, 1.0))))
            return self.amplitude * bits[k]

        return ctrl


@dataclass(frozen=True, eq=False)
class Schedule:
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

    def controller(self) -> Controller:
        def ctrl(t: float, psi: float, r: float) -> float:
            i = int(np.searchsorted(self.times, t + 1e-12, side="right")) - 1
            return float(self.values[max(i, 0)])

        return ctrl


# ------------------------------------------------------------------------------------ plants
@runtime_checkable
class Plant(Protocol):
    """What :func:`synthesize_log` needs of a plant."""

    input_kind: str

    def initial_state(self) -> np.ndarray:
        """The state at the start of the log."""

    def step(self, state: np.ndarray, u: float, h: float) -> np.ndarray:
        """The state after ``h`` seconds under the held input ``u``."""

    def measure(self, state: np.ndarray) -> tuple[float, float]:
        """``(psi, r)`` (rad, rad/s) of a state."""

    def extra(self, state: np.ndarray) -> dict[str, float]:
        """Other logged quantities (``"name [unit]" -> value``); may be empty."""


@dataclass(frozen=True)
class YawPlant:
    """The yaw model ``psi' = r``, ``r' = a r|r| + b r + u/alpha``, integrated exactly between
    samples by CVODES (:func:`tot_numeric.verify.resimulate`, tolerances 1e-12); state
    ``(psi, r)``. Its input is the model's (``input_kind`` says what to call it)."""

    model: YawModel
    psi0: float = 0.0
    r0: float = 0.0
    input_kind: str = "torque"

    def initial_state(self) -> np.ndarray:
        return np.array([self.psi0, self.r0], dtype=float)

    def step(self, state: np.ndarray, u: float, h: float) -> np.ndarray:
        return resimulate(self.model, float(state[0]), float(state[1]), [h], [u])[0]

    def measure(self, state: np.ndarray) -> tuple[float, float]:
        return float(state[0]), float(state[1])

    def extra(self, state: np.ndarray) -> dict[str, float]:
        return {}


@dataclass(frozen=True)
class FunctionPlant:
    """A plant of your own: ``step(state, u, h) -> state`` with ``state[0]`` the heading (rad)
    and ``state[1]`` the yaw rate (rad/s); ``x0`` the initial state."""

    step_function: Callable[[np.ndarray, float, float], Any]
    x0: Any = field(default_factory=lambda: np.zeros(2))
    input_kind: str = "torque"

    def initial_state(self) -> np.ndarray:
        x = np.array(self.x0, dtype=float).ravel()
        if x.size < 2:
            raise InvalidParameterError("x0", x.tolist(), "a state with psi and r first")
        return x

    def step(self, state: np.ndarray, u: float, h: float) -> np.ndarray:
        return np.array(self.step_function(state, u, h), dtype=float).ravel()

    def measure(self, state: np.ndarray) -> tuple[float, float]:
        return float(state[0]), float(state[1])

    def extra(self, state: np.ndarray) -> dict[str, float]:
        return {}


def as_plant(obj: Any, **kwargs: Any) -> Plant:
    """A :class:`Plant` from a :class:`YawModel` (:class:`YawPlant`), a ``tot_vehicle``
    vehicle (its rudder input), a callable ``step(state, u, h)`` (:class:`FunctionPlant`), or a
    plant (returned as is). ``kwargs`` go to the adapter."""
    if isinstance(obj, YawModel):
        return YawPlant(obj, **kwargs)
    if all(hasattr(obj, m) for m in ("initial_state", "step", "measure", "input_kind")):
        return obj
    vehicle_plant = _vehicle_plant(obj, kwargs)
    if vehicle_plant is not None:
        return vehicle_plant
    if callable(obj):
        return FunctionPlant(obj, **kwargs)
    raise InvalidParameterError("plant", type(obj).__name__,
                                "a YawModel, a tot_vehicle.Vehicle, a step(state, u, h) "
                                "callable or a Plant")


def _vehicle_plant(obj: Any, kwargs: dict[str, Any]) -> Plant | None:
    """The coupled-vehicle adapter, when ``tot_vehicle`` is installed and ``obj`` is one."""
    try:
        from .vehicle import VehiclePlant, is_vehicle
    except ImportError:  # pragma: no cover - tot_vehicle not installed
        return None
    return VehiclePlant(obj, **kwargs) if is_vehicle(obj) else None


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
                   name: str = "", input_kind: str | None = None) -> Log:
    """Drive ``plant`` by ``excitation`` and log it.

    Parameters
    ----------
    plant : YawModel, tot_vehicle.Vehicle, callable or Plant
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
    seed : int, optional
        Seed for the noise and the jitter.
    wrap : bool
        Log the heading wrapped to ``[-pi, pi]``.
    name : str
        The log's name.
    input_kind : {"torque", "rudder"}, optional
        Overrides the plant's.

    Returns
    -------
    Log
        ``source`` says how it was made.
    """
    p = as_plant(plant)
    kind = input_kind or p.input_kind
    if kind not in INPUT_KINDS:
        raise InvalidParameterError("input_kind", kind, f"one of {sorted(INPUT_KINDS)}")
    noise_psi = check_finite("noise_psi", noise_psi)
    noise_r = check_finite("noise_r", noise_r)
    if noise_psi < 0.0 or noise_r < 0.0:
        raise InvalidParameterError("noise", (noise_psi, noise_r), ">= 0")
    rng = np.random.default_rng(seed)
    if times is None:
        t = sample_times(t_end, rate, jitter, rng)
    else:
        t = np.array(times, dtype=float).ravel()
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise InvalidParameterError("times", f"{t.size} values", "finite, strictly "
                                        "increasing, at least 2")
    ctrl = excitation.controller()
    x = p.initial_state()
    n = t.size
    psi = np.empty(n)
    r = np.empty(n)
    u = np.empty(n)
    extra: dict[str, np.ndarray] = {}
    for k in range(n):
        psi[k], r[k] = p.measure(x)
        for key, val in p.extra(x).items():
            extra.setdefault(key, np.empty(n))[k] = val
        cmd = ctrl(float(t[k]), psi[k], r[k])
        if cmd is None:  # the excitation ends the log here
            if k < 2:
                raise InvalidParameterError("excitation", "ended", "a log of >= 2 samples",
                                            detail=f"it ended at t = {t[k]:.6g} s")
            u[k] = u[k - 1]
            n = k + 1
            t, psi, r, u = t[:n], psi[:n], r[:n], u[:n]
            extra = {key: val[:n] for key, val in extra.items()}
            break
        u[k] = float(cmd)
        if not math.isfinite(u[k]):
            raise InvalidParameterError("excitation", u[k], "a finite input",
                                        detail=f"at t = {t[k]:.6g} s")
        if k < n - 1:
            x = p.step(x, u[k], float(t[k + 1] - t[k]))
            if not np.all(np.isfinite(x)):
                raise FloatingPointError(f"the plant's state is not finite at t = "
                                         f"{t[k + 1]:.6g} s")
    if noise_psi > 0.0:
        psi = psi + noise_psi * rng.standard_normal(n)
    if noise_r > 0.0:
        r = r + noise_r * rng.standard_normal(n)
    if wrap:
        psi = psi - 2.0 * np.pi * np.round(psi / (2.0 * np.pi))
    src = (f"synthetic: {type(p).__name__}, {excitation!r}, {n} samples over {t[-1]:.6g} s, "
           f"noise psi {noise_psi:g} rad, r {noise_r:g} rad/s, seed {seed}")
    return Log(t=t, psi=psi, r=r, u=u, input_kind=kind, name=name, source=src, extra=extra)
