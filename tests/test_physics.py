"""Closed-form checks of the shared physics primitives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special

from jaxsv import physics

RHO, NU, CD, RE = 850.0, 14e-6, 0.61, 12.0
AREA, DH = 2e-6, 3e-4
P_CR = 0.5 * RHO * (RE * NU / (CD * DH)) ** 2  # transition pressure of this orifice [Pa]


def turbulent(dp):
    return CD * AREA * np.sqrt(2.0 * np.abs(dp) / RHO) * np.sign(dp)


def q(dp):
    return physics.orifice_flow(CD, AREA, DH, dp, RHO, NU, RE)


@pytest.mark.parametrize("dp", [1e5, 1e6, 1e7, -3e6])
def test_orifice_is_turbulent_law_away_from_zero(dp):
    assert abs(dp) > 100 * P_CR
    np.testing.assert_allclose(q(dp), turbulent(dp), rtol=1e-4)


def test_orifice_is_smooth_through_zero():
    g = jax.grad(q)
    laminar_slope = CD * AREA * np.sqrt(2.0 / RHO) / np.sqrt(P_CR)
    np.testing.assert_allclose(g(0.0), laminar_slope, rtol=1e-12)
    # continuous derivative across zero, finite second derivative
    np.testing.assert_allclose(g(1e-3 * P_CR), g(-1e-3 * P_CR), rtol=1e-5)
    assert np.isfinite(jax.grad(g)(0.0)) and np.isfinite(jax.grad(g)(1e-6))
    assert q(0.0) == 0.0 and q(P_CR) > 0 > q(-P_CR)


def test_orifice_gradients_finite_when_closed():
    """A closing orifice (area and hydraulic diameter -> 0) gives zero flow and finite gradients."""
    f = lambda a, dh, dp: physics.orifice_flow(CD, a, dh, dp, RHO, NU, RE)
    grads = jax.grad(f, argnums=(0, 1, 2))(0.0, 0.0, 1e7)
    assert f(0.0, 0.0, 1e7) == 0.0
    assert all(np.isfinite(g) for g in grads)
    grads = jax.grad(f, argnums=(0, 1, 2))(0.0, 0.0, 0.0)
    assert all(np.isfinite(g) for g in grads)


def test_smooth_pos_and_friction_limits():
    w = 1e-6
    np.testing.assert_allclose(physics.smooth_pos(1e-4, w), 1e-4, rtol=1e-12)
    assert physics.smooth_pos(-1e-4, w) < 1e-40
    np.testing.assert_allclose(physics.smooth_pos(0.0, w), w * np.log(2.0))
    np.testing.assert_allclose(physics.coulomb_friction(1.0, 5.0, 1e-4), -5.0)
    assert np.isfinite(jax.grad(physics.coulomb_friction)(0.0, 5.0, 1e-4))


def test_smooth_pos_is_its_softplus_definition_with_exact_derivatives():
    """``smooth_pos`` equals ``width * logaddexp(x / width, 0)`` from deep below to far above its
    width (no overflow at ``|x / width| = 1e3``); its first and second derivatives are the
    logistic and ``logistic (1 - logistic) / width``, also at ``x = 0`` exactly (where autodiff
    through ``|x|`` and ``max`` would give a second derivative of 0)."""
    w = 1e-6
    x = jnp.concatenate([w * jnp.linspace(-40.0, 40.0, 801), jnp.asarray([-1e-3, 1e-3, 0.0])])
    np.testing.assert_allclose(physics.smooth_pos(x, w), w * jnp.logaddexp(x / w, 0.0), rtol=1e-14, atol=1e-30)
    d1 = jax.vmap(jax.grad(lambda xx: physics.smooth_pos(xx, w)))(x)
    d2 = jax.vmap(jax.grad(jax.grad(lambda xx: physics.smooth_pos(xx, w))))(x)
    logistic = scipy.special.expit(np.asarray(x) / w)  # 1 / (1 + exp(-x / w)), without overflow
    np.testing.assert_allclose(d1, logistic, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(d2, logistic * (1.0 - logistic) / w, rtol=1e-12, atol=1e-300)
    assert float(d2[-1]) == pytest.approx(0.25 / w, rel=1e-14)
    dw = jax.grad(physics.smooth_pos, argnums=1)(2e-6, w)  # in the width too: softplus(s) - s logistic(s)
    s = 2.0
    assert float(dw) == pytest.approx(np.log1p(np.exp(s)) - s / (1.0 + np.exp(-s)), rel=1e-13)


def test_stop_force_engages_only_beyond_the_stop():
    k, c, w, xm = 1e7, 100.0, 1e-6, 3e-4
    f = lambda x, v: physics.smooth_stop_force(x, v, xm, k, c, w)
    assert abs(f(0.0, 0.1)) < 1e-30
    np.testing.assert_allclose(f(xm + 1e-5, 0.0), -k * 1e-5, rtol=1e-3)
    np.testing.assert_allclose(f(-xm - 1e-5, 0.0), k * 1e-5, rtol=1e-3)
    np.testing.assert_allclose(f(xm + 1e-4, 0.2), -k * 1e-4 - c * 0.2, rtol=1e-3)
    gx, gv = jax.grad(f, argnums=(0, 1))(xm, 0.0)
    assert np.isfinite(gx) and np.isfinite(gv)


def test_stop_force_is_the_documented_softplus_penalty_and_logistic_damper():
    """The stop's shared-exponential form equals its definition, written with logaddexp, from
    far inside the stroke to deep in the stop (no overflow at |z| = 1e3), and so does its
    derivative."""
    k, c, w, xm = 1e7, 100.0, 1e-6, 3e-4
    x = jnp.concatenate([jnp.linspace(-xm - 1e-3, xm + 1e-3, 2001), xm + w * jnp.linspace(-40.0, 40.0, 801)])
    v = 0.05

    def definition(x, v):
        pen = w * jnp.logaddexp(jnp.stack([(x - xm) / w, (-x - xm) / w]), 0.0)
        weights = jnp.exp(-jnp.logaddexp(0.0, jnp.stack([-(x - xm) / w, (x + xm) / w])))
        return -k * (pen[0] - pen[1]) - c * v * (weights[0] + weights[1])

    f = physics.smooth_stop_force
    np.testing.assert_allclose(f(x, v, xm, k, c, w), definition(x, v), rtol=1e-13, atol=1e-13 * k * w)
    gx = jax.vmap(jax.grad(lambda xx: f(xx, v, xm, k, c, w)))(x)
    np.testing.assert_allclose(gx, jax.vmap(jax.grad(lambda xx: definition(xx, v)))(x), rtol=1e-12, atol=1e-12 * k)


def test_fourth_roots_of_the_orifice_laws():
    """The transition laws' fourth roots (two square roots) equal ``** 0.25``."""
    dp = jnp.concatenate([-jnp.logspace(-2, 8, 200), jnp.logspace(-2, 8, 200)])
    c = 0.5 * RHO * (RE * NU / CD) ** 2
    expected = CD * AREA * jnp.sqrt(2.0 / RHO) * dp * DH / (dp * dp * DH**4 + c * c) ** 0.25
    np.testing.assert_allclose(q(dp), expected, rtol=1e-14)
    np.testing.assert_allclose(physics.resistance_flow(2e9, 3e13, dp, 1e8), dp / (1e8 + 2e9 * (1 + (3e13 * dp / 4e18) ** 2) ** 0.25),
                               rtol=1e-14)


def test_chamber_pressure_rate_is_continuity():
    assert physics.chamber_pressure_rate(1.5e9, 1e-6, 2e-6, 0.5e-6) == pytest.approx(1.5e9 / 1e-6 * 1.5e-6)


def test_laminar_gap_flow_is_poiseuille():
    w, c, L, dp, mu = 0.01, 2e-6, 1e-3, 1e7, 0.012
    assert physics.laminar_gap_flow(w, c, L, dp, mu) == pytest.approx(w * c**3 * dp / (12 * mu * L))


def test_smooth_abs_and_sign():
    assert physics.smooth_abs(0.0, 1.0) == 0.0
    np.testing.assert_allclose(physics.smooth_abs(-1e3, 1.0), 1e3 - 1.0, rtol=1e-6)
    np.testing.assert_allclose(physics.smooth_sign(jnp.array([-1.0, 1.0]), 1e-3), [-1.0, 1.0])
