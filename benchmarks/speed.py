"""Speed, side by side in one run: closed form scalar and batch, trajectory evaluation,
multiphase and collocation re-solves, and Ruckig on the double-integrator limit.

Every figure is the time of one call (for batches: of one element) by
:func:`tot_closedform.timing.time_call`, the suite's one timing helper: the median of
``repeats`` samples of ``number`` calls each, and where a figure covers several manoeuvres, the
median over them (the entries' ``median_s``). Ratios are
to the closed-form scalar ``plan()`` on the bench's manoeuvre mix. Numeric solvers are built (and
solved once) before timing: these are *re-solve* times (build once, solve many;
``docs/numeric.md``). The closed form's targets (``docs/planner.md``): ``plan()`` <= 10 us on
rest-to-rest turns of 0.05 to 3 rad on the paper vehicle, ``plan_many()`` <= 0.5 us per
manoeuvre over 1e6.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from tot_closedform.timing import time_call

__all__ = ["run_speed", "double_integrator", "per_call"]


def per_call(fn: Callable[[], Any], repeats: int, number: int = 1) -> float:
    """Seconds per call of ``fn``: :func:`~tot_closedform.timing.time_call`'s median wall time
    (``repeats`` samples of ``number`` calls)."""
    return time_call(fn, repeats=repeats, number=number).wall_s


def double_integrator(model: Any) -> Any:
    """The ``a = b = 0`` limit of ``model``: same ``alpha`` and torque bounds, no damping."""
    from tot_closedform import YawModel

    return YawModel.from_coefficients(0.0, 0.0, model.alpha, model.u_max, model.u_min,
                                      name=f"{model.name or 'vehicle'} (a = b = 0)")


def _manoeuvres(model: Any, n: int) -> list[tuple[float, float, float, float | None]]:
    """``n`` rest-to-rest and moving manoeuvres, both directions, with and without a limit."""
    from .cases import default_cases

    cs = default_cases(model.name or "v", model)
    out = [(c.dpsi, c.r0, c.r3, c.r_max) for c in cs]
    return out[:n] if n < len(out) else out


def run_speed(model: Any, *, repeats: int = 7, quick: bool = False,
              n_at: int = 1_000_000, batch: int = 1_000_000, coll_n: int = 50,
              console: Any = None) -> dict[str, Any]:
    """Measure every method on ``model``; return ``{"entries": [...], "checks": {...}}``.

    Entries: ``name``, ``median_s`` (per call or per element), ``ratio`` (to ``plan()``),
    ``note``. ``quick`` uses fewer manoeuvres and repeats (for the default suite)."""
    from tot_closedform import plan, plan_many

    from .runner import get_solver

    man = _manoeuvres(model, 8 if quick else 24)
    reps = max(3, repeats // 2) if quick else repeats
    entries: list[dict[str, Any]] = []
    checks: dict[str, Any] = {}

    # --- closed form scalar: per manoeuvre the median sample, the median over manoeuvres
    inner = 200 if quick else 2000
    per = [per_call(lambda m=m: plan(model, 0.0, m[0], m[1], m[2], m[3]), reps, inner)
           for m in man]
    t_plan = float(np.median(per))
    entries.append({"name": "closed form plan() (scalar)", "median_s": t_plan, "ratio": 1.0,
                    "note": f"median over {len(man)} manoeuvres of the bench mix"})
    # the target figure: rest-to-rest turns of 0.05 to 3 rad (target <= 10 us on the paper
    # vehicle)
    turns = np.linspace(0.05, 3.0, 8 if quick else 25)
    per_r2r = [per_call(lambda d=float(d): plan(model, 0.0, d), reps, inner) for d in turns]
    t_r2r = float(np.median(per_r2r))
    entries.append({"name": "closed form plan() rest-to-rest turns 0.05-3 rad",
                    "median_s": t_r2r, "ratio": t_r2r / t_plan,
                    "note": f"median over {turns.size} turns on {model.name or 'the vehicle'} "
                            "(target <= 10 us on the paper vehicle)"})

    # --- closed form batch (the target figure is per manoeuvre over 1e6; quick: 1e4)
    batch = min(batch, 10_000) if quick else batch
    reps_b = max(3, reps // 4) if batch > 100_000 else reps
    rng = np.random.default_rng(1)
    rr = min(model.terminal_rate_max, -model.terminal_rate_min)
    dpsi = rng.uniform(-4.0, 4.0, batch) * max(1.0, rr)
    dpsi[dpsi == 0] = 1.0
    t_b = per_call(lambda: plan_many(model, dpsi), reps_b) / batch
    entries.append({"name": f"closed form plan_many() (batch of {batch}, per element)",
                    "median_s": t_b, "ratio": t_b / t_plan,
                    "note": "rest to rest, no limit (target <= 0.5 us over 1e6)"})
    r0 = rng.uniform(-0.8, 0.8, batch) * min(rr, 1e3)
    r3 = rng.uniform(-0.8, 0.8, batch) * min(rr, 1e3)
    t_bm = per_call(lambda: plan_many(model, dpsi, r0, r3), reps_b) / batch
    entries.append({"name": f"closed form plan_many(r0, r3) (batch of {batch}, per element)",
                    "median_s": t_bm, "ratio": t_bm / t_plan,
                    "note": "r0, r3 uniform in +-0.8 of the terminal rate"})
    lim = 0.8 * rr if math.isfinite(rr) else None
    t_bl = per_call(lambda: plan_many(model, dpsi, r_max=lim), reps_b) / batch
    entries.append({"name": f"closed form plan_many(r_max) (batch of {batch}, per element)",
                    "median_s": t_bl, "ratio": t_bl / t_plan, "note": f"r_max = {lim:.4g}"})

    # --- trajectory evaluation
    tr = plan(model, 0.0, man[0][0], man[0][1], man[0][2], man[0][3])
    tt = np.linspace(0.0, tr.duration, n_at // (10 if quick else 1))
    t_at = per_call(lambda: tr.at(tt), max(3, reps // 2)) / len(tt)
    entries.append({"name": f"Trajectory.at() ({len(tt):.0e} times, per time)",
                    "median_s": t_at, "ratio": t_at / t_plan,
                    "note": "psi, r, rdot, u at each time"})

    # --- numeric re-solves
    for label, method, n in (("multiphase", "multiphase", None),
                             (f"collocation N={coll_n}", "collocation", coll_n)):
        s = get_solver(method, n)
        sub = man[: (4 if quick else 8)]
        for m in sub:  # build every structure needed, first solve
            s.solve(model, 0.0, m[0], m[1], m[2], m[3])
        ts = [per_call(lambda m=m, s=s: s.solve(model, 0.0, m[0], m[1], m[2], m[3]),
                       max(3, reps // 2)) for m in sub]
        t = float(np.median(ts))
        entries.append({"name": f"MinTimeSolver {label} re-solve", "median_s": t,
                        "ratio": t / t_plan, "note": f"median over {len(sub)} manoeuvres"})

    # --- cold numbers from tot_numeric's own speed figures (build + first solve)
    try:
        from tot_numeric.bench import speed_figures

        sf = speed_figures(repeats=6 if quick else 20, model=model)
    except Exception as exc:  # an optional extra view; never fail the speed run for it
        checks["tot_numeric_speed_figures"] = f"unavailable: {exc}"
    else:
        checks["tot_numeric_speed_figures"] = sf
        for meth in ("multiphase", "collocation"):
            d = sf.get(meth, {})
            if "build_ms" not in d:
                continue
            lab = meth if meth == "multiphase" else f"collocation N={d.get('intervals')}"
            cold = 1e-3 * (d["build_ms"] + d["first_solve_ms"])
            entries.append({"name": f"MinTimeSolver {lab} cold (build + first solve)",
                            "median_s": cold, "ratio": cold / t_plan,
                            "note": f"tot_numeric.bench: build {d['build_ms']:.0f} ms"})
            rs = 1e-3 * d["resolve_median_ms"]
            entries.append({"name": f"MinTimeSolver {lab} re-solve (tot_numeric.bench)",
                            "median_s": rs, "ratio": rs / t_plan,
                            "note": f"{d['repeats']} rest-to-rest moves, Ipopt alone "
                                    f"{d['ipopt_median_ms']:.2f} ms"})

    # --- Ruckig on the double-integrator limit
    di = double_integrator(model)
    A = di.c_max
    d0 = abs(man[0][0])
    t_di = per_call(lambda: plan(di, 0.0, d0), reps, inner)
    T_di = plan(di, 0.0, d0).duration
    T_exact = 2.0 * math.sqrt(d0 / A)
    checks["double_integrator_plan_vs_formula"] = abs(T_di - T_exact) / T_exact
    entries.append({"name": "closed form plan() on a = b = 0", "median_s": t_di,
                    "ratio": t_di / t_plan, "note": f"T = {T_di:.12g} s, "
                    f"2 sqrt(dpsi/A) = {T_exact:.12g} s"})
    try:
        from ruckig import InputParameter, Ruckig, Trajectory
    except ImportError:
        entries.append({"name": "Ruckig calculate() on a = b = 0", "median_s": math.nan,
                        "ratio": math.nan, "note": "ruckig not installed (pip install "
                        "'tot[ruckig]')"})
    else:
        otg, inp, rtr = Ruckig(1), InputParameter(1), Trajectory(1)
        inp.current_position, inp.current_velocity = [0.0], [0.0]
        inp.current_acceleration = [0.0]
        inp.target_position, inp.target_velocity = [d0], [0.0]
        inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration = [1e12], [A]
        inp.max_jerk = [math.inf]
        otg.calculate(inp, rtr)
        T_rk = rtr.duration
        checks["ruckig_vs_plan_a0"] = abs(T_rk - T_di) / T_di
        t_rk = per_call(lambda: otg.calculate(inp, rtr), reps, 10 * inner)
        entries.append({"name": "Ruckig calculate() on a = b = 0", "median_s": t_rk,
                        "ratio": t_rk / t_plan,
                        "note": f"T = {T_rk:.12g} s; plan() on a = b = 0 takes "
                                f"{t_di / t_rk:.3g}x as long"})
    checks["vehicle"] = model.name
    return {"entries": entries, "checks": checks}
