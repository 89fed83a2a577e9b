"""Stress test of the closed-form planner (a benchmark script, not a test).

Plans ``--n`` random valid manoeuvres (random vehicles from the bundled presets and random
reduced models, both directions, boundary rates anywhere inside the reachable range, 10 % of the
starts measured beyond a terminal rate or beyond the rate limit, with and without a rate limit,
heading changes from 1e-9 to 1e3 rad) with :func:`plan_many`, checks every result (finite,
the phase durations non-negative and adding up to the duration, the switch rate within the
limit), compares a sample with the scalar :func:`plan` (duration and switch times), and
integrates ``--integrate`` of them with scipy's DOP853 (an independent integrator; scipy is a
test dependency), each phase for its own duration.

    python -m benchmarks.closedform_stress --n 1000000 --integrate 10000 --out stress.json

Writes a JSON summary (counts, worst errors, timings) and exits non-zero on any failure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from tot_closedform import YawModel, load_vehicle, plan, plan_many, vehicle_names
from tot_closedform.verify import final_miss


def random_models(rng: np.random.Generator, k: int) -> list[YawModel]:
    models = [load_vehicle(n) for n in vehicle_names()]
    while len(models) < k:
        a = -(10.0 ** rng.uniform(-12, 1)) if rng.uniform() < 0.85 else 0.0
        b = -(10.0 ** rng.uniform(-12, 1)) if rng.uniform() < 0.85 else 0.0
        models.append(YawModel.from_coefficients(
            a, b, 10.0 ** rng.uniform(-1, 2), 10.0 ** rng.uniform(-2, 2),
            -(10.0 ** rng.uniform(-2, 2)), name=f"random{len(models)}"))
    return models


def random_manoeuvres(rng: np.random.Generator, model: YawModel, n: int):
    hi = min(model.terminal_rate_max, 10.0)
    lo = max(model.terminal_rate_min, -10.0)

    def rates():
        r = np.where(rng.uniform(size=n) < 0.5, rng.uniform(0, 0.999, n) * hi,
                     rng.uniform(0, 0.999, n) * lo)
        return np.where(rng.uniform(size=n) < 0.3, 0.0, r)

    r0, r3 = rates(), rates()
    dpsi = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-9, 3, n)
    dpsi[rng.uniform(size=n) < 0.01] = 0.0
    rm = np.where(rng.uniform(size=n) < 0.3,
                  np.maximum(np.abs(r0), np.abs(r3)) * rng.uniform(1.0, 2.0, n) + 1e-3, np.inf)
    # measured starts: beyond a terminal rate (x1 to x5), and beyond the rate limit
    beyond = rng.uniform(size=n) < 0.1
    side = np.where(rng.uniform(size=n) < 0.5, hi if math.isfinite(hi) else 10.0,
                    lo if math.isfinite(lo) else -10.0)
    r0 = np.where(beyond, side * rng.uniform(1.0, 5.0, n), r0)
    over = beyond & np.isfinite(rm) & (rng.uniform(size=n) < 0.5)
    rm = np.where(over, np.maximum(np.abs(r3) * 1.01, np.abs(r0) * rng.uniform(0.2, 0.9, n)),
                  np.where(beyond & np.isfinite(rm), np.maximum(rm, np.abs(r0)), rm))
    return dpsi, r0, r3, rm


def time_resolution(model: YawModel, tr) -> float:
    """What the rounding of the rates allows for the duration (``docs/planner.md``,
    "Accuracy"): ~eps |r| / |r'| at the ends of each arc whose time comes from its rates."""
    scale = max([abs(tr.r0), abs(tr.r3)] + [abs(p.r_end) for p in tr.phases])
    res = 0.0
    for ph in tr.phases:
        if ph.role == "cruise":
            continue
        for r in ((ph.r_start,) if ph.role == "accelerate" else (ph.r_start, ph.r_end)):
            q = abs(float(model.f(r, ph.u)))
            if q > 0.0:
                res = max(res, 16 * 2.2e-16 * scale / q)
    return res


def integrate(model: YawModel, dpsi: float, r0: float, r3: float, r_max: float | None):
    """Relative final-state errors of the plan, integrated by DOP853 phase by phase (two
    tolerance settings, the smaller miss: see :func:`tot_closedform.verify.final_miss`)."""
    tr = plan(model, 0.0, dpsi, r0, r3, r_max)
    t = np.linspace(0.0, tr.duration, 257)
    travelled = max(1.0, abs(dpsi), float(np.max(np.abs(tr.at(t).psi))))
    scale = max([1.0, abs(r0), abs(r3)] + [abs(p.r_end) for p in tr.phases])
    e_psi, e_r = final_miss(model, 0.0, r0, dpsi, r3, tr.phases, rate_scale=scale,
                            heading_scale=travelled)
    return e_psi / travelled, e_r / scale


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="manoeuvres planned")
    ap.add_argument("--integrate", type=int, default=10_000, help="of them integrated")
    ap.add_argument("--models", type=int, default=20, help="vehicles (presets + random)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="JSON summary path")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    models = random_models(rng, args.models)
    per = max(1, args.n // len(models))
    failures: list[str] = []
    summary = {"n_planned": 0, "n_scalar_checked": 0, "n_integrated": 0,
               "max_rel_dT_batch_vs_scalar": 0.0, "max_psi_err": 0.0, "max_r_err": 0.0,
               "plan_many_s": 0.0}
    t_start = time.perf_counter()
    for mi, model in enumerate(models):
        dpsi, r0, r3, rm = random_manoeuvres(rng, model, per)
        t0 = time.perf_counter()
        try:
            bp = plan_many(model, dpsi, r0, r3, rm)
        except Exception as exc:  # a failure is the result we want to count and show
            failures.append(f"{model.name}: plan_many raised {exc!r}")
            continue
        summary["plan_many_s"] += time.perf_counter() - t0
        summary["n_planned"] += per
        parts = (bp.recover_duration, bp.accelerate_duration, bp.cruise_duration,
                 bp.brake_duration)
        total = sum(parts)
        bad = ~(np.isfinite(bp.duration) & (bp.duration >= 0)
                & np.all([np.isfinite(x) & (x >= 0) for x in parts], axis=0)
                & (np.abs(total - bp.duration) <= 1e-12 * bp.duration)
                & (bp.t_switch <= bp.t_brake) & (bp.t_brake <= bp.duration * (1 + 1e-12))
                & np.isfinite(bp.switch_rate)
                & (np.abs(bp.switch_rate) <= np.maximum(rm, np.abs(r0)) * (1 + 1e-12)))
        for i in np.nonzero(bad)[0][:5]:
            failures.append(f"{model.name}: inconsistent result for dpsi={dpsi[i]!r}, "
                            f"r0={r0[i]!r}, r3={r3[i]!r}, r_max={rm[i]!r}")
        for i in rng.choice(per, size=min(per, 200), replace=False):
            lim = None if not np.isfinite(rm[i]) else float(rm[i])
            tr = plan(model, 0.0, float(dpsi[i]), float(r0[i]), float(r3[i]), lim)
            T = tr.duration
            t_res = time_resolution(model, tr)
            d = abs(bp.duration[i] - T)
            rel = d / T if T > 0 else d
            summary["max_rel_dT_batch_vs_scalar"] = max(summary["max_rel_dT_batch_vs_scalar"],
                                                        float(rel if d > t_res else 0.0))
            summary["n_scalar_checked"] += 1
            if d > 1e-11 * T + t_res:
                failures.append(f"{model.name}: plan_many {bp.duration[i]!r} != plan {T!r}")
            sw = bp.switch_times.reshape(-1)[i]
            if len(sw) != len(tr.switch_times) or any(
                    abs(x - y) > 1e-11 * T + t_res
                    for x, y in zip(sw, tr.switch_times, strict=True)):
                failures.append(f"{model.name}: plan_many switch times {sw!r} != plan "
                                f"{tr.switch_times!r}")
        n_int = args.integrate // len(models)
        done_int = 0
        for i in rng.permutation(per):
            if done_int >= n_int:
                break
            lim = None if not np.isfinite(rm[i]) else float(rm[i])
            if bp.duration[i] > 1e4:  # DOP853 over hours of simulated time: take another
                summary["n_skipped_long"] = summary.get("n_skipped_long", 0) + 1
                continue
            done_int += 1
            e_psi, e_r = integrate(model, float(dpsi[i]), float(r0[i]), float(r3[i]), lim)
            if e_psi > summary["max_psi_err"]:
                summary["worst_psi_case"] = {
                    "model": model.name, "a": model.a, "b": model.b, "alpha": model.alpha,
                    "u_max": model.u_max, "u_min": model.u_min, "dpsi": float(dpsi[i]),
                    "r0": float(r0[i]), "r3": float(r3[i]), "r_max": lim,
                    "duration": float(bp.duration[i])}
            summary["max_psi_err"] = max(summary["max_psi_err"], e_psi)
            summary["max_r_err"] = max(summary["max_r_err"], e_r)
            summary["n_integrated"] += 1
            if e_psi > 1e-7 or e_r > 1e-7:
                failures.append(f"{model.name}: integration misses by {e_psi:.2e} rad, "
                                f"{e_r:.2e} rad/s (dpsi={dpsi[i]!r}, r0={r0[i]!r}, "
                                f"r3={r3[i]!r}, r_max={lim!r})")
        print(f"[{mi + 1}/{len(models)}] {model.name}: {per} planned, "
              f"{len(failures)} failures so far", file=sys.stderr, flush=True)
    summary["wall_s"] = time.perf_counter() - t_start
    summary["plan_many_us_per_manoeuvre"] = 1e6 * summary["plan_many_s"] / max(
        summary["n_planned"], 1)
    summary["failures"] = failures
    text = json.dumps(summary, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
