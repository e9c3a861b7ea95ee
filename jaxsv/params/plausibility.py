"""Geometry a real two-stage valve cannot have, though every value lies in its own range.

Each parameter's bounds (``jaxsv.parameters.info``) are checked alone; a fit may still reach a
set whose parts do not fit together. :func:`implausible` names such combinations, so a
fit's report can say so instead of calling the set a converged result.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["CONSTRAINTS", "Constraint", "implausible"]


class Constraint(NamedTuple):
    """``name <= factor * limit`` between two geometry parameters; ``why`` the physics,
    ``text`` the report's line (formatted with ``value`` and ``bound``, both times ``scale``)."""

    name: str
    factor: float
    limit: str
    why: str
    scale: float
    text: str


CONSTRAINTS = (
    Constraint("ports.w", math.pi, "spool.d_spool", "a full-periphery port is at most the spool circumference wide "
               "(Merritt sec. 5.2)", 1e3, "port width ports.w = {value:.3g} mm exceeds the spool circumference pi d_spool = "
               "{bound:.3g} mm ({ratio:.3g}x)"),
    *(c for side in ("1", "2") for c in (
        Constraint(f"pilot.D0{side}", 1.0, f"pilot.DN{side}", "the upstream orifice and the nozzle's curtain split the supply "
                   "pressure (seed 000 eq. 3-4); an orifice wider than the nozzle bore puts the pilot pressure near supply", 1e3,
                   f"upstream orifice pilot.D0{side} = {{value:.3g}} mm is wider than the nozzle pilot.DN{side} = {{bound:.3g}} mm "
                   "({ratio:.3g}x)"),
        Constraint("pilot.xf0", 0.25, f"pilot.DN{side}", "a curtain area pi DN xf0 beyond the bore area pi DN^2 / 4: the bore, "
                   "not the flapper, meters", 1e6, f"null gap pilot.xf0 = {{value:.3g}} um exceeds a quarter of the nozzle "
                   f"diameter pilot.DN{side} / 4 = {{bound:.3g}} um: the flapper no longer throttles the nozzle"))),
)
"""The geometry constraints :func:`implausible` checks and a fit enforces
(:func:`identification.free.free_parameters`)."""


def _get(params, name):
    obj = params
    for part in name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return np.asarray(obj, dtype=float)


def implausible(params) -> list[str]:
    """One line per implausible combination of geometry in ``params`` (empty: none found).
    Parameter sets without the parts a check reads are not checked for it."""
    out = []
    for c in CONSTRAINTS:
        v, lim = _get(params, c.name), _get(params, c.limit)
        if v is not None and lim is not None and np.any(v > c.factor * lim):
            out.append(c.text.format(value=float(np.max(v)) * c.scale, bound=c.factor * float(np.max(lim)) * c.scale,
                                     ratio=float(np.max(v / (c.factor * lim)))))
    nc = _get(params, "torque_motor.Nc")
    if nc is not None and np.any(nc < 20):
        out.append(f"coil turns torque_motor.Nc = {float(np.min(nc)):.3g}: torque-motor coils have hundreds to thousands of turns")
    return list(dict.fromkeys(out))
