"""The ``jaxsv`` command line.

Every subcommand explains itself with ``--help``. Errors print one line, ``jaxsv: error: ...``,
and exit non-zero (2 for bad input, 1 for a failed simulation); no file is written then, and an
existing file is never replaced without ``--overwrite``.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap

EXIT_INPUT, EXIT_FAILED = 2, 1

_DESCRIPTION = """\
jaxsv: differentiable simulation of electro-hydraulic servovalves.

Simulate a valve (open loop) or a valve-actuator position servo (closed loop) from a built-in
parameter set or your own parameter file, with faults applied, and write the response as CSV
(units in the headers) and a PNG plot."""

_EPILOG = """\
examples:
  jaxsv simulate --params moog31 --system open-loop --input step:amplitude_V=2.5 \\
      --duration-ms 20 --output step.csv --plot step.png
  jaxsv simulate --params moog31 --system closed-loop --input step:amplitude_V=0.5,start_ms=1 \\
      --fault feedback_spring_loss=1 --duration-ms 100 --output broken.csv
  jaxsv faults --params moog31
  jaxsv params moog31"""


def _parser() -> argparse.ArgumentParser:
    from .signals import SPEC_HELP

    top = argparse.ArgumentParser(
        prog="jaxsv", description=_DESCRIPTION, epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = top.add_subparsers(dest="command", metavar="COMMAND")

    s = sub.add_parser(
        "simulate",
        help="simulate a valve or servo loop and write CSV and PNG",
        description="Simulate the two-stage valve in open loop (on open, loaded or blocked ports) or the "
        "closed-loop position servo of seed 000, and write every output at evenly spaced times.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="input signal (--input):\n" + textwrap.indent(SPEC_HELP, "  "),
    )
    s.add_argument("--params", default="moog31", metavar="NAME|FILE", help="built-in parameter set (see 'jaxsv params') or a parameter TOML file [moog31]")
    s.add_argument("--system", choices=["open-loop", "closed-loop"], default="open-loop", help="open-loop valve, or closed-loop servo actuator [open-loop]")
    s.add_argument("--drive", choices=["voltage", "current"], default="voltage", help="open loop: drive the coil by voltage (seed 000 eq. 1) or by an ideal current source [voltage]")
    s.add_argument("--ports", choices=["open", "loaded", "blocked"], default="open", help="open loop: ports shorted through a flow meter, held at --load-pressure, or blocked [open]")
    s.add_argument("--load-pressure-MPa", type=float, default=0.0, metavar="P", help="load pressure P_A - P_B for --ports loaded [0]")
    s.add_argument("--input", required=True, metavar="SPEC", help="drive signal: coil voltage or current (open loop) or reference voltage V_ref (closed loop); see below")
    s.add_argument("--fault", action="append", default=[], metavar="NAME=MAGNITUDE", help="apply a fault (repeatable); magnitude in the fault's unit, fractions may be given as 30%%; see 'jaxsv faults'")
    s.add_argument("--duration-ms", type=float, default=50.0, metavar="MS", help="simulated time [50]")
    s.add_argument("--samples", type=int, default=1001, metavar="N", help="number of output times [1001]")
    s.add_argument("--solver", default=None, help="diffrax solver: tsit5, dopri5, dopri8, kvaerno3/4/5 [the system's measured default]")
    s.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance on scaled states [1e-6]")
    s.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    s.add_argument("--plot", metavar="PNG", help="also write a plot")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")

    f = sub.add_parser("faults", help="list the faults of a valve family with meaning, unit and range",
                       description="List the named faults that --fault accepts, with their unit and range.")
    f.add_argument("--params", default="moog31", metavar="NAME|FILE", help="parameter set whose family's faults to list [moog31]")

    p = sub.add_parser("params", help="list built-in parameter sets, or show one with units and sources",
                       description="Without NAME: list the built-in parameter sets. With NAME or FILE: print every parameter with its value, unit, physical range and source.")
    p.add_argument("name", nargs="?", metavar="NAME|FILE")
    return top


class _InputError(Exception):
    pass


def _parse_fault(text: str, params):
    from . import faults

    name, eq, mag = text.partition("=")
    if not eq:
        raise _InputError(f"--fault {text!r}: write NAME=MAGNITUDE, e.g. nozzle_clog_left=0.3")
    fault = faults.get_fault(params, name.strip())
    mag = mag.strip()
    try:
        value = float(mag[:-1]) / 100.0 if mag.endswith("%") else float(mag)
    except ValueError:
        raise _InputError(f"--fault {text!r}: magnitude {mag!r} is not a number (unit: {fault.unit})") from None
    return fault.name, value


def _cmd_simulate(a) -> int:
    import jax.numpy as jnp

    from . import apply_faults, io, load_params, plotting, signals
    from .simulate import SolverSettings, simulate
    from .systems import BlockedPorts, ClosedLoop, OpenLoop, PressureLoad
    from .valves import TwoStageValve

    if a.duration_ms <= 0:
        raise _InputError("--duration-ms must be > 0")
    if a.samples < 2:
        raise _InputError("--samples must be at least 2")
    io.check_writable(a.output, a.overwrite)
    if a.plot:
        io.check_writable(a.plot, a.overwrite)
    params = load_params(a.params)
    params = apply_faults(params, dict(_parse_fault(t, params) for t in a.fault))
    if a.system == "closed-loop":
        system = ClosedLoop(TwoStageValve(drive="voltage"))
        channel, unit = "reference", "V"
    else:
        load = BlockedPorts() if a.ports == "blocked" else PressureLoad()
        system = OpenLoop(TwoStageValve(drive=a.drive), load)
        channel, unit = a.drive, system.input_units[a.drive]
    inputs = {channel: signals.from_spec(a.input, unit)}
    if a.system == "open-loop" and a.ports == "loaded":
        inputs["load_pressure"] = a.load_pressure_MPa * 1e6
    times = jnp.linspace(0.0, a.duration_ms * 1e-3, a.samples)
    settings = SolverSettings(solver=a.solver, rtol=a.rtol)
    result = simulate(system, params, inputs, times, settings=settings)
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


def _cmd_faults(a) -> int:
    from . import list_faults, load_params

    params = load_params(a.params)
    print(f"faults of the {params.family} family (jaxsv simulate --fault NAME=MAGNITUDE):")
    for fl in list_faults(params):
        lo, hi = fl.bounds
        print(f"  {fl.name:28s} [{lo:g}, {hi:g}] {fl.unit:12s} {fl.description}")
    return 0


def _cmd_params(a) -> int:
    from . import available_params, read_param_file
    from .parameters import table

    if a.name is None:
        print("built-in parameter sets:")
        for n in available_params():
            pf = read_param_file(n)
            print(f"  {n:16s} {pf.meta.get('description', '')}")
        return 0
    pf = read_param_file(a.name)
    print(f"{pf.path}: {pf.meta.get('description', '')}")
    for item in table(pf.params):
        lo, hi = item.bounds
        print(f"  {item.name:28s} {float(item.value):<12.6g} {item.unit:11s} [{lo:g}, {hi:g}]  {pf.sources.get(item.name, '')}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``jaxsv`` console script; returns the exit status."""
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    import jax

    jax.config.update("jax_enable_x64", True)
    parser = _parser()
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return EXIT_INPUT
    from .faults import FaultError
    from .parameters import ParameterError
    from .signals import SignalError
    from .simulate import SimulationError
    from .units import UnitError

    try:
        return {"simulate": _cmd_simulate, "faults": _cmd_faults, "params": _cmd_params}[a.command](a)
    except SimulationError as e:
        print(f"jaxsv: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except (_InputError, ParameterError, FaultError, SignalError, UnitError, FileExistsError, FileNotFoundError, ValueError) as e:
        print(f"jaxsv: error: {e}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
