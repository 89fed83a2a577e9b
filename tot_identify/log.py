"""Manoeuvre logs: the :class:`Log` record, the CSV format, :func:`load_log` and :func:`write_log`.

The format (``docs/identification.md``) is a CSV file with one header row naming each column
and its unit in brackets, then one row per sample::

    # optional comment lines start with '#'
    t [s],psi [rad],r [rad/s],delta [rad]
    0.00,0.0,0.0,-0.2373
    0.05,0.0001,0.0052,-0.2373

Required columns: ``t`` (s), ``psi`` (``rad`` or ``deg``), ``r`` (``rad/s`` or ``deg/s``) and
exactly one input column: ``u`` (a torque, ``N m``) or ``delta`` (a rudder angle, ``rad`` or
``deg``). The input is the value applied from its sample until the next one (zero-order hold).
Optional columns ``v`` (sway velocity, ``m/s``) and ``surge`` (surge velocity, ``m/s``; not
``u``, which is the torque) are what :func:`tot_identify.fit_vehicle` needs. Other columns
(any name, any unit) are kept in :attr:`Log.extra` and written back. Values in degrees are
converted to radians on reading; a :class:`Log` always holds SI units.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tot_closedform.errors import InvalidFileError, InvalidParameterError

__all__ = ["INPUT_KINDS", "Log", "MIN_SAMPLES", "VALUE_MAX", "VELOCITY_COLUMNS", "load_log",
           "write_log"]

VALUE_MAX = 1e50
"""The largest magnitude of a logged value in SI units (s, rad, rad/s, N m, m/s): the range of
headings and rates the planner supports (``tot_closedform.planner.HEADING_MAX``, ``RATE_MAX``).
A fit squares and multiplies the logged values (``r |r|``, sums of squared residuals), so
values near 1e200 would overflow inside the fit (LAPACK printed ``DLASCL parameter number 4
had an illegal value``); such a value is refused when the log is read, naming the file, the
column and the line."""

MIN_SAMPLES = 10
"""The fewest samples a log may have (three parameters and an initial state are fitted)."""

INPUT_KINDS = {"torque": "u", "rudder": "delta"}
"""The logged input's kind and its column name: a torque ``u`` (N m) or a rudder angle
``delta`` (rad)."""

# column -> {unit as written: factor to SI}
_UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0},
    "psi": {"rad": 1.0, "deg": math.pi / 180.0},
    "r": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "u": {"N m": 1.0, "Nm": 1.0, "N*m": 1.0},
    "delta": {"rad": 1.0, "deg": math.pi / 180.0},
    "v": {"m/s": 1.0},
    "surge": {"m/s": 1.0},
}
_SI_UNIT = {"t": "s", "psi": "rad", "r": "rad/s", "u": "N m", "delta": "rad", "v": "m/s",
            "surge": "m/s"}
#: The optional velocity columns (sway ``v``, surge ``surge``, m/s), in the file's order.
VELOCITY_COLUMNS = ("v", "surge")
_HEADER_RE = re.compile(r"^\s*([^\[\]]*?)\s*\[\s*([^\[\]]*?)\s*\]\s*$")


@dataclass(frozen=True, eq=False)
class Log:
    """One logged (or synthetic) manoeuvre, SI units.

    Attributes
    ----------
    t : (N,) ndarray
        Sample times (s), strictly increasing (possibly uneven).
    psi : (N,) ndarray
        Heading (rad), wrapped or unwrapped.
    r : (N,) ndarray
        Yaw rate (rad/s).
    u : (N,) ndarray
        The input applied from each sample to the next (zero-order hold): a torque (N m) or a
        rudder angle (rad), see :attr:`input_kind`.
    input_kind : {"torque", "rudder"}
        What ``u`` is.
    name : str
        A label (the file's name for a loaded log).
    source : str
        Where it came from (the path of a loaded file, or how a synthetic log was made).
    extra : dict of str to ndarray
        Other columns of the file, by header text, unconverted.
    v : (N,) ndarray or None
        Sway velocity (m/s), when logged (column ``v [m/s]``).
    surge : (N,) ndarray or None
        Surge velocity (m/s), when logged (column ``surge [m/s]``).
    lines : tuple of int or None
        The file line of each sample (a loaded log), so that later checks (the coupled fit's
        surge > 0) name the line; None for a log made in memory (messages then give the
        0-based sample index).

    Logs compare by identity (``eq=False``): they hold numpy arrays.
    """

    t: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    u: np.ndarray
    input_kind: str = "torque"
    name: str = ""
    source: str = ""
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    v: np.ndarray | None = None
    surge: np.ndarray | None = None
    lines: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.input_kind not in INPUT_KINDS:
            raise InvalidParameterError("input_kind", self.input_kind,
                                        f"one of {sorted(INPUT_KINDS)}")
        rows = None if self.lines is None else tuple(int(k) for k in self.lines)
        if rows is not None and len(rows) != np.size(self.t):
            raise InvalidParameterError("lines", f"{len(rows)} lines",
                                        f"one per sample ({np.size(self.t)})")
        object.__setattr__(self, "lines", rows)
        arrays = validate_arrays(self.t, self.psi, self.r, self.u,
                                 source=self.source or self.name or None, rows=rows,
                                 row_label="sample" if rows is None else "line",
                                 input_name=INPUT_KINDS[self.input_kind])
        for key, value in zip(("t", "psi", "r", "u"), arrays, strict=True):
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        extra = {}
        for key, value in dict(self.extra).items():
            arr = np.array(value, dtype=float)
            if arr.shape != self.t.shape:
                raise InvalidParameterError(f"extra[{key!r}]", arr.shape,
                                            f"the shape of t, {self.t.shape}")
            arr.setflags(write=False)
            extra[str(key)] = arr
        object.__setattr__(self, "extra", extra)
        for key in VELOCITY_COLUMNS:
            value = getattr(self, key)
            if value is not None:
                arr = validate_column(key, value, self.t.size,
                                      source=self.source or self.name or None, rows=rows,
                                      row_label="sample" if rows is None else "line")
                arr.setflags(write=False)
                object.__setattr__(self, key, arr)

    @property
    def has_velocities(self) -> bool:
        """True when the log has both the sway ``v`` and the surge ``surge`` columns."""
        return self.v is not None and self.surge is not None

    @property
    def input_column(self) -> str:
        """The input's column name in the file: ``"u"`` or ``"delta"``."""
        return INPUT_KINDS[self.input_kind]

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` (s)."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.size)

    def __repr__(self) -> str:
        return (f"Log(name={self.name!r}, samples={len(self)}, duration={self.duration:.6g} s, "
                f"input_kind={self.input_kind!r})")


def validate_arrays(t: Any, psi: Any, r: Any, u: Any, *, source: str | None = None,
                    rows: Sequence[int] | None = None, row_label: str = "sample",
                    input_name: str = "u", input_unit: tuple[str, float] | None = None,
                    units: Mapping[str, tuple[str, float]] | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check one log's arrays and return them as float arrays.

    The checks of :func:`load_log` and :func:`tot_identify.fit_yaw_model`: equal 1-D lengths,
    at least :data:`MIN_SAMPLES` samples, every value finite and of magnitude at most
    :data:`VALUE_MAX` (SI), ``t`` strictly increasing, and an input that moves. ``rows`` gives
    the file line of each sample, for the messages; ``input_name`` the input's column
    (``"u"`` or ``"delta"``) and ``input_unit`` its unit as written with the factor to SI (a
    file's), ``units`` the same for the other columns (``"t"``, ``"psi"``, ``"r"``), so that a
    message shows the column and the value as the file has them.

    Raises
    ------
    InvalidParameterError
        (:class:`InvalidFileError` when ``source`` names a file) naming the sample or row.
    """
    err = InvalidFileError if source else InvalidParameterError
    out = []
    for name, value in (("t", t), ("psi", psi), ("r", r), ("u", u)):
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise err(name, type(value).__name__, "a 1-D array of real numbers",
                      source=source) from None
        if arr.ndim != 1:
            raise err(name, f"shape {arr.shape}", "a 1-D array", source=source)
        out.append(arr)
    n = out[0].size
    for name, arr in zip(("psi", "r", "u"), out[1:], strict=True):
        if arr.size != n:
            raise err(name, f"{arr.size} samples", f"as many samples as t ({n})", source=source)
    if n < MIN_SAMPLES:
        raise err("samples", n, f">= {MIN_SAMPLES}", detail="too few samples to fit a, b, "
                  "alpha and the initial state", source=source)

    def where(i: int) -> str:
        return f"{row_label} {i if rows is None else rows[i]}"

    unit_of = dict(units or {})
    if input_unit is not None:
        unit_of[input_name] = input_unit
    for name, arr in zip(("t", "psi", "r", input_name), out, strict=True):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            raise err(f"{name} at {where(i)}", float(arr[i]), "a finite number",
                      detail=f"{bad.size} non-finite value(s) in column {name}", source=source)
        _check_range(name, arr, unit_of.get(name), where, err, source)
    dt = np.diff(out[0])
    bad = np.flatnonzero(~(dt > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise err(f"t at {where(i)}", float(out[0][i]),
                  f"> the previous time {float(out[0][i - 1])!r} s (strictly increasing)",
                  source=source)
    if np.all(out[3] == out[3][0]):
        label, value = input_name, float(out[3][0])
        if input_unit is not None:
            label, value = f"{input_name} [{input_unit[0]}]", value / input_unit[1]
        raise err(label, value, "an input that changes at least once",
                  detail="a constant input does not excite the dynamics: the inertia cannot "
                  "be separated from the damping", source=source)
    return out[0], out[1], out[2], out[3]


def _check_range(name: str, arr: np.ndarray, unit: tuple[str, float] | None, where: Any,
                 err: Any, source: str | None) -> None:
    """Raise ``err`` naming the column (with its unit as written) and the first sample whose
    magnitude exceeds :data:`VALUE_MAX` (SI)."""
    bad = np.flatnonzero(np.abs(arr) > VALUE_MAX)
    if not bad.size:
        return
    i = int(bad[0])
    label, factor, si = name, 1.0, ""
    if unit is not None:
        label, factor = f"{name} [{unit[0]}]", unit[1]
    else:
        si = " (SI units)"
    raise err(f"{label} at {where(i)}", float(arr[i]) / factor,
              f"a magnitude at most {VALUE_MAX / factor:.6g}{si}",
              detail=f"{bad.size} value(s) out of range in column {name} (tot_identify.log."
                     "VALUE_MAX): check the column's unit and scale", source=source)


def validate_column(name: str, value: Any, n: int, *, source: str | None = None,
                    rows: Sequence[int] | None = None, row_label: str = "sample",
                    unit: tuple[str, float] | None = None) -> np.ndarray:
    """Check an optional column (``v``, ``surge``): 1-D, ``n`` samples, every value finite and
    of magnitude at most :data:`VALUE_MAX` (``unit``: as written in the file, with the factor
    to SI, for the message).

    Raises
    ------
    InvalidParameterError
        (:class:`InvalidFileError` when ``source`` names a file) naming the sample or row.
    """
    err = InvalidFileError if source else InvalidParameterError
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise err(name, type(value).__name__, "a 1-D array of real numbers",
                  source=source) from None
    if arr.ndim != 1 or arr.size != n:
        raise err(name, f"shape {arr.shape}", f"a 1-D array of {n} samples (as many as t)",
                  source=source)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        where = f"{row_label} {i if rows is None else rows[i]}"
        raise err(f"{name} at {where}", float(arr[i]), "a finite number",
                  detail=f"{bad.size} non-finite value(s) in column {name}", source=source)
    _check_range(name, arr, unit, lambda k: f"{row_label} {k if rows is None else rows[k]}",
                 err, source)
    return arr


def _parse_header(cells: list[str], path: str, line: int) -> dict[str, tuple[int, float, str]]:
    """Map each known column to (index, factor to SI, unit); raise on a malformed header."""
    found: dict[str, tuple[int, float, str]] = {}
    for j, cell in enumerate(cells):
        m = _HEADER_RE.match(cell)
        if not m:
            raise InvalidFileError(f"header column {j + 1}", cell.strip(),
                                   "'NAME [UNIT]', e.g. 't [s]'",
                                   detail=f"line {line}: every column names its unit in "
                                   "brackets", source=path)
        name, unit = m.group(1), m.group(2)
        if name in found:
            raise InvalidFileError(f"header column {j + 1}", cell.strip(), "a column name "
                                   "used once", detail=f"line {line}: {name!r} repeats",
                                   source=path)
        if name in _UNITS:
            if unit not in _UNITS[name]:
                raise InvalidFileError(f"unit of {name}", unit,
                                       f"one of {sorted(_UNITS[name])}",
                                       detail=f"line {line}", source=path)
            found[name] = (j, _UNITS[name][unit], unit)
        else:
            found[name] = (j, float("nan"), unit)
    missing = [c for c in ("t", "psi", "r") if c not in found]
    if missing:
        raise InvalidFileError("columns", sorted(found), "a header with t [s], psi [rad], "
                               "r [rad/s] and u [N m] or delta [rad]",
                               detail=f"missing {', '.join(missing)}", source=path)
    inputs = [c for c in ("u", "delta") if c in found]
    if len(inputs) != 1:
        raise InvalidFileError("input column", inputs or "none",
                               "exactly one of u [N m] (torque) or delta [rad] (rudder)",
                               source=path)
    return found


def load_log(path: str | Path) -> Log:
    """Read a log in the CSV format of this module's docstring (``docs/identification.md``).

    Raises
    ------
    InvalidFileError
        For a missing file, a header without the required columns or units, a row with the
        wrong number of cells, a value that is not a finite number, a time that does not
        increase, fewer than :data:`MIN_SAMPLES` rows, or an input that never changes; the
        message names the file and the line.
    """
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InvalidFileError("path", src, "an existing file", source=src) from None
    except UnicodeDecodeError as exc:
        raise InvalidFileError("encoding", "not UTF-8", "a UTF-8 text file",
                               detail=str(exc), source=src) from None
    except OSError as exc:
        raise InvalidFileError("path", src, "a readable file", detail=str(exc),
                               source=src) from None
    header: dict[str, tuple[int, float, str]] | None = None
    names: list[str] = []
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, cells in enumerate(csv.reader(text.splitlines()), start=1):
        if not cells or (len(cells) == 1 and not cells[0].strip()):
            continue
        if cells[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = _parse_header(cells, src, lineno)
            names = [c.strip() for c in cells]
            continue
        if len(cells) != len(names):
            raise InvalidFileError(f"line {lineno}", len(cells),
                                   f"{len(names)} cells, one per header column", source=src)
        vals = []
        for j, cell in enumerate(cells):
            try:
                vals.append(float(cell))
            except ValueError:
                raise InvalidFileError(f"{names[j]} at line {lineno}", cell.strip(),
                                       "a number", source=src) from None
        rows.append(vals)
        lines.append(lineno)
    if header is None:
        raise InvalidFileError("header", "none", "a header row such as "
                               "'t [s],psi [rad],r [rad/s],u [N m]'", source=src)
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    col = {}
    for key in ("t", "psi", "r", "u", "delta", *VELOCITY_COLUMNS):
        if key in header:
            j, factor, _ = header[key]
            col[key] = data[:, j] * factor
    kind = "torque" if "u" in col else "rudder"
    key_u = INPUT_KINDS[kind]
    t, psi, r, u = validate_arrays(col["t"], col["psi"], col["r"], col[key_u],
                                   source=src, rows=lines, row_label="line", input_name=key_u,
                                   input_unit=(header[key_u][2], header[key_u][1]),
                                   units={k: (header[k][2], header[k][1])
                                          for k in ("t", "psi", "r")})
    vel = {key: validate_column(key, col[key], t.size, source=src, rows=lines,
                                row_label="line", unit=(header[key][2], header[key][1]))
           if key in col else None for key in VELOCITY_COLUMNS}
    known = {"t", "psi", "r", "u", "delta", *VELOCITY_COLUMNS}
    extra = {names[j]: data[:, j] for key, (j, _, _) in header.items() if key not in known}
    return Log(t=t, psi=psi, r=r, u=u, input_kind=kind, name=p.stem, source=src, extra=extra,
               lines=tuple(lines), **vel)


def write_log(log: Log, path: str | Path) -> Path:
    """Write ``log`` in the CSV format of :func:`load_log` (SI units, full precision, the
    ``v`` and ``surge`` columns when logged, then the ``extra`` columns). Returns the path."""
    p = Path(path)
    col = log.input_column
    vel = [k for k in VELOCITY_COLUMNS if getattr(log, k) is not None]
    header = ["t [s]", "psi [rad]", "r [rad/s]", f"{col} [{_SI_UNIT[col]}]",
              *(f"{k} [{_SI_UNIT[k]}]" for k in vel), *log.extra]
    cols = [log.t, log.psi, log.r, log.u, *(getattr(log, k) for k in vel),
            *log.extra.values()]
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "w", newline="", encoding="utf-8") as fh:
        if log.source:
            fh.write("# " + " ".join(log.source.split()) + "\n")
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*cols, strict=True):
            w.writerow([repr(float(x)) for x in row])
    return p
