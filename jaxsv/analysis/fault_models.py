"""Linear fault models (seed 000 sec. 5.2), for any named fault of the registry.

With the nonlinear model ``dx/dt = F(x, u, theta)`` linearised at an operating point, a fault of
magnitude ``f`` (the registry's parameter transformation ``theta(f)``) enters

* additively (eqs. 19-21): ``dx/dt = A x + B u + E_f f`` with ``E_f = dF/df``;
* multiplicatively (eqs. 16-18): ``dx/dt = (A + Delta A) x + B u`` with
  ``Delta A = d^2 F / (dx df) * Delta f``.

Both are exact derivatives by automatic differentiation. :func:`simulate_linear` integrates
such a model exactly for inputs held between samples (zero-order hold, matrix exponential),
which is what Figs. 9 and 10 compare with the nonlinear response.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.linalg import expm

from ..faults import apply_fault, get_fault
from ..system import System
from .linear import StateSpace, linearize
from .operating_point import OperatingPoint

__all__ = ["LinearFaultModel", "linear_fault_model", "simulate_linear"]


class LinearFaultModel(NamedTuple):
    """The nominal linear model and a fault's first-order effect on it (SI; per unit of the
    fault's magnitude)."""

    ss: StateSpace  # nominal linearisation
    fault: str
    E_f: jnp.ndarray  # dF/df: additive fault direction, (n,)
    dA: jnp.ndarray  # d^2F/(dx df), (n, n)
    dB: jnp.ndarray  # d^2F/(du df), (n, m)
    E_y: jnp.ndarray  # dy/df: the fault's direct effect on the outputs, (p,)
    dC: jnp.ndarray  # d^2y/(dx df), (p, n)

    def multiplicative(self, delta_f) -> StateSpace:
        """The state-space model with ``A + Delta A``, ``B + Delta B``, ``C + Delta C`` for a
        fault of magnitude ``delta_f`` (seed 000 eqs. 16-17)."""
        s = self.ss
        return StateSpace(s.A + self.dA * delta_f, s.B + self.dB * delta_f, s.C + self.dC * delta_f, s.D, s.scale,
                          s.state_names, s.input_names, s.output_names, s.output_units, s.input_units)


def linear_fault_model(system: System, params, op: OperatingPoint, fault: str, *, inputs=None, outputs=None) -> LinearFaultModel:
    """Additive and multiplicative linear fault model of ``fault`` at ``op`` (magnitude 0)."""
    get_fault(params, fault)  # a clear error for an unknown name
    ss = linearize(system, params, op, inputs=inputs, outputs=outputs)
    names_in, names_out = ss.input_names, ss.output_names

    def with_u(uv):
        u = dict(op.u)
        u.update({n: uv[k] for k, n in enumerate(names_in)})
        return u

    u0 = jnp.stack([op.u[n] for n in names_in]) if names_in else jnp.zeros(0)
    F = lambda x, uv, f: system.rhs(0.0, x, with_u(uv), apply_fault(params, fault, f))
    Y = lambda x, uv, f: jnp.stack([system.outputs(0.0, x, with_u(uv), apply_fault(params, fault, f))[n] for n in names_out])
    zero = jnp.zeros(())
    E_f = jax.jacfwd(F, argnums=2)(op.x, u0, zero)
    dA, dB = jax.jacfwd(lambda f: jax.jacfwd(F, argnums=(0, 1))(op.x, u0, f))(zero)
    E_y = jax.jacfwd(Y, argnums=2)(op.x, u0, zero)
    dC = jax.jacfwd(lambda f: jax.jacfwd(Y, argnums=0)(op.x, u0, f))(zero)
    return LinearFaultModel(ss, fault, E_f, dA, dB, E_y, dC)


def simulate_linear(ss: StateSpace, times, u, *, x0=None, disturbance=None, output_offset=None):
    """Response of ``dx/dt = A x + B u + e``, ``y = C x + D u + e_y`` on ``times`` [s].

    Args:
        ss: the linear model (deviations from its operating point).
        times: increasing sample times [s].
        u: input deviations at ``times``: a dict input name -> array (held constant from each
            sample to the next, zero-order hold), or an array (len(times), n_inputs).
        x0: initial state deviation (default 0).
        disturbance: constant state-derivative term ``e`` (e.g. ``E_f * f``), (n,).
        output_offset: constant output term ``e_y`` (e.g. ``E_y * f``), (p,).

    Returns (x, y): state and output deviations at ``times``. Exact for held inputs: each
    interval uses the matrix exponential of the augmented system, in scaled states.
    """
    ts = jnp.asarray(times)
    if isinstance(u, Mapping):
        u = jnp.stack([jnp.asarray(u[n]) * jnp.ones_like(ts) for n in ss.input_names], axis=1)
    u = jnp.asarray(u)
    n, m = ss.A.shape[0], ss.B.shape[1]
    A, B, C = ss.scaled
    s = ss.scale
    e = jnp.zeros(n) if disturbance is None else jnp.asarray(disturbance) / s
    z0 = jnp.zeros(n) if x0 is None else jnp.asarray(x0) / s
    # augmented generator for [z; u; 1] with u and the constant held
    M = jnp.zeros((n + m + 1, n + m + 1))
    M = M.at[:n, :n].set(A).at[:n, n : n + m].set(B).at[:n, n + m].set(e)

    def step(z, k):
        dt = ts[k + 1] - ts[k]
        Phi = expm(M * dt)
        zu = jnp.concatenate([z, u[k], jnp.ones(1)])
        z_next = (Phi @ zu)[:n]
        return z_next, z_next

    _, zs = jax.lax.scan(step, z0, jnp.arange(ts.shape[0] - 1))
    z = jnp.concatenate([z0[None], zs])
    x = z * s
    y = (C @ z.T).T + u @ ss.D.T
    if output_offset is not None:
        y = y + jnp.asarray(output_offset)
    return x, y
