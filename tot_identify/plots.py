"""Figures of a fit: measured vs fitted heading and rate (and sway, for the coupled vehicle),
the residuals, the input.

Library code: returns matplotlib figures and never selects a backend (the CLI does).
"""

from __future__ import annotations

import math
from typing import Any

from .result import IdentificationResult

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
    tr, t, e, fig, axes = _panels(result, index, 5, 10.0)
    res = result.residuals[index]
    deg = 180.0 / math.pi
    _measured_and_fitted(axes[0], t, tr.psi, e["psi"], deg, "heading psi (deg)", "C0",
                         "fitted model")
    _measured_and_fitted(axes[1], t, tr.r, e["r"], deg, "yaw rate r (deg/s)", "C1",
                         "fitted model")
    axes[2].plot(t, e["psi"] * deg, ".", ms=2.0, color="C0")
    axes[2].axhline(0.0, color="0.6", lw=0.8)
    axes[2].set_ylabel("psi residual (deg)")
    axes[2].set_title(f"rms {res.rms['psi'] * deg:.3g} deg", fontsize=8, loc="right")
    axes[3].plot(t, e["r"] * deg, ".", ms=2.0, color="C1")
    axes[3].axhline(0.0, color="0.6", lw=0.8)
    axes[3].set_ylabel("r residual (deg/s)")
    axes[3].set_title(f"rms {res.rms['r'] * deg:.3g} deg/s", fontsize=8, loc="right")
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
    lag = (f", lag {c['time_constant']:.3g} +- {s['time_constant']:.2g} s"
           if "time_constant" in c else "")
    fig.suptitle(f"{tr.name or 'log'}: a = {c['a']:.4g} +- {s['a']:.2g} 1/rad, b = "
                 f"{c['b']:.4g} +- {s['b']:.2g} 1/s, alpha = {c['alpha']:.4g} +- "
                 f"{s['alpha']:.2g}{lag}  [{verdict}]", fontsize=9)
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
    tr, t, e, fig, axes = _panels(result, index, 4, 8.5)
    res = result.residuals[index]
    deg = 180.0 / math.pi
    panels = (("psi", tr.psi, e["psi"], deg, "heading psi (deg)", "deg", "C0"),
              ("r", tr.r, e["r"], deg, "yaw rate r (deg/s)", "deg/s", "C1"),
              ("v", tr.v, e["v"], 1.0, "sway v (m/s)", "m/s", "C3"))
    for ax, (key, fit, e, k, label, unit, color) in zip(axes, panels, strict=False):
        _measured_and_fitted(ax, t, fit, e, k, label, color, "fitted vehicle")
        ax.set_title(f"rms residual {res.rms[key] * k:.3g} {unit}", fontsize=8, loc="right")
    axes[3].step(t, tr.command * deg, where="post", color="C2", label="command (logged)")
    axes[3].plot(t, tr.delta * deg, color="C4", lw=0.8, label="applied (fitted actuator)")
    axes[3].legend(loc="best", fontsize=8)
    axes[3].set_ylabel("rudder (deg)")
    axes[3].set_xlabel("time from the log's start t (s)")
    verdict = "success" if result.success else "NOT a success (see the message)"
    fig.suptitle(f"{tr.name or 'log'}: coupled fit of {', '.join(result.parameters)}  "
                 f"[{verdict}]",
                 fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def _panels(result: Any, index: int, n: int, height: float) -> tuple[Any, Any, Any, Any, Any]:
    """The log ``index`` of ``result`` (its fitted trajectory, sample times and residuals by
    output) and a figure of ``n`` panels sharing the time axis."""
    import matplotlib.figure

    tr = result.trajectories[index]
    fig = matplotlib.figure.Figure(figsize=(9.0, height), layout="constrained")
    return (tr, tr.sample_times, result.residuals[index].values, fig,
            fig.subplots(n, 1, sharex=True))
