"""The benchmarks' compiled baseline computes what jaxsv computes: the numba port of the
closed loop (experiments/numba_reference.py) against jaxsv's own right-hand side at random
states, and its Tsit5 loop against jaxsv's solve and against a tight reference; the same for the
direct-drive valve's port (experiments/numba_ddv.py) and the DREHSV's (experiments/numba_drehsv.py).

Not collected by the suite itself (the name does not start with ``test_``): tests/test_baselines.py
runs this file in a pytest process of its own."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.analysis import operating_point
from jaxsv.signals import Step

nb = pytest.importorskip("experiments.numba_reference", reason="numba is installed with the test extra")
from experiments.numpy_reference import flat_values  # noqa: E402

V_REF, T_STEP = 0.5, 1e-3


@pytest.fixture(scope="module")
def vectors(moog31):
    p = jaxsv.apply_fault(moog31, "nozzle_clog_left", 0.15)  # off the symmetric null, so asymmetries show
    return p, nb.parameter_vector(flat_values(p))


def test_compiled_rhs_equals_jaxsv_rhs_at_random_states(vectors, closed_loop):
    p, (Pv, scale, x0) = vectors
    assert closed_loop.state_names == ("current", "theta", "omega", "x_v", "v_v", "P1", "P2", "x_p", "v_p", "P_A", "P_B", "e_p")
    np.testing.assert_allclose(np.asarray(closed_loop.state_scales(p)), scale, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(closed_loop.initial_state(p)), x0, rtol=1e-14)
    rng = np.random.default_rng(7)
    d = np.empty(12)
    for _ in range(25):
        x = x0 + scale * rng.uniform(-0.4, 0.4, 12)
        t = rng.uniform(0.0, 2e-3)
        nb.rhs(t, x, Pv, V_REF, T_STEP, d)
        u = {"reference": V_REF if t >= T_STEP else 0.0, "load_force": 0.0}
        dj = np.asarray(closed_loop.rhs(t, jnp.asarray(x), u, p))
        # relative to |dx/dt| plus the state's scale per second, so near-zero rates do not divide by zero
        assert np.max(np.abs(d - dj) / (np.abs(dj) + scale)) < 1e-12


def test_compiled_tsit5_matches_jaxsv_and_the_tight_reference(vectors, closed_loop):
    p, (Pv, scale, x0) = vectors
    ts = np.linspace(0.0, 0.02, 81)
    z_nb, accepted, rejected = nb.tsit5_solve(x0 / scale, ts, Pv, scale, V_REF, T_STEP, 1e-6, 1e-8, 200000)
    z_tight, *_ = nb.tsit5_solve(x0 / scale, ts, Pv, scale, V_REF, T_STEP, 1e-11, 1e-13, 10_000_000)
    res = jaxsv.simulate(closed_loop, p, Step(V_REF, start=T_STEP), jnp.asarray(ts))
    z_jax = np.asarray(res.states) / scale
    e_nb, e_jax = np.max(np.abs(z_nb - z_tight)), np.max(np.abs(z_jax - z_tight))
    # the same tableau and step rule at the same tolerance: errors alike (within 3x), both at the 1e-6 level
    assert e_nb < 2e-5 and e_jax < 2e-5
    assert 1 / 3 < e_nb / e_jax < 3
    assert float(np.max(np.abs(z_nb - z_jax))) < 2e-5
    assert accepted > 100 and rejected >= 0
    # the batch over cores gives the single solves' result
    zb, steps = nb.tsit5_batch(np.stack([x0 / scale] * 2), ts, np.stack([Pv] * 2), np.stack([scale] * 2), V_REF, T_STEP,
                               1e-6, 1e-8, 200000)
    np.testing.assert_array_equal(zb[1], z_nb)
    assert steps[0] == accepted + rejected


def test_compiled_open_loop_equals_jaxsv_with_its_load_flow(vectors):
    p, _ = vectors
    Pv, scale, x0 = nb.open_current_vector(flat_values(p))
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    assert system.state_names == ("theta", "omega", "x_v", "v_v", "P1", "P2")
    np.testing.assert_allclose(np.asarray(system.state_scales(p)), scale, rtol=1e-14)
    rng = np.random.default_rng(3)
    d = np.empty(6)
    for _ in range(10):
        x = x0 + scale * rng.uniform(-0.4, 0.4, 6)
        i = rng.uniform(-8e-3, 8e-3)
        q_l = nb.rhs_open_current(0.0, x, Pv, i, -np.inf, d)
        dj = np.asarray(system.rhs(0.0, jnp.asarray(x), {"current": i, "load_pressure": 0.0}, p))
        assert np.max(np.abs(d - dj) / (np.abs(dj) + scale)) < 1e-12
        q_j = float(system.outputs(0.0, jnp.asarray(x), {"current": i, "load_pressure": 0.0}, p)["Q_L"])
        assert abs(q_l - q_j) <= 1e-12 * abs(q_j) + 1e-18
    # the compiled Newton finds jaxsv's operating point at 2 mA
    z, ok = nb.operating_point(x0 / scale, Pv, scale, 2e-3)
    op = operating_point(system, p, {"current": 2e-3})
    assert ok and np.max(np.abs(z - np.asarray(op.x) / scale)) < 1e-8


def _ddv_case(short, temperature_K, connected=1.0, hardover=0.0):
    from jaxsv import parameters as P

    p = jaxsv.apply_fault(jaxsv.load_params("ddv"), "partial_short_1", short)
    p = P.replace(P.replace(p, "supply1.temperature", temperature_K), "coils.connected[2]", connected)
    return P.replace(p, "coils.hardover[1]", hardover)


@pytest.fixture(scope="module")
def ddv_bench():
    """The DDV's no-load bench system and its right-hand side, jitted once for every case (an eager call costs ~0.7 s)."""
    system = jaxsv.get_family("ddv").bench_systems()[0]
    return system, jax.jit(system.rhs)


def test_compiled_ddv_rhs_equals_jaxsv_rhs_at_random_states_and_parameters(ddv_bench):
    from experiments import numba_ddv as nd

    system, rhs = ddv_bench
    assert system.state_names == tuple(f"{s}[{j}]" for s in "ik" for j in range(4)) + ("x_v", "v_v", "z")
    rng = np.random.default_rng(11)
    d = np.empty(nd.N_STATES)
    # healthy, partial shorts, a total short, and an open coil with a half-blended hardover, at random temperatures
    for short, connected, hardover in ((0.0, 1.0, 0.0), (0.2, 1.0, 0.0), (0.9, 1.0, 0.0), (1.0, 1.0, 0.0), (0.5, 0.3, 0.5)):
        p = _ddv_case(short, rng.uniform(233.15, 393.15), connected, hardover)
        Pv = nd.parameter_vectors(p)
        scale = nd.state_scales(Pv)
        np.testing.assert_allclose(np.asarray(system.state_scales(p)), scale, rtol=1e-14)
        for _ in range(4):
            x = scale * rng.uniform(-0.6, 0.6, nd.N_STATES)
            command = rng.uniform(-0.1, 0.1)
            nd.rhs(x, np.full(4, command), Pv, d)
            dj = np.asarray(rhs(0.0, jnp.asarray(x), {"current": command, "load_pressure": 0.0}, p))
            assert np.max(np.abs(d - dj) / (np.abs(dj) + scale)) < 1e-10


def test_compiled_ddv_rk4_step_is_classical_rk4_of_jaxsv_rhs(ddv_bench):
    from experiments import numba_ddv as nd

    _, rhs = ddv_bench
    p = _ddv_case(0.3, 300.0)
    Pv = nd.parameter_vectors(p)
    scale = nd.state_scales(Pv)
    z0 = np.random.default_rng(5).uniform(-0.3, 0.3, nd.N_STATES)
    dt, command = 18.5e-6, 0.02
    f = lambda z: np.asarray(rhs(0.0, jnp.asarray(z * scale), {"current": command, "load_pressure": 0.0}, p)) / scale
    k1 = f(z0)
    k2 = f(z0 + dt / 2 * k1)
    k3 = f(z0 + dt / 2 * k2)
    k4 = f(z0 + dt * k3)
    z1 = z0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)  # Kutta's tableau on jaxsv's own field
    out = nd.rk4_solve(z0, 2, 1, dt, Pv, scale, np.full(4, command))
    np.testing.assert_allclose(out[1], z1, rtol=1e-10, atol=1e-12)
    # the batch over cores gives the single solve's result; outputs every `every` steps
    zb = nd.rk4_batch(np.stack([z0, z0]), 2, 2, dt, np.stack([Pv, Pv]), np.stack([scale, scale]), np.full(4, command))
    np.testing.assert_array_equal(zb[1, 1], out[2])


DREHSV_SUPPLIES = ("supply1", "supply2", "pilot_supply1", "pilot_supply2")


def _drehsv_case(faults, temperature_K):
    from jaxsv import parameters as P

    p = jaxsv.apply_faults(jaxsv.load_params("drehsv"), faults)
    for section in DREHSV_SUPPLIES:  # the oil of every circuit at one temperature
        p = P.replace(p, f"{section}.temperature", temperature_K)
    return p


def test_compiled_drehsv_rhs_equals_jaxsv_rhs_at_random_states_and_parameters():
    from experiments import numba_drehsv as nd

    system = jaxsv.get_family("drehsv").bench_systems()[0]
    rhs = jax.jit(system.rhs)  # one compilation serves every case (an eager call is slow)
    channel = ("i", "theta", "omega", "x_g", "v_g", "P1", "P2")
    assert system.state_names == tuple(f"{s}[{k}]" for s in channel for k in range(4)) + ("x_v", "v_v") + tuple(
        f"y[{k}]" for k in range(4))
    rng = np.random.default_rng(13)
    d = np.empty(nd.N_STATES)
    # healthy, coils cut (whole and half way), nozzles clogged on either system, worn edges, a
    # system losing pressure, at random temperatures (-40 to 120 C)
    cases = ({}, {"coil_cut_2": 1.0, "coil_cut_3": 0.5}, {"nozzle_clog_left_1": 0.2}, {"nozzle_clog_right_2": 0.4},
             {"edge_wear_2": 2e-5, "edge_wear_1": 5e-6}, {"system_lost_1": 0.5, "nozzle_clog_left_2": 0.1})
    for faults in cases:
        p = _drehsv_case(faults, rng.uniform(233.15, 393.15))
        Pv = nd.parameter_vectors(p)
        scale = nd.state_scales(Pv)
        np.testing.assert_allclose(np.asarray(system.state_scales(p)), scale, rtol=1e-14)
        x0 = nd.rest_state(Pv)
        np.testing.assert_allclose(np.asarray(system.initial_state(p)), x0, rtol=1e-13, atol=1e-9)
        for _ in range(4):
            x = x0 + scale * rng.uniform(-0.6, 0.6, nd.N_STATES)
            command = rng.uniform(-0.015, 0.015)
            nd.rhs(x, command, Pv, d)
            dj = np.asarray(rhs(0.0, jnp.asarray(x), {"current": command, "load_pressure": 0.0}, p))
            assert np.max(np.abs(d - dj) / (np.abs(dj) + scale)) < 1e-10, faults
    # a batch of parameter sets gives each set's vector
    batch = jax.vmap(lambda T: _drehsv_case({"nozzle_clog_left_1": 0.1}, T))(jnp.array([250.0, 350.0]))
    np.testing.assert_array_equal(nd.parameter_vectors(batch)[1], nd.parameter_vectors(_drehsv_case({"nozzle_clog_left_1": 0.1}, 350.0)))
    # the scaled field and its compiled Jacobian: one forward-difference column against a central difference of the field
    z = x0 / scale + rng.uniform(-0.2, 0.2, nd.N_STATES)
    J = nd.scaled_jacobian(z, 0.0, Pv, scale, 0.005)
    h = 1e-6
    e = np.zeros(nd.N_STATES)
    e[nd.S_XV] = h
    col = (nd.scaled_rhs(z + e, 0.0, Pv, scale, 0.005) - nd.scaled_rhs(z - e, 0.0, Pv, scale, 0.005)) / (2 * h)
    np.testing.assert_allclose(J[:, nd.S_XV], col, rtol=1e-4, atol=1e-6 * np.max(np.abs(col)))
