"""Forward sensitivities: the states and their derivatives with respect to the parameters (and
the initial state) in one augmented solve, behind ``SolverSettings(adjoint="sensitivity")``
and ``SolverSettings(adjoint="tangent")``.

The variational equations of ``dz/dt = f(t, z, p)`` (Hairer, Norsett & Wanner, "Solving
Ordinary Differential Equations I", sec. I.14)::

    dS/dt = f_z S + f_p,    S(t0) = d z0 / d p

are integrated alongside the scaled state by the same Runge-Kutta solver on the state's own
step sequence (the error is controlled on ``z`` only). For an explicit method this is the
forward-mode derivative of the discrete solution that ``adjoint="forward"`` takes by autodiff
through diffrax (step sizes held fixed, as diffrax holds them): measured equal from the rest
state and within 7e-8 of each column's largest entry from an operating point at rtol 1e-9
(the tests check both against finite differences). Here the tangent directions are one
vectorised block of the state instead of tangents carried through the solver's step
machinery: for a gradient with respect to all 81 parameters of the closed loop, 5-7 forward
solves against 7-12 for reverse mode through the solver over runs (the discrete adjoint,
``adjoint="discrete"``, is cheaper still; README "Benchmark"); for a handful of directions it
costs about what ``adjoint="forward"`` costs.

Two ``jax.custom_jvp`` forms of the state trajectory:

* ``"sensitivity"``: the matrix ``S`` (one column per element of every parameter leaf whose
  tangent is not a symbolic zero, plus one per state when ``x0`` itself depends on the
  parameters, e.g. an operating point), then the tangent ``dx = S_p dp + S_x0 dx0``, linear in
  the input tangents, so ``jvp``/``jacfwd`` and, by transposition, ``grad``/``vjp`` all work.
  The error is controlled on ``z`` only.
* ``"tangent"`` (the tangent-linear model): one column ``s`` along the jvp's own direction,
  ``ds/dt = f_z s + f_p dp + f_u du`` (parameters, ``x0`` and the input signals' parameters),
  with ``s`` *under error control too* (the larger of the two RMS errors; CVODES calls this
  including the sensitivities in the error test). Where the explicit solver keeps the state
  bounded only by its error control -- a stiff mode at the edge of stability, e.g. Coulomb
  friction smoothed over 1e-4 m/s, whose state chatters within tolerance -- the tangent of the
  same steps grows without bound (measured, moog31 with 2 N slide binding, 4 mA step: d x_v /
  d F_c of 1e235 by ``adjoint="forward"`` against 1.6e-6 m/N by central differences); here its
  own error forces the steps that keep it accurate. Each direction has its own steps, so the
  primal output is batched under ``vmap`` of ``jvp``: ``jax.jacfwd`` refuses it, take
  ``vmap(jvp)`` with ``out_axes=0`` (:func:`identification.fit` does). For one direction it
  costs what ``"forward"`` costs; ``k`` directions cost ``k`` augmented solves (5: about twice
  ``"forward"``). Forward mode only: the tangent solve is a loop that JAX cannot transpose.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax.custom_derivatives import SymbolicZero

from ._solve import _diffeqsolve, _plain, _scaled_rhs, _zero_tangent

__all__ = ["differentiable_states"]


def differentiable_states(system, params, inputs, ts, x0, jumps, settings, throw):
    """States at ``ts``, result code and step counts, as ``simulate``'s plain solve, but
    differentiated through the variational equations in the form ``settings.adjoint`` names
    (``"sensitivity"``: both modes; ``"tangent"``: forward mode); see the module docstring."""
    dynamic, static = eqx.partition((params, x0, inputs, ts, jumps, settings), eqx.is_array)
    form = {"sensitivity": _states, "tangent": _tangent_states}[settings.adjoint]
    return form(system, throw, static, dynamic)


_states = jax.custom_jvp(_plain, nondiff_argnums=(0, 1, 2))


def _is_zero(tangent_tree) -> bool:
    leaves = jax.tree_util.tree_leaves(tangent_tree, is_leaf=lambda x: isinstance(x, SymbolicZero))
    return all(isinstance(t, SymbolicZero) for t in leaves)


def _active_leaves(primal, tangent):
    """The array leaves of ``primal`` and of ``tangent``, the indices of those with a tangent
    (inexact dtype, not a symbolic zero), and ``rebuild(leaves, values)``: ``primal`` with the
    active leaves replaced by ``values``."""
    dyn, rest = eqx.partition(primal, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dyn)
    d_leaves = treedef.flatten_up_to(tangent)
    active = [i for i, d in enumerate(d_leaves) if not isinstance(d, SymbolicZero) and jnp.issubdtype(leaves[i].dtype, jnp.inexact)]

    def rebuild(all_leaves, values):
        vals = list(all_leaves)
        for j, i in enumerate(active):
            vals[i] = values[j]
        return eqx.combine(jax.tree_util.tree_unflatten(treedef, vals), rest)

    return leaves, d_leaves, active, rebuild


def _states_jvp(system, throw, static, primals, tangents):
    (dynamic,), (d_dynamic,) = primals, tangents
    d_params, d_x0, d_inputs, d_ts, d_jumps, _ = d_dynamic  # tolerances' tangents: step sizes are not differentiated
    if not (_is_zero(d_inputs) and _is_zero(d_ts) and _is_zero(d_jumps)):
        raise ValueError(
            "SolverSettings(adjoint='sensitivity') differentiates with respect to the parameters and x0 only; "
            "the inputs or the output times carry a derivative here: use adjoint='tangent' (forward mode), "
            "'forward' or 'checkpoint'"
        )
    params, x0, inputs, ts, jumps, settings = eqx.combine(dynamic, static)
    leaves, d_leaves, active, p_rebuild = _active_leaves(params, d_params)
    with_x0 = x0 is not None and not _is_zero(d_x0)
    if not active and not with_x0:
        out = _states(system, throw, static, dynamic)
        return out, jax.tree_util.tree_map(_zero_tangent, out)

    xs, S_p, S_x0, result, num_steps, num_rejected = _augmented_solve(
        system, leaves, p_rebuild, active, with_x0, inputs, ts, x0, jumps, settings, throw
    )
    d_xs = jnp.zeros_like(xs)
    if active:  # the tangent is linear in the input tangents (so reverse mode transposes it)
        d_xs = d_xs + S_p @ jnp.concatenate([jnp.reshape(d_leaves[i], (-1,)) for i in active])
    if with_x0:
        d_xs = d_xs + S_x0 @ d_x0
    aux = (result, num_steps, num_rejected)
    return (xs, *aux), (d_xs, *jax.tree_util.tree_map(_zero_tangent, aux))


_states.defjvp(_states_jvp, symbolic_zeros=True)


def _augmented_solve(system, leaves, p_rebuild, active, with_x0, inputs, ts, x0, jumps, settings, throw):
    """Integrate ``(z, Z)``: the scaled state and its sensitivities, one column of ``Z`` per
    element of the active parameter leaves and, with ``with_x0``, one per state. Returns the
    states and ``S_p = dx/dp``, ``S_x0 = dx/dx0`` at ``ts`` (columns last)."""
    shapes = [leaves[i].shape for i in active]
    sizes = [int(np.prod(sh)) for sh in shapes]
    offsets = np.cumsum([0] + sizes)

    def rebuild(values, flat):
        """The parameters with the active leaves taken from one flat vector (the tangent
        directions are then one block, the columns of ``basis``)."""
        return p_rebuild(values, [jnp.reshape(flat[offsets[j]:offsets[j + 1]], shapes[j]) for j in range(len(active))])

    act0 = jnp.concatenate([jnp.reshape(leaves[i], (-1,)) for i in active]) if active else jnp.zeros((0,))
    params = rebuild(leaves, act0)
    scale = system.state_scales(params)
    n = scale.shape[0]
    k = int(offsets[-1])
    m = k + (n if with_x0 else 0)
    basis = jnp.eye(m, k)  # parameter-direction block of every column: zero for the x0 columns

    if x0 is None:  # the rest state depends on the parameters
        z0, Z0 = jax.vmap(
            lambda d: jax.jvp(lambda a: system.initial_state(rebuild(leaves, a)) / scale, (act0,), (d,)), out_axes=(None, 0)
        )(basis)
    else:
        z0 = x0 / scale
        Z0 = jnp.zeros((m, n))
        if with_x0:
            Z0 = Z0.at[k:].set(jnp.diag(1.0 / scale))

    def field(t, y, args):
        all_leaves, act, sig = args
        z, Z = y
        fz, lin = jax.linearize(lambda zz, a: _scaled_rhs(system, scale, t, zz, sig, rebuild(all_leaves, a)), z, act)
        return fz, jax.vmap(lin)(Z, basis)

    # error control on the state only: the sensitivities ride on the state's steps
    sol = _diffeqsolve(field, (z0, Z0), (leaves, act0, inputs), ts, jumps, settings, throw, norm=lambda y: optx.rms_norm(y[0]))
    zs, Zs = sol.ys  # (T, n), (T, m, n)
    S = jnp.swapaxes(Zs, 1, 2) * scale[:, None]  # (T, n, m): d x_i / d column c
    return zs * scale, S[..., :k], S[..., k:], sol.result, sol.stats["num_steps"], sol.stats["num_rejected_steps"]


_tangent_states = jax.custom_jvp(_plain, nondiff_argnums=(0, 1, 2))


def _tangent_states_jvp(system, throw, static, primals, tangents):
    (dynamic,), (d_dynamic,) = primals, tangents
    d_params, d_x0, d_inputs, d_ts, d_jumps, _ = d_dynamic  # tolerances' tangents: step sizes are not differentiated
    if not (_is_zero(d_ts) and _is_zero(d_jumps)):
        raise ValueError("SolverSettings(adjoint='tangent') differentiates with respect to the parameters, x0 and the "
                         "inputs' parameters, not the output times: use adjoint='forward'")
    if _is_zero(d_params) and _is_zero(d_x0) and _is_zero(d_inputs):
        out = _tangent_states(system, throw, static, dynamic)
        return out, jax.tree_util.tree_map(_zero_tangent, out)
    params, x0, inputs, ts, jumps, settings = eqx.combine(dynamic, static)
    # only the leaves with a tangent are differentiated (as forward mode skips symbolic zeros)
    p_leaves, dp_leaves, p_active, p_rebuild = _active_leaves(params, d_params)
    u_leaves, du_leaves, u_active, u_rebuild = _active_leaves(inputs, d_inputs)
    pv, dpv = [p_leaves[i] for i in p_active], [dp_leaves[i] for i in p_active]
    uv, duv = [u_leaves[i] for i in u_active], [du_leaves[i] for i in u_active]
    scale = jax.lax.stop_gradient(system.state_scales(params))
    if x0 is None:  # the rest state depends on the parameters
        z0, s0 = jax.jvp(lambda a: system.initial_state(p_rebuild(p_leaves, a)) / scale, (pv,), (dpv,))
    else:
        z0 = x0 / scale
        s0 = jnp.zeros_like(z0) if _is_zero(d_x0) else d_x0 / scale

    def field(t, y, args):
        p_all, a, da, u_all, b, db = args
        return jax.jvp(lambda zz, aa, bb: _scaled_rhs(system, scale, t, zz, u_rebuild(u_all, bb), p_rebuild(p_all, aa)),
                       (y[0], a, b), (y[1], da, db))

    sol = _diffeqsolve(field, (z0, s0), (p_leaves, pv, dpv, u_leaves, uv, duv), ts, jumps, settings, throw,
                       norm=lambda y: jnp.maximum(optx.rms_norm(y[0]), optx.rms_norm(y[1])))
    zs, ss = sol.ys
    aux = (sol.result, sol.stats["num_steps"], sol.stats["num_rejected_steps"])
    return (zs * scale, *aux), (ss * scale, *jax.tree_util.tree_map(_zero_tangent, aux))


_tangent_states.defjvp(_tangent_states_jvp, symbolic_zeros=True)
