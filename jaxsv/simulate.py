"""The simulation entry point: :func:`simulate` integrates any :class:`jaxsv.system.System`
with diffrax and returns named outputs at the requested times.

* The solver works on scaled states ``z = x / system.state_scales(params)``, so one relative and
  one absolute tolerance mean the same for a 2e7 Pa pressure and a 2e-4 m spool.
* Default: explicit Tsit5 with a PI step-size controller, chosen by measurement: it is the
  fastest adaptive solver on the two-stage valve loops and finishes every paper scenario, the
  broken feedback spring and the stops included. A system can ask for another
  (``system.default_solver``): blocked ports, whose pressures settle in microseconds, take the
  implicit Kvaerno5 (7x faster there). See README "Solver choice". Any diffrax Runge-Kutta
  solver listed in :class:`SolverSettings` is a setting away.
* Known input discontinuities (step times) are passed to the step-size controller as jump times.
* Works under ``jax.jit``, ``jax.vmap`` and ``jax.grad``; compiled once per (system, solver,
  input structure, number of output times): new parameter values, input values or tolerances
  do not recompile.
* Failures are never silent. Called eagerly, a failed solve raises :class:`SimulationError`
  saying where and why. Inside ``vmap`` pass ``throw=False`` (or use :func:`simulate_batch`)
  and read the per-point ``result.ok``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._solve import _SOLVERS, _integrate, _stop_time
from .discrete_adjoint import adjoint_states
from .parameters import _as_float, require_x64
from .program_cache import persistent_jit
from .signals import Constant, Signal
from .system import System
from .variational import differentiable_states

__all__ = ["SolverSettings", "SimulationResult", "SimulationError", "simulate", "simulate_batch", "normalize_inputs"]

_ADJOINTS = ("checkpoint", "discrete", "forward", "sensitivity", "tangent", "direct")


class SimulationError(RuntimeError):
    """A solve that did not reach its final time, or produced non-finite states."""


class SolverSettings(eqx.Module):
    """How to integrate.

    Attributes:
        solver: one of ``tsit5``, ``dopri5``, ``dopri8``, ``heun``, ``kvaerno3``,
            ``kvaerno4``, ``kvaerno5``, or ``rk4`` (classical Runge-Kutta, fixed steps only);
            ``None`` (default) takes ``system.default_solver`` (explicit ``tsit5``, or the
            stiff ``kvaerno5`` for blocked ports and for a valve that is stiff itself).
        rtol, atol: tolerances on the scaled states: ``atol`` is relative to each state's full
            scale (supply pressure, spool travel, stroke), so small-signal work (a response of
            1e-6 of full scale) needs a correspondingly small ``atol``.
        pcoeff, icoeff: PID controller coefficients (the notes' "moderately hard" choice).
        dtmax: largest step [s] (``None``: unlimited).
        dt: a fixed step [s] (``None``, default: adaptive steps under ``rtol``/``atol``): every
            step is ``dt`` and nothing checks the error (the paper-style ``ode4`` run of seed
            003 is ``solver="rk4", dt=18.5e-6``); ``max_steps`` must cover the span over ``dt``.
        max_steps: cap on accepted plus rejected steps.
        adjoint: how derivatives through the solve are computed:
            ``"checkpoint"`` (reverse-mode autodiff through the solver: ``grad``, ``jacrev``,
            optax); ``"discrete"`` (the discrete adjoint of the explicit solver's steps,
            :mod:`jaxsv.discrete_adjoint`: the same gradient as ``"checkpoint"`` to rounding,
            on CPU the fastest with respect to many parameters, under 2x a forward solve for
            the closed loop's 81; reverse mode only, explicit solvers only, memory
            ``max_steps`` x states); ``"forward"`` (forward-mode autodiff through the solver: ``jacfwd``,
            ``jvp``); ``"sensitivity"`` (the variational equations integrated alongside the
            state in one augmented solve, :mod:`jaxsv.variational`: ``jacfwd``, ``jvp`` and
            ``grad``, with respect to parameters and ``x0`` only; about as fast as
            ``"forward"`` for a handful of directions); ``"tangent"`` (the tangent-linear model along each
            ``jvp`` direction, under error control itself: forward mode only, one direction for
            the cost of ``"forward"``, and finite where the explicit solver's forward-mode
            derivative of a stiff friction grows without bound) or ``"direct"`` (both modes,
            slower).
        checkpoints: checkpoints of the reverse-mode adjoint; ``None`` lets diffrax choose
            (about log(max_steps) of them: little memory, some recomputation; exact either way).
    """

    solver: str | None = eqx.field(static=True, default=None)
    rtol: jnp.ndarray = eqx.field(converter=_as_float, default=1e-6)
    atol: jnp.ndarray = eqx.field(converter=_as_float, default=1e-8)
    pcoeff: float = eqx.field(static=True, default=0.4)
    icoeff: float = eqx.field(static=True, default=0.3)
    dtmax: float | None = eqx.field(static=True, default=None)
    dt: float | None = eqx.field(static=True, default=None)
    max_steps: int = eqx.field(static=True, default=200_000)
    adjoint: Literal["checkpoint", "discrete", "forward", "sensitivity", "tangent", "direct"] = eqx.field(static=True, default="checkpoint")
    checkpoints: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.solver is not None and self.solver not in _SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; choose from {sorted(_SOLVERS)}")
        if self.solver == "rk4" and self.dt is None:
            raise ValueError("solver 'rk4' has no error estimate: give it a fixed step, SolverSettings(solver='rk4', dt=...)")
        if self.dt is not None and not self.dt > 0:
            raise ValueError(f"the fixed step dt must be > 0 s, got {self.dt!r}")
        if self.adjoint not in _ADJOINTS:
            raise ValueError(f"adjoint must be one of {', '.join(map(repr, _ADJOINTS))}, got {self.adjoint!r}")

    def _adjoint(self):
        if self.adjoint == "forward":
            return diffrax.ForwardMode()
        if self.adjoint == "direct":
            return diffrax.DirectAdjoint()
        return diffrax.RecursiveCheckpointAdjoint(checkpoints=self.checkpoints)


class SimulationResult(eqx.Module):
    """Named outputs and states at the requested times.

    ``result["x_v"]`` is an output (SI units, see ``output_units``); ``states`` has one column
    per entry of ``state_names`` (``result["i"]`` gives the columns of an array state ``i``). In a batch every array gains leading batch axes and ``ok``
    says which points succeeded (failed points hold non-finite values: mask them).
    """

    times: jnp.ndarray
    states: jnp.ndarray
    outputs: dict
    ok: jnp.ndarray
    num_steps: jnp.ndarray
    num_rejected: jnp.ndarray
    t_reached: jnp.ndarray
    result: diffrax.RESULTS
    state_names: tuple = eqx.field(static=True)
    output_units: tuple = eqx.field(static=True)

    def __getitem__(self, name: str):
        if name in self.outputs:
            return self.outputs[name]
        if name in self.state_names:
            return self.states[..., self.state_names.index(name)]
        entries = [k for k, n in enumerate(self.state_names) if n.startswith(name + "[")]
        if entries:  # an array state: its flat entries, in order (``i`` -> ``i[0]``, ``i[1]``...)
            return self.states[..., np.asarray(entries)]
        raise KeyError(f"no output or state {name!r}; outputs are {sorted(self.outputs)}")

    def unit(self, name: str) -> str:
        """SI unit of output ``name``."""
        return dict(self.output_units)[name]

    def message(self) -> str:
        """Why the solve stopped (for an unbatched result)."""
        return diffrax.RESULTS[self.result] if not bool(self.ok) else "successful"


def normalize_inputs(system: System, inputs) -> dict[str, Signal]:
    """Check and complete the inputs of ``system``: a dict channel -> Signal or number, or a
    single Signal when exactly one channel has no default. Missing channels with a default
    become constants; unknown channels are an error."""
    names, defaults = system.input_names, system.input_defaults
    if isinstance(inputs, (Signal, int, float)) or (hasattr(inputs, "shape") and not isinstance(inputs, Mapping)):
        required = [n for n in names if n not in defaults]
        if len(required) != 1:
            raise ValueError(
                f"{type(system).__name__} has input channels {list(names)}: pass a dict "
                f"{{channel: signal}} naming the ones you drive"
            )
        inputs = {required[0]: inputs}
    if not isinstance(inputs, Mapping):
        raise TypeError(f"inputs must be a Signal or a dict channel -> Signal, got {type(inputs).__name__}")
    unknown = [k for k in inputs if k not in names]
    if unknown:
        raise ValueError(f"unknown input channel(s) {unknown} for {type(system).__name__}; channels are {list(names)}")
    out = {}
    for n in names:
        if n in inputs:
            v = inputs[n]
            out[n] = v if isinstance(v, Signal) else Constant(v)
        elif n in defaults:
            out[n] = Constant(defaults[n])
        else:
            raise ValueError(f"input channel {n!r} of {type(system).__name__} is not given (units: {system.input_units[n]})")
    return out


def _is_traced(tree) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


@persistent_jit  # a second process loads it instead of tracing it (jaxsv.program_cache)
def _solve(system, params, inputs, ts, x0, jumps, settings, throw):
    if settings.adjoint in ("sensitivity", "tangent"):
        xs, result, num_steps, num_rejected = differentiable_states(system, params, inputs, ts, x0, jumps, settings, throw)
    elif settings.adjoint == "discrete":
        xs, result, num_steps, num_rejected = adjoint_states(system, params, inputs, ts, x0, jumps, settings, throw)
    else:
        xs, result, num_steps, num_rejected = _integrate(system, params, inputs, ts, x0, jumps, settings, throw, settings._adjoint())
    finite = jnp.all(jnp.isfinite(xs), axis=-1)
    increasing = jnp.all(ts[1:] > ts[:-1])  # refused up front where concrete; traced ones are checked here (_solve.py)
    ok = (result == diffrax.RESULTS.successful) & jnp.all(finite) & increasing
    t_reached = jnp.max(jnp.where(finite, ts, ts[0]))

    def out_at(t, x):
        return system.outputs(t, x, {k: s(t) for k, s in inputs.items()}, params)

    outputs = jax.vmap(out_at)(ts, xs)
    return SimulationResult(
        times=ts,
        states=xs,
        outputs=outputs,
        ok=ok,
        num_steps=num_steps,
        num_rejected=num_rejected,
        t_reached=t_reached,
        result=result,
        state_names=system.state_names,
        output_units=tuple(system.output_units.items()),
    )


def simulate(
    system: System,
    params,
    inputs,
    times,
    *,
    x0=None,
    settings: SolverSettings | None = None,
    throw: bool = True,
) -> SimulationResult:
    """Simulate ``system`` with parameter set ``params`` driven by ``inputs``.

    Args:
        system: e.g. ``OpenLoop(TwoStageValve())`` or ``ClosedLoop(TwoStageValve())``.
        params: the family's parameter set (SI), e.g. ``load_params("moog31")``.
        inputs: a :class:`~jaxsv.signals.Signal` for the one driven channel, or a dict
            channel -> Signal (or constant); see ``system.input_units``.
        times: increasing output times [s]; the solve runs from ``times[0]`` to ``times[-1]``.
        x0: initial state [state units] (default: ``system.initial_state(params)``, at rest).
        settings: solver, tolerances, adjoint (default :class:`SolverSettings`).
        throw: on failure raise :class:`SimulationError` (eagerly) or a runtime error (under
            ``jit``/``grad``); ``False`` returns the result with ``ok`` false instead, as a
            batch needs.

    Returns:
        :class:`SimulationResult` with ``result[name]`` for every output and state.
    """
    settings, sig, ts, jumps, traced = _prepare(system, params, inputs, times, x0, settings)
    if traced:
        return _solve(system, params, sig, ts, x0, jumps, settings, throw)
    res = _solve(system, params, sig, ts, x0, jumps, settings, False)
    if throw and not bool(res.ok):
        t_stop = float(_stop_time(system, params, sig, ts, x0, jumps, settings))  # one more solve, on failure only
        raise SimulationError(
            f"{type(system).__name__} simulation failed after {int(res.num_steps)} steps: the solver stopped at t = "
            f"{t_stop:.6g} s of {float(ts[-1]):.6g} s (outputs up to {float(res.t_reached):.6g} s; {res.message()}). Try a "
            f"larger SolverSettings(max_steps=...), the stiff solver 'kvaerno5', or check the "
            f"parameters and fault magnitudes for values that drive the model out of range."
        )
    return res


def _prepare(system, params, inputs, times, x0, settings):
    """Checked arguments of a simulation: ``(settings, inputs, times, jump times, traced)``."""
    require_x64()
    if not isinstance(system, System):
        raise TypeError(f"system must be a jaxsv System (OpenLoop, ClosedLoop, ...), got {type(system).__name__}")
    system.check_params(params)
    settings = SolverSettings() if settings is None else settings
    if settings.solver is None:
        settings = dataclasses.replace(settings, solver=system.default_solver)
    sig = normalize_inputs(system, inputs)
    ts = jnp.asarray(times, dtype=jnp.float64)
    if ts.ndim != 1 or ts.shape[0] < 2:
        raise ValueError(f"times must be a 1-D array of at least 2 increasing times, got shape {ts.shape}")
    traced = _is_traced((params, sig, ts, x0))
    if not _is_traced(ts) and not bool(np.all(np.diff(np.asarray(ts)) > 0)):
        raise ValueError("times must increase strictly")
    jump_list = sorted({j for s in sig.values() for j in s.jump_times})
    if not traced:
        t0, t1 = float(ts[0]), float(ts[-1])
        jump_list = [j for j in jump_list if t0 < j < t1]
    jumps = jnp.asarray(jump_list, dtype=jnp.float64) if jump_list else None
    return settings, sig, ts, jumps, traced


def stopped_at(system: System, params, inputs, times, *, x0=None, settings: SolverSettings | None = None) -> float:
    """The solver's own time [s] at which :func:`simulate` with these arguments stops (``times[-1]``
    where it succeeds), for failure messages: ``result.t_reached`` is the last *output* time
    reached, which can lie far before it. Costs one more solve (eager only)."""
    settings, sig, ts, jumps, _ = _prepare(system, params, inputs, times, x0, settings)
    return float(_stop_time(system, params, sig, ts, x0, jumps, settings))


def simulate_batch(
    system: System,
    params,
    inputs,
    times,
    *,
    x0=None,
    settings: SolverSettings | None = None,
    batch_inputs: bool = False,
) -> SimulationResult:
    """Simulate a batch in one vmapped solve: ``params`` (and, with ``batch_inputs=True``, the
    input signals and ``x0``) carry a leading batch axis. Never raises for a failed point:
    ``result.ok[i]`` says whether point ``i`` succeeded.

    Build batches with ``jax.vmap`` over :func:`jaxsv.parameters.replace` or
    :func:`jaxsv.faults.apply_fault`, e.g.
    ``jax.vmap(lambda m: apply_fault(p, "nozzle_clog_left", m))(jnp.linspace(0, 0.9, 10))``.
    """
    sig = normalize_inputs(system, inputs)
    axes = (0, 0 if batch_inputs else None, None if x0 is None else (0 if batch_inputs else None))

    def one(p, s, x):
        return simulate(system, p, s, times, x0=x, settings=settings, throw=False)

    return jax.vmap(one, in_axes=axes)(params, sig, x0)
