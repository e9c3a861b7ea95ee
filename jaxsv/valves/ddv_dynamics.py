"""Dynamic figures of the direct-drive valve as seed 003 reports them: sine-test frequency
responses of the open-loop valve (Fig. 8), the closed-loop valve (Fig. 13) and the flight
actuator (Fig. 12), and the current-to-displacement hysteresis at 0.02 Hz (Fig. 7), each one
vmapped batch over frequencies and over parameter sets (fault cases).

Tests (:data:`TESTS`), each its system, drive channel, output and amplitude as the paper states:

* ``open_loop``: the bench valve, all four coils commanded alike at 20 % of ``i_max``; ratio
  ``(x_v / x_max) / (i / i_max)``, the output as a share of the stroke over the command as a
  share of the maximum current (Fig. 8).
* ``closed_loop``: the valve in its spool loop at 10 % of the maximum opening; ratio
  ``x_v / (G_cmd c)`` (Fig. 13).
* ``actuator``: the rod loop at 1 % of the stroke (``+-`` :data:`STROKE`: 0.5 mm); ratio
  ``x_p / x_ref`` (Fig. 12).

The paper's bandwidths: open-loop and closed-loop valve at -3 dB from the response's own
low-frequency asymptote (the shorts lower that asymptote, sec. 3.4), the actuator at -45 deg
(sec. 4.2). Friction makes every response amplitude dependent, hence the paper's amplitudes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..faults import apply_fault
from ..signals import Sine
from ..simulate import SolverSettings, simulate
from .ddv import N_COILS
from .ddv_family import FAMILY, actuator_loop, closed_loop
from .drehsv_dynamics import bandwidths, crossing, fundamental

STROKE = 50e-3  # m: the actuator's +- stroke (the paper gives none; shared/reference/params/ddv.toml)
PERIODS = 4  # per sine test; the fit uses the last two
SAMPLES = 401
# rtol 1e-4, atol 1e-6 of full scale: the sine-test amplitudes and phases agree with the
# default 1e-6 / 1e-8 to 7 digits (measured, open loop 0.2-10 Hz, 0-2 shorts) in half the steps.
SETTINGS = SolverSettings(rtol=1e-4, atol=1e-6)
SHORTS = (0, 1, 2)  # the fault cases: total shorts on coils 1..n


def _open_loop():
    return FAMILY.bench_systems()[0], "current", "x_v"


#: test name -> (factory of (system, input channel, output), amplitude(p) [input unit], output per input unit(p))
TESTS = {
    "open_loop": (_open_loop, lambda p: 0.2 * p.coils.i_max, lambda p: p.spool.x_max / p.coils.i_max),
    "closed_loop": (lambda: (closed_loop(), "current", "x_v"), lambda p: 0.1 * p.spool.x_max / p.loop.command_gain,
                    lambda p: p.loop.command_gain),
    "actuator": (lambda: (actuator_loop(), "reference", "x_p"), lambda p: 0.01 * STROKE, lambda p: 1.0),
}
_SYSTEMS = {name: make() for name, (make, _, _) in TESTS.items()}


def with_total_shorts(params, counts=SHORTS):
    """A batch (leading axis) of ``params`` with total shorts (fault ``total_short_k`` at 1) on
    coils ``1..n`` for each ``n`` in ``counts``."""
    m = jnp.array([[1.0 if k < n else 0.0 for k in range(N_COILS)] for n in counts])

    def one(row):
        q = params
        for k in range(N_COILS):
            q = apply_fault(q, f"total_short_{k + 1}", row[k])
        return q

    return jax.vmap(one)(m)


def _sine_response(test, params, frequency):
    system, channel, output = _SYSTEMS[test]
    _, amplitude, gain = TESTS[test]
    a = amplitude(params)
    ts = jnp.linspace(0.0, PERIODS / frequency, SAMPLES)
    r = simulate(system, params, {channel: Sine(a, frequency)}, ts, settings=SETTINGS, throw=False)
    amp, phase = fundamental(ts, r[output], frequency, ts >= 0.5 * PERIODS / frequency)
    return amp / (a * gain(params)), phase, r.ok


_sine_batch = jax.jit(jax.vmap(jax.vmap(_sine_response, (None, None, 0)), (None, 0, None)), static_argnums=0)


def sine_response(test, params, frequencies):
    """Amplitude ratio [-] and phase [deg] of the output against the command, and solver
    success, of the sine test ``test`` (a key of :data:`TESTS`), shape (cases, frequencies):
    one vmapped batch over ``params`` (a batch with a leading axis, e.g.
    :func:`with_total_shorts`) and ``frequencies`` [Hz]; :data:`PERIODS` periods from rest,
    the fit over the last half of them."""
    if test not in TESTS:
        raise ValueError(f"unknown sine test {test!r}; known: {sorted(TESTS)}")
    return _sine_batch(test, params, jnp.asarray(frequencies, dtype=jnp.float64))


def valve_bandwidths(freqs, ratio, phase_deg):
    """(-3 dB, -90 deg) bandwidths [Hz] of a valve response, the amplitude taken relative to its
    value at the lowest frequency (the response's own low-frequency asymptote)."""
    r = np.asarray(ratio)
    return bandwidths(freqs, r / r[0], phase_deg)


def phase_bandwidth(freqs, phase_deg, level=-45.0):
    """Frequency [Hz] where the phase falls through ``level`` [deg] (the actuator's bandwidth)."""
    return crossing(freqs, phase_deg, level)


def _hysteresis(params, frequency, fraction, samples):
    system = _SYSTEMS["open_loop"][0]
    ts = jnp.linspace(0.0, 1.25 / frequency, samples)  # from rest: a quarter period to +i_max, then one loop
    command = Sine(fraction * params.coils.i_max, frequency)
    r = simulate(system, params, {"current": command}, ts, settings=SETTINGS, throw=False)
    return command(ts), r["x_v"], r["M"], r.ok


_hysteresis_batch = jax.jit(jax.vmap(_hysteresis, (0, None, None, None)), static_argnums=3)


def hysteresis(params, frequency=0.02, fraction=1.0, samples=1001):
    """Current-to-displacement curves of a sine command of ``fraction`` x ``i_max`` on all coils at
    ``frequency`` [Hz] (Fig. 7: +-i_max at 0.02 Hz) for a batch of ``params``: the command per
    coil ``i`` [A], the spool ``x_v`` [m] and the flux-summed current ``M`` [A] (the force at
    null is ``motor.K_F M``) over 1.25 periods from rest (shape (cases, samples)), and solver
    success. The last ``4/5`` of the samples are one closed loop (:func:`one_loop`; ``samples - 1``
    a multiple of 10 puts +i_max and -i_max on samples)."""
    if samples < 11 or (samples - 1) % 10:
        raise ValueError(f"hysteresis: samples = {samples}, needs 10 n + 1 (n >= 1) to sample the loop's ends")
    return _hysteresis_batch(params, jnp.asarray(frequency, jnp.float64), jnp.asarray(fraction, jnp.float64), samples)


def one_loop(i, x):
    """The last 4/5 of the samples of :func:`hysteresis` (one period from +i_max), as NumPy arrays."""
    i, x = np.asarray(i), np.asarray(x)
    k = (i.shape[-1] - 1) // 5
    return i[..., k:], x[..., k:]


def loop_area(i, x):
    """Area [A m] enclosed by the current-to-displacement loop of :func:`hysteresis` (its last
    period), positive for a displacement lagging the current (``-oint x di``, the loop run
    anticlockwise in the (i, x) plane)."""
    i, x = one_loop(i, x)
    return -np.sum(0.5 * (x[..., 1:] + x[..., :-1]) * np.diff(i, axis=-1), axis=-1)


def hysteresis_width(i, x):
    """Width [m] of the loops of :func:`hysteresis` (shape (cases, samples)) at zero current:
    the falling branch's displacement minus the rising branch's."""
    i, x = one_loop(i, x)
    half = (i.shape[-1] - 1) // 2  # first +i_max -> -i_max, then back
    return np.array([np.interp(0.0, ii[half::-1], xx[half::-1]) - np.interp(0.0, ii[half:], xx[half:])
                     for ii, xx in zip(i, x)])
