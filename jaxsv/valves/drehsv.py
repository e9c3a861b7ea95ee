"""Double-redundancy electro-hydraulic servovalve (DREHSV) of seed 002 (Liang et al.,
Actuators 2023, 12, 417; eqs. 1-18, Tables 1-3).

Architecture (sec. 2, Fig. 1): two double-redundancy double-nozzle-flapper valves (DRDNFVs)
make four pilot *channels*; each channel has its torque motor and coil
(:class:`~jaxsv.components.MagneticCircuit`, :class:`~jaxsv.components.Coils`), its armature
on a spring tube (:class:`~jaxsv.components.SpringTubeArmature`), its flapper between two
nozzles (:class:`~jaxsv.components.FlapperNozzle`) and its piston on the one double-system
spool (:class:`~jaxsv.components.DoubleSystemSpool`). Each DRDNFV holds one channel of each of
the two hydraulic systems, so channels 0 and 2 are fed by system 1 and channels 1 and 3 by
system 2 (:data:`CHANNEL_SYSTEM`). The spool meters both systems' load ports
(:class:`~jaxsv.components.SpoolPorts`, one entry per system). The spool position is fed back
electrically (:class:`~jaxsv.components.SpoolPositionLoop`): no feedback rod.

States (SI), one entry per channel unless noted: coil current ``i`` [A]; armature ``theta``
[rad], ``omega`` [rad/s], ``x_g`` [m], ``v_g`` [m/s]; piston chamber pressures ``P1``, ``P2``
[Pa]; spool ``x_v`` [m], ``v_v`` [m/s] (scalars); LVDT channels ``y`` [m].

Supplies: system ``s`` feeds its power stage at ``supply.pressure[s]`` and its pilot bridges at
the reduced control pressure ``supply.pilot_pressure`` (11.5 MPa, sec. 4.1); both are scaled by
``supply.available[s]`` (1: healthy, 0: that hydraulic system lost).
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..components import (
    Coils,
    DoubleSystemSpool,
    FlapperNozzle,
    MagneticCircuit,
    SpoolPorts,
    SpoolPositionLoop,
    SpringTubeArmature,
)
from ..fluids import Fluid, OilState
from ..parameters import Section, parameter
from ..physics import chamber_pressure_rate
from ..system import System

__all__ = ["DrehsvParams", "DrehsvSupply", "DrehsvValve", "DrehsvLoop", "CHANNEL_SYSTEM", "N_CHANNELS", "N_SYSTEMS"]

N_CHANNELS = 4
N_SYSTEMS = 2
CHANNEL_SYSTEM = (0, 1, 0, 1)  # hydraulic system of each pilot channel (coil)


class DrehsvSupply(Section):
    """Operating conditions of the two hydraulic systems and their pilot supply."""

    temperature: jnp.ndarray = parameter("K", (200.0, 450.0), "oil temperature")
    pressure: jnp.ndarray = parameter("Pa", (1e5, 1e8), "power-stage supply pressure of each hydraulic system")
    pilot_pressure: jnp.ndarray = parameter("Pa", (1e5, 1e8), "control (pilot-bridge) supply pressure of each system")
    return_pressure: jnp.ndarray = parameter("Pa", (0.0, 1e7), "return pressure")
    available: jnp.ndarray = parameter("1", (0.0, 1.0), "supply availability of each hydraulic system (0: system lost)")

    def power(self):
        """Power-stage supply pressure of each system [Pa], shape (2,)."""
        return self.available * self.pressure

    def pilot(self):
        """Pilot supply pressure of each channel [Pa], shape (4,)."""
        return self.pilot_pressure * self.available[jnp.array(CHANNEL_SYSTEM)]


class DrehsvParams(eqx.Module):
    """Parameter set of the DREHSV family (seed 002)."""

    fluid: Fluid
    supply: DrehsvSupply
    magnet: MagneticCircuit
    coils: Coils
    armature: SpringTubeArmature
    pilot: FlapperNozzle
    spool: DoubleSystemSpool
    ports: SpoolPorts
    loop: SpoolPositionLoop
    name: str = eqx.field(static=True, default="drehsv")

    family = "drehsv"

    def oil(self) -> OilState:
        """The oil at the supply temperature, at the mean power-stage pressure."""
        s = self.supply
        return self.fluid.at(s.temperature, 0.5 * (jnp.mean(s.pressure) + s.return_pressure))


def _system_sum(q):
    """Sum a per-channel array (4,) into a per-system array (2,)."""
    idx = jnp.array(CHANNEL_SYSTEM)
    return jnp.zeros(N_SYSTEMS).at[idx].add(q)


class DrehsvValve(eqx.Module):
    """The DREHSV as a part: per-channel and spool states, driven by four coil voltages,
    loaded by the two systems' port pressures."""

    state_shapes = {
        "i": ((N_CHANNELS,), "A"),
        "theta": ((N_CHANNELS,), "rad"),
        "omega": ((N_CHANNELS,), "rad/s"),
        "x_g": ((N_CHANNELS,), "m"),
        "v_g": ((N_CHANNELS,), "m/s"),
        "P1": ((N_CHANNELS,), "Pa"),
        "P2": ((N_CHANNELS,), "Pa"),
        "x_v": ((), "m"),
        "v_v": ((), "m/s"),
    }

    def scales(self, p: DrehsvParams) -> dict:
        ones = jnp.ones(N_CHANNELS)
        xf0 = p.pilot.xf0 * ones
        theta = xf0 / p.armature.d2
        return {
            "i": p.coils.i_max * ones,
            "theta": theta,
            "omega": theta * 2.0 * jnp.pi * 500.0,
            "x_g": xf0,
            "v_g": xf0 * 2.0 * jnp.pi * 2000.0,
            "P1": p.supply.pilot_pressure * ones,
            "P2": p.supply.pilot_pressure * ones,
            "x_v": p.spool.x_stop,
            "v_v": p.spool.x_stop * 2.0 * jnp.pi * 100.0,
        }

    def rest(self, p: DrehsvParams) -> dict:
        """Flapper centred, pilot chambers at their bridge balance, spool at the null."""
        P1, P2 = p.pilot.null_pressures(p.supply.pilot(), p.supply.return_pressure)
        z = jnp.zeros(N_CHANNELS)
        return {"i": z, "theta": z, "omega": z, "x_g": z, "v_g": z, "P1": P1 + z, "P2": P2 + z,
                "x_v": jnp.zeros(()), "v_v": jnp.zeros(())}

    def derivatives(self, s: dict, u_coils, P_A, P_B, p: DrehsvParams, oil: OilState):
        """State derivatives, port flows ``(Q_A, Q_B)`` (one entry per system) and outputs.

        Args:
            s: the valve's states by name (see :attr:`state_shapes`).
            u_coils: amplifier voltage of each coil [V], shape (4,).
            P_A, P_B: control-port pressures of each system [Pa], shape (2,).
        """
        arm, pil, sp, po, co, mc = p.armature, p.pilot, p.spool, p.ports, p.coils, p.magnet
        Pr, Pp, Ps = p.supply.return_pressure, p.supply.pilot(), p.supply.power()
        theta, omega, x_g, v_g = s["theta"], s["omega"], s["x_g"], s["v_g"]
        P1, P2, x_v, v_v = s["P1"], s["P2"], s["x_v"], s["v_v"]

        # torque motors (eqs. 1-5) and coils
        T_d = mc.torque(co.turns * s["i"], theta)
        di = co.current_rate(s["i"], u_coils, omega, mc)

        # flapper between the nozzles: the bridge sees the flapper displacement x_f through an
        # equivalent angle x_f / r_flapper, so r_flapper cancels (eq. 7: F_L = torque / r)
        x_f, v_f = arm.flapper(theta, x_g), arm.flapper(omega, v_g)
        r = pil.r_flapper
        F_nozzle = pil.torque(P1, P2, x_f / r, v_f / r, Pr) / r
        domega, dv_g = arm.accelerations(theta, omega, x_g, v_g, T_d, F_nozzle)

        # pilot bridges into the piston chambers
        pf = pil.flows(P1, P2, x_f / r, Pp, Pr, oil)
        V1, V2 = sp.chamber_volumes(x_v)
        dP1 = chamber_pressure_rate(oil.beta(P1), V1, pf.Q_in1 - pf.Q_nozzle1, sp.A_P * v_v)
        dP2 = chamber_pressure_rate(oil.beta(P2), V2, pf.Q_in2 - pf.Q_nozzle2, -sp.A_P * v_v)

        # power stage of both systems (eqs. 14-17) and the spool (eq. 18)
        edges = po.edges(x_v, P_A, P_B, Ps, Pr, oil)
        dv_v = sp.acceleration(x_v, v_v, P1, P2, sp.flow_force(edges, po.Cd, po.edge_signs()))

        ds = {"i": di, "theta": omega, "omega": domega, "x_g": v_g, "v_g": dv_g,
              "P1": dP1, "P2": dP2, "x_v": v_v, "v_v": dv_v}
        Q_pilot_return = _system_sum(pf.Q_nozzle1 + pf.Q_nozzle2)
        out = {
            "x_v": x_v,
            "i": s["i"],
            "x_f": x_f,
            "torque_motor": T_d,
            "P_pilot_diff": P1 - P2,
            "Q_pilot": Q_pilot_return,
            "Q_power_return": edges.Q_return,
            "Q_return": edges.Q_return + Q_pilot_return,
        }
        return ds, (edges.Q_A, edges.Q_B), out


class ArrayLayout:
    """Named array-shaped states packed into one flat vector (``P1[2]`` is entry 2 of ``P1``)."""

    def __init__(self, shapes: dict):
        self.shapes = dict(shapes)
        self.sizes = {k: int(np.prod(v)) for k, v in self.shapes.items()}

    def flat_names(self):
        """(flat name, array name) of every entry, in order."""
        return [(k if self.shapes[k] == () else f"{k}[{j}]", k) for k in self.shapes for j in range(self.sizes[k])]

    def unpack(self, x) -> dict:
        out, at = {}, 0
        for k, shape in self.shapes.items():
            out[k] = x[at:at + self.sizes[k]].reshape(shape)
            at += self.sizes[k]
        return out

    def pack(self, values: dict):
        return jnp.concatenate([jnp.broadcast_to(jnp.asarray(values[k], jnp.float64), shape).ravel()
                                for k, shape in self.shapes.items()])


class DrehsvLoop(System):
    """The DREHSV in its spool-position loop, on a port condition of both systems.

    ``ports="pressure"``: both systems' ports held at ``P_A, P_B = (Ps + Pr +- P_L) / 2`` with
    the load pressure ``P_L`` an input (0: the no-load flow test); ``ports="blocked"``: each
    port a small closed volume (``ports.V_port``), the pressure and leakage test.

    Inputs: ``command`` [A], the bench command that sets the spool reference of all four
    channels; ``load_pressure`` [Pa] (pressure ports only, default 0).
    """

    ports: Literal["pressure", "blocked"] = eqx.field(static=True, default="pressure")

    def __check_init__(self):
        if self.ports not in ("pressure", "blocked"):
            raise ValueError(f"ports must be 'pressure' or 'blocked', got {self.ports!r}")

    valve = DrehsvValve()
    loop_shapes = {"y": ((N_CHANNELS,), "m")}

    @property
    def _shapes(self) -> dict:
        port = {"P_A": ((N_SYSTEMS,), "Pa"), "P_B": ((N_SYSTEMS,), "Pa")} if self.ports == "blocked" else {}
        return {**self.valve.state_shapes, **self.loop_shapes, **port}

    @property
    def _layout(self) -> ArrayLayout:
        return ArrayLayout({k: shape for k, (shape, _) in self._shapes.items()})

    @property
    def state_units(self) -> dict[str, str]:
        return {n: self._shapes[base][1] for n, base in self._layout.flat_names()}

    @property
    def input_units(self) -> dict[str, str]:
        return {"command": "A", "load_pressure": "Pa"} if self.ports == "pressure" else {"command": "A"}

    @property
    def input_defaults(self) -> dict[str, float]:
        return {"load_pressure": 0.0} if self.ports == "pressure" else {}

    @property
    def default_solver(self) -> str:
        return "kvaerno5" if self.ports == "blocked" else "tsit5"

    _per_system = {"P_L": "Pa", "Q_L": "m^3/s", "Q_pilot": "m^3/s", "Q_power_return": "m^3/s", "Q_return": "m^3/s"}
    output_units = {"x_v": "m", "x_ref": "m",
                    **{f"{k}_{n + 1}": u for k, u in _per_system.items() for n in range(N_SYSTEMS)}}

    def check_params(self, params) -> None:
        if not isinstance(params, DrehsvParams):
            raise TypeError(f"DrehsvLoop needs DrehsvParams, got {type(params).__name__}")

    def _dicts(self, p):
        scales = self.valve.scales(p)
        rest = self.valve.rest(p)
        ones = jnp.ones(N_CHANNELS)
        scales.update(y=p.spool.x_stop * ones)
        rest.update(y=0.0 * ones)
        if self.ports == "blocked":
            Ps = p.supply.pressure
            scales.update(P_A=Ps, P_B=Ps)
            mid = 0.5 * (p.supply.power() + p.supply.return_pressure)
            rest.update(P_A=mid, P_B=mid)
        return scales, rest

    def state_scales(self, params):
        return self._layout.pack(self._dicts(params)[0])

    def initial_state(self, params):
        return self._layout.pack(self._dicts(params)[1])

    def _port_pressures(self, s, u, p):
        if self.ports == "blocked":
            return s["P_A"], s["P_B"]
        mid = 0.5 * (p.supply.power() + p.supply.return_pressure)
        half = 0.5 * u["load_pressure"]
        return mid + half, mid - half

    def _evaluate(self, x, u, p):
        s = self._layout.unpack(x)
        oil = p.oil()
        lp = p.loop
        e = lp.error(u["command"], s["y"])
        u_coils = lp.coil_voltage(e, p.coils.i_max)
        P_A, P_B = self._port_pressures(s, u, p)
        ds, (Q_A, Q_B), out = self.valve.derivatives(s, u_coils, P_A, P_B, p, oil)
        ds.update(y=lp.lvdt_rate(s["y"], s["x_v"]))
        if self.ports == "blocked":
            V = p.ports.V_port
            ds.update(P_A=chamber_pressure_rate(oil.beta(P_A), V, Q_A, 0.0),
                      P_B=chamber_pressure_rate(oil.beta(P_B), V, -Q_B, 0.0))
        out.update(x_ref=lp.command_gain * u["command"], P_L=P_A - P_B, Q_L=0.5 * (Q_A + Q_B))
        return ds, out

    def rhs(self, t, x, u, params):
        return self._layout.pack(self._evaluate(x, u, params)[0])

    def outputs(self, t, x, u, params):
        out = self._evaluate(x, u, params)[1]
        flat = {"x_v": out["x_v"], "x_ref": out["x_ref"]}
        flat.update({f"{k}_{n + 1}": out[k][n] for k in self._per_system for n in range(N_SYSTEMS)})
        return flat
