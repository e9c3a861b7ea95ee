"""Static characteristics of a servovalve: the bench curves and the figures read from them.

Definitions follow SAE ARP 490 ("Electrohydraulic servovalves", the test definitions that
MIL-V-27162 and the valve catalogues use) and seed 002 sec. 4.1 (pressure, no-load flow and
internal-leakage characteristic curves):

* **no-load flow curve**: control flow ``Q_L`` against input current with zero load pressure
  (ports shorted through a flow meter; :class:`jaxsv.PressureLoad` with ``P_L = 0``);
* **pressure curve**: load pressure ``P_L = P_A - P_B`` against current with the control ports
  blocked (:class:`jaxsv.BlockedPorts`);
* **internal-leakage curve**: total flow from supply to return with blocked ports against
  current, split into the pilot stage (``Q_pilot``) and the power stage (``Q_spool_supply``);
* **flow-load family**: ``Q_L`` over a grid of load pressures for several currents.

Each curve is available two ways:

* *steady state* (:func:`flow_curve`, :func:`pressure_curve`, :func:`leakage_curve`,
  :func:`flow_pressure_family`): one steady state per current, vmapped over the grid. The
  steady state solves the residual of :func:`jaxsv.analysis.operating_point`
  (``dx/dt / scale / 1e4``, converged below ``1e-6``) by Newton's method, but continued along
  a path from a start current in small geometric steps: plain Newton from rest cycles on the
  square-root orifice law at blocked ports (a port pressure saturating at supply or return
  pressure), which the continuation avoids;
* *quasi-static* (:func:`quasi_static_sweep`): a slow triangular current cycle simulated with
  :func:`jaxsv.simulate`, as a bench records it, with the up and down branches. Spool friction
  (the ``slide_binding`` fault) opens a hysteresis loop; without friction the branches fall on
  the steady-state curve. The valve's dynamic lag (the low-frequency group delay of the
  linearised model, ``tau = -H'(0) / H(0)``, Coulomb friction left out) is removed from the
  branches by default, so a sweep fast enough for the smooth Coulomb friction to develop fully
  (spool velocity several times ``spool.v_friction``) still reads as a slow one.

Figures (SI; :meth:`StaticFigures.bench` converts to L/min, bar, mA and %):

* rated flow, flow gains, symmetry, linearity, null bias: :func:`flow_figures`;
* pressure gain: :func:`pressure_gain`; leakage: :func:`leakage`;
* hysteresis: :func:`hysteresis`; threshold: :func:`threshold`;
* all of them for one valve: :func:`static_characteristics`.

Everything works for any :class:`jaxsv.system.System` with one drive channel (coil current
``current`` [A], or a voltage with a ``current`` output) and the outputs ``Q_L``, ``P_L``,
``Q_supply``, ``Q_pilot``, ``Q_spool_supply``, ``x_v`` that :class:`jaxsv.OpenLoop` offers.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import family, units
from ..io import display_unit, to_display
from ..parameters import require_x64
from ..signals import Constant, Ramp
from ..simulate import SimulationError, SolverSettings, simulate
from ..system import System
from .linear import linearize
from .operating_point import _RATE_SCALE, OperatingPoint, OperatingPointError, newton_iterate

__all__ = [
    "BENCH_UNITS",
    "StaticCurve",
    "FlowPressureFamily",
    "QuasiStaticSweep",
    "FlowFigures",
    "PressureGain",
    "Leakage",
    "Threshold",
    "StaticFigures",
    "StaticCharacteristics",
    "bench_systems",
    "drive_channel",
    "rated_current",
    "linear_model",
    "bench_display",
    "steady_states",
    "flow_curve",
    "pressure_curve",
    "leakage_curve",
    "flow_pressure_family",
    "quasi_static_sweep",
    "flow_figures",
    "null_bias",
    "pressure_gain",
    "leakage",
    "hysteresis",
    "threshold",
    "static_characteristics",
]

BENCH_UNITS = {"A": "mA", "m^3/s": "L/min", "Pa": "bar", "m": "mm", "V": "V", "rad": "mrad", "N m": "N m"}
"""Units of the bench sheet for each SI unit (CSV columns and plots of static curves)."""


_OK_RESIDUAL = 1e-6  # the convergence test of jaxsv.analysis.operating_point
_STOP_RESIDUAL = 1e-13  # Newton stops below this (round-off floor ~1e-14 at saturated ports)
_MAX_NEWTON = 64  # Newton steps per continuation step (a saturated port may need ~35)
_CHUNK = 41  # steady-state batches are padded to a multiple of this size (one compilation)
_PATH = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, 12)])  # continuation fractions


# --------------------------------------------------------------------------------------------
# systems, drive and rated current


def bench_systems(valve) -> tuple[System, System]:
    """The two bench set-ups of a valve part: ``(no-load / loaded ports, blocked ports)``, i.e.
    ``OpenLoop(valve, PressureLoad(pairs))`` and ``OpenLoop(valve, BlockedPorts(ports))`` on all
    its ports, in the bench vocabulary of its family (:func:`jaxsv.family.bench_systems`)."""
    return family.bench_systems(valve)


def drive_channel(system: System) -> str:
    """The one input channel without a default value (the coil drive)."""
    required = [n for n in system.input_names if n not in system.input_defaults]
    if len(required) != 1:
        raise ValueError(
            f"static characteristics need a system with exactly one drive channel; "
            f"{type(system).__name__} has {required or 'none'} (inputs {list(system.input_names)})"
        )
    return required[0]


def rated_current(params, i_rated=None):
    """Rated current [A]: ``i_rated`` if given, else the family's rated bench command
    (``bench.rated``, e.g. ``torque_motor.i_rated``)."""
    if i_rated is not None:
        return jnp.asarray(i_rated, dtype=jnp.float64)
    return jnp.asarray(family.get_family(params).rated(params), dtype=jnp.float64)


_LINEAR_OUTPUTS = ("current", "x_v", "Q_L", "P_L")


def linear_model(system: System, params, x, u: dict, drive: str):
    """Linearisation of ``system`` at state ``x`` [state units] and inputs ``u`` from the drive
    channel to the outputs ``current``, ``x_v``, ``Q_L``, ``P_L`` (those the system has): one
    output selection, so every use (lag, drive gain, bandwidth) shares one compiled model.
    The system's free integrators are held, as in its steady states."""
    outs = [n for n in _LINEAR_OUTPUTS if n in system.output_units]
    op = OperatingPoint(jnp.asarray(x, dtype=jnp.float64), {k: jnp.asarray(v, dtype=jnp.float64) for k, v in u.items()},
                        jnp.zeros(()), jnp.asarray(True), jnp.zeros((), jnp.int32), system.state_names)
    return linearize(system, params, op, inputs=[drive], outputs=outs, hold=system.free_integrators)


def _rest_inputs(system, drive, value=0.0):
    u = {n: jnp.asarray(system.input_defaults.get(n, 0.0), dtype=jnp.float64) for n in system.input_names}
    u[drive] = jnp.asarray(value, dtype=jnp.float64)
    return u


def _drive_per_ampere(system: System, params, drive: str):
    """Drive units per ampere of steady coil current: 1 for a current drive; for another drive
    the inverse DC gain from the drive to the ``current`` output at rest (Ohm's law of the
    coil for a voltage drive, seed 000 eq. 1: di = 2 e_g / R_c)."""
    if system.input_units[drive] == "A":
        return jnp.ones((), jnp.float64)
    if "current" not in system.output_units:
        raise ValueError(
            f"drive channel {drive!r} is not a current and {type(system).__name__} has no 'current' output: "
            "give the drive values per ampere (drive_per_ampere=)"
        )
    ss = linear_model(system, params, system.initial_state(params), _rest_inputs(system, drive), drive)
    return 1.0 / ss.dc_gain()[ss.output_names.index("current"), 0]


# --------------------------------------------------------------------------------------------
# steady states along a continuation path


@eqx.filter_jit
def _steady_path(system, params, start: dict, target: dict):
    """Steady state at inputs ``target``, continued from the rest state through steady states
    at ``start + (target - start) * q`` for the fractions ``q`` of :data:`_PATH` (``q = 0``:
    Newton from rest at ``start``). The system's free integrators are held at their rest value
    (as :func:`jaxsv.analysis.operating_point` holds them). Returns ``(x, outputs, ok)``."""
    scale = jax.lax.stop_gradient(system.state_scales(params))
    z_rest = system.initial_state(params) / scale
    free = jnp.asarray([n in system.free_integrators for n in system.state_names])

    def residual(zz, u):
        return jnp.where(free, zz - z_rest, system.rhs(0.0, zz * scale, u, params) / scale / _RATE_SCALE)

    def at(q):
        return {k: start[k] + (target[k] - start[k]) * q for k in target}

    def step(z, q):
        u = at(q)
        return newton_iterate(lambda zz: residual(zz, u), z, max_steps=_MAX_NEWTON, atol=1e-12,
                              residual_tol=_STOP_RESIDUAL)[0], None

    z, _ = jax.lax.scan(step, z_rest, jnp.asarray(_PATH))
    x = z * scale
    res = jnp.max(jnp.abs(residual(z, target)))
    ok = jnp.all(jnp.isfinite(x)) & (res < _OK_RESIDUAL) & physical_pressures(system, x, params)
    return x, system.outputs(0.0, x, target, params), ok


def physical_pressures(system, x, params):
    """Whether every pressure state of ``system`` (unit Pa) at the state ``x`` lies between the
    lowest return and the highest supply pressure of its valve's circuits (to 0.1 % of their
    difference): at a steady state every chamber is fed through orifices from a supply and
    drained to a return, so a Newton solution outside (e.g. 298 bar at a 206 bar supply) is a
    spurious root of the regularised orifice law, not a steady state. True for a system
    without a valve part or without pressure states."""
    from ..parts import circuit_contexts

    valve = getattr(system, "valve", None)
    idx = [i for i, u in enumerate(system.state_units.values()) if u == "Pa"]
    if valve is None or not idx:
        return jnp.asarray(True)
    ctx = list(circuit_contexts(valve, params).values())
    lo = jnp.min(jnp.stack([jnp.asarray(c.Pr) for c in ctx]))
    hi = jnp.max(jnp.stack([jnp.asarray(c.Ps) for c in ctx]))
    tol = 1e-3 * (hi - lo)
    p = x[..., jnp.asarray(idx)]
    return jnp.all((p >= lo - tol) & (p <= hi + tol), axis=-1)


@eqx.filter_jit
def _steady_batch(system, params, start: dict, targets: dict):
    return jax.vmap(lambda t: _steady_path(system, params, start, t))(targets)


class StaticCurve(eqx.Module):
    """Steady (or quasi-static) outputs against coil current.

    ``curve["Q_L"]`` gives an output [SI]; ``current`` is the coil current [A] (the ``current``
    output where the system has one, else the drive divided by its gain), ``drive`` the drive
    channel's values, ``ok`` which points converged (the others hold ``nan``).
    """

    current: jnp.ndarray
    drive: jnp.ndarray
    outputs: dict
    ok: jnp.ndarray
    states: jnp.ndarray | None
    drive_name: str = eqx.field(static=True)
    output_units: tuple = eqx.field(static=True)

    def __getitem__(self, name: str):
        if name in self.outputs:
            return self.outputs[name]
        raise KeyError(f"no output {name!r}; outputs are {sorted(self.outputs)}")

    def unit(self, name: str) -> str:
        """SI unit of output ``name``."""
        return dict(self.output_units)[name]

    def columns(self, names, *, display: dict | None = None) -> dict:
        """CSV columns in bench units, headers with their unit: ``current_mA`` first, then
        each output (``Q_L_L_min``, ``P_L_bar``, ``x_v_mm``); ``display`` overrides units."""
        cols = {units.header("current", "mA"): units.from_si(np.asarray(self.current), "mA")}
        for n in names:
            values, unit = bench_display(n, self[n], self.unit(n), display)
            cols[units.header(n, unit)] = values
        return cols


def bench_display(name: str, values, si: str, override: dict | None = None):
    """``(values in the bench unit, bench unit)`` for an output ``name`` of SI unit ``si``:
    :data:`BENCH_UNITS` (``override`` maps output names to units), else jaxsv's display unit."""
    if override and name in override:
        unit = override[name]
    else:
        unit = BENCH_UNITS.get(si) or display_unit(name, si)
    return to_display(name, values, si, {name: unit})


def _complete_inputs(system, drive, drive_values, others: dict | None, n: int) -> dict:
    others = dict(others or {})
    unknown = [k for k in others if k not in system.input_names or k == drive]
    if unknown:
        raise ValueError(f"unknown or drive input(s) {unknown}; other inputs of {type(system).__name__} are "
                         f"{[k for k in system.input_names if k != drive]}")
    out = {drive: drive_values}
    for name in system.input_names:
        if name == drive:
            continue
        value = others.get(name, system.input_defaults.get(name, 0.0))
        out[name] = jnp.broadcast_to(jnp.asarray(value, dtype=jnp.float64), (n,))
    return out


def _pad_inputs(inputs, n, padded):
    if not inputs:
        return inputs
    out = {}
    for name, v in inputs.items():
        a = jnp.asarray(v, dtype=jnp.float64)
        out[name] = jnp.pad(a, (0, padded - n), mode="edge") if a.ndim == 1 and a.shape[0] == n else a
    return out


def steady_states(system: System, params, currents, *, start=0.0, inputs: dict | None = None,
                  drive_per_ampere=None) -> StaticCurve:
    """Steady states of ``system`` at each coil current of ``currents`` [A] (vmapped).

    Args:
        currents: 1-D array of coil currents [A] (converted to the drive channel's unit by
            ``drive_per_ampere``; computed from the system for a voltage drive).
        start: current [A] where each continuation path starts (Newton from rest converges
            there); for blocked ports choose the null, where ``|P_L|`` is small.
        inputs: values of the other input channels (e.g. ``load_pressure`` [Pa]), scalars or
            arrays of the grid's length; missing ones take the system's defaults.
    """
    require_x64()
    system.check_params(params)
    drive = drive_channel(system)
    i = jnp.atleast_1d(jnp.asarray(currents, dtype=jnp.float64))
    if i.ndim != 1:
        raise ValueError(f"currents must be a 1-D array, got shape {i.shape}")
    k = jnp.asarray(1.0 if drive_per_ampere is None and system.input_units[drive] == "A" else
                    (drive_per_ampere if drive_per_ampere is not None else _drive_per_ampere(system, params, drive)),
                    dtype=jnp.float64)
    n = i.shape[0]
    padded = -(-n // _CHUNK) * _CHUNK  # grids are padded to a multiple of _CHUNK: one compiled solver serves them all
    targets = _complete_inputs(system, drive, jnp.pad(i * k, (0, padded - n), mode="edge"), _pad_inputs(inputs, n, padded),
                               padded)
    start_u = {n_: jnp.asarray(system.input_defaults.get(n_, 0.0), dtype=jnp.float64) for n_ in system.input_names}
    start_u[drive] = jnp.asarray(start, dtype=jnp.float64) * k
    x, out, ok = _steady_batch(system, params, start_u, targets)
    x, ok, targets = x[:n], ok[:n], {c: v[:n] for c, v in targets.items()}
    out = {name: jnp.where(ok, v[:n], jnp.nan) for name, v in out.items()}
    current = out["current"] if "current" in out else i
    return StaticCurve(jnp.where(ok, current, i), targets[drive], out, ok, x, drive, tuple(system.output_units.items()))


def _require(system, names, what):
    missing = [n for n in names if n not in system.output_units]
    if missing:
        raise ValueError(f"{what} needs output(s) {missing}, which {type(system).__name__} lacks")


def flow_curve(system: System, params, currents, *, load_pressure=0.0, start=0.0, drive_per_ampere=None) -> StaticCurve:
    """No-load flow curve (ARP 490 "flow curve": control flow vs input current at zero load
    pressure drop): steady ``Q_L`` [m^3/s] (and every other output) at each current [A].

    ``system`` is the valve on :class:`jaxsv.PressureLoad` (``bench_systems(valve)[0]``);
    ``load_pressure`` [Pa] other than 0 gives one member of the flow-load family.
    """
    _require(system, ["Q_L"], "the flow curve")
    extra = {"load_pressure": load_pressure} if "load_pressure" in system.input_names else None
    return steady_states(system, params, currents, start=start, inputs=extra, drive_per_ampere=drive_per_ampere)


def pressure_curve(system: System, params, currents, *, start=0.0, drive_per_ampere=None) -> StaticCurve:
    """Blocked-load pressure curve (seed 002 sec. 4.1 "pressure characteristic"; ARP 490: load
    pressure drop vs current with the control ports blocked): steady ``P_L`` [Pa] at each
    current [A] on :class:`jaxsv.BlockedPorts` (``bench_systems(valve)[1]``). The same solves
    carry the internal leakage (see :func:`leakage_curve`).

    ``start`` [A] must lie near the blocked-port null (``|P_L| << P_s``): pass the null bias
    for a biased valve (e.g. a clogged nozzle).
    """
    _require(system, ["P_L"], "the pressure curve")
    return steady_states(system, params, currents, start=start, drive_per_ampere=drive_per_ampere)


def leakage_curve(system: System, params, currents, *, start=0.0, drive_per_ampere=None) -> StaticCurve:
    """Internal-leakage curve (seed 002 sec. 4.1; ARP 490 "internal leakage": total flow from
    pressure to return with zero control flow, i.e. blocked ports, against current): outputs
    ``Q_supply`` (total) and, where the valve splits it, ``Q_pilot`` (pilot stage) and
    ``Q_spool_supply`` (power stage) [m^3/s] on :class:`jaxsv.BlockedPorts`. The same steady
    states as :func:`pressure_curve`."""
    _require(system, ["Q_supply"], "the leakage curve")
    return steady_states(system, params, currents, start=start, drive_per_ampere=drive_per_ampere)


class FlowPressureFamily(NamedTuple):
    """Steady load flow ``Q_L[j, k]`` [m^3/s] at current ``currents[j]`` [A] and load pressure
    ``load_pressures[k]`` [Pa] (Merritt's pressure-flow curves of a servovalve)."""

    currents: jnp.ndarray
    load_pressures: jnp.ndarray
    Q_L: jnp.ndarray
    ok: jnp.ndarray

    def columns(self) -> dict:
        """Long-format CSV columns: ``current_mA``, ``P_L_bar``, ``Q_L_L_min``."""
        i, p = np.meshgrid(np.asarray(self.currents), np.asarray(self.load_pressures), indexing="ij")
        return {
            units.header("current", "mA"): units.from_si(i.ravel(), "mA"),
            units.header("P_L", "bar"): units.from_si(p.ravel(), "bar"),
            units.header("Q_L", "L/min"): units.from_si(np.asarray(self.Q_L).ravel(), "L/min"),
        }


def flow_pressure_family(system: System, params, currents, load_pressures, *, start=0.0,
                         drive_per_ampere=None) -> FlowPressureFamily:
    """Flow versus load pressure for several currents: ``Q_L`` over the grid ``currents`` [A]
    x ``load_pressures`` [Pa] on :class:`jaxsv.PressureLoad` (one vmapped solve per load
    pressure, so every call shares the compiled flow-curve solver of the same grid size)."""
    _require(system, ["Q_L"], "the flow-load family")
    if "load_pressure" not in system.input_names:
        raise ValueError(f"{type(system).__name__} has no load_pressure input: use OpenLoop(valve, PressureLoad())")
    pl = np.atleast_1d(np.asarray(load_pressures, dtype=float))
    cols, oks = [], []
    for p_l in pl:
        c = flow_curve(system, params, currents, load_pressure=float(p_l), start=start, drive_per_ampere=drive_per_ampere)
        cols.append(c["Q_L"])
        oks.append(c.ok)
    return FlowPressureFamily(jnp.asarray(currents, dtype=jnp.float64), jnp.asarray(pl), jnp.stack(cols, axis=1),
                              jnp.stack(oks, axis=1))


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
    A, B, C = ss.scaled
    v = jnp.linalg.solve(A, B)
    w = jnp.linalg.solve(A, v)
    h0 = ss.D[:, 0] - (C @ v)[:, 0]
    h1 = -(C @ w)[:, 0]
    tau = jnp.where(h0 != 0, -h1 / jnp.where(h0 != 0, h0, 1.0), 0.0)
    names = ss.output_names
    if output not in names:
        raise ValueError(f"lag compensation needs output {output!r} among {list(names)}")
    return tau[names.index(output)] - (tau[names.index("current")] if "current" in names else 0.0)


def _branch_curve(mask, cur, outs, ok, drive, units_):
    idx = np.flatnonzero(np.asarray(mask))
    return StaticCurve(cur[idx], cur[idx], {k: v[idx] for k, v in outs.items()}, jnp.broadcast_to(ok, idx.shape), None,
                       drive, units_)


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
# figures


def _interp_zero(x, y):
    """First ``x`` where ``y`` crosses zero (linear interpolation); nan if it does not."""
    y = jnp.where(jnp.isfinite(y), y, jnp.nan)
    s = jnp.sign(y)
    cross = (s[:-1] * s[1:] <= 0) & jnp.isfinite(y[:-1]) & jnp.isfinite(y[1:]) & (y[:-1] != y[1:])
    j = jnp.argmax(cross)
    x0, x1, y0, y1 = x[j], x[j + 1], y[j], y[j + 1]
    xz = x0 - y0 * (x1 - x0) / jnp.where(y1 != y0, y1 - y0, 1.0)
    return jnp.where(jnp.any(cross), xz, jnp.nan)


def _interp_at(x, y, x0):
    """``y`` at ``x0`` by linear interpolation on increasing ``x`` (nan outside)."""
    inside = (x0 >= jnp.min(x)) & (x0 <= jnp.max(x))
    return jnp.where(inside, jnp.interp(x0, x, y), jnp.nan)


def _gain_through(i, y, i0, y0, mask):
    """Least-squares slope of ``y - y0 = K (i - i0)`` over ``mask`` (a line through the null)."""
    d = jnp.where(mask, i - i0, 0.0)
    e = jnp.where(mask, y - y0, 0.0)
    den = jnp.sum(d * d)
    return jnp.where(den > 0, jnp.sum(d * e) / jnp.where(den > 0, den, 1.0), jnp.nan)


class FlowFigures(NamedTuple):
    """Figures of a no-load flow curve (SI; fractions for %). See :func:`flow_figures`."""

    null_bias: Any  # A
    rated_flow: Any  # m^3/s at +rated current
    rated_flow_negative: Any  # m^3/s at -rated current
    flow_gain: Any  # m^3/(s A), nominal
    flow_gain_positive: Any  # m^3/(s A)
    flow_gain_negative: Any  # m^3/(s A)
    symmetry: Any  # 1
    linearity: Any  # 1
    static_gain: Any  # m/A, spool position per current (nan without an x_v output)


def flow_figures(curve: StaticCurve, i_rated) -> FlowFigures:
    """Figures of a no-load flow curve, as SAE ARP 490 defines them (pure; jit-able):

    * **null bias**: the input current required to bring the valve to null (zero control
      flow), excluding hysteresis: the zero crossing of the flow curve [A];
    * **rated flow**: the control flow at rated current, no load [m^3/s] (``rated_flow_negative``
      at minus rated current);
    * **nominal flow gain**: the slope of the *normal flow gain line*, the straight line
      through the null that fits the flow curve with least (squared) deviation over the rated
      current range ``|i| <= i_rated`` [m^3/(s A)];
    * **polarity gains**: the same fit over each side of the null within the rated range;
    * **symmetry**: the difference of the two polarity gains relative to the larger,
      ``(K+ - K-) / max(|K+|, |K-|)`` (signed; ARP 490 quotes its magnitude in %);
    * **linearity**: the largest deviation of the flow curve from the nominal flow gain line,
      measured in current, ``max |i - (i_null + Q / K)|`` over the rated range, relative to
      rated current;
    * **static gain**: the same least-squares line for the spool position ``x_v`` [m/A].

    Args:
        curve: a steady flow curve or a quasi-static branch (outputs ``Q_L`` and, for the
            static gain, ``x_v``).
        i_rated: rated current [A].
    """
    order = jnp.argsort(curve.current)  # a down branch runs backwards
    i, q = curve.current[order], curve["Q_L"][order]
    ir = jnp.asarray(i_rated, dtype=jnp.float64)
    i0 = _interp_zero(i, q)
    rated = (jnp.abs(i) <= ir * (1.0 + 1e-9)) & jnp.isfinite(q)
    K = _gain_through(i, q, i0, 0.0, rated)
    Kp = _gain_through(i, q, i0, 0.0, rated & (i > i0))
    Kn = _gain_through(i, q, i0, 0.0, rated & (i < i0))
    sym = (Kp - Kn) / jnp.maximum(jnp.abs(Kp), jnp.abs(Kn))
    dev = jnp.where(rated, jnp.abs(i - (i0 + q / K)), 0.0)
    lin = jnp.max(dev) / ir
    if "x_v" in curve.outputs:
        xv = curve["x_v"][order]
        G = _gain_through(i, xv, i0, _interp_at(i, xv, i0), rated & jnp.isfinite(xv))
    else:
        G = jnp.asarray(jnp.nan)
    return FlowFigures(i0, _interp_at(i, q, ir), _interp_at(i, q, -ir), K, Kp, Kn, sym, lin, G)


def null_bias(system: System, params, *, i_rated=None, points=41, drive_per_ampere=None):
    """Null bias [A] (ARP 490: the current that brings the valve to zero control flow, no
    load): zero crossing of the no-load flow curve over ``+-i_rated``, refined on a second grid
    of the same size spanning two grid steps around the first estimate."""
    ir = float(rated_current(params, i_rated))
    grid = jnp.linspace(-ir, ir, points)
    c = flow_curve(system, params, grid, drive_per_ampere=drive_per_ampere)
    i0 = float(_interp_zero(c.current, c["Q_L"]))
    if not np.isfinite(i0):
        raise OperatingPointError(
            f"the no-load flow does not cross zero within +-{ir * 1e3:g} mA (rated current): no null "
            f"(spool on its stop, or failed steady states at {_failed(c)})"
        )
    h = 2.0 * ir * 2.0 / (points - 1)
    fine = flow_curve(system, params, i0 + jnp.linspace(-h, h, points), start=i0, drive_per_ampere=drive_per_ampere)
    i1 = _interp_zero(fine.current, fine["Q_L"])
    return jnp.where(jnp.isfinite(i1), i1, i0)


def _failed(curve) -> str:
    bad = np.flatnonzero(~np.asarray(curve.ok))
    if bad.size == 0:
        return "none"
    cur = units.from_si(np.asarray(curve.drive)[bad], "mA") if curve.drive_name == "current" else np.asarray(curve.drive)[bad]
    return ", ".join(f"{v:.4g}" for v in cur[:8]) + (" ..." if bad.size > 8 else "") + (
        " mA" if curve.drive_name == "current" else f" ({curve.drive_name})")


class PressureGain(NamedTuple):
    """Blocked-port pressure gain (see :func:`pressure_gain`)."""

    gain: Any  # Pa/A, average slope between -fraction and +fraction of (Ps - Pr)
    null_slope: Any  # Pa/A, local slope dP_L/di at the null current
    current_low: Any  # A, where P_L = -fraction (Ps - Pr)
    current_high: Any  # A, where P_L = +fraction (Ps - Pr)
    null_current: Any  # A, where P_L = 0 with blocked ports
    curve: StaticCurve  # the pressure curve the gain was read from


def pressure_gain(system: System, params, *, start=0.0, i_rated=None, fraction=0.4, points=41,
                  drive_per_ampere=None) -> PressureGain:
    """Pressure gain (ARP 490: the rate of change of load pressure drop with input current at
    zero control flow, i.e. blocked ports, specified as the average slope of the pressure
    curve between ``-fraction`` and ``+fraction`` (40 %) of the maximum load pressure drop
    ``Ps - Pr``).

    Two passes on blocked ports (``system`` = ``bench_systems(valve)[1]``), continued from
    ``start`` (the null bias): a tiny grid of +-1e-5 rated current around ``start`` gives the
    local slope at the null; a second grid spanning four times ``fraction (Ps - Pr) / slope``
    (at most rated current) brackets the +-40 % points, found by interpolation; the gain is the
    secant ``2 fraction (Ps - Pr) / (i_high - i_low)``.
    """
    ir = float(rated_current(params, i_rated))
    supply = family.get_family(params).power_supply(params)
    dP = float(supply.Ps - supply.Pr)
    target = fraction * dP
    start = float(start)
    h = 1e-5 * ir  # x_v ~ nm: well inside the edge rounding, where P_L(i) is still linear
    near = pressure_curve(system, params, start + jnp.linspace(-h, h, points), start=start, drive_per_ampere=drive_per_ampere)
    if not bool(jnp.all(near.ok)):
        raise OperatingPointError(f"no blocked-port steady state near the null at {_failed(near)}")
    i, p = near.current, near["P_L"]
    slope = float(_gain_through(i, p, jnp.mean(i), jnp.mean(p), jnp.ones_like(i, dtype=bool)))
    span = min(4.0 * target / abs(slope), ir) if slope != 0 and np.isfinite(slope) else ir
    for _ in range(3):
        curve = pressure_curve(system, params, start + jnp.linspace(-span, span, points), start=start,
                               drive_per_ampere=drive_per_ampere)
        i, p = curve.current, curve["P_L"]
        lo, hi = _interp_zero(i, p + target), _interp_zero(i, p - target)
        if np.isfinite(float(lo)) and np.isfinite(float(hi)) or span >= ir:
            break
        span = min(4.0 * span, ir)
    gain = 2.0 * target / (hi - lo)
    i_null = _interp_zero(i, p)
    return PressureGain(gain, jnp.asarray(slope), lo, hi, i_null, curve)


class Leakage(NamedTuple):
    """Internal leakage at one current with blocked ports [m^3/s] (see :func:`leakage`)."""

    total: Any  # Q_supply: pilot + power stage ("null leakage" at the null)
    pilot: Any  # Q_pilot ("pilot leakage", ARP 490 "tare flow" of the first stage)
    spool: Any  # Q_spool_supply (power-stage leakage)
    current: Any  # A


def leakage(system: System, params, *, current=0.0, drive_per_ampere=None) -> Leakage:
    """Internal leakage (ARP 490: total internal flow from pressure to return with zero control
    flow, usually measured at null, where a critical-centre spool leaks most: the *null
    leakage*) at ``current`` [A] on blocked ports, split into pilot stage and power stage
    (seed 002 sec. 4.1 reports both; ``nan`` where the valve does not split it)."""
    c = leakage_curve(system, params, jnp.full((1,), float(current)), start=float(current), drive_per_ampere=drive_per_ampere)
    part = {n: c[n][0] if n in c.outputs else jnp.full_like(c["Q_supply"][0], jnp.nan) for n in ("Q_pilot", "Q_spool_supply")}
    return Leakage(c["Q_supply"][0], part["Q_pilot"], part["Q_spool_supply"], c.current[0])


def _first_crossing(levels, value, cur):
    """Abscissa ``cur`` where the running maximum of ``value`` first reaches each level
    (linear interpolation; ``value`` in time order)."""
    env = jax.lax.cummax(value)
    j = jnp.clip(jnp.searchsorted(env, levels, side="left"), 1, value.shape[0] - 1)
    v0, v1 = env[j - 1], env[j]
    frac = jnp.clip((levels - v0) / jnp.where(v1 > v0, v1 - v0, 1.0), 0.0, 1.0)
    return cur[j - 1] + frac * (cur[j] - cur[j - 1])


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

    def increment(mask, sign):
        ys = jnp.where(mask, sign * y, -jnp.inf)
        env = jax.lax.cummax(ys)
        moved = mask & (env - sign * y >= detection)
        j = jnp.argmax(moved)
        j0 = jnp.argmax(mask)
        return jnp.where(jnp.any(moved), jnp.abs(cur_c[j] - cur_c[j0]), jnp.nan)

    inc_top = increment(top, 1.0)
    inc_bottom = increment(bottom, -1.0)
    if amplitude is None and not (np.isfinite(float(inc_top)) and np.isfinite(float(inc_bottom))) and a < ir:
        # the output did not move within 25 % of rated current: a large threshold; try rated current
        return threshold(system, params, center=center, amplitude=ir, rate=r, detection=detection, output=output,
                         samples=samples, compensate_lag=compensate_lag, settings=settings, i_rated=ir,
                         drive_per_ampere=drive_per_ampere)
    return Threshold(jnp.maximum(inc_top, inc_bottom) / ir, inc_top, inc_bottom)


# --------------------------------------------------------------------------------------------
# everything for one valve


class StaticFigures(NamedTuple):
    """The static figures of a valve, SI (fractions for %). :meth:`bench` converts."""

    rated_current: Any  # A
    static_gain: Any  # m/A
    rated_flow: Any  # m^3/s (at the parameter set's supply pressure)
    flow_gain: Any  # m^3/(s A)
    flow_gain_positive: Any
    flow_gain_negative: Any
    symmetry: Any  # 1
    linearity: Any  # 1
    null_bias: Any  # A
    pressure_gain: Any  # Pa/A (+-40 % secant)
    pressure_gain_null: Any  # Pa/A (local slope at null)
    pilot_leakage: Any  # m^3/s
    spool_leakage: Any  # m^3/s
    null_leakage: Any  # m^3/s (pilot + spool at null)
    hysteresis: Any  # 1
    threshold: Any  # 1

    def bench(self) -> dict:
        """The figures in bench units: mA, mm/mA, L/min, L/min/mA, bar/mA, %."""
        f = lambda v, unit: float(units.from_si(float(v), unit))
        return {
            "rated_current_mA": f(self.rated_current, "mA"),
            "static_gain_mm_per_mA": f(self.static_gain, "mm/mA"),
            "rated_flow_L_min": f(self.rated_flow, "L/min"),
            "no_load_flow_gain_L_min_per_mA": f(self.flow_gain, "L/min/mA"),
            "flow_gain_positive_L_min_per_mA": f(self.flow_gain_positive, "L/min/mA"),
            "flow_gain_negative_L_min_per_mA": f(self.flow_gain_negative, "L/min/mA"),
            "pressure_gain_bar_per_mA": f(self.pressure_gain, "bar/mA"),
            "pressure_gain_null_bar_per_mA": f(self.pressure_gain_null, "bar/mA"),
            "pilot_leakage_L_min": f(self.pilot_leakage, "L/min"),
            "spool_leakage_L_min": f(self.spool_leakage, "L/min"),
            "null_leakage_L_min": f(self.null_leakage, "L/min"),
            "null_bias_mA": f(self.null_bias, "mA"),
            "hysteresis_pct": 100.0 * float(self.hysteresis),
            "threshold_pct": 100.0 * float(self.threshold),
            "linearity_pct": 100.0 * float(self.linearity),
            "symmetry_pct": 100.0 * float(self.symmetry),
        }


class StaticCharacteristics(NamedTuple):
    """The curves of :func:`static_characteristics` and the figures read from them."""

    figures: StaticFigures
    flow: StaticCurve
    pressure: PressureGain
    leakage: Leakage
    sweep: QuasiStaticSweep
    threshold: Threshold


def static_characteristics(valve, params, *, i_rated=None, points=41, sweep_period=2.0, samples=2001,
                           detection=None, settings=None) -> StaticCharacteristics:
    """Every static figure of ``valve`` (a valve part, e.g. ``TwoStageValve(drive="current")``;
    ``None``: the bench systems of the parameter set's family, :meth:`jaxsv.family.Family.bench_systems`)
    with parameter set ``params`` at its supply pressure and temperature:

    1. the steady no-load flow curve over ``+-i_rated`` (``points`` currents), the null bias
       refined on a second grid, and the flow figures (:func:`flow_figures`);
    2. the blocked-port pressure gain around the null (:func:`pressure_gain`) and the leakage
       at the null (:func:`leakage`);
    3. a quasi-static no-load sweep over +-rated current of period ``sweep_period`` [s] for
       the hysteresis (:func:`hysteresis`), and the threshold test (:func:`threshold`).
    """
    no_load, blocked = family.get_family(params).bench_systems() if valve is None else bench_systems(valve)
    ir = rated_current(params, i_rated)
    flow = flow_curve(no_load, params, jnp.linspace(-ir, ir, points))
    if not bool(jnp.all(flow.ok)):
        raise OperatingPointError(f"no steady no-load state at {_failed(flow)}")
    ff = flow_figures(flow, ir)
    i0 = null_bias(no_load, params, i_rated=ir, points=points)
    ff = ff._replace(null_bias=i0)
    pg = pressure_gain(blocked, params, start=float(i0), i_rated=ir, points=points)
    lk = leakage(blocked, params, current=float(i0))
    sw = quasi_static_sweep(no_load, params, amplitude=ir, period=sweep_period, samples=samples, settings=settings)
    hy = hysteresis(sw, ir)
    th = threshold(no_load, params, center=float(i0), rate=4.0 * float(ir) / sweep_period, i_rated=ir, samples=samples,
                   detection=1e-3 * jnp.abs(ff.rated_flow) if detection is None else detection, settings=settings)
    fig = StaticFigures(
        rated_current=ir, static_gain=ff.static_gain, rated_flow=ff.rated_flow, flow_gain=ff.flow_gain,
        flow_gain_positive=ff.flow_gain_positive, flow_gain_negative=ff.flow_gain_negative, symmetry=ff.symmetry,
        linearity=ff.linearity, null_bias=i0, pressure_gain=pg.gain, pressure_gain_null=pg.null_slope,
        pilot_leakage=lk.pilot, spool_leakage=lk.spool, null_leakage=lk.total, hysteresis=hy, threshold=th.threshold,
    )
    return StaticCharacteristics(fig, flow, pg, lk, sw, th)
