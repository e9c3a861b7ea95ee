"""Parameters: pytrees of float64 leaves with a unit, a physical range and a description.

A parameter *section* is a small equinox Module (a component's data, often with the component's
physics as methods); a parameter *set* is a Module of sections. Every numeric field is declared
with :func:`parameter`, so its unit, bounds and meaning travel with it as field metadata, and
every leaf is an array, so a new value never triggers a recompile and any leaf can be vmapped
or differentiated.

Parameters are named by their dotted path, ``"spool.Mv"`` or ``"fluid.air_fraction"``:
:func:`names`, :func:`get`, :func:`replace`, :func:`info` and :func:`table` work on any
parameter set, whatever valve family it belongs to. A parameter may be an array (one value per
coil: ``parameter("ohm", ..., shape=(4,))``); its elements are named with an index,
``"coils.R[2]"`` (``"a.b[1,0]"`` for two axes), and every function here takes such names;
:func:`scalar_names` lists them.

jaxsv computes in float64. It does not switch JAX to 64-bit behind your back: construct
parameters only after ``jax.config.update("jax_enable_x64", True)`` (the CLI, the tests and the
experiment scripts do this first); otherwise :func:`require_x64` raises and says so.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "ParameterError",
    "require_x64",
    "parameter",
    "Section",
    "ParamInfo",
    "names",
    "scalar_names",
    "get",
    "replace",
    "info",
    "table",
]


class ParameterError(ValueError):
    """A parameter name that does not exist, or a value outside its physical range."""


def require_x64() -> None:
    """Raise a clear error unless JAX runs in 64-bit mode."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxsv computes in float64, but JAX is in 32-bit mode. Put "
            "`jax.config.update('jax_enable_x64', True)` at the top of your program, before "
            "any JAX array is created (or set the environment variable JAX_ENABLE_X64=1)."
        )


def _as_float(x):
    require_x64()
    return jnp.asarray(x, dtype=jnp.float64)


def parameter(unit: str, bounds: tuple[float, float], doc: str, default: Any = dataclasses.MISSING,
              shape: tuple[int, ...] | None = None):
    """Declare a physical parameter field of a :class:`Section`.

    Args:
        unit: SI unit of the value, as :mod:`jaxsv.units` spells it (``"N/m"``, ``"1"``).
        bounds: closed physical range ``(low, high)`` in that unit; ``math.inf`` allowed.
            Values outside it are rejected when a section is built, and identification uses
            it as the default search box.
        doc: one line saying what the number is.
        default: optional default value.
        shape: the value's shape when it is an array (``(4,)``: one per coil; checked when a
            section is built); ``None`` (default): a scalar.
    """
    lo, hi = bounds
    if not lo <= hi:
        raise ValueError(f"bounds must be ordered, got {bounds}")
    kw = {} if default is dataclasses.MISSING else {"default": default}
    meta = {"unit": unit, "bounds": (lo, hi), "doc": doc, "shape": () if shape is None else tuple(shape)}
    return eqx.field(converter=_as_float, metadata=meta, **kw)


def _is_parameter_field(f: dataclasses.Field) -> bool:
    return "unit" in f.metadata


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


class Section(eqx.Module):
    """Base class of parameter sections: checks every concrete value against its bounds."""

    def __check_init__(self):
        for f in dataclasses.fields(self):
            if not _is_parameter_field(f):
                continue
            value = getattr(self, f.name)
            if not _is_concrete(value):
                continue
            arr = np.asarray(value)
            lo, hi = f.metadata["bounds"]
            unit = f.metadata["unit"]
            if arr.shape != f.metadata["shape"]:
                want = f.metadata["shape"]
                raise ParameterError(f"{type(self).__name__}.{f.name} has shape {arr.shape}, needs "
                                     f"{want if want else 'a scalar'} ({f.metadata['doc']})")
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"{type(self).__name__}.{f.name} = {arr} {unit} is not finite")
            if np.any(arr < lo) or np.any(arr > hi):
                raise ParameterError(
                    f"{type(self).__name__}.{f.name} = {_fmt(arr)} {unit} is outside its physical "
                    f"range [{_fmt(lo)}, {_fmt(hi)}] {unit} ({f.metadata['doc']})"
                )


def _fmt(x) -> str:
    arr = np.asarray(x)
    if arr.ndim == 0:
        v = float(arr)
        return "inf" if math.isinf(v) else f"{v:.6g}"
    return np.array2string(arr, precision=6)


class ParamInfo(NamedTuple):
    """What one parameter is: dotted name, value (SI), unit, bounds and description."""

    name: str
    value: Any
    unit: str
    bounds: tuple[float, float]
    doc: str


def _walk(tree, prefix=""):
    """Yield (dotted name, field) for every parameter field below ``tree``."""
    if not isinstance(tree, eqx.Module):
        return
    for f in dataclasses.fields(tree):
        child = getattr(tree, f.name)
        path = f"{prefix}{f.name}"
        if _is_parameter_field(f):
            yield path, f, tree
        elif isinstance(child, eqx.Module):
            yield from _walk(child, path + ".")


def names(params) -> list[str]:
    """Dotted names of every physical parameter in ``params``, in declaration order (an array
    parameter once, by its whole name)."""
    return [n for n, _, _ in _walk(params)]


def _index_name(name: str, idx: tuple[int, ...]) -> str:
    return f"{name}[{','.join(map(str, idx))}]"


def scalar_names(params) -> list[str]:
    """Names of every scalar parameter value: array parameters element by element
    (``coils.R[0]``, ``coils.R[1]``, ...), in declaration order."""
    out = []
    for n, f, owner in _walk(params):
        shape = np.shape(getattr(owner, f.name))
        out += [n] if shape == () else [_index_name(n, i) for i in np.ndindex(*shape)]
    return out


def _split_index(name: str) -> tuple[str, tuple[int, ...] | None]:
    """``"coils.R[2]"`` -> ``("coils.R", (2,))``; a name without index -> ``(name, None)``."""
    if not name.endswith("]") or "[" not in name:
        return name, None
    base, _, idx = name[:-1].partition("[")
    try:
        return base, tuple(int(k) for k in idx.split(","))
    except ValueError:
        raise ParameterError(f"parameter {name!r}: the index must be integers, e.g. 'coils.R[2]'") from None


def _resolve(params, name: str):
    """``(field, owner, index)`` of parameter ``name`` (``index`` ``None`` for a whole parameter)."""
    base, idx = _split_index(name)
    for n, f, owner in _walk(params):
        if n == base:
            if idx is not None:
                shape = np.shape(getattr(owner, f.name))
                if len(idx) != len(shape) or any(not 0 <= i < k for i, k in zip(idx, shape)):
                    raise ParameterError(f"parameter {name!r}: {base} has shape {shape}, index {idx} is outside it")
            return f, owner, idx
    close = difflib.get_close_matches(base, names(params), n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ParameterError(f"unknown parameter {name!r} for {type(params).__name__}{hint}")


def get(params, name: str):
    """The value of the parameter ``name`` (dotted path, optionally indexed) in SI units."""
    f, owner, idx = _resolve(params, name)
    value = getattr(owner, f.name)
    return value if idx is None else value[idx]


def replace(params, name: str, value):
    """A copy of ``params`` with parameter ``name`` (optionally indexed: one element) set to
    ``value`` (SI units).

    Works on concrete values and on tracers (inside ``jit``/``vmap``/``grad``), so it is the
    building block of faults and of identification. Concrete values are range-checked.
    """
    f, owner, idx = _resolve(params, name)
    value = jnp.asarray(value, dtype=jnp.float64)
    if _is_concrete(value):
        lo, hi = f.metadata["bounds"]
        arr = np.asarray(value)
        if not np.all(np.isfinite(arr)) or np.any(arr < lo) or np.any(arr > hi):
            raise ParameterError(
                f"{name} = {_fmt(arr)} {f.metadata['unit']} is outside its physical range "
                f"[{_fmt(lo)}, {_fmt(hi)}] {f.metadata['unit']} ({f.metadata['doc']})"
            )
    parts = _split_index(name)[0].split(".")

    def where(p):
        for part in parts:
            p = getattr(p, part)
        return p

    if idx is not None:
        value = getattr(owner, f.name).at[idx].set(value)
    return eqx.tree_at(where, params, value)


def info(params, name: str) -> ParamInfo:
    """Unit, bounds, description and current value of parameter ``name``."""
    f, _, _ = _resolve(params, name)
    return ParamInfo(name, get(params, name), f.metadata["unit"], f.metadata["bounds"], f.metadata["doc"])


def table(params) -> list[ParamInfo]:
    """:class:`ParamInfo` for every parameter, in declaration order."""
    return [ParamInfo(n, getattr(owner, f.name), f.metadata["unit"], f.metadata["bounds"], f.metadata["doc"])
            for n, f, owner in _walk(params)]
