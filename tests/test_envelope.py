"""Envelopes over operating grids: vmap equals a loop, sharded equals unsharded, wider grids
give wider envelopes."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxsv
from jaxsv.analysis import frequency_envelope, grid_params
from jaxsv.analysis.envelope import FrequencyPoint
from jaxsv.analysis.operating_point import constant_inputs

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

F = jnp.logspace(0.0, 3.3, 40)
PSI = 6894.757293168361
SMALL_AXES = {"temperature": [293.15, 333.15], "pressure": [1500 * PSI, 3000 * PSI]}


@pytest.fixture(scope="module")
def valve():
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))


@pytest.fixture(scope="module")
def small_envelope(moog31, valve):
    return frequency_envelope(valve, moog31, SMALL_AXES, input="current", output="x_v", freq_Hz=F)


def test_grid_is_the_cartesian_product(moog31):
    batch, shape = grid_params(moog31, {"temperature": [280.0, 300.0, 320.0], "fault:nozzle_clog_left": [0.0, 0.2]})
    assert shape == (3, 2)
    np.testing.assert_allclose(batch.supply.temperature, [280, 280, 300, 300, 320, 320])
    np.testing.assert_allclose(batch.pilot.DN1 / moog31.pilot.DN1, [1, 0.8, 1, 0.8, 1, 0.8])
    with pytest.raises(jaxsv.ParameterError, match="unknown parameter 'spool.mass'"):
        grid_params(moog31, {"spool.mass": [1.0]})
    with pytest.raises(jaxsv.ParameterError, match="outside its physical range"):
        grid_params(moog31, {"temperature": [50.0]})  # 50 K: degrees Celsius were meant


def test_vmap_equals_a_loop(moog31, valve, small_envelope):
    point = jax.jit(FrequencyPoint(valve, "current", "x_v", F, constant_inputs(valve, 0.0)).__call__)
    batch, _ = grid_params(moog31, small_envelope.axes)
    for k in range(4):
        single = point(jax.tree_util.tree_map(lambda leaf: leaf[k], batch))
        i, j = np.unravel_index(k, small_envelope.shape)
        np.testing.assert_allclose(small_envelope.points.magnitude_dB[i, j], single.magnitude_dB, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(small_envelope.points.metrics.bandwidth_3dB_Hz[i, j], single.metrics.bandwidth_3dB_Hz, rtol=1e-9)
    np.testing.assert_allclose(small_envelope.nominal.magnitude_dB, point(moog31).magnitude_dB, rtol=1e-9, atol=1e-9)


def test_envelope_bounds_the_points_and_widens_with_the_grid(moog31, valve, small_envelope):
    e = small_envelope
    assert e.n_failed == 0
    assert np.all(e.magnitude_min_dB <= e.points.magnitude_dB.reshape(4, -1).min(0) + 1e-12)
    wide = frequency_envelope(valve, moog31, {"temperature": [273.15, 293.15, 333.15, 373.15],
                                              "pressure": [500 * PSI, 1500 * PSI, 3000 * PSI]},
                              input="current", output="x_v", freq_Hz=F)
    assert np.all(wide.magnitude_min_dB <= e.magnitude_min_dB + 1e-12)
    assert np.all(wide.magnitude_max_dB >= e.magnitude_max_dB - 1e-12)
    assert np.all(wide.phase_min_deg <= e.phase_min_deg + 1e-12)
    assert wide.bandwidth_3dB_Hz[0] < e.bandwidth_3dB_Hz[0] and wide.bandwidth_3dB_Hz[1] >= e.bandwidth_3dB_Hz[1]
    band = wide.magnitude_max_dB - wide.magnitude_min_dB
    assert band[-1] > band[0]  # the spread grows with frequency: the low-frequency gain is normalised away


def test_sharded_equals_unsharded_on_two_cpu_devices(small_envelope, tmp_path):
    """The small envelope's grid sharded over two CPU devices (a process of its own, its two
    points a device) equals this process' unsharded one."""
    script = textwrap.dedent('''
        import sys
        import jax
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp, numpy as np, jaxsv
        from jaxsv.analysis import frequency_envelope
        assert jax.device_count() == 2, jax.devices()
        valve = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
        e = frequency_envelope(valve, jaxsv.load_params("moog31"), AXES, input="current", output="x_v",
                               freq_Hz=jnp.asarray(FREQ_HZ), shard=True)
        np.savez(sys.argv[1], magnitude_dB=e.points.magnitude_dB, bandwidth_90deg_Hz=e.points.metrics.bandwidth_90deg_Hz)
    ''').replace("AXES", repr(SMALL_AXES)).replace("FREQ_HZ", repr(np.asarray(F).tolist()))
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_ENABLE_X64="1")
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "sharded.npz")], capture_output=True, text=True,
                         env=env, cwd=os.getcwd())
    assert out.returncode == 0, out.stderr[-2000:]
    sharded = np.load(tmp_path / "sharded.npz")
    np.testing.assert_allclose(sharded["magnitude_dB"], small_envelope.points.magnitude_dB, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(sharded["bandwidth_90deg_Hz"], small_envelope.points.metrics.bandwidth_90deg_Hz, rtol=1e-10)
