"""The turn on a zero-order-hold grid: the rudder command piecewise constant on multiples of
the control period (``sample_time``), so no command lasts less than one period
(``docs/vehicle.md``, section 6, "Sampled commands").

With ``h`` the period and ``T*`` the continuous optimum (solved and verified first: the lower
bound), the sampled turn lasts ``N h`` after any dead time, ``N`` the smallest number of
periods from ``ceil(T*/h)`` on for which a schedule is found. The schedule searched on ``N``
periods is the continuous one stretched over them: each period inside one of its phases keeps
that phase's bound, the periods within 3 (then 8) periods of a switch and the last ones are
free, solved (Ipopt, single shooting over the merged segments, CVODES with its sensitivities)
for the terminal conditions nearest the stretched schedule's own mean (least squares). Every
command change, the return to 0 at the end included, is on the grid. Verified like the rest:
the commands replayed through the whole actuator by :func:`tot_vehicle.simulate`, the defect
at the turn's scale; ``N h >= T*`` by construction, and ``N = ceil(T*/h)`` is the shortest grid
duration there is (one period less is shorter than ``T*``). An ideal rudder and a fin lag
(with any sign, command limits and dead time); not a rate limit
(:data:`RATE_LIMIT_UNSUPPORTED`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from .._common import ipopt_converged
from .dynamics import CACHE, NC, Deadline, shoot_integrator
from .request import Request
from .result import CoupledTurnResult, Run
from .verify import DEFECT_TOL, defects

__all__ = ["IPOPT_SAMPLED", "MAX_SAMPLES", "RATE_LIMIT_UNSUPPORTED", "sampled_turn"]

#: Ipopt options of the sampled turn's NLP (the caller's override them).
IPOPT_SAMPLED: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                 "constr_viol_tol": 1e-12, "acceptable_tol": 1e-8,
                                 "acceptable_constr_viol_tol": 1e-11, "max_iter": 300,
                                 "mu_strategy": "adaptive", "mumps_mem_percent": 200,
                                 "hessian_approximation": "limited-memory"}
MAX_SAMPLES = 20000
"""The most control periods a sampled turn may have."""
RATE_LIMIT_UNSUPPORTED = (
    "sample_time is not available with a rudder rate limit: under a zero-order hold a "
    "rate-limited rudder's period map is not smooth in its command (the ramp ends inside the "
    "period or not), and no solve of it converged (REMUS 60 deg at 40 deg/s, periods of 0.02 "
    "and 0.1 s); solve without sample_time, or without the rate limit")
"""The reason a rate-limited ``sample_time`` request is a failed result."""
_EXTRA = 6  # grids tried beyond ceil(T*/h)
_SNAP = 1e-7  # a command within this (relative to the travel) of a bound is on it


def _run_map(kind: str) -> ca.Function:
    """``z_next = phi(z, u, dt, q)``: the rudder command ``u`` (rad) held for ``dt`` seconds,
    ``q = (coefficients, T_delta)``: the rudder set to it (no actuator state) or its fin lag
    towards it."""
    key = ("zoh", kind)
    F = CACHE.get(key)
    if F is not None:
        return F
    z = ca.MX.sym("z", 5)
    u = ca.MX.sym("u")
    dt = ca.MX.sym("dt")
    q = ca.MX.sym("q", NC + 1)
    S = shoot_integrator()
    if kind == "none":
        out = S(x0=ca.vertcat(z[:4], u), p=ca.vertcat(q[:NC], dt, 0.0, u, 0.0))["xf"]
    else:
        out = S(x0=z, p=ca.vertcat(q[:NC], dt, 0.0, u, 1.0 / q[NC]))["xf"]
    F = ca.Function(f"tot_coupled_zoh_{kind}", [z, u, dt, q], [out])
    CACHE[key] = F
    return F


def _reference(req: Request, cont: CoupledTurnResult, h: float, N: int) -> np.ndarray:
    """The continuous optimum's turn stretched onto ``N`` periods: its mean rudder target over
    each period (at a bound inside a phase, between the bounds where it switches)."""
    turn = cont.phases[1:] if cont.dead_time > 0.0 else cont.phases
    T = float(sum(p.duration for p in turn))
    s = N * h / T
    starts = (np.array([p.t_start for p in turn]) - req.delay) * s
    ends = starts + np.array([p.duration for p in turn]) * s
    cmds = np.array([p.command for p in turn])
    edges = np.arange(N + 1) * h
    U = np.empty(N)
    for k in range(N):
        a, b = edges[k], edges[k + 1]
        overlap = np.clip(np.minimum(ends, b) - np.maximum(starts, a), 0.0, None)
        U[k] = float(overlap @ cmds) / h
    tol = 1e-12 * (req.hi - req.lo)  # (a period inside one phase: its command, not a sum)
    U = np.where(U >= req.hi - tol, req.hi, np.where(U <= req.lo + tol, req.lo, U))
    return np.clip(U, req.lo, req.hi)


def _free(ref: np.ndarray, req: Request, width: int) -> np.ndarray:
    """The periods whose command is solved for: within ``width`` periods of a switch of the
    reference (a period whose reference is not on a bound) and the last ``width`` ones (where
    the turn ends); the others keep the reference's bound."""
    N = ref.size
    inside = (ref > req.lo) & (ref < req.hi)
    free = np.zeros(N, dtype=bool)
    for k in np.flatnonzero(inside):
        free[max(0, k - width):k + width + 1] = True
    free[max(0, N - width - 1):] = True
    return free


def _segments(U: np.ndarray, free: np.ndarray) -> list[tuple[int, int, bool]]:
    """``(first period, periods, free)``: each free period alone, runs of equal fixed commands
    merged (one integration each)."""
    out: list[tuple[int, int, bool]] = []
    for k in range(U.size):
        if not free[k] and out and not out[-1][2] and U[out[-1][0]] == U[k]:
            out[-1] = (out[-1][0], out[-1][1] + 1, False)
        else:
            out.append((k, 1, bool(free[k])))
    return out


def _solve_free(req: Request, run: Run, h: float, ref: np.ndarray, free: np.ndarray
                ) -> dict[str, Any]:
    """The commands of the free periods that meet the terminal conditions, nearest the
    reference (least squares), the others held at theirs: Ipopt on the single-shooting NLP
    of the merged segments (exact CVODES, its sensitivities)."""
    t0 = time.perf_counter()
    F = _run_map(req.kind)
    q = ca.DM(np.concatenate([req.vehicle.parameter_vector(), [req.Td or 1.0]]))
    nf = int(free.sum())
    Uf = ca.MX.sym("U", nf)
    z: Any = ca.DM(req.z0)
    j = 0
    for k, n, is_free in _segments(ref, free):
        u = Uf[j] if is_free else float(ref[k])
        j += is_free
        z = F(z, u, n * h, q)
    term = [z[3] - req.psi3, z[2]]
    if req.terminal == "straight":
        term.append(z[1])
        if req.kind != "none":
            term.append(z[4])
    g = ca.vertcat(*term)
    deadline = Deadline(nf, g.size1(), 0)
    deadline.deadline = run.deadline
    solver = ca.nlpsol("tot_coupled_sampled", "ipopt",
                       {"x": Uf, "f": ca.sumsqr((Uf - ref[free]) / (req.hi - req.lo)), "g": g},
                       {"print_time": False, "error_on_fail": False,
                        "ipopt": {**IPOPT_SAMPLED, **dict(run.user)},
                        "iteration_callback": deadline})
    try:
        sol = solver(x0=ref[free], lbx=req.lo, ubx=req.hi, lbg=0.0, ubg=0.0)
    except RuntimeError as exc:  # CVODES gave up inside Ipopt's evaluations
        return {"converged": False, "status": "integrator failure: "
                + (str(exc).strip().splitlines() or ["?"])[-1][-120:], "iterations": 0,
                "time_s": time.perf_counter() - t0}
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    U = ref.copy()
    U[free] = np.asarray(sol["x"]).ravel()
    return {"converged": ipopt_converged(status) and bool(stats.get("success", False)),
            "status": status, "U": U, "iterations": int(stats.get("iter_count", 0)),
            "time_s": time.perf_counter() - t0}


def _kind(req: Request, u: float) -> str:
    lag = req.kind in ("lag", "ratelag")
    if u == req.hi:
        return "lag+" if lag else "bang+"
    if u == req.lo:
        return "lag-" if lag else "bang-"
    return "hold"


def _runs(req: Request, U: np.ndarray, h: float
          ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """The phases of a sampled schedule: runs of equal commands, each a multiple of ``h``."""
    kinds: list[str] = []
    counts: list[int] = []
    cmds: list[float] = []
    for u in U:
        if cmds and u == cmds[-1]:
            counts[-1] += 1
            continue
        kinds.append(_kind(req, float(u)))
        counts.append(1)
        cmds.append(float(u))
    return tuple(kinds), np.array(counts) * h, np.array(cmds)


def _snapped(req: Request, U: np.ndarray) -> np.ndarray:
    tol = _SNAP * (req.hi - req.lo)
    U = np.clip(U, req.lo, req.hi)
    U = np.where(U >= req.hi - tol, req.hi, U)
    return np.where(U <= req.lo + tol, req.lo, U)


def sampled_turn(req: Request, run: Run, cont: CoupledTurnResult, h: float
                 ) -> CoupledTurnResult:
    """The turn with the rudder command held over each control period ``h`` (s) (module
    docstring), from the verified continuous optimum ``cont``."""
    info = run.info
    info["sample_time"] = h
    info["continuous"] = {"duration": cont.duration, "structure": cont.structure,
                          "message": cont.message}
    if not cont.success:
        return replace(cont, message="sample_time: the continuous optimum (the lower bound of "
                       f"the sampled turn) was not verified: {cont.message}", info=info)
    T_cont = cont.duration - req.delay
    n0 = max(1, math.ceil(T_cont / h * (1.0 - 1e-12)))
    if n0 > MAX_SAMPLES:
        return run.failure(req, "Too_Many_Samples", f"sample_time = {h:g} s: the turn "
                           f"(T* = {T_cont:.6g} s) takes {n0} periods, more than "
                           f"{MAX_SAMPLES}", method="coupled-sampled")
    tol = run.defect_tol or DEFECT_TOL
    notes: list[str] = []
    for N in range(n0, n0 + _EXTRA):
        if run.out_of_time():
            notes.append(f"N = {N}: not tried, the time budget max_wall_time = "
                         f"{run.max_wall_time:g} s ran out")
            break
        res = _attempt(req, run, cont, h, N, n0, tol)
        if isinstance(res, CoupledTurnResult):
            if notes:
                info["sampled_failed"] = notes
            return res
        notes.append(f"N = {N} ({N * h:.6g} s): {res}")
    return run.failure(req, "Sampled_Not_Found", f"sample_time = {h:g} s: no schedule on "
                       f"{n0} to {n0 + _EXTRA - 1} periods (the continuous T* = "
                       f"{T_cont:.10g} s): " + "; ".join(notes), method="coupled-sampled")


def _attempt(req: Request, run: Run, cont: CoupledTurnResult, h: float, N: int, n0: int,
             tol: float) -> CoupledTurnResult | str:
    """One grid of ``N`` periods (the free periods within 3, then 8 periods of a switch): the
    verified result, or why not."""
    ref = _reference(req, cont, h, N)
    why = ""
    for width in (3, 8):
        sol = _solve_free(req, run, h, ref, _free(ref, req, width))
        run.add_time("sampled_solve_s", sol["time_s"])
        run.iterations += sol["iterations"]
        if sol["converged"]:
            return _verified(req, run, cont, h, N, n0, tol, sol)
        why = f"no schedule found ({sol['status']}, {width} periods about each switch free)"
        if run.out_of_time():
            break
    return why


def _verified(req: Request, run: Run, cont: CoupledTurnResult, h: float, N: int, n0: int,
              tol: float, sol: dict[str, Any]) -> CoupledTurnResult | str:
    """The schedule replayed through the whole actuator; the result if it lands."""
    U = _snapped(req, sol["U"])
    structure, durations, cmds = _runs(req, U, h)
    t0 = time.perf_counter()
    sim = req.replay([(h, float(u)) for u in U], output_dt=max(h / 4.0, (req.delay + N * h)
                                                                   / 2000.0))
    run.add_time("reintegrate_s", time.perf_counter() - t0)
    errs = defects(req, sim, sim.final)
    defect = float(max(errs.values()))
    run.info["defect_parts"] = errs
    if not defect <= tol:
        return f"re-integration defect {defect:.2e} above {tol:.1e}"
    T = req.delay + N * h
    where = ("the shortest grid duration: one period less is shorter than T*" if N == n0
             else f"{n0} to {N - 1} periods found no schedule")
    msg = (f"sampled every {h:g} s: {N} commands, T = {T:.12g} s >= the continuous T* = "
           f"{cont.duration:.12g} s (verified); N = {N} ({where}); re-integration defect "
           f"{defect:.1e} (relative, tol {tol:.0e}); Pontryagin not checked (a sampled "
           "control is not bang-bang)")
    return run.result(req, structure, durations, success=True, status=sol["status"],
                      message=msg, method="coupled-sampled", defect=defect, defect_tol=tol,
                      sim=sim, coll_T=cont.collocation_duration, rudders=cmds)
