"""Benchmark: the frequency-response envelope over a 50 x 50 temperature x supply-pressure grid
at 200 frequencies (operating point, linearisation and frequency response at every point), with
jaxsv after compilation, against the way one would do it without jaxsv: the same equations in
NumPy (experiments/numpy_reference.py), a Newton solve with finite-difference Jacobians for the
operating point, a central-difference linearisation, and a NumPy frequency response (one linear
solve per frequency, as python-control's ``StateSpace`` evaluation does) in a Python loop.

The loop runs on a random subset of the grid and is scaled to the whole grid (it says so). The
two are checked against each other on that subset. The last line is the headline ratio.

    python -m experiments.benchmark_envelope            # 50 x 50 grid, 100 points in the loop
    python -m experiments.benchmark_envelope --quick    # 20 x 20 grid, 20 points in the loop
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsv  # noqa: E402
from experiments.numpy_reference import TwoStageReference, flat_values  # noqa: E402
from jaxsv.analysis import frequency_envelope, grid_params  # noqa: E402

PSI = 6894.757293168361


def numpy_point(values, freqs):
    """Operating point, linearisation and normalised frequency response of x_v / i, NumPy only."""
    ref = TwoStageReference(values, loop="open", drive="current", signal=lambda t: 0.0)
    scale = ref.scales()
    n = scale.size
    i_x = ref.names.index("x_v")

    def f(z, i):
        ref.signal = lambda t: i
        return ref(0.0, z * scale) / scale / 1e4

    def jac(z, i, h=1e-7):
        J = np.empty((n, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            J[:, k] = (f(z + e, i) - f(z - e, i)) / (2 * h)
        return J

    z = ref.initial_state() / scale
    for _ in range(30):  # Newton with finite-difference Jacobians
        dz = np.linalg.solve(jac(z, 0.0), f(z, 0.0))
        z = z - dz
        if np.max(np.abs(dz)) < 1e-12 + 1e-10 * np.max(np.abs(z)):
            break
    A = jac(z, 0.0) * 1e4  # scaled states, 1/s
    hi = 1e-7 * values["torque_motor.i_rated"]
    B = (f(z, hi) - f(z, -hi)) / (2 * hi) * 1e4
    C = np.zeros(n)
    C[i_x] = scale[i_x]
    g0 = -C @ np.linalg.solve(A, B)
    h = np.array([C @ np.linalg.solve(2j * np.pi * fr * np.eye(n) - A, B) for fr in freqs]) / g0
    mag = 20 * np.log10(np.abs(h))
    ph = np.rad2deg(np.unwrap(np.angle(h)))
    below = np.flatnonzero(mag < -3.0)
    bw3 = np.interp(-3.0, [mag[below[0]], mag[below[0] - 1]], [freqs[below[0]], freqs[below[0] - 1]]) if below.size else np.nan
    return mag, ph, bw3


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="20 x 20 grid, 20 points in the loop (under two minutes)")
    ap.add_argument("--n", type=int, default=None, help="grid points per axis [50, quick 20]")
    ap.add_argument("--loop", type=int, default=None, help="grid points in the NumPy loop [100, quick 20]")
    a = ap.parse_args()
    n = a.n or (20 if a.quick else 50)
    n_loop = a.loop or (20 if a.quick else 100)

    p = jaxsv.load_params("moog31")
    valve = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    T = np.linspace(273.15, 373.15, n)
    Ps = np.linspace(500.0, 3000.0, n) * PSI
    axes = {"supply.temperature": T, "supply.pressure": Ps}
    freqs = np.logspace(0.0, np.log10(2000.0), 200)
    print(f"jaxsv {jaxsv.__version__}, jax {jax.__version__}, {jax.device_count()} device(s) [{jax.devices()[0].platform}]")
    print(f"envelope of x_v/i (current-driven valve, {len(valve.state_names)} states): {n} x {n} grid "
          f"(0-100 C x 500-3000 psi), {freqs.size} frequencies\n")

    def run():
        e = frequency_envelope(valve, p, axes, input="current", output="x_v", freq_Hz=jnp.asarray(freqs))
        jax.block_until_ready(e.points.magnitude_dB)
        return e

    t0 = time.perf_counter()
    env = run()
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        env = run()
        times.append(time.perf_counter() - t0)
    t_jax = min(times)

    batch, _ = grid_params(p, axes)
    rng = np.random.default_rng(0)
    subset = rng.choice(n * n, size=min(n_loop, n * n), replace=False)
    t0 = time.perf_counter()
    errs, bw_errs = [], []
    for k in subset:
        values = flat_values(jax.tree_util.tree_map(lambda leaf: leaf[k], batch))
        mag, ph, bw3 = numpy_point(values, freqs)
        i, j = np.unravel_index(k, (n, n))
        errs.append(float(np.max(np.abs(mag - np.asarray(env.points.magnitude_dB[i, j])))))
        bw_errs.append(abs(bw3 / float(env.points.metrics.bandwidth_3dB_Hz[i, j]) - 1))
    t_loop = (time.perf_counter() - t0) / subset.size * n * n

    print(f"{'jaxsv (vmapped, after compilation)':44s} {t_jax:9.3f} s   ({t_jax / (n * n) * 1e6:.0f} us per grid point)")
    print(f"{f'NumPy loop ({subset.size} points, scaled to {n * n})':44s} {t_loop:9.3f} s   ({t_loop / (n * n) * 1e3:.2f} ms per grid point)")
    print(f"{'compile (first call minus a warm call)':44s} {t_first - t_jax:9.1f} s")
    print(f"agreement on the subset: magnitude within {max(errs):.1e} dB, -3 dB bandwidth within {100 * max(bw_errs):.2f} % "
          "(finite differences against autodiff)")
    print(f"envelope: -3 dB bandwidth {env.bandwidth_3dB_Hz[0]:.1f}-{env.bandwidth_3dB_Hz[1]:.1f} Hz, "
          f"-90 deg {env.bandwidth_90deg_Hz[0]:.1f}-{env.bandwidth_90deg_Hz[1]:.1f} Hz, {env.n_failed} points failed")
    print(f"targets: under 0.5 s after compilation ({'met' if t_jax < 0.5 else 'NOT met'}), at least 100x the loop "
          f"({'met' if t_loop / t_jax >= 100 else 'NOT met'})")
    print(f"speedup: {t_loop / t_jax:.1f}x")


if __name__ == "__main__":
    main()
