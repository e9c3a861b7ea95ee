"""Input signals: pure functions of time with array fields, so they work under ``jit``,
``vmap`` (a batch of amplitudes or frequencies is a stacked signal) and ``grad`` (with respect
to amplitude, frequency, or - for a step with a finite rise time - its start time).

Every signal is in the SI unit of the channel it drives (A for current, V for voltage). Signals
add: ``Step(1e-3) + Sine(1e-4, 50.0)``. Each reports its ``jump_times`` (where it or its slope
is discontinuous) so the solver can stop there instead of rejecting steps across the jump.

:func:`from_spec` parses the command-line form ``"step:amplitude_mA=5,start_ms=1"``.
"""

from __future__ import annotations

import csv
import math
import os
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import units
from .parameters import require_x64

__all__ = [
    "Signal",
    "Constant",
    "Step",
    "Ramp",
    "Sine",
    "Chirp",
    "Sampled",
    "Sum",
    "SignalError",
    "from_spec",
    "SPEC_HELP",
]


class SignalError(ValueError):
    """A malformed signal specification or sampled data set."""


def _arr(x):
    require_x64()
    return jnp.asarray(x, dtype=jnp.float64)


def _f(**kw):
    return eqx.field(converter=_arr, **kw)


def _concrete(*xs) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in xs)


class Signal(eqx.Module):
    """Base class: a signal is called with a time [s] and returns the channel value."""

    def __call__(self, t):
        raise NotImplementedError

    @property
    def jump_times(self) -> tuple:
        """Times [s] where the signal or its slope jumps (concrete values only)."""
        return ()

    def __add__(self, other: Signal) -> Sum:
        return Sum((self, other))


class Constant(Signal):
    """``value`` at all times."""

    value: jnp.ndarray = _f()

    def __call__(self, t):
        return self.value + 0.0 * t


class Step(Signal):
    """``offset`` before ``start``, ``offset + amplitude`` after.

    With ``rise_time > 0`` the step is a raised-cosine ramp of that duration (differentiable
    in ``start``); with ``rise_time = 0`` it is an ideal step.
    """

    amplitude: jnp.ndarray = _f()
    start: jnp.ndarray = _f(default=0.0)
    rise_time: jnp.ndarray = _f(default=0.0)
    offset: jnp.ndarray = _f(default=0.0)

    def __call__(self, t):
        rise = jnp.where(self.rise_time > 0, self.rise_time, 1.0)
        frac = jnp.clip((t - self.start) / rise, 0.0, 1.0)
        smooth = 0.5 * (1.0 - jnp.cos(jnp.pi * frac))
        ideal = jnp.where(t >= self.start, 1.0, 0.0)
        return self.offset + self.amplitude * jnp.where(self.rise_time > 0, smooth, ideal)

    @property
    def jump_times(self):
        if not _concrete(self.start, self.rise_time):
            return ()
        start, rise = np.asarray(self.start), np.asarray(self.rise_time)
        if start.ndim or rise.ndim:
            return ()
        return (float(start),) if rise == 0 else (float(start), float(start + rise))


class Ramp(Signal):
    """``offset`` until ``start``, then rising at ``slope`` [unit/s] until ``stop``, then held."""

    slope: jnp.ndarray = _f()
    start: jnp.ndarray = _f(default=0.0)
    stop: jnp.ndarray = _f(default=math.inf)
    offset: jnp.ndarray = _f(default=0.0)

    def __call__(self, t):
        return self.offset + self.slope * jnp.clip(t - self.start, 0.0, self.stop - self.start)

    @property
    def jump_times(self):
        if not _concrete(self.start, self.stop) or np.ndim(self.start) or np.ndim(self.stop):
            return ()
        return tuple(float(x) for x in (self.start, self.stop) if np.isfinite(x))


class Sine(Signal):
    """``offset + amplitude * sin(2 pi frequency (t - start) + phase)`` from ``start`` on,
    ``offset + amplitude * sin(phase)`` before."""

    amplitude: jnp.ndarray = _f()
    frequency: jnp.ndarray = _f()
    phase: jnp.ndarray = _f(default=0.0)
    offset: jnp.ndarray = _f(default=0.0)
    start: jnp.ndarray = _f(default=0.0)

    def __call__(self, t):
        tau = jnp.maximum(t - self.start, 0.0)
        return self.offset + self.amplitude * jnp.sin(2.0 * jnp.pi * self.frequency * tau + self.phase)

    @property
    def jump_times(self):
        if not _concrete(self.start) or np.ndim(self.start):
            return ()
        return (float(self.start),) if float(self.start) > 0 else ()


class Chirp(Signal):
    """Swept sine from ``f0`` to ``f1`` [Hz] over ``duration`` [s] starting at ``start``,
    linear or logarithmic in frequency; the sweep holds ``f1`` after it ends::

        linear: phase = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 T))
        log:    phase = 2 pi f0 T / ln(f1/f0) ((f1/f0)^(tau/T) - 1)
    """

    amplitude: jnp.ndarray = _f()
    f0: jnp.ndarray = _f()
    f1: jnp.ndarray = _f()
    duration: jnp.ndarray = _f()
    offset: jnp.ndarray = _f(default=0.0)
    start: jnp.ndarray = _f(default=0.0)
    method: Literal["linear", "log"] = eqx.field(static=True, default="linear")

    def __check_init__(self):
        if self.method not in ("linear", "log"):
            raise SignalError(f"Chirp method must be 'linear' or 'log', got {self.method!r}")
        if _concrete(self.f0, self.f1, self.duration):
            if np.any(np.asarray(self.duration) <= 0):
                raise SignalError("Chirp duration must be > 0 s")
            if self.method == "log" and (np.any(np.asarray(self.f0) <= 0) or np.any(np.asarray(self.f1) <= 0)):
                raise SignalError("a logarithmic Chirp needs f0 > 0 and f1 > 0")

    def _phase(self, tau):
        T = self.duration
        if self.method == "linear":
            return 2.0 * jnp.pi * (self.f0 * tau + (self.f1 - self.f0) * tau**2 / (2.0 * T))
        k = self.f1 / self.f0
        lnk = jnp.log(k)
        safe = jnp.where(jnp.abs(lnk) > 1e-12, lnk, 1.0)
        swept = jnp.where(jnp.abs(lnk) > 1e-12, self.f0 * T / safe * (k ** (tau / T) - 1.0), self.f0 * tau)
        return 2.0 * jnp.pi * swept

    def __call__(self, t):
        tau = jnp.maximum(t - self.start, 0.0)
        inside = jnp.minimum(tau, self.duration)
        phase = self._phase(inside) + 2.0 * jnp.pi * self.f1 * (tau - inside)
        return self.offset + self.amplitude * jnp.sin(phase)

    @property
    def jump_times(self):
        if not _concrete(self.start) or np.ndim(self.start):
            return ()
        return (float(self.start),) if float(self.start) > 0 else ()

    def frequency(self, t):
        """Instantaneous frequency [Hz] at time ``t``."""
        tau = jnp.clip(t - self.start, 0.0, self.duration)
        if self.method == "linear":
            return self.f0 + (self.f1 - self.f0) * tau / self.duration
        return self.f0 * (self.f1 / self.f0) ** (tau / self.duration)


class Sampled(Signal):
    """A sampled signal, linearly interpolated between samples and held beyond the ends."""

    times: jnp.ndarray = _f()
    values: jnp.ndarray = _f()

    def __check_init__(self):
        if not _concrete(self.times, self.values):
            return
        t, v = np.asarray(self.times), np.asarray(self.values)
        if t.ndim != 1 or v.shape != t.shape:
            raise SignalError(f"Sampled needs 1-D times and values of one length, got shapes {t.shape} and {v.shape}")
        if t.size < 2:
            raise SignalError("Sampled needs at least 2 samples")
        bad = np.flatnonzero(~np.isfinite(t) | ~np.isfinite(v))
        if bad.size:
            raise SignalError(f"Sampled: non-finite time or value at sample {bad[0]}")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            i = back[0]
            raise SignalError(f"Sampled: times must increase strictly; sample {i + 1} (t = {t[i + 1]!r} s) follows t = {t[i]!r} s")

    def __call__(self, t):
        return jnp.interp(t, self.times, self.values)

    @classmethod
    def from_csv(cls, path, column: str, time_column: str = "time_s", unit: str | None = None) -> Sampled:
        """Read one column of a CSV file with a header row.

        Units come from the header (``current_mA``, ``time_ms``: see :mod:`jaxsv.units`) unless
        ``unit`` is given; values are converted to SI. Errors name the file, row and column.
        """
        path = os.fspath(path)
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as e:
            raise SignalError(f"{path}: cannot read ({e.strerror})") from None
        if not rows:
            raise SignalError(f"{path}: the file is empty")
        header = [h.strip() for h in rows[0]]
        for name in (time_column, column):
            if name not in header:
                raise SignalError(f"{path}: no column {name!r}; columns are {header}")
        it, iv = header.index(time_column), header.index(column)
        t_unit = units.split_header(time_column)[1]
        v_unit = unit if unit is not None else units.split_header(column)[1]
        if units.si_unit(t_unit) != "s":
            raise SignalError(f"{path}: time column {time_column!r} has unit {t_unit!r}, not a time")
        tt, vv = [], []
        for r, row in enumerate(rows[1:], start=2):
            if not any(cell.strip() for cell in row):
                continue
            for ci, store in ((it, tt), (iv, vv)):
                try:
                    x = float(row[ci])
                except (IndexError, ValueError):
                    cell = row[ci] if ci < len(row) else ""
                    raise SignalError(f"{path}: row {r}, column {header[ci]!r}: {cell!r} is not a number") from None
                if not math.isfinite(x):
                    raise SignalError(f"{path}: row {r}, column {header[ci]!r}: value {x} is not finite")
                store.append(x)
        t = units.to_si(np.array(tt), t_unit)
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            raise SignalError(f"{path}: row {back[0] + 3}, column {time_column!r}: time does not increase")
        return cls(t, units.to_si(np.array(vv), v_unit))


class Sum(Signal):
    """The sum of several signals."""

    terms: tuple

    def __call__(self, t):
        return sum(s(t) for s in self.terms)

    @property
    def jump_times(self):
        return tuple(sorted({j for s in self.terms for j in s.jump_times}))

    def __add__(self, other: Signal) -> Sum:
        return Sum((*self.terms, other))


# --- command-line form ---------------------------------------------------------------------

_KINDS = {
    "constant": (Constant, {"value": "channel"}),
    "step": (Step, {"amplitude": "channel", "start": "s", "rise_time": "s", "offset": "channel"}),
    "ramp": (Ramp, {"slope": "channel/s", "start": "s", "stop": "s", "offset": "channel"}),
    "sine": (Sine, {"amplitude": "channel", "frequency": "Hz", "phase": "rad", "offset": "channel", "start": "s"}),
    "chirp": (Chirp, {"amplitude": "channel", "f0": "Hz", "f1": "Hz", "duration": "s", "offset": "channel", "start": "s"}),
    "logchirp": (Chirp, {"amplitude": "channel", "f0": "Hz", "f1": "Hz", "duration": "s", "offset": "channel", "start": "s"}),
}

SPEC_HELP = """\
KIND:key_UNIT=value,... with the unit after the last underscore of each key. Kinds and keys:
  constant: value                 step: amplitude, start, rise_time, offset
  ramp: slope (per s), start, stop, offset
  sine: amplitude, frequency, phase, offset, start
  chirp / logchirp: amplitude, f0, f1, duration, offset, start (linear / log sweep)
  csv: path, column, time (column names; units from their headers)
Examples: step:amplitude_mA=5,start_ms=1   sine:amplitude_V=0.1,frequency_Hz=50
          logchirp:amplitude_mA=1,f0_Hz=1,f1_Hz=500,duration_s=2   csv:path=in.csv,column=current_mA"""


def from_spec(spec: str, channel_unit: str) -> Signal:
    """Build a signal from its command-line form (see :data:`SPEC_HELP`).

    Args:
        spec: e.g. ``"step:amplitude_mA=5,start_ms=1"``.
        channel_unit: SI unit of the channel the signal drives (``"A"``, ``"V"``); amplitudes
            must be given in a unit of the same quantity.
    """
    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    pairs = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise SignalError(f"input {spec!r}: {item!r} is not key=value")
        pairs[key.strip()] = value.strip()
    if kind == "csv":
        unknown = set(pairs) - {"path", "column", "time"}
        if unknown or "path" not in pairs or "column" not in pairs:
            raise SignalError(f"input {spec!r}: csv needs path= and column= (and optionally time=), got {sorted(pairs)}")
        return Sampled.from_csv(pairs["path"], pairs["column"], pairs.get("time", "time_s"))
    if kind not in _KINDS:
        raise SignalError(f"input {spec!r}: unknown kind {kind!r}; kinds are {sorted(_KINDS) + ['csv']}")
    cls, fields = _KINDS[kind]
    kwargs = {}
    for key, value in pairs.items():
        name, unit = _split_key(key, fields)
        if name is None:
            raise SignalError(f"input {spec!r}: unknown key {key!r} for {kind}; keys are {sorted(fields)} (each with a unit suffix, e.g. amplitude_mA)")
        expected = fields[name].replace("channel", channel_unit)
        try:
            number = float(value)
        except ValueError:
            raise SignalError(f"input {spec!r}: {key}={value!r} is not a number") from None
        try:
            kwargs[name] = units.to_si(number, unit, expect=expected)
        except units.UnitError as e:
            raise SignalError(f"input {spec!r}: {key}: {e}") from None
    required = {"constant": ["value"], "step": ["amplitude"], "ramp": ["slope"], "sine": ["amplitude", "frequency"]}.get(
        kind, ["amplitude", "f0", "f1", "duration"]
    )
    missing = [r for r in required if r not in kwargs]
    if missing:
        raise SignalError(f"input {spec!r}: missing {', '.join(missing)}")
    if cls is Chirp:
        kwargs["method"] = "log" if kind == "logchirp" else "linear"
    return cls(**kwargs)


def _split_key(key: str, fields: dict):
    """``"start_ms" -> ("start", "ms")``; ``"slope_mA_per_s" -> ("slope", "mA/s")``."""
    for name in sorted(fields, key=len, reverse=True):
        if key == name:
            raise SignalError(f"key {key!r} needs a unit suffix, e.g. {key}_{_EXAMPLE_UNIT[fields[name]]}")
        if key.startswith(name + "_"):
            return name, key[len(name) + 1 :].replace("_per_", "/").replace("_", "/")
    return None, None


_EXAMPLE_UNIT = {"channel": "mA", "channel/s": "mA_per_s", "s": "ms", "Hz": "Hz", "rad": "deg"}
