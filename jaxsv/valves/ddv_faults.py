"""Faults of the direct-drive valve (seed 003 sec. 2.2: the five operational states of a coil).

Per coil ``k`` (1..4):

* ``partial_short_<k>``: the fraction of coil k's turns shorted (eqs. 6-7): continuous,
  batchable and differentiable; 0 is the healthy coil to solver tolerance, 1 the total short.
* ``total_short_<k>``: the coil's pins shorted (a discrete failure: the whole coil is one
  shorted loop, its amplifier drives the short).
* ``hardover_<k>``: the amplifier's current feedback failed, its output pinned at ``+V_sat``
  (discrete).
* ``open_circuit_<k>``: the coil wire broken, no current flows (discrete).

and ``friction_increase``: the sliding friction force ``K_fr z_sl`` raised by the fraction
(contamination or wear of the spool-sleeve contact; ``z_sl`` grows, the presliding stiffness
stays).
"""

from __future__ import annotations

from ..components.force_motor import N_COILS
from ..faults import transform_fault


def _add(value, m):
    return value + m


def _towards_one(value, m):
    return value + m * (1.0 - value)


def _disconnect(value, m):
    return value * (1.0 - m)


def _grow(value, m):
    return value * (1.0 + m)


def _faults():
    out = []
    for k in range(1, N_COILS + 1):
        j = k - 1
        out += [
            transform_fault(f"partial_short_{k}", f"fraction of coil {k}'s turns shorted (1: the whole coil)", "1",
                            (0.0, 1.0), {f"coils.short[{j}]": _add}),
            transform_fault(f"total_short_{k}", f"coil {k}'s pins shorted: the whole coil a shorted loop", "1",
                            (0.0, 1.0), {f"coils.short[{j}]": _towards_one}, discrete=True),
            transform_fault(f"hardover_{k}", f"coil {k}'s amplifier output pinned at +V_sat (current feedback failed)", "1",
                            (0.0, 1.0), {f"coils.hardover[{j}]": _towards_one}, discrete=True),
            transform_fault(f"open_circuit_{k}", f"coil {k}'s wire broken: no current flows", "1",
                            (0.0, 1.0), {f"coils.connected[{j}]": _disconnect}, discrete=True),
        ]
    out.append(transform_fault("friction_increase", "sliding friction force of the spool raised by this fraction", "1",
                               (0.0, 10.0), {"friction.z_sl": _grow}))
    return tuple(out)


#: The family's faults, in the order listings show them.
FAULTS = _faults()
