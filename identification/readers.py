"""Readers for test-bench exports: time histories, frequency responses and static curves.

Bench files come as they come, and these readers take them so:

* comma, tab or semicolon separated (a semicolon or tab file may use decimal commas); UTF-8
  with or without BOM, UTF-16 (Excel "Unicode text") or Windows-1252; CRLF or LF line ends;
* units in the header in parentheses or brackets (``current (mA)``, ``flow [L/min]``), after an
  underscore (jaxsv's own ``current_mA``, ``gain_m_A``), after a space (``P_A psi``) or after
  " / " (``I / mA``), or on a row of their own under the header (``s;mA;bar``); imperial units
  (psi, GPM, in, in^3/s, degF) and SI prefixes are converted to SI;
* values with SI-prefix suffixes (``25.1m``, ``3k``), quoted values;
* comment lines (``#``, ``%`` or ``//``) and one-cell title lines before the header, extra and
  unused columns (text allowed there), blank trailing cells;
* several sweeps or runs in one file: separated by blank lines (or rows of empty cells), by a
  repeated header, by a comment or title line (a title line, e.g. ``Sweep 2``, labels the run
  after it), or labelled by a ``sweep``/``run`` column (numbers or text) or by an ``amplitude``
  column that changes. A label column may be filled in the first row of a run only.

Each column's *quantity* (see :data:`QUANTITIES`) is recognised from its name, and some names
together with their unit: ``command``, ``cmd``, ``input``, ``reference``, ``drive`` are a current
in A-units and a voltage in V-units; ``amplitude`` in dB or as a ratio of units (``mm/mA``) is a
magnitude. A name that does not say which quantity it is -- ``x``, ``position``,
``displacement``, ``stroke`` (spool or ram?), ``p``, ``pressure`` (which port?) -- is *not*
guessed: the column is left unused with a note, and is named by option
(``columns={"ram_position": "position"}``, ``--column ram_position=position``). Any header can be
mapped so (``columns={"current": "Ch1"}``), and a header's unit overridden or supplied
(``units={"Ch1": "mA"}``). A second column of a quantity already recognised is left unused.

Everything is checked, and errors (:class:`BenchDataError`) say file, row and column: a
missing column, a cell that is not a number, a blank or NaN cell in a column a reader uses, a
time (or frequency) that does not increase, too few points, an unknown unit, a unit of the
wrong quantity, duplicate headers, a header without data.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import math
import os
import re
import shlex
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from jaxsv import units as U

__all__ = [
    "BenchDataError",
    "BenchColumn",
    "BenchTable",
    "read_table",
    "TimeHistory",
    "FrequencyResponseData",
    "StaticCurve",
    "read_time_history",
    "read_frequency_response",
    "read_static_curve",
    "PointWindow",
    "QUANTITIES",
]


class BenchDataError(ValueError):
    """A bench file that cannot be read as asked; the message names file, row and column."""


# quantity -> (SI unit, name patterns). A name is matched in lower case with every run of
# spaces, underscores, hyphens, dots and colons made one "_" ("Spool pos." -> "spool_pos");
# "_?" in a pattern is an optional separator. The first matching quantity wins, in this order.
QUANTITIES: dict[str, tuple[str, tuple[str, ...]]] = {
    "sweep": ("1", (r"(sweep|run|test|segment|block|trial)(_?(no|nr|num|number|id|index|#))?",)),
    "time": ("s", (r"t|time|zeit|timestamp|time_?stamp|elapsed_?time|time_?elapsed|rel_?time|time_?rel",)),
    "frequency": ("Hz", (r"f|freq|frequency|frequenz",)),
    "magnitude": ("dB", (r"mag|magnitude|gain|amp_?ratio|ampl_?ratio|amplitude_?ratio|\|h\||amplitude_?response",)),
    "phase": ("rad", (r"ph|phase|phi|phase_?angle|phase_?shift",)),
    "coherence": ("1", (r"coh|coherence|gamma_?2?|γ_?2?|γ²",)),
    "amplitude": ("1", (r"(input_?|excitation_?|test_?|drive_?)?(amp|ampl|amplitude)", r"(input|excitation|drive)_?level")),
    "current": ("A", (r"i|current|(coil|cmd|command|input|drive|valve|test|torque_?motor)_?current|i_?(cmd|coil|in)|di",)),
    # one current per coil of a multi-coil valve (DREHSV, DDV): "I1", "current_2", "Coil 3 current"
    **{f"current_{k}": ("A", (rf"(i|current|coil_?current|i_?coil)_?{k}|coil_?{k}_?(current|i)",)) for k in range(1, 5)},
    "voltage": ("V", (r"u|e_?g|voltage|(coil|cmd|command|input|drive)_?voltage|v_?(ref|cmd|in)|u_?(ref|cmd|in)",)),
    "spool_position": ("m", (r"x_?v|x_?s|spool|spool_?(position|pos|displacement|disp|stroke|travel)",)),
    "ram_position": ("m", (r"x_?p|x_?a|ram|piston|actuator|(ram|actuator|act|piston|rod|cylinder|cyl)_?(position|pos|displacement|disp|stroke|travel)",)),
    "lvdt_voltage": ("V", (r"e_?p|lvdt|lvdt_?(voltage|output|out|signal)|feedback_?voltage|u_?lvdt",)),
    "pressure_A": ("Pa", (r"p_?a|pressure_?a|port_?a_?pressure|p_?port_?a",)),
    "pressure_B": ("Pa", (r"p_?b|pressure_?b|port_?b_?pressure|p_?port_?b",)),
    # the drop across the valve's metering lands, P_s - P_r - |P_L| (a flow-load test's axis)
    "valve_pressure_drop": ("Pa", (r"valve_?(pressure_?drop|p_?drop|delta_?p|dp|δ_?p|drop)|p_?v|dp_?v|pressure_?drop",)),
    "load_pressure": ("Pa", (r"p_?l|p_?load|delta_?p|dp|δ_?p|load_?pressure|(differential|diff)_?pressure|p_?a_p_?b",)),
    "supply_pressure": ("Pa", (r"p_?s|p_?supply|supply_?pressure|supply",)),
    "return_pressure": ("Pa", (r"p_?t|p_?r|p_?tank|return_?pressure|tank_?pressure",)),
    "pressure_1": ("Pa", (r"p_?1|pilot_?(pressure_?)?1",)),
    "pressure_2": ("Pa", (r"p_?2|pilot_?(pressure_?)?2",)),
    "leakage": ("m^3/s", (r"leak|leakage|internal_?leakage|q_?leak|leak_?flow|q_?i|q_?s|q_?supply|supply_?flow",)),
    "flow": ("m^3/s", (r"q|q_?l|q_?load|flow|flow_?rate|load_?flow|q_?a|no_?load_?flow|control_?flow",)),
    "temperature": ("K", (r"t_?oil|t_?fluid|temp|temperature|(oil|fluid)_?temp(erature)?",)),
}
"""Quantity -> (SI unit, name patterns), in the order names are tried."""

# Names that say their quantity only with their unit: pattern -> (SI unit -> quantity).
_BY_UNIT = (
    (r"command|cmd|input|drive|demand|reference|ref|setpoint|set_?point|excitation|control_?signal",
     lambda si: {"A": "current", "V": "voltage"}.get(si)),
    (r"amp|ampl|amplitude", lambda si: "magnitude" if si == "dB" or "/" in si else None),
)
# Names that do not say which quantity they are: pattern -> note shown for the column.
_AMBIGUOUS = (
    (r"x|pos|position|displacement|disp|stroke|travel", "spool_position or ram_position? name it with --column"),
    (r"p|pressure|press", "pressure_A, pressure_B, load_pressure or supply_pressure? name it with --column"),
    (r"command|cmd|input|drive|demand|reference|ref|setpoint|set_?point|excitation|control_?signal",
     "current or voltage? give its unit (A or V) or name it with --column"),
)
_KEY_SEP = re.compile(r"[\s_\-.:]+")
_PLOT = re.compile(r"^(.*?\S)\s*-\s*plot\s*(\d+)\s*$", re.IGNORECASE)  # LabVIEW: "Current (mA) - Plot 0"

_PREFIX = {"p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "k": 1e3, "K": 1e3, "M": 1e6, "G": 1e9}
_NUMBER = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)([pnuµμmkKMG]?)$")
_DIGITS = re.compile(r"^[-+]?\d*(?:\.(\d*))?(?:[eE]([-+]?\d+))?$")
_DECIMAL_COMMA = re.compile(r"^[-+−]?\d*,\d+(?:[eE][-+]?\d+)?[pnuµμmkKMG]?$")
_MISSING = {"", "-", "--", "n/a", "na", "nan", "null", "none", "#n/a", "#nv", "inf", "-inf", "+inf", "infinity", "-infinity"}
_COMMENT = ("#", "%", "//")
_DELIMITER_NAMES = {",": "comma", "\t": "tab", ";": "semicolon"}


@dataclasses.dataclass
class BenchColumn:
    """One column: its header, the name part of it, the recognised quantity (``None``: not
    used), the unit it was given in, its SI unit, and its values in SI (``nan`` where a cell
    was blank, NaN or, in an unused column, text). ``index`` is the 1-based column of the file;
    ``note`` says why a column is not used, where that is worth saying."""

    header: str
    name: str
    quantity: str | None
    unit: str
    si_unit: str
    values: np.ndarray
    index: int = 0
    note: str = ""
    plot: int | None = None  # LabVIEW's "... - Plot N": the plot (curve) the column belongs to
    resolution: np.ndarray | None = None  # SI value of one unit of each cell's last printed digit (used columns)

    def summary(self) -> dict:
        v = self.values[np.isfinite(self.values)]
        res = None if self.resolution is None or not np.isfinite(self.resolution).any() else self.resolution[np.isfinite(self.resolution)]
        return {"column": self.index, "header": self.header, "quantity": self.quantity, "unit": self.unit,
                "si_unit": self.si_unit, "min": float(v.min()) if v.size else None,
                "max": float(v.max()) if v.size else None, "plot": self.plot,
                "resolution": None if res is None else [float(res.min()), float(res.max())], "note": self.note}


@dataclasses.dataclass
class BenchTable:
    """A parsed bench file: delimiter, columns by header, the quantity each carries, the
    1-based file row of every data line, and the segments (sweeps/runs) as arrays of
    data-line indices with their labels."""

    path: str
    delimiter: str
    decimal_comma: bool
    columns: dict  # header -> BenchColumn
    rows: np.ndarray  # 1-based file line of each data row
    segments: list  # list of index arrays into the data rows
    segment_labels: list
    header_row: int = 0
    units_row: int | None = None
    cell_text: dict = dataclasses.field(default_factory=dict, repr=False)  # header -> {data index: text} of non-finite cells

    @property
    def plots(self) -> list:
        """The LabVIEW plot numbers of the columns (empty: the file has no "- Plot N" headers)."""
        return sorted({c.plot for c in self.columns.values() if c.plot is not None})

    def by_quantity(self, quantity: str, plot: int | None = None) -> BenchColumn | None:
        hits = [c for c in self.columns.values() if c.quantity == quantity and (plot is None or c.plot == plot)]
        return hits[0] if hits else None

    def runs(self, quantities) -> list:
        """``(label, data-row indices, plot)`` of each run holding every one of ``quantities``:
        the segments, or in a LabVIEW export with paired X/Y columns per plot each plot that has
        them, over its rows up to its last filled one (a shorter plot's column ends in blanks)."""
        if not self.plots:
            return [(lab, ix, None) for lab, ix in zip(self.segment_labels, self.segments)]
        out = []
        for p in self.plots:
            cols = [self.by_quantity(q, p) for q in quantities]
            if any(c is None for c in cols):
                continue
            filled = np.flatnonzero(np.any([np.isfinite(c.values) for c in cols], axis=0))
            if filled.size:
                out.append((f"Plot {p}", np.arange(filled[-1] + 1), p))
        return out

    def require(self, quantity: str, what: str, plot: int | None = None) -> BenchColumn:
        if quantity not in QUANTITIES:
            raise BenchDataError(f"unknown quantity {quantity!r}; quantities are {', '.join(QUANTITIES)}")
        col = self.by_quantity(quantity, plot)
        if col is None:
            found = ", ".join(f"{c.header!r} = {c.quantity or 'not used'}" + (f" ({c.note})" if c.note else "")
                              for c in self.columns.values())
            raise BenchDataError(
                f"{self.path}: row {self.header_row}: no {quantity.replace('_', ' ')} column for {what} (columns: {found}); "
                f"name it with --column {quantity}=HEADER (columns={{'{quantity}': HEADER}})"
            )
        return col

    def where(self, col: BenchColumn, i: int | None = None) -> str:
        """``"FILE: row R, column C 'HEADER'"`` for data row ``i`` (the header row if None)."""
        row = self.header_row if i is None else int(self.rows[i])
        return f"{self.path}: row {row}, column {col.index} {col.header!r}"

    def uses(self) -> dict:
        """What each reader makes of this table, by running it (the same checks as a fit's):
        ``{use: (True, "2 runs") or (False, why not)}`` for every use its columns suggest."""
        q = {c.quantity for c in self.columns.values()}
        tries = {}
        if "time" in q:
            tries["time history"] = lambda: read_time_history(self)
        if "frequency" in q:
            tries["frequency response"] = lambda: read_frequency_response(self)
        for x, y in (("current", "flow"), ("current", "load_pressure"), ("current", "leakage"), ("load_pressure", "flow"),
                     ("valve_pressure_drop", "flow"), ("voltage", "flow"), ("voltage", "load_pressure"), ("voltage", "leakage")):
            if {x, y} <= q:
                tries[f"static curve {x} -> {y}"] = lambda x=x, y=y: read_static_curve(self, x=x, y=y)
        out = {}
        for use, read in tries.items():
            try:
                runs = read()
                out[use] = (True, f"{len(runs)} run{'s' if len(runs) != 1 else ''}: " + ", ".join(
                    f"{r.label} ({np.size(getattr(r, 'time', getattr(r, 'x', getattr(r, 'freq_Hz', None))))} points)" for r in runs))
            except BenchDataError as e:
                out[use] = (False, str(e))
        return out

    def reads_as(self) -> list[str]:
        """What the readers can take from this table (those of :meth:`uses` that read)."""
        return [use for use, (ok, _) in self.uses().items() if ok]

    def describe(self) -> dict:
        """What ``jaxsv inspect`` shows: delimiter, header row, columns with quantity, units and
        SI range, data rows and segments, and what the file reads as and cannot be read as (with
        the reason the reader gives)."""
        uses = self.uses()
        return {
            "file": self.path,
            "delimiter": _DELIMITER_NAMES.get(self.delimiter, repr(self.delimiter)),
            "decimal_comma": self.decimal_comma,
            "header_row": self.header_row,
            "units_row": self.units_row,
            "data_rows": int(self.rows.size),
            "segments": [{"label": lab, "rows": int(len(ix)), "first_row": int(self.rows[ix[0]]), "last_row": int(self.rows[ix[-1]])}
                         for lab, ix in zip(self.segment_labels, self.segments)],
            "columns": [c.summary() for c in self.columns.values()],
            "plots": self.plots,
            "reads_as": [use for use, (ok, _) in uses.items() if ok],
            "runs": {use: text for use, (ok, text) in uses.items() if ok},
            "cannot_read_as": {use: why for use, (ok, why) in uses.items() if not ok},
        }


# ---------------------------------------------------------------------------- file level


def _read_text(path: str) -> str:
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise BenchDataError(f"{path}: cannot read ({e.strerror})") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return data.decode("utf-16", errors="replace")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")  # Windows bench PCs: ° and µ as single bytes


def _sniff(lines: list[str]) -> str:
    """The delimiter that splits the most lines into the same number of cells (ties: tab, then
    semicolon, then comma: a semicolon file may hold decimal commas)."""
    best, score = ",", (-1.0, 0)
    for rank, d in enumerate((",", ";", "\t")):
        counts = [ln.count(d) for ln in lines[:50]]
        positive = [c for c in counts if c]
        if not positive:
            continue
        mode = max(set(positive), key=positive.count)
        s = (sum(c == mode for c in counts) / len(counts), rank)
        if s > score:
            best, score = d, s
    return best


def _split(line: str, delim: str) -> list[str]:
    return [c.strip().replace("\ufeff", "") for c in next(csv.reader([line], delimiter=delim, skipinitialspace=True))]


def _parse_cell(cell: str, decimal_comma: bool) -> float:
    """A number with an optional SI-prefix suffix; blank and NaN-like cells give nan (an error
    later only if a reader uses the column). Raises ValueError for anything else."""
    s = cell.strip().strip('"').strip()
    if s.lower() in _MISSING:
        return math.nan
    s = s.replace("−", "-").replace(" ", "").replace("\u00a0", "").replace("\u202f", "")
    if decimal_comma:
        s = s.replace(",", ".")
    m = _NUMBER.match(s)
    if not m:
        raise ValueError(s)
    return float(m.group(1)) * (_PREFIX[m.group(2)] if m.group(2) else 1.0)


def _cell_format(cell: str, decimal_comma: bool) -> tuple[bool, float]:
    """``(whether the number carries an SI-prefix suffix, the value of one unit of its last
    printed digit including that prefix)`` of a cell that parses: ``"25.1m" -> (True, 1e-4)``,
    ``"2.50" -> (False, 0.01)``, ``"1.5e-3" -> (False, 1e-4)``, ``"100" -> (False, 1)``."""
    s = cell.strip().strip('"').strip().replace("−", "-").replace(" ", "").replace("\u00a0", "").replace("\u202f", "")
    if decimal_comma:
        s = s.replace(",", ".")
    m = _NUMBER.match(s)
    if not m:
        return False, math.nan
    d = _DIGITS.match(m.group(1))
    decimals = len(d.group(1) or "") if d else 0
    exponent = int(d.group(2)) if d and d.group(2) else 0
    return bool(m.group(2)), 10.0 ** (exponent - decimals) * (_PREFIX[m.group(2)] if m.group(2) else 1.0)


def _unprefixed(unit: str) -> str | None:
    """The unit without its SI prefix (``"mA" -> "A"``, ``"kPa" -> "Pa"``), or None for a unit
    without one (``"L/min"``, ``"min"``, ``"psi"``)."""
    u = unit.strip()
    for p in sorted(_PREFIX, key=len, reverse=True):
        rest = u[len(p):]
        if u.startswith(p) and rest and U.is_known(rest) and U.is_known(u) and U.si_unit(rest) == U.si_unit(u):
            return rest
    return None


def _is_number(cell: str, decimal_comma: bool) -> bool:
    try:
        return math.isfinite(_parse_cell(cell, decimal_comma))
    except ValueError:
        return False


def _strip_brackets(cell: str) -> str:
    c = cell.strip()
    if len(c) >= 2 and c[0] in "([{" and c[-1] in ")]}":
        return c[1:-1].strip()
    return c


def _is_units_row(cells: list[str], decimal_comma: bool) -> bool:
    """A row of units under the header (``s;mA;[bar];-``): no number, mostly known units."""
    filled = [c for c in cells if c]
    if not filled or any(_is_number(c, decimal_comma) for c in filled):
        return False
    known = sum(U.is_known(_strip_brackets(c)) and _strip_brackets(c) not in ("", "-") for c in filled)
    return known >= 1 and 2 * known >= len(filled)


# ---------------------------------------------------------------------------- headers


def _key(name: str) -> str:
    return _KEY_SEP.sub("_", name.strip().lower()).strip("_")


def _readings(cell: str) -> list[tuple[str, str | None]]:
    """The ways a header cell splits into ``(name, unit)``, most explicit first; the last is the
    whole cell without a unit. ``"current (mA)" -> [("current", "mA")]``; ``"P_A psi"``;
    ``"I / mA"``; ``"x_v_mm"``, ``"gain_m_A"`` (jaxsv's own headers)."""
    c = cell.strip().strip('"').strip()
    m = re.match(r"^(.*?)\s*[\(\[\{]\s*([^\(\[\{]*?)\s*[\)\]\}]\s*$", c)
    if m and m.group(1).strip():
        return [(m.group(1).strip(), m.group(2).strip())]
    out = []
    m = re.match(r"^(.*\S)\s+/\s+(\S+)$", c)  # DIN style "I / mA"
    if m and U.is_known(m.group(2)):
        out.append((m.group(1), m.group(2)))
    if " " in c:
        head, tail = c.rsplit(" ", 1)
        if head.strip() and tail not in ("", "-", "1") and U.is_known(tail):
            out.append((head.strip(), tail))
    tokens = c.split("_")
    for k in (2, 1):  # "gain_m_A" -> ("gain", "m/A"); "x_v_mm" -> ("x_v", "mm")
        if len(tokens) > k and all(tokens[-k:]) and "_".join(tokens[:-k]).strip():
            unit = "/".join(tokens[-k:])
            if unit not in ("", "-", "1") and U.is_known(unit):
                out.append(("_".join(tokens[:-k]), unit))
    name, unit = U.split_header(c)
    if unit != "1" and (name, unit) not in out and name:
        out.append((name, unit))
    out.append((c, None))
    return out


def _recognise(name: str, si: str | None) -> tuple[str | None, str]:
    """``(quantity or None, note)`` of a column name with the SI unit of its unit (or None)."""
    key = _key(name)
    for pattern, by_unit in _BY_UNIT:
        if si is not None and re.fullmatch(pattern, key) and (q := by_unit(si)):
            return q, ""
    for q, (_, patterns) in QUANTITIES.items():
        if any(re.fullmatch(p, key) for p in patterns):
            return q, ""
    for pattern, note in _AMBIGUOUS:
        if re.fullmatch(pattern, key):
            return None, f"ambiguous: {note}"
    return None, ""


def _si(unit: str | None) -> str | None:
    return U.si_unit(unit) if unit is not None and U.is_known(unit) else None


def _fits(q: str, si: str) -> bool:
    if q in ("amplitude", "sweep"):
        return True
    if q == "magnitude":
        return si in ("dB", "1") or "/" in si
    return si == QUANTITIES[q][0]


def _choose(readings, override: str | None, mapped: str | None):
    """Pick the reading of a header: the first whose name is a quantity its unit fits, else the
    whole cell if its name is a quantity, else the first with a unit. Returns
    ``(name, unit or None, quantity or None, note)``."""
    cands = []
    for name, unit in readings:
        unit = override if override is not None else unit
        q, note = (mapped, "") if mapped else _recognise(name, _si(unit))
        cands.append((name, unit, q, note))
    if len(cands) == 1:
        return cands[0]
    for name, unit, q, note in cands[:-1]:
        if q is not None and (si := _si(unit)) is not None and _fits(q, si):
            return name, unit, q, note
    whole = cands[-1]
    if whole[2] is not None or whole[3]:
        return whole
    return cands[0]


def _opt(flag: str, value: str) -> str:
    """A command-line option as a user would type it: ``--unit 'Current (V)=mA'``."""
    return f"{flag} {shlex.quote(value)}"


_EXAMPLE_UNIT = {"s": "ms", "A": "mA", "V": "V", "m": "mm", "Pa": "bar", "m^3/s": "L/min", "Hz": "Hz", "dB": "dB",
                 "rad": "deg", "K": "degC"}


# ---------------------------------------------------------------------------- the table


def read_table(path, *, units: Mapping[str, str] | None = None, columns: Mapping[str, str] | None = None) -> BenchTable:
    """Read a bench export into SI columns (see the module docstring).

    Args:
        path: the file.
        units: header (or its name part) -> unit, overriding or supplying the header's unit.
        columns: quantity -> header (or its name part), naming columns whose headers do not say
            what they are.

    Raises:
        BenchDataError: with file, row and column, for anything that cannot be read.
    """
    path = os.fspath(path)
    units, columns = dict(units or {}), dict(columns or {})
    lines = re.split(r"\r\n|\r|\n", _read_text(path))  # not str.splitlines: row numbers as an editor counts them
    kind = ["comment" if ln.lstrip().startswith(_COMMENT) else "blank" if not ln.strip() else "text" for ln in lines]
    text_lines = [ln for ln, k in zip(lines, kind) if k == "text"]
    if not text_lines:
        raise BenchDataError(f"{path}: the file has no header and no data")
    delim = _sniff(text_lines)

    # the header: the first line that splits into two or more cells (one-cell title lines before it are skipped)
    header_ix = next((i for i, k in enumerate(kind) if k == "text" and len(_split(lines[i], delim)) >= 2), None)
    if header_ix is None:
        first = kind.index("text")
        raise BenchDataError(f"{path}: row {first + 1}: expected a header of two or more columns separated by comma, tab or "
                             f"semicolon, found {lines[first].strip()[:60]!r}")
    header_row = header_ix + 1
    raw_header = _split(lines[header_ix], delim)
    while raw_header and not raw_header[-1]:
        raw_header.pop()
    headers = [h or f"(blank {k + 1})" for k, h in enumerate(raw_header)]
    seen: dict[str, int] = {}
    for k, h in enumerate(headers):
        if h in seen:
            raise BenchDataError(f"{path}: row {header_row}, columns {seen[h] + 1} and {k + 1}: duplicate header {h!r}; "
                                 f"rename one of them")
        seen[h] = k
    ncol = len(headers)

    data_ix = [i for i in range(header_ix + 1, len(lines)) if kind[i] == "text"]
    decimal_comma = delim != "," and any(_DECIMAL_COMMA.match(c) for i in data_ix[:200] for c in _split(lines[i], delim))
    units_row = None
    unit_cells = [""] * ncol
    if data_ix and _is_units_row(cells := _split(lines[data_ix[0]], delim), decimal_comma):
        units_row = data_ix[0] + 1
        unit_cells = [_strip_brackets(c) for c in (cells + [""] * ncol)[:ncol]]

    # column meaning ("Current (mA) - Plot 0": the plot number apart, the rest read as any header)
    plot_of = [int(m.group(2)) if (m := _PLOT.match(h)) else None for h in headers]
    readings = [_readings(_PLOT.match(h).group(1) if p is not None else h) for h, p in zip(headers, plot_of)]
    names_of = [{n for n, _ in r} for r in readings]

    def find(key: str, what: str) -> int:
        hits = [k for k, h in enumerate(headers) if h == key.strip()] or [k for k in range(ncol) if key.strip() in names_of[k]]
        if len(hits) != 1:
            where = "no column" if not hits else "several columns"
            raise BenchDataError(f"{path}: row {header_row}: {where} {key!r} for {what}; columns are {headers}")
        return hits[0]

    mapped: dict[int, str] = {}
    for q, h in columns.items():
        if q not in QUANTITIES:
            hint = f" (write QUANTITY=COLUMN, e.g. current={q})" if any(q in (h0, *n) for h0, n in zip(headers, names_of)) else ""
            raise BenchDataError(f"unknown quantity {q!r} in the column mapping{hint}; quantities are {', '.join(QUANTITIES)}")
        k = find(h, _opt("--column", f"{q}={h}"))
        if k in mapped:
            raise BenchDataError(f"{path}: column {k + 1} {headers[k]!r} is mapped to both {mapped[k]} and {q}")
        mapped[k] = q
    override: dict[int, str] = {}
    for h, u in units.items():
        override[find(h, _opt("--unit", f"{h}={u}"))] = u.strip()

    meta = []  # (header, name, quantity, unit, si, note)
    taken = {q if plot_of[k] is None else (q, plot_of[k]): headers[k] for k, q in mapped.items()}
    for k, h in enumerate(headers):
        ov = override.get(k)
        if ov is None and unit_cells[k] and not any(u for _, u in readings[k][:-1]):
            ov = unit_cells[k]  # the units row supplies units the header does not give
        name, unit, q, note = _choose(readings[k], ov, mapped.get(k))
        here = f"{path}: row {units_row if ov is not None and k not in override and units_row else header_row}, column {k + 1} {h!r}"
        key = q if plot_of[k] is None else (q, plot_of[k])
        if q is not None and k not in mapped and key in taken:
            note, q = f"a second {q} column ({taken[key]!r} is used)", None
        if q is not None:
            taken.setdefault(key, h)
        if unit is None:
            if q in (None, "sweep", "coherence", "amplitude"):
                unit = "1"
            elif q == "magnitude":
                raise BenchDataError(f"{here}: the magnitude has no unit: write 'dB', a ratio such as 'mm/mA', or '-' for a "
                                     f"plain ratio in the header, or give {_opt('--unit', h + '=dB')}")
            else:
                raise BenchDataError(f"{here}: the {q.replace('_', ' ')} has no unit; write it in the header, e.g. "
                                     f"'{name} ({_EXAMPLE_UNIT.get(QUANTITIES[q][0], QUANTITIES[q][0])})', or give {_opt('--unit', h + '=UNIT')}")
        if not U.is_known(unit):
            if q is not None:
                src = "given" if k in override else "in the header"
                raise BenchDataError(f"{here}: unknown unit {unit!r} ({src}) for the {q.replace('_', ' ')}; "
                                     f"{'fix the header or ' if k not in override else ''}give {_opt('--unit', h + '=UNIT')}")
            meta.append((h, name, None, unit, "?", note or f"unknown unit {unit!r}; not used"))
            continue
        si = U.si_unit(unit)
        if q is not None and not _fits(q, si):
            want = QUANTITIES[q][0]
            raise BenchDataError(f"{here}: unit {unit!r} measures {si}, not {q.replace('_', ' ')} ({want}); fix the header, "
                                 f"give {_opt('--unit', h + '=UNIT')}, or say what the column is with {_opt('--column', 'QUANTITY=' + h)}")
        meta.append((h, name, q, unit, si, note))

    # data rows and segments
    rows, values, block_of_row, labels_text = [], [], [], []
    nonfinite: dict[int, dict[int, str]] = {}
    prefixed = np.zeros(len(meta), int)  # cells with an SI-prefix suffix, per column
    nonzero = np.zeros(len(meta), int)  # finite non-zero cells, per column
    resolution = [[] for _ in meta]
    first_prefixed: list[str | None] = [None] * len(meta)
    block, started, titles = 0, False, {}
    header_cf = [c.casefold() for c in raw_header]
    sweep_k = next((k for k, m in enumerate(meta) if m[2] == "sweep"), None)

    def brk():
        nonlocal block, started
        if started:
            block, started = block + 1, False

    for i in range(header_ix + 1, len(lines)):
        n = i + 1
        if kind[i] != "text":
            if kind[i] == "blank" or started:
                brk()
            continue
        if n == units_row:
            continue
        cells = _split(lines[i], delim)
        if not any(cells):
            brk()
            continue
        if len(cells) == 1 and not _is_number(cells[0], decimal_comma):
            brk()  # a title line ("Sweep 2") labels the run after it
            titles[block] = cells[0]
            continue
        if [c.casefold() for c in cells[:ncol]] == header_cf and not any(cells[ncol:]):
            brk()  # a repeated header starts a new block
            continue
        if units_row is not None and [_strip_brackets(c) for c in cells[:ncol]] == unit_cells and not started:
            continue  # the units row repeated under a repeated header
        if len(cells) > ncol and any(cells[ncol:]):
            hint = " (if the numbers use decimal commas, separate the cells with semicolons or tabs)" if delim == "," else ""
            raise BenchDataError(f"{path}: row {n}: {len(cells)} cells for {ncol} columns (the header at row {header_row}){hint}")
        cells = (cells + [""] * ncol)[:ncol]
        row = []
        for k, ((h, _, q, _, _si, _), cell) in enumerate(zip(meta, cells)):
            try:
                v = _parse_cell(cell, decimal_comma)
            except ValueError:
                if q is not None and q != "sweep":
                    raise BenchDataError(f"{path}: row {n}, column {k + 1} {h!r}: {cell!r} is not a number") from None
                v = math.nan  # text in a column no reader uses, or a run label
            if q is not None and not math.isfinite(v):
                nonfinite.setdefault(k, {})[len(rows)] = cell
            if q is not None and q != "sweep":
                has_prefix, r = _cell_format(cell, decimal_comma) if math.isfinite(v) else (False, math.nan)
                prefixed[k] += has_prefix
                nonzero[k] += bool(math.isfinite(v) and v != 0.0)
                if has_prefix and first_prefixed[k] is None:
                    first_prefixed[k] = cell.strip()
                resolution[k].append(r)
            row.append(v)
        rows.append(n)
        values.append(row)
        block_of_row.append(block)
        labels_text.append(cells[sweep_k] if sweep_k is not None else "")
        started = True
    if not rows:
        raise BenchDataError(f"{path}: no data rows after the header (row {header_row})")

    arr = np.array(values, dtype=float)
    cols = {}
    for k, (h, name, q, unit, si, note) in enumerate(meta):
        v = arr[:, k]
        base = _unprefixed(unit) if prefixed[k] and k not in override and si != "?" else None
        if base is not None and prefixed[k] < nonzero[k]:
            # some cells plain, some prefixed: not LabVIEW's engineering format (which prefixes
            # every value below 1), so the prefixes multiply the header's unit; say so
            note = "; ".join(x for x in (note, (
                f"{prefixed[k]} of {nonzero[k]} cells carry an SI prefix (e.g. {first_prefixed[k]!r}), read as multiples of the "
                f"header's {unit}; if they are in {base}, give {_opt('--unit', h + '=' + base)}")) if x)
            base = None
        if base is not None:
            # "25.1m" under "Current (mA)": LabVIEW's engineering format writes the value in the
            # base unit with its own prefix (25.1m A = 25.1 mA); taking the header's mA as well
            # would make it 25.1 uA, 1000x off. Say which reading was taken and how to get the other.
            first = first_prefixed[k]
            note = "; ".join(x for x in (note, (
                f"cells in engineering notation (e.g. {first!r}) read in {base}, the unit of that notation, not in the header's "
                f"{unit} ({first} {base} rather than {first} {unit}, {U.to_si(1.0, base) / U.to_si(1.0, unit):g}x apart); if they "
                f"are in {unit}, give {_opt('--unit', h + '=' + unit)}")) if x)
            unit = base
        conv = np.full_like(v, np.nan) if si == "?" else np.asarray(U.to_si(v, unit), dtype=float)
        res = None
        if resolution[k]:
            r = np.asarray(resolution[k], dtype=float)
            res = np.abs(np.asarray(U.to_si(r, unit), dtype=float) - np.asarray(U.to_si(0.0 * r, unit), dtype=float))
        cols[h] = BenchColumn(h, name, q, unit, si, conv, k + 1, note, plot_of[k], res)
    cell_text = {meta[k][0]: d for k, d in nonfinite.items()}
    table = BenchTable(path, delim, decimal_comma, cols, np.array(rows), [], [], header_row, units_row, cell_text)
    table.segments, table.segment_labels = _segments(table, np.array(block_of_row), labels_text, sweep_k is not None, titles)
    return table


def _fill(labels: list, blocks: np.ndarray) -> list:
    """Forward-fill blank labels within each block."""
    out, last = [], None
    for i, lab in enumerate(labels):
        if i and blocks[i] != blocks[i - 1]:
            last = None
        last = lab if lab not in ("", None) else last
        out.append(last)
    return out


def _segments(table: BenchTable, blocks: np.ndarray, sweep_text: list, has_sweep: bool, titles: dict):
    labels = [None] * len(blocks)
    if has_sweep:
        labels = _fill(sweep_text, blocks)
    elif (amp := table.by_quantity("amplitude")) is not None:
        v = amp.values
        text = ["" if not np.isfinite(x) else (f"{x:g} {amp.si_unit}" if amp.si_unit != "1" else f"{x:g}") for x in v]
        filled = _fill(text, blocks)
        starts = [i for i in range(len(v)) if i == 0 or blocks[i] != blocks[i - 1] or filled[i] != filled[i - 1]]
        runs = np.diff(starts + [len(v)])
        if len({x for x in filled if x}) > 1 and runs.min() >= 2:  # a changing amplitude, not a measured signal
            labels = filled
    segments, names = [], []
    start = 0
    for i in range(1, len(blocks) + 1):
        if i == len(blocks) or blocks[i] != blocks[i - 1] or labels[i] != labels[i - 1]:
            ix = np.arange(start, i)
            segments.append(ix)
            lab = labels[start]
            names.append(lab if lab not in (None, "") else titles.get(int(blocks[start]), str(len(segments))))
            start = i
    return segments, names


# ---------------------------------------------------------------------------- checks


def _finite(table: BenchTable, col: BenchColumn, ix) -> np.ndarray:
    v = col.values[ix]
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        i = int(ix[bad[0]])
        text = table.cell_text.get(col.header, {}).get(i, "")
        raise BenchDataError(f"{table.where(col, i)}: no value ({'blank cell' if not text else repr(text)}); "
                             f"fill it in or remove the row")
    return v


def _enough(table: BenchTable, col: BenchColumn, ix, label: str, min_points: int, what: str):
    if len(ix) < min_points:
        r0, r1 = table.rows[ix[0]], table.rows[ix[-1]]
        rows = f"row {r0}" if r0 == r1 else f"rows {r0}-{r1}"
        raise BenchDataError(f"{table.path}: {rows}, column {col.index} {col.header!r}: {len(ix)} point{'s' if len(ix) != 1 else ''} "
                             f"in segment {label!r}; {what} needs at least {min_points}")


def _enough_left(table: BenchTable, col: BenchColumn, ix, n_run: int, label: str, min_points: int, what: str, select):
    if select and len(ix) < min_points:
        raise BenchDataError(f"{table.path}: {col.header!r}, segment {label!r}: {len(ix)} of {n_run} points are left by "
                             f"{', '.join(map(str, select))}; {what} needs at least {min_points}")


def _increasing(table: BenchTable, col: BenchColumn, ix, v, advice: str):
    back = np.flatnonzero(np.diff(v) <= 0)
    if back.size:
        j = back[0] + 1
        raise BenchDataError(f"{table.where(col, int(ix[j]))}: {col.quantity} does not increase ({v[j]:g} {col.si_unit} after "
                             f"{v[j - 1]:g} {col.si_unit}); {advice}")


@dataclasses.dataclass(frozen=True)
class PointWindow:
    """A choice of points by the value of one quantity: rows whose ``quantity`` lies within
    ``[lo, hi]`` (SI; either end may be infinite) are kept (``keep``: a range) or left out (an
    exclusion). ``option`` is how the user wrote it, for messages (``--range current=-20mA:20mA``).
    A cell without a value is never left out by a window: the readers' own checks report it."""

    quantity: str
    lo: float
    hi: float
    keep: bool = True
    option: str = ""

    def __str__(self) -> str:
        return self.option or f"{self.quantity} {'in' if self.keep else 'outside'} [{self.lo:g}, {self.hi:g}]"


def _selected(table: BenchTable, ix, plot, select) -> np.ndarray:
    """The rows ``ix`` of a run that every window of ``select`` lets through; a blank cell of a
    window's quantity always does (the reader names it). A window on a quantity the run has no
    column of is an error."""
    keep = np.ones(len(ix), dtype=bool)
    for w in select:
        col = table.by_quantity(w.quantity, plot)
        if col is None:
            raise BenchDataError(f"{table.path}: {w}: the file has no {w.quantity.replace('_', ' ')} column to choose points by")
        v = col.values[ix]
        inside = (v >= w.lo) & (v <= w.hi)
        keep &= (inside if w.keep else ~inside) | ~np.isfinite(v)
    return np.asarray(ix)[keep]


@dataclasses.dataclass
class TimeHistory:
    """One run of a time-domain test, SI: ``time`` [s], ``signals`` quantity -> values."""

    time: np.ndarray
    signals: dict
    label: str
    source: str
    keep: np.ndarray | None = None  # bool per sample: the samples compared with the model (None: all)

    @property
    def left_out(self) -> int:
        """Samples of the run left out of the comparison by the point windows it was read with."""
        return 0 if self.keep is None else int(self.keep.size - np.count_nonzero(self.keep))


@dataclasses.dataclass
class FrequencyResponseData:
    """One measured frequency response: frequency [Hz] (increasing; a file that sweeps down is
    reversed), magnitude as a ratio (in SI units of output/input when the header gives such a
    unit, e.g. ``mm/mA``; ``relative`` when it is given in dB or without unit, i.e. in the
    bench's own reference), phase [rad], optional coherence [0..1] and input amplitude (the
    segment's median, SI when its header has a unit)."""

    freq_Hz: np.ndarray
    magnitude: np.ndarray
    phase: np.ndarray
    coherence: np.ndarray | None
    amplitude: float | None
    relative: bool
    label: str
    source: str
    left_out: int = 0  # points of the sweep left out by the point windows it was read with

    @property
    def complex(self):
        return self.magnitude * np.exp(1j * self.phase)


@dataclasses.dataclass
class StaticCurve:
    """A static characteristic: ``x`` against ``y`` (SI), e.g. current -> flow, in file order
    (a bench curve may run up and down)."""

    x_quantity: str
    x: np.ndarray
    y_quantity: str
    y: np.ndarray
    label: str
    source: str
    y_resolution: np.ndarray | None = None  # SI value of one unit of each y cell's last printed digit
    left_out: int = 0  # points of the run left out by the point windows it was read with

    def noise_estimate(self) -> np.ndarray:
        """Per-point noise standard deviation of ``y`` [SI] for a file that does not give one:
        white noise from the second differences (:func:`identification.experiments.noise_from_differences`)
        with each cell's quantisation as a floor, ``resolution / sqrt(12)`` (a uniform rounding
        error), so that a bench printing 0.1 GPM steps above 1 GPM and 0.01 GPM below weighs its
        coarse points less, and quantised data never give a noise of zero."""
        from .experiments import noise_from_differences

        white = noise_from_differences(self.y)
        quantum = 0.0 if self.y_resolution is None else np.nan_to_num(self.y_resolution) / math.sqrt(12.0)
        return np.sqrt(white**2 + np.square(quantum)) * np.ones_like(self.y)


def read_time_history(path, *, units=None, columns=None, min_points: int = 10, select=()) -> list[TimeHistory]:
    """Time histories (one per segment); needs a time column (strictly increasing in each
    segment) and at least one other recognised signal; every recognised column must be filled.
    ``select`` (:class:`PointWindow` of ``time``) marks the samples to compare (``keep``); the
    whole record stays, as the command the model is driven with."""
    t = path if isinstance(path, BenchTable) else read_table(path, units=units, columns=columns)
    tc = t.require("time", "a time history")
    others = [c for c in t.columns.values() if c.quantity not in (None, "time", "sweep")]
    if not others:
        raise BenchDataError(f"{t.path}: row {t.header_row}: no signal besides time is recognised; name columns with "
                             f"--column QUANTITY=HEADER")
    out = []
    for lab, ix, plot in t.runs(("time",)):
        tc = t.require("time", "a time history", plot)
        time = _finite(t, tc, ix)
        _enough(t, tc, ix, lab, min_points, "a time history")
        _increasing(t, tc, ix, time, "sort the rows, or separate the runs with a blank line")
        keep = None
        if select:
            bad = [str(w) for w in select if w.quantity != "time"]
            if bad:
                raise BenchDataError(f"{t.path}: {bad[0]}: points of a time history are chosen by time windows only "
                                     "(the command between them drives the model)")
            kept = _selected(t, ix, plot, select)
            _enough_left(t, tc, kept, len(ix), lab, min_points, "a time history", select)
            keep = np.isin(ix, kept)
        out.append(TimeHistory(time, {c.quantity: _finite(t, c, ix) for c in others if plot is None or c.plot == plot}, lab, t.path,
                               keep))
    return out


def read_frequency_response(path, *, units=None, columns=None, min_points: int = 3, select=()) -> list[FrequencyResponseData]:
    """Frequency responses (one per sweep); frequency strictly increasing or strictly
    decreasing in each sweep, magnitude in dB or as a ratio, phase in deg/rad; only the points
    that the windows ``select`` (:class:`PointWindow`: a frequency band, a coherence floor) let
    through."""
    t = path if isinstance(path, BenchTable) else read_table(path, units=units, columns=columns)
    fc = t.require("frequency", "a frequency response")
    mc = t.require("magnitude", "a frequency response")
    pc = t.require("phase", "a frequency response")
    cc, ac = t.by_quantity("coherence"), t.by_quantity("amplitude")
    out = []
    for lab, ix in zip(t.segment_labels, t.segments):
        n_run = len(ix)
        ix = _selected(t, ix, None, select)
        _enough_left(t, fc, ix, n_run, lab, min_points, "a frequency response", select)
        f = _finite(t, fc, ix)
        _enough(t, fc, ix, lab, min_points, "a frequency response")
        if len(f) > 1 and f[1] < f[0]:  # a downward sweep
            ix = ix[::-1]
            f = f[::-1]
        _increasing(t, fc, ix, f, "a sweep runs up or down; separate the sweeps with a blank line or a sweep column")
        if f[0] <= 0:
            raise BenchDataError(f"{t.where(fc, int(ix[0]))}: frequency {f[0]:g} Hz; it must be > 0")
        mag = _finite(t, mc, ix)
        relative = mc.si_unit in ("dB", "1")
        ratio = 10 ** (mag / 20.0) if mc.si_unit == "dB" else mag
        if np.any(ratio <= 0):
            j = int(np.flatnonzero(ratio <= 0)[0])
            raise BenchDataError(f"{t.where(mc, int(ix[j]))}: magnitude {mag[j]:g}; a magnitude ratio must be > 0 (give "
                                 f"{_opt('--unit', mc.header + '=dB')} if it is in dB)")
        coh = None
        if cc is not None:
            coh = _finite(t, cc, ix)
            if np.any((coh < 0) | (coh > 1)):
                j = int(np.flatnonzero((coh < 0) | (coh > 1))[0])
                raise BenchDataError(f"{t.where(cc, int(ix[j]))}: coherence {coh[j]:g} is outside 0..1 (give "
                                     f"{_opt('--unit', cc.header + '=%')} if it is in percent)")
        amp = None
        if ac is not None and np.isfinite(ac.values[ix]).any():
            amp = float(np.median(ac.values[ix][np.isfinite(ac.values[ix])]))
        out.append(FrequencyResponseData(f, ratio, _finite(t, pc, ix), coh, amp, relative, lab, t.path, n_run - len(ix)))
    return out


def read_static_curve(path, *, x: str = "current", y: str = "flow", units=None, columns=None, min_points: int = 5,
                      select=()) -> list[StaticCurve]:
    """A static curve ``y(x)`` (e.g. current -> flow, current -> load pressure, current ->
    leakage, load pressure -> flow), one per segment; x need not be monotonic (a bench runs up
    and down). Only the points that the windows ``select`` (:class:`PointWindow`) let through:
    a current range that leaves out a clipped plateau, a pressure window, an outlier."""
    for q in (x, y):
        if q not in QUANTITIES:
            raise BenchDataError(f"unknown quantity {q!r} for a static curve; quantities are {', '.join(QUANTITIES)}")
    t = path if isinstance(path, BenchTable) else read_table(path, units=units, columns=columns)
    what = f"a static curve {x} -> {y}"
    t.require(x, what), t.require(y, what)
    out = []
    for lab, ix, plot in t.runs((x, y)):
        xc, yc = t.require(x, what, plot), t.require(y, what, plot)
        n_run = len(ix)
        ix = _selected(t, ix, plot, select)
        _enough_left(t, xc, ix, n_run, lab, min_points, "a static curve", select)
        xv = _finite(t, xc, ix)
        _enough(t, xc, ix, lab, min_points, "a static curve")
        out.append(StaticCurve(x, xv, y, _finite(t, yc, ix), lab, t.path, None if yc.resolution is None else yc.resolution[ix],
                               n_run - len(ix)))
    return out


def write_bench_csv(path, columns: Mapping[str, np.ndarray], *, comment: str = "", overwrite: bool = False) -> Path:
    """Write a bench-style CSV (headers with units in parentheses), as the example data."""
    from jaxsv.io import check_writable

    p = check_writable(path, overwrite)
    buf = _io.StringIO()
    if comment:
        for ln in comment.splitlines():
            buf.write(f"# {ln}\n")
    w = csv.writer(buf)
    w.writerow(list(columns))
    arrays = [np.asarray(v, dtype=float) for v in columns.values()]
    for row in zip(*arrays):
        w.writerow([f"{x:.9g}" for x in row])
    p.write_text(buf.getvalue())
    return p
