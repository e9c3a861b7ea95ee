"""Sensors: the LVDT with demodulator lag (seed 000 eq. 12, ``tau de_p/dt = K_LVDT x_p - e_p``),
a part of the valve's loop; and the first-order lag of a bench sensor (a flow meter, a pressure
transducer: :class:`SensorLag`, :func:`first_order_lag`), applied to a model prediction after
the simulation, as the bench's instrument is no part of the valve."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..parameters import Section, parameter
from ..parts import AbstractSensor

__all__ = ["LVDT", "LVDTSensor", "SensorLag", "first_order_lag"]


class LVDT(Section):
    """First-order LVDT position transducer."""

    K_lvdt: jnp.ndarray = parameter("V/m", (1e-3, 1e6), "LVDT gain K_LVDT")
    tau: jnp.ndarray = parameter("s", (1e-7, 1.0), "LVDT / demodulator time constant tau_LVDT")

    def voltage_rate(self, e_p, x_p):
        """de_p/dt [V/s] at ram position ``x_p`` [m]."""
        return (self.K_lvdt * x_p - e_p) / self.tau


class LVDTSensor(AbstractSensor):
    """The LVDT of section ``section`` (an :class:`LVDT`) on the state ``measures`` (the ram
    position ``x_p``), as a part: its output voltage ``e_p`` [V] is its one state (eq. 12),
    scaled by ``K_LVDT`` times the measured state's scale."""

    section: str = eqx.field(static=True, default="lvdt")
    state: str = eqx.field(static=True, default="x_p")
    signal: str = eqx.field(static=True, default="e_p")

    @property
    def measures(self):
        return (self.state,)

    @property
    def states(self):
        return {self.signal: "V"}

    @property
    def output_units(self):
        return {self.signal: "V"}

    def scales(self, p, env):
        return {self.signal: getattr(p, self.section).K_lvdt * env[self.state]}

    def rest(self, p, env):
        return {self.signal: 0.0}

    def derivatives(self, s, measured, p):
        e = s[self.signal]
        return {self.signal: getattr(p, self.section).voltage_rate(e, measured[self.state])}, {self.signal: e}


class SensorLag(Section):
    """A bench sensor's first-order lag ``tau dy_m/dt = y - y_m`` (a turbine or gear flow meter's
    averaging, a pressure transducer's filter): a nuisance parameter of a fit, not a valve part."""

    tau: jnp.ndarray = parameter("s", (1e-3, 100.0), "time constant of the bench sensor's first-order lag")


def first_order_lag(times, u, tau):
    """The reading ``y_m`` of a first-order sensor ``tau dy_m/dt = u - y_m`` [units of ``u``] at
    ``times`` [s] (increasing), starting at rest at ``u[0]``, for an input ``u`` linear between
    samples: the exact first-order-hold (ramp-invariant) discretisation (Franklin, Powell &
    Workman, "Digital Control of Dynamic Systems", the triangle-hold equivalent; what
    ``scipy.signal.lsim`` computes), with ``a = exp(-h / tau)`` over a step ``h``::

        y_{k+1} = a y_k + (1 - a) u_k + (u_{k+1} - u_k) (1 - (1 - a) tau / h)

    exact for any step (no stability limit), in time order by ``lax.scan``; differentiable in
    ``u`` and ``tau``."""
    t = jnp.asarray(times, dtype=jnp.float64)
    u = jnp.asarray(u, dtype=jnp.float64)
    h = jnp.diff(t)
    a = jnp.exp(-h / tau)
    one_minus_a = -jnp.expm1(-h / tau)
    ramp = 1.0 - one_minus_a * tau / h  # -> h / (2 tau) for h << tau (absolute error ~1e-16)

    def step(y, k):
        a_k, b_k, r_k, u0, u1 = k
        y = a_k * y + b_k * u0 + r_k * (u1 - u0)
        return y, y

    _, ys = jax.lax.scan(step, u[0], (a, one_minus_a, ramp, u[:-1], u[1:]))
    return jnp.concatenate([u[:1], ys])
