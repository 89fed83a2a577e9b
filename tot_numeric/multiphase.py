"""Multi-phase direct collocation: one phase per arc, the torque fixed to its bang value.

Each *subphase* is one arc with constant torque and a yaw rate of one sign ``s``, so the model
is smooth on it: :func:`tot_closedform.dynamics.yaw_acceleration` with ``absf = s r`` gives
``r' = s a r^2 + b r + u/alpha`` (the ``r|r|`` kink at ``r = 0`` is never inside a subphase; an
arc that crosses ``r = 0`` is split there, with ``r = 0`` imposed at the split). Every subphase
has its own duration variable and a mesh of ``intervals`` collocation intervals of the given
degree in scaled time, graded to the guess (:func:`graded_mesh`); a cruise at the rate limit
``s r_max`` (holding torque) is a single duration variable. Ipopt minimises the summed
durations. With the torque fixed, the only error left is the collocation's. See
``docs/numeric.md``, "Multiphase".

A *structure* here is the NLP's arc sequence, a tuple of subphase codes: ``"max+"``,
``"max-"``, ``"min+"``, ``"min-"`` (torque ``u_max`` or ``u_min``, rate sign), ``"cruise+"``,
``"cruise-"`` (a result keeps it in ``info["subphases"]``; the result's ``structure`` is its
phases' kinds, ``docs/api.md``). It comes from
:func:`tot_closedform.plan` when available (:func:`structure_from_plan`), else every candidate
of :func:`candidate_structures` is solved and the fastest verified one kept.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.model import YawModel

from ._common import BoundaryConditions, collocation_coefficients
from .ipopt import ipopt_converged, scaled_dual_infeasibility
from .result import ControlHistory

__all__ = [
    "MultiphaseNLP",
    "WARM_IPOPT",
    "candidate_structures",
    "structure_from_plan",
    "plan_guess",
    "heuristic_guess",
]

Structure = tuple[str, ...]
#: guess: (durations per subphase, callable(subphase index, times from its start) ->
#: (psi, r) arrays). The callable may also offer ``.many(requests)`` taking a list of
#: (index, times) and returning a list of (psi, r), to evaluate everything in one batch.
Guess = tuple[np.ndarray, Callable[[int, np.ndarray], tuple[np.ndarray, np.ndarray]]]


def _evaluate(state: Any, requests: list[tuple[int, np.ndarray]]
              ) -> list[tuple[np.ndarray, np.ndarray]]:
    many = getattr(state, "many", None)
    if many is not None:
        return many(requests)
    return [state(j, tt) for j, tt in requests]

_N_PARAMS = 10  # a, b, alpha, u_max, u_min, psi0, psi3, r0, r3, r_max

#: Ipopt options for a start from the closed form (see :meth:`MultiphaseNLP.solver`).
WARM_IPOPT: dict[str, Any] = {"mu_strategy": "monotone", "mu_init": 1e-9,
                              "bound_push": 1e-9, "bound_frac": 1e-9}


def _sign(code: str) -> int:
    return 1 if code.endswith("+") else -1


def _is_cruise(code: str) -> bool:
    return code.startswith("cruise")


@dataclass
class _Sub:
    code: str
    T_index: int
    node_index: np.ndarray | None  # (K, d+1, 2) indices into x; None for a cruise
    end_index: np.ndarray | None  # (2,)


class MultiphaseNLP:
    """The NLP of one structure, built once; :meth:`solve` re-solves for any model and
    boundary conditions (they are NLP parameters; ``r_max`` and the rate-sign bounds enter as
    variable bounds at solve time).

    Parameters
    ----------
    structure : tuple of str
        Subphase codes (see module docstring).
    intervals : int
        Collocation intervals per bang subphase.
    degree : int
        Collocation degree.
    scheme : {"radau", "legendre"}
        Collocation points.
    ipopt_options : dict
        Complete Ipopt options.
    """

    def __init__(self, structure: Structure, intervals: int, degree: int, scheme: str,
                 ipopt_options: dict[str, Any]) -> None:
        t_start = time.perf_counter()
        self.structure = tuple(structure)
        self.intervals = K = int(intervals)
        self.degree = d = int(degree)
        self.scheme = scheme
        tau, C, D, _ = collocation_coefficients(d, scheme)
        self.tau = tau
        n_bang = sum(1 for code in self.structure if not _is_cruise(code))
        p = ca.SX.sym("p", _N_PARAMS + n_bang * K)
        a, b, alpha, u_max, u_min, psi0, psi3, r0, r3, r_max = (p[i] for i in range(_N_PARAMS))
        i_mesh = _N_PARAMS  # mesh fractions of each bang subphase follow (sum 1 each)
        xs: list[ca.SX] = []
        g: list[ca.SX] = []
        n = 0
        subs: list[_Sub] = []
        # variable-bound kinds: 0 = free (psi or duration), 1 = r at a subphase end
        # (only |r| <= r_max), +2/-2 = interior r of a subphase of sign +/-
        kinds: list[int] = []

        def new(name: str, kind: int) -> tuple[ca.SX, int]:
            nonlocal n
            v = ca.SX.sym(name)
            xs.append(v)
            kinds.append(kind)
            n += 1
            return v, n - 1

        cur_psi, cur_r = psi0, r0
        cur_is_param = True  # the current point is made of parameters only
        objective = 0
        for j, code in enumerate(self.structure):
            T, iT = new(f"T{j}", 0)
            objective = objective + T
            if _is_cruise(code):
                s = _sign(code)
                if not cur_is_param:
                    g.append(cur_r - s * r_max)
                cur_psi = cur_psi + s * r_max * T
                cur_r = s * r_max
                cur_is_param = False
                subs.append(_Sub(code, iT, None, None))
                continue
            s = _sign(code)
            u = u_max if code.startswith("max") else u_min

            def absf(r: ca.SX, s: int = s) -> ca.SX:  # |r| on an arc of rate sign s
                return s * r

            idx = np.zeros((K, d + 1, 2), dtype=int)
            X = [[None] * (d + 1) for _ in range(K)]
            for k in range(K):
                for m in range(d + 1):
                    ps, ip = new(f"psi{j}_{k}_{m}", 0)
                    rkind = 1 if (k == 0 and m == 0) else 2 * s
                    rs, ir = new(f"r{j}_{k}_{m}", rkind)
                    X[k][m] = (ps, rs)
                    idx[k, m] = (ip, ir)
            pe, ipe = new(f"psi{j}_end", 0)
            re, ire = new(f"r{j}_end", 1)
            # link to the current point
            g.append(X[0][0][0] - cur_psi)
            g.append(X[0][0][1] - cur_r)
            hs = p[i_mesh:i_mesh + K]
            i_mesh += K
            for k in range(K):
                h = hs[k]
                for m in range(1, d + 1):
                    dpsi = sum(C[l, m] * X[k][l][0] for l in range(d + 1))
                    dr = sum(C[l, m] * X[k][l][1] for l in range(d + 1))
                    rk = X[k][m][1]
                    g.append(dpsi - h * T * rk)
                    g.append(dr - h * T * yaw_acceleration(rk, u, a, b, alpha, absf=absf))
                nxt = X[k + 1][0] if k + 1 < K else (pe, re)
                g.append(nxt[0] - sum(D[l] * X[k][l][0] for l in range(d + 1)))
                g.append(nxt[1] - sum(D[l] * X[k][l][1] for l in range(d + 1)))
            cur_psi, cur_r = pe, re
            cur_is_param = False
            nxt_code = self.structure[j + 1] if j + 1 < len(self.structure) else None
            if nxt_code is not None and not _is_cruise(nxt_code) and nxt_code[:3] == code[:3]:
                g.append(re)  # split of one arc at r = 0
            subs.append(_Sub(code, iT, idx, np.array([ipe, ire])))
        g.append(cur_psi - psi3)
        last = self.structure[-1]
        if not _is_cruise(last):
            g.append(cur_r - r3)
        x = ca.vertcat(*xs)
        gg = ca.vertcat(*g)
        self.n_x = n
        self.n_g = gg.size1()
        self._subs = subs
        self._kinds = np.array(kinds)
        self._problem = {"x": x, "p": p, "f": objective, "g": gg}
        self._ipopt_options = dict(ipopt_options)
        self._solvers: dict[bool, Any] = {}
        self.build_time_s = time.perf_counter() - t_start

    def solver(self, warm: bool) -> tuple[Any, float]:
        """The Ipopt solver of this NLP (built on first use) and the build time spent now.

        ``warm``: options for a start from the closed form, which is within the collocation
        error of the solution: monotone barrier from ``mu_init = 1e-9`` with tiny bound pushes,
        1 to 3 iterations (:data:`WARM_IPOPT`). Otherwise the robust defaults (adaptive
        barrier) for crude guesses. The caller's options override both."""
        sol = self._solvers.get(warm)
        if sol is not None:
            return sol, 0.0
        t0 = time.perf_counter()
        opts = dict(self._ipopt_options)
        if warm:
            user = opts.pop("_user", {})
            opts.update(WARM_IPOPT)
            opts.update(user)
        opts.pop("_user", None)
        sol = ca.nlpsol("multiphase", "ipopt", self._problem,
                        {"expand": True, "print_time": False, "ipopt": opts,
                         "error_on_fail": False})
        self._solvers[warm] = sol
        spent = time.perf_counter() - t0
        self.build_time_s += spent
        return sol, spent

    # ------------------------------------------------------------------ solving
    def bounds(self, r_max: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds: durations >= 0, ``|r| <= r_max``, rate signs of each subphase."""
        rm = math.inf if r_max is None else r_max
        lbx = np.full(self.n_x, -math.inf)
        ubx = np.full(self.n_x, math.inf)
        k = self._kinds
        rnode = k != 0
        lbx[rnode] = -rm
        ubx[rnode] = rm
        lbx[k == 2] = 0.0
        ubx[k == -2] = 0.0
        for sub in self._subs:
            lbx[sub.T_index] = 0.0
        return lbx, ubx

    def initial_vector(self, guess: Guess, graded: bool = True
                       ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The NLP's variable vector and the mesh of each bang subphase, from a guess.

        With ``graded``, each subphase's mesh is graded to the guess's rate of change
        (:func:`graded_mesh`); otherwise it is uniform."""
        durations, state = guess
        x0 = np.zeros(self.n_x)
        K = self.intervals
        bang = [(j, sub) for j, sub in enumerate(self._subs) if sub.node_index is not None]
        Ts = [float(max(durations[j], 0.0)) for j in range(len(self._subs))]
        for j, sub in enumerate(self._subs):
            x0[sub.T_index] = Ts[j]
        if graded:
            times = [monitor_times(Ts[j]) for j, _ in bang]
            fine = _evaluate(state, [(j, tm) for (j, _), tm in zip(bang, times, strict=True)])
            meshes = [graded_mesh(K, tm, np.asarray(r, dtype=float)) if Ts[j] > 0.0
                      else np.full(K, 1.0 / K)
                      for (j, _), tm, (_, r) in zip(bang, times, fine, strict=True)]
        else:
            meshes = [np.full(K, 1.0 / K) for _ in bang]
        requests = []
        for (j, _), mesh in zip(bang, meshes, strict=True):
            edges = np.append(0.0, np.cumsum(mesh))
            tt = (edges[:-1, None] + mesh[:, None] * self.tau[None, :]) * Ts[j]
            requests.append((j, np.append(tt.ravel(), Ts[j])))
        for (_, sub), (psi, r) in zip(bang, _evaluate(state, requests), strict=True):
            psi = np.asarray(psi, dtype=float)
            r = np.asarray(r, dtype=float)
            x0[sub.node_index[..., 0].ravel()] = psi[:-1]
            x0[sub.node_index[..., 1].ravel()] = r[:-1]
            x0[sub.end_index[0]] = psi[-1]
            x0[sub.end_index[1]] = r[-1]
        return x0, meshes

    def solve(self, model: YawModel, bc: BoundaryConditions, guess: Guess,
              graded: bool = True, warm: bool = False) -> dict[str, Any]:
        """Solve for one model and request; returns a dict of raw results (see
        :func:`tot_numeric.solver.MinTimeSolver.solve` for the public result)."""
        solver, build = self.solver(warm)
        t0 = time.perf_counter()
        rm = bc.r_max_value
        lbx, ubx = self.bounds(bc.r_max)
        x0, meshes = self.initial_vector(guess, graded)
        x0 = np.clip(x0, lbx, ubx)
        p = np.concatenate([[model.a, model.b, model.alpha, model.u_max, model.u_min, bc.psi0,
                             bc.psi3, bc.r0, bc.r3, rm if math.isfinite(rm) else 0.0], *meshes])
        t_ip = time.perf_counter()
        sol = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        t_ip = time.perf_counter() - t_ip
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        out = self._extract(model, bc, x, meshes)
        out.update(status=status, converged=ipopt_converged(status) and bool(stats["success"]),
                   iterations=int(stats.get("iter_count", 0)),
                   inf_du=scaled_dual_infeasibility(stats, sol),
                   solve_time_s=time.perf_counter() - t0, structure=self.structure,
                   x=x, meshes=meshes, ipopt_time_s=t_ip, build_time_s=build)
        return out

    def _extract(self, model: YawModel, bc: BoundaryConditions, x: np.ndarray,
                 meshes: list[np.ndarray]) -> dict[str, Any]:
        ts, psis, rs, us = [], [], [], []
        durations, torques, kinds = [], [], []
        t_cur = 0.0
        psi_cur = bc.psi0
        keep = self.tau < 1.0
        i_bang = 0
        for sub in self._subs:
            T = float(x[sub.T_index])
            if sub.node_index is None:
                s = _sign(sub.code)
                rc = s * bc.r_max_value
                u = float(model.holding_torque(rc))
                ts += [np.array([t_cur, t_cur + T])]
                psis += [np.array([psi_cur, psi_cur + rc * T])]
                rs += [np.array([rc, rc])]
                us += [np.array([u, u])]
                psi_cur = psi_cur + rc * T
            else:
                u = model.u_max if sub.code.startswith("max") else model.u_min
                mesh = meshes[i_bang]
                i_bang += 1
                edges = np.append(0.0, np.cumsum(mesh))
                tt = ((edges[:-1, None] + mesh[:, None] * self.tau[None, keep]) * T).ravel()
                ps = x[sub.node_index[:, keep, 0]].ravel()
                rr = x[sub.node_index[:, keep, 1]].ravel()
                ts += [np.append(t_cur + tt, t_cur + T)]
                psis += [np.append(ps, x[sub.end_index[0]])]
                rs += [np.append(rr, x[sub.end_index[1]])]
                us += [np.full(tt.size + 1, u)]
                psi_cur = float(x[sub.end_index[0]])
            durations.append(T)
            torques.append(u)
            kinds.append(sub.code[:3])
            t_cur += T
        total = float(sum(durations))
        # torque changes: boundaries between different kinds, ignoring (near-)empty subphases
        # (a duration Ipopt drove to its zero bound)
        tiny = 1e-10 * max(total, 1e-300)
        phase_kinds: list[str] = []
        phase_subs: list[list[int]] = []
        for j, (T, kind) in enumerate(zip(durations, kinds, strict=True)):
            if T <= tiny:
                continue
            if phase_kinds and phase_kinds[-1] == kind and phase_subs[-1][-1] == j - 1:
                phase_subs[-1].append(j)
            elif phase_kinds and phase_kinds[-1] == kind:  # same kind across an empty one
                phase_subs[-1].extend(range(phase_subs[-1][-1] + 1, j + 1))
            else:
                phase_kinds.append(kind)
                phase_subs.append([j])
        starts = np.append(0.0, np.cumsum(durations))
        switch_times = tuple(float(starts[subs[0]]) for subs in phase_subs[1:])
        sizes = np.array([a.size for a in ts])
        ends = np.cumsum(sizes)
        return {
            "duration": total,
            "slices": [(int(e - n), int(e)) for e, n in zip(ends, sizes, strict=True)],
            "durations": np.array(durations),
            "torques": np.array(torques),
            "control": ControlHistory(durations=np.array(durations), u=np.array(torques)),
            "phase_groups": [(k, subs) for k, subs in zip(phase_kinds, phase_subs, strict=True)],
            "switch_times": switch_times,
            "t": np.concatenate(ts),
            "psi": np.concatenate(psis),
            "r": np.concatenate(rs),
            "u": np.concatenate(us),
        }


_N_MONITOR = 256


def monitor_times(T: float, n: int = _N_MONITOR) -> np.ndarray:
    """Sample times (s) of a subphase of duration ``T`` for :func:`graded_mesh`: ``n / 2``
    uniform intervals, and ``n / 4`` geometrically spaced (from ``1e-9 T``) towards each end,
    so that the fast start of a long arc (seconds at the start of a 1e4 s arc) is seen."""
    if not T > 0.0:
        return np.zeros(1)
    g = T * np.geomspace(1e-9, 1.0, n // 4 + 1)
    return np.unique(np.concatenate([np.linspace(0.0, T, n // 2 + 1), g, T - g]).clip(0.0, T))


def graded_mesh(K: int, times: np.ndarray, r_samples: np.ndarray, q: float = 6.0,
                floor: float = 0.3) -> np.ndarray:
    """Interval fractions (sum 1) of a mesh graded to the solution's rate of change.

    Equidistributes the density ``floor / T`` (uniform in time) plus ``1 - floor`` times
    ``|dr/dt|^(1/q)`` (normalised), with ``dr/dt`` from the samples ``r_samples`` (rad/s) at
    ``times`` (s, increasing from 0 to ``T``). A bang arc changes fast at its start and creeps
    exponentially towards a terminal rate at its end (``docs/arcs.md``); the root ``1/q``
    spreads the mesh geometrically along that tail (``docs/numeric.md``, "Multiphase").
    Measured (degree 6, 6 intervals per arc): worst relative arrival-time error 2.4e-11 on the
    42 test cases, 1.4e-13 on a 1e4 rad move (where uniform monitor samples gave -1.4e-7).
    """
    t = np.asarray(times, dtype=float)
    r = np.asarray(r_samples, dtype=float)
    T = float(t[-1]) if t.size else 0.0
    dt = np.diff(t)
    w = dt / T if T > 0.0 else np.full(dt.size, 1.0 / max(dt.size, 1))
    rate = np.abs(np.diff(r)) / np.where(dt > 0.0, dt, 1.0)
    top = rate.max() if rate.size else 0.0
    if top > 0.0 and np.isfinite(top):
        m = dt * (rate / top) ** (1.0 / q)
        w = floor * w + (1.0 - floor) * m / m.sum()
    cum = np.append(0.0, np.cumsum(w))
    cum /= cum[-1]
    edges = np.interp(np.linspace(0.0, 1.0, K + 1), cum, t / T)
    edges[0], edges[-1] = 0.0, 1.0
    frac = np.maximum(np.diff(edges), 1e-3 / K)
    return frac / frac.sum()


# ---------------------------------------------------------------------- structures and guesses
def structure_from_plan(traj: Any, model: YawModel) -> Structure:
    """The subphase sequence of a closed-form :class:`~tot_closedform.Trajectory`: its phases,
    with each bang arc whose rate changes sign split at ``r = 0``."""
    codes: list[str] = []
    for ph in traj.phases:
        if ph.kind == "hold":  # the cruise at the rate limit
            codes.append("cruise+" if ph.r_start > 0 else "cruise-")
            continue
        kind = "max" if abs(ph.u - model.u_max) <= abs(ph.u - model.u_min) else "min"
        s0 = np.sign(ph.r_start)
        s1 = np.sign(ph.r_end)
        if s0 == 0:
            s0 = s1
        if s1 == 0:
            s1 = s0
        if s0 == 0:  # r = 0 at both ends: cannot happen for a bang arc of non-zero length
            s0 = s1 = 1 if kind == "max" else -1
        if s0 != s1:
            codes += [kind + ("+" if s0 > 0 else "-"), kind + ("+" if s1 > 0 else "-")]
        else:
            codes.append(kind + ("+" if s0 > 0 else "-"))
    return tuple(codes)


def _zero_crossing_time(traj: Any, t_a: float, t_b: float) -> float:
    """Time in ``(t_a, t_b)`` at which the plan's monotone rate crosses zero (bisection)."""
    ra = float(traj.at(t_a).r)
    lo, hi = t_a, t_b
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        rm = float(traj.at(mid).r)
        if (rm > 0) == (ra > 0) and rm != 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * max(1.0, abs(t_b)):
            break
    return 0.5 * (lo + hi)


def plan_guess(traj: Any, structure: Structure) -> Guess:
    """Initial guess from a closed-form trajectory for its own :func:`structure_from_plan`."""
    starts: list[float] = []
    durations: list[float] = []
    codes = list(structure)
    j = 0
    for ph in traj.phases:
        if codes[j].startswith("cruise") or j + 1 >= len(codes) or \
                codes[j + 1][:3] != codes[j][:3] or codes[j + 1].startswith("cruise"):
            starts.append(ph.t_start)
            durations.append(ph.t_end - ph.t_start)
            j += 1
        else:  # split at r = 0
            tz = _zero_crossing_time(traj, ph.t_start, ph.t_end)
            starts += [ph.t_start, tz]
            durations += [tz - ph.t_start, ph.t_end - tz]
            j += 2

    class _State:
        def __call__(self, jj: int, tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            st = traj.at(starts[jj] + tt)
            return st.psi, st.r

        def many(self, requests: list[tuple[int, np.ndarray]]
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
            if not requests:
                return []
            times = [starts[jj] + np.asarray(tt, dtype=float) for jj, tt in requests]
            st = traj.at(np.concatenate(times))
            out, i = [], 0
            for tt in times:
                out.append((st.psi[i:i + tt.size], st.r[i:i + tt.size]))
                i += tt.size
            return out

    return np.array(durations), _State()


def candidate_structures(model: YawModel, bc: BoundaryConditions) -> list[Structure]:
    """Every subphase sequence that can be optimal when no closed form is at hand.

    Both torque orders (``u_max`` then ``u_min``, and the reverse), each with the rate sign at
    the switch chosen every possible way (the arcs are monotone in ``r``, so the sign pattern
    follows from ``r0``, ``r3`` and the switch rate), plus the bang-cruise-bang variants when a
    rate limit binds (``r_max`` below the terminal rate on that side).
    """
    r0, r3 = bc.r0, bc.r3
    rm = bc.r_max_value
    out: list[Structure] = []

    def arc(kind: str, ra: float, rb: float) -> list[str]:
        sa = 1 if ra > 0 else (-1 if ra < 0 else (1 if rb >= 0 else -1))
        sb = 1 if rb > 0 else (-1 if rb < 0 else sa)
        if sa == sb:
            return [kind + ("+" if sa > 0 else "-")]
        return [kind + ("+" if sa > 0 else "-"), kind + ("+" if sb > 0 else "-")]

    for first, second, sgn in (("max", "min", 1), ("min", "max", -1)):
        # switch rate rs: sgn*rs >= sgn*max/min(r0, r3); try its sign both ways if open
        ext = max(r0, r3) if sgn > 0 else min(r0, r3)
        options = []
        if sgn * ext >= 0:
            options.append(sgn * max(abs(ext), 1.0))  # same sign as sgn
        else:
            options += [0.5 * ext, sgn * 1.0]  # switch before or after crossing zero
        for rs in options:
            out.append(tuple(arc(first, r0, rs) + arc(second, rs, r3)))
        limit = model.terminal_rate_max if sgn > 0 else -model.terminal_rate_min
        if rm < limit:
            rc = sgn * rm
            out.append(tuple(arc(first, r0, rc) + ["cruise" + ("+" if sgn > 0 else "-")]
                             + arc(second, rc, r3)))
    # unique, order kept
    seen: set[Structure] = set()
    uniq = []
    for s in out:
        if s not in seen:
            seen.add(s)
            uniq.append(s)
    return uniq


def heuristic_guess(model: YawModel, bc: BoundaryConditions, structure: Structure) -> Guess:
    """A crude guess for a structure without the closed form: the rate piecewise linear in
    time through the subphase end rates (0 at a split, a peak rate at the switch)."""
    rm = bc.r_max_value
    codes = list(structure)
    first = codes[0][:3]
    sgn = 1 if first == "max" else -1
    # in the frame mirrored by sgn the first arc accelerates (c1 > 0), the second brakes
    c1 = model.c_max if sgn > 0 else -model.c_min
    c2 = -model.c_min if sgn > 0 else model.c_max
    r_term = model.terminal_rate_max if sgn > 0 else -model.terminal_rate_min
    lim = min(r_term, rm)
    ext = max(bc.r0, bc.r3) if sgn > 0 else -min(bc.r0, bc.r3)
    # peak rate of the constant-acceleration (undamped) move of the same distance:
    # (p^2 - r0^2)/(2 c1) + (p^2 - r3^2)/(2 c2) = sgn * dpsi
    dist = sgn * (bc.psi3 - bc.psi0)
    p2 = (dist + bc.r0 ** 2 / (2 * c1) + bc.r3 ** 2 / (2 * c2)) / (1 / (2 * c1) + 1 / (2 * c2))
    peak = min(math.sqrt(max(p2, 0.0)), 0.8 * lim)
    peak = max(peak, ext + 0.1 * max(abs(ext), 1e-6))
    if math.isfinite(lim):
        peak = min(peak, ext + 0.5 * (lim - ext))
    # rate sign at the switch from the structure: the sign of the last code of the first kind
    sw_code = [cd for cd in codes if cd[:3] == first][-1]
    if (sw_code.endswith("+")) != (sgn > 0):  # switch before the sign of sgn is reached
        peak = -0.5 * abs(ext) if ext < 0 else -1e-3
        peak = max(peak, ext + 1e-9)  # keep above ext in the sgn direction
    peak *= sgn
    # end rates of each code
    ends: list[float] = []
    for j, cd in enumerate(codes):
        nxt = codes[j + 1] if j + 1 < len(codes) else None
        if cd.startswith("cruise"):
            ends.append(_sign(cd) * rm)
        elif nxt is None:
            ends.append(bc.r3)
        elif nxt.startswith("cruise"):
            ends.append(_sign(nxt) * rm)
        elif nxt[:3] == cd[:3]:
            ends.append(0.0)
        else:
            ends.append(peak)
    starts = [bc.r0] + ends[:-1]
    durations = []
    for cd, ra, rb in zip(codes, starts, ends, strict=True):
        if cd.startswith("cruise"):
            durations.append(0.0)
            continue
        u = model.u_max if cd.startswith("max") else model.u_min
        acc = abs(float(model.f(0.5 * (ra + rb), u)))
        durations.append(abs(rb - ra) / max(acc, 0.2 * abs(u / model.alpha)))
    psis = [bc.psi0]
    for T, ra, rb in zip(durations, starts, ends, strict=True):
        psis.append(psis[-1] + 0.5 * (ra + rb) * T)
    for j, cd in enumerate(codes):  # cruise covers what is left
        if cd.startswith("cruise"):
            rest = (bc.psi3 - psis[-1]) / (_sign(cd) * rm)
            durations[j] = max(rest, 0.1 * sum(durations))
    psis = [bc.psi0]
    for T, ra, rb in zip(durations, starts, ends, strict=True):
        psis.append(psis[-1] + 0.5 * (ra + rb) * T)

    def state(jj: int, tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T = durations[jj]
        ra, rb = starts[jj], ends[jj]
        f = tt / T if T > 0 else np.zeros_like(tt)
        r = ra + (rb - ra) * f
        psi = psis[jj] + ra * tt + 0.5 * (rb - ra) * f * tt
        return psi, r

    return np.array(durations), state
