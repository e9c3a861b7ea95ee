"""Packages whose names load on first use (PEP 562), so that a command needing no JAX
(``jaxsv inspect``) starts without importing it."""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Mapping

__all__ = ["lazy_package"]


def lazy_package(name: str, names: Mapping[str, tuple], submodules=()) -> None:
    """Make the package ``name`` load ``names`` (name -> ``(submodule, attribute)``) and its
    ``submodules`` when first used. A name spelt like the submodule it comes from (the function
    ``jaxsv.simulate`` of ``jaxsv/simulate.py``) stays that name: the import system's binding of
    the submodule to the package is ignored (the submodule stays in ``sys.modules``)."""
    module = sys.modules[name]

    def load(attr):
        sub, what = names[attr]
        return getattr(importlib.import_module(f"{name}.{sub}"), what)

    class Package(types.ModuleType):
        def __getattr__(self, attr):
            if attr in submodules:
                return importlib.import_module(f"{name}.{attr}")
            if attr in names:
                value = self.__dict__[attr] = load(attr)
                return value
            raise AttributeError(f"module {name!r} has no attribute {attr!r}")

        def __dir__(self):
            return sorted(set(self.__dict__) | set(submodules) | set(names))

    for attr, (sub, _) in names.items():
        if attr == sub:
            setattr(Package, attr, property(lambda self, attr=attr: load(attr), lambda self, value: None))
    module.__class__ = Package
