"""Faults of the double-redundancy valve (seed 002 sec. 4.2-4.4).

* ``coil_cut_<k>`` (k = 1..4): coil k disconnected (sec. 4.4, Tables 4-5): its connection
  ``coils.connected[k-1]`` falls by the magnitude; 1 is the open circuit (a discrete failure,
  evaluated at 1 in a diagnosis), values between are the differentiable path to it. Any
  combination is a dict of several.
* ``nozzle_clog_left_<s>`` / ``nozzle_clog_right_<s>`` (s = 1, 2): the left (P1 side) or right
  nozzle of both bridges of hydraulic system s clogged, its diameter reduced by the fraction
  (sec. 4.2 clogs "the left nozzle" by 10 and 20 %): contamination is carried by a system's oil,
  so it reaches the two bridges that system feeds.
* ``edge_wear_<s>``: the throttling edges of system s worn back by the magnitude [m] (sec. 4.3:
  12 and 22 um): every lap of ``ports_<s>`` recedes, so the underlap grows.
* ``system_lost_<s>``: hydraulic system s loses the fraction of its supply pressure, power stage
  and pilot bridges alike (sec. 4.4, the redundancy of the power stage).
"""

from __future__ import annotations

from ..faults import scaling_fault, transform_fault
from .drehsv import CHANNEL_SYSTEM, N_CHANNELS, N_SYSTEMS

_LAPS = ("lap_PA", "lap_AT", "lap_PB", "lap_BT")


def _disconnect(connected, m):
    return connected * (1.0 - m)


def _recede(lap, m):
    return lap - m  # the edge moves back by m: more underlap


def _channels_of(system: int) -> tuple[int, ...]:
    """1-based coil numbers fed by hydraulic system ``system`` (1-based)."""
    return tuple(k + 1 for k in range(N_CHANNELS) if CHANNEL_SYSTEM[k] == system - 1)


def _faults():
    out = [
        transform_fault(f"coil_cut_{k}", f"coil {k} disconnected (open circuit at 1): its torque motor gives no torque",
                        "1", (0.0, 1.0), {f"coils.connected[{k - 1}]": _disconnect}, discrete=True)
        for k in range(1, N_CHANNELS + 1)
    ]
    for s in range(1, N_SYSTEMS + 1):
        for side, dn in (("left", "DN1"), ("right", "DN2")):
            out.append(scaling_fault(
                f"nozzle_clog_{side}_{s}",
                f"{side} nozzle of the bridges of hydraulic system {s} (coils {_channels_of(s)}) clogged: "
                "diameter reduced by this fraction",
                tuple(f"pilot_{k}.{dn}" for k in _channels_of(s)), bounds=(0.0, 0.95)))
        out.append(transform_fault(
            f"edge_wear_{s}", f"throttling edges of hydraulic system {s} worn back by this length (underlap grows)",
            "m", (0.0, 5e-5), {f"ports_{s}.{lap}": _recede for lap in _LAPS}))
        out.append(scaling_fault(
            f"system_lost_{s}", f"hydraulic system {s} loses this fraction of its supply pressure (power stage and pilot)",
            (f"supply{s}.pressure", f"pilot_supply{s}.pressure"), bounds=(0.0, 0.99)))
    return tuple(out)


#: The family's faults, in the order listings show them.
FAULTS = _faults()
