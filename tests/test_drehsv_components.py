"""DREHSV (seed 002) components against hand calculations, and its faults.

Hand calculations: the magnet's MMF and the torque motor's torque constant and magnetic spring
at the null (eqs. 1-5, Table 1), the spring tube's stiffness (eq. 6), the piston area (sec.
3.3), the coil inductance, and the pilot leakage of one system (four nozzles at half the
pilot supply, turbulent curtain flow).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsv import parameters as P
from jaxsv.components.torque_motor import MU0
from jaxsv.faults import apply_fault, list_faults
from jaxsv.params import load_params
from jaxsv.valves.drehsv import DrehsvParams, DrehsvValve
from jaxsv.valves.drehsv_family import FAMILY

L_MIN = 1e-3 / 60.0


@pytest.fixture(scope="module")
def p():
    return load_params("drehsv")


def test_family_registered_and_loaded(p):
    assert isinstance(p, DrehsvParams)
    assert FAMILY.params_type is DrehsvParams
    assert P.get(p, "coils.R[2]") == pytest.approx(400.0)
    assert np.shape(p.coils.turns) == (4,)


def test_magnet_mmf_and_permeability(p):
    m = p.magnet
    mu_p = (0.3 - 0.16) / 20000.0  # (B_ri - B_mi) / |H_mc|
    assert float(m.mu_p) == pytest.approx(mu_p, rel=1e-12)
    assert float(m.E0) == pytest.approx(28e-3 * 0.3 / mu_p, rel=1e-12)  # eq. 4: 1200 A
    # the second form of eq. 4, l_p (-H_mc + B_mi / mu_p), on the same demagnetisation line
    assert float(m.E0) == pytest.approx(28e-3 * (20000.0 + 0.16 / mu_p), rel=1e-12)
    assert float(m.R0) == pytest.approx(0.3e-3 / (MU0 * 15e-6), rel=1e-12)  # eq. 1


def test_torque_constant_and_magnetic_spring_at_null(p):
    """dT/d(di) and dT/dtheta of the nonlinear eq. 5 at the null against Merritt's closed forms
    K_t = 2 (l/l_g) N phi_g and K_m = 4 (l/l_g)^2 R_0 phi_g^2 (exact for K_t, first order for K_m)."""
    m, N = p.magnet, 4200.0
    Kt = jax.grad(lambda i: m.torque(N * i, 0.0))(0.0)
    Km = jax.grad(lambda th: m.torque(0.0, th))(0.0)
    phi_g = 1200.0 / (2.0 * (float(m.Rm) + float(m.R0)))
    Kt_hand = 2.0 * (12e-3 / 0.3e-3) * N * phi_g
    Km_hand = 4.0 * (12e-3 / 0.3e-3) ** 2 * float(m.R0) * phi_g**2
    assert float(Kt) == pytest.approx(Kt_hand, rel=1e-9)
    assert float(Km) == pytest.approx(Km_hand, rel=0.05)
    assert 2.4 < Kt_hand < 2.8 and 5.5 < Km_hand < 6.5  # N m/A, N m/rad


def test_fluxes_solve_the_mmf_balance(p):
    """The gap fluxes satisfy eq. 3 (with the magnet reluctance in the polarising loop) at an
    off-null point, and the torque is eq. 5's l / (mu0 A_g) (phi_13^2 - phi_24^2)."""
    m, N, di, theta = p.magnet, 4200.0, 2e-3, 3e-3
    phi13, phi24 = (float(f) for f in m.fluxes(N * di, theta))
    r = 12e-3 * theta / 0.3e-3
    R1, R2, Rm = float(m.R0) * (1 - r), float(m.R0) * (1 + r), float(m.Rm)
    assert R1 * phi13 - R2 * phi24 == pytest.approx(N * di, rel=1e-10)
    assert Rm * (phi13 + phi24) + R1 * phi13 + R2 * phi24 == pytest.approx(1200.0, rel=1e-10)
    assert float(m.torque(N * di, theta)) == pytest.approx(12e-3 / (MU0 * 15e-6) * (phi13**2 - phi24**2), rel=1e-10)


def test_spring_tube_stiffness(p):
    """Static rotational stiffness with the centre free to slide is E I / L (a cantilever
    under an end moment), and the stiffness matrix of eq. 6 moved to the armature centre is symmetric."""
    a = p.armature
    EI_L = float(a.E * a.I / a.tube_length)
    assert EI_L == pytest.approx(1.2e11 * 0.45e-12 / 4.5e-3, rel=1e-12)  # 12 N m/rad

    def loads(q):
        F, tau = a.tube_loads(q[0], q[1])
        return jnp.stack([tau + a.d1 * F, F])  # generalised forces on (theta, x_g)

    K = np.asarray(jax.jacfwd(loads)(jnp.zeros(2)))
    assert K[0, 1] == pytest.approx(K[1, 0], rel=1e-12)
    # x_g free: K_eff = K_tt - K_tx^2 / K_xx
    assert K[0, 0] - K[0, 1] ** 2 / K[1, 1] == pytest.approx(EI_L, rel=1e-9)
    assert float(a.rotational_stiffness) == pytest.approx(EI_L, rel=1e-12)
    assert EI_L > float(p.magnet.Km)  # the armature is statically stable


def test_piston_area_and_inductance(p):
    assert float(p.spool.A_P) == pytest.approx(52.445e-6, rel=1e-4)  # sec. 3.3
    L = p.coils.inductance_from_circuit(p.magnet)
    np.testing.assert_allclose(np.asarray(p.coils.L), np.asarray(L), rtol=1e-3)


def test_pilot_leakage_at_rest(p):
    """Four nozzles of one system at half the 11.5 MPa pilot supply: 4 C_df pi D_N x_f0
    sqrt(2 (P_p / 2) / rho) = 0.59 L/min (the paper: 0.592 simulated, 0.574 tested)."""
    valve = DrehsvValve()
    sysm = FAMILY.bench_systems()[1]
    x0 = sysm.initial_state(p)
    out = sysm.outputs(0.0, x0, {"current": 0.0}, p)
    rho = float(p.fluid.at(p.pilot_supply1.temperature, 0.5 * p.pilot_supply1.pressure).rho)
    hand = 4 * 0.61 * math.pi * 0.4e-3 * 27.7e-6 * math.sqrt(11.5e6 / rho)
    assert float(out["Q_pilot_1"]) == pytest.approx(hand, rel=0.03)
    assert float(out["Q_pilot_1"]) / L_MIN == pytest.approx(0.592, rel=0.10)
    assert float(out["Q_pilot_2"]) == pytest.approx(float(out["Q_pilot_1"]), rel=1e-12)
    assert set(valve.ports) == {"A1", "B1", "A2", "B2"}


# ------------------------------------------------------------------------------------------
# faults

CONTINUOUS = {"nozzle_clog_left_1": 0.2, "nozzle_clog_right_2": 0.1, "edge_wear_1": 22e-6, "system_lost_2": 0.5,
              "coil_cut_3": 0.5}


def test_fault_list(p):
    names = {f.name for f in list_faults(p)}
    expected = {f"coil_cut_{k}" for k in range(1, 5)} | {f"nozzle_clog_{s}_{n}" for s in ("left", "right") for n in (1, 2)}
    expected |= {"edge_wear_1", "edge_wear_2", "system_lost_1", "system_lost_2"}
    assert names == expected


@pytest.mark.parametrize("name", sorted(CONTINUOUS))
def test_fault_healthy_at_zero_and_local(p, name):
    fault = next(f for f in list_faults(p) if f.name == name)
    healthy = apply_fault(p, name, 0.0)
    for a, b in zip(jax.tree.leaves(healthy), jax.tree.leaves(p)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    faulty = apply_fault(p, name, CONTINUOUS[name])
    changed = {n for n in P.scalar_names(p) if not np.array_equal(np.asarray(P.get(p, n)), np.asarray(P.get(faulty, n)))}
    touched = {n for n in P.scalar_names(p) if any(n == t or n.startswith(t + "[") for t in fault.parameters)}
    assert changed and changed <= touched


def test_coil_combinations(p):
    q = apply_fault(apply_fault(p, "coil_cut_2", 1.0), "coil_cut_4", 1.0)
    np.testing.assert_array_equal(np.asarray(q.coils.connected), [1.0, 0.0, 1.0, 0.0])


def test_faults_batch_and_gradient(p):
    """A vmapped batch of magnitudes, and a finite, non-zero gradient of the right-hand side
    with respect to every continuous fault's magnitude (all at once, at half magnitude)."""
    sysm = FAMILY.bench_systems()[0]
    x0 = sysm.initial_state(p)
    x0 = x0.at[sysm.state_names.index("x_v")].set(1e-4)
    u = {"current": jnp.asarray(1e-3), "load_pressure": jnp.asarray(0.0)}
    names = sorted(CONTINUOUS)

    def g(ms):
        q = p
        for name, m in zip(names, ms):
            q = apply_fault(q, name, m)
        return jnp.sum((sysm.rhs(0.0, x0, u, q) / sysm.state_scales(p)) ** 2)

    d = np.asarray(jax.jit(jax.grad(g))(0.5 * jnp.array([CONTINUOUS[n] for n in names])))
    assert np.all(np.isfinite(d)) and np.all(d != 0.0), dict(zip(names, d))
    batch = jax.vmap(lambda m: apply_fault(p, "edge_wear_1", m))(jnp.array([0.0, 12e-6, 22e-6]))
    np.testing.assert_allclose(np.asarray(batch.ports_1.lap_PA), [-8e-6, -20e-6, -30e-6], rtol=1e-12)
