"""The whole actuator in the coupled minimum-time turn (``Vehicle.actuator``): its sign (the
schedule in command units), its command limits (the rudder's travel), its dead time (drift,
then the turn without it) together with its lag.

References independent of the solver: the coupled equations written again and integrated by
DOP853 (``test_vehicle_reference``), with the rudder rebuilt from the phase kinds alone (or, for
the drift of a dead time, held constant); ``vehicle.simulate`` replays the returned commands
through the library's own actuator model (sign, limits, delay)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_vehicle_reference import dop853, reference_rhs, rudder_of_phases

from tot_closedform import Actuator
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

REMUS = Vehicle.preset("remus100_prestero")
DEG = math.pi / 180.0


def _misses(res, final) -> dict:
    """The final state's misses of the target, relative to the turn's scale."""
    scale_r = float(np.max(np.abs(res.r)))
    out = {"psi": abs(final[3] - res.psi3) / max(abs(res.psi3 - res.psi0), 1e-6),
           "r": abs(final[2]) / scale_r}
    if res.terminal == "straight":
        out["v"] = abs(final[1]) / float(np.max(np.abs(res.v)))
    return out


def _dop853_final(res, x0, lag=None):
    """DOP853 of the reference equations from ``x0`` (u, v, r, psi, x, y[, delta]), the rudder
    rebuilt from the phases (kinds, commands and lag alone), phase by phase."""
    veh = res.vehicle
    y = np.array(x0[:6], dtype=float)
    rud = rudder_of_phases(res.phases, None, lag)
    for p in res.phases:
        y = dop853(reference_rhs(veh, lambda t: rud(t)), y, p.t_start, p.t_end).y[:, -1]
    return y


@pytest.fixture(scope="module")
def base():
    res = solve_min_time_turn(REMUS, 90 * DEG)
    assert res.success, res.message
    return res


def test_a_sign_of_minus_one_gives_the_same_turn_in_command_units(base):
    neg = REMUS.replace(actuator=Actuator(sign=-1))
    res = solve_min_time_turn(neg, 90 * DEG)
    assert res.success, res.message
    assert res.duration == pytest.approx(base.duration, rel=1e-12)
    assert [p.command for p in res.phases] == [p.command for p in base.phases]  # rudder angles
    sched = res.rudder_schedule
    assert [c for _, c in sched] == [-c for _, c in base.rudder_schedule]  # commands
    # replayed through the sign -1 actuator the commands give the turn
    sim = neg.simulate(sched, res.duration)
    f = sim.final
    assert max(_misses(res, [f.surge, f.v, f.r, f.psi]).values()) < 1e-7
    # and through a sign +1 actuator the mirror turn (the model is odd in v, r, delta)
    mirror = REMUS.simulate(sched, res.duration).final
    assert mirror.psi == pytest.approx(-res.psi3, abs=1e-7) and abs(mirror.r) < 1e-8
    assert max(_misses(res, _dop853_final(res, [REMUS.U0, 0, 0, 0, 0, 0])).values()) < 1e-7


def test_a_sign_of_minus_one_with_a_fin_lag():
    veh = REMUS.replace(actuator=Actuator(sign=-1, time_constant=0.2))
    res = solve_min_time_turn(veh, 45 * DEG)
    assert res.success, res.message
    ref = solve_min_time_turn(REMUS, 45 * DEG, T_delta=0.2)
    assert res.duration == pytest.approx(ref.duration, rel=1e-10)
    f = veh.simulate(res.rudder_schedule, res.duration).final
    assert max(_misses(res, [f.surge, f.v, f.r, f.psi]).values()) < 1e-7
    assert abs(f.delta) < 1e-7  # ending straight with the rudder back at 0
    assert max(_misses(res, _dop853_final(res, [REMUS.U0, 0, 0, 0, 0, 0], lag=0.2)
                       ).values()) < 1e-6


def test_command_limits_are_the_rudder_travel(base):
    """Asymmetric command limits [-0.2, 0.1] rad: the bangs sit on them; through a sign -1
    actuator the limits [-0.1, 0.2] give the same rudder travel, so the same turn."""
    lim = REMUS.replace(actuator=Actuator(command_min=-0.2, command_max=0.1))
    res = solve_min_time_turn(lim, 90 * DEG)
    assert res.success, res.message and res.info["pmp"]["ok"]
    assert sorted({p.command for p in res.phases}) == [-0.2, 0.1]
    assert res.duration > base.duration  # less rudder than +-13.6 deg: slower
    assert max(_misses(res, _dop853_final(res, [REMUS.U0, 0, 0, 0, 0, 0])).values()) < 1e-7
    flipped = REMUS.replace(actuator=Actuator(sign=-1, command_min=-0.1, command_max=0.2))
    other = solve_min_time_turn(flipped, 90 * DEG)
    assert other.success and other.duration == pytest.approx(res.duration, rel=1e-10)
    assert sorted({c for _, c in other.rudder_schedule}) == [-0.1, 0.2]
    f = flipped.simulate(other.rudder_schedule, other.duration).final
    assert max(_misses(other, [f.surge, f.v, f.r, f.psi]).values()) < 1e-7


@pytest.mark.parametrize("lag", [None, 0.2], ids=["ideal", "fin-lag"])
def test_a_dead_time_from_straight_running_adds_itself(lag):
    """Straight running holds during the dead time d (the rudder held at 0), so the optimum
    is d followed by the turn without a delay: T*(d) = d + T*(0), the same turn shifted."""
    d = 0.25
    ref = solve_min_time_turn(REMUS, 60 * DEG, T_delta=lag)
    veh = REMUS.replace(actuator=Actuator(delay=d, time_constant=lag or 0.0))
    res = solve_min_time_turn(veh, 60 * DEG)
    assert res.success, res.message
    assert res.duration == pytest.approx(d + ref.duration, rel=1e-10)
    assert res.dead_time == d and res.structure == ("hold",) + ref.structure
    assert res.phases[0].duration == d and res.phases[0].command == 0.0
    assert res.switch_times == pytest.approx((d,) + tuple(d + s for s in ref.switch_times))
    np.testing.assert_allclose(res.rudder_schedule, ref.rudder_schedule, rtol=1e-9)
    # the commands, given from t = 0, act d later in the library's simulator ...
    f = veh.simulate(res.rudder_schedule, res.duration).final
    assert max(_misses(res, [f.surge, f.v, f.r, f.psi]).values()) < 1e-7
    # ... and the phases' rudder, integrated here, lands on the target
    assert max(_misses(res, _dop853_final(res, [REMUS.U0, 0, 0, 0, 0, 0], lag)).values()) < 1e-6
    assert res.at(0.5 * d).psi == 0.0 and res.at(0.5 * d).u == 0.0


def test_a_dead_time_from_a_turning_start_drifts_first():
    """From a general state the vehicle drifts d seconds under the rudder it holds (0.04 rad
    here, no rudder state), then turns in minimum time from where the drift ends: the drift
    integrated here by DOP853, the turn without a delay solved from its end."""
    d, held = 0.4, 0.04
    x0 = [1.4, 0.02, 0.05, 0.3, 0.0, 0.0, held]
    psi3 = 0.3 + 50 * DEG
    drift = dop853(reference_rhs(REMUS, lambda t: held), x0[:6], 0.0, d).y[:, -1]
    after = solve_min_time_turn(REMUS, psi3, x0=list(drift[:4]))
    assert after.success, after.message
    veh = REMUS.replace(actuator=Actuator(delay=d))
    res = solve_min_time_turn(veh, psi3, x0=x0)
    assert res.success, res.message
    assert res.duration == pytest.approx(d + after.duration, rel=1e-8)
    assert res.phases[0].kind == "hold" and res.phases[0].command == held
    assert res.phases[0].psi_end == pytest.approx(drift[3], abs=1e-9)
    final = _dop853_final(res, x0)
    assert max(_misses(res, final).values()) < 1e-7
    f = veh.simulate(res.rudder_schedule, res.duration, x0=x0).final
    assert max(_misses(res, [f.surge, f.v, f.r, f.psi]).values()) < 1e-7
