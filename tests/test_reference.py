"""jaxsv against an independent reference: the same equations written separately in NumPy
(experiments/numpy_reference.py) and integrated by scipy's LSODA at tight tolerance."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import jaxsv
from experiments.numpy_reference import TwoStageReference, flat_values
from jaxsv.signals import Sine, Step

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

# jaxsv at rtol 1e-8 against LSODA at 1e-11: the largest difference of any scaled state
# (state / its scale: Ps for pressures, the stroke for positions...) over the whole run.
# LSODA (stiff BDF once the friction or the stops make it stiff) agrees with Radau at rtol 1e-10
# to 1e-9 on every case here, and with its finite-difference Jacobian on this interpreted
# right-hand side it takes 0.9-7 s where Radau took 4-37 s (the friction case).
TOLERANCE = 2e-5
SETTINGS = jaxsv.SolverSettings(rtol=1e-8, atol=1e-10)


def reference(values, ts, **kw):
    ref = TwoStageReference(values, **kw)
    f, z0, scale = ref.scaled()
    sol = solve_ivp(f, (float(ts[0]), float(ts[-1])), z0, method="LSODA", t_eval=np.asarray(ts), rtol=1e-11, atol=1e-13, first_step=1e-7)
    assert sol.success, sol.message
    return sol.y.T, scale, ref.names


def compare(system, params, signal, ts, np_signal, **kw):
    res = jaxsv.simulate(system, params, signal, ts, settings=SETTINGS)
    z_ref, scale, names = reference(flat_values(params), ts, signal=np_signal, **kw)
    assert tuple(names) == res.state_names
    err = np.max(np.abs(np.asarray(res.states) / scale - z_ref))
    assert err < TOLERANCE, f"max scaled error {err:.2e}"
    return res


def test_open_loop_voltage_step(moog31, open_loop):
    ts = jnp.linspace(0.0, 0.015, 151)
    res = compare(open_loop, moog31, Step(2.5, start=1e-3), ts, lambda t: 2.5 if t >= 1e-3 else 0.0, loop="open")
    assert float(res["x_v"][-1]) > 1e-4  # it moved


def test_closed_loop_sine(moog31, closed_loop):
    ts = jnp.linspace(0.0, 0.02, 201)
    sig = Sine(0.2, 100.0)
    compare(closed_loop, moog31, sig, ts, lambda t: 0.2 * np.sin(2 * np.pi * 100.0 * t), loop="closed")


def test_faulted_open_loop_current_drive_with_flow_forces(moog31):
    """Nozzle clogged 30 %, flow forces and spool friction switched on."""
    p = jaxsv.apply_faults(moog31, {"nozzle_clog_left": 0.3, "slide_binding": 0.5})
    p = jaxsv.parameters.replace(p, "spool.jet_angle", np.deg2rad(69.0))
    p = jaxsv.parameters.replace(p, "spool.damping_length", 3e-3)
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    ts = jnp.linspace(0.0, 0.015, 151)
    res = compare(system, p, Step(5e-3, start=1e-3), ts, lambda t: 5e-3 if t >= 1e-3 else 0.0, loop="open", drive="current")
    # the clog shifts the null beyond the healthy 5 mA opening (0.15 mm); flow forces hold it off the stop
    assert 1.6e-4 < float(res["x_v"][-1]) < float(p.spool.xv_max)
