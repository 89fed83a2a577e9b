"""Verification of a refined turn (``docs/vehicle.md``, section 6, "Method" 3): the
independent re-integration and its defect at the turn's own scale, Pontryagin's conditions and
the collocation bound; and the loop over the candidate structures that keeps the verified one.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from tot_vehicle.model import VehicleState
from tot_vehicle.simulate import Simulation

from .candidates import candidates, mesh_interval, n_equalities
from .pmp import pmp_check
from .refine import refine_one
from .request import Request
from .result import CoupledTurnResult, Run

__all__ = ["COLLOCATION_SLACK", "DEFECT_TOL", "DEFECT_TOL_COLLOCATION", "defects",
           "refine_and_verify", "reintegrate"]

DEFECT_TOL = 1e-7
"""The relative re-integration defect of a refined turn."""
DEFECT_TOL_COLLOCATION = 1e-2
"""The relative re-integration defect of a collocation's own control (``refine=False``)."""
COLLOCATION_SLACK = 1e-9
"""The refined ``T*`` may exceed the collocation's ``T`` by this (relative)."""


def reintegrate(req: Request, structure: tuple[str, ...], durations: np.ndarray
                ) -> tuple[Simulation, float, dict[str, float]]:
    """The independent re-integration and its defect relative to the turn's scale."""
    sched = [(float(T), req.phase_controls(n)[3]) for n, T in zip(structure, durations,
                                                                   strict=True)]
    total = req.delay + float(np.sum(durations))
    sim = req.replay(sched, output_dt=total / 96.0)
    errs = defects(req, sim, sim.final)
    return sim, float(max(errs.values())), errs


def defects(req: Request, sim: Simulation, f: VehicleState) -> dict[str, float]:
    """The end state's misses of the target, each relative to the turn's own scale: the
    heading change or the heading excursion of ``sim`` if larger (a return to the start
    heading from a turning start), the peak rate and sway of ``sim``, the rudder limit."""
    excursion = float(np.max(np.abs(sim.psi - req.psi_start))) if sim.psi.size else 0.0
    scales = {"psi": max(abs(req.psi3 - req.psi_start), excursion, 1e-6),
              "r": max(float(np.max(np.abs(sim.r))), 1e-9),
              "v": max(float(np.max(np.abs(sim.v))), 1e-6 * req.vehicle.U0),
              "delta": req.dmax}
    errs = {"psi": abs(f.psi - req.psi3) / scales["psi"], "r": abs(f.r) / scales["r"]}
    if req.terminal == "straight":
        errs["v"] = abs(f.v) / scales["v"]
        if req.kind != "none":
            errs["delta"] = abs(f.delta) / scales["delta"]
    return {k: float(e) for k, e in errs.items()}



def refine_and_verify(req: Request, run: Run, structure: tuple[str, ...],
                      durations: np.ndarray, coll_T: float,
                      pulses: np.ndarray | None = None) -> CoupledTurnResult:
    """Refine each candidate structure (:func:`~.candidates.candidates`) and return the first
    verified result (with a rate limit: the shortest verified one), or the last failure."""
    info = run.info
    tol = run.defect_tol or DEFECT_TOL
    result: CoupledTurnResult | None = None
    best: CoupledTurnResult | None = None  # the shortest verified (rate-limited kinds)
    notes: list[str] = []
    verified: list[str] = []
    for struct, dur, label in candidates(req, tuple(structure), durations, pulses, info):
        if run.out_of_time():
            notes.append(f"({' '.join(struct)}, {label}): not tried, the time budget "
                         f"max_wall_time = {run.max_wall_time:g} s ran out")
            break
        st, rsol = refine_one(req, run, struct, dur)
        info["refine"] = {"status": rsol["status"], "iterations": rsol["iterations"],
                          "durations": rsol["durations"].tolist(), "warm_start": run.warm,
                          "method": rsol["method"], "candidate": label}
        if not rsol["converged"]:
            notes.append(f"({' '.join(struct)}, {label}): the refinement did not converge "
                         f"({rsol['status']})")
            result = run.failure(req, rsol["status"], "; ".join(notes),
                                 method="coupled-refined", coll_T=coll_T)
            continue
        result = _verify(req, run, st, rsol, coll_T, tol)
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
        result = run.failure(req, "Structure_Not_Refinable",
                             _not_refinable(req, structure, durations, info),
                             method="coupled-refined", coll_T=coll_T)
    return result


def _not_refinable(req: Request, structure: tuple[str, ...], durations: np.ndarray,
                   info: dict[str, Any]) -> str:
    why = (f"the discovered structure ({' '.join(structure)}) has fewer phases than the "
           f"{n_equalities(req.kind, req.terminal, tuple(structure))} conditions a "
           "refinement must meet")
    h_mesh = mesh_interval(info, durations)
    if req.R is not None and h_mesh is not None:
        why += (f" (a ramp between the rudder bounds takes (hi - lo)/R = "
                f"{(req.hi - req.lo) / req.R:.3g} s, against a collocation interval of "
                f"{h_mesh:.3g} s)")
    return why


def _verify(req: Request, run: Run, structure: tuple[str, ...], rsol: dict[str, Any],
            coll_T: float, defect_tol: float) -> CoupledTurnResult:
    """Re-integration defect, Pontryagin (where it applies) and the collocation bound."""
    info = run.info
    D = rsol["durations"]
    t0 = time.perf_counter()
    sim, defect, errs = reintegrate(req, structure, D)
    info["timings"]["reintegrate_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pmp = pmp_check(req, structure, D)
    info["timings"]["pmp_s"] = time.perf_counter() - t0
    info["pmp"] = pmp
    info["defect_parts"] = errs
    T = float(np.sum(D))
    problems = []
    if not defect <= defect_tol:
        problems.append(f"re-integration defect {defect:.2e} above {defect_tol:.1e}")
    if pmp["applicable"] and not pmp["ok"]:
        problems.append(pmp["message"])
    if math.isfinite(coll_T) and T > coll_T * (1.0 + COLLOCATION_SLACK):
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
    total = (f"T* = {req.delay + T:.12g} s (the dead time {req.delay:.6g} s, then the turn "
             f"{T:.12g} s)" if req.delay > 0.0 else f"T* = {T:.12g} s")
    msg = (f"refined ({' '.join(structure)}): {total}; "
           + ("; ".join(checked) if ok else "NOT verified: " + "; ".join(problems)))
    info["timings"]["total_s"] = time.perf_counter() - run.t_start
    return run.result(req, structure, D, success=ok, status=rsol["status"], message=msg,
                      method="coupled-refined", defect=defect, defect_tol=defect_tol, sim=sim,
                      coll_T=coll_T)
