"""Run many cases in-process, on a process pool or on a Dask cluster, appending one JSON line
per finished case so that an interrupted run resumes where it stopped and loses nothing.

The JSONL file is the record: every finished case is appended (``flush`` + ``fsync``) by the
parent process as soon as it is done, with what was measured (:func:`benchmarks.runner.
measure_case`; the checks are evaluated afresh by every run that reports them). A run resumes
by default: the cases whose ``key`` is already in the file are not solved again, provided the
line was written by the same software (``code``: a digest of the solver and benchmark sources
and the CasADi version) for the same vehicle numbers (``model``); other lines are stale and
their cases are solved again. A line cut short by a kill is ignored (and its case solved
again).

Ctrl-C (:mod:`benchmarks.interrupt`): the case being solved is dropped, every finished case is
already on disk, pool workers are stopped (they ignore SIGINT, so none of them returns an
interrupted solve) and ``KeyboardInterrupt`` propagates.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from . import interrupt, runner
from .cases import Case
from .runner import Tolerances

__all__ = ["execute", "read_jsonl", "append_jsonl", "start_jsonl", "RunRecord", "code_digest",
           "model_numbers", "progress_bar", "status_display"]


def _clean(v: Any) -> Any:
    if isinstance(v, np.generic):  # a numpy scalar (np.bool_, np.float64, ...): its Python value
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def _restore(v: Any) -> Any:
    if v is None:
        return math.nan
    if v == "inf":
        return math.inf
    if v == "-inf":
        return -math.inf
    return v


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Rows of a results JSONL file (malformed lines, e.g. one cut short by a kill, skipped)."""
    rows: list[dict[str, Any]] = []
    path = Path(path)
    if not path.exists():
        return rows
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "key" in row:
                rows.append({k: (v if k in ("failures", "model", "ipopt") else _restore(v))
                             for k, v in row.items()})
    return rows


def append_jsonl(path: Path, row: dict[str, Any]) -> None:
    """Append one row as a JSON line, durably (``fsync``), starting on a fresh line; an
    interrupt is held back until the line is complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(_clean(row), sort_keys=True)
    with interrupt.critical(), open(path, "a+b") as fh:
        fh.seek(0, os.SEEK_END)
        if fh.tell() > 0:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":  # a previous writer was killed mid-line
                fh.write(b"\n")
        fh.write(data.encode("utf-8") + b"\n")
        fh.flush()
        os.fsync(fh.fileno())
    interrupt.hold_point()  # the test hook TOT_BENCH_HOLD_AFTER


def start_jsonl(path: Path) -> Path:
    """An empty JSONL file for this run's rows (its folder created): the record of a run that
    does not resume (``coupled``, ``autopilot``, ``identify study``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("", encoding="utf-8")
    return path


@lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of what produces a measurement: the sources of ``tot_closedform``,
    ``tot_numeric``, :mod:`benchmarks.runner` and :mod:`benchmarks.cases`, and the CasADi
    version. A results line with another digest is stale."""
    import importlib

    import casadi

    h = hashlib.sha256(f"casadi {casadi.__version__}".encode())
    files: list[Path] = []
    for pkg in ("tot_closedform", "tot_numeric"):
        root = Path(importlib.import_module(pkg).__file__).parent
        files += sorted(root.rglob("*.py"))
    here = Path(__file__).parent
    files += [here / "runner.py", here / "cases.py"]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def model_numbers(model: Any) -> dict[str, float]:
    """The numbers of a vehicle that a measurement depends on."""
    return {k: float(getattr(model, k)) for k in ("a", "b", "alpha", "u_max", "u_min")}


def progress_bar(console: Any, total: int, description: str, enabled: bool) -> Any:
    """The progress display of a command (description as plain text, done/total, elapsed and
    remaining time); ``enabled=False``: none. Use as a context manager and ``add_task``."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("{task.description}", markup=False, style="bold"), BarColumn(),
                    MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                    console=console, disable=not enabled, transient=False)


@contextmanager
def status_display(console: Any, what: str, enabled: bool) -> Iterator[None]:
    """One long call: a spinner with ``what`` and the elapsed seconds on a terminal (when
    ``enabled``), else ``what`` printed once."""
    import threading
    import time

    from rich.text import Text

    if not enabled or not console.is_terminal:
        console.print(Text(what + " ..."))
        yield
        return
    t0 = time.perf_counter()
    with console.status(Text(what + " ... 0 s"), spinner="dots") as st:
        stop = threading.Event()

        def tick() -> None:  # the elapsed time, so that a long call visibly progresses
            while not stop.wait(1.0):
                st.update(Text(f"{what} ... {time.perf_counter() - t0:.0f} s"))

        threading.Thread(target=tick, daemon=True).start()
        try:
            yield
        finally:
            stop.set()


def _pool_call(args: tuple[dict[str, Any], Any]) -> dict[str, Any]:
    case_dict, model = args
    return runner.measure_case(Case.from_dict(case_dict), model)


@dataclass(frozen=True)
class RunRecord:
    """What :func:`execute` did.

    Attributes
    ----------
    rows : list of dict
        The evaluated rows (:func:`benchmarks.runner.evaluate`), in task order.
    solved : int
        Cases solved by this run.
    resumed : int
        Cases taken from the results file (solved by an earlier run of the same software).
    stale : int
        Cases of the results file solved again (other software or other vehicle numbers).
    jsonl : Path
        The results file.
    """

    rows: list[dict[str, Any]]
    solved: int
    resumed: int
    stale: int
    jsonl: Path


def execute(tasks: Iterable[tuple[Case, Any]], jsonl: Path, *, jobs: int = 1,
            dask: str | Any | None = None, resume: bool = True,
            tolerances: Tolerances | None = None, inject: dict[str, float] | None = None,
            console: Any = None, description: str = "cases", progress: bool = True
            ) -> RunRecord:
    """Solve every ``(case, model)`` task, record it in ``jsonl`` and return the evaluated rows.

    ``resume=True`` keeps the rows already in ``jsonl`` (matched by ``case.key``, the code
    digest and the vehicle numbers) and solves only the others; ``resume=False`` starts the
    file afresh. ``jobs > 1`` uses a process pool, ``dask`` the address of a Dask scheduler
    (``tcp://host:port``) or a ``distributed.Client``. ``inject`` perturbs the evaluated times
    (never the record); default: :func:`benchmarks.runner.env_inject`.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C: every case finished before it is in ``jsonl``, the one being solved is not.
    """
    tasks = list(tasks)
    runner.preload()  # no import (and its exec'd code) while cases run: see runner.preload
    tol = tolerances or Tolerances()
    inject = runner.env_inject() if inject is None else dict(inject)
    jsonl = Path(jsonl)
    code = code_digest()
    want = {c.key: model_numbers(m) for c, m in tasks}
    done: dict[str, dict[str, Any]] = {}
    stale: set[str] = set()
    if resume:
        for row in read_jsonl(jsonl):
            k = row["key"]
            if k not in want:
                continue
            if row.get("code") == code and row.get("model") == want[k]:
                done[k] = row
                stale.discard(k)
            elif k not in done:
                stale.add(k)
    else:
        jsonl.parent.mkdir(parents=True, exist_ok=True)
        jsonl.write_text("")
    todo: list[tuple[Case, Any]] = []
    seen: set[str] = set()
    for c, m in tasks:
        if c.key not in done and c.key not in seen:
            seen.add(c.key)
            todo.append((c, m))
    new: dict[str, dict[str, Any]] = {}
    models = {c.key: m for c, m in tasks}

    def finish(row: dict[str, Any]) -> None:
        row = {**row, "code": code, "model": model_numbers(models[row["key"]])}
        append_jsonl(jsonl, row)
        new[row["key"]] = row

    n_done = len(tasks) - len(todo)
    note = f" ({n_done} resumed)" if n_done else ""
    try:
        with progress_bar(console, len(tasks), description, progress) as prog:
            task = prog.add_task(description + note, total=len(tasks), completed=n_done)

            def advance() -> None:
                prog.advance(task)

            if not todo:
                pass
            elif dask is not None:
                _run_dask(todo, dask, finish, advance)
            elif jobs > 1 and len(todo) > 1:
                _run_pool(todo, jobs, finish, advance)
            else:
                for c, m in todo:
                    finish(runner.measure_case(c, m))
                    advance()
    except KeyboardInterrupt:
        interrupt.acknowledge()  # being handled: the finished cases are on disk
        raise
    out = []
    emitted: set[str] = set()
    for c, _ in tasks:
        row = new.get(c.key) or done.get(c.key)
        if row is not None and c.key not in emitted:
            emitted.add(c.key)
            out.append(runner.evaluate(row, tol, inject))
    return RunRecord(rows=out, solved=len(new), resumed=len(done), stale=len(stale),
                     jsonl=jsonl)


def _run_pool(todo: list[tuple[Case, Any]], jobs: int, finish: Callable[[dict], None],
              advance: Callable[[], None]) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork of a process holding CasADi/Rich threads
    # Ctrl-C is held back while the workers start (none is left half-started, to die of the
    # parent's exit with a traceback) and they are born with SIGINT blocked
    pool, workers = None, []
    try:
        with interrupt.critical(), interrupt.workers_ignore_sigint():
            pool = ctx.Pool(min(jobs, len(todo)), initializer=interrupt.ignore_sigint)
            workers = [p.pid for p in getattr(pool, "_pool", ())]
            interrupt.register_children(workers)
        results = pool.imap_unordered(_pool_call, [(c.to_dict(), m) for c, m in todo])
        try:
            for row in results:
                finish(row)
                advance()
        except KeyboardInterrupt:
            interrupt.acknowledge()
            while True:  # keep what the workers finished before the interrupt
                try:
                    row = results.next(timeout=0)
                except (StopIteration, mp.TimeoutError):
                    break
                finish(row)
            raise
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
            interrupt.forget_children(workers)


def _run_dask(todo: list[tuple[Case, Any]], address: Any, finish: Callable[[dict], None],
              advance: Callable[[], None]) -> None:
    from distributed import Client, as_completed

    own = not isinstance(address, Client)
    client = Client(address) if own else address
    try:
        futs = [client.submit(_pool_call, (c.to_dict(), m), pure=False) for c, m in todo]
        taken: set[Any] = set()
        try:
            for f in as_completed(futs):
                finish(f.result())
                taken.add(f.key)
                advance()
        except KeyboardInterrupt:
            interrupt.acknowledge()
            for f in futs:  # keep what the workers finished before the interrupt
                if f.key not in taken and f.status == "finished":
                    finish(f.result())
            client.cancel(futs)
            raise
        except BaseException:
            client.cancel(futs)
            raise
    finally:
        if own:
            client.close()
