"""Stepped-sine (bench-like) nonlinear frequency response, jaxsv.analysis.swept_sine.

The open-loop, current-driven moog31 valve: at 10 uA the spool moves +-0.3 um, far inside every
nonlinearity, and the response must be the linearised Bode; at 20 mA the linear spool amplitude
would be 0.6 mm, twice the stop at xv_max = 0.31 mm, so the response must saturate and distort.
One compiled sweep per configuration (module fixtures); frequencies 20-400 Hz keep the lockstep
cost low (the lowest frequency's run, 3 periods = 0.15 s, sets it).
"""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.analysis import bode, linearize, operating_point
from jaxsv.analysis.operating_point import constant_inputs
from jaxsv.analysis.swept_sine import SineResponse, _finish, _fit, _prepare, _unwrap_deg, stepped_sine

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

F = jnp.array([20.0, 50.0, 100.0, 200.0, 400.0])  # Hz
AMPS = jnp.array([1e-5, 5e-3, 2e-2])  # A: linear, mildly nonlinear, spool on its stops

# small-signal agreement with the linearisation (measured: 3e-5 dB, 1e-4 deg; the numerical
# error of rtol 1e-6 Tsit5 plus the e^-10 settling residue is below 1e-3 dB)
TOL_DB, TOL_DEG = 0.01, 0.05


@pytest.fixture(scope="module")
def p():
    return jaxsv.load_params("moog31")


@pytest.fixture(scope="module")
def ol():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def sweep(ol, p) -> SineResponse:
    """Three amplitudes with the default settings: one compile, three calls ('loop')."""
    return stepped_sine(ol, p, F, AMPS, input="current", output="x_v")


@pytest.fixture(scope="module")
def lin(ol, p):
    op = operating_point(ol, p, {"current": 0.0})
    return bode(linearize(ol, p, op, inputs=["current"], outputs=["x_v"]), F)


def test_small_amplitude_matches_linear_bode(sweep, lin):
    assert sweep.magnitude_dB.shape == (3, 5) and bool(np.all(sweep.ok))
    dmag = np.asarray(sweep.magnitude_dB[0] - lin.magnitude_dB)
    dph = np.asarray(sweep.phase_deg[0] - lin.phase_deg)
    assert np.max(np.abs(dmag)) < TOL_DB, dmag
    assert np.max(np.abs(dph)) < TOL_DEG, dph
    # absolute gain [m/A] and the DC reference are the linear ones too
    np.testing.assert_allclose(np.asarray(sweep.gain0), np.asarray(lin.gain0), rtol=1e-9)
    np.testing.assert_allclose(np.asarray(sweep.magnitude_abs_dB[0]),
                               np.asarray(lin.magnitude_dB) + 20 * np.log10(abs(complex(lin.gain0))), atol=TOL_DB)
    # the phase falls through -45 deg in this band (the test would see a sign or time-origin error)
    assert lin.phase_deg[-1] < -45.0
    assert float(np.max(sweep.thd[0])) < 1e-4 and float(np.max(sweep.residual[0])) < 1e-3
    assert float(np.max(sweep.settle_error[0])) < 1e-3
    assert float(np.max(np.abs(sweep.mean_shift[0]))) < 1e-3 * 1e-5 * abs(complex(lin.gain0))


def test_departs_from_linear_as_amplitude_grows(sweep, lin, p):
    dev = np.abs(np.asarray(sweep.magnitude_dB - lin.magnitude_dB[None, :]))  # (amplitude, frequency)
    worst = dev.max(axis=1)
    assert worst[0] < TOL_DB < worst[1] < worst[2], worst
    thd = np.asarray(sweep.thd)
    assert np.all(thd[0] < thd[1]) and np.all(thd[1] < thd[2]), thd
    # 20 mA: linear spool amplitude 0.6 mm against the 0.31 mm stop: clipped, so the
    # fundamental is below the linear gain by > 3 dB at 20 Hz and at most that of a square wave
    # of amplitude xv_max (4/pi xv_max), the stop's compliance allowing 5 um more
    x_max = float(p.spool.xv_max)
    Y1 = np.asarray(sweep.harmonics[2, :, 0])
    assert dev[2, 0] > 3.0 and float(sweep.magnitude_dB[2, 0]) < -3.0
    assert np.all(Y1 < 4 / np.pi * (x_max + 5e-6)), Y1
    assert thd[2, 0] > 0.1
    # symmetric clipping: odd harmonics (3 f) dominate even ones (2 f), and no mean shift
    H = np.asarray(sweep.harmonics[2, 0])
    assert H[2] > 10 * H[1], H
    assert abs(float(sweep.mean_shift[2, 0])) < 1e-3 * Y1[0]


def test_vmapped_batch_equals_python_loop(ol, p, sweep):
    """The one-batch sweep against one call per frequency (amplitudes vmapped there)."""
    pick = jnp.array([0, 2])
    for i, f in enumerate(np.asarray(F)):
        one = stepped_sine(ol, p, jnp.array([f]), AMPS[pick], input="current", output="x_v", amplitudes="vmap")
        assert one.gain.shape == (2, 1) and bool(np.all(one.ok))
        got, ref = np.asarray(one.gain[:, 0]), np.asarray(sweep.gain[pick, i])
        # adaptive steps differ (a batch takes its own): two rtol 1e-6 solves agree to about their tolerance
        np.testing.assert_allclose(np.abs(got / ref - 1.0), 0.0, atol=1e-6, err_msg=f"{f} Hz")
        np.testing.assert_allclose(np.asarray(one.thd[:, 0]), np.asarray(sweep.thd[pick, i]), rtol=1e-5, atol=1e-6)  # 1e-6: their noise floor


def test_failed_frequencies_are_flagged(ol, p, sweep):
    steps = np.asarray(sweep.num_steps[0])  # decreasing with frequency: the long low-f runs
    assert np.all(np.diff(steps) < 0), steps
    cap = int(steps[1] + steps[2]) // 2  # 20 and 50 Hz need more, 100-400 Hz fewer
    r = stepped_sine(ol, p, F, AMPS[0], input="current", output="x_v",
                     settings=jaxsv.SolverSettings(max_steps=cap))  # does not raise
    ok = np.asarray(r.ok)
    np.testing.assert_array_equal(ok, steps < cap)
    assert ok.tolist() == [False, False, True, True, True]
    for field in (r.magnitude_dB, r.phase_deg, r.gain, r.thd, r.mean_shift, r.residual):
        assert np.all(np.isnan(np.asarray(field)[~ok]))  # never numbers that look like data
    # the frequencies that finished are unaffected, the unwrapped phase included
    np.testing.assert_allclose(np.asarray(r.magnitude_dB)[ok], np.asarray(sweep.magnitude_dB[0])[ok], atol=1e-9)
    np.testing.assert_allclose(np.asarray(r.phase_deg)[ok], np.asarray(sweep.phase_deg[0])[ok], atol=1e-7)


def test_fit_recovers_a_known_periodic_signal():
    f, spp, n = 37.0, 32, 3
    t = 0.0123 + jnp.arange(n * spp) / (f * spp)
    w = 2 * np.pi * f
    y = 2.0 * jnp.sin(w * t) - 0.5 * jnp.cos(w * t) + 0.7 + 0.1 * jnp.sin(3 * w * t + 0.3)
    Y1, c, Yk, thd, res, settle, finite = _fit(t, y, f, spp, n, 5)
    np.testing.assert_allclose(complex(Y1), 2.0 - 0.5j, atol=1e-12)
    np.testing.assert_allclose(float(c), 0.7, atol=1e-12)
    np.testing.assert_allclose(np.asarray(Yk), [np.hypot(2.0, 0.5), 0, 0.1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(float(thd), 0.1 / np.hypot(2.0, 0.5), rtol=1e-10)
    np.testing.assert_allclose(float(res), 0.1 / np.hypot(2.0, 0.5), rtol=1e-10)  # rms ratio of the 3f part
    assert float(settle) < 1e-12 and bool(finite)
    assert not bool(_fit(t, y.at[5].set(jnp.inf), f, spp, n, 5)[-1])


def test_phase_unwrap_skips_failed_and_gain0_fallback():
    ang = jnp.deg2rad(jnp.array([-10.0, -100.0, 170.0, 90.0, 20.0]))  # -190, -270, -340 unwrapped
    ok = jnp.array([True, True, False, True, True])
    ph = np.asarray(_unwrap_deg(ang, ok))
    np.testing.assert_allclose(ph[ok], [-10.0, -100.0, -270.0, -340.0], atol=1e-9)
    assert np.isnan(ph[2])
    ph = np.asarray(_unwrap_deg(ang + 4 * jnp.pi, ok.at[0].set(False)))  # first valid in [-180, 180]
    np.testing.assert_allclose(ph[[1, 3, 4]], [-100.0, -270.0, -340.0], atol=1e-9)
    raw = dict(gain=jnp.exp(1j * ang), mean_shift=jnp.zeros(5), thd=jnp.zeros(5), residual=jnp.zeros(5),
               settle_error=jnp.zeros(5), harmonics=jnp.ones((5, 2)), ok=ok, num_steps=jnp.ones(5, int),
               t_settle=jnp.ones(5), duration=jnp.ones(5))
    out = _finish(raw, jnp.asarray(-2.0 + 0j), jnp.asarray(True), 1.0)
    np.testing.assert_allclose(np.asarray(out["magnitude_dB"])[ok], -20 * np.log10(2.0), atol=1e-12)
    np.testing.assert_allclose(np.asarray(out["phase_deg"])[ok], [170.0, 80.0, -90.0, -160.0], atol=1e-9)
    out = _finish(raw, jnp.asarray(0.0 + 0j), jnp.asarray(False), 1.0)  # no DC reference
    assert np.all(np.isnan(np.asarray(out["magnitude_dB"])))
    np.testing.assert_allclose(np.asarray(out["magnitude_abs_dB"])[ok], 0.0, atol=1e-12)
    assert np.all(np.isnan(np.asarray(out["harmonics"])[~np.asarray(ok)]))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(freq_Hz=[50.0, 20.0]), "increasing"),
        (dict(amplitude=0.0), "amplitude"),
        (dict(input="voltage"), "unknown input"),
        (dict(output="x_p"), "unknown output"),
        (dict(measure_periods=1), "measure_periods"),
        (dict(samples_per_period=8, harmonics=5), "samples_per_period"),
        (dict(amplitudes="both", amplitude=[1e-3, 2e-3]), "amplitudes"),
        (dict(min_settle_s=0.0), "min_settle_s"),
    ],
)
def test_bad_arguments(ol, p, kw, match):
    args = dict(freq_Hz=[20.0, 50.0], amplitude=1e-3, input="current", output="x_v")
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        stepped_sine(ol, p, args.pop("freq_Hz"), args.pop("amplitude"), **args)


# --- closed loop (seed 000/001 servo actuator), the bench's reference input -------------------

FC = jnp.array([5.0, 10.0, 20.0, 50.0, 100.0])  # Hz
CL_SETTINGS = dict(rtol=1e-8, atol=1e-12)  # 10 uV moves the ram 50 nm: 2e-6 of its scale


@pytest.fixture(scope="module")
def cl_pair(p):
    cl = jaxsv.ClosedLoop(jaxsv.TwoStageValve())
    r = stepped_sine(cl, p, FC, jnp.array([1e-5, 15e-3]), input="reference", output="x_p",
                     settings=jaxsv.SolverSettings(max_steps=200_000, **CL_SETTINGS))
    # the operating point as stepped_sine found it (its compiled Newton solve, cached): an eager
    # operating_point of the 12-state loop would cost ~20 s of compilation here
    op = _prepare(cl, p, constant_inputs(cl, {"reference": 0.0}), None, "reference", "x_p")[0]
    assert bool(op.ok) and float(jnp.max(jnp.abs(op.x[:7] - cl.initial_state(p)[:7]) / cl.state_scales(p)[:7])) < 1e-3
    return r, bode(linearize(cl, p, op, inputs=["reference"], outputs=["x_p"]), FC)


def test_closed_loop_small_signal_and_bench_level(cl_pair):
    r, lin = cl_pair
    assert bool(np.all(r.ok))
    np.testing.assert_allclose(complex(r.gain0), 1 / 200.0, rtol=1e-6)  # 1 / K_lvdt [m/V]
    dmag = np.asarray(r.magnitude_dB - lin.magnitude_dB[None, :])
    dph = np.asarray(r.phase_deg - lin.phase_deg[None, :])
    assert np.max(np.abs(dmag[0])) < TOL_DB and np.max(np.abs(dph[0])) < TOL_DEG, (dmag[0], dph[0])
    assert lin.phase_deg[-1] < -150.0  # the band reaches the loop's phase crossover
    # at seed 001's 15 mV the spool leaves its null region (the rounded edges' null flow gain
    # differs from the open ports'), so the loop measured on the bench is not the null Bode: tens
    # of times the small-signal tolerance (0.38 dB with moog31's physical null region)
    assert np.max(np.abs(dmag[1])) > 20 * TOL_DB and float(np.max(r.thd[1])) > 10 * float(np.max(r.thd[0]))
