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


def build_system(a):
    """``(system, drive channel, its SI unit, constant inputs)`` from the system options."""
    from ..systems import BlockedPorts, ClosedLoop, OpenLoop, PressureLoad
    from ..valves import TwoStageValve

    if a.system == "closed-loop":
        return ClosedLoop(TwoStageValve(drive="voltage")), "reference", "V", {}
    system = OpenLoop(TwoStageValve(drive=a.drive), BlockedPorts() if a.ports == "blocked" else PressureLoad())
    const = {"load_pressure": a.load_pressure_MPa * 1e6} if a.ports == "loaded" else {}
    return system, a.drive, system.input_units[a.drive], const
