"""``tot-bench errata``: each erratum of the paper, printed against corrected against integrated.

For every :class:`tot_closedform.paper.Erratum` with an evaluator, each
:class:`~tot_closedform.paper.ErratumCase` is compared with an independent integration of the
model ``psi' = r``, ``r' = a r|r| + b r + u/alpha`` along its reference arc (constant torque):

- curves (``psi``, ``r``, ``rdot`` at times ``x``): classical RK4 with a step of at most
  ``1e-4`` s from the arc's initial state (``rdot`` is the model's right-hand side there);
- scalars (``duration``, ``distance`` to reach ``stop_rate``): composite Gauss-Legendre
  quadrature in ``r`` of ``dt = dr/r'`` and ``dpsi = r dr/r'`` (``inf`` when ``stop_rate`` is a
  terminal rate, where ``r' = 0``);
- the long-move test (``long_move``): the true verdict ``|psi3 - psi0| >= D(r1)``, with ``D``
  from the same quadrature over the acceleration and braking arcs (``r1 = 0.9 r_inf``,
  ``psi0 = -1 rad``, the erratum's setup).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["evaluate_errata", "integrate_curve", "arc_quadrature", "plot_errata"]


def integrate_curve(model: Any, ref: Any, quantity: str, times: np.ndarray,
                    h_max: float = 1e-4) -> np.ndarray:
    """``psi``, ``r`` or ``rdot`` at ``times`` (sorted, >= ``ref.t0``) by RK4 from
    ``(ref.t0, ref.psi0, ref.r0)`` under the constant torque ``ref.torque``."""
    a, b, c = model.a, model.b, ref.torque / model.alpha

    def f(r: float) -> float:
        return a * r * abs(r) + b * r + c

    psi, r, t = float(ref.psi0), float(ref.r0), float(ref.t0)
    out = np.empty(len(times))
    for i, tt in enumerate(np.asarray(times, float)):
        span = tt - t
        n = max(1, math.ceil(span / h_max)) if span > 0 else 0
        h = span / n if n else 0.0
        for _ in range(n):
            k1p, k1r = r, f(r)
            r2 = r + 0.5 * h * k1r
            k2p, k2r = r2, f(r2)
            r3 = r + 0.5 * h * k2r
            k3p, k3r = r3, f(r3)
            r4 = r + h * k3r
            k4p, k4r = r4, f(r4)
            psi += h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
            r += h / 6.0 * (k1r + 2 * k2r + 2 * k3r + k4r)
        t = tt
        out[i] = {"psi": psi, "r": r, "rdot": f(r)}[quantity]
    return out


def arc_quadrature(model: Any, r_from: float, r_to: float, torque: float,
                   panels: int = 400) -> tuple[float, float]:
    """``(duration, heading change)`` of the constant-torque arc from ``r_from`` to ``r_to``:
    ``int dr/r'`` and ``int r dr/r'`` by 16-point Gauss-Legendre on ``panels`` panels;
    ``(inf, inf)`` when ``r'`` vanishes at ``r_to`` (a terminal rate) or changes sign."""
    def f(r: np.ndarray) -> np.ndarray:
        return model.a * r * np.abs(r) + model.b * r + torque / model.alpha

    if r_from == r_to:
        return 0.0, 0.0
    fe = float(f(np.array(r_to)))
    f0 = float(f(np.array(r_from)))
    if abs(fe) <= 1e-12 * max(1.0, abs(f0)) or fe * f0 < 0 or (r_to - r_from) * f0 < 0:
        return math.inf, math.copysign(math.inf, r_to - r_from)
    x, w = np.polynomial.legendre.leggauss(16)
    # cluster panels toward r_to, where r' may be small (near a terminal rate)
    s = np.linspace(0.0, 1.0, panels + 1)
    edges = r_from + (r_to - r_from) * (1.0 - (1.0 - s) ** 2)
    lo, hi = edges[:-1, None], edges[1:, None]
    r = 0.5 * (hi - lo) * x[None, :] + 0.5 * (hi + lo)
    ww = 0.5 * (hi - lo) * w[None, :]
    q = f(r)
    return float(np.sum(ww / q)), float(np.sum(ww * r / q))


def _integrated(case: Any, ref: Any) -> np.ndarray:
    if ref is None:
        return np.full_like(case.x, np.nan)
    m = case.model
    if case.quantity in ("psi", "r", "rdot"):
        return integrate_curve(m, ref, case.quantity, case.x)
    if case.quantity in ("duration", "distance"):
        T, P = arc_quadrature(m, ref.r0, ref.stop_rate, ref.torque)
        return np.array([T if case.quantity == "duration" else P])
    return np.full_like(case.x, np.nan)


def _long_move_truth(case: Any) -> np.ndarray:
    m = case.model
    r1 = 0.9 * m.terminal_rate_max
    _, d1 = arc_quadrature(m, 0.0, r1, m.u_max)
    _, d3 = arc_quadrature(m, r1, 0.0, m.u_min)
    return np.array([float(abs(x - (-1.0)) >= d1 + d3) for x in case.x])


def _maxdiff(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if np.isnan(b).all():
        return math.nan
    if np.isnan(a).any():
        return math.nan  # undefined somewhere
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    d[(a == b)] = 0.0  # inf == inf
    return float(np.nanmax(d)) if d.size else math.nan


def evaluate_errata(model: Any = None) -> list[dict[str, Any]]:
    """One row per erratum case (and one per notation-only erratum): printed, corrected and
    integrated values (scalars: the values; curves: at the last time), and the largest
    differences ``printed - integrated`` and ``corrected - integrated``."""
    from tot_closedform.paper import ERRATA

    rows: list[dict[str, Any]] = []
    for e in ERRATA:
        base = {"key": e.key, "equation": e.equation, "printed_form": e.printed,
                "corrected_form": e.corrected}
        if e.evaluate is None:
            rows.append({**base, "quantity": "(notation)", "verdict": "labels/notation only: "
                         "no number changes", "cases": []})
            continue
        try:
            cases = e.evaluate(model) if model is not None else e.evaluate()
        except Exception as exc:  # an erratum that does not apply to this vehicle
            rows.append({**base, "quantity": "-", "verdict": f"n/a ({exc})"[:160],
                         "cases": []})
            continue
        for c in cases:
            if c.quantity == "long_move":
                integ = _long_move_truth(c)
                integ_p = None
            else:
                integ = _integrated(c, c.reference)
                integ_p = (_integrated(c, c.reference_printed)
                           if c.reference_printed is not None else None)
            dp = _maxdiff(c.printed, integ if integ_p is None else integ_p)
            dp_vs_truth = _maxdiff(c.printed, integ)
            dc = _maxdiff(c.corrected, integ)
            scale = float(np.nanmax(np.abs(integ[np.isfinite(integ)]))) if np.isfinite(
                integ).any() else 1.0
            tol = 1e-7 * max(1.0, scale)
            ok_c = (dc <= tol) if math.isfinite(dc) else (
                bool(np.all(np.asarray(c.corrected) == integ)))
            # wrong if it misses the truth, or if its own claim (e.g. cruise torque 0) does
            # not reproduce itself when integrated
            wrong_p = not (math.isfinite(dp_vs_truth) and dp_vs_truth <= tol) or (
                integ_p is not None and not (math.isfinite(dp) and dp <= tol))
            verdict = ("corrected = integrated" if ok_c else "corrected != integrated") + \
                ("; printed wrong" if wrong_p else "; printed agrees here")
            rows.append({**base, "quantity": c.quantity, "unit": c.unit,
                         "printed": float(np.asarray(c.printed)[-1]),
                         "corrected": float(np.asarray(c.corrected)[-1]),
                         "integrated": float(integ[-1]),
                         "integrated_printed_claim": (float(integ_p[-1]) if integ_p is not None
                                                      else None),
                         "max_abs_printed_minus_integrated": dp_vs_truth,
                         "max_abs_printed_minus_its_claim": dp if integ_p is not None else None,
                         "max_abs_corrected_minus_integrated": dc,
                         "corrected_ok": bool(ok_c), "printed_wrong": bool(wrong_p),
                         "verdict": verdict, "note": c.note, "vehicle": c.model.name,
                         "cases": [c], "integrated_curve": integ,
                         "integrated_printed_curve": integ_p})
    return rows


def plot_errata(rows: list[dict[str, Any]], path: Path) -> Path:
    """Printed (red dashed), corrected (blue) and integrated (black dots) for each curve case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [r for r in rows if r.get("quantity") in ("psi", "r", "rdot", "long_move")]
    n = len(curves)
    cols = 4
    nr = max(1, math.ceil(n / cols))
    fig, axs = plt.subplots(nr, cols, figsize=(4.0 * cols, 2.9 * nr), squeeze=False)
    for ax in axs.flat[n:]:
        ax.axis("off")
    for ax, r in zip(axs.flat, curves, strict=False):
        c = r["cases"][0]
        pr = np.asarray(c.printed, float)
        ax.plot(c.x, np.where(np.isfinite(pr), pr, np.nan), "--", color="C3", lw=1.4,
                label="printed" + (" (undefined)" if not np.isfinite(pr).any() else ""))
        ax.plot(c.x, c.corrected, "-", color="C0", lw=1.4, label="corrected")
        ax.plot(c.x, r["integrated_curve"], ".", color="k", ms=3, label="integrated")
        ip = r.get("integrated_printed_curve")
        if ip is not None and c.quantity != "long_move":
            ax.plot(c.x, ip, ":", color="C3", lw=1.2, label="integrated, printed torque")
            ax.legend(fontsize=6, loc="center right")
        if not np.isfinite(pr).any():
            ax.text(0.5, 0.85, "printed form undefined (NaN)", transform=ax.transAxes,
                    ha="center", color="C3", fontsize=8)
        ax.set_title(f"{r['key']}: {c.quantity}", fontsize=9)
        ax.set_xlabel(c.xlabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        lo = np.nanmin(r["integrated_curve"])
        hi = np.nanmax(r["integrated_curve"])
        span = max(hi - lo, 0.05 * max(abs(lo), abs(hi)), 1e-3)
        allv = np.concatenate([v for v in (pr, np.asarray(ip if ip is not None else [], float))
                               if v.size] + [np.array([lo, hi])])
        allv = allv[np.isfinite(allv)]
        ax.set_ylim(max(allv.min(), lo - 20.0 * span) - 0.1 * span,
                    min(allv.max(), hi + 20.0 * span) + 0.1 * span)
    if n:
        axs.flat[0].legend(fontsize=7)
    fig.suptitle("Paper errata: printed vs corrected vs integrated (RK4)", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
