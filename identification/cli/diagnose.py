"""``jaxsv diagnose``: which fault, of what size, explains bench data."""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxsv.cli.common import (
    Failed,
    InputError,
    add_params_and_faults,
    add_system_options,
    build_system,
    check_outputs,
    load_faulted,
    positive_float,
    positive_int,
    say,
)

from . import fit as fitcli
from .inspect import pairs

OUT_FILES = ("diagnosis.txt", "diagnosis.json", "best.png")

_EPILOG = """\
how it decides:
  every hypothesis ('no fault', each fault of --faults, with --pairs each pair) is fitted to the
  data in one vmapped batch, each with the normal variation of --nuisance (operating conditions,
  tolerances) free within its envelope; they are ranked by BIC (or AIC), as posterior
  probabilities with uniform priors or, with --priors fmea, the failure rates of seed 000
  Table 1 over --exposure-hours. A fault is reported only when it beats 'no fault'.

examples:
  jaxsv example-data bench
  jaxsv diagnose bench/step.csv --params bench/truth.toml --noise spool_position=0.3um --noise flow=0.05L/min
  jaxsv diagnose run.csv --faults nozzle_clog_left,nozzle_clog_right,feedback_spring_loss \\
      --nuisance supply.temperature=283:353 --nuisance supply.pressure=19e6:22e6 --priors fmea

writes into --out: diagnosis.txt (the ranking), diagnosis.json and best.png (the best
explanation against the data). Exit status 0 whether or not a fault is found; 1 when the
hypotheses cannot be evaluated."""


def add_parser(sub) -> dict:
    d = sub.add_parser(
        "diagnose", help="rank fault hypotheses (with magnitudes and intervals) against bench data",
        description="Estimate the magnitude of every candidate fault from bench data and rank the hypotheses, 'no fault' "
        "included, judged against normal variation and sensor noise. Reads the same files and options as 'jaxsv fit'; "
        "--params is the valve's healthy (nominal or fitted) parameter set.",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG,
    )
    d.add_argument("data", nargs="+", help="bench file(s) of one kind, diagnosed together")
    d.add_argument("--kind", choices=fitcli.KINDS, default="step", help="what the files hold (as for 'jaxsv fit') [step]")
    add_params_and_faults(d)
    add_system_options(d)
    d.add_argument("--faults", default=None, metavar="NAME,NAME", help="candidate faults [every fault of the valve; see 'jaxsv faults']")
    d.add_argument("--pairs", action="store_true", help="also every pair of candidate faults")
    d.add_argument("--nuisance", action="append", default=[], metavar="NAME=LO:HI",
                   help="normal variation: a parameter's 95 %% envelope in SI, e.g. supply.temperature=283:353 (repeatable)")
    d.add_argument("--criterion", choices=["bic", "aic"], default="bic", help="[bic]")
    d.add_argument("--priors", choices=["uniform", "fmea"], default="uniform", help="prior probabilities of the hypotheses [uniform]")
    d.add_argument("--exposure-hours", type=positive_float, default=1000.0, metavar="H", help="--priors fmea: operating hours since the last check [1000]")
    fitcli.add_data_options(d)
    d.add_argument("--top", type=positive_int, default=8, metavar="N", help="hypotheses printed [8]")
    d.add_argument("--out", type=Path, default=Path("diagnosis"), metavar="DIR", help=f"folder for {', '.join(OUT_FILES)} [diagnosis]")
    d.add_argument("--overwrite", action="store_true", help="replace files already in --out")
    return {"diagnose": run_diagnose}


def _nuisance(a) -> dict:
    out = {}
    for name, text in pairs(a.nuisance, "nuisance").items():
        lo, colon, hi = text.partition(":")
        if not colon:
            raise InputError(f"--nuisance {name}={text}: write NAME=LO:HI in SI, e.g. supply.temperature=283:353")
        out[name] = (fitcli.parse_value(lo, f"--nuisance {name}")[0], fitcli.parse_value(hi, f"--nuisance {name}")[0])
    return out


def run_diagnose(a) -> int:
    from jaxsv.io import check_writable

    from ..diagnosis import diagnose
    from ..fit import FitError
    from ..plots import plot_fit
    from ..readers import BenchDataError

    fitcli.check_noise(a.noise)
    check_outputs(folders={"--out": (a.out, OUT_FILES)}, overwrite=a.overwrite)  # before any work and any file
    params = load_faulted(a)
    system, drive, _, const = build_system(a)
    faults = None if a.faults is None else [f.strip() for f in a.faults.split(",") if f.strip()]
    nuisance = _nuisance(a) or None
    try:
        experiments, _ = fitcli.build_experiments(a, system, drive, const)
    except BenchDataError as e:
        raise fitcli.bench_error(e) from None
    say(f"diagnosing {len(experiments)} experiment(s), {sum(e.size for e in experiments)} residuals; compiling the batched "
        "fits takes one to two minutes before the ranking")
    try:
        d = diagnose(system, params, experiments, faults=faults, pairs=a.pairs, nuisance=nuisance, criterion=a.criterion,
                     priors=None if a.priors == "uniform" else a.priors, exposure_hours=a.exposure_hours)
    except FitError as e:
        raise Failed(str(e)) from None
    a.out.mkdir(parents=True, exist_ok=True)
    paths = [check_writable(a.out / n, a.overwrite) for n in OUT_FILES]
    report = d.report(top=a.top)
    paths[0].write_text(f"jaxsv diagnose {' '.join(a.data)} --params {a.params}\n\n{report}\n")
    d.save_json(paths[1], overwrite=a.overwrite)
    plot_fit(d.best.params, experiments, paths[2], overwrite=a.overwrite, start=params,
             labels=("best explanation", "healthy model"), title=f"best explanation: {d.conclusion()}")
    print(report)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0
