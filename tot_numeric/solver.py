"""Public entry points: :class:`MinTimeSolver` (build once, solve many) and
:func:`solve_min_time` (one call, cached solvers).

What ``success`` means, the tolerances and the exact bound are in ``docs/numeric.md``
("What success means"); :meth:`MinTimeSolver._assess` implements it.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidParameterError, check_count
from tot_closedform.model import YawModel
from tot_closedform.trajectory import Phase, TrajectoryState, phase_kind

from ._common import BoundaryConditions, get_plan, validate_request
from .collocation import CollocationNLP
from .ipopt import merge_ipopt_options, validate_ipopt_options
from .multiphase import (
    MultiphaseNLP,
    candidate_structures,
    heuristic_guess,
    plan_guess,
    structure_from_plan,
)
from .result import ControlHistory, MinTimeResult
from .verify import Verification, dense_states, verify

__all__ = ["MinTimeSolver", "solve_min_time", "clear_cache", "DEFAULTS", "BOUND_MARGIN",
           "INTERVALS_MAX"]

#: Most intervals of a discretisation: collocation's error is about 1/N^2 (1e-8 at N = 1e4, the
#: multiphase method's accuracy), and beyond it the NLP outgrows memory (CasADi: bad_alloc).
INTERVALS_MAX = 10_000

#: Method defaults of the discretisation (chosen by measurement, see the module tests):
#: multiphase 6 intervals of Radau degree 6 per arc on a graded mesh (worst relative
#: arrival-time error 3e-11 over the test cases, 60 rad moves included); collocation 50
#: uniform intervals of Radau degree 3. ``defect_tol``: the relative tolerance of the
#: re-integration defect for ``success`` (``docs/numeric.md``): multiphase results measure
#: below 5e-10, a coarse collocation mesh is legitimately less exact (2e-4 for REMUS 100
#: (Prestero) on a 2.8 rad move with N = 25).
DEFAULTS: dict[str, dict[str, Any]] = {
    "multiphase": {"intervals": 6, "degree": 6, "defect_tol": 1e-8},
    "collocation": {"intervals": 50, "degree": 3, "defect_tol": 1e-3},
}

#: A success is never shorter than ``(1 - BOUND_MARGIN) T*``, ``T*`` the exact minimum of
#: :func:`tot_closedform.plan` (a lower bound of every admissible duration, with or without a
#: slew limit). The margin covers plan()'s rounding (its iteration converges to double
#: precision; it agrees with textbook limits to 1e-12) and the multiphase discretisation
#: error (measured at most 4e-11) with a wide safety factor (``docs/numeric.md``).
BOUND_MARGIN = 1e-10

#: Ipopt statuses of a stalled step (the step fell below what double precision resolves).
#: Such a point is a success (status ``"Solved_To_Double_Precision"``) only when it passes
#: every verification and Ipopt's final dual infeasibility is at most this.
_STALLED = ("Search_Direction_Becomes_Too_Small",)
DOUBLE_PRECISION_DUAL_TOL = 1e-6

_REST_STRUCTURES = (("max+", "min+"), ("min-", "max-"))
#: A plan-guided multiphase solve that converges but fails its verification is repeated on
#: meshes with these multiples of the intervals per arc (``docs/numeric.md``, "Multiphase").
_REFINE = (2, 4)
#: Without the closed form each candidate is solved on a uniform mesh, then re-solved on
#: meshes graded from its own solution (at most this many times).
_SEARCH_REGRADES = 6


class _Request:
    """One validated request, shifted so that it starts at heading 0 (the NLPs solve the move
    ``psi3 - psi0`` as given, which keeps every digit of a small move far from 0), with the
    exact bound from :func:`tot_closedform.plan`."""

    __slots__ = ("model", "bc", "psi0", "psi3", "exact", "exact_note")

    def __init__(self, model: YawModel, bc: BoundaryConditions) -> None:
        self.model = model
        self.psi0 = bc.psi0
        self.psi3 = bc.psi3
        self.bc = BoundaryConditions(0.0, bc.psi3 - bc.psi0, bc.r0, bc.r3, bc.r_max,
                                     bc.u_rate_max)
        self.exact: Any = None
        plan = get_plan()
        if plan is None:
            self.exact_note = "tot_closedform.plan unavailable: no exact bound"
            return
        try:
            tr = plan(model, 0.0, self.bc.psi3, bc.r0, bc.r3, bc.r_max)
        except Exception as exc:  # noqa: BLE001 - no bound then, said so in the message
            self.exact_note = f"plan() failed ({exc!r}): no exact bound"
            return
        if not (math.isfinite(tr.duration) and tr.duration > 0.0):
            self.exact_note = f"plan() returned duration {tr.duration!r}: no exact bound"
            return
        self.exact = tr
        self.exact_note = "plan()"

    @property
    def bound(self) -> float | None:
        """``T*`` (s) of plan(), or None."""
        return None if self.exact is None else float(self.exact.duration)


class _ShiftedGuess:
    """A caller's trajectory seen from heading 0 (its own start heading subtracted)."""

    def __init__(self, traj: Any) -> None:
        self._traj = traj
        self._offset = float(np.asarray(traj.at(0.0).psi))
        self.duration = float(traj.duration)
        self.phases = traj.phases

    def at(self, t: Any) -> TrajectoryState:
        st = self._traj.at(t)
        return TrajectoryState(np.asarray(st.psi) - self._offset, st.r, st.rdot, st.u)


class MinTimeSolver:
    """Minimum-time heading solver with NLPs built once and re-solved many times.

    Parameters
    ----------
    method : {"multiphase", "collocation"}
        ``"multiphase"``: one phase per arc, torque fixed to its bang value, structure and
        initial guess from :func:`tot_closedform.plan` when available, else a search over
        both torque orders (``docs/numeric.md``, "Multiphase"). ``"collocation"``: one phase,
        free final time, bounded torque, optional rate and slew limits ("Collocation").
    intervals : int, optional
        Multiphase: intervals per arc (default 6); collocation: total intervals ``N``
        (default 50); at most :data:`INTERVALS_MAX`.
    degree : int, optional
        Collocation degree (default 6 for multiphase, 3 for collocation).
    scheme : {"radau", "legendre"}
        Collocation points.
    ipopt_options : dict, optional
        Overrides of the Ipopt options (:data:`tot_numeric.ipopt.IPOPT_DEFAULTS`); checked
        here, before anything is built.
    defect_tol : float, optional
        Relative tolerance (dimensionless, in ``(0, 1)``) of the re-integration defect for
        ``success`` (default 1e-8 for multiphase, 1e-3 for collocation; ``docs/numeric.md``).
    smooth_eps : float
        Collocation only: ``eps`` of the smoothed ``r|r|`` (rad/s), see
        :mod:`tot_numeric.collocation`.
    prebuild : bool
        Build the NLPs of the rest-to-rest structures (multiphase) or the unlimited
        collocation NLP now rather than at the first solve.

    Raises
    ------
    InvalidParameterError
        A bad setting, or an Ipopt option Ipopt refuses (named in the message).

    Notes
    -----
    The model numbers (``a``, ``b``, ``alpha``, torque bounds) and the boundary conditions are
    NLP parameters; ``r_max`` and ``u_rate_max`` enter as variable bounds. A multiphase solver
    holds one NLP per phase structure (built on first use); a collocation solver one NLP
    without and one with the slew limit.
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
        intervals = check_count("intervals", intervals, 1, INTERVALS_MAX)
        if int(degree) != degree or not 1 <= degree <= 9:
            raise InvalidParameterError("degree", degree, "an integer in 1..9")
        if not (isinstance(defect_tol, float | int) and not isinstance(defect_tol, bool)
                and 0.0 < defect_tol < 1.0):
            raise InvalidParameterError("defect_tol", defect_tol,
                                        "a number in (0, 1) (relative, dimensionless)")
        if not (isinstance(smooth_eps, float | int) and smooth_eps > 0):
            raise InvalidParameterError("smooth_eps", smooth_eps, "a number > 0 rad/s")
        self.method = method
        self.intervals = int(intervals)
        self.degree = int(degree)
        self.scheme = scheme
        ipopt_options = validate_ipopt_options(ipopt_options)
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
    def _nlp(self, key: Any, intervals: int | None = None) -> tuple[Any, float]:
        """The NLP for a structure (multiphase) or slew flag (collocation), and the build time
        spent now (0 if cached); multiphase ``intervals`` other than the solver's: a refined
        mesh (:data:`_REFINE`)."""
        if intervals is not None and intervals != self.intervals:
            key = (key, intervals)
        else:
            intervals = self.intervals
        nlp = self._nlps.get(key)
        if nlp is not None:
            return nlp, 0.0
        if self.method == "multiphase":
            nlp = MultiphaseNLP(key if intervals == self.intervals else key[0], intervals,
                                self.degree, self.scheme, self.ipopt_options)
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
            The vehicle (``docs/model.md``).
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
            verified one, and collocation starts from that multiphase search's optimum (or,
            if it fails, from a bang-bang heuristic). A
            :class:`~tot_closedform.Trajectory` (or any object with ``duration``, ``phases``
            and ``at``) is used as the closed form. The exact bound of ``success`` comes from
            plan() whatever the guess.

        Returns
        -------
        MinTimeResult
            ``success`` is False (no exception) when Ipopt fails, the re-integration defect
            is too large, or the duration is shorter than the exact minimum allows; the
            ``message`` says which.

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
        req = _Request(model, bc)
        traj, plan_note = self._closed_form(req, initial_guess)
        if self.method == "multiphase":
            return self._solve_multiphase(req, traj, plan_note, t0)
        return self._solve_collocation(req, traj, plan_note, t0)

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _closed_form(req: _Request, initial_guess: Any) -> tuple[Any, str]:
        if hasattr(initial_guess, "phases"):
            try:
                return _ShiftedGuess(initial_guess), "given trajectory"
            except Exception as exc:  # noqa: BLE001 - unusable: search instead
                return None, f"given trajectory unusable ({exc!r})"
        if initial_guess == "search":
            return None, "search requested"
        if req.exact is None:
            return None, req.exact_note
        return req.exact, "plan()"

    def _trivial(self, model: YawModel, bc: BoundaryConditions, t0: float) -> MinTimeResult:
        u = float(model.holding_torque(bc.r0))
        return MinTimeResult(
            success=True, status="Trivial_Zero_Move",
            message="psi3 == psi0 and r3 == r0: zero duration, no NLP solved",
            duration=0.0, switch_times=(), phases=(), t=np.zeros(1), psi=np.array([bc.psi0]),
            r=np.array([bc.r0]), u=np.array([u]), iterations=0, build_time_s=0.0,
            solve_time_s=time.perf_counter() - t0, method=self.method, defect=0.0,
            defect_tol=self.defect_tol, structure=(), model=model, psi0=bc.psi0,
            psi3=bc.psi3, r0=bc.r0, r3=bc.r3,
            control=ControlHistory(durations=np.zeros(0), u=np.zeros(0)),
            _knots=np.array([[0.0, bc.r0]]))

    def _assess(self, raw: dict[str, Any], req: _Request) -> dict[str, Any]:
        """The verdict on one raw solve (cached in ``raw``): re-integration at the problem's
        scale, the exact bound, Ipopt's status; ``docs/numeric.md``, "What success means"."""
        if "assessment" in raw:
            return raw["assessment"]
        bc = req.bc
        ver: Verification = verify(req.model, bc.psi3, bc.r0, bc.r3, bc.r_max, raw["control"],
                                   raw["psi"], raw["r"], hold_tol=self.defect_tol)
        T = float(raw["duration"])
        status = str(raw["status"])
        tol = self.defect_tol
        sc = ver.scale
        comp = ver.components
        defect_ok = bool(math.isfinite(ver.defect) and ver.defect <= tol)
        defect_txt = (f"re-integration defect {ver.defect:.2e} (heading "
                      f"{comp.get('heading', math.nan):.2e} rad of the span {sc.heading:.3g} "
                      f"rad, rate {comp.get('rate', math.nan):.2e} rad/s of the scale "
                      f"{sc.rate:.3g} rad/s")
        defect_txt += (f", final torque {comp['torque']:.2e} N m" if "torque" in comp else "")
        defect_txt += (f", rate limit exceeded by {comp['rate_limit']:.2e} rad/s"
                       if comp.get("rate_limit") else "")
        if "hold" in comp:  # a cruise at an unstable rate limit, held (docs/numeric.md)
            defect_txt += (f", the cruise at the rate limit held (an unstable equilibrium of "
                           f"this vehicle) to {comp['hold']:.2e} of an exact hold")
        defect_txt += ")"
        if ver.note:
            defect_txt = f"re-integration failed: {ver.note}"
        bound = req.bound
        rel = math.nan if bound is None else T / bound - 1.0
        bound_ok = bound is None or (math.isfinite(T) and rel >= -BOUND_MARGIN)
        if bound is None:
            bound_txt = req.exact_note
        else:
            what = ("the exact minimum without the slew limit, a lower bound"
                    if bc.u_rate_max is not None else "the exact minimum")
            bound_txt = f"T = T* {rel:+.2e} (relative), T* = {bound:.12g} s {what} (plan())"
        stalled = status in _STALLED
        dual_ok = bool(raw.get("inf_du", math.inf) <= DOUBLE_PRECISION_DUAL_TOL)
        converged = bool(raw["converged"]) or (stalled and dual_ok)
        success = bool(converged and defect_ok and bound_ok and math.isfinite(T))
        out_status = "Solved_To_Double_Precision" if success and stalled else status
        head = f"Ipopt stopped with {status}" if stalled else f"Ipopt: {status}"
        if success and stalled:
            msg = (f"Ipopt stopped with {status}: its step fell below what double precision "
                   f"resolves at this scale (scaled dual infeasibility {raw['inf_du']:.1e}); "
                   f"the point is verified: {defect_txt} <= {tol:.1e}; {bound_txt}")
        elif success:
            msg = f"Ipopt: {status}; verified: {defect_txt} <= {tol:.1e}; {bound_txt}"
        elif not converged:
            msg = f"Ipopt did not converge: {status}"
            if stalled:
                msg += (f" (scaled dual infeasibility {raw.get('inf_du', math.nan):.1e} > "
                        f"{DOUBLE_PRECISION_DUAL_TOL:.0e}: not accepted as converged to double "
                        "precision)")
            msg += f"; its last point, not a result: {defect_txt}; {bound_txt}"
        elif not bound_ok:
            msg = (f"{head}, but the duration {T:.12g} s is shorter than the exact "
                   f"minimum T* = {bound:.12g} s by {-rel:.2e} (relative), beyond plan()'s "
                   f"accuracy margin {BOUND_MARGIN:.0e}: the returned input cannot reach the "
                   f"target in that time ({defect_txt}); a failure of the discretisation, refine "
                   "it (more intervals)")
        else:
            msg = f"{head}, but the {defect_txt} exceeds {tol:.1e}; {bound_txt}"
        raw["assessment"] = {"success": success, "status": out_status, "message": msg,
                             "verification": ver, "relative_to_plan": rel,
                             "ipopt_status": status}
        return raw["assessment"]

    def _good(self, raw: dict[str, Any], req: _Request) -> bool:
        return bool(self._assess(raw, req)["success"])

    def _usable(self, raw: dict[str, Any]) -> bool:
        """A converged (or stalled) point worth re-solving from."""
        return bool(raw["converged"] or raw["status"] in _STALLED)

    def _finish(self, raw: dict[str, Any], req: _Request, build: float, t0: float,
                iterations: int, info: dict[str, Any]) -> MinTimeResult:
        verdict = self._assess(raw, req)
        ver: Verification = verdict["verification"]
        model, bc = req.model, req.bc
        control: ControlHistory = raw["control"]
        ks = ver.knots
        phases: tuple[Phase, ...] = ()
        if ks is not None:
            phases = (self._multiphase_phases(raw, ks, req) if self.method == "multiphase"
                      else self._collocation_phases(raw, ks, ver, req))
        info = dict(info)
        info.update({k: raw[k] for k in ("durations", "torques", "interval_torque",
                                         "ipopt_time_s", "meshes") if k in raw})
        if self.method == "multiphase":  # the NLP's arcs, split at r = 0 (max+, cruise-, ...)
            info["subphases"] = tuple(raw["structure"])
        info.update(ipopt_status=verdict["ipopt_status"], scale=ver.scale,
                    defect_components=ver.components, plan_duration=req.bound,
                    relative_to_plan=verdict["relative_to_plan"],
                    inf_du=raw.get("inf_du", math.nan))
        if ks is not None:
            info["resimulated_final_state"] = np.append(ks[-1, :1] + req.psi0, ks[-1, 1:])
        return MinTimeResult(
            success=verdict["success"], status=verdict["status"], message=verdict["message"],
            duration=float(raw["duration"]),
            switch_times=tuple(float(s) for s in raw["switch_times"]), phases=phases,
            t=raw["t"], psi=raw["psi"] + req.psi0, r=raw["r"], u=raw["u"],
            iterations=iterations, build_time_s=build,
            solve_time_s=time.perf_counter() - t0 - build, method=self.method,
            defect=float(ver.defect), defect_tol=self.defect_tol,
            structure=tuple(p.kind for p in phases), info=info, model=model, psi0=req.psi0,
            psi3=req.psi3, r0=bc.r0, r3=bc.r3, control=control, _knots=ks,
            _scale=(ver.scale.heading, ver.scale.rate), _held=ver.held)

    @staticmethod
    def _multiphase_phases(raw: dict[str, Any], ks: np.ndarray, req: _Request
                           ) -> tuple[Phase, ...]:
        """Phases of a multiphase solution: the solved arcs, a sign split at ``r = 0`` merged
        back into its arc; durations are the solved duration variables (summed over a split).
        The roles are plan()'s when the kinds are its kinds (the same arcs), else ``""``."""
        durations = np.asarray(raw["durations"], dtype=float)
        torques = np.asarray(raw["torques"], dtype=float)
        starts = np.append(0.0, np.cumsum(durations))
        out = []
        m = req.model
        for _, subs in raw["phase_groups"]:
            j0, j1 = subs[0], subs[-1]
            out.append(Phase(kind=phase_kind(float(torques[j0]), m.u_min, m.u_max),
                             t_start=float(starts[j0]),
                             duration=float(np.sum(durations[j0:j1 + 1])),
                             u=float(torques[j0]), r_start=float(ks[j0, 1]),
                             r_end=float(ks[j1 + 1, 1]), psi_start=req.psi0 + float(ks[j0, 0]),
                             psi_end=req.psi0 + float(ks[j1 + 1, 0])))
        exact = req.exact.phases if req.exact is not None else ()
        if [p.kind for p in exact] == [p.kind for p in out]:
            out = [p._replace(role=e.role) for p, e in zip(out, exact, strict=True)]
        return tuple(out)

    @staticmethod
    def _collocation_phases(raw: dict[str, Any], ks: np.ndarray, ver: Verification,
                            req: _Request) -> tuple[Phase, ...]:
        """Estimated phases of a collocation solution, split at the estimated switch times;
        the torque of a phase is the median of its intervals' torques, its kind ``"bang+"`` /
        ``"bang-"`` within 1e-6 of the torque range of a bound, else ``"hold"``."""
        T = float(raw["duration"])
        sw = [s for s in raw["switch_times"] if 0.0 < s < T]
        edges = np.array([0.0, *sw, T])
        control: ControlHistory = raw["control"]
        inner = np.array(sw)
        if inner.size:
            dp, rr, _ = dense_states(req.model, control, ks, ver.scale, inner, ver.held)
        else:
            dp = rr = np.zeros(0)
        psi_b = np.concatenate([[ks[0, 0]], dp, [ks[-1, 0]]])
        r_b = np.concatenate([[ks[0, 1]], rr, [ks[-1, 1]]])
        u_iv = np.asarray(raw["interval_torque"], dtype=float)
        mids = control.edges[:-1] + 0.5 * control.durations
        n = len(edges) - 1
        m = req.model
        out = []
        for j in range(n):
            sel = (mids >= edges[j]) & (mids < edges[j + 1])
            u = float(np.median(u_iv[sel])) if np.any(sel) else float(
                u_iv[min(int(np.searchsorted(mids, edges[j])), u_iv.size - 1)])
            kind = phase_kind(u, m.u_min, m.u_max, tol=1e-6 * (m.u_max - m.u_min))
            out.append(Phase(kind=kind, t_start=float(edges[j]),
                             duration=float(edges[j + 1] - edges[j]), u=u,
                             r_start=float(r_b[j]), r_end=float(r_b[j + 1]),
                             psi_start=req.psi0 + float(psi_b[j]),
                             psi_end=req.psi0 + float(psi_b[j + 1])))
        return tuple(out)

    def _solve_multiphase(self, req: _Request, traj: Any, plan_note: str, t0: float
                          ) -> MinTimeResult:
        model, bc = req.model, req.bc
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
                tried.append(self._summary(raw, req))
                if self._good(raw, req):
                    return self._finish(raw, req, build, t0, iterations,
                                        {"guess": plan_note, "candidates": tried})
                first = raw
                # converged but not verified: the same structure and guess on finer meshes
                # (arcs with two time scales, e.g. a brake through the slow rates of an
                # anti-damped vehicle; docs/numeric.md, "Multiphase")
                for factor in _REFINE if self._usable(raw) else ():
                    K = factor * self.intervals
                    nlp, b = self._nlp(structure, K)
                    raw = nlp.solve(model, bc, guess, warm=True)
                    build += b + raw["build_time_s"]
                    iterations += raw["iterations"]
                    tried.append(self._summary(raw, req) | {"intervals": K})
                    if self._good(raw, req):
                        return self._finish(raw, req, build, t0, iterations,
                                            {"guess": plan_note, "candidates": tried,
                                             "intervals": K})
        best: dict[str, Any] | None = None
        searched: list[dict[str, Any]] = []
        for structure in candidate_structures(model, bc):
            nlp, b = self._nlp(structure)
            raw = nlp.solve(model, bc, heuristic_guess(model, bc, structure))
            build += b + raw["build_time_s"]
            self.build_times[structure] = nlp.build_time_s
            iterations += raw["iterations"]
            for _ in range(_SEARCH_REGRADES):  # re-solve on meshes graded from the solution
                if not self._usable(raw):
                    break
                raw2 = nlp.solve(model, bc, _guess_from_raw(raw))
                iterations += raw2["iterations"]
                if not self._usable(raw2):
                    break
                change = abs(raw2["duration"] - raw["duration"])
                raw = raw2
                if change <= 1e-13 * raw["duration"] and self._good(raw, req):
                    break
            tried.append(self._summary(raw, req))
            searched.append(raw)
            if self._good(raw, req) and (best is None or raw["duration"] < best["duration"]):
                best = raw
        info = {"guess": plan_note + ("; searched" if traj is not None else ""),
                "candidates": tried}
        if best is None:  # the converged candidates, fastest first, on finer meshes
            for raw0 in sorted((r for r in searched if self._usable(r)),
                               key=lambda r: r["duration"]):
                for factor in _REFINE:
                    K = factor * self.intervals
                    nlp, b = self._nlp(tuple(raw0["structure"]), K)
                    raw = nlp.solve(model, bc, _guess_from_raw(raw0))
                    build += b + raw["build_time_s"]
                    iterations += raw["iterations"]
                    tried.append(self._summary(raw, req) | {"intervals": K})
                    if self._good(raw, req):
                        return self._finish(raw, req, build, t0, iterations,
                                            info | {"intervals": K})
                    if not self._usable(raw):
                        break
                    raw0 = raw
        if best is None:  # report the failure closest to a success
            pool = [first] if first is not None else []
            pool += [r for r in searched if self._usable(r)] or searched
            best = min(pool, key=lambda r: (not self._usable(r),
                                            self._assess(r, req)["verification"].defect))
        return self._finish(best, req, build, t0, iterations, info)

    def _solve_collocation(self, req: _Request, traj: Any, plan_note: str, t0: float
                           ) -> MinTimeResult:
        model, bc = req.model, req.bc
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
            tried.append(self._summary(raw, req))
            if first is None:
                first = raw
            if self._good(raw, req):
                break
        else:
            raw = first
        return self._finish(raw, req, build, t0, iterations,
                            {"guess": plan_note, "candidates": tried})

    def _summary(self, raw: dict[str, Any], req: _Request) -> dict[str, Any]:
        verdict = self._assess(raw, req)
        return {"structure": raw["structure"], "status": raw["status"],
                "duration": raw["duration"], "defect": verdict["verification"].defect,
                "success": verdict["success"], "iterations": raw["iterations"]}

    def _guess_from_multiphase(self, model: YawModel, bc: BoundaryConditions
                               ) -> tuple[float | None, Any, float]:
        """Duration and ``state(t) -> (psi, r, u)`` of the multiphase optimum found without the
        closed form (``initial_guess="search"``), or ``(None, None)`` if that fails, and the
        time spent building its NLPs. ``bc`` starts at heading 0."""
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
    """Minimum-time heading manoeuvre by CasADi + Ipopt (``docs/numeric.md``).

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
