"""Refinement: shooting on the phase durations with each phase's control fixed
(``docs/vehicle.md``, section 6, "Method" 2). Newton's method with the exact Jacobian chained
from the phases' transition matrices for square structures, Ipopt otherwise."""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from .._common import ipopt_converged
from .candidates import merged
from .dynamics import (
    CACHE,
    I_DHI,
    I_DLO,
    I_PSI3,
    I_R,
    I_TD,
    I_Z0,
    NC,
    NPAR,
    Deadline,
    phase_rhs,
    shoot_integrator,
    variational,
)
from .request import Request
from .result import Run

__all__ = ["IPOPT_REFINE", "NEWTON_FLOOR", "Refine", "refine_nlp", "refine_one"]

#: Ipopt options of the refinement of structures with more phases than conditions.
IPOPT_REFINE: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                "constr_viol_tol": 1e-12, "acceptable_tol": 1e-8,
                                "acceptable_constr_viol_tol": 1e-10, "max_iter": 150,
                                "mu_strategy": "adaptive", "mumps_mem_percent": 200,
                                "hessian_approximation": "limited-memory"}
NEWTON_FLOOR = 1e-10
"""Conditions met to this (rad, rad/s, m/s): the integrator's noise is about 5e-11."""

_RESET = np.diag([1.0, 1.0, 1.0, 1.0, 0.0])  # a bang phase sets the rudder: d(delta) = 0


def _terminal_rows(kind: str, terminal: str) -> list[int]:
    """The state entries the terminal conditions fix: psi, r (and v, delta ending straight)."""
    rows = [3, 2] + ([1] if terminal == "straight" else [])
    if terminal == "straight" and kind != "none":
        rows.append(4)
    return rows


def _symbolic_phase(kind: str, name: str, z: Any, T: Any, p: Any, F: ca.Function
                    ) -> tuple[Any, list[tuple[Any, float]]]:
    """One phase of the shooting NLP: the state at its end and its junction conditions
    ``(g, upper bound)`` (0: an equality, ``inf``: ``g >= 0``)."""
    typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
    bound = p[I_DHI] if s > 0 else p[I_DLO]
    R, Td = p[I_R], p[I_TD]
    zero = ca.MX(0.0)
    w, c, k = zero, zero, zero
    cons: list[tuple[Any, float]] = []
    if typ == "bang" and kind == "none":  # the rudder jumps to the bound
        z = ca.vertcat(z[:4], bound)
    if typ == "bang" and kind != "none":  # a rudder state must start at the bound
        cons.append((z[4] - bound, 0.0))
    if typ == "ramp":
        w = s * R
    if typ == "lag":
        c, k = bound, 1.0 / Td
        if kind == "ratelag":  # the lag's rate |c - delta|/T within R at its start
            cons.append((s * (c - z[4]) - Td * R, math.inf))
    z = F(x0=z, p=ca.vertcat(p[:NC], T, w, c, k))["xf"]
    if typ == "ramp":  # the rudder (and with a lag, the command) within the limit
        reach = s * bound - Td * R if kind == "ratelag" else s * bound
        cons.append((s * z[4] - reach, math.inf))
    return z, cons


class Refine:
    """Shooting on the phase durations with the control fixed per phase (built once per actuator
    kind, terminal condition and structure)."""

    def __init__(self, kind: str, terminal: str, structure: tuple[str, ...],
                 ipopt: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        self.kind, self.terminal, self.structure = kind, terminal, structure
        F = shoot_integrator()
        Tk = ca.MX.sym("T", len(structure))
        p = ca.MX.sym("p", NPAR)
        z = p[I_Z0:I_Z0 + 5]
        g: list[Any] = []
        ub: list[float] = []  # 0 equality, or an upper bound of 0 (lb -inf)
        for j, name in enumerate(structure):
            z, cons = _symbolic_phase(kind, name, z, Tk[j], p, F)
            g.extend(c for c, _ in cons)
            ub.extend(b for _, b in cons)
        rows = _terminal_rows(kind, terminal)
        g.append(z[3] - p[I_PSI3])
        g.extend(z[r] for r in rows[1:])
        ub.extend([0.0] * len(rows))
        self._ineq = np.array([b == math.inf for b in ub])
        self.n_terminal = len(rows)
        self._nlp = {"x": Tk, "p": p, "f": ca.sum1(Tk), "g": ca.vertcat(*g)}
        self._ipopt_opts = ipopt
        self._solver: Any = None
        self.build_time_s = time.perf_counter() - t0

    @property
    def square(self) -> bool:
        """As many equality conditions as phase durations: the structure fixes them."""
        return int(np.sum(~self._ineq)) == len(self.structure)

    def ipopt(self) -> tuple[Any, float]:
        """The Ipopt solver (built on first use) and the time (s) spent building it now."""
        if self._solver is not None:
            return self._solver, 0.0
        t0 = time.perf_counter()
        self._deadline = Deadline(len(self.structure), self._ineq.size, NPAR)
        self._solver = ca.nlpsol("tot_coupled_refine", "ipopt", self._nlp,
                                 {"print_time": False, "error_on_fail": False,
                                  "ipopt": self._ipopt_opts,
                                  "iteration_callback": self._deadline})
        spent = time.perf_counter() - t0
        self.build_time_s += spent
        return self._solver, spent

    def _before(self, req: Request, name: str, z: np.ndarray, D: np.ndarray,
                g: list[float], J: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """A phase's start: the rudder a bang sets (no rudder state), and the conditions at
        the start (a rudder state at the bound of its bang, a lag's rate within the limit)."""
        w, c, k, rudder = req.phase_controls(name)
        typ, s = name[:-1], (1.0 if name[-1] == "+" else -1.0)
        if typ == "bang" and self.kind == "none":
            return np.append(z[:4], rudder), _RESET @ D
        if typ == "bang":
            g.append(z[4] - req.bound(s))
            J.append(D[4].copy())
        if typ == "lag" and self.kind == "ratelag":
            g.append(s * (c - z[4]) - req.Td * req.R)
            J.append(-s * D[4].copy())
        return z, D

    def _after(self, req: Request, name: str, z: np.ndarray, D: np.ndarray,
               g: list[float], J: list[np.ndarray]) -> None:
        """A phase's end: a ramp must end within the limits."""
        if not name.startswith("ramp"):
            return
        s = 1.0 if name[-1] == "+" else -1.0
        reach = s * req.bound(s) - (req.Td * req.R if self.kind == "ratelag" else 0.0)
        g.append(s * z[4] - reach)
        J.append(s * D[4].copy())

    def residuals(self, req: Request, durations: np.ndarray, jac: bool = True
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        """The conditions ``g`` (ordered as in the NLP) and their Jacobian in the durations.

        ``g`` from the tight shooting integrator (1e-12); the Jacobian from the transition
        matrices of a looser variational integration (1e-9; Newton needs no more), chained
        phase by phase: ``dz_end/dT_j = Phi_P R_P ... Phi_{j+1} R_{j+1} f_j(z_end_j)`` with
        ``R`` the rudder reset of a bang phase."""
        F = shoot_integrator()
        V = variational(1, 1e-9)
        fr = phase_rhs()
        coef = req.vehicle.parameter_vector()
        P = len(self.structure)
        z = req.z0.copy()
        D = np.zeros((5, P))
        g: list[float] = []
        J: list[np.ndarray] = []
        for j, name in enumerate(self.structure):
            z, D = self._before(req, name, z, D, g, J)
            w, c, k, _ = req.phase_controls(name)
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
            self._after(req, name, z, D, g, J)
        for i, r in enumerate(_terminal_rows(self.kind, self.terminal)):
            g.append(z[r] - (req.psi3 if i == 0 else 0.0))
            J.append(D[r].copy())
        return np.array(g), (np.vstack(J) if jac else None)

    def newton(self, req: Request, durations: np.ndarray, max_iter: int = 40,
               deadline: float = math.inf) -> dict[str, Any]:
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
            if time.perf_counter() > deadline:
                status = "Newton: out of time"
                break
            step = np.linalg.lstsq(J[eq], -g[eq], rcond=None)[0]
            if not np.all(np.isfinite(step)):
                status = "Newton: singular Jacobian"
                break
            alpha, xn, gn, nn = self._line_search(req, x, step, norm)
            if alpha < 0.01:  # no more descent: at the integrator's noise floor, or stuck
                if norm <= NEWTON_FLOOR:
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
            if norm <= NEWTON_FLOOR:  # the integrator's accuracy: T to ~1e-10 relative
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

    def levenberg_marquardt(self, req: Request, durations: np.ndarray, max_iter: int = 60,
                            deadline: float = math.inf) -> dict[str, Any]:
        """Levenberg-Marquardt on the equality conditions, where Newton's method fails from a
        poor start (a fin lag much shorter than a mesh interval: the discovery's guess of the
        last, short lag phase is then ten times off and the Newton step, through the lag's
        exponential, a hundred times too long); no trial duration below ``-1e-3`` of the
        turn. Converged at the same residual floor as :meth:`newton`."""
        eq = ~self._ineq
        x = np.asarray(durations, dtype=float).copy()
        g, J = self.residuals(req, x)
        assert J is not None
        if not np.all(np.isfinite(g)):
            return {"durations": x, "status": "Levenberg-Marquardt: the start cannot be "
                    "integrated", "converged": False, "iterations": 0, "g": g}
        A = J[eq].T @ J[eq]
        mu = 1e-3
        status, it = "Levenberg-Marquardt: max_iter", 0
        while it < max_iter and float(np.max(np.abs(g[eq]))) > NEWTON_FLOOR:
            if time.perf_counter() > deadline:
                status = "Levenberg-Marquardt: out of time"
                break
            it += 1
            xn, _, mu = self._lm_step(req, x, g, J, A, mu)
            if xn is None:
                status = "Levenberg-Marquardt: no descent"
                break
            x = xn
            g, J = self.residuals(req, x)
            A = J[eq].T @ J[eq]
        norm = float(np.max(np.abs(g[eq])))
        if norm <= NEWTON_FLOOR:
            status = "Levenberg-Marquardt: converged"
        ok = norm <= NEWTON_FLOOR and bool(np.all(x >= -1e-12 * max(1.0, float(np.sum(x))))) \
            and (not np.any(self._ineq) or bool(np.all(g[self._ineq] <= 1e-10)))
        return {"durations": np.maximum(x, 0.0) if ok else x, "status": status,
                "converged": ok, "iterations": it, "residual": norm, "g": g}

    def _lm_step(self, req: Request, x: np.ndarray, g: np.ndarray, J: np.ndarray,
                 A: np.ndarray, mu: float) -> tuple[np.ndarray | None, np.ndarray, float]:
        """One accepted Levenberg-Marquardt step (the damping raised until the squared
        residual falls), or ``None``."""
        eq = ~self._ineq
        f = float(g[eq] @ g[eq])
        D = np.diag(np.maximum(np.diag(A), 1e-300))
        floor = -1e-3 * max(float(np.sum(np.abs(x))), 1e-3)
        while mu < 1e20:
            step = np.linalg.solve(A + mu * D, -J[eq].T @ g[eq])
            xn = x + step
            if np.all(np.isfinite(xn)) and np.all(xn >= floor):
                gn, _ = self.residuals(req, xn, jac=False)
                if np.all(np.isfinite(gn)) and float(gn[eq] @ gn[eq]) < f:
                    return xn, gn, max(mu / 3.0, 1e-12)
            mu *= 4.0
        return None, g, mu

    def _line_search(self, req: Request, x: np.ndarray, step: np.ndarray, norm: float
                     ) -> tuple[float, np.ndarray, np.ndarray, float]:
        """Backtracking on the residual's norm from ``x`` along ``step``: no wild steps (none
        longer than half the turn), and no trial duration below ``-1e-3`` of the turn (a
        phase integrated backwards in time grows like ``exp(t/T_delta)`` under a fin lag:
        such a trial costs the integrator its whole step budget)."""
        eq = ~self._ineq
        total = max(float(np.sum(np.abs(x))), 1e-3)
        big = float(np.max(np.abs(step)))
        alpha = 1.0 if big <= 0.5 * total else 0.5 * total / big
        shrink = step < 0.0
        if np.any(shrink):
            room = (x[shrink] + 1e-3 * total) / -step[shrink]
            alpha = min(alpha, max(float(np.min(room)), 0.0))
        while True:
            xn = x + alpha * step
            gn, _ = self.residuals(req, xn, jac=False)
            nn = float(np.max(np.abs(gn[eq])))
            if np.isfinite(nn) and (nn < (1.0 - 1e-4 * alpha) * norm or nn <= 1e-14):
                return alpha, xn, gn, nn
            alpha *= 0.5
            if alpha < 0.01:
                return alpha, xn, gn, nn

    def solve(self, req: Request, durations: np.ndarray, newton_only: bool = False,
              deadline: float = math.inf) -> dict[str, Any]:
        """Newton for a square structure (Levenberg-Marquardt where Newton fails), else (or
        when neither converges, unless ``newton_only``) Ipopt then a Newton polish; each
        stops at ``deadline`` (``time.perf_counter()`` s)."""
        t0 = time.perf_counter()
        if self.square or newton_only:
            out = self.newton(req, durations, deadline=deadline) if self.square else {
                "durations": durations, "status": "not square", "converged": False,
                "iterations": 0}
            if self.square and not out["converged"]:
                lm = self.levenberg_marquardt(req, durations, deadline=deadline)
                lm["iterations"] += out["iterations"]
                out = lm if lm["converged"] else out
            if out["converged"] or newton_only:
                out["time_s"] = time.perf_counter() - t0
                out["build_s"] = 0.0
                out["method"] = "newton"
                return out
        solver, build = self.ipopt()
        self._deadline.deadline = deadline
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
            pol = self.newton(req, x, deadline=deadline)
            if pol["converged"]:
                x = pol["durations"]
                it += pol["iterations"]
        return {"durations": x, "status": status, "converged": conv, "iterations": it,
                "time_s": time.perf_counter() - t0 - build, "build_s": build,
                "method": "ipopt"}


def refine_nlp(kind: str, terminal: str, structure: tuple[str, ...],
               user: tuple[tuple[str, Any], ...] = ()) -> tuple[Refine, float]:
    """The cached :class:`Refine` and the time (s) spent building it now."""
    key = ("refine", kind, terminal, structure, user)
    nlp = CACHE.get(key)
    if nlp is not None:
        return nlp, 0.0
    nlp = Refine(kind, terminal, structure, {**IPOPT_REFINE, **dict(user)})
    CACHE[key] = nlp
    return nlp, nlp.build_time_s


def _collapsed(structure: tuple[str, ...], D: np.ndarray) -> np.ndarray:
    """The phases to drop: those of zero duration, and two adjacent opposite ramps both shorter
    than 1e-5 T (they move the rudder by nothing and back: a no-op the refinement cannot shrink
    to zero, its Jacobian being singular there)."""
    tiny = D <= 1e-10 * max(float(np.sum(D)), 1e-300)
    short = D <= 1e-5 * float(np.sum(D))
    for i in range(len(structure) - 1):
        a_, b_ = structure[i], structure[i + 1]
        if (a_.startswith("ramp") and b_.startswith("ramp") and a_ != b_
                and short[i] and short[i + 1]):
            tiny[i] = tiny[i + 1] = True
    return tiny


def refine_one(req: Request, run: Run, structure: tuple[str, ...], durations: np.ndarray
               ) -> tuple[tuple[str, ...], dict[str, Any]]:
    """Refine one structure; phases that collapse to zero are dropped and it is re-solved."""
    rsol: dict[str, Any] = {}
    for _ in range(len(structure) + 1):
        nlp, b = refine_nlp(req.kind, req.terminal, structure, run.user)
        rsol = nlp.solve(req, durations, newton_only=run.warm, deadline=run.deadline)
        run.build += b + rsol["build_s"]
        run.add_time("refine_build_s", b + rsol["build_s"])
        run.add_time("refine_solve_s", rsol["time_s"])
        run.iterations += rsol["iterations"]
        D = rsol["durations"]
        tiny = _collapsed(structure, D)
        if not rsol["converged"] or not np.any(tiny) or len(structure) == 1:
            break
        run.info.setdefault("dropped", []).append(
            [n for n, k in zip(structure, tiny, strict=True) if k])
        structure, durations = merged(structure, D, ~tiny)
    return structure, rsol
