"""Figures and console tables (issue 20, defect 11): no legend entry hidden under another
curve, no panel that clips its data without saying so, one unit notation, legible fonts, and
tables that fit the terminal or are plain text when the output is not a terminal."""

from __future__ import annotations

import io
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _texts(fig):
    for t in fig.findobj(lambda o: hasattr(o, "get_fontsize") and hasattr(o, "get_text")):
        if t.get_text().strip() and t.get_visible():
            yield t


# --------------------------------------------------------------------------- units notation
def test_one_unit_notation_in_every_figure_label():
    """Units in parentheses, "t (s)", everywhere: "[deg]" was in the identification figures
    and "(deg)" in the others."""
    label = re.compile(r"set_[xy]label\(|set_title\(|_measured_and_fitted\(|input_label")
    bracket = re.compile(r"\[(s|deg|deg/s|rad|rad/s|m|m/s|N m|model units|-)\]")
    bad = []
    for pkg in ("benchmarks", "tot_control", "tot_identify", "tot_vehicle", "tot_numeric"):
        for f in (ROOT / pkg).rglob("*.py"):
            lines = f.read_text().splitlines()
            for i, line in enumerate(lines):
                near = " ".join(lines[max(0, i - 2): i + 1])
                if bracket.search(line) and label.search(near) and '"' in line:
                    bad.append(f"{f.relative_to(ROOT)}:{i + 1}: {line.strip()}")
    assert not bad, "\n".join(bad)


# --------------------------------------------------------------------------- autopilot figure
def _trace(psi, u):
    t = np.linspace(0.0, 10.0, psi.size)
    return SimpleNamespace(t=t, psi=psi, u=u, target=1.0)


def test_a_trace_under_another_says_so_in_the_legend():
    """"SMC plan" lay exactly under "ST-SMC plan", both in the legend, one invisible."""
    from benchmarks.autopilot import trace_labels

    a = _trace(np.linspace(0, 1, 50), np.ones(50))
    b = _trace(np.linspace(0, 1, 50), np.ones(50))
    c = _trace(np.linspace(0, 1, 50) ** 2, np.ones(50))
    labels = trace_labels({"SMC plan": a, "ST-SMC plan": b, "SMC step": c})
    assert labels == {"SMC plan": "SMC plan", "ST-SMC plan": "ST-SMC plan (on SMC plan's line)",
                      "SMC step": "SMC step"}


def test_autopilot_figure_shows_every_curve_whole_and_distinguishable(tmp_path,
                                                                      saved_figures):
    """The heading panel was clipped to -8..4 deg (a 90 deg turn starts at -90); equal
    markers hid one controller's points under another's."""
    from benchmarks.cli import main

    figs = saved_figures
    assert main(["autopilot", "--quick", "--coupled-presets", "none", "--degrees", "90",
                 "--no-progress", "--out", str(tmp_path)]) == 0
    assert len(figs) == 3  # one figure per plant: the time-varying one and two corners
    fig = figs[0]
    heading = fig.axes[0]
    lo, hi = heading.get_ylim()
    for line in heading.get_lines():
        y = np.asarray(line.get_ydata(), float)
        y = y[np.isfinite(y)]
        if y.size:  # every curve within the panel: nothing clipped
            assert lo <= y.min() and y.max() <= hi, (line.get_label(), y.min(), y.max())
    assert lo < -80.0  # the whole turn is shown; the zoom is an inset of its own
    styles = {(ln.get_color(), str(ln.get_linestyle()), ln.get_marker(), ln.get_markersize())
              for ax in fig.axes for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    per_ax = [[(ln.get_color(), str(ln.get_linestyle()), ln.get_marker())
               for ln in ax.get_lines() if not ln.get_label().startswith("_")]
              for ax in fig.axes]
    for entries in per_ax:  # within a panel, no two legend entries look alike
        assert len(entries) == len(set(entries)), entries
    assert styles
    for t in _texts(fig):
        assert t.get_fontsize() >= 7.5, (t.get_text(), t.get_fontsize())


def test_errata_figure_fonts_are_legible():
    """The errata figure's labels were 8 pt, ticks 7, legends 6 on 4 x 3 inch panels."""
    from benchmarks.errata import errata_figure, evaluate_errata

    fig = errata_figure(evaluate_errata())
    sizes = [t.get_fontsize() for t in _texts(fig)]
    assert min(sizes) >= 8.0, sorted(sizes)[:5]
    w, h = fig.get_size_inches()
    n = sum(ax.get_visible() and ax.axison for ax in fig.axes)
    assert w * h / n >= 15.0  # square inches per panel


# --------------------------------------------------------------------------- console tables
ROWS = [("a-vehicle-with-a-long-name", "1.234567", "x" * 70), ("b", "22.5", "short note")]
COLS = ("vehicle", ("T* s", "right"), "note")


def test_tables_are_plain_text_when_the_output_is_not_a_terminal():
    """Piped, tables were 200 columns of box drawing; now one aligned line per row."""
    from benchmarks.report import plain_console, text_table

    buf = io.StringIO()
    c = plain_console(file=buf, markup=False, emoji=False, highlight=False)
    c.print(text_table("Arrival [times]", COLS, ROWS))
    lines = buf.getvalue().splitlines()
    assert lines[0] == "Arrival [times]"
    assert not any(ch in buf.getvalue() for ch in "┏┃━│└┡╇")
    assert lines[1].split() == ["vehicle", "T*", "s", "note"]
    assert lines[3].startswith("a-vehicle-with-a-long-name  1.234567  " + "x" * 70)
    assert lines[4].split() == ["b", "22.5", "short", "note"]
    assert lines[3].index("1.234567") + len("1.234567") == lines[4].index("22.5") + 4  # right


def test_tables_fit_the_terminal():
    from rich.console import Console

    from benchmarks.report import text_table

    buf = io.StringIO()
    c = Console(file=buf, force_terminal=True, width=72, markup=False, emoji=False,
                highlight=False, color_system=None)
    c.print(text_table("Arrival times", COLS, ROWS))
    assert max(len(x) for x in buf.getvalue().splitlines()) <= 72


def test_the_command_console_is_plain_when_piped(monkeypatch):
    import sys

    from benchmarks.cli import _console

    monkeypatch.setattr(sys.stdout, "isatty", lambda: False, raising=False)
    assert type(_console()).__name__ == "PlainConsole"
