"""The identification subcommands of ``jaxsv``, added through the ``jaxsv.commands`` entry
point (jaxsv never imports this package): ``inspect`` (how a bench file reads), ``fit``
(physical parameters from bench data), ``diagnose`` (which fault, how big), ``example-data``
(bench files to try them on)."""

from __future__ import annotations

from . import diagnose, example_data, fit, inspect

LIGHT = ("inspect",)
"""Commands whose parser and run import no JAX (``jaxsv`` starts them without it)."""


def add_parser(sub) -> dict:
    handlers = {}
    for module in (inspect, fit, diagnose, example_data):
        handlers.update(module.add_parser(sub))
    return handlers
