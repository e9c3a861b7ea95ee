"""``jaxsv inspect``: how a bench file reads."""

from __future__ import annotations

import argparse
import json

from jaxsv.cli.common import InputError


def pairs(items, what, *, last: bool = False):
    """``["Ch1=mA", ...]`` -> ``{"Ch1": "mA"}``; with ``last`` split at the last "=" (a header
    may hold one, a unit never does)."""
    out = {}
    for text in items:
        k, eq, v = text.rpartition("=") if last else text.partition("=")
        if not eq or not k.strip() or not v.strip():
            raise InputError(f"--{what} {text!r}: write {'COLUMN=UNIT' if what == 'unit' else 'QUANTITY=COLUMN'}")
        if k.strip() in out:
            raise InputError(f"--{what} {k.strip()!r} is given twice")
        out[k.strip()] = v.strip()
    return out


def add_parser(sub) -> dict:
    i = sub.add_parser(
        "inspect", help="show how a bench CSV is read: delimiter, columns, quantities, units, SI ranges, sweeps",
        description="Read a test-bench export the way 'jaxsv fit' will and show what was understood: the delimiter, "
        "each column's quantity, the unit it was given in and its SI unit, the number of data rows, the sweeps or "
        "runs found, and each column's range in SI. Check this before fitting; fix a wrong header unit with --unit.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  jaxsv inspect bench/sweeps.csv\n  jaxsv inspect run.csv --unit 'Ch1=mA' --column current=Ch1 --json",
    )
    i.add_argument("file", help="the bench file (CSV: comma, tab or semicolon separated)")
    i.add_argument("--unit", action="append", default=[], metavar="COLUMN=UNIT", help="override or supply a column's unit (repeatable)")
    i.add_argument("--column", action="append", default=[], metavar="QUANTITY=COLUMN",
                   help="say which column holds a quantity (time, current, voltage, spool_position, ram_position, "
                        "frequency, magnitude, phase, flow, load_pressure, ...; repeatable)")
    i.add_argument("--json", action="store_true", help="print JSON instead of a table")
    return {"inspect": run_inspect}


def run_inspect(a) -> int:
    from ..readers import BenchDataError, read_table

    try:
        t = read_table(a.file, units=pairs(a.unit, "unit", last=True), columns=pairs(a.column, "column"))
    except BenchDataError as e:
        from .fit import bench_error

        raise bench_error(e) from None
    d = t.describe()
    if a.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"{d['file']}: {d['delimiter']}-separated" + (", decimal commas" if d["decimal_comma"] else "")
          + f", header at row {d['header_row']}" + (f", units at row {d['units_row']}" if d["units_row"] else "")
          + f", {d['data_rows']} data rows")
    wq = max([16] + [len(c["quantity"] or "") for c in d["columns"]])  # valve_pressure_drop: 19
    print(f"  {'#':>3s} {'column':26s} {'quantity':{wq}s} {'unit':10s} {'SI':8s} {'min (SI)':>14s} {'max (SI)':>14s}")
    for c in d["columns"]:
        lo = "-" if c["min"] is None else f"{c['min']:.6g}"
        hi = "-" if c["max"] is None else f"{c['max']:.6g}"
        line = (f"  {c['column']:3d} {c['header'][:26]:26s} {c['quantity'] or '(not used)':{wq}s} {c['unit'][:10]:10s} "
                f"{c['si_unit']:8s} {lo:>14s} {hi:>14s}")
        print(line + (f"  {c['note']}" if c["note"] else ""))
    segs = d["segments"]
    if d["plots"]:
        print(f"  LabVIEW plots {', '.join(map(str, d['plots']))}: paired columns, one run each")
    else:
        print(f"  {len(segs)} segment(s): " + "; ".join(f"{s['label']}: rows {s['first_row']}-{s['last_row']} ({s['rows']})" for s in segs))
    print("  reads as: " + (", ".join(f"{u} ({d['runs'][u]})" for u in d["reads_as"])
                            or ("nothing (see below)" if d["cannot_read_as"] else "nothing yet (name columns with --column QUANTITY=COLUMN)")))
    for use, why in d["cannot_read_as"].items():
        print(f"  cannot be read as {use}: {why}")
    return 0
