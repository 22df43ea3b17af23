"""Figures of the identification report (matplotlib, Agg backend).

Each function takes plain data (run files read with :func:`rig.runfiles.read_run`, or the
dicts of fit.json) and returns a :class:`matplotlib.figure.Figure`; :func:`save` writes it
as a PNG file and returns the bytes for embedding.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 110
PALETTE = plt.get_cmap("viridis")


def save(fig, path: Path) -> bytes:
    """Write a figure as PNG (atomically) and return the bytes."""
    from rig.runfiles import _atomic_write

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    data = buf.getvalue()
    _atomic_write(Path(path), data)
    return data


def _colours(n):
    return [PALETTE(x) for x in np.linspace(0.05, 0.85, max(n, 1))]


def _panels(n):
    """A grid of n panels, two per row; the spare ones hidden."""
    cols = min(n, 2)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6.2 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def _loop_axes(ax, title, legend_title):
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.set_xlabel("stroke [mm] (compression +)")
    ax.set_ylabel("wheel force [kN]")
    ax.legend(fontsize=8, title=legend_title, title_fontsize=8, loc="upper left")


def _after_first_cycle(run):
    d = run.data
    f = run.meta.get("frequency_Hz") or 0
    return d[d.time_s >= 1.0 / f] if f and "time_s" in d else d


def dynamometer_cards(runs, *, title="Dynamometer cards (cf. Fig. 21 of the paper)"):
    """Force against stroke, one panel per oil temperature and one loop per current.

    Parameters
    ----------
    runs : list of rig.runfiles.Run
        Damping runs.
    """
    by_temperature: dict[float, list] = {}
    for run in runs:
        by_temperature.setdefault(float(run.meta["temperature_C"]), []).append(run)
    temps = sorted(by_temperature)
    fig, axes = _panels(len(temps))
    for ax, T in zip(axes, temps):
        group = sorted(by_temperature[T], key=lambda r: r.meta["current_A"])
        for colour, run in zip(_colours(len(group)), group):
            d = _after_first_cycle(run)
            ax.plot(d.stroke_mm, d.force_kN, lw=0.8, color=colour, label=f"{run.meta['current_A']:g} A")
        _loop_axes(ax, f"{T:g} C", "current")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def stiffness_loops(runs, *, models=None, title="Stiffness loops (cf. Fig. 22 of the paper)"):
    """Force against stroke of stiffness runs: one panel per main pre-charge, one loop per frequency.

    Parameters
    ----------
    runs : list of rig.runfiles.Run
        Stiffness runs.
    models : dict, optional
        stem -> (stroke_mm, force_kN) of the identified model, drawn dashed over the run.
    """
    by_precharge: dict[float, list] = {}
    for run in runs:
        by_precharge.setdefault(float(run.meta["precharge_main_MPa"]), []).append(run)
    pres = sorted(by_precharge)
    fig, axes = _panels(len(pres))
    for ax, p in zip(axes, pres):
        group = sorted(by_precharge[p], key=lambda r: r.meta["frequency_Hz"])
        for colour, run in zip(_colours(len(group)), group):
            d = _after_first_cycle(run)
            ax.plot(d.stroke_mm, d.force_kN, lw=0.8, color=colour, label=f"{run.meta['frequency_Hz']:g} Hz")
            if models and run.path.stem in models:
                x, F = models[run.path.stem]
                ax.plot(x, F, lw=1.0, ls="--", color="black", alpha=0.7)
        _loop_axes(ax, f"main pre-charge {p:g} MPa", "frequency" + (" (-- model)" if models else ""))
    fig.suptitle(title)
    fig.tight_layout()
    return fig
