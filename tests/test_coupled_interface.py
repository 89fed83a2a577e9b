"""The coupled turn as a manoeuvre result (issue 16): ``at(t)`` is a yaw reference
``TrajectoryState(psi, r, rdot, u)`` with the boundary convention of ``docs/api.md``, the full
vehicle state is ``state_at(t)``, the phases use the shared vocabulary, and
``tot_control.simulate`` takes the result as its reference.

References independent of the solver: the coupled equations written again
(``test_vehicle_reference.reference_rhs``) for the yaw acceleration, and the state of the
result's own re-integration for the boundary values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_vehicle_reference import reference_rhs

from tot_closedform import TrajectoryState
from tot_closedform.errors import InvalidParameterError
from tot_control import SMC, VehiclePlant, simulate
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle, VehicleState

REMUS = Vehicle.preset("remus100_prestero")
DEG = math.pi / 180.0
VOCABULARY = {"bang+", "bang-", "hold", "ramp+", "ramp-", "lag+", "lag-"}


@pytest.fixture(scope="module")
def turns():
    out = {"straight": solve_min_time_turn(REMUS, 60 * DEG),
           "heading": solve_min_time_turn(REMUS, 60 * DEG, terminal="heading")}
    assert all(r.success for r in out.values())
    return out


@pytest.mark.parametrize("terminal", ["straight", "heading"])
def test_at_is_the_yaw_reference_of_the_turn(turns, terminal):
    res = turns[terminal]
    T = res.duration
    t = np.linspace(0.0, T, 23)
    ref = res.at(t)
    assert isinstance(ref, TrajectoryState) and ref.psi.shape == t.shape
    st = res.state_at(t)
    assert isinstance(st, VehicleState)
    np.testing.assert_array_equal(ref.psi, st.psi)
    np.testing.assert_array_equal(ref.r, st.r)
    np.testing.assert_array_equal(ref.u, st.delta)  # the rudder angle applied (rad)
    assert np.all(np.abs(ref.u) <= REMUS.delta_max * (1 + 1e-12))
    # rdot: the yaw acceleration of the coupled equations (written again) at that state
    for k in range(t.size):
        f = reference_rhs(REMUS, lambda _t, k=k: ref.u[k])(
            t[k], [st.surge[k], st.v[k], st.r[k], st.psi[k], st.x[k], st.y[k]])
        assert ref.rdot[k] == pytest.approx(f[2], rel=1e-9, abs=1e-12)
    # and the derivative of r inside the first phase (a central difference)
    tm, h = 0.5 * res.phases[0].t_end, 1e-4
    dr = (res.at(tm + h).r - res.at(tm - h).r) / (2 * h)
    assert float(res.at(tm).rdot) == pytest.approx(float(dr), rel=1e-6)


@pytest.mark.parametrize("terminal", ["straight", "heading"])
def test_at_holds_the_boundary_state_outside_the_turn(turns, terminal):
    res = turns[terminal]
    T = res.duration
    before = res.at(np.array([-5.0, -1e-9]))
    np.testing.assert_array_equal(before.psi, res.psi0)
    np.testing.assert_array_equal(before.r, 0.0)
    np.testing.assert_array_equal(before.rdot, 0.0)
    np.testing.assert_array_equal(before.u, 0.0)  # straight running's rudder
    after = res.at(np.array([T * (1 + 1e-12), T + 1.0, T + 1e6]))
    end = res.state_at(T)
    np.testing.assert_array_equal(after.psi, end.psi)
    np.testing.assert_array_equal(after.r, end.r)
    np.testing.assert_array_equal(after.rdot, 0.0)
    assert abs(end.psi - res.psi3) < 1e-7 and abs(end.r) < 1e-9
    # the rudder that holds the end: 0 on a straight course; on the heading, the last one
    np.testing.assert_array_equal(after.u, 0.0 if terminal == "straight" else end.delta)
    assert res.state_at(T + 5.0) == end and res.state_at(-1.0) == res.state_at(0.0)
    # a scalar time gives 0-d arrays; a non-finite time is refused
    assert res.at(0.3).psi.shape == ()
    for bad in (math.nan, math.inf, -math.inf, [0.0, math.nan]):
        with pytest.raises(InvalidParameterError, match="finite"):
            res.at(bad)
        with pytest.raises(InvalidParameterError, match="finite"):
            res.state_at(bad)


@pytest.mark.parametrize("kw", [{}, {"delta_rate_max": 40 * DEG}, {"T_delta": 0.2}],
                         ids=["ideal", "rate-limit", "fin-lag"])
def test_phase_kinds_use_the_shared_vocabulary(kw):
    res = solve_min_time_turn(REMUS, 45 * DEG, **kw)
    assert res.success, res.message
    assert res.structure == tuple(p.kind for p in res.phases)
    assert set(res.structure) <= VOCABULARY
    if "delta_rate_max" in kw:  # the rudder held at a bound behind a rate limit is a bang
        assert {"ramp-", "bang-", "ramp+"} <= set(res.structure)
        for p in res.phases:
            if p.kind.startswith("bang"):
                assert p.delta_start == pytest.approx(p.command, abs=1e-9)
                assert p.delta_end == pytest.approx(p.command, abs=1e-9)


def test_tot_control_simulate_takes_the_turn_as_its_reference(turns):
    """It raised AttributeError ('VehicleState' has no 'rdot') before: SMC tracking of the
    coupled optimum on the coupled plant, the reference sampled from at()."""
    res = turns["straight"]
    model = REMUS.reduce("steady-turn", input="rudder")
    plant = VehiclePlant(REMUS, input="rudder")
    run = simulate(plant, SMC(model, 2.0, 0.5 * model.u_max, phi=0.05), res,
                   res.duration + 10.0, dt=0.005, controller_dt=0.02)
    ref = res.at(run.t)
    np.testing.assert_array_equal(run.psi_d, ref.psi)
    np.testing.assert_array_equal(run.rdot_d, ref.rdot)
    assert run.target == pytest.approx(res.psi3, abs=1e-7)
    assert abs(run.psi[-1] - res.psi3) < 0.5 * DEG  # the tracking lands on the heading
    assert run.metrics.reference_duration == res.duration


def test_a_result_without_trajectory_says_so():
    weak = REMUS.replace(N_uud=-0.3, Y_uud=0.5)  # r = 0 unreachable: no trajectory
    res = solve_min_time_turn(weak, 60 * DEG)
    assert not res.success and res.simulation is None
    for f in (res.at, res.state_at):
        with pytest.raises(InvalidParameterError, match="has none"):
            f(1.0)
