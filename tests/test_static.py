"""Static characteristics (SAE ARP 490 figures) and the datasheet: hand calculations, steady
against quasi-static curves, friction hysteresis, nozzle clogging, the CLI.

The expensive pieces (the steady solvers of the two bench set-ups, the stiff sweep simulation,
the linearisation) compile once per session: every test below reuses the module fixtures or
calls the same functions with the same grid sizes."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import fsolve

import jaxsv
from jaxsv import cli, units
from jaxsv.analysis import static as st
from jaxsv.analysis.datasheet import DATASHEET_KEYS, datasheet
from jaxsv.analysis.static_figures import _interp_zero
from jaxsv.systems import hydraulic_context

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

PSI = 6894.757293168361


@pytest.fixture(scope="module")
def bench():
    return st.bench_systems(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def healthy(moog31):
    return st.static_characteristics(jaxsv.TwoStageValve(drive="current"), moog31)


@pytest.fixture(scope="module")
def sheet(moog31, healthy):
    return datasheet(moog31)


@pytest.fixture(scope="module")
def oil(moog31):
    ctx = hydraulic_context(moog31)
    return float(ctx.oil.rho), float(ctx.oil.mu), float(ctx.Ps - ctx.Pr)


# ---- hand calculations -------------------------------------------------------------------------


def test_static_gain_is_the_feedback_spring_balance(moog31, healthy):
    """Mechanical feedback: at steady state the feedback-spring torque balances the motor
    torque, so x_v / i -> K_t / ((r + b) K_f) for a stiff pilot (0.0301 mm/mA); the finite pilot
    pressure gain leaves the spring slightly deflected, so the model's gain is a little lower."""
    tm, fb = moog31.torque_motor, moog31.feedback_spring
    hand = float(tm.Kt / (fb.arm * fb.Kf))
    g = float(healthy.figures.static_gain)
    assert 0.985 * hand < g < hand


def test_no_load_flow_gain_is_the_orifice_equation(moog31, healthy, oil):
    """No-load flow of a critical-centre valve (Merritt): each of the two open edges drops
    (Ps - Pr) / 2, so Q_L = C_d w x_v sqrt((Ps - Pr) / rho); per mA that is the orifice factor
    times the spool position per mA."""
    rho, _, dP = oil
    po = moog31.ports
    hand = float(po.Cd * po.w) * np.sqrt(dP / rho) * float(healthy.figures.static_gain)
    np.testing.assert_allclose(float(healthy.figures.flow_gain), hand, rtol=5e-3)
    # 2.03 L/min/mA, and 16.2 L/min at 8 mA and 3000 psi
    b = healthy.figures.bench()
    assert 1.9 < b["no_load_flow_gain_L_min_per_mA"] < 2.2 and 15.0 < b["rated_flow_L_min"] < 17.5


def test_flow_load_family_follows_the_square_root_law(moog31, bench, oil):
    """Merritt's pressure-flow curve at fixed spool position: Q_L(P_L) = Q_L(0) sqrt(1 - P_L / (Ps - Pr))
    for positive current (the load pressure opposes the flow), sqrt(1 + P_L / ...) for negative."""
    _, _, dP = oil
    ir = float(moog31.torque_motor.i_rated)
    currents = np.array([-ir, -0.5 * ir, 0.5 * ir, ir])
    loads = np.array([-0.5, 0.0, 0.5]) * dP
    fam = st.flow_pressure_family(bench[0], moog31, currents, loads)
    assert bool(jnp.all(fam.ok))
    q = np.asarray(fam.Q_L)
    for j, i in enumerate(currents):
        s = np.sign(i)
        np.testing.assert_allclose(q[j, 2] / q[j, 1], np.sqrt(1.0 - s * 0.5), rtol=1e-2)
        np.testing.assert_allclose(q[j, 0] / q[j, 1], np.sqrt(1.0 + s * 0.5), rtol=1e-2)


def test_pressure_gain_against_steady_solves_and_merritt(moog31, bench, healthy, oil):
    """Blocked-port pressure gain. Checked: (1) the local slope at the null equals a central
    difference of two independent steady blocked-port solves (scipy's fsolve, MINPACK hybrid
    Powell, from rest) at +-0.1 uA; (2) those solves at the reported +-40 % currents give
    P_L = -+0.4 (Ps - Pr), so the average-slope figure is what the curve says; (3) against
    the closed form of a critical centre with rounded corners (GeometricSpoolPorts): each edge's
    null passage gap_0 = sqrt(R^2 + (c_r + R)^2) - R opens at d gap / dh = R / (gap_0 + R), so
    K_p0 = K_q0 / K_c0 = 2 (Ps - Pr) R / (gap_0 (gap_0 + R)) [Pa/m] whatever the flow regime,
    times x_v / i; the curve flattens away from the null (the +-40 % average is lower);
    (4) it is large: P_L saturates within a few % of rated current."""
    blocked = bench[1]
    pg = healthy.pressure
    rho, mu, dP = oil
    scale = blocked.state_scales(moog31)
    rhs = jax.jit(lambda z, i: blocked.rhs(0.0, z * scale, {"current": i}, moog31) / scale / 1e4)
    jac = jax.jit(jax.jacfwd(rhs))

    def P_L(i):
        """MINPACK's hybrid Powell method on the blocked-port steady state, from rest."""
        z0 = np.asarray(blocked.initial_state(moog31) / scale)
        z, info, ier, msg = fsolve(lambda z: np.asarray(rhs(z, i)), z0, fprime=lambda z: np.asarray(jac(z, i)),
                                   xtol=1e-13, full_output=True)
        assert ier == 1 and np.max(np.abs(info["fvec"])) < 1e-9, msg
        a, b = blocked.state_names.index("P_A"), blocked.state_names.index("P_B")
        return float(z[a] * scale[a] - z[b] * scale[b])

    i0, h = float(healthy.figures.null_bias), 1e-7
    fd = (P_L(i0 + h) - P_L(i0 - h)) / (2 * h)
    np.testing.assert_allclose(float(pg.null_slope), fd, rtol=2e-3)
    np.testing.assert_allclose(P_L(float(pg.current_high)) / (0.4 * dP), 1.0, rtol=1e-2)
    np.testing.assert_allclose(P_L(float(pg.current_low)) / (0.4 * dP), -1.0, rtol=1e-2)

    po = moog31.ports
    R, c = float(po.edge_radius), float(po.c_r)
    gap0 = np.hypot(R, c + R) - R
    rounded = 2 * dP * R / (gap0 * (gap0 + R)) * float(healthy.figures.static_gain)
    np.testing.assert_allclose(float(pg.null_slope), rounded, rtol=0.03)
    assert 0.7 < float(pg.gain) / float(pg.null_slope) < 1.0
    ir = float(moog31.torque_motor.i_rated)
    assert float(pg.gain) * ir > 20 * dP


def test_leakage_against_hand_calculation(moog31, bench, healthy, oil):
    """Null leakage at blocked ports: the power stage's two supply edges, each a slit of
    gap_0 = sqrt(R^2 + (c_r + R)^2) - R under half the supply, pass dp / (R_l^4 + R_t^2
    dp^2)^(1/4) with R_l = Re_cr mu / (4 C_d^2 w gap_0^2), R_t = rho / (2 (C_d w gap_0)^2)
    (the orifice blend; about 0.55 x Merritt's laminar pi w c_r^2 (Ps - Pr) / (32 mu): the
    slit is partly turbulent at 3000 psi); the pilot bridge at the null passes 2 C_d0 A_0
    sqrt((Ps - Pr) / rho) (each upstream orifice drops half the supply); the total is their sum."""
    rho, mu, dP = oil
    f = healthy.figures
    po, pil = moog31.ports, moog31.pilot
    R, c, w, Cd = float(po.edge_radius), float(po.c_r), float(po.w), float(po.Cd)
    gap0 = np.hypot(R, c + R) - R
    r_l, r_t = float(po.Re_cr) * mu / (4 * Cd**2 * w * gap0**2), rho / (2 * (Cd * w * gap0) ** 2)
    slit = 0.5 * dP / (r_l**4 + (0.5 * r_t * dP) ** 2) ** 0.25  # one edge at dp = (Ps - Pr) / 2
    np.testing.assert_allclose(float(f.spool_leakage), 2 * slit, rtol=1e-3)
    assert 0.3 < 2 * slit / (np.pi * w * c**2 * dP / (32 * mu)) < 0.7
    bridge = 2 * float(pil.Cd0) * np.pi * float(pil.D01) ** 2 / 4 * np.sqrt(dP / rho)
    np.testing.assert_allclose(float(f.pilot_leakage), bridge, rtol=1e-2)
    np.testing.assert_allclose(float(f.null_leakage), float(f.pilot_leakage + f.spool_leakage), rtol=1e-12)
    # the leakage curve peaks at the null (critical centre) and falls to the pilot flow away from
    # it: well beyond the null region (+-0.2 mA, the clearance and corner radius) the covered
    # lands (57 um at a quarter of rated current) leak laminarly, a fraction of the null value
    lk = healthy.pressure.curve
    q = np.asarray(lk["Q_supply"])
    assert np.argmax(q) in (len(q) // 2 - 1, len(q) // 2, len(q) // 2 + 1)
    away = st.leakage(bench[1], moog31, current=0.25 * float(moog31.torque_motor.i_rated))
    assert float(away.total) < 0.6 * q.max() and float(away.spool) < 0.25 * float(f.spool_leakage)


# ---- flow figures --------------------------------------------------------------------------------


def test_healthy_flow_figures(healthy):
    f = healthy.figures
    assert abs(float(f.null_bias)) < 1e-9
    assert abs(float(f.symmetry)) < 1e-6
    assert 0 <= float(f.linearity) < 1e-3


def test_flow_figures_see_an_asymmetric_curve():
    """On a synthetic curve with gains 2 and 1 per polarity around a null at 0.1 the figures
    are the definitions: polarity gains, symmetry (2 - 1) / 2, the least-squares line through
    the null, linearity as the largest current deviation from it."""
    i = jnp.linspace(-1.0, 1.0, 41)
    q = jnp.where(i > 0.1, 2.0 * (i - 0.1), 1.0 * (i - 0.1))
    curve = st.StaticCurve(i, i, {"Q_L": q}, jnp.ones(41, bool), None, "current", (("Q_L", "m^3/s"),))
    f = st.flow_figures(curve, 1.0)
    np.testing.assert_allclose(float(f.null_bias), 0.1, atol=1e-12)
    np.testing.assert_allclose([float(f.flow_gain_positive), float(f.flow_gain_negative)], [2.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(float(f.symmetry), 0.5, rtol=1e-12)
    d = i - 0.1
    K = float(jnp.sum(d * q) / jnp.sum(d * d))
    np.testing.assert_allclose(float(f.flow_gain), K, rtol=1e-12)
    np.testing.assert_allclose(float(f.linearity), float(jnp.max(jnp.abs(d - q / K))), rtol=1e-12)
    np.testing.assert_allclose(float(f.rated_flow), 1.8, rtol=1e-12)


def test_clogged_nozzle_shifts_null_and_breaks_symmetry(moog31, bench, healthy):
    """One nozzle 10 % clogged (seed 002 sec. 4.2): the curves shift (null bias), the gain stays,
    the internal leakage falls; over +-rated current the polarities are no longer symmetric."""
    p = jaxsv.apply_fault(moog31, "nozzle_clog_left", 0.1)
    no_load, blocked = bench
    ir = float(moog31.torque_motor.i_rated)
    f = st.flow_figures(st.flow_curve(no_load, p, jnp.linspace(-ir, ir, 41)), ir)
    i0 = float(st.null_bias(no_load, p))
    assert -2e-3 < i0 < -0.5e-3  # clogging nozzle 1 lowers P1: a negative current rebalances
    # the flow curve's zero crossing on its 0.4 mA grid, interpolated through the curved null
    # region (clearance and corner radius), against the refined null bias: within 0.25 % rated
    np.testing.assert_allclose(float(f.null_bias), i0, atol=2e-5)
    assert abs(float(f.symmetry)) > 1e-3 > abs(float(healthy.figures.symmetry))
    np.testing.assert_allclose(float(f.flow_gain), float(healthy.figures.flow_gain), rtol=1e-2)
    lk = st.leakage(blocked, p, current=i0)
    assert float(lk.pilot) < float(healthy.figures.pilot_leakage)


# ---- quasi-static --------------------------------------------------------------------------------


def test_quasi_static_matches_steady_without_friction(moog31, healthy):
    """Frictionless valve: both branches of the slow cycle lie on the steady flow curve once the
    valve's lag is removed (outside the null region, whose curvature over +-0.2 mA, the power
    stage's clearance and corner radius, the 0.4 mA steps of the steady curve do not resolve);
    without removal the branches are displaced by rate x lag, which checks the linearised lag
    against the simulation."""
    steady, sw = healthy.flow, healthy.sweep
    ir = float(moog31.torque_motor.i_rated)
    q_rated = float(healthy.figures.rated_flow)
    for b in (sw.up, sw.down):
        inner = (np.abs(np.asarray(b.current)) < 0.9 * ir) & (np.abs(np.asarray(b.current)) > 0.1 * ir)
        dev = np.asarray(b["Q_L"] - jnp.interp(b.current, steady.current, steady["Q_L"]))[inner]
        assert np.max(np.abs(dev)) < 1e-3 * q_rated
    assert float(healthy.figures.hysteresis) < 5e-4
    lag = float(sw.lag)
    assert 2e-4 < lag < 3e-3  # ~0.85 ms: the spool's first-order time constant class
    raw = st.quasi_static_sweep(st.bench_systems(jaxsv.TwoStageValve(drive="current"))[0], moog31, compensate_lag=False)
    rate = 4 * ir / 2.0
    for b, sign in ((raw.up, 1.0), (raw.down, -1.0)):
        shift = float(_interp_zero(b.current, b["Q_L"]) if sign > 0 else _interp_zero(b.current[::-1], b["Q_L"][::-1]))
        np.testing.assert_allclose(sign * shift, rate * lag, rtol=0.1)


def test_slide_binding_opens_a_hysteresis_loop_that_grows(moog31, bench, healthy):
    """Coulomb friction on the spool: the pilot must add +-F_c to move it, so the branches part
    by a current proportional to F_c (the smooth friction is fully developed at this rate)."""
    ir = float(moog31.torque_motor.i_rated)
    h = {}
    for fc in (1.0, 3.0):
        sw = st.quasi_static_sweep(bench[0], jaxsv.apply_fault(moog31, "slide_binding", fc))
        h[fc] = float(st.hysteresis(sw, ir))
        # the up branch needs more current than the down branch for the same flow
        assert float(_interp_zero(sw.up.current, sw.up["Q_L"])) > 0 > float(
            _interp_zero(sw.down.current[::-1], sw.down["Q_L"][::-1]))
    h0 = float(healthy.figures.hysteresis)
    assert h0 < 5e-4 < 5e-3 < h[1.0] < h[3.0]
    np.testing.assert_allclose(h[3.0] / h[1.0], 3.0, rtol=0.1)
    th = st.threshold(bench[0], jaxsv.apply_fault(moog31, "slide_binding", 3.0))
    assert float(th.threshold) > 5 * float(healthy.figures.threshold)
    assert float(healthy.figures.threshold) < 5e-3


# ---- datasheet -----------------------------------------------------------------------------------


def test_datasheet_keys_and_plausible_values(moog31, healthy, oil, sheet):
    d = sheet
    assert list(d) == list(DATASHEET_KEYS) + ["conditions"]
    assert all(np.isfinite(d[k]) for k in DATASHEET_KEYS)
    rho, _, _ = oil
    # rated flow at 1000 psi valve drop: the orifice law at the rated opening (2.5 gpm class)
    po = moog31.ports
    x_rated = float(healthy.figures.static_gain * moog31.torque_motor.i_rated)
    hand = float(po.Cd * po.w) * x_rated * np.sqrt(1000 * PSI / rho) * 6e4
    np.testing.assert_allclose(d["rated_flow_L_min"], hand, rtol=2e-2)
    np.testing.assert_allclose(d["rated_flow_L_min"] / healthy.figures.bench()["rated_flow_L_min"], np.sqrt(1 / 3), rtol=1e-2)
    assert d["rated_current_mA"] == pytest.approx(8.0)
    assert 0.02 < d["static_gain_mm_per_mA"] < 0.04
    assert 100 < d["pressure_gain_bar_per_mA"] < 1e5
    assert 0 < d["pilot_leakage_L_min"] < d["null_leakage_L_min"] < 3.0
    assert abs(d["null_bias_mA"]) < 1e-6 and abs(d["symmetry_pct"]) < 1e-3
    assert 0 <= d["hysteresis_pct"] < 0.1 and 0 < d["threshold_pct"] < 0.5 and 0 <= d["linearity_pct"] < 0.1
    assert 50 < d["bandwidth_3dB_Hz"] < 2000 and 50 < d["bandwidth_90deg_Hz"] < 3000
    c = d["conditions"]
    assert c["params"] == "moog31" and c["fluid"] == "MIL-H-5606" and c["drive"] == "current"
    np.testing.assert_allclose(c["supply_pressure_MPa"], 3000 * PSI / 1e6)
    np.testing.assert_allclose(c["temperature_C"], 40.0)


@pytest.mark.extended  # other conditions and the voltage drive; the datasheet itself in test_datasheet_keys_and_plausible_values
def test_datasheet_conditions_and_voltage_drive(moog31, sheet):
    """A lower supply lowers the no-load flow gain as sqrt(Ps) and leaves the 1000 psi rated flow;
    the coil's L/R lag makes the voltage-driven bandwidth lower."""
    base = sheet
    low = datasheet(moog31, supply_pressure=1500 * PSI, drive="voltage")
    np.testing.assert_allclose(low["no_load_flow_gain_L_min_per_mA"] / base["no_load_flow_gain_L_min_per_mA"],
                               np.sqrt(0.5), rtol=2e-2)
    np.testing.assert_allclose(low["rated_flow_L_min"], base["rated_flow_L_min"], rtol=1e-2)
    assert low["conditions"]["drive"] == "voltage"
    assert low["bandwidth_3dB_Hz"] < base["bandwidth_3dB_Hz"]
    with pytest.raises(ValueError, match="drive must be"):
        datasheet(moog31, drive="pneumatic")


# ---- command line --------------------------------------------------------------------------------


def test_cli_static_writes_csv_with_units_and_refuses_to_overwrite(tmp_path, capsys, healthy):
    out, png = tmp_path / "flow.csv", tmp_path / "flow.png"
    assert cli.main(["static", "--params", "moog31", "--curve", "flow", "--output", str(out), "--plot", str(png)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["current_mA", "Q_L_L_min", "x_v_mm", "Q_supply_L_min"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], np.linspace(-8, 8, 41), atol=1e-12)
    np.testing.assert_allclose(data[:, 1], units.from_si(np.asarray(healthy.flow["Q_L"]), "L/min"), rtol=1e-8)
    assert png.stat().st_size > 10_000 and "wrote" in capsys.readouterr().out

    out.write_text("precious")
    assert cli.main(["static", "--curve", "flow", "--output", str(out)]) == 2
    assert out.read_text() == "precious" and "refusing to overwrite" in capsys.readouterr().err

    p = tmp_path / "pressure.csv"
    assert cli.main(["static", "--curve", "pressure", "--points", "21", "--output", str(p)]) == 0
    header = p.read_text().splitlines()[0].split(",")
    assert header[:2] == ["current_mA", "P_L_bar"]
    pl = np.loadtxt(p, delimiter=",", skiprows=1)[:, 1]
    assert np.all(np.diff(pl) > 0) and pl[-1] > 150


def test_cli_datasheet_json_and_table(capsys):
    assert cli.main(["datasheet", "--params", "moog31", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) == set(DATASHEET_KEYS) | {"conditions"}
    assert cli.main(["datasheet", "--params", "moog31"]) == 0
    table = capsys.readouterr().out
    assert "pressure_gain" in table and "bar/mA" in table and "1000 psi" in table


@pytest.mark.parametrize(
    "args, message",
    [
        (["static", "--curve", "family", "--method", "quasi-static"], "no quasi-static method"),
        (["static", "--curve", "flow", "--points", "1"], "argument --points: must be >= 3"),
        (["static", "--curve", "flow", "--fault", "nozle=0.1"], "unknown fault 'nozle'"),
        (["static", "--curve", "flow", "--currents-mA", "2,4"], "apply to --curve family only"),
        (["static", "--curve", "family", "--currents-mA", "2,x"], "comma-separated numbers"),
        (["datasheet", "--supply-pressure-MPa", "-3"], "argument --supply-pressure-MPa: must be > 0"),
        (["datasheet", "--temperature-C", "900"], "outside its physical range"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "o.csv"
    extra = ["--output", str(out)] if args[0] == "static" else []
    try:
        rc = cli.main(args + extra)
    except SystemExit as e:  # refused while the command line is read
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jaxsv: error:") and message in err and "\n" not in err
    assert not out.exists()


def test_cli_help_explains_every_option():
    parser, handlers = cli._parser()
    assert {"static", "datasheet"} <= set(handlers)
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("static", "datasheet"):
        for action in sub.choices[name]._actions:
            assert action.help and len(action.help) > 10, (name, action.dest)
