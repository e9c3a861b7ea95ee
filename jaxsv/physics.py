"""Shared physics primitives: smooth ramps and signs, the regularised orifice law, smooth hard
stops, smooth Coulomb friction and the chamber pressure equation.

Every component calls these; none re-implements them. All are pure, differentiable everywhere
(finite first derivatives, also at zero pressure drop and zero velocity) and work under
``jit``/``vmap``/``grad``. Each regularisation width is an argument in the quantity's own unit
(metres for openings, m/s for velocities), never a bare number.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = [
    "smooth_pos",
    "smooth_abs",
    "smooth_sign",
    "orifice_flow",
    "laminar_gap_flow",
    "resistance_flow",
    "smooth_stop_force",
    "coulomb_friction",
    "stribeck_friction",
    "chamber_pressure_rate",
]


def smooth_pos(x, width):
    """Smooth ramp ``max(x, 0)``: ``width * softplus(x / width)``.

    Equals ``x`` for ``x >> width`` and decays to zero like ``width * exp(x / width)`` for
    ``x << -width``; at ``x = 0`` it is ``width * ln 2``. Units: those of ``x`` and ``width``.
    The softplus is :func:`_softplus`: derivatives exact to every order, in fewer operations
    than ``jnp.logaddexp``'s.
    """
    return width * _softplus(x / width)


def smooth_abs(x, width):
    """Smooth ``|x|``: ``sqrt(x^2 + width^2) - width`` (zero at zero, slope 0 there)."""
    return jnp.sqrt(x * x + width * width) - width


def smooth_sign(x, width):
    """Smooth ``sign(x)``: ``tanh(x / width)``."""
    return jnp.tanh(x / width)


def orifice_flow(cd, area, hydraulic_diameter, dp, rho, nu, reynolds_critical):
    """Volume flow through a sharp-edged orifice [m^3/s], positive in the direction of ``dp``.

    Turbulent law (Merritt, "Hydraulic Control Systems", ch. 3, orifice flow; seed 000 eq. 13)
    ``Q = cd * A * sqrt(2 |dp| / rho) * sign(dp)`` blended smoothly into laminar flow near zero::

        Q = cd * A * sqrt(2 / rho) * dp / (dp^2 + p_cr^2)^(1/4)

    with the transition pressure ``p_cr = (rho / 2) * (Re_cr * nu / (cd * D_h))^2``, where the
    jet Reynolds number ``v D_h / nu`` reaches ``Re_cr`` (the definition of the Simscape
    "Fixed Orifice" block; Re_cr ~ 10-12 for sharp edges). Far from zero (``|dp| >> p_cr``) this
    is the turbulent law to ``O((p_cr / dp)^2)``; near zero it is linear in ``dp`` (laminar),
    so the derivative is finite everywhere. Written as ``dp * D_h / (dp^2 D_h^4 + c^2)^(1/4)``
    so that a closing orifice (``D_h -> 0``) goes smoothly to zero flow.

    Args:
        cd: discharge coefficient [-].
        area: flow area [m^2], >= 0.
        hydraulic_diameter: 4 * area / wetted perimeter [m], >= 0.
        dp: pressure drop, upstream minus downstream [Pa].
        rho: density [kg/m^3].
        nu: kinematic viscosity [m^2/s].
        reynolds_critical: jet Reynolds number of the laminar-turbulent transition [-], > 0.
    """
    c = 0.5 * rho * (reynolds_critical * nu / cd) ** 2  # p_cr * D_h^2 [Pa m^2]
    dh2 = hydraulic_diameter * hydraulic_diameter
    return cd * area * jnp.sqrt(2.0 / rho) * dp * hydraulic_diameter / _fourth_root(dp * dp * dh2 * dh2 + c * c)


def laminar_gap_flow(width, clearance, length, dp, mu):
    """Laminar leakage through a thin annular (or slot) gap [m^3/s] (Merritt ch. 3, flow
    between parallel plates): ``Q = width * c^3 * dp / (12 * mu * L)``.

    Args:
        width: gap width normal to the flow (pi*d for a full annulus) [m].
        clearance: radial clearance c [m].
        length: length of the sealing land along the flow [m], > 0.
        dp: pressure drop [Pa].
        mu: dynamic viscosity [Pa s].
    """
    return width * clearance**3 * dp / (12.0 * mu * length)


def resistance_flow(r_laminar, r_turbulent, dp, r_series=0.0):
    """Flow [m^3/s] through an orifice of laminar resistance ``r_laminar`` and turbulent
    resistance ``r_turbulent``, blended as :func:`orifice_flow` (the Simscape transition law,
    written in resistances), in series with a laminar resistance ``r_series`` (a sealing land)::

        Q = dp / (r_series + (r_laminar^4 + r_turbulent^2 dp^2)^(1/4))

    The orifice alone: laminar ``dp / r_laminar`` near zero drop, turbulent ``sign(dp)
    sqrt(|dp| / r_turbulent)`` (Merritt ch. 3) far from it, to ``O((r_laminar^2 / (r_turbulent
    dp))^2)``; :func:`orifice_flow` is it with ``r_turbulent = rho / (2 (cd A)^2)``,
    ``r_laminar = Re_cr mu / (2 cd^2 A D_h)``. In series the orifice's secant resistance is
    taken at the whole drop: exact when the flow is laminar (resistances add) or when either
    part dominates. Smooth; slope ``1 / (r_series + r_laminar)`` at ``dp = 0``.

    Args:
        r_laminar: the orifice's linear resistance [Pa s/m^3], > 0.
        r_turbulent: its quadratic resistance [Pa s^2/m^6], >= 0.
        dp: pressure drop, upstream minus downstream [Pa].
        r_series: laminar resistance in series [Pa s/m^3], >= 0.
    """
    x = r_turbulent * dp / (r_laminar * r_laminar)
    return dp / (r_series + r_laminar * _fourth_root(1.0 + x * x))


def smooth_stop_force(x, v, x_max, stiffness, damping, width):
    """Force of a pair of symmetric end stops at ``+-x_max`` [N] (or [N m] for rotations).

    A stiff spring ``stiffness * penetration`` plus a damper ``damping * v`` that engage
    smoothly: penetration is ``smooth_pos(|x| - x_max, width)`` on each side, and the damper is
    weighted by the logistic of the penetration, so the force is C-infinity in ``x`` and ``v``
    (JAX_NOTES sec. 4, route (a): a smooth penalty rather than events). ``width`` [m] is the
    contact compliance length over which the stop engages; the force opposes penetration.
    """
    pen_hi, w_hi = _softplus_and_logistic((x - x_max) / width)
    pen_lo, w_lo = _softplus_and_logistic((-x - x_max) / width)
    return -stiffness * width * (pen_hi - pen_lo) - damping * v * (w_hi + w_lo)


@jax.custom_jvp
def _softplus_and_logistic(z):
    """``(softplus(z), logistic(z))``, sharing one ``exp(-|z|)``: ``softplus(z) = max(z, 0) +
    log1p(exp(-|z|))`` (:func:`smooth_pos` at unit width) and ``logistic(z) = 1 / (1 + exp(-z))``,
    its derivative, written for every ``z`` without overflow (two transcendental functions
    instead of five: the solvers evaluate every end stop six times a step). The derivatives are
    given exactly (``softplus' = logistic``, ``logistic' = logistic (1 - logistic)``): autodiff
    through ``|z|`` and ``max`` would be wrong at ``z = 0``."""
    e = jnp.exp(-jnp.abs(z))
    return jnp.maximum(z, 0.0) + jnp.log1p(e), jnp.where(z >= 0.0, 1.0, e) / (1.0 + e)


@_softplus_and_logistic.defjvp
def _softplus_and_logistic_jvp(primals, tangents):
    (z,), (dz,) = primals, tangents
    sp, lg = _softplus_and_logistic(z)
    return (sp, lg), (lg * dz, lg * (1.0 - lg) * dz)


@jax.custom_jvp
def _softplus(z):
    """The softplus of :func:`_softplus_and_logistic` alone (a program that does not
    differentiate it computes no logistic); its derivatives are that function's."""
    return jnp.maximum(z, 0.0) + jnp.log1p(jnp.exp(-jnp.abs(z)))


@_softplus.defjvp
def _softplus_jvp(primals, tangents):
    (z,), (dz,) = primals, tangents
    sp, lg = _softplus_and_logistic(z)
    return sp, lg * dz


def _fourth_root(x):
    """``x ** 0.25`` for ``x >= 0`` as two square roots (a power is an exponential of a
    logarithm: two transcendental functions and more; a square root is one instruction)."""
    return jnp.sqrt(jnp.sqrt(x))


def coulomb_friction(v, force, velocity_width):
    """Smooth Coulomb friction [N]: ``-force * tanh(v / velocity_width)`` (JAX_NOTES sec. 4).

    ``velocity_width`` [m/s] is the velocity below which friction falls off linearly
    (a viscous approximation of sticking); keep it well below the velocities of interest.
    """
    return -force * jnp.tanh(v / velocity_width)


def stribeck_friction(v, coulomb, stiction, stribeck_velocity, velocity_width):
    """Smooth stiction-Coulomb friction [N] (Armstrong-Helouvry's static map, the form of
    AMESim's spool-friction submodels)::

        F = -(F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / velocity_width)

    ``coulomb`` F_c and ``stiction`` F_s [N] (F_s >= F_c), ``stribeck_velocity`` v_s [m/s]
    where the breakaway excess decays, ``velocity_width`` [m/s] the smoothing of the sign
    (:func:`coulomb_friction` is the case F_s = F_c). Viscous friction is added by the caller.
    """
    level = coulomb + (stiction - coulomb) * jnp.exp(-((v / stribeck_velocity) ** 2))
    return coulomb_friction(v, level, velocity_width)


def chamber_pressure_rate(beta, volume, net_inflow, volume_rate):
    """Pressure rate of a compressible oil volume [Pa/s] (Merritt ch. 3, continuity with
    compressibility; seed 000 eqs. 6, 7, 10, 11)::

        dP/dt = beta / V * (Q_in - dV/dt)

    Args:
        beta: effective bulk modulus at the chamber pressure [Pa].
        volume: current chamber volume [m^3], > 0.
        net_inflow: volume flow into the chamber, all ports and leaks summed [m^3/s]
            (flow positive into the volume: the project's one sign convention).
        volume_rate: dV/dt from the moving boundary [m^3/s].
    """
    return beta / volume * (net_inflow - volume_rate)
