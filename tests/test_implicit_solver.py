"""jaxsv's implicit solvers (``jaxsv._solve._ForwardJacobianChord``): diffrax's Kvaerno methods
with the step's Jacobian materialised by ``jax.jacfwd`` give diffrax's own solution, step for
step, on a stiff problem, and the same Jacobian on a state that is a pytree."""

import diffrax
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import pytest

from jaxsv._solve import _SOLVERS, _ForwardJacobianChord


def _robertson(t, y, args):
    """Robertson's chemical kinetics (Hairer & Wanner, Solving ODEs II, sec. IV.1): rate
    constants spanning nine decades, the standard stiff test problem."""
    k1, k2, k3 = args
    y1, y2, y3 = y
    return jnp.stack([-k1 * y1 + k3 * y2 * y3, k1 * y1 - k2 * y2**2 - k3 * y2 * y3, k2 * y2**2])


def _solve(solver, args):
    return diffrax.diffeqsolve(
        diffrax.ODETerm(_robertson), solver, 0.0, 40.0, 1e-4, jnp.array([1.0, 0.0, 0.0]), args=args,
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, 40.0, 9)),
        stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-10), max_steps=100_000,
    )


@pytest.mark.parametrize("name", ["kvaerno3", "kvaerno5"])
def test_implicit_solvers_take_diffraxs_steps_on_a_stiff_problem(name):
    args = jnp.array([0.04, 3e7, 1e4])
    ours = jax.jit(lambda a: _solve(_SOLVERS[name](), a))(args)
    theirs = jax.jit(lambda a: _solve(getattr(diffrax, name.capitalize())(), a))(args)
    assert ours.result == diffrax.RESULTS.successful
    assert int(ours.stats["num_steps"]) == int(theirs.stats["num_steps"]) > 20
    assert int(ours.stats["num_rejected_steps"]) == int(theirs.stats["num_rejected_steps"])
    np.testing.assert_allclose(ours.ys, theirs.ys, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(jnp.sum(ours.ys, axis=1), 1.0, rtol=1e-7)  # mass is conserved


def test_the_jacobian_of_a_pytree_state_is_diffraxs():
    """On a state that is a tuple (as the tangent-linear model's (x, dx/dp) is), the materialised
    Jacobian equals the one diffrax's ``VeryChord`` linearises, column for column."""

    def stage(y, args):
        x, s = y
        return (jnp.sin(x) * args + s[:2].sum(), x[0] * x[1] * jnp.arange(1.0, 4.0) - s**3), None

    y = (jnp.array([0.3, -1.2]), jnp.array([0.5, 2.0, -0.7]))
    struct = jax.eval_shape(lambda: stage(y, 2.0)[0])
    kwargs = dict(options={}, f_struct=struct, aux_struct=None, tags=frozenset())
    ours = _ForwardJacobianChord(rtol=1e-8, atol=1e-10).init(stage, y, 2.0, **kwargs)
    theirs = diffrax.VeryChord(rtol=1e-8, atol=1e-10).init(stage, y, 2.0, **kwargs)
    J_ours, J_theirs = (lx.materialise(state.linear_state[0]).as_matrix() for state in (ours, theirs))
    assert J_ours.shape == (5, 5)
    np.testing.assert_allclose(J_ours, J_theirs, rtol=1e-14, atol=1e-15)
