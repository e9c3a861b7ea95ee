"""Seed 000 Fig. 7: open-loop response with total loss of the feedback spring (5 mA voltage
step), against the healthy valve."""

import jax
import jax.numpy as jnp

from experiments.common import batch_columns, output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, apply_fault, io, load_params, plotting, simulate_batch
from jaxsv.signals import Step


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    batch = jax.vmap(lambda m: apply_fault(p, "feedback_spring_loss", m))(jnp.array([0.0, 1.0]))
    e_g = 0.5 * float(p.torque_motor.Rc) * 5e-3
    ts = jnp.linspace(0.0, 0.02, 2001)
    r = simulate_batch(OpenLoop(TwoStageValve(drive="voltage")), batch, Step(e_g, start=1e-3), ts)
    assert bool(jnp.all(r.ok))
    io.write_csv(out / "seed000_fig07.csv", batch_columns(r, ["x_v", "theta", "P1", "P2"], ["healthy", "broken"]), overwrite=True)
    xmax = float(p.spool.xv_max)
    plotting.plot_time_histories(r, ["current", "theta", "x_v"], out / "seed000_fig07.png", overwrite=True,
                                 labels=["healthy", "feedback spring broken"], title="Open loop, 5 mA step",
                                 limits={"x_v": (xmax,)})
    hit = float(ts[jnp.argmax(r["x_v"][1] >= 0.98 * xmax)])
    theta_end = float(r["theta"][1, -1])
    write_note(out / "seed000_fig07.md", "Seed 000 Fig. 7: broken feedback spring, open loop", f"""
Feedback spring broken (fault `feedback_spring_loss` = 1, K_f = 0) under the 5 mA voltage
step, beside the healthy valve. Produced by `python -m experiments.seed000_fig07_broken_spring_open_loop`.

| quantity | healthy | spring broken |
|---|---|---|
| final spool position [mm] | {float(r['x_v'][0, -1]) * 1e3:.4f} | {float(r['x_v'][1, -1]) * 1e3:.4f} (stop {xmax * 1e3:.3f}) |
| final armature angle [mrad] | {float(r['theta'][0, -1]) * 1e3:.4f} | {theta_end * 1e3:.4f} |

With the spring broken the spool runs to its stop ({(hit - 1e-3) * 1e3:.2f} ms after the step):
a hard-over, as seed 000 sec. 5.1.2 describes ("the spool goes directly to one of its
hard-stops with no chance of position control"). Nothing pulls the flapper back, so it stays
deflected, balanced only by the flexure tube and the nozzle jets; the only coupling left between
flapper and spool is the spool's motion through the pilot flows, and when the spool stops on
its stop the pilot pressures jump (the "abrupt variation in fluid flow" the paper notes).
""")


if __name__ == "__main__":
    main()
