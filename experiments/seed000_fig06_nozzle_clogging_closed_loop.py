"""Seed 000 Fig. 6: closed-loop response with one nozzle clogged 0-90 % in steps of 10 %
(one vmapped batch), 0.5 mV reference step."""

import jax
import jax.numpy as jnp
import numpy as np

from experiments.common import batch_columns, output_dir, write_note
from jaxsv import ClosedLoop, TwoStageValve, apply_fault, io, load_params, plotting, simulate_batch
from jaxsv.signals import Step


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    clog = jnp.linspace(0.0, 0.9, 10)
    batch = jax.vmap(lambda m: apply_fault(p, "nozzle_clog_left", m))(clog)
    ts = jnp.linspace(0.0, 0.1, 1001)
    r = simulate_batch(ClosedLoop(TwoStageValve()), batch, Step(0.5e-3, start=1e-3), ts)
    assert bool(jnp.all(r.ok)), "a clog level failed to simulate"
    labels = [f"clog{int(round(100 * float(c))):02d}" for c in clog]
    io.write_csv(out / "seed000_fig06.csv", batch_columns(r, ["x_p", "x_v", "current"], labels), overwrite=True)
    xmax = float(p.spool.xv_max)
    plotting.plot_time_histories(r, ["current", "x_v", "x_p"], out / "seed000_fig06.png", overwrite=True,
                                 labels=[f"{int(round(100 * float(c)))} %" for c in clog],
                                 title="Closed loop, 0.5 mV step, nozzle 1 clogged 0-90 %", limits={"x_v": (xmax,)})
    x_end = np.asarray(r["x_p"][:, -1])
    i_end = np.asarray(r["current"][:, -1])
    peak = np.asarray(jnp.max(r["x_v"], axis=1))
    rows = "\n".join(
        f"| {int(round(100 * float(c)))} % | {x * 1e3:.3f} | {i * 1e3:.3f} | {pk * 1e3:.4f} | {'yes' if pk >= xmax - 5 * float(p.spool.stop_width) else 'no'} |"
        for c, x, i, pk in zip(clog, x_end, i_end, peak)
    )
    write_note(out / "seed000_fig06.md", "Seed 000 Fig. 6: nozzle clogging, closed loop", f"""
The servo loop of seed 000 (proportional controller, eq. 14) with nozzle 1 clogged 0-90 %,
0.5 mV reference step at 1 ms, one vmapped batch. Produced by
`python -m experiments.seed000_fig06_nozzle_clogging_closed_loop`.

| clog | ram position at 100 ms [mm] | coil current at 100 ms [mA] | peak spool opening [mm] | spool met its stop |
|---|---|---|---|---|
{rows}

**Against the paper.** Seed 000: "given the characteristic of the controller used for loop
closure, the steady state error of the actuator position is not compensated, which leads to a
variation in the point of null of the system due to the fault ... the changes in the system
dynamic are hardly visible if not considered the cases when the spool position is hard
limited". The same here: the proportional loop holds the ram where the coil current
cancels the clog's null shift, so the ram's rest position moves with the clog (by far more
than the 2.5 um the 0.5 mV reference asks for), and the larger clogs first drive the spool to
its stop while the ram travels to its new null.
""")


if __name__ == "__main__":
    main()
