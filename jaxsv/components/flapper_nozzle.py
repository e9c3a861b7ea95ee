"""Double nozzle-flapper pilot stage (Merritt, flapper-nozzle valve analysis; seed 000 eqs. 6-7,
seed 001 eqs. 2-4).

Supply oil enters each pilot chamber ``i`` through a fixed upstream orifice of diameter
``D0_i`` and leaves through its nozzle (diameter ``DN_i``) across the curtain area
``pi DN_i x_i`` between nozzle and flapper. Positive armature angle ``theta`` moves the flapper
towards nozzle 1 (``x_f = r theta``): ``x_1 = x_f0 - x_f``, ``x_2 = x_f0 + x_f``. Chamber 1 is
the spool end whose pressure ``P1`` pushes the spool positive.

The jet force of nozzle ``i`` on the flapper is ``F_i = (P_i - P_r) (pi DN_i^2 / 4)
(1 + 16 C_df^2 x_i^2 / DN_i^2)``: static pressure on the nozzle face plus the momentum of the
jet (Merritt; the same term as the ``4 pi C_qn^2 R (X - R theta)^2 p`` of seed 001 eq. 2). A
flapper that reaches a nozzle (``x_i -> 0``) meets a stiff smooth contact stop.

Each side carries its own diameters so that clogging one nozzle or one upstream orifice is a
change of one parameter (seed 000 sec. 5.1.1).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..parameters import Section, parameter
from ..physics import orifice_flow, smooth_pos, smooth_stop_force

__all__ = ["FlapperNozzle", "PilotFlows"]


class PilotFlows(NamedTuple):
    """Flows of the pilot bridge [m^3/s]: in through the upstream orifices, out through the nozzles."""

    Q_in1: jnp.ndarray
    Q_in2: jnp.ndarray
    Q_nozzle1: jnp.ndarray
    Q_nozzle2: jnp.ndarray


class FlapperNozzle(Section):
    """Geometry and coefficients of a symmetric double nozzle-flapper bridge."""

    DN1: jnp.ndarray = parameter("m", (1e-5, 3e-3), "diameter of nozzle 1 ('left', on the P1 side)")
    DN2: jnp.ndarray = parameter("m", (1e-5, 3e-3), "diameter of nozzle 2 ('right', on the P2 side)")
    D01: jnp.ndarray = parameter("m", (1e-5, 3e-3), "diameter of upstream fixed orifice 1")
    D02: jnp.ndarray = parameter("m", (1e-5, 3e-3), "diameter of upstream fixed orifice 2")
    xf0: jnp.ndarray = parameter("m", (1e-6, 5e-4), "flapper-nozzle clearance at the null x_f0")
    Cdf: jnp.ndarray = parameter("1", (0.1, 1.0), "nozzle curtain discharge coefficient C_df")
    Cd0: jnp.ndarray = parameter("1", (0.1, 1.0), "upstream orifice discharge coefficient C_d0")
    r_flapper: jnp.ndarray = parameter("m", (1e-6, 0.1), "armature pivot to nozzle axis r (near 0: a flapper broken off)")
    Re_cr: jnp.ndarray = parameter("1", (1.0, 1e3), "critical jet Reynolds number of the pilot orifices")
    k_contact: jnp.ndarray = parameter("N/m", (1e3, 1e9), "flapper-on-nozzle contact stiffness")
    c_contact: jnp.ndarray = parameter("N s/m", (0.0, 1e4), "flapper-on-nozzle contact damping")
    contact_width: jnp.ndarray = parameter("m", (1e-9, 1e-5), "length over which the flapper contact and the curtain closure are smoothed")

    def gaps(self, theta):
        """Nozzle-flapper gaps (x_1, x_2) [m] at armature angle ``theta`` [rad], floored
        smoothly at zero."""
        xf = self.r_flapper * theta
        w = self.contact_width
        return smooth_pos(self.xf0 - xf, w), smooth_pos(self.xf0 + xf, w)

    def flows(self, P1, P2, theta, Ps, Pr, oil) -> PilotFlows:
        """Upstream-orifice and nozzle flows at chamber pressures ``P1``, ``P2`` [Pa]."""
        x1, x2 = self.gaps(theta)
        A01 = jnp.pi * self.D01**2 / 4.0
        A02 = jnp.pi * self.D02**2 / 4.0
        q = lambda cd, a, dh, dp: orifice_flow(cd, a, dh, dp, oil.rho, oil.nu, self.Re_cr)
        return PilotFlows(
            Q_in1=q(self.Cd0, A01, self.D01, Ps - P1),
            Q_in2=q(self.Cd0, A02, self.D02, Ps - P2),
            # curtain: annulus pi*DN wide and x high, hydraulic diameter 2x
            Q_nozzle1=q(self.Cdf, jnp.pi * self.DN1 * x1, 2.0 * x1, P1 - Pr),
            Q_nozzle2=q(self.Cdf, jnp.pi * self.DN2 * x2, 2.0 * x2, P2 - Pr),
        )

    def torque(self, P1, P2, theta, omega, Pr):
        """Torque of the nozzle jets and the contact stops on the armature [N m]."""
        x1, x2 = self.gaps(theta)
        F1 = (P1 - Pr) * jnp.pi * self.DN1**2 / 4.0 * (1.0 + 16.0 * self.Cdf**2 * x1**2 / self.DN1**2)
        F2 = (P2 - Pr) * jnp.pi * self.DN2**2 / 4.0 * (1.0 + 16.0 * self.Cdf**2 * x2**2 / self.DN2**2)
        r = self.r_flapper
        F_stop = smooth_stop_force(r * theta, r * omega, self.xf0, self.k_contact, self.c_contact, self.contact_width)
        # jet 1 pushes the flapper away from nozzle 1, i.e. towards negative theta
        return r * (F2 - F1) + r * F_stop

    def null_pressures(self, Ps, Pr):
        """Chamber pressures (P1, P2) [Pa] of the bridge with the flapper centred, from the
        turbulent orifice balance C_d0 A_0 sqrt(Ps - P) = C_df pi DN x_f0 sqrt(P - Pr)."""
        def side(D0, DN):
            k2 = (self.Cd0 * D0**2 / 4.0 / (self.Cdf * DN * self.xf0)) ** 2
            return (Ps * k2 + Pr) / (1.0 + k2)

        return side(self.D01, self.DN1), side(self.D02, self.DN2)
