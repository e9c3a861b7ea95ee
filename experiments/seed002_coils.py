"""Seed 002 Tables 4 and 5, Figs. 19-21: the DREHSV with 4, 2 and 1 working coils: amplitude
and phase bandwidths by sine tests, the peak of the 0.8 mm 1 Hz sine, step delays; and the
coil-count x nozzle-clog x edge-wear grid as one vmapped batch."""

import itertools

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments.common import output_dir, write_note  # noqa: E402
from jaxsv import apply_fault, io, load_params  # noqa: E402
from jaxsv.analysis import linearize, operating_point, servo_metrics  # noqa: E402
from jaxsv.valves import drehsv_dynamics as D  # noqa: E402
from jaxsv.valves.drehsv_family import closed_loop  # noqa: E402

COILS = {4: [1.0, 1.0, 1.0, 1.0], 2: [1.0, 1.0, 0.0, 0.0], 1: [1.0, 0.0, 0.0, 0.0]}
TABLE4 = {4: (39.835, 31.386), 2: (17.983, 22.931), 1: (5.497, 14.871)}  # simulation
TEST4 = {4: (33.456, 26.866)}
TABLE5 = {4: (0.798, 0.271), 2: (0.797, 0.278), 1: (0.794, 0.286)}
DELAY = {4: 0.0245, 2: 0.0290, 1: 0.0362}


def _pct(ours, paper):
    return f"{100 * (ours - paper) / paper:+.1f} %"


def _linear_bandwidths(p):
    """Small-signal bandwidths at the null without Coulomb friction (whose smoothing makes a
    linear model see the stuck spool), normalised to the low-frequency gain."""
    from jaxsv import parameters as P

    loop = closed_loop()
    q = P.replace(P.replace(p, "spool.F_coulomb", 0.0), "spool.F_stiction", 0.0)
    op = operating_point(loop, q, {"current": 0.0})
    m = servo_metrics(linearize(loop, q, op, inputs=["current"], outputs=["x_v"]), freq_Hz=jnp.logspace(-0.5, 3, 400))
    return float(m.bandwidth_3dB_Hz), float(m.bandwidth_90deg_Hz)


def main():
    out = output_dir(__doc__)
    p = load_params("drehsv")
    batch = jax.vmap(lambda c: D.with_coils(p, c))(jnp.array(list(COILS.values())))
    freqs = jnp.geomspace(2.0, 80.0, 14)
    ratio, phase, ok = jax.vmap(D.sine_response, (0, None))(batch, freqs)
    assert bool(jnp.all(ok)), "a sine test failed"
    peak, t_peak, ok5 = jax.vmap(D.sine_peak)(batch)
    delay, final, ok6 = jax.vmap(D.step_delay)(batch)
    assert bool(jnp.all(ok5) & jnp.all(ok6)), "a sine-peak or step run failed"
    bw = {n: D.bandwidths(freqs, ratio[k], phase[k]) for k, n in enumerate(COILS)}
    lin = {n: _linear_bandwidths(D.with_coils(p, jnp.array(c))) for n, c in COILS.items()}

    fig, ax = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    cols = {"frequency_Hz": np.asarray(freqs)}
    for k, n in enumerate(COILS):
        db = 20 * np.log10(np.asarray(ratio[k]))
        ax[0].semilogx(freqs, db, "o-", label=f"{n} coil(s)")
        ax[1].semilogx(freqs, np.asarray(phase[k]), "o-", label=f"{n} coil(s)")
        cols[f"amplitude_dB_{n}coils"], cols[f"phase_deg_{n}coils"] = db, np.asarray(phase[k])
    ax[0].axhline(-3, color="k", lw=0.5), ax[1].axhline(-90, color="k", lw=0.5)
    ax[0].set_ylabel("x_v / x_ref [dB]"), ax[1].set_ylabel("phase [deg]"), ax[1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both"), a.legend()
    ax[0].set_title(f"DREHSV sine tests, {D.SINE_AMPLITUDE * 1e3:g} mm spool amplitude (seed 002 Fig. 19, Table 4)")
    fig.tight_layout()
    fig.savefig(out / "seed002_coils_bode.png", dpi=110)
    io.write_csv(out / "seed002_coils_bode.csv", cols, overwrite=True)

    # the coil-count x clog x wear grid, one vmapped batch of the Table 5 sine
    clogs, wears = (0.0, 0.1, 0.2), (0.0, 12e-6, 22e-6)
    grid = list(itertools.product(COILS, clogs, wears))

    def case(c, clog, wear):
        return apply_fault(apply_fault(D.with_coils(p, c), "nozzle_clog_left_1", clog), "edge_wear_1", wear)

    gb = jax.vmap(case)(jnp.array([COILS[n] for n, _, _ in grid]), jnp.array([g[1] for g in grid]),
                        jnp.array([g[2] for g in grid]))
    gpeak, gt, gok = jax.vmap(D.sine_peak)(gb)
    io.write_csv(out / "seed002_coils_grid.csv", {
        "coils": np.array([g[0] for g in grid], float), "clog_left_1": np.array([g[1] for g in grid]),
        "edge_wear_1_um": np.array([g[2] for g in grid]) * 1e6, "peak_mm": np.asarray(gpeak) * 1e3,
        "time_s": np.asarray(gt), "ok": np.asarray(gok, float)}, overwrite=True)

    t4 = "\n".join(
        f"| {n} | {TABLE4[n][0]} | {bw[n][0]:.2f} ({_pct(bw[n][0], TABLE4[n][0])}) | {TABLE4[n][1]} | "
        f"{bw[n][1]:.2f} ({_pct(bw[n][1], TABLE4[n][1])}) | {lin[n][0]:.1f} / {lin[n][1]:.1f} |" for n in COILS)
    t5 = "\n".join(
        f"| {n} | {TABLE5[n][0]} | {float(peak[k]) * 1e3:.3f} ({_pct(float(peak[k]) * 1e3, TABLE5[n][0])}) | "
        f"{TABLE5[n][1]} | {float(t_peak[k]):.4f} ({_pct(float(t_peak[k]), TABLE5[n][1])}) | "
        f"{DELAY[n]} | {float(delay[k]):.4f} |" for k, n in enumerate(COILS))
    checks = [(f"{n} coil(s) {kind}", ours, paper) for n in COILS
              for kind, ours, paper in (("-3 dB", bw[n][0], TABLE4[n][0]), ("-90 deg", bw[n][1], TABLE4[n][1]))]
    within = ", ".join(f"{k} ({_pct(o, pp)})" for k, o, pp in checks if abs(o - pp) <= 0.1 * pp) or "none"
    outside = ", ".join(f"{k} ({_pct(o, pp)})" for k, o, pp in checks if abs(o - pp) > 0.1 * pp) or "none"
    tg = "\n".join(f"| {n} | {100 * c:.0f} % | {w * 1e6:.0f} um | {float(a) * 1e3:.3f} | {float(t):.3f} | {bool(o)} |"
                   for (n, c, w), a, t, o in zip(grid, gpeak, gt, gok))
    write_note(out / "seed002_coils.md", "Seed 002 Tables 4-5: working coils", f"""
The DREHSV in its spool-position loop (parameter set `drehsv`) with 4, 2 and 1 working coils
(cut coils: `coil_cut_k` at 1; their torque motors give no torque, their bridges stay on the
spool). Produced by `python -m experiments.seed002_coils` (`jaxsv.valves.drehsv_dynamics`).

**Table 4, bandwidths.** Sine tests of {D.SINE_AMPLITUDE * 1e3:g} mm spool amplitude (25 % of the travel)
at 14 frequencies 2-80 Hz, all three coil counts in one vmapped batch; amplitude ratio
x_v / x_ref relative to the *command* (see `jaxsv.valves.drehsv_dynamics`: with fewer coils the
proportional loop's static error lowers the low-frequency gain too, which is how the paper's
one-coil amplitude bandwidth (5.5 Hz) falls far below its phase bandwidth (14.9 Hz)). The last
column is the small-signal model at the null without Coulomb friction, normalised to its own
DC gain, for contrast: it does not show the paper's trend. Paper test values (4 coils):
{TEST4[4][0]} / {TEST4[4][1]} Hz.

| coils | paper -3 dB [Hz] | ours -3 dB [Hz] | paper -90 deg [Hz] | ours -90 deg [Hz] | linear, no friction -3 dB / -90 deg [Hz] |
|---|---|---|---|---|---|
{t4}

**Table 5 and Fig. 21.** A 0.8 mm 1 Hz sine command from rest: the largest spool displacement of
the first cycle and when it occurs; and a 0.4 mm step: the time to half of it (our reading of
the paper's "delay time", which it does not define).

| coils | paper peak [mm] | ours [mm] | paper time [s] | ours [s] | paper step delay [s] | ours, to 50 % [s] |
|---|---|---|---|---|---|---|
{t5}

**Verdict.** Within 10 % of the paper's simulation: {within}; outside: {outside}. With fewer
coils our bandwidths fall less than the paper's (the loop gain falls as the number of working
coils, so the -90 deg point falls roughly as its square root): with one coil our loop keeps more
phase margin than the paper's. The Table 5 peak times are within 10 % for every coil count, and
the peaks for 4 and 2 coils; with one coil our peak is {_pct(float(peak[2]) * 1e3, 0.794)} low: the
proportional loop's static error grows fourfold when one bridge alone holds the flow force
(0.8 mm needs ~ 120 N). The paper's 99.25 % accuracy with one coil would need an integral
action, which would in turn remove the low-frequency gain loss that gives its one-coil
amplitude bandwidth of 5.5 Hz: the two tables are not both met by one loop structure here, and
we keep the one that meets Table 4 with 4 coils and the clogging shift of sec. 4.2. Our step delays follow the paper's trend (longer with fewer coils)
but are shorter: the paper's "delay time of the first stage" is undefined and probably
measured differently.

**Grid.** Coil count x left-nozzle clog (system 1) x edge wear (system 1), {len(grid)} cases as one
vmapped batch of the Table 5 sine (`seed002_coils_grid.csv`):

| coils | clog | wear | peak [mm] | time [s] | solved |
|---|---|---|---|---|---|
{tg}
""")


if __name__ == "__main__":
    main()
