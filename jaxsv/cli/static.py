"""``jaxsv static`` (static characteristic curves as CSV and PNG) and ``jaxsv datasheet``
(the catalogue figures of a parameter set)."""

from __future__ import annotations

import argparse
import json

from .common import (
    InputError,
    add_conditions,
    add_params_and_faults,
    at_least,
    check_outputs,
    load_faulted,
    positive_float,
    positive_quantity,
    step,
    supply_pressure_Pa,
)

NULL_CLUSTER = 5.0
"""Blocked-port curves (pressure, leakage) place their currents at null + span sinh(c u)/sinh(c)
for evenly spaced u in [-1, 1]: c / sinh(c) = 1/15 of the even spacing at the null with c = 5,
where the pressure gain and the leakage peak (about 0.2 mA wide) live."""

_CURVES = {
    "flow": "no-load flow Q_L against current (ports shorted, P_L = 0)",
    "pressure": "blocked-port load pressure P_L = P_A - P_B against current",
    "leakage": "internal leakage at blocked ports against current: total, pilot stage, power stage",
    "family": "load flow Q_L against load pressure P_L for several currents",
}

_STATIC_EPILOG = """\
curves (--curve):
  flow      no-load flow Q_L against coil current (ports shorted through a flow meter, P_L = 0)
  pressure  load pressure P_L = P_A - P_B against current, control ports blocked
  leakage   total internal leakage (supply flow) at blocked ports against current, with its
            pilot-stage (Q_pilot) and power-stage (Q_spool_supply) parts
  family    load flow Q_L against load pressure for several currents (--currents-mA)

methods (--method):
  steady        one steady state per current (Newton, continued from the null)
  quasi-static  a slow triangular current cycle simulated as a bench records it (up and down
                branches; spool friction, e.g. --fault slide_binding=2, opens a hysteresis loop);
                columns time_s, current_mA, current_compensated_mA (shifted by the valve's lag),
                branch (0 loading, -1 down, +1 up), then the outputs

examples:
  jaxsv static --params moog31 --curve flow --output flow.csv --plot flow.png
  jaxsv static --curve flow --method quasi-static --fault slide_binding=2 --output hyst.csv
  jaxsv static --curve pressure --max-current-mA 0.4 --output pressure.csv
  jaxsv static --curve family --currents-mA 2,4,8 --output family.csv"""

_DATASHEET_EPILOG = """\
figures (SAE ARP 490 definitions; see jaxsv.analysis.static):
  rated flow is the no-load flow at rated current with 1000 psi valve drop (supply set to
  return + 1000 psi for it alone); every other figure is at the supply pressure and
  temperature of the parameter set, or of --supply-pressure-MPa (-psi) / --temperature-C. The
  bandwidths are those of the spool position per drive input, linearised at the null with
  Coulomb friction (slide binding) left out; friction shows in hysteresis and threshold.
  A failed computation (no null within rated current, a broken feedback spring) exits with
  status 1.

examples:
  jaxsv datasheet --params moog31
  jaxsv datasheet --params moog31 --fault nozzle_clog_left=10% --temperature-C 80 --json"""


def add_parser(sub) -> dict:
    s = sub.add_parser(
        "static",
        help="static characteristic curves (flow, pressure, leakage, flow-load family) as CSV and PNG",
        description="Compute a static characteristic curve of the valve, steady-state or quasi-static, and "
        "write it as CSV (units in the headers: current_mA, Q_L_L_min, P_L_bar) and optionally a PNG plot. "
        "The coil is driven by a current source (a bench current amplifier).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=_STATIC_EPILOG,
    )
    add_params_and_faults(s)
    add_conditions(s)
    s.add_argument("--curve", required=True, choices=list(_CURVES), help="which characteristic curve (see below)")
    s.add_argument("--method", choices=["steady", "quasi-static"], default="steady",
                   help="steady states per current, or a simulated slow current cycle [steady]")
    s.add_argument("--max-current-mA", type=positive_float, default=None, metavar="I",
                   help="currents span -I..+I (quasi-static: the cycle amplitude) [rated current; 5 %% of it for "
                        "--curve pressure, where P_L saturates within a fraction of a mA]")
    s.add_argument("--points", type=at_least(3), default=41, metavar="N",
                   help="steady: number of currents, clustered near the null for pressure and leakage (family: of load "
                        "pressures) [41]")
    s.add_argument("--currents-mA", default=None, metavar="LIST",
                   help="family: comma-separated currents [25,50,75,100 %% of rated, both signs]")
    s.add_argument("--max-load-pressure-MPa", type=positive_float, default=None, metavar="P",
                   help="family: load pressures span -P..+P [95 %% of supply minus return pressure]")
    s.add_argument("--period-s", type=positive_float, default=2.0, metavar="T",
                   help="quasi-static: period of the triangular cycle (rate 4 I / T) [2]")
    s.add_argument("--samples", type=at_least(16), default=2001, metavar="N", help="quasi-static: output times [2001]")
    s.add_argument("--no-lag-compensation", action="store_true",
                   help="quasi-static: keep the valve's dynamic lag in the branches (do not shift the current)")
    s.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    s.add_argument("--plot", metavar="PNG", help="also write a plot (.png, .pdf or .svg)")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")

    d = sub.add_parser(
        "datasheet",
        help="the catalogue figures of a valve: rated flow, gains, leakage, null bias, hysteresis, bandwidths",
        description="Print the datasheet of a parameter set (faults applied): rated current and flow, spool "
        "and flow gains, pressure gain, pilot and null leakage, null bias, hysteresis, threshold, linearity, "
        "symmetry and the -3 dB / -90 deg bandwidths, in bench units (mA, L/min, bar, %, Hz).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=_DATASHEET_EPILOG,
    )
    add_params_and_faults(d)
    add_conditions(d)
    d.add_argument("--drive", choices=["current", "voltage"], default="current",
                   help="input of the frequency response: current amplifier or coil voltage; static figures "
                        "do not depend on it [current]")
    d.add_argument("--rated-drop", default=None, metavar="DP",
                   help="valve pressure drop of the rated-flow figure, with its unit (e.g. 70bar) [1000psi]")
    d.add_argument("--json", action="store_true", help="print JSON (the figures and their conditions) instead of a table")
    return {"static": run_static, "datasheet": run_datasheet}


def _float_list(text: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{what} {text!r}: write comma-separated numbers, e.g. 2,4,8") from None
    if not values:
        raise InputError(f"{what} {text!r}: no values")
    return values


def _check_static_args(a):
    if a.method == "quasi-static" and a.curve == "family":
        raise InputError("--curve family has no quasi-static method: use --method steady")
    if a.curve != "family" and (a.currents_mA is not None or a.max_load_pressure_MPa is not None):
        raise InputError("--currents-mA and --max-load-pressure-MPa apply to --curve family only")


def run_static(a) -> int:
    import jax.numpy as jnp
    import numpy as np

    from .. import io, units
    from ..analysis import static as st
    from ..analysis.operating_point import OperatingPointError
    from ..analysis.static_curves import _failed
    from ..family import get_family

    _check_static_args(a)
    check_outputs({"--output": (a.output, "csv"), "--plot": (a.plot, "plot")}, overwrite=a.overwrite)
    params = load_faulted(a)
    no_load, blocked = get_family(params).bench_systems()
    ir = float(st.rated_current(params))
    span = (a.max_current_mA * 1e-3 if a.max_current_mA is not None else (0.05 * ir if a.curve == "pressure" else ir))
    system = blocked if a.curve in ("pressure", "leakage") else no_load
    names = {
        "flow": ["Q_L", "x_v", "Q_supply"],
        "pressure": ["P_L", "P_A", "P_B", "x_v"],
        "leakage": ["Q_supply", "Q_pilot", "Q_spool_supply", "P_L"],
        "family": ["Q_L"],
    }[a.curve]
    title = f"{params.name}: {a.curve} curve ({a.method})" + (f", faults {', '.join(a.fault)}" if a.fault else "")

    if a.method == "quasi-static":
        start = _null_or_zero(st, no_load, params, ir) if system is blocked else 0.0
        with step(f"simulating a {a.period_s:g} s current cycle (compiling takes 10-30 s the first time)"):
            sweep = st.quasi_static_sweep(system, params, amplitude=span, period=a.period_s, offset=start,
                                          samples=a.samples, output="P_L" if system is blocked else "Q_L",
                                          compensate_lag=not a.no_lag_compensation)
        cols = {"time_s": np.asarray(sweep.times),
                "current_mA": np.asarray(sweep.current) * 1e3,
                "current_compensated_mA": np.asarray(sweep.current_compensated) * 1e3,
                "branch": np.asarray(sweep.branch, dtype=float)}
        units_of = dict(system.output_units)
        for n in names:
            values, unit = st.bench_display(n, sweep.outputs[n], units_of[n])
            cols[units.header(n, unit)] = values
        io.write_csv(a.output, cols, overwrite=a.overwrite)
        print(f"wrote {a.output} ({len(sweep.times)} rows: quasi-static cycle of +-{span * 1e3:g} mA, period "
              f"{a.period_s:g} s, lag {float(sweep.lag) * 1e3:.3f} ms{' removed' if not a.no_lag_compensation else ''})")
        if a.plot:
            _plot_sweep(sweep, names[0], units_of[names[0]], a.plot, title, a.overwrite)
            print(f"wrote {a.plot}")
        return 0

    if a.curve == "family":
        Ps, Pr = get_family(params).supply_pressures(params)
        dP = float(Ps - Pr)
        pmax = a.max_load_pressure_MPa * 1e6 if a.max_load_pressure_MPa is not None else 0.95 * dP
        if a.currents_mA is not None:
            currents = np.array(_float_list(a.currents_mA, "--currents-mA")) * 1e-3
        else:
            currents = ir * np.array([-1.0, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1.0])
        with step(f"solving {len(currents) * a.points} steady states (compiling takes 10-30 s the first time)"):
            fam = st.flow_pressure_family(no_load, params, currents, np.linspace(-pmax, pmax, a.points))
        if not bool(jnp.all(fam.ok)):
            raise OperatingPointError(f"no steady state at {int(np.sum(~np.asarray(fam.ok)))} of {fam.ok.size} "
                                      "(current, load pressure) points; reduce --max-load-pressure-MPa")
        io.write_csv(a.output, fam.columns(), overwrite=a.overwrite)
        print(f"wrote {a.output} ({fam.ok.size} rows: {len(currents)} currents x {a.points} load pressures)")
        if a.plot:
            _plot_family(fam, a.plot, title, a.overwrite)
            print(f"wrote {a.plot}")
        return 0

    start = _null_or_zero(st, no_load, params, ir) if system is blocked else 0.0
    grid = jnp.asarray(null_clustered(start, span, a.points) if system is blocked else np.linspace(-span, span, a.points))
    with step(f"solving {a.points} steady states (compiling takes 10-60 s the first time)"):
        curve = st.steady_states(system, params, grid, start=start)
    if not bool(jnp.all(curve.ok)):
        raise OperatingPointError(f"no steady state at {_failed(curve)}")
    io.write_csv(a.output, curve.columns(names), overwrite=a.overwrite)
    print(f"wrote {a.output} ({a.points} rows, {len(names) + 1} columns)")
    if a.plot:
        _plot_curve(curve, names[:3] if a.curve == "leakage" else names[:1], a.plot, title, a.overwrite)
        print(f"wrote {a.plot}")
    return 0


def null_clustered(null: float, span: float, n: int):
    """``n`` currents over ``null +- span``, denser near the null (see :data:`NULL_CLUSTER`)."""
    import numpy as np

    u = np.linspace(-1.0, 1.0, n)
    return null + span * np.sinh(NULL_CLUSTER * u) / np.sinh(NULL_CLUSTER)


def _null_or_zero(st, no_load, params, ir):
    """The null bias [A], where blocked-port continuations start (0 if the flow has no null
    within rated current: the continuation then starts at zero current)."""
    from ..analysis.operating_point import OperatingPointError

    try:
        return float(st.null_bias(no_load, params, i_rated=ir))
    except OperatingPointError:
        return 0.0


def _axes(title):
    import matplotlib

    matplotlib.use("Agg")  # headless, as jaxsv.plotting
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    return plt, fig, ax


def _save(plt, fig, path, overwrite):
    from .. import io

    p = io.check_writable(path, overwrite)
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)


def _label(name):
    from ..plotting import LABELS

    return {"Q_spool_supply": "power-stage flow"}.get(name, LABELS.get(name, name))


def _plot_curve(curve, names, path, title, overwrite):
    import numpy as np

    from ..analysis.static import bench_display

    plt, fig, ax = _axes(title)
    unit = None
    for n in names:
        y, unit = bench_display(n, curve[n], curve.unit(n))
        ax.plot(np.asarray(curve.current) * 1e3, y, lw=1.5, marker=".", ms=3, label=_label(n))
    ax.set_xlabel("coil current [mA]")
    ax.set_ylabel(f"{_label(names[0]) if len(names) == 1 else 'flow'} [{unit}]")
    if len(names) > 1:
        ax.legend(fontsize=8)
    _save(plt, fig, path, overwrite)


def _plot_sweep(sweep, name, si, path, title, overwrite):
    import numpy as np

    from ..analysis.static import bench_display

    plt, fig, ax = _axes(title)
    for branch, color, label in ((sweep.down, "C3", "down"), (sweep.up, "C0", "up")):
        y, unit = bench_display(name, branch[name], si)
        ax.plot(np.asarray(branch.current) * 1e3, y, color=color, lw=1.3, label=f"{label} branch")
    ax.set_xlabel("coil current [mA]" + (" (lag-compensated)" if float(sweep.lag) != 0 else ""))
    ax.set_ylabel(f"{_label(name)} [{unit}]")
    ax.legend(fontsize=8)
    _save(plt, fig, path, overwrite)


def _plot_family(fam, path, title, overwrite):
    import numpy as np

    plt, fig, ax = _axes(title)
    cmap = plt.get_cmap("viridis")
    n = len(fam.currents)
    for j, i in enumerate(np.asarray(fam.currents)):
        ax.plot(np.asarray(fam.load_pressures) / 1e5, np.asarray(fam.Q_L[j]) * 6e4, color=cmap(j / max(n - 1, 1)),
                lw=1.4, label=f"{i * 1e3:g} mA")
    ax.set_xlabel("load pressure P_L [bar]")
    ax.set_ylabel("load flow Q_L [L/min]")
    ax.legend(fontsize=7, ncol=2)
    _save(plt, fig, path, overwrite)


def run_datasheet(a) -> int:
    from ..analysis.datasheet import DATASHEET_KEYS, DATASHEET_UNITS, DESCRIPTIONS, RATED_FLOW_DROP, datasheet
    from ..units import to_si

    params = load_faulted(a)
    temp = None if a.temperature_C is None else to_si(a.temperature_C, "degC")
    drop = RATED_FLOW_DROP if a.rated_drop is None else positive_quantity(a.rated_drop, "--rated-drop", "Pa", "70bar")
    with step("computing the static curves, a quasi-static cycle and the linearised response (compiling takes "
              "30-60 s the first time)"):
        sheet = datasheet(params, supply_pressure=supply_pressure_Pa(a), temperature=temp, drive=a.drive, rated_drop=drop)
    sheet.update({k: _clean(sheet[k]) for k in DATASHEET_KEYS})
    if a.json:
        print(json.dumps(sheet, indent=2))
        return 0
    c = sheet["conditions"]
    faults = f", faults {', '.join(a.fault)}" if a.fault else ""
    print(f"datasheet of {c['params']}{faults}: supply {c['supply_pressure_MPa']:.3g} MPa (return "
          f"{c['return_pressure_MPa']:.3g} MPa), {c['fluid']} at {c['temperature_C']:.3g} C, {c['drive']} drive")
    described = dict(DESCRIPTIONS, rated_flow_L_min=DESCRIPTIONS["rated_flow_L_min"].replace(
        "1000 psi", f"{c['rated_flow_valve_drop_psi']:.4g} psi"))
    for k in DATASHEET_KEYS:
        print(f"  {_short(k):28s} {sheet[k]:>11.5g} {DATASHEET_UNITS[k]:9s} {described[k]}")
    return 0


def _clean(value: float) -> float:
    """Rounding noise (|value| < 1e-9 in bench units, e.g. a null bias of -3e-16 mA) shown as 0."""
    return 0.0 if abs(value) < 1e-9 else value


def _short(key: str) -> str:
    for suffix in ("_mm_per_mA", "_L_min_per_mA", "_bar_per_mA", "_L_min", "_mA", "_pct", "_Hz"):
        if key.endswith(suffix):
            return key[: -len(suffix)]
    return key
