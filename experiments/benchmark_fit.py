"""Benchmark: jaxsv's fit against scipy.optimize.least_squares driving solve_ivp with
finite-difference Jacobians, on the same data and model, from one run.

The headline is against the strongest baseline: ``least_squares`` on the numba-compiled model
(experiments/numba_reference.py), configurations c (the compiled Tsit5 loop, jaxsv's method
and fit tolerance, the Jacobian's simulations on all cores) and d (``odeint`` LSODA with the
compiled right-hand side and Jacobian). Configurations a and b below use the interpreted NumPy
model and stay as labelled rows.

Problem (the time-domain fit of tests/test_fit.py, with noise): the open-loop two-stage valve
(moog31, current drive, open ports) answering a 4 mA current step at 1 ms; 20 ms of spool
position x_v and load flow Q_L at 201 samples, simulated by jaxsv at rtol 1e-10 with white
noise of 0.1 % of each output's range added (seed 0). Free: K_f, M0, K_a, x_f0, w (the five of
the test), started 10 % off the truth (alternately low and high; never the truth). ``--quick``
(under two minutes on this 2-core machine): the same five parameters on 6 ms at 61 samples,
the accuracy calibration with the explicit methods and LSODA from rtol 1e-8 on only (BDF and
Radau were 2-4x slower than LSODA in every run), scipy configuration b only (the one of the
headline), and the profile without the residual/Jacobian split (which compiles a Jacobian of
its own). Fewer free parameters would lower the ratio: a Jacobian costs scipy p simulations,
jaxsv's forward mode about the same for 3 directions as for 5 (about 16 residual evaluations).

Both sides minimise the same function of the same coordinates from the same start: the cost
0.5 sum r^2 of the noise-scaled residuals ``r = (model - measured) / noise`` at the sample times
(x_v, then Q_L), as a function of jaxsv's unconstrained coordinates z (log-logistic within the
parameters' physical bounds, :mod:`identification.free`; scipy gets a NumPy copy of the map).

* jaxsv: :func:`identification.fit` (Levenberg-Marquardt, Jacobians by forward-mode autodiff
  through the diffrax solve, at its fit tolerance rtol 1e-8), with scipy's default stop
  tolerances (ftol = xtol = gtol = 1e-8; jaxsv's own default ftol is 1e-10). Timed once after
  compilation, from the same start; the first call (compilation included) is shown too.
* scipy: ``least_squares(method="trf", jac="2-point", x_scale="jac")`` (default stop tests) on
  the independent NumPy model (experiments/numpy_reference.py), integrated by ``solve_ivp`` in two segments split at
  the step (jaxsv hands the step time to its step-size controller) with ``t_eval`` at the
  samples. Two configurations, both shown:

  a. equal simulation accuracy (as benchmark_simulate): the fastest of LSODA, RK45, DOP853, BDF
     and Radau, each at the loosest rtol (1e-6 ... 1e-11, atol = rtol / 100 on the scaled
     states) whose output error at the start, in noise units against Radau at rtol 1e-11, is
     no larger than jaxsv's; default difference step. (LSODA or DOP853 at rtol 1e-10 in our
     runs, within timing noise of each other; in the final runs it stopped 0.1-0.65 standard
     errors short of the optimum at scipy's xtol, so it did not count.)
  b. scipy's best configuration found by measurement: LSODA at rtol 1e-8 with
     ``diff_step=1e-5``. Its simulations are about 25x less accurate than jaxsv's, yet its fit
     ends at the same point, in less time than (a). Measured on the full problem (simulations
     per fit): with the default difference step (sqrt(eps)) LSODA at rtol 1e-8 and 1e-9 stalls
     at a cost 60 % and 18 % above the optimum (the difference quotients see the solver's
     step-size decisions); at rtol 1e-8, diff_step 1e-4 needs more iterations (250 simulations
     against 215) and 1e-6 stops 0.24 standard errors off; rtol 1e-7 (step 3e-5) stalls 41 %
     above; rtol 1e-9 (217) and RK45 at 1e-8 (202) reach the same point with slower
     simulations; MINPACK's "lm" with the same step is as fast (203 simulations).

jaxsv runs at its defaults (``fit_settings()``: Tsit5 at rtol 1e-8 at the time of writing;
``--solver`` picks another); looser tolerances (1e-7, 1e-6) were not faster (more iterations
for the same point). For these five parameters Tsit5's forward-mode Jacobian agrees with
central differences at rtol 1e-12 to 3e-8 (relative to each column's largest entry).

"The same accuracy": a scipy fit counts when its final cost is within 1e-5 (relative) of
jaxsv's and its estimates within 0.05 standard errors (jaxsv's) of jaxsv's; the table says
which do. The headline ratio is the fastest scipy fit that counts against jaxsv after
compilation (if none counts, the equal-accuracy one, and the line above says so).

Profile (printed): one jaxsv residual evaluation and one Jacobian (forward mode, p directions),
jitted on their own after compilation, against one scipy simulation: the ratio of a fit is
about (scipy simulations x their cost) / (jaxsv evaluations x theirs).

Measured (this 2-core machine, shared with other work, so wall times carry +-30 %; jax 0.10.2
on CPU). Full, two runs of this version: jaxsv 1.93 and 2.22 s after compilation (24
iterations, 22 Jacobians; 10.4 and 14.9 s on the first call), scipy b 57.2 and 55.8 s (215
simulations); headline 29.6x and 25.1x (CPU time 15.8x and 13.8x: jaxsv's XLA uses both
cores); about 3.5 minutes a run. The version before (fit batches vmapped, jaxsv's own stop
tolerance ftol 1e-10): 2.9-4.1 s, 14.8-23.9x over four runs. One simulation is 34-83x faster
in jaxsv and the iterations are comparable (24 LM iterations, 29-34 scipy Jacobians); a
forward-mode Jacobian in 5 directions costs 6.6-8.5 residual evaluations where scipy's costs 5
simulations, so a Jacobian is 26-49x faster, and the fit follows it. Per solver step the
Jacobian costs about 40 us against 5 us for the plain step; the right-hand side's own JVP in 5
directions costs 3.5 us against 0.5 us, six times a step. (The variational equations,
``SolverSettings(adjoint="sensitivity")``, integrate the 5 sensitivity columns beside the state
on its own steps without diffrax's forward-mode machinery: no faster here, 53 against 42 ms per
fit iteration in ``--quick``: the tangents of the right-hand side are the cost.)
With ``--solver kvaerno5`` one simulation took 120-210 ms, no faster than scipy's LSODA, and
the fit stopped at its first Jacobian (lineax: non-finite input).

    python -m experiments.benchmark_fit            # 5 parameters, 20 ms, 201 samples
    python -m experiments.benchmark_fit --quick    # 5 parameters, 6 ms, 61 samples (< 2 min)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import odeint, solve_ivp  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

import jaxsv  # noqa: E402
from experiments import numba_reference as nb  # noqa: E402
from experiments.common import platform_line, timed  # noqa: E402
from experiments.numpy_reference import TwoStageReference, flat_values  # noqa: E402
from identification import TimeDomain, fit, fit_settings  # noqa: E402
from identification.free import free_parameters  # noqa: E402
from jaxsv import parameters as P  # noqa: E402
from jaxsv.signals import Step  # noqa: E402

FREE = ["feedback_spring.Kf", "torque_motor.M0", "armature.Ka", "pilot.xf0", "ports.w"]
I_STEP, T_STEP = 4e-3, 1e-3  # current step [A] at [s]
NOISE = 1e-3  # measurement noise (standard deviation) as a fraction of each output's range
OUTPUTS = ("x_v", "Q_L")
SCIPY_METHODS = ("LSODA", "RK45", "DOP853", "BDF", "Radau")
SCIPY_TOLS = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11]
REFERENCE_RTOL = 1e-11
BEST = ("LSODA", 1e-8, 1e-5)  # configuration b: method, rtol, diff_step
# the compiled baselines (numba right-hand side): c, jaxsv's own method and tolerance; d, LSODA as b
COMPILED = {"c": ("tsit5", 1e-8, 1e-5), "d": ("odeint", 1e-8, 1e-5)}
SAME_COST, SAME_SE = 1e-5, 0.05  # "the same accuracy": relative cost, estimates in standard errors
STOP = dict(ftol=1e-8, xtol=1e-8, gtol=1e-8)  # both sides' stop tests: scipy's defaults (jaxsv's fit defaults to ftol 1e-10)


def theta_np(fp, z):
    """NumPy copy of :meth:`identification.free.FreeParameters.theta` (the same coordinates)."""
    out = []
    for k, kind in enumerate(fp.kind):
        lo, hi, ref, zk = fp.lower[k], fp.upper[k], fp.ref[k], float(z[k])
        s = 1.0 / (1.0 + math.exp(-zk))
        if kind == "loglogistic":
            out.append(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * s))
        elif kind == "logistic":
            out.append(lo + (hi - lo) * s)
        elif kind == "logshift":
            out.append(lo + (ref - lo) * math.exp(zk))
        else:
            out.append(ref + (abs(ref) if ref != 0 else 1.0) * zk)
    return np.array(out)


class ScipyModel:
    """The scipy side: noise-scaled residuals of the NumPy reference model as a function of z,
    counting the simulations it runs."""

    def __init__(self, values, fp, ts, measured, noise, method, rtol):
        self.values, self.fp, self.ts = dict(values), fp, np.asarray(ts)
        self.measured, self.noise, self.method, self.rtol = measured, noise, method, rtol
        self.simulations = 0

    def values_at(self, theta) -> dict:
        """Flat parameter values with the free ones at ``theta``."""
        v = dict(self.values)
        v.update(zip(self.fp.names, (float(x) for x in theta)))
        return v

    def initial_state(self, ref, f, z):
        """Scaled start state: the reference's rest state."""
        return z

    def outputs(self, theta, method=None, rtol=None):
        method, rtol = method or self.method, rtol or self.rtol
        ref = TwoStageReference(self.values_at(theta), loop="open", drive="current", signal=lambda t: I_STEP if t >= T_STEP else 0.0)
        f, z, scale = ref.scaled()
        z = self.initial_state(ref, f, z)
        ts, t_end = self.ts, float(self.ts[-1])
        xs = []
        for a, b in ((float(ts[0]), T_STEP), (T_STEP, t_end)):  # split at the step
            inside = ts[(ts >= a) & ((ts < b) | (b == t_end))]
            te = np.unique(np.r_[inside, b])
            sol = solve_ivp(f, (a, b), z, method=method, t_eval=te, rtol=rtol, atol=rtol * 1e-2)
            if not sol.success:
                raise RuntimeError(f"scipy {method} failed: {sol.message}")
            xs.append(sol.y.T[np.isin(te, inside)] * scale)
            z = sol.y[:, -1]
        self.simulations += 1
        x = np.vstack(xs)
        return {"x_v": x[:, ref.names.index("x_v")], "Q_L": np.array([ref.evaluate(t, xi)[1]["Q_L"] for t, xi in zip(ts, x)])}

    def residuals(self, z):
        y = self.outputs(theta_np(self.fp, z))
        return np.concatenate([(y[k] - self.measured[k]) / self.noise[k] for k in self.measured])


class CompiledModel(ScipyModel):
    """The scipy side with the right-hand side compiled (experiments/numba_reference.py):
    ``method`` "odeint" (LSODA with the compiled Jacobian) or "tsit5" (the compiled Tsit5 loop,
    jaxsv's method and step rule). :meth:`jacobian` is scipy's 2-point difference quotient
    (the same relative step rule as ``least_squares(diff_step=...)``) with the columns' simulations
    run on all cores (the compiled loop releases the GIL), so both sides use every core."""

    def __init__(self, *args, diff_step=1e-5, pool=None, **kw):
        super().__init__(*args, **kw)
        self.diff_step, self.pool, self._last = diff_step, pool, None

    def outputs(self, theta, method=None, rtol=None):
        method, rtol = method or self.method, rtol or self.rtol
        Pv, sc, x0 = nb.open_current_vector(self.values_at(theta))
        ts, z0 = self.ts, x0 / sc
        if method == "tsit5":
            Z = nb.tsit5_solve(z0, ts, Pv, sc, I_STEP, T_STEP, rtol, rtol * 1e-2, 200000)[0]
        else:  # odeint in two segments split at the step, as the interpreted configuration
            extra = (Pv, sc, I_STEP, T_STEP)
            kw = dict(args=extra, Dfun=nb.scaled_jacobian, rtol=rtol, atol=rtol * 1e-2, mxstep=100000)
            before, after = ts[ts < T_STEP], ts[ts >= T_STEP]
            z1 = odeint(nb.scaled_rhs, z0, np.r_[before, T_STEP], **kw)
            z2 = odeint(nb.scaled_rhs, z1[-1], np.r_[T_STEP, after] if after[0] > T_STEP else after, **kw)
            Z = np.vstack([z1[:-1], z2[1:] if after[0] > T_STEP else z2])
        self.simulations += 1
        return {"x_v": Z[:, 2] * sc[2], "Q_L": nb.load_flow(Z, ts, Pv, sc, I_STEP, T_STEP)}

    def residuals(self, z):
        r = super().residuals(z)
        self._last = (np.array(z, copy=True), r)
        return r

    def jacobian(self, z):
        z = np.asarray(z, dtype=float)
        f0 = self._last[1] if self._last is not None and np.array_equal(self._last[0], z) else self.residuals(z)
        h = self.diff_step * np.where(z >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(z))
        cols = lambda j: (self.residuals(z + h[j] * np.eye(z.size)[j]) - f0) / h[j]
        return np.column_stack(list(self.pool.map(cols, range(z.size))))


def clocked(fn):
    """(wall-clock seconds, CPU seconds of this process, result) of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = jax.block_until_ready(fn())
    return time.perf_counter() - w0, time.process_time() - c0, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="6 ms, 61 samples, scipy configuration b only (under two minutes)")
    ap.add_argument("--solver", default=None, help="jaxsv's solver for the fit (tsit5, kvaerno5, ...) [fit_settings()'s]")
    a = ap.parse_args()
    t_run = time.perf_counter()
    free = FREE
    t_end, n_samples = (0.006, 61) if a.quick else (0.02, 201)

    truth_p = jaxsv.load_params("moog31")
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    sig = Step(I_STEP, start=T_STEP)
    ts = jnp.linspace(0.0, t_end, n_samples)
    settings = fit_settings()
    if a.solver:
        settings = dataclasses.replace(settings, solver=a.solver)
    solver = settings.solver or system.default_solver
    clean = jaxsv.simulate(system, truth_p, sig, ts, settings=dataclasses.replace(settings, rtol=1e-10, atol=1e-12))
    rng = np.random.default_rng(0)
    noise = {k: NOISE * float(np.ptp(np.asarray(clean[k]))) for k in OUTPUTS}
    measured = {k: np.asarray(clean[k]) + noise[k] * rng.standard_normal(n_samples) for k in OUTPUTS}
    truth = np.array([float(P.get(truth_p, n)) for n in free])
    start = truth_p
    for k, n in enumerate(free):
        start = P.replace(start, n, truth[k] * (0.9, 1.1)[k % 2])
    experiment = TimeDomain(system, {"current": sig}, ts, {k: jnp.asarray(v) for k, v in measured.items()}, noise, start="rest",
                            settings=settings)
    fp = free_parameters(start, free)
    z0 = fp.z(fp.values(start))
    values = flat_values(start)
    print(platform_line())
    print(f"problem: open-loop valve, {I_STEP * 1e3:.0f} mA step, {t_end * 1e3:.0f} ms, {n_samples} samples of {' and '.join(OUTPUTS)}, "
          f"noise {NOISE:.1%} of range; {len(free)} free ({', '.join(free)}), start +-10 % off the truth\n")

    # ---- 1. simulation accuracy at the start, in noise units ----------------------------------
    probe = ScipyModel(values, fp, ts, measured, noise, "Radau", REFERENCE_RTOL)
    y_ref = probe.outputs(theta_np(fp, z0))
    err = lambda y: max(float(np.max(np.abs(np.asarray(y[k]) - y_ref[k]))) / noise[k] for k in OUTPUTS)
    sim_jax = lambda p: jaxsv.simulate(system, p, sig, ts, settings=settings)  # compiled already for the data
    p_start = fp.apply(start, jnp.asarray(z0))
    timed(lambda: sim_jax(p_start).states)
    t_sim_jax, r_jax = timed(lambda: sim_jax(p_start), repeat=3)
    err_jax = err({k: r_jax[k] for k in OUTPUTS})
    print(f"1. one simulation at the start (error = max |y - y_ref| / noise against scipy Radau at rtol {REFERENCE_RTOL:g})")
    print(f"   {f'jaxsv {solver} (rtol {float(settings.rtol):g})':28s} {t_sim_jax * 1e3:8.1f} ms   error {err_jax:.1e}")
    candidates = {}
    methods, tols = (SCIPY_METHODS[:3], SCIPY_TOLS[2:]) if a.quick else (SCIPY_METHODS, SCIPY_TOLS)
    for method in methods:
        for tol in tols:
            t, y = timed(lambda: probe.outputs(theta_np(fp, z0), method=method, rtol=tol))
            e = err(y)
            if e <= err_jax:
                candidates[method] = (t, tol, e)
                print(f"   {f'scipy {method} (rtol {tol:g})':28s} {t * 1e3:8.1f} ms   error {e:.1e}")
                break
        else:
            print(f"   scipy {method}: no rtol down to {tols[-1]:g} is as accurate as jaxsv")
    method_a = min(candidates, key=lambda m: candidates[m][0])
    t_sim_scipy, tol_a, _ = candidates[method_a]
    t_b, y_b = timed(lambda: probe.outputs(theta_np(fp, z0), method=BEST[0], rtol=BEST[1]))
    print(f"   {f'scipy {BEST[0]} (rtol {BEST[1]:g})':28s} {t_b * 1e3:8.1f} ms   error {err(y_b):.1e}   (configuration b)")
    pool = ThreadPoolExecutor(os.cpu_count() or 1)
    compiled = {key: CompiledModel(values, fp, ts, measured, noise, method, tol, diff_step=step, pool=pool)
                for key, (method, tol, step) in COMPILED.items()}
    for key, model in compiled.items():
        model.outputs(theta_np(fp, z0))  # compile, or load numba's cache
        t, y = timed(lambda model=model: model.outputs(theta_np(fp, z0)), repeat=3)
        print(f"   {f'compiled {model.method} (rtol {model.rtol:g})':28s} {t * 1e3:8.1f} ms   error {err(y):.1e}   (configuration {key})")

    # ---- 2. the fits -----------------------------------------------------------------------
    rows = []
    t_first, c_first, res0 = clocked(lambda: fit(start, [experiment], free, **STOP))
    t_jax, c_jax, res = clocked(lambda: fit(start, [experiment], free, **STOP))
    accepted = int(np.sum(np.diff(res.history) < 0))
    for label, t, c, r in (("jaxsv fit, first call (compiling)", t_first, c_first, res0),
                           ("jaxsv fit, after compilation", t_jax, c_jax, res)):
        rows.append((label, t, c, r.iterations, f"{r.iterations} + {1 + accepted} with J", r.cost, r.estimates))
    scipy_fits = {}
    configurations = {"a": (method_a, tol_a, None), "b": BEST}
    if a.quick:
        del configurations["a"]
    for key, (method, tol, step) in configurations.items():
        model = ScipyModel(values, fp, ts, measured, noise, method, tol)
        t, c, ls = clocked(lambda: least_squares(model.residuals, z0, jac="2-point", method="trf", x_scale="jac", diff_step=step, **STOP))
        est = theta_np(fp, ls.x)
        scipy_fits[key] = (t, c, ls, est, model.simulations)
        label = f"{key}. scipy trf + {method} {tol:g}" + (f", step {step:g}" if step else "")
        rows.append((label, t, c, ls.njev, f"{model.simulations}", ls.cost, est))
    for key, model in compiled.items():
        model.simulations = 0
        t, c, ls = clocked(lambda model=model: least_squares(model.residuals, z0, jac=model.jacobian, method="trf", x_scale="jac", **STOP))
        est = theta_np(fp, ls.x)
        scipy_fits[key] = (t, c, ls, est, model.simulations)
        cores = f", Jacobian on {os.cpu_count()} threads" if model.method == "tsit5" else ""
        rows.append((f"{key}. scipy trf + compiled {model.method} {model.rtol:g}{cores}", t, c, ls.njev, f"{model.simulations}", ls.cost, est))

    print(f"\n2. the fits ({len(free)} parameters, {experiment.size} residuals; cost = 0.5 sum r^2; error = max |estimate / truth - 1|)")
    print(f"   {'method':38s} {'wall [s]':>9s} {'CPU [s]':>8s} {'iter.':>6s} {'simulations':>17s} {'final cost':>16s} {'error':>9s}")
    for label, t, c, it, sims, cost, est in rows:
        print(f"   {label:38s} {t:9.2f} {c:8.2f} {it:6d} {sims:>17s} {cost:16.10g} {np.max(np.abs(est / truth - 1)):9.2e}")
    print(f"   jaxsv standard errors (relative): {', '.join(f'{s:.1e}' for s in res.std_errors / np.abs(res.estimates))}")

    # ---- 3. the same accuracy? ---------------------------------------------------------------
    obj = eqx.filter_jit(lambda z: experiment.residuals(fp.apply(start, z)))
    cross = ScipyModel(values, fp, ts, measured, noise, method_a, tol_a)
    print("\n3. the same accuracy? (and each side's cost at the other's estimates: the same function)")
    z_jax = fp.z(res.estimates)
    c_cross = 0.5 * float(np.sum(cross.residuals(z_jax) ** 2))
    print(f"   cost at jaxsv's estimates evaluated by scipy ({method_a} {tol_a:g}): {c_cross:.10g}")
    counting = {}
    for key, (t, _, ls, est, _) in scipy_fits.items():
        d_cost = (ls.cost - res.cost) / res.cost
        d_se = float(np.max(np.abs(est - res.estimates) / res.std_errors))
        d_rel = float(np.max(np.abs(est / res.estimates - 1)))
        c_j = "" if a.quick else f" (jaxsv evaluates it at {0.5 * float(np.sum(np.asarray(obj(jnp.asarray(ls.x))) ** 2)):.10g})"
        same = abs(d_cost) <= SAME_COST and d_se <= SAME_SE
        if same:
            counting[key] = t
        print(f"   {key}: cost {d_cost:+.1e} relative to jaxsv's{c_j}; estimates differ by up to "
              f"{d_rel:.1e} relative = {d_se:.3f} standard errors: {'the same' if same else 'NOT the same'} "
              f"(limits {SAME_COST:g}, {SAME_SE:g} se); {ls.message}")

    # ---- 4. profile ---------------------------------------------------------------------------
    p = len(free)
    print("\n4. where the time goes (after compilation)")
    print(f"   jaxsv: {t_jax / res.iterations * 1e3:.0f} ms per iteration ({res.iterations} iterations, {1 + accepted} Jacobians)")
    if not a.quick:  # the split compiles a Jacobian of its own: the full run only
        jac = eqx.filter_jit(lambda z: jax.jacfwd(lambda zz: experiment.residuals(fp.apply(start, zz)))(z))
        zz = jnp.asarray(z0)
        timed(lambda: obj(zz))
        timed(lambda: jac(zz))
        t_r, _ = timed(lambda: obj(zz), repeat=3)
        t_j, _ = timed(lambda: jac(zz), repeat=3)
        n_jax = res.iterations * t_r + (1 + accepted) * (t_r + t_j)
        print(f"   jaxsv: residuals {t_r * 1e3:.1f} ms; Jacobian by forward mode ({p} directions) {t_j * 1e3:.1f} ms = {t_j / t_r:.1f} residual "
              f"evaluations; jitted on their own they account for {n_jax:.2f} s of the fit's {t_jax:.2f} s")
    for key, (t, _, ls, _, sims) in scipy_fits.items():
        per = t / sims
        line = f"   scipy {key}: {per * 1e3:.0f} ms per simulation in the fit, {ls.njev} Jacobians of {p} simulations"
        if not a.quick:
            line += f"; one simulation = {per / t_r:.0f}x jaxsv's residuals, a Jacobian = {p * per / t_j:.1f}x jaxsv's"
        print(line)

    # ---- headline ------------------------------------------------------------------------------
    strong = {k: v for k, v in counting.items() if k in COMPILED}
    if strong:
        key = min(strong, key=strong.get)
        note = f"the fastest compiled-baseline fit to the same accuracy ({key})"
    elif counting:
        key = min(counting, key=counting.get)
        note = f"no compiled-baseline fit reached the same accuracy; the fastest that did ({key})"
    else:
        key = min(scipy_fits)
        note = f"NO scipy fit reached the same accuracy; ratio of fit {key}"
    speedup = scipy_fits[key][0] / t_jax
    print(f"\nsummary: {note} {scipy_fits[key][0]:.1f} s against jaxsv's {t_jax:.2f} s after compilation "
          f"(CPU time {scipy_fits[key][1] / c_jax:.1f}x; against the first call, {t_first:.1f} s: {scipy_fits[key][0] / t_first:.1f}x); "
          + (f"equal simulation accuracy (a) {scipy_fits['a'][0] / t_jax:.1f}x; " if "a" in scipy_fits else "")
          + f"interpreted scipy (b) {scipy_fits['b'][0] / t_jax:.1f}x; floor 3x, goal 10x against the compiled baseline; "
          f"this run took {time.perf_counter() - t_run:.0f} s")
    method_k = compiled[key].method if key in compiled else configurations[key][0]
    print(f"baseline: scipy least_squares (trf, 2-point Jacobian) + {method_k}"
          + (" with the numba-compiled right-hand side" if key in compiled else " with the interpreted NumPy right-hand side"))
    print(f"speedup: {speedup:.1f}x")


if __name__ == "__main__":
    main()
