"""Double-acting, double-ended piston actuator (seed 000 eqs. 8-11; Merritt's valve-controlled
piston).

::

    dx_p/dt = v_p
    M_p dv_p/dt = A_p (P_A - P_B) - B_p v_p - F_L + F_stops
    dP_A/dt = beta / (V_p0 + A_p x_p) * (Q_A - A_p v_p - C_ip (P_A - P_B) - C_ep P_A)
    dP_B/dt = beta / (V_p0 - A_p x_p) * (A_p v_p - Q_B + C_ip (P_A - P_B) - C_ep P_B)

``Q_A`` is the valve flow into chamber A and ``Q_B`` the flow out of chamber B back to the
valve. ``beta`` is the fluid's effective bulk modulus at each chamber's own pressure. Smooth end
stops at ``+-stroke`` keep a runaway ram inside the cylinder.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import chamber_pressure_rate, smooth_stop_force

__all__ = ["Actuator"]


class Actuator(Section):
    """Piston, ram and chamber parameters."""

    Ap: jnp.ndarray = parameter("m^2", (1e-6, 1.0), "piston effective area A_p")
    Mp: jnp.ndarray = parameter("kg", (1e-3, 1e5), "piston, ram and load mass M_p")
    Bp: jnp.ndarray = parameter("N s/m", (0.0, 1e7), "piston viscous friction B_p")
    Vp0: jnp.ndarray = parameter("m^3", (1e-8, 1.0), "volume of each chamber at the null, lines included V_p0")
    Cip: jnp.ndarray = parameter("m^3/(s Pa)", (0.0, 1e-9), "internal (cross-piston) leakage coefficient C_ip")
    Cep: jnp.ndarray = parameter("m^3/(s Pa)", (0.0, 1e-9), "external leakage coefficient C_ep")
    stroke: jnp.ndarray = parameter("m", (1e-4, 10.0), "half stroke: ram travel to its end stop")
    k_stop: jnp.ndarray = parameter("N/m", (1e3, 1e12), "end-stop contact stiffness")
    c_stop: jnp.ndarray = parameter("N s/m", (0.0, 1e8), "end-stop contact damping")
    stop_width: jnp.ndarray = parameter("m", (1e-9, 1e-2), "length over which the end stop engages")

    def derivatives(self, x_p, v_p, P_A, P_B, Q_A, Q_B, F_L, oil):
        """(dx_p, dv_p, dP_A, dP_B) of seed 000 eqs. 8-11 with load force ``F_L`` [N]."""
        F_stop = smooth_stop_force(x_p, v_p, self.stroke, self.k_stop, self.c_stop, self.stop_width)
        dv = (self.Ap * (P_A - P_B) - self.Bp * v_p - F_L + F_stop) / self.Mp
        leak_i = self.Cip * (P_A - P_B)
        dPA = chamber_pressure_rate(oil.beta(P_A), self.Vp0 + self.Ap * x_p, Q_A - leak_i - self.Cep * P_A, self.Ap * v_p)
        dPB = chamber_pressure_rate(oil.beta(P_B), self.Vp0 - self.Ap * x_p, -Q_B + leak_i - self.Cep * P_B, -self.Ap * v_p)
        return v_p, dv, dPA, dPB
