"""Systems assembled from parts (:mod:`jaxsv.parts`): a valve on a port load (open loop), or a
valve, load, sensor and controller in a loop (closed loop, seed 000 Fig. 1).

Block diagrams::

    OpenLoop:    drive --> [ valve ] --flows--> [ load ]
                               ^                   |
                               +--- pressures -----+

    ClosedLoop:  reference --> [ controller ] --drive--> [ valve ] --flows--> [ load ] --states--+
                                    ^                       ^---- pressures ----+                |
                                    +------------ signals --- [ sensor ] <-----------------------+

The assembly generates the state layout from the parts (valve, load, sensor, controller, in
that order), hands each part the :class:`~jaxsv.parts.HydraulicContext` of its circuits, connects
ports, channels and signals by name, and raises a ``ValueError`` naming what does not match.

Loads here: :class:`BlockedPorts`, :class:`PressureLoad` and :class:`ActuatorLoad`, each on named
ports (default ``A``, ``B``).
"""

from __future__ import annotations

from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp

from . import parameters as P
from .components.controllers import Proportional
from .components.sensors import LVDTSensor
from .parts import (
    AbstractController,
    AbstractLoad,
    AbstractSensor,
    AbstractValve,
    Circuit,
    HydraulicContext,
    circuit_context,
    circuit_contexts,
)
from .physics import chamber_pressure_rate
from .system import StateLayout, System

__all__ = [
    "HydraulicContext",
    "hydraulic_context",
    "port_outputs",
    "BlockedPorts",
    "PressureLoad",
    "ActuatorLoad",
    "OpenLoop",
    "ClosedLoop",
    "OutputAliases",
]


def hydraulic_context(params) -> HydraulicContext:
    """The context of the default circuit (sections ``supply`` and ``fluid``)."""
    return circuit_context(params, Circuit())


class BlockedPorts(AbstractLoad):
    """Control ports closed by a blocking plate: each port a small compressible volume (the
    parameter named ``volume``) with ``dP/dt = beta Q / V`` for the flow ``Q`` into it."""

    ports: tuple[str, ...] = eqx.field(static=True, default=("A", "B"))
    volume: str = eqx.field(static=True, default="ports.V_port")

    @property
    def states(self):
        return {f"P_{k}": "Pa" for k in self.ports}

    @property
    def output_units(self):
        return {f"P_{k}": "Pa" for k in self.ports}

    @property
    def preferred_solver(self):
        return "kvaerno5"  # port pressures settle in microseconds: stiff
    # At fitting tolerances (rtol 1e-8, atol 1e-10) Kvaerno5 is not: measured, bench valve, 4 mA
    # step sampled at 10 kHz, 20 ms: Kvaerno5 1,259 steps / 0.40 s at rtol 1e-6 but 119,616 steps /
    # 51 s at 1e-8 (200,000 by 6 ms with forward-mode derivatives; its Newton solve's derivative
    # fails outright), Tsit5 17,496 / 0.60 s and 19,959 / 0.69 s. Forward mode through Tsit5's
    # stiff steps gives d P_L / d Kf = 1.9e32; the tangent-linear model -0.108, x_v's within 1e-6
    # of central differences. So fits take Tsit5 with the tangent-linear model:
    @property
    def fit_solver(self):
        return "tsit5"

    @property
    def fit_adjoint(self):
        return "tangent"

    def scales(self, p, ctx):
        return {f"P_{k}": ctx[k].Ps for k in self.ports}

    def rest(self, p, ctx):
        return {f"P_{k}": 0.5 * (ctx[k].Ps + ctx[k].Pr) for k in self.ports}

    def pressures(self, s, u, p, ctx):
        return {k: s[f"P_{k}"] for k in self.ports}

    def derivatives(self, s, u, flows, p, ctx):
        V = P.get(p, self.volume)
        ds = {f"P_{k}": chamber_pressure_rate(ctx[k].oil.beta(s[f"P_{k}"]), V, flows[k], 0.0) for k in self.ports}
        return ds, {f"P_{k}": s[f"P_{k}"] for k in self.ports}


class PressureLoad(AbstractLoad):
    """Port pairs held at imposed pressures: ``P_a = (Ps + Pr + P_L) / 2``, ``P_b = (Ps + Pr -
    P_L) / 2`` on each pair ``(a, b)`` of ``pairs``, ``Ps``, ``Pr`` of the pair's circuit, with the
    load pressure ``P_L`` the input channel ``load_pressure`` (Merritt's symmetric-valve
    assumption P_a + P_b = Ps + Pr). ``P_L = 0`` is the no-load bench test (ports shorted through
    a flow meter); a non-zero ``P_L`` gives the flow-versus-load-pressure family. No states."""

    pairs: tuple[tuple[str, str], ...] = eqx.field(static=True, default=(("A", "B"),))

    @property
    def ports(self):
        return tuple(k for pair in self.pairs for k in pair)

    @property
    def states(self):
        return {}

    input_units = {"load_pressure": "Pa"}
    input_defaults = {"load_pressure": 0.0}

    @property
    def output_units(self):
        return {f"P_{k}": "Pa" for k in self.ports}

    def scales(self, p, ctx):
        return {}

    def rest(self, p, ctx):
        return {}

    def pressures(self, s, u, p, ctx):
        half = 0.5 * u["load_pressure"]
        out = {}
        for a, b in self.pairs:
            mid = 0.5 * (ctx[a].Ps + ctx[a].Pr)
            out[a], out[b] = mid + half, mid - half
        return out

    def derivatives(self, s, u, flows, p, ctx):
        return {}, {f"P_{k}": v for k, v in self.pressures(s, u, p, ctx).items()}


class ActuatorLoad(AbstractLoad):
    """The double-acting actuator of seed 000 eqs. 8-11 (section ``actuator``) on the port pair
    ``ports``, with the external load force as an input channel ``load_force`` [N] (default 0)."""

    ports: tuple[str, str] = eqx.field(static=True, default=("A", "B"))

    states = {"x_p": "m", "v_p": "m/s", "P_A": "Pa", "P_B": "Pa"}
    free_integrators = ("x_p",)  # in open loop nothing holds the ram
    input_units = {"load_force": "N"}
    input_defaults = {"load_force": 0.0}
    output_units = {"x_p": "m", "v_p": "m/s", "P_A": "Pa", "P_B": "Pa"}

    def scales(self, p, ctx):
        a, Ps = p.actuator, ctx[self.ports[0]].Ps
        return {"x_p": a.stroke, "v_p": a.stroke * 2.0 * jnp.pi * 5.0, "P_A": Ps, "P_B": Ps}

    def rest(self, p, ctx):
        c = ctx[self.ports[0]]
        mid = 0.5 * (c.Ps + c.Pr)
        return {"x_p": 0.0, "v_p": 0.0, "P_A": mid, "P_B": mid}

    def pressures(self, s, u, p, ctx):
        a, b = self.ports
        return {a: s["P_A"], b: s["P_B"]}

    def derivatives(self, s, u, flows, p, ctx):
        a, b = self.ports
        dx, dv, dPA, dPB = p.actuator.derivatives(
            s["x_p"], s["v_p"], s["P_A"], s["P_B"], flows[a], -flows[b], u["load_force"], ctx[a].oil
        )
        return {"x_p": dx, "v_p": dv, "P_A": dPA, "P_B": dPB}, {k: s[k] for k in self.output_units}


def _pair_names(pairs) -> list[tuple[str, str, str, str]]:
    """``(Q_a, Q_b, Q_L, P_L)`` output names per pair: plain ``Q_L``, ``P_L`` for one pair,
    ``Q_L_<a><b>``, ``P_L_<a><b>`` for several."""
    one = len(pairs) == 1
    return [(f"Q_{a}", f"Q_{b}", "Q_L" if one else f"Q_L_{a}{b}", "P_L" if one else f"P_L_{a}{b}") for a, b in pairs]


def _port_output_units(valve: AbstractValve) -> dict[str, str]:
    units = {}
    for qa, qb, ql, pl in _pair_names(valve.port_pairs):
        units.update({qa: "m^3/s", qb: "m^3/s", ql: "m^3/s", pl: "Pa"})
    return units


def port_outputs(pairs, flows: Mapping, pressures: Mapping) -> dict:
    """Per control-port pair ``(a, b)``: ``Q_a`` the flow the valve delivers into ``a``, ``Q_b``
    the flow it takes back from ``b`` (Merritt's Q_1, Q_2), the load flow ``Q_L = (Q_a + Q_b) / 2``
    and the load pressure ``P_L = P_a - P_b`` (names as :func:`_pair_names`)."""
    out = {}
    for (a, b), (qa, qb, ql, pl) in zip(pairs, _pair_names(pairs)):
        out[qa], out[qb] = flows[a], -flows[b]
        out[ql], out[pl] = 0.5 * (out[qa] + out[qb]), pressures[a] - pressures[b]
    return out


def _merge_units(kind: str, *named: tuple[str, Mapping[str, str]]) -> dict[str, str]:
    """Merge channel dicts of several parts; a name given twice with different units is an error."""
    out: dict[str, str] = {}
    for owner, units in named:
        for k, u in units.items():
            if k in out and out[k] != u:
                raise ValueError(f"{kind} {k!r} of {owner} has unit {u!r}, another part's has {out[k]!r}")
            out[k] = u
    return out


class _Assembly(System):
    """Valve and load, and optionally sensor and controller: layout, scales, rest state, the
    wiring by name and its checks, one right-hand side and outputs."""

    valve: AbstractValve
    load: AbstractLoad

    def _electronics(self) -> tuple:
        """``(sensor, controller)``, or ``()`` in open loop."""
        return ()

    def __check_init__(self):
        if not isinstance(self.valve, AbstractValve):
            raise TypeError(f"valve must be a jaxsv.parts.AbstractValve, got {type(self.valve).__name__}")
        if not isinstance(self.load, AbstractLoad):
            raise TypeError(f"load must be a jaxsv.parts.AbstractLoad, got {type(self.load).__name__}")
        valve_ports, load_ports = list(self.valve.ports), list(self.load.ports)
        unknown = [k for k in load_ports if k not in valve_ports]
        loose = [k for k in valve_ports if k not in load_ports]
        if unknown or loose or len(set(load_ports)) != len(load_ports):
            raise ValueError(
                f"{type(self.load).__name__} attaches to ports {load_ports}, {type(self.valve).__name__} has ports "
                f"{valve_ports}: " + "; ".join(filter(None, [
                    f"unknown port(s) {unknown}" if unknown else "",
                    f"port(s) {loose} left unconnected" if loose else "",
                    "a port given twice" if len(set(load_ports)) != len(load_ports) else ""]))
            )
        StateLayout([part.states for part in self._parts()])  # duplicate state names raise here

    def _parts(self) -> tuple:
        return (self.valve, self.load, *self._electronics())

    @property
    def _layout(self) -> StateLayout:
        return StateLayout([part.states for part in self._parts()])

    @property
    def state_units(self) -> dict[str, str]:
        return self._layout.units

    @property
    def default_solver(self):
        return self.valve.preferred_solver or self.load.preferred_solver

    @property
    def fit_solver(self):
        return self.valve.fit_solver or self.load.fit_solver

    @property
    def fit_adjoint(self):
        return self.valve.fit_adjoint or self.load.fit_adjoint

    @property
    def free_integrators(self):
        layout = self._layout
        return tuple(e for part in (self.valve, self.load) for n in part.free_integrators for e in layout.entries(n))

    @property
    def held_states(self):
        layout = self._layout
        return tuple(e for part in self._parts() for n in part.held_states for e in layout.entries(n))

    def _contexts(self, params):
        circuits = circuit_contexts(self.valve, params)
        return circuits, {k: circuits[c] for k, c in self.valve.ports.items()}

    def _merged(self, params, method: str):
        circuits, at_port = self._contexts(params)
        merged = {**getattr(self.valve, method)(params, circuits), **getattr(self.load, method)(params, at_port)}
        for part in self._electronics():
            merged.update(getattr(part, method)(params, merged))
        return self._layout.pack(merged)

    def state_scales(self, params):
        return self._merged(params, "scales")

    def initial_state(self, params):
        return self._merged(params, "rest")

    def check_params(self, params):
        expected = self.valve.params_type
        if not isinstance(params, expected):
            raise TypeError(
                f"{type(self.valve).__name__} needs {expected.__name__} parameters, got {type(params).__name__}"
            )

    def _drive(self, s, u, params):
        """``(drive channel values, electronics' derivatives, electronics' outputs)``."""
        return dict(u), {}, {}

    def _evaluate(self, t, x, u: Mapping, params):
        circuits, at_port = self._contexts(params)
        s = self._layout.unpack(x)
        drive, ds_e, out_e = self._drive(s, u, params)
        pressures = self.load.pressures(s, u, params, at_port)
        ds_v, flows, out_v = self.valve.derivatives(s, drive, pressures, params, circuits)
        ds_l, out_l = self.load.derivatives(s, u, flows, params, at_port)
        out = {**out_v, **out_l, **port_outputs(self.valve.port_pairs, flows, pressures), **out_e}
        return self._layout.pack({**ds_v, **ds_l, **ds_e}), out

    def rhs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[0]

    def outputs(self, t, x, u, params):
        return self._evaluate(t, x, u, params)[1]


class OpenLoop(_Assembly):
    """A valve driving a port load: :class:`BlockedPorts`, :class:`PressureLoad` (open or
    loaded ports) or :class:`ActuatorLoad` (a free ram, an integrator). Inputs: the valve's
    drive channels and the load's channels."""

    valve: AbstractValve
    load: AbstractLoad = PressureLoad()

    @property
    def input_units(self):
        return _merge_units("input channel", (type(self.valve).__name__, self.valve.drive_units),
                            (type(self.load).__name__, self.load.input_units))

    @property
    def input_defaults(self):
        return dict(self.load.input_defaults)

    @property
    def output_units(self):
        return {**self.valve.output_units, **self.load.output_units, **_port_output_units(self.valve)}


class ClosedLoop(_Assembly):
    """A loop of parts: the controller drives valve channels from its inputs (a reference) and
    the sensor's signals; the sensor reads valve or load states. Default: seed 000's position
    servo, proportional controller (eq. 14), valve, actuator (eqs. 8-11), ram LVDT (eq. 12), with
    inputs ``reference`` V_ref [V] and ``load_force`` [N]. Valve drive channels the controller
    does not drive remain inputs of the loop."""

    valve: AbstractValve
    load: AbstractLoad = ActuatorLoad()
    sensor: AbstractSensor = LVDTSensor()
    controller: AbstractController = Proportional()

    def _electronics(self):
        return (self.sensor, self.controller)

    @property
    def free_integrators(self):
        """The parts' free integrators less those the sensor measures: the loop holds them."""
        held = {e for n in self.sensor.measures for e in self._layout.entries(n)}
        return tuple(e for e in super().free_integrators if e not in held)

    def __check_init__(self):
        if not isinstance(self.sensor, AbstractSensor):
            raise TypeError(f"sensor must be a jaxsv.parts.AbstractSensor, got {type(self.sensor).__name__}")
        if not isinstance(self.controller, AbstractController):
            raise TypeError(f"controller must be a jaxsv.parts.AbstractController, got {type(self.controller).__name__}")
        plant = {**self.valve.states, **self.load.states}
        missing = [n for n in self.sensor.measures if n not in plant]
        if missing:
            raise ValueError(f"{type(self.sensor).__name__} measures {missing}, which are not states of "
                             f"{type(self.valve).__name__} or {type(self.load).__name__} (states {list(plant)})")
        for kind, want, have, owner in (
            ("signal", self.controller.measurement_units, self.sensor.output_units, type(self.sensor).__name__),
            ("drive channel", self.controller.output_units, self.valve.drive_units, type(self.valve).__name__),
        ):
            for k, unit in want.items():
                if k not in have:
                    raise ValueError(f"{type(self.controller).__name__} needs the {kind} {k!r}, which {owner} does "
                                     f"not offer ({kind}s {list(have)})")
                if have[k] != unit:
                    raise ValueError(f"{kind} {k!r}: {type(self.controller).__name__} works in {unit!r}, "
                                     f"{owner} in {have[k]!r}")

    @property
    def input_units(self):
        free = {k: v for k, v in self.valve.drive_units.items() if k not in self.controller.output_units}
        return _merge_units("input channel", (type(self.controller).__name__, self.controller.input_units),
                            (type(self.valve).__name__, free), (type(self.load).__name__, self.load.input_units))

    @property
    def input_defaults(self):
        return dict(self.load.input_defaults)

    @property
    def output_units(self):
        return {
            **self.valve.output_units,
            **self.load.output_units,
            **_port_output_units(self.valve),
            **self.sensor.output_units,
            **self.controller.output_units,
        }

    def _drive(self, s, u, params):
        ds_s, signals = self.sensor.derivatives(s, {n: s[n] for n in self.sensor.measures}, params)
        ext = {k: u[k] for k in self.controller.input_units}
        ds_c, drive = self.controller.derivatives(s, ext, {k: signals[k] for k in self.controller.measurement_units}, params)
        return {**u, **drive}, {**ds_s, **ds_c}, {**signals, **drive}


class OutputAliases(System):
    """``system`` with extra outputs that repeat others under a second name: ``aliases`` is
    ``((new name, output name), ...)`` (a family's bench vocabulary, :meth:`jaxsv.family.Bench.aliases`).
    Everything else is the system's own."""

    system: System
    aliases: tuple[tuple[str, str], ...] = eqx.field(static=True)

    def __check_init__(self):
        have = self.system.output_units
        missing = [o for _, o in self.aliases if o not in have]
        if missing:
            raise ValueError(f"{type(self.system).__name__} has no output(s) {missing} to alias (outputs {list(have)})")
        clash = [n for n, o in self.aliases if n in have and n != o]
        if clash:
            raise ValueError(f"alias name(s) {clash} are already outputs of {type(self.system).__name__}")

    @property
    def valve(self):
        """The wrapped system's valve part (``None`` if it has none)."""
        return getattr(self.system, "valve", None)

    @property
    def state_units(self):
        return self.system.state_units

    @property
    def input_units(self):
        return self.system.input_units

    @property
    def input_defaults(self):
        return self.system.input_defaults

    @property
    def output_units(self):
        have = self.system.output_units
        return {**have, **{n: have[o] for n, o in self.aliases}}

    @property
    def default_solver(self):
        return self.system.default_solver

    @property
    def fit_solver(self):
        return self.system.fit_solver

    @property
    def fit_adjoint(self):
        return self.system.fit_adjoint

    @property
    def free_integrators(self):
        return self.system.free_integrators

    @property
    def held_states(self):
        return self.system.held_states

    def check_params(self, params):
        self.system.check_params(params)

    def state_scales(self, params):
        return self.system.state_scales(params)

    def initial_state(self, params):
        return self.system.initial_state(params)

    def rhs(self, t, x, u, params):
        return self.system.rhs(t, x, u, params)

    def outputs(self, t, x, u, params):
        out = self.system.outputs(t, x, u, params)
        return {**out, **{n: out[o] for n, o in self.aliases}}
