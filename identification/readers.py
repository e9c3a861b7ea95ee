"""Readers for test-bench exports: time histories, frequency responses and static curves.

Bench files come as they come, and these readers take them so:

* comma, tab or semicolon separated (a semicolon file may use decimal commas);
* units in the header in parentheses or brackets (``current (mA)``, ``flow [L/min]``), after an
  underscore (jaxsv's own ``current_mA``) or after a space (``P_A psi``); imperial units (psi,
  GPM, in, in^3/s) and SI prefixes are converted to SI;
* values with SI-prefix suffixes (``25.1m``, ``3k``);
* comment lines (``#`` or ``%``) before the header, extra and unused columns, blank trailing
  cells;
* several sweeps or runs in one file: separated by blank lines, by a repeated header, or
  labelled by a ``sweep``/``run``/``amplitude`` column.

Each column's *quantity* (time, current, voltage, spool or ram position, a pressure, a flow,
frequency, magnitude, phase, coherence, amplitude...) is recognised from its name, and can be
named by option where the header does not say (``columns={"current": "Ch1"}``). A header's unit
can be overridden (``units={"Ch1": "mA"}``). Everything is checked, and errors say file, row
and column: a missing column, a cell that is not a number, NaN, a time that does not increase,
too few points, an unknown unit or a unit of the wrong quantity.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import math
import os
import re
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
    "QUANTITIES",
]


class BenchDataError(ValueError):
    """A bench file that cannot be read as asked; the message names file, row and column."""


# quantity -> (SI unit, name patterns). The first matching quantity wins, in this order.
QUANTITIES: dict[str, tuple[str, tuple[str, ...]]] = {
    "sweep": ("1", (r"^(sweep|run|test|segment|block)(_?(no|id|nr|number|index))?$",)),
    "time": ("s", (r"^(t|time|zeit|timestamp)$",)),
    "frequency": ("Hz", (r"^(f|freq|frequency)$",)),
    "magnitude": ("dB", (r"^(mag|magnitude|gain|amp(litude)?_?ratio|amplitude ratio|ampl? ?ratio|\|h\|)$",)),
    "phase": ("rad", (r"^(ph|phase|phi)$",)),
    "coherence": ("1", (r"^(coh|coherence|gamma2?)$",)),
    "amplitude": ("1", (r"^(input[ _]?)?(amp|amplitude)$", r"^(input|excitation|drive)[ _]?level$")),
    "current": ("A", (r"^(i|current|coil[ _]?current|cmd[ _]?current|command[ _]?current|input[ _]?current|di)$",)),
    "voltage": ("V", (r"^(u|e_?g|voltage|coil[ _]?voltage|v_?ref|reference|command|cmd|input[ _]?voltage)$",)),
    "spool_position": ("m", (r"^(x_?v|x_?s|spool|spool[ _]?position|spool[ _]?pos|spool[ _]?displacement)$",)),
    "ram_position": ("m", (r"^(x_?p|x_?a|x|ram|ram[ _]?position|actuator[ _]?position|piston[ _]?position|position|rod[ _]?position)$",)),
    "lvdt_voltage": ("V", (r"^(e_?p|lvdt|lvdt[ _]?voltage|feedback[ _]?voltage)$",)),
    "pressure_A": ("Pa", (r"^(p_?a|pa|pressure[ _]?a|port[ _]?a[ _]?pressure)$",)),
    "pressure_B": ("Pa", (r"^(p_?b|pb|pressure[ _]?b|port[ _]?b[ _]?pressure)$",)),
    "load_pressure": ("Pa", (r"^(p_?l|pl|delta[ _]?p|dp|load[ _]?pressure|p_?a ?- ?p_?b)$",)),
    "supply_pressure": ("Pa", (r"^(p_?s|ps|supply[ _]?pressure|supply)$",)),
    "pressure_1": ("Pa", (r"^p_?1$",)),
    "pressure_2": ("Pa", (r"^p_?2$",)),
    "leakage": ("m^3/s", (r"^(leak|leakage|internal[ _]?leakage|q_?leak|q_?supply|supply[ _]?flow|q_?s)$",)),
    "flow": ("m^3/s", (r"^(q|q_?l|flow|load[ _]?flow|q_?a|no[ _-]?load[ _]?flow|control[ _]?flow)$",)),
    "temperature": ("K", (r"^(t_?oil|temp|temperature|oil[ _]?temperature)$",)),
}

_PREFIX = {"p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "k": 1e3, "K": 1e3, "M": 1e6, "G": 1e9}
_NUMBER = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([pnuµμmkKMG]?)$")
_MISSING = {"", "-", "--", "n/a", "na", "nan", "null", "none", "#n/a", "inf", "-inf", "+inf", "infinity"}


@dataclasses.dataclass
class BenchColumn:
    """One column: its header, recognised quantity, the unit it was given in, its SI unit, and
    its values in SI (``nan`` where a cell was blank)."""

    header: str
    name: str
    quantity: str | None
    unit: str
    si_unit: str
    values: np.ndarray

    def summary(self) -> dict:
        v = self.values[np.isfinite(self.values)]
        return {"header": self.header, "quantity": self.quantity, "unit": self.unit, "si_unit": self.si_unit,
                "min": float(v.min()) if v.size else None, "max": float(v.max()) if v.size else None}


@dataclasses.dataclass
class BenchTable:
    """A parsed bench file: delimiter, columns by header, the quantity each carries, file rows
    of every data line, and the segments (sweeps/runs) as lists of data-line indices."""

    path: str
    delimiter: str
    decimal_comma: bool
    columns: dict  # header -> BenchColumn
    rows: np.ndarray  # 1-based file line of each data row
    segments: list  # list of index arrays into the data rows
    segment_labels: list

    def by_quantity(self, quantity: str) -> BenchColumn | None:
        hits = [c for c in self.columns.values() if c.quantity == quantity]
        return hits[0] if hits else None

    def require(self, quantity: str, what: str) -> BenchColumn:
        col = self.by_quantity(quantity)
        if col is None:
            found = {c.header: c.quantity for c in self.columns.values()}
            raise BenchDataError(
                f"{self.path}: no {quantity.replace('_', ' ')} column for {what}; columns are {found}. Name it with "
                f"--column {quantity}=HEADER (columns={{'{quantity}': 'HEADER'}})"
            )
        return col

    def describe(self) -> dict:
        """What ``jaxsv inspect`` shows: delimiter, columns with quantity, units and SI range,
        rows and segments."""
        return {
            "file": self.path,
            "delimiter": {",": "comma", "\t": "tab", ";": "semicolon"}.get(self.delimiter, repr(self.delimiter)),
            "decimal_comma": self.decimal_comma,
            "data_rows": int(self.rows.size),
            "segments": [{"label": lab, "rows": int(len(ix)), "first_row": int(self.rows[ix[0]]), "last_row": int(self.rows[ix[-1]])}
                         for lab, ix in zip(self.segment_labels, self.segments)],
            "columns": [c.summary() for c in self.columns.values()],
        }


def _sniff(lines: list[str]) -> str:
    counts = {d: [ln.count(d) for ln in lines[:20] if ln.strip()] for d in (",", "\t", ";")}
    best, score = ",", -1.0
    for d, c in counts.items():
        if not c or min(c) == 0:
            continue
        consistent = sum(1 for x in c if x == c[0]) / len(c)
        s = consistent * 10 + min(c)
        if d == "\t":
            s += 0.5
        if d == ";":
            s += 0.3  # ";" beats "," when both are consistent: European files use "," as decimal mark
        if s > score:
            best, score = d, s
    return best


def _split_header(cell: str) -> tuple[str, str | None]:
    """``"current (mA)" -> ("current", "mA")``; ``"x_v_mm" -> ("x_v", "mm")``; ``"P_A psi"``."""
    c = cell.strip().strip('"').strip()
    m = re.match(r"^(.*?)\s*[\(\[\{]\s*(.*?)\s*[\)\]\}]\s*$", c)
    if m:
        return m.group(1).strip(), m.group(2).strip()
    if " " in c:
        head, tail = c.rsplit(" ", 1)
        if U.is_known(tail) and tail not in ("", "-"):
            return head.strip(), tail
    name, unit = U.split_header(c)
    if unit != "1":
        return name, unit
    return c, None


def _quantity(name: str) -> str | None:
    key = name.strip().lower().replace("-", "_")
    key = re.sub(r"\s+", " ", key)
    for q, (_, patterns) in QUANTITIES.items():
        if any(re.match(p, key) for p in patterns):
            return q
    return None


def _parse_cell(cell: str, decimal_comma: bool) -> float:
    """A number with an optional SI-prefix suffix; blank and NaN-like cells give nan (an error
    later only if the column is used)."""
    s = cell.strip().strip('"').strip()
    if s.lower() in _MISSING:
        return math.nan
    if decimal_comma:
        s = s.replace(",", ".")
    m = _NUMBER.match(s.replace(" ", ""))
    if not m:
        raise ValueError(s)
    return float(m.group(1)) * (_PREFIX[m.group(2)] if m.group(2) else 1.0)


def read_table(path, *, units: Mapping[str, str] | None = None, columns: Mapping[str, str] | None = None) -> BenchTable:
    """Read a bench export into SI columns (see the module docstring).

    Args:
        path: the file.
        units: header (or its name part) -> unit, overriding or supplying the header's unit.
        columns: quantity -> header, naming columns whose headers do not say what they are.
    """
    path = os.fspath(path)
    units, columns = dict(units or {}), dict(columns or {})
    try:
        text = Path(path).read_text(encoding="utf-8-sig", errors="replace")
    except OSError as e:
        raise BenchDataError(f"{path}: cannot read ({e.strerror})") from None
    raw_lines = text.splitlines()
    numbered = [(i + 1, ln) for i, ln in enumerate(raw_lines)]
    body = [(n, ln) for n, ln in numbered if not ln.lstrip().startswith(("#", "%", "//"))]
    nonblank = [(n, ln) for n, ln in body if ln.strip()]
    if not nonblank:
        raise BenchDataError(f"{path}: the file has no header and no data")
    delim = _sniff([ln for _, ln in nonblank])
    header_line, header_text = nonblank[0]
    header_cells = next(csv.reader([header_text], delimiter=delim))
    while header_cells and not header_cells[-1].strip():
        header_cells.pop()
    if len(header_cells) < 2:
        raise BenchDataError(f"{path}: row {header_line}: expected a header with at least two columns separated by comma, tab or semicolon")
    dup = {h for h in header_cells if header_cells.count(h) > 1}
    if dup:
        raise BenchDataError(f"{path}: row {header_line}: duplicate column header(s) {sorted(dup)}")
    data_lines = [(n, ln) for n, ln in body if n > header_line]
    decimal_comma = delim == ";" and any(re.search(r"\d,\d", ln) for _, ln in data_lines[:50])

    # columns: name, unit, quantity
    unknown_cols = [h for h in columns.values() if h not in header_cells]
    if unknown_cols:
        raise BenchDataError(f"{path}: no column(s) {unknown_cols} to map; columns are {header_cells}")
    unknown_q = [q for q in columns if q not in QUANTITIES]
    if unknown_q:
        raise BenchDataError(f"unknown quantity {unknown_q} in the column mapping; quantities are {sorted(QUANTITIES)}")
    mapped = {h: q for q, h in columns.items()}
    meta = []
    for h in header_cells:
        name, unit = _split_header(h)
        unit = units.get(h, units.get(name, unit))
        q = mapped.get(h) or _quantity(name)
        if q is not None and q in [m[2] for m in meta] and h not in mapped:
            q = None  # a second column of the same quantity is kept as an extra column
        if unit is None:
            unit = "1" if q in (None, "sweep", "coherence", "amplitude") else None
        if unit is None:
            si = QUANTITIES[q][0]
            raise BenchDataError(f"{path}: column {h!r} ({q.replace('_', ' ')}) has no unit; write it in the header, e.g. "
                                 f"'{name} ({ {'s': 's', 'A': 'mA', 'V': 'V', 'm': 'mm', 'Pa': 'bar', 'm^3/s': 'L/min', 'Hz': 'Hz', 'dB': 'dB', 'rad': 'deg', 'K': 'degC'}.get(si, si)})', "
                                 f"or give --unit {h}=UNIT")
        if not U.is_known(unit):
            raise BenchDataError(f"{path}: column {h!r}: unknown unit {unit!r}; override it with --unit {h}=UNIT")
        si = U.si_unit(unit)
        if q is not None:
            want = QUANTITIES[q][0]
            ok = (si == U.si_unit(want)) or (q == "magnitude" and (si == "dB" or unit in ("1", "-", ""))) or \
                 (q == "magnitude" and "/" in si) or (q == "amplitude")
            if not ok:
                raise BenchDataError(f"{path}: column {h!r} has unit {unit!r} ({si}), which is not a unit of "
                                     f"{q.replace('_', ' ')} ({want}); fix the header or give --unit {h}=UNIT")
        meta.append((h, name, q, unit, si))

    # data rows and segments
    rows, values, seg_of_row = [], [], []
    seg = 0
    started = False
    for n, ln in data_lines:
        if not ln.strip():
            if started:
                seg += 1
                started = False
            continue
        cells = next(csv.reader([ln], delimiter=delim))
        if [c.strip() for c in cells[: len(header_cells)]] == [c.strip() for c in header_cells]:
            if started:
                seg += 1
                started = False
            continue  # a repeated header starts a new block
        while len(cells) < len(header_cells):
            cells.append("")
        if len(cells) > len(header_cells) and any(c.strip() for c in cells[len(header_cells):]):
            raise BenchDataError(f"{path}: row {n}: {len(cells)} cells for {len(header_cells)} columns")
        row = []
        for (h, _, q, _, _), cell in zip(meta, cells):
            try:
                v = _parse_cell(cell, decimal_comma)
            except ValueError:
                if q is None:  # an extra column jaxsv does not use may hold text
                    v = math.nan
                else:
                    raise BenchDataError(f"{path}: row {n}, column {h!r}: {cell.strip()!r} is not a number") from None
            row.append(v)
        rows.append(n)
        values.append(row)
        seg_of_row.append(seg)
        started = True
    if not rows:
        raise BenchDataError(f"{path}: no data rows after the header (row {header_line})")
    arr = np.array(values, dtype=float)
    cols = {}
    for k, (h, name, q, unit, si) in enumerate(meta):
        v = arr[:, k]
        if q == "magnitude" and si == "dB" or q == "sweep" or q == "coherence" or (q == "amplitude" and si == "1"):
            conv = v
        else:
            conv = U.to_si(v, unit)
        cols[h] = BenchColumn(h, name, q, unit, "dB" if q == "magnitude" and si == "dB" else si, conv)
    seg_of_row = np.array(seg_of_row)
    sweep_col = next((c for c in cols.values() if c.quantity == "sweep"), None)
    labels_src = None
    if sweep_col is not None:
        labels_src = sweep_col.values
    elif (amp := next((c for c in cols.values() if c.quantity == "amplitude"), None)) is not None and np.unique(amp.values[np.isfinite(amp.values)]).size > 1:
        labels_src = amp.values
    if labels_src is not None:
        seg_of_row = seg_of_row * 10_000 + np.unique(np.nan_to_num(labels_src, nan=-1.0), return_inverse=True)[1]
    segments, labels = [], []
    for s_id in dict.fromkeys(seg_of_row.tolist()):
        ix = np.flatnonzero(seg_of_row == s_id)
        segments.append(ix)
        labels.append(f"{len(segments)}" if labels_src is None else f"{labels_src[ix[0]]:g}")
    return BenchTable(path, delim, decimal_comma, cols, np.array(rows), segments, labels)


def _check_series(table: BenchTable, col: BenchColumn, ix, *, strictly_increasing: bool, min_points: int, what: str):
    v = col.values[ix]
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise BenchDataError(f"{table.path}: row {table.rows[ix[bad[0]]]}, column {col.header!r}: missing or NaN value")
    if len(ix) < min_points:
        raise BenchDataError(f"{table.path}: segment starting at row {table.rows[ix[0]]} has {len(ix)} points; {what} needs at least {min_points}")
    if strictly_increasing:
        back = np.flatnonzero(np.diff(v) <= 0)
        if back.size:
            r = table.rows[ix[back[0] + 1]]
            raise BenchDataError(f"{table.path}: row {r}, column {col.header!r}: {col.name} does not increase "
                                 f"({v[back[0] + 1]:g} {col.si_unit} after {v[back[0]]:g}); sort the file or split the runs with a blank line")


def _finite(table, col, ix):
    v = col.values[ix]
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise BenchDataError(f"{table.path}: row {table.rows[ix[bad[0]]]}, column {col.header!r}: missing or NaN value")
    return v


@dataclasses.dataclass
class TimeHistory:
    """One run of a time-domain test, SI: ``time`` [s], ``signals`` quantity -> values."""

    time: np.ndarray
    signals: dict
    label: str
    source: str


@dataclasses.dataclass
class FrequencyResponseData:
    """One measured frequency response: frequency [Hz], magnitude as a ratio (in SI units of
    output/input when the header gives such a unit, e.g. ``mm/mA``; ``relative`` when it is
    given in dB or without unit, i.e. in the bench's own reference), phase [rad], optional
    coherence and input amplitude (SI when its header has a unit)."""

    freq_Hz: np.ndarray
    magnitude: np.ndarray
    phase: np.ndarray
    coherence: np.ndarray | None
    amplitude: float | None
    relative: bool
    label: str
    source: str

    @property
    def complex(self):
        return self.magnitude * np.exp(1j * self.phase)


@dataclasses.dataclass
class StaticCurve:
    """A static characteristic: ``x`` against ``y`` (SI), e.g. current -> flow."""

    x_quantity: str
    x: np.ndarray
    y_quantity: str
    y: np.ndarray
    label: str
    source: str


def read_time_history(path, *, units=None, columns=None, min_points: int = 10) -> list[TimeHistory]:
    """Time histories (one per segment); needs a time column and at least one other signal."""
    t = read_table(path, units=units, columns=columns)
    tc = t.require("time", "a time history")
    others = [c for c in t.columns.values() if c.quantity not in (None, "time", "sweep")]
    if not others:
        raise BenchDataError(f"{t.path}: no signal besides time is recognised; name columns with --column QUANTITY=HEADER")
    out = []
    for lab, ix in zip(t.segment_labels, t.segments):
        _check_series(t, tc, ix, strictly_increasing=True, min_points=min_points, what="a time history")
        out.append(TimeHistory(tc.values[ix], {c.quantity: _finite(t, c, ix) for c in others}, lab, t.path))
    return out


def read_frequency_response(path, *, units=None, columns=None, min_points: int = 3) -> list[FrequencyResponseData]:
    """Frequency responses (one per sweep); magnitude in dB or as a ratio, phase in deg/rad."""
    t = read_table(path, units=units, columns=columns)
    fc = t.require("frequency", "a frequency response")
    mc = t.require("magnitude", "a frequency response")
    pc = t.require("phase", "a frequency response")
    cc, ac = t.by_quantity("coherence"), t.by_quantity("amplitude")
    out = []
    for lab, ix in zip(t.segment_labels, t.segments):
        _check_series(t, fc, ix, strictly_increasing=True, min_points=min_points, what="a frequency response")
        mag = _finite(t, mc, ix)
        relative = mc.si_unit in ("dB", "1")
        ratio = 10 ** (mag / 20.0) if mc.si_unit == "dB" else mag
        if np.any(ratio <= 0):
            r = t.rows[ix[np.flatnonzero(ratio <= 0)[0]]]
            raise BenchDataError(f"{t.path}: row {r}, column {mc.header!r}: a magnitude ratio must be > 0")
        coh = _finite(t, cc, ix) if cc is not None else None
        amp = float(np.median(_finite(t, ac, ix))) if ac is not None else None
        out.append(FrequencyResponseData(fc.values[ix], ratio, _finite(t, pc, ix), coh, amp, relative, lab, t.path))
    return out


def read_static_curve(path, *, x: str = "current", y: str = "flow", units=None, columns=None, min_points: int = 5) -> list[StaticCurve]:
    """A static curve ``y(x)`` (e.g. current -> flow, current -> load pressure, load pressure ->
    flow), one per segment; x need not be monotonic (a bench runs up and down)."""
    t = read_table(path, units=units, columns=columns)
    xc, yc = t.require(x, f"a {y} curve"), t.require(y, f"a {y} curve")
    out = []
    for lab, ix in zip(t.segment_labels, t.segments):
        _check_series(t, xc, ix, strictly_increasing=False, min_points=min_points, what="a static curve")
        out.append(StaticCurve(x, xc.values[ix], y, _finite(t, yc, ix), lab, t.path))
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
