"""``tot-bench errata``: each erratum of the paper, printed against corrected against integrated.

Every :class:`tot_closedform.paper.ErratumCase` of :data:`tot_closedform.paper.ERRATA` is
compared with an independent integration of the yaw model (``tot_closedform.dynamics``) along
its constant-torque reference arcs, by CasADi's CVODES (the suite's one run-time reference
integrator, tolerances 1e-12):

- curves (``psi``, ``r``, ``rdot`` at times ``x``): :func:`tot_numeric.verify.resimulate` from
  the arc's initial state, one segment per sample time; ``rdot`` is the model's right-hand
  side at the integrated rate;
- scalars (``duration``, ``distance`` to reach ``stop_rate``): CVODES with the yaw rate as the
  independent variable, ``dt/dr = 1/r'`` and ``dpsi/dr = r/r'``; ``inf`` when ``r'`` vanishes
  at ``stop_rate`` (a terminal rate, where the integral diverges logarithmically) or has the
  wrong sign there (never reached);
- the long-move test: the true threshold ``psi0 + D(r1)`` with ``D`` from the same integration
  over the acceleration and braking arcs, and the true verdict ``psi3 > psi0 + D(r1)``.

:func:`write_errata` prints the table, writes ``errata.csv``, ``errata.json`` and
``errata.png``; :func:`errata_command` is ``tot-bench errata`` (adds ``report.md``). What each
column means, and every erratum with its evidence, is in ``docs/errata.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tot_closedform.dynamics import yaw_acceleration
from tot_closedform.model import YawModel
from tot_closedform.paper import ERRATA, ErratumCase, Reference

__all__ = ["ErratumRow", "arc_to_rate", "errata_command", "errata_figure", "evaluate_errata",
           "integrate_arc", "markdown_table", "plot_errata", "rich_table", "write_errata"]

_TOL = 1e-12  # CVODES relative and absolute tolerance
CURVES = ("psi", "r", "rdot")
SCALARS = ("duration", "distance", "threshold")
LEGEND = (
    "compared: the quantity (unit) and where the three value columns show it (curves: at the "
    "last time of the arc; the miss columns are over all its times). printed: the printed "
    "form (for cruise-torque: the rate the printed torque 0 gives; for 13-15/A9: at the "
    "printed cruise rate r_inf). corrected: the corrected form. integrated: CVODES "
    "integration of the reference arc (the truth). printed miss: how far the printed form is "
    "from the truth, in the quantity's unit, or in words (undefined, infinite, wrong "
    "verdicts). n/a: not applicable (the erratum changes no number, or does not apply to this "
    "vehicle)."
)


# ------------------------------------------------------------------------------ integration
def integrate_arc(model: YawModel, ref: Reference, times: np.ndarray) -> dict[str, np.ndarray]:
    """``psi`` (rad), ``r`` (rad/s) and ``rdot`` (rad/s^2) at ``times`` (s, sorted,
    ``>= ref.t0``) along the constant-torque arc ``ref``, by CVODES
    (:func:`tot_numeric.verify.resimulate`, one segment per sample time)."""
    from tot_numeric.verify import resimulate

    times = np.asarray(times, dtype=float)
    steps = np.diff(np.concatenate([[ref.t0], times]))
    if np.any(steps < 0.0):
        raise ValueError("times must be sorted and not before the arc's start")
    xf = resimulate(model, ref.psi0, ref.r0, steps, np.full(steps.size, ref.torque))
    psi, r = xf[:, 0], xf[:, 1]
    return {"psi": psi, "r": r, "rdot": model.f(r, ref.torque)}


@lru_cache(maxsize=1)
def _rate_integrator() -> ca.Function:
    """CVODES over ``s in [0, 1]`` with ``r = r_from + s (r_to - r_from)``: the time and the
    heading change of a constant-torque arc, ``d(t, psi)/dr = (1, r)/r'``, with ``r'`` from
    :func:`tot_closedform.dynamics.yaw_acceleration`."""
    s = ca.SX.sym("s")
    x = ca.SX.sym("x", 2)  # elapsed time (s), heading change (rad)
    a, b, alpha, u, r_from, r_to = (ca.SX.sym(n) for n in ("a", "b", "alpha", "u", "r_from",
                                                          "r_to"))
    r = r_from + s * (r_to - r_from)
    f = yaw_acceleration(r, u, a, b, alpha)
    dae = {"x": x, "t": s, "p": ca.vertcat(a, b, alpha, u, r_from, r_to),
           "ode": (r_to - r_from) * ca.vertcat(1.0 / f, r / f)}
    return ca.integrator("errata_arc", "cvodes", dae, 0.0, 1.0,
                         {"abstol": _TOL, "reltol": _TOL, "max_num_steps": 100000})


def arc_to_rate(model: YawModel, r_from: float, r_to: float, torque: float
                ) -> tuple[float, float]:
    """``(duration, heading change)`` (s, rad) of the constant-torque arc from ``r_from`` to
    ``r_to``, by CVODES with the rate as the independent variable.

    ``(inf, +-inf)`` when the arc never reaches ``r_to``: ``r'`` is zero there (a terminal
    rate: the integral of ``dr/r'`` diverges) or points away from it at either end. (On the
    arcs of the errata ``r'`` keeps its sign between the ends: it is a concave quadratic in
    ``r >= 0`` and a convex one in ``r <= 0``.)"""
    if r_from == r_to:
        return 0.0, 0.0
    f0 = float(model.f(r_from, torque))
    fe = float(model.f(r_to, torque))
    direction = math.copysign(1.0, r_to - r_from)
    if abs(fe) <= 1e-12 * max(abs(f0), 1e-300) or f0 * direction <= 0.0 or \
            fe * direction <= 0.0:
        return math.inf, math.copysign(math.inf, r_to - r_from)
    out = _rate_integrator()(x0=[0.0, 0.0], p=[model.a, model.b, model.alpha, torque, r_from,
                                               r_to])
    T, P = (float(v) for v in np.asarray(out["xf"]).ravel())
    return T, P


def _integrated(case: ErratumCase, refs: tuple[Reference, ...]) -> np.ndarray | None:
    """The truth of ``case`` along the arcs ``refs`` (``None`` if there are none)."""
    if not refs:
        return None
    m, q = case.model, case.quantity
    if q in CURVES:
        return integrate_arc(m, refs[0], case.x)[q]
    if q in ("duration", "distance"):
        T, P = arc_to_rate(m, refs[0].r0, refs[0].stop_rate, refs[0].torque)
        return np.array([T if q == "duration" else P])
    D = sum(arc_to_rate(m, ref.r0, ref.stop_rate, ref.torque)[1] for ref in refs)
    threshold = refs[0].psi0 + D
    if q == "threshold":
        return np.array([threshold])
    return (case.x > threshold).astype(float)  # long_move verdicts


# ----------------------------------------------------------------------------------- rows
@dataclass(frozen=True)
class ErratumRow:
    """One row of the errata report: one comparison of an erratum, or one erratum that changes
    no number (``quantity == "(notation)"``) or does not apply (``"(not applicable)"``).

    The value columns ``printed``, ``corrected``, ``integrated`` are what ``compared`` says
    (curves: at the last time; long-move verdicts: how many targets are long); the ``max_abs_*``
    fields are over every abscissa; ``printed_miss`` says the printed form's miss in words.
    ``corrected_ok``: the corrected form equals the integration to ``1e-7`` relative to the
    quantity's scale (verdicts: all equal). ``printed_wrong``: the printed form does not.
    ``printed_is_its_claim``: for rows whose printed form describes another arc (the cruise
    torque 0, the cruise rate ``r_inf``), the printed value equals that arc's integration.
    """

    key: str
    equation: str
    printed_form: str
    corrected_form: str
    quantity: str
    unit: str = ""
    vehicle: str = ""
    compared: str = ""
    printed: float | None = None
    corrected: float | None = None
    integrated: float | None = None
    integrated_printed_claim: float | None = None
    printed_miss: str = "n/a"
    max_abs_printed_minus_integrated: float | None = None
    max_abs_corrected_minus_integrated: float | None = None
    max_abs_printed_minus_its_claim: float | None = None
    corrected_ok: bool | None = None
    printed_wrong: bool | None = None
    printed_is_its_claim: bool | None = None
    verdict: str = ""
    note: str = ""
    case: ErratumCase | None = field(default=None, repr=False)
    integrated_curve: np.ndarray | None = field(default=None, repr=False)
    integrated_printed_curve: np.ndarray | None = field(default=None, repr=False)

    def record(self) -> dict[str, Any]:
        """The row without its arrays, for CSV and JSON."""
        skip = ("case", "integrated_curve", "integrated_printed_curve")
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


def _maxdiff(a: np.ndarray, b: np.ndarray) -> float:
    """``max |a - b|``, 0 where both are the same infinity, NaN where ``a`` is undefined."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    d[a == b] = 0.0
    if np.isnan(d).any():
        return math.nan
    return float(d.max()) if d.size else math.nan


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    d = _maxdiff(a, b)
    return math.isfinite(d) and d <= tol


def _g(x: float) -> str:
    return f"{x:.6g}"


def _miss_text(case: ErratumCase, pr: np.ndarray, truth: np.ndarray, claim: np.ndarray | None
               ) -> str:
    n = pr.size
    if case.quantity == "long_move":
        wrong = pr != truth
        if not wrong.any():
            return "no wrong verdict"
        xs = case.x[wrong]
        return (f"wrong verdict for {int(wrong.sum())} of {n} targets (psi3 in "
                f"[{_g(xs.min())}, {_g(xs.max())}] rad)")
    if np.isnan(pr).any():
        return f"undefined (NaN) at {int(np.isnan(pr).sum())} of {n}" + (
            " times" if case.quantity in CURVES else "")
    if np.isinf(pr).any():
        if claim is not None and np.isinf(claim).all() and case.quantity in ("duration",
                                                                               "distance"):
            return "infinite, as integrated: " + _approach(case)
        return "infinite"
    d = _maxdiff(pr, truth)
    over = f" (max over {n} times)" if case.quantity in CURVES else ""
    return f"{_g(d)} {case.unit}{over}"


def _approach(case: ErratumCase) -> str:
    """How the integrated arc of the printed claim approaches a rate it never reaches: the
    time (or heading change) to come within a relative 1e-2, 1e-4, 1e-6 of it."""
    ref = case.reference_printed[0]
    vals = []
    for k in (2, 4, 6):
        target = ref.r0 + (ref.stop_rate - ref.r0) * (1.0 - 10.0 ** -k)
        T, P = arc_to_rate(case.model, ref.r0, target, ref.torque)
        vals.append(T if case.quantity == "duration" else P)
    u = case.unit
    return (f"r' = 0 at the claimed rate {_g(ref.stop_rate)} rad/s; 1e-2, 1e-4, 1e-6 short of "
            f"it after {', '.join(_g(v) for v in vals)} {u} (+{_g(vals[2] - vals[1])} {u} per "
            "factor 1e-2: a logarithmic divergence)")


def _compared(case: ErratumCase) -> str:
    if case.quantity in CURVES:
        return f"{case.quantity} ({case.unit}) at t = {_g(case.x[-1])} s"
    if case.quantity == "long_move":
        return f"verdicts for {case.x.size} targets psi3: number of long moves"
    return f"{case.quantity} ({case.unit})"


def _row(e: Any, case: ErratumCase) -> ErratumRow:
    truth = _integrated(case, case.reference)
    claim = _integrated(case, case.reference_printed)
    pr, co = np.asarray(case.printed, float), np.asarray(case.corrected, float)
    finite = truth[np.isfinite(truth)]
    scale = float(np.max(np.abs(finite))) if finite.size else 1.0
    tol = 1e-7 * max(1.0, scale)
    verdicts = case.quantity == "long_move"
    ok_c = bool(np.array_equal(co, truth)) if verdicts else _close(co, truth, tol)
    wrong_p = not (bool(np.array_equal(pr, truth)) if verdicts else _close(pr, truth, tol))
    is_claim = None if claim is None else bool(np.array_equal(pr, claim) or
                                               _close(pr, claim, tol))

    def shown(v: np.ndarray | None) -> float | None:
        if v is None:
            return None
        return float(np.sum(v)) if verdicts else float(v[-1])

    verdict = ("corrected = integrated" if ok_c else "corrected != integrated") + (
        "; printed wrong" if wrong_p else "; printed agrees here")
    if claim is not None:
        verdict += ("; printed = its own claim integrated" if is_claim
                    else "; printed != its own claim integrated")
    return ErratumRow(
        key=e.key, equation=e.equation, printed_form=e.printed, corrected_form=e.corrected,
        quantity=case.quantity, unit=case.unit, vehicle=case.model.name,
        compared=_compared(case), printed=shown(pr), corrected=shown(co),
        integrated=shown(truth), integrated_printed_claim=shown(claim),
        printed_miss=_miss_text(case, pr, truth, claim),
        max_abs_printed_minus_integrated=_maxdiff(pr, truth),
        max_abs_corrected_minus_integrated=_maxdiff(co, truth),
        max_abs_printed_minus_its_claim=None if claim is None else _maxdiff(pr, claim),
        corrected_ok=ok_c, printed_wrong=wrong_p, printed_is_its_claim=is_claim,
        verdict=verdict, note=case.note, case=case, integrated_curve=truth,
        integrated_printed_curve=claim)


def evaluate_errata(model: YawModel | None = None) -> list[ErratumRow]:
    """One row per erratum comparison (and one per erratum that changes no number), the
    printed and corrected forms against the CVODES integration.

    Parameters
    ----------
    model : YawModel, optional
        Evaluate on this vehicle (``None``: each erratum's default, see
        :meth:`tot_closedform.paper.Erratum.evaluate`).
    """
    rows: list[ErratumRow] = []
    for e in ERRATA:
        base = {"key": e.key, "equation": e.equation, "printed_form": e.printed,
                "corrected_form": e.corrected}
        if not e.changes_numbers:
            rows.append(ErratumRow(**base, quantity="(notation)",
                                   verdict="notation/labels only: no number changes"))
            continue
        try:
            cases = e.evaluate(model)
        except ValueError as exc:  # the erratum's forms do not apply to this vehicle
            rows.append(ErratumRow(**base, quantity="(not applicable)",
                                   verdict=f"not applicable to this vehicle: {exc}"[:200]))
            continue
        rows.extend(_row(e, c) for c in cases)
    return rows


# ---------------------------------------------------------------------------------- output
def _fmt(x: Any) -> str:
    if x is None:
        return "n/a"
    return _g(x) if isinstance(x, float) else str(x)


_COLUMNS = ("erratum", "eq.", "compared", "printed", "corrected", "integrated", "printed miss",
            "max|corrected-int|", "verdict")


def _cells(r: ErratumRow) -> list[str]:
    return [r.key, r.equation, r.compared or r.quantity, _fmt(r.printed), _fmt(r.corrected),
            _fmt(r.integrated), r.printed_miss, _fmt(r.max_abs_corrected_minus_integrated),
            r.verdict]


def rich_table(rows: list[ErratumRow]) -> Any:
    """The errata table for the terminal (every cell verbatim, no markup)."""
    from rich.table import Table
    from rich.text import Text

    t = Table(title=Text("Paper errata: printed vs corrected vs integrated (CVODES)"),
              caption=Text(LEGEND), header_style="bold")
    for c in _COLUMNS:
        t.add_column(c, justify="right" if c in ("printed", "corrected", "integrated",
                                                 "max|corrected-int|") else "left")
    for r in rows:
        t.add_row(*(Text(c) for c in _cells(r)))
    return t


def markdown_table(rows: list[ErratumRow]) -> list[str]:
    """The errata table as markdown lines, with the legend and what was checked."""
    esc = [[c.replace("|", "\\|") for c in _cells(r)] for r in rows]
    lines = ["## Errata: printed vs corrected vs integrated", "",
             "What was checked: for every erratum that changes a number, the printed and the "
             "corrected forms of `tot_closedform.paper` on the erratum's arc against a CVODES "
             "integration (rtol = atol = 1e-12) of the yaw model along that arc; a corrected "
             "form passes when it matches to 1e-7 relative to the quantity's scale. Errata of "
             "notation are listed, not checked. Each erratum and its evidence: "
             "`docs/errata.md`.", "",
             "| " + " | ".join(c.replace("|", "\\|") for c in _COLUMNS) + " |",
             "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(c) + " |" for c in esc]
    return lines + ["", LEGEND]


def plot_errata(rows: list[ErratumRow], path: Path) -> Path:
    """Write :func:`errata_figure` to ``path`` (PNG)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    errata_figure(rows).savefig(path, dpi=110)
    return path


def errata_figure(rows: list[ErratumRow]) -> Any:
    """Printed (red dashed), corrected (blue) and integrated (black dots) for each curve and
    for the long-move verdicts; every axis has its unit. No backend is selected: the figure is
    a ``matplotlib.figure.Figure`` on its own canvas, not registered with pyplot."""
    from matplotlib.figure import Figure

    curves = [r for r in rows if r.quantity in CURVES + ("long_move",)]
    n = len(curves)
    cols = 4
    nr = max(1, math.ceil(n / cols))
    fig = Figure(figsize=(5.0 * cols, 3.8 * nr))
    axs = fig.subplots(nr, cols, squeeze=False)
    for ax in axs.flat[n:]:
        ax.axis("off")
    for ax, r in zip(axs.flat, curves, strict=False):
        c = r.case
        pr = np.asarray(c.printed, float)
        step = c.quantity == "long_move"
        draw = ax.step if step else ax.plot
        kw = {"where": "mid"} if step else {}
        draw(c.x, np.where(np.isfinite(pr), pr, np.nan), "--", color="C3", lw=1.4,
             label="printed" + (" (undefined)" if not np.isfinite(pr).any() else ""), **kw)
        draw(c.x, c.corrected, "-", color="C0", lw=1.4, label="corrected", **kw)
        ax.plot(c.x, r.integrated_curve, ".", color="k", ms=3, label="integrated (CVODES)")
        ip = r.integrated_printed_curve
        if ip is not None:
            ax.plot(c.x, ip, ":", color="C3", lw=1.2, label="integrated, printed claim")
        if not np.isfinite(pr).any():
            ax.text(0.5, 0.85, "printed form undefined (NaN)", transform=ax.transAxes,
                    ha="center", color="C3", fontsize=9)
        ax.set_title(f"{r.key}: {c.quantity}" + (f" ({c.model.name})" if c.model.name else ""),
                     fontsize=10)
        ax.set_xlabel(c.xlabel, fontsize=10)
        ax.set_ylabel("verdict (1 = long, 0 = short)" if step else f"{c.quantity} ({c.unit})",
                      fontsize=10)
        ax.tick_params(labelsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        if not step:  # keep a wild printed form from flattening the true curve, and say so
            lo, hi = np.nanmin(r.integrated_curve), np.nanmax(r.integrated_curve)
            span = max(hi - lo, 0.05 * max(abs(lo), abs(hi)), 1e-3)
            allv = np.concatenate([v[np.isfinite(v)] for v in (pr, np.asarray(
                ip if ip is not None else [], float), np.array([lo, hi]))])
            y0 = max(allv.min(), lo - 20.0 * span) - 0.1 * span
            y1 = min(allv.max(), hi + 20.0 * span) + 0.1 * span
            ax.set_ylim(y0, y1)
            if allv.min() < y0 or allv.max() > y1:
                ax.text(0.5, 0.04, f"printed leaves the panel: {allv.min():.3g} to "
                        f"{allv.max():.3g} {c.unit}", transform=ax.transAxes, ha="center",
                        color="C3", fontsize=9)
    fig.suptitle("Paper errata: printed vs corrected vs integrated (CVODES)", fontsize=13)
    fig.tight_layout()
    return fig


def write_errata(out: Path, model: YawModel | None, console: Any, command: str,
                 table: bool = True) -> tuple[list[Path], list[Path], list[str]]:
    """Evaluate the errata, print the table (if ``table``), write ``errata.csv``,
    ``errata.json`` and ``errata.png`` to ``out``.

    Returns
    -------
    figures, tables : list of Path
        The files written.
    failures : list of str
        One line per comparison whose corrected form disagrees with the integration, or one
        line saying that nothing was checked when no erratum applies to the vehicle.
    """
    return _outputs(Path(out), evaluate_errata(model), console, command, table)


def _outputs(out: Path, rows: list[ErratumRow], console: Any, command: str, table: bool
             ) -> tuple[list[Path], list[Path], list[str]]:
    from .report import write_csv, write_json

    if table:
        console.print(rich_table(rows))
    flat = [r.record() for r in rows]
    bad = [f"erratum {r.key} ({r.quantity}): corrected form disagrees with the integration"
           for r in rows if r.corrected_ok is False]
    if all(r.corrected_ok is None for r in rows):  # never a success that checked nothing
        bad.append("no erratum applies to this vehicle: nothing was checked")
    out.mkdir(parents=True, exist_ok=True)
    tables = [write_csv(out / "errata.csv", flat),
              write_json(out / "errata.json", {"command": command, "legend": LEGEND,
                                               "errata": flat, "failures": bad})]
    return [plot_errata(rows, out / "errata.png")], tables, bad


def errata_command(out: Path, model: YawModel | None, console: Any, command: str) -> list[str]:
    """``tot-bench errata``: :func:`write_errata` plus ``report.md`` (with the table in
    markdown); returns the failures (empty when every corrected form agrees)."""
    from rich.text import Text

    from .report import environment, write_report

    t0 = time.perf_counter()
    out = Path(out)
    rows = evaluate_errata(model)
    figs, tables, bad = _outputs(out, rows, console, command, True)
    write_report(out, title="tot-bench errata", env=environment(), command=command,
                 wall_s=time.perf_counter() - t0, summary=None, figures=figs, tables=tables,
                 failures=bad, extra=markdown_table(rows))
    console.print(Text(f"wrote {out}/errata.csv, errata.json, errata.png, report.md"))
    return bad
