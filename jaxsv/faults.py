"""Faults: named, bounded transformations of a parameter set.

A fault is data, not code paths: ``apply_fault(params, "nozzle_clog_left", 0.3)`` returns new
parameters (here nozzle 1 with 70 % of its diameter). Magnitudes are plain numbers in the
fault's unit, so a grid of faults is a vmapped array of magnitudes and a fault magnitude can be
differentiated and estimated::

    batch = jax.vmap(lambda m: apply_fault(p, "nozzle_clog_left", m))(jnp.linspace(0, 0.9, 10))

Each valve family registers its faults with :func:`register_fault`; :func:`list_faults` gives
each fault's meaning, unit and range. A magnitude of 0 is always the healthy valve.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import numpy as np

from . import parameters as P

__all__ = [
    "Fault",
    "FaultError",
    "register_fault",
    "list_faults",
    "get_fault",
    "apply_fault",
    "apply_faults",
    "scaling_fault",
    "additive_fault",
]


class FaultError(ValueError):
    """An unknown fault, or a magnitude outside the fault's range."""


class Fault(NamedTuple):
    """A named, bounded parameter transformation.

    Attributes:
        name: registry key, e.g. ``"nozzle_clog_left"``.
        description: what physically happens.
        unit: unit of the magnitude (SI, or ``"1"`` for fractions).
        bounds: (low, high) range of the magnitude; 0 (healthy) lies inside.
        apply: ``(params, magnitude) -> params``; pure, differentiable in ``magnitude``.
        parameters: dotted names of the parameters it changes.
    """

    name: str
    description: str
    unit: str
    bounds: tuple[float, float]
    apply: Callable[[Any, Any], Any]
    parameters: tuple[str, ...]


_REGISTRY: dict[str, dict[str, Fault]] = {}


def register_fault(family: str, fault: Fault) -> Fault:
    """Add ``fault`` to the registry of valve family ``family`` (e.g. ``"two_stage"``)."""
    lo, hi = fault.bounds
    if not lo <= 0.0 <= hi:
        raise ValueError(f"fault {fault.name!r}: bounds {fault.bounds} must contain 0 (healthy)")
    _REGISTRY.setdefault(family, {})[fault.name] = fault
    return fault


def _family(params_or_family) -> str:
    if isinstance(params_or_family, str):
        return params_or_family
    family = getattr(params_or_family, "family", None)
    if family is None:
        raise FaultError(f"{type(params_or_family).__name__} is not a jaxsv parameter set")
    return family


def list_faults(params_or_family) -> list[Fault]:
    """The faults registered for a parameter set's family (or a family name)."""
    return list(_REGISTRY.get(_family(params_or_family), {}).values())


def get_fault(params_or_family, name: str) -> Fault:
    """The fault ``name`` of the family, or a :class:`FaultError` naming the valid ones."""
    faults = _REGISTRY.get(_family(params_or_family), {})
    if name not in faults:
        raise FaultError(f"unknown fault {name!r}; faults of this valve are {sorted(faults)}")
    return faults[name]


def apply_fault(params, name: str, magnitude):
    """``params`` with fault ``name`` of the given magnitude applied.

    Concrete magnitudes are checked against the fault's range; traced ones (inside ``vmap`` or
    a fit) are not, so bound them by the search's own transform.
    """
    fault = get_fault(params, name)
    if not isinstance(magnitude, jax.core.Tracer):
        m = np.asarray(magnitude, dtype=float)
        lo, hi = fault.bounds
        if not np.all(np.isfinite(m)) or np.any(m < lo) or np.any(m > hi):
            raise FaultError(
                f"fault {name!r}: magnitude {m if m.ndim else float(m):g}{_u(fault.unit)} is outside "
                f"its range [{lo:g}, {hi:g}]{_u(fault.unit)} ({fault.description})"
            )
    return fault.apply(params, magnitude)


def _u(unit: str) -> str:
    return "" if unit == "1" else f" {unit}"


def apply_faults(params, faults: Mapping[str, Any]):
    """Apply several faults in turn: ``apply_faults(p, {"nozzle_clog_left": 0.2, ...})``."""
    for name, magnitude in faults.items():
        params = apply_fault(params, name, magnitude)
    return params


def scaling_fault(name: str, description: str, parameter_names: tuple[str, ...], bounds=(0.0, 1.0)) -> Fault:
    """A fault that removes the fraction ``m`` of parameters: ``value -> value * (1 - m)``."""

    def apply(params, m):
        for n in parameter_names:
            params = P.replace(params, n, P.get(params, n) * (1.0 - m))
        return params

    return Fault(name, description, "1", bounds, apply, tuple(parameter_names))


def additive_fault(name: str, description: str, parameter_name: str, unit: str, bounds) -> Fault:
    """A fault that adds its magnitude to one parameter: ``value -> value + m``."""

    def apply(params, m):
        return P.replace(params, parameter_name, P.get(params, parameter_name) + m)

    return Fault(name, description, unit, bounds, apply, (parameter_name,))
