"""Joint static fits of the files a bench engineer brings (made here from a known valve): a
flow curve, a blocked-port pressure curve, an internal-leakage curve and flow against the valve
pressure drop at rated current, fitted in one run with shared physical parameters, a fitted
tare and a detected polarity; and the geometry constraints a fit enforces."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv import cli
from jaxsv import parameters as P
from jaxsv.analysis import flow_curve, pressure_curve
from jaxsv.analysis.static_curves import steady_states
from jaxsv.family import bench_systems, get_family

pytestmark = pytest.mark.slow  # one joint fit of four curves: ~1 min to compile and run

PSI = 6894.757293168
TRUTH = {"ports.w": 0.0105, "ports.c_r": 2.6e-6}  # the made valve: moog31 with a narrower port, a wider clearance
NOISE = {"flow": 0.02 / 6e4, "load_pressure": 0.05e6, "leakage": 0.005 / 6e4}  # SI, 1 sigma
TARE_FLOW = 0.3 / 6e4  # the flow meter of the flow-curve bench reads 0.3 L/min high


def _write(path, header, *columns):
    path.write_text("\t".join(header) + "\n" + "".join("\t".join(f"{v:.6g}" for v in row) + "\n" for row in zip(*columns)))
    return path


def make_files(folder):
    """The four bench files of the made valve, with noise of :data:`NOISE`: flow (its meter
    reading TARE_FLOW high), pressure (its transducer wired the other way round), leakage, and
    flow against the valve pressure drop (psi) at 8 mA."""
    rng = np.random.default_rng(15)
    p = jaxsv.load_params("moog31")
    for n, v in TRUTH.items():
        p = P.replace(p, n, v)
    open_, blocked = bench_systems(get_family(p).bench_valve())
    i = np.linspace(-8e-3, 8e-3, 9)
    q = np.asarray(flow_curve(open_, p, jnp.asarray(i))["Q_L"]) + TARE_FLOW + NOISE["flow"] * rng.standard_normal(i.size)
    flow = _write(folder / "flow.txt", ["Current (mA)", "Flow (L/min)"], i * 1e3, q * 6e4)
    ip = np.linspace(-0.3e-3, 0.3e-3, 7)
    pl = np.asarray(pressure_curve(blocked, p, jnp.asarray(ip))["P_L"]) + NOISE["load_pressure"] * rng.standard_normal(ip.size)
    pressure = _write(folder / "pressure.txt", ["Current (mA)", "Load pressure (MPa)"], ip * 1e3, -pl / 1e6)
    il = np.array([-8, -3, -1, -0.5, -0.2, 0, 0.2, 0.5, 1, 3, 8]) * 1e-3
    leak = np.asarray(pressure_curve(blocked, p, jnp.asarray(il))["Q_supply"]) + NOISE["leakage"] * rng.standard_normal(il.size)
    leakage = _write(folder / "leakage.txt", ["Current (mA)", "Internal leakage (L/min)"], il * 1e3, leak * 6e4)
    dp = np.linspace(500, 3000, 6) * PSI
    ps = float(P.get(p, "supply.pressure"))
    qd = np.asarray(steady_states(open_, p, jnp.full(dp.size, 8e-3), inputs={"load_pressure": jnp.asarray(ps - dp)})["Q_L"])
    qd = qd + NOISE["flow"] * rng.standard_normal(dp.size)
    drop = _write(folder / "flow_dp.txt", ["Current (mA)", "Valve pressure drop (psi)", "Flow (L/min)"],
                  np.full(dp.size, 8.0), dp / PSI, qd * 6e4)
    return flow, pressure, leakage, drop


@pytest.fixture(scope="module")
def joint(tmp_path_factory):
    """One joint fit of the four files (shared by the tests): ``(status, report text, report.json, out)``."""
    folder = tmp_path_factory.mktemp("joint")
    flow, pressure, leakage, drop = make_files(folder)
    out = folder / "fit"
    status = cli.main(["fit", f"{flow}@tare=fit", f"{pressure}@polarity=auto", str(leakage), str(drop), "--kind", "static",
                       "--free", "ports.w,ports.c_r", "--noise", "flow=0.02L/min", "--noise", "load_pressure=0.05MPa",
                       "--noise", "leakage=0.005L/min", "--out", str(out), "--quiet"])
    return status, (out / "report.txt").read_text(), json.loads((out / "report.json").read_text()), out


def test_a_joint_fit_of_four_files_recovers_the_made_valve_within_its_intervals(joint):
    status, text, rep, out = joint
    assert status == 0, text
    for n, v in TRUTH.items():
        lo, hi = rep["parameters"][n]["ci95"]
        assert lo <= v <= hi, (n, v, lo, hi)
    tare = rep["nuisance"]["tare of flow in flow.txt"]
    assert tare["ci95"][0] <= TARE_FLOW <= tare["ci95"][1] and set(rep["parameters"]) == set(TRUTH)
    assert len(rep["correlation"]) == 2
    assert 0.5 < rep["chi2"] / rep["dof"] < 2.0
    sources = jaxsv.read_param_file(out / "fitted.toml").sources
    assert sources["ports.w"].startswith("fitted:") and not any("tare" in k for k in sources)


def test_the_report_shows_each_file_its_polarity_and_its_tare_in_bench_units(joint):
    _, text, rep, _ = joint
    assert "note: polarity of load_pressure in pressure.txt: REVERSED (chosen by the better fit at the start" in text
    assert "tare of flow in flow.txt" in text and "L/min  (nuisance: not in the parameter file)" in text
    for name, q, unit in (("flow.txt", "Q_L", "L/min"), ("pressure.txt", "P_L", "MPa"), ("leakage.txt", "Q_supply", "L/min"),
                          ("flow_dp.txt", "Q_L", "L/min")):
        key = f"{name} [1]"
        assert rep["residual_rms_physical"][key][q]["unit"] == unit
        assert rep["chi2_per_experiment"][key] > 0
        assert f"residual RMS (noise units) {key}:" in text
