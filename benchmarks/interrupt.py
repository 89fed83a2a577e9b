"""Ctrl-C for ``tot-bench``: stop promptly, keep what finished, record nothing false, say it
in one line.

CasADi swallows a ``KeyboardInterrupt`` raised while Ipopt (or CVODES) runs: it prints its own
report of the failure (``KeyboardInterruptException``, ``psetup failed``, the inputs of the
function that failed: up to hundreds of lines), ends that solve (status
``User_Requested_Stop`` or ``NonIpopt_Exception_Thrown``) and returns to Python as if the solve
had merely failed. Left alone, the run would go on and write the interrupted solve down as a
solver failure. So, while a command runs (:func:`guard`):

- SIGINT sets a flag (:func:`interrupted`), silences the process's output (the file
  descriptors 1 and 2 go to ``os.devnull``, so that what CasADi, Ipopt, a progress display or
  a warning prints after the interrupt is never seen; :func:`report` restores them and prints
  the command's one line) and raises ``KeyboardInterrupt`` as usual;
- code that has just run a solve calls :func:`checkpoint`, which raises ``KeyboardInterrupt``
  if the flag is set, so that a swallowed interrupt can never be recorded as a result;
  :func:`is_interrupt_status` recognises an interrupted solve by its status or message too;
- a ``KeyboardInterrupt`` nobody handles within :data:`REDELIVER_S` (because CasADi swallowed
  it in code that does not call :func:`checkpoint`) is delivered again
  (:func:`_thread.interrupt_main`, no OS signal) by a watchdog thread, until a handler calls
  :func:`acknowledge`; one that arrives after that (or a second Ctrl-C) is dropped;
- inside :func:`critical` (appending one result line) the interrupt is held back until the
  line is complete;
- with ``deadline=True`` (the command line itself, never a test calling :func:`benchmarks.cli.
  main` in-process) a command still running :data:`DEADLINE_S` after the first Ctrl-C (a
  native call that never returns to Python, a lock left taken by the interrupted code) is
  ended by the watchdog: its pool workers are terminated, the line is printed and the process
  exits with status 130 at once (``os._exit``). Every finished result is already on disk
  (each JSONL line is ``fsync``ed inside :func:`critical`, which the watchdog waits for).

Nothing here takes a lock that the signal handler could find taken: the handler only sets
flags and swaps file objects, and everything else (redelivery, the deadline, the test hook) is
the watchdog thread's, which polls.

Worker processes of a pool are born with SIGINT blocked (:func:`workers_ignore_sigint`) and
ignore it (:func:`ignore_sigint`): the parent stops them, so a worker never returns an
interrupted solve nor prints a traceback.

Test hooks (environment variables, never parser options):

``TOT_BENCH_SIGINT_AFTER=SECONDS``
    the command sends itself SIGINT (a real signal, arriving wherever the main thread is)
    ``SECONDS`` after :func:`guard` started; a command that would end before that gets it as
    its work ends (:func:`finishing`), so that the run is always interrupted. With
    ``TOT_BENCH_SIGINT_STAMP=FILE`` the wall-clock time (``time.time()``) of the signal is
    written to ``FILE``.
``TOT_BENCH_HOLD_AFTER=N``
    after its ``N``-th recorded row (:func:`benchmarks.engine.append_jsonl`) the command waits
    (for Ctrl-C or a kill) instead of going on: a test that sends SIGINT after ``N`` rows knows
    that the run is still going.
"""

from __future__ import annotations

import _thread
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["guard", "interrupted", "checkpoint", "acknowledge", "critical", "ignore_sigint",
           "workers_ignore_sigint", "is_interrupt_status", "report", "finishing", "hold_point",
           "register_children", "forget_children", "set_message", "exit_now", "check_environment",
           "REDELIVER_S", "DEADLINE_S", "INTERRUPT_STATUSES",
           "SIGINT_AFTER_ENV", "SIGINT_STAMP_ENV", "HOLD_AFTER_ENV"]

#: Seconds after which an unhandled (swallowed) interrupt is delivered again.
REDELIVER_S: float = 0.1
#: Seconds after the first Ctrl-C after which a command line still running is ended (exit 130).
DEADLINE_S: float = 1.0
#: Ipopt return statuses of a solve stopped by an interrupt (CasADi 3.6 to 3.8).
INTERRUPT_STATUSES: tuple[str, ...] = ("User_Requested_Stop",)
#: Test hook: send SIGINT to the command this many seconds after it started.
SIGINT_AFTER_ENV = "TOT_BENCH_SIGINT_AFTER"
#: Test hook: the file that receives the wall-clock time of that SIGINT.
SIGINT_STAMP_ENV = "TOT_BENCH_SIGINT_STAMP"
#: Test hook: wait after this many recorded rows.
HOLD_AFTER_ENV = "TOT_BENCH_HOLD_AFTER"

_POLL_S = 0.02  # the watchdog's period
_CRITICAL_GRACE_S = 0.3  # the deadline waits this long for a line being appended


class _State:
    active = False  # a guard is installed
    flag = False  # SIGINT received during the guard
    handled = False  # a handler took care of the KeyboardInterrupt
    depth = 0  # nesting of critical()
    pending = False  # SIGINT held back by critical()
    t_flag = 0.0  # time.monotonic() of the first SIGINT
    t_last = 0.0  # time.monotonic() of the last (re)delivery
    deadline = False  # end the process DEADLINE_S after the first SIGINT
    saved: tuple[int | None, int | None] | None = None  # copies of fds 1, 2 (silenced)
    # copies of fds 1, 2 as the guard found them: a capture inside the work (CasADi's and
    # Ipopt's output into a temporary file) may hold them when SIGINT arrives, and the
    # silenced descriptors must come back to the terminal, not to that file
    original: tuple[int | None, int | None] | None = None
    message: Callable[[], str] | None = None  # the line for an interrupt
    reported = False  # the line was printed
    in_handler = False  # the handler is running (a second SIGINT must not cut it short)
    children: list[int] = []  # pool workers to terminate at the deadline
    sigint_at: float | None = None  # test hook: monotonic time to send SIGINT
    stamp: str | None = None
    generation = 0  # one watchdog per guard


_S = _State()
_held = {"rows": 0}  # rows recorded under this guard (the hold hook)
_REPORT_LOCK = threading.Lock()  # between report() and the deadline; never the handler's


def interrupted() -> bool:
    """True once SIGINT was received while :func:`guard` is active."""
    return _S.flag


def checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if an interrupt was received (even one CasADi swallowed)."""
    if _S.flag:
        raise KeyboardInterrupt


def is_interrupt_status(status: str, message: str = "") -> bool:
    """True for the status or message of a solve that an interrupt stopped."""
    return status in INTERRUPT_STATUSES or "KeyboardInterrupt" in f"{status} {message}"


def acknowledge() -> None:
    """Say that the ``KeyboardInterrupt`` is being handled: stop delivering it again."""
    _S.handled = True


# --------------------------------------------------------------------------- output
def _flush(*files: Any) -> None:
    for f in files:
        try:
            if f is not None:
                f.flush()
        except Exception:  # e.g. the handler interrupted a write of that very file
            pass


def _dup(fd: int) -> int | None:
    try:
        return os.dup(fd)
    except OSError:
        return None


def _silence() -> None:
    """Point the file descriptors 1 and 2 at ``os.devnull`` (keeping copies for
    :func:`_restore`): whoever prints from now on (Python, a Rich display, CasADi, Ipopt, a
    warning) prints into nothing. What was printed before is flushed first."""
    if _S.saved is not None:
        return
    _flush(sys.__stdout__, sys.__stderr__)  # never a display's proxy: not from a handler
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        return
    fds: list[int | None] = []
    for i, fd in enumerate((1, 2)):
        src = fd if _S.original is None or _S.original[i] is None else _S.original[i]
        copy = _dup(src)
        if copy is not None:
            try:
                os.dup2(null, fd)
            except OSError:
                os.close(copy)
                copy = None
        fds.append(copy)
    os.close(null)
    _S.saved = (fds[0], fds[1])


def _restore() -> None:
    """Undo :func:`_silence`: what was printed meanwhile and is still buffered goes into
    nothing too (flushed before the descriptors are restored)."""
    saved = _S.saved
    if saved is None:
        return
    _flush(sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__)
    _S.saved = None
    for fd, copy in zip((1, 2), saved, strict=True):
        if copy is not None:
            try:
                os.dup2(copy, fd)
                os.close(copy)
            except OSError:
                pass
    try:  # a progress display cut off by the interrupt: its line cleared, the cursor shown
        if os.isatty(1):
            os.write(1, b"\r\x1b[2K\x1b[?25h")
    except OSError:
        pass


def report(line: str) -> None:
    """End the interrupt: stop its delivery, restore the output and print ``line`` (the
    command's one line about it) on stderr, once."""
    acknowledge()
    with _REPORT_LOCK:
        _restore()
        if not _S.reported:
            _S.reported = True
            sys.stderr.write(line.rstrip("\n") + "\n")
            sys.stderr.flush()


def _hard_exit() -> None:
    """The deadline: terminate the workers, print the line (unless done) and exit 130."""
    for pid in list(_S.children):
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    with _REPORT_LOCK:
        if not _S.reported:
            _S.reported = True
            try:
                line = _S.message() if _S.message is not None else "tot-bench: interrupted"
            except Exception:
                line = "tot-bench: interrupted"
            fd = 2
            if _S.saved is not None and _S.saved[1] is not None:
                fd = _S.saved[1]
            try:
                os.write(fd, (line.rstrip("\n") + "\n").encode("utf-8", "replace"))
            except OSError:
                pass
        os._exit(130)


# --------------------------------------------------------------------------- the handler
def _handler(signum: int, frame: Any) -> None:
    # A second SIGINT runs this handler again inside the first (Python calls handlers
    # between bytecodes, the handler's own included): raising there would cut the first
    # short inside _silence(), with the descriptors pointed at os.devnull but no copies kept,
    # and the command's one line would go into nothing. The first raises for both.
    if _S.in_handler:
        return
    _S.in_handler = True
    try:
        now = time.monotonic()
        if not _S.flag:
            _S.flag = True
            _S.t_flag = now
            _silence()
    finally:
        _S.in_handler = False
    if _S.handled or not _S.active:  # already being handled (a redelivery, a 2nd Ctrl-C)
        return
    if _S.depth:
        _S.pending = True
        return
    _S.t_last = now
    raise KeyboardInterrupt


_HOOK_LOCK = threading.Lock()  # the watchdog and finishing() may both find the hook due


def _send_sigint() -> None:
    """The test hook fires, once: a real SIGINT to this process (and the stamp written)."""
    with _HOOK_LOCK:
        if _S.sigint_at is None:
            return
        _S.sigint_at = None
    if _S.stamp:
        try:
            with open(_S.stamp, "w", encoding="utf-8") as fh:
                fh.write(repr(time.time()))
        except OSError:
            pass
    os.kill(os.getpid(), signal.SIGINT)


def _watch(generation: int) -> None:
    """The watchdog: the test hook, redelivery of a swallowed interrupt, the deadline."""
    while _S.generation == generation and (_S.active or (_S.deadline and _S.flag)):
        time.sleep(_POLL_S)
        now = time.monotonic()
        if _S.active and _S.sigint_at is not None and now >= _S.sigint_at and not _S.flag:
            _send_sigint()
            continue
        if not _S.flag:
            continue
        if _S.deadline and now - _S.t_flag >= DEADLINE_S and (
                not _S.depth or now - _S.t_flag >= DEADLINE_S + _CRITICAL_GRACE_S):
            _hard_exit()
        if (_S.active and not _S.handled and not _S.depth
                and now - _S.t_last >= REDELIVER_S):
            _S.t_last = now
            _thread.interrupt_main(signal.SIGINT)  # as if SIGINT arrived again, no OS signal


def _env_float(name: str) -> float | None:
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"environment variable {name}={text!r} is not a number") from None
    if not v >= 0.0 or v == float("inf"):
        raise ValueError(f"environment variable {name}={text!r} must be a finite number >= 0")
    return v


def check_environment() -> None:
    """Raise ``ValueError`` (a usage error) for a malformed test-hook variable."""
    _env_float(SIGINT_AFTER_ENV)
    n = _env_float(HOLD_AFTER_ENV)
    if n is not None and n != int(n):
        raise ValueError(f"environment variable {HOLD_AFTER_ENV} must be an integer >= 0")


@contextmanager
def guard(*, deadline: bool = False,
          message: Callable[[], str] | None = None) -> Iterator[None]:
    """Install the SIGINT handler and the watchdog for the duration of a command (main thread
    only; elsewhere a no-op) and restore the previous handler afterwards (with ``deadline``:
    SIGINT is ignored afterwards, the work being over, and the deadline still holds while the
    process exits after an interrupt).

    Parameters
    ----------
    deadline : bool
        End the process :data:`DEADLINE_S` after the first Ctrl-C (exit 130), see above.
    message : callable, optional
        The line printed when the deadline ends the process (default ``tot-bench:
        interrupted``); :func:`set_message` replaces it once the command is known.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGINT)
    _S.flag = _S.handled = _S.pending = _S.reported = False
    _S.depth = _held["rows"] = 0
    _S.deadline, _S.message, _S.children = deadline, message, []
    after = _env_float(SIGINT_AFTER_ENV)
    _S.sigint_at = None if after is None else time.monotonic() + after
    _S.stamp = os.environ.get(SIGINT_STAMP_ENV) or None
    _S.generation += 1
    _S.original = (_dup(1), _dup(2))
    _S.active = True
    signal.signal(signal.SIGINT, _handler)
    threading.Thread(target=_watch, args=(_S.generation,), name="tot-bench-interrupt",
                     daemon=True).start()
    try:
        yield
    finally:
        acknowledge()
        _S.active = False
        _S.sigint_at = None
        with _REPORT_LOCK:
            _restore()
            for fd in _S.original or ():
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
            _S.original = None
        signal.signal(signal.SIGINT, signal.SIG_IGN if deadline else old)
        if not (deadline and _S.flag):
            _S.generation += 1  # the watchdog stops


def exit_now(status: int) -> None:
    """End the process at once with ``status`` (stdout and stderr flushed; no teardown: pool
    workers are terminated, every result is already on disk)."""
    import gc

    _flush(sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__)
    for pid in list(_S.children):
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    gc.collect()  # a stopped pool's semaphores released (else its resource tracker warns)
    os._exit(status)


def set_message(message: Callable[[], str]) -> None:
    """The line printed if the deadline ends the process (see :func:`guard`)."""
    _S.message = message


def finishing() -> None:
    """The command's work is done: the test hook, if it has not fired yet, fires now (so that
    ``TOT_BENCH_SIGINT_AFTER`` always interrupts the run); the interrupt then arrives at once."""
    if _S.active and _S.sigint_at is not None and not _S.flag:
        _send_sigint()
        for _ in range(100):  # the handler runs at the next bytecode; a second at most
            time.sleep(0.01)


def register_children(pids: list[int]) -> None:
    """Pool workers the deadline terminates before it ends the process."""
    _S.children.extend(int(p) for p in pids)


def forget_children(pids: list[int]) -> None:
    """Workers that have been stopped and reaped (their pids may be reused)."""
    _S.children = [p for p in _S.children if p not in set(pids)]


def hold_point() -> None:
    """Called after each recorded row: the test hook ``TOT_BENCH_HOLD_AFTER=N`` waits here
    after the ``N``-th (until Ctrl-C or a kill)."""
    if not _S.active:
        return
    _held["rows"] += 1
    n = os.environ.get(HOLD_AFTER_ENV, "").strip()
    if n and _held["rows"] == int(float(n)):
        while True:
            time.sleep(0.05)


@contextmanager
def critical() -> Iterator[None]:
    """Hold SIGINT back while the block runs (e.g. appending one line); raise
    ``KeyboardInterrupt`` at its end if one arrived."""
    _S.depth += 1
    try:
        yield
    finally:
        _S.depth -= 1
    if _S.depth == 0 and _S.pending:
        _S.pending = False
        if not _S.handled:
            _S.t_last = time.monotonic()
            raise KeyboardInterrupt


def ignore_sigint() -> None:
    """Initializer of pool workers: SIGINT is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def workers_ignore_sigint() -> Iterator[None]:
    """Around the start of worker processes: they are born with SIGINT blocked (the signal
    mask is inherited across fork and exec), so that a Ctrl-C while a worker starts (before
    :func:`ignore_sigint` runs in it) neither kills it with a traceback nor is lost for the
    parent (blocked in the main thread only, the signal reaches the process through another
    thread, and the handler still runs)."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
