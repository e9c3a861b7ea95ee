"""Seed 001: dynamic sensitivity analysis of the Moog-class valve with cantilever feedback
spring (the seed 001 bench valve): normalised sensitivities of the fifth-order x_v/i transfer
function's coefficients (eq. 17), the bandwidths, the static gains and the Bode magnitude to
every physical parameter, in one forward-mode autodiff pass; the ranking, a heat map, and the
family of Bode curves over the feedback-spring constant K_f."""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, io, load_params, plotting
from jaxsv.analysis import bode_family, linearize, normalized_sensitivities, operating_point, transfer_function, valve_figures


def main():
    out = output_dir(__doc__)
    p = load_params("seed001_bench")
    valve = OpenLoop(TwoStageValve(drive="current"))
    tf = transfer_function(linearize(valve, p, operating_point(valve, p, 0.0), inputs=["current"], outputs=["x_v"]))
    sens = normalized_sensitivities(valve_figures(p), p)
    figs = list(sens.figures)
    cols = {"parameter_index": np.arange(len(sens.parameters), dtype=float)}
    for i, f in enumerate(figs):
        cols[f"S_{f.replace('|H|@', 'mag_').replace('Hz', '_Hz')}"] = sens.matrix[i]
    io.write_csv(out / "seed001_sensitivity.csv", cols, overwrite=True)
    (out / "seed001_sensitivity_parameters.txt").write_text("\n".join(sens.parameters) + "\n")
    plotting.plot_sensitivity_heatmap(sens, out / "seed001_sensitivity.png", top=22, overwrite=True,
                                      title="seed 001 bench valve: d ln y / d ln theta")
    kf0 = float(p.feedback_spring.Kf)
    kf = kf0 * np.array([0.5, 0.75, 1.0, 1.5, 2.0])
    f = jnp.logspace(0.0, np.log10(3000.0), 200)
    fam = bode_family(valve, p, "feedback_spring.Kf", kf, input="current", output="x_v", freq_Hz=f)
    plotting.plot_bode([(np.asarray(f), np.asarray(fam.magnitude_dB[k]), np.asarray(fam.phase_deg[k]), f"K_f = {kf[k]:.0f} N/m")
                        for k in range(kf.size)], out / "seed001_bode_family_Kf.png", overwrite=True,
                       title="seed 001 bench valve, x_v/i for five feedback-spring constants")
    c = {k: float(v) for k, v in tf.coefficients().items()}
    top_rows = "\n".join(f"| {i + 1} | `{name}` | {score:+.3f} |" for i, (name, score) in enumerate(sens.ranked(top=12)))
    bw_rows = "\n".join(f"| `{name}` | {score:+.3f} |" for name, score in sens.ranked("bandwidth_90deg_Hz", top=8))
    fam_rows = "\n".join(f"| {kf[k]:.0f} | {float(fam.metrics.bandwidth_3dB_Hz[k]):.1f} | {float(fam.metrics.bandwidth_90deg_Hz[k]):.1f} | "
                         f"{float(fam.metrics.gain0[k]):.4f} |" for k in range(kf.size))
    table = sens.table(top=12, figures=["a1", "a3", "a5", "b0", "b1", "bandwidth_3dB_Hz", "static_gain", "flow_gain", "pressure_gain"])
    write_note(out / "seed001_sensitivity.md", "Seed 001: sensitivity of the valve model to its parameters", f"""
The seed 001 bench valve (`seed001_bench`: Moog-class two-stage valve, cantilever feedback
spring, flow forces on, 18.6 MPa, ISO VG 32 at 32 C), current-driven, open ports, linearised at
the null. Produced by `python -m experiments.seed001_sensitivity`; also written: the heat map
`seed001_sensitivity.png`, the matrix `seed001_sensitivity.csv` (rows in the order of
`seed001_sensitivity_parameters.txt`) and the Bode family `seed001_bode_family_Kf.png`.

**Structure (seed 001 eq. 17).** After the common-mode pilot-pressure pole cancels, x_v/i is
fifth order with numerator -b0 s + b1 (relative degree {tf.relative_degree}):
a1 = {c['a1']:.4g}, a2 = {c['a2']:.4g}, a3 = {c['a3']:.4g}, a4 = {c['a4']:.4g}, a5 = {c['a5']:.4g},
b0 = {c['b0']:.4g}, b1 = {c['b1']:.4g} (s in rad/s, x_v/i in m/A). With the spring acting directly
on the spool instead, b0 vanishes and the relative degree becomes 5, as seed 001 states
(tested in tests/test_analysis.py).

**Ranking** by the largest |d ln y / d ln theta| over all {len(figs)} figures
({len(sens.parameters)} parameters with non-zero values; {len(sens.skipped)} zero-valued ones
such as friction and laps have no logarithmic sensitivity):

| rank | parameter | largest S |
|---|---|---|
{top_rows}

For the -90 deg bandwidth alone:

| parameter | S |
|---|---|
{bw_rows}

The table (S for selected figures):

```
{table}
```

**The feedback-spring constant** (seed 001's example of "the effect on the servovalve dynamics
of a given parameter"): the Bode family over K_f, one vmapped batch:

| K_f [N/m] | -3 dB bandwidth [Hz] | -90 deg bandwidth [Hz] | static gain [m/A] |
|---|---|---|---|
{fam_rows}

A stiffer spring lowers the static gain (x_v/i ~ K_t / ((r + b) K_f)) and raises the bandwidth
(the flapper-spool loop gain grows with K_f): the trade the valve designer makes.
""")


if __name__ == "__main__":
    main()
