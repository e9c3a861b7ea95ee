"""The direct-drive valve (seed 003) on the no-load bench as numba-compiled code: the baseline a
performance-minded user would write, for ``experiments/benchmark_simulate.py --ddv-only``.

An independent port of the open-loop DDV's 11 states (driven-section currents ``i`` (4), shorted-
section currents ``k`` (4), spool ``x_v``, ``v_v``, friction deformation ``z``), written from the
equations in the docstrings of ``jaxsv/components/force_motor.py`` (eqs. 4-7),
``elastoplastic.py`` (eqs. 9-11) and ``direct_drive_spool.py`` (eq. 8): the same equations, the
parameters read from one flat float64 vector. On the no-load bench (ports at half supply, no flow
force in the model) the hydraulics feed nothing back into the states, so the port flows are not
computed. The coils' 8 x 8 inductance system ``(D + u w^T) r = b`` (a diagonal of own dispersion
and open-circuit terms plus the rank-one flux-summed mutual term) is solved exactly by its
rank-one structure (Sherman-Morrison): O(8) instead of an 8 x 8 elimination.

Beside the right-hand side: :func:`scaled_rhs` / :func:`scaled_jacobian` (``dz/dt = f(z s) / s``
and its forward-difference Jacobian, for ``scipy.integrate``), and :func:`rk4_solve` /
:func:`rk4_batch`, the classical fixed-step Runge-Kutta (the paper's ``ode4``), the batch over
all cores (numba ``prange``); the numerics are ``experiments/numba_fields.py``'s on this ``rhs``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from experiments import numba_fields as nf
from experiments.numba_reference import _stop

N_COILS = 4
N_STATES = 2 * N_COILS + 3  # i (4), k (4), x_v, v_v, z
TURN_FLOOR, DRIVEN_FLOOR = 1e-3, 0.1  # the branch floors eps, eps_d of force_motor.py's docstring
VELOCITY_WIDTH = 1e-7  # m/s: the smoothing of |x'| in the friction rate (elastoplastic.py)

# offsets into the flat parameter vector (the order of :func:`parameter_vectors`)
T, K_F, K_M, GAP, BETA, ALPHA_B, T_REF_M = range(7)
R_C, L_SELF, L_MUT, R_S, K_SA, V_SAT, ALPHA_R, T_REF_C = 7, 11, 12, 13, 14, 15, 16, 17
SHORT, CONNECTED, HARDOVER = 18, 22, 26
MASS, C_S, K_S, X_MAX, K_STOP, C_STOP, STOP_W = range(30, 37)
K_FR, Z_SL, STICK, SIGMA1, I_MAX = range(37, 42)


def parameter_vectors(p) -> np.ndarray:
    """Flat parameter vector(s) of a DDV parameter set, ``(42,)``, or ``(n, 42)`` for a batch
    built with ``jax.vmap`` (every leaf with a leading batch axis)."""
    m, c, s, f = p.motor, p.coils, p.spool, p.friction
    leaves = (p.supply1.temperature, m.K_F, m.K_m, m.gap, m.beta, m.alpha_B, m.T_ref,
              c.R_c, c.L_self, c.L_mutual, c.R_s, c.K_sa, c.V_sat, c.alpha_R, c.T_ref, c.short, c.connected, c.hardover,
              s.mass, s.C_s, s.K_s, s.x_max, s.k_stop, s.c_stop, s.stop_width,
              f.K_fr, f.z_sl, f.stick_ratio, f.sigma1, c.i_max)
    batch = np.shape(p.supply1.temperature)
    return np.concatenate([np.reshape(np.asarray(v, np.float64), batch + (-1,)) for v in leaves], axis=-1)


def state_scales(P: np.ndarray) -> np.ndarray:
    """Typical magnitude of each state (currents: i_max; x_v: travel; v_v: travel at 30 Hz; z: z_sl)
    for parameter vector(s) ``P``."""
    i = np.repeat(P[..., I_MAX, None], 2 * N_COILS, axis=-1)
    x = P[..., X_MAX, None]
    return np.concatenate([i, x, x * 2.0 * np.pi * 30.0, P[..., Z_SL, None]], axis=-1)


def rest_state(P: np.ndarray) -> np.ndarray:
    """The valve at rest (every current zero, spool at the null, no friction deformation) for
    parameter vector(s) ``P``."""
    return np.zeros(np.shape(P)[:-1] + (N_STATES,))


@numba.njit(cache=True, nogil=True)
def rhs(x, i_com, P, d):
    """dx/dt of the 11 states into ``d`` at coil current commands ``i_com`` (4,) [A]."""
    Tk = P[T]
    v, xv, z = x[9], x[8], x[10]
    # magnet remanence ratio tau and back-EMF constant K_b = K_F tau
    tau = 1.0 + P[ALPHA_B] * (Tk - P[T_REF_M])
    K_b = P[K_F] * tau
    L_l = P[L_SELF] - P[L_MUT]
    heat = 1.0 + P[ALPHA_R] * (Tk - P[T_REF_C])
    # eqs. 5-7 per branch b (0-3 driven, 4-7 shorted): c_b [g_b (R i_b + K_b v) + sum_q L_bq di_q/dt - V_b]
    # + (1 - c_b) [L_self di_b/dt + R i_b] = 0, L_bq = g_b g_q L_m + delta_bq own_b L_l; written
    # (D + u w^T) r = rhs_b with D_b = c_b own_b L_l + (1 - c_b) L_self, u_b = c_b g_b, w_q = L_m g_q
    y = np.empty(2 * N_COILS)  # D^-1 (right side)
    u = np.empty(2 * N_COILS)  # D^-1 u
    w = np.empty(2 * N_COILS)
    M = 0.0
    for b in range(2 * N_COILS):
        j = b % N_COILS
        s = P[SHORT + j]
        if b < N_COILS:
            g, own, cb = 1.0 - s, math.sqrt((1.0 - s) ** 4 + DRIVEN_FLOOR**4), P[CONNECTED + j]
            amp = P[V_SAT] * math.tanh(P[K_SA] * P[R_S] * (i_com[j] - x[b]) / P[V_SAT])
            h = P[HARDOVER + j]
            V = (1.0 - h) * amp + h * P[V_SAT]
        else:
            g, own, cb, V = s, s * s + TURN_FLOOR**2, 1.0, 0.0
        R = P[R_C + j] * heat
        cur = x[b]
        M += g * cur
        D = cb * own * L_l + (1.0 - cb) * P[L_SELF]
        y[b] = (cb * (V - (g + TURN_FLOOR**2) * R * cur - g * K_b * v) - (1.0 - cb) * R * cur) / D
        u[b] = cb * g / D
        w[b] = P[L_MUT] * g
    # Sherman-Morrison: r = D^-1 b - D^-1 u (w . D^-1 b) / (1 + w . D^-1 u)
    num = den = 0.0
    for b in range(2 * N_COILS):
        num += w[b] * y[b]
        den += w[b] * u[b]
    f = num / (1.0 + den)
    for b in range(2 * N_COILS):
        d[b] = y[b] - u[b] * f
    # force motor (eq. 4): two axial gaps, magnet MMF i_W tau and coil MMF M
    F0 = P[K_M] * P[GAP] / (4.0 * P[BETA])
    m = M / (P[K_M] * P[GAP] / (P[BETA] * P[K_F]) * tau)
    bu = P[BETA] * xv / P[GAP]
    F_m = F0 * tau * tau * ((1.0 + m) ** 2 / (1.0 - bu) ** 2 - (1.0 - m) ** 2 / (1.0 + bu) ** 2)
    # elastoplastic friction (eqs. 9-11)
    z_sl = P[Z_SL]
    z_st = P[STICK] * z_sl
    r = min(max((abs(z) - z_st) / (z_sl - z_st), 0.0), 1.0)
    alpha = math.sin(0.5 * math.pi * r) ** 2
    dz = v - alpha * (math.sqrt(v * v + VELOCITY_WIDTH**2) - VELOCITY_WIDTH) * z / z_sl
    F_fr = -P[K_FR] * z - P[SIGMA1] * dz
    # spool (eq. 8) with its end stops
    F_stop = _stop(xv, v, P[X_MAX], P[K_STOP], P[C_STOP], P[STOP_W])
    d[8] = v
    d[9] = (F_m + F_fr + F_stop - P[C_S] * v - P[K_S] * xv) / P[MASS]
    d[10] = dz


@numba.njit(cache=True, nogil=True)
def scaled_rhs(z, t, P, scale, i_com):
    """dz/dt for z = x / scale at constant coil commands ``i_com`` (4,) [A], in ``odeint``'s
    argument order ``(y, t, *args)``."""
    return nf.scaled(rhs, z, i_com, P, scale)


@numba.njit(cache=True, nogil=True)
def scaled_jacobian(z, t, P, scale, i_com):
    """Forward-difference Jacobian of :func:`scaled_rhs` (compiled)."""
    return nf.jacobian(rhs, z, i_com, P, scale)


@numba.njit(cache=True, nogil=True)
def rk4_solve(z0, n_steps, every, dt, P, scale, i_com):
    """Classical RK4 with the fixed step ``dt`` [s] from ``z0`` (scaled), ``n_steps`` steps; the
    state after every ``every``-th step (and at the start): ``(n_steps // every + 1, 11)``."""
    return nf.rk4(rhs, z0, n_steps, every, dt, P, scale, i_com)


@numba.njit(parallel=True, cache=True)
def rk4_batch(Z0, n_steps, every, dt, Ps, scales, i_com):
    """:func:`rk4_solve` for every row of ``Z0``/``Ps``/``scales``, over all cores (numba prange):
    ``(batch, n_steps // every + 1, 11)``."""
    out = np.empty((Z0.shape[0], n_steps // every + 1, N_STATES))
    for b in numba.prange(Z0.shape[0]):
        out[b] = rk4_solve(Z0[b], n_steps, every, dt, Ps[b], scales[b], i_com)
    return out
