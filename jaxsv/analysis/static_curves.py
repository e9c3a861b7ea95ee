"""Static curves of a servovalve: steady states against coil current on the bench set-ups.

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

Each is a *steady state* per current (:func:`flow_curve`, :func:`pressure_curve`,
:func:`leakage_curve`, :func:`flow_pressure_family`, all through :func:`steady_states`), vmapped
over the grid. The steady state solves the residual of :func:`jaxsv.analysis.operating_point`
(``dx/dt / scale / 1e4``, converged below ``1e-6``) by Newton's method, but continued along a
path from a start current in small geometric steps: plain Newton from rest cycles on the
square-root orifice law at blocked ports (a port pressure saturating at supply or return
pressure), which the continuation avoids. The quasi-static (simulated) sweeps are in
:mod:`jaxsv.analysis.quasi_static`, the figures read from the curves in
:mod:`jaxsv.analysis.static_figures`.

Everything works for any :class:`jaxsv.system.System` with one drive channel (coil current
``current`` [A], or a voltage with a ``current`` output) and the outputs ``Q_L``, ``P_L``,
``Q_supply``, ``Q_pilot``, ``Q_spool_supply``, ``x_v`` that :class:`jaxsv.OpenLoop` offers.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import family, units
from ..io import display_unit, to_display
from ..parameters import require_x64
from ..program_cache import persistent_jit
from ..system import System
from .linear import linearize
from .operating_point import _RATE_SCALE, OperatingPoint, newton_iterate

__all__ = [
    "BENCH_UNITS",
    "StaticCurve",
    "FlowPressureFamily",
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


@persistent_jit  # a second process loads it instead of tracing it (jaxsv.program_cache)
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


def _failed(curve) -> str:
    """The drive values where ``curve`` has no steady state, as text for an error message."""
    bad = np.flatnonzero(~np.asarray(curve.ok))
    if bad.size == 0:
        return "none"
    cur = units.from_si(np.asarray(curve.drive)[bad], "mA") if curve.drive_name == "current" else np.asarray(curve.drive)[bad]
    return ", ".join(f"{v:.4g}" for v in cur[:8]) + (" ..." if bad.size > 8 else "") + (
        " mA" if curve.drive_name == "current" else f" ({curve.drive_name})")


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
