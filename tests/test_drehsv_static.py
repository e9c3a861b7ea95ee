"""DREHSV (seed 002) against the paper's headline figures and trends, with tolerance bands:
pressure gain, leakage, flow gain, the nozzle-clog and edge-wear trends of sec. 4.2-4.3, the
small-signal bandwidth with 4 coils and its fall with fewer, and the Table 5 sine.

Steady states are solved once per module by the static analysis (blocked ports, no-load ports),
whose compiled continuation the conformance suite shares.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsv import parameters as P
from jaxsv.analysis import OperatingPoint, linearize, servo_metrics
from jaxsv.analysis import static as st
from jaxsv.faults import apply_fault
from jaxsv.params import load_params
from jaxsv.valves import drehsv_dynamics as D
from jaxsv.valves.drehsv_family import FAMILY

pytestmark = pytest.mark.slow  # the DREHSV's static curves, bandwidth and Table 5: compile-heavy (about 2 min): outside the fast tier

L_MIN, BAR, MA = 1e-3 / 60.0, 1e5, 1e-3
D_BLOCKED = 0.02 * MA  # commands +-20 uA about the null: |P_L| ~ 35 bar
D_FLOW = 0.5 * MA


@pytest.fixture(scope="module")
def p():
    return load_params("drehsv")


def _curves(curve, system, variants, commands, names):
    """Outputs ``names`` [variant, command] of steady states by the static analysis (one
    compiled continuation, shared with the conformance suite's static curves)."""
    cs = [curve(system, q, jnp.asarray(commands)) for q in variants]
    assert all(bool(jnp.all(c.ok)) for c in cs)
    return {n: np.stack([np.asarray(c[n]) for c in cs]) for n in names}, cs


@pytest.fixture(scope="module")
def blocked(p):
    """Blocked ports: healthy, edges of system 1 worn 12 and 22 um; commands -d, 0, +d."""
    variants = [p, apply_fault(p, "edge_wear_1", 12e-6), apply_fault(p, "edge_wear_1", 22e-6)]
    return _curves(st.pressure_curve, FAMILY.bench_systems()[1], variants, (-D_BLOCKED, 0.0, D_BLOCKED),
                   ("P_L", "Q_pilot", "Q_spool_supply"))[0]


@pytest.fixture(scope="module")
def no_load(p):
    """No-load ports: healthy, left nozzle of system 1 clogged 10 and 20 %, edges worn 22 um;
    commands 0, +d, half the rated command."""
    variants = [p, apply_fault(p, "nozzle_clog_left_1", 0.1), apply_fault(p, "nozzle_clog_left_1", 0.2),
                apply_fault(p, "edge_wear_1", 22e-6)]
    i_half = 0.5 * float(p.loop.i_rated)
    out, cs = _curves(st.flow_curve, FAMILY.bench_systems()[0], variants, (0.0, D_FLOW, i_half), ("Q_L",))
    return out["Q_L"], np.asarray(cs[0].states), i_half


def test_pressure_gain_and_null_leakage(blocked):
    P_L = blocked["P_L"]
    gain = (P_L[:, 2] - P_L[:, 0]) / (2 * D_BLOCKED) / (BAR / MA)
    # near-null slope of the healthy valve; the paper's 1659 (simulation) / 1553 (test) bar/mA
    assert 1553 * 0.9 < gain[0] < 1659 * 1.1
    power, pilot = blocked["Q_spool_supply"][:, 1] / L_MIN, blocked["Q_pilot"][:, 1] / L_MIN
    assert power[0] == pytest.approx(0.935, rel=0.10) or 0.935 <= power[0] <= 0.969
    assert pilot[0] == pytest.approx(0.592, rel=0.10)
    # sec. 4.3: worn edges lower the pressure gain near the null, raise the null leakage
    # sharply, leave the pilot leakage alone
    assert gain[0] > gain[1] > gain[2]
    assert power[2] > 2.5 * power[0] and power[1] > 1.5 * power[0]
    np.testing.assert_allclose(pilot, pilot[0], rtol=1e-3)


def test_flow_gain_and_clogging(no_load):
    Q, _, i_half = no_load
    # secant flow gain at half the rated command against the paper's 4.253 (simulation) / 4.715 (test)
    secant = Q[0, 2] / i_half / (L_MIN / MA)
    assert 4.253 * 0.9 < secant < 4.715
    null_slope = (Q[:, 1] - Q[:, 0]) / D_FLOW
    slope = (Q[:, 2] - Q[:, 1]) / (i_half - D_FLOW)  # away from the null
    bias = -Q[:, 0] / slope / MA  # zero bias [mA]: the command that brings the flow to zero
    # sec. 4.2: the zero bias grows with the clog, the flow gain stays
    assert abs(bias[0]) < 1e-6 and 0.05 < abs(bias[1]) < abs(bias[2])
    np.testing.assert_allclose(slope[1:3], slope[0], rtol=0.05)
    # sec. 4.3: worn edges raise the flow gain near the null
    assert null_slope[3] > 1.1 * null_slope[0]


def test_small_signal_bandwidth(p, no_load):
    """The linear model at the null (friction removed: its smoothing would stick the spool):
    -3 dB and -90 deg within 10 % of the paper's 39.8 / 31.4 Hz with 4 coils, both falling
    as coils are cut."""
    _, x, _ = no_load
    loop = FAMILY.bench_systems()[0]
    q = P.replace(P.replace(p, "spool.F_coulomb", 0.0), "spool.F_stiction", 0.0)
    op = OperatingPoint(jnp.asarray(x[0]), {"current": jnp.asarray(0.0), "load_pressure": jnp.asarray(0.0)},
                        jnp.zeros(()), jnp.asarray(True), jnp.zeros((), jnp.int32), loop.state_names)
    bw = []
    for c in ([1, 1, 1, 1], [1, 1, 0, 0], [1, 0, 0, 0]):
        ss = linearize(loop, D.with_coils(q, jnp.array(c, float)), op, inputs=["current"], outputs=["x_v", "Q_L"])
        m = servo_metrics(ss.siso("current", "x_v"), freq_Hz=jnp.logspace(0, 3, 300))
        bw.append((float(m.bandwidth_3dB_Hz), float(m.bandwidth_90deg_Hz)))
    assert bw[0][0] == pytest.approx(39.835, rel=0.10) and bw[0][1] == pytest.approx(31.386, rel=0.10)
    assert bw[0][0] > bw[1][0] > bw[2][0] and bw[0][1] > bw[1][1] > bw[2][1]


def test_table5_sine(p):
    """0.8 mm 1 Hz sine from rest: peak and its time within 10 % of Table 5 with 4 coils; one
    coil peaks later and lower."""
    batch = jax.vmap(lambda c: D.with_coils(p, c))(jnp.array([[1.0, 1, 1, 1], [1.0, 0, 0, 0]]))
    peak, t, ok = jax.vmap(D.sine_peak)(batch)
    assert bool(jnp.all(ok))
    assert float(peak[0]) * 1e3 == pytest.approx(0.798, rel=0.10) and float(t[0]) == pytest.approx(0.271, rel=0.10)
    assert float(t[1]) == pytest.approx(0.286, rel=0.10)
    assert float(t[1]) > float(t[0]) and float(peak[1]) < float(peak[0])
