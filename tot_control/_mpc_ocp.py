"""The optimal-control problem behind :class:`tot_control.mpc.TimeOptimalMPC` (``docs/mpc.md``).

One NLP per plant model (a coupled :class:`tot_vehicle.Vehicle` or a
:class:`tot_closedform.YawModel`) and horizon, built once:

* stage 0 lasts exactly one sample period ``h`` (a parameter), its input rate ``w_0`` is what
  the controller applies; stages ``1 .. N-1`` have their own free durations ``tau_k`` in
  ``[0, tau_cap]`` (controls), so the horizon ends where the plan reaches the target, and the
  stage boundaries can sit on the plan's switches (a multiphase problem with ``N - 1`` phases
  of a piecewise-constant input rate);
* the state is the model's (``surge, v, r, e`` for the vehicle, ``r, e`` for the yaw model, with
  ``e = psi - target``) and, for an actuator with a lag or a rate limit, the applied input
  ``y`` (the rudder angle, or the torque) with ``y' = w``; the actuator's reachable rates are
  ``|w| <= R`` and ``y + (dt + T) w`` within the input bounds at the end of each stage (the
  backward-Euler form of the lag ``y' = (y_c - y)/T`` with ``y_c`` inside the bounds);
* the terminal state is straight running on the target: ``e = r = 0`` (and ``v = 0``, ``y = 0``);
* the cost is the plan's duration ``sum tau_k``, plus ``eps sum tau_k^2 / tau_cap`` (equal splits
  where the durations are otherwise free) and ``rho sum (w_k / w_scale)^2`` (zero-length stages
  and singular directions).

Variables are created stage by stage (``x_0, u_0, x_1, u_1, ..., x_N``) and the constraints come
in stage order (each stage's dynamics, then its path constraints; the initial state among stage
0's), so that ``fatrop`` detects the stage structure. The dynamics are those of
:func:`tot_vehicle.dynamics.body_accelerations` and :func:`tot_closedform.dynamics.
yaw_acceleration` (written once), integrated by RK4 (one step over the first stage, ``nsub``
steps over a free stage).

The solver is a CasADi ``nlpsol`` (``fatrop`` or ``ipopt``) evaluated by CasADi's virtual
machine, or, for ``fatrop`` and a C compiler on the machine, the same solver generated as C,
compiled once and cached on disk (:func:`compiled_solver`).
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

__all__ = ["OCP", "PlantSpec", "build_ocp", "cache_directory", "compiled_solver",
           "input_after", "input_target_for", "vm_solver"]

FORMULATION = "tot-mpc-ocp-1"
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
    terminal : tuple of int
        State positions that are 0 at the end (the input state's too when there is one).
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
    terminal: tuple[int, ...]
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
    return PlantSpec("vehicle", ("surge", "v", "r", "e"), 3, 2,
                     (3, 2, 1) + ((4,) if has_state else ()), has_state, float(lo), float(hi),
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
    return PlantSpec("yaw", ("r", "e"), 1, 0, (1, 0) + ((2,) if has_state else ()), has_state,
                     float(model.u_min), float(model.u_max),
                     None if act is None else act.rate_limit,
                     0.0 if act is None else act.time_constant, rhs, key)


# parameter vector: x0 (nx), then these
_P_NAMES = ("h", "tau_cap", "R", "T", "lo", "hi", "rho", "eps", "dir", "e_over")


@dataclass(frozen=True)
class OCP:
    """The NLP of one plant spec and horizon, with its layout.

    Attributes
    ----------
    spec : PlantSpec
    N : int
        Stages (stage 0 of one sample period, ``N - 1`` free ones).
    nsub : int
        RK4 steps per free stage.
    nlp : dict
        ``{"x", "p", "f", "g"}`` (MX).
    lbg, ubg : ndarray
        Constraint bounds.
    nz : int
        Number of variables.
    """

    spec: PlantSpec
    N: int
    nsub: int
    nlp: dict
    lbg: np.ndarray
    ubg: np.ndarray
    nz: int
    stage: Any = None
    stage0: Any = None

    @property
    def np(self) -> int:
        """Length of the parameter vector."""
        return self.spec.nx + len(_P_NAMES)

    def parameters(self, x0: np.ndarray, h: float, tau_cap: float, rho: float, eps: float,
                   direction: float = 1.0, overshoot: float = 1e3) -> np.ndarray:
        """The parameter vector for the initial state ``x0`` (OCP state) and the settings;
        ``direction`` (+-1) and ``overshoot`` (rad): ``direction x e <= overshoot`` at every
        stage boundary (the heading may pass the target by at most ``overshoot``)."""
        s = self.spec
        R = s.rate_limit if s.rate_limit is not None else s.w_scale
        return np.concatenate([np.asarray(x0, dtype=float),
                               [h, tau_cap, R, s.lag, s.lo, s.hi, rho, eps, direction,
                                overshoot]])

    # ---------------------------------------------------------------- layout
    def unpack(self, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(X (N+1, nx), W (N,), Tau (N,))`` from the variable vector (``Tau[0] = h``)."""
        nx, N = self.spec.nx, self.N
        X = np.empty((N + 1, nx))
        W = np.empty(N)
        Tau = np.empty(N)
        X[0] = z[:nx]
        W[0] = z[nx]
        Tau[0] = h
        body = z[nx + 1: nx + 1 + (N - 1) * (nx + 2)].reshape(N - 1, nx + 2)
        X[1:N] = body[:, :nx]
        W[1:] = body[:, nx]
        Tau[1:] = body[:, nx + 1]
        X[N] = z[-nx:]
        return X, W, Tau

    def pack(self, X: np.ndarray, W: np.ndarray, Tau: np.ndarray) -> np.ndarray:
        """The variable vector of :meth:`unpack`'s arrays."""
        N = self.N
        body = np.concatenate([X[1:N], W[1:, None], Tau[1:, None]], axis=1).reshape(-1)
        return np.concatenate([X[0], [W[0]], body, X[N]])

    def shift(self, z: np.ndarray, h: float) -> np.ndarray:
        """The plan ``z`` one sample period ``h`` later, on the new grid (``docs/mpc.md``,
        "Warm start"): the new stage 0 is the first ``h`` of the old future (it starts at the
        old ``x_1``), the new stage 1 the rest of the old stage it ends in, the later stages
        the old ones, zero-length stages at the target appended. Exactly the old plan when
        the old stage 1 lasts at least ``h``."""
        X, W, Tau = self.unpack(z, h)
        N = self.N
        X2, W2, Tau2 = X.copy(), W.copy(), Tau.copy()
        cum, k = 0.0, 1
        while k < N and cum + Tau[k] < h:
            cum += Tau[k]
            k += 1
        X2[0], W2[0] = X[1], W[1]
        if k == N:  # the old plan ends within h: hold the target
            X2[1:] = X[N]
            W2[1:] = 0.0
            Tau2[1:] = 0.0
            return self.pack(X2, W2, Tau2)
        a = (h - cum) / Tau[k]
        X2[1] = X[k] + a * (X[k + 1] - X[k])
        # the first sample's input (rate): the old plan's mean over that sample, so that the
        # applied input after it is the old plan's
        if self.spec.input_state:
            n = self.spec.n
            W2[0] = ((X[k][n] + (h - cum) * W[k]) - X[1][n]) / h
        else:
            W2[0] = (float(np.dot(W[1:k], Tau[1:k])) + (h - cum) * W[k]) / h
        W2[1], Tau2[1] = W[k], Tau[k] - (h - cum)
        m = N - 1 - k
        X2[2:2 + m], W2[2:2 + m], Tau2[2:2 + m] = X[k + 1:N], W[k + 1:N], Tau[k + 1:N]
        X2[2 + m:] = X[N]
        W2[2 + m:] = 0.0
        Tau2[2 + m:] = 0.0
        return self.pack(X2, W2, Tau2)

    def remesh(self, z: np.ndarray, h: float) -> np.ndarray:
        """The same plan with its zero-length free stages removed and its longest stages split
        in halves (same input rate; the new boundary state from the stage integrator) until
        every free stage lasts more than 0: no stage is left without a duration to optimise
        (``docs/mpc.md``, "Warm start")."""
        X, W, Tau = self.unpack(z, h)
        N = self.N
        keep = [k for k in range(1, N) if Tau[k] > 1e-9]
        if not keep or len(keep) == N - 1:
            return z
        xs = [X[k] for k in keep] + [X[N]]
        ws = [W[k] for k in keep]
        ts = [Tau[k] for k in keep]
        while len(ts) < N - 1:
            j = int(np.argmax(ts))
            half = 0.5 * ts[j]
            mid = np.asarray(self.stage(xs[j], [ws[j], half]), dtype=float).reshape(-1)
            xs.insert(j + 1, mid)
            ws.insert(j + 1, ws[j])
            ts[j] = half
            ts.insert(j + 1, half)
        X2, W2, Tau2 = X.copy(), W.copy(), Tau.copy()
        X2[1:N + 1] = np.array(xs)
        W2[1:] = ws
        Tau2[1:] = ts
        return self.pack(X2, W2, Tau2)

    def roll(self, z: np.ndarray, x0: np.ndarray, h: float) -> tuple[np.ndarray, float]:
        """The plan's inputs and durations applied from ``x0`` with the OCP's own integrator
        (each input rate clipped to the actuator's reachable rates): a warm start whose
        dynamics hold exactly, and the largest scaled miss of its terminal conditions."""
        X, W, Tau = self.unpack(z, h)
        s = self.spec
        n = s.n
        X2 = X.copy()
        W2 = W.copy()
        X2[0] = x0
        R = s.rate_limit if s.rate_limit is not None else s.w_scale
        for k in range(self.N):
            dt = h if k == 0 else Tau[k]
            w = W[k]
            if s.input_state:
                y = X2[k][n]
                w = min(max(w, -R), R)
                w = min(max(w, (s.lo - y) / (dt + s.lag)), (s.hi - y) / (dt + s.lag))
            else:
                w = min(max(w, s.lo), s.hi)
            W2[k] = w
            if k == 0:
                X2[1] = np.asarray(self.stage0(X2[0], w, h), dtype=float).reshape(-1)
            else:
                X2[k + 1] = np.asarray(self.stage(X2[k], [w, dt]), dtype=float).reshape(-1)
        scale = np.maximum(np.abs(X2).max(axis=0), 1e-3)
        miss = float(max(abs(X2[-1][i]) / scale[i] for i in s.terminal))
        return self.pack(X2, W2, Tau), miss

    def guess(self, x0: np.ndarray, duration: float, h: float) -> np.ndarray:
        """A cold-start guess: states interpolated linearly from ``x0`` to the target,
        input rate 0, equal free stages lasting ``duration`` in all."""
        s, N = self.spec, self.N
        X = np.repeat(np.asarray(x0, dtype=float)[None, :], N + 1, axis=0)
        frac = np.linspace(1.0, 0.0, N + 1)
        for i in s.terminal:
            X[:, i] = x0[i] * frac
        W = np.zeros(N)
        Tau = np.full(N, max(duration - h, 0.0) / (N - 1))
        Tau[0] = h
        return self.pack(X, W, Tau)


def build_ocp(spec: PlantSpec, N: int, nsub: int) -> OCP:
    """The NLP (module docstring) for ``spec`` with ``N`` stages and ``nsub`` RK4 steps per
    free stage."""
    n, nx = spec.n, spec.nx
    xs = ca.SX.sym("x", nx)
    ws = ca.SX.sym("w")
    dts = ca.SX.sym("dt")

    def f(x: Any) -> Any:
        if spec.input_state:
            return ca.vertcat(spec.rhs(x[:n], x[n]), ws)
        return spec.rhs(x, ws)

    def rk4(x: Any, dt: Any, m: int) -> Any:
        hh = dt / m
        for _ in range(m):
            k1 = f(x)
            k2 = f(x + 0.5 * hh * k1)
            k3 = f(x + 0.5 * hh * k2)
            k4 = f(x + hh * k3)
            x = x + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    F0 = ca.Function("mpc_stage0", [xs, ws, dts], [rk4(xs, dts, 1)])
    F1 = ca.Function("mpc_stage", [xs, ca.vertcat(ws, dts)], [rk4(xs, dts, nsub)])

    P = ca.MX.sym("p", nx + len(_P_NAMES))
    x_init = P[:nx]
    h, tau_cap, R, T, lo, hi, rho, eps, direction, e_over = (
        P[nx + i] for i in range(len(_P_NAMES)))
    half = 0.5 * (hi - lo)
    mid = 0.5 * (hi + lo)
    X = []
    U = []
    z = []
    for k in range(N):
        X.append(ca.MX.sym(f"x{k}", nx))
        U.append(ca.MX.sym(f"u{k}", 1 if k == 0 else 2))
        z += [X[-1], U[-1]]
    X.append(ca.MX.sym(f"x{N}", nx))
    z.append(X[-1])
    g: list[Any] = []
    lbg: list[float] = []
    ubg: list[float] = []
    J: Any = 0
    for k in range(N):
        xk, uk = X[k], U[k]
        w = uk[0]
        if k == 0:
            dt = h
            nxt = F0(xk, w, h)
        else:
            dt = uk[1]
            nxt = F1(xk, uk)
        g.append(X[k + 1] - nxt)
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
            path.append((xk[n] + (dt + T) * w - mid) / half)
            plo.append(-1.0)
            phi.append(1.0)
            J = J + rho * (w / R) ** 2
        else:
            path.append((w - mid) / half)
            plo.append(-1.0)
            phi.append(1.0)
            J = J + rho * ((w - mid) / half) ** 2
        if k > 0:
            path.append((direction * xk[spec.e_index] - e_over) / (1.0 + e_over))
            plo.append(-ca.inf)
            phi.append(0.0)
            path.append(uk[1] / tau_cap)
            plo.append(0.0)
            phi.append(1.0)
            J = J + uk[1] + eps * uk[1] ** 2 / tau_cap
        g.append(ca.vertcat(*path))
        lbg += plo
        ubg += phi
    xN = X[N]
    g.append(ca.vertcat(*[xN[i] for i in spec.terminal]))
    lbg += [0.0] * len(spec.terminal)
    ubg += [0.0] * len(spec.terminal)
    zz = ca.vertcat(*z)
    nlp = {"x": zz, "p": P, "f": J, "g": ca.vertcat(*g)}
    return OCP(spec, N, nsub, nlp, np.array(lbg), np.array(ubg), int(zz.numel()), F1, F0)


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
        directory.mkdir(parents=True, exist_ok=True)
        S = _nlpsol(ocp, "fatrop", options, name, True)
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                S.generate("mpc_generated.c")
            finally:
                os.chdir(cwd)
            src = Path(tmp) / "mpc_generated.c"
            out = Path(tmp) / "lib.so"
            cmd = [compiler, *flags, "-fPIC", "-shared", str(src), f"-I{casadi_dir / 'include'}",
                   f"-L{casadi_dir}", "-lfatrop", "-lblasfeo", f"-Wl,-rpath,{casadi_dir}",
                   "-o", str(out)]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0 or not out.exists():
                raise RuntimeError(f"compiling the MPC solver failed: {proc.stderr[-500:]}")
            os.replace(out, lib)  # atomic: another process sees the whole library or none
    return ca.external(name, str(lib)), str(lib)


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
        directory.mkdir(parents=True, exist_ok=True)
        S = ca.nlpsol("mpc_nlp", "ipopt", ocp.nlp, {"expand": False, "print_time": False})
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                S.generate_dependencies("mpc_nlp_generated.c")
            finally:
                os.chdir(cwd)
            src = Path(tmp) / "mpc_nlp_generated.c"
            out = Path(tmp) / "lib.so"
            cmd = [compiler, *flags, "-fPIC", "-shared", str(src), "-o", str(out)]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0 or not out.exists():
                raise RuntimeError(f"compiling the MPC's NLP functions failed: "
                                   f"{proc.stderr[-500:]}")
            os.replace(out, lib)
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


# ---------------------------------------------------------------------- the hold law
@dataclass(frozen=True)
class HoldLaw:
    """The linear law that holds the target once a plan has arrived (``docs/mpc.md``,
    "Hold"): ``y_c = -K (x - x_eq)`` on the OCP state without the surge speed, from the
    discrete LQR of the model linearised at straight running on the target, sampled with the
    input target held over a sample (the actuator in its linear range: the lag alone)."""

    K: np.ndarray
    index: tuple[int, ...]
    x_eq: np.ndarray
    poles: np.ndarray

    def command(self, x: np.ndarray) -> float:
        """The input target (input units) at the OCP state ``x`` (``e`` in place of psi)."""
        d = np.asarray(x, dtype=float)[list(self.index)] - self.x_eq[list(self.index)]
        return float(-self.K @ d)


def hold_law(spec: PlantSpec, h: float, x_eq: np.ndarray,
             scales: dict[str, float] | None = None) -> HoldLaw:
    """The :class:`HoldLaw` of ``spec`` at the equilibrium ``x_eq`` (OCP state), sampled at
    ``h``. Bryson weights: the largest wanted heading error, rate, sway, input and input target
    (``scales``, rad, rad/s, m/s, input units); the Riccati equation iterated to convergence."""
    n, nx = spec.n, spec.nx
    sc = {"e": math.radians(0.05), "r": math.radians(0.2), "v": 0.01, "surge": math.inf,
          "y": 0.1 * (spec.hi - spec.lo), "u": 0.1 * (spec.hi - spec.lo)}
    sc.update(scales or {})
    x = ca.SX.sym("x", nx)
    yc = ca.SX.sym("yc")
    m = 20
    hh = h / m

    def f(xx: Any) -> Any:
        if not spec.input_state:
            return spec.rhs(xx, yc)
        if spec.lag > 0.0:
            yd = (yc - xx[n]) / spec.lag
        else:  # a pure rate limiter in its linear range: the input reaches yc within h
            yd = (yc - x[n]) / h
        return ca.vertcat(spec.rhs(xx[:n], xx[n]), yd)

    xx = x
    for _ in range(m):
        k1 = f(xx)
        k2 = f(xx + 0.5 * hh * k1)
        k3 = f(xx + 0.5 * hh * k2)
        k4 = f(xx + hh * k3)
        xx = xx + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if not spec.input_state:
        xx = xx[:n]
    F = ca.Function("hold_map", [x, yc], [ca.jacobian(xx, x), ca.jacobian(xx, yc)])
    A, B = (np.asarray(v, dtype=float) for v in F(x_eq[:nx] if spec.input_state else
                                                 x_eq[:n], 0.0))
    names = list(spec.names) + (["y"] if spec.input_state else [])
    idx = tuple(i for i, nm in enumerate(names) if nm != "surge")
    A = A[np.ix_(idx, idx)]
    B = B[list(idx), :]
    Q = np.diag([1.0 / sc[names[i]] ** 2 for i in idx])
    R = np.array([[1.0 / sc["u"] ** 2]])
    P = Q.copy()
    for _ in range(20000):
        S = R + B.T @ P @ B
        Kt = np.linalg.solve(S, B.T @ P @ A)
        Pn = A.T @ P @ (A - B @ Kt) + Q
        if np.max(np.abs(Pn - P)) <= 1e-12 * max(1.0, np.max(np.abs(P))):
            P = Pn
            break
        P = 0.5 * (Pn + Pn.T)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A).reshape(-1)
    poles = np.linalg.eigvals(A - B @ K[None, :])
    return HoldLaw(K, idx, np.asarray(x_eq, dtype=float), poles)
