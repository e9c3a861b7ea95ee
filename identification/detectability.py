"""What a test can see: the smallest detectable magnitude of each fault, which faults look alike,
how that changes over the operating envelope, and which candidate test best determines a fault.

All from the Fisher information of the noise-scaled residuals at the healthy valve (no data
needed, only the experiments' inputs, sample points and noise levels): with ``j_k = d r / d m_k``
the sensitivity of the residuals to fault ``k`` at magnitude 0 and ``N`` the sensitivities to the
nuisance parameters of normal variation (each with its Gaussian prior, as in
:mod:`identification.diagnosis`), the part of ``j_k`` that normal variation cannot mimic is its
projection ``P j_k`` off the columns of ``N``; then

* the standard error of a small magnitude is ``se_k = 1 / |P j_k|`` (the Cramer-Rao bound);
* the diagnosis (BIC) prefers the fault to 'no fault' when ``(m / se_k)^2 > ln n``, so the
  smallest magnitude detected with probability ``power`` is
  ``m_det = se_k (sqrt(ln n) + z_power)`` (``z_0.9 = 1.28``); a fault whose ``m_det`` exceeds its
  range is *undetectable* by this test;
* two faults are hard to tell apart when their projected sensitivity directions are nearly
  parallel: ``isolability[i, j] = 1 - |cos(P j_i, P j_j)|`` (0: they look alike).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxsv import parameters as P
from jaxsv.faults import get_fault, list_faults

from .diagnosis import Nuisance
from .experiments import residuals_of, shared_models

__all__ = ["Detectability", "detectability", "DetectabilityMap", "detectability_map", "TestDesign", "design_test",
           "TestSeparation", "separating_test", "command_variants", "log_sensitivities"]

Z_POWER = {0.5: 0.0, 0.8: 0.8416, 0.9: 1.2816, 0.95: 1.6449, 0.99: 2.3263}


class _Sensitivity(eqx.Module):
    """Residuals as a function of [fault magnitudes..., nuisance coordinates...] at ``params``."""

    experiments: tuple
    faults: tuple = eqx.field(static=True)
    nuisance: tuple = eqx.field(static=True)
    sigma: jnp.ndarray
    shared: tuple = eqx.field(static=True, default=None)  # experiments sharing one model evaluation (shared_models)

    def __call__(self, params, v):
        p = params
        for k, name in enumerate(self.faults):
            p = get_fault(p, name).apply(p, v[k])
        K = len(self.faults)
        for j, name in enumerate(self.nuisance):
            p = P.replace(p, name, P.get(p, name) + self.sigma[j] * v[K + j])
        return residuals_of(self.experiments, p, self.shared)


@eqx.filter_jit
def _jacobian(model, params):
    v0 = jnp.zeros(len(model.faults) + len(model.nuisance))
    return jax.jacfwd(lambda v: model(params, v))(v0)


@eqx.filter_jit
def _jacobians(model, batch):
    return jax.vmap(lambda p: _jacobian(model, p))(batch)


def _analyse(J, n_faults, n):
    """Projected sensitivities -> standard errors and the isolability matrix (NumPy)."""
    Jf, Jn = J[:, :n_faults], J[:, n_faults:]
    if Jn.shape[1]:
        A = np.vstack([Jn, np.eye(Jn.shape[1])])  # nuisance columns with their prior rows
        B = np.vstack([Jf, np.zeros((Jn.shape[1], n_faults))])
        coef, *_ = np.linalg.lstsq(A, B, rcond=None)
        Pf = B - A @ coef
    else:
        Pf = Jf
    norm = np.linalg.norm(Pf, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        se = np.where(norm > 0, 1.0 / norm, np.inf)
        cos = (Pf.T @ Pf) / np.outer(norm, norm)
    iso = np.where(np.isfinite(cos), 1.0 - np.abs(cos), 0.0)
    return se, iso


class Detectability(NamedTuple):
    """Per fault (in the order of ``faults``): Cramer-Rao standard error at the healthy valve,
    the smallest detectable magnitude, whether that lies inside the fault's range; and the
    isolability matrix (0: two faults look alike to this test)."""

    faults: tuple
    units: tuple
    std_error: np.ndarray
    detectable_magnitude: np.ndarray
    detectable: np.ndarray
    isolability: np.ndarray
    power: float
    n: int

    def look_alike(self, threshold: float = 0.02) -> list[tuple[str, str, float]]:
        """Pairs of faults this test can hardly tell apart (isolability below ``threshold``)."""
        out = []
        for i in range(len(self.faults)):
            for j in range(i):
                if self.detectable[i] and self.detectable[j] and self.isolability[i, j] < threshold:
                    out.append((self.faults[i], self.faults[j], float(self.isolability[i, j])))
        return out

    def text(self) -> str:
        lines = [f"{'fault':28s} {'std error at 0':>15s} {'detectable from':>16s}  (power {self.power:g}, n = {self.n})"]
        for k, f in enumerate(self.faults):
            u = "" if self.units[k] == "1" else f" {self.units[k]}"
            det = f"{self.detectable_magnitude[k]:.3g}{u}" if self.detectable[k] else "undetectable"
            lines.append(f"{f:28s} {self.std_error[k]:15.3g} {det:>16s}")
        alike = self.look_alike()
        if alike:
            lines.append("look alike to this test: " + "; ".join(f"{a} ~ {b} ({x:.3f})" for a, b, x in alike))
        return "\n".join(lines)


def _setup(params, experiments, faults, nuisance):
    names = tuple(f.name for f in list_faults(params)) if faults is None else tuple(get_fault(params, f).name for f in faults)
    if nuisance is not None and not isinstance(nuisance, Nuisance):
        nuisance = Nuisance(dict(nuisance))
    nn, _, sigma = (nuisance or Nuisance({})).arrays(params)
    model = _Sensitivity(tuple(experiments), names, nn, jnp.asarray(sigma), shared_models(experiments))
    n = int(sum(e.size for e in experiments))
    return names, model, n


def _finish(names, params, se, iso, n, power) -> Detectability:
    if power not in Z_POWER:
        raise ValueError(f"power must be one of {sorted(Z_POWER)}, got {power}")
    m_det = se * (math.sqrt(math.log(n)) + Z_POWER[power])
    hi = np.array([max(abs(b) for b in get_fault(params, f).bounds) for f in names])
    units = tuple(get_fault(params, f).unit for f in names)
    return Detectability(names, units, se, m_det, np.isfinite(m_det) & (m_det <= hi), iso, power, n)


def _sensitivity_matrix(params, experiments, names, model, sensitivities) -> np.ndarray:
    """``d r / d [magnitudes of names..., nuisance coordinates...]`` at the healthy ``params``:
    from ``sensitivities(experiments, names)`` where the caller has them (e.g. a diagnosis' own
    compiled program, whose nuisance coordinates have unit Gaussian priors too), else
    compiled here."""
    return np.asarray(_jacobian(model, params) if sensitivities is None else sensitivities(experiments, names))


def detectability(params, experiments: Sequence, *, faults: Sequence[str] | None = None, nuisance=None,
                  power: float = 0.9, sensitivities=None) -> Detectability:
    """Smallest detectable magnitudes and isolability of ``faults`` for the test
    ``experiments`` (their sample points and noise levels) at the healthy ``params``.
    ``sensitivities``: see :func:`separating_test`."""
    names, model, n = _setup(params, experiments, faults, nuisance)
    J = _sensitivity_matrix(params, experiments, names, model, sensitivities)
    se, iso = _analyse(J, len(names), n)
    return _finish(names, params, se, iso, n, power)


class DetectabilityMap(NamedTuple):
    """Smallest detectable magnitude of each fault at every point of an operating grid:
    ``detectable_magnitude[i_axis0, i_axis1, ..., k]`` (``inf``: not detectable at all)."""

    axes: dict
    faults: tuple
    units: tuple
    detectable_magnitude: np.ndarray
    ranges: np.ndarray  # the largest magnitude of each fault's range

    def worst(self) -> np.ndarray:
        """Per fault, the largest detectable magnitude over the grid (the envelope's worst case)."""
        return np.max(self.detectable_magnitude.reshape(-1, len(self.faults)), axis=0)


def detectability_map(params, experiments: Sequence, axes: Mapping[str, object], *, faults=None, nuisance=None,
                      power: float = 0.9) -> DetectabilityMap:
    """:func:`detectability` at every point of the grid ``axes`` (as for
    :func:`jaxsv.analysis.frequency_envelope`: ``{"supply.temperature": [...], "supply.pressure": [...]}``),
    all grid points as one vmapped Jacobian."""
    from jaxsv.analysis.envelope import grid_params

    names, model, n = _setup(params, experiments, faults, nuisance)
    batch, shape = grid_params(params, axes)
    Js = np.asarray(_jacobians(model, batch))
    m = np.stack([_finish(names, params, *_analyse(J, len(names), n), n, power).detectable_magnitude for J in Js])
    hi = np.array([max(abs(b) for b in get_fault(params, f).bounds) for f in names])
    return DetectabilityMap({k: np.asarray(v, dtype=float) for k, v in axes.items()}, names,
                            tuple(get_fault(params, f).unit for f in names), m.reshape(*shape, len(names)), hi)


class TestDesign(NamedTuple):
    """Candidate tests ranked by the predicted standard error of one fault's magnitude."""

    fault: str
    unit: str
    labels: tuple  # best first
    std_error: np.ndarray  # predicted (Cramer-Rao) standard error per label, same order

    @property
    def best(self) -> str:
        return self.labels[0]

    def text(self) -> str:
        u = "" if self.unit == "1" else f" {self.unit}"
        rows = [f"test design for {self.fault}: predicted 95 % half-interval of its magnitude"]
        rows += [f"  {lab:32s} +-{1.96 * s:.3g}{u}" for lab, s in zip(self.labels, self.std_error)]
        return "\n".join(rows)


def design_test(params, fault: str, candidates: Mapping[str, Sequence], *, nuisance=None, magnitude: float = 0.0) -> TestDesign:
    """Among ``candidates`` (label -> experiments of one test), the test that best determines
    ``fault``: the largest Fisher information on its magnitude at ``magnitude`` (normal
    variation projected out), i.e. the smallest predicted interval."""
    at = get_fault(params, fault).apply(params, magnitude) if magnitude else params
    se = {}
    for label, exps in candidates.items():
        names, model, n = _setup(params, exps, [fault], nuisance)
        J = np.asarray(_jacobian(model, at))
        se[label] = float(_analyse(J, 1, n)[0][0])
    order = sorted(se, key=se.get)
    return TestDesign(get_fault(params, fault).name, get_fault(params, fault).unit, tuple(order), np.array([se[k] for k in order]))


def log_sensitivities(params, experiments: Sequence, names: Sequence[str]) -> np.ndarray:
    """``d r / d ln theta`` of the noise-scaled residuals of ``experiments`` with respect to the
    parameters ``names`` at ``params`` (columns in the order of ``names``)."""
    values = jnp.asarray([P.get(params, n) for n in names], dtype=float)
    return np.asarray(_jacobian(_Sensitivity(tuple(experiments), (), tuple(names), values, shared_models(experiments)), params))


def _scaled_signal(sig, factor):
    """``sig`` with its amplitude times ``factor`` (sampled values, or a step's amplitude); ``None``
    for a signal of another kind."""
    for field in ("values", "amplitude"):
        if hasattr(sig, field):
            return eqx.tree_at(lambda s: getattr(s, field), sig, getattr(sig, field) * factor)
    return None


def command_variants(experiments: Sequence, factors: Mapping[str, float] | None = None) -> dict:
    """Candidate tests made from the time-domain ``experiments`` themselves: the same test with
    its command scaled (default: reversed, half and double amplitude). Label -> experiments
    (only their inputs, sample points and noise levels matter to the Fisher information)."""
    factors = factors or {"the same test with the command reversed": -1.0, "the same test at half the command": 0.5,
                          "the same test at double the command": 2.0}
    out = {"this test": list(experiments)}
    for label, k in factors.items():
        exps = []
        for e in experiments:
            ins = {c: _scaled_signal(s, k) for c, s in getattr(e, "inputs", {}).items()}
            if not ins or any(v is None for v in ins.values()):
                break
            exps.append(eqx.tree_at(lambda x: x.inputs, e, ins))
        else:
            out[label] = exps
    return out


class TestSeparation(NamedTuple):
    """Candidate tests ranked by how well they tell ``faults`` apart: the smallest pairwise
    isolability (``1 - |cos|`` of the projected sensitivity directions; 0: alike) per label."""

    faults: tuple
    labels: tuple  # best first
    isolability: np.ndarray  # same order

    @property
    def best(self) -> str:
        return self.labels[0]

    def text(self) -> str:
        rows = [f"to separate {' / '.join(self.faults)}: " + "; ".join(
            f"{lab} (isolability {x:.3g})" for lab, x in zip(self.labels, self.isolability))]
        if self.best == "this test":
            rows.append("  none of the candidate tests separates them better than this one")
        else:
            rows.append(f"  run {self.best}")
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {"faults": list(self.faults), "best": self.best,
                "isolability": {lab: float(x) for lab, x in zip(self.labels, self.isolability)}}


def separating_test(params, faults: Sequence[str], experiments: Sequence, *, candidates: Mapping[str, Sequence] | None = None,
                    nuisance=None, sensitivities=None) -> TestSeparation:
    """Among ``candidates`` (label -> experiments; default :func:`command_variants` of
    ``experiments``), the test whose sensitivities best tell ``faults`` apart at the healthy
    ``params`` (normal variation projected out): the largest smallest pairwise isolability.

    ``sensitivities(experiments, faults)``, where given, returns the residuals' sensitivities
    ``d r / d [fault magnitudes..., nuisance coordinates of unit Gaussian prior...]`` at the healthy
    valve (:func:`identification.diagnose` passes its own compiled program's, so the analysis
    compiles nothing new); by default they are computed here (one compilation per test shape)."""
    candidates = command_variants(experiments) if candidates is None else candidates
    worst = {}
    for label, exps in candidates.items():
        names, model, n = _setup(params, exps, faults, nuisance)
        iso = _analyse(_sensitivity_matrix(params, exps, names, model, sensitivities), len(names), n)[1]
        worst[label] = float(min(iso[i, j] for i in range(len(names)) for j in range(i))) if len(names) > 1 else 1.0
    order = sorted(worst, key=lambda k: -worst[k])
    return TestSeparation(tuple(get_fault(params, f).name for f in faults), tuple(order), np.array([worst[k] for k in order]))
