"""Faults: named, bounded transformations of a parameter set.

A fault is data, not code paths: ``apply_fault(params, "nozzle_clog_left", 0.3)`` returns new
parameters (here nozzle 1 with 70 % of its diameter). Magnitudes are plain numbers in the
fault's unit, so a grid of faults is a vmapped array of magnitudes and a fault magnitude can be
differentiated and estimated::

    batch = jax.vmap(lambda m: apply_fault(p, "nozzle_clog_left", m))(jnp.linspace(0, 0.9, 10))

Each valve family lists its faults in its record (:class:`jaxsv.family.Family`, ``faults``);
:func:`list_faults` gives each fault's meaning, unit and range. A magnitude of 0 is always the
healthy valve (:func:`jaxsv.family.register_family` checks that the bounds contain it).

A fault may carry its failure mode and effects analysis (:class:`FMEA`: effect, criticality,
failure rate per flight hour, source); :func:`fmea_prior` turns it into a prior rate for ranking
fault hypotheses, :func:`fmea_entry` builds it from a table given row by row.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import numpy as np

from . import parameters as P

__all__ = [
    "FMEA",
    "FMEARow",
    "fmea_entry",
    "fmea_prior",
    "fmea_priors",
    "Fault",
    "FaultError",
    "list_faults",
    "get_fault",
    "apply_fault",
    "apply_faults",
    "scaling_fault",
    "additive_fault",
    "transform_fault",
]


class FaultError(ValueError):
    """An unknown fault, or a magnitude outside the fault's range."""


class FMEA(NamedTuple):
    """A fault's entry in a failure mode and effects analysis (FMEA) table.

    A failure mode that the table lists under several effects (seed 000 Table 1: upstream
    orifice clogging and a deformed feedback spring cause a gain change *or* a null shift) holds
    all of them in ``effect``, and its ``failure_rate_per_fh`` is the *sum* of those rows'
    ranges: the mode occurs if it occurs with any of its effects, so its rate is not lower than
    that of one row (the hull of the ranges would give it a lower geometric mean than a mode
    listed once). This reads each row's rate as the rate of each mode in it, which the table
    does not say in words.

    Attributes:
        effect: the effect(s) on the valve, one string per table row, e.g. ``("null shift",)``.
        criticality: the table's criticality, e.g. ``"minor"``.
        failure_rate_per_fh: (low, high) occurrence rate per flight hour.
        source: where the data come from, e.g. ``"seed 000 Table 1"``.
        table_fault: the failure mode as the table names it, e.g. ``"Nozzle orifice clogging"``.
        dispatch_impact: the table's dispatchability impact (``None``: not given).
        share: the fraction of the mode's rate that falls to this fault: 0.5 for each of a
            symmetric pair (left and right nozzle) that the table names as one mode.
        note: any assumption made in attributing the entry to the fault.
    """

    effect: tuple[str, ...]
    criticality: str
    failure_rate_per_fh: tuple[float, float]
    source: str
    table_fault: str = ""
    dispatch_impact: bool | None = None
    share: float = 1.0
    note: str = ""


class FMEARow(NamedTuple):
    """One row of an FMEA table: an effect, its criticality and rate, and the failure modes
    (the table's names) that cause it."""

    effect: str
    criticality: str
    failure_rate_per_fh: tuple[float, float]
    modes: tuple[str, ...]
    dispatch_impact: bool | None = None


def fmea_entry(rows, mode: str, source: str, *, share: float = 1.0, note: str = "") -> FMEA:
    """The :class:`FMEA` of failure mode ``mode`` from a table given as :class:`FMEARow` s:
    every row naming it contributes its effect, and the rates add up (see :class:`FMEA`)."""
    hits = [r for r in rows if mode in r.modes]
    if not hits:
        raise ValueError(f"{mode!r} is in no row of the table ({source})")
    crit = tuple(dict.fromkeys(r.criticality for r in hits))
    impacts = {r.dispatch_impact for r in hits}
    return FMEA(
        effect=tuple(r.effect for r in hits),
        criticality=" / ".join(crit),
        failure_rate_per_fh=(sum(r.failure_rate_per_fh[0] for r in hits), sum(r.failure_rate_per_fh[1] for r in hits)),
        source=source,
        table_fault=mode,
        dispatch_impact=impacts.pop() if len(impacts) == 1 else None,
        share=share,
        note=note,
    )


def fmea_prior(fault) -> float | None:
    """Prior occurrence rate per flight hour of a :class:`Fault` (or an :class:`FMEA`): the
    geometric mean of its rate range times its share; ``None`` for a fault without FMEA data.

    For a Bayesian ranking of fault hypotheses over one flight hour this is the prior
    probability of each fault (the rates are far below one, so rate and probability agree)."""
    fmea = fault.fmea if isinstance(fault, Fault) else fault
    if fmea is None:
        return None
    lo, hi = fmea.failure_rate_per_fh
    return float(fmea.share * np.sqrt(lo * hi))


def fmea_priors(params_or_family) -> dict[str, float]:
    """:func:`fmea_prior` of every fault of a family that has FMEA data, by fault name."""
    return {f.name: fmea_prior(f) for f in list_faults(params_or_family) if f.fmea is not None}


class Fault(NamedTuple):
    """A named, bounded parameter transformation.

    Attributes:
        name: registry key, e.g. ``"nozzle_clog_left"``.
        description: what physically happens.
        unit: unit of the magnitude (SI, or ``"1"`` for fractions).
        bounds: (low, high) range of the magnitude; 0 (healthy) lies inside.
        apply: ``(params, magnitude) -> params``; pure, differentiable in ``magnitude``.
        parameters: dotted names of the parameters it changes.
        fmea: its failure mode and effects data (:class:`FMEA`), or ``None`` where the source
            table does not list it.
        discrete: ``True`` for a failure that is either absent or complete (a coil
            disconnected): only ``0`` and the upper bound are physical, and a diagnosis
            evaluates it at its upper bound instead of fitting a magnitude.
        search_start: for a fault whose model turns stiff away from 0 (Coulomb friction: every
            trial step far out is slow or fails), the one fraction of its range a diagnosis
            searches from, instead of its usual starts; ``None`` for the usual starts.
    """

    name: str
    description: str
    unit: str
    bounds: tuple[float, float]
    apply: Callable[[Any, Any], Any]
    parameters: tuple[str, ...]
    fmea: FMEA | None = None
    discrete: bool = False
    search_start: float | None = None


def _faults(params_or_family) -> dict[str, Fault]:
    from .family import FamilyError, get_family

    try:
        return get_family(params_or_family).fault_table()
    except FamilyError as e:
        raise FaultError(str(e)) from None


def list_faults(params_or_family) -> list[Fault]:
    """The faults of a parameter set's family (or a family name): its record's ``faults``."""
    return list(_faults(params_or_family).values())


def get_fault(params_or_family, name: str) -> Fault:
    """The fault ``name`` of the family, or a :class:`FaultError` naming the valid ones."""
    faults = _faults(params_or_family)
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


def transform_fault(name: str, description: str, unit: str, bounds, changes: Mapping[str, Callable[[Any, Any], Any]],
                    *, fmea: FMEA | None = None, discrete: bool = False, search_start: float | None = None) -> Fault:
    """A fault that maps each named parameter (optionally indexed, ``coils.R[2]``) by its own
    rule: ``changes`` is ``{dotted name: (value, m) -> new value}``; each rule must return
    ``value`` at ``m = 0`` and be differentiable in ``m``; ``discrete``, ``search_start`` see
    :class:`Fault`."""
    changes = dict(changes)

    def apply(params, m):
        for n, rule in changes.items():
            params = P.replace(params, n, rule(P.get(params, n), m))
        return params

    return Fault(name, description, unit, tuple(bounds), apply, tuple(changes), fmea, discrete, search_start)


def scaling_fault(name: str, description: str, parameter_names: tuple[str, ...], bounds=(0.0, 1.0), *,
                  fmea: FMEA | None = None, discrete: bool = False) -> Fault:
    """A fault that removes the fraction ``m`` of parameters: ``value -> value * (1 - m)``."""
    return transform_fault(name, description, "1", bounds, {n: _scale_down for n in parameter_names}, fmea=fmea,
                           discrete=discrete)


def additive_fault(name: str, description: str, parameter_name: str, unit: str, bounds, *,
                   fmea: FMEA | None = None, search_start: float | None = None) -> Fault:
    """A fault that adds its magnitude to one parameter: ``value -> value + m``."""
    return transform_fault(name, description, unit, bounds, {parameter_name: _add}, fmea=fmea, search_start=search_start)


def _scale_down(value, m):
    return value * (1.0 - m)


def _add(value, m):
    return value + m
