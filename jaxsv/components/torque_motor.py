"""Permanent-magnet torque motor with its coil electrics, and the armature it drives.

Magnetic model (Merritt, "Hydraulic Control Systems", torque-motor analysis; seed 000
nomenclature): four air gaps of neutral length ``g`` and pole area ``A_g`` at arm ``a`` from the
pivot, a polarising magnetomotive force ``M0`` and ``Nc`` control turns carrying the
differential current ``di``. With the gap reluctance ``R_g = g / (mu0 A_g)`` and armature tip
displacement ``x = a theta``, the fluxes in the gap pairs are::

    phi_1 = (M0 + Nc di) / (2 R_g (1 - x/g)),   phi_2 = (M0 - Nc di) / (2 R_g (1 + x/g))

and the torque is ``T_d = a / (mu0 A_g) * (phi_1^2 - phi_2^2)``. Linearised at the null this is
Merritt's ``T_d = K_t di + K_m theta`` with ``K_t = 2 (a/g) Nc phi_g`` and the magnetic
(negative) spring ``K_m = 4 (a/g)^2 R_g phi_g^2``, ``phi_g = M0 / (2 R_g)``.

Coil electrics, seed 000 eq. 1: ``L_c d(di)/dt = e_g - di R_c / 2 - K_b omega``. The back-EMF
constant is not a free number: energy conservation (electrical power ``K_b omega di`` into the
moving armature equals the mechanical power ``K_t di omega``) fixes ``K_b = K_t``.

Armature, seed 000 eqs. 2-3: ``J_a d(omega)/dt = T_d - T_l - B_a omega`` with the load torque
``T_l`` made of the flexure-tube spring ``K_a theta`` and what the pilot and feedback spring
apply.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

MU0 = 4e-7 * jnp.pi  # H/m, vacuum permeability

__all__ = ["TorqueMotor", "Armature", "MU0"]


class TorqueMotor(Section):
    """Magnetic and electrical parameters of a four-gap permanent-magnet torque motor."""

    arm_a: jnp.ndarray = parameter("m", (1e-3, 0.1), "armature half-length a, pivot to pole-face centre")
    gap_g: jnp.ndarray = parameter("m", (2e-5, 3e-3), "neutral air gap g")
    gap_area: jnp.ndarray = parameter("m^2", (1e-7, 1e-3), "pole-face area A_g of one gap")
    M0: jnp.ndarray = parameter("A", (0.0, 1e4), "polarising magnetomotive force across a gap pair (ampere-turns)")
    Nc: jnp.ndarray = parameter("1", (1.0, 1e5), "effective control turns (control MMF = Nc * di)")
    Rc: jnp.ndarray = parameter("ohm", (0.1, 1e5), "coil resistance R_c of seed 000 eq. 1 (steady di = 2 e_g / R_c)")
    Lc: jnp.ndarray = parameter("H", (1e-5, 100.0), "coil inductance L_c of seed 000 eq. 1")
    i_rated: jnp.ndarray = parameter("A", (1e-5, 10.0), "rated differential current (catalogue value; scales the current state)")

    @property
    def gap_reluctance(self):
        """Reluctance of one neutral gap R_g = g / (mu0 A_g) [A/Wb]."""
        return self.gap_g / (MU0 * self.gap_area)

    @property
    def phi_g(self):
        """Polarising flux per gap at the null [Wb]."""
        return self.M0 / (2.0 * self.gap_reluctance)

    @property
    def Kt(self):
        """Torque constant at the null, 2 (a/g) Nc phi_g [N m/A]."""
        return 2.0 * (self.arm_a / self.gap_g) * self.Nc * self.phi_g

    @property
    def Km(self):
        """Magnetic spring constant at the null, 4 (a/g)^2 R_g phi_g^2 [N m/rad] (destabilising)."""
        return 4.0 * (self.arm_a / self.gap_g) ** 2 * self.gap_reluctance * self.phi_g**2

    def torque(self, di, theta):
        """Nonlinear magnetic torque T_d [N m] at differential current ``di`` [A] and armature
        angle ``theta`` [rad] (positive theta closes gaps 1 and 3)."""
        Rg = self.gap_reluctance
        r = self.arm_a * theta / self.gap_g
        phi1 = (self.M0 + self.Nc * di) / (2.0 * Rg * (1.0 - r))
        phi2 = (self.M0 - self.Nc * di) / (2.0 * Rg * (1.0 + r))
        return self.arm_a / (MU0 * self.gap_area) * (phi1**2 - phi2**2)

    def current_rate(self, di, omega, e_g):
        """d(di)/dt [A/s] from seed 000 eq. 1 at coil voltage ``e_g`` [V] and armature rate
        ``omega`` [rad/s], with K_b = K_t."""
        return (e_g - 0.5 * self.Rc * di - self.Kt * omega) / self.Lc


class Armature(Section):
    """Armature-flapper assembly on its flexure tube (seed 000 eqs. 2-3)."""

    Ja: jnp.ndarray = parameter("kg m^2", (1e-10, 1e-3), "armature-flapper moment of inertia J_a")
    Ba: jnp.ndarray = parameter("N m s/rad", (0.0, 1.0), "armature viscous damping B_a")
    Ka: jnp.ndarray = parameter("N m/rad", (0.0, 1e5), "flexure-tube (centring spring) stiffness K_a (above 1e3: a jammed armature)")

    def angular_acceleration(self, torque, theta, omega):
        """d(omega)/dt [rad/s^2] under the net applied ``torque`` [N m] (motor, pilot, feedback
        spring, stops), with the flexure-tube spring and damping added here."""
        return (torque - self.Ka * theta - self.Ba * omega) / self.Ja
