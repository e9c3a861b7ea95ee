"""Permanent-magnet linear force motor with four flux-summed coils, each on a current-loop
servo-amplifier, and the coil failures of seed 003 (Di Rito & Galatolo 2008, eqs. 1-7).

**Force (eq. 4).** ``F_m = f0(x) W_m^2 + f1(x) W_m sum N_j i_j + f2(x) (sum N_j i_j)^2``. The
paper gives the form, not the functions; ours come from the simplest magnetic circuit with that
form (Fitzgerald & Kingsley's virtual work on two axial gaps ``g0 -+ x``, the magnet MMF ``W_m``
in both, the summed coil MMF adding on one side and subtracting on the other)::

    F = F0 tau^2 [ (1 + m/tau)^2 / (1 - beta u)^2 - (1 - m/tau)^2 / (1 + beta u)^2 ]

with ``u = x / g0``, ``beta`` the share of the magnet loop's reluctance in the working gaps,
``m = M / i_W`` the coil MMF over the magnet's (``M = sum_j n_j i_j / N`` [A], the flux-summed
current of a full coil's turns ``N``), and ``tau = W_m(T) / W_m(T_ref) = 1 + alpha_B (T - T_ref)``
the magnet's remanence at temperature. Expanded this is eq. 4 with ``f2 = f0`` (odd in x) and
``f1`` even in x. ``F0``, ``i_W`` follow from the null slopes the parameter file gives: the force
constant per coil ``K_F = dF/dM = 4 F0 / i_W`` and the magnet's negative stiffness
``K_m = dF/dx = 4 F0 beta / g0`` (both at ``T_ref``).

**Coils (eqs. 5-7).** Each coil ``j`` is two *branches*: the driven section (``N (1 - s_j)``
turns, current ``i_j``, what its amplifier senses) and the shorted section (``N s_j`` turns,
current ``k_j``), ``s_j`` the fraction of turns shorted (0 healthy, 1 total short). Branch ``b``
of turn fraction ``g_b`` has the resistance ``g_b R_c`` (eq. 7) and the inductances of the
paper's flux scheme (Fig. 4: one net flux linking every coil, one dispersion flux per branch)
``L_bq = g_b g_q L_m + delta_bq g_b^2 L_l`` with ``L_m`` the mutual inductance of two whole
coils and ``L_l = L_self - L_m``. Eqs. 5 and 6::

    g_b (R_c i_b + K_b x') + sum_q L_bq di_q/dt = V_b      (V_b: the amplifier; 0 for a short)

with the amplifier ``V = V_sat tanh(K_sa R_s (i_com - i) / V_sat)`` (eq. 5 with its output
limited to the rail). The inductance matrix is singular where a branch has no turns (a healthy
coil's shorted section, a totally shorted coil's driven section), so each branch's own
dispersion term carries a floor ``(g_b^2 + eps^2) L_l`` and its resistance ``(g_b + eps^2) R_c``,
``eps`` = :data:`TURN_FLOOR`: a branch of no turns is then a loop of its own that links nothing
(a shorted section of ``s = 0`` decays with ``L_l / R_c``, so ``k = 0`` at rest stays 0: exactly
the healthy coil, and steady states stay regular) or follows its amplifier through ``eps^2 L_l``
(a dead short: its current is the command and moves nothing). Above ``s ~ 10 eps`` the floor
changes the physics by less than ``1 %``. A driven section's floor is larger,
``(g^4 + eps_d^4)^(1/2) L_l`` with ``eps_d = 0.1`` (5e-5 of a healthy coil's own term): a
totally shorted coil's amplifier then drives its dead short with a 0.3 us time constant
instead of 30 ps, which an implicit solver's Newton iteration survives when the amplifier
saturates; it changes nothing the valve feels (the section has no turns). The 8 x 8 system is
a positive diagonal plus the rank-one flux-summed term, solved exactly by the Sherman-Morrison
formula (differentiable, no factorisation).

Failures per coil: ``short`` (continuous, eqs. 6-7), ``connected`` (open circuit at 0: the row
of the driven section blends into ``L_self di/dt = -R_c i``, so no current flows and the
amplifier sees zero current), ``hardover`` (1: the amplifier's output pinned at ``+V_sat``).
Copper resistance rises with temperature ``R_c (1 + alpha_R (T - T_ref))``.

As in eq. 5 the back-EMF constant ``K_b`` and the inductances are constants (the motional
EMF of the position-dependent f1, f2 terms is left out, as the paper does).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["ForceMotor", "DirectDriveCoils", "TURN_FLOOR", "DRIVEN_FLOOR", "N_COILS", "own_dispersion"]

N_COILS = 4
TURN_FLOOR = 1e-3  # eps: turn fraction of the smallest shorted-section inductance (module docstring)
DRIVEN_FLOOR = 0.1  # eps_d: the same for a driven section (a dead short's amplifier loop: 0.3 us)


def own_dispersion(g):
    """Own dispersion-inductance factor of the 8 branches (driven, then shorted) of turn
    fractions ``g``: ``g^2`` floored (see the module docstring) by ``eps^2`` on a shorted section
    and by ``(g^4 + eps_d^4)^(1/2)`` on a driven one (``eps_d`` = :data:`DRIVEN_FLOOR`)."""
    d, s = g[:N_COILS], g[N_COILS:]
    return jnp.concatenate([jnp.sqrt(d**4 + DRIVEN_FLOOR**4), s**2 + TURN_FLOOR**2])


class ForceMotor(Section):
    """Magnet, gaps and temperature behaviour of the linear force motor (eq. 4)."""

    K_F: jnp.ndarray = parameter("N/A", (1e-3, 1e4), "force constant per coil at null, f1 W_m N (eq. 4)")
    K_m: jnp.ndarray = parameter("N/m", (0.0, 1e7), "magnetic negative stiffness at null, f0' W_m^2 (eq. 4)")
    gap: jnp.ndarray = parameter("m", (1e-5, 0.05), "axial air gap g0 of each side at null")
    beta: jnp.ndarray = parameter("1", (1e-3, 0.999), "share of the magnet loop's reluctance in the working gaps")
    alpha_B: jnp.ndarray = parameter("1/K", (-0.01, 0.0), "temperature coefficient of the magnet's remanence")
    T_ref: jnp.ndarray = parameter("K", (200.0, 450.0), "temperature of the null slopes K_F, K_m")

    def remanence_ratio(self, T):
        """tau = W_m(T) / W_m(T_ref) [-] at temperature ``T`` [K]."""
        return 1.0 + self.alpha_B * (T - self.T_ref)

    @property
    def i_W(self):
        """Magnet MMF as a full coil's current, W_m / N = K_m g0 / (beta K_F) [A]."""
        return self.K_m * self.gap / (self.beta * self.K_F)

    def force(self, x, M, T):
        """Magnetic force F_m [N] at armature position ``x`` [m], flux-summed current ``M`` [A]
        (sum over branches of turn fraction x current) and temperature ``T`` [K]."""
        tau = self.remanence_ratio(T)
        F0 = self.K_m * self.gap / (4.0 * self.beta)
        bu = self.beta * x / self.gap
        m = M / (self.i_W * tau)
        return F0 * tau**2 * ((1.0 + m) ** 2 / (1.0 - bu) ** 2 - (1.0 - m) ** 2 / (1.0 + bu) ** 2)

    def back_emf_constant(self, T):
        """K_b of a whole coil [V s/m] (= K_F by energy conservation, at the magnet's temperature)."""
        return self.K_F * self.remanence_ratio(T)


class DirectDriveCoils(Section):
    """The four coils, their servo-amplifiers and failure states (eqs. 5-7); per-coil leaves
    have one entry per coil (``coils.short[1]`` is coil 2)."""

    R_c: jnp.ndarray = parameter("ohm", (1e-2, 1e4), "resistance of each whole coil at T_ref", shape=(N_COILS,))
    L_self: jnp.ndarray = parameter("H", (1e-6, 10.0), "self-inductance L_jj of a whole coil")
    L_mutual: jnp.ndarray = parameter("H", (0.0, 10.0), "mutual inductance L_jk of two whole coils (flux-summed)")
    R_s: jnp.ndarray = parameter("ohm", (1e-3, 1e4), "current-sense resistor of each servo-amplifier (eq. 5)")
    K_sa: jnp.ndarray = parameter("1", (0.0, 1e5), "servo-amplifier voltage gain on the sensed current error (eq. 5)")
    V_sat: jnp.ndarray = parameter("V", (0.1, 1e3), "servo-amplifier output limit")
    i_max: jnp.ndarray = parameter("A", (1e-5, 10.0), "maximum coil current (command limit)")
    i_rated: jnp.ndarray = parameter("A", (1e-5, 10.0), "rated bench command of each coil (four coils: most of the stroke)")
    alpha_R: jnp.ndarray = parameter("1/K", (0.0, 0.01), "temperature coefficient of the coil resistance (copper 3.93e-3)")
    T_ref: jnp.ndarray = parameter("K", (200.0, 450.0), "temperature of R_c")
    short: jnp.ndarray = parameter("1", (0.0, 1.0), "fraction of each coil's turns shorted (0 healthy, 1 total short)", shape=(N_COILS,))
    connected: jnp.ndarray = parameter("1", (0.0, 1.0), "connection of each coil: 1 connected, 0 open circuit", shape=(N_COILS,))
    hardover: jnp.ndarray = parameter("1", (0.0, 1.0), "hardover of each amplifier: 1 its output pinned at +V_sat", shape=(N_COILS,))

    def fractions(self):
        """Turn fractions of the 8 branches, driven sections first then shorted ones [-]."""
        return jnp.concatenate([1.0 - self.short, self.short])

    def mmf(self, i, k):
        """Flux-summed current M = sum_b g_b i_b [A] from driven ``i`` and shorted ``k`` currents (4,)."""
        return jnp.sum((1.0 - self.short) * i + self.short * k)

    def amplifier_voltage(self, i_com, i):
        """Output of each servo-amplifier [V] (eq. 5, limited to the rail; hardover blends to +V_sat)."""
        v = self.V_sat * jnp.tanh(self.K_sa * self.R_s * (i_com - i) / self.V_sat)
        return (1.0 - self.hardover) * v + self.hardover * self.V_sat

    def current_rates(self, i, k, i_com, v, K_b, T):
        """(di/dt, dk/dt) [A/s] of the driven and shorted sections (4,) each, at spool velocity
        ``v`` [m/s], back-EMF constant ``K_b`` [V s/m], temperature ``T`` [K] (eqs. 5-6)."""
        g = self.fractions()
        R = self.R_c * (1.0 + self.alpha_R * (T - self.T_ref))
        R8 = jnp.concatenate([R, R])
        L_l = self.L_self - self.L_mutual
        c = jnp.concatenate([self.connected, jnp.ones(N_COILS)])  # row weight: open circuit on driven rows
        V = jnp.concatenate([self.amplifier_voltage(i_com, i), jnp.zeros(N_COILS)])
        cur = jnp.concatenate([i, k])
        # A = diag(c) (L_m g g^T + diag(own L_l)) + diag((1 - c) L_self): a positive diagonal plus
        # the rank-one flux-summed term, solved exactly by Sherman-Morrison
        d = c * own_dispersion(g) * L_l + (1.0 - c) * self.L_self
        u = c * self.L_mutual * g
        b = c * (V - (g + TURN_FLOOR**2) * R8 * cur - g * K_b * v) - (1.0 - c) * R8 * cur
        rates = b / d - (u / d) * jnp.dot(g, b / d) / (1.0 + jnp.dot(g, u / d))
        return rates[:N_COILS], rates[N_COILS:]

    def voltages(self, i, i_com):
        """Voltage across each coil's driven section [V] (the amplifier output reaching it)."""
        return self.connected * self.amplifier_voltage(i_com, i)
