"""Second-stage spool: mass, damping, springs, flow forces, friction and end stops
(seed 000 eqs. 4-7; seed 001 eqs. 5-10; Merritt's spool-valve flow-force analysis).

Force balance::

    M_v dv/dt = (P1 - P2) A_v - B_v v + F_feedback - K_s x_v + F_steady + F_transient
                + F_friction + F_stops

* ``(P1 - P2) A_v``: pilot pressures on the spool ends (area ``pi d^2 / 4``);
* ``K_s``: a centring spring acting directly on the spool (seed 001's "direct" type);
* steady flow force, per metering edge ``2 C_d C_v cos(theta_j) A_i |dp_i|``, always tending to
  close that edge (Merritt; jet angle 69 deg for a sharp edge with small radial clearance);
* transient flow force as a damping ``(L2 - L1) C_d w sqrt(rho (Ps - Pr - |P_L|)) v`` (Merritt;
  seed 001's ``(L_2 - L_1) C_q W sqrt(P_s rho)`` term of D_6), positive damping length
  stabilising;
* Coulomb friction (slide binding) smoothed with tanh;
* smooth stiff end stops at ``+-xv_max``.

Spool end chambers (seed 000 eqs. 6-7): ``V_1 = V_v0 + A_v x_v``, ``V_2 = V_v0 - A_v x_v``.
Setting ``jet_angle`` to 90 deg and ``damping_length`` to 0 removes the flow forces, as in
seed 000 eq. 5.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import coulomb_friction, smooth_abs, smooth_pos, smooth_stop_force
from .spool_ports import EdgeFlows

__all__ = ["Spool", "steady_flow_force"]


def steady_flow_force(edges: EdgeFlows, Cd, Cv, jet_angle, signs):
    """Steady (Bernoulli) flow force on a spool [N] (Merritt; seed 002 eq. 17 per edge):
    ``-sum_i s_i 2 C_d C_v cos(theta_j) A_i |dp_i|``, each edge's jet tending to close it
    (``signs``: d(opening)/d(x_v) of each edge)."""
    k = 2.0 * Cd * Cv * jnp.cos(jet_angle)
    return -k * sum(s * a * smooth_abs(dp, 1e3) for s, a, dp in zip(signs, edges.area, edges.dp))


class Spool(Section):
    """Spool mechanics and flow-force coefficients."""

    d_spool: jnp.ndarray = parameter("m", (5e-4, 0.05), "spool end diameter (end area A_v = pi d^2 / 4)")
    Mv: jnp.ndarray = parameter("kg", (1e-5, 1.0), "spool mass M_v")
    Bv: jnp.ndarray = parameter("N s/m", (0.0, 1e4), "spool viscous friction B_v")
    Ks: jnp.ndarray = parameter("N/m", (0.0, 1e7), "centring spring acting directly on the spool K_s (0 for a cantilever-feedback valve)")
    Vv0: jnp.ndarray = parameter("m^3", (1e-10, 1e-4), "volume of each spool end chamber at the null V_v0")
    xv_max: jnp.ndarray = parameter("m", (1e-5, 0.02), "spool travel to its end stop")
    k_stop: jnp.ndarray = parameter("N/m", (1e3, 1e10), "end-stop contact stiffness")
    c_stop: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "end-stop contact damping")
    stop_width: jnp.ndarray = parameter("m", (1e-9, 1e-4), "length over which the end stop engages")
    F_coulomb: jnp.ndarray = parameter("N", (0.0, 1e4), "Coulomb friction force (slide binding)")
    v_friction: jnp.ndarray = parameter("m/s", (1e-8, 1.0), "velocity below which Coulomb friction is smoothed")
    Cv: jnp.ndarray = parameter("1", (0.5, 1.0), "velocity coefficient of the metering jets C_v")
    jet_angle: jnp.ndarray = parameter("rad", (0.0, 1.5707963267948966), "metering jet angle theta_j (pi/2 removes the steady flow force)")
    damping_length: jnp.ndarray = parameter("m", (-0.05, 0.05), "transient flow-force damping length L2 - L1 (0 removes it)")

    @property
    def Av(self):
        """Spool end area [m^2]."""
        return jnp.pi * self.d_spool**2 / 4.0

    def chamber_volumes(self, x_v):
        """Volumes (V_1, V_2) [m^3] of the spool end chambers (seed 000 eqs. 6-7)."""
        return self.Vv0 + self.Av * x_v, self.Vv0 - self.Av * x_v

    def steady_flow_force(self, edges: EdgeFlows, Cd, signs):
        """Steady (Bernoulli) flow force on the spool [N] (:func:`steady_flow_force`)."""
        return steady_flow_force(edges, Cd, self.Cv, self.jet_angle, signs)

    def transient_flow_force(self, v_v, P_A, P_B, Ps, Pr, Cd, w, rho):
        """Transient flow force on the spool [N], as a damping (Merritt)."""
        drop = smooth_pos(Ps - Pr - smooth_abs(P_A - P_B, 1e3), 1e3) + 1.0  # Pa; floor keeps sqrt' finite
        return -self.damping_length * Cd * w * jnp.sqrt(rho * drop) * v_v

    def acceleration(self, x_v, v_v, P1, P2, F_feedback, F_flow):
        """dv/dt [m/s^2] given the feedback-spring force and the flow forces [N]."""
        F = (
            (P1 - P2) * self.Av
            - self.Bv * v_v
            + F_feedback
            - self.Ks * x_v
            + F_flow
            + coulomb_friction(v_v, self.F_coulomb, self.v_friction)
            + smooth_stop_force(x_v, v_v, self.xv_max, self.k_stop, self.c_stop, self.stop_width)
        )
        return F / self.Mv
