"""Run the paper's Simulations 1-3 with the comparisons and write the figures and metrics.

``write_paper_figures(out_dir)`` is what ``tot-bench track`` calls; ``paper_runs()`` and
``paper_metrics()`` give the same results without writing files.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import (
    paper_smc_gain,
    paper_stsmc_gains,
    smc_gain,
    smc_gain_check,
    stsmc_gains,
)
from .plant import corner_plants
from .plots import (
    plot_derating,
    plot_errors,
    plot_sampling_noise,
    plot_sliding,
    plot_torque_zoom,
    plot_tracking,
)
from .scenarios import (
    PAPER_DERATING,
    PAPER_ETA,
    PAPER_LAMBDA,
    PAPER_MANOEUVRE,
    PAPER_NOISE,
    derating_sweep,
    feasible_derating,
    paper_bounds,
    paper_model,
    paper_reference,
    paper_simulation,
    sampling_noise_study,
)
from .simulate import SimulationResult

__all__ = ["paper_runs", "paper_metrics", "write_paper_figures", "DERATING_GRID"]

DERATING_GRID = (0.4, 0.5, 0.6, 0.65, 0.7, 0.75, 0.8, 0.9, 1.0)


def paper_runs() -> dict[str, SimulationResult]:
    """The named runs: the three simulations, SMC-sign and SMC-sat under the same conditions,
    the PID baselines, the printed-gain variants and the un-derated reference."""
    runs = {
        "sim1_smc": paper_simulation(1),
        "sim2_smc": paper_simulation(2),
        "sim3_stsmc": paper_simulation(3),
        "sim3_smc_sign": paper_simulation(3, controller="smc"),
        "sim3_smc_sat": paper_simulation(3, controller="smc-sat"),
        "sim2_pid": paper_simulation(2, controller="pid"),
        "sim2_pid_ff": paper_simulation(2, controller="pid-ff"),
        "sim2_smc_paper_gain": paper_simulation(2, gains="paper"),
        "sim3_stsmc_paper_gain": paper_simulation(3, gains="paper"),
        "sim2_smc_no_derating": paper_simulation(2, derating=1.0),
        "sim3_stsmc_no_derating": paper_simulation(3, derating=1.0),
        "sim3_stsmc_noise": paper_simulation(3, noise=PAPER_NOISE),
        "sim3_smc_sign_noise": paper_simulation(3, controller="smc", noise=PAPER_NOISE),
        "sim3_stsmc_100Hz": paper_simulation(3, controller_dt=1e-2),
        "sim3_smc_sign_100Hz": paper_simulation(3, controller="smc", controller_dt=1e-2),
        "sim3_stsmc_50Hz": paper_simulation(3, controller_dt=2e-2),
        "sim3_stsmc_50Hz_explicit": paper_simulation(3, controller_dt=2e-2,
                                                     discretization="explicit"),
    }
    labels = {
        "sim3_smc_sign": "SMC-sign, Sim 3 conditions (eta = 3)",
        "sim3_smc_sat": "SMC-sat (phi = 0.02), Sim 3 conditions",
        "sim2_pid": "PID, Sim 2 conditions",
        "sim2_pid_ff": "PID + reference torque, Sim 2 conditions",
        "sim2_smc_paper_gain": "SMC-sign with eq. 44 as printed",
        "sim3_stsmc_paper_gain": "ST-SMC with eq. 45 as printed (|s| = 0.055)",
        "sim2_smc_no_derating": "SMC-sign, full-torque reference (k = 1)",
        "sim3_stsmc_no_derating": "ST-SMC, full-torque reference (k = 1)",
        "sim3_stsmc_noise": "ST-SMC, Sim 3 + noise (1 mrad, 5 mrad/s)",
        "sim3_smc_sign_noise": "SMC-sign, Sim 3 + noise (1 mrad, 5 mrad/s)",
        "sim3_stsmc_100Hz": "ST-SMC, Sim 3 at 100 Hz",
        "sim3_smc_sign_100Hz": "SMC-sign, Sim 3 at 100 Hz",
        "sim3_stsmc_50Hz": "ST-SMC (implicit), Sim 3 at 50 Hz",
        "sim3_stsmc_50Hz_explicit": "ST-SMC (forward Euler), Sim 3 at 50 Hz",
    }
    return {k: (replace(v, label=labels[k]) if k in labels else v) for k, v in runs.items()}


def _corner_summary() -> dict[str, dict[str, float]]:
    m = paper_model()
    out: dict[str, dict[str, float]] = {}
    for n, kind in ((2, "smc"), (3, "stsmc"), (3, "smc")):
        worst: dict[str, float] = {}
        for p in corner_plants(m).values():
            met = paper_simulation(n, controller=kind, plant=p).metrics
            for key in ("max_abs_s", "max_abs_s_window", "rms_heading_error", "peak_abs_u",
                        "chattering_index"):
                worst[key] = max(worst.get(key, -math.inf), getattr(met, key))
            worst.setdefault("min_chattering_index", math.inf)
            worst["min_chattering_index"] = min(worst["min_chattering_index"],
                                                met.chattering_index)
        out[f"sim{n}_{kind}"] = worst
    return out


def paper_metrics(runs: dict[str, SimulationResult] | None = None,
                  sweep: bool = True) -> dict[str, Any]:
    """JSON-friendly metrics of :func:`paper_runs`, the gains, the derating analysis and the
    worst case over the eight constant corners of the uncertainty box."""
    runs = paper_runs() if runs is None else runs
    m = paper_model()
    bnd = paper_bounds(m)
    ref = paper_reference(PAPER_DERATING)
    ref1 = paper_reference(1.0)
    out: dict[str, Any] = {
        "choices": {
            "manoeuvre": {"psi0": PAPER_MANOEUVRE.psi0, "psi3": PAPER_MANOEUVRE.psi3,
                          "r_max": PAPER_MANOEUVRE.r_max, "t_end": PAPER_MANOEUVRE.t_end},
            "lambda": PAPER_LAMBDA, "derating": PAPER_DERATING, "eta": PAPER_ETA,
            "reference_duration_derated": ref.duration,
            "reference_duration_full_torque": ref1.duration,
            "feasible_derating_worst_case": feasible_derating(m, bnd, PAPER_MANOEUVRE.r_max),
        },
        "gains": {
            "smc_K_corrected_eta0.5": smc_gain(m, bnd, 0.5, ref, on_excess="ignore"),
            "smc_K_printed_eq44_eta0.5": paper_smc_gain(bnd, 0.5, ref),
            "smc_K_corrected_eta3": smc_gain(m, bnd, 3.0, ref, on_excess="ignore"),
            "smc_K_printed_eq44_eta3": paper_smc_gain(bnd, 3.0, ref),
            "stsmc_K1_K2_corrected_eta3": list(stsmc_gains(m, bnd, 3.0, ref,
                                                           on_excess="ignore")),
            "stsmc_K1_K2_printed_eq45": list(paper_stsmc_gains(bnd, 3.0, ref, 0.055)),
            "actuator_headroom_along_derated_reference": smc_gain_check(m, 1.0, ref).headroom,
            "perturbation_torque_bound": smc_gain(m, bnd, 0.0, ref, on_excess="ignore"),
        },
        "runs": {k: {"label": v.label, **v.metrics.to_dict(), "info": v.info}
                 for k, v in runs.items()},
    }
    smc = runs["sim3_smc_sign"].metrics.chattering_index
    out["chattering_ratio_smc_sign_over_stsmc"] = smc / runs["sim3_stsmc"].metrics.chattering_index
    out["chattering_ratio_with_noise"] = (
        runs["sim3_smc_sign_noise"].metrics.chattering_index
        / runs["sim3_stsmc_noise"].metrics.chattering_index)
    out["chattering_ratio_100Hz"] = (runs["sim3_smc_sign_100Hz"].metrics.chattering_index
                                     / runs["sim3_stsmc_100Hz"].metrics.chattering_index)
    out["corners_worst"] = _corner_summary()
    if sweep:
        out["sampling_noise_study"] = sampling_noise_study()
        out["derating_sweep"] = {
            "sim2_smc": derating_sweep(DERATING_GRID, "smc", 2),
            "sim3_stsmc": derating_sweep(DERATING_GRID, "stsmc", 3),
        }
    return out


def _json_default(o: Any) -> Any:
    if isinstance(o, np.floating | np.integer):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_paper_figures(out_dir: str | Path, sweep: bool = True) -> list[Path]:
    """Run everything and write the PNG figures and ``tot_control_metrics.json`` to
    ``out_dir``; return the written paths (figures first, the JSON last).

    Figures: ``fig4_sim1_smc.png``, ``fig5_sim2_smc.png``, ``fig6_sim2_sliding.png``,
    ``fig7_sim3_stsmc.png``, ``fig8_sim3_sliding.png`` (as the paper's Fig. 4-8),
    ``chattering_torque_zoom.png``, ``pid_baseline_errors.png``, ``pid_baseline.png``,
    ``gains_as_printed_sliding.png``, ``no_derating_sliding.png``,
    ``chattering_noise_zoom.png``, ``stsmc_sampling_hold.png`` (the explicit and the implicit
    ST-SMC in the hold at 50 Hz); with ``sweep``: ``derating_sweep.png`` and
    ``sampling_noise_sensitivity.png``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = paper_runs()
    paths = [
        plot_tracking(runs["sim1_smc"], out / "fig4_sim1_smc.png",
                      "Sim 1: TOT + SMC (sign), exact model, full-torque reference"),
        plot_tracking(runs["sim2_smc"], out / "fig5_sim2_smc.png",
                      "Sim 2: TOT + SMC (sign), uncertainties + 4 sin 5t (10-15 s), eta = 0.5"),
        plot_sliding([runs["sim2_smc"]], out / "fig6_sim2_sliding.png", claim=0.06,
                     title="Sim 2: SMC sliding surface"),
        plot_tracking(runs["sim3_stsmc"], out / "fig7_sim3_stsmc.png",
                      "Sim 3: TOT + ST-SMC, uncertainties + 4 sin 5t (10-15 s), eta = 3"),
        plot_sliding([runs["sim3_stsmc"]], out / "fig8_sim3_sliding.png", claim=0.055,
                     title="Sim 3: ST-SMC sliding surface"),
        plot_torque_zoom([runs["sim3_smc_sign"], runs["sim3_smc_sat"], runs["sim3_stsmc"]],
                         out / "chattering_torque_zoom.png"),
        plot_errors([runs["sim2_smc"], runs["sim3_stsmc"], runs["sim2_pid"],
                     runs["sim2_pid_ff"]], out / "pid_baseline_errors.png",
                    "Heading error, Sim 2/3 conditions: SMC, ST-SMC and PID baselines"),
        plot_tracking(runs["sim2_pid"], out / "pid_baseline.png",
                      "PID baseline (triple pole at -2 rad/s), Sim 2 conditions"),
        plot_sliding([runs["sim2_smc_paper_gain"], runs["sim3_stsmc_paper_gain"],
                      runs["sim2_smc"], runs["sim3_stsmc"]],
                     out / "gains_as_printed_sliding.png", claim=0.06,
                     title="Gains of eq. 44/45 as printed vs corrected"),
        plot_sliding([runs["sim2_smc_no_derating"], runs["sim3_stsmc_no_derating"]],
                     out / "no_derating_sliding.png", claim=0.06,
                     title="Full-torque reference (k = 1) under uncertainty"),
        plot_torque_zoom([runs["sim3_smc_sign_noise"], runs["sim3_stsmc_noise"],
                          runs["sim3_smc_sign_100Hz"], runs["sim3_stsmc_100Hz"]],
                         out / "chattering_noise_zoom.png"),
        plot_torque_zoom([runs["sim3_stsmc_50Hz_explicit"], runs["sim3_stsmc_50Hz"]],
                         out / "stsmc_sampling_hold.png", window=(21.0, 22.0)),
    ]
    metrics = paper_metrics(runs, sweep=sweep)
    if sweep:
        m = paper_model()
        paths.append(plot_derating(
            {"SMC-sign (Sim 2)": metrics["derating_sweep"]["sim2_smc"],
             "ST-SMC (Sim 3)": metrics["derating_sweep"]["sim3_stsmc"]},
            out / "derating_sweep.png", claim=0.06, chosen=PAPER_DERATING,
            bound=feasible_derating(m, paper_bounds(m), PAPER_MANOEUVRE.r_max)))
        paths.append(plot_sampling_noise(
            metrics["sampling_noise_study"], out / "sampling_noise_sensitivity.png",
            {"smc": "SMC-sign", "stsmc": "ST-SMC", "smc-sat": "SMC-sat"}))
    jp = out / "tot_control_metrics.json"
    jp.write_text(json.dumps(metrics, indent=2, default=_json_default))
    paths.append(jp)
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m tot_control.figures [OUT_DIR]`` (default ``tot-control-figures``)."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path("tot-control-figures")
    for p in write_paper_figures(out):
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
