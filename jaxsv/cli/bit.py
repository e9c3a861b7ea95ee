"""``jaxsv bit``: a family's built-in test (the direct-drive valve's of seed 003 sec. 4.1)."""

from __future__ import annotations

import json

import numpy as np

from .common import Failed, InputError, add_params_and_faults, finite_float, load_faulted, step

_DESCRIPTION = """\
Run the valve family's on-ground built-in test on a parameter set with faults and at a
temperature: for the direct-drive valve (seed 003 sec. 4.1), each coil alone at the test
current i_BIT = i_max from rest, its static spool position against the healthy valve's at the
parameter set's (nominal) temperature; a coil fails where the difference exceeds 0.1 x_max.
Prints per coil the position, the margin (difference minus threshold: positive = detected) and
the peak current in its shorted section during the test."""

_EPILOG = """\
examples:
  jaxsv bit --params ddv
  jaxsv bit --params ddv --fault partial_short_1=20%            # passes: a dormant failure
  jaxsv bit --params ddv --fault partial_short_1=50% --temperature-C 90 --json"""


def add_parser(sub) -> dict:
    import argparse

    b = sub.add_parser("bit", help="built-in test of a valve with faults (direct-drive valve: per-coil test)",
                       description=_DESCRIPTION, epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_params_and_faults(b)
    b.set_defaults(params="ddv")
    b.add_argument("--temperature-C", type=finite_float, default=None, metavar="T",
                   help="temperature of the valve during the test [the parameter set's, which is also the nominal one]")
    b.add_argument("--json", action="store_true", help="print the verdict as JSON")
    return {"bit": run_bit}


def run_bit(a) -> int:
    from .. import load_params
    from ..family import families, get_family

    nominal = load_params(a.params)
    fam = get_family(nominal)
    if fam.built_in_test is None:
        raise InputError(f"the {fam.name} family has no built-in test (families with one: "
                         f"{[n for n, f in families().items() if f.built_in_test is not None]})")
    params = load_faulted(a)
    with step("simulating the four coil tests (compiling takes about 40 s the first time)"):
        r = fam.built_in_test(params, nominal)
    if not bool(r.ok):
        raise Failed("a built-in test simulation failed (solver error); the verdict would be meaningless")
    rows = [{"coil": j + 1, "x_bit_mm": 1e3 * float(r.x_bit[j]), "x_nominal_mm": 1e3 * float(r.x_nominal[j]),
             "threshold_mm": 1e3 * float(r.threshold[j]), "margin_mm": 1e3 * float(r.margin[j]),
             "detected": bool(r.detected[j]), "i_short_peak_mA": 1e3 * float(r.i_short_peak[j])}
            for j in range(np.asarray(r.x_bit).shape[-1])]
    temperature = float(getattr(params, fam.power_circuit().supply).temperature) - 273.15
    if a.json:
        print(json.dumps({"params": a.params, "faults": a.fault, "temperature_C": temperature, "coils": rows}, indent=2))
        return 0
    faults = ", ".join(a.fault) if a.fault else "none"
    print(f"built-in test of {a.params} (faults: {faults}) at {temperature:.4g} C, nominal x = "
          f"{rows[0]['x_nominal_mm']:.4f} mm, threshold {rows[0]['threshold_mm']:.4f} mm")
    print(f"  {'coil':>4}  {'x_bit [mm]':>10}  {'margin [mm]':>11}  {'verdict':12}  {'shorted-section peak [mA]':>25}")
    for row in rows:
        verdict = "FAILED" if row["detected"] else "passed"
        print(f"  {row['coil']:>4}  {row['x_bit_mm']:>10.4f}  {row['margin_mm']:>+11.4f}  {verdict:12}  {row['i_short_peak_mA']:>25.1f}")
    return 0

