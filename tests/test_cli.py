"""The command line: outputs with units, helpful errors, and never a lost file."""

import subprocess
import sys

import numpy as np
import pytest

from jaxsv import cli, units


def run(*args):
    return cli.main(list(args))


def test_simulate_writes_csv_with_units_and_png(tmp_path, capsys):
    """The default input: a 5 mA step of the current-driven valve after a baseline of a tenth of the run."""
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    rc = run("simulate", "--params", "moog31", "--duration-ms", "20", "--samples", "51", "--output", str(out), "--plot", str(png))
    assert rc == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "x_v_mm" in header and "Q_L_L_min" in header and "current_mA" in header
    for col in header:
        assert units.split_header(col)[1] != "1" or col in ("torque_motor_N_m",), col
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (51, len(header))
    np.testing.assert_allclose(data[-1, header.index("current_mA")], 5.0)
    baseline = data[:, 0] < 2e-3
    assert baseline.sum() >= 5 and np.all(data[baseline, header.index("current_mA")] == 0.0)
    assert 0.14 < data[-1, header.index("x_v_mm")] < 0.16
    assert png.stat().st_size > 10_000
    printed = capsys.readouterr()
    assert "wrote" in printed.out
    assert "jaxsv: input step:amplitude_mA=5,start_ms=2 (the default" in printed.err and "compiling" in printed.err


def test_simulate_failure_names_the_cli_remedy(tmp_path, capsys):
    """A solve stopped by --max-steps: exit 1, one line with the CLI's remedy, no file."""
    out = tmp_path / "r.csv"
    assert run("simulate", "--duration-ms", "20", "--samples", "51", "--max-steps", "50", "--output", str(out)) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("jaxsv: error: the simulation stopped after 50 solver steps at t = ")
    t_stop = float(err.split(" at t = ")[1].split(" s of ")[0])
    assert 0.0 < t_stop < 0.02  # the solver's own time, not an output sample's
    assert "raise --max-steps (now 50) or use --solver kvaerno5" in err and "SolverSettings" not in err
    assert not out.exists()


def test_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("precious")
    rc = run("simulate", "--input", "step:amplitude_mA=1", "--output", str(out))
    assert rc == 2 and out.read_text() == "precious"
    assert "refusing to overwrite" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--drive", "voltage", "--input", "step:amplitude_mA=1"], "measures A, expected a unit of V"),
        (["--input", "step:amplitude_mA=1", "--fault", "nozle=0.1"], "unknown fault 'nozle'"),
        (["--input", "step:amplitude_mA=1", "--fault", "nozzle_clog_left=150%"], "outside its range"),
        (["--input", "step:amplitude_mA=1", "--params", "nosuch"], "no parameter file 'nosuch'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "r.csv"
    rc = run("simulate", *args, "--output", str(out))
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert err.startswith("jaxsv: error:") and message in err and "\n" not in err


def test_blocked_port_currents_cluster_at_the_null():
    """Pressure and leakage curves: the grid is ~15x finer at the null than evenly spaced, symmetric, ends kept."""
    from jaxsv.cli.static import null_clustered

    x = null_clustered(-1e-5, 8e-3, 41)
    even = 2 * 8e-3 / 40
    assert x[0] == pytest.approx(-1e-5 - 8e-3) and x[-1] == pytest.approx(-1e-5 + 8e-3) and x[20] == pytest.approx(-1e-5)
    assert np.all(np.diff(x) > 0) and np.diff(x)[19] < even / 12 and np.diff(x)[0] > even


def test_listings(capsys):
    assert run("faults") == 0 and "nozzle_clog_left" in capsys.readouterr().out
    assert run("params") == 0 and "moog31" in capsys.readouterr().out
    assert run("params", "moog31") == 0
    lines = {line.split()[0]: line.split()[1:3] for line in capsys.readouterr().out.splitlines()[1:]}
    assert "spool.Mv" in lines
    assert lines["pilot.xf0"][1] == "um" and 25 < float(lines["pilot.xf0"][0]) < 35  # bench units, not 2.9e-05 m
    assert lines["supply.pressure"] == ["20.6843", "MPa"]
    assert run("params", "ddv") == 0  # array parameters (one per coil) list every entry
    rows = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines()[1:]}
    assert rows["coils.R_c"][:5] == ["24", "24", "24", "24", "ohm"] and rows["coils.i_max"][:2] == ["125", "mA"]


def test_console_script_help_and_clean_error(tmp_path):
    """Through a real process: --help explains, and an error is one line without traceback."""
    help_ = subprocess.run([sys.executable, "-m", "jaxsv.cli", "simulate", "--help"], capture_output=True, text=True)
    assert help_.returncode == 0 and "--fault NAME=MAGNITUDE" in help_.stdout and "step:amplitude_mA=5" in help_.stdout
    bad = subprocess.run([sys.executable, "-m", "jaxsv.cli", "simulate", "--input", "step:amplitude_mA=1", "--params",
                          str(tmp_path / "missing.toml"), "--output", str(tmp_path / "o.csv")], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and bad.stderr.count("\n") == 1
