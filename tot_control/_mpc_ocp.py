"""The optimal-control problem behind :class:`tot_control.mpc.TimeOptimalMPC` (``docs/mpc.md``).

One NLP per plant model (a coupled :class:`tot_vehicle.Vehicle` or a
:class:`tot_closedform.YawModel`), built once (:func:`build_ocp`):

* a fixed grid of ``N`` stages whose durations are parameters (the MPC uses a geometric grid:
  the first stage one sample period, the sum the horizon); the stage control is held over each
  stage;
* the state is the model's (``surge, v, r, e`` for the vehicle, ``r, e`` for the yaw model, with
  ``e = psi - target``) and, for an actuator with a lag or a rate limit, the applied input
  ``y`` (the rudder angle, or the yaw model's input) with ``y' = w``; the actuator's reachable
  rates are ``|w| <= R`` and ``lo <= y + T w <= hi`` (the command the lag
  ``y' = (y_c - y)/T`` needs for the rate ``w`` is inside the command limits);
* the cost is a time-optimal surrogate: the integral of a pseudo-Huber heading error (an
  absolute error far from the target, whose integral a minimum-time turn minimises to first
  order), an overshoot weight, a small yaw-rate weight and a small input-rate weight; a
  terminal weight on the last state. No terminal constraint: the NLP is feasible from any state.

Variables are created stage by stage (``x_0, w_0, x_1, w_1, ..., x_N``) and the constraints come
in stage order (each stage's dynamics, then its path constraints; the initial state among stage
0's), so that ``fatrop`` detects the stage structure. The dynamics are those of
:func:`tot_vehicle.dynamics.body_accelerations` and :func:`tot_closedform.dynamics.
yaw_acceleration` (written once), integrated by RK4 (``nsub`` steps per stage).

The solver is a CasADi ``nlpsol`` (``fatrop`` or ``ipopt``) evaluated by CasADi's virtual
machine, or, with a C compiler on the machine, the same solver generated as C, compiled once
and cached on disk (:func:`compiled_solver`, :func:`compiled_ipopt`).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import rk4

__all__ = ["OCP", "PlantSpec", "build_ocp", "cache_directory", "compiled_solver",
           "input_after", "input_target_for", "vm_solver"]

FORMULATION = "tot-mpc-ocp-2"
"""Changes whenever the NLP changes (part of the compiled solvers' cache key)."""


@dataclass(frozen=True)
class PlantSpec:
    """What the OCP needs of the plant model.

    Attributes
    ----------
    kind : {"vehicle", "yaw"}
    names : tuple of str
        The model's state (without the input state), with ``"e"`` the heading error.
    e_index, r_index : int
        Positions of the heading error and the yaw rate in the state.
    input_state : bool
        The applied input is a state (a lag or a rate limit).
    lo, hi : float
        Bounds of the applied input (input units: rad of rudder, or N m).
    rate_limit : float or None
        ``|y'| <= rate_limit`` (input units/s).
    lag : float
        First-order lag (s, 0 for none).
    rhs : casadi.Function
        ``(x, y) -> x'``: the model's right-hand side with the applied input ``y``.
    key : str
        Every number the dynamics contain, for the compiled solvers' cache key.
    """

    kind: str
    names: tuple[str, ...]
    e_index: int
    r_index: int
    input_state: bool
    lo: float
    hi: float
    rate_limit: float | None
    lag: float
    rhs: Any
    key: str

    @property
    def n(self) -> int:
        """Number of model states (without the input state)."""
        return len(self.names)

    @property
    def nx(self) -> int:
        """Number of OCP states (with the input state)."""
        return self.n + (1 if self.input_state else 0)

    @property
    def w_scale(self) -> float:
        """Scale of the stage control (input units/s for an input state, else input units)."""
        if not self.input_state:
            return 0.5 * (self.hi - self.lo)
        if self.rate_limit is not None:
            return self.rate_limit
        return 0.5 * (self.hi - self.lo) / max(self.lag, 1e-3)


def vehicle_spec(vehicle: Any) -> PlantSpec:
    """The spec of a coupled vehicle: state ``(surge, v, r, e)``, input the rudder angle."""
    from tot_vehicle.dynamics import PARAMETER_NAMES, body_accelerations

    x = ca.SX.sym("x", 4)
    y = ca.SX.sym("y")
    ud, vd, rd = body_accelerations(x[0], x[1], x[2], y, vehicle)
    rhs = ca.Function("vehicle_rhs", [x, y], [ca.vertcat(ud, vd, rd, x[2])])
    act = vehicle.actuator
    bounds = act.input_bounds() if act is not None else None
    lo, hi = bounds if bounds is not None else (-vehicle.delta_max, vehicle.delta_max)
    lo, hi = max(lo, -vehicle.delta_max), min(hi, vehicle.delta_max)
    has_state = act is not None and act.has_state
    key = "vehicle:" + ",".join(repr(float(getattr(vehicle, n))) for n in PARAMETER_NAMES)
    return PlantSpec("vehicle", ("surge", "v", "r", "e"), 3, 2, has_state, float(lo), float(hi),
                     None if act is None else act.rate_limit,
                     0.0 if act is None else act.time_constant, rhs, key)


def yaw_spec(model: Any) -> PlantSpec:
    """The spec of a yaw model: state ``(r, e)``, input the model's input (torque)."""
    from tot_closedform.dynamics import yaw_acceleration

    x = ca.SX.sym("x", 2)
    y = ca.SX.sym("y")
    rdot = yaw_acceleration(x[0], y, model.a, model.b, model.alpha)
    rhs = ca.Function("yaw_rhs", [x, y], [ca.vertcat(rdot, x[0])])
    act = model.actuator
    has_state = act is not None and act.has_state
    key = "yaw:" + ",".join(repr(float(v)) for v in (model.a, model.b, model.alpha))
    return PlantSpec("yaw", ("r", "e"), 1, 0, has_state, float(model.u_min), float(model.u_max),
                     None if act is None else act.rate_limit,
                     0.0 if act is None else act.time_constant, rhs, key)


# parameter vector: x0 (nx), the stage durations (N), then these
_P_NAMES = ("R", "T", "lo", "hi", "dir", "eps", "w_over", "q_r", "rho", "tail")


@dataclass(frozen=True)
class OCP:
    """The fixed-grid NLP of one plant spec (``docs/mpc.md``, "Formulation"), with its layout.

    Variables ``x_0, w_0, x_1, w_1, ..., x_N`` (stage order, for fatrop's structure detection):
    the OCP state ``x_k`` (the model's state with ``e = psi - target``, and the applied input
    ``y`` when the actuator has a state) and the stage control ``w_k`` (the input rate ``y'``
    for an input state, else the input itself), held over stage ``k`` of duration ``dt_k``.

    Attributes
    ----------
    spec : PlantSpec
    N : int
        Stages.
    nsub : int
        RK4 steps per stage.
    nlp : dict
        ``{"x", "p", "f", "g"}`` (MX).
    lbg, ubg : ndarray
        Constraint bounds.
    nz : int
        Number of variables.
    stage : casadi.Function
        ``(x, w, dt) -> x(dt)``: one stage of the OCP's integrator.
    """

    spec: PlantSpec
    N: int
    nsub: int
    nlp: dict
    lbg: np.ndarray
    ubg: np.ndarray
    nz: int
    stage: Any

    @property
    def np(self) -> int:
        """Length of the parameter vector."""
        return self.spec.nx + self.N + len(_P_NAMES)

    def parameters(self, x0: np.ndarray, dts: np.ndarray, *, direction: float, eps: float,
                   w_over: float, q_r: float, rho: float, tail: float) -> np.ndarray:
        """The parameter vector: initial OCP state ``x0``, stage durations ``dts`` (s), the turn's
        sense ``direction`` (+-1) and the cost's weights (:func:`build_ocp`)."""
        s = self.spec
        R = s.rate_limit if s.rate_limit is not None else s.w_scale
        return np.concatenate([np.asarray(x0, dtype=float), np.asarray(dts, dtype=float),
                               [R, s.lag, s.lo, s.hi, direction, eps, w_over, q_r, rho,
                                tail]])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(X (N+1, nx), W (N,))`` from the variable vector."""
        nx, N = self.spec.nx, self.N
        body = np.asarray(z[: N * (nx + 1)], dtype=float).reshape(N, nx + 1)
        X = np.empty((N + 1, nx))
        X[:N] = body[:, :nx]
        X[N] = z[N * (nx + 1):]
        return X, body[:, nx].copy()

    def pack(self, X: np.ndarray, W: np.ndarray) -> np.ndarray:
        """The variable vector of :meth:`unpack`'s arrays."""
        body = np.concatenate([X[:self.N], np.asarray(W)[:, None]], axis=1).reshape(-1)
        return np.concatenate([body, X[self.N]])

    def shift(self, z: np.ndarray, dts: np.ndarray, h: float) -> np.ndarray:
        """The plan ``z`` (on the grid ``dts``) ``h`` seconds later, on the same grid: states
        interpolated linearly in time, the stage controls held (the last state and control
        repeated past the horizon). The warm start (``docs/mpc.md``, "Warm start")."""
        X, W = self.unpack(z)
        tk = np.concatenate([[0.0], np.cumsum(dts)])
        tn = tk + h
        X2 = np.column_stack([np.interp(tn, tk, X[:, i]) for i in range(X.shape[1])])
        idx = np.clip(np.searchsorted(tk, tn[:-1], side="right") - 1, 0, self.N - 1)
        return self.pack(X2, W[idx])

    def rollout(self, x0: np.ndarray, W: np.ndarray, dts: np.ndarray) -> np.ndarray:
        """The variable vector of the controls ``W`` applied from ``x0`` (the OCP's own
        integrator): a guess whose dynamics hold exactly."""
        X = np.empty((self.N + 1, self.spec.nx))
        X[0] = x0
        for k in range(self.N):
            X[k + 1] = np.asarray(self.stage(X[k], W[k], dts[k]), dtype=float).reshape(-1)
        return self.pack(X, W)


def build_ocp(spec: PlantSpec, N: int, nsub: int) -> OCP:
    """The fixed-grid NLP (``docs/mpc.md``, "Formulation") of ``spec`` with ``N`` stages and
    ``nsub`` RK4 steps per stage.

    Cost ``sum_k dt_k [ell(e_k) + q_r r_k^2 + rho (w_k / w_s)^2] + tail ell(e_N)`` with
    ``ell(e) = H(e) + w_over H(max(d e, 0))``, ``H(x) = sqrt(x^2 + eps^2) - eps`` (pseudo-Huber;
    ``d`` the turn's sense: the second term weighs the overshoot ``d e > 0``, and keeps
    ``ell`` continuously differentiable with its minimum at ``e = 0``); constraints: the
    dynamics, the initial state, and with an input state ``|w| <= R`` and
    ``lo <= y + T w <= hi`` (the command the lag needs for the rate ``w`` is inside the command
    limits), else ``lo <= w <= hi``.
    """
    n, nx = spec.n, spec.nx
    xs = ca.SX.sym("x", nx)
    ws = ca.SX.sym("w")
    dts = ca.SX.sym("dt")

    def f(x: Any) -> Any:
        if spec.input_state:
            return ca.vertcat(spec.rhs(x[:n], x[n]), ws)
        return spec.rhs(x, ws)

    F = ca.Function("mpc_stage", [xs, ws, dts], [rk4(f, xs, dts, nsub)])

    P = ca.MX.sym("p", nx + N + len(_P_NAMES))
    x_init = P[:nx]
    DT = P[nx:nx + N]
    R, T, lo, hi, direction, eps, w_over, q_r, rho, tail = (
        P[nx + N + i] for i in range(len(_P_NAMES)))
    half = 0.5 * (hi - lo)
    mid = 0.5 * (hi + lo)
    w_s = spec.w_scale

    def ell(e: Any) -> Any:
        m = ca.fmax(direction * e, 0.0)
        return (ca.sqrt(e * e + eps * eps) - eps) + w_over * (ca.sqrt(m * m + eps * eps) - eps)

    X = []
    U = []
    z = []
    for k in range(N):
        X.append(ca.MX.sym(f"x{k}", nx))
        U.append(ca.MX.sym(f"w{k}"))
        z += [X[-1], U[-1]]
    X.append(ca.MX.sym(f"x{N}", nx))
    z.append(X[-1])
    g: list[Any] = []
    lbg: list[float] = []
    ubg: list[float] = []
    J: Any = 0
    for k in range(N):
        xk, w = X[k], U[k]
        dt = DT[k]
        g.append(X[k + 1] - F(xk, w, dt))
        lbg += [0.0] * nx
        ubg += [0.0] * nx
        path = []
        plo: list[float] = []
        phi: list[float] = []
        if k == 0:
            path.append(xk - x_init)
            plo += [0.0] * nx
            phi += [0.0] * nx
        if spec.input_state:
            path.append(w / R)
            plo.append(-1.0)
            phi.append(1.0)
            path.append((xk[n] + T * w - mid) / half)
            plo.append(-1.0)
            phi.append(1.0)
            J = J + dt * rho * (w / w_s) ** 2
        else:
            path.append((w - mid) / half)
            plo.append(-1.0)
            phi.append(1.0)
            J = J + dt * rho * ((w - mid) / half) ** 2
        if k > 0:
            J = J + dt * (ell(xk[spec.e_index]) + q_r * xk[spec.r_index] ** 2)
        g.append(ca.vertcat(*path))
        lbg += plo
        ubg += phi
    xN = X[N]
    J = J + tail * (ell(xN[spec.e_index]) + q_r * xN[spec.r_index] ** 2)
    zz = ca.vertcat(*z)
    nlp = {"x": zz, "p": P, "f": J, "g": ca.vertcat(*g)}
    return OCP(spec, N, nsub, nlp, np.array(lbg), np.array(ubg), int(zz.numel()), F)


FATROP_WARM = {"print_level": 0, "max_iter": 40, "tol": 1e-5, "mu_init": 1e-6,
               "bound_push": 1e-8, "bound_frac": 1e-8}
"""fatrop's options for a warm-started solve (``docs/mpc.md``, "Solver")."""
FATROP_COLD = {"print_level": 0, "max_iter": 300, "tol": 1e-6, "mu_init": 1e-1}
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "max_iter": 300, "tol": 1e-8,
                 "mu_strategy": "adaptive"}
IPOPT_WARM = {"print_level": 0, "sb": "yes", "max_iter": 40, "tol": 1e-6,
              "mu_strategy": "adaptive", "warm_start_init_point": "yes", "mu_init": 1e-5,
              "warm_start_bound_push": 1e-7, "warm_start_mult_bound_push": 1e-7,
              "warm_start_slack_bound_push": 1e-7}
"""Ipopt's options for a warm-started solve (the fallback solver)."""


def _nlpsol(ocp: OCP, solver: str, options: dict[str, Any], name: str, expand: bool) -> Any:
    if solver == "fatrop":
        eq = [bool(a == b) for a, b in zip(ocp.lbg, ocp.ubg, strict=True)]
        return ca.nlpsol(name, "fatrop", ocp.nlp, {
            "structure_detection": "auto", "equality": eq, "expand": expand,
            "print_time": False, "error_on_fail": False, "fatrop": dict(options)})
    return ca.nlpsol(name, "ipopt", ocp.nlp, {"expand": expand, "print_time": False,
                                              "error_on_fail": False, "ipopt": dict(options)})


def vm_solver(ocp: OCP, solver: str, options: dict[str, Any]) -> Any:
    """The solver evaluated by CasADi's virtual machine (expanded to SX)."""
    return _nlpsol(ocp, solver, options, "mpc_" + solver, True)


def cache_directory() -> Path:
    """Where compiled solvers are kept: ``$TOT_CACHE_DIR``, else ``$XDG_CACHE_HOME/tot``, else
    ``~/.cache/tot`` (then ``/mpc``)."""
    base = os.environ.get("TOT_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = os.path.join(xdg, "tot") if xdg else os.path.join(Path.home(), ".cache", "tot")
    return Path(base) / "mpc"


def find_compiler() -> str | None:
    """A C compiler on ``PATH`` (``$CC``, ``cc``, ``gcc``, ``clang``), or None."""
    for c in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if c and shutil.which(c):
            return shutil.which(c)
    return None


def _nlp_fingerprint(ocp: OCP) -> str:
    """Hash of the NLP itself (CasADi's serialisation of its expression graph): what a
    compiled solver is made of, whatever code built it."""
    nlp = ocp.nlp
    F = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256(F.serialize().encode())
    h.update(ocp.lbg.tobytes())
    h.update(ocp.ubg.tobytes())
    return h.hexdigest()[:24]


def compiled_solver(ocp: OCP, options: dict[str, Any], *, cache_dir: Path | None = None,
                    compiler: str | None = None, flags: tuple[str, ...] = ("-O1",)
                    ) -> tuple[Any, str]:
    """The ``fatrop`` solver of ``ocp`` as compiled C: loaded from the cache, or generated,
    compiled (``compiler flags -fPIC -shared``, linked to the fatrop and blasfeo libraries
    CasADi ships) and cached under a name that hashes everything it is made of. Returns
    ``(function, path)``; raises ``RuntimeError`` when it cannot be built."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler (cc, gcc, clang or $CC) on PATH")
    casadi_dir = Path(ca.__file__).parent
    key = "|".join([FORMULATION, _nlp_fingerprint(ocp), ca.__version__,
                    repr(sorted(options.items())), compiler, repr(flags)])
    digest = hashlib.sha256(key.encode()).hexdigest()[:24]
    directory = Path(cache_dir) if cache_dir is not None else cache_directory()
    lib = directory / f"mpc_{digest}.so"
    name = "mpc_fatrop"
    if not lib.exists():
        S = _nlpsol(ocp, "fatrop", options, name, True)
        _build_library(lib, lambda c: S.generate(c), [compiler, *flags],
                       [f"-I{casadi_dir / 'include'}", f"-L{casadi_dir}", "-lfatrop",
                        "-lblasfeo", f"-Wl,-rpath,{casadi_dir}"], "the MPC solver")
    return ca.external(name, str(lib)), str(lib)


def _build_library(lib: Path, generate: Any, compile_cmd: list[str], link: list[str],
                   what: str) -> None:
    """Generate C with ``generate(filename)`` in a scratch folder beside ``lib``, compile it
    (``compile_cmd -fPIC -shared source link -o``) and move the library to ``lib`` atomically
    (another process sees the whole library or none); ``RuntimeError`` naming ``what`` on
    failure."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            generate("generated.c")
        finally:
            os.chdir(cwd)
        out = Path(tmp) / "lib.so"
        cmd = [*compile_cmd, "-fPIC", "-shared", str(Path(tmp) / "generated.c"), *link, "-o",
               str(out)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not out.exists():
            raise RuntimeError(f"compiling {what} failed: {proc.stderr[-500:]}")
        os.replace(out, lib)


def compiled_ipopt(ocp: OCP, options: dict[str, Any], *, cache_dir: Path | None = None,
                   compiler: str | None = None, flags: tuple[str, ...] = ("-O1",)
                   ) -> tuple[Any, str]:
    """Ipopt on the NLP's functions (objective, constraints and their derivatives) generated
    as C, compiled once and cached like :func:`compiled_solver`; returns ``(solver, path)``.
    Raises ``RuntimeError`` when it cannot be built."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler (cc, gcc, clang or $CC) on PATH")
    key = "|".join([FORMULATION, "ipopt-functions", _nlp_fingerprint(ocp), ca.__version__,
                    compiler, repr(flags)])
    digest = hashlib.sha256(key.encode()).hexdigest()[:24]
    directory = Path(cache_dir) if cache_dir is not None else cache_directory()
    lib = directory / f"mpc_nlp_{digest}.so"
    if not lib.exists():
        S = ca.nlpsol("mpc_nlp", "ipopt", ocp.nlp, {"expand": False, "print_time": False})
        _build_library(lib, lambda c: S.generate_dependencies(c), [compiler, *flags], [],
                       "the MPC's NLP functions")
    solver = ca.nlpsol("mpc_ipopt", "ipopt", str(lib), {"print_time": False,
                                                         "error_on_fail": False,
                                                         "ipopt": dict(options)})
    return solver, str(lib)


# ---------------------------------------------------------------------- the actuator
def input_after(y0: float, yc: float, t: float, lag: float, rate: float | None) -> float:
    """The applied input ``t`` seconds after ``y0`` under the held target ``yc``: the
    closed form of ``y' = clip((yc - y)/lag, -rate, rate)`` (a ramp at ``rate`` while
    ``|yc - y| > lag rate``, then the lag; ``docs/vehicle.md``, "The actuator")."""
    d = yc - y0
    if rate is None:
        return yc + (y0 - yc) * math.exp(-t / lag) if lag > 0.0 else yc
    s = 1.0 if d >= 0.0 else -1.0
    e0 = abs(d)
    if e0 <= lag * rate:
        return yc - d * math.exp(-t / lag) if lag > 0.0 else yc
    t1 = (e0 - lag * rate) / rate
    if t >= t1:
        return yc - s * lag * rate * math.exp(-(t - t1) / lag) if lag > 0.0 else yc
    return y0 + s * rate * t


def input_target_for(y0: float, y1: float, h: float, lag: float, rate: float | None,
                     lo: float, hi: float) -> float:
    """The held target ``yc`` in ``[lo, hi]`` nearest to ``y0`` that takes the input from
    ``y0`` to ``y1`` in ``h`` seconds (:func:`input_after` is non-decreasing in ``yc``, flat
    beyond a full-sample ramp: bisection), or the bound that comes closest."""
    tol = 1e-12 * max(1.0, hi - lo)
    if y1 >= y0:  # the smallest target that gets there (a ramp needs no more than R (h + T))
        if y1 - tol > input_after(y0, hi, h, lag, rate):
            return hi
        a, b = y0, hi
        for _ in range(64):
            m = 0.5 * (a + b)
            if input_after(y0, m, h, lag, rate) < y1 - tol:
                a = m
            else:
                b = m
            if b - a <= 1e-13 * max(1.0, hi - lo):
                break
        return b
    if y1 + tol < input_after(y0, lo, h, lag, rate):
        return lo
    a, b = lo, y0
    for _ in range(64):
        m = 0.5 * (a + b)
        if input_after(y0, m, h, lag, rate) > y1 + tol:
            b = m
        else:
            a = m
        if b - a <= 1e-13 * max(1.0, hi - lo):
            break
    return a
