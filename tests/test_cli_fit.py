"""The identification loop on the command line: ``jaxsv example-data`` then ``jaxsv fit`` (the
README's main job), its files, and its refusals."""

import json

import numpy as np
import pytest

import jaxsv
from identification.examples import BENCH_DEVIATIONS, EXAMPLE_FILES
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


def test_fit_of_the_example_step_recovers_the_bench_valve(bench, tmp_path, capsys):
    out = tmp_path / "fit"
    rc = run("fit", bench / "step.csv", "--free", FREE, "--noise", "spool_position=0.3um", "--noise", "flow=0.05L/min",
             "--out", out, "--quiet")
    printed, err = capsys.readouterr()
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
