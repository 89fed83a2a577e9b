"""One test per formula: the scalar (``arcs``, python floats) and batch (``_batch``, numpy)
paths held against each other directly on random arcs, the arc integrals against adaptive
quadrature, and the planner's shared formulas (the slack and cruise tests, the double
integrator's switch, the blend weight, the miss function and its slopes, the stopping rule,
the resolution check, the initial guess) evaluated on floats and on arrays. The Taylor exit of
the switch iteration against exact re-evaluation (``docs/planner.md``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tot_closedform import YawModel, _batch, _plan_batch, _plan_scalar, _switch, arcs, load_vehicle
from tot_closedform import planner as P

RNG_SEED = 20260814
MODELS = [YawModel.paper(), load_vehicle("remus100_prestero"), load_vehicle("remus100_fossen"),
          YawModel.from_coefficients(-0.269643, -1.4227, 13.16, 30.0, -10.0),
          YawModel.from_coefficients(0.0, -1.4, 13.0, 30.0, -30.0),
          YawModel.from_coefficients(-0.27, 0.0, 13.0, 30.0, -30.0),
          YawModel.from_coefficients(0.0, 0.0, 13.0, 30.0, -30.0),
          YawModel.from_coefficients(-1e-9, -1e-9, 2.0, 3.0, -1.0),
          # anti-damping b > 0 (docs/model.md): REMUS-like, asymmetric, a thin brake margin
          YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.26, -0.26, name="unstable"),
          YawModel.from_coefficients(-4.5, 0.8, 1.0, 0.5, -0.05, name="unstable-asym"),
          YawModel.from_coefficients(-1.0, 2.0, 1.0, 1.5, -1.02, name="unstable-thin")]
UNSTABLE = MODELS[-3:]


def _random_arcs(n, seed=RNG_SEED):
    """Valid one-sign constant-torque arcs ``(rb, x, A, b, c, tau, r_eq, resolved)``: from
    ``rb`` the rate moves (sign of ``q(rb)``) towards the nearest root of
    ``q = A r^2 + b r + c`` (``r_eq``, inf for none) or towards ``r = 0`` and ends at
    ``rb + x`` before either; ``tau`` its time. Both signs of rate and torque, starts inside
    and beyond the terminal rates; a few long arcs (``resolved`` False) end within rounding
    of ``r_eq``, ``tau`` then chosen and ``x`` the rate change after it."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        m = MODELS[rng.integers(len(MODELS))]
        s = 1.0 if rng.uniform() < 0.5 else -1.0
        A = s * m.a
        c = m.c_max if rng.uniform() < 0.5 else m.c_min
        hi = m.terminal_rate_max if s > 0 else -m.terminal_rate_min
        hi = hi if math.isfinite(hi) else 3.0
        rb = s * hi * (rng.uniform(0.0, 0.99) if rng.uniform() < 0.8 else rng.uniform(1.01, 5))
        if rng.uniform() < 0.15:
            rb = 0.0
        q0 = c + rb * (m.b + A * rb)
        if q0 == 0.0:
            continue
        d = math.copysign(1.0, q0)  # the direction of motion
        roots = np.roots([A, m.b, c]) if A != 0.0 else ([-c / m.b] if m.b else [])
        ahead = [float(np.real(r)) for r in roots
                 if np.imag(r) == 0.0 and (float(np.real(r)) - rb) * d > 0.0]
        r_eq = min(ahead, key=lambda r: abs(r - rb)) if ahead else math.inf
        stop = r_eq if math.isfinite(r_eq) else rb + d * 3.0 * hi
        if (stop - 0.0) * d > 0.0 and (0.0 - rb) * d > 0.0:
            stop = 0.0  # the domain ends at r = 0 first
            r_eq = math.inf if stop != r_eq else r_eq
        if rb == 0.0 and (stop * s) <= 0.0:
            continue  # from rest into the other domain
        if rng.uniform() < 0.1 and math.isfinite(r_eq) and stop == r_eq:
            # a long arc into the terminal rate: the end within rounding of r_eq
            tau = 10.0 ** rng.uniform(1.5, 3.0) / max(abs(m.b) + abs(m.a) * hi, 1e-3)
            x = arcs.rate_change(rb, A, m.b, c, tau)
            out.append((rb, x, A, m.b, c, tau, r_eq, False))
            continue
        x = (stop - rb) * rng.uniform(0.01, 0.99)
        tau = arcs.seg_dx(rb, x, A, m.b, c)[0]
        r_eq = r_eq if stop == r_eq else math.inf
        out.append((rb, x, A, m.b, c, tau, r_eq, True))
    return out


ALL_ARCS = _random_arcs(500)
ARCS = [arc[:7] for arc in ALL_ARCS if arc[7]]  # the ends resolved: seg is well posed
ADVANCE_ARCS = [arc[:7] for arc in ALL_ARCS]


def _cols(arcs):
    return [np.array(col) for col in zip(*arcs, strict=True)]


def test_seg_dx_scalar_equals_batch():
    rb, x, A, b, c, _, _ = _cols(ARCS)
    t_b, p_b = _batch.seg_dx(rb, x, A, b, c)
    for i, arc in enumerate(ARCS):
        t, p = arcs.seg_dx(*arc[:5])
        assert t_b[i] == pytest.approx(t, rel=1e-13, abs=1e-300)
        assert p_b[i] == pytest.approx(p, rel=1e-12, abs=1e-15 * abs(arc[0] * t))


def test_seg_scalar_equals_batch():
    rb, x, A, b, c, _, _ = _cols(ARCS)
    t_b, p_b = _batch.seg(rb, rb + x, A, b, c)
    for i, arc in enumerate(ARCS):
        t, p = arcs.seg(arc[0], arc[0] + arc[1], *arc[2:5])
        assert t_b[i] == pytest.approx(t, rel=1e-13, abs=1e-300)
        assert p_b[i] == pytest.approx(p, rel=1e-12, abs=1e-15 * abs(arc[0] * t))


def test_rate_change_scalar_equals_batch_and_inverts_seg():
    rb, x, A, b, c, tau, _ = _cols(ARCS)
    xb = _batch.rate_change(rb, A, b, c, tau)
    for i, (rb_, x_, A_, b_, c_, tau_, _) in enumerate(ARCS):
        xs = arcs.rate_change(rb_, A_, b_, c_, tau_)
        assert xb[i] == pytest.approx(xs, rel=1e-13, abs=1e-300)
        # the rate after the arc's time (by seg) is its end rate: rate_change inverts seg, to
        # the resolution of the time near a root of q
        q_end = abs(c_ + (rb_ + x_) * (b_ + A_ * (rb_ + x_)))
        assert xs == pytest.approx(x_, rel=1e-11, abs=4e-16 * q_end * tau_ + 1e-15 * abs(rb_))


def test_lag_scalar_equals_batch_and_quadrature():
    near = [arc for arc in ARCS if math.isfinite(arc[6])]
    assert len(near) > 50
    rb, x, A, b, c, _, r_eq = _cols(near)
    lb = _batch.lag(rb, x, A, b, c, r_eq)
    for i, (rb_, x_, A_, b_, c_, _, r_eq_) in enumerate(near):
        ls = arcs.lag(rb_, x_, A_, b_, c_, r_eq_)
        assert lb[i] == pytest.approx(ls, rel=1e-13, abs=1e-300)
        def lag_integrand(r, A_=A_, b_=b_, c_=c_, r_eq_=r_eq_):
            return (r - r_eq_) / (c_ + r * (b_ + A_ * r))

        ref = quad(lag_integrand, rb_, rb_ + x_, epsabs=0.0, epsrel=1e-13, limit=200)[0]
        assert ls == pytest.approx(ref, rel=1e-9, abs=1e-15)


def test_advance_scalar_equals_batch():
    assert len(ADVANCE_ARCS) >= len(ARCS) + 5  # (arcs that end within rounding of r_eq)
    rb, x, A, b, c, tau, r_eq = _cols(ADVANCE_ARCS)
    r_b, p_b = _batch.advance(rb, A, b, c, tau, r_eq)
    for i, (rb_, _, A_, b_, c_, tau_, r_eq_) in enumerate(ADVANCE_ARCS):
        r_s, p_s = arcs.advance(rb_, A_, b_, c_, tau_, r_eq_)
        assert r_s == rb_ + arcs.rate_change(rb_, A_, b_, c_, tau_)
        assert r_b[i] == pytest.approx(r_s, rel=1e-14, abs=2e-15 * abs(rb_))
        assert p_b[i] == pytest.approx(p_s, rel=1e-12, abs=1e-14 * abs(r_eq_ * tau_)
                                       if math.isfinite(r_eq_) else 1e-300)


def test_near_terminal_floats_equal_arrays():
    rb, x, A, b, c, tau, r_eq = _cols(ARCS)
    nb = arcs.near_terminal(rb, rb + x, r_eq)
    assert nb.dtype == bool
    for i, (rb_, x_, *_, r_eq_) in enumerate(ARCS):
        ns = arcs.near_terminal(rb_, rb_ + x_, r_eq_)
        assert ns is nb[i] or ns == bool(nb[i])
        if not math.isfinite(r_eq_):
            assert not ns
        elif abs(rb_) > abs(r_eq_):
            assert ns  # from beyond the terminal rate: always the lag form


def test_seg_against_quadrature():
    checked = 0
    for rb, x, A, b, c, _, _ in ARCS:
        def q(r, A=A, b=b, c=c):
            return c + r * (b + A * r)

        if min(abs(q(rb)), abs(q(rb + x))) < 1e-3 * max(abs(q(rb)), abs(q(rb + x))):
            continue  # an end within 1e-3 of a root: quad's accuracy, not ours, is the limit
        t, p = arcs.seg_dx(rb, x, A, b, c)
        t_ref = quad(lambda r, q=q: 1.0 / q(r), rb, rb + x, epsabs=0.0, epsrel=1e-13,
                     limit=200)[0]
        p_ref = quad(lambda r, q=q: r / q(r), rb, rb + x, epsabs=0.0, epsrel=1e-13,
                     limit=200)[0]
        assert t == pytest.approx(t_ref, rel=1e-10)
        assert p == pytest.approx(p_ref, rel=1e-10, abs=1e-12 * abs(rb * t))
        checked += 1
    assert checked > 200


# ---------------------------------------------------------------------------- planner formulas
def _orders():
    return [o for m in MODELS for o in (m._order_max_first, m._order_min_first)]


def test_limit_slack_and_cruise_excess_floats_equal_arrays():
    rng = np.random.default_rng(1)
    for o in _orders():
        n = 64
        r_max = rng.uniform(0.1, 1.0, n) * min(o.r_up, 3.0)
        rp = r_max * rng.uniform(0, 1, n)
        r_end = r_max * rng.uniform(-0.5, 1, n)
        need = rng.uniform(0, 5, n)
        arr = P.limit_slack(o.a, o.b, o.cu, o.cd, rp, r_end, r_max, need)
        exc = P.cruise_excess(need, rp, r_end, r_max)
        for i in range(n):
            assert bool(arr[i]) == P.limit_slack(o.a, o.b, o.cu, o.cd, float(rp[i]),
                                                 float(r_end[i]), float(r_max[i]),
                                                 float(need[i]))
            assert exc[i] == P.cruise_excess(float(need[i]), float(rp[i]), float(r_end[i]),
                                             float(r_max[i]))
        assert not arr[r_end < 0].any()  # never for a brake that ends at a negative rate


def test_limit_slack_is_a_lower_bound():
    """Where the test says the limit does not bind, accelerating to r_max and braking from it
    needs more heading than asked (checked with the exact arcs)."""
    rng = np.random.default_rng(2)
    hits = 0
    for o in _orders():
        if not math.isfinite(o.r_up):
            continue
        for _ in range(40):
            r_max = rng.uniform(0.05, 0.99) * o.r_up
            rp, r_end = r_max * rng.uniform(0, 1), r_max * rng.uniform(0, 1)
            need = rng.uniform(0, 3) * r_max * r_max / o.cu
            if P.limit_slack(o.a, o.b, o.cu, o.cd, rp, r_end, r_max, need):
                hits += 1
                p_acc = arcs.seg(rp, r_max, o.a, o.b, o.cu)[1]
                p_brk = arcs.seg(r_max, r_end, o.a, o.b, o.cd)[1]
                assert need < p_acc + p_brk
    assert hits > 20


def test_di_switch_rate_and_blend_weight_floats_equal_arrays():
    rng = np.random.default_rng(3)
    for o in _orders():
        n = 50
        rp = rng.uniform(0, 2, n)
        r3 = rng.uniform(0, 2, n)
        tg = rng.uniform(-1, 10, n)
        rs2, gap = P.di_switch_rate_sq(o.cu, o.cd, rp, r3, tg)
        for i in range(n):
            s2, g = P.di_switch_rate_sq(o.cu, o.cd, float(rp[i]), float(r3[i]), float(tg[i]))
            assert rs2[i] == s2 and gap[i] == g
            assert s2 == pytest.approx(g + rp[i] ** 2, rel=1e-14, abs=1e-14)
            if s2 >= 0.0:  # the double integrator reaches the target through r_s
                rs = math.sqrt(s2)
                d = (rs ** 2 - rp[i] ** 2) / (2 * o.cu) + (rs ** 2 - r3[i] ** 2) / (2 * -o.cd)
                assert d == pytest.approx(tg[i], rel=1e-12, abs=1e-12)
    x = np.linspace(0.0, 5.0, 101)
    w = P.blend_weight(x, np.expm1)
    for xi, wi in zip(x, w, strict=True):
        assert wi == pytest.approx(P.blend_weight(float(xi)), rel=1e-15, abs=1e-300)
    assert w[0] == 0.0 and abs(w[-1] - 1.0) < 1e-15
    assert P.blend_weight(0.725) == pytest.approx(1.0 - math.exp(-1.0), rel=1e-15)


def test_miss_floats_equal_arrays_and_slopes_are_derivatives():
    """miss() through arcs and through _batch, and F', F'' against central differences."""
    rng = np.random.default_rng(4)
    for o in _orders():
        n = 40
        r_up = o.r_up if math.isfinite(o.r_up) else 3.0
        rp = r_up * np.where(rng.uniform(size=n) < 0.3, 0.0, rng.uniform(0, 0.9, n))
        s = 10.0 ** rng.uniform(-2, 0.5, n)
        rs = _batch.advance(rp, o.a, o.b, o.cu, s, o.r_up)[0]
        r_end = rs * rng.uniform(0, 0.9, n) * (rng.uniform(size=n) < 0.6)  # a brake: below
        miss0 = rng.uniform(-3, 0, n)
        args = (o.a, o.b, o.cu, o.cd, o.r_up)
        fb = P.miss(_batch, *args, rp, r_end, miss0, s)
        for i in range(n):
            fs = P.miss(arcs, *args, float(rp[i]), float(r_end[i]), float(miss0[i]),
                        float(s[i]))
            for vb, vs in zip(fb, fs, strict=True):
                assert vb[i] == pytest.approx(vs, rel=1e-11, abs=1e-13)
            h = 1e-4 * s[i]
            fp, fm = (P.miss(arcs, *args, float(rp[i]), float(r_end[i]), float(miss0[i]),
                             float(s[i] + k * h)) for k in (1.0, -1.0))
            # (central differences: error ~ h^2 times the third derivative; an error in the
            # formulas would be of order 1)
            assert fs[1] == pytest.approx((fp[0] - fm[0]) / (2 * h), rel=1e-5, abs=1e-9)
            assert fs[2] == pytest.approx((fp[1] - fm[1]) / (2 * h), rel=2e-5, abs=1e-7)
            assert fs[1] > 0.0  # F is increasing: the bracket and the root are unique


def test_converged_and_resolvable_floats_equal_arrays():
    rng = np.random.default_rng(5)
    n = 500
    s = 10.0 ** rng.uniform(-3, 3, n)
    step = s * 10.0 ** rng.uniform(-12, 0, n)
    prev = np.where(rng.uniform(size=n) < 0.2, np.inf, step * 10.0 ** rng.uniform(0, 6, n))
    tol = np.where(rng.uniform(size=n) < 0.5, _switch._HALLEY_STOP, _switch._NEWTON_STOP)
    cb = P.converged(step, s, prev, tol)
    for i in range(n):
        cs = P.converged(float(step[i]), float(s[i]), float(prev[i]), float(tol[i]))
        assert bool(cb[i]) == bool(cs)
    # the rule: a step below tol is converged; a big first step never
    assert P.converged(1e-7, 1.0, math.inf, _switch._HALLEY_STOP)
    assert not P.converged(0.5, 1.0, math.inf, _switch._HALLEY_STOP)
    assert not P.converged(1e-4, 1.0, 1e-1, _switch._HALLEY_STOP)  # predicted 1e-4 (1e-3)^2
    # a Newton step above its tolerance, accepted by the predicted error 4e-8 (4e-5)^2
    assert P.converged(4e-8, 1.0, 1e-3, _switch._NEWTON_STOP)
    assert not P.converged(4e-8, 1.0, math.inf, _switch._NEWTON_STOP)
    df = 10.0 ** rng.uniform(-5, 5, n)
    scale = 10.0 ** rng.uniform(-5, 5, n)
    rb = P.resolvable(df, s, scale, np.spacing)
    for i in range(n):
        assert bool(rb[i]) == P.resolvable(float(df[i]), float(s[i]), float(scale[i]))


def test_initial_guess_floats_equal_arrays():
    """_initial_sigma (plan) and _initial_sigma_many (plan_many) start from the same point."""
    rng = np.random.default_rng(6)
    for o in _orders():
        n = 60
        r_up = o.r_up if math.isfinite(o.r_up) else 3.0
        rest = rng.uniform() < 0.5
        r0 = np.zeros(n) if rest else r_up * rng.uniform(-0.9, 2.0, n)
        r3 = np.zeros(n) if rest else r_up * rng.uniform(-0.9, 0.9, n)
        rp = np.maximum(r0, 0.0)
        r_end = np.maximum(r3, 0.0)
        p_tail = np.where(r3 < 0.0, -0.1 * r3 * r3, 0.0)
        target = 10.0 ** rng.uniform(-4, 3, n)
        s_lo = np.where(r3 > rp, 0.05, 0.0)
        s_hi = np.where(rng.uniform(size=n) < 0.2, 1e3, np.inf)
        sb, hb = _plan_batch._initial_sigma_many(o, r0, r3, 0.0 if not rp.any() else rp, target,
                                                 s_lo, s_hi, r_end, p_tail)
        for i in range(n):
            ss, hs = _plan_scalar._initial_sigma(o, float(r0[i]), float(r3[i]),
                                                 float(rp[i]), float(target[i]),
                                                 float(s_lo[i]), float(s_hi[i]),
                                                 float(r_end[i]), float(p_tail[i]))
            assert sb[i] == pytest.approx(ss, rel=1e-13)
            assert hb[i] == pytest.approx(hs, rel=1e-14)
            assert s_lo[i] < ss < s_hi[i]


# ---------------------------------------------------------------------------- Taylor exit
def _exact(o, rp, r_end, s):
    """First-arc rate and heading at s, the brake rs -> r_end (time, heading), exactly."""
    rs, ps = arcs.advance(rp, o.a, o.b, o.cu, s, o.r_up)
    t_b, p_b = arcs.seg(rs, r_end, o.a, o.b, o.cd)
    return rs, ps, t_b, p_b


def _taylor_scale(o, qu, qd, dq):
    """The Taylor exit's expansion parameter per unit step (1/s): the larger of the first arc's
    ``mu + |q'|`` and the brake's ``|q_u| sqrt(q'^2 + |a q_d|)/|q_d|`` (docs/planner.md)."""
    return max(o.mu + abs(dq), abs(qu) * math.sqrt(dq * dq + abs(o.a * qd)) / abs(qd))


@pytest.mark.parametrize("model", MODELS[:6] + UNSTABLE, ids=lambda m: m.name or "model")
def test_taylor_exit_against_exact_re_evaluation(model):
    """Within its guard (the step times :func:`_taylor_scale` <= 1e-5) the expansion agrees
    with the exact arcs to rounding; beyond it the error grows as d^4 (the rate to third
    order, the heading to fourth, the brake to third in the rate change), the order derived
    in docs/planner.md. Anti-damped models reach q' = 0 (at b/(2|a|)), where the old guard
    |d q'| alone allowed any step."""
    rng = np.random.default_rng(7)
    for o in (model._order_max_first, model._order_min_first):
        for _ in range(12):
            rp = o.r_up * rng.uniform(0.0, 0.8)
            r_end = o.r_up * rng.uniform(0.0, 0.5)
            s = rng.uniform(0.05, 3.0) / max(o.mu, 0.1)
            rs, ps, t_b, p_b = _exact(o, rp, r_end, s)
            if rs <= r_end:
                continue
            *_, qu, qd, dq = P.miss(arcs, o.a, o.b, o.cu, o.cd, o.r_up, rp, r_end, 0.0, s)
            for eps in (1e-5, 1e-6, -1e-5):
                d = eps / _taylor_scale(o, qu, qd, dq)
                got = P.taylor_exit(d, rs, ps, t_b, p_b, o.a, qu, qd, dq)
                ref = _exact(o, rp, r_end, s + d)
                for g, r, scale in zip(got, ref, (rs, ps, t_b, p_b), strict=True):
                    assert g == pytest.approx(r, rel=2e-14, abs=4e-15 * abs(scale))
            # the order: the rate's error shrinks ~16x when the step halves
            errs = []
            for eps in (4e-2, 2e-2):
                d = eps / _taylor_scale(o, qu, qd, dq)
                errs.append(abs(P.taylor_exit(d, rs, ps, t_b, p_b, o.a, qu, qd, dq)[0]
                                - _exact(o, rp, r_end, s + d)[0]))
            if errs[1] > 1e-13 * rs:
                assert 8.0 < errs[0] / errs[1] < 32.0


def test_private_arcs_name_is_the_public_module():
    """``tot_closedform._arcs`` (the name other packages imported) is an alias of the public
    :mod:`tot_closedform.arcs`: the same functions, not copies."""
    from tot_closedform import _arcs

    for name in ("seg", "seg_dx", "lag", "advance", "rate_change", "near_terminal",
                 "SERIES_RHO", "SERIES_TERMS"):
        assert getattr(_arcs, name) is getattr(arcs, name)
