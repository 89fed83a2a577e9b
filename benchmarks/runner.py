"""Solve one benchmark case by every method (worker side) and check the agreement.

Two steps, kept apart so that a resumed run is checked against the tolerances of the run that
reports it, never against those of the run that measured it:

- :func:`measure_case` solves the case by every method and returns one flat row of
  measurements (arrival times, statuses, compute times). It is a plain module-level function of
  picklable arguments, so it runs the same in-process, in a process-pool worker or on a Dask
  worker. This row is what the results file (JSONL) records. Numeric solvers are built once per
  process and re-used (:func:`get_solver`).
- :func:`evaluate` adds the relative errors and the list of failed checks (:class:`Tolerances`)
  to a measured row, after an optional injected perturbation (:func:`parse_inject`, for tests and
  CI drills: the record itself stays true).

Methods and the checks behind the exit status:

- ``plan``: :func:`tot_closedform.plan`, the exact optimum ``T*`` (reference of every error).
- ``paper``: the paper's three-period equations (:func:`tot_closedform.paper.paper_trajectory`,
  errata corrected) with the cruise at ``r1 = r_max``. A *short* move (``ShortMoveError``) and
  every move without a rate limit (the paper's ``r1*`` is then the terminal rate, reached only
  as ``t -> inf``: no move is long) is handed to the numeric solver, as the paper prescribes
  (Section 3.4), and marked so (``paper_source``). Check: long moves ``|T - T*|/T* <= 1e-12``.
- ``multiphase``: :class:`tot_numeric.MinTimeSolver` ``method="multiphase"``. Check: success
  and ``|T - T*|/T* <= 1e-8``.
- ``coll<N>``: single-phase collocation with ``N`` intervals. Check: Ipopt converged (the
  re-integration defect is recorded, not checked: a coarse grid drifts between its nodes) and
  never shorter than ``T*`` beyond its discretisation tolerance, ``(T - T*)/T* >= -c/N^2``
  (``docs/numeric.md``: the error is about 0.5 to 1.5/N^2; ``c = 2``).

The relative error of a zero move (``T* = 0``: the start state is the target, rest to rest at
``dpsi = 0``) is 0 when the method also returns ``T = 0`` exactly and ``+inf`` otherwise: every
method must recognise that nothing is to be done.

An interrupted solve is never measured: :func:`measure_case` raises ``KeyboardInterrupt`` when
SIGINT arrived during the case (:mod:`benchmarks.interrupt`) or a solve reports an interrupt.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass
from typing import Any

from tot_closedform.timing import time_call

from . import interrupt
from .cases import Case

__all__ = ["Tolerances", "get_solver", "parse_inject", "env_inject", "measure_case",
           "evaluate", "paper_construction", "preload", "INJECT_ENV", "INJECTABLE"]

#: Environment variable with injected relative perturbations, e.g. ``"multiphase=1e-3"``.
INJECT_ENV = "TOT_BENCH_INJECT"
#: Method names an injection may name (``coll<N>`` for one N, ``coll`` for every N).
INJECTABLE = ("plan", "paper", "multiphase", "coll")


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
    ``plan``, ``paper``, ``multiphase``, ``coll<N>``, or ``coll`` for every N).

    Raises
    ------
    ValueError
        A part is not ``METHOD=NUMBER`` with a known method and a finite number.
    """
    out: dict[str, float] = {}
    for part in (spec or "").split(","):
        part = part.strip()
        if not part:
            continue
        k, eq, v = part.partition("=")
        k = k.strip()
        known = k in INJECTABLE or (k.startswith("coll") and k[4:].isdigit())
        try:
            val = float(v)
        except ValueError:
            val = math.nan
        if not eq or not known or not math.isfinite(val):
            raise ValueError(f"bad injection {part!r}: expected METHOD=NUMBER with METHOD one "
                             f"of {', '.join(INJECTABLE)}, coll<N>, and a finite NUMBER")
        out[k] = val
    return out


def env_inject() -> dict[str, float]:
    return parse_inject(os.environ.get(INJECT_ENV))


_SOLVERS: dict[tuple[Any, ...], Any] = {}
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def get_solver(method: str, intervals: int | None = None,
               ipopt: tuple[tuple[str, Any], ...] = ()) -> Any:
    """A per-process cached :class:`tot_numeric.MinTimeSolver` (built on first use) with the
    Ipopt options ``ipopt`` (``(name, value)`` pairs)."""
    key = (method, intervals, tuple(ipopt))
    s = _SOLVERS.get(key)
    if s is None:
        from tot_numeric import MinTimeSolver

        s = MinTimeSolver(method, intervals=intervals, prebuild=False,
                          ipopt_options=dict(ipopt) or None)
        _SOLVERS[key] = s
    return s


def preload() -> None:
    """Import every module :func:`measure_case` needs, before any case runs.

    Importing a module runs code (dataclass and namedtuple creation ``exec`` their methods);
    a Ctrl-C that lands there is still caught, but CPython (3.11) then remembers an
    "unhandled" KeyboardInterrupt and ends the process by SIGINT (status -2) instead of with
    the exit status 130 that ``tot-bench`` returns. With the imports done first, Ctrl-C lands
    in solver code."""
    import tot_closedform.errors  # noqa: F401
    import tot_closedform.paper  # noqa: F401
    import tot_numeric  # noqa: F401


def paper_construction(model: Any, psi0: float, psi3: float, r0: float, r3: float,
                       r1: float) -> Any:
    """The paper's three-period trajectory cruising at ``r1`` (rad/s), the one place the
    benchmark calls :func:`tot_closedform.paper.paper_trajectory` (keywords: the cruise rate
    is a keyword argument of the library)."""
    from tot_closedform.paper import paper_trajectory

    return paper_trajectory(model, psi0, psi3, r0=r0, r3=r3, r1=r1)


def _rel(T: float, ref: float) -> float:
    """``(T - ref)/ref``; for ``ref == 0`` (a zero move) 0 if ``T == 0`` else ``+-inf``."""
    if not (math.isfinite(T) and math.isfinite(ref)):
        return math.nan
    if ref == 0.0:
        return 0.0 if T == 0.0 else math.copysign(math.inf, T)
    return (T - ref) / ref


def _numeric(row: dict[str, Any], prefix: str, solver: Any, model: Any, case: Case) -> Any:
    t0 = time.perf_counter()
    try:
        res = solver.solve(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max,
                           initial_guess=None if case.guess == "plan" else case.guess)
    except Exception as exc:  # a crash is a failed method, not a crashed benchmark
        interrupt.checkpoint()  # ... unless it was an interrupt in disguise
        if interrupt.is_interrupt_status("", str(exc)):
            raise KeyboardInterrupt from exc
        row[f"T_{prefix}"] = math.nan
        row[f"{prefix}_success"] = False
        row[f"{prefix}_status"] = f"error: {type(exc).__name__}: {exc}"[:200]
        row[f"{prefix}_wall_s"] = time.perf_counter() - t0
        return None
    interrupt.checkpoint()  # CasADi swallows an interrupt: never record that solve
    if interrupt.is_interrupt_status(str(res.status), str(getattr(res, "message", ""))):
        raise KeyboardInterrupt
    row[f"T_{prefix}"] = float(res.duration)
    row[f"{prefix}_success"] = bool(res.success)
    row[f"{prefix}_status"] = str(res.status)
    row[f"{prefix}_message"] = str(res.message)[:300]
    row[f"{prefix}_iterations"] = int(res.iterations)
    row[f"{prefix}_solve_s"] = float(res.solve_time_s)
    row[f"{prefix}_build_s"] = float(res.build_time_s)
    row[f"{prefix}_defect"] = float(res.defect)
    row[f"{prefix}_wall_s"] = time.perf_counter() - t0
    if prefix == "multiphase":
        row["multiphase_structure"] = "/".join(res.structure)
    return res


def measure_case(case: Case, model: Any) -> dict[str, Any]:
    """Solve ``case`` for ``model`` by every selected method; return one flat row.

    The row holds the case (``Case.to_dict``), the arrival times ``T_<method>`` (s), solver
    statuses, ``<method>_success``, compute times (s) and, for the paper, ``paper_source``.
    ``plan_error`` is set (and nothing else measured) when ``plan()`` raised.

    Raises
    ------
    KeyboardInterrupt
        SIGINT arrived during the case: nothing of it is returned.
    """
    from tot_closedform import plan

    row: dict[str, Any] = case.to_dict()
    row.pop("intervals", None)
    row["intervals"] = ",".join(str(n) for n in case.intervals)

    # ---- closed form (the reference)
    try:
        tr = plan(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
    except Exception as exc:
        row["T_plan"] = math.nan
        row["plan_error"] = f"plan() raised {type(exc).__name__}: {exc}"
        return row
    row["plan_time_s"] = time_call(
        lambda: plan(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max), repeats=5).wall_s
    row["T_plan"] = float(tr.duration)
    row["plan_switch_times"] = ";".join(f"{s:.12g}" for s in tr.switch_times)
    row["plan_cruises"] = bool(tr.cruises)

    ipopt = case.ipopt
    if case.multiphase:
        _numeric(row, "multiphase", get_solver("multiphase", None, ipopt), model, case)
    if case.paper:
        _measure_paper(row, case, model)
    for n in case.intervals:
        _numeric(row, f"coll{n}", get_solver("collocation", n, ipopt), model, case)
    interrupt.checkpoint()
    return row


def _measure_paper(row: dict[str, Any], case: Case, model: Any) -> None:
    from tot_closedform.errors import ShortMoveError

    def numeric(reason: str) -> None:
        row["paper_source"] = f"numeric ({reason})"
        if not case.multiphase:  # the paper's numeric hand-off needs its own solve
            _numeric(row, "paper_numeric", get_solver("multiphase", None, case.ipopt), model,
                     case)
            row["T_paper"] = row.pop("T_paper_numeric")

    if case.r_max is None:
        numeric("short: no rate limit, r1* = r_inf")
        return
    t0 = time.perf_counter()
    try:
        pt = paper_construction(model, 0.0, case.dpsi, case.r0, case.r3, case.r_max)
    except ShortMoveError:
        numeric("short move")
        return
    except Exception as exc:  # e.g. a = 0: the paper's forms divide by a
        row["paper_source"] = f"n/a ({type(exc).__name__})"
        row["T_paper"] = math.nan
        return
    row["paper_time_s"] = time.perf_counter() - t0
    row["paper_source"] = "paper eq. 23-33"
    row["T_paper"] = float(pt.duration)


def _perturb(T: float, name: str, inject: dict[str, float]) -> float:
    eps = inject.get(name)
    if eps is None and name.startswith("coll"):
        eps = inject.get("coll")
    return T if eps is None else T * (1.0 + eps)


def _converged(row: dict[str, Any], prefix: str) -> bool:
    """Ipopt converged (or the solver reported success, e.g. a zero move with no NLP)."""
    return bool(row.get(f"{prefix}_success")) or row.get(f"{prefix}_status") in _CONVERGED


def evaluate(measured: dict[str, Any], tolerances: Tolerances | None = None,
             inject: dict[str, float] | None = None) -> dict[str, Any]:
    """A copy of a :func:`measure_case` row with ``rel_<method>`` (relative errors against
    ``T_plan``) and ``failures`` (human-readable failed checks, empty when every check
    passed), after the injected perturbations ``inject`` (default: none)."""
    tol = tolerances or Tolerances()
    inject = inject or {}
    row = dict(measured)
    failures: list[str] = []
    if row.get("plan_error"):
        row["failures"] = [row["plan_error"]]
        return row
    row["T_plan"] = _perturb(row["T_plan"], "plan", inject)
    Tref = row["T_plan"]
    if "T_multiphase" in row:
        row["T_multiphase"] = _perturb(row["T_multiphase"], "multiphase", inject)
        row["rel_multiphase"] = _rel(row["T_multiphase"], Tref)
        if not row.get("multiphase_success"):
            failures.append("multiphase not verified: "
                            + str(row.get("multiphase_message") or row.get("multiphase_status")))
        elif not abs(row["rel_multiphase"]) <= tol.multiphase:
            failures.append(f"multiphase |rel err| {abs(row['rel_multiphase']):.3g} > "
                            f"{tol.multiphase:g}")
    src = str(row.get("paper_source", ""))
    if src.startswith("numeric"):
        if "T_multiphase" in row:  # the same solve: the same (perturbed) time
            row["T_paper"], ok = row["T_multiphase"], bool(row.get("multiphase_success"))
        else:
            row["T_paper"] = _perturb(row.get("T_paper", math.nan), "multiphase", inject)
            ok = bool(row.get("paper_numeric_success"))
        row["rel_paper"] = _rel(row["T_paper"], Tref)
        if not ok:
            failures.append("paper: short move handed to tot_numeric, which did not converge")
        elif not abs(row["rel_paper"]) <= tol.multiphase:
            failures.append(f"paper (numeric) |rel err| {abs(row['rel_paper']):.3g} > "
                            f"{tol.multiphase:g}")
    elif src.startswith("paper"):
        row["T_paper"] = _perturb(row["T_paper"], "paper", inject)
        row["rel_paper"] = _rel(row["T_paper"], Tref)
        if not abs(row["rel_paper"]) <= tol.paper:
            failures.append(f"paper eq. 23-33 |rel err| {abs(row['rel_paper']):.3g} > "
                            f"{tol.paper:g}")
    elif src:
        row["rel_paper"] = math.nan
    for k in [k for k in measured if k.startswith("T_coll") and k[6:].isdigit()]:
        p, n = k[2:], int(k[6:])
        row[k] = _perturb(row[k], p, inject)
        row[f"rel_{p}"] = _rel(row[k], Tref)
        # collocation: Ipopt must converge; its re-integration defect is reported, not
        # checked (constraints hold only at the nodes: a coarse grid drifts, docs/numeric.md)
        if not _converged(row, p):
            failures.append(f"collocation N={n}: Ipopt did not converge "
                            f"({row.get(f'{p}_status')})")
        elif not row[f"rel_{p}"] >= -tol.collocation(n):
            failures.append(f"collocation N={n} shorter than T* by {-row[f'rel_{p}']:.3g} > "
                            f"{tol.collocation(n):.3g}")
    row["failures"] = failures
    return row
