"""Seed 003 Figs. 7, 8, 12 and 13: the direct-drive valve's current-to-displacement hysteresis at
0.02 Hz and the sine-test frequency responses of the open-loop valve, the closed-loop valve and
the flight actuator, normal and with one and two total shorts, each one vmapped batch."""

import time

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments.common import output_dir, write_note  # noqa: E402
from jaxsv import apply_fault, io, load_params  # noqa: E402
from jaxsv.valves import ddv_dynamics as D  # noqa: E402

FREQS = {
    "open_loop": (0.2, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0),
    "closed_loop": (1.0, 3.0, 6.0, 10.0, 15.0, 22.0, 30.0, 40.0, 55.0),
    "actuator": (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.5, 10.0, 15.0),
}
TITLES = {"open_loop": "open-loop valve, 20 % i_max (Fig. 8)", "closed_loop": "closed-loop valve, 10 % opening (Fig. 13)",
          "actuator": "actuator, 1 % stroke (Fig. 12)"}
LABELS = {0: "normal", 1: "one total short", 2: "two total shorts"}
FRICTION = 1.0  # friction_increase of the extra hysteresis case: the sliding force doubled


def _pct(ours, paper):
    return f"{100 * (ours - paper) / paper:+.0f} %"


def main():
    out = output_dir(__doc__)
    p = load_params("ddv")
    batch = D.with_total_shorts(p)
    t0 = time.perf_counter()
    resp = {}
    for test, f in FREQS.items():
        ratio, phase, ok = D.sine_response(test, batch, f)
        assert bool(jnp.all(ok)), f"a {test} sine test failed"
        resp[test] = (np.asarray(ratio), np.asarray(phase))
    hyst_cases = jax.tree.map(lambda b, q: jnp.concatenate([b, q[None]]), batch,
                              apply_fault(p, "friction_increase", FRICTION))
    i, x, _, ok = D.hysteresis(hyst_cases)
    assert bool(jnp.all(ok)), "a hysteresis run failed"
    wall = time.perf_counter() - t0
    area, width = D.loop_area(i, x), D.hysteresis_width(i, x)
    i_max, x_max = float(p.coils.i_max), float(p.spool.x_max)
    # small-signal slope of the loop (both branches) over |i| < 0.3 i_max [mm/mA]
    slope = [np.polyfit(ii[np.abs(ii) < 0.3 * i_max], xx[np.abs(ii) < 0.3 * i_max], 1)[0]
             for ii, xx in zip(np.asarray(i), np.asarray(x))]

    bw = {}
    for test in ("open_loop", "closed_loop"):
        f = np.asarray(FREQS[test])
        bw[test] = [D.valve_bandwidths(f, *(a[k] for a in resp[test]))[0] for k in range(len(D.SHORTS))]
    f_act = np.asarray(FREQS["actuator"])
    bw["actuator"] = [D.phase_bandwidth(f_act, resp["actuator"][1][k]) for k in range(len(D.SHORTS))]
    dc_drop = [20 * np.log10(resp["closed_loop"][0][k, 0] / resp["closed_loop"][0][0, 0]) for k in range(len(D.SHORTS))]
    k10 = list(FREQS["actuator"]).index(10.0)
    lag10 = [resp["actuator"][1][0, k10] - resp["actuator"][1][k, k10] for k in range(len(D.SHORTS))]
    c10 = list(FREQS["closed_loop"]).index(10.0)
    valve10 = [resp["closed_loop"][1][k, c10] for k in range(len(D.SHORTS))]
    peak_dB = [20 * np.log10(resp["actuator"][0][k].max()) for k in range(len(D.SHORTS))]

    # figure: Bode plots of the three tests, and the hysteresis loops
    fig, ax = plt.subplots(2, 4, figsize=(17, 7))
    cols = {}
    for c, (test, f) in enumerate(FREQS.items()):
        ratio, phase = resp[test]
        cols[f"frequency_Hz_{test}"] = np.asarray(f)
        for k, n in enumerate(D.SHORTS):
            db = 20 * np.log10(ratio[k])
            ax[0, c].semilogx(f, db, "o-", ms=3, label=LABELS[n])
            ax[1, c].semilogx(f, phase[k], "o-", ms=3, label=LABELS[n])
            cols[f"amplitude_dB_{test}_{n}shorts"], cols[f"phase_deg_{test}_{n}shorts"] = db, phase[k]
        ax[0, c].set_title(TITLES[test], fontsize=9)
        ax[1, c].axhline(-45 if test == "actuator" else -90, color="k", lw=0.5)
        ax[1, c].set_xlabel("frequency [Hz]")
    ax[0, 0].set_ylabel("amplitude ratio [dB]"), ax[1, 0].set_ylabel("phase [deg]")
    i_loop, x_loop = D.one_loop(i, x)
    for k, lab in enumerate([*(LABELS[n] for n in D.SHORTS), f"normal, friction +{100 * FRICTION:.0f} %"]):
        ax[0, 3].plot(i_loop[k] * 1e3, x_loop[k] * 1e3, label=lab)
    ax[0, 3].set_xlabel("command per coil [mA]"), ax[0, 3].set_ylabel("x_v [mm]")
    ax[0, 3].set_title("current-to-displacement, +-i_max at 0.02 Hz (Fig. 7)", fontsize=9)
    ax[1, 3].axis("off")
    for a in ax.flat:
        if a.has_data():
            a.grid(True, which="both", lw=0.3), a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "seed003_dynamics.png", dpi=100)
    io.write_csv(out / "seed003_dynamics_bode.csv", cols, overwrite=True)
    hcols = {"time_s": np.linspace(0.0, 1.25 / 0.02, i.shape[-1]), "command_mA": np.asarray(i[0]) * 1e3}
    for k, lab in enumerate(("0shorts", "1shorts", "2shorts", "friction")):
        hcols[f"x_v_mm_{lab}"] = np.asarray(x[k]) * 1e3
    io.write_csv(out / "seed003_dynamics_hysteresis.csv", hcols, overwrite=True)

    rows = [
        ("open-loop valve -3 dB bandwidth, normal [Hz]", 5.0, bw["open_loop"][0]),
        ("open-loop valve -3 dB bandwidth, two shorts [Hz]", 2.5, bw["open_loop"][2]),
        ("closed-loop valve -3 dB bandwidth, normal [Hz]", 30.0, bw["closed_loop"][0]),
        ("closed-loop valve -3 dB bandwidth, two shorts [Hz]", 10.0, bw["closed_loop"][2]),
        ("closed-loop valve low-frequency gain change, two shorts [dB]", -2.0, dc_drop[2]),
        ("actuator -45 deg bandwidth, normal [Hz]", 5.0, bw["actuator"][0]),
        ("actuator -45 deg bandwidth, two shorts [Hz]", 3.0, bw["actuator"][2]),
        ("actuator extra phase lag at 10 Hz, two shorts [deg]", 40.0, lag10[2]),
    ]
    table = "\n".join(f"| {name} | ~{paper:g} | {ours:.2f} | {_pct(ours, paper)} |" for name, paper, ours in rows)
    one = (f"one short: open loop {bw['open_loop'][1]:.2f} Hz, closed loop {bw['closed_loop'][1]:.2f} Hz "
           f"({dc_drop[1]:+.2f} dB), actuator {bw['actuator'][1]:.2f} Hz, {lag10[1]:.0f} deg more lag at 10 Hz")
    hlabels = [*(LABELS[n] for n in D.SHORTS), f"normal, friction_increase {FRICTION:g}"]
    htable = "\n".join(
        f"| {lab} | {slope[k] * 1e3:.2f} | {100 * float(width[k]) / x_max:.1f} | "
        f"{float(area[k]) * 1e6:.2f} | {100 * float(np.max(np.abs(np.asarray(x[k])))) / x_max:.0f} |"
        for k, lab in enumerate(hlabels))
    misses = [name for name, paper, ours in rows if abs(ours - paper) > 0.15 * abs(paper)]
    write_note(out / "seed003_dynamics.md", "Seed 003 Figs. 7, 8, 12, 13: DDV dynamics with total shorts", f"""
The direct-drive valve (parameter set `ddv`) normal and with total shorts on coils 1 and 1-2
(`total_short_k` at 1). Produced by `python -m experiments.seed003_dynamics`
(`jaxsv.valves.ddv_dynamics`); {sum(len(f) for f in FREQS.values()) * len(D.SHORTS)} sine tests
and {i.shape[0]} hysteresis loops in four vmapped batches, {wall:.0f} s wall on the shared 2-core
machine (mostly the four compilations of the implicit Kvaerno5 solve).

**Tests.** Sine commands of {D.PERIODS} periods from rest, the amplitude and phase of the
fundamental fitted over the last two: the open-loop valve (bench system, all four coils
commanded alike) at 20 % of i_max, ratio (x_v / x_max) / (i / i_max); the closed-loop valve
(spool loop, `closed_loop()`) at 10 % of the maximum opening, ratio x_v / x_ref; the actuator
(`actuator_loop()`, rod loop around the closed-loop valve on the tandem cylinder) at 1 % of a
+-{D.STROKE * 1e3:g} mm stroke ({0.01 * D.STROKE * 1e3:g} mm), ratio x_p / x_ref. Valve bandwidths
at -3 dB from the response's own lowest-frequency value (the paper: the shorts lower the
steady-state asymptote *and* the bandwidth), the actuator's at -45 deg (the paper's
definition); the low-frequency gain change is the ratio at {FREQS['closed_loop'][0]:g} Hz. CSV:
`seed003_dynamics_bode.csv`, `seed003_dynamics_hysteresis.csv`; plot `seed003_dynamics.png`.

| quantity | paper | ours | ours vs paper |
|---|---|---|---|
{table}

Also {one} (the paper: with one short the actuator changes little below 5 Hz, more above 10 Hz).
Outside 15 % of the paper: {", ".join(misses) or "none"}.

**Where ours miss.** The extra phase lag of the actuator at 10 Hz with two shorts. The valve in
its spool loop alone already lags {valve10[0] - valve10[2]:.0f} deg more at 10 Hz with two shorts
({valve10[2]:.0f} against {valve10[0]:.0f} deg), about the paper's actuator figure, and the rod loop
amplifies that lag near its own crossover: with two shorts its damping is worse (largest
amplitude ratio {peak_dB[2]:+.2f} dB against {peak_dB[0]:+.2f} dB normal; the paper too says the
damping worsens). The gains do not cure it: rod-loop gains `cylinder.K_x` 2.4, 2.8, 3.2 A/m gave
55, 56, 58 deg, a sliding friction 0.25 to 1 um of `friction.z_sl` 54 to 58 deg (measured with
this module); a 40 deg figure needs a valve whose two-short response loses less phase at 10 Hz
than a 30 -> 10 Hz bandwidth drop brings in this model, and the paper gives its curves, not
their values, to tell which. The closed-loop valve's normal bandwidth is at the 15 % edge: its
ratio of normal to two-short bandwidth is {bw['closed_loop'][0] / bw['closed_loop'][2]:.1f} against the
paper's 3, and `loop.Kp` trades one against the other (see its source in `ddv.toml`). The
actuator's low-frequency amplitude ratio is {peak_dB[0]:+.2f} dB above unity normal: at 1 % of the
stroke the spool moves some 10 um, comparable to the friction's dead band in the spool loop
(2 K_fr z_sl over the loop's stiffness), so the rod loop overshoots a little.

**Calibration** (`jaxsv/params/data/ddv.toml`, each reason in its `source`, marked REVISED):

| parameter | reference file | now | for |
|---|---|---|---|
| `coils.R_c` | 16 ohm | 24 ohm | open-loop two-short bandwidth (the shorted coils' brake K_F K_b / R_c) |
| `spool.C_s` | 700 N s/m | 600 N s/m | open-loop normal bandwidth with the friction |
| `loop.Kp` | 407 A/m | 350 A/m | closed-loop valve bandwidths and low-frequency gain drop |
| `cylinder.K_x` | 2.8 A/m | 3.2 A/m | actuator -45 deg bandwidths |

**Fig. 7, hysteresis.** +-i_max on all four coils at 0.02 Hz, 1.25 periods from rest, the
last period as the loop:

| case | slope at null [mm/A] | width at zero current [% x_max] | loop area [mA mm] | largest x_v [% x_max] |
|---|---|---|---|---|
{htable}

The shorts lower the slope (the curve's gain, as the paper's Fig. 7 and the lower asymptote of
Fig. 8); the width in displacement is the friction's (2 K_fr z_sl over the net stiffness
K_s - K_m = {2e3 * float(p.friction.sliding_force / (p.spool.K_s - p.motor.K_m)):.3f} mm, bent by the force motor's nonlinearity), not
the shorts' (at 0.02 Hz the shorted coils' brake is negligible), and it grows with the friction.
The loop area grows with the shorts too: the same sliding force takes more command current to
overcome when fewer coils make force, so the loop widens along the current axis (as 1 / the
number of working coils) while its width in displacement stays. At +-i_max the spool reaches its stop in every case: four coils
at i_max ask for 1.6 x_max, two for 0.8 x_max plus the magnet's growing negative stiffness.
""")


if __name__ == "__main__":
    main()
