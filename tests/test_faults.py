"""Faults: the registry, bounds, batching, and the trends of seed 000."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.analysis import frequency_response, linearize, operating_point
from jaxsv.faults import FaultError
from jaxsv.signals import Step


def test_listing_gives_meaning_unit_and_range(moog31):
    faults = {f.name: f for f in jaxsv.list_faults(moog31)}
    for name in ["nozzle_clog_left", "nozzle_clog_right", "orifice_clog_left", "orifice_clog_right",
                 "feedback_spring_loss", "slide_binding", "actuator_internal_leakage"]:
        f = faults[name]
        assert f.description and f.unit and f.bounds[0] <= 0.0 < f.bounds[1]
        assert f.parameters and all(n in jaxsv.parameters.names(moog31) for n in f.parameters)


def test_apply_fault_changes_the_named_parameter(moog31):
    p = jaxsv.apply_fault(moog31, "nozzle_clog_left", 0.3)
    assert float(p.pilot.DN1) == pytest.approx(0.7 * float(moog31.pilot.DN1))
    assert float(p.pilot.DN2) == float(moog31.pilot.DN2)
    assert float(jaxsv.apply_fault(moog31, "feedback_spring_loss", 1.0).feedback_spring.Kf) == 0.0
    p = jaxsv.apply_faults(moog31, {"slide_binding": 2.0, "actuator_internal_leakage": 1e-13})
    assert float(p.spool.F_coulomb) == 2.0 and float(p.actuator.Cip) == pytest.approx(float(moog31.actuator.Cip) + 1e-13)


def test_bad_faults_name_the_culprit(moog31):
    with pytest.raises(FaultError, match="unknown fault 'nozle_clog'.*nozzle_clog_left"):
        jaxsv.apply_fault(moog31, "nozle_clog", 0.1)
    with pytest.raises(FaultError, match="nozzle_clog_left.*outside its range"):
        jaxsv.apply_fault(moog31, "nozzle_clog_left", 1.2)
    with pytest.raises(FaultError, match="outside"):
        jaxsv.apply_fault(moog31, "slide_binding", -1.0)


def test_null_shift_grows_monotonically_with_nozzle_clogging(moog31, open_loop):
    """Seed 000 sec. 5.1.1: the clog alters the null; the 0-90 % sweep as one vmapped batch."""
    clog = jnp.linspace(0.0, 0.9, 10)
    batch = jax.vmap(lambda m: jaxsv.apply_fault(moog31, "nozzle_clog_left", m))(clog)
    ts = jnp.linspace(0.0, 0.03, 31)
    res = jaxsv.simulate_batch(open_loop, batch, Step(0.0), ts)
    assert bool(jnp.all(res.ok))
    null = np.asarray(res["x_v"][:, -1])
    assert null[0] == pytest.approx(0.0, abs=1e-8)
    assert np.all(np.diff(null[:5]) > 0)  # strictly growing until the spool meets its stop
    assert np.all(np.diff(null) > -1e-9)
    assert null[-1] > 0.9 * float(moog31.spool.xv_max)


def test_broken_feedback_spring_gives_a_hard_over(moog31, open_loop):
    """Seed 000 sec. 5.1.2 / Fig. 7: without the spring the 5 mA step drives the spool onto its
    stop, where the healthy valve settles at about half its travel."""
    p = jaxsv.apply_fault(moog31, "feedback_spring_loss", 1.0)
    ts = jnp.linspace(0.0, 0.02, 21)
    r = jaxsv.simulate(open_loop, p, Step(2.5, start=1e-3), ts)
    assert float(r["x_v"][-1]) > 0.98 * float(moog31.spool.xv_max)
    healthy = jaxsv.simulate(open_loop, moog31, Step(2.5, start=1e-3), ts)
    assert float(healthy["x_v"][-1]) < 0.6 * float(moog31.spool.xv_max)


def test_broken_spring_closed_loop_limit_cycle(moog31, closed_loop):
    """Seed 000 Fig. 8: in closed loop the spool oscillates between its hard stops."""
    p = jaxsv.apply_fault(moog31, "feedback_spring_loss", 1.0)
    ts = jnp.linspace(0.0, 0.15, 1501)
    r = jaxsv.simulate(closed_loop, p, Step(0.5e-3, start=1e-3), ts)
    xv = np.asarray(r["x_v"][ts > 0.08]) / float(moog31.spool.xv_max)
    assert xv.max() > 0.95 and xv.min() < -0.95  # stop to stop
    crossings = np.count_nonzero(np.diff(np.sign(xv)) != 0)
    assert crossings >= 4  # keeps oscillating


# --- the fault registry against seed 000 Table 1 -------------------------------------------------

GAIN, NULL, UNCONTROLLABLE = "reduced flow rate or gain change", "null shift", "servovalve uncontrollable (potential oscillation)"
ROW_RATE = {GAIN: (1e-7, 1e-6), NULL: (1e-8, 1e-7), UNCONTROLLABLE: (1e-8, 1e-7)}  # per flight hour

# fault -> (Table 1 failure mode, its effects), transcribed from the seed independently of jaxsv
TABLE_1 = {
    "nozzle_clog_left": ("Nozzle orifice clogging", (NULL,)),
    "nozzle_clog_right": ("Nozzle orifice clogging", (NULL,)),
    "orifice_clog_left": ("Upstream orifice clogging", (GAIN, NULL)),
    "orifice_clog_right": ("Upstream orifice clogging", (GAIN, NULL)),
    "feedback_spring_loss": ("Feedback spring broken", (UNCONTROLLABLE,)),
    "slide_binding": ("Slide binding", (GAIN,)),
    "feedback_spring_deformed": ("Feedback spring deformed", (GAIN, NULL)),
    "armature_spring_broken": ("Armature spring broken", (UNCONTROLLABLE,)),
    "armature_blocked": ("Torque motor armature blocked", (GAIN,)),
    "flapper_broken": ("Flapper broken", (UNCONTROLLABLE,)),
    "spool_edge_wear": ("Slide/sleeve erosion", (GAIN,)),
    "torque_motor_gain_loss": ("First and second stage failures", (GAIN,)),
    "coil_shorted_turns": ("First and second stage failures", (GAIN,)),
}

# the faults added with the table, and a nonzero magnitude of each inside its range
NEW = {
    "feedback_spring_deformed": -20e-6,
    "armature_spring_broken": 0.6,
    "armature_blocked": 0.5,
    "flapper_broken": 0.7,
    "spool_edge_wear": 8e-6,
    "torque_motor_gain_loss": 0.3,
    "coil_shorted_turns": 0.3,
}


def test_every_fault_has_unit_range_parameters_and_its_table_entry(moog31):
    faults = {f.name: f for f in jaxsv.list_faults(moog31)}
    assert set(TABLE_1) | {"actuator_internal_leakage"} <= set(faults)
    names = jaxsv.parameters.names(moog31)
    for f in faults.values():
        lo, hi = f.bounds
        assert f.description and f.unit and lo <= 0.0 <= hi and lo < hi, f.name
        assert f.parameters and all(n in names for n in f.parameters), f.name
        for m in (lo, hi):  # the whole declared range is inside the parameters' physical ranges
            jaxsv.apply_fault(moog31, f.name, m)
    for name, (mode, effects) in TABLE_1.items():
        e = faults[name].fmea
        assert e is not None and e.table_fault == mode and e.effect == effects, name
        assert e.criticality == "minor" and e.dispatch_impact is True and "seed 000 Table 1" in e.source
        # a mode listed under two effects occurs at the sum of their rates
        np.testing.assert_allclose(e.failure_rate_per_fh, np.sum([ROW_RATE[x] for x in effects], axis=0), rtol=1e-12)
    assert faults["actuator_internal_leakage"].fmea is None  # an actuator fault: not in the valve's table
    assert faults["torque_motor_gain_loss"].fmea.note.startswith("assumed")  # an attribution, said so


def test_fmea_priors_are_geometric_means_shared_by_symmetric_pairs(moog31):
    from jaxsv.faults import fmea_prior, fmea_priors

    faults = {f.name: f for f in jaxsv.list_faults(moog31)}
    assert fmea_prior(faults["slide_binding"]) == pytest.approx(np.sqrt(1e-7 * 1e-6))
    assert fmea_prior(faults["feedback_spring_deformed"]) == pytest.approx(np.sqrt(1.1e-7 * 1.1e-6))
    # one mode for both nozzles: the two sides share its rate
    assert fmea_prior(faults["nozzle_clog_left"]) + fmea_prior(faults["nozzle_clog_right"]) == pytest.approx(np.sqrt(1e-8 * 1e-7))
    assert fmea_prior(faults["actuator_internal_leakage"]) is None
    priors = fmea_priors(moog31)
    assert set(priors) == set(TABLE_1) and priors["armature_blocked"] > priors["flapper_broken"]


def test_fault_records_keep_their_positional_form():
    from jaxsv.faults import FMEA, Fault, additive_fault, scaling_fault

    f = Fault("x", "d", "1", (0.0, 1.0), lambda p, m: p, ("spool.Mv",))
    assert f.fmea is None and f.parameters == ("spool.Mv",)
    e = FMEA(("null shift",), "minor", (1e-8, 1e-7), "here")
    assert scaling_fault("s", "d", ("spool.Mv",), fmea=e).fmea is e
    assert additive_fault("a", "d", "spool.Bv", "N s/m", (0.0, 1.0), fmea=e).fmea is e


def _values(p):
    return {n: float(jaxsv.parameters.get(p, n)) for n in jaxsv.parameters.names(p)}


@pytest.mark.parametrize("name", list(NEW))
def test_new_fault_is_healthy_at_zero_and_changes_only_its_parameters(moog31, name):
    f = jaxsv.faults.get_fault(moog31, name)
    healthy = _values(moog31)
    assert _values(jaxsv.apply_fault(moog31, name, 0.0)) == healthy
    faulty = _values(jaxsv.apply_fault(moog31, name, NEW[name]))
    assert {n for n in healthy if faulty[n] != healthy[n]} == set(f.parameters)


@pytest.mark.parametrize("name", list(NEW))
def test_new_fault_is_differentiable_and_batches(moog31, name):
    f = jaxsv.faults.get_fault(moog31, name)
    m0, h = NEW[name], 1e-6 * (f.bounds[1] - f.bounds[0])
    for n in f.parameters:
        value = lambda m: jaxsv.parameters.get(jaxsv.apply_fault(moog31, name, m), n)
        fd = (float(value(m0 + h)) - float(value(m0 - h))) / (2 * h)
        assert fd != 0.0
        np.testing.assert_allclose(float(jax.grad(value)(m0)), fd, rtol=1e-6)
    ms = jnp.linspace(*f.bounds, 5)
    batch = jax.vmap(lambda m: jaxsv.apply_fault(moog31, name, m))(ms)
    for k, m in enumerate(ms):
        one = jaxsv.apply_fault(moog31, name, float(m))
        for n in f.parameters:
            assert float(jaxsv.parameters.get(batch, n)[k]) == pytest.approx(float(jaxsv.parameters.get(one, n)), rel=1e-14)


# --- physical trends of the new faults, by operating points and linear models (one compile each) --

@pytest.fixture(scope="module")
def current_drive():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


def _steady(valve, p, current):
    return operating_point(valve, p, current)


def _lin(valve, p, op):
    return linearize(valve, p, op, inputs=["current"], outputs=["x_v", "theta"])


def _max_real_eig(ss):
    e = np.linalg.eigvals(np.asarray(ss.A))
    return e[np.argmax(e.real)]


def test_deformed_feedback_spring_shifts_the_null_one_to_one(moog31, current_drive):
    """In steady state the flapper is back at the null and the spring unloaded, so
    x_v + offset = 0: the null moves by minus the offset; 10 um is about 4 % of rated flow
    (rated stroke K_t i_rated / ((r + b) K_f) = 0.24 mm)."""
    tm, fb = moog31.torque_motor, moog31.feedback_spring
    rated_stroke = float(tm.Kt * tm.i_rated / (fb.arm * fb.Kf))
    at_5mA = _steady(current_drive, moog31, 5e-3)
    Q_5mA = float(current_drive.outputs(0.0, at_5mA.x, at_5mA.u, moog31)["Q_L"])
    for offset in (-20e-6, 10e-6):
        p = jaxsv.apply_fault(moog31, "feedback_spring_deformed", offset)
        null = _steady(current_drive, p, 0.0)
        assert float(null["x_v"]) == pytest.approx(-offset, rel=2e-2)
        Q_null = float(current_drive.outputs(0.0, null.x, null.u, p)["Q_L"])
        assert Q_null / Q_5mA == pytest.approx(-offset / float(at_5mA["x_v"]), rel=5e-2)  # flow follows the stroke
    assert 0.03 < 10e-6 / rated_stroke < 0.05


def test_spool_edge_wear_raises_the_null_leakage(moog31, current_drive):
    """Open ports at P_s / 2: an underlap u opens P->A and P->B by u each, so the null leakage is
    about 2 C_d w u sqrt(P_s / rho) on top of (at most) the healthy clearance leakage."""
    ctx = jaxsv.systems.hydraulic_context(moog31)
    po = moog31.ports
    leak = lambda p: float(current_drive.outputs(0.0, (op := _steady(current_drive, p, 0.0)).x, op.u, p)["Q_spool_supply"])
    healthy = leak(moog31)
    previous = healthy
    for u in (5e-6, 10e-6, 20e-6):
        q = leak(jaxsv.apply_fault(moog31, "spool_edge_wear", u))
        hand = 2 * float(po.Cd * po.w) * u * np.sqrt(float(ctx.Ps) / float(ctx.oil.rho))
        assert hand < q < hand + 1.05 * healthy and q > previous, u
        previous = q
    assert previous > 5 * healthy


def test_torque_motor_faults_scale_the_gain(moog31, current_drive):
    """Steady stroke K_t di / ((r + b) K_f): K_t ~ M0 (magnets) and the control MMF ~ Nc (shorted
    turns) both take the gain down as 1 - m under current drive."""
    healthy = float(_steady(current_drive, moog31, 5e-3)["x_v"])
    for name in ("torque_motor_gain_loss", "coil_shorted_turns"):
        for m in (0.3, 0.6):
            x_v = float(_steady(current_drive, jaxsv.apply_fault(moog31, name, m), 5e-3)["x_v"])
            assert x_v / healthy == pytest.approx(1 - m, rel=2e-2), (name, m)


def test_blocked_armature_suppresses_the_spool_as_the_stiffness_balance_says(moog31, current_drive):
    """The armature balances the motor against K_a - K_m and, through the spool loop, the
    hydraulic stiffness K_h = (r + b) A_v P_s r / x_f0 (~2e3 N m/rad; tests/test_hand_calculations):
    the stroke falls as (K_a - K_m + K_h) / (K_a' - K_m + K_h)."""
    p, tm = moog31, moog31.torque_motor
    K_h = float(p.feedback_spring.arm * p.spool.Av * p.supply.pressure * p.pilot.r_flapper / p.pilot.xf0)
    net = float(p.armature.Ka - tm.Km) + K_h
    healthy = float(_steady(current_drive, p, 5e-3)["x_v"])
    for m in (0.5, 1.0):
        q = jaxsv.apply_fault(p, "armature_blocked", m)
        ratio = float(_steady(current_drive, q, 5e-3)["x_v"]) / healthy
        assert ratio == pytest.approx(net / (float(q.armature.Ka - tm.Km) + K_h), rel=5e-2), m
    assert ratio < 0.03  # blocked


def test_broken_armature_spring_destabilises_the_null(moog31, current_drive):
    """Without the flexure tube the torque motor's magnetic spring K_m (5.3 N m/rad against
    K_a = 8.1) is no longer held: once about a third of K_a is gone the null turns unstable,
    first as a growing oscillation (Table 1: potential oscillation)."""
    def lam(m):
        p = jaxsv.apply_fault(moog31, "armature_spring_broken", m)
        return _max_real_eig(_lin(current_drive, p, _steady(current_drive, p, 0.0)))

    assert lam(0.0).real < 0 and lam(0.2).real < 0
    oscillating = lam(0.5)
    assert oscillating.real > 0 and abs(oscillating.imag) > 2 * np.pi * 100
    assert lam(1.0).real > 0


def test_broken_flapper_leaves_the_spool_without_feedback(moog31, current_drive):
    """With the flapper off the armature the spool has no restoring force (an eigenvalue at 0)
    and the current reaches it only through the residual lever arm: an integrator far below
    the healthy gain, while the freed armature moves more."""
    null = _steady(current_drive, moog31, 0.0)
    p = jaxsv.apply_fault(moog31, "flapper_broken", 1.0)
    scale = current_drive.state_scales(p)
    assert float(jnp.max(jnp.abs(current_drive.rhs(0.0, null.x, null.u, p) / scale))) < 1e-9  # still at rest
    broken, healthy = _lin(current_drive, p, null), _lin(current_drive, moog31, null)
    eig = np.abs(np.linalg.eigvals(np.asarray(broken.A)))
    assert eig.min() < 1e-9 * eig.max()
    fr = lambda ss, out: np.abs(np.asarray(frequency_response(ss, jnp.array([1.0, 10.0]), "current", out)))
    xb, xh = fr(broken, "x_v"), fr(healthy, "x_v")
    assert xb[1] < 0.05 * xh[1] and xb[0] / xb[1] == pytest.approx(10.0, rel=5e-2)
    assert fr(broken, "theta")[1] > 1.5 * fr(healthy, "theta")[1]


def test_cli_listing_prints_the_fmea(capsys):
    from jaxsv import cli

    assert cli.main(["faults"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    row = lines.index(next(line for line in lines if line.lstrip().startswith("flapper_broken ")))
    assert "'Flapper broken'" in lines[row + 1] and "1e-08 to 1e-07 per flight hour" in lines[row + 1]
    assert out.count("FMEA (") == len(TABLE_1)  # every fault but the actuator's
