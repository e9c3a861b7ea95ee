"""Electrical spool-position loop of the DREHSV: a four-channel LVDT on the spool and a
controller that drives each torque-motor coil from its own LVDT channel (seed 002 sec. 2 and
3.4, Fig. 8: "displacement sensor, PID controller").

The paper gives neither the sensor dynamics nor the gains; the structure is:

* LVDT channel ``k``: first-order demodulator lag, ``tau dy_k/dt = x_v - y_k`` (seed 000
  eq. 12 in metres of spool);
* controller channel ``k``: reference ``x_ref = G_cmd c`` from the bench command ``c`` [A],
  error ``e_k = x_ref - y_k``, current demand ``i_k = K_p e_k`` limited smoothly to the
  amplifier's ``+-i_max,k`` (``i_max tanh(i / i_max)``), and a voltage amplifier
  ``u_k = G_amp i_k`` onto the coil.

The controller is proportional: the paper's clogged nozzle shifts the static curves
(sec. 4.2, "the zero bias value increases"), which an integral action would cancel.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["SpoolPositionLoop"]


class SpoolPositionLoop(Section):
    """LVDT lag and controller gains, the same for the four channels."""

    tau_lvdt: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant of each channel")
    command_gain: jnp.ndarray = parameter("m/A", (1e-6, 1.0), "spool reference per bench command G_cmd")
    Kp: jnp.ndarray = parameter("A/m", (0.0, 1e5), "proportional gain: coil current per metre of spool error")
    amp_gain: jnp.ndarray = parameter("V/A", (1e-2, 1e5), "voltage amplifier gain G_amp (coil volts per demanded ampere)")

    def lvdt_rate(self, y, x_v):
        """dy/dt [m/s] of each LVDT channel at spool position ``x_v`` [m]."""
        return (x_v - y) / self.tau_lvdt

    def error(self, command, y):
        """Spool error of each channel e_k = G_cmd c - y_k [m]."""
        return self.command_gain * command - y

    def coil_voltage(self, e, i_max):
        """Amplifier voltage of each coil [V] from its error ``e`` [m], the current demand
        limited to ``i_max`` [A]."""
        return self.amp_gain * i_max * jnp.tanh(self.Kp * e / i_max)
