"""Solve one benchmark case by every method and check the agreement (worker side).

:func:`run_case` is a plain module-level function of picklable arguments, so it runs the same
in-process, in a :class:`concurrent.futures.ProcessPoolExecutor` worker or on a Dask worker.
Numeric solvers are built once per process and re-used (:func:`get_solver`).

Methods and the checks behind the exit status (:class:`Tolerances`):

- ``plan``: :func:`tot_closedform.plan`, the exact optimum ``T*`` (reference of every error).
- ``paper``: the paper's three-period equations (:func:`tot_closedform.paper.paper_trajectory`,
  errata corrected) with the cruise at ``r1 = r_max``. A *short* move (``ShortMoveError``) and
  every move without a rate limit (the paper's ``r1*`` is then the terminal rate, reached only
  as ``t -> inf``: no move is long) is handed to the numeric solver, as the paper prescribes
  (Section 3.4), and marked so (``paper_source``). Check: long moves ``|T - T*|/T* <= 1e-12``.
- ``multiphase``: :class:`tot_numeric.MinTimeSolver` ``method="multiphase"``. Check: converged
  and ``|T - T*|/T* <= 1e-8``.
- ``coll<N>``: single-phase collocation with ``N`` intervals. Check: Ipopt converged (the
  re-integration defect is recorded, not checked: a coarse grid drifts between its nodes) and
  never shorter
  than ``T*`` beyond its discretisation tolerance, ``(T - T*)/T* >= -c/N^2`` (DESIGN.md
  section 5: the error is about 0.5 to 1.5/N^2; ``c = 2``).

A wrong result can be injected for the tests and for CI drills (:func:`parse_inject`).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass
from typing import Any

from .cases import Case

__all__ = ["Tolerances", "get_solver", "parse_inject", "run_case", "INJECT_ENV"]

#: Environment variable with injected relative perturbations, e.g. ``"multiphase=1e-3"``.
INJECT_ENV = "TOT_BENCH_INJECT"


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of the exit status (relative arrival-time errors against ``plan()``)."""

    multiphase: float = 1e-8
    paper: float = 1e-12
    collocation_c: float = 2.0

    def collocation(self, n: int) -> float:
        """Allowed shortfall ``c/N^2`` of collocation with ``N`` intervals."""
        return self.collocation_c / float(n) ** 2

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def parse_inject(spec: str | None) -> dict[str, float]:
    """``"multiphase=1e-3,coll50=-0.1"`` -> ``{"multiphase": 1e-3, "coll50": -0.1}``: the
    arrival time of that method is multiplied by ``1 + value`` before the checks (methods:
    ``plan``, ``paper``, ``multiphase``, ``coll<N>``, or ``coll`` for every N)."""
    out: dict[str, float] = {}
    for part in (spec or "").split(","):
        part = part.strip()
        if not part:
            continue
        k, _, v = part.partition("=")
        out[k.strip()] = float(v)
    return out


def env_inject() -> dict[str, float]:
    return parse_inject(os.environ.get(INJECT_ENV))


_SOLVERS: dict[tuple[str, int | None], Any] = {}
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def get_solver(method: str, intervals: int | None = None) -> Any:
    """A per-process cached :class:`tot_numeric.MinTimeSolver` (built on first use)."""
    key = (method, intervals)
    s = _SOLVERS.get(key)
    if s is None:
        from tot_numeric import MinTimeSolver

        s = MinTimeSolver(method, intervals=intervals, prebuild=False)
        _SOLVERS[key] = s
    return s


def _rel(T: float, ref: float) -> float:
    if not (math.isfinite(T) and math.isfinite(ref)) or ref == 0.0:
        return math.nan
    return (T - ref) / ref


def _perturb(T: float, name: str, inject: dict[str, float]) -> float:
    eps = inject.get(name)
    if eps is None and name.startswith("coll"):
        eps = inject.get("coll")
    return T if eps is None else T * (1.0 + eps)


def _numeric(row: dict[str, Any], prefix: str, solver: Any, model: Any, case: Case) -> Any:
    t0 = time.perf_counter()
    try:
        res = solver.solve(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max,
                           initial_guess=None if case.guess == "plan" else case.guess)
    except Exception as exc:  # a crash is a failed method, not a crashed benchmark
        row[f"T_{prefix}"] = math.nan
        row[f"{prefix}_success"] = False
        row[f"{prefix}_status"] = f"error: {type(exc).__name__}: {exc}"[:200]
        row[f"{prefix}_wall_s"] = time.perf_counter() - t0
        return None
    row[f"T_{prefix}"] = float(res.duration)
    row[f"{prefix}_success"] = bool(res.success)
    row[f"{prefix}_status"] = str(res.status)
    row[f"{prefix}_iterations"] = int(res.iterations)
    row[f"{prefix}_solve_s"] = float(res.solve_time_s)
    row[f"{prefix}_build_s"] = float(res.build_time_s)
    row[f"{prefix}_defect"] = float(res.defect)
    row[f"{prefix}_wall_s"] = time.perf_counter() - t0
    if prefix == "multiphase":
        row["multiphase_structure"] = "/".join(res.structure)
    return res


def run_case(case: Case, model: Any, tolerances: Tolerances | None = None,
             inject: dict[str, float] | None = None) -> dict[str, Any]:
    """Solve ``case`` for ``model`` by every selected method; return one flat result row.

    The row holds the case, the arrival times ``T_<method>`` (s), relative errors
    ``rel_<method>`` against ``T_plan``, compute times (s), solver statuses and ``failures``:
    a list of human-readable check failures (empty when every check passed)."""
    from tot_closedform import plan

    tol = tolerances or Tolerances()
    inject = env_inject() if inject is None else inject
    row: dict[str, Any] = case.to_dict()
    row.pop("intervals", None)
    row["intervals"] = ",".join(str(n) for n in case.intervals)
    failures: list[str] = []

    # ---- closed form (the reference)
    try:
        tr = plan(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
    except Exception as exc:
        row["T_plan"] = math.nan
        row["failures"] = [f"plan() raised {type(exc).__name__}: {exc}"]
        return row
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        plan(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
        ts.append(time.perf_counter() - t0)
    ts.sort()
    row["plan_time_s"] = ts[len(ts) // 2]
    row["T_plan"] = _perturb(float(tr.duration), "plan", inject)
    row["plan_switch_times"] = ";".join(f"{s:.12g}" for s in tr.switch_times)
    row["plan_cruises"] = bool(tr.cruises)
    Tref = row["T_plan"]

    # ---- multiphase
    mp = None
    if case.multiphase:
        mp = _numeric(row, "multiphase", get_solver("multiphase"), model, case)
        row["T_multiphase"] = _perturb(row["T_multiphase"], "multiphase", inject)
        row["rel_multiphase"] = _rel(row["T_multiphase"], Tref)
        if not row["multiphase_success"]:
            failures.append(f"multiphase did not converge ({row['multiphase_status']})")
        elif not abs(row["rel_multiphase"]) <= tol.multiphase:
            failures.append(f"multiphase |rel err| {abs(row['rel_multiphase']):.3g} > "
                            f"{tol.multiphase:g}")

    # ---- the paper's equations
    if case.paper:
        _paper(row, case, model, tol, inject, failures, mp)

    # ---- collocation at each N
    for n in case.intervals:
        p = f"coll{n}"
        _numeric(row, p, get_solver("collocation", n), model, case)
        row[f"T_{p}"] = _perturb(row[f"T_{p}"], p, inject)
        row[f"rel_{p}"] = _rel(row[f"T_{p}"], Tref)
        # collocation: Ipopt must converge; its re-integration defect is reported, not
        # checked (constraints hold only at the nodes: a coarse grid drifts, DESIGN.md 5)
        if row[f"{p}_status"] not in _CONVERGED:
            failures.append(f"collocation N={n}: Ipopt did not converge "
                            f"({row[f'{p}_status']})")
        elif not row[f"rel_{p}"] >= -tol.collocation(n):
            failures.append(f"collocation N={n} shorter than T* by {-row[f'rel_{p}']:.3g} > "
                            f"{tol.collocation(n):.3g}")
    row["failures"] = failures
    return row


def _paper(row: dict[str, Any], case: Case, model: Any, tol: Tolerances,
           inject: dict[str, float], failures: list[str], mp: Any) -> None:
    from tot_closedform.paper import ShortMoveError, paper_trajectory

    def numeric(reason: str) -> None:
        row["paper_source"] = f"numeric ({reason})"
        if mp is None:
            res = _numeric(row, "paper_numeric", get_solver("multiphase"), model, case)
            T = row.pop("T_paper_numeric")
            ok = res is not None and res.success
        else:
            T, ok = row["T_multiphase"], row["multiphase_success"]
        row["T_paper"] = T
        row["rel_paper"] = _rel(T, row["T_plan"])
        if not ok:
            failures.append("paper: short move handed to tot_numeric, which did not converge")
        elif not abs(row["rel_paper"]) <= tol.multiphase:
            failures.append(f"paper (numeric) |rel err| {abs(row['rel_paper']):.3g} > "
                            f"{tol.multiphase:g}")

    if case.r_max is None:
        numeric("short: no rate limit, r1* = r_inf")
        return
    t0 = time.perf_counter()
    try:
        pt = paper_trajectory(model, 0.0, case.dpsi, case.r0, case.r3, r1=case.r_max)
    except ShortMoveError:
        numeric("short move")
        return
    except Exception as exc:  # e.g. a = 0: the paper's forms divide by a
        row["paper_source"] = f"n/a ({type(exc).__name__})"
        row["T_paper"] = math.nan
        row["rel_paper"] = math.nan
        return
    row["paper_time_s"] = time.perf_counter() - t0
    row["paper_source"] = "paper eq. 23-33"
    row["T_paper"] = _perturb(float(pt.duration), "paper", inject)
    row["rel_paper"] = _rel(row["T_paper"], row["T_plan"])
    if not abs(row["rel_paper"]) <= tol.paper:
        failures.append(f"paper eq. 23-33 |rel err| {abs(row['rel_paper']):.3g} > {tol.paper:g}")
