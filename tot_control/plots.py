"""Matplotlib figures (PNG) like the paper's Fig. 4-8.

The backend is the caller's choice (``MPLBACKEND`` or ``matplotlib.use`` in an application;
``tot-bench`` selects Agg); this module never selects one.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .simulate import SimulationResult

__all__ = ["plot_tracking", "plot_sliding", "plot_torque_zoom", "plot_derating",
           "plot_errors", "plot_sampling_noise"]

_DPI = 130


def _shade(ax: plt.Axes, res: SimulationResult) -> None:
    nz = np.nonzero(res.d)[0]
    if nz.size:
        ax.axvspan(res.t[nz[0]], res.t[nz[-1]], color="tab:orange", alpha=0.12, lw=0)


def _save(fig: plt.Figure, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=_DPI)
    plt.close(fig)
    return p


def plot_tracking(res: SimulationResult, path: str | Path, title: str | None = None) -> Path:
    """Four panels like the paper's Fig. 4, 5, 7: (a) torque, (b) yaw rate, (c) yaw
    acceleration, (d) heading, actual against reference; disturbance window shaded."""
    fig, axs = plt.subplots(4, 1, figsize=(8.5, 10), sharex=True)
    t = res.t
    ax = axs[0]
    ax.plot(t, res.u, lw=0.6, color="tab:blue", label="applied u")
    ax.plot(t, res.u_ref, "--", lw=1.0, color="k", label="reference (planned) u")
    ax.plot(t, res.d, lw=0.8, color="tab:orange", label="disturbance d")
    lo, hi = float(np.min(res.u)), float(np.max(res.u))
    ax.set_ylim(min(lo, -5.0) - 3.0, max(hi, 5.0) + 3.0)
    ax.set_ylabel("(a) torque (N m)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axs[1]
    ax.plot(t, res.r, lw=1.0, label="r")
    ax.plot(t, res.r_d, "--", lw=1.0, color="k", label="r_d")
    ax.set_ylabel("(b) yaw rate (rad/s)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axs[2]
    ax.plot(t, res.rdot, lw=0.5, label="r'")
    ax.plot(t, res.rdot_d, "--", lw=1.0, color="k", label="r_d'")
    ax.set_ylabel("(c) yaw accel. (rad/s$^2$)")
    ax.legend(loc="upper right", fontsize=8)
    ax = axs[3]
    ax.plot(t, res.psi, lw=1.0, label="psi")
    ax.plot(t, res.psi_d, "--", lw=1.0, color="k", label="psi_d")
    ax2 = ax.twinx()
    ax2.plot(t, res.heading_error, lw=0.6, color="tab:red")
    ax2.set_ylabel("psi - psi_d (rad)", color="tab:red")
    ax.set_ylabel("(d) heading (rad)")
    ax.set_xlabel("t (s)")
    ax.legend(loc="center right", fontsize=8)
    for a in axs:
        _shade(a, res)
        a.grid(alpha=0.3)
    m = res.metrics
    fig.suptitle((title or res.label) + f"\nmax|s| = {m.max_abs_s:.2e} rad/s, RMS heading error "
                 f"= {m.rms_heading_error:.2e} rad, chattering = {m.chattering_index:.3g} N m/s",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_sliding(results: Sequence[SimulationResult], path: str | Path,
                 claim: float | None = None, title: str = "Sliding surface s(t)") -> Path:
    """Sliding variable ``s = e_r + lambda e_psi`` of eq. 34 (paper Fig. 6, 8); top: whole run,
    bottom: the disturbance window; the paper's bound as a dashed line."""
    fig, axs = plt.subplots(2, 1, figsize=(8.5, 6.5))
    for res in results:
        for ax in axs:
            ax.plot(res.t, res.s, lw=0.6, label=f"{res.label} (max|s| = "
                    f"{res.metrics.max_abs_s:.2e})")
    for ax in axs:
        if claim is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * claim, ls="--", color="k", lw=0.8)
        _shade(ax, results[0])
        ax.grid(alpha=0.3)
        ax.set_ylabel("s (rad/s)")
    lim = max(float(np.max(np.abs(r.s))) for r in results)
    axs[0].set_ylim(-1.15 * max(lim, claim or 0.0), 1.15 * max(lim, claim or 0.0))
    axs[0].legend(fontsize=7, loc="upper right")
    axs[0].set_title(title + ("" if claim is None else f" (dashed: paper's bound {claim})"),
                     fontsize=10)
    axs[1].set_xlim(9.5, 15.5)
    sel = (results[0].t >= 9.5) & (results[0].t <= 15.5)
    lim2 = max(float(np.max(np.abs(r.s[sel]))) for r in results)
    axs[1].set_ylim(-1.2 * lim2, 1.2 * lim2)
    axs[1].set_xlabel("t (s); bottom: zoom on the disturbance window")
    fig.tight_layout()
    return _save(fig, path)


def plot_torque_zoom(results: Sequence[SimulationResult], path: str | Path,
                     window: tuple[float, float] = (12.0, 12.25)) -> Path:
    """Applied torque of several runs over a short window (chattering comparison)."""
    fig, axs = plt.subplots(len(results), 1, figsize=(8.5, 2.2 * len(results) + 0.6),
                            sharex=True, squeeze=False)
    for ax, res in zip(axs[:, 0], results, strict=True):
        sel = (res.t >= window[0]) & (res.t <= window[1])
        ax.step(res.t[sel], res.u[sel], where="post", lw=0.8)
        ax.set_ylabel("u (N m)")
        ax.set_title(f"{res.label}: chattering index {res.metrics.chattering_index:.3g} N m/s",
                     fontsize=9)
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    return _save(fig, path)


def plot_derating(sweeps: dict[str, dict[float, float]], path: str | Path,
                  claim: float = 0.06, chosen: float | None = None,
                  bound: float | None = None) -> Path:
    """Worst ``max |s|`` over the uncertainty set against the derating ``k`` of the reference."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, sw in sweeps.items():
        ks = sorted(sw)
        ax.semilogy(ks, [sw[k] for k in ks], "o-", label=name)
    ax.axhline(claim, ls="--", color="k", lw=0.8, label=f"paper's bound {claim}")
    if chosen is not None:
        ax.axvline(chosen, color="tab:green", lw=1.0, label=f"chosen k = {chosen}")
    if bound is not None:
        ax.axvline(bound, color="tab:red", ls=":", lw=1.0,
                   label=f"worst-case feasible k = {bound:.3f}")
    ax.set_xlabel("derating k (reference planned with k * torque bounds)")
    ax.set_ylabel("worst max|s| (rad/s)")
    ax.set_title("Derating needed: worst case over the time-varying plant and 8 corners",
                 fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_errors(results: Sequence[SimulationResult], path: str | Path,
                title: str = "Heading error psi - psi_d") -> Path:
    """Heading error of several runs (e.g. SMC, ST-SMC and the PID baselines)."""
    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    for res in results:
        ax.plot(res.t, res.heading_error, lw=0.8,
                label=f"{res.label} (RMS {res.metrics.rms_heading_error:.2e} rad)")
    _shade(ax, results[0])
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("psi - psi_d (rad)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def plot_sampling_noise(study: dict[str, list[dict]], path: str | Path,
                        names: dict[str, str] | None = None) -> Path:
    """Chattering index, SMC-sign / ST-SMC ratio and max|s| against the controller sample
    period, without (solid) and with (dashed) measurement noise."""
    names = names or {}
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.2))
    for kind, rows in study.items():
        for noisy, ls in ((False, "-"), (True, "--")):
            rr = [r for r in rows if r["noise"] == noisy]
            x = [1e3 * r["controller_dt"] for r in rr]
            lab = names.get(kind, kind) + (" + noise" if noisy else "")
            axs[0].loglog(x, [r["chattering_index"] for r in rr], "o" + ls, label=lab)
            axs[2].loglog(x, [r["max_abs_s"] for r in rr], "o" + ls, label=lab)
    if "smc" in study and "stsmc" in study:
        for noisy, ls in ((False, "-"), (True, "--")):
            a = [r for r in study["smc"] if r["noise"] == noisy]
            b = [r for r in study["stsmc"] if r["noise"] == noisy]
            axs[1].semilogx([1e3 * r["controller_dt"] for r in a],
                            [ra["chattering_index"] / rb["chattering_index"]
                             for ra, rb in zip(a, b, strict=True)], "o" + ls,
                            color="k", label="noise" if noisy else "no noise")
        axs[1].axhline(10.0, color="tab:red", lw=0.8, label="claim: 10x")
        axs[1].set_yscale("log")
    axs[0].set_ylabel("chattering index (N m/s)")
    axs[1].set_ylabel("chattering SMC-sign / ST-SMC")
    axs[2].set_ylabel("max|s| (rad/s)")
    axs[2].axhline(0.055, color="tab:red", lw=0.8)
    for ax in axs:
        ax.set_xlabel("controller sample period (ms)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Sim 3 conditions: sensitivity to sampling and measurement noise "
                 "(1 mrad, 5 mrad/s), gains unchanged", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
