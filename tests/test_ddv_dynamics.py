"""Seed 003's dynamic trends of the direct-drive valve (jaxsv.valves.ddv_dynamics), each one
vmapped batch with the paper's value inside a tolerance band; the friction's hysteresis,
presliding stiffness and breakaway against their closed forms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.valves import ddv_dynamics as D

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ddv():
    return jaxsv.load_params("ddv")


@pytest.fixture(scope="module")
def normal_and_two_shorts(ddv):
    return D.with_total_shorts(ddv, (0, 2))


def _responses(test, batch, freqs):
    ratio, phase, ok = D.sine_response(test, batch, freqs)
    assert bool(jnp.all(ok))
    return np.asarray(ratio), np.asarray(phase)


def test_open_loop_bandwidth_halves_with_two_shorts(normal_and_two_shorts):
    # Fig. 8: ~5 Hz normal, ~2.5 Hz with two total shorts, at 20 % of i_max; lower asymptote
    f = np.array([0.3, 2.0, 3.5, 6.0])
    ratio, phase = _responses("open_loop", normal_and_two_shorts, f)
    normal, two = (D.valve_bandwidths(f, ratio[k], phase[k])[0] for k in range(2))
    assert 4.0 < normal < 7.0
    assert 0.4 < two / normal < 0.65
    assert ratio[1, 0] < 0.6 * ratio[0, 0]  # half the coils' force, and friction takes a larger share


def test_closed_loop_valve_bandwidth_and_gain_fall_with_two_shorts(normal_and_two_shorts):
    # Fig. 13: ~30 Hz normal, ~10 Hz with two shorts, low-frequency gain ~2 dB lower (10 % opening)
    f = np.array([1.0, 7.0, 13.0, 25.0, 40.0])
    ratio, phase = _responses("closed_loop", normal_and_two_shorts, f)
    normal, two = (D.valve_bandwidths(f, ratio[k], phase[k])[0] for k in range(2))
    assert 24.0 < normal < 40.0
    assert 0.2 < two / normal < 0.45
    assert -3.5 < 20 * np.log10(ratio[1, 0] / ratio[0, 0]) < -1.0


@pytest.mark.extended  # the actuator loop on top of the closed-loop valve tested in the default run
def test_actuator_bandwidth_falls_and_phase_lag_grows_with_two_shorts(normal_and_two_shorts):
    # Fig. 12: ~5 Hz at -45 deg normal, ~3 Hz with two shorts, ~40 deg more lag at 10 Hz (1 % stroke)
    f = np.array([1.0, 3.0, 5.0, 10.0])
    _, phase = _responses("actuator", normal_and_two_shorts, f)
    normal, two = (D.phase_bandwidth(f, phase[k]) for k in range(2))
    assert 3.5 < normal < 6.5
    assert 0.45 < two / normal < 0.85
    assert 20.0 < phase[0, -1] - phase[1, -1] < 60.0


FRICTION = (0.0, 1.0, 3.0)  # friction_increase of the hysteresis cases
FRACTION = 0.2  # of i_max on all coils: a peak force ~7.5 N against sliding forces of 1, 2, 4 N


@pytest.fixture(scope="module")
def friction_loops(ddv):
    """One 0.02 Hz loop per friction case: command i [A], x_v [m], force at null K_F M [N]."""
    batch = jax.vmap(lambda m: jaxsv.apply_fault(ddv, "friction_increase", m))(jnp.array(FRICTION))
    i, x, M, ok = D.hysteresis(batch, 0.02, FRACTION, samples=401)
    assert bool(jnp.all(ok))
    return np.asarray(i), np.asarray(x), float(ddv.motor.K_F) * np.asarray(M)


def test_hysteresis_area_positive_and_growing_with_friction(ddv, friction_loops):
    i, x, _ = friction_loops
    area = D.loop_area(i, x)
    assert np.all(area > 0) and np.all(np.diff(area) > 0)
    # where the loop slides through zero current, its width is 2 K_fr z_sl / (K_s - K_m)
    F_sl = float(ddv.friction.sliding_force) * (1.0 + np.array(FRICTION[:2]))
    expected = 2.0 * F_sl / float(ddv.spool.K_s - ddv.motor.K_m)
    np.testing.assert_allclose(D.hysteresis_width(i[:2], x[:2]), expected, rtol=0.15)


def test_presliding_stiffness_and_breakaway(ddv, friction_loops):
    _, x, F = friction_loops
    quarter = (x.shape[1] - 1) // 5  # the rising quarter period from rest
    F_sl = float(ddv.friction.sliding_force) * (1.0 + np.array(FRICTION))
    K_net = float(ddv.spool.K_s - ddv.motor.K_m)
    elastic = F / (K_net + float(ddv.friction.K_fr))  # the stiff contact carries the spool
    for k in range(len(FRICTION)):
        f, xs, xe = F[k, 1:quarter + 1], x[k, 1:quarter + 1], elastic[k, 1:quarter + 1]
        small = f < 0.4 * F_sl[k]  # inside the elastic band |z| < z_st = z_sl / 2
        assert small.sum() >= 1
        np.testing.assert_allclose(xs[small], xe[small], rtol=0.03)
        # breakaway (the spool at twice the contact's elastic displacement, interpolated): past
        # K_fr z_st, and by 1.05 K_fr z_sl, where sliding on K_s - K_m reaches twice that line
        F_break = np.interp(2.0, xs / xe, f)
        assert 0.5 * F_sl[k] < F_break < 1.1 * F_sl[k]
        # then it slides: at the top of the quarter the spring holds the force less the sliding force
        np.testing.assert_allclose(xs[-1], (f[-1] - F_sl[k]) / K_net, rtol=0.05)
