"""Benchmark: jaxsv's simulation against the strongest baselines a performance-minded user would
write, on the same equations, from one run.

The model is the 12-state closed loop of seed 000 (a 50 ms step of the reference). The
baselines share no code with jaxsv: `experiments/numba_reference.py` is a numba-compiled port of
the independent NumPy model (`experiments/numpy_reference.py`), used as

* a compiled Tsitouras 5(4) loop with jaxsv's own step-size rule (PI, 0.4/0.3) and dense output,
  one process over all cores (numba ``prange``) for batches;
* ``scipy.integrate.odeint`` (LSODA) and ``solve_ivp`` (RK45, DOP853, Radau, BDF) with the
  compiled right-hand side (and compiled Jacobian for the implicit ones), batches over all
  cores (a process pool);
* and, labelled as such, ``solve_ivp(Radau)`` on the interpreted NumPy model (what the earlier
  version of this benchmark compared with).

Equal accuracy by measurement: a tight reference (Radau, rtol 1e-11, compiled) gives each
side's error (max over times and states of the scaled difference); each method runs over a
tolerance sweep (a work-precision table and `experiments/results/benchmark_simulate_wp.png`)
and is charged the time at which it reaches jaxsv's error at its default tolerance
(log-log interpolation between the sweep's points). Every time is the median of at least
three calls, wall and CPU (all threads); compile times are reported and enter an end-to-end
ratio. jaxsv's batch runs on one device (vmapped) and sharded over all cores as CPU devices
(``jaxsv.batching.map_batched`` in a child process started with
``--xla_force_host_platform_device_count``), the way a user with several cores runs it. The
last two lines name the strongest baseline and the wall-time ratio of that sharded batch
against it (all cores on both sides).

Section 6 is the direct-drive valve (seed 003, issue #13) on its no-load bench: a 25 mA step of
all four coils for 0.1 s over a grid of short fraction in coil 1 (0-0.9) x temperature (-40 to
120 C), jaxsv's vmapped batch with its default solver (Kvaerno5) against the numba-compiled
right-hand side (`experiments/numba_ddv.py`) under ``odeint`` (LSODA) and ``solve_ivp`` (Radau,
BDF) over a process pool, each at the loosest tolerance of a half-decade sweep that reaches
jaxsv's error on reference points of the grid, and against compiled fixed-step RK4 (numba
``prange``) at the paper's 18.5 us step and at the step that reaches jaxsv's error. It prints its
own ``baseline:`` (naming the DDV) and ``speedup:`` lines before the summary and writes
`experiments/results/benchmark_simulate_ddv.md`; with ``--ddv-only`` it runs alone and its two
lines are the last.

Section 7 is the same for the double-redundancy valve (seed 002, issue #12), one function serving
both (:class:`BatchCase`): the bench unit (valve, four-channel LVDT and spool controller, 34
states) under a 5 mA step of the bench command for 40 ms, over a grid of the left-nozzle clog of
system 1's bridges (0-0.3) x oil temperature of all four circuits (-40 to 120 C), jaxsv's batch
with its default solver (Tsit5) against the numba port `experiments/numba_drehsv.py` under the
same three scipy integrators (no RK4 rows: the paper gives no fixed step). It writes
`experiments/results/benchmark_simulate_drehsv.md`; ``--drehsv-only`` runs it alone.

    python -m experiments.benchmark_simulate            # 1000 variants, DDV and DREHSV grids 40 x 25
    python -m experiments.benchmark_simulate --quick    # 200 variants, two gradient forms, grids 10 x 10
    python -m experiments.benchmark_simulate --ddv-only [--quick]   # section 6 alone (about 11 min, quick 3 min, on 2 loaded cores)
    python -m experiments.benchmark_simulate --drehsv-only [--quick]   # section 7 alone (quick 2.6 min on 2 loaded cores)
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import NamedTuple

USER_POOL = os.environ.get("PJRT_NPROC")  # before `import jaxsv` sets it for a one-device process (jaxsv/xla_options.py)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import odeint, solve_ivp  # noqa: E402

import jaxsv  # noqa: E402
from experiments import numba_ddv as nd  # noqa: E402
from experiments import numba_drehsv as ndr  # noqa: E402
from experiments import numba_reference as nb  # noqa: E402
from experiments.common import RESULTS, Timing, measure, platform_line, pool_threads, timed, write_note  # noqa: E402
from experiments.numpy_reference import TwoStageReference, flat_values  # noqa: E402
from jaxsv import parameters as P  # noqa: E402
from jaxsv.signals import Step  # noqa: E402

T_END, T_STEP, V_REF = 0.05, 1e-3, 0.5
TS = np.linspace(0.0, T_END, 201)
SWEEP = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)  # relative tolerances; atol = rtol * 1e-2 on scaled states, as jaxsv
JAXSV_RTOL = 1e-6  # jaxsv's default
CORES = os.cpu_count() or 1


def variant(p, temperature_C, pressure_psi, clog, kf_scale):
    p = P.replace(p, "supply.temperature", temperature_C + 273.15)
    p = P.replace(p, "supply.pressure", pressure_psi * 6894.757)
    p = jaxsv.apply_fault(p, "nozzle_clog_left", clog)
    return P.replace(p, "feedback_spring.Kf", P.get(p, "feedback_spring.Kf") * kf_scale)


# ---- baselines (module level, so that pool workers can run them) ------------------------------

def compiled_solve(args):
    """One compiled-RHS scipy solve: (P, scale, x0, method, rtol) -> scaled states at TS."""
    Pv, sc, x0, method, rtol = args
    z0, extra = x0 / sc, (Pv, sc, V_REF, T_STEP)
    if method == "odeint":
        # odeint cannot be told of the jump: split at it, as one would
        z1 = odeint(nb.scaled_rhs, z0, TS[TS <= T_STEP], args=extra, Dfun=nb.scaled_jacobian, rtol=rtol, atol=rtol * 1e-2,
                    mxstep=100000)
        rest = np.concatenate([[T_STEP], TS[TS > T_STEP]])
        z2 = odeint(nb.scaled_rhs, z1[-1], rest, args=extra, Dfun=nb.scaled_jacobian, rtol=rtol, atol=rtol * 1e-2,
                    mxstep=100000)
        return np.vstack([z1, z2[1:]])
    f = lambda t, z: nb.scaled_rhs(z, t, *extra)
    jac = (lambda t, z: nb.scaled_jacobian(z, t, *extra)) if method in ("Radau", "BDF") else None
    kw = {"jac": jac} if jac is not None else {}
    out = []
    for lo, hi in ((0.0, T_STEP), (T_STEP, T_END)):
        sel = TS[(TS >= lo) & (TS <= hi)] if lo == 0.0 else TS[(TS > lo) & (TS <= hi)]
        sol = solve_ivp(f, (lo, hi), z0, method=method, t_eval=sel, rtol=rtol, atol=rtol * 1e-2, dense_output=True, **kw)
        if not sol.success:
            raise RuntimeError(f"scipy {method} failed: {sol.message}")
        out.append(sol.y.T)
        z0 = sol.sol(hi)
    return np.vstack(out)


def cpu_timed(fn, args):
    """``fn(args)`` and the CPU seconds it took in its (worker) process."""
    c0 = time.process_time()
    z = fn(args)
    return z, time.process_time() - c0


compiled_solve_cpu = functools.partial(cpu_timed, compiled_solve)


def interpreted_radau(values, rtol):
    ref = TwoStageReference(values, loop="closed", signal=lambda t: V_REF if t >= T_STEP else 0.0)
    f, z0, _ = ref.scaled()
    sol = solve_ivp(f, (0.0, T_END), z0, method="Radau", t_eval=TS, rtol=rtol, atol=rtol * 1e-2, first_step=1e-7)
    return sol.y.T


def numba_tsit5(Pv, sc, x0, rtol):
    return nb.tsit5_solve(x0 / sc, TS, Pv, sc, V_REF, T_STEP, rtol, rtol * 1e-2, 200000)[0]


def at_error(errors, times, target):
    """Time a method needs for ``target`` error, interpolated log-log over its sweep (clamped)."""
    e, t = np.log(np.asarray(errors)), np.log(np.asarray(times))
    order = np.argsort(e)
    return float(np.exp(np.interp(np.log(target), e[order], t[order])))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="200 variants, two gradient forms (about two minutes)")
    ap.add_argument("--batch", type=int, default=None, help="number of variants [1000, quick 200]")
    only = ap.add_mutually_exclusive_group()
    only.add_argument("--ddv-only", action="store_true", help="only section 6, the direct-drive valve's batch")
    only.add_argument("--drehsv-only", action="store_true", help="only section 7, the double-redundancy valve's batch")
    ap.add_argument("--sharded-batch", metavar="FILE.npz", help=argparse.SUPPRESS)  # section 2's child process
    a = ap.parse_args()
    if a.sharded_batch:
        _sharded_batch(a.batch, a.sharded_batch)
        return
    if a.ddv_only or a.drehsv_only:
        _batch_section(CASES["ddv" if a.ddv_only else "drehsv"], a.quick)
        return
    n_batch = a.batch or (200 if a.quick else 1000)

    p0, system, sig, ts = _closed_loop()
    values = flat_values(p0)
    Pv, sc, x0 = nb.parameter_vector(values)
    print(platform_line())
    print(f"model: 12-state closed loop (seed 000), {T_END * 1e3:.0f} ms step of {V_REF} V, {TS.size} output times\n")

    # ---- 1. one solve: work-precision ------------------------------------------------------
    z_ref = compiled_solve((Pv, sc, x0, "Radau", 1e-11))
    err = lambda z: float(np.max(np.abs(np.asarray(z) - z_ref)))
    nb_compile = timed(lambda: numba_tsit5(Pv, sc, x0, 1e-6))[0]  # compile, or load numba's on-disk cache
    methods = {
        "jaxsv tsit5": lambda r: np.asarray(jaxsv.simulate(system, p0, sig, ts, settings=jaxsv.SolverSettings(rtol=r, atol=r * 1e-2)).states) / sc,
        "numba tsit5 loop": lambda r: numba_tsit5(Pv, sc, x0, r),
        "odeint LSODA, numba RHS+Jac": lambda r: compiled_solve((Pv, sc, x0, "odeint", r)),
        "solve_ivp RK45, numba RHS": lambda r: compiled_solve((Pv, sc, x0, "RK45", r)),
        "solve_ivp DOP853, numba RHS": lambda r: compiled_solve((Pv, sc, x0, "DOP853", r)),
        "solve_ivp Radau, numba RHS+Jac": lambda r: compiled_solve((Pv, sc, x0, "Radau", r)),
        "solve_ivp BDF, numba RHS+Jac": lambda r: compiled_solve((Pv, sc, x0, "BDF", r)),
    }
    t0 = time.perf_counter()
    methods["jaxsv tsit5"](JAXSV_RTOL)
    jax_compile_single = time.perf_counter() - t0
    table = {}
    print("1. one closed-loop step: work-precision (error = max |z - z_ref| on scaled states; median of 3, wall ms)")
    print(f"   {'method':34s}" + "".join(f"  rtol {r:7.0e}" for r in SWEEP))
    for name, run in methods.items():
        rows = []
        for r in SWEEP:
            run(r)  # warm
            m = measure(lambda run=run, r=r: run(r), repeat=3)
            rows.append((err(m.result), m.wall, m.cpu))
        table[name] = rows
        print(f"   {name:34s}" + "".join(f"  {w * 1e3:6.1f} ms   " for _, w, _ in rows))
        print(f"   {'':34s}" + "".join(f"  err {e:7.1e}  " for e, _, _ in rows))
    target = table["jaxsv tsit5"][SWEEP.index(JAXSV_RTOL)][0]
    t_interp = measure(lambda: interpreted_radau(values, 1e-6), repeat=3)
    print(f"   {'solve_ivp Radau, interpreted RHS':34s}  {t_interp.wall * 1e3:6.1f} ms at rtol 1e-6, err {err(t_interp.result):.1e} "
          "(the earlier benchmark's baseline)")
    matched = {name: at_error([e for e, _, _ in rows], [w for _, w, _ in rows], target) for name, rows in table.items()}
    t_jax1 = matched["jaxsv tsit5"]
    print(f"\n   at jaxsv's error at its default tolerance ({target:.1e}), interpolated over each sweep:")
    for name, t in sorted(matched.items(), key=lambda kv: kv[1]):
        print(f"   {name:34s} {t * 1e3:8.2f} ms   jaxsv / this = {t_jax1 / t:6.2f}")
    _plot_work_precision(table, target)

    # ---- 2. batch of variants --------------------------------------------------------------
    batch = _variants(p0, n_batch)
    vecs = [nb.parameter_vector(flat_values(jax.tree_util.tree_map(lambda leaf: leaf[i], batch))) for i in range(n_batch)]
    Pb, Sb, Xb = (np.stack([v[k] for v in vecs]) for k in range(3))
    run_b = lambda: jaxsv.simulate_batch(system, batch, sig, ts)
    t0 = time.perf_counter()
    rb = jax.block_until_ready(run_b())
    jax_first_batch = time.perf_counter() - t0
    jb = measure(run_b, repeat=3)
    zb = np.asarray(jb.result.states) / Sb[:, None, :]
    ok = int(np.sum(np.asarray(rb.ok)))
    # tight reference for every point: the compiled loop at rtol 1e-11 (checked against Radau 1e-11 at the nominal point)
    z_tight, _ = nb.tsit5_batch(Xb / Sb, TS, Pb, Sb, V_REF, T_STEP, 1e-11, 1e-13, 10_000_000)
    tight_check = err(numba_tsit5(Pv, sc, x0, 1e-11))
    e_jax = np.max(np.abs(zb - z_tight), axis=(1, 2))

    nb.tsit5_batch(Xb[:2] / Sb[:2], TS, Pb[:2], Sb[:2], V_REF, T_STEP, 1e-6, 1e-8, 200000)  # compile
    # the compiled loop at the tolerance that matches jaxsv's batch error (same rule and tableau: same tolerance)
    nbm = measure(lambda: nb.tsit5_batch(Xb / Sb, TS, Pb, Sb, V_REF, T_STEP, JAXSV_RTOL, JAXSV_RTOL * 1e-2, 200000), repeat=3)
    e_nb = np.max(np.abs(nbm.result[0] - z_tight), axis=(1, 2))
    # odeint over all cores, at the tolerance that matched at the nominal point (nearest sweep point no looser)
    lsoda_rows = table["odeint LSODA, numba RHS+Jac"]
    tol_lsoda = next((r for r, (e, _, _) in zip(SWEEP, lsoda_rows) if e <= target), SWEEP[-1])
    jobs = [(Pb[i], Sb[i], Xb[i], "odeint", tol_lsoda) for i in range(n_batch)]
    with mp.get_context("spawn").Pool(CORES) as pool:
        pool.map(compiled_solve, jobs[:CORES])  # workers import and load numba's cache
        w0 = time.perf_counter()
        done = pool.map(compiled_solve_cpu, jobs, chunksize=max(1, n_batch // (8 * CORES)))
        w_lsoda = time.perf_counter() - w0
    z_lsoda = np.stack([z for z, _ in done])
    cpu_lsoda = sum(c for _, c in done)  # the workers' CPU (not this process's)
    e_lsoda = np.max(np.abs(z_lsoda - z_tight), axis=(1, 2))
    shard = _run_sharded_batch(n_batch)
    e_shard = np.max(np.abs(shard["states"] / Sb[:, None, :] - z_tight), axis=(1, 2))

    print(f"\n2. {n_batch} variants (10-90 C, 1000-3000 psi, clog 0-30 %, K_f +-20 %): jaxsv {ok}/{n_batch} solved")
    print(f"   tight reference per point: compiled tsit5 at rtol 1e-11 (its own error at the nominal point {tight_check:.1e})")
    print(f"   {'method':40s} {'wall [s]':>9s} {'CPU [s]':>9s} {'per sim [ms]':>13s} {'max error':>10s} {'median error':>13s}")
    rows = [("jaxsv vmap, one batch", jb.wall, jb.cpu, e_jax),
            (f"numba tsit5 loop, prange on {CORES} cores", nbm.wall, nbm.cpu, e_nb),
            (f"odeint LSODA (rtol {tol_lsoda:g}), {CORES} processes", w_lsoda, cpu_lsoda, e_lsoda)]
    sharded = f"jaxsv sharded over {CORES} CPU devices"
    rows.insert(1, (sharded, float(shard["wall"]), float(shard["cpu"]), e_shard))
    for name, w, c, e in rows:
        print(f"   {name:40s} {w:9.2f} {c:9.2f} {w / n_batch * 1e3:13.3f} {np.max(e):10.1e} {np.median(e):13.1e}")
    print(f"   ({sharded}: jaxsv.batching.map_batched in a process of its own started with "
          f"--xla_force_host_platform_device_count={CORES}; XLA:CPU pool threads there: {shard['pool']})")
    baselines = {name: (w, c) for name, w, c, _ in rows[2:]}
    strongest = min(baselines, key=lambda k: baselines[k][0])
    w_s, c_s = baselines[strongest]
    w_sh = float(shard["wall"])
    print(f"   jaxsv against {strongest}: wall {w_s / jb.wall:.2f}x, per core-second {c_s / jb.cpu:.2f}x, "
          f"sharded on all cores wall {w_s / w_sh:.2f}x; against odeint: wall {w_lsoda / jb.wall:.2f}x, sharded {w_lsoda / w_sh:.2f}x")

    # ---- 3. compile times -------------------------------------------------------------------
    print("\n3. compile (first call minus a warm call) and end to end")
    print(f"   jaxsv single solve {jax_compile_single - t_jax1:6.1f} s    jaxsv batch {jax_first_batch - jb.wall:6.1f} s    "
          f"numba tsit5 first call {nb_compile:.1f} s (compiles once, then loads numba's on-disk cache)")
    print(f"   batch end to end (first call): jaxsv {jax_first_batch:.1f} s against {strongest} {w_s:.1f} s: {w_s / jax_first_batch:.2f}x")

    grad_ratio = _gradients(p0, system, sig, ts, a.quick)
    _profile(system, p0, Pv, sc, x0, table)
    for case in CASES.values():
        _batch_section(case, a.quick)

    speedup = w_s / w_sh  # all cores on both sides
    print(f"\nsummary: one solve at equal error {t_jax1 * 1e3:.1f} ms against the compiled loop's {matched['numba tsit5 loop'] * 1e3:.1f} ms "
          f"({matched['numba tsit5 loop'] / t_jax1:.2f}x); batch on one device {w_s / jb.wall:.2f}x wall, {c_s / jb.cpu:.2f}x per "
          f"core-second, sharded over {CORES} CPU devices {speedup:.2f}x wall against {strongest} (floor 2x per core-second, goal 4x); "
          f"gradient {grad_ratio:.2f}x a forward solve (target <= 2x)")
    print(f"baseline: {strongest}, compiled right-hand side, {CORES} cores, matched error (jaxsv sharded over {CORES} CPU devices)")
    print(f"speedup: {speedup:.2f}x")


def _closed_loop():
    """Sections 1-5's model: ``(parameters, the 12-state closed loop, its reference step, output times)``."""
    return jaxsv.load_params("moog31"), jaxsv.ClosedLoop(jaxsv.TwoStageValve()), Step(V_REF, start=T_STEP), jnp.asarray(TS)


def _variants(p0, n):
    """Section 2's batch of ``n`` variants of ``p0`` (seeded: the same in every process): temperature
    [C], supply [psi], nozzle 1 clog [-], feedback-spring stiffness factor [-]."""
    rng = np.random.default_rng(0)
    draws = np.column_stack([rng.uniform(10.0, 90.0, n), rng.uniform(1000.0, 3000.0, n), rng.uniform(0.0, 0.3, n),
                             rng.uniform(0.8, 1.2, n)])
    return jax.vmap(lambda d: variant(p0, *d))(jnp.asarray(draws))


def _run_sharded_batch(n_batch) -> dict:
    """Section 2's batch sharded over all cores as CPU devices: in a child process, because XLA
    fixes its device count when JAX starts. Returns its wall and CPU time (median of three, after
    a first call), its pool size and its states (unscaled)."""
    env = dict(os.environ, XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={CORES}".strip())
    if USER_POOL is None:  # jaxsv's one-thread pool is for one device: the child sets its own, as a user's process would
        env.pop("PJRT_NPROC", None)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sharded.npz")
        subprocess.run([sys.executable, "-m", "experiments.benchmark_simulate", "--sharded-batch", out, "--batch", str(n_batch)],
                       env=env, check=True, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        with np.load(out) as f:
            return {k: f[k] for k in f.files}


def _sharded_batch(n_batch, out):
    """The child process of :func:`_run_sharded_batch`."""
    import equinox as eqx

    from jaxsv.batching import map_batched

    p0, system, sig, ts = _closed_loop()
    batch = _variants(p0, n_batch)

    class Solve(eqx.Module):
        def __call__(self, p):
            return jaxsv.simulate(system, p, sig, ts, throw=False).states

    run = lambda: jax.block_until_ready(map_batched(Solve(), batch))
    run()
    tm = measure(run, repeat=3)
    np.savez(out, wall=tm.wall, cpu=tm.cpu, states=np.asarray(tm.result), pool=pool_threads())


def _profile(system, p0, Pv, sc, x0, table):
    """Where the time goes: the right-hand side's cost (XLA's cost analysis), one evaluation
    vmapped over 1000 states against the compiled scalar one, and the cost per solver step."""
    u = {"reference": V_REF, "load_force": 0.0}
    f = jax.jit(jax.vmap(lambda x: system.rhs(0.0, x, u, p0)))
    X = jnp.tile(jnp.asarray(x0), (1000, 1))
    cost = f.lower(X).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    t_x = measure(lambda: f(X), repeat=5).wall / 1000
    d = np.empty(12)
    nb.rhs(0.0, x0, Pv, V_REF, T_STEP, d)
    t0 = time.perf_counter()
    for _ in range(20000):
        nb.rhs(0.0, x0, Pv, V_REF, T_STEP, d)
    t_nb = (time.perf_counter() - t0) / 20000
    steps = nb.tsit5_solve(x0 / sc, TS, Pv, sc, V_REF, T_STEP, JAXSV_RTOL, JAXSV_RTOL * 1e-2, 200000)
    n_steps = steps[1] + steps[2]
    k = SWEEP.index(JAXSV_RTOL)
    print("\n5. where the time goes")
    print(f"   right-hand side: {cost.get('flops', 0) / 1000:.0f} flops and {cost.get('transcendentals', 0) / 1000:.0f} transcendentals "
          f"per evaluation (XLA cost analysis); vmapped over 1000 states {t_x * 1e6:.2f} us per state, compiled scalar "
          f"{t_nb * 1e6:.2f} us (called from Python: an upper bound)")
    print(f"   per solver step at rtol {JAXSV_RTOL:g} ({n_steps} steps, 6 evaluations each): jaxsv single solve "
          f"{table['jaxsv tsit5'][k][1] / n_steps * 1e6:.1f} us, compiled loop {table['numba tsit5 loop'][k][1] / n_steps * 1e6:.1f} us")


def _plot_work_precision(table, target):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, rows in table.items():
        ax.loglog([e for e, _, _ in rows], [w * 1e3 for _, w, _ in rows], "o-", label=name, lw=2.5 if name.startswith("jaxsv") else 1.2)
    ax.axvline(target, color="0.5", ls=":", label=f"jaxsv's error at rtol {JAXSV_RTOL:g}")
    ax.set_xlabel("max error on scaled states against Radau rtol 1e-11")
    ax.set_ylabel("wall time per solve [ms] (median of 3)")
    ax.set_title("work-precision, one 50 ms closed-loop step (seed 000)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig.savefig(RESULTS / "benchmark_simulate_wp.png", dpi=120)
    print(f"   wrote {RESULTS / 'benchmark_simulate_wp.png'}")


def _gradients(p0, system, sig, ts, quick):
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
    if quick:  # the reference and the fastest: two compilations fewer
        configurations = configurations[:1] + configurations[-1:]
    fns = {"forward solve + loss": jax.jit(lambda th: loss(th, jaxsv.SolverSettings()))}
    fns.update({label: jax.jit(jax.grad(lambda th, st=st: loss(th, st))) for label, st in configurations})
    values = {label: jax.block_until_ready(f(theta0)) for label, f in fns.items()}  # compile
    # interleaved rounds, the best of each: a burst of load on this shared machine then hits
    # every candidate alike instead of one (the forward solve's timing is every ratio's divisor)
    rounds = {label: [] for label in fns}
    for _ in range(5):
        for label, f in fns.items():
            rounds[label].append(timed(lambda f=f: f(theta0))[0])
    best = {label: float(np.median(v)) for label, v in rounds.items()}
    t_fwd = best["forward solve + loss"]
    print(f"\n4. gradient (jax.grad) of a loss with respect to all {len(names)} physical parameters (median of 5 interleaved rounds)")
    print(f"   {'forward solve + loss':42s} {t_fwd * 1e3:9.1f} ms")
    grad_ratio, g_ref = None, values[configurations[0][0]]
    for label, _ in configurations:
        t_g, gv = best[label], values[label]
        assert bool(jnp.all(jnp.isfinite(gv)))
        agree = float(jnp.max(jnp.abs(gv - g_ref)) / jnp.max(jnp.abs(g_ref)))
        print(f"   {label:42s} {t_g * 1e3:9.1f} ms   {t_g / t_fwd:5.2f}x the forward solve   (differs from the first by {agree:.0e})")
        grad_ratio = t_g / t_fwd if grad_ratio is None else min(grad_ratio, t_g / t_fwd)
    return grad_ratio


# ---- 6 and 7. a family's no-load bench over a fault x temperature grid: the DDV and the DREHSV --------

class BatchCase(NamedTuple):
    """One family's batch section: a step of the bench command from rest over a grid of one
    fault (or defect) x temperature, jaxsv's vmapped batch against the family's numba port."""

    number: int  # section number in the printout
    family: str  # jaxsv family; also --<family>-only and experiments/results/benchmark_simulate_<family>.md
    label: str  # the family's short name in the baseline line
    title: str  # the valve, as the section's heading names it
    batch_name: str  # the results note's title
    port: object  # the numba port: parameter_vectors, state_scales, rest_state, scaled_rhs, scaled_jacobian, N_STATES
    command: float  # A: the step of the bench command at t = 0
    driven: str  # what the command drives, for the heading
    drive: Callable  # command [A] -> the port's drive argument
    ts: np.ndarray  # output times [s]
    variant: Callable  # (params, fault axis value, temperature [C]) -> params
    axis: tuple  # (description, low, high) of the fault axis
    temperatures: tuple  # (low, high) [C]
    rk4: tuple | None  # (step [s], steps per output) of the port's fixed-step RK4 batch, or None (no such rows)


SWEEP_HALF_DECADES = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8)  # atol = rtol * 1e-2 as jaxsv
SCIPY_METHODS = {"odeint": "odeint LSODA", "Radau": "solve_ivp Radau", "BDF": "solve_ivp BDF"}
RK4_REFINE = (1, 2, 4, 8, 16, 32, 64)  # RK4 steps dt / refine tried for jaxsv's error
RK4_TIMED = 100  # points the refined RK4 is timed on (fixed steps: every point costs the same)
DDV_DT, DDV_EVERY = 18.5e-6, 27  # the paper's RK4 step [s]; an output every 27 steps (0.4995 ms)
DREHSV_SUPPLIES = ("supply1", "supply2", "pilot_supply1", "pilot_supply2")


def ddv_variant(p, short, temperature_C):
    """The DDV with a fraction ``short`` of coil 1's turns shorted, oil and motor at ``temperature_C``."""
    p = jaxsv.apply_fault(p, "partial_short_1", short)
    return P.replace(p, "supply1.temperature", temperature_C + 273.15)


def drehsv_variant(p, clog, temperature_C):
    """The DREHSV with the left nozzles of system 1's bridges clogged by the fraction ``clog``,
    the oil of all four circuits at ``temperature_C``."""
    p = jaxsv.apply_fault(p, "nozzle_clog_left_1", clog)
    for section in DREHSV_SUPPLIES:
        p = P.replace(p, f"{section}.temperature", temperature_C + 273.15)
    return p


CASES = {
    "ddv": BatchCase(6, "ddv", "DDV", "direct-drive valve (seed 003)", "the direct-drive valve batch", nd,
                     0.025, "all four coils", lambda c: np.full(nd.N_COILS, c), np.arange(201) * DDV_EVERY * DDV_DT,
                     ddv_variant, ("short fraction of coil 1", 0.0, 0.9), (-40.0, 120.0), (DDV_DT, DDV_EVERY)),
    # about half the rated command (9.41 mA): the spool reference 0.425 mm, settled after its overshoot by ~40 ms
    "drehsv": BatchCase(7, "drehsv", "DREHSV", "double-redundancy valve (seed 002)", "the DREHSV batch", ndr,
                        0.005, "the bench command (the spool reference of the four channels' loops)", float,
                        np.linspace(0.0, 0.04, 201), drehsv_variant, ("left-nozzle clog of system 1", 0.0, 0.3),
                        (-40.0, 120.0), None),
}


def bench_solve(args):
    """One compiled-RHS scipy solve of a case's step from rest: (case family, parameter vector,
    method, rtol) -> scaled states at the case's times (``odeint`` is LSODA; Radau and BDF get the
    compiled Jacobian)."""
    key, Pv, method, rtol = args
    case = CASES[key]
    scale = case.port.state_scales(Pv)
    extra, z0, ts = (Pv, scale, case.drive(case.command)), case.port.rest_state(Pv) / scale, case.ts
    if method == "odeint":
        z, info = odeint(case.port.scaled_rhs, z0, ts, args=extra, Dfun=case.port.scaled_jacobian, rtol=rtol,
                         atol=rtol * 1e-2, mxstep=500000, full_output=True)
        if info["message"] != "Integration successful.":
            raise RuntimeError(f"odeint failed: {info['message']}")
        return z
    sol = solve_ivp(lambda t, z: case.port.scaled_rhs(z, t, *extra), (0.0, ts[-1]), z0, method=method, t_eval=ts,
                    rtol=rtol, atol=rtol * 1e-2, jac=lambda t, z: case.port.scaled_jacobian(z, t, *extra))
    if not sol.success:
        raise RuntimeError(f"scipy {method} failed: {sol.message}")
    return sol.y.T


bench_solve_cpu = functools.partial(cpu_timed, bench_solve)


def case_rk4(case, Pb, refine=1):
    """The port's compiled RK4 over the parameter vectors ``Pb`` at the case's step / refine:
    scaled states at the case's times."""
    dt, every = case.rk4
    scales = case.port.state_scales(Pb)
    return case.port.rk4_batch(case.port.rest_state(Pb) / scales, (case.ts.size - 1) * every * refine, every * refine,
                               dt / refine, Pb, scales, case.drive(case.command))


def _pool_timing(pool, jobs, repeat=3) -> Timing:
    """Median wall seconds of ``repeat`` pool maps of :func:`bench_solve` over ``jobs``, the median
    of the workers' CPU seconds, and the last results stacked."""
    walls, cpus, done = [], [], None
    for _ in range(repeat):
        w0 = time.perf_counter()
        done = pool.map(bench_solve_cpu, jobs, chunksize=max(1, len(jobs) // (8 * CORES)))
        walls.append(time.perf_counter() - w0)
        cpus.append(sum(c for _, c in done))
    return Timing(float(np.median(walls)), float(np.median(cpus)), np.stack([z for z, _ in done]))


def _jaxsv_batch(system, batch, sig, ts, settings, scales):
    """jaxsv's vmapped batch: (first call's wall seconds, :class:`Timing` of warm calls, scaled states)."""
    run = lambda: jaxsv.simulate_batch(system, batch, sig, ts, settings=settings)
    t0 = time.perf_counter()
    jax.block_until_ready(run())
    first = time.perf_counter() - t0
    tm = measure(run, repeat=3)
    return first, tm, np.asarray(tm.result.states) / scales[:, None, :]


def _rk4_rows(case, system, batch, sig, Pb, Sb, ref, err, target, results):
    """Compiled fixed-step RK4 rows (at the case's step, and at the first step dt / refine that
    reaches jaxsv's error) and jaxsv's own rk4 at that step, appended to ``results``; returns
    (the RK4 batch's :class:`Timing`, its first call [s], refine or None, the refined RK4's wall
    time scaled to the grid or None, jaxsv's rk4 first call [s])."""
    dt, every = case.rk4
    n = Pb.shape[0]
    finite = lambda Z: np.where(np.isfinite(Z), Z, np.inf)
    t0 = time.perf_counter()
    case_rk4(case, Pb[:2])
    rk4_first = time.perf_counter() - t0
    rk = measure(lambda: case_rk4(case, Pb), repeat=3)
    results.append((f"numba RK4 dt {dt * 1e6:g} us, prange on {CORES} cores", rk.wall, rk.cpu, err(finite(rk.result[ref])), n))
    refine = next((k for k in RK4_REFINE if np.max(err(case_rk4(case, Pb[ref], k))) <= target), None)
    w_matched = None
    if refine is not None:
        sub = np.linspace(0, n - 1, min(n, RK4_TIMED)).astype(int)
        rkm = measure(lambda: case_rk4(case, Pb[sub], refine), repeat=3)
        w_matched = rkm.wall * n / sub.size  # fixed steps: every point costs the same
        results.append((f"numba RK4 dt {dt / refine * 1e6:.3g} us, prange on {CORES} cores*", w_matched,
                        rkm.cpu * n / sub.size, err(case_rk4(case, Pb[ref], refine)), sub.size))
    # jaxsv's own RK4 at the same step (SolverSettings(solver="rk4", dt=...)), the same vmapped batch
    rk4_settings = jaxsv.SolverSettings(solver="rk4", dt=dt, max_steps=(case.ts.size - 1) * every + 10)
    jax_rk4_first, j4, z_j4 = _jaxsv_batch(system, batch, sig, jnp.asarray(case.ts), rk4_settings, Sb)
    results.append((f"jaxsv vmap, rk4 dt {dt * 1e6:g} us", j4.wall, j4.cpu, err(finite(z_j4[ref])), n))
    return rk, rk4_first, refine, w_matched, jax_rk4_first


def _batch_section(case: BatchCase, quick):
    lines = []

    def say(text=""):
        print(text)
        lines.append(text)

    n_s, n_T = (10, 10) if quick else (40, 25)
    port, ts_np, (axis, lo, hi), (T_lo, T_hi) = case.port, case.ts, case.axis, case.temperatures
    p0 = jaxsv.load_params(case.family)
    system = jaxsv.get_family(case.family).bench_systems()[0]  # no load; its one input `current` is the bench command
    S, Tc = (a.ravel() for a in np.meshgrid(np.linspace(lo, hi, n_s), np.linspace(T_lo, T_hi, n_T), indexing="ij"))
    n = S.size
    batch = jax.vmap(lambda s, T: case.variant(p0, s, T))(jnp.asarray(S), jnp.asarray(Tc))
    Pb = port.parameter_vectors(batch)
    Sb = port.state_scales(Pb)
    sig, ts = Step(case.command, start=0.0), jnp.asarray(ts_np)
    settings = jaxsv.SolverSettings()
    say(f"\n{case.number}. {case.title}, no-load bench, {case.command * 1e3:.3g} mA step of {case.driven} for "
        f"{ts_np[-1] * 1e3:.1f} ms ({ts_np.size} outputs): {n} points = {axis} {lo:g}-{hi:g} ({n_s}) x "
        f"temperature {T_lo:g}..{T_hi:g} C ({n_T}); load average {os.getloadavg()[0]:.1f}, {CORES} cores")

    # jaxsv: the vmapped batch with the valve's own solver at its default tolerances
    nb_first = timed(lambda: bench_solve((case.family, Pb[0], "odeint", 1e-6)))[0]  # numba compile or its on-disk cache
    jax_first, jb, zj = _jaxsv_batch(system, batch, sig, ts, settings, Sb)
    steps = np.asarray(jb.result.num_steps)

    # reference points: the grid's corners and middle, Radau at rtol 1e-11 on the compiled RHS
    ref = [a * n_T + b for a, b in ((0, 0), (0, n_T - 1), (n_s - 1, 0), (n_s - 1, n_T - 1), (n_s // 2, n_T // 2))]
    solve_at = lambda method, rtol, points: np.stack([bench_solve((case.family, Pb[i], method, rtol)) for i in points])
    z_ref = solve_at("Radau", 1e-11, ref)
    ref_check = float(np.max(np.abs(solve_at("odeint", 1e-12, ref) - z_ref)))
    err = lambda Z: np.max(np.abs(Z - z_ref), axis=(1, 2))  # per reference point, scaled states
    e_jax = err(zj[ref])
    target = float(np.max(e_jax))
    say(f"   jaxsv: {system.default_solver}, rtol {float(settings.rtol):g}, {int(np.sum(np.asarray(jb.result.ok)))}/{n} solved, "
        f"steps mean {steps.mean():.0f} max {steps.max()} (lock-step efficiency {steps.mean() / steps.max():.2f})")
    say(f"   error = max |z - z_ref| on scaled states at {len(ref)} reference points (corners and middle of the grid; z_ref: "
        f"Radau rtol 1e-11, compiled RHS; against LSODA rtol 1e-12 {ref_check:.1e}); jaxsv's {target:.1e}")

    # scipy on the compiled RHS: the loosest tolerance of the sweep that reaches jaxsv's error there
    say(f"   sweep on the reference points (error; wall ms for the {len(ref)} solves, one process):")
    say(f"   {'method':16s}" + "".join(f" {r:>8.0e}" for r in SWEEP_HALF_DECADES))
    chosen = {}
    for m, label in SCIPY_METHODS.items():
        rows = []
        for r in SWEEP_HALF_DECADES:
            t0 = time.perf_counter()
            e = float(np.max(err(solve_at(m, r, ref))))
            rows.append((r, e, time.perf_counter() - t0))
        chosen[m] = next((r for r, e, _ in rows if e <= target), SWEEP_HALF_DECADES[-1])
        say(f"   {label:16s}" + "".join(f" {e:8.1e}" for _, e, _ in rows))
        say(f"   {'':16s}" + "".join(f" {w * 1e3:8.1f}" for _, _, w in rows))
    results, traj = [("jaxsv vmap, one batch", jb.wall, jb.cpu, e_jax, n)], {}
    with mp.get_context("spawn").Pool(CORES) as pool:
        pool.map(bench_solve, [(case.family, Pb[0], m, 1e-6) for m in SCIPY_METHODS for _ in range(CORES)])  # workers import, load numba's cache
        for m, label in SCIPY_METHODS.items():
            tm = _pool_timing(pool, [(case.family, Pb[i], m, chosen[m]) for i in range(n)])
            traj[m] = tm.result
            results.append((f"{label} (rtol {chosen[m]:g}), {CORES} processes", tm.wall, tm.cpu, err(tm.result[ref]), n))
    if case.rk4 is not None:
        rk4 = _rk4_rows(case, system, batch, sig, Pb, Sb, ref, err, target, results)
    say(f"   {'method':46s} {'wall [s]':>9s} {'CPU [s]':>9s} {'per sim [ms]':>13s} {'max error':>10s}  errors at the reference points")
    for name, w, c, e, _ in results:
        say(f"   {name:46s} {w:9.2f} {c:9.2f} {w / n * 1e3:13.3f} {np.max(e):10.1e}  " + " ".join(f"{x:.0e}" for x in e))
    # over the whole grid, against odeint's batch (its error at the reference points above)
    dev = lambda Z: np.max(np.where(np.isfinite(Z), np.abs(Z - traj["odeint"]), np.inf), axis=(1, 2))
    d_jax = dev(zj)
    if case.rk4 is None:
        say(f"   over all {n} points against odeint's batch: jaxsv within {d_jax.max():.1e}")
    else:
        dt = case.rk4[0]
        rk, rk4_first, refine, w_matched, jax_rk4_first = rk4
        if refine is not None:
            say(f"   * timed on {min(n, RK4_TIMED)} points spread over the grid, scaled to {n} (fixed steps: every point costs the same)")
        else:
            say(f"   RK4 does not reach jaxsv's error at any step down to {dt / RK4_REFINE[-1] * 1e6:.2g} us")
        d_rk4 = dev(rk.result)
        bad = d_rk4 > 1e-3  # the points named by the axis' plural ("short fraction of coil 1": "short fractions")
        say(f"   over all {n} points against odeint's batch: jaxsv within {d_jax.max():.1e}; RK4 at {dt * 1e6:g} us off by more "
            f"than 1e-3 of a state's scale at {int(bad.sum())}/{n} points" +
            (f" ({axis.split(' of ')[0]}s {S[bad].min():.2f}-{S[bad].max():.2f}, up to {d_rk4.max():.1e}; within "
             f"{d_rk4[~bad].max():.1e} where it holds)" if bad.any() else f" (within {d_rk4.max():.1e})"))

    jw, jc = jb.wall, jb.cpu
    scipy_rows = results[1:1 + len(SCIPY_METHODS)]
    strongest = min(scipy_rows, key=lambda row: row[1])
    say("   ratios are the baseline's time over jaxsv's (above 1: jaxsv is faster)")
    against = f"   jaxsv against {strongest[0]}: wall {strongest[1] / jw:.3f}x, per core-second {strongest[2] / jc:.3f}x"
    numba_first = f"numba first call {nb_first:.1f} s (scipy RHS+Jacobian)"
    if case.rk4 is None:
        say(against)
    else:
        say(against + f"; against RK4 at {dt * 1e6:g} us: wall {rk.wall / jw:.3f}x, per core-second {rk.cpu / jc:.3f}x"
            + (f"; against RK4 at jaxsv's error: wall {w_matched / jw:.3f}x" if refine is not None else ""))
        say(f"   jaxsv's own rk4 at {dt * 1e6:g} us takes {results[-1][1] / jw:.3f}x the wall time of its {system.default_solver} "
            f"(first call {jax_rk4_first:.1f} s)")
        numba_first = f"numba first calls {nb_first:.1f} s (scipy RHS+Jacobian) and {rk4_first:.1f} s (RK4 batch)"
    say(f"   compile: jaxsv batch {jax_first - jw:.1f} s (first call {jax_first:.1f} s: end to end against "
        f"{strongest[0].split(' (')[0]} with its numba first call {strongest[1] + nb_first:.2f} s, "
        f"{(strongest[1] + nb_first) / jax_first:.3f}x); {numba_first}, compile or on-disk cache load")
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_note(RESULTS / f"benchmark_simulate_{case.family}.md", f"benchmark_simulate, section {case.number}: {case.batch_name} ({n} points)",
               f"Output of `python -m experiments.benchmark_simulate --{case.family}-only" + (" --quick" if quick else "") +
               f"` (jaxsv {jaxsv.__version__}, jax {jax.__version__}, {CORES} cores).\n\n```\n" + "\n".join(lines).strip("\n") + "\n```")
    print(f"baseline: {case.label} batch of {n}, {strongest[0]}, numba-compiled right-hand side and Jacobian, matched error")
    print(f"speedup: {strongest[1] / jw:.3f}x")


if __name__ == "__main__":
    main()
