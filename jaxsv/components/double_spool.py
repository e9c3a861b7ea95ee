"""Double-system spool driven by four pistons (seed 002 eqs. 10-18, Table 3).

One spool carries the metering lands of two hydraulic systems (each a four-way valve,
:class:`jaxsv.components.SpoolPorts` with one entry per system) and four pistons of area
``A_P`` (``pi/4 (17.02^2 - 14.93^2) mm^2 = 52.445 mm^2``), one per pilot channel. Channel ``k``
holds the pressures ``P1_k`` (pushing positive) and ``P2_k`` on the two sides of its piston.
Force balance (eq. 18, with the pilot force of eq. 10 summed per channel)::

    m_v x_v'' = A_P sum_k (P1_k - P2_k) - (B_v1 + B_v2 + B_f) x_v' + F_flow + F_friction + F_stops

* ``F_flow``: the steady flow force of every metering edge of both systems (eq. 17 per edge,
  :func:`jaxsv.components.spool.steady_flow_force`), which is ``-K_f x_v`` at no load;
* ``F_friction``: stiction and Coulomb friction, smooth (:func:`jaxsv.physics.stribeck_friction`);
* ``F_stops``: smooth end stops at ``+-x_stop``.

Piston chambers (continuity, Merritt): ``V_1k = V_0 + A_P x_v``, ``V_2k = V_0 - A_P x_v``.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import smooth_stop_force, stribeck_friction
from .spool import steady_flow_force

__all__ = ["DoubleSystemSpool"]


class DoubleSystemSpool(Section):
    """Mechanics of the double-system spool and its four pistons (Table 3, sec. 3.3-3.4)."""

    piston_diameter: jnp.ndarray = parameter("m", (1e-3, 0.1), "piston diameter (sec. 3.3: 17.02 mm)")
    piston_rod_diameter: jnp.ndarray = parameter("m", (0.0, 0.1), "piston rod diameter (sec. 3.3: 14.93 mm)")
    mass: jnp.ndarray = parameter("kg", (1e-4, 10.0), "total mass of spool and four pistons m_v")
    B_viscous: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "viscous friction B_v1 + B_v2 + B_f of eq. 18")
    F_coulomb: jnp.ndarray = parameter("N", (0.0, 1e4), "Coulomb friction force")
    F_stiction: jnp.ndarray = parameter("N", (0.0, 1e4), "stiction (breakaway) force, >= F_coulomb")
    v_stribeck: jnp.ndarray = parameter("m/s", (1e-7, 1.0), "velocity over which the stiction excess decays")
    v_friction: jnp.ndarray = parameter("m/s", (1e-8, 1.0), "velocity below which friction is smoothed to zero")
    Cv: jnp.ndarray = parameter("1", (0.5, 1.0), "velocity coefficient C_v of the metering jets (eq. 14)")
    jet_angle: jnp.ndarray = parameter("rad", (0.0, 1.5707963267948966), "metering jet angle theta of eq. 17")
    V_chamber: jnp.ndarray = parameter("m^3", (1e-9, 1e-4), "oil volume of each piston chamber at the null, passages included")
    x_stop: jnp.ndarray = parameter("m", (1e-5, 0.01), "spool travel to its end stop")
    k_stop: jnp.ndarray = parameter("N/m", (1e3, 1e10), "end-stop contact stiffness")
    c_stop: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "end-stop contact damping")
    stop_width: jnp.ndarray = parameter("m", (1e-9, 1e-4), "length over which the end stop engages")

    @property
    def A_P(self):
        """Pressure area of one piston pi/4 (d_p^2 - d_r^2) [m^2] (eq. 10)."""
        return jnp.pi / 4.0 * (self.piston_diameter**2 - self.piston_rod_diameter**2)

    def chamber_volumes(self, x_v):
        """Volumes (V_1, V_2) [m^3] of each piston's two chambers."""
        return self.V_chamber + self.A_P * x_v, self.V_chamber - self.A_P * x_v

    def flow_force(self, edges, Cd, signs):
        """Steady flow force of both systems' metering edges on the spool [N]."""
        return jnp.sum(steady_flow_force(edges, Cd, self.Cv, self.jet_angle, signs))

    def acceleration(self, x_v, v_v, P1, P2, F_flow):
        """dv/dt [m/s^2] of eq. 18 with the channel pressures ``P1``, ``P2`` [Pa] (arrays, one
        entry per piston) and the flow force [N]."""
        F = (
            self.A_P * jnp.sum(P1 - P2)
            - self.B_viscous * v_v
            + F_flow
            + stribeck_friction(v_v, self.F_coulomb, self.F_stiction, self.v_stribeck, self.v_friction)
            + smooth_stop_force(x_v, v_v, self.x_stop, self.k_stop, self.c_stop, self.stop_width)
        )
        return F / self.mass
