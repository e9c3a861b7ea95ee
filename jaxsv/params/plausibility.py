"""Geometry a real two-stage valve cannot have, though every value lies in its own range.

Each parameter's bounds (``jaxsv.parameters.info``) are checked alone; a fit may still reach a
set whose parts do not fit together. :func:`implausible` names such combinations, so a
fit's report can say so instead of calling the set a converged result.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["implausible"]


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
    w, d = _get(params, "ports.w"), _get(params, "spool.d_spool")
    if w is not None and d is not None and np.any(w > math.pi * d):
        # Merritt sec. 5.2: a full-periphery port is at most the spool circumference wide
        out.append(f"port width ports.w = {float(np.max(w)) * 1e3:.3g} mm exceeds the spool circumference pi d_spool = "
                   f"{math.pi * float(np.max(d)) * 1e3:.3g} mm ({float(np.max(w / (math.pi * d))):.3g}x)")
    xf = _get(params, "pilot.xf0")
    for side in ("1", "2"):
        d0, dn = _get(params, f"pilot.D0{side}"), _get(params, f"pilot.DN{side}")
        if d0 is not None and dn is not None and np.any(d0 > dn):
            # the upstream orifice and the nozzle's curtain split the supply pressure (seed 000
            # eq. 3-4); an orifice wider than the nozzle bore puts the pilot pressure near supply
            out.append(f"upstream orifice pilot.D0{side} = {float(np.max(d0)) * 1e3:.3g} mm is wider than the nozzle "
                       f"pilot.DN{side} = {float(np.max(dn)) * 1e3:.3g} mm ({float(np.max(d0 / dn)):.3g}x)")
        if xf is not None and dn is not None and np.any(xf > dn / 4):
            # curtain area pi DN xf0 beyond the bore area pi DN^2 / 4: the bore, not the flapper, meters
            out.append(f"null gap pilot.xf0 = {float(np.max(xf)) * 1e6:.3g} um exceeds a quarter of the nozzle diameter "
                       f"pilot.DN{side} / 4 = {float(np.max(dn)) * 1e6 / 4:.3g} um: the flapper no longer throttles the nozzle")
    nc = _get(params, "torque_motor.Nc")
    if nc is not None and np.any(nc < 20):
        out.append(f"coil turns torque_motor.Nc = {float(np.min(nc)):.3g}: torque-motor coils have hundreds to thousands of turns")
    return list(dict.fromkeys(out))
