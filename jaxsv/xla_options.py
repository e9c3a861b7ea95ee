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

One environment variable is set the same way, unless the user set it (or ``NPROC``) or asked
for several CPU devices (``--xla_force_host_platform_device_count`` in ``XLA_FLAGS``, or
``JAX_NUM_CPU_DEVICES``):

* ``PJRT_NPROC=1``: XLA:CPU's intra-op thread pool holds one thread. jaxsv's programs are
  loops of small kernels (a solver step is some fifty of them), and a pool of one thread per
  core hands them between the threads for little gain. On 2 cores (one thread against two,
  wall and CPU time): a vmapped 200-variant batch 2.0 s of both against 2.8 s wall and 3.9 s
  CPU; a fit (``benchmark_fit --quick``) 2.16 s against 2.45 s; a 20 ms step of 1 V 23-24 ms
  against 38-40 ms wall, 70-75 ms CPU; the benchmark's 50 ms step of 0.5 V 55 ms against 47-52
  ms wall, 90-99 ms CPU; a discrete-adjoint gradient 121-126 ms against 93 ms wall, 175 ms
  CPU. The CPU time halves, and two cores do more as two solves (a batch sharded across CPU
  devices, :func:`jaxsv.batching.map_batched`, each device's program on a thread of its own)
  than as one: that batch over two devices takes 1.0 s wall with the pool as XLA sizes it, 1.25
  s with one thread, hence the exception. A user's own large matrix products in the same
  process run on one thread: set ``PJRT_NPROC`` (the number of threads) before importing
  jaxsv to choose otherwise.
"""

from __future__ import annotations

import os

__all__ = ["DEFAULTS", "apply"]

DEFAULTS = {"xla_cpu_use_fusion_emitters": "false"}
"""Option name -> value that jaxsv adds to ``XLA_FLAGS`` where the user has not set it."""

THREADS = ("PJRT_NPROC", "1")
"""The environment variable that sizes XLA:CPU's intra-op thread pool, and jaxsv's value."""


def apply(environ=os.environ) -> str:
    """Add the :data:`DEFAULTS` that ``environ["XLA_FLAGS"]`` does not name, and
    :data:`THREADS` where neither it nor ``NPROC`` is set and one CPU device is asked for;
    return the flags."""
    flags = environ.get("XLA_FLAGS", "")
    named = dict(word.lstrip("-").partition("=")[::2] for word in flags.split())  # option -> value ("" if none)
    added = [f"--{name}={value}" for name, value in DEFAULTS.items() if name not in named]
    if added:
        environ["XLA_FLAGS"] = " ".join([flags.strip(), *added]).strip()
    devices = {named.get("xla_force_host_platform_device_count", "1").strip(), environ.get("JAX_NUM_CPU_DEVICES", "1").strip()}
    if not any(environ.get(name) for name in (THREADS[0], "NPROC")) and devices <= {"", "1"}:
        environ[THREADS[0]] = THREADS[1]
    return environ.get("XLA_FLAGS", "")
