"""Tests of tot_vehicle: the coupled surge-sway-yaw model, its simulator, steady turns,
stability, reductions and validation.

The reference integration is scipy's DOP853 (rtol 1e-12) of the equations written again here,
independently of ``tot_vehicle.dynamics`` (a 2x2 ``numpy.linalg.solve`` of the mass matrix
instead of the library's Cramer's rule), and the printed facts about REMUS 100 (Prestero).
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from test_vehicle_reference import dop853, reference_rhs  # tests/ is on sys.path

from tot_closedform import plan
from tot_closedform.errors import DivergenceError, InvalidFileError, InvalidParameterError
from tot_vehicle import (
    COEFFICIENT_NAMES,
    Vehicle,
    VehicleState,
    derivatives,
    manoeuvring_card,
    preset_names,
)
from tot_vehicle.dynamics import coefficients_from_vector

REMUS = Vehicle.preset("remus100_prestero")
NPS = Vehicle.preset("npsauv_healey")
DEG = math.pi / 180.0


def state_scale(veh: Vehicle) -> np.ndarray:
    """Tolerances per state for comparisons: (u, v, r, psi, x, y)."""
    return np.array([1e-9 * veh.U0, 1e-9 * veh.U0, 1e-9, 1e-9, 1e-8, 1e-8]) * 10.0


# ----------------------------------------------------------------------------- dynamics
@pytest.mark.parametrize("veh", [REMUS, NPS], ids=lambda v: v.name)
def test_dynamics_numpy_casadi_and_reference_agree(veh):
    rng = np.random.default_rng(1)
    S = rng.uniform([0.5, -0.3, -0.4, -3, -5, -5, -0.3], [2.0, 0.3, 0.4, 3, 5, 5, 0.3],
                    size=(20, 7))
    ref = np.array([reference_rhs(veh, lambda t, d=s[6]: d)(0.0, s) for s in S])
    np_out = np.array(derivatives(*S[:, :4].T, S[:, 6], veh)).T
    np.testing.assert_allclose(np_out, ref, rtol=1e-12, atol=1e-14)
    z = ca.SX.sym("z", 5)
    p = ca.SX.sym("p", 22)
    F = ca.Function("f", [z, p], [ca.vertcat(*derivatives(z[0], z[1], z[2], z[3], z[4],
                                                           coefficients_from_vector(p)))])
    cas = np.array([np.asarray(F(np.r_[s[:4], s[6]], veh.parameter_vector())).ravel()
                    for s in S])
    np.testing.assert_allclose(cas, ref, rtol=1e-12, atol=1e-14)


# ----------------------------------------------------------------------------- simulate
@pytest.mark.parametrize("veh", [REMUS, NPS], ids=lambda v: v.name)
def test_schedule_matches_dop853(veh):
    dm = veh.delta_max
    sched = [(2.0, -dm), (1.5, 0.6 * dm), (0.7, dm * 2.0), (3.0, -0.3 * dm)]  # 2.0 saturates
    t_end = 10.0
    sim = veh.simulate(sched, t_end)
    knots = np.cumsum([0.0] + [d for d, _ in sched])
    vals = [max(-dm, min(dm, d)) for _, d in sched] + [0.0]
    y = np.array([veh.U0, 0, 0, 0, 0, 0], dtype=float)
    edges = list(knots) + [t_end]
    t_check = np.linspace(0.0, t_end, 37)
    ref_at = {}
    for i in range(len(edges) - 1):
        d = vals[i]
        sol = dop853(reference_rhs(veh, lambda t, d=d: d), y, edges[i], edges[i + 1])
        for tc in t_check[(t_check >= edges[i]) & (t_check < edges[i + 1])]:
            ref_at[tc] = sol.sol(tc)
        y = sol.y[:, -1]
    ref_at[t_end] = y
    got = sim.at(np.array(sorted(ref_at)))
    ref = np.array([ref_at[t] for t in sorted(ref_at)])
    for k, name in enumerate(("surge", "v", "r", "psi", "x", "y")):
        np.testing.assert_allclose(getattr(got, name), ref[:, k], rtol=0,
                                   atol=state_scale(veh)[k], err_msg=name)
    f = sim.final
    np.testing.assert_allclose([f.surge, f.v, f.r, f.psi, f.x, f.y], y, rtol=0,
                               atol=state_scale(veh).max())
    # recorded arrays agree with at() at the recorded times
    back = sim.at(sim.t[1::7])
    np.testing.assert_allclose(back.r, sim.r[1::7], atol=1e-10)
    assert sim.command_times[:4] == tuple(knots[:4])


@pytest.mark.parametrize("R,T", [(10 * DEG, None), (None, 0.25), (15 * DEG, 0.2)],
                         ids=["rate", "lag", "rate+lag"])
def test_actuator_matches_dop853(R, T):
    veh = REMUS.with_actuator(delta_rate_max=R, T_delta=T)
    dm = veh.delta_max
    sched = [(1.2, -dm), (0.8, dm), (1.5, 0.2 * dm)]
    t_end = 5.0
    sim = veh.simulate(sched, t_end)
    knots = np.cumsum([0.0] + [d for d, _ in sched])
    vals = [d for _, d in sched] + [0.0]

    def cmd(t):
        i = int(np.searchsorted(knots, t, side="right") - 1)
        return vals[min(i, len(vals) - 1)]

    y = np.array([veh.U0, 0, 0, 0, 0, 0, 0.0])
    edges = list(knots) + [t_end]
    for i in range(len(edges) - 1):
        c = vals[i]
        rhs = reference_rhs(veh, actuator=(lambda t, c=c: c, R, T))
        t0 = edges[i]
        if T is None:  # pure rate limit: the ramp ends where delta reaches the command
            def reach(t, s, c=c):
                return s[6] - c
            reach.terminal = True
            if y[6] != c:
                sol = dop853(rhs, y, t0, edges[i + 1], events=reach)
                y = sol.y[:, -1].copy()
                t0 = sol.t[-1]
                if sol.status == 1:
                    y[6] = c
            if t0 < edges[i + 1]:
                sol = dop853(rhs, y, t0, edges[i + 1])
                y = sol.y[:, -1].copy()
        else:
            sol = dop853(rhs, y, t0, edges[i + 1])
            y = sol.y[:, -1].copy()
    f = sim.final
    got = np.array([f.surge, f.v, f.r, f.psi, f.x, f.y, f.delta])
    np.testing.assert_allclose(got, y, rtol=0, atol=2e-8)
    # the rudder never exceeds its limits
    assert np.all(np.abs(sim.delta) <= dm * (1 + 1e-12))
    if R is not None:
        rate = np.diff(sim.delta) / np.maximum(np.diff(sim.t), 1e-300)
        assert np.all(np.abs(rate[np.diff(sim.t) > 1e-9]) <= R * (1 + 1e-6))


def test_feedback_zero_order_hold_matches_dop853():
    veh = REMUS
    target = 30 * DEG

    def law(t, s):
        return -0.8 * (target - s.psi) + 0.6 * s.r  # N_uud < 0: negative rudder turns +psi

    ts = 0.05
    t_end = 6.0
    sim = veh.simulate(law, t_end, sample_time=ts)
    y = np.array([veh.U0, 0, 0, 0, 0, 0], dtype=float)
    n = round(t_end / ts)
    for k in range(n):
        s = VehicleState(*y, 0.0)
        d = max(-veh.delta_max, min(veh.delta_max, law(k * ts, s)))
        sol = dop853(reference_rhs(veh, lambda t, d=d: d), y, k * ts, (k + 1) * ts)
        y = sol.y[:, -1]
    f = sim.final
    np.testing.assert_allclose([f.surge, f.v, f.r, f.psi, f.x, f.y], y, rtol=0, atol=1e-8)
    assert sim.delta_command.max() <= veh.delta_max


def test_simulate_errors():
    with pytest.raises(InvalidParameterError, match="t_end"):
        REMUS.simulate(0.0, -1.0)
    with pytest.raises(InvalidParameterError, match="x0.surge"):
        REMUS.simulate(0.0, 1.0, x0=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(InvalidParameterError, match="x0.delta"):
        REMUS.with_actuator(T_delta=0.1).simulate(0.0, 1.0, x0=(1.5, 0, 0, 0, 0, 0, 1.0))
    with pytest.raises(InvalidParameterError, match="command"):
        REMUS.simulate([(1.0, float("nan"))], 2.0)
    with pytest.raises(InvalidParameterError, match=r"command\(t, state\)"):
        REMUS.simulate(lambda t, s: float("nan"), 1.0)
    with pytest.raises(DivergenceError):
        REMUS.simulate(0.1, 10.0, x0=(1e160, 1e160, 0.0, 0.0))
    sim = REMUS.simulate(0.0, 1.0)
    with pytest.raises(InvalidParameterError, match="t ="):
        sim.at(2.0)


def test_finite_large_measurements_never_raise():
    """A feedback law asking for absurd rudder angles is saturated, never an exception."""
    sim = REMUS.simulate(lambda t, s: 1e300 * math.copysign(1.0, math.sin(7 * t)), 3.0)
    assert np.all(np.abs(sim.delta) <= REMUS.delta_max)
    assert np.all(np.isfinite(sim.r))


def test_time_schedule_equals_duration_schedule():
    dm = REMUS.delta_max
    a = REMUS.simulate([(1.0, -dm), (2.0, dm)], 5.0)
    b = REMUS.simulate([(0.0, -dm), (1.0, dm), (3.0, 0.0)], 5.0, schedule="times")
    np.testing.assert_allclose(a.at([0.5, 2.5, 4.9]).psi, b.at([0.5, 2.5, 4.9]).psi,
                               atol=1e-12)


# ----------------------------------------------------------------------------- facts
def test_prestero_full_rudder_facts():
    """The printed facts (docs/vehicle.md, section 2): full rudder -13.6 deg from straight
    running at 1.54 m/s: r peaks near 14.1 deg/s after about 1.7 s and settles at 12.19 deg/s
    with v = -0.077 m/s, u = 1.284 m/s; frozen-sway terminal rate 10.1 deg/s."""
    veh = REMUS
    assert veh.U0 == 1.54 and abs(veh.delta_max - 13.6 * DEG) < 1e-15
    rhs = reference_rhs(veh, lambda t: -veh.delta_max)
    sol = dop853(rhs, [veh.U0, 0, 0, 0, 0, 0], 0.0, 200.0)
    t = np.linspace(0.5, 4.0, 35001)
    r_ref = sol.sol(t)[2]
    sim = veh.simulate(-veh.delta_max, 4.0)
    r = sim.at(t).r
    np.testing.assert_allclose(r, r_ref, atol=1e-10)
    i = int(np.argmax(r))
    assert abs(math.degrees(r[i]) - 14.1) < 0.05
    assert abs(t[i] - 1.7) < 0.1
    turn = veh.steady_turn(-veh.delta_max)
    assert abs(math.degrees(turn.r) - 12.19) < 0.005
    assert abs(turn.v - (-0.077)) < 0.0005
    assert abs(turn.surge - 1.284) < 0.0005
    end = sol.y[:, -1]
    np.testing.assert_allclose([turn.surge, turn.v, turn.r], end[:3], atol=1e-10)
    assert turn.stable and turn.simulation_miss < 1e-9
    fs = veh.reduce("frozen-sway")
    assert abs(math.degrees(fs.terminal_rate_max) - 10.1) < 0.05


def test_stability_index_and_eigenvalues():
    for veh, stable in ((REMUS, False), (NPS, True)):
        Yv, Yr, Nv, Nr = veh.Y_uv * veh.U0, veh.Y_ur * veh.U0, veh.N_uv * veh.U0, veh.N_ur * veh.U0
        C = Yv * Nr - Nv * (Yr - veh.m * veh.U0)
        assert veh.stability_index == pytest.approx(C, rel=1e-14)
        assert (C > 0) == stable
        card = manoeuvring_card(veh, check=False)
        assert card.straight_line_stable == stable
        # eigenvalues against a finite-difference Jacobian of the reference rhs about straight
        # running (v, r only)
        rhs = reference_rhs(veh, lambda t: 0.0)
        h = 1e-10  # v|v| contributes |h| to the central difference
        J = np.zeros((2, 2))
        for j, k in enumerate((1, 2)):
            sp = np.array([veh.U0, 0, 0, 0, 0, 0.0])
            sm = sp.copy()
            sp[k] += h
            sm[k] -= h
            J[:, j] = (np.array(rhs(0, sp))[[1, 2]] - np.array(rhs(0, sm))[[1, 2]]) / (2 * h)
        ev = np.sort_complex(np.linalg.eigvals(J))
        np.testing.assert_allclose(np.sort_complex(card.eigenvalues), ev, rtol=1e-6)
    assert REMUS.stability_index < 0  # the Munk moment dominates (docs/vehicle.md, section 5)


def test_unstable_vehicle_turns_with_rudder_zero():
    card = manoeuvring_card(REMUS, check=False)
    z = card.zero_rudder_turn
    assert z is not None and z.delta == 0.0 and z.r > 0.0 and z.stable
    rhs = reference_rhs(REMUS, lambda t: 0.0)
    sol = dop853(rhs, [REMUS.U0, 0, 1e-3, 0, 0, 0], 0.0, 400.0)  # a small yaw rate grows
    np.testing.assert_allclose(sol.y[:3, -1], [z.surge, z.v, z.r], atol=1e-9)
    assert manoeuvring_card(NPS, check=False).zero_rudder_turn is None


@pytest.mark.parametrize("veh", [REMUS, NPS], ids=lambda v: v.name)
def test_card_turns_checked_against_dop853(veh):
    card = veh.manoeuvring_card(deltas=np.array([-1.0, -0.5, 0.25, 1.0]) * veh.delta_max)
    for turn in card.turns:
        sol = dop853(reference_rhs(veh, lambda t, d=turn.delta: d),
                     [veh.U0, 0, 0, 0, 0, 0], 0.0, turn.simulation_time)
        np.testing.assert_allclose([turn.surge, turn.v, turn.r], sol.y[:3, -1], atol=1e-9)
        assert turn.simulation_miss < 1e-9
        assert turn.radius == pytest.approx(math.hypot(turn.surge, turn.v) / abs(turn.r))
        assert math.copysign(1, turn.r) == -math.copysign(1, turn.delta)  # N_uud < 0


# ----------------------------------------------------------------------------- reductions
def test_frozen_sway_reduction_formulas():
    veh = REMUS
    m = veh.reduce("frozen-sway", input="moment")
    alpha = veh.Iz - veh.N_rdot
    assert m.alpha == alpha and m.a == veh.N_rr / alpha
    assert m.b == pytest.approx(veh.N_ur * veh.U0 / alpha, rel=1e-15)
    assert m.u_max == pytest.approx(abs(veh.N_uud) * veh.U0 ** 2 * veh.delta_max, rel=1e-15)
    assert "frozen-sway" in m.name and "moment" in m.name and m.input == "moment"
    # the printed reduction: alpha = 8.33, a = -11.28, b = -0.370 at 1.54 m/s
    assert round(m.alpha, 2) == 8.33 and round(m.a, 2) == -11.28 and round(m.b, 3) == -0.370
    # a positive moment is a negative rudder angle
    assert m.rudder(m.u_max) == pytest.approx(-veh.delta_max)
    rud = veh.reduce("frozen-sway", input="rudder")
    assert rud.input == "rudder" and "rudder" in rud.name
    assert rud.u_max == veh.delta_max and rud.rudder(1.0) == -1.0
    assert rud.a == pytest.approx(m.a) and rud.b == pytest.approx(m.b)
    assert rud.terminal_rate_max == pytest.approx(m.terminal_rate_max, rel=1e-12)
    p1 = plan(m, 0.0, 1.0)
    p2 = plan(rud, 0.0, 1.0)
    assert p1.duration == pytest.approx(p2.duration, rel=1e-12)
    assert [float(m.rudder(p.u)) for p in p1.phases] == pytest.approx(
        [float(rud.rudder(p.u)) for p in p2.phases])


@pytest.mark.parametrize("veh", [REMUS, NPS], ids=lambda v: v.name)
def test_steady_turn_reduction_matches_coupled_response(veh):
    red = veh.reduce("steady-turn", input="rudder")
    full = veh.steady_turn(math.copysign(veh.delta_max, veh.N_uud))
    assert red.terminal_rate_max == pytest.approx(full.r, rel=1e-9)
    assert red.a <= 0 and red.b <= 0
    # the initial yaw acceleration of a full-rudder step equals the model's c_max
    rhs = reference_rhs(veh, lambda t: math.copysign(veh.delta_max, veh.N_uud))
    r0dot = rhs(0.0, [veh.U0, 0, 0, 0, 0, 0])[2]
    assert red.c_max == pytest.approx(r0dot, rel=1e-12)
    mom = veh.reduce("steady-turn", input="moment")
    assert mom.c_max == pytest.approx(r0dot, rel=1e-12)
    assert mom.u_max == pytest.approx(abs(veh.N_uud) * veh.U0 ** 2 * veh.delta_max)
    assert red.fit["rms_rudder_misfit_rad"] < red.u_max


def test_reduce_errors():
    with pytest.raises(InvalidParameterError, match="method"):
        REMUS.reduce("nonsense")
    with pytest.raises(InvalidParameterError, match="input"):
        REMUS.reduce("frozen-sway", input="torque")


# ----------------------------------------------------------------------------- validation
def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "veh.toml"
    p.write_text(text)
    return p


def _file_text(**over) -> str:
    coef = {n: getattr(REMUS, n) for n in COEFFICIENT_NAMES}
    oper = {"U0": 1.54, "delta_max_deg": 13.6}
    for k, v in over.items():
        (coef if k in coef else oper)[k] = v
    lines = ['name = "t"', 'source = "test"', "[coefficients]"]
    lines += [f"{k} = {v}" for k, v in coef.items() if v is not None]
    lines += ["[operating]"] + [f"{k} = {v}" for k, v in oper.items() if v is not None]
    return "\n".join(lines) + "\n"


def test_presets_load_and_have_sources():
    assert {"remus100_prestero", "npsauv_healey"} <= set(preset_names())
    for n in preset_names():
        v = Vehicle.preset(n)
        assert v.name == n and len(v.source) > 50
    assert "Prestero" in REMUS.source and "b661a212e90914c7357807173d50fba2b07884f0" in NPS.source


def test_file_round_trip(tmp_path):
    v = Vehicle.from_toml(_write(tmp_path, _file_text()))
    assert all(getattr(v, n) == getattr(REMUS, n) for n in COEFFICIENT_NAMES)
    assert v.delta_max == REMUS.delta_max


@pytest.mark.parametrize("over,key,exc", [
    ({"bogus": 1.0}, "operating.bogus", InvalidFileError),
    ({"N_uud": None}, "coefficients.N_uud", InvalidFileError),
    ({"U0": '"fast"'}, "operating.U0", InvalidFileError),
    ({"m": "nan"}, "coefficients.m", InvalidFileError),
    ({"m": -30.0}, "coefficients.m", InvalidParameterError),
    ({"Iz": 0.0}, "coefficients.Iz", InvalidParameterError),
    ({"N_rr": 94.0}, "coefficients.N_rr", InvalidParameterError),
    ({"X_uu": 1.62}, "coefficients.X_uu", InvalidParameterError),
    ({"Y_vdot": 40.0}, "coefficients.Y_vdot", InvalidParameterError),
    ({"N_rdot": 4.0}, "coefficients.N_rdot", InvalidParameterError),
    ({"Y_rdot": 40.0, "N_vdot": 40.0}, "Y_rdot, N_vdot", InvalidParameterError),
    ({"N_uud": 0.0}, "coefficients.N_uud", InvalidParameterError),
    ({"delta_max_deg": 0.0}, "operating.delta_max_deg", InvalidParameterError),
    ({"delta_max_deg": -5.0}, "operating.delta_max_deg", InvalidParameterError),
    ({"U0": 0.0}, "operating.U0", InvalidParameterError),
    ({"T_delta": -0.1}, "operating.T_delta", InvalidParameterError),
])
def test_file_validation(tmp_path, over, key, exc):
    p = _write(tmp_path, _file_text(**over))
    with pytest.raises(exc) as info:
        Vehicle.from_toml(p)
    assert info.value.name == key
    assert str(p) in str(info.value)
    assert "must be" in str(info.value)


def test_file_validation_structure(tmp_path):
    p = _write(tmp_path, "this is = = not toml")
    with pytest.raises(InvalidFileError, match=str(p)):
        Vehicle.from_toml(p)
    p = _write(tmp_path, _file_text().replace('source = "test"\n', ""))
    with pytest.raises(InvalidFileError, match="source"):
        Vehicle.from_toml(p)
    p = _write(tmp_path, 'extra = 1\n' + _file_text())
    with pytest.raises(InvalidFileError, match="extra"):
        Vehicle.from_toml(p)
    with pytest.raises(InvalidParameterError, match="name"):
        Vehicle.preset("no_such_vehicle")


def test_constructor_validation():
    with pytest.raises(InvalidParameterError, match="delta_max"):
        REMUS.replace(delta_max=0.0)
    with pytest.raises(InvalidParameterError, match="U0"):
        REMUS.replace(U0=-1.0)
    with pytest.raises(InvalidParameterError, match="m ="):
        REMUS.replace(m=float("inf"))
    with pytest.raises(InvalidParameterError, match="delta_rate_max"):
        REMUS.with_actuator(delta_rate_max=0.0)
    v = REMUS.replace(U0=2.0)
    assert v.X_prop == pytest.approx(-REMUS.X_uu * 4.0)
    assert v.trim_speed == pytest.approx(2.0)
