"""Example bench data that jaxsv makes itself, so a newcomer can run the whole identification
loop (``jaxsv example-data``, then ``jaxsv fit``) without a test bench.

The "bench valve" is the built-in ``moog31`` set with a few parameters off their catalogue
values by a few per cent (:data:`BENCH_DEVIATIONS`: what a real valve of that type does after
assembly tolerances and running-in). The files are written the way bench software exports
them -- units in the headers, bench units (ms, mA, um, L/min, deg), measurement noise -- and
the bench valve's true parameter file is written beside them, so a fit can be checked.

* ``step.csv``: open-loop current step of 4 mA at 1 ms, ports open through a flow meter,
  sampled at 10 kHz for 20 ms; spool position (LVDT, noise 0.3 um) and load flow (noise
  0.05 L/min). The recorded current is the command the model is driven with.
* ``sweeps.csv``: stepped-sine frequency responses spool position / current at 1, 2 and 4 mA,
  20 frequencies 5-500 Hz, a ``sweep`` column separating them, gain in um/mA (noise 1 %) and
  phase in deg (noise 0.5 deg): seed 001's swept-sine test on the open-loop valve.
* ``flow.csv``: the no-load flow curve (ARP 490), current -8 ... 8 mA in 33 points, flow in
  L/min (noise 0.05 L/min).
* ``step_in_service.csv``: the same step test of the same valve later in service, with a
  fault (:data:`SERVICE_FAULT`) and at another oil temperature (:data:`SERVICE_TEMPERATURE_K`):
  what ``jaxsv diagnose`` is for.
* ``truth.toml``: the bench valve's parameters (what the fits should find).
"""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np

from jaxsv import OpenLoop, TwoStageValve, apply_fault, load_params, simulate, units
from jaxsv import parameters as P
from jaxsv.analysis import operating_point
from jaxsv.io import check_writable
from jaxsv.params import save_params
from jaxsv.signals import Sampled

from .readers import write_bench_csv

__all__ = ["BENCH_DEVIATIONS", "bench_valve", "write_example_data", "EXAMPLE_FILES"]

BENCH_DEVIATIONS = {
    "feedback_spring.Kf": 0.92,  # spring ball ground 4 % thin: -8 % stiffness
    "torque_motor.M0": 1.06,  # magnets charged 6 % high
    "armature.Ka": 1.05,  # flexure tube 1.6 % thick
    "pilot.xf0": 0.95,  # flapper-nozzle gap set 1.5 um small
    "ports.w": 1.04,  # ports ground wide
}
"""Bench valve = ``moog31`` with these parameters multiplied by these factors."""

EXAMPLE_FILES = ("step.csv", "sweeps.csv", "flow.csv", "step_in_service.csv", "truth.toml")

SERVICE_FAULT = ("nozzle_clog_left", 0.2)
"""The fault of ``step_in_service.csv``: nozzle 1 with 20 % of its diameter clogged."""
SERVICE_TEMPERATURE_K = 273.15 + 55.0

STEP_NOISE = {"x_v": 0.3e-6, "Q_L": units.to_si(0.05, "L/min")}
SWEEP_NOISE_MAG, SWEEP_NOISE_PHASE_DEG = 0.01, 0.5
FLOW_NOISE = units.to_si(0.05, "L/min")


def bench_valve():
    """The example's true parameter set (``moog31`` with :data:`BENCH_DEVIATIONS`)."""
    p = load_params("moog31")
    for name, factor in BENCH_DEVIATIONS.items():
        p = P.replace(p, name, P.get(p, name) * factor)
    return p


def _step(p, rng):
    t = np.arange(201) * 1e-4  # 10 kHz, 20 ms
    i = np.where(t >= 1e-3 - 1e-12, 4e-3, 0.0)
    valve = OpenLoop(TwoStageValve(drive="current"))
    x0 = operating_point(valve, p, {"current": 0.0}).x  # a bench run starts from steady state
    r = simulate(valve, p, {"current": Sampled(t, i)}, jnp.asarray(t), x0=x0)
    xv = np.asarray(r["x_v"]) + STEP_NOISE["x_v"] * rng.standard_normal(t.size)
    q = np.asarray(r["Q_L"]) + STEP_NOISE["Q_L"] * rng.standard_normal(t.size)
    return {"time (ms)": t * 1e3, "current (mA)": i * 1e3, "spool position (um)": xv * 1e6,
            "load flow (L/min)": units.from_si(q, "L/min")}


def _sweeps(p, rng):
    from jaxsv.analysis import stepped_sine

    f = np.logspace(np.log10(5.0), np.log10(500.0), 20)
    amps = np.array([1e-3, 2e-3, 4e-3])
    r = stepped_sine(OpenLoop(TwoStageValve(drive="current")), p, jnp.asarray(f), jnp.asarray(amps), input="current", output="x_v")
    H = np.asarray(r.gain).reshape(amps.size, f.size)
    H = H * np.exp(SWEEP_NOISE_MAG * rng.standard_normal(H.shape) + 1j * np.deg2rad(SWEEP_NOISE_PHASE_DEG) * rng.standard_normal(H.shape))
    n = f.size
    return {"sweep": np.repeat(np.arange(1, amps.size + 1), n), "frequency (Hz)": np.tile(f, amps.size),
            "amplitude (mA)": np.repeat(amps * 1e3, n), "gain (um/mA)": np.abs(H).ravel() * 1e3,
            "phase (deg)": np.rad2deg(np.unwrap(np.angle(H), axis=1)).ravel()}


def _flow(p, rng):
    from jaxsv.analysis import flow_curve

    i = np.linspace(-8e-3, 8e-3, 33)
    c = flow_curve(OpenLoop(TwoStageValve(drive="current")), p, jnp.asarray(i))
    q = np.asarray(c["Q_L"]) + FLOW_NOISE * rng.standard_normal(i.size)
    return {"current (mA)": i * 1e3, "flow (L/min)": units.from_si(q, "L/min")}


def write_example_data(folder, *, seed: int = 0, overwrite: bool = False) -> list[Path]:
    """Write :data:`EXAMPLE_FILES` into ``folder`` (created); refuses to replace existing files
    unless ``overwrite``. Returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [check_writable(folder / name, overwrite) for name in EXAMPLE_FILES]  # all checked before any is written
    p = bench_valve()
    rng = np.random.default_rng(seed)
    truth = ", ".join(f"{n} x{f:g}" for n, f in BENCH_DEVIATIONS.items())
    head = f"jaxsv example bench data (synthetic): moog31 valve with {truth}; noise seed {seed}"
    write_bench_csv(paths[0], _step(p, rng), comment=head + "\nopen-loop current step, ports open through a flow meter",
                    overwrite=overwrite)
    write_bench_csv(paths[1], _sweeps(p, rng), comment=head + "\nstepped-sine spool position / current at 1, 2, 4 mA",
                    overwrite=overwrite)
    write_bench_csv(paths[2], _flow(p, rng), comment=head + "\nno-load flow curve", overwrite=overwrite)
    later = apply_fault(P.replace(p, "supply.temperature", SERVICE_TEMPERATURE_K), *SERVICE_FAULT)
    write_bench_csv(paths[3], _step(later, rng), comment=head + "\nthe same step test later in service, oil at 55 C",
                    overwrite=overwrite)
    save_params(p, paths[4], description=f"the example's bench valve: {truth}", overwrite=overwrite)
    return paths
