"""Loose API checks (issue 20, defect 7, and the siblings found): text where a number belongs,
impossible inertias, misspelled fields, calls that would allocate without bound, NaN times.
Each is refused with a ValueError subclass of tot_closedform.errors naming the parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_closedform import YawModel, plan
from tot_closedform.errors import InvalidParameterError, OutOfRangeError

M = YawModel.paper()


def _vehicle():
    from tot_vehicle import Vehicle

    return Vehicle.preset("remus100_prestero")


# --------------------------------------------------------------------------- text is no number
TEXT_AS_NUMBER = {
    "plan psi3": lambda: plan(M, 0.0, "1.0"),
    "plan psi0 bytes": lambda: plan(M, b"0", 1.0),
    "plan r0": lambda: plan(M, 0.0, 1.0, r0="0"),
    "plan r_max": lambda: plan(M, 0.0, 1.0, r_max="1.0"),
    "YawModel field": lambda: YawModel(Iz="13", N_rdot=0.0, N_r=-1.0, N_rr=-1.0, u_max=1.0,
                                       u_min=-1.0),
    "YawModel.from_coefficients": lambda: YawModel.from_coefficients("-1", -1.0, 1.0, 1.0,
                                                                     -1.0),
    "paper_trajectory r1": lambda: __import__("tot_closedform.paper", fromlist=["x"])
    .paper_trajectory(M, 0.0, 6.0, r1="1.0"),
    "solve_min_time psi3": lambda: __import__("tot_numeric").solve_min_time(M, 0.0, "1.0"),
    "Vehicle.replace": lambda: _vehicle().replace(m="30.5"),
    "Vehicle.steady_turn": lambda: _vehicle().steady_turn("0.1"),
    "Vehicle.simulate t_end": lambda: _vehicle().simulate(0.1, "10"),
    "ZigZag amplitude": lambda: __import__("tot_identify").ZigZag("0.2", 0.3),
    "autopilot sample_time": lambda: __import__("tot_control").TimeOptimalAutopilot(
        M, sample_time="0.02"),
    "MinTimeSolver intervals": lambda: __import__("tot_numeric").MinTimeSolver(
        "collocation", intervals="50"),
    "MinTimeSolver intervals bool": lambda: __import__("tot_numeric").MinTimeSolver(
        "collocation", intervals=True),
    "Trajectory.sample": lambda: plan(M, 0.0, 1.0).sample("50"),
}


@pytest.mark.parametrize("name", list(TEXT_AS_NUMBER))
def test_text_is_refused_where_a_number_belongs(name):
    """``plan(m, 0, "1.0")`` was accepted (``float("1.0")``) while ``True`` and ``None`` were
    refused; so were the siblings through check_finite."""
    with pytest.raises(InvalidParameterError, match="is not allowed"):
        TEXT_AS_NUMBER[name]()


def test_check_finite_still_takes_numbers():
    from tot_closedform.errors import check_finite

    assert check_finite("x", np.float32(1.5)) == 1.5
    assert check_finite("x", 3) == 3.0
    assert check_finite("x", np.int64(-2)) == -2.0


# --------------------------------------------------------------------------- model fields
def test_negative_rigid_body_inertia_is_refused():
    """``YawModel(Iz=-1, N_rdot=-5, ...)`` has alpha = 4 > 0 and was accepted."""
    with pytest.raises(InvalidParameterError, match="Iz = -1.0 is not allowed: must be > 0"):
        YawModel(Iz=-1.0, N_rdot=-5.0, N_r=-1.0, N_rr=-1.0, u_max=1.0, u_min=-1.0)
    with pytest.raises(InvalidParameterError, match="Iz"):
        YawModel(Iz=0.0, N_rdot=-5.0, N_r=-1.0, N_rr=-1.0, u_max=1.0, u_min=-1.0)
    # from_coefficients (Iz = alpha) and the presets are unaffected
    assert YawModel.from_coefficients(-0.5, -1.0, 2.0, 1.0, -1.0).alpha == 2.0


def test_model_name_must_be_text():
    with pytest.raises(InvalidParameterError, match="name"):
        YawModel(Iz=1.0, N_rdot=0.0, N_r=-1.0, N_rr=-1.0, u_max=1.0, u_min=-1.0, name=5)


def test_vehicle_replace_names_the_closest_field():
    """``Vehicle.replace(foo=1)`` raised a bare TypeError from the dataclass."""
    v = _vehicle()
    with pytest.raises(InvalidParameterError, match=r"N_ur_ = 1.0 .*did you mean 'N_ur'\?"):
        v.replace(N_ur_=1.0)
    with pytest.raises(InvalidParameterError, match="foo = 1 is not allowed: must be a field "
                                                    "of Vehicle"):
        v.replace(foo=1)
    assert v.replace(N_ur=2 * v.N_ur).N_ur == 2 * v.N_ur  # a real field still works


# --------------------------------------------------------------------------- unbounded work
def test_simulate_refuses_a_horizon_beyond_its_step_budget():
    """``tot_control.simulate(..., 1e9)`` raised MemoryError ("7.28 TiB")."""
    from tot_control import TimeOptimalAutopilot, VehiclePlant, simulate

    v = _vehicle()
    ap = TimeOptimalAutopilot(v.reduce("frozen-sway", input="rudder"), sample_time=0.02)
    with pytest.raises(OutOfRangeError, match=r"t_end = 1000000000.0 .* at most 1e\+07 steps"):
        simulate(VehiclePlant(v, input="rudder"), ap, 1.0, 1e9, dt=0.002, controller_dt=0.02)


UNBOUNDED = {
    "Trajectory.sample": lambda: plan(M, 0.0, 1.0).sample(10_000_001),  # POINTS_MAX + 1
    "MinTimeResult.sample": lambda: __import__("tot_numeric").solve_min_time(
        M, 0.0, 1.0).sample(10**10),
    "Vehicle.simulate output_dt": lambda: _vehicle().simulate(0.1, 1e3, output_dt=1e-6),
    "Vehicle.simulate sample_time": lambda: _vehicle().simulate(lambda t, s: 0.0, 1e6,
                                                                sample_time=1e-4),
    "synthesize_log samples": lambda: __import__("tot_identify").synthesize_log(
        _vehicle(), __import__("tot_identify").ZigZag(0.2, 0.3), 1e9, rate=1e3),
    "MinTimeSolver intervals": lambda: __import__("tot_numeric").MinTimeSolver(
        "collocation", intervals=10**9),
}


@pytest.mark.parametrize("name", list(UNBOUNDED))
def test_calls_that_would_allocate_without_bound_are_refused(name):
    """The siblings of ``simulate(..., 1e9)``: each raised MemoryError (or CasADi's
    ``std::bad_alloc``) after trying to allocate; now refused before."""
    with pytest.raises(OutOfRangeError, match="is not allowed"):
        UNBOUNDED[name]()


# --------------------------------------------------------------------------- NaN times
def _references():
    import tot_closedform.paper as P
    from tot_control.simulate import HeadingCommand

    return {
        "Trajectory": plan(M, 0.0, 1.0),
        "PaperTrajectory": P.paper_trajectory(M, 0.0, 6.0, r1=1.0),
        "HeadingCommand": HeadingCommand(0.0, 1.0),
    }


@pytest.mark.parametrize("name", ["Trajectory", "PaperTrajectory", "HeadingCommand"])
@pytest.mark.parametrize("t", [math.nan, [0.1, math.nan], math.inf, "0.5", np.array([True])])
def test_at_refuses_times_that_are_not_finite_numbers(name, t):
    """``Trajectory.at(nan)`` returned ``u = -30`` (a torque for no time); the documented
    behaviour is InvalidParameterError naming ``t``, as tot_numeric's results do."""
    ref = _references()[name]
    with pytest.raises(InvalidParameterError, match=r"^t = .* is not allowed: must be finite "
                                                    r"(real )?time\(s\)"):
        ref.at(t)
    st = ref.at(np.array([0.0, 0.5]))  # finite times still work, no NaN out
    assert all(np.all(np.isfinite(np.asarray(x))) for x in st)
