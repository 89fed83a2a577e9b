"""The coupled vehicle: :class:`Vehicle` (coefficients, actuator, presets, validation).

The model, its units and sign conventions are derived in ``docs/vehicle.md``; the equations are
written once in :mod:`tot_vehicle.dynamics`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tot_closedform.actuator import Actuator
from tot_closedform.errors import InvalidFileError, InvalidParameterError, check_finite

from .dynamics import COEFFICIENT_NAMES, PARAMETER_NAMES, derivatives, mass_matrix

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["PRESET_DIR", "U0_MAX", "U0_MIN", "Vehicle", "VehicleState", "preset_names"]

PRESET_DIR = Path(__file__).with_name("vehicles")

# sign rules a physical vehicle obeys (docs/vehicle.md, "Validation"): name -> (test, allowed)
U0_MIN, U0_MAX = 1e-3, 100.0
"""The cruise speeds (m/s) a :class:`Vehicle` accepts."""

_SIGN_RULES: dict[str, tuple[Any, str]] = {
    "m": (lambda x: x > 0.0, "> 0 kg"),
    "Iz": (lambda x: x > 0.0, "> 0 kg m^2"),
    "X_uu": (lambda x: x < 0.0, "< 0 kg/m (surge drag; straight running needs it)"),
    "Y_vv": (lambda x: x <= 0.0, "<= 0 kg/m (quadratic sway damping)"),
    "Y_uv": (lambda x: x <= 0.0, "<= 0 kg/m (linear sway damping per unit surge speed)"),
    "N_rr": (lambda x: x <= 0.0, "<= 0 kg m^2 (quadratic yaw damping)"),
    "N_ur": (lambda x: x <= 0.0, "<= 0 kg m (linear yaw damping per unit surge speed)"),
    "N_uud": (lambda x: x != 0.0, "!= 0 kg/rad (the rudder must give a yaw moment)"),
}


class VehicleState(NamedTuple):
    """State of the coupled vehicle (floats, or arrays from a simulation's ``at``)."""

    surge: Any
    """Surge velocity (m/s)."""
    v: Any = 0.0
    """Sway velocity (m/s)."""
    r: Any = 0.0
    """Yaw rate (rad/s)."""
    psi: Any = 0.0
    """Heading (rad)."""
    x: Any = 0.0
    """Earth-frame position along ``psi = 0`` (m)."""
    y: Any = 0.0
    """Earth-frame position along ``psi = pi/2`` (m)."""
    delta: Any = 0.0
    """Rudder angle (rad)."""


@dataclass(frozen=True)
class Vehicle:
    """A vehicle of the coupled surge-sway-yaw model (SI units, SNAME notation).

    Parameters
    ----------
    m, Iz, x_g : float
        Mass (kg), yaw inertia (kg m^2), longitudinal position of the centre of gravity (m).
    X_udot, X_uu, X_vr, X_rr : float
        Surge added mass (kg), drag ``X_u|u|`` (kg/m), added-mass cross terms (kg, kg m).
    Y_vdot, Y_rdot, Y_vv, Y_rr, Y_uv, Y_ur, Y_uud : float
        Sway added masses (kg, kg m), quadratic damping ``Y_v|v|`` (kg/m), ``Y_r|r|`` (kg m),
        linear damping per unit speed ``Y_uv`` (kg/m), ``Y_ur`` (kg), rudder force ``Y_uu delta``
        (kg/(m rad)).
    N_vdot, N_rdot, N_vv, N_rr, N_uv, N_ur, N_uud : float
        Yaw added inertias (kg m, kg m^2), quadratic damping ``N_v|v|`` (kg), ``N_r|r|``
        (kg m^2), linear ``N_uv`` (kg, the Munk moment), ``N_ur`` (kg m), rudder moment
        ``N_uu delta`` (kg/rad). ``N_uud < 0`` for a stern rudder: a negative rudder angle gives
        a positive yaw moment.
    U0 : float
        Cruise (straight running) speed (m/s), ``> 0``.
    delta_max : float
        Rudder limit (rad), in ``(0, pi/2)``.
    X_prop : float or None
        Constant trim thrust (N); ``None`` (default) gives ``-X_uu U0|U0|``, straight running
        at ``U0``. The speed falls in a turn.
    actuator : tot_closedform.Actuator or None
        The fin between the rudder command and the rudder angle ``delta``: its sign (the angle
        is ``sign`` x the command), lag, rate limit (rad/s) and delay; command limits, when
        given, must not exceed ``delta_max``. ``None`` (default): the rudder follows its
        command at once (``docs/vehicle.md``, "The actuator").
    name, source, description : str
        Label, provenance of the numbers (publication, repository and commit) and a summary.
    """

    m: float
    Iz: float
    x_g: float
    X_udot: float
    X_uu: float
    X_vr: float
    X_rr: float
    Y_vdot: float
    Y_rdot: float
    Y_vv: float
    Y_rr: float
    Y_uv: float
    Y_ur: float
    Y_uud: float
    N_vdot: float
    N_rdot: float
    N_vv: float
    N_rr: float
    N_uv: float
    N_ur: float
    N_uud: float
    U0: float
    delta_max: float
    X_prop: float | None = None
    actuator: Actuator | None = None
    name: str = ""
    source: str = field(default="", repr=False)
    description: str = field(default="", repr=False)

    def __post_init__(self) -> None:
        for n in COEFFICIENT_NAMES + ("U0", "delta_max"):
            object.__setattr__(self, n, check_finite(n, getattr(self, n)))
        for n, (ok, allowed) in _SIGN_RULES.items():
            if not ok(getattr(self, n)):
                raise InvalidParameterError(n, getattr(self, n), allowed)
        if not U0_MIN <= self.U0 <= U0_MAX:
            raise InvalidParameterError("U0", self.U0, f"in [{U0_MIN:g}, {U0_MAX:g}] m/s",
                                        "a cruise speed of an underwater vehicle")
        if not 0.0 < self.delta_max < math.pi / 2:
            raise InvalidParameterError("delta_max", self.delta_max, "in (0, pi/2) rad")
        if not self.m - self.X_udot > 0.0:
            raise InvalidParameterError("X_udot", self.X_udot,
                                        f"< m = {self.m!r} kg (surge mass m - X_udot > 0)")
        m11, m12, m21, m22 = mass_matrix(self)
        if not m11 > 0.0:
            raise InvalidParameterError("Y_vdot", self.Y_vdot,
                                        f"< m = {self.m!r} kg (sway mass m - Y_vdot > 0)")
        if not m22 > 0.0:
            raise InvalidParameterError("N_rdot", self.N_rdot,
                                        f"< Iz = {self.Iz!r} kg m^2 (yaw inertia Iz - N_rdot > 0)")
        off = 0.5 * (m12 + m21)
        if not m11 * m22 - off * off > 0.0:
            raise InvalidParameterError(
                "Y_rdot, N_vdot", (self.Y_rdot, self.N_vdot),
                "such that the sway-yaw mass matrix is positive definite",
                detail=f"[[{m11:.6g}, {m12:.6g}], [{m21:.6g}, {m22:.6g}]]: "
                       f"(m11 m22 - ((m12 + m21)/2)^2 = {m11 * m22 - off * off:.6g} <= 0)")
        if self.X_prop is None:
            xp = -self.X_uu * self.U0 * abs(self.U0)
            if not (math.isfinite(xp) and xp > 0.0):
                raise InvalidParameterError("X_uu", self.X_uu, "< 0 kg/m with a finite, "
                                            f"positive trim thrust -X_uu U0^2 (got {xp!r} N)")
            object.__setattr__(self, "X_prop", xp)
        else:
            xp = check_finite("X_prop", self.X_prop)
            if not xp > 0.0:
                raise InvalidParameterError("X_prop", xp, "> 0 N (trim thrust)")
            object.__setattr__(self, "X_prop", xp)
        act = self.actuator
        if act is not None:
            if not isinstance(act, Actuator):
                raise InvalidParameterError("actuator", act, "a tot_closedform.Actuator or None")
            ib = act.input_bounds()
            if ib is not None and (ib[0] < -self.delta_max * (1 + 1e-12)
                                   or ib[1] > self.delta_max * (1 + 1e-12)):
                raise InvalidParameterError(
                    "actuator", act.describe(), f"command limits within delta_max = "
                    f"{self.delta_max!r} rad (the rudder's travel)")
        object.__setattr__(self, "name", str(self.name))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def preset(cls, name: str) -> Vehicle:
        """A bundled vehicle by name (:func:`preset_names`), e.g. ``"remus100_prestero"``."""
        p = PRESET_DIR / f"{name}.toml"
        if not isinstance(name, str) or not p.is_file():
            raise InvalidParameterError("name", name, f"one of {preset_names()}")
        return cls.from_toml(p)

    @classmethod
    def from_toml(cls, path: str | Path) -> Vehicle:
        """Read a vehicle file (format: ``tot_vehicle/vehicles/*.toml`` and ``docs/vehicle.md``).

        Raises
        ------
        InvalidFileError
            The file is not valid TOML, or has an unknown, missing or non-numeric key.
        InvalidParameterError
            A value is outside its physical range (message starts with the file).
        """
        p = Path(path)
        try:
            with open(p, "rb") as fh:
                data = _toml.load(fh)
        except _toml.TOMLDecodeError as exc:
            raise InvalidFileError("toml", str(exc), "valid TOML", source=str(p)) from None
        return cls.from_mapping(data, source=str(p), default_name=p.stem)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], source: str | None = None,
                     default_name: str = "") -> Vehicle:
        """Build from the mapping of a vehicle file: top-level ``name``, ``description``,
        ``source`` (strings), a ``[coefficients]`` table with every one of
        :data:`~tot_vehicle.dynamics.COEFFICIENT_NAMES` and an ``[operating]`` table with
        ``U0`` (m/s), ``delta_max_deg`` (deg) and optionally ``X_prop`` (N), and optionally an
        ``[actuator]`` table (:meth:`tot_closedform.Actuator.from_mapping`, SI units: ``sign``,
        ``time_constant`` (s), ``rate_limit`` (rad/s), ``delay`` (s), ``command_min``,
        ``command_max`` (rad)). Files of the earlier format, with ``delta_rate_max_deg_s``
        (deg/s) and ``T_delta`` (s) in ``[operating]``, still load (as that actuator)."""
        def bad(key: str, value: Any, allowed: str) -> InvalidFileError:
            return InvalidFileError(key, value, allowed, source=source)

        if not isinstance(data, dict):
            raise bad("file", type(data).__name__, "a TOML table")
        if "model" in data and "coefficients" not in data:
            raise InvalidFileError(
                "model", None, "", source=source,
                message="this is a yaw-model file (it has a [model] table), not a coupled-"
                "vehicle file: read it with tot_closedform.load_vehicle or "
                "YawModel.from_toml (the tot-bench option --vehicle); a coupled-vehicle file "
                "has [coefficients] and [operating] tables")
        top = {"name", "description", "source", "coefficients", "operating", "actuator"}
        for k in data:
            if k not in top:
                raise bad(k, data[k], f"a key among {sorted(top)} (unknown key)")
        for k in ("coefficients", "operating", "source"):
            if k not in data:
                raise bad(k, None, "present (missing key)")
        strings = {}
        for k in ("name", "description", "source"):
            if k in data and not isinstance(data[k], str):
                raise bad(k, data[k], "a string")
            strings[k] = data.get(k, default_name if k == "name" else "")
        coef = data["coefficients"]
        oper = data["operating"]
        for tname, table in (("coefficients", coef), ("operating", oper)):
            if not isinstance(table, dict):
                raise bad(tname, table, "a table")
        kw: dict[str, Any] = {}

        def number(table: dict, tname: str, key: str) -> float:
            val = table[key]
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise bad(f"{tname}.{key}", val, "a finite number")
            if not math.isfinite(val):
                raise bad(f"{tname}.{key}", val, "a finite number")
            return float(val)

        for k in coef:
            if k not in COEFFICIENT_NAMES:
                raise bad(f"coefficients.{k}", coef[k],
                          f"one of {list(COEFFICIENT_NAMES)} (unknown key)")
        for k in COEFFICIENT_NAMES:
            if k not in coef:
                raise bad(f"coefficients.{k}", None, "present (missing key)")
            kw[k] = number(coef, "coefficients", k)
        optional = {"X_prop": 1.0, "delta_rate_max_deg_s": math.pi / 180.0, "T_delta": 1.0}
        required = {"U0": 1.0, "delta_max_deg": math.pi / 180.0}
        for k in oper:
            if k not in optional and k not in required:
                raise bad(f"operating.{k}", oper[k],
                          f"one of {sorted(required) + sorted(optional)} (unknown key)")
        for k in required:
            if k not in oper:
                raise bad(f"operating.{k}", None, "present (missing key)")
        names = {"U0": "U0", "delta_max_deg": "delta_max", "X_prop": "X_prop",
                 "delta_rate_max_deg_s": "delta_rate_max", "T_delta": "T_delta"}
        file_key = {v: k for k, v in names.items()}
        for k, scale in {**required, **optional}.items():
            if k in oper:
                kw[names[k]] = number(oper, "operating", k) * scale
        legacy = {k: kw.pop(k) for k in ("delta_rate_max", "T_delta") if k in kw}
        if "actuator" in data:
            if legacy:
                raise bad("actuator", "[actuator] with " + ", ".join(
                    f"operating.{file_key[k]}" for k in legacy),
                    "either an [actuator] table or the earlier operating keys, not both")
            kw["actuator"] = Actuator.from_mapping(data["actuator"], source=source)
        elif legacy:
            for k, val in legacy.items():
                if not val > 0.0:
                    fk = file_key[k]
                    raise InvalidParameterError(
                        f"operating.{fk}", val / {**required, **optional}[fk],
                        _file_units(fk, f"> 0 {'s' if k == 'T_delta' else 'rad/s'}"),
                        source=source)
            kw["actuator"] = Actuator(time_constant=legacy.get("T_delta", 0.0),
                                      rate_limit=legacy.get("delta_rate_max"))
        try:
            return cls(**kw, **strings)
        except InvalidParameterError as exc:
            key = exc.name
            if key in file_key:
                fk = file_key[key]
                scale = {**required, **optional}[fk]
                val = exc.value / scale if isinstance(exc.value, float) else exc.value
                raise InvalidParameterError(f"operating.{fk}", val, _file_units(fk, exc.allowed),
                                            detail=exc.detail, source=source) from None
            prefix = "coefficients." if key in COEFFICIENT_NAMES else ""
            raise InvalidParameterError(prefix + key, exc.value, exc.allowed, detail=exc.detail,
                                        source=source) from None

    def to_toml(self, comments: Sequence[str] = ()) -> str:
        """The vehicle as the text of a vehicle file that :meth:`from_toml` reads back to the
        same numbers (``repr`` of each float; the rudder limits in degrees as the format has
        them, so those round-trip to the last bit or two), with ``comments`` as ``#`` lines
        first."""
        def q(text: str) -> str:  # a TOML basic string (JSON's escapes are valid TOML)
            return json.dumps(str(text), ensure_ascii=False)

        lines = [f"# {' '.join(str(c).split())}" for c in comments]
        lines += [f"name = {q(self.name)}", f"description = {q(self.description)}",
                  f"source = {q(self.source or 'tot_vehicle.Vehicle.to_toml')}", "",
                  "[coefficients]"]
        lines += [f"{n} = {float(getattr(self, n))!r}" for n in COEFFICIENT_NAMES]
        lines += ["", "[operating]", f"U0 = {self.U0!r}",
                  f"delta_max_deg = {math.degrees(self.delta_max)!r}",
                  f"X_prop = {float(self.X_prop)!r}"]
        if self.actuator is not None:
            lines += ["", *self.actuator.toml_lines()]
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ derived numbers
    def replace(self, **changes: Any) -> Vehicle:
        """A copy with some fields changed (validated again). ``X_prop`` is recomputed from the
        new ``U0``/``X_uu`` unless given. ``T_delta`` (s) and ``delta_rate_max`` (rad/s) are
        accepted as shorthands for the actuator's ``time_constant`` and ``rate_limit``
        (``None``: none), the rest of the actuator kept. An unknown name is an
        InvalidParameterError naming the closest field."""
        import difflib

        known = [f.name for f in fields(self) if f.init] + ["T_delta", "delta_rate_max"]
        for k in changes:
            if k not in known:
                near = difflib.get_close_matches(k, known, n=1, cutoff=0.5)
                raise InvalidParameterError(
                    k, changes[k], "a field of Vehicle" + (f" (did you mean {near[0]!r}?)"
                                                          if near else ""),
                    "the fields: " + ", ".join(known))
        if "X_prop" not in changes and ({"U0", "X_uu"} & changes.keys()):
            changes["X_prop"] = None
        short = {k: changes.pop(k) for k in ("T_delta", "delta_rate_max") if k in changes}
        if short:
            base = changes.get("actuator", self.actuator) or Actuator()
            act = _actuator_with(base, **short)
            changes["actuator"] = None if act == Actuator() else act
        return replace(self, **changes)

    def parameter_vector(self) -> np.ndarray:
        """The numbers the dynamics read, in the order of
        :data:`~tot_vehicle.dynamics.PARAMETER_NAMES`."""
        return np.array([getattr(self, n) for n in PARAMETER_NAMES], dtype=float)

    @property
    def mass_matrix(self) -> np.ndarray:
        """Sway-yaw mass matrix
        ``[[m - Y_vdot, m x_g - Y_rdot], [m x_g - N_vdot, Iz - N_rdot]]`` (2x2 array)."""
        return np.array(mass_matrix(self), dtype=float).reshape(2, 2)

    @property
    def has_rudder_state(self) -> bool:
        """True when the rudder is a state (a rate limit or a fin lag is set)."""
        return self.actuator is not None and self.actuator.has_state

    @property
    def T_delta(self) -> float | None:
        """The fin lag (s): the actuator's ``time_constant``, ``None`` for none."""
        act = self.actuator
        return None if act is None or act.time_constant == 0.0 else act.time_constant

    @property
    def delta_rate_max(self) -> float | None:
        """The rudder rate limit (rad/s): the actuator's ``rate_limit``, ``None`` for none."""
        return None if self.actuator is None else self.actuator.rate_limit

    @property
    def rudder_sign(self) -> int:
        """The actuator's sign (the rudder angle is ``sign`` x the command); +1 without one."""
        return 1 if self.actuator is None else self.actuator.sign

    @property
    def trim_speed(self) -> float:
        """Straight-running speed under ``X_prop``: ``sqrt(-X_prop / X_uu)`` (m/s)."""
        return math.sqrt(-self.X_prop / self.X_uu)

    def straight_running(self) -> VehicleState:
        """The state of straight running at ``U0``, heading 0, at the origin, rudder 0."""
        return VehicleState(self.U0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def derivatives(self, state: Any, delta: Any) -> tuple[Any, ...]:
        """``(u', v', r', psi', x', y')`` at ``state`` (a :class:`VehicleState` or a sequence
        ``u, v, r, psi[, x, y]``) and rudder angle ``delta`` (rad), numpy-vectorised."""
        s = [np.asarray(z, dtype=float) for z in tuple(state)[:4]]
        return derivatives(s[0], s[1], s[2], s[3], np.asarray(delta, dtype=float), self)

    def linear_derivatives(self) -> dict[str, float]:
        """The linear sway-yaw derivatives at ``U0``: ``Y_v = Y_uv U0``, ``Y_r = Y_ur U0``,
        ``N_v = N_uv U0``, ``N_r = N_ur U0`` (kg/s, kg m/s, kg m/s, kg m^2/s)."""
        u = self.U0
        return {"Y_v": self.Y_uv * u, "Y_r": self.Y_ur * u, "N_v": self.N_uv * u,
                "N_r": self.N_ur * u}

    def linear_sway_yaw(self) -> np.ndarray:
        """The damping matrix ``D`` of the sway-yaw equations linearised about straight running
        at ``U0``: ``M [v', r']^T = D [v, r]^T + (rudder)``, with
        ``D = [[Y_v, Y_r - m U0], [N_v, N_r - m x_g U0]]``."""
        d = self.linear_derivatives()
        return np.array([[d["Y_v"], d["Y_r"] - self.m * self.U0],
                         [d["N_v"], d["N_r"] - self.m * self.x_g * self.U0]])

    @property
    def stability_index(self) -> float:
        """Straight-line stability index ``C = det D``; for ``x_g = 0`` it is
        ``Y_v N_r - N_v (Y_r - m U0)`` (``docs/vehicle.md``). Straight running at ``U0`` is
        (linearly) stable when ``C > 0`` and ``trace(M^-1 D) < 0`` (kg^2 m^2/s^2)."""
        D = self.linear_sway_yaw()
        return float(D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0])

    # ------------------------------------------------------------------ behaviour
    def simulate(self, command: Any, t_end: float, x0: Any = None, **kwargs: Any) -> Any:
        """Integrate the coupled model under a rudder schedule or a feedback law:
        :func:`tot_vehicle.simulate.simulate` (see there for ``command`` and options)."""
        from .simulate import simulate

        return simulate(self, command, t_end, x0=x0, **kwargs)

    def reduce(self, method: str = "frozen-sway", input: str = "moment", **kwargs: Any) -> Any:
        """The paper's yaw model for this vehicle: :func:`tot_vehicle.reduce.reduce`."""
        from .reduce import reduce

        return reduce(self, method, input=input, **kwargs)

    def steady_turn(self, delta: float, **kwargs: Any) -> Any:
        """The steady turn at rudder ``delta`` (rad): :func:`tot_vehicle.card.steady_turn`."""
        from .card import steady_turn

        return steady_turn(self, delta, **kwargs)

    def manoeuvring_card(self, deltas: Any = None, **kwargs: Any) -> Any:
        """Stability and steady turns: :func:`tot_vehicle.card.manoeuvring_card`."""
        from .card import manoeuvring_card

        return manoeuvring_card(self, deltas, **kwargs)

    def with_actuator(self, delta_rate_max: float | None = None,
                      T_delta: float | None = None, *,
                      actuator: Actuator | None = None) -> Vehicle:
        """The same vehicle with the given rudder rate limit (rad/s) and fin lag (s) (the rest
        of the actuator kept), or with ``actuator`` as a whole (then the other two must be
        ``None``)."""
        if actuator is not None:
            if delta_rate_max is not None or T_delta is not None:
                raise InvalidParameterError("actuator", actuator.describe(), "alone (or "
                                            "delta_rate_max and T_delta without it)")
            return self.replace(actuator=actuator)
        return self.replace(delta_rate_max=delta_rate_max, T_delta=T_delta)

    def describe(self) -> dict[str, Any]:
        """All fields as a plain dict (for JSON reports)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["actuator"] = None if self.actuator is None else self.actuator.to_mapping()
        return out


def _actuator_with(base: Actuator, **short: Any) -> Actuator:
    """``base`` with the shorthands ``T_delta`` (s, None: 0) and ``delta_rate_max`` (rad/s)
    applied, each validated under its own name."""
    kw: dict[str, Any] = {}
    if "T_delta" in short:
        T = short["T_delta"]
        if T is not None:
            T = check_finite("T_delta", T)
            if not T > 0.0:
                raise InvalidParameterError("T_delta", T, "None or > 0 s")
        kw["time_constant"] = 0.0 if T is None else T
    if "delta_rate_max" in short:
        R = short["delta_rate_max"]
        if R is not None:
            R = check_finite("delta_rate_max", R)
            if not R > 0.0:
                raise InvalidParameterError("delta_rate_max", R, "None or > 0 rad/s")
        kw["rate_limit"] = R
    return base.replace(**kw)


def _file_units(file_key: str, allowed: str) -> str:
    if file_key == "delta_max_deg":
        return "in (0, 90) deg"
    if file_key == "delta_rate_max_deg_s":
        return "absent or > 0 deg/s"
    return allowed


def preset_names() -> list[str]:
    """Names of the bundled vehicles (``tot_vehicle/vehicles/*.toml``)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))
