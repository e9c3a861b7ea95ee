"""``jaxsv bode`` and ``jaxsv envelope``."""

import numpy as np

from jaxsv import cli


def test_bode_writes_csv_and_reports_the_bandwidths(tmp_path, capsys):
    out, png = tmp_path / "b.csv", tmp_path / "b.png"
    assert cli.main(["bode", "--params", "moog31", "--points", "60", "--output", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "-3 dB bandwidth" in text and "modes" in text
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["freq_Hz", "magnitude_dB", "phase_deg", "gain_m_A"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (60, 4) and abs(data[0, 1]) < 0.01 and data[-1, 2] < -90
    assert png.stat().st_size > 10_000


def test_envelope_over_a_small_grid(tmp_path, capsys):
    out, pts = tmp_path / "e.csv", tmp_path / "p.csv"
    rc = cli.main(["envelope", "--temperature-C", "20:80:2", "--supply-MPa", "10:20:2", "--points", "40",
                   "--output", str(out), "--points-output", str(pts)])
    assert rc == 0
    assert "4/4 points solved" in capsys.readouterr().out
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.all(data[:, 1] <= data[:, 2]) and np.all(data[:, 4] <= data[:, 5])  # min <= max, magnitude and phase
    assert np.any(data[:, 2] - data[:, 1] > 0.1)  # the grid spreads the response
    p = np.loadtxt(pts, delimiter=",", skiprows=1)
    assert p.shape == (4, 5) and np.all(p[:, -1] == 1.0)


def test_envelope_errors(tmp_path, capsys):
    assert cli.main(["envelope", "--output", str(tmp_path / "e.csv")]) == 2
    assert "no grid axis" in capsys.readouterr().err
    assert cli.main(["envelope", "--temperature-C", "0:100", "--output", str(tmp_path / "e.csv")]) == 2
    assert "write LO:HI:N" in capsys.readouterr().err
    assert cli.main(["envelope", "--axis", "spool.mass=1:2:2", "--output", str(tmp_path / "e.csv")]) == 2
    assert "unknown parameter 'spool.mass'" in capsys.readouterr().err
    assert cli.main(["bode", "--output-var", "nope", "--output", str(tmp_path / "b.csv")]) == 2
    assert "--output-var 'nope'" in capsys.readouterr().err
