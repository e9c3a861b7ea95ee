"""Operating points: the steady state of a system for constant inputs, by Newton's method on
the scaled states.

Pure integrators have no unique steady state: a free ram (an actuator in open loop) rests
wherever it is. Such states are held at their starting value (``system.free_integrators``, or
``fixed=``) and their equations replaced by that constraint. In closed loop the ram position is
set by the loop (seed 001 measured its valve "by the loop" for the same reason), so nothing is
fixed there.

The solve is differentiable (the implicit function theorem, through one final Newton step),
works under ``vmap`` and ``shard_map`` over parameter sets and inputs, and reports failure: eagerly it raises
:class:`OperatingPointError`; with ``throw=False`` (and inside ``vmap``) ``op.ok`` says whether
the point converged.
"""

from __future__ import annotations

from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..linalg import solve
from ..parameters import require_x64
from ..program_cache import persistent_jit
from ..system import System

__all__ = ["OperatingPoint", "OperatingPointError", "operating_point", "constant_inputs", "newton_iterate"]

_RATE_SCALE = 1e4  # 1/s: residuals are dx/dt / scale / this, about one per unit of scaled state


class OperatingPointError(RuntimeError):
    """Newton's method did not find a steady state."""


class OperatingPoint(eqx.Module):
    """A steady state ``x`` [state units] under constant inputs ``u`` (dict channel -> value)."""

    x: jnp.ndarray
    u: dict
    residual: jnp.ndarray  # max |dx/dt / scale| / 1e4 at x (dimensionless)
    ok: jnp.ndarray
    num_steps: jnp.ndarray
    state_names: tuple = eqx.field(static=True)

    def __getitem__(self, name: str):
        return self.x[..., self.state_names.index(name)]


def constant_inputs(system: System, inputs) -> dict:
    """Complete a dict of constant input values with the system's defaults (0 for a lone
    channel given as a number)."""
    names, defaults = system.input_names, system.input_defaults
    if not isinstance(inputs, Mapping):
        required = [n for n in names if n not in defaults]
        if len(required) != 1:
            raise ValueError(f"{type(system).__name__} has inputs {list(names)}: give a dict of constant values")
        inputs = {required[0]: inputs}
    unknown = [k for k in inputs if k not in names]
    if unknown:
        raise ValueError(f"unknown input channel(s) {unknown}; channels are {list(names)}")
    missing = [n for n in names if n not in inputs and n not in defaults]
    if missing:
        raise ValueError(f"input channel(s) {missing} not given")
    return {n: jnp.asarray(inputs[n] if n in inputs else defaults[n], dtype=jnp.float64) for n in names}


def newton_iterate(residual, z0, *, max_steps: int, atol: float, rtol: float = 0.0, residual_tol: float = 0.0):
    """Plain Newton iterations on ``residual(z) = 0`` (no gradient through them), until the step
    is below ``atol + rtol |z|``, the residual below ``residual_tol``, or ``max_steps``.
    Returns ``(z, steps)``. Written with :func:`jaxsv.linalg.solve` rather than optimistix/lineax
    so that it also runs inside ``jax.shard_map`` (lineax's solve does not there, lineax#185), and
    rather than ``jnp.linalg.solve`` so that a large batch of steady states never reaches the
    LAPACK kernels that deadlock XLA's CPU thread pool (see :mod:`jaxsv.linalg`)."""
    jac = jax.jacfwd(lambda z: (residual(z),) * 2, has_aux=True)  # J and r from one trace of the residual

    def cond(c):
        _, k, done = c
        return (k < max_steps) & ~done

    def body(c):
        z, k, _ = c
        J, r = jac(z)
        dz = solve(J, r)
        z_new = z - dz
        done = jnp.all(jnp.abs(dz) <= atol + rtol * jnp.abs(z_new)) | (jnp.max(jnp.abs(r)) <= residual_tol)
        return z_new, k + 1, done | ~jnp.all(jnp.isfinite(z_new))

    z, steps, _ = jax.lax.while_loop(cond, body, (jax.lax.stop_gradient(z0), jnp.zeros((), jnp.int32), jnp.zeros((), bool)))
    return jax.lax.stop_gradient(z), steps


def _newton(residual, z0, args, rtol, atol, max_steps):
    """Newton's method for ``residual(z, args) = 0``: :func:`newton_iterate`, then one Newton
    step with gradients, which carries the implicit-function-theorem derivative
    ``dz/dargs = -J^-1 dF/dargs`` exactly at convergence (forward and reverse mode)."""
    frozen = jax.lax.stop_gradient(args)
    z, steps = newton_iterate(lambda z: residual(z, frozen), z0, max_steps=max_steps, atol=atol, rtol=rtol)
    # the differentiable final step: J held (no derivative of it), the residual carrying args' tangents
    # (each trace of the residual is one more copy of the right-hand side in every program that
    # differentiates an operating point, so J and r are traced once each)
    step = solve(jax.jacfwd(residual)(z, frozen), residual(z, args))
    converged = jnp.all(jnp.abs(jax.lax.stop_gradient(step)) <= 10.0 * (atol + rtol * jnp.abs(z))) & jnp.all(jnp.isfinite(z))
    return z - step, converged, steps


@persistent_jit  # a second process loads it instead of tracing it (jaxsv.program_cache)
def _solve(system, params, u, x0, target, mask, rtol, atol, max_steps):
    # x0 None: the rest state; target None: x0 (no fixed values). Both computed here, inside the
    # stored program, rather than eagerly (each eager operation is a program of its own to load)
    x0 = system.initial_state(params) if x0 is None else x0
    target = x0 if target is None else target
    scale = jax.lax.stop_gradient(system.state_scales(params))
    z_target = target / scale

    def residual(z, args):  # everything that may carry a derivative comes in args (_newton freezes them)
        p, uu, zt = args
        f = system.rhs(0.0, z * scale, uu, p) / scale / _RATE_SCALE
        return jnp.where(mask, z - zt, f)

    args = (params, u, z_target)
    z, converged, steps = _newton(residual, jnp.where(mask, z_target, x0 / scale), args, rtol, atol, max_steps)
    res = jnp.max(jnp.abs(residual(z, args)))
    ok = converged & jnp.all(jnp.isfinite(z)) & (res < 1e-6)
    return OperatingPoint(z * scale, u, res, ok, steps, system.state_names)


def operating_point(
    system: System,
    params,
    inputs=0.0,
    *,
    x0=None,
    fixed: Mapping[str, float] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 64,
    throw: bool = True,
) -> OperatingPoint:
    """Steady state of ``system`` under constant ``inputs``.

    Args:
        system, params: as for :func:`jaxsv.simulate`.
        inputs: constant input values (SI), a dict channel -> value, or a number for the one
            driven channel; missing channels take the system's defaults.
        x0: starting guess [state units] (default: the rest state).
        fixed: states held at a value instead of solved for (default: the system's free
            integrators, held at their value in ``x0``).
        rtol, atol: Newton tolerances on the scaled states.
        throw: raise :class:`OperatingPointError` if Newton fails (eagerly); ``False``
            returns ``ok`` false instead (use inside ``vmap``).
    """
    require_x64()
    system.check_params(params)
    u = constant_inputs(system, inputs)
    x0 = None if x0 is None else jnp.asarray(x0, dtype=jnp.float64)
    names = system.state_names
    fixed = dict(fixed) if fixed is not None else {n: None for n in getattr(system, "free_integrators", ())}
    unknown = [n for n in fixed if n not in names]
    if unknown:
        raise ValueError(f"cannot fix unknown state(s) {unknown}; states are {list(names)}")
    mask = np.zeros(len(names), dtype=bool)
    mask[[names.index(n) for n in fixed]] = True
    values = {names.index(n): v for n, v in fixed.items() if v is not None}
    target = None  # x0 itself, in _solve
    if values:
        start = system.initial_state(params) if x0 is None else x0
        target = start.at[np.array(list(values))].set(jnp.asarray(list(values.values()), dtype=jnp.float64))
    op = _solve(system, params, u, x0, target, jnp.asarray(mask), float(rtol), float(atol), int(max_steps))
    traced = any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves((params, u, x0)))
    if throw and not traced and not bool(op.ok):
        raise OperatingPointError(
            f"no steady state found for {type(system).__name__} at inputs "
            f"{ {k: float(v) for k, v in u.items()} } (residual {float(op.residual):.2e} after {int(op.num_steps)} Newton steps). "
            "A valve without a feedback spring, or a spool on its stop, may have none; start from a better x0 "
            "(e.g. the end of a simulation) or fix the integrating states with fixed={...}."
        )
    return op
