"""One conformance test of the trajectory interface (``docs/api.md``) over every manoeuvre
result of the suite: ``duration``, ``switch_times``, ``phases``, a vectorised ``at(t)`` that
holds the boundary state outside ``[0, duration)`` (``rdot = 0``, the input that holds the
boundary rate; a log's fitted trajectory: the boundary input) and refuses a NaN or infinite
time, and ``tot_control.simulate`` with each as the reference.

The references are independent of the code under test: the held input is the model's holding
torque (``a r|r| + b r + u/alpha = 0``, checked through ``YawModel.f``) or the logged input
itself; the end state is the limit of ``at`` from inside (continuity); the simulation's
reference signals are the result's own ``at`` on the shifted grid.

TODO (interface branch): add the coupled turn (``tot_numeric.solve_min_time_turn``, whose
``at()`` becomes the yaw reference on branch ``coupled``) and the fitted vehicle trajectory
(``tot_identify``'s ``FittedVehicleTrajectory``, being rewritten) when those land in main.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import pytest

import tot_closedform.paper as P
from tot_closedform import InvalidParameterError, YawModel, plan
from tot_closedform.trajectory import PHASE_KINDS
from tot_control import SMC, HeadingCommand, Plant, simulate
from tot_identify import FittedTrajectory
from tot_numeric import solve_min_time

PAPER = YawModel.paper()
ASYM = YawModel.from_coefficients(-0.4, -0.3, 10.0, 25.0, -15.0, name="asym")


@dataclass(frozen=True)
class Case:
    """A manoeuvre result and what the interface promises for it."""

    result: Any
    model: YawModel | None
    """The model whose holding torque is the held input (None: ``held_u`` gives it)."""
    psi0: float
    r0: float
    held_u: tuple[float, float] | None = None
    """The input held before the start and after the end, when not a holding torque."""
    end_tol: float = 1e-9
    """Tolerance (rad, rad/s) of the end state against the limit of at() from inside."""


def _fitted() -> Case:
    """The paper model under a logged zig-zag input (negated: input_sign = -1) from a moving
    start."""
    t = np.linspace(0.0, 6.0, 61)
    u = np.where((t // 1.5) % 2 == 0, 20.0, -20.0)
    tr = FittedTrajectory.simulate(PAPER, -1, t + 100.0, -u, 0.3, 0.2, name="zigzag")
    return Case(tr, None, 0.3, 0.2, held_u=(-u[0], -u[-1]))


def _numeric(**kw) -> Case:
    res = solve_min_time(PAPER, 0.5, -1.0, 0.4, -0.2, **kw)
    assert res.success, res.message
    return Case(res, PAPER, 0.5, 0.4, end_tol=2e-6)


CASES = {
    "closedform-bang-bang": lambda: Case(plan(PAPER, 0.3, 2.0, 0.2, 0.1), PAPER, 0.3, 0.2),
    "closedform-cruise": lambda: Case(plan(ASYM, 0.0, -6.0, -0.3, 0.0, r_max=0.8), ASYM,
                                      0.0, -0.3),
    "closedform-recover": lambda: Case(plan(PAPER, 0.0, 4.0, 1.1, 0.0, r_max=0.8), PAPER,
                                       0.0, 1.1),
    "closedform-zero-move": lambda: Case(plan(PAPER, 1.0, 1.0, 0.5, 0.5), PAPER, 1.0, 0.5),
    "paper-construction": lambda: Case(P.paper_trajectory(PAPER, 0.0, 6.0, 0.2, 0.1, r1=1.0),
                                       PAPER, 0.0, 0.2),
    "numeric-multiphase": lambda: _numeric(),
    "numeric-collocation": lambda: _numeric(method="collocation", intervals=60),
    "numeric-zero-move": lambda: Case(solve_min_time(PAPER, 1.0, 1.0, 0.5, 0.5), PAPER,
                                      1.0, 0.5),
    "fitted-log": _fitted,
    "heading-command": lambda: Case(HeadingCommand(0.2, 0.5), None, 0.2, 0.0,
                                    held_u=(0.0, 0.0)),
}
IDS = list(CASES)


@cache
def case(name: str) -> Case:
    return CASES[name]()


def _held_u(c: Case, r: float, which: int) -> float:
    return float(c.model.holding_torque(r)) if c.held_u is None else c.held_u[which]


@pytest.mark.parametrize("name", IDS)
def test_members_and_phases(name):
    c = case(name)
    res = c.result
    T = res.duration
    assert isinstance(T, float) and math.isfinite(T) and T >= 0.0
    st = res.switch_times
    assert isinstance(st, tuple) and all(0.0 < s < T for s in st)
    assert list(st) == sorted(st)
    phases = res.phases
    assert isinstance(phases, tuple)
    if phases:
        assert phases[0].t_start == 0.0
        assert sum(p.duration for p in phases) == pytest.approx(T, rel=1e-12)
        for a, b in zip(phases, phases[1:], strict=False):
            assert b.t_start == pytest.approx(a.t_end, rel=1e-12, abs=1e-15)
        assert st == pytest.approx(tuple(p.t_start for p in phases[1:]), rel=1e-12)
        assert all(p.duration > 0.0 for p in phases)
    else:
        assert st == ()


@pytest.mark.parametrize("name", IDS)
def test_one_phase_vocabulary(name):
    """Every phase's kind is one of PHASE_KINDS and says where its input is; ``structure``
    (where a result has one) is the tuple of the kinds."""
    c = case(name)
    res = c.result
    for p in res.phases:
        assert p.kind in PHASE_KINDS
        assert p.role in ("recover", "accelerate", "cruise", "brake", "")
        model = c.model or getattr(res, "model", None)
        if model is not None and not isinstance(res, FittedTrajectory):
            u = p.u
            tol = 1e-6 * (model.u_max - model.u_min)
            want = ("bang+" if u >= model.u_max - tol else "bang-" if u <= model.u_min + tol
                    else "hold")
            assert p.kind == want, (p, want)
        if p.role == "cruise":
            assert p.kind == "hold"
    if hasattr(res, "structure"):
        assert res.structure == tuple(p.kind for p in res.phases)


@pytest.mark.parametrize("name", IDS)
def test_at_holds_the_boundary_states(name):
    c = case(name)
    res = c.result
    T = res.duration
    before = res.at(np.array([-1e6, -1.0, -1e-12]))
    after = res.at(np.array([T, T + 1e-12, T + 1.0, T + 1e6]))
    np.testing.assert_array_equal(before.psi, c.psi0)
    np.testing.assert_array_equal(before.r, c.r0)
    np.testing.assert_array_equal(before.rdot, 0.0)
    np.testing.assert_allclose(before.u, _held_u(c, c.r0, 0), rtol=1e-14)
    # the end state is the end of the motion: the limit of at() from inside
    np.testing.assert_array_equal(after.psi, after.psi[0])
    np.testing.assert_array_equal(after.r, after.r[0])
    np.testing.assert_array_equal(after.rdot, 0.0)
    r3 = float(after.r[0])
    np.testing.assert_allclose(after.u, _held_u(c, r3, 1), rtol=1e-14)
    if T > 0.0:
        start = res.at(0.0)
        assert float(start.psi) == pytest.approx(c.psi0, abs=1e-12)
        assert float(start.r) == pytest.approx(c.r0, abs=1e-12)
        ti = T * (1.0 - 1e-10)
        inner = res.at(ti)
        dt = T - ti  # the motion over dt, bounded by twice its first-order change
        assert float(inner.psi) == pytest.approx(
            float(after.psi[0]), abs=c.end_tol + 2.0 * abs(float(inner.r)) * dt)
        assert float(inner.r) == pytest.approx(
            r3, abs=c.end_tol + 2.0 * abs(float(inner.rdot)) * dt)
    if c.model is not None:  # the held input holds the boundary rates
        assert float(c.model.f(c.r0, before.u[0])) == pytest.approx(0.0, abs=1e-12)
        assert float(c.model.f(r3, after.u[0])) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", IDS)
def test_at_is_vectorised_and_keeps_shapes(name):
    res = case(name).result
    T = res.duration
    t = np.array([[-0.5, 0.0, 0.3 * T], [0.71 * T, T, T + 0.5]])
    st = res.at(t)
    for arr in st:
        assert np.shape(arr) == (2, 3) and np.all(np.isfinite(arr))
    scalar = res.at(0.71 * T)
    assert all(np.ndim(v) == 0 for v in scalar)
    for field in ("psi", "r", "rdot", "u"):
        assert float(getattr(scalar, field)) == pytest.approx(
            float(getattr(st, field)[1, 0]), rel=1e-12, abs=1e-12)
    assert res.at(np.zeros(0)).psi.shape == (0,)


@pytest.mark.parametrize("name", IDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_at_refuses_a_time_that_is_not_finite(name, bad):
    res = case(name).result
    with pytest.raises(InvalidParameterError, match="'t'|t ="):
        res.at(bad)
    with pytest.raises(InvalidParameterError):
        res.at(np.array([0.0, 0.5 * res.duration, bad]))


@pytest.mark.parametrize("name", IDS)
def test_simulate_takes_it_as_the_reference(name):
    """The closed loop (SMC on the exact plant of the result's model) sees the result's own
    ``at`` on the shifted grid (the start state before the manoeuvre), starts from the
    reference's initial state and follows it; a reference that ends at rest is landed."""
    c = case(name)
    res = c.result
    model = c.model or getattr(res, "model", None) or PAPER
    T = res.duration
    t0 = 0.25
    sim = simulate(Plant.exact(model), SMC(model, 2.0, 5.0), res, t0 + T + 3.0, dt=1e-3,
                   t_ref_start=t0, r0=c.r0)
    ref = res.at(sim.t - t0)
    np.testing.assert_array_equal(sim.psi_d, ref.psi)
    np.testing.assert_array_equal(sim.r_d, ref.r)
    np.testing.assert_array_equal(sim.rdot_d, ref.rdot)
    np.testing.assert_array_equal(sim.u_ref, ref.u)
    assert np.all(sim.psi_d[sim.t < t0] == c.psi0)
    assert sim.psi[0] == c.psi0 and sim.r[0] == c.r0  # the reference's initial state
    assert sim.metrics.reference_duration == T
    assert sim.target == float(res.at(T).psi)
    during = (sim.t >= t0) & (sim.t <= t0 + T)
    if T > 0.0:  # it follows the reference (the start offset is t0 r0 at most)
        err = np.max(np.abs(sim.psi - sim.psi_d)[during])
        assert err < 2e-2 + 2.0 * t0 * abs(c.r0)
    if float(res.at(T).r) == 0.0:
        assert abs(sim.psi[-1] - sim.target) < 2e-2
