"""The solve core shared by :func:`jaxsv.simulate` and the derivative forms
(:mod:`jaxsv.variational`, :mod:`jaxsv.discrete_adjoint`): the solver table, the step-size
controller, the scaled right-hand side and the one ``diffeqsolve`` call. Private: nothing here
is public API, and this module imports none of its users (no import circle).
"""

from __future__ import annotations

import contextlib

import diffrax
import diffrax._integrate as _diffrax_integrate
import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import lineax as lx
import numpy as np
import optimistix as optx
from diffrax._root_finder._verychord import _VeryChordState


class RK4(diffrax.AbstractERK):
    """The classical fourth-order Runge-Kutta method (Kutta 1901; Simulink's ``ode4``), for
    fixed steps only (``SolverSettings(solver="rk4", dt=...)``): it has no embedded error
    estimate, so an adaptive controller cannot use it."""

    tableau = diffrax.ButcherTableau(
        c=np.array([0.5, 0.5, 1.0]),
        b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        b_error=np.zeros(4),
        a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    )
    interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms):
        return 4


class _ForwardJacobianChord(diffrax.VeryChord):
    """diffrax's default root finder of its implicit solvers (``VeryChord``: Newton-chord
    iterations on the stage equations, one Jacobian per step) with that Jacobian materialised
    by one forward-mode pass, ``jax.jacfwd``, where ``VeryChord`` linearises the stage
    function (``jax.linearize``) and lineax then materialises the linear map by batching it
    over the identity. The matrix is the same to rounding and the iterations are unchanged,
    but tracing is shorter, and so every first call (measured on the 2-core machine): a
    blocked-port Kvaerno5 solve of the two-stage valve 9.9 s instead of 17.1 s (JAX's trace
    time 3.9 s instead of 10.5 s), the doubly batched forward-mode derivative of the
    direct-drive valve in ``tests/test_family_conformance.py`` traces in 17 s instead of
    25 s. Tested against ``VeryChord`` in ``tests/test_implicit_solver.py``."""

    def init(self, fn, y, args, options, f_struct, aux_struct, tags):
        if "init_state" in options:  # the Jacobian of the step, passed to each stage's root find
            return super().init(fn, y, args, options, f_struct, aux_struct, tags)
        jacobian = jax.jacfwd(lambda z: fn(z, args)[0])(y)
        operator = lx.PyTreeLinearOperator(jacobian, jax.eval_shape(lambda: y), tags)
        factors = jax.lax.stop_gradient(self.linear_solver.init(operator, options={}))
        dtype = jnp.result_type(*jtu.tree_leaves(y))
        return _VeryChordState(
            linear_state=(operator, factors),
            diff=jtu.tree_map(lambda leaf: jnp.full(leaf.shape, jnp.inf, leaf.dtype), y),
            diffsize=jnp.array(jnp.inf, dtype=dtype),
            diffsize_prev=jnp.array(1.0, dtype=dtype),
            result=optx.RESULTS.successful,
            step=jnp.array(0),
        )


def _implicit(solver):
    """An implicit diffrax solver with :class:`_ForwardJacobianChord` under the step-size
    controller's tolerances (as diffrax's default ``VeryChord``)."""
    return lambda: solver(root_finder=diffrax.with_stepsize_controller_tols(_ForwardJacobianChord)())


_SOLVERS = {
    "rk4": RK4,
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
    "heun": diffrax.Heun,
    "kvaerno3": _implicit(diffrax.Kvaerno3),
    "kvaerno4": _implicit(diffrax.Kvaerno4),
    "kvaerno5": _implicit(diffrax.Kvaerno5),
}


def _controller(settings, jumps, norm=None):
    """The step-size controller of a :class:`jaxsv.SolverSettings`: PI on the scaled states
    (``norm`` of the error, default RMS), clipped at the input's jump times; constant steps
    where the settings fix ``dt``."""
    if settings.dt is not None:
        return diffrax.ConstantStepSize()
    extra = {} if norm is None else {"norm": norm}
    controller = diffrax.PIDController(
        rtol=settings.rtol, atol=settings.atol, pcoeff=settings.pcoeff, icoeff=settings.icoeff, dtmax=settings.dtmax, **extra
    )
    return controller if jumps is None else diffrax.ClipStepSizeController(controller, jump_ts=jumps)


def _scaled_rhs(system, scale, t, z, inputs, params):
    """d z / d t of the scaled state ``z = x / scale``."""
    return system.rhs(t, z * scale, {k: s(t) for k, s in inputs.items()}, params) / scale


# diffrax's runtime checks of the save times (``diffeqsolve``): jaxsv makes them itself.
_SAVE_TIME_CHECKS = frozenset({"saveat.ts must be increasing or decreasing.", "saveat.ts must lie between t0 and t1."})


class _WithoutSaveTimeChecks:
    """``equinox.internal`` as diffrax's ``diffeqsolve`` sees it while jaxsv traces a solve:
    everything passes through, except the two save-time checks, which return the times
    unchecked. Those checks are host callbacks on traced times, and JAX's persistent
    compilation cache does not hold an executable with a host callback: with them, no solve
    would ever load from the cache (:mod:`jaxsv.compile_cache`). jaxsv's own checks cover
    them: :func:`jaxsv.simulate` refuses concrete times that do not increase strictly, flags
    traced ones (``ok`` false), and always solves from ``ts[0]`` to ``ts[-1]``."""

    def __getattr__(self, name):
        return getattr(eqxi, name)

    @staticmethod
    def error_if(x, pred, msg, **kwargs):
        return x if msg in _SAVE_TIME_CHECKS else eqxi.error_if(x, pred, msg, **kwargs)


@contextlib.contextmanager
def _save_times_checked_by_jaxsv():
    """Trace ``diffeqsolve`` with :class:`_WithoutSaveTimeChecks` in place of diffrax's
    ``equinox.internal`` (a no-op where a diffrax release no longer has that name:
    ``tests/test_compile_cache.py`` then fails, as solves stop loading from the cache). The
    traced solve is cached by diffrax's ``filter_jit`` under jaxsv's own vector field, so no
    other caller ever sees it. Two threads tracing solves at once may see the checks restored
    early: their solve then keeps the checks and only misses the cache."""
    if getattr(_diffrax_integrate, "eqxi", None) is not eqxi:
        yield
        return
    _diffrax_integrate.eqxi = _WithoutSaveTimeChecks()
    try:
        yield
    finally:
        _diffrax_integrate.eqxi = eqxi


def _diffeqsolve(field, y0, args, ts, jumps, settings, throw, *, adjoint=None, norm=None, saveat=None):
    """``field`` integrated from ``ts[0]`` to ``ts[-1]`` and saved at ``ts`` (or as ``saveat``
    says) with the settings' solver and step-size controller (the one call shared by plain,
    augmented and recorded solves)."""
    with _save_times_checked_by_jaxsv():
        return diffrax.diffeqsolve(
            diffrax.ODETerm(field),
            _SOLVERS[settings.solver](),
            t0=ts[0],
            t1=ts[-1],
            dt0=settings.dt,
            y0=y0,
            args=args,
            saveat=diffrax.SaveAt(ts=ts) if saveat is None else saveat,
            stepsize_controller=_controller(settings, jumps, norm),
            adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
            max_steps=settings.max_steps,
            throw=throw,
        )


def _scaled_solve(system, params, inputs, ts, x0, jumps, settings, throw, *, adjoint=None, saveat=None):
    """The diffrax solution on the scaled states from ``x0`` (default: the rest state), and the
    scales (held constant under differentiation)."""
    scale = jax.lax.stop_gradient(system.state_scales(params))
    x0 = system.initial_state(params) if x0 is None else x0
    sol = _diffeqsolve(lambda t, z, args: _scaled_rhs(system, scale, t, z, *args), x0 / scale, (inputs, params), ts, jumps,
                       settings, throw, adjoint=adjoint, saveat=saveat)
    return sol, scale


def _integrate(system, params, inputs, ts, x0, jumps, settings, throw, adjoint=None):
    """States at ``ts`` (unscaled), the diffrax result code, accepted+rejected and rejected steps."""
    sol, scale = _scaled_solve(system, params, inputs, ts, x0, jumps, settings, throw, adjoint=adjoint)
    return sol.ys * scale, sol.result, sol.stats["num_steps"], sol.stats["num_rejected_steps"]


def _plain(system, throw, static, dynamic):
    params, x0, inputs, ts, jumps, settings = eqx.combine(dynamic, static)
    return _integrate(system, params, inputs, ts, x0, jumps, settings, throw)


def _zero_tangent(a):
    a = jnp.asarray(a)
    return jnp.zeros_like(a) if jnp.issubdtype(a.dtype, jnp.inexact) else np.zeros(a.shape, dtype=jax.dtypes.float0)


@eqx.filter_jit
def _stop_time(system, params, inputs, ts, x0, jumps, settings):
    """The solver's own time where the plain solve stops (``ts[-1]`` where it succeeds), for
    failure messages: the same solve saved only at its end (diffrax saves the time reached)."""
    sol, _ = _scaled_solve(system, params, inputs, ts, x0, jumps, settings, False, saveat=diffrax.SaveAt(t1=True))
    return sol.ts[-1]

