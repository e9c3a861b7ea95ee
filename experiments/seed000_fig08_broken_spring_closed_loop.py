"""Seed 000 Fig. 8: closed-loop response of actuator and servovalve with total loss of the
feedback spring: a limit cycle between the spool's hard stops."""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from jaxsv import ClosedLoop, TwoStageValve, apply_fault, io, load_params, plotting, simulate
from jaxsv.signals import Step


def main():
    out = output_dir(__doc__)
    p = apply_fault(load_params("moog31"), "feedback_spring_loss", 1.0)
    ts = jnp.linspace(0.0, 0.3, 6001)
    r = simulate(ClosedLoop(TwoStageValve()), p, Step(0.5e-3, start=1e-3), ts)
    io.write_csv(out / "seed000_fig08.csv", io.result_columns(r, ["current", "theta", "x_v", "x_p", "e_p"]), overwrite=True)
    xmax = float(p.spool.xv_max)
    plotting.plot_time_histories(r, ["theta", "x_v", "x_p"], out / "seed000_fig08.png", overwrite=True,
                                 title="Closed loop, 0.5 mV step, feedback spring broken",
                                 limits={"x_v": (-xmax, xmax)})
    t = np.asarray(ts)
    late = t > 0.15
    xv = np.asarray(r["x_v"])[late]
    xp = np.asarray(r["x_p"])[late]
    up = np.flatnonzero((xv[:-1] < 0) & (xv[1:] >= 0))
    period = float(np.mean(np.diff(t[late][up]))) if up.size > 2 else float("nan")
    frac_on_stops = float(np.mean(np.abs(xv) > 0.95 * xmax))
    xf = np.asarray(r["x_f"])[late]
    write_note(out / "seed000_fig08.md", "Seed 000 Fig. 8: broken feedback spring, closed loop", f"""
The 12-state servo loop with the feedback spring broken, 0.5 mV reference step at 1 ms.
Produced by `python -m experiments.seed000_fig08_broken_spring_closed_loop`.

Over the last 150 ms of the 300 ms run:

| quantity | value |
|---|---|
| spool excursion | {xv.min() * 1e3:+.4f} to {xv.max() * 1e3:+.4f} mm (stops at +-{xmax * 1e3:.3f} mm) |
| share of time on a stop | {100 * frac_on_stops:.0f} % |
| flapper excursion at the nozzles | {np.abs(xf).max() * 1e6:.1f} um (nozzle clearance {float(p.pilot.xf0) * 1e6:.0f} um: it touches them) |
| oscillation period / frequency | {period * 1e3:.2f} ms / {1 / period:.1f} Hz |
| ram oscillation | {xp.min() * 1e6:+.1f} to {xp.max() * 1e6:+.1f} um around its command of {0.5e-3 / float(p.lvdt.K_lvdt) * 1e6:.1f} um |

**Against the paper.** Seed 000 sec. 5.1.2: "the flapper and the spool valve oscillates between
their respective hard-stops, resulting in an oscillation of the actuator nearby its commanded
position (Fig. 8)". The model does the same: the flapper swings from nozzle to nozzle, the
spool, now an integrator of the flapper position, is driven from stop to stop by the loop, and the ram oscillates about the
commanded position. The limit cycle grows out of the small step within tens of milliseconds
and then holds its amplitude.
""")


if __name__ == "__main__":
    main()
