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

Circuits: hydraulic system ``s`` (1, 2) feeds its power stage from the circuit ``sys<s>``
(section ``supply<s>``, 19.5 MPa) and its two pilot bridges from the circuit ``pilot<s>``
(section ``pilot_supply<s>``: the reduced control pressure 11.5 MPa of sec. 4.1). Ports
``A1``, ``B1`` (system 1) and ``A2``, ``B2`` (system 2). Drive channels ``voltage_1`` ...
``voltage_4``: the amplifier voltage of each coil; the spool-position loop
(:class:`~jaxsv.components.DrehsvLVDT`, :class:`~jaxsv.components.DrehsvController`) drives
them from the bench command.

Per-channel and per-system sections: ``pilot_1`` ... ``pilot_4`` (each a
:class:`~jaxsv.components.FlapperNozzle`) and ``ports_1``, ``ports_2`` (each a
:class:`~jaxsv.components.SpoolPorts`); inside the right-hand side they are stacked into one
section with array leaves, so the four channels are computed at once.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..components import (
    Coils,
    DoubleSystemSpool,
    DrehsvController,
    DrehsvLVDT,
    FlapperNozzle,
    MagneticCircuit,
    SpoolPorts,
    SpoolPositionLoop,
    SpringTubeArmature,
    Supply,
    TandemCylinder,
)
from ..fluids import Fluid
from ..parts import AbstractController, AbstractSensor, AbstractValve, Circuit, ValveWithElectronics
from ..physics import chamber_pressure_rate
from ..system import State

__all__ = ["DrehsvParams", "DrehsvValve", "DrehsvServoValve", "CHANNEL_SYSTEM", "N_CHANNELS", "N_SYSTEMS", "stacked"]

N_CHANNELS = 4
N_SYSTEMS = 2
CHANNEL_SYSTEM = (0, 1, 0, 1)  # hydraulic system (0: system 1) of each pilot channel (coil)
_PORTS = tuple((f"A{n + 1}", f"B{n + 1}") for n in range(N_SYSTEMS))


class DrehsvParams(eqx.Module):
    """Parameter set of the DREHSV family (seed 002); see the module docstring for the sections."""

    fluid: Fluid
    supply1: Supply
    supply2: Supply
    pilot_supply1: Supply
    pilot_supply2: Supply
    magnet: MagneticCircuit
    coils: Coils
    armature: SpringTubeArmature
    pilot_1: FlapperNozzle
    pilot_2: FlapperNozzle
    pilot_3: FlapperNozzle
    pilot_4: FlapperNozzle
    spool: DoubleSystemSpool
    ports_1: SpoolPorts
    ports_2: SpoolPorts
    loop: SpoolPositionLoop
    cylinder: TandemCylinder
    name: str = eqx.field(static=True, default="drehsv")

    family = "drehsv"

    @property
    def pilots(self) -> tuple:
        return (self.pilot_1, self.pilot_2, self.pilot_3, self.pilot_4)

    @property
    def ports(self) -> tuple:
        return (self.ports_1, self.ports_2)


def stacked(sections):
    """One section whose leaves stack those of ``sections`` (same class) along a new first axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *sections)


def _system_sum(q):
    """Sum a per-channel array (4,) into a per-system array (2,)."""
    return jnp.zeros(N_SYSTEMS).at[jnp.array(CHANNEL_SYSTEM)].add(q)


class DrehsvValve(AbstractValve):
    """The DREHSV as a part: four channels and the spool, driven by four coil voltages,
    loaded at the two systems' ports."""

    params_type = DrehsvParams
    states = {
        "i": State("A", (N_CHANNELS,)),
        "theta": State("rad", (N_CHANNELS,)),
        "omega": State("rad/s", (N_CHANNELS,)),
        "x_g": State("m", (N_CHANNELS,)),
        "v_g": State("m/s", (N_CHANNELS,)),
        "P1": State("Pa", (N_CHANNELS,)),
        "P2": State("Pa", (N_CHANNELS,)),
        "x_v": State("m"),
        "v_v": State("m/s"),
    }
    free_integrators = ("x_v",)  # no feedback rod: only the electrical loop holds the spool
    circuits = {
        "sys1": Circuit("supply1"),
        "sys2": Circuit("supply2"),
        "pilot1": Circuit("pilot_supply1"),
        "pilot2": Circuit("pilot_supply2"),
    }
    ports = {k: f"sys{n + 1}" for n, pair in enumerate(_PORTS) for k in pair}
    port_pairs = _PORTS
    drive_units = {f"voltage_{k + 1}": "V" for k in range(N_CHANNELS)}
    output_units = {
        "x_v": "m",
        **{f"i_{k + 1}": "A" for k in range(N_CHANNELS)},
        **{f"x_f_{k + 1}": "m" for k in range(N_CHANNELS)},
        **{f"{q}_{n + 1}": "m^3/s" for q in ("Q_pilot", "Q_power", "Q_supply") for n in range(N_SYSTEMS)},
    }

    def _pilot_pressures(self, circuits):
        """Pilot supply and return pressure of each channel [Pa], shape (4,)."""
        ctx = [circuits[f"pilot{n + 1}"] for n in CHANNEL_SYSTEM]
        return jnp.stack([c.Ps for c in ctx]), jnp.stack([c.Pr for c in ctx])

    def scales(self, p: DrehsvParams, circuits) -> dict:
        xf0 = jnp.stack([q.xf0 for q in p.pilots])
        theta = xf0 / p.armature.d2
        Pp = self._pilot_pressures(circuits)[0]
        return {
            "i": p.coils.i_max,
            "theta": theta,
            "omega": theta * 2.0 * jnp.pi * 500.0,
            "x_g": xf0,
            "v_g": xf0 * 2.0 * jnp.pi * 2000.0,
            "P1": Pp,
            "P2": Pp,
            "x_v": p.spool.x_stop,
            "v_v": p.spool.x_stop * 2.0 * jnp.pi * 100.0,
        }

    def rest(self, p: DrehsvParams, circuits) -> dict:
        """Flapper centred, pilot chambers at their bridge balance, spool at the null."""
        P1, P2 = stacked(p.pilots).null_pressures(*self._pilot_pressures(circuits))
        return {"i": 0.0, "theta": 0.0, "omega": 0.0, "x_g": 0.0, "v_g": 0.0, "P1": P1, "P2": P2, "x_v": 0.0, "v_v": 0.0}

    def derivatives(self, s, drive, pressures, p: DrehsvParams, circuits):
        arm, sp, co, mc = p.armature, p.spool, p.coils, p.magnet
        pil, po = stacked(p.pilots), stacked(p.ports)
        Pp, Pr_p = self._pilot_pressures(circuits)
        oil_ch = stacked([circuits[f"pilot{n + 1}"].oil for n in CHANNEL_SYSTEM])
        sys_ctx = [circuits[f"sys{n + 1}"] for n in range(N_SYSTEMS)]
        oil_sys = stacked([c.oil for c in sys_ctx])
        Ps, Pr = jnp.stack([c.Ps for c in sys_ctx]), jnp.stack([c.Pr for c in sys_ctx])
        P_A = jnp.stack([pressures[a] for a, _ in _PORTS])
        P_B = jnp.stack([pressures[b] for _, b in _PORTS])
        u = jnp.stack([drive[k] for k in self.drive_units])
        theta, omega, x_g, v_g = s["theta"], s["omega"], s["x_g"], s["v_g"]
        P1, P2, x_v, v_v = s["P1"], s["P2"], s["x_v"], s["v_v"]

        # torque motors (eqs. 1-5) and coils
        T_d = mc.torque(co.turns * s["i"], theta)
        di = co.current_rate(s["i"], u, omega, mc)

        # flapper between the nozzles: the bridge sees the flapper displacement x_f through an
        # equivalent angle x_f / r_flapper, so r_flapper cancels (eq. 7: F_L = torque / r)
        x_f, v_f = arm.flapper(theta, x_g), arm.flapper(omega, v_g)
        r = pil.r_flapper
        F_nozzle = pil.torque(P1, P2, x_f / r, v_f / r, Pr_p) / r
        domega, dv_g = arm.accelerations(theta, omega, x_g, v_g, T_d, F_nozzle)

        # pilot bridges into the piston chambers
        pf = pil.flows(P1, P2, x_f / r, Pp, Pr_p, oil_ch)
        V1, V2 = sp.chamber_volumes(x_v)
        dP1 = chamber_pressure_rate(oil_ch.beta(P1), V1, pf.Q_in1 - pf.Q_nozzle1, sp.A_P * v_v)
        dP2 = chamber_pressure_rate(oil_ch.beta(P2), V2, pf.Q_in2 - pf.Q_nozzle2, -sp.A_P * v_v)

        # power stage of both systems (eqs. 14-17) and the spool (eq. 18)
        edges = po.edges(x_v, P_A, P_B, Ps, Pr, oil_sys)
        dv_v = sp.acceleration(x_v, v_v, P1, P2, sp.flow_force(edges, po.Cd, po.edge_signs()))

        ds = {"i": di, "theta": omega, "omega": domega, "x_g": v_g, "v_g": dv_g,
              "P1": dP1, "P2": dP2, "x_v": v_v, "v_v": dv_v}
        flows = {}
        for n, (a, b) in enumerate(_PORTS):
            flows[a], flows[b] = edges.Q_A[n], -edges.Q_B[n]
        Q_pilot = _system_sum(pf.Q_in1 + pf.Q_in2)
        Q_sys = Q_pilot + edges.Q_supply
        out = {"x_v": x_v}
        for k in range(N_CHANNELS):
            out[f"i_{k + 1}"], out[f"x_f_{k + 1}"] = s["i"][k], x_f[k]
        for n in range(N_SYSTEMS):
            out[f"Q_pilot_{n + 1}"], out[f"Q_power_{n + 1}"], out[f"Q_supply_{n + 1}"] = Q_pilot[n], edges.Q_supply[n], Q_sys[n]
        return ds, flows, out


class DrehsvServoValve(ValveWithElectronics):
    """The DREHSV with its on-board electronics as one part: the valve, the four-channel LVDT
    and the spool controller (sec. 2: the LVDT signals go back to the torque motors), driven by
    the one bench command ``current`` [A] that sets the spool reference of all four channels.
    This is the unit on the paper's test bench; every load attaches to it as to any valve."""

    valve: DrehsvValve = DrehsvValve()
    sensor: AbstractSensor = DrehsvLVDT()
    controller: AbstractController = DrehsvController()
