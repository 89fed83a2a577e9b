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

from tot_closedform.actuator import Actuator
from tot_closedform.errors import InvalidParameterError, check_finite

__all__ = ["Actuator", "CallablePlant", "ControlledPlant", "VehiclePlant", "actuator_slower",
           "is_symbolic"]


def is_symbolic(x: Any) -> bool:
    """True for CasADi symbols and expressions (``SX``, ``MX``, ``DM`` scalars included)."""
    return isinstance(x, ca.SX | ca.MX | ca.DM)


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


RATE_LIMIT_LAG = 2e-3
"""Time constant (s) that realises a pure rate limit (an actuator without a lag) as the limit of
a short lag in the closed-loop simulator: it trails an exact ramp by at most ``rate * 2 ms``."""


def _check_actuator(act: Any) -> Actuator | None:
    if act is None:
        return None
    if not isinstance(act, Actuator):
        raise InvalidParameterError("actuator", act, "a tot_closedform.Actuator or None")
    return act


SLOWER_MARGIN = 0.1
"""How much slower (relative: a longer lag or dead time, a lower rate limit) a plant's actuator
may be than a controller's model of it before :func:`actuator_slower` says so."""


def actuator_slower(plant: Actuator | None, model: Actuator | None,
                    scale: float = 1.0) -> str:
    """Why the plant's actuator is slower than a controller's model of it ("" if it is not):
    a longer lag, a lower rate limit (the plant's in its input units divided by ``|scale|``,
    the plant's input per command, to compare in command units) or a longer dead time, by more
    than :data:`SLOWER_MARGIN` relative (an identified actuator's few per cent are no
    mismatch: a fitted 0.294 s lag behind a 0.3 s fin is the fin). ``None`` is an ideal
    actuator."""
    def parts(a: Actuator | None, k: float) -> tuple[float, float, float]:
        if a is None:
            return 0.0, math.inf, 0.0
        R = math.inf if a.rate_limit is None else a.rate_limit / k
        return a.time_constant, R, a.delay

    Tp, Rp, Dp = parts(plant, abs(scale) or 1.0)
    Tm, Rm, Dm = parts(model, 1.0)
    out = []
    tol = SLOWER_MARGIN
    if Tp > Tm * (1.0 + tol) + 1e-12:
        out.append(f"lag {Tp:.6g} s > {Tm:.6g} s")
    if Rp < Rm * (1.0 - tol):
        out.append(f"rate limit {Rp:.6g} /s < {'none' if math.isinf(Rm) else f'{Rm:.6g} /s'}")
    if Dp > Dm * (1.0 + tol) + 1e-12:
        out.append(f"dead time {Dp:.6g} s > {Dm:.6g} s")
    return ", ".join(out)


def actuator_rhs(act: Actuator, y: Any, target: Any) -> Any:
    """``y'`` of a plant's actuator state ``y`` driven to ``target``, a pure rate limit
    realised as a :data:`RATE_LIMIT_LAG` lag (``Actuator.derivative``)."""
    return act.derivative(y, target, min_lag=RATE_LIMIT_LAG)


def actuator_lag(act: Actuator | None) -> float | None:
    """The time constant (s) an explicit integrator must resolve for this actuator (its lag,
    or :data:`RATE_LIMIT_LAG` for a pure rate limit); None without an actuator state."""
    if act is None or not act.has_state:
        return None
    return max(act.time_constant, RATE_LIMIT_LAG)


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
    actuator : tot_closedform.Actuator, optional
        Actuator dynamics (lag, rate limit, sign: the position follows ``sign x u``); then the
        state gets one more component, ``"actuator"`` (last).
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
        _check_actuator(self.actuator)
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

    def initial_command(self, x: Any) -> float:
        """The command that holds the actuator where it is in ``x`` (what acts before the
        first command of a dead-time actuator arrives); 0 without an actuator."""
        if self.actuator is None:
            return 0.0
        return float(self.actuator.to_command(x[self._n]))

    def derivative(self, t: Any, x: Any, u: Any) -> list[Any]:
        """``dx/dt``; with an actuator the plant sees its position (the last state)."""
        n = self._n
        if self.actuator is None:
            return list(self.f(t, x, u))
        y = x[n]
        return [*self.f(t, x[:n], y), actuator_rhs(self.actuator, y, self.actuator.to_input(u))]


@dataclass(frozen=True)
class VehiclePlant:
    """The coupled surge-sway-yaw vehicle of :mod:`tot_vehicle` as a plant (rudder in, heading
    and rate out), behind the vehicle's actuator.

    State ``(surge, v, r, psi, x, y)`` and, when the vehicle's actuator has a state (a lag or a
    rate limit), the rudder angle ``delta`` (``docs/vehicle.md`` for the dynamics,
    :func:`tot_vehicle.dynamics.derivatives`). The rudder follows
    ``delta' = clip((delta_c - delta)/T, -R, R)`` (:class:`tot_closedform.Actuator`); a rate
    limit without a lag is realised with a :data:`RATE_LIMIT_LAG` lag (it trails the exact
    ramp by ``2 ms`` times the rate). A dead time (``actuator.delay``) is carried by the
    simulator: a command acts ``delay`` s after it is given (:func:`tot_control.simulate`).

    The command's meaning is set by ``input``:

    - ``"command"`` (default): the vehicle's own command (what its fin servo takes, what a
      log records): the rudder goes to ``sign x command`` (the actuator's sign), within the
      actuator's command limits (or ``+-delta_max``). A controller whose model carries the
      actuator (a model fitted from such a log, its input sign included) commands exactly
      this;
    - ``"rudder"``: a rudder angle in the turning sense of :func:`tot_vehicle.reduce`
      (``delta = sign(N_uud) u``, rad);
    - ``"moment"``: a yaw moment (N m: ``delta = u / (N_uud U0^2)``).

    ``rudder_per_input`` overrides the factor of ``"rudder"`` and ``"moment"``.
    :meth:`for_model` chooses from a model.

    Parameters
    ----------
    vehicle : tot_vehicle.Vehicle
        The coupled vehicle.
    input : {"command", "rudder", "moment"}
        What the command is.
    rudder_per_input : float, optional
        ``delta_c = rudder_per_input * u``; default from ``input`` as above.
    """

    vehicle: Any
    input: str = "command"
    rudder_per_input: float | None = None
    actuator: Actuator | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from tot_vehicle import Vehicle

        v = self.vehicle
        if not isinstance(v, Vehicle):
            raise InvalidParameterError("vehicle", v, "a tot_vehicle.Vehicle")
        if self.input not in ("rudder", "moment", "command"):
            raise InvalidParameterError("input", self.input, "'command', 'rudder' or 'moment'")
        if self.input == "command":
            if self.rudder_per_input is not None:
                raise InvalidParameterError("rudder_per_input", self.rudder_per_input,
                                            "None with input='command' (the vehicle's "
                                            "actuator sign maps the command)")
            per = float(v.rudder_sign)
        elif self.rudder_per_input is None:
            per = (math.copysign(1.0, v.N_uud) if self.input == "rudder"
                   else 1.0 / (v.N_uud * v.U0 * v.U0))
        else:
            per = check_finite("rudder_per_input", self.rudder_per_input)
            if per == 0.0:
                raise InvalidParameterError("rudder_per_input", per, "!= 0")
        object.__setattr__(self, "rudder_per_input", per)
        object.__setattr__(self, "actuator", _check_actuator(v.actuator))

    @property
    def _stateful(self) -> bool:
        return self.actuator is not None and self.actuator.has_state

    @classmethod
    def for_model(cls, vehicle: Any, model: Any) -> VehiclePlant:
        """The plant a controller of ``model`` commands: the vehicle's own command when the
        model carries an actuator (its output is then that command), else the model's input
        (a ``ReducedYawModel`` records its ``input`` and ``rudder_per_input``; any other model
        is taken as a rudder model).

        Warns
        -----
        ActuatorModelWarning
            When the vehicle's actuator is slower than the model's (a longer lag or dead
            time, a lower rate limit: :func:`actuator_slower`)."""
        act = getattr(model, "actuator", None)
        if act is not None:
            plant = cls(vehicle, input="command")
        else:
            plant = cls(vehicle, input=getattr(model, "input", "rudder"),
                        rudder_per_input=getattr(model, "rudder_per_input", None))
        why = actuator_slower(plant.actuator, act, plant.rudder_per_input)
        if why:
            import warnings

            from tot_closedform.errors import ActuatorModelWarning

            warnings.warn(f"the vehicle's actuator is slower than the model's: {why}",
                          ActuatorModelWarning, stacklevel=2)
        return plant

    @property
    def name(self) -> str:
        return str(self.vehicle.name or "vehicle")

    @property
    def state_names(self) -> tuple[str, ...]:
        base = ("surge", "v", "r", "psi", "x", "y")
        return base + ("delta",) if self._stateful else base

    @property
    def u_max(self) -> float:
        """Largest command (input units): the rudder limit in the model's input (the
        actuator's command limit for ``input="command"``)."""
        return self._bounds()[1]

    @property
    def u_min(self) -> float:
        """Smallest command (input units)."""
        return self._bounds()[0]

    def _bounds(self) -> tuple[float, float]:
        v = self.vehicle
        if self.input == "command" and v.actuator is not None:
            return v.actuator.command_bounds(-v.delta_max, v.delta_max)
        m = v.delta_max / abs(self.rudder_per_input)
        return -m, m

    def initial_state(self, psi0: float, r0: float) -> list[float]:
        """Straight running at ``U0`` on heading ``psi0`` (rad) with yaw rate ``r0`` (rad/s),
        at the origin, no sway, rudder 0."""
        x = [self.vehicle.U0, 0.0, float(r0), float(psi0), 0.0, 0.0]
        return x + [0.0] if self._stateful else x

    def initial_command(self, x: Any) -> float:
        """The command that holds the rudder where it is in ``x`` (what acts before the first
        command of a dead-time actuator arrives); 0 without a rudder state."""
        return float(x[6]) / self.rudder_per_input if self._stateful else 0.0

    def outputs(self, x: Any) -> tuple[Any, Any]:
        """Heading (rad) and yaw rate (rad/s)."""
        return x[3], x[2]

    def rudder(self, x: Any, u: Any) -> Any:
        """The rudder angle (rad) acting: the state's, or the clipped command's."""
        return x[6] if self._stateful else self.rudder_per_input * u

    def derivative(self, t: Any, x: Any, u: Any) -> list[Any]:
        """``dx/dt`` of the coupled model (:func:`tot_vehicle.dynamics.derivatives`), any
        backend."""
        from tot_vehicle.dynamics import derivatives

        d = self.rudder(x, u)
        out = list(derivatives(x[0], x[1], x[2], x[3], d, self.vehicle))
        if self._stateful:
            out.append(actuator_rhs(self.actuator, d, self.rudder_per_input * u))
        return out
