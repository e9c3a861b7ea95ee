"""Frequency responses of linear models and the servovalve figures read from them.

Conventions follow python-control and the servovalve catalogues: frequencies in Hz at the
interface (rad/s inside), magnitude in dB relative to the low-frequency gain, phase in degrees,
unwrapped and continuous from the low-frequency end.

* :func:`frequency_response` evaluates ``H(j w) = C (j w I - A)^-1 B + D`` either by one
  complex linear solve per frequency (``method="solve"``) or from one eigendecomposition of A
  (``method="modal"``: ``H = C V diag(1 / (j w - lambda)) V^-1 B + D``), which is what makes
  envelopes over thousands of operating points cheap.
* :func:`servo_metrics`: the -3 dB amplitude bandwidth, the -90 deg phase bandwidth (found on
  the grid, then refined by Newton's method on the exact response, so they are smooth and
  differentiable in the parameters), the resonance peak and its frequency, the low-frequency
  gain.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..linalg import solve
from ..program_cache import persistent_jit
from .linear import StateSpace

__all__ = ["frequency_response", "Bode", "bode", "ServoMetrics", "servo_metrics", "default_frequencies"]


def default_frequencies(f_min: float = 1.0, f_max: float = 2000.0, n: int = 200):
    """Log-spaced frequency grid [Hz]."""
    return jnp.logspace(jnp.log10(f_min), jnp.log10(f_max), n)


def _siso(ss: StateSpace, input, output) -> StateSpace:
    if input is None and output is None and ss.B.shape[1] == 1 and ss.C.shape[0] == 1:
        return ss
    return ss.siso(input or ss.input_names[0], output or ss.output_names[0])


def _h(A, B, C, D, w):
    n = A.shape[0]
    M = 1j * w * jnp.eye(n, dtype=jnp.complex128) - A
    return (C @ solve(M, B.astype(jnp.complex128)))[0, 0] + D[0, 0]  # plain XLA: see jaxsv.linalg


def _modal(A, B, C, D):
    """Poles and residues: H(s) = sum_k r_k / (s - lambda_k) + D."""
    lam, V = jnp.linalg.eig(A)
    left = (C.astype(jnp.complex128) @ V)[0]
    right = solve(V, B.astype(jnp.complex128))[:, 0]
    res, d = left * right, D[0, 0]
    return lambda w: jnp.sum(res / (1j * w - lam), axis=-1) + d


def _response_fn(m: StateSpace, method: str):
    """w [rad/s] -> H(j w) of a SISO model, by linear solves or from its modal form."""
    A, B, C = m.scaled
    if method == "solve":
        return lambda w: _h(A, B, C, m.D, w)
    if method == "modal":
        return _modal(A, B, C, m.D)
    raise ValueError(f"method must be 'solve' or 'modal', got {method!r}")


@persistent_jit  # one program per model shape, not one per eager operation (tens of them, ~5 s); stored (program_cache)
def frequency_response(ss: StateSpace, freq_Hz, input: str | None = None, output: str | None = None, *, method: str = "solve"):
    """Complex response of one input-output pair at ``freq_Hz`` (SI units of output/input)."""
    h = _response_fn(_siso(ss, input, output), method)
    w = 2.0 * jnp.pi * jnp.asarray(freq_Hz)
    return jax.vmap(h)(w)


class Bode(NamedTuple):
    """Bode data: frequency [Hz], magnitude [dB] relative to ``gain0``, unwrapped phase [deg]
    relative to the phase of ``gain0``, and ``gain0`` itself (SI units)."""

    freq_Hz: jnp.ndarray
    magnitude_dB: jnp.ndarray
    phase_deg: jnp.ndarray
    gain0: jnp.ndarray


def _to_bode(freq_Hz, h, h0):
    rel = h / h0
    mag = 20.0 * jnp.log10(jnp.abs(rel))
    phase = jnp.rad2deg(jnp.unwrap(jnp.angle(rel)))
    phase = phase - 360.0 * jnp.round(phase[0] / 360.0)
    return Bode(jnp.asarray(freq_Hz), mag, phase, h0)


@persistent_jit  # one program per model shape, not one per eager operation (tens of them, ~5 s); stored (program_cache)
def bode(ss: StateSpace, freq_Hz, input: str | None = None, output: str | None = None, *, method: str = "solve",
         normalize: bool = True) -> Bode:
    """Bode data of one pair. With ``normalize`` the magnitude and phase are relative to the
    steady-state (DC) gain, as servovalve data are given; otherwise to 1 SI unit."""
    m = _siso(ss, input, output)
    h = frequency_response(m, freq_Hz, method=method)
    h0 = m.dc_gain()[0, 0].astype(jnp.complex128) if normalize else jnp.ones((), jnp.complex128)
    return _to_bode(freq_Hz, h, h0)


class ServoMetrics(NamedTuple):
    """Frequency-domain figures of a servovalve response (SI / Hz / dB)."""

    bandwidth_3dB_Hz: jnp.ndarray  # first frequency where the amplitude ratio falls to -3 dB
    bandwidth_90deg_Hz: jnp.ndarray  # first frequency where the phase lag reaches 90 deg
    resonance_peak_dB: jnp.ndarray  # largest amplitude ratio (0 if it never rises)
    resonance_Hz: jnp.ndarray  # where that peak is
    gain0: jnp.ndarray  # steady-state gain (SI)


def _refine(fn, f_lo, f_hi, steps: int = 4):
    """Newton on log f for fn(f) = 0, started by linear interpolation on [f_lo, f_hi]."""
    g = lambda lf: fn(jnp.exp(lf))
    a, b = jnp.log(f_lo), jnp.log(f_hi)
    ga, gb = jax.vmap(g)(jnp.stack([a, b]))  # one copy of the response in the program, not two

    def newton(_, lf):  # a loop, not unrolled: one copy of the response's derivative, not `steps`
        val, slope = jax.jvp(g, (lf,), (jnp.ones_like(lf),))
        lf = lf - val / jnp.where(slope != 0, slope, 1.0)
        return jnp.clip(lf, jax.lax.stop_gradient(a), jax.lax.stop_gradient(b))

    lf = jnp.where(gb != ga, a - ga * (b - a) / (gb - ga), a)
    return jnp.exp(jax.lax.fori_loop(0, steps, newton, lf))


@persistent_jit  # one program per model shape, not one per eager operation (tens of them, ~5 s); stored (program_cache)
def servo_metrics(ss: StateSpace, input: str | None = None, output: str | None = None, freq_Hz=None, *,
                  method: str = "solve") -> ServoMetrics:
    """Amplitude and phase bandwidths, resonance peak and steady-state gain of one pair.

    The crossings are bracketed on ``freq_Hz`` (default 1 Hz - 20 kHz, 400 points) and refined
    by Newton steps on the exact response; a crossing beyond the grid gives ``nan``.
    ``method="modal"`` evaluates the response from one eigendecomposition (fast in batches).
    """
    m = _siso(ss, input, output)
    f = jnp.logspace(0.0, 4.3, 400) if freq_Hz is None else jnp.asarray(freq_Hz)
    h0 = m.dc_gain()[0, 0]
    h = _response_fn(m, method)
    hf = lambda fr: h(2.0 * jnp.pi * fr) / h0
    bd = _to_bode(f, jax.vmap(hf)(f), jnp.ones((), jnp.complex128))

    def crossing_fn(fr, which):  # 0: magnitude + 3 dB, 1: phase + 90 deg, from one evaluation of the response
        hv = hf(fr)
        # phase relative to DC: the angle of h / h0 is continuous until it passes -180 deg
        return jnp.where(which == 0, 20.0 * jnp.log10(jnp.abs(hv)) + 3.0, jnp.rad2deg(jnp.angle(hv)) + 90.0)

    def crossing(values, which):
        below = values < 0
        idx = jnp.argmax(below)
        found = jnp.any(below) & (idx > 0)
        i = jnp.maximum(idx, 1)
        fc = _refine(lambda fr: crossing_fn(fr, which), f[i - 1], f[i])
        return jnp.where(found, fc, jnp.nan)

    # both crossings in one batch: one copy of the response and its refinement in the program
    bw3, bw90 = jax.vmap(crossing)(jnp.stack([bd.magnitude_dB + 3.0, bd.phase_deg + 90.0]), jnp.arange(2))
    k = jnp.argmax(bd.magnitude_dB)
    peak = jnp.maximum(bd.magnitude_dB[k], 0.0)
    return ServoMetrics(bw3, bw90, peak, jnp.where(bd.magnitude_dB[k] > 0, f[k], jnp.nan), h0)
