"""Parameter sensitivities (the purpose of seed 001): normalised sensitivities
``S = d ln y / d ln theta`` of any figures ``y`` to the physical parameters ``theta``, all in one
forward-mode autodiff pass, and families of Bode curves over one parameter.

``S = 0.5`` means: one per cent more of the parameter gives half a per cent more of the figure.
Parameters whose nominal value is zero (a healthy valve's friction, laps, preload) have no
logarithmic sensitivity; they are listed in ``skipped``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import parameters as P
from ..batching import map_batched
from .envelope import FrequencyPoint
from .frequency import frequency_response, servo_metrics
from .linear import linearize, transfer_function
from .operating_point import constant_inputs, operating_point

__all__ = ["Sensitivity", "normalized_sensitivities", "valve_figures", "bode_family"]


class Sensitivity(NamedTuple):
    """Normalised sensitivities: ``matrix[i, j] = d ln figure_i / d ln parameter_j``."""

    figures: tuple
    parameters: tuple
    values: np.ndarray  # nominal figure values
    matrix: np.ndarray
    skipped: tuple  # parameters with a zero nominal value

    def ranked(self, figure: str | None = None, top: int | None = None) -> list[tuple[str, float]]:
        """Parameters by decreasing |S| for ``figure`` (or by the largest |S| over all figures)."""
        if figure is None:
            score = np.nanmax(np.abs(self.matrix), axis=0)
        else:
            score = self.matrix[self.figures.index(figure)]
        order = np.argsort(-np.abs(score))
        return [(self.parameters[j], float(score[j])) for j in order[: top or len(order)]]

    def table(self, top: int = 15, figures: Sequence[str] | None = None) -> str:
        """A text table: the ``top`` parameters (by the largest |S|) against the figures."""
        figs = list(figures or self.figures)
        rows = [p for p, _ in self.ranked(top=top)]
        head = f"{'parameter':28s}" + "".join(f"{f[:11]:>12s}" for f in figs)
        lines = [head, "-" * len(head)]
        for p in rows:
            j = self.parameters.index(p)
            lines.append(f"{p:28s}" + "".join(f"{self.matrix[self.figures.index(f), j]:12.3f}" for f in figs))
        return "\n".join(lines)


def normalized_sensitivities(figures_fn: Callable, params, names: Sequence[str] | None = None) -> Sensitivity:
    """``d ln y / d ln theta`` of every scalar returned by ``figures_fn(params)`` (a dict name ->
    scalar) with respect to ``names`` (default: every parameter with a non-zero value), by one
    ``jax.jacfwd`` over logarithmic scale factors of the parameters; array parameters count
    element by element (``coils.R[2]``)."""
    names = list(P.scalar_names(params) if names is None else names)
    nominal = np.array([float(np.asarray(P.get(params, n))) for n in names])
    skipped = tuple(n for n, v in zip(names, nominal) if v == 0.0)
    active = [n for n, v in zip(names, nominal) if v != 0.0]
    theta0 = jnp.asarray([P.get(params, n) for n in active])

    keys = tuple(jax.eval_shape(figures_fn, params))

    def scaled(s):
        p = params
        for k, n in enumerate(active):
            p = P.replace(p, n, theta0[k] * jnp.exp(s[k]))
        out = figures_fn(p)
        return jnp.stack([jnp.asarray(out[k], dtype=jnp.float64) for k in keys])

    y, J = jax.jit(lambda s: (scaled(s), jax.jacfwd(scaled)(s)))(jnp.zeros(len(active)))
    y, J = np.asarray(y), np.asarray(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = J / y[:, None]
    return Sensitivity(tuple(keys), tuple(active), y, S, skipped)


def valve_figures(params, *, freq_Hz: Sequence[float] = (10.0, 50.0, 100.0, 200.0, 500.0), drive: str | None = None) -> Callable:
    """The seed 001 figures of a valve as a function of its parameters, for
    :func:`normalized_sensitivities`: the coefficients ``a1..a5, b0, b1`` of the minimal
    spool-position-per-drive transfer function (eq. 17), the -3 dB and -90 deg bandwidths, the
    static gains (spool position per drive and blocked-port pressure gain at the null, no-load
    flow gain at half the rated command) and the magnitude ratio ``|x_v / drive|`` at ``freq_Hz``.

    The valve is the family's (``drive``: one of its drives, default the bench's) on the bench
    loads, in the bench vocabulary (:func:`jaxsv.family.bench_systems`); the rated command is
    ``bench.rated``, converted to the drive's unit by the drive's steady gain where the drive is
    not a current. The transfer function's structure (cancelled poles, relative degree) is fixed
    at the nominal ``params`` so the coefficients are differentiable.
    """
    from ..family import bench_systems, get_family
    from .static_curves import _drive_per_ampere, drive_channel

    fam = get_family(params)
    open_ports, blocked = fam.bench_systems() if drive in (None, fam.bench.drive) else bench_systems(fam.valve(drive))
    channel = drive_channel(open_ports)
    per_ampere = (lambda p: 1.0) if open_ports.input_units[channel] == "A" else (
        lambda p: _drive_per_ampere(open_ports, p, channel))
    op0 = operating_point(open_ports, params, 0.0)
    tf0 = transfer_function(linearize(open_ports, params, op0, inputs=[channel], outputs=["x_v"]))
    structure = (tf0.cancelled, tf0.relative_degree)
    freqs = jnp.asarray(freq_Hz, dtype=jnp.float64)

    def figures(p):
        op = operating_point(open_ports, p, 0.0, throw=False)
        ss = linearize(open_ports, p, op, inputs=[channel], outputs=["x_v", "Q_L"])
        sx = ss.siso(channel, "x_v")
        out = {k: v for k, v in transfer_function(sx, structure=structure).coefficients().items()}
        m = servo_metrics(sx)
        out["bandwidth_3dB_Hz"] = m.bandwidth_3dB_Hz
        out["bandwidth_90deg_Hz"] = m.bandwidth_90deg_Hz
        out["static_gain"] = m.gain0
        # no-load flow gain in the turbulent metering range (at half rated command): at the
        # null itself the edges are inside the radial clearance and the flow is laminar
        half = 0.5 * fam.rated(p) * per_ampere(p)
        op_mid = operating_point(open_ports, p, half, x0=op.x, throw=False)
        out["flow_gain"] = linearize(open_ports, p, op_mid, inputs=[channel], outputs=["Q_L"]).dc_gain()[0, 0]
        opb = operating_point(blocked, p, 0.0, throw=False)
        out["pressure_gain"] = linearize(blocked, p, opb, inputs=[channel], outputs=["P_L"]).dc_gain()[0, 0]
        mags = jnp.abs(frequency_response(sx, freqs))
        for f, mag in zip(freq_Hz, mags):
            out[f"|H|@{f:g}Hz"] = mag
        return out

    return figures


def bode_family(system, params, name: str, values, *, input: str, output: str, freq_Hz, inputs=0.0, shard=None):
    """Normalised Bode curves for each value of parameter ``name`` (one vmapped batch)."""
    vals = jnp.asarray(values, dtype=jnp.float64)
    batch = jax.vmap(lambda v: P.replace(params, name, v))(vals)
    point = FrequencyPoint(system, input, output, jnp.asarray(freq_Hz, dtype=jnp.float64), constant_inputs(system, inputs))
    return map_batched(point, batch, shard=shard)
