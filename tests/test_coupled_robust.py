"""Issue 18 (and issue 20, defect 8): the coupled solver returns on every valid vehicle (a
verified success, or a failure with its reason: never an exception), within its time budget;
reachability and settling come from the vehicle's own eigenvalues; a turn with a fin lag costs
no more than a few times the same turn without one.

Independent references: DOP853 of the coupled equations written again
(``test_vehicle_reference``), the rudder rebuilt from the phases alone."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_vehicle_reference import dop853, reference_rhs, rudder_of_phases

import tot_numeric.coupled as coupled
from tot_closedform.errors import InvalidParameterError
from tot_numeric import CoupledTurnResult, solve_min_time_turn
from tot_vehicle import Vehicle
from tot_vehicle.card import response_times, settle_time
from tot_vehicle.dynamics import COEFFICIENT_NAMES

REMUS = Vehicle.preset("remus100_prestero")
NPS = Vehicle.preset("npsauv_healey")
DEG = math.pi / 180.0


def _lands(res: CoupledTurnResult, lag: float | None = None) -> float:
    """The largest relative miss of the target by DOP853 of the reference equations under
    the rudder rebuilt from the phases."""
    veh = res.vehicle
    rud = rudder_of_phases(res.phases, veh.delta_rate_max, lag)
    y = np.array([veh.U0, 0.0, 0.0, res.psi0, 0.0, 0.0])
    for p in res.phases:
        y = dop853(reference_rhs(veh, lambda t: rud(t)), y, p.t_start, p.t_end).y[:, -1]
    miss = [abs(y[3] - res.psi3) / max(abs(res.psi3 - res.psi0), 1e-6),
            abs(y[2]) / float(np.max(np.abs(res.r)))]
    if res.terminal == "straight":
        miss.append(abs(y[1]) / float(np.max(np.abs(res.v))))
    return max(miss)


def test_a_small_sway_damping_no_longer_raises():
    """Y_uv = -1e-3 (REMUS): the reachability check simulated 40 m11/|Y_uv U0| = 1.7e6 s and
    raised DivergenceError; from the eigenvalues of M^-1 D (+1.33, -1.97 /s) and the surge's
    (0.159 /s) it is 40 x 6.3 s."""
    veh = REMUS.replace(Y_uv=-1e-3)
    taus = response_times(veh)
    assert taus[0] == pytest.approx((veh.m - veh.X_udot) / (2 * abs(veh.X_uu) * veh.U0))
    assert settle_time(veh) == pytest.approx(40.0 * taus[0]) and settle_time(veh) < 300.0
    # the presets keep their settle time (the surge is their slowest mode)
    surge = (REMUS.m - REMUS.X_udot) / (2 * abs(REMUS.X_uu) * REMUS.U0)
    assert settle_time(REMUS) == pytest.approx(40.0 * surge, rel=1e-14)
    t0 = time.perf_counter()
    res = solve_min_time_turn(veh, 1.0)
    assert time.perf_counter() - t0 < 60.0
    assert res.success, res.message
    assert _lands(res) < 1e-7


def test_a_marginal_mode_caps_the_settle_time():
    """A vehicle whose slowest time constant is more than 1e3 times its fastest (REMUS with
    a surge drag 1e4 times smaller: 6.3e4 s against 0.43 s): the settle time is capped at 1e3
    times the fastest, and the reachability of this unstable vehicle is left to the NLPs (and
    said in info)."""
    veh = REMUS.replace(X_uu=REMUS.X_uu * 1e-4)
    taus = response_times(veh)
    assert taus[0] > 1e4 and settle_time(veh) == pytest.approx(40e3 * taus[-1])
    res = solve_min_time_turn(veh, 30 * DEG, max_wall_time=30.0)
    assert isinstance(res, CoupledTurnResult)
    assert "not decided" in res.info["reachability"]
    if res.success:
        assert _lands(res) < 1e-6


def test_the_time_budget_bounds_the_call():
    coupled.clear_coupled_cache()
    t0 = time.perf_counter()
    res = solve_min_time_turn(REMUS, 90 * DEG, max_wall_time=1e-3)
    spent = time.perf_counter() - t0
    assert not res.success and "max_wall_time" in res.message
    assert spent < 20.0  # one NLP build and one Ipopt iteration at most
    with pytest.raises(InvalidParameterError, match="max_wall_time"):
        solve_min_time_turn(REMUS, 1.0, max_wall_time=-1.0)


def test_a_fin_lag_turn_costs_less_than_ten_turns_without():
    """The NPS AUV 180 deg with a 0.1 s fin lag took 7 times the same turn without it (CPU,
    both cold, side by side): the collocation's rudder nodes were bounded (its polynomial of a
    lag 13 times shorter than an interval overshoots the bound, so the command went interior
    and the structure was read at 160 intervals only); with that fixed, the last lag phase's
    guess was ten times too long (Newton failed, Ipopt on the shooting NLP took 37 s) until it
    was computed from the rudder's own history. Now about 1.3 times."""
    def cold(**kw):
        coupled.clear_coupled_cache()
        t0 = time.process_time()
        res = solve_min_time_turn(NPS, 180 * DEG, **kw)
        return res, time.process_time() - t0

    plain, t_plain = cold()
    lag, t_lag = cold(T_delta=0.1)
    assert plain.success and lag.success, (plain.message, lag.message)
    assert lag.info["collocation"]["intervals"] == 40  # read at the first mesh
    assert t_lag < 10.0 * t_plain, (t_lag, t_plain)
    assert 0.0 < lag.duration - plain.duration < 3 * 0.1
    assert _lands(lag, 0.1) < 1e-6


def test_a_one_millisecond_fin_lag_is_refined():
    """The shortest lag accepted (1 ms, 1/5000 of the turn): the rudder crosses 0 in the
    last phase after T_delta ln 2; T* exceeds the turn without a lag by about T_delta."""
    free = solve_min_time_turn(REMUS, 60 * DEG)
    res = solve_min_time_turn(REMUS, 60 * DEG, T_delta=1e-3)
    assert res.success, res.message
    assert res.phases[-1].duration == pytest.approx(1e-3 * math.log(2.0), rel=1e-3)
    assert 0.0 < res.duration - free.duration < 3e-3
    assert _lands(res, 1e-3) < 1e-6


@st.composite
def _vehicles(draw):
    base = draw(st.sampled_from([REMUS, NPS]))
    names = draw(st.lists(st.sampled_from(COEFFICIENT_NAMES), min_size=1, max_size=5,
                          unique=True))
    factors = {n: 10.0 ** draw(st.floats(-3.0, 3.0)) for n in names}
    try:
        return base.replace(**{n: getattr(base, n) * f for n, f in factors.items()})
    except InvalidParameterError:
        assume(False)


@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(veh=_vehicles(), deg=st.floats(5.0, 180.0), terminal=st.sampled_from(["straight",
                                                                           "heading"]))
def test_every_valid_vehicle_gets_a_result(veh, deg, terminal):
    """Perturbed presets (one to five coefficients scaled by 1e-3 to 1e3): the solver returns
    a result within its budget; a success lands in the independent integration."""
    budget = 20.0
    t0 = time.perf_counter()
    res = solve_min_time_turn(veh, deg * DEG, terminal=terminal, max_wall_time=budget)
    assert time.perf_counter() - t0 < budget + 30.0
    assert isinstance(res, CoupledTurnResult) and res.message
    if res.success:
        assert res.defect <= res.defect_tol
        assert _lands(res) < 1e-6
    else:
        assert res.status and res.message
