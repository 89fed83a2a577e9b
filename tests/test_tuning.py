"""The autopilot's braking reserve verified on a plant (tot_control.tune_braking_fraction) and
carried by the model (YawModel.braking_fraction, the autopilot's default)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from tot_closedform import Actuator, YawModel
from tot_closedform.errors import ActuatorModelWarning, InvalidParameterError
from tot_control import (
    ParameterVariation,
    Plant,
    TimeOptimalAutopilot,
    tune_braking_fraction,
)

DM = math.radians(20.0)
FIN = Actuator(rate_limit=math.radians(20.0))
MODEL = YawModel.from_coefficients(-0.5, -0.3, 20.0, DM, -DM, actuator=FIN)
TURN = math.radians(45.0)


def test_the_autopilot_takes_the_models_verified_fraction_unless_told_otherwise():
    assert TimeOptimalAutopilot(MODEL, sample_time=0.02).design.braking_fraction == 0.9
    m = replace(MODEL, braking_fraction=0.45)
    ap = TimeOptimalAutopilot(m, sample_time=0.02)
    assert ap.design.braking_fraction == 0.45
    # the derated brake is what the curves are built with: c_brake = beta u / alpha
    assert ap.design.curves[0].C == pytest.approx(0.45 * DM / m.alpha, rel=1e-12)
    assert TimeOptimalAutopilot(m, sample_time=0.02,
                                braking_fraction=0.8).design.braking_fraction == 0.8


def test_on_its_own_model_the_default_fraction_is_verified():
    res = tune_braking_fraction(MODEL, Plant(nominal=MODEL, actuator=FIN), sample_time=0.02,
                                turn=TURN)
    assert res.success and res.status == 0 and res.braking_fraction == 0.9
    assert [t.braking_fraction for t in res.trials] == [0.9]   # the first that passes
    assert all(t.passed and t.overshoot <= math.radians(0.3) for t in res.trials)
    assert res.model(MODEL).braking_fraction == 0.9


def test_a_plant_with_a_weaker_brake_gets_a_fraction_no_larger_than_its_brake_allows():
    # the true inertia 1.6 x the model's: the plant's brake is 1/1.6 = 0.625 of the model's
    # with the same damping, so a curve derated to more than 0.625 asks for more brake than
    # the plant has (it overshoots); the verified fraction must be below that
    plant = Plant(nominal=MODEL, alpha=ParameterVariation(offset=0.6), actuator=FIN)
    res = tune_braking_fraction(MODEL, plant, sample_time=0.02, turn=TURN)
    assert res.success and res.braking_fraction is not None
    assert res.braking_fraction <= 1.0 / 1.6
    first = res.trials[0]
    assert first.braking_fraction == 0.9 and not first.passed
    assert first.overshoot > math.radians(0.1)  # the default's flight overshoots
    chosen = res.trials[-1]   # the first that passes, the larger ones all failed
    assert chosen.braking_fraction == res.braking_fraction and chosen.passed
    assert chosen.overshoot <= math.radians(0.3)
    assert not any(t.passed for t in res.trials[:-1])
    # what the result says is what it flew
    assert f"braking fraction {res.braking_fraction:g} verified" in res.message
    # nothing verified when every limit is out of reach: success False, the model unchanged
    none = tune_braking_fraction(MODEL, plant, sample_time=0.02, turn=TURN,
                                 fractions=(0.9, 0.7), overshoot_max=1e-9)
    assert not none.success and none.status == 1 and none.braking_fraction is None
    assert none.model(MODEL) is MODEL and "no braking fraction verified" in none.message


@pytest.mark.parametrize("kw, name", [({"sample_time": 0.0}, "sample_time"),
                                      ({"turn": 0.0}, "turn"),
                                      ({"fractions": (0.9, 1.2)}, "fractions"),
                                      ({"fractions": ()}, "fractions"),
                                      ({"hold": -1.0}, "hold"),
                                      ({"braking_fraction": 0.5}, "braking_fraction")])
def test_bad_tuning_input_is_refused_by_name(kw, name):
    args = {"sample_time": 0.02, **kw}
    with pytest.raises(InvalidParameterError, match=name):
        tune_braking_fraction(MODEL, Plant(nominal=MODEL, actuator=FIN), **args)



def test_on_a_vehicle_its_yaw_model_cannot_describe_the_default_fails_and_a_lower_one_holds():
    """The NPS AUV behind a 0.1 s / 10 deg/s fin of sign -1 (the coupled vehicle: a second,
    slow state its yaw model lacks) flown with the yaw model fitted from its command-only log
    (the matrix's, a at its bound 0): at the default 0.9 the 180 deg turn arrives with the
    rudder at the brake and swings it back in the hold; the fraction verified holds it."""
    from benchmarks.autopilot_matrix import MatrixCase, truth_vehicle
    from tot_control import VehiclePlant

    truth = truth_vehicle(MatrixCase("npsauv_healey", 0.1, 10.0, -1))
    dm = truth.delta_max
    model = YawModel.from_coefficients(
        0.0, -0.2238, 17.79, dm, -dm, actuator=Actuator(sign=1, command_min=-dm,
                                                        command_max=dm,
                                                        rate_limit=math.radians(9.995)))
    # two of the fractions (the matrix flies 0.9, 0.7, 0.55 and 0.45 there: 0.45 too); the
    # fitted fin has no lag (the command-only fit's answer there): simulate says so
    with pytest.warns(ActuatorModelWarning, match="lag 0.1 s > 0 s"):
        res = tune_braking_fraction(model, VehiclePlant(truth), sample_time=0.02,
                                    fractions=(0.9, 0.45))
    assert res.success, res.message
    first = res.trials[0]
    assert first.braking_fraction == 0.9 and not first.passed
    assert first.hold_variation > math.radians(1.0), res.message   # the matrix's criterion
    assert res.braking_fraction == 0.45 and len(res.trials) == 2
    chosen = [t for t in res.trials if t.braking_fraction == res.braking_fraction][0]
    assert chosen.hold_variation < math.radians(0.9) and chosen.overshoot < math.radians(0.3)
