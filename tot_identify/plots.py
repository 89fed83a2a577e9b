"""Figures of a fit: measured vs fitted heading and rate (and sway, for the coupled vehicle),
the residuals, the input.

Library code: returns matplotlib figures and never selects a backend (the CLI does).
"""

from __future__ import annotations

import math
from typing import Any

from .fit import IdentificationResult

__all__ = ["fit_figure", "vehicle_fit_figure"]


def _measured_and_fitted(ax: Any, t: Any, fitted: Any, residual: Any, scale: float,
                         label: str, color: str, fit_label: str) -> None:
    """One panel: the measured signal (fitted plus residual) as dots, the fit as a line."""
    ax.plot(t, (fitted + residual) * scale, ".", ms=2.5, color="0.45", label="measured")
    ax.plot(t, fitted * scale, "-", lw=1.2, color=color, label=fit_label)
    ax.set_ylabel(label)
    ax.legend(loc="best", fontsize=8)


def fit_figure(result: IdentificationResult, index: int = 0, input_label: str | None = None
               ) -> Any:
    """Five panels over one log of ``result``: heading and yaw rate (measured and fitted), their
    residuals, and the logged input (all in degrees, times in s from the log's start).

    Parameters
    ----------
    result : IdentificationResult
    index : int
        Which log.
    input_label : str, optional
        The input's axis label (plotted as logged); default from ``result.input_kind``
        (a rudder in degrees, a torque in N m).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.figure

    tr = result.trajectories[index]
    res = result.residuals[index]
    t = tr.sample_times
    deg = 180.0 / math.pi
    fig = matplotlib.figure.Figure(figsize=(9.0, 10.0), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    _measured_and_fitted(axes[0], t, tr.psi, res.psi, deg, "heading psi (deg)", "C0",
                         "fitted model")
    _measured_and_fitted(axes[1], t, tr.r, res.r, deg, "yaw rate r (deg/s)", "C1",
                         "fitted model")
    axes[2].plot(t, res.psi * deg, ".", ms=2.0, color="C0")
    axes[2].axhline(0.0, color="0.6", lw=0.8)
    axes[2].set_ylabel("psi residual (deg)")
    axes[2].set_title(f"rms {res.rms_psi * deg:.3g} deg", fontsize=8, loc="right")
    axes[3].plot(t, res.r * deg, ".", ms=2.0, color="C1")
    axes[3].axhline(0.0, color="0.6", lw=0.8)
    axes[3].set_ylabel("r residual (deg/s)")
    axes[3].set_title(f"rms {res.rms_r * deg:.3g} deg/s", fontsize=8, loc="right")
    u = tr.u
    scale = 1.0
    if input_label is None:
        if result.input_kind == "rudder":
            input_label, scale = "rudder delta, logged (deg)", deg
        elif result.input_kind == "torque":
            input_label = "torque u, logged (N m)"
        else:
            input_label = "input u, logged (model units)"
    axes[4].step(t, u * scale, where="post", color="C2")
    axes[4].set_ylabel(input_label)
    axes[4].set_xlabel("time from the log's start t (s)")
    c, s = result.coefficients, result.stderr
    verdict = "success" if result.success else "NOT a success (see the message)"
    fig.suptitle(f"{tr.name or 'log'}: a = {c.a:.4g} +- {s.a:.2g} 1/rad, b = {c.b:.4g} +- "
                 f"{s.b:.2g} 1/s, alpha = {c.alpha:.4g} +- {s.alpha:.2g}  [{verdict}]",
                 fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def vehicle_fit_figure(result: Any, index: int = 0) -> Any:
    """Four panels over one log of a :func:`tot_identify.fit_vehicle` result: heading, yaw rate
    and sway velocity (measured and fitted, the rms residual in each title) and the logged
    rudder angle (degrees, m/s, times in s from the log's start).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.figure

    tr = result.trajectories[index]
    res = result.residuals[index]
    t = tr.sample_times
    deg = 180.0 / math.pi
    fig = matplotlib.figure.Figure(figsize=(9.0, 8.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    panels = (("psi", tr.psi, res.psi, deg, "heading psi (deg)", "deg", "C0"),
              ("r", tr.r, res.r, deg, "yaw rate r (deg/s)", "deg/s", "C1"),
              ("v", tr.v, res.v, 1.0, "sway v (m/s)", "m/s", "C3"))
    for ax, (key, fit, e, k, label, unit, color) in zip(axes, panels, strict=False):
        _measured_and_fitted(ax, t, fit, e, k, label, color, "fitted vehicle")
        ax.set_title(f"rms residual {res.rms[key] * k:.3g} {unit}", fontsize=8, loc="right")
    axes[3].step(t, tr.delta * deg, where="post", color="C2")
    axes[3].set_ylabel("rudder delta, logged (deg)")
    axes[3].set_xlabel("time from the log's start t (s)")
    verdict = "success" if result.success else "NOT a success (see the message)"
    fig.suptitle(f"{tr.name or 'log'}: coupled fit of {', '.join(result.free)}  [{verdict}]",
                 fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig
