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

import equinox as eqx
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractController, AbstractSensor
from ..system import State

__all__ = ["SpoolPositionLoop", "DrehsvLVDT", "DrehsvController"]


class SpoolPositionLoop(Section):
    """LVDT lag and controller gains, the same for the four channels."""

    tau_lvdt: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant of each channel")
    command_gain: jnp.ndarray = parameter("m/A", (1e-6, 1.0), "spool reference per bench command G_cmd")
    Kp: jnp.ndarray = parameter("A/m", (0.0, 1e5), "proportional gain: coil current per metre of spool error")
    amp_gain: jnp.ndarray = parameter("V/A", (1e-2, 1e5), "voltage amplifier gain G_amp (coil volts per demanded ampere)")
    i_rated: jnp.ndarray = parameter("A", (1e-5, 10.0), "rated bench command (the spool reference at full travel)")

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


_CHANNELS = 4


class DrehsvLVDT(AbstractSensor):
    """The four-channel LVDT on the spool (section ``loop``) as a part: one state ``y`` of
    shape (4,) [m], signals ``y_1`` ... ``y_4`` [m]."""

    section: str = eqx.field(static=True, default="loop")
    measures = ("x_v",)
    states = {"y": State("m", (_CHANNELS,))}
    output_units = {f"y_{k + 1}": "m" for k in range(_CHANNELS)}

    def scales(self, p, env):
        return {"y": env["x_v"]}

    def rest(self, p, env):
        return {"y": env["x_v"]}

    def derivatives(self, s, measured, p):
        y = s["y"]
        return {"y": getattr(p, self.section).lvdt_rate(y, measured["x_v"])}, {f"y_{k + 1}": y[k] for k in range(_CHANNELS)}


class DrehsvController(AbstractController):
    """The four-channel proportional spool-position controller (section ``loop``, current
    limits from section ``coils``) as a part: input ``current`` (the bench command [A]),
    signals ``y_1`` ... ``y_4`` [m], drive channels ``voltage_1`` ... ``voltage_4`` [V]."""

    section: str = eqx.field(static=True, default="loop")
    limits: str = eqx.field(static=True, default="coils")
    states = {}
    input_units = {"current": "A"}
    measurement_units = {f"y_{k + 1}": "m" for k in range(_CHANNELS)}
    output_units = {f"voltage_{k + 1}": "V" for k in range(_CHANNELS)}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, u, measured, p):
        loop = getattr(p, self.section)
        y = jnp.stack([measured[k] for k in self.measurement_units])
        v = loop.coil_voltage(loop.error(u["current"], y), getattr(p, self.limits).i_max)
        return {}, {k: v[j] for j, k in enumerate(self.output_units)}
