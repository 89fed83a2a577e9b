"""The coupled fit on vehicles tot's model cannot represent (benchmarks/truths.py): a stalling
fin with cubic yaw damping and a propeller that loses thrust in a turn, and a cross-flow drag
integrated over the hull; each at its own speed, behind a lagged fin with the opposite sign.

References: each truth's own minimum-time turn (collocation on its own equations, refined by
shooting, verified by DOP853 of the same equations), itself checked against
``tot_numeric.solve_min_time_turn`` on a truth with no extra terms (an independent solver on
independently written equations).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.truths import PRIORS, ExternalVehicle, min_time_turn, truth
from tot_identify import Turn, ZigZag, fit_vehicle, synthesize_log, turn_time_uncertainty
from tot_numeric import solve_min_time_turn
from tot_vehicle import Vehicle

D = math.radians
REMUS = Vehicle.preset("remus100_prestero")
NOISE = {"noise_psi": D(0.05), "noise_r": D(0.1), "noise_v": 0.002, "noise_surge": 0.001}


def test_a_truth_without_extra_terms_is_tot_vehicle():
    """Its equations are tot_vehicle's at random states (written independently), and its
    minimum-time turn is solve_min_time_turn's to 1e-8."""
    plain = ExternalVehicle(name="plain", base=REMUS, speed=REMUS.U0, delta_max=REMUS.delta_max,
                            fin_sign=1, fin_lag=0.1)
    rng = np.random.default_rng(3)
    for _ in range(20):
        u, v, r, d = rng.uniform([0.8, -0.2, -0.4, -0.2], [2.0, 0.2, 0.4, 0.2])
        ours = plain.accelerations(u, v, r, d)
        theirs = REMUS.derivatives((u, v, r, 0.0), d)[:3]
        np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-14)
    mine = min_time_turn(plain, D(45))
    ref = solve_min_time_turn(REMUS.replace(T_delta=0.1), D(45))
    assert mine.success and ref.success, (mine.message, ref.message)
    assert mine.duration == pytest.approx(ref.duration, rel=1e-8)


@pytest.mark.parametrize("name, t_log", [("stalling_remus", 80.0)])
def test_the_coupled_fit_of_a_truth_plans_its_turns(name, t_log):
    """One zig-zag and one turn log (50 Hz, noise), the shipped preset as the prior: a success
    that finds the sign, the speed and the rudder travel from the logs; the fitted vehicle's
    90 deg turn within 5 % of the truth's, which lies inside the reported +-3 sigma. (The
    cross-flow NPS AUV, 100 s logs, and 45/90/180 deg on both: ``tot-bench identify truths``,
    which checks the same and exits 1 otherwise.)"""
    v = truth(name)
    prior = Vehicle.preset(PRIORS[name])
    logs = [synthesize_log(v, ZigZag(v.delta_max, D(20)), t_log, rate=50, seed=1,
                           name="zigzag", **NOISE),
            synthesize_log(v, Turn(D(90), v.delta_max), t_log, rate=50, seed=2, name="turn",
                           **NOISE)]
    res = fit_vehicle(logs, prior)
    assert res.success, res.message
    assert res.input_sign == -1 and res.model.actuator.sign == -1
    assert res.model.U0 == pytest.approx(v.speed, rel=2e-3)
    assert res.model.delta_max == pytest.approx(v.delta_max, rel=1e-12)
    unc = turn_time_uncertainty(res, [D(90)])
    t_star = min_time_turn(v, D(90))
    assert t_star.success, t_star.message
    assert unc.success[0], unc.messages
    assert abs(unc.durations[0] / t_star.duration - 1.0) < 0.05
    assert unc.contains([t_star.duration])[0], (unc.durations, unc.stderr, t_star.duration)


def test_the_autopilot_lands_on_a_truth_with_the_model_fitted_from_its_log():
    """The chain on a vehicle tot did not write (the stalling-fin REMUS behind its reversed
    0.1 s fin): a command-only zig-zag log, fit_yaw_model, the autopilot on the fitted model
    (its sign and lag, nothing declared), flown on the truth: issue 17's criteria against the
    truth's own T* (settling within 1.15 T*, overshoot <= 1 deg, rudder variation in the hold
    < 1 deg/s). Both truths and 45/90/180 deg: python -m benchmarks.truths."""
    from benchmarks.truths import autopilot_on_truth

    fit, rows = autopilot_on_truth("stalling_remus", (45.0,), log_s=60.0)
    assert fit.success, fit.message
    (row,) = rows
    assert row["t_star_verified"]
    assert row["settling_ratio"] <= 1.15, row
    assert row["overshoot_deg"] <= 1.0, row
    assert row["hold_rudder_deg_s"] < 1.0, row
