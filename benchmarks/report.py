"""Output files: versions of the software and the machine, CSV and JSON tables, report.md."""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from . import interrupt
from .engine import _clean

__all__ = ["environment", "ipopt_version", "write_csv", "write_json", "write_report",
           "summarize", "method_names", "text_table", "markdown_table", "SuitePart"]


@lru_cache(maxsize=1)
def ipopt_version() -> str:
    """Ipopt's version as CasADi's Ipopt plugin prints it (``"3.14.19"``), or ``"unknown"``.

    CasADi does not expose it as an attribute: a one-variable NLP is solved in a subprocess and
    the banner ``This is Ipopt version X`` is read."""
    code = ("import casadi; x = casadi.SX.sym('x'); "
            "casadi.nlpsol('s', 'ipopt', {'x': x, 'f': x**2})(x0=1)")
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=60).stdout
    except Exception:  # pragma: no cover
        return "unknown"
    for line in out.splitlines():
        if "Ipopt version" in line:
            return line.split("Ipopt version", 1)[1].strip().split(",")[0].strip()
    return "unknown"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict[str, Any]:
    """Versions (Python, numpy, CasADi, Ipopt, matplotlib, rich, ruckig, dask) and the machine."""
    import numpy

    env: dict[str, Any] = {
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "numpy": numpy.__version__,
    }
    try:
        import casadi

        env["casadi"] = casadi.__version__
    except ImportError:  # pragma: no cover
        env["casadi"] = None
    env["ipopt"] = ipopt_version()
    from importlib.metadata import PackageNotFoundError, version

    for mod in ("matplotlib", "rich", "ruckig", "dask", "distributed", "scipy"):
        try:
            env[mod] = version(mod)
        except PackageNotFoundError:
            env[mod] = None
    try:
        from importlib.metadata import version

        env["tot"] = version("tot")
    except Exception:  # pragma: no cover
        env["tot"] = None
    env["machine"] = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "node": platform.node(),
    }
    return env


def method_names(rows: list[dict[str, Any]]) -> list[str]:
    """Methods present in the rows, in display order."""
    names = []
    for m in ("paper", "multiphase"):
        if any(f"T_{m}" in r for r in rows):
            names.append(m)
    ns = sorted({int(k[len("T_coll"):]) for r in rows for k in r
                 if k.startswith("T_coll") and k[len("T_coll"):].isdigit()})
    names += [f"coll{n}" for n in ns]
    return names


def _finite(xs: list[float]) -> list[float]:
    return [x for x in xs if isinstance(x, int | float) and math.isfinite(x)]


def _median(xs: list[float]) -> float:
    xs = sorted(_finite(xs))
    if not xs:
        return math.nan
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per method: cases, max and median |relative error| against ``plan()``, median compute
    time (s), failed checks. The paper is split into its own equations (long moves) and the
    short moves it hands to tot_numeric."""
    out = []
    tp = _finite([r.get("plan_time_s", math.nan) for r in rows])
    out.append({"method": "plan", "cases": len(tp), "max_abs_rel": 0.0, "median_abs_rel": 0.0,
                "median_time_s": _median(tp), "failures": 0})
    for m in method_names(rows):
        groups: list[tuple[str, list[dict[str, Any]]]]
        if m == "paper":
            eq = [r for r in rows if str(r.get("paper_source", "")).startswith("paper")]
            nu = [r for r in rows if str(r.get("paper_source", "")).startswith("numeric")]
            groups = [("paper eq. 23-33 (long)", eq), ("paper -> numeric (short)", nu)]
        else:
            groups = [(m, [r for r in rows if f"T_{m}" in r])]
        for name, rs in groups:
            if not rs:
                continue
            rel = _finite([abs(r.get(f"rel_{m}", math.nan)) for r in rs])
            if m == "paper":
                tkey = "paper_time_s" if name.startswith("paper eq") else "multiphase_solve_s"
            else:
                tkey = f"{m}_solve_s"
            key = "paper" if m == "paper" else ("multiphase" if m == "multiphase" else
                                                f"collocation N={m[4:]}")
            nfail = sum(1 for r in rs for f in r.get("failures", [])
                        if f.startswith(key) or (m == "paper" and f.startswith("paper")))
            out.append({"method": name, "cases": len(rs),
                        "max_abs_rel": max(rel) if rel else math.nan,
                        "median_abs_rel": _median(rel),
                        "median_time_s": _median([r.get(tkey, math.nan) for r in rs]),
                        "failures": nfail})
    return out


def env_columns(env: dict[str, Any]) -> dict[str, Any]:
    """The versions as flat CSV columns (``env_python``, ..., ``env_cpu``)."""
    m = env.get("machine", {})
    return {"env_python": env.get("python"), "env_numpy": env.get("numpy"),
            "env_casadi": env.get("casadi"), "env_ipopt": env.get("ipopt"),
            "env_platform": m.get("platform"), "env_cpu": m.get("cpu"),
            "env_cpu_count": m.get("cpu_count")}


def write_csv(path: Path, rows: list[dict[str, Any]], env: dict[str, Any] | None = None
              ) -> Path:
    """One row per case; columns: the union of the rows' keys (case first, then methods; a
    list or mapping as JSON in its cell); with ``env``, the versions of :func:`env_columns`
    are appended to every row. Nothing is written after an interrupt
    (:func:`benchmarks.interrupt.checkpoint`)."""
    interrupt.checkpoint()
    if env is not None:
        extra = env_columns(env)
        rows = [{**r, **extra} for r in rows]
    first = ["vehicle", "label", "move", "dpsi", "r0", "r3", "r_max", "T_plan", "plan_time_s"]
    cols: list[str] = [c for c in first if any(c in r for r in rows)]
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            rr = dict(r)
            if isinstance(rr.get("failures"), list):
                rr["failures"] = "; ".join(rr["failures"])
            for k, v in rr.items():  # a list or mapping in one cell: as JSON
                if isinstance(v, list | tuple | dict):
                    rr[k] = json.dumps(_clean(v))
            w.writerow({k: ("" if rr.get(k) is None else rr.get(k)) for k in cols})
    return path


def write_json(path: Path, payload: dict[str, Any]) -> Path:
    """``payload`` as indented JSON (NaN as null, infinities as strings); nothing is written
    after an interrupt."""
    interrupt.checkpoint()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(payload), indent=1, sort_keys=False, default=str) + "\n",
                    encoding="utf-8")
    return path


def _fmt(x: Any, spec: str = ".3g") -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else format(x, spec)
    return str(x)


def write_report(out: Path, *, title: str, env: dict[str, Any], command: str,
                 wall_s: float, summary: list[dict[str, Any]] | None,
                 figures: list[Path], tables: list[Path], failures: list[str],
                 speed: list[dict[str, Any]] | None = None,
                 extra: list[str] | None = None, checks: list[str] | None = None) -> Path:
    """``report.md``: what ran, on what, the summary, links to the figures and tables.

    ``checks`` lists, in words, the pass/fail checks the command ran (``[]``: it ran none, and
    the report says so); ``failures`` the ones that failed. With ``checks=None`` the report
    only says whether a check failed. ``wall_s`` is this run's wall time (s). Nothing is
    written after an interrupt."""
    interrupt.checkpoint()
    L = [f"# {title}", "", f"Command: `{command}`  ", f"Wall time of this run: {wall_s:.1f} s",
         ""]
    L += ["## Environment", "", "| item | version |", "|---|---|"]
    for k in ("python", "numpy", "casadi", "ipopt", "matplotlib", "rich", "ruckig", "dask",
              "tot"):
        L.append(f"| {k} | {env.get(k)} |")
    mach = env.get("machine", {})
    L.append(f"| machine | {mach.get('cpu')}, {mach.get('cpu_count')} CPUs, "
             f"{mach.get('platform')} |")
    L.append("")
    if summary:
        L += ["## Accuracy and compute time (relative arrival-time error against `plan()`)",
              "", "| method | cases | max abs rel err | median abs rel err | median time (s) "
              "| failed checks |", "|---|---:|---:|---:|---:|---:|"]
        for s in summary:
            L.append(f"| {s['method']} | {s['cases']} | {_fmt(s['max_abs_rel'])} | "
                     f"{_fmt(s['median_abs_rel'])} | {_fmt(s['median_time_s'])} | "
                     f"{s['failures']} |")
        L.append("")
    if speed:
        L += ["## Speed (medians; ratio to closed-form scalar `plan()`)", "",
              "| what | median per call (s) | ratio to plan() | note |", "|---|---:|---:|---|"]
        for s in speed:
            L.append(f"| {s['name']} | {_fmt(s['median_s'])} | {_fmt(s.get('ratio'))} | "
                     f"{s.get('note', '')} |")
        L.append("")
    L += ["## Checks", ""]
    if checks:
        L += ["Checked (a check that does not hold fails the exit status):", ""]
        L += [f"- {c}" for c in checks] + [""]
    elif checks is not None:
        L += ["This command runs no pass/fail check: its numbers are measurements.", ""]
    if failures:
        L += [f"- FAIL: {f}" for f in failures]
    elif checks:
        L.append("Every check listed above passed.")
    elif checks is None:
        L.append("No check failed.")
    L.append("")
    if extra:
        L += extra + [""]
    if tables:
        rel = [os.path.relpath(p, out) for p in tables]
        L += ["## Tables", ""] + [f"- [{r}]({r})" for r in rel] + [""]
    if figures:
        L += ["## Figures", ""]
        for p in figures:
            L += [f"### {p.stem}", "", f"![{p.stem}]({os.path.relpath(p, out)})", ""]
    path = out / "report.md"
    path.write_text("\n".join(L), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- tables
def _cells(row: Sequence[Any]) -> list[Any]:
    from rich.text import Text

    return [c if isinstance(c, Text) else Text(str(c)) for c in row]


def text_table(title: str, columns: Sequence[str | tuple[str, str]],
               rows: Iterable[Sequence[Any]], *, caption: str | None = None) -> Any:
    """A Rich table whose every cell is plain text (user text printed verbatim: never
    markup). ``columns``: names (left-justified) or ``(name, "right")``; a cell is a value
    (shown by ``str``) or a ``rich.text.Text`` (to style it)."""
    from rich.table import Table
    from rich.text import Text

    t = Table(title=Text(title), header_style="bold",
              caption=None if caption is None else Text(caption))
    for c in columns:
        name, just = (c, "left") if isinstance(c, str) else c
        t.add_column(Text(name), justify=just)  # type: ignore[arg-type]
    for r in rows:
        t.add_row(*_cells(r))
    return t


def plain_table_lines(table: Any) -> list[str]:
    """A Rich table as plain text lines: the title, the header, one line per row, the columns
    aligned with two spaces between them (right-justified columns to the right), the caption;
    no box drawing and no wrapping (the console of a command whose output is not a terminal:
    a pipe or a file, read by a program or in an editor)."""

    def text(x: Any) -> str:
        s = x.plain if hasattr(x, "plain") else ("" if x is None else str(x))
        return " ".join(s.split())

    cols = list(table.columns)
    grid = [[text(c.header) for c in cols]]
    body = [list(map(text, c.cells)) for c in cols]
    n = max((len(b) for b in body), default=0)
    grid += [[b[i] if i < len(b) else "" for b in body] for i in range(n)]
    widths = [max(len(r[j]) for r in grid) for j in range(len(cols))]
    out = [text(table.title)] if table.title else []
    for k, r in enumerate(grid):
        cells = [v.rjust(w) if c.justify == "right" else v.ljust(w)
                 for v, w, c in zip(r, widths, cols, strict=True)]
        out.append("  ".join(cells).rstrip())
        if k == 0:
            out.append("  ".join("-" * w for w in widths))
    if table.caption:
        out.append(text(table.caption))
    return out


def plain_console(**kw: Any) -> Any:
    """A Rich console for output that is not a terminal: no wrapping (``soft_wrap``) and every
    table printed as :func:`plain_table_lines` (a table 200 columns wide, cut to the width of
    a pipe, helped nobody)."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    class PlainConsole(Console):
        def print(self, *objects: Any, **kwargs: Any) -> None:  # noqa: D102 - Console API
            plain = [Text("\n".join(plain_table_lines(o))) if isinstance(o, Table) else o
                     for o in objects]
            super().print(*plain, **kwargs)

    return PlainConsole(soft_wrap=True, **kw)


def markdown_table(columns: Sequence[str | tuple[str, str]],
                   rows: Iterable[Sequence[Any]]) -> list[str]:
    """The same table as Markdown lines (for ``report.md``), ``|`` escaped in cells."""
    def cell(x: Any) -> str:
        return str(x).replace("|", "\\|").replace("\n", " ")

    names = [c if isinstance(c, str) else c[0] for c in columns]
    rule = ["---:" if not isinstance(c, str) and c[1] == "right" else "---" for c in columns]
    out = ["| " + " | ".join(cell(n) for n in names) + " |", "|" + "|".join(rule) + "|"]
    out += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return out


@dataclass(frozen=True)
class SuitePart:
    """What one command, or one part of a command or of the default suite, checked and wrote.

    Attributes
    ----------
    name : str
        What ran (``"coupled"``, ``"autopilot"``, ``"identify study"``).
    checks : tuple of str
        The pass/fail checks it ran, in words.
    failures : tuple of str
        The checks that failed (the exit status is 1 when there is one).
    tables, figures : tuple of Path
        The files it wrote.
    report : Path or None
        Its own ``report.md``, if it wrote one.
    summary : tuple of str
        Markdown lines for a ``report.md`` that includes it (its main table).
    wall_s : float
        Its wall time (s).
    """

    name: str
    checks: tuple[str, ...] = ()
    failures: tuple[str, ...] = ()
    tables: tuple[Path, ...] = ()
    figures: tuple[Path, ...] = ()
    report: Path | None = None
    summary: tuple[str, ...] = ()
    wall_s: float = 0.0
