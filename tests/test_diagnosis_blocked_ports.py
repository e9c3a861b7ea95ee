"""The open-loop blocked-port step (a standard bench test) at the fitting tolerances: it
simulates, and its Gauss-Newton derivatives are right (central differences); a simulation that
fails inside the residuals is reported as the solver's failure, where and why."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from identification import TimeDomain, fit_settings
from identification.diagnosis import diagnose
from identification.fit import FitError
from jaxsv import parameters as P
from jaxsv.analysis import operating_point
from jaxsv.signals import Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

TS = jnp.linspace(0.0, 0.006, 61)
STEP = Step(4e-3, start=1e-3)
NOISE = {"x_v": 0.3e-6, "P_L": 1e4}


@pytest.fixture(scope="module")
def blocked():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"), jaxsv.systems.BlockedPorts())


@pytest.fixture(scope="module")
def record(blocked, moog31):
    x0 = operating_point(blocked, moog31, {"current": 0.0}).x
    r = jaxsv.simulate(blocked, moog31, STEP, TS, x0=x0, settings=fit_settings(system=blocked))
    return TimeDomain(blocked, {"current": STEP}, TS, {k: r[k] for k in NOISE}, dict(NOISE))


def test_the_blocked_port_step_simulates_at_fitting_tolerances_with_right_derivatives(blocked, moog31, record):
    s = record.solver_settings
    assert (s.solver, s.adjoint, float(s.rtol)) == ("tsit5", "tangent", 1e-8)  # measured choice, jaxsv/systems.py
    assert record.failure(moog31) is None

    def res(kf):
        return record.residuals(P.replace(moog31, "feedback_spring.Kf", kf))

    kf, h = P.get(moog31, "feedback_spring.Kf"), 5.0
    r0, dr = jax.jit(lambda k: jax.jvp(res, (k,), (jnp.ones_like(k),)))(kf)
    assert np.all(np.isfinite(np.asarray(dr))) and float(jnp.max(jnp.abs(r0))) < 1e-3  # the record is its own model
    fd = (res(kf + h) - res(kf - h)) / (2 * h)
    n = TS.size  # x_v's residuals first; P_L's central differences drown in the solver's own 1e-8 of 2e7 Pa
    assert np.allclose(np.asarray(dr[:n]), np.asarray(fd[:n]), rtol=1e-3, atol=1e-4 * float(jnp.max(jnp.abs(fd[:n]))))


def test_a_solver_failure_in_the_residuals_is_reported_as_the_solvers(blocked, moog31, record):
    starved = dataclasses.replace(record.solver_settings, max_steps=50)
    e = dataclasses.replace(record, settings=starved)
    with pytest.raises(FitError, match=r"its simulation fails: the solver tsit5 \(rtol 1e-08, atol 1e-10\) stopped at "
                                       r"t = [0-9.]+ ms of 6 ms after 50 steps") as info:
        diagnose(blocked, moog31, [e], faults=["nozzle_clog_left"])
    assert "units" not in str(info.value)
