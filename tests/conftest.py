"""Shared test helpers: the independent reference integrator (scipy DOP853)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tot_closedform import YawModel


def integrate_phases(model: YawModel, psi0: float, r0: float, phases, rtol: float = 1e-12,
                     t_eval=None):
    """Integrate ``psi' = r, r' = f(r, u)`` phase by phase (one solve_ivp call per phase, DOP853,
    split at r = 0 where |r| has its kink). Returns the final (psi, r) and, with ``t_eval``, the
    states at those times."""
    y = np.array([psi0, r0], dtype=float)
    t_eval = np.asarray([] if t_eval is None else t_eval, dtype=float)
    out = {}

    def cross(t, y):
        return y[1]

    cross.terminal = True
    for ph in phases:
        def rhs(t, y, u=ph.u):
            return [y[1], model.a * y[1] * abs(y[1]) + model.b * y[1] + u / model.alpha]

        t = ph.t_start
        while t < ph.t_end:
            sol = solve_ivp(rhs, (t, ph.t_end), y, method="DOP853", rtol=rtol, atol=1e-13,
                            events=cross if y[1] != 0.0 else None, dense_output=True)
            assert sol.status >= 0, sol.message
            t_stop = float(sol.t[-1])
            for x in t_eval[(t_eval >= t) & (t_eval <= t_stop)]:
                out.setdefault(float(x), sol.sol(x))
            y = sol.y[:, -1].copy()
            if sol.status == 1:  # stopped at r = 0: restart on the other side of the kink
                y[1] = 0.0
            t = t_stop
    return y, out


@pytest.fixture(scope="session")
def paper_model() -> YawModel:
    return YawModel.paper()
