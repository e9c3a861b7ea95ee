"""Quasi-static sweeps as a bench records them: a slow coil-current sweep (time, current, a flow
or a pressure, several cycles, rates and reversals as recorded), fitted in time order with spool
friction (hysteresis) and a bench sensor's lag.

The model of a recorded sweep (:class:`SweepExperiment`) is the steady-state curve plus two
effects, each from physics:

* **friction as a play**: a spool sliding in direction ``s`` feels the Coulomb force ``-s F_c``
  (:func:`jaxsv.physics.coulomb_friction` once ``|v| >> v_friction``); the pilot stage holds
  it off at the cost of a current offset, the friction over the spool's hydraulic stiffness
  expressed in current (the static-stiffness argument of Merritt, "Hydraulic Control
  Systems"): ``h = F_c |dx_v/dF / dx_v/di|`` at the null steady state (:func:`friction_offset`,
  with ``dx/dF`` and ``dx/di`` from the implicit function theorem on the steady state). While
  the current reverses, the stuck spool waits until the current has moved ``2 h``: the valve
  sees the current through a play (backlash) operator of half-width ``h``, ``i_eff[k] =
  clip(i_eff[k-1], i[k] - h, i[k] + h)`` (:func:`play`), starting at the steady state of the
  first current; the output is the frictionless steady state at ``i_eff``;
* **the sensor lag**: a first-order lag of time constant ``tau`` on the measured quantity
  (:func:`jaxsv.components.sensors.first_order_lag`, the exact discretisation), a nuisance
  parameter of the fit: it is the bench's flow meter or transducer, no part of the valve, so it
  is reported with its interval and not written into the fitted parameter file.

Why not simulate the recorded current (measured on moog31, a +-8 mA triangle of 20 s period,
two cycles, rtol 1e-8, on this 2-core machine shared with other jobs): the frictionless valve
takes Tsit5 928,567 steps and 50 s (the pilot chambers' microsecond dynamics bound an explicit
step); Kvaerno5 takes 10,056 steps with 2 N of friction, and 67,615 steps and 17 s with the
friction smoothing ``spool.v_friction`` at 3 um/s. A fit needs that per iteration for the
primal and for every free parameter's sensitivity: an estimated 10-20 minutes a fit. And at a
bench's sweep rate the spool moves at 10-100 um/s, near the default ``v_friction`` of 100 um/s,
where the smooth Coulomb friction is half viscous: that simulation showed 0.12 mA of the
0.26 mA hysteresis width it shows at 3 um/s. The quasi-static form is the sliding limit the
bench sees, and it is cheap: 0.15 s per evaluation of a 401-sample sweep once compiled (the
compilation takes one to two minutes here). Its friction offset agrees with a simulated
sliding spool (2 N on moog31: 0.1303 against 0.1302 mA, ``tests/test_fit_quasi_static.py``). It
leaves out the valve's own dynamics (milliseconds, against sweeps of seconds) and the torque
motor's magnetic hysteresis (which a fit of this model reads as friction).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxsv import parameters as P
from jaxsv.components.sensors import SensorLag, first_order_lag

from .experiments import OUTPUT_OF, StaticCurveExperiment, noise_from_differences
from .fit import FitResult

__all__ = ["SweepExperiment", "friction_offset", "play", "with_sensor_lag", "valve_part", "apparent_half_width",
           "sweep_experiments", "prepare_fit", "finish_fit", "SweepFitResult"]

LAG_SECTION = "sensor_lag"
"""The section of the fit's parameter set holding the bench sensor's lag (``sensor_lag.tau``)."""


@jax.jit
def play(current, half_width):
    """The play (backlash) operator: ``i_eff[k] = clip(i_eff[k-1], i[k] - h, i[k] + h)`` from
    ``i_eff[0] = i[0]`` [A], in time order (``lax.scan``)."""

    def step(prev, i):
        out = jnp.clip(prev, i - half_width, i + half_width)
        return out, out

    _, out = jax.lax.scan(step, current[0], current[1:])
    return jnp.concatenate([current[:1], out])


@eqx.filter_jit  # one compiled version serves the fit's start, its report and the tests
def friction_offset(system, params, drive, *, friction="spool.F_coulomb", velocity="v_v", position="x_v"):
    """Current offset [A] per newton of spool friction at the null steady state:
    ``|dx_v/dF / dx_v/di|``, with ``dx/dF = -J^-1 df/dF`` and ``dx/di = -J^-1 df/di`` (implicit
    function theorem at ``f(x, i, p) = 0``; ``J`` in the system's state scales). The force
    direction ``df/dF`` is the derivative of the state rate in ``friction`` on a spool sliding
    at ``velocity = +1000 v_friction`` (where the smooth friction is ``-F_c`` exactly, and
    ``F_c`` enters nothing else). Differentiable in ``params``."""
    from jaxsv.analysis import operating_point
    from jaxsv.linalg import solve

    names = list(system.state_names)
    missing = [n for n in (velocity, position) if n not in names]
    if missing:
        raise ValueError(f"{type(system).__name__} has no state {missing[0]!r} (states {names}): the friction offset needs "
                         "the spool's position and velocity states")
    u = {n: jnp.asarray(system.input_defaults.get(n, 0.0), dtype=jnp.float64) for n in system.input_names}
    x0 = operating_point(system, params, u, throw=False).x
    scale = system.state_scales(params)
    v_f = P.get(params, friction.rpartition(".")[0] + ".v_friction")

    def f(z, drive_value, force):
        return system.rhs(0.0, z * scale, {**u, drive: drive_value}, P.replace(params, friction, force)) / scale

    z0 = x0 / scale
    F0 = P.get(params, friction)
    J = jax.jacfwd(f)(z0, u[drive], F0)
    df_di = jax.jacfwd(f, argnums=1)(z0, u[drive], F0)
    sliding = z0.at[names.index(velocity)].set(1e3 * v_f / scale[names.index(velocity)])
    df_dF = -jax.jacfwd(f, argnums=2)(sliding, u[drive], F0)  # a force +F on the spool: -(d rate / d F_c) at v > 0
    k = names.index(position)
    return jnp.abs(solve(J, df_dF)[k] / solve(J, df_di)[k])


class SweepExperiment(StaticCurveExperiment):
    """A recorded quasi-static sweep: ``output`` (e.g. ``Q_L``, ``P_L``) at ``times`` [s] under
    the recorded drive ``x`` [A], modelled as in the module docstring: the steady state at the
    current through the friction play, read through the sensor lag when ``lagged``.

    ``tau`` [s] is the lag used when the parameter set carries none (:func:`with_sensor_lag`
    adds one, as a free parameter of the fit); ``friction``, ``velocity``, ``position`` name
    the Coulomb friction parameter and the spool's states (:func:`friction_offset`)."""

    times: jnp.ndarray
    tau: jnp.ndarray
    lagged: bool = eqx.field(static=True)
    friction: str = eqx.field(static=True)
    velocity: str = eqx.field(static=True)
    position: str = eqx.field(static=True)

    def __init__(self, system, drive, output, times, x, y, noise, *, lagged=False, tau=0.0, name="quasi-static sweep",
                 friction="spool.F_coulomb", velocity="v_v", position="x_v"):
        super().__init__(system, drive, output, x, y, noise, name=name)
        t = np.asarray(times, dtype=float)
        if t.shape != np.shape(x) or not np.all(np.diff(t) > 0):
            raise ValueError(f"{name}: times must be increasing, one per current sample ({t.shape} against {np.shape(x)})")
        self.times, self.tau, self.lagged = jnp.asarray(t), jnp.asarray(tau, dtype=jnp.float64), bool(lagged)
        self.friction, self.velocity, self.position = friction, velocity, position

    def half_width(self, params):
        """The friction play's half-width ``h`` [A] (:func:`friction_offset` times ``F_c``)."""
        valve = valve_part(params)
        k = friction_offset(self.system, valve, self.drive, friction=self.friction, velocity=self.velocity,
                            position=self.position)
        return k * P.get(valve, self.friction)

    def lag(self, params):
        """The sensor's time constant [s]: the parameter set's ``sensor_lag.tau``, else ``tau``."""
        return getattr(params, LAG_SECTION).tau if hasattr(params, LAG_SECTION) else self.tau

    def model_key(self):
        """:meth:`StaticCurveExperiment.model_key` for a sweep: the model is the steady state at
        the recorded current through the friction play, so sweeps of one recording (a pressure
        and a leakage) share it, whatever their outputs and lags."""
        return ("sweep", self.system, self.drive, self.friction, self.velocity, self.position, np.asarray(self.x).tobytes())

    def pool_key(self):
        """None: a sweep's points move with the parameters (through the play) and are read
        through its lag, so it pools with no other experiment (:func:`identification.experiments.shared_models`)."""
        return None

    def _through_play(self, params):
        """This sweep with its nodes the recorded currents through the friction play [A]."""
        return eqx.tree_at(lambda e: e.nodes, self, play(self.x, self.half_width(params)))

    @eqx.filter_jit
    def model(self, params):
        """``(outputs, ok)``: the steady outputs [SI] at every sample's current through the play."""
        return self._through_play(params).steady_outputs(valve_part(params))

    def predict_from(self, model, params):
        """The model's reading at ``times`` [SI] from ``model`` (:meth:`model`); NaN from the
        first sample whose steady state did not converge to a physical one (the lag carries it on)."""
        outputs, ok = model
        y = jnp.where(ok, outputs[self.output], jnp.nan)
        return first_order_lag(self.times, y, self.lag(params)) if self.lagged else y

    @eqx.filter_jit
    def predict(self, params):
        """The model's reading at ``times`` [SI] (:meth:`predict_from`)."""
        return self.predict_from(self.model(params), params)

    def failure(self, params) -> str | None:
        """Where the model has no converged, physical steady state on the sweep (``None`` if everywhere)."""
        return StaticCurveExperiment.failure(self._through_play(params), valve_part(params))

    def with_lag(self, tau) -> SweepExperiment:
        """The same experiment with the lag ``tau`` [s] fixed (to plot a fit's result on the valve's parameters)."""
        return eqx.tree_at(lambda e: e.tau, self, jnp.asarray(tau, dtype=jnp.float64))


# --------------------------------------------------------------------------------------------
# the bench sensor as a nuisance section of the fit's parameter set

_WITH_LAG: dict = {}


def _class_with_lag(cls):
    """``cls`` (a valve's parameter set) with a :class:`SensorLag` section ``sensor_lag`` added."""
    if cls not in _WITH_LAG:
        _WITH_LAG[cls] = type(f"{cls.__name__}OnBench", (cls,), {
            "__annotations__": {LAG_SECTION: SensorLag}, LAG_SECTION: eqx.field(default=None), "__module__": __name__,
            "__doc__": f"{cls.__name__} with the bench sensor's lag (section ``{LAG_SECTION}``), for a fit."})
    return _WITH_LAG[cls]


def with_sensor_lag(params, tau):
    """``params`` with the section ``sensor_lag`` (a :class:`SensorLag` of ``tau`` [s]): its
    ``sensor_lag.tau`` can then be freed in a fit like any parameter."""
    fields = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    return _class_with_lag(type(params))(**fields, **{LAG_SECTION: SensorLag(tau=jnp.asarray(tau, dtype=jnp.float64))})


def valve_part(params):
    """The valve's own parameter set of one made by :func:`with_sensor_lag` (else ``params``)."""
    if not hasattr(params, LAG_SECTION):
        return params
    base = type(params).__mro__[1]
    return base(**{f.name: getattr(params, f.name) for f in dataclasses.fields(base)})


def apparent_half_width(current, y) -> float:
    """Half the current distance [A] between the rising and the falling branches of a loop at
    equal output, the median over the middle half of the output range (0 with one branch): a
    start for the friction, read off the data."""
    i, y = np.asarray(current, float), np.asarray(y, float)
    di = np.gradient(i)
    up, down = di > 0, di < 0
    if up.sum() < 3 or down.sum() < 3:
        return 0.0
    lo, hi = np.percentile(y, [25, 75])
    levels = np.linspace(lo, hi, 21)
    iu = np.interp(levels, *_sorted(y[up], i[up]))
    idn = np.interp(levels, *_sorted(y[down], i[down]))
    return float(abs(np.median(iu - idn)) / 2)


def _sorted(y, i):
    k = np.argsort(y)
    return y[k], i[k]


# --------------------------------------------------------------------------------------------
# fitting: the command line's --kind quasi-static


def sweep_experiments(histories, system, drive, *, noise=None, lag=None, tau=0.5, source="") -> list[SweepExperiment]:
    """One :class:`SweepExperiment` per recorded output of each time history
    (:class:`identification.readers.TimeHistory`, SI): the drive from its ``current`` column,
    ``noise`` (bench quantity -> SI standard deviation; default from the second differences),
    the quantity ``lag`` (``"flow"``, ``"pressure"``, a bench quantity or ``None``) read
    through the sensor lag (start ``tau`` [s])."""
    from .readers import BenchDataError

    if system.input_units[drive] != "A":
        raise BenchDataError(f"a quasi-static sweep is driven by its current column: the drive {drive!r} is in "
                             f"{system.input_units[drive]} (use the bench's current drive)")
    noise = dict(noise or {})
    out, lagged_any = [], False
    for h in histories:
        if "current" not in h.signals:
            raise BenchDataError(f"{h.source} [{h.label}]: a quasi-static sweep needs a current column; columns are {sorted(h.signals)}")
        outputs = [q for q in h.signals if q in OUTPUT_OF and q != "current" and OUTPUT_OF[q] in system.output_units]
        if not outputs:
            raise BenchDataError(f"{h.source} [{h.label}]: no measured output to fit (columns {sorted(h.signals)})")
        for q in outputs:
            lagged = lag is not None and (lag == q or lag in q.split("_"))
            lagged_any |= lagged
            sigma = noise[q] if q in noise else noise_from_differences(h.signals[q])
            out.append(SweepExperiment(system, drive, OUTPUT_OF[q], h.time, h.signals["current"], h.signals[q], sigma,
                                       lagged=lagged, tau=tau, name=f"{Path(h.source).name} [{h.label}] {q}"))
    if lag is not None and not lagged_any:
        raise BenchDataError(f"--sensor-lag {lag}: no {lag} column in {source or 'the files'} (measured: "
                         f"{', '.join(sorted({e.output for e in out}))})")
    return out


def prepare_fit(params, free, bounds, experiments):
    """``(params, free, bounds)`` for :func:`identification.fit.fit` of sweeps: with a lagged
    experiment, the parameter set with the sensor section (starting at its ``tau``) and
    ``sensor_lag.tau`` free; a free friction starting at 0 starts instead at the loop width
    read off the data (:func:`apparent_half_width` of the unlagged experiments, if any, over
    :func:`friction_offset`), and without
    given bounds is searched over 1e-3 to 1e3 times that start (a logistic search from a bound
    of 0 would start with no gradient)."""
    free, bounds = list(free), dict(bounds)
    lagged = [e for e in experiments if e.lagged]
    if lagged and not hasattr(params, LAG_SECTION):
        params = with_sensor_lag(params, lagged[0].tau)
        free.append(f"{LAG_SECTION}.tau")
    friction = experiments[0].friction
    if friction in free and float(P.get(params, friction)) == 0.0:
        e = experiments[0]
        k = float(friction_offset(e.system, valve_part(params), e.drive, friction=friction, velocity=e.velocity,
                                   position=e.position))
        unlagged = [e for e in experiments if not e.lagged] or experiments  # a lag widens the loop too
        width = max(apparent_half_width(e.x, e.y) for e in unlagged)
        start = max(width / k, 1e-3) if k > 0 else 1.0
        params = P.replace(params, friction, start)
        bounds.setdefault(friction, (start * 1e-3, start * 1e3))
    return params, free, bounds


@dataclasses.dataclass
class SweepFitResult(FitResult):
    """A fit of sweeps (:func:`finish_fit`): the :class:`identification.fit.FitResult` on the
    valve's own parameters (what :meth:`save` writes), plus the sensor lag ``tau`` [s] with its
    95 % interval (``None`` without one), the friction play's half-width [A] and its current per
    newton [A/N] per experiment, and the friction's 95 % interval [N] (``None`` if not free)."""

    tau: tuple | None = None
    half_widths: dict = dataclasses.field(default_factory=dict)
    friction_ci: tuple | None = None

    def report(self) -> str:
        lines = [super().report(), ""]
        shared = {}  # experiments of one bench set-up share their play: one line for them
        for name, width in self.half_widths.items():
            shared.setdefault(width, []).append(name)
        for (h, per_newton), names in shared.items():
            name = ", ".join(names)
            ci = ""
            if self.friction_ci is not None:
                ci = f" (95 % [{2e3 * per_newton * self.friction_ci[0]:.4g}, {2e3 * per_newton * self.friction_ci[1]:.4g}])"
            lines.append(f"hysteresis width (friction play) {name}: {2e3 * h:.4g} mA{ci}, {1e3 * per_newton:.4g} mA per N "
                         "of spool friction")
        if self.tau is not None:
            t, lo, hi = self.tau
            lines.append(f"sensor lag (the bench instrument's, not saved in the parameter file): tau = {t:.4g} s, "
                         f"95 % [{lo:.4g}, {hi:.4g}] s")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """:meth:`FitResult.to_dict` with the play's half-width per experiment and the sensor lag (SI)."""
        d = super().to_dict()
        d["friction_play"] = {n: {"half_width": h, "per_newton": k, "unit": "A"} for n, (h, k) in self.half_widths.items()}
        if self.tau is not None:
            d["sensor_lag"] = {"tau": self.tau[0], "ci95": list(self.tau[1:]), "unit": "s"}
        return d


def finish_fit(res, experiments):
    """``(result, experiments, start)`` after :func:`identification.fit.fit` of sweeps: the
    result (:class:`SweepFitResult`) on the valve's own parameters, so the fitted file holds no
    bench sensor, the experiments with the fitted lag fixed and the valve's start (for plots)."""
    names = list(res.free.names)
    tau = None
    if f"{LAG_SECTION}.tau" in names:
        k = names.index(f"{LAG_SECTION}.tau")
        tau = (float(res.estimates[k]), float(res.ci95[k, 0]), float(res.ci95[k, 1]))
    fitted = res.params
    widths = {}
    for e in experiments:
        per_newton = float(friction_offset(e.system, valve_part(fitted), e.drive, friction=e.friction,
                                            velocity=e.velocity, position=e.position))
        widths[e.name] = (per_newton * float(P.get(valve_part(fitted), e.friction)), per_newton)
    friction = experiments[0].friction
    ci = tuple(float(v) for v in res.ci95[names.index(friction)]) if friction in names else None
    lag = float(experiments[0].lag(fitted))
    base = {f.name: getattr(res, f.name) for f in dataclasses.fields(FitResult)}
    out = SweepFitResult(**{**base, "params": valve_part(fitted), "start": valve_part(res.start)}, tau=tau, half_widths=widths,
                         friction_ci=ci)
    return out, [e.with_lag(lag) for e in experiments], out.start
