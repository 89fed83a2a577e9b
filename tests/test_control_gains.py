"""tot_control: the gain bounds of eq. 44-45, checked against the true plant's s-dot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tot_closedform.errors import InvalidParameterError
from tot_closedform.model import YawModel, load_vehicle
from tot_control import (
    UncertaintyBounds,
    feasible_derating,
    paper_smc_gain,
    paper_stsmc_gains,
    perturbation_rate_bound,
    smc_gain,
    stsmc_gains,
)
from tot_control.scenarios import PAPER_MANOEUVRE, paper_bounds, paper_reference

M = YawModel.paper()
LAM = 2.0


def _sdot(alpha, a, b, d, r, rd, rdd, er, u):
    """s' of eq. 35 from the true plant's own rate equation (YawModel.f), not from (*)."""
    true = YawModel.from_coefficients(a, b, alpha, 1e9, -1e9)
    return true.f(r, u, d) - rdd + LAM * er


def _samples(ref, n, rng, bnd):
    t = rng.uniform(0.0, ref.duration, n)
    st = ref.at(t)
    alpha = M.alpha + rng.uniform(-1, 1, n) * bnd.Omega
    a = np.minimum(M.a + rng.uniform(-1, 1, n) * bnd.Delta_a, 0.0)
    b = np.minimum(M.b + rng.uniform(-1, 1, n) * bnd.Delta_b, 0.0)
    d = rng.uniform(-1, 1, n) * bnd.D
    return st, alpha, a, b, d


@pytest.mark.parametrize("eta", [0.5, 3.0])
def test_corrected_smc_gain_gives_reaching_condition_for_every_admissible_plant(eta):
    ref = paper_reference(0.4)
    bnd = paper_bounds(M)
    K = smc_gain(M, bnd, eta, ref, on_excess="ignore")
    rng = np.random.default_rng(1)
    st, alpha, a, b, d = _samples(ref, 4000, rng, bnd)
    # also the corners of the box, where the bound is attained
    worst = -math.inf
    for i in range(st.r.size):
        r, rd, rdd = float(st.r[i]), float(st.r[i]), float(st.rdot[i])
        v = -M.a * r * abs(r) - M.b * r + rdd
        for sgn in (1.0, -1.0):  # s > 0 -> u_sw = -K ; s < 0 -> +K
            u = M.alpha * v - sgn * K
            sd = _sdot(alpha[i], a[i], b[i], d[i], r, rd, rdd, 0.0, u)
            worst = max(worst, sgn * sd + eta)
    assert worst <= 1e-9  # s s' <= -eta |s|


@pytest.mark.parametrize("eta", [0.5, 3.0])
def test_corrected_smc_gain_is_tight_over_the_corners(eta):
    """Over the 16 corners of the box (alpha, a, b, d) the worst s s'/|s| is -eta to 1e-2:
    the bound is sufficient and hardly conservative."""
    import itertools

    ref = paper_reference(0.4)
    bnd = paper_bounds(M)
    K = smc_gain(M, bnd, eta, ref, on_excess="ignore")
    st = ref.at(np.linspace(0.0, ref.duration, 2001))
    v = -M.a * st.r * np.abs(st.r) - M.b * st.r + st.rdot
    worst = -math.inf
    for sa, sq, sl, sd in itertools.product((1.0, -1.0), repeat=4):
        true = YawModel.from_coefficients(M.a + sq * bnd.Delta_a, M.b + sl * bnd.Delta_b,
                                          M.alpha + sa * bnd.Omega, 1e9, -1e9)
        for sg in (1.0, -1.0):
            sdot = true.f(st.r, M.alpha * v - sg * K, sd * bnd.D) - st.rdot
            worst = max(worst, float(np.max(sg * sdot)))
    assert -eta - 1e-2 < worst <= -eta


def test_printed_eq44_gain_violates_the_reaching_condition():
    """Eq. 44 as printed (Omega = 0.2 alpha_hat) is not sufficient: find admissible plants for
    which s' > 0 although s > 0."""
    ref = paper_reference(0.4)
    bnd = paper_bounds(M)
    Kp = paper_smc_gain(bnd, 0.5, ref)
    assert Kp < smc_gain(M, bnd, 0.5, ref, on_excess="ignore") / 3.0
    st = ref.at(np.array([10.0]))  # cruise at 0.5 rad/s
    r, rdd = float(st.r[0]), float(st.rdot[0])
    v = -M.a * r * abs(r) - M.b * r + rdd
    # a light, barely damped vehicle: the controller over-compensates the damping
    sd = _sdot(M.alpha * 0.8, M.a * 0.2, M.b * 0.2, 0.0, r, r, rdd, 0.0, M.alpha * v - Kp)
    assert sd > 0.0


def test_printed_eq44_sign_cancellation_for_negative_rates():
    bnd = paper_bounds(M)
    r = np.array([-0.5])
    kp = paper_smc_gain(bnd, 0.5, (r, np.zeros(1)))
    # |Delta_a |r| r + Delta_b r + eta| nearly cancels at r = -0.5
    assert kp - bnd.D < 0.25 * bnd.Omega
    assert smc_gain(M, bnd, 0.5, (r, np.zeros(1)), on_excess="ignore") > 15.0


def test_stsmc_gains_follow_levant_condition_and_printed_eq45_uses_D():
    ref = paper_reference(0.4)
    bnd = paper_bounds(M)
    C = perturbation_rate_bound(M, bnd, ref)
    K1, K2 = stsmc_gains(M, bnd, 3.0, ref)
    gm, gM = 1 / (M.alpha + bnd.Omega), 1 / (M.alpha - bnd.Omega)
    assert gm * K2 == pytest.approx(C + 3.0)
    assert K1**2 == pytest.approx(4 * C * gM * (gm * K2 + C) / (gm**3 * (gm * K2 - C)))
    # the disturbance rate alone (20 N m/s over alpha_min) is part of C
    assert C > 20.0 / (M.alpha - bnd.Omega)
    K1p, K2p = paper_stsmc_gains(bnd, 3.0, ref, 0.055)
    assert K2p == bnd.D == 4.0
    assert K2p < 20.0 < K2  # eq. 45's K2 is below |d'| of the paper's own disturbance


def test_perturbation_rate_bound_dominates_the_rate_on_the_surface():
    """C bounds |phi'| on the sliding surface (r = r_d) for the time-varying plant of
    Simulations 2-3 and for fast constant-box plants, away from the isolated jumps (reference
    torque switches, disturbance on/off)."""
    from tot_control.plant import ParameterVariation, Plant
    from tot_control.scenarios import paper_plant

    ref = paper_reference(0.4)
    C = perturbation_rate_bound(M, paper_bounds(M), ref)
    t = np.arange(0.0, ref.duration, 1e-4)
    st = ref.at(t)
    v = st.rdot - M.a * st.r * np.abs(st.r) - M.b * st.r
    fast = Plant(M, alpha=ParameterVariation(amplitude=0.2, omega=1.0, phase=2.0),
                 a=ParameterVariation(amplitude=0.8, omega=1.0),
                 b=ParameterVariation(amplitude=0.8, omega=1.0, phase=1.0),
                 disturbance=paper_plant(M).disturbance)
    bad = np.zeros(t.size - 1, bool)
    for ts in (0.0, *ref.switch_times, 10.0, 15.0):
        bad |= np.abs(t[:-1] - ts) < 2e-3
    measured = 0.0
    for p in (paper_plant(M), fast):
        al, a, b = p.coefficients(t)
        phi = (a - M.a) * st.r * np.abs(st.r) + (b - M.b) * st.r + (M.alpha / al - 1) * v \
            + p.disturbance(t) / al
        dphi = np.diff(phi) / np.diff(t)
        measured = max(measured, float(np.max(np.abs(dphi[~bad]))))
    assert measured <= C
    assert measured > 0.4 * C  # and it is not wildly conservative


def test_feasible_derating_formula_and_cruise_feasibility():
    bnd = paper_bounds(M)
    k = feasible_derating(M, bnd, PAPER_MANOEUVRE.r_max)
    assert k == pytest.approx(0.4489, abs=1e-3)
    # the heaviest, most damped corner can hold the cruise with d at its bound
    r = PAPER_MANOEUVRE.r_max
    hold = 1.2 * M.alpha * (1.8 * abs(M.a) * r * r + 1.8 * abs(M.b) * r) + bnd.D
    assert hold < M.u_max
    assert feasible_derating(M, UncertaintyBounds(), r) == 1.0
    assert feasible_derating(M, bnd, 1.2) == 0.0


# ------------------------------------------------ gains sized for the actuator (issue 12)
FOSSEN = load_vehicle("remus100_fossen")


def test_relative_bounds_come_from_the_model_not_the_paper_vehicle():
    """The defaults scale with the model given (20 % / 80 % / 80 %) and declare no
    disturbance; the paper's D = 4 N m must be passed explicitly."""
    b = UncertaintyBounds.relative(FOSSEN)
    assert b.Omega == pytest.approx(0.2 * FOSSEN.alpha)
    assert b.Delta_a == pytest.approx(0.8 * abs(FOSSEN.a))
    assert b.Delta_b == pytest.approx(0.8 * abs(FOSSEN.b))
    assert b.D == 0.0 and b.D_rate == 0.0
    f = UncertaintyBounds.relative(FOSSEN, D_fraction=0.1)
    assert f.D == pytest.approx(0.1 * FOSSEN.u_max)
    assert paper_bounds(M).D == 4.0  # the paper's own vehicle keeps its disturbance


def _fossen_reference(k=0.5):
    from tot_closedform import plan

    return plan(FOSSEN.derated(k), 0.0, math.pi / 2)


def test_smc_gain_warns_or_raises_when_the_actuator_cannot_give_it():
    import warnings

    from tot_closedform.errors import ActuatorLimitError, ActuatorLimitWarning

    ref = _fossen_reference()
    bnd = UncertaintyBounds.relative(FOSSEN)
    with pytest.warns(ActuatorLimitWarning, match="actuator leaves only"):
        K = smc_gain(FOSSEN, bnd, 0.5, ref)
    assert K > FOSSEN.u_max  # more than the whole actuator: the silent case
    with pytest.raises(ActuatorLimitError):
        smc_gain(FOSSEN, bnd, 0.5, ref, on_excess="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert smc_gain(FOSSEN, bnd, 0.5, ref, on_excess="ignore") == K
        # a small declared uncertainty fits in the headroom the derated plan leaves: silent
        small = UncertaintyBounds.relative(FOSSEN, alpha=0.02, a=0.05, b=0.05)
        k2 = smc_gain(FOSSEN, small, 0.02, ref)
    # the headroom check is the plain arithmetic of the equivalent control along the plan
    st = ref.at(np.linspace(0.0, ref.duration, 4001))
    ueq = FOSSEN.alpha * st.rdot + FOSSEN.holding_torque(st.r)
    head = float(np.min(np.minimum(FOSSEN.u_max - ueq, ueq - FOSSEN.u_min)))
    assert head == pytest.approx(0.5 * FOSSEN.u_max, rel=1e-6)
    assert k2 < head < K
    with pytest.raises(InvalidParameterError):
        smc_gain(FOSSEN, bnd, 0.5, ref, on_excess="maybe")


def test_stsmc_gains_named_and_checked_against_the_actuator():
    from tot_closedform.errors import ActuatorLimitWarning

    ref = _fossen_reference()
    with pytest.warns(ActuatorLimitWarning):
        g = stsmc_gains(FOSSEN, UncertaintyBounds.relative(FOSSEN), 1.0, ref)
    assert g.K1 == g[0] and g.K2 == g[1] and g.K2 > 0.0


def test_paper_gain_exceeds_what_the_derated_reference_leaves():
    """Simulation 2's corrected gain (24.1 N m) is more than the 18 N m the 0.4-derated
    reference leaves of the 30 N m actuator: a warning, not silence."""
    from tot_closedform.errors import ActuatorLimitWarning

    with pytest.warns(ActuatorLimitWarning):
        K = smc_gain(M, paper_bounds(M), 0.5, paper_reference(0.4))
    assert 18.0 < K < 30.0


def test_sampled_boundary_layer_removes_the_chattering_of_the_sampled_smc():
    """At 10 ms the eq. 41 layer phi = 0.02 rad/s is thinner than one sample's jump of s
    (h K / alpha_min = 0.046 rad/s): full-range chattering in the hold. The layer of
    sampled_boundary_layer stops it, and the tracking stays within Simulation 3's bound."""
    from tot_control import SMC, sampled_boundary_layer, simulate
    from tot_control.scenarios import paper_plant

    ref = paper_reference(0.4)
    bnd = paper_bounds(M)
    K = smc_gain(M, bnd, 3.0, ref, on_excess="ignore")
    h = 1e-2
    phi = sampled_boundary_layer(M, bnd, K, h)
    assert phi == pytest.approx(1.5 * h * K / (M.alpha - bnd.Omega))
    runs = {p: simulate(paper_plant(M), SMC(M, 2.0, K, phi=p), ref, 25.0, controller_dt=h)
            for p in (0.02, phi)}
    hold = runs[phi].t > 20.0
    thin, wide = (float(np.sum(np.abs(np.diff(runs[p].u_cmd[hold])))) / 5.0 for p in (0.02, phi))
    assert thin > 1e3  # N m/s: a flip of the full range every sample or so
    assert wide < 1.0
    assert runs[phi].metrics.max_abs_s < 0.055
