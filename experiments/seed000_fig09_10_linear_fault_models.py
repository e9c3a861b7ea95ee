"""Seed 000 Figs. 9 and 10: linear fault models against the nonlinear model, open loop under
the 5 mA voltage step.

Fig. 9: feedback spring broken, a multiplicative fault: A + Delta A with
Delta A = d2F/(dx dtheta) Delta theta (eq. 17), Delta theta = the whole stiffness.
Fig. 10: one nozzle clogged 20 %, an additive fault: E_f f with E_f = dF/dtheta (eq. 21).
"""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, apply_fault, io, load_params, simulate
from jaxsv.analysis import linear_fault_model, operating_point, simulate_linear
from jaxsv.plotting import check_writable, plt
from jaxsv.signals import Step


def compare_plot(path, ts, pairs, title):
    check_writable(path, True)
    fig, axes = plt.subplots(len(pairs), 1, figsize=(7.5, 2.3 * len(pairs) + 0.6), sharex=True)
    for ax, (label, unit, lin, nl, lim) in zip(axes, pairs):
        ax.plot(ts * 1e3, nl, lw=1.4, label="nonlinear model")
        ax.plot(ts * 1e3, lin, lw=1.2, ls="--", label="linear fault model")
        if lim is not None:
            ax.axhline(lim, color="0.5", ls=":", lw=0.8)
        ax.set_ylabel(f"{label}\n[{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [ms]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    system = OpenLoop(TwoStageValve(drive="voltage"))
    e_g = 0.5 * float(p.torque_motor.Rc) * 5e-3
    ts = jnp.linspace(0.0, 0.02, 801)
    u = {"voltage": jnp.where(ts >= 1e-3, e_g, 0.0)}
    op = operating_point(system, p, 0.0)
    n = system.state_names
    xmax = float(p.spool.xv_max)
    notes = {}
    for fig_no, fault, magnitude, kind in [(9, "feedback_spring_loss", 1.0, "multiplicative"), (10, "nozzle_clog_left", 0.2, "additive")]:
        lfm = linear_fault_model(system, p, op, fault, inputs=["voltage"], outputs=["x_v", "theta"])
        if kind == "multiplicative":
            x_lin, _ = simulate_linear(lfm.multiplicative(magnitude), ts, u)
        else:
            x_lin, _ = simulate_linear(lfm.ss, ts, u, disturbance=lfm.E_f * magnitude)
        nl = simulate(system, apply_fault(p, fault, magnitude), Step(e_g, start=1e-3), ts)
        xv_lin, th_lin = np.asarray(x_lin[:, n.index("x_v")]), np.asarray(x_lin[:, n.index("theta")])
        xv_nl, th_nl = np.asarray(nl["x_v"]), np.asarray(nl["theta"])
        io.write_csv(out / f"seed000_fig{fig_no:02d}.csv", {"time_s": ts, "x_v_linear_mm": xv_lin * 1e3, "x_v_nonlinear_mm": xv_nl * 1e3,
                     "theta_linear_mrad": th_lin * 1e3, "theta_nonlinear_mrad": th_nl * 1e3}, overwrite=True)
        compare_plot(out / f"seed000_fig{fig_no:02d}.png", np.asarray(ts), [
            ("spool position", "mm", xv_lin * 1e3, xv_nl * 1e3, xmax * 1e3),
            ("armature angle", "mrad", th_lin * 1e3, th_nl * 1e3, None)],
            f"Fig. {fig_no}: {fault} = {magnitude:g}, {kind} linear model vs nonlinear, 5 mA step")
        below = xv_nl < 0.9 * xmax
        err_below = float(np.max(np.abs(xv_lin[below] - xv_nl[below]))) / max(float(np.max(np.abs(xv_nl[below]))), 1e-12)
        notes[fig_no] = (fault, magnitude, kind, xv_lin, xv_nl, err_below, float(jnp.max(jnp.abs(lfm.E_f / system.state_scales(p)))))
    f9, f10 = notes[9], notes[10]
    t_hit = float(ts[np.argmax(f9[4] >= 0.98 * xmax)])
    write_note(out / "seed000_fig09_10.md", "Seed 000 Figs. 9-10: linear fault models", f"""
Linear fault models of seed 000 sec. 5.2 from automatic differentiation of the nonlinear
right-hand side at the null operating point (`jaxsv.analysis.linear_fault_model`), simulated
exactly with the inputs held between samples (`simulate_linear`), against the nonlinear model,
under the 5 mA voltage step. Produced by `python -m experiments.seed000_fig09_10_linear_fault_models`.

**Fig. 9, feedback spring broken (multiplicative, A + Delta A with Delta theta = -K_f).** At the
null the spring carries no load, so its loss has no additive part (E_f = 0); it changes A. The
linear model's spool runs away without bound (an integrator), the nonlinear one stops on its
hard stop {(t_hit - 1e-3) * 1e3:.1f} ms after the step; until then the two agree to
{100 * f9[5]:.1f} % of the excursion. Seed 000: "The divergence in the responses is due to the
saturation behavior, not present in the linear model. The responses similarities, despite
that, are apparent." The same here.

**Fig. 10, nozzle 1 clogged 20 % (additive, E_f f).** The clog enters as a constant
disturbance E_f f: it shifts the null and leaves the dynamics alone. Over the whole run the
linear and nonlinear spool positions differ by at most {100 * f10[5]:.1f} % of the excursion
(final {f10[3][-1] * 1e3:.4f} mm linear, {f10[4][-1] * 1e3:.4f} mm nonlinear); the difference
is the curvature of the null shift in the clog fraction (a 20 % clog is not small). Seed 000
calls this fault clearly additive: "changes in the system null point and no visible effects
in the dynamics".
""")


if __name__ == "__main__":
    main()
