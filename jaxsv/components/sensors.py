"""Position sensor: LVDT with demodulator lag (seed 000 eq. 12):
``tau de_p/dt = K_LVDT x_p - e_p``."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractSensor

__all__ = ["LVDT", "LVDTSensor"]


class LVDT(Section):
    """First-order LVDT position transducer."""

    K_lvdt: jnp.ndarray = parameter("V/m", (1e-3, 1e6), "LVDT gain K_LVDT")
    tau: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant tau_LVDT")

    def voltage_rate(self, e_p, x_p):
        """de_p/dt [V/s] at ram position ``x_p`` [m]."""
        return (self.K_lvdt * x_p - e_p) / self.tau


class LVDTSensor(AbstractSensor):
    """The LVDT of section ``section`` (an :class:`LVDT`) on the state ``measures`` (the ram
    position ``x_p``), as a part: its output voltage ``e_p`` [V] is its one state (eq. 12),
    scaled by ``K_LVDT`` times the measured state's scale."""

    section: str = eqx.field(static=True, default="lvdt")
    state: str = eqx.field(static=True, default="x_p")
    signal: str = eqx.field(static=True, default="e_p")

    @property
    def measures(self):
        return (self.state,)

    @property
    def states(self):
        return {self.signal: "V"}

    @property
    def output_units(self):
        return {self.signal: "V"}

    def scales(self, p, env):
        return {self.signal: getattr(p, self.section).K_lvdt * env[self.state]}

    def rest(self, p, env):
        return {self.signal: 0.0}

    def derivatives(self, s, measured, p):
        e = s[self.signal]
        return {self.signal: getattr(p, self.section).voltage_rate(e, measured[self.state])}, {self.signal: e}
