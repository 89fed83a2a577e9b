"""The work of ``tot-bench identify`` (``benchmarks/commands/identify.py`` is the command): fit
the planning model to logs, the excitation study, the fit's speed (``docs/identification.md``).

- :func:`fit_part`: output-error fit of ``r' = a r|r| + b r + u/alpha`` to the logs (shared
  coefficients), a table of the coefficients with their standard errors, a vehicle TOML that
  ``tot_closedform.load_vehicle`` reads (written only for a successful fit unless forced), one
  figure per log (measured vs fitted heading and rate, residuals, input);
- :func:`vehicle_fit_part`: the output-error fit of the coupled vehicle's sway and yaw
  coefficients (``tot_identify.fit_vehicle``) with a prior vehicle, its coefficients with their
  standard errors, the fitted vehicle's TOML (``tot_vehicle.Vehicle.from_toml`` reads it);
- :func:`study`: on coupled vehicles of ``tot_vehicle``, fits from zig-zags and from
  full-rudder turns, and compares each fitted model's planned turn time (``plan()``) with the
  coupled optimum ``T*`` (``tot_numeric.solve_min_time_turn``) on held-out turns of 10-180 deg;
- :func:`speed`: the fit's wall and CPU time on 60 s logs at 20 Hz.

Each returns a :class:`benchmarks.report.SuitePart`; the command writes everything to
``OUT/identify/`` (the study's rows to ``identify_study.jsonl`` as they finish: what Ctrl-C
keeps), with ``report.md``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import interrupt
from .commands.options import say
from .engine import append_jsonl, progress_bar, start_jsonl, status_display
from .report import SuitePart, markdown_table, text_table, write_csv, write_json

__all__ = ["STUDY_TURNS_DEG", "fit_part", "main", "speed", "speed_part", "study",
           "study_part", "vehicle_fit_part", "write_vehicle_toml"]

STUDY_TURNS_DEG = (10.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0)


# ---------------------------------------------------------------------------------- fit
def _toml_string(text: str) -> str:
    """A TOML basic string (JSON's escapes are valid TOML)."""
    return json.dumps(str(text), ensure_ascii=False)


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(" ".join(str(text).split()), width) or [""]


def write_vehicle_toml(result: Any, path: Path, name: str, sources: list[str]) -> Path:
    """Write the fitted model as a vehicle TOML that :func:`tot_closedform.load_vehicle` reads:
    ``name``, ``source`` (the logs and the fit) and a ``[model]`` table with ``a, b, alpha,
    u_max, u_min``; the standard errors and the fit's message as comments. Nothing is written
    after an interrupt."""
    m = result.model
    c, s = result.coefficients, result.stderr
    kind = result.input_kind or "input"
    sign = ("" if result.input_sign > 0 else
            f"; the model's input is MINUS the logged {kind} (u = -{kind})")
    src = (f"tot-bench identify ({result.method}) from {', '.join(sources)}: "
           f"{result.samples} samples, rms residuals {result.rms_psi:.3g} rad and "
           f"{result.rms_r:.3g} rad/s; input: the logged {kind}{sign}")
    lines = [
        "# Fitted by tot-bench identify (tot_identify.fit_yaw_model), docs/identification.md",
        f"# success: {result.success}",
        *("# " + part for part in _wrap(result.message, 96)),
        f"# standard errors: a {s.a:.6g} 1/rad, b {s.b:.6g} 1/s, alpha {s.alpha:.6g}",
        f"name = {_toml_string(name)}",
        f"source = {_toml_string(src)}",
        "",
        "[model]",
        f"a = {float(c.a)!r}",
        f"b = {float(c.b)!r}",
        f"alpha = {float(c.alpha)!r}",
        f"u_max = {float(m.u_max)!r}",
        f"u_min = {float(m.u_min)!r}",
        "",
    ]
    interrupt.checkpoint()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


COEFFICIENT_COLUMNS = ("coefficient", ("estimate", "right"), ("std. error", "right"),
                       ("std. error / |estimate|", "right"), "unit")


def coefficient_cells(result: Any) -> list[list[str]]:
    """The rows of the coefficient table (:data:`COEFFICIENT_COLUMNS`)."""
    units = {"a": "1/rad", "b": "1/s",
             "alpha": "s^2" if result.input_kind == "rudder" else
             ("kg m^2" if result.input_kind == "torque" else "input per rad/s^2")}
    out = []
    for nm in ("a", "b", "alpha"):
        v = getattr(result.coefficients, nm)
        e = getattr(result.stderr, nm)
        out.append([nm, f"{v:.6g}", f"{e:.3g}", f"{abs(e / v):.2%}" if v != 0.0 else "-",
                    units[nm]])
    return out


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


def fit_part(logs: list[Any], out: Path, console: Any, *, toml: Path, name: str,
             u_max: float | None = None, u_min: float | None = None, r_weight: Any = "auto",
             method: str = "output-error", input_sign: Any = "auto", force: bool = False,
             figures: bool = True, progress: bool = True) -> Any:
    """Fit ``logs`` (:class:`tot_identify.Log`), print the coefficients, write the vehicle TOML
    ``toml`` (a successful fit, or ``force``), ``identify_fit.json`` and the figures in
    ``out``.

    Raises
    ------
    InvalidParameterError
        The logs mix input kinds (torque and rudder).
    """
    import numpy as np

    from tot_closedform import load_vehicle
    from tot_closedform.errors import InvalidParameterError
    from tot_identify import fit_logs
    from tot_identify.plots import fit_figure

    from .plots import save_figure

    kinds = {lg.input_kind for lg in logs}
    if len(kinds) != 1:
        raise InvalidParameterError("logs", sorted(kinds), "logs of one input kind: fit torque "
                                    "and rudder logs separately")
    umax_logged = max(float(np.max(np.abs(lg.u))) for lg in logs)
    if u_max is None or u_min is None:
        u_max = umax_logged if u_max is None else u_max
        u_min = -umax_logged if u_min is None else u_min
        deg = logs[0].input_kind == "rudder"  # the options take a rudder angle in deg
        f = math.degrees if deg else float
        say(console, f"input bounds not given: using +-max|u| of the logs (u_max = "
                     f"{f(u_max):.6g}, u_min = {f(u_min):.6g} {'deg' if deg else 'N m'}); "
                     "set --u-max/--u-min")
    with status_display(console, f"identify: fitting {len(logs)} log(s)", progress):
        result = fit_logs(logs, u_max=u_max, u_min=u_min, r_weight=r_weight, method=method,
                          input_sign=input_sign, name=name)
    interrupt.checkpoint()  # Ipopt swallows Ctrl-C: never report that fit
    title = f"{name}: {result.method} fit of {len(logs)} log(s)"
    console.print(text_table(title, COEFFICIENT_COLUMNS, coefficient_cells(result)))
    say(console, result.message, None if result.success else "bold red")
    figs: list[Path] = []
    if figures:
        for i, tr in enumerate(result.trajectories):
            figs.append(save_figure(fit_figure(result, i),
                                    out / f"{_slug(name)}_{_slug(tr.name or str(i))}.png"))
    c, e = result.coefficients, result.stderr
    tables = [write_json(out / "identify_fit.json", {
        "name": name, "logs": [lg.source for lg in logs], "success": result.success,
        "message": result.message, "method": result.method, "input_kind": result.input_kind,
        "input_sign": result.input_sign, "u_max": result.model.u_max,
        "u_min": result.model.u_min,
        "coefficients": {k: getattr(c, k) for k in ("a", "b", "alpha")},
        "stderr": {k: getattr(e, k) for k in ("a", "b", "alpha")},
        "correlation": np.asarray(result.correlation).tolist(), "rms_psi": result.rms_psi,
        "rms_r": result.rms_r, "active_bounds": list(result.active_bounds),
        "samples": result.samples, "iterations": result.iterations,
        "solve_time_s": result.solve_time_s})]
    failures: list[str] = []
    checks = ["the fit is a success by tot_identify's criteria (docs/identification.md "
              "section 7: Ipopt converged, no bound active, every coefficient determined)"]
    if not result.success:
        failures.append(f"the fit is not a success: {result.message}")
    if result.success or force:
        path = write_vehicle_toml(result, toml, name, [lg.source for lg in logs])
        load_vehicle(path)  # the file must read back (a ValueError: a usage error)
        checks.append(f"the vehicle TOML {toml} reads back with tot_closedform.load_vehicle")
        tables.append(path)
    else:
        say(console, f"{toml} not written: the fit is not a success (--force writes it "
                     "anyway)", "bold red")
    report = ["## Fit", "", f"{title}.", "",
              *markdown_table(COEFFICIENT_COLUMNS, coefficient_cells(result)), "",
              f"Message: {result.message}", ""]
    return SuitePart("identify fit", checks=tuple(checks), failures=tuple(failures),
                     tables=tuple(tables), figures=tuple(figs), summary=tuple(report))


VEHICLE_COLUMNS = ("coefficient", ("prior", "right"), ("estimate", "right"),
                   ("std. error", "right"), ("std. error / |estimate|", "right"))


def vehicle_coefficient_cells(result: Any) -> list[list[str]]:
    """The rows of the coupled fit's coefficient table (:data:`VEHICLE_COLUMNS`)."""
    out = []
    for nm in result.free:
        v, e = result.coefficients[nm], result.stderr[nm]
        if not math.isfinite(e):     # a failed fit: the error is not determined
            out.append([nm, f"{getattr(result.prior, nm):.6g}", f"{v:.6g}", "not determined",
                        "-"])
            continue
        out.append([nm, f"{getattr(result.prior, nm):.6g}", f"{v:.6g}", f"{e:.3g}",
                    f"{abs(e / v):.2%}" if v != 0.0 else "-"])
    return out


def vehicle_fit_part(logs: list[Any], prior: Any, out: Path, console: Any, *, toml: Path,
                     name: str, free: tuple[str, ...] | None = None, force: bool = False,
                     figures: bool = True, progress: bool = True) -> Any:
    """Fit the coupled vehicle's ``free`` coefficients to ``logs`` with ``prior`` as the prior
    (:func:`tot_identify.fit_vehicle`), print the coefficients with their standard errors,
    write the fitted vehicle's TOML ``toml`` (a successful fit, or ``force``; it must read
    back with ``tot_vehicle.Vehicle.from_toml``), ``identify_vehicle_fit.json`` and one figure
    per log in ``out``.

    Raises
    ------
    InvalidParameterError
        A log without the sway or surge column, a torque log, an unknown name in ``free``.
    """
    import numpy as np

    from tot_identify import LINEAR_COEFFICIENTS, fit_vehicle
    from tot_identify.plots import vehicle_fit_figure
    from tot_vehicle import Vehicle

    from .plots import save_figure

    free = tuple(free or LINEAR_COEFFICIENTS)
    with status_display(console, f"identify: fitting the coupled vehicle to {len(logs)} "
                                 "log(s)", progress):
        result = fit_vehicle(logs, prior, free=free, name=name)
    interrupt.checkpoint()  # Ipopt swallows Ctrl-C: never report that fit
    title = (f"{name}: coupled output-error fit of {len(logs)} log(s), prior "
             f"{prior.name or 'vehicle'}")
    console.print(text_table(title, VEHICLE_COLUMNS, vehicle_coefficient_cells(result)))
    say(console, result.message, None if result.success else "bold red")
    figs: list[Path] = []
    if figures and result.trajectories:
        for i, tr in enumerate(result.trajectories):
            figs.append(save_figure(vehicle_fit_figure(result, i),
                                    out / f"{_slug(name)}_{_slug(tr.name or str(i))}.png"))
    tables = [write_json(out / "identify_vehicle_fit.json", {
        "name": name, "prior": prior.name, "logs": [lg.source for lg in logs],
        "success": result.success, "message": result.message, "free": list(result.free),
        "coefficients": dict(result.coefficients), "stderr": dict(result.stderr),
        "correlation": np.asarray(result.correlation).tolist(), "rms": dict(result.rms),
        "active_bounds": list(result.active_bounds), "samples": result.samples,
        "iterations": result.iterations, "solve_time_s": result.solve_time_s})]
    failures: list[str] = []
    checks = ["the coupled fit is a success by tot_identify's criteria (docs/identification.md "
              "section 13: Ipopt converged, CVODES confirms the NLP, no bound active, every "
              "coefficient determined)"]
    if not result.success:
        failures.append(f"the coupled fit is not a success: {result.message}")
    if result.success or force:
        text = result.vehicle.to_toml([
            "Fitted by tot-bench identify coupled (tot_identify.fit_vehicle), "
            "docs/identification.md section 13", f"success: {result.success}",
            *_wrap(result.message, 96)])
        interrupt.checkpoint()
        toml.parent.mkdir(parents=True, exist_ok=True)
        toml.write_text(text, encoding="utf-8")
        back = Vehicle.from_toml(toml)  # the file must read back (a ValueError: a usage error)
        if any(getattr(back, n) != getattr(result.vehicle, n) for n in free):
            failures.append(f"{toml} does not read back to the fitted coefficients")
        checks.append(f"the vehicle TOML {toml} reads back with tot_vehicle.Vehicle.from_toml "
                      "to the fitted coefficients")
        tables.append(toml)
    else:
        say(console, f"{toml} not written: the fit is not a success (--force writes it "
                     "anyway)", "bold red")
    report = ["## Coupled fit", "", f"{title}.", "",
              *markdown_table(VEHICLE_COLUMNS, vehicle_coefficient_cells(result)), "",
              f"Message: {result.message}", ""]
    return SuitePart("identify coupled fit", checks=tuple(checks), failures=tuple(failures),
                     tables=tuple(tables), figures=tuple(figs), summary=tuple(report))


# ---------------------------------------------------------------------------------- study
def _excitations(vehicle: Any, t_zz: float) -> list[tuple[str, list[tuple[Any, float]]]]:
    """(label, [(excitation, t_end), ...]) of the study: zig-zags 10/10 and 20/20 deg, full
    rudder turns of 30, 90 and 180 deg, and the 20/20 zig-zag with the 90 deg turn."""
    from tot_identify import Turn, ZigZag

    d = math.radians
    dm = vehicle.delta_max
    zz10 = (ZigZag(min(d(10), dm), d(10)), t_zz)
    zz20 = (ZigZag(min(d(20), dm), d(20)), t_zz)
    turn = {deg: (Turn(d(deg), dm), 10.0 * t_zz) for deg in (30, 90, 180)}
    return [("zig-zag 10/10", [zz10]), ("zig-zag 20/20", [zz20]),
            ("turn 30 deg", [turn[30]]), ("turn 90 deg", [turn[90]]),
            ("turn 180 deg", [turn[180]]), ("zig-zag 20/20 + turn 90", [zz20, turn[90]])]


COUPLED_FIT_LABEL = "coupled fit: zig-zag 20/20 + turn 90"
"""The study's row of :func:`tot_identify.fit_vehicle` (its T* by ``solve_min_time_turn``)."""
PRIOR_FACTORS = (1.3, 0.7, 1.25, 0.65, 1.4, 0.8)
"""The coupled fit's prior: each of ``tot_identify.LINEAR_COEFFICIENTS`` of the vehicle times
these factors (20-40 % off)."""
SWAY_NOISE = 0.002
"""Noise on the logged sway and surge velocities in the study (m/s; half of it on surge)."""


def study_steps(vehicles: dict[str, Any], turns_deg: tuple[float, ...]) -> int:
    """How many steps :func:`study` reports through ``on_row`` and ``on_step``."""
    per = 2 * len(set(turns_deg) | {90.0}) + 2 + 6 + 1
    return per * len(vehicles)


def study(vehicles: dict[str, Any], *, noise_deg: float = 0.1, seed: int = 0,
          rate: float = 20.0, turns_deg: tuple[float, ...] = STUDY_TURNS_DEG,
          on_row: Callable[[dict[str, Any]], None] | None = None,
          on_step: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The excitation study (``docs/identification.md``) on ``{name: tot_vehicle.Vehicle}``:
    returns ``{"rows": [...], "optimum": {vehicle: {deg: T*}}, "optimum_heading": {...},
    "best": {vehicle: label}, "failures": [...]}``.

    ``T*`` is the coupled optimum that ends on a straight course (``r = v = 0``), the
    comparison; ``optimum_heading`` the one that ends with ``r = 0`` only (sway left over), a
    lower bound no yaw-model plan that ends in a straight run can reach. The zig-zags last
    ``8 T*(90 deg)``.

    Each row: a vehicle, an excitation (or a reduction of ``tot_vehicle`` as a baseline), the
    fitted coefficients, ``success`` and the active bounds, and for each held-out turn the
    ratio of ``plan()``'s time on the fitted model (input: rudder) to the coupled ``T*``.
    The last row of each vehicle is the coupled fit (:data:`COUPLED_FIT_LABEL`,
    :func:`_coupled_fit_row`): not a yaw model, so its ratio is the fitted vehicle's own ``T*``
    (``solve_min_time_turn``) over the truth's, and it is not a candidate for ``best`` (the
    best excitation for a yaw-model plan).
    ``on_row`` gets each row as it finishes, ``on_step`` a word on each other step (a
    ``T*``). A coupled optimum that is not verified is a failure; that vehicle is skipped."""
    from tot_closedform import plan
    from tot_identify import fit_logs, synthesize_log
    from tot_numeric import solve_min_time_turn

    rows: list[dict[str, Any]] = []
    optimum: dict[str, dict[float, float]] = {}
    optimum_heading: dict[str, dict[float, float]] = {}
    best: dict[str, str] = {}
    failures: list[str] = []
    d = math.radians
    turns_deg = tuple(sorted(turns_deg))
    for vname, v in vehicles.items():
        tstar: dict[float, float] = {}
        theading: dict[float, float] = {}
        bad = None
        for terminal, store in (("straight", tstar), ("heading", theading)):
            guess = None
            for deg in sorted(set(turns_deg) | {90.0}):
                res = solve_min_time_turn(v, d(deg), terminal=terminal, guess=guess)
                interrupt.checkpoint()
                if not res.success:
                    bad = (f"{vname}: the coupled optimum ({terminal}) for {deg:g} deg is not "
                           f"verified: {res.message}")
                    break
                store[deg] = res.duration
                guess = res
                if on_step:
                    on_step(f"{vname}: T*({deg:g} deg, {terminal}) = {res.duration:.4g} s")
            if bad:
                break
        if bad:
            failures.append(bad + " (vehicle skipped)")
            continue
        optimum[vname] = {g: tstar[g] for g in turns_deg}
        optimum_heading[vname] = {g: theading[g] for g in turns_deg}
        t_zz = 8.0 * tstar[90.0]

        def finish(row: dict[str, Any], tstar: dict[float, float] = tstar) -> None:
            r = row["ratios"]
            row["max_error"] = max(abs(x - 1.0) for x in r.values())
            late = [abs(r[f"{g:g}"] - 1.0) for g in turns_deg if g >= 45]
            row["max_error_45_180"] = max(late) if late else math.nan
            row["key"] = f"{row['vehicle']}: {row['excitation']}"
            rows.append(row)
            if on_row:
                on_row(row)

        def ratios(model: Any, tstar: dict[float, float] = tstar) -> dict[str, float]:
            return {f"{deg:g}": plan(model, 0.0, d(deg)).duration / tstar[deg]
                    for deg in turns_deg}

        for method in ("frozen-sway", "steady-turn"):
            m = v.reduce(method, input="rudder")
            finish({"vehicle": vname, "excitation": f"reduction: {method}", "samples": 0,
                    "a": m.a, "b": m.b, "alpha": m.alpha, "success": True,
                    "active_bounds": "", "ratios": ratios(m)})
        for k, (label, parts) in enumerate(_excitations(v, t_zz)):
            logs = [synthesize_log(v, exc, t_end, rate=rate, noise_psi=d(noise_deg),
                                   noise_r=d(noise_deg) / 2.0, seed=seed + 100 * k + j,
                                   name=f"{label} #{j + 1}")
                    for j, (exc, t_end) in enumerate(parts)]
            fit = fit_logs(logs, u_max=v.delta_max, u_min=-v.delta_max)
            interrupt.checkpoint()
            c = fit.coefficients
            finish({"vehicle": vname, "excitation": label, "samples": fit.samples,
                    "a": c.a, "b": c.b, "alpha": c.alpha, "stderr_a": fit.stderr.a,
                    "stderr_b": fit.stderr.b, "stderr_alpha": fit.stderr.alpha,
                    "success": fit.success, "active_bounds": ", ".join(fit.active_bounds),
                    "unconstrained_b": fit.unconstrained.b if fit.unconstrained else None,
                    "message": fit.message, "ratios": ratios(fit.model),
                    "fit_time_s": fit.solve_time_s})
        finish(_coupled_fit_row(v, vname, t_zz, tstar, turns_deg, rate=rate,
                                noise_deg=noise_deg, seed=seed + 1000, failures=failures))
        fitted = [row for row in rows if row["vehicle"] == vname
                  and not row["excitation"].startswith(("reduction", "coupled"))]
        best[vname] = min(fitted, key=lambda rw: rw["max_error"])["excitation"]
    return {"rows": rows, "optimum": optimum, "optimum_heading": optimum_heading,
            "best": best, "failures": failures, "turns_deg": list(turns_deg),
            "noise_deg": noise_deg, "rate_hz": rate, "seed": seed}


def _coupled_fit_row(v: Any, vname: str, t_zz: float, tstar: dict[float, float],
                     turns_deg: tuple[float, ...], *, rate: float, noise_deg: float, seed: int,
                     failures: list[str]) -> dict[str, Any]:
    """The study's coupled row: :func:`tot_identify.fit_vehicle` from the 20/20 zig-zag and
    the 90 deg turn (heading, rate, sway and surge logged with noise), prior
    :data:`PRIOR_FACTORS` off; the ratio of the fitted vehicle's own ``T*`` to the truth's. A
    fitted ``T*`` that is not verified is a failure (ratio ``nan``)."""
    from tot_identify import LINEAR_COEFFICIENTS, Turn, ZigZag, fit_vehicle, synthesize_log
    from tot_numeric import solve_min_time_turn

    d = math.radians
    prior = v.replace(**{n: getattr(v, n) * f for n, f in zip(LINEAR_COEFFICIENTS,
                                                                PRIOR_FACTORS, strict=True)})
    parts = [(ZigZag(min(d(20), v.delta_max), d(20)), t_zz),
             (Turn(d(90), v.delta_max), 10.0 * t_zz)]
    logs = [synthesize_log(v, exc, t_end, rate=rate, noise_psi=d(noise_deg),
                           noise_r=d(noise_deg) / 2.0, noise_v=SWAY_NOISE,
                           noise_surge=SWAY_NOISE / 2.0, seed=seed + j,
                           name=f"{COUPLED_FIT_LABEL} #{j + 1}")
            for j, (exc, t_end) in enumerate(parts)]
    fit = fit_vehicle(logs, prior)
    interrupt.checkpoint()
    ratios: dict[str, float] = {}
    guess = None
    for deg in turns_deg:
        res = solve_min_time_turn(fit.vehicle, d(deg), guess=guess)
        interrupt.checkpoint()
        if res.success:
            ratios[f"{deg:g}"] = res.duration / tstar[deg]
            guess = res
        else:
            ratios[f"{deg:g}"] = math.nan
            failures.append(f"{vname}: the fitted vehicle's T* for {deg:g} deg is not "
                            f"verified: {res.message}")
    return {"vehicle": vname, "excitation": COUPLED_FIT_LABEL, "samples": fit.samples,
            "coefficients": dict(fit.coefficients), "stderr": dict(fit.stderr),
            "prior_factors": list(PRIOR_FACTORS), "success": fit.success,
            "active_bounds": ", ".join(fit.active_bounds), "message": fit.message,
            "ratios": ratios, "fit_time_s": fit.solve_time_s}


def _study_columns(turns: list[float]) -> list[Any]:
    return ["vehicle", "excitation", *((f"{g:g} deg", "right") for g in turns),
            ("max |err|", "right"), "fit"]


def _study_cells(data: dict[str, Any]) -> list[list[str]]:
    out = []
    for row in data["rows"]:
        status = ("-" if row["excitation"].startswith("reduction") else
                  ("ok" if row["success"] else f"bound {row['active_bounds'] or '?'}"))
        out.append([row["vehicle"], row["excitation"],
                    *(f"{row['ratios'][f'{g:g}']:.3f}" for g in data["turns_deg"]),
                    f"{row['max_error']:.2%}", status])
    return out


def _optimum_cells(data: dict[str, Any]) -> list[list[str]]:
    return [[vname, *(f"{ts[g]:.4g} / {data['optimum_heading'][vname][g]:.4g}"
                      for g in data["turns_deg"])]
            for vname, ts in data["optimum"].items()]


def _study_figure(data: dict[str, Any]) -> Any:
    import matplotlib.figure

    vehicles = list(data["optimum"])
    fig = matplotlib.figure.Figure(figsize=(6.5 * max(len(vehicles), 1), 4.8),
                                   layout="constrained")
    axes = fig.subplots(1, max(len(vehicles), 1), squeeze=False)[0]
    turns = data["turns_deg"]
    for ax, vname in zip(axes, vehicles, strict=False):
        for row in data["rows"]:
            if row["vehicle"] != vname:
                continue
            red = row["excitation"].startswith("reduction")
            # (markers on every series: one held-out turn makes one point, not a line)
            ax.plot(turns, [row["ratios"][f"{g:g}"] for g in turns], "--s" if red else "-o",
                    ms=3, lw=1.0 if red else 1.4, label=row["excitation"])
        ax.plot(turns, [data["optimum_heading"][vname][g] / data["optimum"][vname][g]
                        for g in turns], ":x", color="k", lw=1.2, ms=4,
                label="coupled optimum ending with r = 0 only")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhspan(0.92, 1.08, color="0.9", zorder=0, label="+-8 %")
        ax.set_xlabel("held-out turn |psi3 - psi0| (deg)")
        ax.set_ylabel("planned time / coupled optimum T* (-)")
        ax.set_title(vname)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def study_part(vehicles: dict[str, Any], out: Path, console: Any, command: str, *,
               noise_deg: float, seed: int, turns_deg: tuple[float, ...],
               figures: bool = True, progress: bool = True) -> Any:
    """Run :func:`study`, print its tables and write ``identify_study.jsonl`` (row by row),
    ``.csv``, ``.json`` and ``.png`` in ``out``."""
    from .plots import save_figure

    jsonl = start_jsonl(out / "identify_study.jsonl")
    total = study_steps(vehicles, turns_deg)
    what = f"identify study: {len(vehicles)} vehicle(s), {len(turns_deg)} held-out turns"
    if not progress or not console.is_terminal:
        say(console, what + " ...")
    t0 = time.perf_counter()
    with progress_bar(console, total, what, progress) as prog:
        task = prog.add_task(what, total=total)

        def on_row(row: dict[str, Any]) -> None:
            append_jsonl(jsonl, row)
            prog.update(task, advance=1, description=f"identify: {row['key']}")

        def on_step(msg: str) -> None:
            prog.update(task, advance=1, description=f"identify: {msg}")

        data = study(vehicles, noise_deg=noise_deg, seed=seed, turns_deg=turns_deg,
                     on_row=on_row, on_step=on_step)
    data["command"] = command
    data["wall_time_s"] = time.perf_counter() - t0
    turns = data["turns_deg"]
    opt_cols = ["vehicle", *((f"{g:g} deg", "right") for g in turns)]
    opt_title = "Coupled optimum T* (s): ending straight (r = v = 0) / with r = 0 only"
    title = "Planned time on the fitted model / coupled optimum T* (held-out turns)"
    console.print(text_table(opt_title, opt_cols, _optimum_cells(data)))
    console.print(text_table(title, _study_columns(turns), _study_cells(data)))
    best = [f"{vname}: best excitation for planning: {label}"
            for vname, label in data["best"].items()]
    for line in best:
        say(console, line)
    flat = [{k: v for k, v in row.items() if k not in ("ratios", "key")}
            | {f"ratio_{g}deg": x for g, x in row["ratios"].items()} for row in data["rows"]]
    tables = [write_csv(out / "identify_study.csv", flat),
              write_json(out / "identify_study.json", data), jsonl]
    figs = [save_figure(_study_figure(data), out / "identify_study.png")] if (
        figures and data["optimum"]) else []
    report = ["## Excitation study", "", f"{opt_title}:", "",
              *markdown_table(opt_cols, _optimum_cells(data)), "", f"{title}:", "",
              *markdown_table(_study_columns(turns), _study_cells(data)), "",
              *(f"- {b}" for b in best), ""]
    return SuitePart("identify study",
                     checks=("every coupled optimum T* of the held-out turns is verified by "
                             "tot_numeric (else that vehicle is skipped)",),
                     failures=tuple(data["failures"]), tables=tuple(tables),
                     figures=tuple(figs), summary=tuple(report),
                     wall_s=data["wall_time_s"])


# ---------------------------------------------------------------------------------- speed
def speed(repeats: int = 3, noise_deg: float = 0.1, seed: int = 0) -> list[dict[str, Any]]:
    """Fit time of 60 s logs at 20 Hz (1201 samples) on each yaw preset, zig-zag 20/20 at
    full torque and a PRBS: median wall and CPU time over ``repeats`` fits
    (:func:`tot_closedform.timing.time_call`)."""
    from tot_closedform import load_vehicle, vehicle_names
    from tot_closedform.timing import time_call
    from tot_identify import PRBS, ZigZag, fit_logs, synthesize_log

    d = math.radians
    rows = []
    for vname in vehicle_names():
        m = load_vehicle(vname)
        for label, exc in (("zig-zag 20/20", ZigZag(m.u_max, d(20))),
                           ("PRBS 2 s", PRBS(m.u_max, 2.0, seed=seed))):
            log = synthesize_log(m, exc, 60.0, rate=20.0, noise_psi=d(noise_deg),
                                 noise_r=d(noise_deg) / 2.0, seed=seed)
            tm = time_call(lambda log=log, m=m: fit_logs([log], u_max=m.u_max, u_min=m.u_min),
                           repeats=repeats, after=lambda _: interrupt.checkpoint(), keep=True)
            res = tm.results[-1]
            rows.append({"vehicle": vname, "excitation": label, "samples": len(log),
                         "wall_s": tm.wall_s, "cpu_s": tm.cpu_s,
                         "success": res.success, "iterations": res.iterations,
                         "substeps": res.substeps})
    return rows


SPEED_COLUMNS = ("vehicle", "excitation", ("samples", "right"), ("wall s", "right"),
                 ("CPU s", "right"), ("Ipopt it.", "right"), ("RK4 sub-steps", "right"),
                 "success")


def speed_part(out: Path, console: Any, command: str, *, noise_deg: float, seed: int
               ) -> Any:
    """Run :func:`speed`, print its table, write ``identify_speed.csv``/``.json``."""

    say(console, "identify speed: fits of 60 s logs at 20 Hz on each yaw preset ...")
    rows = speed(noise_deg=noise_deg, seed=seed)
    cells = [[r["vehicle"], r["excitation"], r["samples"], f"{r['wall_s']:.3f}",
              f"{r['cpu_s']:.3f}", r["iterations"], r["substeps"], r["success"]] for r in rows]
    title = "Fit time, 60 s logs at 20 Hz (median of 3; target < 2 s)"
    console.print(text_table(title, SPEED_COLUMNS, cells))
    tables = [write_csv(out / "identify_speed.csv", rows),
              write_json(out / "identify_speed.json", {"command": command, "rows": rows})]
    return SuitePart("identify speed", tables=tuple(tables),
                     summary=("## Speed", "", f"{title} (a measurement, not a check):", "",
                              *markdown_table(SPEED_COLUMNS, cells), ""))


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.identify ...`` is ``tot-bench identify ...``."""
    from .cli import module_main

    return module_main("identify", argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
