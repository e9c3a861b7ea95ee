"""Unit conversion at the edges (parameter files, CSV columns, CLI flags, plots).

Inside jaxsv every number is SI. This module is the one place that knows other units: a unit
string maps to its SI unit, a factor and an offset (``si = value * factor + offset``; only
temperatures have an offset). Prefixed forms of the base symbols (``mA``, ``kPa``, ``um``,
``MHz``...) are understood without listing each one.

Column headers written by jaxsv carry their unit after the last name part, with ``/`` and
powers spelt with underscores: ``time_s``, ``current_mA``, ``flow_A_L_min`` (L/min),
``pressure_P1_MPa``. :func:`header` builds such a name and :func:`split_header` reads one.
"""

from __future__ import annotations

import math
import re

__all__ = [
    "UnitError",
    "to_si",
    "from_si",
    "si_unit",
    "is_known",
    "header",
    "split_header",
]


class UnitError(ValueError):
    """An unknown unit, or a unit of the wrong quantity."""


_PREFIXES = {
    "p": 1e-12,
    "n": 1e-9,
    "u": 1e-6,
    "µ": 1e-6,
    "μ": 1e-6,
    "m": 1e-3,
    "c": 1e-2,
    "k": 1e3,
    "M": 1e6,
    "G": 1e9,
}
# Base symbols that take SI prefixes: symbol -> (SI unit, factor).
_PREFIXABLE = {
    "m": ("m", 1.0),
    "g": ("kg", 1e-3),
    "s": ("s", 1.0),
    "A": ("A", 1.0),
    "V": ("V", 1.0),
    "Pa": ("Pa", 1.0),
    "N": ("N", 1.0),
    "Hz": ("Hz", 1.0),
    "ohm": ("ohm", 1.0),
    "Ohm": ("ohm", 1.0),
    "Ω": ("ohm", 1.0),
    "H": ("H", 1.0),
    "W": ("W", 1.0),
    "L": ("m^3", 1e-3),
    "l": ("m^3", 1e-3),
    "rad": ("rad", 1.0),
    "Wb": ("Wb", 1.0),
    "T": ("T", 1.0),
}
_INCH = 0.0254
_PSI = 6894.757293168361
_GALLON = 3.785411784e-3  # US gallon [m^3]
# Units that are not a prefix plus a base symbol: unit -> (SI unit, factor, offset).
_TABLE = {
    "1": ("1", 1.0, 0.0),
    "-": ("1", 1.0, 0.0),
    "": ("1", 1.0, 0.0),
    "%": ("1", 1e-2, 0.0),
    "pct": ("1", 1e-2, 0.0),
    "turns": ("1", 1.0, 0.0),
    "in": ("m", _INCH, 0.0),
    "inch": ("m", _INCH, 0.0),
    "mil": ("m", 1e-3 * _INCH, 0.0),
    "deg": ("rad", math.pi / 180.0, 0.0),
    "min": ("s", 60.0, 0.0),
    "h": ("s", 3600.0, 0.0),
    "rad/s": ("rad/s", 1.0, 0.0),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0, 0.0),
    "bar": ("Pa", 1e5, 0.0),
    "mbar": ("Pa", 1e2, 0.0),
    "psi": ("Pa", _PSI, 0.0),
    "ksi": ("Pa", 1e3 * _PSI, 0.0),
    "atm": ("Pa", 101325.0, 0.0),
    "K": ("K", 1.0, 0.0),
    "degC": ("K", 1.0, 273.15),
    "°C": ("K", 1.0, 273.15),
    "C": ("K", 1.0, 273.15),
    "degF": ("K", 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "°F": ("K", 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "F": ("K", 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "m^2": ("m^2", 1.0, 0.0),
    "mm^2": ("m^2", 1e-6, 0.0),
    "cm^2": ("m^2", 1e-4, 0.0),
    "in^2": ("m^2", _INCH**2, 0.0),
    "m^3": ("m^3", 1.0, 0.0),
    "m^4": ("m^4", 1.0, 0.0),
    "mm^4": ("m^4", 1e-12, 0.0),
    "cm^3": ("m^3", 1e-6, 0.0),
    "cc": ("m^3", 1e-6, 0.0),
    "mm^3": ("m^3", 1e-9, 0.0),
    "in^3": ("m^3", _INCH**3, 0.0),
    "gal": ("m^3", _GALLON, 0.0),
    "m^3/s": ("m^3/s", 1.0, 0.0),
    "L/min": ("m^3/s", 1e-3 / 60.0, 0.0),
    "l/min": ("m^3/s", 1e-3 / 60.0, 0.0),
    "lpm": ("m^3/s", 1e-3 / 60.0, 0.0),
    "L/s": ("m^3/s", 1e-3, 0.0),
    "cm^3/s": ("m^3/s", 1e-6, 0.0),
    "cm^3/min": ("m^3/s", 1e-6 / 60.0, 0.0),
    "in^3/s": ("m^3/s", _INCH**3, 0.0),
    "in^3/min": ("m^3/s", _INCH**3 / 60.0, 0.0),
    "gpm": ("m^3/s", _GALLON / 60.0, 0.0),
    "GPM": ("m^3/s", _GALLON / 60.0, 0.0),
    "m^3/(s Pa)": ("m^3/(s Pa)", 1.0, 0.0),
    "kg/m^3": ("kg/m^3", 1.0, 0.0),
    "g/cm^3": ("kg/m^3", 1e3, 0.0),
    "m^2/s": ("m^2/s", 1.0, 0.0),
    "cSt": ("m^2/s", 1e-6, 0.0),
    "mm^2/s": ("m^2/s", 1e-6, 0.0),
    "Pa s": ("Pa s", 1.0, 0.0),
    "mPa s": ("Pa s", 1e-3, 0.0),
    "cP": ("Pa s", 1e-3, 0.0),
    "N/m": ("N/m", 1.0, 0.0),
    "N/mm": ("N/m", 1e3, 0.0),
    "N s/m": ("N s/m", 1.0, 0.0),
    "N m": ("N m", 1.0, 0.0),
    "N m/A": ("N m/A", 1.0, 0.0),
    "N m/rad": ("N m/rad", 1.0, 0.0),
    "N m s/rad": ("N m s/rad", 1.0, 0.0),
    "kg m^2": ("kg m^2", 1.0, 0.0),
    "V/m": ("V/m", 1.0, 0.0),
    "V/mm": ("V/m", 1e3, 0.0),
    "V s/rad": ("V s/rad", 1.0, 0.0),
    "V/V": ("1", 1.0, 0.0),
    "V/(V s)": ("1/s", 1.0, 0.0),
    "V s/V": ("s", 1.0, 0.0),
    "1/s": ("1/s", 1.0, 0.0),
    "1/K": ("1/K", 1.0, 0.0),
    "1/Pa": ("1/Pa", 1.0, 0.0),
    "m/s": ("m/s", 1.0, 0.0),
    "mm/s": ("m/s", 1e-3, 0.0),
    "in/s": ("m/s", _INCH, 0.0),
    "rad/s^2": ("rad/s^2", 1.0, 0.0),
    "m/s^2": ("m/s^2", 1.0, 0.0),
    "Pa/s": ("Pa/s", 1.0, 0.0),
    "A/s": ("A/s", 1.0, 0.0),
    "V/s": ("V/s", 1.0, 0.0),
    "dB": ("dB", 1.0, 0.0),
    "A turns": ("A", 1.0, 0.0),
}


_ALIASES = {
    # time, angle, frequency, ratios
    "sec": "s", "secs": "s", "msec": "ms", "°": "deg", "degree": "deg", "degrees": "deg", "Deg": "deg", "DEG": "deg",
    "hz": "Hz", "HZ": "Hz", "db": "dB", "DB": "dB", "ratio": "1", "none": "1", "µ": "u", "ohms": "ohm",
    # pressure (gauge pressures are pressures: jaxsv's pressures are gauge, referred to the return line)
    "psig": "psi", "PSI": "psi", "PSIG": "psi", "Psi": "psi", "psid": "psi", "PSID": "psi", "lbf/in^2": "psi",
    "lb/in^2": "psi", "barg": "bar", "Bar": "bar", "BAR": "bar",
    # flow
    "LPM": "L/min", "Lpm": "L/min", "GPM": "gpm", "Gpm": "gpm", "USgpm": "gpm", "cis": "in^3/s", "CIS": "in^3/s",
    "ccm": "cm^3/min",
    # length
    "inches": "in", "in.": "in", "micron": "um", "microns": "um", "mils": "mil", "thou": "mil",
    # temperature
    "Celsius": "degC", "celsius": "degC", "Fahrenheit": "degF", "fahrenheit": "degF", "Kelvin": "K", "kelvin": "K",
}
_POWER = re.compile(r"([A-Za-z])([23])(?![0-9^])")
_DEGREES = re.compile(r"^(?:°|deg\.?|degrees?)\s*([CF])$", re.IGNORECASE)
_CUBIC = re.compile(r"\b(cu|sq)\.?\s*(in|ft|cm|mm|m)\b\.?", re.IGNORECASE)


def _normalize(unit: str) -> str:
    """Common spellings of bench exports: ``in3/s`` and ``cu in/s`` -> ``in^3/s``, ``m³`` ->
    ``m^3``, ``LPM`` -> ``L/min``, ``GPM``, ``psig``, ``deg C``/``℃``/``ºC`` -> ``degC``."""
    u = unit.strip().replace("³", "3").replace("²", "2").replace("·", " ").replace("*", " ")
    u = u.replace("º", "°").replace("˚", "°").replace("℃", "°C").replace("℉", "°F")
    if u in _ALIASES:
        return _ALIASES[u]
    if m := _DEGREES.match(u):
        return "deg" + m.group(1).upper()
    u = _CUBIC.sub(lambda m: m.group(2).lower() + ("^3" if m.group(1).lower() == "cu" else "^2"), u)
    u = _POWER.sub(r"\1^\2", u)
    if u in _ALIASES:
        return _ALIASES[u]
    return "/".join(_ALIASES.get(part.strip(), part.strip()) for part in u.split("/"))


def _lookup(unit: str):
    found = _lookup_exact(unit)
    if found is None:
        norm = _normalize(unit)
        if norm != unit.strip():
            found = _lookup_exact(norm)
    return found


def _lookup_exact(unit: str):
    u = unit.strip()
    if u in _TABLE:
        return _TABLE[u]
    if u in _PREFIXABLE:
        si, f = _PREFIXABLE[u]
        return si, f, 0.0
    for p, pf in _PREFIXES.items():
        if u.startswith(p) and u[len(p) :] in _PREFIXABLE:
            si, f = _PREFIXABLE[u[len(p) :]]
            return si, pf * f, 0.0
    if "/" in u:  # a quotient of two known units without offsets, e.g. "mA/s", "bar/mA"
        num, _, den = u.rpartition("/")
        a, b = _lookup(num), _lookup(den)
        if a is not None and b is not None and a[2] == 0.0 and b[2] == 0.0:
            return f"{a[0]}/{b[0]}", a[1] / b[1], 0.0
    return None


def is_known(unit: str) -> bool:
    """Whether ``unit`` is a unit this module can convert."""
    return _lookup(unit) is not None


def si_unit(unit: str) -> str:
    """The SI unit that ``unit`` converts to (``"mA" -> "A"``, ``"L/min" -> "m^3/s"``)."""
    found = _lookup(unit)
    if found is None:
        raise UnitError(f"unknown unit {unit!r}")
    return found[0]


def to_si(value, unit: str, expect: str | None = None):
    """Convert ``value`` given in ``unit`` to SI. With ``expect``, also check that ``unit``
    measures the same quantity as the SI unit ``expect`` (raising :class:`UnitError`)."""
    found = _lookup(unit)
    if found is None:
        raise UnitError(f"unknown unit {unit!r}")
    si, factor, offset = found
    if expect is not None and si != _lookup(expect)[0]:
        raise UnitError(f"unit {unit!r} measures {si}, expected a unit of {expect}")
    return value * factor + offset


def from_si(value, unit: str):
    """Convert an SI ``value`` to ``unit`` (the inverse of :func:`to_si`)."""
    found = _lookup(unit)
    if found is None:
        raise UnitError(f"unknown unit {unit!r}")
    _, factor, offset = found
    return (value - offset) / factor


_TAG_OF = {"/": "_", "^": "", " ": "", "(": "", ")": ""}


def _tag(unit: str) -> str:
    return "".join(_TAG_OF.get(ch, ch) for ch in unit)


# Header tags for units whose tag is ambiguous when split at the last underscore.
_MULTI_TOKEN_TAGS = sorted(
    {_tag(u): u for u in list(_TABLE) if "/" in u or " " in u}.items(),
    key=lambda kv: -kv[0].count("_"),
)


def header(name: str, unit: str) -> str:
    """Column header with the unit in it: ``header("flow_A", "L/min") -> "flow_A_L_min"``."""
    if unit in ("1", "-", ""):
        return name
    return f"{name}_{_tag(unit)}"


def split_header(column: str) -> tuple[str, str]:
    """Split a jaxsv column header into ``(name, unit)``; ``unit`` is ``"1"`` if none."""
    for tag, unit in _MULTI_TOKEN_TAGS:
        if column.endswith("_" + tag):
            return column[: -len(tag) - 1], unit
    if "_" in column:
        name, tag = column.rsplit("_", 1)
        for unit in (tag, tag.replace("3", "^3").replace("2", "^2")):
            if is_known(unit) and unit not in ("", "-"):
                return name, unit
    return column, "1"
