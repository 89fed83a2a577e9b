"""One timing helper, one statistic (issue 16): tot_closedform.timing.time_call, the median,
used by every speed figure of the suite."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tot_closedform import timing
from tot_closedform.errors import InvalidParameterError

ROOT = Path(__file__).resolve().parents[1]


class _Clock:
    """A clock that advances by the next of ``steps`` at each call after a start."""

    def __init__(self, durations: list[float]) -> None:
        self.t, self.durations, self.started = 0.0, list(durations), False

    def __call__(self) -> float:
        if self.started:
            self.t += self.durations.pop(0)
        self.started = not self.started
        return self.t


def test_time_call_is_the_median_per_call(monkeypatch):
    walls = [5.0, 1.0, 100.0, 2.0, 3.0]  # one disturbed sample (100): the median ignores it
    monkeypatch.setattr(timing.time, "perf_counter", _Clock([w * 10 for w in walls]))
    monkeypatch.setattr(timing.time, "process_time", _Clock([w for w in walls]))
    calls = {"n": 0, "before": 0, "after": []}

    def fn():
        calls["n"] += 1
        return calls["n"]

    tm = timing.time_call(fn, repeats=5, number=10, before=lambda: calls.__setitem__(
        "before", calls["before"] + 1), after=calls["after"].append, keep=True)
    assert tm.wall_s == 3.0 and tm.cpu_s == 0.3  # medians per call (10 calls per sample)
    assert tm.samples == (5.0, 1.0, 100.0, 2.0, 3.0) and tm.repeats == 5 and tm.number == 10
    assert calls["n"] == 50 and calls["before"] == 5
    assert calls["after"] == [10, 20, 30, 40, 50] and tm.results == (10, 20, 30, 40, 50)


@pytest.mark.parametrize("kw", [{"repeats": 0}, {"number": 0}, {"repeats": "5"},
                                {"number": 1.5}])
def test_time_call_refuses_bad_counts(kw):
    with pytest.raises(InvalidParameterError):
        timing.time_call(lambda: None, **kw)


def test_every_speed_figure_goes_through_the_one_helper():
    """No module times with timeit, takes the minimum of samples or a mean of timings: the
    five helpers of before (speed.per_call's best-of, runner's median of timeit.repeat,
    coupled's timed(), identify's inline loop, tot_numeric.bench's timeit) are one."""
    bad = re.compile(r"\btimeit\b|\bprocess_time\b|min\(walls\)|min_wall|stages_mean")
    offenders = []
    for pkg in ("benchmarks", "tot_closedform", "tot_numeric", "tot_vehicle", "tot_identify",
                "tot_control"):
        for f in (ROOT / pkg).rglob("*.py"):
            if f.name == "timing.py" and f.parent.name == "tot_closedform":
                continue
            for i, line in enumerate(f.read_text().splitlines(), 1):
                if bad.search(line.split("#")[0]):
                    offenders.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)
    users = [f for f in ("benchmarks/speed.py", "benchmarks/runner.py", "benchmarks/coupled.py",
                         "benchmarks/identify.py", "tot_numeric/bench.py")
             if "time_call" not in (ROOT / f).read_text()]
    assert not users, users


# --------------------------------------------------------------------------- README figures
def test_readme_figures_states_every_figure_with_the_machine(tmp_path, monkeypatch):
    """``python -m benchmarks.readme_figures`` (issue 20, defect 12): each figure with its
    unit and how it was measured, the machine, its load before and after, the versions."""
    import json

    import benchmarks.readme_figures as rf

    fig = rf._figure
    monkeypatch.setattr(rf, "_suite", lambda: [fig("default_suite_wall_s", 44.5, "s",
                                                    "the default suite's wall time", "x")])
    monkeypatch.setattr(rf, "_speed", lambda quick: [fig("plan_many_us", 0.87, "us",
                                                          "plan_many()", "y")])
    monkeypatch.setattr(rf, "_coupled", lambda: [])
    monkeypatch.setattr(rf, "_test_count", lambda: [fig("tests", 1000, "tests", "n", "z")])
    monkeypatch.setattr(rf.os, "getloadavg", lambda: (3.5, 3.0, 2.5))
    assert rf.main(["--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "readme_figures.json").read_text())
    assert [f["key"] for f in data["figures"]] == ["default_suite_wall_s", "plan_many_us",
                                                   "tests"]
    md = (tmp_path / "readme_figures.md").read_text()
    assert "| the default suite's wall time | 44.5 | s | x |" in md
    mach = data["machine"]["machine"]
    assert f"{mach['cpu_count']} CPUs" in md and "load average 3.50, 3.00, 2.50 before" in md
    assert "CasADi" in md and data["machine"]["date"] in md
    if (mach["cpu_count"] or 1) < 7:
        assert "a shared machine" in md


def test_readme_figures_finds_every_speed_figure():
    """Each speed figure the script reads is an entry benchmarks.speed produces (a renamed
    entry would silently drop a README figure); measured small, in its units."""
    import benchmarks.readme_figures as rf

    figs = rf._speed(True, n_at=1000, batch=1000)
    assert sorted(f["key"] for f in figs) == sorted(k for k, _ in rf.SPEED_FIGURES.values())
    for f in figs:
        assert f["value"] > 0 and f["unit"] in ("us", "ns", "ms"), f
