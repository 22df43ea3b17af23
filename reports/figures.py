"""Figures of the identification report (matplotlib, Agg backend).

Each function takes plain data (run files read with :func:`isu_bench.rig.runfiles.reader.read_run`, or the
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
    from isu_bench.rig.fileio import write_bytes

    buf = io.BytesIO()
    # every figure has the constrained layout, which already fits it to its canvas: bbox_inches="tight" would lay
    # it out and draw it a second time (half of the report's time)
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    data = buf.getvalue()
    write_bytes(Path(path), data)
    return data


def colours(n):
    return [PALETTE(x) for x in np.linspace(0.05, 0.85, max(n, 1))]


# measurement and model told apart at a glance: the measurement broad and light, the model thin and dark (of the
# same colour, so that a loop's model is found beside it)
MEASURED = {"lw": 2.8, "alpha": 0.35, "solid_capstyle": "round"}
MEASURED_DOTS = {"ms": 3.5, "alpha": 0.45}
MODEL = {"lw": 1.0, "alpha": 1.0}


def dark(colour, factor: float = 0.55):
    """The colour darkened: a model's line beside its measurement's."""
    r, g, b, _ = matplotlib.colors.to_rgba(colour)
    return (r * factor, g * factor, b * factor, 1.0)


def style_handles(*, measured="measured", model="model", dots=False) -> list:
    """Legend entries that say which line is which (in grey, the series' colours are their own entries)."""
    from matplotlib.lines import Line2D

    m = (Line2D([], [], ls="none", marker="o", color="0.35", **MEASURED_DOTS, label=measured) if dots
         else Line2D([], [], color="0.35", **MEASURED, label=measured))
    return [m, Line2D([], [], color="0.1", **MODEL, label=model)]


def legend_outside(fig, handles, *, title=None):
    """One legend for the whole figure, right of its panels, where it covers no data."""
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, title=title, title_fontsize=8, frameon=False)


def panels(n, *, sharey=False, sharex=False):
    """A grid of n panels, two per row, laid out with room for a legend outside; the spare ones hidden.

    Panels that compare the same quantity share their y-scale (``sharey``), so that a taller
    loop is a larger force.
    """
    cols = min(max(n, 1), 2)
    rows = int(np.ceil(max(n, 1) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6.2 * cols, 4.2 * rows), squeeze=False, sharey=sharey, sharex=sharex,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def first_column(axes) -> list:
    """The panels of the grid's first column (the ones that carry the shared y-axis' label)."""
    cols = 2 if len(axes) > 1 else 1
    return [ax for k, ax in enumerate(axes) if k % cols == 0]


STROKE, WHEEL_FORCE = "stroke [mm] (compression +)", "wheel force [kN]"


def _grouped_panels(items, *, panel, series, draw, panel_title, legend_title, title, xlabel=STROKE, ylabel=WHEEL_FORCE,
                    styles=None):
    """One panel per value of ``panel(item)``, one coloured series per item, sorted by ``series(item)``.

    ``draw(ax, item, colour)`` draws one item and labels its series. The panels share their
    y-scale; one legend for the figure (the series, then ``styles``: which line is the
    measurement and which the model) sits outside the panels.
    """
    groups: dict[float, list] = {}
    for item in items:
        groups.setdefault(float(panel(item)), []).append(item)
    fig, axes = panels(len(groups), sharey=True)
    handles = {}
    for ax, key in zip(axes, sorted(groups)):
        group = sorted(groups[key], key=series)
        for colour, item in zip(colours(len(group)), group):
            draw(ax, item, colour)
        ax.set_title(panel_title(key))
        ax.grid(alpha=0.3)
        ax.set_xlabel(xlabel)
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    for ax in first_column(axes):
        ax.set_ylabel(ylabel)
    legend_outside(fig, list(handles.values()) + list(styles or []), title=legend_title)
    fig.suptitle(title)
    return fig


def _after_first_cycle(run):
    d = run.data
    f = run.meta.get("frequency_Hz") or 0
    return d[d.time_s >= 1.0 / f] if f and "time_s" in d else d


def _loop_panels(runs, *, panel_key, series_key, panel_title, series_label, legend_title, title, models=None):
    """Force against stroke of runs: one panel per value of ``panel_key``, one loop per ``series_key``."""

    def draw(ax, run, colour):
        d = _after_first_cycle(run)
        style = MEASURED if models else {"lw": 0.9}
        ax.plot(d.stroke_mm, d.force_kN, color=colour, label=series_label(run.meta[series_key]), **style)
        if models and run.path.stem in models:
            x, F = models[run.path.stem]
            ax.plot(x, F, color=dark(colour), **MODEL)

    return _grouped_panels(runs, panel=lambda r: r.meta[panel_key], series=lambda r: r.meta[series_key], draw=draw,
                           panel_title=panel_title, legend_title=legend_title, title=title,
                           styles=style_handles(measured="measured (broad, light)", model="model (thin, dark)")
                           if models else None)


def dynamometer_cards(runs, *, title="Dynamometer cards (cf. Fig. 21 of the paper)"):
    """Force against stroke, one panel per oil temperature and one loop per current.

    Parameters
    ----------
    runs : list of isu_bench.rig.runfiles.reader.Run
        Damping runs.
    """
    return _loop_panels(runs, panel_key="temperature_C", series_key="current_A", panel_title=lambda T: f"{T:g} C",
                        series_label=lambda i: f"{i:g} A", legend_title="current", title=title)


def stiffness_loops(runs, *, models=None, title="Stiffness loops (cf. Fig. 22 of the paper)"):
    """Force against stroke of stiffness runs: one panel per main pre-charge, one loop per frequency.

    Parameters
    ----------
    runs : list of isu_bench.rig.runfiles.reader.Run
        Stiffness runs.
    models : dict, optional
        stem -> (stroke_mm, force_kN) of the identified model, drawn dashed over the run.
    """
    return _loop_panels(runs, panel_key="precharge_main_MPa", series_key="frequency_Hz",
                        panel_title=lambda p: f"main pre-charge {p:g} MPa", series_label=lambda f: f"{f:g} Hz",
                        legend_title="frequency", title=title, models=models)


# --- figures from fit.json ------------------------------------------------------------------------
def kN(newtons) -> np.ndarray:
    """fit.json's forces [N] in kN, for the axes of an ISU's figures (None as NaN)."""
    return np.asarray([np.nan if x is None else x for x in newtons], dtype=float) / 1e3


def _card_temperature(fit: dict, card: dict) -> float:
    """A card's oil temperature: its set point, or (a run without one) the fit's bin nearest its measured oil."""
    if card.get("temperature_C") is not None:
        return float(card["temperature_C"])
    measured = next(r["temperature_measured_C"] for r in fit["damper"]["runs"] if r["file"] == card["file"])
    bins = [float(t["temperature_C"]) for t in fit["damper"]["temperatures"]]
    return min(bins, key=lambda T: abs(T - measured))


def card_overlays(fit: dict, *, title="Dynamometer cards: measured and identified model (cf. Fig. 21)"):
    """Force against stroke from fit.json's decimated cards: measured (broad, light) and model (thin, dark)."""

    def draw(ax, c, colour):
        ax.plot(c["stroke_mm"], kN(c["force_N"]), color=colour, label=f"{c['current_A']:g} A", **MEASURED)
        ax.plot(c["stroke_mm"], kN(c["model_N"]), color=dark(colour), **MODEL)

    return _grouped_panels(fit["damper"]["cards"], panel=lambda c: _card_temperature(fit, c),
                           series=lambda c: c["current_A"], draw=draw, panel_title=lambda T: f"{T:g} C",
                           legend_title="control current", title=title,
                           styles=style_handles(measured="measured (broad, light)", model="model (thin, dark)"))


def force_velocity(fit: dict, *, title="Damping force against stroke velocity: measured (dots) and model (lines)"):
    """The card's half difference against stroke velocity, per temperature, one colour per current."""

    def draw(ax, c, colour):
        b = c["binned"]
        ax.plot(b["speed_m_s"], kN(b["force_N_measured"]), "o", color=colour, label=f"{c['current_A']:g} A", **MEASURED_DOTS)
        ax.plot(b["speed_m_s"], kN(b["force_N_model"]), "-", color=dark(colour), **MODEL)

    return _grouped_panels(fit["damper"]["curves"], panel=lambda c: c["temperature_C"], series=lambda c: c["current_A"],
                           draw=draw, panel_title=lambda T: f"{T:g} C", legend_title="control current", title=title,
                           xlabel="stroke velocity [m/s] (compression +)",
                           ylabel="damping + friction force at the wheel [kN]",
                           styles=style_handles(measured="measured (binned)", model="model", dots=True))


def valve_characteristic(fit: dict, table3, *, title="Valve coefficient c_v of Eq. (38) against opening"):
    """Fitted c_v per opening (with 95 % intervals, per temperature when fitted so) and Table 3's flows under Eq. (38)."""
    params = fit["parameters"]
    valve = fit["valve"]
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    if valve.get("source") == "valve runs":
        per_t = [params[n] for n in valve.get("parameters_per_temperature", [])]
        temps = sorted({p["labels"]["temperature_C"] for p in per_t})
        for colour, T in zip(colours(len(temps)), temps):
            pts = sorted((p for p in per_t if p["labels"]["temperature_C"] == T), key=lambda p: p["labels"]["opening_mm"])
            ax.plot([p["labels"]["opening_mm"] for p in pts], [p["value"] * 1e7 for p in pts], "s", ms=4, color=colour,
                    alpha=0.7, label=f"fit at {T:g} C")
        pooled = sorted((params[n] for n in valve["parameters"]), key=lambda p: p["labels"]["opening_mm"])
        x = [p["labels"]["opening_mm"] for p in pooled]
        y = np.array([p["value"] for p in pooled]) * 1e7
        lo = np.array([p["ci95"][0] if p["ci95"] else p["value"] for p in pooled]) * 1e7
        hi = np.array([p["ci95"][1] if p["ci95"] else p["value"] for p in pooled]) * 1e7
        ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt="-", color="black", lw=1.0, capsize=3, label="fit, all temperatures (95 % CI)")
    else:
        ax.plot(valve["openings_mm"], np.array(valve["c_v"]) * 1e7, "-", color="black", label="unit's valve table")
    q = table3.flow_l_min.to_numpy(float) / 60e3
    ax.plot(table3.opening_mm, q / np.sqrt(7e6) * 1e7, "x", ms=8, color="tab:red", label="Table 3 flows under Eq. (38)")
    ax.set_xlabel("valve opening [mm]")
    ax.set_ylabel("c_v [1e-7 m^3/(s Pa^0.5)]")
    ax.grid(alpha=0.3)
    legend_outside(fig, ax.get_legend_handles_labels()[0])
    ax.set_title(title)
    return fig


def parameter_trends(fit: dict, *, title="Damper coefficients against oil temperature (95 % CI) and the viscosity law"):
    """c_w, K_w and c_h against measured oil temperature, with 1.96 stderr bars and the fitted law."""
    laws = fit["damper"]["laws"]
    names = [n for n in ("c_w", "K_w", "c_h") if n in laws]
    fig, axes = plt.subplots(1, len(names), figsize=(4.4 * len(names), 3.8), squeeze=False, layout="constrained")
    for ax, name in zip(axes.ravel(), names):
        law = laws[name]
        T = np.asarray(law["temperature_measured_C"], float)
        v = np.asarray(law["value"], float)
        se = np.asarray([s if s is not None else np.nan for s in law["stderr"]], float)
        scale = 10.0 ** np.floor(np.log10(np.nanmax(np.abs(v))))
        ax.errorbar(T, v / scale, yerr=1.96 * se / scale, fmt="o", color="tab:blue", capsize=3, label="fit per temperature")
        curve = (law.get("law") or {}).get("curve")
        if curve:
            ax.plot(curve["temperature_C"], np.asarray(curve["value"]) / scale, "-", color="tab:orange", lw=1.2,
                    label="viscosity law")
        ax.set_xlabel("oil temperature [C]")
        ax.set_ylabel(f"{name} [{scale:.0e} {law['unit']}]")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    legend_outside(fig, axes.ravel()[0].get_legend_handles_labels()[0])
    fig.suptitle(title)
    return fig


def residual_plots(fit: dict, *, title="Residuals of the damper fit"):
    """Residual against stroke velocity, oil temperature and time, and its autocorrelation."""
    runs = fit["damper"]["residuals"]["runs"]
    r = np.concatenate([np.asarray(x["residual_N"], float) for x in runs])
    v = np.concatenate([np.asarray(x["velocity_mm_s"], float) for x in runs]) / 1e3
    T = np.concatenate([np.asarray(x["temperature_C"], float) for x in runs])
    t = np.concatenate([np.asarray(x["time_s"], float) for x in runs])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
    axes[0, 1].sharey(axes[0, 0])
    axes[1, 0].sharey(axes[0, 0])
    for ax, x, label in ((axes[0, 0], v, "stroke velocity [m/s]"), (axes[0, 1], T, "oil temperature [C]"),
                         (axes[1, 0], t, "time in run [s]")):
        ax.plot(x, r, ".", ms=1.5, alpha=0.4, color="tab:blue")
        ax.axhline(0, color="black", lw=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("residual [N]")
        ax.grid(alpha=0.3)
    ac = fit["damper"].get("autocorrelation")
    ax = axes[1, 1]
    if ac:
        ax.bar(ac["lags"], ac["acf"], width=0.8, color="tab:blue")
        ax.axhspan(-ac["band95"], ac["band95"], color="tab:orange", alpha=0.3, label="95 % band of white noise")
        ax.set_xlabel("lag [samples]")
        ax.set_ylabel("autocorrelation")
        ax.legend(fontsize=8, loc="upper right")  # above the bars: they fall from 1 at lag 0
        ax.grid(alpha=0.3)
    else:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig


def correlation_matrix(fit: dict, *, title="Correlation of the estimated parameters"):
    """The damper fit's correlation matrix as a heat map, |rho| > 0.9 outlined."""
    corr = fit["damper"]["correlation"]
    names, m = corr["parameters"], np.asarray(corr["matrix"], float)
    fig, ax = plt.subplots(figsize=(0.45 * len(names) + 3, 0.45 * len(names) + 2), layout="constrained")
    im = ax.imshow(m, cmap="RdBu_r", vmin=-1, vmax=1)
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            if i != j and abs(m[i, j]) > 0.9:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="black", lw=1.5))
    fig.colorbar(im, ax=ax, shrink=0.8, label="rho")
    ax.set_title(title)
    return fig


# --- the gas spring (stiffness runs) -------------------------------------------------------------
def polytropic_index(fit: dict, *, title="Polytropic index against excitation frequency (95 % CI) and the fitted law"):
    """m per pre-charge and frequency with 1.96 stderr bars, and the law m(f) with its 95 % band."""
    law = fit["spring"]["law"]
    points = law["points"]
    if not points:
        raise ValueError("no m with a standard error to draw")
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    pres = sorted({p["precharge_main_MPa"] for p in points})
    for colour, pm in zip(colours(len(pres)), pres):
        mine = [p for p in points if p["precharge_main_MPa"] == pm]
        ax.errorbar([p["frequency_Hz"] for p in mine], [p["m"] for p in mine], yerr=[1.96 * p["stderr"] for p in mine],
                    fmt="o", ms=4, capsize=3, color=colour, label=f"{pm:g} MPa")
    curve = law.get("curve")
    if curve:
        f, m = np.asarray(curve["frequency_Hz"], float), np.asarray(curve["m"], float)
        gamma, tau = (fit["parameters"][n]["value"] for n in law["parameters"])
        ax.plot(f, m, "-", color="black", lw=1.2, label=f"law: gamma {gamma:.4g}, tau {tau:.4g} s")
        if curve.get("stderr"):
            se = np.asarray(curve["stderr"], float)
            ax.fill_between(f, m - 1.96 * se, m + 1.96 * se, color="black", alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_xlabel("excitation frequency [Hz]")
    ax.set_ylabel("polytropic index m [-]")
    ax.grid(alpha=0.3, which="both")
    legend_outside(fig, ax.get_legend_handles_labels()[0], title="main pre-charge")
    ax.set_title(title)
    return fig


def spring_stiffness(fit: dict, *, title="Wheel stiffness of the identified gas spring, Eq. (30)"):
    """Eq. (30)'s wheel stiffness against stroke: one panel per main pre-charge, one line per frequency."""

    def draw(ax, c, colour):
        ax.plot(c["stroke_mm"], c["stiffness_N_mm"], lw=1.0, color=colour, label=f"{c['frequency_Hz']:g} Hz")

    return _grouped_panels(fit["spring"]["curves"], panel=lambda c: c["precharge_main_MPa"],
                           series=lambda c: c["frequency_Hz"], draw=draw,
                           panel_title=lambda p: f"main pre-charge {p:g} MPa", legend_title="frequency", title=title,
                           ylabel="wheel stiffness [N/mm]")
