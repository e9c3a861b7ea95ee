"""Operating points, linearisation, transfer functions, frequency responses and metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxprs import equations

import jaxsv
from jaxsv import parameters as P
from jaxsv.analysis import (
    bode,
    frequency_response,
    linearize,
    operating_point,
    servo_metrics,
    simulate_linear,
    transfer_function,
)
from jaxsv.signals import Step


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def valve_lin(moog31, valve):
    op = operating_point(valve, moog31, 0.0)
    return op, linearize(valve, moog31, op, inputs=["current"], outputs=["x_v", "Q_L", "x_f"])


def test_operating_point_is_a_steady_state(moog31, valve):
    op = operating_point(valve, moog31, 3e-3)
    assert bool(op.ok)
    dx = valve.rhs(0.0, op.x, op.u, moog31) / valve.state_scales(moog31)
    assert float(jnp.max(jnp.abs(dx))) < 1e-6
    # and it is where a long simulation settles
    r = jaxsv.simulate(valve, moog31, Step(3e-3), jnp.linspace(0.0, 0.04, 5))
    np.testing.assert_allclose(op["x_v"], r["x_v"][-1], rtol=1e-6)


def _while_loops(jaxpr):
    """Every while loop of a jaxpr, nested ones included."""
    return [e for e in equations(jaxpr) if e.primitive.name == "while"]


def test_newton_iterations_carry_no_derivative(moog31, valve):
    """An operating point's derivative comes from its final Newton step alone: under ``jvp``
    (here by the supply pressure, which moves the rest state, so the start and the held
    target) the iteration loop is the primal's, with no tangent among its constants or its
    carry. A tangent there made every program that differentiates an operating point (each
    fit and diagnosis iteration) differentiate and batch the whole Newton loop."""

    def x_at(ps):
        return operating_point(valve, P.replace(moog31, "supply.pressure", ps), 1e-3).x

    ps = P.get(moog31, "supply.pressure")
    primal = [len(e.params["body_jaxpr"].jaxpr.invars) for e in _while_loops(jax.make_jaxpr(x_at)(ps).jaxpr)]
    tangent = [len(e.params["body_jaxpr"].jaxpr.invars) for e in _while_loops(jax.make_jaxpr(lambda s: jax.jvp(x_at, (s,), (1.0,)))(ps).jaxpr)]
    assert len(primal) == 1 and tangent == primal, (primal, tangent)


def test_closed_loop_operating_point_is_set_by_the_loop(moog31, closed_loop):
    op = operating_point(closed_loop, moog31, {"reference": 0.4})
    c = moog31.controller
    np.testing.assert_allclose(op["x_p"], float(c.K_i / c.K_p) * 0.4 / float(moog31.lvdt.K_lvdt), rtol=1e-6)
    np.testing.assert_allclose(op["e_p"], float(c.K_i / c.K_p) * 0.4, rtol=1e-6)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_free_ram_is_held_and_failure_is_reported(moog31):
    ram = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), jaxsv.ActuatorLoad())
    x0 = ram.initial_state(moog31).at[ram.state_names.index("x_p")].set(3e-3)
    op = operating_point(ram, moog31, 0.0, x0=x0)
    assert bool(op.ok) and float(op["x_p"]) == pytest.approx(3e-3)
    # without its feedback spring the valve's only steady state under current is the hard-over
    broken = jaxsv.apply_fault(moog31, "feedback_spring_loss", 1.0)
    valve = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    hard_over = operating_point(valve, broken, 2e-3)
    assert float(hard_over["x_v"]) > 0.99 * float(moog31.spool.xv_max)
    with pytest.raises(jaxsv.analysis.OperatingPointError, match="no steady state"):
        operating_point(valve, moog31, 5e-3, max_steps=1)
    assert not bool(operating_point(valve, moog31, 5e-3, max_steps=1, throw=False).ok)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_lvdt_linearisation_is_its_first_order_lag(moog31, closed_loop):
    op = operating_point(closed_loop, moog31, {"reference": 0.0})
    ss = linearize(closed_loop, moog31, op)
    n = ss.state_names
    tau, K = float(moog31.lvdt.tau), float(moog31.lvdt.K_lvdt)
    row = np.asarray(ss.A[n.index("e_p")])
    np.testing.assert_allclose(row[n.index("e_p")], -1.0 / tau, rtol=1e-12)
    np.testing.assert_allclose(row[n.index("x_p")], K / tau, rtol=1e-12)
    assert np.count_nonzero(row) == 2


def test_spool_linearisation_is_a_mass_spring_damper(moog31, valve, valve_lin):
    """The spool block of A: m x'' + B_v x' + K_f x = A_v (P1 - P2) (no flow forces in moog31)."""
    _, ss = valve_lin
    n = ss.state_names
    i, j, k = n.index("x_v"), n.index("v_v"), n.index("P1")
    sp, Kf = moog31.spool, float(moog31.feedback_spring.Kf)
    A = np.asarray(ss.A)
    np.testing.assert_allclose(A[j, i], -Kf / float(sp.Mv), rtol=1e-9)
    np.testing.assert_allclose(A[j, j], -float(sp.Bv) / float(sp.Mv), rtol=1e-9)
    np.testing.assert_allclose(A[j, k], float(sp.Av) / float(sp.Mv), rtol=1e-12)
    np.testing.assert_allclose(A[i, j], 1.0)
    # its transfer function from P1 to x_v, cut out of the model, is A_v / (M s^2 + B s + K)
    idx = np.array([i, j])
    sub = jaxsv.analysis.StateSpace(jnp.asarray(A[np.ix_(idx, idx)]), jnp.asarray(A[np.ix_(idx, [k])]), jnp.array([[1.0, 0.0]]),
                                    jnp.zeros((1, 1)), ss.scale[idx], ("x_v", "v_v"), ("P1",), ("x_v",), ("m",), ("Pa",))
    f = jnp.array([10.0, 1000.0, 8000.0])
    s = 2j * np.pi * np.asarray(f)
    analytic = float(sp.Av) / (float(sp.Mv) * s**2 + float(sp.Bv) * s + Kf)
    np.testing.assert_allclose(np.asarray(frequency_response(sub, f)), analytic, rtol=1e-10)


def test_transfer_function_structure_of_seed_001(moog31, valve, valve_lin):
    """Cantilever spring: (-b0 s + b1) / fifth order (relative degree 4); a spring on the spool
    instead: b0 = 0 (relative degree 5). Both reproduce the full model's response."""
    _, ss = valve_lin
    tf = transfer_function(ss, "current", "x_v")
    assert tf.order == 5 and tf.relative_degree == 4 and len(tf.cancelled) == 1
    c = tf.coefficients()
    assert float(c["b0"]) > 0 and float(c["b1"]) > 0
    f = jnp.array([5.0, 100.0, 700.0, 3000.0])
    direct = frequency_response(ss, f, "current", "x_v")
    np.testing.assert_allclose(np.asarray(jax.vmap(tf)(2j * jnp.pi * f)), np.asarray(direct), rtol=1e-9)
    p2 = P.replace(P.replace(moog31, "feedback_spring.Kf", 0.0), "spool.Ks", 6e5)
    ss2 = linearize(valve, p2, operating_point(valve, p2, 0.0), inputs=["current"], outputs=["x_v"])
    tf2 = transfer_function(ss2)
    assert tf2.order == 5 and tf2.relative_degree == 5 and float(tf2.coefficients()["b0"]) == 0.0
    np.testing.assert_allclose(np.asarray(jax.vmap(tf2)(2j * jnp.pi * f)), np.asarray(frequency_response(ss2, f)), rtol=1e-9)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_modal_equals_solve_and_metrics_are_consistent(valve_lin):
    _, ss = valve_lin
    f = jnp.logspace(0, 3.5, 120)
    np.testing.assert_allclose(frequency_response(ss, f, "current", "x_v", method="modal"),
                               frequency_response(ss, f, "current", "x_v"), rtol=1e-10)
    m = servo_metrics(ss, "current", "x_v")
    b = bode(ss, jnp.array([float(m.bandwidth_3dB_Hz), float(m.bandwidth_90deg_Hz)]), "current", "x_v")
    np.testing.assert_allclose(b.magnitude_dB[0], -3.0, atol=1e-6)
    np.testing.assert_allclose(b.phase_deg[1], -90.0, atol=1e-6)
    np.testing.assert_allclose(m.gain0, ss.siso("current", "x_v").dc_gain()[0, 0])
    assert 100.0 < float(m.bandwidth_3dB_Hz) < float(m.bandwidth_90deg_Hz)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_metric_gradient_matches_finite_differences(moog31, valve):
    def bw(kf):
        p = P.replace(moog31, "feedback_spring.Kf", kf)
        ss = linearize(valve, p, operating_point(valve, p, 0.0, throw=False), inputs=["current"], outputs=["x_v"])
        return servo_metrics(ss).bandwidth_3dB_Hz

    f = jax.jit(jax.value_and_grad(bw))  # one compiled program gives the gradient and the differences' values
    g = f(2500.0)[1]
    fd = (f(2510.0)[0] - f(2490.0)[0]) / 20.0
    np.testing.assert_allclose(g, fd, rtol=1e-4)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_linearised_closed_loop_step_matches_the_nonlinear_one(moog31, closed_loop):
    op = operating_point(closed_loop, moog31, {"reference": 0.0})
    ss = linearize(closed_loop, moog31, op, inputs=["reference"], outputs=["x_p", "x_v"])
    ts = jnp.linspace(0.0, 0.04, 401)
    ref = 1e-4  # 0.1 mV: the spool opens by a few nanometres, well inside its edge rounding
    _, y = simulate_linear(ss, ts, {"reference": jnp.where(ts >= 1e-3, ref, 0.0)})
    r = jaxsv.simulate(closed_loop, moog31, Step(ref, start=1e-3), ts, settings=jaxsv.SolverSettings(rtol=1e-9, atol=1e-11))
    # zero-order hold: the linear input switches at the sample after 1 ms; compare after it
    x_lin, x_nl = np.asarray(y[:, 0]), np.asarray(r["x_p"])
    late = np.asarray(ts) > 5e-3
    np.testing.assert_allclose(x_lin[late], x_nl[late], rtol=0, atol=1e-2 * np.max(np.abs(x_nl)))


def test_python_control_conversion_agrees(valve_lin):
    control = pytest.importorskip("control")
    _, ss = valve_lin
    sys_c = ss.to_control()
    f = np.array([10.0, 300.0, 2000.0])
    h_c = np.asarray([sys_c(2j * np.pi * fi)[0, 0] for fi in f])  # current -> x_v
    np.testing.assert_allclose(h_c, np.asarray(frequency_response(ss, f, "current", "x_v")), rtol=1e-8)
    assert list(sys_c.input_labels) == ["current"] and "x_v" in sys_c.output_labels
    del control
