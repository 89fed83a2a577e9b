"""Tracking controllers for the time-optimal heading reference (paper Section 4, eq. 34-46).

Notation (paper): heading ``psi``, rate ``r``, reference ``psi_d, r_d, rdot_d``; errors
``e_psi = psi - psi_d``, ``e_r = r - r_d``; sliding surface (eq. 34)

``s = e_r + lambda e_psi``.

Equivalent control (eq. 37) with the estimates ``alpha_hat, a_hat, b_hat``:

``u = alpha_hat v + u_sw``,  ``v = -a_hat r|r| - b_hat r + rdot_d - lambda e_r``.

Switching laws: sign (eq. 38) ``u_sw = -K sign(s)``, its boundary-layer version (eq. 41)
``-K sat(s/phi)``, and the super-twisting law (eq. 39)
``u_sw = -K1 sqrt|s| sign(s) + w``, ``w' = -K2 sign(s)``.

Gains
-----
Substituting eq. 37 into eq. 36 with the true ``alpha, a, b`` gives, exactly,

``alpha s' = alpha (Delta_a r|r| + Delta_b r) + (alpha_hat - alpha) v + d + u_sw``   (*)

with ``Delta_a = a - a_hat``, ``Delta_b = b - b_hat``. With ``|alpha - alpha_hat| <= Omega``,
``|a - a_hat| <= Delta_a``, ``|b - b_hat| <= Delta_b``, ``|d| <= D`` (eq. 46), the reaching
condition ``s s' <= -eta |s|`` holds for every admissible plant if

``K >= (alpha_hat + Omega) (Delta_a r^2 + Delta_b |r| + eta) + Omega |v| + D``   (**)

(:func:`smc_gain`). The paper's eq. 44, ``K >= Omega |Delta_a |r| r + Delta_b r + eta| + D``
(with ``Omega = 0.2 alpha_hat`` in Section 5), differs in three ways: (i) the factor in front of
the hydrodynamic error is the *largest inertia* ``alpha_hat + Omega``, not the inertia error
``Omega``; (ii) it is a sum of magnitudes, not the magnitude of a signed sum (for ``r < 0`` the
printed terms cancel against ``eta``); (iii) the inertia error multiplies the commanded
acceleration ``v`` (the term ``Omega |v|`` is missing). :func:`paper_smc_gain` evaluates the
printed form for comparison. Neither bound includes the actuator: the reaching condition holds
only while ``|alpha_hat v + u_sw|`` stays inside the torque bounds.

For the super-twisting law, (*) reads ``s' = phi(t) + gamma u_sw`` with ``gamma = 1/alpha`` in
``[1/(alpha_hat + Omega), 1/(alpha_hat - Omega)]`` and the perturbation
``phi = Delta_a r|r| + Delta_b r + (alpha_hat/alpha - 1) v + d/alpha``. The integral term
absorbs ``phi`` itself; what the gains must dominate is its *rate* ``|phi'| <= C``. Levant's
sufficient condition (Levant 1993, Int. J. Control 58(6); 1998, Automatica 34(3): for unit
input gain ``k2 > C``, ``k1^2 >= 4 C (k2 + C)/(k2 - C)``), written dimensionally consistently
for the uncertain input gain ``gamma`` (substitute ``k_i = gamma K_i``), is
``Gamma_m K2 > C`` and ``K1^2 >= 4 C Gamma_M (Gamma_m K2 + C) / (Gamma_m^3 (Gamma_m K2 - C))``
(the factor ``Gamma_M / Gamma_m`` over the constant-``gamma`` case covers a time-varying
inertia); :func:`stsmc_gains` takes ``Gamma_m K2 = C + eta``, i.e. ``eta`` (rad/s^3) is the
margin of the integral channel over the perturbation rate. The reference torque jumps at the
bang/cruise switches (and ``d`` steps at 10 s and 15 s), so ``phi`` is not Lipschitz there:
those isolated jumps are absorbed in finite time, with a short ``|s|`` transient.
The paper's eq. 45 instead asks ``K2 >= D`` (a bound on ``d``, not on ``d'``; the paper's
own ``d = 4 sin 5t`` has ``|d'| = 20`` N m/s) and ``K1 >= Omega |...| / sqrt|s|``
(unbounded as ``s -> 0``); :func:`paper_stsmc_gains` evaluates it at a chosen ``|s|``.

Sampling and the actuator
-------------------------
A sampled controller is not the continuous law. The explicit (forward Euler) super-twisting
law has an unbounded gain ``K1/sqrt|s|`` at ``s = 0``: at 20 ms on the paper's plant it holds a
limit cycle of the full torque range in the hold. :class:`STSMC` therefore uses by default the
*implicit* discretisation (Brogliato, Polyakov, Efimov 2020, IEEE TAC 65(6)): the switching
term is evaluated at the predicted next ``s``, which solves a scalar equation in closed form;
with it the sample period bounds the effective gain and the limit cycle is gone
(``docs/control.md``). The sign SMC's boundary layer must be at least the jump of ``s`` in one
sample (:func:`sampled_boundary_layer`).

Every gain helper compares what it asks with what the actuator can give along the reference
(the headroom ``min(u_max - u_eq, u_eq - u_min)`` around the equivalent control ``u_eq``) and
warns (:class:`~tot_closedform.errors.ActuatorLimitWarning`) or raises
(:class:`~tot_closedform.errors.ActuatorLimitError`, ``on_excess="raise"``) when it asks more.
The derivations are in ``docs/control.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from tot_closedform.dynamics import damping, holding_torque
from tot_closedform.errors import (
    ActuatorLimitError,
    ActuatorLimitWarning,
    InvalidParameterError,
    check_positive,
)
from tot_closedform.model import YawModel

__all__ = [
    "Controller",
    "GainCheck",
    "STSMCGains",
    "SMC",
    "STSMC",
    "PID",
    "UncertaintyBounds",
    "sat",
    "smc_gain",
    "paper_smc_gain",
    "stsmc_gains",
    "paper_stsmc_gains",
    "perturbation_rate_bound",
    "sampled_boundary_layer",
    "smc_gain_check",
    "equivalent_control",
]


def _pos(name: str, value: float, strict: bool = False) -> float:
    return check_positive(name, value, strict=strict)


def _sign(x: float) -> float:
    """Signum of eq. 40 (0 at 0)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def sat(s: Any, phi: float) -> Any:
    """Boundary-layer saturation ``sat(s/phi)`` of eq. 41 (dimensionless, in [-1, 1]).

    Parameters
    ----------
    s : float or array
        Sliding variable (rad/s).
    phi : float
        Boundary-layer thickness (rad/s), ``> 0``.
    """
    phi = _pos("phi", phi, strict=True)
    if isinstance(s, float | int):
        x = s / phi
        return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
    return np.clip(np.asarray(s, dtype=float) / phi, -1.0, 1.0)


# ---------------------------------------------------------------------------- bounds and gains
@dataclass(frozen=True)
class UncertaintyBounds:
    """Bounds of eq. 46 (and the rate bounds the super-twisting design needs).

    Parameters
    ----------
    Omega : float
        ``|alpha - alpha_hat| <= Omega`` (kg m^2). The paper writes ``|alpha| <= Omega`` but
        uses ``Omega = 0.2 alpha_hat``, i.e. a bound on the *error*; so is it here.
    D : float
        ``|d| <= D`` (N m).
    Delta_a : float
        ``|a - a_hat| <= Delta_a`` (1/rad).
    Delta_b : float
        ``|b - b_hat| <= Delta_b`` (1/s).
    Omega_rate, Delta_a_rate, Delta_b_rate, D_rate : float
        Bounds on the time derivatives of the four errors (per second), 0 for constant offsets.
    """

    Omega: float = 0.0
    D: float = 0.0
    Delta_a: float = 0.0
    Delta_b: float = 0.0
    Omega_rate: float = 0.0
    Delta_a_rate: float = 0.0
    Delta_b_rate: float = 0.0
    D_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("Omega", "D", "Delta_a", "Delta_b", "Omega_rate", "Delta_a_rate",
                     "Delta_b_rate", "D_rate"):
            object.__setattr__(self, name, _pos(name, getattr(self, name)))

    @classmethod
    def relative(cls, model: YawModel, alpha: float = 0.2, a: float = 0.8, b: float = 0.8,
                 D: float = 0.0, D_rate: float = 0.0, omega: float = 0.0,
                 D_fraction: float | None = None) -> UncertaintyBounds:
        """Bounds from relative errors of ``model``'s own coefficients.

        The defaults are the relative sizes of the paper's Section 5 (20 % on ``alpha``, 80 %
        on ``a`` and ``b``) applied to *this* model, and no disturbance: a disturbance is
        declared, in the model's input units, by ``D`` (and ``D_rate``, its rate bound per
        second) or as a fraction of the actuator, ``D_fraction`` (``D = D_fraction *
        min(u_max, -u_min)``). The paper's ``D = 4`` N m, ``|d'| <= 20`` N m/s belong to the
        paper's vehicle: :func:`tot_control.scenarios.paper_bounds` passes them.

        ``omega`` (rad/s) bounds the frequency of time-varying errors (rates = bound * omega)."""
        om = _pos("omega", omega)
        for nm, v in (("alpha", alpha), ("a", a), ("b", b)):
            _pos(nm, v)
        if D_fraction is not None:
            frac = _pos("D_fraction", D_fraction)
            D = frac * min(model.u_max, -model.u_min)
        Om, Da, Db = alpha * model.alpha, a * abs(model.a), b * abs(model.b)
        return cls(Omega=Om, D=D, Delta_a=Da, Delta_b=Db, Omega_rate=Om * om,
                   Delta_a_rate=Da * om, Delta_b_rate=Db * om, D_rate=D_rate)

    @classmethod
    def from_plant(cls, plant: Any) -> UncertaintyBounds:
        """The tightest bounds of this form satisfied by a :class:`~tot_control.plant.Plant`."""
        m = plant.nominal
        Om, D, Da, Db = plant.bounds()
        return cls(Omega=Om, D=D, Delta_a=Da, Delta_b=Db,
                   Omega_rate=m.alpha * plant.alpha.max_relative_rate,
                   Delta_a_rate=abs(m.a) * plant.a.max_relative_rate,
                   Delta_b_rate=abs(m.b) * plant.b.max_relative_rate,
                   D_rate=plant.disturbance.rate_bound)


def _reference_samples(reference: Any, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    """``(r_d, rdot_d)`` sampled over a Trajectory (or taken from a ``(r, rdot)`` pair)."""
    if hasattr(reference, "at"):
        t = np.linspace(0.0, float(reference.duration), n)
        st = reference.at(t)
        return np.asarray(st.r, dtype=float), np.asarray(st.rdot, dtype=float)
    r, rdot = reference
    return np.atleast_1d(np.asarray(r, dtype=float)), np.atleast_1d(np.asarray(rdot, float))


def equivalent_control(model_hat: YawModel, r: Any, rdot: Any) -> Any:
    """Input that gives the acceleration ``rdot`` at rate ``r`` on the model (eq. 37 on the
    surface): ``alpha_hat rdot + holding_torque(r)`` (input units), i.e. ``alpha_hat v``."""
    return model_hat.alpha * rdot + holding_torque(r, model_hat.a, model_hat.b,
                                                   model_hat.alpha)


class GainCheck(NamedTuple):
    """What a gain asks of the actuator along the reference (input units)."""

    demand: float
    """Largest switching (or perturbation-cancelling) input the gain asks for."""
    headroom: float
    """Smallest ``min(u_max - u_eq, u_eq - u_min)`` along the reference (negative when the
    reference itself needs more than the actuator)."""

    @property
    def exceeds(self) -> bool:
        """True when the demand is more than the headroom."""
        return self.demand > self.headroom


def _headroom(model_hat: YawModel, reference: Any) -> float:
    rd, rdd = _reference_samples(reference)
    ueq = equivalent_control(model_hat, rd, rdd)
    return float(np.min(np.minimum(model_hat.u_max - ueq, ueq - model_hat.u_min)))


def _check_actuator(what: str, check: GainCheck, on_excess: str) -> None:
    if on_excess not in ("warn", "raise", "ignore"):
        raise InvalidParameterError("on_excess", on_excess, "'warn', 'raise' or 'ignore'")
    if not check.exceeds or on_excess == "ignore":
        return
    msg = (f"{what} asks for {check.demand:.4g} (input units) beyond the equivalent control, "
           f"but the actuator leaves only {check.headroom:.4g} along the reference: the "
           "reaching condition cannot hold where the command is clipped (derate the "
           "reference, lower eta or declare a smaller uncertainty)")
    if on_excess == "raise":
        raise ActuatorLimitError(what, check.demand, f"<= the actuator headroom "
                                 f"{check.headroom:.6g}", detail=msg)
    warnings.warn(msg, ActuatorLimitWarning, stacklevel=3)


def smc_gain(model_hat: YawModel, bounds: UncertaintyBounds, eta: float, reference: Any,
             r_margin: float = 0.0, *, on_excess: str = "warn") -> float:
    """Sufficient SMC gain ``K`` (input units), eq. (**) of the module docstring (corrected
    eq. 44).

    ``max`` over the reference of ``(alpha_hat + Omega)(Delta_a r^2 + Delta_b |r| + eta)
    + Omega |v| + D`` with ``r = |r_d| + r_margin`` and ``v = rdot_d - a_hat r_d|r_d| - b_hat r_d``
    (on the surface ``e_r ~ 0``). Everything comes from ``model_hat`` and ``bounds``.

    Parameters
    ----------
    model_hat : YawModel
        Estimated model.
    bounds : UncertaintyBounds
        Eq. 46 bounds.
    eta : float
        Reaching rate (rad/s^2), ``s s' <= -eta |s|``.
    reference : Trajectory or (r_d, rdot_d) arrays
        The reference to be tracked (rad/s, rad/s^2).
    r_margin : float
        Extra rate (rad/s) added to ``|r_d|`` to cover tracking errors.
    on_excess : {"warn", "raise", "ignore"}
        What to do when ``K`` exceeds the actuator's headroom along the reference
        (:func:`smc_gain_check`): an :class:`~tot_closedform.errors.ActuatorLimitWarning`, an
        :class:`~tot_closedform.errors.ActuatorLimitError`, or nothing.
    """
    eta = _pos("eta", eta)
    r_margin = _pos("r_margin", r_margin)
    rd, rdd = _reference_samples(reference)
    r = np.abs(rd) + r_margin
    v = rdd - damping(rd, model_hat.a, model_hat.b)
    am = model_hat.alpha + bounds.Omega
    k = am * (bounds.Delta_a * r * r + bounds.Delta_b * r + eta) + bounds.Omega * np.abs(v)
    K = float(np.max(k) + bounds.D)
    _check_actuator("the SMC gain K", GainCheck(K, _headroom(model_hat, reference)),
                    on_excess)
    return K


def smc_gain_check(model_hat: YawModel, K: float, reference: Any) -> GainCheck:
    """The SMC switching gain ``K`` against the actuator's headroom along the reference."""
    return GainCheck(_pos("K", K), _headroom(model_hat, reference))


def sampled_boundary_layer(model_hat: YawModel, bounds: UncertaintyBounds, K: float,
                           sample_time: float, margin: float = 1.5) -> float:
    """Boundary layer ``phi`` (rad/s) of eq. 41 for a controller sampled every ``sample_time``.

    Inside the layer the sampled loop is ``s_(k+1) ~ s_k (1 - h gamma K / phi)`` with
    ``gamma = 1/alpha <= 1/(alpha_hat - Omega)``; it decays without sign flips for
    ``phi >= h gamma_max K``. Returns ``margin`` times that (``docs/control.md``)."""
    h = _pos("sample_time", sample_time, strict=True)
    am = model_hat.alpha - bounds.Omega
    if not am > 0.0:
        raise InvalidParameterError("Omega", bounds.Omega, f"< alpha_hat = {model_hat.alpha}")
    return _pos("margin", margin, strict=True) * h * _pos("K", K) / am


def paper_smc_gain(bounds: UncertaintyBounds, eta: float, reference: Any) -> float:
    """The paper's eq. 44 as printed: ``max Omega |Delta_a |r| r + Delta_b r + eta| + D`` (N m).

    Kept for comparison only; it is not sufficient (see the module docstring)."""
    eta = _pos("eta", eta)
    rd, _ = _reference_samples(reference)
    k = bounds.Omega * np.abs(bounds.Delta_a * np.abs(rd) * rd + bounds.Delta_b * rd + eta)
    return float(np.max(k) + bounds.D)


def perturbation_rate_bound(model_hat: YawModel, bounds: UncertaintyBounds,
                            reference: Any) -> float:
    """Bound ``C`` (rad/s^3) on ``|phi'|``, the rate of the matched perturbation of (*).

    Evaluated on the sliding surface along the reference (``r = r_d``, ``r' = rdot_d``,
    ``e_r = 0``); there ``v`` is the reference torque divided by ``alpha_hat``, constant on
    each arc, so ``v' = 0`` except at the torque switches of the reference (isolated jumps,
    which no finite gain absorbs instantly; they show up as short ``|s|`` transients)::

        C = Delta_a_rate r^2 + 2 Delta_a |r| |rdot| + Delta_b_rate |r| + Delta_b |rdot|
            + eps_rate |v| + D_rate / alpha_min + D Omega_rate / alpha_min^2

    with ``alpha_min = alpha_hat - Omega`` and ``eps_rate = alpha_hat Omega_rate/alpha_min^2``.
    """
    rd, rdd = _reference_samples(reference)
    am = model_hat.alpha - bounds.Omega
    if not am > 0.0:
        raise InvalidParameterError("Omega", bounds.Omega, f"< alpha_hat = {model_hat.alpha}")
    r = np.abs(rd)
    v = np.abs(rdd - damping(rd, model_hat.a, model_hat.b))
    eps_rate = model_hat.alpha * bounds.Omega_rate / am**2
    c = (bounds.Delta_a_rate * r * r + 2.0 * bounds.Delta_a * r * np.abs(rdd)
         + bounds.Delta_b_rate * r + bounds.Delta_b * np.abs(rdd) + eps_rate * v)
    return float(np.max(c) + bounds.D_rate / am + bounds.D * bounds.Omega_rate / am**2)


class STSMCGains(NamedTuple):
    """Super-twisting gains (``docs/control.md``)."""

    K1: float
    """Gain of the ``sqrt|s|`` term (input units / sqrt(rad/s))."""
    K2: float
    """Gain of the integral term (input units / s)."""


def stsmc_gains(model_hat: YawModel, bounds: UncertaintyBounds, eta: float,
                reference: Any, *, on_excess: str = "warn") -> STSMCGains:
    """Sufficient super-twisting gains ``(K1, K2)`` (Levant's condition; corrected eq. 45).

    ``K2 = (C + eta)/Gamma_m`` (input units/s) and
    ``K1 = sqrt(4 C Gamma_M (Gamma_m K2 + C) / (Gamma_m^3 (Gamma_m K2 - C)))``
    (input units / sqrt(rad/s)), with ``C`` from :func:`perturbation_rate_bound`,
    ``Gamma_m = 1/(alpha_hat + Omega)``, ``Gamma_M = 1/(alpha_hat - Omega)``.

    The integral term converges to the matched perturbation, up to ``K_pert = (alpha_hat +
    Omega)(Delta_a r^2 + Delta_b |r|) + Omega |v| + D`` (the SMC gain with ``eta = 0``); when
    that exceeds the actuator's headroom along the reference, ``on_excess`` decides (as in
    :func:`smc_gain`). The sample period enters through :class:`STSMC`'s implicit
    discretisation, not through these continuous-time gains (``docs/control.md``).

    Parameters
    ----------
    eta : float
        Margin of the integral channel over the perturbation rate (rad/s^3), ``> 0``.
    on_excess : {"warn", "raise", "ignore"}
        See :func:`smc_gain`.
    """
    eta = _pos("eta", eta, strict=True)
    C = perturbation_rate_bound(model_hat, bounds, reference)
    gm = 1.0 / (model_hat.alpha + bounds.Omega)
    gM = 1.0 / (model_hat.alpha - bounds.Omega)
    K2 = (C + eta) / gm
    K1 = math.sqrt(4.0 * C * gM * (gm * K2 + C) / (gm**3 * (gm * K2 - C)))
    pert = smc_gain(model_hat, bounds, 0.0, reference, on_excess="ignore")
    _check_actuator("the perturbation the ST-SMC integral must cancel",
                    GainCheck(pert, _headroom(model_hat, reference)), on_excess)
    return STSMCGains(K1, K2)


def paper_stsmc_gains(bounds: UncertaintyBounds, eta: float, reference: Any,
                      s_level: float) -> tuple[float, float]:
    """The paper's eq. 45 as printed, with ``|s|`` set to ``s_level`` (rad/s):
    ``K1 = max Omega |Delta_a |r| r + Delta_b r + eta| / sqrt(s_level)``, ``K2 = D``."""
    s_level = _pos("s_level", s_level, strict=True)
    K = paper_smc_gain(bounds, eta, reference) - bounds.D
    return K / math.sqrt(s_level), bounds.D


# ---------------------------------------------------------------------------- controllers
class Controller(Protocol):
    """What :func:`tot_control.simulate.simulate` needs from a controller."""

    model_hat: YawModel
    lam: float

    def initial_state(self) -> tuple[float, ...]:
        """Internal state at the start (e.g. the super-twisting integral)."""
        ...

    def update(self, state: tuple[float, ...], psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, tuple[float, ...]]:
        """One sample: return ``(u_cmd, s, next_state)``; ``dt`` is the sample period (s)."""
        ...


def _check_common(model_hat: Any, lam: float) -> float:
    if not isinstance(model_hat, YawModel):
        raise InvalidParameterError("model_hat", model_hat, "a YawModel")
    return _pos("lam", lam, strict=True)


@dataclass(frozen=True)
class SMC:
    """Sliding-mode tracking controller, eq. 37 with eq. 38 (sign) or eq. 41 (boundary layer).

    Parameters
    ----------
    model_hat : YawModel
        Estimated model (``alpha_hat, a_hat, b_hat``; torque bounds for reference only).
    lam : float
        Surface slope ``lambda`` of eq. 34 (1/s), ``> 0``.
    K : float
        Switching gain (N m), ``>= 0``; see :func:`smc_gain`.
    phi : float or None
        Boundary-layer thickness (rad/s) of eq. 41; ``None`` uses the sign function (eq. 38).
    """

    model_hat: YawModel
    lam: float
    K: float
    phi: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", _check_common(self.model_hat, self.lam))
        object.__setattr__(self, "K", _pos("K", self.K))
        if self.phi is not None:
            object.__setattr__(self, "phi", _pos("phi", self.phi, strict=True))

    @property
    def name(self) -> str:
        return "SMC-sign" if self.phi is None else "SMC-sat"

    def initial_state(self) -> tuple[float, ...]:
        return ()

    def update(self, state: tuple[float, ...], psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, tuple[float, ...]]:
        er = r - r_d
        s = er + self.lam * (psi - psi_d)
        if self.phi is None:
            sw = _sign(s)
        else:
            x = s / self.phi
            sw = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
        return equivalent_control(self.model_hat, r, rdot_d - self.lam * er) - self.K * sw, s, \
            state


@dataclass(frozen=True)
class STSMC:
    """Super-twisting sliding-mode controller, eq. 37 with eq. 39.

    ``u = alpha_hat v - K1 sqrt|s| sign(s) + w``, ``w' = -K2 sign(s)``, ``w(0) = 0``, sampled
    every ``dt`` with either discretisation (``docs/control.md``):

    - ``"implicit"`` (default; Brogliato, Polyakov, Efimov 2020): with ``g = 1/alpha_hat``,
      the predicted ``z = s_k + dt g w_k`` and ``k1 = dt g K1``, ``k2 = dt^2 g K2``, the next
      ``s`` solves ``s + k1 sqrt|s| sign(s) + k2 sign(s) = z``: ``s = 0`` with
      ``sign(s) := z/k2`` when ``|z| <= k2``, else ``sqrt|s| = (-k1 + sqrt(k1^2 + 4(|z| -
      k2)))/2``; then ``w_(k+1) = w_k - dt K2 sign(s)`` and ``u_sw = -K1 sqrt|s| sign(s) +
      w_(k+1)``. The switching term is bounded by what one sample can use, so the sampled
      loop has no discretisation limit cycle.
    - ``"explicit"``: forward Euler, ``u_sw = -K1 sqrt|s_k| sign(s_k) + w_k``,
      ``w_(k+1) = w_k - dt K2 sign(s_k)`` (the textbook sampled form; it limit-cycles when
      ``dt`` is not small against the gains).

    Parameters
    ----------
    model_hat : YawModel
        Estimated model; its torque bounds are used by the anti-windup.
    lam : float
        Surface slope of eq. 34 (1/s).
    K1 : float
        N m / sqrt(rad/s), ``>= 0``.
    K2 : float
        N m / s, ``>= 0``.
    antiwindup : bool
        Freeze ``w`` while the command is beyond a torque bound and ``-K2 sign(s)`` would push
        it further out (conditional integration). Default True.
    discretization : {"implicit", "explicit"}
        How the sampled law is computed (see above). Default ``"implicit"``.
    """

    model_hat: YawModel
    lam: float
    K1: float
    K2: float
    antiwindup: bool = True
    discretization: str = "implicit"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", _check_common(self.model_hat, self.lam))
        object.__setattr__(self, "K1", _pos("K1", self.K1))
        object.__setattr__(self, "K2", _pos("K2", self.K2))
        if self.discretization not in ("implicit", "explicit"):
            raise InvalidParameterError("discretization", self.discretization,
                                        "'implicit' or 'explicit'")

    @property
    def name(self) -> str:
        return "ST-SMC" if self.discretization == "implicit" else "ST-SMC (explicit)"

    def initial_state(self) -> tuple[float, ...]:
        return (0.0,)

    def update(self, state: tuple[float, ...], psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, tuple[float, ...]]:
        m = self.model_hat
        (w,) = state
        er = r - r_d
        s = er + self.lam * (psi - psi_d)
        if self.discretization == "explicit":
            sg = _sign(s)
            usw = -self.K1 * math.sqrt(abs(s)) * sg + w
            dw = -self.K2 * sg * dt
        else:
            g = 1.0 / m.alpha
            k1 = dt * g * self.K1
            k2 = dt * dt * g * self.K2
            z = s + dt * g * w
            if abs(z) <= k2:  # the predicted s reaches 0 within the sample
                sg = z / k2 if k2 > 0.0 else 0.0
                root = 0.0
            else:
                root = 0.5 * (-k1 + math.sqrt(k1 * k1 + 4.0 * (abs(z) - k2)))
                sg = 1.0 if z > 0.0 else -1.0
            dw = -self.K2 * sg * dt
            usw = -self.K1 * root * sg + w
        base = equivalent_control(m, r, rdot_d - self.lam * er) + usw
        implicit = self.discretization == "implicit"
        u = base + dw if implicit else base
        if self.antiwindup and ((u > m.u_max and dw > 0.0) or (u < m.u_min and dw < 0.0)):
            dw = 0.0
            u = base
        return u, s, (w + dw,)


@dataclass(frozen=True)
class PID:
    """PID heading controller (baseline), optionally with the reference torque as feedforward.

    ``u = u_ff - Kp e_psi - Ki int e_psi dt - Kd e_r`` with ``e_psi = psi - psi_d``,
    ``e_r = r - r_d`` (derivative on the measured rate); ``u_ff`` is
    ``alpha_hat (rdot_d - a_hat r_d|r_d| - b_hat r_d)`` if ``feedforward`` else 0. The integral
    is frozen while the command is saturated in the direction it would grow.

    Parameters
    ----------
    model_hat : YawModel
        Estimated model (feedforward and torque bounds).
    Kp : float
        N m/rad. ``Ki`` N m/(rad s). ``Kd`` N m s/rad. All ``>= 0``.
    lam : float
        Only used to report the sliding variable ``s`` of eq. 34 for comparison (1/s).
    feedforward : bool
        Add the nominal-model reference torque. Default False (pure PID).
    """

    model_hat: YawModel
    Kp: float
    Ki: float
    Kd: float
    lam: float = 1.0
    feedforward: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", _check_common(self.model_hat, self.lam))
        for n in ("Kp", "Ki", "Kd"):
            object.__setattr__(self, n, _pos(n, getattr(self, n)))

    @classmethod
    def pole_placement(cls, model_hat: YawModel, omega: float, lam: float = 1.0,
                       feedforward: bool = False) -> PID:
        """Triple closed-loop pole at ``-omega`` (rad/s) for the model linearised at ``r = 0``,
        ``alpha psi'' = alpha b psi' + u``: ``Kd = alpha (3 omega + b)``, ``Kp = 3 alpha
        omega^2``, ``Ki = alpha omega^3``."""
        om = _pos("omega", omega, strict=True)
        al = model_hat.alpha
        kd = al * (3.0 * om + model_hat.b)
        if kd < 0.0:
            raise InvalidParameterError("omega", omega, f">= -b/3 = {-model_hat.b / 3}")
        return cls(model_hat, Kp=3.0 * al * om**2, Ki=al * om**3, Kd=kd, lam=lam,
                   feedforward=feedforward)

    @property
    def name(self) -> str:
        return "PID+FF" if self.feedforward else "PID"

    def initial_state(self) -> tuple[float, ...]:
        return (0.0,)

    def update(self, state: tuple[float, ...], psi: float, r: float, psi_d: float, r_d: float,
               rdot_d: float, dt: float) -> tuple[float, float, tuple[float, ...]]:
        m = self.model_hat
        (ie,) = state
        ep = psi - psi_d
        er = r - r_d
        ff = equivalent_control(m, r_d, rdot_d) if self.feedforward else 0.0
        u = ff - self.Kp * ep - self.Ki * ie - self.Kd * er
        die = ep * dt
        # integral term is -Ki*ie: growing ie lowers u
        if (u > m.u_max and die < 0.0) or (u < m.u_min and die > 0.0):
            die = 0.0
        return u, er + self.lam * ep, (ie + die,)
