"""A valve from its catalogue: a parameter set scaled from a base set to a catalogue's figures.

:func:`size_valve` takes a built-in set or parameter file of the two-stage family (torque
motor, flapper-nozzle pilot, cantilever feedback spring, spool ports) and the figures a
catalogue states (rated current, rated flow at a valve pressure drop, supply pressure,
optionally the 90-degree bandwidth) and returns the scaled parameter set with a source note
for every value it changed, and the figures jaxsv's own analysis gives for it (those
``jaxsv datasheet`` prints). The rules:

* **coil** (rated current ``i_r``): the control ampere-turns at rated current are kept
  (``Nc i_r``: the torque motor's MMF, so the armature torque and the pilot stage's motion at
  rated current are the base's, seed 000 eq. 2); the coil keeps its winding window and copper
  fill, so ``R_c`` and ``L_c = Nc^2 / (2 R_g)`` scale with ``Nc^2``: the rated electrical power
  ``i_r^2 R_c`` and the electrical corner ``R_c / (2 L_c)`` stay the base's.
* **supply pressure**: set as stated.
* **90-degree bandwidth** (if given): the feedback-spring stiffness ``K_f``. In Merritt's
  first-order analysis of the force-feedback valve (spool velocity ``A_v dx_v/dt = K_qp x_f``,
  flapper ``x_f = r (K_t i - (r+b) K_f x_v) / K_an``) the spool loop's corner is
  ``omega_b = r (r+b) K_f K_qp / (A_v K_an)``: ``K_f`` sets it without changing the pilot stage
  (nozzle flow gain, leakage, chip-shear force ``P_s A_v``), and the rated opening
  ``x_v = K_t i_r / ((r+b) K_f)`` it moves is taken up by the port width. The spool travel
  ``xv_max`` scales with the rated opening. ``K_f`` is found by secant steps on ``log f_90``
  against ``log K_f`` (first slope 1, as ``omega_b`` is proportional to ``K_f``), each ``f_90``
  from jaxsv's linearisation at the null (:func:`jaxsv.analysis.datasheet.null_response`).
* **port width** ``w`` (area gradient) for the rated flow at the stated valve drop (both
  metering edges in series, Merritt's orifice equation ``Q = C_d w x_v sqrt(dp / rho)``):
  ``w`` is proportional to ``Q / x_v``; each step rescales it by the flow jaxsv's steady flow
  curve gives (:func:`jaxsv.analysis.datasheet.rated_flow`) against the target, which is
  Newton's step for a flow proportional to ``w``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import parameters as P
from .. import units

__all__ = ["CatalogueFigures", "SizedValve", "SizingError", "size_valve", "SIZED_FAMILIES"]

SIZED_FAMILIES = ("two_stage",)
"""Families whose parameter sets :func:`size_valve` can scale."""


MAX_BANDWIDTH = 5000.0
"""Highest 90-degree bandwidth [Hz] :func:`size_valve` accepts."""


class SizingError(P.ParameterError):
    """Catalogue figures the base set cannot be scaled to (one line)."""


@dataclasses.dataclass(frozen=True)
class CatalogueFigures:
    """What a catalogue states (SI).

    Attributes:
        rated_current: rated current [A].
        rated_flow: no-load flow at rated current [m^3/s] ...
        rated_drop: ... at this valve pressure drop [Pa] (both metering edges; ARP 490: 1000 psi).
        supply_pressure: supply pressure [Pa] (``None``: the base set's).
        bandwidth_90deg: -90 deg phase frequency of spool position per current [Hz] (``None``:
            not sized, the scaled set's own).
    """

    rated_current: float
    rated_flow: float
    rated_drop: float
    supply_pressure: float | None = None
    bandwidth_90deg: float | None = None


@dataclasses.dataclass(frozen=True)
class SizedValve:
    """The result of :func:`size_valve`.

    Attributes:
        params: the scaled parameter set.
        sources: dotted name -> source note for every parameter (the base's where unchanged).
        changed: the dotted names the sizing changed, in order.
        achieved: ``rated_flow_L_min`` (at the stated drop), ``bandwidth_90deg_Hz``,
            ``rated_opening_mm``, ``rated_voltage_V`` of the scaled set.
        steps: flow (and bandwidth) evaluations the sizing took.
    """

    params: object
    sources: dict
    changed: tuple
    achieved: dict
    steps: int


def _bench(value: float, unit: str) -> str:
    return f"{float(units.from_si(value, unit)):.4g} {unit}"


def _flow_text(q: float) -> str:
    return f"{_bench(q, 'L/min')} ({_bench(q, 'gpm')})"


def _pressure_text(p: float) -> str:
    return f"{_bench(p, 'bar')} ({_bench(p, 'psi')})"


def _check_figures(fig: CatalogueFigures) -> None:
    for what, value in (("rated current", fig.rated_current), ("rated flow", fig.rated_flow),
                        ("rated-flow valve drop", fig.rated_drop), ("supply pressure", fig.supply_pressure),
                        ("90-deg bandwidth", fig.bandwidth_90deg)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise SizingError(f"{what} must be a positive number, got {value!r}")
    if fig.bandwidth_90deg is not None and fig.bandwidth_90deg > MAX_BANDWIDTH:
        raise SizingError(f"90-deg bandwidth {fig.bandwidth_90deg:g} Hz is above {MAX_BANDWIDTH:g} Hz, beyond any two-stage "
                          "valve (the spool's travel and the pilot's flow bound it to a few hundred Hz)")


def _figures_of(params, drop: float, with_bandwidth: bool) -> tuple[float, float]:
    """(rated flow at ``drop`` [m^3/s], 90-deg bandwidth [Hz] or nan) as ``jaxsv datasheet`` computes them."""
    from ..analysis.datasheet import null_response, rated_flow
    from ..analysis.static_figures import null_bias
    from ..family import get_family

    ir = float(params.torque_motor.i_rated)
    q = float(rated_flow(params, ir, drop=drop))
    if not with_bandwidth:
        return q, math.nan
    i0 = float(null_bias(get_family(params).bench_systems()[0], params, i_rated=ir))
    return q, float(null_response(params, i0).bandwidth_90deg_Hz)


def size_valve(base, figures: CatalogueFigures, *, name: str, flow_rtol: float = 2e-3, bandwidth_rtol: float = 5e-3,
               max_steps: int = 8, progress=None) -> SizedValve:
    """Scale the parameter set ``base`` to a catalogue's ``figures`` (rules: module docstring).

    Args:
        base: a built-in set name, a parameter file path, or a :class:`jaxsv.params.ParamFile`.
        figures: the catalogue's figures (SI).
        name: the new set's name.
        flow_rtol, bandwidth_rtol: relative tolerances on the rated flow and the bandwidth.
        max_steps: most sizing steps before a :class:`SizingError`.
        progress: ``(text) -> None``, told of each step once the figures have been checked.

    Raises:
        SizingError: a family without sizing rules, figures out of range or out of the base
            valve's reach (a port wider than the spool's circumference, a bandwidth the feedback
            spring cannot set).
    """
    from . import ParamFile, read_param_file
    from .plausibility import implausible

    P.require_x64()
    pf = base if isinstance(base, ParamFile) else read_param_file(base)
    label = pf.params.name
    if pf.params.family not in SIZED_FAMILIES:
        raise SizingError(f"--from {label}: a {pf.params.family} valve; catalogue sizing rules exist for the "
                          f"{', '.join(SIZED_FAMILIES)} family only (torque motor, feedback spring, spool ports)")
    _check_figures(figures)
    p0 = pf.params
    tm, fb, sp = p0.torque_motor, p0.feedback_spring, p0.supply
    i0, ir = float(tm.i_rated), figures.rated_current
    k = i0 / ir  # turns ratio Nc' / Nc
    tag = f"sized by `params new` from {label}"
    sources = dict(pf.sources)
    changed = {}

    def put(params, name_, value, note):
        changed[name_] = note
        return P.replace(params, name_, value)

    at = float(tm.Nc) * i0
    power = i0**2 * float(tm.Rc)
    p = put(p0, "torque_motor.i_rated", ir, f"[catalogue] rated current {_bench(ir, 'mA')} ({tag})")
    p = put(p, "torque_motor.Nc", float(tm.Nc) * k,
            f"{tag} for the rated current {_bench(ir, 'mA')}: Nc i_rated = {at:.4g} A-turns kept ({label}: "
            f"{float(tm.Nc):.5g} turns at {_bench(i0, 'mA')}), so the armature torque at rated current is {label}'s")
    p = put(p, "torque_motor.Rc", float(tm.Rc) * k**2,
            f"{tag}: same winding window and copper fill, R_c prop. to Nc^2 (x {k**2:.4g}): rated power i_rated^2 R_c = "
            f"{power * 1e3:.3g} mW kept as {label}'s, rated voltage {ir * float(tm.Rc) * k**2:.3g} V")
    p = put(p, "torque_motor.Lc", float(tm.Lc) * k**2,
            f"{tag}: L_c = Nc^2 / (2 R_g) prop. to Nc^2 (x {k**2:.4g}): electrical corner R_c / (2 L_c) = "
            f"{float(tm.Rc) / (2 * float(tm.Lc)) / (2 * math.pi):.3g} Hz kept")
    if figures.supply_pressure is not None:
        p = put(p, "supply.pressure", figures.supply_pressure,
                f"[catalogue] supply pressure {_pressure_text(figures.supply_pressure)} ({tag})")
    ps = float(p.supply.pressure) - float(sp.return_pressure)
    if figures.rated_drop > ps:
        raise SizingError(f"rated-flow valve drop {_pressure_text(figures.rated_drop)} exceeds the supply pressure "
                          f"{_pressure_text(ps)} above return")

    kf0, w0, xmax0 = float(fb.Kf), float(p0.ports.w), float(p0.spool.xv_max)
    if figures.bandwidth_90deg is not None and not kf0 > 0:
        raise SizingError(f"--from {label}: feedback_spring.Kf = 0 (no feedback spring): the bandwidth cannot be sized")

    def knobs(kf, w):
        q = P.replace(P.replace(p, "ports.w", w), "feedback_spring.Kf", kf)
        return P.replace(q, "spool.xv_max", xmax0 * kf0 / kf)

    target_q, target_f = figures.rated_flow, figures.bandwidth_90deg
    kf, w = kf0, w0
    if progress is not None:
        what = "port width and feedback spring" if target_f is not None else "port width"
        progress(f"coil {float(p.torque_motor.Nc):.5g} turns, {float(p.torque_motor.Rc):.4g} ohm; sizing the {what} by "
                 f"steady flow curves{' and linearisations' if target_f is not None else ''} (compiled on the first "
                 "step: about a minute) ...")
    history = []
    for step in range(1, max_steps + 2):
        trial = knobs(kf, w)
        if implausible(trial):
            raise SizingError(f"rated flow {_flow_text(target_q)} at {_pressure_text(figures.rated_drop)} and "
                              f"{_bench(ir, 'mA')} from {label}: {implausible(trial)[0]}; start from a valve with a larger spool")
        q, f90 = _figures_of(trial, figures.rated_drop, target_f is not None)
        history.append((kf, q, f90))
        if progress is not None:
            bw = f", 90-deg bandwidth {f90:.4g} Hz" if target_f is not None else ""
            progress(f"step {step}: K_f = {kf:.4g} N/m, w = {w * 1e3:.4g} mm: rated flow {_flow_text(q)}{bw}")
        ok_f = target_f is None or abs(f90 / target_f - 1.0) <= bandwidth_rtol
        if abs(q / target_q - 1.0) <= flow_rtol and ok_f:
            break
        if step > max_steps:
            bw = f"; 90-deg bandwidth {f90:.4g} Hz for {target_f:.4g} Hz (K_f = {kf:.4g} N/m)" if target_f else ""
            raise SizingError(f"sizing from {label} did not converge in {max_steps} steps: rated flow "
                              f"{_flow_text(q)} for {_flow_text(target_q)}{bw}")
        kf_new = kf
        if target_f is not None:
            if not math.isfinite(f90):
                raise SizingError(f"{label} scaled to K_f = {kf:.4g} N/m: the spool's phase never reaches -90 deg below 20 kHz")
            slope = 1.0  # Merritt: omega_b proportional to K_f
            if len(history) > 1 and history[-2][0] != kf:
                slope = math.log(f90 / history[-2][2]) / math.log(kf / history[-2][0])
            if not slope > 0.05:
                raise SizingError(f"90-deg bandwidth {target_f:.4g} Hz is out of the reach of {label}'s feedback spring: "
                                  f"{f90:.4g} Hz at K_f = {kf:.4g} N/m and no longer rising with K_f")
            kf_new = kf * math.exp(float(np.clip(math.log(target_f / f90) / slope, -math.log(4.0), math.log(4.0))))
        w *= (target_q / q) * (kf_new / kf)  # Q prop. to w x_v, x_v prop. to 1 / K_f (Merritt)
        kf = kf_new

    if target_f is None:  # the bandwidth the scaled set has
        f90 = _figures_of(trial, figures.rated_drop, True)[1]
    kt = float(p.torque_motor.Kt)
    opening = kt * ir / (float(fb.arm) * kf)
    steps = len(history)
    params = trial
    changed["ports.w"] = (
        f"{tag} for the rated flow {_flow_text(target_q)} at {_pressure_text(figures.rated_drop)} valve drop and "
        f"{_bench(ir, 'mA')}: Merritt's orifice equation Q = C_d w x_v sqrt(dp / rho) (both metering edges), w prop. to "
        f"Q / x_v, refined on jaxsv's steady flow curve in {steps} steps: {_flow_text(q)}"
    )
    if target_f is not None:
        changed["feedback_spring.Kf"] = (
            f"{tag} for the 90-deg bandwidth {target_f:.4g} Hz: Merritt's force-feedback valve omega_b = "
            f"r (r+b) K_f K_qp / (A_v K_an) prop. to K_f (pilot and spool kept), secant steps on jaxsv's linearisation "
            f"at the null: {f90:.4g} Hz in {steps} steps ({label}: {history[0][2]:.4g} Hz at {kf0:.4g} N/m)"
        )
        changed["spool.xv_max"] = (
            f"{tag}: scaled with the rated opening K_t i_rated / ((r+b) K_f) = {_bench(opening, 'mm')}, "
            f"{xmax0 * kf0 / kf / opening:.3g} x it as in {label}"
        )
    sources.update(changed)
    achieved = {"rated_flow_L_min": float(units.from_si(q, "L/min")), "bandwidth_90deg_Hz": f90,
                "rated_opening_mm": opening * 1e3, "rated_voltage_V": ir * float(params.torque_motor.Rc)}
    return SizedValve(dataclasses.replace(params, name=name), sources, tuple(changed), achieved, steps)


