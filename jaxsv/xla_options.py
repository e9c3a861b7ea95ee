"""The XLA compiler options jaxsv sets for its process, through ``XLA_FLAGS``.

``import jaxsv`` adds each option below to ``XLA_FLAGS`` unless ``XLA_FLAGS`` already names it
(so a user's own setting always wins, e.g. ``XLA_FLAGS=--xla_cpu_use_fusion_emitters=true``).
XLA reads ``XLA_FLAGS`` once, when JAX first uses its backend: an option takes effect only if
``jaxsv`` is imported before the process runs its first JAX computation (the command line
always does; in a script, import ``jaxsv`` before computing anything with JAX).

* ``--xla_cpu_use_fusion_emitters=false``: XLA:CPU compiles fused kernels with its older
  LLVM IR emitters instead of the MLIR fusion emitters. On the two-stage closed loop (jax
  0.10.2, 2 cores) a Tsit5 solve compiles in 1.7-2.2 s instead of 2.3-3.0 s and its
  forward-mode derivative in 3.4-4.2 s instead of 4.9-5.3 s, and the test files of the
  diagnosis and the quasi-static fit spend 84 s compiling instead of 123 s; run times are
  unchanged within the noise (a 200-point batch 1.29-1.31 against 1.31-1.37 s, a DDV solve
  26-30 against 25-26 ms), results equal to 1e-14. First calls of the command line
  (``python -m experiments.benchmark_cli``, one run each way a few minutes apart): simulate
  8.0 s against 9.8, bode 18.6 against 23.6, datasheet 40.6 against 48.0, fit 27.0 against
  38.6, diagnose 39.9 against 64.7.
"""

from __future__ import annotations

import os

__all__ = ["DEFAULTS", "apply"]

DEFAULTS = {"xla_cpu_use_fusion_emitters": "false"}
"""Option name -> value that jaxsv adds to ``XLA_FLAGS`` where the user has not set it."""


def apply(environ=os.environ) -> str:
    """Add the :data:`DEFAULTS` that ``environ["XLA_FLAGS"]`` does not name; return the flags."""
    flags = environ.get("XLA_FLAGS", "")
    named = {word.split("=", 1)[0].lstrip("-") for word in flags.split()}
    added = [f"--{name}={value}" for name, value in DEFAULTS.items() if name not in named]
    if added:
        environ["XLA_FLAGS"] = " ".join([flags.strip(), *added]).strip()
    return environ.get("XLA_FLAGS", "")
