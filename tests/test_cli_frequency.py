"""``jaxsv bode`` and ``jaxsv envelope``."""

from types import SimpleNamespace

import jax.numpy as jnp
import numpy as np
import pytest

from jaxsv import cli
from jaxsv.analysis.linear import StateSpace
from jaxsv.cli.frequency import _crossings, _margins

pytestmark = pytest.mark.slow  # bode and envelope commands end to end: compile-heavy (about 70 s): outside the fast tier


def test_bode_writes_csv_and_reports_the_bandwidths(tmp_path, capsys):
    out, png = tmp_path / "b.csv", tmp_path / "b.png"
    assert cli.main(["bode", "--params", "moog31", "--points", "60", "--output", str(out), "--plot", str(png)]) == 0
    text, err = capsys.readouterr()
    assert "-3 dB bandwidth" in text and "modes" in text and "compiling" in err
    assert "at the operating point current = 0 mA" in text and "mm/mA" in text
    # the current-driven valve's magnitude dips below -3 dB and comes back: every crossing is named
    line = next(x for x in text.splitlines() if "crosses -3 dB at" in x)
    assert len(line.split(" at ")[1].split(" Hz")[0].split(", ")) == 3
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["freq_Hz", "magnitude_dB", "phase_deg", "gain_m_A"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (60, 4) and abs(data[0, 1]) < 0.01 and data[-1, 2] < -90
    assert png.stat().st_size > 10_000


def test_bode_refuses_a_singular_and_warns_of_an_unstable_linearisation(tmp_path, capsys):
    """A broken feedback spring has no steady-state gain (exit 1, as 'jaxsv datasheet'); 125 x the
    rated current is an unstable operating point (a warning, the data still written).

    Without the spring the spool's steady states are a near-continuum (the Jacobian's smallest
    eigenvalue 1e-9 of its largest): whether Newton's steps along it meet their tolerance within
    their cap is decided by rounding (measured: with the orifice laws' fourth roots written as
    powers, after 60 of its 64 steps; as two square roots, not within 256, at a residual of
    1e-14). Either way the command refuses, naming the missing restoring force, and writes
    nothing."""
    out = tmp_path / "b.csv"
    assert cli.main(["bode", "--fault", "feedback_spring_loss=1", "--points", "60", "--output", str(out)]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    singular = last.startswith("jaxsv: error: the linearisation at current = 0 mA is singular") and "feedback spring" in last
    no_steady_state = last.startswith("jaxsv: error: no steady state found") and "without a feedback spring" in last
    assert (singular or no_steady_state) and not out.exists(), last
    assert cli.main(["bode", "--at", "1000", "--points", "60", "--output", str(out)]) == 0
    text, err = capsys.readouterr()
    assert "current = 1000 mA is 125 x the rated current" in err and "is unstable (mode" in err
    assert "at the operating point current = 1000 mA" in text and out.exists()


@pytest.mark.parametrize("controller", ["P", "PID"])
def test_margins_of_a_known_loop(controller):
    """Plant G = k / (s (s/a + 1)^2) (ram integrator, two lags) in the loop of seed 000 eq. 14:
    margins from the closed loop T = e_p/V_ref against those of L = K_p C G computed directly."""
    k, a = 300.0, 2 * np.pi * 80.0
    c = SimpleNamespace(K_p=2.0, K_i=2.0, K_I=5.0, K_D=1e-3, tau_D=2e-4)
    f = np.logspace(-1, 4, 4000)
    s = 2j * np.pi * f
    G = k / (s * (s / a + 1) ** 2)
    C = (1 + c.K_I / s + c.K_D * s / (1 + c.tau_D * s)) if controller == "PID" else 1.0
    R = (1 + c.K_I / s) if controller == "PID" else 1.0
    T = c.K_i * R * G / (1 + c.K_p * C * G)
    ss = _closed_loop_ss(k, a, c, controller)  # a realisation of the closed loop, checked against T
    np.testing.assert_allclose(np.asarray(_response(ss, f)), T, rtol=1e-8)
    L = c.K_p * C * G
    mag, ph = 20 * np.log10(np.abs(L)), np.rad2deg(np.unwrap(np.angle(L)))
    f180, fc = _crossings(f, ph, -180.0)[0], _crossings(f, mag, 0.0)[0]
    (gm, g_at), (pm, p_at) = _margins(SimpleNamespace(controller=controller), SimpleNamespace(controller=c), ss, f)
    assert g_at == pytest.approx(f180, rel=1e-3) and p_at == pytest.approx(fc, rel=1e-3)
    assert gm == pytest.approx(-np.interp(np.log(f180), np.log(f), mag), abs=0.02)
    assert pm == pytest.approx(180 + np.interp(np.log(fc), np.log(f), ph), abs=0.05)
    assert 3 < gm < 40 and 10 < pm < 90  # a sensible, stable loop


def _response(ss, f):
    from jaxsv.analysis import frequency_response

    return frequency_response(ss, f, "reference", "e_p")


def _closed_loop_ss(k, a, c, controller):
    """States: x1 = e_p, x2 = x1', x3 = x2' of G = k a^2 / (s (s + a)^2); PID: z (integral of e)
    and y_d (the filtered -K_p e_p)."""
    n = 5 if controller == "PID" else 3
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[0, 1], A[1, 2] = 1.0, 1.0
    A[2, 1], A[2, 2] = -a * a, -2 * a
    ka = k * a * a
    # e = K_i V - K_p x1; e_g = e (+ K_I z + K_D (-K_p x1 - y_d) / tau_D); x3' += ka e_g
    A[2, 0] += -ka * c.K_p
    B[2, 0] += ka * c.K_i
    if controller == "PID":
        A[3, 0], B[3, 0] = -c.K_p, c.K_i  # z' = e
        A[4, 0], A[4, 4] = -c.K_p / c.tau_D, -1.0 / c.tau_D  # y_d' = (-K_p x1 - y_d) / tau_D
        A[2, 3] += ka * c.K_I
        A[2, 0] += ka * c.K_D * (-c.K_p) / c.tau_D
        A[2, 4] += -ka * c.K_D / c.tau_D
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return StateSpace(jnp.asarray(A), jnp.asarray(B), jnp.asarray(C), jnp.zeros((1, 1)), jnp.ones(n),
                      tuple(f"x{i}" for i in range(n)), ("reference",), ("e_p",), ("V",), ("V",))


def test_envelope_over_a_small_grid(tmp_path, capsys):
    out, pts, png = tmp_path / "e.csv", tmp_path / "p.csv", tmp_path / "e.png"
    rc = cli.main(["envelope", "--temperature-C", "-10:80:2", "--supply-pressure-MPa", "10:20:2", "--points", "40",
                   "--output", str(out), "--points-output", str(pts), "--plot", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "oil temperature -10 to 80 C (2), supply pressure 10 to 20 MPa (2): 4/4 points solved" in text
    assert png.stat().st_size > 10_000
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
