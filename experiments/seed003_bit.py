"""Seed 003 sec. 4.1 (Figs. 9-10): the on-ground built-in test of the direct-drive valve.

1. The paper's cases: the test with a 20 % and a 50 % partial short of coil 1 (spool position
   and shorted-section current of coil 1's test, Figs. 9-10).
2. The detectability map: coil 1's test over short fraction x temperature as one vmapped batch
   (x_nom the healthy valve's value at the nominal 40 C), the margin |x - x_nom| - dx_th with
   its zero contour (the test's coverage), and the healthy valve's own margin across the range.
3. The shorted section's current when the motor works with all coils (a step of all four to
   i_max), the paper's "3-4 times the maximum current".

Writes experiments/results/seed003_bit.{png,csv,md}.

    python -m experiments.seed003_bit
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import time  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsv  # noqa: E402
from experiments.common import output_dir  # noqa: E402
from jaxsv import parameters as P  # noqa: E402
from jaxsv.signals import Step  # noqa: E402
from jaxsv.valves.ddv_bit import DURATION, built_in_test, coil_test  # noqa: E402
from jaxsv.valves.ddv_family import FAMILY  # noqa: E402

SHORTS = np.linspace(0.0, 0.9, 19)
TEMPERATURES_C = np.linspace(-40.0, 120.0, 9)


def _at(p, short, temperature_C):
    return P.replace(P.replace(p, "coils.short[0]", short), "supply1.temperature", temperature_C + 273.15)


@jax.jit
def _map(p, shorts, temps):
    """Coil 1's test position [m] and peak shorted current [A] on the grid (shorts x temps)."""
    grid = jax.vmap(lambda s: jax.vmap(lambda t: coil_test(_at(p, s, t), 0))(temps))(shorts)
    return grid


def _all_coils_step(p, short):
    """Peak |current| in coil 1's shorted section when all four coils step to i_max [A]."""
    no_load, _ = FAMILY.bench_systems()
    ts = jnp.linspace(0.0, 0.05, 501)
    r = jaxsv.simulate(no_load, P.replace(p, "coils.short[0]", short), {"current": Step(p.coils.i_max, start=1e-3)}, ts)
    return float(jnp.max(jnp.abs(r["i_short_1"])))


def _stage(text, fn):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    print(f"{text}: {time.perf_counter() - t0:.1f} s", flush=True)
    return out


def main():
    out = output_dir(__doc__)
    p = jaxsv.load_params("ddv")
    i_max, x_max = float(p.coils.i_max), float(p.spool.x_max)
    cases = _stage("the paper's cases", lambda: {s: built_in_test(P.replace(p, "coils.short[0]", s), p) for s in (0.0, 0.2, 0.5)})
    x_nom = float(cases[0.0].x_nominal[0])
    th = float(cases[0.0].threshold[0])
    x, peak, ok = _stage(f"detectability map ({SHORTS.size} x {TEMPERATURES_C.size} tests, one batch)",
                         lambda: _map(p, jnp.asarray(SHORTS), jnp.asarray(TEMPERATURES_C)))
    assert bool(jnp.all(ok)), "a test simulation failed"
    margin = np.abs(np.asarray(x) - x_nom) - th
    all_coils = _stage("all coils stepping to i_max", lambda: {s: _all_coils_step(p, s) for s in (0.05, 0.2, 0.5)})

    # CSV: the map
    rows = [(s, t, 1e3 * float(x[a, b]), 1e3 * float(margin[a, b]), int(margin[a, b] > 0), 1e3 * float(peak[a, b]))
            for a, s in enumerate(SHORTS) for b, t in enumerate(TEMPERATURES_C)]
    np.savetxt(out / "seed003_bit.csv", np.array(rows), delimiter=",", fmt="%.6g",
               header="short_fraction,temperature_C,x_bit_mm,margin_mm,detected,i_short_peak_mA", comments="")

    _plot(out, cases, margin, x_nom, th)
    caught = [float(SHORTS[np.argmax(margin[:, b] > 0)]) if np.any(margin[:, b] > 0) else float("nan")
              for b in range(TEMPERATURES_C.size)]
    healthy_margin = margin[0]
    lines = [
        "# Seed 003: the built-in test of the direct-drive valve (sec. 4.1, Figs. 9-10)",
        "",
        f"Test: each coil alone at i_BIT = i_max = {1e3 * i_max:g} mA for {DURATION:g} s from rest; x_nom = "
        f"{1e3 * x_nom:.4f} mm ({x_nom / x_max:.3f} x_max; the paper: about 0.4 x_max), threshold 0.1 x_max = "
        f"{1e3 * th:.3f} mm. Model and parameters: `jaxsv/valves/ddv.py`, `jaxsv/params/data/ddv.toml`; run "
        "`python -m experiments.seed003_bit`.",
        "",
        "| case | coil-1 x_bit [mm] | margin [mm] | verdict | paper | shorted-section peak [mA] (x i_max) |",
        "|---|---|---|---|---|---|",
    ]
    for s, r in cases.items():
        verdict = "detected" if bool(r.detected[0]) else "passes"
        paper = {0.0: "passes", 0.2: "passes (dormant failure)", 0.5: "detected"}[s]
        lines.append(f"| short {s:.0%} of coil 1 | {1e3 * float(r.x_bit[0]):.4f} | {1e3 * float(r.margin[0]):+.4f} | "
                     f"{verdict} | {paper} | {1e3 * float(r.i_short_peak[0]):.1f} ({float(r.i_short_peak[0]) / i_max:.2f}) |")
    lines += [
        "",
        "Fig. 10: the shorted section's transient is the stronger the smaller the short (ours: "
        f"{1e3 * float(cases[0.2].i_short_peak[0]):.0f} mA at 20 % against {1e3 * float(cases[0.5].i_short_peak[0]):.0f} mA "
        "at 50 %).",
        "",
        "## Detectability map (coil 1's test, `seed003_bit.png`)",
        "",
        "| temperature [C] | " + " | ".join(f"{t:g}" for t in TEMPERATURES_C) + " |",
        "|---|" + "---|" * TEMPERATURES_C.size,
        "| smallest short caught | " + " | ".join("none" if np.isnan(c) else f"{c:.0%}" for c in caught) + " |",
        "| healthy margin [mm] | " + " | ".join(f"{1e3 * m:+.3f}" for m in healthy_margin) + " |",
        "",
        "The healthy valve passes at every temperature (its margin stays negative): the magnet's "
        "remanence (Sm-Co, -0.035 %/K) and the coils' resistance move x_bit by a few hundredths of "
        "a millimetre over -40...120 C, which is why the threshold cannot be much smaller than "
        "0.1 x_max; the price is that a short of about a quarter of a coil stays dormant.",
        "",
        "## The shorted section with all coils working",
        "",
        "A step of all four coils to i_max (the motor working normally with one partially shorted coil):",
        "",
        "| short of coil 1 | peak shorted-section current [mA] | x i_max |",
        "|---|---|---|",
    ] + [f"| {s:.0%} | {1e3 * v:.0f} | {v / i_max:.2f} |" for s, v in all_coils.items()] + [
        "",
        "The paper: up to 3-4 times the maximum current, the more the smaller the short. Ours has "
        f"the trend, and is {all_coils[0.5] / i_max:.1f} x i_max at a 50 % short but "
        f"{all_coils[0.2] / i_max:.1f}-{all_coils[0.05] / i_max:.1f} x at 20-5 %: a step of all four "
        "coils at once is the harshest manoeuvre (the paper does not say which one gave its "
        "figure), and our current loops (about 240 Hz) may be faster than its amplifiers. "
        "The shorted turns carry the whole motor's flux change over their own resistance, so "
        "their current does not fall with the number of turns shorted.",
    ]
    (out / "seed003_bit.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _plot(out, cases, margin, x_nom, th):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    m = a.contourf(TEMPERATURES_C, 100 * SHORTS, 1e3 * margin, levels=21, cmap="RdBu_r")
    a.contour(TEMPERATURES_C, 100 * SHORTS, margin, levels=[0.0], colors="k", linewidths=1.5)
    fig.colorbar(m, ax=a, label="margin |x - x_nom| - dx_th [mm] (> 0: detected)")
    for s, style in ((20, "--"), (50, ":")):
        a.axhline(s, color="k", ls=style, lw=0.8)
        a.text(TEMPERATURES_C[0] + 2, s + 1, f"{s} % short", fontsize=8)
    a.set_xlabel("temperature [C]")
    a.set_ylabel("coil 1 turns shorted [%]")
    a.set_title("BIT coverage of coil 1 (black: detection limit)")
    widths = [float(r.x_bit[0]) for r in cases.values()]
    b.axhspan(1e3 * (x_nom - th), 1e3 * (x_nom + th), color="0.85", zorder=0, label="pass band x_nom +- 0.1 x_max")
    b.bar([f"{s:.0%}" for s in cases], 1e3 * np.asarray(widths), color=["tab:green", "tab:orange", "tab:red"], zorder=2)
    b.set_ylabel("coil 1 test: static spool position [mm]")
    b.set_xlabel("short of coil 1")
    b.legend(fontsize=8)
    b.set_title("the paper's cases (Fig. 9)")
    fig.tight_layout()
    fig.savefig(out / "seed003_bit.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
