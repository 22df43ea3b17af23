"""The report of a Monte-Carlo study (``isu rig study``): quantiles per output and the Sobol' indices as a chart.

Rendered from the study's own files (``quantiles.csv``, ``sensitivity.csv``, ``study.json``),
never from live objects: ``index.html`` (one file, the chart embedded) and ``report.md`` beside
``sensitivity.png``.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.reports.figures import colours, plt, save
from isu_bench.reports.render import render_html, render_markdown


def sensitivity_figure(sensitivity: pd.DataFrame):
    """Total (bars) and first-order (dark ticks) Sobol' index of each output to each parameter, with 95 % intervals."""
    outputs = list(dict.fromkeys(sensitivity["output"]))
    params = list(dict.fromkeys(sensitivity["parameter"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(outputs) * len(params) + 2), 4.2))
    width = 0.8 / len(params)
    x = np.arange(len(outputs))
    for j, (p, colour) in enumerate(zip(params, colours(len(params)))):
        rows = sensitivity[sensitivity["parameter"] == p].set_index("output").loc[outputs]
        at = x - 0.4 + (j + 0.5) * width
        ax.bar(at, rows["ST"], width * 0.9, yerr=rows["ST_conf"], color=colour, label=f"{p}: total", capsize=2)
        ax.errorbar(at, rows["S1"], yerr=rows["S1_conf"], fmt="_", color="black", markersize=10, capsize=0,
                    label="first order" if j == 0 else None)
    ax.set_xticks(x, [o.replace("[", "\n[") for o in outputs], fontsize=7)
    ax.set_ylabel("Sobol' index (share of the output's variance)")
    ax.set_ylim(0, 1.1)
    ax.set_title("Which tolerance matters most: variance-based sensitivity")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def dominant_parameters(sensitivity: pd.DataFrame) -> dict:
    """Per output, the parameter that matters most: the largest total index ST, when its 95 % interval lies
    above the runner-up's; where the intervals overlap the design has too few samples to rank them, and the
    cell says so (the two named) rather than crowning one."""
    out = {}
    for output, rows in sensitivity.groupby("output", sort=False):
        rows = rows.sort_values("ST", ascending=False)
        first = rows.iloc[0]
        if len(rows) > 1:
            second = rows.iloc[1]
            if first["ST"] - first["ST_conf"] <= second["ST"] + second["ST_conf"]:
                out[output] = (f"not resolved: {first['parameter']} or {second['parameter']} "
                               "(their 95 % intervals overlap; raise samples)")
                continue
        out[output] = first["parameter"]
    return out


def write_study_report(folder: Path) -> tuple[Path, Path]:
    """``index.html`` and ``report.md`` of the study in ``folder`` (from its files); returns their paths."""
    from isu_bench.rig.fileio import write_text

    folder = Path(folder)
    study = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    quantiles = pd.read_csv(folder / "quantiles.csv")
    sensitivity = pd.read_csv(folder / "sensitivity.csv")
    png = save(sensitivity_figure(sensitivity), folder / "sensitivity.png")
    context = {"title": f"Monte-Carlo study: {study['name']}", "study": study,
               "quantiles": quantiles.to_dict(orient="records"), "sensitivity": sensitivity.to_dict(orient="records"),
               "dominant": dominant_parameters(sensitivity),
               "chart": base64.b64encode(png).decode("ascii")}
    html, md = folder / "index.html", folder / "report.md"
    write_text(html, render_html(context, "study"))
    write_text(md, render_markdown(context, "study"))
    return html, md


__all__ = ["dominant_parameters", "sensitivity_figure", "write_study_report"]
