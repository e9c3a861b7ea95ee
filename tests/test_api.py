"""Every documented public name imports; misspelt options are refused, not ignored."""

import importlib

import pytest

import jaxsv
from jaxsv.simulate import stopped_at

MODULES = ["jaxsv", "jaxsv.physics", "jaxsv.fluids", "jaxsv.parameters", "jaxsv.units", "jaxsv.signals", "jaxsv.faults",
           "jaxsv.simulate", "jaxsv.system", "jaxsv.systems", "jaxsv.components", "jaxsv.valves", "jaxsv.params",
           "jaxsv.io", "jaxsv.plotting", "jaxsv.cli", "jaxsv.analysis", "identification"]


@pytest.mark.parametrize("module", MODULES)
def test_public_names_import(module):
    m = importlib.import_module(module)
    for name in getattr(m, "__all__", []):
        assert hasattr(m, name), f"{module}.{name}"


def test_misspelt_options_are_refused(moog31, open_loop):
    with pytest.raises(TypeError):
        jaxsv.SolverSettings(rtoll=1e-6)
    with pytest.raises(ValueError, match="unknown solver 'rk45'"):
        jaxsv.SolverSettings(solver="rk45")
    with pytest.raises(ValueError, match="unknown input channel"):
        jaxsv.simulate(open_loop, moog31, {"voltag": jaxsv.signals.Step(1.0)}, [0.0, 1e-3])
    with pytest.raises(ValueError, match="drive must be"):
        jaxsv.TwoStageValve(drive="pwm")
    with pytest.raises(TypeError, match="needs TwoStageParams"):
        jaxsv.simulate(open_loop, moog31.spool, jaxsv.signals.Step(1.0), [0.0, 1e-3])


def test_simulation_failure_is_a_clear_error(moog31, open_loop):
    settings = jaxsv.SolverSettings(max_steps=50)
    with pytest.raises(jaxsv.SimulationError, match=r"failed after \d+ steps: the solver stopped at t = .* of 0.02 s \(outputs up to 0 s;.*max_steps") as info:
        jaxsv.simulate(open_loop, moog31, jaxsv.signals.Step(2.5, start=1e-3), [0.0, 0.02], settings=settings)
    # the solver's own time: past the step at 1 ms, where 50 steps end, though no output time after 0 was reached
    t_stop = float(str(info.value).split("stopped at t = ")[1].split(" s of")[0])
    assert 1e-3 < t_stop < 0.02
    assert t_stop == pytest.approx(stopped_at(open_loop, moog31, jaxsv.signals.Step(2.5, start=1e-3), [0.0, 0.02], settings=settings), rel=1e-5)


def test_failed_points_in_a_batch_are_flagged_not_hidden(moog31, open_loop):
    import jax
    import jax.numpy as jnp

    batch = jax.vmap(lambda k: jaxsv.parameters.replace(moog31, "feedback_spring.Kf", k))(jnp.array([2500.0, 0.0]))
    res = jaxsv.simulate_batch(open_loop, batch, jaxsv.signals.Step(2.5, start=1e-3), jnp.linspace(0, 0.05, 6),
                               settings=jaxsv.SolverSettings(max_steps=1500))
    assert bool(res.ok[0]) and not bool(res.ok[1])
    assert not bool(jnp.all(jnp.isfinite(res.states[1])))  # unreached times are not disguised as data


def test_output_times_that_do_not_increase_are_refused_or_flagged(moog31, open_loop):
    """Concrete times are refused up front; traced ones (the save-time checks are jaxsv's own,
    so that solves can be cached: jaxsv._solve) give ``ok`` false, never a silent result."""
    import jax
    import jax.numpy as jnp

    step = jaxsv.signals.Step(2.5, start=1e-3)
    with pytest.raises(ValueError, match="times must increase strictly"):
        jaxsv.simulate(open_loop, moog31, step, [0.0, 2e-3, 1e-3, 3e-3])
    run = jax.jit(lambda ts: jaxsv.simulate(open_loop, moog31, step, ts, throw=False).ok)
    assert bool(run(jnp.array([0.0, 1e-3, 2e-3, 3e-3])))
    assert not bool(run(jnp.array([0.0, 2e-3, 1e-3, 3e-3])))
