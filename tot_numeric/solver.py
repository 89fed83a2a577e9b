"""Public entry points: :class:`MinTimeSolver` (build once, solve many) and
:func:`solve_min_time` (one call, cached solvers)."""

from __future__ import annotations

import time
from collections import OrderedDict
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel

from ._common import BoundaryConditions, get_plan, merge_ipopt_options, validate_request
from .collocation import CollocationNLP
from .multiphase import (
    MultiphaseNLP,
    candidate_structures,
    heuristic_guess,
    plan_guess,
    structure_from_plan,
)
from .result import MinTimeResult

__all__ = ["MinTimeSolver", "solve_min_time", "clear_cache", "DEFAULTS"]

#: Method defaults of the discretisation (chosen by measurement, see the module tests):
#: multiphase 6 intervals of Radau degree 6 per arc on a graded mesh (worst relative
#: arrival-time error 3e-11 over the test cases, 60 rad moves included); collocation 50
#: uniform intervals of Radau degree 3. ``defect_tol``: largest re-integration defect
#: (rad, rad/s) for ``success``.
DEFAULTS: dict[str, dict[str, Any]] = {
    "multiphase": {"intervals": 6, "degree": 6, "defect_tol": 1e-6},
    "collocation": {"intervals": 50, "degree": 3, "defect_tol": 1e-3},
}

_REST_STRUCTURES = (("max+", "min+"), ("min-", "max-"))
#: Without the closed form each candidate is solved on a uniform mesh, then re-solved on
#: meshes graded from its own solution (at most this many times).
_SEARCH_REGRADES = 3


class MinTimeSolver:
    """Minimum-time heading solver with NLPs built once and re-solved many times.

    Parameters
    ----------
    method : {"multiphase", "collocation"}
        ``"multiphase"``: one phase per arc, torque fixed to its bang value, structure and
        initial guess from :func:`tot_closedform.plan` when available, else a search over
        both torque orders (DESIGN.md section 5). ``"collocation"``: one phase, free final
        time, bounded torque, optional rate and slew limits.
    intervals : int, optional
        Multiphase: intervals per arc (default 6); collocation: total intervals ``N``
        (default 50).
    degree : int, optional
        Collocation degree (default 6 for multiphase, 3 for collocation).
    scheme : {"radau", "legendre"}
        Collocation points.
    ipopt_options : dict, optional
        Overrides of the Ipopt options (:data:`tot_numeric._common.IPOPT_DEFAULTS`).
    defect_tol : float, optional
        Largest re-integration defect (rad, rad/s) for ``success`` (default 1e-6 for
        multiphase, 1e-3 for collocation: a coarse uniform mesh is legitimately less exact, e.g.
        6e-4 rad for REMUS 100 (Prestero) on a 2.8 rad move with N = 25).
    smooth_eps : float
        Collocation only: ``eps`` of the smoothed ``r|r|`` (rad/s), see
        :mod:`tot_numeric.collocation`.
    prebuild : bool
        Build the NLPs of the rest-to-rest structures (multiphase) or the unlimited
        collocation NLP now rather than at the first solve.

    Notes
    -----
    The model numbers (``a``, ``b``, ``u/alpha``) and the boundary conditions are NLP
    parameters; torque bounds, ``r_max`` and ``u_rate_max`` enter as variable bounds. A
    multiphase solver holds one NLP per phase structure (built on first use); a collocation
    solver one NLP without and one with the slew limit.
    """

    def __init__(self, method: str = "multiphase", intervals: int | None = None,
                 degree: int | None = None, scheme: str = "radau", *,
                 ipopt_options: dict[str, Any] | None = None, defect_tol: float | None = None,
                 smooth_eps: float = 1e-4, prebuild: bool = True) -> None:
        if method not in DEFAULTS:
            raise InvalidParameterError("method", method, "'multiphase' or 'collocation'")
        if scheme not in ("radau", "legendre"):
            raise InvalidParameterError("scheme", scheme, "'radau' or 'legendre'")
        intervals = DEFAULTS[method]["intervals"] if intervals is None else intervals
        degree = DEFAULTS[method]["degree"] if degree is None else degree
        defect_tol = DEFAULTS[method]["defect_tol"] if defect_tol is None else defect_tol
        if int(intervals) != intervals or intervals < 1:
            raise InvalidParameterError("intervals", intervals, "an integer >= 1")
        if int(degree) != degree or not 1 <= degree <= 9:
            raise InvalidParameterError("degree", degree, "an integer in 1..9")
        if not (isinstance(defect_tol, float | int) and defect_tol > 0):
            raise InvalidParameterError("defect_tol", defect_tol, "a number > 0")
        if not (isinstance(smooth_eps, float | int) and smooth_eps > 0):
            raise InvalidParameterError("smooth_eps", smooth_eps, "a number > 0 rad/s")
        self.method = method
        self.intervals = int(intervals)
        self.degree = int(degree)
        self.scheme = scheme
        self.ipopt_options = merge_ipopt_options(ipopt_options)
        self.defect_tol = float(defect_tol)
        self.smooth_eps = float(smooth_eps)
        self._nlps: dict[Any, Any] = {}
        self._helper: MinTimeSolver | None = None  # multiphase search for collocation guesses
        self._user_ipopt = dict(ipopt_options or {})
        self.build_times: dict[Any, float] = {}
        if prebuild:
            if method == "multiphase":
                for s in _REST_STRUCTURES:
                    nlp, _ = self._nlp(s)
                    nlp.solver(warm=True)
                    self.build_times[s] = nlp.build_time_s
            else:
                self._nlp(False)

    def __repr__(self) -> str:
        return (f"MinTimeSolver(method={self.method!r}, intervals={self.intervals}, "
                f"degree={self.degree}, scheme={self.scheme!r}, built={len(self._nlps)})")

    # ------------------------------------------------------------------ NLP cache
    def _nlp(self, key: Any) -> tuple[Any, float]:
        """The NLP for a structure (multiphase) or slew flag (collocation), and the build time
        spent now (0 if cached)."""
        nlp = self._nlps.get(key)
        if nlp is not None:
            return nlp, 0.0
        if self.method == "multiphase":
            nlp = MultiphaseNLP(key, self.intervals, self.degree, self.scheme,
                                self.ipopt_options)
        else:
            nlp = CollocationNLP(self.intervals, self.degree, self.scheme, bool(key),
                                 self.ipopt_options, self.smooth_eps)
        self._nlps[key] = nlp
        self.build_times[key] = nlp.build_time_s
        return nlp, nlp.build_time_s

    # ------------------------------------------------------------------ public
    def solve(self, model: YawModel, psi0: float, psi3: float, r0: float = 0.0,
              r3: float = 0.0, r_max: float | None = None, *, u_rate_max: float | None = None,
              initial_guess: Any = None) -> MinTimeResult:
        """Solve one minimum-time manoeuvre (re-using the built NLPs).

        Parameters
        ----------
        model : YawModel
            The vehicle (DESIGN.md section 1).
        psi0, psi3 : float
            Initial and final heading (rad); the move is ``psi3 - psi0`` as given (no
            wrapping).
        r0, r3 : float
            Initial and final yaw rate (rad/s), strictly inside the terminal rates.
        r_max : float, optional
            Yaw-rate limit ``|r| <= r_max`` (rad/s).
        u_rate_max : float, optional
            Torque slew limit ``|du/dt| <= u_rate_max`` (N m/s); collocation only.
        initial_guess : None, "search", "plan", or a Trajectory
            ``None``/``"plan"``: the closed form :func:`tot_closedform.plan` gives the
            structure (multiphase) and the guess, when it is available and succeeds;
            otherwise, and with ``"search"``, multiphase tries every candidate structure
            (both torque orders, cruise variants when ``r_max`` binds) and keeps the fastest
            converged one, and collocation starts from that multiphase search's optimum (or,
            if it fails, from a bang-bang heuristic). A
            :class:`~tot_closedform.Trajectory` (or any object with ``phases`` and ``at``)
            is used as the closed form.

        Returns
        -------
        MinTimeResult
            ``success`` is False (no exception) when Ipopt fails or the defect is too large.

        Raises
        ------
        InvalidParameterError, UnreachableStateError
            Bad input, before any solve (e.g. ``r3`` beyond a terminal rate).
        """
        bc = validate_request(model, psi0, psi3, r0, r3, r_max, u_rate_max)
        if bc.u_rate_max is not None and self.method == "multiphase":
            raise InvalidParameterError(
                "u_rate_max", u_rate_max, "None for method='multiphase'",
                "a slew limit has no bang-bang structure; use method='collocation'")
        if not (initial_guess is None or isinstance(initial_guess, str)
                or hasattr(initial_guess, "phases")):
            raise InvalidParameterError("initial_guess", initial_guess,
                                        "None, 'plan', 'search' or a Trajectory")
        if isinstance(initial_guess, str) and initial_guess not in ("plan", "search"):
            raise InvalidParameterError("initial_guess", initial_guess,
                                        "None, 'plan', 'search' or a Trajectory")
        t0 = time.perf_counter()
        if bc.psi0 == bc.psi3 and bc.r0 == bc.r3:
            return self._trivial(model, bc, t0)
        traj, plan_note = self._closed_form(model, bc, initial_guess)
        if self.method == "multiphase":
            return self._solve_multiphase(model, bc, traj, plan_note, t0)
        return self._solve_collocation(model, bc, traj, plan_note, t0)

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _closed_form(model: YawModel, bc: BoundaryConditions, initial_guess: Any
                     ) -> tuple[Any, str]:
        if hasattr(initial_guess, "phases"):
            return initial_guess, "given trajectory"
        if initial_guess == "search":
            return None, "search requested"
        plan = get_plan()
        if plan is None:
            return None, "tot_closedform.plan unavailable"
        try:
            return plan(model, bc.psi0, bc.psi3, bc.r0, bc.r3, bc.r_max), "plan()"
        except Exception as exc:  # noqa: BLE001 - any planner failure means: search
            return None, f"plan() failed: {exc!r}"

    def _trivial(self, model: YawModel, bc: BoundaryConditions, t0: float) -> MinTimeResult:
        u = float(model.holding_torque(bc.r0))
        return MinTimeResult(
            success=True, status="Trivial_Zero_Move",
            message="psi3 == psi0 and r3 == r0: zero duration, no NLP solved",
            duration=0.0, switch_times=(), t=np.zeros(1), psi=np.array([bc.psi0]),
            r=np.array([bc.r0]), u=np.array([u]), iterations=0, build_time_s=0.0,
            solve_time_s=time.perf_counter() - t0, method=self.method, defect=0.0,
            defect_tol=self.defect_tol, structure=())

    def _finish(self, raw: dict[str, Any], build: float, t0: float, iterations: int,
                info: dict[str, Any]) -> MinTimeResult:
        ok_defect = bool(np.isfinite(raw["defect"]) and raw["defect"] <= self.defect_tol)
        success = bool(raw["converged"] and ok_defect)
        if success:
            msg = (f"Ipopt: {raw['status']}; re-integration defect {raw['defect']:.2e} <= "
                   f"{self.defect_tol:.1e}")
        elif not raw["converged"]:
            msg = f"Ipopt did not converge: {raw['status']}"
        else:
            msg = (f"Ipopt: {raw['status']}, but the re-integration defect "
                   f"{raw['defect']:.2e} exceeds {self.defect_tol:.1e}")
        info = dict(info)
        info.update({k: raw[k] for k in ("durations", "torques", "interval_torque",
                                         "resimulated_final_state", "ipopt_time_s", "meshes")
                     if k in raw})
        return MinTimeResult(
            success=success, status=raw["status"], message=msg, duration=raw["duration"],
            switch_times=tuple(float(s) for s in raw["switch_times"]), t=raw["t"],
            psi=raw["psi"], r=raw["r"], u=raw["u"], iterations=iterations,
            build_time_s=build, solve_time_s=time.perf_counter() - t0 - build,
            method=self.method, defect=float(raw["defect"]), defect_tol=self.defect_tol,
            structure=tuple(raw["structure"]), info=info)

    def _good(self, raw: dict[str, Any]) -> bool:
        return bool(raw["converged"] and np.isfinite(raw["defect"])
                    and raw["defect"] <= self.defect_tol)

    def _solve_multiphase(self, model: YawModel, bc: BoundaryConditions, traj: Any,
                          plan_note: str, t0: float) -> MinTimeResult:
        build = 0.0
        iterations = 0
        tried: list[dict[str, Any]] = []
        first: dict[str, Any] | None = None
        if traj is not None:
            try:
                structure = structure_from_plan(traj, model)
                guess = plan_guess(traj, structure)
            except Exception as exc:  # noqa: BLE001 - unusable trajectory: search instead
                structure = None
                plan_note += f"; unusable as a guess: {exc!r}"
            if structure:
                nlp, b = self._nlp(structure)
                raw = nlp.solve(model, bc, guess, warm=True)
                build += b + raw["build_time_s"]
                self.build_times[structure] = nlp.build_time_s
                iterations += raw["iterations"]
                tried.append(_summary(raw))
                if self._good(raw):
                    return self._finish(raw, build, t0, iterations,
                                        {"guess": plan_note, "candidates": tried})
                first = raw
        best: dict[str, Any] | None = None
        for structure in candidate_structures(model, bc):
            nlp, b = self._nlp(structure)
            raw = nlp.solve(model, bc, heuristic_guess(model, bc, structure))
            build += b + raw["build_time_s"]
            self.build_times[structure] = nlp.build_time_s
            iterations += raw["iterations"]
            for _ in range(_SEARCH_REGRADES):  # re-solve on meshes graded from the solution
                if not raw["converged"]:
                    break
                raw2 = nlp.solve(model, bc, _guess_from_raw(raw))
                iterations += raw2["iterations"]
                if not raw2["converged"]:
                    break
                change = abs(raw2["duration"] - raw["duration"])
                raw = raw2
                if change <= 1e-13 * raw["duration"]:
                    break
            tried.append(_summary(raw))
            if self._good(raw) and (best is None or raw["duration"] < best["duration"]):
                best = raw
        info = {"guess": plan_note + ("; searched" if traj is not None else ""),
                "candidates": tried}
        if best is not None:
            return self._finish(best, build, t0, iterations, info)
        return self._finish(first if first is not None else raw, build, t0, iterations, info)

    def _solve_collocation(self, model: YawModel, bc: BoundaryConditions, traj: Any,
                           plan_note: str, t0: float) -> MinTimeResult:
        nlp, build = self._nlp(bc.u_rate_max is not None)
        if traj is not None:
            T0 = float(traj.duration)

            def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                st = traj.at(t)
                return st.psi, st.r, st.u
        else:  # no closed form: the multiphase search (both torque orders) gives the guess
            T0, state, helper_build = self._guess_from_multiphase(model, bc)
            build += helper_build
            if T0 is None:
                T0, state = _collocation_heuristic(model, bc)
                plan_note += "; heuristic guess"
            else:
                plan_note += "; guess from the multiphase search"
        guesses: list[tuple[float, Any]] = []
        if bc.u_rate_max is not None:
            # a slew limit lengthens the manoeuvre by about one full torque ramp: start from
            # the bang-bang guess stretched by that much, then from other stretches
            k = 1.0 + (model.u_max - model.u_min) / (bc.u_rate_max * T0)
            guesses = [_stretched(T0, state, f) for f in (k, 1.0, 2.0 * k, 4.0 * k)]
        else:
            guesses = [(T0, state)]
            if traj is not None:
                guesses.append(_collocation_heuristic(model, bc))
        first: dict[str, Any] | None = None
        iterations = 0
        tried = []
        for T_guess, st in guesses:
            raw = nlp.solve(model, bc, T_guess, st)
            iterations += raw["iterations"]
            tried.append(_summary(raw))
            if first is None:
                first = raw
            if self._good(raw):
                break
        else:
            raw = first
        return self._finish(raw, build, t0, iterations, {"guess": plan_note, "candidates": tried})

    def _guess_from_multiphase(self, model: YawModel, bc: BoundaryConditions
                               ) -> tuple[float | None, Any, float]:
        """Duration and ``state(t) -> (psi, r, u)`` of the multiphase optimum found without the
        closed form (``initial_guess="search"``), or ``(None, None)`` if that fails, and the
        time spent building its NLPs."""
        if self._helper is None:
            self._helper = MinTimeSolver("multiphase", ipopt_options=self._user_ipopt,
                                         prebuild=False)
        res = self._helper.solve(model, bc.psi0, bc.psi3, bc.r0, bc.r3, bc.r_max,
                                 initial_guess="search")
        if not res.success or not res.duration > 0.0:
            return None, None, res.build_time_s
        t, psi, r, u = res.t, res.psi, res.r, res.u

        def state(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            tt = np.asarray(tt, dtype=float)
            return np.interp(tt, t, psi), np.interp(tt, t, r), np.interp(tt, t, u)

        return float(res.duration), state, res.build_time_s


def _stretched(T: float, state: Any, factor: float) -> tuple[float, Any]:
    """The guess ``state`` slowed down in time by ``factor`` (duration ``factor * T``)."""

    def st(t: np.ndarray) -> Any:
        return state(np.asarray(t, dtype=float) / factor)

    return factor * T, st


def _summary(raw: dict[str, Any]) -> dict[str, Any]:
    return {"structure": raw["structure"], "status": raw["status"],
            "duration": raw["duration"], "defect": raw["defect"],
            "iterations": raw["iterations"]}


def _guess_from_raw(raw: dict[str, Any]) -> Any:
    """Guess for the same structure from a multiphase solution (per-subphase interpolation)."""
    durations = np.asarray(raw["durations"], dtype=float)
    starts = np.append(0.0, np.cumsum(durations))
    t, psi, r = raw["t"], raw["psi"], raw["r"]
    bounds = raw["slices"]  # the solution arrays are concatenated per subphase

    def state(j: int, tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = bounds[j]
        ts = t[lo:hi] - starts[j]
        return np.interp(tt, ts, psi[lo:hi]), np.interp(tt, ts, r[lo:hi])

    return durations, state


def _collocation_heuristic(model: YawModel, bc: BoundaryConditions) -> tuple[float, Any]:
    """Bang-bang guess for collocation without a closed form: the multiphase heuristic of the
    first candidate structure of the move's direction, as a function of time."""
    dpsi = bc.psi3 - bc.psi0
    structures = candidate_structures(model, bc)
    want = "max" if dpsi >= 0 else "min"
    structure = next((s for s in structures if s[0].startswith(want)), structures[0])
    durations, sub_state = heuristic_guess(model, bc, structure)
    durations = np.maximum(durations, 0.0)
    starts = np.append(0.0, np.cumsum(durations))
    T = float(max(starts[-1], 1e-3))
    torques = [model.u_max if c.startswith("max") else
               (model.u_min if c.startswith("min") else
                float(model.holding_torque((1 if c.endswith("+") else -1) * bc.r_max_value)))
               for c in structure]

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(structure) - 1)
        psi = np.empty_like(t)
        r = np.empty_like(t)
        for jj in range(len(structure)):
            sel = j == jj
            if np.any(sel):
                if structure[jj].startswith("cruise"):
                    rc = (1 if structure[jj].endswith("+") else -1) * bc.r_max_value
                    p0, _ = sub_state(jj - 1, np.array([durations[jj - 1]])) if jj else \
                        (np.array([bc.psi0]), None)
                    psi[sel] = p0[0] + rc * (t[sel] - starts[jj])
                    r[sel] = rc
                else:
                    ps, rs = sub_state(jj, t[sel] - starts[jj])
                    psi[sel], r[sel] = ps, rs
        return psi, r, np.asarray(torques)[j]

    return T, state


# ---------------------------------------------------------------------- solve_min_time
_CACHE: OrderedDict[Any, MinTimeSolver] = OrderedDict()
_CACHE_SIZE = 16


def clear_cache() -> None:
    """Forget the solvers cached by :func:`solve_min_time`."""
    _CACHE.clear()


def _freeze(opts: dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((str(k), repr(v)) for k, v in (opts or {}).items()))


def solve_min_time(model: YawModel, psi0: float, psi3: float, r0: float = 0.0,
                   r3: float = 0.0, r_max: float | None = None, *,
                   method: str = "multiphase", intervals: int | None = None,
                   degree: int | None = None, scheme: str = "radau",
                   u_rate_max: float | None = None, initial_guess: Any = None,
                   ipopt_options: dict[str, Any] | None = None,
                   defect_tol: float | None = None) -> MinTimeResult:
    """Minimum-time heading manoeuvre by CasADi + Ipopt (DESIGN.md sections 2 and 5).

    A cached :class:`MinTimeSolver` with these discretisation settings is reused (built on the
    first call). See :meth:`MinTimeSolver.solve` for the arguments and the result.

    Examples
    --------
    >>> from tot_closedform import YawModel
    >>> res = solve_min_time(YawModel.paper(), 0.0, 3.141592653589793)
    >>> round(res.duration, 5)
    3.17714
    """
    # validate first, so that bad input raises before anything is built
    validate_request(model, psi0, psi3, r0, r3, r_max, u_rate_max)
    key = (method, intervals, degree, scheme, _freeze(ipopt_options), defect_tol)
    solver = _CACHE.get(key)
    if solver is None:
        solver = MinTimeSolver(method, intervals, degree, scheme, ipopt_options=ipopt_options,
                               defect_tol=defect_tol, prebuild=False)
        _CACHE[key] = solver
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return solver.solve(model, psi0, psi3, r0, r3, r_max, u_rate_max=u_rate_max,
                        initial_guess=initial_guess)
