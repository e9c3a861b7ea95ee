"""Seed 000 sec. 5 / seed 003's lesson (a built-in test misses a partial fault): what the
standard open-loop step test of the moog31 valve can see. For every fault of the registry:
the smallest magnitude the step test detects (power 0.9 against the diagnosis' BIC threshold,
with oil temperature and supply pressure as normal variation), over a temperature x supply
pressure grid as one vmapped computation; the faults that look alike; and which of three step
amplitudes best determines a feedback-spring stiffness loss."""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from identification import TimeDomain, fit_settings
from identification.detectability import design_test, detectability, detectability_map
from identification.plots import plot_detectability_map
from jaxsv import OpenLoop, TwoStageValve, load_params, simulate
from jaxsv.analysis import operating_point
from jaxsv.signals import Step

NOISE = {"x_v": 0.3e-6, "Q_L": 2e-7}  # spool LVDT 0.3 um, flow meter 0.012 L/min (1 sigma)
ENVELOPE = {"supply.temperature": (283.15, 353.15), "supply.pressure": (18e6, 22e6)}


def step_test(valve, p, amplitude):
    ts = jnp.linspace(0.0, 0.02, 201)
    sig = Step(amplitude, start=1e-3)
    r = simulate(valve, p, sig, ts, x0=operating_point(valve, p, {"current": 0.0}).x, settings=fit_settings())
    return [TimeDomain(valve, {"current": sig}, ts, {k: r[k] for k in NOISE}, dict(NOISE))]


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    valve = OpenLoop(TwoStageValve(drive="current"))
    test = step_test(valve, p, 4e-3)
    det = detectability(p, test, nuisance=ENVELOPE)
    axes = {"supply.temperature": np.linspace(283.15, 353.15, 8), "supply.pressure": np.linspace(18e6, 22e6, 5)}
    dmap = detectability_map(p, test, axes, nuisance=ENVELOPE)
    plot_detectability_map(dmap, out / "seed000_detectability.png", overwrite=True,
                           title="moog31, 4 mA step: smallest detectable fault magnitude over the envelope")
    design = design_test(p, "feedback_spring_loss", {f"step {a * 1e3:g} mA": step_test(valve, p, a) for a in (1e-3, 4e-3, 8e-3)},
                         nuisance=ENVELOPE)
    worst = dmap.worst()
    rows = "\n".join(f"| `{f}` | {det.std_error[k]:.3g} | {det.detectable_magnitude[k]:.3g} | {worst[k]:.3g} | {dmap.ranges[k]:g}{'' if det.units[k] == '1' else ' ' + det.units[k]} |"
                     for k, f in enumerate(det.faults))
    alike = "; ".join(f"`{a}` ~ `{b}`" for a, b, _ in det.look_alike()) or "none"
    write_note(out / "seed000_detectability.md", "What a step test can see (detectability and isolability)", f"""
Produced by `python -m experiments.seed000_detectability`. Test: moog31 valve, current drive,
open ports, 4 mA step at 1 ms from steady state, 20 ms of spool position (noise 0.3 um) and
load flow (noise 2e-7 m^3/s) at 201 samples; normal variation: oil 10-80 C, supply 18-22 MPa
(their 95 % envelope, projected out of each fault's signature). Map: `seed000_detectability.png`
(8 temperatures x 5 pressures, one vmapped Jacobian).

| fault | std error at 0 | detectable from (nominal) | worst over the grid | range |
|---|---|---|---|---|
{rows}

"Undetectable" (inf) means this test does not see the fault at any magnitude in its range:
e.g. the actuator's internal leakage on an open-loop valve, which has no actuator.

Faults that look alike to this test (isolability below 0.02): {alike}. A step test sees
a null shift, not its cause: seed 000 Table 1 files nozzle clogging, upstream orifice clogging
and a deformed feedback spring under the same effect, "null shift", and so does this test.

Test design for `feedback_spring_loss` (predicted 95 % half-interval of the magnitude):

```
{design.text()}
```
""")


if __name__ == "__main__":
    main()
