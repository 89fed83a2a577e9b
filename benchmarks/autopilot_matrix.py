"""The actuator matrix of ``tot-bench autopilot --matrix`` (issue 17's acceptance): each coupled
preset behind a fin of lag {0, 0.1, 0.3 s} x rate limit {none, 30, 10 deg/s} x command sign
{+1, -1}, one command-only zig-zag log each, a yaw model fitted from it, the autopilot flown
with the model's actuator, turns of 45/90/180 deg, against the coupled actuator-aware
minimum time (``tot_numeric.solve_min_time_turn`` with the same lag and rate limit, ending
straight: at rest).

The seam (:func:`identified_model`): ``tot_identify.fit_vehicle(..., actuator="rate")`` fits
the fin (sign, lag, rate limit) with the coupled vehicle from the log of the vehicle's own
command, its prior the truth's coefficients 20-40 % off; ``tot_identify.fit_yaw_model`` fits
``(a, b, alpha)`` through that fin. Nothing of the truth's fin is put in by hand
(``actuator_source`` says where the model's actuator came from).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LAGS", "Identified", "MatrixCase", "RATES_DEG", "SIGNS", "TURNS_DEG", "case_row",
           "cases", "identified_model", "prior_of", "settling_time", "truth_vehicle"]

LAGS = (0.0, 0.1, 0.3)
RATES_DEG: tuple[float | None, ...] = (None, 30.0, 10.0)
SIGNS = (1, -1)
TURNS_DEG = (45.0, 90.0, 180.0)
SAMPLE_TIME = 0.02
SETTLE_BAND_DEG = 0.05  # heading (deg) and rate (deg/s) of the tight band
ARRIVAL_BAND_DEG = 0.5
HOLD = 25.0  # s simulated after T*
LOG = {"duration": 60.0, "rate": 50.0, "noise_psi_deg": 0.05, "noise_r_deg": 0.1,
       "noise_v": 0.002, "noise_surge": 0.001, "seed": 1}
"""The matrix's log: 60 s at 50 Hz, noise on the heading (deg), the yaw rate (deg/s), the
sway and surge velocities (m/s, a DVL's: the coupled fit uses them), one seed."""


@dataclass(frozen=True)
class MatrixCase:
    """One plant of the matrix: a preset, a fin (lag s, rate limit deg/s or None), a sign."""

    preset: str
    lag: float
    rate_deg: float | None
    sign: int

    @property
    def label(self) -> str:
        rate = "no rate limit" if self.rate_deg is None else f"{self.rate_deg:g} deg/s"
        return f"{self.preset}, lag {self.lag:g} s, {rate}, sign {self.sign:+d}"


def cases(presets: tuple[str, ...] = ("remus100_prestero", "npsauv_healey")
          ) -> list[MatrixCase]:
    """Every plant of the matrix, presets first."""
    return [MatrixCase(p, lag, rate, s) for p in presets for lag in LAGS for rate in RATES_DEG
            for s in SIGNS]


def truth_vehicle(case: MatrixCase) -> Any:
    """The coupled preset behind the case's fin (its actuator replaced)."""
    from tot_closedform import Actuator
    from tot_vehicle import Vehicle

    v = Vehicle.preset(case.preset)
    rate = None if case.rate_deg is None else math.radians(case.rate_deg)
    return v.replace(actuator=Actuator(sign=case.sign, time_constant=case.lag, rate_limit=rate))


FIT_BUDGET = 600.0
"""``fit_vehicle``'s time budget in :func:`identified_model` (s)."""

PRIOR_FACTORS = (1.3, 0.7, 1.25, 0.65, 1.4, 0.8)
"""The coupled fit's prior: the truth's linear sway and yaw coefficients
(``tot_identify.vehicle_fit.LINEAR_COEFFICIENTS``) 20-40 % off, its fin ideal."""


def prior_of(vehicle: Any) -> Any:
    """The prior :func:`identified_model` gives ``fit_vehicle``: ``vehicle`` with its linear
    coefficients scaled by :data:`PRIOR_FACTORS` and an ideal fin (nothing of the truth's fin
    is known)."""
    from tot_closedform import Actuator
    from tot_identify.vehicle_fit import LINEAR_COEFFICIENTS

    return vehicle.replace(actuator=Actuator(), **{
        n: getattr(vehicle, n) * f for n, f in zip(LINEAR_COEFFICIENTS, PRIOR_FACTORS,
                                                   strict=True)})


@dataclass(frozen=True)
class Identified:
    """What :func:`identified_model` returns."""

    model: Any
    """The yaw model as read back from its TOML file (``tot_closedform.YawModel``)."""
    fit: Any
    """``fit_yaw_model``'s result."""
    source: str
    """Where the model's actuator and braking fraction came from."""
    braking: Any = None
    """``tot_control.tune_braking_fraction``'s result on the fitted coupled vehicle (None:
    no coupled fit, or not a success)."""


def identified_model(vehicle: Any, *, actual_rudder: bool = False,
                     log_settings: dict[str, Any] | None = None) -> Identified:
    """The yaw model fitted by ``tot_identify`` from one
    20/20 zig-zag log of ``vehicle`` (the fin limit if smaller; :data:`LOG`: 60 s at 50 Hz,
    0.05 deg, 0.1 deg/s, 2 mm/s sway and 1 mm/s surge noise) with its actuator as the logs
    identify it.

    From the command alone (the default, issue 17's acceptance): the fin (sign, lag, rate
    limit) by ``fit_vehicle(log, prior, actuator="rate")`` (the coupled model, which fits
    these vehicles to the noise where the yaw model cannot: docs/identification.md section
    13), the prior :func:`prior_of`; then ``fit_yaw_model(..., actuator=fin)`` through that
    fin, and the autopilot's braking fraction verified on the fitted coupled vehicle
    (``tot_control.tune_braking_fraction``, docs/autopilot.md section 9). When the coupled fit
    is not a success, the yaw fit's own lag (``actuator="auto"``), the autopilot's default
    braking fraction, and the source says so. ``actual_rudder=True``: from the logged actual
    rudder angle (``delta_actual``: the lag, the rate limit, the sign). ``log_settings``
    replaces entries of :data:`LOG` (the tests' shorter log)."""
    from tot_closedform import Actuator
    from tot_control import VehiclePlant, tune_braking_fraction
    from tot_identify import ZigZag, fit_vehicle, fit_yaw_model, synthesize_log

    dmax = vehicle.delta_max
    coupled = None
    amp = min(math.radians(20.0), dmax)
    lg = {**LOG, **(log_settings or {})}
    log = synthesize_log(VehiclePlant(vehicle, input="command"),
                         ZigZag(amp, math.radians(20.0)), lg["duration"], rate=lg["rate"],
                         noise_psi=math.radians(lg["noise_psi_deg"]),
                         noise_r=math.radians(lg["noise_r_deg"]), noise_v=lg["noise_v"],
                         noise_surge=lg["noise_surge"], seed=lg["seed"],
                         name=f"{vehicle.name} zig-zag", actual_rudder=actual_rudder)
    fin: Any = "auto"
    if actual_rudder:
        source = "fitted from the command and the actual rudder angle"
    else:
        # a budget well above the fit's 70-90 s (its default, 180 s, ran out on a loaded
        # machine: the fallback then cannot see the rate limit and the hold cycles)
        coupled = fit_vehicle(log, prior_of(vehicle), actuator="rate",
                              max_wall_time=FIT_BUDGET)
        if coupled.success:
            fin = coupled.model.actuator or Actuator()   # None: an ideal fin
            source = ("the fin fitted with the coupled vehicle from the command alone "
                      f"(fit_vehicle, actuator='rate': {fin.describe()}), the yaw model "
                      "through it")
        else:
            source = ("fitted from the command alone by the yaw model (the coupled fit NOT a "
                      "success: " + coupled.message[-300:] + ")")
    fit = fit_yaw_model(log.t, log.psi, log.r, log.u, u_max=dmax, u_min=-dmax, actuator=fin,
                        delta_actual=log.delta_actual if actual_rudder else None,
                        name=f"{vehicle.name} identified")
    fitted = fit.model
    tuned = None
    if coupled is not None and coupled.success:
        # the autopilot's braking reserve, verified on the fitted coupled vehicle
        # (tot_control.tune_braking_fraction, docs/autopilot.md section 9)
        tuned = tune_braking_fraction(fitted, VehiclePlant(coupled.model),
                                      sample_time=SAMPLE_TIME)
        fitted = tuned.model(fitted)
        source += ("; " + (f"braking fraction {tuned.braking_fraction:g} verified on the "
                           "fitted coupled vehicle" if tuned.success else
                           "no braking fraction verified on the fitted coupled vehicle "
                           "(the autopilot's default)"))
    # the chain a user runs: the fitted model to its file and back (exact: docs/model.md)
    import tempfile
    from pathlib import Path

    from tot_closedform import YawModel

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fitted.toml"
        fitted.to_toml(path)
        model = YawModel.from_toml(path)
    return Identified(model, fit, source + ", via its TOML file"
                      + ("" if fit.success else " (fit NOT a success)"), tuned)


def settling_time(t: np.ndarray, psi: np.ndarray, r: np.ndarray, target: float,
                  band_deg: float = SETTLE_BAND_DEG) -> float:
    """First time (s) after which ``|psi - target| <= band`` and ``|r| <= band/s`` hold to the
    end (``band`` in deg and deg/s); ``nan`` if the end is outside."""
    b = math.radians(band_deg)
    out = (np.abs(psi - target) > b) | (np.abs(r) > b)
    if out[-1]:
        return math.nan
    idx = np.nonzero(out)[0]
    return float(t[0] if idx.size == 0 else t[idx[-1] + 1])


def optimum(case: MatrixCase, turn_deg: float, cache: dict | None = None) -> tuple[float, str]:
    """The coupled actuator-aware minimum time (s) to ``turn_deg`` ending straight, and a
    note (the solver's message when not verified: then ``nan``). The command sign does not
    change it (the optimal command is mirrored), and it is solved with the sign +1: with -1
    ``solve_min_time_turn`` fails its own re-integration check (defect 1.97 on REMUS 0.3 s,
    10 deg/s, 45 deg; a tot_numeric issue, reported)."""
    from dataclasses import replace

    from tot_numeric import solve_min_time_turn

    key = (case.preset, case.lag, case.rate_deg, turn_deg)
    if cache is not None and key in cache:
        return cache[key]
    res = solve_min_time_turn(truth_vehicle(replace(case, sign=1)), math.radians(turn_deg),
                              terminal="straight")
    out = (float(res.duration), "") if res.success else (math.nan, res.message)
    if cache is not None:
        cache[key] = out
    return out


def case_row(case: MatrixCase, model: Any, source: str, turn_deg: float, t_star: float
             ) -> tuple[dict[str, Any], Any]:
    """Fly the autopilot on the case's plant: the row (settling and arrival ratios, overshoot,
    the hold's rudder and command variation, the checks) and the simulation."""
    from tot_control import TimeOptimalAutopilot, VehiclePlant, simulate

    veh = truth_vehicle(case)
    plant = VehiclePlant(veh)
    psi3 = math.radians(turn_deg)
    t0 = time.perf_counter()
    ap = TimeOptimalAutopilot(model, sample_time=SAMPLE_TIME)
    t_end = (t_star if math.isfinite(t_star) else 60.0) + HOLD
    res = simulate(plant, ap, psi3, t_end, dt=SAMPLE_TIME / 10, controller_dt=SAMPLE_TIME,
                   band=math.radians(ARRIVAL_BAND_DEG), metric_window=None)
    m = res.metrics
    arr = m.arrival_time
    settle = settling_time(res.t, res.psi, res.r, psi3)
    rudder = res.x[:, res.state_names.index("delta")] if "delta" in res.state_names else res.u
    if math.isfinite(arr):
        sel = (res.t >= arr) & (res.t <= arr + 20.0)
        span = min(20.0, float(res.t[-1] - arr))
        hold_rudder = math.degrees(float(np.sum(np.abs(np.diff(rudder[sel])))) / span)
        hold_cmd = math.degrees(float(np.sum(np.abs(np.diff(res.u[sel])))) / span)
        stays = bool(res.t[-1] - arr >= 20.0
                     and float(np.max(np.abs(res.psi[res.t >= arr] - psi3)))
                     <= math.radians(ARRIVAL_BAND_DEG))
    else:
        hold_rudder = hold_cmd = math.nan
        stays = False
    ratio = settle / t_star if math.isfinite(settle) and t_star > 0 else math.nan
    over = math.degrees(m.overshoot)
    ok = bool(stays and ratio <= 1.15 and over <= 1.0 and hold_rudder < 1.0)
    row = {"plant": case.label, "preset": case.preset, "lag_s": case.lag,
           "rate_limit_deg_s": case.rate_deg, "sign": case.sign, "turn_deg": turn_deg,
           "t_star_s": t_star, "arrival_s": arr, "settling_s": settle,
           "arrival_ratio": arr / t_star if math.isfinite(arr) else math.nan,
           "settling_ratio": ratio, "overshoot_deg": over, "hold_rudder_deg_s": hold_rudder,
           "hold_command_deg_s": hold_cmd, "stays": stays, "passed": ok,
           "actuator_source": source, "rate_bandwidth": ap.design.rate_bandwidth,
           "model": f"a = {model.a:.4g} 1/rad, b = {model.b:.4g} 1/s, alpha = {model.alpha:.4g}",
           "fitted_lag_s": model.actuator.time_constant if model.actuator else 0.0,
           "braking_fraction": ap.design.braking_fraction,
           "fitted_rate_limit_deg_s": (math.degrees(model.actuator.rate_limit)
                                       if model.actuator and model.actuator.rate_limit
                                       else None),
           "wall_s": time.perf_counter() - t0}
    return row, res


# ------------------------------------------------------------------ tot-bench autopilot --matrix
def _fmt(x: float, nd: int = 3) -> str:
    return "-" if not (isinstance(x, float | int) and math.isfinite(x)) else f"{x:.{nd}f}"


def execute_matrix(presets: tuple[str, ...], turns: tuple[float, ...], out: Any, console: Any,
                   command: str, progress: bool = True, actual_rudder: bool = False) -> Any:
    """``tot-bench autopilot --matrix``: every case of :func:`cases` for ``presets`` at
    ``turns`` (deg), the models fitted from command-only logs (``actual_rudder=True``: from
    logs with the actual rudder angle too, ``--actual-rudder``). Rows go to
    ``OUT/autopilot/matrix.jsonl`` as they finish (what Ctrl-C
    keeps), then ``matrix.csv``, ``matrix.json`` and ``matrix.md``; the check is issue 17's
    acceptance on every case (stays within 0.5 deg for 20 s, settles within 1.15 T*, overshoot
    at most 1 deg, rudder variation in the hold below 1 deg/s). Returns a
    :class:`benchmarks.report.SuitePart`."""
    from pathlib import Path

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

    t0 = time.perf_counter()
    d = Path(out) / "autopilot"
    jsonl = start_jsonl(d / "matrix.jsonl")
    todo = cases(tuple(presets))
    say(console, f"autopilot --matrix: {len(todo)} plants x {len(turns)} turns "
                 f"({', '.join(f'{x:g}' for x in turns)} deg), {SAMPLE_TIME * 1e3:g} ms, "
                 f"settling into {SETTLE_BAND_DEG:g} deg and {SETTLE_BAND_DEG:g} deg/s")
    rows: list[dict[str, Any]] = []
    t_cache: dict = {}
    what = f"autopilot --matrix: {len(todo) * len(turns)} simulations"
    with progress_bar(console, len(todo) * len(turns), what, progress) as prog:
        task = prog.add_task(what, total=len(todo) * len(turns))
        for case in todo:
            ident = identified_model(truth_vehicle(case), actual_rudder=actual_rudder)
            model, fit, source = ident.model, ident.fit, ident.source
            interrupt.checkpoint()  # Ipopt swallows Ctrl-C
            for deg in turns:
                T, why = optimum(case, deg, t_cache)
                interrupt.checkpoint()
                row, _ = case_row(case, model, source, deg, T)
                row["fit_success"] = bool(fit.success)
                row["input_sign"] = int(fit.input_sign)
                row["braking_tuning"] = (ident.braking.message if ident.braking is not None
                                         else "not tuned (no coupled fit)")
                if why:
                    row["notes"] = f"T* not verified: {why}"
                append_jsonl(jsonl, row)
                rows.append(row)
                prog.update(task, advance=1, description=f"{case.label}, {deg:g} deg")
    cols = ("preset", ("lag s", "right"), ("rate deg/s", "right"), ("sign", "right"),
            ("fitted lag s", "right"), ("fitted rate deg/s", "right"),
            ("braking fraction", "right"), ("turn deg", "right"), ("T* s", "right"),
            ("settling/T*", "right"),
            ("arrival/T*", "right"), ("overshoot deg", "right"), ("rudder var. deg/s", "right"),
            ("command var. deg/s", "right"), "pass")
    cells = tuple((r["preset"], f"{r['lag_s']:g}", "none" if r["rate_limit_deg_s"] is None
                   else f"{r['rate_limit_deg_s']:g}", f"{r['sign']:+d}",
                   f"{r['fitted_lag_s']:.3f}", "none" if r["fitted_rate_limit_deg_s"] is None
                   else f"{r['fitted_rate_limit_deg_s']:.3g}", f"{r['braking_fraction']:g}",
                   f"{r['turn_deg']:g}",
                   _fmt(r["t_star_s"]), _fmt(r["settling_ratio"]), _fmt(r["arrival_ratio"]),
                   _fmt(r["overshoot_deg"]), _fmt(r["hold_rudder_deg_s"]),
                   _fmt(r["hold_command_deg_s"]), "yes" if r["passed"] else "NO")
                  for r in rows)
    title = ("issue 17's actuator matrix: fitted from a "
             + ("log with the actual rudder angle" if actual_rudder else "command-only log")
             + ", flown with the fitted model's actuator (nothing declared by hand)")
    console.print(text_table(title, cols, cells))
    sources = sorted({r["actuator_source"] for r in rows})
    say(console, f"the autopilot's actuator: {'; '.join(sources)}")
    checks, failures = [], []
    for preset in presets:
        mine = [r for r in rows if r["preset"] == preset]
        if not mine:
            continue
        bad = [r for r in mine if not r["passed"]]
        worst = max((r["settling_ratio"] for r in mine), default=math.nan)
        c = (f"{preset}, every fin and sign: stays within {ARRIVAL_BAND_DEG:g} deg, settles "
             "within 1.15 T*, overshoot <= 1 deg, rudder variation in the hold < 1 deg/s")
        nums = (f"{len(mine) - len(bad)} of {len(mine)} pass; largest settling ratio "
                f"{worst:.3f}, overshoot {max(r['overshoot_deg'] for r in mine):.3f} deg, "
                f"rudder variation {max(r['hold_rudder_deg_s'] for r in mine):.3f} deg/s")
        if bad:
            nums += "; failing: " + ", ".join(f"{r['plant']} {r['turn_deg']:g} deg"
                                              for r in bad)
        tag = "PASS" if not bad else "FAIL"
        say(console, f"check {tag}: {c}: {nums}", "green" if not bad else "red")
        checks.append(c)
        if bad:
            failures.append(f"{c}: {nums}")
    env = environment()
    meta = {"command": command, "environment": env, "turns_deg": list(turns), "log": LOG,
            "sample_time_s": SAMPLE_TIME, "settle_band_deg": SETTLE_BAND_DEG,
            "actuator_sources": sources}
    tables = [write_csv(d / "matrix.csv", rows), write_json(d / "matrix.json",
                                                            {"meta": meta, "rows": rows}),
              jsonl]
    (d / "matrix.md").write_text("\n".join([f"# {title}", "", *markdown_table(cols, cells), "",
                                            f"The autopilot's actuator: {'; '.join(sources)}.",
                                            ""]), encoding="utf-8")
    wall = time.perf_counter() - t0
    rep = write_report(d, title="tot-bench autopilot --matrix: " + title, env=env,
                       command=command, wall_s=wall, summary=None, figures=[],
                       tables=[*tables, d / "matrix.md"], failures=failures, checks=checks,
                       extra=[f"## {title}", "", *markdown_table(cols, cells), ""])
    say(console, f"wrote {d}/matrix.md, matrix.csv, matrix.json, matrix.jsonl, report.md "
                 f"({len(rows)} simulations, {wall:.1f} s)")
    return SuitePart(name="autopilot matrix", checks=tuple(checks), failures=tuple(failures),
                     tables=tuple(tables), figures=(), report=rep,
                     summary=tuple(markdown_table(cols, cells)), wall_s=wall)
