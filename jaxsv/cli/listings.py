"""``jaxsv faults`` and ``jaxsv params``: what a valve family offers."""

from __future__ import annotations


def add_parser(sub) -> dict:
    f = sub.add_parser("faults", help="list the faults of a valve family with meaning, unit and range",
                       description="List the named faults that --fault accepts, with their unit and range.")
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
    return 0


def run_params(a) -> int:
    from .. import available_params, read_param_file
    from ..parameters import table

    if a.name is None:
        print("built-in parameter sets:")
        for n in available_params():
            print(f"  {n:16s} {read_param_file(n).meta.get('description', '')}")
        return 0
    pf = read_param_file(a.name)
    print(f"{pf.path}: {pf.meta.get('description', '')}")
    for item in table(pf.params):
        lo, hi = item.bounds
        print(f"  {item.name:28s} {float(item.value):<12.6g} {item.unit:11s} [{lo:g}, {hi:g}]  {pf.sources.get(item.name, '')}")
    return 0
