"""Seed 002 Table 6 and Fig. 24: the DREHSV driving the double-system cylinder in a rod-position
loop, a 60 mm 1 Hz sine reference, spool unworn, system 1 worn 22 um, both systems worn 22 um
(one vmapped batch)."""

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments.common import output_dir, write_note  # noqa: E402
from jaxsv import apply_fault, io, load_params, simulate  # noqa: E402
from jaxsv.components import RodController, RodPosition, TandemCylinderLoad  # noqa: E402
from jaxsv.signals import Sine  # noqa: E402
from jaxsv.systems import ClosedLoop  # noqa: E402
from jaxsv.valves.drehsv import DrehsvServoValve  # noqa: E402

TABLE6 = (("unworn", 58.807, 0.296), ("system 1 worn", 58.431, 0.300), ("all worn", 58.156, 0.303))


def main():
    out = output_dir(__doc__)
    p = load_params("drehsv")
    system = ClosedLoop(DrehsvServoValve(), TandemCylinderLoad(), RodPosition(), RodController())
    w1 = apply_fault(p, "edge_wear_1", 22e-6)
    cases = [p, w1, apply_fault(w1, "edge_wear_2", 22e-6)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *cases)
    ts = jnp.linspace(0.0, 0.5, 1001)
    r = jax.vmap(lambda q: simulate(system, q, {"reference": Sine(0.06, 1.0)}, ts, throw=False))(batch)
    assert bool(jnp.all(r.ok)), "a cylinder run failed"
    x = np.asarray(r["x_p"]) * 1e3
    k = np.argmax(x, axis=1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ts, 60 * np.sin(2 * np.pi * np.asarray(ts)), "k--", lw=0.8, label="reference")
    cols = {"time_s": np.asarray(ts)}
    for j, (lab, _, _) in enumerate(TABLE6):
        ax.plot(ts, x[j], label=lab)
        cols[f"x_p_mm_{lab.replace(' ', '_')}"] = x[j]
    ax.set_xlabel("time [s]"), ax.set_ylabel("rod position [mm]"), ax.grid(True), ax.legend()
    ax.set_title("DREHSV on the double-system cylinder (seed 002 Fig. 24, Table 6)")
    fig.tight_layout()
    fig.savefig(out / "seed002_cylinder.png", dpi=110)
    io.write_csv(out / "seed002_cylinder.csv", cols, overwrite=True)
    rows = "\n".join(f"| {lab} | {xp} | {x[j, k[j]]:.3f} ({100 * (x[j, k[j]] - xp) / xp:+.1f} %) | {tp} | "
                     f"{float(ts[k[j]]):.3f} ({100 * (float(ts[k[j]]) - tp) / tp:+.1f} %) |"
                     for j, (lab, xp, tp) in enumerate(TABLE6))
    write_note(out / "seed002_cylinder.md", "Seed 002 Table 6: worn systems in the double-system cylinder", f"""
The valve with its electronics (`DrehsvServoValve`) on the double-system cylinder of sec. 4.4
(piston 62.8 mm, rod 38.7 mm, clearance 0.03 mm; `jaxsv.components.TandemCylinderLoad`) in a
proportional rod-position loop (`RodPosition`, `RodController`), reference a 60 mm 1 Hz sine
from rest; worn = `edge_wear_s` of 22 um. The paper gives neither the moving mass nor the loop:
mass 20 kg and chamber volumes are estimates, and the loop gain 0.6 mA/mm was set so that the
unworn peak time matches (see `jaxsv/params/data/drehsv.toml`). Produced by
`python -m experiments.seed002_cylinder`.

| spool | paper peak [mm] | ours [mm] | paper time [s] | ours [s] |
|---|---|---|---|---|
{rows}

**Against the paper.** Every peak and time is within 10 % of the paper's (the unworn case is the
calibration), but our trend with wear is the opposite of the paper's: its peaks fall and come
later as one and then both systems wear (98.0 -> 97.4 -> 96.9 % accuracy), ours rise slightly
and come earlier. In our model worn edges raise the flow gain near the null (as the paper's own
Fig. 17 shows) and so speed the rod; the null leakage they add is small against the rod's flow.
What makes the paper's worn valve track worse is not stated (it may load the cylinder or use the
pressure loss of the leakage); we leave it there.
""")


if __name__ == "__main__":
    main()
