"""Diagnosis of a short circuit in the direct-drive valve (issue #13): a closed-loop step of the
valve with half of coil 2's turns shorted, spool position measured. The short ranks first with
its magnitude, and the diagnosis says it cannot tell which coil (the four lanes are driven
alike: the paper's point that a model-based monitor finds the number of shorts, not where)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification import TimeDomain, fit_settings
from identification.diagnosis import diagnose
from jaxsv.signals import Step
from jaxsv.valves.ddv_family import closed_loop

pytestmark = pytest.mark.slow  # a batch of implicit solves with tangent-linear derivatives: ~100 s

TS = jnp.linspace(0.0, 0.02, 41)
STEP = Step(3e-3, start=2e-3)  # a 0.3 mm spool reference step
NOISE = {"x_v": 1e-6}  # m


def test_diagnose_ranks_the_short_first_and_names_the_coils_it_cannot_tell_apart():
    p = jaxsv.load_params("ddv")
    loop = closed_loop()
    r = jaxsv.simulate(loop, jaxsv.apply_fault(p, "partial_short_2", 0.5), {"current": STEP}, TS,
                       settings=fit_settings(system=loop))
    rng = np.random.default_rng(3)
    record = TimeDomain(loop, {"current": STEP}, TS, {k: r[k] + s * rng.standard_normal(TS.size) for k, s in NOISE.items()},
                        dict(NOISE), start="rest")
    d = diagnose(loop, p, [record], faults=["partial_short_1", "partial_short_2", "friction_increase"], separate=False)
    assert {h.name for h in d.group} == {"partial_short_1", "partial_short_2"}, d.report()
    assert d.best.faults[0].startswith("partial_short_")
    est = d.best.estimates[0]
    assert abs(est.magnitude - 0.5) <= 3.0 * est.std_error, est.text()
    assert d.get("friction_increase").posterior < 1e-6 and d.get("no fault").posterior < 1e-6
    assert "does not tell apart" in d.report()
