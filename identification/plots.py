"""Fitted-versus-measured plots: one row of panels per experiment (time histories: one panel per
output; frequency responses: magnitude and phase; static curves: the curve) over a row of their
noise-scaled residuals, measured as dots, the model at the fitted parameters as a line and the
starting (or healthy) model dashed."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import matplotlib.ticker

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


def _curves(e, params, units_of, residual=None):
    """Per panel of experiment ``e``: ``(x, measured, model, x label, y label, residual)`` in
    display units, the residual noise-scaled ((model - measured) / noise). The experiment's
    ``residual`` vector at ``params`` (as its ``residuals`` returns it), where given, spares a
    new solve: the model as the bench reads it is the measured value plus residual times noise
    (a frequency response: the measured one times ``exp(r_mag noise_mag + i r_phase noise_phase)``)."""
    if isinstance(e, TimeDomain):
        t = np.asarray(e.times) * 1e3
        if residual is None:
            pred = {k: np.asarray(v) for k, v in e.predict(params).items()}
        else:
            pieces = np.split(np.asarray(residual), np.cumsum([np.size(y) for y in e.measured.values()])[:-1])
            pred = {k: np.asarray(y) + r * float(e.noise[k]) for (k, y), r in zip(e.measured.items(), pieces)}
        out = []
        for name, y in e.measured.items():
            ym, unit = to_display(name, np.asarray(y), units_of[name])
            yp, _ = to_display(name, pred[name], units_of[name])
            res = (pred[name] - np.asarray(y)) / float(e.noise[name])
            out.append((t, ym, yp, "time [ms]", f"{LABELS.get(name, name)} [{unit}]", res))
        return out
    if isinstance(e, FrequencyDomain):
        Hd = np.asarray(e.H)
        if residual is None:
            Hm = np.asarray(e.model(params))
            if e.relative:
                Hm, Hd = Hm / Hm[0], Hd / Hd[0]
        else:
            r_mag, r_ph = np.split(np.asarray(residual), 2)
            Hd = Hd / Hd[0] if e.relative else Hd
            Hm = Hd * np.exp(r_mag * np.asarray(e.noise_mag) + 1j * r_ph * np.asarray(e.noise_phase))
        f, rho = np.asarray(e.freq_Hz), Hm / Hd
        mag = f"|{e.output}/{e.input}| [dB{' re first point' if e.relative else ', SI'}]"
        return [(f, 20 * np.log10(np.abs(Hd)), 20 * np.log10(np.abs(Hm)), "frequency [Hz]", mag,
                 np.log(np.abs(rho)) / np.asarray(e.noise_mag)),
                (f, np.rad2deg(np.unwrap(np.angle(Hd))), np.rad2deg(np.unwrap(np.angle(Hm))), "frequency [Hz]", "phase [deg]",
                 np.angle(rho) / np.asarray(e.noise_phase))]
    if isinstance(e, StaticCurveExperiment):
        xd, xu = to_display(e.sweep, np.asarray(e.x), units_of.get(e.sweep, "A"))
        ym, yu = to_display(e.output, np.asarray(e.y), units_of[e.output])
        y, noise = np.asarray(e.y), np.asarray(e.noise)
        pred = y + np.asarray(residual) * noise if residual is not None else np.asarray(e.predict(params) + e.offset)
        yp, _ = to_display(e.output, pred, units_of[e.output])
        return [(xd, ym, yp, f"{e.sweep} [{xu}]", f"{LABELS.get(e.output, e.output)} [{yu}]", (pred - y) / noise)]
    raise TypeError(f"cannot plot a {type(e).__name__}")


def _title(e, experiments) -> str:
    """``step.csv [1]`` -> ``step.csv`` (the file's only run) or ``step.csv, run 1``;
    ``sweeps.csv [2 mA]`` -> ``sweeps.csv, 2 mA``."""
    m = re.fullmatch(r"(.*) \[(.*)\]", e.name)
    if not m:
        return Path(e.name).name
    base, seg = Path(m.group(1)).name, m.group(2)
    if not seg.isdigit():
        return f"{base}, {seg}"
    alone = sum(1 for x in experiments if Path(x.name.rpartition(" [")[0]).name == base) == 1
    return base if alone else f"{base}, run {seg}"


def plot_fit(params, experiments, path, *, title: str = "", overwrite: bool = False, start=None,
             labels: tuple = ("fitted model", "starting model"), residuals: tuple = ({}, {})):
    """Measured data against the model at ``params`` (a fit's or a diagnosis' best explanation)
    and, dashed, at ``start`` (the starting or healthy parameter set), for each experiment: a
    row of panels, and beneath it the noise-scaled residuals of both models. ``residuals``:
    the noise-scaled residuals at ``params`` and at ``start`` by experiment name, where known
    (a fit's), which static curves draw without solving again."""
    p = check_writable(path, overwrite)
    n = max(_panels(e) for e in experiments)
    fig, axes = plt.subplots(2 * len(experiments), n, figsize=(4.4 * n + 0.6, 3.9 * len(experiments) + 0.6), squeeze=False,
                             gridspec_kw={"height_ratios": [2.2, 1.0] * len(experiments)})
    for k, e in enumerate(experiments):
        top, bottom = axes[2 * k], axes[2 * k + 1]
        units_of = {**dict(e.system.output_units), **dict(e.system.input_units)}
        fitted = _curves(e, params, units_of, residuals[0].get(e.name))
        started = _curves(e, start, units_of, residuals[1].get(e.name)) if start is not None else [None] * len(fitted)
        name = _title(e, experiments)
        for ax, rax, c, c0 in zip(top, bottom, fitted, started):
            x, ym, yp, xlab, ylab, res = c
            plot = ax.semilogx if isinstance(e, FrequencyDomain) else ax.plot
            rplot = rax.semilogx if isinstance(e, FrequencyDomain) else rax.plot
            plot(x, ym, ".", ms=2.5, color="0.45", label="measured")
            if c0 is not None:
                plot(x, c0[2], color="C1", lw=1.1, ls="--", label=labels[1])
                rplot(x, c0[5], color="C1", lw=0.9, ls="--", label=labels[1])
            plot(x, yp, color="C0", lw=1.3, label=labels[0])
            rplot(x, res, color="C0", lw=0.9, label=labels[0])
            rax.axhline(0.0, color="0.4", lw=0.6)
            ax.set_ylabel(ylab, fontsize=8)
            ax.set_title(f"{name}: {ylab.split(' [')[0]}", fontsize=8)
            rax.set_ylabel("residual / noise", fontsize=8)
            rax.set_xlabel(xlab, fontsize=8)
            if c0 is not None and np.max(np.abs(c0[5])) > 10 * max(np.max(np.abs(res)), 1.0):
                rax.set_yscale("symlog", linthresh=10.0)  # both models' residuals readable
                rax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            rms = float(np.sqrt(np.mean(np.square(res))))
            rax.set_title(f"residual, rms {rms:.3g} noise levels", fontsize=7)
            for a_ in (ax, rax):
                a_.grid(alpha=0.3, which="both")
                a_.tick_params(labelsize=7)
                a_.legend(fontsize=6, loc="best")
        for ax in (*top[_panels(e):], *bottom[_panels(e):]):
            ax.axis("off")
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
