"""Seed 002 Figs. 9-11 and 13-18: static characteristics of the DREHSV (pressure, no-load flow
and internal leakage of hydraulic system 1 against the bench command), healthy, with the left
nozzle of system 1 clogged 10 and 20 % (sec. 4.2) and with the throttling edges of system 1
worn 12 and 22 um (sec. 4.3)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments.common import output_dir, write_note  # noqa: E402
from jaxsv import apply_fault, io, load_params  # noqa: E402
from jaxsv.valves.drehsv_static import static_figures  # noqa: E402

L_MIN, BAR, MA = 1e-3 / 60.0, 1e5, 1e-3
CASES = (("healthy", None, 0.0), ("clog 10 %", "nozzle_clog_left_1", 0.1), ("clog 20 %", "nozzle_clog_left_1", 0.2),
         ("wear 12 um", "edge_wear_1", 12e-6), ("wear 22 um", "edge_wear_1", 22e-6))
PAPER = {"pressure_gain": (1659.36, 1552.60), "flow_gain": (4.253, 4.715), "pilot_leakage": (0.592, 0.574),
         "power_leakage": (0.935, 0.969)}


def _verdict(ours, sim, test):
    lo, hi = min(sim, test), max(sim, test)
    if abs(ours - sim) <= 0.1 * sim:
        return f"{100 * (ours - sim) / sim:+.1f} % of the simulation"
    return "inside the simulation-test spread" if lo <= ours <= hi else f"OUT ({100 * (ours - sim) / sim:+.1f} %)"


def main():
    out = output_dir(__doc__)
    p = load_params("drehsv")
    figs = {}
    for label, fault, m in CASES:
        q = p if fault is None else apply_fault(p, fault, m)
        figs[label] = static_figures(q, leakage_curve=True)
        print(label, "done")
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    cols = {}
    for label, f in figs.items():
        tag = label.replace(" ", "").replace("%", "pct")
        for key, curve, name, scale, unit, a in (("pressure", f.pressure, "P_L_A1B1", BAR, "bar", ax[0]),
                                                  ("flow", f.flow, "Q_L_A1B1", L_MIN, "L/min", ax[1]),
                                                  ("leakage", f.leakage, "Q_supply_1", L_MIN, "L/min", ax[2])):
            i = np.asarray(curve.current) / MA
            y = np.asarray(curve[name]) / scale
            a.plot(i, y, label=label)
            cols[f"{key}_current_mA_{tag}"] = i
            cols[f"{key}_{name}_{unit.replace('/', '_')}_{tag}"] = y
    for a, t, yl in zip(ax, ("Pressure characteristic (blocked ports)", "No-load flow characteristic",
                             "Internal leakage (blocked ports)"), ("P_L [bar]", "Q_L [L/min]", "Q_return [L/min]")):
        a.set_title(t), a.set_xlabel("command [mA]"), a.set_ylabel(yl), a.grid(True), a.legend(fontsize=8)
    fig.suptitle("DREHSV static characteristics, hydraulic system 1 (seed 002 Figs. 9-11, 13-18)")
    fig.tight_layout()
    fig.savefig(out / "seed002_static.png", dpi=110)
    n = max(len(v) for v in cols.values())
    io.write_csv(out / "seed002_static.csv", {k: np.pad(v, (0, n - len(v)), constant_values=np.nan) for k, v in cols.items()},
                 overwrite=True)
    h = figs["healthy"]
    ours = {"pressure_gain": h.pressure_gain / (BAR / MA), "flow_gain": h.flow_gain / (L_MIN / MA),
            "pilot_leakage": h.pilot_leakage / L_MIN, "power_leakage": h.power_leakage / L_MIN}
    units_ = {"pressure_gain": "bar/mA", "flow_gain": "L/min/mA", "pilot_leakage": "L/min", "power_leakage": "L/min"}
    head = "\n".join(f"| {k.replace('_', ' ')} [{units_[k]}] | {PAPER[k][0]} | {PAPER[k][1]} | {ours[k]:.4g} | "
                     f"{_verdict(ours[k], *PAPER[k])} |" for k in PAPER)
    rows = "\n".join(
        f"| {label} | {f.null_bias / MA:+.4f} | {f.pressure_gain / (BAR / MA):.0f} | {f.flow_gain / (L_MIN / MA):.3f} | "
        f"{f.flow_gain_null / (L_MIN / MA):.3f} | {f.pilot_leakage / L_MIN:.3f} | {f.power_leakage / L_MIN:.3f} |"
        for label, f in figs.items())
    write_note(out / "seed002_static.md", "Seed 002: static characteristics of the DREHSV", f"""
Steady states of the valve in its spool-position loop (four-channel LVDT, proportional
controller), hydraulic system 1, supply 19.5 MPa, pilot 11.5 MPa, parameter set `drehsv`.
Produced by `python -m experiments.seed002_static` (`jaxsv.valves.drehsv_static.static_figures`).
Definitions: pressure gain = least-squares slope of the blocked-port load pressure where
|P_L| <= 40 % of the supply; flow gain = the normal flow gain, least-squares slope of the no-load
flow over +-rated (9.41 mA = the 0.8 mm travel); null flow gain = slope at the null; leakage =
supply-to-return flow of system 1 at the null with blocked ports (pilot bridges of system 1;
power stage of system 1). The paper states no definition; the curves of its Figs. 9-11 are from
a 1 Hz sine sweep, ours are steady states.

**Headline figures (healthy).**

| figure | paper simulation | paper test | ours | verdict |
|---|---|---|---|---|
{head}

**Faults (system 1).**

| case | null bias [mA] | pressure gain [bar/mA] | flow gain [L/min/mA] | null flow gain [L/min/mA] | pilot leakage [L/min] | power-stage null leakage [L/min] |
|---|---|---|---|---|---|---|
{rows}

**Against the paper's trends.** Sec. 4.2 (left nozzle clogged 10 and 20 %): "the pressure and
flow characteristic curves shift ... the higher the clogging degree, the higher the zero-bias
value, but the pressure and flow gain stay constant ... the leakage decreases". Here the null
bias grows with the clog (the proportional loop needs a spool error to hold the bridges'
imbalance: with an integral action there would be no shift), the gains stay within a few
per cent, and the pilot leakage falls (a smaller nozzle passes less). Sec. 4.3 (edges worn 12
and 22 um, read as the edges receding by that much, so the underlap grows from 8 to 20 and
30 um): "the pressure gain near the zero position decreases ... the flow gain close to the zero
position grows ... the zero leakage increases significantly, and the pilot stage leakage changes
very little" - all four hold in the table above.
""")


if __name__ == "__main__":
    main()
