"""``tot-bench autopilot``: the time-optimal autopilot against SMC / ST-SMC tracking and a step.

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
- every coupled preset of :mod:`tot_vehicle` (rudder in; fin lag and rate limit if the preset
  has them), controlled with a yaw model fitted by ``tot_identify`` from one zig-zag log when
  that package is available, else the vehicle's steady-turn reduction (the output says which);
  ``T*`` is the coupled minimum-time turn of ``tot_numeric.solve_min_time_turn`` (straight
  running at the end) when available, else not reported.

Measured: arrival time (the heading enters the band and stays until the end), its ratio to
``T*``, the overshoot, the command's total variation per second in the hold (from the arrival,
and after the disturbance window, to the end: 20 s or more) and the peak command. The table is
printed (and written as CSV and JSON), one figure per plant (PNG). Ctrl-C stops, keeps the
finished rows and exits 130. The checks of issue 12 that the run could evaluate are printed
with their numbers; exit status 1 if one of them fails.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

NAME = "autopilot"
EXIT_OK, EXIT_CHECK, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
CONTROLLERS = ("autopilot", "SMC plan", "ST-SMC plan", "SMC step")
DEFAULT_TURNS = (10.0, 45.0, 90.0, 180.0)
QUICK_TURNS = (45.0, 90.0)
HOLD = 20.0  # s simulated after the later of the plan's end and T*
STEPS_PER_SAMPLE = 10  # RK4 steps of the plant per controller sample
_DESCRIPTION = ("The time-optimal autopilot (tot_control.autopilot) against SMC and ST-SMC "
                "tracking a derated plan and SMC on a step command, on the paper's vehicle "
                "under the Simulation 2-3 uncertainty and on each coupled preset of tot_vehicle: "
                "arrival time and its ratio to the plant's own optimum T*, overshoot, command "
                "variation in the hold. Table, CSV/JSON and one figure per plant in "
                "OUT/autopilot. Exit status: 0, 1 if a check of issue 12 fails, 2 usage error, "
                "130 interrupted (finished rows kept).")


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


def _identified_model(vehicle: Any, notes: list[str]) -> tuple[Any, str, float | None]:
    """A yaw model of the coupled vehicle with the rudder as its input, and the rudder angle
    per unit of the model's input: fitted by tot_identify from one zig-zag log (20/20, or the
    fin limit if smaller; 60 s at 20 Hz) when that package is available, else the vehicle's
    steady-turn reduction."""
    try:
        from tot_identify import ZigZag, fit_yaw_model, synthesize_log
    except ImportError:
        notes.append("tot_identify is not available: the controllers use the steady-turn "
                     "reduction (rudder input) instead of an identified model")
        return (vehicle.reduce("steady-turn", input="rudder"), "steady-turn reduction (rudder)",
                None)
    amp = min(math.radians(20.0), vehicle.delta_max)
    log = synthesize_log(vehicle, ZigZag(amp, math.radians(20.0)), 60.0, rate=20.0,
                         name=f"{vehicle.name} zig-zag")
    dmax = vehicle.delta_max
    res = fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=dmax, u_min=-dmax,
                        name=f"{vehicle.name} identified")
    _checkpoint()
    src = (f"identified from one {math.degrees(amp):.3g}/20 zig-zag log (tot_identify, "
           "60 s at 20 Hz)")
    if not res.success:
        notes.append(f"the fit is not a success by tot_identify's criteria, its model is "
                     f"used as fitted: {res.message}")
        src += ", fit flagged"
    m = res.model
    notes.append(f"identified a = {m.a:.4g} 1/rad, b = {m.b:.4g} 1/s, alpha = {m.alpha:.4g} "
                 f"s^2 (input: {getattr(res, 'input_sign', 1):+d} x rudder)")
    return m, src, float(getattr(res, "input_sign", 1))


def _coupled_groups(presets: Sequence[str]) -> list[_Group]:
    from tot_control import UncertaintyBounds, VehiclePlant
    from tot_vehicle import Vehicle

    out = []
    for name in presets:
        veh = Vehicle.preset(name)
        notes: list[str] = []
        model, src, per = _identified_model(veh, notes)
        plant = (VehiclePlant.for_model(veh, model) if per is None
                 else VehiclePlant(veh, input="rudder", rudder_per_input=per))
        try:
            from tot_numeric import solve_min_time_turn
        except ImportError:
            solve_min_time_turn = None
            notes.append("tot_numeric.solve_min_time_turn is not available: no coupled T*, "
                         "no ratios")
        cache: dict[float, tuple[float, str]] = {}

        def t_star(pname: str, psi3: float, veh=veh, solver=solve_min_time_turn,
                   cache=cache, notes=notes) -> tuple[float, str]:
            if solver is None:
                return math.nan, "unavailable"
            if psi3 not in cache:
                res = solver(veh, psi3, terminal="straight")
                _checkpoint()  # Ipopt ran: an interrupt it swallowed stops here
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
                          (0.2 * c, 1.0 * c), "deg" if _is_rudder(model, plant) else "N m",
                          notes=notes, actuator=act))
    return out


def _is_rudder(model: Any, plant: Any) -> bool:
    return getattr(plant, "input", "rudder") == "rudder"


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
    res = simulate(plant, c, reference, t_end, dt=h / STEPS_PER_SAMPLE, controller_dt=h,
                   band=band, metric_window=None)
    m = res.metrics
    arr = m.arrival_time
    start = max(arr if math.isfinite(arr) else ref.duration, g.window_end)
    sel = res.t >= start
    span = float(res.t[-1] - start)
    tv = float(np.sum(np.abs(np.diff(res.u[sel]))) / span) if span > 0 else math.nan
    scale = math.degrees(1.0) if g.units == "deg" else 1.0
    row = Row(plant=pname, plant_group=g.name, turn_deg=deg, controller=kind,
              model=g.model_source, arrival_s=arr, t_star_s=T, t_star_source=src,
              ratio=arr / T if math.isfinite(T) and T > 0 else math.nan,
              overshoot_deg=math.degrees(m.overshoot), hold_variation=tv * scale,
              peak_command=m.peak_abs_u_cmd * scale,
              command_units="deg" if g.units == "deg" else "N m", sample_time_s=h,
              plan_derating=k if kind.endswith("plan") else math.nan, notes=notes)
    return row, res


# ------------------------------------------------------------------ checks
def _checks(rows: list[Row]) -> list[tuple[str, bool | None, str]]:
    """(what, passed or None when it could not be evaluated, the numbers)."""
    out: list[tuple[str, bool | None, str]] = []
    paper = [r for r in rows if r.plant_group == "paper"]
    corner_rows = [r for r in paper if not r.plant.endswith("time-varying")]
    if corner_rows:
        worse = []
        n = 0
        for r in corner_rows:
            if r.controller != "autopilot":
                continue
            smc = [s for s in corner_rows if s.plant == r.plant and s.turn_deg == r.turn_deg
                   and s.controller == "SMC plan"]
            if not smc:
                continue
            n += 1
            ok = math.isfinite(r.arrival_s) and (not math.isfinite(smc[0].arrival_s)
                                                 or r.arrival_s <= smc[0].arrival_s)
            if not ok:
                worse.append(f"{r.plant} {r.turn_deg:g} deg: {r.arrival_s:.3f} s vs "
                             f"{smc[0].arrival_s:.3f} s")
        out.append(("paper corners: autopilot arrives no later than SMC tracking the derated "
                    "plan", not worse if n else None,
                    f"{n} corner-turn pairs" + (f"; later: {', '.join(worse)}" if worse
                                                else "")))
        tvs = [r.hold_variation for r in paper if r.controller == "autopilot"]
        if tvs:
            mx = max(tvs)
            out.append(("paper: autopilot has no limit cycle in the hold (command variation "
                        "after the disturbance window < 1 % of the 60 N m range per s)",
                        mx < 0.6, f"largest {mx:.3g} N m/s"))
    rem = [r for r in rows if r.plant == "remus100_prestero" and r.controller == "autopilot"
           and r.turn_deg in (45.0, 90.0, 180.0)]
    if rem:
        ident = "identified" in rem[0].model
        lab = "" if ident else " (model: steady-turn reduction, not an identified one)"
        ratios = [r.ratio for r in rem]
        if all(math.isfinite(x) for x in ratios):
            out.append(("REMUS 100 (Prestero): autopilot arrives within 1.10 T*" + lab,
                        max(ratios) <= 1.10, ", ".join(f"{r.turn_deg:g} deg: {r.ratio:.3f}"
                                                       for r in rem)))
        else:
            out.append(("REMUS 100 (Prestero): autopilot arrives within 1.10 T*", None,
                        "T* unavailable"))
        ov = max(r.overshoot_deg for r in rem)
        out.append(("REMUS 100 (Prestero): overshoot <= 1 deg" + lab, ov <= 1.0,
                    f"largest {ov:.3f} deg"))
        tv = max(r.hold_variation for r in rem)
        out.append(("REMUS 100 (Prestero): rudder variation in the hold < 1 deg/s" + lab,
                    tv < 1.0, f"largest {tv:.3f} deg/s"))
    return out


# ------------------------------------------------------------------ output
def _fmt(x: float, nd: int = 3) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{nd}f}"


def _tables(rows: list[Row]) -> list[Any]:
    """One Rich table per plant group (user text as ``Text``: never parsed as markup); the
    peak command is in the CSV/JSON, the notes under each table."""
    from rich import box
    from rich.table import Table
    from rich.text import Text

    out = []
    for grp in dict.fromkeys(r.plant_group for r in rows):
        mine = [r for r in rows if r.plant_group == grp]
        u = mine[0].command_units
        several = len({r.plant for r in mine}) > 1
        t = Table(title=Text(f"{grp} (model: {mine[0].model})"), header_style="bold",
                  title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False,
                  padding=(0, 0, 0, 1))
        heads = ((("plant", "left"),) if several else ()) + (
            ("turn\ndeg", "right"), ("controller", "left"), ("arrival\ns", "right"),
            ("T*\ns", "right"), ("arrival\n/T*", "right"), ("overshoot\ndeg", "right"),
            (f"hold var.\n{u}/s", "right"))
        for col, just in heads:
            t.add_column(Text(col), justify=just, no_wrap=True)  # type: ignore[arg-type]
        notes: dict[str, list[str]] = {}
        for r in mine:
            cells = [Text(f"{r.turn_deg:g}"), Text(r.controller), Text(_fmt(r.arrival_s)),
                     Text(_fmt(r.t_star_s)), Text(_fmt(r.ratio)),
                     Text(_fmt(r.overshoot_deg, 2)), Text(_fmt(r.hold_variation, 3))]
            if several:
                cells.insert(0, Text(r.plant[len(grp):].strip() or r.plant))
            t.add_row(*cells)
            if r.notes:
                lst = notes.setdefault(r.notes, [])
                if r.controller not in lst:
                    lst.append(r.controller)
        out.append(t)
        ks = [r.plan_derating for r in mine if math.isfinite(r.plan_derating)]
        if ks:
            rng = f"{min(ks):.3g}" if max(ks) - min(ks) < 5e-4 else f"{min(ks):.3g}-{max(ks):.3g}"
            out.append(Text(f"  plans derated to k = {rng} (the torque bounds the tracked plan "
                            "is computed with, as a fraction of the actuator's)"))
        for k, who in notes.items():
            out.append(Text(f"  {', '.join(who)}: {k}"))
    return out


def _write(rows: list[Row], out: Path, meta: dict[str, Any]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    cp = out / "autopilot.csv"
    with cp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(Row.__dataclass_fields__))
        w.writeheader()
        for r in rows:
            w.writerow(asdict(r))
    jp = out / "autopilot.json"

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    jp.write_text(json.dumps({"meta": meta, "rows": [{k: clean(v) for k, v in asdict(r).items()}
                                                     for r in rows]}, indent=2))
    return [cp, jp]


def _figure(g: _Group, rows: list[Row], traces: dict[str, Any], out: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(12, 8.5))
    scale = math.degrees(1.0) if g.units == "deg" else 1.0
    ucol = "rudder command (deg)" if g.units == "deg" else "command (N m)"
    colors = dict(zip(CONTROLLERS, ("tab:red", "tab:blue", "tab:green", "tab:gray"),
                      strict=True))
    turn = None
    for kind, res in traces.items():
        turn = res.target
        axs[0, 0].plot(res.t, np.degrees(res.psi - res.target), color=colors[kind], lw=1.0,
                       label=kind)
        axs[0, 1].step(res.t, res.u * scale, where="post", color=colors[kind], lw=0.8,
                       label=kind)
    axs[0, 0].set_ylim(-8.0, 4.0)
    axs[0, 0].axhline(0.0, color="k", lw=0.5)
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
        axs[1, 0].plot(turns, worst, "o-", color=colors[kind], label=kind + " (worst plant)")
        if len(g.plants) > 1:
            axs[1, 0].plot(turns, best, "o:", color=colors[kind], lw=0.8)
        axs[1, 1].semilogy(turns, np.maximum(tvs, 1e-6), "o-", color=colors[kind], label=kind)
    have_ratio = any(math.isfinite(r.ratio) for r in mine)
    axs[1, 0].set_xlabel("turn (deg)")
    axs[1, 0].set_ylabel("arrival / T* (-)" if have_ratio else "arrival (s)")
    if have_ratio:
        axs[1, 0].axhline(1.0, color="k", lw=0.5)
    axs[1, 1].set_xlabel("turn (deg)")
    axs[1, 1].set_ylabel(f"command variation in the hold ({ucol.split('(')[1][:-1]}/s)")
    for a in axs.ravel():
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    fig.suptitle(f"tot-bench autopilot, {g.name}: model = {g.model_source}", fontsize=10)
    fig.tight_layout()
    p = out / f"autopilot_{g.name}.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


# ------------------------------------------------------------------ the command
def add_arguments(p: argparse.ArgumentParser) -> None:
    """The subcommand's own options (the names and meanings of the other subcommands':
    ``--degrees`` and ``--coupled-presets`` as in ``tot-bench coupled``)."""
    from .commands.options import number_list, positive_float

    p.add_argument("--quick", action="store_true",
                   help="a subset for the default suite: the paper's time-varying plant and "
                        "two corners, REMUS 100 (Prestero), turns of 45 and 90 deg")
    p.add_argument("--degrees", type=number_list(_turn, "turn sizes in deg (0, 360]"),
                   default=None, metavar="DEG,...",
                   help="turn sizes (deg), comma separated; without it 10,45,90,180 "
                        "(--quick: 45,90)")
    p.add_argument("--sample-time", type=positive_float, default=0.02, metavar="S",
                   help="controller sample period (s)")
    p.add_argument("--band", type=positive_float, default=0.5, metavar="DEG",
                   help="arrival band (deg)")
    p.add_argument("--coupled-presets", default=None, metavar="NAMES",
                   help="coupled presets of tot_vehicle, comma separated, 'all' or 'none'; "
                        "without it all (--quick: remus100_prestero)")
    p.add_argument("--no-paper", action="store_true", help="skip the paper vehicle")
    p.add_argument("--no-figures", action="store_true", help="no PNG figures")


def _turn(text: str) -> float:
    """A turn size (deg) in (0, 360]."""
    from .commands.options import positive_float

    v = positive_float(text)
    if v > 360.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a turn of at most 360 deg")
    return v


def register(subparsers: Any, parents: Any) -> argparse.ArgumentParser:
    """Add the ``autopilot`` subcommand (``parents``: the shared parent parsers; their
    ``out`` and ``progress`` are used when present)."""
    par = [getattr(parents, n) for n in ("out", "progress") if getattr(parents, n, None)]
    p = subparsers.add_parser(
        NAME, parents=par, help="the time-optimal autopilot against SMC / ST-SMC tracking",
        description=_DESCRIPTION)
    if not any(getattr(parents, n, None) for n in ("out",)):
        p.add_argument("--out", type=Path, default=Path("tot-bench-results"), metavar="DIR",
                       help="output folder")
    if not getattr(parents, "progress", None):
        p.add_argument("--no-progress", action="store_true", help="no progress display")
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace, console: Any, command: str = "") -> int:
    """Run the benchmark; returns the exit status."""
    from rich.text import Text

    from tot_vehicle import preset_names

    t0 = time.perf_counter()
    out = Path(args.out) / NAME
    turns = args.degrees or (QUICK_TURNS if args.quick else DEFAULT_TURNS)
    spec = args.coupled_presets
    if spec is None:
        coupled = ["remus100_prestero"] if args.quick else preset_names()
    elif spec.strip().lower() == "none":
        coupled = []
    elif spec.strip().lower() == "all":
        coupled = preset_names()
    else:
        coupled = [s.strip() for s in spec.split(",") if s.strip()]
        bad = [s for s in coupled if s not in preset_names()]
        if bad:
            console.print(Text(f"tot-bench autopilot: error: unknown coupled preset(s) "
                               f"{', '.join(bad)} (known: {', '.join(preset_names())})"),
                          style="red")
            return EXIT_USAGE
    h = float(args.sample_time)
    band = math.radians(float(args.band))
    console.print(Text(f"tot-bench autopilot: turns {', '.join(f'{x:g}' for x in turns)} deg, "
                       f"sample period {h * 1e3:g} ms, arrival band {args.band:g} deg"))
    rows: list[Row] = []
    figures: list[Path] = []
    groups: list[_Group] = []
    interrupted = False
    progress = None
    try:
        if not args.no_paper:
            groups.append(_paper_group(args.quick))
        if coupled:
            console.print(Text("preparing the coupled plants (models"
                               + (", identification" if _has("tot_identify") else "")
                               + ") ..."))
            groups.extend(_coupled_groups(coupled))
        cases = [(g, pn, d, k) for g in groups for pn in g.plants for d in turns
                 for k in CONTROLLERS]
        show = not getattr(args, "no_progress", False) and console.is_terminal
        if show:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                TextColumn("{task.completed}/{task.total}"),
                                TimeElapsedColumn(), console=console, transient=True)
            progress.start()
            task = progress.add_task("simulating", total=len(cases))
        traces: dict[str, dict[str, Any]] = {g.name: {} for g in groups}
        trace_turn = {g.name: min(turns, key=lambda d: abs(d - 90.0)) for g in groups}
        last = None
        for g, pn, d, kind in cases:
            if not show and (g.name, pn) != last:
                console.print(Text(f"  {pn}: {len(turns) * len(CONTROLLERS)} simulations"))
                last = (g.name, pn)
            if progress is not None:
                progress.update(task, description=f"{pn} {d:g} deg {kind}")
            row, res = _run_case(g, pn, d, kind, h, band)
            rows.append(row)
            if pn == next(iter(g.plants)) and d == trace_turn[g.name]:
                traces[g.name][kind] = res
            if progress is not None:
                progress.advance(task)
    except KeyboardInterrupt:
        interrupted = True
        _acknowledge()
    finally:
        if progress is not None:
            progress.stop()
    command = getattr(args, "command_line", command)
    meta = {"command": command, "turns_deg": list(turns), "sample_time_s": h,
            "band_deg": float(args.band), "interrupted": interrupted,
            "groups": {g.name: {"model": g.model_source, "notes": g.notes,
                                "plants": list(g.plants)} for g in groups},
            "wall_time_s": time.perf_counter() - t0}
    paths = _write(rows, out, meta) if rows else []
    if rows:
        console.print(Text("arrival: the heading is within the band from then to the end; "
                           "hold: from the arrival (and the end of the disturbance window) to "
                           f"the end, {HOLD:g} s or more"))
        for t in _tables(rows):
            console.print(t)
    if interrupted:
        console.print(Text(f"interrupted: {len(rows)} finished simulations kept in {out}"),
                      style="yellow")
        return EXIT_INTERRUPTED
    if not args.no_figures:
        try:
            for g in groups:
                figures.append(_figure(g, rows, traces[g.name], out))
        except KeyboardInterrupt:
            console.print(Text(f"interrupted while drawing: results kept in {out}"),
                          style="yellow")
            return EXIT_INTERRUPTED
    for g in groups:
        console.print(Text(f"{g.name}: controllers designed on {g.model_source}"))
        for n in g.notes:
            console.print(Text(f"  note: {n}"))
    status = EXIT_OK
    for what, ok, numbers in _checks(rows):
        tag = "not checked" if ok is None else ("PASS" if ok else "FAIL")
        console.print(Text(f"check {tag}: {what}: {numbers}"),
                      style=None if ok is None else ("green" if ok else "red"))
        if ok is False:
            status = EXIT_CHECK
    for p in paths + figures:
        console.print(Text(f"wrote {p}"))
    console.print(Text(f"{len(rows)} simulations in {time.perf_counter() - t0:.1f} s"))
    return status


def _checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C arrived while CasADi ran (it swallows it), when
    running under ``tot-bench`` (:mod:`benchmarks.interrupt`)."""
    try:
        from . import interrupt
    except ImportError:  # pragma: no cover - run outside the package
        return
    interrupt.checkpoint()


def _acknowledge() -> None:
    """Tell :mod:`benchmarks.interrupt` that the interrupt is handled (keep the rows)."""
    try:
        from . import interrupt
    except ImportError:  # pragma: no cover
        return
    interrupt.acknowledge()


def default_suite_part(out: Path, console: Any, progress: bool = True) -> int:
    """The quick autopilot part of the default ``tot-bench`` suite (about 10 s): the paper's
    time-varying plant and two corners and REMUS 100 (Prestero), turns of 45 and 90 deg."""
    ns = argparse.Namespace(out=Path(out), no_progress=not progress, quick=True, degrees=None,
                            sample_time=0.02, band=0.5, coupled_presets=None, no_paper=False,
                            no_figures=False)
    return run(ns, console, "tot-bench (default suite: autopilot part)")


def _has(mod: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(mod) is not None


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.autopilot [options]``."""
    import matplotlib

    matplotlib.use("Agg")  # a command-line tool chooses the backend
    from rich.console import Console

    from .commands.options import Parser

    p = Parser(prog="python -m benchmarks.autopilot", description=_DESCRIPTION)
    p.add_argument("--out", type=Path, default=Path("tot-bench-results"), metavar="DIR",
                   help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    add_arguments(p)
    args = p.parse_args(argv)
    cmd = " ".join(["python -m benchmarks.autopilot", *(sys.argv[1:] if argv is None
                                                       else argv)])
    console = Console(width=120) if not sys.stdout.isatty() else Console()
    try:
        return run(args, console, cmd)
    except KeyboardInterrupt:  # outside the simulation loop (preparing, writing)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
