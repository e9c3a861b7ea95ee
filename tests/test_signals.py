"""Input signals: closed forms, jit/vmap/grad, the command-line form and sampled data."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsv import signals as S


def test_closed_forms():
    t = jnp.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(S.Step(2.0, start=0.5)(t), np.where(t >= 0.5, 2.0, 0.0))
    np.testing.assert_allclose(S.Ramp(3.0, start=0.2, stop=0.6)(t), 3.0 * np.clip(t - 0.2, 0, 0.4))
    np.testing.assert_allclose(S.Sine(1.5, 4.0, phase=0.3)(t), 1.5 * np.sin(2 * np.pi * 4.0 * t + 0.3))
    np.testing.assert_allclose(S.Constant(7.0)(t), 7.0)
    np.testing.assert_allclose((S.Step(1.0) + S.Constant(2.0))(t), 3.0)
    smooth = S.Step(1.0, start=0.2, rise_time=0.2)
    assert float(smooth(0.2)) == 0.0 and float(smooth(0.3)) == pytest.approx(0.5) and float(smooth(0.4)) == 1.0


def test_chirps_sweep_their_frequency():
    lin = S.Chirp(1.0, 10.0, 110.0, 2.0)
    log = S.Chirp(1.0, 10.0, 1000.0, 2.0, method="log")
    # instantaneous frequency = d(phase)/dt / 2 pi
    for c in (lin, log):
        for t in (0.3, 1.1, 1.9):
            f = jax.grad(lambda s: c._phase(s))(t) / (2 * np.pi)
            np.testing.assert_allclose(f, c.frequency(t), rtol=1e-10)
    np.testing.assert_allclose(lin.frequency(1.0), 60.0)
    np.testing.assert_allclose(log.frequency(1.0), 100.0)
    # beyond the sweep it continues at f1, continuously
    np.testing.assert_allclose(lin(2.0 - 1e-9), lin(2.0 + 1e-9), atol=1e-4)


def test_jit_vmap_grad():
    amps = jnp.array([1.0, 2.0, 3.0])
    batch = jax.vmap(lambda a: S.Sine(a, 5.0))(amps)
    np.testing.assert_allclose(jax.vmap(lambda s: s(0.05))(batch), amps * np.sin(2 * np.pi * 0.25))
    assert jax.grad(lambda f: S.Sine(1.0, f)(0.1))(5.0) == pytest.approx(2 * np.pi * 0.1 * np.cos(np.pi))
    g = jax.grad(lambda t0: S.Step(1.0, start=t0, rise_time=0.1)(0.55))(0.5)
    assert g == pytest.approx(-np.pi / 2 * np.sin(np.pi * 0.5) / 0.1)
    assert float(jax.jit(lambda t: S.Chirp(1.0, 1.0, 2.0, 1.0)(t))(0.25)) == pytest.approx(float(S.Chirp(1.0, 1.0, 2.0, 1.0)(0.25)))


def test_sampled_interpolates_and_validates(tmp_path):
    s = S.Sampled([0.0, 1.0, 2.0], [0.0, 10.0, 0.0])
    np.testing.assert_allclose(s(jnp.array([0.5, 1.5, 5.0])), [5.0, 5.0, 0.0])
    with pytest.raises(S.SignalError, match="increase strictly; sample 2"):
        S.Sampled([0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(S.SignalError, match="non-finite"):
        S.Sampled([0.0, 1.0], [0.0, float("nan")])
    f = tmp_path / "in.csv"
    f.write_text("time_ms,current_mA,other\n0,0,x\n1,2.5,y\n2,5,z\n")
    c = S.Sampled.from_csv(f, "current_mA", time_column="time_ms")
    np.testing.assert_allclose(c.times, [0.0, 1e-3, 2e-3])
    np.testing.assert_allclose(c(1.5e-3), 3.75e-3)
    f.write_text("time_s,current_mA\n0,0\n0.1,nan\n")
    with pytest.raises(S.SignalError, match=r"row 3, column 'current_mA'.*not finite"):
        S.Sampled.from_csv(f, "current_mA")
    f.write_text("time_s,current_mA\n0,0\n0.2,1\n0.1,2\n")
    with pytest.raises(S.SignalError, match=r"row 4, column 'time_s': time does not increase"):
        S.Sampled.from_csv(f, "current_mA")
    with pytest.raises(S.SignalError, match="no column 'voltage_V'"):
        S.Sampled.from_csv(f, "voltage_V")


def test_from_spec():
    s = S.from_spec("step:amplitude_mA=5,start_ms=1", "A")
    assert isinstance(s, S.Step) and float(s.amplitude) == pytest.approx(5e-3) and float(s.start) == pytest.approx(1e-3)
    c = S.from_spec("logchirp:amplitude_V=0.1,f0_Hz=1,f1_kHz=1,duration_s=2", "V")
    assert c.method == "log" and float(c.f1) == pytest.approx(1000.0)
    r = S.from_spec("ramp:slope_mA_per_s=10", "A")
    assert float(r.slope) == pytest.approx(1e-2)
    assert float(S.from_spec("sine:amplitude_mV=15,frequency_Hz=20,phase_deg=90", "V").phase) == pytest.approx(np.pi / 2)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("stp:amplitude_mA=1", "unknown kind 'stp'"),
        ("step:amplitude=1", "needs a unit suffix"),
        ("step:amplitude_V=1", "measures V, expected a unit of A"),
        ("step:amp_mA=1", "unknown key 'amp_mA'"),
        ("step:amplitude_mA=abc", "is not a number"),
        ("step:start_ms=1", "missing amplitude"),
        ("step:amplitude_mA", "is not key=value"),
        ("chirp:amplitude_mA=1,f0_Hz=1,f1_Hz=2,duration_s=0", "duration must be > 0"),
    ],
)
def test_from_spec_errors_name_the_culprit(spec, message):
    with pytest.raises(S.SignalError, match=message):
        S.from_spec(spec, "A")


def test_jump_times():
    assert S.Step(1.0, start=0.1).jump_times == (0.1,)
    assert (S.Step(1.0, start=0.1) + S.Ramp(1.0, start=0.2, stop=0.3)).jump_times == (0.1, 0.2, 0.3)
