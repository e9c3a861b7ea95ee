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
