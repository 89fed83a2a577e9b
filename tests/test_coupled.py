"""Acceptance tests of tot_numeric.coupled: the minimum-time turn of the coupled vehicle.

References, each independent of the solver's own numbers:
- the refined turn re-integrated here with scipy DOP853 (rtol 1e-12) of the equations written
  in ``test_vehicle_reference`` (its rudder rebuilt from the phase kinds alone);
- collocation at increasing N (never shorter than the refined ``T*``, converging to it);
- Pontryagin's conditions: costates integrated backwards here (DOP853) with the Jacobians of
  the dynamics from CasADi, the multipliers from the switching conditions; the switching
  function must change sign at each switch and nowhere else, and ``H = 0``;
- ``T*`` from different discoveries and from a warm start agree to 1e-8 relative.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from test_vehicle_reference import dop853, phase_rudder, reference_rhs, rudder_of_phases

import tot_numeric.coupled as coupled
from tot_closedform.errors import InvalidParameterError
from tot_numeric import CoupledTurnResult, ManoeuvreResult, solve_min_time_turn
from tot_vehicle import Vehicle
from tot_vehicle.dynamics import coefficients_from_vector, derivatives

REMUS = Vehicle.preset("remus100_prestero")
NPS = Vehicle.preset("npsauv_healey")
DEG = math.pi / 180.0


def _target_errors(res: CoupledTurnResult, final: np.ndarray, rudder_state: bool) -> dict:
    out = {"psi": abs(final[3] - res.psi3) / abs(res.psi3 - res.psi0),
           "r": abs(final[2]) / np.max(np.abs(res.r))}
    if res.terminal == "straight":
        out["v"] = abs(final[1]) / np.max(np.abs(res.v))
        if rudder_state:
            out["delta"] = abs(final[6]) / res.vehicle.delta_max
    return out


def _reference_final(res: CoupledTurnResult) -> np.ndarray:
    """DOP853 of the reference equations, phase by phase, with the rudder rebuilt from the
    phase kinds (an explicit function of time, not the library's actuator model)."""
    veh = res.vehicle
    R, T = veh.delta_rate_max, veh.T_delta
    y = np.array([veh.U0, 0, 0, res.psi0, 0, 0], dtype=float)
    for p in res.phases:
        if p.duration <= 0:
            continue
        sol = dop853(reference_rhs(veh, lambda t, p=p: phase_rudder(p, t, R, T)), y,
                     p.t_start, p.t_end)
        y = sol.y[:, -1]
    last = res.phases[-1]
    return np.append(y, phase_rudder(last, last.t_end, R, T))


# ----------------------------------------------------------------------------- basics
@pytest.mark.parametrize("veh,deg,terminal", [
    (REMUS, 45, "straight"), (REMUS, 90, "heading"), (REMUS, -120, "straight"),
    (NPS, 90, "straight"), (NPS, 30, "heading")],
    ids=["remus-45-straight", "remus-90-heading", "remus-neg120-straight", "nps-90-straight",
         "nps-30-heading"])
def test_refined_turn_meets_target_in_independent_integration(veh, deg, terminal):
    res = solve_min_time_turn(veh, deg * DEG, terminal=terminal)
    assert isinstance(res, ManoeuvreResult) and res.success, res.message
    assert res.defect <= res.defect_tol <= 1e-7
    # the interface: phases stored exactly, switches relative to the start, at() vectorised
    assert res.duration == pytest.approx(sum(p.duration for p in res.phases), rel=1e-15)
    assert res.switch_times == tuple(p.t_start for p in res.phases[1:])
    assert all(0 < s < res.duration for s in res.switch_times)
    assert res.phases[0].t_start == 0.0
    st = res.at(np.array([0.0, 0.5 * res.duration, res.duration]))
    assert st.psi.shape == (3,) and st.psi[0] == res.psi0
    # the rudder alternates between its bounds: no switch to the same value
    cmds = [p.command for p in res.phases]
    assert all(abs(c) == veh.delta_max for c in cmds)
    assert all(a != b for a, b in zip(cmds, cmds[1:], strict=False))
    final = _reference_final(res)
    errs = _target_errors(res, final, False)
    assert max(errs.values()) < 1e-7, errs
    # the result's trajectory agrees with the reference along the way
    mid = res.phases[0].t_end * 0.7
    rud = rudder_of_phases(res.phases)
    sol = dop853(reference_rhs(veh, lambda t: rud(t)), [veh.U0, 0, 0, 0, 0, 0], 0.0, mid)
    np.testing.assert_allclose(res.at(mid).r, sol.y[2, -1], atol=1e-9)
    np.testing.assert_allclose(res.state_at(mid).y, sol.y[5, -1], atol=1e-7)


def test_structure_is_not_the_one_switch_profile():
    """Ending on a straight course is not the paper's bang-bang with one switch."""
    res = solve_min_time_turn(REMUS, 90 * DEG, terminal="straight")
    assert res.success and len(res.structure) == 3 and len(res.switch_times) == 2
    head = solve_min_time_turn(REMUS, 90 * DEG, terminal="heading")
    assert head.success and len(head.structure) == 2
    assert head.duration < res.duration  # fewer conditions, shorter


# ----------------------------------------------------------------------------- collocation
@pytest.mark.parametrize("veh,deg,terminal", [(REMUS, 60, "straight"), (NPS, 90, "heading")],
                         ids=["remus-60-straight", "nps-90-heading"])
def test_collocation_never_shorter_and_converging(veh, deg, terminal):
    ref = solve_min_time_turn(veh, deg * DEG, terminal=terminal)
    assert ref.success, ref.message
    Ts = []
    for N in (12, 24, 48, 96):
        c = solve_min_time_turn(veh, deg * DEG, terminal=terminal, refine=False, intervals=N)
        assert c.info["collocation"]["status"] == "Solve_Succeeded"
        Ts.append(c.duration)
    gaps = np.array(Ts) - ref.duration
    assert np.all(gaps >= 0.0), gaps  # collocation is never shorter than the refined T*
    assert np.all(np.diff(gaps) < 0.0), gaps  # and converges to it
    assert gaps[-1] < 2e-3 * ref.duration
    assert gaps[-1] < 0.25 * gaps[0]


# ----------------------------------------------------------------------------- Pontryagin
def _casadi_fg(veh: Vehicle, lag: float | None):
    """Right-hand side, its state Jacobian and its control derivative (CasADi AD)."""
    nz = 5 if lag else 4
    z = ca.SX.sym("z", nz)
    c = ca.SX.sym("c")
    cf = coefficients_from_vector(ca.DM(veh.parameter_vector()))
    d = z[4] if lag else c
    f4 = ca.vertcat(*derivatives(z[0], z[1], z[2], z[3], d, cf)[:4])
    f = ca.vertcat(f4, (c - z[4]) / lag) if lag else f4
    return ca.Function("fg", [z, c], [f, ca.jacobian(f, z), ca.jacobian(f, c)])


def _pontryagin(res: CoupledTurnResult, lag: float | None = None):
    """Costates by backward integration of the adjoint equations; returns (times, sigma,
    H, phase index of each time)."""
    veh = res.vehicle
    F = _casadi_fg(veh, lag)
    nz = 5 if lag else 4

    def f_of(zv, cmd):
        f, A, g = F(zv, cmd)
        return np.asarray(f).ravel(), np.asarray(A), np.asarray(g).ravel()

    # forward state, phase by phase (DOP853 of the CasADi rhs)
    z = np.array([veh.U0, 0.0, 0.0, res.psi0] + ([0.0] if lag else []))
    sols = []
    for p in res.phases:
        sol = dop853(lambda t, y, c=p.command: f_of(y, c)[0], z, p.t_start, p.t_end)
        sols.append(sol)
        z = sol.y[:, -1]
    rows = [3, 2] + ([1] if res.terminal == "straight" else [])
    if lag and res.terminal == "straight":
        rows.append(4)
    nc = len(rows)
    Lam = np.zeros((nz, nc))
    for i, j in enumerate(rows):
        Lam[j, i] = 1.0
    # backward adjoint for each multiplier direction: lambda' = -A^T lambda
    back = []
    for p, sol in zip(reversed(res.phases), reversed(sols), strict=True):
        def adj(t, y, p=p, sol=sol):
            _, A, _ = f_of(sol.sol(t), p.command)
            return (-A.T @ y.reshape(nz, nc)).ravel()
        bs = dop853(adj, Lam.ravel(), p.t_end, p.t_start)
        back.append(bs)
        Lam = bs.y[:, -1].reshape(nz, nc)
    back.reverse()
    # multipliers: sigma = 0 at every switch, H(T) = 1 + lambda^T f = 0
    A_eq = []
    for k, p in enumerate(res.phases[:-1]):
        L = back[k].sol(p.t_end).reshape(nz, nc)
        _, _, g = f_of(sols[k].sol(p.t_end), p.command)
        A_eq.append(g @ L)
    pl = res.phases[-1]
    L = back[-1].sol(pl.t_end).reshape(nz, nc)
    f, _, _ = f_of(sols[-1].sol(pl.t_end), pl.command)
    A_eq.append(f @ L)
    rhs = np.zeros(len(A_eq))
    rhs[-1] = -1.0
    nu = np.linalg.lstsq(np.vstack(A_eq), rhs, rcond=None)[0]
    ts, sig, H, idx = [], [], [], []
    for k, p in enumerate(res.phases):
        for t in np.linspace(p.t_start, p.t_end, 161)[1:-1]:
            lam = back[k].sol(t).reshape(nz, nc) @ nu
            f, _, g = f_of(sols[k].sol(t), p.command)
            ts.append(t)
            sig.append(float(g @ lam))
            H.append(1.0 + float(f @ lam))
            idx.append(k)
    return np.array(ts), np.array(sig), np.array(H), np.array(idx), nu


@pytest.mark.parametrize("veh,deg,terminal,lag", [
    (REMUS, 45, "straight", None), (REMUS, 150, "straight", None), (REMUS, 90, "heading", None),
    (NPS, 60, "straight", None), (REMUS, 45, "straight", 0.2), (REMUS, 60, "heading", 0.2)],
    ids=["remus-45-straight", "remus-150-straight", "remus-90-heading", "nps-60-straight",
         "remus-45-straight-lag", "remus-60-heading-lag"])
def test_pontryagin_switching_function(veh, deg, terminal, lag):
    res = solve_min_time_turn(veh, deg * DEG, terminal=terminal, T_delta=lag)
    assert res.success, res.message
    t, sig, H, idx, _ = _pontryagin(res, lag)
    scale = np.max(np.abs(sig))
    for k, p in enumerate(res.phases):
        s = sig[idx == k] * math.copysign(1.0, p.command)
        # H is minimised by the phase's control: sigma * control < 0 strictly inside it,
        # so sigma changes sign at each switch (the commands alternate) and nowhere else
        assert np.all(s < -1e-9 * scale), (k, p.kind, s.max() / scale)
    assert np.max(np.abs(H)) < 1e-6
    # the library's own check agrees
    assert res.info["pmp"]["ok"]


# ----------------------------------------------------------------------------- reproducible
@pytest.mark.parametrize("terminal", ["straight", "heading"])
def test_T_star_reproducible_across_initial_guesses(terminal):
    psi3 = 75 * DEG
    runs = [solve_min_time_turn(REMUS, psi3, terminal=terminal, intervals=N)
            for N in (24, 40, 56)]
    other = solve_min_time_turn(REMUS, 40 * DEG, terminal=terminal)
    warm = solve_min_time_turn(REMUS, psi3, terminal=terminal, guess=other)
    assert "collocation" not in warm.info or warm.info["refine"]["warm_start"]
    Ts = np.array([r.duration for r in runs + [warm]])
    assert all(r.success for r in runs + [warm])
    assert np.max(np.abs(Ts - Ts[0])) / Ts[0] < 1e-8, Ts
    assert math.isnan(warm.collocation_duration)  # the warm re-solve skipped the discovery


def test_resolve_with_new_initial_state():
    x0 = {"surge": 1.4, "v": 0.02, "r": 0.05}
    res = solve_min_time_turn(REMUS, 30 * DEG, x0=x0)
    assert res.success, res.message
    assert res.state_at(0.0).surge == pytest.approx(1.4)
    assert res.at(0.0).r == pytest.approx(0.05)


# ----------------------------------------------------------------------------- actuator
def test_rate_limit_makes_the_rudder_a_state_and_T_grow():
    Ts = []
    for R in (None, 40 * DEG, 10 * DEG):
        res = solve_min_time_turn(REMUS, 60 * DEG, terminal="straight", delta_rate_max=R)
        assert res.success, res.message
        Ts.append(res.duration)
        if R is None:
            continue
        kinds = {k[:-1] for k in res.structure}
        assert kinds <= {"ramp", "bang"} and "ramp" in kinds
        assert np.all(np.abs(res.delta) <= REMUS.delta_max * (1 + 1e-9))
        dt = np.diff(res.t)
        rate = np.diff(res.delta)[dt > 1e-9] / dt[dt > 1e-9]
        assert np.all(np.abs(rate) <= R * (1 + 1e-6))
        final = _reference_final(res)
        errs = _target_errors(res, final, True)
        assert max(errs.values()) < 1e-6, errs
        assert res.phases[-1].delta_end == pytest.approx(0.0, abs=1e-9)  # straight: rudder 0
    assert all(a < b for a, b in zip(Ts, Ts[1:], strict=False)), Ts


def test_fin_lag_structure_and_growth():
    base = solve_min_time_turn(REMUS, 60 * DEG, terminal="straight")
    lag = solve_min_time_turn(REMUS, 60 * DEG, terminal="straight", T_delta=0.3)
    assert lag.success, lag.message
    assert {k[:-1] for k in lag.structure} == {"lag"}
    assert lag.duration > base.duration
    final = _reference_final(lag)
    errs = _target_errors(lag, final, True)
    assert max(errs.values()) < 1e-6, errs


# ----------------------------------------------------------------------------- bad input
def test_bad_input_raises_before_any_nlp():
    coupled.clear_coupled_cache()
    with pytest.raises(InvalidParameterError, match="psi3"):
        solve_min_time_turn(REMUS, float("nan"))
    with pytest.raises(InvalidParameterError, match="terminal"):
        solve_min_time_turn(REMUS, 1.0, terminal="stop")
    with pytest.raises(InvalidParameterError, match="delta_rate_max"):
        solve_min_time_turn(REMUS, 1.0, delta_rate_max=0.0)
    with pytest.raises(InvalidParameterError, match="x0.surge"):
        solve_min_time_turn(REMUS, 1.0, x0=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(InvalidParameterError, match="psi3"):
        solve_min_time_turn(REMUS, 10.0)  # more than a full turn
    with pytest.raises(InvalidParameterError, match="vehicle"):
        solve_min_time_turn("remus", 1.0)
    with pytest.raises(InvalidParameterError, match="delta_max"):
        REMUS.replace(delta_max=-0.1)
    with pytest.raises(InvalidParameterError, match="N_rr"):
        REMUS.replace(N_rr=10.0)
    # a rudder too weak to stop the unstable vehicle's own turn: r = 0 is unreachable; a
    # valid vehicle, so a failed result (issue 18), decided before any NLP
    weak = REMUS.replace(N_uud=-0.3, Y_uud=0.5)
    res = solve_min_time_turn(weak, 1.0)
    assert not res.success and res.status == "Unreachable_Target", res.message
    assert "cannot stop" in res.message and math.isnan(res.duration) and res.phases == ()
    assert not any(isinstance(k, tuple) and k[0] in ("coll", "refine")
                   for k in coupled.dynamics.CACHE)


def test_ipopt_failure_is_reported_not_raised():
    res = solve_min_time_turn(REMUS, 60 * DEG, ipopt_options={"max_iter": 2})
    assert not res.success
    assert "Maximum_Iterations_Exceeded" in res.message
    assert res.status == "Maximum_Iterations_Exceeded"


def test_a_turn_below_the_tolerance_floor_is_an_honest_failure():
    """A 1e-7 rad turn ending on the heading: the absolute CVODES tolerance (1e-12) and the
    collocation's smoothing of |.| set a floor, so the re-integration defect stays above
    1e-7 of the turn. Not a success, and the best candidate is returned with its trajectory
    for inspection; its re-integration here (DOP853) misses as the message says."""
    res = solve_min_time_turn(REMUS, 1e-7, terminal="heading")
    assert not res.success
    assert "NOT verified" in res.message and "N = 40" in res.message
    assert res.phases and math.isfinite(res.duration) and res.duration > 0.0
    assert res.defect > res.defect_tol
    err = _target_errors(res, _reference_final(res), rudder_state=False)
    assert max(err.values()) > 1e-7  # the candidate really misses at the turn's scale
    # a 1e-3 rad (0.06 deg) turn is above the floor and verified
    ok = solve_min_time_turn(REMUS, 1e-3)
    assert ok.success, ok.message
    assert max(_target_errors(ok, _reference_final(ok), rudder_state=False).values()) < 1e-7


# ------------------------------------------------- found by trying the solver as a user would
@pytest.mark.parametrize("R", [1e6, 10.0, 1.5], ids=["1e6rad/s", "10rad/s", "1.5rad/s"])
def test_a_rudder_faster_than_the_mesh_is_refined(R):
    """A rate limit whose ramps (2 delta_max/R) are shorter than a collocation interval: the
    discovery sees holds meeting without ramps (or a ramp running past a bound); the ramps are
    completed. T* lies between the unlimited optimum and it plus the ramp times, and the
    rudder schedule lands in the reference integration."""
    free = solve_min_time_turn(REMUS, 60 * DEG)
    res = solve_min_time_turn(REMUS, 60 * DEG, delta_rate_max=R)
    assert res.success, res.message
    assert {k[:-1] for k in res.structure} == {"ramp", "bang"}
    ramps = 4 * REMUS.delta_max / R  # first and last half-ramps, two full reversals
    assert free.duration < res.duration <= free.duration + 2.0 * ramps
    assert max(_target_errors(res, _reference_final(res), True).values()) < 1e-6
    assert math.isclose(sum(p.duration for p in res.phases), res.duration, rel_tol=1e-12)


@pytest.mark.parametrize("terminal", ["straight", "heading"])
def test_return_to_the_start_heading_from_a_turning_start(terminal):
    """psi3 = psi0 while turning at 0.1 rad/s: the heading change is 0, so the heading miss
    is judged against the excursion; the reference integration lands on it to 1e-9 rad."""
    res = solve_min_time_turn(REMUS, 0.0, x0=[REMUS.U0, 0.0, 0.1, 0.0], terminal=terminal)
    assert res.success, res.message
    veh = res.vehicle
    y = np.array([veh.U0, 0.0, 0.1, 0.0, 0.0, 0.0])
    for p in res.phases:
        y = dop853(reference_rhs(veh, lambda t, p=p: phase_rudder(p, t, None, None)), y,
                   p.t_start, p.t_end).y[:, -1]
    assert abs(y[3]) < 1e-9 and abs(y[2]) < 1e-9
    if terminal == "straight":
        assert abs(y[1]) < 1e-9
    assert float(np.max(np.abs(res.psi))) > 0.01  # it overshoots and comes back


def test_failed_results_describe_nothing_they_do_not_have(monkeypatch):
    """An unread structure (interior controls on more than two intervals: forced here, the
    discovery of a 1 ms fin lag now reads) is a failure with no trajectory, no phases and no
    duration (the collocation's T is kept apart); a lag below T_DELTA_MIN is refused before
    any NLP; bad Ipopt options too."""
    import tot_numeric.coupled.solve as solve_module

    monkeypatch.setattr(solve_module, "classify",
                        lambda *a, **k: ([], "interior on 5 consecutive intervals (forced)"))
    res = solve_min_time_turn(REMUS, 60 * DEG)
    assert not res.success and res.status == "Structure_Not_Read"
    assert res.phases == () and res.switch_times == () and res.structure == ()
    assert math.isnan(res.duration) and res.simulation is None
    assert "N = 40" in res.message and math.isfinite(res.collocation_duration)
    with pytest.raises(InvalidParameterError, match="has none"):
        res.at(1.0)
    monkeypatch.undo()
    coupled.clear_coupled_cache()
    with pytest.raises(InvalidParameterError, match="T_delta"):
        solve_min_time_turn(REMUS, 1.0, T_delta=1e-6)
    with pytest.raises(InvalidParameterError, match="nonsense_opt"):
        solve_min_time_turn(REMUS, 1.0, ipopt_options={"nonsense_opt": 1})
    with pytest.raises(InvalidParameterError, match="max_iter"):
        solve_min_time_turn(REMUS, 1.0, ipopt_options={"max_iter": "x"})
    with pytest.raises(InvalidParameterError, match="max_wall_time"):
        solve_min_time_turn(REMUS, 1.0, max_wall_time=0.0)
    assert not any(isinstance(k, tuple) and k[0] in ("coll", "refine")
                   for k in coupled.dynamics.CACHE)


def test_rate_limited_turn_keeps_the_shortest_verified_candidate():
    """REMUS 180 deg at 30 deg/s: the structure as discovered refines to a verified but
    longer turn (16.014 s) than the one with its ramps completed (15.901 s). Only the
    collocation bound checks a rate-limited optimum, so every candidate is refined and the
    shortest kept; a collocation at 160 intervals is not shorter and is within 0.5 %."""
    R = 30 * DEG
    res = solve_min_time_turn(REMUS, 180 * DEG, delta_rate_max=R)
    assert res.success, res.message
    times = [float(c.rsplit("T* = ", 1)[1].split()[0]) for c in res.info["candidates_verified"]]
    assert res.duration == pytest.approx(min(times), rel=1e-12) and max(times) > res.duration
    # (the collocation's own T, an independent number: its piecewise-linear rudder replayed
    # through a mean per interval is not verified at 1e-2, and need not be for a bound)
    fine = solve_min_time_turn(REMUS, 180 * DEG, delta_rate_max=R, intervals=160, refine=False)
    assert res.duration <= fine.collocation_duration < 1.005 * res.duration
    assert max(_target_errors(res, _reference_final(res), True).values()) < 1e-6
