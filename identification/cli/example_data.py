"""``jaxsv example-data``: bench files made by jaxsv, to try ``jaxsv fit`` on."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> dict:
    e = sub.add_parser(
        "example-data", help="write example bench files (step, swept sine, flow curve) and their true parameters",
        description="Write synthetic test-bench files of a Moog-31-class valve whose parameters are a few per cent off "
        "the catalogue set 'moog31' (the 'bench valve'): an open-loop current step (step.csv), stepped-sine frequency "
        "responses at 1, 2 and 4 mA (sweeps.csv), a no-load flow curve (flow.csv), the step test repeated later in "
        "service with a fault (step_in_service.csv), in bench units with measurement noise, and the bench valve's true "
        "parameter file (truth.toml) to check a fit against.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example (the whole identification loop):\n  jaxsv example-data bench\n"
               "  jaxsv fit bench/step.csv --free feedback_spring.Kf,torque_motor.M0,armature.Ka,pilot.xf0,ports.w "
               "--noise spool_position=0.3um --noise flow=0.05L/min --out fit-step\n"
               "  jaxsv diagnose bench/step_in_service.csv --params fit-step/fitted.toml --noise spool_position=0.3um "
               "--noise flow=0.05L/min --nuisance supply.temperature=283:363",
    )
    e.add_argument("folder", type=Path, nargs="?", default=Path("bench"), help="folder to write into (created) [bench]")
    e.add_argument("--seed", type=int, default=0, help="noise seed [0]")
    e.add_argument("--overwrite", action="store_true", help="replace files already in the folder")
    return {"example-data": run_example_data}


def run_example_data(a) -> int:
    from jaxsv.cli.common import check_outputs, step

    from ..examples import BENCH_DEVIATIONS, EXAMPLE_FILES, write_example_data

    check_outputs(folders={"folder": (a.folder, EXAMPLE_FILES)}, overwrite=a.overwrite)
    with step(f"simulating the bench valve's tests into {a.folder} (compiling takes about a minute)"):
        paths = write_example_data(a.folder, seed=a.seed, overwrite=a.overwrite)
    print("bench valve: moog31 with " + ", ".join(f"{n} x{f:g}" for n, f in BENCH_DEVIATIONS.items()))
    for p in paths:
        print(f"wrote {p}")
    return 0
