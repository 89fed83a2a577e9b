"""Vehicles tot's model cannot represent: the truths the coupled fit, the autopilot and the MPC
are tested against (``docs/identification.md``, "Truths tot did not write its model for").

tot's coupled model (``tot_vehicle.dynamics``) has a linear rudder, quadratic cross-flow terms
``v|v|`` and ``r|r|`` of their own, linear damping per unit speed and a constant trim thrust.
An :class:`ExternalVehicle` starts from a :class:`tot_vehicle.Vehicle`'s masses and
coefficients and adds what that form lacks, each optional:

- a fin that **stalls**: the rudder's force and moment follow ``delta_s tanh(delta/delta_s)``
  instead of ``delta``;
- **cubic yaw damping** ``N_rrr r^3``;
- a propeller that **loses thrust in a turn**: ``X_prop (1 - k_p r^2)``;
- **cross-flow drag integrated over the hull** (strip theory) instead of the separate
  ``v|v|``, ``r|r|`` terms: ``Y = -rho/2 int C_d D(x) w|w| dx``,
  ``N = -rho/2 int x C_d D(x) w|w| dx`` with the local lateral velocity ``w = v + x r``
  (Gauss-Legendre over the hull), which couples ``v`` and ``r`` in a way no sum of
  ``v|v|`` and ``r|r|`` does;
- its own trim speed, and a fin with a lag and the opposite sign.

Each is a plant of ``tot_control``'s protocol (logs, closed loops) and has its own exact
minimum-time turn (:func:`min_time_turn`): direct collocation on its own equations to find the
structure, then the phase durations refined by shooting with CVODES, verified by DOP853 of the
same equations (scipy). Nothing here is used by the library: benchmarks and tests only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from tot_vehicle import Vehicle

__all__ = ["ExternalVehicle", "TRUTHS", "TurnOptimum", "autopilot_on_truth", "fitted_vehicle",
           "fitted_yaw_model", "min_time_turn", "truth"]

_GAUSS = np.polynomial.legendre.leggauss(8)


def _is_sym(x: Any) -> bool:
    return isinstance(x, ca.SX | ca.MX | ca.DM)


@dataclass(frozen=True)
class ExternalVehicle:
    """A coupled vehicle with terms outside tot's model (module docstring); the plant protocol
    of ``tot_control`` (state ``(surge, v, r, psi, x, y, delta)``, the command in, its sign and
    lag applied by the fin).

    Parameters
    ----------
    name : str
        A label.
    base : tot_vehicle.Vehicle
        Masses, added masses and every coefficient not replaced below.
    speed : float
        The trim speed (m/s): the thrust is ``-X_uu speed^2`` in straight running.
    delta_max : float
        Rudder travel (rad).
    fin_sign : int
        The rudder angle is ``fin_sign`` times the command.
    fin_lag : float
        The fin's first-order lag (s, ``> 0``).
    stall : float or None
        ``delta_s`` (rad) of the stalling fin, None for a linear fin.
    N_rrr : float
        Cubic yaw damping (kg m^2 s).
    thrust_loss : float
        ``k_p`` (s^2): the thrust is ``X_prop (1 - k_p r^2)``.
    hull : tuple of float or None
        ``(x_tail, x_nose, D, C_d, rho)`` of the strip-theory cross-flow drag (m, m, m, -,
        kg/m^3), replacing ``Y_vv, Y_rr, N_vv, N_rr``; None keeps them.
    """

    name: str
    base: Vehicle
    speed: float
    delta_max: float
    fin_sign: int = -1
    fin_lag: float = 0.1
    stall: float | None = None
    N_rrr: float = 0.0
    thrust_loss: float = 0.0
    hull: tuple[float, float, float, float, float] | None = None
    state_names: tuple[str, ...] = field(default=("surge", "v", "r", "psi", "x", "y", "delta"),
                                         init=False)
    input_kind: str = field(default="rudder", init=False)

    # ------------------------------------------------------------------ the equations
    def accelerations(self, u: Any, v: Any, r: Any, delta: Any,
                      absf: Any = abs) -> tuple[Any, Any, Any]:
        """``(u', v', r')`` (m/s^2, m/s^2, rad/s^2), any backend; ``absf`` the |.| (smoothed
        for collocation)."""
        c = self.base
        sym = _is_sym(u) or _is_sym(delta) or _is_sym(v)
        tanh = ca.tanh if sym else np.tanh
        m = c.m
        X_prop = -c.X_uu * self.speed * self.speed
        X = (c.X_uu * u * absf(u) + (m + c.X_vr) * v * r + (c.X_rr + m * c.x_g) * r * r
             + X_prop * (1.0 - self.thrust_loss * r * r))
        d_eff = delta if self.stall is None else self.stall * tanh(delta / self.stall)
        Y = c.Y_uv * u * v + (c.Y_ur - m) * u * r + c.Y_uud * u * u * d_eff
        N = (c.N_uv * u * v + (c.N_ur - m * c.x_g) * u * r + c.N_uud * u * u * d_eff
             + self.N_rrr * r * r * r)
        if self.hull is None:
            Y = Y + c.Y_vv * v * absf(v) + c.Y_rr * r * absf(r)
            N = N + c.N_vv * v * absf(v) + c.N_rr * r * absf(r)
        else:
            xt, xn, Dh, Cd, rho = self.hull
            k = -0.5 * rho * Cd * Dh * 0.5 * (xn - xt)
            for xi, wi in zip(*_GAUSS, strict=True):
                x = 0.5 * (xn - xt) * xi + 0.5 * (xn + xt)
                w = v + x * r
                Y = Y + k * wi * w * absf(w)
                N = N + k * wi * x * w * absf(w)
        m11, m12 = m - c.Y_vdot, m * c.x_g - c.Y_rdot
        m21, m22 = m * c.x_g - c.N_vdot, c.Iz - c.N_rdot
        det = m11 * m22 - m12 * m21
        return X / (m - c.X_udot), (m22 * Y - m12 * N) / det, (m11 * N - m21 * Y) / det

    def rhs(self, z: Any, command: Any, absf: Any = abs) -> list[Any]:
        """``(u, v, r, psi, delta)'`` under the command (the fin's sign and lag)."""
        u, v, r, _psi, d = (z[i] for i in range(5))
        ud, vd, rd = self.accelerations(u, v, r, d, absf)
        return [ud, vd, rd, r, (self.fin_sign * command - d) / self.fin_lag]

    # ------------------------------------------------------------------ plant protocol
    @property
    def u_max(self) -> float:
        return self.delta_max

    @property
    def u_min(self) -> float:
        return -self.delta_max

    def initial_state(self, psi0: float, r0: float) -> list[float]:
        """Straight running at the trim speed (``r0`` as given), the fin at 0."""
        return [self.speed, 0.0, float(r0), float(psi0), 0.0, 0.0, 0.0]

    def outputs(self, x: Any) -> tuple[Any, Any]:
        return x[3], x[2]

    def derivative(self, t: Any, x: Any, u: Any) -> list[Any]:
        cos = ca.cos if _is_sym(x[3]) else np.cos
        sin = ca.sin if _is_sym(x[3]) else np.sin
        sv, vv, psi = x[0], x[1], x[3]
        d = self.rhs([x[0], x[1], x[2], x[3], x[6]], u)
        return [d[0], d[1], d[2], d[3], sv * cos(psi) - vv * sin(psi),
                sv * sin(psi) + vv * cos(psi), d[4]]

    def with_(self, **changes: Any) -> ExternalVehicle:
        return replace(self, **changes)


# ---------------------------------------------------------------------------------- presets
def _stalling_remus() -> ExternalVehicle:
    """REMUS 100 (Prestero) at 1.30 m/s with a stalling fin (``delta_s`` 25 deg: at its 15 deg
    travel the fin gives 11 % less than a linear one), cubic yaw damping, a propeller that
    loses 2 % of its thrust per 0.1 rad/s^2 of yaw rate squared, a 0.1 s fin lag and the
    opposite rudder sign."""
    return ExternalVehicle(name="stalling_remus", base=Vehicle.preset("remus100_prestero"),
                           speed=1.30, delta_max=math.radians(15.0), fin_sign=-1, fin_lag=0.1,
                           stall=math.radians(25.0), N_rrr=-20.0, thrust_loss=2.0)


def _crossflow_nps() -> ExternalVehicle:
    """NPS AUV II (Healey) at 1.8 m/s with its cross-flow drag integrated over a 5.3 m hull
    (strip theory: couples sway and yaw), a 0.05 s fin lag and the opposite rudder sign."""
    base = Vehicle.preset("npsauv_healey")
    return ExternalVehicle(name="crossflow_nps", base=base, speed=1.8,
                           delta_max=base.delta_max, fin_sign=-1, fin_lag=0.05,
                           hull=(-2.65, 2.65, 0.55, 0.6, 1000.0))


TRUTHS = {"stalling_remus": _stalling_remus, "crossflow_nps": _crossflow_nps}
"""The truths by name, each with the tot preset it is fitted from (``prior``)."""
PRIORS = {"stalling_remus": "remus100_prestero", "crossflow_nps": "npsauv_healey"}


def truth(name: str) -> ExternalVehicle:
    """A truth by name (:data:`TRUTHS`)."""
    return TRUTHS[name]()


# ---------------------------------------------------------------------------------- T*
@dataclass(frozen=True)
class TurnOptimum:
    """The truth's own minimum-time turn ending straight (``r = v = 0``, fin at 0).

    Attributes
    ----------
    duration : float
        ``T*`` (s).
    schedule : list of (float, float)
        ``(duration, command)`` of each phase (s, rad).
    success : bool
        The refinement converged, DOP853 of the truth's equations lands on the target (heading
        within 1e-6 rad, rate 1e-6 rad/s, sway 1e-6 m/s, fin 1e-6 rad) and ``T*`` is not
        above the collocation's.
    message : str
        What was checked.
    collocation_duration : float
        The discovery's ``T`` (s).
    """

    duration: float
    schedule: list[tuple[float, float]]
    success: bool
    message: str
    collocation_duration: float


def _collocate(v: ExternalVehicle, psi3: float, N: int, T0: float, guess: np.ndarray
               ) -> tuple[float, np.ndarray]:
    """Radau collocation (degree 3) with free final time, piecewise-constant command."""
    tau = np.append(0.0, ca.collocation_points(3, "radau"))
    C = np.zeros((4, 4))
    Dend = np.zeros(4)
    for j in range(4):
        p = np.poly1d([1.0])
        for k in range(4):
            if k != j:
                p *= np.poly1d([1.0, -tau[k]]) / (tau[j] - tau[k])
        Dend[j] = p(1.0)
        dp = np.polyder(p)
        for k in range(4):
            C[j, k] = dp(tau[k])
    eps = 1e-4

    def absf(z: Any) -> Any:
        return ca.sqrt(z * z + eps * eps)

    T = ca.MX.sym("T")
    Xs = ca.MX.sym("X", 5, N * 3 + N + 1)
    U = ca.MX.sym("U", N)
    z = ca.SX.sym("z", 5)
    cc = ca.SX.sym("c")
    f = ca.Function("f", [z, cc], [ca.vertcat(*v.rhs(z, cc, absf))])
    g = []
    h = T / N
    col = 0
    for k in range(N):
        xk = Xs[:, col]
        xs = [xk] + [Xs[:, col + 1 + j] for j in range(3)]
        for j in range(1, 4):
            xp = sum(C[r_, j] * xs[r_] for r_ in range(4))
            g.append(xp - h * f(xs[j], U[k]))
        xend = xs[3]              # Radau: the last point is the interval's end
        col += 4
        g.append(Xs[:, col] - xend)
    x0 = np.array([v.speed, 0.0, 0.0, 0.0, 0.0])
    XN = Xs[:, -1]
    g.append(Xs[:, 0] - x0)
    g.append(ca.vertcat(XN[3] - psi3, XN[2], XN[1], XN[4]))
    w = ca.vertcat(T, ca.vec(Xs), U)
    nlp = {"x": w, "f": T, "g": ca.vertcat(*g)}
    S = ca.nlpsol("truth_collocation", "ipopt", nlp,
                  {"ipopt": {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-10},
                   "print_time": False})
    nX = Xs.numel()
    lbw = np.concatenate([[0.1 * T0], np.full(nX, -np.inf), np.full(N, -v.delta_max)])
    ubw = np.concatenate([[10.0 * T0], np.full(nX, np.inf), np.full(N, v.delta_max)])
    w0 = np.concatenate([[T0], guess.ravel(order="F"), np.zeros(N)])
    sol = S(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    wopt = np.asarray(sol["x"]).ravel()
    return float(wopt[0]), wopt[1 + nX:]


def _phase_integrator(v: ExternalVehicle) -> ca.Function:
    z = ca.SX.sym("z", 5)
    p = ca.SX.sym("p", 2)   # command, duration
    ode = p[1] * ca.vertcat(*v.rhs(z, p[0]))
    return ca.integrator("truth_phase", "cvodes", {"x": z, "p": p, "ode": ode}, 0.0, 1.0,
                         {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 100000})


def _dop853_end(v: ExternalVehicle, schedule: list[tuple[float, float]]) -> np.ndarray:
    from scipy.integrate import solve_ivp

    z = np.array([v.speed, 0.0, 0.0, 0.0, 0.0])
    for dur, cmd in schedule:
        if dur <= 0.0:
            continue
        z = solve_ivp(lambda _t, s, c=cmd: v.rhs(s, c), (0.0, dur), z, method="DOP853",
                      rtol=1e-12, atol=1e-13).y[:, -1]
    return z


def min_time_turn(v: ExternalVehicle, psi3: float, N: int = 60) -> TurnOptimum:
    """The truth's minimum-time turn to ``psi3`` (rad, > 0) ending straight, from straight
    running at its trim speed (module docstring)."""
    # a guess: full rudder to 70 % of the turn's time, then full opposite
    sim_cmd = math.copysign(v.delta_max, psi3) * v.fin_sign * -math.copysign(1.0, v.base.N_uud)
    integ = _phase_integrator(v)
    z = np.array([v.speed, 0.0, 0.0, 0.0, 0.0])
    probe = np.asarray(integ(x0=z, p=[sim_cmd, 20.0])["xf"]).ravel()
    r_ss = abs(probe[2]) or 0.1
    T0 = abs(psi3) / r_ss + 2.0
    n_pts = N * 4 + 1
    ts = np.linspace(0.0, T0, n_pts)
    guess = np.empty((5, n_pts))
    zz = z.copy()
    for i, t in enumerate(ts):
        guess[:, i] = zz
        if i + 1 < n_pts:
            cmd = sim_cmd if t < 0.7 * T0 else -sim_cmd
            zz = np.asarray(integ(x0=zz, p=[cmd, ts[i + 1] - t])["xf"]).ravel()
    T_col, U = _collocate(v, psi3, N, T0, guess)
    # structure: runs of commands near the bounds; an interior interval holds a switch
    sgn = np.sign(U)
    phases: list[list[float]] = []
    for k in range(N):
        s_k = sgn[k] if abs(U[k]) > 0.9 * v.delta_max else 0.0
        dur = T_col / N
        if s_k == 0.0:        # split the interval between its neighbours
            if phases:
                phases[-1][1] += 0.5 * dur
                dur *= 0.5
            s_k = sgn[k] if sgn[k] != 0 else 1.0
        if phases and phases[-1][0] == s_k:
            phases[-1][1] += dur
        else:
            phases.append([s_k, dur])
    signs = [p[0] for p in phases]
    d0 = np.array([p[1] for p in phases])
    # refinement: durations >= 0 minimising their sum, landing straight
    dsym = ca.MX.sym("d", len(phases))
    x = ca.MX(np.array([v.speed, 0.0, 0.0, 0.0, 0.0]))
    for i, s_i in enumerate(signs):
        x = integ(x0=x, p=ca.vertcat(s_i * v.delta_max, dsym[i]))["xf"]
    g = ca.vertcat(x[3] - psi3, x[2], x[1], x[4])
    R = ca.nlpsol("truth_refine", "ipopt", {"x": dsym, "f": ca.sum1(dsym), "g": g},
                  {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12,
                             "hessian_approximation": "limited-memory", "max_iter": 500},
                   "print_time": False})
    sol = R(x0=d0, lbx=0.0, ubx=np.inf, lbg=0.0, ubg=0.0)
    status = R.stats()["return_status"]
    d = np.asarray(sol["x"]).ravel()
    schedule = [(float(di), float(s_i * v.delta_max)) for di, s_i in zip(d, signs, strict=True)
                if di > 0.0]
    end = _dop853_end(v, schedule)
    T = float(np.sum(d))
    errs = (abs(end[3] - psi3), abs(end[2]), abs(end[1]), abs(end[4]))
    ok = (status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
          and max(errs) < 1e-6 and T <= T_col * (1.0 + 1e-6))
    msg = (f"collocation N={N}: T = {T_col:.6g} s; refined by shooting ({status}): "
           f"T* = {T:.6g} s, {len(schedule)} phases; DOP853 of the truth's equations ends "
           f"{errs[0]:.2g} rad, {errs[1]:.2g} rad/s, {errs[2]:.2g} m/s, fin {errs[3]:.2g} rad "
           "from straight on the target")
    return TurnOptimum(duration=T, schedule=schedule, success=ok, message=msg,
                       collocation_duration=T_col)


# ---------------------------------------------------------------------------------- the fits
def fitted_yaw_model(v: ExternalVehicle, *, log_s: float = 80.0, seed: int = 1) -> Any:
    """What a user fits of a vehicle tot did not write for the autopilot: one command-only
    20/20 zig-zag log of ``v`` (``log_s`` s at 50 Hz, 0.05 deg and 0.1 deg/s noise, ``seed``),
    ``tot_identify.fit_yaw_model`` (its model's actuator: the sign and the lag). Returns the
    fit (``.model``, ``.success``, ``.message``, ``.input_sign``)."""
    from tot_identify import ZigZag, fit_yaw_model, synthesize_log

    d = math.radians
    log = synthesize_log(v, ZigZag(v.delta_max, d(20.0)), log_s, rate=50.0, seed=seed,
                         noise_psi=d(0.05), noise_r=d(0.1), name=f"{v.name} zig-zag")
    return fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=v.delta_max, u_min=-v.delta_max,
                         name=f"{v.name} identified")


VEHICLE_LOG_S = {"stalling_remus": 80.0, "crossflow_nps": 100.0}
"""The length of each truth's logs for :func:`fitted_vehicle` (s)."""


def fitted_vehicle(name: str) -> Any:
    """What a user fits of a truth for the MPC: ``tot_identify.fit_vehicle`` from one 20/20
    zig-zag and one 90 deg turn log of :func:`truth` ``(name)`` (:data:`VEHICLE_LOG_S` s each
    at 50 Hz; noise 0.05 deg, 0.1 deg/s, 2 mm/s sway, 1 mm/s surge; seeds 1 and 2), the
    shipped preset :data:`PRIORS` ``[name]`` as the prior. Returns the fit (``.model``: a
    ``tot_vehicle.Vehicle`` with its fitted actuator, ``.success``, ``.message``)."""
    from tot_identify import Turn, ZigZag, fit_vehicle, synthesize_log

    v = truth(name)
    d = math.radians
    t_log = VEHICLE_LOG_S[name]
    noise = {"noise_psi": d(0.05), "noise_r": d(0.1), "noise_v": 0.002, "noise_surge": 0.001}
    logs = [synthesize_log(v, ZigZag(v.delta_max, d(20)), t_log, rate=50, seed=1,
                           name="zigzag", **noise),
            synthesize_log(v, Turn(d(90), v.delta_max), t_log, rate=50, seed=2,
                           name="turn", **noise)]
    return fit_vehicle(logs, Vehicle.preset(PRIORS[name]))


# ---------------------------------------------------------------------------------- autopilot
def autopilot_on_truth(name: str, turns_deg: tuple[float, ...] = (45.0, 90.0, 180.0),
                       *, log_s: float = 80.0, seed: int = 1) -> tuple[Any, list[dict[str, Any]]]:
    """The chain a user runs on a vehicle tot did not write: :func:`fitted_yaw_model` (one
    command-only zig-zag log, ``tot_identify.fit_yaw_model``),
    ``tot_control.TimeOptimalAutopilot`` on the fitted model at 20 ms, flown on the truth
    itself; per turn the settling time (0.05 deg and 0.05 deg/s, kept to the end of
    ``T* + 25 s``) over the truth's own ``T*`` (:func:`min_time_turn`), the overshoot (deg) and
    the rudder's variation in the hold (deg/s). Returns ``(fit, rows)``."""
    from tot_control import TimeOptimalAutopilot, simulate

    from .autopilot_matrix import settling_time

    v = truth(name)
    d = math.radians
    fit = fitted_yaw_model(v, log_s=log_s, seed=seed)
    rows = []
    for deg in turns_deg:
        psi3 = d(deg)
        opt = min_time_turn(v, psi3)
        ap = TimeOptimalAutopilot(fit.model, sample_time=0.02)
        res = simulate(v, ap, psi3, opt.duration + 25.0, dt=0.002, controller_dt=0.02,
                       band=d(0.5), metric_window=None)
        settle = settling_time(res.t, res.psi, res.r, psi3)
        arr = res.metrics.arrival_time
        rudder = res.x[:, res.state_names.index("delta")]
        if math.isfinite(arr):
            sel = res.t >= arr
            hold = math.degrees(float(np.sum(np.abs(np.diff(rudder[sel]))))
                                / max(float(res.t[-1] - arr), 1e-9))
        else:
            hold = math.nan
        rows.append({"truth": name, "turn_deg": deg, "t_star_s": opt.duration,
                     "t_star_verified": opt.success, "settling_s": settle,
                     "settling_ratio": settle / opt.duration,
                     "overshoot_deg": math.degrees(res.metrics.overshoot),
                     "hold_rudder_deg_s": hold})
    return fit, rows


if __name__ == "__main__":  # python -m benchmarks.truths: the autopilot on each truth
    for nm in TRUTHS:
        f, rs = autopilot_on_truth(nm)
        print(f"{nm}: fit success {f.success}, actuator {f.model.actuator.describe()}")
        for r in rs:
            print(f"  {r['turn_deg']:g} deg: T* {r['t_star_s']:.3f} s "
                  f"(verified {r['t_star_verified']}), settling {r['settling_ratio']:.3f} T*, "
                  f"overshoot {r['overshoot_deg']:.3f} deg, hold rudder variation "
                  f"{r['hold_rudder_deg_s']:.3f} deg/s")
