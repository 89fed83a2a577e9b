"""The decoupled yaw model of an underwater vehicle (paper eq. 4-7).

``psi' = r``, ``r' = a r|r| + b r + (u + d)/alpha`` with ``alpha = Iz - N_rdot > 0``,
``a = N_|r|r / alpha <= 0`` (quadratic damping), ``b = N_r / alpha <= 0`` (linear damping) and the
torque ``u`` in ``[u_min, u_max]``, ``u_min < 0 < u_max``. This module is the single definition
of the model: every package of the suite imports it from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .dynamics import holding_torque, yaw_acceleration
from .errors import InvalidParameterError, check_finite

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["YawModel", "terminal_rate", "load_vehicle", "vehicle_names", "VEHICLE_DIR"]

VEHICLE_DIR = Path(__file__).with_name("vehicles")


def terminal_rate(a: float, b: float, c: float) -> float:
    """Positive root of ``a r^2 + b r + c = 0`` for ``a, b <= 0 < c`` (rad/s).

    Written as ``2c / (-b + sqrt(b^2 - 4ac))`` so that it is exact in the limits ``a -> 0``
    (``-c/b``) and has no cancellation; ``inf`` when ``a = b = 0``.
    """
    den = -b + math.sqrt(b * b - 4.0 * a * c)
    return math.inf if den == 0.0 else 2.0 * c / den


@dataclass(frozen=True)
class YawModel:
    """Decoupled yaw dynamics (paper eq. 4-6), SI units.

    Parameters
    ----------
    Iz : float
        Rigid-body yaw moment of inertia (kg m^2).
    N_rdot : float
        Added-inertia derivative (kg m^2); ``alpha = Iz - N_rdot`` must be positive.
    N_r : float
        Linear yaw damping (kg m^2/s), ``<= 0``.
    N_rr : float
        Quadratic yaw damping ``N_|r|r`` (kg m^2), ``<= 0`` (DESIGN.md erratum to eq. 6).
    u_max, u_min : float
        Torque bounds (N m), ``u_min < 0 < u_max``.
    name : str, optional
        A label (vehicle name); not used in any computation.
    """

    Iz: float
    N_rdot: float
    N_r: float
    N_rr: float
    u_max: float
    u_min: float
    name: str = ""
    # derived numbers, computed once (the planner reads them many times per plan)
    _derived: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("Iz", "N_rdot", "N_r", "N_rr", "u_max", "u_min"):
            object.__setattr__(self, name, check_finite(name, getattr(self, name)))
        if not self.Iz - self.N_rdot > 0.0:
            raise InvalidParameterError(
                "alpha", self.Iz - self.N_rdot, "> 0 (alpha = Iz - N_rdot)"
            )
        if self.N_r > 0.0:
            raise InvalidParameterError("N_r", self.N_r, "<= 0 (linear damping)")
        if self.N_rr > 0.0:
            raise InvalidParameterError("N_rr", self.N_rr, "<= 0 (quadratic damping)")
        if not self.u_max > 0.0:
            raise InvalidParameterError("u_max", self.u_max, "> 0 N m")
        if not self.u_min < 0.0:
            raise InvalidParameterError("u_min", self.u_min, "< 0 N m")
        alpha = self.Iz - self.N_rdot
        a, b = self.N_rr / alpha, self.N_r / alpha
        c_max, c_min = self.u_max / alpha, self.u_min / alpha
        object.__setattr__(self, "_derived", (alpha, a, b, c_max, c_min,
                                              terminal_rate(a, b, c_max),
                                              -terminal_rate(a, b, -c_min)))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_coefficients(
        cls, a: float, b: float, alpha: float, u_max: float, u_min: float, name: str = ""
    ) -> YawModel:
        """Build from the reduced coefficients of eq. 5-6: ``a <= 0`` (1/rad), ``b <= 0`` (1/s),
        ``alpha > 0`` (kg m^2), torque bounds (N m)."""
        a = check_finite("a", a)
        b = check_finite("b", b)
        alpha = check_finite("alpha", alpha)
        if a > 0.0:
            raise InvalidParameterError("a", a, "<= 0 (quadratic damping coefficient)")
        if b > 0.0:
            raise InvalidParameterError("b", b, "<= 0 (linear damping coefficient)")
        if not alpha > 0.0:
            raise InvalidParameterError("alpha", alpha, "> 0 kg m^2")
        return cls(Iz=alpha, N_rdot=0.0, N_r=b * alpha, N_rr=a * alpha,
                   u_max=u_max, u_min=u_min, name=name)

    @classmethod
    def paper(cls) -> YawModel:
        """The vehicle of the paper's Section 5 (``rho = 1031``, ``L = 1.67``, +-30 N m)."""
        return load_vehicle("paper")

    @classmethod
    def from_toml(cls, path: str | Path) -> YawModel:
        """Read a vehicle file (see ``tot_closedform/vehicles/*.toml`` for the format)."""
        with open(path, "rb") as fh:
            data = _toml.load(fh)
        return cls.from_mapping(data, default_name=Path(path).stem)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], default_name: str = "") -> YawModel:
        """Build from a mapping with a ``[model]`` table of either hydrodynamic
        (``Iz, N_rdot, N_r, N_rr``) or reduced (``a, b, alpha``) coefficients plus
        ``u_max, u_min``."""
        m = dict(data.get("model", data))
        name = str(data.get("name", default_name))
        if {"a", "b", "alpha"} <= m.keys():
            return cls.from_coefficients(m["a"], m["b"], m["alpha"], m["u_max"], m["u_min"],
                                         name=name)
        missing = {"Iz", "N_rdot", "N_r", "N_rr", "u_max", "u_min"} - m.keys()
        if missing:
            raise InvalidParameterError("model", sorted(missing), "a table with all of "
                                        "Iz, N_rdot, N_r, N_rr, u_max, u_min (or a, b, alpha)")
        return cls(Iz=m["Iz"], N_rdot=m["N_rdot"], N_r=m["N_r"], N_rr=m["N_rr"],
                   u_max=m["u_max"], u_min=m["u_min"], name=name)

    # ------------------------------------------------------------------ coefficients
    @property
    def alpha(self) -> float:
        """Total yaw inertia ``Iz - N_rdot`` (kg m^2), eq. 6."""
        return self._derived[0]

    @property
    def a(self) -> float:
        """Quadratic coefficient ``N_|r|r / alpha`` (1/rad), eq. 6 (corrected)."""
        return self._derived[1]

    @property
    def b(self) -> float:
        """Linear coefficient ``N_r / alpha`` (1/s), eq. 6."""
        return self._derived[2]

    @property
    def c_max(self) -> float:
        """``u_max / alpha`` (rad/s^2)."""
        return self._derived[3]

    @property
    def c_min(self) -> float:
        """``u_min / alpha`` (rad/s^2), negative."""
        return self._derived[4]

    @property
    def terminal_rate_max(self) -> float:
        """Positive terminal yaw rate under ``u_max`` (rad/s); ``inf`` if ``a = b = 0``."""
        return self._derived[5]

    @property
    def terminal_rate_min(self) -> float:
        """Negative terminal yaw rate under ``u_min`` (rad/s); ``-inf`` if ``a = b = 0``."""
        return self._derived[6]

    # ------------------------------------------------------------------ dynamics
    def f(self, r: Any, u: Any, d: Any = 0.0) -> Any:
        """Yaw acceleration ``r' = a r|r| + b r + (u + d)/alpha`` (rad/s^2), eq. 5.

        :func:`tot_closedform.dynamics.yaw_acceleration` with this model's coefficients: floats,
        numpy arrays (broadcast) and CasADi expressions alike."""
        if isinstance(r, list | tuple):
            r = np.asarray(r, dtype=float)
        return yaw_acceleration(r, u, self.a, self.b, self.alpha, d)

    def holding_torque(self, r: Any) -> Any:
        """Torque that holds the yaw rate ``r`` constant: ``-alpha (a r|r| + b r)`` (N m).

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
        """The model seen with ``r -> -r``, ``u -> -u``: torque bounds swapped and negated."""
        return replace(self, u_max=-self.u_min, u_min=-self.u_max)


def vehicle_names() -> list[str]:
    """Names of the bundled vehicle presets (``tot_closedform/vehicles/*.toml``)."""
    return sorted(p.stem for p in VEHICLE_DIR.glob("*.toml"))


def load_vehicle(name_or_path: str | Path) -> YawModel:
    """Load a bundled preset by name (see :func:`vehicle_names`) or a TOML file by path."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = VEHICLE_DIR / f"{name_or_path}.toml"
        if not p.exists():
            raise InvalidParameterError("vehicle", str(name_or_path),
                                        f"one of {vehicle_names()} or a path to a .toml file")
    return YawModel.from_toml(p)
