"""Dead time in tot_control's simulator and plants (docs/control.md, "The simulator"): a
command acts ``delay`` s after it is given, checked against an independent DOP853 integration
(commands switched at their delayed instants), against tot_vehicle's own simulator, and the
plant's defaults and warnings."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tot_closedform import Actuator, YawModel
from tot_closedform.errors import ActuatorModelWarning
from tot_control import Plant, PlantIntegrator, VehiclePlant, simulate
from tot_vehicle import Vehicle

M = YawModel.paper()
H = 0.02  # controller sample period


class _Schedule:
    """A controller that ignores the measurement: c_k = f(k h)."""

    name = "schedule"

    def initial_state(self):
        return 0

    def update(self, k, psi, r, psi_d, r_d, rdot_d, dt):
        return _f(k * dt), 0.0, k + 1


def _f(t):
    return 20.0 * math.sin(1.3 * t) + 5.0 * math.cos(4.1 * t)


def _reference(x0, u0, delay, t_end, T):
    """DOP853 of the plant written again (psi, r, torque with lag T), the command given at
    k h acting on [k h + delay, (k + 1) h + delay), u0 before the first one; dense output."""
    ks = np.arange(int(round(t_end / H)) + 1)
    cs = np.clip([_f(k * H) for k in ks], M.u_min, M.u_max)
    edges = sorted({0.0, t_end, *(k * H + delay for k in ks if k * H + delay < t_end)})
    pieces, x = [], np.array(x0, dtype=float)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        k = math.floor((0.5 * (a + b) - delay) / H)
        u = u0 if k < 0 else cs[k]

        def rhs(t, z, u=u):
            return [z[1], M.a * z[1] * abs(z[1]) + M.b * z[1] + z[2] / M.alpha, (u - z[2]) / T]

        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-12,
                        dense_output=True)
        pieces.append((a, b, sol.sol))
        x = sol.y[:, -1]

    def at(t):
        t = min(max(t, 0.0), t_end)
        for a, b, s in pieces:
            if a <= t <= b:
                return s(t)
        raise AssertionError(t)

    return at


@pytest.mark.parametrize("delay,dt,method", [(0.05, 1e-3, "rk"), (0.0537, 1e-3, "rk"),
                                             (0.0537, 2e-3, "rk"), (0.0537, 2e-3, "cvodes"),
                                             (0.013, 1e-3, "cvodes")])
def test_delayed_commands_act_at_their_instants(delay, dt, method):
    """Whole and fractional multiples of the step (a fractional one splits each step into two
    exact sub-steps), RK4 and CVODES, against DOP853."""
    T = 0.05
    plant = Plant(M, actuator=Actuator(time_constant=T, delay=delay))
    res = simulate(plant, _Schedule(), 0.0, 3.0, dt=dt, controller_dt=H, method=method)
    x0 = plant.initial_state(0.0, 0.0)
    ref = _reference(x0, plant.initial_command(x0), delay, 3.0, T)
    scale = np.array([1.0, 1.0, 1.0 / M.u_max])  # rad, rad/s, torque relative to its bound
    err = max(np.max(np.abs(res.x[i] - ref(res.t[i])) * scale)
              for i in range(0, res.t.size, 25))
    assert err < (1e-9 if method == "rk" else 1e-7)  # measured <= 7e-10 (RK4), 2e-8 (CVODES)
    # the dead time matters: without it the run is far from this one
    fast = simulate(Plant(M, actuator=Actuator(time_constant=T)), _Schedule(), 0.0, 3.0,
                    dt=dt, controller_dt=H)
    assert np.max(np.abs(fast.psi - res.psi)) > 1e-3
    # u records the command acting on each step (the one given delay s earlier)
    k = int(round((1.0 + delay) / dt)) + 1
    assert res.u[k] == pytest.approx(np.clip(_f(1.0), M.u_min, M.u_max))


def test_plant_integrator_carries_the_dead_time():
    """Uneven intervals: a command acts delay s after its interval starts, the interval is
    split there; against the same DOP853 reference."""
    T, delay = 0.05, 0.031
    plant = Plant(M, actuator=Actuator(time_constant=T, delay=delay))
    integ = PlantIntegrator(plant)
    x = np.asarray(plant.initial_state(0.0, 0.0))
    ref = _reference(x, plant.initial_command(x), delay, 2.0, T)
    t = 0.0
    for k in range(100):
        x = integ.advance(t, x, float(np.clip(_f(k * H), M.u_min, M.u_max)), H)
        t += H
    assert np.max(np.abs(x - ref(t)) * np.array([1.0, 1.0, 1.0 / M.u_max])) < 1e-9


def test_vehicle_plant_with_a_dead_time_agrees_with_tot_vehicle_simulate():
    """The coupled REMUS with a lag, a rate limit, a sign of -1 and a 0.07 s dead time, under a
    sampled feedback law: tot_control's RK4 and tot_vehicle's own CVODES (restarted at every
    delayed switch) agree at the samples."""
    act = Actuator(sign=-1, time_constant=0.1, rate_limit=math.radians(30.0), delay=0.07)
    veh = Vehicle.preset("remus100_prestero").replace(actuator=act)
    plant = VehiclePlant(veh)  # input = the vehicle's own command
    assert plant.input == "command"

    def law(t, psi, r):
        return float(np.clip(0.8 * (0.6 - psi) - 1.5 * r, -veh.delta_max, veh.delta_max))

    class Law:
        name = "law"

        def initial_state(self):
            return 0

        def update(self, k, psi, r, psi_d, r_d, rdot_d, dt):
            return law(k * dt, psi, r), 0.0, k + 1

    res = simulate(plant, Law(), 0.0, 8.0, dt=H / 10, controller_dt=H)
    sim = veh.simulate(lambda t, s: law(t, s.psi, s.r), 8.0, sample_time=H)
    t = np.arange(0.0, 8.0, H)
    st = sim.at(t)
    idx = np.round(t / (H / 10)).astype(int)
    assert np.max(np.abs(res.psi[idx] - st.psi)) < 1e-8
    assert np.max(np.abs(res.x[idx, 6] - st.delta)) < 1e-7


def test_vehicle_plant_default_is_the_command_and_for_model_warns_of_a_slower_fin():
    veh = Vehicle.preset("remus100_prestero").replace(
        actuator=Actuator(time_constant=0.3, rate_limit=math.radians(10.0)))
    assert VehiclePlant(veh).input == "command"
    fast = YawModel.from_coefficients(-4.5, 0.0, 0.95, veh.delta_max, -veh.delta_max,
                                      actuator=Actuator(time_constant=0.1))
    with pytest.warns(ActuatorModelWarning, match="lag 0.3 s > 0.1 s"):
        plant = VehiclePlant.for_model(veh, fast)
    assert plant.input == "command"
    same = fast.with_actuator(veh.actuator)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ActuatorModelWarning)
        VehiclePlant.for_model(veh, same)
