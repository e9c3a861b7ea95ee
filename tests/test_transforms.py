"""jit, vmap and grad through simulate: equal to eager runs, loops and finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv import parameters as P
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

TS = jnp.linspace(0.0, 0.01, 41)
TIGHT = jaxsv.SolverSettings(rtol=1e-10, atol=1e-12)
FREE = ["feedback_spring.Kf", "spool.Bv", "armature.Ka", "pilot.xf0", "torque_motor.M0", "spool.Mv"]


def test_jit_equals_eager(moog31, open_loop):
    """Equal to the solver's tolerance (the compiled programs differ in rounding, and adaptive
    steps amplify rounding to the tolerance level; nothing larger)."""
    eager = jaxsv.simulate(open_loop, moog31, Step(2.5, start=1e-3), TS, settings=TIGHT)
    jitted = jax.jit(lambda p: jaxsv.simulate(open_loop, p, Step(2.5, start=1e-3), TS, settings=TIGHT).states)(moog31)
    scale = open_loop.state_scales(moog31)
    np.testing.assert_allclose(jitted / scale, eager.states / scale, rtol=0, atol=1e-8)


def test_vmap_equals_loop(moog31, open_loop):
    """Each point keeps its own adaptive steps; equal to the tolerance, as for jit."""
    kf = jnp.array([800.0, 2500.0, 4000.0])
    batch = jax.vmap(lambda k: P.replace(moog31, "feedback_spring.Kf", k))(kf)
    res = jaxsv.simulate_batch(open_loop, batch, Step(2.5, start=1e-3), TS, settings=TIGHT)
    assert res.states.shape == (3, TS.size, len(open_loop.state_names))
    assert bool(jnp.all(res.ok))
    scale = open_loop.state_scales(moog31)
    for i, k in enumerate(kf):
        single = jaxsv.simulate(open_loop, P.replace(moog31, "feedback_spring.Kf", k), Step(2.5, start=1e-3), TS, settings=TIGHT)
        np.testing.assert_allclose(res.states[i] / scale, single.states / scale, rtol=0, atol=1e-8)
        assert int(res.num_steps[i]) == pytest.approx(int(single.num_steps), rel=0.02)


def _loss(theta, moog31, system, settings):
    p = moog31
    for n, v in zip(FREE, theta):
        p = P.replace(p, n, v)
    r = jaxsv.simulate(system, p, Step(0.5, start=1e-3), TS, settings=settings)
    return jnp.sum((r["x_p"] / 1e-4) ** 2) + jnp.sum((r["x_v"] / 1e-5) ** 2)


@pytest.fixture(scope="module")
def fd_gradient(moog31, closed_loop):
    """Fourth-order central differences at a step of 1 % (truncation ~1e-8) of a solve at
    rtol 1e-12 (the adaptive-step noise divided by the step stays below 1e-7)."""
    theta = jnp.array([float(P.get(moog31, n)) for n in FREE])
    f = jax.jit(lambda th: _loss(th, moog31, closed_loop, jaxsv.SolverSettings(rtol=1e-12, atol=1e-14)))
    g = []
    for i in range(len(FREE)):
        h = float(theta[i]) * 1e-2
        e = jnp.zeros_like(theta).at[i].set(h)
        g.append((-f(theta + 2 * e) + 8 * f(theta + e) - 8 * f(theta - e) + f(theta - 2 * e)) / (12 * h))
    return theta, np.array(g)


# checkpointed reverse mode is diffrax's own (the default adjoint elsewhere): extended tier
@pytest.mark.parametrize("mode", ["forward", pytest.param("checkpoint", marks=pytest.mark.extended), "sensitivity", "discrete"])
def test_gradients_match_finite_differences(moog31, closed_loop, fd_gradient, mode):
    """Forward mode by jacfwd; reverse mode by grad (for "sensitivity": the transpose of its
    forward sensitivities; "discrete": the adjoint of the steps, across the step input's jump
    time, where the solver restarts)."""
    theta, g_fd = fd_gradient
    settings = jaxsv.SolverSettings(rtol=1e-10, atol=1e-12, adjoint=mode)
    # the exact derivative of the discrete solution (step sizes held fixed, as diffrax does)
    loss = lambda th: _loss(th, moog31, closed_loop, settings)
    g = jax.jacfwd(loss)(theta) if mode == "forward" else jax.grad(loss)(theta)
    np.testing.assert_allclose(g, g_fd, rtol=5e-6)


@pytest.mark.extended  # the tangent-linear model against finite differences from a transient start runs in the default run
def test_variational_equations_from_an_operating_point_match_finite_differences(moog31):
    """adjoint="sensitivity" integrates d x / d p and d x / d x0 (here an operating point that
    itself depends on the parameters) beside the state; vmapped, as a multi-start fit
    evaluates its Jacobians, each row is its own problem. (Against forward-mode autodiff
    through the solver: bitwise equal from rest, within 7e-8 of each column's largest entry
    from an operating point at rtol 1e-9; measured, not tested here to save a compilation.)"""
    from jaxsv.analysis import operating_point

    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    ts = jnp.linspace(0.0, 4e-3, 21)
    names = ["feedback_spring.Kf", "pilot.xf0", "supply.temperature"]
    settings = jaxsv.SolverSettings(rtol=1e-10, atol=1e-12, adjoint="sensitivity")

    def outputs(theta):
        p = moog31
        for n, v in zip(names, theta):
            p = P.replace(p, n, v)
        x0 = operating_point(system, p, {"current": 1e-3}, throw=False).x
        r = jaxsv.simulate(system, p, Step(3e-3, start=1e-3, offset=1e-3), ts, x0=x0, settings=settings)
        return jnp.stack([r["x_v"], r["Q_L"]])

    theta = jnp.array([float(P.get(moog31, n)) for n in names])
    J = jax.jit(jax.vmap(jax.jacfwd(outputs)))(jnp.stack([theta, theta * 1.05]))
    f = jax.jit(outputs)
    h = theta * 1e-4
    J_fd = jnp.stack([(f(theta.at[i].add(h[i])) - f(theta.at[i].add(-h[i]))) / (2 * h[i]) for i in range(len(names))], axis=-1)
    scale = jnp.max(jnp.abs(J_fd), axis=(0, 1))
    assert bool(jnp.all(scale > 0))
    np.testing.assert_allclose(J[0] / scale, J_fd / scale, rtol=0, atol=2e-5)
    assert float(jnp.max(jnp.abs(J[1] - J[0]) / scale)) > 1e-3  # the other row: other parameters, other sensitivities


def test_variational_equations_refuse_derivatives_of_the_input(moog31, open_loop):
    settings = jaxsv.SolverSettings(adjoint="sensitivity")

    def final_spool(amplitude):
        return jaxsv.simulate(open_loop, moog31, Step(amplitude, start=1e-3), TS, settings=settings)["x_v"][-1]

    with pytest.raises(ValueError, match="parameters and x0 only"):
        jax.grad(final_spool)(2.5)


@pytest.mark.extended  # batched; the discrete adjoint against finite differences is test_gradients_match_finite_differences[discrete]
def test_discrete_adjoint_equals_reverse_mode_through_the_solver_in_a_batch(moog31, open_loop):
    """adjoint="discrete" against autodiff through diffrax's steps, vmapped over two parameter
    sets (each its own step sequence): the derivatives with respect to a parameter, the input's
    amplitude and x0 agree to rounding, as the same derivative of the same discrete solution."""
    ts = jnp.linspace(0.0, 4e-3, 17)

    def loss(kf, amplitude, x0, adjoint):
        p = P.replace(moog31, "feedback_spring.Kf", kf)
        settings = jaxsv.SolverSettings(rtol=1e-8, atol=1e-10, adjoint=adjoint, max_steps=20_000)
        r = jaxsv.simulate(open_loop, p, Step(amplitude, start=1e-3), ts, x0=x0, settings=settings)
        return jnp.sum((r["x_v"] / 1e-5) ** 2) + jnp.sum((r["P1"] / 1e6) ** 2)

    kf, amplitude = jnp.array([2500.0, 1500.0]), jnp.array([2.5, 1.0])
    x0 = jnp.stack([open_loop.initial_state(moog31)] * 2)
    grads = {a: jax.jit(jax.vmap(jax.grad(lambda k, u, x, a=a: loss(k, u, x, a), argnums=(0, 1, 2))))(kf, amplitude, x0)
             for a in ("discrete", "checkpoint")}
    for g, ref in zip(grads["discrete"], grads["checkpoint"]):
        assert float(jnp.max(jnp.abs(ref))) > 0
        np.testing.assert_allclose(g, ref, rtol=1e-9, atol=1e-9 * float(jnp.max(jnp.abs(ref))))
    assert float(jnp.abs(grads["discrete"][0][0] / grads["discrete"][0][1] - 1)) > 0.1  # two different problems


def test_discrete_adjoint_refuses_what_it_cannot_differentiate(moog31, open_loop):
    def final_spool(t_end, solver):
        settings = jaxsv.SolverSettings(solver=solver, adjoint="discrete")
        return jaxsv.simulate(open_loop, moog31, Step(2.5, start=1e-3), jnp.stack([0.0, t_end]), settings=settings)["x_v"][-1]

    with pytest.raises(ValueError, match="explicit Runge-Kutta solver"):
        jax.grad(final_spool)(0.01, "kvaerno5")
    with pytest.raises(ValueError, match="not the output times"):
        jax.grad(final_spool)(0.01, "tsit5")


def test_tangent_linear_model_stays_accurate_through_stiff_coulomb_friction(moog31):
    """adjoint="tangent" with 2 N of slide binding (Coulomb friction smoothed over 1e-4 m/s):
    the explicit solver keeps the state bounded only by its error control, and forward mode
    through its steps gave d x_v / d F_c of 3e22 m/N here (measured; central differences:
    1.6e-6). The tangent under error control matches central differences, along two
    directions of one vmap(jvp), each its own solve: the fault magnitude (through the
    operating point too) and the step amplitude (an input's parameter)."""
    from jaxsv.analysis import operating_point

    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    ts = jnp.linspace(0.0, 0.01, 41)
    settings = jaxsv.SolverSettings(rtol=1e-8, atol=1e-10, adjoint="tangent")

    def spool(theta):
        p = jaxsv.apply_fault(moog31, "slide_binding", theta[0])
        x0 = operating_point(system, p, {"current": 0.0}, throw=False).x
        return jaxsv.simulate(system, p, Step(theta[1], start=1e-3), ts, x0=x0, settings=settings)["x_v"]

    theta = jnp.array([2.0, 4e-3])
    y, J = jax.jit(jax.vmap(lambda d: jax.jvp(spool, (theta,), (d,)), out_axes=(0, -1)))(jnp.eye(2))
    f = jax.jit(spool)
    h = jnp.array([1e-3, 1e-6])
    J_fd = jnp.stack([(f(theta.at[i].add(h[i])) - f(theta.at[i].add(-h[i]))) / (2 * h[i]) for i in range(2)], axis=-1)
    scale = jnp.max(jnp.abs(J_fd), axis=0)
    np.testing.assert_allclose(J / scale, J_fd / scale, rtol=0, atol=1e-4)
    np.testing.assert_allclose(y[0], f(theta), rtol=0, atol=1e-9)  # the primal: the state's own solve, within tolerance


def test_second_call_with_new_values_does_not_recompile(moog31):
    traces = []

    class Counting(jaxsv.OpenLoop):
        def rhs(self, t, x, u, params):
            traces.append(1)
            return super().rhs(t, x, u, params)

    system = Counting(jaxsv.TwoStageValve())
    jaxsv.simulate(system, moog31, Step(2.5, start=1e-3), TS)
    n = len(traces)
    assert n > 0
    p2 = P.replace(moog31, "spool.Mv", 3e-3)
    jaxsv.simulate(system, p2, Step(1.0, start=2e-3), TS, settings=jaxsv.SolverSettings(rtol=1e-7))
    assert len(traces) == n, "new parameter, input and tolerance values must not retrace"


def test_fault_magnitude_gradient_is_finite_and_signed(moog31, open_loop):
    """d(null spool position)/d(clog fraction) by reverse mode: positive (the null shifts +)."""
    def null_shift(m):
        p = jaxsv.apply_fault(moog31, "nozzle_clog_left", m)
        return jaxsv.simulate(open_loop, p, Step(0.0), TS).outputs["x_v"][-1]

    g = jax.grad(null_shift)(0.1)
    assert np.isfinite(g) and g > 0
