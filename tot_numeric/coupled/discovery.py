"""Discovery: the single-phase Radau collocation whose control reveals the structure of the
optimum (``docs/vehicle.md``, section 6, "Method" 1), its start, and the re-integration of its
own control."""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from tot_vehicle.dynamics import coefficients_from_vector
from tot_vehicle.model import VehicleState
from tot_vehicle.simulate import Simulation, simulate

from .._common import collocation_coefficients, ipopt_converged
from .dynamics import CACHE, I_EPS, I_PSI3, I_TD, I_Z0, NPAR, Deadline, rhs
from .request import Request

__all__ = ["IPOPT_COUPLED", "Collocation", "collocation", "collocation_simulation",
           "freeze", "initial_guess"]

#: Ipopt options of the discovery collocation (the caller's override them).
IPOPT_COUPLED: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                 "acceptable_tol": 1e-8, "max_iter": 1000,
                                 "mu_strategy": "monotone", "mumps_mem_percent": 200}


def _collocation_rhs(kind: str) -> ca.Function:
    """``f(z, control, p)`` of the collocation for an actuator kind, ``|.|`` smoothed as
    ``sqrt(q^2 + eps^2)``: the rudder (``"none"``, 4 states), the lag command, or the rudder
    rate (5 states)."""
    key = ("collrhs", kind)
    F = CACHE.get(key)
    if F is None:
        z = ca.SX.sym("z", 4 if kind == "none" else 5)
        c = ca.SX.sym("c")
        p = ca.SX.sym("p", NPAR)
        cf = coefficients_from_vector(p)
        eps = p[I_EPS]

        def absf(q: Any) -> Any:
            return ca.sqrt(q * q + eps * eps)

        if kind == "none":
            f = rhs(z, c, None, cf, absf)
        elif kind == "lag":
            f = rhs(z, z[4], (c - z[4]) / p[I_TD], cf, absf)
        else:
            f = rhs(z, z[4], c, cf, absf)
        F = ca.Function("tot_coupled_collrhs", [z, c, p], [f])
        CACHE[key] = F
    return F


class Collocation:
    """Single-phase Radau collocation with free final time for one actuator kind and terminal
    condition (built once; the request enters as parameters and bounds)."""

    def __init__(self, kind: str, terminal: str, N: int, degree: int,
                 ipopt: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        self.kind, self.terminal, self.N, self.d = kind, terminal, N, degree
        tau, C, D, _ = collocation_coefficients(degree, "radau")
        self.tau = tau
        d = degree
        p = ca.SX.sym("p", NPAR)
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
        g: list[Any] = [X[:, 0] - p[I_Z0:I_Z0 + nz]]
        kinds: list[int] = [0] * nz
        n_block = nz * (d + 1)
        Td = p[I_TD]
        for k in range(N):
            g.append(blocks[k])
            kinds.extend([0] * n_block)
            if kind == "ratelag":  # the command T w + delta within the rudder limits
                g.append(ca.vertcat(Td * U[k] + Xk[0][4, k], Td * U[k] + Xn[4, k]))
                kinds.extend([1, 1])
        term = [XN[3] - p[I_PSI3], XN[2]]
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
        gg = ca.vertcat(*g)
        self._deadline = Deadline(self.n_x, gg.size1(), NPAR)
        opts = {"expand": True, "print_time": False, "error_on_fail": False, "ipopt": ipopt,
                "iteration_callback": self._deadline}
        self.solver = ca.nlpsol("tot_coupled_collocation", "ipopt",
                                {"x": x, "p": p, "f": T, "g": gg}, opts)
        self.build_time_s = time.perf_counter() - t0

    def node_times(self, T: float) -> np.ndarray:
        """The collocation nodes' times (s) for a final time ``T``."""
        return ((np.arange(self.N)[:, None] + self.tau[None, :]) / self.N * T).ravel()

    def _start(self, T_guess: float, sim: Simulation) -> np.ndarray:
        """The NLP's start: the guessed trajectory at the nodes, its control per interval."""
        N, nz = self.N, self.nz
        tn = self.node_times(T_guess)
        st = sim.at(np.clip(np.append(tn, T_guess), 0.0, sim.t_end))
        Z = np.vstack([st.surge, st.v, st.r, st.psi, st.delta])[:nz]
        x0 = np.zeros(self.n_x)
        x0[0] = T_guess
        x0[self._iX:self._iXN] = Z[:, :-1].T.ravel()
        x0[self._iXN:self._iU] = Z[:, -1]
        mids = (np.arange(N) + 0.5) / N * T_guess
        if self.kind == "none":
            U = sim.at(np.clip(mids, 0.0, sim.t_end)).delta
        elif self.kind == "lag":
            U = np.interp(mids, sim.t, sim.delta_command)
        else:
            edges = sim.at(np.clip(np.arange(N + 1) / N * T_guess, 0.0, sim.t_end)).delta
            U = np.diff(edges) / (T_guess / N)
        x0[self._iU:] = U
        return x0

    def _bounds(self, req: Request, T_guess: float) -> tuple[np.ndarray, np.ndarray]:
        lbx = np.full(self.n_x, -np.inf)
        ubx = np.full(self.n_x, np.inf)
        lbx[0], ubx[0] = 1e-3 * T_guess, 100.0 * T_guess
        # surge speed stays positive; a rate-limited rudder state within its limits. (A
        # lagged rudder stays within them by itself, its command being bounded; bounding its
        # nodes too made the lag's command interior where an interval is much longer than
        # the lag: the collocation polynomial of the fast exponential overshoots the bound.)
        iu = np.r_[self._iX:self._iU]
        comp = (iu - self._iX) % self.nz
        lbx[iu[comp == 0]] = 1e-3 * req.vehicle.U0
        if self.kind in ("rate", "ratelag"):
            lbx[iu[comp == 4]] = min(req.lo, float(req.z0[4]))
            ubx[iu[comp == 4]] = max(req.hi, float(req.z0[4]))
        if self.kind in ("none", "lag"):
            lbx[self._iU:], ubx[self._iU:] = req.lo, req.hi
        else:
            lbx[self._iU:], ubx[self._iU:] = -req.R, req.R
        return lbx, ubx

    def solve(self, req: Request, T_guess: float, sim: Simulation,
              deadline: float = math.inf) -> dict[str, Any]:
        """Solve from the guessed trajectory ``sim`` of duration ``T_guess`` (s); Ipopt stops
        at ``deadline`` (``time.perf_counter()`` s)."""
        t0 = time.perf_counter()
        self._deadline.deadline = deadline
        N, d, nz = self.N, self.d, self.nz
        lbx, ubx = self._bounds(req, T_guess)
        x0 = np.clip(self._start(T_guess, sim), lbx, ubx)
        lbg = np.where(self._kinds == 1, req.lo, 0.0)
        ubg = np.where(self._kinds == 1, req.hi, 0.0)
        sol = self.solver(x0=x0, p=req.params(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        Xs = x[self._iX:self._iXN].reshape(N * (d + 1), nz).T
        return {"T": float(x[0]), "X": Xs, "XN": x[self._iXN:self._iU], "U": x[self._iU:],
                "status": status,
                "converged": ipopt_converged(status) and bool(stats.get("success", False)),
                "iterations": int(stats.get("iter_count", 0)),
                "time_s": time.perf_counter() - t0}


def freeze(opts: dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """A hashable form of an options mapping (a cache key)."""
    return tuple(sorted((opts or {}).items()))


def collocation(kind: str, terminal: str, N: int, degree: int,
                user: tuple[tuple[str, Any], ...] = ()) -> tuple[Collocation, float]:
    """The cached :class:`Collocation` and the time (s) spent building it now."""
    key = ("coll", kind, terminal, N, degree, user)
    nlp = CACHE.get(key)
    if nlp is not None:
        return nlp, 0.0
    nlp = Collocation(kind, terminal, N, degree, {**IPOPT_COUPLED, **dict(user)})
    CACHE[key] = nlp
    return nlp, nlp.build_time_s


def initial_guess(req: Request) -> tuple[float, Simulation]:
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
        turn = req.bound(math.copysign(1.0, req.vehicle.N_uud) * req.turn_sign)
        sched = [(0.85 * T, turn), (0.15 * T, req.bound(-turn))]
    x0 = VehicleState(req.z0[0], req.z0[1], req.z0[2], req.z0[3], 0.0, 0.0, req.z0[4])
    sim = simulate(req.core_vehicle or req.sim_vehicle, sched, T, x0=x0)
    return T, sim


def collocation_simulation(req: Request, coll: Collocation, csol: dict[str, Any]
                           ) -> Simulation:
    """Re-integration of the collocation's own control (its defect: the mesh error)."""
    N = coll.N
    h = csol["T"] / N
    U = csol["U"]
    if req.kind in ("none", "lag"):
        return req.replay([(h, float(u)) for u in U])
    # rate-limited: the rudder of the collocation is piecewise linear; replay it exactly with
    # a fast actuator-free vehicle driven at each interval's mean rudder (an approximation
    # whose error is the mesh's)
    d = csol["X"][4, ::coll.d + 1]
    dn = np.append(d[1:], csol["XN"][4])
    plain = req.sim_vehicle.replace(delta_rate_max=None, T_delta=None)
    return req.replay([(h, float(0.5 * (a + b))) for a, b in zip(d, dn, strict=True)],
                      vehicle=plain)
