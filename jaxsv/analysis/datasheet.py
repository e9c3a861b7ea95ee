"""A servovalve datasheet: the catalogue figures of a parameter set, in bench units.

:func:`datasheet` runs the static characteristics of :mod:`jaxsv.analysis.static` (SAE ARP 490
definitions) and the small-signal frequency response of :mod:`jaxsv.analysis.frequency` at
one operating condition and returns a flat dict, as a catalogue page or a bench acceptance
sheet lists them. Static figures are steady-state (or quasi-static) properties, the same
whether the coil is driven by a current amplifier or a voltage: they are computed on the
current-driven valve (the bench set-up); ``drive`` chooses the input of the frequency response.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import parameters, units
from ..family import get_family
from ..parameters import require_x64
from .frequency import servo_metrics
from .operating_point import _RATE_SCALE, OperatingPointError
from .quasi_static import _without_coulomb_friction
from .static_curves import _drive_per_ampere, _rest_inputs, bench_systems, drive_channel, flow_curve, linear_model, rated_current
from .static_figures import flow_figures, static_characteristics

__all__ = ["datasheet", "rated_flow", "null_response", "DATASHEET_KEYS", "DATASHEET_UNITS", "RATED_FLOW_DROP"]

RATED_FLOW_DROP = 1000.0 * 6894.757293168361
"""Valve pressure drop of the rated-flow test [Pa]: 1000 psi (ARP 490 / MIL-V-27162 rate
flow at 1000 psi total valve drop, i.e. supply minus return with the ports shorted)."""

DATASHEET_KEYS = (
    "rated_current_mA",
    "static_gain_mm_per_mA",
    "rated_flow_L_min",
    "no_load_flow_gain_L_min_per_mA",
    "pressure_gain_bar_per_mA",
    "pressure_gain_null_bar_per_mA",
    "pilot_leakage_L_min",
    "null_leakage_L_min",
    "null_bias_mA",
    "hysteresis_pct",
    "threshold_pct",
    "linearity_pct",
    "symmetry_pct",
    "bandwidth_3dB_Hz",
    "bandwidth_90deg_Hz",
)
"""The figures of a datasheet, in order (each key names its unit)."""

DATASHEET_UNITS = {
    "rated_current_mA": "mA",
    "static_gain_mm_per_mA": "mm/mA",
    "rated_flow_L_min": "L/min",
    "no_load_flow_gain_L_min_per_mA": "L/min/mA",
    "pressure_gain_bar_per_mA": "bar/mA",
    "pressure_gain_null_bar_per_mA": "bar/mA",
    "pilot_leakage_L_min": "L/min",
    "null_leakage_L_min": "L/min",
    "null_bias_mA": "mA",
    "hysteresis_pct": "%",
    "threshold_pct": "%",
    "linearity_pct": "%",
    "symmetry_pct": "%",
    "bandwidth_3dB_Hz": "Hz",
    "bandwidth_90deg_Hz": "Hz",
}

DESCRIPTIONS = {
    "rated_current_mA": "rated current",
    "static_gain_mm_per_mA": "spool position per current (least-squares line through null, rated range)",
    "rated_flow_L_min": "no-load flow at rated current, 1000 psi valve drop",
    "no_load_flow_gain_L_min_per_mA": "nominal no-load flow gain (at the supply pressure)",
    "pressure_gain_bar_per_mA": "blocked-port pressure gain, average slope within +-40 % of supply",
    "pressure_gain_null_bar_per_mA": "blocked-port pressure gain, local slope at the null bias",
    "pilot_leakage_L_min": "pilot-stage flow at null, blocked ports",
    "null_leakage_L_min": "total internal leakage at null, blocked ports",
    "null_bias_mA": "current for zero no-load flow",
    "hysteresis_pct": "largest up/down current difference at equal flow, % rated",
    "threshold_pct": "current increment after a reversal until the flow moves back 0.1 % of rated flow, % rated",
    "linearity_pct": "largest current deviation from the nominal gain line, % rated",
    "symmetry_pct": "(K+ - K-) / max(K+, K-) of the polarity flow gains",
    "bandwidth_3dB_Hz": "x_v per drive: -3 dB amplitude frequency (linearised at null)",
    "bandwidth_90deg_Hz": "x_v per drive: -90 deg phase frequency (linearised at null)",
}
"""One line per figure (for printed tables)."""


def _at_conditions(params, supply_pressure, temperature):
    """``params`` with the power circuit's supply pressure and temperature replaced."""
    supply = get_family(params).power_circuit().supply
    if supply_pressure is not None:
        params = parameters.replace(params, f"{supply}.pressure", supply_pressure)
    if temperature is not None:
        params = parameters.replace(params, f"{supply}.temperature", temperature)
    sec = getattr(params, supply)
    if float(sec.pressure) <= float(sec.return_pressure):
        raise ValueError(
            f"supply pressure {float(sec.pressure) / 1e6:g} MPa is not above the return pressure "
            f"{float(sec.return_pressure) / 1e6:g} MPa"
        )
    return params


@eqx.filter_jit  # one program (evaluated eagerly, the model was some fifty small ones)
def _steady_residual(system, x, u, params):
    """The operating point's residual at ``x``: the largest scaled state rate,
    ``max |dx/dt / scale| / _RATE_SCALE``."""
    return jnp.max(jnp.abs(system.rhs(0.0, x, u, params) / system.state_scales(params) / _RATE_SCALE))


def _null_state(system, params, current_system, x_current, i0):
    """State and inputs of ``system`` (drive ``voltage`` or ``current``) at the null from the
    null state of the current-driven ``current_system``: the same states plus the coil current
    state ``i0`` [A] of a voltage drive."""
    names_c = current_system.state_names
    drive = drive_channel(system)
    u = _rest_inputs(system, drive, i0 * _drive_per_ampere(system, params, drive))
    missing = [n for n in system.state_names if n not in names_c]
    if any(n != get_family(params).bench.coil_current for n in missing):
        raise ValueError(f"cannot build the null state of {type(system).__name__}: states {missing} unknown")
    x = jnp.stack([x_current[names_c.index(n)] if n in names_c else jnp.asarray(i0, dtype=jnp.float64)
                   for n in system.state_names])
    res = float(_steady_residual(system, x, u, params))
    if not np.isfinite(res) or res > 1e-6:
        raise OperatingPointError(f"the null state of the {drive}-driven valve is not steady (residual {res:.2e})")
    return x, u, drive


def rated_flow(params, i_rated, *, drop: float = RATED_FLOW_DROP, points: int = 41):
    """No-load flow [m^3/s] at rated current ``i_rated`` [A] with valve pressure drop ``drop``
    [Pa] (ARP 490's rated-flow test: the power supply set to return + ``drop``, ports shorted),
    read from the steady flow curve over +-``i_rated`` at ``points`` currents."""
    fam = get_family(params)
    supply = getattr(params, fam.power_circuit().supply)
    p_rated = parameters.replace(params, fam.supply_pressure_name(), supply.return_pressure + drop)
    ir = jnp.asarray(i_rated, dtype=jnp.float64)
    return flow_figures(flow_curve(fam.bench_systems()[0], p_rated, jnp.linspace(-ir, ir, points)), ir).rated_flow


def null_response(params, i0: float, drive: str | None = None):
    """:func:`jaxsv.analysis.servo_metrics` of the spool position per ``drive`` input (default:
    the bench's drive), linearised at the no-load steady state at the null bias ``i0`` [A]."""
    fam = get_family(params)
    drive = fam.bench.drive if drive is None else drive
    no_load_c = fam.bench_systems()[0]
    null = flow_curve(no_load_c, params, jnp.full((1,), i0), start=i0)
    if not bool(null.ok[0]):
        raise OperatingPointError(f"no steady no-load state at the null bias {i0 * 1e3:.4g} mA")
    system = no_load_c if drive == fam.bench.drive else bench_systems(fam.valve(drive))[0]
    x, u, channel = _null_state(system, params, no_load_c, null.states[0], i0)
    # Coulomb friction has no small-signal slope on a sliding spool, and linearised at rest its
    # smooth form is an arbitrary viscous damper F_c / v_friction: the bandwidths are those of
    # the valve without it (friction shows in hysteresis and threshold)
    return servo_metrics(linear_model(system, _without_coulomb_friction(params), x, u, channel), channel, "x_v")


def datasheet(params, *, supply_pressure=None, temperature=None, drive: str | None = None, i_rated=None,
              points: int = 41, sweep_period: float = 2.0, rated_drop: float = RATED_FLOW_DROP) -> dict:
    """The catalogue figures of a parameter set (bench units; the keys carry the unit).

    Args:
        params: the valve's parameter set (faults applied, if any).
        supply_pressure: supply pressure [Pa] of the family's power circuit (default: the
            parameter set's).
        temperature: oil temperature [K] of that circuit (default: the parameter set's).
        drive: one of the family's drives (two-stage: ``"current"``, a current amplifier, or
            ``"voltage"``, the coil voltage of seed 000 eq. 1): the input of the frequency
            response (default: the bench's drive); static figures do not depend on it (they use
            the family's bench).
        i_rated: rated current [A] (default: the family's rated command, ``bench.rated``).
        points, sweep_period: grid size of the steady curves and period [s] of the quasi-static
            sweep (see :func:`jaxsv.analysis.static.static_characteristics`).
        rated_drop: valve pressure drop [Pa] of the rated flow figure (default 1000 psi).

    Returns:
        dict with the keys of :data:`DATASHEET_KEYS` (floats) and ``conditions`` (supply and
        return pressure [MPa], temperature [degC], fluid, drive, parameter-set name).

    Definitions (SAE ARP 490, see :mod:`jaxsv.analysis.static`): rated flow is the no-load flow
    at rated current with ``rated_drop`` valve pressure drop (supply set to return + ``rated_drop``
    for this figure alone, :func:`rated_flow`); every other figure is at the given supply pressure and temperature. The
    bandwidths are those of the spool position per drive input, linearised at the null
    (:func:`jaxsv.analysis.servo_metrics`) with Coulomb friction left out (a sliding spool's
    friction has no small-signal slope; the amplitude-dependent response of a binding spool is
    a job for a simulated frequency sweep).
    """
    require_x64()
    fam = get_family(params)
    drive = fam.bench.drive if drive is None else drive
    if drive not in fam.drives:
        raise ValueError(f"drive must be one of {', '.join(map(repr, fam.drives))} for the {fam.name} valve, got {drive!r}")
    params = _at_conditions(params, supply_pressure, temperature)
    ir = rated_current(params, i_rated)
    sc = static_characteristics(None, params, i_rated=ir, points=points, sweep_period=sweep_period)
    figs = sc.figures.bench()

    rated = rated_flow(params, ir, drop=rated_drop, points=points)
    sm = null_response(params, float(sc.figures.null_bias), drive)
    supply = getattr(params, fam.power_circuit().supply)

    out = {k: figs[k] for k in DATASHEET_KEYS if k in figs}
    out["rated_flow_L_min"] = float(units.from_si(float(rated), "L/min"))
    out["bandwidth_3dB_Hz"] = float(sm.bandwidth_3dB_Hz)
    out["bandwidth_90deg_Hz"] = float(sm.bandwidth_90deg_Hz)
    out = {k: out[k] for k in DATASHEET_KEYS}
    out["conditions"] = {
        "supply_pressure_MPa": float(supply.pressure) / 1e6,
        "return_pressure_MPa": float(supply.return_pressure) / 1e6,
        "temperature_C": float(units.from_si(float(supply.temperature), "degC")),
        "fluid": getattr(params, fam.power_circuit().fluid).name,
        "drive": drive,
        "params": params.name,
        "rated_flow_valve_drop_psi": float(units.from_si(rated_drop, "psi")),
    }
    return out
