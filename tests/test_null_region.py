"""The power stage's null region from the edge geometry (jaxsv.components.GeometricSpoolPorts):
its limits against closed forms (the ideal critical centre of seed 000 eq. 13, laminar annular
leakage, Merritt's critical-centre leakage and underlapped-valve coefficients), finite gradients
at the exact null, no dependence on the smoothing width, and a static fit of the clearance and
corner radius to a made leakage curve."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv import cli, parameters, physics
from jaxsv.analysis.static_curves import bench_systems, pressure_curve
from jaxsv.components import spool_ports
from jaxsv.systems import hydraulic_context

pytestmark = pytest.mark.slow  # the fit compiles the blocked-port steady states (~1 min)

UM = 1e-6
LAPS = ("lap_PA", "lap_AT", "lap_PB", "lap_BT")


@pytest.fixture(scope="module")
def ctx(moog31):
    c = hydraulic_context(moog31)
    return c.oil, float(c.Ps), float(c.Pr)


def ports(params, c_r=None, edge_radius=None, lap=None, Re_cr=None):
    """moog31's power stage with some geometry replaced (SI)."""
    for name, value in (("c_r", c_r), ("edge_radius", edge_radius), ("Re_cr", Re_cr)):
        if value is not None:
            params = parameters.replace(params, f"ports.{name}", value)
    for name in LAPS if lap is not None else ():
        params = parameters.replace(params, f"ports.{name}", lap)
    return params.ports


def edge_flow(po, h, dp, oil):
    """Flow of edge P->A at geometric opening ``h`` [m] under drop ``dp`` [Pa] (supply dp, P_A = 0)."""
    return po.edges(h + po.lap_PA, 0.0, 0.0, dp, 0.0, oil).Q[0]


def bridge(po, x, P_L, Ps, oil):
    """Load flow Q_L [m^3/s] and supply flow [m^3/s] at spool position x, load pressure P_L."""
    e = po.edges(x, 0.5 * (Ps + P_L), 0.5 * (Ps - P_L), Ps, 0.0, oil)
    return 0.5 * (e.Q_A + e.Q_B), e.Q_supply


def null_coefficients(po, Ps, oil):
    """(K_q0 [m^2/s], K_c0 [m^3/(s Pa)], null leakage [m^3/s]) by automatic differentiation."""
    kq = jax.grad(lambda x: bridge(po, x, 0.0, Ps, oil)[0])(0.0)
    kc = -jax.grad(lambda p: bridge(po, 0.0, p, Ps, oil)[0])(0.0)
    return float(kq), float(kc), float(bridge(po, 0.0, 0.0, Ps, oil)[1])


def test_resistance_flow_is_the_orifice_blend(ctx):
    """physics.resistance_flow with r_turbulent = rho / (2 (C_d A)^2), r_laminar = Re_cr mu /
    (2 C_d^2 A D_h) is physics.orifice_flow (the same law in resistances), through zero drop and
    up to 3000 psi; a series laminar resistance adds to r_laminar where the flow is laminar."""
    oil, _, _ = ctx
    rho, mu, nu = float(oil.rho), float(oil.mu), float(oil.nu)
    cd, A, dh, re = 0.61, 2e-8, 3e-6, 12.0
    dp = jnp.array([-2e7, -1e5, -10.0, 0.0, 3.0, 1e4, 1e6, 2e7])
    r_l, r_t = re * mu / (2 * cd**2 * A * dh), rho / (2 * (cd * A) ** 2)
    np.testing.assert_allclose(physics.resistance_flow(r_l, r_t, dp), physics.orifice_flow(cd, A, dh, dp, rho, nu, re),
                               rtol=1e-12, atol=0)
    np.testing.assert_allclose(physics.resistance_flow(r_l, r_t, 1.0, 3 * r_l), 1.0 / (4 * r_l), rtol=1e-9)


def test_sharp_edge_without_clearance_is_the_ideal_critical_centre(moog31, ctx):
    """c_r -> 0, R = 0: an open edge meters seed 000 eq. 13, Q = C_d w h sqrt(2 dp / rho), short
    by no more than a^4 / 4, a = Re_cr mu / (4 C_d h sqrt(rho dp / 2)) (the laminar-turbulent
    blend's first correction), and a covered edge is shut."""
    oil, Ps, _ = ctx
    po = ports(moog31, c_r=1e-8, edge_radius=0.0)
    rho, mu, Cd, w = float(oil.rho), float(oil.mu), float(po.Cd), float(po.w)
    dp = 0.5 * Ps
    for h in np.array([2.0, 20.0, 240.0]) * UM:
        ideal = Cd * w * h * np.sqrt(2 * dp / rho)
        shortfall = 1.0 - float(edge_flow(po, h, dp, oil)) / ideal
        a = float(po.Re_cr) * mu / (4 * Cd * h * np.sqrt(rho * dp / 2))
        assert -((1e-8 / h) ** 2) < shortfall < a**4 / 4 * 1.001  # the slit sqrt(h^2 + c^2) is a little wider
    assert a**4 / 4 < 1e-9  # at the rated opening the ideal law
    assert abs(float(edge_flow(po, -2.0 * UM, dp, oil))) < 1e-6 * ideal
    # the bridge: no null leakage, a pressure sensitivity without bound as c_r -> 0
    kq, kc, leak = null_coefficients(po, Ps, oil)
    assert leak < 1e-6 * ideal and kq / kc > 50 * Ps / UM  # the whole supply within 0.02 um


def test_overlapped_edge_leaks_laminar_annular_flow(moog31, ctx):
    """A land of length L covering the port: Q -> w c^3 dp / (12 mu (L + l_0)) (Merritt ch. 3,
    flow between parallel plates, the annulus unrolled), l_0 = Re_cr c / (48 C_d^2) the slit
    at the corner."""
    oil, _, _ = ctx
    c = 3.0 * UM
    po = ports(moog31, c_r=c, edge_radius=0.0)
    mu, Cd, w = float(oil.mu), float(po.Cd), float(po.w)
    l0 = float(po.Re_cr) * c / (48 * Cd**2)
    dp = 1e5  # 1 bar: laminar
    for L in np.array([50.0, 200.0]) * UM:
        annulus = w * c**3 * dp / (12 * mu * (L + l0))
        np.testing.assert_allclose(float(edge_flow(po, -L, dp, oil)), annulus, rtol=1e-3)


def test_critical_centre_null_leakage_is_merritts(moog31, ctx):
    """Zero lap, sharp corners, the Stokes slit (Re_cr = 128 C_d^2 / pi): in the laminar regime
    (1 um, 0.2 bar supply) the null leakage is Merritt's pi w c_r^2 Ps / (32 mu) within the
    smoothing of the corner kink (1.3 %)."""
    oil, _, _ = ctx
    Cd = float(moog31.ports.Cd)
    po = ports(moog31, c_r=1.0 * UM, edge_radius=0.0, lap=0.0, Re_cr=128 * Cd**2 / np.pi)
    Ps = 2e4
    merritt = np.pi * float(po.w) * float(po.c_r) ** 2 * Ps / (32 * float(oil.mu))
    leak = float(bridge(po, 0.0, 0.0, Ps, oil)[1])
    assert 0.98 < leak / merritt < 1.0


def test_underlapped_valve_has_merritts_null_coefficients(moog31, ctx):
    """Underlap U >> c_r, R: K_q0 = 2 C_d w sqrt(Ps / rho), K_c0 = C_d w U sqrt(Ps / rho) / Ps,
    null leakage 2 C_d w U sqrt(Ps / rho) (Merritt ch. 5, the underlapped valve)."""
    oil, Ps, _ = ctx
    U = 100 * UM
    po = ports(moog31, lap=-U)
    kq, kc, leak = null_coefficients(po, Ps, oil)
    v = float(po.Cd) * float(po.w) * np.sqrt(Ps / float(oil.rho))
    np.testing.assert_allclose(kq, 2 * v, rtol=0.01)
    np.testing.assert_allclose(kc, v * U / Ps, rtol=0.01)
    np.testing.assert_allclose(leak, 2 * v * U, rtol=0.01)


@pytest.mark.parametrize("c, R", [(3.0 * UM, 3.0 * UM), (1.0 * UM, 5.0 * UM), (3.0 * UM, 1.0 * UM)])
def test_rounded_critical_centre_null_pressure_sensitivity(moog31, ctx, c, R):
    """Zero lap, corners of radius R: the null passage gap_0 = sqrt(R^2 + (c + R)^2) - R opens
    at d gap / dh = R / (gap_0 + R), and for any law Q(gap, dp) of the slit's resistances
    (both ~ 1 / gap^2), K_q0 / K_c0 = 2 Ps R / (gap_0 (gap_0 + R)): the null pressure
    sensitivity depends on the geometry alone. K_c0 is the slit's dQ/dp at Ps / 2."""
    oil, Ps, _ = ctx
    po = ports(moog31, c_r=c, edge_radius=R, lap=0.0)
    kq, kc, leak = null_coefficients(po, Ps, oil)
    gap0 = np.hypot(R, c + R) - R
    np.testing.assert_allclose(kq / kc, 2 * Ps * R / (gap0 * (gap0 + R)), rtol=1e-6)
    slope = jax.grad(lambda dp: edge_flow(po, 0.0, dp, oil))(0.5 * Ps)
    np.testing.assert_allclose(kc, float(slope), rtol=1e-9)
    np.testing.assert_allclose(leak, 2 * float(edge_flow(po, 0.0, 0.5 * Ps, oil)), rtol=1e-12)


def test_null_figures_do_not_depend_on_the_smoothing_width(moog31, ctx, monkeypatch):
    """The only smoothing (the kink where the rounded corner meets the covered land) leaves
    the null coefficients alone when its width is divided by 8: to 1e-6 for moog31's rounded
    edges (the kink lies R = 3 um from the null), within 5 % for sharp ones (the kink at the
    null: its slopes tend to the mean of the one-sided ones). The legacy smoothed-edge model's null flow gain falls
    with its smoothing width instead."""
    oil, Ps, _ = ctx
    sharp = ports(moog31, edge_radius=0.0)
    before = [null_coefficients(p, Ps, oil) for p in (moog31.ports, sharp)]
    monkeypatch.setattr(spool_ports, "_KINK", spool_ports._KINK / 8)
    after = [null_coefficients(p, Ps, oil) for p in (moog31.ports, sharp)]
    np.testing.assert_allclose(after[0], before[0], rtol=1e-6)
    np.testing.assert_allclose(after[1], before[1], rtol=0.05)
    kq_nominal = float(moog31.ports.Cd) * float(moog31.ports.w) * np.sqrt(Ps / float(oil.rho))
    assert 0.5 < before[0][0] / kq_nominal < 1.5 and before[1][0] > 0.1 * kq_nominal
    legacy = [spool_ports.SpoolPorts(**{f: getattr(moog31.ports, f) for f in
                                        ("w", "Cd", *LAPS, "c_r", "Re_cr", "V_port")}, edge_radius=r)
              for r in (0.5 * UM, 0.01 * UM)]
    kq_legacy = [null_coefficients(p, Ps, oil)[0] for p in legacy]
    assert kq_legacy[1] < 0.2 * kq_legacy[0]


@pytest.mark.parametrize("R, lap", [(0.0, 0.0), (3.0 * UM, 0.0), (3.0 * UM, -2.0 * UM)])
def test_gradients_are_finite_at_the_exact_null(moog31, ctx, R, lap):
    """d(Q_L, Q_supply)/d(x_v, P_L, c_r, R, lap, Re_cr) at x_v = 0, P_L = 0 (sharp, rounded,
    underlapped edges), and of one edge's flow at zero pressure drop: finite, and equal to
    central finite differences."""
    oil, Ps, _ = ctx
    po = ports(moog31, edge_radius=R, lap=lap)

    def f(z):
        x, P_L, c, r, lp, re = z
        q = eqx.tree_at(lambda m: (m.c_r, m.edge_radius, m.Re_cr, *(getattr(m, n) for n in LAPS)), po,
                        (c, r, re, lp, lp, lp, lp))
        return jnp.stack([*bridge(q, x, P_L, Ps, oil), edge_flow(q, x, P_L, oil)])  # the edge at dp = P_L = 0

    z0 = jnp.array([0.0, 0.0, float(po.c_r), R, lap, float(po.Re_cr)])
    J = np.asarray(jax.jacfwd(f)(z0))
    assert np.all(np.isfinite(J)) and J[0, 0] > 0 and J[0, 1] < 0 < J[2, 1] and np.all(J[1, 2:] != 0)
    for k, h in enumerate([1e-9, 1e2, 1e-9, 1e-9, 1e-9, 1e-3]):
        dz = np.zeros(6)
        dz[k] = h
        fd = (np.asarray(f(z0 + dz)) - np.asarray(f(z0 - dz))) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, rtol=2e-3, atol=1e-7 * float(np.abs(J).max()))


def test_static_fit_recovers_clearance_and_corner_radius_from_a_leakage_curve(moog31, tmp_path):
    """A blocked-port leakage curve near the null made with c_r = 4 um, R = 1.5 um (moog31:
    3 um, 3 um), written as a bench file, fitted with ``jaxsv fit --kind static --curve
    current:leakage --ports blocked --free ports.c_r,ports.edge_radius``: the peak height and
    its width in current tell the two apart, and the fit returns the made values (within 3 %,
    the noise 0.0005 L/min added to the curve and stated to the fit: exit status 0)."""
    truth = {"ports.c_r": 4.0 * UM, "ports.edge_radius": 1.5 * UM}
    made = moog31
    for name, value in truth.items():
        made = parameters.replace(made, name, value)
    currents = np.linspace(-0.5e-3, 0.5e-3, 21)
    curve = pressure_curve(bench_systems(jaxsv.TwoStageValve(drive="current"))[1], made, jnp.asarray(currents))
    assert bool(np.all(curve.ok))
    noise = 0.0005  # L/min, as stated to the fit
    leak = np.asarray(curve.outputs["Q_supply"]) * 6e4 + noise * np.random.default_rng(15).standard_normal(currents.size)
    data = tmp_path / "leakage.csv"
    data.write_text("current (mA),leakage (L/min)\n" + "".join(f"{i * 1e3:.6f},{q:.8f}\n" for i, q in zip(currents, leak)))
    out = tmp_path / "fit"
    rc = cli.main(["fit", str(data), "--kind", "static", "--curve", "current:leakage", "--ports", "blocked",
                   "--free", "ports.c_r,ports.edge_radius", "--noise", f"leakage={noise}L/min", "--out", str(out)])
    assert rc == 0, (out / "report.txt").read_text()
    fitted = jaxsv.load_params(out / "fitted.toml")
    for name, value in truth.items():
        np.testing.assert_allclose(float(parameters.get(fitted, name)), value, rtol=0.03)
