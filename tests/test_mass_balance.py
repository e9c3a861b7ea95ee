"""Conservation: the continuity equation of the blocked ports and steady flow through a load."""

import jax.numpy as jnp
import numpy as np

import jaxsv
from jaxsv.signals import Step


def test_blocked_ports_obey_dP_dt_equals_beta_Q_over_V(moog31):
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), jaxsv.BlockedPorts())
    x = system.initial_state(moog31)
    names = system.state_names
    # an off-null state: spool open, port pressures apart
    x = x.at[names.index("x_v")].set(4e-5).at[names.index("P_A")].set(14e6).at[names.index("P_B")].set(6e6)
    u = {"current": 1e-3}
    dx = system.rhs(0.0, x, u, moog31)
    out = system.outputs(0.0, x, u, moog31)
    oil = jaxsv.systems.hydraulic_context(moog31).oil
    V = float(moog31.ports.V_port)
    np.testing.assert_allclose(dx[names.index("P_A")], oil.beta(14e6) * out["Q_A"] / V, rtol=1e-12)
    np.testing.assert_allclose(dx[names.index("P_B")], -oil.beta(6e6) * out["Q_B"] / V, rtol=1e-12)
    assert float(out["Q_A"]) > 0 and float(out["Q_B"]) > 0  # flow into A, out of B for x_v > 0


def test_steady_flow_through_a_leak_free_ram_has_QA_equal_QB(moog31):
    """A free ram at constant speed: Q_A = A_p v_p = Q_B when nothing leaks."""
    p = jaxsv.parameters.replace(moog31, "actuator.Cip", 0.0)
    p = jaxsv.parameters.replace(p, "actuator.stroke", 1.0)  # keep it off its stops
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), jaxsv.ActuatorLoad())
    ts = jnp.linspace(0.0, 0.03, 31)
    r = jaxsv.simulate(system, p, Step(2e-3), ts)
    QA, QB, v = float(r["Q_A"][-1]), float(r["Q_B"][-1]), float(r["v_p"][-1])
    np.testing.assert_allclose(QA, QB, rtol=1e-6)
    np.testing.assert_allclose(QA, float(p.actuator.Ap) * v, rtol=1e-4)  # ram still settling: 2e-5


def test_pilot_chambers_balance_at_rest(moog31, open_loop):
    """At rest the pilot inflow through the upstream orifices leaves through the nozzles."""
    x = open_loop.initial_state(moog31)
    dx = open_loop.rhs(0.0, x, {"voltage": 0.0, "load_pressure": 0.0}, moog31)
    n = open_loop.state_names
    ps = float(moog31.supply.pressure)
    # the closed-form bridge balance is turbulent; the regularised law differs by < 1e-4 Ps/s-scale
    assert abs(float(dx[n.index("P1")])) * 1e-3 < 1e-3 * ps
    np.testing.assert_allclose(dx[n.index("P1")], dx[n.index("P2")], rtol=1e-12)
