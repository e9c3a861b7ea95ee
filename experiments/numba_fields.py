"""The scaled field of a numba-compiled right-hand side, its Jacobian and classical RK4, for any
port ``rhs(x, u, P, d)`` (state ``x``, drive ``u``, parameter vector ``P``, derivative written
into ``d``): one copy serves the direct-drive valve's port (``experiments/numba_ddv.py``) and the
DREHSV's (``experiments/numba_drehsv.py``). Each port wraps these with its own ``rhs``; they are
inlined into the wrapper (numba caches no function that takes another as an argument, and the
call is then as direct as a hand-written one).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def field(rhs, z, u, P, scale, xbuf, out):
    """``out = rhs(z scale) / scale``: the field of the scaled state ``z = x / scale``."""
    for j in range(z.shape[0]):
        xbuf[j] = z[j] * scale[j]
    rhs(xbuf, u, P, out)
    for j in range(z.shape[0]):
        out[j] /= scale[j]


@numba.njit(cache=True, inline="always")
def scaled(rhs, z, u, P, scale):
    """dz/dt of the scaled state (a new array)."""
    out = np.empty(z.shape[0])
    field(rhs, z, u, P, scale, np.empty(z.shape[0]), out)
    return out


@numba.njit(cache=True, inline="always")
def jacobian(rhs, z, u, P, scale):
    """Forward-difference Jacobian of :func:`scaled` (compiled: what scipy would otherwise do in Python)."""
    n = z.shape[0]
    f0 = scaled(rhs, z, u, P, scale)
    J = np.empty((n, n))
    zz = z.copy()
    for j in range(n):
        h = 1.5e-8 * max(1.0, abs(z[j]))
        zz[j] = z[j] + h
        J[:, j] = (scaled(rhs, zz, u, P, scale) - f0) / h
        zz[j] = z[j]
    return J


@numba.njit(cache=True, inline="always")
def rk4(rhs, z0, n_steps, every, dt, P, scale, u):
    """Classical RK4 with the fixed step ``dt`` [s] from ``z0`` (scaled), ``n_steps`` steps; the
    state after every ``every``-th step (and at the start): ``(n_steps // every + 1, n)``."""
    n = z0.shape[0]
    out = np.empty((n_steps // every + 1, n))
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    y, ys, xbuf = z0.copy(), np.empty(n), np.empty(n)
    out[0] = y
    for step in range(n_steps):
        field(rhs, y, u, P, scale, xbuf, k1)
        for j in range(n):
            ys[j] = y[j] + 0.5 * dt * k1[j]
        field(rhs, ys, u, P, scale, xbuf, k2)
        for j in range(n):
            ys[j] = y[j] + 0.5 * dt * k2[j]
        field(rhs, ys, u, P, scale, xbuf, k3)
        for j in range(n):
            ys[j] = y[j] + dt * k3[j]
        field(rhs, ys, u, P, scale, xbuf, k4)
        for j in range(n):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if (step + 1) % every == 0:
            out[(step + 1) // every] = y
    return out
