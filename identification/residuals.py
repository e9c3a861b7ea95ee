"""Residuals of a model against measured time histories."""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp

import jaxsv


def time_residuals(system, params, inputs, times, measured: Mapping[str, jnp.ndarray], scales: Mapping[str, float], *, settings=None):
    """Scaled residuals ``(model - measured) / scale`` of each measured output, concatenated.

    Args:
        system, params, inputs, times: as for :func:`jaxsv.simulate`.
        measured: output name -> measured values at ``times`` (SI units).
        scales: output name -> the residual scale (e.g. the sensor noise level) [SI].

    Differentiable in ``params``: pass ``settings=SolverSettings(adjoint="forward")`` for
    Gauss-Newton / Levenberg-Marquardt (forward-mode Jacobians).
    """
    res = jaxsv.simulate(system, params, inputs, times, settings=settings)
    return jnp.concatenate([(res[k] - jnp.asarray(v)) / scales[k] for k, v in measured.items()])
