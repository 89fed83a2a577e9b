"""The actuator of the model layer (tot_closedform.Actuator): its validation, its maps, the
files that carry it (yaw model and coupled vehicle), and the coupled simulator behind it (sign,
lag, rate limit, delay) against an independent DOP853 integration of the equations written
again in tests/test_vehicle_reference.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_vehicle_reference import dop853, reference_rhs  # tests/ is on sys.path

from tot_closedform import Actuator, YawModel
from tot_closedform.errors import InvalidFileError, InvalidParameterError
from tot_vehicle import Vehicle

REMUS = Vehicle.preset("remus100_prestero")
DEG = math.pi / 180.0


# ----------------------------------------------------------------------------- the class
def test_defaults_are_ideal_and_the_maps_follow_the_sign():
    a = Actuator()
    assert a.is_ideal and not a.has_state and a.sign == 1
    b = Actuator(sign=-1, time_constant=0.1, rate_limit=0.5, delay=0.02)
    assert not b.is_ideal and b.has_state
    assert b.to_input(0.2) == -0.2 and b.to_command(-0.2) == 0.2
    assert b.command_bounds(-0.3, 0.25) == (-0.25, 0.3)
    assert Actuator(command_min=-0.2, command_max=0.3).command_bounds(-9.0, 9.0) == (-0.2, 0.3)
    assert Actuator(sign=-1, command_min=-0.2, command_max=0.3).input_bounds() == (-0.3, 0.2)
    # an infinite rate limit is no rate limit
    assert Actuator(rate_limit=math.inf).rate_limit is None
    # the derivative: lag, clipped at the rate limit; a pure rate limit needs min_lag
    assert b.derivative(0.0, 0.01) == pytest.approx(0.1)
    assert b.derivative(0.0, 1.0) == 0.5 and b.derivative(0.0, -1.0) == -0.5
    r = Actuator(rate_limit=0.4)
    assert r.derivative(0.0, 1.0, min_lag=2e-3) == 0.4
    with pytest.raises(InvalidParameterError, match="min_lag"):
        r.derivative(0.0, 1.0)


@pytest.mark.parametrize("kw,name", [
    ({"sign": 0}, "sign"), ({"sign": 2}, "sign"), ({"sign": True}, "sign"),
    ({"sign": 1.5}, "sign"), ({"time_constant": -1e-3}, "time_constant"),
    ({"time_constant": math.inf}, "time_constant"), ({"delay": math.nan}, "delay"),
    ({"delay": "0.1"}, "delay"), ({"rate_limit": 0.0}, "rate_limit"),
    ({"rate_limit": -1.0}, "rate_limit"), ({"rate_limit": math.nan}, "rate_limit"),
    ({"command_min": -1.0}, "command_min, command_max"),
    ({"command_min": 0.1, "command_max": 1.0}, "command_min, command_max"),
    ({"command_min": -1.0, "command_max": math.inf}, "command_max"),
])
def test_bad_actuators_are_refused_by_name(kw, name):
    with pytest.raises(InvalidParameterError) as info:
        Actuator(**kw)
    assert info.value.name == name


def test_model_refuses_an_actuator_weaker_than_its_bounds():
    with pytest.raises(InvalidParameterError, match="actuator"):
        YawModel.from_coefficients(-1.0, -0.5, 2.0, 0.3, -0.3,
                                   actuator=Actuator(command_min=-0.2, command_max=0.2))
    # a derated model inside the actuator's range is fine, the sign is applied to the limits
    m = YawModel.from_coefficients(-1.0, -0.5, 2.0, 0.2, -0.1,
                                   actuator=Actuator(sign=-1, command_min=-0.2, command_max=0.3))
    assert m.command_bounds == (-0.2, 0.3)
    assert m.mirrored().actuator.sign == 1 and m.derated(0.5).actuator == m.actuator
    with pytest.raises(InvalidParameterError, match="speed"):
        YawModel.from_coefficients(-1.0, -0.5, 2.0, 0.3, -0.3, speed=0.0)
    with pytest.raises(InvalidParameterError, match="actuator"):
        YawModel.from_coefficients(-1.0, -0.5, 2.0, 0.3, -0.3, actuator={"sign": -1})
    with pytest.raises(InvalidParameterError, match="actuator"):
        REMUS.replace(actuator=Actuator(command_min=-1.0, command_max=1.0))


# ----------------------------------------------------------------------------- files
finite = st.floats(min_value=1e-6, max_value=1e3, allow_nan=False, allow_infinity=False)


@given(a=finite, b=finite, alpha=finite, umax=finite, umin=finite, T=finite, R=finite,
       delay=finite, speed=finite, sign=st.sampled_from([1, -1]),
       beta=st.floats(min_value=1e-6, max_value=1.0))
def test_yaw_model_file_round_trip_is_exact(tmp_path_factory, a, b, alpha, umax, umin, T, R,
                                            delay, speed, sign, beta):
    act = Actuator(sign=sign, time_constant=T, rate_limit=R, delay=delay)
    m = YawModel.from_coefficients(-a, -b, alpha, umax, -umin, name="fit", actuator=act,
                                   speed=speed, braking_fraction=beta)
    p = tmp_path_factory.mktemp("m") / "m.toml"
    m.to_toml(p)
    back = YawModel.from_toml(p)
    assert back == m
    assert (back.a, back.b, back.alpha) == (m.a, m.b, m.alpha)
    assert back.actuator == act and back.speed == speed and back.braking_fraction == beta


def test_a_braking_fraction_out_of_range_is_refused_in_the_model_and_the_file(tmp_path):
    for beta in (0.0, 1.5, -0.2, math.nan):
        with pytest.raises(InvalidParameterError, match="braking_fraction"):
            YawModel.from_coefficients(-1.0, -0.5, 2.0, 0.3, -0.3, braking_fraction=beta)
    p = tmp_path / "bad.toml"
    for value in ("1.5", "true", '"0.5"'):
        p.write_text(f"braking_fraction = {value}\n[model]\na = -1.0\nb = -0.5\nalpha = 2.0\n"
                     "u_max = 1.0\nu_min = -1.0\n")
        with pytest.raises(InvalidFileError) as info:
            YawModel.from_toml(p)
        assert str(p) in str(info.value) and "braking_fraction" in str(info.value)


def test_yaw_model_files_without_actuator_still_load_and_say_ideal(tmp_path):
    m = YawModel.paper()
    assert m.actuator is None and m.speed is None and m.command_bounds == (m.u_min, m.u_max)
    assert m.braking_fraction is None
    p = tmp_path / "p.toml"
    m.to_toml(p)
    assert "[actuator]" not in p.read_text() and YawModel.from_toml(p) == m
    rem = YawModel.from_toml(
        __import__("tot_closedform").model.VEHICLE_DIR / "remus100_prestero.toml")
    assert rem.speed == 1.54


def test_actuator_table_errors_name_the_key_and_the_file(tmp_path):
    base = "[model]\na = -1.0\nb = -0.5\nalpha = 2.0\nu_max = 1.0\nu_min = -1.0\n"
    for table, key in (("sing = -1", "sing"), ("sign = 2", "actuator.sign"),
                       ("time_constant = true", "actuator.time_constant"),
                       ("rate_limit = -1.0", "actuator.rate_limit")):
        p = tmp_path / "bad.toml"
        p.write_text(base + "[actuator]\n" + table + "\n")
        with pytest.raises(InvalidFileError) as info:
            YawModel.from_toml(p)
        assert str(p) in str(info.value) and key in str(info.value)
    p.write_text(base + "[actuator]\nsing = -1\n")
    with pytest.raises(InvalidFileError, match="did you mean 'sign'"):
        YawModel.from_toml(p)


def test_a_file_of_the_other_kind_says_which_loader_reads_it(tmp_path):
    yaw = tmp_path / "yaw.toml"
    YawModel.paper().to_toml(yaw)
    with pytest.raises(InvalidFileError, match="yaw-model file") as info:
        Vehicle.from_toml(yaw)
    assert "load_vehicle" in str(info.value) and str(yaw) in str(info.value)
    veh = tmp_path / "veh.toml"
    veh.write_text(REMUS.to_toml())
    with pytest.raises(InvalidFileError, match="coupled-vehicle file") as info:
        YawModel.from_toml(veh)
    assert "Vehicle.from_toml" in str(info.value) and str(veh) in str(info.value)


def test_vehicle_file_round_trip_with_actuator_is_exact(tmp_path):
    act = Actuator(sign=-1, time_constant=0.1, rate_limit=30 * DEG, delay=0.04,
                   command_min=-0.2, command_max=0.2)
    v = REMUS.replace(actuator=act, name="fitted")
    p = tmp_path / "v.toml"
    p.write_text(v.to_toml(["a comment"]))
    back = Vehicle.from_toml(p)
    assert back.actuator == act
    assert all(getattr(back, n) == getattr(v, n) for n in
               ("m", "Iz", "N_uv", "Y_uv", "U0", "X_prop"))
    assert back.delta_max == pytest.approx(v.delta_max, rel=1e-15)


def test_earlier_vehicle_files_with_operating_actuator_keys_still_load(tmp_path):
    text = REMUS.to_toml().replace("[operating]", "[operating]\nT_delta = 0.1\n"
                                   "delta_rate_max_deg_s = 30.0")
    p = tmp_path / "old.toml"
    p.write_text(text)
    v = Vehicle.from_toml(p)
    assert v.actuator == Actuator(time_constant=0.1, rate_limit=30.0 * math.pi / 180.0)
    assert v.T_delta == 0.1 and v.delta_rate_max == pytest.approx(30 * DEG)
    p.write_text(text + "\n[actuator]\nsign = -1\n")
    with pytest.raises(InvalidFileError, match="not both"):
        Vehicle.from_toml(p)


def test_vehicle_shorthands_keep_the_rest_of_the_actuator():
    v = REMUS.replace(actuator=Actuator(sign=-1, delay=0.05))
    w = v.replace(T_delta=0.2)
    assert w.actuator == Actuator(sign=-1, delay=0.05, time_constant=0.2)
    assert w.replace(T_delta=None).actuator == v.actuator
    assert REMUS.with_actuator(T_delta=0.1).with_actuator().actuator is None
    assert REMUS.rudder_sign == 1 and v.rudder_sign == -1
    with pytest.raises(InvalidParameterError, match="T_delta"):
        REMUS.replace(T_delta=-1.0)


# ----------------------------------------------------------------------------- simulation
def _reference(veh, sched, t_end, sign, R, T, delay):
    """DOP853 of the reference equations under the schedule as the actuator applies it:
    each command's target ``sign x c`` from ``t + delay`` on (the rudder held at 0 before)."""
    knots = np.cumsum([0.0] + [d for d, _ in sched]) + delay
    vals = [sign * c for _, c in sched] + [0.0]
    edges = [0.0] + [k for k in knots if 0.0 < k < t_end] + [t_end]
    y = np.array([veh.U0, 0, 0, 0, 0, 0, 0.0])

    def target(t):
        i = int(np.searchsorted(knots, t, side="right") - 1)
        return 0.0 if i < 0 else vals[min(i, len(vals) - 1)]

    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):
        c = target(0.5 * (t0 + t1))
        if T is None and R is None:
            rhs = reference_rhs(veh, lambda t, c=c: c)
            y = dop853(rhs, y[:6], t0, t1).y[:, -1]
            y = np.append(y, c)
            continue
        rhs = reference_rhs(veh, actuator=(lambda t, c=c: c, R, T))
        if T is None:
            def reach(t, s, c=c):
                return s[6] - c
            reach.terminal = True
            if y[6] != c:
                sol = dop853(rhs, y, t0, t1, events=reach)
                y = sol.y[:, -1].copy()
                if sol.status == 1:
                    y[6] = c
                t0 = sol.t[-1]
            if t0 < t1:
                y = dop853(rhs, y, t0, t1).y[:, -1].copy()
        else:
            y = dop853(rhs, y, t0, t1).y[:, -1].copy()
    return y


@pytest.mark.parametrize("sign,R,T,delay", [(-1, None, None, 0.0), (-1, 20 * DEG, 0.15, 0.0),
                                            (1, None, 0.1, 0.13), (-1, 15 * DEG, None, 0.3)],
                         ids=["sign", "sign+rate+lag", "lag+delay", "sign+rate+delay"])
def test_the_vehicle_behind_its_actuator_matches_dop853(sign, R, T, delay):
    act = Actuator(sign=sign, rate_limit=R, time_constant=0.0 if T is None else T, delay=delay)
    veh = REMUS.replace(actuator=act)
    dm = veh.delta_max
    sched = [(1.2, -dm), (0.8, dm), (1.5, 0.2 * dm)]
    t_end = 5.0
    sim = veh.simulate(sched, t_end)
    y = _reference(veh, sched, t_end, sign, R, T, delay)
    f = sim.final
    got = np.array([f.surge, f.v, f.r, f.psi, f.x, f.y, f.delta])
    np.testing.assert_allclose(got, y, rtol=0, atol=2e-8)


def test_a_delayed_feedback_law_sees_its_command_act_late():
    """A feedback law through a 0.1 s dead time (5 samples of 20 ms): against the same law
    with its commands shifted by hand (DOP853 of the reference equations)."""
    veh = REMUS.replace(actuator=Actuator(delay=0.1))
    target = 30 * DEG

    def law(t, s):
        return -0.5 * (target - s.psi) + 0.8 * s.r

    ts, t_end = 0.02, 3.0
    sim = veh.simulate(law, t_end, sample_time=ts)
    y = np.array([veh.U0, 0, 0, 0, 0, 0], dtype=float)
    n = round(t_end / ts)
    queue = [0.0] * 5
    from tot_vehicle import VehicleState
    for k in range(n):
        queue.append(max(-veh.delta_max, min(veh.delta_max, law(k * ts,
                                                                 VehicleState(*y, 0.0)))))
        d = queue.pop(0)
        y = dop853(reference_rhs(veh, lambda t, d=d: d), y, k * ts, (k + 1) * ts).y[:, -1]
    f = sim.final
    np.testing.assert_allclose([f.surge, f.v, f.r, f.psi, f.x, f.y], y, rtol=0, atol=1e-8)


def test_a_yaw_model_with_an_actuator_is_flown_and_logged_behind_it():
    """``simulate`` and ``synthesize_log`` given a bare YawModel put its actuator between the
    command and the torque (they used to fly it ideal: a reversed sign spun the vehicle the
    wrong way), checked against scipy's DOP853 on the rate-limited equations."""
    from scipy.integrate import solve_ivp

    from tot_control import TimeOptimalAutopilot, simulate
    from tot_identify import Schedule, synthesize_log

    dm = math.radians(20.0)
    rev = YawModel.from_coefficients(-0.5, -0.3, 20.0, dm, -dm,
                                     actuator=Actuator(sign=-1, rate_limit=math.radians(20.0)))
    # a command of +dm for 3 s then -dm: the input (0 at rest) ramps at 20 deg/s to -dm, then
    # at 3 s to +dm
    log = synthesize_log(rev, Schedule([0.0, 3.0], [dm, -dm]), 6.0, rate=50.0)
    R = math.radians(20.0)

    def f(t: float, x: np.ndarray) -> list[float]:
        u = max(-R * t, -dm) if t < 3.0 else min(-dm + R * (t - 3.0), dm)
        return [x[1], rev.a * x[1] * abs(x[1]) + rev.b * x[1] + u / rev.alpha]

    ref = solve_ivp(f, (0.0, 6.0), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=log.t, max_step=0.01)
    assert np.max(np.abs(log.psi - ref.y[0])) < 1e-6
    assert np.max(np.abs(log.r - ref.y[1])) < 1e-6
    # the autopilot's command goes through the reversed sign: the turn lands
    turn = math.radians(45.0)
    res = simulate(rev, TimeOptimalAutopilot(rev, sample_time=0.02), turn, 25.0, dt=0.002,
                   controller_dt=0.02, band=math.radians(0.5), metric_window=None)
    assert math.isfinite(res.metrics.arrival_time)
    assert abs(res.psi[-1] - turn) < math.radians(0.05)
