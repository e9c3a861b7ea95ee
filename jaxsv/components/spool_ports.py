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

:class:`GeometricSpoolPorts` (the two-stage family) takes the null region from the edge geometry
instead: the radial clearance, the corner radius and the laps set the passage at each edge,
and a laminar-turbulent law in resistances meters it (see that class); no smoothing width sets a
figure at the null of a rounded edge. DREHSV and DDV keep :class:`SpoolPorts` (their parameter files are
calibrated to it).

Conventions: ``Q_A`` flows out of port A into the load, ``Q_B`` flows from the load back into
port B (seed 000 eqs. 10-11), so steady flow through a leak-free load has ``Q_A = Q_B``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import laminar_gap_flow, orifice_flow, resistance_flow, smooth_abs, smooth_pos

__all__ = ["SpoolPorts", "GeometricSpoolPorts", "EdgeFlows"]

_KINK = 1.0 / 64.0
"""Width of the one smoothed kink of :class:`GeometricSpoolPorts` (where the rounded corner
meets the covered land, h = -R) as a fraction of ``c_r + R``."""

_EDGE_SIGN = (1.0, -1.0, -1.0, 1.0)  # d(opening)/d(x_v) of edges PA, AT, PB, BT


def _edge_axis(per_edge):
    """The four edges' values (PA, AT, PB, BT) as one array, edges along a new leading axis
    (parameters of any shape broadcast against it): the edge laws then run as one set of
    vectorised operations instead of four scalar ones (single solves: about 15 % fewer
    kernels and time per right-hand side)."""
    return jnp.stack(jnp.broadcast_arrays(*per_edge))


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
        h, dp = _edge_axis(self.openings(x_v)), _edge_axis(drops)
        h_open = smooth_pos(h, self.edge_radius)
        area = self.w * h_open
        turbulent = orifice_flow(self.Cd, area, 2.0 * h_open, dp, oil.rho, oil.nu, self.Re_cr)
        land = smooth_abs(h, self.edge_radius) + l0
        return EdgeFlows(tuple(turbulent + laminar_gap_flow(self.w, self.c_r, land, dp, oil.mu)), tuple(area), drops)

    @staticmethod
    def edge_signs():
        """d(opening)/d(x_v) of the edges (PA, AT, PB, BT): the direction each edge opens."""
        return _EDGE_SIGN


class GeometricSpoolPorts(SpoolPorts):
    """Four-way spool metering whose null region follows from the edge geometry (Merritt
    ch. 5, the practical critical-centre valve with radial clearance).

    Each edge is a slit of width ``w`` between the sleeve's sharp port corner and the spool's
    metering corner, rounded with radius ``R = edge_radius``, across the radial clearance
    ``c = c_r``. At signed geometric opening ``h`` (table of :class:`SpoolPorts`) the smallest
    passage is the distance from the sleeve corner to the rounded corner::

        gap  = sqrt((h + R)^2 + (c + R)^2) - R     (h >= -R; = c below)
        land = max(-h - R, 0)                      (covered land length)

    (``sqrt(h^2 + c^2)`` for a sharp corner, ``h`` for a sharp corner without clearance,
    ``(sqrt 2 - 1) R`` for a rounded one at ``h = c = 0``). The land is a laminar annular gap
    ``R_land = 12 mu land / (w c^3)`` (Merritt ch. 3, flow between parallel plates) in series
    with the slit, metered by the laminar-turbulent blend of :func:`jaxsv.physics.orifice_flow`
    (:func:`jaxsv.physics.resistance_flow`, the same law in resistances)::

        Q = dp / (R_land + (R_lam^4 + R_turb^2 dp^2)^(1/4))
        R_lam = Re_cr mu / (4 C_d^2 w gap^2),   R_turb = rho / (2 (C_d w gap)^2)

    ``R_lam`` of the slit is the laminar limit of :func:`jaxsv.physics.orifice_flow` (area
    ``w gap``, hydraulic diameter ``2 gap``: the jet Reynolds number ``2 Q / (w nu)`` reaches
    ``Re_cr`` where the laminar and turbulent laws meet); with ``Re_cr = 128 C_d^2 / pi`` it is
    the Stokes flow through a slit in a thin wall, ``pi w gap^2 dp / (32 mu)``, from which
    Merritt's critical-centre null leakage ``pi w c^2 Ps / (32 mu)`` follows.

    Limits: a sharp edge without clearance (``c, R -> 0``) meters ``C_d w h sqrt(2 dp / rho)``
    (seed 000 eq. 13) short by less than the fraction ``a^4 / 4``, ``a = Re_cr mu / (4 C_d h
    sqrt(rho dp / 2))`` (``a = 1 um / h`` at 100 bar in MIL-H-5606 at 40 C), and a covered edge
    closes; an overlapped edge leaks ``w c^3 dp / (12 mu (land + l_0))`` in the laminar limit,
    ``l_0 = Re_cr c / (48 C_d^2)``. The kink at ``h = -R`` is smoothed over ``(c + R) / 64``:
    no figure at the null depends on it when ``R > 0``; with sharp corners the null slopes are
    the mean of the one-sided ones.
    """

    edge_radius: jnp.ndarray = parameter("m", (0.0, 5e-5), "corner radius R of the spool's metering edges (0: sharp)")

    def passage(self, h):
        """Smallest slit ``gap`` and covered ``land`` length [m] of an edge at opening ``h`` [m]."""
        R, c = self.edge_radius, self.c_r
        width = _KINK * (c + R)
        s = smooth_pos(h + R, width)
        return jnp.sqrt(s * s + (c + R) ** 2) - R, smooth_pos(-h - R, width)

    def edges(self, x_v, P_A, P_B, Ps, Pr, oil) -> EdgeFlows:
        """Flows, slit areas ``w gap`` (a covered edge keeps ``w c_r``; they set the steady flow
        force) and pressure drops of the four edges at spool position ``x_v`` [m]."""
        drops = (Ps - P_A, P_A - Pr, Ps - P_B, P_B - Pr)
        cdw = self.Cd * self.w
        h, dp = _edge_axis(self.openings(x_v)), _edge_axis(drops)
        gap, land = self.passage(h)
        r_lam = self.Re_cr * oil.mu / (4.0 * self.Cd * cdw * gap * gap)
        r_turb = oil.rho / (2.0 * (cdw * gap) ** 2)
        Q = resistance_flow(r_lam, r_turb, dp, 12.0 * oil.mu * land / (self.w * self.c_r**3))
        return EdgeFlows(tuple(Q), tuple(self.w * gap), drops)
