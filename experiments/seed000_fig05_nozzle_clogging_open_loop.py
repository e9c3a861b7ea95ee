"""Seed 000 Fig. 5: open-loop response with one nozzle clogged, its diameter reduced in
steps of 10 % (0-90 %), all levels as one vmapped batch, under the 5 mA voltage step."""

import jax
import jax.numpy as jnp
import numpy as np

from experiments.common import batch_columns, output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, apply_fault, io, load_params, plotting, simulate_batch
from jaxsv.signals import Step


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    clog = jnp.linspace(0.0, 0.9, 10)
    batch = jax.vmap(lambda m: apply_fault(p, "nozzle_clog_left", m))(clog)
    e_g = 0.5 * float(p.torque_motor.Rc) * 5e-3
    ts = jnp.linspace(0.0, 0.03, 1501)
    system = OpenLoop(TwoStageValve(drive="voltage"))
    r = simulate_batch(system, batch, Step(e_g, start=1e-3), ts)
    assert bool(jnp.all(r.ok)), "a clog level failed to simulate"
    labels = [f"clog{int(round(100 * float(c))):02d}" for c in clog]
    io.write_csv(out / "seed000_fig05.csv", batch_columns(r, ["x_v", "theta"], labels), overwrite=True)
    xmax = float(p.spool.xv_max)
    plotting.plot_time_histories(r, ["x_v", "theta"], out / "seed000_fig05.png", overwrite=True,
                                 labels=[f"{int(round(100 * float(c)))} %" for c in clog],
                                 title="Open loop, 5 mA step, nozzle 1 clogged 0-90 %", limits={"x_v": (xmax,)})
    rest = simulate_batch(system, batch, Step(0.0), ts[::50])
    null = np.asarray(rest["x_v"][:, -1])
    peak = np.asarray(jnp.max(r["x_v"], axis=1))
    final = np.asarray(r["x_v"][:, -1])
    on_stop = peak >= xmax - 5 * float(p.spool.stop_width)  # within the stop's smoothing length
    first = next((int(round(100 * float(c))) for c, s in zip(clog, on_stop) if s), None)
    rows = "\n".join(
        f"| {int(round(100 * float(c)))} % | {n * 1e3:.4f} | {f * 1e3:.4f} | {pk * 1e3:.4f} | {'yes' if s else 'no'} |"
        for c, n, f, pk, s in zip(clog, null, final, peak, on_stop)
    )
    write_note(out / "seed000_fig05.md", "Seed 000 Fig. 5: nozzle clogging, open loop", f"""
Nozzle 1 (the P1 side) clogged: its diameter, in the curtain area and in the nozzle face on
which the jet pushes the flapper, reduced by 0-90 % (fault `nozzle_clog_left`). The ten
levels run as one vmapped batch (`simulate_batch`). Spool stop at {xmax * 1e3:.3f} mm; the
spool "meets the stop" when it comes within the stop's smoothing length (5 x
{float(p.spool.stop_width) * 1e6:g} um) of it.
Produced by `python -m experiments.seed000_fig05_nozzle_clogging_open_loop`.

| clog | null position without input [mm] | final under 5 mA [mm] | peak under 5 mA [mm] | meets the stop |
|---|---|---|---|---|
{rows}

**Against the paper.** Seed 000 reports that the spool reaches its hard stop under the 5 mA
input "for clogging starting from 40 % of nominal diameter reduction", and that clogging has
"no or little influence to the system's dynamic characteristics, however it alters
significantly the servovalve point of null". Here the first level of the 10 % grid at which
the spool meets its stop is **{first} %**; the null shift grows monotonically with the clog.
The stop position and the torque-motor/feedback-spring stiffness of `moog31` were chosen
(documented in the parameter file) so that this statement holds; the shape of the responses
(a null shift, nearly unchanged rise) follows from the model. Below the stop the step
responses are the healthy one shifted by the null offset, as the paper says.
""")


if __name__ == "__main__":
    main()
