"""``jaxsv simulate``: a time response written as CSV and PNG."""

from __future__ import annotations

import argparse
import textwrap

from .common import InputError, add_params_and_faults, add_system_options, build_system, load_faulted


def add_parser(sub) -> dict:
    from ..signals import SPEC_HELP

    s = sub.add_parser(
        "simulate",
        help="simulate a valve or servo loop and write CSV and PNG",
        description="Simulate the two-stage valve in open loop (on open, loaded or blocked ports) or the "
        "closed-loop position servo of seed 000, and write every output at evenly spaced times.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="input signal (--input):\n" + textwrap.indent(SPEC_HELP, "  "),
    )
    add_params_and_faults(s)
    add_system_options(s, default_drive="voltage")
    s.add_argument("--input", required=True, metavar="SPEC", help="drive signal: coil voltage or current (open loop) or reference voltage V_ref (closed loop); see below")
    s.add_argument("--duration-ms", type=float, default=50.0, metavar="MS", help="simulated time [50]")
    s.add_argument("--samples", type=int, default=1001, metavar="N", help="number of output times [1001]")
    s.add_argument("--solver", default=None, help="diffrax solver: tsit5, dopri5, dopri8, kvaerno3/4/5 [the system's measured default]")
    s.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance on scaled states [1e-6]")
    s.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    s.add_argument("--plot", metavar="PNG", help="also write a plot")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")
    return {"simulate": run}


def run(a) -> int:
    import jax.numpy as jnp

    from .. import io, plotting, signals
    from ..simulate import SolverSettings, simulate

    if a.duration_ms <= 0:
        raise InputError("--duration-ms must be > 0")
    if a.samples < 2:
        raise InputError("--samples must be at least 2")
    io.check_writable(a.output, a.overwrite)
    if a.plot:
        io.check_writable(a.plot, a.overwrite)
    params = load_faulted(a)
    system, channel, unit, const = build_system(a)
    inputs = {channel: signals.from_spec(a.input, unit), **const}
    times = jnp.linspace(0.0, a.duration_ms * 1e-3, a.samples)
    result = simulate(system, params, inputs, times, settings=SolverSettings(solver=a.solver, rtol=a.rtol))
    io.write_csv(a.output, io.result_columns(result), overwrite=a.overwrite)
    print(f"wrote {a.output} ({a.samples} rows, {len(result.outputs) + 1} columns; {int(result.num_steps)} solver steps)")
    if a.plot:
        names = ["current", "x_v", "x_p", "e_p"] if a.system == "closed-loop" else ["current", "x_f", "x_v", "Q_L"]
        if a.system == "open-loop" and a.ports == "blocked":
            names[-1] = "P_L"
        title = f"{params.name}: {a.system}, input {a.input}" + (f", faults {', '.join(a.fault)}" if a.fault else "")
        plotting.plot_time_histories(
            result, names, a.plot, title=title, overwrite=a.overwrite,
            limits={"x_v": (-float(params.spool.xv_max), float(params.spool.xv_max))},
        )
        print(f"wrote {a.plot}")
    return 0
