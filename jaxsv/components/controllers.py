"""Loop-closure electronics: the proportional controller of seed 000 eq. 14 and a PID.

Proportional (eq. 14): ``e_g = K_i V_ref - K_p e_p``.

PID: the same proportional path plus an integral of that error and a derivative of the
measurement (no derivative kick on reference steps), filtered with time constant ``tau_D``::

    e = K_i V_ref - K_p e_p
    e_g = e + K_I z + K_D (-K_p e_p - y_d) / tau_D,   dz/dt = e,   dy_d/dt = (-K_p e_p - y_d) / tau_D

With ``K_I = K_D = 0`` the PID equals the proportional controller.

As parts of a :class:`jaxsv.ClosedLoop`: :class:`Proportional` (no states) and :class:`PID`
(states ``pid_integral`` [V s] and ``pid_filter`` [V]), both on a :class:`Controller` section,
reading a sensor voltage and driving a coil-voltage channel.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractController

__all__ = ["Controller", "Proportional", "PID"]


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


class Proportional(AbstractController):
    """The proportional controller (eq. 14) of section ``section`` as a loop part: input
    ``reference`` V_ref [V], sensor signal ``measurement`` e_p [V], drive channel ``drive`` e_g [V]."""

    section: str = eqx.field(static=True, default="controller")
    measurement: str = eqx.field(static=True, default="e_p")
    drive: str = eqx.field(static=True, default="voltage")

    @property
    def states(self):
        return {}

    @property
    def input_units(self):
        return {"reference": "V"}

    @property
    def measurement_units(self):
        return {self.measurement: "V"}

    @property
    def output_units(self):
        return {self.drive: "V"}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, u, measured, p):
        return {}, {self.drive: getattr(p, self.section).proportional(u["reference"], measured[self.measurement])}


class PID(Proportional):
    """The PID of section ``section`` as a loop part (the module docstring's equations), with
    the proportional controller's channels; states scaled by the measurement's scale."""

    @property
    def states(self):
        return {"pid_integral": "V s", "pid_filter": "V"}

    def scales(self, p, env):
        e = env[self.measurement]
        return {"pid_integral": e * 1e-2, "pid_filter": getattr(p, self.section).K_p * e}

    def rest(self, p, env):
        return {"pid_integral": 0.0, "pid_filter": 0.0}

    def derivatives(self, s, u, measured, p):
        e_g, dz, dy = getattr(p, self.section).pid(u["reference"], measured[self.measurement], s["pid_integral"], s["pid_filter"])
        return {"pid_integral": dz, "pid_filter": dy}, {self.drive: e_g}
