"""Time-optimal nonlinear MPC of the heading: the numeric counterpart of the autopilot.

:class:`TimeOptimalMPC` solves, every sample, a fixed-horizon optimal-control problem on the
model itself (the coupled vehicle of :mod:`tot_vehicle.dynamics` with its actuator's lag and
rate limit, or a yaw model with its actuator) whose cost is a time-optimal surrogate (the
integrated pseudo-Huber heading error, overshoot weighted), warm-started from the previous
solution shifted by one sample, and applies the first sample of the plan. The formulation, the
warm start and the solver are derived in ``docs/mpc.md``; the NLP is :mod:`tot_control._mpc_ocp`.

A solve that fails or takes longer than its time budget never raises: that sample gets the
command of the PTOS autopilot (:class:`tot_control.autopilot.TimeOptimalAutopilot`, run beside
the MPC every sample), and the MPC counts it (:attr:`TimeOptimalMPC.statistics`).
"""

from __future__ import annotations

import math
import time
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite
from tot_closedform.model import YawModel
from tot_numeric.ipopt import captured_stderr

from . import _mpc_ocp as ocp_mod
from .autopilot import TimeOptimalAutopilot, _wrap

__all__ = ["MPCState", "MPCStatistics", "TimeOptimalMPC"]

_PREDICTION_SUBSTEPS = 10
"""RK4 steps of the estimator's prediction over one sample (the applied input follows its
closed form, ``_mpc_ocp.input_after``)."""
_MAX_PREDICTION = 50
"""Longest prediction over missed samples, in sample periods."""
_FEASIBILITY_TOL = 1e-5
"""Largest (scaled) constraint violation of an accepted plan."""


_FAULT: Any = None
"""Test hook: a callable ``(solver_name) -> None`` run before every solve (it may raise or
sleep, to exercise the fallback)."""


def _geometric_grid(h: float, horizon: float, stages: int) -> np.ndarray:
    """Stage durations (s): ``h q^k`` for ``k = 0 .. stages - 1`` with ``q >= 1`` such that
    they sum to ``horizon`` (bisection on ``q``)."""
    if stages * h >= horizon:
        return np.full(stages, horizon / stages)
    lo, hi = 1.0, 2.0
    while h * sum(hi ** k for k in range(stages)) < horizon:
        hi *= 2.0
    for _ in range(100):
        q = 0.5 * (lo + hi)
        if h * sum(q ** k for k in range(stages)) < horizon:
            lo = q
        else:
            hi = q
    q = 0.5 * (lo + hi)
    d = h * q ** np.arange(stages)
    return d * (horizon / float(np.sum(d)))


class MPCState(NamedTuple):
    """The MPC's memory between samples (:meth:`TimeOptimalMPC.update`)."""

    started: bool
    """False before the first sample."""
    t: float
    """Time of the last sample (s)."""
    psi_raw: float
    """Last heading as measured (rad, possibly wrapped)."""
    x: tuple[float, ...]
    """Estimated model state at the last sample (``psi`` unwrapped in place of ``e``; the
    applied input last when it is a state)."""
    target_raw: float
    """Target as last given (rad)."""
    target: float
    """Unwrapped target (rad)."""
    y_cmd: float
    """Input target of the last command (input units: rad of rudder, or N m)."""
    history: tuple[tuple[float, float], ...]
    """``(time, input target)`` of the commands still to act (with a dead time)."""
    plan: Any
    """The next solve's warm start: the last plan (accepted, or feasible but late) shifted one
    sample on the grid, or None (a cold solve follows)."""
    ptos: Any
    """The fallback autopilot's state."""
    u_ptos: float
    """The fallback autopilot's last command (command units)."""
    solved: bool
    """True when the last sample's plan came from a successful solve."""
    direction: float
    """Sense of the turn to the target (+1 or -1)."""
    lam: Any = None
    """The constraints' multipliers of the last solve (the fallback solver's warm start)."""


@dataclass(frozen=True)
class MPCStatistics:
    """What the MPC did since it was built (or since :meth:`TimeOptimalMPC.clear_statistics`).

    Attributes
    ----------
    calls : int
        Samples handled.
    fallbacks : int
        Samples that got the PTOS command instead of a plan.
    reasons : dict of str to int
        Why, with counts (``"fatrop: infeasible"``, ``"over the time budget"``, ...).
    call_times : tuple of float
        Wall time of each call (s): estimation, solve, command.
    cold_starts : int
        Solves from a guess (a new target, or after failures).
    solver_used : dict of str to int
        Which solver produced the accepted plans.
    warm_up_times : tuple of float
        Wall time (s) of each :meth:`TimeOptimalMPC.warm_up` (its cold solve and one warm
        re-solve; not in :attr:`call_times`, not counted in :attr:`calls`).
    """

    calls: int
    fallbacks: int
    reasons: dict[str, int]
    call_times: tuple[float, ...]
    cold_starts: int
    solver_used: dict[str, int]
    warm_up_times: tuple[float, ...] = ()

    def percentile_ms(self, q: float) -> float:
        """The ``q``-th percentile of :attr:`call_times` (ms); nan without calls."""
        if not self.call_times:
            return math.nan
        return float(np.percentile(np.asarray(self.call_times), q) * 1e3)


class _Memory:
    """The mutable part of a :class:`TimeOptimalMPC` (frozen dataclass): the state of the
    stateful interface and the statistics."""

    def __init__(self) -> None:
        self.state: MPCState | None = None
        self.primed: MPCState | None = None  # the warm-up's state (TimeOptimalMPC.warm_up)
        self.clear()

    def clear(self) -> None:
        self.calls = 0
        self.reasons: Counter[str] = Counter()
        self.fallbacks = 0
        self.times: list[float] = []
        self.cold = 0
        self.used: Counter[str] = Counter()
        self.ipopt_time = 0.1  # a running estimate of an Ipopt solve's wall time (s)
        self.last_lam: Any = None
        self.ipopt_n = 0
        self.warm_ups: list[float] = []


@dataclass(frozen=True)
class TimeOptimalMPC:
    """Time-optimal nonlinear MPC of the heading (``docs/mpc.md``).

    Parameters
    ----------
    model : tot_vehicle.Vehicle or tot_closedform.YawModel
        The plant model, with its actuator (``Vehicle.actuator`` / ``YawModel.actuator``: sign,
        command limits, lag, rate limit, delay; ``None``: ideal). The command is in the
        model's command units: the vehicle's fin command (the rudder angle is ``sign`` x the
        command), or the yaw model's command (its input is ``sign`` x the command).
    sample_time : float
        Sample period ``h`` (s), ``> 0``: the first stage of every plan lasts ``h``.
    stages : int
        Stages of the plan (``>= 4``) on a fixed grid: the first lasts ``sample_time``, the
        durations grow geometrically to cover ``horizon``.
    horizon : float
        Prediction horizon (s, ``> 4 sample_time``; default 5 s).
    substeps : int
        RK4 steps per stage (``>= 1``).
    solver : {"fatrop", "ipopt"}
        The NLP solver; with ``"fatrop"`` Ipopt is tried after a failed fatrop solve when the
        time budget leaves room.
    compile : {"auto", True, False}
        Generate the fatrop solver (and Ipopt's functions) as C and compile them once, cached
        on disk (``_mpc_ocp.cache_directory``, keyed on the NLP itself): ``"auto"`` (default)
        when a C compiler is found, else CasADi's virtual machine (same numbers, about 2.5-4x
        slower); ``True`` raises when it cannot; ``False``: the virtual machine. The first
        compilation of a model takes about 1.5 min (measured: 88 s on a loaded 2-core machine).
    time_budget : float, optional
        Longest wall time of a warm-started solve (s; default ``sample_time``); a solve that
        takes longer gives the PTOS command for that sample.
    cold_time_budget : float
        Longest wall time of a solve from a guess (a new target), s (default 2).
    fallback_model : YawModel, optional
        The PTOS autopilot's model; default: the vehicle's steady-turn reduction (rudder in),
        or the yaw model itself.
    regularisation : float
        Weight ``rho`` (1/s) of the squared scaled input rate (default 1e-3).
    smoothing : float
        ``eps`` (rad, default 0.1 deg) of the pseudo-Huber heading cost
        ``sqrt(e^2 + eps^2) - eps``: an absolute error far from the target (time-optimal in the
        large), quadratic within about ``eps``.
    overshoot_weight : float
        Extra weight of the heading error beyond the target (default 4).
    rate_weight : float
        Weight ``q_r`` (s^2/rad) of the squared yaw rate (default 0.5).
    tail : float
        Weight (s) of the terminal stage's cost (default 1).
    """

    model: Any
    sample_time: float
    stages: int = 20
    horizon: float = 5.0
    substeps: int = 2
    solver: str = "fatrop"
    compile: Any = "auto"
    time_budget: float | None = None
    cold_time_budget: float = 2.0
    fallback_model: YawModel | None = None
    regularisation: float = 1e-3
    smoothing: float = math.radians(0.1)
    overshoot_weight: float = 4.0
    rate_weight: float = 0.5
    tail: float = 1.0
    _spec: Any = field(init=False, repr=False, compare=False)
    _ocp: Any = field(init=False, repr=False, compare=False)
    _solvers: Any = field(init=False, repr=False, compare=False)
    _predictor: Any = field(init=False, repr=False, compare=False)
    _ptos: Any = field(init=False, repr=False, compare=False)
    _per_input: float = field(init=False, repr=False, compare=False)
    _grid: Any = field(init=False, repr=False, compare=False)
    _memory: _Memory = field(init=False, repr=False, compare=False)
    info: dict[str, Any] = field(init=False, repr=False, compare=False)

    name = "MPC"

    def __post_init__(self) -> None:
        from tot_vehicle import Vehicle

        m = self.model
        if isinstance(m, Vehicle):
            spec = ocp_mod.vehicle_spec(m)
            act = m.actuator
        elif isinstance(m, YawModel):
            spec = ocp_mod.yaw_spec(m)
            act = m.actuator
        else:
            raise InvalidParameterError("model", m, "a tot_vehicle.Vehicle or a "
                                        "tot_closedform.YawModel")
        h = check_finite("sample_time", self.sample_time)
        if not 0.0 < h <= 1.0:
            raise InvalidParameterError("sample_time", self.sample_time, "in (0, 1] s")
        object.__setattr__(self, "sample_time", h)
        for nm, lo in (("stages", 4), ("substeps", 1)):
            v = getattr(self, nm)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise InvalidParameterError(nm, v, f"an integer >= {lo}")
        if self.solver not in ("fatrop", "ipopt"):
            raise InvalidParameterError("solver", self.solver, "'fatrop' or 'ipopt'")
        if self.compile not in ("auto", True, False):
            raise InvalidParameterError("compile", self.compile, "'auto', True or False")
        tb = h if self.time_budget is None else check_finite("time_budget", self.time_budget)
        if not tb > 0.0:
            raise InvalidParameterError("time_budget", self.time_budget, "> 0 s")
        object.__setattr__(self, "time_budget", tb)
        ctb = check_finite("cold_time_budget", self.cold_time_budget)
        if not ctb > 0.0:
            raise InvalidParameterError("cold_time_budget", ctb, "> 0 s")
        H = check_finite("horizon", self.horizon)
        if not H > 4.0 * h:
            raise InvalidParameterError("horizon", self.horizon, f"> 4 sample_time = {4 * h} s")
        object.__setattr__(self, "horizon", H)
        for nm in ("regularisation", "smoothing", "tail"):
            v = check_finite(nm, getattr(self, nm))
            if not v > 0.0:
                raise InvalidParameterError(nm, v, "> 0")
            object.__setattr__(self, nm, v)
        for nm in ("overshoot_weight", "rate_weight"):
            v = check_finite(nm, getattr(self, nm))
            if not v >= 0.0:
                raise InvalidParameterError(nm, v, ">= 0")
            object.__setattr__(self, nm, v)
        if act is not None and act.delay > 0.0 and act.delay > _MAX_PREDICTION * h:
            raise InvalidParameterError("model.actuator.delay", act.delay,
                                        f"<= {_MAX_PREDICTION} sample periods")
        ocp = ocp_mod.build_ocp(spec, int(self.stages), int(self.substeps))
        object.__setattr__(self, "_spec", spec)
        object.__setattr__(self, "_ocp", ocp)
        info: dict[str, Any] = {"kind": spec.kind, "stages": int(self.stages),
                                "substeps": int(self.substeps), "solver": self.solver}
        object.__setattr__(self, "_solvers", self._build_solvers(ocp, info))
        object.__setattr__(self, "_predictor", self._build_predictor(spec))
        ptos, per = self._build_fallback(m, spec, h)
        object.__setattr__(self, "_ptos", ptos)
        object.__setattr__(self, "_per_input", per)
        object.__setattr__(self, "_grid", _geometric_grid(h, H, int(self.stages)))
        object.__setattr__(self, "info", info)
        object.__setattr__(self, "_memory", _Memory())

    # ------------------------------------------------------------------ building
    def _build_solvers(self, ocp: Any, info: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.solver == "fatrop" and ca.has_nlpsol("fatrop"):
            compiled = None
            want = self.compile
            if want is True or (want == "auto" and ocp_mod.find_compiler() is not None):
                try:
                    warm, lib = ocp_mod.compiled_solver(ocp, ocp_mod.FATROP_WARM)
                    # a cold start is rare (a new target) and may take its budget: the VM
                    cold = ocp_mod.vm_solver(ocp, "fatrop", ocp_mod.FATROP_COLD)
                    compiled = (warm, cold)
                    info["backend"] = "compiled C (" + lib + ")"
                except Exception as exc:  # noqa: BLE001 - any compiler or loader failure
                    if want is True:
                        raise InvalidParameterError(
                            "compile", True, "False or 'auto' on this machine",
                            detail=f"the fatrop solver could not be compiled: {exc}") from None
                    info["compile_error"] = str(exc)[:300]
            if compiled is None:
                compiled = (ocp_mod.vm_solver(ocp, "fatrop", ocp_mod.FATROP_WARM),
                            ocp_mod.vm_solver(ocp, "fatrop", ocp_mod.FATROP_COLD))
                info.setdefault("backend", "CasADi virtual machine")
            out["fatrop"] = compiled
        ip_cold = ocp_mod.vm_solver(ocp, "ipopt", ocp_mod.IPOPT_OPTIONS)
        ip_warm = None
        if self.compile is True or (self.compile == "auto" and ocp_mod.find_compiler()):
            try:
                ip_warm, lib = ocp_mod.compiled_ipopt(ocp, ocp_mod.IPOPT_WARM)
                info["ipopt_backend"] = "compiled C (" + lib + ")"
            except Exception as exc:  # noqa: BLE001 - any compiler or loader failure
                info["ipopt_compile_error"] = str(exc)[:300]
        if ip_warm is None:
            ip_warm = ocp_mod.vm_solver(ocp, "ipopt", ocp_mod.IPOPT_WARM)
            info.setdefault("ipopt_backend", "CasADi virtual machine")
        out["ipopt"] = (ip_warm, ip_cold)
        info["ipopt_time_guess"] = 0.05 if "compiled" in info["ipopt_backend"] else 0.1
        info.setdefault("backend", "CasADi virtual machine")
        return out

    def _build_predictor(self, spec: Any) -> Any:
        """``(x, y_nodes, dt) -> x(dt)``: RK4 over ``dt`` with the applied input given at the
        steps' nodes and midpoints (the estimator's prediction)."""
        xs = ca.SX.sym("x", spec.n)
        yn = ca.SX.sym("y", 2 * _PREDICTION_SUBSTEPS + 1)
        dt = ca.SX.sym("dt")
        return ca.Function("mpc_predict", [xs, yn, dt], [self._rk(spec, xs, yn, dt)])

    @staticmethod
    def _rk(spec: Any, x: Any, yn: Any, dt: Any) -> Any:
        m = _PREDICTION_SUBSTEPS
        hh = dt / m
        for i in range(m):
            k1 = spec.rhs(x, yn[2 * i])
            k2 = spec.rhs(x + 0.5 * hh * k1, yn[2 * i + 1])
            k3 = spec.rhs(x + 0.5 * hh * k2, yn[2 * i + 1])
            k4 = spec.rhs(x + hh * k3, yn[2 * i + 2])
            x = x + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    def _build_fallback(self, m: Any, spec: Any, h: float) -> tuple[Any, float]:
        """The PTOS autopilot and the command per unit of its output."""
        act = m.actuator
        sign = 1.0 if act is None else float(act.sign)
        if self.fallback_model is not None:
            if not isinstance(self.fallback_model, YawModel):
                raise InvalidParameterError("fallback_model", self.fallback_model,
                                            "a tot_closedform.YawModel or None")
            fm = self.fallback_model
        elif spec.kind == "vehicle":
            fm = m.reduce("steady-turn", input="rudder")
        else:
            fm = m
        per_rudder = float(getattr(fm, "rudder_per_input", 1.0)) if spec.kind == "vehicle" \
            else 1.0
        kw: dict[str, Any] = {}
        if act is not None and act.time_constant > 0.0:
            kw["actuator_lag"] = act.time_constant
        if act is not None and act.rate_limit is not None:
            kw["actuator_rate_limit"] = act.rate_limit / abs(per_rudder)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ptos = TimeOptimalAutopilot(fm.with_actuator(None), sample_time=h, **kw)
        # PTOS output u (its model's input) -> applied input per_rudder * u -> command
        return ptos, sign * per_rudder

    # ------------------------------------------------------------------ pieces
    def _input_after(self, y0: float, yc: float, t: float) -> float:
        s = self._spec
        if not s.input_state:
            return yc
        return ocp_mod.input_after(y0, yc, t, s.lag, s.rate_limit)

    def _predict(self, x: np.ndarray, segments: list[tuple[float, float]]) -> np.ndarray:
        """The state after the ``(duration, input target)`` segments (each under its held
        input target; the applied input follows its closed form)."""
        s = self._spec
        n = s.n
        x = np.array(x, dtype=float)
        m = _PREDICTION_SUBSTEPS
        for dur, yc in segments:
            if not dur > 0.0:
                continue
            y0 = x[n] if s.input_state else yc
            ts = np.linspace(0.0, dur, 2 * m + 1)
            yn = [self._input_after(y0, yc, float(t)) for t in ts]
            xe = x[:n].copy()
            # the predictor integrates psi in place of e: same equations (e' = r)
            xn = np.asarray(self._predictor(xe, yn, dur), dtype=float).reshape(-1)
            if not np.all(np.isfinite(xn)):
                break
            x[:n] = xn
            if s.input_state:
                x[n] = yn[-1]
        return x

    def _segments(self, t0: float, t1: float, history: tuple[tuple[float, float], ...],
                  y_now: float) -> list[tuple[float, float]]:
        """The held input targets acting on ``[t0, t1)``: a command given at ``t_i`` acts from
        ``t_i + delay`` (the actuator's dead time)."""
        delay = self._delay
        if delay <= 0.0:
            return [(t1 - t0, y_now)]
        acts = sorted((ti + delay, yc) for ti, yc in history)
        cur = 0.0  # before the first command acts the actuator holds its start (rest)
        for ta, yc in acts:
            if ta <= t0:
                cur = yc
        segs = []
        tt = t0
        for ta, yc in acts:
            if t0 < ta < t1:
                segs.append((ta - tt, cur))
                tt, cur = ta, yc
        segs.append((t1 - tt, cur))
        return segs

    @property
    def _delay(self) -> float:
        act = self.model.actuator
        return 0.0 if act is None else float(act.delay)

    def _choose_target(self, psi: float, r: float, target: float) -> float:
        """The unwrapped heading to steer to: the shortest turn from where a full brake of the
        PTOS model would stop (as the autopilot chooses)."""
        stop = psi + self._ptos.stopping_heading(r)
        return stop + _wrap(target - stop)

    # ------------------------------------------------------------------ the solve
    def _solve(self, z0: np.ndarray, p: np.ndarray, cold: bool, lam: Any = None
               ) -> tuple[np.ndarray | None, str, str, np.ndarray | None]:
        """``(z, solver, reason, late)``: the accepted plan (None on failure) from the guess
        ``z0`` with the parameters ``p``, and a feasible plan that came after the time budget
        (the next sample's warm start; ``docs/mpc.md``, "Fallback")."""
        ocp = self._ocp
        budget = self.cold_time_budget if cold else self.time_budget
        order = [self.solver] + (["ipopt"] if self.solver == "fatrop" else [])
        t_start = time.perf_counter()
        reasons = []
        for name in order:
            S = self._solvers[name][1 if cold else 0]
            t_solver = time.perf_counter()
            try:
                args = {"x0": z0, "p": p, "lbg": ocp.lbg, "ubg": ocp.ubg, "lbx": -np.inf,
                        "ubx": np.inf}
                if lam is not None and name == "ipopt" and not cold:
                    args["lam_g0"] = lam
                if _FAULT is not None:
                    _FAULT(name)
                if cold:  # a cold start may evaluate the constraints at a NaN first: CasADi
                    with captured_stderr():  # warns on stderr for it (the solve goes on)
                        sol = S(**args)
                else:
                    sol = S(**args)
                if name == "ipopt":
                    dt_s = time.perf_counter() - t_solver
                    mem = self._memory
                    mem.ipopt_time = dt_s if mem.ipopt_n == 0 else 0.5 * (mem.ipopt_time + dt_s)
                    mem.ipopt_n += 1
                z = np.asarray(sol["x"], dtype=float).reshape(-1)
                g = np.asarray(sol["g"], dtype=float).reshape(-1)
            except Exception as exc:  # noqa: BLE001 - a solver error is a failed sample
                reasons.append(f"{name}: error {type(exc).__name__}")
                continue
            elapsed = time.perf_counter() - t_start
            viol = float(np.max(np.maximum(ocp.lbg - g, 0.0) + np.maximum(g - ocp.ubg, 0.0)))
            good = bool(np.all(np.isfinite(z)) and math.isfinite(viol)
                        and viol <= _FEASIBILITY_TOL)
            if elapsed > budget:  # whatever it found: too late for this sample
                return None, name, "over the time budget", (z if good else None)
            if not (np.all(np.isfinite(z)) and math.isfinite(viol)):
                reasons.append(f"{name}: non-finite result")
            elif viol > _FEASIBILITY_TOL:
                reasons.append(f"{name}: infeasible plan")
            else:
                self._memory.last_lam = np.asarray(sol["lam_g"], dtype=float).reshape(-1)
                return z, name, "", None
            left = budget - (time.perf_counter() - t_start)
            mem_ = self._memory
            est = mem_.ipopt_time if mem_.ipopt_n else self.info["ipopt_time_guess"]
            if left <= 0.0 or (name != order[-1] and left < est):
                break
        if time.perf_counter() - t_start > budget and not reasons:
            return None, "", "over the time budget", None
        return None, "", reasons[-1] if reasons else "no solver", None

    # ------------------------------------------------------------------ protocols
    def initial_state(self) -> MPCState:
        """Memory before the first sample: the state :meth:`warm_up` prepared, if any since
        the last :meth:`reset`, else an empty one (the first sample then solves cold)."""
        if self._memory.primed is not None:
            return self._memory.primed
        return self._empty_state()

    @staticmethod
    def _empty_state() -> MPCState:
        return MPCState(False, 0.0, 0.0, (), 0.0, 0.0, 0.0, (), None, None, 0.0, False, 1.0)

    def _primed_for(self, state: MPCState, psi: float, r: float, target: float) -> bool:
        """True when ``state`` is a warm-up's for this first measurement and target (its plan
        is then the first sample's warm start)."""
        if state.plan is None or state.started or not state.x:
            return False
        return (abs(_wrap(target - state.target_raw)) <= 1e-12
                and abs(psi - state.psi_raw) <= 1e-9
                and abs(r - state.x[self._spec.r_index]) <= 1e-9)

    def warm_up(self, psi: float, r: float, psi_target: float, *, v: float | None = None,
                u: float | None = None, delta: float | None = None) -> bool:
        """Do the first sample's cold solve before the control loop (docs/mpc.md, "Warm-up").

        The first sample after construction or :meth:`reset` has no previous plan: it solves
        from a guess with the cold options and the cold budget (tens to a hundred ms, more
        than one period). ``warm_up`` makes that solve for the initial measurement (heading
        ``psi`` rad, rate ``r`` rad/s, sway ``v`` and surge ``u`` m/s and rudder ``delta``
        rad when measured) and the target ``psi_target`` (rad), then one warm re-solve from
        its plan (the compiled warm solver's first call), and keeps the plan: the next
        :meth:`command` / :func:`tot_control.simulate` run from the same measurement and
        target (:meth:`initial_state`) starts warm. Neither solve is counted in
        :attr:`statistics` ``calls`` / ``call_times``; the wall time goes to
        ``warm_up_times``. It starts a new run (the memory of a run in progress is dropped, as
        by :meth:`reset`); :meth:`reset` forgets it.

        Returns
        -------
        bool
            True when the cold solve gave a plan (else the first sample solves cold).
        """
        mem = self._memory
        t0 = time.perf_counter()
        saved = (mem.calls, Counter(mem.reasons), mem.fallbacks, list(mem.times), mem.cold,
                 Counter(mem.used))
        mem.primed = None
        mem.state = None
        _, s1 = self.step(self._empty_state(), 0.0, psi, r, psi_target, v=v, u=u,
                          delta=delta)
        primed = None
        if s1.plan is not None:
            ok = self._empty_state()._replace(psi_raw=s1.psi_raw, x=s1.x,
                                              target_raw=s1.target_raw, plan=s1.plan,
                                              lam=s1.lam)
            # the warm solver's first call (a compiled library's first use is slower); its
            # plan is discarded: the first sample re-solves from the cold solve's
            self.step(ok, 0.0, psi, r, psi_target, v=v, u=u, delta=delta)
            primed = ok
        (mem.calls, mem.reasons, mem.fallbacks, mem.times, mem.cold, mem.used) = saved
        mem.primed = primed
        mem.warm_ups.append(time.perf_counter() - t0)
        return primed is not None

    def step(self, state: MPCState, t: float, psi: float, r: float, target: float, *,
             v: float | None = None, u: float | None = None, delta: float | None = None
             ) -> tuple[float, MPCState]:
        """One sample, a pure function of the memory: ``(command, next_state)``.

        ``t`` (s), ``psi`` (rad, wrapped or not), ``r`` (rad/s), ``target`` (rad, modulo
        2 pi); ``v`` (sway, m/s), ``u`` (surge, m/s) and ``delta`` (the rudder angle, rad) when
        measured (vehicle models). Nothing here raises; the statistics are updated."""
        t_call = time.perf_counter()
        mem = self._memory
        s = self._spec
        n = s.n
        h = self.sample_time
        try:
            t, psi, r, target = float(t), float(psi), float(r), float(target)
        except (TypeError, ValueError, OverflowError):
            t = psi = r = target = math.nan
        # -------------------------------------------------------------- estimate
        if not state.started:
            x = np.zeros(s.nx)
            if s.kind == "vehicle":
                x[0] = self.model.U0
            psi_u = psi if math.isfinite(psi) else 0.0
            x[s.e_index] = psi_u
            x[s.r_index] = r if math.isfinite(r) else 0.0
            t_now = t if math.isfinite(t) else 0.0
            psi_raw = psi_u
            history: tuple[tuple[float, float], ...] = ()
            tgt_raw = target if math.isfinite(target) else psi_u
            tgt = self._choose_target(psi_u, x[s.r_index], tgt_raw)
            new_target = True
            plan = state.plan if self._primed_for(state, psi_u, x[s.r_index], tgt_raw) else None
        else:
            dt = t - state.t if math.isfinite(t) else math.nan
            if not dt > 0.0:
                dt = h
            dt = min(dt, _MAX_PREDICTION * h)
            t_now = state.t + dt
            x = self._predict(np.array(state.x), self._segments(state.t, t_now, state.history,
                                                                state.y_cmd))
            if math.isfinite(psi) and math.isfinite(r):
                x[s.e_index] = x[s.e_index] + _wrap(psi - (state.psi_raw + (
                    x[s.e_index] - state.x[s.e_index])))
                psi_raw = psi
                x[s.r_index] = r
            else:
                psi_raw = state.psi_raw + (x[s.e_index] - state.x[s.e_index])
            history = state.history
            tgt_raw, tgt = state.target_raw, state.target
            new_target = False
            if math.isfinite(target) and abs(_wrap(target - state.target_raw)) > 1e-12:
                tgt_raw = target
                tgt = self._choose_target(x[s.e_index], x[s.r_index], target)
                new_target = True
            plan = None if new_target else state.plan
        if s.kind == "vehicle":
            for val, i in ((u, 0), (v, 1)):
                if val is not None and math.isfinite(float(val)):
                    x[i] = float(val)
            if delta is not None and s.input_state and math.isfinite(float(delta)):
                x[n] = float(delta)
        psi_u = float(x[s.e_index])
        # -------------------------------------------------------------- the fallback
        ptos_state = state.ptos if state.ptos is not None else self._ptos.initial_state()
        u_p, _, ptos_state = self._ptos.step(ptos_state, t_now, psi_u, float(x[s.r_index]), tgt)
        c_ptos = float(self._per_input * u_p)
        # -------------------------------------------------------------- plan
        x_plan = x.copy()
        if self._delay > 0.0:
            x_plan = self._predict(x_plan, self._segments(t_now, t_now + self._delay, history,
                                                          state.y_cmd if state.started
                                                          else 0.0))
        x_plan[s.e_index] -= tgt
        direction = state.direction
        if new_target:
            direction = 1.0 if tgt - psi_u >= 0.0 else -1.0
        ocp = self._ocp
        dts = self._grid
        p = ocp.parameters(x_plan, dts, direction=direction, eps=self.smoothing,
                           w_over=self.overshoot_weight, q_r=self.rate_weight,
                           rho=self.regularisation, tail=self.tail)
        cold = plan is None  # a new target (or the first sample): a solve from a guess
        if plan is None:
            z0 = ocp.rollout(x_plan, np.zeros(ocp.N), dts)
        else:
            z0 = np.array(plan, dtype=float)
            z0[:s.nx] = x_plan
        if not np.all(np.isfinite(z0)):
            z0 = ocp.rollout(x_plan, np.zeros(ocp.N), dts)
        if cold:
            mem.cold += 1
        self._memory.last_lam = None
        z, used, reason, late = self._solve(z0, p, cold, state.lam)
        solved = z is not None
        if z is None:
            mem.fallbacks += 1
            mem.reasons[reason] += 1
            c = c_ptos
            # the next sample starts from the late plan if there is one (a fallback does not
            # leave the next solve further from its optimum), else the shifted guess
            if late is not None:
                next_plan = ocp.shift(late, dts, h)
            else:
                next_plan = ocp.shift(z0, dts, h) if plan is not None else None
        else:
            mem.used[used] += 1
            _, W = ocp.unpack(z)
            y_c = self._first_input(x_plan, float(W[0]))
            c = self._input_to_command(y_c)
            next_plan = ocp.shift(z, dts, h)
        lo_c, hi_c = self._command_bounds
        c = min(max(c, lo_c), hi_c)
        y_c = self._command_to_input(c)
        hist = history
        if self._delay > 0.0:
            keep = t_now - self._delay - 1e-12
            hist = tuple((ti, yi) for ti, yi in history if ti >= keep - h) + ((t_now, y_c),)
        lam_next = self._memory.last_lam if self._memory.last_lam is not None else state.lam
        new = MPCState(True, t_now, psi_raw, tuple(float(v_) for v_ in x), tgt_raw, tgt,
                       y_c, hist, next_plan, ptos_state, c_ptos, solved, direction,
                       None if next_plan is None else lam_next)
        mem.calls += 1
        mem.times.append(time.perf_counter() - t_call)
        return c, new

    def _first_input(self, x0: np.ndarray, w0: float) -> float:
        """The held input target that realises the plan's first stage."""
        s = self._spec
        if not s.input_state:
            return float(min(max(w0, s.lo), s.hi))
        y0 = float(x0[s.n])
        y1 = y0 + self.sample_time * w0
        return ocp_mod.input_target_for(y0, y1, self.sample_time, s.lag, s.rate_limit,
                                        s.lo, s.hi)

    @property
    def _sign(self) -> float:
        act = self.model.actuator
        return 1.0 if act is None else float(act.sign)

    def _input_to_command(self, y: float) -> float:
        return self._sign * y

    def _command_to_input(self, c: float) -> float:
        return self._sign * c

    @property
    def _command_bounds(self) -> tuple[float, float]:
        s = self._spec
        a, b = self._sign * s.lo, self._sign * s.hi
        return min(a, b), max(a, b)

    @property
    def command_bounds(self) -> tuple[float, float]:
        """The commands this controller gives (command units)."""
        return self._command_bounds

    def update(self, state: MPCState, psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, MPCState]:
        """The controller protocol of :func:`tot_control.simulate`: ``psi_d`` is the target;
        ``r_d`` and ``rdot_d`` are not used; the second output is the heading error (rad)."""
        t = state.t + dt if state.started else 0.0
        c, new = self.step(state, t, psi, r, psi_d)
        return c, new.x[self._spec.e_index] - new.target, new

    # ------------------------------------------------------------------ stateful use
    def command(self, t: float, psi: float, r: float, psi_target: float, *,
                v: float | None = None, u: float | None = None,
                delta: float | None = None) -> float:
        """The command (command units) for the measurement at time ``t`` (s): heading ``psi``
        (rad), rate ``r`` (rad/s), target ``psi_target`` (rad, modulo 2 pi), and for a vehicle
        the sway ``v`` and surge ``u`` (m/s) and the rudder angle ``delta`` (rad) when
        measured (else estimated from the model and the past commands). Keeps its memory in
        the object; :meth:`reset` clears it."""
        mem = self._memory
        st = mem.state if mem.state is not None else self.initial_state()
        c, mem.state = self.step(st, t, psi, r, psi_target, v=v, u=u, delta=delta)
        return c

    def reset(self) -> None:
        """Forget the previous samples and the warm-up (the next :meth:`command` starts a new
        run); the statistics are kept (:meth:`clear_statistics`)."""
        self._memory.state = None
        self._memory.primed = None

    def clear_statistics(self) -> None:
        """Zero the counters and the call times."""
        self._memory.clear()

    @property
    def statistics(self) -> MPCStatistics:
        """Calls, fallbacks with their reasons, call times (a snapshot)."""
        mem = self._memory
        return MPCStatistics(mem.calls, mem.fallbacks, dict(mem.reasons), tuple(mem.times),
                             mem.cold, dict(mem.used), tuple(mem.warm_ups))

    @property
    def fallbacks(self) -> int:
        """Samples that got the PTOS command (see :attr:`statistics` for the reasons)."""
        return self._memory.fallbacks
