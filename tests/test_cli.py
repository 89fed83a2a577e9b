"""tot-bench as a command-line tool: usage errors (one line, exit 2), text printed verbatim,
Ctrl-C (exit 130, finished cases kept, nothing false recorded, re-run resumes), the zero move,
label patterns, report wording and the matplotlib backend.

The numbers behind the checks are tested in tests/test_bench.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks import runner
from benchmarks.cli import main
from tot_closedform import load_vehicle, plan

# timing-sensitive (signals and deadlines): run alone, not beside another worker
pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

GOOD_TOML = """name = "ok"
[model]
a = -0.5
b = -1.0
alpha = 1.0
u_max = 1.0
u_min = -1.0
"""


def _jsonl_lines(path: Path) -> list[dict]:
    """Every line of a results file, each of which must be complete JSON."""
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def _usage_error(capsys, argv: list[str]) -> str:
    """Run ``main(argv)``; assert a usage error (exit 2, one line on stderr, no traceback);
    return that line."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("tot-bench") and ": error: " in lines[0], err
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------- usage errors
# Class: a numeric option that is negative, zero, NaN, infinite or not a number.
BAD_NUMBERS = [
    ("sweep", "--rmax-fraction", "-0.5"),
    ("sweep", "--rmax-fraction", "0"),  # once silently "no limit"
    ("sweep", "--rmax-fraction", "0.0"),
    ("sweep", "--rmax-fraction", "nan"),
    ("sweep", "--dpsi", "nan"),
    ("sweep", "--dpsi", "1,inf"),
    ("sweep", "--dpsi", ""),
    ("compare", "--max-cases", "0"),  # once "all cases"
    ("compare", "--max-cases", "-3"),
    ("compare", "--jobs", "0"),  # once accepted
    ("sweep", "--jobs", "-1"),
    ("compare", "--N", "0"),
    ("compare", "--N", "25,x"),
    ("compare", "--distances", "-1"),
    ("compare", "--distances", "nan"),
    ("compare", "--tol-multiphase", "0"),
    ("compare", "--tol-paper", "inf"),
    ("compare", "--tol-collocation", "-1"),
    ("speed", "--repeats", "0"),
    ("speed", "--intervals", "0"),
    ("plot", "--psi3", "nan"),
    ("plot", "--r0", "inf"),
    ("plot", "--rmax", "0"),
    ("plot", "--rmax", "-1"),
    ("plot", "--intervals", "0"),
    # beyond the library's supported range (issue 20, defect 3): refused before any work
    ("sweep", "--dpsi", "1e60"),  # was 36 failed checks, an empty summary and a warning
    ("sweep", "--dpsi", "30,-6e51"),  # |psi| <= 1e50 rad is 5.7e51 deg
    ("plot", "--psi3", "1e60"),
    ("plot", "--psi0", "-1e55"),
    ("plot", "--r0", "1e60"),
    ("plot", "--rmax", "1e-60"),  # below RATE_LIMIT_MIN = 1e-50 rad/s
    ("compare", "--N", "25,20000"),  # tot_numeric.INTERVALS_MAX = 1e4
    ("speed", "--intervals", "100000"),
    ("plot", "--intervals", "1e9"),
    ("compare", "--jobs", "100000"),
    ("speed", "--repeats", "1000000"),
    ("compare", "--tol-multiphase", "1"),  # a relative tolerance of 100 % cannot fail
    ("sweep", "--tol-paper", "5"),
    ("coupled", "--rudder-rates", "1e300"),  # the coupled solver fails beyond ~1e4 deg/s
    ("coupled", "--rudder-rates", "15,0.01"),
    ("autopilot", "--band", "500"),
]


@pytest.mark.parametrize("cmd, opt, value", BAD_NUMBERS)
def test_bad_number_is_usage_error(capsys, tmp_path, cmd, opt, value):
    line = _usage_error(capsys, [cmd, opt, value, "--out", str(tmp_path)])
    assert f"argument {opt}" in line


def test_unrecognised_and_abbreviated_options_are_usage_errors(capsys, tmp_path):
    # --rmax is plot's (rad/s); sweep's is --rmax-fraction: no silent abbreviation either way
    line = _usage_error(capsys, ["sweep", "--rmax", "0.5", "--out", str(tmp_path)])
    assert line.startswith("tot-bench sweep: error: unrecognized arguments: --rmax")
    _usage_error(capsys, ["plot", "--rmax-fraction", "0.5"])
    _usage_error(capsys, ["compare", "--dist", "1"])
    _usage_error(capsys, ["nonsense"])


# Class: a file option that is missing, a directory, unreadable, or malformed.
def _file_cases(tmp: Path) -> list[tuple[list[str], str]]:
    (tmp / "d.toml").mkdir()
    (tmp / "no_umax.toml").write_text("[model]\na = -0.5\nb = -1.0\nalpha = 1.0\n"
                                      "u_min = -1.0\n")
    (tmp / "model5.toml").write_text('name = "m"\nmodel = 5\n')
    (tmp / "syntax.toml").write_text("[model\n")
    (tmp / "positive_a.toml").write_text(GOOD_TOML.replace("a = -0.5", "a = 0.5"))
    (tmp / "afile").write_text("x")
    t = str(tmp)
    return [
        (["compare", "--vehicle", f"{t}/missing.toml"], "does not exist"),
        (["compare", "--vehicle", f"{t}/d.toml"], "is a directory"),
        (["plot", "--vehicle", f"{t}/no_umax.toml"], "no_umax.toml"),  # was a KeyError
        (["plot", "--vehicle", f"{t}/model5.toml"], "model5.toml"),  # was a TypeError
        (["speed", "--vehicle", f"{t}/syntax.toml"], "syntax.toml"),
        (["errata", "--vehicle", f"{t}/positive_a.toml"], "positive_a.toml"),
        (["plot", "--vehicle", "no_such_preset"], "neither a bundled preset"),
        (["compare", "--presets", "paper,nope"], "unknown preset"),
        (["compare", "--out", f"{t}/afile"], "not a directory"),
        (["compare", "--out", f"{t}/afile/sub"], "cannot create"),
        (["sweep", "--jsonl", t], "is a directory"),
        (["plot", "--name", "../up.png"], "without a folder"),
    ]


def test_bad_files_are_usage_errors(capsys, tmp_path):
    for argv, needle in _file_cases(tmp_path):
        line = _usage_error(capsys, argv)
        assert needle in line, (argv, line)


# Class (issue 20, defect 5): an output option that cannot be written. Checked before any
# work, the option named, and nothing created that was not asked for.
def _output_cases(t: Path) -> list[tuple[list[str], str]]:
    (t / "afile").write_text("x")
    return [
        (["sweep", "--jsonl", f"{t}/nonexistent/s.jsonl"], "argument --jsonl: cannot write"),
        (["sweep", "--jsonl", "/proc/x.jsonl"], "argument --jsonl: cannot write"),
        (["sweep", "--jsonl", f"{t}/s.csv"], "argument --jsonl"),
        (["sweep", "--jsonl", "/dev/null"], "argument --jsonl"),  # not a regular file
        (["compare", "--out", "/proc/newdir"], "argument --out: cannot create"),
        (["compare", "--out", "/proc"], "argument --out: cannot write into"),
        (["compare", "--out", f"{t}/afile/sub"], "argument --out: cannot create"),
        (["identify", "fit", f"{t}/afile", "--toml", f"{t}/no/such/v.toml"],
         "argument --toml: cannot write"),
        (["identify", "fit", f"{t}/afile", "--toml", "/proc/v.toml"], "argument --toml"),
        (["identify", "fit", f"{t}/afile", "--toml", f"{t}/v.txt"], "argument --toml"),
        (["plot", "--name", "sub/p.png"], "argument --name"),
        (["plot", "--name", "p.jpg"], "argument --name"),
    ]


def test_bad_output_options_are_usage_errors_that_create_nothing(capsys, tmp_path,
                                                                 monkeypatch):
    """``sweep --jsonl /nonexistent/s.jsonl`` created the folder /nonexistent, ``--jsonl
    /proc/x`` started the work and failed with a bare "[Errno 2]"; and every usage error
    created the default --out folder ./tot-bench-results."""
    monkeypatch.chdir(tmp_path)
    work = tmp_path / "w"
    work.mkdir()
    for argv, needle in _output_cases(work):
        before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
        line = _usage_error(capsys, argv)
        assert needle in line, (argv, line)
        assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before, argv
    assert not (tmp_path / "tot-bench-results").exists()
    assert not Path("/proc/newdir").exists()


def test_out_is_created_by_the_first_file_and_not_before(tmp_path, capsys):
    """A run's --out (and its parents) exist once it writes; an option checked late (here: no
    case matches the filters) leaves nothing behind."""
    out = tmp_path / "a" / "b"
    _usage_error(capsys, ["compare", "--presets", "paper", "--label", "nope", "--out",
                          str(out)])
    assert not (tmp_path / "a").exists()
    assert main(["errata", "--out", str(out)]) == 0
    assert (out / "errata.csv").exists()


def test_unreadable_vehicle_file_is_usage_error(capsys, tmp_path, monkeypatch):
    """A file the user may not read: one line, exit 2. Root may read a file without read
    permission, so the permission check of the option (os.access) is made to answer as it does
    for any other user: the same code path for every user, deterministic."""
    import benchmarks.commands.options as options

    f = tmp_path / "secret.toml"
    f.write_text(GOOD_TOML)
    f.chmod(0)
    real = os.access

    def access(path, mode, **kw):
        if Path(path) == f and mode & os.R_OK:
            return False
        return real(path, mode, **kw)

    monkeypatch.setattr(options.os, "access", access)
    assert "not readable" in _usage_error(capsys, ["plot", "--vehicle", str(f)])
    assert "not readable" in _usage_error(capsys, ["coupled", "--coupled-vehicle", str(f)])


def test_a_fifo_is_not_a_file_to_read(capsys, tmp_path):
    """A FIFO (or a device) exists and is readable, but reading it blocks: refused before
    anything opens it (a test that would hang without the check)."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for argv in (["plot", "--vehicle", str(fifo)], ["coupled", "--coupled-vehicle", str(fifo)],
                 ["identify", "fit", str(fifo)]):
        assert "is not a regular file" in _usage_error(capsys, argv), argv


# Class: a value that is fine alone but impossible in context (found after parsing).
def test_late_input_errors_are_usage_errors(capsys, tmp_path):
    out = str(tmp_path / "o")
    line = _usage_error(capsys, ["compare", "--presets", "none", "--out", out])  # was exit 1
    assert "--presets" in line
    line = _usage_error(capsys, ["plot", "--psi3", "0", "--out", out])  # was ZeroDivisionError
    assert "nothing to plot" in line
    line = _usage_error(capsys, ["compare", "--presets", "paper", "--label", "nope", "--out",
                                 out])
    assert "no case matches" in line
    line = _usage_error(capsys, ["plot", "--psi3", "60", "--r0", "300", "--out", out])
    assert line.startswith("tot-bench plot: error: --r0 300 deg/s: r0 = 5.23598")
    # beyond the supported range only in context (issue 20, defect 3): one line, no work
    line = _usage_error(capsys, ["sweep", "--presets", "paper", "--rmax-fraction", "1e-52",
                                 "--out", out])
    assert "--rmax-fraction" in line and "r_max = 1.28" in line and ">= 1e-50 rad/s" in line
    line = _usage_error(capsys, ["compare", "--presets", "paper", "--distances", "1e60",
                                 "--out", out])
    assert line.startswith("tot-bench compare: error: --distances: case 1e+60D+") and \
        "1e+50 rad" in line
    line = _usage_error(capsys, ["compare", "--N", "25", "--tol-collocation", "700", "--out",
                                 out])
    assert "--tol-collocation 700" in line and "C < 625" in line
    assert not Path(out).exists()  # a usage error creates nothing, not even --out


def test_invalid_ipopt_option_is_one_clean_line(capsys, tmp_path):
    line = _usage_error(capsys, ["compare", "--ipopt", "no_such_option=1", "--out",
                                 str(tmp_path)])
    assert "invalid Ipopt option 'no_such_option=1'" in line and "no_such_option" in line
    line = _usage_error(capsys, ["plot", "--ipopt", "tol=abc", "--out", str(tmp_path)])
    assert "tol=abc" in line
    _usage_error(capsys, ["sweep", "--ipopt", "max_iter", "--out", str(tmp_path)])


def test_valid_ipopt_option_reaches_the_solver(tmp_path):
    out = tmp_path / "ip"
    assert main(["compare", "--presets", "paper", "--label", "1.5D+", "--N", "25",
                 "--ipopt", "max_iter=2", "--no-figures", "--no-progress",
                 "--out", str(out)]) == 1  # 2 iterations: collocation cannot converge
    (row,) = _jsonl_lines(out / "compare.jsonl")
    assert row["coll25_status"] == "Maximum_Iterations_Exceeded"
    assert row["ipopt"] == [["max_iter", 2]] and "ipopt=max_iter=2" in row["key"]


# --------------------------------------------------------------------------- markup
def test_error_messages_are_printed_verbatim(capsys, tmp_path):
    # [u_min, u_max] was eaten by Rich markup
    line = _usage_error(capsys, ["plot", "--psi3", "60", "--r3", "300", "--out",
                                 str(tmp_path)])
    assert "no torque in [u_min, u_max] can reach or hold it" in line
    # a path with markup is shown as typed
    assert "[red]nope.toml" in _usage_error(capsys, ["plot", "--vehicle", "[red]nope.toml"])
    # and a closing tag no longer crashes (rich.errors.MarkupError)
    assert "x[/]y.toml" in _usage_error(capsys, ["plot", "--vehicle", "x[/]y.toml"])


def test_user_text_in_tables_and_messages_is_verbatim(capsys, tmp_path):
    d = tmp_path / "br[red]"
    d.mkdir()
    f = d / "v[x].toml"
    f.write_text(GOOD_TOML.replace('name = "ok"', 'name = "[bold]evil[/] :smile:"'))
    out = d / "o[/]ut"
    assert main(["compare", "--presets", "none", "--vehicle", str(f), "--label", "5D+",
                 "--N", "25", "--no-figures", "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[bold]evil[/] :smile:" in text  # the vehicle name in the table
    assert f"wrote {out}/report.md" in text  # the folder in the closing message


# --------------------------------------------------------------------------- zero move
def test_zero_move_is_exact_not_a_failure(capsys, tmp_path):
    """--distances 0: rest to rest T* = 0 and every method returns T = 0 (relative error 0, no
    failure); the moving cases at dpsi = 0 are real manoeuvres, checked against Ipopt."""
    out = tmp_path / "zero"
    assert main(["compare", "--presets", "paper", "--distances", "0", "--N", "25",
                 "--no-figures", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "results.json").read_text())
    rows = data["rows"]
    assert len(rows) == 8 and data["failures"] == []
    for r in rows:
        assert r["dpsi"] == 0.0 and r["failures"] == []
        if r["r0"] == 0.0 and r["r3"] == 0.0:
            assert r["T_plan"] == 0.0 and r["T_multiphase"] == 0.0 and r["T_coll25"] == 0.0
            assert r["rel_multiphase"] == 0.0 and r["rel_coll25"] == 0.0
            assert r["coll25_status"] == "Trivial_Zero_Move"  # a success, not "no converge"
        else:
            assert r["T_plan"] > 0.0
            assert abs(r["T_multiphase"] - r["T_plan"]) / r["T_plan"] <= 1e-8
    # the progress display counts cases, not "cases x vehicles"
    assert "compare: 8 cases on 1 vehicle(s)" in printed and " x 1 vehicles" not in printed


def test_rel_of_zero_move():
    assert runner._rel(0.0, 0.0) == 0.0
    assert runner._rel(1e-9, 0.0) == float("inf")  # any T > 0 fails a relative tolerance


# --------------------------------------------------------------------------- labels
def test_label_is_a_whole_label_pattern():
    from benchmarks.compare import select_cases

    models = {"paper": load_vehicle("paper")}
    labels = [c.label for c, _ in select_cases(models, label="5D+")]
    assert labels == ["5D+"]  # not 1.5D+ (the help's own example)
    labels = [c.label for c, _ in select_cases(models, label="5D+*")]
    assert labels == ["5D+", "5D+ r0r3", "5D+ lim", "5D+ lim r0r3"]
    labels = [c.label for c, _ in select_cases(models, label="*lim r0r3")]
    assert len(labels) == 6 and all(x.endswith(" lim r0r3") for x in labels)
    assert len(select_cases(models, max_cases=3)) == 3


# --------------------------------------------------------------------------- help
def test_every_option_has_help_and_its_default(capsys):
    from benchmarks.cli import _build

    _, modules = _build()
    for name, sub in _every_parser(modules):
        for a in sub._actions:
            if a.help == "==SUPPRESS==" or a.dest == "help" or a.nargs == "A...":
                continue
            assert a.help, (name, a.dest)
            h = sub.formatter_class(prog="x")._get_help_string(a)
            if a.nargs != 0 and a.default not in (None, [], ()):
                assert "(default: %(default)s)" in h, (name, a.dest)
    assert main(["sweep", "--help"]) == 0
    h = capsys.readouterr().out
    assert "(default: 15,30,60,120,240,480,-60,-240)" in h  # sweep --dpsi (deg)
    assert main(["speed", "--help"]) == 0
    assert "(default: 7)" in capsys.readouterr().out  # speed --repeats
    assert main(["compare", "--help"]) == 0
    h = capsys.readouterr().out
    assert "D is the heading change" in h and "Case labels read" in h
    assert "resumes by default" in h and "--fresh" in h


def _every_parser(modules):
    """(name, parser) of every subcommand and of every mode of one (identify fit, ...)."""
    out = []
    for name, (_, sub) in modules.items():
        out.append((name, sub))
        for a in sub._actions:
            if a.nargs == "A...":  # a subcommand's modes
                out += [(f"{name} {m}", p) for m, p in a.choices.items()]
    return out


def test_shared_options_have_one_meaning():
    """An option declared by several subcommands has the same type, help and default
    everywhere (one definition: the parents), with no exception: --N is a list wherever it is
    taken (plot and speed take one --intervals), --vehicle is declared once (issue 16)."""
    from benchmarks.cli import _build

    _, modules = _build()
    seen: dict[str, tuple] = {}
    for _, sub in _every_parser(modules):
        for a in sub._actions:
            for o in a.option_strings:
                sig = (a.type, a.help, a.default, a.nargs)
                if o in seen:
                    assert seen[o] == sig, o
                seen.setdefault(o, sig)
    assert "--vehicle-name" not in seen and "--resume" not in seen and "--inject" not in seen
    assert "--intervals" in seen and "--N" in seen


def test_help_states_one_angle_unit_convention(capsys):
    """Every command's --help states the convention (degrees on the command line), and every
    angle option's help says deg (issue 16)."""
    from benchmarks.cli import _build
    from benchmarks.commands.options import UNITS_TEXT

    _, modules = _build()
    for name, sub in _every_parser(modules):
        for a in sub._actions:
            h = (a.help or "").lower()
            if any(o in ("--dpsi", "--psi0", "--psi3", "--r0", "--r3", "--rmax", "--degrees",
                         "--band", "--noise-deg", "--rudder-rates") for o in a.option_strings):
                assert "deg" in h and "rad" not in h.replace("r_ref", ""), (name, h)
    assert main(["--help"]) == 0
    assert " ".join(UNITS_TEXT.split()[:8]) in " ".join(capsys.readouterr().out.split())
    for cmd in ("sweep", "plot", "coupled", "autopilot"):
        assert main([cmd, "--help"]) == 0
        assert "every angle given on the command line is in degrees" in " ".join(
            capsys.readouterr().out.split()), cmd


# --------------------------------------------------------------------------- reports
def test_report_states_only_what_was_checked(tmp_path):
    from benchmarks.report import write_report

    env = {"machine": {}}
    kw = dict(env=env, command="c", wall_s=12.5, summary=None, figures=[], tables=[])
    rep = write_report(tmp_path, title="t", failures=[], checks=[], **kw).read_text()
    assert "runs no pass/fail check" in rep and "passed" not in rep
    assert "Wall time of this run: 12.5 s" in rep
    rep = write_report(tmp_path, title="t", failures=[], checks=["A holds"], **kw).read_text()
    assert "- A holds" in rep and "Every check listed above passed." in rep
    rep = write_report(tmp_path, title="t", failures=["A broke"], checks=["A holds"],
                       **kw).read_text()
    assert "FAIL: A broke" in rep and "passed" not in rep


# --------------------------------------------------------------------------- backend
def test_backend_chosen_by_the_cli_only():
    code = ("import matplotlib; matplotlib.use('svg'); import benchmarks.plots; "
            "print(matplotlib.get_backend()); "
            "import subprocess, sys, os; "
            "env = {k: v for k, v in os.environ.items() if k != 'MPLBACKEND'}; "
            "c = 'from benchmarks.cli import _select_backend; _select_backend(); "
            "import matplotlib; print(matplotlib.get_backend())'; "
            "print(subprocess.run([sys.executable, '-c', c], env=env, capture_output=True, "
            "text=True).stdout.strip()); "
            "print(subprocess.run([sys.executable, '-c', c], env={**env, 'MPLBACKEND': 'svg'}, "
            "capture_output=True, text=True).stdout.strip())")
    out = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True,
                         check=True).stdout.lower().split()
    assert out == ["svg", "agg", "svg"]


# --------------------------------------------------------------------------- interrupts
class _Swallowing:
    """A solver that behaves like CasADi under Ctrl-C at its ``at``-th solve: SIGINT arrives
    during the solve, the KeyboardInterrupt is swallowed, a failed result comes back."""

    def __init__(self, inner, counter, at: int, how: str) -> None:
        self.inner, self.counter, self.at, self.how = inner, counter, at, how

    def solve(self, *a, **k):
        self.counter["n"] += 1
        if self.counter["n"] != self.at:
            return self.inner.solve(*a, **k)
        res = self.inner.solve(*a, **k)
        from dataclasses import replace

        if self.how == "flag":  # the signal arrives and is swallowed
            _swallow_sigint()
            return replace(res, success=False, status="NonIpopt_Exception_Thrown",
                           message="Ipopt did not converge: NonIpopt_Exception_Thrown")
        # no flag (the signal went to someone else): the status says it
        return replace(res, success=False, status="User_Requested_Stop",
                       message="Ipopt did not converge: User_Requested_Stop")


@pytest.mark.parametrize("how", ["flag", "status"])
def test_swallowed_interrupt_is_never_recorded(tmp_path, monkeypatch, capsys, how):
    real = runner.get_solver
    counter = {"n": 0}
    monkeypatch.setattr(runner, "get_solver",
                        lambda *a, **k: _Swallowing(real(*a, **k), counter, 3, how))
    out = tmp_path / how
    argv = ["compare", "--presets", "paper", "--direction", "pos", "--rates", "rest",
            "--distances", "0.4,1.5", "--N", "25", "--no-figures", "--no-progress",
            "--out", str(out)]
    assert main(argv) == 130  # 2 solves per case: the 3rd is the 2nd case's multiphase
    err = capsys.readouterr().err
    assert "1 finished case(s) are kept" in err and "re-run the same command" in err
    rows = _jsonl_lines(out / "compare.jsonl")
    assert len(rows) == 1 and rows[0]["multiphase_success"] and rows[0]["label"] == "0.4D+"
    assert not (out / "results.csv").exists()  # nothing is written after an interrupt
    monkeypatch.setattr(runner, "get_solver", real)
    assert main(argv) == 0  # re-run: resumes and completes
    data = json.loads((out / "results.json").read_text())
    assert data["cases_resumed"] == 1 and data["cases_solved"] == 3


def _swallow_sigint() -> None:
    """SIGINT arrives and its KeyboardInterrupt is swallowed, as CasADi does inside Ipopt.

    ``signal.raise_signal`` is synchronous: the Python handler runs before the next bytecode,
    so the KeyboardInterrupt is raised right here (no waiting for the signal to arrive)."""
    try:
        signal.raise_signal(signal.SIGINT)
        raise AssertionError("the SIGINT handler did not raise KeyboardInterrupt")
    except KeyboardInterrupt:
        pass


def test_swallowed_interrupt_is_delivered_again(tmp_path, monkeypatch, capsys):
    """Code that never checks the flag (here a stand-in for the speed run) is interrupted all
    the same: the interrupt is delivered again until someone handles it."""
    import benchmarks.speed

    state = {"finished": False}

    def long_run(*a, **k):
        _swallow_sigint()
        for _ in range(600):  # 30 s of work, unless the redelivered interrupt stops it
            time.sleep(0.05)
        state["finished"] = True
        return {"entries": [], "checks": {}}

    monkeypatch.setattr(benchmarks.speed, "run_speed", long_run)
    assert main(["speed", "--out", str(tmp_path)]) == 130
    assert not state["finished"]
    assert capsys.readouterr().err.strip().endswith("tot-bench speed: interrupted")
    assert not list(tmp_path.iterdir())  # nothing written


def test_error_after_an_interrupt_is_the_interrupt(tmp_path, monkeypatch, capsys):
    """After Ctrl-C, CasADi may report the interrupted work as an error (CVODES:
    CV_RHSFUNC_FAIL): exit 130, no traceback, nothing written."""
    import benchmarks.speed

    def failing_run(*a, **k):
        _swallow_sigint()
        raise RuntimeError('CVode returned "CV_RHSFUNC_FAIL"')

    monkeypatch.setattr(benchmarks.speed, "run_speed", failing_run)
    assert main(["speed", "--out", str(tmp_path)]) == 130
    assert "Traceback" not in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def _interrupt_after(argv: list[str], jsonl: Path, n: int) -> tuple[int, str]:
    """Run ``tot-bench argv`` in a subprocess that holds after its ``n``-th recorded line (the
    test hook ``TOT_BENCH_HOLD_AFTER``: it cannot end meanwhile, whatever the machine's
    speed), send it a real SIGINT once ``jsonl`` holds ``n`` lines; return its exit status and
    stderr. (Ctrl-C at every other moment: tests/test_interrupts.py.)"""
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.cli", *argv], cwd=ROOT,
                            env={**ENV, "TOT_BENCH_HOLD_AFTER": str(n)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        while proc.poll() is None and not (
                jsonl.exists() and sum(1 for x in jsonl.read_text().splitlines()
                                       if x.strip()) >= n):
            time.sleep(0.02)
        assert proc.poll() is None, f"the run ended before it held at {n} lines"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


def _check_kept_rows(rows: list[dict], m) -> None:
    """Every kept line is complete and correct: the recorded T* is plan()'s, Ipopt agrees,
    and no line records an interrupted solve."""
    for r in rows:
        T = plan(m, 0.0, r["dpsi"], r["r0"], r["r3"], r["r_max"]).duration
        assert r["T_plan"] == T
        assert r["multiphase_success"] is True
        assert abs(r["T_multiphase"] - T) / T <= 1e-8
        for k, v in r.items():
            if k.endswith("_status"):
                assert v in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), (k, v)
        assert "Interrupt" not in json.dumps(r)


def test_sigint_stops_compare_keeps_finished_cases_and_resumes(tmp_path):
    """A real `tot-bench compare` subprocess gets SIGINT after 2 finished cases: exit 130
    promptly, the kept lines are complete and correct, and the same command resumes."""
    out = tmp_path / "int"
    argv = ["compare", "--presets", "paper", "--direction", "pos", "--N", "400",
            "--no-figures", "--no-progress", "--out", str(out)]
    jl = out / "compare.jsonl"
    rc, err = _interrupt_after(argv, jl, 2)
    assert rc == 130, err
    assert "Traceback" not in err and "finished case(s) are kept" in err
    kept = _jsonl_lines(jl)  # every line parses: none was cut short
    assert len(kept) == 2  # held after its 2nd line: nothing more was solved
    _check_kept_rows(kept, load_vehicle("paper"))
    assert not (out / "results.csv").exists()
    # the same command resumes: only the missing cases are solved, the kept lines stay
    assert main(argv) == 0
    rows = _jsonl_lines(jl)
    assert len(rows) == 12 and rows[: len(kept)] == kept
    data = json.loads((out / "results.json").read_text())
    assert data["cases_resumed"] == len(kept) and data["cases_solved"] == 12 - len(kept)


def test_sigint_stops_a_pool_sweep(tmp_path):
    """The process-pool path: SIGINT to the parent after 2 finished cases; exit 130, the
    workers are stopped (they ignore SIGINT, so none returns an interrupted solve)."""
    out = tmp_path / "pool"
    argv = ["sweep", "--presets", "paper", "--dpsi", "30,60,120,180,240,300", "--rmax-fraction",
            "none,0.8", "--N", "400", "--jobs", "2", "--no-figures", "--no-progress",
            "--out", str(out)]
    jl = out / "sweep.jsonl"
    rc, err = _interrupt_after(argv, jl, 2)
    assert rc == 130, err
    assert "Traceback" not in err
    kept = _jsonl_lines(jl)
    assert 2 <= len(kept) < 12
    _check_kept_rows(kept, load_vehicle("paper"))


def test_sigint_stops_coupled_and_keeps_the_finished_rows(tmp_path):
    """A real `tot-bench coupled` subprocess gets SIGINT after 2 finished rows (4 more to
    solve): exit 130, every kept row complete and correct, nothing else written."""
    import math

    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    out = tmp_path / "c"
    argv = ["coupled", "--coupled-presets", "remus100_prestero", "--degrees",
            "10,20,30,45,60,90", "--rudder-rates", "none", "--no-figures", "--no-progress",
            "--out", str(out)]
    jl = out / "coupled" / "coupled.jsonl"
    rc, err = _interrupt_after(argv, jl, 2)
    assert rc == 130, err
    assert "Traceback" not in err and "finished row(s) are kept in" in err
    kept = _jsonl_lines(jl)
    assert len(kept) == 2
    veh = Vehicle.preset("remus100_prestero")
    for r in kept:
        ref = solve_min_time_turn(veh, math.radians(r["dpsi_deg"]))
        assert r["success"] and abs(r["T_star_s"] - ref.duration) <= 1e-8 * ref.duration
    assert sorted(p.name for p in jl.parent.iterdir()) == ["coupled.jsonl"]


def test_sigint_stops_autopilot_and_keeps_the_finished_simulations(tmp_path):
    """`tot-bench autopilot` on the paper's nine plants (144 simulations) gets SIGINT after 5:
    exit 130, the kept rows are complete and their T* is plan()'s, nothing else written."""
    import math

    from benchmarks.autopilot import Row
    from tot_control.scenarios import paper_model

    out = tmp_path / "a"
    argv = ["autopilot", "--coupled-presets", "none", "--no-truths", "--no-figures",
            "--no-progress", "--out", str(out)]
    jl = out / "autopilot" / "autopilot.jsonl"
    rc, err = _interrupt_after(argv, jl, 5)
    assert rc == 130, err
    assert "Traceback" not in err and "finished simulation(s) are kept in" in err
    kept = _jsonl_lines(jl)
    assert len(kept) == 5
    m = paper_model()
    for r in kept:
        assert set(Row.__dataclass_fields__) <= set(r)
        assert r["plant"] == "paper time-varying"  # the first plant: 16 simulations
        assert r["t_star_s"] == plan(m, 0.0, math.radians(r["turn_deg"])).duration
        assert r["arrival_s"] > 0.0
    assert sorted(p.name for p in jl.parent.iterdir()) == ["autopilot.jsonl"]


def test_sigint_stops_the_identify_study_and_keeps_the_finished_rows(tmp_path):
    """`tot-bench identify study` gets SIGINT after its 2 baseline rows and the first fit (5
    fits to go): exit 130, the kept rows correct, nothing else written."""
    import math

    from tot_numeric import solve_min_time_turn
    from tot_vehicle import Vehicle

    out = tmp_path / "i"
    argv = ["identify", "study", "--coupled-presets", "remus100_prestero", "--degrees",
            "45,90", "--no-figures", "--no-progress", "--out", str(out)]
    jl = out / "identify" / "identify_study.jsonl"
    rc, err = _interrupt_after(argv, jl, 3)
    assert rc == 130, err
    assert "Traceback" not in err and "finished study row(s) are kept in" in err
    kept = _jsonl_lines(jl)
    assert len(kept) == 3
    v = Vehicle.preset("remus100_prestero")
    for r in kept[:2]:  # the reductions: plan() on them over the coupled optimum
        m = v.reduce(r["excitation"].removeprefix("reduction: "), input="rudder")
        for deg in (45, 90):
            T = solve_min_time_turn(v, math.radians(deg)).duration
            ratio = plan(m, 0.0, math.radians(deg)).duration / T
            assert abs(r["ratios"][str(deg)] - ratio) <= 1e-8
    assert all(r["excitation"] == "zig-zag 10/10" for r in kept[2:3])
    assert sorted(p.name for p in jl.parent.iterdir()) == ["identify_study.jsonl"]


def test_console_prints_every_string_verbatim():
    """The command's console has markup and emoji codes off: whoever prints through it (the
    errata table too), brackets and colons survive."""
    from benchmarks.cli import _console

    c = _console()
    with c.capture() as cap:
        c.print("no torque in [u_min, u_max]; x[/]y.toml [red]nope :smile:")
    assert cap.get().strip() == "no torque in [u_min, u_max]; x[/]y.toml [red]nope :smile:"
