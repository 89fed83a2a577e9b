"""The decoupled yaw model of an underwater vehicle (paper eq. 4-7), see ``docs/model.md``.

``psi' = r``, ``r' = a r|r| + b r + (u + d)/alpha`` with ``alpha = Iz - N_rdot > 0``,
``a = N_|r|r / alpha <= 0`` (quadratic damping), ``b = N_r / alpha`` (linear damping, ``<= 0``; or
anti-damping ``b > 0`` of a vehicle unstable in straight running, when ``a < 0`` and full torque
stops every rate: ``b^2/(4|a|) < min(c_max, -c_min)``) and the torque ``u`` in
``[u_min, u_max]``, ``u_min < 0 < u_max``. This module is the single definition
of the model: every package of the suite imports it from here (its right-hand side is
:func:`tot_closedform.dynamics.yaw_acceleration`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .actuator import Actuator
from .dynamics import holding_torque, yaw_acceleration
from .errors import InvalidFileError, InvalidParameterError, OutOfRangeError, check_finite

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["BRAKE_MARGIN_MIN", "COEFFICIENT_RANGE", "TORQUE_RATIO_MAX", "VEHICLE_DIR",
           "TorqueOrder", "YawModel", "check_anti_damping", "load_vehicle", "terminal_rate",
           "vehicle_names"]

VEHICLE_DIR = Path(__file__).with_name("vehicles")
_OUT_OF_RANGE_MODEL = ("the range the closed-form planner supports in double precision "
                       "(docs/planner.md)")

COEFFICIENT_RANGE = (1e-50, 1e50)
"""Supported magnitudes of the model's derived numbers (``docs/planner.md``, "Supported
ranges"): ``c_max = u_max/alpha`` and ``-c_min`` (rad/s^2), ``|a|`` (1/rad) and ``|b|`` (1/s)
where non-zero, and the finite terminal rates (rad/s). Products of up to six such numbers, the
most any intermediate quantity of the planner forms, stay inside double precision."""

TORQUE_RATIO_MAX = 1e12
"""Largest supported ratio of the torque bounds, ``max(u_max/-u_min, -u_min/u_max)``: beyond
it the weaker torque's rates (its terminal rate) drown in the rounding of the stronger one's
(``docs/planner.md``, "Supported ranges")."""

BRAKE_MARGIN_MIN = 1e-6
"""With anti-damping ``b > 0``: smallest supported brake margin ``1 - b^2/(4|a| c_brake)``,
``c_brake = min(c_max, -c_min)``. At the rate ``b/(2|a|)`` the weaker brake decelerates by only
the margin times ``c_brake``, a difference of numbers of size ``c_brake`` that double precision
holds to ``eps c_brake``: below this margin the arcs through that rate lose more than ~1e-10
relative (``docs/planner.md``, "Supported ranges")."""


def check_anti_damping(name: str, a: float, b: float, c_max: float, c_min: float) -> None:
    """Check that anti-damping ``b > 0`` (1/s) leaves a model whose brake stops every rate.

    With ``b > 0`` the braking torque ``c < 0`` (rad/s^2) on positive rates gives
    ``r' = a r^2 + b r + c``, largest at ``r = b/(2|a|)`` where it is ``b^2/(4|a|) + c``: every
    rate is stopped iff ``a < 0`` and ``b^2/(4|a|) < |c|``, for both braking directions
    (``docs/model.md``, "Anti-damping"), i.e. ``b < 2 sqrt(|a| min(c_max, -c_min))``.

    Raises
    ------
    InvalidParameterError
        Named ``name``, with ``b``, the bound ``b^2/(4|a|)`` it gives and the torque it must
        stay below.
    """
    c_brake = min(c_max, -c_min)
    if a < 0.0:
        b_max = 2.0 * math.sqrt(-a) * math.sqrt(c_brake)
        if b < b_max:
            return
        half = 0.5 * b
        raise InvalidParameterError(
            name, b, f"<= 0 1/s, or > 0 (anti-damping) with b^2/(4|a|) < min(c_max, -c_min), "
            f"i.e. b < 2 sqrt(|a| min(c_max, -c_min)) = {b_max:.6g} 1/s",
            f"here b^2/(4|a|) = {half * (half / -a):.6g} rad/s^2 is not below min(c_max, "
            f"-c_min) = {c_brake:.6g} rad/s^2: near the rate b/(2|a|) = {half / -a:.6g} rad/s "
            "the anti-damping outweighs the weaker brake, which then cannot stop the rate "
            "(docs/model.md)")
    raise InvalidParameterError(
        name, b, "<= 0 1/s when a = 0", "with a = 0 (no quadratic damping) nothing bounds the "
        "rate: the anti-damping b r outgrows any torque (docs/model.md)")


def terminal_rate(a: float, b: float, c: float) -> float:
    """Positive root of ``a r^2 + b r + c = 0`` for ``a <= 0 < c`` (rad/s).

    Parameters
    ----------
    a : float
        Quadratic coefficient (1/rad), ``<= 0``.
    b : float
        Linear coefficient (1/s): ``<= 0`` (damping), or ``> 0`` (anti-damping) with ``a < 0``.
    c : float
        Torque per unit inertia (rad/s^2), ``> 0``.

    Returns
    -------
    float
        ``2c / (-b + sqrt(b^2 - 4ac))`` for ``b <= 0``, ``(b + sqrt(b^2 - 4ac)) / (-2a)`` for
        ``b > 0`` (rad/s): the same root, each form free of cancellation on its side, with
        ``sqrt`` written as ``hypot`` so that ``b^2`` and ``4ac`` cannot overflow; exact in the
        limit ``a -> 0`` (``-c/b``); ``inf`` when ``a = 0 <= b`` (no root: the rate grows
        without bound).
    """
    h = math.hypot(b, 2.0 * math.sqrt(-a) * math.sqrt(c))
    if b > 0.0 and a < 0.0:
        return (b + h) / (-2.0 * a)
    den = h - b
    return math.inf if den == 0.0 else 2.0 * c / den


class TorqueOrder:
    """The model in the canonical frame of one torque order (``docs/planner.md``).

    The planner solves every manoeuvre as "full torque ``cu > 0``, then ``cd < 0``": for the
    order ``u_max`` first directly (``sign = +1``), for ``u_min`` first in the mirrored frame
    ``r -> -r``, ``u -> -u`` (``sign = -1``). Built once per model.

    Attributes
    ----------
    sign : float
        ``+1`` (``u_max`` first) or ``-1`` (``u_min`` first, mirrored).
    a, b : float
        The model's damping coefficients (1/rad, 1/s); the mirror leaves them unchanged.
    cu, cd : float
        First and second torque per unit inertia in the frame (rad/s^2), ``cu > 0 > cd``.
    r_up : float
        Terminal rate of the first torque in the frame (rad/s, ``> 0``; ``inf`` if none).
    r_down : float
        Terminal rate of the second torque in the frame (rad/s, ``< 0``; ``-inf`` if none).
    mu : float
        ``sqrt(b^2/4 - a cu)`` (1/s): the first arc's Riccati rate (``docs/arcs.md``).
    u_acc, u_brk : float
        The two torques in the original frame (N m).
    rest_offset : float or None
        The heading (rad) a long rest-to-rest move needs beyond ``r_up sigma``, computed by
        the planner on first use.
    """

    __slots__ = ("a", "b", "cd", "cu", "mu", "r_down", "r_up", "rest_offset", "sign", "u_acc",
                 "u_brk")

    def __init__(self, sign: float, a: float, b: float, cu: float, cd: float, r_up: float,
                 r_down: float, u_acc: float, u_brk: float) -> None:
        self.sign = sign
        self.a = a
        self.b = b
        self.cu = cu
        self.cd = cd
        self.r_up = r_up
        self.r_down = r_down
        self.mu = math.sqrt(0.25 * b * b - a * cu)
        self.u_acc = u_acc
        self.u_brk = u_brk
        self.rest_offset: float | None = None


def _derived_field() -> Any:
    return field(init=False, repr=False, compare=False)


@dataclass(frozen=True)
class YawModel:
    """Decoupled yaw dynamics (paper eq. 4-6), SI units; see ``docs/model.md``.

    Parameters
    ----------
    Iz : float
        Rigid-body yaw moment of inertia (kg m^2), ``> 0``.
    N_rdot : float
        Added-inertia derivative (kg m^2); ``alpha = Iz - N_rdot`` must be positive.
    N_r : float
        Linear yaw damping (kg m^2/s), ``<= 0``; or ``> 0`` (anti-damping: unstable in straight
        running) when ``N_rr < 0`` and ``b^2/(4|a|) < min(c_max, -c_min)`` (``docs/model.md``).
    N_rr : float
        Quadratic yaw damping ``N_|r|r`` (kg m^2), ``<= 0`` (erratum to eq. 6,
        ``docs/errata.md``).
    u_max, u_min : float
        Torque bounds (N m), ``u_min < 0 < u_max``.
    name : str, optional
        A label (vehicle name); not used in any computation.
    actuator : Actuator, optional
        What stands between a controller's command and the input ``u``
        (:class:`~tot_closedform.actuator.Actuator`: sign, command limits, lag, rate limit,
        delay). ``None`` (default): an ideal actuator, the command is the input. The planner
        (:func:`~tot_closedform.plan`) always plans for the ideal actuator; the controllers and
        the numeric solvers use this one (``docs/model.md``, "The actuator").
    speed : float, optional
        The surge speed (m/s, ``> 0``) the model describes (a model identified from logs: the
        logged speed); ``None`` if unknown.
    braking_fraction : float, optional
        The fraction (in ``(0, 1]``) of this model's brake that the vehicle has been verified
        to follow to rest: the default ``braking_fraction`` of
        :class:`tot_control.TimeOptimalAutopilot` on this model
        (:func:`tot_control.tune_braking_fraction` on an identified coupled vehicle,
        ``docs/autopilot.md`` section 9). ``None`` (default): not verified, the autopilot's own
        default (0.9).

    Attributes
    ----------
    alpha : float
        Total yaw inertia ``Iz - N_rdot`` (kg m^2), eq. 6.
    a : float
        Quadratic coefficient ``N_|r|r / alpha`` (1/rad), eq. 6 (corrected).
    b : float
        Linear coefficient ``N_r / alpha`` (1/s), eq. 6; ``> 0`` for an unstable vehicle.
    c_max, c_min : float
        ``u_max / alpha`` and ``u_min / alpha`` (rad/s^2); ``c_min < 0``.
    terminal_rate_max : float
        Positive terminal yaw rate under ``u_max`` (rad/s); ``inf`` if ``a = b = 0``.
    terminal_rate_min : float
        Negative terminal yaw rate under ``u_min`` (rad/s); ``-inf`` if ``a = b = 0``.

    Raises
    ------
    InvalidParameterError
        A number that is not finite, of the wrong sign, or ``alpha <= 0``; ``b > 0`` with
        ``a = 0`` or ``b^2/(4|a|) >= min(c_max, -c_min)`` (a brake that cannot stop every rate).
    OutOfRangeError
        A derived number (``c_max``, ``-c_min``, non-zero ``|a|``, ``|b|``, a finite
        terminal rate) outside :data:`COEFFICIENT_RANGE`, torque bounds more than
        :data:`TORQUE_RATIO_MAX` apart, or with ``b > 0`` a brake margin below
        :data:`BRAKE_MARGIN_MIN`.
    """

    Iz: float
    N_rdot: float
    N_r: float
    N_rr: float
    u_max: float
    u_min: float
    name: str = ""
    actuator: Actuator | None = None
    speed: float | None = None
    braking_fraction: float | None = None
    # derived numbers, computed once (the planner reads them on every plan)
    alpha: float = _derived_field()
    a: float = _derived_field()
    b: float = _derived_field()
    c_max: float = _derived_field()
    c_min: float = _derived_field()
    terminal_rate_max: float = _derived_field()
    terminal_rate_min: float = _derived_field()
    _order_max_first: TorqueOrder = _derived_field()
    _order_min_first: TorqueOrder = _derived_field()

    def __post_init__(self) -> None:
        for name in ("Iz", "N_rdot", "N_r", "N_rr", "u_max", "u_min"):
            object.__setattr__(self, name, check_finite(name, getattr(self, name)))
        if not isinstance(self.name, str):
            raise InvalidParameterError("name", self.name, "a string (a label)")
        if not self.Iz > 0.0:  # a rigid body's inertia; N_rdot may take alpha anywhere > 0
            raise InvalidParameterError("Iz", self.Iz, "> 0 kg m^2 (rigid-body inertia)")
        if not self.Iz - self.N_rdot > 0.0:
            raise InvalidParameterError(
                "alpha", self.Iz - self.N_rdot, "> 0 (alpha = Iz - N_rdot)"
            )
        if self.N_rr > 0.0:
            raise InvalidParameterError("N_rr", self.N_rr, "<= 0 (quadratic damping)")
        if not self.u_max > 0.0:
            raise InvalidParameterError("u_max", self.u_max, "> 0 N m")
        if not self.u_min < 0.0:
            raise InvalidParameterError("u_min", self.u_min, "< 0 N m")
        self._check_actuator_and_speed()
        alpha = self.Iz - self.N_rdot
        a, b = self.N_rr / alpha, self.N_r / alpha
        c_max, c_min = self.u_max / alpha, self.u_min / alpha
        if b > 0.0:
            check_anti_damping("b = N_r/alpha", a, b, c_max, c_min)
        lo, hi = COEFFICIENT_RANGE
        for name, v, unit, zero_ok in (("c_max = u_max/alpha", c_max, "rad/s^2", False),
                                       ("-c_min = -u_min/alpha", -c_min, "rad/s^2", False),
                                       ("|a| = |N_rr|/alpha", -a, "1/rad", True),
                                       ("|b| = |N_r|/alpha", abs(b), "1/s", True)):
            if not ((zero_ok and v == 0.0) or lo <= v <= hi):
                raise OutOfRangeError(
                    name, v, f"{'0 or ' if zero_ok else ''}in [{lo:g}, {hi:g}] {unit}",
                    "the range the closed-form planner supports in double precision "
                    "(docs/planner.md)")
        if b > 0.0:
            margin = 1.0 - (0.5 * b / math.sqrt(-a) / math.sqrt(min(c_max, -c_min))) ** 2
            if not margin >= BRAKE_MARGIN_MIN:
                raise OutOfRangeError(
                    "1 - b^2/(4|a| min(c_max, -c_min))", margin,
                    f">= {BRAKE_MARGIN_MIN:g} (the brake margin of anti-damping b > 0)",
                    _OUT_OF_RANGE_MODEL)
        ratio = max(c_max / -c_min, -c_min / c_max)
        if not ratio <= TORQUE_RATIO_MAX * (1.0 + 1e-12):  # (to rounding of the bounds)
            raise OutOfRangeError(
                "u_max/-u_min" if c_max > -c_min else "-u_min/u_max", ratio,
                f"at most {TORQUE_RATIO_MAX:g}", "the range the closed-form planner supports "
                "in double precision (docs/planner.md)")
        r_hi = terminal_rate(a, b, c_max)
        r_lo = -terminal_rate(a, b, -c_min)
        for name, v in (("terminal_rate_max", r_hi), ("-terminal_rate_min", -r_lo)):
            if math.isfinite(v) and not lo <= v <= hi:
                raise OutOfRangeError(name, v, f"inf or in [{lo:g}, {hi:g}] rad/s",
                                      "the range the closed-form planner supports in double "
                                      "precision (docs/planner.md)")
        for name, v in (("alpha", alpha), ("a", a), ("b", b), ("c_max", c_max),
                        ("c_min", c_min), ("terminal_rate_max", r_hi),
                        ("terminal_rate_min", r_lo)):
            object.__setattr__(self, name, v)
        object.__setattr__(self, "_order_max_first", TorqueOrder(
            1.0, a, b, c_max, c_min, r_hi, r_lo, self.u_max, self.u_min))
        object.__setattr__(self, "_order_min_first", TorqueOrder(
            -1.0, a, b, -c_min, -c_max, -r_lo, -r_hi, self.u_min, self.u_max))

    def _check_actuator_and_speed(self) -> None:
        act = self.actuator
        if act is not None:
            if not isinstance(act, Actuator):
                raise InvalidParameterError("actuator", act, "a tot_closedform.Actuator or "
                                            "None (ideal)")
            ib = act.input_bounds()
            tol = 1e-12 * max(abs(self.u_max), abs(self.u_min))
            if ib is not None and not (ib[0] <= self.u_min + tol and self.u_max - tol <= ib[1]):
                raise InvalidParameterError(
                    "actuator", act.describe(), f"command limits whose inputs (sign x limits "
                    f"= [{ib[0]:.6g}, {ib[1]:.6g}]) contain the model's bounds "
                    f"[{self.u_min:.6g}, {self.u_max:.6g}]",
                    detail="the model cannot plan with more input than the actuator gives")
        if self.speed is not None:
            v = check_finite("speed", self.speed)
            if not v > 0.0:
                raise InvalidParameterError("speed", v, "> 0 m/s, or None if unknown")
            object.__setattr__(self, "speed", v)
        if self.braking_fraction is not None:
            beta = check_finite("braking_fraction", self.braking_fraction)
            if not 0.0 < beta <= 1.0:
                raise InvalidParameterError("braking_fraction", beta,
                                            "in (0, 1], or None if not verified")
            object.__setattr__(self, "braking_fraction", beta)

    @property
    def command_bounds(self) -> tuple[float, float]:
        """The command interval ``(c_min, c_max)`` (command units): the actuator's limits, or
        the input bounds mapped through its sign (the input bounds for an ideal actuator)."""
        if self.actuator is None:
            return self.u_min, self.u_max
        return self.actuator.command_bounds(self.u_min, self.u_max)

    def with_actuator(self, actuator: Actuator | None) -> YawModel:
        """The same model with ``actuator`` (``None``: ideal)."""
        return replace(self, actuator=actuator)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_coefficients(
        cls, a: float, b: float, alpha: float, u_max: float, u_min: float, name: str = "",
        *, actuator: Actuator | None = None, speed: float | None = None,
        braking_fraction: float | None = None
    ) -> YawModel:
        """Build from the reduced coefficients of eq. 5-6.

        Parameters
        ----------
        a : float
            Quadratic damping coefficient (1/rad), ``<= 0``.
        b : float
            Linear damping coefficient (1/s), ``<= 0``; or ``> 0`` (anti-damping) when
            ``a < 0`` and ``b^2/(4|a|) < min(u_max, -u_min)/alpha`` (``docs/model.md``).
        alpha : float
            Total yaw inertia (kg m^2), ``> 0``.
        u_max, u_min : float
            Torque bounds (N m), ``u_min < 0 < u_max``.
        name : str, optional
            A label.
        actuator : Actuator, optional
            The actuator (``None``: ideal).
        speed : float, optional
            The surge speed the model describes (m/s).
        braking_fraction : float, optional
            The verified fraction of the brake (:attr:`braking_fraction`).
        """
        a = check_finite("a", a)
        b = check_finite("b", b)
        alpha = check_finite("alpha", alpha)
        if a > 0.0:
            raise InvalidParameterError("a", a, "<= 0 (quadratic damping coefficient)")
        if not alpha > 0.0:
            raise InvalidParameterError("alpha", alpha, "> 0 kg m^2")
        if b > 0.0:
            u_max = check_finite("u_max", u_max)
            u_min = check_finite("u_min", u_min)
            if u_max > 0.0 > u_min:  # (else the constructor names the bound)
                check_anti_damping("b", a, b, u_max / alpha, u_min / alpha)
        return cls(Iz=alpha, N_rdot=0.0, N_r=b * alpha, N_rr=a * alpha,
                   u_max=u_max, u_min=u_min, name=name, actuator=actuator, speed=speed,
                   braking_fraction=braking_fraction)

    @classmethod
    def paper(cls) -> YawModel:
        """The vehicle of the paper's Section 5 (``rho = 1031``, ``L = 1.67``, +-30 N m)."""
        return load_vehicle("paper")

    @classmethod
    def from_toml(cls, path: str | Path) -> YawModel:
        """Read a vehicle file (format: ``docs/model.md``, examples in
        ``tot_closedform/vehicles/*.toml``).

        Raises
        ------
        InvalidFileError
            The file is not valid TOML or not a valid vehicle (see :meth:`from_mapping`); the
            message starts with the file's path.
        OSError
            The file cannot be read.
        """
        with open(path, "rb") as fh:
            try:
                data = _toml.load(fh)
            except _toml.TOMLDecodeError as exc:
                raise InvalidFileError("file", str(path), "valid TOML", str(exc),
                                       source=str(path)) from None
        return cls.from_mapping(data, default_name=Path(path).stem, source=str(path))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], default_name: str = "",
                     source: str | None = None) -> YawModel:
        """Build from the content of a vehicle file, validated strictly.

        Parameters
        ----------
        data : mapping
            Top-level keys ``name``, ``description``, ``source``, ``commit`` (strings),
            ``surge_speed`` (m/s, :attr:`speed`), ``braking_fraction``
            (:attr:`braking_fraction`), the table ``model`` with exactly one
            parameter set: hydrodynamic ``Iz, N_rdot, N_r, N_rr`` or reduced ``a, b, alpha``,
            plus ``u_max, u_min``, and optionally the table ``actuator``
            (:meth:`Actuator.from_mapping`; ``docs/model.md``).
        default_name : str, optional
            The name when ``data`` has none.
        source : str, optional
            Where ``data`` came from (a file path): every error message starts with it.

        Raises
        ------
        InvalidFileError
            An unknown key (the message names it, the expected keys and the closest one), a
            missing key, both parameter sets, a value that is not a number (booleans and
            strings are not), a ``model`` that is not a table, or a value the model rejects.
        """
        if not isinstance(data, Mapping):
            raise InvalidFileError("file", data, "a table of keys", source=source)
        coupled = sorted({"coefficients", "operating"} & set(data.keys()))
        if coupled and "model" not in data:
            raise InvalidFileError(
                coupled[0], None, "", source=source,
                message=f"this is a coupled-vehicle file (it has [{'], ['.join(coupled)}] and "
                "no [model] table), not a yaw-model file: read it with "
                "tot_vehicle.Vehicle.from_toml (the tot-bench options that take a coupled "
                "vehicle); a yaw-model file has a [model] table with "
                f"{_describe_sets()}")
        _check_keys(data.keys(), _TOP_KEYS, "the top level", source)
        for key in ("name", "description", "source", "commit"):
            if key in data and not isinstance(data[key], str):
                raise InvalidFileError(key, data[key], "a string", source=source)
        speed = None
        if "surge_speed" in data:
            speed = _number(data, "surge_speed", "m/s", source)
        beta = None
        if "braking_fraction" in data:
            beta = _number(data, "braking_fraction", "a fraction in (0, 1]", source)
        actuator = None
        if "actuator" in data:
            actuator = Actuator.from_mapping(data["actuator"], source=source)
        if "model" not in data:
            raise InvalidFileError("model", None, "a [model] table", source=source,
                                   message="no [model] table: a vehicle file needs one, with "
                                   f"{_describe_sets()}")
        m = data["model"]
        if not isinstance(m, Mapping):
            raise InvalidFileError("model", m, f"a table [model] with {_describe_sets()}",
                                   source=source)
        _check_keys(m.keys(), _HYDRO | _REDUCED | _BOUNDS, "[model]", source)
        keys = set(m.keys())
        hydro, reduced = keys & _HYDRO, keys & _REDUCED
        if hydro and reduced:
            raise InvalidFileError(
                "model", sorted(keys), "one parameter set", source=source,
                message=f"[model] gives both parameter sets (hydrodynamic "
                        f"{', '.join(sorted(hydro))} and reduced {', '.join(sorted(reduced))}): "
                        f"give exactly one, {_describe_sets()}")
        needed = (_REDUCED if reduced else _HYDRO) | _BOUNDS
        missing = [k for k in _ORDER if k in needed - keys]
        if missing:
            kind = "reduced" if reduced else "hydrodynamic"
            raise InvalidFileError(
                "model", sorted(keys), f"all of {', '.join(k for k in _ORDER if k in needed)}",
                source=source,
                message=f"[model] is missing {', '.join(missing)}: a {kind} model needs "
                        f"{', '.join(k for k in _ORDER if k in needed)}")
        v = {k: _number(m, k, _UNITS[k], source) for k in needed}
        name = str(data.get("name", default_name))
        try:
            if reduced:
                return cls.from_coefficients(v["a"], v["b"], v["alpha"], v["u_max"],
                                             v["u_min"], name=name, actuator=actuator,
                                             speed=speed, braking_fraction=beta)
            return cls(Iz=v["Iz"], N_rdot=v["N_rdot"], N_r=v["N_r"], N_rr=v["N_rr"],
                       u_max=v["u_max"], u_min=v["u_min"], name=name, actuator=actuator,
                       speed=speed, braking_fraction=beta)
        except InvalidParameterError as exc:
            if source is None:
                raise
            raise InvalidFileError(exc.name, exc.value, exc.allowed, exc.detail,
                                   source=source) from None

    def to_toml(self, path: str | Path | None = None, *, comments: Any = (),
                description: str = "", source: str = "") -> str:
        """The model as a vehicle file that :meth:`from_toml` reads back to the same model
        (the hydrodynamic set ``Iz, N_rdot, N_r, N_rr`` the model stores, ``repr`` of each
        float: exact; the reduced ``a, b, alpha`` as a comment), with the actuator (an
        ``[actuator]`` table), the speed (``surge_speed``) and the verified braking fraction
        (``braking_fraction``) when set; ``comments`` become
        ``#`` lines first. Written to ``path`` when given; returns the text."""
        def q(text: str) -> str:  # a TOML basic string (JSON's escapes are valid TOML)
            import json

            return json.dumps(str(text), ensure_ascii=False)

        lines = [f"# {' '.join(str(c).split())}" for c in comments]
        lines.append(f"name = {q(self.name)}")
        if description:
            lines.append(f"description = {q(description)}")
        if source:
            lines.append(f"source = {q(source)}")
        if self.speed is not None:
            lines.append(f"surge_speed = {self.speed!r}")
        if self.braking_fraction is not None:
            lines.append("# the fraction of the brake the vehicle was verified to follow "
                         "(the autopilot's default)")
            lines.append(f"braking_fraction = {self.braking_fraction!r}")
        lines += ["", "[model]", f"# a = {self.a!r} 1/rad, b = {self.b!r} 1/s, "
                  f"alpha = {self.alpha!r}"]
        lines += [f"{k} = {float(getattr(self, k))!r}" for k in ("Iz", "N_rdot", "N_r", "N_rr",
                                                                   "u_max", "u_min")]
        if self.actuator is not None:
            lines += ["", *self.actuator.toml_lines()]
        text = "\n".join(lines) + "\n"
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    # ------------------------------------------------------------------ dynamics
    def f(self, r: Any, u: Any, d: Any = 0.0) -> Any:
        """Yaw acceleration ``r' = a r|r| + b r + (u + d)/alpha`` (rad/s^2), eq. 5.

        :func:`tot_closedform.dynamics.yaw_acceleration` with this model's coefficients: floats,
        numpy arrays (broadcast) and CasADi expressions alike; ``r`` in rad/s, ``u`` and the
        disturbance ``d`` in N m."""
        if isinstance(r, list | tuple):
            r = np.asarray(r, dtype=float)
        return yaw_acceleration(r, u, self.a, self.b, self.alpha, d)

    def holding_torque(self, r: Any) -> Any:
        """Torque (N m) that holds the yaw rate ``r`` (rad/s) constant:
        ``-alpha (a r|r| + b r)``.

        This, not 0, is the torque during the cruise of a rate-limited TOT
        (``docs/structure.md``)."""
        if isinstance(r, list | tuple):
            r = np.asarray(r, dtype=float)
        return holding_torque(r, self.a, self.b, self.alpha)

    def derated(self, k: float) -> YawModel:
        """The same vehicle with both torque bounds scaled by ``k`` in (0, 1].

        Planning with a derated model leaves a tracking controller ``(1 - k)`` of the torque
        range as headroom."""
        k = check_finite("k", k)
        if not 0.0 < k <= 1.0:
            raise InvalidParameterError("k", k, "in (0, 1]")
        return replace(self, u_max=self.u_max * k, u_min=self.u_min * k)

    def mirrored(self) -> YawModel:
        """The model seen with ``r -> -r``, ``u -> -u``: torque bounds swapped and negated (an
        actuator's sign flipped too, so that a command means the same thing)."""
        act = self.actuator
        return replace(self, u_max=-self.u_min, u_min=-self.u_max,
                       actuator=None if act is None else act.replace(sign=-act.sign))


# ---------------------------------------------------------------------------- vehicle files
_TOP_KEYS = frozenset({"name", "description", "source", "commit", "surge_speed",
                       "braking_fraction", "model", "actuator"})
_HYDRO = frozenset({"Iz", "N_rdot", "N_r", "N_rr"})
_REDUCED = frozenset({"a", "b", "alpha"})
_BOUNDS = frozenset({"u_max", "u_min"})
_ORDER = ("Iz", "N_rdot", "N_r", "N_rr", "a", "b", "alpha", "u_max", "u_min")
_UNITS = {"Iz": "kg m^2", "N_rdot": "kg m^2", "N_r": "kg m^2/s", "N_rr": "kg m^2",
          "a": "1/rad", "b": "1/s", "alpha": "kg m^2", "u_max": "N m", "u_min": "N m"}


def _describe_sets() -> str:
    return ("either the hydrodynamic Iz, N_rdot, N_r, N_rr or the reduced a, b, alpha, plus "
            "u_max, u_min")


def _check_keys(keys: Any, allowed: frozenset[str], where: str, source: str | None) -> None:
    for key in keys:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InvalidFileError(
                str(key), None, "", source=source,
                message=f"unknown key {key!r} in {where}: expected "
                        f"{', '.join(k for k in (*_ORDER, *sorted(_TOP_KEYS)) if k in allowed)}"
                        f"{hint}")


def _number(table: Mapping[str, Any], key: str, unit: str, source: str | None) -> float:
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InvalidFileError(key, v, f"a number ({unit})",
                               "booleans and strings are not numbers", source=source)
    if not math.isfinite(v):
        raise InvalidFileError(key, v, f"a finite number ({unit})", source=source)
    return float(v)


def vehicle_names() -> list[str]:
    """Names of the bundled vehicle presets (``tot_closedform/vehicles/*.toml``)."""
    return sorted(p.stem for p in VEHICLE_DIR.glob("*.toml"))


def load_vehicle(name_or_path: str | Path) -> YawModel:
    """Load a bundled preset by name (see :func:`vehicle_names`) or a TOML file by path.

    Raises
    ------
    InvalidParameterError
        ``name_or_path`` is neither a preset name nor a path ending in ``.toml``.
    InvalidFileError
        The file is malformed (see :meth:`YawModel.from_mapping`).
    """
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = VEHICLE_DIR / f"{name_or_path}.toml"
        if not p.exists():
            raise InvalidParameterError("vehicle", str(name_or_path),
                                        f"one of {vehicle_names()} or a path to a .toml file")
    return YawModel.from_toml(p)
