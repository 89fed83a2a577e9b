"""The paper's three-period long move (Section 3.4, eq. 10-33), errata corrected.

:func:`paper_trajectory` accelerates with full torque to a cruise rate ``r1`` below the
terminal rate, cruises at ``r1`` with the holding torque, and brakes with the opposite full
torque, with the switch times of eq. 31-33; a short move raises
:class:`~tot_closedform.errors.ShortMoveError`, as the paper prescribes. With the errata
corrected this is the minimum-time solution of the rate-limited problem: it equals
``tot_closedform.plan(model, psi0, psi3, r0, r3, r_max=r1)`` (``docs/errata.md``, "The
construction against the exact planner").

The result, :class:`PaperTrajectory`, offers the suite's trajectory interface
(``docs/api.md``): ``duration``, ``switch_times`` relative to the start, ``phases`` with their
durations stored exactly, and a vectorised ``at(t)`` (``t`` in s from the start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameterError, ShortMoveError, check_finite, check_times
from ..model import YawModel
from ..trajectory import Phase, TrajectoryState, phase_kind
from .equations import (
    Array,
    _need_a,
    cruise_rate,
    decel_time,
    delta2,
    delta4,
    dpsi3_star,
    is_long_move,
    psi1_star,
    psi_accel,
    psi_cruise,
    psi_decel,
    psi_decel_tan,
    r_accel,
    r_decel,
    r_decel_tan,
    rdot_accel,
    rdot_decel,
    rdot_decel_tan,
    t1_star,
    t2_time,
    t3_time,
    u_cruise,
)

__all__ = ["PaperTrajectory", "paper_trajectory"]


@dataclass(frozen=True)
class PaperTrajectory:
    """The paper's three-period long move (Section 3.4, eq. 10-33), errata corrected.

    Accelerate with full torque from ``r0`` to the cruise rate ``r1`` (eq. 10-12, 23-26),
    cruise at ``r1`` with the holding torque (eq. 13-15, A11 corrected), brake with the opposite
    full torque to ``r3`` (eq. 16-18 / A16-A20 if ``Delta >= 0``, A22-A26 corrected if
    ``Delta < 0``), switch times by eq. 31-33. Negative moves use Appendix B (corrected).

    Attributes
    ----------
    model : YawModel
        The vehicle.
    psi0, psi3 : float
        Start and target heading (rad).
    r0, r3 : float
        Start and final yaw rate (rad/s, signed; of the move's sign or zero).
    r1 : float
        Cruise rate (rad/s, signed like the move).
    duration : float
        Arrival time (s from the start): the sum of the phase durations.
    switch_times : tuple of float
        Times (s, **relative to the start**) at which the torque changes: the end of the
        acceleration and the end of the cruise (one of them is absent when ``r0`` or ``r3``
        equals ``r1``, the acceleration or the braking then has zero duration).
    phases : tuple of Phase
        The acceleration, the cruise and the braking (the phases of non-zero duration; kinds
        ``"bang+"``, ``"hold"``, ``"bang-"`` for a positive move, roles ``"accelerate"``,
        ``"cruise"``, ``"brake"``; ``docs/api.md``), each with its
        duration stored exactly: the acceleration's from eq. 23-24 (``t1* - t0``), the
        cruise's from eq. 32 (``(psi3 - psi1* - dpsi3*)/r1*``), the braking's from eq. 33's
        last term (or its atan form).
    t0 : float
        Start time on the paper's clock (s, absolute; eq. 19-20).
    t1, t2, t3 : float
        End of acceleration, start of braking and arrival (s, **absolute**, on the paper's
        clock starting at ``t0``), eq. 31-33. ``t3 - t0`` is ``duration`` up to rounding.
    psi1_star : float
        Heading at the end of the acceleration (rad, absolute, eq. 25).
    dpsi3_star : float
        Heading change of the braking (rad, eq. 27-30 or their atan/log forms).
    psi2 : float
        Heading at the start of the braking (rad, eq. 14 at ``t2``).
    domain : int
        +1 (Appendix A, ``psi3 >= psi0``) or -1 (Appendix B).
    branch : str
        ``"log"`` (``Delta >= 0``, A16-A20) or ``"tan"`` (``Delta < 0``, A22-A26) braking.
    u_accel, u_cruise, u_brake : float
        Torques of the three periods (N m); ``u_cruise`` is the holding torque.
    """

    model: YawModel
    psi0: float
    psi3: float
    r0: float
    r3: float
    r1: float
    duration: float
    switch_times: tuple[float, ...]
    phases: tuple[Phase, ...]
    t0: float
    t1: float
    t2: float
    t3: float
    psi1_star: float
    dpsi3_star: float
    psi2: float
    domain: int
    branch: str
    u_accel: float
    u_cruise: float
    u_brake: float

    def at(self, t: Array) -> TrajectoryState:
        """State at time(s) ``t`` (s from the start), vectorised over numpy arrays.

        The acceleration is eq. 10-12 (A4-A8, corrected), the cruise eq. 13-15 (A11
        corrected), the braking eq. 16-18 / A16-A20 (corrected) or A22-A26 (corrected),
        evaluated on a clock that starts at the manoeuvre (no digits lost to a large ``t0``).
        As :meth:`tot_closedform.Trajectory.at` does, the boundary states are held outside
        ``[0, duration)``: ``(psi0, r0)`` before the start and ``(psi3, r3)`` from the end on,
        with ``rdot = 0`` and the holding torque of that rate (``docs/api.md``).

        Returns
        -------
        TrajectoryState
            ``psi`` (rad), ``r`` (rad/s), ``rdot`` (rad/s^2), ``u`` (N m), arrays shaped like
            ``t``.

        Raises
        ------
        InvalidParameterError
            A NaN or infinite time.
        """
        m, d = self.model, self.domain
        tt = check_times(t)
        psi, r, rd, u = (np.empty_like(tt) for _ in range(4))
        cruise = next(p for p in self.phases if p.role == "cruise")  # a long move has one
        t1, t2 = cruise.t_start, cruise.t_end  # relative start and end of the cruise (s)
        pieces = (
            (tt < 0.0, None),
            ((tt >= 0.0) & (tt < t1), "accelerate"),
            ((tt >= t1) & (tt < t2), "cruise"),
            ((tt >= t2) & (tt < self.duration), "brake"),
            (tt >= self.duration, None),
        )
        for i, (sel, kind) in enumerate(pieces):
            if not sel.any():
                continue
            x = tt[sel]
            if kind is None:  # held boundary state
                rb, pb = (self.r0, self.psi0) if i == 0 else (self.r3, self.psi3)
                psi[sel], r[sel], rd[sel] = pb, rb, 0.0
                u[sel] = m.holding_torque(rb)
            elif kind == "accelerate":
                psi[sel] = psi_accel(x, m, self.psi0, self.r0, 0.0, d)
                r[sel] = r_accel(x, m, self.r0, 0.0, d)
                rd[sel] = rdot_accel(x, m, self.r0, 0.0, d)
                u[sel] = self.u_accel
            elif kind == "cruise":
                psi[sel] = psi_cruise(x, self.r1, self.psi1_star, t1)
                r[sel], rd[sel], u[sel] = self.r1, 0.0, self.u_cruise
            else:
                fns = ((psi_decel, r_decel, rdot_decel) if self.branch == "log"
                       else (psi_decel_tan, r_decel_tan, rdot_decel_tan))
                psi[sel] = fns[0](x, m, self.psi2, self.r1, t2, d)
                r[sel] = fns[1](x, m, self.r1, t2, d)
                rd[sel] = fns[2](x, m, self.r1, t2, d)
                u[sel] = self.u_brake
        return TrajectoryState(psi, r, rd, u)


def paper_trajectory(model: YawModel, psi0: float, psi3: float, r0: float = 0.0,
                     r3: float = 0.0, *, r1: float, t0: float = 0.0) -> PaperTrajectory:
    """The paper's long-move construction (Section 3.4, eq. 10-33) with the cruise at ``r1``.

    Parameters
    ----------
    model : YawModel
        The vehicle (needs ``a < 0``: the paper's closed forms divide by ``a``).
    psi0, psi3 : float
        Start and target heading (rad). ``psi3 >= psi0`` is a positive move (Appendix A),
        ``psi3 < psi0`` a negative one (Appendix B, corrected).
    r0, r3 : float, optional
        Start and final yaw rate (rad/s), of the move's sign (or zero) and
        ``|r0|, |r3| <= |r1|``.
    r1 : float
        Keyword only: the cruise rate magnitude (rad/s), ``0 < |r1| <`` the terminal rate of
        the move's direction (a signed value must have the move's sign); the ``r_max`` of the
        equivalent ``plan(model, psi0, psi3, r0, r3, r_max=r1)``. Erratum 13-15/A9: the paper
        cruises at the terminal rate itself, where ``t1*`` is infinite.
    t0 : float, optional
        Keyword only: the start time on the paper's clock (s); only the absolute ``t1, t2, t3``
        of the result depend on it.

    Returns
    -------
    PaperTrajectory

    Raises
    ------
    ShortMoveError
        The corrected long-move test ``psi3 - psi1* > dpsi3*`` fails (``<`` for a negative
        move): no cruise of positive duration fits.
    InvalidParameterError
        ``r1`` at or beyond the terminal rate, boundary rates outside the paper's one-sign
        domain or above ``|r1|``, non-finite input, ``a = 0``.
    """
    psi0 = check_finite("psi0", psi0)
    psi3 = check_finite("psi3", psi3)
    r0 = check_finite("r0", r0)
    r3 = check_finite("r3", r3)
    t0 = check_finite("t0", t0)
    r1 = check_finite("r1", r1)
    _need_a(model)
    domain = 1 if psi3 >= psi0 else -1
    if r1 < 0.0 and domain > 0:
        raise InvalidParameterError("r1", r1, "> 0 (a magnitude, or signed like the move) "
                                    "for a positive move psi3 >= psi0")
    r1s = cruise_rate(model, r1, domain)  # validates 0 < |r1| < terminal rate
    for name, val in (("r0", r0), ("r3", r3)):
        if domain * val < 0.0 or abs(val) > abs(r1s):
            raise InvalidParameterError(
                name, val, f"in [0, {r1s!r}] rad/s" if domain > 0 else f"in [{r1s!r}, 0] rad/s",
                detail="the paper's construction stays in one sign domain (Appendix A or B) "
                       "and accelerates to, then brakes from, the cruise rate r1")
    # eq. 25 (an absolute heading; evaluated on the manoeuvre's clock, t0 = 0, so that a late
    # paper clock t0 costs no digits: psi1* does not depend on t0)
    p1 = psi1_star(model, r1s, psi0, r0, 0.0, domain)
    d3 = dpsi3_star(model, r1s, r3, domain)  # eq. 27-30 (or the atan forms)
    if not is_long_move(psi0, psi3, p1, d3, domain):
        raise ShortMoveError(psi0, psi3, p1, d3, r1s)
    # the durations, each from its own term of eq. 23-33 (t0 cancels: eq. 23 with eq. 24)
    dur_acc = t1_star(model, r1s, r0, 0.0, domain)
    dur_cru = t2_time(0.0, psi3, p1, d3, r1s)  # eq. 32's (psi3 - psi1* - dpsi3*)/r1*
    dur_brk = decel_time(model, r1s, r3, domain)  # eq. 33's last term
    t1 = t1_star(model, r1s, r0, t0, domain)  # eq. 31/23, absolute
    t2 = t2_time(t1, psi3, p1, d3, r1s)  # eq. 32
    t3 = t3_time(t2, model, r1s, r3, domain)  # eq. 33
    psi2 = float(psi_cruise(dur_acc + dur_cru, r1s, p1, dur_acc))  # eq. 14 at t2
    u_acc = model.u_max if domain == 1 else model.u_min
    u_brk = model.u_min if domain == 1 else model.u_max
    u_cru = u_cruise(model, r1s)
    phases = []
    t = 0.0
    for role, dur, u, rs, re, ps, pe in (
            ("accelerate", dur_acc, u_acc, r0, r1s, psi0, p1),
            ("cruise", dur_cru, u_cru, r1s, r1s, p1, psi2),
            ("brake", dur_brk, u_brk, r1s, r3, psi2, psi2 + d3)):
        if dur > 0.0:
            phases.append(Phase(phase_kind(u, model.u_min, model.u_max), t, dur, u, rs, re, ps,
                                pe, role))
            t += dur
    D = delta2(model) if domain == 1 else delta4(model)
    return PaperTrajectory(
        model=model, psi0=psi0, psi3=psi3, r0=r0, r3=r3, r1=r1s, duration=t,
        switch_times=tuple(p.t_end for p in phases[:-1]), phases=tuple(phases), t0=t0, t1=t1,
        t2=t2, t3=t3, psi1_star=p1, dpsi3_star=d3, psi2=psi2, domain=domain,
        branch="log" if D >= 0.0 else "tan", u_accel=u_acc, u_cruise=u_cru, u_brake=u_brk)
