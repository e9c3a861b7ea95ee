"""Moving-iron torque motor built from its magnetic circuit with a permanent magnet, and its
coils (seed 002 eqs. 1-5, Table 1).

Magnetic circuit. The neutral working gap has the reluctance ``R_0 = l_g / (mu_0 A_g)``
(eq. 1); an armature tip deflection ``x = l theta`` closes gaps 1 and 3 and opens 2 and 4:
``R_1 = R_0 (1 - x/l_g)``, ``R_2 = R_0 (1 + x/l_g)`` (eq. 2). The magnet's polarising MMF is
``E_0 = l_p B_ri / mu_p`` with the recoil permeability ``mu_p = (B_ri - B_mi) / |H_mc|`` of its
straight demagnetisation line through (0, B_ri) and (H_mc, B_mi) (eq. 4; the two forms of eq. 4
agree on this line). Eq. 3 writes the MMF balance of the two gap paths; we keep the magnet's
own internal reluctance ``R_m = l_p / (mu_p A_p)`` in the polarising loop, which the paper's
AMESim magnet element has (it is why Table 1 gives the magnet area ``A_p``)::

    R_1 phi_13 - R_2 phi_24 = N di                       (eq. 3, control loop)
    R_m (phi_13 + phi_24) + R_1 phi_13 + R_2 phi_24 = E_0 (eq. 3 with the magnet reluctance)

``R_m = 0`` is eq. 3 as printed (it would put 2.5 T in a 15 mm^2 gap). The torque is
``T_d = l / (mu_0 A_g) (phi_13^2 - phi_24^2)`` (eq. 5). Linearised at the null this is Merritt's
``T_d = K_t di + K_m theta`` with ``K_t = 2 (l / l_g) N phi_g`` and
``K_m = 4 (l / l_g)^2 R_0 phi_g^2``, ``phi_g = E_0 / (2 (R_m + R_0))``.

Coils: one per torque motor, each its own resistance, inductance and turns (arrays of shape
``(4,)``, named ``coils.R[2]``). A voltage amplifier drives coil ``k`` (Merritt's coil equation, seed 000
eq. 1)::

    L_k di_k/dt = c_k (u_k - K_b,k omega_k) - R_k i_k

with ``K_b = K_t`` by energy conservation and ``c_k`` in [0, 1] the coil's connection: 1
connected, 0 disconnected (the current decays through the coil's own L/R and no voltage
reaches it); values between are the differentiable path between the two.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter
from .torque_motor import MU0

__all__ = ["MagneticCircuit", "Coils"]


class MagneticCircuit(Section):
    """Air gaps, armature arm and permanent magnet of one torque motor (Table 1)."""

    gap: jnp.ndarray = parameter("m", (2e-5, 3e-3), "initial working air gap l_g (Table 1)")
    pole_area: jnp.ndarray = parameter("m^2", (1e-7, 1e-3), "pole-face area A_g of one gap (Table 1)")
    arm: jnp.ndarray = parameter("m", (1e-3, 0.1), "armature arm l, pivot to pole-face centre (eq. 5)")
    magnet_length: jnp.ndarray = parameter("m", (1e-4, 0.2), "permanent-magnet element length l_p (Table 1)")
    magnet_area: jnp.ndarray = parameter("m^2", (1e-7, 1e-2), "permanent-magnet effective area A_p (Table 1)")
    B_remanent: jnp.ndarray = parameter("T", (0.01, 2.0), "remanent induction B_ri (Table 1)")
    H_coercive: jnp.ndarray = parameter("A/m", (-2e6, -1.0), "minimum coercive field H_mc (Table 1)")
    B_minimum: jnp.ndarray = parameter("T", (0.0, 2.0), "minimum induction B_mi at H_mc (Table 1)")

    @property
    def R0(self):
        """Reluctance of one neutral working gap, eq. 1 [A/Wb]."""
        return self.gap / (MU0 * self.pole_area)

    @property
    def mu_p(self):
        """Recoil permeability of the magnet (B_ri - B_mi) / |H_mc| [H/m]."""
        return (self.B_remanent - self.B_minimum) / jnp.abs(self.H_coercive)

    @property
    def E0(self):
        """Polarising magnetomotive force l_p B_ri / mu_p, eq. 4 [A]."""
        return self.magnet_length * self.B_remanent / self.mu_p

    @property
    def Rm(self):
        """Internal reluctance of the magnet l_p / (mu_p A_p) [A/Wb]."""
        return self.magnet_length / (self.mu_p * self.magnet_area)

    @property
    def phi_g(self):
        """Polarising flux per gap pair at the null E_0 / (2 (R_m + R_0)) [Wb]."""
        return self.E0 / (2.0 * (self.Rm + self.R0))

    def Kt(self, turns):
        """Torque constant at the null 2 (l / l_g) N phi_g [N m/A] for ``turns`` N."""
        return 2.0 * (self.arm / self.gap) * turns * self.phi_g

    @property
    def Km(self):
        """Magnetic (negative) spring at the null 4 (l / l_g)^2 R_0 phi_g^2 [N m/rad]."""
        return 4.0 * (self.arm / self.gap) ** 2 * self.R0 * self.phi_g**2

    def fluxes(self, mmf_control, theta):
        """Gap-path fluxes (phi_13, phi_24) [Wb] of eq. 3 with the magnet reluctance, at the
        control MMF ``N di`` [A] and armature angle ``theta`` [rad]."""
        r = self.arm * theta / self.gap
        R1, R2, Rm = self.R0 * (1.0 - r), self.R0 * (1.0 + r), self.Rm
        # [[Rm + R1, Rm + R2], [R1, -R2]] (phi_13, phi_24) = (E0, N di), by Cramer's rule
        det = -(Rm + R1) * R2 - (Rm + R2) * R1
        phi13 = (-R2 * self.E0 - (Rm + R2) * mmf_control) / det
        phi24 = ((Rm + R1) * mmf_control - R1 * self.E0) / det
        return phi13, phi24

    def torque(self, mmf_control, theta):
        """Electromagnetic torque T_d of eq. 5 [N m] (positive theta closes gaps 1 and 3)."""
        phi13, phi24 = self.fluxes(mmf_control, theta)
        return self.arm / (MU0 * self.pole_area) * (phi13**2 - phi24**2)


class Coils(Section):
    """Per-coil electrics of the four torque motors: each leaf has one entry per coil."""

    turns: jnp.ndarray = parameter("1", (1.0, 1e5), "turns N of each coil (Table 1)", shape=(4,))
    R: jnp.ndarray = parameter("ohm", (0.1, 1e5), "internal resistance of each coil (Table 1)", shape=(4,))
    L: jnp.ndarray = parameter("H", (1e-5, 100.0), "inductance of each coil", shape=(4,))
    connected: jnp.ndarray = parameter("1", (0.0, 1.0), "connection of each coil: 1 connected, 0 disconnected (open circuit)", shape=(4,))
    i_max: jnp.ndarray = parameter("A", (1e-5, 10.0), "current limit of each coil's amplifier", shape=(4,))

    def inductance_from_circuit(self, circuit: MagneticCircuit):
        """Inductance N^2 / (2 R_0) of each coil on the gap-dominated control-flux path [H]
        (the control flux N di / R_0 of eq. 3 links the coil over the two gap pairs in series)."""
        return self.turns**2 / (2.0 * circuit.R0)

    def current_rate(self, i, u, omega, circuit: MagneticCircuit):
        """di/dt [A/s] of each coil at amplifier voltage ``u`` [V] and armature rate ``omega``
        [rad/s], with the back-EMF constant K_b = K_t."""
        back_emf = circuit.Kt(self.turns) * omega
        return (self.connected * (u - back_emf) - self.R * i) / self.L
