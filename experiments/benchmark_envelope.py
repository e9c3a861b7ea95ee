"""Benchmark: the frequency-response envelope over a 50 x 50 temperature x supply-pressure grid
at 200 frequencies (operating point, linearisation and frequency response at every point), with
jaxsv after compilation, against the way one would do it without jaxsv: the same equations in
NumPy (experiments/numpy_reference.py), a Newton solve with finite-difference Jacobians for the
operating point, a central-difference linearisation, and a NumPy frequency response (one linear
solve per frequency, as python-control's ``StateSpace`` evaluation does) in a Python loop.

That interpreted loop runs on a random subset of the grid and is scaled to the whole grid (it
says so); it stays as a labelled row. The headline is against the strongest baseline: the
numba-compiled field (experiments/numba_reference.py), Newton and a central-difference
linearisation compiled, and the same modal algorithm jaxsv uses, vectorised in NumPy, over the
whole grid on all cores (a process pool), its inputs built outside its timer; it is checked
against jaxsv at every grid point. Times are medians of three, wall and CPU.

    python -m experiments.benchmark_envelope            # 50 x 50 grid, 100 points in the loop
    python -m experiments.benchmark_envelope --quick    # 20 x 20 grid, 20 points in the loop
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsv  # noqa: E402
from experiments import numba_reference as nb  # noqa: E402
from experiments.common import measure, platform_line  # noqa: E402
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


def modal_response(A, B, c, freqs):
    """Normalised frequency response c (s I - A)^-1 B / DC gain at ``freqs`` [Hz] in the modal
    form, vectorised over frequencies: one eigendecomposition, then O(n) per frequency (what
    jaxsv's ``method="modal"`` does, and python-control's Laub-method evaluation in spirit)."""
    lam, V = np.linalg.eig(A)
    w = (c @ V) * np.linalg.solve(V, B.astype(complex))  # residues
    h = (w[None, :] / (2j * np.pi * freqs[:, None] - lam[None, :])).sum(axis=1)
    return h / np.real((w / -lam).sum())


def first_crossing(freqs, mag, level=-3.0):
    below = np.flatnonzero(mag < level)
    if not below.size or below[0] == 0:
        return np.nan
    k = below[0]
    return float(np.interp(level, [mag[k], mag[k - 1]], [freqs[k], freqs[k - 1]]))


def compiled_points(job):
    """The compiled baseline for a chunk of grid points: Newton on the numba-compiled field with
    central-difference Jacobians, a central-difference linearisation, the modal response in
    NumPy. Returns (magnitudes [dB], -3 dB bandwidths [Hz], points not converged, CPU seconds)."""
    Pvs, scs, x0s, freqs, i_x = job
    c0 = time.process_time()
    mags, bws, failed = [], [], 0
    for Pv, sc, x0 in zip(Pvs, scs, x0s):
        z, ok = nb.operating_point(x0 / sc, Pv, sc, 0.0)
        failed += not ok
        A, B = nb.central_jacobian(z, Pv, sc, 0.0)
        c = np.zeros(sc.size)
        c[i_x] = sc[i_x]
        mag = 20 * np.log10(np.abs(modal_response(A, B, c, freqs)))
        mags.append(mag)
        bws.append(first_crossing(freqs, mag))
    return np.array(mags), np.array(bws), failed, time.process_time() - c0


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
    print(platform_line())
    print(f"envelope of x_v/i (current-driven valve, {len(valve.state_names)} states): {n} x {n} grid "
          f"(0-100 C x 500-3000 psi), {freqs.size} frequencies\n")

    def run():
        e = frequency_envelope(valve, p, axes, input="current", output="x_v", freq_Hz=jnp.asarray(freqs))
        jax.block_until_ready(e.points.magnitude_dB)
        return e

    t0 = time.perf_counter()
    env = run()
    t_first = time.perf_counter() - t0
    t_jax, c_jax, env = measure(run, repeat=3)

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

    # the compiled baseline over the whole grid, on all cores; its inputs built outside its timer
    grid_values = []
    base = flat_values(p)
    for Tk in T:
        for Pk in Ps:
            v = dict(base)
            v["supply.temperature"], v["supply.pressure"] = float(Tk), float(Pk)
            grid_values.append(nb.open_current_vector(v))
    Pvs, scs, x0s = (np.stack([g[k] for g in grid_values]) for k in range(3))
    i_x = 2  # x_v among theta, omega, x_v, v_v, P1, P2
    cores = os.cpu_count() or 1
    chunks = [(Pvs[c], scs[c], x0s[c], freqs, i_x) for c in np.array_split(np.arange(n * n), 4 * cores)]
    with mp.get_context("spawn").Pool(cores) as pool:
        pool.map(compiled_points, [(Pvs[:2], scs[:2], x0s[:2], freqs, i_x)] * cores)  # workers import, load numba's cache
        walls, cpus = [], []
        for _ in range(3):
            w0 = time.perf_counter()
            parts = pool.map(compiled_points, chunks)
            walls.append(time.perf_counter() - w0)
            cpus.append(sum(q[3] for q in parts))
    t_comp, cpu_comp = float(np.median(walls)), float(np.median(cpus))
    mag_c = np.concatenate([q[0] for q in parts]).reshape(n, n, -1)
    bw_c = np.concatenate([q[1] for q in parts]).reshape(n, n)
    failed_c = sum(q[2] for q in parts)
    err_c = float(np.max(np.abs(mag_c - np.asarray(env.points.magnitude_dB))))
    bw_err_c = float(np.nanmax(np.abs(bw_c / np.asarray(env.points.metrics.bandwidth_3dB_Hz) - 1)))

    print(f"{'jaxsv (vmapped, after compilation)':44s} {t_jax:9.3f} s   ({t_jax / (n * n) * 1e6:.0f} us per grid point; "
          f"CPU {c_jax:.3f} s)")
    print(f"{f'compiled baseline, {cores} processes, whole grid':44s} {t_comp:9.3f} s   ({t_comp / (n * n) * 1e6:.0f} us per grid point; "
          f"CPU {cpu_comp:.3f} s; {failed_c} Newton solves not converged)")
    print(f"{f'NumPy loop ({subset.size} points, scaled to {n * n})':44s} {t_loop:9.3f} s   ({t_loop / (n * n) * 1e3:.2f} ms per grid point)")
    print(f"{'compile (first call minus a warm call)':44s} {t_first - t_jax:9.1f} s")
    print(f"agreement on the subset: magnitude within {max(errs):.1e} dB, -3 dB bandwidth within {100 * max(bw_errs):.2f} % "
          "(finite differences against autodiff)")
    print(f"envelope: -3 dB bandwidth {env.bandwidth_3dB_Hz[0]:.1f}-{env.bandwidth_3dB_Hz[1]:.1f} Hz, "
          f"-90 deg {env.bandwidth_90deg_Hz[0]:.1f}-{env.bandwidth_90deg_Hz[1]:.1f} Hz, {env.n_failed} points failed")
    print(f"agreement with the compiled baseline on the whole grid: magnitude within {err_c:.1e} dB, "
          f"-3 dB bandwidth within {100 * bw_err_c:.2f} %")
    print(f"ratios: against the compiled baseline {t_comp / t_jax:.1f}x wall, {cpu_comp / c_jax:.1f}x per core-second, "
          f"compile included {t_comp / t_first:.2f}x (floor 20x, goal 100x); against the interpreted loop {t_loop / t_jax:.0f}x")
    print(f"baseline: numba-compiled field, Newton and central-difference linearisation, vectorised NumPy modal response, {cores} processes")
    print(f"speedup: {t_comp / t_jax:.1f}x")


if __name__ == "__main__":
    main()
