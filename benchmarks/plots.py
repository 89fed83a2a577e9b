"""Figures of the benchmark (matplotlib, PNG), units on every axis.

No backend is selected here (library code never does): ``tot-bench`` selects Agg when
``MPLBACKEND`` is unset, a caller chooses its own.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from .report import method_names

__all__ = ["plot_trajectory", "plot_convergence", "plot_paper_penalty", "plot_accuracy",
           "plot_speed", "paper_penalty_table", "save_figure"]


def save_figure(fig: Any, path: Path) -> Path:
    """Save ``fig`` (a pyplot figure or a bare ``matplotlib.figure.Figure``) as ``path`` (120
    dpi, the folder created) and close it; nothing is written after an interrupt."""
    from . import interrupt

    if interrupt.interrupted():  # nothing is written after an interrupt
        plt.close(fig)
        raise KeyboardInterrupt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_trajectory(model: Any, psi0: float, psi3: float, r0: float, r3: float,
                    r_max: float | None, numeric: Any, path: Path, title: str = "",
                    paper: Any = None) -> Path:
    """Torque, yaw rate, yaw acceleration and heading against time (like the paper's Fig. 2):
    the closed form :func:`tot_closedform.plan` as lines, the Ipopt (multiphase) solution as
    markers, the paper's three-period equations (if given) dashed."""
    from tot_closedform import plan

    tr = plan(model, psi0, psi3, r0, r3, r_max)
    t = np.linspace(0.0, tr.duration, 1200)
    t[-1] = np.nextafter(tr.duration, 0.0)  # the last torque, not the holding torque after T
    st = tr.at(t)
    fig, axs = plt.subplots(4, 1, figsize=(7.5, 9.0), sharex=True)
    labels = [("u (N m)", st.u), ("r (rad/s)", st.r), ("r' (rad/s$^2$)", st.rdot),
              ("psi (rad)", st.psi)]
    for ax, (lab, y) in zip(axs, labels, strict=True):
        ax.plot(t, y, "-", color="C0", lw=1.8, label="closed form plan()")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        for s in tr.switch_times:
            ax.axvline(s, color="0.6", lw=0.8, ls=":")
    if paper is not None:
        tp = np.linspace(0.0, paper.duration, 600)
        tp[-1] = np.nextafter(paper.duration, 0.0)
        ps = paper.at(tp)
        for ax, y in zip(axs, (ps.u, ps.r, ps.rdot, ps.psi), strict=True):
            ax.plot(tp, y, "--", color="C3", lw=1.2, label="paper eq. 10-33 (corrected)")
    if numeric is not None and getattr(numeric, "t", None) is not None and len(numeric.t):
        from tot_closedform.dynamics import yaw_acceleration

        tn, un, rn, pn = (np.asarray(x, float) for x in (numeric.t, numeric.u, numeric.r,
                                                           numeric.psi))
        rdn = yaw_acceleration(rn, un, model.a, model.b, model.alpha)
        step = max(1, len(tn) // 80)
        for ax, y in zip(axs, (un, rn, rdn, pn), strict=True):
            ax.plot(tn[::step], y[::step], "o", ms=3.5, mfc="none", color="C1",
                    label=f"Ipopt {getattr(numeric, 'method', '')} (T = {numeric.duration:.9g} s)")
    axs[0].legend(loc="best", fontsize=8)
    axs[-1].set_xlabel("t (s)")
    rm = "none" if r_max is None else f"{r_max:.4g} rad/s"
    fig.suptitle(title or f"{model.name}: {psi0:.4g} -> {psi3:.4g} rad, r0 = {r0:.3g}, "
                 f"r3 = {r3:.3g} rad/s, r_max = {rm}; T* = {tr.duration:.9g} s", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_convergence(rows: list[dict[str, Any]], path: Path) -> Path:
    """Relative arrival-time error of collocation against N (every case, thin; median, bold),
    with the 0.5/N^2 and 1.5/N^2 guides and multiphase as a reference line."""
    ms = [m for m in method_names(rows) if m.startswith("coll")]
    ns = np.array([int(m[4:]) for m in ms], float)
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    floor = 1e-16
    allv = []
    for r in rows:
        v = np.array([abs(r.get(f"rel_{m}", math.nan)) for m in ms], float)
        if np.isfinite(v).any():
            ax.loglog(ns, np.maximum(v, floor), "-", color="0.75", lw=0.7)
            allv.append(v)
    if allv:
        med = np.nanmedian(np.array(allv), axis=0)
        mx = np.nanmax(np.array(allv), axis=0)
        ax.loglog(ns, med, "o-", color="C0", lw=2.2, label="collocation, median over cases")
        ax.loglog(ns, mx, "s--", color="C0", lw=1.2, label="collocation, max over cases")
    if len(ns):
        nn = np.geomspace(ns.min(), ns.max(), 50)
        ax.loglog(nn, 0.5 / nn**2, ":", color="k", lw=1, label="0.5/N$^2$")
        ax.loglog(nn, 1.5 / nn**2, "-.", color="k", lw=1, label="1.5/N$^2$")
    mp = [abs(r.get("rel_multiphase", math.nan)) for r in rows]
    mp = [x for x in mp if math.isfinite(x)]
    if mp:
        ax.axhline(max(max(mp), floor), color="C2", lw=1.6,
                   label=f"multiphase, max over cases ({max(mp):.2g})")
        ax.axhline(max(float(np.median(mp)), floor), color="C2", lw=1.0, ls="--",
                   label=f"multiphase, median ({float(np.median(mp)):.2g})")
    if len(ns):
        ax.set_xticks(ns)
        ax.set_xticklabels([f"{int(n)}" for n in ns])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("collocation intervals N (count)")
    ax.set_ylabel("|T - T*| / T*  (relative, dimensionless)")
    ax.set_title(f"Convergence of the arrival time ({len(rows)} cases; thin grey: each case, "
                 f"values below {floor:g} drawn at {floor:g})", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def paper_penalty_table(models: dict[str, Any], ks: np.ndarray | None = None,
                        dpsis: tuple[float, ...] = (math.pi / 2, math.pi, 2 * math.pi)
                        ) -> list[dict[str, Any]]:
    """Time penalty ``T_paper(k)/T* - 1`` of the paper's construction cruising at ``k`` times the
    terminal rate, against the unconstrained optimum ``T*`` (rest to rest). Where the move is
    short for that cruise rate the paper hands it to a numeric solver; the exact rate-limited
    optimum ``plan(r_max = k r_inf)`` stands in and the point is marked ``short``."""
    from tot_closedform import plan
    from tot_closedform.errors import ShortMoveError

    from .runner import paper_construction

    ks = np.array([0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.97, 0.99]) if ks is None else ks
    out = []
    for name, m in models.items():
        rinf = min(m.terminal_rate_max, -m.terminal_rate_min)
        if not math.isfinite(rinf) or m.a == 0.0:
            continue
        for d in dpsis:
            T0 = plan(m, 0.0, d).duration
            for k in ks:
                r1 = float(k) * rinf
                try:
                    T = paper_construction(m, 0.0, d, 0.0, 0.0, r1).duration
                    src = "paper"
                except ShortMoveError:
                    T = plan(m, 0.0, d, r_max=r1).duration
                    src = "short"
                out.append({"vehicle": name, "dpsi": d, "k": float(k), "T_star": T0,
                            "T_paper": T, "penalty": T / T0 - 1.0, "source": src})
    return out


#: Penalties below this (%) are drawn on it: a log axis has no 0 (short moves: exactly 0).
PENALTY_FLOOR_PCT = 1e-4


def plot_paper_penalty(table: list[dict[str, Any]], path: Path) -> Path:
    """The paper against the optimum: time penalty (%) of cruising at ``k r_inf``, per vehicle.

    o: the paper's three-period equations; x: a short move for that cruise rate (it never
    reaches ``r1``: the paper hands it to a numeric solver, whose optimum is ``T*`` itself, a
    penalty of 0), drawn on the floor :data:`PENALTY_FLOOR_PCT`."""
    names = list(dict.fromkeys(r["vehicle"] for r in table))
    fig, axs = plt.subplots(1, max(1, len(names)), figsize=(4.4 * max(1, len(names)), 4.9),
                            sharey=True, squeeze=False)
    floor = PENALTY_FLOOR_PCT
    for ax, name in zip(axs[0], names, strict=False):
        rs = [r for r in table if r["vehicle"] == name]
        for i, d in enumerate(dict.fromkeys(r["dpsi"] for r in rs)):
            sub = [r for r in rs if r["dpsi"] == d]
            k = np.array([r["k"] for r in sub])
            p = np.array([100.0 * r["penalty"] for r in sub])
            ax.semilogy(k, np.maximum(p, floor), "-", color=f"C{i}",
                        label=f"dpsi = {d:.4g} rad (T* = {sub[0]['T_star']:.4g} s)")
            pe = np.array([r["source"] == "paper" for r in sub])
            ax.semilogy(k[pe], np.maximum(p[pe], floor), "o", color=f"C{i}", ms=4)
            ax.semilogy(k[~pe], np.maximum(p[~pe], floor), "x", color=f"C{i}", ms=6)
        ax.semilogy([], [], "ko", ms=4, label="o: the paper's equations")
        ax.semilogy([], [], "kx", ms=6, label=f"x: short move, penalty 0 (drawn at {floor:g} %)")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("cruise rate r1 / r_inf (dimensionless)")
        ax.set_ylim(bottom=floor / 2)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axs[0][0].set_ylabel("time penalty T_paper / T* - 1 (%)")
    fig.suptitle("The paper's three-period construction against the unconstrained optimum T*",
                 fontsize=10)
    fig.text(0.5, 0.01, "x: the move is short for that cruise rate (it never reaches r1); the "
             "paper hands it to a numeric solver, whose optimum equals T*: no penalty. A log "
             f"axis has no 0: penalties below {floor:g} % are drawn at {floor:g} %.",
             ha="center", va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return save_figure(fig, path)


def plot_accuracy(rows: list[dict[str, Any]], tolerances: Any, path: Path) -> Path:
    """|relative error| of every method for every case (log scale), tolerances dashed."""
    ms = method_names(rows)
    fig, ax = plt.subplots(figsize=(9.0, 4.8))
    x = np.arange(len(rows))
    for i, m in enumerate(ms):
        v = np.array([abs(r.get(f"rel_{m}", math.nan)) for r in rows], float)
        ax.semilogy(x, np.maximum(v, 1e-17), "o" if m != "paper" else "s", ms=3.5,
                    color=f"C{i}", label=m, mfc="none" if m == "paper" else None)
    ax.axhline(tolerances.multiphase, color="C1", ls="--", lw=0.8,
               label=f"multiphase tol {tolerances.multiphase:g}")
    ax.axhline(tolerances.paper, color="C0", ls="--", lw=0.8,
               label=f"paper tol {tolerances.paper:g}")
    names = [r["vehicle"] for r in rows]
    for j in range(1, len(names)):
        if names[j] != names[j - 1]:
            ax.axvline(j - 0.5, color="0.5", lw=0.8)
    ax.set_xlabel("case index, grouped by vehicle: " + ", ".join(dict.fromkeys(names))
                  + " (count)")
    ax.set_ylabel("|T - T*| / T*  (relative; 0 drawn at 1e-17)")
    ax.set_title("Arrival time of each method against the closed form plan()")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_speed(entries: list[dict[str, Any]], path: Path) -> Path:
    """Median time per call of each method (log scale), with the ratio to plan()."""
    fig, ax = plt.subplots(figsize=(10.5, 0.45 * len(entries) + 1.6))
    names = [e["name"] for e in entries]
    vals = np.array([e["median_s"] for e in entries], float)
    y = np.arange(len(entries))[::-1]
    ax.barh(y, vals, color="C0")
    for yy, e in zip(y, entries, strict=True):
        r = e.get("ratio")
        ax.text(e["median_s"] * 1.15, yy, f"{e['median_s']:.3g} s"
                + (f"  (x{r:.3g})" if r is not None and math.isfinite(r) else ""),
                va="center", fontsize=8)
    ax.set_yticks(y)
    ax.set_yticklabels(names, fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(vals[np.isfinite(vals)].min() / 3, vals[np.isfinite(vals)].max() * 800)
    ax.set_xlabel("median time per call (s, log scale); in brackets: ratio to the closed-form "
                  "scalar plan()")
    ax.grid(alpha=0.3, which="major", axis="x")
    fig.tight_layout()
    return save_figure(fig, path)
