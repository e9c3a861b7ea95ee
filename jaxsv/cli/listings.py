"""``jaxsv faults`` and ``jaxsv params``: what a valve family offers."""

from __future__ import annotations

import numpy as np


def add_parser(sub) -> dict:
    f = sub.add_parser("faults", help="list the faults of a valve family with meaning, unit, range and FMEA data",
                       description="List the named faults that --fault accepts, with their unit, range and, where "
                       "the source lists them, their FMEA data (effect, criticality, failure rate per flight hour).")
    f.add_argument("--params", default="moog31", metavar="NAME|FILE", help="parameter set whose family's faults to list [moog31]")
    p = sub.add_parser("params", help="list built-in parameter sets, or show one with units and sources",
                       description="Without NAME: list the built-in parameter sets. With NAME or FILE: print every "
                       "parameter with its value, unit, physical range and source.")
    p.add_argument("name", nargs="?", metavar="NAME|FILE")
    return {"faults": run_faults, "params": run_params}


def run_faults(a) -> int:
    from .. import list_faults, load_params

    params = load_params(a.params)
    print(f"faults of the {params.family} family (--fault NAME=MAGNITUDE):")
    for fl in list_faults(params):
        lo, hi = fl.bounds
        unit = "(fraction)" if fl.unit == "1" else fl.unit
        print(f"  {fl.name:28s} [{lo:g}, {hi:g}] {unit:12s} {fl.description}")
        if fl.fmea is not None:
            e = fl.fmea
            share = "" if e.share == 1.0 else f", {e.share:g} of it to this fault"
            print(f"  {'':28s} FMEA ({e.source}, '{e.table_fault}'): {'; '.join(e.effect)}; {e.criticality}; "
                  f"{e.failure_rate_per_fh[0]:.2g} to {e.failure_rate_per_fh[1]:.2g} per flight hour{share}")
    return 0


def run_params(a) -> int:
    from .. import available_params, read_param_file
    from ..io import bench_unit, in_bench_unit
    from ..parameters import table

    if a.name is None:
        print("built-in parameter sets:")
        for n in available_params():
            print(f"  {n:16s} {read_param_file(n).meta.get('description', '')}")
        return 0
    pf = read_param_file(a.name)
    print(f"{pf.path}: {pf.meta.get('description', '')} (bench units; files and --bound take SI)")
    for item in table(pf.params):
        values = np.ravel(np.asarray(item.value, dtype=float))  # an array parameter (one per coil) lists each entry
        unit = bench_unit(item.unit, float(np.max(np.abs(values))))
        lo, hi = (in_bench_unit(v, item.unit, unit) for v in item.bounds)
        shown = " ".join(f"{in_bench_unit(float(v), item.unit, unit):.6g}" for v in values)
        print(f"  {item.name:28s} {shown:<12s} {unit:11s} [{lo:g}, {hi:g}]  {pf.sources.get(item.name, '')}")
    return 0
