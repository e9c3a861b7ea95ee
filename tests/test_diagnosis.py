"""Fault estimation and isolation: the right fault ranks first with its true magnitude in the
interval (off the envelope grid), healthy data anywhere in the envelope give 'no fault', the
estimates are unbiased over noise draws, and a fault below the test's detectability limit is
reported as not seen, never guessed. Also detectability maps and test design."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification import TimeDomain, fit_settings
from identification.detectability import _jacobian, _setup, design_test, detectability, detectability_map
from identification.diagnosis import (
    _NO_WORSE_TOL,
    Nuisance,
    _healthy_sensitivities,
    _model,
    _nuisance_start,
    diagnose,
    estimate_fault,
)
from jaxsv.analysis import operating_point
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

FAULTS = ["nozzle_clog_left", "nozzle_clog_right", "orifice_clog_left", "feedback_spring_loss", "feedback_spring_deformed",
          "torque_motor_gain_loss", "spool_edge_wear", "armature_spring_broken"]
ENVELOPE = {"supply.temperature": (273.15 + 10, 273.15 + 80), "supply.pressure": (18e6, 22e6)}
TS = jnp.linspace(0.0, 0.01, 101)
NOISE = {"x_v": 0.3e-6, "Q_L": 2e-7}


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


def bench_run(valve, params, seed, amplitude=4e-3):
    """Synthetic bench data: a current step, spool position and load flow with sensor noise."""
    sig = Step(amplitude, start=1e-3)
    x0 = operating_point(valve, params, {"current": 0.0}).x  # a bench run starts from steady state
    r = jaxsv.simulate(valve, params, sig, TS, x0=x0, settings=fit_settings())
    rng = np.random.default_rng(seed)
    meas = {k: r[k] + s * rng.standard_normal(TS.size) for k, s in NOISE.items()}
    return TimeDomain(valve, {"current": sig}, TS, meas, dict(NOISE))


def at_conditions(p, temperature_C, pressure_MPa):
    p = jaxsv.parameters.replace(p, "supply.temperature", 273.15 + temperature_C)
    return jaxsv.parameters.replace(p, "supply.pressure", pressure_MPa * 1e6)


@pytest.mark.parametrize("fault, magnitude, conditions", [
    ("nozzle_clog_left", 0.15, (57.0, 19.3)),
    # a second magnitude of the same fault (its longer search): extended tier
    pytest.param("nozzle_clog_left", 0.3, (23.0, 21.1), marks=pytest.mark.extended),
    ("feedback_spring_loss", 0.25, (71.0, 20.2)),
])
def test_the_right_fault_ranks_first_with_its_magnitude_in_the_interval(moog31, valve, fault, magnitude, conditions):
    truth = jaxsv.apply_fault(at_conditions(moog31, *conditions), fault, magnitude)
    # max_iterations: the 30 % clog's search needs ~45 trust-region iterations (the default 40 stops
    # it short, and its report says "maximum number of iterations")
    d = diagnose(valve, moog31, [bench_run(valve, truth, seed=1)], faults=FAULTS, nuisance=ENVELOPE, max_iterations=80)
    assert d.best.name == fault and d.best.converged, d.report()
    est = d.best.estimates[0]
    # 99 %: four cases each covered at 95 % would all be covered only 81 % of the time
    assert abs(est.magnitude - magnitude) <= 2.576 * est.std_error, est.text()
    assert d.best.posterior > 0.9 and d.get("no fault").posterior < 1e-6


@pytest.mark.parametrize("conditions", [(15.0, 18.4), (62.0, 21.5)])
def test_healthy_data_inside_the_envelope_give_no_fault(moog31, valve, conditions):
    d = diagnose(valve, moog31, [bench_run(valve, at_conditions(moog31, *conditions), seed=2)], faults=FAULTS, nuisance=ENVELOPE)
    assert not d.fault_found, d.report()
    assert d.conclusion().startswith("no fault")


def test_a_search_that_ends_worse_than_no_fault_is_reported_at_magnitude_zero(moog31, valve):
    """Each fault hypothesis contains 'no fault' (magnitude 0), so none may be reported worse
    than it: one search is cut short far from the optimum (one iteration from 50 % of each
    range, as a stiff fault's failing trial steps would leave it) and falls back to 0. (One
    start per fault: the batch of the other diagnoses here, compiled once.)"""
    d = diagnose(valve, moog31, [bench_run(valve, moog31, seed=2)], faults=FAULTS, nuisance=ENVELOPE, starts=(0.5,),
                 max_iterations=1)
    healthy = d.get("no fault")
    assert all(h.chi2 + h.prior_chi2 <= healthy.chi2 + healthy.prior_chi2 + _NO_WORSE_TOL for h in d.hypotheses), d.report()
    fell_back = [h for h in d.hypotheses if "shown at magnitude 0" in h.message]
    assert fell_back, d.report()
    for h in fell_back:
        e = h.estimates[0]
        assert not h.converged and abs(e.magnitude) < 1e-12 and (np.isfinite(e.std_error) or e.at_bound), e  # 0 may end its range


@pytest.mark.extended  # the envelope's role; test_healthy_data_inside_the_envelope_give_no_fault makes the default check
def test_without_the_envelope_normal_variation_would_be_read_as_a_fault(moog31, valve):
    """The envelope pinned to the nominal conditions (+-0.01 K, +-1 kPa: the same compiled
    batch as the other tests) leaves 75 C and 18.3 MPa to be explained by a fault."""
    t0, p0 = float(jaxsv.parameters.get(moog31, "supply.temperature")), float(jaxsv.parameters.get(moog31, "supply.pressure"))
    pinned = {"supply.temperature": (t0 - 0.01, t0 + 0.01), "supply.pressure": (p0 - 1e3, p0 + 1e3)}
    d = diagnose(valve, moog31, [bench_run(valve, at_conditions(moog31, 75.0, 18.3), seed=2)], faults=FAULTS, nuisance=pinned)
    assert d.fault_found, d.report()  # why 'no fault' must be judged against the envelope


@pytest.mark.extended  # repeated noise draws; one draw per fault in test_the_right_fault_ranks_first...
def test_estimates_are_unbiased_within_their_intervals(moog31, valve):
    """(The fault test_test_design estimates: one compiled single-fault search serves both.)"""
    truth = jaxsv.apply_fault(moog31, "feedback_spring_loss", 0.03)
    z, inside = [], []
    for seed in range(8):
        h = estimate_fault(valve, moog31, [bench_run(valve, truth, seed=10 + seed)], "feedback_spring_loss")
        e = h.estimates[0]
        assert h.converged, h.message
        z.append((e.magnitude - 0.03) / e.std_error)
        inside.append(e.ci95[0] <= 0.03 <= e.ci95[1])
    assert np.mean(inside) >= 0.75
    assert abs(np.mean(z)) < 3.0 / np.sqrt(len(z)) + 0.3
    assert 0.4 < np.std(z) < 1.8


@pytest.fixture(scope="module")
def base(moog31, valve):
    """The healthy step record of the detectability tests."""
    return bench_run(valve, moog31, seed=0)


@pytest.fixture(scope="module")
def det(moog31, base):
    return detectability(moog31, [base], faults=FAULTS + ["actuator_internal_leakage"], nuisance=ENVELOPE)


def test_a_fault_below_the_detectability_limit_is_not_guessed(moog31, valve, det):
    k = det.faults.index("nozzle_clog_left")
    assert det.detectable[k] and 0 < det.detectable_magnitude[k] < 0.05
    assert not det.detectable[det.faults.index("actuator_internal_leakage")]  # no actuator on the open-loop valve
    assert "undetectable" in det.text()
    small = 0.15 * det.detectable_magnitude[k]
    d = diagnose(valve, moog31, [bench_run(valve, jaxsv.apply_fault(moog31, "nozzle_clog_left", small), seed=4)],
                 faults=FAULTS, nuisance=ENVELOPE)
    assert not d.fault_found, d.report()
    # above the limit it is detected; told apart from the other null-shift faults it is not: they
    # look alike to a step test (isolability ~ 0), and the posterior is shared among them
    big = 3.0 * det.detectable_magnitude[k]
    d = diagnose(valve, moog31, [bench_run(valve, jaxsv.apply_fault(moog31, "nozzle_clog_left", big), seed=4)],
                 faults=FAULTS, nuisance=ENVELOPE)
    assert d.fault_found and d.get("no fault").posterior < 1e-6, d.report()
    alike = {a for pair in det.look_alike() for a in pair[:2] if "nozzle_clog_left" in pair[:2]}
    assert d.best.name in alike | {"nozzle_clog_left"}
    e = d.get("nozzle_clog_left").estimates[0]
    assert e.ci95[0] <= big <= e.ci95[1], e.text()


def test_the_diagnosis_reads_fault_sensitivities_from_its_own_compiled_program(moog31, base, det):
    """The look-alike and separating-test analyses of a diagnosis take ``d r / d m_k`` from the
    single-fault batch's program (the tangent-linear model, rows padded to the batch's 9):
    they equal the detectability analysis' own forward-mode Jacobian (both programs compiled
    already, by ``det`` and the diagnoses above)."""
    _, sens_model, _ = _setup(moog31, [base], FAULTS + ["actuator_internal_leakage"], ENVELOPE)
    J = np.asarray(_jacobian(sens_model, moog31))[:, :len(FAULTS)]
    nuisance = Nuisance(ENVELOPE)
    z_nuis = _nuisance_start(_model(moog31, [base], FAULTS, nuisance), moog31)
    sensitivities = _healthy_sensitivities(moog31, FAULTS, nuisance, None, None, z_nuis, len(FAULTS) + 1)
    Js = sensitivities([base], FAULTS)
    assert Js.shape == (base.size, len(FAULTS) + len(ENVELOPE))
    np.testing.assert_allclose(Js[:, :len(FAULTS)], J, rtol=1e-4, atol=1e-6 * np.abs(J).max())
    two = sensitivities([base], ["nozzle_clog_right", "nozzle_clog_left"])  # a subset, in its own order
    np.testing.assert_allclose(two[:, :2], Js[:, [1, 0]], rtol=1e-12)


def test_fmea_priors_make_a_posterior(moog31, valve):
    data = [bench_run(valve, jaxsv.apply_fault(moog31, "feedback_spring_loss", 0.3), seed=5)]
    d = diagnose(valve, moog31, data, faults=FAULTS, nuisance=ENVELOPE, priors="fmea", exposure_hours=1000.0)
    assert d.best.name == "feedback_spring_loss" and d.priors == "fmea"
    assert sum(h.posterior for h in d.hypotheses) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="exposure_hours"):
        diagnose(valve, moog31, data, faults=FAULTS, priors="fmea", exposure_hours=1e9)


@pytest.mark.extended  # the map over the envelope; test_a_fault_below_the_detectability_limit_is_not_guessed uses it at one point
def test_detectability_map_over_the_envelope(moog31, base, det):
    m = detectability_map(moog31, [base], {"supply.temperature": [283.15, 323.15, 353.15], "supply.pressure": [18e6, 22e6]},
                          faults=FAULTS[:3])
    assert m.detectable_magnitude.shape == (3, 2, 3)
    assert np.all(np.isfinite(m.detectable_magnitude)) and np.all(m.detectable_magnitude > 0)
    i = 1  # 323.15 K = 50 C ... moog31 runs at 40 C: the map varies with temperature
    assert not np.allclose(m.detectable_magnitude[0, 0], m.detectable_magnitude[2, 0])
    assert m.worst().shape == (3,) and np.all(m.worst() >= m.detectable_magnitude[i, 0])
    assert det.isolability.shape == (9, 9) and np.allclose(np.diag(det.isolability), 0.0)


@pytest.mark.extended  # the test design's search over candidate tests (a diagnosis per test); the detectability it rests on is in the default run
def test_test_design_picks_the_test_that_beats_the_default(moog31, valve):
    def step(amplitude):
        return [bench_run(valve, moog31, seed=0, amplitude=amplitude)]

    cands = {f"step {a * 1e3:g} mA": step(a) for a in (0.5e-3, 4e-3, 8e-3)}
    t = design_test(moog31, "feedback_spring_loss", cands)
    default = list(t.labels).index("step 4 mA")
    assert t.best != "step 4 mA" and t.std_error[0] < t.std_error[default]
    assert "predicted 95 % half-interval" in t.text()
    # the predicted gain is real: the chosen test's interval is narrower on actual data
    truth = jaxsv.apply_fault(moog31, "feedback_spring_loss", 0.05)
    amp = {"step 0.5 mA": 0.5e-3, "step 8 mA": 8e-3}[t.best]
    e_best = estimate_fault(valve, moog31, [bench_run(valve, truth, seed=7, amplitude=amp)], "feedback_spring_loss").estimates[0]
    e_def = estimate_fault(valve, moog31, [bench_run(valve, truth, seed=7)], "feedback_spring_loss").estimates[0]
    assert e_best.std_error < e_def.std_error


@pytest.mark.extended  # a third ranking case (friction); two faults rank in the default run
def test_slide_binding_is_found_with_its_true_magnitude_in_the_interval(moog31, valve):
    """Stiff Coulomb friction (smoothed over 1e-4 m/s): its hypothesis is differentiated by the
    tangent-linear model; forward mode through the explicit solver's steps gave derivatives of
    1e22 here, and the search stopped short (1.0-1.6 N for 2 N) with an interval of zero width.
    (At nominal conditions, without the envelope: one direction per Jacobian, for speed.)"""
    truth = jaxsv.apply_fault(moog31, "slide_binding", 2.0)
    d = diagnose(valve, moog31, [bench_run(valve, truth, seed=1)], faults=["slide_binding"])
    assert d.best.name == "slide_binding", d.report()
    est = d.best.estimates[0]
    assert abs(est.magnitude - 2.0) <= 2.576 * est.std_error, est.text()
