"""Fault-tolerant direct-drive servovalve (DDV) of seed 003 (Di Rito & Galatolo, Proc. IMechE
Part I 222 (2008) 757-769; eqs. 1-11).

Architecture (sec. 2, Figs. 1-2): a permanent-magnet linear force motor with four flux-summed
coils (:class:`~jaxsv.components.ForceMotor`), each coil on its own current-loop servo-amplifier
(:class:`~jaxsv.components.DirectDriveCoils`), moves the spool directly against a centring
spring (:class:`~jaxsv.components.DirectDriveSpool`) with elastoplastic friction
(:class:`~jaxsv.components.ElastoplasticFriction`). The spool is a tandem spool: it meters the
two hydraulic systems of the tandem actuator (ports ``A1 B1`` on circuit ``sys1``, ``A2 B2`` on
``sys2``; :class:`~jaxsv.components.SpoolPorts` per system). The motor and coils sit in the oil
of system 1: their temperature is that circuit's supply temperature.

States (SI): driven-section coil currents ``i`` (4,) [A], shorted-section currents ``k`` (4,)
[A] (always present; zero and inert on a healthy coil), spool ``x_v`` [m] and ``v_v`` [m/s],
friction deformation ``z`` [m] (a free integrator: any value inside the sticking band is at
rest). Drive channels ``current_1`` ... ``current_4`` [A]: each amplifier's current command.

:class:`DirectDriveServoValve` adds the spool-position loop (four LVDT lanes and the
proportional controller, sec. 4.2): the closed-loop valve, driven by one command ``current`` [A].
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..components import (
    DirectDriveCoils,
    DirectDriveController,
    DirectDriveLoop,
    DirectDriveSpool,
    DrehsvLVDT,
    ElastoplasticFriction,
    ForceMotor,
    SpoolPorts,
    Supply,
    TandemCylinder,
)
from ..components.force_motor import N_COILS
from ..fluids import Fluid
from ..parts import AbstractController, AbstractSensor, AbstractValve, Circuit, ValveWithElectronics
from ..system import State
from .drehsv import stacked

__all__ = ["DdvParams", "DirectDriveValve", "DirectDriveServoValve", "N_COILS"]

_PORTS = (("A1", "B1"), ("A2", "B2"))


class DdvParams(eqx.Module):
    """Parameter set of the direct-drive valve family (seed 003); see the module docstring."""

    fluid: Fluid
    supply1: Supply
    supply2: Supply
    motor: ForceMotor
    coils: DirectDriveCoils
    spool: DirectDriveSpool
    friction: ElastoplasticFriction
    ports_1: SpoolPorts
    ports_2: SpoolPorts
    loop: DirectDriveLoop
    cylinder: TandemCylinder
    name: str = eqx.field(static=True, default="ddv")

    family = "ddv"

    @property
    def ports(self) -> tuple:
        return (self.ports_1, self.ports_2)


class DirectDriveValve(AbstractValve):
    """The DDV as a part: force motor, four coils with their amplifiers, spool with friction,
    tandem metering; driven by the four coils' current commands."""

    params_type = DdvParams
    states = {
        "i": State("A", (N_COILS,)),
        "k": State("A", (N_COILS,)),
        "x_v": State("m"),
        "v_v": State("m/s"),
        "z": State("m"),
    }
    free_integrators = ("z",)  # the sticking contact holds any deformation at rest
    held_states = ("z",)  # and linearisations hold it: a sliding spool's friction has no small-signal slope
    # Measured (bench valve, 0.2 s step of 25 mA on four coils, rtol 1e-6): Tsit5 2,100 steps
    # healthy, 6,600-7,000 with a 1 % or 50 % short, and it fails (200,000 steps) at a 99 % or
    # total short, where a driven section of almost no turns follows its amplifier in
    # nanoseconds; Kvaerno5 takes 400-510 steps in every case, as fast per solve once compiled.
    preferred_solver = "kvaerno5"
    # Forward-mode autodiff through Kvaerno5's Newton iterations gives non-finite tangents (in
    # diffrax/optimistix, for every family); the tangent-linear model integrated alongside
    # (jaxsv.variational) differentiates it: d x_v / d short = -9.9033e-5 m against -9.9033e-5
    # by central differences (0.1 s step, rtol 1e-8), for the cost of one more solve.
    fit_adjoint = "tangent"
    circuits = {"sys1": Circuit("supply1"), "sys2": Circuit("supply2")}
    ports = {k: f"sys{n + 1}" for n, pair in enumerate(_PORTS) for k in pair}
    port_pairs = _PORTS
    drive_units = {f"current_{j + 1}": "A" for j in range(N_COILS)}
    output_units = {
        "x_v": "m",
        "F_m": "N",
        "F_fr": "N",
        "M": "A",
        **{f"i_{j + 1}": "A" for j in range(N_COILS)},
        **{f"i_short_{j + 1}": "A" for j in range(N_COILS)},
        **{f"V_coil_{j + 1}": "V" for j in range(N_COILS)},
        "Q_supply_1": "m^3/s",
        "Q_supply_2": "m^3/s",
    }

    def scales(self, p: DdvParams, circuits) -> dict:
        x = p.spool.x_max
        return {"i": p.coils.i_max, "k": p.coils.i_max, "x_v": x, "v_v": x * 2.0 * jnp.pi * 30.0, "z": p.friction.z_sl}

    def rest(self, p: DdvParams, circuits) -> dict:
        return {"i": 0.0, "k": 0.0, "x_v": 0.0, "v_v": 0.0, "z": 0.0}

    def derivatives(self, s, drive, pressures, p: DdvParams, circuits):
        co, fr, sp = p.coils, p.friction, p.spool
        T = p.supply1.temperature
        i, k, x, v, z = s["i"], s["k"], s["x_v"], s["v_v"], s["z"]
        i_com = jnp.stack([drive[c] for c in self.drive_units])

        # coils and amplifiers (eqs. 5-7), force motor (eq. 4)
        di, dk = co.current_rates(i, k, i_com, v, p.motor.back_emf_constant(T), T)
        M = co.mmf(i, k)
        F_m = p.motor.force(x, M, T)

        # spool with elastoplastic friction (eqs. 8-11)
        dz = fr.rate(z, v)
        F_fr = fr.force(z, dz)
        dv = sp.acceleration(x, v, F_m, F_fr)

        # tandem metering of both systems (Merritt's four-way spool; no flow force, sec. 3.2)
        po = stacked(p.ports)
        ctx = [circuits[f"sys{n + 1}"] for n in range(len(_PORTS))]
        edges = po.edges(x, jnp.stack([pressures[a] for a, _ in _PORTS]), jnp.stack([pressures[b] for _, b in _PORTS]),
                         jnp.stack([c.Ps for c in ctx]), jnp.stack([c.Pr for c in ctx]), stacked([c.oil for c in ctx]))

        ds = {"i": di, "k": dk, "x_v": v, "v_v": dv, "z": dz}
        flows = {}
        for n, (a, b) in enumerate(_PORTS):
            flows[a], flows[b] = edges.Q_A[n], -edges.Q_B[n]
        V = co.voltages(i, i_com)
        out = {"x_v": x, "F_m": F_m, "F_fr": F_fr, "M": M}
        for j in range(N_COILS):
            out[f"i_{j + 1}"], out[f"i_short_{j + 1}"], out[f"V_coil_{j + 1}"] = i[j], k[j], V[j]
        for n in range(len(_PORTS)):
            out[f"Q_supply_{n + 1}"] = edges.Q_supply[n]
        return ds, flows, out


class DirectDriveServoValve(ValveWithElectronics):
    """The DDV in its spool-position loop (sec. 4.2): four LVDT lanes and the proportional
    controller drive the four coils from one command ``current`` [A] (spool reference
    ``loop.command_gain`` per ampere)."""

    valve: DirectDriveValve = DirectDriveValve()
    sensor: AbstractSensor = DrehsvLVDT(section="loop")
    controller: AbstractController = DirectDriveController()
