"""Faults: the registry, bounds, batching, and the trends of seed 000."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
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
