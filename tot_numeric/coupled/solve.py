"""The driver of :func:`solve_min_time_turn`: discovery, refinement and verification, with
the retries on a finer mesh and the warm re-solve (``docs/vehicle.md``, section 6)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_finite
from tot_vehicle.model import Vehicle

from .._common import validate_ipopt_options
from .classify import classify
from .discovery import Collocation, collocation, collocation_simulation, freeze, initial_guess
from .request import Request, after_dead_time, reachability, validate
from .result import CoupledTurnResult, Run
from .sampled import RATE_LIMIT_UNSUPPORTED, sampled_turn
from .verify import DEFECT_TOL_COLLOCATION, defects, refine_and_verify

__all__ = ["solve_min_time_turn"]


def solve_min_time_turn(vehicle: Vehicle, psi3: float, x0: Any = None,
                        terminal: str = "straight", delta_rate_max: float | None = None, *,
                        T_delta: float | None = None, sample_time: float | None = None,
                        intervals: int = 40, degree: int = 3,
                        refine: bool = True, guess: CoupledTurnResult | None = None,
                        defect_tol: float | None = None,
                        ipopt_options: dict[str, Any] | None = None,
                        max_wall_time: float = 60.0) -> CoupledTurnResult:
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
    sample_time : float, optional
        A control period (s): the rudder command is then held over each period (a
        zero-order hold on multiples of ``sample_time`` from ``t = 0``), so no command lasts
        less than one. The turn lasts a whole number of periods after any dead time, the
        smallest for which a schedule meets the target, from ``ceil(T*/h)`` on (``T*`` the
        continuous optimum, solved and verified first: never shorter than it); the phases
        are the runs of equal commands (``"hold"`` for one inside the bounds); verified by
        the re-integration (``docs/vehicle.md``, "Sampled commands").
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
        Ipopt options overriding :data:`~.discovery.IPOPT_COUPLED` (discovery) and
        :data:`~.refine.IPOPT_REFINE` (refinement of structures with more phases than
        conditions).
    max_wall_time : float
        Time budget of the whole call (s, ``> 0``, ``inf`` for none; default 60 s): Ipopt and
        Newton stop when it runs out, no further attempt starts, and the result is the best
        there is with the reason (a verified one stays a success). A turn of the presets takes
        0.2 to 10 s.

    Returns
    -------
    CoupledTurnResult
        ``success`` only when verified (module docstring); otherwise ``message`` says why.
        Every failure on a valid request is such a result, never an exception: a vehicle
        whose rudder cannot reverse its own turn (status ``"Unreachable_Target"``, before any
        NLP is built), a collocation or refinement that does not converge, a simulation that
        diverges (``"Solver_Error"``, with the exception's text).

    Raises
    ------
    InvalidParameterError
        Bad arguments (checked before any NLP is built).
    """
    t_start = time.perf_counter()
    req = validate(vehicle, psi3, x0, terminal, delta_rate_max, T_delta)
    user = _check_options(intervals, degree, defect_tol, guess, ipopt_options)
    max_wall_time = _positive("max_wall_time", max_wall_time, allow_inf=True)
    if sample_time is not None:
        sample_time = _positive("sample_time", sample_time)
        if not refine:
            raise InvalidParameterError("refine", refine, "True with sample_time (the "
                                        "sampled turn starts from the refined optimum)")
    info: dict[str, Any] = {"timings": {}, "actuator": req.kind, "ipopt_user": dict(user)}
    if req.delay > 0.0:
        info["dead_time"] = req.delay
    run = Run(t_start, info, defect_tol, user, max_wall_time=max_wall_time)
    try:
        verdict = reachability(req)
        info["reachability"] = verdict["message"]
        if verdict["trap"]:  # before any NLP is built
            return run.failure(req, "Unreachable_Target", verdict["message"])
        if sample_time is not None and req.R is not None:
            return run.failure(req, "Not_Supported", RATE_LIMIT_UNSUPPORTED)
        req = after_dead_time(req)
        res = _warm(req, run, guess) if guess is not None and refine else None
        if res is None:
            res = _discover(req, run, int(intervals), int(degree), refine)
        if sample_time is not None:
            res = sampled_turn(req, run, res, sample_time)
    except (ArithmeticError, ValueError, RuntimeError) as exc:  # a valid vehicle: no raise
        text = " ".join(str(exc).split())[:400]
        return run.failure(req, "Solver_Error", f"the solve stopped: {type(exc).__name__}: "
                           f"{text}")
    return res


def _positive(name: str, value: Any, allow_inf: bool = False) -> float:
    """A number ``> 0`` (s), or ``inf`` when allowed."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidParameterError(name, value, "a number > 0 (s)")
    if allow_inf and value == math.inf:
        return math.inf
    value = check_finite(name, value)
    if not value > 0.0:
        raise InvalidParameterError(name, value, "> 0 s" + (" (or inf)" if allow_inf else ""))
    return float(value)


def _check_options(intervals: Any, degree: Any, defect_tol: Any, guess: Any,
                   ipopt_options: Any) -> tuple[tuple[str, Any], ...]:
    """Check the solver options (before any NLP is built); the Ipopt options as a key."""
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
    return freeze({(k[6:] if k.startswith("ipopt.") else k): v
                   for k, v in (ipopt_options or {}).items()})


def _warm(req: Request, run: Run, guess: CoupledTurnResult) -> CoupledTurnResult | None:
    """The warm re-solve from a previous result (Newton only); None when it does not apply
    or does not verify (the discovery then runs)."""
    warm = _warm_durations(req, guess) if guess.success and guess.structure else None
    if warm is None:
        return None
    structure, durations = warm
    run.warm = True
    res = refine_and_verify(req, run, structure, durations, math.nan)
    run.warm = False
    if res.success:
        return res
    run.info["warm_failure"] = res.message
    return None


def _discover(req: Request, run: Run, intervals: int, degree: int, refine: bool
              ) -> CoupledTurnResult:
    """Discovery, then refinement; on failure a finer discovery (2N, then 4N)."""
    info = run.info
    t0 = time.perf_counter()
    T_guess, gsim = initial_guess(req)
    info["timings"]["guess_s"] = time.perf_counter() - t0
    result: CoupledTurnResult | None = None
    candidate: CoupledTurnResult | None = None  # the last refined one with a trajectory
    failures: list[str] = []
    for N in (intervals, 2 * intervals, 4 * intervals):
        if run.out_of_time():
            failures.append(f"N = {N} not tried: the time budget max_wall_time = "
                            f"{run.max_wall_time:g} s ran out")
            break
        coll, b = collocation(req.kind, req.terminal, N, degree, run.user)
        run.build += b
        run.add_time("collocation_build_s", b)
        csol = coll.solve(req, T_guess, gsim, deadline=run.deadline)
        run.add_time("collocation_solve_s", csol["time_s"])
        run.iterations += csol["iterations"]
        info["collocation"] = {"T": csol["T"], "status": csol["status"], "intervals": coll.N,
                               "degree": coll.d, "iterations": csol["iterations"],
                               "controls": csol["U"]}
        if not csol["converged"]:
            failures.append(f"N = {N}: the discovery collocation did not converge "
                            f"({csol['status']})")
            if len(failures) > 1 and all("collocation did not converge" in f
                                         for f in failures):
                break  # it failed twice: a finer mesh will not help
            result = run.failure(req, csol["status"], "; ".join(failures),
                                 method="collocation", coll_T=csol["T"])
            continue
        phases, why = classify(req, coll, csol)
        info["discovered"] = phases
        if not refine or why:
            result = _collocation_result(req, run, coll, csol, phases, why)
            if not refine:
                return result
            failures.append(f"N = {N}: {why}")
            continue
        result = refine_and_verify(req, run, tuple(n for n, _, _ in phases),
                                   np.array([t for _, t, _ in phases]), csol["T"],
                                   pulses=np.array([ins for _, _, ins in phases], dtype=bool))
        if result.success:
            if failures:
                info["retries"] = failures
            return result
        if result.phases:
            candidate = result
        failures.append(f"N = {N}: {result.message}")
    if result is None:  # (out of time before any attempt)
        result = run.failure(req, "Out_Of_Time", "; ".join(failures))
    info["retries"] = failures
    # the last refined candidate with a trajectory (unverified), and every attempt's reason
    return replace(candidate if candidate is not None else result,
                   message="; ".join(failures), info=info)


def _collocation_result(req: Request, run: Run, coll: Collocation, csol: dict[str, Any],
                        phases: list[tuple[str, float, bool]], why: str) -> CoupledTurnResult:
    """The collocation's own result (``refine=False``, or an unreadable structure): its
    control re-integrated, verified at the looser collocation tolerance."""
    sim = collocation_simulation(req, coll, csol)
    tol = run.defect_tol or DEFECT_TOL_COLLOCATION
    defect = max(defects(req, sim, sim.final).values())
    ok = defect <= tol and not why
    msg = (why + "; " if why else "") + (
        f"collocation N = {coll.N} (not refined): T = {float(csol['T']):.10g} s, "
        f"re-integration defect {defect:.2e} {'within' if defect <= tol else 'above'} "
        f"{tol:.1e}")
    structure = tuple(n for n, _, _ in phases) if not why else ()
    durations = np.array([t for _, t, _ in phases]) if not why else np.zeros(0)
    # an unread structure has no phases to describe: no trajectory either (at() says why),
    # the collocation's T is in the message and in collocation_duration
    return run.result(req, structure, durations, success=ok,
                      status="Structure_Not_Read" if why else csol["status"], message=msg,
                      method="collocation", defect=defect, defect_tol=tol,
                      sim=None if why else sim, coll_T=csol["T"], duration=float(csol["T"]))


def _warm_durations(req: Request, guess: CoupledTurnResult
                    ) -> tuple[tuple[str, ...], np.ndarray] | None:
    """The guess's turn (its phases after any dead time) with its longest phase (where most
    of the turn happens) stretched by the heading difference at that phase's mean yaw rate."""
    info = guess.info
    if (guess.terminal != req.terminal or info.get("actuator") != req.kind
            or info.get("dead_time", 0.0) != req.delay or "sample_time" in info):
        return None  # (another problem: other phase kinds)
    phases = guess.phases[1:] if guess.dead_time > 0.0 else guess.phases
    if not phases:
        return None
    d = np.array([p.duration for p in phases], dtype=float)
    old = guess.psi3 - phases[0].psi_start
    if old * req.dpsi <= 0.0:
        return None
    i = int(np.argmax(d))
    ph = phases[i]
    rate = abs(ph.psi_end - ph.psi_start) / ph.duration if ph.duration > 0 else 0.0
    if not rate > 1e-9:
        return None
    d[i] = max(d[i] + (abs(req.dpsi) - abs(old)) / rate, 0.05 * d[i])
    return tuple(p.kind for p in phases), d
