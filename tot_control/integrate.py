"""Integration of a plant for the closed-loop simulator (``docs/control.md``, "The
simulator"): one compiled call advances the plant over one sample interval, with an input of
its own on every integration step (a command that acts a dead time after it is given changes
the input inside a sample), and exact steps of any length for a sampling loop that is not on
one grid (:class:`PlantIntegrator`).
"""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.actuator import Actuator
from tot_closedform.errors import DivergenceError, InvalidParameterError
from tot_closedform.model import YawModel

from .plant import Plant

__all__ = ["PlantIntegrator", "delay_of", "initial_command"]


def delay_of(plant: Any) -> float:
    """The dead time (s) of the plant's actuator (0 without one)."""
    act = getattr(plant, "actuator", None)
    return float(act.delay) if isinstance(act, Actuator) else 0.0


def initial_command(plant: Any, x: Any) -> float:
    """The command in force before the first delayed command acts: the plant's own
    ``initial_command(x)`` (the command that holds its actuator where it is), else 0."""
    f = getattr(plant, "initial_command", None)
    return float(f(x)) if callable(f) else 0.0


class _Stepper:
    """A plant compiled for the simulator: one call advances it over one sample interval.

    For a plant with ``derivative``, the right-hand side is traced with CasADi symbols (and
    checked against a numeric call); a CasADi integrator over the ``m`` steps of a sample
    (``rk``: RK4 at ``dt``; ``cvodes``: adaptive) is called through CasADi's low-overhead
    buffer interface. Every step has its own input; with ``split = rho`` in ``(0, dt)`` (a dead
    time that is not a multiple of ``dt``) a step has two, on ``[0, rho)`` and ``[rho, dt)``,
    and is integrated as two exact sub-steps. A plant with only ``step`` is called once per
    (sub-)step.
    """

    def __init__(self, plant: Any, dt: float, method: str, split: float = 0.0) -> None:
        self.plant = plant
        self.dt = dt
        self.method = method
        self.split = float(split)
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
            shifted = ca.substitute(ode, self.t, self.t + self.t0)
            self.dae = {"x": self.x, "p": ca.vertcat(self.u, self.t0), "t": self.t,
                        "ode": shifted}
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

    def bind(self, m: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                    np.ndarray]:
        """The integrator over ``m`` steps through CasADi's buffer interface (cached):
        ``(evaluate, x_in, u_in, t_in, w_in, x_out)``; ``u_in`` the inputs step by step
        (``(ua, ub)`` pairs: before and after the split; ``ua`` unused without one),
        ``t_in`` the start time, ``w_in`` the exogenous inputs step by step, ``x_out`` the
        states at ``t0 + dt, ..., t0 + m dt`` (step-major)."""
        got = self._cache.get(m)
        if got is not None:
            return got[1:]
        xin = np.zeros(self.nx)
        uin = np.zeros(2 * m)
        tin = np.zeros(1)
        win = np.zeros(max(self.nw * m, 1))
        xout = np.zeros(self.nx * m)
        rho, dt = self.split, self.dt
        # one step as a function (two exact sub-steps around a split), chained over the m steps
        # of a sample by mapaccum (linear in m; an integrator with an output grid and
        # "simplify" rebuilds every output from the start, and CVODES must restart where the
        # input changes), as one SX function when the plant was traced and RK4 is used
        rk = self.method == "rk"
        sym = ca.SX if (rk and self.traced is not None) else ca.MX

        def integ(length: float) -> Any:
            if rk:
                F1 = ca.integrator("plant_step", "rk", self.dae, 0.0, [length],
                                   {"number_of_finite_elements": 1, "simplify": True})
                return F1.expand() if self.traced is not None else F1
            # restarted every step: tighter than one run over a sample (1e-10) to keep the
            # same accuracy over the restarts
            return ca.integrator("plant_step", "cvodes", self.dae, 0.0, [length],
                                 {"abstol": 1e-13, "reltol": 1e-12, "max_num_steps": 100000})

        x = sym.sym("x", self.nx)
        q = sym.sym("q", 3)  # (ua, ub, t_step)
        w = sym.sym("w", self.nw)

        def call(F: Any, xx: Any, u: Any, tt: Any) -> Any:
            args = {"x0": xx, "p": ca.vertcat(u, tt)}
            if self.nw:
                args["u"] = w
            return F(**args)["xf"]

        if rho > 0.0:
            xa = call(integ(rho), x, q[0], q[2])
            xb = call(integ(dt - rho), xa, q[1], q[2] + rho)
        else:
            xb = call(integ(dt), x, q[1], q[2])
        step = ca.Function("plant_step", [x, q, w], [xb])
        X0 = sym.sym("x0", self.nx)
        Uab = sym.sym("U", 2, m)
        t0 = sym.sym("t0")
        W = sym.sym("W", self.nw, m)
        P = ca.vertcat(Uab, t0 + dt * ca.DM(np.arange(m)).T)
        F = ca.Function("plant_chunk", [X0, Uab, t0, W], [step.mapaccum("acc", m)(X0, P, W)])
        buf, ev = F.buffer()
        buf.set_arg(0, memoryview(xin))
        buf.set_arg(1, memoryview(uin))
        buf.set_arg(2, memoryview(tin))
        if self.nw:
            buf.set_arg(3, memoryview(win))
        buf.set_res(0, memoryview(xout))
        self._cache[m] = (buf, ev, xin, uin, tin, win, xout)  # buf keeps the memory bound
        return ev, xin, uin, tin, win, xout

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

    def step_chunk(self, t0: float, x: np.ndarray, ua: Any, ub: Any, m: int) -> np.ndarray:
        """A step-only plant: ``m`` steps of ``plant.step`` (two calls per step with a split),
        inputs ``ua``/``ub`` per step, states shape ``(m, nx)``."""
        out = np.empty((m, self.nx))
        xx = x
        dt, rho = self.dt, self.split
        for j in range(m):
            t = t0 + j * dt
            if rho > 0.0:
                xx = np.asarray(self.plant.step(t, xx, float(ua[j]), rho),
                                dtype=float).reshape(-1)
                xx = np.asarray(self.plant.step(t + rho, xx, float(ub[j]), dt - rho),
                                dtype=float).reshape(-1)
            else:
                xx = np.asarray(self.plant.step(t, xx, float(ub[j]), dt),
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
    ``[plant.u_min, plant.u_max]`` first, as :func:`simulate` does. With a dead time in the
    plant's actuator (:func:`delay_of`) the object remembers the commands: a command given at
    ``t0`` acts from ``t0 + delay`` on, the interval is split where a command starts to act,
    and before the first one acts the plant's :func:`initial_command` is in force (the
    intervals must then follow one another in time).
    """

    def __init__(self, plant: Any) -> None:
        self.plant = _as_plant(plant)
        self._stepper = _Stepper(self.plant, 1.0, "cvodes")
        self.delay = delay_of(self.plant)
        self._given: list[tuple[float, float]] = []
        self._held: float | None = None

    def advance(self, t0: float, x: Any, u: float, h: float) -> np.ndarray:
        """The state after ``h`` seconds (``> 0``) from ``x`` at time ``t0`` (s) under the
        input ``u`` (the plant's input units) given at ``t0``.

        Raises
        ------
        DivergenceError
            The state became non-finite, or CVODES gave up on the interval (a state that
            diverges, as :func:`tot_vehicle.simulate` reports it).
        """
        t0, u, h = float(t0), float(u), float(h)
        if self.delay == 0.0:
            return self._step(t0, x, u, h)
        if self._held is None:
            self._held = initial_command(self.plant, np.asarray(x, dtype=float))
        self._given.append((t0 + self.delay, u))
        t, t1 = t0, t0 + h
        xx = np.asarray(x, dtype=float).reshape(-1)
        while t < t1:
            while self._given and self._given[0][0] <= t + 1e-12 * max(1.0, abs(t)):
                self._held = self._given.pop(0)[1]
            t_next = min(t1, self._given[0][0]) if self._given else t1
            if t_next - t > 1e-12 * max(1.0, abs(t)):
                xx = self._step(t, xx, self._held, t_next - t)
            t = t_next
        return xx

    def _step(self, t0: float, x: Any, u: float, h: float) -> np.ndarray:
        try:
            xn = self._stepper.advance(t0, x, u, h)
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


