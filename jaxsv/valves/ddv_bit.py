"""The on-ground built-in test of the direct-drive valve (seed 003 sec. 4.1, Figs. 9-10).

Step 1: every coil current at zero, then the test current ``i_BIT`` on coil 1 alone and a static
measurement of the spool position ``x_1``; steps 2-4 the same for coils 2-4; step 5: coil ``j``
fails the test where ``|x_j - x_nom| > dx_th``. The paper takes ``i_BIT = i_max`` (``x_nom ~ 0.4
x_max``) and ``dx_th = 0.1 x_max``, and shows that a short of 20 % of a coil's turns passes (a
dormant failure) while 50 % is caught, and that the shorted section carries a transient current
of several times ``i_max``.

Here each step is a simulation of the open-loop valve from rest (``duration`` long, the spool
settled against its friction), the four steps one vmapped batch; :func:`built_in_test` is
pure and vmaps over parameter sets (fault magnitudes, temperatures). ``x_nom`` is the healthy
valve's value at the nominal temperature: the caller's ``nominal`` parameters (the test cannot
know the temperature it runs at, which is why the threshold cannot be small).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .. import parameters as P
from ..signals import Step
from ..simulate import simulate
from .ddv import N_COILS
from .ddv_family import FAMILY

__all__ = ["BitResult", "built_in_test", "coil_test", "healthy"]

DURATION = 0.3  # s per coil: 10 time constants of the 5.7 Hz spool
_START = 1e-3  # s: the test current's step
_SAMPLES = 301


class BitResult(NamedTuple):
    """Verdict of the built-in test, one entry per coil (arrays of shape ``(..., 4)``; SI)."""

    x_bit: jnp.ndarray  # static spool position with the coil alone at i_BIT [m]
    x_nominal: jnp.ndarray  # the healthy valve's value at the nominal temperature [m]
    threshold: jnp.ndarray  # dx_th [m]
    margin: jnp.ndarray  # |x_bit - x_nominal| - threshold [m]: > 0 detected
    detected: jnp.ndarray  # bool
    i_short_peak: jnp.ndarray  # largest |current| in the coil's shorted section during its test [A]
    ok: jnp.ndarray  # every solve succeeded


def healthy(params):
    """``params`` with every coil failure state cleared (no shorts, connected, no hardover)."""
    for name, value in (("coils.short", 0.0), ("coils.connected", 1.0), ("coils.hardover", 0.0)):
        params = P.replace(params, name, jnp.full(N_COILS, value))
    return params


def coil_test(params, coil, i_bit=None, duration=DURATION):
    """One step of the test: coil ``coil`` (0-based, traceable) alone at ``i_bit`` [A] (default
    ``coils.i_max``) from rest. Returns (final spool position [m], peak |shorted-section current|
    of that coil [A], solver success)."""
    i_bit = params.coils.i_max if i_bit is None else i_bit
    system = FAMILY.with_bench_outputs(_VALVE_BENCH)
    on = jnp.arange(N_COILS) == coil
    inputs = {f"current_{j + 1}": Step(jnp.where(on[j], i_bit, 0.0), start=_START) for j in range(N_COILS)}
    ts = jnp.linspace(0.0, duration, _SAMPLES)
    r = simulate(system, params, inputs, ts, throw=False)
    return r["x_v"][-1], jnp.max(jnp.abs(r["k"][:, coil])), r.ok


def _bench():
    from ..systems import OpenLoop, PressureLoad

    valve = FAMILY.valve("current")
    return OpenLoop(valve, PressureLoad(valve.port_pairs))


_VALVE_BENCH = _bench()


@jax.jit
def _positions(params, i_bit):
    """The four steps of the test as one batch: (x, peak shorted current, ok), each (4,)."""
    return jax.vmap(lambda j: coil_test(params, j, i_bit))(jnp.arange(N_COILS))


def built_in_test(params, nominal=None, *, i_bit=None, threshold=None) -> BitResult:
    """The paper's built-in test of ``params`` (a faulted valve, any temperature).

    Args:
        nominal: the parameter set whose healthy value ``x_nom`` the test compares with (default
            ``params`` cleared of coil failures, at its own temperature).
        i_bit: test current [A] (default ``coils.i_max``).
        threshold: ``dx_th`` [m] (default ``0.1 spool.x_max``).
    """
    nominal = healthy(params) if nominal is None else healthy(nominal)
    i_bit = params.coils.i_max if i_bit is None else jnp.asarray(i_bit, jnp.float64)
    threshold = 0.1 * params.spool.x_max if threshold is None else jnp.asarray(threshold, jnp.float64)
    x, peak, ok = _positions(params, i_bit)
    x_nom, _, ok_nom = _positions(nominal, i_bit)
    x_nom = x_nom[..., :1]  # the four coils of the healthy valve are alike: coil 1's value
    margin = jnp.abs(x - x_nom) - threshold
    return BitResult(x, jnp.broadcast_to(x_nom, x.shape), jnp.broadcast_to(threshold, x.shape), margin, margin > 0.0,
                     peak, jnp.all(ok) & jnp.all(ok_nom))
