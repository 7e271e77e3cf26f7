"""Quantity strings "<number> <unit>" -> SI floats.

The number is a float literal or a small product/quotient with ``pi``
("2*pi/3", "-pi/4"), parsed by hand (no ``eval``). Units are looked up in a
per-dimension table after normalising spelling: whitespace is ignored, "√x" /
"√(x)" means "sqrt(x)", "µ"/"μ" means "u", "²" means "^2" and "°" means "deg".

Noise densities are converted to the random-walk units of docs/CONVENTIONS.md:
gyro angle random walk in rad/sqrt(s), accelerometer velocity random walk in
m/s/sqrt(s) (1/sqrt(Hz) == sqrt(s)), rate random walk in rad/s/sqrt(s) and
acceleration random walk in m/s^2/sqrt(s) (a "(rad/s)*sqrt(Hz)" as MATLAB
writes it is the same thing). Frequencies are angular (rad/s). Small angles
(misalignment) are dimensionless: rad, urad, arcsec or a ratio (%, ppm) alike.
"""

from __future__ import annotations

import math
import re

from .physics.constants import G0

__all__ = ["DIMENSIONS", "UnitError", "parse_quantity", "accepted_units", "example"]


_DEG = math.pi / 180.0

_UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0, "h": 3600.0},
    "angle": {
        "rad": 1.0,
        "mrad": 1e-3,
        "deg": _DEG,
        "arcmin": _DEG / 60.0,
        "arcsec": _DEG / 3600.0,
        "urad": 1e-6,
    },
    "rate": {
        "rad/s": 1.0,
        "mrad/s": 1e-3,
        "deg/s": _DEG,
        "deg/min": _DEG / 60.0,
        "deg/h": _DEG / 3600.0,
        "deg/hr": _DEG / 3600.0,
        "urad/s": 1e-6,
    },
    "arw": {
        "rad/sqrt(s)": 1.0,
        "deg/sqrt(h)": _DEG / 60.0,
        "deg/sqrt(hr)": _DEG / 60.0,
        "deg/h/sqrt(Hz)": _DEG / 3600.0,
        "deg/hr/sqrt(Hz)": _DEG / 3600.0,
        "deg/s/sqrt(Hz)": _DEG,
        "rad/s/sqrt(Hz)": 1.0,
        "(rad/s)/sqrt(Hz)": 1.0,
        "(deg/s)/sqrt(Hz)": _DEG,
        "(deg/h)/sqrt(Hz)": _DEG / 3600.0,
    },
    "rrw": {  # rate random walk, rad/s/sqrt(s)
        "rad/s/sqrt(s)": 1.0,
        "rad/s^2/sqrt(Hz)": 1.0,
        "rad/s*sqrt(Hz)": 1.0,
        "(rad/s)*sqrt(Hz)": 1.0,
        "deg/h/sqrt(h)": _DEG / 3600.0 / 60.0,
        "deg/hr/sqrt(hr)": _DEG / 3600.0 / 60.0,
        "deg/h^1.5": _DEG / 3600.0 / 60.0,
        "deg/s/sqrt(s)": _DEG,
    },
    "length": {"m": 1.0, "km": 1e3, "nmi": 1852.0, "ft": 0.3048},
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6, "kn": 1852.0 / 3600.0},
    "velocity_increment": {"m/s": 1.0, "mm/s": 1e-3, "um/s": 1e-6},
    "accel": {"m/s^2": 1.0, "m/s2": 1.0, "g": G0, "mg": G0 * 1e-3, "ug": G0 * 1e-6},
    "vrw": {
        "m/s/sqrt(s)": 1.0,
        "m/s/sqrt(h)": 1.0 / 60.0,
        "m/s/sqrt(hr)": 1.0 / 60.0,
        "g*sqrt(s)": G0,
        "g/sqrt(Hz)": G0,
        "mg/sqrt(Hz)": G0 * 1e-3,
        "ug/sqrt(Hz)": G0 * 1e-6,
        "m/s^2/sqrt(Hz)": 1.0,
        "(m/s^2)/sqrt(Hz)": 1.0,
    },
    "accel_rw": {  # acceleration random walk, m/s^2/sqrt(s)
        "m/s^2/sqrt(s)": 1.0,
        "m/s^3/sqrt(Hz)": 1.0,
        "m/s^2*sqrt(Hz)": 1.0,
        "(m/s^2)*sqrt(Hz)": 1.0,
        "m/s/h/sqrt(h)": 1.0 / 3600.0 / 60.0,
        "ug/sqrt(s)": G0 * 1e-6,
        "ug/sqrt(h)": G0 * 1e-6 / 60.0,
        "mg/sqrt(h)": G0 * 1e-3 / 60.0,
    },
    "length_rw": {
        "m/sqrt(s)": 1.0,
        "m/sqrt(h)": 1.0 / 60.0,
        "m/sqrt(hr)": 1.0 / 60.0,
    },  # position random walk
    "ratio": {"ppm": 1e-6, "%": 1e-2, "1": 1.0},
    "small_angle": {
        "rad": 1.0,
        "mrad": 1e-3,
        "urad": 1e-6,
        "deg": _DEG,
        "arcmin": _DEG / 60.0,
        "arcsec": _DEG / 3600.0,
        "%": 1e-2,
        "ppm": 1e-6,
    },
    "g_sensitivity": {  # gyro rate bias per specific force, rad/s per m/s^2
        "rad/s/(m/s^2)": 1.0,
        "(rad/s)/(m/s^2)": 1.0,
        "deg/h/g": _DEG / 3600.0 / G0,
        "deg/hr/g": _DEG / 3600.0 / G0,
        "(deg/h)/g": _DEG / 3600.0 / G0,
        "deg/s/g": _DEG / G0,
        "(deg/s)/g": _DEG / G0,
    },
    "frequency": {"Hz": 2.0 * math.pi, "rad/s": 1.0},
}

_EXAMPLES = {
    "time": "2 ms",
    "angle": "36 deg",
    "rate": "0.01 deg/h",
    "arw": "0.001 deg/sqrt(h)",
    "rrw": "0.0001 deg/h/sqrt(h)",
    "length": "0.5 m",
    "speed": "10 m/s",
    "velocity_increment": "0.1 mm/s",
    "accel": "1e-4 g",
    "vrw": "10 ug/sqrt(Hz)",
    "accel_rw": "1 ug/sqrt(h)",
    "length_rw": "1 m/sqrt(h)",
    "ratio": "5 ppm",
    "small_angle": "20 urad",
    "g_sensitivity": "1 deg/h/g",
    "frequency": "0.1 Hz",
}

DIMENSIONS = tuple(_UNITS)

_NUMBER = re.compile(
    r"\s*(?:(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|(pi|π)(?![A-Za-z0-9_]))"
)
_OPERATOR = re.compile(r"\s*([*/])")
_SQRT_GROUP = re.compile(r"√\(([^()]*)\)")
_SQRT_WORD = re.compile(r"√([A-Za-z]+)")


class UnitError(ValueError):
    """A quantity string that cannot be read or has the wrong dimension."""


def accepted_units(dimension: str) -> tuple[str, ...]:
    return tuple(_table(dimension))


def example(dimension: str) -> str:
    _table(dimension)
    return _EXAMPLES[dimension]


def parse_quantity(text: str, dimension: str) -> float:
    """Return the SI value of ``text`` (e.g. "0.01 deg/h") checked against ``dimension``."""
    units = _table(dimension)
    if isinstance(text, bool) or not isinstance(text, str):
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            raise UnitError(f'give a unit, e.g. "{_EXAMPLES[dimension]}"')
        raise UnitError(f'expected a quantity string, e.g. "{_EXAMPLES[dimension]}"')
    value, unit_text = _split_number(text)
    unit = _normalise(unit_text)
    if not unit:
        raise UnitError(f'missing unit in {text!r}; give a unit, e.g. "{_EXAMPLES[dimension]}"')
    if unit not in units:
        raise UnitError(_unknown_unit_message(unit, dimension))
    return value * units[unit]


def _table(dimension: str) -> dict[str, float]:
    try:
        return _UNITS[dimension]
    except KeyError:
        raise ValueError(
            f"unknown dimension {dimension!r}; expected one of {', '.join(DIMENSIONS)}"
        ) from None


def _split_number(text: str) -> tuple[float, str]:
    """Read the leading number expression; return its value and the rest (the unit)."""
    pos = len(text) - len(text.lstrip())
    sign = 1.0
    if text[pos : pos + 1] in ("+", "-"):
        sign = -1.0 if text[pos] == "-" else 1.0
        pos += 1
    value, pos = _factor(text, pos)
    while match := _OPERATOR.match(text, pos):
        operand, pos = _factor(text, match.end())
        if match.group(1) == "*":
            value *= operand
        elif operand == 0.0:
            raise UnitError(f"division by zero in {text!r}")
        else:
            value /= operand
    value *= sign
    if not math.isfinite(value):
        raise UnitError(f"{text!r} is not a finite number")
    return value, text[pos:]


def _factor(text: str, pos: int) -> tuple[float, int]:
    match = _NUMBER.match(text, pos)
    if not match:
        raise UnitError(f'cannot read a number in {text!r}; write e.g. "0.5 m" or "pi/4 rad"')
    number = math.pi if match.group(2) else float(match.group(1))
    return number, match.end()


def _normalise(unit: str) -> str:
    unit = "".join(unit.split())
    unit = unit.replace("µ", "u").replace("μ", "u").replace("²", "^2").replace("°", "deg")
    unit = _SQRT_GROUP.sub(r"sqrt(\1)", unit)
    return _SQRT_WORD.sub(r"sqrt(\1)", unit)


def _unknown_unit_message(unit: str, dimension: str) -> str:
    accepted = ", ".join(_UNITS[dimension])
    other = next((dim for dim, units in _UNITS.items() if unit in units), None)
    if other is not None:
        return f"{unit!r} is a unit of {other}, expected {dimension} (accepted: {accepted})"
    hint = '; write products with "*", e.g. "2*pi rad"' if unit.startswith("pi") else ""
    return f"unknown {dimension} unit {unit!r} (accepted: {accepted}){hint}"
