"""``jaxsv diagnose --baseline HEALTHY.csv --calibrate ...`` end to end on the example data's
step records (``step.csv`` healthy, ``step_in_service.csv`` with the in-service fault at 55 C;
made by the same functions as ``jaxsv example-data``, without its slow swept-sine file):
relative to the as-built valve calibrated on the healthy record, the true fault ranks first
with the truth in its interval; the report file records the whole command. Relative to a
``jaxsv fit`` of the healthy record (its fitted parameter file and report):
tests/test_cli_fit.py, which shares that fit with the fit's own test."""

import json

import numpy as np
import pytest

from identification.examples import BENCH_DEVIATIONS, SERVICE_FAULT, SERVICE_TEMPERATURE_K, _step, bench_valve
from identification.readers import write_bench_csv
from jaxsv import apply_fault, cli
from jaxsv import parameters as P

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

FREE = ",".join(BENCH_DEVIATIONS)
NOISE = ["--noise", "spool_position=0.3um", "--noise", "flow=0.05L/min"]
COMMON = [*NOISE, "--faults", "nozzle_clog_left,orifice_clog_right,feedback_spring_loss", "--nuisance", "supply.temperature=283:363"]


def run(*args):
    return cli.main([str(a) for a in args])


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    p, rng = bench_valve(), np.random.default_rng(0)
    write_bench_csv(folder / "step.csv", _step(p, rng))
    later = apply_fault(P.replace(p, "supply.temperature", SERVICE_TEMPERATURE_K), *SERVICE_FAULT)
    write_bench_csv(folder / "step_in_service.csv", _step(later, rng))
    return folder


def check(out, printed):
    d = json.loads((out / "diagnosis.json").read_text())
    best = d["hypotheses"][0]
    assert d["fault_found"] and best["name"] == SERVICE_FAULT[0], printed
    lo, hi = best["estimates"][0]["ci95"]
    assert lo <= SERVICE_FAULT[1] <= hi, printed
    assert d["baseline"] is not None and sorted(d["baseline"]["calibrated"]) == sorted(BENCH_DEVIATIONS)
    return d


@pytest.mark.extended  # --calibrate on a healthy record (calibrate_baseline is in tests/test_diagnosis_model_error.py); --baseline end to end in the other test
def test_diagnose_relative_to_a_calibrated_healthy_record(bench, tmp_path, capsys):
    out = tmp_path / "diag"
    rc = run("diagnose", bench / "step_in_service.csv", "--baseline", bench / "step.csv", "--calibrate", FREE, *COMMON, "--out", out)
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert sorted(p.name for p in out.iterdir()) == ["best.png", "diagnosis.json", "diagnosis.txt"]
    assert printed.startswith(f"fault: {SERVICE_FAULT[0]}"), printed
    check(out, printed)
    command = (out / "diagnosis.txt").read_text().splitlines()[0]
    for word in ("--baseline", "--calibrate", "spool_position=0.3um", "flow=0.05L/min", "supply.temperature=283:363"):
        assert word in command, command
    assert "baseline " in printed and "(given)" in printed
    assert run("diagnose", bench / "step_in_service.csv", "--faults", "no_such_fault", "--out", tmp_path / "d2") == 2
    assert "unknown fault 'no_such_fault'" in capsys.readouterr().err
