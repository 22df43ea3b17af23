"""The dyno sheet's tables (peak forces, force-velocity, loop energy) and a generic model's parameters.

From fit.json's ``characterisation`` (:mod:`isu_bench.identify.characterize`, no model) and, for a generic
damper model, its ``damper`` section: one row per setting and temperature with every parameter
and its standard error. Nothing is refitted.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from isu_bench.identify.tables.writer import Tables, markdown_table, natural_key

TITLES = {
    "peak_force": ("Peak forces", "The force at peak velocity per file and direction, averaged over the steady cycles "
                   "(compression positive; the gas force is in it, as the load cell reads it), with its spread over "
                   "the cycles."),
    "force_velocity": ("Force against velocity", "The force averaged in velocity bins over every steady sample of a "
                       "setting's files in a temperature bin, per direction: the mean of the two halves of the stroke "
                       "that reach the speed (approaching its centre and leaving it), so that the loop's stiffness and "
                       "lag cancel; cycles: the steady cycles that pass the bin on both halves (a bin one half alone "
                       "reaches is left out); force_stderr_n: the standard error of the force."),
    "peak_force_temperature": ("Peak force against temperature", "For each file whose oil temperature sweeps during "
                               "the test: the force at peak velocity of every steady half-cycle against its cycle's "
                               "temperature, and the slope of the straight line through them with its standard error."),
    "loop_energy": ("Energy per cycle", "The energy each steady cycle dissipates (the loop area of force against "
                    "stroke) and its mean power."),
}
FORMATS = {
    "temperature_C": "{:.1f}", "frequency_hz": "{:.4g}", "peak_velocity_m_s": "{:.4f}", "peak_force_n": "{:.1f}",
    "peak_force_std_n": "{:.2f}", "velocity_m_s": "{:.4f}", "force_n": "{:.1f}", "force_std_n": "{:.1f}",
    "start_s": "{:.3f}", "end_s": "{:.3f}", "energy_j": "{:.3f}", "power_w": "{:.2f}", "force_stderr_n": "{:.1f}",
    "temperature_from_C": "{:.1f}", "temperature_to_C": "{:.1f}", "slope_n_per_k": "{:.2f}", "slope_stderr_n_per_k": "{:.2f}",
}


def characterisation_frames(fit: dict) -> dict:
    """fit.json's characterisation as DataFrames (empty dict without one)."""
    c = fit.get("characterisation") or {}
    return {name: pd.DataFrame(columns) for name, columns in c.items()}


def dyno_tables(fit: dict, tables: Tables) -> None:
    """Add peak_force, force_velocity and loop_energy (frames and Markdown) from fit.json."""
    for name, frame in characterisation_frames(fit).items():
        tables.frames[name] = frame
        title, text = TITLES[name]
        shown = frame
        if name == "loop_energy" and len(frame) > 60:  # the CSV has every cycle; the page a summary per file
            shown = (frame.groupby(["file", "setting"], sort=False)
                     .agg(cycles=("cycle", "size"), temperature_C=("temperature_C", "median"),
                          energy_j=("energy_j", "mean"), power_w=("power_w", "mean")).reset_index())
            text += " Per file: the mean over its cycles (loop_energy.csv has every cycle)."
        if name == "peak_force_temperature":  # the CSV has every half-cycle; the page the line per file and direction
            shown = (frame.groupby(["file", "setting", "direction"], sort=False)
                     .agg(cycles=("cycle", "size"), temperature_from_C=("temperature_C", "min"),
                          temperature_to_C=("temperature_C", "max"), peak_force_n=("peak_force_n", "mean"),
                          slope_n_per_k=("slope_n_per_k", "first"),
                          slope_stderr_n_per_k=("slope_stderr_n_per_k", "first")).reset_index())
            text += " Per file and direction: the line (peak_force_temperature.csv has every half-cycle)."
        tables.markdown[name] = f"# {title}\n\n{text}\n\n{markdown_table(shown, FORMATS)}\n"


def model_parameter_frame(fit: dict) -> pd.DataFrame:
    """A generic model's parameters: one row per setting and temperature bin, value and standard error per symbol."""
    damper, params = fit["damper"], fit["parameters"]
    rows = []
    groups = sorted(damper["groups"], key=lambda g: (natural_key(g["setting"] or ""), g["temperature_C"] is None,
                                                     g["temperature_C"] or 0.0))
    for g in groups:
        row = {"setting": g["setting"] or "one setting", "temperature_C": g["temperature_C"],
               "temperature_measured_C": g["temperature_measured_C"], "runs": len(g["runs"]),
               "r2": g["statistics"]["r2"]}
        for name in g["parameters"]:
            p = params[name]
            row[p["symbol"]] = p["value"]
            row[f"{p['symbol']}_stderr"] = np.nan if p["stderr"] is None else p["stderr"]
        rows.append(row)
    return pd.DataFrame(rows)


def model_tables(fit: dict, tables: Tables) -> None:
    """Add ``model`` (frame and Markdown): the generic damper model's parameters per setting and temperature."""
    damper = fit["damper"]
    frame = model_parameter_frame(fit)
    tables.frames["model"] = frame
    equation = fit["method"]["damper"]["equation"]
    fmt = {c: "{:.4g}" for c in frame.columns if c not in ("setting", "runs")}
    fmt["r2"] = "{:.5f}"
    units = {p["symbol"]: p["unit"] for p in fit["parameters"].values()}
    described = {p["symbol"]: p.get("description") or "" for p in (fit["method"].get("damper") or {}).get("parameters", [])}
    headings = {"temperature_C": "oil temperature bin [C]", "temperature_measured_C": "oil measured [C]"}
    for symbol, unit in units.items():
        u = "dimensionless" if unit in ("1", "") else unit
        headings[symbol] = f"{symbol} [{u}]"
        headings[f"{symbol}_stderr"] = f"standard error of {symbol} [{u}]"
    legend = "; ".join(f"{s}: {described[s]}" for s in units if s in frame.columns and described.get(s))
    tables.markdown["model"] = (
        f"# The {damper['model']} model per setting and temperature\n\n{equation}\n\n{legend}. Standard errors: "
        f"{damper['statistics']['covariance']}.\n\n{markdown_table(frame, fmt, headings)}\n"
    )
