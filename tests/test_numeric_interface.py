"""The trajectory interface of numeric results (``docs/api.md``): ``phases``, ``switch_times``,
``at(t)``; a numeric optimum as the reference of ``tot_control.simulate``; the zero move; Ipopt
option checks.

``at()`` is held against an independent DOP853 integration of the returned input
(:func:`test_numeric_success.dop853_states`), the phases against :func:`tot_closedform.plan`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_numeric_success import dop853_states

from tot_closedform import InvalidParameterError, YawModel, plan
from tot_closedform.trajectory import Phase
from tot_control import SMC, Plant, simulate
from tot_numeric import MinTimeResult, MinTimeSolver, solve_min_time

P = YawModel.paper()

#: (id, kwargs of solve_min_time after the model): multiphase with a sign split and a cruise,
#: collocation, slew-limited collocation with moving boundary rates
AT_CASES = [
    ("mp-rest", dict(psi0=0.3, psi3=0.3 + math.pi / 2)),
    ("mp-reversal", dict(psi0=0.0, psi3=-0.5, r0=1.0, r3=-0.5)),
    ("mp-cruise", dict(psi0=0.0, psi3=-3.0, r0=0.9, r3=0.0, r_max=1.0)),
    ("coll-60", dict(psi0=0.0, psi3=2.0, r0=-1.0, r3=0.5, method="collocation", intervals=60)),
    ("slew-80", dict(psi0=1.0, psi3=2.0, method="collocation", intervals=80, u_rate_max=60.0)),
    ("slew-rates", dict(psi0=0.0, psi3=2.0, r0=-1.0, r3=0.5, method="collocation",
                        intervals=80, u_rate_max=300.0)),
]


def _solve(kw: dict) -> MinTimeResult:
    kw = dict(kw)
    args = [kw.pop(k, d) for k, d in (("psi0", 0.0), ("psi3", 0.0), ("r0", 0.0), ("r3", 0.0),
                                      ("r_max", None))]
    res = solve_min_time(P, *args, **kw)
    assert res.success, res.message
    return res


@pytest.mark.parametrize("case", AT_CASES, ids=[c[0] for c in AT_CASES])
def test_at_is_the_motion_under_the_returned_input(case):
    res = _solve(case[1])
    t = np.linspace(0.0, res.duration, 2001)[:-1]
    st = res.at(t)
    _, _, psi_ref, r_ref = dop853_states(res, t)
    sc = res.info["scale"]
    assert np.max(np.abs(st.psi - res.psi0 - psi_ref)) <= 1e-9 * sc.heading
    assert np.max(np.abs(st.r - r_ref)) <= 1e-9 * sc.rate
    # rdot and u are consistent with the model, within the bounds
    np.testing.assert_allclose(st.rdot, P.f(st.r, st.u), rtol=0, atol=1e-12)
    assert np.all(st.u <= P.u_max + 1e-9) and np.all(st.u >= P.u_min - 1e-9)
    if res.control.slew:
        du = np.diff(st.u) / np.diff(t)
        assert np.max(np.abs(du)) <= case[1]["u_rate_max"] * (1 + 1e-9)
        assert st.u[0] == pytest.approx(P.holding_torque(res.r0), abs=1e-9)
    # it lands on the target up to the verified defect, and agrees with the NLP's own nodes
    end = res.at(res.duration * (1 - 1e-12))
    assert abs(end.psi - res.psi3) <= 1e-6 * sc.heading
    nodes = res.at(res.t[:-1])
    tol = 1e-7 if res.method == "multiphase" else 1e-2
    assert np.max(np.abs(nodes.psi - res.psi[:-1])) <= tol * sc.heading


def test_at_holds_the_boundary_states_and_keeps_shapes():
    res = _solve(dict(psi0=0.5, psi3=-1.0, r0=0.4, r3=-0.2))
    st = res.at(np.array([[-1.0, -1e-9], [res.duration, res.duration + 5.0]]))
    assert st.psi.shape == (2, 2)
    np.testing.assert_array_equal(st.psi, [[0.5, 0.5], [-1.0, -1.0]])
    np.testing.assert_array_equal(st.r, [[0.4, 0.4], [-0.2, -0.2]])
    np.testing.assert_array_equal(st.rdot, 0.0)
    assert st.u[0, 0] == pytest.approx(P.holding_torque(0.4))
    assert st.u[1, 1] == pytest.approx(P.holding_torque(-0.2))
    scalar = res.at(0.0)
    assert np.ndim(scalar.psi) == 0 and float(scalar.psi) == 0.5
    with pytest.raises(InvalidParameterError):
        res.at(np.array([0.0, math.nan]))
    t, s = res.sample(11)
    assert t.shape == (11,) and s.r.shape == (11,)


MP_PHASE_CASES = [
    (P, 0.0, math.pi, 0.0, 0.0, None),  # bang-bang
    (P, 0.0, -0.5, 1.0, -0.5, None),  # reversal: the brake crosses r = 0 (split, merged back)
    (P, 0.0, -3.0, 0.9, 0.0, 1.0),  # bang-cruise-bang, crossing zero
    (P, 0.0, 2.0, 0.5, 0.0, None),
]


@pytest.mark.parametrize("case", MP_PHASE_CASES)
def test_multiphase_phases_are_the_exact_arcs(case):
    ref = plan(*case)
    res = MinTimeSolver("multiphase").solve(*case)
    assert res.success, res.message
    assert [p.kind for p in res.phases] == [p.kind for p in ref.phases]
    assert all(isinstance(p, Phase) for p in res.phases)
    for mine, exact in zip(res.phases, ref.phases, strict=True):
        assert mine.duration == pytest.approx(exact.duration, rel=1e-8, abs=1e-8)
        assert mine.u == pytest.approx(exact.u, rel=1e-12)
        assert mine.r_start == pytest.approx(exact.r_start, abs=1e-8)
        assert mine.r_end == pytest.approx(exact.r_end, abs=1e-8)
        assert mine.psi_end == pytest.approx(exact.psi_end, abs=1e-8)
    # durations are stored, times follow from them; switch times are the phase starts
    assert sum(p.duration for p in res.phases) == pytest.approx(res.duration, rel=1e-14)
    for a, b in zip(res.phases, res.phases[1:], strict=False):
        assert b.t_start == pytest.approx(a.t_end, rel=1e-14, abs=1e-15)
    assert res.switch_times == tuple(p.t_start for p in res.phases[1:])
    assert res.phases[0].psi_start == case[1] and res.phases[0].r_start == case[3]


def test_collocation_phases_are_estimates_around_the_switches():
    n = 80
    ref = plan(P, 0.0, 5.0, 0.0, 0.0, 1.0)
    res = MinTimeSolver("collocation", intervals=n).solve(P, 0.0, 5.0, r_max=1.0)
    assert res.success, res.message
    assert [p.kind for p in res.phases] == ["bang+", "hold", "bang-"]
    assert res.structure == ("bang+", "hold", "bang-")
    assert sum(p.duration for p in res.phases) == pytest.approx(res.duration, rel=1e-12)
    h = res.duration / n
    for mine, exact in zip(res.phases, ref.phases, strict=True):
        assert abs(mine.duration - exact.duration) < 2 * h
    assert res.phases[1].u == pytest.approx(P.holding_torque(1.0), rel=1e-3)
    assert res.switch_times == tuple(p.t_start for p in res.phases[1:])


def test_slew_limited_switch_estimates():
    """With a slew limit the torque ramps over many intervals; each ramp between the two
    plateaus is one switch (the ramps from and to the holding torques are not). A fast slew
    limit tends to the closed form's switch."""
    n = 100
    ref = plan(P, 0.0, math.pi / 2)
    solver = MinTimeSolver("collocation", intervals=n)
    fast = solver.solve(P, 0.0, math.pi / 2, u_rate_max=1e4)
    slow = solver.solve(P, 0.0, math.pi / 2, u_rate_max=60.0)
    for res in (fast, slow):
        assert res.success, res.message
        assert len(res.switch_times) == 1 and len(res.phases) == 2
    assert abs(fast.switch_times[0] - ref.switch_times[0]) < 2 * fast.duration / n
    # the slow ramp u_max -> u_min takes 1 s; its area-equivalent step lies inside it
    u = slow.at(np.array([slow.switch_times[0] - 0.4, slow.switch_times[0] + 0.4])).u
    assert u[0] > 0.5 * P.u_max and u[1] < 0.5 * P.u_min


def test_simulate_tracks_a_slew_limited_optimum():
    """The case only tot_numeric can compute: a slew-limited minimum-time turn (planned on the
    derated model, so that the controller has headroom) as the reference of the closed loop."""
    planning = P.derated(0.8)
    rate = 60.0
    ref = solve_min_time(planning, 0.0, 1.0, method="collocation", intervals=80,
                         u_rate_max=rate)
    assert ref.success, ref.message
    t = np.linspace(0.0, ref.duration, 1001)
    du = np.diff(ref.at(t).u) / np.diff(t)
    assert np.max(np.abs(du)) <= rate * (1 + 1e-9)  # the reference itself respects the limit
    sim = simulate(Plant.exact(P), SMC(P, 2.0, 5.0), ref, ref.duration + 3.0)
    assert sim.metrics.reference_duration == ref.duration
    assert sim.metrics.max_heading_error < 1e-3
    assert abs(sim.psi[-1] - 1.0) < 1e-3 and abs(sim.r[-1]) < 1e-2
    assert abs(sim.metrics.arrival_time - ref.duration) < 0.5


def test_simulate_with_a_numeric_reference_equals_the_closed_form_one():
    """The multiphase optimum as a reference gives the closed form's reference signals (up to
    the sample that straddles the switch, which lies 1e-10 s apart in the two)."""
    tr = plan(P, 0.0, 1.2)
    res = solve_min_time(P, 0.0, 1.2)
    a = simulate(Plant.exact(P), SMC(P, 2.0, 5.0), tr, 3.0)
    b = simulate(Plant.exact(P), SMC(P, 2.0, 5.0), res, 3.0)
    away = np.abs(a.t - tr.switch_times[0]) > 2e-3
    assert np.max(np.abs(a.psi_d - b.psi_d)) < 1e-8
    assert np.max(np.abs(a.r_d - b.r_d)) < 1e-8
    assert np.max(np.abs(a.rdot_d[away] - b.rdot_d[away])) < 1e-7
    assert np.max(np.abs(a.u_ref[away] - b.u_ref[away])) < 1e-6
    # the closed loop tracks both equally well (the sign controller's chattering differs)
    assert a.metrics.max_heading_error < 1e-3 and b.metrics.max_heading_error < 1e-3


def test_zero_move_has_the_full_interface():
    res = solve_min_time(P, 1.0, 1.0, 0.5, 0.5)
    assert res.success and res.status == "Trivial_Zero_Move"
    assert res.duration == 0.0 and res.switch_times == () and res.phases == ()
    st = res.at(np.array([-1.0, 0.0, 2.0]))
    np.testing.assert_array_equal(st.psi, 1.0)
    np.testing.assert_array_equal(st.r, 0.5)
    np.testing.assert_array_equal(st.rdot, 0.0)
    np.testing.assert_allclose(st.u, P.holding_torque(0.5))
    sim = simulate(Plant.exact(P), SMC(P, 2.0, 5.0), solve_min_time(P, 1.0, 1.0), 0.5)
    assert np.max(np.abs(sim.psi - 1.0)) < 1e-12


@pytest.mark.parametrize("options, name", [
    ({"nonexistent_option": 1}, "nonexistent_option"),
    ({"max_iter": -1}, "max_iter"),
    ({"tol": "abc"}, "tol"),
    ({"mu_strategy": "nonsense"}, "mu_strategy"),
    ({"ipopt.print_level": 99}, "print_level"),
    ({"max_iter": 10, "linear_solver": "no_such_solver"}, "linear_solver"),
])
def test_invalid_ipopt_options_raise_before_any_build(options, name, capfd):
    with pytest.raises(InvalidParameterError) as err:
        MinTimeSolver("multiphase", ipopt_options=options)
    assert name in str(err.value)
    assert not isinstance(err.value, RuntimeError)
    with pytest.raises(InvalidParameterError, match=name):
        solve_min_time(P, 0.0, 1.0, method="collocation", ipopt_options=options)
    assert capfd.readouterr().out == ""  # Ipopt's option documentation is not printed


def test_ipopt_option_range_is_in_the_message():
    with pytest.raises(InvalidParameterError, match=r"0 <= \(3000\) <= \+inf"):
        MinTimeSolver("collocation", ipopt_options={"max_iter": -5})
    with pytest.raises(InvalidParameterError, match="monotone, adaptive"):
        MinTimeSolver("collocation", ipopt_options={"mu_strategy": "x"})
    with pytest.raises(InvalidParameterError):
        MinTimeSolver("collocation", ipopt_options=["tol"])


def test_valid_ipopt_options_are_used():
    res = solve_min_time(P, 0.0, 1.0, ipopt_options={"ipopt.max_iter": 50, "tol": 1e-11})
    assert res.success, res.message


@pytest.mark.parametrize("tol", [0.0, -1e-3, 1.0, math.nan, math.inf, True, "1e-3"])
def test_defect_tol_must_be_a_relative_tolerance(tol):
    with pytest.raises(InvalidParameterError):
        MinTimeSolver("multiphase", defect_tol=tol, prebuild=False)
