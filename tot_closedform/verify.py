"""Independent verification of a plan by numerical integration (scipy's DOP853).

scipy is not a runtime dependency of tot (it is in the ``test`` extra); this module imports it
when called. The integration knows nothing of the closed form: it takes the torque of each
phase and integrates ``psi' = r``, ``r' = a r|r| + b r + u/alpha`` (paper eq. 7) for the phase's
own duration, restarting at ``r = 0`` where ``|r|`` has its kink so that the integrator's error
control is not fooled (from the state it located there: zeroing ``r`` would inject ``r'`` times
the event's time error). A phase whose torque holds an unstable equilibrium rate (a cruise of a
vehicle with anti-damping, :func:`holds_unstable_rate`) is advanced with the rate held.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .model import YawModel

__all__ = ["HOLD_RTOL", "final_miss", "holds_unstable_rate", "integrate_phases"]

HOLD_RTOL = 1e-12
"""A torque holds a rate when ``r'`` vanishes to this fraction of its terms (the rounding of
a holding torque; :func:`holds_unstable_rate`)."""


def holds_unstable_rate(model: YawModel, r: float, u: float) -> bool:
    """Whether the torque ``u`` (N m) holds the rate ``r`` (rad/s) at an unstable equilibrium.

    True when the equilibrium repels, ``df/dr = 2 a |r| + b > 0``, and ``r' = f(r, u)``
    vanishes to :data:`HOLD_RTOL` of its terms ``|a| r^2 + |b r| + |u|/alpha``: on a vehicle
    with anti-damping ``b > 0`` a rate ``0 < |r| < b/(2|a|)`` held by its holding torque, the
    cruise of a plan whose rate limit is that low (``docs/structure.md``, "Anti-damping").
    There a perturbation ``e`` grows as ``e exp(f_r t)``: the rounding of the incoming state,
    ``~1e-16``, becomes ``1e-3`` after ``f_r t = 30``. Such a phase is the boundary arc of the
    rate limit, on which the rate is *held* (in practice by feedback), so
    :func:`integrate_phases` advances it as ``psi' = r``, ``r' = 0`` at the phase's own rate
    once this check says that the torque holds that rate and the integrated incoming rate is
    within 1e-6 of it: what a stable cruise's dynamics do by themselves (a deviation decays
    there as ``exp(f_r t)``, ``f_r < 0``). A wrong torque, or a rate that arrives farther off,
    is integrated like any other phase and misses."""
    fr = 2.0 * model.a * abs(r) + model.b
    if not fr > 0.0:
        return False
    terms = abs(model.a) * r * r + abs(model.b * r) + abs(u) / model.alpha
    return abs(model.f(r, u)) <= HOLD_RTOL * terms


def integrate_phases(model: YawModel, psi0: float, r0: float, phases: Iterable,
                     rtol: float = 1e-12, atol: float | tuple[float, float] = 1e-14,
                     t_eval: Sequence[float] | None = None, method: str = "DOP853"):
    """Integrate the model through ``phases`` (objects with ``t_start``, ``duration``, ``u``).

    The yaw model is autonomous, so each phase is integrated over its own time ``[0,
    duration]`` (s) from the state the previous one ended in: a phase of 1e-13 s at the end
    of a 1e6 s move keeps all its digits (``docs/api.md``: durations are stored exactly).

    Parameters
    ----------
    model : YawModel
        The yaw model; its right-hand side is :meth:`YawModel.f`.
    psi0, r0 : float
        Initial heading (rad) and yaw rate (rad/s).
    phases : iterable
        The torque schedule: ``u`` (N m) for ``duration`` (s) each, in order (records without
        a ``duration``, only ``t_start`` and ``t_end``, last ``t_end - t_start``).
    rtol, atol : float or pair of float, optional
        Integrator tolerances (``atol`` for ``(psi, r)`` when a pair).
    t_eval : sequence of float, optional
        Times (s from the start) at which to report the state; each is located in the phase
        whose ``[t_start, t_start + duration]`` contains it.
    method : str, optional
        The ``solve_ivp`` method: ``"DOP853"`` (the reference), or ``"Radau"`` for phases
        much longer than the model's time constant, where DOP853's stability limit costs it
        ``~ duration |2 a r + b|`` steps (Radau is A-stable and steps over the equilibrium;
        it crosses the kink of ``|r|`` at ``r = 0``, where the right-hand side is only once
        differentiable, under its error control instead of restarting there).

    Returns
    -------
    y : ndarray, shape (2,)
        Final ``(psi, r)`` (rad, rad/s).
    states : dict
        ``{t: (psi, r)}`` at the requested ``t_eval`` times (s).
    """
    from scipy.integrate import solve_ivp

    y = np.array([psi0, r0], dtype=float)
    times = np.asarray([] if t_eval is None else t_eval, dtype=float)
    out: dict[float, np.ndarray] = {}

    def cross(t, y):
        return y[1]

    cross.terminal = True
    for ph in phases:
        def rhs(t, y, u=ph.u):
            return [y[1], model.f(y[1], u)]

        dur = getattr(ph, "duration", None)  # (a record with only t_start, t_end: the difference)
        dur = float(ph.t_end - ph.t_start if dur is None else dur)
        # the requested times inside this phase, as times since its start
        inside = times[(times >= ph.t_start) & (times <= ph.t_start + dur)]
        local = np.clip(inside - ph.t_start, 0.0, dur)
        # a cruise on an unstable equilibrium (anti-damping, |r| < b/(2|a|)): the torque holds
        # the phase's rate (its own r_start where the record has one), which an integrator
        # would let drift away as exp(f_r t); see holds_unstable_rate
        r_ph = getattr(ph, "r_start", None)
        r_ph = float(y[1]) if r_ph is None else float(r_ph)
        if holds_unstable_rate(model, r_ph, float(ph.u)) and abs(y[1] - r_ph) <= 1e-6 * abs(
                r_ph):
            for x, loc in zip(inside, local, strict=True):
                out.setdefault(float(x), np.array([y[0] + r_ph * loc, r_ph]))
            y = np.array([y[0] + r_ph * dur, r_ph])
            continue
        tau = 0.0
        crossed = False  # the rate is monotone on a phase: it crosses r = 0 at most once
        while tau < dur:
            sol = solve_ivp(rhs, (tau, dur), y, method=method, rtol=rtol, atol=atol,
                            events=cross if y[1] != 0.0 and method == "DOP853"
                            and not crossed else None,
                            dense_output=local.size > 0)
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed: {sol.message}")
            tau_stop = float(sol.t[-1])
            for x, loc in zip(inside, local, strict=True):
                if tau <= loc <= tau_stop:
                    out.setdefault(float(x), sol.sol(loc))
            if sol.status == 1:
                # stopped at r = 0: the state solve_ivp returns there is its dense output,
                # whose error is not controlled (measured: 7e-9 rad/s at r' = -1000 rad/s^2,
                # 1000 times the step's); integrate again to the event time so that the
                # restart state is an error-controlled step end. Zeroing r instead would
                # inject r' times the event's time error.
                redo = solve_ivp(rhs, (tau, tau_stop), y, method=method, rtol=rtol,
                                 atol=atol)
                if redo.status < 0:
                    raise RuntimeError(f"solve_ivp failed: {redo.message}")
                y = redo.y[:, -1].copy()
                crossed = True
            else:
                y = sol.y[:, -1].copy()
            tau = tau_stop
    return y, out


def final_miss(model: YawModel, psi0: float, r0: float, psi3: float, r3: float,
               phases: Iterable, *, rate_scale: float = 1.0, heading_scale: float = 1.0,
               method: str = "DOP853") -> tuple[float, float]:
    """Final-state miss ``(|psi(T) - psi3|, |r(T) - r3|)`` (rad, rad/s) of the torque schedule
    ``phases`` by two integrations with different tolerances (rtol/atol 1e-12/1e-14 and
    1e-13/1e-15, the absolute ones times ``heading_scale`` for the heading and
    ``rate_scale`` for the rate), the smaller of the two.

    A wrong schedule misses in both; an integrator's unlucky step (at the kink of ``|r|``, or
    over a long equilibrated arc) shows in one only. A pass whose integration fails (the
    tighter tolerance can ask Radau for a step below the spacing of the floats over an arc
    of 1e64 time constants) is left out; when both fail, the failure is raised.

    Parameters
    ----------
    model, psi0, r0, psi3, r3, phases
        The model, the boundary conditions (rad, rad/s) and the torque schedule.
    rate_scale, heading_scale : float, optional
        The magnitudes of the rates (rad/s) and headings (rad) the absolute tolerances are
        relative to: pass the peak rate of a slow vehicle (a terminal rate of 1e-8 rad/s
        needs ``atol ~ 1e-22``), the heading change of a micro-radian move.
    method : str, optional
        ``"DOP853"`` or ``"Radau"`` (see :func:`integrate_phases`).
    """
    phases = list(phases)
    misses = []
    failure: RuntimeError | None = None
    for rtol, atol in ((1e-12, 1e-14), (1e-13, 1e-15)):
        try:
            y, _ = integrate_phases(model, psi0, r0, phases, rtol=rtol,
                                    atol=(atol * heading_scale, atol * rate_scale),
                                    method=method)
        except RuntimeError as exc:  # this tolerance's step size fell below the spacing
            failure = exc
            continue
        misses.append((abs(y[0] - psi3), abs(y[1] - r3)))
    if not misses:
        raise failure  # type: ignore[misc]
    return min(misses)
