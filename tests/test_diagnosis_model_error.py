"""Diagnosis under model error: bench records made by deliberately different variants of the
valve model (the flapper jet force switched off; the clogged nozzle's face area held nominal;
the nozzle discharge coefficient 10 % off, a parameter no hypothesis frees), diagnosed by the
unchanged jaxsv model with and without a healthy baseline of the same test. Without a baseline
a misfitting model is reported as such; with one, healthy records read 'no fault' and faulted
ones rank the true fault first or within its ambiguity group, their intervals covering the
truth in at least 90 % of noise draws unless the report says the model misfits.

One compiled diagnosis serves every test (the same candidate faults, calibrated parameters and
record shape); the records are 8 ms steps, the noise draws added to one simulation each."""

import dataclasses
import functools

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification import TimeDomain, fit_settings
from identification.diagnosis import calibrate_baseline, choose_calibration, diagnose, misfits
from jaxsv import parameters as P
from jaxsv.analysis import operating_point
from jaxsv.components.flapper_nozzle import FlapperNozzle
from jaxsv.physics import smooth_stop_force
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

FAULTS = ["nozzle_clog_left", "orifice_clog_right", "feedback_spring_loss", "armature_spring_broken"]
CALIBRATE = ("pilot.DN1", "feedback_spring.Kf", "armature.Ka")
TS = jnp.linspace(0.0, 0.008, 81)
NOISE = {"x_v": 0.3e-6, "Q_L": 2e-7}
STEP = Step(4e-3, start=1e-3)


class JetOff(FlapperNozzle):
    """Variant: no jet-momentum force on the flapper (the stops only)."""

    def torque(self, P1, P2, theta, omega, Pr):
        r = self.r_flapper
        return r * smooth_stop_force(r * theta, r * omega, self.xf0, self.k_contact, self.c_contact, self.contact_width)


class FaceHeld(FlapperNozzle):
    """Variant: nozzle 1's face area held at its nominal size (nozzle 2's) when it clogs."""

    def torque(self, P1, P2, theta, omega, Pr):
        return super(FaceHeld, dataclasses.replace(self, DN1=self.DN2)).torque(P1, P2, theta, omega, Pr)


def variant(p, kind):
    if kind == "cdf":
        return P.replace(p, "pilot.Cdf", P.get(p, "pilot.Cdf") * 1.1)
    cls = {"jet": JetOff, "face": FaceHeld}[kind]
    return dataclasses.replace(p, pilot=cls(**{f.name: getattr(p.pilot, f.name) for f in dataclasses.fields(p.pilot)}))


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


_CLEAN = {}


def record(valve, params, key, seed):
    """A bench record of ``params`` (cached noise-free per ``key``) with noise draw ``seed``."""
    if key not in _CLEAN:
        x0 = operating_point(valve, params, {"current": 0.0}).x
        r = jaxsv.simulate(valve, params, STEP, TS, x0=x0, settings=fit_settings())
        _CLEAN[key] = {k: np.asarray(r[k]) for k in NOISE}
    rng = np.random.default_rng(seed)
    meas = {k: jnp.asarray(v + NOISE[k] * rng.standard_normal(v.shape)) for k, v in _CLEAN[key].items()}
    return TimeDomain(valve, {"current": STEP}, TS, meas, dict(NOISE))


@pytest.fixture(scope="module")
def baselines(valve, moog31):
    """Per variant, the as-built valve calibrated on a healthy record of the test (on first use:
    the default run calibrates only the jet-less variant, the extended tier the others too)."""

    @functools.cache
    def calibrated(kind):
        return calibrate_baseline(valve, moog31, [record(valve, variant(moog31, kind), kind, 100)], calibrate=CALIBRATE)

    return calibrated


def test_without_a_baseline_a_misfitting_model_is_reported_as_such(valve, moog31):
    d = diagnose(valve, moog31, [record(valve, variant(moog31, "jet"), "jet", 1)], faults=FAULTS)
    assert d.misfit and d.chi2_dof > 2.0 and misfits(d.chi2_dof * d.dof, d.dof), d.report()
    assert d.conclusion().startswith("the model does not explain these data to the noise level: chi2/dof = "), d.report()
    assert "scaled covariance" in d.model_error and d.scale2 == pytest.approx(d.chi2_dof)
    for h in d.hypotheses:  # intervals inflated by sqrt(chi2/dof); 'does not explain' has none
        for e in h.estimates:
            assert not e.physical or e.at_bound or e.ci95[1] - e.ci95[0] > 0, e.text()
            assert e.physical or "does not explain the data" in e.text()


# the variants beyond the jet-less one (each its own calibration): extended tier
@pytest.mark.parametrize("kind", ["jet", pytest.param("cdf", marks=pytest.mark.extended)])
def test_healthy_records_read_no_fault_with_a_healthy_baseline(valve, moog31, baselines, kind):
    d = diagnose(valve, moog31, [record(valve, variant(moog31, kind), kind, 2)], faults=FAULTS, baseline=baselines(kind))
    assert not d.fault_found, d.report()
    assert d.conclusion().splitlines()[-1].startswith("no fault"), d.report()
    assert all(h.explains or h.posterior < d.get("no fault").posterior for h in d.hypotheses)


@pytest.mark.parametrize("kind, fault, magnitude", [
    # the variants beyond the jet-less one (each its own calibration): extended tier
    pytest.param("face", "nozzle_clog_left", 0.25, marks=pytest.mark.extended),
    pytest.param("cdf", "feedback_spring_loss", 0.3, marks=pytest.mark.extended),
    ("jet", "nozzle_clog_left", 0.2),
])
def test_faulted_records_rank_the_true_fault_first_or_in_its_group(valve, moog31, baselines, kind, fault, magnitude):
    truth = jaxsv.apply_fault(variant(moog31, kind), fault, magnitude)
    d = diagnose(valve, moog31, [record(valve, truth, (kind, fault), 3)], faults=FAULTS, baseline=baselines(kind))
    assert d.fault_found, d.report()
    assert d.best.name == fault or fault in [h.name for h in d.group], d.report()
    e = d.get(fault).estimates[0]
    assert e.physical and (e.ci95[0] <= magnitude <= e.ci95[1] or d.misfit), d.report()
    if d.misfit:  # said, with the numbers
        assert d.conclusion().startswith("the model does not explain "), d.report()


@pytest.mark.extended  # ten noise draws; one draw per variant in test_faulted_records_rank_...
def test_intervals_cover_the_truth_over_noise_draws_or_the_model_misfit_is_reported(valve, moog31, baselines):
    """Ten noise draws of a 20 % loss of the feedback spring on the jet-less variant, relative to
    its calibrated baseline: each interval covers the truth, or its report says the model
    misfits (then its intervals are scaled, and the coverage is not promised)."""
    truth = jaxsv.apply_fault(variant(moog31, "jet"), "feedback_spring_loss", 0.2)
    ok = []
    for seed in range(10):
        d = diagnose(valve, moog31, [record(valve, truth, "jet-spring", 10 + seed)], faults=FAULTS, baseline=baselines("jet"))
        e = d.get("feedback_spring_loss").estimates[0]
        ok.append(d.misfit or e.ci95[0] <= 0.2 <= e.ci95[1])
    assert np.mean(ok) >= 0.9, ok


@pytest.mark.extended  # choose_calibration's search; the calibrated baseline itself is built in the default run
def test_calibration_parameters_are_chosen_by_identifiability(valve, moog31):
    """A parameter the step cannot see is not chosen: the spool's stroke limit, far beyond a 4 mA
    step's travel, against the nozzle diameter that sets the null."""
    chosen = choose_calibration(moog31, [record(valve, moog31, "healthy", 0)], ["spool.xv_max", "pilot.DN1"])
    assert chosen == ["pilot.DN1"]
