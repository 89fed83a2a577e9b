"""The actuator between a controller's command and the model's input (``docs/model.md``,
"The actuator").

A fin (or a thruster) does not apply its command at once. :class:`Actuator` is the one
description of it that every package uses: the yaw model (:attr:`tot_closedform.YawModel.actuator`),
the coupled vehicle (:attr:`tot_vehicle.Vehicle.actuator`), the plants of ``tot_control`` and
the controllers. With ``y`` the applied input (the model's input: a torque, or a rudder angle in
the model's turning sense) and ``c`` the command::

    y(t)' = clip((sign * sat(c(t - delay)) - y) / time_constant, -rate_limit, rate_limit)

``sat`` clips the command to ``[command_min, command_max]``. Without a lag
(``time_constant = 0``) and without a rate limit the input is ``sign * sat(c(t - delay))``;
with a rate limit and no lag it slews at ``rate_limit`` towards its target (a pure rate
limiter).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .errors import InvalidFileError, InvalidParameterError, check_finite

__all__ = ["ACTUATOR_KEYS", "Actuator"]

ACTUATOR_KEYS = ("sign", "command_min", "command_max", "rate_limit", "time_constant", "delay")
"""The keys of an ``[actuator]`` table in a model or vehicle file (SI units)."""

_UNITS = {"sign": "+1 or -1", "command_min": "command units", "command_max": "command units",
          "rate_limit": "input units/s", "time_constant": "s", "delay": "s"}


@dataclass(frozen=True, kw_only=True)
class Actuator:
    """What stands between the command and the model's input (module docstring).

    Parameters
    ----------
    sign : {1, -1}
        The model's input is ``sign`` times the command: -1 for a rudder whose positive angle
        turns the vehicle to negative headings when the model's input is in the turning sense,
        or a servo wired the other way.
    command_min, command_max : float, optional
        Command limits (command units), ``command_min < 0 < command_max``; ``None`` (both):
        the model's input bounds mapped through ``sign``.
    rate_limit : float, optional
        Largest rate of the applied input (input units/s, ``> 0``); ``None`` for none.
    time_constant : float
        First-order lag (s, ``>= 0``); 0 for none.
    delay : float
        Dead time between the command and the actuator (s, ``>= 0``).

    Raises
    ------
    InvalidParameterError
        A value that is not finite, of the wrong sign or type (``sign`` must be the integer
        1 or -1), command limits that do not bracket 0 or only one of them given.
    """

    sign: int = 1
    command_min: float | None = None
    command_max: float | None = None
    rate_limit: float | None = None
    time_constant: float = 0.0
    delay: float = 0.0

    def __post_init__(self) -> None:
        s = self.sign
        if isinstance(s, bool) or s not in (1, -1) or not float(s).is_integer():
            raise InvalidParameterError("sign", s, "1 or -1 (the model's input is sign x "
                                        "command)")
        object.__setattr__(self, "sign", int(s))
        for name in ("time_constant", "delay"):
            v = _number(name, getattr(self, name))
            if not v >= 0.0:
                raise InvalidParameterError(name, v, ">= 0 s (0 for none)")
            object.__setattr__(self, name, v)
        R = self.rate_limit
        if R is not None:
            R = _number("rate_limit", R, allow_inf=True)
            if not R > 0.0:
                raise InvalidParameterError("rate_limit", R, "> 0 input units/s, or None "
                                            "for none")
            object.__setattr__(self, "rate_limit", None if math.isinf(R) else R)
        lo, hi = self.command_min, self.command_max
        if (lo is None) != (hi is None):
            raise InvalidParameterError("command_min, command_max", (lo, hi),
                                        "both given or both None")
        if lo is not None:
            lo = _number("command_min", lo)
            hi = _number("command_max", hi)
            if not lo < 0.0 < hi:
                raise InvalidParameterError("command_min, command_max", (lo, hi),
                                            "command_min < 0 < command_max")
            object.__setattr__(self, "command_min", lo)
            object.__setattr__(self, "command_max", hi)

    # ------------------------------------------------------------------ what it is
    @property
    def is_ideal(self) -> bool:
        """True when the input follows the command at once (no lag, rate limit or delay; the
        sign may still be -1)."""
        return self.time_constant == 0.0 and self.rate_limit is None and self.delay == 0.0

    @property
    def has_state(self) -> bool:
        """True when the applied input is a state of its own (a lag or a rate limit)."""
        return self.time_constant > 0.0 or self.rate_limit is not None

    def describe(self) -> str:
        """One line: ``"sign -1, lag 0.1 s, rate limit 0.524 /s, no delay"``."""
        parts = [f"sign {self.sign:+d}",
                 f"lag {self.time_constant:.6g} s" if self.time_constant else "no lag",
                 (f"rate limit {self.rate_limit:.6g} /s" if self.rate_limit is not None
                  else "no rate limit"),
                 f"delay {self.delay:.6g} s" if self.delay else "no delay"]
        if self.command_min is not None:
            parts.append(f"commands in [{self.command_min:.6g}, {self.command_max:.6g}]")
        return ", ".join(parts)

    # ------------------------------------------------------------------ the maps
    def command_bounds(self, u_min: float, u_max: float) -> tuple[float, float]:
        """The command interval ``(c_min, c_max)``: the actuator's own limits, or the model's
        input bounds ``[u_min, u_max]`` mapped through the sign."""
        if self.command_min is not None:
            return self.command_min, self.command_max
        return (u_min, u_max) if self.sign > 0 else (-u_max, -u_min)

    def input_bounds(self) -> tuple[float, float] | None:
        """The applied input's bounds ``sign x [command_min, command_max]`` (None without
        command limits)."""
        if self.command_min is None:
            return None
        lo, hi = self.sign * self.command_min, self.sign * self.command_max
        return (min(lo, hi), max(lo, hi))

    def to_input(self, command: Any) -> Any:
        """``sign x command`` (no saturation, no dynamics); any backend."""
        return command if self.sign > 0 else -command

    def to_command(self, u: Any) -> Any:
        """The command whose input is ``u`` (``sign x u``); any backend."""
        return u if self.sign > 0 else -u

    def derivative(self, y: Any, target: Any, *, min_lag: float = 0.0) -> Any:
        """``y'`` of the applied input ``y`` moving to ``target = sign x sat(command)``
        (input units/s), any backend (floats, numpy, CasADi).

        A lag below ``min_lag`` (s) is realised as ``min_lag``: a simulator with an explicit
        step uses it to realise a pure rate limiter (``time_constant = 0``) as the limit of a
        short lag. Without a lag, a rate limit and ``min_lag`` the input has no state and this
        raises.

        Raises
        ------
        InvalidParameterError
            When the input has no dynamics to integrate (``time_constant = 0`` and
            ``min_lag = 0``).
        """
        T = max(self.time_constant, float(min_lag))
        if not T > 0.0:
            raise InvalidParameterError("min_lag", min_lag, "> 0 s for an actuator without a "
                                        "lag (the input has no dynamics to integrate)")
        v = (target - y) / T
        R = self.rate_limit
        if R is None:
            return v
        from .dynamics import clip

        return clip(v, -R, R)

    def replace(self, **changes: Any) -> Actuator:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ files
    def to_mapping(self) -> dict[str, Any]:
        """The ``[actuator]`` table of a model or vehicle file (SI units; absent keys take the
        defaults); :meth:`from_mapping` reads it back to the same numbers."""
        out: dict[str, Any] = {"sign": self.sign, "time_constant": self.time_constant,
                               "delay": self.delay}
        if self.rate_limit is not None:
            out["rate_limit"] = self.rate_limit
        if self.command_min is not None:
            out["command_min"] = self.command_min
            out["command_max"] = self.command_max
        return out

    def toml_lines(self) -> list[str]:
        """The ``[actuator]`` table as TOML lines (``repr`` of each float: exact)."""
        lines = ["[actuator]"]
        for k, v in self.to_mapping().items():
            lines.append(f"{k} = {v!r}")
        return lines

    @classmethod
    def from_mapping(cls, table: Any, source: str | None = None,
                     where: str = "[actuator]") -> Actuator:
        """Build from an ``[actuator]`` table (:data:`ACTUATOR_KEYS`, SI units), strictly:
        an unknown key is named with the closest known one, booleans and strings are not
        numbers, and a value the actuator rejects names the key and the file.

        Raises
        ------
        InvalidFileError
            Naming ``source``.
        """
        import difflib

        if not isinstance(table, Mapping):
            raise InvalidFileError("actuator", table, f"a table {where} with keys among "
                                   f"{', '.join(ACTUATOR_KEYS)}", source=source)
        for key in table:
            if key not in ACTUATOR_KEYS:
                close = difflib.get_close_matches(str(key), ACTUATOR_KEYS, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise InvalidFileError(str(key), None, "", source=source,
                                       message=f"unknown key {key!r} in {where}: expected "
                                       f"{', '.join(ACTUATOR_KEYS)}{hint}")
        kw: dict[str, Any] = {}
        for key, value in table.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidFileError(f"actuator.{key}", value, f"a number ({_UNITS[key]})",
                                       "booleans and strings are not numbers", source=source)
            kw[key] = value
        try:
            return cls(**kw)
        except InvalidParameterError as exc:
            raise InvalidFileError(f"actuator.{exc.name}", exc.value, exc.allowed, exc.detail,
                                   source=source) from None


def _number(name: str, value: Any, allow_inf: bool = False) -> float:
    """A real number (``inf`` too with ``allow_inf``): booleans, strings and NaN refused."""
    if isinstance(value, bool | str | bytes):
        raise InvalidParameterError(name, value, "a real number")
    if allow_inf and isinstance(value, int | float) and math.isinf(value):
        return float(value)
    return check_finite(name, value)
