"""Static fits of bench files as they come: large files (no deadlock in XLA's CPU thread
pool), steady states that do not converge, and the small dense solve that replaces LAPACK in
the steady-state Newton iterations."""

import json
import subprocess
import sys
import textwrap
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxprs import equations

import jaxsv
from identification.experiments import StaticCurveExperiment, residuals_of, shared_models
from identification.fit import FitError, _Objective, _value_and_jacobian, fit
from identification.free import free_parameters
from jaxsv import parameters as P
from jaxsv.linalg import solve
from jaxsv.systems import PressureLoad

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

LAPACK = {"lu", "triangular_solve", "cholesky", "qr", "eig", "eigh", "svd", "lu_pivots_to_permutation", "householder_product",
          "geqrf", "tridiagonal_solve", "schur", "hessenberg"}


@pytest.fixture(scope="module")
def flow_system():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), PressureLoad())


def test_small_solve_matches_numpy_and_differentiates_like_lapack():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(7, 7))
    A[0, 0] = 0.0  # no pivot on the diagonal: needs row exchanges
    b = rng.normal(size=7)
    B = rng.normal(size=(7, 3))
    np.testing.assert_allclose(solve(A, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve(A, B), np.linalg.solve(A, B), rtol=1e-12, atol=1e-12)
    batch = rng.normal(size=(5, 7, 7))
    np.testing.assert_allclose(jax.vmap(solve)(batch, B[:, :1].T.repeat(5, 0)), np.linalg.solve(batch, B[:, :1].T.repeat(5, 0)[..., None])[..., 0],
                               rtol=1e-10)
    dA, db = rng.normal(size=(7, 7)), rng.normal(size=7)
    ours = jax.jvp(solve, (A, b), (dA, db))[1]
    ref = jax.jvp(jnp.linalg.solve, (A, b), (dA, db))[1]
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-12)
    g = jax.grad(lambda a, v: jnp.sum(solve(a, v) ** 2), argnums=(0, 1))(A, b)
    gr = jax.grad(lambda a, v: jnp.sum(jnp.linalg.solve(a, v) ** 2), argnums=(0, 1))(A, b)
    for x, y in zip(g, gr):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)
    assert not np.all(np.isfinite(solve(np.ones((3, 3)), np.ones(3))))  # singular: non-finite, as LAPACK
    with pytest.raises(ValueError, match="shape"):
        solve(np.ones((3, 2)), np.ones(3))


def test_a_large_batch_of_solves_finishes():
    """Two vmapped 13 x 13 solves of 52,000 systems in one jit: with ``jnp.linalg.solve`` XLA
    runs the two LAPACK kernels at once on the 2-thread pool and both wait forever (the hang of
    a 52,000-point static fit); the plain-XLA solve finishes. In a subprocess, under a timeout."""
    code = textwrap.dedent("""
        import jax, jax.numpy as jnp
        jax.config.update("jax_enable_x64", True)
        from jaxsv.linalg import solve
        n, m = 52000, 13
        A = 3 * jnp.eye(m) + 0.1 * jax.random.normal(jax.random.PRNGKey(0), (n, m, m))
        b = jnp.ones((n, m))
        f = jax.jit(lambda A, b: jax.vmap(solve)(A, b) + jax.vmap(solve)(2 * A, 3 * b))
        x = f(A, b)
        r = jnp.max(jnp.abs(jnp.einsum("nij,nj->ni", A, x) - 2.5 * b))
        print("residual", float(r))
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.split()[-1]) < 1e-10


def test_the_static_fit_never_hands_lapack_a_batch(moog31, flow_system):
    """The residuals and Jacobian of a static curve (what every fit iteration evaluates, vmapped
    over the curve's points) contain no LAPACK call, at any number of points."""
    x = jnp.linspace(-6e-3, 6e-3, 41)
    e = StaticCurveExperiment(flow_system, "current", "Q_L", x, 2.0e-2 * x, 1e-6)
    fp = free_parameters(moog31, ["ports.w", "torque_motor.M0"])
    obj = _Objective(moog31, (e,), fp, None, 3.0)
    z = jnp.asarray(fp.z(fp.values(moog31)))
    used = {e.primitive.name for e in equations(jax.make_jaxpr(lambda z: _value_and_jacobian(obj, z))(z).jaxpr)}
    assert "while" in used and not used & LAPACK, used & LAPACK


def test_static_experiment_solves_each_distinct_current_once_and_refuses_non_converged_points(moog31, flow_system):
    # beyond about 2.6 x rated current (21 mA) the steady-state continuation of moog31 fails
    i = np.concatenate([np.linspace(-6e-3, 6e-3, 38), [22e-3, 24e-3, 25e-3]])
    x = np.concatenate([i, i])  # a sweep up and down: every current twice
    e = StaticCurveExperiment(flow_system, "current", "Q_L", x, 2.0e-2 * x, 1e-6, name="flow")
    assert e.nodes.shape == (41,) and e.size == 82
    ref = jaxsv.analysis.flow_curve(flow_system, moog31, jnp.asarray(i[:38]))["Q_L"]
    pred = np.asarray(e.predict(moog31))
    np.testing.assert_allclose(pred[:38], ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(pred[:41], pred[41:])
    assert np.all(np.isnan(pred[38:41]))  # never a number where the steady state did not converge
    assert "no converged, physical steady state at 3 of 41 current values (from 0.022 to 0.025 A)" in e.failure(moog31)
    with pytest.raises(FitError, match="'flow': no converged, physical steady state at 3 of 41"):
        fit(moog31, [e], ["ports.w"], max_iterations=2)


def test_curves_of_one_bench_set_up_share_one_continuation_of_steady_states(moog31, flow_system, monkeypatch):
    """Curves at the same currents read one model evaluation; curves of the same set-up at other
    currents, or against load pressure, are evaluated in the same call (one continuation over
    all their points); another set-up has its own. The pooled residuals and their derivative
    are each curve's own."""
    from jaxsv.analysis import static_curves

    i = np.linspace(-4e-3, 4e-3, 9)
    flow = StaticCurveExperiment(flow_system, "current", "Q_L", i, 2.0e-2 * i, 1e-6, name="flow")
    leak = StaticCurveExperiment(flow_system, "current", "Q_supply", i[::-1], np.full(9, 1e-5), 1e-7, name="leakage")
    other = StaticCurveExperiment(flow_system, "current", "Q_L", 0.5 * i, 1.0e-2 * i, 1e-6, name="flow, other currents")
    dp = np.linspace(-10e6, 10e6, 5)
    drop = StaticCurveExperiment(flow_system, "current", "Q_L", dp, np.full(5, 5e-4), 1e-6, name="flow against load",
                                 sweep="load_pressure", inputs={"current": 5e-3})
    blocked = StaticCurveExperiment(jaxsv.family.get_family(moog31).bench_systems()[1], "current", "P_L", 0.1 * i,
                                    1e9 * i, 1e5, name="pressure")
    es = (flow, leak, other, drop, blocked)
    shared = shared_models(es)
    assert shared == ((0, 0), (0, 0), (0, 2), (0, 3), (4, 4))  # (pool, model) of each
    calls, continuation = [], static_curves.steady_states
    monkeypatch.setattr(static_curves, "steady_states", lambda system, *a, **k: calls.append(system) or continuation(system, *a, **k))
    w = P.get(moog31, "ports.w")
    by_width = lambda f: jax.jit(lambda w: jax.jvp(lambda v: f(P.replace(moog31, "ports.w", v)), (w,), (w,)))(w)
    pooled = by_width(lambda p: residuals_of(es[:4], p, shared[:4]))
    assert calls == [flow_system]  # one continuation for the four curves on the open ports
    monkeypatch.undo()
    alone = by_width(lambda p: residuals_of((flow, drop), p))  # without sharing: each on its own continuation
    assert pooled[0].shape == (32,) and np.all(np.isfinite(pooled[1]))
    for k in (0, 1):  # value, derivative by the port width (d r / d ln w)
        np.testing.assert_allclose(np.concatenate([pooled[k][:9], pooled[k][27:]]), alone[k], rtol=1e-10, atol=1e-9)
    assert np.max(np.abs(pooled[1])) > 1.0  # the port width moves the flow curves


def _eng(v):
    """LabVIEW's engineering format, 3 significant digits: 0.00512 -> '5.12m', -6.1e-4 -> '-610u'."""
    if v == 0:
        return "0"
    for prefix, f in (("", 1.0), ("m", 1e-3), ("u", 1e-6)):
        if abs(v) >= f:
            return f"{v / f:.3g}{prefix}"
    return f"{v / 1e-9:.3g}n"


def write_labview_export(path, n, gain=2.03, plots=1, seed=0):
    """A LabVIEW-style export of ``n`` rows of a slow +-6 mA current sweep up and down, in
    paired X/Y columns for each of ``plots`` plots: currents in amperes in engineering
    notation under a header that says mA, flows in GPM printed to 0.1 GPM above 1 GPM and to
    0.01 GPM below (the bench's range-dependent resolution), flow gain ``gain`` [L/min/mA]
    (moog31's: 2.03) with 0.02 GPM of noise."""
    rng = np.random.default_rng(seed)
    i = 6e-3 * np.sin(np.linspace(-np.pi / 2, 1.5 * np.pi, n))
    cols, header = [], []
    for p in range(plots):
        q = (gain * i * 1e3 + rng.normal(0.0, 0.02 * 3.785, n)) / 3.785411784  # GPM
        cols += [[_eng(round(v, 9)) for v in i], [f"{v:.1f}" if abs(v) >= 1 else f"{v:.2f}" for v in q]]
        header += [f"Current (mA) - Plot {p}", f"Flow (GPM) - Plot {p}"]
    path.write_text("\t".join(header) + "\n" + "\n".join("\t".join(r) for r in zip(*cols)) + "\n")


def test_a_52000_row_labview_export_fits_to_the_end_and_reports_what_it_did(tmp_path):
    """The fit of a whole LabVIEW export (52,000 rows) finishes, in a subprocess
    under a timeout (it used to deadlock); a parameter held by a bound below what the data want (inside the spool circumference, 12.6 mm)
    gives exit status 3 with every file written and the problem named; the report keeps the
    command, the noise derived from the printed resolution, and physical residuals; --invert
    turns a reversed flow round."""
    data = tmp_path / "flow.txt"
    # wants ports.w = 3.2 / 2.03 x 11.9 mm = 19 mm; the flow meter is wired the other way round
    write_labview_export(data, 52000, gain=-3.2)
    out = tmp_path / "fit"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "jaxsv.cli", "fit", str(data), "--kind", "static", "--free", "ports.w",
                          "--bound", "ports.w=0.005:0.012", "--invert", "flow", "--max-iterations", "8", "--out", str(out)],
                         capture_output=True, text=True, timeout=400)
    seconds = time.perf_counter() - t0
    assert run.returncode == 3, run.stderr
    assert "52000 residuals" in run.stderr and "reached its upper bound 0.012" in run.stderr
    assert sorted(p.name for p in out.iterdir()) == ["fit.png", "fitted.toml", "report.json", "report.txt"]
    text = (out / "report.txt").read_text()
    assert text.startswith("jaxsv fit ") and "--bound ports.w=0.005:0.012" in text.splitlines()[0]
    assert "NOT a trustworthy fit" in text and "PROBLEM: ports.w = 0.012 m reached its upper bound" in text
    assert "every free parameter is determined" not in text and "the data cannot determine: ports.w" in text
    # noise from the printed resolution: 0.1 GPM / sqrt(12) above 1 GPM, 0.01 GPM / sqrt(12) below, in L/min
    assert "noise of Q_L in flow.txt [Plot 0]: 0.01093 to 0.1093 L/min (per point)" in text, text
    report = json.loads((out / "report.json").read_text())
    assert set(report["residual_rms_physical"]) == {"flow.txt [Plot 0]"}
    assert report["residual_rms_physical"]["flow.txt [Plot 0]"]["Q_L"]["unit"] == "L/min" and report["trustworthy"] is False
    sources = jaxsv.read_param_file(out / "fitted.toml").sources
    assert sources["spool.d_spool"] == jaxsv.read_param_file("moog31").sources["spool.d_spool"] != ""
    assert sources["ports.w"].startswith("fitted: 0.012") and "PROBLEM" in sources["ports.w"]
    assert seconds < 400
