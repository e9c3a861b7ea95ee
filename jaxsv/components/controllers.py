"""Loop-closure electronics: the proportional controller of seed 000 eq. 14 and a PID.

Proportional (eq. 14): ``e_g = K_i V_ref - K_p e_p``.

PID: the same proportional path plus an integral of that error and a derivative of the
measurement (no derivative kick on reference steps), filtered with time constant ``tau_D``::

    e = K_i V_ref - K_p e_p
    e_g = e + K_I z + K_D (-K_p e_p - y_d) / tau_D,   dz/dt = e,   dy_d/dt = (-K_p e_p - y_d) / tau_D

With ``K_I = K_D = 0`` the PID equals the proportional controller.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["Controller"]


class Controller(Section):
    """Gains of the loop-closure amplifier (voltage in, coil voltage out)."""

    K_i: jnp.ndarray = parameter("V/V", (0.0, 1e6), "reference gain K_i (seed 000 eq. 14)")
    K_p: jnp.ndarray = parameter("V/V", (0.0, 1e6), "feedback gain K_p (seed 000 eq. 14)")
    K_I: jnp.ndarray = parameter("1/s", (0.0, 1e6), "integral gain (PID only)", default=0.0)
    K_D: jnp.ndarray = parameter("s", (0.0, 1e3), "derivative gain (PID only)", default=0.0)
    tau_D: jnp.ndarray = parameter("s", (1e-7, 10.0), "derivative filter time constant (PID only)", default=1e-3)

    def proportional(self, v_ref, e_p):
        """Coil voltage e_g [V] of seed 000 eq. 14."""
        return self.K_i * v_ref - self.K_p * e_p

    def pid(self, v_ref, e_p, z, y_d):
        """(e_g [V], dz/dt [V], dy_d/dt [V/s]) of the PID."""
        e = self.proportional(v_ref, e_p)
        rate = (-self.K_p * e_p - y_d) / self.tau_D
        return e + self.K_I * z + self.K_D * rate, e, rate
