"""Faults of the two-stage flapper-nozzle valve (seed 000 sec. 5 and Table 1)."""

from __future__ import annotations

from ..faults import additive_fault, register_fault, scaling_fault

FAMILY = "two_stage"

for fault in (
    scaling_fault(
        "nozzle_clog_left",
        "nozzle 1 (left, P1 side) clogged: its diameter reduced by this fraction (seed 000 sec. 5.1.1)",
        ("pilot.DN1",),
        bounds=(0.0, 0.95),
    ),
    scaling_fault(
        "nozzle_clog_right",
        "nozzle 2 (right, P2 side) clogged: its diameter reduced by this fraction",
        ("pilot.DN2",),
        bounds=(0.0, 0.95),
    ),
    scaling_fault(
        "orifice_clog_left",
        "upstream fixed orifice 1 (left) clogged: its diameter reduced by this fraction (Table 1)",
        ("pilot.D01",),
        bounds=(0.0, 0.95),
    ),
    scaling_fault(
        "orifice_clog_right",
        "upstream fixed orifice 2 (right) clogged: its diameter reduced by this fraction",
        ("pilot.D02",),
        bounds=(0.0, 0.95),
    ),
    scaling_fault(
        "feedback_spring_loss",
        "feedback spring stiffness lost, as a fraction (1 = broken spring, seed 000 sec. 5.1.2)",
        ("feedback_spring.Kf",),
    ),
    additive_fault(
        "slide_binding",
        "slide binding: extra Coulomb friction on the spool (Table 1)",
        "spool.F_coulomb",
        "N",
        (0.0, 100.0),
    ),
    additive_fault(
        "actuator_internal_leakage",
        "extra cross-piston leakage coefficient of the actuator (worn piston seal)",
        "actuator.Cip",
        "m^3/(s Pa)",
        (0.0, 1e-11),
    ),
):
    register_fault(FAMILY, fault)
