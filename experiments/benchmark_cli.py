"""Benchmark: the command line's first call and a second process, each command in a fresh
Python process (issue 14, item 6: first call under 20 s, a second process under 5 s).

Each command runs twice on the built-in example (``jaxsv example-data``): first with an empty
persistent compilation cache (everything traced and compiled: what a newcomer waits for), then
in a new process with the cache the first one wrote (:mod:`jaxsv.compile_cache`: it loads every
executable, and the largest programs already traced, :mod:`jaxsv.program_cache`). Wall
time of the whole process, interpreter start and imports included, measured from outside.
Compare only runs on an idle machine: both sides are one process each.

    python -m experiments.benchmark_cli            # the five commands below, about 4 minutes
    python -m experiments.benchmark_cli --quick    # simulate and bode only (< 1 min)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from jaxsv import compile_cache

FIRST_CALL_S, SECOND_PROCESS_S = 20.0, 5.0  # issue 14's floors

NOISE = ["--noise", "spool_position=0.3um", "--noise", "flow=0.05L/min"]
COMMANDS = {  # name -> arguments; {run} names the run's own output (a command never overwrites one)
    "simulate": ["simulate", "--params", "moog31", "--drive", "voltage", "--input", "step:amplitude_V=2.5", "--duration-ms",
                 "20", "--output", "sim-{run}.csv"],
    "bode": ["bode", "--params", "moog31", "--output-var", "x_v", "--output", "bode-{run}.csv"],
    "datasheet": ["datasheet", "--params", "moog31"],
    "fit": ["fit", "bench/step.csv", "--free", "feedback_spring.Kf,torque_motor.M0,armature.Ka,pilot.xf0,ports.w", *NOISE,
            "--out", "fit-{run}", "--quiet"],
    "diagnose": ["diagnose", "bench/step_in_service.csv", "--params", "bench/truth.toml", *NOISE, "--out", "diagnosis-{run}",
                 "--quiet"],
}
QUICK = ("simulate", "bode")


def _jaxsv(args, folder: Path, cache) -> float:
    """Wall seconds of ``jaxsv ARGS`` in a new process in ``folder`` with the cache ``cache``
    (a folder, or ``"off"``)."""
    env = {**os.environ, compile_cache.ENV: str(cache)}
    start = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", "import sys; from jaxsv.cli import main; sys.exit(main(sys.argv[1:]))", *args],
                       cwd=folder, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if r.returncode != 0:
        raise SystemExit(f"jaxsv {' '.join(args)} exited {r.returncode}:\n{r.stderr[-2000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"only {' and '.join(QUICK)}")
    names = list(QUICK) if ap.parse_args().quick else list(COMMANDS)
    with tempfile.TemporaryDirectory(prefix="jaxsv-benchmark-cli-") as tmp:
        folder = Path(tmp)
        _jaxsv(["example-data", "bench"], folder, "off")  # the records, no cache
        print(f"{'command':10s} {'first call':>11s} {'second process':>15s}   (s, wall, one process each)")
        rows = []
        for name in names:
            cache = folder / f"cache-{name}"  # empty: the first call compiles everything it runs
            first, second = (_jaxsv([a.format(run=run) for a in COMMANDS[name]], folder, cache) for run in ("first", "second"))
            rows.append((name, first, second))
            print(f"{name:10s} {first:11.1f} {second:15.1f}", flush=True)
    slow_first = max(rows, key=lambda r: r[1])
    slow_second = max(rows, key=lambda r: r[2])
    met = sum(r[1] < FIRST_CALL_S for r in rows), sum(r[2] < SECOND_PROCESS_S for r in rows)
    print(f"\nfirst call under {FIRST_CALL_S:g} s: {met[0]} of {len(rows)} (slowest: {slow_first[0]}, {slow_first[1]:.1f} s)")
    print(f"second process under {SECOND_PROCESS_S:g} s: {met[1]} of {len(rows)} (slowest: {slow_second[0]}, "
          f"{slow_second[2]:.1f} s)")


if __name__ == "__main__":
    main()
