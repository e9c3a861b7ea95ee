"""Writing results at the edge: CSV files with the unit in every header, in the units bench
sheets use (mA, mm, MPa, L/min), and never over a user's existing file.
"""

from __future__ import annotations

import csv
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from . import units

__all__ = ["DISPLAY_UNITS", "BENCH_UNITS", "display_unit", "to_display", "bench_unit", "in_bench_unit", "write_csv", "check_writable", "result_columns"]

DISPLAY_UNITS = {
    "A": "mA",
    "rad": "mrad",
    "rad/s": "rad/s",
    "m": "mm",
    "m/s": "mm/s",
    "Pa": "MPa",
    "m^3/s": "L/min",
    "V": "V",
    "N": "N",
    "N m": "N m",
    "s": "s",
}
"""Display unit for each SI unit (outputs not listed stay SI)."""

_SPECIAL = {"x_f": "um"}  # the flapper moves micrometres


def display_unit(name: str, si: str, override: dict | None = None) -> str:
    """The unit an output ``name`` of SI unit ``si`` is shown in (``override`` maps names to
    units for one plot or file)."""
    if override and name in override:
        return override[name]
    return _SPECIAL.get(name, DISPLAY_UNITS.get(si, si))


def to_display(name: str, values, si: str, override: dict | None = None):
    """``(values in display unit, display unit)``."""
    unit = display_unit(name, si, override)
    return units.from_si(np.asarray(values), unit) if unit != si else np.asarray(values), unit


BENCH_UNITS = {"m": ("mm", "um"), "Pa": ("MPa",), "K": ("degC",), "m^3/s": ("L/min",), "A": ("mA",), "m^2": ("mm^2",),
               "m^3": ("cm^3",)}
"""SI unit -> the bench units a person reads, the first for ordinary values, the second for
those below a tenth of it (a 29 um flapper gap, not 0.029 mm)."""


def bench_unit(si: str, value: float) -> str:
    """The unit a parameter of SI unit ``si`` and value ``value`` is shown in."""
    options = BENCH_UNITS.get(si)
    if not options:
        return si
    if len(options) > 1 and value != 0 and abs(float(units.from_si(value, options[0]))) < 0.1:
        return options[1]
    return options[0]


def in_bench_unit(value: float, si: str, unit: str) -> float:
    """A parameter value of SI unit ``si`` in ``unit`` (from :func:`bench_unit`; infinities as they are)."""
    return value if unit == si or not abs(value) < float("inf") else float(units.from_si(value, unit))


def check_writable(path, overwrite: bool = False) -> Path:
    """Refuse to replace an existing file unless ``overwrite``, to write over a folder, and to
    write into a folder that is missing or not writable."""
    p = Path(path)
    if p.is_dir():
        raise FileExistsError(f"{p} is a folder; give a file name inside it")
    if p.exists() and not overwrite:
        raise FileExistsError(f"{p} exists; refusing to overwrite it (choose another name or pass --overwrite)")
    if not p.parent.is_dir():
        raise FileNotFoundError(f"folder {p.parent} does not exist")
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write into folder {p.parent} (permission denied)")
    return p


def write_csv(path, columns: Mapping[str, np.ndarray], *, overwrite: bool = False) -> Path:
    """Write equal-length columns (headers already carry their units) atomically."""
    p = check_writable(path, overwrite)
    arrays = [np.asarray(v, dtype=float).ravel() for v in columns.values()]
    n = {a.size for a in arrays}
    if len(n) != 1:
        raise ValueError(f"columns have different lengths {sorted(n)}")
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(columns))
            for row in zip(*arrays):
                w.writerow([f"{x:.10g}" for x in row])
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def result_columns(result, names=None) -> dict:
    """CSV columns of a :class:`jaxsv.SimulationResult`: ``time_s`` then each output in its
    display unit, headers like ``x_v_mm``."""
    si_units = dict(result.output_units)
    cols = {"time_s": np.asarray(result.times)}
    for name in names or si_units:
        values, unit = to_display(name, result[name], si_units[name])
        cols[units.header(name, unit)] = values
    return cols
