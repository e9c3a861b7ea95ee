"""The bench loop end to end, as an engineer brings a valve that is not `moog31`: a valve sized
from its catalogue (`jaxsv params new`, 25 mA, 2.5 GPM at 1000 psi, 3000 psi supply), its four
static tests exported as a LabVIEW bench writes them (paired "- Plot 0" columns, currents in
engineering notation under an mA header, GPM printed coarser above 1 GPM, a flow meter that
clips, a pressure transducer wired the other way round, a flow meter reading high), one joint
fit of them with a fitted tare, a detected polarity and a current range that leaves out the
clipped plateau, and the fitted valve's datasheet figures against the made truth."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv import cli
from jaxsv import parameters as P
from jaxsv.analysis import flow_curve, pressure_curve
from jaxsv.analysis.datasheet import rated_flow
from jaxsv.analysis.static_curves import steady_states
from jaxsv.analysis.static_figures import leakage, pressure_gain
from jaxsv.family import get_family

pytestmark = pytest.mark.slow  # sizing, one joint fit of four curves, figures: ~2 min to compile and run

PSI = 6894.757293168
GPM = 3.785411784e-3 / 60.0  # m^3/s
I_RATED = 25e-3
CATALOGUE = ["--from", "moog31", "--rated-current", "25mA", "--rated-flow", "2.5gpm@1000psi", "--supply-pressure", "3000psi"]
CHANGE = {"ports.w": 0.92, "ports.c_r": 0.75}  # the made valve: the catalogue's with a narrower port, a tighter clearance
NOISE = {"flow": 0.02 / 6e4, "load_pressure": 0.05e6, "leakage": 0.005 / 6e4}  # SI, 1 sigma
TARE_FLOW = 0.3 / 6e4  # the flow meter of the flow-curve bench reads 0.3 L/min high
CLIP_GPM = 4.0  # its flow meter's full scale


def _eng(amperes) -> str:
    """A current as LabVIEW's engineering notation writes it, in amperes: ``-12.5m``."""
    return "0" if amperes == 0 else f"{amperes * 1e3:.4g}m"


def _gpm(q) -> str:
    """A flow as the bench prints it: 0.1 GPM steps at and above 1 GPM, 0.01 GPM below."""
    v = q / GPM
    return f"{v:.1f}" if abs(v) >= 1.0 else f"{v:.2f}"


def _write(path, header, rows):
    path.write_text("\t".join(header) + "\n" + "".join("\t".join(r) + "\n" for r in rows))
    return path


def make_files(folder, truth):
    """The four bench files of the made valve ``truth`` with the noise of :data:`NOISE`."""
    rng = np.random.default_rng(15)
    open_, blocked = get_family(truth).bench_systems()
    i = np.linspace(-30e-3, 30e-3, 13)
    q = np.asarray(flow_curve(open_, truth, jnp.asarray(i))["Q_L"]) + TARE_FLOW + NOISE["flow"] * rng.standard_normal(i.size)
    q = np.clip(q, -CLIP_GPM * GPM, CLIP_GPM * GPM)  # the meter's plateau
    flow = _write(folder / "flow.txt", ["Current (mA) - Plot 0", "Flow (GPM) - Plot 0"], [(_eng(a), _gpm(b)) for a, b in zip(i, q)])
    ip = np.linspace(-0.9e-3, 0.9e-3, 7)
    pl = np.asarray(pressure_curve(blocked, truth, jnp.asarray(ip))["P_L"]) + NOISE["load_pressure"] * rng.standard_normal(ip.size)
    pressure = _write(folder / "pressure.txt", ["Current (mA) - Plot 0", "Load pressure (psi) - Plot 0"],
                      [(_eng(a), f"{-b / PSI:.1f}") for a, b in zip(ip, pl)])  # wired the other way round
    il = np.array([-25, -10, -3, -1.5, -0.6, 0, 0.6, 1.5, 3, 10, 25]) * 1e-3
    leak = np.asarray(pressure_curve(blocked, truth, jnp.asarray(il))["Q_supply"]) + NOISE["leakage"] * rng.standard_normal(il.size)
    leakage_ = _write(folder / "leakage.txt", ["Current (mA)", "Internal leakage (L/min)"],
                      [(f"{a * 1e3:g}", f"{b * 6e4:.4f}") for a, b in zip(il, leak)])
    dp = np.linspace(500, 3000, 6) * PSI
    ps = float(P.get(truth, "supply.pressure"))
    qd = np.asarray(steady_states(open_, truth, jnp.full(dp.size, I_RATED), inputs={"load_pressure": jnp.asarray(ps - dp)})["Q_L"])
    qd = qd + NOISE["flow"] * rng.standard_normal(dp.size)
    drop = _write(folder / "flow_dp.txt", ["Current (mA)", "Valve pressure drop (psi)", "Flow (L/min)"],
                  [("25", f"{a / PSI:.0f}", f"{b * 6e4:.3f}") for a, b in zip(dp, qd)])
    return flow, pressure, leakage_, drop


def figures(params) -> dict:
    """The datasheet's static figures of a parameter set, as `jaxsv datasheet` computes them (SI)."""
    open_, blocked = get_family(params).bench_systems()
    pg = pressure_gain(blocked, params, i_rated=I_RATED)
    return {"rated_flow": float(rated_flow(params, I_RATED)), "pressure_gain": float(pg.gain),
            "pressure_gain_null": float(pg.null_slope), "null_leakage": float(leakage(blocked, params, current=pg.null_current).total)}


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """The catalogue file, the made truth, the four files and their joint fit (shared by the tests)."""
    folder = tmp_path_factory.mktemp("bench")
    catalogue = folder / "valve25.toml"
    assert cli.main(["params", "new", str(catalogue), *CATALOGUE, "--quiet"]) == 0
    start = jaxsv.load_params(str(catalogue))
    truth = start
    for n, k in CHANGE.items():
        truth = P.replace(truth, n, k * float(P.get(start, n)))
    files = make_files(folder, truth)
    out = folder / "fit"
    flow, pressure, leak, drop = map(str, files)
    status = cli.main(["fit", f"{flow}@tare=fit,range=-22mA:22mA", f"{pressure}@polarity=auto", leak, drop, "--kind", "static",
                       "--params", str(catalogue), "--free", "ports.w,ports.c_r", "--noise", "load_pressure=0.05MPa",
                       "--noise", "leakage=0.005L/min", "--out", str(out), "--quiet"])
    rep = json.loads((out / "report.json").read_text())
    return {"status": status, "text": (out / "report.txt").read_text(), "report": rep, "out": out, "truth": truth, "start": start}


def test_a_joint_fit_of_four_bench_files_recovers_the_made_valve_within_its_intervals(bench):
    rep, text, truth = bench["report"], bench["text"], bench["truth"]
    assert bench["status"] == 0, text
    for n in CHANGE:
        lo, hi = rep["parameters"][n]["ci95"]
        assert lo <= float(P.get(truth, n)) <= hi, (n, float(P.get(truth, n)), lo, hi)
    tare = rep["nuisance"]["tare of flow in flow.txt"]
    assert tare["ci95"][0] <= TARE_FLOW <= tare["ci95"][1] and set(rep["parameters"]) == set(CHANGE)
    assert 0.5 < rep["chi2"] / rep["dof"] < 2.0  # the flow file's noise is its printed resolution's and the differences'
    assert "residual RMS (noise units) flow.txt [Plot 0]:" in text and "over 9 points" in text  # 4 clipped points left out


def test_the_fitted_datasheet_figures_match_the_made_valve(bench):
    truth, fitted = figures(bench["truth"]), figures(jaxsv.load_params(str(bench["out"] / "fitted.toml")))
    start = figures(bench["start"])
    for k, v in truth.items():
        assert fitted[k] == pytest.approx(v, rel=0.02), (k, fitted[k], v)
    # the catalogue valve alone is off by far more: the fit, not the sizing, found these figures
    assert abs(start["rated_flow"] / truth["rated_flow"] - 1) > 0.05
    assert abs(start["null_leakage"] / truth["null_leakage"] - 1) > 0.1


def test_the_report_keeps_the_provenance_of_the_fit(bench):
    text, rep, out = bench["text"], bench["report"], bench["out"]
    command = text.splitlines()[0]
    assert command.startswith("jaxsv fit ") and "flow.txt@tare=fit,range=-22mA:22mA" in command and "--params" in command
    assert "note: polarity of load_pressure in pressure.txt: REVERSED (chosen by the better fit at the start" in text
    assert "tare of flow in flow.txt" in text and "L/min  (nuisance: not in the parameter file)" in text
    for name, q, unit in (("flow.txt [Plot 0]", "Q_L", "L/min"), ("pressure.txt [Plot 0]", "P_L", "MPa"),
                          ("leakage.txt [1]", "Q_supply", "L/min"), ("flow_dp.txt [1]", "Q_L", "L/min")):
        assert rep["residual_rms_physical"][name][q]["unit"] == unit, (name, rep["residual_rms_physical"][name])
        assert rep["chi2_per_experiment"][name] > 0
    sources = jaxsv.read_param_file(out / "fitted.toml").sources
    assert sources["ports.w"].startswith("fitted:") and not any("tare" in k for k in sources)
    assert "sized by `params new` from moog31" in sources["torque_motor.Nc"]  # the catalogue's notes carried on
    assert (out / "fit.png").stat().st_size > 10_000
