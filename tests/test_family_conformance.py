"""Conformance of every registered valve family with the family interface (issue #12): the same
checks for each, through the family record only (simulate, jit/vmap/derivatives against finite
differences, no recompile, operating point and linearisation against steady states, Bode,
static curves, datasheet, fit, diagnose, faults, bad input).

A family registered without an entry in :data:`SPECS` fails :func:`test_every_family_has_a_spec`:
each family says which parameters to probe and how long its short simulations run.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import toy_family

import jaxsv
from identification.diagnosis import diagnose
from identification.experiments import StaticCurveExperiment
from identification.fit import fit
from jaxsv import parameters as P
from jaxsv.analysis import frequency_response, linearize, operating_point
from jaxsv.analysis import static as st
from jaxsv.analysis.datasheet import DATASHEET_KEYS, datasheet
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')


@dataclasses.dataclass(frozen=True)
class Spec:
    """How the suite exercises a family.

    ``probe``: two parameters whose derivatives are checked; ``fit_param``: one the fit recovers
    from a 10 % error; ``fault``: a continuous fault the diagnosis must find at ``fault_size``
    among ``candidates``; ``horizon`` [s]: the short simulations; ``heavy``: run the datasheet,
    fit and diagnosis (a family whose test files already run them compiles them there);
    ``extended``: checks of this family run only in the extended tier (``--extended``), each
    because the family's own test files make it more cheaply in the default run."""

    params: object
    probe: tuple[str, str]
    fit_param: str
    fault: str
    fault_size: float
    candidates: tuple[str, ...]
    horizon: float
    heavy: bool = True
    extended: tuple[str, ...] = ()


SPECS = {
    "toy": Spec(toy_family.toy_params, ("coil.K[0]", "positioner.c"), "coil.K[1]", "edge_clog", 0.3,
                ("edge_clog", "coil_cut_1"), 0.05),
    "two_stage": Spec(lambda: jaxsv.load_params("moog31"), ("feedback_spring.Kf", "armature.Ka"), "feedback_spring.Kf",
                      "nozzle_clog_left", 0.2, ("nozzle_clog_left", "feedback_spring_deformed"), 0.004, heavy=False,
                      # tests/test_transforms.py (jit, vmap, derivatives), tests/test_static.py, tests/test_analysis.py
                      extended=("test_jit_vmap_and_derivatives_match_loops_and_finite_differences",
                                "test_static_curves_agree_with_operating_points", "test_linearisation_matches_steady_states_and_bode")),
    "ddv": Spec(lambda: jaxsv.load_params("ddv"), ("motor.K_F", "spool.C_s"), "motor.K_F", "partial_short_2", 0.5,
                ("partial_short_2", "friction_increase"), 0.01, heavy=False),
    "drehsv": Spec(lambda: jaxsv.load_params("drehsv"), ("magnet.arm", "loop.Kp"), "loop.Kp", "edge_wear_1", 12e-6,
                   ("edge_wear_1", "nozzle_clog_left_1"), 0.01, heavy=False,
                   # tests/test_drehsv_static.py: flow and pressure gains, the small-signal bandwidth
                   extended=("test_static_curves_agree_with_operating_points", "test_linearisation_matches_steady_states_and_bode")),
}

FAMILIES = sorted(jaxsv.families())


def extended_tier(item) -> bool:
    """A (check, family) pair its Spec puts in the extended tier (see tests/conftest.py)."""
    family = getattr(item, "callspec", None) and item.callspec.params.get("case")
    return family in SPECS and item.originalname in SPECS[family].extended


def test_every_family_has_a_spec():
    missing = [f for f in FAMILIES if f not in SPECS]
    assert not missing, f"add a conformance Spec for the registered famil(ies) {missing} to {__file__}"


@pytest.fixture(scope="module", params=[f for f in FAMILIES if f in SPECS])
def case(request):
    fam = jaxsv.get_family(request.param)
    spec = SPECS[request.param]
    p = spec.params()
    no_load, blocked = fam.bench_systems()
    return fam, spec, p, no_load, blocked


def _step(fam, p, fraction):
    return {fam.bench.command: Step(fraction * float(fam.rated(p)), start=1e-4)}


def test_simulate_bench_step_and_no_recompile(case):
    """A bench command step simulates, opens the valve in the positive sense, and a second call
    with new parameter, input and tolerance values does not retrace the right-hand side."""
    fam, spec, p, no_load, _ = case
    traces = []

    class Counting(jaxsv.OpenLoop):
        def rhs(self, t, x, u, params):
            traces.append(1)
            return super().rhs(t, x, u, params)

    inner = no_load.system if isinstance(no_load, jaxsv.systems.OutputAliases) else no_load
    system = fam.with_bench_outputs(Counting(inner.valve, inner.load))
    ts = jnp.linspace(0.0, spec.horizon, 21)
    r = jaxsv.simulate(system, p, _step(fam, p, 0.5), ts)
    assert bool(r.ok) and np.all(np.isfinite(np.asarray(r.states)))
    assert float(r["x_v"][-1]) > 0 and float(r["Q_L"][-1]) > 0
    n = len(traces)
    p2 = P.replace(p, spec.probe[0], 1.01 * P.get(p, spec.probe[0]))
    jaxsv.simulate(system, p2, _step(fam, p, 0.25), ts, settings=jaxsv.SolverSettings(rtol=1e-7))
    assert len(traces) == n, "new parameter, input and tolerance values must not retrace"


def test_command_drives_each_channel_with_its_weight(case):
    """The bench command equals driving the bench valve's channels one by one with their weights."""
    fam, spec, p, no_load, _ = case
    valve = fam.valve(fam.bench.drive)
    raw = jaxsv.OpenLoop(valve, jaxsv.PressureLoad(pairs=valve.port_pairs))
    if fam.bench_valve() == raw.valve:
        pytest.skip("the bench command is the valve's one drive channel itself")
    c = 0.4 * float(fam.rated(p))
    ts = jnp.linspace(0.0, spec.horizon, 11)
    a = jaxsv.simulate(no_load, p, {fam.bench.command: c}, ts)
    b = jaxsv.simulate(raw, p, {ch: w * c for ch, w in fam.bench.channels}, ts)
    np.testing.assert_allclose(np.asarray(a.states), np.asarray(b.states), rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(a.states))))


def test_jit_vmap_and_derivatives_match_loops_and_finite_differences(case):
    """One jitted, vmapped forward-mode solve gives the final spool position and its derivative
    by two parameters at two parameter sets: equal to eager solves one by one and to central
    finite differences."""
    fam, spec, p, no_load, _ = case
    ts = jnp.linspace(0.0, spec.horizon, 11)
    u = _step(fam, p, 0.5)
    settings = jaxsv.SolverSettings(rtol=1e-9, atol=1e-11, adjoint=no_load.fit_adjoint)  # the family's derivative
    theta0 = jnp.asarray([P.get(p, n) for n in spec.probe])

    def final(theta):
        q = p
        for n, v in zip(spec.probe, theta):
            q = P.replace(q, n, v)
        return jaxsv.simulate(no_load, q, u, ts, settings=settings).outputs["x_v"][-1]

    def value_and_jacobian(theta):  # vmap of jvp: the tangent-linear model batches its primal per direction
        y, J = jax.vmap(lambda d: jax.jvp(final, (theta,), (d,)), out_axes=0)(jnp.eye(2))
        return y[0], J

    thetas = jnp.stack([theta0, 1.02 * theta0])
    y, J = jax.jit(jax.vmap(value_and_jacobian))(thetas)
    np.testing.assert_allclose(y, jnp.stack([final(t) for t in thetas]), rtol=1e-10)
    h = 1e-4 * theta0
    fd = jnp.stack([(final(theta0.at[k].add(h[k])) - final(theta0.at[k].add(-h[k]))) / (2 * h[k]) for k in range(2)])
    np.testing.assert_allclose(J[0], fd, rtol=1e-4, atol=1e-6 * float(jnp.max(jnp.abs(fd))))
    assert float(jnp.max(jnp.abs(fd))) > 0


def test_linearisation_matches_steady_states_and_bode(case):
    """The DC gain of the linearised bench valve (holding the states its operating points hold)
    equals the slope of its steady spool position (central differences of two operating
    points); the Bode magnitude at 0.01 Hz is that gain."""
    fam, spec, p, no_load, _ = case
    cmd, ir = fam.bench.command, float(fam.rated(p))
    op = operating_point(no_load, p, {cmd: 0.2 * ir})
    ss = linearize(no_load, p, op, inputs=[cmd], outputs=["x_v", "Q_L"], hold=no_load.free_integrators)
    h = 1e-4 * ir
    up, down = (operating_point(no_load, p, {cmd: 0.2 * ir + s * h}, x0=op.x) for s in (1, -1))
    slope = (no_load.outputs(0.0, up.x, up.u, p)["x_v"] - no_load.outputs(0.0, down.x, down.u, p)["x_v"]) / (2 * h)
    dc = ss.dc_gain()[ss.output_names.index("x_v"), 0]
    np.testing.assert_allclose(dc, slope, rtol=1e-5)
    H = frequency_response(ss.siso(cmd, "x_v"), jnp.asarray([0.01, 1e4]))
    np.testing.assert_allclose(jnp.abs(H[0]), jnp.abs(dc), rtol=1e-3)
    assert jnp.abs(H[1]) < jnp.abs(H[0])


def test_static_curves_agree_with_operating_points(case):
    fam, spec, p, no_load, blocked = case
    ir = float(fam.rated(p))
    c = st.flow_curve(no_load, p, jnp.linspace(-ir, ir, 5))
    assert bool(jnp.all(c.ok)) and np.all(np.diff(np.asarray(c["Q_L"])) > 0)
    op = operating_point(no_load, p, {fam.bench.command: ir})
    np.testing.assert_allclose(c["x_v"][-1], no_load.outputs(0.0, op.x, op.u, p)["x_v"], rtol=1e-8)
    near = st.pressure_curve(blocked, p, jnp.linspace(-1e-4 * ir, 1e-4 * ir, 3))
    assert bool(jnp.all(near.ok)) and np.all(np.diff(np.asarray(near["P_L"])) > 0)
    Ps, Pr = fam.supply_pressures(p)
    assert float(jnp.max(jnp.abs(near["P_L"]))) < float(Ps - Pr)


def test_faults_are_healthy_at_zero_and_local(case):
    fam, spec, p, *_ = case
    names = P.scalar_names(p)
    base = {n: float(P.get(p, n)) for n in names}
    for f in fam.faults:
        healthy = jaxsv.apply_fault(p, f.name, 0.0)
        assert {n: float(P.get(healthy, n)) for n in names} == base, f.name
        hit = jaxsv.apply_fault(p, f.name, 0.5 * f.bounds[1])
        changed = {n for n in names if float(P.get(hit, n)) != base[n]}
        assert changed and changed <= {m for n in f.parameters for m in names if m == n or m.startswith(n + "[")}, f.name


def test_bad_input_is_a_clear_error(case):
    fam, spec, p, no_load, _ = case
    other = next(SPECS[g].params() for g in SPECS if g != fam.name)
    with pytest.raises(TypeError, match="needs"):
        jaxsv.simulate(no_load, other, {fam.bench.command: 0.0}, jnp.linspace(0.0, 1e-3, 3))
    with pytest.raises(ValueError, match="unknown port"):
        jaxsv.OpenLoop(fam.valve(fam.bench.drive), jaxsv.PressureLoad(pairs=(("X", "Y"),)))
    with pytest.raises(jaxsv.faults.FaultError, match="unknown fault"):
        jaxsv.apply_fault(p, "no_such_fault", 0.1)
    with pytest.raises(jaxsv.ParameterError, match="outside"):
        P.get(p, P.scalar_names(p)[0] + "[7]")


def test_datasheet_from_the_family_record(case):
    fam, spec, p, *_ = case
    if not spec.heavy:
        pytest.skip("compiled and checked in the family's own tests (two-stage: tests/test_static.py datasheet), "
                    "or only its static curves (test_static_curves_agree_with_operating_points) to save 70 s (ddv)")
    d = datasheet(p, points=9, sweep_period=0.5)
    np.testing.assert_allclose(d["rated_current_mA"], 1e3 * float(fam.rated(p)))
    undefined = set() if fam.bench.pilot_leakage else {"pilot_leakage_L_min"}
    if len(fam.bench_systems()[0].state_names) == 1:
        undefined.add("bandwidth_90deg_Hz")  # a first-order valve never lags 90 degrees
    for k in DATASHEET_KEYS:
        assert np.isfinite(d[k]) != (k in undefined), k
    assert d["rated_flow_L_min"] > 0 and d["pressure_gain_bar_per_mA"] > 0 and d["bandwidth_3dB_Hz"] > 0


def _curves(fam, p, no_load, q):
    """Noisy-free steady spool position and flow at five commands of the parameter set ``q``."""
    ir = float(fam.rated(p))
    x = jnp.linspace(-ir, ir, 5)
    c = st.flow_curve(no_load, q, x)
    return [StaticCurveExperiment(no_load, fam.bench.command, out, x, c[out], jnp.full(5, 1e-3 * float(jnp.max(jnp.abs(c[out])))))
            for out in ("x_v", "Q_L")]


def test_fit_recovers_a_parameter(case):
    fam, spec, p, no_load, _ = case
    if not spec.heavy:
        pytest.skip("fits of this family run in its own tests (two-stage: tests/test_fit.py)")
    truth = float(P.get(p, spec.fit_param))
    start = P.replace(p, spec.fit_param, 1.1 * truth)
    r = fit(start, _curves(fam, p, no_load, p), [spec.fit_param])
    np.testing.assert_allclose(float(P.get(r.params, spec.fit_param)), truth, rtol=1e-6)


def test_diagnose_finds_the_fault(case):
    fam, spec, p, no_load, _ = case
    if not spec.heavy:
        pytest.skip("diagnoses of this family run in its own tests (two-stage: tests/test_diagnosis.py; "
                    "ddv: tests/test_ddv_diagnose.py)")
    faulty = jaxsv.apply_fault(p, spec.fault, spec.fault_size)
    d = diagnose(no_load, p, _curves(fam, p, no_load, faulty), faults=list(spec.candidates))
    assert d.best.faults == (spec.fault,)
    m = d.best.estimates[0]
    np.testing.assert_allclose(m.magnitude, spec.fault_size, rtol=1e-3)
