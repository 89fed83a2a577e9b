"""The minimum-time turn of the coupled surge-sway-yaw vehicle (``docs/vehicle.md``).

Problem: from straight running at ``U0`` (or any given state) reach the heading ``psi3`` with
``r = 0`` (``terminal="heading"``) and also ``v = 0`` (``terminal="straight"``; with a rudder
state also ``delta = 0``, so that the vehicle then runs straight), in minimum time, with
``|delta| <= delta_max`` and, when set, the rudder rate limit ``|delta'| <= delta_rate_max``
and the fin lag ``delta' = (c - delta)/T_delta`` (command ``|c| <= delta_max``).

The structure of the optimum is **not assumed** (it is not the paper's one-switch profile):

1. *Discovery*: single-phase direct collocation (Radau IIA, degree 3, ``intervals`` uniform
   intervals, free final time; controls piecewise constant: the rudder, the rudder rate or the
   command; ``|.|`` smoothed as ``sqrt(z^2 + eps^2)``). The control of each interval is
   classified as on a bound (``"bang+"``, ``"ramp-"``, ``"hold+"``, ``"lag-"``, ...) or
   interior (an interval holding a switch); that gives the phase sequence and guessed
   durations.
2. *Refinement*: multiple shooting on the phase durations with the control fixed on each phase
   (CVODES, tolerances 1e-12, with its sensitivities), minimising their sum with Ipopt subject
   to the terminal conditions and the actuator's junction conditions. Phases that collapse to
   zero are dropped and the problem re-solved. The arrival time is then exact to the
   integrator's tolerance, not to a mesh.
3. *Verification*: an independent re-integration (:func:`tot_vehicle.simulate`) of the
   refined rudder schedule gives :attr:`~ManoeuvreResult.defect`, relative to the turn's own
   scale; Pontryagin's conditions are checked on the refined solution (costates from the
   variational equations, multipliers from the switching conditions; the switching function
   must change sign at each switch and nowhere else, ``H = 0`` along the trajectory); and the
   refined ``T*`` must not exceed the collocation's ``T``.

Phase kinds: ``bang+/-`` rudder at ``+-delta_max`` (no rudder state); ``ramp+/-`` rudder rate
at ``+-delta_rate_max``; ``hold+/-`` rudder held at ``+-delta_max`` by a rate-limited actuator;
``lag+/-`` fin lag towards the command ``+-delta_max`` (with a rate limit as well, only while
the lag rate stays within it).

NLPs are built once per actuator kind, terminal condition and structure (module cache) with
the vehicle's coefficients, the initial state, the target and the actuator numbers as NLP
parameters: a new ``psi3``, initial state or vehicle re-solves without rebuilding. Pass the
previous result as ``guess`` to skip the discovery (warm re-solve); if the warm solution fails
verification the full discovery runs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from tot_closedform.errors import InvalidParameterError, UnreachableStateError, check_finite
from tot_vehicle.dynamics import PARAMETER_NAMES, body_accelerations, coefficients_from_vector
from tot_vehicle.model import Vehicle, VehicleState
from tot_vehicle.simulate import Simulation, simulate, state_vector

from ._common import collocation_coefficients, ipopt_converged, validate_ipopt_options
from .result import ManoeuvreResult

__all__ = ["T_DELTA_MIN", "CoupledTurnResult", "TurnPhase", "clear_coupled_cache",
           "solve_min_time_turn"]

_NC = len(PARAMETER_NAMES)  # 22 coefficients
# parameter vector: coefficients, z0 = (u, v, r, psi0, delta0), psi3, delta_max, R, T_delta, eps
_I_Z0 = _NC
_I_PSI3 = _NC + 5
_I_DMAX = _NC + 6
_I_R = _NC + 7
_I_TD = _NC + 8
_I_EPS = _NC + 9
_NPAR = _NC + 10

#: Ipopt options of the discovery collocation and the refinement (the caller's override them).
IPOPT_COUPLED: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                 "acceptable_tol": 1e-8, "max_iter": 1000,
                                 "mu_strategy": "monotone", "mumps_mem_percent": 200}
IPOPT_REFINE: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                "constr_viol_tol": 1e-12, "acceptable_tol": 1e-8,
                                "acceptable_constr_viol_tol": 1e-10, "max_iter": 150,
                                "mu_strategy": "adaptive", "mumps_mem_percent": 200,
                                "hessian_approximation": "limited-memory"}
_SMOOTH_EPS = 1e-4
_DEFECT_TOL = 1e-7
_DEFECT_TOL_COLLOCATION = 1e-2
_COLLOCATION_SLACK = 1e-9  # the refined T* may exceed the collocation's T by this (relative)
_NEWTON_FLOOR = 1e-10  # conditions met to this (rad, rad/s, m/s): the integrator's noise ~5e-11


class TurnPhase(NamedTuple):
    """One phase of a coupled minimum-time turn, control fixed (``docs/vehicle.md``).

    ``kind``: ``"bang+"``, ``"bang-"``, ``"ramp+"``, ``"ramp-"``, ``"hold+"``, ``"hold-"``,
    ``"lag+"``, ``"lag-"``; ``command``: the rudder command in force (rad); ``delta_start``,
    ``delta_end``: the rudder angle (rad); rates in rad/s, headings in rad, sway in m/s, times
    in s from the start. ``duration`` is stored exactly; ``t_end`` is derived."""

    kind: str
    t_start: float
    duration: float
    command: float
    delta_start: float
    delta_end: float
    r_start: float
    r_end: float
    psi_start: float
    psi_end: float
    v_start: float
    v_end: float

    @property
    def t_end(self) -> float:
        """``t_start + duration`` (s)."""
        return self.t_start + self.duration


@dataclass(frozen=True, eq=False, kw_only=True)
class CoupledTurnResult(ManoeuvreResult):
    """A minimum-time turn of the coupled vehicle (:func:`solve_min_time_turn`).

    The fields of :class:`~tot_numeric.ManoeuvreResult` (``phases`` are :class:`TurnPhase`,
    ``structure`` their kinds), plus:

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle, with the actuator used.
    psi0, psi3 : float
        Start and target heading (rad).
    terminal : {"straight", "heading"}
    t, surge, v, r, psi, x, y, delta : ndarray
        The independent re-integration of the returned rudder schedule on its recording grid
        (s, m/s, m/s, rad/s, rad, m, m, rad).
    collocation_duration : float
        The discovery collocation's ``T`` (s), ``nan`` when it was not run (warm re-solve).
    simulation : Simulation
        The re-integration; :meth:`at` evaluates it exactly.
    """

    vehicle: Vehicle
    psi0: float
    psi3: float
    terminal: str
    t: np.ndarray
    surge: np.ndarray
    v: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    x: np.ndarray
    y: np.ndarray
    delta: np.ndarray
    collocation_duration: float = float("nan")
    simulation: Simulation | None = field(default=None, repr=False)

    def at(self, t: Any) -> VehicleState:
        """State at time(s) ``t`` (s from the start), vectorised and exact (CVODES
        re-integration of the rudder schedule); held at the end state after ``duration`` and at
        the initial state before 0."""
        if self.simulation is None:
            raise InvalidParameterError("result", self.status, "a result with a trajectory",
                                        f"this one has none: {self.message[:300]}")
        tt = np.clip(np.asarray(t, dtype=float), 0.0, self.simulation.t_end)
        return self.simulation.at(tt)

    @property
    def rudder_schedule(self) -> list[tuple[float, float]]:
        """``[(duration, command), ...]`` of the phases: pass it to
        ``vehicle.simulate(schedule, ...)`` to replay the turn."""
        return [(p.duration, p.command) for p in self.phases]


# ============================================================================== the request
T_DELTA_MIN = 1e-3
"""The shortest fin lag (s) :func:`solve_min_time_turn` accepts (``docs/vehicle.md``)."""


class _Request(NamedTuple):
    vehicle: Vehicle
    kind: str  # "none", "rate", "lag", "ratelag"
    terminal: str
    z0: np.ndarray  # u, v, r, psi0, delta0
    psi3: float
    dmax: float
    R: float | None
    Td: float | None
    sim_vehicle: Vehicle  # with the actuator of the problem

    def params(self, eps: float = _SMOOTH_EPS) -> np.ndarray:
        return np.concatenate([self.vehicle.parameter_vector(), self.z0,
                               [self.psi3, self.dmax, self.R or 1.0, self.Td or 1.0, eps]])

    @property
    def dpsi(self) -> float:
        return self.psi3 - self.z0[3]

    @property
    def turn_sign(self) -> float:
        return 1.0 if self.dpsi >= 0.0 else -1.0


def _actuator_kind(R: float | None, Td: float | None) -> str:
    if R is None and Td is None:
        return "none"
    if Td is None:
        return "rate"
    return "lag" if R is None else "ratelag"


def _validate(vehicle: Any, psi3: Any, x0: Any, terminal: Any, delta_rate_max: Any,
              T_delta: Any) -> _Request:
    if not isinstance(vehicle, Vehicle):
        raise InvalidParameterError("vehicle", vehicle, "a tot_vehicle.Vehicle")
    if terminal not in ("straight", "heading"):
        raise InvalidParameterError("terminal", terminal, "'straight' or 'heading'")
    psi3 = check_finite("psi3", psi3)
    R = vehicle.delta_rate_max if delta_rate_max is None else delta_rate_max
    if R is not None:
        R = check_finite("delta_rate_max", R)
        if not R > 0.0:
            raise InvalidParameterError("delta_rate_max", R, "None or > 0 rad/s")
        R = None if math.isinf(R) else R
    Td = vehicle.T_delta if T_delta is None else T_delta
    if Td is not None:
        Td = check_finite("T_delta", Td)
        if not Td >= T_DELTA_MIN:
            raise InvalidParameterError(
                "T_delta", Td, f"None or >= {T_DELTA_MIN:g} s",
                "a shorter fin lag is stiffer than the discovery and the refinement resolve "
                "(measured on REMUS: 0.01 s verifies, 0.003 s does not read, 1e-6 s does not "
                "finish); the turn without a lag differs from it by about T_delta: solve "
                "vehicle.replace(T_delta=None)")
    kind = _actuator_kind(R, Td)
    simv = vehicle.replace(delta_rate_max=R, T_delta=Td)
    z = state_vector(simv, x0)
    z0 = np.array([z[0], z[1], z[2], z[3], z[6] if kind != "none" else 0.0])
    dpsi = psi3 - z0[3]
    if abs(dpsi) > 2.0 * math.pi:
        raise InvalidParameterError("psi3", psi3, f"within 2 pi rad of psi0 = {float(z0[3])!r} "
                                    "(at most one full turn)")
    at_target = (abs(dpsi) <= 1e-12 and abs(z0[2]) <= 1e-12
                 and (terminal == "heading" or (abs(z0[1]) <= 1e-12
                                                and (kind == "none" or abs(z0[4]) <= 1e-12))))
    if at_target:
        raise InvalidParameterError("psi3", psi3, "a target the vehicle is not already at "
                                    f"(psi0 = {float(z0[3])!r}, r0 = {float(z0[2])!r}, "
                                    f"v0 = {float(z0[1])!r})")
    _check_reversible(vehicle)
    return _Request(vehicle, kind, terminal, z0, psi3, vehicle.delta_max, R, Td, simv)


_REVERSIBLE: dict[bytes, tuple[float, float]] = {}


def _check_reversible(vehicle: Vehicle) -> None:
    """A vehicle unstable in straight running settles, rudder at 0, into a turn of its own. If
    the full opposite rudder cannot reverse that turn (a simulation from it stays on the same
    side), the turn is a trap from which ``r = 0`` is unreachable and the problem is refused
    (UnreachableStateError), before any NLP is built."""
    key = vehicle.parameter_vector().tobytes() + np.float64(vehicle.delta_max).tobytes()
    rates = _REVERSIBLE.get(key)
    if rates is None:
        from tot_vehicle.card import settle_time

        plain = vehicle.replace(delta_rate_max=None, T_delta=None)
        rates = (0.0, 0.0)
        if not _stable_straight(plain):
            t_long = settle_time(plain)
            # rudder at 0 from a small yaw rate: the vehicle's own turn (to +r)
            own = plain.simulate(0.0, t_long, x0=(plain.U0, 0.0, 1e-3, 0.0),
                                 output_dt=t_long / 8).final
            if own.r > 1e-6:
                back = -math.copysign(plain.delta_max, plain.N_uud)  # the rudder towards -r
                f = plain.simulate(back, t_long, x0=(own.surge, own.v, own.r, 0.0),
                                   output_dt=t_long / 8).final
                rates = (own.r, f.r)
        _REVERSIBLE[key] = rates
    if rates[0] > 0.0 and rates[1] > 0.0:
        raise UnreachableStateError(
            "vehicle", vehicle.name or "vehicle", "a rudder that can reverse the vehicle's own "
            "turn", detail=f"with the rudder at 0 it settles into a turn at "
                           f"{math.degrees(rates[0]):.4g} deg/s, and the full opposite rudder "
                           f"cannot stop it (it settles at {math.degrees(rates[1]):.4g} deg/s "
                           "on the same side): r = 0 cannot be reached from that turn")


def _stable_straight(vehicle: Vehicle) -> bool:
    A = np.linalg.solve(vehicle.mass_matrix, vehicle.linear_sway_yaw())
    return bool(np.all(np.linalg.eigvals(A).real < 0.0))  # straight running at U0


# ============================================================================== dynamics
def _rhs(z: Any, delta: Any, ddelta: Any, cf: Any, absf: Any) -> Any:
    """``(u', v', r', psi'[, delta'])`` for the NLPs (5 entries when ``ddelta`` is given)."""
    ud, vd, rd = body_accelerations(z[0], z[1], z[2], delta, cf, absf)
    parts = [ud, vd, rd, z[2]]
    if ddelta is not None:
        parts.append(ddelta)
    return ca.vertcat(*parts)


_CACHE: dict[Any, Any] = {}


def clear_coupled_cache() -> None:
    """Forget every built NLP and integrator (the next solve builds them again)."""
    _CACHE.clear()
    _REVERSIBLE.clear()


def _shoot_integrator() -> ca.Function:
    """CVODES over a phase in scaled time: ``z = (u, v, r, psi, delta)``, parameters
    ``(coefficients, h, w, c, k)``, ``delta' = w + k (c - delta)``; exact ``|.|``: the
    :func:`_grid_integrator` with its one output at the phase's end."""
    return _grid_integrator(1)


def _variational(n_grid: int, tol: float = 1e-12) -> ca.Function:
    """CVODES of the state and its transition matrix ``Phi`` (``Phi' = A Phi``) on a grid of
    ``n_grid`` points of one phase (scaled time), parameters as :func:`_shoot_integrator`."""
    key = ("var", n_grid, tol)
    F = _CACHE.get(key)
    if F is None:
        z = ca.SX.sym("z", 5)
        P = ca.SX.sym("Phi", 5, 5)
        p = ca.SX.sym("p", _NC + 4)
        cf = coefficients_from_vector(p)
        h, w, c, k = p[_NC], p[_NC + 1], p[_NC + 2], p[_NC + 3]
        f = h * _rhs(z, z[4], w + k * (c - z[4]), cf, ca.fabs)
        A = ca.jacobian(f, z)
        ode = ca.vertcat(f, ca.vec(A @ P))
        opts = {"abstol": tol, "reltol": tol, "max_num_steps": 100000,
                "linear_multistep_method": "adams", "disable_internal_warnings": True}
        grid = np.linspace(0.0, 1.0, n_grid + 1)[1:]
        F = ca.integrator("tot_coupled_var", "cvodes",
                          {"x": ca.vertcat(z, ca.vec(P)), "p": p, "ode": ode}, 0.0, grid, opts)
        _CACHE[key] = F
    return F


def _grid_integrator(n_grid: int) -> ca.Function:
    """CVODES over a phase in scaled time (state and parameters as :func:`_shoot_integrator`)
    with ``n_grid`` equally spaced outputs over the phase."""
    key = ("grid", n_grid)
    F = _CACHE.get(key)
    if F is None:
        z = ca.SX.sym("z", 5)
        p = ca.SX.sym("p", _NC + 4)
        cf = coefficients_from_vector(p)
        h, w, c, k = p[_NC], p[_NC + 1], p[_NC + 2], p[_NC + 3]
        ode = h * _rhs(z, z[4], w + k * (c - z[4]), cf, ca.fabs)
        opts = {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 100000,
                "linear_multistep_method": "adams", "disable_internal_warnings": True}
        F = ca.integrator(f"tot_coupled_grid{n_grid}", "cvodes",
                          {"x": z, "p": p, "ode": ode}, 0.0,
                          np.linspace(0.0, 1.0, n_grid + 1)[1:], opts)
        _CACHE[key] = F
    return F


def _phase_rhs() -> ca.Function:
    """The unscaled right-hand side ``f(z, p)`` of a phase (``p`` as :func:`_shoot_integrator`
    with ``h`` ignored): ``dz_end/dT = f(z_end)`` for an autonomous phase."""
    F = _CACHE.get("phase_rhs")
    if F is None:
        z = ca.SX.sym("z", 5)
        p = ca.SX.sym("p", _NC + 4)
        cf = coefficients_from_vector(p)
        w, c, k = p[_NC + 1], p[_NC + 2], p[_NC + 3]
        F = ca.Function("tot_coupled_phase_rhs", [z, p],
                        [_rhs(z, z[4], w + k * (c - z[4]), cf, ca.fabs)])
        _CACHE["phase_rhs"] = F
    return F


def _pmp_functions() -> ca.Function:
    """``(f(z, control), g = df/dcontrol)`` of the 5-state model for the two PMP cases:
    the rudder as the control (no rudder state) and the lag command."""
    F = _CACHE.get("pmp")
    if F is None:
        z = ca.SX.sym("z", 5)
        d = ca.SX.sym("d")
        p = ca.SX.sym("p", _NC + 1)  # coefficients, 1/T_delta
        cf = coefficients_from_vector(p)
        f_none = _rhs(z, d, 0.0 * d, cf, ca.fabs)
        f_lag = _rhs(z, z[4], p[_NC] * (d - z[4]), cf, ca.fabs)
        F = ca.Function("tot_coupled_pmp", [z, d, p],
                        [f_none, ca.jacobian(f_none, d), f_lag, ca.jacobian(f_lag, d)])
        _CACHE["pmp"] = F
    return F


# ============================================================================== discovery
def _collocation_rhs(kind: str) -> ca.Function:
    """``f(z, control, p)`` of the collocation for an actuator kind, ``|.|`` smoothed as
    ``sqrt(q^2 + eps^2)``: the rudder (``"none"``, 4 states), the lag command, or the rudder
    rate (5 states)."""
    key = ("collrhs", kind)
    F = _CACHE.get(key)
    if F is None:
        nz = 4 if kind == "none" else 5
        z = ca.SX.sym("z", nz)
        c = ca.SX.sym("c")
        p = ca.SX.sym("p", _NPAR)
        cf = coefficients_from_vector(p)
        eps = p[_I_EPS]

        def absf(q: Any) -> Any:
            return ca.sqrt(q * q + eps * eps)

        if kind == "none":
            f = _rhs(z, c, None, cf, absf)
        elif kind == "lag":
            f = _rhs(z, z[4], (c - z[4]) / p[_I_TD], cf, absf)
        else:
            f = _rhs(z, z[4], c, cf, absf)
        F = ca.Function("tot_coupled_collrhs", [z, c, p], [f])
        _CACHE[key] = F
    return F


class _Collocation:
    """Single-phase Radau collocation with free final time for one actuator kind and terminal
    condition (built once; the request enters as parameters and bounds)."""

    def __init__(self, kind: str, terminal: str, N: int, degree: int,
                 ipopt: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        self.kind, self.terminal, self.N, self.d = kind, terminal, N, degree
        tau, C, D, _ = collocation_coefficients(degree, "radau")
        self.tau = tau
        d = degree
        p = ca.SX.sym("p", _NPAR)
        Td = p[_I_TD]
        nz = 4 if kind == "none" else 5
        self.nz = nz
        fz = _collocation_rhs(kind)
        T = ca.SX.sym("T")
        X = ca.SX.sym("X", nz, N * (d + 1))
        XN = ca.SX.sym("XN", nz)
        U = ca.SX.sym("U", N)
        h = 1.0 / N
        # all intervals at once: the columns of X grouped per interval, the next start node
        Xk = [X[:, m::d + 1] for m in range(d + 1)]  # each nz x N
        Xn = ca.horzcat(X[:, d + 1::d + 1], XN)
        g_col = []
        for m in range(1, d + 1):
            xp = sum(C[j, m] * Xk[j] for j in range(d + 1))
            f = fz.map(N)(Xk[m], U.T, ca.repmat(p, 1, N))
            g_col.append(xp - h * T * f)
        g_cont = Xn - sum(D[j] * Xk[j] for j in range(d + 1))
        # ordering per interval: collocation equations, then continuity
        blocks = [ca.vertcat(*[gc[:, k] for gc in g_col], g_cont[:, k]) for k in range(N)]
        g: list[Any] = [X[:, 0] - p[_I_Z0:_I_Z0 + nz]]
        kinds: list[int] = [0] * nz
        n_block = nz * (d + 1)
        for k in range(N):
            g.append(blocks[k])
            kinds.extend([0] * n_block)
            if kind == "ratelag":  # the command T w + delta within the rudder limit
                g.append(ca.vertcat(Td * U[k] + Xk[0][4, k], Td * U[k] + Xn[4, k]))
                kinds.extend([1, 1])
        term = [XN[3] - p[_I_PSI3], XN[2]]
        if terminal == "straight":
            term.append(XN[1])
            if nz == 5:
                term.append(XN[4])
        g.append(ca.vertcat(*term))
        kinds.extend([0] * len(term))
        self._kinds = np.array(kinds)
        x = ca.vertcat(T, ca.vec(X), XN, U)
        self.n_x = x.size1()
        self._iX = 1
        self._iXN = 1 + nz * N * (d + 1)
        self._iU = self._iXN + nz
        opts = {"expand": True, "print_time": False, "error_on_fail": False, "ipopt": ipopt}
        self.solver = ca.nlpsol("tot_coupled_collocation", "ipopt",
                                {"x": x, "p": p, "f": T, "g": ca.vertcat(*g)}, opts)
        self.build_time_s = time.perf_counter() - t0

    def node_times(self, T: float) -> np.ndarray:
        return ((np.arange(self.N)[:, None] + self.tau[None, :]) / self.N * T).ravel()

    def solve(self, req: _Request, T_guess: float, sim: Simulation) -> dict[str, Any]:
        t0 = time.perf_counter()
        N, d, nz = self.N, self.d, self.nz
        tn = self.node_times(T_guess)
        st = sim.at(np.clip(np.append(tn, T_guess), 0.0, sim.t_end))
        Z = np.vstack([st.surge, st.v, st.r, st.psi, st.delta])[:nz]
        x0 = np.zeros(self.n_x)
        x0[0] = T_guess
        x0[self._iX:self._iXN] = Z[:, :-1].T.ravel()
        x0[self._iXN:self._iU] = Z[:, -1]
        mids = (np.arange(N) + 0.5) / N * T_guess
        sm = sim.at(np.clip(mids, 0.0, sim.t_end))
        if self.kind == "none":
            U = sm.delta
        elif self.kind == "lag":
            U = np.interp(mids, sim.t, sim.delta_command)
        else:
            edges = sim.at(np.clip(np.arange(N + 1) / N * T_guess, 0.0, sim.t_end)).delta
            U = np.diff(edges) / (T_guess / N)
        x0[self._iU:] = U
        lbx = np.full(self.n_x, -np.inf)
        ubx = np.full(self.n_x, np.inf)
        lbx[0], ubx[0] = 1e-3 * T_guess, 100.0 * T_guess
        # surge speed stays positive; the rudder state within its limit
        iu = np.r_[self._iX:self._iU]
        comp = (iu - self._iX) % nz
        lbx[iu[comp == 0]] = 1e-3 * req.vehicle.U0
        if nz == 5:
            lbx[iu[comp == 4]] = -req.dmax
            ubx[iu[comp == 4]] = req.dmax
        bound = req.dmax if self.kind in ("none", "lag") else req.R
        lbx[self._iU:] = -bound
        ubx[self._iU:] = bound
        x0 = np.clip(x0, lbx, ubx)
        lbg = np.where(self._kinds == 1, -req.dmax, 0.0)
        ubg = np.where(self._kinds == 1, req.dmax, 0.0)
        sol = self.solver(x0=x0, p=req.params(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        T = float(x[0])
        Xs = x[self._iX:self._iXN].reshape(N * (d + 1), nz).T
        XN = x[self._iXN:self._iU]
        return {"T": T, "X": Xs, "XN": XN, "U": x[self._iU:], "status": status,
                "converged": ipopt_converged(status) and bool(stats.get("success", False)),
                "iterations": int(stats.get("iter_count", 0)),
                "time_s": time.perf_counter() - t0}


def _freeze(opts: dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((opts or {}).items()))


def _collocation(kind: str, terminal: str, N: int, degree: int,
                 user: tuple[tuple[str, Any], ...] = ()) -> tuple[_Collocation, float]:
    key = ("coll", kind, terminal, N, degree, user)
    nlp = _CACHE.get(key)
    if nlp is not None:
        return nlp, 0.0
    nlp = _Collocation(kind, terminal, N, degree, {**IPOPT_COUPLED, **dict(user)})
    _CACHE[key] = nlp
    return nlp, nlp.build_time_s


def _classify(req: _Request, coll: _Collocation, sol: dict[str, Any], tol: float = 1e-4
              ) -> tuple[list[tuple[str, float, bool]], str]:
    """Phase sequence and duration guesses from a collocation solution; ``""`` or the reason
    the structure could not be read (a suspected singular arc).

    Each interval's control is labelled by the bound it is on. An interior interval holds a
    switch: it is split between its neighbours' labels in the proportion its mean control
    implies; when both neighbours agree (or it is the first or last interval), it may hide a
    short pulse of the opposite bang, which is inserted (the refinement removes it if it
    collapses)."""
    N, d = coll.N, coll.d
    h = sol["T"] / N
    U = sol["U"]
    labels: list[str | None] = []
    nominal: list[dict[str, float]] = []  # normalised control of each label, per interval
    if req.kind in ("none", "lag"):
        val = U / req.dmax
        base = "bang" if req.kind == "none" else "lag"
        for v in val:
            labels.append(base + "+" if v > 1 - tol else base + "-" if v < -1 + tol else None)
            nominal.append({base + "+": 1.0, base + "-": -1.0})
        opposite = {base + "+": base + "-", base + "-": base + "+"}
    else:
        X = sol["X"]
        dstart = X[4, ::d + 1]
        dend = np.append(dstart[1:], sol["XN"][4])
        val = U / req.R
        for k in range(N):
            nom = {"ramp+": 1.0, "ramp-": -1.0, "hold+": 0.0, "hold-": 0.0}
            if req.kind == "ratelag":
                nom["lag+"] = (req.dmax - dstart[k]) / req.Td / req.R
                nom["lag-"] = (-req.dmax - dstart[k]) / req.Td / req.R
            nominal.append(nom)
            if req.kind == "ratelag" and req.Td * U[k] + dend[k] > req.dmax * (1 - tol):
                lab = "lag+"
            elif req.kind == "ratelag" and req.Td * U[k] + dend[k] < -req.dmax * (1 - tol):
                lab = "lag-"
            elif val[k] > 1 - tol:
                lab = "ramp+"
            elif val[k] < -1 + tol:
                lab = "ramp-"
            elif (req.kind == "rate" and abs(val[k]) < tol
                  and abs(dstart[k]) > req.dmax * (1 - tol)):
                lab = "hold+" if dstart[k] > 0 else "hold-"
            else:
                lab = None
            labels.append(lab)
        opposite = {"ramp+": "ramp-", "ramp-": "ramp+"}
    phases: list[list[Any]] = []  # [name, duration, inserted pulse]

    def put(name: str, dur: float, pulse: bool = False) -> None:
        if dur <= 0.0:
            return
        if phases and phases[-1][0] == name:
            phases[-1][1] += dur
            phases[-1][2] = phases[-1][2] and pulse
        else:
            phases.append([name, dur, pulse])

    if all(lab is None for lab in labels):
        return [], "no control of the collocation is on a bound"
    k = 0
    while k < N:
        if labels[k] is not None:
            put(labels[k], h)
            k += 1
            continue
        j = k
        while j < N and labels[j] is None:
            j += 1
        if j - k > 2:
            return [], (f"the collocation control is interior on {j - k} consecutive "
                        f"intervals ({k} to {j - 1} of {N}): a singular arc or an unresolved "
                        "structure")
        prev = labels[k - 1] if k > 0 else None
        nxt = labels[j] if j < N else None
        for i in range(k, j):
            A = prev if prev is not None else opposite.get(nxt, nxt)
            B = nxt if nxt is not None else opposite.get(prev, prev)
            nom = nominal[i]
            if A == B:
                opp = opposite.get(A)
                if opp is None:
                    put(A, h)
                    continue
                th = float(np.clip((val[i] - nom[opp]) / (nom[A] - nom[opp]), 0.0, 1.0))
                if nxt is None:  # the last interval: A then the pulse
                    put(A, th * h)
                    put(opp, (1 - th) * h, True)
                elif prev is None:
                    put(opp, (1 - th) * h, True)
                    put(A, th * h)
                else:
                    put(A, 0.5 * th * h)
                    put(opp, (1 - th) * h, True)
                    put(A, 0.5 * th * h)
            else:
                den = nom[A] - nom[B]
                th = float(np.clip((val[i] - nom[B]) / den, 0.0, 1.0)) if den != 0 else 0.5
                put(A, th * h)
                put(B, (1 - th) * h)
        k = j
    return [(n, float(t), bool(ins)) for n, t, ins in phases], ""


# ============================================================================== refinement
class _Refine:
    """Shooting on the phase durations with the control fixed per phase (built once per actuator
    kind, terminal condition and structure)."""

    def __init__(self, kind: str, terminal: str, structure: tuple[str, ...],
                 ipopt: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        self.kind, self.terminal, self.structure = kind, terminal, structure
        F = _shoot_integrator()
        P = len(structure)
        Tk = ca.MX.sym("T", P)
        p = ca.MX.sym("p", _NPAR)
        coef = p[:_NC]
        dmax, R, Td = p[_I_DMAX], p[_I_R], p[_I_TD]
        z = p[_I_Z0:_I_Z0 + 5]
        g: list[Any] = []
        ub: list[float] = []  # 0 equality, or an upper bound of 0 (lb -inf)
        zero = ca.MX(0.0)
        for j, name in enumerate(structure):
            typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
            w, c, k = zero, zero, zero
            if typ == "bang":
                z = ca.vertcat(z[:4], s * dmax)
            elif typ == "ramp":
                w = s * R
            elif typ == "hold":
                g.append(z[4] - s * dmax)
                ub.append(0.0)
            elif typ == "lag":
                c = s * dmax
                k = 1.0 / Td
                if kind == "ratelag":  # the lag's rate |c - delta|/T within R at its start
                    g.append(s * (c - z[4]) - Td * R)
                    ub.append(math.inf)
            z = F(x0=z, p=ca.vertcat(coef, Tk[j], w, c, k))["xf"]
            if typ == "ramp":  # the rudder (and with a lag, the command) within the limit
                g.append(s * z[4] - (dmax - Td * R if kind == "ratelag" else dmax))
                ub.append(math.inf)
        term = [z[3] - p[_I_PSI3], z[2]]
        if terminal == "straight":
            term.append(z[1])
            if kind != "none":
                term.append(z[4])
        g.extend(term)
        ub.extend([0.0] * len(term))
        self._ineq = np.array([b == math.inf for b in ub])
        self.n_terminal = len(term)
        self._nlp = {"x": Tk, "p": p, "f": ca.sum1(Tk), "g": ca.vertcat(*g)}
        self._ipopt_opts = ipopt
        self._solver: Any = None
        self.build_time_s = time.perf_counter() - t0

    @property
    def square(self) -> bool:
        """As many equality conditions as phase durations: the structure fixes them."""
        return int(np.sum(~self._ineq)) == len(self.structure)

    def ipopt(self) -> tuple[Any, float]:
        if self._solver is not None:
            return self._solver, 0.0
        t0 = time.perf_counter()
        self._solver = ca.nlpsol("tot_coupled_refine", "ipopt", self._nlp,
                                 {"print_time": False, "error_on_fail": False,
                                  "ipopt": self._ipopt_opts})
        spent = time.perf_counter() - t0
        self.build_time_s += spent
        return self._solver, spent

    def residuals(self, req: _Request, durations: np.ndarray, jac: bool = True
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        """The conditions ``g`` (ordered as in the NLP) and their Jacobian in the durations.

        ``g`` from the tight shooting integrator (1e-12); the Jacobian from the transition
        matrices of a looser variational integration (1e-9; Newton needs no more), chained
        phase by phase: ``dz_end/dT_j = Phi_P R_P ... Phi_{j+1} R_{j+1} f_j(z_end_j)`` with
        ``R`` the rudder reset of a bang phase."""
        F = _shoot_integrator()
        V = _variational(1, 1e-9)
        fr = _phase_rhs()
        coef = req.vehicle.parameter_vector()
        P = len(self.structure)
        z = req.z0.copy()
        D = np.zeros((5, P))
        g: list[float] = []
        J: list[np.ndarray] = []
        reset = np.diag([1.0, 1.0, 1.0, 1.0, 0.0])
        for j, name in enumerate(self.structure):
            w, c, k, cmd = _phase_controls(req, name)
            typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
            if typ == "bang":
                z = np.append(z[:4], cmd)
                D = reset @ D
            elif typ == "hold":
                g.append(z[4] - s * req.dmax)
                J.append(D[4].copy())
            elif typ == "lag" and self.kind == "ratelag":
                g.append(s * (c - z[4]) - req.Td * req.R)
                J.append(-s * D[4].copy())
            pp = np.concatenate([coef, [durations[j], w, c, k]])
            try:
                zn = np.asarray(F(x0=z, p=pp)["xf"]).ravel()
            except RuntimeError:  # CVODES gave up (a wild trial step): no descent there
                n = self._ineq.size
                return np.full(n, np.inf), (np.full((n, P), np.nan) if jac else None)
            if jac:
                out = np.asarray(V(x0=np.concatenate([z, np.eye(5).ravel(order="F")]),
                                   p=pp)["xf"]).ravel()
                D = out[5:].reshape(5, 5, order="F") @ D
                D[:, j] += np.asarray(fr(zn, pp)).ravel()
            z = zn
            if typ == "ramp":
                bound = req.dmax - req.Td * req.R if self.kind == "ratelag" else req.dmax
                g.append(s * z[4] - bound)
                J.append(s * D[4].copy())
        rows = [3, 2] + ([1] if self.terminal == "straight" else [])
        if self.terminal == "straight" and self.kind != "none":
            rows.append(4)
        for i, r in enumerate(rows):
            g.append(z[r] - (req.psi3 if i == 0 else 0.0))
            J.append(D[r].copy())
        return np.array(g), (np.vstack(J) if jac else None)

    def newton(self, req: _Request, durations: np.ndarray, max_iter: int = 40
               ) -> dict[str, Any]:
        """Newton's method on the equality conditions (square structures): the Jacobian from
        the variational equations at the start and whenever the residual falls by less than a
        factor 4 in a step, Broyden's rank-one update otherwise; a backtracking line search on
        the residual's norm."""
        eq = ~self._ineq
        x = np.asarray(durations, dtype=float).copy()
        g, J = self.residuals(req, x)
        assert J is not None
        norm = float(np.max(np.abs(g[eq])))
        if not np.isfinite(norm):
            return {"durations": x, "status": "Newton: the start cannot be integrated",
                    "converged": False, "iterations": 0, "residual": norm, "g": g,
                    "jacobians": 1}
        it = 0
        n_jac = 1
        status = "Newton: max_iter"
        for it in range(1, max_iter + 1):
            step = np.linalg.lstsq(J[eq], -g[eq], rcond=None)[0]
            if not np.all(np.isfinite(step)):
                status = "Newton: singular Jacobian"
                break
            cap = 0.5 * max(float(np.sum(np.abs(x))), 1e-3)  # no wild trial steps
            big = float(np.max(np.abs(step)))
            alpha = 1.0 if big <= cap else cap / big
            while True:
                xn = x + alpha * step
                gn, _ = self.residuals(req, xn, jac=False)
                nn = float(np.max(np.abs(gn[eq])))
                if np.isfinite(nn) and (nn < (1.0 - 1e-4 * alpha) * norm or nn <= 1e-14):
                    break
                alpha *= 0.5
                if alpha < 0.01:
                    break
            if alpha < 0.01:  # no more descent: at the integrator's noise floor, or stuck
                if norm <= _NEWTON_FLOOR:
                    status = "Newton: converged"
                    break
                if n_jac and it > 1:  # a stale Jacobian: refresh it once and retry
                    g, J = self.residuals(req, x)
                    n_jac += 1
                    continue
                status = "Newton: no descent"
                break
            slow = nn > 0.25 * norm
            dx = xn - x
            dg = gn - g
            x, g, norm = xn, gn, nn
            if norm <= _NEWTON_FLOOR:  # the integrator's accuracy: T to ~1e-10 relative
                status = "Newton: converged"
                break
            if slow:
                g, J = self.residuals(req, x)
                n_jac += 1
            else:  # Broyden's rank-one update of the Jacobian (superlinear, no integration)
                J = J + np.outer(dg - J @ dx, dx) / float(dx @ dx)
        ok = status == "Newton: converged"
        feasible = ok and bool(np.all(x >= -1e-12 * max(1.0, float(np.sum(np.abs(x)))))) and (
            not np.any(self._ineq) or bool(np.all(g[self._ineq] <= 1e-10)))
        return {"durations": np.maximum(x, 0.0) if feasible else x, "status": status,
                "converged": feasible, "iterations": it, "residual": norm, "g": g,
                "jacobians": n_jac}

    def solve(self, req: _Request, durations: np.ndarray, newton_only: bool = False
              ) -> dict[str, Any]:
        t0 = time.perf_counter()
        build = 0.0
        if self.square or newton_only:
            out = self.newton(req, durations) if self.square else {
                "durations": durations, "status": "not square", "converged": False,
                "iterations": 0}
            if out["converged"] or newton_only:
                out["time_s"] = time.perf_counter() - t0
                out["build_s"] = 0.0
                out["method"] = "newton"
                return out
        solver, build = self.ipopt()
        lbg = np.where(self._ineq, -np.inf, 0.0)
        ubg = np.zeros(self._ineq.size)
        x0 = np.maximum(np.asarray(durations, dtype=float), 0.0)
        ub = 10.0 * max(float(np.sum(x0)), 1e-3)  # no phase longer than 10x the guessed turn
        try:
            sol = solver(x0=x0, p=req.params(), lbx=0.0, ubx=ub, lbg=lbg, ubg=ubg)
        except RuntimeError as exc:  # CVODES gave up inside Ipopt's evaluations
            return {"durations": x0, "status": "integrator failure: "
                    + (str(exc).strip().splitlines() or ["?"])[-1][-120:],
                    "converged": False, "iterations": 0,
                    "time_s": time.perf_counter() - t0 - build, "build_s": build,
                    "method": "ipopt"}
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        conv = ipopt_converged(status) and bool(stats.get("success", False))
        it = int(stats.get("iter_count", 0))
        if conv and self.square:  # polish to the integrator's precision
            pol = self.newton(req, x)
            if pol["converged"]:
                x = pol["durations"]
                it += pol["iterations"]
        return {"durations": x, "status": status, "converged": conv, "iterations": it,
                "time_s": time.perf_counter() - t0 - build, "build_s": build,
                "method": "ipopt"}


def _refine_nlp(kind: str, terminal: str, structure: tuple[str, ...],
                user: tuple[tuple[str, Any], ...] = ()) -> tuple[_Refine, float]:
    key = ("refine", kind, terminal, structure, user)
    nlp = _CACHE.get(key)
    if nlp is not None:
        return nlp, 0.0
    nlp = _Refine(kind, terminal, structure, {**IPOPT_REFINE, **dict(user)})
    _CACHE[key] = nlp
    return nlp, nlp.build_time_s


def _phase_controls(req: _Request, name: str) -> tuple[float, float, float, float]:
    """``(w, c, k, command)`` of a phase kind, and the rudder it forces (bang) in ``c``."""
    typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
    if typ == "bang":
        return 0.0, s * req.dmax, 0.0, s * req.dmax
    if typ == "ramp":
        return s * req.R, 0.0, 0.0, s * req.dmax
    if typ == "hold":
        return 0.0, 0.0, 0.0, s * req.dmax
    return 0.0, s * req.dmax, 1.0 / req.Td, s * req.dmax


# ============================================================================== verification
def _pmp_check(req: _Request, structure: tuple[str, ...], durations: np.ndarray,
               n_grid: int = 16) -> dict[str, Any]:
    """Pontryagin's conditions on a bang-bang solution (no rudder state, or the fin lag alone).

    Costates ``lambda(t) = Phi(T, t)^T Psi_z^T nu`` from the variational equations; the
    multipliers ``nu`` from ``sigma = lambda^T df/dcontrol = 0`` at each switch and the
    normalisation ``H(T) = 1 + lambda^T f = 0``. Checks: ``sigma`` has the sign that makes
    each phase's control minimise ``H`` on every interior grid point (so it changes sign at
    each switch and nowhere else), and ``H = 0`` along the trajectory."""
    if req.kind not in ("none", "lag"):
        return {"applicable": False, "ok": None,
                "message": "not applicable: the rudder rate limit is a state constraint "
                           "(|delta| <= delta_max) with boundary arcs"}
    nz = 4 if req.kind == "none" else 5
    Fg = _grid_integrator(n_grid)
    Vm = _CACHE.get(("varmap", n_grid))
    if Vm is None:
        Vm = _CACHE[("varmap", n_grid)] = _variational(1).map(n_grid)
    Fp = _pmp_functions()
    coef = req.vehicle.parameter_vector()
    pf = np.append(coef, 1.0 / req.Td if req.Td else 0.0)
    z = req.z0.copy()
    segs = []
    for name, T in zip(structure, durations, strict=True):
        w, c, k, cmd = _phase_controls(req, name)
        if name.startswith("bang"):
            z = np.append(z[:4], cmd)
        pp = np.concatenate([coef, [T, w, c, k]])
        out = np.asarray(Fg(x0=z, p=pp)["xf"])
        Zs = np.column_stack([z, out])  # grid states, start included
        # transition matrices of the grid sub-intervals (no inversion of long-time ones)
        ps = np.tile(np.concatenate([coef, [T / n_grid, w, c, k]])[:, None], (1, n_grid))
        x0s = np.vstack([Zs[:, :-1], np.tile(np.eye(5).ravel(order="F")[:, None],
                                             (1, n_grid))])
        vs = np.asarray(Vm(x0=x0s, p=ps)["xf"])
        Psis = [vs[5:, j].reshape(5, 5, order="F")[:nz, :nz] for j in range(n_grid)]
        segs.append((name, T, cmd, Zs, Psis))
        z = out[:, -1].copy()
    # terminal constraint gradient (rows of Psi_z) in the PMP state
    rows = [3, 2] + ([1] if req.terminal == "straight" else [])
    if req.terminal == "straight" and nz == 5:
        rows.append(4)
    Psi = np.zeros((len(rows), nz))
    for i, j in enumerate(rows):
        Psi[i, j] = 1.0
    Lam = Psi.T  # lambda(T) = Lam @ nu
    lam_grid = []  # per phase: the Lambda matrices at the grid points (forward order)
    for _, _, _, _, Psis in reversed(segs):
        Ls = [Lam]
        for Pj in reversed(Psis):  # lambda(t_j) = Psi_j^T lambda(t_{j+1})
            Ls.append(Pj.T @ Ls[-1])
        Ls.reverse()
        lam_grid.append(Ls)
        Lam = Ls[0]
    lam_grid.reverse()

    Fm = _CACHE.get(("pmpmap", n_grid))
    if Fm is None:
        Fm = _CACHE[("pmpmap", n_grid)] = Fp.map(n_grid + 1)

    def fg(Zs: np.ndarray, ctrl: float) -> tuple[np.ndarray, np.ndarray]:
        """f and df/dcontrol at every grid state of a phase (columns)."""
        f_none, g_none, f_lag, g_lag = Fm(Zs, ctrl, pf)
        if nz == 4:
            return np.asarray(f_none)[:4], np.asarray(g_none)[:4]
        return np.asarray(f_lag), np.asarray(g_lag)

    fgs = [fg(Zs, cmd) for _, _, cmd, Zs, _ in segs]
    eqs = []
    for i in range(len(segs) - 1):  # sigma = 0 at each switch (end of phase i)
        eqs.append(fgs[i][1][:, -1] @ lam_grid[i][-1])
    eqs.append(fgs[-1][0][:, -1] @ lam_grid[-1][-1])
    A = np.vstack(eqs)
    rhs = np.zeros(A.shape[0])
    rhs[-1] = -1.0
    nu, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    resid = float(np.max(np.abs(A @ nu - rhs)))
    sig, Hs, ts = [], [], []
    bad = []
    t_cur = 0.0
    per_phase = []
    for i, (_, T, _, _, _) in enumerate(segs):
        f, g = fgs[i]
        lam = np.stack([L @ nu for L in lam_grid[i]], axis=1)  # nz x (n_grid + 1)
        s_ph = np.sum(g * lam, axis=0)
        per_phase.append(s_ph)
        sig.extend(s_ph.tolist())
        Hs.extend((1.0 + np.sum(f * lam, axis=0)).tolist())
        ts.extend((t_cur + T * np.arange(n_grid + 1) / n_grid).tolist())
        t_cur += T
    sig_max = float(np.max(np.abs(sig)))
    for i, (name, _, cmd, _, _) in enumerate(segs):
        sp = per_phase[i][1:-1] * math.copysign(1.0, cmd)  # must be < 0 inside the phase
        wrong = sp > -1e-9 * sig_max
        if np.any(wrong):
            bad.append(f"phase {i} ({name}): the switching function has the wrong sign or "
                       f"vanishes at {int(wrong.sum())} of {sp.size} interior points")
    H_max = float(np.max(np.abs(Hs)))
    ok = not bad and resid < 1e-6 and H_max < 1e-6
    msg = ("Pontryagin: the switching function changes sign at each switch and nowhere else, "
           f"H = 0 to {H_max:.1e}" if ok else "Pontryagin check failed: "
           + "; ".join(bad + ([f"multiplier residual {resid:.2e}"] if resid >= 1e-6 else [])
                       + ([f"|H| up to {H_max:.2e}"] if H_max >= 1e-6 else [])))
    return {"applicable": True, "ok": ok, "message": msg, "nu": nu.tolist(),
            "multiplier_residual": resid, "H_max": H_max, "t": np.array(ts),
            "sigma": np.array(sig), "sigma_max": sig_max}


def _reintegrate(req: _Request, structure: tuple[str, ...], durations: np.ndarray
                 ) -> tuple[Simulation, float, dict[str, float]]:
    """The independent re-integration and its defect relative to the turn's scale."""
    sched = [(float(T), _phase_controls(req, n)[3]) for n, T in zip(structure, durations,
                                                                   strict=True)]
    total = float(np.sum(durations))
    x0 = VehicleState(req.z0[0], req.z0[1], req.z0[2], req.z0[3], 0.0, 0.0,
                      req.z0[4] if req.kind != "none" else 0.0)
    sim = simulate(req.sim_vehicle, sched, total, x0=x0, output_dt=total / 96.0)
    errs = _defects(req, sim, sim.final)
    return sim, float(max(errs.values())), errs


# ============================================================================== driver
def _initial_guess(req: _Request) -> tuple[float, Simulation]:
    """A start for the discovery: the closed-form plan of the frozen-sway reduction (rudder
    input) run on the coupled model with the problem's actuator."""
    from tot_closedform import plan

    red = req.vehicle.reduce("frozen-sway", input="rudder")
    try:
        tr = plan(red, req.z0[3], req.psi3, r0=float(req.z0[2]), r3=0.0)
        sched = [(p.duration, float(red.rudder(p.u))) for p in tr.phases]
        T = tr.duration
    except (ValueError, ArithmeticError):
        T = abs(req.dpsi) / max(red.terminal_rate_max, 1e-6) + 2.0 * red.alpha ** 0.5
        turn = math.copysign(1.0, req.vehicle.N_uud) * req.turn_sign * req.dmax
        sched = [(0.85 * T, turn), (0.15 * T, -turn)]
    x0 = VehicleState(req.z0[0], req.z0[1], req.z0[2], req.z0[3], 0.0, 0.0, req.z0[4])
    sim = simulate(req.sim_vehicle, sched, T, x0=x0)
    return T, sim


def _phases(req: _Request, structure: tuple[str, ...], durations: np.ndarray,
            sim: Simulation) -> tuple[TurnPhase, ...]:
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    ends = starts + durations
    a = _recorded(sim, starts, right=True)
    b = _recorded(sim, np.minimum(ends, sim.t_end), right=False)
    out = []
    for i, name in enumerate(structure):
        cmd = _phase_controls(req, name)[3]
        d0 = cmd if name.startswith("bang") else float(a.delta[i])
        d1 = cmd if name.startswith("bang") else float(b.delta[i])
        out.append(TurnPhase(name, float(starts[i]), float(durations[i]), cmd, d0, d1,
                             float(a.r[i]), float(b.r[i]), float(a.psi[i]), float(b.psi[i]),
                             float(a.v[i]), float(b.v[i])))
    return tuple(out)


def _recorded(sim: Simulation, times: np.ndarray, right: bool) -> VehicleState:
    """The state at phase boundaries: the simulation records every command change (both
    sides of a rudder jump), so the recorded point is exact; :meth:`Simulation.at` otherwise."""
    idx = []
    for t in times:
        k = int(np.searchsorted(sim.t, t, side="right" if right else "left"))
        k = k - 1 if right else k
        k = min(max(k, 0), sim.t.size - 1)
        if abs(sim.t[k] - t) > 1e-12 * max(1.0, sim.t_end):
            return sim.at(times)
        idx.append(k)
    ii = np.array(idx)
    return VehicleState(sim.surge[ii], sim.v[ii], sim.r[ii], sim.psi[ii], sim.x[ii], sim.y[ii],
                        sim.delta[ii])


def _result(req: _Request, structure: tuple[str, ...], durations: np.ndarray, *,
            success: bool, status: str, message: str, iterations: int, build: float,
            solve: float, method: str, defect: float, defect_tol: float, sim: Simulation | None,
            coll_T: float, info: dict[str, Any], duration: float | None = None
            ) -> CoupledTurnResult:
    if sim is None or not len(durations):
        empty = np.zeros(0)
        arrays = dict(t=empty, surge=empty, v=empty, r=empty, psi=empty, x=empty, y=empty,
                      delta=empty)
        if sim is not None:
            arrays = dict(t=sim.t, surge=sim.surge, v=sim.v, r=sim.r, psi=sim.psi, x=sim.x, y=sim.y,
                          delta=sim.delta)
        phases: tuple[TurnPhase, ...] = ()
        if sim is None:  # no trajectory: nothing to describe (the message says what was tried)
            duration, structure = float("nan"), ()
        elif duration is None:
            duration = float(np.sum(durations)) if len(durations) else float("nan")
        sw: tuple[float, ...] = ()
    else:
        arrays = dict(t=sim.t, surge=sim.surge, v=sim.v, r=sim.r, psi=sim.psi, x=sim.x, y=sim.y,
                      delta=sim.delta)
        phases = _phases(req, structure, durations, sim)
        duration = float(np.sum(durations))
        sw = tuple(p.t_start for p in phases[1:])
    return CoupledTurnResult(
        success=success, status=status, message=message, duration=duration, switch_times=sw,
        phases=phases, iterations=iterations, build_time_s=build, solve_time_s=solve,
        method=method, defect=defect, defect_tol=defect_tol, structure=tuple(structure),
        info=info, vehicle=req.sim_vehicle, psi0=float(req.z0[3]), psi3=req.psi3,
        terminal=req.terminal, collocation_duration=coll_T, simulation=sim, **arrays)


def solve_min_time_turn(vehicle: Vehicle, psi3: float, x0: Any = None,
                        terminal: str = "straight", delta_rate_max: float | None = None, *,
                        T_delta: float | None = None, intervals: int = 40, degree: int = 3,
                        refine: bool = True, guess: CoupledTurnResult | None = None,
                        defect_tol: float | None = None,
                        ipopt_options: dict[str, Any] | None = None) -> CoupledTurnResult:
    """The minimum-time turn of the coupled vehicle to heading ``psi3`` (module docstring).

    Parameters
    ----------
    vehicle : tot_vehicle.Vehicle
        The vehicle; ``vehicle.U0`` and ``vehicle.delta_max`` are used, and its
        ``delta_rate_max`` and ``T_delta`` unless overridden.
    psi3 : float
        Target heading (rad), within ``2 pi`` of the start heading.
    x0 : optional
        Initial state (:func:`tot_vehicle.simulate.state_vector`); default straight running at
        ``U0``, heading 0.
    terminal : {"straight", "heading"}
        End at ``psi3`` with ``r = 0`` and ``v = 0`` (and ``delta = 0`` with a rudder state):
        straight running; or with ``r = 0`` only.
    delta_rate_max : float, optional
        Rudder rate limit (rad/s), overriding the vehicle's; ``inf`` for none.
    T_delta : float, optional
        Fin lag (s), overriding the vehicle's.
    intervals, degree : int
        The discovery collocation's mesh.
    refine : bool
        Refine the discovered structure (default). ``False`` returns the collocation's result
        (verified at its own, looser tolerance).
    guess : CoupledTurnResult, optional
        A previous result (same vehicle, actuator and terminal condition): its structure and
        durations start the refinement and the discovery is skipped (a warm re-solve). If the
        warm result fails verification, the discovery runs.
    defect_tol : float, optional
        Tolerance of the relative re-integration defect; default 1e-7 refined, 1e-2 for
        collocation alone.
    ipopt_options : dict, optional
        Ipopt options overriding :data:`IPOPT_COUPLED` (discovery) and :data:`IPOPT_REFINE`
        (refinement of structures with more phases than conditions).

    Returns
    -------
    CoupledTurnResult
        ``success`` only when verified (module docstring); otherwise ``message`` says why.

    Raises
    ------
    InvalidParameterError
        Bad arguments (checked before any NLP is built).
    UnreachableStateError
        The rudder cannot reverse the vehicle's own turn.
    """
    t_start = time.perf_counter()
    req = _validate(vehicle, psi3, x0, terminal, delta_rate_max, T_delta)
    if int(intervals) != intervals or intervals < 8:
        raise InvalidParameterError("intervals", intervals, "an integer >= 8")
    if int(degree) != degree or not 1 <= degree <= 9:
        raise InvalidParameterError("degree", degree, "an integer in 1..9")
    if defect_tol is not None:
        defect_tol = check_finite("defect_tol", defect_tol)
        if not defect_tol > 0.0:
            raise InvalidParameterError("defect_tol", defect_tol, "> 0")
    if guess is not None and not isinstance(guess, CoupledTurnResult):
        raise InvalidParameterError("guess", guess, "None or a CoupledTurnResult")
    validate_ipopt_options(ipopt_options)  # (an unknown option or a bad value: before any build)
    user = _freeze({(k[6:] if k.startswith("ipopt.") else k): v
                    for k, v in (ipopt_options or {}).items()})
    info: dict[str, Any] = {"timings": {}, "actuator": req.kind, "ipopt_user": dict(user)}
    timings = info["timings"]
    build = 0.0
    iterations = 0
    if guess is not None and refine and guess.structure and guess.success:
        warm = _warm_durations(req, guess)
        if warm is not None:
            res = _refine_and_verify(req, guess.structure, warm, math.nan, info,
                                     defect_tol or _DEFECT_TOL, t_start, build, iterations,
                                     warm_start=True)
            if res.success:
                return res
            info["warm_failure"] = res.message
    # ---- discovery, then refinement; on failure a finer discovery (2N, then 4N)
    t0 = time.perf_counter()
    T_guess, gsim = _initial_guess(req)
    timings["guess_s"] = time.perf_counter() - t0
    result: CoupledTurnResult | None = None
    candidate: CoupledTurnResult | None = None  # the last refined one with a trajectory
    failures: list[str] = []
    for N in (int(intervals), 2 * int(intervals), 4 * int(intervals)):
        coll, b = _collocation(req.kind, req.terminal, N, int(degree), user)
        build += b
        timings["collocation_build_s"] = timings.get("collocation_build_s", 0.0) + b
        csol = coll.solve(req, T_guess, gsim)
        timings["collocation_solve_s"] = (timings.get("collocation_solve_s", 0.0)
                                          + csol["time_s"])
        iterations += csol["iterations"]
        info["collocation"] = {"T": csol["T"], "status": csol["status"], "intervals": coll.N,
                               "degree": coll.d, "iterations": csol["iterations"],
                               "controls": csol["U"]}
        if not csol["converged"]:
            failures.append(f"N = {N}: the discovery collocation did not converge "
                            f"({csol['status']})")
            if len(failures) > 1 and all("collocation did not converge" in f
                                         for f in failures):
                break  # it failed twice: a finer mesh will not help
            result = _result(req, (), np.zeros(0), success=False, status=csol["status"],
                             message="; ".join(failures), iterations=iterations, build=build,
                             solve=time.perf_counter() - t_start - build, method="collocation",
                             defect=math.nan, defect_tol=0.0, sim=None, coll_T=csol["T"],
                             info=info)
            continue
        phases, why = _classify(req, coll, csol)
        info["discovered"] = phases
        if not refine:
            return _collocation_result(req, coll, csol, phases, why, defect_tol, info,
                                       iterations, build, t_start)
        if why:
            failures.append(f"N = {N}: {why}")
            result = _collocation_result(req, coll, csol, phases, why, defect_tol, info,
                                         iterations, build, t_start)
            continue
        structure = tuple(n for n, _, _ in phases)
        durations = np.array([t for _, t, _ in phases])
        pulses = np.array([ins for _, _, ins in phases], dtype=bool)
        result = _refine_and_verify(req, structure, durations, csol["T"], info,
                                    defect_tol or _DEFECT_TOL, t_start, build, iterations,
                                    warm_start=False, pulses=pulses)
        iterations = result.iterations
        build = result.build_time_s
        if result.success:
            if failures:
                info["retries"] = failures
            return result
        if result.phases:
            candidate = result
        failures.append(f"N = {N}: {result.message}")
    assert result is not None
    info["retries"] = failures
    # the last refined candidate with a trajectory (unverified), and every attempt's reason
    return replace(candidate if candidate is not None else result,
                   message="; ".join(failures), info=info)


def _collocation_result(req: _Request, coll: _Collocation, csol: dict[str, Any],
                        phases: list[tuple[str, float, bool]], why: str,
                        defect_tol: float | None,
                        info: dict[str, Any], iterations: int, build: float,
                        t_start: float) -> CoupledTurnResult:
    """The collocation's own result (``refine=False``, or an unreadable structure): its
    control re-integrated, verified at the looser collocation tolerance."""
    sim = _collocation_simulation(req, coll, csol)
    tol = defect_tol or _DEFECT_TOL_COLLOCATION
    defect = max(_defects(req, sim, sim.final).values())
    ok = defect <= tol and not why
    msg = (why + "; " if why else "") + (
        f"collocation N = {coll.N} (not refined): T = {float(csol['T']):.10g} s, "
        f"re-integration defect {defect:.2e} {'within' if defect <= tol else 'above'} "
        f"{tol:.1e}")
    structure = tuple(n for n, _, _ in phases) if not why else ()
    durations = np.array([t for _, t, _ in phases]) if not why else np.zeros(0)
    # an unread structure has no phases to describe: no trajectory either (at() says why),
    # the collocation's T is in the message and in collocation_duration
    return _result(req, structure, durations, success=ok,
                   status="Structure_Not_Read" if why else csol["status"], message=msg,
                   iterations=iterations, build=build,
                   solve=time.perf_counter() - t_start - build, method="collocation",
                   defect=defect, defect_tol=tol, sim=None if why else sim, coll_T=csol["T"],
                   info=info, duration=float(csol["T"]))


def _warm_durations(req: _Request, guess: CoupledTurnResult) -> np.ndarray | None:
    """The guess's durations, its longest phase (where most of the turn happens) stretched by
    the heading difference at that phase's mean yaw rate."""
    if not guess.phases or guess.terminal != req.terminal:
        return None
    kinds = {p.kind[:-1] for p in guess.phases}
    if ("bang" in kinds) != (req.kind == "none") or ("lag" in kinds) != (req.kind in (
            "lag", "ratelag")) or (kinds & {"ramp", "hold"} and req.R is None):
        return None
    d = np.array([p.duration for p in guess.phases], dtype=float)
    old = guess.psi3 - guess.psi0
    if old * req.dpsi <= 0.0:
        return None
    i = int(np.argmax(d))
    ph = guess.phases[i]
    rate = abs(ph.psi_end - ph.psi_start) / ph.duration if ph.duration > 0 else 0.0
    if not rate > 1e-9:
        return None
    d[i] = max(d[i] + (abs(req.dpsi) - abs(old)) / rate, 0.05 * d[i])
    return d


def _defects(req: _Request, sim: Simulation, f: VehicleState) -> dict[str, float]:
    """The end state's misses of the target, each relative to the turn's own scale: the
    heading change or the heading excursion of ``sim`` if larger (a return to the start
    heading from a turning start), the peak rate and sway of ``sim``, the rudder limit."""
    excursion = float(np.max(np.abs(sim.psi - req.z0[3]))) if sim.psi.size else 0.0
    scales = {"psi": max(abs(req.dpsi), excursion, 1e-6),
              "r": max(float(np.max(np.abs(sim.r))), 1e-9),
              "v": max(float(np.max(np.abs(sim.v))), 1e-6 * req.vehicle.U0),
              "delta": req.dmax}
    errs = {"psi": abs(f.psi - req.psi3) / scales["psi"], "r": abs(f.r) / scales["r"]}
    if req.terminal == "straight":
        errs["v"] = abs(f.v) / scales["v"]
        if req.kind != "none":
            errs["delta"] = abs(f.delta) / scales["delta"]
    return {k: float(e) for k, e in errs.items()}



def _collocation_simulation(req: _Request, coll: _Collocation, csol: dict[str, Any]
                            ) -> Simulation:
    """Re-integration of the collocation's own control (its defect: the mesh error)."""
    N = coll.N
    h = csol["T"] / N
    U = csol["U"]
    x0 = VehicleState(req.z0[0], req.z0[1], req.z0[2], req.z0[3], 0.0, 0.0, req.z0[4])
    if req.kind in ("none", "lag"):
        return simulate(req.sim_vehicle, [(h, float(u)) for u in U], csol["T"], x0=x0)
    # rate-limited: the rudder of the collocation is piecewise linear; replay it exactly with
    # a fast actuator-free vehicle driven at each interval's mean rudder (an approximation
    # whose error is the mesh's)
    d = csol["X"][4, ::coll.d + 1]
    dn = np.append(d[1:], csol["XN"][4])
    plain = req.sim_vehicle.replace(delta_rate_max=None, T_delta=None)
    return simulate(plain, [(h, float(0.5 * (a + b))) for a, b in zip(d, dn, strict=True)],
                    csol["T"], x0=x0)


def _merged(structure: tuple[str, ...], durations: np.ndarray, keep: np.ndarray
            ) -> tuple[tuple[str, ...], np.ndarray]:
    """Drop the phases not kept and merge neighbours of equal kind."""
    new: list[str] = []
    newd: list[float] = []
    for n, t, k in zip(structure, durations, keep, strict=True):
        if not k:
            continue
        if new and new[-1] == n:
            newd[-1] += float(t)
        else:
            new.append(n)
            newd.append(float(t))
    return tuple(new), np.array(newd)


def _n_equalities(kind: str, terminal: str, structure: tuple[str, ...]) -> int:
    n = 2 + (terminal == "straight") + (terminal == "straight" and kind != "none")
    return n + sum(1 for s in structure if s.startswith("hold"))


def _refine_one(req: _Request, structure: tuple[str, ...], durations: np.ndarray,
                acc: dict[str, Any]) -> tuple[tuple[str, ...], dict[str, Any]]:
    """Refine one structure; phases that collapse to zero are dropped and it is re-solved."""
    timings = acc["timings"]
    rsol: dict[str, Any] = {}
    for _ in range(len(structure) + 1):
        nlp, b = _refine_nlp(req.kind, req.terminal, structure,
                             _freeze(acc.get("ipopt_user")))
        rsol = nlp.solve(req, durations, newton_only=bool(acc.get("warm")))
        acc["build"] += b + rsol["build_s"]
        timings["refine_build_s"] = timings.get("refine_build_s", 0.0) + b + rsol["build_s"]
        timings["refine_solve_s"] = timings.get("refine_solve_s", 0.0) + rsol["time_s"]
        acc["iterations"] += rsol["iterations"]
        D = rsol["durations"]
        tiny = D <= 1e-10 * max(float(np.sum(D)), 1e-300)
        # two adjacent opposite ramps both shorter than 1e-5 T move the rudder by nothing
        # and back: a no-op the refinement cannot shrink to zero (its Jacobian is singular
        # there); drop the pair
        short = D <= 1e-5 * float(np.sum(D))
        for i in range(len(structure) - 1):
            a_, b_ = structure[i], structure[i + 1]
            if (a_.startswith("ramp") and b_.startswith("ramp") and a_ != b_
                    and short[i] and short[i + 1]):
                tiny[i] = tiny[i + 1] = True
        if not rsol["converged"] or not np.any(tiny) or len(structure) == 1:
            break
        acc.setdefault("dropped", []).append(
            [n for n, k in zip(structure, tiny, strict=True) if k])
        structure, durations = _merged(structure, D, ~tiny)
    return structure, rsol


def _mesh_interval(info: dict[str, Any], durations: np.ndarray) -> float | None:
    """The discovery collocation's interval (s), or None when none ran (a warm start)."""
    n = info.get("collocation", {}).get("intervals")
    return float(np.sum(durations)) / n if n else None


def _complete_ramps(req: _Request, structure: tuple[str, ...], durations: np.ndarray
                    ) -> tuple[tuple[str, ...], np.ndarray]:
    """A rate-limited sequence in which the rudder moves at ``+-R`` between the bounds: a
    ramp is inserted before a hold whose bound the rudder is not at (its time taken from the
    hold), a ramp that would run past a bound is split into the ramp to it and a hold for the
    rest, and a turn that ends straight ends with the ramp back to 0."""
    if not structure:  # (every phase dropped as chatter: nothing to complete)
        return structure, durations
    R, dmax = float(req.R), req.dmax
    c = float(req.z0[4])  # the rudder angle (rad)
    out: list[tuple[str, float]] = []
    for name, T in zip(structure, durations, strict=True):
        T = float(T)
        sign = 1.0 if name.endswith("+") else -1.0
        if name.startswith("hold"):
            gap = abs(sign * dmax - c)
            if gap > 1e-9 * dmax:
                t_ramp = gap / R
                out.append((f"ramp{'+' if sign * dmax > c else '-'}", t_ramp))
                T = max(T - t_ramp, 0.5 * T)
            out.append((name, T))
            c = sign * dmax
        elif name.startswith("ramp"):
            t_bound = (dmax - sign * c) / R  # time to the bound it ramps towards
            if T > t_bound:
                out.append((name, t_bound))
                out.append((f"hold{name[-1]}", T - t_bound))
                c = sign * dmax
            else:
                out.append((name, T))
                c += sign * R * T
        else:
            return structure, durations  # (not a rate-limited sequence)
    if req.terminal == "straight" and abs(c) > 1e-9 * dmax:
        t_back = abs(c) / R
        last, T = out[-1]
        if last.startswith("hold"):
            out[-1] = (last, max(T - t_back, 0.5 * T))
        out.append((f"ramp{'-' if c > 0 else '+'}", t_back))
    keep = np.ones(len(out), dtype=bool)
    return _merged(tuple(n for n, _ in out), np.array([t for _, t in out]), keep)


def _candidates(req: _Request, structure: tuple[str, ...], durations: np.ndarray,
                pulses: np.ndarray | None, info: dict[str, Any] | None = None
                ) -> list[tuple[tuple[str, ...], np.ndarray, str]]:
    """Structures to refine, in order.

    Bang-bang kinds (no rudder state, fin lag alone), whose result Pontryagin's conditions
    verify: for a structure with more phases than conditions, first without the pulses the
    discovery inserted, then without each of its three shortest phases (square structures,
    solved by Newton), then as discovered (Ipopt). Rate-limited kinds (a rudder rate limit
    alone), where only the collocation bound verifies the result: the discovered sequence with
    its ramps completed (:func:`_complete_ramps`), the same without the mesh's chatter, then
    as discovered; :func:`_refine_and_verify` refines them all and keeps the shortest
    verified one (``docs/vehicle.md``)."""
    info = info or {}
    n_eq = _n_equalities(req.kind, req.terminal, structure)
    total = float(np.sum(durations))
    out: list[tuple[tuple[str, ...], np.ndarray, str]] = []

    def add(keep: np.ndarray, label: str) -> None:
        s2, d2 = _merged(structure, durations, keep)
        if not s2 or len(s2) < _n_equalities(req.kind, req.terminal, s2):
            return
        if any(c[0] == s2 for c in out):
            return
        out.append((s2, d2 * (total / max(float(np.sum(d2)), 1e-300)), label))

    P = len(structure)
    if req.kind == "rate":
        # a rudder faster than the mesh: ramps shorter than an interval are not seen (two
        # holds of opposite sign meet), a short hold at a bound between two ramps is missed
        # (a ramp runs past the bound). Complete the discovered sequence so that the rudder
        # moves continuously at +-R between the bounds; then the same without the phases
        # shorter than 1.5 mesh intervals (the mesh's chatter); then as discovered.
        for drop in (False, True):
            st, du = structure, durations
            if drop:
                h = _mesh_interval(info, durations)
                if h is None:
                    continue
                st, du = _merged(structure, durations, durations >= 1.5 * h)
            st, du = _complete_ramps(req, st, du)
            if st != structure and st and len(st) >= _n_equalities(req.kind, req.terminal,
                                                                   st):
                if not any(c[0] == st for c in out):
                    out.append((st, du, "ramps completed" + (" without the mesh's chatter"
                                                               if drop else "")))
    if req.kind in ("none", "lag") and P > n_eq:
        if pulses is not None and pulses.any():
            add(~pulses, "without the discovery's inserted pulses")
        for i in np.argsort(durations)[:3]:
            keep = np.ones(P, dtype=bool)
            keep[i] = False
            add(keep, f"without phase {int(i)} ({structure[int(i)]})")
    add(np.ones(P, dtype=bool), "as discovered")
    return out


def _refine_and_verify(req: _Request, structure: tuple[str, ...], durations: np.ndarray,
                       coll_T: float, info: dict[str, Any], defect_tol: float, t_start: float,
                       build: float, iterations: int, warm_start: bool,
                       pulses: np.ndarray | None = None) -> CoupledTurnResult:
    """Refine each candidate structure (:func:`_candidates`) and return the first verified
    result, or the last failure."""
    acc = {"timings": info["timings"], "build": build, "iterations": iterations,
           "ipopt_user": info.get("ipopt_user"), "warm": warm_start}
    result: CoupledTurnResult | None = None
    best: CoupledTurnResult | None = None  # the shortest verified (rate-limited kinds)
    notes: list[str] = []
    verified: list[str] = []
    for struct, dur, label in _candidates(req, tuple(structure), durations, pulses, info):
        st, rsol = _refine_one(req, struct, dur, acc)
        info["refine"] = {"status": rsol["status"], "iterations": rsol["iterations"],
                          "durations": rsol["durations"].tolist(), "warm_start": warm_start,
                          "method": rsol["method"], "candidate": label}
        if "dropped" in acc:
            info["dropped"] = acc["dropped"]
        if not rsol["converged"]:
            notes.append(f"({' '.join(struct)}, {label}): the refinement did not converge "
                         f"({rsol['status']})")
            result = _result(req, st, rsol["durations"], success=False, status=rsol["status"],
                             message="; ".join(notes), iterations=acc["iterations"],
                             build=acc["build"],
                             solve=time.perf_counter() - t_start - acc["build"],
                             method="coupled-refined", defect=math.nan, defect_tol=defect_tol,
                             sim=None, coll_T=coll_T, info=info)
            continue
        result = _verify(req, st, rsol, coll_T, info, defect_tol, t_start, acc)
        if result.success and req.R is None:
            if notes:
                info["candidates_failed"] = notes
            return result
        if result.success:
            # rate-limited: only the collocation bound checks optimality, so every
            # candidate is refined and the shortest verified one is kept (measured: the first
            # verified 180 deg turn at 30 deg/s was 0.71 % longer than the completed ramps)
            if best is None or result.duration < best.duration:
                best = result
            verified.append(f"({' '.join(struct)}, {label}): T* = {result.duration:.12g} s")
            continue
        notes.append(f"({' '.join(struct)}, {label}): {result.message}")
    if best is not None:
        if notes:
            info["candidates_failed"] = notes
        info["candidates_verified"] = verified
        return best
    if result is None:  # no candidate: fewer phases than the conditions they must meet
        why = (f"the discovered structure ({' '.join(structure)}) has fewer phases than the "
               f"{_n_equalities(req.kind, req.terminal, tuple(structure))} conditions a "
               "refinement must meet")
        h_mesh = _mesh_interval(info, durations)
        if req.R is not None and h_mesh is not None:
            why += (f" (a ramp between the rudder bounds takes 2 delta_max/R = "
                    f"{2.0 * req.dmax / req.R:.3g} s, against a collocation interval of "
                    f"{h_mesh:.3g} s)")
        result = _result(req, tuple(structure), np.zeros(0), success=False,
                         status="Structure_Not_Refinable", message=why,
                         iterations=acc["iterations"], build=acc["build"],
                         solve=time.perf_counter() - t_start - acc["build"],
                         method="coupled-refined", defect=math.nan, defect_tol=defect_tol,
                         sim=None, coll_T=coll_T, info=info)
    return result


def _verify(req: _Request, structure: tuple[str, ...], rsol: dict[str, Any], coll_T: float,
            info: dict[str, Any], defect_tol: float, t_start: float, acc: dict[str, Any]
            ) -> CoupledTurnResult:
    """Re-integration defect, Pontryagin (where it applies) and the collocation bound."""
    timings = info["timings"]
    build, iterations = acc["build"], acc["iterations"]
    D = rsol["durations"]
    method = "coupled-refined"
    t0 = time.perf_counter()
    sim, defect, errs = _reintegrate(req, structure, D)
    timings["reintegrate_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pmp = _pmp_check(req, structure, D)
    timings["pmp_s"] = time.perf_counter() - t0
    info["pmp"] = pmp
    info["defect_parts"] = errs
    T = float(np.sum(D))
    problems = []
    if not defect <= defect_tol:
        problems.append(f"re-integration defect {defect:.2e} above {defect_tol:.1e}")
    if pmp["applicable"] and not pmp["ok"]:
        problems.append(pmp["message"])
    if math.isfinite(coll_T) and T > coll_T * (1.0 + _COLLOCATION_SLACK):
        problems.append(f"the refined T* = {T:.12g} s exceeds the collocation's T = "
                        f"{coll_T:.12g} s: a faster structure may exist")
    if not pmp["applicable"] and not math.isfinite(coll_T):
        problems.append("a warm re-solve with a rate limit cannot be verified without the "
                        "collocation bound")
    ok = not problems
    checked = [f"re-integration defect {defect:.1e} (relative, tol {defect_tol:.0e})"]
    if pmp["applicable"]:
        checked.append(pmp["message"] if pmp["ok"] else "Pontryagin check failed")
    else:
        checked.append(pmp["message"].replace("not applicable", "Pontryagin not checked"))
    if math.isfinite(coll_T):
        checked.append(f"collocation T = {coll_T:.10g} s (N = "
                       f"{info.get('collocation', {}).get('intervals')}) >= T*")
    msg = (f"refined ({' '.join(structure)}): T* = {T:.12g} s; "
           + ("; ".join(checked) if ok else "NOT verified: " + "; ".join(problems)))
    timings["total_s"] = time.perf_counter() - t_start
    return _result(req, structure, D, success=ok, status=rsol["status"], message=msg,
                   iterations=iterations, build=build,
                   solve=time.perf_counter() - t_start - build, method=method, defect=defect,
                   defect_tol=defect_tol, sim=sim, coll_T=coll_T, info=info)
