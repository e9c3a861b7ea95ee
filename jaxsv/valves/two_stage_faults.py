"""Faults of the two-stage flapper-nozzle valve (seed 000 sec. 5 and Table 1).

Every failure mode of seed 000 Table 1 is a fault here, with its FMEA data attached
(:class:`jaxsv.faults.FMEA`); the table's generic "first and second stage failures" is given to
the two torque-motor faults, and the actuator's internal leakage, which the table (a table of
the servovalve) does not list, has none.

Numbers quoted in the reasoning are those of the ``moog31`` set (K_a = 8.13 N m/rad, magnetic
spring K_m = 5.27 N m/rad, K_f = 2500 N/m at arm r + b = 25 mm, spool travel 0.31 mm, 0.24 mm at
the rated 8 mA).
"""

from __future__ import annotations

from ..faults import FMEARow, additive_fault, fmea_entry, scaling_fault, transform_fault

SOURCE = "seed 000 Table 1"

#: Seed 000 Table 1, row by row (its OCR "Sanzovatva ... potencial" read as "servovalve ...
#: potential"); every row has criticality "minor" and a dispatchability impact.
TABLE_1 = (
    FMEARow(
        "reduced flow rate or gain change", "minor", (1e-7, 1e-6),
        ("First and second stage failures", "Torque motor armature blocked", "Feedback spring deformed",
         "Upstream orifice clogging", "Slide binding", "Slide/sleeve erosion"),
        True,
    ),
    FMEARow("null shift", "minor", (1e-8, 1e-7),
            ("Upstream orifice clogging", "Nozzle orifice clogging", "Feedback spring deformed"), True),
    FMEARow("servovalve uncontrollable (potential oscillation)", "minor", (1e-8, 1e-7),
            ("Armature spring broken", "Feedback spring broken", "Flapper broken"), True),
)


def _fmea(mode: str, **kw):
    return fmea_entry(TABLE_1, mode, SOURCE, **kw)


_PAIR = "the table names one mode for both sides: each side takes half its rate"
_FIRST_STAGE = ("assumed: the table's generic 'first and second stage failures' (the torque motor is the "
                "first stage's driver); the table does not name this mode")

# A broken-off flapper keeps this fraction of its lever arm: the valve's angle scale x_f0 / r must
# stay finite (pilot.r_flapper > 0), and 0.1 % of the coupling leaves the pilot blind to the armature.
FLAPPER_RESIDUAL = 1e-3

# Decades of armature stiffness rise at armature_blocked = 1 (see below).
BLOCKED_DECADES = 4.0

_LAPS = ("ports.lap_PA", "ports.lap_AT", "ports.lap_PB", "ports.lap_BT")


def _recede(lap, m):
    return lap - m  # the edge moves back by m: less overlap, more underlap


def _round(radius, m):
    # worn back by m, the corner also rounds: its radius (ports.edge_radius, the corner radius
    # of jaxsv.components.GeometricSpoolPorts) grows by a quarter of the wear [estimate: the
    # split between setting back and rounding is not measured]
    return radius + 0.25 * m


#: The family's faults, in the order listings show them.
FAULTS = (
    scaling_fault(
        "nozzle_clog_left",
        "nozzle 1 (left, P1 side) clogged: its diameter reduced by this fraction (seed 000 sec. 5.1.1)",
        ("pilot.DN1",),
        bounds=(0.0, 0.95),
        fmea=_fmea("Nozzle orifice clogging", share=0.5, note=_PAIR),
    ),
    scaling_fault(
        "nozzle_clog_right",
        "nozzle 2 (right, P2 side) clogged: its diameter reduced by this fraction",
        ("pilot.DN2",),
        bounds=(0.0, 0.95),
        fmea=_fmea("Nozzle orifice clogging", share=0.5, note=_PAIR),
    ),
    scaling_fault(
        "orifice_clog_left",
        "upstream fixed orifice 1 (left) clogged: its diameter reduced by this fraction (Table 1)",
        ("pilot.D01",),
        bounds=(0.0, 0.9),  # 0.95 would take moog31's 0.179 mm below pilot.D01's 10 um
        fmea=_fmea("Upstream orifice clogging", share=0.5, note=_PAIR),
    ),
    scaling_fault(
        "orifice_clog_right",
        "upstream fixed orifice 2 (right) clogged: its diameter reduced by this fraction",
        ("pilot.D02",),
        bounds=(0.0, 0.9),
        fmea=_fmea("Upstream orifice clogging", share=0.5, note=_PAIR),
    ),
    scaling_fault(
        "feedback_spring_loss",
        "feedback spring stiffness lost, as a fraction (1 = broken spring, seed 000 sec. 5.1.2)",
        ("feedback_spring.Kf",),
        fmea=_fmea("Feedback spring broken", note="the table's mode is magnitude 1; less is a cracked spring"),
    ),
    additive_fault(
        "slide_binding",
        "slide binding: extra Coulomb friction on the spool (Table 1)",
        "spool.F_coulomb",
        "N",
        (0.0, 100.0),
        fmea=_fmea("Slide binding"),
        # Coulomb friction smoothed over spool.v_friction is stiff (moog31, 4 mA step, 20 ms: 0.01 s
        # healthy, 0.04 s at 0.1 N, 0.23 s at 1 N, 1.2 s at 5 N; the explicit solver fails at 20 N):
        # searched from 0.1 N, it finds 0.5 N and 2 N with the truth inside the interval
        search_start=0.001,
    ),
    additive_fault(
        "actuator_internal_leakage",
        "extra cross-piston leakage coefficient of the actuator (worn piston seal); not in Table 1, "
        "which lists the servovalve's modes only: no FMEA data",
        "actuator.Cip",
        "m^3/(s Pa)",
        (0.0, 1e-11),
    ),
    # The ball of the cantilever spring sits in the spool's groove; in steady state the flapper
    # is back at the null (theta ~ 0) and the spring unloaded (the pilot holds the spool only
    # while the spring pushes it), so x_v + offset ~ 0: the spool null moves by -offset, one to
    # one. 10 um is 4 % of the rated 0.24 mm stroke, i.e. about 4 % of rated flow; 50 um (20 %)
    # is a visibly bent spring.
    additive_fault(
        "feedback_spring_deformed",
        "feedback spring deformed (bent by a pressure surge or in assembly): its ball sits this far from "
        "its unloaded position along the spool axis (feedback_spring.offset); the spool null moves by about "
        "minus this, a null shift (Table 1)",
        "feedback_spring.offset",
        "m",
        (-50e-6, 50e-6),
        fmea=_fmea("Feedback spring deformed",
                   note="the offset models the null shift; a stiffness change of the spring is feedback_spring_loss"),
    ),
    # The flexure tube is the armature's only mechanical spring against the torque motor's
    # negative magnetic spring (K_a = 8.13 > K_m = 5.27 N m/rad). Near K_a = K_m (moog31: about
    # 30 % lost) the null turns unstable, first as a growing ~500 Hz oscillation of armature and
    # pilot, at full loss as a divergence that the nozzle contact stops: the valve oscillates or
    # hangs over (Table 1: uncontrollable, potential oscillation).
    scaling_fault(
        "armature_spring_broken",
        "armature spring (flexure tube) cracked: this fraction of its stiffness armature.Ka lost (1 = broken); "
        "the torque motor's magnetic spring is then no longer held and the null turns unstable",
        ("armature.Ka",),
        fmea=_fmea("Armature spring broken", note="the table's mode is magnitude 1; less is a cracked tube"),
    ),
    # Contamination in the air gaps (ferromagnetic particles drawn in by the magnet) wedges the
    # armature against the pole pieces: the particles act as a stiff spring about the null. The
    # armature already sees, through the spool loop, a hydraulic stiffness (r + b) A_v dp/dtheta of
    # about 2e3 N m/rad, so a tenfold K_a hardly matters; the steady spool stroke falls as
    # 1 / (1 + (K_a' - K_a) / 2e3): to 70 % at 100 K_a, 19 % at 1e3 K_a, 2 % at 1e4 K_a. The
    # magnitude is therefore logarithmic, K_a' = K_a 10^(4 m): partial blocking is the table's
    # gain change, m = 1 a blocked armature. (armature.Ka admits up to 1e5 N m/rad for this.)
    transform_fault(
        "armature_blocked",
        f"torque-motor armature jammed by contamination in the air gaps: its stiffness armature.Ka raised to "
        f"K_a 10^({BLOCKED_DECADES:g} m); the steady spool stroke falls to about 70 % at 0.5, 20 % at 0.75, "
        "2 % at 1 (blocked)",
        "1",
        (0.0, 1.0),
        {"armature.Ka": lambda ka, m: ka * 10.0 ** (BLOCKED_DECADES * m)},
        fmea=_fmea("Torque motor armature blocked"),
    ),
    # The flapper is press-fitted into the armature and carries the feedback spring at its tip.
    # Broken off, it hangs between the nozzles, centred by their jets: the armature no longer
    # moves it (the lever arm r of x_f = r theta, and of the jet torque on the armature, goes
    # to ~0) and the spring no longer couples spool and armature (K_f -> 0). The spool then has
    # no position feedback at all and drifts on the pilot's residual imbalance: uncontrollable.
    # The armature, free of its flapper, rotates further (until the pole pieces, which the model
    # lacks: keep currents small with this fault). pilot.r_flapper admits down to 1e-6 m for this.
    transform_fault(
        "flapper_broken",
        "flapper broken off the armature: this fraction of its coupling lost (1 = detached): the lever arm "
        f"pilot.r_flapper falls to {FLAPPER_RESIDUAL:g} of its value and the feedback spring it carries "
        "(feedback_spring.Kf) stops acting; the spool loses its position feedback",
        "1",
        (0.0, 1.0),
        {
            "pilot.r_flapper": lambda r, m: r * (1.0 - (1.0 - FLAPPER_RESIDUAL) * m),
            "feedback_spring.Kf": lambda kf, m: kf * (1.0 - m),
        },
        fmea=_fmea("Flapper broken"),
    ),
    # Erosion by contaminated oil takes metal off the metering edges: each edge recedes (all four
    # laps fall by m: the valve grows an underlap m) and its corner rounds. The null leakage grows
    # to about 2 C_d w m sqrt(P_s / rho) (two edges open by m at P_s / 2 each), the pressure gain
    # falls, the flow gain near the null doubles.
    transform_fault(
        "spool_edge_wear",
        "slide/sleeve erosion: the four metering edges worn back by this much (ports.lap_* decreased: underlap) "
        "and rounded (ports.edge_radius increased by a quarter of it); null leakage up, pressure gain down",
        "m",
        (0.0, 20e-6),
        {**{n: _recede for n in _LAPS}, "ports.edge_radius": _round},
        fmea=_fmea("Slide/sleeve erosion"),
    ),
    # Demagnetised magnets (overheating, ageing, the reverse field of an overcurrent) lose
    # polarising MMF M0: the torque constant K_t ~ M0 and the magnetic spring K_m ~ M0^2 fall.
    # With the feedback spring the steady stroke is K_t di / ((r + b) K_f): it falls as 1 - m.
    scaling_fault(
        "torque_motor_gain_loss",
        "torque-motor magnets demagnetised: this fraction of the polarising MMF torque_motor.M0 lost; the "
        "torque constant falls with it (the magnetic spring with its square) and so does the valve gain",
        ("torque_motor.M0",),
        fmea=_fmea("First and second stage failures", note=_FIRST_STAGE),
    ),
    # Shorted turns (insulation breakdown) take part of the winding out of the circuit: the
    # control MMF Nc di and the resistance (wire length) fall as 1 - m, the inductance (~ Nc^2) as
    # (1 - m)^2. Under current drive the gain falls as 1 - m; under voltage drive the current
    # rises as 1 / (1 - m) and the steady gain is kept, only the coil is faster. The shorted
    # loop's own circulating current (extra damping) is neglected.
    transform_fault(
        "coil_shorted_turns",
        "torque-motor coil with shorted turns: this fraction of the turns torque_motor.Nc lost, with the coil "
        "resistance Rc (as 1 - m) and inductance Lc (as (1 - m)^2); gain loss under current drive",
        "1",
        (0.0, 0.9),
        {
            "torque_motor.Nc": lambda n, m: n * (1.0 - m),
            "torque_motor.Rc": lambda r, m: r * (1.0 - m),
            "torque_motor.Lc": lambda lc, m: lc * (1.0 - m) ** 2,
        },
        fmea=_fmea("First and second stage failures", note=_FIRST_STAGE),
    ),
)
