"""The fitted model's trajectory over one log (:class:`FittedTrajectory`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tot_closedform.errors import DivergenceError, InvalidParameterError, check_times
from tot_closedform.model import YawModel
from tot_closedform.trajectory import Phase, TrajectoryState
from tot_numeric.verify import resimulate

__all__ = ["FittedTrajectory", "hold_phases", "hold_switch_times", "unwrap_heading",
           "within_log"]


def hold_switch_times(ts: np.ndarray, u: np.ndarray) -> tuple[float, ...]:
    """Times (s, from the start) at which a logged zero-order-hold input ``u`` changes."""
    k = np.flatnonzero(np.diff(u[:-1]) != 0.0) + 1
    return tuple(float(ts[i]) for i in k)


def hold_phases(ts: np.ndarray, u: np.ndarray, r: np.ndarray, psi: np.ndarray
                ) -> tuple[Phase, ...]:
    """One ``"hold"`` :class:`~tot_closedform.trajectory.Phase` per run of constant logged
    input ``u`` over the samples ``ts`` (s), with the rate ``r`` and heading ``psi`` at its
    ends."""
    starts = [0, *(int(i) + 1 for i in np.flatnonzero(np.diff(u[:-1]) != 0.0))]
    ends = [*starts[1:], ts.size - 1]
    return tuple(
        Phase("hold", float(ts[i]), float(ts[j] - ts[i]), float(u[i]), float(r[i]),
              float(r[j]), float(psi[i]), float(psi[j]))
        for i, j in zip(starts, ends, strict=True))


def within_log(t: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Query times ``t`` (s from the start) clipped to the log's span ``[0, ts[-1]]``.

    Raises
    ------
    InvalidParameterError
        For a time that is not finite or outside the span (beyond rounding): the input is
        unknown there.
    """
    span = max(ts[-1], 1.0) * 1e-12
    if t.size and not (np.all(np.isfinite(t)) and t.min() >= -span
                       and t.max() <= ts[-1] + span):
        raise InvalidParameterError("t", float(t[np.argmax(
            ~np.isfinite(t) | (t < -span) | (t > ts[-1] + span))]),
            f"in [0, {ts[-1]!r}] s (the log's span)")
    return np.clip(t, 0.0, ts[-1])


def unwrap_heading(t: np.ndarray, psi: np.ndarray, r: np.ndarray) -> np.ndarray:
    """A continuous heading from a wrapped (or already continuous) one (rad).

    Each step ``psi[k+1] - psi[k]`` is replaced by the one of its ``2 pi`` aliases closest to
    the step the logged rate predicts, ``(t[k+1] - t[k]) (r[k] + r[k+1]) / 2``: right as long as
    the heading noise plus the trapezoid's error stay below ``pi`` per sample (always, for a
    log sampled fast enough to fit). An unwrapped heading comes back unchanged."""
    step = np.diff(psi)
    pred = np.diff(t) * 0.5 * (r[1:] + r[:-1])
    alias = step - 2.0 * np.pi * np.round((step - pred) / (2.0 * np.pi))
    out = np.empty_like(psi)
    out[0] = psi[0]
    out[1:] = psi[0] + np.cumsum(alias)
    # keep the logged digits where nothing was unwrapped
    same = np.concatenate([[True], np.cumsum(alias != step) == 0])
    out[same] = psi[same]
    return out


@dataclass(frozen=True, eq=False)
class FittedTrajectory:
    """The fitted model simulated over one log from the fitted initial state under the logged
    input (zero-order hold): the trajectory interface of ``docs/api.md``.

    Times are relative to the log's first sample (``t_start`` in the log's own clock). The
    states come from CasADi's CVODES (relative and absolute tolerance 1e-12,
    :func:`tot_numeric.verify.resimulate`), independent of the NLP's discretisation.

    Attributes
    ----------
    model : YawModel
        The fitted model (its input is ``input_sign * u``).
    input_sign : int
        +1, or -1 when the model's input is the logged input negated.
    t_start : float
        The log's first sample time (s, the log's clock).
    sample_times : (N,) ndarray
        Sample times (s, from the start).
    u : (N,) ndarray
        The logged input (its own units and sign), held from each sample to the next.
    psi, r : (N,) ndarray
        The fitted heading (rad, continuous) and yaw rate (rad/s) at the samples.
    name : str
        The log's name.
    """

    model: YawModel
    input_sign: int
    t_start: float
    sample_times: np.ndarray
    u: np.ndarray
    psi: np.ndarray
    r: np.ndarray
    name: str = ""

    @classmethod
    def simulate(cls, model: YawModel, input_sign: int, t: np.ndarray, u: np.ndarray,
                 psi0: float, r0: float, name: str = "") -> FittedTrajectory:
        """Integrate ``model`` over the log's samples ``t`` (s) under the input ``u``."""
        t = np.asarray(t, dtype=float)
        u = np.asarray(u, dtype=float)
        xs = resimulate(model, psi0, r0, np.diff(t), input_sign * u[:-1])
        psi = np.concatenate([[psi0], xs[:, 0]])
        r = np.concatenate([[r0], xs[:, 1]])
        for arr in (psi, r):
            if not np.all(np.isfinite(arr)):
                raise DivergenceError("the re-simulation of the fitted model is not finite")
        rel = t - t[0]
        return cls(model=model, input_sign=int(input_sign), t_start=float(t[0]),
                   sample_times=rel, u=u, psi=psi, r=r, name=name)

    @property
    def duration(self) -> float:
        """The log's length (s)."""
        return float(self.sample_times[-1])

    @cached_property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s, from the start) at which the logged input changes."""
        return hold_switch_times(self.sample_times, self.u)

    @cached_property
    def phases(self) -> tuple[Phase, ...]:
        """One ``"hold"`` phase per run of constant logged input (``u`` in the log's units)."""
        return hold_phases(self.sample_times, self.u, self.r, self.psi)

    def at(self, t: float | np.ndarray) -> TrajectoryState:
        """State at time(s) ``t`` (s from the start), vectorised.

        Inside the log exact (CVODES from the preceding sample under its held input); ``u``
        is the logged input and ``rdot`` the model's acceleration under it. Outside
        ``[0, duration)`` the boundary state is held, as for every manoeuvre result
        (``docs/api.md``): before the start the first sample's ``(psi, r)`` with the first
        logged input, from the end on the last sample's with the last logged input, both with
        ``rdot = 0``.

        Raises
        ------
        InvalidParameterError
            A NaN or infinite time.
        """
        tq = check_times(t)
        ts = self.sample_times
        flat = tq.ravel()
        k = np.clip(np.searchsorted(ts, flat, side="right") - 1, 0, ts.size - 2)
        dt = flat - ts[k]
        before = flat < 0.0
        after = flat >= ts[-1]
        psi = self.psi[k].copy()
        r = self.r[k].copy()
        todo = (dt > 0.0) & ~(before | after)
        if np.any(todo):
            # one CVODES chain over the samples with the query times inserted
            grid = np.union1d(ts, flat[todo])
            g = np.clip(np.searchsorted(ts, grid[:-1], side="right") - 1, 0, ts.size - 2)
            xs = resimulate(self.model, self.psi[0], self.r[0], np.diff(grid),
                            self.input_sign * self.u[g])
            pos = np.searchsorted(grid, flat[todo]) - 1
            psi[todo] = xs[pos, 0]
            r[todo] = xs[pos, 1]
        uq = self.u[k]
        psi[before], r[before], uq[before] = self.psi[0], self.r[0], self.u[0]
        psi[after], r[after], uq[after] = self.psi[-1], self.r[-1], self.u[-1]
        rdot = np.asarray(self.model.f(r, self.input_sign * uq), dtype=float)
        rdot[before | after] = 0.0
        shape = tq.shape
        return TrajectoryState(psi.reshape(shape), r.reshape(shape), rdot.reshape(shape),
                               uq.reshape(shape))
