"""Issue 12's acceptance on the coupled REMUS 100 (Prestero): the autopilot with a yaw model
identified from one zig-zag log, against the coupled minimum-time turn T* (tot_numeric,
verified by its own re-integration), on the coupled plant (tot_vehicle's dynamics), at a 20 ms
sample period. The closed loop is also run through tot_vehicle's own CVODES simulator (an
independent integration of the same loop) to confirm the trajectory.

Issue 17's acceptance on a representative subset of the actuator matrix (the whole matrix is
``tot-bench autopilot --matrix``): behind a lagged, rate-limited fin of the reversed command
sign, a model fitted from a command-only log (the matrix's, 30 s at 25 Hz) flown with the
actuator the logs identified
(benchmarks.autopilot_matrix.identified_model: the fin's sign, lag and rate limit fitted with
the coupled vehicle from a prior 20-40 % off, the yaw model through that fin; nothing declared
by hand) settles in the tight band within 1.15 x the coupled actuator-aware T*, overshoot
<= 1 deg, the rudder varies < 1 deg/s over the 20 s hold, and it stays within 0.5 deg."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_control import TimeOptimalAutopilot, VehiclePlant, simulate
from tot_identify import ZigZag, fit_yaw_model, synthesize_log
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

TS = 0.02
BAND = math.radians(0.5)


@pytest.fixture(scope="module")
def remus():
    veh = Vehicle.preset("remus100_prestero")
    amp = min(math.radians(20.0), veh.delta_max)  # the fin limit, 13.6 deg
    log = synthesize_log(veh, ZigZag(amp, math.radians(20.0)), 60.0, rate=20.0)
    fit = fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=veh.delta_max,
                        u_min=-veh.delta_max)
    # the fit is usable (tot_identify flags the binding b <= 0 bound: coupled dynamics)
    assert fit.model.a < 0.0 and fit.model.alpha > 0.0 and fit.input_sign == -1
    plant = VehiclePlant(veh, input="rudder", rudder_per_input=float(fit.input_sign))
    # the fitted model has no actuator (the vehicle's fin is ideal): declared as such
    return veh, fit.model.with_actuator(None), plant


@pytest.mark.parametrize("deg", [45, 90, 180])
def test_identified_autopilot_lands_the_coupled_turn(remus, deg):
    veh, model, plant = remus
    psi3 = math.radians(deg)
    opt = solve_min_time_turn(veh, psi3, terminal="straight")
    assert opt.success
    T = opt.duration
    ap = TimeOptimalAutopilot(model, sample_time=TS, actuator=None)
    res = simulate(plant, ap, psi3, T + 25.0, dt=TS / 10, controller_dt=TS, band=BAND)
    m = res.metrics
    arr = m.arrival_time
    # within 0.5 deg from the arrival on, for at least 20 s
    assert math.isfinite(arr) and res.t[-1] - arr >= 20.0
    assert np.max(np.abs(res.psi[res.t >= arr] - psi3)) <= BAND
    assert arr <= 1.10 * T
    assert m.overshoot <= math.radians(1.0)
    hold = (res.t >= arr) & (res.t <= arr + 20.0)
    tv = float(np.sum(np.abs(np.diff(res.u[hold]))) / 20.0)
    assert tv < math.radians(1.0)  # rudder total variation in the hold < 1 deg/s


def test_the_closed_loop_agrees_with_tot_vehicle_own_integration(remus):
    """The same autopilot as a feedback law of tot_vehicle.simulate (CVODES, 1e-12, restarted
    at each sample): the heading and rate at the samples agree with tot_control's RK4."""
    veh, model, plant = remus
    psi3 = math.pi / 2
    ap = TimeOptimalAutopilot(model, sample_time=TS, actuator=None)
    res = simulate(plant, ap, psi3, 12.0, dt=TS / 10, controller_dt=TS)
    ap2 = ap.session()
    per = plant.rudder_per_input
    sim = veh.simulate(lambda t, s: per * ap2.command(t, s.psi, s.r, psi3), 12.0,
                       sample_time=TS)
    t = np.arange(0.0, 12.0, TS)
    st = sim.at(t)
    idx = np.round(t / (TS / 10)).astype(int)
    assert np.max(np.abs(res.psi[idx] - st.psi)) < 1e-9  # measured 4e-11 rad
    assert np.max(np.abs(res.r[idx] - st.r)) < 1e-9  # measured 2e-10 rad/s


# ------------------------------------------------------------------ issue 17, a subset
SUBSET = [("remus100_prestero", 0.1, 30.0, -1, 90.0)]   # lag, rate limit and sign at once
SHORT_LOG = {"duration": 30.0, "rate": 25.0}
"""The subset's log: half the matrix's and at half its rate, the same noise (the coupled fit
in 13 s instead of 45 s on a slow machine; the fin to 0.4 % and 10 %, settling 0.960 T*)."""
# (the yaw model's own command-only fit saw no rate limit here: the fitted lag 0.81 s stood in
# for it and the hold cycled at 29 deg/s of rudder variation)


@pytest.mark.parametrize("preset,lag,rate,sign,deg", SUBSET,
                         ids=[f"{p[:5]}-{lag}s-{rate}-{s:+d}-{d:g}" for p, lag, rate, s, d in
                              SUBSET])
def test_behind_a_slow_fin_the_autopilot_settles_near_the_actuator_aware_optimum(
        preset, lag, rate, sign, deg):
    from benchmarks.autopilot_matrix import (
        MatrixCase,
        case_row,
        identified_model,
        optimum,
        truth_vehicle,
    )

    case = MatrixCase(preset, lag, rate, sign)
    ident = identified_model(truth_vehicle(case), log_settings=SHORT_LOG)
    model, fit, source = ident.model, ident.fit, ident.source
    assert "fit_vehicle" in source and "NOT" not in source, source
    assert fit.input_sign == -sign  # both presets: N_uud < 0, a negative rudder turns right
    assert model.actuator.sign == fit.input_sign
    assert model.actuator.time_constant == pytest.approx(lag, rel=0.2)   # the acceptance
    assert model.actuator.rate_limit == pytest.approx(math.radians(rate), rel=0.02)
    # the braking fraction verified on the fitted coupled vehicle, carried by the file. REMUS
    # follows its yaw model's brake: on the matrix's 60 s logs 0.9 is verified; on this 30 s
    # log's fitted vehicle 0.9 varies the rudder by 0.96 deg/s in the tuning's hold (its limit
    # 0.9) and 0.7 is (0.53 deg/s)
    assert ident.braking is not None and ident.braking.success, ident.braking
    beta = ident.braking.braking_fraction
    assert beta >= 0.7 and model.braking_fraction == beta, ident.braking.message
    assert f"braking fraction {beta:g} verified" in source
    T, why = optimum(case, deg)
    assert math.isfinite(T), why
    # the rate loop's gain capped by the rate limit (docs/autopilot.md section 3): at the
    # default k = 15 1/s the hold cycled with the rudder slewing at its limit (REMUS behind
    # 0.1 s / 10 deg/s: 4 deg of overshoot, 10 deg/s of rudder variation)
    k = TimeOptimalAutopilot(model, sample_time=TS).design.rate_bandwidth
    R, alpha = model.actuator.rate_limit, model.alpha
    assert k == pytest.approx((2.0 * R / (alpha * 1e-3)) ** (1.0 / 3.0), rel=1e-12) and k < 15
    row, res = case_row(case, model, source, deg, T)
    assert row["stays"]
    assert row["settling_ratio"] <= 1.15, row
    assert row["overshoot_deg"] <= 1.0, row
    assert row["hold_rudder_deg_s"] < 1.0, row
