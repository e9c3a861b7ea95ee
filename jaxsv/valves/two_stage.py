"""Two-stage flapper-nozzle servovalve with mechanical (cantilever) or direct spool-spring
feedback: seeds 000 (eqs. 1-7, 13) and 001 (eqs. 1-11).

:class:`TwoStageParams` is the family's parameter set (one section per component, plus the
fluid, the supply and the actuator loop used in closed loop). :class:`TwoStageValve` is the
valve as a *part*: it owns the states of the torque motor, armature, pilot and spool, takes the
drive signal and the control-port pressures, and returns its state derivatives and the port
flows. Attach it to a load with :class:`jaxsv.systems.OpenLoop`, or close the loop around an
actuator with :class:`jaxsv.systems.ClosedLoop`. One circuit ``main`` (sections ``supply`` and
``fluid``), one port pair ``A``, ``B``.

States (SI): ``current`` di [A] (voltage drive only; eq. 1), ``theta`` [rad] and ``omega``
[rad/s] (eqs. 2-3), ``x_v`` [m] and ``v_v`` [m/s] (eqs. 4-5), ``P1``, ``P2`` [Pa] (eqs. 6-7).
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp

from ..components import (
    LVDT,
    Actuator,
    Armature,
    Controller,
    FeedbackSpring,
    FlapperNozzle,
    GeometricSpoolPorts,
    Spool,
    Supply,
    TorqueMotor,
)
from ..fluids import Fluid
from ..parts import AbstractValve, Circuit
from ..physics import chamber_pressure_rate

__all__ = ["TwoStageParams", "TwoStageValve"]


class TwoStageParams(eqx.Module):
    """Parameter set of the two-stage valve family (seeds 000, 001).

    Sections: ``fluid``, ``supply``, ``torque_motor``, ``armature``, ``pilot``,
    ``feedback_spring``, ``spool``, ``ports`` (the valve), and ``actuator``, ``lvdt``,
    ``controller`` (the loop of seed 000 eqs. 8-14, unused in open loop).
    """

    fluid: Fluid
    supply: Supply
    torque_motor: TorqueMotor
    armature: Armature
    pilot: FlapperNozzle
    feedback_spring: FeedbackSpring
    spool: Spool
    ports: GeometricSpoolPorts
    actuator: Actuator
    lvdt: LVDT
    controller: Controller
    name: str = eqx.field(static=True, default="two_stage")

    family = "two_stage"


class TwoStageValve(AbstractValve):
    """The two-stage valve as a part of a system.

    Args:
        drive: ``"voltage"``: the coil is driven by a voltage ``e_g`` and its current is a
            state (seed 000 eq. 1); ``"current"``: an ideal current source sets ``di``
            directly (a bench current amplifier), and the current state disappears.
    """

    drive: Literal["voltage", "current"] = eqx.field(static=True, default="voltage")

    def __check_init__(self):
        if self.drive not in ("voltage", "current"):
            raise ValueError(f"drive must be 'voltage' or 'current', got {self.drive!r}")

    params_type = TwoStageParams
    circuits = {"main": Circuit("supply", "fluid")}
    ports = {"A": "main", "B": "main"}
    port_pairs = (("A", "B"),)

    @property
    def states(self) -> dict[str, str]:
        units = {"current": "A"} if self.drive == "voltage" else {}
        units.update(theta="rad", omega="rad/s", x_v="m", v_v="m/s", P1="Pa", P2="Pa")
        return units

    @property
    def drive_units(self) -> dict[str, str]:
        """The valve's drive channels: one coil, driven by voltage or by current."""
        return {"voltage": "V"} if self.drive == "voltage" else {"current": "A"}

    output_units = {
        "current": "A",
        "theta": "rad",
        "x_f": "m",
        "x_v": "m",
        "P1": "Pa",
        "P2": "Pa",
        "Q_pilot": "m^3/s",
        "Q_spool_supply": "m^3/s",
        "Q_supply": "m^3/s",
        "torque_motor": "N m",
    }

    def scales(self, p: TwoStageParams, circuits) -> dict:
        ctx = circuits["main"]
        theta = p.pilot.xf0 / p.pilot.r_flapper
        s = {"current": p.torque_motor.i_rated} if self.drive == "voltage" else {}
        s.update(
            theta=theta,
            omega=theta * 2.0 * jnp.pi * 500.0,  # armature modes are some hundred Hz
            x_v=p.spool.xv_max,
            v_v=p.spool.xv_max * 2.0 * jnp.pi * 200.0,
            P1=ctx.Ps,
            P2=ctx.Ps,
        )
        return s

    def rest(self, p: TwoStageParams, circuits) -> dict:
        """At rest, flapper centred, pilot chambers at their bridge balance."""
        ctx = circuits["main"]
        P1, P2 = p.pilot.null_pressures(ctx.Ps, ctx.Pr)
        s = {"current": 0.0} if self.drive == "voltage" else {}
        s.update(theta=0.0, omega=0.0, x_v=0.0, v_v=0.0, P1=P1, P2=P2)
        return s

    def derivatives(self, s: dict, drive: dict, pressures: dict, p: TwoStageParams, circuits):
        """State derivatives, the flows into ports ``A`` and ``B`` and extra outputs.

        Args:
            s: the valve's states by name.
            drive: drive channel values (``voltage`` [V] or ``current`` [A]).
            pressures: control-port pressures ``A``, ``B`` imposed by the load [Pa].
            circuits: the context of circuit ``main``.
        """
        tm, arm, pil, fb, sp, po = p.torque_motor, p.armature, p.pilot, p.feedback_spring, p.spool, p.ports
        ctx = circuits["main"]
        oil, Ps, Pr = ctx.oil, ctx.Ps, ctx.Pr
        P_A, P_B = pressures["A"], pressures["B"]
        di = s["current"] if self.drive == "voltage" else drive["current"]
        theta, omega, x_v, v_v, P1, P2 = (s[k] for k in ("theta", "omega", "x_v", "v_v", "P1", "P2"))

        # armature (eqs. 2-3): motor torque, jet and contact torque, feedback-spring torque
        T_motor = tm.torque(di, theta)
        T_load = pil.torque(P1, P2, theta, omega, Pr) + fb.armature_torque(theta, x_v)
        domega = arm.angular_acceleration(T_motor + T_load, theta, omega)

        # pilot chambers = spool end chambers (eqs. 6-7)
        pf = pil.flows(P1, P2, theta, Ps, Pr, oil)
        V1, V2 = sp.chamber_volumes(x_v)
        dP1 = chamber_pressure_rate(oil.beta(P1), V1, pf.Q_in1 - pf.Q_nozzle1, sp.Av * v_v)
        dP2 = chamber_pressure_rate(oil.beta(P2), V2, pf.Q_in2 - pf.Q_nozzle2, -sp.Av * v_v)

        # power stage (eq. 13) and spool (eqs. 4-5) with flow forces
        edges = po.edges(x_v, P_A, P_B, Ps, Pr, oil)
        F_flow = sp.steady_flow_force(edges, po.Cd, po.edge_signs()) + sp.transient_flow_force(
            v_v, P_A, P_B, Ps, Pr, po.Cd, po.w, oil.rho
        )
        dv_v = sp.acceleration(x_v, v_v, P1, P2, fb.spool_force(theta, x_v), F_flow)

        ds = {"theta": omega, "omega": domega, "x_v": v_v, "v_v": dv_v, "P1": dP1, "P2": dP2}
        if self.drive == "voltage":
            ds["current"] = tm.current_rate(di, omega, drive["voltage"])
        out = {
            "current": di,
            "theta": theta,
            "x_f": pil.r_flapper * theta,
            "x_v": x_v,
            "P1": P1,
            "P2": P2,
            "Q_pilot": pf.Q_in1 + pf.Q_in2,
            "Q_spool_supply": edges.Q_supply,
            "Q_supply": pf.Q_in1 + pf.Q_in2 + edges.Q_supply,
            "torque_motor": T_motor,
        }
        # edges.Q_B flows from port B back into the valve (Merritt's Q_2)
        return ds, {"A": edges.Q_A, "B": -edges.Q_B}, out
