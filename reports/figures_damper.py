"""Figures of a damper report (a generic damper model's fit, the dyno sheet, the conditioning).

Each function takes fit.json's dicts (or runs read through the fit's recorded mapping) and
returns a :class:`matplotlib.figure.Figure`; :func:`isu_bench.reports.figures.save` writes it.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.tables.writer import natural_key
from isu_bench.reports.figures import (MEASURED, MODEL, colours, first_column, panels, dark, legend_outside, plt,
                                       style_handles)

VELOCITY = "stroke velocity [m/s] (compression +)"
FORCE = "force [N] (compression +)"


def force_velocity(fit: dict, *, title=None):
    """Per setting: the model's force-velocity curve per temperature bin (95 % band), and the measured force binned.

    One panel per setting, one colour per temperature bin: a curve that moves with the oil's
    temperature shows as a fan.
    """
    damper = fit["damper"]
    by = {}
    for c in damper["curves"]:
        by.setdefault(c.get("setting") or "", []).append(c)
    fig, axes = panels(len(by), sharey=True)
    handles = {}
    for ax, key in zip(axes, sorted(by, key=natural_key)):
        group = sorted(by[key], key=lambda c: (c["temperature_C"] is None, c["temperature_C"] or 0.0))
        for colour, c in zip(colours(len(group)), group):
            m, b = c["model"], c["binned"]
            v, F, se = (np.asarray(m[k], float) for k in ("speed_m_s", "force_N", "force_stderr_N"))
            label = "one bin (no temperature column)" if c["temperature_C"] is None else f"{c['temperature_C']:g} C bin"
            ax.fill_between(v, F - 1.96 * se, F + 1.96 * se, color=colour, alpha=0.25, lw=0)
            ax.errorbar(b["speed_m_s"], b["force_N_measured"], yerr=b["force_std_N"], fmt="o", ms=3.5, lw=0.5,
                        color=colour, alpha=0.45)
            line, = ax.plot(v, F, color=dark(colour), label=label, **MODEL)
            handles.setdefault(label, line)
        ax.axhline(0, color="black", lw=0.6)
        ax.axvline(0, color="black", lw=0.6)
        ax.set_title(key or f"{damper['model']} model, one setting")
        ax.set_xlabel(VELOCITY)
        ax.grid(alpha=0.3)
    for ax in first_column(axes):
        ax.set_ylabel("damping force [N]")
    legend_outside(fig, list(handles.values()) + style_handles(measured="measured, binned (+-1 sd)",
                                                               model="model (95 % band)", dots=True),
                   title="oil temperature")
    fig.suptitle(title or f"Force against velocity: the {damper['model']} model and the measured force minus F_0 and k x")
    return fig


def mean_cycles(fit: dict, *, title="Dynamometer cards: the mean steady cycle of each run, its spread and the model"):
    """Force against stroke, one panel per setting (or per run when one setting), the mean cycle +- 1 sd."""
    cards = fit["damper"]["cards"]
    by = {}
    for c in cards:
        by.setdefault(c.get("setting") or "", []).append(c)
    keys = sorted(by, key=natural_key) if len(by) > 1 else [""]
    fig, axes = panels(len(keys), sharey=True)
    handles = {}
    for ax, key in zip(axes, keys):
        group = by[key] if len(by) > 1 else cards
        for colour, c in zip(colours(len(group)), group):
            x, F, sd, model = (np.asarray(c[k], float) for k in ("stroke_mm", "force_N", "force_std_N", "model_N"))
            x, F, sd, model = (np.r_[a, a[:1]] for a in (x, F, sd, model))  # close the loop
            ax.fill_between(x, F - sd, F + sd, color=colour, alpha=0.2, lw=0)
            line, = ax.plot(x, F, color=colour, label=f"{c['file']} ({c['cycles']} cycles)", **MEASURED)
            ax.plot(x, model, color=dark(colour), **MODEL)
            handles.setdefault(line.get_label(), line)
        ax.set_title(key or "every run")
        ax.set_xlabel("stroke from its zero [mm] (compression +)")
        ax.grid(alpha=0.3)
    for ax in first_column(axes):
        ax.set_ylabel(FORCE)
    legend_outside(fig, list(handles.values()) + style_handles(measured="measured mean cycle (broad, light; +-1 sd)",
                                                               model="model (thin, dark)"), title="run")
    fig.suptitle(title)
    return fig


def peak_forces(fit: dict, *, title="Peak force against peak velocity (the dyno sheet), per setting"):
    """The characterisation's peak forces against peak velocity, both directions, one colour per setting."""
    table = fit["characterisation"]["peak_force"]
    settings = sorted(set(table["setting"]), key=natural_key)
    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    for colour, s in zip(colours(len(settings)), settings):
        idx = [i for i, x in enumerate(table["setting"]) if x == s]
        v = np.asarray([table["peak_velocity_m_s"][i] for i in idx], float)
        F = np.asarray([table["peak_force_n"][i] for i in idx], float)
        sd = np.asarray([table["peak_force_std_n"][i] for i in idx], float)
        order = np.argsort(v)
        ax.errorbar(v[order], F[order], yerr=sd[order], fmt="o-", ms=4, lw=1, color=colour, label=s or "one setting")
    ax.axhline(0, color="black", lw=0.6)
    ax.axvline(0, color="black", lw=0.6)
    ax.set_xlabel("peak velocity [m/s] (compression +)")
    ax.set_ylabel("force at peak velocity [N]")
    ax.grid(alpha=0.3)
    legend_outside(fig, ax.get_legend_handles_labels()[0], title="setting")
    ax.set_title(title)
    return fig


def conditioning_signals(signals, *, title="Stroke as recorded, and the steady window each fit kept (shaded)"):
    """Per run: the stroke over time as read through the fit's mapping and signs, the steady window shaded.

    ``signals`` is a list of dicts ``{file, time_s, stroke_mm, window: (start_s, end_s)}``.
    """
    fig, axes = panels(len(signals), sharey=True)
    for ax, s in zip(axes, signals):
        t, x = np.asarray(s["time_s"], float), np.asarray(s["stroke_mm"], float)
        step = max(1, t.size // 4000)
        ax.plot(t[::step], x[::step], lw=0.6, color="tab:blue")
        a, b = s["window"]
        ax.axvspan(a, b, color="tab:green", alpha=0.15)
        ax.set_title(f"{s['file']}: steady {a:.3g}-{b:.3g} s", fontsize=10)
        ax.set_xlabel("time from the first sample [s]")
        ax.grid(alpha=0.3)
    for ax in first_column(axes):
        ax.set_ylabel("stroke as recorded [mm]")
    fig.suptitle(title)
    return fig


def residuals(fit: dict, *, title="Residuals of the damper fit"):
    """Residual against stroke velocity and time, and its autocorrelation."""
    runs = fit["damper"]["residuals"]["runs"]
    r = np.concatenate([np.asarray(x["residual_N"], float) for x in runs])
    v = np.concatenate([np.asarray(x["velocity_mm_s"], float) for x in runs]) / 1e3
    s = np.concatenate([np.asarray(x["stroke_mm"], float) for x in runs])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), layout="constrained")
    axes[1].sharey(axes[0])
    for ax, x, label in ((axes[0], v, VELOCITY), (axes[1], s, "stroke [mm] (compression +)")):
        ax.plot(x, r, ".", ms=1.5, alpha=0.4, color="tab:blue")
        ax.axhline(0, color="black", lw=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("residual [N]")
        ax.grid(alpha=0.3)
    ac = fit["damper"]["autocorrelation"]
    axes[2].bar(ac["lags"], ac["acf"], width=0.8, color="tab:blue")
    axes[2].axhspan(-ac["band95"], ac["band95"], color="tab:orange", alpha=0.3, label="95 % band of white noise")
    axes[2].set_xlabel("lag [samples]")
    axes[2].set_ylabel("autocorrelation")
    axes[2].legend(fontsize=8, loc="upper right")
    axes[2].grid(alpha=0.3)
    fig.suptitle(title)
    return fig
