"""The plant protocol of :func:`tot_control.simulate`, an actuator model, and a user's own plant.

A plant is anything with (``docs/control.md``, "The plant protocol"):

``state_names``
    Names of the state components (a tuple of str; its length is the state dimension).
``u_min``, ``u_max``
    Actuator limits, in the plant's input units (N m for a torque, rad for a rudder angle).
    The simulator clips every command to them and records the command before clipping too.
``initial_state(psi0, r0)``
    The full state (a sequence of floats) at heading ``psi0`` (rad) and yaw rate ``r0``
    (rad/s); the plant chooses the other components (an actuator at rest, a vehicle at its
    cruise speed without sway).
``outputs(x)``
    The measured ``(psi, r)`` (rad, rad/s) of a state ``x`` (indexable; numpy arrays of shape
    ``(n,)`` or ``(n, N)``).
``derivative(t, x, u)``
    ``dx/dt`` as a sequence of expressions, written once for every backend: the simulator
    calls it with CasADi symbols and integrates it with a CasADi integrator (``rk`` at a fixed
    step, or CVODES). Use arithmetic operators, ``abs`` and numpy ufuncs (or CasADi
    functions); a function that cannot be traced (``math.sin``, an ``if`` on a value) still
    works, through a slower callback (:class:`CallablePlant` checks the trace).

and optionally

``exogenous(t_mid)`` with ``derivative(t, x, u, w)``
    Piecewise-constant exogenous inputs ``w`` (an array ``(n_w, len(t_mid))``), evaluated at
    the middle of each integration step: switches that must act on whole steps (the
    disturbance window of :class:`~tot_control.plant.Plant`).
``step(t, x, u, h)``
    Instead of ``derivative``: the plant advances its own state by ``h`` seconds (an external
    simulator); the simulator then calls it once per integration step.

:class:`~tot_control.plant.Plant` (the uncertain 1-DOF yaw plant of the paper),
:class:`CallablePlant` (a user's function) and :class:`VehiclePlant` (the coupled
surge-sway-yaw vehicle of :mod:`tot_vehicle`) implement it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite

__all__ = ["Actuator", "CallablePlant", "ControlledPlant", "VehiclePlant", "is_symbolic"]


def is_symbolic(x: Any) -> bool:
    """True for CasADi symbols and expressions (``SX``, ``MX``, ``DM`` scalars included)."""
    return isinstance(x, ca.SX | ca.MX | ca.DM)


def _fn(x: Any, name: str) -> Callable[[Any], Any]:
    """``casadi.<name>`` for symbolic ``x``, ``numpy.<name>`` otherwise."""
    return getattr(ca, name) if is_symbolic(x) else getattr(np, name)


@runtime_checkable
class ControlledPlant(Protocol):
    """What :func:`tot_control.simulate` needs from a plant (see the module docstring)."""

    state_names: tuple[str, ...]
    u_min: float
    u_max: float

    def initial_state(self, psi0: float, r0: float) -> Sequence[float]:
        """Full state at heading ``psi0`` (rad) and rate ``r0`` (rad/s)."""
        ...

    def outputs(self, x: Any) -> tuple[Any, Any]:
        """Heading (rad) and yaw rate (rad/s) of the state ``x``."""
        ...


@dataclass(frozen=True)
class Actuator:
    """First-order actuator with a rate limit: ``y' = clip((u - y)/T, -R, R)``.

    ``y`` is the actuator's position (the fin angle, or the delivered torque), ``u`` the
    (clipped) command, ``T`` the lag and ``R`` the rate limit, in the plant's input units. A
    pure rate limiter is the limit of a short lag: give a ``T`` of a few integration steps
    (the simulator refuses an integration step longer than ``T``: explicit RK4 would be
    unstable).

    Parameters
    ----------
    time_constant : float
        Lag ``T`` (s), ``> 0``.
    rate_limit : float
        ``R`` (input units per s), ``> 0``; ``inf`` (default) for none.
    """

    time_constant: float
    rate_limit: float = math.inf

    def __post_init__(self) -> None:
        T = check_finite("time_constant", self.time_constant)
        if not T > 0.0:
            raise InvalidParameterError("time_constant", self.time_constant, "> 0 s")
        R = float(self.rate_limit)
        if math.isnan(R) or not R > 0.0:
            raise InvalidParameterError("rate_limit", self.rate_limit, "> 0 (inf for none)")
        object.__setattr__(self, "time_constant", T)
        object.__setattr__(self, "rate_limit", R)

    def derivative(self, y: Any, u: Any) -> Any:
        """``y'`` (input units per s) for position ``y`` and command ``u``; any backend."""
        v = (u - y) / self.time_constant
        if math.isinf(self.rate_limit):
            return v
        R = self.rate_limit
        if is_symbolic(v):
            return ca.fmin(ca.fmax(v, -R), R)
        return np.clip(v, -R, R)


@dataclass(frozen=True)
class CallablePlant:
    """A user's own plant from a function ``f(t, x, u) -> dx/dt``.

    The minimal thing a user writes (``docs/control.md``)::

        def f(t, x, u):                      # x = (psi, r), u = torque (N m)
            psi, r = x[0], x[1]
            return [r, -0.3 * r * abs(r) - 1.4 * r + u / 13.0]

        plant = CallablePlant(f, state_names=("psi", "r"), u_min=-30.0, u_max=30.0)

    ``f`` is traced with CasADi symbols and checked against a plain numeric call at a few
    points; if the trace fails or disagrees (``math.sin``, ``if`` on a value) the simulator
    calls ``f`` through a CasADi callback instead (correct, about 50 times slower).

    Parameters
    ----------
    f : callable
        ``f(t, x, u)`` returning ``dx/dt`` (a sequence of the state's length). ``t`` in s,
        ``u`` the actuator's position (or the clipped command without an actuator).
    state_names : tuple of str
        Names of the state components; ``psi_index`` and ``r_index`` pick the outputs.
    u_min, u_max : float
        Actuator limits (input units), ``u_min < u_max``.
    psi_index, r_index : int
        Indices of the heading (rad) and the yaw rate (rad/s) in the state.
    actuator : Actuator, optional
        Actuator dynamics; then the state gets one more component, ``"actuator"`` (last).
    initial : callable, optional
        ``initial(psi0, r0) -> x0`` (the plant's own state); default: zeros with ``psi0`` and
        ``r0`` at their indices.
    """

    f: Callable[..., Sequence[Any]]
    state_names: tuple[str, ...] = ("psi", "r")
    u_min: float = -1.0
    u_max: float = 1.0
    psi_index: int = 0
    r_index: int = 1
    actuator: Actuator | None = None
    initial: Callable[[float, float], Sequence[float]] | None = None
    _n: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not callable(self.f):
            raise InvalidParameterError("f", self.f, "a callable f(t, x, u) -> dx/dt")
        names = tuple(str(s) for s in self.state_names)
        n = len(names)
        if n < 2:
            raise InvalidParameterError("state_names", self.state_names,
                                        "at least two names (heading and yaw rate)")
        for nm in ("psi_index", "r_index"):
            i = getattr(self, nm)
            if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < n:
                raise InvalidParameterError(nm, i, f"an integer index in [0, {n - 1}]")
        if self.psi_index == self.r_index:
            raise InvalidParameterError("r_index", self.r_index, "different from psi_index")
        lo = check_finite("u_min", self.u_min)
        hi = check_finite("u_max", self.u_max)
        if not lo < hi:
            raise InvalidParameterError("u_max", self.u_max, f"> u_min = {lo}")
        if self.actuator is not None and not isinstance(self.actuator, Actuator):
            raise InvalidParameterError("actuator", self.actuator, "an Actuator or None")
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)
        object.__setattr__(self, "_n", n)
        if self.actuator is not None:
            names = (*names, "actuator")
        object.__setattr__(self, "state_names", names)

    def initial_state(self, psi0: float, r0: float) -> list[float]:
        """``initial(psi0, r0)`` or zeros with ``psi0``, ``r0`` at their indices (and the
        actuator at 0)."""
        if self.initial is not None:
            x = [float(v) for v in self.initial(psi0, r0)]
            if len(x) != self._n:
                raise InvalidParameterError("initial", x, f"a state of length {self._n}")
        else:
            x = [0.0] * self._n
            x[self.psi_index] = float(psi0)
            x[self.r_index] = float(r0)
        return x + [0.0] if self.actuator is not None else x

    def outputs(self, x: Any) -> tuple[Any, Any]:
        return x[self.psi_index], x[self.r_index]

    def derivative(self, t: Any, x: Any, u: Any) -> list[Any]:
        """``dx/dt``; with an actuator the plant sees its position (the last state)."""
        n = self._n
        if self.actuator is None:
            return list(self.f(t, x, u))
        y = x[n]
        return [*self.f(t, x[:n], y), self.actuator.derivative(y, u)]


_RATE_LIMIT_LAG = 2e-3
"""Time constant (s) that realises a pure rudder rate limit (no fin lag) as the limit of a short
lag: it trails an exact ramp by at most ``rate * 2 ms`` in angle."""


@dataclass(frozen=True)
class VehiclePlant:
    """The coupled surge-sway-yaw vehicle of :mod:`tot_vehicle` as a plant (rudder in, heading
    and rate out), with the vehicle's fin lag and rudder rate limit.

    State ``(u, v, r, psi, x, y)`` and, when the vehicle has an actuator (``T_delta`` or
    ``delta_rate_max``), the rudder angle ``delta`` (``docs/vehicle.md`` for the dynamics,
    :func:`tot_vehicle.dynamics.derivatives`). The rudder follows
    ``delta' = clip((delta_c - delta)/T_delta, -delta_rate_max, delta_rate_max)``; a rate limit
    without a lag is realised with a 2 ms lag (it trails the exact ramp by ``2 ms`` times the
    rate).

    The command is in the input units of the controller's model: ``input="rudder"`` (rad, in
    the turning sense of :func:`tot_vehicle.reduce`: ``delta = sign(N_uud) u``) or
    ``input="moment"`` (N m: ``delta = u / (N_uud U0^2)``); ``rudder_per_input`` overrides the
    factor. :meth:`for_model` takes both from a :class:`tot_vehicle.ReducedYawModel`.

    Parameters
    ----------
    vehicle : tot_vehicle.Vehicle
        The coupled vehicle.
    input : {"rudder", "moment"}
        What the command is.
    rudder_per_input : float, optional
        ``delta_c = rudder_per_input * u``; default from ``input`` as above.
    """

    vehicle: Any
    input: str = "rudder"
    rudder_per_input: float | None = None
    actuator: Actuator | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from tot_vehicle import Vehicle

        v = self.vehicle
        if not isinstance(v, Vehicle):
            raise InvalidParameterError("vehicle", v, "a tot_vehicle.Vehicle")
        if self.input not in ("rudder", "moment"):
            raise InvalidParameterError("input", self.input, "'rudder' or 'moment'")
        if self.rudder_per_input is None:
            per = (math.copysign(1.0, v.N_uud) if self.input == "rudder"
                   else 1.0 / (v.N_uud * v.U0 * v.U0))
        else:
            per = check_finite("rudder_per_input", self.rudder_per_input)
            if per == 0.0:
                raise InvalidParameterError("rudder_per_input", per, "!= 0")
        object.__setattr__(self, "rudder_per_input", per)
        act = None
        if v.has_rudder_state:
            T = v.T_delta if v.T_delta is not None else _RATE_LIMIT_LAG
            act = Actuator(T, math.inf if v.delta_rate_max is None else v.delta_rate_max)
        object.__setattr__(self, "actuator", act)

    @classmethod
    def for_model(cls, vehicle: Any, model: Any) -> VehiclePlant:
        """The plant whose command is ``model``'s input (a ``ReducedYawModel`` records its
        ``input`` and ``rudder_per_input``; any other model is taken as a rudder model)."""
        return cls(vehicle, input=getattr(model, "input", "rudder"),
                   rudder_per_input=getattr(model, "rudder_per_input", None))

    @property
    def name(self) -> str:
        return str(self.vehicle.name or "vehicle")

    @property
    def state_names(self) -> tuple[str, ...]:
        base = ("u", "v", "r", "psi", "x", "y")
        return base + ("delta",) if self.actuator is not None else base

    @property
    def u_max(self) -> float:
        """Largest command (input units): the rudder limit in the model's input."""
        return self.vehicle.delta_max / abs(self.rudder_per_input)

    @property
    def u_min(self) -> float:
        return -self.u_max

    def initial_state(self, psi0: float, r0: float) -> list[float]:
        """Straight running at ``U0`` on heading ``psi0`` (rad) with yaw rate ``r0`` (rad/s),
        at the origin, no sway, rudder 0."""
        x = [self.vehicle.U0, 0.0, float(r0), float(psi0), 0.0, 0.0]
        return x + [0.0] if self.actuator is not None else x

    def outputs(self, x: Any) -> tuple[Any, Any]:
        """Heading (rad) and yaw rate (rad/s)."""
        return x[3], x[2]

    def rudder(self, x: Any, u: Any) -> Any:
        """The rudder angle (rad) acting: the state's, or the clipped command's."""
        return x[6] if self.actuator is not None else self.rudder_per_input * u

    def derivative(self, t: Any, x: Any, u: Any) -> list[Any]:
        """``dx/dt`` of the coupled model (:func:`tot_vehicle.dynamics.derivatives`), any
        backend."""
        from tot_vehicle.dynamics import derivatives

        d = self.rudder(x, u)
        out = list(derivatives(x[0], x[1], x[2], x[3], d, self.vehicle))
        if self.actuator is not None:
            out.append(self.actuator.derivative(d, self.rudder_per_input * u))
        return out
