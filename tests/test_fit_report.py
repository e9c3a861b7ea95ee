"""Honest fit reports: a parameter on its bound, parameters the data cannot separate, a chi2
the stated noise cannot explain and impossible geometry are named (and the fitted set still
saves), on experiments cheap enough to need no simulation."""

import re

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification.fit import chi2_plausible, fit
from jaxsv import parameters as P


class Gain(eqx.Module):
    """A toy static curve: ``y = k(params) x`` with noise ``sigma``; ``k`` = ports.w times
    ports.Cd (only their product acts) or ports.w alone."""

    x: jnp.ndarray
    y: jnp.ndarray
    noise: float
    product: bool = eqx.field(static=True, default=False)
    name: str = eqx.field(static=True, default="gain")
    output: str = eqx.field(static=True, default="y")

    def residuals(self, params):
        k = P.get(params, "ports.w") * (P.get(params, "ports.Cd") if self.product else 0.61)
        return (k * self.x - self.y) / self.noise

    @property
    def size(self):
        return int(self.x.size)


def _data(k, sigma, n=40, seed=0):
    x = jnp.linspace(-1.0, 1.0, n)
    return x, k * x + sigma * jnp.asarray(np.random.default_rng(seed).normal(size=n))


def test_a_fit_that_reaches_its_bound_says_so_and_still_saves(tmp_path, moog31):
    x, y = _data(0.61 * 0.05, 1e-4)  # wants ports.w = 50 mm
    res = fit(moog31, [Gain(x, y, 1e-4)], ["ports.w"], bounds={"ports.w": (0.001, 0.012)})  # inside pi d_spool = 12.6 mm
    assert res.converged and not res.trustworthy
    assert res.estimates[0] <= 0.012
    text = res.report()
    assert "reached its upper bound 0.012" in text and "NOT a trustworthy fit" in text
    assert any("chi2/dof" in f for f in res.flags)  # the bound leaves the data unexplained
    reloaded = jaxsv.load_params(res.save(tmp_path / "fitted.toml"))
    assert float(P.get(reloaded, "ports.w")) == pytest.approx(0.012)
    assert res.to_dict()["flags"] == res.flags and res.to_dict()["trustworthy"] is False


def test_parameters_that_only_act_as_a_product_are_not_called_determined(moog31):
    x, y = _data(0.0119 * 0.61 * 1.05, 1e-5)
    res = fit(moog31, [Gain(x, y, 1e-5, product=True)], ["ports.w", "ports.Cd"])
    text = res.identifiability.text()
    assert "every free parameter is determined" not in text
    # only the product acts (J^T J singular to round-off, the sign of r is round-off too)
    assert re.search(r"correlated above 0.99: ports.Cd ~ ports.w [+-]1.0000\n", text) and "only combinations of: ports.Cd, ports.w" in text
    assert re.match(r"1 pair\(s\) of parameters correlated above 0.99 \(ports.Cd ~ ports.w [+-]1.0000\)", res.warnings[0])
    assert res.to_dict()["warnings"] == res.warnings


def test_a_good_fit_is_trustworthy_and_a_bad_noise_level_is_named(moog31):
    x, y = _data(0.0119 * 0.61 * 0.95, 1e-4)  # 1.05 x would be 99 % of the spool circumference, at its bound
    good = fit(moog31, [Gain(x, y, 1e-4)], ["ports.w"])
    assert good.trustworthy and good.flags == [] and good.report().startswith("fit (lm): converged")
    # the noise used and the residuals in physical units are reported
    assert "noise of y in gain: 0.0001" in good.report()
    rms = good.to_dict()["residual_rms_physical"]["gain"]["y"]["value"]
    assert rms == pytest.approx(float(np.sqrt(np.mean(np.square(good.residuals["gain"])))) * 1e-4) and 0.7e-4 < rms < 1.3e-4
    bad = fit(moog31, [Gain(x, y, 1e-5)], ["ports.w"])  # noise stated 10x too small: chi2/dof ~ 100
    assert bad.converged and not bad.trustworthy
    assert any("chi2/dof = " in f and "too narrow by at least" in f for f in bad.flags)
    estimated = fit(moog31, [Gain(x, y, 1e-5)], ["ports.w"], noise_known=False)  # scaled by the residual: no flag
    assert estimated.trustworthy


def test_chi2_plausibility_follows_the_chi2_distribution():
    rng = np.random.default_rng(3)
    for dof in (5, 50, 5000):
        draws = rng.chisquare(dof, size=2000)
        assert np.mean([chi2_plausible(c, dof) for c in draws]) > 0.99
    assert not chi2_plausible(14 * 1000, 1000) and not chi2_plausible(1.6 * 50000, 50000) and not chi2_plausible(0.01 * 100, 100)


def test_implausible_geometry_is_named(moog31):
    from jaxsv.params.plausibility import implausible

    assert implausible(moog31) == []
    p = P.replace(P.replace(moog31, "ports.w", 0.05), "pilot.D01", 1.2e-3)
    found = implausible(p)
    assert any("exceeds the spool circumference" in f and "(3.98x)" in f for f in found)
    assert any("pilot.D01 = 1.2 mm is wider than the nozzle pilot.DN1 = 0.35 mm (3.43x)" in f for f in found)
    # a fit cannot reach it: the port stops at the circumference of the spool, and says why
    x, y = _data(0.61 * 0.05, 1e-4)
    res = fit(moog31, [Gain(x, y, 1e-4)], ["ports.w"])
    assert res.estimates[0] == pytest.approx(np.pi * 0.004, rel=1e-3) and not implausible(res.params)
    assert any(f.startswith("ports.w = 0.0125") and "set by the geometry constraint ports.w <= 3.142 spool.d_spool" in f
               for f in res.flags)
    assert any(n.startswith("ports.w <= 3.142 spool.d_spool") for n in res.notes)


def test_data_running_against_the_model_are_named_as_a_reversed_polarity(moog31, capsys):
    x, y = _data(-0.0119 * 0.61, 1e-4)  # the bench's flow meter wired the other way round
    res = fit(moog31, [Gain(x, y, 1e-4)], ["ports.w"])
    assert res.flags[0].startswith("gain: the model at the start runs opposite to the data (correlation -1.00)")
    assert "--invert QUANTITY" in res.flags[0] and "runs opposite" in capsys.readouterr().err
    assert not res.trustworthy


def test_the_estimates_table_is_in_bench_units(moog31):
    x, y = _data(0.61 * 0.0125, 1e-5)  # ports.w = 12.5 mm
    res = fit(moog31, [Gain(x, y, 1e-5)], ["ports.w"])
    row = next(ln for ln in res.table().splitlines() if ln.startswith("ports.w"))
    assert row.endswith(" mm")
    start, estimate, se = (float(v) for v in row.split()[1:4])
    assert estimate == pytest.approx(1e3 * res.estimates[0], rel=1e-5) and 12.0 < estimate < 13.0
    assert start == pytest.approx(1e3 * float(P.get(moog31, "ports.w")), rel=1e-5)
    assert se == pytest.approx(1e3 * res.std_errors[0], rel=1e-2)
