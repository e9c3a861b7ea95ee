"""The ``jaxsv`` command line.

Each subcommand lives in its own module of this package and offers ``add_parser(subparsers)``
returning ``{command: run}`` with ``run(args) -> int``; :data:`COMMANDS` lists them in the order
``--help`` shows them. Packages built on jaxsv add theirs through the entry-point group
:data:`PLUGIN_GROUP`.
Errors print one line, ``jaxsv: error: ...``, and exit non-zero (2 for bad input, also at parse
time, 1 for a failed computation, 130 when interrupted by Ctrl-C); the outputs a command had
started are removed then, and an existing file is never replaced without ``--overwrite``.
Progress goes to stderr (silenced by ``--quiet``), results to stdout.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading

from .. import compile_cache
from .common import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, Failed, InputError, Parser, finished, remove_incomplete, set_quiet

__all__ = ["main", "COMMANDS"]

COMMANDS = ["simulate", "frequency", "static", "bit", "listings"]
"""Subcommand modules of this package, in help order."""

_DESCRIPTION = """\
jaxsv: differentiable simulation of electro-hydraulic servovalves.

Simulate a valve (open loop) or a valve-actuator position servo (closed loop) from a built-in
parameter set or your own parameter file, with faults applied, and write the response as CSV
(units in the headers) and a PNG plot."""

_EPILOG = """\
examples:
  jaxsv simulate --params moog31 --input step:amplitude_mA=5,start_ms=2 \\
      --duration-ms 20 --output step.csv --plot step.png
  jaxsv simulate --drive voltage --input step:amplitude_V=2.5 --output voltage-step.csv
  jaxsv simulate --params moog31 --system closed-loop --input step:amplitude_V=0.5,start_ms=1 \\
      --fault feedback_spring_loss=1 --duration-ms 100 --output broken.csv
  jaxsv bode --params moog31 --output bode.csv --plot bode.png
  jaxsv faults --params moog31
  jaxsv bit --params ddv --fault partial_short_1=20%
  jaxsv params moog31

common options: --output FILE (a file written), --out DIR (fit, diagnose), --output-var NAME (a
model output), --drive current|voltage [current], --supply-pressure-MPa/-psi, --temperature-C,
--quiet (no progress lines on stderr), --overwrite.

compiled and traced programs are kept in $XDG_CACHE_HOME/jaxsv/ (~/.cache/jaxsv/), so a second
run of a command skips most of its start-up; JAXSV_COMPILATION_CACHE=DIR keeps them in DIR,
JAXSV_COMPILATION_CACHE=off keeps none. Deleting the folder is always safe."""


PLUGIN_GROUP = "jaxsv.commands"
"""Entry-point group through which other packages add subcommands (the ``identification``
package adds ``inspect``, ``fit`` and ``example-data``) without jaxsv importing them."""


def _plugin_modules():
    from importlib.metadata import entry_points

    return [ep.load() for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name)]


def _light_module(argv):
    """The module of a light command (one in its ``LIGHT``: its parser and its run import no
    JAX) when ``argv`` names one, else ``None``."""
    word = next((w for w in argv if not w.startswith("-")), None)
    modules = [importlib.import_module(f"{__name__}.{name}") for name in COMMANDS] + _plugin_modules()
    return next((m for m in modules if word in getattr(m, "LIGHT", ())), None)


def _parser(only=None):
    from .. import __version__

    top = Parser(prog="jaxsv", description=_DESCRIPTION, epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    top.add_argument("--version", action="version", version=f"jaxsv {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    handlers = {}
    modules = [only] if only else [importlib.import_module(f"{__name__}.{name}") for name in COMMANDS] + _plugin_modules()
    for module in modules:
        for command, run in module.add_parser(sub).items():
            handlers[command] = run
    for p in sub.choices.values():
        if "--quiet" not in p._option_string_actions:
            p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return top, handlers


def _os_message(e: OSError) -> str:
    """An operating-system error in words, naming the path."""
    what = {PermissionError: "permission denied", IsADirectoryError: "is a folder, not a file",
            NotADirectoryError: "a part of the path is a file, not a folder", FileNotFoundError: "no such file or folder",
            FileExistsError: "exists"}.get(type(e), e.strerror or str(e))
    return f"{e.filename}: {what}" if e.filename else str(e)


@contextlib.contextmanager
def _interruptible():
    """Ctrl-C that is never lost: SIGINT raises ``KeyboardInterrupt`` as usual, and is delivered
    again each second until :func:`main` has handled one. Python drops an exception raised where
    it cannot propagate -- a garbage-collector callback (JAX's ``_xla_gc_callback``), a
    ``__del__`` -- and a fit interrupted there ran on to its end (seen under load in
    tests/test_cli_refusals.py). Python also prints such a dropped interrupt with its traceback
    ("Exception ignored in ..."); as it is delivered again, it is not printed. Yields the event
    :func:`main` sets once it has handled one."""
    handled = threading.Event()
    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield handled
        return

    report_unraisable = sys.unraisablehook

    def unraisable(info):
        if not isinstance(info.exc_value, KeyboardInterrupt):
            report_unraisable(info)

    def again():
        if not handled.is_set():
            os.kill(os.getpid(), signal.SIGINT)

    def interrupt(signum, frame):
        timer = threading.Timer(1.0, again)
        timer.daemon = True
        timer.start()
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, interrupt)
    sys.unraisablehook = unraisable
    try:
        yield handled
    finally:
        handled.set()
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = report_unraisable


def main(argv=None) -> int:
    """Entry point of the ``jaxsv`` console script; returns the exit status."""
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    light = _light_module(sys.argv[1:] if argv is None else list(argv))
    if light is None:  # a light command (inspect) starts without JAX: 0.3 s instead of 3
        import jax

        jax.config.update("jax_enable_x64", True)
        compile_cache.enable()  # a second process loads what the first compiled
    parser, handlers = _parser(light)
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return EXIT_INPUT
    failed, bad = _errors(light is not None)

    set_quiet(a.quiet)
    with _interruptible() as handled:
        return _run(handlers[a.command], a, failed, bad, handled)


def _run(handler, a, failed, bad, handled) -> int:
    """``handler(a)``'s exit status, its errors turned into messages and statuses."""
    try:
        status = handler(a)
    except KeyboardInterrupt:
        handled.set()
        removed = remove_incomplete()
        print("jaxsv: interrupted" + (f"; removed the incomplete {', '.join(map(str, removed))}" if removed else ""),
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except failed as e:
        status = _fail(e, EXIT_FAILED)
    except bad as e:
        status = _fail(e.args[0] if isinstance(e, KeyError) and e.args else e, EXIT_INPUT)
    except OSError as e:
        status = _fail(e if e.errno is None else _os_message(e), EXIT_INPUT)
    except BaseException:
        remove_incomplete()  # an unexpected error: what the command had started is incomplete
        raise
    finished() if status == 0 else remove_incomplete()  # a command keeping its outputs on failure calls finished()
    return status


def _errors(light: bool) -> tuple[tuple, tuple]:
    """The exceptions that mean a failed computation (exit 1) and bad input (exit 2); a light
    command raises no JAX-side ones."""
    from ..units import UnitError

    if light:
        return (Failed,), (InputError, UnitError, ValueError, KeyError)
    from ..analysis.operating_point import OperatingPointError
    from ..faults import FaultError
    from ..parameters import ParameterError
    from ..signals import SignalError
    from ..simulate import SimulationError

    return (SimulationError, OperatingPointError, Failed), (InputError, ParameterError, FaultError, SignalError, UnitError,
                                                           ValueError, KeyError)


def _fail(message, status: int) -> int:
    print(f"jaxsv: error: {message}", file=sys.stderr)
    return status
