"""Small dense linear solves in plain XLA operations.

``jnp.linalg.solve`` on the CPU calls LAPACK through jaxlib's FFI kernels (``getrf`` for the LU
factors, ``trsm`` for the triangular solves). Under ``vmap`` a kernel given a large batch
(more than about 2e5 flops of work, e.g. 1,200 systems of 13 states) splits it into tasks on
XLA's intra-op thread pool and blocks until they are done (``jax::ParallelBatchMap``). When
XLA runs two such kernels at once -- the Newton step of a steady state and its
differentiable final step, the primal and tangent solves of a Jacobian -- each on one thread
of a two-thread pool, both threads wait for tasks that no free thread will run: a deadlock
with no CPU use (seen with 52,000 steady states of a static fit on 2 cores: every thread in
a futex wait, two ``tf_XLAEigen`` threads in ``lapack_dtrsm_ffi`` -> ``ParallelBatchMap`` ->
``BlockingCounter::Wait``). :func:`solve` factors and solves in elementwise operations and
reductions only, which XLA vectorises over any batch without handing it to LAPACK.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["solve"]


def solve(A, b):
    """``x`` with ``A x = b`` for a small dense ``A`` (n x n, n up to a few tens): Gaussian
    elimination with partial pivoting (the algorithm of LAPACK ``getrf``/``getrs``, Golub & Van
    Loan alg. 3.4.1), written as ``n`` vectorised elimination steps and a back substitution.

    Args:
        A: (n, n) matrix.
        b: (n,) vector or (n, k) matrix.

    Returns ``x`` of ``b``'s shape. A singular ``A`` gives non-finite entries (as LAPACK's
    solve does). Works under ``jit``, ``vmap`` (any batch, no LAPACK call, see the module
    docstring) and forward and reverse differentiation in both arguments.
    """
    A = jnp.asarray(A)
    b = jnp.asarray(b)
    n = A.shape[-1]
    if A.ndim != 2 or A.shape[0] != n or b.shape[0] != n or b.ndim not in (1, 2):
        raise ValueError(f"solve needs A of shape (n, n) and b of shape (n,) or (n, k), got {A.shape} and {b.shape}")
    vector = b.ndim == 1
    dtype = jnp.result_type(A, b)
    M = jnp.concatenate([A.astype(dtype), (b[:, None] if vector else b).astype(dtype)], axis=1)
    rows = jnp.arange(n)

    def eliminate(k, M):
        p = jnp.argmax(jnp.where(rows >= k, jnp.abs(M[:, k]), -1.0))  # the largest pivot at or below row k
        rk, rp = M[k], M[p]
        M = M.at[p].set(rk).at[k].set(rp)
        f = jnp.where(rows > k, M[:, k] / rp[k], 0.0)
        return M - f[:, None] * rp[None, :]

    M = jax.lax.fori_loop(0, n, eliminate, M)
    U, y = M[:, :n], M[:, n:]

    def substitute(j, x):
        k = n - 1 - j
        return x.at[k].set((y[k] - U[k] @ x) / U[k, k])  # x[k+1:] known, x[:k+1] still 0

    x = jax.lax.fori_loop(0, n, substitute, jnp.zeros_like(y))
    return x[:, 0] if vector else x
