"""Benchmark: a diagnosis with all single-fault hypotheses on one dataset (jaxsv, one batch of
trust-region Levenberg-Marquardt searches, after compilation) against a loop of
``scipy.optimize.least_squares`` fits, one per hypothesis, on the same data, from one run.

Data: the open-loop moog31 valve (current drive, open ports) with its left nozzle 20 % clogged,
oil at 50 C (off the nominal 40 C), from steady state, 4 mA current step at 1 ms; 20 ms of
spool position x_v and load flow Q_L at 201 samples with noise of 0.1 % of each output's
range. Hypotheses: every registered fault of the two-stage valve (``--quick``: six of them, on
10 ms and 101 samples); each is a one-parameter fit of the fault magnitude from 10 % of its
range (slide binding: 0.1 %, its ``Fault.search_start``), within its search range (:mod:`identification.diagnosis`).

* jaxsv: :func:`identification.diagnose` ('no fault' and every single fault in one batch;
  slide binding, whose friction is stiff, in a batch of its own), timed after a first call that
  compiles, the median of three calls; the first call is shown too.
* scipy: for each fault, ``least_squares(method="trf", jac="2-point", diff_step=1e-5)`` on the
  fault magnitude, bounded to the same range, driving the independent NumPy model
  (experiments/numpy_reference.py) with ``solve_ivp`` LSODA at rtol 1e-8 from its steady state
  (``scipy.optimize.fsolve`` on the model at zero current) -- the configuration that
  benchmark_fit found fastest for scipy at the same final cost.

Printed: per hypothesis the magnitude and cost of both, the ranking's top, the wall times and
their ratio. The headline is against the strongest baseline: the same loop of fits on the
numba-compiled model (experiments/numba_reference.py: the compiled Tsit5 loop at rtol 1e-8, the
steady state by ``fsolve`` on the compiled field), the hypotheses spread over all cores by a
process pool; its ratio is given after compilation and end to end (jaxsv's first call against
the pool's start, compilation and fits).

    python -m experiments.benchmark_diagnose            # all faults, 20 ms, 201 samples
    python -m experiments.benchmark_diagnose --quick    # six faults, 10 ms, 101 samples (< 2 min)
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
from scipy.optimize import fsolve, least_squares  # noqa: E402

import jaxsv  # noqa: E402
from experiments import numba_reference as nb  # noqa: E402
from experiments.benchmark_fit import I_STEP, NOISE, OUTPUTS, T_STEP, ScipyModel  # noqa: E402
from experiments.common import platform_line  # noqa: E402
from experiments.numpy_reference import flat_values  # noqa: E402
from identification import TimeDomain, fit_settings  # noqa: E402
from identification.diagnosis import _search_range, diagnose  # noqa: E402
from jaxsv import parameters as P  # noqa: E402
from jaxsv.analysis import operating_point  # noqa: E402
from jaxsv.signals import Step  # noqa: E402

TRUE_FAULT = ("nozzle_clog_left", 0.2)
TEMPERATURE_K = 273.15 + 50.0
QUICK_FAULTS = ["nozzle_clog_left", "nozzle_clog_right", "orifice_clog_left", "feedback_spring_loss", "torque_motor_gain_loss",
                "spool_edge_wear"]
REPEATS = 3  # jaxsv diagnoses timed after compilation; the ratio takes their median
LSODA = ("LSODA", 1e-8, 1e-5)  # method, rtol, diff_step (benchmark_fit's configuration b)


class FaultModel(ScipyModel):
    """The scipy side of one hypothesis: residuals as a function of the fault magnitude, from
    the model's steady state."""

    def __init__(self, nominal, fault, ts, measured, noise):
        super().__init__(flat_values(nominal), None, ts, measured, noise, LSODA[0], LSODA[1])
        self.nominal, self.fault = nominal, fault

    def values_at(self, theta) -> dict:
        return flat_values(jaxsv.faults.get_fault(self.nominal, self.fault).apply(self.nominal, float(theta[0])))  # the search range reaches below 0

    def initial_state(self, ref, f, z):
        return fsolve(lambda y: f(0.0, y), z, xtol=1e-12)

    def residuals(self, m):
        y = self.outputs(m)
        return np.concatenate([(y[k] - self.measured[k]) / self.noise[k] for k in self.measured])


# ---- the compiled baseline: one least_squares fit per hypothesis, the hypotheses spread over
# all cores (a process pool), each simulation by the numba-compiled Tsit5 loop -----------------

_WORKER = {}


def _first(fault) -> float:
    """The fraction of its range a fault's baseline search starts from: the diagnosis' first
    start (0.1), or the fault's own ``search_start``."""
    return 0.1 if fault.search_start is None else fault.search_start


def _worker_init(ts, measured, noise, faults):
    """Per process: the nominal set and, per fault, its magnitude -> parameter-vector map (a
    jitted jaxsv call, about 0.05 ms: the fault definitions are jaxsv's)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    nominal = jaxsv.load_params("moog31")
    names = list(nb.KEYS)
    vec = lambda p: jnp.stack([jnp.asarray(P.get(p, n), dtype=jnp.float64) for n in names])
    maps = {f: jax.jit(lambda m, f=f: vec(jaxsv.faults.get_fault(nominal, f).apply(nominal, m))) for f in faults}
    for f in faults:
        maps[f](0.1).block_until_ready()
    _, sc, x0 = nb.open_current_vector(flat_values(nominal))
    _WORKER.update(ts=np.asarray(ts), measured=measured, noise=noise, maps=maps, scale=sc, x0=x0)


def _compiled_fit(job):
    """One hypothesis: (fault, m0, lo, hi) -> (magnitude, cost, simulations, CPU seconds)."""
    f, m0, lo, hi = job
    W = _WORKER
    c0, sims = time.process_time(), [0]

    def residuals(m):
        Pv = np.asarray(W["maps"][f](float(m[0])))
        Pv = nb.with_oil(np.concatenate([Pv, [0.0, 0.0]]))
        sc, ts = W["scale"], W["ts"]
        z0 = fsolve(lambda z: nb.scaled_rhs(z, 0.0, Pv, sc, 0.0, np.inf), W["x0"] / sc, xtol=1e-12)
        Z = nb.tsit5_solve(z0, ts, Pv, sc, I_STEP, T_STEP, 1e-8, 1e-10, 200000)[0]
        sims[0] += 1
        y = {"x_v": Z[:, 2] * sc[2], "Q_L": nb.load_flow(Z, ts, Pv, sc, I_STEP, T_STEP)}
        return np.concatenate([(y[k] - W["measured"][k]) / W["noise"][k] for k in W["measured"]])

    try:
        r = least_squares(residuals, [m0], bounds=([lo], [hi]), method="trf", jac="2-point", diff_step=LSODA[2])
        out = (float(r.x[0]), 0.5 * float(np.sum(r.fun**2)))
    except RuntimeError:
        out = (float("nan"), float("inf"))
    return (*out, sims[0], time.process_time() - c0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="six faults, 10 ms, 101 samples (under two minutes)")
    a = ap.parse_args()
    nominal = jaxsv.load_params("moog31")
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    faults = QUICK_FAULTS if a.quick else [f.name for f in jaxsv.list_faults(nominal)]
    t_end, n = (0.01, 101) if a.quick else (0.02, 201)
    ts = jnp.linspace(0.0, t_end, n)
    sig = Step(I_STEP, start=T_STEP)
    truth = jaxsv.apply_fault(P.replace(nominal, "supply.temperature", TEMPERATURE_K), *TRUE_FAULT)
    clean = jaxsv.simulate(system, truth, sig, ts, x0=operating_point(system, truth, {"current": 0.0}).x,
                           settings=fit_settings(rtol=1e-10, atol=1e-12))
    rng = np.random.default_rng(0)
    noise = {k: NOISE * float(np.ptp(np.asarray(clean[k]))) for k in OUTPUTS}
    measured = {k: np.asarray(clean[k]) + noise[k] * rng.standard_normal(n) for k in OUTPUTS}
    exp = TimeDomain(system, {"current": sig}, ts, {k: jnp.asarray(v) for k, v in measured.items()}, noise)
    print(platform_line())
    print(f"data: {TRUE_FAULT[0]} = {TRUE_FAULT[1]} at {TEMPERATURE_K - 273.15:.0f} C, {I_STEP * 1e3:.0f} mA step, "
          f"{t_end * 1e3:.0f} ms, {n} samples of {' and '.join(OUTPUTS)}; {len(faults)} single-fault hypotheses + 'no fault'\n")

    t0 = time.perf_counter()
    diagnose(system, nominal, [exp], faults=faults)
    t_first = time.perf_counter() - t0
    runs = []
    for _ in range(REPEATS):  # a burst of load on this shared machine moves one 2 s run by 50 %
        t0 = time.perf_counter()
        d = diagnose(system, nominal, [exp], faults=faults)
        runs.append(time.perf_counter() - t0)
    t_jax = float(np.median(runs))

    t_scipy, rows = 0.0, {}
    for f in faults:
        fault = jaxsv.faults.get_fault(nominal, f)
        lo, hi = _search_range(nominal, fault)
        m0 = lo + _first(fault) * (hi - lo)
        model = FaultModel(nominal, f, ts, measured, noise)
        t1 = time.perf_counter()
        try:
            r = least_squares(model.residuals, [m0], bounds=([lo], [hi]), method="trf", jac="2-point", diff_step=LSODA[2])
            rows[f] = (float(r.x[0]), 0.5 * float(np.sum(r.fun**2)), model.simulations)
        except RuntimeError as e:  # the solver failed at some magnitude
            rows[f] = (float("nan"), float("inf"), model.simulations)
            print(f"   scipy {f}: {e}")
        t_scipy += time.perf_counter() - t1
        print(f"   scipy {f:28s} {time.perf_counter() - t1:7.1f} s  ({model.simulations} simulations)", flush=True)

    # the compiled baseline over all cores
    cores = os.cpu_count() or 1
    jobs = []
    for f in faults:
        fault = jaxsv.faults.get_fault(nominal, f)
        lo, hi = _search_range(nominal, fault)
        jobs.append((f, lo + _first(fault) * (hi - lo), lo, hi))
    ctx = mp.get_context("spawn")
    t0 = time.perf_counter()
    with ctx.Pool(cores, initializer=_worker_init, initargs=(np.asarray(ts), measured, noise, faults)) as pool:
        pool.map(_compiled_fit, [(faults[0], jobs[0][1], jobs[0][2], jobs[0][3])] * cores)  # warm every worker
        t_warm = time.perf_counter() - t0
        t1 = time.perf_counter()
        compiled_rows = dict(zip(faults, pool.map(_compiled_fit, jobs, chunksize=1)))
        t_compiled = time.perf_counter() - t1
    cpu_compiled = sum(r[3] for r in compiled_rows.values())

    print(f"\n   {'hypothesis':28s} {'jaxsv magnitude':>16s} {'cost':>12s}   {'scipy magnitude':>16s} {'cost':>12s}   {'compiled':>12s} {'cost':>12s}")
    for h in d.hypotheses:
        if not h.faults:
            print(f"   {'no fault':28s} {'':>16s} {0.5 * h.chi2:12.2f}")
            continue
        f = h.faults[0]
        m_s, c_s, _ = rows[f]
        m_c, c_c = compiled_rows[f][:2]
        print(f"   {f:28s} {h.estimates[0].magnitude:16.5g} {0.5 * h.chi2:12.2f}   {m_s:16.5g} {c_s:12.2f}   {m_c:12.5g} {c_c:12.2f}")
    best_scipy = min(rows, key=lambda f: rows[f][1])
    best_compiled = min(compiled_rows, key=lambda f: compiled_rows[f][1])
    print(f"\n   ranking: jaxsv {d.best.name} first ({d.conclusion()}); scipy's lowest cost: {best_scipy}")
    print(f"   compiled baseline's lowest cost: {best_compiled}")
    ok = d.best.name == TRUE_FAULT[0] and best_scipy == TRUE_FAULT[0] and best_compiled == TRUE_FAULT[0]
    print(f"   both find the true fault: {'yes' if ok else 'NO'}")
    print(f"\n   jaxsv diagnose, first call (compiling)   {t_first:8.1f} s")
    print(f"   jaxsv diagnose, after compilation        {t_jax:8.1f} s   (median of {', '.join(f'{r:.1f}' for r in runs)} s; "
          f"{d.iterations} LM iterations over the batches)")
    print(f"   scipy least_squares loop                 {t_scipy:8.1f} s   ({sum(r[2] for r in rows.values())} simulations)")
    print(f"   compiled baseline, {cores} processes        {t_compiled:8.1f} s   (CPU {cpu_compiled:.1f} s; "
          f"{sum(r[2] for r in compiled_rows.values())} simulations; workers' start and compilation {t_warm:.1f} s)")
    ratio = t_compiled / t_jax
    end_to_end = (t_compiled + t_warm) / t_first
    print(f"summary: {len(faults)} hypotheses in {t_jax:.1f} s after compilation; against the compiled baseline on {cores} cores "
          f"{ratio:.2f}x, compile included {end_to_end:.2f}x (floor 2x, goal 5x); interpreted scipy loop (1 core) {t_scipy / t_jax:.1f}x")
    print(f"baseline: one scipy least_squares fit per hypothesis on the numba-compiled model (Tsit5 loop, rtol 1e-8), {cores} processes")
    print(f"speedup: {ratio:.2f}x")


if __name__ == "__main__":
    main()
