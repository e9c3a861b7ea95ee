"""Feedback springs of a two-stage servovalve (seed 000 eq. 5; seed 001 eqs. 2, 6, 11).

Two forms exist (seed 001 Fig. 1):

* the cantilever spring from the flapper to the spool (Moog-type mechanical feedback): its
  ball sits ``arm`` = r + b below the armature pivot, so its deflection is
  ``delta = x_v + arm * theta + offset``; it pushes the spool with ``-K_f delta`` and loads the
  armature with ``-arm K_f delta`` (seed 000: ``K_f (x_m + x_v)`` with ``x_m = (r + b) theta``);
* a centring spring acting directly on the spool, ``-K_s x_v`` (see
  :class:`jaxsv.components.spool.Spool`), which feeds nothing back to the armature.

``offset`` is the ball position error of a deformed spring (FMEA "feedback spring deformed").
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["FeedbackSpring"]


class FeedbackSpring(Section):
    """Cantilever flapper-to-spool feedback spring."""

    Kf: jnp.ndarray = parameter("N/m", (0.0, 1e6), "feedback-spring stiffness at the ball K_f (0 = broken, or no cantilever spring)")
    arm: jnp.ndarray = parameter("m", (1e-3, 0.1), "armature pivot to spring ball, r + b")
    offset: jnp.ndarray = parameter("m", (-1e-3, 1e-3), "unloaded ball position error of a deformed spring")

    def deflection(self, theta, x_v):
        """Spring deflection delta [m]."""
        return x_v + self.arm * theta + self.offset

    def spool_force(self, theta, x_v):
        """Force on the spool [N]."""
        return -self.Kf * self.deflection(theta, x_v)

    def armature_torque(self, theta, x_v):
        """Torque on the armature [N m]."""
        return -self.arm * self.Kf * self.deflection(theta, x_v)
