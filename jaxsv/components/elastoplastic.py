"""Single-state elastoplastic friction of Dupont, Hayward, Armstrong & Altpeter (IEEE TAC 47(5),
2002), as seed 003 writes it (eqs. 9-11)::

    F_fr = -K_fr z - sigma_1 dz/dt
    dz/dt = x' - alpha(z) |x'| z / z_sl
    alpha = 0 (|z| <= z_st),  sin^2(pi (|z| - z_st) / (2 (z_sl - z_st))) (z_st < |z| < z_sl),  1 (|z| >= z_sl)

``z`` is the bristle (contact) deformation: below ``z_st`` the contact is elastic (presliding,
stiffness ``K_fr``, no drift), between ``z_st`` and ``z_sl`` it yields, at ``z_sl`` it slides with
the force ``K_fr z_sl``. ``alpha`` is C1 in ``z`` (sin^2 has zero slope at both ends); ``|x'|`` is
smoothed over :data:`VELOCITY_WIDTH` so implicit solvers and gradients see a C1 right-hand side.
At rest ``z`` keeps any value inside the sticking band: it is a free integrator of the valve.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import smooth_abs

__all__ = ["ElastoplasticFriction", "VELOCITY_WIDTH"]

VELOCITY_WIDTH = 1e-7  # m/s: smoothing of |x'| (far below any sliding speed of interest)


class ElastoplasticFriction(Section):
    """Contact stiffness, sliding deformation and breakaway ratio of the spool friction."""

    K_fr: jnp.ndarray = parameter("N/m", (0.0, 1e10), "contact (presliding) stiffness K_fr (eq. 9)")
    z_sl: jnp.ndarray = parameter("m", (1e-9, 1e-3), "contact deformation in sliding z_sl (sliding force K_fr z_sl)")
    stick_ratio: jnp.ndarray = parameter("1", (0.0, 0.99), "z_st / z_sl: the elastic share of z_sl (the paper: 1/2)")
    sigma1: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "presliding damping sigma_1 (not in the paper: 0)")

    @property
    def sliding_force(self):
        """Friction force in steady sliding K_fr z_sl [N]."""
        return self.K_fr * self.z_sl

    def alpha(self, z):
        """Stick-slip factor of eq. 11 [-]."""
        z_st = self.stick_ratio * self.z_sl
        r = jnp.clip((jnp.abs(z) - z_st) / (self.z_sl - z_st), 0.0, 1.0)
        return jnp.sin(0.5 * jnp.pi * r) ** 2

    def rate(self, z, v):
        """dz/dt [m/s] at deformation ``z`` [m] and sliding velocity ``v`` [m/s] (eq. 10)."""
        return v - self.alpha(z) * smooth_abs(v, VELOCITY_WIDTH) * z / self.z_sl

    def force(self, z, dz):
        """Friction force on the spool [N] (eq. 9, with the optional presliding damping)."""
        return -self.K_fr * z - self.sigma1 * dz
