"""The command line: outputs with units, helpful errors, and never a lost file."""

import subprocess
import sys

import numpy as np
import pytest

from jaxsv import cli, units


def run(*args):
    return cli.main(list(args))


def test_simulate_writes_csv_with_units_and_png(tmp_path, capsys):
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    rc = run("simulate", "--params", "moog31", "--drive", "current", "--input", "step:amplitude_mA=5",
             "--duration-ms", "20", "--samples", "51", "--output", str(out), "--plot", str(png))
    assert rc == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "x_v_mm" in header and "Q_L_L_min" in header and "current_mA" in header
    for col in header:
        assert units.split_header(col)[1] != "1" or col in ("torque_motor_N_m",), col
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (51, len(header))
    np.testing.assert_allclose(data[-1, header.index("current_mA")], 5.0)
    assert 0.14 < data[-1, header.index("x_v_mm")] < 0.16
    assert png.stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


def test_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("precious")
    rc = run("simulate", "--input", "step:amplitude_V=1", "--output", str(out))
    assert rc == 2 and out.read_text() == "precious"
    assert "refusing to overwrite" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--input", "step:amplitude_mA=1"], "measures A, expected a unit of V"),
        (["--input", "step:amplitude_V=1", "--fault", "nozle=0.1"], "unknown fault 'nozle'"),
        (["--input", "step:amplitude_V=1", "--fault", "nozzle_clog_left=150%"], "outside its range"),
        (["--input", "step:amplitude_V=1", "--params", "nosuch"], "no parameter file 'nosuch'"),
        (["--input", "step:amplitude_V=1", "--duration-ms", "-5"], "--duration-ms must be > 0"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "r.csv"
    rc = run("simulate", *args, "--output", str(out))
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert err.startswith("jaxsv: error:") and message in err and "\n" not in err


def test_listings(capsys):
    assert run("faults") == 0 and "nozzle_clog_left" in capsys.readouterr().out
    assert run("params") == 0 and "moog31" in capsys.readouterr().out
    assert run("params", "moog31") == 0
    assert "spool.Mv" in capsys.readouterr().out


def test_console_script_help_and_clean_error(tmp_path):
    """Through a real process: --help explains, and an error is one line without traceback."""
    help_ = subprocess.run([sys.executable, "-m", "jaxsv.cli", "simulate", "--help"], capture_output=True, text=True)
    assert help_.returncode == 0 and "--fault NAME=MAGNITUDE" in help_.stdout and "step:amplitude_mA=5" in help_.stdout
    bad = subprocess.run([sys.executable, "-m", "jaxsv.cli", "simulate", "--input", "step:amplitude_V=1", "--params",
                          str(tmp_path / "missing.toml"), "--output", str(tmp_path / "o.csv")], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and bad.stderr.count("\n") == 1
