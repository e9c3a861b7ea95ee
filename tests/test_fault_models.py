"""Linear fault models (seed 000 sec. 5.2) against finite differences of the right-hand side,
and the linear responses of Figs. 9-10 against the nonlinear model."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.analysis import linear_fault_model, operating_point, simulate_linear
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # linear fault models against finite differences of the nonlinear valve: compile-heavy (about 1 min): outside the fast tier


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="voltage"))


@pytest.fixture(scope="module")
def op(moog31, valve):
    return operating_point(valve, moog31, 0.0)


@pytest.mark.parametrize("fault", ["nozzle_clog_left", "feedback_spring_loss"])
def test_E_f_and_delta_A_equal_finite_differences(moog31, valve, op, fault):
    lfm = linear_fault_model(valve, moog31, op, fault, inputs=["voltage"], outputs=["x_v"])
    f = lambda x, m: np.asarray(valve.rhs(0.0, x, op.u, jaxsv.apply_fault(moog31, fault, m)))
    h = 1e-4
    E_fd = (f(op.x, h) - f(op.x, 0.0)) / h  # one-sided: magnitudes start at 0
    scale = np.asarray(valve.state_scales(moog31))
    np.testing.assert_allclose(np.asarray(lfm.E_f) / scale, E_fd / scale, rtol=1e-3, atol=1e-6 * np.max(np.abs(E_fd / scale)))
    # d2F/(dx df): finite differences in x of the E_f direction's change
    k = valve.state_names.index("theta")
    dx = 1e-7
    e = np.zeros(len(scale))
    e[k] = dx
    dA_col = ((f(op.x + e, h) - f(op.x, h)) - (f(op.x + e, 0.0) - f(op.x, 0.0))) / (h * dx)
    np.testing.assert_allclose(np.asarray(lfm.dA[:, k]) / scale, dA_col / scale, rtol=2e-2, atol=1e-4 * np.max(np.abs(dA_col / scale)))


def test_clogging_is_additive_and_the_broken_spring_multiplicative(moog31, valve, op):
    clog = linear_fault_model(valve, moog31, op, "nozzle_clog_left", inputs=["voltage"], outputs=["x_v"])
    spring = linear_fault_model(valve, moog31, op, "feedback_spring_loss", inputs=["voltage"], outputs=["x_v"])
    # at the null the spring is unloaded: a broken spring changes A, not the null
    scale = valve.state_scales(moog31)
    clog_effect = float(jnp.max(jnp.abs(clog.E_f / scale)))
    assert clog_effect > 0 and float(jnp.max(jnp.abs(spring.E_f / scale))) < 1e-9 * clog_effect
    assert float(jnp.max(jnp.abs(spring.dA))) > 0


def test_linear_clog_model_tracks_the_nonlinear_null_shift(moog31, valve, op):
    """Fig. 10: one nozzle clogged 20 %, additive model, open loop, no input."""
    lfm = linear_fault_model(valve, moog31, op, "nozzle_clog_left", inputs=["voltage"], outputs=["x_v"])
    ts = jnp.linspace(0.0, 0.03, 301)
    _, y = simulate_linear(lfm.ss, ts, {"voltage": jnp.zeros_like(ts)}, disturbance=lfm.E_f * 0.05)
    r = jaxsv.simulate(valve, jaxsv.apply_fault(moog31, "nozzle_clog_left", 0.05), Step(0.0), ts)
    np.testing.assert_allclose(float(y[-1, 0]), float(r["x_v"][-1]), rtol=0.05)  # linear in the clog to 5 % at 5 %
