"""The work of ``tot-bench autopilot`` (``benchmarks/commands/autopilot.py`` is the command):
the time-optimal autopilot against SMC / ST-SMC tracking and a step.

For each plant and each turn (10-180 deg by default), four controllers, all sampled at the
same period (20 ms by default), each given the same planning model of the plant:

- ``autopilot``: :class:`tot_control.autopilot.TimeOptimalAutopilot` on a step command;
- ``SMC plan``: SMC (boundary layer sized for the sample period) tracking the plan of the
  derated model (``tot_closedform.plan``);
- ``ST-SMC plan``: super-twisting SMC (implicit discretisation) tracking the same plan;
- ``SMC step``: the same SMC on the step command.

Plants:

- ``paper``: the paper's vehicle under the Simulation 2-3 uncertainty (the time-varying plant
  of ``tot_control.scenarios.paper_plant`` and the eight constant corners of the eq. 46 box,
  with the wave disturbance ``4 sin 5t`` on 10-15 s); controllers designed on the nominal model
  with the declared bounds; ``T*`` is ``plan()``'s minimum time on the true 1-DOF plant (the
  nominal one for the time-varying plant);
- each coupled vehicle of :mod:`tot_vehicle` (rudder in; fin lag and rate limit if it has
  them), controlled with a yaw model fitted by ``tot_identify`` from one zig-zag log; ``T*``
  is the coupled minimum-time turn of ``tot_numeric.solve_min_time_turn`` (straight running at
  the end).

Measured: arrival time (the heading enters the band and stays until the end), its ratio to
``T*``, the overshoot, the command's total variation per second in the hold (from the arrival,
and after the disturbance window, to the end: 20 s or more) and the peak command. The
acceptance checks (``docs/autopilot.md``) that apply to the plants run are evaluated with their
numbers (one that cannot be evaluated, e.g. without a verified ``T*``, counts as failed).
:func:`execute` writes ``OUT/autopilot/``: ``autopilot.jsonl`` (each simulation as it
finishes: what Ctrl-C keeps), ``autopilot.csv``, ``autopilot.json``, one figure per plant
group, ``report.md``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tot_closedform.errors import DivergenceError

from . import interrupt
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

__all__ = ["AutopilotRun", "CONTROLLERS", "DEFAULT_TURNS", "QUICK_TURNS", "Row",
           "default_suite_part", "execute", "main", "preload"]

CONTROLLERS = ("autopilot", "SMC plan", "ST-SMC plan", "SMC step")
DEFAULT_TURNS = (10.0, 45.0, 90.0, 180.0)
QUICK_TURNS = (45.0, 90.0)
QUICK_COUPLED = ("remus100_prestero",)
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
    figures, progress : bool
    """

    coupled: dict[str, Any]
    turns: tuple[float, ...] = DEFAULT_TURNS
    paper: bool = True
    quick: bool = False
    sample_time: float = 0.02
    band_deg: float = 0.5
    figures: bool = True
    progress: bool = True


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
    command_units: str
    sample_time_s: float
    plan_derating: float
    notes: str = ""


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
    actuator: dict[str, float] = field(default_factory=dict)  # what the autopilot is told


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


def _coupled_groups(vehicles: dict[str, Any]) -> list[_Group]:
    from tot_control import UncertaintyBounds, VehiclePlant
    from tot_numeric import solve_min_time_turn

    out = []
    for name, veh in vehicles.items():
        notes: list[str] = []
        model, src, per = _identified_model(veh, notes)
        plant = VehiclePlant(veh, input="rudder", rudder_per_input=per)
        cache: dict[float, tuple[float, str]] = {}

        def t_star(pname: str, psi3: float, veh: Any = veh,
                   cache: dict[float, tuple[float, str]] = cache,
                   notes: list[str] = notes) -> tuple[float, str]:
            if psi3 not in cache:
                res = solve_min_time_turn(veh, psi3, terminal="straight")
                interrupt.checkpoint()  # Ipopt ran: an interrupt it swallowed stops here
                if res.success:
                    cache[psi3] = (float(res.duration), "coupled optimum (straight)")
                else:
                    notes.append(f"coupled T* for {math.degrees(psi3):.0f} deg not verified: "
                                 f"{res.message}")
                    cache[psi3] = (math.nan, "coupled optimum failed")
            return cache[psi3]

        bounds = UncertaintyBounds.relative(model, alpha=0.2, a=0.5, b=0.5)
        c = model.u_max / model.alpha
        act: dict[str, float] = {}
        if veh.T_delta is not None:
            act["actuator_lag"] = veh.T_delta
        if veh.delta_rate_max is not None:
            act["actuator_rate_limit"] = veh.delta_rate_max / abs(plant.rudder_per_input)
        out.append(_Group(name, model, src, {name: plant}, t_star, bounds, None, 1.0,
                          (0.2 * c, 1.0 * c), "deg", notes=notes, actuator=act))
    return out


# ------------------------------------------------------------------ one case
def _derated_plan(g: _Group, psi3: float) -> tuple[Any, float]:
    """The plan of the derated model, and the derating (the group's, or the largest feasible
    one for the declared bounds at the plan's own peak rate)."""
    from tot_closedform import plan
    from tot_control import feasible_derating

    m = g.model
    if g.derating is not None:
        k = g.derating
    else:
        k = 1.0
        for _ in range(4):
            ref = plan(m.derated(k), 0.0, psi3)
            peak = max(abs(p.r_end) for p in ref.phases) if ref.phases else 0.0
            k_new = feasible_derating(m, g.bounds, max(peak, 1e-6))
            k = max(min(k_new, 1.0), 0.1)
    return plan(m.derated(k), 0.0, psi3), k


def _controller(kind: str, g: _Group, ref: Any, psi3: float, h: float) -> tuple[Any, str]:
    from tot_control import SMC, STSMC, sampled_boundary_layer, smc_gain, stsmc_gains
    from tot_control.autopilot import TimeOptimalAutopilot

    m = g.model
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if kind == "autopilot":
            c: Any = TimeOptimalAutopilot(m, sample_time=h, uncertainty=(
                g.bounds if g.name == "paper" else None), **g.actuator)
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


def _run_case(g: _Group, pname: str, deg: float, kind: str, h: float, band: float
              ) -> tuple[Row, Any]:
    from tot_control import simulate

    psi3 = math.radians(deg)
    plant = g.plants[pname]
    ref, k = _derated_plan(g, psi3)
    T, src = g.t_star(pname, psi3)
    t_end = max(ref.duration, T if math.isfinite(T) else 0.0, g.window_end) + HOLD
    c, notes = _controller(kind, g, ref, psi3, h)
    reference = ref if kind.endswith("plan") else psi3
    # the fields every row has, whatever the simulation gives
    case = dict(plant=pname, plant_group=g.name, turn_deg=deg, controller=kind,
                model=g.model_source, t_star_s=T, t_star_source=src,
                command_units="deg" if g.units == "deg" else "N m", sample_time_s=h,
                plan_derating=k if kind.endswith("plan") else math.nan)
    try:
        res = simulate(plant, c, reference, t_end, dt=h / STEPS_PER_SAMPLE, controller_dt=h,
                       band=band, metric_window=None)
    except DivergenceError as exc:  # (a closed loop that blows up is a result: it fails)
        nan = math.nan
        return Row(**case, arrival_s=nan, ratio=nan, overshoot_deg=nan, hold_variation=nan,
                   peak_command=nan,
                   notes="; ".join(x for x in (notes, f"diverged: {exc}") if x)), None
    m = res.metrics
    arr = m.arrival_time
    start = max(arr if math.isfinite(arr) else ref.duration, g.window_end)
    sel = res.t >= start
    span = float(res.t[-1] - start)
    tv = float(np.sum(np.abs(np.diff(res.u[sel]))) / span) if span > 0 else math.nan
    scale = math.degrees(1.0) if g.units == "deg" else 1.0
    row = Row(**case, arrival_s=arr, ratio=arr / T if math.isfinite(T) and T > 0 else math.nan,
              overshoot_deg=math.degrees(m.overshoot), hold_variation=tv * scale,
              peak_command=m.peak_abs_u_cmd * scale, notes=notes)
    return row, res


# ------------------------------------------------------------------ checks
#: The stated criteria of each kind of plant (docs/autopilot.md), applied to EVERY plant run.
PAPER_CRITERIA = (
    "the autopilot arrives no later than SMC tracking the derated plan (every turn)",
    "no limit cycle in the hold: command variation after the disturbance window < 0.6 N m/s "
    "(1 % of the 60 N m range per s; every turn)",
)
COUPLED_CRITERIA = (
    "the autopilot arrives within 1.10 T* (turns of 45 deg or more: on shorter ones the "
    "band's linear tail dominates, docs/autopilot.md section 6)",
    "overshoot <= 1 deg (every turn)",
    "rudder variation in the hold < 1 deg/s (every turn)",
)


def criteria_of(group: str) -> tuple[str, ...]:
    """The criteria of a plant group: the paper's plants, or a coupled vehicle (any: a preset
    or a vehicle file)."""
    return PAPER_CRITERIA if group == "paper" else COUPLED_CRITERIA


def _checks(rows: list[Row]) -> list[tuple[str, str, bool | None, str]]:
    """``(plant, criterion, passed or None when it could not be evaluated, the numbers)``: each
    plant run against its group's criteria (:func:`criteria_of`), none left out."""
    out: list[tuple[str, str, bool | None, str]] = []
    for plant in dict.fromkeys(r.plant for r in rows):
        mine = [r for r in rows if r.plant == plant]
        ap = [r for r in mine if r.controller == "autopilot"]
        group = mine[0].plant_group
        crit = criteria_of(group)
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
        ratios = [r.ratio for r in long_]
        if not long_:
            out.append((plant, crit[0] + lab, True, "not applicable: no turn of 45 deg or more"))
        elif all(math.isfinite(x) for x in ratios):
            out.append((plant, crit[0] + lab, max(ratios) <= 1.10,
                        ", ".join(f"{r.turn_deg:g} deg: {r.ratio:.3f}" for r in long_)))
        else:
            out.append((plant, crit[0] + lab, None, "T* unavailable or no arrival: "
                        + ", ".join(f"{r.turn_deg:g} deg: {_fmt(r.ratio)}" for r in long_)))
        for c, values, limit, unit in ((crit[1], [r.overshoot_deg for r in ap], 1.0, "deg"),
                                       (crit[2], [r.hold_variation for r in ap], 1.0, "deg/s")):
            if not all(math.isfinite(x) for x in values):
                out.append((plant, c + lab, None, "not measured (diverged)"))
                continue
            worst = max(range(len(ap)), key=lambda i, v=values: v[i])
            ok = values[worst] <= limit if unit == "deg" else values[worst] < limit
            out.append((plant, c + lab, ok, f"largest {values[worst]:.3f} {unit} "
                                            f"({ap[worst].turn_deg:g} deg turn)"))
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
        cols = (("plant",) if several else ()) + (
            ("turn deg", "right"), "controller", ("arrival s", "right"), ("T* s", "right"),
            ("arrival/T*", "right"), ("overshoot deg", "right"), (f"hold var. {u}/s", "right"))
        cells = []
        notes: dict[str, list[str]] = {}
        for r in mine:
            c = [f"{r.turn_deg:g}", r.controller, _fmt(r.arrival_s), _fmt(r.t_star_s),
                 _fmt(r.ratio), _fmt(r.overshoot_deg, 2), _fmt(r.hold_variation, 3)]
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
        out.append(GroupTable(f"{grp} (model: {mine[0].model})", cols, tuple(cells),
                              tuple(lines)))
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


def _figure(g: _Group, rows: list[Row], traces: dict[str, Any], out: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(12, 8.5))
    # a rudder model's input may be minus the rudder (tot_identify's input sign): draw the
    # rudder angle itself
    per = float(getattr(next(iter(g.plants.values()), None), "rudder_per_input", 1.0))
    scale = math.degrees(per) if g.units == "deg" else 1.0
    ucol = "rudder angle (deg)" if g.units == "deg" else "command (N m)"
    colors = dict(zip(CONTROLLERS, ("tab:red", "tab:blue", "tab:green", "tab:gray"),
                      strict=True))
    styles = dict(zip(CONTROLLERS, ("-", "-", (0, (4, 3)), ":"), strict=True))
    markers = {k: {"marker": m, "ms": ms, "mfc": "none" if hollow else colors[k], "ls": "-"}
               for k, m, ms, hollow in zip(CONTROLLERS, "osvD", (6, 11, 5, 8),
                                           (False, True, False, True), strict=True)}
    labels = trace_labels(traces)
    turn = None
    zoom = axs[0, 0].inset_axes([0.45, 0.12, 0.52, 0.45])  # the arrival, at the band's scale
    for kind, res in traces.items():
        turn = res.target
        err = np.degrees(res.psi - res.target)
        for ax in (axs[0, 0], zoom):
            ax.plot(res.t, err, color=colors[kind], ls=styles[kind], lw=1.2,
                    label=labels[kind])
        axs[0, 1].step(res.t, res.u * scale, where="post", color=colors[kind],
                       ls=styles[kind], lw=0.9, label=labels[kind])
    axs[0, 0].axhline(0.0, color="k", lw=0.5)  # the whole turn: no data clipped
    if traces:
        t_end = max(float(r.t[-1]) for r in traces.values())
        arr = [r.arrival_s for r in rows if r.plant_group == g.name and
               math.isfinite(r.arrival_s) and r.plant == list(g.plants)[0]
               and turn is not None and abs(math.radians(r.turn_deg) - turn) < 1e-9]
        t0 = 0.7 * min(arr) if arr else 0.5 * t_end
        zoom.set_xlim(t0, t_end)
        zoom.set_ylim(-2.0, 2.0)
        zoom.axhline(0.0, color="k", lw=0.5)
        zoom.set_title("zoom: +-2 deg", fontsize=8)
        zoom.tick_params(labelsize=8)
        zoom.grid(alpha=0.3)
    axs[0, 0].set_xlabel("t (s)")
    axs[0, 0].set_ylabel("heading - target (deg)")
    ttl = f"{math.degrees(turn):.0f} deg turn" if turn is not None else ""
    axs[0, 0].set_title(f"{list(g.plants)[0]}: {ttl}", fontsize=9)
    axs[0, 1].set_xlabel("t (s)")
    axs[0, 1].set_ylabel(ucol)
    mine = [r for r in rows if r.plant_group == g.name]
    for kind in CONTROLLERS:
        rr = [r for r in mine if r.controller == kind]
        turns = sorted({r.turn_deg for r in rr})
        if not turns:
            continue
        best = []
        worst = []
        tvs = []
        for d in turns:
            xs = [r.ratio if math.isfinite(r.ratio) else r.arrival_s for r in rr
                  if r.turn_deg == d]
            xs = [x for x in xs if math.isfinite(x)] or [math.nan]
            best.append(min(xs))
            worst.append(max(xs))
            tvs.append(max(r.hold_variation for r in rr if r.turn_deg == d))
        # one marker per controller, hollow ones larger: equal values stay visible (SMC and
        # ST-SMC on the same plan often coincide)
        mk = markers[kind]
        axs[1, 0].plot(turns, worst, color=colors[kind], label=kind + " (worst plant)", **mk)
        if len(g.plants) > 1:
            axs[1, 0].plot(turns, best, color=colors[kind], lw=0.8,
                           **{**mk, "ls": ":"})
        axs[1, 1].semilogy(turns, np.maximum(tvs, 1e-6), color=colors[kind], label=kind, **mk)
    have_ratio = any(math.isfinite(r.ratio) for r in mine)
    axs[1, 0].set_xlabel("turn (deg)")
    axs[1, 0].set_ylabel("arrival / T* (-)" if have_ratio else "arrival (s)")
    if have_ratio:
        axs[1, 0].axhline(1.0, color="k", lw=0.5)
    axs[1, 1].set_xlabel("turn (deg)")
    axs[1, 1].set_ylabel("rudder variation in the hold (deg/s)" if g.units == "deg"
                         else "command variation in the hold (N m/s)")
    for a in axs.ravel():
        a.grid(alpha=0.3, which="both")
        if a is axs[0, 0]:  # above the zoom, clear of the curves (they end at 0 on the top)
            a.legend(fontsize=8, loc="center right", bbox_to_anchor=(1.0, 0.76))
        else:
            a.legend(fontsize=8)
    fig.suptitle(f"tot-bench autopilot, {g.name}: model = {g.model_source}", fontsize=10)
    fig.tight_layout()
    from .plots import save_figure

    slug = "".join(c if c.isalnum() or c in "-_" else "_" for c in g.name)
    return save_figure(fig, out / f"autopilot_{slug}.png")


# ------------------------------------------------------------------ the run
def _groups(cfg: AutopilotRun, console: Any) -> list[_Group]:
    groups = [_paper_group(cfg.quick)] if cfg.paper else []
    if cfg.coupled:
        say(console, "autopilot: preparing the coupled plants (a zig-zag log, its fit) ...")
        groups.extend(_coupled_groups(cfg.coupled))
    return groups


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
    t0 = time.perf_counter()
    d = out / "autopilot"
    jsonl = start_jsonl(d / "autopilot.jsonl")
    turns, h = tuple(cfg.turns), float(cfg.sample_time)
    band = math.radians(cfg.band_deg)
    say(console, f"autopilot: turns {', '.join(f'{x:g}' for x in turns)} deg, sample period "
                 f"{h * 1e3:g} ms, arrival band {cfg.band_deg:g} deg")
    groups = _groups(cfg, console)
    cases = [(g, pn, deg, k) for g in groups for pn in g.plants for deg in turns
             for k in CONTROLLERS]
    rows: list[Row] = []
    traces: dict[str, dict[str, Any]] = {g.name: {} for g in groups}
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
            if pn == next(iter(g.plants)) and deg == trace_turn and res is not None:
                traces[g.name][kind] = res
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
            "sample_time_s": h, "band_deg": cfg.band_deg,
            "groups": {g.name: {"model": g.model_source, "notes": g.notes,
                                "plants": list(g.plants)} for g in groups}}
    flat = [asdict(r) for r in rows]
    tables = [write_csv(d / "autopilot.csv", flat),
              write_json(d / "autopilot.json", {"meta": meta, "rows": flat}), jsonl]
    figures = [_figure(g, rows, traces[g.name], d) for g in groups] if cfg.figures else []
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
    the paper's time-varying plant and two corners and REMUS 100 (Prestero), turns of 45 and
    90 deg; a :class:`benchmarks.report.SuitePart`."""
    from tot_vehicle import Vehicle

    cfg = AutopilotRun(coupled={n: Vehicle.preset(n) for n in QUICK_COUPLED},
                       turns=QUICK_TURNS, quick=True, progress=progress)
    return execute(cfg, out, console, command)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.autopilot ...`` is ``tot-bench autopilot ...``."""
    from .cli import module_main

    return module_main("autopilot", argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
