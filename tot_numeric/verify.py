"""Independent re-simulation of a numeric input history, at the problem's own scale.

Collocation constraints hold only at the nodes, and the NLPs use the smoothed (collocation) or
sign-split (multiphase) forms of ``|r|``; so every result is re-integrated here on the *exact*
model :func:`tot_closedform.dynamics.yaw_acceleration` (with ``|r|``) and its defect reported
(``docs/numeric.md``, "Re-simulation" and "What success means").

The integrator is CasADi's CVODES (Adams; BDF if Adams gives up on a stiff model), restarted at
every segment of the input (a torque step or a change of torque rate), with relative and
absolute tolerance 1e-12 on the *scaled* state ``((psi - psi0)/L_psi, r/L_r[, u/L_u])``: the
heading span, the rate scale and the torque range of the manoeuvre. An absolute tolerance in
rad would be meaningless for a 1e-9 rad move and needlessly tight for a 1e6 rad one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import holding_torque, yaw_acceleration
from tot_closedform.errors import ConvergenceError, DivergenceError
from tot_closedform.model import YawModel

from .result import ControlHistory

__all__ = ["Scale", "Verification", "dense_states", "held_candidates", "held_knots",
           "problem_scale", "resimulate", "verify"]

_RTOL = 1e-12
_ATOL = 1e-12  # on the scaled states
_METHODS = ("adams", "bdf")  # Adams is 2.5x cheaper on these non-stiff arcs; BDF if stiff


@dataclass(frozen=True)
class Scale:
    """The scales of one manoeuvre that tolerances are relative to (``docs/numeric.md``).

    Attributes
    ----------
    heading : float
        ``L_psi`` (rad): the larger of ``|psi3 - psi0|`` and the heading span of the solution.
    rate : float
        ``L_r`` (rad/s): the largest of ``|r0|``, ``|r3|``, the peak ``|r|`` of the solution and
        the mean rate ``|psi3 - psi0| / T``.
    torque : float
        ``L_u`` (N m): the torque range ``u_max - u_min``.
    """

    heading: float
    rate: float
    torque: float


def problem_scale(model: YawModel, dpsi: float, r0: float, r3: float, duration: float,
                  psi_nodes: np.ndarray, r_nodes: np.ndarray) -> Scale:
    """The :class:`Scale` of a manoeuvre from its move ``dpsi`` (rad), boundary rates (rad/s),
    duration (s) and a solution's headings ``psi - psi0`` (rad) and rates (rad/s)."""
    psi_nodes = np.asarray(psi_nodes, dtype=float)
    r_nodes = np.asarray(r_nodes, dtype=float)
    span = 0.0
    peak = 0.0
    if psi_nodes.size and np.all(np.isfinite(psi_nodes)):
        span = float(max(np.max(psi_nodes), 0.0, dpsi) - min(np.min(psi_nodes), 0.0, dpsi))
    if r_nodes.size and np.all(np.isfinite(r_nodes)):
        peak = float(np.max(np.abs(r_nodes)))
    mean_rate = abs(dpsi) / duration if duration > 0.0 and math.isfinite(duration) else 0.0
    rate = max(abs(r0), abs(r3), peak, mean_rate)
    heading = max(abs(dpsi), span)
    if not heading > 0.0:  # a motion with no heading change at all: the rate over the time
        heading = rate * duration if math.isfinite(duration) else 0.0
    tiny = np.finfo(float).tiny
    return Scale(heading=max(heading, tiny), rate=max(rate, tiny),
                 torque=float(model.u_max - model.u_min))


@lru_cache(maxsize=4)
def _dae(slew: bool) -> dict[str, Any]:
    """The scaled ODE in the unit time ``tau = t / h`` of one segment of duration ``h``.

    States ``(p, q[, w])`` with ``psi = psi_start + L_psi p``, ``r = L_r q`` (``u = L_u w``);
    controls ``(h, u)`` (torque, N m) or ``(h, du/dt)`` (N m/s); parameters
    ``(a, b, alpha, L_psi, L_r, L_u)``."""
    p = ca.SX.sym("p")
    q = ca.SX.sym("q")
    h = ca.SX.sym("h")
    v = ca.SX.sym("v")
    a, b, alpha, lp, lr, lu = (ca.SX.sym(n) for n in ("a", "b", "alpha", "lp", "lr", "lu"))
    r = lr * q
    if slew:
        w = ca.SX.sym("w")
        u = lu * w
        x = ca.vertcat(p, q, w)
        ode = h * ca.vertcat(r / lp, yaw_acceleration(r, u, a, b, alpha) / lr, v / lu)
    else:
        x = ca.vertcat(p, q)
        ode = h * ca.vertcat(r / lp, yaw_acceleration(r, v, a, b, alpha) / lr)
    return {"x": x, "u": ca.vertcat(h, v), "p": ca.vertcat(a, b, alpha, lp, lr, lu),
            "ode": ode}


def _options(method: str) -> dict[str, Any]:
    return {"abstol": _ATOL, "reltol": _RTOL, "max_num_steps": 200000,
            "linear_multistep_method": method, "disable_internal_warnings": True}


@lru_cache(maxsize=64)
def _chain(n_segments: int, slew: bool, method: str) -> ca.Function:
    """CVODES over ``n_segments`` unit segments, restarted at each, chained in C++:
    ``(x0, controls (2, n), params) -> states at the segment ends (nx, n)``."""
    dae = _dae(slew)
    step = ca.integrator("resim_step", "cvodes", dae, 0.0, 1.0, _options(method))
    nx = dae["x"].size1()
    x0 = ca.MX.sym("x0", nx)
    us = ca.MX.sym("u", 2, n_segments)
    ps = ca.MX.sym("p", 6)
    xs = []
    xk = x0
    for k in range(n_segments):
        xk = step(x0=xk, u=us[:, k], p=ps)["xf"]
        xs.append(xk)
    return ca.Function("resim", [x0, us, ps], [ca.horzcat(*xs)], ["x0", "u", "p"], ["xf"])


def _params(model: YawModel, scale: Scale) -> list[float]:
    return [model.a, model.b, model.alpha, scale.heading, scale.rate, scale.torque]


def _run(model: YawModel, x0: list[float], h: np.ndarray, v: np.ndarray, slew: bool,
         scale: Scale) -> np.ndarray:
    """CVODES over consecutive segments from the scaled state ``x0``: the scaled states at
    their ends, ``(nx, len(h))``."""
    last: Exception | None = None
    for method in _METHODS:
        try:
            out = _chain(h.size, slew, method)(x0=x0, u=np.vstack([h, v]),
                                               p=_params(model, scale))
            xs = np.asarray(out["xf"])
            if np.all(np.isfinite(xs)):
                return xs
            last = DivergenceError("non-finite state")
        except RuntimeError as exc:  # CVODES gave up (e.g. a stiff arc under Adams)
            last = exc
    raise ConvergenceError(f"the CVODES re-integration failed: {last}") from None


def held_candidates(model: YawModel, control: ControlHistory, r_max: float | None,
                    tol: float) -> np.ndarray:
    """Segments whose torque holds the rate limit ``+-r_max`` (rad/s) at an *unstable*
    equilibrium, to ``tol`` of the torque range: a boolean mask (all False unless anti-damping
    ``b > 0`` makes ``df/dr = 2 a r_max + b > 0``; ``docs/numeric.md``, "Anti-damping").

    There the rate limit's boundary arc is a repelling equilibrium: open-loop re-integration
    amplifies any deviation (rounding, the NLP's tolerance) as ``exp(f_r t)``, so
    :func:`knots` holds the rate on such a segment instead, when it arrives at the limit."""
    m = control.durations.size
    if r_max is None or not 2.0 * model.a * r_max + model.b > 0.0 or m == 0:
        return np.zeros(m, dtype=bool)
    u_hold = float(holding_torque(r_max, model.a, model.b, model.alpha))
    u0 = np.asarray(control.u, dtype=float)
    u1 = u0 + (np.asarray(control.du_dt, dtype=float) * control.durations if control.slew
               else 0.0)
    span = tol * (model.u_max - model.u_min)
    out = np.zeros(m, dtype=bool)
    for sgn in (1.0, -1.0):  # (the holding torque of -r_max is -u_hold)
        out |= (np.abs(u0 - sgn * u_hold) <= span) & (np.abs(u1 - sgn * u_hold) <= span)
    return out


def knots(model: YawModel, r0: float, control: ControlHistory, scale: Scale) -> np.ndarray:
    """Re-integrated ``(psi - psi0, r[, u])`` at the ``M + 1`` segment boundaries.

    Raises
    ------
    ConvergenceError
        CVODES failed with both Adams and BDF.
    """
    return held_knots(model, r0, control, scale)[0]


def held_knots(model: YawModel, r0: float, control: ControlHistory, scale: Scale,
               r_max: float | None = None, hold_tol: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`knots`, holding the rate on the boundary arcs of an unstable rate limit.

    With ``r_max`` (rad/s) and anti-damping that makes ``+-r_max`` an unstable equilibrium, a
    segment whose torque holds ``+-r_max`` (:func:`held_candidates`, to ``hold_tol`` of the
    torque range) and that the re-integration enters within ``hold_tol`` of the rate scale
    from ``+-r_max`` is the boundary arc of the limit: the rate is held there at ``+-r_max``
    (``psi`` advances by ``+-r_max h``) instead of being integrated open loop
    (``docs/numeric.md``, "Anti-damping").

    Returns
    -------
    states : (M + 1, 2 or 3) ndarray
        As :func:`knots`.
    held : (M,) bool ndarray
        The segments held.
    deviation : float
        How far the held segments are from an exact hold, dimensionless: the largest rate
        jump on entering one (over the rate scale) and distance of its torque from the
        holding torque (over the torque range); 0 without held segments.

    Raises
    ------
    ConvergenceError
        CVODES failed with both Adams and BDF.
    """
    h = np.asarray(control.durations, dtype=float)
    m = h.size
    if control.slew:
        x0 = [0.0, r0 / scale.rate, float(control.u[0]) / scale.torque]
        v = np.asarray(control.du_dt, dtype=float)
    else:
        x0 = [0.0, r0 / scale.rate]
        v = np.asarray(control.u, dtype=float)
    cand = held_candidates(model, control, r_max, hold_tol) if hold_tol > 0.0 else None
    held = np.zeros(m, dtype=bool)
    deviation = 0.0
    if m == 0:
        xs = np.zeros((len(x0), 0))
    elif cand is None or not cand.any():
        xs = _run(model, x0, h, v, control.slew, scale)
    else:  # runs of ordinary segments between the candidates of a held cruise
        u_hold = float(holding_torque(r_max, model.a, model.b, model.alpha))
        u0 = np.asarray(control.u, dtype=float)
        u1 = u0 + (np.asarray(control.du_dt, dtype=float) * h if control.slew else 0.0)
        xs = np.zeros((len(x0), m))
        x = np.asarray(x0, dtype=float)
        k = 0
        while k < m:
            if cand[k]:
                rc = math.copysign(float(r_max), x[1])  # (r_max is set where cand is)
                jump = abs(x[1] * scale.rate - rc) / scale.rate
                if jump <= hold_tol:
                    x = x.copy()
                    x[0] += rc * h[k] / scale.heading
                    x[1] = rc / scale.rate
                    xs[:, k] = x
                    held[k] = True
                    uh = u_hold if rc > 0.0 else -u_hold  # (odd in r)
                    deviation = max(deviation, jump,
                                    max(abs(u0[k] - uh), abs(u1[k] - uh)) / scale.torque)
                    k += 1
                    continue
                j = k + 1  # not at the limit: integrated as any other segment
            else:
                j = k
                while j < m and not cand[j]:
                    j += 1
            xs[:, k:j] = _run(model, x.tolist(), h[k:j], v[k:j], control.slew, scale)
            x = xs[:, j - 1]
            k = j
    states = np.hstack([np.asarray(x0, dtype=float)[:, None], xs]).T
    states[:, 0] *= scale.heading
    states[:, 1] *= scale.rate
    if control.slew:
        states[:, 2] *= scale.torque
    return states, held, deviation


def resimulate(model: YawModel, psi0: float, r0: float, durations: np.ndarray,
               torques: np.ndarray, *, slew_rates: np.ndarray | None = None,
               scale: Scale | None = None) -> np.ndarray:
    """Integrate the exact model under a piecewise torque history.

    Parameters
    ----------
    model : YawModel
        The vehicle.
    psi0, r0 : float
        Initial heading (rad) and yaw rate (rad/s).
    durations : (M,) array
        Segment durations (s), ``>= 0``.
    torques : (M,) array
        Piecewise-constant torque (N m) on each segment; with ``slew_rates``, only
        ``torques[0]`` is used, as the initial torque of a continuous, piecewise-linear torque.
    slew_rates : (M,) array, optional
        Torque rate ``du/dt`` (N m/s) on each segment.
    scale : Scale, optional
        The scales of the tolerances; default: the rate scale is the larger of ``|r0|`` and
        the model's terminal rates (if finite, else the largest acceleration times the
        duration), the heading scale that rate times the total duration.

    Returns
    -------
    (M, 2) or (M, 3) array
        State ``(psi, r[, u])`` at the end of each segment (rad, rad/s, N m).
    """
    h = np.asarray(durations, dtype=float).ravel()
    u = np.asarray(torques, dtype=float).ravel()
    if slew_rates is None:
        control = ControlHistory(durations=h, u=u)
    else:
        control = ControlHistory(durations=h, u=np.full(h.size, u[0]),
                                 du_dt=np.asarray(slew_rates, dtype=float).ravel())
    if scale is None:
        top = max(model.terminal_rate_max, -model.terminal_rate_min)
        total = float(np.sum(h))
        if not math.isfinite(top):
            top = max(model.c_max, -model.c_min) * total
        rate = max(abs(r0), top, np.finfo(float).tiny)
        scale = Scale(heading=max(rate * total, np.finfo(float).tiny), rate=rate,
                      torque=model.u_max - model.u_min)
    states = knots(model, r0, control, scale)[1:]
    states[:, 0] += psi0
    return states


def dense_states(model: YawModel, control: ControlHistory, knot_states: np.ndarray,
                 scale: tuple[float, float] | Scale, t: np.ndarray,
                 held: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(psi - psi0, r, u)`` at times ``t`` inside ``[0, T)`` (s), by CVODES from the segment
    starts ``knot_states`` (see :func:`knots`) with output at every requested time; on the
    ``held`` segments (:func:`held_knots`) the rate held from their end knot."""
    sc = scale if isinstance(scale, Scale) else Scale(scale[0], scale[1],
                                                      model.u_max - model.u_min)
    t = np.asarray(t, dtype=float)
    edges = control.edges
    m = control.durations.size
    k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, m - 1)
    local = t - edges[k]
    psi = np.empty(t.size)
    r = np.empty(t.size)
    u0 = np.asarray(control.u, dtype=float)[k]
    u = u0 + (np.asarray(control.du_dt, dtype=float)[k] * local if control.slew else 0.0)
    dae = _dae(control.slew)
    params = _params(model, sc)
    for seg in np.unique(k):
        sel = np.flatnonzero(k == seg)
        h = float(control.durations[seg])
        start = knot_states[seg]
        if held is not None and held[seg]:
            end = knot_states[seg + 1]
            psi[sel] = end[0] - end[1] * (h - local[sel])
            r[sel] = end[1]
            continue
        x0 = [0.0, start[1] / sc.rate] + ([start[2] / sc.torque] if control.slew else [])
        tau = np.clip(local[sel] / h, 0.0, 1.0) if h > 0.0 else np.zeros(sel.size)
        grid, inverse = np.unique(tau, return_inverse=True)
        vals = np.zeros((len(x0), grid.size))
        vals[:, :] = np.asarray(x0)[:, None]
        pos = grid > 0.0
        if np.any(pos):
            v = float(control.du_dt[seg]) if control.slew else float(control.u[seg])
            vals[:, pos] = _integrate_grid(dae, x0, [h, v], params, grid[pos])
        psi[sel] = start[0] + vals[0, inverse] * sc.heading
        r[sel] = vals[1, inverse] * sc.rate
    return psi, r, u


def _integrate_grid(dae: dict[str, Any], x0: list[float], control: list[float],
                    params: list[float], grid: np.ndarray) -> np.ndarray:
    last: Exception | None = None
    for method in _METHODS:
        try:
            F = ca.integrator("dense", "cvodes", dae, 0.0, grid.tolist(), _options(method))
            xs = np.asarray(F(x0=x0, u=np.tile(np.asarray(control)[:, None], grid.size),
                              p=params)["xf"])
            if np.all(np.isfinite(xs)):
                return xs
        except RuntimeError as exc:
            last = exc
    raise ConvergenceError(f"the CVODES evaluation of the trajectory failed: {last}")


@dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify`.

    Attributes
    ----------
    defect : float
        Dimensionless: the largest of the components below, each divided by its scale
        (``inf`` if the re-integration failed).
    components : dict
        Absolute errors: ``heading`` (rad) and ``rate`` (rad/s) at the end, ``torque`` (N m)
        at the end (slew limit only), ``rate_limit`` (rad/s) by which the re-integrated rate
        exceeds ``r_max`` at a segment boundary.
    scale : Scale
        The scales.
    knots : ndarray or None
        Re-integrated ``(psi - psi0, r[, u])`` at the segment boundaries.
    note : str
        Why the re-integration failed, if it did.
    held : ndarray or None
        The segments on which the rate was held at an unstable rate limit
        (:func:`held_knots`), or None.
    """

    defect: float
    components: dict[str, float]
    scale: Scale
    knots: np.ndarray | None
    note: str = ""
    held: np.ndarray | None = None


def verify(model: YawModel, dpsi: float, r0: float, r3: float, r_max: float | None,
           control: ControlHistory, psi_nodes: np.ndarray, r_nodes: np.ndarray,
           hold_tol: float = 0.0) -> Verification:
    """Re-integrate ``control`` from ``(0, r0)`` and measure how far it lands from
    ``(dpsi, r3)`` (and, with a slew limit, from the holding torque of ``r3``), relative to the
    problem's :class:`Scale` (``docs/numeric.md``). ``hold_tol`` > 0: hold the rate on the
    boundary arcs of an unstable rate limit (:func:`held_knots`), their distance from an exact
    hold a component of the defect (``hold``, dimensionless)."""
    T = float(np.sum(control.durations))
    scale = problem_scale(model, dpsi, r0, r3, T, psi_nodes, r_nodes)
    try:
        ks, held, deviation = held_knots(model, r0, control, scale, r_max, hold_tol)
    except ConvergenceError as exc:
        return Verification(math.inf, {}, scale, None, str(exc))
    end = ks[-1]
    comp = {"heading": abs(float(end[0]) - dpsi), "rate": abs(float(end[1]) - r3)}
    rel = [comp["heading"] / scale.heading, comp["rate"] / scale.rate]
    if held.any():
        comp["hold"] = deviation
        rel.append(deviation)
    if control.slew:
        comp["torque"] = abs(float(end[2]) - float(holding_torque(r3, model.a, model.b,
                                                                   model.alpha)))
        rel.append(comp["torque"] / scale.torque)
    if r_max is not None:
        comp["rate_limit"] = max(0.0, float(np.max(np.abs(ks[:, 1]))) - r_max)
        rel.append(comp["rate_limit"] / scale.rate)
    return Verification(float(max(rel)), comp, scale, ks, held=held if held.any() else None)
