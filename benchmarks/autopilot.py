"""The work of ``tot-bench autopilot`` (``benchmarks/commands/autopilot.py`` is the command):
the time-optimal autopilot against SMC / ST-SMC tracking and a step.

For each plant and each turn (10-180 deg by default), four controllers, all sampled at the
same period (20 ms by default), each given the same planning model of the plant:

- ``autopilot``: :class:`tot_control.autopilot.TimeOptimalAutopilot` on a step command;
- ``SMC plan``: SMC (boundary layer sized for the sample period) tracking the plan of the
  derated model (``tot_closedform.plan``);
- ``ST-SMC plan``: super-twisting SMC (implicit discretisation) tracking the same plan;
- ``SMC step``: the same SMC on the step command;
- ``MPC`` (coupled plants only): :class:`tot_control.TimeOptimalMPC` on the coupled vehicle
  itself with the plant's fin (its design, ``docs/mpc.md``; not the fitted model the others
  get), commanding the vehicle's own fin, warmed up before each run
  (:meth:`~tot_control.TimeOptimalMPC.warm_up`: the cold first solve) so that every call in
  the loop is warm; its rows add the wall time per call in the run (median, 99th percentile,
  longest), the warm-up and the fallbacks (:data:`AutopilotRun.mpc` selects the plants).

Plants:

- ``paper``: the paper's vehicle under the Simulation 2-3 uncertainty (the time-varying plant
  of ``tot_control.scenarios.paper_plant`` and the eight constant corners of the eq. 46 box,
  with the wave disturbance ``4 sin 5t`` on 10-15 s); controllers designed on the nominal model
  with the declared bounds; ``T*`` is ``plan()``'s minimum time on the true 1-DOF plant (the
  nominal one for the time-varying plant);
- each coupled vehicle of :mod:`tot_vehicle` (rudder in; fin lag and rate limit if it has
  them), controlled with a yaw model fitted by ``tot_identify`` from one zig-zag log; ``T*``
  is the coupled minimum-time turn of ``tot_numeric.solve_min_time_turn`` (straight running at
  the end);
- each coupled vehicle behind a lagged, rate-limited fin with a flipped command sign
  (:data:`FINS`; the autopilot and the MPC: the tracking controllers do not model an
  actuator), with
  a model fitted from one command-only log with the actuator the fit identifies
  (:func:`benchmarks.autopilot_matrix.identified_model`: the fin's sign, lag and rate limit
  fitted with the coupled vehicle, the yaw model through it; nothing declared by hand);
  ``T*`` the actuator-aware coupled optimum;
- each truth tot did not write (:data:`TRUTH_PLANTS`, :mod:`benchmarks.truths`; the full run, not
  ``--quick``), flown as the plant itself (:func:`_truth_group`): the autopilot, SMC and ST-SMC on
  the yaw model fitted from one command-only zig-zag log, the MPC on the vehicle ``fit_vehicle``
  fits from a zig-zag and a turn log; ``T*`` the truth's own optimum (collocation on its own
  equations); the MPC's rows held to :data:`TRUTH_MPC_CRITERIA`.

Measured: arrival time (the heading enters the band and stays until the end), the settling time
(into 0.05 deg and 0.05 deg/s, both kept to the end), their ratios to ``T*`` (the optimum that
ends exactly at rest), the overshoot, the total variation per second in the hold (from the
arrival, and after the disturbance window, to the end: 20 s or more) of the command and of the
rudder acting, and the peak command. The acceptance checks (``docs/autopilot.md``) that apply
to the plants run are evaluated with their numbers (one that cannot be evaluated, e.g. without
a verified ``T*``, counts as failed); the coupled checks use the settling ratio; behind issue
19's fin (:data:`MPC_FIN`) the MPC's rows are held to :data:`MPC_CRITERIA`.
``--matrix`` runs issue 17's actuator matrix instead (:func:`execute_matrix`).
:func:`execute` writes ``OUT/autopilot/``: ``autopilot.jsonl`` (each simulation as it
finishes: what Ctrl-C keeps), ``autopilot.csv``, ``autopilot.json``, one figure per plant
(heading error, yaw rate and rudder against time, every controller run on it), ``report.md``.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tot_closedform.errors import DivergenceError

from . import interrupt
from .autopilot_matrix import SETTLE_BAND_DEG, settling_time
from .commands.options import say
from .engine import append_jsonl, progress_bar, start_jsonl
from .report import (
    SuitePart,
    environment,
    markdown_table,
    text_table,
    write_csv,
    write_json,
    write_report,
)

__all__ = ["AutopilotRun", "CONTROLLERS", "DEFAULT_TURNS", "MPC", "QUICK_MPC", "QUICK_TURNS",
           "Row", "TRUTH_PLANTS", "default_suite_part", "execute", "fin_label", "main",
           "preload", "truth_label"]


def fin_label(name: str, lag: float, rate_deg: float | None, sign: int) -> str:
    """The name of the plant group of vehicle ``name`` behind a fin of lag ``lag`` (s), rate
    limit ``rate_deg`` (deg/s, None: none) and command sign ``sign``."""
    rate = "no rate limit" if rate_deg is None else f"{rate_deg:g} deg/s"
    return f"{name} behind a {lag:g} s, {rate} fin, sign {sign:+d}"


def truth_label(name: str) -> str:
    """The name of the plant group of the truth ``name`` (:mod:`benchmarks.truths`)."""
    return f"truth {name}"


def is_truth_group(group: str) -> bool:
    """True for the plant group of a truth (:func:`truth_label`)."""
    return group.startswith("truth ")


CONTROLLERS = ("autopilot", "SMC plan", "ST-SMC plan", "SMC step")
"""The controllers on the paper's plants."""
MPC = "MPC"
"""The nonlinear MPC (:class:`tot_control.TimeOptimalMPC`), beside them on every coupled plant."""
MPC_FIN = (0.1, 30.0)
"""The fin of issue 19's MPC acceptance: (lag s, rate limit deg/s)."""
MPC_SETTLE_RATIO = 1.05  # the MPC's checks: settling within this many T*
DEFAULT_TURNS = (10.0, 45.0, 90.0, 180.0)
QUICK_TURNS = (45.0, 90.0)
QUICK_COUPLED = ("remus100_prestero",)
FINS = ((0.3, None, -1), (0.1, 30.0, -1), (0.3, 10.0, -1))
"""The fins of the actuator row set: (lag s, rate limit deg/s or None, command sign)."""
QUICK_FINS = ((0.3, None, -1),)
"""The quick set's fin: a lag the command-only fit identifies (the fit does not identify a rate
limit from the command alone: behind the rate-limited fins of :data:`FINS` the autopilot, flown
with the fitted lag only, fails its checks; docs/autopilot.md section 8)."""
QUICK_MPC = (fin_label(QUICK_COUPLED[0], *QUICK_FINS[0]),)
"""The plant groups the quick set runs the MPC on: one (its first compilation, about 1 min on a
fresh machine, is the quick part's largest cost), the vehicle behind the quick fin."""
SETTLE_RATIO = 1.15  # the coupled checks: settling within this many T*
TRUTH_PLANTS = ("stalling_remus", "crossflow_nps")
"""The truths tot did not write (:mod:`benchmarks.truths`), a plant group each in the full run
(:func:`_truth_group`; not in ``--quick``)."""
TRUTH_MPC_SETTLE_RATIO = 1.10  # issue 19 on the truths: settling within this many T*
HOLD = 20.0  # s simulated after the later of the plan's end and T*
STEPS_PER_SAMPLE = 10  # RK4 steps of the plant per controller sample


@dataclass(frozen=True)
class AutopilotRun:
    """What one run simulates.

    Attributes
    ----------
    coupled : dict of str to tot_vehicle.Vehicle
        The coupled plants (may be empty).
    turns : tuple of float
        Turn sizes (deg).
    paper : bool
        Include the paper's vehicle.
    quick : bool
        Of the paper's eight corners only two ("alpha+ a- b-", "alpha- a+ b+").
    sample_time : float
        Controller sample period (s).
    band_deg : float
        Arrival band (deg).
    fins : tuple of (float, float or None, int)
        The fins of the actuator row set, each behind every coupled vehicle (lag s, rate
        limit deg/s, command sign); empty: none.
    figures, progress : bool
    mpc : bool or tuple of str
        Run :class:`tot_control.TimeOptimalMPC` beside the other controllers on the coupled
        plants: ``True`` every one, ``False`` none, or the names of the plant groups to run it
        on (the default suite's part: one, :data:`QUICK_MPC`).
    truths : tuple of str
        The truths of :mod:`benchmarks.truths` to run, a plant group each
        (:func:`_truth_group`; the full command: :data:`TRUTH_PLANTS`); empty: none.
    """

    coupled: dict[str, Any]
    turns: tuple[float, ...] = DEFAULT_TURNS
    paper: bool = True
    quick: bool = False
    sample_time: float = 0.02
    band_deg: float = 0.5
    figures: bool = True
    progress: bool = True
    fins: tuple[tuple[float, float | None, int], ...] = FINS
    mpc: bool | tuple[str, ...] = True
    truths: tuple[str, ...] = ()


@dataclass(frozen=True)
class Row:
    """One simulation (SI units except where the name says deg)."""

    plant: str
    plant_group: str
    turn_deg: float
    controller: str
    model: str
    arrival_s: float
    t_star_s: float
    t_star_source: str
    ratio: float
    overshoot_deg: float
    hold_variation: float
    peak_command: float
    settling_s: float
    settling_ratio: float
    hold_rudder_variation: float
    command_units: str
    sample_time_s: float
    plan_derating: float
    notes: str = ""
    median_ms: float = math.nan
    """The MPC's wall time per call in the run (ms), median; nan for the other controllers."""
    p99_ms: float = math.nan
    """Its 99th percentile (ms)."""
    max_ms: float = math.nan
    """Its longest call (ms)."""
    warm_up_ms: float = math.nan
    """Its warm-up before the run (``TimeOptimalMPC.warm_up``: the cold solve; ms)."""
    fallbacks: int | None = None
    """Its samples that got the PTOS command (None: not the MPC)."""
    calls: int | None = None
    """Its samples (None: not the MPC)."""


@dataclass
class _Group:
    """The plants of one figure, with the model the controllers are designed on."""

    name: str
    model: Any
    model_source: str
    plants: dict[str, Any]
    t_star: Callable[[str, float], tuple[float, str]]
    bounds: Any
    derating: float | None
    lam: float
    eta: tuple[float, float]
    units: str  # "N m" or "deg" (a rudder model, shown in degrees)
    window_end: float = 0.0
    notes: list[str] = field(default_factory=list)
    controllers: tuple[str, ...] = CONTROLLERS
    vehicle: Any = None  # the coupled vehicle with its fin: the MPC's model
    mpc_plant: Any = None  # the plant the MPC commands (in the vehicle's command units)
    mpc: Any = None  # the TimeOptimalMPC, built on its first run
    mpc_model: str | None = None  # what the MPC is given (None: MPC_MODEL)


# ------------------------------------------------------------------ the groups
def _paper_group(quick: bool) -> _Group:
    from tot_closedform import plan
    from tot_closedform.model import YawModel
    from tot_control import corner_plants
    from tot_control.scenarios import PAPER_DERATING, paper_bounds, paper_model, paper_plant

    m = paper_model()
    plants: dict[str, Any] = {"paper time-varying": paper_plant(m)}
    corners = corner_plants(m)
    keys = sorted(corners)
    if quick:
        keys = ["alpha+ a- b-", "alpha- a+ b+"]
    for k in keys:
        plants[f"paper {k}"] = corners[k]
    cache: dict[tuple[str, float], float] = {}

    def t_star(pname: str, psi3: float) -> tuple[float, str]:
        key = (pname, psi3)
        if key not in cache:
            p = plants[pname]
            if p.alpha.amplitude or p.a.amplitude or p.b.amplitude:
                cache[key] = plan(m, 0.0, psi3).duration
            else:
                true = YawModel.from_coefficients(m.a * p.a.factor(0.0), m.b * p.b.factor(0.0),
                                                  m.alpha * p.alpha.factor(0.0), m.u_max,
                                                  m.u_min)
                cache[key] = plan(true, 0.0, psi3).duration
        src = ("plan(), nominal model" if pname.endswith("time-varying")
               else "plan(), true 1-DOF plant")
        return cache[key], src

    return _Group("paper", m, "the paper's model (nominal); bounds of Simulation 2-3",
                  plants, t_star, paper_bounds(m), PAPER_DERATING, 2.0, (0.5, 3.0), "N m",
                  window_end=15.0)


def _identified_model(vehicle: Any, notes: list[str]) -> tuple[Any, str, float]:
    """A yaw model of the coupled vehicle with the rudder as its input, fitted by tot_identify
    from one zig-zag log (20/20, or the fin limit if smaller; 60 s at 20 Hz), and the rudder
    angle per unit of the model's input (its input sign)."""
    from tot_identify import ZigZag, fit_yaw_model, synthesize_log

    amp = min(math.radians(20.0), vehicle.delta_max)
    log = synthesize_log(vehicle, ZigZag(amp, math.radians(20.0)), 60.0, rate=20.0,
                         name=f"{vehicle.name} zig-zag")
    dmax = vehicle.delta_max
    res = fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=dmax, u_min=-dmax,
                        name=f"{vehicle.name} identified")
    interrupt.checkpoint()  # Ipopt swallows Ctrl-C
    src = (f"a model identified from one {math.degrees(amp):.3g}/20 zig-zag log (tot_identify, "
           "60 s at 20 Hz)")
    if not res.success:
        notes.append(f"the fit is not a success by tot_identify's criteria, its model is "
                     f"used as fitted: {res.message}")
        src += ", fit flagged"
    m = res.model
    notes.append(f"identified a = {m.a:.4g} 1/rad, b = {m.b:.4g} 1/s, alpha = {m.alpha:.4g} "
                 f"s^2 (input: {res.input_sign:+d} x rudder)")
    return m, src, float(res.input_sign)


def _t_star_of(veh: Any, notes: list[str]) -> Callable[[str, float], tuple[float, str]]:
    """The coupled optimum ending straight (with the vehicle's actuator; solved with the command
    sign +1, which does not change it: benchmarks.autopilot_matrix.optimum), cached."""
    from tot_numeric import solve_min_time_turn

    cache: dict[float, tuple[float, str]] = {}
    act = veh.actuator
    solve_veh = veh if act is None or act.sign > 0 else veh.replace(actuator=act.replace(sign=1))

    def t_star(pname: str, psi3: float) -> tuple[float, str]:
        if psi3 not in cache:
            res = solve_min_time_turn(solve_veh, psi3, terminal="straight")
            interrupt.checkpoint()  # Ipopt ran: an interrupt it swallowed stops here
            if res.success:
                what = "coupled optimum (straight" + (", actuator-aware)" if act is not None
                                                      and act.has_state else ")")
                cache[psi3] = (float(res.duration), what)
            else:
                notes.append(f"coupled T* for {math.degrees(psi3):.0f} deg not verified: "
                             f"{res.message}")
                cache[psi3] = (math.nan, "coupled optimum failed")
        return cache[psi3]

    return t_star


def _with_mpc(g: _Group, vehicle: Any, mpc: bool | tuple[str, ...]) -> _Group:
    """``g`` with the MPC among its controllers when ``mpc`` selects it: its model is the
    coupled vehicle itself with the plant's fin (docs/mpc.md), the plant takes the vehicle's
    own command."""
    from tot_control import VehiclePlant

    if mpc is True or (mpc and g.name in mpc):
        g.controllers = (*g.controllers, MPC)
        g.vehicle = vehicle
        g.mpc_plant = VehiclePlant(vehicle, input="command")
    return g


def _coupled_groups(vehicles: dict[str, Any], mpc: bool | tuple[str, ...] = False
                    ) -> list[_Group]:
    """The coupled vehicles as given: with an ideal fin, the rudder zig-zag fit and all four
    controllers (the autopilot told the actuator is ideal) and the MPC (``mpc``,
    :func:`_with_mpc`); with a fin that has dynamics or a sign, a fin group
    (:func:`_fin_group`)."""
    from tot_closedform import Actuator
    from tot_control import UncertaintyBounds, VehiclePlant

    out = []
    for name, veh in vehicles.items():
        act = veh.actuator
        if act is not None and (act.has_state or act.sign != 1 or act.delay):
            out.append(_with_mpc(_fin_group(name, veh), veh, mpc))
            continue
        notes: list[str] = []
        model, src, per = _identified_model(veh, notes)
        # the four controllers command the model's input u (the rudder is per x u): the
        # autopilot's actuator is the ideal one of that input, the fitted sign folded into
        # the plant's rudder_per_input as for the others
        model = model.with_actuator(Actuator(sign=1, command_min=model.u_min,
                                             command_max=model.u_max))
        plant = VehiclePlant(veh, input="rudder", rudder_per_input=per)
        bounds = UncertaintyBounds.relative(model, alpha=0.2, a=0.5, b=0.5)
        c = model.u_max / model.alpha
        out.append(_with_mpc(_Group(name, model, src, {name: plant}, _t_star_of(veh, notes),
                                    bounds, None, 1.0, (0.2 * c, 1.0 * c), "deg",
                                    notes=notes), veh, mpc))
    return out


def _fin_label(name: str, veh: Any) -> str:
    act = veh.actuator
    return fin_label(name, act.time_constant, None if act.rate_limit is None
                     else math.degrees(act.rate_limit), act.sign)


def _fin_group(name: str, veh: Any) -> _Group:
    """A coupled vehicle behind its fin: the model fitted from one command-only log with the
    seam's actuator (benchmarks.autopilot_matrix.identified_model), the autopilot only, the
    plant taking the vehicle's own command."""
    from tot_control import UncertaintyBounds, VehiclePlant

    from .autopilot_matrix import identified_model

    notes: list[str] = []
    ident = identified_model(veh)
    model, fit, source = ident.model, ident.fit, ident.source
    interrupt.checkpoint()  # Ipopt swallows Ctrl-C
    label = _fin_label(name, veh)
    src = ("a model identified from one command-only zig-zag log (tot_identify, 60 s at 50 Hz, "
           f"noisy), its actuator: {source}")
    if not fit.success:
        notes.append("the fit is not a success by tot_identify's criteria, its model is used "
                     f"as fitted: {fit.message}")
    notes.append(f"identified a = {model.a:.4g} 1/rad, b = {model.b:.4g} 1/s, alpha = "
                 f"{model.alpha:.4g} s^2, input sign {fit.input_sign:+d}; the autopilot's "
                 f"actuator: {model.actuator.describe()} ({source})")
    bounds = UncertaintyBounds.relative(model, alpha=0.2, a=0.5, b=0.5)
    c = model.u_max / model.alpha
    return _Group(label, model, src, {label: VehiclePlant(veh)}, _t_star_of(veh, notes),
                  bounds, None, 1.0, (0.2 * c, 1.0 * c), "deg", notes=notes,
                  controllers=("autopilot",))


def _fin_groups(vehicles: dict[str, Any], fins: tuple[tuple[float, float | None, int], ...],
                mpc: bool | tuple[str, ...] = False) -> list[_Group]:
    """The actuator row set: each coupled vehicle (its own actuator replaced) behind each fin,
    the MPC beside the autopilot when ``mpc`` selects the group (:func:`_with_mpc`)."""
    from tot_closedform import Actuator

    out = []
    for name, veh in vehicles.items():
        for lag, rate, sign in fins:
            act = Actuator(sign=sign, time_constant=lag,
                           rate_limit=None if rate is None else math.radians(rate))
            fv = veh.replace(actuator=act)
            out.append(_with_mpc(_fin_group(name, fv), fv, mpc))
    return out


def _truth_group(name: str, mpc: bool | tuple[str, ...] = False) -> _Group:
    """A truth tot did not write (:mod:`benchmarks.truths`: a stalling fin, cubic yaw damping, a
    thrust loss in a turn, hull-integrated cross-flow; a lagged fin of the opposite sign), flown as
    the plant itself: the autopilot, SMC and ST-SMC on the yaw model fitted from one command-only
    zig-zag log (:func:`benchmarks.truths.fitted_yaw_model`; the autopilot with its fitted actuator:
    sign and lag; the trackers' rows reported, not checked), the MPC (``mpc``: as :func:`_with_mpc`
    selects) on the vehicle ``fit_vehicle`` fits from a zig-zag and a turn log
    (:func:`benchmarks.truths.fitted_vehicle`); ``T*`` the truth's own minimum-time turn
    (:func:`benchmarks.truths.min_time_turn`: collocation on its own equations, refined by shooting,
    verified by DOP853)."""
    from tot_control import UncertaintyBounds

    from .truths import PRIORS, fitted_vehicle, fitted_yaw_model, min_time_turn, truth

    v = truth(name)
    label = truth_label(name)
    notes: list[str] = []
    fit = fitted_yaw_model(v)
    interrupt.checkpoint()  # Ipopt swallows Ctrl-C
    model = fit.model
    src = ("a model identified from one command-only 20/20 zig-zag log of the truth "
           f"(tot_identify.fit_yaw_model, 80 s at 50 Hz, noisy), its actuator: "
           f"{model.actuator.describe()}")
    if not fit.success:
        notes.append("the yaw fit is not a success by tot_identify's criteria, its model is "
                     f"used as fitted: {fit.message}")
        src += ", fit flagged"
    notes.append(f"identified a = {model.a:.4g} 1/rad, b = {model.b:.4g} 1/s, alpha = "
                 f"{model.alpha:.4g} s^2, input sign {fit.input_sign:+d}")
    notes.append("SMC plan, ST-SMC plan, SMC step: designed on the same fitted yaw model, "
                 "commanding the truth's command (the fitted input); they do not model the "
                 f"truth's fin (a {v.fin_lag:g} s lag, the fitted actuator), the autopilot and "
                 "the MPC do: their rows are reported, not checked")
    cache: dict[float, tuple[float, str]] = {}

    def t_star(pname: str, psi3: float) -> tuple[float, str]:
        if psi3 not in cache:
            opt = min_time_turn(v, psi3)
            interrupt.checkpoint()
            if opt.success:
                cache[psi3] = (opt.duration, "the truth's own optimum (collocation, shooting, "
                                             "DOP853)")
            else:
                notes.append(f"the truth's T* for {math.degrees(psi3):g} deg not verified: "
                             f"{opt.message}")
                cache[psi3] = (math.nan, "the truth's own optimum failed")
        return cache[psi3]

    bounds = UncertaintyBounds.relative(model, alpha=0.2, a=0.5, b=0.5)
    c = model.u_max / model.alpha
    g = _Group(label, model, src, {label: v}, t_star, bounds, None, 1.0, (0.2 * c, 1.0 * c),
               "deg", notes=notes)
    if mpc is True or (mpc and label in mpc):
        vfit = fitted_vehicle(name)
        interrupt.checkpoint()
        if not vfit.success:
            notes.append("the vehicle fit is not a success by tot_identify's criteria, its "
                         f"model is used as fitted: {vfit.message}")
        g.controllers = (*g.controllers, MPC)
        g.vehicle = vfit.model
        g.mpc_plant = v
        g.mpc_model = ("the vehicle tot_identify.fit_vehicle fits from one zig-zag and one "
                       f"turn log of the truth (prior {PRIORS[name]}; "
                       "benchmarks.truths.fitted_vehicle)"
                       + ("" if vfit.success else ", fit flagged"))
    return g


# ------------------------------------------------------------------ one case
def _derated_plan(g: _Group, psi3: float) -> tuple[Any, float]:
    """The plan of the derated model, and the derating (the group's, or the largest feasible
    one for the declared bounds at the plan's own peak rate)."""
    from tot_closedform import plan
    from tot_control import feasible_derating

    m = g.model
    # an anti-damped model stays one only while its weaker brake outweighs the anti-damping,
    # b^2 / (4|a|) < k min(c_max, -c_min) (docs/model.md)
    k_low = 0.1
    if m.b > 0.0 and m.a < 0.0:
        k_low = max(k_low, 1.001 * m.b ** 2 / (4.0 * -m.a * min(m.c_max, -m.c_min)))
    if g.derating is not None:
        k = g.derating
    else:
        k = 1.0
        for _ in range(4):
            ref = plan(m.derated(k), 0.0, psi3)
            peak = max(abs(p.r_end) for p in ref.phases) if ref.phases else 0.0
            k_new = feasible_derating(m, g.bounds, max(peak, 1e-6))
            k = max(min(k_new, 1.0), k_low)
    return plan(m.derated(k), 0.0, psi3), k


def _controller(kind: str, g: _Group, ref: Any, psi3: float, h: float) -> tuple[Any, str]:
    from tot_control import SMC, STSMC, sampled_boundary_layer, smc_gain, stsmc_gains
    from tot_control.autopilot import TimeOptimalAutopilot

    m = g.model
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if kind == "autopilot":  # the model's actuator (None: ideal, declared as such)
            c: Any = TimeOptimalAutopilot(m, sample_time=h, uncertainty=(
                g.bounds if g.name == "paper" else None), actuator=m.actuator)
        elif kind == "ST-SMC plan":
            K1, K2 = stsmc_gains(m, g.bounds, g.eta[1], ref)
            c = STSMC(m, g.lam, K1, K2)
        else:
            if kind == "SMC plan":
                K = smc_gain(m, g.bounds, g.eta[0], ref)
            else:  # a step: the rates of a turn, no reference acceleration
                rs = np.linspace(0.0, max(m.terminal_rate_max, -m.terminal_rate_min), 200)
                K = smc_gain(m, g.bounds, g.eta[0], (rs, np.zeros_like(rs)))
            c = SMC(m, g.lam, K, phi=sampled_boundary_layer(m, g.bounds, K, h))
    for w in caught:
        if "actuator" in str(w.message):
            notes.append("gain exceeds the actuator headroom")
    return c, "; ".join(sorted(set(notes)))


MPC_OPTIONS: dict[str, Any] = {}
"""Extra keywords of every :class:`tot_control.TimeOptimalMPC` the run builds (none: its
defaults, the compiled solver and a time budget of one sample period; the tests give
``compile=False``)."""
MPC_MODEL = ("the coupled vehicle itself with the plant's fin (tot_vehicle, exact: "
             "TimeOptimalMPC's design, docs/mpc.md)")
"""What the MPC is given on every coupled plant (the other controllers: the group's model)."""


def _mpc_of(g: _Group, h: float) -> Any:
    """The group's :class:`tot_control.TimeOptimalMPC` on :attr:`_Group.vehicle` (built once;
    the first build of a vehicle's solver compiles it, about 1.5 min, then it is loaded from
    the cache)."""
    from tot_control import TimeOptimalMPC

    if g.mpc is None or g.mpc.sample_time != h:
        g.mpc = TimeOptimalMPC(g.vehicle, sample_time=h, **MPC_OPTIONS)
        interrupt.checkpoint()
    return g.mpc


def _run_case(g: _Group, pname: str, deg: float, kind: str, h: float, band: float
              ) -> tuple[Row, Any]:
    from tot_closedform import plan
    from tot_control import simulate

    psi3 = math.radians(deg)
    plant = g.plants[pname]
    # the derated plan only for the trackers of it (the step controllers' rows use the plan's
    # duration alone: an anti-damped model derated far enough is no longer a model at all)
    ref, k = _derated_plan(g, psi3) if kind.endswith("plan") else (plan(g.model, 0.0, psi3),
                                                                    math.nan)
    T, src = g.t_star(pname, psi3)
    t_end = max(ref.duration, T if math.isfinite(T) else 0.0, g.window_end) + HOLD
    model = g.model_source
    if kind == MPC:  # the vehicle's own command; the cold solve done before the run
        c, notes, plant, model = _mpc_of(g, h), "", g.mpc_plant, g.mpc_model or MPC_MODEL
        c.reset()
        c.clear_statistics()
        if not c.warm_up(0.0, 0.0, psi3):
            notes = "the warm-up's cold solve failed: the first sample solved cold"
        interrupt.checkpoint()
    else:
        c, notes = _controller(kind, g, ref, psi3, h)
    reference = ref if kind.endswith("plan") else psi3
    # the fields every row has, whatever the simulation gives
    case = dict(plant=pname, plant_group=g.name, turn_deg=deg, controller=kind,
                model=model, t_star_s=T, t_star_source=src,
                command_units="deg" if g.units == "deg" else "N m", sample_time_s=h,
                plan_derating=k if kind.endswith("plan") else math.nan)
    try:
        res = simulate(plant, c, reference, t_end, dt=h / STEPS_PER_SAMPLE, controller_dt=h,
                       band=band, metric_window=None)
    except DivergenceError as exc:  # (a closed loop that blows up is a result: it fails)
        nan = math.nan
        return Row(**case, arrival_s=nan, ratio=nan, overshoot_deg=nan, hold_variation=nan,
                   peak_command=nan, settling_s=nan, settling_ratio=nan,
                   hold_rudder_variation=nan,
                   notes="; ".join(x for x in (notes, f"diverged: {exc}") if x)), None
    timing: dict[str, Any] = {}
    if kind == MPC:
        interrupt.checkpoint()  # fatrop ran: an interrupt it swallowed stops here
        st = c.statistics
        timing = dict(median_ms=st.percentile_ms(50), p99_ms=st.percentile_ms(99),
                      max_ms=st.percentile_ms(100), fallbacks=st.fallbacks, calls=st.calls,
                      warm_up_ms=1e3 * st.warm_up_times[-1] if st.warm_up_times else math.nan)
        if st.reasons:
            notes = "; ".join(x for x in (notes, "fallbacks: " + ", ".join(
                f"{k} x{v}" for k, v in sorted(st.reasons.items()))) if x)
    m = res.metrics
    arr = m.arrival_time
    start = max(arr if math.isfinite(arr) else ref.duration, g.window_end)
    sel = res.t >= start
    span = float(res.t[-1] - start)
    # the rudder acting (the plant's state behind a fin), else the command
    acting = (res.x[:, res.state_names.index("delta")] if "delta" in res.state_names
              else res.u)

    def variation(x: np.ndarray) -> float:
        return float(np.sum(np.abs(np.diff(x[sel]))) / span) if span > 0 else math.nan

    scale = math.degrees(1.0) if g.units == "deg" else 1.0
    settle = settling_time(res.t, res.psi, res.r, psi3)
    ok_t = math.isfinite(T) and T > 0
    row = Row(**case, arrival_s=arr, ratio=arr / T if ok_t else math.nan,
              overshoot_deg=math.degrees(m.overshoot), hold_variation=variation(res.u) * scale,
              peak_command=m.peak_abs_u_cmd * scale, settling_s=settle,
              settling_ratio=settle / T if ok_t else math.nan,
              hold_rudder_variation=variation(acting) * scale, notes=notes, **timing)
    return row, res


# ------------------------------------------------------------------ checks
#: The stated criteria of each kind of plant (docs/autopilot.md), applied to EVERY plant run.
PAPER_CRITERIA = (
    "the autopilot arrives no later than SMC tracking the derated plan (every turn)",
    "no limit cycle in the hold: command variation after the disturbance window < 0.6 N m/s "
    "(1 % of the 60 N m range per s; every turn)",
)
COUPLED_CRITERIA = (
    f"the autopilot settles ({SETTLE_BAND_DEG:g} deg, {SETTLE_BAND_DEG:g} deg/s) within "
    f"{SETTLE_RATIO:g} T* (turns of 45 deg or more: on shorter ones the band's linear tail "
    "dominates, docs/autopilot.md section 6)",
    "overshoot <= 1 deg (every turn)",
    "rudder variation in the hold < 1 deg/s (every turn)",
)


#: Issue 19's acceptance of the MPC on a coupled plant behind the fin :data:`MPC_FIN` (every
#: turn): (criterion, the Row field, the limit, "<=" or "<"; "finite": the field is finite).
MPC_CRITERIA = (
    ("the MPC arrives within the band and stays", "arrival_s", math.inf, "finite"),
    (f"the MPC settles ({SETTLE_BAND_DEG:g} deg, {SETTLE_BAND_DEG:g} deg/s) within "
     f"{MPC_SETTLE_RATIO:g} T*", "settling_ratio", MPC_SETTLE_RATIO, "<="),
    ("the MPC overshoots at most 0.5 deg", "overshoot_deg", 0.5, "<="),
    ("the MPC's rudder varies by less than 1 deg/s in the hold", "hold_rudder_variation", 1.0,
     "<"),
    ("the MPC's median time per call <= 5 ms", "median_ms", 5.0, "<="),
    ("the MPC's 99th percentile time per call <= 15 ms", "p99_ms", 15.0, "<="),
    ("the MPC never falls back to the PTOS command", "fallbacks", 0, "<="),
)


#: Issue 19's acceptance on the mismatched truths (every turn): the settling within
#: :data:`TRUTH_MPC_SETTLE_RATIO` of the truth's own ``T*`` (the MPC on the fitted vehicle; its
#: overshoot, hold variation, times and fallbacks are reported, not checked there).
TRUTH_MPC_CRITERIA = (
    MPC_CRITERIA[0],
    (f"the MPC settles ({SETTLE_BAND_DEG:g} deg, {SETTLE_BAND_DEG:g} deg/s) within "
     f"{TRUTH_MPC_SETTLE_RATIO:g} T* (the truth's own)", "settling_ratio",
     TRUTH_MPC_SETTLE_RATIO, "<="),
)


def mpc_criteria_of(group: str) -> tuple[tuple[str, str, float, str], ...]:
    """The MPC's criteria on a plant group: :data:`TRUTH_MPC_CRITERIA` on a truth,
    :data:`MPC_CRITERIA` behind issue 19's fin (:func:`mpc_acceptance_applies`), none
    elsewhere (reported, not checked)."""
    if is_truth_group(group):
        return TRUTH_MPC_CRITERIA
    return MPC_CRITERIA if mpc_acceptance_applies(group) else ()


def mpc_acceptance_applies(group: str) -> bool:
    """True for a plant group behind issue 19's fin (:data:`MPC_FIN`, either command sign),
    where :data:`MPC_CRITERIA` apply; on the other coupled plants the MPC's rows are reported
    and not checked."""
    return f"behind a {MPC_FIN[0]:g} s, {MPC_FIN[1]:g} deg/s fin" in group


def criteria_of(group: str, mpc: bool = False) -> tuple[str, ...]:
    """The criteria of a plant group: the paper's plants, or a coupled vehicle (any: a preset,
    a vehicle file or a truth: the autopilot's are the same); with ``mpc`` (the MPC ran on it)
    the MPC's of :func:`mpc_criteria_of` too."""
    if group == "paper":
        return PAPER_CRITERIA
    return COUPLED_CRITERIA + (tuple(c[0] for c in mpc_criteria_of(group)) if mpc else ())


def _mpc_checks(plant: str, rows: list[Row], criteria: tuple[tuple[str, str, float, str], ...]
                ) -> list[tuple[str, str, bool | None, str]]:
    """The MPC's rows of one plant against ``criteria`` (:func:`mpc_criteria_of`), each over
    every turn."""
    out: list[tuple[str, str, bool | None, str]] = []
    for what, key, limit, op in criteria:
        vals = [(r.turn_deg, getattr(r, key)) for r in rows]
        missing = [d for d, v in vals if v is None or not math.isfinite(v)]
        if op == "finite":
            out.append((plant, what, not missing, "every turn" if not missing else
                        "not within the band at the end: " + ", ".join(f"{d:g} deg"
                                                                      for d in missing)))
            continue
        if missing:
            out.append((plant, what, None, "not measured: " + ", ".join(f"{d:g} deg"
                                                                        for d in missing)))
            continue
        bad = [(d, v) for d, v in vals if not (v <= limit if op == "<=" else v < limit)]
        worst = max(vals, key=lambda dv: dv[1])
        fmt = (lambda v: f"{v}") if key == "fallbacks" else (lambda v: f"{v:.3f}")
        out.append((plant, what, not bad, f"largest {fmt(worst[1])} ({worst[0]:g} deg turn)"
                    + (f"; over: {', '.join(f'{d:g} deg: {fmt(v)}' for d, v in bad)}"
                       if bad else "")))
    return out


def _checks(rows: list[Row]) -> list[tuple[str, str, bool | None, str]]:
    """``(plant, criterion, passed or None when it could not be evaluated, the numbers)``: each
    plant run against its group's criteria (:func:`criteria_of`), none left out."""
    out: list[tuple[str, str, bool | None, str]] = []
    for plant in dict.fromkeys(r.plant for r in rows):
        mine = [r for r in rows if r.plant == plant]
        ap = [r for r in mine if r.controller == "autopilot"]
        mpc = [r for r in mine if r.controller == MPC]
        group = mine[0].plant_group
        crit = criteria_of(group, bool(mpc))
        if not ap:
            out += [(plant, c, None, "no autopilot simulation") for c in crit]
            continue
        if group == "paper":
            later, n = [], 0
            for r in ap:
                smc = [s for s in mine if s.turn_deg == r.turn_deg and s.controller == "SMC plan"]
                if not smc:
                    continue
                n += 1
                if not (math.isfinite(r.arrival_s) and (not math.isfinite(smc[0].arrival_s)
                                                        or r.arrival_s <= smc[0].arrival_s)):
                    later.append(f"{r.turn_deg:g} deg: {r.arrival_s:.3f} s vs "
                                 f"{smc[0].arrival_s:.3f} s")
            out.append((plant, crit[0], not later if n else None,
                        f"{n} turn(s)" + (f"; later: {', '.join(later)}" if later else "")))
            tv = [r.hold_variation for r in ap]
            ok = all(math.isfinite(x) for x in tv)
            out.append((plant, crit[1], (max(tv) < 0.6) if ok else None,
                        f"largest {max(tv):.3g} N m/s" if ok else "not measured (diverged)"))
            continue
        lab = "" if "identified" in mine[0].model else " (model: not an identified one)"
        long_ = [r for r in ap if r.turn_deg >= 45.0]
        ratios = [r.settling_ratio for r in long_]
        if not long_:
            out.append((plant, crit[0] + lab, True, "not applicable: no turn of 45 deg or more"))
        elif all(math.isfinite(x) for x in ratios):
            out.append((plant, crit[0] + lab, max(ratios) <= SETTLE_RATIO,
                        ", ".join(f"{r.turn_deg:g} deg: {r.settling_ratio:.3f}" for r in long_)))
        else:
            out.append((plant, crit[0] + lab, None, "T* unavailable or no arrival: "
                        + ", ".join(f"{r.turn_deg:g} deg: {_fmt(r.settling_ratio)}"
                                   for r in long_)))
        for c, values, limit, unit in ((crit[1], [r.overshoot_deg for r in ap], 1.0, "deg"),
                                       (crit[2], [r.hold_rudder_variation for r in ap], 1.0,
                                        "deg/s")):
            if not all(math.isfinite(x) for x in values):
                out.append((plant, c + lab, None, "not measured (diverged)"))
                continue
            worst = max(range(len(ap)), key=lambda i, v=values: v[i])
            ok = values[worst] <= limit if unit == "deg" else values[worst] < limit
            out.append((plant, c + lab, ok, f"largest {values[worst]:.3f} {unit} "
                                            f"({ap[worst].turn_deg:g} deg turn)"))
        if mpc:
            out += _mpc_checks(plant, mpc, mpc_criteria_of(group))
    return out


# ------------------------------------------------------------------ output
def _fmt(x: float, nd: int = 3) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{nd}f}"


@dataclass(frozen=True)
class GroupTable:
    """The table of one plant group: ``title``, ``columns``, ``rows`` of cells and the
    ``notes`` printed under it."""

    title: str
    columns: tuple[Any, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...]


def group_tables(rows: list[Row]) -> list[GroupTable]:
    """One table per plant group; the peak command is in the CSV/JSON, the notes under each
    table."""
    out = []
    for grp in dict.fromkeys(r.plant_group for r in rows):
        mine = [r for r in rows if r.plant_group == grp]
        u = mine[0].command_units
        several = len({r.plant for r in mine}) > 1
        behind_fin = any(r.hold_rudder_variation != r.hold_variation for r in mine
                         if math.isfinite(r.hold_variation))
        with_mpc = any(r.controller == MPC for r in mine)
        cols = (("plant",) if several else ()) + (
            ("turn deg", "right"), "controller", ("T* s", "right"), ("arrival/T*", "right"),
            ("settling/T*", "right"), ("overshoot deg", "right"),
            (f"hold var. {u}/s", "right")) + (
            (("rudder var. deg/s", "right"),) if behind_fin else ()) + (
            (("median ms", "right"), ("p99 ms", "right"), ("warm-up ms", "right"),
             ("fallbacks", "right")) if with_mpc else ())
        cells = []
        notes: dict[str, list[str]] = {}
        for r in mine:
            c = [f"{r.turn_deg:g}", r.controller, _fmt(r.t_star_s), _fmt(r.ratio),
                 _fmt(r.settling_ratio), _fmt(r.overshoot_deg, 2), _fmt(r.hold_variation, 3)]
            if behind_fin:
                c.append(_fmt(r.hold_rudder_variation, 3))
            if with_mpc:
                c += [_fmt(r.median_ms, 2), _fmt(r.p99_ms, 2), _fmt(r.warm_up_ms, 1),
                      "-" if r.fallbacks is None else f"{r.fallbacks}/{r.calls}"]
            cells.append(tuple(([r.plant[len(grp):].strip() or r.plant] if several else []) + c))
            if r.notes:
                lst = notes.setdefault(r.notes, [])
                if r.controller not in lst:
                    lst.append(r.controller)
        lines = []
        ks = [r.plan_derating for r in mine if math.isfinite(r.plan_derating)]
        if ks:
            rng = f"{min(ks):.3g}" if max(ks) - min(ks) < 5e-4 else f"{min(ks):.3g}-{max(ks):.3g}"
            lines.append(f"plans derated to k = {rng} (the torque bounds the tracked plan is "
                         "computed with, as a fraction of the actuator's)")
        lines += [f"{', '.join(who)}: {k}" for k, who in notes.items()]
        mpc_model = next((r.model for r in mine if r.controller == MPC), MPC_MODEL)
        if with_mpc:
            lines.append(f"{MPC}: designed on {mpc_model}; times: wall time per call in this "
                         "run (median, 99th percentile), the warm-up (the cold solve, before "
                         "the run) apart; fallbacks: samples given the PTOS command / samples")
        title = mine[0].model if not with_mpc else (
            f"{mine[0].model}; {MPC}: " + ("the coupled vehicle with the plant's fin"
                                           if mpc_model == MPC_MODEL else mpc_model))
        out.append(GroupTable(f"{grp} (model: {title})", cols, tuple(cells), tuple(lines)))
    return out


def trace_labels(traces: dict[str, Any]) -> dict[str, str]:
    """The legend label of each controller's trace; one that lies on an earlier one (heading
    and command equal to 1e-9 over the whole run: SMC and ST-SMC tracking the same plan, when
    neither leaves its boundary layer) says so instead of hiding under it."""
    out: dict[str, str] = {}
    for kind, res in traces.items():
        same = next((k for k, r in traces.items() if k in out and r.t.shape == res.t.shape
                     and np.allclose(r.psi, res.psi, rtol=0, atol=1e-9)
                     and np.allclose(r.u, res.u, rtol=0, atol=1e-9 * max(
                         1.0, float(np.max(np.abs(r.u)))))), None)
        out[kind] = kind if same is None else f"{kind} (on {same}'s line)"
    return out


def _figure(g: _Group, pname: str, rows: list[Row], traces: dict[str, Any], out: Path) -> Path:
    """The figure of one plant: the traces of the turn nearest 90 deg (heading error, yaw rate,
    rudder or command against time; every controller run on it, the MPC included), the
    arrival over ``T*``, the hold variation and the MPC's time per call against the turn."""
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 3, figsize=(16, 8.5))
    # a rudder model's input may be minus the rudder (tot_identify's input sign): draw the
    # rudder angle itself (the MPC commands the vehicle's own fin: its rudder is its command)
    per = float(getattr(g.plants[pname], "rudder_per_input", 1.0))
    scale = math.degrees(per) if g.units == "deg" else 1.0
    ucol = "rudder angle (deg)" if g.units == "deg" else "command (N m)"
    kinds = (*CONTROLLERS, MPC)
    colors = dict(zip(kinds, ("tab:red", "tab:blue", "tab:green", "tab:gray", "tab:purple"),
                      strict=True))
    styles = dict(zip(kinds, ("-", "-", (0, (4, 3)), ":", (0, (6, 2, 1, 2))), strict=True))
    markers = {k: {"marker": m, "ms": ms, "mfc": "none" if hollow else colors[k], "ls": "-"}
               for k, m, ms, hollow in zip(kinds, "osvD^", (6, 11, 5, 8, 7),
                                           (False, True, False, True, False), strict=True)}
    labels = trace_labels(traces)
    turn = None
    zoom = axs[0, 0].inset_axes([0.45, 0.12, 0.52, 0.45])  # the arrival, at the band's scale
    for kind, res in traces.items():
        turn = res.target
        err = np.degrees(res.psi - res.target)
        for ax in (axs[0, 0], zoom):
            ax.plot(res.t, err, color=colors[kind], ls=styles[kind], lw=1.2,
                    label=labels[kind])
        axs[0, 1].plot(res.t, np.degrees(res.r), color=colors[kind], ls=styles[kind], lw=1.0,
                       label=labels[kind])
        if "delta" in res.state_names:  # behind a fin: the rudder acting
            axs[0, 2].plot(res.t, np.degrees(res.x[:, res.state_names.index("delta")]),
                           color=colors[kind], ls=styles[kind], lw=0.9, label=labels[kind])
        else:
            k_scale = math.degrees(1.0) if kind == MPC else scale
            axs[0, 2].step(res.t, res.u * k_scale, where="post", color=colors[kind],
                           ls=styles[kind], lw=0.9, label=labels[kind])
    axs[0, 0].axhline(0.0, color="k", lw=0.5)  # the whole turn: no data clipped
    mine = [r for r in rows if r.plant == pname]
    if traces:
        t_end = max(float(r.t[-1]) for r in traces.values())
        arr = [r.arrival_s for r in mine if math.isfinite(r.arrival_s)
               and turn is not None and abs(math.radians(r.turn_deg) - turn) < 1e-9]
        t0 = 0.7 * min(arr) if arr else 0.5 * t_end
        zoom.set_xlim(t0, t_end)
        zoom.set_ylim(-2.0, 2.0)
        zoom.axhline(0.0, color="k", lw=0.5)
        zoom.set_title("zoom: +-2 deg", fontsize=8)
        zoom.tick_params(labelsize=8)
        zoom.grid(alpha=0.3)
    for ax, ylab in ((axs[0, 0], "heading - target (deg)"), (axs[0, 1], "yaw rate (deg/s)"),
                     (axs[0, 2], ucol)):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylab)
    ttl = f"{math.degrees(turn):.0f} deg turn" if turn is not None else ""
    axs[0, 0].set_title(f"{pname}: {ttl}", fontsize=9)
    for kind in kinds:
        rr = [r for r in mine if r.controller == kind]
        turns = sorted({r.turn_deg for r in rr})
        if not turns:
            continue
        ratio, tvs = [], []
        for d in turns:
            r = next(x for x in rr if x.turn_deg == d)
            ratio.append(r.ratio if math.isfinite(r.ratio) else r.arrival_s)
            tvs.append(r.hold_rudder_variation)
        # one marker per controller, hollow ones larger: equal values stay visible (SMC and
        # ST-SMC on the same plan often coincide)
        mk = markers[kind]
        axs[1, 0].plot(turns, ratio, color=colors[kind], label=kind, **mk)
        axs[1, 1].semilogy(turns, np.maximum(tvs, 1e-6), color=colors[kind], label=kind, **mk)
        if kind == MPC:
            axs[1, 2].plot(turns, [r.median_ms for r in rr], color=colors[kind],
                           label="MPC median", **mk)
            axs[1, 2].plot(turns, [r.p99_ms for r in rr], color=colors[kind], lw=0.8,
                           label="MPC 99th percentile", **{**mk, "ls": ":", "mfc": "none"})
            axs[1, 2].axhline(1e3 * g.mpc.sample_time if g.mpc is not None else 20.0,
                              color="k", lw=0.6, ls="--", label="sample period")
    have_ratio = any(math.isfinite(r.ratio) for r in mine)
    axs[1, 0].set_xlabel("turn (deg)")
    axs[1, 0].set_ylabel("arrival / T* (-)" if have_ratio else "arrival (s)")
    if have_ratio:
        axs[1, 0].axhline(1.0, color="k", lw=0.5)
    axs[1, 1].set_xlabel("turn (deg)")
    axs[1, 1].set_ylabel("rudder variation in the hold (deg/s)" if g.units == "deg"
                         else "command variation in the hold (N m/s)")
    axs[1, 2].set_xlabel("turn (deg)")
    axs[1, 2].set_ylabel("MPC wall time per call (ms)")
    if not any(r.controller == MPC for r in mine):
        axs[1, 2].set_axis_off()
    for a in axs.ravel():
        if not a.axison:
            continue
        a.grid(alpha=0.3, which="both")
        if a is axs[0, 0]:  # above the zoom, clear of the curves (they end at 0 on the top)
            a.legend(fontsize=8, loc="center right", bbox_to_anchor=(1.0, 0.76))
        else:
            a.legend(fontsize=8)
    src = g.model_source + (f"; {MPC}: " + (g.mpc_model or "the coupled vehicle with the "
                                                        "plant's fin")
                            if MPC in g.controllers else "")
    import textwrap

    fig.suptitle(textwrap.fill(f"tot-bench autopilot, {pname}: model = {src}", 190),
                 fontsize=10)
    fig.tight_layout()
    from .plots import save_figure

    slug = "".join(c if c.isalnum() or c in "-_+" else "_" for c in pname)
    return save_figure(fig, out / f"autopilot_{slug}.png")


# ------------------------------------------------------------------ the run
def _groups(cfg: AutopilotRun, console: Any) -> list[_Group]:
    groups = [_paper_group(cfg.quick)] if cfg.paper else []
    if cfg.coupled:
        say(console, "autopilot: preparing the coupled plants (a zig-zag log, its fit) ...")
        groups.extend(_coupled_groups(cfg.coupled, cfg.mpc))
        if cfg.fins:
            say(console, "autopilot: the coupled plants behind a lagged, rate-limited fin with "
                         "a flipped sign (a command-only log each, its fit) ...")
            groups.extend(_fin_groups(cfg.coupled, cfg.fins, cfg.mpc))
    if cfg.truths:
        say(console, "autopilot: the truths tot did not write (a zig-zag log each, its yaw "
                     "fit; with the MPC a turn log too, the vehicle fit) ...")
        groups.extend(_truth_group(n, cfg.mpc) for n in cfg.truths)
    return groups


def _load_average() -> float | None:
    """The 1-minute load average, None where the platform has none."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


def preload() -> None:
    """Import every module the run needs before it starts (:func:`benchmarks.runner.preload`
    says why: a Ctrl-C inside an import would end the process by SIGINT, not exit 130)."""
    import tot_control.autopilot  # noqa: F401
    import tot_control.scenarios  # noqa: F401
    import tot_identify  # noqa: F401
    import tot_numeric  # noqa: F401
    import tot_vehicle  # noqa: F401

    from . import plots  # noqa: F401 - pyplot too


def execute(cfg: AutopilotRun, out: Path, console: Any, command: str) -> Any:
    """Run ``cfg``, print the tables and checks, write ``out/autopilot/``; returns a
    :class:`benchmarks.report.SuitePart`. Each simulation is appended to ``autopilot.jsonl``
    as it finishes; after Ctrl-C nothing else is written."""
    preload()
    if cfg.truths:  # their T* is verified by DOP853 of scipy
        import scipy.integrate  # noqa: F401

        from . import truths  # noqa: F401
    t0 = time.perf_counter()
    load0 = _load_average()
    d = out / "autopilot"
    jsonl = start_jsonl(d / "autopilot.jsonl")
    turns, h = tuple(cfg.turns), float(cfg.sample_time)
    band = math.radians(cfg.band_deg)
    say(console, f"autopilot: turns {', '.join(f'{x:g}' for x in turns)} deg, sample period "
                 f"{h * 1e3:g} ms, arrival band {cfg.band_deg:g} deg")
    groups = _groups(cfg, console)
    cases = [(g, pn, deg, k) for g in groups for pn in g.plants for deg in turns
             for k in g.controllers]
    rows: list[Row] = []
    traces: dict[str, dict[str, Any]] = {pn: {} for g in groups for pn in g.plants}
    trace_turn = min(turns, key=lambda x: abs(x - 90.0))
    what = f"autopilot: {len(cases)} simulations"
    if not cfg.progress or not console.is_terminal:
        say(console, what + " ...")
    with progress_bar(console, len(cases), what, cfg.progress) as prog:
        task = prog.add_task(what, total=len(cases))
        for g, pn, deg, kind in cases:
            row, res = _run_case(g, pn, deg, kind, h, band)
            append_jsonl(jsonl, {"key": f"{pn} {deg:g} {kind}", **asdict(row)})
            rows.append(row)
            if deg == trace_turn and res is not None:
                traces[pn][kind] = res
            prog.update(task, advance=1, description=f"autopilot: {pn} {deg:g} deg {kind}")
    say(console, "arrival: the heading is within the band from then to the end; hold: from "
                 f"the arrival (and the end of the disturbance window) to the end, {HOLD:g} s "
                 "or more")
    report: list[str] = []
    for gt in group_tables(rows):
        console.print(text_table(gt.title, gt.columns, gt.rows))
        for line in gt.notes:
            say(console, f"  {line}")
        report += [f"## {gt.title}", "", *markdown_table(gt.columns, gt.rows), "",
                   *(f"- {line}" for line in gt.notes), ""]
    for g in groups:
        say(console, f"{g.name}: controllers designed on {g.model_source}")
        for n in g.notes:
            say(console, f"  note: {n}")
        report += [f"{g.name}: controllers designed on {g.model_source}.", "",
                   *(f"- {n}" for n in g.notes), ""]
    load = (load0, _load_average())
    if any(r.controller == MPC for r in rows):  # the MPC's times hang on the machine's load
        line = (f"the MPC's times per call: wall time on {os.cpu_count()} logical CPU(s), "
                "1-minute load average " + " at the start, ".join(
                    "unknown" if x is None else f"{x:.2f}" for x in load) + " at the end")
        say(console, line)
        report += [f"{line}.", ""]
    checks, failures = [], []
    report += ["## Checks, per plant", ""]
    last = None
    for plant, what_, ok, numbers in _checks(rows):
        if plant != last:
            say(console, f"checks of {plant}:")
            report += ["", f"{plant}:", ""]
            last = plant
        tag = "not evaluated" if ok is None else ("PASS" if ok else "FAIL")
        say(console, f"  check {tag}: {what_}: {numbers}",
            "green" if ok else ("red" if ok is False else "yellow"))
        checks.append(f"{plant}: {what_}")
        if not ok:  # one that cannot be evaluated is not a pass
            failures.append(f"{plant}: {what_}: {numbers}"
                            + (" (not evaluated)" if ok is None else ""))
        report.append(f"- check {tag}: {what_}: {numbers}")
    env = environment()
    meta = {"command": command, "environment": env, "turns_deg": list(turns),
            "load_average_1min": list(load),
            "sample_time_s": h, "band_deg": cfg.band_deg,
            "groups": {g.name: {"model": g.model_source, "notes": g.notes,
                                "plants": list(g.plants)} for g in groups}}
    flat = [asdict(r) for r in rows]
    tables = [write_csv(d / "autopilot.csv", flat),
              write_json(d / "autopilot.json", {"meta": meta, "rows": flat}), jsonl]
    figures = ([_figure(g, pn, rows, traces[pn], d) for g in groups for pn in g.plants]
               if cfg.figures else [])
    wall = time.perf_counter() - t0
    rep = write_report(d, title="tot-bench autopilot: the time-optimal autopilot against SMC "
                       "and ST-SMC tracking", env=env, command=command, wall_s=wall,
                       summary=None, figures=figures, tables=tables, failures=failures,
                       checks=checks, extra=report)
    say(console, f"wrote {d}/report.md, autopilot.csv, autopilot.json, autopilot.jsonl"
                 + (", *.png" if figures else "") + f"  ({len(rows)} simulations, "
                 f"{wall:.1f} s)")
    summary = [line for gt in group_tables(rows)
               for line in (f"{gt.title}:", "", *markdown_table(gt.columns, gt.rows), "")]
    return SuitePart(name="autopilot", checks=tuple(checks), failures=tuple(failures),
                     tables=tuple(tables), figures=tuple(figures), report=rep,
                     summary=tuple(summary), wall_s=wall)


def default_suite_part(out: Path, console: Any, command: str, progress: bool = True) -> Any:
    """The quick autopilot part of the default ``tot-bench`` suite (``autopilot --quick``):
    the paper's time-varying plant and two corners, REMUS 100 (Prestero) and REMUS behind a
    0.3 s fin (no rate limit) of sign -1, turns of 45 and 90 deg, the MPC on the latter only
    (:data:`QUICK_MPC`); a :class:`benchmarks.report.SuitePart`."""
    from tot_vehicle import Vehicle

    cfg = AutopilotRun(coupled={n: Vehicle.preset(n) for n in QUICK_COUPLED},
                       turns=QUICK_TURNS, quick=True, progress=progress, fins=QUICK_FINS,
                       mpc=QUICK_MPC)
    return execute(cfg, out, console, command)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.autopilot ...`` is ``tot-bench autopilot ...``."""
    from .cli import module_main

    return module_main("autopilot", argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
