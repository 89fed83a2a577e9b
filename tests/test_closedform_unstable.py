"""Vehicles with anti-damping ``b > 0`` (unstable in straight running; ``docs/model.md``,
"Anti-damping"): the model's admission rule, the terminal rate, the arcs through the slow
braking rates near ``b/(2|a|)`` against quadrature down to the supported brake margin, the
reference integration of a cruise on an unstable equilibrium, and plans on a REMUS-like rudder
model (``a = -4.5``, ``b = +0.8``, ``alpha = 1``, rudder +-0.26 rad) against DOP853."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from conftest import integrate_phases
from scipy.integrate import quad

from tot_closedform import (
    InvalidFileError,
    InvalidParameterError,
    OutOfRangeError,
    YawModel,
    arcs,
    plan,
    plan_many,
    terminal_rate,
)
from tot_closedform.model import BRAKE_MARGIN_MIN
from tot_closedform.verify import final_miss, holds_unstable_rate

REMUS = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.26, -0.26, name="REMUS-like b > 0")


# ---------------------------------------------------------------------------- the model class
def test_anti_damping_within_the_bound_is_a_model():
    assert REMUS.b == 0.8 and REMUS.a == -4.5
    hydro = YawModel(Iz=3.45, N_rdot=-4.88, N_r=0.8 * 8.33, N_rr=-4.5 * 8.33, u_max=0.26 * 8.33,
                     u_min=-0.26 * 8.33)
    assert hydro.b == pytest.approx(0.8, rel=1e-15)
    assert hydro.terminal_rate_max == pytest.approx(REMUS.terminal_rate_max, rel=1e-14)
    # the bound itself: b^2/(4|a|) just below the weaker brake is a model, at it is not
    c = 0.05
    b_max = 2.0 * math.sqrt(4.5 * c)
    YawModel.from_coefficients(-4.5, b_max * (1 - 1e-6), 1.0, 1.0, -c)
    with pytest.raises(InvalidParameterError):
        YawModel.from_coefficients(-4.5, b_max, 1.0, 1.0, -c)


@pytest.mark.parametrize("u_max,u_min", [(0.03, -0.26), (0.26, -0.03)])
def test_a_brake_that_cannot_stop_every_rate_is_rejected(u_max, u_min):
    """b = 0.8, a = -4.5: b^2/(4|a|) = 0.0356 rad/s^2 > 0.03: the weak torque cannot brake
    the rates near b/(2|a|) = 0.089 rad/s. The message names b, its value, b^2/(4|a|) and the
    torque it must stay below."""
    with pytest.raises(InvalidParameterError) as exc:
        YawModel.from_coefficients(-4.5, 0.8, 1.0, u_max, u_min)
    e = exc.value
    assert e.name == "b" and e.value == 0.8
    msg = str(e)
    assert "b^2/(4|a|)" in msg and "0.0355556" in msg and "0.03 rad/s^2" in msg
    assert "0.734847" in msg  # the largest admissible b, 2 sqrt(|a| min(c_max, -c_min))
    with pytest.raises(InvalidParameterError) as exc:  # the hydrodynamic form names it too
        YawModel(Iz=1.0, N_rdot=0.0, N_r=0.8, N_rr=-4.5, u_max=u_max, u_min=u_min)
    assert exc.value.name == "b = N_r/alpha" and "b^2/(4|a|)" in str(exc.value)


def test_anti_damping_without_quadratic_damping_is_rejected():
    with pytest.raises(InvalidParameterError, match="a = 0") as exc:
        YawModel.from_coefficients(0.0, 0.1, 1.0, 1.0, -1.0)
    assert exc.value.name == "b"


def test_a_brake_margin_below_the_supported_one_is_out_of_range():
    c = 1.0
    for margin in (0.5 * BRAKE_MARGIN_MIN, 1e-9):
        b = 2.0 * math.sqrt(c * (1.0 - margin))  # a = -1: b^2/4 = c (1 - margin)
        with pytest.raises(OutOfRangeError, match="brake margin"):
            YawModel.from_coefficients(-1.0, b, 1.0, c, -c)
    YawModel.from_coefficients(-1.0, 2.0 * math.sqrt(1.0 - 2 * BRAKE_MARGIN_MIN), 1.0, c, -c)


def test_vehicle_file_with_anti_damping(tmp_path):
    p = tmp_path / "unstable.toml"
    p.write_text("[model]\na = -4.5\nb = 0.8\nalpha = 1.0\nu_max = 0.26\nu_min = -0.26\n")
    assert YawModel.from_toml(p).b == 0.8
    p.write_text("[model]\na = -4.5\nb = 0.8\nalpha = 1.0\nu_max = 0.26\nu_min = -0.03\n")
    with pytest.raises(InvalidFileError) as exc:
        YawModel.from_toml(p)
    assert exc.value.name == "b" and str(p) in str(exc.value)


def test_terminal_rate_with_anti_damping_to_full_precision():
    """(b + sqrt(b^2 + 4|a|c))/(2|a|), against 50-digit decimal arithmetic, and a root of the
    quadratic; the other form 2c/(-b + sqrt(...)) cancels for b > 0."""
    getcontext().prec = 50
    for a, b, c in ((-4.5, 0.8, 0.26), (-1.0, 2.0, 1.0 + 1e-6), (-1e-3, 1e-2, 1.0),
                    (-1e20, 1e10, 1e-10), (-3.0, 1e-30, 2.0)):
        r = terminal_rate(a, b, c)
        A, B, C = (Decimal(v) for v in (a, b, c))
        ref = (B + (B * B - 4 * A * C).sqrt()) / (-2 * A)
        assert abs(Decimal(r) - ref) <= Decimal(2.3e-16) * ref
    m = REMUS
    assert abs(m.f(m.terminal_rate_max, m.u_max)) <= 1e-15 * m.c_max
    assert m.terminal_rate_min == -m.terminal_rate_max


def test_slow_braking_rates_and_the_unstable_equilibrium():
    """r' under the brake is largest at b/(2|a|), where it is b^2/(4|a|) + c_min < 0; and
    with u = 0 the rate r = 0 repels (r' = b r for small r)."""
    r = np.linspace(0.0, 2 * REMUS.terminal_rate_max, 2001)
    brake = REMUS.f(r, REMUS.u_min)
    assert np.all(brake < 0.0)
    peak = 0.8 / 9.0
    assert REMUS.f(peak, REMUS.u_min) == pytest.approx(0.64 / 18 - 0.26, rel=1e-14)
    assert float(np.max(brake)) <= REMUS.f(peak, REMUS.u_min) + 1e-15
    assert REMUS.f(1e-6, 0.0) > 0.0 and REMUS.f(-1e-6, 0.0) < 0.0


# ---------------------------------------------------------------------------- arcs
@pytest.mark.parametrize("margin", [0.3, 1e-2, 1e-4, 1e-6])
def test_braking_arcs_through_the_slow_rates_against_quadrature(margin):
    """a = -1, b = 2: the brake c = -(1 + margin') decelerates by only ``margin'`` at r = 1.
    ``seg`` against quadrature of the same q written as -(r - 1)^2 - margin' (no
    cancellation). The arcs' error grows as eps/margin: the conditioning of the time through
    the slow rates, dt/dc * c/t = 1/(2 margin), for a c rounded to eps (docs/arcs.md)."""
    m2 = margin / (1.0 - margin)  # c = -1/(1 - margin): 1 - b^2/(4|a||c|) = margin
    c = -(1.0 + m2)
    for rb, re in ((3.0, 0.0), (2.0, 0.5), (1.0, 0.0), (1.2, 0.9), (5.0, 1.0), (0.99, 0.98)):
        t, p = arcs.seg(rb, re, -1.0, 2.0, c)
        s = math.sqrt(m2)
        pts = sorted(x for x in {1.0, 1 - 10 * s, 1 + 10 * s, 1 - s, 1 + s}
                     if min(rb, re) < x < max(rb, re)) or None
        t_ref = quad(lambda r: 1.0 / ((r - 1.0) ** 2 + m2), re, rb, points=pts, epsabs=0,
                     epsrel=1e-13, limit=500)[0]
        p_ref = quad(lambda r: r / ((r - 1.0) ** 2 + m2), re, rb, points=pts, epsabs=0,
                     epsrel=1e-13, limit=500)[0]
        tol = 1e-13 + 2e-16 / margin
        assert t == pytest.approx(t_ref, rel=tol)
        assert p == pytest.approx(p_ref, rel=tol)


def test_arcs_alias_is_the_arc_integral_other_packages_use():
    """tot_control's braking curve calls seg(rho, 0, -A, -B, -C); for b > 0 the brake from
    rho to rest through b/(2|a|) against quadrature."""
    from tot_closedform import _arcs

    t, p = _arcs.seg(0.3, 0.0, -4.5, 0.8, -0.26)
    assert t == pytest.approx(quad(lambda r: 1 / -REMUS.f(r, -0.26), 0.0, 0.3,
                                   epsabs=0, epsrel=1e-13)[0], rel=1e-12)
    assert p == pytest.approx(quad(lambda r: r / -REMUS.f(r, -0.26), 0.0, 0.3,
                                   epsabs=0, epsrel=1e-13)[0], rel=1e-12)


# ---------------------------------------------------------------------------- the reference
def test_an_unstable_cruise_is_held_by_the_reference_and_a_wrong_torque_misses():
    """A cruise at 0.05 rad/s < b/(2|a|) = 0.089 rad/s is an unstable equilibrium
    (df/dr = 2a r + b = 0.35 1/s): open-loop integration would amplify rounding by
    exp(0.35 t). integrate_phases holds the rate after checking the torque holds it; a torque
    off by 1e-9 is integrated like any other phase and misses."""
    tr = plan(REMUS, 0.0, 3.0, r_max=0.05)
    assert [p.kind for p in tr.phases] == ["bang+", "hold", "bang-"]
    assert [p.role for p in tr.phases] == ["accelerate", "cruise", "brake"]
    cruise = tr.phases[1]
    assert cruise.duration > 50.0
    assert holds_unstable_rate(REMUS, 0.05, cruise.u)
    assert not holds_unstable_rate(REMUS, 0.05, cruise.u * (1 + 1e-9))
    assert not holds_unstable_rate(REMUS, 0.2, REMUS.holding_torque(0.2))  # stable there
    e_psi, e_r = final_miss(REMUS, 0.0, 0.0, 3.0, 0.0, tr.phases)
    assert e_psi <= 1e-9 * 3.0 and e_r <= 1e-9
    wrong = [p._replace(u=p.u * (1 + 1e-9)) if p.role == "cruise" else p for p in tr.phases]
    e_psi, e_r = final_miss(REMUS, 0.0, 0.0, 3.0, 0.0, wrong)
    assert e_psi > 1e-6 or e_r > 1e-6
    # the states inside the held cruise are the plan's
    times = np.linspace(cruise.t_start, cruise.t_end, 7)
    _, states = integrate_phases(REMUS, 0.0, 0.0, tr.phases, t_eval=list(times))
    ref = np.array([states[float(t)] for t in times])
    st = tr.at(times)
    assert np.max(np.abs(ref[:, 0] - st.psi)) <= 1e-10 * 3.0
    assert np.max(np.abs(ref[:, 1] - st.r)) <= 1e-10 * 0.05


# ---------------------------------------------------------------------------- plans
@pytest.mark.parametrize("deg", [1, 10, 45, 90, 180, 720])
@pytest.mark.parametrize("r_max", [None, 0.05, 0.2])
def test_remus_like_turns_land_by_integration(deg, r_max):
    dpsi = math.radians(deg)
    tr = plan(REMUS, 0.0, dpsi, r_max=r_max)
    e_psi, e_r = final_miss(REMUS, 0.0, 0.0, dpsi, 0.0, tr.phases,
                            rate_scale=REMUS.terminal_rate_max)
    assert e_psi <= 1e-9 * dpsi and e_r <= 1e-9 * REMUS.terminal_rate_max
    assert len(tr.switch_times) <= (1 if r_max is None else 2)
    bp = plan_many(REMUS, [dpsi], r_max=r_max)
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-12)
    if r_max is not None:
        t = np.linspace(0.0, tr.duration, 4001)
        assert np.all(np.abs(tr.at(t).r) <= r_max * (1 + 1e-12))


def test_remus_like_rate_limit_binds_where_the_slack_test_said_it_could_not():
    """With b > 0 the first arc accelerates by more than c_max at small rates: the slack test
    must bound the damping term on [0, r_max] of either sign, else a short move accelerates
    beyond the limit (found: accelerate to 0.0755 rad/s under r_max = 0.0655)."""
    m = YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.5, -0.05)
    r0, r3, rm = 0.0109, -0.00437, 0.0655
    tr = plan(m, 0.0, 0.3, r0, r3, rm)
    assert max(abs(p.r_end) for p in tr.phases) <= rm * (1 + 1e-15)
    assert [p.kind for p in tr.phases] == ["bang+", "hold", "bang-"]
    assert [p.role for p in tr.phases] == ["accelerate", "cruise", "brake"]
    bp = plan_many(m, [0.3], r0, r3, rm)
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-12)
    e_psi, e_r = final_miss(m, 0.0, r0, 0.3, r3, tr.phases, rate_scale=rm)
    assert e_psi <= 1e-9 and e_r <= 1e-9 * rm


@pytest.mark.parametrize("margin", [0.3, 1e-2, 1e-3, 1e-5, 1.5e-6])
def test_thin_brake_margins_converge_and_agree(margin):
    """Near b/(2|a|) a thin-margin brake is slow, and the miss F(sigma) has an inflection there
    across which Newton's steps zig-zagged forever (a ConvergenceError at margin 1e-5 before
    the bisection rule): random moves plan, and plan_many equals plan."""
    rng = np.random.default_rng(11)
    cb = 1.0 / (1.0 - margin)
    m = YawModel.from_coefficients(-1.0, 2.0, 1.0, cb, -cb)
    r = m.terminal_rate_max
    n = 300
    dpsi = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-3, 3, n) * r * r / cb
    r0 = rng.uniform(-0.95, 0.95, n) * r
    r3 = rng.uniform(-0.95, 0.95, n) * r
    bp = plan_many(m, dpsi, r0, r3)
    for i in range(0, n, 7):
        tr = plan(m, 0.0, float(dpsi[i]), float(r0[i]), float(r3[i]))
        assert bp.duration[i] == pytest.approx(tr.duration, rel=1e-10)
        assert np.isfinite(tr.duration)


def test_the_manoeuvre_that_cycled():
    """The first found: margin 1e-5, Newton alternating between sigma = 0.58 and 4.3 s."""
    m = YawModel.from_coefficients(-1.0, 2.0, 1.0, 1 / (1 - 1e-5), -1 / (1 - 1e-5))
    args = (-0.007263864645213527, 2.054737025633206, -0.09348483980956206)
    tr = plan(m, 0.0, *args)
    bp = plan_many(m, [args[0]], args[1], args[2])
    assert bp.duration[0] == pytest.approx(tr.duration, rel=1e-10)
    e_psi, e_r = final_miss(m, 0.0, args[1], args[0], args[2], tr.phases)
    travelled = sum(abs(p.psi_end - p.psi_start) for p in tr.phases)
    assert e_psi <= 1e-6 * travelled and e_r <= 1e-6  # (the reference's own limit here)
