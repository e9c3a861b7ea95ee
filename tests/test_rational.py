"""Rational fits (Levy 1959, Sanathanan-Koerner 1963) and their mapping back to physical
parameters (seed 001's linear route). The valve model is linearised once per module."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification.rational import (
    RationalFit,
    coherence_weights,
    complex_response,
    levy_fit,
    physical_initialisation,
    sanathanan_koerner,
)
from jaxsv import parameters as P
from jaxsv.analysis import frequency_response, linearize, operating_point, transfer_function

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

jax.config.update("jax_enable_x64", True)

BAND = np.logspace(0.0, np.log10(5000.0), 120)  # 1 Hz - 5 kHz [Hz]: sees the 8 kHz pilot mode
PERTURBED = {"feedback_spring.Kf": 1.20, "spool.d_spool": 0.90, "torque_motor.M0": 1.15}


def _h(num, den, f):
    s = 2j * np.pi * np.asarray(f)
    return np.polyval(num, s) / np.polyval(den, s)


def _noisy(H, level, seed):
    rng = np.random.default_rng(seed)
    return H * (1.0 + level * (rng.standard_normal(H.size) + 1j * rng.standard_normal(H.size)))


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def nominal_tf(moog31, valve):
    """moog31's x_v/i: seed 001 eq. 17, (-b0 s + b1) / (s^5 + a1 s^4 + ... + a5) [m/A]."""
    op = operating_point(valve, moog31, 0.0)
    ss = linearize(valve, moog31, op, inputs=["current"], outputs=["x_v"])
    tf = transfer_function(ss)
    assert tf.order == 5 and tf.num_degree == 1
    return ss, tf, np.asarray(tf.num), np.asarray(tf.den)


def _log_error(fit, truth, keys=("a1", "a2", "a3", "a4", "a5", "b1")):
    c = fit.coefficients()
    return float(np.linalg.norm([np.log(abs(c[k] / truth[k])) for k in keys]))


# ----------------------------------------------------------------------------- Levy, exact data


def test_levy_recovers_a_known_rational_function():
    num = np.array([2.0, 30.0, 4.0e4])  # degree 2: named n0, n1, n2
    den = np.poly([-50.0, -300.0 + 2000.0j, -300.0 - 2000.0j]).real
    f = np.logspace(0, 3.5, 40)
    H = _h(num, den, f)
    for monic in (True, False):
        for relative in (True, False):
            fit = levy_fit(f, H, 2, 3, monic=monic, relative=relative)
            np.testing.assert_allclose(fit.num, num, rtol=1e-11)
            np.testing.assert_allclose(fit.den, den, rtol=1e-11)
            assert fit.residual < 1e-12 and fit.iterations == 0
    c = fit.coefficients()
    assert set(c) == {"a1", "a2", "a3", "n0", "n1", "n2"}
    assert c["a3"] == pytest.approx(den[3], rel=1e-11) and c["n2"] == pytest.approx(4.0e4, rel=1e-11)
    np.testing.assert_allclose(np.sort_complex(fit.poles()), np.sort_complex(np.roots(den)), rtol=1e-10)
    np.testing.assert_allclose(np.sort_complex(fit.zeros()), np.sort_complex(np.roots(num)), rtol=1e-10)
    np.testing.assert_allclose(fit.response(f), H, rtol=1e-11)
    np.testing.assert_allclose(fit(2j * np.pi * f), H, rtol=1e-11)
    assert fit.stable and fit.relative_degree == 1 and fit.dc_gain() == pytest.approx(4.0e4 / den[-1], rel=1e-11)


def test_levy_recovers_seed001_fifth_order_coefficients(nominal_tf):
    ss, tf, num, den = nominal_tf
    H = np.asarray(frequency_response(ss, BAND))
    truth = {k: float(v) for k, v in tf.coefficients().items()}
    fit = levy_fit(BAND, H, 1, 5)
    c = fit.coefficients()
    assert set(c) == set(truth)  # a1..a5, b0, b1, as jaxsv.analysis.TransferFunction names them
    for k in truth:  # magnitudes 8e3 (a1) to 8e19 (a5); b0 from a zero near 1 MHz
        assert c[k] == pytest.approx(truth[k], rel=1e-10), k
    assert c["b0"] > 0 and fit.num[0] == pytest.approx(-c["b0"])  # (-b0 s + b1)
    np.testing.assert_allclose(np.sort_complex(fit.poles()), np.sort_complex(np.roots(den)), rtol=1e-10)
    assert fit.residual < 1e-12
    # the jaxsv form of the fit names the same coefficients
    back = {k: float(v) for k, v in fit.to_transfer_function().coefficients().items()}
    assert back == pytest.approx(c, rel=1e-14)
    # a spring on the spool (b0 = 0, relative degree 5): the degree-0 numerator is named b0 = 0, b1
    fit0 = levy_fit(BAND, _h([truth["b1"]], den, BAND), 0, 5)
    assert fit0.coefficients()["b0"] == 0.0 and fit0.coefficients()["b1"] == pytest.approx(truth["b1"], rel=1e-10)


# ------------------------------------------------------------------------ SK, noise, over-order


def test_sk_reduces_the_output_error_and_the_coefficient_error(nominal_tf):
    """1 % complex noise over 1 Hz - 10 kHz (all five poles in the band): SK's output error sits
    at the noise floor, and its coefficients are far closer to the truth than Levy's, whose
    equation error weights the top of the band by |D| ~ w^5."""
    ss, tf, num, den = nominal_tf
    f = np.logspace(0.0, 4.0, 120)
    H0 = _h(num, den, f)
    truth = {k: float(v) for k, v in tf.coefficients().items()}
    noise = 0.01  # the output-error floor is sqrt(2) * 1 %
    err = {"levy": [], "sk": []}
    for seed in range(8):
        H = _noisy(H0, noise, seed)
        lv = levy_fit(f, H, 1, 5)
        sk = sanathanan_koerner(f, H, 1, 5)
        assert sk.method == "sanathanan-koerner" and sk.converged and 1 <= sk.iterations < 30
        assert sk.history[0].residual == pytest.approx(lv.residual, rel=1e-12)  # iteration 0 is Levy
        assert sk.residual < 0.8 * lv.residual, seed
        assert sk.residual < 1.15 * np.sqrt(2) * noise
        true_err = lambda fit: np.sqrt(np.mean(np.abs(fit.response(f) / H0 - 1) ** 2))
        assert true_err(sk) < 0.5 * true_err(lv), seed
        for name, fit in (("levy", lv), ("sk", sk)):
            c = fit.coefficients()
            err[name].append([np.log(c[k] / truth[k]) for k in truth])
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in err.items()}  # per coefficient, over seeds
    assert np.all(rms["sk"] < 0.6 * rms["levy"]), (rms, list(truth))
    assert np.all(rms["sk"][[0, 1, 2, 3, 4, 6]] < 0.01)  # a1..a5, b1 within 1 %; b0 (zero near 1 MHz) is not


def test_refined_output_error_fit_in_a_5kHz_band(nominal_tf):
    """With the 8 kHz pilot pair at the edge of the band, SK's fixed point lies away from the
    output-error minimum; the Gauss-Newton refinement reaches it and the coefficients improve."""
    ss, tf, num, den = nominal_tf
    H0 = _h(num, den, BAND)
    truth = {k: float(v) for k, v in tf.coefficients().items()}
    err = {"levy": [], "refined": []}
    for seed in range(8):
        H = _noisy(H0, 0.01, seed)
        sk = sanathanan_koerner(BAND, H, 1, 5)
        ref = sanathanan_koerner(BAND, H, 1, 5, refine=True)
        assert ref.residual <= sk.residual * (1 + 1e-12) and ref.selected == len(ref.history) - 1
        for name, fit in (("levy", levy_fit(BAND, H, 1, 5)), ("refined", ref)):
            c = fit.coefficients()
            err[name].append([np.log(c[k] / truth[k]) for k in ("a1", "a2", "a3", "a4", "a5", "b1")])
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in err.items()}
    assert np.all(rms["refined"] < 0.75 * rms["levy"]), rms  # b0 is not determined by this band


def test_sk_is_never_worse_than_levy_when_the_band_hides_poles(nominal_tf):
    """In a 2 kHz bench band the 8 kHz pilot pair is invisible and SK can settle on a worse
    fixed point than Levy's; the returned iterate is the best one."""
    _, _, num, den = nominal_tf
    f = np.logspace(0, np.log10(2000.0), 100)
    for seed in range(4):
        H = _noisy(_h(num, den, f), 0.01, seed)
        lv, sk = levy_fit(f, H, 1, 5), sanathanan_koerner(f, H, 1, 5)
        assert sk.residual <= lv.residual * (1 + 1e-12)
        assert sk.residual == pytest.approx(min(h.residual for h in sk.history), rel=1e-12)
        assert sk.history[sk.selected].residual == pytest.approx(sk.residual, rel=1e-12)


def test_sk_from_an_initial_denominator(nominal_tf):
    _, tf, num, den = nominal_tf
    H = _h(num, den, BAND)
    start = np.poly(np.roots(den) * 1.3).real  # every pole 30 % off
    fit = sanathanan_koerner(BAND, H, 1, 5, initial=start)
    np.testing.assert_allclose(fit.den, den, rtol=1e-9)
    np.testing.assert_allclose(fit.num, num, rtol=1e-8)
    assert fit.history[0].residual > 0.1  # it did start from the wrong poles


def test_over_order_fit_reproduces_the_response(nominal_tf):
    _, _, num, den = nominal_tf
    H = _h(num, den, BAND)
    dense = np.logspace(0.0, np.log10(5000.0), 997)  # between the fitted points too
    for m, n in ((3, 7), (2, 6)):
        fit = sanathanan_koerner(BAND, H, m, n)
        assert fit.order == n and fit.residual < 1e-8
        np.testing.assert_allclose(fit.response(dense), _h(num, den, dense), rtol=1e-6)
    # with noise the extra order fits no worse than the right one
    Hn = _noisy(H, 0.01, 3)
    assert sanathanan_koerner(BAND, Hn, 2, 6).residual <= sanathanan_koerner(BAND, Hn, 1, 5).residual * (1 + 1e-9)


def test_band_weights_and_fixed_dc_gain(nominal_tf):
    _, tf, num, den = nominal_tf
    truth = {k: float(v) for k, v in tf.coefficients().items()}
    H = _h(num, den, BAND)
    bad = H.copy()
    bad[BAND > 3000.0] *= 3.0  # corrupted above 3 kHz
    for fit in (sanathanan_koerner(BAND, bad, 1, 5, band=(1.0, 3000.0)),
                sanathanan_koerner(BAND, bad, 1, 5, weights=np.where(BAND > 3000.0, 0.0, 1.0))):
        assert fit.coefficients() == pytest.approx(truth, rel=1e-8)
        assert fit.freq_Hz.max() <= 3000.0
    assert _log_error(levy_fit(BAND, bad, 1, 5), truth) > 0.1  # the corruption does matter
    # a fixed static gain is met exactly, and exact data still give the true coefficients
    K = float(num[-1] / den[-1])
    Hn = _noisy(H, 0.01, 1)
    fixed = sanathanan_koerner(BAND, Hn, 1, 5, fixed_dc_gain=K)
    assert fixed.dc_gain() == pytest.approx(K, rel=1e-12)
    assert sanathanan_koerner(BAND, Hn, 1, 5).dc_gain() != pytest.approx(K, rel=1e-6)
    assert levy_fit(BAND, H, 1, 5, fixed_dc_gain=K).coefficients() == pytest.approx(truth, rel=1e-9)
    assert levy_fit(BAND, H, 1, 5, fixed_dc_gain=K, monic=False).coefficients() == pytest.approx(truth, rel=1e-9)
    # covariance: the fixed gain takes one degree of freedom, b1 = K a5 exactly
    names, C = fixed.coefficient_covariance()
    i1, i5 = names.index("b1"), names.index("a5")
    assert C[i1, i1] == pytest.approx(K**2 * C[i5, i5], rel=1e-9)


def test_coefficient_std_matches_the_scatter(nominal_tf):
    """The linearised covariance of the fit is the scatter of repeated noisy fits."""
    _, tf, num, den = nominal_tf
    H0 = _h(num, den, BAND)
    fits = [sanathanan_koerner(BAND, _noisy(H0, 0.01, 100 + k), 1, 5, refine=True) for k in range(40)]
    keys = ("a2", "a3", "a4", "a5", "b1")
    scatter = np.std([[np.log(f.coefficients()[k]) for k in keys] for f in fits], axis=0)
    predicted = np.mean([[f.coefficient_std()[k] for k in keys] for f in fits], axis=0)
    np.testing.assert_allclose(predicted, scatter, rtol=0.35)


def test_helpers():
    np.testing.assert_allclose(complex_response([0.0, -20.0], [0.0, -90.0], dB=True, degrees=True), [1.0, -0.1j], atol=1e-15)
    w = coherence_weights([0.5, 0.9, 0.99], n_averages=4)
    assert np.all(np.diff(w) > 0) and w[0] == pytest.approx(np.sqrt(8.0))
    with pytest.raises(ValueError, match="coherence"):
        coherence_weights([1.2])


def test_bad_input_is_a_clear_error(nominal_tf):
    _, _, num, den = nominal_tf
    f = np.logspace(0, 3, 20)
    H = _h(num, den, f)
    with pytest.raises(ValueError, match="need at least 4"):
        levy_fit(f[:3], H[:3], 1, 5)  # 6 real equations, 7 unknowns
    with pytest.raises(ValueError, match="distinct frequencies"):
        levy_fit(np.full(10, 5.0), np.full(10, 1 + 1j), 1, 5)
    with pytest.raises(ValueError, match="distinct frequencies"):
        levy_fit(f, H, 1, 5, band=(100.0, 120.0))
    with pytest.raises(ValueError, match="non-finite"):
        levy_fit(f, np.where(f > 50, np.nan, H), 1, 5)
    with pytest.raises(ValueError, match="non-finite"):
        sanathanan_koerner(np.where(f > 50, np.inf, f), H, 1, 5)
    with pytest.raises(ValueError, match="differ in length"):
        levy_fit(f[:-1], H, 1, 5)
    with pytest.raises(ValueError, match="weights must be >= 0"):
        levy_fit(f, H, 1, 5, weights=-np.ones(20))
    with pytest.raises(ValueError, match="must be complex"):
        levy_fit(f, np.abs(H), 1, 5)
    with pytest.raises(ValueError, match="improper"):
        levy_fit(f, H, 6, 5)
    with pytest.raises(ValueError, match="> 0 Hz"):
        levy_fit(np.r_[0.0, f[1:]], H, 1, 5)
    with pytest.raises(ValueError, match="initial"):
        sanathanan_koerner(f, H, 1, 5, initial=[1.0, 2.0])


# ------------------------------------------------------------------ back to physical parameters


@pytest.mark.extended  # a full physical fit from the rational model; the rational fits themselves in the default run
def test_physical_initialisation_recovers_perturbed_parameters(moog31, valve):
    true = {n: float(P.get(moog31, n)) * k for n, k in PERTURBED.items()}
    measured = moog31
    for n, v in true.items():
        measured = P.replace(measured, n, v)
    op = operating_point(valve, measured, 0.0)
    H = _noisy(np.asarray(frequency_response(linearize(valve, measured, op, inputs=["current"], outputs=["x_v"]), BAND)), 0.005, 7)
    fit = sanathanan_koerner(BAND, H, 1, 5, refine=True)
    names = [*PERTURBED, "actuator.Mp"]  # the ram mass does not enter the valve on open ports
    found, rep = physical_initialisation(valve, moog31, names, fit)
    assert rep.converged and rep.weighting == "covariance"
    assert set(rep.matched) == {"a1", "a2", "a3", "a4", "a5", "b0", "b1"}
    for n, v in true.items():
        assert float(P.get(found, n)) == pytest.approx(v, rel=2e-3), n  # reached: ~1e-4
        assert abs(np.log(float(P.get(found, n)) / v)) < 4.0 * rep.log_std[n] + 1e-9, n
        assert rep.start[n] == pytest.approx(float(P.get(moog31, n)))
        assert n not in rep.undetermined
    assert rep.undetermined == ("actuator.Mp",)
    assert rep.column_norms["actuator.Mp"] == 0.0 and rep.log_std["actuator.Mp"] == np.inf
    assert rep.singular_values[-1] == 0.0 and rep.singular_values[2] > 0.0
    assert rep.combinations == ({"actuator.Mp": pytest.approx(1.0)},) or rep.combinations == ({"actuator.Mp": pytest.approx(-1.0)},)
    assert float(P.get(found, "actuator.Mp")) == float(P.get(moog31, "actuator.Mp"))
    assert rep.cost < 10.0 * max(rep.dof, 1)  # the coefficients agree within their covariance
    assert "undetermined" in rep.summary()

    # the same starting point with the wrong structure, or a parameter starting at zero, is refused
    with pytest.raises(ValueError, match="den_order=5, num_order=1"):
        physical_initialisation(valve, moog31, ["feedback_spring.Kf"], levy_fit(BAND, H, 2, 6))
    with pytest.raises(ValueError, match="positive start"):
        physical_initialisation(valve, moog31, ["spool.Ks"], fit)


def test_rational_fit_is_a_plain_value():
    fit = levy_fit(np.logspace(0, 3, 30), _h([1.0e4], [1.0, 1.0e2], np.logspace(0, 3, 30)), 0, 1)
    assert isinstance(fit, RationalFit)
    assert fit.coefficients() == pytest.approx({"a1": 100.0, "b0": 0.0, "b1": 1.0e4}, rel=1e-12)
    assert np.all(np.isfinite(fit.covariance))
    assert jnp.allclose(fit.to_transfer_function()(jnp.asarray(0j)), 100.0)
