"""Seed 000 Fig. 2: open-loop step response of the servovalve.

A voltage step whose steady current is 5 mA (e_g = R_c/2 x 5 mA, seed 000 eq. 1) drives the
Moog-31-class valve on open ports; spool position, flapper angle and coil current.
"""

import jax.numpy as jnp

from experiments.common import output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, io, load_params, plotting, simulate
from jaxsv.signals import Step


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    e_g = 0.5 * float(p.torque_motor.Rc) * 5e-3
    ts = jnp.linspace(0.0, 0.02, 2001)
    r = simulate(OpenLoop(TwoStageValve(drive="voltage")), p, Step(e_g, start=1e-3), ts)
    io.write_csv(out / "seed000_fig02.csv", io.result_columns(r, ["current", "theta", "x_f", "x_v", "P1", "P2", "Q_L"]), overwrite=True)
    plotting.plot_time_histories(r, ["current", "theta", "x_v"], out / "seed000_fig02.png", overwrite=True,
                                 title=f"Open-loop step, {e_g:g} V (5 mA steady)", limits={"x_v": (float(p.spool.xv_max),)})
    x_ss = float(r["x_v"][-1])
    i_ss = float(r["current"][-1])
    t63 = float(ts[jnp.argmax(r["x_v"] >= (1 - jnp.exp(-1)) * x_ss)] - 1e-3)
    overshoot = (float(jnp.max(r["x_v"])) / x_ss - 1) * 100
    write_note(out / "seed000_fig02.md", "Seed 000 Fig. 2: open-loop step", f"""
Voltage step {e_g:g} V at 1 ms into the Moog-31-class valve (`moog31`), open ports, seed 000 eq. 5
without flow forces. Produced by `python -m experiments.seed000_fig02_open_loop_step`.

| quantity | value |
|---|---|
| steady current | {i_ss * 1e3:.3f} mA |
| steady spool position | {x_ss * 1e3:.4f} mm ({x_ss / i_ss * 1e-3 * 1e3:.4f} mm/mA) |
| time to 63 % of the final spool position | {t63 * 1e3:.2f} ms |
| spool overshoot | {overshoot:.1f} % |
| flapper angle, peak / steady | {float(jnp.max(r['theta'])) * 1e3:.3f} / {float(r['theta'][-1]) * 1e3:.4f} mrad |

Seed 000 says only that Fig. 2 is the open-loop response to a voltage step whose steady
current is 5 mA (its figures are not in the text available to us, and it gives no numbers).
The model settles at the 5 mA opening that the torque and feedback-spring balance predicts
(K_t / ((r + b) K_f) = 0.030 mm/mA); the flapper swings out, then returns close to the null as
the feedback spring takes over the motor torque. The current overshoots its 5 mA while the
armature moves (back-EMF of eq. 1 with a voltage drive), which gives the spool its overshoot.
""")


if __name__ == "__main__":
    main()
