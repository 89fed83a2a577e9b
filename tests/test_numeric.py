"""Tests of tot_numeric (issue 3): the CasADi/Ipopt minimum-time solvers against the closed form.

The reference is ``tot_closedform.plan`` (an independent implementation: closed-form arc
integrals and a root find); nothing here is compared with captured output of tot_numeric itself.
The multiphase solver is also run without the closed form (``initial_guess="search"``), where it
has to find the torque order and the phase structure on its own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_closedform import UnreachableStateError, YawModel, load_vehicle, plan
from tot_closedform.errors import InvalidParameterError
from tot_numeric import MinTimeResult, MinTimeSolver, resimulate, solve_min_time

PAPER = YawModel.paper()
P = PAPER
ASYM = YawModel.from_coefficients(P.a, P.b, P.alpha, 30.0, -15.0, name="asym 30/-15")
ASYM2 = YawModel.from_coefficients(P.a, P.b, P.alpha, 10.0, -40.0, name="asym 10/-40")
A0 = YawModel.from_coefficients(0.0, P.b, P.alpha, 30.0, -30.0, name="a = 0")
B0 = YawModel.from_coefficients(P.a, 0.0, P.alpha, 30.0, -30.0, name="b = 0")
AB0 = YawModel.from_coefficients(0.0, 0.0, P.alpha, 30.0, -30.0, name="a = b = 0")
PRESTERO = load_vehicle("remus100_prestero")
FOSSEN = load_vehicle("remus100_fossen")

# (id, model, psi0, psi3, r0, r3, r_max)
CASES = [
    # paper vehicle, rest to rest, pi/4 .. 20 rad, both directions
    ("paper-pi/4", P, 0.0, math.pi / 4, 0.0, 0.0, None),
    ("paper-pi/2", P, 0.0, math.pi / 2, 0.0, 0.0, None),
    ("paper-1", P, 0.3, 1.3, 0.0, 0.0, None),
    ("paper-pi", P, 0.0, math.pi, 0.0, 0.0, None),
    ("paper-2pi", P, 0.0, 2 * math.pi, 0.0, 0.0, None),
    ("paper-10", P, -2.0, 8.0, 0.0, 0.0, None),
    ("paper-20", P, 0.0, 20.0, 0.0, 0.0, None),
    ("paper-neg-pi/2", P, 1.0, 1.0 - math.pi / 2, 0.0, 0.0, None),
    ("paper-neg-5", P, 0.0, -5.0, 0.0, 0.0, None),
    # tiny and large moves
    ("paper-tiny-1e-6", P, 0.0, 1e-6, 0.0, 0.0, None),
    ("paper-tiny-1e-3", P, 0.0, -1e-3, 0.0, 0.0, None),
    ("paper-large-60", P, 0.0, 60.0, 0.0, 0.0, None),
    # asymmetric torque bounds
    ("asym-2", ASYM, 0.0, 2.0, 0.0, 0.0, None),
    ("asym-neg-2", ASYM, 0.0, -2.0, 0.0, 0.0, None),
    ("asym2-3", ASYM2, 0.0, 3.0, 0.0, 0.0, None),
    ("asym2-neg-1-r0", ASYM2, 0.0, -1.0, 0.3, 0.0, None),
    # rate limits (bang-cruise-bang), and a limit that does not bind
    ("rmax-1.0-5", P, 0.0, 5.0, 0.0, 0.0, 1.0),
    ("rmax-0.5-pi/2", P, 0.0, math.pi / 2, 0.0, 0.0, 0.5),
    ("rmax-1.2-20", P, 0.0, 20.0, 0.0, 0.0, 1.2),
    ("rmax-1.0-neg-6", P, 0.0, -6.0, 0.0, 0.0, 1.0),
    ("rmax-not-binding", P, 0.0, 0.3, 0.0, 0.0, 1.0),
    ("rmax-asym", ASYM, 0.0, -4.0, 0.2, 0.0, 0.6),
    ("rmax-r0-at-limit", P, 0.0, 3.0, 0.8, 0.0, 0.8),
    # non-zero boundary rates, zero crossings (overshoot, reversal)
    ("r0-pos", P, 0.0, 2.0, 0.5, 0.0, None),
    ("r0-r3-pos", P, 0.0, 3.0, 0.8, 0.8, None),
    ("overshoot", P, 0.0, 0.2, 1.0, 0.0, None),
    ("cross-accelerate", P, 0.0, 2.0, -1.0, 0.5, None),
    ("reversal", P, 0.0, -0.5, 1.0, -0.5, None),
    ("negative-rates", P, 0.0, -1.0, -0.5, -0.8, None),
    ("back-and-forth", P, 0.0, 0.0, 1.0, -1.0, None),
    ("rmax-reversal", P, 0.0, -3.0, 0.9, 0.0, 1.0),
    # degenerate models
    ("a0", A0, 0.0, 2.0, 0.0, 0.0, None),
    ("a0-cross", A0, 0.0, 1.0, -1.0, 0.0, None),
    ("b0", B0, 0.0, 2.0, 0.0, 0.0, None),
    ("b0-cross", B0, 0.0, 1.0, -1.0, 0.0, None),
    ("ab0", AB0, 0.0, 2.0, 0.0, 0.0, None),
    ("ab0-rmax", AB0, 0.0, 3.0, 0.0, 0.0, 1.0),
    ("ab0-r0", AB0, 0.0, 1.0, -2.0, 1.0, None),
    # two more vehicles (docs/model.md)
    ("prestero-pi/2", PRESTERO, 0.0, math.pi / 2, 0.0, 0.0, None),
    ("prestero-r0", PRESTERO, 0.0, -1.0, 0.1, 0.0, None),
    ("fossen-pi/2", FOSSEN, 0.0, math.pi / 2, 0.0, 0.0, None),
    ("fossen-2pi-rmax", FOSSEN, 0.0, 2 * math.pi, 0.0, 0.0, 0.1),
]
IDS = [c[0] for c in CASES]

_MULTI = MinTimeSolver("multiphase")


def _check_against_plan(res: MinTimeResult, ref, rel_tol: float = 1e-8,
                        switch_tol: float = 1e-6) -> None:
    assert res.success, res.message
    assert abs(res.duration - ref.duration) <= rel_tol * ref.duration, (
        res.duration, ref.duration, res.duration / ref.duration - 1)
    assert len(res.switch_times) == len(ref.switch_times), (res.switch_times, ref.switch_times)
    np.testing.assert_allclose(res.switch_times, ref.switch_times, rtol=0, atol=switch_tol)
    assert res.defect <= 1e-6


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_multiphase_matches_plan(case):
    _, model, psi0, psi3, r0, r3, r_max = case
    ref = plan(model, psi0, psi3, r0, r3, r_max)
    res = _MULTI.solve(model, psi0, psi3, r0, r3, r_max)
    _check_against_plan(res, ref)
    assert res.method == "multiphase"
    # the returned grid is consistent with the boundary conditions
    assert res.t[0] == 0.0 and res.t[-1] == pytest.approx(res.duration, rel=1e-14)
    assert res.psi[0] == pytest.approx(psi0, abs=1e-9) and res.psi[-1] == pytest.approx(
        psi3, abs=1e-9)
    assert np.all(np.diff(res.t) >= 0.0)
    assert np.all(res.u <= model.u_max + 1e-9) and np.all(res.u >= model.u_min - 1e-9)
    if r_max is not None:
        assert np.max(np.abs(res.r)) <= r_max + 1e-9


SEARCH_IDS = ["paper-pi/2", "paper-neg-5", "asym-2", "rmax-1.0-5", "overshoot",
              "cross-accelerate", "reversal", "negative-rates", "a0-cross", "ab0-rmax",
              "prestero-r0", "fossen-2pi-rmax"]


@pytest.mark.parametrize("case", [c for c in CASES if c[0] in SEARCH_IDS], ids=SEARCH_IDS)
def test_multiphase_search_without_plan(case):
    """No closed form: both torque orders (and the cruise variants) are tried; the fastest
    converged structure must be the closed form's."""
    _, model, psi0, psi3, r0, r3, r_max = case
    ref = plan(model, psi0, psi3, r0, r3, r_max)
    res = _MULTI.solve(model, psi0, psi3, r0, r3, r_max, initial_guess="search")
    _check_against_plan(res, ref)
    assert len(res.info["candidates"]) >= 2


def test_multiphase_without_closed_form_module(monkeypatch):
    """When tot_closedform.plan cannot be imported the solver searches on its own."""
    import tot_numeric.solver as solver_mod

    monkeypatch.setattr(solver_mod, "get_plan", lambda: None)
    ref = plan(P, 0.0, 2.0, -1.0, 0.5)
    res = _MULTI.solve(P, 0.0, 2.0, -1.0, 0.5)
    _check_against_plan(res, ref)
    assert "unavailable" in res.info["guess"]


# ---------------------------------------------------------------------- collocation
COLLOCATION_CASES = [
    (P, 0.0, math.pi / 2, 0.0, 0.0, None),
    (P, 0.0, 2 * math.pi, 0.0, 0.0, None),
    (P, 0.0, 2.0, -1.0, 0.5, None),  # r crosses zero while accelerating
    (P, 0.0, -0.5, 1.0, -0.5, None),  # reversal: r crosses zero while braking
    (P, 0.0, 5.0, 0.0, 0.0, 1.0),  # rate limit: bang-cruise-bang
    (P, 0.0, 0.2, 1.0, 0.0, None),  # overshoot
]
COLLOCATION_N = [12, 25, 50, 100, 200]


@pytest.fixture(scope="module")
def collocation_errors():
    """Relative arrival-time errors ``T_N / T* - 1``, shape (cases, N)."""
    err = np.zeros((len(COLLOCATION_CASES), len(COLLOCATION_N)))
    for j, n in enumerate(COLLOCATION_N):
        solver = MinTimeSolver("collocation", intervals=n)
        for i, case in enumerate(COLLOCATION_CASES):
            ref = plan(*case)
            res = solver.solve(*case)
            assert res.success, (case, n, res.message)
            assert res.method == "collocation"
            err[i, j] = res.duration / ref.duration - 1.0
    return err


def test_collocation_never_shorter_than_closed_form(collocation_errors):
    # the discrete problem is a restriction of the continuous one (piecewise-constant torque,
    # states integrated to the re-integration defect), so T_N >= T* up to that defect
    assert np.all(collocation_errors >= -1e-7), collocation_errors


def test_collocation_error_falls_with_n(collocation_errors):
    mean = np.mean(np.abs(collocation_errors), axis=0)
    assert np.all(np.diff(mean) < 0), mean
    rate = -np.polyfit(np.log(COLLOCATION_N), np.log(mean), 1)[0]
    # observed: mean error about 6e-3 at N = 12, 1.6e-5 at N = 200, rate about 2.2
    # (docs/numeric.md: 0.5 to 1.5 / N^2, exact only when the switch lands on a node)
    assert 1.5 <= rate <= 3.5, (rate, mean)
    assert mean[-1] < 1e-4


def test_collocation_switch_time_estimates():
    n = 100
    solver = MinTimeSolver("collocation", intervals=n)
    for case in CASES[:12]:  # paper vehicle, rest to rest, 1e-6 .. 60 rad
        _, model, psi0, psi3, r0, r3, r_max = case
        ref = plan(model, psi0, psi3, r0, r3, r_max)
        res = solver.solve(model, psi0, psi3, r0, r3, r_max)
        assert res.success, res.message
        h = ref.duration / n
        assert len(res.switch_times) == 1
        # the area-equivalent step inside the switch interval (observed within 0.06 h)
        assert abs(res.switch_times[0] - ref.switch_times[0]) < 0.5 * h, case[0]


@pytest.mark.parametrize("scheme, degree, intervals, tol", [("legendre", 6, 6, 1e-8),
                                                             ("radau", 4, 12, 1e-7)])
def test_multiphase_other_discretisations(scheme, degree, intervals, tol):
    solver = MinTimeSolver("multiphase", intervals=intervals, degree=degree, scheme=scheme)
    for case in [c for c in CASES if c[0] in ("paper-2pi", "reversal", "rmax-1.0-5",
                                               "prestero-pi/2", "ab0-r0")]:
        _, model, psi0, psi3, r0, r3, r_max = case
        ref = plan(model, psi0, psi3, r0, r3, r_max)
        res = solver.solve(model, psi0, psi3, r0, r3, r_max)
        assert res.success, res.message
        assert abs(res.duration / ref.duration - 1.0) <= tol, case[0]


def test_collocation_respects_limits():
    res = solve_min_time(P, 0.0, 5.0, r_max=1.0, method="collocation", intervals=60)
    assert res.success, res.message
    assert np.max(np.abs(res.r)) <= 1.0 + 1e-9
    assert np.all(res.u <= P.u_max + 1e-9) and np.all(res.u >= P.u_min - 1e-9)
    assert len(res.switch_times) == 2  # accelerate | cruise | brake


def test_collocation_legendre_and_search_guess():
    ref = plan(P, 0.0, math.pi, 0.0, 0.0)
    a = solve_min_time(P, 0.0, math.pi, method="collocation", intervals=40, scheme="legendre")
    b = solve_min_time(P, 0.0, math.pi, method="collocation", intervals=40,
                       initial_guess="search")
    for res in (a, b):
        assert res.success, res.message
        assert 0.0 <= res.duration / ref.duration - 1.0 < 2e-3


# ---------------------------------------------------------------------- torque slew limit
def test_slew_limit_lengthens_and_tends_to_closed_form():
    ref = plan(P, 0.0, math.pi / 2)
    n = 100
    solver = MinTimeSolver("collocation", intervals=n)
    rates = [30.0, 100.0, 300.0, 1000.0, 1e4]
    durations = []
    for rate in rates:
        res = solver.solve(P, 0.0, math.pi / 2, u_rate_max=rate)
        assert res.success, res.message
        du = np.diff(res.u) / np.maximum(np.diff(res.t), 1e-300)
        assert np.max(np.abs(du)) <= rate * (1 + 1e-6) + 1e-6
        assert res.u[0] == pytest.approx(0.0, abs=1e-8)  # holding torque of r0 = 0
        assert res.u[-1] == pytest.approx(0.0, abs=1e-8)
        durations.append(res.duration)
    durations = np.array(durations)
    assert np.all(np.diff(durations) < 0), durations  # tighter limit -> longer
    # 30 N m/s needs 1 s to reach full torque from rest: far slower (observed T = 1.56 T*)
    assert durations[0] > 1.3 * ref.duration
    assert np.all(durations > ref.duration)
    # lifted: within the mesh's own resolution (each torque ramp takes >= 1 interval T/N)
    assert durations[-1] / ref.duration - 1.0 < 2.0 / n
    # and the residual shrinks with the mesh
    fine = MinTimeSolver("collocation", intervals=2 * n).solve(P, 0.0, math.pi / 2,
                                                               u_rate_max=1e4)
    assert ref.duration < fine.duration < durations[-1]


def test_slew_limit_with_nonzero_rates():
    res = solve_min_time(P, 0.0, 2.0, -1.0, 0.5, method="collocation", intervals=80,
                         u_rate_max=300.0)
    assert res.success, res.message
    assert res.u[0] == pytest.approx(P.holding_torque(-1.0), abs=1e-8)
    assert res.u[-1] == pytest.approx(P.holding_torque(0.5), abs=1e-8)
    assert res.duration > plan(P, 0.0, 2.0, -1.0, 0.5).duration


# ---------------------------------------------------------------------- failures and input
@pytest.mark.parametrize("method", ["multiphase", "collocation"])
def test_ipopt_failure_is_reported_not_raised(method):
    res = solve_min_time(P, 0.0, math.pi, method=method, ipopt_options={"max_iter": 1})
    assert res.success is False
    assert res.status == "Maximum_Iterations_Exceeded"
    assert "did not converge" in res.message
    assert isinstance(res, MinTimeResult)


def test_success_requires_small_defect():
    res = solve_min_time(P, 0.0, math.pi, defect_tol=1e-16)
    assert res.status == "Solve_Succeeded"
    assert res.success is False
    assert "defect" in res.message


@pytest.mark.parametrize("kwargs, exc", [
    ({"r3": 1.5}, UnreachableStateError),  # beyond the terminal rate 1.2878 rad/s
    ({"r0": -2.0}, UnreachableStateError),
    ({"r0": 0.9, "r_max": 0.8}, UnreachableStateError),
    ({"r_max": -1.0}, InvalidParameterError),
    ({"r_max": 0.0}, InvalidParameterError),
    ({"psi3": math.nan}, InvalidParameterError),
    ({"u_rate_max": 0.0, "method": "collocation"}, InvalidParameterError),
    ({"u_rate_max": 100.0}, InvalidParameterError),  # no slew limit in multiphase
])
def test_bad_input_raises_before_any_solve(kwargs, exc):
    kwargs = dict(kwargs)
    method = kwargs.pop("method", "multiphase")
    args = {"psi0": 0.0, "psi3": 1.0, "r0": 0.0, "r3": 0.0, "r_max": None}
    args.update(kwargs)
    u_rate_max = args.pop("u_rate_max", None)
    solver = MinTimeSolver(method, prebuild=False)
    with pytest.raises(exc):
        solver.solve(P, args["psi0"], args["psi3"], args["r0"], args["r3"], args["r_max"],
                     u_rate_max=u_rate_max)
    assert solver.build_times == {}  # nothing was built, let alone solved
    with pytest.raises(exc):
        solve_min_time(P, args["psi0"], args["psi3"], args["r0"], args["r3"], args["r_max"],
                       method=method, u_rate_max=u_rate_max)


def test_bad_solver_settings_raise():
    with pytest.raises(InvalidParameterError):
        MinTimeSolver("shooting")
    with pytest.raises(InvalidParameterError):
        MinTimeSolver("collocation", intervals=0)
    with pytest.raises(InvalidParameterError):
        MinTimeSolver("multiphase", scheme="chebyshev")
    with pytest.raises(InvalidParameterError):
        _MULTI.solve("not a model", 0.0, 1.0)
    with pytest.raises(InvalidParameterError):
        _MULTI.solve(P, 0.0, 1.0, initial_guess="magic")


# ---------------------------------------------------------------------- build once, solve many
def test_solver_resolves_without_rebuilding():
    solver = MinTimeSolver("multiphase")
    built = dict(solver.build_times)
    assert len(built) == 2 and all(t > 0 for t in built.values())
    for model, dpsi in ((P, 1.0), (PRESTERO, 2.0), (FOSSEN, -1.5), (ASYM, 3.0)):
        res = solver.solve(model, 0.0, dpsi)
        assert res.build_time_s == 0.0
        _check_against_plan(res, plan(model, 0.0, dpsi))
    assert solver.build_times == built


def test_solve_min_time_reuses_cached_solver():
    from tot_numeric import clear_cache

    clear_cache()
    first = solve_min_time(P, 0.0, 1.0, method="collocation", intervals=30)
    second = solve_min_time(P, 0.0, -2.0, 0.3, 0.0, method="collocation", intervals=30)
    assert first.build_time_s > 0.0
    assert second.build_time_s == 0.0
    assert first.success and second.success


def test_zero_move_is_trivial():
    res = solve_min_time(P, 1.0, 1.0, 0.5, 0.5)
    assert res.success and res.duration == 0.0 and res.iterations == 0


def test_result_is_read_by_attribute():
    """No pretended dict (``'success' in res`` raised AttributeError): a frozen dataclass
    read by attribute, like every result of the suite; ``dataclasses.asdict`` is the dict."""
    import dataclasses
    from collections.abc import Mapping

    res = solve_min_time(P, 0.0, math.pi / 2)
    assert not isinstance(res, Mapping)
    assert not hasattr(res, "__getitem__") and not hasattr(res, "keys")
    d = dataclasses.asdict(res)
    assert d["duration"] == res.duration and d["success"] is res.success
    assert res.solve_time_s > 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.duration = 1.0


# ---------------------------------------------------------------------- the re-integration
def test_resimulate_reproduces_closed_form():
    """The verifier itself, checked on the closed form (bang-cruise-bang with a sign change)."""
    ref = plan(P, 0.0, -3.0, 0.9, 0.0, r_max=1.0)
    durations = [ph.duration for ph in ref.phases]
    torques = [ph.u for ph in ref.phases]
    xf = resimulate(P, 0.0, 0.9, durations, torques)
    assert xf[-1] == pytest.approx([-3.0, 0.0], abs=1e-9)
    # and it detects a wrong switch time
    durations[0] += 1e-3
    durations[1] -= 1e-3
    bad = resimulate(P, 0.0, 0.9, durations, torques)
    assert np.max(np.abs(bad[-1] - [-3.0, 0.0])) > 1e-5
