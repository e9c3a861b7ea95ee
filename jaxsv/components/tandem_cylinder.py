"""Double-system (tandem) hydraulic cylinder of seed 002 sec. 4.4 (Figs. 22-23, Table 6), and
the position loop that drives the DREHSV from it.

One rod carries two pistons; system ``s`` fills the chambers ``A<s>`` (pushing positive) and
``B<s>`` of its own cylinder. Piston diameter 62.8 mm, rod 38.7 mm (both chambers annular,
area ``A_c = pi/4 (d_p^2 - d_r^2)``), clearance on diameter 0.03 mm (laminar leakage across
each piston, Merritt's annulus ``pi d c^3 dp / (12 mu L)``). Continuity (Merritt) in each
chamber ``V = V_0 +- A_c x``; the rod: ``m x'' = A_c sum_s (P_As - P_Bs) - B x'``.

The position loop: the cylinder position ``x_p`` is fed back, and the valve's command is
``i = K_x (x_ref - x_p)`` [A].
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractController, AbstractLoad, AbstractSensor
from ..physics import chamber_pressure_rate, laminar_gap_flow

__all__ = ["TandemCylinder", "TandemCylinderLoad", "RodPosition", "RodController"]


class TandemCylinder(Section):
    """Geometry, mass and position-loop gain of the double-system cylinder."""

    d_piston: jnp.ndarray = parameter("m", (1e-3, 1.0), "piston diameter (sec. 4.4: 62.8 mm)")
    d_rod: jnp.ndarray = parameter("m", (0.0, 1.0), "rod diameter (sec. 4.4: 38.7 mm)")
    clearance_dia: jnp.ndarray = parameter("m", (0.0, 1e-3), "piston clearance on diameter (sec. 4.4: 0.03 mm)")
    seal_length: jnp.ndarray = parameter("m", (1e-4, 0.2), "piston land length of the clearance path")
    mass: jnp.ndarray = parameter("kg", (1e-2, 1e4), "moving mass (rod, pistons, load)")
    B: jnp.ndarray = parameter("N s/m", (0.0, 1e6), "viscous friction of the rod")
    V0: jnp.ndarray = parameter("m^3", (1e-7, 1e-2), "oil volume of each chamber at mid stroke, lines included")
    K_x: jnp.ndarray = parameter("A/m", (0.0, 10.0), "position-loop gain: valve command per metre of rod error")

    @property
    def area(self):
        """Annular piston area A_c [m^2]."""
        return jnp.pi / 4.0 * (self.d_piston**2 - self.d_rod**2)


class TandemCylinderLoad(AbstractLoad):
    """The cylinder (section ``section``) on the valve ports ``A1 B1 A2 B2``."""

    section: str = eqx.field(static=True, default="cylinder")
    pairs: tuple = eqx.field(static=True, default=(("A1", "B1"), ("A2", "B2")))

    @property
    def ports(self):
        return tuple(k for pair in self.pairs for k in pair)

    @property
    def states(self):
        return {"x_p": "m", "v_p": "m/s", **{f"P_{k}": "Pa" for k in self.ports}}

    @property
    def output_units(self):
        return {"x_p": "m"}

    @property
    def preferred_solver(self):
        return "kvaerno5"

    def scales(self, p, ctx):
        return {"x_p": 0.03, "v_p": 0.2, **{f"P_{k}": ctx[k].Ps for k in self.ports}}

    def rest(self, p, ctx):
        return {"x_p": 0.0, "v_p": 0.0, **{f"P_{k}": 0.5 * (ctx[k].Ps + ctx[k].Pr) for k in self.ports}}

    def pressures(self, s, u, p, ctx):
        return {k: s[f"P_{k}"] for k in self.ports}

    def derivatives(self, s, u, flows, p, ctx):
        c = getattr(p, self.section)
        A, x, v = c.area, s["x_p"], s["v_p"]
        ds, force = {"x_p": v}, 0.0
        for a, b in self.pairs:
            Pa, Pb = s[f"P_{a}"], s[f"P_{b}"]
            leak = laminar_gap_flow(jnp.pi * c.d_piston, 0.5 * c.clearance_dia, c.seal_length, Pa - Pb, ctx[a].oil.mu)
            ds[f"P_{a}"] = chamber_pressure_rate(ctx[a].oil.beta(Pa), c.V0 + A * x, flows[a] - leak, A * v)
            ds[f"P_{b}"] = chamber_pressure_rate(ctx[b].oil.beta(Pb), c.V0 - A * x, flows[b] + leak, -A * v)
            force = force + A * (Pa - Pb)
        ds["v_p"] = (force - c.B * v) / c.mass
        return ds, {"x_p": x}


class RodPosition(AbstractSensor):
    """The rod position as the loop's signal ``x_meas`` [m] (an ideal transducer, no states)."""

    measures = ("x_p",)
    states = {}
    output_units = {"x_meas": "m"}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, measured, p):
        return {}, {"x_meas": measured["x_p"]}


class RodController(AbstractController):
    """Proportional rod-position loop: input ``reference`` [m], valve command ``current`` [A]."""

    section: str = eqx.field(static=True, default="cylinder")
    states = {}
    input_units = {"reference": "m"}
    measurement_units = {"x_meas": "m"}
    output_units = {"current": "A"}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, u, measured, p):
        return {}, {"current": getattr(p, self.section).K_x * (u["reference"] - measured["x_meas"])}
