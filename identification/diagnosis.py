"""Fault-magnitude estimation and isolation: which registered fault, of what size, best explains
bench data, judged against the valve's normal variation and the sensor noise.

Every hypothesis -- "no fault", each single fault, optionally each pair -- is a small least-
squares problem of one shared model: the nominal parameters with *all* candidate faults
applied, each at magnitude 0 except the hypothesis' own (a fault at 0 is the identity), plus
the **nuisance parameters** of normal variation (operating conditions such as oil temperature
and supply pressure, parameter tolerances) that every hypothesis, "no fault" included, may
move within their envelope. The hypotheses are solved together, one batch of trust-region
Levenberg-Marquardt searches (:func:`identification.fit.minimise`, ``method="tr"``: one
compiled model, each iteration evaluating only the hypotheses still running; the trust region
keeps a wrong hypothesis, a large-residual problem, from overshooting into the rough far end
of its range), so a diagnosis of all single faults costs about one fit of a few parameters per
hypothesis, without a compilation per hypothesis. Jacobians come from the tangent-linear model
(``SolverSettings(adjoint="tangent")``), finite through stiff friction.

Statistics (noise levels known, as the experiments state them):

* nuisance ``theta = centre + sigma z`` with a Gaussian prior: the envelope ``[lo, hi]`` is its
  95 % range (``sigma = (hi - lo) / 4``); the prior enters as the residuals ``z``; ``theta``
  saturates smoothly (tanh) at the envelope widened by half its width each side;
* a fault magnitude ``m = scale z`` (``scale`` the width of its range), clipped to the range;
  a one-sided fault whose parameters stay physical slightly below 0 may go there
  (``-10 %`` of its range), so that a healthy valve's estimates scatter about 0 and the
  interval, not a bound, says "zero is possible";
* standard errors from the Gauss-Newton covariance ``(J^T J)^-1`` of each hypothesis, 95 %
  interval ``m +- 1.96 se`` cut to the range;
* a *discrete* fault (:attr:`jaxsv.faults.Fault.discrete`: a coil disconnected) is not fitted
  but evaluated at its end value (standard error 0), and counts no magnitude in ``k`` below;
  combinations of any size may be listed (``pairs=[("coil_cut_1", "coil_cut_2", "coil_cut_3")]``);
* ranking by BIC, ``chi2 + k ln n`` (``k`` fault magnitudes, ``n`` data residuals), or AIC
  ``chi2 + 2 k``; ``posterior`` normalises ``prior * exp(-BIC / 2)``: uniform over the
  hypotheses, or (``priors="fmea"``) the FMEA failure rates of seed 000 Table 1 over
  ``exposure_hours`` of operation, the remainder being "no fault".

A fault is *detected* when its hypothesis ranks above "no fault"; the diagnosis never reports a
fault whose evidence does not beat "no fault" (it says which faults this test cannot see
below which magnitude, :func:`detectability`).

Physical magnitudes only: a hypothesis whose best magnitude lies outside the fault's physical
range (below 0 in the extension, or at the end of its range) *does not explain the data*; it
is reported so, never as an estimate, and ranked by its physically bounded fit (below 0: the
nested 'no fault' point, magnitude 0).

Model error (every model of a real valve is a little wrong): when the best hypothesis leaves
``chi2 / dof`` above what the noise allows (above its 99.9 % point, ``dof + 3.09 sqrt(2 dof)``),
the diagnosis says so, treats ``s2 = chi2 / dof`` as the model-error floor, and uses the
*scaled covariance* (quasi-likelihood): standard errors times ``sqrt(s2)``, and the data's chi2
divided by ``s2`` in the BIC / AIC and the posterior, so that a fault is reported only on
evidence beyond the floor.

Baseline-relative diagnosis (``baseline=``, :func:`calibrate_baseline`,
:func:`baseline_from_fit`): the as-built valve is first calibrated on a healthy record of the
same test (the parameters chosen by identifiability, or given); its calibrated parameters,
with their covariance, enter every hypothesis as a correlated Gaussian nuisance block
(``theta = theta_b + L z_b``, ``L L^T`` the covariance), so the baseline's own uncertainty is
carried into each fault's interval. Each hypothesis is searched with the baseline held at its
values, then takes one Gauss-Newton step of the joint problem, baseline coordinates included,
whose Jacobian gives the interval (:func:`_joint`): the linearisation of the joint fit, as the
baseline moves by about its standard errors. Measured on records made as the README's example
(another noise draw) against their fitted set (five calibrated parameters, a temperature
nuisance, 15 hypotheses): a 20 % clog as 0.2003 +- 0.0018 in 49-60 s, where the joint search in
seven coordinates a row gave 0.2004 +- 0.0016 in 302 s, its slow hypotheses crawling to the
iteration limit. When the healthy record itself misfits after calibration, its residual is
the *discrepancy model*: the faulted record's residuals are taken relative to
it, ``(r_f - c r_h) / sqrt(1 + c^2)`` (``c`` the ratio of the two records' noise levels), the
additive model error measured on the same test removed. The ``chi2 / dof`` of a baseline the
model misfits (from its record, or from the report of a fitted parameter file) is a floor under
``s2`` either way, and the diagnosis says that the model misfits: the model error need not
carry over unchanged to the faulted record (measured: the example's in-service record against
a baseline calibrated in four parameters that left chi2/dof = 22 gave a 20 % clog as 0.2076 +-
0.00026 with a chi2/dof of 1.19 after the discrepancy was removed).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from jaxsv import parameters as P
from jaxsv.faults import fmea_prior, get_fault, list_faults

from .experiments import residuals_of, shared_models, with_adjoint
from .fit import CONVERGED, FitError, _residuals_and_jacobian, _trust_region_step, evaluation_error, minimise

__all__ = ["Nuisance", "FaultEstimate", "Hypothesis", "Diagnosis", "Baseline", "diagnose", "estimate_fault", "calibrate_baseline",
           "baseline_from_fit", "misfits", "DEFAULT_RATE_PER_FH"]

DEFAULT_RATE_PER_FH = 1e-7
"""Prior rate per flight hour of a fault without FMEA data (``priors="fmea"``)."""

_EXTEND = 0.1  # one-sided faults may go this fraction of their range below 0

_FTOL = 1e-8
"""Relative cost change that ends a hypothesis' search (scipy least_squares' default; the fit's
1e-10 buys digits far below the statistics: at chi2 ~ 400 a change of 4e-6, against the
BIC differences of order 1 that rank hypotheses)."""

_FAR_BEHIND = 100.0
"""A hypothesis whose cost is above this many times the best row's, and that gains under 1 % of
it in 3 iterations, stops searching (:func:`identification.fit.minimise`'s ``far``): its chi2 an
upper bound, far beyond any criterion's reach ('no fault' never stops so: the bounded fits stand on it).
At that pace closing the gap (a 99 % drop) takes over a thousand iterations, against a limit of
40; a window of 5 iterations instead cost 5 s more on the README's example and stopped the same rows."""

_NO_WORSE_TOL = 0.01  # chi2 units: a fault hypothesis may end this much above 'no fault' before it falls back

_JOINT_RADIUS = 5.0
"""The longest joint step of :func:`_joint`, in standard deviations of the baseline's and the
nuisance's priors: the linearised joint problem is trusted that far (a calibrated parameter's
few-per-cent interval, five times)."""

_MISFIT_Z = 3.09  # chi2 above dof + this many sqrt(2 dof) (its 99.9 % point): the model misfits
_GROUP_LOG_RATIO = math.log(20.0)  # hypotheses within a posterior factor 20 of the best form its ambiguity group
_ALIKE = 0.02  # and, when the model misfits, the faults whose isolability with the best is below this (they look alike)


def misfits(chi2: float, dof: int) -> bool:
    """Whether ``chi2`` over ``dof`` degrees of freedom is more than noise explains (above the
    99.9 % point of its distribution, normal approximation)."""
    return bool(dof > 0 and chi2 > dof + _MISFIT_Z * math.sqrt(2.0 * dof))


@dataclasses.dataclass(frozen=True)
class Nuisance:
    """Normal variation: parameter name -> (low, high) envelope in SI (the 95 % range of a
    Gaussian prior), e.g. ``{"supply.temperature": (273.15, 363.15)}``."""

    ranges: Mapping[str, tuple]

    def arrays(self, params):
        names = tuple(self.ranges)
        for n in names:
            lo, hi = (float(v) for v in self.ranges[n])
            plo, phi = P.info(params, n).bounds
            if not (plo <= lo < hi <= phi):
                raise ValueError(f"nuisance {n}: envelope [{lo:g}, {hi:g}] must satisfy low < high inside its physical "
                                 f"range [{plo:g}, {phi:g}]")
        centre = np.array([0.5 * (float(self.ranges[n][0]) + float(self.ranges[n][1])) for n in names])
        sigma = np.array([0.25 * (float(self.ranges[n][1]) - float(self.ranges[n][0])) for n in names])
        return names, centre, sigma

    def limits(self, params):
        """Hard limits of the search: the envelope widened by half its width each side, inside
        the physical range (a hypothesis that needs more is not normal variation)."""
        lo, hi = [], []
        for n in self.ranges:
            a, b = (float(v) for v in self.ranges[n])
            plo, phi = P.info(params, n).bounds
            lo.append(max(a - 0.5 * (b - a), plo))
            hi.append(min(b + 0.5 * (b - a), phi))
        return np.array(lo), np.array(hi)


class _Relative(eqx.Module):
    """The discrepancy model: ``experiment``'s residuals relative to the healthy record's at the
    calibrated valve, ``(r - offset) * gain`` with ``offset = c r_h``, ``gain = 1 / sqrt(1 + c^2)``."""

    experiment: object
    offset: jnp.ndarray
    gain: jnp.ndarray

    def residuals(self, params):
        return (self.experiment.residuals(params) - self.offset) * self.gain

    def model_key(self):
        return self.experiment.model_key() if hasattr(self.experiment, "model_key") else None

    def pool_key(self):
        return self.experiment.pool_key() if hasattr(self.experiment, "pool_key") else None

    def steady_targets(self):
        return self.experiment.steady_targets()

    def model(self, params):
        return self.experiment.model(params)

    def residuals_from(self, model, params):
        return (self.experiment.residuals_from(model, params) - self.offset) * self.gain

    @property
    def size(self) -> int:
        return self.experiment.size

    @property
    def name(self) -> str:
        return getattr(self.experiment, "name", type(self.experiment).__name__)

    def failure(self, params):
        return self.experiment.failure(params) if hasattr(self.experiment, "failure") else None


class _Row(NamedTuple):
    """One row of a batch: the hypothesis' fault indices ``idx`` (the null index for 'no fault'),
    and the coordinates ``u`` a search moves (or a Jacobian differentiates): ``z = base + basis u``."""

    idx: jnp.ndarray  # (d,) int
    base: jnp.ndarray  # (p,) the full coordinates at u = 0
    basis: jnp.ndarray  # (p, q)


def _batch_rows(idx_rows, p: int, columns) -> _Row:
    """A batch's rows (``idx_rows``: fault indices per row) moving the coordinates ``columns``
    of ``z`` (width ``p``) from 0."""
    idx = np.array(idx_rows, dtype=np.int32).reshape(len(idx_rows), -1)
    basis = np.eye(p)[:, list(columns)]
    return _Row(jnp.asarray(idx), jnp.zeros((len(idx), p)), jnp.asarray(np.tile(basis, (len(idx), 1, 1))))


def _full(rows: _Row, U) -> np.ndarray:
    """The full coordinates ``z = base + basis u`` of every row of a batch at its ``U``."""
    return np.asarray(rows.base) + np.einsum("spq,sq->sp", np.asarray(rows.basis), np.asarray(U))


class _Hypotheses(eqx.Module):
    """Residuals of hypothesis ``row.idx`` (indices of its faults; the null index for 'no fault')
    at ``z = row.base + row.basis u`` = [fault coordinates..., nuisance coordinates...,
    calibrated-baseline coordinates...]: data residuals, then the priors of the nuisance and
    baseline coordinates."""

    params: object
    experiments: tuple
    faults: tuple = eqx.field(static=True)
    nuisance: tuple = eqx.field(static=True)
    lower: jnp.ndarray
    upper: jnp.ndarray
    scale: jnp.ndarray
    centre: jnp.ndarray
    sigma: jnp.ndarray
    nuisance_lower: jnp.ndarray
    nuisance_upper: jnp.ndarray
    fixed: jnp.ndarray  # per candidate (and the null index): the end value of a discrete fault, nan for a fitted one
    calibrated: tuple = eqx.field(static=True, default=())
    calibrated_value: jnp.ndarray = None
    calibrated_root: jnp.ndarray = None  # L with L L^T the calibrated values' covariance
    shared: tuple = eqx.field(static=True, default=None)  # experiments sharing one model evaluation (shared_models)

    def magnitudes(self, z, idx):
        """All candidate faults' magnitudes (zeros but the hypothesis' own; a discrete fault at
        its end value, its coordinate unused; the null index ``len(faults)``, of range [0, 0],
        holds 'no fault')."""
        m = jnp.clip(self.scale[idx] * z[:idx.shape[0]], self.lower[idx], self.upper[idx])
        m = jnp.where(jnp.isnan(self.fixed[idx]), m, self.fixed[idx])
        return jnp.zeros(len(self.faults) + 1).at[idx].set(m)[:len(self.faults)]

    def params_at(self, z, idx):
        p = self.params
        d = idx.shape[0]
        if self.calibrated:  # the as-built valve within its calibration's uncertainty, before any fault acts on it
            theta = self.calibrated_value + self.calibrated_root @ z[d + len(self.nuisance):]
            for j, name in enumerate(self.calibrated):
                p = P.replace(p, name, theta[j])
        mags = self.magnitudes(z, idx)
        for k, name in enumerate(self.faults):
            p = get_fault(p, name).apply(p, mags[k])
        for j, name in enumerate(self.nuisance):
            # centre + sigma z near the envelope, saturating smoothly (tanh) at the search limits:
            # a hard clip would leave the step a zero gradient to come back along
            lo, hi = self.nuisance_lower[j], self.nuisance_upper[j]
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            p = P.replace(p, name, mid + half * jnp.tanh((self.centre[j] + self.sigma[j] * z[d + j] - mid) / half))
        return p

    def __call__(self, u, row: _Row):
        z = row.base + row.basis @ u
        p = self.params_at(z, row.idx)
        r = residuals_of(self.experiments, p, self.shared)
        return jnp.concatenate([r, z[row.idx.shape[0]:]])

    @property
    def width(self) -> int:
        """Coordinates of a single-fault hypothesis' ``z`` but its own: nuisance, then calibrated."""
        return len(self.nuisance) + len(self.calibrated)


@dataclasses.dataclass
class FaultEstimate:
    """One fault's estimated magnitude (in the fault's unit) with its 95 % interval."""

    fault: str
    unit: str
    magnitude: float
    std_error: float
    ci95: tuple
    bounds: tuple
    at_bound: bool
    outside: float | None = None  # the best magnitude when it lies outside the physical range (no estimate then)

    @property
    def physical(self) -> bool:
        """Whether the best magnitude lies inside the fault's physical range (an estimate)."""
        return self.outside is None

    @property
    def significance(self) -> float:
        """``|m| / se``: how many standard errors the estimate lies from healthy."""
        return abs(self.magnitude) / self.std_error if self.std_error > 0 else math.inf  # nan at a bound

    def text(self) -> str:
        u = "" if self.unit == "1" else f" {self.unit}"
        if not self.physical:
            where = "at the end of" if self.bounds[0] <= self.outside <= self.bounds[1] else "outside"
            return (f"{self.fault}: does not explain the data (best magnitude {self.outside:.4g}{u} {where} its physical range "
                    f"[{self.bounds[0]:.4g}, {self.bounds[1]:.4g}])")
        if self.at_bound:
            return f"{self.fault} = {self.magnitude:.4g}{u} (at the end of its search range)"
        if self.std_error == 0.0:
            return f"{self.fault} = {self.magnitude:.4g}{u} (a discrete failure, evaluated at its end value)"
        return f"{self.fault} = {self.magnitude:.4g}{u} +- {self.std_error:.2g} (95 % [{self.ci95[0]:.4g}, {self.ci95[1]:.4g}])"

    def scaled(self, factor: float) -> FaultEstimate:
        """The estimate with its standard error times ``factor`` (the model-error scaling)."""
        if not self.physical or self.at_bound or factor == 1.0:
            return self
        return _estimate(self.fault, self.unit, self.magnitude, self.std_error * factor, self.bounds)


def _estimate(fault, unit, m, se, bounds, at_bound=False, outside=None) -> FaultEstimate:
    """A magnitude with its 95 % interval ``m +- 1.96 se`` cut to the physical range."""
    lo, hi = bounds
    ci = (lo, hi) if at_bound or outside is not None else (max(m - 1.96 * se, lo), min(m + 1.96 * se, hi))
    return FaultEstimate(fault, unit, m, se, ci, tuple(bounds), bool(at_bound), outside)


@dataclasses.dataclass
class Hypothesis:
    """One explanation of the data and how well it does."""

    name: str
    faults: tuple
    estimates: list  # FaultEstimate per fault of the hypothesis
    nuisance: dict  # name -> fitted value (SI)
    chi2: float  # data part
    prior_chi2: float  # nuisance prior part
    n: int
    aic: float
    bic: float
    posterior: float
    converged: bool
    message: str
    params: object = dataclasses.field(repr=False)
    fitted: int = 0  # magnitudes fitted (a discrete fault's is evaluated, not fitted): the criteria's k
    residuals: np.ndarray | None = dataclasses.field(default=None, repr=False)  # data residuals as diagnosed, noise-scaled

    @property
    def explains(self) -> bool:
        """Whether every magnitude of the hypothesis is physical ('no fault' always is)."""
        return all(e.physical for e in self.estimates)

    def to_dict(self) -> dict:
        return {"name": self.name, "faults": list(self.faults), "posterior": self.posterior, "bic": self.bic, "aic": self.aic,
                "chi2": self.chi2, "prior_chi2": self.prior_chi2, "n": self.n, "converged": self.converged, "message": self.message,
                "explains": self.explains,
                "estimates": [{"fault": e.fault, "unit": e.unit, "magnitude": e.magnitude,
                               "std_error": None if math.isnan(e.std_error) else e.std_error,
                               "ci95": list(e.ci95), "at_bound": e.at_bound, "outside_physical_range": e.outside}
                              for e in self.estimates],
                "nuisance": self.nuisance}


@dataclasses.dataclass
class Baseline:
    """The as-built healthy valve a diagnosis is relative to (:func:`calibrate_baseline`,
    :func:`baseline_from_fit`).

    Attributes:
        params: the calibrated healthy parameter set (SI).
        calibrated: names of the calibrated parameters.
        values, covariance: their values and covariance (SI).
        chi2, dof: the healthy record's residual after calibration (``None``: unknown).
        residuals: that record's noise-scaled residuals at ``params``, per experiment (for the
            discrepancy model; ``None`` for a baseline from a parameter file).
        experiments: the healthy records (``None`` for a baseline from a parameter file).
        source: where it came from, for the report.
        how: why these parameters were calibrated (given, or chosen by identifiability).
    """

    params: object = dataclasses.field(repr=False)
    calibrated: tuple
    values: np.ndarray
    covariance: np.ndarray
    chi2: float | None
    dof: int | None
    residuals: list | None = dataclasses.field(default=None, repr=False)
    experiments: tuple | None = dataclasses.field(default=None, repr=False)
    source: str = "baseline"
    how: str = "given"

    @property
    def chi2_dof(self) -> float | None:
        return None if self.chi2 is None or not self.dof else self.chi2 / self.dof

    @property
    def misfits(self) -> bool:
        """Whether the calibrated model leaves more than noise on the healthy record."""
        return self.chi2 is not None and misfits(self.chi2, self.dof)

    def text(self) -> str:
        cal = ", ".join(f"{n} = {v:.6g} +- {math.sqrt(max(self.covariance[k, k], 0.0)):.2g}"
                        for k, (n, v) in enumerate(zip(self.calibrated, self.values))) or "nothing calibrated"
        fit = "" if self.chi2_dof is None else f"; chi2/dof = {self.chi2_dof:.3g} on it after calibration" + \
            (" (the model misfits the healthy record: that is the model-error floor)" if self.misfits else " (within the noise)")
        return f"baseline {self.source}: {cal} ({self.how}){fit}"

    def to_dict(self) -> dict:
        return {"source": self.source, "how": self.how, "calibrated": list(self.calibrated), "values": [float(v) for v in self.values],
                "covariance": np.asarray(self.covariance).tolist(), "chi2": self.chi2, "dof": self.dof, "misfits": self.misfits}


@dataclasses.dataclass
class Diagnosis:
    """Ranked hypotheses (best first) and the conclusion.

    ``chi2_dof`` is the best hypothesis' data chi2 per degree of freedom; ``scale2`` the
    model-error factor ``s2`` the statistics use (1: the model explains the data to the noise);
    ``model_error`` says how model error was treated; ``group`` the ambiguity group of the
    best hypothesis (those within a posterior factor 20 that explain the data, and when the model
    misfits also the faults that look alike to the test, isolability below 0.02) and
    ``separating_test`` the candidate test that best tells the group's faults apart."""

    hypotheses: list
    criterion: str
    priors: str
    seconds: float
    iterations: int
    chi2_dof: float = 1.0
    dof: int = 0
    scale2: float = 1.0
    model_error: str = "none: the model explains the data to the noise level"
    baseline: Baseline | None = None
    group: list = dataclasses.field(default_factory=list)
    separating_test: object = None
    misfit: bool = False  # the model (or the baseline's floor) leaves more than the noise: statistics scaled
    pieces: list = dataclasses.field(default_factory=list, repr=False)  # per experiment (name, size, (offset, gain) or None)

    @property
    def best(self) -> Hypothesis:
        return self.hypotheses[0]


    @property
    def fault_found(self) -> bool:
        return bool(self.best.faults)

    def residuals_by_experiment(self, h: Hypothesis) -> dict:
        """``h``'s noise-scaled residuals ``(model - measured) / noise`` by experiment name: the
        model's own at ``h.params``, the discrepancy model's offsets put back (its residuals
        relative to the healthy record's are ``(r - offset) * gain``). Empty where unknown."""
        if h.residuals is None or sum(n for _, n, _ in self.pieces) != np.size(h.residuals):
            return {}
        out, k = {}, 0
        for name, n, rel in self.pieces:
            r = np.asarray(h.residuals[k:k + n])
            out[name] = r if rel is None else r / np.asarray(rel[1]) + np.asarray(rel[0])
            k += n
        return out

    def get(self, name: str) -> Hypothesis:
        for h in self.hypotheses:
            if h.name == name:
                return h
        raise KeyError(f"no hypothesis {name!r}; hypotheses are {[h.name for h in self.hypotheses]}")

    def verdict(self) -> str:
        """Fault or no fault, beyond the model-error floor."""
        b = self.best
        beyond = " beyond the model-error floor" if self.misfit else ""
        if not b.faults:
            return f"no fault{beyond}: the data are explained by normal variation and sensor noise" + \
                (" and the model's error" if self.misfit else "")
        if len(self.group) > 1:
            return f"fault{beyond}, one of {len(self.group)} that this test does not tell apart: " + \
                "; ".join(e.text() for h in self.group for e in h.estimates)
        return f"fault{beyond}: " + "; ".join(e.text() for e in b.estimates)

    def conclusion(self) -> str:
        lines = []
        if self.misfit and misfits(self.chi2_dof * self.dof, self.dof):
            lines.append(f"the model does not explain these data to the noise level: chi2/dof = {self.chi2_dof:.3g} "
                         f"({self.dof} degrees of freedom) for the best hypothesis; model error: {self.model_error}")
        elif self.misfit:
            lines.append(f"the model does not explain the healthy baseline record to the noise level: chi2/dof = "
                         f"{self.baseline.chi2_dof:.3g} after calibration; model error: {self.model_error}")
        lines.append(self.verdict())
        return "\n".join(lines)

    def report(self, top: int = 8) -> str:
        lines = [self.conclusion()]
        if self.baseline is not None:
            lines.append(self.baseline.text())
        if self.separating_test is not None:
            lines.append(self.separating_test.text())
        lines += ["", f"{'rank':>4s} {'hypothesis':40s} {'posterior':>9s} {self.criterion.upper():>10s} {'chi2':>10s}  estimate"]
        for k, h in enumerate(self.hypotheses[:top]):
            est = "; ".join(e.text() for e in h.estimates) or "-"
            flag = "" if h.converged or not h.explains else f"  [{h.message}]"
            lines.append(f"{k + 1:4d} {h.name:40s} {h.posterior:9.3g} {getattr(h, self.criterion):10.2f} {h.chi2:10.2f}  {est}{flag}")
        if len(self.hypotheses) > top:
            lines.append(f"     ... {len(self.hypotheses) - top} more")
        scaled = f"; {self.criterion.upper()} from chi2 / {self.scale2:.3g}" if self.misfit else ""
        lines.append(f"({len(self.hypotheses)} hypotheses, priors {self.priors}{scaled}, {self.iterations} iterations, "
                     f"{self.seconds:.1f} s)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"conclusion": self.conclusion(), "fault_found": self.fault_found, "misfit": self.misfit, "chi2_dof": self.chi2_dof,
                "dof": self.dof, "scale2": self.scale2, "model_error": self.model_error, "criterion": self.criterion,
                "priors": self.priors, "seconds": self.seconds, "iterations": self.iterations,
                "baseline": None if self.baseline is None else self.baseline.to_dict(),
                "group": [h.name for h in self.group],
                "separating_test": None if self.separating_test is None else self.separating_test.to_dict(),
                "hypotheses": [h.to_dict() for h in self.hypotheses]}

    def save_json(self, path, *, overwrite: bool = False):
        from jaxsv.io import check_writable

        p = check_writable(path, overwrite)
        p.write_text(json.dumps(self.to_dict(), indent=2))
        return p


def _search_range(params, fault) -> tuple[float, float]:
    """The fault's range, extended below 0 by ``_EXTEND`` of its width where its parameters
    stay inside their physical ranges there (so that a best magnitude below 0 shows as such)."""
    lo, hi = fault.bounds
    if lo < 0.0:
        return lo, hi
    m = -_EXTEND * (hi - lo)
    try:
        q = fault.apply(params, m)
    except P.ParameterError:  # the extension leaves a parameter's physical range
        return lo, hi
    for n in fault.parameters:
        plo, phi = P.info(params, n).bounds
        v = np.asarray(P.get(q, n))  # an array parameter (all coils) element-wise
        if not np.all((plo <= v) & (v <= phi)):
            return lo, hi
    return m, hi


def _root(cov) -> np.ndarray:
    """``L`` with ``L L^T = cov`` (symmetric square root; directions of zero variance dropped)."""
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    return V * np.sqrt(np.maximum(w, 0.0))


def _model(params, experiments, faults, nuisance, baseline=None, offsets=None):
    """The hypotheses' shared model. Its simulations are differentiated by the tangent-linear
    model (``adjoint="tangent"``), whatever the experiments' own adjoint: the candidates include
    stiff Coulomb friction (slide binding), whose forward-mode derivative by the explicit solver
    grows without bound (:mod:`jaxsv.variational`), and each hypothesis has one direction per
    magnitude, where the tangent-linear model costs what forward mode does. ``offsets``: per
    experiment ``(offset, gain)`` of the discrepancy model, or ``None``."""
    experiments = [with_adjoint(e, "tangent") for e in experiments]
    if offsets is not None:
        experiments = [_Relative(e, jnp.asarray(o), jnp.asarray(g)) for e, (o, g) in zip(experiments, offsets)]
    nuisance = nuisance or Nuisance({})
    names, centre, sigma = nuisance.arrays(params)
    nlo, nhi = nuisance.limits(params)
    rng = np.array([_search_range(params, get_fault(params, f)) for f in faults] + [(0.0, 0.0)])  # + the null index
    scale = np.array([get_fault(params, f).bounds[1] - get_fault(params, f).bounds[0] for f in faults] + [0.0])
    fixed = np.array([get_fault(params, f).bounds[1] if get_fault(params, f).discrete else np.nan for f in faults] + [np.nan])
    cal = () if baseline is None else tuple(baseline.calibrated)
    value = None if not cal else jnp.asarray(baseline.values, dtype=float)
    root = None if not cal else jnp.asarray(_root(np.asarray(baseline.covariance, dtype=float)))
    return _Hypotheses(params, tuple(experiments), tuple(faults), names, jnp.asarray(rng[:, 0]), jnp.asarray(rng[:, 1]),
                       jnp.asarray(scale), jnp.asarray(centre), jnp.asarray(sigma), jnp.asarray(nlo), jnp.asarray(nhi),
                       jnp.asarray(fixed, dtype=jnp.float64), cal, value, root, shared_models(experiments))


def _nuisance_start(model, params):
    """Nuisance coordinates of the nominal parameters (the start of every hypothesis): the
    inverse of :meth:`_Hypotheses.params_at`'s saturating map (a nominal value beyond the search
    limits starts at the limit)."""
    lo, hi = np.asarray(model.nuisance_lower), np.asarray(model.nuisance_upper)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    v = np.array([float(np.asarray(P.get(params, n))) for n in model.nuisance])
    z = list((mid + half * np.arctanh(np.clip((v - mid) / half, -1 + 1e-9, 1 - 1e-9)) - np.asarray(model.centre)) / np.asarray(model.sigma))
    return np.array(z)


def _solve(model, specs, z_nuis, *, max_iterations, progress):
    """One batch of hypotheses of ``d`` fault coordinates each: ``specs`` lists per hypothesis
    its fault indices (``d`` of them; the null index ``len(model.faults)``, a magnitude held at
    0, makes 'no fault' a row of the single-fault batch: one compilation for both) and its start
    fractions. The search moves the fault and nuisance coordinates, a calibrated baseline held at
    its values (:func:`_joint` then adds it). Returns the batch result, per hypothesis the row of
    its best start, and the rows (:class:`_Row`)."""
    rows, zs, idx_rows = [], [], []
    scale = np.asarray(model.scale)
    lower, upper = np.asarray(model.lower), np.asarray(model.upper)
    for h, (idx, starts) in enumerate(specs):
        for s in starts:
            zf = [(lower[k] + s * (upper[k] - lower[k])) / scale[k] if scale[k] > 0 and upper[k] > 0 else 0.0 for k in idx]
            rows.append(h)
            idx_rows.append(idx)
            zs.append(np.concatenate([zf, z_nuis]))
    d = len(specs[0][0])
    q = d + len(z_nuis)
    U = jnp.asarray(np.array(zs).reshape(len(zs), q))
    aux = _batch_rows(idx_rows, d + model.width, range(q))
    R, J = (np.asarray(a) for a in _residuals_and_jacobian(model, U, aux))
    null = [k for k, idx in enumerate(idx_rows) if all(i == len(model.faults) for i in idx)]
    if null and not np.all(np.isfinite(R[null[0]])):
        z = _full(aux, U)[null[0]]
        raise FitError(evaluation_error(model.experiments, model.params_at(jnp.asarray(z), aux.idx[null[0]]),
                                        "the healthy valve's parameters (no fault)"))
    # a trust region, at first the whole search range: the coordinates are magnitudes in units of their range
    b = minimise(model, U, R, J, aux=aux, method="tr", radius=1.0, max_iterations=max_iterations, ftol=_FTOL,
                 far=_FAR_BEHIND, keep=np.isin(np.arange(len(rows)), null), progress=progress)
    best = {}
    for k, h in enumerate(rows):
        if h not in best or b.cost[k] < b.cost[best[h]]:
            best[h] = k
    return b, [best[h] for h in range(len(specs))], aux


def _calibrated_columns(model, Z, idx, rows, q: int) -> np.ndarray:
    """``d r / d z_b``, the Jacobian along the calibrated-baseline coordinates at the full
    coordinates ``Z`` (the rows where ``rows`` is true; others NaN), from the batch's own compiled
    program (``q`` coordinates a row): ``ceil(n_b / q)`` evaluations of ``q`` directions each."""
    S, p = Z.shape
    nb = len(model.calibrated)
    cols = []
    for j0 in range(0, nb, q):
        basis = np.zeros((S, p, q))
        n = min(q, nb - j0)
        basis[:, p - nb + j0 + np.arange(n), np.arange(n)] = 1.0
        _, J = _residuals_and_jacobian(model, jnp.zeros((S, q)), _Row(idx, jnp.asarray(Z), jnp.asarray(basis)), jnp.asarray(rows))
        cols.append(np.asarray(J)[:, :, :n])
    return np.concatenate(cols, axis=2) if cols else np.zeros((S, sum(e.size for e in model.experiments) + model.width, 0))


_magnitudes = eqx.filter_jit(lambda model, z, idx: model.magnitudes(z, idx))
_params_at = eqx.filter_jit(lambda model, z, idx: model.params_at(z, idx))  # eager: 40 ms per hypothesis


def _hypothesis(model, b, k, idx, n_data, params):
    z, R, J = b.z[k], b.residuals[k], b.jacobian[k]
    idx = np.asarray(idx)
    names = [model.faults[i] for i in idx if i < len(model.faults)]
    discrete = ~np.isnan(np.asarray(model.fixed)[idx.astype(int)])
    d = int(np.sum(~discrete[[i < len(model.faults) for i in idx]]))  # fitted magnitudes (a discrete fault is evaluated)
    chi2 = float(np.sum(R[:n_data] ** 2))
    prior = float(np.sum(R[n_data:] ** 2))
    finite = np.isfinite(chi2)
    outside = getattr(b, "outside", {}).get(k, {})
    ests = []
    if names and finite:
        JtJ = J.T @ J
        ok = bool(np.all(np.isfinite(JtJ)))  # not at a bounded fit put in place of one outside the physical range
        cov = (np.linalg.pinv(JtJ) if np.linalg.cond(JtJ) > 1e14 else np.linalg.inv(JtJ)) if ok else None
        mags = np.asarray(_magnitudes(model, jnp.asarray(z), jnp.asarray(idx)))
        for j, f in enumerate(idx):
            fault = get_fault(params, model.faults[f])
            lo, hi = float(model.lower[f]), float(model.upper[f])
            m = float(mags[f])
            se = float(model.scale[f]) * math.sqrt(max(cov[j, j], 0.0)) if ok else math.nan
            at = m <= lo + 1e-9 * (hi - lo) or m >= hi - 1e-9 * (hi - lo)
            if discrete[j]:  # evaluated at its end value: nothing estimated
                se, at = 0.0, False
            elif at:  # clipped: the data say only that the best magnitude lies beyond the search range
                se = math.nan
            out = outside.get(int(f))  # below the physical range (in the search extension)
            if out is None and at and (m > lo or lo >= fault.bounds[0]):  # at a physical end: the best lies there or beyond
                out = m
            ests.append(_estimate(fault.name, fault.unit, m, se, fault.bounds, at, out))
    p = _params_at(model, jnp.asarray(z), jnp.asarray(idx))
    nuis = {n: float(np.asarray(P.get(p, n))) for n in model.nuisance}
    total = chi2 + prior if finite else math.inf
    name = " + ".join(names) if names else "no fault"
    return Hypothesis(name, tuple(names), ests, nuis, chi2, prior, n_data, total + 2 * d, total + d * math.log(n_data), 0.0,
                      bool(b.done[k]) and b.messages[k] in CONVERGED, b.messages[k], p, fitted=d, residuals=np.asarray(R[:n_data]))


class _Searched(NamedTuple):
    """A batch's search result with, per row, the faults whose best magnitude fell below their
    physical range (fault index -> that magnitude): those rows hold the bounded fit instead."""

    z: np.ndarray
    residuals: np.ndarray
    jacobian: np.ndarray
    cost: np.ndarray
    done: np.ndarray
    messages: list
    iterations: int
    history: list
    outside: dict


def _bounded(model, b, best, aux, healthy_z, healthy_r, healthy_total):
    """The physically bounded fits of a batch ``b``. Rows whose best magnitude lies below a
    fault's physical range (in the search extension below 0) take the bounded fit, the nested
    'no fault' point (magnitudes 0, the healthy nuisance fit: the same residuals); rows whose
    search ended worse than 'no fault' (a stiff fault whose trial steps all failed, e.g. slide
    binding from its start) are replaced by that point too, with the Jacobian there (for the
    intervals), marked not converged. Evaluated in the batch's own shape (no new compilation)."""
    idx = np.asarray(aux.idx)
    d = idx.shape[1]
    mags = np.asarray(b.z)[:, :d] * np.asarray(model.scale)[idx]
    phys_lo = np.array([get_fault(model.params, f).bounds[0] for f in model.faults] + [0.0])[idx]
    z, res, jac, messages, done = np.array(b.z), np.array(b.residuals), np.array(b.jacobian), list(b.messages), np.array(b.done)
    outside = {}
    for k in best:
        low = mags[k] < phys_lo[k] - 1e-12 * np.asarray(model.scale)[idx[k]]
        if np.any(low):
            outside[k] = {int(f): float(m) for f, m, lowf in zip(idx[k], mags[k], low) if lowf}
            z[k] = np.concatenate([np.zeros(d), healthy_z])
            res[k], jac[k] = healthy_r, np.nan
            messages[k] = "best magnitude outside the physical range: ranked by the bounded fit (magnitude 0)"
    total = np.sum(res**2, axis=1)
    worse = [k for k in best if k not in outside and not total[k] <= healthy_total + _NO_WORSE_TOL]
    if worse:
        Z = np.array(z)
        Z[worse] = np.concatenate([np.zeros(d), healthy_z])
        rows = np.zeros(Z.shape[0], bool)
        rows[worse] = True
        R, J = (np.asarray(a) for a in _residuals_and_jacobian(model, jnp.asarray(Z), aux, jnp.asarray(rows)))
        for k in worse:
            if np.sum(R[k] ** 2) < total[k] or not np.isfinite(total[k]):
                z[k], res[k], jac[k], done[k] = Z[k], R[k], J[k], False
                messages[k] = "no better than 'no fault' from its starts: shown at magnitude 0"
    return _Searched(z, res, jac, 0.5 * np.sum(res**2, axis=1), done, messages, b.iterations, b.history, outside)


def _joint(model, b, best, aux, healthy=None) -> _Searched:
    """The batch ``b`` in the full coordinates ``z`` (fault, nuisance, calibrated baseline). With a
    calibrated baseline, each hypothesis (rows ``best``) takes one Gauss-Newton step of its joint
    problem from the search's solution, where the baseline was held at its values: the step
    minimising ``|r + J dz|`` over all coordinates, the calibrated ones with their unit Gaussian
    prior (:meth:`_Hypotheses.params_at`), gives the estimate, the residuals and the chi2 the
    hypothesis is ranked by (linearised: the baseline moves by about its standard errors), and
    the Jacobian ``J`` in all coordinates the interval (``(J^T J)^-1``): the baseline's own
    uncertainty carried into the fault's. The step is kept within :data:`_JOINT_RADIUS` (a
    hypothesis that needs the baseline moved further is far behind the best anyway). A step that
    would take a fault's magnitude out of its physical range is taken with the magnitudes held.
    Rows without a Jacobian (outside the physical range: the nested 'no fault' point) take 'no
    fault''s joint point, ``healthy`` (``(z without the fault coordinates, residuals)``;
    default: row ``best[0]`` of this batch)."""
    idx, q = np.asarray(aux.idx), aux.basis.shape[2]
    Z = _full(aux, b.z)
    if not model.calibrated:
        return b._replace(z=Z)
    d = idx.shape[1]
    rows = np.zeros(Z.shape[0], bool)
    rows[list(best)] = True
    rows &= np.all(np.isfinite(b.jacobian), axis=(1, 2)) & np.all(np.isfinite(b.residuals), axis=1)
    J = np.concatenate([np.asarray(b.jacobian), _calibrated_columns(model, Z, aux.idx, rows, q)], axis=2)
    res = np.array(b.residuals)
    lo = np.maximum(np.asarray(model.lower), [get_fault(model.params, f).bounds[0] for f in model.faults] + [0.0])[idx]
    hi = np.asarray(model.upper)[idx]
    scale = np.asarray(model.scale)[idx]

    def step(Jk, r):  # the Gauss-Newton step, inside the region where the linearisation holds
        return _trust_region_step((Jk.T @ Jk)[None], (Jk.T @ r)[None], np.array([_JOINT_RADIUS]))[0]

    for k in np.flatnonzero(rows):
        dz = step(J[k], res[k])
        m = scale[k] * (Z[k, :d] + dz[:d])
        if np.any((m < lo[k]) | (m > hi[k])):  # the magnitudes held, the rest stepped
            dz = np.concatenate([np.zeros(d), step(J[k][:, d:], res[k])])
        Z[k] += dz
        res[k] += J[k] @ dz
    J[~rows] = np.nan
    tail, r_h = healthy if healthy is not None else (Z[best[0], d:], res[best[0]])
    for k in b.outside:
        Z[k], res[k] = np.concatenate([np.zeros(d), tail]), r_h
    return b._replace(z=Z, residuals=res, jacobian=J, cost=0.5 * np.sum(res**2, axis=1))


def _fmea_rates(params, names, exposure_hours) -> dict:
    """Prior probability of each candidate fault over ``exposure_hours`` (FMEA rate, or
    :data:`DEFAULT_RATE_PER_FH`); checks that they leave room for 'no fault'."""
    rate = {}
    for f in names:
        r = fmea_prior(get_fault(params, f))
        rate[f] = (DEFAULT_RATE_PER_FH if r is None else r) * exposure_hours
    if sum(rate.values()) >= 1.0:
        raise ValueError(f"exposure_hours={exposure_hours:g} makes the fault probabilities sum to {sum(rate.values()):.3g} >= 1; "
                         "give fewer hours")
    return rate


def _priors(hyps, rate):
    """Prior of each hypothesis: uniform (``rate`` None), or the product of its faults' FMEA
    probabilities, 'no fault' taking the rest."""
    if rate is None:
        return np.full(len(hyps), 1.0 / len(hyps))
    return np.array([math.prod(rate[f] for f in h.faults) if h.faults else 1.0 - sum(rate.values()) for h in hyps])


def _noise_vector(e) -> np.ndarray:
    """The noise level of each residual of ``e`` (SI; ones where the experiment has no
    per-channel noise, its residuals then being compared as they are)."""
    if hasattr(e, "measured") and hasattr(e, "noise"):
        return np.concatenate([np.full(np.size(e.measured[k]), float(e.noise[k])) for k in e.measured])
    return np.ones(e.size)


def _same_test(e, h) -> bool:
    """Whether experiment ``e`` and the healthy record ``h`` are the same test (kind, outputs,
    sample points)."""
    if type(e) is not type(h) or e.size != h.size:
        return False
    if hasattr(e, "times"):
        return list(e.measured) == list(h.measured) and np.allclose(np.asarray(e.times), np.asarray(h.times))
    return True


def _discrepancy(experiments, baseline):
    """The discrepancy model's ``(offset, gain)`` per experiment, or ``None`` where it does not
    apply (the baseline fits to the noise, has no records, or is not the same test)."""
    if baseline is None or not baseline.misfits or baseline.residuals is None:
        return None
    if len(baseline.experiments) != len(experiments) or not all(map(_same_test, experiments, baseline.experiments)):
        return None
    out = []
    for e, h, r in zip(experiments, baseline.experiments, baseline.residuals):
        c = _noise_vector(h) / _noise_vector(e)
        out.append((c * np.asarray(r), 1.0 / np.sqrt(1.0 + c**2)))
    return out


def _ambiguity_group(hyps, logpost) -> list:
    """The best hypothesis and those explaining the data within a posterior factor of it."""
    order = np.argsort(-logpost, kind="stable")
    top = logpost[order[0]]
    if not hyps[order[0]].faults:
        return []
    return [hyps[k] for k in order if hyps[k].faults and hyps[k].explains and logpost[k] >= top - _GROUP_LOG_RATIO]


def diagnose(
    system,
    nominal_params,
    experiments: Sequence,
    *,
    faults: Sequence[str] | None = None,
    pairs: bool | Sequence[tuple] = False,
    nuisance: Nuisance | Mapping | None = None,
    criterion: str = "bic",
    priors: str | None = None,
    exposure_hours: float = 1000.0,
    starts: Sequence[float] = (0.1,),
    max_iterations: int = 40,
    baseline: Baseline | Sequence | None = None,
    calibrate: Sequence[str] | None = None,
    separate: bool = True,
    noise_known: bool = True,
    progress=None,
) -> Diagnosis:
    """Rank 'no fault' and the fault hypotheses by how well they explain ``experiments``.

    Args:
        system: the system the experiments simulate (checked against them).
        nominal_params: the valve's nominal (healthy) parameters (with a baseline: the start
            of its calibration).
        experiments: :mod:`identification.experiments` objects (time, frequency, static).
        faults: candidate faults (default: every registered fault of the parameters' family).
        pairs: also every pair of candidates (``True``), or the listed combinations (tuples of
            any size, e.g. three cut coils).
        nuisance: normal variation (:class:`Nuisance` or a mapping name -> (low, high) SI).
        criterion: ``"bic"`` or ``"aic"``.
        priors: ``None`` (uniform over hypotheses) or ``"fmea"`` (failure rates over
            ``exposure_hours``; the rest of the probability is 'no fault').
        starts: starting magnitudes of each fault as fractions of its search range (several:
            one row of the batch each, the best kept).
        max_iterations: Levenberg-Marquardt iterations.
        baseline: the healthy valve to diagnose relative to: a :class:`Baseline`, or healthy
            records of the same test (experiments), calibrated here (:func:`calibrate_baseline`
            with ``calibrate``: parameter names, default chosen by identifiability).
        noise_known: whether the experiments' noise levels are true ones; ``False`` (estimated
            from the data) scales the statistics by the best hypothesis' chi2/dof whatever it is.
        separate: when faults explain the data alike, name the test that separates them
            (:func:`identification.detectability.separating_test`, from the batch's own compiled
            program: no new compilation).
        progress: ``True`` prints what runs, and each iteration, to stderr (or a callable
            ``(iteration, cost, radius)`` for the iterations).
    """
    t0 = time.perf_counter()
    say = _say(progress)
    if criterion not in ("bic", "aic"):
        raise ValueError(f"criterion must be 'bic' or 'aic', got {criterion!r}")
    if not experiments:
        raise ValueError("no experiments to diagnose")
    for e in experiments:
        if getattr(e, "system", system) != system:
            raise ValueError(f"experiment {getattr(e, 'name', e)!r} simulates {type(e.system).__name__}, not the given system")
    names = [f.name for f in list_faults(nominal_params)] if faults is None else [get_fault(nominal_params, f).name for f in faults]
    if len(set(names)) != len(names):
        raise ValueError(f"faults named twice: {names}")
    if nuisance is not None and not isinstance(nuisance, Nuisance):
        nuisance = Nuisance(dict(nuisance))
    if priors not in (None, "fmea"):
        raise ValueError(f"priors must be None or 'fmea', got {priors!r}")
    if baseline is not None and not isinstance(baseline, Baseline):
        baseline = calibrate_baseline(system, nominal_params, baseline, calibrate=calibrate, faults=names, noise_known=noise_known,
                                      progress=progress)
    params = nominal_params if baseline is None else baseline.params
    rate = _fmea_rates(params, names, exposure_hours) if priors == "fmea" else None
    offsets = _discrepancy(experiments, baseline)
    model = _model(params, experiments, names, nuisance, baseline, offsets)
    z_nuis = _nuisance_start(model, params)
    n_data = int(sum(e.size for e in experiments))
    null = (len(names),)  # 'no fault': the null index, its magnitude held at 0
    # a fault stiff away from 0 is searched from its own one start (Fault.search_start; if its search
    # ends worse than 'no fault', it is reported at magnitude 0: _no_worse_than_healthy)
    first = [get_fault(params, f).search_start for f in names]
    groups = [[(null, (0.0,))] + [((k,), tuple(starts) if s is None else (s,)) for k, s in enumerate(first)]]
    if pairs:
        combos = list(itertools.combinations(range(len(names)), 2)) if pairs is True else \
            [tuple(names.index(get_fault(params, f).name) for f in c) for c in pairs]
        for size in sorted({len(c) for c in combos}):  # one batch per combination size
            groups.append([(tuple(c), tuple(starts)) for c in combos if len(c) == size])
    hyps, iters, healthy, healthy_joint = [], 0, None, None
    for specs in groups:
        d_fault = len(specs[0][0])
        say(f"diagnosis: {len(specs)} hypotheses of {d_fault} fault(s){' and no fault' if d_fault == 1 else ''}, {n_data} residuals "
            f"({time.perf_counter() - t0:.0f} s; the first evaluation compiles)")
        b, best, aux = _solve(model, specs, z_nuis, max_iterations=max_iterations, progress=_iterations(progress))
        iters += b.iterations
        if healthy is None:  # the first row of the first batch: 'no fault'
            r = b.residuals[best[0]]
            healthy = (b.z[best[0]][1:], r, float(np.sum(r**2)))
        rest = [k for h, k in enumerate(best) if specs[h][0] != null]
        b = _joint(model, _bounded(model, b, rest, aux, *healthy), best, aux, healthy_joint)
        if healthy_joint is None:
            healthy_joint = (b.z[best[0]][1:], b.residuals[best[0]])
        for h, k in enumerate(best):
            hyps.append(_hypothesis(model, b, k, specs[h][0], n_data, params))
    d = _rank(hyps, criterion, rate, n_data, baseline, offsets is not None, noise_known)
    d.priors, d.iterations = priors or "uniform", iters
    d.pieces = [(getattr(e, "name", type(e).__name__), e.size, None if offsets is None else offsets[j])
                for j, e in enumerate(experiments)]
    sensitivities = _healthy_sensitivities(params, names, nuisance, baseline, offsets, z_nuis, sum(len(s) for _, s in groups[0]))
    if d.misfit and len(d.best.faults) == 1:
        # under model error, faults that look alike to this test (their sensitivity directions nearly
        # parallel) are told apart only by second-order effects, which the model error corrupts
        from .detectability import detectability

        say("diagnosis: the model misfits; which faults look alike to this test")
        alike = {f for pair in detectability(params, experiments, faults=names, nuisance=nuisance,
                                             sensitivities=sensitivities).look_alike(_ALIKE)
                 for f in pair[:2] if d.best.faults[0] in pair[:2]}
        d.group += [h for h in d.hypotheses if len(h.faults) == 1 and h.faults[0] in alike and h.explains and h not in d.group]
    if separate and len(d.group) > 1:
        from .detectability import separating_test

        say(f"diagnosis: looking for a test that separates {', '.join(h.name for h in d.group)}")
        d.separating_test = separating_test(params, [h.name for h in d.group], experiments, nuisance=nuisance,
                                            sensitivities=sensitivities)
    d.seconds = time.perf_counter() - t0
    say(f"diagnosis: done in {d.seconds:.1f} s")
    return d


def _healthy_sensitivities(params, names, nuisance, baseline, offsets, z_nuis, n_rows):
    """``sensitivities(experiments, faults)`` for :mod:`identification.detectability`, from the
    single-fault batch's own compiled program (same shapes: no new compilation, where a
    Jacobian of its own compiled for 20-50 s): per fault its row just above magnitude 0 (inside
    the clip of a range that starts at 0), the 'no fault' row for the nuisance and baseline
    coordinates (unit Gaussian priors, as in the diagnosis), padded to the batch's ``n_rows``
    rows. Columns ``d r / d m_k`` (a discrete fault's: 0, it has no small magnitude), then the
    nuisance coordinates; data rows only."""
    null = len(names)

    def sensitivities(experiments, faults):
        model = _model(params, experiments, names, nuisance, baseline, offsets)  # test variants: new leaves, same structure
        lo, hi, scale = (np.asarray(a) for a in (model.lower, model.upper, model.scale))
        ks = [names.index(f) for f in faults]
        zf = [1e-9 * (hi[k] - lo[k]) / scale[k] for k in ks]
        pad = n_rows - len(ks) - 1
        U = np.column_stack([np.array(zf + [0.0] * (pad + 1)), np.tile(z_nuis, (n_rows, 1))])
        aux = _batch_rows([[k] for k in ks] + [[null]] * (pad + 1), 1 + model.width, range(U.shape[1]))
        rows = np.arange(n_rows) <= len(ks)
        _, J = _residuals_and_jacobian(model, jnp.asarray(U), aux, jnp.asarray(rows))
        healthy = np.arange(n_rows) == len(ks)
        Jb = _calibrated_columns(model, _full(aux, U), aux.idx, healthy, U.shape[1])
        n_data = int(sum(e.size for e in experiments))
        J, Jb = np.asarray(J)[:, :n_data], Jb[:, :n_data]
        return np.column_stack([J[:len(ks), :, 0].T / scale[ks], J[len(ks), :, 1:], Jb[len(ks)]])

    return sensitivities


def _rank(hyps, criterion, rate, n_data, baseline, relative, noise_known) -> Diagnosis:
    """Model-error floor, scaled criteria, posterior and ranking of the hypotheses."""
    explains = [h for h in hyps if h.explains and np.isfinite(h.chi2)]
    raw_best = min(explains, key=lambda h: h.chi2 + h.prior_chi2 + h.fitted * math.log(n_data))
    dof = max(n_data - raw_best.fitted, 1)
    ratio = raw_best.chi2 / dof
    s2 = ratio if misfits(raw_best.chi2, dof) or not noise_known else 1.0
    how = "scaled covariance: standard errors x sqrt(chi2/dof) = {f:.3g}, {c} from chi2 / {s:.3g}"
    if not noise_known:
        how = "noise estimated from the data: " + how
    model_error = "none: the model explains the data to the noise level"
    # a baseline the calibrated model misfits: its chi2/dof is a floor under s2 even where its residual is
    # removed (the discrepancy model), as the model error need not carry over to the faulted record unchanged
    floor = baseline.chi2_dof if baseline is not None and baseline.misfits else None
    if floor is not None and floor > s2:
        s2 = floor
        how = "scaled covariance by the baseline's floor: standard errors x sqrt(its chi2/dof) = {f:.3g}, {c} from chi2 / {s:.3g}"
    misfit = misfits(raw_best.chi2, dof) or floor is not None
    if s2 != 1.0:
        model_error = how.format(f=math.sqrt(s2), c=criterion.upper(), s=s2)
    if relative:
        model_error = "discrepancy model: residuals relative to the healthy record's (its model error removed)" + \
            (f"; then {model_error}" if s2 != 1.0 else "")
    for h in hyps:
        total = h.chi2 / s2 + h.prior_chi2
        d = h.fitted
        h.aic, h.bic = total + 2 * d, total + d * math.log(n_data)
        h.estimates = [e.scaled(math.sqrt(s2)) for e in h.estimates]
    score = np.array([getattr(h, criterion) for h in hyps])
    pr = _priors(hyps, rate)
    with np.errstate(divide="ignore", invalid="ignore"):
        logpost = np.log(pr) - 0.5 * (score - np.nanmin(score))
    logpost = np.where(np.isfinite(logpost), logpost, -np.inf)
    post = np.exp(logpost - np.max(logpost))
    post /= post.sum()
    for h, q in zip(hyps, post):
        h.posterior = float(q)
    group = _ambiguity_group(hyps, logpost)
    order = np.argsort(-logpost, kind="stable")
    return Diagnosis([hyps[k] for k in order], criterion, "uniform", 0.0, 0, ratio, dof, s2, model_error, baseline, group, None, misfit)


def _say(progress):
    """Stage messages to stderr when ``progress`` is ``True``."""
    return (lambda text: print(text, file=sys.stderr, flush=True)) if progress is True else (lambda text: None)


def _iterations(progress):
    if progress is True:
        return lambda k, c, r: print(f"  iteration {k:3d}  lowest cost {c:.8g}  trust radius {r:.2g}", file=sys.stderr, flush=True)
    return progress if callable(progress) else None


def estimate_fault(system, nominal_params, experiments: Sequence, fault: str, *, nuisance=None, starts=(0.1, 0.5),
                   max_iterations: int = 40) -> Hypothesis:
    """The magnitude of one fault with its 95 % interval (``.estimates[0]``), the residual
    (``.chi2``, data part) and the fit diagnostics (``.converged``, ``.message``), with the
    nuisance parameters (if any) fitted alongside."""
    d = diagnose(system, nominal_params, experiments, faults=[fault], nuisance=nuisance, starts=starts, max_iterations=max_iterations)
    return d.get(get_fault(nominal_params, fault).name)


def calibration_candidates(params, faults) -> list[str]:
    """Parameters a healthy record may calibrate by default: those the candidate faults act on
    (the as-built values the faults are relative to)."""
    out = []
    for f in faults:
        for n in get_fault(params, f).parameters:
            if n not in out:
                out.append(n)
    return out


def choose_calibration(params, experiments, candidates, *, max_parameters: int = 5, rel_se: float = 0.02,
                       independent: float = 0.1) -> list[str]:
    """Among ``candidates``, the parameters the healthy ``experiments`` determine, by pivoted QR
    of ``d r / d ln theta`` at ``params``: greedily the column with the largest part not
    explained by those already chosen, while that part gives a relative standard error below
    ``rel_se`` (``1 / |P j| < rel_se``) and is at least ``independent`` of the column's norm
    (not a near-copy of a chosen one), at most ``max_parameters``."""
    from .detectability import log_sensitivities

    J = log_sensitivities(params, experiments, candidates)
    chosen, rest = [], list(range(len(candidates)))
    A = np.zeros((J.shape[0], 0))
    while rest and len(chosen) < max_parameters:
        Q = np.linalg.qr(A)[0] if A.shape[1] else np.zeros((J.shape[0], 0))
        part = np.array([np.linalg.norm(J[:, k] - Q @ (Q.T @ J[:, k])) for k in rest])
        norm = np.array([np.linalg.norm(J[:, k]) for k in rest])
        part = np.where(np.isfinite(part) & (part >= independent * norm), part, 0.0)
        j = int(np.argmax(part))
        if part[j] * rel_se < 1.0:
            break
        chosen.append(rest.pop(j))
        A = J[:, chosen]
    return [candidates[k] for k in chosen]


def calibrate_baseline(system, params, experiments: Sequence, *, calibrate: Sequence[str] | None = None, faults=None,
                       max_iterations: int = 30, noise_known: bool = True, progress=None) -> Baseline:
    """Calibrate the as-built healthy valve on healthy records ``experiments`` (the same test as
    the record to diagnose): fit the parameters ``calibrate`` (default: chosen by
    identifiability among those the candidate ``faults`` act on, :func:`choose_calibration`)
    from ``params``; the result's residual level is the model-error floor."""
    from .fit import fit

    experiments = tuple(experiments)
    if not experiments:
        raise ValueError("baseline: no healthy records")
    say = _say(progress)
    names = [f.name for f in list_faults(params)] if faults is None else list(faults)
    if calibrate is None:
        say("baseline: choosing the parameters to calibrate by identifiability")
        free = choose_calibration(params, experiments, calibration_candidates(params, names))
        how = f"chosen by identifiability among {len(calibration_candidates(params, names))} parameters the faults act on"
    else:
        free = list(calibrate)
        for n in free:
            P.info(params, n)  # a clear error for an unknown name
        how = "given"
    sources = ", ".join(getattr(e, "name", type(e).__name__) for e in experiments)
    if not free:
        r = [np.asarray(eqx.filter_jit(lambda e, q: e.residuals(q))(e, params)) for e in experiments]
        chi2 = float(sum(np.sum(x**2) for x in r))
        return Baseline(params, (), np.zeros(0), np.zeros((0, 0)), chi2, int(sum(e.size for e in experiments)), r, experiments,
                        sources, how + ": none determined")
    say(f"baseline: calibrating {', '.join(free)} on {sources}")
    res = fit(params, experiments, free, max_iterations=max_iterations, noise_known=noise_known, progress=progress is True)
    r = [np.asarray(res.residuals[getattr(e, "name", type(e).__name__)]) for e in experiments]
    return Baseline(res.params, tuple(free), np.asarray(res.estimates), np.asarray(res.covariance), float(res.chi2), int(res.dof),
                    r, experiments, sources, how)


def baseline_from_fit(params_file, report=None) -> Baseline:
    """A baseline from a fitted parameter file (``jaxsv fit``'s ``fitted.toml``) and its report
    (``report.json``, default beside it): the fitted values with their covariance (standard
    errors and correlations) and the fit's chi2/dof as the model-error floor."""
    from pathlib import Path

    from jaxsv import load_params

    params_file = Path(params_file)
    report = Path(report) if report is not None else params_file.with_name("report.json")
    if not report.is_file():
        raise FileNotFoundError(f"baseline {params_file}: no fit report {report} beside it (give it; it holds the fitted "
                                "values' uncertainty)")
    d = json.loads(report.read_text())
    try:
        par = d["parameters"]
        names = tuple(par)
        values = np.array([float(par[n]["estimate"]) for n in names])
        se = np.array([float(par[n]["std_error"]) for n in names])
        corr = np.array(d["correlation"], dtype=float).reshape(len(names), len(names))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{report}: not a jaxsv fit report (missing {e})") from None
    cov = np.nan_to_num(corr) * np.outer(se, se)
    return Baseline(load_params(params_file), names, values, cov, float(d["chi2"]), int(d["dof"]), None, None, str(params_file),
                    f"fitted, uncertainty from {report.name}")
