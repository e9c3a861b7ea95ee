"""The DREHSV family record (seed 002): parameters, valve, faults, bench.

Drives: ``"current"`` (default, the bench unit): :class:`~jaxsv.valves.drehsv.DrehsvServoValve`,
the valve with its four-channel LVDT and spool controller, driven by one current command
``current`` [A] (the mA input of the valve's electronics); ``"voltage"``: the bare :class:`~jaxsv.valves.drehsv.DrehsvValve` with its four coil
voltages ``voltage_1`` ... ``voltage_4`` [V] (no loop: its spool is a free integrator).
"""

from __future__ import annotations

from ..family import Bench, Family, register_family
from .drehsv import DrehsvParams, DrehsvServoValve, DrehsvValve
from .drehsv_faults import FAULTS


def _valve(drive: str):
    return DrehsvServoValve() if drive == "current" else DrehsvValve()


def closed_loop(load=None):
    """The valve with its electronics on ``load`` (default: both systems' ports at no load,
    :class:`jaxsv.PressureLoad`); input ``current``, the bench command [A]."""
    from ..systems import OpenLoop, PressureLoad

    valve = DrehsvServoValve()
    return OpenLoop(valve, PressureLoad(valve.port_pairs) if load is None else load)


FAMILY = register_family(Family(
    name="drehsv",
    params_type=DrehsvParams,
    make_valve=_valve,
    drives=("current", "voltage"),
    faults=FAULTS,
    bench=Bench(
        drive="current",
        channels=(("current", 1.0),),  # the command sets the reference of the four coils' loops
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
        coulomb_friction=("spool.F_coulomb", "spool.F_stiction"),
        spool_travel="spool.x_stop",
    ),
    default_params="drehsv",
    make_closed_loop=closed_loop,
    description="double-redundancy EHSV: four torque motors, two hydraulic systems, electrical spool loop (seed 002)",
))
