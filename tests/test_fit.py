"""Fitting: recovery from perturbed starts (never from the truth), interval coverage over noise
seeds, identifiability, robust losses, save and reload."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification import FitError, FrequencyDomain, TimeDomain, fit, fit_settings
from identification.fit import CONVERGED, _residuals_and_jacobian
from jaxsv import parameters as P
from jaxsv.analysis import frequency_response, linearize, operating_point
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

FREE_T = ["feedback_spring.Kf", "torque_motor.M0", "armature.Ka", "pilot.xf0", "ports.w"]
FREE_F = ["feedback_spring.Kf", "spool.d_spool", "armature.Ka", "torque_motor.M0"]


def perturbed(p, names, factors=(0.9, 1.1)):
    for k, n in enumerate(names):
        p = P.replace(p, n, P.get(p, n) * factors[k % 2])
    return p


def truth(p, names):
    return np.array([float(P.get(p, n)) for n in names])


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def step_experiment(moog31, valve):
    ts = jnp.linspace(0.0, 0.02, 201)
    sig = Step(4e-3, start=1e-3)
    r = jaxsv.simulate(valve, moog31, sig, ts, settings=fit_settings())
    return TimeDomain(valve, {"current": sig}, ts, {"x_v": r["x_v"], "Q_L": r["Q_L"]}, {"x_v": 1e-7, "Q_L": 1e-7}, start="rest")


@pytest.fixture(scope="module")
def bode_truth(moog31, valve):
    f = jnp.logspace(0.0, 3.3, 40)
    ss = linearize(valve, moog31, operating_point(valve, moog31, 0.0), inputs=["current"], outputs=["x_v"])
    return f, np.asarray(frequency_response(ss, f))


def bode_experiment(valve, f, H, noise=0.01):
    return FrequencyDomain(valve, "current", "x_v", f, jnp.asarray(H), jnp.asarray(noise), jnp.asarray(noise),
                           {"current": jnp.asarray(0.0), "load_pressure": jnp.asarray(0.0)})


def test_noiseless_time_domain_recovery(moog31, step_experiment):
    res = fit(perturbed(moog31, FREE_T), [step_experiment], FREE_T)
    assert res.converged, res.message
    np.testing.assert_allclose(res.estimates, truth(moog31, FREE_T), rtol=5e-3)
    assert res.identifiability.undetermined == []


def test_noisy_frequency_fit_intervals_cover_the_truth(moog31, valve, bode_truth):
    f, H = bode_truth
    start = perturbed(moog31, FREE_F)
    true = truth(moog31, FREE_F)
    inside, z = [], []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        Hn = H * np.exp(0.01 * rng.standard_normal(f.size) + 1j * 0.01 * rng.standard_normal(f.size))
        res = fit(start, [bode_experiment(valve, f, Hn)], FREE_F)
        assert res.converged and 0.6 < res.chi2 / res.dof < 1.5
        inside.append((res.ci95[:, 0] <= true) & (true <= res.ci95[:, 1]))
        z.append((res.estimates - true) / res.std_errors)
    coverage = np.mean(inside)
    assert coverage >= 0.8, f"95 % intervals covered the truth in only {coverage:.0%} of {np.size(inside)} cases"
    z = np.array(z)
    assert np.all(np.abs(z.mean(axis=0)) < 3.0 / np.sqrt(len(z)) + 0.5)  # unbiased within its spread
    assert 0.5 < np.std(z) < 1.6  # the reported standard errors are the real ones


def test_identifiability_flags_a_parameter_without_effect(moog31, valve, bode_truth):
    f, H = bode_truth
    names = ["feedback_spring.Kf", "spool.d_spool", "actuator.Mp"]  # the ram is not part of the open-loop valve
    res = fit(perturbed(moog31, names), [bode_experiment(valve, f, H)], names)
    assert res.identifiability.undetermined == ["actuator.Mp"]
    assert res.identifiability.column_norms["actuator.Mp"] == 0.0
    assert "cannot determine: actuator.Mp" in res.report()


@pytest.mark.extended  # the robust loss; the fit itself in the other tests of this file
def test_robust_loss_resists_outliers(moog31, valve, bode_truth):
    f, H = bode_truth
    rng = np.random.default_rng(3)
    Hn = H * np.exp(0.01 * rng.standard_normal(f.size) + 1j * 0.01 * rng.standard_normal(f.size))
    Hn[[5, 17, 30]] *= np.array([1.6, 0.5, 1.8])  # three wild points
    names = FREE_F[:2]
    true = truth(moog31, names)
    ls = fit(perturbed(moog31, names), [bode_experiment(valve, f, Hn)], names)
    rb = fit(perturbed(moog31, names), [bode_experiment(valve, f, Hn)], names, robust="cauchy")
    err_ls = np.max(np.abs(ls.estimates / true - 1))
    err_rb = np.max(np.abs(rb.estimates / true - 1))
    assert err_rb < 0.5 * err_ls and err_rb < 0.02


def test_saved_fit_reloads_and_reproduces_its_residual(tmp_path, moog31, valve, bode_truth):
    f, H = bode_truth
    names = FREE_F[:2]
    exp = bode_experiment(valve, f, H * np.exp(0.01j))
    res = fit(perturbed(moog31, names), [exp], names)
    path = res.save(tmp_path / "fitted.toml")
    back = jaxsv.load_params(path)
    r = np.asarray(exp.residuals(back))
    np.testing.assert_allclose(np.sum(r**2), res.chi2, rtol=1e-9)
    assert "fitted:" in jaxsv.read_param_file(path).sources["spool.d_spool"]
    with pytest.raises(FileExistsError):
        res.save(path)
    d = res.to_dict()
    assert set(d["parameters"]) == set(names) and d["converged"]


@pytest.mark.extended  # method cross-check; each method's fit in the default run
def test_multistart_and_methods_agree(moog31, valve, bode_truth):
    f, H = bode_truth
    names = FREE_F[:2]
    exp = bode_experiment(valve, f, H)
    lm = fit(perturbed(moog31, names), [exp], names, starts=3, seed=1)
    assert lm.start_costs.size == 4
    gn = fit(perturbed(moog31, names), [exp], names, method="gn")
    np.testing.assert_allclose(gn.estimates, lm.estimates, rtol=1e-5)
    tr = fit(perturbed(moog31, names), [exp], names, method="tr")
    np.testing.assert_allclose(tr.estimates, lm.estimates, rtol=1e-5)
    np.testing.assert_allclose(lm.estimates, truth(moog31, names), rtol=1e-5)


def test_bad_fits_say_why(moog31, valve, bode_truth, step_experiment):
    f, H = bode_truth
    with pytest.raises(jaxsv.ParameterError, match="unknown parameter 'spool.mass'"):
        fit(moog31, [bode_experiment(valve, f, H)], ["spool.mass"])
    with pytest.raises(FitError, match="2 residuals for 4 free parameters"):
        fit(moog31, [bode_experiment(valve, f[:1], H[:1])], FREE_F)
    with pytest.raises(ValueError, match="outside its bounds"):
        fit(moog31, [bode_experiment(valve, f, H)], ["feedback_spring.Kf"], bounds={"feedback_spring.Kf": (3000.0, 4000.0)})
    nan_data = TimeDomain(step_experiment.system, step_experiment.inputs, step_experiment.times,
                          {"x_v": step_experiment.measured["x_v"].at[3].set(jnp.nan)}, {"x_v": 1e-7}, start="rest")
    with pytest.raises(FitError, match="cannot be evaluated at the starting parameters"):
        fit(moog31, [nan_data], ["feedback_spring.Kf"])


def test_trust_region_step_is_the_constrained_minimiser():
    """The step minimises g.p + p.H.p/2 on |p| <= radius: the KKT conditions (H + lam I) p = -g
    with lam >= 0, and |p| = radius where lam > 0; the Gauss-Newton step where it fits."""
    from identification.fit import _trust_region_step

    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 8, 3)) * np.array([1.0, 1e-2, 1e2])  # badly scaled columns
    H = np.einsum("snp,snq->spq", A, A)
    g = rng.standard_normal((6, 3))
    gn = -np.linalg.solve(H, g[..., None])[..., 0]
    radius = np.linalg.norm(gn, axis=1) * np.array([1e-4, 0.1, 0.5, 0.99, 1.5, 10.0])
    p = _trust_region_step(H, g, radius)
    length = np.linalg.norm(p, axis=1)
    lam = -np.einsum("sp,sp->s", p, np.einsum("spq,sq->sp", H, p) + g) / length**2
    assert np.all(lam >= -1e-8 * np.linalg.norm(H, axis=(1, 2)))
    kkt = np.einsum("spq,sq->sp", H, p) + g + lam[:, None] * p
    np.testing.assert_allclose(kkt, 0.0, atol=1e-8 * np.max(np.abs(g)))
    np.testing.assert_allclose(length[:4], radius[:4], rtol=1e-9)  # on the boundary
    np.testing.assert_allclose(p[4:], gn[4:], rtol=1e-7)  # the Gauss-Newton step fits inside (cond(H) ~ 1e8)


def test_trust_region_lm_reaches_scipy_minimum_of_a_large_residual_problem():
    """Freudenstein & Roth (More, Garbow & Hillstrom 1981, problem 2) from its standard start:
    a large-residual local minimum (cost 24.49) that Gauss-Newton models poorly (linear
    convergence along a curved valley); "tr" and "lm" stop where scipy's trust-region
    reflective method does, to the 1e-6 gain over five iterations that ends a fit (the noise
    floor test: 2e-8 of the cost here, 1e-4 in z)."""
    from scipy.optimize import least_squares

    from identification.fit import minimise

    def residuals(z):
        return jnp.stack([-13.0 + z[0] + ((5.0 - z[1]) * z[1] - 2.0) * z[1], -29.0 + z[0] + ((z[1] + 1.0) * z[1] - 14.0) * z[1]])

    z0 = np.array([0.5, -2.0])
    ref = least_squares(lambda z: np.asarray(residuals(jnp.asarray(z))), z0, method="trf", xtol=1e-12, ftol=1e-12)
    Z = jnp.asarray(z0[None])
    R, J = (np.asarray(a) for a in _residuals_and_jacobian(residuals, Z))
    for method in ("tr", "lm"):
        b = minimise(residuals, Z, R, J, method=method, max_iterations=100, ftol=1e-14, xtol=1e-12)
        assert b.done[0] and b.messages[0] in CONVERGED, (method, b.messages)
        np.testing.assert_allclose(b.z[0], ref.x, rtol=1e-3)
        assert b.cost[0] == pytest.approx(ref.cost, rel=1e-7)
