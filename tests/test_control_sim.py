"""tot_control: the paper's claims for Simulations 1-3 (Section 5), and what fails honestly.

No assertion here reads the applied torque's bounds (the simulator clips it itself): what is
asserted is the controller's own command before clipping (``u_cmd``, ``peak_abs_u_cmd``,
``time_in_saturation``) or a physical result (heading error, sliding variable, arrival)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_closedform.model import YawModel
from tot_control import SMC, STSMC, Plant, corner_plants, paper_simulation, simulate
from tot_control.scenarios import (
    PAPER_DERATING,
    PAPER_MANOEUVRE,
    derating_sweep,
    paper_reference,
)

M = YawModel.paper()
CORNERS = corner_plants(M)


@pytest.fixture(scope="module")
def sims():
    return {n: paper_simulation(n) for n in (1, 2, 3)}


def _commands_within_actuator(res) -> bool:
    """The controller's own command (before the simulator's clipping) stays inside the
    actuator's range at every sample, so nothing was clipped."""
    return bool(np.all(res.u_cmd <= M.u_max) and np.all(res.u_cmd >= M.u_min)
                and res.metrics.time_in_saturation == 0.0)


# ------------------------------------------------------------------ Simulation 1
def test_sim1_heading_error_below_1e3_with_full_torque_reference(sims):
    res = sims[1]
    assert res.metrics.max_heading_error <= 1e-3
    # the reference uses the whole torque range (paper Fig. 4a) ...
    assert np.max(res.u_ref) == pytest.approx(M.u_max)
    assert np.min(res.u_ref) == pytest.approx(M.u_min)
    # ... so the sign SMC asks u_ref +- K beyond it (K = alpha eta = 6.6 N m) and is clipped
    # on the bang arcs: the heading error above is what the clipped loop achieves
    K = res.info["K"]
    assert K == pytest.approx(M.alpha * 0.5)
    assert res.metrics.peak_abs_u_cmd == pytest.approx(M.u_max + K, rel=1e-2)
    assert 0.1 < res.metrics.time_in_saturation < res.metrics.reference_duration


def test_sim1_arrival_near_the_minimum_time_and_target_held(sims):
    res = sims[1]
    T = res.metrics.reference_duration
    assert T == pytest.approx(paper_reference(1.0).duration)
    assert T - 0.2 < res.metrics.arrival_time <= T + 0.05
    after = res.t > T + 0.5
    assert np.max(np.abs(res.psi[after] - PAPER_MANOEUVRE.psi3)) < 1e-3
    assert np.max(np.abs(res.r[after])) < 1e-2


@pytest.mark.parametrize("cls", ["smc", "stsmc"])
def test_exact_model_without_disturbance_tracks_the_reference(cls):
    """Independent of the paper's numbers: exact model, derated reference, both controllers."""
    ref = paper_reference(PAPER_DERATING)
    c = SMC(M, 2.0, 5.0) if cls == "smc" else STSMC(M, 2.0, 20.0, 10.0)
    res = simulate(Plant.exact(M), c, ref, 22.0)
    assert res.metrics.max_heading_error < 2e-4
    assert np.max(np.abs(res.r - res.r_d)) < 5e-3
    # the derated reference leaves room: the controller's own command is never clipped
    assert _commands_within_actuator(res)


# ------------------------------------------------------------------ Simulation 2
def test_sim2_max_s_below_006(sims):
    res = sims[2]
    assert res.metrics.max_abs_s < 0.06
    assert res.metrics.max_abs_s_window < 0.06
    assert res.info["eta"] == 0.5 and res.info["controller"] == "SMC-sign"
    assert np.any(res.d != 0.0)
    # the corrected gain (24 N m) exceeds the 18 N m the derated reference leaves: the sign
    # SMC asks u_ref + K = 36 N m and the simulator clips it; the claim holds despite it
    head = res.info["actuator_headroom"]
    assert head["demand"] > head["headroom"] == pytest.approx(M.u_max * (1 - 0.4))
    assert res.metrics.peak_abs_u_cmd > M.u_max
    assert res.metrics.time_in_saturation > 1.0


@pytest.mark.parametrize("corner", sorted(CORNERS))
def test_sim2_claim_holds_on_every_constant_corner(corner):
    res = paper_simulation(2, plant=CORNERS[corner])
    assert res.metrics.max_abs_s < 0.06
    assert res.metrics.max_heading_error < 0.06 / 2.0  # |e_psi| <= max|s| / lambda


# ------------------------------------------------------------------ Simulation 3
def test_sim3_max_s_below_0055(sims):
    res = sims[3]
    assert res.metrics.max_abs_s < 0.055
    assert res.info["controller"] == "ST-SMC" and res.info["eta"] == 3.0
    # the super-twisting law's own command stays inside the actuator (nothing clipped)
    assert _commands_within_actuator(res)


def test_sim3_chattering_10x_below_smc_sign_under_identical_conditions(sims):
    st = sims[3]
    smc = paper_simulation(3, controller="smc")
    assert smc.info["eta"] == st.info["eta"] and smc.info["derating"] == st.info["derating"]
    assert smc.metrics.chattering_index >= 10.0 * st.metrics.chattering_index
    # the sign SMC tracks too (the comparison is not against a failing controller)
    assert smc.metrics.max_abs_s < 0.06


@pytest.mark.parametrize("corner", sorted(CORNERS))
def test_sim3_claims_on_every_constant_corner(corner):
    st = paper_simulation(3, plant=CORNERS[corner])
    smc = paper_simulation(3, controller="smc", plant=CORNERS[corner])
    assert st.metrics.max_abs_s < 0.055
    assert smc.metrics.chattering_index >= 10.0 * st.metrics.chattering_index
    assert _commands_within_actuator(st)


def test_controller_sample_rate_changes_chattering_not_the_claims():
    """At 100 Hz the sampled sign SMC chatters with a larger |s| (zero-order hold)."""
    slow = paper_simulation(2, controller_dt=1e-2)
    fast = paper_simulation(2)
    assert slow.metrics.max_abs_s > 3.0 * fast.metrics.max_abs_s
    blocks = slow.u[:-1].reshape(-1, 10)
    assert np.all(blocks == blocks[:, :1])
    assert slow.metrics.max_abs_s < 0.1


# ------------------------------------------------------------------ honest failures
def test_without_derating_the_claim_fails_under_uncertainty():
    """A full-torque reference (k = 1) leaves no headroom: the heavy corners cannot follow the
    acceleration arc, the torque saturates and |s| exceeds the paper's 0.06."""
    res = paper_simulation(2, derating=1.0, plant=CORNERS["alpha+ a+ b+"])
    assert res.metrics.max_abs_s > 0.06
    assert res.metrics.time_in_saturation > 0.2


def test_derating_needed_for_the_claim_is_between_0_7_and_0_75():
    sw = derating_sweep([0.6, 0.7, 0.75], "smc", 2)
    assert sw[0.6] < 0.01  # the sliding mode is kept
    assert sw[0.7] < 0.06 < sw[0.75]


def test_gains_as_printed_lose_the_sliding_mode():
    """Eq. 44 as printed (K = 7 N m instead of 24 N m) does not meet the claim."""
    res = paper_simulation(2, gains="paper")
    assert res.info["K"] < 8.0
    assert res.metrics.max_abs_s > 0.06


# ------------------------------------------------------------------ PID baseline (no claim)
@pytest.mark.parametrize("kind", ["pid", "pid-ff", "smc-sat"])
def test_baselines_run_and_report(kind):
    res = paper_simulation(2, controller=kind)
    m = res.metrics
    assert all(math.isfinite(v) for k, v in m.to_dict().items() if k != "max_abs_s_window")
    assert _commands_within_actuator(res)
    assert m.chattering_index < 100.0  # continuous control laws


# ------------------------------------------------ where the chattering claim stops
def test_chattering_ratio_depends_on_the_sample_rate_with_the_explicit_law():
    """The sign SMC's total variation grows like 1/T_s (a full-range flip per sample), the
    forward-Euler super-twisting's stays near K1^2/alpha: the 10x claim holds down to 500 Hz
    and fails at 100 Hz with the same (continuous-time) gains."""
    def ratio(cdt):
        a = paper_simulation(3, controller="smc", controller_dt=cdt).metrics.chattering_index
        b = paper_simulation(3, controller_dt=cdt,
                             discretization="explicit").metrics.chattering_index
        return a / b, b

    r2, st2 = ratio(2e-3)
    r10, st10 = ratio(1e-2)
    assert r2 >= 10.0
    assert r10 < 3.0
    assert st10 == pytest.approx(st2, rel=0.2)


@pytest.mark.parametrize("cdt", [1e-2, 2e-2])
def test_implicit_super_twisting_has_no_limit_cycle_at_slow_sampling(cdt):
    """The forward-Euler ST-SMC holds a limit cycle of (nearly) the full torque range in the
    hold at 20 ms (the flip every sample of issue 12); the implicit law, same gains, holds the
    target with a command that hardly moves, and keeps Simulation 3's claim."""
    ex = paper_simulation(3, controller_dt=cdt, discretization="explicit")
    im = paper_simulation(3, controller_dt=cdt)
    hold = ex.t > 20.0  # after the manoeuvre (ends 19.5 s) and the disturbance window

    def tv(res):  # total variation of the command per second, 20-25 s (N m/s)
        return float(np.sum(np.abs(np.diff(res.u_cmd[hold]))) / 5.0)

    assert np.ptp(ex.u_cmd[hold]) > 0.45 * (M.u_max - M.u_min)
    assert tv(ex) > 1e3 and ex.metrics.hold_command_variation > 1e3
    assert np.ptp(im.u_cmd[hold]) < 0.1  # N m
    assert tv(im) < 0.1
    assert im.metrics.max_abs_s < 0.055
    assert _commands_within_actuator(im)


def test_measurement_noise_erodes_the_chattering_advantage():
    """With 1 mrad / 5 mrad/s noise at 1 kHz the sqrt|s| term turns the noise into torque
    activity: ST-SMC is then only ~2x smoother than SMC-sign (documented, not a claim)."""
    from tot_control.scenarios import PAPER_NOISE

    st = paper_simulation(3, noise=PAPER_NOISE)
    smc = paper_simulation(3, controller="smc", noise=PAPER_NOISE)
    assert st.metrics.max_abs_s < 0.055 and smc.metrics.max_abs_s < 0.06
    assert smc.metrics.chattering_index / st.metrics.chattering_index < 5.0
    # the noise, through K1 sqrt|s| and alpha lambda e_r, drives the ST-SMC's own command
    # beyond the actuator now and then (without noise it never is: test above)
    assert st.metrics.peak_abs_u_cmd > M.u_max
    assert 0.0 < st.metrics.time_in_saturation < 0.1 * PAPER_MANOEUVRE.t_end


def test_negative_turn_with_delayed_start():
    """A clockwise turn that starts 2 s into the run: held initial state before, target after."""
    from tot_closedform import plan

    ref = plan(M.derated(0.5), 1.0, 1.0 - math.pi, r_max=0.6)
    c = STSMC(M, 2.0, 20.0, 10.0)
    res = simulate(Plant.exact(M), c, ref, ref.duration + 5.0, t_ref_start=2.0)
    before = res.t < 2.0
    assert np.all(res.psi_d[before] == 1.0) and np.max(np.abs(res.psi[before] - 1.0)) < 1e-9
    assert np.min(res.r) < -0.59
    assert res.metrics.max_heading_error < 2e-4
    assert abs(res.psi[-1] - (1.0 - math.pi)) < 1e-4
    assert ref.duration - 0.3 < res.metrics.arrival_time < ref.duration + 0.05


def test_any_manoeuvre_trajectory_is_a_reference():
    """The paper's construction (PaperTrajectory, with the trajectory interface of
    docs/api.md) is tracked like plan()'s result: the two references describe the same
    motion (corrected equations, the same cruise rate), so the closed loops agree."""
    import tot_closedform.paper as P
    from tot_closedform import plan

    m = M.derated(0.5)
    ref_p = P.paper_trajectory(m, 0.0, 3.0, r1=0.5)
    ref_c = plan(m, 0.0, 3.0, r_max=0.5)
    assert ref_p.duration == pytest.approx(ref_c.duration, rel=1e-9)
    c = SMC(M, 2.0, 5.0)
    a = simulate(Plant.exact(M), c, ref_p, ref_c.duration + 2.0)
    b = simulate(Plant.exact(M), c, ref_c, ref_c.duration + 2.0)
    assert np.max(np.abs(a.psi_d - b.psi_d)) < 1e-9
    assert np.max(np.abs(a.psi - b.psi)) < 1e-8
    assert abs(a.psi[-1] - 3.0) < 1e-4
