"""``jaxsv faults`` and ``jaxsv params``: what a valve family offers."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .common import InputError, positive_quantity, say


def add_parser(sub) -> dict:
    f = sub.add_parser("faults", help="list the faults of a valve family with meaning, unit, range and FMEA data",
                       description="List the named faults that --fault accepts, with their unit, range and, where "
                       "the source lists them, their FMEA data (effect, criticality, failure rate per flight hour).")
    f.add_argument("--params", default="moog31", metavar="NAME|FILE", help="parameter set whose family's faults to list [moog31]")
    p = sub.add_parser("params", help="list built-in parameter sets, show one with units and sources, or size a new one",
                       description="Without NAME: list the built-in parameter sets. With NAME or FILE: print every "
                       "parameter with its value, unit, physical range and source. 'params new NAME --from BASE ...': "
                       "write NAME.toml, BASE scaled to a catalogue's figures (see below).",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_NEW_EPILOG)
    p.add_argument("name", nargs="?", metavar="NAME|FILE|new")
    p.add_argument("new_name", nargs="?", metavar="NEW", help="params new: the new set's name, or the .toml file to write")
    g = p.add_argument_group("params new: the catalogue's figures (each number with its unit)")
    g.add_argument("--from", dest="base", metavar="NAME|FILE", help="the base set to scale (two-stage family)")
    g.add_argument("--rated-current", metavar="I", help="rated current, e.g. 25mA, 0.04A")
    g.add_argument("--rated-flow", metavar="Q@DP", help="rated flow at a valve pressure drop (both metering edges), "
                   "e.g. 2.5gpm@1000psi, 10L/min@70bar (gpm: US gallons)")
    g.add_argument("--supply-pressure", metavar="P", help="supply pressure, e.g. 3000psi, 210bar, 21MPa [the base's]")
    g.add_argument("--bandwidth-90deg", metavar="F", help="-90 deg phase frequency of spool position per current, "
                   "e.g. 150Hz (sized by the feedback spring) [the scaled set's own]")
    g.add_argument("--overwrite", action="store_true", help="replace an existing NEW file")
    return {"faults": run_faults, "params": run_params}


_NEW_EPILOG = """\
params new: a valve from its catalogue (jaxsv.params.catalogue.size_valve):
  coil         Nc x rated current kept (the armature torque at rated current is the base's);
               the same winding window: R_c and L_c scale with Nc^2, so the rated power
               i^2 R_c and the electrical corner R_c / (2 L_c) stay the base's
  bandwidth    the feedback spring K_f (Merritt: omega_b prop. to K_f; pilot and spool kept),
               secant steps on jaxsv's linearisation at the null; the spool travel scales
               with the rated opening K_t i / ((r+b) K_f)
  port width   for the rated flow at the stated valve drop (Merritt's orifice equation),
               refined on jaxsv's steady flow curve
  Every changed value's source says it was sized, from which figure, by which rule; the
  figures reached are printed, and 'jaxsv datasheet --params NEW.toml' reproduces them
  (for a drop other than 1000 psi: --rated-drop).

examples:
  jaxsv params
  jaxsv params moog31
  jaxsv params new valve25 --from moog31 --rated-current 25mA --rated-flow 2.5gpm@1000psi \\
      --supply-pressure 3000psi --bandwidth-90deg 150Hz"""

_NEW_OPTIONS = {"--from": "base", "--rated-current": "rated_current", "--rated-flow": "rated_flow",
                "--supply-pressure": "supply_pressure", "--bandwidth-90deg": "bandwidth_90deg"}
"""The options of ``params new``: flag -> destination."""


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

    if a.name == "new":
        if a.new_name is None:
            raise InputError("params new: give the new set's NAME, e.g. jaxsv params new valve25 --from moog31 ... "
                             "(a parameter file called 'new': write ./new)")
        return run_params_new(a)
    given = [flag for flag, dest in _NEW_OPTIONS.items() if getattr(a, dest) is not None]
    if given or a.new_name is not None:
        raise InputError(f"{', '.join(given) or 'a second NAME ' + repr(a.new_name)}: only with 'jaxsv params new NAME --from BASE ...'")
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


def _catalogue_figures(a):
    from ..params.catalogue import CatalogueFigures

    missing = [flag for flag in ("--from", "--rated-current", "--rated-flow") if getattr(a, _NEW_OPTIONS[flag]) is None]
    if missing:
        raise InputError(f"params new: give {', '.join(missing)} (e.g. --from moog31 --rated-current 25mA --rated-flow 2.5gpm@1000psi)")
    flow, at, drop = a.rated_flow.partition("@")
    if not at or not drop.strip():
        raise InputError(f"--rated-flow {a.rated_flow!r}: write FLOW@DROP, e.g. 2.5gpm@1000psi (the valve pressure drop "
                         "the catalogue's rated flow is stated at)")
    return CatalogueFigures(
        rated_current=positive_quantity(a.rated_current, "--rated-current", "A", "25mA"),
        rated_flow=positive_quantity(flow, "--rated-flow", "m^3/s", "2.5gpm@1000psi"),
        rated_drop=positive_quantity(drop, "--rated-flow (drop after @)", "Pa", "2.5gpm@1000psi"),
        supply_pressure=None if a.supply_pressure is None else positive_quantity(a.supply_pressure, "--supply-pressure", "Pa", "3000psi"),
        bandwidth_90deg=None if a.bandwidth_90deg is None else positive_quantity(a.bandwidth_90deg, "--bandwidth-90deg", "Hz", "150Hz"),
    )


def run_params_new(a) -> int:
    """``jaxsv params new NAME --from BASE ...``: write BASE scaled to a catalogue's figures."""
    from ..io import check_writable
    from ..params import read_param_file, save_params
    from ..params.catalogue import size_valve

    figures = _catalogue_figures(a)
    path = Path(a.new_name if a.new_name.endswith(".toml") else a.new_name + ".toml")
    if not path.stem:
        raise InputError(f"params new {a.new_name!r}: give a name")
    check_writable(path, a.overwrite)
    base = read_param_file(a.base)
    sized = size_valve(base, figures, name=path.stem, progress=lambda text: say(f"{path.stem} from {base.params.name}: {text}"))
    description = (f"{path.stem}: {base.params.name} sized by jaxsv params new to {a.rated_current}, {a.rated_flow}"
                   + (f", supply {a.supply_pressure}" if a.supply_pressure else "")
                   + (f", 90-deg bandwidth {a.bandwidth_90deg}" if a.bandwidth_90deg else ""))
    save_params(sized.params, path, sources=sized.sources, description=description, overwrite=True)
    read_param_file(path)  # the file reads back (its values in range, every section there)
    got = sized.achieved
    print(f"wrote {path}: {base.params.name} scaled in {sized.steps} steps; changed {', '.join(sized.changed)}")
    print(f"  rated flow       {got['rated_flow_L_min']:.5g} L/min at {a.rated_flow.partition('@')[2]} "
          f"(asked {figures.rated_flow * 6e4:.5g} L/min)")
    asked = f" (asked {figures.bandwidth_90deg:.5g} Hz)" if figures.bandwidth_90deg else " (not sized)"
    print(f"  90-deg bandwidth {got['bandwidth_90deg_Hz']:.5g} Hz{asked}")
    print(f"  rated opening    {got['rated_opening_mm']:.4g} mm; coil {float(sized.params.torque_motor.Rc):.4g} ohm, "
          f"{float(sized.params.torque_motor.Nc):.5g} turns, {got['rated_voltage_V']:.3g} V at rated current")
    return 0
