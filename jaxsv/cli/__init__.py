"""The ``jaxsv`` command line.

Each subcommand lives in its own module of this package and offers ``add_parser(subparsers)``
returning ``{command: run}`` with ``run(args) -> int``; :data:`COMMANDS` lists them in the order
``--help`` shows them. Packages built on jaxsv add theirs through the entry-point group
:data:`PLUGIN_GROUP`.
Errors print one line, ``jaxsv: error: ...``, and exit non-zero (2 for bad input, 1 for a
failed computation); no file is written then, and an existing file is never replaced without
``--overwrite``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .. import compile_cache
from .common import EXIT_FAILED, EXIT_INPUT, InputError

__all__ = ["main", "COMMANDS"]

COMMANDS = ["simulate", "frequency", "static", "listings"]
"""Subcommand modules of this package, in help order."""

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


PLUGIN_GROUP = "jaxsv.commands"
"""Entry-point group through which other packages add subcommands (the ``identification``
package adds ``inspect``, ``fit`` and ``example-data``) without jaxsv importing them."""


def _plugin_modules():
    from importlib.metadata import entry_points

    return [ep.load() for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name)]


def _parser():
    top = argparse.ArgumentParser(prog="jaxsv", description=_DESCRIPTION, epilog=_EPILOG,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    handlers = {}
    modules = [importlib.import_module(f"{__name__}.{name}") for name in COMMANDS] + _plugin_modules()
    for module in modules:
        for command, run in module.add_parser(sub).items():
            handlers[command] = run
    return top, handlers


def main(argv=None) -> int:
    """Entry point of the ``jaxsv`` console script; returns the exit status."""
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    import jax

    jax.config.update("jax_enable_x64", True)
    compile_cache.enable()  # a second process loads what the first compiled
    parser, handlers = _parser()
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return EXIT_INPUT
    from ..analysis.operating_point import OperatingPointError
    from ..faults import FaultError
    from ..parameters import ParameterError
    from ..signals import SignalError
    from ..simulate import SimulationError
    from ..units import UnitError

    try:
        return handlers[a.command](a)
    except (SimulationError, OperatingPointError) as e:
        print(f"jaxsv: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except (InputError, ParameterError, FaultError, SignalError, UnitError, FileExistsError, FileNotFoundError,
            ValueError, KeyError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"jaxsv: error: {msg}", file=sys.stderr)
        return EXIT_INPUT
