"""Free parameters of a fit: chosen by dotted name, bounded, and mapped to unconstrained
coordinates ``z`` of order one.

Each parameter gets the transform its bounds call for (JAX_NOTES sec. 5: optimistix and
Gauss-Newton are not scale-invariant, so reparametrise to O(1)):

* ``0 < lo < hi < inf``: log-logistic, ``theta = exp(log lo + (log hi - log lo) sigmoid(z))``;
  one unit of ``z`` is a fixed fraction of the decades between the bounds. A lower bound of
  0 for a positive start is taken as six decades below the start (the parameter stays
  positive, in log space);
* ``lo <= 0`` or an infinite bound with a finite range: logistic, ``theta = lo + (hi - lo) sigmoid(z)``;
* ``lo > 0, hi = inf``: ``theta = lo + (theta_0 - lo) exp(z)``;
* no finite bound: affine, ``theta = theta_0 + s z`` with ``s = |theta_0|`` (or 1).

Bounds default to each parameter's physical range from its metadata
(``jaxsv.parameters.info``); give tighter ones when you know more. An element of an array
parameter is freed by its indexed name (``coils.R[2]``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxsv import parameters as P

__all__ = ["FreeParameters", "free_parameters"]

_EDGE = 1e-9  # a start exactly on a bound is moved this fraction inside


class FreeParameters(NamedTuple):
    """Names, bounds and transforms of the parameters a fit moves."""

    names: tuple
    lower: tuple  # floats (a hashable structure: it is static configuration under jit)
    upper: tuple
    kind: tuple  # "loglogistic" | "logistic" | "logshift" | "affine" per parameter
    ref: tuple  # theta_0 (start) for "logshift" and "affine"
    units: tuple

    def theta(self, z):
        """Physical values from unconstrained ``z`` (differentiable, jnp)."""
        out = []
        for k, kind in enumerate(self.kind):
            lo, hi, ref, zk = self.lower[k], self.upper[k], self.ref[k], z[k]
            if kind == "loglogistic":
                t = jnp.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * jax.nn.sigmoid(zk))
            elif kind == "logistic":
                t = lo + (hi - lo) * jax.nn.sigmoid(zk)
            elif kind == "logshift":
                t = lo + (ref - lo) * jnp.exp(zk)
            else:
                t = ref + (abs(ref) if ref != 0 else 1.0) * zk
            # at a bound, exp(log hi) or lo + (hi - lo) may round past it (and a parameter set
            # refuses a value outside its physical range): clip, which leaves the interior alone
            out.append(jnp.clip(t, lo, hi))
        return jnp.stack(out)

    def bound_reached(self, z, fraction: float = 1e-3) -> list:
        """Per parameter ``"lower"``, ``"upper"`` or ``None``: whether ``z`` puts it within
        ``fraction`` of its range (in the transform's own measure: the logistic's argument, or
        the decades between log-scaled bounds) of a bound."""
        out = []
        for k, kind in enumerate(self.kind):
            f = None
            if kind in ("loglogistic", "logistic"):
                f = float(jax.nn.sigmoid(z[k]))
            elif kind == "logshift":
                f = float(jnp.exp(z[k]))  # (theta - lo) / (theta_0 - lo): a lower bound only
                f = f if f < fraction else 0.5
            out.append(None if f is None else "lower" if f <= fraction else "upper" if f >= 1 - fraction else None)
        return out

    def z(self, theta) -> np.ndarray:
        """Unconstrained coordinates of physical values (inverse of :meth:`theta`)."""
        theta = np.asarray(theta, dtype=float)
        out = []
        for k, kind in enumerate(self.kind):
            lo, hi, ref, t = self.lower[k], self.upper[k], self.ref[k], theta[k]
            if kind == "loglogistic":
                f = (math.log(t) - math.log(lo)) / (math.log(hi) - math.log(lo))
                f = min(max(f, _EDGE), 1 - _EDGE)
                out.append(math.log(f / (1 - f)))
            elif kind == "logistic":
                f = min(max((t - lo) / (hi - lo), _EDGE), 1 - _EDGE)
                out.append(math.log(f / (1 - f)))
            elif kind == "logshift":
                out.append(math.log(max(t - lo, _EDGE * abs(ref - lo)) / (ref - lo)))
            else:
                out.append((t - ref) / (abs(ref) if ref != 0 else 1.0))
        return np.array(out)

    def dtheta_dz(self, z):
        """Diagonal of the Jacobian d theta / d z."""
        return jnp.diagonal(jax.jacfwd(self.theta)(jnp.asarray(z)))

    def apply(self, params, z):
        """``params`` with the free parameters set from ``z``."""
        th = self.theta(z)
        for k, n in enumerate(self.names):
            params = P.replace(params, n, th[k])
        return params

    def values(self, params) -> np.ndarray:
        return np.array([float(np.asarray(P.get(params, n))) for n in self.names])


def free_parameters(params, names: Sequence[str], bounds: Mapping[str, tuple] | None = None) -> FreeParameters:
    """The free parameters ``names`` of ``params`` with their bounds (given, else physical).

    Raises :class:`jaxsv.ParameterError` for an unknown name, and ``ValueError`` for bounds
    that do not contain the starting value.
    """
    if not names:
        raise ValueError("no free parameters: name at least one (e.g. feedback_spring.Kf)")
    dup = {n for n in names if list(names).count(n) > 1}
    if dup:
        raise ValueError(f"free parameter(s) named twice: {sorted(dup)}")
    bounds = dict(bounds or {})
    unknown = [n for n in bounds if n not in names]
    if unknown:
        raise ValueError(f"bounds given for parameters that are not free: {unknown}")
    lo, hi, kind, ref, units = [], [], [], [], []
    for n in names:
        info = P.info(params, n)
        b = bounds.get(n, info.bounds)
        low, high = float(b[0]), float(b[1])
        plo, phi = info.bounds
        if low < plo or high > phi:
            raise ValueError(f"bounds of {n} [{low:g}, {high:g}] {info.unit} leave its physical range [{plo:g}, {phi:g}]")
        if not low < high:
            raise ValueError(f"bounds of {n} must satisfy lower < upper, got [{low:g}, {high:g}]")
        if np.ndim(info.value) != 0:
            raise ValueError(f"{n} is an array of shape {np.shape(info.value)}: free its elements by name, "
                             f"e.g. {n}[0]")
        v = float(np.asarray(info.value))
        if not low <= v <= high:
            raise ValueError(f"the start of {n} = {v:g} {info.unit} lies outside its bounds [{low:g}, {high:g}]")
        if low == 0.0 and v > 0 and math.isfinite(high):
            low = max(v * 1e-6, 1e-300)  # a positive parameter: bounded in log space, 6 decades below its start
        if low > 0 and math.isfinite(high):
            k = "loglogistic"
        elif math.isfinite(low) and math.isfinite(high):
            k = "logistic"
        elif low > 0:
            k = "logshift"
            if v == low:
                v = low * (1 + 1e-3)
        else:
            k = "affine"
        lo.append(low)
        hi.append(high)
        kind.append(k)
        ref.append(v)
        units.append(info.unit)
    return FreeParameters(tuple(names), tuple(lo), tuple(hi), tuple(kind), tuple(ref), tuple(units))
