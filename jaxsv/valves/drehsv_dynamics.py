"""Dynamic figures of the DREHSV as seed 002 sec. 4.1 and 4.4 report them: the amplitude and
phase bandwidths of the spool against its command by sine tests (Table 4), the peak of the
0.8 mm 1 Hz sine (Table 5) and step delays, for any set of working coils, each a vmapped batch.

The paper's bandwidths with fewer coils (amplitude -3 dB at 5.5 Hz but -90 deg at 14.9 Hz with
one coil) are those of a response *relative to the command*: with fewer coils the loop's
static error (the proportional loop holds the flow force with a spool error) lowers the gain
at low frequency too, so the amplitude ratio here is ``x_v / (G_cmd c)``, not normalised to
its own low-frequency value. The sine amplitude matters (friction and the pilot bridges'
flow limit are nonlinear): :data:`SINE_AMPLITUDE` is 25 % of the 0.8 mm travel.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .. import parameters as P
from ..signals import Sine, Step
from ..simulate import simulate
from .drehsv_family import closed_loop

SINE_AMPLITUDE = 0.2e-3  # m of spool: 25 % of the 0.8 mm travel
PERIODS = 4  # the fit uses the last two
SAMPLES = 801

_LOOP = closed_loop()


def with_coils(params, connected):
    """``params`` with the coils' connections set (1: working, 0: cut), shape (..., 4)."""
    return P.replace(params, "coils.connected", jnp.asarray(connected, dtype=jnp.float64))


@jax.jit
def _sine_response(params, amplitude, frequency):
    G = params.loop.command_gain
    ts = jnp.linspace(0.0, PERIODS / frequency, SAMPLES)
    r = simulate(_LOOP, params, {"current": Sine(amplitude / G, frequency)}, ts, throw=False)
    amp, phase = fundamental(ts, r["x_v"], frequency, ts >= 0.5 * PERIODS / frequency)
    return amp / amplitude, phase, r.ok


def fundamental(ts, y, frequency, keep):
    """Amplitude [units of ``y``] and phase [deg] of the component of ``y`` at ``frequency`` [Hz]
    against ``sin(2 pi f t)``: a least-squares fit of sin, cos and a constant over the samples
    where ``keep`` is true (traceable)."""
    w = 2.0 * jnp.pi * frequency
    k = keep[:, None]
    basis = jnp.stack([jnp.sin(w * ts), jnp.cos(w * ts), jnp.ones_like(ts)], axis=1) * k
    c = jnp.linalg.lstsq(basis, y * keep)[0]
    return jnp.hypot(c[0], c[1]), jnp.rad2deg(jnp.arctan2(c[1], c[0]))


def sine_response(params, frequencies, amplitude=SINE_AMPLITUDE):
    """Amplitude ratio x_v / x_ref [-], phase [deg] and solver success at each frequency [Hz],
    one vmapped batch over ``frequencies`` (and over any leading batch axes of ``params``)."""
    f = jnp.asarray(frequencies, dtype=jnp.float64)
    return jax.vmap(_sine_response, in_axes=(None, None, 0))(params, jnp.asarray(amplitude, jnp.float64), f)


def crossing(freqs, values, level):
    """First frequency where ``values`` falls through ``level`` (log-linear interpolation; nan if never)."""
    f, v = np.asarray(freqs), np.asarray(values)
    below = np.nonzero(v < level)[0]
    if below.size == 0 or below[0] == 0:
        return float("nan")
    k = below[0]
    t = (level - v[k - 1]) / (v[k] - v[k - 1])
    return float(np.exp(np.log(f[k - 1]) + t * (np.log(f[k]) - np.log(f[k - 1]))))


def bandwidths(freqs, ratio, phase_deg):
    """(-3 dB, -90 deg) bandwidths [Hz] of a sine-test response."""
    return crossing(freqs, 20.0 * np.log10(np.asarray(ratio)), -3.0), crossing(freqs, phase_deg, -90.0)


@jax.jit
def sine_peak(params, amplitude=0.8e-3, frequency=1.0, duration=0.5):
    """Largest spool displacement [m] of the first cycle of a sine command of spool amplitude
    ``amplitude`` [m] and ``frequency`` [Hz] from rest, and when it occurs [s] (Table 5)."""
    ts = jnp.linspace(0.0, duration, 2001)
    r = simulate(_LOOP, params, {"current": Sine(amplitude / params.loop.command_gain, frequency)}, ts, throw=False)
    k = jnp.argmax(r["x_v"])
    return r["x_v"][k], ts[k], r.ok


@jax.jit
def step_delay(params, amplitude=0.4e-3, duration=0.2):
    """Time [s] for the spool to reach half of a step command of ``amplitude`` [m] applied at
    0 (the delay time), and the final displacement [m]."""
    ts = jnp.linspace(0.0, duration, 4001)
    r = simulate(_LOOP, params, {"current": Step(amplitude / params.loop.command_gain)}, ts, throw=False)
    x = r["x_v"]
    k = jnp.argmax(x >= 0.5 * amplitude)
    t = ts[k - 1] + (0.5 * amplitude - x[k - 1]) / (x[k] - x[k - 1]) * (ts[k] - ts[k - 1])
    return t, x[-1], r.ok
