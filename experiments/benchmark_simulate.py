"""Benchmark: jaxsv against scipy's solve_ivp on the same equations, from one run.

Prints, side by side:

1. one 50 ms closed-loop step (the 12-state loop of seed 000), jaxsv after compilation against
   scipy Radau, BDF and LSODA on the independent NumPy model (experiments/numpy_reference.py);
2. a batch of operating-point and fault variants (temperature, supply pressure, nozzle clog,
   feedback-spring stiffness) by one vmapped solve, against a loop of the fastest scipy method
   over a random subset, scaled to the whole batch;
3. compile times;
4. the cost of one gradient of a loss with respect to every physical parameter, relative to
   one forward solve: reverse mode through the solver (two checkpoint settings), the
   variational equations integrated beside the state (``adjoint="sensitivity"``) and the
   discrete adjoint of the recorded steps (``adjoint="discrete"``).

"Equal accuracy": every method is measured against a tight reference (Radau, rtol 1e-10) on the
scaled states; each scipy method runs at the loosest tolerance (of 1e-4 ... 1e-9) whose error
is no larger than jaxsv's at its default tolerance. The last line is the headline ratio: the
batch's time per simulation against the fastest scipy method's.

    python -m experiments.benchmark_simulate            # 1000 variants, 50 in the scipy loop
    python -m experiments.benchmark_simulate --quick    # 200 variants, 10 in the loop, 2 gradient forms (< 2 min)
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import jaxsv  # noqa: E402
from experiments.common import timed  # noqa: E402
from experiments.numpy_reference import TwoStageReference, flat_values  # noqa: E402
from jaxsv import parameters as P  # noqa: E402
from jaxsv.signals import Step  # noqa: E402

T_END, T_STEP, V_REF = 0.05, 1e-3, 0.5
TS = np.linspace(0.0, T_END, 201)
SCIPY_TOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]


def variant(p, temperature_C, pressure_psi, clog, kf_scale):
    p = P.replace(p, "supply.temperature", temperature_C + 273.15)
    p = P.replace(p, "supply.pressure", pressure_psi * 6894.757)
    p = jaxsv.apply_fault(p, "nozzle_clog_left", clog)
    return P.replace(p, "feedback_spring.Kf", P.get(p, "feedback_spring.Kf") * kf_scale)


def scipy_solve(params, method, rtol):
    ref = TwoStageReference(flat_values(params), loop="closed", signal=lambda t: V_REF if t >= T_STEP else 0.0)
    f, z0, scale = ref.scaled()
    sol = solve_ivp(f, (0.0, T_END), z0, method=method, t_eval=TS, rtol=rtol, atol=rtol * 1e-2, first_step=1e-7)
    if not sol.success:
        raise RuntimeError(f"scipy {method} failed: {sol.message}")
    return sol.y.T, scale


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="200 variants, 10 in the scipy loop, two gradient forms (under two minutes)")
    ap.add_argument("--batch", type=int, default=None, help="number of variants [1000, quick 200]")
    ap.add_argument("--loop", type=int, default=None, help="variants in the scipy loop [50, quick 10]")
    a = ap.parse_args()
    n_batch = a.batch or (200 if a.quick else 1000)
    n_loop = a.loop or (10 if a.quick else 50)
    rng = np.random.default_rng(0)

    p0 = jaxsv.load_params("moog31")
    system = jaxsv.ClosedLoop(jaxsv.TwoStageValve())
    sig = Step(V_REF, start=T_STEP)
    ts = jnp.asarray(TS)
    print(f"jaxsv {jaxsv.__version__}, jax {jax.__version__}, {jax.device_count()} device(s) [{jax.devices()[0].platform}]")
    print(f"model: 12-state closed loop (seed 000), {T_END * 1e3:.0f} ms step of {V_REF} V, {TS.size} output times\n")

    # ---- 1. one solve --------------------------------------------------------------------
    z_ref, scale = scipy_solve(p0, "Radau", 1e-10)
    run = lambda: jaxsv.simulate(system, p0, sig, ts).states
    t_compile, _ = timed(run)
    t_jax, x = timed(run, repeat=5)
    err_jax = float(np.max(np.abs(np.asarray(x) / scale - z_ref)))
    print("1. one closed-loop step (time after compilation; error = max |x - x_ref| / scale)")
    print(f"   {'jaxsv tsit5 (rtol 1e-6)':34s} {t_jax * 1e3:9.1f} ms   error {err_jax:.1e}")
    scipy_best = {}
    for method in ("Radau", "BDF", "LSODA"):
        chosen = None
        for tol in SCIPY_TOLS:
            z, _ = scipy_solve(p0, method, tol)
            e = float(np.max(np.abs(z - z_ref)))
            if e <= err_jax:
                chosen = (tol, e)
                break
        tol, e = chosen if chosen else (SCIPY_TOLS[-1], e)
        t, _ = timed(lambda: scipy_solve(p0, method, tol))
        scipy_best[method] = (t, tol)
        print(f"   {f'scipy {method} (rtol {tol:g})':34s} {t * 1e3:9.1f} ms   error {e:.1e}   ratio {t / t_jax:6.1f}x")
    fastest = min(scipy_best, key=lambda m: scipy_best[m][0])
    t_scipy1, tol_scipy = scipy_best[fastest]

    # ---- 2. batch of variants ------------------------------------------------------------
    draws = np.column_stack([
        rng.uniform(10.0, 90.0, n_batch),      # temperature [C]
        rng.uniform(1000.0, 3000.0, n_batch),  # supply [psi]
        rng.uniform(0.0, 0.3, n_batch),        # nozzle 1 clog [-]
        rng.uniform(0.8, 1.2, n_batch),        # feedback-spring stiffness factor [-]
    ])
    batch = jax.vmap(lambda d: variant(p0, *d))(jnp.asarray(draws))
    run_b = lambda: jaxsv.simulate_batch(system, batch, sig, ts).states
    t_compile_b, _ = timed(run_b)
    t_b, xb = timed(run_b, repeat=2)
    ok = int(jnp.sum(jnp.all(jnp.isfinite(xb), axis=(1, 2))))
    subset = rng.choice(n_batch, size=n_loop, replace=False)
    t0 = time.perf_counter()
    errs = []
    for i in subset:
        pi = jax.tree_util.tree_map(lambda leaf: leaf[i], batch)
        z, sc = scipy_solve(pi, fastest, tol_scipy)
        errs.append(float(np.max(np.abs(np.asarray(xb[i]) / sc - z))))
    t_loop = (time.perf_counter() - t0) / n_loop
    per_sim = t_b / n_batch
    print(f"\n2. {n_batch} variants (10-90 C, 1000-3000 psi, clog 0-30 %, K_f +-20 %): {ok}/{n_batch} solved")
    print(f"   {'jaxsv vmap, one batch':34s} {t_b:9.2f} s total   {per_sim * 1e3:8.2f} ms per simulation")
    print(f"   {f'scipy {fastest} loop ({n_loop} drawn, scaled)':34s} {t_loop * n_batch:9.2f} s total   {t_loop * 1e3:8.2f} ms per simulation")
    print(f"   largest difference jaxsv batch vs scipy on the subset: {max(errs):.1e} (scaled states)")

    # ---- 3. compile times ----------------------------------------------------------------
    print("\n3. compile (first call minus a warm call)")
    print(f"   single solve {t_compile - t_jax:6.1f} s    batch {t_compile_b - t_b:6.1f} s")

    # ---- 4. gradient with respect to every physical parameter -----------------------------
    names = P.names(p0)
    theta0 = jnp.array([float(P.get(p0, n)) for n in names])

    def loss(theta, settings):
        p = p0
        for n, v in zip(names, theta):
            p = P.replace(p, n, v)
        r = jaxsv.simulate(system, p, sig, ts, settings=settings)
        return jnp.sum((r["x_p"] / 1e-3) ** 2)

    configurations = (("reverse mode, checkpoints=diffrax default", jaxsv.SolverSettings()),
                      ("reverse mode, checkpoints=4096", jaxsv.SolverSettings(checkpoints=4096)),
                      ("variational equations (adjoint=sensitivity)", jaxsv.SolverSettings(adjoint="sensitivity")),
                      ("discrete adjoint (adjoint=discrete)", jaxsv.SolverSettings(adjoint="discrete")))
    if a.quick:  # the reference and the fastest: two compilations fewer
        configurations = configurations[:1] + configurations[-1:]
    fns = {"forward solve + loss": jax.jit(lambda th: loss(th, jaxsv.SolverSettings()))}
    fns.update({label: jax.jit(jax.grad(lambda th, st=st: loss(th, st))) for label, st in configurations})
    values = {label: jax.block_until_ready(f(theta0)) for label, f in fns.items()}  # compile
    # interleaved rounds, the best of each: a burst of load on this shared machine then hits
    # every candidate alike instead of one (the forward solve's timing is every ratio's divisor)
    best = {label: np.inf for label in fns}
    for _ in range(5):
        for label, f in fns.items():
            best[label] = min(best[label], timed(lambda f=f: f(theta0))[0])
    t_fwd = best["forward solve + loss"]
    print(f"\n4. gradient (jax.grad) of a loss with respect to all {len(names)} physical parameters (best of 5 interleaved rounds)")
    print(f"   {'forward solve + loss':42s} {t_fwd * 1e3:9.1f} ms")
    grad_ratio, g_ref = None, values[configurations[0][0]]
    for label, _ in configurations:
        t_g, gv = best[label], values[label]
        assert bool(jnp.all(jnp.isfinite(gv)))
        agree = float(jnp.max(jnp.abs(gv - g_ref)) / jnp.max(jnp.abs(g_ref)))
        print(f"   {label:42s} {t_g * 1e3:9.1f} ms   {t_g / t_fwd:5.2f}x the forward solve   (differs from the first by {agree:.0e})")
        grad_ratio = t_g / t_fwd if grad_ratio is None else min(grad_ratio, t_g / t_fwd)

    speedup = t_loop / per_sim
    print(f"\nsummary: one solve {t_scipy1 / t_jax:.1f}x faster than scipy {fastest}; batch {speedup:.0f}x per simulation "
          f"(target 50x); gradient {grad_ratio:.2f}x a forward solve (target 3x)")
    print(f"speedup: {speedup:.1f}x")


if __name__ == "__main__":
    main()
