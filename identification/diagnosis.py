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
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from jaxsv import parameters as P
from jaxsv.faults import fmea_prior, get_fault, list_faults

from .experiments import with_adjoint
from .fit import CONVERGED, FitError, Minimised, _residuals_and_jacobian, minimise

__all__ = ["Nuisance", "FaultEstimate", "Hypothesis", "Diagnosis", "diagnose", "estimate_fault", "DEFAULT_RATE_PER_FH"]

DEFAULT_RATE_PER_FH = 1e-7
"""Prior rate per flight hour of a fault without FMEA data (``priors="fmea"``)."""

_EXTEND = 0.1  # one-sided faults may go this fraction of their range below 0

SEPARATE = {"slide_binding": 0.001}
"""Faults solved in a batch of their own, from this small fraction of their range instead of
the usual starts: Coulomb friction smoothed over ``spool.v_friction`` is stiff (moog31, 4 mA
step, 20 ms: 0.01 s healthy, 0.04 s at 0.1 N, 0.23 s at 1 N, 1.2 s at 5 N, the explicit solver
fails at 20 N; Kvaerno5 is slower still), so every trial step far from 0 is slow or fails
(from 0.1 N it finds 0.5 N and 2 N with the truth inside its interval). If its search ends
worse than 'no fault', it is reported at magnitude 0 (:func:`_no_worse_than_healthy`)."""

_FTOL = 1e-8
"""Relative cost change that ends a hypothesis' search (scipy least_squares' default; the fit's
1e-10 buys digits far below the statistics: at chi2 ~ 400 a change of 4e-6, against the
BIC differences of order 1 that rank hypotheses)."""

_NO_WORSE_TOL = 0.01  # chi2 units: a fault hypothesis may end this much above 'no fault' before it falls back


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


class _Hypotheses(eqx.Module):
    """Residuals of hypothesis ``idx`` (indices of its faults; empty for 'no fault') at ``z`` =
    [fault coordinates..., nuisance coordinates...]: data residuals, then the nuisance prior."""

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
    fixed: jnp.ndarray  # per candidate: the end value of a discrete fault, nan for a fitted one

    def magnitudes(self, z, idx):
        """All candidate faults' magnitudes (zeros but the hypothesis' own; a discrete fault at
        its end value, its coordinate unused)."""
        m = jnp.clip(self.scale[idx] * z[:idx.shape[0]], self.lower[idx], self.upper[idx])
        m = jnp.where(jnp.isnan(self.fixed[idx]), m, self.fixed[idx])
        return jnp.zeros(len(self.faults)).at[idx].set(m)

    def params_at(self, z, idx):
        p = self.params
        mags = self.magnitudes(z, idx)
        for k, name in enumerate(self.faults):
            p = get_fault(p, name).apply(p, mags[k])
        d = idx.shape[0]
        for j, name in enumerate(self.nuisance):
            # centre + sigma z near the envelope, saturating smoothly (tanh) at the search limits:
            # a hard clip would leave the step a zero gradient to come back along
            lo, hi = self.nuisance_lower[j], self.nuisance_upper[j]
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            p = P.replace(p, name, mid + half * jnp.tanh((self.centre[j] + self.sigma[j] * z[d + j] - mid) / half))
        return p

    def __call__(self, z, idx):
        p = self.params_at(z, idx)
        r = jnp.concatenate([e.residuals(p) for e in self.experiments])
        return jnp.concatenate([r, z[idx.shape[0]:]])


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

    @property
    def significance(self) -> float:
        """``|m| / se``: how many standard errors the estimate lies from healthy."""
        return abs(self.magnitude) / self.std_error if self.std_error > 0 else math.inf  # nan at a bound

    def text(self) -> str:
        u = "" if self.unit == "1" else f" {self.unit}"
        if self.at_bound:
            return f"{self.fault} = {self.magnitude:.4g}{u} (at the end of its search range)"
        if self.std_error == 0.0:
            return f"{self.fault} = {self.magnitude:.4g}{u} (a discrete failure, evaluated at its end value)"
        return f"{self.fault} = {self.magnitude:.4g}{u} +- {self.std_error:.2g} (95 % [{self.ci95[0]:.4g}, {self.ci95[1]:.4g}])"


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

    def to_dict(self) -> dict:
        return {"name": self.name, "faults": list(self.faults), "posterior": self.posterior, "bic": self.bic, "aic": self.aic,
                "chi2": self.chi2, "prior_chi2": self.prior_chi2, "n": self.n, "converged": self.converged, "message": self.message,
                "estimates": [{"fault": e.fault, "unit": e.unit, "magnitude": e.magnitude,
                               "std_error": None if math.isnan(e.std_error) else e.std_error,
                               "ci95": list(e.ci95), "at_bound": e.at_bound} for e in self.estimates],
                "nuisance": self.nuisance}


@dataclasses.dataclass
class Diagnosis:
    """Ranked hypotheses (best first) and the conclusion."""

    hypotheses: list
    criterion: str
    priors: str
    seconds: float
    iterations: int

    @property
    def best(self) -> Hypothesis:
        return self.hypotheses[0]

    @property
    def fault_found(self) -> bool:
        return bool(self.best.faults)

    def get(self, name: str) -> Hypothesis:
        for h in self.hypotheses:
            if h.name == name:
                return h
        raise KeyError(f"no hypothesis {name!r}; hypotheses are {[h.name for h in self.hypotheses]}")

    def conclusion(self) -> str:
        b = self.best
        if not b.faults:
            return "no fault: the data are explained by normal variation and sensor noise"
        return "fault: " + "; ".join(e.text() for e in b.estimates)

    def report(self, top: int = 8) -> str:
        lines = [self.conclusion(), "",
                 f"{'rank':>4s} {'hypothesis':40s} {'posterior':>9s} {self.criterion.upper():>10s} {'chi2':>10s}  estimate"]
        for k, h in enumerate(self.hypotheses[:top]):
            est = "; ".join(e.text() for e in h.estimates) or "-"
            flag = "" if h.converged else f"  [{h.message}]"
            lines.append(f"{k + 1:4d} {h.name:40s} {h.posterior:9.3g} {getattr(h, self.criterion):10.2f} {h.chi2:10.2f}  {est}{flag}")
        if len(self.hypotheses) > top:
            lines.append(f"     ... {len(self.hypotheses) - top} more")
        lines.append(f"({len(self.hypotheses)} hypotheses, priors {self.priors}, {self.iterations} iterations, {self.seconds:.1f} s)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"conclusion": self.conclusion(), "fault_found": self.fault_found, "criterion": self.criterion, "priors": self.priors,
                "seconds": self.seconds, "iterations": self.iterations, "hypotheses": [h.to_dict() for h in self.hypotheses]}

    def save_json(self, path, *, overwrite: bool = False):
        from jaxsv.io import check_writable

        p = check_writable(path, overwrite)
        p.write_text(json.dumps(self.to_dict(), indent=2))
        return p


def _search_range(params, fault) -> tuple[float, float]:
    """The fault's range, extended below 0 by ``_EXTEND`` of its width where its parameters
    stay inside their physical ranges there."""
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
        v = float(np.asarray(P.get(q, n)))
        if not plo <= v <= phi:
            return lo, hi
    return m, hi


def _model(params, experiments, faults, nuisance):
    """The hypotheses' shared model. Its simulations are differentiated by the tangent-linear
    model (``adjoint="tangent"``), whatever the experiments' own adjoint: the candidates include
    stiff Coulomb friction (slide binding), whose forward-mode derivative by the explicit solver
    grows without bound (:mod:`jaxsv.variational`), and each hypothesis has one direction per
    magnitude, where the tangent-linear model costs what forward mode does."""
    experiments = [with_adjoint(e, "tangent") for e in experiments]
    nuisance = nuisance or Nuisance({})
    names, centre, sigma = nuisance.arrays(params)
    nlo, nhi = nuisance.limits(params)
    rng = np.array([_search_range(params, get_fault(params, f)) for f in faults]).reshape(-1, 2)
    scale = np.array([get_fault(params, f).bounds[1] - get_fault(params, f).bounds[0] for f in faults])
    fixed = np.array([get_fault(params, f).bounds[1] if get_fault(params, f).discrete else np.nan for f in faults])
    return _Hypotheses(params, tuple(experiments), tuple(faults), names, jnp.asarray(rng[:, 0]), jnp.asarray(rng[:, 1]),
                       jnp.asarray(scale), jnp.asarray(centre), jnp.asarray(sigma), jnp.asarray(nlo), jnp.asarray(nhi),
                       jnp.asarray(fixed, dtype=jnp.float64))


def _nuisance_start(model, params):
    """Nuisance coordinates of the nominal parameters (the start of every hypothesis)."""
    return np.array([(float(np.asarray(P.get(params, n))) - float(c)) / float(s)
                     for n, c, s in zip(model.nuisance, np.asarray(model.centre), np.asarray(model.sigma))])


def _solve(model, idx, starts, z_nuis, *, max_iterations, progress):
    """All hypotheses with ``d`` faults (rows of ``idx``), from each start fraction: the batch
    result, per hypothesis the row of its best start, and the batch's fault indices per row."""
    H, d = idx.shape
    rows, zs = [], []
    scale = np.asarray(model.scale)
    lower, upper = np.asarray(model.lower), np.asarray(model.upper)
    for h in range(H):
        for s in starts if d else (None,):
            zf = [] if s is None else [(lower[k] + s * (upper[k] - lower[k])) / scale[k] if upper[k] > 0 else 0.0
                                       for k in idx[h]]
            rows.append(h)
            zs.append(np.concatenate([zf, z_nuis]))
    Z = jnp.asarray(np.array(zs).reshape(len(zs), d + len(z_nuis)))
    aux = jnp.asarray(idx[np.array(rows)].reshape(len(rows), d), dtype=jnp.int32)
    R, J = (np.asarray(a) for a in _residuals_and_jacobian(model, Z, aux))
    if d == 0 and not np.all(np.isfinite(R)):
        raise FitError("the residuals of the healthy valve cannot be evaluated at the nominal parameters; check the data's "
                       "units, the inputs and the nominal parameter set")
    if Z.shape[1] == 0:  # 'no fault' without nuisance: nothing to fit
        b = Minimised(np.asarray(Z), R, J, 0.5 * np.sum(R**2, axis=1), np.ones(1, bool), [CONVERGED[0]], 0, [])
    else:
        # a trust region, at first the whole search range: the coordinates are magnitudes in units of their range
        b = minimise(model, Z, R, J, aux=aux, method="tr", radius=1.0, max_iterations=max_iterations, ftol=_FTOL,
                     progress=progress)
    best = {}
    for k, h in enumerate(rows):
        if h not in best or b.cost[k] < b.cost[best[h]]:
            best[h] = k
    return b, [best[h] for h in range(H)], aux


_magnitudes = eqx.filter_jit(lambda model, z, idx: model.magnitudes(z, idx))
_params_at = eqx.filter_jit(lambda model, z, idx: model.params_at(z, idx))  # eager: 40 ms per hypothesis


def _hypothesis(model, b, k, idx, n_data, params, names):
    z, R, J = b.z[k], b.residuals[k], b.jacobian[k]
    discrete = ~np.isnan(np.asarray(model.fixed)[np.asarray(idx, int)])
    d = int(np.sum(~discrete))  # fitted magnitudes (a discrete fault is evaluated, not fitted)
    chi2 = float(np.sum(R[:n_data] ** 2))
    prior = float(np.sum(R[n_data:] ** 2))
    finite = np.isfinite(chi2)
    ests = []
    if len(idx) and finite:
        JtJ = J.T @ J
        cov = np.linalg.pinv(JtJ) if not np.all(np.isfinite(JtJ)) or np.linalg.cond(JtJ) > 1e14 else np.linalg.inv(JtJ)
        mags = np.asarray(_magnitudes(model, jnp.asarray(z), jnp.asarray(idx)))
        for j, f in enumerate(idx):
            fault = get_fault(params, model.faults[f])
            lo, hi = float(model.lower[f]), float(model.upper[f])
            m = float(mags[f])
            se = float(model.scale[f]) * math.sqrt(max(cov[j, j], 0.0))
            at = m <= lo + 1e-9 * (hi - lo) or m >= hi - 1e-9 * (hi - lo)
            if discrete[j]:  # evaluated at its end value: nothing estimated
                se, at = 0.0, False
            elif at:  # clipped: the data say only that the best magnitude lies beyond the search range
                se = math.nan
            ci = (lo, hi) if at else (max(m - 1.96 * se, lo), min(m + 1.96 * se, hi))
            ests.append(FaultEstimate(fault.name, fault.unit, m, se, ci, fault.bounds, bool(at)))
    p = _params_at(model, jnp.asarray(z), jnp.asarray(idx))
    nuis = {n: float(np.asarray(P.get(p, n))) for n in model.nuisance}
    total = chi2 + prior if finite else math.inf
    name = " + ".join(names) if names else "no fault"
    return Hypothesis(name, tuple(names), ests, nuis, chi2, prior, n_data, total + 2 * d, total + d * math.log(n_data), 0.0,
                      bool(b.done[k]) and b.messages[k] in CONVERGED, b.messages[k], p)


def _no_worse_than_healthy(model, b, best, aux, healthy_z, healthy_total):
    """Every fault hypothesis contains 'no fault' (all its magnitudes 0): rows of the batch
    ``b`` whose search ended worse than that (a stiff fault whose trial steps all failed, e.g.
    slide binding from its start) are replaced by the nested healthy point, magnitudes 0 with
    the healthy nuisance fit, with the Jacobian there (for the intervals) and marked not
    converged. Evaluated in the batch's own shape, those rows only (no new compilation)."""
    total = np.sum(b.residuals**2, axis=1)
    worse = [k for k in best if not total[k] <= healthy_total + _NO_WORSE_TOL]
    if not worse:
        return b
    Z = np.array(b.z)
    Z[worse] = np.concatenate([np.zeros(aux.shape[1]), healthy_z])
    rows = np.zeros(Z.shape[0], bool)
    rows[worse] = True
    R, J = (np.asarray(a) for a in _residuals_and_jacobian(model, jnp.asarray(Z), aux, jnp.asarray(rows)))
    better = [k for k in worse if np.sum(R[k] ** 2) < total[k] or not np.isfinite(total[k])]
    z, res, jac, messages, done = np.array(b.z), np.array(b.residuals), np.array(b.jacobian), list(b.messages), np.array(b.done)
    for k in better:
        z[k], res[k], jac[k], done[k] = Z[k], R[k], J[k], False
        messages[k] = "no better than 'no fault' from its starts: shown at magnitude 0"
    return Minimised(z, res, jac, 0.5 * np.sum(res**2, axis=1), done, messages, b.iterations, b.history)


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
    progress=None,
) -> Diagnosis:
    """Rank 'no fault' and the fault hypotheses by how well they explain ``experiments``.

    Args:
        system: the system the experiments simulate (checked against them).
        nominal_params: the valve's nominal (healthy) parameters.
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
    """
    t0 = time.perf_counter()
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
    rate = _fmea_rates(nominal_params, names, exposure_hours) if priors == "fmea" else None
    model = _model(nominal_params, experiments, names, nuisance)
    z_nuis = _nuisance_start(model, nominal_params)
    n_data = int(sum(e.size for e in experiments))
    plain = [k for k, f in enumerate(names) if f not in SEPARATE]
    groups = [(np.zeros((1, 0), int), starts)]
    groups += [(np.array(plain, int).reshape(-1, 1), starts)] if plain else []
    groups += [(np.array([[k]]), (SEPARATE[f],)) for k, f in enumerate(names) if f in SEPARATE]
    if pairs:
        combos = list(itertools.combinations(range(len(names)), 2)) if pairs is True else \
            [tuple(names.index(get_fault(nominal_params, f).name) for f in c) for c in pairs]
        for size in sorted({len(c) for c in combos}):
            groups.append((np.array([c for c in combos if len(c) == size], int).reshape(-1, size), starts))
    hyps, iters, healthy = [], 0, None
    for idx, group_starts in groups:
        b, best, aux = _solve(model, idx, tuple(group_starts), z_nuis, max_iterations=max_iterations, progress=progress)
        iters += b.iterations
        if healthy is None:  # the first group: 'no fault'
            healthy = (b.z[best[0]], float(np.sum(b.residuals[best[0]] ** 2)))
        else:
            b = _no_worse_than_healthy(model, b, best, aux, *healthy)
        for h, k in enumerate(best):
            hyps.append(_hypothesis(model, b, k, idx[h], n_data, nominal_params, [names[i] for i in idx[h]]))
    score = np.array([getattr(h, criterion) for h in hyps])
    pr = _priors(hyps, rate)
    with np.errstate(divide="ignore"):
        logpost = np.log(pr) - 0.5 * (score - np.nanmin(score))
    logpost = np.where(np.isfinite(logpost), logpost, -np.inf)
    post = np.exp(logpost - np.max(logpost))
    post /= post.sum()
    for h, q in zip(hyps, post):
        h.posterior = float(q)
    order = np.argsort(-logpost, kind="stable")
    return Diagnosis([hyps[k] for k in order], criterion, priors or "uniform", time.perf_counter() - t0, iters)


def estimate_fault(system, nominal_params, experiments: Sequence, fault: str, *, nuisance=None, starts=(0.1, 0.5),
                   max_iterations: int = 40) -> Hypothesis:
    """The magnitude of one fault with its 95 % interval (``.estimates[0]``), the residual
    (``.chi2``, data part) and the fit diagnostics (``.converged``, ``.message``), with the
    nuisance parameters (if any) fitted alongside."""
    d = diagnose(system, nominal_params, experiments, faults=[fault], nuisance=nuisance, starts=starts, max_iterations=max_iterations)
    return d.get(get_fault(nominal_params, fault).name)
