"""Ctrl-C for ``tot-bench``: stop promptly, keep what finished, record nothing false.

CasADi swallows a ``KeyboardInterrupt`` raised while Ipopt runs: it prints
``KeyboardInterruptException``, ends that solve (status ``User_Requested_Stop`` or
``NonIpopt_Exception_Thrown``) and returns to Python as if the solve had merely failed. Left
alone, the run would go on and write the interrupted solve down as a solver failure. So, while
a command runs (:func:`guard`):

- SIGINT sets a flag (:func:`interrupted`) and raises ``KeyboardInterrupt`` as usual;
- code that has just run a solve calls :func:`checkpoint`, which raises ``KeyboardInterrupt``
  if the flag is set, so that a swallowed interrupt can never be recorded as a result;
  :func:`is_interrupt_status` recognises an interrupted solve by its status or message too;
- a ``KeyboardInterrupt`` nobody handles within :data:`REDELIVER_S` (because CasADi swallowed
  it in code that does not call :func:`checkpoint`) is delivered again
  (:func:`_thread.interrupt_main`, no OS signal), until a handler calls :func:`acknowledge`;
  a redelivery that arrives after that is dropped;
- inside :func:`critical` (appending one result line) the interrupt is held back until the
  line is complete.

Worker processes of a pool ignore SIGINT (:func:`ignore_sigint`): the parent stops them, so a
worker never returns an interrupted solve.
"""

from __future__ import annotations

import _thread
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["guard", "interrupted", "checkpoint", "acknowledge", "critical", "ignore_sigint",
           "is_interrupt_status", "REDELIVER_S", "INTERRUPT_STATUSES"]

#: Seconds after which an unhandled (swallowed) interrupt is delivered again.
REDELIVER_S: float = 0.1
#: Ipopt return statuses of a solve stopped by an interrupt (CasADi 3.6 to 3.8).
INTERRUPT_STATUSES: tuple[str, ...] = ("User_Requested_Stop",)


class _State:
    active = False  # a guard is installed
    flag = False  # SIGINT received during the guard
    handled = False  # a handler took care of the KeyboardInterrupt
    depth = 0  # nesting of critical()
    pending = False  # SIGINT held back by critical()
    redelivered = False  # a redelivery is on its way to the handler
    timer: threading.Timer | None = None


_S = _State()
_LOCK = threading.Lock()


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
    with _LOCK:
        _S.handled = True
        t, _S.timer = _S.timer, None
    if t is not None:
        t.cancel()


def _redeliver() -> None:
    with _LOCK:  # never after acknowledge(): a late delivery would hit the cleanup
        _S.timer = None
        if _S.active and _S.flag and not _S.handled:
            _S.redelivered = True
            _thread.interrupt_main(signal.SIGINT)  # as if SIGINT arrived again, no OS signal


def _arm() -> None:
    with _LOCK:
        if _S.timer is None and not _S.handled:
            t = threading.Timer(REDELIVER_S, _redeliver)
            t.daemon = True
            _S.timer = t
            t.start()


def _handler(signum: int, frame: Any) -> None:
    if _S.redelivered:
        _S.redelivered = False
        if _S.handled:  # it arrived after all: already being handled, drop it
            return
    _S.flag = True
    if _S.depth:
        _S.pending = True
        return
    _arm()
    raise KeyboardInterrupt


@contextmanager
def guard() -> Iterator[None]:
    """Install the SIGINT handler for the duration of a command (main thread only; elsewhere a
    no-op) and restore the previous one afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGINT)
    _S.active, _S.flag, _S.handled, _S.depth = True, False, False, 0
    _S.pending = _S.redelivered = False
    signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        acknowledge()
        for _ in range(1000):  # let a redelivery already on its way reach our handler
            if not _S.redelivered:
                break
            time.sleep(0.001)
        signal.signal(signal.SIGINT, old)
        _S.active = False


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
        _arm()
        raise KeyboardInterrupt


def ignore_sigint() -> None:
    """Initializer of pool workers: SIGINT is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
