"""A three-state toy valve family, registered as ``"toy"``: the smallest valve that uses every
part of the family interface (array state, indexed parameters, a bench command driving two
channels, output aliases, a free integrator, a discrete fault).

Two coils, each an R-L circuit ``L di_k/dt = e_k - R_k i_k`` (Ohm's and Faraday's laws; states
``i``, shape ``(2,)``), pull a first-order positioner (a spring and a damper, mass neglected:
``c dx/dt = K_1 i_1 + K_2 i_2 - k x``; state ``x``) that opens a critical-centre four-way spool
valve (Merritt ch. 3 orifice flow, :func:`jaxsv.physics.orifice_flow`) between one supply and
the two control ports ``A``, ``B``. Without the spring (``ToyValve(spring=False)``) the
positioner integrates the coil force: a valve-internal free integrator.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from jaxsv.components import Supply
from jaxsv.family import Bench, Family, get_family, register_family
from jaxsv.faults import scaling_fault
from jaxsv.fluids import Fluid, iso_vg_32
from jaxsv.parameters import Section, parameter
from jaxsv.parts import AbstractValve, Circuit, State
from jaxsv.physics import orifice_flow, smooth_pos


class ToyCoils(Section):
    """Two coils and their force constants."""

    R: jnp.ndarray = parameter("ohm", (1.0, 1e4), "coil resistance, per coil", shape=(2,))
    L: jnp.ndarray = parameter("H", (1e-4, 10.0), "coil inductance (both coils)")
    K: jnp.ndarray = parameter("N/A", (0.0, 1e4), "force per ampere, per coil", shape=(2,))
    i_rated: jnp.ndarray = parameter("A", (1e-4, 1.0), "rated current of each coil")


class ToyPositioner(Section):
    """Spring and damper of the positioner."""

    k: jnp.ndarray = parameter("N/m", (0.0, 1e8), "spring stiffness")
    c: jnp.ndarray = parameter("N s/m", (1.0, 1e6), "damping coefficient")
    x_max: jnp.ndarray = parameter("m", (1e-5, 1e-2), "travel (scale of x)")


class ToyPorts(Section):
    """Metering edges and blocked-port volume."""

    w: jnp.ndarray = parameter("m", (1e-4, 0.1), "area gradient (port width)")
    Cd: jnp.ndarray = parameter("1", (0.1, 1.0), "discharge coefficient")
    edge: jnp.ndarray = parameter("m", (1e-8, 1e-4), "edge rounding width")
    Re_cr: jnp.ndarray = parameter("1", (1.0, 1e3), "critical Reynolds number")
    V_port: jnp.ndarray = parameter("m^3", (1e-9, 1e-3), "blocked-port volume")


class ToyParams(eqx.Module):
    """Parameter set of the toy family."""

    fluid: Fluid
    supply: Supply
    coil: ToyCoils
    positioner: ToyPositioner
    ports: ToyPorts
    name: str = eqx.field(static=True, default="toy")

    family = "toy"


def toy_params() -> ToyParams:
    """Nominal toy set: 10 MPa, ISO VG 32 at 40 C, coils 100 ohm / 0.1 H, x = 0.2 mm per 20 mA."""
    return ToyParams(
        fluid=iso_vg_32(),
        supply=Supply(temperature=313.15, pressure=10e6, return_pressure=0.0),
        coil=ToyCoils(R=[100.0, 100.0], L=0.1, K=[1.0, 1.0], i_rated=0.02),
        positioner=ToyPositioner(k=200.0, c=2.0, x_max=4e-4),
        ports=ToyPorts(w=2e-3, Cd=0.62, edge=2e-6, Re_cr=12.0, V_port=1e-6),
    )


class ToyValve(AbstractValve):
    """The toy valve as a part (see the module docstring); ``drive``: ``"voltage"`` (coil
    voltages, coil currents are states) or ``"current"`` (coil currents imposed)."""

    drive: str = eqx.field(static=True, default="voltage")
    spring: bool = eqx.field(static=True, default=True)

    params_type = ToyParams
    circuits = {"main": Circuit()}
    ports = {"A": "main", "B": "main"}
    port_pairs = (("A", "B"),)

    @property
    def states(self):
        return {"i": State("A", (2,)), "x": State("m")} if self.drive == "voltage" else {"x": State("m")}

    @property
    def free_integrators(self):
        return () if self.spring else ("x",)

    @property
    def drive_units(self):
        return {f"{self.drive}_{k}": "V" if self.drive == "voltage" else "A" for k in (1, 2)}

    output_units = {"x": "m", "force": "N", "Q_leak": "m^3/s"}

    def scales(self, p, circuits):
        s = {"x": p.positioner.x_max}
        if self.drive == "voltage":
            s["i"] = p.coil.i_rated
        return s

    def rest(self, p, circuits):
        return {"x": 0.0, "i": 0.0} if self.drive == "voltage" else {"x": 0.0}

    def derivatives(self, s, drive, pressures, p, circuits):
        c, pos, po, ctx = p.coil, p.positioner, p.ports, circuits["main"]
        ds = {}
        if self.drive == "voltage":
            i = s["i"]
            ds["i"] = (jnp.stack([drive["voltage_1"], drive["voltage_2"]]) - c.R * i) / c.L
        else:
            i = jnp.stack([drive["current_1"], drive["current_2"]])
        force = jnp.sum(c.K * i)
        spring = pos.k * s["x"] if self.spring else 0.0
        ds["x"] = (force - spring) / pos.c
        x, PA, PB = s["x"], pressures["A"], pressures["B"]

        def edge(opening, dp):
            h = smooth_pos(opening, po.edge)
            return orifice_flow(po.Cd, po.w * h, 2.0 * h, dp, ctx.oil.rho, ctx.oil.nu, po.Re_cr)

        q_pa, q_at = edge(x, ctx.Ps - PA), edge(-x, PA - ctx.Pr)
        q_pb, q_bt = edge(-x, ctx.Ps - PB), edge(x, PB - ctx.Pr)
        return ds, {"A": q_pa - q_at, "B": q_pb - q_bt}, {"x": x, "force": force, "Q_leak": q_pa + q_pb}


FAULTS = tuple(
    scaling_fault(f"coil_cut_{k + 1}", f"coil {k + 1} disconnected: its force constant coil.K[{k}] lost", (f"coil.K[{k}]",),
                  discrete=True)
    for k in range(2)
) + (scaling_fault("edge_clog", "metering edges clogged: this fraction of the port width ports.w lost", ("ports.w",),
                   bounds=(0.0, 0.9)),)


def _register() -> Family:
    try:
        return get_family("toy")
    except ValueError:
        return register_family(Family(
            name="toy",
            params_type=ToyParams,
            make_valve=lambda drive: ToyValve(drive=drive),
            drives=("voltage", "current"),
            faults=FAULTS,
            bench=Bench(drive="current", channels=(("current_1", 1.0), ("current_2", 1.0)), rated="coil.i_rated",
                        power_circuit="main", spool_position="x", return_flow="Q_leak"),
            default_params="",
            description="three-state toy valve of the test suite",
        ))


FAMILY = _register()
