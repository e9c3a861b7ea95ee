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

Geometry that must fit together (:data:`jaxsv.params.plausibility.CONSTRAINTS`, e.g. a port no
wider than the spool circumference) is enforced: with both parameters free, the constrained
one's upper bound is ``factor * limit`` at the limit's current value, inside the log-logistic
transform (``theta = exp(log lo + (log min(hi, factor limit) - log lo) sigmoid(z))``); with one
of them fixed, the free one's bound is tightened to what the fixed one allows.

Nuisance parameters (``nuisance=``: a sensor tare of an experiment, not a parameter of the set)
take a logistic transform within their bounds and are left out of :meth:`FreeParameters.apply`.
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
    physical: tuple = ()  # per parameter: False for a nuisance parameter (not in the set); empty: all physical
    constraints: tuple = ()  # (index, factor, index of the limit, Constraint) enforced inside theta (both free)
    tightened: tuple = ()  # (index, "upper" | "lower", Constraint): a bound set by a fixed parameter of a constraint

    def is_physical(self, k: int) -> bool:
        return not self.physical or self.physical[k]

    def _upper(self, k, t):
        """The upper bound of parameter ``k`` given the values ``t`` of the others (the
        constraints on it with both free)."""
        hi = self.upper[k]
        for i, factor, j, _ in self.constraints:
            if i == k:
                hi = jnp.minimum(hi, factor * t[j])
        return hi

    def theta(self, z):
        """Physical values from unconstrained ``z`` (differentiable, jnp)."""
        out = [None] * len(self.kind)
        bound = {i for i, *_ in self.constraints}
        for k in sorted(range(len(self.kind)), key=lambda k: k in bound):  # the limits first
            kind, lo, ref, zk = self.kind[k], self.lower[k], self.ref[k], z[k]
            hi = self._upper(k, out)
            if kind == "loglogistic":
                t = jnp.exp(math.log(lo) + (jnp.log(hi) - math.log(lo)) * jax.nn.sigmoid(zk))
            elif kind == "logistic":
                t = lo + (hi - lo) * jax.nn.sigmoid(zk)
            elif kind == "logshift":
                t = lo + (ref - lo) * jnp.exp(zk)
            else:
                t = ref + (abs(ref) if ref != 0 else 1.0) * zk
            # at a bound, exp(log hi) or lo + (hi - lo) may round past it (and a parameter set
            # refuses a value outside its physical range): clip, which leaves the interior alone
            out[k] = jnp.clip(t, lo, hi)
        return jnp.stack(out)

    def active(self, z, fraction: float = 1e-3) -> list[str]:
        """The geometry constraints that bind at ``z`` (the constrained parameter within
        ``fraction`` of its range of the bound the constraint sets), one line each."""
        t = np.asarray(self.theta(jnp.asarray(z)))
        out = []
        for i, factor, j, c in self.constraints:
            if self.bound_reached(z, fraction)[i] == "upper" and t[i] >= (1 - 1e-6) * factor * t[j]:
                out.append(f"{c.name} <= {factor:.4g} {c.limit} ({c.why}) holds {c.name} at {t[i]:.6g} {self.units[i]}")
        reached = self.bound_reached(z, fraction)
        for k, side, c in self.tightened:
            if reached[k] == side:
                out.append(f"{c.name} <= {c.factor:.4g} {c.limit} ({c.why}) holds {self.names[k]} at its {side} bound "
                           f"{(self.upper if side == 'upper' else self.lower)[k]:.6g} {self.units[k]}")
        return out

    def nuisance(self, z) -> dict:
        """The nuisance parameters' values at ``z`` (name -> value, jnp)."""
        th = self.theta(z)
        return {n: th[k] for k, n in enumerate(self.names) if not self.is_physical(k)}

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
            lo, hi, ref, t = self.lower[k], float(self._upper(k, theta)), self.ref[k], theta[k]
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
        return jnp.diagonal(self.jacobian(z))

    def jacobian(self, z):
        """The Jacobian d theta / d z (diagonal unless a constraint binds two free parameters)."""
        return jax.jacfwd(self.theta)(jnp.asarray(z))

    def apply(self, params, z):
        """``params`` with the free (physical) parameters set from ``z``."""
        th = self.theta(z)
        for k, n in enumerate(self.names):
            if self.is_physical(k):
                params = P.replace(params, n, th[k])
        return params

    def values(self, params) -> np.ndarray:
        """The free parameters' values in ``params`` (a nuisance parameter: its start)."""
        return np.array([float(np.asarray(P.get(params, n))) if self.is_physical(k) else self.ref[k]
                         for k, n in enumerate(self.names)])


def free_parameters(params, names: Sequence[str], bounds: Mapping[str, tuple] | None = None,
                    nuisance: Mapping[str, tuple] | None = None) -> FreeParameters:
    """The free parameters ``names`` of ``params`` with their bounds (given, else physical),
    the geometry constraints between them (:data:`jaxsv.params.plausibility.CONSTRAINTS`)
    enforced, and after them the ``nuisance`` parameters (name -> ``(start, low, high, SI
    unit)``).

    Raises :class:`jaxsv.ParameterError` for an unknown name, and ``ValueError`` for bounds
    that do not contain the starting value or a start that breaks a constraint.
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
    lo, hi, start, units = {}, {}, {}, {}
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
        lo[n], hi[n], start[n], units[n] = low, high, v, info.unit
    index = {n: k for k, n in enumerate(names)}
    linked, tightened = [], []
    for c in _constraints(params, names):
        if c.name in index and c.limit in index:  # both free: the bound moves with the limit
            if not start[c.name] <= c.factor * start[c.limit]:
                raise ValueError(f"the start breaks {c.name} <= {c.factor:.4g} {c.limit}: {start[c.name]:g} > "
                                 f"{c.factor * start[c.limit]:g} {units[c.name]} ({c.why})")
            lo[c.limit] = max(lo[c.limit], lo[c.name] / c.factor * (1 + 1e-9))
            hi[c.name] = min(hi[c.name], c.factor * hi[c.limit])
            linked.append((index[c.name], c.factor, index[c.limit], c))
        elif c.name in index:
            cap = c.factor * float(np.max(np.asarray(P.get(params, c.limit))))
            if cap < hi[c.name]:
                hi[c.name] = cap
                tightened.append((index[c.name], "upper", c))
        else:
            floor = float(np.max(np.asarray(P.get(params, c.name)))) / c.factor
            if floor > lo[c.limit]:
                lo[c.limit] = floor
                tightened.append((index[c.limit], "lower", c))
    tightened = list({(k, side): (k, side, c) for k, side, c in tightened}.values())  # each bound's last (binding) one
    for n in names:
        if not lo[n] <= start[n] <= hi[n]:
            raise ValueError(f"the start of {n} = {start[n]:g} {units[n]} breaks a geometry constraint "
                             f"(allowed [{lo[n]:g}, {hi[n]:g}]): {'; '.join(c.why for _, _, c in tightened)}")
    kind, ref = [], []
    for n in names:
        low, high, v = lo[n], hi[n], start[n]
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
        kind.append(k)
        ref.append(v)
    extra = dict(nuisance or {})
    clash = [n for n in extra if n in index]
    if clash:
        raise ValueError(f"nuisance parameter(s) named like free parameters: {clash}")
    for n, (v, low, high, _) in extra.items():
        if not low < v < high:
            raise ValueError(f"nuisance parameter {n}: start {v:g} outside its bounds ({low:g}, {high:g})")
    return FreeParameters(tuple(names) + tuple(extra), tuple(lo[n] for n in names) + tuple(float(e[1]) for e in extra.values()),
                          tuple(hi[n] for n in names) + tuple(float(e[2]) for e in extra.values()),
                          tuple(kind) + ("logistic",) * len(extra), tuple(ref) + tuple(float(e[0]) for e in extra.values()),
                          tuple(units[n] for n in names) + tuple(e[3] for e in extra.values()),
                          (True,) * len(names) + (False,) * len(extra) if extra else (), tuple(linked), tuple(tightened))


def _constraints(params, names):
    """The geometry constraints of :data:`jaxsv.params.plausibility.CONSTRAINTS` that involve a
    free parameter and whose two parameters ``params`` has."""
    from jaxsv.params.plausibility import CONSTRAINTS

    def has(n):
        try:
            P.get(params, n)
            return True
        except Exception:  # a family without the part: the constraint does not apply
            return False

    return [c for c in CONSTRAINTS if (c.name in names or c.limit in names) and has(c.name) and has(c.limit)]
