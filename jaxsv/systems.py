"""Systems assembled from parts: a valve on a port load (open loop), or a valve, actuator,
LVDT and controller in a position loop (closed loop, seed 000 Fig. 1).

Block diagrams::

    OpenLoop:    drive --> [ valve ] --Q_A, Q_B--> [ load ]
                               ^                      |
                               +------ P_A, P_B ------+

    ClosedLoop:  reference --> [ controller ] --e_g--> [ valve ] --Q--> [ actuator ] --x_p--+
                                    ^                      ^--- P_A, P_B ---+               |
                                    +------------------ e_p --- [ LVDT ] <------------------+

A *valve* part offers ``state_units``, ``drive_units``, ``output_units``, ``scales(p, ctx)``,
``rest(p, ctx)``, ``derivatives(s, drive, P_A, P_B, p, ctx) -> (ds, (Q_A, Q_B), out)`` and,
for closed loops, ``drive_from_command(e_g)``. A *load* part offers ``state_units``,
``input_units``, ``input_defaults``, ``scales``, ``rest``, ``pressures(s, u, p, ctx)`` and
``derivatives(s, u, Q_A, Q_B, p, ctx) -> (ds, out)``. Any valve family that offers the valve
methods (the two-stage valve now; the double-redundancy and direct-drive valves later) works
with every load and with the closed loop, and so with ``simulate`` and the analysis.

Parameter sections are found by name on the family's parameter set: ``fluid``, ``supply``,
``ports`` (blocked ports), ``actuator``, ``lvdt``, ``controller``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, NamedTuple

import equinox as eqx
import jax.numpy as jnp

from .fluids import OilState
from .physics import chamber_pressure_rate
from .system import StateLayout, System

__all__ = [
    "HydraulicContext",
    "hydraulic_context",
    "BlockedPorts",
    "PressureLoad",
    "ActuatorLoad",
    "OpenLoop",
    "ClosedLoop",
]


class HydraulicContext(NamedTuple):
    """What every hydraulic part needs besides its own section: the oil at the test
    temperature, and supply and return pressure [Pa]."""

    oil: OilState
    Ps: Any
    Pr: Any


def hydraulic_context(params) -> HydraulicContext:
    """The oil at the supply temperature (density and viscosity at the mean circuit pressure)."""
    Ps, Pr = params.supply.pressure, params.supply.return_pressure
    return HydraulicContext(params.fluid.at(params.supply.temperature, 0.5 * (Ps + Pr)), Ps, Pr)


class BlockedPorts(eqx.Module):
    """Control ports A and B closed by a blocking plate: two small compressible volumes
    (``ports.V_port``) with ``dP_A/dt = beta Q_A / V`` and ``dP_B/dt = -beta Q_B / V``."""

    state_units = {"P_A": "Pa", "P_B": "Pa"}
    input_units = {}
    input_defaults = {}
    output_units = {"P_A": "Pa", "P_B": "Pa"}
    preferred_solver = "kvaerno5"  # port pressures settle in microseconds: stiff
    # At fitting tolerances (rtol 1e-8, atol 1e-10) Kvaerno5 is not: measured, bench valve, 4 mA
    # step sampled at 10 kHz, 20 ms: Kvaerno5 1,259 steps / 0.40 s at rtol 1e-6 but 119,616 steps /
    # 51 s at 1e-8 (200,000 by 6 ms with forward-mode derivatives; its Newton solve's derivative
    # fails outright), Tsit5 17,496 / 0.60 s and 19,959 / 0.69 s. Forward mode through Tsit5's
    # stiff steps gives d P_L / d Kf = 1.9e32; the tangent-linear model -0.108, x_v's within 1e-6
    # of central differences. So fits take Tsit5 with the tangent-linear model:
    fit_solver = "tsit5"
    fit_adjoint = "tangent"

    def scales(self, p, ctx):
        return {"P_A": ctx.Ps, "P_B": ctx.Ps}

    def rest(self, p, ctx):
        mid = 0.5 * (ctx.Ps + ctx.Pr)
        return {"P_A": mid, "P_B": mid}

    def pressures(self, s, u, p, ctx):
        return s["P_A"], s["P_B"]

    def derivatives(self, s, u, Q_A, Q_B, p, ctx):
        V, oil = p.ports.V_port, ctx.oil
        ds = {
            "P_A": chamber_pressure_rate(oil.beta(s["P_A"]), V, Q_A, 0.0),
            "P_B": chamber_pressure_rate(oil.beta(s["P_B"]), V, -Q_B, 0.0),
        }
        return ds, {"P_A": s["P_A"], "P_B": s["P_B"]}


class PressureLoad(eqx.Module):
    """Ports held at imposed pressures: ``P_A = (Ps + Pr + P_L) / 2``, ``P_B = (Ps + Pr - P_L) / 2``
    with the load pressure ``P_L`` an input channel (Merritt's symmetric-valve assumption
    P_A + P_B = Ps + Pr). ``P_L = 0`` is the no-load (open, ports shorted through a flow meter)
    bench test; a non-zero ``P_L`` gives the flow-versus-load-pressure family. No states."""

    state_units = {}
    input_units = {"load_pressure": "Pa"}
    input_defaults = {"load_pressure": 0.0}
    output_units = {"P_A": "Pa", "P_B": "Pa"}

    def scales(self, p, ctx):
        return {}

    def rest(self, p, ctx):
        return {}

    def pressures(self, s, u, p, ctx):
        mid = 0.5 * (ctx.Ps + ctx.Pr)
        half = 0.5 * u["load_pressure"]
        return mid + half, mid - half

    def derivatives(self, s, u, Q_A, Q_B, p, ctx):
        P_A, P_B = self.pressures(s, u, p, ctx)
        return {}, {"P_A": P_A, "P_B": P_B}


class ActuatorLoad(eqx.Module):
    """The double-acting actuator of seed 000 eqs. 8-11 (section ``actuator``), with the
    external load force as an input channel ``load_force`` [N] (default 0)."""

    state_units = {"x_p": "m", "v_p": "m/s", "P_A": "Pa", "P_B": "Pa"}
    free_integrators = ("x_p",)  # in open loop nothing holds the ram
    input_units = {"load_force": "N"}
    input_defaults = {"load_force": 0.0}
    output_units = {"x_p": "m", "v_p": "m/s", "P_A": "Pa", "P_B": "Pa"}

    def scales(self, p, ctx):
        a = p.actuator
        return {"x_p": a.stroke, "v_p": a.stroke * 2.0 * jnp.pi * 5.0, "P_A": ctx.Ps, "P_B": ctx.Ps}

    def rest(self, p, ctx):
        mid = 0.5 * (ctx.Ps + ctx.Pr)
        return {"x_p": 0.0, "v_p": 0.0, "P_A": mid, "P_B": mid}

    def pressures(self, s, u, p, ctx):
        return s["P_A"], s["P_B"]

    def derivatives(self, s, u, Q_A, Q_B, p, ctx):
        dx, dv, dPA, dPB = p.actuator.derivatives(
            s["x_p"], s["v_p"], s["P_A"], s["P_B"], Q_A, Q_B, u["load_force"], ctx.oil
        )
        return {"x_p": dx, "v_p": dv, "P_A": dPA, "P_B": dPB}, {k: s[k] for k in self.output_units}


_PORT_OUTPUTS = {"Q_A": "m^3/s", "Q_B": "m^3/s", "Q_L": "m^3/s", "P_L": "Pa", "Q_supply": "m^3/s"}


def _port_outputs(Q_A, Q_B, P_A, P_B, valve_out) -> dict:
    out = {"Q_A": Q_A, "Q_B": Q_B, "Q_L": 0.5 * (Q_A + Q_B), "P_L": P_A - P_B}
    if "Q_pilot" in valve_out and "Q_spool_supply" in valve_out:
        out["Q_supply"] = valve_out["Q_pilot"] + valve_out["Q_spool_supply"]
    return out


class _Assembly(System):
    """Shared machinery of the assembled systems: layout, scales, rest state, packing."""

    def _parts(self) -> tuple:
        raise NotImplementedError

    @property
    def _layout(self) -> StateLayout:
        return StateLayout([part.state_units for part in self._parts()])

    @property
    def state_units(self) -> dict[str, str]:
        return self._layout.units

    def state_scales(self, params):
        ctx = hydraulic_context(params)
        merged = {}
        for part in self._parts():
            merged.update(part.scales(params, ctx))
        return self._layout.pack(merged)

    def initial_state(self, params):
        ctx = hydraulic_context(params)
        merged = {}
        for part in self._parts():
            merged.update(part.rest(params, ctx))
        return self._layout.pack(merged)

    def check_params(self, params):
        expected = getattr(self.valve, "params_type", None)
        if expected is not None and not isinstance(params, expected):
            raise TypeError(
                f"{type(self.valve).__name__} needs {expected.__name__} parameters, got "
                f"{type(params).__name__}"
            )


class OpenLoop(_Assembly):
    """A valve driving a port load: :class:`BlockedPorts`, :class:`PressureLoad` (open or
    loaded ports) or :class:`ActuatorLoad` (a free ram, an integrator)."""

    valve: Any
    load: Any = PressureLoad()

    def _parts(self):
        return (self.valve, self.load)

    @property
    def default_solver(self):
        return getattr(self.load, "preferred_solver", "tsit5")

    @property
    def free_integrators(self):
        return tuple(getattr(self.load, "free_integrators", ()))

    @property
    def input_units(self):
        return {**self.valve.drive_units, **self.load.input_units}

    @property
    def input_defaults(self):
        return dict(self.load.input_defaults)

    @property
    def output_units(self):
        return {**self.valve.output_units, **self.load.output_units, **_PORT_OUTPUTS}

    def _evaluate(self, t, x, u: Mapping, params):
        ctx = hydraulic_context(params)
        s = self._layout.unpack(x)
        P_A, P_B = self.load.pressures(s, u, params, ctx)
        ds_v, (Q_A, Q_B), out_v = self.valve.derivatives(s, u, P_A, P_B, params, ctx)
        ds_l, out_l = self.load.derivatives(s, u, Q_A, Q_B, params, ctx)
        out = {**out_v, **out_l, **_port_outputs(Q_A, Q_B, P_A, P_B, out_v)}
        return self._layout.pack({**ds_v, **ds_l}), out

    def rhs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[0]

    def outputs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[1]


class ClosedLoop(_Assembly):
    """Position servo of seed 000: controller (eq. 14, or a PID), valve, actuator
    (eqs. 8-11), LVDT (eq. 12). Inputs: ``reference`` V_ref [V] and ``load_force`` [N]."""

    valve: Any
    controller: Literal["P", "PID"] = eqx.field(static=True, default="P")
    load: Any = ActuatorLoad()

    def __check_init__(self):
        if self.controller not in ("P", "PID"):
            raise ValueError(f"controller must be 'P' or 'PID', got {self.controller!r}")

    _sensor_units = {"e_p": "V"}
    _pid_units = {"pid_integral": "V s", "pid_filter": "V"}

    class _Electronics:
        """LVDT and controller states, as one part."""

        def __init__(self, units: dict):
            self.state_units = units

        def scales(self, p, ctx):
            e = p.lvdt.K_lvdt * p.actuator.stroke
            s = {"e_p": e}
            if "pid_integral" in self.state_units:
                s.update(pid_integral=e * 1e-2, pid_filter=p.controller.K_p * e)
            return s

        def rest(self, p, ctx):
            return {k: 0.0 for k in self.state_units}

    def _electronics(self):
        units = dict(self._sensor_units)
        if self.controller == "PID":
            units.update(self._pid_units)
        return ClosedLoop._Electronics(units)

    def _parts(self):
        return (self.valve, self.load, self._electronics())

    @property
    def input_units(self):
        return {"reference": "V", **self.load.input_units}

    @property
    def input_defaults(self):
        return dict(self.load.input_defaults)

    @property
    def output_units(self):
        return {
            **self.valve.output_units,
            **self.load.output_units,
            **_PORT_OUTPUTS,
            "e_p": "V",
            "voltage": "V",
        }

    def _evaluate(self, t, x, u, params):
        ctx = hydraulic_context(params)
        s = self._layout.unpack(x)
        c = params.controller
        ds_e = {"e_p": params.lvdt.voltage_rate(s["e_p"], s["x_p"])}
        if self.controller == "PID":
            e_g, ds_e["pid_integral"], ds_e["pid_filter"] = c.pid(
                u["reference"], s["e_p"], s["pid_integral"], s["pid_filter"]
            )
        else:
            e_g = c.proportional(u["reference"], s["e_p"])
        P_A, P_B = self.load.pressures(s, u, params, ctx)
        ds_v, (Q_A, Q_B), out_v = self.valve.derivatives(
            s, self.valve.drive_from_command(e_g), P_A, P_B, params, ctx
        )
        ds_l, out_l = self.load.derivatives(s, u, Q_A, Q_B, params, ctx)
        out = {**out_v, **out_l, **_port_outputs(Q_A, Q_B, P_A, P_B, out_v), "e_p": s["e_p"], "voltage": e_g}
        return self._layout.pack({**ds_v, **ds_l, **ds_e}), out

    def rhs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[0]

    def outputs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[1]
