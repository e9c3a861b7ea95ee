"""Experiments: what a fit compares with the model. Each turns a parameter set into a vector of
residuals scaled by the measurement noise, differentiable in the parameters (forward mode, for
Gauss-Newton / Levenberg-Marquardt Jacobians):

* :class:`TimeDomain`: simulate the system with the measured input, compare outputs at the
  sample times (``(model - measured) / noise`` per output);
* :class:`FrequencyDomain`: compare a measured frequency response with the model's, either
  linearised at the operating point (``mode="linear"``) or simulated as the bench measures it
  (``mode="sine"``, :func:`jaxsv.analysis.stepped_sine` at the measured amplitude); residuals
  are the log-magnitude ratio and the phase difference, ``ln|H_m / H_d| / noise_mag`` and
  ``angle(H_m / H_d) / noise_phase``, which weigh every frequency alike;
* :class:`StaticCurveExperiment`: a static curve (e.g. no-load flow against current) against
  the model's steady states.

Bench quantities map to model outputs through :data:`OUTPUT_OF` (``spool_position -> x_v``...).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxsv.analysis import linearize, operating_point
from jaxsv.analysis.frequency import frequency_response
from jaxsv.signals import Sampled
from jaxsv.simulate import SolverSettings, simulate

__all__ = ["OUTPUT_OF", "TimeDomain", "FrequencyDomain", "StaticCurveExperiment", "fit_settings", "with_adjoint",
           "noise_from_differences", "shared_models", "residuals_of"]

OUTPUT_OF = {
    "current": "current",
    **{f"current_{k}": f"i_{k}" for k in range(1, 5)},  # a coil's sensed current (multi-coil valves)
    "spool_position": "x_v",
    "ram_position": "x_p",
    "lvdt_voltage": "e_p",
    "pressure_A": "P_A",
    "pressure_B": "P_B",
    "load_pressure": "P_L",
    "flow": "Q_L",
    "leakage": "Q_supply",
    "pressure_1": "P1",
    "pressure_2": "P2",
}
"""Bench quantity (see :data:`identification.readers.QUANTITIES`) -> model output name."""

def fit_settings(rtol: float = 1e-8, atol: float = 1e-10, system=None) -> SolverSettings:
    """Solver settings for fits: forward-mode sensitivities (Gauss-Newton Jacobians) at a tight
    tolerance (the gradients of weakly acting parameters are only accurate to about the solver
    tolerance, README "Solver choice"). A ``system`` whose load asks for other ones at these
    tolerances (its ``fit_solver``, ``fit_adjoint``: blocked ports, a stiff valve) gets those."""
    return SolverSettings(solver=getattr(system, "fit_solver", None), rtol=rtol, atol=atol,
                          adjoint=getattr(system, "fit_adjoint", "forward"))


class TimeDomain(eqx.Module):
    """A measured time history: inputs as sampled signals, outputs with their noise levels.

    Attributes:
        system: the system simulated.
        inputs: channel -> :class:`jaxsv.signals.Signal` (the measured command).
        times: sample times [s].
        measured: output name -> measured values at ``times`` (SI).
        noise: output name -> the standard deviation of the measurement noise (SI).
        start: ``"steady"`` (the operating point of the inputs at ``times[0]``, as a bench run
            starting from rest at its initial command) or ``"rest"`` (the system's rest state).
            Prefer ``"steady"``: from ``"rest"`` the pilot pressures build up in microseconds, and
            the forward sensitivities of that transient by the explicit default solver are not
            error-controlled (measured, moog31 4 mA step: d x_v / d nozzle clog off by 1e6
            during the transient and by 2x after it; from ``"steady"`` within 1e-5 of central
            differences at the fit tolerance).
        settings: solver settings (default :func:`fit_settings`).
        name: label in reports.
    """

    system: object = eqx.field(static=True)
    inputs: dict
    times: jnp.ndarray
    measured: dict
    noise: dict
    start: str = eqx.field(static=True, default="steady")
    settings: SolverSettings | None = None
    name: str = eqx.field(static=True, default="time history")

    def _x0(self, params):
        if self.start == "rest":
            return None
        u0 = {k: s(self.times[0]) for k, s in self.inputs.items()}
        return operating_point(self.system, params, u0, throw=False).x

    @property
    def solver_settings(self) -> SolverSettings:
        """The settings its simulations use (``settings``, default :func:`fit_settings` for its system)."""
        return self.settings or fit_settings(system=self.system)

    def predict(self, params) -> dict:
        """Model outputs at ``times`` (SI)."""
        r = simulate(self.system, params, self.inputs, self.times, x0=self._x0(params), settings=self.solver_settings, throw=False)
        return {k: jnp.where(r.ok, r[k], jnp.nan) for k in self.measured}

    def residuals(self, params):
        pred = self.predict(params)
        return jnp.concatenate([(pred[k] - self.measured[k]) / self.noise[k] for k in self.measured])

    def failure(self, params) -> str | None:
        """Why the simulation at ``params`` fails (solver, time reached, steps, reason), or
        ``None`` when it succeeds (eager; for error messages)."""
        s = self.solver_settings
        solver = s.solver or self.system.default_solver
        r = simulate(self.system, params, self.inputs, self.times, x0=self._x0(params), settings=s, throw=False)
        if bool(r.ok):
            return None
        return (f"its simulation fails: the solver {solver} (rtol {float(s.rtol):g}, atol {float(s.atol):g}) stopped at t = "
                f"{1e3 * float(r.t_reached):.4g} ms of {1e3 * float(self.times[-1]):.4g} ms after {int(r.num_steps)} steps "
                f"({r.message()}); give the experiment other SolverSettings (solver, max_steps) or check the parameters")

    @property
    def size(self) -> int:
        return int(sum(np.size(v) for v in self.measured.values()))

    @classmethod
    def from_history(cls, system, history, *, inputs: Mapping[str, str] | None = None, outputs=None, noise=None,
                     start="steady", settings=None, name=None):
        """Build from a :class:`identification.readers.TimeHistory`.

        Args:
            inputs: system channel -> bench quantity (default: the drive channel from the
                ``current`` or ``voltage`` column; ``reference`` from ``voltage`` in closed loop;
                a multi-coil valve's channels ``current_1`` ... from the columns of those names).
            outputs: bench quantities to fit (default: every recognised output column).
            noise: bench quantity -> noise standard deviation (SI) (default: estimated from the
                data's sample-to-sample differences, see :func:`noise_from_differences`).

        Only the samples of ``history.keep`` are compared (a time window: the model starts
        from the steady state at the first one's command, and is driven through any gap by the
        recorded command).
        """
        sig = history.signals
        if inputs is None:
            required = [n for n in system.input_names if n not in system.input_defaults]
            if len(required) > 1 and all(n in sig for n in required):  # one column per channel (coil)
                inputs = {n: n for n in required}
            elif len(required) != 1:
                raise ValueError(f"{type(system).__name__} has input channels {required}: say which bench column drives "
                                 "each (inputs={channel: quantity}), or use the family's bench systems (one command)")
            else:
                channel = required[0]
                quantity = {"current": "current", "voltage": "voltage", "reference": "voltage"}.get(channel, channel)
                inputs = {channel: quantity}
        missing = [q for q in inputs.values() if q not in sig]
        if missing:
            raise ValueError(f"{history.source}: no {missing} column for the input(s) {list(inputs)}; columns are {sorted(sig)}")
        if outputs is None:
            outputs = [q for q in sig if q in OUTPUT_OF and q not in inputs.values() and OUTPUT_OF[q] in system.output_units]
        bad = [q for q in outputs if q not in OUTPUT_OF or OUTPUT_OF[q] not in system.output_units]
        if bad:
            raise ValueError(f"cannot compare {bad} with {type(system).__name__}'s outputs {list(system.output_units)}")
        if not outputs:
            raise ValueError(f"{history.source}: no measured output to fit (columns {sorted(sig)})")
        noise = dict(noise or {})
        keep = np.ones(len(history.time), bool) if history.keep is None else np.asarray(history.keep, bool)
        t = jnp.asarray(history.time[keep])  # the samples compared; the command stays the whole record's
        meas = {OUTPUT_OF[q]: jnp.asarray(sig[q][keep]) for q in outputs}
        nz = {OUTPUT_OF[q]: float(noise[q]) if q in noise else noise_from_differences(sig[q]) for q in outputs}
        ins = {ch: Sampled(history.time, sig[q]) for ch, q in inputs.items()}
        return cls(system, ins, t, meas, nz, start, settings, name or f"{history.source} [{history.label}]")


def with_adjoint(experiment, adjoint: str):
    """``experiment`` with its simulations differentiated by ``adjoint`` (a
    :class:`jaxsv.SolverSettings` adjoint; the other settings its own); one without simulations
    (a static curve, a linearised frequency response) as it is."""
    if not hasattr(experiment, "solver_settings"):
        return experiment
    settings = dataclasses.replace(experiment.solver_settings, adjoint=adjoint)
    return eqx.tree_at(lambda e: e.settings, experiment, settings, is_leaf=lambda x: x is None)


def shared_models(experiments) -> tuple[tuple[int, int], ...]:
    """For each experiment, ``(pool, model)``: ``model`` is the index of the first experiment
    whose model evaluation it reads (equal ``model_key()``: a flow and a leakage curve at the
    same currents), ``pool`` the index of the first whose evaluation is made in the same call
    (equal ``pool_key()``: static curves of one bench set-up at other currents or load
    pressures, evaluated by one continuation of steady states over all their points). Both are
    the experiment's own index where it shares nothing. Computed here, concretely (call it
    outside a trace), for :func:`residuals_of`."""
    models, pools, out = {}, {}, []
    for k, e in enumerate(experiments):
        key = e.model_key() if hasattr(e, "model_key") else None  # None: shares with none
        model = k if key is None else models.setdefault(key, k)
        pool_key = e.pool_key() if hasattr(e, "pool_key") and model == k else None
        pool = out[model][0] if model != k else (k if pool_key is None else pools.setdefault(pool_key, k))
        out.append((pool, model))
    return tuple(out)


def residuals_of(experiments, params, shared=None):
    """Every experiment's residuals at ``params``, concatenated in order; with ``shared`` (of
    :func:`shared_models`), the experiments of one model read one model evaluation (a sweep's
    pressure and leakage: one continuation of steady states, not two), and the models of one
    pool are evaluated in one call (:func:`pooled_steady_outputs`)."""
    shared = tuple((k, k) for k in range(len(experiments))) if shared is None else shared
    evaluated, parts = {}, []
    for k, e in enumerate(experiments):
        pool, model = shared[k]
        if sum(s[0] == pool for s in shared) == 1:
            parts.append(e.residuals(params))
            continue
        if pool not in evaluated:
            members = sorted({s[1] for s in shared if s[0] == pool})
            models = ([experiments[members[0]].model(params)] if len(members) == 1 else
                      pooled_steady_outputs([experiments[m] for m in members], params))
            evaluated[pool] = dict(zip(members, models))
        parts.append(e.residuals_from(evaluated[pool][model], params))
    return jnp.concatenate(parts)


def noise_from_differences(y) -> float:
    """Noise standard deviation of a smooth signal plus white noise, from its second
    differences: ``std(y[k+1] - 2 y[k] + y[k-1]) / sqrt(6)`` (robustly, by the MAD), floored at
    1e-12 of the signal range."""
    y = np.asarray(y, dtype=float)
    d2 = y[2:] - 2 * y[1:-1] + y[:-2]
    mad = np.median(np.abs(d2 - np.median(d2))) * 1.4826
    return float(max(mad / np.sqrt(6.0), 1e-12 * (np.ptp(y) + 1e-300)))


class FrequencyDomain(eqx.Module):
    """A measured frequency response of ``output`` per ``input``.

    Attributes:
        freq_Hz, H: frequencies and the complex response (SI units of output/input, or
            relative, see ``relative``).
        noise_mag: standard deviation of ln|H| (a relative magnitude error: 0.01 = 1 %).
        noise_phase: standard deviation of the phase [rad].
        mode: ``"linear"``: the linearised model at the operating point ``inputs``;
            ``"sine"``: the stepped-sine simulation at ``amplitude`` about that point.
        amplitude: input amplitude (SI) for ``mode="sine"``.
        relative: compare shapes only: both responses are divided by their value at the lowest
            frequency (bench data in dB of an unknown reference).
    """

    system: object = eqx.field(static=True)
    input: str = eqx.field(static=True)
    output: str = eqx.field(static=True)
    freq_Hz: jnp.ndarray
    H: jnp.ndarray
    noise_mag: jnp.ndarray
    noise_phase: jnp.ndarray
    inputs: dict
    mode: str = eqx.field(static=True, default="linear")
    amplitude: float | None = None
    relative: bool = eqx.field(static=True, default=False)
    settings: SolverSettings | None = None
    name: str = eqx.field(static=True, default="frequency response")

    @property
    def solver_settings(self) -> SolverSettings:
        """The settings of its stepped-sine simulations (``settings``, default
        :func:`fit_settings` at rtol 1e-7, atol 1e-12)."""
        return self.settings or fit_settings(rtol=1e-7, atol=1e-12, system=self.system)

    def model(self, params):
        """The model's complex response at ``freq_Hz``."""
        if self.mode == "linear":
            op = operating_point(self.system, params, self.inputs, throw=False)
            ss = linearize(self.system, params, op, inputs=[self.input], outputs=[self.output])
            return frequency_response(ss, self.freq_Hz)
        from jaxsv.analysis import stepped_sine

        r = stepped_sine(self.system, params, self.freq_Hz, self.amplitude, input=self.input, output=self.output,
                         offset=self.inputs, settings=self.solver_settings)
        return jnp.where(r.ok, r.gain, jnp.nan)

    def residuals(self, params):
        Hm = self.model(params)
        Hd = self.H
        if self.relative:
            Hm, Hd = Hm / Hm[0], Hd / Hd[0]
        rho = Hm / Hd
        return jnp.concatenate([jnp.log(jnp.abs(rho)) / self.noise_mag, jnp.angle(rho) / self.noise_phase])

    @property
    def size(self) -> int:
        return 2 * int(np.size(self.freq_Hz))


class StaticCurveExperiment(eqx.Module):
    """A static curve: ``output`` (e.g. ``Q_L``) at steady state against the drive ``x`` (SI),
    with ``noise`` the output's measurement noise (one value, or one per point). Steady states
    are found along a continuation from the null (non-differentiable) and then polished by a
    differentiable Newton step (:func:`jaxsv.analysis.operating_point`), once per distinct drive
    value (``nodes``; a bench file of 52,000 rows at a 0.01 mA resolution has a few thousand).

    A point whose steady state did not converge, or converged outside the physical pressure
    range of its circuits (:func:`jaxsv.analysis.static_curves.physical_pressures`), has a NaN residual: a fit
    refuses such a start (:meth:`failure` says where) and rejects steps that lead there, so
    it never takes a non-converged steady state as data.

    ``sweep`` is the input channel ``x`` is of (default the drive: a curve against current; or
    ``load_pressure`` [Pa]: flow against load pressure at a fixed current), ``inputs`` the other
    inputs held fixed (SI; e.g. ``{"current": 0.025}``). The bench reads ``output + offset``
    (a sensor tare, SI); a fit moves ``offset`` when ``tare`` names it (experiments with the
    same name share one), and chooses the sign of ``y`` when ``polarity`` names the group
    (:func:`identification.fit.fit`)."""

    system: object = eqx.field(static=True)
    drive: str = eqx.field(static=True)
    output: str = eqx.field(static=True)
    x: jnp.ndarray
    y: jnp.ndarray
    noise: jnp.ndarray
    nodes: jnp.ndarray
    index: jnp.ndarray
    name: str = eqx.field(static=True, default="static curve")
    sweep: str = eqx.field(static=True, default="")
    inputs: dict = dataclasses.field(default_factory=dict)
    offset: jnp.ndarray = dataclasses.field(default_factory=lambda: jnp.asarray(0.0))
    tare: str | None = eqx.field(static=True, default=None)
    polarity: str | None = eqx.field(static=True, default=None)

    def __init__(self, system, drive, output, x, y, noise, name="static curve", *, sweep=None, inputs=None, offset=0.0,
                 tare=None, polarity=None):
        self.system, self.drive, self.output, self.name = system, drive, output, name
        self.sweep, self.tare, self.polarity = sweep or drive, tare, polarity
        self.inputs = {k: jnp.asarray(v, dtype=float) for k, v in (inputs or {}).items()}
        self.offset = jnp.asarray(offset, dtype=float)
        xs = np.asarray(x, dtype=float)
        nodes, index = np.unique(xs, return_inverse=True)
        self.x, self.y, self.noise = jnp.asarray(xs), jnp.asarray(y, dtype=float), jnp.asarray(noise, dtype=float)
        self.nodes, self.index = jnp.asarray(nodes), jnp.asarray(index.reshape(-1))

    def model_key(self):
        """What the model evaluation (:meth:`model`) depends on besides the parameters, as a
        hashable (concrete: call it outside a trace): experiments with equal keys share one
        evaluation (:func:`residuals_of`), e.g. a flow and a pressure curve at the same currents."""
        inputs = tuple(sorted((k, float(v)) for k, v in self.inputs.items()))
        return ("steady", self.system, self.drive, self.sweep, inputs, np.asarray(self.nodes).tobytes())

    def pool_key(self):
        """What a model evaluation shares with other experiments' besides the parameters (a
        hashable): experiments with equal keys and other points are evaluated in one call on
        all their points (:func:`pooled_steady_outputs`), e.g. a flow curve against current and
        one against load pressure, both on the open ports."""
        return ("steady", self.system, self.drive)

    def steady_targets(self) -> dict:
        """The inputs [SI] of the steady state at each of ``nodes``: every input channel of the
        system (name -> array), the swept one at the node, the others at ``inputs`` or their
        defaults."""
        n = self.nodes.shape[0]
        u = {k: jnp.full(n, self.system.input_defaults.get(k, 0.0), dtype=jnp.float64) for k in self.system.input_names}
        u.update({k: jnp.broadcast_to(v, (n,)) for k, v in self.inputs.items()})
        u[self.sweep] = self.nodes
        return u

    @eqx.filter_jit
    def steady_outputs(self, params):
        """``(outputs, ok)`` at each of ``nodes``: :func:`steady_outputs` at :meth:`steady_targets`."""
        return steady_outputs(self.system, self.drive, params, self.steady_targets())

    def model(self, params):
        """The model evaluation its residuals read: ``(outputs, ok)`` of :meth:`steady_outputs`."""
        return self.steady_outputs(params)

    def predict_from(self, model, params):
        """The model's steady output at each data point [SI] from ``model`` (:meth:`model` at
        ``params``, its own or an equal-keyed experiment's); NaN where it did not converge."""
        outputs, ok = model
        return jnp.where(ok, outputs[self.output], jnp.nan)[self.index]

    def predict(self, params):
        """The model's steady output at each data point [SI]; NaN where it did not converge."""
        return self.predict_from(self.model(params), params)

    def residuals_from(self, model, params):
        """:meth:`residuals` from a model evaluation (:meth:`predict_from`)."""
        return (self.predict_from(model, params) + self.offset - self.y) / self.noise

    def residuals(self, params):
        return self.residuals_from(self.model(params), params)

    def failure(self, params) -> str | None:
        """Where the model has no converged, physical steady state (``None`` if everywhere)."""
        _, ok = self.steady_outputs(params)
        bad = np.asarray(self.nodes)[~np.asarray(ok)]
        if not bad.size:
            return None
        unit = dict(self.system.input_units).get(self.sweep, "")
        return (f"no converged, physical steady state at {bad.size} of {np.size(self.nodes)} {self.sweep} values "
                f"(from {bad.min():.4g} to {bad.max():.4g} {unit})")

    @property
    def size(self) -> int:
        return int(np.size(self.x))


def steady_outputs(system, drive: str, params, targets: dict):
    """``(outputs, ok)`` of ``system`` at the inputs ``targets`` [SI] (every input channel, one
    array entry per point): the model's steady outputs [SI] (name -> array) and whether its
    steady state converged to a physical one. The continuation's steady state ``x*`` (no
    gradient; :func:`jaxsv.analysis.static_curves.steady_states` from the rest state at zero
    ``drive``) is followed by one Newton step with gradients, ``x* - J^-1 f(x*, p)`` with ``J``
    held constant: at convergence its value is ``x*`` and its derivative the implicit function
    theorem's ``-J^-1 df/dp`` (as in :func:`jaxsv.analysis.operating_point`). The system's free
    integrators are held there, as the continuation holds them."""
    from jaxsv.analysis.operating_point import _RATE_SCALE
    from jaxsv.analysis.static_curves import physical_pressures, steady_states
    from jaxsv.linalg import solve

    frozen, fixed = jax.lax.stop_gradient((params, targets))  # targets may carry tangents (sweeps)
    guess = steady_states(system, frozen, fixed[drive], inputs={k: v for k, v in fixed.items() if k != drive})
    scale = jax.lax.stop_gradient(system.state_scales(params))
    held = jnp.asarray([n in system.free_integrators for n in system.state_names])

    def one(u, x_star):
        f = lambda z, p: system.rhs(0.0, z * scale, u, p) / scale / _RATE_SCALE
        z = x_star / scale
        J = jnp.where(held[:, None], jnp.eye(z.shape[0]), jax.lax.stop_gradient(jax.jacfwd(f)(z, frozen)))
        x = (z - solve(J, jnp.where(held, 0.0, f(z, params)))) * scale
        return system.outputs(0.0, x, u, params), physical_pressures(system, x, params)

    outputs, ok = jax.vmap(one)(targets, jax.lax.stop_gradient(guess.states))
    return outputs, ok & guess.ok


def pooled_steady_outputs(experiments, params) -> list:
    """The model evaluations (``(outputs, ok)`` of :meth:`StaticCurveExperiment.steady_outputs`)
    of ``experiments`` of one ``pool_key()``, from one :func:`steady_outputs` call on all their
    points: one continuation of steady states to trace and compile where each experiment
    would have its own (a flow, a flow-against-pressure, a pressure and a leakage curve of a
    joint fit: two, one per bench set-up)."""
    _, system, drive = experiments[0].pool_key()
    targets = [e.steady_targets() for e in experiments]
    outputs, ok = steady_outputs(system, drive, params, {k: jnp.concatenate([t[k] for t in targets]) for k in targets[0]})
    sizes = np.asarray([t[drive].shape[0] for t in targets])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    return [(jax.tree_util.tree_map(lambda v, a=a, b=b: v[a:b], outputs), ok[a:b]) for a, b in zip(starts, ends)]
