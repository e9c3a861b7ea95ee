"""Helpers shared by the subcommands: the input-error type, exit codes, option types that
refuse bad numbers at parse time, the shared option groups (parameter set and faults, system,
operating conditions), output paths checked before any work and removed when a command stops
early, and progress lines on stderr."""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from contextlib import contextmanager
from pathlib import Path

EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 2, 1, 130

PSI = 6894.757293168361
"""1 psi in Pa."""


class InputError(Exception):
    """Bad command-line input (one line, exit 2)."""


class Failed(Exception):
    """A computation that cannot give an answer (one line, exit 1)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``jaxsv: error: ...``, exit 2) and which
    reads ``-10:50:3`` and ``-1e-3`` as values, not as options."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(:[-+]?[\d.eE+-]*)*$")

    def error(self, message):
        print(f"jaxsv: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        sys.exit(EXIT_INPUT)


# ---- option types: a bad number is refused while the command line is read ----

def _number(kind, test, what):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
        return value

    parse.__name__ = what  # argparse names the type in its messages
    return parse


positive_float = _number(float, lambda v: v > 0 and v != float("inf"), "> 0")
nonnegative_float = _number(float, lambda v: v >= 0 and v != float("inf"), ">= 0")
finite_float = _number(float, lambda v: abs(v) != float("inf") and v == v, "a finite number")
positive_int = _number(int, lambda v: v > 0, ">= 1")
nonnegative_int = _number(int, lambda v: v >= 0, ">= 0")


def at_least(n: int):
    """Integer option type refusing values below ``n``."""
    return _number(int, lambda v: v >= n, f">= {n}")


def tolerance(text):
    """A relative tolerance: 0 < rtol < 1."""
    return _number(float, lambda v: 0 < v < 1, "between 0 and 1 (exclusive)")(text)


_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_value(text: str, what: str) -> tuple[float, str]:
    """``"0.3um"`` -> ``(3e-7, "m")``; ``"1%"`` -> ``(0.01, "1")``; a bare number is SI."""
    from .. import units

    m = _NUMBER.match(text)
    if not m:
        raise InputError(f"{what} {text!r}: write a number with its unit, e.g. 0.3um")
    value, unit = float(m.group(1)), m.group(2)
    if not unit:
        return value, ""
    if unit == "%":
        return value / 100.0, "1"
    return float(units.to_si(value, unit)), units.si_unit(unit)


def positive_quantity(text: str, option: str, si: str, example: str) -> float:
    """A positive number with a unit of SI unit ``si`` from option text, or a one-line InputError."""
    value, unit = parse_value(text, option)
    if not unit:
        raise InputError(f"{option} {text!r}: give the unit, e.g. {example}")
    if unit != si:
        raise InputError(f"{option} {text!r}: the unit measures {unit}, expected a unit of {si}, e.g. {example}")
    if not (value > 0 and value != float("inf")):
        raise InputError(f"{option} {text!r}: must be > 0")
    return value


# ---- progress on stderr ----

_quiet = False


def set_quiet(quiet: bool) -> None:
    global _quiet
    _quiet = bool(quiet)


def say(text: str) -> None:
    """A progress line on stderr (silent under --quiet)."""
    if not _quiet:
        print(f"jaxsv: {text}", file=sys.stderr, flush=True)


def note(text: str) -> None:
    """A warning or deprecation note on stderr (shown even under --quiet)."""
    print(f"jaxsv: {text}", file=sys.stderr, flush=True)


@contextmanager
def step(text: str):
    """``jaxsv: TEXT ...`` on stderr before a long piece of work, ``done in N s`` after it."""
    say(f"{text} ...")
    t0 = time.perf_counter()
    yield
    say(f"  done in {time.perf_counter() - t0:.1f} s")


# ---- old spellings ----

class _Deprecated(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        note(f"note: {option_string} is now {self.const}; the old spelling will go")
        setattr(namespace, self.dest, values)


def deprecated(p, old: str, new: str, dest: str) -> None:
    """Keep option ``old`` working as ``new`` (same destination), with a note on stderr."""
    p.add_argument(old, dest=dest, action=_Deprecated, const=new, default=argparse.SUPPRESS, help=argparse.SUPPRESS)


# ---- output files and folders: checked before any work, removed when a command stops early ----

FORMATS = {"csv": (".csv",), "plot": (".png", ".pdf", ".svg")}

_created: list[Path] = []


def _either(names) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def _writable_folder(folder: Path, what: str) -> None:
    probe = folder
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{what}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{what}: cannot write into {probe} (permission denied)")


def check_outputs(files: dict | None = None, folders: dict | None = None, overwrite: bool = False) -> None:
    """Refuse, before any work, output paths that cannot be written: ``files`` maps an option
    (``"--output"``) to ``(path or None, format)`` with format a key of :data:`FORMATS`;
    ``folders`` maps an option (``"--out"``) to ``(folder, names of the files it will hold)``.
    Every path is registered so that :func:`remove_incomplete` can take it away again."""
    seen = {}
    for opt, (path, fmt) in (files or {}).items():
        if path is None:
            continue
        p = Path(path)
        if p.suffix.lower() not in FORMATS[fmt]:
            raise InputError(f"{opt} {path}: write a {_either(FORMATS[fmt])} file name")
        if p.is_dir():
            raise InputError(f"{opt} {path} is a folder; give a file name inside it")
        if not p.parent.is_dir():
            raise InputError(f"{opt} {path}: folder {p.parent} does not exist")
        _writable_folder(p.parent, f"{opt} {path}")
        if p.exists() and not overwrite:
            raise InputError(f"{opt} {path} exists; refusing to overwrite it (choose another name or pass --overwrite)")
        key = p.resolve()
        if key in seen:
            raise InputError(f"{opt} and {seen[key]} name the same file {path}")
        seen[key] = opt
    for opt, (folder, names) in (folders or {}).items():
        d = Path(folder)
        if d.exists() and not d.is_dir():
            raise InputError(f"{opt} {folder} is a file, not a folder")
        _writable_folder(d, f"{opt} {folder}")
        for n in names:
            if (d / n).exists() and not overwrite:
                raise InputError(f"{opt} {folder} already holds {n}; refusing to overwrite it (choose another folder or pass --overwrite)")
    for path, _ in (files or {}).values():
        if path is not None:
            _claim(Path(path))
    for folder, names in (folders or {}).values():
        d = Path(folder)
        top = d
        while not top.parent.exists():
            top = top.parent
        if not top.exists():
            _claim(top)  # the first missing folder: removed with what it holds
        for n in names:
            _claim(d / n)


def _claim(p: Path) -> None:
    if not p.exists():
        _created.append(p)


def remove_incomplete() -> list[Path]:
    """Remove the outputs this command created (files, and folders it made); returns them."""
    removed = []
    for p in reversed(_created):
        if p.is_dir():
            for q in sorted(p.rglob("*"), reverse=True):
                q.rmdir() if q.is_dir() else q.unlink()
            p.rmdir()
            removed.append(p)
        elif p.exists():
            p.unlink()
            removed.append(p)
    _created.clear()
    return removed


def finished() -> None:
    """The command completed: its outputs stay."""
    _created.clear()


# ---- the shared option groups ----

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


def add_conditions(p) -> None:
    """--supply-pressure-MPa / --supply-pressure-psi and --temperature-C: the operating
    conditions, the same spelling in every command."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--supply-pressure-MPa", type=positive_float, default=None, metavar="P",
                   help="supply pressure (gauge) [the parameter set's]")
    g.add_argument("--supply-pressure-psi", type=positive_float, default=None, metavar="P", help="the same in psi")
    p.add_argument("--temperature-C", type=finite_float, default=None, metavar="T", help="oil temperature [the parameter set's]")


def supply_pressure_Pa(a):
    """The supply pressure of --supply-pressure-MPa / -psi [Pa], or None."""
    if getattr(a, "supply_pressure_MPa", None) is not None:
        return a.supply_pressure_MPa * 1e6
    if getattr(a, "supply_pressure_psi", None) is not None:
        return a.supply_pressure_psi * PSI
    return None


def load_faulted(a):
    """The parameter set of ``--params`` with every ``--fault`` applied, at the operating
    conditions of :func:`add_conditions` where the command has them (set on the supply of the
    family's power circuit)."""
    from .. import apply_faults, load_params, parameters
    from ..family import get_family

    base = load_params(a.params)
    params = apply_faults(base, dict(parse_fault(t, base) for t in a.fault))
    supply = get_family(params).power_circuit().supply  # the section of the bench's power supply
    sp = supply_pressure_Pa(a)
    if sp is not None:
        params = parameters.replace(params, f"{supply}.pressure", sp)
    if getattr(a, "temperature_C", None) is not None:
        params = parameters.replace(params, f"{supply}.temperature", a.temperature_C + 273.15)
    return params


def add_system_options(p) -> None:
    """--system, --drive, --ports, --load-pressure-MPa: which system to build."""
    p.add_argument("--system", choices=["open-loop", "closed-loop"], default="open-loop",
                   help="open-loop valve, or closed-loop servo actuator (seed 000) [open-loop]")
    p.add_argument("--drive", choices=["current", "voltage"], default="current",
                   help="open loop: coil driven by an ideal current source (a bench current amplifier) or by "
                        "voltage (seed 000 eq. 1) [current]")
    p.add_argument("--ports", choices=["open", "loaded", "blocked"], default="open",
                   help="open loop: ports shorted through a flow meter, held at --load-pressure-MPa, or blocked [open]")
    p.add_argument("--load-pressure-MPa", type=finite_float, default=0.0, metavar="P", help="load pressure P_A - P_B for --ports loaded [0]")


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
