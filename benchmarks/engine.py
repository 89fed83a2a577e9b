"""Run many cases in-process, on a process pool or on a Dask cluster, appending one JSON line
per finished case so that an interrupted run resumes where it stopped and loses nothing.

The JSONL file is the record: every finished case is appended (``flush`` + ``fsync``) by the
parent process as soon as it is done; on resume the cases whose ``key`` is already in the file
are skipped. A line cut short by a kill is ignored (and the case solved again).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from . import runner
from .cases import Case
from .runner import Tolerances

__all__ = ["execute", "read_jsonl", "append_jsonl"]


def _clean(v: Any) -> Any:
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
                rows.append({k: (v if k == "failures" else _restore(v)) for k, v in row.items()})
    return rows


def append_jsonl(path: Path, row: dict[str, Any]) -> None:
    """Append one row as a JSON line, durably (``fsync``), starting on a fresh line."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(_clean(row), sort_keys=True)
    with open(path, "a+b") as fh:
        fh.seek(0, os.SEEK_END)
        if fh.tell() > 0:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":  # a previous writer was killed mid-line
                fh.write(b"\n")
        fh.write(data.encode("utf-8") + b"\n")
        fh.flush()
        os.fsync(fh.fileno())


def _progress(console: Any, total: int, description: str, enabled: bool) -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=console,
                    disable=not enabled, transient=False)


def _pool_call(case_dict: dict[str, Any], model: Any, tol: dict[str, float],
               inject: dict[str, float]) -> dict[str, Any]:
    return runner.run_case(Case.from_dict(case_dict), model, Tolerances(**tol), inject)


def execute(tasks: Iterable[tuple[Case, Any]], jsonl: Path, *, jobs: int = 1,
            dask: str | None = None, resume: bool = True, tolerances: Tolerances | None = None,
            inject: dict[str, float] | None = None, console: Any = None,
            description: str = "cases", progress: bool = True) -> list[dict[str, Any]]:
    """Solve every ``(case, model)`` task and return the rows in task order.

    ``resume=True`` keeps the rows already in ``jsonl`` (matched by ``case.key``) and solves only
    the others; ``resume=False`` starts the file afresh. ``jobs > 1`` uses a process pool,
    ``dask`` the address of a Dask scheduler (``tcp://host:port``) or a
    ``distributed.Client``."""
    tasks = list(tasks)
    tol = tolerances or Tolerances()
    inject = runner.env_inject() if inject is None else dict(inject)
    jsonl = Path(jsonl)
    done: dict[str, dict[str, Any]] = {}
    if resume:
        for row in read_jsonl(jsonl):
            done[row["key"]] = row
    else:
        jsonl.parent.mkdir(parents=True, exist_ok=True)
        jsonl.write_text("")
    todo = [(c, m) for c, m in tasks if c.key not in done]
    seen: set[str] = set()
    todo = [(c, m) for c, m in todo if not (c.key in seen or seen.add(c.key))]
    new: dict[str, dict[str, Any]] = {}

    def finish(row: dict[str, Any]) -> None:
        append_jsonl(jsonl, row)
        new[row["key"]] = row

    n_skip = len(tasks) - len(todo)
    with _progress(console, len(tasks), description, progress) as prog:
        task = prog.add_task(description + (f" ({n_skip} resumed)" if n_skip else ""),
                             total=len(tasks), completed=n_skip)
        if not todo:
            pass
        elif dask is not None:
            _run_dask(todo, dask, tol, inject, finish, lambda: prog.advance(task))
        elif jobs > 1 and len(todo) > 1:
            _run_pool(todo, jobs, tol, inject, finish, lambda: prog.advance(task))
        else:
            for c, m in todo:
                finish(runner.run_case(c, m, tol, inject))
                prog.advance(task)
    out = []
    for c, _ in tasks:
        row = new.get(c.key) or done.get(c.key)
        if row is not None and (not out or out[-1]["key"] != c.key):
            out.append(row)
    return out


def _run_pool(todo: list[tuple[Case, Any]], jobs: int, tol: Tolerances,
              inject: dict[str, float], finish: Any, advance: Any) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork of a process holding CasADi/Rich threads
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as ex:
        pending = {ex.submit(_pool_call, c.to_dict(), m, tol.to_dict(), inject)
                   for c, m in todo}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    finish(f.result())
                    advance()
        except BaseException:
            for f in pending:
                f.cancel()
            raise


def _run_dask(todo: list[tuple[Case, Any]], address: Any, tol: Tolerances,
              inject: dict[str, float], finish: Any, advance: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - optional extra
        raise SystemExit("--dask needs the optional extra: pip install 'tot[dask]'") from exc
    own = not isinstance(address, Client)
    client = Client(address) if own else address
    try:
        futs = [client.submit(_pool_call, c.to_dict(), m, tol.to_dict(), inject, pure=False)
                for c, m in todo]
        try:
            for f in as_completed(futs):
                finish(f.result())
                advance()
        except BaseException:
            client.cancel(futs)
            raise
    finally:
        if own:
            client.close()
