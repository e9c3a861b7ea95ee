"""Plots of simulation results with matplotlib (headless: the Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .io import check_writable, to_display  # noqa: E402

__all__ = ["plot_time_histories", "LABELS"]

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
):
    """One panel per output name, time in ms, each result (or each row of a batched result) a
    curve. ``limits`` maps an output name to SI values drawn as dashed lines (hard stops);
    ``display_units`` overrides the unit an output is shown in (``{"x_p": "um"}``)."""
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
            ax.axhline(to_display(name, lim, units_of[name], display_units)[0], color="0.5", ls="--", lw=0.8)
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
