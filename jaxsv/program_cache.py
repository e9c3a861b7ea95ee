"""Traced programs kept on disk (``jax.export``), so that a second process skips tracing.

JAX's persistent compilation cache (:mod:`jaxsv.compile_cache`) saves XLA's compilation, but a
new process still traces every program in Python and lowers it to StableHLO before it can look
the executable up: for a fit of the built-in example that is 4-5 s of a 10 s second process. A
function decorated with :func:`persistent_jit` is, where the store is on, exported once (traced
and lowered by :func:`jax.export.export`), written to the store, and in a later process read
back and called: no tracing, and its compilation found in the compilation cache.

The store is on where :func:`jaxsv.compile_cache.enable` switched the compilation cache on (the
command line, the test run) and the ``flatbuffers`` package that JAX's serialisation needs is
installed; it is the folder ``programs`` inside the compilation cache's folder.

What a stored program depends on is in its key, so a stale one is never read:

* the function (module and name) and the source of every module of ``jaxsv`` and
  ``identification`` (a changed line anywhere is a new key), of every module the arguments'
  classes and functions come from, and of every module loaded from outside the installed
  packages and the standard library (a user's own systems and what they call; code without a
  source file, such as a notebook's, is never stored);
* every argument that is not an array (pickled: systems, settings, names, Python numbers), and
  the shape, dtype and weak type of every array argument (their values are the inputs);
* the versions of JAX, jaxlib, equinox, diffrax, lineax and optimistix, JAX's numeric settings,
  ``XLA_FLAGS``, ``EQX_ON_ERROR``, the backend and its device count.

A call that cannot be stored (an argument that does not pickle, a program JAX cannot export,
a process with several devices) runs as :func:`equinox.filter_jit` would. A call inside a
program being traced (an outer ``jit`` or export, with or without ``grad`` or ``vmap`` inside
it) is traced inline as part of that program (a nested ``jit`` would be differentiated and
batched as a whole program afterwards: the diagnosis' program traced 3 s longer); a call under
an eager ``grad`` or ``vmap`` runs as :func:`equinox.filter_jit` (inline, it would run
operation by operation: a 200-point :func:`jaxsv.simulate_batch` took 9 s instead of 2). The
store only ever saves time, and deleting it is always safe. Its files are Python pickles, read
only from the user's own cache folder.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path

__all__ = ["persistent_jit", "enable", "folder"]

_STATE = {"folder": None}
_OWN = ("jaxsv", "identification")  # packages whose whole source is in every key
_PACKAGES = ("jax", "jaxlib", "equinox", "diffrax", "lineax", "optimistix")
_CONFIG = ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_rank_promotion", "jax_numpy_dtype_promotion",
           "jax_default_prng_impl", "jax_threefry_partitionable")


def enable(directory: Path | None) -> Path | None:
    """Keep exported programs in ``directory`` (``None``: off). Returns the folder, or ``None``
    where it is off or JAX's serialisation is not installed (``flatbuffers``)."""
    if directory is None:
        _STATE["folder"] = None
        return None
    try:
        import flatbuffers  # noqa: F401  (what jax.export's serialisation imports)
    except ImportError:
        _STATE["folder"] = None
        return None
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        _STATE["folder"] = None
        return None
    _STATE["folder"] = directory
    return directory


def folder() -> Path | None:
    """The store's folder, or ``None`` where it is off."""
    return _STATE["folder"]


@functools.cache
def _fingerprint() -> bytes:
    """Everything besides the call's own arguments that a traced program depends on."""
    import importlib.metadata

    import jax

    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for package in (root.parent / name for name in _OWN):
        for path in sorted(package.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    for name in _PACKAGES:
        try:
            h.update(f"{name}={importlib.metadata.version(name)};".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{name}=?;".encode())
    for name in _CONFIG:
        h.update(f"{name}={getattr(jax.config, name, None)!r};".encode())
    for name in ("XLA_FLAGS", "EQX_ON_ERROR"):
        h.update(f"{name}={os.environ.get(name, '')!r};".encode())
    h.update(f"{jax.default_backend()}:{jax.device_count()}".encode())
    return h.digest()


class _Recorder(pickle.Pickler):
    """A pickler that notes the module of every class and function it meets. Without a memo
    (``fast``): equal values give equal bytes, whether or not they are one object (a name
    that is one string in one process and two equal ones in the next)."""

    def __init__(self, file):
        super().__init__(file, protocol=4)
        self.fast = True
        self.modules = set()

    def reducer_override(self, obj):
        self.modules.add(getattr(obj, "__module__", None) if isinstance(obj, type) or callable(obj) else type(obj).__module__)
        return NotImplemented


def _describe(obj) -> tuple[bytes, set]:
    """``obj`` pickled, and the modules of the classes and functions in it."""
    import io

    buffer = io.BytesIO()
    recorder = _Recorder(buffer)
    recorder.dump(obj)
    return buffer.getvalue(), {m for m in recorder.modules if m}


def _code_of(modules) -> bytes:
    """A digest of the source of ``modules`` (those a call's arguments are made of) and of every
    module loaded from outside the installed packages and the standard library (a user's own
    systems, and what they call); raises ``LookupError`` where one of ``modules`` has no source
    file (a class defined in a notebook or in ``python -c``), whose changes no key would see. jaxsv's own
    packages are left to :func:`_fingerprint`: which of their modules a process has loaded
    depends on what it traced, and a key must not."""
    import sys

    files = {}
    for name, module in list(sys.modules.items()):
        if name.partition(".")[0] in _OWN:  # in the fingerprint, whichever of them are loaded
            continue
        path = getattr(module, "__file__", None)
        if name in modules and not path:  # an extension's submodule (jaxlib._jax.pytree) has its package's file
            owner = next((sys.modules[p] for p in _parents(name) if getattr(sys.modules.get(p), "__file__", None)), None)
            if owner is None and name.partition(".")[0] not in sys.builtin_module_names:
                raise LookupError(f"{name} has no source file")
            path = getattr(owner, "__file__", None)
        if path and (name in modules or not _installed(path)):
            files[name] = path
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        try:
            h.update(Path(files[name]).read_bytes())
        except OSError:
            h.update(b"?")
    return h.digest()


@functools.cache
def _installed_roots() -> tuple[str, ...]:
    """The standard library's and the installed packages' folders, resolved."""
    import sysconfig

    return tuple(str(Path(sysconfig.get_paths()[k]).resolve()) for k in ("stdlib", "platstdlib", "purelib", "platlib"))


@functools.cache
def _installed(path: str) -> bool:
    """Whether the module file ``path`` lies in the standard library or the installed packages
    (resolved once per path: a process holds up to some 1,500 modules, and resolving them all
    took 0.13 s of every stored program's key)."""
    return str(Path(path).resolve()).startswith(_installed_roots())


def _parents(name: str):
    """``a.b.c`` -> ``a.b``, ``a``."""
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(len(parts) - 1, 0, -1)]


class _Slot:
    """Where an array of a stored program's output goes (its template holds everything else)."""


def _fill(template, arrays):
    import jax

    arrays = iter(arrays)
    return jax.tree_util.tree_map(lambda x: next(arrays) if isinstance(x, _Slot) else x, template,
                                  is_leaf=lambda x: isinstance(x, _Slot))


def persistent_jit(fun):
    """:func:`equinox.filter_jit`, whose programs are kept on disk where the store is on (see the
    module docstring): the same arguments (arrays by shape and dtype, everything else by value)
    in a later process load the exported program instead of tracing ``fun``."""
    import equinox as eqx
    import jax

    jitted = eqx.filter_jit(fun)
    loaded = {}  # in-memory key -> (jitted call, output template), or None: run as filter_jit

    @functools.wraps(fun)
    def wrapper(*args, **kwargs):
        if any(isinstance(a, jax.core.Tracer) for a in jax.tree_util.tree_leaves((args, kwargs))):
            # inside a program being traced (jit, export): inline, part of that program; under an
            # eager vmap or grad: one compiled program (inline, it would run operation by operation)
            return fun(*args, **kwargs) if _staging() else jitted(*args, **kwargs)
        store = _STATE["folder"]
        if store is None or jax.device_count() != 1:  # several devices: shardings are the caller's, not the store's
            return jitted(*args, **kwargs)
        dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
        arrays, tree = jax.tree_util.tree_flatten(dynamic)
        avals = tuple((tuple(a.shape), str(a.dtype), bool(getattr(a, "weak_type", False))) for a in arrays)
        static_leaves, static_tree = jax.tree_util.tree_flatten(static)
        try:
            key = (store, tree, static_tree, tuple(static_leaves), avals)
            hash(key)
        except TypeError:
            return jitted(*args, **kwargs)
        if key not in loaded:
            loaded[key] = _load_or_export(fun, store, tree, static, avals, arrays)
        if loaded[key] is None:
            return jitted(*args, **kwargs)
        call, template = loaded[key]
        return _fill(template, call(*arrays))

    return wrapper


def _staging() -> bool:
    """Whether the current trace stages a program out (``jit``, ``export``, a loop's body),
    possibly under ``vmap`` or ``grad`` inside it, rather than evaluating eagerly under them.
    Reads JAX's private trace stack; where that fails (another JAX), ``False``: a nested ``jit``,
    which is always right and only slower to trace."""
    try:
        from jax._src import core
        from jax._src.interpreters.partial_eval import DynamicJaxprTrace

        trace = core.trace_ctx.trace
        while trace is not None:
            if isinstance(trace, DynamicJaxprTrace):
                return True
            trace = getattr(trace, "parent_trace", None)
    except Exception:  # noqa: BLE001  (a JAX without these internals)
        pass
    return False


def _load_or_export(fun, store: Path, tree, static, avals, arrays):
    """``(jitted call, output template)`` of ``fun`` at these arguments, read from ``store`` or
    exported and written there; ``None`` where it cannot be stored."""
    import equinox as eqx
    import jax
    from jax import export

    try:
        described, modules = _describe((fun.__module__, fun.__qualname__, tree, static, avals))
        code = _code_of(modules | {fun.__module__})
    except Exception:  # an argument that does not pickle (a lambda, a lock), code without a file: no key
        return None
    path = store / hashlib.sha256(_fingerprint() + code + described).hexdigest()
    if path.exists():
        try:
            blob, template = pickle.loads(path.read_bytes())
            return jax.jit(export.deserialize(blob).call), template
        except Exception:  # unreadable (another version's file, a partial copy): export anew
            pass
    box = {}

    def flat(*leaves):
        a, k = eqx.combine(jax.tree_util.tree_unflatten(tree, leaves), static)
        out = fun(*a, **k)
        box["template"] = jax.tree_util.tree_map(lambda x: _Slot() if eqx.is_array(x) else x, out)
        return [x for x in jax.tree_util.tree_leaves(out) if eqx.is_array(x)]

    try:
        exported = export.export(jax.jit(flat))(*arrays)
        data = pickle.dumps((exported.serialize(), box["template"]), protocol=4)
    except Exception:  # a program JAX cannot export or serialise, or an error of the call's own: filter_jit
        return None    # runs it (and raises that error again, where it was one)
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=store, delete=False, suffix=".tmp") as f:
            f.write(data)
        os.replace(f.name, path)
    except OSError:
        pass  # a read-only store: this process still runs the exported program
    return jax.jit(exported.call), box["template"]
