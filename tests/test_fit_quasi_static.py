"""Quasi-static sweeps fitted in time order (identification.sweeps): the sensor lag against
scipy, the friction play, the friction's current offset against a simulated sweep, and the fit
of a made blocked-port sweep (load pressure, and leakage through a 1.5 s flow meter) on the
command line, against a steady-state-only fit of the same file (issue 15, item 8)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

import jaxsv
from identification.experiments import shared_models
from identification.readers import write_bench_csv
from identification.sweeps import SweepExperiment, friction_offset, play
from jaxsv import cli, family
from jaxsv import parameters as P
from jaxsv.analysis.static_curves import steady_states
from jaxsv.components.sensors import first_order_lag

pytestmark = pytest.mark.slow  # two fits and a friction simulation: compile-heavy

TRUTH = {"torque_motor.M0": 150.0, "spool.F_coulomb": 2.0}  # moog31 has 139.3 A and a free spool
TAU = 1.5  # s, the flow meter's lag on the leakage


def run(*args):
    return cli.main([str(a) for a in args])


@pytest.mark.parametrize("tau", [0.004, 1.5, 60.0])
def test_first_order_lag_is_scipy_lsim_with_linear_input(tau):
    t = np.linspace(0.0, 10.0, 301)
    u = np.sin(t) + 0.3 * np.sign(np.sin(3 * t))
    ref = scipy.signal.lsim(([[-1 / tau]], [[1 / tau]], [[1.0]], [[0.0]]), u, t, X0=[u[0]], interp=True)[1]
    np.testing.assert_allclose(np.asarray(first_order_lag(t, u, tau)), ref, rtol=0, atol=1e-12)
    # d y / d tau against a central difference
    g = jax.grad(lambda s: first_order_lag(t, u, s)[150])(tau)
    fd = (first_order_lag(t, u, tau * (1 + 1e-6))[150] - first_order_lag(t, u, tau * (1 - 1e-6))[150]) / (2e-6 * tau)
    assert float(g) == pytest.approx(float(fd), rel=1e-5, abs=1e-12)


def test_play_follows_a_triangle_a_half_width_behind_and_waits_out_a_reversal():
    t = np.linspace(0.0, 4.0, 401)
    i = 1e-3 * (1 - np.abs(t - 2.0))  # -1 mA -> 1 mA -> -1 mA at 1 mA/s
    h = 0.1e-3
    out = np.asarray(play(jnp.asarray(i), h))
    rising = (t > 1.2) & (t < 1.95)
    np.testing.assert_allclose(out[rising], i[rising] - h, atol=1e-15)
    falling = t > 2.25
    np.testing.assert_allclose(out[falling], i[falling] + h, atol=1e-15)
    stuck = (t > 2.0) & (t < 2.19)  # after the reversal the current must move 2 h before the output does
    np.testing.assert_allclose(out[stuck], 1e-3 - h, atol=1e-15)


def test_outputs_of_one_recording_share_its_steady_states(moog31):
    """A sweep's pressure and its lagged leakage are one model evaluation in a fit (the same
    currents through the same play); another recording's currents are another."""
    blocked = family.get_family(moog31).bench_systems()[1]
    t = np.linspace(0.0, 4.0, 41)
    i = 1e-3 * (1 - np.abs(t - 2.0))
    pressure = SweepExperiment(blocked, "current", "P_L", t, i, 1e6 * i, 1e5, name="pressure")
    leakage = SweepExperiment(blocked, "current", "Q_supply", t, i, np.full(41, 1e-5), 1e-7, lagged=True, tau=1.0,
                              name="leakage")
    other = SweepExperiment(blocked, "current", "P_L", t, 0.5 * i, 5e5 * i, 1e5, name="other recording")
    assert shared_models([pressure, leakage, other]) == ((0, 0), (0, 0), (2, 2))  # sweeps pool with no other
    assert shared_models([leakage, pressure]) == ((0, 0), (0, 0))


def test_friction_offset_is_what_a_simulated_sliding_spool_lags(moog31):
    """The play's half-width ``h = F_c |dx_v/dF / dx_v/di|`` against jaxsv.simulate: on a current
    ramp from the null the spool with 2 N of friction (its smoothing velocity 300 times below
    the spool's) runs behind the frictionless one by ``h`` of current (measured: 0.1302 against
    0.1303 mA)."""
    from jaxsv.analysis import operating_point
    from jaxsv.signals import Ramp
    from jaxsv.simulate import SolverSettings, simulate

    noload = family.get_family(moog31).bench_systems()[0]
    p = P.replace(P.replace(moog31, "spool.F_coulomb", 2.0), "spool.v_friction", 2e-6)
    h = 2.0 * float(friction_offset(noload, p, "current"))
    rate, t = 20e-3, jnp.linspace(0.0, 0.1, 11)  # A/s: the spool slides at 0.6 mm/s
    x0 = operating_point(noload, p, 0.0).x
    x_v = {F: np.asarray(simulate(noload, P.replace(p, "spool.F_coulomb", F), {"current": Ramp(rate, 0.0, 1.0)}, t, x0=x0,
                                  settings=SolverSettings(solver="kvaerno5", max_steps=100_000))["x_v"]) for F in (0.0, 2.0)}
    per_ampere = (x_v[0.0][-1] - x_v[0.0][-2]) / (rate * float(t[1]))
    behind = (x_v[0.0][2:] - x_v[2.0][2:]) / per_ampere
    np.testing.assert_allclose(behind, h, rtol=0.01)


@pytest.fixture(scope="module")
def made_sweep(tmp_path_factory):
    """A blocked-port sweep as a bench records it: two +-2 mA triangles of 20 s, load pressure
    (1 bar noise, 2 bar steps) and total leakage through a flow meter of 1.5 s lag (0.005 L/min
    noise, 0.01 L/min steps): steady states through the friction play at the truth, the lag by scipy."""
    p = jaxsv.load_params("moog31")
    for name, value in TRUTH.items():
        p = P.replace(p, name, value)
    blocked = family.get_family(p).bench_systems()[1]
    t = np.linspace(0.0, 40.0, 401)
    i = 2e-3 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * t / 20.0))
    h = float(friction_offset(blocked, p, "current")) * TRUTH["spool.F_coulomb"]
    model = steady_states(blocked, p, play(jnp.asarray(i), h))  # the steady states through the friction play
    leak = scipy.signal.lsim(([[-1 / TAU]], [[1 / TAU]], [[1.0]], [[0.0]]), np.asarray(model["Q_supply"]) * 6e4, t,
                             X0=[float(model["Q_supply"][0]) * 6e4], interp=True)[1]
    rng = np.random.default_rng(15)
    folder = tmp_path_factory.mktemp("sweep")
    path = write_bench_csv(folder / "pressure_sweep.csv", {
        "time (s)": t, "current (mA)": np.round(i * 1e3, 3),
        "load pressure (bar)": np.round((np.asarray(model["P_L"]) / 1e5 + rng.normal(0, 1.0, t.size)) / 2) * 2,
        "leakage (L/min)": np.round((leak + rng.normal(0, 0.005, t.size)) / 0.01) * 0.01})
    return path


NOISE = ("--noise", "load_pressure=1.155bar", "--noise", "leakage=0.0058L/min")  # sqrt(noise^2 + step^2 / 12)


@pytest.fixture(scope="module")
def quasi_static_fit(made_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "fit"
    rc = run("fit", made_sweep, "--kind", "quasi-static", "--ports", "blocked", "--free", ",".join(TRUTH),
             "--sensor-lag", "leakage=1s", *NOISE, "--out", out, "--quiet")
    return rc, out


def test_quasi_static_fit_recovers_friction_lag_and_gain(quasi_static_fit, capsys):
    rc, out = quasi_static_fit
    text = (out / "report.txt").read_text()
    assert rc == 0, text
    report = json.loads((out / "report.json").read_text())
    truth = {**TRUTH, "sensor_lag.tau": TAU}
    assert set(report["parameters"]) == set(truth)
    for name, true in truth.items():
        d = report["parameters"][name]
        assert d["ci95"][0] <= true <= d["ci95"][1], (name, true, d)
    assert 0.7 < report["chi2"] / report["dof"] < 1.3
    assert report["sensor_lag"]["tau"] == pytest.approx(report["parameters"]["sensor_lag.tau"]["estimate"])
    play_ = next(iter(report["friction_play"].values()))
    assert play_["half_width"] == pytest.approx(play_["per_newton"] * report["parameters"]["spool.F_coulomb"]["estimate"])
    assert "hysteresis width (friction play)" in text and "mA per N of spool friction" in text
    assert "sensor lag (the bench instrument's, not saved in the parameter file): tau = 1.5" in text
    fitted_text = (out / "fitted.toml").read_text()
    assert "sensor_lag" not in fitted_text  # the bench's flow meter is no valve part
    fitted = jaxsv.load_params(out / "fitted.toml")
    assert float(fitted.spool.F_coulomb) == pytest.approx(report["parameters"]["spool.F_coulomb"]["estimate"], rel=1e-6)


@pytest.mark.extended  # a second fit (the bias shown); the default run checks the quasi-static fit itself
def test_a_steady_state_fit_of_the_same_file_loses_the_pressure_gain(made_sweep, quasi_static_fit, tmp_path):
    """Issue 15 item 8: steady states through both branches of a loop wider than the pressure
    curve's steep null region: the fit flattens the curve (the gain through M0 falls by a third
    here) and misses the data by tens of noise levels."""
    out = tmp_path / "steady"
    rc = run("fit", made_sweep, "--kind", "static", "--ports", "blocked", "--curve", "current:load_pressure",
             "--free", "torque_motor.M0", NOISE[0], NOISE[1], "--out", out, "--quiet")
    steady = json.loads((out / "report.json").read_text())
    assert rc == 3 and steady["chi2"] / steady["dof"] > 100
    m0 = steady["parameters"]["torque_motor.M0"]
    assert m0["ci95"][1] < 0.8 * TRUTH["torque_motor.M0"]
    swept = json.loads((quasi_static_fit[1] / "report.json").read_text())["parameters"]["torque_motor.M0"]
    assert abs(swept["estimate"] / TRUTH["torque_motor.M0"] - 1) < 0.01


def test_sensor_lag_refusals_name_the_option(made_sweep, tmp_path, capsys):
    common = ("--ports", "blocked", "--free", "spool.F_coulomb", "--quiet")
    assert run("fit", made_sweep, "--kind", "quasi-static", *common, "--sensor-lag", "flow", "--out", tmp_path / "a") == 2
    assert "--sensor-lag flow: no flow column" in capsys.readouterr().err
    assert run("fit", made_sweep, "--kind", "quasi-static", *common, "--sensor-lag", "leakage=2bar", "--out", tmp_path / "b") == 2
    assert "the start is a time constant" in capsys.readouterr().err
    assert run("fit", made_sweep, "--kind", "static", *common, "--curve", "current:load_pressure", "--sensor-lag", "leakage",
               "--out", tmp_path / "c") == 2
    assert "--sensor-lag: only with --kind quasi-static" in capsys.readouterr().err
    assert not any((tmp_path / d).exists() for d in "abc")
