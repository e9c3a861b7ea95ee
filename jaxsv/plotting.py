"""Plots of simulation results with matplotlib (headless: the Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .io import check_writable, to_display  # noqa: E402

__all__ = ["plot_time_histories", "plot_bode", "plot_envelope", "plot_sensitivity_heatmap", "LABELS"]

LABELS = {
    "current": "coil current",
    "theta": "armature angle",
    "x_f": "flapper at nozzle",
    "x_v": "spool position",
    "P1": "pilot pressure P1",
    "P2": "pilot pressure P2",
    "Q_A": "load flow Q_A",
    "Q_B": "load flow Q_B",
    "Q_L": "load flow Q_L",
    "x_p": "ram position",
    "P_A": "chamber pressure P_A",
    "P_B": "chamber pressure P_B",
    "P_L": "load pressure P_A - P_B",
    "e_p": "LVDT voltage",
    "voltage": "coil voltage",
    "Q_supply": "supply flow",
    "Q_pilot": "pilot flow",
}


def plot_time_histories(
    results,
    names: Sequence[str],
    path,
    *,
    labels: Sequence[str] | None = None,
    title: str = "",
    overwrite: bool = False,
    limits: dict | None = None,
    display_units: dict | None = None,
    limit_label: str = "limit",
):
    """One panel per output name, time in ms, each result (or each row of a batched result) a
    curve. ``limits`` maps an output name to SI values drawn as dashed lines (hard stops)
    labelled ``limit_label``; ``display_units`` overrides the unit an output is shown in
    (``{"x_p": "um"}``)."""
    p = check_writable(path, overwrite)
    results = list(results) if isinstance(results, (list, tuple)) else [results]
    fig, axes = plt.subplots(len(names), 1, figsize=(7.5, 1.9 * len(names) + 0.8), sharex=True, squeeze=False)
    cmap = plt.get_cmap("viridis")
    curves = []
    for r in results:
        t = np.asarray(r.times)
        if t.ndim == 1:
            curves.append((r, t, None))
        else:
            for i in range(t.shape[0]):
                curves.append((r, t[i], i))
    units_of = dict(results[0].output_units)
    for ax, name in zip(axes[:, 0], names):
        for k, (r, t, i) in enumerate(curves):
            y = np.asarray(r[name] if i is None else r[name][i])
            yd, unit = to_display(name, y, units_of[name], display_units)
            color = cmap(k / max(len(curves) - 1, 1)) if len(curves) > 1 else "C0"
            lab = labels[k] if labels is not None and k < len(labels) else None
            ax.plot(t * 1e3, yd, color=color, lw=1.3, label=lab)
        for lim in (limits or {}).get(name, ()):
            value = float(to_display(name, lim, units_of[name], display_units)[0])
            ax.axhline(value, color="0.5", ls="--", lw=0.8)
            ax.annotate(f"{limit_label} {value:+.3g} {unit}", (1.0, value), xycoords=("axes fraction", "data"),
                        xytext=(-4, -3 if value > 0 else 3), textcoords="offset points", ha="right",
                        va="top" if value > 0 else "bottom", fontsize=7, color="0.35")
        ax.set_ylabel(f"{LABELS.get(name, name)}\n[{unit}]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [ms]")
    if labels is not None:
        axes[0, 0].legend(fontsize=7, ncol=min(5, len(labels)), loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def _bode_axes(title: str):
    fig, (am, ap) = plt.subplots(2, 1, figsize=(7.5, 6.2), sharex=True)
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    for ax in (am, ap):
        ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, am, ap


def plot_bode(curves, path, *, title: str = "", overwrite: bool = False, marks: dict | None = None,
              gain: tuple | None = None):
    """Bode plot of several curves: each ``(freq_Hz, magnitude_dB, phase_deg, label)``.
    ``marks`` maps a label to a frequency [Hz] drawn as a labelled dotted vertical (bandwidths);
    ``gain`` = ``(steady-state gain, unit)`` adds the absolute gain as the right-hand axis of
    the magnitude panel (the magnitude is relative to that gain)."""
    p = check_writable(path, overwrite)
    fig, am, ap = _bode_axes(title)
    cmap = plt.get_cmap("viridis")
    for k, (f, mag, ph, lab) in enumerate(curves):
        color = cmap(k / max(len(curves) - 1, 1)) if len(curves) > 1 else "C0"
        am.plot(f, mag, color=color, lw=1.3, label=lab or None)
        ap.plot(f, ph, color=color, lw=1.3)
    _reference_lines(am, ap)
    for k, (lab, fr) in enumerate((marks or {}).items()):
        if np.isfinite(fr):
            for ax in (am, ap):
                ax.axvline(fr, color=f"C{(k + 1) % 10}", ls=":", lw=1.0, label=lab if ax is am else None)
    if gain is not None and gain[0] != 0:
        g0, unit = abs(gain[0]), gain[1]
        am.set_ylabel("magnitude re steady-state gain [dB]")
        sec = am.secondary_yaxis("right", functions=(lambda db: g0 * 10 ** (np.asarray(db) / 20),
                                                      lambda g: 20 * np.log10(np.maximum(np.asarray(g), 1e-300) / g0)))
        sec.yaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        sec.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        sec.set_ylabel(f"gain [{unit}] (steady state {gain[0]:.4g})")
    if am.get_legend_handles_labels()[0]:
        am.legend(fontsize=7, ncol=2, loc="lower left")
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def _reference_lines(am, ap):
    am.axhline(-3.0, color="0.5", ls="--", lw=0.7)
    ap.axhline(-90.0, color="0.5", ls="--", lw=0.7)
    am.annotate("-3 dB", (0.0, -3.0), xycoords=("axes fraction", "data"), xytext=(3, 2), textcoords="offset points",
                fontsize=7, color="0.4")
    ap.annotate("-90 deg", (0.0, -90.0), xycoords=("axes fraction", "data"), xytext=(3, 2), textcoords="offset points",
                fontsize=7, color="0.4")


def plot_envelope(env, path, *, title: str = "", overwrite: bool = False, notes=()):
    """Envelope as a shaded band (min-max over the grid) around the nominal curve, with the
    bandwidth ranges marked and ``notes`` (grid ranges, spread) written on the figure."""
    p = check_writable(path, overwrite)
    fig, am, ap = _bode_axes(title)
    f = env.freq_Hz
    am.fill_between(f, env.magnitude_min_dB, env.magnitude_max_dB, color="C0", alpha=0.3, lw=0, label="envelope (min-max)")
    ap.fill_between(f, env.phase_min_deg, env.phase_max_deg, color="C0", alpha=0.3, lw=0)
    am.plot(f, np.asarray(env.nominal.magnitude_dB), color="C3", lw=1.4, label="nominal")
    ap.plot(f, np.asarray(env.nominal.phase_deg), color="C3", lw=1.4)
    _reference_lines(am, ap)
    for ax, (lo, hi), lab in ((am, env.bandwidth_3dB_Hz, "-3 dB"), (ap, env.bandwidth_90deg_Hz, "-90 deg")):
        if np.isfinite(lo) and np.isfinite(hi):
            ax.axvspan(lo, hi, color="C1", alpha=0.15, lw=0, label=f"{lab} bandwidth over the grid: {lo:.0f} to {hi:.0f} Hz")
    am.legend(fontsize=7, loc="lower left")
    ap.legend(fontsize=7, loc="lower left")
    if notes:
        fig.text(0.01, 0.005, "\n".join(notes), fontsize=7, va="bottom", ha="left", color="0.25")
    fig.tight_layout(rect=(0, 0.025 * len(notes), 1, 1))
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_sensitivity_heatmap(sens, path, *, top: int = 20, figures=None, title: str = "", overwrite: bool = False):
    """Heat map of normalised sensitivities d ln y / d ln theta: the ``top`` parameters (by the
    largest magnitude) against the figures."""
    p = check_writable(path, overwrite)
    figs = list(figures or sens.figures)
    rows = [name for name, _ in sens.ranked(top=top)]
    M = np.array([[sens.matrix[sens.figures.index(f), sens.parameters.index(r)] for f in figs] for r in rows])
    lim = max(float(np.nanmax(np.abs(M))), 1e-12)
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(figs), 1.2 + 0.32 * len(rows)))
    im = ax.imshow(M, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
    ax.set_xticks(range(len(figs)), figs, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    for i in range(len(rows)):
        for j in range(len(figs)):
            if abs(M[i, j]) >= 0.05:
                ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", fontsize=5.5,
                        color="white" if abs(M[i, j]) > 0.6 * lim else "black")
    fig.colorbar(im, ax=ax, label="d ln y / d ln theta", shrink=0.8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p
