"""Static figures of a servovalve read from its static curves, as SAE ARP 490 defines them.

Figures (SI; :meth:`StaticFigures.bench` converts to L/min, bar, mA and %):

* rated flow, flow gains, symmetry, linearity, null bias: :func:`flow_figures`, :func:`null_bias`
  (no-load flow curve, :func:`jaxsv.analysis.static_curves.flow_curve`);
* pressure gain: :func:`pressure_gain`; leakage: :func:`leakage` (blocked ports);
* hysteresis and threshold: :mod:`jaxsv.analysis.quasi_static`;
* all of them for one valve: :func:`static_characteristics`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import family, units
from ..system import System
from .operating_point import OperatingPointError
from .quasi_static import QuasiStaticSweep, Threshold, hysteresis, quasi_static_sweep, threshold
from .static_curves import StaticCurve, _failed, bench_systems, flow_curve, leakage_curve, pressure_curve, rated_current

__all__ = [
    "FlowFigures",
    "PressureGain",
    "Leakage",
    "StaticFigures",
    "StaticCharacteristics",
    "flow_figures",
    "null_bias",
    "pressure_gain",
    "leakage",
    "static_characteristics",
]


# --------------------------------------------------------------------------------------------
# figures


# The figures' array helpers are compiled as one program each: called eagerly (by the
# datasheet), each of their operations would otherwise be compiled on its own.
@jax.jit
def _interp_zero(x, y):
    """First ``x`` where ``y`` crosses zero (linear interpolation); nan if it does not."""
    y = jnp.where(jnp.isfinite(y), y, jnp.nan)
    s = jnp.sign(y)
    cross = (s[:-1] * s[1:] <= 0) & jnp.isfinite(y[:-1]) & jnp.isfinite(y[1:]) & (y[:-1] != y[1:])
    j = jnp.argmax(cross)
    x0, x1, y0, y1 = x[j], x[j + 1], y[j], y[j + 1]
    xz = x0 - y0 * (x1 - x0) / jnp.where(y1 != y0, y1 - y0, 1.0)
    return jnp.where(jnp.any(cross), xz, jnp.nan)


@jax.jit
def _interp_at(x, y, x0):
    """``y`` at ``x0`` by linear interpolation on increasing ``x`` (nan outside)."""
    inside = (x0 >= jnp.min(x)) & (x0 <= jnp.max(x))
    return jnp.where(inside, jnp.interp(x0, x, y), jnp.nan)


@jax.jit
def _gain_through(i, y, i0, y0, mask):
    """Least-squares slope of ``y - y0 = K (i - i0)`` over ``mask`` (a line through the null)."""
    d = jnp.where(mask, i - i0, 0.0)
    e = jnp.where(mask, y - y0, 0.0)
    den = jnp.sum(d * d)
    return jnp.where(den > 0, jnp.sum(d * e) / jnp.where(den > 0, den, 1.0), jnp.nan)


class FlowFigures(NamedTuple):
    """Figures of a no-load flow curve (SI; fractions for %). See :func:`flow_figures`."""

    null_bias: Any  # A
    rated_flow: Any  # m^3/s at +rated current
    rated_flow_negative: Any  # m^3/s at -rated current
    flow_gain: Any  # m^3/(s A), nominal
    flow_gain_positive: Any  # m^3/(s A)
    flow_gain_negative: Any  # m^3/(s A)
    symmetry: Any  # 1
    linearity: Any  # 1
    static_gain: Any  # m/A, spool position per current (nan without an x_v output)


@eqx.filter_jit
def flow_figures(curve: StaticCurve, i_rated) -> FlowFigures:
    """Figures of a no-load flow curve, as SAE ARP 490 defines them (pure; jit-able):

    * **null bias**: the input current required to bring the valve to null (zero control
      flow), excluding hysteresis: the zero crossing of the flow curve [A];
    * **rated flow**: the control flow at rated current, no load [m^3/s] (``rated_flow_negative``
      at minus rated current);
    * **nominal flow gain**: the slope of the *normal flow gain line*, the straight line
      through the null that fits the flow curve with least (squared) deviation over the rated
      current range ``|i| <= i_rated`` [m^3/(s A)];
    * **polarity gains**: the same fit over each side of the null within the rated range;
    * **symmetry**: the difference of the two polarity gains relative to the larger,
      ``(K+ - K-) / max(|K+|, |K-|)`` (signed; ARP 490 quotes its magnitude in %);
    * **linearity**: the largest deviation of the flow curve from the nominal flow gain line,
      measured in current, ``max |i - (i_null + Q / K)|`` over the rated range, relative to
      rated current;
    * **static gain**: the same least-squares line for the spool position ``x_v`` [m/A].

    Args:
        curve: a steady flow curve or a quasi-static branch (outputs ``Q_L`` and, for the
            static gain, ``x_v``).
        i_rated: rated current [A].
    """
    order = jnp.argsort(curve.current)  # a down branch runs backwards
    i, q = curve.current[order], curve["Q_L"][order]
    ir = jnp.asarray(i_rated, dtype=jnp.float64)
    i0 = _interp_zero(i, q)
    rated = (jnp.abs(i) <= ir * (1.0 + 1e-9)) & jnp.isfinite(q)
    K = _gain_through(i, q, i0, 0.0, rated)
    Kp = _gain_through(i, q, i0, 0.0, rated & (i > i0))
    Kn = _gain_through(i, q, i0, 0.0, rated & (i < i0))
    sym = (Kp - Kn) / jnp.maximum(jnp.abs(Kp), jnp.abs(Kn))
    dev = jnp.where(rated, jnp.abs(i - (i0 + q / K)), 0.0)
    lin = jnp.max(dev) / ir
    if "x_v" in curve.outputs:
        xv = curve["x_v"][order]
        G = _gain_through(i, xv, i0, _interp_at(i, xv, i0), rated & jnp.isfinite(xv))
    else:
        G = jnp.asarray(jnp.nan)
    return FlowFigures(i0, _interp_at(i, q, ir), _interp_at(i, q, -ir), K, Kp, Kn, sym, lin, G)


def null_bias(system: System, params, *, i_rated=None, points=41, drive_per_ampere=None):
    """Null bias [A] (ARP 490: the current that brings the valve to zero control flow, no
    load): zero crossing of the no-load flow curve over ``+-i_rated``, refined on a second grid
    of the same size spanning two grid steps around the first estimate."""
    ir = float(rated_current(params, i_rated))
    grid = jnp.linspace(-ir, ir, points)
    c = flow_curve(system, params, grid, drive_per_ampere=drive_per_ampere)
    i0 = float(_interp_zero(c.current, c["Q_L"]))
    if not np.isfinite(i0):
        raise OperatingPointError(
            f"the no-load flow does not cross zero within +-{ir * 1e3:g} mA (rated current): no null "
            f"(spool on its stop, or failed steady states at {_failed(c)})"
        )
    h = 2.0 * ir * 2.0 / (points - 1)
    fine = flow_curve(system, params, i0 + jnp.linspace(-h, h, points), start=i0, drive_per_ampere=drive_per_ampere)
    i1 = _interp_zero(fine.current, fine["Q_L"])
    return jnp.where(jnp.isfinite(i1), i1, i0)



class PressureGain(NamedTuple):
    """Blocked-port pressure gain (see :func:`pressure_gain`)."""

    gain: Any  # Pa/A, average slope between -fraction and +fraction of (Ps - Pr)
    null_slope: Any  # Pa/A, local slope dP_L/di at the null current
    current_low: Any  # A, where P_L = -fraction (Ps - Pr)
    current_high: Any  # A, where P_L = +fraction (Ps - Pr)
    null_current: Any  # A, where P_L = 0 with blocked ports
    curve: StaticCurve  # the pressure curve the gain was read from


def pressure_gain(system: System, params, *, start=0.0, i_rated=None, fraction=0.4, points=41,
                  drive_per_ampere=None) -> PressureGain:
    """Pressure gain (ARP 490: the rate of change of load pressure drop with input current at
    zero control flow, i.e. blocked ports, specified as the average slope of the pressure
    curve between ``-fraction`` and ``+fraction`` (40 %) of the maximum load pressure drop
    ``Ps - Pr``).

    Two passes on blocked ports (``system`` = ``bench_systems(valve)[1]``), continued from
    ``start`` (the null bias): a tiny grid of +-1e-5 rated current around ``start`` gives the
    local slope at the null; a second grid spanning four times ``fraction (Ps - Pr) / slope``
    (at most rated current) brackets the +-40 % points, found by interpolation; the gain is the
    secant ``2 fraction (Ps - Pr) / (i_high - i_low)``.
    """
    ir = float(rated_current(params, i_rated))
    Ps, Pr = family.get_family(params).supply_pressures(params)
    dP = float(Ps - Pr)
    target = fraction * dP
    start = float(start)
    h = 1e-5 * ir  # x_v ~ nm: well inside the edge rounding, where P_L(i) is still linear
    near = pressure_curve(system, params, start + jnp.linspace(-h, h, points), start=start, drive_per_ampere=drive_per_ampere)
    if not bool(jnp.all(near.ok)):
        raise OperatingPointError(f"no blocked-port steady state near the null at {_failed(near)}")
    i, p = near.current, near["P_L"]
    slope = float(_gain_through(i, p, jnp.mean(i), jnp.mean(p), jnp.ones_like(i, dtype=bool)))
    span = min(4.0 * target / abs(slope), ir) if slope != 0 and np.isfinite(slope) else ir
    for _ in range(3):
        curve = pressure_curve(system, params, start + jnp.linspace(-span, span, points), start=start,
                               drive_per_ampere=drive_per_ampere)
        i, p = curve.current, curve["P_L"]
        lo, hi = _interp_zero(i, p + target), _interp_zero(i, p - target)
        if np.isfinite(float(lo)) and np.isfinite(float(hi)) or span >= ir:
            break
        span = min(4.0 * span, ir)
    gain = 2.0 * target / (hi - lo)
    i_null = _interp_zero(i, p)
    return PressureGain(gain, jnp.asarray(slope), lo, hi, i_null, curve)


class Leakage(NamedTuple):
    """Internal leakage at one current with blocked ports [m^3/s] (see :func:`leakage`)."""

    total: Any  # Q_supply: pilot + power stage ("null leakage" at the null)
    pilot: Any  # Q_pilot ("pilot leakage", ARP 490 "tare flow" of the first stage)
    spool: Any  # Q_spool_supply (power-stage leakage)
    current: Any  # A


def leakage(system: System, params, *, current=0.0, drive_per_ampere=None) -> Leakage:
    """Internal leakage (ARP 490: total internal flow from pressure to return with zero control
    flow, usually measured at null, where a critical-centre spool leaks most: the *null
    leakage*) at ``current`` [A] on blocked ports, split into pilot stage and power stage
    (seed 002 sec. 4.1 reports both; ``nan`` where the valve does not split it)."""
    c = leakage_curve(system, params, jnp.full((1,), float(current)), start=float(current), drive_per_ampere=drive_per_ampere)
    part = {n: c[n][0] if n in c.outputs else jnp.full_like(c["Q_supply"][0], jnp.nan) for n in ("Q_pilot", "Q_spool_supply")}
    return Leakage(c["Q_supply"][0], part["Q_pilot"], part["Q_spool_supply"], c.current[0])

# --------------------------------------------------------------------------------------------
# everything for one valve


class StaticFigures(NamedTuple):
    """The static figures of a valve, SI (fractions for %). :meth:`bench` converts."""

    rated_current: Any  # A
    static_gain: Any  # m/A
    rated_flow: Any  # m^3/s (at the parameter set's supply pressure)
    flow_gain: Any  # m^3/(s A)
    flow_gain_positive: Any
    flow_gain_negative: Any
    symmetry: Any  # 1
    linearity: Any  # 1
    null_bias: Any  # A
    pressure_gain: Any  # Pa/A (+-40 % secant)
    pressure_gain_null: Any  # Pa/A (local slope at null)
    pilot_leakage: Any  # m^3/s
    spool_leakage: Any  # m^3/s
    null_leakage: Any  # m^3/s (pilot + spool at null)
    hysteresis: Any  # 1
    threshold: Any  # 1

    def bench(self) -> dict:
        """The figures in bench units: mA, mm/mA, L/min, L/min/mA, bar/mA, %."""
        f = lambda v, unit: float(units.from_si(float(v), unit))
        return {
            "rated_current_mA": f(self.rated_current, "mA"),
            "static_gain_mm_per_mA": f(self.static_gain, "mm/mA"),
            "rated_flow_L_min": f(self.rated_flow, "L/min"),
            "no_load_flow_gain_L_min_per_mA": f(self.flow_gain, "L/min/mA"),
            "flow_gain_positive_L_min_per_mA": f(self.flow_gain_positive, "L/min/mA"),
            "flow_gain_negative_L_min_per_mA": f(self.flow_gain_negative, "L/min/mA"),
            "pressure_gain_bar_per_mA": f(self.pressure_gain, "bar/mA"),
            "pressure_gain_null_bar_per_mA": f(self.pressure_gain_null, "bar/mA"),
            "pilot_leakage_L_min": f(self.pilot_leakage, "L/min"),
            "spool_leakage_L_min": f(self.spool_leakage, "L/min"),
            "null_leakage_L_min": f(self.null_leakage, "L/min"),
            "null_bias_mA": f(self.null_bias, "mA"),
            "hysteresis_pct": 100.0 * float(self.hysteresis),
            "threshold_pct": 100.0 * float(self.threshold),
            "linearity_pct": 100.0 * float(self.linearity),
            "symmetry_pct": 100.0 * float(self.symmetry),
        }


class StaticCharacteristics(NamedTuple):
    """The curves of :func:`static_characteristics` and the figures read from them."""

    figures: StaticFigures
    flow: StaticCurve
    pressure: PressureGain
    leakage: Leakage
    sweep: QuasiStaticSweep
    threshold: Threshold


def static_characteristics(valve, params, *, i_rated=None, points=41, sweep_period=2.0, samples=2001,
                           detection=None, settings=None) -> StaticCharacteristics:
    """Every static figure of ``valve`` (a valve part, e.g. ``TwoStageValve(drive="current")``;
    ``None``: the bench systems of the parameter set's family, :meth:`jaxsv.family.Family.bench_systems`)
    with parameter set ``params`` at its supply pressure and temperature:

    1. the steady no-load flow curve over ``+-i_rated`` (``points`` currents), the null bias
       refined on a second grid, and the flow figures (:func:`flow_figures`);
    2. the blocked-port pressure gain around the null (:func:`pressure_gain`) and the leakage
       at the null (:func:`leakage`);
    3. a quasi-static no-load sweep over +-rated current of period ``sweep_period`` [s] for
       the hysteresis (:func:`hysteresis`), and the threshold test (:func:`threshold`).
    """
    no_load, blocked = family.get_family(params).bench_systems() if valve is None else bench_systems(valve)
    ir = rated_current(params, i_rated)
    flow = flow_curve(no_load, params, jnp.linspace(-ir, ir, points))
    if not bool(jnp.all(flow.ok)):
        raise OperatingPointError(f"no steady no-load state at {_failed(flow)}")
    ff = flow_figures(flow, ir)
    i0 = null_bias(no_load, params, i_rated=ir, points=points)
    ff = ff._replace(null_bias=i0)
    pg = pressure_gain(blocked, params, start=float(i0), i_rated=ir, points=points)
    lk = leakage(blocked, params, current=float(i0))
    sw = quasi_static_sweep(no_load, params, amplitude=ir, period=sweep_period, samples=samples, settings=settings)
    hy = hysteresis(sw, ir)
    th = threshold(no_load, params, center=float(i0), rate=4.0 * float(ir) / sweep_period, i_rated=ir, samples=samples,
                   detection=1e-3 * jnp.abs(ff.rated_flow) if detection is None else detection, settings=settings)
    fig = StaticFigures(
        rated_current=ir, static_gain=ff.static_gain, rated_flow=ff.rated_flow, flow_gain=ff.flow_gain,
        flow_gain_positive=ff.flow_gain_positive, flow_gain_negative=ff.flow_gain_negative, symmetry=ff.symmetry,
        linearity=ff.linearity, null_bias=i0, pressure_gain=pg.gain, pressure_gain_null=pg.null_slope,
        pilot_leakage=lk.pilot, spool_leakage=lk.spool, null_leakage=lk.total, hysteresis=hy, threshold=th.threshold,
    )
    return StaticCharacteristics(fig, flow, pg, lk, sw, th)
