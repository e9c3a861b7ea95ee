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
  Table 1 over --exposure-hours. A fault is reported only when it beats 'no fault', and a
  hypothesis whose best magnitude lies outside the fault's physical range (a negative clog) as
  "does not explain the data", never as an estimate.

model error:
  when the best hypothesis leaves chi2/dof above what the noise allows, the report says so
  ("the model does not explain these data to the noise level"), scales the standard errors by
  sqrt(chi2/dof) and divides chi2 by it in the ranking (scaled covariance): a fault is then
  reported only on evidence beyond that model-error floor. Without --noise for a column, its
  noise is estimated from the data's sample-to-sample differences and the intervals are
  always scaled by the residual (chi2/dof of the best hypothesis), as 'jaxsv fit' does.

baseline (diagnosis relative to the as-built valve):
  --baseline HEALTHY.csv: a healthy record of the same test; the parameters of --calibrate
  (default: chosen by identifiability among those the candidate faults act on) are fitted to
  it first, and the faulted record is diagnosed against that calibrated valve, with the
  calibration's uncertainty carried into each fault's interval. If the calibrated model still
  misfits the healthy record, its residual is the model error removed from the faulted
  record's (the same test, sample for sample). --baseline FITTED.toml: a parameter file from
  'jaxsv fit' with its report.json beside it (or --baseline-report): its fitted values and
  their covariance, its chi2/dof the model-error floor.

examples:
  jaxsv example-data bench
  jaxsv diagnose bench/step.csv --params bench/truth.toml --noise spool_position=0.3um --noise flow=0.05L/min
  jaxsv diagnose run.csv --faults nozzle_clog_left,nozzle_clog_right,feedback_spring_loss \\
      --nuisance supply.temperature=283:353 --nuisance supply.pressure=19e6:22e6 --priors fmea
  jaxsv diagnose bench/step_in_service.csv --baseline bench/step.csv --noise spool_position=0.3um \\
      --noise flow=0.05L/min --nuisance supply.temperature=283:363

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
    d.add_argument("--baseline", default=None, metavar="FILE",
                   help="the healthy valve to diagnose relative to: a healthy bench file of the same test (calibrated first), "
                        "or a fitted parameter file from 'jaxsv fit' (.toml, with its report.json)")
    d.add_argument("--baseline-report", type=Path, default=None, metavar="FILE",
                   help="--baseline FITTED.toml: its fit report [report.json beside it]")
    d.add_argument("--calibrate", default=None, metavar="NAME,NAME",
                   help="--baseline HEALTHY.csv: parameters to calibrate on it [chosen by identifiability]")
    fitcli.add_data_options(d)
    d.add_argument("--top", type=positive_int, default=8, metavar="N", help="hypotheses printed [8]")
    d.add_argument("--out", type=Path, default=Path("diagnosis"), metavar="DIR", help=f"folder for {', '.join(OUT_FILES)} [diagnosis]")
    d.add_argument("--overwrite", action="store_true", help="replace files already in --out")
    d.set_defaults(diagnose_parser=d)
    return {"diagnose": run_diagnose}


def command_line(a) -> str:
    """The whole command as given (every option that differs from its default), for the report."""
    import shlex

    words = ["jaxsv", "diagnose", *a.data]
    for act in a.diagnose_parser._actions:
        if not act.option_strings or act.dest in ("help", "diagnose_parser"):
            continue
        v = getattr(a, act.dest, act.default)
        if v == act.default or v is None:
            continue
        opt = act.option_strings[-1]
        if v is True:
            words.append(opt)
        else:
            for x in v if isinstance(v, list) else [v]:
                words += [opt, str(x)]
    return shlex.join(words)


def _baseline(a, system, drive, const):
    """The --baseline: a fitted parameter file with its report, or healthy records (experiments)."""
    from ..diagnosis import baseline_from_fit
    from ..readers import BenchDataError

    if a.baseline is None:
        if a.calibrate or a.baseline_report:
            raise InputError("--calibrate and --baseline-report need --baseline")
        return None
    path = Path(a.baseline)
    if not path.is_file():
        raise InputError(f"--baseline {a.baseline}: no such file")
    if path.suffix.lower() == ".toml":
        if a.calibrate:
            raise InputError("--calibrate: a fitted parameter file is calibrated already; give a healthy bench file to calibrate on")
        return baseline_from_fit(path, a.baseline_report)
    if a.baseline_report:
        raise InputError("--baseline-report goes with a fitted parameter file (--baseline FITTED.toml)")
    healthy = argparse.Namespace(**{**vars(a), "data": [a.baseline]})
    try:
        return fitcli.build_experiments(healthy, system, drive, const)[0]
    except BenchDataError as e:
        raise fitcli.bench_error(e) from None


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
        experiments, known = fitcli.build_experiments(a, system, drive, const)
    except BenchDataError as e:
        raise fitcli.bench_error(e) from None
    baseline = _baseline(a, system, drive, const)
    calibrate = None if a.calibrate is None else [n.strip() for n in a.calibrate.split(",") if n.strip()]
    say(f"diagnosing {len(experiments)} experiment(s), {sum(e.size for e in experiments)} residuals; compiling the batched "
        "fits takes 30-60 s before the ranking")
    try:
        d = diagnose(system, params, experiments, faults=faults, pairs=a.pairs, nuisance=nuisance, criterion=a.criterion,
                     priors=None if a.priors == "uniform" else a.priors, exposure_hours=a.exposure_hours,
                     baseline=baseline, calibrate=calibrate, noise_known=known, progress=not a.quiet)
    except FitError as e:
        raise Failed(str(e)) from None
    a.out.mkdir(parents=True, exist_ok=True)
    paths = [check_writable(a.out / n, a.overwrite) for n in OUT_FILES]
    report = d.report(top=a.top)
    paths[0].write_text(f"{command_line(a)}\n\n{report}\n")
    d.save_json(paths[1], overwrite=a.overwrite)
    healthy = d.get("no fault")  # drawn from the diagnosis' own residuals: no new simulation
    plot_fit(d.best.params, experiments, paths[2], overwrite=a.overwrite, start=healthy.params,
             labels=("best explanation", "no fault (normal variation fitted)"), title=f"best explanation: {d.conclusion()}",
             residuals=(d.residuals_by_experiment(d.best), d.residuals_by_experiment(healthy)))
    print(report)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0
