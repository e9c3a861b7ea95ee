"""Reverse mode by the discrete adjoint of the explicit Runge-Kutta steps, linearised for many
steps at once: ``SolverSettings(adjoint="discrete")``.

The forward pass is the plain solve, which also records its accepted steps ``(t_n, z_n)``. The
discrete solution is the composition of the step maps ``z_{n+1} = Phi_n(z_n, theta)`` (theta:
the parameters and the input signals' parameters), and the outputs are the solver's dense
interpolants ``z(t_j) = I(z_n, z_{n+1}, k_n; t_j)`` of the step ``n`` that holds ``t_j``. Its
exact vector-Jacobian product, the discrete adjoint (Hager, "Runge-Kutta methods in optimal
control and the transformed adjoint system", Numer. Math. 87, 2000; Sandu, "On the properties
of Runge-Kutta discrete adjoints", ICCS 2006): with stages ``z_i = z_n + sum_j a_ij k_j``,
``k_i = h f(t_i, z_i)``, ``J_i = df/dz`` there, and the outputs' cotangents ``g_j`` pulled back
through their interpolants onto the step's start, end and stage increments (the seeds
``s0_n``, ``s1_n``, ``sk_in``)::

    dk_i = h J_i (I + sum_j a_ij dk_j),    A_n = I + sum_i b_i dk_i        (= d z_{n+1} / d z_n)
    lambda_N = 0,    lambda_n = A_n^T (lambda_{n+1} + s1_n) + s0_n + sum_i dk_i^T sk_in
    kbar_i = b_i (lambda_{n+1} + s1_n) + sk_in + sum_{m>i} a_mi h J_m^T kbar_m
    d L / d theta = sum_n sum_i (d f / d theta at stage i)^T h kbar_i

Step sizes are held fixed, as diffrax holds them, so this is the gradient that
``adjoint="checkpoint"`` computes (equal to rounding; tested).

Why it is faster on CPU: reverse mode through the solver takes one step's vector-Jacobian
product at a time, a few hundred small kernels per stage (README "Benchmark"). Here the steps
are processed in blocks of ``_BLOCK``: the stage points of the whole block, the field's
Jacobians ``J_i`` at all of them by one ``vmap`` of ``jacfwd`` (state directions only), the
matrices ``dk_i`` and ``A_n``, the seeds of the block's outputs; then the sequential part, one
small matrix-vector product per step for ``lambda``; then, vectorised again, the stage
cotangents and the parameters' cotangents by one vector-Jacobian product of the field over all
the block's stage points (summed where the parameters enter, so their derived quantities are
differentiated once, not per point).

Limits: explicit Runge-Kutta solvers (``tsit5``, ``dopri5``, ``dopri8``, ``heun``); reverse
mode only (``grad``, ``vjp``, ``jacrev``; JAX refuses ``jvp`` of a ``jax.custom_vjp``), with
respect to the parameters, ``x0`` and the inputs' parameters, not the output times. Memory: the
recorded steps, ``(max_steps + 1) x (states + 1)`` numbers per solve (20 MB at the default
``max_steps`` for the 12-state loop); for a vmapped batch of gradients lower ``max_steps``.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from ._solve import _SOLVERS, _plain, _scaled_rhs, _scaled_solve, _zero_tangent

__all__ = ["adjoint_states"]

_BLOCK = 128  # steps linearised together (64 and 128 measured alike, 256 slower; 128 x 6 stage points per Jacobian call)


def adjoint_states(system, params, inputs, ts, x0, jumps, settings, throw):
    """States at ``ts``, result code and step counts, as ``simulate``'s plain solve, with the
    discrete adjoint as their reverse-mode derivative (see the module docstring)."""
    solver = _SOLVERS[settings.solver]()
    if not isinstance(solver, diffrax.AbstractERK):
        raise ValueError(
            f"SolverSettings(adjoint='discrete') needs an explicit Runge-Kutta solver (tsit5, dopri5, dopri8, heun), "
            f"not {settings.solver!r}: use adjoint='checkpoint' with it"
        )
    dynamic, static = eqx.partition((params, x0, inputs, ts, jumps, settings), eqx.is_array)
    return _states(system, throw, static, dynamic)


_states = jax.custom_vjp(_plain, nondiff_argnums=(0, 1, 2))


def _fwd(system, throw, static, dynamic):
    perturbed = jax.tree_util.tree_map(lambda leaf: leaf.perturbed, dynamic)
    dynamic = jax.tree_util.tree_map(lambda leaf: leaf.value, dynamic)
    _, _, _, d_ts, d_jumps, _ = perturbed
    if any(jax.tree_util.tree_leaves((d_ts, d_jumps))):
        raise ValueError("SolverSettings(adjoint='discrete') differentiates with respect to the parameters, x0 and the "
                         "inputs' parameters, not the output times: use adjoint='checkpoint'")
    params, x0, inputs, ts, jumps, settings = eqx.combine(dynamic, static)
    saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t0=True, steps=True)])
    sol, scale = _scaled_solve(system, params, inputs, ts, x0, jumps, settings, throw, saveat=saveat)
    zs, t_rec, z_rec = sol.ys[0], sol.ts[1], sol.ys[1]
    out = (zs * scale, sol.result, sol.stats["num_steps"], sol.stats["num_rejected_steps"])
    return out, (dynamic, t_rec, z_rec, sol.stats["num_accepted_steps"])


def _step_end(t_next, jumps):
    """The end of the step after which diffrax records ``t_next`` as the next step's start.
    Its step-size controller ends a step just before a jump time ``j`` (``prevbefore(j)``)
    and starts the next one just after it (``nextafter(j)``); elsewhere the two coincide."""
    if jumps is None:
        return t_next
    hit = eqxi.nextafter(jumps) == t_next
    return jnp.where(jnp.any(hit), eqxi.prevbefore(jnp.max(jnp.where(hit, jumps, -jnp.inf))), t_next)


def _bwd(system, throw, static, res, cts):
    dynamic, t_rec, z_rec, n_acc = res
    ct_xs = cts[0]
    diff, nondiff = eqx.partition(dynamic, eqx.is_inexact_array)
    zero = jax.tree_util.tree_map(jnp.zeros_like, diff)
    if isinstance(ct_xs, SymbolicZero):
        return (_with_float0(zero, nondiff),)
    params, x0, inputs, ts, jumps, settings = eqx.combine(dynamic, static)
    scale = jax.lax.stop_gradient(system.state_scales(params))
    solver = _SOLVERS[settings.solver]()
    a, b, c, n_stages = _tableau(solver.tableau)

    def field(t, z, d):
        p, _, u, *_ = eqx.combine(d, nondiff, static)
        return _scaled_rhs(system, scale, t, z, u, p)

    def stages(t0, t1, z0):
        """The step from ``(t0, z0)`` to ``t1`` as the solver takes it: the stage increments
        ``k_i = h f(t_i, z_i)`` (diffrax's dense-output convention) at the stage points
        ``t_i = t0 + c_i h``, ``z_i = z0 + sum_j a_ij k_j``. A loop over the stages, so the
        vector field is traced once."""
        h = t1 - t0

        def stage(ks, row):
            i, a_i, c_i = row
            t_i, z_i = t0 + c_i * h, z0 + a_i @ ks
            return ks.at[i].set(h * field(t_i, z_i, diff)), (t_i, z_i)

        rows = (jnp.arange(n_stages), jnp.asarray(a), jnp.asarray(c))
        ks, (t_i, z_i) = jax.lax.scan(stage, jnp.zeros((n_stages, z0.shape[0])), rows)
        return ks, t_i, z_i

    def interpolant(t0, t1, z0, z1, ks, t):
        return solver.interpolation_cls(t0=t0, t1=t1, y0=z0, y1=z1, k=ks).evaluate(t)

    n_max = z_rec.shape[0] - 1
    n = z_rec.shape[1]
    t_start = t_rec[:-1]  # diffrax records each step's successor's start
    t_end = jax.vmap(lambda t: _step_end(t, jumps))(t_rec[1:])
    g = ct_xs * scale  # cotangent of the scaled states at ts
    s_out = jnp.clip(jnp.searchsorted(t_end, ts, side="left"), 0, jnp.maximum(n_acc - 1, 0))  # each output's step
    jac_at = jax.vmap(jax.jacfwd(field, argnums=1), in_axes=(0, 0, None))
    fields_at = jax.vmap(field, in_axes=(0, 0, None))
    eye = jnp.eye(n)

    def block(carry):
        k, lam, acc = carry
        idx = k * _BLOCK + jnp.arange(_BLOCK)
        valid = idx < n_acc
        safe = jnp.minimum(idx, n_max - 1)
        t0s = jnp.where(valid, t_start[safe], t_start[0])
        h = jnp.where(valid, t_end[safe] - t0s, 0.0)  # h = 0: an identity step, no cotangent
        z0s = jnp.where(valid[:, None], z_rec[safe], z_rec[0])
        # the stage points and the vector field's Jacobians there, all stages of the block at once
        ks, tq, zq = jax.vmap(stages)(t0s, t0s + h, z0s)
        z1s = z0s + jnp.einsum("i,bin->bn", b, ks)
        J = jac_at(tq.reshape(-1), zq.reshape(-1, n), diff).reshape(_BLOCK, n_stages, n, n)
        # dk_i/dz0 = h J_i (I + sum_j a_ij dk_j/dz0); the step's Jacobian A = I + sum_i b_i dk_i/dz0
        dk = []
        for i in range(n_stages):
            inner = eye + sum(a[i, j] * dk[j] for j in range(i) if a[i, j] != 0)
            dk.append(h[:, None, None] * (J[:, i] @ inner))
        A = eye + sum(b[i] * dk[i] for i in range(n_stages) if b[i] != 0)
        # the outputs inside the block's steps: their interpolants' cotangents on the step's
        # start, end and stage increments
        local = jnp.where((s_out >= k * _BLOCK) & (s_out < (k + 1) * _BLOCK), s_out - k * _BLOCK, _BLOCK)
        at = jnp.minimum(local, _BLOCK - 1)
        _, interp_vjp = jax.vjp(jax.vmap(interpolant), t0s[at], t0s[at] + h[at], z0s[at], z1s[at], ks[at], ts)
        _, _, z0bar, z1bar, kbar_out, _ = interp_vjp(jnp.where((local < _BLOCK)[:, None], g, 0.0))
        z0seed = jnp.zeros((_BLOCK, n)).at[local].add(z0bar, mode="drop")
        z1seed = jnp.zeros((_BLOCK, n)).at[local].add(z1bar, mode="drop")
        kseed = jnp.zeros((_BLOCK, n_stages, n)).at[local].add(kbar_out, mode="drop")
        c_n = z0seed + sum(jnp.einsum("bji,bj->bi", dk[i], kseed[:, i]) for i in range(n_stages))

        def back(lam_next, per_step):
            a_n, c_step, z1_seed = per_step
            lam_next = lam_next + z1_seed  # the step's own outputs use its end too
            return a_n.T @ lam_next + c_step, lam_next

        lam, lam_next = jax.lax.scan(back, lam, (A, c_n, z1seed), reverse=True)
        # the stage cotangents (Sandu's adjoint Runge-Kutta stages), then the parameters'
        # cotangents by one vector-Jacobian product of the field at every stage point
        lam_next = jnp.where(valid[:, None], lam_next, 0.0)
        kbar, zbar = [None] * n_stages, [None] * n_stages
        for i in reversed(range(n_stages)):
            later = sum(a[m, i] * zbar[m] for m in range(i + 1, n_stages) if a[m, i] != 0)
            kbar[i] = b[i] * lam_next + kseed[:, i] + later
            zbar[i] = h[:, None] * jnp.einsum("bji,bj->bi", J[:, i], kbar[i])
        fbar = h[:, None, None] * jnp.stack(kbar, axis=1)
        (contrib,) = jax.vjp(lambda d: fields_at(tq.reshape(-1), zq.reshape(-1, n), d), diff)[1](fbar.reshape(-1, n))
        acc = jax.tree_util.tree_map(jnp.add, acc, contrib)
        return k - 1, lam, acc

    n_blocks = (n_acc + _BLOCK - 1) // _BLOCK
    _, lam0, dbar = jax.lax.while_loop(lambda c: c[0] >= 0, block, (n_blocks - 1, jnp.zeros_like(z_rec[0]), zero))

    # the initial state: x0 given, or the rest state of the parameters
    if x0 is None:
        _, init_vjp = jax.vjp(lambda d: system.initial_state(eqx.combine(d, nondiff, static)[0]) / scale, diff)
        dbar = jax.tree_util.tree_map(jnp.add, dbar, init_vjp(lam0)[0])
    else:
        d_x0 = lam0 / scale
        dbar = (dbar[0], dbar[1] + d_x0, *dbar[2:])
    return (_with_float0(dbar, nondiff),)


def _tableau(tableau):
    """An explicit Butcher tableau as arrays: ``a`` (stages x stages, strictly lower), ``b``,
    ``c`` (with ``c_1 = 0``) and the number of stages."""
    n = len(tableau.b_sol)
    a = np.zeros((n, n))
    for i, row in enumerate(tableau.a_lower):
        a[i + 1, : len(row)] = row
    return a, np.asarray(tableau.b_sol, dtype=float), np.concatenate([[0.0], tableau.c]), n


def _with_float0(diff_cotangent, nondiff):
    """The cotangent of the whole dynamic tree: float0 zeros for its non-float leaves."""
    return eqx.combine(diff_cotangent, jax.tree_util.tree_map(_zero_tangent, nondiff))


_states.defvjp(_fwd, _bwd, symbolic_zeros=True)
