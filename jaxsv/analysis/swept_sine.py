"""The nonlinear frequency response as a bench measures it: a stepped-sine test simulated on the
full nonlinear model of any :class:`jaxsv.system.System`.

Seed 001 measures its servovalve and actuator with a signal analyser by the "swept sine"
method, fixed-amplitude sine waves of varying frequency, at 15, 30 and 50 mV about the
equilibrium (in a proportional loop of gain 1). :func:`stepped_sine` does the same in
simulation. For every frequency ``f`` the input channel gets
``offset + amplitude * sin(2 pi f t)`` from ``t = 0``, starting from the steady state at
``offset`` (:func:`jaxsv.analysis.operating_point`). After the settling time
``t_s = max(settle_periods / f, min_settle_s)`` the output is sampled over ``measure_periods``
whole periods (``samples_per_period`` uniform samples a period, end point excluded) and fitted
by least squares to ``a sin(2 pi f t) + b cos(2 pi f t) + c``: the three-parameter sine fit of
IEEE Std 1057 with known frequency. The gain is ``(a + j b) / amplitude``. Over whole periods of
uniform samples the sines and cosines are orthogonal, so this fit is the single-bin DFT, and the
harmonics ``k f`` are read by the same projection to give the distortion.

Cost, and the defaults (measured on this 2-core CPU, moog31, 20 log-spaced frequencies; "first"
includes compilation):

* All frequencies of a sweep are one vmapped solve with per-frequency time grids. A vmapped
  adaptive solve runs in lockstep (shared/JAX_NOTES.md sec. 2): the batch costs about the
  largest step count times the batch width, and the largest is the lowest frequency's run.
* Explicit Tsit5 (the systems' default solver, used here): its step is held by the valve's
  fastest mode (|lambda| ~ 5e4 1/s), about 23,000 steps per simulated second, 66,000 with the
  spool striking its stops. Open loop 5 Hz - 1 kHz at 1 mA: first 17 s, then 1.6 s. Closed loop
  1 - 200 Hz at 15 mV: first 30 s, then 8.3 s (68,000 steps at 1 Hz).
* Implicit Kvaerno5 (``settings=SolverSettings(solver="kvaerno5")``): 300-2,700 steps at every
  frequency, so 3-4x faster once compiled (open loop 0.5 s, closed loop 2.2 s) but compiles
  ~10-17 s longer, and with the spool on its stops it needs up to 97,000 steps (open loop at
  1, 5 and 20 mA: 48 s against Tsit5's 7 s). The default stays Tsit5: robust at every amplitude
  and faster for a single sweep; take Kvaerno5 for many small-signal sweeps reaching down to a
  few Hz. At rtol 1e-8, atol 1e-12 Kvaerno5 ran out of 100,000 steps at 2-40 Hz in closed loop
  (1e-4 to 1e-2 V), where Tsit5 needed 14,000: keep its tolerances loose.
* ``settle_periods=1`` with ``min_settle_s`` = 10 time constants of the slowest decaying linear
  mode (open loop 12 ms, closed loop 98 ms): the start transient is then below e^-10. More is
  not needed (4 periods changed no result by more than 0.006 dB / 0.16 deg, spool on its stops
  included) and costs steps at the lowest frequency; with 0 periods a clipped response at 20 Hz
  was off by 0.16 deg. ``measure_periods=2`` (the minimum for ``settle_error``; a simulated,
  noise-free response needs no averaging), ``samples_per_period=32``, ``harmonics=5``.
* Several amplitudes: ``amplitudes="loop"`` (one compile, one call each) beat one vmapped
  amplitude x frequency batch (open loop 1/5/20 mA: 7.1 s against 8.0 s; closed loop 15/30/50 mV:
  26 s against 29 s), since in lockstep the saturating amplitude slows all.
* Tolerances are on states scaled by their full range (``system.state_scales``): keep ``atol``
  well below the output amplitude over its scale (10 uV of reference moves the ram 50 nm, 2e-6
  of its 25 mm scale: take ``atol=1e-12, rtol=1e-8`` there).

Traceable: works under ``jax.jit``, and forward mode (``jax.jacfwd`` with
``SolverSettings(adjoint="forward")``) through the whole sweep agrees with central finite
differences (d|G|/dK_f to 3e-5).
"""

from __future__ import annotations

from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..parameters import require_x64
from ..signals import Constant, Sine
from ..simulate import SolverSettings, simulate
from ..system import System
from .frequency import frequency_response
from .linear import linearize
from .operating_point import OperatingPointError, constant_inputs, operating_point

__all__ = ["SineResponse", "stepped_sine", "DEFAULT_MAX_STEPS"]

#: Step cap of the default settings: the lowest frequency's run is the longest (Tsit5: about
#: 23,000 steps per simulated second for moog31, 66,000 with the spool striking its stops).
DEFAULT_MAX_STEPS = 1_000_000

_SETTLE_TAU = 10.0  # automatic min_settle_s: 10 time constants of the slowest decaying mode (e^-10 = 4.5e-5)


class SineResponse(eqx.Module):
    """A stepped-sine frequency response (SI units; per frequency along the last axis, with a
    leading amplitude axis when several amplitudes were measured).

    Attributes:
        freq_Hz: test frequencies [Hz], shape ``(n_f,)``.
        amplitude: input amplitude(s) [input unit].
        gain: complex fundamental gain output/input [output unit / input unit].
        magnitude_abs_dB: ``20 log10 |gain|`` [dB re 1 SI unit of output/input].
        magnitude_dB: ``20 log10 |gain / gain0|`` [dB], relative to the linear DC gain; NaN
            everywhere when ``gain0_ok`` is false (no finite, non-zero DC gain, e.g. a pure
            integrator or an output the input does not move at DC).
        phase_deg: phase of ``gain / gain0`` (of ``gain`` when ``gain0_ok`` is false) [deg],
            unwrapped along frequency and shifted by a multiple of 360 so that the first valid
            value lies in [-180, 180]: the convention of :func:`jaxsv.analysis.bode`.
        mean_shift: fitted mean ``c`` minus the output at the operating point [output unit]
            (rectification by an asymmetric or saturating response).
        harmonics: amplitudes ``|Y_k|`` of the harmonics ``k f``, ``k = 1 .. harmonics``, last
            axis [output unit].
        thd: total harmonic distortion ``sqrt(sum_{k>=2} |Y_k|^2) / |Y_1|`` [1].
        residual: RMS of the sample residual of the 3-term fit over the RMS of the fitted sine,
            ``rms(y - a sin - b cos - c) / (|Y_1| / sqrt 2)`` [1] (harmonics, noise, drift).
        settle_error: ``|Y_1(last period) - Y_1(first period)| / |Y_1|`` [1]: how far from a
            settled periodic response the measurement window still is.
        ok: per frequency, the solve succeeded, the operating point was found and the fit is
            finite. Where ``ok`` is false every measured field (gain, magnitudes, phase,
            mean_shift, harmonics, thd, residual, settle_error) holds NaN: mask them.
        num_steps: accepted plus rejected solver steps per frequency.
        t_settle: settling time ``max(settle_periods / f, min_settle_s)`` [s].
        duration: simulated time ``t_settle + measure_periods / f`` (minus one sample) [s].
        gain0: DC gain of the linearisation at the operating point [output unit / input unit].
        gain0_ok: ``gain0`` finite and within 1e-6 .. 1e6 of the largest linear gain of the sweep.
        linear_gain: the linearisation's complex response at ``freq_Hz`` (same operating point).
        output_op: the output at the operating point [output unit].
        op_ok: the operating point converged.
        min_settle_s: the settling floor used [s] (given, or the automatic one).
        input, output, input_unit, output_unit: names and SI units.
    """

    freq_Hz: jnp.ndarray
    amplitude: jnp.ndarray
    gain: jnp.ndarray
    magnitude_abs_dB: jnp.ndarray
    magnitude_dB: jnp.ndarray
    phase_deg: jnp.ndarray
    mean_shift: jnp.ndarray
    harmonics: jnp.ndarray
    thd: jnp.ndarray
    residual: jnp.ndarray
    settle_error: jnp.ndarray
    ok: jnp.ndarray
    num_steps: jnp.ndarray
    t_settle: jnp.ndarray
    duration: jnp.ndarray
    gain0: jnp.ndarray
    gain0_ok: jnp.ndarray
    linear_gain: jnp.ndarray
    output_op: jnp.ndarray
    op_ok: jnp.ndarray
    min_settle_s: jnp.ndarray
    input: str = eqx.field(static=True)
    output: str = eqx.field(static=True)
    input_unit: str = eqx.field(static=True)
    output_unit: str = eqx.field(static=True)


def _unwrap_deg(angle_rad, ok):
    """Unwrap along the last axis skipping entries with ``ok`` false (forward-filled), then
    shift by 360 deg so the first valid entry lies in [-180, 180] (as :func:`bode`)."""
    n = angle_rad.shape[-1]
    idx = jax.lax.cummax(jnp.where(ok, jnp.arange(n), -1), axis=0)
    first = jnp.argmax(ok)
    filled = angle_rad[jnp.where(idx >= 0, idx, first)]
    ph = jnp.rad2deg(jnp.unwrap(jnp.where(jnp.isfinite(filled), filled, 0.0)))
    ph = ph - 360.0 * jnp.round(ph[first] / 360.0)
    return jnp.where(ok, ph, jnp.nan)


def _fit(t, y, f, spp, n_periods, n_harm):
    """Least-squares fit ``a sin + b cos + c`` and harmonic projections of samples ``y`` at ``t``
    (``n_periods`` whole periods of ``spp`` uniform samples)."""
    w = 2.0 * jnp.pi * f
    yy = jnp.where(jnp.isfinite(y), y, 0.0)
    M = jnp.stack([jnp.sin(w * t), jnp.cos(w * t), jnp.ones_like(t)], axis=1)
    a, b, c = jnp.linalg.solve(M.T @ M, M.T @ yy)  # normal equations: M^T M is ~diag(N/2, N/2, N)
    ph = w * jnp.arange(1, n_harm + 1)[None, :] * t[:, None]
    Yk = 2.0 * jnp.mean(yy[:, None] * (jnp.sin(ph) + 1j * jnp.cos(ph)), axis=0)  # a_k + j b_k
    Y1 = a + 1j * b
    amp1 = jnp.abs(Y1)
    safe = jnp.where(amp1 > 0, amp1, 1.0)
    thd = jnp.sqrt(jnp.sum(jnp.abs(Yk[1:]) ** 2)) / safe
    residual = jnp.sqrt(jnp.mean((yy - M @ jnp.stack([a, b, c])) ** 2)) / (safe / jnp.sqrt(2.0))

    def period(i0):  # fundamental over the one period starting at sample i0
        ts, ys = jax.lax.dynamic_slice(t, (i0,), (spp,)), jax.lax.dynamic_slice(yy, (i0,), (spp,))
        return 2.0 * jnp.mean(ys * (jnp.sin(w * ts) + 1j * jnp.cos(w * ts)))

    settle = jnp.abs(period(spp * (n_periods - 1)) - period(0)) / safe
    finite = jnp.all(jnp.isfinite(y)) & (amp1 > 0)
    return Y1, c, jnp.abs(Yk), thd, residual, settle, finite


@eqx.filter_jit
def _prepare(system, params, u_op, x_guess, input, output):
    """Operating point, linearisation of the pair, output there, automatic settling floor."""
    op = operating_point(system, params, u_op, x0=x_guess, throw=False)
    ss = linearize(system, params, op, inputs=[input], outputs=[output])
    lam = ss.poles()
    re = jnp.abs(jnp.real(lam))
    decaying = re > 1e-9 * jnp.max(jnp.abs(lam))  # free integrators never decay: ignored
    auto_settle = _SETTLE_TAU / jnp.min(jnp.where(decaying, re, jnp.inf))
    y_op = system.outputs(0.0, op.x, op.u, params)[output]
    return op, ss, y_op, auto_settle


def _measure(system, params, op, y_op, freqs, amplitude, settle_periods, min_settle_s, settings,
             input, output, n_periods, spp, n_harm):
    """One amplitude, all frequencies in one vmapped solve (traceable). Raw fit results."""
    others = {n: Constant(v) for n, v in op.u.items() if n != input}
    N = n_periods * spp

    def one(f):
        t_s = jnp.maximum(settle_periods / f, min_settle_s)
        tm = t_s + jnp.arange(N) / (f * spp)
        ts = jnp.concatenate([jnp.zeros(1), tm])
        sig = {**others, input: Sine(amplitude, f, offset=op.u[input])}
        r = simulate(system, params, sig, ts, x0=op.x, settings=settings, throw=False)
        Y1, c, Yk, thd, res, settle, finite = _fit(tm, r[output][1:], f, spp, n_periods, n_harm)
        ok = r.ok & finite & op.ok
        return dict(gain=Y1 / amplitude, mean_shift=c - y_op, harmonics=Yk, thd=thd, residual=res,
                    settle_error=settle, ok=ok, num_steps=r.num_steps, t_settle=t_s, duration=tm[-1])

    return jax.vmap(one)(freqs)


def _finish(raw, gain0, gain0_ok, amplitude):
    """NaN for failed frequencies; magnitudes and unwrapped phase."""
    ok = raw["ok"]
    gain = jnp.where(ok, raw["gain"], jnp.nan + 0j)
    rel = jnp.where(gain0_ok, gain / jnp.where(gain0_ok, gain0, 1.0), gain)
    out = {k: jnp.where(ok, v, jnp.nan) for k, v in raw.items() if k in ("mean_shift", "thd", "residual", "settle_error")}
    out.update(
        gain=gain,
        harmonics=jnp.where(ok[:, None], raw["harmonics"], jnp.nan),
        magnitude_abs_dB=20.0 * jnp.log10(jnp.abs(gain)),
        magnitude_dB=jnp.where(gain0_ok, 20.0 * jnp.log10(jnp.abs(rel)), jnp.nan),
        phase_deg=_unwrap_deg(jnp.angle(rel), ok),
        ok=ok, num_steps=raw["num_steps"], t_settle=raw["t_settle"], duration=raw["duration"], amplitude=amplitude,
    )
    return out


@eqx.filter_jit
def _run(vmap_amplitudes, system, params, op, ss, y_op, freqs, amplitude, settle_periods, min_settle_s, settings,
         **static):
    h_lin = frequency_response(ss, freqs)
    gain0 = ss.dc_gain()[0, 0].astype(jnp.complex128)
    hmax = jnp.max(jnp.abs(h_lin))
    gain0_ok = jnp.isfinite(gain0) & (jnp.abs(gain0) > 1e-6 * hmax) & (jnp.abs(gain0) < 1e6 * hmax)

    def per_amp(a):
        raw = _measure(system, params, op, y_op, freqs, a, settle_periods, min_settle_s, settings, **static)
        return _finish(raw, gain0, gain0_ok, a)

    out = jax.vmap(per_amp)(amplitude) if vmap_amplitudes else per_amp(amplitude)
    return out, dict(gain0=gain0, gain0_ok=gain0_ok, linear_gain=h_lin)


def _concrete(x) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(x))


def stepped_sine(
    system: System,
    params,
    freq_Hz,
    amplitude,
    *,
    input: str,
    output: str,
    offset: Mapping[str, float] | None = None,
    settle_periods: float = 1.0,
    measure_periods: int = 2,
    min_settle_s: float | None = None,
    samples_per_period: int = 32,
    harmonics: int = 5,
    amplitudes: str = "loop",
    x0=None,
    settings: SolverSettings | None = None,
) -> SineResponse:
    """Stepped-sine frequency response of the nonlinear ``system`` (seed 001's swept-sine test).

    Args:
        system, params: as for :func:`jaxsv.simulate`.
        freq_Hz: strictly increasing test frequencies [Hz], 1-D.
        amplitude: input amplitude [input unit, > 0], a number or a 1-D array (seed 001: 15,
            30 and 50 mV of ``reference``).
        input: the driven channel (``"current"`` [A], ``"reference"`` [V], ...).
        output: the measured output (a name of ``system.output_units``, e.g. ``"x_v"``).
        offset: constant input values of the operating point (dict channel -> SI value;
            missing channels take their defaults, the driven one 0).
        settle_periods: settling time in periods of each frequency (the floor is
            ``min_settle_s``).
        measure_periods: whole periods fitted (>= 2: the first and last are compared for
            ``settle_error``).
        min_settle_s: settling floor [s]; ``None``: 10 time constants of the slowest
            decaying mode of the linearisation at the operating point (moog31: 12 ms open
            loop, 98 ms closed loop). Free integrators (zero eigenvalues) are ignored.
        samples_per_period: samples per period (> 2 * ``harmonics``).
        harmonics: number of harmonics projected (1 = fundamental only; ``thd`` then 0).
        amplitudes: for an array ``amplitude``: ``"loop"`` (one compiled sweep called per
            amplitude; default, since a saturating amplitude then does not slow the others) or
            ``"vmap"`` (one batch of amplitudes x frequencies, in lockstep).
        x0: starting guess of the operating-point Newton solve [state units].
        settings: solver settings (default: ``SolverSettings(max_steps=DEFAULT_MAX_STEPS)``,
            the system's default solver, Tsit5 for the two-stage valve, at rtol 1e-6 and atol
            1e-8 on scaled states; see the module docstring for Kvaerno5).

    Returns:
        :class:`SineResponse`. Failed frequencies have ``ok`` false and NaN data; the function
        never raises for them. Called eagerly it raises :class:`OperatingPointError` if no
        operating point is found.

    One compiled program serves every call with the same system, number of frequencies,
    ``measure_periods``, ``samples_per_period``, ``harmonics``, input, output, amplitude mode
    and static solver settings (solver, max_steps, adjoint): frequencies, amplitudes, offsets,
    parameters, tolerances and settling times are traced and never recompile.
    """
    require_x64()
    if not isinstance(system, System):
        raise TypeError(f"system must be a jaxsv System, got {type(system).__name__}")
    system.check_params(params)
    if input not in system.input_names:
        raise ValueError(f"unknown input {input!r}; channels are {list(system.input_names)}")
    if output not in system.output_units:
        raise ValueError(f"unknown output {output!r}; outputs are {list(system.output_units)}")
    measure_periods, samples_per_period, harmonics = int(measure_periods), int(samples_per_period), int(harmonics)
    if measure_periods < 2:
        raise ValueError(f"measure_periods must be >= 2, got {measure_periods}")
    if harmonics < 1 or samples_per_period <= 2 * harmonics:
        raise ValueError(f"need harmonics >= 1 and samples_per_period > 2 * harmonics, got {harmonics}, {samples_per_period}")
    if amplitudes not in ("loop", "vmap"):
        raise ValueError(f"amplitudes must be 'loop' or 'vmap', got {amplitudes!r}")
    freqs = jnp.asarray(freq_Hz, dtype=jnp.float64)
    amps = jnp.asarray(amplitude, dtype=jnp.float64)
    if freqs.ndim != 1 or freqs.shape[0] < 1:
        raise ValueError(f"freq_Hz must be a 1-D array, got shape {freqs.shape}")
    if amps.ndim > 1:
        raise ValueError(f"amplitude must be a number or a 1-D array, got shape {amps.shape}")
    if _concrete(freqs):
        fz = np.asarray(freqs)
        if not (np.all(np.isfinite(fz)) and np.all(fz > 0) and np.all(np.diff(fz) > 0)):
            raise ValueError("freq_Hz must be finite, > 0 and strictly increasing")
    if _concrete(amps):
        az = np.asarray(amps)
        if not (np.all(np.isfinite(az)) and np.all(az > 0)):
            raise ValueError("amplitude must be finite and > 0")
    if _concrete((settle_periods, min_settle_s)):
        if settle_periods < 0 or (min_settle_s is not None and min_settle_s <= 0):
            raise ValueError("need settle_periods >= 0 and min_settle_s > 0")
    u_op = constant_inputs(system, {input: 0.0, **(dict(offset) if offset is not None else {})})
    settings = SolverSettings(max_steps=DEFAULT_MAX_STEPS) if settings is None else settings
    static = dict(input=input, output=output, n_periods=measure_periods, spp=samples_per_period, n_harm=harmonics)
    x_guess = None if x0 is None else jnp.asarray(x0, dtype=jnp.float64)
    op, ss, y_op, auto_settle = _prepare(system, params, u_op, x_guess, input, output)
    if _concrete(op.ok) and not bool(op.ok):
        raise OperatingPointError(
            f"stepped_sine: no operating point of {type(system).__name__} at inputs "
            f"{ {k: float(v) for k, v in u_op.items()} } (residual {float(op.residual):.2e}); pass x0= (a better "
            "guess, e.g. the end of a simulation) or another offset"
        )
    sp = jnp.asarray(settle_periods, dtype=jnp.float64)
    ms = auto_settle if min_settle_s is None else jnp.asarray(min_settle_s, dtype=jnp.float64)
    args = (system, params, op, ss, y_op, freqs)
    if amps.ndim == 0 or amplitudes == "vmap":
        out, lin = _run(amps.ndim == 1, *args, amps, sp, ms, settings, **static)
    else:
        parts = [_run(False, *args, a, sp, ms, settings, **static) for a in amps]
        out = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[o for o, _ in parts])
        lin = parts[0][1]
    units = system.input_units[input], system.output_units[output]
    return SineResponse(freq_Hz=freqs, output_op=y_op, op_ok=op.ok, min_settle_s=ms, input=input, output=output,
                        input_unit=units[0], output_unit=units[1], **out, **lin)
