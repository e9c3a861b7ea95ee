"""Quasi-static sweeps of a servovalve and the figures that need one: hysteresis and threshold.

A *quasi-static sweep* (:func:`quasi_static_sweep`) is a slow triangular current cycle
simulated with :func:`jaxsv.simulate`, as a bench records it, with the up and down branches.
Spool friction (the ``slide_binding`` fault) opens a hysteresis loop; without friction the
branches fall on the steady-state curve (:func:`jaxsv.analysis.static_curves.flow_curve`). The
valve's dynamic lag (the low-frequency group delay of the linearised model,
``tau = -H'(0) / H(0)``, Coulomb friction left out) is removed from the branches by default, so
a sweep fast enough for the smooth Coulomb friction to develop fully (spool velocity several
times ``spool.v_friction``) still reads as a slow one.

Figures (SAE ARP 490 definitions): hysteresis from one sweep (:func:`hysteresis`) and the
threshold from a reversal test (:func:`threshold`), both relative to rated current.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import family
from ..linalg import solve
from ..parameters import require_x64
from ..signals import Constant, Ramp
from ..simulate import SimulationError, SolverSettings, simulate
from ..system import System
from .operating_point import OperatingPointError
from .static_curves import StaticCurve, _drive_per_ampere, _rest_inputs, drive_channel, linear_model, rated_current, steady_states

__all__ = ["QuasiStaticSweep", "Threshold", "quasi_static_sweep", "hysteresis", "threshold"]


# --------------------------------------------------------------------------------------------
# quasi-static sweeps


class QuasiStaticSweep(eqx.Module):
    """A simulated slow current cycle and its branches.

    ``current`` is the coil current [A] at ``times`` [s], ``current_compensated`` the same
    shifted by the valve's lag ``lag`` [s] (``i(t - lag)``; equal to ``current`` without
    compensation); ``branch`` is 0 on the initial loading ramp, -1 on the down branch and +1
    on the up branch; ``up`` and ``down`` are the branches as :class:`StaticCurve` (abscissa
    the compensated current).
    """

    times: jnp.ndarray
    current: jnp.ndarray
    current_compensated: jnp.ndarray
    outputs: dict
    branch: jnp.ndarray
    lag: jnp.ndarray
    up: StaticCurve
    down: StaticCurve
    ok: jnp.ndarray


def _cycle(offset, first, swing, t1, t2):
    """Current cycle of three ramps: from ``offset`` by ``first`` over ``t1``, by ``-swing``
    over ``t2``, by ``+swing`` over ``t2`` (a triangle; the corners are the ramps' jump times)."""
    return (Constant(offset) + Ramp(first / t1, 0.0, t1) + Ramp(-swing / t2, t1, t1 + t2)
            + Ramp(swing / t2, t1 + t2, t1 + 2.0 * t2))


def _without_coulomb_friction(params):
    """``params`` with every Coulomb friction force of the family (``bench.coulomb_friction``)
    set to zero. Linearised at rest, the smooth friction ``F_c tanh(v / v_f)`` is a viscous damper
    ``F_c / v_f`` (2e4 N s/m for 2 N), while a sweeping spool slides with ``|v| >> v_f`` where
    its slope vanishes: the sliding valve's lag is the frictionless one."""
    from .. import parameters

    for name in family.get_family(params).bench.coulomb_friction:
        params = parameters.replace(params, name, jnp.zeros_like(parameters.get(params, name)))
    return params


def _lag(system, params, x, u, drive, output):
    """Low-frequency delay [s] of ``output`` behind the coil current: the first moment
    ``tau = -H'(0) / H(0)`` of the linearised transfer function (for a ramp input a linear
    system's output follows ``H(0) u(t - tau)`` once transients decay), minus that of the
    ``current`` output when the drive is not a current. Coulomb friction is left out (see
    :func:`_without_coulomb_friction`)."""
    ss = linear_model(system, _without_coulomb_friction(params), x, u, drive)
    tau = _first_moments(*ss.scaled, ss.D)
    names = ss.output_names
    if output not in names:
        raise ValueError(f"lag compensation needs output {output!r} among {list(names)}")
    return tau[names.index(output)] - (tau[names.index("current")] if "current" in names else 0.0)


@jax.jit  # one program, not one per eager operation
def _first_moments(A, B, C, D):
    """Per output, ``tau = -H'(0) / H(0)`` of the first input (0 where ``H(0) = 0``)."""
    v = solve(A, B)  # plain XLA (jaxsv.linalg): no LAPACK kernel under vmap
    w = solve(A, v)
    h0 = D[:, 0] - (C @ v)[:, 0]
    h1 = -(C @ w)[:, 0]
    return jnp.where(h0 != 0, -h1 / jnp.where(h0 != 0, h0, 1.0), 0.0)


def _branch_curve(mask, cur, outs, ok, drive, units_):
    idx = np.flatnonzero(np.asarray(mask))
    cur, outs = _take((cur, outs), idx)
    return StaticCurve(cur, cur, outs, jnp.broadcast_to(ok, idx.shape), None, drive, units_)


@jax.jit  # one program for every output (eagerly, one per output)
def _take(tree, idx):
    return jax.tree_util.tree_map(lambda v: v[idx], tree)


def quasi_static_sweep(system: System, params, *, amplitude=None, period=2.0, offset=0.0, samples=2001,
                       output="Q_L", compensate_lag=True, settings: SolverSettings | None = None,
                       i_rated=None, drive_per_ampere=None) -> QuasiStaticSweep:
    """A bench-like quasi-static sweep: a triangular coil current from ``offset`` up to
    ``offset + amplitude`` (loading quarter cycle), down to ``offset - amplitude`` and back up,
    simulated with :func:`jaxsv.simulate` from the steady state at ``offset``.

    Args:
        amplitude: current amplitude [A] (default: rated current).
        period: period of the triangle [s]; the sweep rate is ``4 amplitude / period``. Keep it
            slow against the valve (ms) but fast enough that the spool velocity exceeds the
            friction smoothing velocity ``spool.v_friction`` several times, or the smooth
            Coulomb friction acts as a viscous one and the hysteresis shrinks.
        samples: output times over the 1.25 periods.
        output: the output whose lag is compensated (``Q_L`` on open ports, ``P_L`` blocked).
        compensate_lag: shift the abscissa by the linearised lag (see the module docstring).
        settings: solver settings (default: Tsit5, then Kvaerno5 if Tsit5 runs out of steps;
            see :func:`_simulate_cycle` for the measurements behind this).
    """
    require_x64()
    drive = drive_channel(system)
    a = rated_current(params, i_rated) if amplitude is None else jnp.asarray(amplitude, dtype=jnp.float64)
    k = (jnp.ones(()) if system.input_units[drive] == "A" else
         (jnp.asarray(drive_per_ampere) if drive_per_ampere is not None else _drive_per_ampere(system, params, drive)))
    period = float(period)
    if period <= 0 or samples < 16:
        raise ValueError(f"quasi-static sweep needs period > 0 and samples >= 16, got {period}, {samples}")
    res = _run_cycle(system, params, drive, k, float(offset), float(a), 2.0 * float(a), 0.25 * period, 0.5 * period,
                     samples, output, compensate_lag, settings)
    times, cur, cur_c, outs, ok, tau = res
    t1, t2 = 0.25 * period, 0.5 * period
    shift = float(tau) if compensate_lag else 0.0
    tt = np.asarray(times)
    branch = np.where(tt < t1 + shift, 0, np.where(tt < t1 + t2 + shift, -1, 1))
    units_ = tuple(system.output_units.items())
    down = _branch_curve(branch == -1, cur_c, outs, ok, drive, units_)
    up = _branch_curve(branch == 1, cur_c, outs, ok, drive, units_)
    return QuasiStaticSweep(times, cur, cur_c, outs, jnp.asarray(branch), jnp.asarray(tau), up, down, ok)


_AUTO_SOLVERS = ("tsit5", "kvaerno5")
_AUTO_MAX_STEPS = 300_000


def _simulate_cycle(system, params, inputs, times, x0, settings):
    """Simulate a slow cycle. With ``settings=None``: explicit Tsit5 first, the stiff Kvaerno5
    if Tsit5 runs out of :data:`_AUTO_MAX_STEPS` steps. Neither is best everywhere (measured on
    the +-8 mA, 2 s cycle of moog31): the smooth friction ``F_c tanh(v / v_f)`` is stiff near
    every reversal, so with 10 N of binding Tsit5 needs 20 s and fails at 30 N where Kvaerno5
    takes 4 s; with the spool on its end stop (a 30 % clogged nozzle) Kvaerno5 needs over 3
    million steps where Tsit5 takes 3 s; a healthy valve takes 0.6 s either way."""
    if settings is not None:
        return simulate(system, params, inputs, times, x0=x0, settings=settings)
    error = None
    for solver in _AUTO_SOLVERS:
        r = simulate(system, params, inputs, times, x0=x0, settings=SolverSettings(solver=solver, max_steps=_AUTO_MAX_STEPS),
                     throw=False)
        if bool(r.ok):
            return r
        error = (solver, float(r.t_reached), int(r.num_steps), r.message())
    solver, t_reached, steps, why = error
    raise SimulationError(
        f"quasi-static cycle failed with {' and '.join(_AUTO_SOLVERS)}: {solver} stopped at t = {t_reached:.4g} s of "
        f"{float(times[-1]):.4g} s after {steps} steps ({why}); pass settings=SolverSettings(max_steps=...) or a "
        "longer period"
    )


def _run_cycle(system, params, drive, k, offset, first, swing, t1, t2, samples, output, compensate, settings):
    """Simulate the three-ramp cycle (:func:`_cycle`) from the steady state at ``offset`` [A];
    returns times, coil current, compensated current, outputs, ok and the lag."""
    x0_curve = steady_states(system, params, jnp.full((1,), offset), start=offset, drive_per_ampere=k)
    if not bool(x0_curve.ok[0]):
        raise OperatingPointError(f"no steady state at the sweep's start current {offset * 1e3:.4g} mA")
    x0 = x0_curve.states[0]
    sig = _cycle(offset * k, first * k, swing * k, t1, t2)
    inputs = {drive: sig}
    times = jnp.linspace(0.0, t1 + 2.0 * t2, samples)
    r = _simulate_cycle(system, params, inputs, times, x0, settings)
    outs = dict(r.outputs)
    cur = outs["current"] if "current" in outs else sig(times) / k
    tau = jnp.zeros(())
    if compensate:
        tau = _lag(system, params, x0, _rest_inputs(system, drive, offset * k), drive, output)
        cur_c = jnp.interp(times - tau, times, cur)
    else:
        cur_c = cur
    return times, cur, cur_c, outs, r.ok, tau

# --------------------------------------------------------------------------------------------
# hysteresis and threshold


@jax.jit  # one program, not one per eager operation
def _first_crossing(levels, value, cur):
    """Abscissa ``cur`` where the running maximum of ``value`` first reaches each level
    (linear interpolation; ``value`` in time order)."""
    env = jax.lax.cummax(value)
    j = jnp.clip(jnp.searchsorted(env, levels, side="left"), 1, value.shape[0] - 1)
    v0, v1 = env[j - 1], env[j]
    frac = jnp.clip((levels - v0) / jnp.where(v1 > v0, v1 - v0, 1.0), 0.0, 1.0)
    return cur[j - 1] + frac * (cur[j] - cur[j - 1])


@eqx.filter_jit  # one program, not one per eager operation
def hysteresis(sweep: QuasiStaticSweep, i_rated, output="Q_L", trim=0.05, levels=201):
    """Hysteresis (ARP 490: the largest difference in input current needed to produce the same
    output on the up and down branches of one slow cycle, relative to rated current) [1].

    Compared over the output range both branches cover, less ``trim`` of it at each end (the
    turning points), at ``levels`` output levels; each branch is read where its output first
    reaches a level (so the flat stretch after a reversal counts to the turning point).
    """
    yu, yd = sweep.up[output], sweep.down[output]
    lo = jnp.maximum(jnp.min(yu), jnp.min(yd))
    hi = jnp.minimum(jnp.max(yu), jnp.max(yd))
    span = hi - lo
    q = jnp.linspace(lo + trim * span, hi - trim * span, levels)
    iu = _first_crossing(q, yu, sweep.up.current)
    idn = _first_crossing(-q, -yd, sweep.down.current)
    return jnp.max(jnp.abs(iu - idn)) / jnp.asarray(i_rated, dtype=jnp.float64)


@jax.jit  # one program, not one per eager operation
def _increment(mask, sign, y, cur, detection):
    """Current change [A] after the reversal that starts ``mask`` until the output ``sign * y``
    has moved ``detection`` back from its running extreme (nan if it never does)."""
    ys = jnp.where(mask, sign * y, -jnp.inf)
    env = jax.lax.cummax(ys)
    moved = mask & (env - sign * y >= detection)
    j = jnp.argmax(moved)
    j0 = jnp.argmax(mask)
    return jnp.where(jnp.any(moved), jnp.abs(cur[j] - cur[j0]), jnp.nan)


class Threshold(NamedTuple):
    """Threshold (see :func:`threshold`): the larger of the two reversals, relative to rated
    current, and the current increments [A] after the top and the bottom reversal."""

    threshold: Any
    increment_top: Any
    increment_bottom: Any


def threshold(system: System, params, *, center=0.0, amplitude=None, rate=None, detection=None,
              output="Q_L", samples=2001, compensate_lag=True, settings=None, i_rated=None,
              drive_per_ampere=None) -> Threshold:
    """Threshold (ARP 490: the increment of input current required to produce a change in valve
    output, normally the increment needed to change from an increasing to a decreasing output,
    relative to rated current).

    Simulated as a bench does it: from the steady state at ``center - amplitude`` the current
    ramps up to ``center``, reverses to ``center - amplitude`` and back to ``center`` at
    ``rate``; after each reversal the (lag-compensated) current change until the output has
    moved ``detection`` back from its extreme is the increment.

    Args:
        center: current of the upper reversal [A] (the null, typically).
        amplitude: ramp height [A] (default 25 % of rated current; must exceed the threshold).
        rate: current rate [A/s] (default 2 rated currents per second, the default sweep's).
        detection: the measurable output change [output SI unit] (default 0.1 % of the output
            at rated current, estimated from the output's change over the first ramp scaled to
            rated current; :func:`static_characteristics` passes 0.1 % of the rated flow). A
            frictionless valve shows ``detection / gain`` plus the rounding of its response at
            the corner (about ``rate x lag``): 0.19 % of rated current for moog31.

    With the smooth Coulomb friction of :func:`jaxsv.physics.coulomb_friction` a stuck spool
    still creeps (viscously, below ``spool.v_friction``), so the threshold depends somewhat on
    ``detection`` and ``rate``.
    """
    require_x64()
    drive = drive_channel(system)
    ir = float(rated_current(params, i_rated))
    a = 0.25 * ir if amplitude is None else float(amplitude)
    r = 2.0 * ir if rate is None else float(rate)
    k = (jnp.ones(()) if system.input_units[drive] == "A" else
         (jnp.asarray(drive_per_ampere) if drive_per_ampere is not None else _drive_per_ampere(system, params, drive)))
    t = a / r
    times, cur, cur_c, outs, ok, tau = _run_cycle(system, params, drive, k, float(center) - a, a, a, t, t, samples,
                                                  output, compensate_lag, settings)
    y = outs[output]
    if detection is None:
        detection = 1e-3 * jnp.max(jnp.abs(y - y[0])) * (ir / a)
    shift = tau if compensate_lag else 0.0
    tt = times
    top = (tt >= t + shift) & (tt < 2 * t + shift)
    bottom = tt >= 2 * t + shift

    inc_top = _increment(top, 1.0, y, cur_c, detection)
    inc_bottom = _increment(bottom, -1.0, y, cur_c, detection)
    if amplitude is None and not (np.isfinite(float(inc_top)) and np.isfinite(float(inc_bottom))) and a < ir:
        # the output did not move within 25 % of rated current: a large threshold; try rated current
        return threshold(system, params, center=center, amplitude=ir, rate=r, detection=detection, output=output,
                         samples=samples, compensate_lag=compensate_lag, settings=settings, i_rated=ir,
                         drive_per_ampere=drive_per_ampere)
    return Threshold(jnp.maximum(inc_top, inc_bottom) / ir, inc_top, inc_bottom)
