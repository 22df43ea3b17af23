"""The report of a damper that was fitted with a generic model: what a dyno engineer reads first.

It is about the bench that was tested, not the paper: its name (``--name``, else the unit's),
the model kept and the models compared, the force-velocity curve with the binned measurements,
the mean steady cycle of every run, the dyno sheet's peak forces, what conditioning did to each
file, the residuals, and the provenance. Everything comes from fit.json; the runs' raw signals
(the stroke over time with the steady window) are read again through the column mapping and the
conditions fit.json recorded, so a bench's own CSV is drawn without mapping it again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from isu_bench.identify.io.conditioning import base_path
from isu_bench.identify.io.fitfile import locate_input
from isu_bench.identify.io.manifest import plan_from_record
from isu_bench.identify.io.records import load_records, unit_for_runs
from isu_bench.identify.tables.writer import natural_key
from isu_bench.reports import figures_damper
from isu_bench.reports.quantities import shorten
from isu_bench.rig.errors import IsuError


def signals(fit: dict, fit_path) -> tuple[list[dict], list[str]]:
    """The stroke over time of each conditioned run, read as the fit read it, and why any is not drawn.

    The files are read again through the reading plan fit.json records (the column mapping, each
    file's conditions and parts, a manifest's values). A part of a file cut on reading is drawn
    from its part; one the conditioning cut (between gaps, or one steady stretch of several) from
    the whole record it was cut from, with the part's window.
    """
    reading = fit.get("reading") or {}
    kind = (fit.get("context") or {}).get("kind")
    inputs = {i["path"]: i for i in (fit.get("provenance") or {}).get("inputs", [])}
    found = {p: locate_input(i, fit_path) for p, i in inputs.items()}
    located = {p: where for p, (where, _) in found.items()}
    unfound = {Path(p).name: why for p, (where, why) in found.items() if where is None}
    plan = plan_from_record(reading, lambda p: located.get(p))
    records, failed = {}, {}
    for entry in plan:
        try:
            unit = unit_for_runs([entry.path], None if kind == "isu" else "none")
            read = load_records(unit=unit, plan=[entry])
        except (IsuError, TypeError) as exc:
            failed[entry.path.name] = str(exc)
            continue
        for record in read:
            records[record.path.name] = record
    out, missing = [], []
    for c in (fit.get("conditioning") or {}).get("runs", []):
        name = c["file"]
        record = next((records[n] for n in sorted(records, key=len, reverse=True) if name == n or name.startswith(n + "[")),
                      None)
        base = base_path(Path(c["path"])).name
        if record is None:
            why = (failed.get(base) or failed.get(name.split("[", 1)[0]) or unfound.get(base)
                   or "the fit lists no such input")
            missing.append(f"{name}: not drawn from its file ({why})")
            continue
        t = record.data["time"]
        out.append({"file": name, "time_s": t - t[0], "stroke_mm": record.data["stroke"] * 1e3,
                    "window": (c["window"]["start_s"], c["window"]["end_s"])})
    return out, missing


def manifest_rows(fit: dict) -> list[dict]:
    """The manifests' rows fit.json records (a manifest's, or the values the files' names gave), for the report's table."""
    rows = []
    for m in (fit.get("reading") or {}).get("manifests", []):
        for r in m["rows"]:
            rows.append({"source": m["source"] if m["kind"] == "manifest" else f"--from-name {m['source']}",
                         "file": r["file"], "part": r["part"],
                         "values": "; ".join(f"{k} {', '.join(v)}" for k, v in r["values"].items())})
    return rows


def tiles(fit: dict, quality: dict) -> list[dict]:
    damper, models = fit["damper"], fit.get("models") or []
    a = damper["adequacy"]
    poor = bool(a.get("warnings"))
    out = [{
        "label": "Damper model", "value": damper["model"],
        "detail": f"R^2 {a['r2']:.4f}, NRMSE {a['nrmse_pct']:.3g} %, lag-1 autocorrelation {a['lag1_autocorrelation']:.2f}",
        "class": "bad" if poor else "ok",
    }]
    fitted = [m for m in models if not m.get("failed")]
    if len(fitted) > 1:
        chosen = next(m for m in fitted if m["chosen"])
        rivals = sorted((m for m in fitted if not m["chosen"]), key=lambda m: m["bic"])
        out.append({"label": "Models compared", "value": f"{len(fitted)}",
                    "detail": f"kept {chosen['name']} by BIC; next {rivals[0]['name']} (BIC +{rivals[0]['bic'] - chosen['bic']:,.0f}, "
                              f"R^2 {rivals[0]['r2']:.4f})", "class": ""})
    peak = (fit.get("characterisation") or {}).get("peak_force")
    if peak and peak["peak_force_n"]:
        F = np.asarray(peak["peak_force_n"], float)
        v = np.asarray(peak["peak_velocity_m_s"], float)
        out.append({"label": "Peak force", "value": f"{F.max():+.0f} / {F.min():+.0f} N",
                    "detail": f"compression / rebound, at {v[np.argmax(F)]:+.3f} / {v[np.argmin(F)]:+.3f} m/s", "class": ""})
    runs = (fit.get("conditioning") or {}).get("runs", [])
    flipped = sum(1 for r in runs if r["flips"])
    out.append({"label": "Conditioning", "value": f"{sum(r['window']['cycles'] for r in runs)} cycles",
                "detail": f"steady cycles kept from {len(runs)} run(s); {flipped} with a sign flipped", "class": ""})
    settings = sorted({g["setting"] or "one setting" for g in damper["groups"]}, key=natural_key)
    temps = sorted({g["temperature_C"] for g in damper["groups"] if g["temperature_C"] is not None})
    out.append({"label": "Settings and temperatures", "value": f"{len(settings)} x {max(len(temps), 1)}",
                "detail": shorten(settings) + (f"; {temps[0]:g} to {temps[-1]:g} C" if temps else "; no temperature column"),
                "class": ""})
    out.append({"label": "Data quality", "value": f"{len(quality['incomplete'])} incomplete",
                "detail": f"{len(runs)} run(s) read", "class": "ok" if not quality["incomplete"] else "bad"})
    return out


def figures(fit: dict, add, fit_path) -> list[str]:
    """Draw the damper report's figures with ``add(name, caption, make)``; returns the notes of what was not drawn."""
    add("force_velocity", "Force against velocity per setting and temperature: the model (line, 95 % band) and the "
        "measured force minus the fitted F_0 and k x, averaged in velocity bins (dots, +-1 standard deviation).",
        lambda: figures_damper.force_velocity(fit))
    add("cards", "The mean steady cycle of each run (the cycles averaged by phase), its spread over the cycles "
        "(shaded) and the model (dashed).", lambda: figures_damper.mean_cycles(fit))
    if fit.get("characterisation"):
        add("peak_forces", "Peak force against peak velocity per file, compression and rebound (the dyno sheet, no "
            "model), +-1 standard deviation over the steady cycles.", lambda: figures_damper.peak_forces(fit))
    drawn, missing = signals(fit, fit_path)
    if drawn:
        add("conditioning", "Each run's stroke as recorded, read through the column mapping fit.json records, and the "
            "steady window the fit kept (shaded): the ramp-up and the coast-down are left out.",
            lambda: figures_damper.conditioning_signals(drawn))
    add("residuals", "Residuals against stroke velocity and stroke, and their autocorrelation.",
        lambda: figures_damper.residuals(fit))
    return missing
