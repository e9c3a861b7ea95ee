"""Helpers shared by the subcommands: the input-error type, exit codes, fault and
parameter-set parsing."""

from __future__ import annotations

EXIT_INPUT, EXIT_FAILED = 2, 1


class InputError(Exception):
    """Bad command-line input (one line, exit 2)."""


def parse_fault(text: str, params):
    """``"nozzle_clog_left=30%"`` -> ``("nozzle_clog_left", 0.3)``, checked against the registry."""
    from .. import faults

    name, eq, mag = text.partition("=")
    if not eq:
        raise InputError(f"--fault {text!r}: write NAME=MAGNITUDE, e.g. nozzle_clog_left=0.3")
    fault = faults.get_fault(params, name.strip())
    mag = mag.strip()
    try:
        value = float(mag[:-1]) / 100.0 if mag.endswith("%") else float(mag)
    except ValueError:
        raise InputError(f"--fault {text!r}: magnitude {mag!r} is not a number (unit: {fault.unit})") from None
    return fault.name, value


def add_params_and_faults(p) -> None:
    """The --params and --fault options every subcommand shares."""
    p.add_argument("--params", default="moog31", metavar="NAME|FILE",
                   help="built-in parameter set (see 'jaxsv params') or a parameter TOML file [moog31]")
    p.add_argument("--fault", action="append", default=[], metavar="NAME=MAGNITUDE",
                   help="apply a fault (repeatable); magnitude in the fault's unit, fractions may be given as 30%%; see 'jaxsv faults'")


def load_faulted(a):
    """The parameter set of ``--params`` with every ``--fault`` applied."""
    from .. import apply_faults, load_params

    params = load_params(a.params)
    return apply_faults(params, dict(parse_fault(t, params) for t in a.fault))


def add_system_options(p, default_drive: str = "current") -> None:
    """--system, --drive, --ports, --load-pressure-MPa: which system to build."""
    p.add_argument("--system", choices=["open-loop", "closed-loop"], default="open-loop",
                   help="open-loop valve, or closed-loop servo actuator (seed 000) [open-loop]")
    p.add_argument("--drive", choices=["voltage", "current"], default=default_drive,
                   help=f"open loop: coil driven by voltage (seed 000 eq. 1) or by an ideal current source [{default_drive}]")
    p.add_argument("--ports", choices=["open", "loaded", "blocked"], default="open",
                   help="open loop: ports shorted through a flow meter, held at --load-pressure-MPa, or blocked [open]")
    p.add_argument("--load-pressure-MPa", type=float, default=0.0, metavar="P", help="load pressure P_A - P_B for --ports loaded [0]")


def build_system(a, params=None):
    """``(system, drive channel, its SI unit, constant inputs)`` from the system options, for
    the family of ``params`` (default: the ``--params`` set): its standard loop, or its valve
    on the bench's loads."""
    from .. import load_params
    from ..family import FamilyError, bench_systems, get_family

    fam = get_family(load_params(a.params) if params is None else params)
    if a.system == "closed-loop":
        if fam.make_closed_loop is None:
            raise InputError(f"--system closed-loop: the {fam.name} family has no standard loop")
        system = fam.make_closed_loop()
    else:
        try:
            valve = fam.bench_valve() if a.drive == fam.bench.drive else fam.valve(a.drive)
        except FamilyError as e:
            raise InputError(f"--drive: {e}") from None
        system = bench_systems(valve)[1 if a.ports == "blocked" else 0]
    required = [n for n in system.input_names if n not in system.input_defaults]
    if len(required) != 1:
        raise InputError(f"the {fam.name} system has input channels {required}: the CLI drives one "
                         f"(--drive {fam.bench.drive} drives the bench command)")
    const = {"load_pressure": a.load_pressure_MPa * 1e6} if a.ports == "loaded" and a.system != "closed-loop" else {}
    return system, required[0], system.input_units[required[0]], const
