"""``tot-bench coupled``: the paper's closed form against the minimum-time turn of the coupled
surge-sway-yaw vehicle (``docs/vehicle.md``).

For each coupled vehicle (``tot_vehicle`` presets or files) and each heading change:

- the coupled optimum ``T*`` (:func:`tot_numeric.solve_min_time_turn`, ending straight:
  ``r = v = 0``; and ending on the heading with ``r = 0``) and its structure;
- the closed form's ``T`` (:func:`tot_closedform.plan`) on each reduction of the vehicle
  (``frozen-sway``, ``steady-turn``) and its ratio to ``T*``;
- that closed-form rudder plan run open loop on the coupled model: the heading, yaw rate and
  sway at its ``T``, and where the vehicle settles with the rudder then at 0;
- with rudder rate limits, how ``T*`` grows.

Outputs in ``--out``: ``coupled.csv``, ``coupled_rate.csv``, ``coupled.json``, figures
(``coupled_trajectory_*.png``, ``coupled_path_*.png``, ``coupled_ratio.png``) and, with
``--speed``, ``coupled_speed.json``. Ctrl-C stops, keeps the finished rows and exits 130.
The exit status is 1 when a coupled optimum could not be verified.

Self-contained: :func:`register` adds the subcommand to a ``tot-bench`` parser, :func:`run`
runs it, :func:`default_suite_part` is the quick part of the default suite, and
``python -m benchmarks.coupled`` runs it on its own.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import shlex
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DEFAULT_DEGREES", "coupled_rows", "default_suite_part", "main", "rate_rows",
           "register", "run", "speed_figures"]

DEFAULT_DEGREES = (5, 10, 20, 30, 45, 60, 90, 120, 150, 180)
QUICK_DEGREES = (10, 45, 90, 180)
DEFAULT_RATES_DEG_S = (30.0, 15.0, 7.5)
RATE_DEGREES = (45, 90, 180)
REDUCTIONS = ("frozen-sway", "steady-turn")
EXIT_UNVERIFIED = 1
EXIT_INTERRUPTED = 130
_SETTLE_EXTRA = 10.0  # s after the plan's T at which the open-loop heading is also reported


# =============================================================================== computation
def _vehicles(presets: str, files: Sequence[str]) -> dict[str, Any]:
    from tot_vehicle import Vehicle, preset_names

    names = preset_names() if presets == "all" else (
        [] if presets == "none" else [x.strip() for x in presets.split(",") if x.strip()])
    out = {n: Vehicle.preset(n) for n in names}
    for f in files:
        v = Vehicle.from_toml(f)
        out[v.name or Path(f).stem] = v
    return out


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
                 step: Callable[[str], None] | None = None,
                 rows: list[dict[str, Any]] | None = None,
                 keep: dict[tuple[str, float], dict[str, Any]] | None = None
                 ) -> list[dict[str, Any]]:
    """One row per vehicle and heading change (deg, ascending; each solve warm-started from the
    previous one). ``rows`` is appended to as rows finish (kept on Ctrl-C); ``keep`` receives
    the full objects (results, simulations) of each row for the figures."""
    from tot_numeric import solve_min_time_turn

    rows = [] if rows is None else rows
    for name, veh in vehicles.items():
        reds = {m: veh.reduce(m, input="rudder") for m in REDUCTIONS}
        prev: dict[str, Any] = {}
        for deg in sorted(degrees):
            dpsi = math.radians(deg)
            res = {}
            for term in ("straight", "heading"):
                g = prev.get(term)
                r = solve_min_time_turn(veh, dpsi, terminal=term, guess=g)
                res[term] = r
                if r.success:
                    prev[term] = r
            s, h = res["straight"], res["heading"]
            row: dict[str, Any] = {
                "vehicle": name, "dpsi_deg": float(deg),
                "T_star_s": s.duration, "structure": "-".join(s.structure),
                "switch_times_s": list(s.switch_times), "success": bool(s.success),
                "message": s.message, "defect": s.defect,
                "T_star_heading_s": h.duration, "structure_heading": "-".join(h.structure),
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
            if step:
                step(f"{name} {deg:g} deg")
    return rows


def rate_rows(vehicles: dict[str, Any], degrees: Sequence[float],
              rates_deg_s: Sequence[float], base: dict[tuple[str, float], float],
              step: Callable[[str], None] | None = None,
              rows: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """``T*`` (ending straight) with each rudder rate limit, and its ratio to the unlimited
    ``T*`` (``base[(vehicle, deg)]``, solved here when missing)."""
    from tot_numeric import solve_min_time_turn

    rows = [] if rows is None else rows
    for name, veh in vehicles.items():
        for deg in degrees:
            dpsi = math.radians(deg)
            T0 = base.get((name, float(deg)))
            if T0 is None:
                r0 = solve_min_time_turn(veh, dpsi)
                T0 = r0.duration if r0.success else math.nan
                base[(name, float(deg))] = T0
            for R in rates_deg_s:
                r = solve_min_time_turn(veh, dpsi, delta_rate_max=math.radians(R))
                rows.append({"vehicle": name, "dpsi_deg": float(deg), "rate_limit_deg_s": R,
                             "T_star_s": r.duration, "T_star_unlimited_s": T0,
                             "growth": r.duration / T0 if r.success else math.nan,
                             "structure": "-".join(r.structure), "success": bool(r.success),
                             "message": r.message, "defect": r.defect})
                if step:
                    step(f"{name} {deg:g} deg, {R:g} deg/s")
    return rows


def speed_figures(vehicle: Any = None, repeats: int = 5, psi3_deg: float = 90.0
                  ) -> dict[str, Any]:
    """Wall and CPU time of a refined coupled solve (ending straight): from cold (every NLP and
    integrator built), with the NLPs built (discovery + refinement), and a warm re-solve with a
    new ``psi3`` from the previous result; medians over ``repeats``, and where the time goes
    (the solver's own stage timings, means)."""
    import tot_numeric.coupled as coupled
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    veh = vehicle or Vehicle.preset("remus100_prestero")
    psi3 = math.radians(psi3_deg)

    def timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        return time.perf_counter() - t0, time.process_time() - c0, out

    out: dict[str, Any] = {"vehicle": veh.name, "psi3_deg": psi3_deg, "repeats": repeats}
    for label, prepare, call in (
            ("cold", coupled.clear_coupled_cache, lambda k: solve_min_time_turn(veh, psi3)),
            ("cached", None, lambda k: solve_min_time_turn(veh, psi3 + math.radians(k + 1)))):
        walls, cpus, stages = [], [], []
        for k in range(repeats):
            if prepare:
                prepare()
            w, c, res = timed(lambda k=k, call=call: call(k))
            if not res.success:
                raise RuntimeError(f"speed run not verified: {res.message}")
            walls.append(w)
            cpus.append(c)
            stages.append(res.info["timings"])
        out[label] = _summary(walls, cpus, stages)
    base = solve_min_time_turn(veh, psi3)
    walls, cpus, stages = [], [], []
    for k in range(max(repeats, 10)):
        new = psi3 + math.radians(5.0 * ((k % 4) + 1))  # a new target, warm from the old one
        w, c, res = timed(lambda new=new: solve_min_time_turn(veh, new, guess=base))
        if not res.success or not res.info.get("refine", {}).get("warm_start"):
            raise RuntimeError(f"warm speed run not verified or not warm: {res.message}")
        walls.append(w)
        cpus.append(c)
        stages.append(res.info["timings"])
    out["warm"] = _summary(walls, cpus, stages)
    out["targets_s"] = {"cold": 1.0, "warm": 0.05}
    return out


def _summary(walls: list[float], cpus: list[float], stages: list[dict[str, float]]
             ) -> dict[str, Any]:
    keys = sorted({k for s in stages for k in s if k != "total_s"})
    return {"median_wall_s": statistics.median(walls), "median_cpu_s": statistics.median(cpus),
            "min_wall_s": min(walls), "stages_mean_s": {
                k: float(np.mean([s.get(k, 0.0) for s in stages])) for k in keys}}


# =============================================================================== output
def _text(x: Any) -> Any:
    from rich.text import Text

    return Text(str(x))


def _fmt(x: Any, spec: str = ".4g") -> str:
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else format(x, spec)
    return str(x)


def rich_table(rows: list[dict[str, Any]], title: str) -> Any:
    """The main table (plain text cells: vehicle names come from files)."""
    from rich.table import Table

    t = Table(title=title, header_style="bold")
    cols = ["vehicle", "dpsi deg", "T* s (straight)", "structure", "T* s (heading)",
            "T fs s", "T fs/T*", "T st s", "T st/T*", "fs open loop: psi(T) deg",
            "r(T) deg/s", "v(T) m/s", "settles", "st open loop: psi(T) deg", "verified"]
    for c in cols:
        t.add_column(c, justify="left" if c in ("vehicle", "structure", "settles") else "right")
    for r in rows:
        settle = (f"turns {r['openloop_frozen_sway_settle_r_deg_s']:.3g} deg/s"
                  if r["openloop_frozen_sway_still_turning"]
                  else f"{r['openloop_frozen_sway_settle_psi_deg']:.4g} deg")
        t.add_row(*(_text(x) for x in (
            r["vehicle"], _fmt(r["dpsi_deg"], "g"), _fmt(r["T_star_s"], ".6g"),
            r["structure"], _fmt(r["T_star_heading_s"], ".6g"),
            _fmt(r["T_frozen_sway_s"], ".5g"), _fmt(r["ratio_frozen_sway"], ".3f"),
            _fmt(r["T_steady_turn_s"], ".5g"), _fmt(r["ratio_steady_turn"], ".3f"),
            _fmt(r["openloop_frozen_sway_psi_T_deg"], ".4g"),
            _fmt(r["openloop_frozen_sway_r_T_deg_s"], ".3g"),
            _fmt(r["openloop_frozen_sway_v_T_m_s"], ".3g"), settle,
            _fmt(r["openloop_steady_turn_psi_T_deg"], ".4g"),
            "yes" if r["success"] and r["success_heading"] else "NO")))
    return t


def rate_table(rows: list[dict[str, Any]]) -> Any:
    from rich.table import Table

    t = Table(title="Coupled T* (ending straight) with a rudder rate limit", header_style="bold")
    for c in ("vehicle", "dpsi deg", "rate limit deg/s", "T* s", "T*/T*(no limit)",
              "structure", "verified"):
        t.add_column(c, justify="left" if c in ("vehicle", "structure") else "right")
    for r in rows:
        t.add_row(*(_text(x) for x in (
            r["vehicle"], _fmt(r["dpsi_deg"], "g"), _fmt(r["rate_limit_deg_s"], "g"),
            _fmt(r["T_star_s"], ".6g"), _fmt(r["growth"], ".4f"), r["structure"],
            "yes" if r["success"] else "NO")))
    return t


def speed_table(sp: dict[str, Any]) -> Any:
    from rich.table import Table

    t = Table(title=f"Coupled solve speed on {sp['vehicle']} ({sp['psi3_deg']:g} deg, ending "
                    "straight; medians)", header_style="bold")
    for c in ("what", "wall", "CPU", "target", "where the time goes (mean)"):
        t.add_column(c, justify="left" if c in ("what", "where the time goes (mean)")
                     else "right")
    names = {"cold": "refined solve from cold (NLPs built)",
             "cached": "refined solve, NLPs cached (discovery + refinement)",
             "warm": "re-solve with a new psi3 (warm start)"}
    for k in ("cold", "cached", "warm"):
        e = sp[k]
        where = ", ".join(f"{n.removesuffix('_s')} {v * 1e3:.0f} ms"
                          for n, v in sorted(e["stages_mean_s"].items(), key=lambda kv: -kv[1])
                          if v >= 5e-4)
        tgt = sp["targets_s"].get(k)
        t.add_row(*(_text(x) for x in (names[k], f"{e['median_wall_s'] * 1e3:.1f} ms",
                                       f"{e['median_cpu_s'] * 1e3:.1f} ms",
                                       "-" if tgt is None else f"<= {tgt * 1e3:g} ms", where)))
    return t


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_tables(out: Path, rows: list[dict[str, Any]], rrows: list[dict[str, Any]],
                 meta: dict[str, Any]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, rs in (("coupled.csv", rows), ("coupled_rate.csv", rrows)):
        p = out / name
        keys = list(rs[0].keys()) if rs else []
        with open(p, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for r in rs:
                w.writerow({k: (json.dumps(v) if isinstance(v, list) else v)
                            for k, v in r.items()})
        paths.append(p)
    p = out / "coupled.json"
    p.write_text(json.dumps(_plain({**meta, "rows": rows, "rate_rows": rrows}), indent=1),
                 encoding="utf-8")
    paths.append(p)
    return paths


def _environment() -> dict[str, Any]:
    import casadi

    return {"python": platform.python_version(), "numpy": np.__version__,
            "casadi": casadi.__version__, "machine": platform.machine(),
            "platform": platform.platform()}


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
        st = res.at(tt)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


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
        st = res.at(tt)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


# =============================================================================== command
def _has_option(parents: Sequence[argparse.ArgumentParser], opt: str) -> bool:
    return any(opt in p._option_string_actions for p in parents)


def add_options(p: argparse.ArgumentParser,
                parents: Sequence[argparse.ArgumentParser] = ()) -> None:
    """The options of ``coupled`` (those a parent already defines are not added again)."""
    if not _has_option(parents, "--out"):
        p.add_argument("--out", type=Path, default=Path("tot-bench-results"),
                       help="output folder (default: ./tot-bench-results)")
    if not _has_option(parents, "--no-progress"):
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--coupled-presets", default="all", metavar="NAMES",
                   help="coupled vehicles (tot_vehicle presets), comma separated, 'all' "
                        "(default) or 'none'")
    p.add_argument("--coupled-vehicle", action="append", default=[], metavar="FILE",
                   help="a coupled vehicle TOML file (repeatable), added to the presets")
    p.add_argument("--degrees", default=",".join(f"{d:g}" for d in DEFAULT_DEGREES),
                   help="heading changes in deg, comma separated (default 5 to 180)")
    p.add_argument("--rates", default=",".join(f"{r:g}" for r in DEFAULT_RATES_DEG_S),
                   help="rudder rate limits in deg/s for the rate table ('' for none)")
    p.add_argument("--rate-degrees", default=",".join(f"{d:g}" for d in RATE_DEGREES),
                   help="heading changes (deg) of the rate table")
    p.add_argument("--figure-degrees", default="90",
                   help="heading changes (deg) with trajectory and path figures ('' none)")
    p.add_argument("--quick", action="store_true",
                   help=f"degrees {','.join(map(str, QUICK_DEGREES))}, one rate limit, no "
                        "speed run")
    p.add_argument("--speed", action="store_true",
                   help="also time the coupled solver (cold, cached, warm re-solve)")
    p.add_argument("--no-figures", action="store_true", help="no PNG figures")


def register(subparsers: Any, parents: Sequence[argparse.ArgumentParser] = ()) -> Any:
    """Add the ``coupled`` subcommand to a ``tot-bench`` parser's subparsers."""
    p = subparsers.add_parser(
        "coupled", parents=list(parents),
        help="the closed form against the minimum-time turn of the coupled vehicle",
        description=__doc__.split("\n\n")[0].replace("``", ""))
    add_options(p, parents)
    p.set_defaults(func=run)
    return p


def _usage(msg: str) -> None:
    """A usage error: one clean line on stderr, exit status 2."""
    sys.stderr.write(f"tot-bench coupled: error: {msg}\n")
    raise SystemExit(2)


def _numbers(text: str, what: str) -> list[float]:
    try:
        vals = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        _usage(f"{what}: not a list of numbers: {text!r}")
    if any(not math.isfinite(v) or v <= 0 for v in vals):
        _usage(f"{what}: every value must be a finite number > 0")
    return vals


def run(args: argparse.Namespace, console: Any, command: str) -> int:
    """Run ``tot-bench coupled``; returns the exit status (0, 1 unverified, 130 interrupted)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    t_start = time.perf_counter()
    degrees = QUICK_DEGREES if args.quick else _numbers(args.degrees, "--degrees")
    rates = _numbers(args.rates, "--rates")
    if args.quick and rates:
        rates = rates[1:2] or rates[:1]
    rate_degrees = _numbers(args.rate_degrees, "--rate-degrees") if rates else []
    if args.quick:
        rate_degrees = [90.0]
    fig_degrees = [] if args.no_figures else _numbers(args.figure_degrees, "--figure-degrees")
    if any(d > 360 for d in list(degrees) + list(rate_degrees)):
        _usage("heading changes must be <= 360 deg")
    vehicles = _vehicles(args.coupled_presets, args.coupled_vehicle)
    if not vehicles:
        _usage("no coupled vehicle selected (--coupled-presets none and no --coupled-vehicle)")
    out: Path = args.out
    rows: list[dict[str, Any]] = []
    rrows: list[dict[str, Any]] = []
    keep: dict[tuple[str, float], dict[str, Any]] = {}
    all_deg = sorted(set(degrees) | set(fig_degrees))
    n_tasks = len(vehicles) * (len(all_deg) + len(rate_degrees) * len(rates))
    meta: dict[str, Any] = {"command": command, "environment": _environment(),
                            "vehicles": {n: {"source": v.source, "U0": v.U0,
                                             "delta_max_deg": math.degrees(v.delta_max)}
                                         for n, v in vehicles.items()},
                            "checked": _checked_text()}
    interrupted = False
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), console=console,
                        disable=bool(getattr(args, "no_progress", False)), transient=False)
    try:
        with progress:
            task = progress.add_task("coupled", total=n_tasks)

            def step(what: str) -> None:
                progress.update(task, advance=1, description=f"coupled: {what}")

            coupled_rows(vehicles, all_deg, step, rows, keep)
            base = {(r["vehicle"], r["dpsi_deg"]): r["T_star_s"] for r in rows if r["success"]}
            if rates:
                rate_rows(vehicles, rate_degrees, rates, base, step, rrows)
    except KeyboardInterrupt:
        interrupted = True
    table_rows = [r for r in rows if r["dpsi_deg"] in set(map(float, degrees))]
    meta["interrupted"] = interrupted
    meta["wall_s"] = time.perf_counter() - t_start
    speed = None
    if args.speed and not args.quick and not interrupted:
        try:
            veh = vehicles.get("remus100_prestero", next(iter(vehicles.values())))
            speed = speed_figures(veh)
            (out / "coupled_speed.json").parent.mkdir(parents=True, exist_ok=True)
            (out / "coupled_speed.json").write_text(json.dumps(_plain(speed), indent=1),
                                                    encoding="utf-8")
        except KeyboardInterrupt:
            interrupted = True
    paths = write_tables(out, table_rows, rrows, meta)
    if table_rows:
        for name in vehicles:
            sub = [r for r in table_rows if r["vehicle"] == name]
            if sub:
                console.print(rich_table(sub, f"{name}: closed form vs coupled minimum-time turn"))
    if rrows:
        console.print(rate_table(rrows))
    if speed:
        console.print(speed_table(speed))
    if not interrupted and not args.no_figures:
        for (name, deg), entry in keep.items():
            if deg in set(map(float, fig_degrees)):
                tag = f"{_slug(name)}_{deg:g}"
                title = f"{name}: {deg:g} deg turn"
                paths.append(plot_trajectory(entry, out / f"coupled_trajectory_{tag}.png",
                                             title))
                paths.append(plot_path(entry, out / f"coupled_path_{tag}.png", title))
        if table_rows:
            paths.append(plot_ratios(table_rows, rrows, out / "coupled_ratio.png"))
    from rich.text import Text

    console.print(Text(f"wrote {', '.join(p.name for p in paths)} in {out} "
                       f"({time.perf_counter() - t_start:.1f} s)"))
    bad = [r for r in rows if not (r["success"] and r["success_heading"])] + [
        r for r in rrows if not r["success"]]
    if interrupted:
        console.print(Text("interrupted: the finished rows are saved", style="yellow"))
        return EXIT_INTERRUPTED
    console.print(Text(_checked_text()))
    if bad:
        console.print(Text(f"{len(bad)} coupled optimum(s) NOT verified:", style="bold red"))
        for r in bad[:20]:
            console.print(Text(f"  {r['vehicle']} {r['dpsi_deg']:g} deg: {r['message']}"))
        return EXIT_UNVERIFIED
    return 0


def _checked_text() -> str:
    return ("Checked for every coupled optimum: the refined rudder schedule re-integrated "
            "independently (CVODES) meets the target to 1e-7 of the turn's scale; for "
            "bang-bang and fin-lag turns Pontryagin's switching function changes sign at each "
            "switch and nowhere else (H = 0); where a discovery collocation ran, T* is not "
            "above its T. Closed-form T from tot_closedform.plan on each reduction; open-loop "
            "figures from tot_vehicle.simulate. Not checked: global optimality beyond the "
            "discovered structure.")


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def default_suite_part(out: Path, console: Any, progress: bool = True) -> int:
    """The quick coupled part of the default ``tot-bench`` suite (well under 15 s): both
    presets at 10, 45, 90 and 180 deg, one rate limit at 90 deg, figures at 90 deg."""
    ns = argparse.Namespace(out=Path(out), no_progress=not progress, coupled_presets="all",
                            coupled_vehicle=[], degrees="", rates="15", rate_degrees="90",
                            figure_degrees="90", quick=True, speed=False, no_figures=False)
    return run(ns, console, "tot-bench (default suite: coupled part)")


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.coupled [options]`` (the options of ``tot-bench coupled``)."""
    from rich.console import Console

    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m benchmarks.coupled",
                                 description=__doc__.split("\n\n")[0].replace("``", ""))
    add_options(ap)
    args = ap.parse_args(argv)
    console = Console(width=220) if not sys.stdout.isatty() else Console()
    command = "python -m benchmarks.coupled " + " ".join(shlex.quote(a) for a in argv)
    try:
        return run(args, console, command.strip())
    except KeyboardInterrupt:  # outside the loop (e.g. while writing)
        return EXIT_INTERRUPTED
    except (ValueError, OSError) as exc:
        console.print(f"tot-bench coupled: error: {type(exc).__name__}: {exc}", markup=False)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
