"""``solve_min_time_turn(..., sample_time=h)``: the rudder command held over each control
period (issue 18: no phase a 20 ms controller cannot apply). The sampled turn lasts a whole
number of periods, never less than the continuous optimum, every command change on the grid;
verified here by DOP853 of the coupled equations written again (``test_vehicle_reference``),
with the commands as a function of time (and the fin lag integrated as a state), and by the
library's simulator replaying the schedule through the vehicle's actuator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_vehicle_reference import dop853, reference_rhs

import tot_numeric.coupled as coupled
from tot_closedform import Actuator
from tot_closedform.errors import InvalidParameterError
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

REMUS = Vehicle.preset("remus100_prestero")
NPS = Vehicle.preset("npsauv_healey")
DEG = math.pi / 180.0


def _command(res):
    """The rudder target (rad) as a function of time, from the phases alone."""
    starts = np.array([p.t_start for p in res.phases])
    cmds = [p.command for p in res.phases]

    def c(t):
        return cmds[max(0, int(np.searchsorted(starts, t, side="right")) - 1)]

    return c


def _dop853_misses(res, lag=None):
    veh = res.vehicle
    c = _command(res)
    if lag is None:
        rhs, y = reference_rhs(veh, c), [veh.U0, 0, 0, res.psi0, 0, 0]
    else:
        rhs, y = reference_rhs(veh, actuator=(c, None, lag)), [veh.U0, 0, 0, res.psi0, 0, 0, 0]
    for p in res.phases:
        y = dop853(rhs, y, p.t_start, p.t_end).y[:, -1]
    out = {"psi": abs(y[3] - res.psi3) / abs(res.psi3 - res.psi0),
           "r": abs(y[2]) / float(np.max(np.abs(res.r)))}
    if res.terminal == "straight":
        out["v"] = abs(y[1]) / float(np.max(np.abs(res.v)))
        if lag is not None:
            out["delta"] = abs(y[6]) / veh.delta_max
    return out


@pytest.mark.parametrize("veh,deg,h,terminal", [
    (REMUS, 90, 0.02, "straight"), (REMUS, 90, 0.1, "straight"), (REMUS, 45, 0.02, "heading"),
    (NPS, 90, 0.1, "straight")],
    ids=["remus-90-20ms", "remus-90-100ms", "remus-45-heading-20ms", "nps-90-100ms"])
def test_a_sampled_turn_is_on_the_grid_and_not_shorter(veh, deg, h, terminal):
    cont = solve_min_time_turn(veh, deg * DEG, terminal=terminal)
    res = solve_min_time_turn(veh, deg * DEG, terminal=terminal, sample_time=h)
    assert cont.success and res.success, res.message
    n = round(res.duration / h)
    assert res.duration == pytest.approx(n * h, rel=1e-12)
    assert n == math.ceil(cont.duration / h)  # the shortest grid duration there is
    assert res.duration >= cont.duration
    for p in res.phases:  # every command lasts whole periods, and changes on the grid
        k = p.duration / h
        assert k >= 1.0 - 1e-9 and abs(k - round(k)) < 1e-9, p
        assert abs(p.t_start / h - round(p.t_start / h)) < 1e-9
    assert res.structure == tuple(p.kind for p in res.phases)
    assert set(res.structure) <= {"bang+", "bang-", "hold"}
    assert all(veh.delta_max * -1 <= p.command <= veh.delta_max for p in res.phases)
    assert max(_dop853_misses(res).values()) < 1e-7
    f = veh.simulate(res.rudder_schedule, res.duration).final
    assert abs(f.psi - res.psi3) < 1e-7 * abs(res.psi3) and abs(f.r) < 1e-8


def test_a_sampled_turn_with_a_fin_lag_a_dead_time_and_a_sign():
    """A 0.2 s fin lag, a 50 ms dead time (not a multiple of the 20 ms period) and a sign of
    -1: T = d + N h, the commands (command units) replayed through that actuator land, and
    DOP853 with the lag as a state lands too."""
    d, h = 0.05, 0.02
    veh = REMUS.replace(actuator=Actuator(sign=-1, time_constant=0.2, delay=d))
    cont = solve_min_time_turn(veh, 60 * DEG)
    res = solve_min_time_turn(veh, 60 * DEG, sample_time=h)
    assert cont.success and res.success, res.message
    n = round((res.duration - d) / h)
    assert res.duration == pytest.approx(d + n * h, rel=1e-12)
    assert n == math.ceil((cont.duration - d) / h) and res.duration >= cont.duration
    assert res.phases[0].kind == "hold" and res.phases[0].duration == d  # the dead time
    assert set(res.structure[1:]) <= {"lag+", "lag-", "hold"}
    for p in res.phases[1:]:
        assert abs(p.duration / h - round(p.duration / h)) < 1e-9 and p.duration >= h * 0.999
    f = veh.simulate(res.rudder_schedule, res.duration).final
    assert abs(f.psi - res.psi3) < 1e-7 * res.psi3 and abs(f.r) < 1e-8 and abs(f.delta) < 1e-8
    assert max(_dop853_misses(res, lag=0.2).values()) < 1e-6


def test_sample_time_with_a_rate_limit_is_an_honest_failure():
    coupled.clear_coupled_cache()
    res = solve_min_time_turn(REMUS, 60 * DEG, delta_rate_max=40 * DEG, sample_time=0.02)
    assert not res.success and res.status == "Not_Supported" and "rate limit" in res.message
    assert not any(isinstance(k, tuple) and k[0] in ("coll", "refine")
                   for k in coupled.dynamics.CACHE)


@pytest.mark.parametrize("bad", [0.0, -0.02, math.nan, math.inf, "0.02", True])
def test_bad_sample_times_are_refused(bad):
    with pytest.raises(InvalidParameterError, match="sample_time"):
        solve_min_time_turn(REMUS, 1.0, sample_time=bad)


def test_sample_time_needs_the_refinement():
    with pytest.raises(InvalidParameterError, match="refine"):
        solve_min_time_turn(REMUS, 1.0, sample_time=0.02, refine=False)
