"""The report of a damper fitted with a dynamic model (lag, maxwell, bouc-wen, spencer): its loops, not a curve.

Everything is drawn from fit.json's ``dynamic`` damper section:

- the loops of every run, measured and model, force against stroke and against velocity (each
  run's mean steady cycle; the model's free run, never corrected by the measured force): where
  the model's loop (thin, dark) lies on the measured one (broad, light) the state follows the
  damper; a model loop narrower than the measured one misses part of its lag or hysteresis;
- the backbone per current (the static force-velocity law inside the model plus the friction),
  with its 95 % band: what a dyno sheet's curve would be without the compliance or the
  hysteresis;
- the model's own parameters per current (lag, series stiffness, Bouc-Wen parameters) with their
  95 % intervals at the fitted currents and, for a law of the current, the law's curve and band;
- the held-out runs' free-run scores, per run and pooled;
- the residuals against speed and stroke and their autocorrelation, the conditioning, the
  provenance, as the other damper reports have them.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.tables.writer import natural_key
from isu_bench.reports import figures_damper
from isu_bench.reports.damper import manifest_rows, signals
from isu_bench.reports.figures import MEASURED, MODEL, colours, dark, first_column, legend_outside, panels, plt, style_handles

FORCE = "force [N] (compression +)"


def _key(item) -> tuple:
    return (natural_key(item.get("setting") or ""), item.get("current_A") is None, item.get("current_A") or 0.0)


def _panel_label(item) -> str:
    parts = [item.get("setting") or ""]
    if item.get("current_A") is not None:
        parts.append(f"{item['current_A']:g} A")
    return ", ".join(p for p in parts if p) or "every run"


def loops(fit: dict, *, against: str = "stroke"):
    """Per setting and current one panel: every run's mean steady cycle, measured and model, against stroke or speed."""
    by: dict = {}
    for loop in sorted(fit["damper"]["loops"], key=_key):
        by.setdefault(_panel_label(loop), []).append(loop)
    if not by:
        raise ValueError("no run with whole steady cycles to draw a loop of")
    fig, axes = panels(len(by), sharey=False)
    handles = {}
    for ax, (label, group) in zip(axes, by.items()):
        for colour, loop in zip(colours(len(group)), group):
            x = np.asarray(loop["stroke_mm"] if against == "stroke" else loop["speed_m_s"], float)
            F, model = np.asarray(loop["force_N"], float), np.asarray(loop["model_N"], float)
            x, F, model = (np.r_[a, a[:1]] for a in (x, F, model))  # close the loop
            line, = ax.plot(x, F, color=colour, label=loop["file"], **MEASURED)
            ax.plot(x, model, color=dark(colour), **MODEL)
            handles.setdefault(loop["file"], line)
        ax.axhline(0, color="black", lw=0.5)
        ax.axvline(0, color="black", lw=0.5)
        ax.set_title(label)
        ax.set_xlabel("stroke from its zero [mm] (compression +)" if against == "stroke"
                      else "stroke velocity [m/s] (compression +)")
        ax.grid(alpha=0.3)
    for ax in first_column(axes):
        ax.set_ylabel(FORCE)
    run_handles = list(handles.values())
    if len(run_handles) > 12:
        run_handles = []  # the panels' titles name them; a legend of every run covers the figure
    legend_outside(fig, run_handles + style_handles(measured="measured mean cycle", model="model, free run"),
                   title="run")
    fig.suptitle(f"Loops of every run, force against {'stroke' if against == 'stroke' else 'velocity'}: measured and "
                 f"the {fit['damper']['model']} model")
    return fig


def backbones(fit: dict):
    """Per setting and temperature: the backbone plus friction per current, its 95 % band."""
    curves = fit["damper"]["backbones"]
    if not curves:
        raise ValueError(f"the {fit['damper']['model']} model has no backbone curve")
    by: dict = {}
    for c in curves:
        by.setdefault(c["group"] or "", []).append(c)
    fig, axes = panels(len(by), sharey=True)
    for ax, key in zip(axes, sorted(by, key=natural_key)):
        group = sorted(by[key], key=_key)
        for colour, c in zip(colours(len(group)), group):
            v, F, se = (np.asarray(c[k], float) for k in ("speed_m_s", "force_N", "force_stderr_N"))
            label = "one current" if c["current_A"] is None else f"{c['current_A']:g} A"
            ax.fill_between(v, F - 1.96 * se, F + 1.96 * se, color=colour, alpha=0.25, lw=0)
            ax.plot(v, F, color=dark(colour), label=label, **MODEL)
        ax.axhline(0, color="black", lw=0.5)
        ax.axvline(0, color="black", lw=0.5)
        ax.set_title(key or "every run")
        ax.set_xlabel("stroke velocity [m/s] (compression +)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="current", title_fontsize=8)
    for ax in first_column(axes):
        ax.set_ylabel("backbone plus friction [N]")
    fig.suptitle("The backbone inside the model per current (95 % band): the curve without the state")
    return fig


def laws(fit: dict):
    """The model's own parameters (not the backbone's) against the current: fitted nodes (95 %) and their laws."""
    rows = [r for r in fit["damper"]["laws_by_current"] if r["symbol"] in own_symbols(fit)]
    rows = [r for r in rows if any(n["current_A"] is not None for n in r["nodes"])]
    if not rows:
        raise ValueError("the runs state no control current")
    symbols = list(dict.fromkeys(r["symbol"] for r in rows))
    fig, axes = plt.subplots(1, len(symbols), figsize=(4.2 * len(symbols), 3.6), squeeze=False, layout="constrained")
    groups = sorted({r["group"] for r in rows}, key=natural_key)
    for ax, symbol in zip(axes[0], symbols):
        for colour, g in zip(colours(len(groups)), groups):
            for r in (r for r in rows if r["symbol"] == symbol and r["group"] == g):
                I = np.array([n["current_A"] for n in r["nodes"]], float)
                v = np.array([np.nan if n["value"] is None else n["value"] for n in r["nodes"]], float)
                se = np.array([0.0 if n["stderr"] is None else n["stderr"] for n in r["nodes"]], float)
                ax.errorbar(I, v, yerr=1.96 * se, fmt="o", ms=4, color=colour, label=f"{g or 'fitted'} ({r['law']})")
                if r["current_A"]:
                    grid, value, band = (np.asarray(r[k], float) for k in ("current_A", "value", "stderr"))
                    ax.fill_between(grid, value - 1.96 * band, value + 1.96 * band, color=colour, alpha=0.2, lw=0)
                    ax.plot(grid, value, color=dark(colour), **MODEL)
                ax.set_ylabel(f"{symbol} [{r['unit']}]")
        ax.set_xlabel("control current [A]")
        ax.set_title(symbol)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("The model's parameters per current: fitted values (95 % intervals) and their laws")
    return fig


def own_symbols(fit: dict) -> set:
    """The dynamic model's own parameters and the hysteresis's (not the backbone's, not F_0 and k)."""
    declared = {p["symbol"] for p in fit["method"]["damper"]["parameters"]}  # the entry's own and the common ones
    return declared - {"F_0", "k", "F_c"}


def figures(fit: dict, add, fit_path) -> list[str]:
    """Draw the dynamic report's figures with ``add(name, caption, make)``; what was not drawn."""
    add("loops_stroke", "Each run's mean steady cycle, force against stroke: measured (broad, light) and the model's "
        "free run (thin, dark), one panel per setting and current.", lambda: loops(fit, against="stroke"))
    add("loops_velocity", "The same loops against stroke velocity: a static curve is one line here; the loop's opening "
        "is the lag or hysteresis the state carries.", lambda: loops(fit, against="velocity"))
    if fit["damper"]["backbones"]:
        add("backbones", "The backbone per current (the model's static force-velocity law plus the friction), with its "
            "95 % band from the parameters' covariance through their laws.", lambda: backbones(fit))
    if any(n["current_A"] is not None for r in fit["damper"]["laws_by_current"] for n in r["nodes"]):
        add("laws", "The model's own parameters against the control current: the fitted values with 95 % intervals and, "
            "for a law of the current, its curve and band.", lambda: laws(fit))
    drawn, missing = signals(fit, fit_path)
    if drawn:
        add("conditioning", "Each run's stroke as recorded and the steady window the fit kept (shaded).",
            lambda: figures_damper.conditioning_signals(drawn))
    add("residuals", "Free-run residuals against stroke velocity and stroke, and their autocorrelation.",
        lambda: figures_damper.residuals(fit))
    return missing


def tiles(fit: dict, quality: dict) -> list[dict]:
    damper, models = fit["damper"], fit.get("models") or []
    a = damper["adequacy"]
    out = [{"label": "Damper model", "value": damper["model"],
            "detail": f"free run: R^2 {a['r2']:.4f}, NRMSE {a['nrmse_pct']:.3g} %, lag-1 autocorrelation "
                      f"{a['lag1_autocorrelation']:.2f}", "class": "bad" if a.get("warnings") else "ok"}]
    static = [s for s in damper["static"] if s.get("nrmse_pct") is not None]
    if static:
        worst = max(s["nrmse_pct"] for s in static)
        out.append({"label": "Static curve alone", "value": f"NRMSE {worst:.3g} %",
                    "detail": f"the {damper['backbone']} backbone fitted without the state (worst group and current)",
                    "class": ""})
    fitted = [m for m in models if not m.get("failed")]
    if len(fitted) > 1:
        chosen = next(m for m in fitted if m["chosen"])
        out.append({"label": "Models compared", "value": f"{len(fitted)}",
                    "detail": f"kept {chosen['name']} (BIC, and the dynamic margin over the static choice)", "class": ""})
    held = damper.get("validation")
    if held:
        p = held["pooled"]
        out.append({"label": "Held-out runs", "value": f"NRMSE {p['nrmse_pct']:.3g} %" if p["nrmse_pct"] is not None
                    else "not finite", "detail": f"{len(held['runs'])} run(s) predicted free-run",
                    "class": "ok" if p["nrmse_pct"] is not None else "bad"})
    runs = (fit.get("conditioning") or {}).get("runs", [])
    out.append({"label": "Conditioning", "value": f"{sum(r['window']['cycles'] for r in runs)} cycles",
                "detail": f"steady cycles kept from {len(runs)} run(s)", "class": ""})
    out.append({"label": "Data quality", "value": f"{len(quality['incomplete'])} incomplete",
                "detail": f"{len(runs)} run(s) read", "class": "ok" if not quality["incomplete"] else "bad"})
    return out


def parameter_table(fit: dict) -> list[dict]:
    """Per group, current and parameter: its law, value and 95 % interval (fitted nodes), for the report's table."""
    rows = []
    for r in fit["damper"]["laws_by_current"]:
        for n in r["nodes"]:
            rows.append({"group": r["group"] or "every run", "symbol": r["symbol"], "law": r["law"],
                         "current_A": n["current_A"], "value": n["value"], "stderr": n["stderr"], "unit": r["unit"],
                         "name": n["parameter"]})
    return rows


def context(fit: dict, quality: dict) -> dict:
    """What the dynamic templates read besides the figures."""
    damper = fit["damper"]
    return {"tiles": tiles(fit, quality), "parameters": parameter_table(fit), "manifest": manifest_rows(fit),
            "scores": damper["scores"], "validation": damper.get("validation"), "fixed": damper["fixed"],
            "groups": damper["groups"]}
