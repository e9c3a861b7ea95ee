"""Steady states against hand calculations from Merritt's linearised valve relations."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.signals import Step


@pytest.fixture(scope="module")
def current_drive():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def steady_5mA(moog31, current_drive):
    ts = jnp.linspace(0.0, 0.03, 31)
    return jaxsv.simulate(current_drive, moog31, Step(5e-3), ts)


def test_spool_position_per_mA(moog31, steady_5mA):
    """Torque and spring balance at the null (flapper nearly centred, turbulent bridge):

    spool:    (P1 - P2) A_v = K_f delta,    delta = x_v + (r + b) theta
    pilot:    P1 - P2 = K_ptheta theta,      K_ptheta = Ps r / x_f0  (blocked pressure sensitivity)
    armature: K_t i = (K_a - K_m) theta + (r + b) K_f delta + r A_N (P1 - P2) c_1 - K_jet theta
    with the jet force terms c_1 = 1 + 16 C_df^2 x_f0^2 / D_N^2 and
    K_jet = r^2 P_n A_N 64 C_df^2 x_f0 / D_N^2 (P_n the nozzle pressure at the null).
    """
    p = moog31
    tm, pil, fb, sp = p.torque_motor, p.pilot, p.feedback_spring, p.spool
    Ps, r, xf0, DN, Cdf = (float(v) for v in (p.supply.pressure, pil.r_flapper, pil.xf0, pil.DN1, pil.Cdf))
    AN = np.pi * DN**2 / 4
    Pn = float(pil.null_pressures(Ps, 0.0)[0])
    K_ptheta = Ps * r / xf0
    c1 = 1 + 16 * Cdf**2 * xf0**2 / DN**2
    K_jet = r**2 * Pn * AN * 64 * Cdf**2 * xf0 / DN**2
    arm, Kf, Av = float(fb.arm), float(fb.Kf), float(sp.Av)
    # theta from the armature balance with delta = K_ptheta A_v theta / K_f
    stiff = float(p.armature.Ka - tm.Km) + arm * K_ptheta * Av + r * AN * c1 * K_ptheta - K_jet
    theta = float(tm.Kt) * 5e-3 / stiff
    x_v = K_ptheta * Av * theta / Kf - arm * theta
    np.testing.assert_allclose(float(steady_5mA["x_v"][-1]), x_v, rtol=1e-2)
    # and the leading-order design formula K_t / ((r + b) K_f) within 2 %
    np.testing.assert_allclose(float(steady_5mA["x_v"][-1]) / 5e-3, float(tm.Kt) / (arm * Kf), rtol=2e-2)


def test_no_load_flow_at_the_opening(moog31, steady_5mA):
    """Open ports (P_A = P_B = Ps/2): two edges in series, each dropping Ps/2, so
    Q = C_d w x_v sqrt(Ps / rho) (seed 000 eq. 13)."""
    ctx = jaxsv.systems.hydraulic_context(moog31)
    x_v = float(steady_5mA["x_v"][-1])
    Q_hand = float(moog31.ports.Cd * moog31.ports.w) * x_v * np.sqrt(float(ctx.Ps) / float(ctx.oil.rho))
    np.testing.assert_allclose(float(steady_5mA["Q_L"][-1]), Q_hand, rtol=1e-2)
    np.testing.assert_allclose(float(steady_5mA["Q_A"][-1]), float(steady_5mA["Q_B"][-1]), rtol=1e-9)


@pytest.mark.slow  # compile-heavy (15-45 s): outside the fast tier
def test_blocked_port_pressures(moog31):
    """Blocked ports: symmetric at the null, P_A -> Ps and P_B -> Pr once the spool opens by
    much more than the radial clearance."""
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), jaxsv.BlockedPorts())
    ts = jnp.linspace(0.0, 0.02, 21)
    Ps = float(moog31.supply.pressure)
    null = jaxsv.simulate(system, moog31, Step(0.0), ts)
    np.testing.assert_allclose(float(null["P_A"][-1]), Ps / 2, rtol=1e-6)
    np.testing.assert_allclose(float(null["P_B"][-1]), Ps / 2, rtol=1e-6)
    open_ = jaxsv.simulate(system, moog31, Step(1e-3), ts)  # 1 mA: ~30 um, 15 x the clearance
    assert float(open_["x_v"][-1]) > 10 * float(moog31.ports.c_r)
    np.testing.assert_allclose(float(open_["P_A"][-1]), Ps, rtol=5e-3)
    assert float(open_["P_B"][-1]) < 5e-3 * Ps


def test_direct_spool_spring_valve(moog31, current_drive):
    """Seed 001's second feedback type: no cantilever (K_f = 0), a centring spring K_s on the
    spool. Then x_v = A_v (P1 - P2) / K_s with the armature balancing the motor against the
    flexure tube and the jets alone (no spool feedback to the armature)."""
    Ks = 6e5
    p = jaxsv.parameters.replace(moog31, "feedback_spring.Kf", 0.0)
    p = jaxsv.parameters.replace(p, "spool.Ks", Ks)
    ts = jnp.linspace(0.0, 0.03, 31)
    r = jaxsv.simulate(current_drive, p, Step(2e-3), ts)
    tm, pil, sp = p.torque_motor, p.pilot, p.spool
    Ps, rf, xf0, DN, Cdf = (float(v) for v in (p.supply.pressure, pil.r_flapper, pil.xf0, pil.DN1, pil.Cdf))
    AN = np.pi * DN**2 / 4
    Pn = float(pil.null_pressures(Ps, 0.0)[0])
    K_ptheta = Ps * rf / xf0
    stiff = float(p.armature.Ka - tm.Km) + rf * AN * (1 + 16 * Cdf**2 * xf0**2 / DN**2) * K_ptheta - rf**2 * Pn * AN * 64 * Cdf**2 * xf0 / DN**2
    theta = float(tm.Kt) * 2e-3 / stiff
    x_v = float(sp.Av) * K_ptheta * theta / Ks
    np.testing.assert_allclose(float(r["x_v"][-1]), x_v, rtol=2e-2)
    np.testing.assert_allclose(float(r["x_v"][-1]), float(sp.Av) * float(r["P1"][-1] - r["P2"][-1]) / Ks, rtol=1e-6)
