"""The direct-drive valve family record (seed 003): parameters, valve, faults, bench.

Drive ``"current"``: :class:`~jaxsv.valves.ddv.DirectDriveValve`, the open-loop valve, each of
its four coils on its current-loop amplifier (channels ``current_1`` ... ``current_4`` [A]); the
bench command ``current`` drives the four alike (the paper's Figs. 7-8). The standard loop
(:func:`closed_loop`) is the valve in its spool-position loop (Fig. 13); :func:`actuator_loop`
nests that loop inside the rod-position loop of a tandem cylinder (Figs. 11-12).
"""

from __future__ import annotations

from ..family import Bench, Family, register_family
from .ddv import N_COILS, DdvParams, DirectDriveServoValve, DirectDriveValve
from .ddv_faults import FAULTS


def closed_loop(load=None):
    """The closed-loop valve on ``load`` (default: both systems' ports at no load,
    :class:`jaxsv.PressureLoad`); input ``current``, the command [A] (spool reference
    ``loop.command_gain`` per ampere)."""
    from ..systems import OpenLoop, PressureLoad

    valve = DirectDriveServoValve()
    return OpenLoop(valve, PressureLoad(valve.port_pairs) if load is None else load)


def actuator_loop():
    """The flight actuator of Fig. 11: the closed-loop valve on the tandem cylinder (section
    ``cylinder``) inside a proportional rod-position loop (``cylinder.K_x``, valve command per
    metre of rod error); input ``reference`` [m], the rod position command."""
    from ..components import RodController, RodPosition, TandemCylinderLoad
    from ..systems import ClosedLoop

    return ClosedLoop(DirectDriveServoValve(), TandemCylinderLoad(), RodPosition(), RodController())


def built_in_test(params, nominal=None):
    """The paper's on-ground built-in test (:func:`jaxsv.valves.ddv_bit.built_in_test`)."""
    from .ddv_bit import built_in_test as bit

    return bit(params, nominal)


FAMILY = register_family(Family(
    name="ddv",
    params_type=DdvParams,
    make_valve=lambda drive: DirectDriveValve(),
    drives=("current",),
    faults=FAULTS,
    bench=Bench(
        drive="current",
        channels=tuple((f"current_{j + 1}", 1.0) for j in range(N_COILS)),
        rated="coils.i_rated",
        power_circuit="sys1",
        spool_position="x_v",
        load_flow="Q_L_A1B1",
        load_pressure="P_L_A1B1",
        return_flow="Q_supply_1",
        command="current",
        port_volume="ports_1.V_port",
        coulomb_friction=("friction.K_fr",),
        spool_travel="spool.x_max",
    ),
    default_params="ddv",
    make_closed_loop=closed_loop,
    built_in_test=built_in_test,
    description="fault-tolerant direct-drive valve: four-coil force motor, shorts, elastoplastic friction (seed 003)",
))
