"""``jaxsv simulate``: a time response written as CSV and PNG."""

from __future__ import annotations

import argparse
import textwrap

from .common import (
    Failed,
    InputError,
    add_conditions,
    add_params_and_faults,
    add_system_options,
    at_least,
    build_system,
    check_outputs,
    load_faulted,
    note,
    positive_float,
    positive_int,
    say,
    step,
    tolerance,
)

EXPLICIT = ("tsit5", "dopri5", "dopri8", "heun")
LONG_RUN_S = 2.0
"""Simulated time [s] beyond which the CLI takes the implicit kvaerno5 unless --solver is given:
the pilot stage's fast modes hold an explicit solver near 23 000 steps per simulated second,
so the default 200 000 steps end near 8.6 s (README "Solver choice")."""

_DEFAULT_INPUT = {"current": "step:amplitude_mA=5", "voltage": "step:amplitude_V=2.5", "reference": "step:amplitude_V=0.5"}


def add_parser(sub) -> dict:
    from ..signals import SPEC_HELP

    s = sub.add_parser(
        "simulate",
        help="simulate a valve or servo loop and write CSV and PNG",
        description="Simulate the two-stage valve in open loop (on open, loaded or blocked ports) or the "
        "closed-loop position servo of seed 000, and write every output at evenly spaced times.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="input signal (--input):\n" + textwrap.indent(SPEC_HELP, "  ") + "\n  default: a step of 5 mA (current "
        "drive), 2.5 V (voltage drive) or 0.5 V (closed loop) after a baseline of a tenth of --duration-ms",
    )
    add_params_and_faults(s)
    add_conditions(s)
    add_system_options(s)
    s.add_argument("--input", default=None, metavar="SPEC",
                   help="drive signal: coil current or voltage (open loop) or reference voltage V_ref (closed loop); see below")
    s.add_argument("--duration-ms", type=positive_float, default=50.0, metavar="MS", help="simulated time [50]")
    s.add_argument("--samples", type=at_least(2), default=1001, metavar="N", help="number of output times [1001]")
    s.add_argument("--solver", default=None, choices=["tsit5", "dopri5", "dopri8", "heun", "kvaerno3", "kvaerno4", "kvaerno5"],
                   help=f"diffrax solver [the system's measured default; kvaerno5 beyond {LONG_RUN_S:g} s of simulated time]")
    s.add_argument("--rtol", type=tolerance, default=1e-6, help="relative tolerance on scaled states [1e-6]")
    s.add_argument("--max-steps", type=positive_int, default=200_000, metavar="N", help="most solver steps [200000]")
    s.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    s.add_argument("--plot", metavar="PNG", help="also write a plot (.png, .pdf or .svg)")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")
    return {"simulate": run}


def _signal(a, channel, unit, drives):
    """``(signal, spec)`` of --input (default: a step after a baseline), with a hint when its
    unit belongs to the other drive and the family offers that drive (``drives``)."""
    from .. import signals

    spec = a.input or f"{_DEFAULT_INPUT[channel]},start_ms={a.duration_ms / 10:g}"
    if a.input is None:
        say(f"input {spec} (the default; choose with --input)")
    try:
        return signals.from_spec(spec, unit), spec
    except signals.SignalError as e:
        other = {"A": ("V", "voltage"), "V": ("A", "current")}[unit]
        if a.system == "open-loop" and other[1] in drives and _reads_as(spec, other[0]):
            raise InputError(f"{e}; the coil is {channel}-driven: for a {other[1]} input add --drive {other[1]}") from None
        raise


def _reads_as(spec, unit) -> bool:
    from .. import signals

    try:
        signals.from_spec(spec, unit)
        return True
    except signals.SignalError:
        return False


def run(a) -> int:
    import jax.numpy as jnp

    from .. import io, parameters
    from ..family import get_family
    from ..simulate import SolverSettings, simulate, stopped_at

    check_outputs({"--output": (a.output, "csv"), "--plot": (a.plot, "plot")}, overwrite=a.overwrite)
    params = load_faulted(a)
    system, channel, unit, const = build_system(a)
    signal, spec = _signal(a, channel, unit, get_family(params).drives)
    inputs = {channel: signal, **const}
    times = jnp.linspace(0.0, a.duration_ms * 1e-3, a.samples)
    solver = a.solver
    if solver is None and a.duration_ms * 1e-3 > LONG_RUN_S and system.default_solver in EXPLICIT:
        solver = "kvaerno5"
        note(f"note: {a.duration_ms * 1e-3:g} s is a long run for the explicit {system.default_solver} (near 23 000 steps "
             "per simulated second here); using the implicit kvaerno5 (choose with --solver)")
    settings = SolverSettings(solver=solver, rtol=a.rtol, max_steps=a.max_steps)
    with step(f"simulating {a.duration_ms:g} ms ({settings.solver or system.default_solver}; compiling takes 10-30 s the first time)"):
        result = simulate(system, params, inputs, times, settings=settings, throw=False)
    if not bool(result.ok):
        steps = int(result.num_steps)
        advice = (f"raise --max-steps (now {a.max_steps}) or use --solver kvaerno5 for long runs" if steps >= a.max_steps
                  else "check the parameters and fault magnitudes for values that drive the model out of range, or try --solver kvaerno5")
        t_stop = stopped_at(system, params, inputs, times, settings=settings)
        raise Failed(f"the simulation stopped after {steps} solver steps at t = {t_stop:.6g} s of {a.duration_ms * 1e-3:g} s "
                     f"({result.message()}); {advice}")
    io.write_csv(a.output, io.result_columns(result), overwrite=a.overwrite)
    print(f"wrote {a.output} ({a.samples} rows, {len(result.outputs) + 1} columns; {int(result.num_steps)} solver steps)")
    if a.plot:
        from .. import plotting  # matplotlib: 1 s of imports, only for a plot

        names = ["current", "x_v", "x_p", "e_p"] if a.system == "closed-loop" else ["current", "x_f", "x_v", "Q_L"]
        if a.system == "open-loop" and a.ports == "blocked":
            names[-1] = "P_L"
        names = [n for n in names if n in result.outputs]  # what this family's system outputs
        title = f"{params.name}: {a.system}, input {spec}" + (f", faults {', '.join(a.fault)}" if a.fault else "")
        travel = get_family(params).bench.spool_travel
        xv = None if travel is None else float(parameters.get(params, travel))
        plotting.plot_time_histories(result, names, a.plot, title=title, overwrite=a.overwrite,
                                     limits={} if xv is None else {"x_v": (-xv, xv)}, limit_label="spool stop")
        print(f"wrote {a.plot}")
    return 0
