"""The direct-drive valve of seed 003: coupled coils (current decay, flux summation, power
balance), the force motor, the partial short's regular limit, friction, the fixed-step RK4
option, and the built-in test (API and ``jaxsv bit``) with the paper's verdicts."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv import parameters as P
from jaxsv.components.elastoplastic import VELOCITY_WIDTH
from jaxsv.components.force_motor import TURN_FLOOR, own_dispersion
from jaxsv.signals import Step
from jaxsv.valves.ddv_bit import built_in_test
from jaxsv.valves.ddv_family import FAMILY

pytestmark = pytest.mark.slow  # the built-in test compiles a vmapped implicit solve (~40 s)


@pytest.fixture(scope="module")
def p():
    return jaxsv.load_params("ddv")


def _coils(p, **values):
    c = p.coils
    for k, v in values.items():
        c = P.replace(c, k, jnp.asarray(v, dtype=jnp.float64))
    return c


def test_total_short_with_zero_drive_decays_with_its_L_over_R(p):
    """Coil 1 totally shorted, the other three open: the shorted loop's current decays as
    di/dt = -(R_c / L_self) i (to the turn floor's eps^2)."""
    c = _coils(p, short=[1.0, 0, 0, 0], connected=[1.0, 0, 0, 0])
    k = jnp.asarray([0.1, 0.0, 0.0, 0.0])
    T = c.T_ref
    di, dk = c.current_rates(jnp.zeros(4), k, jnp.zeros(4), 0.0, 80.0, T)
    np.testing.assert_allclose(dk[0] / k[0], -c.R_c[0] / c.L_self, rtol=5 * TURN_FLOOR**2)
    assert np.all(np.asarray(di) == 0.0) and np.all(np.asarray(dk[1:]) == 0.0)


def test_power_balance_of_the_coupled_coils(p):
    """Electrical power in = resistive loss + rate of magnetic energy + mechanical power
    K_b v M, at an arbitrary state with a partial short (eqs. 5-7)."""
    c = _coils(p, short=[0.3, 0.0, 0.6, 0.0])
    i = jnp.asarray([0.05, -0.02, 0.08, 0.11])
    k = jnp.asarray([0.3, 0.0, -0.2, 0.0])
    i_com = jnp.asarray([0.1, 0.0, 0.05, 0.12])
    v, K_b, T = 0.02, 80.0, c.T_ref
    di, dk = c.current_rates(i, k, i_com, v, K_b, T)
    g = c.fractions()
    cur, rates = jnp.concatenate([i, k]), jnp.concatenate([di, dk])
    L = c.L_mutual * jnp.outer(g, g) + jnp.diag(own_dispersion(g) * (c.L_self - c.L_mutual))
    R = jnp.concatenate([c.R_c, c.R_c]) * (g + TURN_FLOOR**2)
    p_in = jnp.sum(c.amplifier_voltage(i_com, i) * i)
    p_out = jnp.sum(R * cur**2) + cur @ L @ rates + K_b * v * jnp.sum(g * cur)
    np.testing.assert_allclose(p_in, p_out, rtol=1e-12)
    np.testing.assert_allclose(c.mmf(i, k), jnp.sum(g * cur), rtol=1e-14)


def test_force_motor_null_slopes_and_flux_summation(p):
    """At the null the force is K_F times the flux-summed current exactly (eq. 4: f0 = f2 = 0
    there), its stiffness is the magnet's K_m, and force is odd in (x, M) together."""
    m = p.motor
    T = m.T_ref
    M = jnp.asarray([0.01, 0.1, 0.5])
    np.testing.assert_allclose(m.force(0.0, M, T), m.K_F * M, rtol=1e-12)
    np.testing.assert_allclose(jax.grad(lambda x: m.force(x, 0.0, T))(0.0), m.K_m, rtol=1e-12)
    np.testing.assert_allclose(m.force(3e-4, 0.2, T), -m.force(-3e-4, -0.2, T), rtol=1e-12)
    assert m.force(5e-4, 0.2, T) > m.force(0.0, 0.2, T) + m.K_m * 5e-4  # the force gain grows off centre (f1 even, f2 odd)
    assert m.force(0.0, 0.1, T + 50.0) < m.force(0.0, 0.1, T)  # Sm-Co loses remanence when hot


def test_elastoplastic_friction_sticks_then_slides(p):
    """Eqs. 9-11: no slip inside z_st (dz/dt = v), steady sliding at z_sl (dz/dt = 0), the
    breakaway force K_fr z_sl."""
    f = p.friction
    z_st = f.stick_ratio * f.z_sl
    np.testing.assert_allclose(f.rate(0.9 * z_st, 1e-3), 1e-3, rtol=1e-12)
    np.testing.assert_allclose(f.rate(f.z_sl, 1e-3), 0.0, atol=2 * VELOCITY_WIDTH)  # |v| smoothed over VELOCITY_WIDTH
    assert 0.0 < float(f.rate(0.5 * (z_st + f.z_sl), 1e-3)) < 1e-3
    np.testing.assert_allclose(-f.force(f.z_sl, 0.0), f.sliding_force, rtol=1e-12)


def _step_response(system, params, settings=None, amplitude=0.025, duration=0.1):
    ts = jnp.linspace(0.0, duration, 101)
    return jaxsv.simulate(system, params, {"current": Step(amplitude, start=1e-3)}, ts, settings=settings)


def test_partial_short_is_regular_at_zero_and_fixed_step_rk4_agrees(p):
    """A short of 1e-6 of the turns is the healthy valve to solver tolerance (the shorted-loop
    state is always there); the paper's fixed-step RK4 at 18.5 us gives the adaptive implicit
    default's response."""
    no_load, _ = FAMILY.bench_systems()
    assert no_load.default_solver == "kvaerno5"
    healthy = _step_response(no_load, p)
    tiny = _step_response(no_load, jaxsv.apply_fault(p, "partial_short_2", 1e-6))
    np.testing.assert_allclose(tiny["x_v"], healthy["x_v"], atol=1e-6 * 1e-3)
    assert np.all(np.asarray(healthy["i_short_2"]) == 0.0)
    rk4 = _step_response(no_load, p, jaxsv.SolverSettings(solver="rk4", dt=18.5e-6, max_steps=10_000))
    np.testing.assert_allclose(rk4["x_v"], healthy["x_v"], atol=1e-4 * 1e-3)
    with pytest.raises(ValueError, match="fixed step"):
        jaxsv.SolverSettings(solver="rk4")


def test_built_in_test_verdicts_of_the_paper(p):
    """Sec. 4.1: with i_BIT = i_max and dx_th = 0.1 x_max a 20 % short of coil 1 passes (a
    dormant failure), 50 % and a total short fail, the healthy valve passes at -40 and 120 C;
    the shorted section's transient is the stronger the smaller the short."""
    cases = [("partial_short_1", 0.0, 40.0), ("partial_short_1", 0.2, 40.0), ("partial_short_1", 0.5, 40.0),
             ("total_short_3", 1.0, 40.0), ("partial_short_1", 0.0, -40.0), ("partial_short_1", 0.0, 120.0)]
    results = [built_in_test(P.replace(jaxsv.apply_fault(p, f, m), "supply1.temperature", t + 273.15), p) for f, m, t in cases]
    r = jax.tree.map(lambda *xs: jnp.stack(xs), *results)
    detected = np.asarray(r.detected)
    assert bool(jnp.all(r.ok))
    np.testing.assert_allclose(r.x_nominal[0, 0], 0.4 * p.spool.x_max, rtol=0.15)  # Fig. 7b: ~0.4 x_max
    assert not detected[0].any() and not detected[4].any() and not detected[5].any()
    assert not detected[1].any(), "a 20 % short passes the test (dormant failure)"
    assert detected[2].tolist() == [True, False, False, False]
    assert detected[3].tolist() == [False, False, True, False]
    peak = np.asarray(r.i_short_peak)
    assert peak[1, 0] > peak[2, 0] > 0.0 and peak[1, 1:].max() == 0.0


def test_bit_command(p, capsys, tmp_path):
    """``jaxsv bit --json`` prints the per-coil verdict; a family without a test is refused."""
    from jaxsv.cli import main

    assert main(["bit", "--params", "ddv", "--fault", "partial_short_2=50%", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["detected"] for c in out["coils"]] == [False, True, False, False]
    assert out["coils"][1]["margin_mm"] > 0 > out["coils"][0]["margin_mm"]
    assert main(["bit", "--params", "moog31", "--quiet"]) == 2
    assert "no built-in test" in capsys.readouterr().err
