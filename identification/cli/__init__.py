"""The identification subcommands of ``jaxsv``, added through the ``jaxsv.commands`` entry
point (jaxsv never imports this package): ``inspect`` (how a bench file reads), ``fit``
(physical parameters from bench data), ``example-data`` (bench files to try it on)."""

from __future__ import annotations

from . import example_data, fit, inspect


def add_parser(sub) -> dict:
    handlers = {}
    for module in (inspect, fit, example_data):
        handlers.update(module.add_parser(sub))
    return handlers
