"""What the family interface offers beyond the conformance suite, shown on the toy family:
a loop of custom parts with their own states, valve-internal free integrators, indexed
parameters through files, fits and faults, discrete failures and combinations in a diagnosis,
the CLI on a family it was not written for."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import toy_family as tf

import jaxsv
from identification.diagnosis import diagnose
from identification.experiments import StaticCurveExperiment
from jaxsv import cli
from jaxsv import parameters as P
from jaxsv.analysis import operating_point
from jaxsv.analysis import static as st
from jaxsv.parts import AbstractController, AbstractSensor, State

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')


class PositionSensor(AbstractSensor):
    """An ideal position transducer ``y = G x`` [V] (no states)."""

    gain: float = eqx.field(static=True, default=1e4)  # V/m

    measures = ("x",)
    output_units = {"y": "V"}

    @property
    def states(self):
        return {}

    def scales(self, p, env):
        return {}

    def rest(self, p, env):
        return {}

    def derivatives(self, s, measured, p):
        return {}, {"y": self.gain * measured["x"]}


class TwoCoilPI(AbstractController):
    """A PI position controller driving both coil voltages alike from one integral state (two
    integrators of one error would leave a continuum of steady states)."""

    kp: float = eqx.field(static=True, default=2.0)  # V/V
    ki: float = eqx.field(static=True, default=50.0)  # 1/s

    input_units = {"y_ref": "V"}
    measurement_units = {"y": "V"}
    output_units = {"voltage_1": "V", "voltage_2": "V"}

    @property
    def states(self):
        return {"z": State("V s")}

    def scales(self, p, env):
        return {"z": 1e-2}

    def rest(self, p, env):
        return {"z": 0.0}

    def derivatives(self, s, u, measured, p):
        e = u["y_ref"] - measured["y"]
        v = self.kp * e + self.ki * s["z"]
        return {"z": e}, {"voltage_1": v, "voltage_2": v}


@pytest.fixture(scope="module")
def p():
    return tf.toy_params()


def test_loop_of_custom_parts_holds_its_free_integrator_and_has_no_steady_error(p):
    """Without the spring the positioner integrates; the loop holds it (not a free integrator),
    and with integral action the steady position equals the reference exactly."""
    loop = jaxsv.ClosedLoop(tf.ToyValve(spring=False), jaxsv.PressureLoad(), PositionSensor(), TwoCoilPI())
    assert loop.state_names == ("i[0]", "i[1]", "x", "z")
    assert loop.input_names == ("y_ref", "load_pressure") and loop.free_integrators == ()
    assert jaxsv.OpenLoop(tf.ToyValve(spring=False)).free_integrators == ("x",)
    r = jaxsv.simulate(loop, p, {"y_ref": jaxsv.signals.Step(1.0, start=1e-3)}, jnp.linspace(0.0, 0.5, 51))
    np.testing.assert_allclose(r["x"][-1], 1e-4, rtol=1e-3)
    # the array state's columns: equal coils, equal voltages, equal currents to the solver's
    # tolerance (atol 1e-8 of the 20 mA scale; the explicit solver works at the stability limit
    # of the 1 ms coil mode, where round-off in the coils' difference grows to that level)
    assert r["i"].shape == (51, 2)
    np.testing.assert_allclose(r["i"][:, 0], r["i[1]"], rtol=0, atol=1e-7 * 0.02)
    op = operating_point(loop, p, {"y_ref": 1.0}, x0=r.states[-1])
    np.testing.assert_allclose(op["x"], 1e-4, rtol=1e-9)
    # no spring: the steady force, and so the coil voltage the integral state carries, is zero
    np.testing.assert_allclose(op.x[jnp.array([0, 1, 3])], 0.0, atol=1e-9)


def test_loop_wiring_errors_name_what_does_not_match():
    with pytest.raises(ValueError, match="needs the drive channel 'voltage'"):
        jaxsv.ClosedLoop(tf.ToyValve(), jaxsv.PressureLoad(), PositionSensor(), jaxsv.components.Proportional(measurement="y"))
    with pytest.raises(ValueError, match="needs the signal 'e_p'"):
        jaxsv.ClosedLoop(tf.ToyValve(), jaxsv.PressureLoad(), PositionSensor(), jaxsv.components.Proportional())
    with pytest.raises(ValueError, match="measures \\['x_p'\\]"):
        jaxsv.ClosedLoop(tf.ToyValve(), jaxsv.PressureLoad(), jaxsv.components.LVDTSensor(), TwoCoilPI())
    with pytest.raises(ValueError, match="left unconnected"):
        jaxsv.OpenLoop(tf.ToyValve(), jaxsv.BlockedPorts(("A",)))


def test_static_continuation_holds_a_valve_internal_free_integrator(p):
    """Open loop without the spring: the steady flow curve holds the positioner at rest (x = 0,
    no flow) for every command, as the operating point does."""
    valve = jaxsv.parts.CommandedValve(tf.ToyValve("current", spring=False), jaxsv.get_family(p).bench.channels)
    no_load = jaxsv.family.bench_systems(valve)[0]
    assert no_load.free_integrators == ("x",)
    c = st.flow_curve(no_load, p, jnp.linspace(-0.02, 0.02, 3))
    assert bool(jnp.all(c.ok))
    np.testing.assert_allclose(c["x_v"], 0.0, atol=1e-15)
    np.testing.assert_allclose(operating_point(no_load, p, {"current": 0.02})["x"], 0.0, atol=1e-15)


def test_indexed_parameters_through_files_and_the_cli(p, tmp_path, capsys):
    q = P.replace(p, "coil.R[1]", 120.0)
    path = jaxsv.save_params(q, tmp_path / "toy.toml", sources={"coil.R": "measured"})
    back = jaxsv.load_params(path)
    np.testing.assert_array_equal(np.asarray(back.coil.R), [100.0, 120.0])
    assert P.scalar_names(back)[P.scalar_names(back).index("coil.R[1]")] == "coil.R[1]"
    out = tmp_path / "step.csv"
    assert cli.main(["simulate", "--params", str(path), "--drive", "current", "--input", "step:amplitude_mA=10,start_ms=1",
                     "--duration-ms", "50", "--samples", "11", "--output", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    x = data[:, header.index("x_v_mm")]
    np.testing.assert_allclose(x[-1], 0.1, rtol=2e-2)  # 2 K i / k = 2 * 1 N/A * 10 mA / 200 N/m, 5 time constants in
    capsys.readouterr()
    assert cli.main(["simulate", "--params", str(path), "--input", "step:amplitude_V=1", "--output", str(tmp_path / "v.csv")]) == 2
    err = capsys.readouterr().err
    assert "expected a unit of A" in err and "--drive voltage" in err
    # the voltage-driven toy valve has a channel per coil: the CLI drives one command and says so
    assert cli.main(["simulate", "--params", str(path), "--drive", "voltage", "--input", "step:amplitude_V=1",
                     "--output", str(tmp_path / "v.csv")]) == 2
    assert "drives one" in capsys.readouterr().err


def test_discrete_coil_cut_is_evaluated_at_its_end_and_the_coils_cannot_be_told_apart(p):
    """Coil 1 cut: the bench drives both coils alike, so 'coil 1 cut' and 'coil 2 cut' explain
    the data equally (the diagnosis cannot tell the coils apart); each is evaluated at its end
    value (no magnitude fitted), both cut together explain it worse, and edge clogging, which
    leaves the positioner alone, worse still. Both coils weakened by half (a continuous fault on
    the whole array coil.K) fits as well, but pays for its fitted magnitude."""
    fam = jaxsv.get_family(p)
    no_load = fam.bench_systems()[0]
    x = jnp.linspace(-0.02, 0.02, 5)
    cut = jaxsv.apply_fault(p, "coil_cut_1", 1.0)
    c = st.flow_curve(no_load, cut, x)
    exps = [StaticCurveExperiment(no_load, "current", out, x, c[out], jnp.full(5, 1e-3 * float(jnp.max(jnp.abs(c[out])))))
            for out in ("x_v", "Q_L")]
    d = diagnose(no_load, p, exps, faults=["coil_cut_1", "coil_cut_2", "edge_clog", "coils_weak"],
                 pairs=[("coil_cut_1", "coil_cut_2")])
    top = {h.faults for h in d.hypotheses[:2]}
    assert top == {("coil_cut_1",), ("coil_cut_2",)}
    h1, h2 = d.hypotheses[:2]
    np.testing.assert_allclose(h1.chi2, h2.chi2, rtol=1e-9, atol=1e-9)
    assert h1.chi2 < 1e-6 and h1.bic == pytest.approx(h1.chi2)  # nothing fitted, no penalty
    e = h1.estimates[0]
    assert e.magnitude == 1.0 and e.std_error == 0.0 and "discrete" in e.text()
    both = d.get("coil_cut_1 + coil_cut_2")
    assert both.chi2 > 1e3 and d.get("edge_clog").chi2 > 1e3
    weak = d.get("coils_weak")
    np.testing.assert_allclose(weak.estimates[0].magnitude, 0.5, rtol=1e-4)
    assert weak.chi2 < 1e-3 and weak.bic > h1.bic + 1.0  # as good a fit, one fitted magnitude more
