"""The DREHSV family record (seed 002): parameters, valve, faults, bench with its spool loop."""

from __future__ import annotations

from ..components import DrehsvController, DrehsvLVDT
from ..family import Bench, Family, register_family
from .drehsv import N_CHANNELS, DrehsvParams, DrehsvValve
from .drehsv_faults import FAULTS


def closed_loop(load=None):
    """The valve in its spool-position loop (four-channel LVDT and controller) on ``load``
    (default: both systems' ports at no load, :class:`jaxsv.PressureLoad`); input ``current``,
    the bench command [A]."""
    from ..systems import ClosedLoop, PressureLoad

    valve = DrehsvValve()
    load = PressureLoad(valve.port_pairs) if load is None else load
    return ClosedLoop(valve, load, DrehsvLVDT(), DrehsvController())


def _bench_systems():
    from ..systems import BlockedPorts

    valve = DrehsvValve()
    return closed_loop(), closed_loop(BlockedPorts(tuple(valve.ports), volume="ports_1.V_port"))


FAMILY = register_family(Family(
    name="drehsv",
    params_type=DrehsvParams,
    make_valve=lambda drive: DrehsvValve(),
    drives=("voltage",),
    faults=FAULTS,
    bench=Bench(
        drive="voltage",
        # the bench command reaches the four coils through the spool loop (make_bench_systems)
        channels=tuple((f"voltage_{k + 1}", 1.0) for k in range(N_CHANNELS)),
        rated="loop.i_rated",
        power_circuit="sys1",
        spool_position="x_v",
        load_flow="Q_L_A1B1",
        load_pressure="P_L_A1B1",
        return_flow="Q_supply_1",
        pilot_leakage="Q_pilot_1",
        power_leakage="Q_power_1",
        command="current",
        port_volume="ports_1.V_port",
    ),
    default_params="drehsv",
    make_closed_loop=closed_loop,
    make_bench_systems=_bench_systems,
    description="double-redundancy EHSV: four torque motors, two hydraulic systems, electrical spool loop (seed 002)",
))
