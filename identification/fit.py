"""Fitting physical parameters to experiments.

``fit(params, experiments, free=[...])`` minimises the sum of squared noise-scaled residuals of
all experiments (parameters shared between them, e.g. three swept-sine amplitudes) over the free
parameters, in the unconstrained coordinates of :mod:`identification.free`.

Solvers (``method=``):

* ``"lm"`` (default): Levenberg-Marquardt with Marquardt's diagonal scaling and Nielsen's damping
  update; Jacobians by forward-mode autodiff through the simulation. Chosen by measurement:
  on this kind of problem Gauss-Newton-type steps reach the noise floor in ten-odd iterations,
  where first-order optimisers (Adam at 150 iterations) do not (shared/JAX_NOTES.md sec. 8).
* ``"tr"``: Levenberg-Marquardt as a trust region ``|D p| <= radius`` (More & Sorensen's
  step on the boundary; ``D`` the largest column norms of the Jacobian so far, MINPACK's
  scaling; scipy ``least_squares``' radius rules: start at ``|D z0|``, or ``|D|`` at
  ``z0 = 0``, or the given ``radius`` times ``|D|``; a quarter of the step after a poor one,
  doubled after a good one on the boundary). After a poor step it retreats to a quarter of
  it at once, where Nielsen's damping takes several rejected steps and then crawls back (a
  wrong fault hypothesis, a large-residual problem whose first Gauss-Newton step overshoots
  into a rough region of the cost: armature spring, 7 against 13 trial steps); the
  diagnosis uses it.
* ``"gn"``: Gauss-Newton with step halving.
* ``"adam"``, ``"lbfgs"``: optax optimisers on the cost (gradient ``J^T r``), for comparison
  and for very rough costs.

All starts of a multi-start run (``starts=N``: random points within the bounds besides the given
start) are one compiled evaluation per iteration, row by row, skipping rows that have stopped
(or whose trial step was rejected, for the Jacobian). Iterations run from Python, so progress is
shown and the stop criteria (cost change, step, gradient, iterations) are ours; a fit whose residuals
cannot be evaluated at the start, or whose cost diverges, stops with :class:`FitError` saying which
experiment and why.

The result (:class:`FitResult`) carries estimates with units, standard errors and correlations
from the Gauss-Newton covariance (``(J^T J)^-1`` for noise-scaled residuals, times the residual
variance when the noise level was estimated), 95 % intervals, an identifiability report from the
singular values of the relative-sensitivity Jacobian, the residuals per experiment, and it saves
the fitted parameter set (``save``), which reloads with :func:`jaxsv.load_params`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxsv.io import bench_unit, in_bench_unit, to_display
from jaxsv.program_cache import persistent_jit

from .experiments import residuals_of, shared_models
from .free import FreeParameters, free_parameters

__all__ = ["FitError", "FitResult", "Identifiability", "fit", "robust_transform"]


class FitError(RuntimeError):
    """A fit that cannot start or that diverged."""


def robust_transform(r, kind: str | None, c: float = 3.0):
    """Residuals whose squares are a robust loss: ``"cauchy"`` gives sum c^2 log(1 + (r/c)^2),
    ``"huber"`` Huber's loss with threshold ``c`` (in noise standard deviations); ``None``
    leaves them (least squares). Smooth with finite derivatives at 0."""
    if kind is None:
        return r
    u = (r / c) ** 2
    if kind == "cauchy":
        # r * sqrt(log(1 + u) / u), with the series near u = 0
        f = jnp.where(u > 1e-8, jnp.log1p(jnp.where(u > 1e-8, u, 1.0)) / jnp.where(u > 1e-8, u, 1.0), 1.0 - u / 2)
        return r * jnp.sqrt(f)
    if kind == "huber":
        a = jnp.abs(r)
        big = a > c
        scale = jnp.where(big, jnp.sqrt(jnp.where(big, (2 * c * a - c * c), 1.0)) / jnp.where(big, a, 1.0), 1.0)
        return r * scale
    raise ValueError(f"robust must be None, 'cauchy' or 'huber', got {kind!r}")


class _Objective(eqx.Module):
    """Residuals of all experiments as a function of the free coordinates ``z``."""

    params: object
    experiments: tuple
    free: FreeParameters = eqx.field(static=True)
    robust: str | None = eqx.field(static=True)
    robust_c: float = eqx.field(static=True)
    shared: tuple = eqx.field(static=True, default=None)  # experiments sharing one model evaluation (shared_models)

    def __call__(self, z):
        p = self.free.apply(self.params, z)
        r = residuals_of(with_tares(self.experiments, self.free.nuisance(z)), p, self.shared)
        return robust_transform(r, self.robust, self.robust_c)


def with_tares(experiments, tares: Mapping) -> list:
    """The experiments with the tare each names (``experiment.tare``) set to its value in
    ``tares`` (name -> SI value); others as they are."""
    return [eqx.tree_at(lambda e: e.offset, e, jnp.asarray(tares[e.tare], dtype=float))
            if getattr(e, "tare", None) in tares else e for e in experiments]


def _tares(experiments) -> dict:
    """The nuisance parameters for the experiments' fitted tares: name -> ``(start 0, low,
    high, SI unit)``, the bounds half the measured span of the experiments sharing it either
    side of 0 (an offset larger than that is not a tare)."""
    out = {}
    for e in experiments:
        if getattr(e, "tare", None):
            half = 0.5 * float(np.ptp(np.asarray(e.y))) or 1.0
            unit = dict(e.system.output_units).get(e.output, "")
            old = out.get(e.tare, (0.0, 0.0, 0.0, unit))
            out[e.tare] = (0.0, min(old[1], -half), max(old[2], half), unit)
    return out


def _choose_polarity(experiments, R, robust=None):
    """The sign of the measured ``y`` of each polarity group (``experiment.polarity``): the one
    whose residuals at the start (``R``: the rows of every start) are the smaller, with the
    group's mean residual taken out where a tare of it is fitted. Returns the experiments (a
    reversed group's ``y`` negated), ``R`` to match (the model is unchanged, so the Jacobian
    is), and one line per group saying what was chosen and why."""
    groups, k0 = {}, 0
    for i, e in enumerate(experiments):
        if getattr(e, "polarity", None):
            groups.setdefault(e.polarity, []).append((i, k0))
        k0 += e.size
    if groups and robust is not None:
        raise ValueError("a polarity chosen by the fit needs least squares (robust=None): the residuals are compared")
    experiments, R, lines = list(experiments), np.array(R), []
    for name, members in groups.items():
        def cost(sign):
            total = 0.0
            for i, k in members:
                e = experiments[i]
                r = R[0, k:k + e.size] + (1 - sign) * np.asarray(e.y) / np.asarray(e.noise)  # (pred - sign y) / noise
                total += float(np.sum(np.square(r - np.mean(r) if getattr(e, "tare", None) else r)))
            return 0.5 * total
        kept, flipped = cost(1.0), cost(-1.0)
        if flipped < kept:
            for i, k in members:
                e = experiments[i]
                R[:, k:k + e.size] += 2 * np.asarray(e.y) / np.asarray(e.noise)
                experiments[i] = eqx.tree_at(lambda x: x.y, e, -e.y)
        lines.append(f"polarity of {name}: {'REVERSED' if flipped < kept else 'as read'} (chosen by the better fit at the start: "
                     f"cost {kept:.4g} as read, {flipped:.4g} reversed)")
    return experiments, R, lines


def _by_row(f, z, aux, rows):
    """``f(z_row[, aux_row])`` at every row of ``z`` where ``rows`` is true, one row after another
    (``lax.map``); other rows are skipped (``lax.cond``) and hold NaN. Rows run one at a time
    rather than vmapped: a vmapped adaptive solve runs in lockstep until its slowest row is done,
    paying every row for the stiffest hypothesis and for rows already converged (measured on
    the 14-fault diagnosis: 0.39 against 0.53 s per iteration, and half the compilation time)."""
    args = (z,) if aux is None else (z, aux)

    def one(a):
        *row, keep = a
        jaxpr, shapes = jax.make_jaxpr(f, return_shape=True)(*row)  # one trace, used by both branches
        leaves, tree = jax.tree_util.tree_flatten(shapes)

        def run(r):
            return jax.core.eval_jaxpr(jaxpr.jaxpr, jaxpr.consts, *jax.tree_util.tree_leaves(r))

        def skip(r):
            return [jnp.full(v.shape, jnp.nan, v.dtype) for v in leaves]

        return jax.tree_util.tree_unflatten(tree, jax.lax.cond(keep, run, skip, row))

    return jax.lax.map(one, (*args, rows))


def _value_and_jacobian(obj, z, *a):
    """``obj(z, *a)`` and its Jacobian in ``z``, one ``jvp`` per coordinate (``vmap``): unlike
    ``jax.jacfwd`` this accepts a primal that differs between directions, as the tangent-linear
    solve's does (``SolverSettings(adjoint="tangent")``: each direction has its own steps)."""
    if z.shape[0] == 0:
        r = obj(z, *a)
        return r, jnp.zeros(r.shape + (0,), r.dtype)
    r, J = jax.vmap(lambda d: jax.jvp(lambda zz: obj(zz, *a), (z,), (d,)), out_axes=(0, -1))(jnp.eye(z.shape[0], dtype=z.dtype))
    return r[0], J


@persistent_jit  # the command line's largest program: a second process loads it instead of tracing it
def _evaluate(obj, z, aux, rows, jacobian: bool):
    return _by_row(functools.partial(_value_and_jacobian, obj) if jacobian else obj, z, aux, rows)


def _rows(z, rows):
    """The row mask as an array (all rows by default): one compiled signature either way."""
    return jnp.ones(z.shape[0], bool) if rows is None else jnp.asarray(rows)


def _residuals(obj, z, aux=None, rows=None):
    """``obj`` at the rows of ``z`` where ``rows`` is true (default all; ``aux``: a per-row
    pytree passed as its second argument)."""
    return _evaluate(obj, z, aux, _rows(z, rows), False)


def _residuals_and_jacobian(obj, z, aux=None, rows=None):
    """Residuals and their forward-mode Jacobian in ``z`` at the rows where ``rows`` is true."""
    return _evaluate(obj, z, aux, _rows(z, rows), True)


@dataclasses.dataclass
class Identifiability:
    """What the data can and cannot determine, from the singular values of the Jacobian of the
    residuals with respect to the relative parameter changes ``d r / d ln theta``."""

    singular_values: np.ndarray
    condition_number: float
    null_directions: list  # list of dicts parameter -> weight of the near-null combinations
    undetermined: list  # parameters the data cannot determine
    column_norms: dict  # parameter -> |d r / d ln theta|
    correlated: list = dataclasses.field(default_factory=list)  # (name, name, r) with |r| > CORRELATED

    def text(self) -> str:
        lines = [f"singular values of d r / d ln theta: {', '.join(f'{s:.3g}' for s in self.singular_values)}"
                 f" (condition number {self.condition_number:.3g})"]
        for d in self.null_directions:
            combo = " ".join(f"{w:+.2f} ln {n}" for n, w in d.items())
            lines.append(f"near-null combination (poorly determined): {combo}")
        if self.correlated:
            lines.append(f"correlated above {CORRELATED}: " + "; ".join(f"{a} ~ {b} {r:+.4f}" for a, b, r in self.correlated))
        if self.undetermined:
            lines.append(f"the data cannot determine: {', '.join(self.undetermined)}")
        elif self.null_directions:
            mixed = sorted({n for d in self.null_directions for n in d})
            lines.append(f"the data determine only combinations of: {', '.join(mixed)} (fix all but one, or add a test that separates them)")
        elif self.correlated:
            mixed = sorted({n for a, b, _ in self.correlated for n in (a, b)})
            lines.append(f"the data determine mainly combinations of: {', '.join(mixed)}; each alone only to its interval")
        else:
            lines.append("every free parameter is determined by the data")
        return "\n".join(lines)


@dataclasses.dataclass
class FitResult:
    """Outcome of :func:`fit` (SI units)."""

    params: object
    start: object
    free: FreeParameters
    estimates: np.ndarray
    start_values: np.ndarray
    std_errors: np.ndarray
    ci95: np.ndarray  # (p, 2): 95 % interval, mapped from the unconstrained coordinates
    correlation: np.ndarray
    covariance: np.ndarray
    cost: float  # 0.5 * sum of squared residuals
    chi2: float
    dof: int
    noise_known: bool
    iterations: int
    converged: bool
    message: str
    history: list
    residuals: dict  # experiment name -> residual vector (noise-scaled)
    identifiability: Identifiability
    start_costs: np.ndarray
    seconds: float
    method: str
    flags: list = dataclasses.field(default_factory=list)  # what makes the result untrustworthy, one line each
    warnings: list = dataclasses.field(default_factory=list)  # what limits it (parameters correlated above CORRELATED)
    noise: dict = dataclasses.field(default_factory=dict)  # experiment name -> noise_scales(experiment)
    experiments: tuple = ()  # the experiments as fitted: fitted tares set, chosen polarities applied
    notes: list = dataclasses.field(default_factory=list)  # polarities chosen, geometry constraints that bind
    start_residuals: dict = dataclasses.field(default_factory=dict)  # experiment name -> residuals at the start

    @property
    def trustworthy(self) -> bool:
        """Converged by the stop test, and nothing in :attr:`flags`."""
        return self.converged and not self.flags

    @property
    def values(self) -> dict:
        return dict(zip(self.free.names, self.estimates))

    def table(self) -> str:
        """The estimates in the units of a bench sheet (um, mm, MPa, mA; :func:`jaxsv.io.bench_unit`)."""
        lines = [f"{'parameter':28s} {'start':>12s} {'estimate':>12s} {'std error':>11s} {'rel.':>7s}  95 % interval [unit]"]
        for k, n in enumerate(self.free.names):
            rel = self.std_errors[k] / abs(self.estimates[k]) if self.estimates[k] else np.inf
            si = self.free.units[k]
            unit = bench_unit(si, float(self.estimates[k]))
            shown = lambda v: in_bench_unit(float(v), si, unit)
            # a standard error is a difference: the unit's offset (K -> degC) must not enter it
            se = shown(self.std_errors[k]) - shown(0.0)
            lines.append(f"{n:28s} {shown(self.start_values[k]):12.6g} {shown(self.estimates[k]):12.6g} {se:11.3g} "
                         f"{100 * rel:6.2f}%  [{shown(self.ci95[k, 0]):.6g}, {shown(self.ci95[k, 1]):.6g}] {unit}"
                         + ("" if self.free.is_physical(k) else "  (nuisance: not in the parameter file)"))
        return "\n".join(lines)

    def report(self) -> str:
        """A text report: convergence, fit quality, estimates, correlations, identifiability."""
        state = ("converged" if self.trustworthy else f"stopped, but NOT a trustworthy fit ({len(self.flags)} problem(s) below)"
                 if self.converged else "NOT converged")
        out = [
            f"fit ({self.method}): {state} after {self.iterations} iterations in {self.seconds:.1f} s ({self.message})",
            f"cost 0.5*chi2 = {self.cost:.6g}; chi2/dof = {self.chi2 / max(self.dof, 1):.4g} with {self.dof} degrees of freedom"
            + ("" if self.noise_known else " (noise level estimated from the residuals)"),
        ]
        if self.start_costs.size > 1:
            out.append(f"multi-start: {self.start_costs.size} starts, costs from {np.nanmin(self.start_costs):.4g} to {np.nanmax(self.start_costs):.4g}")
        out += [f"PROBLEM: {f}" for f in self.flags] + [f"WARNING: {w}" for w in self.warnings] + [f"note: {n}" for n in self.notes]
        for name, scales in self.noise.items():
            for q, (sigma, si) in scales.items():
                v, unit = to_display(q, sigma, si)
                lo, hi = float(np.min(v)), float(np.max(v))
                rng = f"{lo:.4g} {unit}" if np.isclose(lo, hi, rtol=1e-9) else f"{lo:.4g} to {hi:.4g} {unit} (per point)"
                out.append(f"noise of {q} in {name}: {rng}")
        if not self.noise_known:
            out.append("the noise of some data is an estimate, not given: the intervals are scaled by the residual "
                       "(give --noise for every measured quantity for true ones)")
        out += ["", self.table(), ""]
        if len(self.free.names) > 1:
            pairs = [(abs(self.correlation[i, j]), i, j) for i in range(len(self.free.names)) for j in range(i)]
            pairs.sort(reverse=True)
            strong = [f"{self.free.names[i]} ~ {self.free.names[j]}: {self.correlation[i, j]:+.3f}" for c, i, j in pairs[:5] if c > 0.5]
            out.append("strongest correlations: " + ("; ".join(strong) if strong else "none above 0.5"))
        out.append(self.identifiability.text())
        physical = self.physical_residual_rms()
        for name, r in self.residuals.items():
            extra = "; ".join(f"{q} {v:.4g} {unit}" for q, (v, unit) in physical.get(name, {}).items())
            out.append(f"residual RMS (noise units) {name}: {float(np.sqrt(np.mean(np.square(r)))):.4g} over {np.size(r)} points, "
                       f"chi2 {float(np.sum(np.square(r))):.4g}"
                       + (f" (physical: {extra})" if extra else ""))
        return "\n".join(out)

    def physical_residual_rms(self) -> dict:
        """``{experiment: {quantity: (RMS of model - measured, display unit)}}``: the residuals
        times their noise, in the units of the bench sheet."""
        out = {}
        for name, r in self.residuals.items():
            k0, d = 0, {}
            for q, (sigma, si) in self.noise.get(name, {}).items():
                n = sigma.size
                v, unit = to_display(q, np.asarray(r[k0:k0 + n]) * sigma, si) if q not in ("log magnitude", "phase") else \
                    (np.asarray(r[k0:k0 + n]) * sigma * (100.0 if q == "log magnitude" else 180.0 / math.pi), "%" if q == "log magnitude" else "deg")
                d[q] = (float(np.sqrt(np.mean(np.square(v)))), unit)
                k0 += n
            out[name] = d
        return out

    def to_dict(self) -> dict:
        """JSON-ready summary (the correlations of the physical parameters; the nuisance ones apart)."""
        physical = [k for k in range(len(self.free.names)) if self.free.is_physical(k)]

        def entry(k):
            return {"unit": self.free.units[k], "start": float(self.start_values[k]), "estimate": float(self.estimates[k]),
                    "std_error": float(self.std_errors[k]), "ci95": [float(x) for x in self.ci95[k]]}

        return {
            "method": self.method, "converged": self.converged, "trustworthy": self.trustworthy, "flags": list(self.flags),
            "warnings": list(self.warnings),
            "message": self.message, "iterations": self.iterations,
            "seconds": self.seconds, "cost": self.cost, "chi2": self.chi2, "dof": self.dof, "noise_known": self.noise_known,
            "parameters": {n: entry(k) for k, n in enumerate(self.free.names) if k in physical},
            "nuisance": {n: entry(k) for k, n in enumerate(self.free.names) if k not in physical},  # tares: not in the set
            "notes": list(self.notes),
            "chi2_per_experiment": {k: float(np.sum(np.square(v))) for k, v in self.residuals.items()},
            "correlation": self.correlation[np.ix_(physical, physical)].tolist(),
            "identifiability": {"singular_values": self.identifiability.singular_values.tolist(),
                                "condition_number": self.identifiability.condition_number,
                                "null_directions": self.identifiability.null_directions,
                                "undetermined": self.identifiability.undetermined,
                                "correlated": [list(c) for c in self.identifiability.correlated]},
            "residual_rms": {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in self.residuals.items()},
            "residual_rms_physical": {k: {q: {"value": v, "unit": u} for q, (v, u) in d.items()}
                                      for k, d in self.physical_residual_rms().items()},
            "noise": {k: {q: {"min": float(np.min(to_display(q, s, si)[0])), "max": float(np.max(to_display(q, s, si)[0])),
                              "unit": to_display(q, s[:1], si)[1]} for q, (s, si) in d.items()} for k, d in self.noise.items()},
            "history": [float(c) for c in self.history],
        }

    def save(self, path, *, description: str = "", overwrite: bool = False, sources: Mapping[str, str] | None = None):
        """Write the fitted parameter set; each fitted value's source says estimate, standard
        error, interval, the start and its source, and any problem of the fit with it; the other
        parameters keep their notes from ``sources`` (e.g. ``read_param_file(start).sources``)."""
        from jaxsv.params import save_params

        notes = dict(sources or {})
        for k, n in enumerate(self.free.names):
            if not self.free.is_physical(k):
                continue  # a tare: in the report, not in the parameter set
            problems = [f for f in self.flags if f.startswith(n) or f" {n} " in f" {f} "]
            start = f"; start {self.start_values[k]:.6g}" + (f" ({notes[n]})" if notes.get(n) else "")
            notes[n] = (f"fitted: {self.estimates[k]:.6g} +- {self.std_errors[k]:.3g} {self.free.units[k]} (1 sigma), "
                        f"95 % [{self.ci95[k, 0]:.6g}, {self.ci95[k, 1]:.6g}]{start}" + "".join(f"; PROBLEM: {f}" for f in problems))
        return save_params(self.params, path, sources=notes, description=description or f"fitted by jaxsv ({self.method})",
                           overwrite=overwrite)

    def save_json(self, path, *, overwrite: bool = False):
        from jaxsv.io import check_writable

        p = check_writable(path, overwrite)
        p.write_text(json.dumps(self.to_dict(), indent=2))
        return p


CORRELATED = 0.99
"""A correlation above this (in magnitude) means the data determine only a combination."""


def _identifiability(J_rel, names, tol=1e-3, correlation=None) -> Identifiability:
    _, s, Vt = np.linalg.svd(J_rel, full_matrices=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    norms = {n: float(np.linalg.norm(J_rel[:, k])) for k, n in enumerate(names)}
    null, undetermined = [], []
    ref = s[0] if s.size and s[0] > 0 else 1.0  # all zero (e.g. every parameter on a bound): nothing is determined
    for k in range(s.size):
        if s[k] < tol * ref:
            v = Vt[k]
            null.append({names[j]: float(v[j]) for j in np.argsort(-np.abs(v)) if abs(v[j]) > 0.1})
    for n, c in norms.items():
        if c < tol * ref:
            undetermined.append(n)
    for d in null:  # a near-null direction dominated by one parameter: that one is undetermined
        top = max(d, key=lambda k: abs(d[k]))
        if abs(d[top]) > 0.9 and top not in undetermined:
            undetermined.append(top)
    correlated = []
    if correlation is not None:
        c = np.nan_to_num(np.asarray(correlation), nan=0.0)
        correlated = [(names[i], names[j], float(c[i, j])) for i in range(len(names)) for j in range(i) if abs(c[i, j]) > CORRELATED]
    return Identifiability(s, cond, null, undetermined, norms, correlated)


def _starts(free: FreeParameters, z0, n, seed):
    rng = np.random.default_rng(seed)
    zs = [z0]
    for _ in range(n):
        z = []
        for k, kind in enumerate(free.kind):
            if kind in ("loglogistic", "logistic"):
                z.append(rng.uniform(-2.5, 2.5))  # sigmoid 0.08-0.92 of the range
            else:
                z.append(z0[k] + rng.uniform(-1.0, 1.0))
        zs.append(np.array(z))
    return np.stack(zs)


def fit(
    params,
    experiments: Sequence,
    free: Sequence[str],
    *,
    bounds: Mapping[str, tuple] | None = None,
    method: str = "lm",
    starts: int = 0,
    seed: int = 0,
    robust: str | None = None,
    robust_c: float = 3.0,
    max_iterations: int = 50,
    ftol: float = 1e-10,
    xtol: float = 1e-8,
    gtol: float = 1e-8,
    learning_rate: float = 0.05,
    noise_known: bool | None = None,
    progress: bool | callable = False,
) -> FitResult:
    """Fit the parameters ``free`` of ``params`` to ``experiments``.

    Args:
        params: the starting parameter set (the other parameters stay as they are).
        experiments: :class:`identification.experiments.TimeDomain`, ``FrequencyDomain``,
            ``StaticCurveExperiment`` (or anything with ``residuals(params)`` and ``size``).
        free: dotted names of the parameters to fit.
        bounds: name -> (low, high) (SI); default the physical range.
        method: ``"lm"``, ``"tr"``, ``"gn"``, ``"adam"`` or ``"lbfgs"``.
        starts: extra random starts within the bounds (evaluated with the given start as one batch).
        robust: ``None`` (least squares), ``"cauchy"`` or ``"huber"`` with threshold ``robust_c``
            noise standard deviations.
        max_iterations, ftol, xtol, gtol: stop criteria (relative cost reduction, actual or
            predicted; relative step in z; largest cosine between the residual vector and a
            Jacobian column, MINPACK's gradient test).
        noise_known: whether the experiments' noise levels are true ones (covariance
            ``(J^T J)^-1``) or not (scaled by chi2/dof); default: True unless a robust loss is used.
        progress: ``True`` prints one line per iteration to stderr (or a callable
            ``(iteration, cost, lambda)``; for ``"tr"`` the trust radius in place of lambda).
    """
    if method not in ("lm", "tr", "gn", "adam", "lbfgs"):
        raise ValueError(f"method must be 'lm', 'tr', 'gn', 'adam' or 'lbfgs', got {method!r}")
    if not experiments:
        raise ValueError("no experiments to fit")
    t_start = time.perf_counter()
    fp = free_parameters(params, list(free), bounds, nuisance=_tares(experiments))
    obj = _Objective(params, tuple(experiments), fp, robust, float(robust_c), shared_models(experiments))
    z0 = fp.z(fp.values(params))
    Z = jnp.asarray(_starts(fp, z0, starts, seed))
    S, p = Z.shape
    n = int(sum(e.size for e in experiments))
    if n <= p:
        raise FitError(f"{n} residuals for {p} free parameters: the data cannot determine them (need more data points)")
    say = progress if callable(progress) else (lambda k, c, lam: print(f"  iteration {k:3d}  cost {c:.8g}  lambda {lam:.2g}", file=sys.stderr)) if progress else None

    R, J = (np.asarray(a) for a in _residuals_and_jacobian(obj, Z))
    ok0 = np.all(np.isfinite(R), axis=1) & np.all(np.isfinite(J), axis=(1, 2))
    if not ok0[0]:
        raise FitError(evaluation_error(experiments, fp.apply(params, jnp.asarray(z0)), "the starting parameters"))
    experiments, R, choices = _choose_polarity(experiments, R, robust)
    obj = _Objective(params, tuple(experiments), fp, robust, float(robust_c), shared_models(experiments))
    R_start = R[0].copy()
    reversed_ = _opposite(experiments, R[0]) if robust is None else []
    for line in reversed_:
        print(f"warning: {line}", file=sys.stderr)
    b = minimise(obj, Z, R, J, method=method, max_iterations=max_iterations, ftol=ftol, xtol=xtol, gtol=gtol,
                 learning_rate=learning_rate, progress=say)
    if not np.isfinite(b.cost[0]) or b.cost[0] > 1e30:
        raise FitError(f"the fit diverged (cost {b.cost[0]:g}); tighten the bounds or start closer")
    Zc, R, J, cost, done, it, history = b.z, b.residuals, b.jacobian, b.cost, b.done, b.iterations, b.history
    best = int(np.nanargmin(np.where(np.isfinite(cost), cost, np.nan)))
    message = b.messages[best]
    zb = Zc[best]
    Rb, Jb = R[best], J[best]
    fitted = fp.apply(params, jnp.asarray(zb))
    theta = np.asarray(fp.theta(jnp.asarray(zb)))
    T = np.asarray(fp.jacobian(jnp.asarray(zb)))  # d theta / d z: diagonal unless a constraint links two parameters
    dth = np.diagonal(T)
    chi2 = float(np.sum(Rb**2))
    dof = n - p
    known = (robust is None) if noise_known is None else noise_known
    s2 = 1.0 if known else chi2 / max(dof, 1)
    JtJ = Jb.T @ Jb
    try:
        cov_z = s2 * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cov_z = s2 * np.linalg.pinv(JtJ)
    cov = T @ cov_z @ T.T
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sez = np.sqrt(np.maximum(np.diag(cov_z), 0.0))
    if fp.constraints:  # a linked parameter's interval: its own coordinate moved, the others held
        shift = lambda sign: np.array([float(fp.theta(jnp.asarray(zb + sign * 1.96 * sez[k] * np.eye(p)[k]))[k]) for k in range(p)])
    else:
        shift = lambda sign: np.asarray(fp.theta(jnp.asarray(zb + sign * 1.96 * sez)))
    lo, hi = shift(-1.0), shift(1.0)
    ci = np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.clip(cov / np.outer(se, se), -1.0, 1.0)  # a singular J^T J: round-off beyond +-1, or inf
    # per relative change; a nuisance parameter (a tare, near 0) per half its range
    per = np.array([theta[k] if fp.is_physical(k) else 0.5 * (fp.upper[k] - fp.lower[k]) for k in range(p)])
    dlnth_dz = np.where(per != 0, dth / np.where(per != 0, per, 1.0), dth)  # signed zero-valued: per unit
    with np.errstate(invalid="ignore", divide="ignore"):  # a parameter on its bound: d theta / d z = 0
        J_rel = np.nan_to_num(Jb @ np.linalg.pinv(T) * per[None, :] if fp.constraints else Jb / dlnth_dz[None, :])
    ident = _identifiability(J_rel, list(fp.names), correlation=corr)
    pieces, at_start, k0 = {}, {}, 0
    for e in experiments:
        pieces[getattr(e, "name", type(e).__name__)] = Rb[k0:k0 + e.size]
        at_start[getattr(e, "name", type(e).__name__)] = R_start[k0:k0 + e.size]
        k0 += e.size
    converged = bool(done[best]) and message in CONVERGED
    flags = reversed_ + _flags(fp, zb, theta, ci, ident, chi2, dof, known, fitted)
    warnings = [f"{len(ident.correlated)} pair(s) of parameters correlated above {CORRELATED} ("
                + ", ".join(f"{a} ~ {b} {r:+.4f}" for a, b, r in ident.correlated[:3]) + (", ..." if len(ident.correlated) > 3 else "")
                + "): the data determine mainly their combinations; the intervals of each (a linearisation along a narrow valley "
                "of the cost) may be optimistic; fix one, or add data that separates them"] if ident.correlated else []
    final = with_tares(experiments, {n: float(v) for n, v in fp.nuisance(jnp.asarray(zb)).items()})
    return FitResult(fitted, params, fp, theta, fp.values(params), se, ci, corr, cov, 0.5 * chi2, chi2, dof, known, it, converged,
                     message, history, pieces, ident, cost, time.perf_counter() - t_start, method, flags, warnings,
                     {getattr(e, "name", type(e).__name__): noise_scales(e) for e in experiments}, tuple(final),
                     choices + fp.active(zb), at_start)


def noise_scales(experiment) -> dict:
    """``{quantity: (noise per residual [SI], SI unit)}`` of an experiment, in the order of its
    residual vector: what its residuals are divided by (static curves and time histories by
    output, frequency responses as log magnitude and phase); empty for one that does not say."""
    e = experiment
    units_of = dict(getattr(getattr(e, "system", None), "output_units", {}) or {})
    if hasattr(e, "noise_mag"):
        n = int(np.size(e.freq_Hz))
        return {"log magnitude": (np.broadcast_to(np.asarray(e.noise_mag, float), (n,)), "1"),
                "phase": (np.broadcast_to(np.asarray(e.noise_phase, float), (n,)), "rad")}
    noise = getattr(e, "noise", None)
    if isinstance(noise, Mapping):
        return {k: (np.broadcast_to(np.asarray(noise[k], float), (int(np.size(v)),)), units_of.get(k, "")) for k, v in e.measured.items()}
    if noise is not None and hasattr(e, "output"):
        return {e.output: (np.broadcast_to(np.asarray(noise, float), (e.size,)), units_of.get(e.output, ""))}
    return {}


def chi2_plausible(chi2: float, dof: int) -> bool:
    """Whether ``chi2`` on ``dof`` degrees of freedom is what noise of the stated level gives:
    within 5 standard deviations of chi2/dof = 1 (``sqrt(2/dof)`` each), and never more than
    1.5 or less than 0.1 (a model error that large is visible on the plot at any dof)."""
    r = chi2 / max(dof, 1)
    return 0.1 <= r <= 1.0 + max(0.5, 5.0 * math.sqrt(2.0 / max(dof, 1)))


def _opposite(experiments, r0) -> list:
    """A line for each curve (an experiment with measured ``y`` and ``noise``) that the start
    model runs against: the correlation of the start prediction ``y + r noise`` with ``y``
    below -0.5, the mark of a reversed polarity of drive or output (a fit then flattens the
    model, e.g. drives the coil turns to their bound, rather than turn it round)."""
    out, k0 = [], 0
    for e in experiments:
        n = e.size
        y, noise = getattr(e, "y", None), getattr(e, "noise", None)
        if y is not None and noise is not None and np.size(y) == n and n > 2:
            y = np.asarray(y, float)
            pred = y + r0[k0:k0 + n] * np.broadcast_to(np.asarray(noise, float), (n,))
            if np.std(pred) > 0 and np.std(y) > 0 and (c := float(np.corrcoef(pred, y)[0, 1])) < -0.5:
                out.append(f"{getattr(e, 'name', type(e).__name__)}: the model at the start runs opposite to the data "
                           f"(correlation {c:+.2f}): is the polarity of the drive or of the measured quantity reversed "
                           "(jaxsv fit --invert QUANTITY)?")
        k0 += n
    return out


def _flags(fp, z, theta, ci, ident, chi2, dof, known, fitted) -> list:
    """What makes a fit's result untrustworthy even when the optimiser stopped: a parameter
    on its bound, an interval of no width, a parameter the data cannot determine, a chi2 that
    the stated noise cannot explain, geometry no valve has. (Parameters correlated above
    :data:`CORRELATED` are warnings: their intervals may still be narrow.)"""
    from jaxsv.params.plausibility import implausible

    flags = []
    at = fp.bound_reached(np.asarray(z))
    geometry = {**{(i, "upper"): c for i, _, _, c in fp.constraints}, **{(k, side): c for k, side, c in fp.tightened}}
    for k, n in enumerate(fp.names):
        c = geometry.get((k, at[k]))
        if c is not None:
            flags.append(f"{n} = {theta[k]:.6g} {fp.units[k]} reached its {at[k]} bound, set by the geometry constraint "
                         f"{c.name} <= {c.factor:.4g} {c.limit} ({c.why}): the data ask for geometry no valve has; its interval "
                         "means nothing (the model lacks an effect, or another parameter is wrong)")
        elif at[k]:
            b = fp.lower[k] if at[k] == "lower" else fp.upper[k]
            flags.append(f"{n} = {theta[k]:.6g} {fp.units[k]} reached its {at[k]} bound {b:.6g}: the data push it beyond; "
                         "its interval means nothing (widen the bound with --bound if that is physical, or the model lacks an effect)")
        elif not ci[k, 1] - ci[k, 0] > 1e-6 * abs(theta[k]):
            flags.append(f"{n}: 95 % interval of zero width [{ci[k, 0]:.6g}, {ci[k, 1]:.6g}] {fp.units[k]}")
    flags += [f"the data cannot determine {n}" for n in ident.undetermined]
    if known and not chi2_plausible(chi2, dof):
        r = chi2 / max(dof, 1)
        flags.append(f"chi2/dof = {r:.3g} with the stated noise: " + (
            f"the model misses the data by {math.sqrt(r):.2g} noise sigmas RMS (or the noise is {math.sqrt(r):.2g}x larger than "
            f"stated); the intervals assume neither and are too narrow by at least {math.sqrt(r):.2g}x" if r > 1 else
            "the residuals are far below the stated noise (the noise is overstated; the intervals are too wide)"))
    flags += [f"implausible geometry: {g}" for g in implausible(fitted)]
    return flags


CONVERGED = ("cost change below ftol", "step below xtol", "gradient below gtol", "cost stalled for 5 iterations (noise floor)")
"""The stop reasons of :func:`minimise` that mean convergence (the others: "maximum number of
iterations", "damping grew without progress", "cannot be evaluated at the start")."""


class Minimised(NamedTuple):
    """Per start (first axis): final coordinates, residuals, Jacobian, cost, whether it
    stopped, and why; ``iterations`` and ``history`` (the first start's cost) are shared."""

    z: np.ndarray
    residuals: np.ndarray
    jacobian: np.ndarray
    cost: np.ndarray
    done: np.ndarray
    messages: list
    iterations: int
    history: list


def _trust_region_step(H, g, radius):
    """Per row, the minimiser of ``g.p + p.H.p / 2`` subject to ``|p| <= radius`` (More &
    Sorensen 1983): the Gauss-Newton step where it lies inside, else ``-(H + lam I)^-1 g`` with
    the damping ``lam`` that puts it on the boundary, by bisection on the eigen-decomposition of
    ``H`` (``|p(lam)|`` decreases with ``lam``; bracket ``[|g|/radius - e_max, |g|/radius]``)."""
    e, V = np.linalg.eigh(H)
    e = np.maximum(e, 0.0)
    a = np.einsum("spq,sp->sq", V, g)  # g in the eigenbasis

    def minus_step(lam):  # (H + lam I)^-1 g in the eigenbasis; 0 along directions without curvature or gradient
        den = e + lam[:, None]
        return np.divide(a, den, out=np.zeros_like(a), where=den > 0)

    def length(lam):
        return np.linalg.norm(minus_step(lam), axis=1)

    inside = (e[:, 0] > 1e-12 * np.maximum(e[:, -1], 1e-300)) & (length(np.zeros(len(g))) <= radius)
    hi = np.linalg.norm(g, axis=1) / radius
    lo = np.maximum(hi - e[:, -1], 0.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        long = length(mid) > radius
        lo, hi = np.where(long, mid, lo), np.where(long, hi, mid)
    return -np.einsum("spq,sq->sp", V, minus_step(np.where(inside, 0.0, hi)))


def _predicted_reduction(step, g, H):
    """Per row, the cost reduction the Gauss-Newton model promises for ``step``."""
    return -(np.einsum("sp,sp->s", step, g) + 0.5 * np.einsum("sp,spq,sq->s", step, H, step))


_JACOBIAN_AT_TRIALS_UP_TO = 2
"""Coordinates per row up to which :func:`minimise` evaluates each trial with its Jacobian (one
compiled program, the Jacobian of an accepted step at hand) rather than the residuals alone and
then the Jacobian of the accepted rows (two programs): measured on the example's diagnosis
(15 rows, 1 coordinate each) the second program's compilation (10 s) outweighs the tangent
solves that rejected trials waste; with 7 coordinates a row (a diagnosis that searched a
calibrated baseline's five) the tangents of every trial cost more than the compilation saved
(100 s). A single row (a fit from one start) does so with any number of coordinates: its few
rejected trials waste a few tangent solves, where the second program compiles about as long as
the first (the quasi-static fit of tests/test_fit_quasi_static.py: 32 s of 37)."""


def minimise(obj, Z, R, J, *, aux=None, method: str = "lm", max_iterations: int = 50, ftol: float = 1e-10,
             xtol: float = 1e-8, gtol: float = 1e-8, learning_rate: float = 0.05, radius: float | None = None,
             far: float | None = None, keep=None, progress=None) -> Minimised:
    """Least squares ``0.5 |obj(z)|^2`` from every row of ``Z`` at once (residuals ``R`` and
    Jacobians ``J`` given at ``Z``; one compiled evaluation per iteration over the rows still
    running, see :func:`_by_row`).

    With ``aux`` (a pytree whose leaves have one row per row of ``Z``) the objective is
    ``obj(z, aux_row)``: the rows may then be different problems of one model, e.g. one fault
    hypothesis each. Levenberg-Marquardt with Nielsen's damping update and Marquardt's diagonal
    scaling (``"lm"``) or as a trust region (``"tr"``), Gauss-Newton with step halving, or
    optax's Adam / L-BFGS (not with ``aux``); see the module docstring. ``radius``: the first
    trust radius of ``"tr"``, in ``z`` along every coordinate at once (times ``|D|``; default
    ``|D z0|`` per row, ``|D|`` where that is 0). ``far``: a row whose cost is above ``far`` times
    the lowest row's and that gained under 1 % of it in 3 iterations stops there, its cost an
    upper bound (rows of one batch that compete, e.g. fault hypotheses: it cannot catch up);
    rows where ``keep`` is true never do.
    """
    Zc = np.asarray(Z, dtype=float)
    S, p = Zc.shape
    if aux is not None and method not in ("lm", "tr", "gn"):
        raise ValueError("per-row problems (aux) are solved by 'lm', 'tr' or 'gn' only")
    ok0 = np.all(np.isfinite(R), axis=1) & np.all(np.isfinite(J), axis=(1, 2))
    cost = np.where(ok0, 0.5 * np.sum(R**2, axis=1), np.inf)
    lam = np.full(S, 1e-3)
    nu = np.full(S, 2.0)
    # "tr": the region |D p| <= radius, D the largest column norms of J so far (MINPACK's
    # scaling: invariant to the units of each coordinate, as Marquardt's damping is)
    dscale = np.linalg.norm(np.where(ok0[:, None, None], J, 0.0), axis=1)
    dscale = np.where(dscale > 0, dscale, 1.0)
    if radius is not None:
        radius = float(radius) * np.linalg.norm(dscale, axis=1)
    else:
        radius = np.linalg.norm(dscale * Zc, axis=1)
        radius = np.where(radius > 0, radius, np.linalg.norm(dscale, axis=1))
    done = ~ok0
    messages = ["maximum number of iterations" if ok else "cannot be evaluated at the start" for ok in ok0]
    history = [float(cost[0])]
    best_hist = [cost.copy()]
    opt_state = None
    if method in ("adam", "lbfgs"):
        import optax

        opt = optax.adam(learning_rate) if method == "adam" else optax.lbfgs()
        opt_state = jax.vmap(opt.init)(jnp.asarray(Zc))
    # trials with their Jacobian (one compiled program) for few coordinates: _JACOBIAN_AT_TRIALS_UP_TO
    with_jacobian = method in ("lm", "tr") and (p <= _JACOBIAN_AT_TRIALS_UP_TO or S == 1)
    may_fall_behind = np.ones(S, bool) if keep is None else ~np.asarray(keep, bool)
    it = 0
    for it in range(1, max_iterations + 1):
        Jf = np.where(done[:, None, None], 0.0, J)  # a stopped row (or one that never started) takes no step
        g = np.einsum("snp,sn->sp", Jf, np.where(done[:, None], 0.0, R))
        H = np.einsum("snp,snq->spq", Jf, Jf)
        if method == "tr":
            dscale = np.where(done[:, None], dscale, np.maximum(dscale, np.linalg.norm(Jf, axis=1)))
            step = _trust_region_step(H / (dscale[:, :, None] * dscale[:, None, :]), g / dscale, radius) / dscale
            # the model's own minimum (inside the region) promises a relative reduction below
            # ftol: converged without trying it (saves each converging row's last evaluation)
            model_min = np.linalg.norm(dscale * step, axis=1) < 0.99 * radius
            flat = ~done & model_min & (_predicted_reduction(step, g, H) <= ftol * cost)
            for k in np.flatnonzero(flat):
                messages[k] = "cost change below ftol"
            done |= flat
            if done.all():
                it -= 1  # nothing evaluated in this one
                break
        elif method in ("lm", "gn"):
            diag = np.diagonal(H, axis1=1, axis2=2)
            d = np.maximum(diag, 1e-12 * np.max(diag, axis=1, keepdims=True))
            d = np.where(d > 0, d, 1.0)  # a coordinate without effect: its step is 0 (its gradient is)
            damp = (lam if method == "lm" else np.zeros(S))[:, None] * d + np.where(diag > 0, 0.0, 1.0)
            A = H + damp[:, :, None] * np.eye(p)[None]
            step = -np.linalg.solve(A, g[..., None])[..., 0]
        else:
            upd, opt_state = jax.vmap(lambda st, gg, zz, cc: opt.update(gg, st, zz, value=cc, grad=gg,
                                                                          value_fn=lambda z: 0.5 * jnp.sum(obj(z) ** 2))
                                      if method == "lbfgs" else opt.update(gg, st, zz))(opt_state, jnp.asarray(g), jnp.asarray(Zc), jnp.asarray(cost))
            step = np.asarray(upd)
        step = np.where(done[:, None], 0.0, step)
        Zt = Zc + step
        if with_jacobian:
            Rt, Jt = (np.asarray(a) for a in _residuals_and_jacobian(obj, jnp.asarray(Zt), aux, jnp.asarray(~done)))
        else:
            Rt = np.asarray(_residuals(obj, jnp.asarray(Zt), aux, jnp.asarray(~done)))
        ct = np.where(np.all(np.isfinite(Rt), axis=1), 0.5 * np.sum(Rt**2, axis=1), np.inf)
        if method in ("lm", "tr", "gn"):
            pred = _predicted_reduction(step, g, H)
            rho = np.where(pred > 0, (cost - ct) / np.where(pred > 0, pred, 1.0), -1.0)
            accept = (ct < cost) & ~done
            if method == "tr":  # scipy's update_tr_radius
                length = np.linalg.norm(dscale * step, axis=1)
                radius = np.where(~done & (rho < 0.25), np.maximum(0.25 * length, 1e-300),
                                  np.where(~done & (rho > 0.75) & (length > 0.95 * radius), 2.0 * radius, radius))
            elif method == "lm":
                lam = np.where(accept, lam * np.maximum(1 / 3, 1 - (2 * rho - 1) ** 3), lam * nu)
                nu = np.where(accept, 2.0, nu * 2)
            else:  # Gauss-Newton: halve rejected steps
                retry = ~accept & ~done
                for _ in range(10):
                    if not retry.any():
                        break
                    step = np.where(retry[:, None], step / 2, step)
                    Zh = Zc + step
                    Rh = np.asarray(_residuals(obj, jnp.asarray(Zh), aux, jnp.asarray(retry)))
                    ch = np.where(np.all(np.isfinite(Rh), axis=1), 0.5 * np.sum(Rh**2, axis=1), np.inf)
                    better = retry & (ch < cost)
                    Zt, ct = np.where(better[:, None], Zh, Zt), np.where(better, ch, ct)
                    accept |= better
                    retry &= ~better
        else:
            accept = np.isfinite(ct) & ~done
        prev = cost.copy()
        Zc = np.where(accept[:, None], Zt, Zc)
        cost = np.where(accept, ct, cost)
        if accept.any():
            Rn, Jn = (Rt, Jt) if with_jacobian else \
                (np.asarray(a) for a in _residuals_and_jacobian(obj, jnp.asarray(Zc), aux, jnp.asarray(accept)))
            R = np.where(accept[:, None], Rn, R)
            J = np.where(accept[:, None, None], Jn, J)
        history.append(float(cost[0]))
        if progress:
            progress(it, float(np.min(cost)), float((radius if method == "tr" else lam)[int(np.argmin(cost))]))
        # MINPACK-style tests: relative cost reduction (actual, and predicted for a rejected
        # step), relative step, and the cosine between the residual and the Jacobian columns
        small_f = (accept & (np.abs(prev - cost) <= ftol * np.maximum(cost, 1e-300)))
        if method in ("lm", "tr", "gn"):
            small_f |= ~accept & (pred <= ftol * np.maximum(prev, 1e-300))
        small_x = np.linalg.norm(step, axis=1) <= xtol * (np.linalg.norm(Zc, axis=1) + xtol)
        gn = np.abs(np.einsum("snp,sn->sp", J, R))
        scale = np.linalg.norm(J, axis=1) * np.linalg.norm(R, axis=1, keepdims=True)
        small_g = np.max(np.where(scale > 0, gn / np.where(scale > 0, scale, 1.0), 0.0), axis=1) <= gtol
        stuck = (lam > 1e12) if method == "lm" else np.zeros(S, bool)
        best_hist.append(cost.copy())
        stalled = np.zeros(S, bool)
        if len(best_hist) > 5:  # five iterations that gained less than 1e-6 of the cost: the noise floor
            old_c = best_hist[-6]
            stalled = accept & np.isfinite(cost) & (old_c - cost <= 1e-6 * np.maximum(cost, 1e-300))  # rejected steps: damping still adapting
        behind = np.zeros(S, bool)
        if far is not None and len(best_hist) > 3 and np.any(np.isfinite(cost)):
            behind = may_fall_behind & np.isfinite(cost) & (cost > far * np.min(cost)) & (best_hist[-4] - cost <= 0.01 * cost)
        for k in np.flatnonzero(~done):
            reason = ("cost change below ftol" if small_f[k] else "step below xtol" if small_x[k] else "gradient below gtol"
                      if small_g[k] else "cost stalled for 5 iterations (noise floor)" if stalled[k] else
                      "damping grew without progress" if stuck[k] else
                      f"far behind the best row (cost above {far:g} times its), gaining under 1 % in 3 iterations: "
                      "stopped, its cost an upper bound" if behind[k] else None)
            if reason:
                messages[k] = reason
                done[k] = True
        if done.all():
            break
    return Minimised(Zc, R, J, cost, done, messages, it, history)


def evaluation_error(experiments, params, where: str) -> str:
    """Why the residuals cannot be evaluated at ``params`` (described as ``where``, e.g. "the
    starting parameters"): the solver's failure (where and why) when a simulation fails, else
    which experiment gives non-finite residuals."""
    what = f"the residuals cannot be evaluated at {where}"
    for e in experiments:
        name = getattr(e, "name", type(e).__name__)
        why = e.failure(params) if hasattr(e, "failure") else None  # a simulation or a steady state that fails
        if why:
            return f"{what}: experiment {name!r}: {why}"
        r = np.asarray(eqx.filter_jit(lambda e, q: e.residuals(q))(e, params))
        if not np.all(np.isfinite(r)):
            return (f"{what}: experiment {name!r} gives non-finite residuals at "
                    f"{np.count_nonzero(~np.isfinite(r))} of {r.size} points; check the data's units, the inputs and the "
                    "parameter set")
    return f"{what}: their Jacobian is not finite"
