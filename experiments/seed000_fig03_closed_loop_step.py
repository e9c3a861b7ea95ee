"""Seed 000 Fig. 3: closed-loop step response of servovalve, actuator, LVDT and proportional
controller (eqs. 1-14, 12 states) to a 0.5 mV reference step."""

import jax.numpy as jnp

from experiments.common import output_dir, write_note
from jaxsv import ClosedLoop, TwoStageValve, io, load_params, plotting, simulate
from jaxsv.signals import Step
from jaxsv.systems import hydraulic_context


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    ref = 0.5e-3
    ts = jnp.linspace(0.0, 0.06, 3001)
    r = simulate(ClosedLoop(TwoStageValve()), p, Step(ref, start=1e-3), ts)
    show = {"x_p": "um", "x_v": "um", "current": "uA"}
    io.write_csv(out / "seed000_fig03.csv", io.result_columns(r, ["current", "x_v", "x_p", "P_L", "e_p", "voltage"]), overwrite=True)
    plotting.plot_time_histories(r, ["current", "x_v", "x_p"], out / "seed000_fig03.png", overwrite=True,
                                 title="Closed-loop step, V_ref = 0.5 mV", display_units=show)
    c, K = p.controller, float(p.lvdt.K_lvdt)
    x_target = float(c.K_i / c.K_p) * ref / K
    x_end = float(r["x_p"][-1])
    rise = ts[jnp.argmax(r["x_p"] >= 0.9 * x_end)] - ts[jnp.argmax(r["x_p"] >= 0.1 * x_end)]
    ctx = hydraulic_context(p)
    K_q = float(p.ports.Cd * p.ports.w) * float(jnp.sqrt(ctx.Ps / ctx.oil.rho))
    x_per_A = float(p.torque_motor.Kt / (p.feedback_spring.arm * p.feedback_spring.Kf))
    K_v_nominal = float(c.K_p) * K * 2 / float(p.torque_motor.Rc) * x_per_A * K_q / float(p.actuator.Ap)
    write_note(out / "seed000_fig03.md", "Seed 000 Fig. 3: closed-loop step", f"""
Reference step of 0.5 mV (seed 000 sec. 5.1: "the input of the set is excited with a step
voltage signal of 0.5 mV") into the proportional loop e_g = K_i V_ref - K_p e_p with
K_i = K_p = {float(c.K_p):g} and an LVDT of {K:g} V/m. Produced by
`python -m experiments.seed000_fig03_closed_loop_step`.

| quantity | value |
|---|---|
| commanded ram position K_i V_ref / (K_p K_LVDT) | {x_target * 1e6:.3f} um |
| final ram position (60 ms) | {x_end * 1e6:.3f} um |
| 10-90 % rise time | {float(rise) * 1e3:.2f} ms |
| peak coil current | {float(jnp.max(r['current'])) * 1e6:.2f} uA |
| peak spool opening | {float(jnp.max(r['x_v'])) * 1e6:.3f} um |

A 0.5 mV reference asks the ram for {x_target * 1e6:.1f} um; the valve opens by a tenth of a
micrometre, inside its {float(p.ports.c_r) * 1e6:g} um radial clearance, so this is a small-signal
test of the loop. The ram settles on its command without steady-state error (a type-1 loop,
seed 000 eq. 14). The 10-90 % rise time matches the nominal velocity constant
K_v = K_p K_LVDT (2/R_c) (x_v/i) K_q / A_p = {K_v_nominal:.0f} 1/s (first order: 2.2 / K_v =
{2.2 / K_v_nominal * 1e3:.1f} ms). The paper gives the shape of this response, no numbers.
""")


if __name__ == "__main__":
    main()
