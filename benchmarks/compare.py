"""``tot-bench compare`` (and the default suite): every method on every case, tables, figures,
report, and the exit status of the agreement checks."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from . import interrupt
from .cases import Case, default_cases, long_move_distance, reference_rate
from .report import method_names, summarize

__all__ = ["select_cases", "rich_table", "summary_table", "failures_of", "write_outputs",
           "fig2_case", "checks_done", "TABLE_NOTES"]


def select_cases(models: dict[str, Any], *, direction: str = "both", limit: str = "both",
                 move: str = "both", rates: str = "both", label: str | None = None,
                 intervals: tuple[int, ...] = (25, 50, 100, 200),
                 distances: tuple[float, ...] | None = None,
                 max_cases: int | None = None, guess: str = "plan",
                 ipopt: tuple[tuple[str, Any], ...] = ()) -> list[tuple[Case, Any]]:
    """The default cases of each model, filtered; ``guess="search"`` solves the numeric
    problems without the closed form's warm start (tot_numeric's ``initial_guess``), ``ipopt``
    are Ipopt options of every numeric solve.

    ``label`` is a shell-style pattern matched against the whole case label
    (:func:`fnmatch.fnmatchcase`): ``"5D+"`` is that one case, ``"5D+*"`` every positive
    5 D move, ``"*lim*"`` every rate-limited case. ``max_cases`` keeps the first ones (>= 1)."""
    from dataclasses import replace
    from fnmatch import fnmatchcase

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
            if label is not None and not fnmatchcase(c.label, label):
                continue
            out.append((replace(c, guess=guess, ipopt=tuple(ipopt)), m))
    return out[:max_cases] if max_cases is not None else out


def failures_of(rows: list[dict[str, Any]]) -> list[str]:
    return [f"{r['vehicle']} {r.get('label', '')} (dpsi = {r['dpsi']:.6g}): {f}"
            for r in rows for f in (r.get("failures") or [])]


def _e(x: Any) -> str:
    if not isinstance(x, float) or math.isnan(x):
        return "-"
    return f"{x:+.1e}"


def _cell(text: str, style: str = "") -> Any:
    from rich.text import Text

    return Text(text, style=style)


#: What the marks of the per-case table mean (the table's caption and report.md).
TABLE_NOTES = ("rel = (T - T*)/T* against plan() (0 when T* = T = 0, a zero move); "
               "* in the paper column: a short move, or a move without a rate limit, handed to "
               "tot_numeric (multiphase) as the paper prescribes; - : not applicable (the "
               "paper's equations divide by a: not for a = 0; paper_source in results.csv "
               "says why) or not measured")


def rich_table(rows: list[dict[str, Any]], title: str = "") -> Any:
    """The per-case table; every cell is plain text (vehicle names are printed verbatim)."""
    from rich.table import Table

    ms = method_names(rows)
    t = Table(title=_cell(title), show_lines=False, header_style="bold", pad_edge=False)
    for c in ("vehicle", "case", "dpsi (rad)", "T* plan (s)", "T paper (s)"):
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
        mark = "*" if src.startswith("numeric") else ""
        tp = r.get("T_paper", math.nan)
        cells = [r["vehicle"], r.get("label", ""), f"{r['dpsi']:.4g}",
                 f"{r.get('T_plan', math.nan):.9f}",
                 ("-" if not isinstance(tp, float) or math.isnan(tp) else f"{tp:.9f}{mark}")]
        cells += [_e(r.get(f"rel_{m}", math.nan)) for m in ms]
        cells.append(f"{1e3 * r.get('multiphase_solve_s', math.nan):.1f}")
        if colls:
            cells.append(f"{1e3 * r.get(f'{colls[-1]}_solve_s', math.nan):.1f}")
        ok = not r.get("failures")
        t.add_row(*[_cell(str(c)) for c in cells],
                  _cell("ok", "green") if ok else _cell("FAIL", "red"))
    t.caption = _cell(TABLE_NOTES)
    return t


def summary_table(summary: list[dict[str, Any]], title: str = "Summary") -> Any:
    from rich.table import Table

    t = Table(title=_cell(title), header_style="bold")
    for c in ("method", "cases", "max |rel err|", "median |rel err|", "median time (ms)",
              "failed checks"):
        t.add_column(c, justify="left" if c == "method" else "right")
    for s in summary:
        t.add_row(_cell(s["method"]), _cell(str(s["cases"])), _cell(f"{s['max_abs_rel']:.3g}"),
                  _cell(f"{s['median_abs_rel']:.3g}"),
                  _cell(f"{1e3 * s['median_time_s']:.3g}"),
                  _cell(str(s["failures"]), "red" if s["failures"] else "green"))
    return t


def fig2_case(model: Any) -> tuple[float, float, float, float]:
    """A long rate-limited rest-to-rest move with all three periods (like the paper's Fig. 2):
    ``(dpsi, r0, r3, r_max)`` with ``r_max = 0.8 r_ref``, ``dpsi = 3 D``."""
    r_lim = 0.8 * reference_rate(model)
    return 3.0 * long_move_distance(model, r_lim), 0.0, 0.0, r_lim


def checks_done(tol: Any, rows: list[dict[str, Any]]) -> list[str]:
    """The checks behind the exit status, in words (for report.md)."""
    ns = sorted({int(k[6:]) for r in rows for k in r if k.startswith("T_coll") and
                 k[6:].isdigit()})
    out = [f"multiphase Ipopt: success and |T - T*|/T* <= {tol.multiphase:g} against plan()",
           f"the paper's equations (long rate-limited moves): |T - T*|/T* <= {tol.paper:g}; "
           f"the moves the paper hands to a numeric solver: as multiphase"]
    if ns:
        out.append("collocation N = " + ", ".join(map(str, ns)) + ": Ipopt converged and "
                   f"(T - T*)/T* >= -{tol.collocation_c:g}/N^2 (never shorter than the "
                   "optimum beyond its discretisation error; longer is allowed)")
    return out


def write_outputs(out: Path, rows: list[dict[str, Any]], models: dict[str, Any], *,
                  env: dict[str, Any], tol: Any, command: str, t_start: float,
                  figures: bool = True, speed: dict[str, Any] | None = None,
                  stem: str = "results", console: Any = None,
                  extra_figures: list[Path] | None = None,
                  extra_tables: list[Path] | None = None,
                  extra_failures: list[str] | None = None,
                  extra_checks: list[str] | None = None,
                  extra_report: list[str] | None = None,
                  record: Any = None) -> dict[str, Any]:
    """CSV, JSON, figures and report.md for compare-style rows; returns the JSON payload.
    ``extra_report``: Markdown lines appended to report.md (the default suite's parts).

    ``record`` (a :class:`benchmarks.engine.RunRecord`) says how many cases this run solved
    and how many it resumed; the report says so."""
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
            from .runner import get_solver, paper_construction

            dpsi, r0, r3, rm = fig2_case(m)
            res = get_solver("multiphase").solve(m, 0.0, dpsi, r0, r3, rm)
            interrupt.checkpoint()
            try:
                pt = paper_construction(m, 0.0, dpsi, r0, r3, rm)
            except ValueError:  # a = 0, a short move: no paper curve
                pt = None
            figs.append(plots.plot_trajectory(m, 0.0, dpsi, r0, r3, rm, res,
                                              out / "trajectory.png", paper=pt))
        except Exception as exc:  # a figure must not hide the table
            if console is not None:
                from .commands.options import say

                say(console, f"trajectory figure skipped: {type(exc).__name__}: {exc}",
                    "yellow")
    if speed is not None:
        figs.append(plots.plot_speed(speed["entries"], out / "speed.png"))
        tables.append(write_csv(out / "speed.csv", speed["entries"]))
    figs += list(extra_figures or [])
    tables += list(extra_tables or [])
    wall = time.perf_counter() - t_start
    resumed = getattr(record, "resumed", 0)
    payload = {"command": command, "wall_time_s": wall, "environment": env,
               "tolerances": tol.to_dict(), "summary": summary, "failures": fails,
               "cases": len(rows), "cases_solved": getattr(record, "solved", len(rows)),
               "cases_resumed": resumed,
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
    extra = ["Relative error: `(T - T*)/T*` against the closed form `plan()` (a zero move, "
             "`T* = 0`, counts as exact only when the method also returns `T = 0`). Paper "
             "column: the paper's three-period equations (errata corrected) with the cruise at "
             "`r_max`; moves without a rate limit (the paper's `r1*` is then the terminal rate: "
             "no move is long) and short moves are handed to tot_numeric (multiphase) as the "
             "paper prescribes, marked `numeric (...)` in `paper_source`; `n/a (...)` where "
             "the paper's equations do not apply (they divide by `a`: not for `a = 0`).",
             "", "Numeric initial guess: " + ("the closed form (tot_numeric's default warm "
                                               "start)" if not rows or rows[0].get("guess",
                                               "plan") == "plan" else
                                               "none (`--cold`: structure search, heuristic "
                                               "start; independent of plan())") + "."]
    if pen:
        extra += ["", "`paper_vs_optimum.png` / `.csv`: the time penalty of the paper's "
                  "construction cruising at `k r_inf` against the unconstrained optimum, rest "
                  "to rest. `source = short`: the move is short for that cruise rate (it never "
                  "reaches `r1`); the paper hands it to a numeric solver, whose optimum is "
                  "`plan(r_max = r1)` = `T*`: no penalty (drawn as x on the figure's floor)."]
    if record is not None:
        extra += ["", f"Cases: {len(rows)}; solved by this run: {record.solved}; resumed from "
                  f"`{Path(record.jsonl).name}` (solved earlier by the same software for the "
                  f"same vehicles): {record.resumed}."
                  + (f" {record.stale} stale line(s) of other software or vehicle numbers "
                     "were solved again." if record.stale else "")
                  + " Compute times are those of the run that solved each case."]
    extra += ["", *(extra_report or [])]
    checks = checks_done(tol, rows) + list(extra_checks or [])
    write_report(out, title="tot-bench: closed form against the numeric optimum", env=env,
                 command=command, wall_s=wall, summary=summary, figures=figs, tables=tables,
                 failures=fails, speed=speed["entries"] if speed else None, extra=extra,
                 checks=checks)
    return payload
