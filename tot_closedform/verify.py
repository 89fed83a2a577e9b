"""Independent verification of a plan by numerical integration (scipy's DOP853).

scipy is not a runtime dependency of tot (it is in the ``test`` extra); this module imports it
when called. The integration knows nothing of the closed form: it takes the torque of each
phase and integrates ``psi' = r``, ``r' = a r|r| + b r + u/alpha`` (paper eq. 7), restarting at
``r = 0`` where ``|r|`` has its kink so that the integrator's error control is not fooled.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .model import YawModel

__all__ = ["final_miss", "integrate_phases"]


def integrate_phases(model: YawModel, psi0: float, r0: float, phases: Iterable,
                     rtol: float = 1e-12, atol: float = 1e-14,
                     t_eval: Sequence[float] | None = None):
    """Integrate the model through ``phases`` (objects with ``t_start``, ``t_end``, ``u``).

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
            return [y[1], model.a * y[1] * abs(y[1]) + model.b * y[1] + u / model.alpha]

        t = ph.t_start
        while t < ph.t_end:
            sol = solve_ivp(rhs, (t, ph.t_end), y, method="DOP853", rtol=rtol, atol=atol,
                            events=cross if y[1] != 0.0 else None,
                            dense_output=times.size > 0)
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed: {sol.message}")
            t_stop = float(sol.t[-1])
            for x in times[(times >= t) & (times <= t_stop)]:
                out.setdefault(float(x), sol.sol(x))
            y = sol.y[:, -1].copy()
            if sol.status == 1:  # stopped at r = 0: restart on the other side of the kink
                y[1] = 0.0
            t = t_stop
    return y, out


def final_miss(model: YawModel, psi0: float, r0: float, psi3: float, r3: float,
               phases: Iterable) -> tuple[float, float]:
    """Final-state miss ``(|psi(T) - psi3|, |r(T) - r3|)`` (rad, rad/s) of the torque schedule
    ``phases`` by two DOP853 integrations with different tolerances (rtol/atol 1e-12/1e-14 and
    1e-13/1e-15), the smaller of the two.

    A wrong schedule misses in both; DOP853's occasional glitch (seen on long, slow arcs that
    end at ``r = 0``, where the kink event lands a hair early) shows in one only."""
    phases = list(phases)
    misses = []
    for rtol, atol in ((1e-12, 1e-14), (1e-13, 1e-15)):
        y, _ = integrate_phases(model, psi0, r0, phases, rtol=rtol, atol=atol)
        misses.append((abs(y[0] - psi3), abs(y[1] - r3)))
    return min(misses)
