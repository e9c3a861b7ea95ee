"""Valve families: one record per family, and the registry every generic layer reads.

A :class:`Family` says everything the generic layers (parameter files, faults, static curves,
the datasheet, sensitivities, identification, the CLI) need to know of a valve family: its
parameter-set class, how to build its valve part for each drive, its faults, its standard loop,
and a :class:`Bench` adapter (which drive channels one bench command drives and with which
weights, the rated command, and which outputs are spool position, load flow, load pressure and
the return/leakage flows). A family module registers it once with :func:`register_family`;
outside the family's own modules nothing names a family.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

__all__ = ["BENCH_OUTPUTS", "Bench", "Family", "FamilyError", "bench_systems", "families", "family_of_valve",
           "get_family", "register_family"]


class FamilyError(ValueError):
    """An unknown valve family, or a parameter set that belongs to none."""


@dataclasses.dataclass(frozen=True)
class Bench:
    """How a family's valve sits on the bench of SAE ARP 490 (static curves, datasheet, fits).

    Attributes:
        drive: the valve drive used on the bench (``family.make_valve(drive)``), e.g. ``"current"``.
        channels: ``((drive channel, weight), ...)``: one bench command ``c`` [A] drives each
            channel with ``weight * c`` (two-stage: ``(("current", 1.0),)``; a four-coil valve:
            four channels of weight 1).
        rated: dotted name of the rated command [A] in the parameter set (``"torque_motor.i_rated"``).
        power_circuit: the valve circuit whose supply feeds the power stage (rated flow, pressure
            gain and the datasheet's supply pressure are taken from it).
        spool_position, load_flow, load_pressure: output names [m, m^3/s, Pa].
        return_flow: the total supply-to-return flow with blocked ports (internal leakage) [m^3/s].
        pilot_leakage, power_leakage: its pilot-stage and power-stage parts [m^3/s] (``None``: not split).
        coil_current: an output giving the coil current [A] for a voltage drive (``None``: none).
        command: the name of the bench command channel (unit A).
        port_volume: dotted name of the blocked-port volume [m^3] (:class:`jaxsv.BlockedPorts`).
        coulomb_friction: dotted names of Coulomb friction forces [N], left out of linearisations
            at rest (a sliding spool's friction has no small-signal slope).
        spool_travel: dotted name of the spool's travel to its stop [m] (plots mark it; ``None``: none).

    The static analysis speaks the bench's vocabulary (:data:`BENCH_OUTPUTS`): ``x_v``, ``Q_L``,
    ``P_L``, ``Q_supply``, ``Q_pilot``, ``Q_spool_supply``, ``current``; :meth:`aliases` maps each
    to the family's output where the names differ, and the bench systems carry those aliases.
    """

    drive: str
    channels: tuple[tuple[str, float], ...]
    rated: str
    power_circuit: str
    spool_position: str = "x_v"
    load_flow: str = "Q_L"
    load_pressure: str = "P_L"
    return_flow: str = "Q_supply"
    pilot_leakage: str | None = None
    power_leakage: str | None = None
    coil_current: str | None = None
    command: str = "current"
    port_volume: str = "ports.V_port"
    coulomb_friction: tuple[str, ...] = ()
    spool_travel: str | None = None

    def aliases(self) -> dict[str, str]:
        """Bench vocabulary name -> the family's output name, where they differ."""
        named = dict(zip(BENCH_OUTPUTS, (self.spool_position, self.load_flow, self.load_pressure, self.return_flow,
                                         self.pilot_leakage, self.power_leakage, self.coil_current)))
        return {k: v for k, v in named.items() if v is not None and v != k}


BENCH_OUTPUTS = ("x_v", "Q_L", "P_L", "Q_supply", "Q_pilot", "Q_spool_supply", "current")
"""The bench vocabulary of the static analysis: spool position [m], load flow [m^3/s], load
pressure [Pa], total, pilot and power-stage internal leakage [m^3/s], coil current [A]."""


@dataclasses.dataclass(frozen=True)
class Family:
    """A valve family.

    Attributes:
        name: the registry key and the ``[meta] family`` of its parameter files.
        params_type: its parameter-set class (an ``eqx.Module`` of sections, with class attribute
            ``family = name``).
        make_valve: ``drive -> valve part`` (a :class:`jaxsv.parts.AbstractValve`) for each of ``drives``.
        drives: the drives it offers (``("voltage", "current")``), the first the default.
        faults: its faults (:class:`jaxsv.faults.Fault`), by name order of declaration.
        bench: its :class:`Bench` adapter.
        default_params: a built-in parameter set of the family.
        make_closed_loop: ``() -> System``: the family's standard loop (``None``: none).
        make_bench_systems: ``() -> (no-load system, blocked-port system)``, each with the one
            required input channel ``bench.command`` [A] (``None``: the :meth:`bench_valve` on
            :class:`jaxsv.PressureLoad` and :class:`jaxsv.BlockedPorts` on all its ports; give
            it for a valve whose bench unit includes loop electronics).
        built_in_test: ``(params, nominal) -> result``: the family's built-in test of a (faulted)
            parameter set against the healthy ``nominal`` one (``None``: none; ``jaxsv bit``
            runs it). The result has per-coil arrays ``x_bit``, ``x_nominal``, ``threshold``,
            ``margin`` [m], ``detected``, ``i_short_peak`` [A] and a flag ``ok``.
        description: one line.
    """

    name: str
    params_type: type
    make_valve: Callable[[str], Any]
    drives: tuple[str, ...]
    faults: tuple[Any, ...]
    bench: Bench
    default_params: str
    make_closed_loop: Callable[[], Any] | None = None
    make_bench_systems: Callable[[], tuple[Any, Any]] | None = None
    built_in_test: Callable[[Any, Any], Any] | None = None
    description: str = ""

    def fault_table(self) -> dict:
        """The family's faults by name."""
        return {f.name: f for f in self.faults}

    def valve(self, drive: str | None = None):
        """The valve part for ``drive`` (default: the first of ``drives``); an unknown drive is an error."""
        drive = self.drives[0] if drive is None else drive
        if drive not in self.drives:
            raise FamilyError(f"the {self.name} valve has drives {list(self.drives)}, not {drive!r}")
        return self.make_valve(drive)

    def bench_valve(self):
        """The valve on the bench: driven by the one bench command channel ``bench.command`` [A]
        (a :class:`jaxsv.parts.CommandedValve` unless the bench drives one channel with weight 1)."""
        from .parts import CommandedValve

        valve, b = self.valve(self.bench.drive), self.bench
        if b.channels == ((b.command, 1.0),):
            return valve
        return CommandedValve(valve, b.channels, command=b.command, unit="A")

    def bench_systems(self) -> tuple:
        """``(no-load / loaded ports, blocked ports)`` systems of the bench, in the bench
        vocabulary (see ``make_bench_systems`` and :func:`bench_systems`)."""
        if self.make_bench_systems is not None:
            return tuple(self.with_bench_outputs(s) for s in self.make_bench_systems())
        return bench_systems(self.bench_valve())

    def with_bench_outputs(self, system):
        """``system`` with the bench vocabulary's aliases of its outputs (itself if none differ)."""
        from .systems import OutputAliases

        aliases = self.bench.aliases()
        return OutputAliases(system, tuple(aliases.items())) if aliases else system

    def power_circuit(self):
        """The :class:`jaxsv.parts.Circuit` of the bench's power stage."""
        circuits = self.valve(self.bench.drive).circuits
        if self.bench.power_circuit not in circuits:
            raise FamilyError(f"{self.name}: bench.power_circuit {self.bench.power_circuit!r} is not a circuit of "
                              f"the valve (circuits {list(circuits)})")
        return circuits[self.bench.power_circuit]

    def supply_pressure_name(self) -> str:
        """Dotted parameter name of the power circuit's supply pressure (``"supply.pressure"``)."""
        return f"{self.power_circuit().supply}.pressure"

    def supply_pressures(self, params):
        """``(Ps, Pr)``: the power circuit's supply and return pressure [Pa] (parameters, read
        directly: no oil state computed, as :func:`jaxsv.parts.circuit_context` would)."""
        supply = getattr(params, self.power_circuit().supply)
        return supply.pressure, supply.return_pressure

    def rated(self, params):
        """The rated bench command [A] of ``params`` (the parameter ``bench.rated``)."""
        from .parameters import get

        return get(params, self.bench.rated)


def family_of_valve(valve) -> Family:
    """The registered family whose parameter class the valve part takes."""
    return get_family(getattr(valve.params_type, "family", None) or "")


def bench_systems(valve) -> tuple:
    """``(OpenLoop(valve, PressureLoad(valve.port_pairs)), OpenLoop(valve, BlockedPorts(valve.ports)))``
    for any valve part, in the bench vocabulary of its family (port volume and output aliases
    from the family's :class:`Bench`)."""
    from .systems import BlockedPorts, OpenLoop, PressureLoad

    fam = family_of_valve(valve)
    return (fam.with_bench_outputs(OpenLoop(valve, PressureLoad(tuple(valve.port_pairs)))),
            fam.with_bench_outputs(OpenLoop(valve, BlockedPorts(tuple(valve.ports), volume=fam.bench.port_volume))))


_FAMILIES: dict[str, Family] = {}


def register_family(family: Family) -> Family:
    """Register ``family`` under ``family.name`` (once; a second record of that name is an error)."""
    if family.name in _FAMILIES and _FAMILIES[family.name] is not family:
        raise FamilyError(f"valve family {family.name!r} is registered twice")
    if getattr(family.params_type, "family", None) != family.name:
        raise FamilyError(f"{family.params_type.__name__}.family must be {family.name!r}")
    names = [f.name for f in family.faults]
    if len(set(names)) != len(names):
        raise FamilyError(f"valve family {family.name!r} declares a fault name twice")
    for f in family.faults:
        if not f.bounds[0] <= 0.0 <= f.bounds[1]:
            raise FamilyError(f"fault {f.name!r}: bounds {f.bounds} must contain 0 (healthy)")
    _FAMILIES[family.name] = family
    return family


def _load_builtin_families():
    from . import valves  # noqa: F401  (each family module registers itself)


def families() -> dict[str, Family]:
    """Every registered family, by name."""
    _load_builtin_families()
    return dict(_FAMILIES)


def get_family(params_or_name) -> Family:
    """The family of a parameter set (its class attribute ``family``), or of a family name."""
    _load_builtin_families()
    name = params_or_name if isinstance(params_or_name, str) else getattr(params_or_name, "family", None)
    if name is None:
        raise FamilyError(f"{type(params_or_name).__name__} is not a jaxsv parameter set (no family)")
    if name not in _FAMILIES:
        raise FamilyError(f"unknown valve family {name!r}; families are {sorted(_FAMILIES)}")
    return _FAMILIES[name]
