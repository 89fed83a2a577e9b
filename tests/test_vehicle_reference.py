"""The reference integration shared by the tot_vehicle and coupled-turn tests (no tests here).

The coupled equations are written out again, independently of ``tot_vehicle.dynamics`` (a 2x2
``numpy.linalg.solve`` of the mass matrix instead of the library's Cramer's rule), and
integrated with scipy's DOP853 at rtol 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["dop853", "phase_rudder", "reference_rhs", "rudder_of_phases"]


def reference_rhs(veh, delta_of_t=None, actuator=None):
    """The coupled equations (state u, v, r, psi, x, y[, delta]).

    ``delta_of_t(t)``: the rudder as a function of time (no rudder state); ``actuator``:
    ``(cmd, R, T)`` for a rudder state with rate limit ``R`` and/or lag ``T`` and command
    ``cmd(t)``."""
    m = veh.m
    M = np.array([[m - veh.Y_vdot, m * veh.x_g - veh.Y_rdot],
                  [m * veh.x_g - veh.N_vdot, veh.Iz - veh.N_rdot]])

    def rhs(t, s):
        u, v, r, psi = s[:4]
        d = delta_of_t(t) if actuator is None else s[6]
        X = (veh.X_uu * u * abs(u) + (m + veh.X_vr) * v * r + (veh.X_rr + m * veh.x_g) * r ** 2
             + veh.X_prop)
        Y = (veh.Y_vv * v * abs(v) + veh.Y_rr * r * abs(r) + veh.Y_uv * u * v
             + (veh.Y_ur - m) * u * r + veh.Y_uud * u * u * d)
        N = (veh.N_vv * v * abs(v) + veh.N_rr * r * abs(r) + veh.N_uv * u * v
             + (veh.N_ur - m * veh.x_g) * u * r + veh.N_uud * u * u * d)
        vd, rd = np.linalg.solve(M, [Y, N])
        out = [X / (m - veh.X_udot), vd, rd, r, u * math.cos(psi) - v * math.sin(psi),
               u * math.sin(psi) + v * math.cos(psi)]
        if actuator is not None:
            cmd, R, T = actuator
            c = cmd(t)
            w = (c - d) / T if T else (0.0 if c == d else math.copysign(R, c - d))
            if R is not None:
                w = max(-R, min(R, w))
            out.append(w)
        return out

    return rhs


def dop853(rhs, y0, t0, t1, events=None):
    """DOP853 at rtol = atol = 1e-12 with dense output."""
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True, events=events)
    assert sol.status >= 0, sol.message
    return sol


def phase_rudder(p, t, R=None, T=None):
    """The rudder angle at time ``t`` inside phase ``p`` of a refined turn, from its kind alone:
    ``bang``/``hold`` constant, ``ramp`` linear at ``+-R``, ``lag`` the exponential approach
    to the command with time constant ``T``."""
    tau = min(max(t - p.t_start, 0.0), p.duration)
    kind = p.kind.rstrip("+-")  # ("hold": a rudder held inside its bounds)
    if kind in ("bang", "hold"):
        return p.command
    if kind == "ramp":
        return p.delta_start + math.copysign(R, p.command) * tau
    return p.command + (p.delta_start - p.command) * math.exp(-tau / T)


def rudder_of_phases(phases, R=None, T=None):
    """:func:`phase_rudder` over a whole turn (the phase containing ``t``)."""

    def delta(t):
        for p in phases:
            if t < p.t_end or p is phases[-1]:
                return phase_rudder(p, t, R, T)
        raise AssertionError("unreachable")

    return delta
