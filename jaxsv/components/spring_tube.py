"""Armature-flapper assembly on a spring tube, without feedback rod (seed 002 eqs. 6-9,
Table 2).

Two degrees of freedom per armature: the angle ``theta`` and the horizontal displacement
``x_g`` of the armature centre. The spring tube is a clamped beam of length ``L`` and bending
stiffness ``E I`` whose free end sits ``d_1`` below the armature centre, so it deflects by
``x_t = x_g + d_1 theta`` and turns by ``theta``; its end force and moment are eq. 6::

    (F_tube, tau_tube) = E I [[12/L^3, -6/L^2], [-6/L^2, 4/L]] (x_t, theta)

The nozzles sit ``d_2`` below the armature centre, so the flapper moves by
``x_f = x_g + d_2 theta`` between them, and the net nozzle force ``F_L`` (eq. 7) loads both
coordinates. Equations of motion (eq. 8)::

    J theta'' = T_d - b_r theta' - (tau_tube + d_1 F_tube) + d_2 F_L
    m x_g''   = -b_t x_g' - F_tube + F_L

The moment ``d_1 F_tube`` of the tube force about the armature centre is the term eq. 8 leaves
out: with it the stiffness matrix is the symmetric ``T^T K T`` of a conservative spring
(``T`` maps ``(x_g, theta)`` to ``(x_t, theta)``). The static rotational stiffness, with the
centre free to slide, is ``E I / L`` either way; only the fast translational mode differs.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["SpringTubeArmature"]


class SpringTubeArmature(Section):
    """Mass, inertia, damping and spring-tube geometry of one armature (Table 2)."""

    mass: jnp.ndarray = parameter("kg", (1e-5, 1.0), "armature mass m (Table 2)")
    J: jnp.ndarray = parameter("kg m^2", (1e-10, 1e-3), "armature moment of inertia J (Table 2)")
    tube_length: jnp.ndarray = parameter("m", (1e-4, 0.1), "spring-tube length L (Table 2)")
    E: jnp.ndarray = parameter("Pa", (1e9, 1e12), "Young's modulus of the spring tube (Table 2)")
    I: jnp.ndarray = parameter("m^4", (1e-16, 1e-9), "second moment of area of the spring-tube section")  # noqa: E741
    d1: jnp.ndarray = parameter("m", (0.0, 0.1), "armature centre to the spring-tube end d_1 (Table 2)")
    d2: jnp.ndarray = parameter("m", (1e-4, 0.1), "armature centre to the nozzle axis d_2 (Table 2)")
    b_r: jnp.ndarray = parameter("N m s/rad", (0.0, 1.0), "rotational damping b_r (Table 2)")
    b_t: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "translational damping b_t (Table 2)")

    def tube_loads(self, theta, x_g):
        """Spring-tube end force and moment (F_tube [N], tau_tube [N m]) of eq. 6."""
        EI, L = self.E * self.I, self.tube_length
        x_t = x_g + self.d1 * theta
        F = EI * (12.0 * x_t / L**3 - 6.0 * theta / L**2)
        tau = EI * (-6.0 * x_t / L**2 + 4.0 * theta / L)
        return F, tau

    @property
    def rotational_stiffness(self):
        """Static stiffness of theta with the centre free to slide, E I / L [N m/rad]."""
        return self.E * self.I / self.tube_length

    def flapper(self, theta, x_g):
        """Flapper displacement between the nozzles x_g + d_2 theta [m]."""
        return x_g + self.d2 * theta

    def accelerations(self, theta, omega, x_g, v_g, T_d, F_nozzle):
        """(d omega/dt [rad/s^2], d v_g/dt [m/s^2]) of eq. 8 under the motor torque ``T_d``
        [N m] and the net nozzle force ``F_nozzle`` [N] on the flapper (positive along x_f)."""
        F, tau = self.tube_loads(theta, x_g)
        domega = (T_d - self.b_r * omega - (tau + self.d1 * F) + self.d2 * F_nozzle) / self.J
        dv = (-self.b_t * v_g - F + F_nozzle) / self.mass
        return domega, dv
