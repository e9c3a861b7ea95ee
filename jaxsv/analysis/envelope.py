"""Frequency-response envelopes over operating grids (seed 000 sec. 4, Fig. 4).

A grid has named axes; each axis is a parameter (``"supply.temperature"`` [K],
``"supply.pressure"`` [Pa], any dotted parameter name) or a fault magnitude
(``"fault:nozzle_clog_left"``). Every grid point is solved for its operating point, linearised
and its frequency response evaluated (modal form), all as one vmapped computation that
:func:`jaxsv.batching.map_batched` chunks and shards across devices. The envelope is the min and
max of magnitude and phase per frequency, with the range of both bandwidths and the nominal
curve; points whose operating point fails are recorded (``ok``) and left out, never averaged in.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import parameters as P
from ..batching import map_batched
from ..family import get_family
from ..faults import apply_fault
from .frequency import ServoMetrics, _to_bode, frequency_response, servo_metrics
from .linear import linearize
from .operating_point import operating_point

__all__ = ["grid_params", "PointResponse", "FrequencyPoint", "Envelope", "frequency_envelope", "AXIS_ALIASES"]

AXIS_ALIASES = {"temperature": "temperature", "pressure": "pressure", "supply_pressure": "pressure"}
"""Axis names for the fields of the family's power-circuit supply section (``supply.pressure``
for the two-stage valve; :meth:`jaxsv.family.Family.power_circuit`)."""


def _set_axis(params, axis: str, value):
    if axis.startswith("fault:"):
        return apply_fault(params, axis[len("fault:"):], value)
    if axis in AXIS_ALIASES:
        axis = f"{get_family(params).power_circuit().supply}.{AXIS_ALIASES[axis]}"
    return P.replace(params, axis, value)


def grid_params(params, axes: Mapping[str, object]):
    """The Cartesian product of the axes applied to ``params``: a parameter set with one
    leading batch axis (row-major over the axes in order), and the grid's shape."""
    names = list(axes)
    values = [np.asarray(axes[n], dtype=float).ravel() for n in names]
    for n, v in zip(names, values):
        if v.size == 0:
            raise ValueError(f"grid axis {n!r} has no values")
        _set_axis(params, n, float(v[0]))  # checks the name and the range now, with a clear error
        _set_axis(params, n, float(v[-1]))
    mesh = np.array(list(itertools.product(*values))) if names else np.zeros((1, 0))

    def one(row):
        p = params
        for k, n in enumerate(names):
            p = _set_axis(p, n, row[k])
        return p

    return jax.vmap(one)(jnp.asarray(mesh)), tuple(v.size for v in values)


class PointResponse(NamedTuple):
    """Normalised frequency response and servovalve metrics of one grid point."""

    magnitude_dB: jnp.ndarray
    phase_deg: jnp.ndarray
    metrics: ServoMetrics
    ok: jnp.ndarray


class FrequencyPoint(eqx.Module):
    """Operating point, linearisation and frequency response of one parameter set: the
    function an envelope maps over its grid."""

    system: object = eqx.field(static=True)
    input: str = eqx.field(static=True)
    output: str = eqx.field(static=True)
    freq_Hz: jnp.ndarray
    inputs: dict
    method: str = eqx.field(static=True, default="modal")

    def __call__(self, params) -> PointResponse:
        op = operating_point(self.system, params, self.inputs, throw=False)
        ss = linearize(self.system, params, op, inputs=[self.input], outputs=[self.output])
        h = frequency_response(ss, self.freq_Hz, method=self.method)
        bd = _to_bode(self.freq_Hz, h, ss.dc_gain()[0, 0].astype(jnp.complex128))
        m = servo_metrics(ss, freq_Hz=self.freq_Hz, method=self.method)
        ok = op.ok & jnp.all(jnp.isfinite(bd.magnitude_dB)) & jnp.all(jnp.isfinite(bd.phase_deg))
        return PointResponse(bd.magnitude_dB, bd.phase_deg, m, ok)


class Envelope(NamedTuple):
    """Min/max magnitude [dB] and phase [deg] per frequency over the grid points that solved,
    the nominal curve, the bandwidth ranges [Hz], and every point's response (grid-shaped)."""

    freq_Hz: np.ndarray
    magnitude_min_dB: np.ndarray
    magnitude_max_dB: np.ndarray
    phase_min_deg: np.ndarray
    phase_max_deg: np.ndarray
    nominal: PointResponse
    bandwidth_3dB_Hz: tuple
    bandwidth_90deg_Hz: tuple
    points: PointResponse
    axes: dict
    shape: tuple

    @property
    def n_failed(self) -> int:
        return int(np.size(self.points.ok) - np.count_nonzero(self.points.ok))


def frequency_envelope(system, params, axes: Mapping[str, object], *, input: str, output: str, freq_Hz=None,
                       inputs=0.0, method: str = "modal", shard: bool | None = None, chunk_size: int | None = None,
                       progress=None) -> Envelope:
    """Frequency-response envelope of ``output``/``input`` over the grid ``axes``.

    Args:
        system: any system (e.g. ``OpenLoop(TwoStageValve(drive="current"))``).
        params: the nominal parameter set (also gives the nominal curve).
        axes: ordered dict axis -> values, e.g. ``{"supply.temperature": T_K, "supply.pressure": Ps_Pa}``
            or ``{"fault:nozzle_clog_left": [0, 0.1, 0.2]}`` (``"temperature"``, ``"pressure"`` are
            aliases).
        input, output: the pair, e.g. ``"current"``, ``"x_v"``.
        freq_Hz: frequency grid (default 1 Hz - 2 kHz, 200 log-spaced points).
        inputs: constant inputs of the operating point (default 0: the null).
        shard, chunk_size, progress: see :func:`jaxsv.batching.map_batched`.
    """
    from .frequency import default_frequencies

    f = default_frequencies() if freq_Hz is None else jnp.asarray(freq_Hz, dtype=jnp.float64)
    point = FrequencyPoint(system, input, output, f, _const_inputs(system, inputs), method)
    batch, shape = grid_params(params, axes)
    # the nominal point rides along as the batch's last element: one compilation for all
    batch = jax.tree_util.tree_map(lambda b, x: jnp.concatenate([b, jnp.asarray(x)[None]]), batch, params)
    allpts = map_batched(point, batch, shard=shard, chunk_size=chunk_size, progress=progress)
    nominal = jax.tree_util.tree_map(lambda leaf: leaf[-1], allpts)
    pts = jax.tree_util.tree_map(lambda leaf: leaf[:-1], allpts)
    ok = np.asarray(pts.ok)
    if not ok.any():
        raise RuntimeError("no grid point found its operating point; check the grid's ranges")
    mag, ph = np.asarray(pts.magnitude_dB)[ok], np.asarray(pts.phase_deg)[ok]
    bw3, bw90 = np.asarray(pts.metrics.bandwidth_3dB_Hz)[ok], np.asarray(pts.metrics.bandwidth_90deg_Hz)[ok]
    reshape = lambda a: np.asarray(a).reshape(shape + np.asarray(a).shape[1:])
    return Envelope(
        np.asarray(f), mag.min(0), mag.max(0), ph.min(0), ph.max(0), nominal,
        (float(np.nanmin(bw3)), float(np.nanmax(bw3))), (float(np.nanmin(bw90)), float(np.nanmax(bw90))),
        jax.tree_util.tree_map(reshape, pts), {k: np.asarray(v, dtype=float).ravel() for k, v in axes.items()}, shape,
    )


def _const_inputs(system, inputs):
    from .operating_point import constant_inputs

    return constant_inputs(system, inputs)
