"""The batch summary of an archive's fit: one row per setting and temperature bin.

What a test lab reads first of a whole archive: for each group of runs that share one set of
parameters (a setting and a temperature bin), the model kept (``--model auto``'s choice),
how well it describes that group's samples (R^2, NRMSE), the largest peak forces the
characterisation measured there (compression and rebound, at the highest peak speed of the
group's files), and the law's coefficients (its parameters per direction and the friction; the
constant force and the stiffness, which belong to the bench more than to the damper, are in
the model table with every standard error). Made from fit.json alone: ``summary.csv``,
``summary.parquet`` and ``summary.md`` of ``isu identify tables``, and the report's table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from isu_bench.identify.tables.writer import Tables, markdown_table, natural_key

BENCH_SYMBOLS = ("F_0", "k")  # the model table's, not the summary's


def summary_frame(fit: dict) -> pd.DataFrame:
    """One row per group of the damper fit (see the module notes)."""
    damper, params = fit["damper"], fit["parameters"]
    peaks = pd.DataFrame((fit.get("characterisation") or {}).get("peak_force") or {})
    groups = sorted(damper["groups"], key=lambda g: (natural_key(g.get("setting") or ""), g.get("temperature_C") is None,
                                                     g.get("temperature_C") or 0.0))
    rows = []
    for g in groups:
        stats = g.get("statistics") or {}
        T = g.get("temperature_C")
        row = {"setting": g.get("setting") or "one setting", "temperature_C": np.nan if T is None else float(T),
               "runs": len(g.get("runs") or ()), "model": damper["model"], "r2": stats.get("r2"),
               "nrmse_pct": stats.get("nrmse_pct")}
        for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
            mine = peaks[peaks["file"].isin(g.get("runs") or ()) & (peaks["direction"] == direction)] if len(peaks) else peaks
            if len(mine):
                top = mine.loc[(sign * mine["peak_velocity_m_s"]).idxmax()]
                row[f"peak_{direction}_n"] = float(top["peak_force_n"])
                row[f"peak_{direction}_velocity_m_s"] = float(top["peak_velocity_m_s"])
            else:
                row[f"peak_{direction}_n"] = row[f"peak_{direction}_velocity_m_s"] = np.nan
        for name in g.get("parameters") or ():
            p = params.get(name) if isinstance(name, str) else None
            if isinstance(p, dict) and p.get("symbol") not in BENCH_SYMBOLS:
                row[p["symbol"]] = p["value"]
        rows.append(row)
    return pd.DataFrame(rows)


def summary_headings(fit: dict) -> dict:
    """Column -> its heading in words and units, for the Markdown table and the report's."""
    units = {p["symbol"]: p["unit"] for p in fit["parameters"].values()}
    headings = {"temperature_C": "oil temperature bin [C]", "r2": "R^2", "nrmse_pct": "NRMSE [%]",
                "peak_compression_n": "peak force, compression [N]", "peak_compression_velocity_m_s": "at [m/s]",
                "peak_rebound_n": "peak force, rebound [N]", "peak_rebound_velocity_m_s": "at [m/s]"}
    headings.update({s: f"{s} [{'dimensionless' if u in ('1', '') else u}]" for s, u in units.items()})
    return headings


def summary_tables(fit: dict, tables: Tables) -> None:
    """Add ``summary`` (frame and Markdown) where the damper fit has groups; else say why not."""
    damper = fit.get("damper") or {}
    if not damper.get("groups"):
        tables.skipped["summary"] = ("fit.json holds no damper fit per setting and temperature" if not damper else
                                     f"the {damper.get('model')} model's parameters are not per setting and temperature")
        return
    frame = summary_frame(fit)
    tables.frames["summary"] = frame
    headings = summary_headings(fit)
    fmt = {c: "{:.4g}" for c in frame.columns if c not in ("setting", "runs", "model")}
    fmt.update({"r2": "{:.5f}", "nrmse_pct": "{:.3f}", "peak_compression_n": "{:+.1f}", "peak_rebound_n": "{:+.1f}"})
    tables.markdown["summary"] = (
        f"# Batch summary: one row per setting and temperature\n\nThe {damper['model']} model per group; peak forces "
        f"measured (the characterisation's, at each group's highest peak speed); the law's coefficients (the constant "
        f"force and the stiffness, with every standard error, are in the model table).\n\n"
        f"{markdown_table(frame, fmt, headings)}\n")


__all__ = ["summary_frame", "summary_headings", "summary_tables"]
