"""Position sensor: LVDT with demodulator lag (seed 000 eq. 12):
``tau de_p/dt = K_LVDT x_p - e_p``."""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["LVDT"]


class LVDT(Section):
    """First-order LVDT position transducer."""

    K_lvdt: jnp.ndarray = parameter("V/m", (1e-3, 1e6), "LVDT gain K_LVDT")
    tau: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant tau_LVDT")

    def voltage_rate(self, e_p, x_p):
        """de_p/dt [V/s] at ram position ``x_p`` [m]."""
        return (self.K_lvdt * x_p - e_p) / self.tau
