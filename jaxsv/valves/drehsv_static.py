"""Static characteristics of the DREHSV as seed 002 sec. 4.1 reports them (Figs. 9-11):
pressure gain, flow gain, pilot-stage and power-stage null leakage of one hydraulic system,
from steady states of the valve in its spool-position loop (:func:`jaxsv.analysis.static.steady_states`).

Definitions (the paper gives none; those of ISO 10770-1 / SAE ARP 490):

* pressure gain: slope of the blocked-port load pressure against the bench command where
  ``|P_L| <= 40 %`` of the supply pressure (a least-squares line);
* flow gain: the *normal* flow gain, slope of the least-squares line through the no-load flow
  curve over the whole rated command range; ``flow_gain_null`` is the slope at the null (for an
  underlapped valve about twice the normal one);
* leakage: supply-to-return flow of system 1 with blocked ports at the null command, split into
  the pilot bridges of system 1 and its power stage.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..analysis.static import steady_states
from .drehsv_family import FAMILY


class DrehsvStatic(NamedTuple):
    """Static figures of hydraulic system 1 (SI: Pa/A, m^3/s/A, m^3/s) and the curves behind them."""

    pressure_gain: float
    flow_gain: float
    flow_gain_null: float
    pilot_leakage: float
    power_leakage: float
    null_bias: float  # command [A] where the blocked-port load pressure is zero
    flow: object  # StaticCurve on the no-load bench, +-rated
    pressure: object  # StaticCurve on the blocked-port bench, near the null
    leakage: object  # StaticCurve on the blocked-port bench, +-rated (None unless asked for)


def _line_slope(x, y, mask):
    x, y, w = np.asarray(x), np.asarray(y), np.asarray(mask, dtype=float)
    xm, ym = np.sum(w * x) / np.sum(w), np.sum(w * y) / np.sum(w)
    return float(np.sum(w * (x - xm) * (y - ym)) / np.sum(w * (x - xm) ** 2))


def static_figures(params, *, flow_points: int = 41, pressure_points: int = 41, pressure_span=None,
                   leakage_curve: bool = False) -> DrehsvStatic:
    """Static figures of ``params`` (a :class:`~jaxsv.valves.drehsv.DrehsvParams`).

    Args:
        flow_points: commands over +-rated for the no-load flow curve.
        pressure_points: commands over ``+-pressure_span`` [A] (default 3 % of rated) for the
            blocked-port curve, centred on the null bias.
        leakage_curve: also the blocked-port curve over +-rated (``pressure_points`` commands).
    """
    no_load, blocked = FAMILY.bench_systems()
    b = FAMILY.bench
    i_r = float(params.loop.i_rated)
    flow = steady_states(no_load, params, jnp.linspace(-i_r, i_r, flow_points))
    span = 0.03 * i_r if pressure_span is None else pressure_span
    # the null bias: where the no-load flow curve crosses zero
    q = np.asarray(flow[b.load_flow])
    i_f = np.asarray(flow.current)
    bias = float(np.interp(0.0, q, i_f)) if np.all(np.diff(q) > 0) else 0.0
    pres = steady_states(blocked, params, bias + jnp.linspace(-span, span, pressure_points), start=bias)
    Ps = float(params.supply1.pressure)
    P_L = np.asarray(pres[b.load_pressure])
    i_p = np.asarray(pres.current)
    k_p = _line_slope(i_p, P_L, np.abs(P_L) <= 0.4 * Ps)
    null = int(np.argmin(np.abs(i_p - bias)))
    mid = flow_points // 2
    k_q0 = float((q[mid + 1] - q[mid - 1]) / (i_f[mid + 1] - i_f[mid - 1]))
    return DrehsvStatic(
        pressure_gain=k_p,
        flow_gain=_line_slope(i_f, q, np.isfinite(q)),
        flow_gain_null=k_q0,
        pilot_leakage=float(np.asarray(pres[b.pilot_leakage])[null]),
        power_leakage=float(np.asarray(pres[b.power_leakage])[null]),
        null_bias=bias,
        flow=flow,
        pressure=pres,
        leakage=steady_states(blocked, params, jnp.linspace(-i_r, i_r, pressure_points), start=bias) if leakage_curve else None,
    )
