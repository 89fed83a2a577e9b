"""``tot-bench compare`` (and the default suite): every method on every case, tables, figures,
report, and the exit status of the agreement checks."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from .cases import Case, default_cases, long_move_distance, reference_rate
from .report import method_names, summarize

__all__ = ["select_cases", "rich_table", "summary_table", "failures_of", "write_outputs",
           "fig2_case"]


def select_cases(models: dict[str, Any], *, direction: str = "both", limit: str = "both",
                 move: str = "both", rates: str = "both", label: str | None = None,
                 intervals: tuple[int, ...] = (25, 50, 100, 200),
                 distances: tuple[float, ...] | None = None,
                 max_cases: int | None = None, guess: str = "plan"
                 ) -> list[tuple[Case, Any]]:
    """The default cases of each model, filtered; ``guess="search"`` solves the numeric
    problems without the closed form's warm start (tot_numeric's ``initial_guess``)."""
    from dataclasses import replace

    out: list[tuple[Case, Any]] = []
    for name, m in models.items():
        kw = {} if distances is None else {"distances": tuple(distances)}
        for c in default_cases(name, m, intervals=tuple(intervals), **kw):
            if direction == "pos" and c.dpsi < 0 or direction == "neg" and c.dpsi > 0:
                continue
            if limit == "yes" and c.r_max is None or limit == "no" and c.r_max is not None:
                continue
            if move in ("short", "long") and c.move != move:
                continue
            moving = c.r0 != 0.0 or c.r3 != 0.0
            if rates == "rest" and moving or rates == "moving" and not moving:
                continue
            if label and label not in c.label:
                continue
            out.append((c if guess == "plan" else replace(c, guess=guess), m))
    return out[:max_cases] if max_cases else out


def failures_of(rows: list[dict[str, Any]]) -> list[str]:
    return [f"{r['vehicle']} {r.get('label', '')} (dpsi = {r['dpsi']:.6g}): {f}"
            for r in rows for f in (r.get("failures") or [])]


def _e(x: Any) -> str:
    if not isinstance(x, float) or math.isnan(x):
        return "-"
    return f"{x:+.1e}"


def rich_table(rows: list[dict[str, Any]], title: str = "") -> Any:
    from rich.table import Table

    ms = method_names(rows)
    t = Table(title=title, show_lines=False, header_style="bold", pad_edge=False)
    for c in ("vehicle", "case", "dpsi", "T* plan (s)", "T paper (s)"):
        t.add_column(c, justify="right" if c not in ("vehicle", "case") else "left")
    for m in ms:
        t.add_column(f"rel {m}", justify="right")
    t.add_column("mp ms", justify="right")
    colls = [m for m in ms if m.startswith("coll")]
    if colls:
        t.add_column(f"{colls[-1]} ms", justify="right")
    t.add_column("ok")
    for r in rows:
        src = str(r.get("paper_source", ""))
        mark = "" if src.startswith("paper") else ("*" if src.startswith("numeric") else "")
        tp = r.get("T_paper", math.nan)
        cells = [r["vehicle"], r.get("label", ""), f"{r['dpsi']:.4g}",
                 f"{r.get('T_plan', math.nan):.9f}",
                 ("-" if not isinstance(tp, float) or math.isnan(tp) else f"{tp:.9f}{mark}")]
        cells += [_e(r.get(f"rel_{m}", math.nan)) for m in ms]
        cells.append(f"{1e3 * r.get('multiphase_solve_s', math.nan):.1f}")
        if colls:
            cells.append(f"{1e3 * r.get(f'{colls[-1]}_solve_s', math.nan):.1f}")
        cells.append("[green]ok[/]" if not r.get("failures") else "[red]FAIL[/]")
        t.add_row(*cells)
    t.caption = ("rel = (T - T*)/T* against plan(); * paper column: a short move (or no rate "
                 "limit) handed to tot_numeric as the paper prescribes")
    return t


def summary_table(summary: list[dict[str, Any]], title: str = "Summary") -> Any:
    from rich.table import Table

    t = Table(title=title, header_style="bold")
    for c in ("method", "cases", "max |rel err|", "median |rel err|", "median time (ms)",
              "failed checks"):
        t.add_column(c, justify="left" if c == "method" else "right")
    for s in summary:
        t.add_row(s["method"], str(s["cases"]), f"{s['max_abs_rel']:.3g}",
                  f"{s['median_abs_rel']:.3g}", f"{1e3 * s['median_time_s']:.3g}",
                  ("[red]" if s["failures"] else "[green]") + f"{s['failures']}[/]")
    return t


def fig2_case(model: Any) -> tuple[float, float, float, float]:
    """A long rate-limited rest-to-rest move with all three periods (like the paper's Fig. 2):
    ``(dpsi, r0, r3, r_max)`` with ``r_max = 0.8 r_ref``, ``dpsi = 3 D``."""
    r_lim = 0.8 * reference_rate(model)
    return 3.0 * long_move_distance(model, r_lim), 0.0, 0.0, r_lim


def write_outputs(out: Path, rows: list[dict[str, Any]], models: dict[str, Any], *,
                  env: dict[str, Any], tol: Any, command: str, t_start: float,
                  figures: bool = True, speed: dict[str, Any] | None = None,
                  stem: str = "results", console: Any = None,
                  extra_figures: list[Path] | None = None,
                  extra_tables: list[Path] | None = None,
                  extra_failures: list[str] | None = None) -> dict[str, Any]:
    """CSV, JSON, figures and report.md for compare-style rows; returns the JSON payload."""
    from . import plots
    from .report import write_csv, write_json, write_report

    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(rows)
    fails = failures_of(rows) + list(extra_failures or [])
    tables = [write_csv(out / f"{stem}.csv", rows, env)]
    figs: list[Path] = []
    pen: list[dict[str, Any]] = []
    if figures and rows:
        figs.append(plots.plot_convergence(rows, out / "convergence.png"))
        figs.append(plots.plot_accuracy(rows, tol, out / "accuracy.png"))
        pen = plots.paper_penalty_table(models)
        if pen:
            figs.append(plots.plot_paper_penalty(pen, out / "paper_vs_optimum.png"))
            tables.append(write_csv(out / "paper_vs_optimum.csv", pen))
        name = next(iter(models))
        m = models[name]
        try:
            from tot_closedform.paper import paper_trajectory

            from .runner import get_solver

            dpsi, r0, r3, rm = fig2_case(m)
            res = get_solver("multiphase").solve(m, 0.0, dpsi, r0, r3, rm)
            try:
                pt = paper_trajectory(m, 0.0, dpsi, r0, r3, r1=rm)
            except Exception:
                pt = None
            figs.append(plots.plot_trajectory(m, 0.0, dpsi, r0, r3, rm, res,
                                              out / "trajectory.png", paper=pt))
        except Exception as exc:  # a figure must not hide the table
            if console is not None:
                console.print(f"[yellow]trajectory figure skipped: {exc}[/]")
    if speed is not None:
        figs.append(plots.plot_speed(speed["entries"], out / "speed.png"))
        tables.append(write_csv(out / "speed.csv", speed["entries"]))
    figs += list(extra_figures or [])
    tables += list(extra_tables or [])
    wall = time.perf_counter() - t_start
    payload = {"command": command, "wall_time_s": wall, "environment": env,
               "tolerances": tol.to_dict(), "summary": summary, "failures": fails,
               "vehicles": {k: {"Iz": v.Iz, "N_rdot": v.N_rdot, "N_r": v.N_r, "N_rr": v.N_rr,
                                "u_max": v.u_max, "u_min": v.u_min, "a": v.a, "b": v.b,
                                "alpha": v.alpha, "terminal_rate_max": v.terminal_rate_max,
                                "terminal_rate_min": v.terminal_rate_min}
                            for k, v in models.items()},
               "rows": rows}
    if speed is not None:
        payload["speed"] = speed
    if pen:
        payload["paper_vs_optimum"] = pen
    tables.insert(1, write_json(out / f"{stem}.json", payload))
    extra = ["Relative error: `(T - T*)/T*` against the closed form `plan()`. Paper column: the "
             "paper's three-period equations (errata corrected) with the cruise at `r_max`; "
             "moves without a rate limit (the paper's `r1*` is then the terminal rate: no move "
             "is long) and short moves are handed to tot_numeric (multiphase) as the paper "
             "prescribes, marked `numeric (...)` in `paper_source`.",
             "", "Numeric initial guess: " + ("the closed form (tot_numeric's default warm "
                                               "start)" if not rows or rows[0].get("guess",
                                               "plan") == "plan" else
                                               "none (`--cold`: structure search, heuristic "
                                               "start; independent of plan())") + ".",
             "", f"Tolerances: multiphase `|rel| <= {tol.multiphase:g}`, paper equations "
             f"`|rel| <= {tol.paper:g}`, collocation `rel >= -{tol.collocation_c:g}/N^2`."]
    write_report(out, title="tot-bench: closed form against the numeric optimum", env=env,
                 command=command, wall_s=wall, summary=summary, figures=figs, tables=tables,
                 failures=fails, speed=speed["entries"] if speed else None, extra=extra)
    return payload
