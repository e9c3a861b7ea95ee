"""Fitted-versus-measured plots: one row of panels per experiment (time histories: one panel per
output with its noise-scaled residual; frequency responses: magnitude and phase; static
curves: the curve), measured as dots, the model at the fitted parameters as a line."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxsv.io import check_writable, to_display  # noqa: E402
from jaxsv.plotting import LABELS  # noqa: E402

from .experiments import FrequencyDomain, StaticCurveExperiment, TimeDomain  # noqa: E402

__all__ = ["plot_fit", "plot_detectability_map"]


def _panels(e) -> int:
    if isinstance(e, TimeDomain):
        return len(e.measured)
    return 2 if isinstance(e, FrequencyDomain) else 1


def _time(axes, e, params, units_of):
    pred = e.predict(params)
    t = np.asarray(e.times) * 1e3
    for ax, (name, y) in zip(axes, e.measured.items()):
        ym, unit = to_display(name, np.asarray(y), units_of[name])
        yp, _ = to_display(name, np.asarray(pred[name]), units_of[name])
        ax.plot(t, ym, ".", ms=2.5, color="0.45", label="measured")
        ax.plot(t, yp, color="C0", lw=1.3, label="fitted model")
        ax.set_ylabel(f"{LABELS.get(name, name)}\n[{unit}]", fontsize=8)
        ax.set_xlabel("time [ms]", fontsize=8)
        ax.set_title(e.name, fontsize=8)


def _frequency(axes, e, params):
    Hm, Hd = np.asarray(e.model(params)), np.asarray(e.H)
    if e.relative:
        Hm, Hd = Hm / Hm[0], Hd / Hd[0]
    f = np.asarray(e.freq_Hz)
    am, ap = axes
    am.semilogx(f, 20 * np.log10(np.abs(Hd)), ".", color="0.45", label="measured")
    am.semilogx(f, 20 * np.log10(np.abs(Hm)), color="C0", lw=1.3, label="fitted model")
    ap.semilogx(f, np.rad2deg(np.unwrap(np.angle(Hd))), ".", color="0.45")
    ap.semilogx(f, np.rad2deg(np.unwrap(np.angle(Hm))), color="C0", lw=1.3)
    am.set_ylabel(f"|{e.output}/{e.input}| [dB{' rel.' if e.relative else ', SI'}]", fontsize=8)
    ap.set_ylabel("phase [deg]", fontsize=8)
    for ax in axes:
        ax.set_xlabel("frequency [Hz]", fontsize=8)
    am.set_title(e.name, fontsize=8)


def _static(ax, e, params, units_of):
    x = np.asarray(e.x)
    xd, xu = to_display(e.drive, x, units_of.get(e.drive, "A"))
    ym, yu = to_display(e.output, np.asarray(e.y), units_of[e.output])
    yp, _ = to_display(e.output, np.asarray(e.predict(params)), units_of[e.output])
    ax.plot(xd, ym, ".", color="0.45", label="measured")
    ax.plot(xd, yp, color="C0", lw=1.3, label="fitted model")
    ax.set_xlabel(f"{e.drive} [{xu}]", fontsize=8)
    ax.set_ylabel(f"{LABELS.get(e.output, e.output)} [{yu}]", fontsize=8)
    ax.set_title(e.name, fontsize=8)


def plot_fit(params, experiments, path, *, title: str = "", overwrite: bool = False):
    """Measured data against the model at ``params`` (a fit's or a diagnosis' best explanation)
    for each experiment."""
    p = check_writable(path, overwrite)
    n = max(_panels(e) for e in experiments)
    fig, axes = plt.subplots(len(experiments), n, figsize=(4.2 * n + 0.6, 2.7 * len(experiments) + 0.6), squeeze=False)
    for row, e in zip(axes, experiments):
        units_of = {**dict(e.system.output_units), **dict(e.system.input_units)}
        if isinstance(e, TimeDomain):
            _time(row, e, params, units_of)
        elif isinstance(e, FrequencyDomain):
            _frequency(row, e, params)
        elif isinstance(e, StaticCurveExperiment):
            _static(row[0], e, params, units_of)
        else:
            raise TypeError(f"cannot plot a {type(e).__name__}")
        for ax in row[_panels(e):]:
            ax.axis("off")
        for ax in row[:_panels(e)]:
            ax.grid(alpha=0.3, which="both")
            ax.tick_params(labelsize=7)
        row[0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_detectability_map(dmap, path, *, title: str = "", overwrite: bool = False):
    """One panel per fault: the smallest detectable magnitude over a two-axis operating grid,
    as a fraction of the fault's range (log colour scale; white: undetectable)."""
    from matplotlib.colors import LogNorm

    p = check_writable(path, overwrite)
    (ax_x, vx), (ax_y, vy) = list(dmap.axes.items())
    k = len(dmap.faults)
    cols = min(4, k)
    rows = -(-k // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.8 * rows + 0.6), squeeze=False)
    frac = dmap.detectable_magnitude / dmap.ranges
    finite = frac[np.isfinite(frac) & (frac > 0)]
    norm = LogNorm(vmin=max(finite.min(), 1e-6), vmax=max(finite.max(), 1.0)) if finite.size else None
    for i, ax in enumerate(axes.ravel()):
        if i >= k:
            ax.axis("off")
            continue
        z = np.where(frac[..., i] <= 1.0, frac[..., i], np.nan).T
        im = ax.pcolormesh(vx, vy, z, norm=norm, cmap="viridis", shading="nearest")
        ax.set_title(dmap.faults[i], fontsize=8)
        ax.set_xlabel(ax_x, fontsize=7)
        ax.set_ylabel(ax_y, fontsize=7)
        ax.tick_params(labelsize=6)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label="detectable magnitude / range")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
