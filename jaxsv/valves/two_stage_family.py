"""The two-stage valve family record (seeds 000, 001): parameters, valve, faults, bench."""

from __future__ import annotations

from ..family import Bench, Family, register_family
from .two_stage import TwoStageParams, TwoStageValve
from .two_stage_faults import FAULTS


def _closed_loop():
    from ..systems import ClosedLoop

    return ClosedLoop(TwoStageValve(drive="voltage"))


FAMILY = register_family(Family(
    name="two_stage",
    params_type=TwoStageParams,
    make_valve=lambda drive: TwoStageValve(drive=drive),
    drives=("voltage", "current"),
    faults=FAULTS,
    bench=Bench(
        drive="current",
        channels=(("current", 1.0),),
        rated="torque_motor.i_rated",
        power_circuit="main",
        pilot_leakage="Q_pilot",
        power_leakage="Q_spool_supply",
        coil_current="current",
        coulomb_friction=("spool.F_coulomb",),
        spool_travel="spool.xv_max",
    ),
    default_params="moog31",
    make_closed_loop=_closed_loop,
    description="two-stage flapper-nozzle servovalve with mechanical feedback (seeds 000, 001)",
))
