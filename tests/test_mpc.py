"""tot_control.TimeOptimalMPC (issue 19, docs/mpc.md): the closed loop on the coupled REMUS
behind a 0.1 s / 30 deg/s fin at 20 ms, held to independent references: the actuator-aware
minimum-time turn T* of tot_numeric.solve_min_time_turn (its own verified optimum), the rudder
angle and rate read from the simulated plant's rudder state (not from the controller), the PTOS
autopilot's own command for the fallback; bad settings refused, bad samples survived.

The closed-loop runs use CasADi's virtual machine (no C compilation, which takes minutes the
first time) and give the solver a 0.3 s budget per call: the plan's quality is not to depend on
how loaded the test machine is; the per-call times against the 20 ms period are measured by
benchmarks/mpc.py and reported, not asserted here."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import tot_control.mpc as mpc_mod
from tot_closedform import Actuator, plan
from tot_closedform.errors import InvalidParameterError
from tot_control import Plant, TimeOptimalAutopilot, TimeOptimalMPC, VehiclePlant, simulate
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

TS = 0.02
DT = TS / 10
FIN_RATE = math.radians(30.0)
SETTLE_E = math.radians(0.05)
SETTLE_R = math.radians(0.05)


def settle_time(res, target: float) -> float:
    """First time from which |psi - target| <= 0.05 deg and |r| <= 0.05 deg/s to the end."""
    ok = (np.abs(res.psi - target) <= SETTLE_E) & (np.abs(res.r) <= SETTLE_R)
    bad = np.nonzero(~ok)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] + 1 >= len(res.t):
        return math.nan
    return float(res.t[bad[-1] + 1])


@pytest.fixture(scope="module")
def remus():
    veh = Vehicle.preset("remus100_prestero").with_actuator(delta_rate_max=FIN_RATE,
                                                            T_delta=0.1)
    ctrl = TimeOptimalMPC(veh, sample_time=TS, time_budget=0.3, compile=False)
    return veh, ctrl, VehiclePlant(veh, input="command")


def test_45_deg_turn_settles_near_the_actuator_aware_optimum(remus):
    veh, ctrl, plant = remus
    psi3 = math.radians(45.0)
    opt = solve_min_time_turn(veh, psi3, terminal="straight")
    assert opt.success
    T = opt.duration
    ctrl.reset()
    ctrl.clear_statistics()
    res = simulate(plant, ctrl, psi3, T + 3.0, dt=DT, controller_dt=TS)
    ts = settle_time(res, psi3)
    assert math.isfinite(ts)
    assert ts <= 1.10 * T  # measured 1.004 T* (T* = 5.27 s)
    assert float(np.max(res.psi - psi3)) <= math.radians(0.5)  # overshoot, measured 0.14 deg
    # the applied rudder, from the plant's own rudder state
    delta = res.x[:, res.state_names.index("delta")]
    assert float(np.max(np.abs(delta))) <= veh.delta_max * (1.0 + 1e-9)
    rate = np.abs(np.diff(delta)) / DT
    assert float(np.max(rate)) <= FIN_RATE * (1.0 + 1e-6)
    # the hold: the applied command's total variation per second after settling
    hold = res.t >= ts
    tv = float(np.sum(np.abs(np.diff(res.u[hold])))) / max(res.t[-1] - ts, 1e-9)
    assert tv < math.radians(1.0)
    st = ctrl.statistics
    assert st.fallbacks == 0 and st.calls == len(st.call_times) > 0


def test_a_failing_solver_falls_back_to_ptos_and_counts_it(remus, monkeypatch):
    veh, ctrl, plant = remus

    def boom(name: str) -> None:
        raise RuntimeError("injected solver failure")

    monkeypatch.setattr(mpc_mod, "_FAULT", boom)
    ctrl.reset()
    ctrl.clear_statistics()
    psi3 = math.radians(30.0)
    c = [ctrl.command(k * TS, 0.0, 0.0, psi3) for k in range(10)]
    st = ctrl.statistics
    assert st.calls == 10 and st.fallbacks == 10
    assert any("RuntimeError" in k for k in st.reasons)
    # the command is the PTOS autopilot's: an independent autopilot on the same reduction
    fm = veh.reduce("steady-turn", input="rudder")
    ap = TimeOptimalAutopilot(fm.with_actuator(None), sample_time=TS, actuator_lag=0.1,
                              actuator_rate_limit=FIN_RATE / abs(fm.rudder_per_input))
    u_ap = ap.session().command(0.0, 0.0, 0.0, psi3)
    assert c[0] == pytest.approx(veh.rudder_sign * fm.rudder_per_input * u_ap, abs=1e-12)


def test_a_tiny_time_budget_is_a_counted_fallback(remus):
    veh, _, plant = remus
    ctrl = TimeOptimalMPC(veh, sample_time=TS, time_budget=1e-7, cold_time_budget=1e-7,
                          compile=False)
    res = simulate(plant, ctrl, math.radians(20.0), 0.1, dt=DT, controller_dt=TS)
    st = ctrl.statistics
    assert st.calls == 5 and st.fallbacks == st.calls
    assert set(st.reasons) == {"over the time budget"}
    assert np.all(np.isfinite(res.u))


def test_a_nan_measurement_does_not_raise(remus):
    _, ctrl, _ = remus
    ctrl.reset()
    ctrl.clear_statistics()
    lo, hi = ctrl.command_bounds
    cmds = [ctrl.command(0.0, 0.0, 0.0, 0.5)]
    cmds.append(ctrl.command(TS, math.nan, 0.0, 0.5))
    cmds.append(ctrl.command(2 * TS, 0.001, math.inf, math.nan))
    cmds.append(ctrl.command(math.nan, 0.002, 0.01, 0.5))
    assert all(math.isfinite(c) and lo <= c <= hi for c in cmds)
    assert ctrl.statistics.calls == 4


@pytest.mark.parametrize(("kw", "name"), [
    ({"sample_time": math.nan}, "sample_time"),
    ({"sample_time": -0.02}, "sample_time"),
    ({"sample_time": 0.0}, "sample_time"),
    ({"sample_time": math.inf}, "sample_time"),
    ({"sample_time": "0.02"}, "sample_time"),
    ({"sample_time": True}, "sample_time"),
    ({"horizon": math.nan}, "horizon"),
    ({"cold_time_budget": 0.0}, "cold_time_budget"),
    ({"horizon": 0.05}, "horizon"),
    ({"stages": 2}, "stages"),
    ({"stages": 10.5}, "stages"),
    ({"substeps": 0}, "substeps"),
    ({"solver": "snopt"}, "solver"),
    ({"time_budget": -1.0}, "time_budget"),
    ({"regularisation": 0.0}, "regularisation"),
    ({"overshoot_weight": -1.0}, "overshoot_weight"),
])
def test_bad_settings_raise_naming_the_parameter(remus, kw, name):
    veh = remus[0]
    args = {"sample_time": TS, "compile": False, **kw}
    with pytest.raises(InvalidParameterError) as info:
        TimeOptimalMPC(veh, **args)
    err = info.value
    assert err.name == name
    assert name in str(err) and err.allowed in str(err)


def test_not_a_model_is_refused():
    with pytest.raises(InvalidParameterError, match="model"):
        TimeOptimalMPC("remus", sample_time=TS)


def test_yaw_model_variant_turns_and_holds():
    veh = Vehicle.preset("remus100_prestero")
    base = veh.reduce("steady-turn", input="rudder").with_actuator(None)
    act = Actuator(time_constant=0.1, rate_limit=FIN_RATE)
    model = base.with_actuator(act)
    ctrl = TimeOptimalMPC(model, sample_time=TS, time_budget=0.3, compile=False)
    psi3 = math.radians(45.0)
    T0 = plan(base, 0.0, psi3).duration  # the ideal actuator's closed-form optimum
    res = simulate(Plant(nominal=base, actuator=act), ctrl, psi3, T0 + 4.0, dt=DT,
                   controller_dt=TS)
    ts = settle_time(res, psi3)
    assert math.isfinite(ts)
    assert T0 <= ts <= 1.3 * T0  # no faster than the ideal fin's optimum
    assert float(np.max(res.psi - psi3)) <= math.radians(0.5)
    assert ctrl.statistics.fallbacks == 0


def test_nan_samples_inside_the_closed_loop(remus):
    """Every 7th heading sample NaN and every 11th rate sample inf, inside simulate: the turn
    still settles (the estimator's prediction stands in for the lost samples)."""
    veh, ctrl, plant = remus

    class Lossy:
        def __init__(self, inner):
            self.inner, self.k = inner, 0

        def initial_state(self):
            return self.inner.initial_state()

        def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
            self.k += 1
            psi = math.nan if self.k % 7 == 3 else psi
            r = math.inf if self.k % 11 == 5 else r
            return self.inner.update(state, psi, r, psi_d, r_d, rdot_d, dt)

    ctrl.clear_statistics()
    psi3 = math.radians(10.0)
    res = simulate(plant, Lossy(ctrl), psi3, 5.0, dt=DT, controller_dt=TS)
    assert math.isfinite(settle_time(res, psi3))
    assert np.all(np.isfinite(res.u))
    assert ctrl.statistics.fallbacks == 0


def test_actuator_dead_time_is_predicted_over():
    """A 40 ms fin dead time (tot_vehicle's own simulator carries it): the MPC predicts over it
    and settles within T* (no dead time) + the dead time + 3 samples."""
    base = Vehicle.preset("remus100_prestero").with_actuator(delta_rate_max=FIN_RATE,
                                                             T_delta=0.1)
    veh = base.replace(actuator=dataclasses.replace(base.actuator, delay=0.04))
    ctrl = TimeOptimalMPC(veh, sample_time=TS, time_budget=0.3, compile=False)
    psi3 = math.radians(45.0)
    T = solve_min_time_turn(base, psi3, terminal="straight").duration
    sim = veh.simulate(lambda t, s: ctrl.command(t, s.psi, s.r, psi3), T + 2.0,
                       sample_time=TS)
    t = np.arange(0.0, T + 2.0, DT)
    st = sim.at(t)
    ok = (np.abs(st.psi - psi3) <= SETTLE_E) & (np.abs(st.r) <= SETTLE_R)
    bad = np.nonzero(~ok)[0]
    assert bad[-1] + 1 < len(t)
    assert t[bad[-1] + 1] <= T + 0.04 + 3 * TS  # measured 5.328 s, T* = 5.269 s
    assert float(np.max(st.psi - psi3)) <= math.radians(0.5)
    assert ctrl.statistics.fallbacks == 0


def test_benchmark_rows(monkeypatch):
    """benchmarks/mpc.py's run_mpc_matrix on one case: the row's fields and their consistency
    (the ratio is settle / T*, no fallback)."""
    import benchmarks.mpc as bench

    monkeypatch.setattr(bench, "QUICK", (("remus100_prestero", 10.0),))
    monkeypatch.setattr(bench, "HOLD", 2.0)
    rows = bench.run_mpc_matrix(quick=True, compile=False, time_budget=0.3)
    assert len(rows) == 1 and "error" not in rows[0]
    r = rows[0]
    assert r["ratio"] == pytest.approx(r["settle"] / r["T_star"])
    assert r["T_star_heading"] <= r["settle"]  # no settling before the r = 0 optimum
    assert r["ratio"] <= 1.10 and r["overshoot_deg"] <= 0.5
    assert r["fallbacks"] == 0 and r["calls"] > 0 and r["median_ms"] > 0.0
    assert "remus100_prestero" in bench.format_table(rows)


def test_a_reversed_fin_sign_is_in_the_command_units():
    """A fin wired backwards (actuator sign -1): the command is the servo's, the plant maps it
    (VehiclePlant input='command'); the turn still goes the right way and settles."""
    base = Vehicle.preset("remus100_prestero").with_actuator(delta_rate_max=FIN_RATE,
                                                             T_delta=0.1)
    veh = base.replace(actuator=dataclasses.replace(base.actuator, sign=-1))
    ctrl = TimeOptimalMPC(veh, sample_time=TS, time_budget=0.3, compile=False)
    psi3 = math.radians(10.0)
    res = simulate(VehiclePlant(veh, input="command"), ctrl, psi3, 5.0, dt=DT,
                   controller_dt=TS)
    assert math.isfinite(settle_time(res, psi3))
    delta = res.x[:, res.state_names.index("delta")]
    # the applied rudder is -1 x the command (lagged): opposite signs at the first full ramp
    i = int(np.argmax(np.abs(delta)))
    assert np.sign(delta[i]) == -np.sign(res.u[i]) != 0.0


def test_ipopt_as_the_solver():
    """solver='ipopt' (the fallback solver alone): the turn settles; a failed Ipopt solve is a
    counted fallback (measured: 2 of 200 samples ended infeasible after 40 iterations)."""
    veh = Vehicle.preset("remus100_prestero").with_actuator(delta_rate_max=FIN_RATE,
                                                            T_delta=0.1)
    ctrl = TimeOptimalMPC(veh, sample_time=TS, solver="ipopt", time_budget=0.3, compile=False)
    psi3 = math.radians(10.0)
    res = simulate(VehiclePlant(veh, input="command"), ctrl, psi3, 4.0, dt=DT,
                   controller_dt=TS)
    assert math.isfinite(settle_time(res, psi3))
    st = ctrl.statistics
    assert set(st.solver_used) <= {"ipopt"}
    assert st.fallbacks == sum(st.reasons.values()) <= 0.05 * st.calls


def test_the_short_way_across_180_deg_with_wrapped_measurements(remus):
    """From 175 deg to -175 deg with the heading measured wrapped to (-180, 180]: a 10 deg turn
    through 180 deg, not 350 deg the other way."""
    veh, ctrl, plant = remus

    class Wrapped:
        def __init__(self, inner):
            self.inner = inner

        def initial_state(self):
            return self.inner.initial_state()

        def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
            return self.inner.update(state, math.atan2(math.sin(psi), math.cos(psi)), r,
                                     psi_d, r_d, rdot_d, dt)

    ctrl.reset()
    ctrl.clear_statistics()
    psi0 = math.radians(175.0)
    res = simulate(plant, Wrapped(ctrl), math.radians(-175.0), 5.0, dt=DT, controller_dt=TS,
                   psi0=psi0)
    end = math.radians(185.0)  # -175 deg reached the short way
    assert float(np.min(res.psi)) >= psi0 - math.radians(0.5)
    assert math.isfinite(settle_time(res, end))
    assert ctrl.statistics.fallbacks == 0


def test_warm_up_makes_the_first_sample_a_warm_solve(remus):
    """TimeOptimalMPC.warm_up does the first sample's cold solve before the loop: the first
    command() of the run is then warm (no cold start counted), the warm-up is not a call; its
    plan is used only for the same first measurement and target; reset() forgets it."""
    veh, ctrl, plant = remus
    psi3 = math.radians(20.0)
    ctrl.reset()
    ctrl.clear_statistics()
    assert ctrl.warm_up(0.0, 0.0, psi3)
    st = ctrl.statistics
    assert st.calls == 0 and st.cold_starts == 0 and len(st.warm_up_times) == 1
    res = simulate(plant, ctrl, psi3, 1.0, dt=DT, controller_dt=TS)
    st = ctrl.statistics
    assert st.calls == len(st.call_times) >= 50 and np.all(np.isfinite(res.u))
    assert st.cold_starts == 0 and st.fallbacks == 0
    # the same first sample from the warm-up's plan and from none: the same command
    ctrl.reset()
    c_warm = (ctrl.warm_up(0.0, 0.0, psi3), ctrl.command(0.0, 0.0, 0.0, psi3))[1]
    ctrl.reset()
    ctrl.clear_statistics()
    c_cold = ctrl.command(0.0, 0.0, 0.0, psi3)
    assert ctrl.statistics.cold_starts == 1
    # two solves of the same NLP to the solvers' tolerances (warm: mu_init 1e-6), measured
    # 2.7e-4 rad apart
    assert c_warm == pytest.approx(c_cold, abs=5e-3 * veh.delta_max)
    # another target than the warm-up's: a cold solve
    ctrl.reset()
    ctrl.warm_up(0.0, 0.0, psi3)
    ctrl.clear_statistics()
    ctrl.command(0.0, 0.0, 0.0, psi3 + 0.1)
    assert ctrl.statistics.cold_starts == 1
