"""Spool of the direct-drive valve with its centring spring (seed 003 eq. 8), and its electrical
spool-position loop (sec. 4.2, Fig. 11: "simple proportional controls").

Spool, eq. 8 with the end stops: ``m_s x'' + C_s x' + K_s x = F_m + F_fr + F_stop``; the flow
force is left out as in the paper's model (validated "without flow regulation", sec. 3.2).

Loop, one lane per coil (quadruplex electronics, Fig. 1): LVDT channel ``tau dy_k/dt = x - y_k``
(seed 000 eq. 12 in metres of spool), current command ``i_com,k = i_max tanh(K_p e_k / i_max)``
with ``e_k = G_cmd c - y_k`` for the bench command ``c`` [A]: the proportional law limited
smoothly to the coil's maximum current.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractController
from ..physics import smooth_stop_force

__all__ = ["DirectDriveSpool", "DirectDriveLoop", "DirectDriveController"]


class DirectDriveSpool(Section):
    """Moving mass, damping, centring spring and end stops (eq. 8)."""

    mass: jnp.ndarray = parameter("kg", (1e-4, 10.0), "spool and armature moving mass m_s")
    C_s: jnp.ndarray = parameter("N s/m", (0.0, 1e6), "linear damping C_s (viscous friction, spring internal damping)")
    K_s: jnp.ndarray = parameter("N/m", (1.0, 1e8), "centring spring stiffness K_s")
    x_max: jnp.ndarray = parameter("m", (1e-5, 0.01), "spool travel to its end stop")
    k_stop: jnp.ndarray = parameter("N/m", (1e3, 1e10), "end-stop contact stiffness")
    c_stop: jnp.ndarray = parameter("N s/m", (0.0, 1e5), "end-stop contact damping")
    stop_width: jnp.ndarray = parameter("m", (1e-9, 1e-4), "length over which the end stop engages")

    def acceleration(self, x, v, F_m, F_fr):
        """x'' [m/s^2] of eq. 8 with the magnetic and friction forces [N]."""
        F_stop = smooth_stop_force(x, v, self.x_max, self.k_stop, self.c_stop, self.stop_width)
        return (F_m + F_fr + F_stop - self.C_s * v - self.K_s * x) / self.mass


class DirectDriveLoop(Section):
    """LVDT lag and proportional gain of the spool-position loop (one value for the four lanes)."""

    tau_lvdt: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant of each lane")
    command_gain: jnp.ndarray = parameter("m/A", (1e-6, 1.0), "spool reference per bench command G_cmd")
    Kp: jnp.ndarray = parameter("A/m", (0.0, 1e6), "proportional gain: coil current command per metre of spool error")
    i_rated: jnp.ndarray = parameter("A", (1e-5, 10.0), "rated bench command (the spool reference at full travel)")

    def lvdt_rate(self, y, x):
        """dy/dt [m/s] of each LVDT lane at spool position ``x`` [m]."""
        return (x - y) / self.tau_lvdt

    def current_commands(self, command, y, i_max):
        """Coil current command of each lane [A] for the bench command ``command`` [A]."""
        return i_max * jnp.tanh(self.Kp * (self.command_gain * command - y) / i_max)


_LANES = 4


class DirectDriveController(AbstractController):
    """The four-lane proportional spool controller (section ``loop``, current limit from section
    ``coils``) as a part: input ``current`` [A], signals ``y_1`` ... ``y_4`` [m], drive channels
    ``current_1`` ... ``current_4`` [A] (the coil amplifiers' commands)."""

    section: str = eqx.field(static=True, default="loop")
    limits: str = eqx.field(static=True, default="coils")
    states = {}
    input_units = {"current": "A"}
    measurement_units = {f"y_{k + 1}": "m" for k in range(_LANES)}
    output_units = {f"current_{k + 1}": "A" for k in range(_LANES)}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, u, measured, p):
        loop = getattr(p, self.section)
        y = jnp.stack([measured[k] for k in self.measurement_units])
        i = loop.current_commands(u["current"], y, getattr(p, self.limits).i_max)
        return {}, {k: i[j] for j, k in enumerate(self.output_units)}
