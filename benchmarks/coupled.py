"""The work of ``tot-bench coupled`` (``benchmarks/commands/coupled.py`` is the command): the
paper's closed form against the minimum-time turn of the coupled surge-sway-yaw vehicle
(``docs/vehicle.md``).

For each coupled vehicle (``tot_vehicle`` presets or files) and each heading change:

- the coupled optimum ``T*`` (:func:`tot_numeric.solve_min_time_turn`, ending straight:
  ``r = v = 0``; and ending on the heading with ``r = 0``) and its structure;
- the closed form's ``T`` (:func:`tot_closedform.plan`) on each reduction of the vehicle
  (``frozen-sway``, ``steady-turn``) and its ratio to ``T*``;
- that closed-form rudder plan run open loop on the coupled model: the heading, yaw rate and
  sway at its ``T``, and where the vehicle settles with the rudder then at 0;
- with rudder rate limits, how ``T*`` grows.

:func:`execute` runs it and writes ``OUT/coupled/``: ``coupled.jsonl`` (each row as it
finishes: what Ctrl-C keeps), ``coupled.csv``, ``coupled_rate.csv``, ``coupled.json``, figures
(``coupled_trajectory_*.png``, ``coupled_path_*.png``, ``coupled_ratio.png``), with the speed
run ``coupled_speed.json``, and ``report.md``. :func:`default_suite_part` is the quick part of
the default suite. A coupled optimum that could not be verified is a failed check.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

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

__all__ = ["DEFAULT_DEGREES", "QUICK", "CoupledRun", "coupled_rows", "default_suite_part",
           "execute", "main", "preload", "rate_rows", "speed_figures"]

DEFAULT_DEGREES = (5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0)
DEFAULT_RATES_DEG_S = (30.0, 15.0, 7.5)
RATE_DEGREES = (45.0, 90.0, 180.0)
FIGURE_DEGREES = (90.0,)
REDUCTIONS = ("frozen-sway", "steady-turn")
_SETTLE_EXTRA = 10.0  # s after the plan's T at which the open-loop heading is also reported


@dataclass(frozen=True)
class CoupledRun:
    """What one run computes (angles in deg, rudder rates in deg/s).

    Attributes
    ----------
    vehicles : dict of str to tot_vehicle.Vehicle
    degrees : tuple of float
        Heading changes of the main table.
    rates : tuple of float
        Rudder rate limits of the rate table (empty: no rate table).
    rate_degrees : tuple of float
        Heading changes of the rate table.
    figure_degrees : tuple of float
        Heading changes with trajectory and path figures.
    speed : bool
        Also time the coupled solver (:func:`speed_figures`).
    figures : bool
        Write figures.
    progress : bool
        Show a progress bar.
    """

    vehicles: dict[str, Any]
    degrees: tuple[float, ...] = DEFAULT_DEGREES
    rates: tuple[float, ...] = DEFAULT_RATES_DEG_S
    rate_degrees: tuple[float, ...] = RATE_DEGREES
    figure_degrees: tuple[float, ...] = FIGURE_DEGREES
    speed: bool = False
    figures: bool = True
    progress: bool = True


#: The quick subset (``--quick``, the default suite): what differs from :class:`CoupledRun`.
QUICK = {"degrees": (10.0, 45.0, 90.0, 180.0), "rates": (15.0,), "rate_degrees": (90.0,),
         "figure_degrees": (90.0,), "speed": False}


# =============================================================================== computation
def _open_loop(vehicle: Any, model: Any, dpsi: float) -> dict[str, Any]:
    """The closed-form plan on a reduction, its rudder run open loop on the coupled model."""
    from tot_closedform import plan
    from tot_vehicle.card import settle_time

    tr = plan(model, 0.0, dpsi)
    sched = [(p.duration, float(model.rudder(p.u))) for p in tr.phases]
    T = tr.duration
    settle = settle_time(vehicle)
    sim = vehicle.simulate(sched, T + settle, output_dt=(T + settle) / 800.0)
    at_T = sim.at(T)
    after = sim.at(min(T + _SETTLE_EXTRA, T + settle))
    fin = sim.final
    still = abs(fin.r) > 1e-4  # rad/s: a turn of its own (unstable straight running)
    return {"T": T, "switch_times": list(tr.switch_times), "schedule": sched,
            "psi_T": at_T.psi, "r_T": at_T.r, "v_T": at_T.v,
            "psi_T10": after.psi, "r_T10": after.r,
            "settle_psi": math.nan if still else fin.psi, "settle_r": fin.r,
            "still_turning": still, "simulation": sim, "plan": tr}


def coupled_rows(vehicles: dict[str, Any], degrees: Sequence[float],
                 on_row: Callable[[dict[str, Any], str], None] | None = None,
                 keep: dict[tuple[str, float], dict[str, Any]] | None = None
                 ) -> list[dict[str, Any]]:
    """One row per vehicle and heading change (deg, ascending; each solve warm-started from the
    previous one). ``on_row(row, what)`` is called as each row finishes (to record it: what
    Ctrl-C keeps); ``keep`` receives the full objects (results, simulations) of each row for
    the figures. Checks for an interrupt after every Ipopt solve."""
    from tot_numeric import solve_min_time_turn

    rows: list[dict[str, Any]] = []
    for name, veh in vehicles.items():
        reds = {m: veh.reduce(m, input="rudder") for m in REDUCTIONS}
        prev: dict[str, Any] = {}
        for deg in sorted(degrees):
            dpsi = math.radians(deg)
            res = {}
            for term in ("straight", "heading"):
                r = solve_min_time_turn(veh, dpsi, terminal=term, guess=prev.get(term))
                interrupt.checkpoint()  # Ipopt swallows Ctrl-C: never record that solve
                res[term] = r
                if r.success:
                    prev[term] = r
            s, h = res["straight"], res["heading"]
            row: dict[str, Any] = {
                "key": f"{name} {deg:g}", "vehicle": name, "dpsi_deg": float(deg),
                "T_star_s": s.duration if s.success else math.nan,
                "structure": " ".join(s.structure),
                "switch_times_s": list(s.switch_times), "success": bool(s.success),
                "message": s.message, "defect": s.defect,
                "T_star_heading_s": h.duration if h.success else math.nan,
                "structure_heading": " ".join(h.structure),
                "success_heading": bool(h.success), "message_heading": h.message,
                "collocation_T_s": s.collocation_duration,
                "solve_time_s": s.build_time_s + s.solve_time_s,
            }
            ol = {}
            for m, red in reds.items():
                o = _open_loop(veh, red, dpsi)
                ol[m] = o
                key = m.replace("-", "_")
                row.update({
                    f"T_{key}_s": o["T"],
                    f"ratio_{key}": o["T"] / s.duration if s.success else math.nan,
                    f"ratio_heading_{key}": o["T"] / h.duration if h.success else math.nan,
                    f"openloop_{key}_psi_T_deg": math.degrees(o["psi_T"]),
                    f"openloop_{key}_r_T_deg_s": math.degrees(o["r_T"]),
                    f"openloop_{key}_v_T_m_s": o["v_T"],
                    f"openloop_{key}_psi_T10_deg": math.degrees(o["psi_T10"]),
                    f"openloop_{key}_settle_psi_deg": math.degrees(o["settle_psi"]),
                    f"openloop_{key}_settle_r_deg_s": math.degrees(o["settle_r"]),
                    f"openloop_{key}_still_turning": o["still_turning"],
                })
            rows.append(row)
            if keep is not None:
                keep[(name, float(deg))] = {"straight": s, "heading": h, "open_loop": ol,
                                            "vehicle": veh}
            if on_row:
                on_row(row, f"{name} {deg:g} deg")
    return rows


def rate_rows(vehicles: dict[str, Any], degrees: Sequence[float],
              rates_deg_s: Sequence[float], base: dict[tuple[str, float], float],
              on_row: Callable[[dict[str, Any], str], None] | None = None
              ) -> list[dict[str, Any]]:
    """``T*`` (ending straight) with each rudder rate limit, and its ratio to the unlimited
    ``T*`` (``base[(vehicle, deg)]``, solved here when missing); ``on_row`` as in
    :func:`coupled_rows`."""
    from tot_numeric import solve_min_time_turn

    rows: list[dict[str, Any]] = []
    for name, veh in vehicles.items():
        for deg in degrees:
            dpsi = math.radians(deg)
            T0 = base.get((name, float(deg)))
            if T0 is None:
                r0 = solve_min_time_turn(veh, dpsi)
                interrupt.checkpoint()
                T0 = r0.duration if r0.success else math.nan
                base[(name, float(deg))] = T0
            for R in rates_deg_s:
                r = solve_min_time_turn(veh, dpsi, delta_rate_max=math.radians(R))
                interrupt.checkpoint()
                row = {"key": f"{name} {deg:g} rate {R:g}", "vehicle": name,
                       "dpsi_deg": float(deg), "rate_limit_deg_s": R,
                       "T_star_s": r.duration if r.success else math.nan,
                       "T_star_unlimited_s": T0,
                       "growth": r.duration / T0 if r.success else math.nan,
                       "structure": " ".join(r.structure), "success": bool(r.success),
                       "message": r.message, "defect": r.defect}
                rows.append(row)
                if on_row:
                    on_row(row, f"{name} {deg:g} deg, {R:g} deg/s")
    return rows


def speed_figures(vehicle: Any = None, repeats: int = 5, psi3_deg: float = 90.0
                  ) -> dict[str, Any]:
    """Wall and CPU time of a refined coupled solve (ending straight): from cold (every NLP and
    integrator built), with the NLPs built (discovery + refinement), and a warm re-solve with a
    new ``psi3`` from the previous result; medians over ``repeats`` (the one timing helper,
    :func:`tot_closedform.timing.time_call`), and where the time goes (the solver's own stage
    timings, medians too)."""
    import itertools

    import tot_numeric.coupled as coupled
    from tot_closedform.timing import time_call
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    veh = vehicle or Vehicle.preset("remus100_prestero")
    psi3 = math.radians(psi3_deg)

    def verified(res: Any, warm: bool = False) -> None:
        interrupt.checkpoint()
        if not res.success:
            raise RuntimeError(f"speed run not verified: {res.message}")
        if warm and not res.info.get("refine", {}).get("warm_start"):
            raise RuntimeError(f"warm speed run not warm: {res.message}")

    out: dict[str, Any] = {"vehicle": veh.name, "psi3_deg": psi3_deg, "repeats": repeats}
    step = itertools.count(1)
    out["cold"] = _summary(time_call(lambda: solve_min_time_turn(veh, psi3), repeats=repeats,
                                     before=coupled.clear_coupled_cache, after=verified,
                                     keep=True))
    out["cached"] = _summary(time_call(
        lambda: solve_min_time_turn(veh, psi3 + math.radians(next(step))), repeats=repeats,
        after=verified, keep=True))
    base = solve_min_time_turn(veh, psi3)
    interrupt.checkpoint()
    k = itertools.count()
    out["warm"] = _summary(time_call(  # a new target each time, warm from the old one
        lambda: solve_min_time_turn(veh, psi3 + math.radians(5.0 * (next(k) % 4 + 1)),
                                    guess=base),
        repeats=max(repeats, 10), after=lambda r: verified(r, warm=True), keep=True))
    out["targets_s"] = {"cold": 1.0, "warm": 0.05}
    return out


def _summary(tm: Any) -> dict[str, Any]:
    """The medians of a :class:`tot_closedform.timing.Timing` of solves, with the medians of
    the solver's stage timings."""
    stages = [r.info["timings"] for r in tm.results]
    keys = sorted({k for s in stages for k in s if k != "total_s"})
    return {"median_wall_s": tm.wall_s, "median_cpu_s": tm.cpu_s, "stages_median_s": {
        k: statistics.median([s.get(k, 0.0) for s in stages]) for k in keys}}


# =============================================================================== output
def _fmt(x: Any, spec: str = ".4g") -> str:
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else format(x, spec)
    return str(x)


MAIN_COLUMNS = ("vehicle", ("dpsi deg", "right"), ("T* s (straight)", "right"), "structure",
                ("T* s (heading)", "right"), ("T fs s", "right"), ("T fs/T*", "right"),
                ("T st s", "right"), ("T st/T*", "right"),
                ("fs open loop: psi(T) deg", "right"), ("r(T) deg/s", "right"),
                ("v(T) m/s", "right"), "settles", ("st open loop: psi(T) deg", "right"),
                "verified")
#: What the columns of the main table mean (its caption, and report.md).
MAIN_NOTES = ("T*: coupled optimum ending straight (r = v = 0) / on the heading (r = 0); fs, "
              "st: the closed form plan() on the frozen-sway / steady-turn reduction (rudder "
              "input), T/T* its ratio to T* (straight); open loop: that rudder plan run on the "
              "coupled model, heading, rate and sway at its T, where it settles with the "
              "rudder at 0 after it")


def main_cells(r: dict[str, Any]) -> list[str]:
    """The cells of one row of the main table (:data:`MAIN_COLUMNS`)."""
    settle = (f"turns {r['openloop_frozen_sway_settle_r_deg_s']:.3g} deg/s"
              if r["openloop_frozen_sway_still_turning"]
              else f"{r['openloop_frozen_sway_settle_psi_deg']:.4g} deg")
    return [r["vehicle"], _fmt(r["dpsi_deg"], "g"), _fmt(r["T_star_s"], ".6g"),
            r["structure"], _fmt(r["T_star_heading_s"], ".6g"),
            _fmt(r["T_frozen_sway_s"], ".5g"), _fmt(r["ratio_frozen_sway"], ".3f"),
            _fmt(r["T_steady_turn_s"], ".5g"), _fmt(r["ratio_steady_turn"], ".3f"),
            _fmt(r["openloop_frozen_sway_psi_T_deg"], ".4g"),
            _fmt(r["openloop_frozen_sway_r_T_deg_s"], ".3g"),
            _fmt(r["openloop_frozen_sway_v_T_m_s"], ".3g"), settle,
            _fmt(r["openloop_steady_turn_psi_T_deg"], ".4g"),
            "yes" if r["success"] and r["success_heading"] else "NO"]


RATE_COLUMNS = ("vehicle", ("dpsi deg", "right"), ("rate limit deg/s", "right"),
                ("T* s", "right"), ("T*/T*(no limit)", "right"), "structure", "verified")


def rate_cells(r: dict[str, Any]) -> list[str]:
    """The cells of one row of the rate table (:data:`RATE_COLUMNS`)."""
    return [r["vehicle"], _fmt(r["dpsi_deg"], "g"), _fmt(r["rate_limit_deg_s"], "g"),
            _fmt(r["T_star_s"], ".6g"), _fmt(r["growth"], ".4f"), r["structure"],
            "yes" if r["success"] else "NO"]


SPEED_COLUMNS = ("what", ("wall", "right"), ("CPU", "right"), ("target", "right"),
                 "where the time goes (mean)")
_SPEED_NAMES = {"cold": "refined solve from cold (NLPs built)",
                "cached": "refined solve, NLPs cached (discovery + refinement)",
                "warm": "re-solve with a new psi3 (warm start)"}


def speed_cells(sp: dict[str, Any]) -> list[list[str]]:
    """The rows of the speed table (:data:`SPEED_COLUMNS`) of :func:`speed_figures`."""
    out = []
    for k in ("cold", "cached", "warm"):
        e = sp[k]
        where = ", ".join(f"{n.removesuffix('_s')} {v * 1e3:.0f} ms"
                          for n, v in sorted(e["stages_median_s"].items(), key=lambda kv: -kv[1])
                          if v >= 5e-4)
        tgt = sp["targets_s"].get(k)
        out.append([_SPEED_NAMES[k], f"{e['median_wall_s'] * 1e3:.1f} ms",
                    f"{e['median_cpu_s'] * 1e3:.1f} ms",
                    "-" if tgt is None else f"<= {tgt * 1e3:g} ms", where])
    return out


# =============================================================================== figures
def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    """A figure without pyplot (no backend is selected; savefig uses the Agg canvas)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axs = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axs


def plot_trajectory(entry: dict[str, Any], path: Path, title: str) -> Path:
    """Heading, yaw rate, sway and rudder of the coupled optimum (ending straight, and on the
    heading) and of each closed-form plan run open loop on the coupled model."""
    s, h = entry["straight"], entry["heading"]
    ol = entry["open_loop"]
    t_max = 1.25 * max([s.duration, h.duration] + [o["T"] for o in ol.values()])
    fig, axs = _figure(4, 1, (8.0, 10.0))
    series = [("coupled optimum, ending straight", s, "-", "C0", 2.0),
              ("coupled optimum, ending on heading", h, "-", "C2", 1.4)]
    t = np.linspace(0.0, t_max, 1500)
    for label, res, ls, col, lw in series:
        tt = t[t <= res.duration]
        st = res.state_at(tt)
        _four(axs, tt, st, label, ls, col, lw)
    for (m, o), col in zip(ol.items(), ("C3", "C1"), strict=False):
        sim = o["simulation"]
        tt = t[t <= sim.t_end]
        st = sim.at(tt)
        _four(axs, tt, st, f"closed form on {m} reduction, run on the coupled model", "--",
              col, 1.3)
        pl = o["plan"]
        ps = pl.at(tt[tt < pl.duration])
        axs[0, 0].plot(tt[tt < pl.duration], np.degrees(ps.psi), ":", color=col, lw=1.0,
                       label=f"closed form, {m} model's own prediction")
        axs[1, 0].plot(tt[tt < pl.duration], np.degrees(ps.r), ":", color=col, lw=1.0)
    target = math.degrees(s.psi3 - s.psi0)
    axs[0, 0].axhline(target, color="0.5", lw=0.8)
    for ax, lab in zip(axs[:, 0], ("heading psi (deg)", "yaw rate r (deg/s)",
                                   "sway v (m/s)", "rudder delta (deg)"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        for sw in s.switch_times:
            ax.axvline(sw, color="C0", lw=0.6, ls=":")
    axs[-1, 0].set_xlabel("time t (s)")
    axs[0, 0].legend(fontsize=7, loc="lower right")
    axs[0, 0].set_title(title, fontsize=10)
    from .plots import save_figure

    return save_figure(fig, path)


def _four(axs: Any, t: np.ndarray, st: Any, label: str, ls: str, col: str, lw: float) -> None:
    axs[0, 0].plot(t, np.degrees(st.psi), ls, color=col, lw=lw, label=label)
    axs[1, 0].plot(t, np.degrees(st.r), ls, color=col, lw=lw)
    axs[2, 0].plot(t, st.v, ls, color=col, lw=lw)
    axs[3, 0].plot(t, np.degrees(st.delta), ls, color=col, lw=lw, drawstyle="steps-post")


def plot_path(entry: dict[str, Any], path: Path, title: str) -> Path:
    """The turn in the horizontal plane: the coupled optimum and the closed-form plans run open
    loop (to their ``T`` plus 10 s), positions in m."""
    s, h = entry["straight"], entry["heading"]
    fig, axs = _figure(1, 1, (7.0, 6.5))
    ax = axs[0, 0]
    for label, res, col in (("coupled optimum, ending straight", s, "C0"),
                            ("coupled optimum, ending on heading", h, "C2")):
        tt = np.linspace(0.0, res.duration, 600)
        st = res.state_at(tt)
        ax.plot(st.y, st.x, "-", color=col, lw=2.0 if col == "C0" else 1.3, label=label)
        ax.plot(st.y[-1], st.x[-1], "o", color=col)
    for (m, o), col in zip(entry["open_loop"].items(), ("C3", "C1"), strict=False):
        sim = o["simulation"]
        tt = np.linspace(0.0, min(o["T"] + _SETTLE_EXTRA, sim.t_end), 600)
        st = sim.at(tt)
        ax.plot(st.y, st.x, "--", color=col, lw=1.3,
                label=f"closed form on {m}, open loop (to T + {_SETTLE_EXTRA:g} s)")
        e = sim.at(o["T"])
        ax.plot(e.y, e.x, "s", color=col)
    ax.set_xlabel("y, east of the start (m)")
    ax.set_ylabel("x, along the initial heading (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title + "\n(markers: o arrival of the optimum, s the plan's T)", fontsize=10)
    from .plots import save_figure

    return save_figure(fig, path)


def plot_ratios(rows: list[dict[str, Any]], rrows: list[dict[str, Any]], path: Path) -> Path:
    """Closed-form T over coupled T* against the heading change, and T* growth with a rudder
    rate limit."""
    fig, axs = _figure(1, 3, (15.0, 4.6))
    names = sorted({r["vehicle"] for r in rows})
    for ax, which, what in ((axs[0, 0], "ratio", "ending straight"),
                            (axs[0, 1], "ratio_heading", "ending on the heading")):
        for i, n in enumerate(names):
            rs = [r for r in rows if r["vehicle"] == n]
            d = [r["dpsi_deg"] for r in rs]
            for m, ls in (("frozen_sway", "-o"), ("steady_turn", "--s")):
                ax.plot(d, [r[f"{which}_{m}"] for r in rs], ls, color=f"C{i}", ms=4,
                        label=f"{n}: {m.replace('_', '-')}")
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.set_xlabel("heading change (deg)")
        ax.set_ylabel(f"closed-form T / coupled T* {what} (-)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax = axs[0, 2]
    for i, n in enumerate(sorted({r["vehicle"] for r in rrows})):
        for j, deg in enumerate(sorted({r["dpsi_deg"] for r in rrows if r["vehicle"] == n})):
            rs = sorted((r for r in rrows if r["vehicle"] == n and r["dpsi_deg"] == deg),
                        key=lambda r: r["rate_limit_deg_s"])
            ax.plot([r["rate_limit_deg_s"] for r in rs], [r["growth"] for r in rs],
                    "-o", color=f"C{i}", alpha=1.0 - 0.25 * j, ms=4, label=f"{n} {deg:g} deg")
    ax.set_xscale("log")
    ax.set_xlabel("rudder rate limit (deg/s)")
    ax.set_ylabel("T* with the limit / T* without (-)")
    ax.grid(alpha=0.3, which="both")
    if rrows:
        ax.legend(fontsize=7)
    from .plots import save_figure

    return save_figure(fig, path)


# =============================================================================== the run
def checks_of(rate_limits: bool) -> tuple[str, ...]:
    """What :func:`execute` checks: the rate-limited optima only when some were solved."""
    with_rates = "; with each rudder rate limit" if rate_limits else ""
    return (f"every coupled optimum (ending straight, and on the heading{with_rates}) is "
            "verified by tot_numeric: its refined rudder schedule re-integrated independently "
            "(CVODES) meets the target to 1e-7 of the turn's scale; for bang-bang and fin-lag "
            "turns Pontryagin's switching function changes sign at each switch and nowhere "
            "else (H = 0); where a discovery collocation ran, T* is not above its T",)


NOT_CHECKED = ("Measured, not checked: the closed form's T on each reduction "
               "(tot_closedform.plan) and its ratio to T*, the open-loop runs of its rudder plan "
               "on the coupled model (tot_vehicle.simulate), the growth of T* with a rudder rate "
               "limit. Not checked: global optimality beyond the discovered structure.")


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def preload() -> None:
    """Import every module the run needs before it starts (:func:`benchmarks.runner.preload`
    says why: a Ctrl-C inside an import would end the process by SIGINT, not exit 130)."""
    import tot_numeric  # noqa: F401
    import tot_vehicle.card  # noqa: F401

    from . import plots  # noqa: F401 - pyplot too


def execute(cfg: CoupledRun, out: Path, console: Any, command: str) -> Any:
    """Run ``cfg``, print its tables and write ``out/coupled/``; returns a
    :class:`benchmarks.report.SuitePart` (its ``failures``: the optima not verified).

    Each row is appended to ``coupled.jsonl`` as it finishes; after Ctrl-C
    (``KeyboardInterrupt``) nothing else is written."""
    preload()
    t0 = time.perf_counter()
    d = out / "coupled"
    jsonl = start_jsonl(d / "coupled.jsonl")
    vehicles = cfg.vehicles
    fig_deg = tuple(cfg.figure_degrees) if cfg.figures else ()
    all_deg = sorted(set(cfg.degrees) | set(fig_deg))
    rate_deg = tuple(cfg.rate_degrees) if cfg.rates else ()
    n_rows = len(vehicles) * (len(all_deg) + len(rate_deg) * len(cfg.rates))
    keep: dict[tuple[str, float], dict[str, Any]] = {}
    failures: list[str] = []
    speed = None
    what = f"coupled: {n_rows} rows on {len(vehicles)} vehicle(s)"
    if not cfg.progress or not console.is_terminal:
        say(console, what + " ...")
    with progress_bar(console, n_rows, what, cfg.progress) as prog:
        task = prog.add_task(what, total=n_rows)

        def record(row: dict[str, Any], done: str) -> None:
            append_jsonl(jsonl, row)
            prog.update(task, advance=1, description=f"coupled: {done}")

        rows = coupled_rows(vehicles, all_deg, record, keep)
        base = {(r["vehicle"], r["dpsi_deg"]): r["T_star_s"] for r in rows if r["success"]}
        rrows = rate_rows(vehicles, rate_deg, cfg.rates, base, record) if rate_deg else []
    if cfg.speed:
        veh = vehicles.get("remus100_prestero", next(iter(vehicles.values())))
        say(console, f"coupled: timing the solver on {veh.name} ...")
        try:
            speed = speed_figures(veh)
        except RuntimeError as exc:
            interrupt.checkpoint()  # after Ctrl-C an error is its consequence
            failures.append(f"speed run: {exc}")
    shown = set(map(float, cfg.degrees))
    table_rows = [r for r in rows if r["dpsi_deg"] in shown]
    for name in vehicles:
        sub = [main_cells(r)[1:] for r in table_rows if r["vehicle"] == name]
        if sub:  # one table per vehicle: its name in the title
            console.print(text_table(f"{name}: closed form vs coupled minimum-time turn",
                                     MAIN_COLUMNS[1:], sub, caption=MAIN_NOTES))
    if rrows:
        console.print(text_table("Coupled T* (ending straight) with a rudder rate limit",
                                 RATE_COLUMNS, [rate_cells(r) for r in rrows]))
    if speed:
        console.print(text_table(f"Coupled solve speed on {speed['vehicle']} "
                                 f"({speed['psi3_deg']:g} deg, ending straight; medians)",
                                 SPEED_COLUMNS, speed_cells(speed)))
    env = environment()
    checked = checks_of(bool(rrows))
    meta = {"command": command, "environment": env, "checked": list(checked),
            "vehicles": {n: {"source": v.source, "U0": v.U0,
                             "delta_max_deg": math.degrees(v.delta_max)}
                         for n, v in vehicles.items()}}
    tables = [write_csv(d / "coupled.csv", table_rows),
              *([write_csv(d / "coupled_rate.csv", rrows)] if rrows else []),
              write_json(d / "coupled.json", {**meta, "rows": table_rows, "rate_rows": rrows}),
              jsonl]
    if speed:
        tables.append(write_json(d / "coupled_speed.json", {**meta, **speed}))
    figures: list[Path] = []
    for (name, deg), entry in keep.items():
        if deg in set(map(float, fig_deg)):
            tag, title = f"{_slug(name)}_{deg:g}", f"{name}: {deg:g} deg turn"
            figures.append(plot_trajectory(entry, d / f"coupled_trajectory_{tag}.png", title))
            figures.append(plot_path(entry, d / f"coupled_path_{tag}.png", title))
    if cfg.figures and table_rows:
        figures.append(plot_ratios(table_rows, rrows, d / "coupled_ratio.png"))
    failures += [f"{r['vehicle']} {r['dpsi_deg']:g} deg: coupled optimum not verified: "
                 f"{r['message'] if not r['success'] else r['message_heading']}"
                 for r in rows if not (r["success"] and r["success_heading"])]
    failures += [f"{r['vehicle']} {r['dpsi_deg']:g} deg, rudder rate {r['rate_limit_deg_s']:g} "
                 f"deg/s: coupled optimum not verified: {r['message']}"
                 for r in rrows if not r["success"]]
    summary = markdown_table(MAIN_COLUMNS, [main_cells(r) for r in table_rows])
    extra = ["## Closed form vs coupled minimum-time turn", "", *summary, "", MAIN_NOTES + ".",
             ""]
    if rrows:
        extra += ["## With a rudder rate limit", "",
                  *markdown_table(RATE_COLUMNS, [rate_cells(r) for r in rrows]), ""]
    if speed:
        extra += ["## Speed of the coupled solver", "",
                  *markdown_table(SPEED_COLUMNS, speed_cells(speed)), ""]
    extra.append(NOT_CHECKED)
    wall = time.perf_counter() - t0
    checks = list(checked) + (["the timed solves are verified (and warm where warm)"]
                             if cfg.speed else [])
    rep = write_report(d, title="tot-bench coupled: the closed form against the coupled "
                       "minimum-time turn", env=env, command=command, wall_s=wall,
                       summary=None, figures=figures, tables=tables, failures=failures,
                       checks=checks, extra=extra)
    say(console, f"wrote {d}/report.md, coupled.csv, "
                 + ("coupled_rate.csv, " if rrows else "") + "coupled.json, "
                 "coupled.jsonl" + (", *.png" if figures else "") + f"  ({wall:.1f} s)")
    return SuitePart(name="coupled", checks=tuple(checks), failures=tuple(failures),
                     tables=tuple(tables), figures=tuple(figures), report=rep,
                     summary=tuple(summary), wall_s=wall)


def default_suite_part(out: Path, console: Any, command: str, progress: bool = True) -> Any:
    """The quick coupled part of the default ``tot-bench`` suite (``coupled --quick``): every
    coupled preset at 10, 45, 90 and 180 deg, a 15 deg/s rudder rate limit at 90 deg, figures
    at 90 deg; a :class:`benchmarks.report.SuitePart`."""
    from tot_vehicle import Vehicle, preset_names

    cfg = CoupledRun(vehicles={n: Vehicle.preset(n) for n in preset_names()},
                     progress=progress, **QUICK)
    return execute(cfg, out, console, command)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.coupled ...`` is ``tot-bench coupled ...``."""
    from .cli import module_main

    return module_main("coupled", argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
