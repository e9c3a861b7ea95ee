"""The identification loop on the command line: ``jaxsv example-data`` then ``jaxsv fit`` (the
README's main job), its files, and its refusals."""

import contextlib
import io
import json

import numpy as np
import pytest

import jaxsv
from identification.examples import BENCH_DEVIATIONS, EXAMPLE_FILES, SERVICE_FAULT
from jaxsv import cli

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

FREE = ",".join(BENCH_DEVIATIONS)


def run(*args):
    return cli.main([str(a) for a in args])


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    assert run("example-data", folder) == 0
    return folder


def test_example_data_files_and_no_overwrite(bench, capsys):
    assert sorted(p.name for p in bench.iterdir()) == sorted(EXAMPLE_FILES)
    before = {p.name: p.read_bytes() for p in bench.iterdir()}
    assert run("example-data", bench) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert before == {p.name: p.read_bytes() for p in bench.iterdir()}
    truth = jaxsv.load_params(bench / "truth.toml")
    assert float(truth.feedback_spring.Kf) == pytest.approx(2500.0 * BENCH_DEVIATIONS["feedback_spring.Kf"])


NOISE = ["--noise", "spool_position=0.3um", "--noise", "flow=0.05L/min"]


@pytest.fixture(scope="module")
def step_fit(bench, tmp_path_factory):
    """The README's fit of the example step: ``(status, stdout, stderr, out folder)``."""
    out = tmp_path_factory.mktemp("step") / "fit"
    printed, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(err):
        rc = run("fit", bench / "step.csv", "--free", FREE, *NOISE, "--out", out, "--quiet")
    return rc, printed.getvalue(), err.getvalue(), out


def test_fit_of_the_example_step_recovers_the_bench_valve(bench, step_fit, capsys):
    rc, printed, err, out = step_fit
    assert rc == 0, printed
    assert "compiling" not in err  # --quiet
    assert sorted(p.name for p in out.iterdir()) == ["fit.png", "fitted.toml", "report.json", "report.txt"]
    report = json.loads((out / "report.json").read_text())
    assert report["converged"] and 0.8 < report["chi2"] / report["dof"] < 1.2
    truth = jaxsv.load_params(bench / "truth.toml")
    for name, d in report["parameters"].items():
        true = float(jaxsv.parameters.get(truth, name))
        assert d["ci95"][0] <= true <= d["ci95"][1], (name, true, d)
        assert abs(d["estimate"] / true - 1) < 0.05, name
    fitted = jaxsv.load_params(out / "fitted.toml")
    est = {n: d["estimate"] for n, d in report["parameters"].items()}
    for name, value in est.items():
        assert float(jaxsv.parameters.get(fitted, name)) == pytest.approx(value, rel=1e-6)
    assert "95 % interval" in (out / "report.txt").read_text() and "feedback_spring.Kf" in printed
    assert (out / "fit.png").stat().st_size > 20_000
    # a second run into the same folder refuses before fitting, and leaves the files alone
    before = (out / "report.json").read_bytes()
    assert run("fit", bench / "step.csv", "--free", FREE, "--out", out) == 2
    assert "refusing to overwrite" in capsys.readouterr().err and (out / "report.json").read_bytes() == before


def test_diagnose_relative_to_the_fit_carries_its_uncertainty(bench, step_fit, tmp_path, capsys):
    """The README's workflow (fit the healthy record, diagnose the in-service one against the
    fitted set): with the fit's covariance carried into the fault's interval, the truth lies
    inside it (``jaxsv diagnose --baseline`` of a calibrated record: tests/test_diagnosis_cli.py)."""
    fitted = step_fit[3] / "fitted.toml"
    out = tmp_path / "diag"
    rc = run("diagnose", bench / "step_in_service.csv", "--baseline", fitted, *NOISE,
             "--faults", "nozzle_clog_left,orifice_clog_right,feedback_spring_loss", "--nuisance", "supply.temperature=283:363",
             "--out", out)
    printed = capsys.readouterr().out
    assert rc == 0, printed
    d = json.loads((out / "diagnosis.json").read_text())
    best = d["hypotheses"][0]
    assert d["fault_found"] and best["name"] == SERVICE_FAULT[0], printed
    lo, hi = best["estimates"][0]["ci95"]
    assert lo <= SERVICE_FAULT[1] <= hi, printed
    # rows far behind the best stop early, flagged, their cost an upper bound; 'no fault' searches to the end
    behind = [h for h in d["hypotheses"] if h["message"].startswith("far behind the best row")]
    assert behind and all(h["faults"] and h["chi2"] > 100 * best["chi2"] and not h["converged"] for h in behind), printed
    assert next(h for h in d["hypotheses"] if h["name"] == "no fault")["converged"], printed
    assert sorted(d["baseline"]["calibrated"]) == sorted(BENCH_DEVIATIONS) and "report.json" in d["baseline"]["how"]
    assert run("diagnose", bench / "step_in_service.csv", "--baseline", fitted, "--calibrate", "pilot.DN1",
               "--out", tmp_path / "d2") == 2
    assert "--calibrate" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--free", "spool.mass"], "unknown parameter 'spool.mass'"),
        (["--free", "feedback_spring.Kf", "--kind", "static", "--curve", "current-flow"], "write X:Y"),
        (["--free", "feedback_spring.Kf", "--noise", "flow=fast"], "write a number with its unit"),
        (["--free", "feedback_spring.Kf", "--noise", "flow=3parsec"], "parsec"),
        (["--free", "feedback_spring.Kf", "--bound", "feedback_spring.Kf=4000:1000"], "need LO < HI"),
        (["--free", "feedback_spring.Kf", "--kind", "sweep"], "no frequency column"),
    ],
)
def test_fit_input_errors_exit_2_and_write_nothing(tmp_path, capsys, args, message):
    data = tmp_path / "run.csv"
    t = np.arange(50) * 1e-4
    data.write_text("time (s),current (mA),spool position (um)\n" + "\n".join(f"{a:g},{4.0 * (a > 1e-3):g},{a * 1e3:g}" for a in t))
    out = tmp_path / "fit"
    assert run("fit", data, *args, "--out", out) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_fit_names_the_bad_row(tmp_path, capsys):
    data = tmp_path / "run.csv"
    data.write_text("time (s),current (mA),spool position (um)\n0,0,0\n0.001,4,nan\n" + "\n".join(f"{k * 1e-3:g},4,1" for k in range(2, 20)))
    assert run("fit", data, "--free", "feedback_spring.Kf", "--out", tmp_path / "fit") == 2
    err = capsys.readouterr().err
    assert "row 3" in err and "spool position" in err
