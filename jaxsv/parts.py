"""The parts a system is assembled from: valves, loads, sensors and controllers.

Every part is an equinox Module that *owns its states*: it declares them (``states``: an ordered
dict name -> :class:`~jaxsv.system.State`, unit and shape), their typical magnitudes
(``scales``) and their rest values (``rest``), and says which of them integrate without a
restoring force (``free_integrators``). The assemblies of :mod:`jaxsv.systems` generate the flat
state layout from the parts (:class:`~jaxsv.system.StateLayout`) and wire the parts by name:

* a **valve** (:class:`AbstractValve`) declares its hydraulic *circuits* (each a supply section
  of the parameter set: its own pressure, return pressure, temperature and fluid), its *ports*
  (each on one circuit) and its control-port *pairs*, its drive channels and its outputs;
* a **load** (:class:`AbstractLoad`) attaches to ports by name; the assembly checks that the
  load covers exactly the valve's ports and says which one is missing or unknown;
* a **sensor** (:class:`AbstractSensor`) reads states of the valve or the load by name;
* a **controller** (:class:`AbstractController`) reads the sensor's outputs and external
  channels (a reference) and drives valve drive channels by name, units checked.

Sign convention: a valve returns, per port, the flow *into the load* at that port [m^3/s]; a
load returns the pressure at each of its ports [Pa].
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any, NamedTuple

import equinox as eqx

from .fluids import OilState
from .system import State

__all__ = [
    "State",
    "Circuit",
    "HydraulicContext",
    "circuit_context",
    "circuit_contexts",
    "Part",
    "AbstractValve",
    "AbstractLoad",
    "AbstractSensor",
    "AbstractController",
    "CommandedValve",
    "ValveWithElectronics",
]


class Circuit(NamedTuple):
    """A hydraulic circuit of a valve: the names of its supply section (a
    :class:`jaxsv.components.Supply`: ``pressure``, ``return_pressure``, ``temperature``) and of
    its fluid section (a :class:`jaxsv.fluids.Fluid`) in the parameter set."""

    supply: str = "supply"
    fluid: str = "fluid"


class HydraulicContext(NamedTuple):
    """What a hydraulic part needs of a circuit besides its own section: the oil at the
    circuit's temperature, and its supply and return pressure [Pa]."""

    oil: OilState
    Ps: Any
    Pr: Any


def circuit_context(params, circuit: Circuit | None = None) -> HydraulicContext:
    """The circuit's oil at its temperature (density and viscosity at the mean of supply and
    return pressure), supply and return pressure; ``circuit`` default: ``Circuit()``."""
    circuit = Circuit() if circuit is None else circuit
    supply = getattr(params, circuit.supply)
    Ps, Pr = supply.pressure, supply.return_pressure
    return HydraulicContext(getattr(params, circuit.fluid).at(supply.temperature, 0.5 * (Ps + Pr)), Ps, Pr)


def circuit_contexts(valve: AbstractValve, params) -> dict[str, HydraulicContext]:
    """:func:`circuit_context` of each of the valve's circuits, by circuit name."""
    return {name: circuit_context(params, c) for name, c in valve.circuits.items()}


class Part(eqx.Module):
    """Base of every part: the states it owns.

    ``scales`` and ``rest`` return a dict state name -> value, each broadcastable to the
    state's shape; their second argument depends on the kind of part (see the subclasses).
    """

    @property
    @abc.abstractmethod
    def states(self) -> dict[str, State]:
        """Ordered dict state name -> :class:`State` (SI unit and shape); ``{}`` for none."""

    @property
    def free_integrators(self) -> tuple[str, ...]:
        """Own states without restoring force (a spool without feedback spring, a free ram, a
        sticking friction state): operating points and static curves hold them fixed."""
        return ()

    @property
    def held_states(self) -> tuple[str, ...]:
        """Own states that linearisations hold too (a sticking friction contact; see
        :attr:`jaxsv.system.System.held_states`)."""
        return ()

    @abc.abstractmethod
    def scales(self, params, env) -> dict:
        """Typical magnitude of each own state [state units], all > 0."""

    @abc.abstractmethod
    def rest(self, params, env) -> dict:
        """Each own state at rest with every input at zero [state units]."""


class AbstractValve(Part):
    """A valve: drive channels in, flows at its named ports out.

    ``env`` of ``scales``/``rest`` is the dict circuit name -> :class:`HydraulicContext`.
    """

    @property
    @abc.abstractmethod
    def params_type(self) -> type:
        """The parameter-set class of its family (the assemblies check it); a class attribute."""

    @property
    @abc.abstractmethod
    def circuits(self) -> dict[str, Circuit]:
        """Ordered dict circuit name -> :class:`Circuit` (e.g. ``sys1``, ``sys2``, ``pilot``)."""

    @property
    @abc.abstractmethod
    def ports(self) -> dict[str, str]:
        """Ordered dict port name -> name of the circuit it belongs to."""

    @property
    @abc.abstractmethod
    def port_pairs(self) -> tuple[tuple[str, str], ...]:
        """The control-port pairs ``(a, b)`` a two-sided load attaches to (``(("A", "B"),)``);
        for each the assembly outputs the load flow and load pressure (see
        :func:`jaxsv.systems.port_outputs`)."""

    @property
    @abc.abstractmethod
    def drive_units(self) -> dict[str, str]:
        """Ordered dict drive channel -> SI unit (``{"current": "A"}``, four coils: four)."""

    @property
    @abc.abstractmethod
    def output_units(self) -> dict[str, str]:
        """Ordered dict output name -> SI unit (states worth reading, flows, forces...)."""

    @property
    def preferred_solver(self) -> str | None:
        """The solver a system with this valve uses by default where the valve itself is stiff
        (chosen by measurement); ``None`` (default): the load's choice."""
        return None

    @property
    def fit_solver(self) -> str | None:
        """The solver fits use with this valve (``None``: the load's choice)."""
        return None

    @property
    def fit_adjoint(self) -> str | None:
        """How fits differentiate solves with this valve (``None``: the load's choice); a valve
        whose default solver is implicit needs one that differentiates it (``"sensitivity"``)."""
        return None

    @abc.abstractmethod
    def derivatives(self, s: dict, drive: dict, pressures: dict, params, circuits: dict):
        """``(ds, flows, out)``: own state derivatives by name, the flow into the load at each
        port [m^3/s] by port name, and the outputs by name.

        Args:
            s: every state of the system by name (the valve reads its own).
            drive: drive channel values by name.
            pressures: pressure at each port [Pa] by port name, imposed by the load.
            circuits: :class:`HydraulicContext` by circuit name.
        """


class AbstractLoad(Part):
    """A load on named valve ports (blocked ports, a pressure bench, an actuator).

    ``env`` of ``scales``/``rest`` and ``ctx`` below: dict port name -> the
    :class:`HydraulicContext` of the circuit that port belongs to.
    """

    @property
    @abc.abstractmethod
    def ports(self) -> tuple[str, ...]:
        """The valve ports this load attaches to."""

    @property
    def input_units(self) -> dict[str, str]:
        """The load's own input channels (``load_force``, ``load_pressure``) and units."""
        return {}

    @property
    def input_defaults(self) -> dict[str, float]:
        """Channels of the load that may be omitted, with their constant value."""
        return {}

    @property
    def output_units(self) -> dict[str, str]:
        return {}

    @property
    def preferred_solver(self) -> str:
        """The solver a system with this load uses by default (chosen by measurement)."""
        return "tsit5"

    @property
    def fit_solver(self) -> str | None:
        """The solver fits use at their tight tolerances (``None``: the system's default)."""
        return None

    @property
    def fit_adjoint(self) -> str:
        """How fits differentiate solves with this load (``"forward"``, or ``"tangent"`` where
        forward mode through stiff explicit steps is wrong)."""
        return "forward"

    @abc.abstractmethod
    def pressures(self, s: dict, u: dict, params, ctx: dict) -> dict:
        """Pressure at each of its ports [Pa] by port name."""

    @abc.abstractmethod
    def derivatives(self, s: dict, u: dict, flows: dict, params, ctx: dict):
        """``(ds, out)`` given the flow into the load at each port [m^3/s]."""


class AbstractSensor(Part):
    """A transducer reading states of the valve or the load by name (``measures``).
    ``env`` of ``scales``/``rest``: the scales (rest values) of the states measured and of
    every part before it, by name."""

    @property
    @abc.abstractmethod
    def measures(self) -> tuple[str, ...]:
        """Names of the states it reads."""

    @property
    @abc.abstractmethod
    def output_units(self) -> dict[str, str]:
        """Its signals (``{"e_p": "V"}``) and their units."""

    @abc.abstractmethod
    def derivatives(self, s: dict, measured: dict, params):
        """``(ds, out)``: own state derivatives and the output signals, from its own states
        ``s`` and the measured states."""


class AbstractController(Part):
    """Loop electronics: external inputs and sensor signals in, valve drive channels out.
    ``env`` of ``scales``/``rest``: the scales (rest values) of every state before it, by name."""

    @property
    @abc.abstractmethod
    def input_units(self) -> dict[str, str]:
        """External channels (``{"reference": "V"}``) and units."""

    @property
    @abc.abstractmethod
    def measurement_units(self) -> dict[str, str]:
        """The sensor signals it reads, and their units (must match the sensor's outputs)."""

    @property
    @abc.abstractmethod
    def output_units(self) -> dict[str, str]:
        """The valve drive channels it drives, and their units (must match the valve's)."""

    @abc.abstractmethod
    def derivatives(self, s: dict, u: dict, measured: dict, params):
        """``(ds, drive)``: own state derivatives and the drive channel values."""


class _WrappedValve(AbstractValve):
    """A valve part built around another (``valve``): its family, circuits, ports and solver
    choices are the inner valve's."""

    valve: AbstractValve

    @property
    def params_type(self):
        return self.valve.params_type

    @property
    def circuits(self):
        return self.valve.circuits

    @property
    def ports(self):
        return self.valve.ports

    @property
    def port_pairs(self):
        return self.valve.port_pairs

    @property
    def preferred_solver(self):
        return self.valve.preferred_solver

    @property
    def held_states(self):
        return self.valve.held_states

    @property
    def fit_solver(self):
        return self.valve.fit_solver

    @property
    def fit_adjoint(self):
        return self.valve.fit_adjoint


class CommandedValve(_WrappedValve):
    """A valve whose drive channels follow one bench command: ``channel = weight * command``
    for each ``(channel, weight)`` of ``channels`` (a DREHSV command of 5 mA drives four coils
    with 5 mA each); the valve's other channels stay inputs. Everything else is the valve's.

    Args:
        valve: the valve part.
        channels: ``((drive channel, weight), ...)``.
        command: name of the command channel; ``unit``: its SI unit.
    """

    channels: tuple[tuple[str, float], ...] = eqx.field(static=True)
    command: str = eqx.field(static=True, default="current")
    unit: str = eqx.field(static=True, default="A")

    def __check_init__(self):
        unknown = [c for c, _ in self.channels if c not in self.valve.drive_units]
        if unknown or not self.channels:
            raise ValueError(f"command channels {unknown or '()'} are not drive channels of {type(self.valve).__name__} "
                             f"(its channels are {list(self.valve.drive_units)})")
        if self.command in self.valve.drive_units and self.command not in dict(self.channels):
            raise ValueError(f"command name {self.command!r} is already a drive channel of {type(self.valve).__name__}")

    @property
    def states(self):
        return self.valve.states

    @property
    def free_integrators(self):
        return self.valve.free_integrators

    @property
    def drive_units(self):
        driven = dict(self.channels)
        return {self.command: self.unit, **{c: u for c, u in self.valve.drive_units.items() if c not in driven}}

    @property
    def output_units(self):
        return self.valve.output_units

    def scales(self, params, env):
        return self.valve.scales(params, env)

    def rest(self, params, env):
        return self.valve.rest(params, env)

    def derivatives(self, s, drive: Mapping, pressures, params, circuits):
        inner = {c: w * drive[self.command] for c, w in self.channels}
        inner.update({c: v for c, v in drive.items() if c != self.command})
        return self.valve.derivatives(s, inner, pressures, params, circuits)


class ValveWithElectronics(_WrappedValve):
    """A valve with its on-board loop electronics as one valve part: a sensor on the valve's own
    states and a controller that drives the valve's channels (the spool-position loop of a
    DREHSV or a direct-drive valve). Its drive channels are the controller's inputs; its states
    the valve's, the sensor's and the controller's; a valve state the sensor measures is held
    by the loop, so it is no free integrator of the whole. Every load attaches to it as to the
    bare valve.
    """

    sensor: AbstractSensor
    controller: AbstractController

    def __check_init__(self):
        missing = [n for n in self.sensor.measures if n not in self.valve.states]
        if missing:
            raise ValueError(f"{type(self.sensor).__name__} measures {missing}, not states of {type(self.valve).__name__}")
        unknown = [k for k in self.controller.output_units if k not in self.valve.drive_units]
        if unknown:
            raise ValueError(f"{type(self.controller).__name__} drives {unknown}, not drive channels of "
                             f"{type(self.valve).__name__} (its channels are {list(self.valve.drive_units)})")

    @property
    def free_integrators(self):
        held = set(self.sensor.measures)
        own = (*self.valve.free_integrators, *self.sensor.free_integrators, *self.controller.free_integrators)
        return tuple(n for n in own if n not in held)

    @property
    def states(self):
        return {**self.valve.states, **self.sensor.states, **self.controller.states}

    @property
    def drive_units(self):
        driven = self.controller.output_units
        return {**self.controller.input_units, **{k: u for k, u in self.valve.drive_units.items() if k not in driven}}

    @property
    def output_units(self):
        return {**self.valve.output_units, **self.sensor.output_units, **self.controller.output_units}

    def _electronics(self, params, env, method):
        out = dict(env)
        for part in (self.sensor, self.controller):
            out.update(getattr(part, method)(params, out))
        return out

    def scales(self, params, circuits):
        own = self.valve.scales(params, circuits)
        return {**own, **self._electronics(params, own, "scales")}

    def rest(self, params, circuits):
        own = self.valve.rest(params, circuits)
        return {**own, **self._electronics(params, own, "rest")}

    def derivatives(self, s, drive, pressures, params, circuits):
        ds_s, signals = self.sensor.derivatives(s, {n: s[n] for n in self.sensor.measures}, params)
        ds_c, driven = self.controller.derivatives(s, drive, {k: signals[k] for k in self.controller.measurement_units}, params)
        inner = {**{k: v for k, v in drive.items() if k in self.valve.drive_units}, **driven}
        ds, flows, out = self.valve.derivatives(s, inner, pressures, params, circuits)
        return {**ds, **ds_s, **ds_c}, flows, {**out, **signals, **driven}
