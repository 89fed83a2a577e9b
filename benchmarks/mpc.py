"""The MPC's benchmark matrix (issue 19, ``docs/mpc.md``): :class:`tot_control.TimeOptimalMPC`
on the coupled vehicles of :mod:`tot_vehicle` behind a 0.1 s / 30 deg/s fin, at a 20 ms
period, turns of 10/45/90/180 deg, against the actuator-aware minimum-time turn ``T*`` of
``tot_numeric.solve_min_time_turn`` (the same vehicle with the same actuator, straight running
at the end).

Each row (:func:`run_mpc_matrix`) is measured from the simulated plant (``tot_control.simulate``
on :class:`tot_control.VehiclePlant`, RK4 at 2 ms, the command held over each 20 ms sample):

- ``settle``: the first time from which ``|psi - target| <= 0.05 deg`` and ``|r| <= 0.05 deg/s``
  to the end of the run (``T* + 6 s``), ``nan`` if never;
- ``ratio``: ``settle / T*``; ``T*`` ends in straight running (``psi = target``, ``r = v = 0``,
  rudder 0), which the settling band does not require (a small sway and rudder still decaying
  inside the band); ``T*h`` (``terminal="heading"``: ``psi = target``, ``r = 0`` only) is a lower
  bound of any settling time, ``ratio h = settle / T*h``;
- ``overshoot``: the largest excursion of the heading beyond the target (deg);
- ``hold_variation``: the applied command's total variation per second from ``settle`` to the
  end (deg/s);
- ``median_ms``, ``p99_ms``, ``max_ms``: the wall time of :meth:`TimeOptimalMPC.update` per
  call, every call of the run (the first, a cold solve, included: usually the maximum);
- ``fallbacks``: samples that got the PTOS command, with ``reasons``.

This is the developer's matrix (the heading-only ``T*h`` beside ``T*``, every call timed, the
cold first one included). ``tot-bench autopilot`` runs the MPC beside the autopilot, SMC and
ST-SMC on every coupled plant and (without ``--quick``) on the truths of
:mod:`benchmarks.truths` with the fitted vehicle of :func:`mpc_on_truths`, warmed up before
each run, with issue 19's checks (:mod:`benchmarks.autopilot`; ``--mpc``: behind the 0.1 s,
30 deg/s fin only).
Run: ``python -m benchmarks.mpc [--full]``.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np

__all__ = ["FIN_LAG", "FIN_RATE", "PLANTS", "SAMPLE_TIME", "TURNS", "format_table",
           "mpc_on_truths", "run_mpc_matrix"]

SAMPLE_TIME = 0.02
"""Controller period (s)."""
FIN_LAG = 0.1
"""Fin lag (s)."""
FIN_RATE = math.radians(30.0)
"""Fin rate limit (rad/s)."""
PLANTS = ("remus100_prestero", "npsauv_healey")
TURNS = (10.0, 45.0, 90.0, 180.0)
QUICK = (("remus100_prestero", 45.0), ("remus100_prestero", 90.0),
         ("npsauv_healey", 45.0))
"""The quick subset of (plant, turn in deg)."""
HOLD = 6.0
"""Simulated time after ``T*`` (s)."""


def run_mpc_matrix(quick: bool = True, *, compile: Any = "auto", time_budget: float | None = None,
                   progress: Any = None) -> list[dict[str, Any]]:
    """Run the matrix (module docstring) and return one dict per (plant, turn).

    Parameters
    ----------
    quick : bool
        Only :data:`QUICK` (three runs) instead of every plant and turn of :data:`PLANTS` x
        :data:`TURNS`.
    compile : {"auto", True, False}
        :class:`tot_control.TimeOptimalMPC`'s ``compile`` (the first compilation of a vehicle's
        solver takes about 1.5 min; then cached).
    time_budget : float, optional
        :class:`tot_control.TimeOptimalMPC`'s ``time_budget`` (s); default the sample period,
        as in the issue's acceptance.
    progress : callable, optional
        Called with each row as it is finished.

    Returns
    -------
    list of dict
        Keys: ``plant``, ``turn_deg``, ``T_star`` (s), ``T_star_heading`` (s), ``settle`` (s),
        ``ratio``, ``ratio_heading``,
        ``overshoot_deg``, ``hold_variation_deg_s``, ``median_ms``, ``p99_ms``, ``max_ms``,
        ``fallbacks``,
        ``calls``, ``reasons``, ``backend``; ``error`` (str) when the run could not be made.
    """
    from tot_control import TimeOptimalMPC, VehiclePlant, simulate
    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    from .autopilot_matrix import settling_time

    cases = QUICK if quick else tuple((p, d) for p in PLANTS for d in TURNS)
    ctrls: dict[str, Any] = {}
    rows: list[dict[str, Any]] = []
    for name, deg in cases:
        veh = Vehicle.preset(name).with_actuator(delta_rate_max=FIN_RATE, T_delta=FIN_LAG)
        row: dict[str, Any] = {"plant": name, "turn_deg": deg}
        try:
            if name not in ctrls:
                ctrls[name] = TimeOptimalMPC(veh, sample_time=SAMPLE_TIME, compile=compile,
                                             time_budget=time_budget)
            ctrl = ctrls[name]
            psi3 = math.radians(deg)
            opt = solve_min_time_turn(veh, psi3, terminal="straight")
            T = float(opt.duration) if opt.success else math.nan
            row["T_star"] = T
            opt_h = solve_min_time_turn(veh, psi3, terminal="heading")
            T_h = float(opt_h.duration) if opt_h.success else math.nan
            row["T_star_heading"] = T_h
            ctrl.reset()
            ctrl.clear_statistics()
            t_end = (T if math.isfinite(T) else 30.0) + HOLD
            res = simulate(VehiclePlant(veh, input="command"), ctrl, psi3, t_end,
                           dt=SAMPLE_TIME / 10, controller_dt=SAMPLE_TIME)
            ts = settling_time(res.t, res.psi, res.r, psi3)
            sgn = 1.0 if psi3 >= 0.0 else -1.0
            over = max(0.0, float(np.max(sgn * (res.psi - psi3))))
            if math.isfinite(ts):
                hold = res.t >= ts
                span = max(float(res.t[-1] - ts), 1e-9)
                tv = float(np.sum(np.abs(np.diff(res.u[hold])))) / span
            else:
                tv = math.nan
            st = ctrl.statistics
            row.update(settle=ts, ratio=ts / T if math.isfinite(T) else math.nan,
                       ratio_heading=ts / T_h if math.isfinite(T_h) else math.nan,
                       overshoot_deg=math.degrees(over),
                       hold_variation_deg_s=math.degrees(tv),
                       median_ms=st.percentile_ms(50), p99_ms=st.percentile_ms(99),
                       max_ms=st.percentile_ms(100),
                       fallbacks=st.fallbacks, calls=st.calls, reasons=dict(st.reasons),
                       backend=ctrl.info.get("backend", ""))
        except Exception as exc:  # noqa: BLE001 - a row that could not be made says why
            row["error"] = f"{type(exc).__name__}: {exc}"
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a plain aligned text table."""
    head = ("plant", "turn deg", "T* s", "T*h s", "settle s", "ratio", "ratio h",
            "overshoot deg",
            "hold var deg/s", "median ms", "p99 ms", "max ms", "fallbacks")
    lines = []
    for r in rows:
        if "error" in r:
            lines.append((r["plant"], f"{r['turn_deg']:g}", r["error"][:60]))
            continue
        lines.append((r["plant"], f"{r['turn_deg']:g}", f"{r['T_star']:.3f}",
                      f"{r['T_star_heading']:.3f}", f"{r['settle']:.3f}", f"{r['ratio']:.3f}",
                      f"{r['ratio_heading']:.3f}", f"{r['overshoot_deg']:.3f}",
                      f"{r['hold_variation_deg_s']:.3f}", f"{r['median_ms']:.2f}",
                      f"{r['p99_ms']:.2f}", f"{r['max_ms']:.1f}",
                      f"{r['fallbacks']}/{r['calls']}"))
    width = [max(len(head[i]), *(len(x[i]) for x in lines if len(x) > i))
             for i in range(len(head))]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, width, strict=True))]
    out += ["  ".join(c.ljust(w) for c, w in zip(x, width, strict=False)) for x in lines]
    return "\n".join(out)


def mpc_on_truths(turns_deg: tuple[float, ...] = (45.0, 90.0, 180.0)) -> list[dict[str, Any]]:
    """The MPC on the vehicles tot did not write (:mod:`benchmarks.truths`) with the vehicle
    ``tot_identify.fit_vehicle`` fits from one zig-zag and one turn log of each
    (:func:`benchmarks.truths.fitted_vehicle`): per turn the settling time over the truth's
    own ``T*``, the overshoot and the per-call times and fallbacks."""
    from tot_control import TimeOptimalMPC, simulate

    from .autopilot_matrix import settling_time
    from .truths import TRUTHS, fitted_vehicle, min_time_turn, truth

    d = math.radians
    rows = []
    for name in TRUTHS:
        v = truth(name)
        fit = fitted_vehicle(name)
        ctrl = TimeOptimalMPC(fit.model, sample_time=SAMPLE_TIME)
        for deg in turns_deg:
            psi3 = d(deg)
            opt = min_time_turn(v, psi3)
            ctrl.reset()
            ctrl.clear_statistics()
            sim = simulate(v, ctrl, psi3, opt.duration + 15.0, dt=SAMPLE_TIME / 10,
                           controller_dt=SAMPLE_TIME, metric_window=None)
            st = settling_time(sim.t, sim.psi, sim.r, psi3)
            S = ctrl.statistics
            rows.append({"truth": name, "fit_success": bool(fit.success), "turn_deg": deg,
                         "T_star": opt.duration, "settle": st, "ratio": st / opt.duration,
                         "overshoot_deg": math.degrees(sim.metrics.overshoot),
                         "median_ms": S.percentile_ms(50), "p99_ms": S.percentile_ms(99),
                         "fallbacks": S.fallbacks, "calls": S.calls})
    return rows


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.mpc [--full] [--no-compile] [--truths]``: print the table (with
    ``--truths``: :func:`mpc_on_truths`)."""
    args = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    if "--truths" in args:
        for r in mpc_on_truths():
            print(f"{r['truth']} {r['turn_deg']:g} deg: T* {r['T_star']:.3f} s, settle "
                  f"{r['settle']:.3f} s = {r['ratio']:.3f} T*, overshoot "
                  f"{r['overshoot_deg']:.3f} deg, median {r['median_ms']:.2f} ms, p99 "
                  f"{r['p99_ms']:.2f} ms, fallbacks {r['fallbacks']}/{r['calls']}")
        return 0
    rows = run_mpc_matrix(quick="--full" not in args,
                          compile=False if "--no-compile" in args else "auto",
                          progress=lambda r: print(r, file=sys.stderr, flush=True))
    print(format_table(rows))
    for r in rows:
        if r.get("reasons"):
            print(f"{r['plant']} {r['turn_deg']:g} deg fallbacks: {r['reasons']}")
    print(f"({time.perf_counter() - t0:.0f} s; backend: "
          f"{rows[0].get('backend', '?') if rows else '?'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
