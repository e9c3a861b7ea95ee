"""Fitted-versus-measured plots drawn from an experiment's residuals (a fit's or a diagnosis'
own, no new solve) show what a new solve shows."""

import jax.numpy as jnp
import numpy as np
import pytest

from identification.experiments import FrequencyDomain, TimeDomain
from identification.plots import _curves, plot_fit
from jaxsv import parameters as P
from jaxsv.family import get_family
from jaxsv.signals import Sampled

pytestmark = pytest.mark.slow  # one simulation and one linearisation compiled


def _experiments(moog31):
    no_load = get_family(moog31).bench_systems()[0]
    t = np.linspace(0.0, 5e-3, 26)
    step = TimeDomain(no_load, {"current": Sampled(t, np.where(t > 1e-3, 4e-3, 0.0))}, jnp.asarray(t),
                      {"x_v": jnp.linspace(0.0, 1e-4, 26), "Q_L": jnp.linspace(0.0, 1e-4, 26)}, {"x_v": 3e-7, "Q_L": 1e-6})
    f = jnp.asarray([5.0, 50.0, 200.0])
    H = jnp.asarray([0.02, 0.018 - 0.004j, 0.01 - 0.01j])
    bode = [FrequencyDomain(no_load, "current", "x_v", f, H, jnp.asarray(0.01), jnp.asarray(0.01), {"current": jnp.asarray(0.0)},
                            relative=rel) for rel in (False, True)]
    return no_load, [step, *bode]


def test_curves_from_residuals_are_those_of_a_new_solve(moog31, tmp_path):
    system, experiments = _experiments(moog31)
    p = P.replace(moog31, "feedback_spring.Kf", 2300.0)
    units = {**dict(system.output_units), **dict(system.input_units)}
    for e in experiments:
        r = np.asarray(e.residuals(p))
        for solved, drawn in zip(_curves(e, p, units), _curves(e, p, units, residual=r), strict=True):
            for a, b in zip(solved[:3], drawn[:3]):
                np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * np.max(np.abs(a)))
            np.testing.assert_allclose(drawn[5], solved[5], rtol=1e-9, atol=1e-9)
    path = plot_fit(p, experiments, tmp_path / "fit.png", start=moog31,
                    residuals=({e.name: np.asarray(e.residuals(p)) for e in experiments[:1]}, {}))
    assert path.stat().st_size > 20_000
