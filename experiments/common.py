"""Helpers shared by the experiment scripts: 64-bit JAX, the results folder, CSV columns of
batched results, the markdown notes, and the benchmarks' timer.

Each script writes into ``experiments/results/`` (its own folder, so it replaces its own
earlier output) unless ``--out DIR`` names another folder.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import NamedTuple

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxsv import io, units  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def pool_threads() -> str:
    """The size of this process's XLA:CPU intra-op thread pool as the environment sets it
    (``PJRT_NPROC``, one thread where ``import jaxsv`` set it; see ``jaxsv/xla_options.py``)."""
    return os.environ.get("PJRT_NPROC") or os.environ.get("NPROC") or "one per core"


def platform_line() -> str:
    """What a benchmark ran on, as its first printed line: versions, devices, XLA:CPU's
    intra-op thread pool (:func:`pool_threads`), cores and load average."""
    import jaxsv

    return (f"jaxsv {jaxsv.__version__}, jax {jax.__version__}, {jax.device_count()} device(s) [{jax.devices()[0].platform}], "
            f"XLA:CPU pool threads: {pool_threads()}, {os.cpu_count() or 1} cores; load average {os.getloadavg()[0]:.1f}")


def output_dir(description: str) -> Path:
    """Parse ``--out`` and return the folder to write into (created if missing)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, default=RESULTS, help=f"output folder [{RESULTS}]")
    out = ap.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


def batch_columns(result, names, labels) -> dict:
    """CSV columns ``time_s`` and ``<output>_<unit>_<label>`` for each case of a batch."""
    si = dict(result.output_units)
    t = np.asarray(result.times)
    cols = {"time_s": t[0] if t.ndim > 1 else t}
    for name in names:
        for i, lab in enumerate(labels):
            values, unit = io.to_display(name, result[name][i], si[name])
            cols[f"{units.header(name, unit)}_{lab}"] = values
    return cols


def write_note(path: Path, title: str, body: str) -> None:
    path.write_text(f"# {title}\n\n{body.strip()}\n")
    print(f"wrote {path}")


class Timing(NamedTuple):
    """Median wall-clock and process-CPU seconds of repeated calls (CPU counts every thread,
    so ``cpu / wall`` is the number of cores a call kept busy)."""

    wall: float
    cpu: float
    result: object


def measure(fn, repeat=3) -> Timing:
    """Median wall and CPU time of ``repeat`` calls of ``fn`` (after any warm-up the caller did),
    waiting for JAX; the same statistic for every side of a benchmark."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = jax.block_until_ready(fn())
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return Timing(float(np.median(walls)), float(np.median(cpus)), out)


def timed(fn, repeat=1):
    """(the best wall-clock seconds of ``repeat`` calls of ``fn``, waiting for JAX, the last result)."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best, out
