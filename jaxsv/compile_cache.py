"""JAX's persistent compilation cache, as the ``jaxsv`` command line uses it.

A jaxsv command spends most of its first run compiling (XLA): the same solve compiled again in
a second process costs the same again. With the persistent cache, compiled executables are
written to disk and a later process with the same jaxsv, JAX and machine loads them instead.

Location: ``$JAXSV_COMPILATION_CACHE`` if set to a folder, else
``$XDG_CACHE_HOME/jaxsv/jax-<jax version>`` (``~/.cache/jaxsv/...`` without ``XDG_CACHE_HOME``).
Opt out with ``JAXSV_COMPILATION_CACHE=off``. The cache only ever saves time: entries are
keyed by the computation, the JAX version and the compile options, so a changed model compiles
anew; deleting the folder is always safe.

Every executable is held, the time-domain solves included: JAX does not persist an executable
with a host callback, so jaxsv traces its solves without diffrax's host-callback checks of the
save times and makes those checks itself (``jaxsv._solve``). The largest programs are also
kept traced and lowered (:mod:`jaxsv.program_cache`, in ``programs/`` of the same folder), so a
second process neither traces nor compiles them; what it still traces is the small rest.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from . import program_cache

__all__ = ["ENV", "cache_dir", "enable"]

ENV = "JAXSV_COMPILATION_CACHE"
"""Environment variable: a folder for the cache, or ``off`` (also ``0``, ``no``, ``false``)."""

_OFF = {"off", "0", "no", "false", "none"}


def cache_dir() -> Path | None:
    """The folder the cache uses, or ``None`` where it is switched off."""
    setting = os.environ.get(ENV, "").strip()
    if setting.lower() in _OFF:
        return None
    if setting:
        return Path(setting).expanduser()
    import jax

    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "jaxsv" / f"jax-{jax.__version__}"


def enable() -> Path | None:
    """Switch JAX's persistent compilation cache on (every executable, however quick to compile,
    so that a second process compiles nothing); returns its folder, or ``None`` if it is off or
    its folder cannot be made (then a one-line note on stderr, and jaxsv runs without it)."""
    directory = cache_dir()
    if directory is None:
        program_cache.enable(None)
        return None
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"jaxsv: note: no compilation cache ({directory}: {e.strerror or e}); set {ENV}=off to silence this",
              file=sys.stderr)
        program_cache.enable(None)
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    program_cache.enable(directory / "programs")  # and the traced programs, so a second process skips tracing
    return directory
