"""Four-way spool valve metering (seed 000 eq. 13, generalised as in Merritt's spool-valve
analysis).

Four metering edges, each a sharp-edged orifice of area gradient ``w`` (port width) whose
opening is the spool position beyond its lap:

========  ==================  ====================
edge      opening h [m]       pressure drop [Pa]
========  ==================  ====================
P -> A    x_v - lap_PA        Ps - P_A
A -> T    -x_v - lap_AT       P_A - Pr
P -> B    -x_v - lap_PB       Ps - P_B
B -> T    x_v - lap_BT        P_B - Pr
========  ==================  ====================

A positive lap is an overlap, a negative one an underlap (a worn edge grows underlap). The
opening is smoothed over ``edge_radius`` (a real edge is rounded), and each edge flows as a
regularised orifice (:func:`jaxsv.physics.orifice_flow`, area ``w h``, hydraulic diameter
``2 h``) plus laminar leakage through the radial clearance ``c_r``
(:func:`jaxsv.physics.laminar_gap_flow`) over the length ``|h| + l_0``: the covered land when
the edge is closed; when it opens, the clearance no longer forms a path of its own and its share
fades the same way (a modelling choice: it keeps the open-edge flow the orifice law's). The
length ``l_0 = 32 c_r / (12 pi)`` makes a zero-lap valve at the null leak exactly Merritt's
critical-centre value ``Q_l = pi w c_r^2 Ps / (32 mu)`` in total.

Conventions: ``Q_A`` flows out of port A into the load, ``Q_B`` flows from the load back into
port B (seed 000 eqs. 10-11), so steady flow through a leak-free load has ``Q_A = Q_B``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import laminar_gap_flow, orifice_flow, smooth_abs, smooth_pos

__all__ = ["SpoolPorts", "EdgeFlows"]

_EDGE_SIGN = (1.0, -1.0, -1.0, 1.0)  # d(opening)/d(x_v) of edges PA, AT, PB, BT


class EdgeFlows(NamedTuple):
    """Per-edge quantities of the four metering edges, ordered (PA, AT, PB, BT)."""

    Q: tuple  # flow in the direction of the pressure drop [m^3/s]
    area: tuple  # open metering area [m^2]
    dp: tuple  # pressure drop [Pa]

    @property
    def Q_A(self):
        """Flow out of control port A [m^3/s]."""
        return self.Q[0] - self.Q[1]

    @property
    def Q_B(self):
        """Flow into control port B from the load [m^3/s]."""
        return self.Q[3] - self.Q[2]

    @property
    def Q_supply(self):
        """Flow drawn from the supply by the power stage [m^3/s]."""
        return self.Q[0] + self.Q[2]

    @property
    def Q_return(self):
        """Flow returned to tank by the power stage [m^3/s]."""
        return self.Q[1] + self.Q[3]


class SpoolPorts(Section):
    """Metering geometry of a four-way spool valve and its control-port volumes."""

    w: jnp.ndarray = parameter("m", (1e-4, 0.2), "metering-port area gradient (port width) w")
    Cd: jnp.ndarray = parameter("1", (0.1, 1.0), "metering discharge coefficient C_d")
    lap_PA: jnp.ndarray = parameter("m", (-1e-3, 1e-3), "lap of edge P->A (+ overlap, - underlap)")
    lap_AT: jnp.ndarray = parameter("m", (-1e-3, 1e-3), "lap of edge A->T (+ overlap, - underlap)")
    lap_PB: jnp.ndarray = parameter("m", (-1e-3, 1e-3), "lap of edge P->B (+ overlap, - underlap)")
    lap_BT: jnp.ndarray = parameter("m", (-1e-3, 1e-3), "lap of edge B->T (+ overlap, - underlap)")
    c_r: jnp.ndarray = parameter("m", (1e-8, 5e-5), "spool-sleeve radial clearance c_r")
    edge_radius: jnp.ndarray = parameter("m", (1e-8, 5e-5), "metering-edge rounding: width over which an edge opens")
    Re_cr: jnp.ndarray = parameter("1", (1.0, 1e3), "critical jet Reynolds number of the metering orifices")
    V_port: jnp.ndarray = parameter("m^3", (1e-9, 1e-3), "oil volume of each control port up to a blocking plate (blocked-port tests)")

    def openings(self, x_v):
        """Signed geometric openings (h_PA, h_AT, h_PB, h_BT) [m]; negative = covered."""
        return (x_v - self.lap_PA, -x_v - self.lap_AT, -x_v - self.lap_PB, x_v - self.lap_BT)

    def edges(self, x_v, P_A, P_B, Ps, Pr, oil) -> EdgeFlows:
        """Flows, areas and pressure drops of the four edges at spool position ``x_v`` [m]."""
        l0 = 32.0 * self.c_r / (12.0 * jnp.pi)
        drops = (Ps - P_A, P_A - Pr, Ps - P_B, P_B - Pr)
        Q, A = [], []
        for h, dp in zip(self.openings(x_v), drops):
            h_open = smooth_pos(h, self.edge_radius)
            area = self.w * h_open
            turbulent = orifice_flow(self.Cd, area, 2.0 * h_open, dp, oil.rho, oil.nu, self.Re_cr)
            land = smooth_abs(h, self.edge_radius) + l0
            Q.append(turbulent + laminar_gap_flow(self.w, self.c_r, land, dp, oil.mu))
            A.append(area)
        return EdgeFlows(tuple(Q), tuple(A), drops)

    @staticmethod
    def edge_signs():
        """d(opening)/d(x_v) of the edges (PA, AT, PB, BT): the direction each edge opens."""
        return _EDGE_SIGN
