"""``tot-bench identify``: fit the planning model to logs, and the excitation study.

Three modes (``docs/identification.md``):

- ``identify LOG.csv [LOG.csv ...] --out vehicle.toml``: output-error fit of
  ``r' = a r|r| + b r + u/alpha`` to the logs (shared coefficients), a table of the
  coefficients with their standard errors, a vehicle TOML that ``tot_closedform.load_vehicle``
  reads (written only for a successful fit unless ``--force``), and one figure per log
  (measured vs fitted heading and rate, residuals, input);
- ``identify --study``: on the coupled presets of ``tot_vehicle``, fits from zig-zags and from
  full-rudder turns, and compares each fitted model's planned turn time (``plan()``) with the
  coupled optimum ``T*`` (``tot_numeric.solve_min_time_turn``) on held-out turns of 10-180 deg;
  table, CSV, JSON and a figure in ``--out``;
- ``identify --speed``: the fit's wall and CPU time on 60 s logs at 20 Hz.

Exit status: 0 success; 1 a fit that is not a success (or a study fit that failed); 2 a usage
error (one line); 130 interrupted (what finished is kept).

Self-contained: :func:`register` adds the subcommand to a ``tot-bench`` parser,
``python -m benchmarks.identify ...`` runs it directly.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["NAME", "main", "register", "run", "speed", "study", "write_vehicle_toml"]

NAME = "identify"

EXIT_NOT_SUCCESS = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

STUDY_TURNS_DEG = (10, 20, 30, 45, 60, 90, 120, 150, 180)


# ---------------------------------------------------------------------------------- parser
def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="*", type=Path, metavar="LOG.csv",
                   help="logs to fit (docs/identification.md: columns t [s], psi [rad|deg], "
                        "r [rad/s|deg/s], u [N m] or delta [rad|deg])")
    p.add_argument("--out", type=Path, default=None,
                   help="fit: the vehicle TOML to write; --study/--speed: the output folder "
                        "(default ./tot-bench-results/identify)")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR",
                   help="fit: folder of the figures (default: next to --out, else "
                        "./identify-figures)")
    p.add_argument("--no-figures", action="store_true", help="no figures")
    p.add_argument("--u-max", type=float, default=None,
                   help="upper input bound in the logs' units (default: max |u| logged)")
    p.add_argument("--u-min", type=float, default=None,
                   help="lower input bound (default: -max |u| logged)")
    p.add_argument("--name", default=None, help="the model's name (default: --out's stem)")
    p.add_argument("--r-weight", default="auto",
                   help="weight of the rate residuals, s^2, or 'auto' (default)")
    p.add_argument("--method", choices=("output-error", "equation-error"),
                   default="output-error", help="fit method (default output-error)")
    p.add_argument("--input-sign", choices=("auto", "1", "-1"), default="auto",
                   help="sign of the model's input relative to the logged one (default auto)")
    p.add_argument("--force", action="store_true",
                   help="write the TOML even when the fit is not a success")
    p.add_argument("--study", action="store_true",
                   help="the excitation study on the coupled presets (needs no logs)")
    p.add_argument("--speed", action="store_true",
                   help="time fits of 60 s logs at 20 Hz (needs no logs)")
    p.add_argument("--presets", default="all",
                   help="--study: coupled presets, comma separated, or 'all' (default)")
    p.add_argument("--noise-deg", type=float, default=0.1,
                   help="--study/--speed: heading noise (deg; the rate gets half, in deg/s)")
    p.add_argument("--seed", type=int, default=0, help="--study/--speed: noise seed")
    p.add_argument("--no-progress", action="store_true", help="no progress display")


def register(subparsers: Any, parents: list[argparse.ArgumentParser] | tuple = ()
             ) -> argparse.ArgumentParser:
    """Add the ``identify`` subcommand to a ``tot-bench`` parser (``set_defaults(func=run)``).

    Options of ``parents`` that this command also defines (``--out``, ...) are replaced by
    this command's (``conflict_handler="resolve"``)."""
    p = subparsers.add_parser(
        "identify", parents=list(parents), conflict_handler="resolve",
        help="fit the planning model (a, b, alpha) to logs; --study, --speed",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(p)
    p.set_defaults(func=run)
    return p


def _console() -> Any:
    from rich.console import Console

    return Console(width=160) if not sys.stdout.isatty() else Console()


def _usage_error(console: Any, message: str) -> int:
    """One usage-error line on stderr; returns exit status 2."""
    sys.stderr.write(f"tot-bench identify: error: {' '.join(str(message).split())}\n")
    sys.stderr.flush()
    return EXIT_USAGE


def _checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C arrived, even one CasADi swallowed
    (:mod:`benchmarks.interrupt`), so that nothing is written after an interrupt."""
    from . import interrupt

    interrupt.checkpoint()


# ---------------------------------------------------------------------------------- fit mode
def _toml_string(text: str) -> str:
    """A TOML basic string (JSON's escapes are valid TOML)."""
    return json.dumps(str(text), ensure_ascii=False)


def write_vehicle_toml(result: Any, path: Path, name: str, sources: list[str]) -> Path:
    """Write the fitted model as a vehicle TOML that :func:`tot_closedform.load_vehicle` reads:
    ``name``, ``source`` (the logs and the fit) and a ``[model]`` table with ``a, b, alpha,
    u_max, u_min``; the standard errors and the fit's message as comments."""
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
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(" ".join(str(text).split()), width) or [""]


def _coefficient_table(result: Any, title: str) -> Any:
    from rich.table import Table
    from rich.text import Text

    t = Table(title=Text(title))
    for col in ("coefficient", "estimate", "std. error", "relative", "unit"):
        t.add_column(col, justify="left" if col in ("coefficient", "unit") else "right")
    units = {"a": "1/rad", "b": "1/s",
             "alpha": "s^2" if result.input_kind == "rudder" else
             ("kg m^2" if result.input_kind == "torque" else "input per rad/s^2")}
    for nm in ("a", "b", "alpha"):
        v = getattr(result.coefficients, nm)
        e = getattr(result.stderr, nm)
        rel = f"{abs(e / v):.2%}" if v != 0.0 else "-"
        t.add_row(Text(nm), Text(f"{v:.6g}"), Text(f"{e:.3g}"), Text(rel), Text(units[nm]))
    return t


def _fit_mode(args: argparse.Namespace, console: Any, command: str) -> int:
    import numpy as np

    from tot_closedform import load_vehicle
    from tot_identify import fit_logs, load_log

    logs = [load_log(p) for p in args.logs]
    kinds = {lg.input_kind for lg in logs}
    if len(kinds) != 1:
        return _usage_error(console, f"the logs mix input kinds {sorted(kinds)}: fit torque "
                                     "and rudder logs separately")
    umax_logged = max(float(np.max(np.abs(lg.u))) for lg in logs)
    u_max = args.u_max if args.u_max is not None else umax_logged
    u_min = args.u_min if args.u_min is not None else -umax_logged
    if args.u_max is None or args.u_min is None:
        console.print(f"input bounds not given: using +-max|u| of the logs "
                      f"(u_max = {u_max:.6g}, u_min = {u_min:.6g}); set --u-max/--u-min",
                      markup=False, highlight=False)
    r_weight: Any = args.r_weight
    if r_weight != "auto":
        try:
            r_weight = float(r_weight)
        except ValueError:
            return _usage_error(console, f"--r-weight {args.r_weight!r}: a number (s^2) or "
                                         "'auto'")
    name = args.name or (args.out.stem if args.out is not None else "identified")
    sign: Any = args.input_sign if args.input_sign == "auto" else int(args.input_sign)
    with console.status("fitting ...") if not args.no_progress else _null():
        result = fit_logs(logs, u_max=u_max, u_min=u_min, r_weight=r_weight,
                          method=args.method, input_sign=sign, name=name)
    _checkpoint()
    console.print(_coefficient_table(result, f"{name}: {result.method} fit of "
                                             f"{len(logs)} log(s)"))
    console.print(result.message, markup=False, highlight=False,
                  style=None if result.success else "bold red")
    written: list[str] = []
    if not args.no_figures:
        folder = args.figures or (args.out.parent if args.out is not None
                                  else Path("identify-figures"))
        written += [str(p) for p in _fit_figures(result, folder, name)]
    if args.out is not None:
        if result.success or args.force:
            path = write_vehicle_toml(result, args.out, name, [str(p) for p in args.logs])
            load_vehicle(path)  # the file must read back
            written.append(str(path))
        else:
            console.print(f"{args.out} not written: the fit is not a success (--force writes "
                          "it anyway)", markup=False, highlight=False, style="bold red")
    if written:
        console.print("wrote " + ", ".join(written), markup=False, highlight=False)
    return 0 if result.success else EXIT_NOT_SUCCESS


class _null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: Any) -> bool:
        return False


def _fit_figures(result: Any, folder: Path, stem: str) -> list[Path]:
    from tot_identify.plots import fit_figure

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i, tr in enumerate(result.trajectories):
        fig = fit_figure(result, i)
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in (tr.name or str(i)))
        p = folder / f"{stem}_{safe}.png"
        fig.savefig(p, dpi=110)
        out.append(p)
    return out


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


def study(presets: list[str], *, noise_deg: float = 0.1, seed: int = 0, rate: float = 20.0,
          turns_deg: tuple[float, ...] = STUDY_TURNS_DEG, progress: Any = None
          ) -> dict[str, Any]:
    """The excitation study (``docs/identification.md``): returns ``{"rows": [...],
    "optimum": {vehicle: {deg: T*}}, "optimum_heading": {...}, "best": {vehicle: label}}``.

    ``T*`` is the coupled optimum that ends on a straight course (``r = v = 0``), the
    comparison; ``optimum_heading`` the one that ends with ``r = 0`` only (sway left over), a
    lower bound no yaw-model plan that ends in a straight run can reach.

    Each row: a vehicle, an excitation (or a reduction of ``tot_vehicle`` as a baseline), the
    fitted coefficients, ``success`` and the active bounds, and for each held-out turn the
    ratio of ``plan()``'s time on the fitted model (input: rudder) to the coupled ``T*``."""
    from tot_closedform import plan
    from tot_identify import fit_logs, synthesize_log
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    rows: list[dict[str, Any]] = []
    optimum: dict[str, dict[float, float]] = {}
    optimum_heading: dict[str, dict[float, float]] = {}
    best: dict[str, str] = {}
    d = math.radians
    for vname in presets:
        v = Vehicle.preset(vname)
        tstar: dict[float, float] = {}
        theading: dict[float, float] = {}
        for terminal, store in (("straight", tstar), ("heading", theading)):
            guess = None
            for deg in turns_deg:
                res = solve_min_time_turn(v, d(deg), terminal=terminal, guess=guess)
                if not res.success:
                    raise RuntimeError(f"{vname}: the coupled optimum ({terminal}) for {deg} "
                                       f"deg failed: {res.message}")
                store[deg] = res.duration
                guess = res
                if progress:
                    progress(f"{vname}: T*({deg} deg, terminal {terminal}) = "
                             f"{res.duration:.4g} s")
        optimum[vname] = tstar
        optimum_heading[vname] = theading
        t_zz = 8.0 * tstar[90] if 90 in tstar else 60.0

        def ratios(model: Any, tstar: dict[float, float] = tstar) -> dict[str, float]:
            return {f"{deg:g}": plan(model, 0.0, d(deg)).duration / tstar[deg]
                    for deg in turns_deg}

        for method in ("frozen-sway", "steady-turn"):
            m = v.reduce(method, input="rudder")
            r = ratios(m)
            rows.append({"vehicle": vname, "excitation": f"reduction: {method}",
                         "samples": 0, "a": m.a, "b": m.b, "alpha": m.alpha,
                         "success": True, "active_bounds": "", "ratios": r})
        for k, (label, parts) in enumerate(_excitations(v, t_zz)):
            logs = [synthesize_log(v, exc, t_end, rate=rate, noise_psi=d(noise_deg),
                                   noise_r=d(noise_deg) / 2.0, seed=seed + 100 * k + j,
                                   name=f"{label} #{j + 1}")
                    for j, (exc, t_end) in enumerate(parts)]
            fit = fit_logs(logs, u_max=v.delta_max, u_min=-v.delta_max)
            c = fit.coefficients
            r = ratios(fit.model)
            rows.append({"vehicle": vname, "excitation": label,
                         "samples": fit.samples, "a": c.a, "b": c.b, "alpha": c.alpha,
                         "stderr_a": fit.stderr.a, "stderr_b": fit.stderr.b,
                         "stderr_alpha": fit.stderr.alpha, "success": fit.success,
                         "active_bounds": ", ".join(fit.active_bounds),
                         "unconstrained_b": (fit.unconstrained.b if fit.unconstrained
                                             else None),
                         "message": fit.message, "ratios": r,
                         "fit_time_s": fit.solve_time_s})
            if progress:
                progress(f"{vname}: {label}: T/T* in [{min(r.values()):.3f}, "
                         f"{max(r.values()):.3f}]")
        for row in rows:
            if row["vehicle"] == vname:
                vals = list(row["ratios"].values())
                row["max_error"] = max(abs(x - 1.0) for x in vals)
                row["max_error_45_180"] = max(abs(row["ratios"][f"{g:g}"] - 1.0)
                                              for g in turns_deg if g >= 45)
        fitted = [row for row in rows if row["vehicle"] == vname
                  and not row["excitation"].startswith("reduction")]
        best[vname] = min(fitted, key=lambda rw: rw["max_error"])["excitation"]
    return {"rows": rows, "optimum": optimum, "optimum_heading": optimum_heading,
            "best": best, "turns_deg": list(turns_deg),
            "noise_deg": noise_deg, "rate_hz": rate, "seed": seed}


def _study_table(data: dict[str, Any]) -> Any:
    from rich.table import Table
    from rich.text import Text

    turns = data["turns_deg"]
    t = Table(title=Text("Planned time on the fitted model / coupled optimum T* "
                         "(held-out turns)"))
    t.add_column("vehicle")
    t.add_column("excitation")
    for deg in turns:
        t.add_column(f"{deg:g} deg", justify="right")
    t.add_column("max |err|", justify="right")
    t.add_column("fit", justify="left")
    for row in data["rows"]:
        status = ("-" if row["excitation"].startswith("reduction") else
                  ("ok" if row["success"] else f"bound {row['active_bounds'] or '?'}"))
        t.add_row(Text(row["vehicle"]), Text(row["excitation"]),
                  *(Text(f"{row['ratios'][f'{g:g}']:.3f}") for g in turns),
                  Text(f"{row['max_error']:.1%}"), Text(status))
    opt = Table(title=Text("Coupled optimum T* (s): ending straight (r = v = 0) / with r = 0 "
                           "only"))
    opt.add_column("vehicle")
    for deg in turns:
        opt.add_column(f"{deg:g} deg", justify="right")
    for vname, ts in data["optimum"].items():
        th = data["optimum_heading"][vname]
        opt.add_row(Text(vname), *(Text(f"{ts[g]:.4g} / {th[g]:.4g}") for g in turns))
    return t, opt


def _study_figure(data: dict[str, Any]) -> Any:
    import matplotlib.figure

    vehicles = list(data["optimum"])
    fig = matplotlib.figure.Figure(figsize=(6.5 * len(vehicles), 4.8), layout="constrained")
    axes = fig.subplots(1, len(vehicles), squeeze=False)[0]
    turns = data["turns_deg"]
    for ax, vname in zip(axes, vehicles, strict=True):
        for row in data["rows"]:
            if row["vehicle"] != vname:
                continue
            red = row["excitation"].startswith("reduction")
            ax.plot(turns, [row["ratios"][f"{g:g}"] for g in turns], "--" if red else "-o",
                    ms=3, lw=1.0 if red else 1.4, label=row["excitation"])
        ax.plot(turns, [data["optimum_heading"][vname][g] / data["optimum"][vname][g]
                        for g in turns], ":", color="k", lw=1.2,
                label="coupled optimum ending with r = 0 only")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhspan(0.92, 1.08, color="0.9", zorder=0, label="+-8 %")
        ax.set_xlabel("held-out turn |psi3 - psi0| [deg]")
        ax.set_ylabel("planned time / coupled optimum T* [-]")
        ax.set_title(vname)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def _study_mode(args: argparse.Namespace, console: Any, command: str) -> int:
    from tot_vehicle import preset_names

    names = preset_names() if args.presets == "all" else [
        s.strip() for s in args.presets.split(",") if s.strip()]
    unknown = [n for n in names if n not in preset_names()]
    if unknown or not names:
        return _usage_error(console, f"--presets {args.presets!r}: choose among "
                                     f"{preset_names()} or 'all'")
    out = args.out or Path("tot-bench-results") / "identify"
    out.mkdir(parents=True, exist_ok=True)

    def progress(msg: str) -> None:
        _checkpoint()
        if not args.no_progress:
            console.print(msg, markup=False, highlight=False)

    t0 = time.perf_counter()
    data = study(names, noise_deg=args.noise_deg, seed=args.seed, progress=progress)
    _checkpoint()
    data["command"] = command
    data["wall_time_s"] = time.perf_counter() - t0
    table, opt = _study_table(data)
    console.print(opt)
    console.print(table)
    for vname, label in data["best"].items():
        console.print(f"{vname}: best excitation for planning: {label}", markup=False,
                      highlight=False)
    with open(out / "identify_study.json", "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1, default=float)
    turns = data["turns_deg"]
    with open(out / "identify_study.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["vehicle", "excitation", "samples", "a", "b", "alpha", "success",
                    "active_bounds", *[f"ratio_{g:g}deg" for g in turns], "max_error"])
        for row in data["rows"]:
            w.writerow([row["vehicle"], row["excitation"], row["samples"], repr(row["a"]),
                        repr(row["b"]), repr(row["alpha"]), row["success"],
                        row["active_bounds"], *[repr(row["ratios"][f"{g:g}"]) for g in turns],
                        repr(row["max_error"])])
    fig = _study_figure(data)
    fig.savefig(out / "identify_study.png", dpi=110)
    console.print(f"wrote {out}/identify_study.csv, identify_study.json, identify_study.png",
                  markup=False, highlight=False)
    return 0


# ---------------------------------------------------------------------------------- speed
def speed(repeats: int = 3, noise_deg: float = 0.1, seed: int = 0) -> list[dict[str, Any]]:
    """Fit time of 60 s logs at 20 Hz (1201 samples) on each yaw preset, zig-zag 20/20 at
    full torque and a PRBS: median wall and CPU time over ``repeats`` fits."""
    import statistics

    from tot_closedform import load_vehicle, vehicle_names
    from tot_identify import PRBS, ZigZag, fit_logs, synthesize_log

    d = math.radians
    rows = []
    for vname in vehicle_names():
        m = load_vehicle(vname)
        for label, exc in (("zig-zag 20/20", ZigZag(m.u_max, d(20))),
                           ("PRBS 2 s", PRBS(m.u_max, 2.0, seed=seed))):
            log = synthesize_log(m, exc, 60.0, rate=20.0, noise_psi=d(noise_deg),
                                 noise_r=d(noise_deg) / 2.0, seed=seed)
            walls, cpus = [], []
            for _ in range(repeats):
                w0, c0 = time.perf_counter(), time.process_time()
                res = fit_logs([log], u_max=m.u_max, u_min=m.u_min)
                walls.append(time.perf_counter() - w0)
                cpus.append(time.process_time() - c0)
            rows.append({"vehicle": vname, "excitation": label, "samples": len(log),
                         "wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus),
                         "success": res.success, "iterations": res.iterations,
                         "substeps": res.substeps})
    return rows


def _speed_mode(args: argparse.Namespace, console: Any, command: str) -> int:
    from rich.table import Table
    from rich.text import Text

    out = args.out or Path("tot-bench-results") / "identify"
    out.mkdir(parents=True, exist_ok=True)
    rows = speed(noise_deg=args.noise_deg, seed=args.seed)
    _checkpoint()
    t = Table(title=Text("Fit time, 60 s logs at 20 Hz (target < 2 s)"))
    for col in ("vehicle", "excitation", "samples", "wall s", "CPU s", "Ipopt it.",
                "RK4 sub-steps", "success"):
        t.add_column(col)
    for r in rows:
        t.add_row(*(Text(str(x)) for x in (r["vehicle"], r["excitation"], r["samples"],
                                            f"{r['wall_s']:.3f}", f"{r['cpu_s']:.3f}",
                                            r["iterations"], r["substeps"], r["success"])))
    console.print(t)
    with open(out / "identify_speed.json", "w", encoding="utf-8") as fh:
        json.dump({"command": command, "rows": rows}, fh, indent=1)
    console.print(f"wrote {out}/identify_speed.json", markup=False, highlight=False)
    return 0


# ---------------------------------------------------------------------------------- entry
def run(args: argparse.Namespace, console: Any, command: str | None = None) -> int:
    """Run ``identify`` with parsed ``args``; returns the exit status (module docstring).

    ``command`` is the command line as typed (default ``args.command_line``, as
    :mod:`benchmarks.cli` sets it). A ``ValueError`` or ``OSError`` (a malformed log, a bad
    value) is a one-line usage error on stderr, exit 2; a ``KeyboardInterrupt`` propagates to
    the caller's handler (:func:`main` turns it into exit status 130)."""
    command = command or getattr(args, "command_line", "tot-bench identify")
    modes = sum(bool(x) for x in (args.study, args.speed, args.logs))
    if modes != 1:
        return _usage_error(console, "give log files to fit, or --study, or --speed (one)")
    try:
        if args.study:
            return _study_mode(args, console, command)
        if args.speed:
            return _speed_mode(args, console, command)
        return _fit_mode(args, console, command)
    except (ValueError, OSError) as exc:  # a bad log, a bad parameter, an unreadable path
        _checkpoint()  # after Ctrl-C an error is its consequence, not a usage error
        return _usage_error(console, f"{type(exc).__name__}: {exc}")


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.identify``; returns the exit status (Ctrl-C: 130)."""
    from . import interrupt
    from .commands.options import Parser

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = Parser(prog="python -m benchmarks.identify",
                    description=(__doc__ or "").split("\n\n")[0])
    _add_arguments(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, one line)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    command = "python -m benchmarks.identify " + " ".join(shlex.quote(a) for a in argv)
    if "MPLBACKEND" not in os.environ and "matplotlib.pyplot" not in sys.modules:
        import matplotlib

        matplotlib.use("Agg")  # the CLI, not the library, selects the backend
    with interrupt.guard():
        try:
            rc = int(run(args, _console(), command))
            interrupt.checkpoint()
        except KeyboardInterrupt:
            rc = EXIT_INTERRUPTED
        if rc == EXIT_INTERRUPTED:
            interrupt.acknowledge()
            sys.stderr.write("tot-bench identify: interrupted: the files written before it "
                             "are kept\n")
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
