"""Ctrl-C at any moment of every long command: exit status 130 within 2 s of the signal, one
line on stderr, none of CasADi's or Ipopt's own output (issue 20, defects 1 and 2).

Each long command runs in a subprocess (the command line itself, so with the deadline of
``benchmarks.interrupt``) with the test hook ``TOT_BENCH_SIGINT_AFTER=SECONDS``: the process
sends itself a real SIGINT that many seconds after it started, wherever its main thread is
(importing, building an NLP, inside Ipopt or CVODES, writing a figure, appending a line), or as
its work ends when it would end first; the hook writes the signal's wall-clock time to
``TOT_BENCH_SIGINT_STAMP``. Nothing here sleeps and hopes: whatever the moment, the run is
interrupted, and the assertions hold for every moment. The moments are stratified over the
command's duration, from a seeded generator (reproducible); ``TOT_TEST_INTERRUPT_SAMPLES``
(default 2) sets how many per command.
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# timing-sensitive (signals and deadlines): run alone, not beside another worker
pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = int(os.environ.get("TOT_TEST_INTERRUPT_SAMPLES", "2"))
#: Output that must never reach the user after Ctrl-C (CasADi's and Ipopt's reports, Python's).
NOISE = re.compile(r"CasADi - |Input \d+ \(|Function \w+ \(0x|psetup failed|KeyboardInterrupt|"
                   r"Traceback|Warning:|Error in Function|This is Ipopt|EXIT: |leaked")

#: command -> (arguments, rough duration in s on the 2-core machine: the moments span it)
LONG_COMMANDS = {
    "coupled": (["coupled", "--coupled-presets", "npsauv_healey", "--degrees", "45,90",
                 "--rudder-rates", "15", "--rudder-rate-degrees", "90", "--figure-degrees",
                 "90"], 8.0),
    "sweep": (["sweep", "--presets", "paper", "--dpsi", "30,60,120", "--rmax-fraction",
               "none,0.8", "--N", "25,50", "--jobs", "2"], 4.0),
    "identify study": (["identify", "study", "--coupled-presets", "remus100_prestero",
                          "--degrees", "90"], 16.0),
    "compare": (["compare", "--presets", "paper", "--direction", "pos", "--N", "25"], 4.0),
    "autopilot": (["autopilot", "--quick", "--degrees", "90"], 7.0),
}


def _moments(name: str, duration: float) -> list[float]:
    """``SAMPLES`` moments (s) stratified over ``[0, duration]``, reproducibly random."""
    rng = random.Random(f"interrupt {name}")
    k = max(1, SAMPLES)
    return [round(duration * (i + rng.random()) / k, 3) for i in range(k)]


def _interrupted_run(argv: list[str], after: float, tmp_path: Path) -> tuple[int, float, str,
                                                                              str]:
    """Run ``tot-bench argv`` with the SIGINT hook at ``after`` s; return its exit status, the
    seconds from the signal to its exit, stdout and stderr."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    stamp = tmp_path / "sigint.stamp"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TOT_BENCH_SIGINT_AFTER": repr(after),
           "TOT_BENCH_SIGINT_STAMP": str(stamp)}
    env.pop("MPLBACKEND", None)
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.cli", *argv, "--no-progress",
                             "--out", str(tmp_path / "out")], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=after + 300)
    finally:
        if proc.poll() is None:  # pragma: no cover - a hang: the assertion below says it
            proc.kill()
            proc.communicate()
    ended = time.time()
    assert stamp.exists(), f"the hook never fired (status {proc.returncode}): {err[-500:]}"
    return proc.returncode, ended - float(stamp.read_text()), out, err


@pytest.mark.parametrize("name", list(LONG_COMMANDS))
def test_ctrl_c_at_any_moment_ends_the_command_in_one_line(name, tmp_path):
    argv, duration = LONG_COMMANDS[name]
    prog = " ".join(["tot-bench", *argv[:2 if argv[0] == "identify" else 1]])  # with its mode
    for k, after in enumerate(_moments(name, duration)):
        rc, latency, out, err = _interrupted_run(argv, after, tmp_path / str(k))
        where = f"{name}, SIGINT at {after} s"
        assert rc == 130, f"{where}: exit status {rc}; stderr: {err[-2000:]}"
        assert latency <= 2.0, f"{where}: ended {latency:.2f} s after the signal"
        lines = err.splitlines()
        assert len(lines) == 1, f"{where}: {len(lines)} lines on stderr:\n{err[:3000]}"
        assert lines[0].startswith((prog + ": interrupted", "tot-bench: interrupted")), lines
        noise = [x for x in out.splitlines() if NOISE.search(x)]
        assert not noise, f"{where}: on stdout after Ctrl-C: {noise[:5]}"
        jsonl = [p for p in (tmp_path / str(k) / "out").rglob("*.jsonl")]
        for p in jsonl:  # every kept line is complete JSON (appends are atomic to Ctrl-C)
            for line in p.read_text().splitlines():
                if line.strip():
                    json.loads(line)


def test_second_ctrl_c_during_the_cleanup_changes_nothing(tmp_path):
    """A second SIGINT right after the first (the user pressing twice; once it blocked for
    good in the redelivery lock): still exit 130, one line, within 2 s."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TOT_BENCH_HOLD_AFTER": "1"}
    jl = tmp_path / "compare.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.cli", "compare", "--presets",
                             "paper", "--direction", "pos", "--N", "25", "--no-progress",
                             "--no-figures", "--out", str(tmp_path)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while proc.poll() is None and not (jl.exists() and jl.read_text().strip()):
            time.sleep(0.02)  # the run holds after its first line: it cannot end meanwhile
        proc.send_signal(signal.SIGINT)
        t0 = time.time()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        latency = time.time() - t0
    finally:
        if proc.poll() is None:  # pragma: no cover
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert latency <= 2.0
    assert err.splitlines() == [f"tot-bench compare: interrupted: 1 finished case(s) are kept "
                                f"in {jl}; re-run the same command to resume (--fresh starts "
                                "over)"]


def test_a_malformed_test_hook_is_a_usage_error(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TOT_BENCH_SIGINT_AFTER": "soon"}
    r = subprocess.run([sys.executable, "-m", "benchmarks.cli", "errata", "--out",
                        str(tmp_path)], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["tot-bench: error: environment variable "
                                     "TOT_BENCH_SIGINT_AFTER='soon' is not a number"]


def test_a_second_sigint_inside_the_first_handler_keeps_the_line(monkeypatch, capfd):
    """Two SIGINTs a moment apart (two Ctrl-C, or the test hook's two senders): Python runs
    the handler again between the first one's bytecodes, here inside its silencing of the
    output. The second must not raise there (that left fds 1 and 2 on os.devnull with no
    copies kept, and the command's line went into nothing: seen once as exit 130 with an
    empty stderr); the first raises, and the line reaches stderr."""
    from benchmarks import interrupt

    real = interrupt._silence
    nested = []

    def silence_with_a_second_signal():
        nested.append(True)
        interrupt._handler(signal.SIGINT, None)  # the second SIGINT arrives right here
        real()

    monkeypatch.setattr(interrupt, "_silence", silence_with_a_second_signal)
    with interrupt.guard(deadline=False):
        with pytest.raises(KeyboardInterrupt):
            interrupt._handler(signal.SIGINT, None)
        assert nested and interrupt.interrupted() and interrupt._S.saved is not None
        os.write(1, b"after the interrupt: silenced\n")  # at the descriptor: into nothing
        interrupt.report("tot-bench: interrupted (one line)")
    out, err = capfd.readouterr()
    assert err == "tot-bench: interrupted (one line)\n"
    assert "silenced" not in out


def test_an_interrupt_inside_an_output_capture_keeps_the_line(capfd, monkeypatch):
    """SIGINT while the work captures fd 2 into a temporary file (tot_numeric's
    captured_stderr, around CVODES and Ipopt calls): the handler silenced the descriptors
    keeping copies of the *captured* fd 2, so the restore pointed stderr at that deleted file
    and the command's line went into nothing (seen in CI as compare exiting 130 with an empty
    stderr, twice). The copies are now those the guard found: the line reaches stderr."""
    from benchmarks import interrupt
    from tot_numeric.ipopt import captured_stderr

    # the line through fd 2, as in the command (pytest's own sys.stderr bypasses the fd)
    monkeypatch.setattr(sys, "stderr", open(2, "w", closefd=False))  # noqa: SIM115
    with interrupt.guard(deadline=False):
        with pytest.raises(KeyboardInterrupt):
            with captured_stderr():
                os.write(2, b"captured: never shown\n")
                interrupt._handler(signal.SIGINT, None)   # the signal arrives here
        interrupt.report("tot-bench: interrupted (one line)")
    _, err = capfd.readouterr()
    assert err == "tot-bench: interrupted (one line)\n"
