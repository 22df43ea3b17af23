"""Build the identification report: figures, context, HTML and Markdown (``isu report``).

The report reads fit.json, the run files and the paper's tables; it never refits. Every
number it shows comes from those: the tables through :func:`isu_bench.identify.tables.build_tables`,
the paper's consistency through :mod:`isu_bench.reports.consistency`, the data quality from the runs'
sidecars.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field
from pathlib import Path


from isu_bench.identify.io.fitfile import locate_input, read_fit
from isu_bench.identify.tables import build_tables
from isu_bench.identify.tables.summary import summary_headings
from isu_bench.identify.tables.writer import natural_key
from isu_bench.reports import consistency, damper, dynamic, figures, quantities
from isu_bench.reports.render import render_html, render_markdown
from isu_bench.rig import paper
from isu_bench.rig.errors import DataError, RunFileError
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.fileio import write_text
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles.reader import read_run


@dataclass
class Report:
    """What :func:`build_report` wrote."""

    directory: Path
    html: Path
    markdown: Path
    figures: dict = field(default_factory=dict)  # name -> PNG path
    warnings: list = field(default_factory=list)


def _runs_from(paths, fit: dict, fit_path: Path):
    """The runs to draw (the folders given, else the fit's inputs where they still exist) and why any were left out.

    A run that is not in the run format (a bench's own CSV fitted through ``--column``)
    cannot be drawn from its file; the report then draws it from fit.json's decimated cards.
    """
    runs, skipped = [], []
    if paths:
        files = run_paths(paths)
    else:
        files = []
        for entry in fit["provenance"]["inputs"]:
            found, why = locate_input(entry, fit_path)
            if found is not None:
                files.append(found)
            elif "outside" in why:
                skipped.append(f"{Path(entry['path']).name} is not drawn from its file: {why} (name its folder with "
                               "--run to draw it)")
    for f in files:
        try:
            runs.append(read_run(f))
        except RunFileError as exc:
            skipped.append(f"{f.name} is not drawn from its file (not in the run format: {exc}); "
                           "its cards come from fit.json")
    return runs, skipped


def _deviation_class(pct) -> str:
    if pct is None or (isinstance(pct, float) and math.isnan(pct)):
        return ""
    a = abs(pct)
    return "ok" if a <= 1.0 else ("warn" if a <= 2.0 else "bad")


def _records(frame) -> list[dict]:
    rows = frame.to_dict(orient="records")
    for r in rows:
        for k, v in r.items():
            if isinstance(v, float) and math.isnan(v):
                r[k] = None
    return rows


def data_quality(runs) -> dict:
    """Completeness and CAN frame counts from the runs' sidecars."""
    rows, totals = [], {"frames_received": 0, "frames_lost": 0, "frames_duplicated": 0, "frames_crc_failed": 0}
    for run in runs:
        can = run.meta.get("can") or {}
        row = {
            "run": run.path.name,
            "program": run.program,
            "source": run.meta.get("source", "unknown"),
            "complete": run.complete,
            "samples": len(run.data),
            **{k: can.get(k) for k in totals},
        }
        for k in totals:
            totals[k] += int(can.get(k) or 0)
        rows.append(row)
    return {
        "runs": rows,
        "incomplete": [r["run"] for r in rows if not r["complete"]],
        "over_can": sum(1 for r in rows if r["frames_received"] is not None),
        "totals": totals,
    }


def _spring_names(fit: dict, *, per_condition: bool = True) -> set:
    """The parameters of the spring fit (its F_c per condition shares the damper's symbol)."""
    spring = fit.get("spring") or {}
    names = set((spring.get("unit") or {}).get("parameters", [])) | set((spring.get("law") or {}).get("parameters", []))
    for c in spring.get("conditions", []) if per_condition else ():
        names |= set(c["parameters"].values())
    return names


def _not_damper(fit: dict) -> set:
    """Parameters that share a damper symbol but belong to the spring or the valve (c_v per opening, F_c per condition)."""
    valve = fit.get("valve") or {}
    return _spring_names(fit) | set(valve.get("parameters", [])) | set(valve.get("parameters_per_temperature", []))


def _summary(fit: dict, tables, runs, quality) -> dict:
    t9 = tables.frames.get("table9")
    t3 = tables.frames.get("table3")
    out = {"tiles": []}
    worst = None if t9 is None else paper.largest_deviation(t9)
    if worst is not None:
        out["tiles"].append({
            "label": "Table 9, model vs paper",
            "value": f"{worst.deviation_pct:+.2f} %",
            "detail": f"largest of {t9.deviation_pct.notna().sum()} cells ({worst.temperature_C:g} C, {worst.current_A:g} A)",
            "class": _deviation_class(float(worst.deviation_pct)),
        })
    worst = None if t3 is None else paper.largest_deviation(t3[t3.opening_mm >= 1.0 - 1e-9])
    if worst is not None:
        out["tiles"].append({
            "label": "Table 3 flows at 7 MPa",
            "value": f"{worst.deviation_pct:+.3f} %",
            "detail": f"largest for openings 1-4 mm ({worst.opening_mm:g} mm)",
            "class": "ok" if abs(worst.deviation_pct) <= 1.0 else "bad",
        })
    spring = fit.get("spring")
    if spring:
        s = spring["statistics"]
        law = spring["law"]
        detail = f"R^2 {s['r2']:.6f}, RMSE {s['rmse'] * 1e3:.1f} N over {s['observations']:,} samples"
        if law.get("parameters"):
            gamma, tau = (fit["parameters"][n] for n in law["parameters"])
            detail += f"; law m(f): gamma {gamma['value']:.4g}, tau {tau['value']:.4g} s"
        out["tiles"].append({"label": "Spring fit", "value": f"NRMSE {s['nrmse_pct']:.2f} %", "detail": detail,
                             "class": "ok" if s["nrmse_pct"] < 1.0 else "warn"})
    damper = fit.get("damper")
    if damper:
        s = damper["statistics"]
        poor = (damper.get("adequacy") or {}).get("warnings")
        out["tiles"].append({
            "label": "Damper fit" + (": poor" if poor else ""),
            "value": f"NRMSE {s['nrmse_pct']:.2f} %",
            "detail": f"R^2 {s['r2']:.6f}, RMSE {s['rmse']:.1f} N over {s['observations']:,} samples",
            "class": "bad" if poor else ("ok" if s["nrmse_pct"] < 1.0 else "warn"),
        })
    n = len(runs)
    out["tiles"].append({
        "label": "Runs",
        "value": f"{n}",
        "detail": ", ".join(f"{n} {name}" for name, n in _program_counts(runs).items()) or "none drawn",
        "class": "",
    })
    lost = quality["totals"]["frames_lost"] + quality["totals"]["frames_crc_failed"]
    out["tiles"].append({
        "label": "Data quality",
        "value": f"{len(quality['incomplete'])} incomplete",
        "detail": (f"{quality['over_can']} run(s) over CAN: {quality['totals']['frames_lost']} frames lost, "
                   f"{quality['totals']['frames_crc_failed']} failed CRC" if quality["over_can"] else "no CAN runs"),
        "class": "ok" if not quality["incomplete"] and lost == 0 else "bad",
    })
    return out


def _program_counts(runs) -> dict:
    """Runs per program, in the program registry's order (the programs with none left out)."""
    counts = {name: len(programs.runs_of(runs, [name])) for name in programs.names()}
    return {name: n for name, n in counts.items() if n}


def _measuring(runs, kind: str) -> list:
    """The runs of the programs that measure ``kind`` (the damper, the spring)."""
    return programs.runs_of(runs, programs.measuring(kind))


def _warnings(fit: dict, quality: dict, not_drawn: list) -> list[str]:
    """fit.json's warnings (solver, bounds, identifiability, correlations), and what the run files add."""
    out = list(fit.get("warnings", []))
    for run in quality["incomplete"]:
        out.append(f"run {run} is incomplete (cut short); its samples were used as recorded")
    lost = quality["totals"]["frames_lost"] + quality["totals"]["frames_crc_failed"]
    if lost:
        out.append(f"{quality['totals']['frames_lost']} CAN frame(s) lost and {quality['totals']['frames_crc_failed']} "
                   "failing their CRC in the runs drawn")
    return out + not_drawn


def build_report(fit_path: Path, out_dir: Path, *, runs=None, progress=None) -> Report:
    """Write ``index.html`` (self-contained), ``report.md`` and the figures' PNG files into ``out_dir``.

    Parameters
    ----------
    fit_path : Path
        fit.json from ``isu identify fit``.
    out_dir : Path
        Output folder (created).
    runs : list of Path, optional
        Run files, folders or campaign.json to draw; the fit's inputs when omitted.
    """
    say = progress or (lambda msg: None)
    fit_path = Path(fit_path)
    fit = read_fit(fit_path)
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    tables = build_tables(fit)
    figs: dict[str, tuple[str, str, bytes]] = {}  # name -> (caption, file name, png)

    def add(name, caption, make):
        try:
            fig = make()
        except (KeyError, ValueError, DataError) as exc:
            say(f"figure {name} skipped: {exc}")
            return
        figs[name] = (caption, f"figures/{name}.png", figures.save(fig, fig_dir / f"{name}.png"))
        say(f"figure {name}")

    if (fit.get("damper") or {}).get("layout", "vane") != "vane":  # a generic model's section: the damper report
        return _damper_report(fit, fit_path, out_dir, tables, figs, add)
    run_list, not_drawn = _runs_from(runs, fit, fit_path)
    quality = data_quality(run_list)

    damping_runs = _measuring(run_list, "damper")
    stiffness_runs = _measuring(run_list, "spring")
    if fit.get("damper"):
        add("cards_model", "Dynamometer cards per oil temperature, one loop per control current; dashed: the identified model.",
            lambda: figures.card_overlays(fit))
    if damping_runs:
        add("cards", "Dynamometer cards from the run files (cycles after the fade-in), as in Fig. 21 of the paper.",
            lambda: figures.dynamometer_cards(damping_runs))
    if stiffness_runs:
        models = (fit.get("spring") or {}).get("loops")
        add("stiffness", "Stiffness loops per main pre-charge, one per excitation frequency, as in Fig. 22 of the paper.",
            lambda: figures.stiffness_loops(stiffness_runs, models={m["stem"]: (m["stroke_mm"], m["force_kN"]) for m in models}
                                            if models else None))
    if fit.get("damper"):
        add("force_velocity", "Half the compression-rebound difference against stroke velocity: measured and model.",
            lambda: figures.force_velocity(fit))
    if fit.get("spring"):
        add("polytropic", "Polytropic index m per main pre-charge and frequency (95 % intervals) and the law m(f) of "
            "rig/physics/gas_spring.py fitted to them, with its 95 % band.", lambda: figures.polytropic_index(fit))
        add("spring_stiffness", "Wheel stiffness of Eq. (30) of the identified gas spring against stroke, per main "
            "pre-charge and frequency; it drops where the sub chamber joins.", lambda: figures.spring_stiffness(fit))
    if fit["valve"].get("source") == "valve runs" or fit.get("damper"):
        add("valve", "c_v of Eq. (38) against valve opening, and Table 3's flows under Eq. (38).",
            lambda: figures.valve_characteristic(fit, paper.table3()))
    if fit.get("damper"):
        add("parameters", "c_w, K_w and c_h against the measured oil temperature with 95 % intervals, and the viscosity law.",
            lambda: figures.parameter_trends(fit))
        add("residuals", "Residuals against stroke velocity, oil temperature and time, and their autocorrelation.",
            lambda: figures.residual_plots(fit))
        add("correlation", "Correlation matrix of the damper's parameters (|rho| > 0.9 outlined).",
            lambda: figures.correlation_matrix(fit))

    t9 = tables.frames.get("table9")
    context = {
        "title": f"Identification report: {fit['context']['name']}",
        "paper": bool(fit["context"].get("paper")),
        "fit": fit,
        "fit_file": str(fit_path),
        "summary": _summary(fit, tables, run_list, quality),
        "warnings": _warnings(fit, quality, not_drawn),
        "tables": {name: _records(frame) for name, frame in tables.frames.items()},
        "tables_markdown": tables.markdown,
        "tables_skipped": tables.skipped,
        "deviation_class": _deviation_class,
        "figures": {name: {"caption": c, "file": f, "data": base64.b64encode(png).decode("ascii")}
                    for name, (c, f, png) in figs.items()},
        "consistency": [f.to_dict() for f in consistency.findings()] if fit["context"].get("paper") else [],
        "quality": quality,
        "engineering": quantities.engineering(fit) if fit.get("damper") else None,
        "damper_parameters": (quantities.parameter_rows(fit, quantities.damper_parameter_names(fit, exclude=_not_damper(fit)))
                              if fit.get("damper") else []),
        "spring_parameters": quantities.parameter_rows(fit, [n for n in fit["parameters"]
                                                             if n in _spring_names(fit, per_condition=False)]),
        "table9_has_rows": t9 is not None and len(t9) > 0,
        "runs": run_list,
    }
    return _write(out_dir, context, figs, "report")


def _write(out_dir: Path, context: dict, figs: dict, template: str) -> Report:
    html_path = out_dir / "index.html"
    md_path = out_dir / "report.md"
    write_text(html_path, render_html(context, template))
    write_text(md_path, render_markdown(context, template))
    return Report(directory=out_dir, html=html_path, markdown=md_path,
                  figures={n: out_dir / f for n, (_, f, _) in figs.items()}, warnings=context["warnings"])


def _damper_report(fit: dict, fit_path: Path, out_dir: Path, tables, figs: dict, add) -> Report:
    """The report of a damper fitted with a generic model (:mod:`isu_bench.reports.damper`) or a dynamic one
    (:mod:`isu_bench.reports.dynamic`)."""
    inputs = fit["provenance"]["inputs"]
    quality = {"incomplete": [Path(i["path"]).name for i in inputs if i.get("complete") is False], "runs": inputs}
    if fit["damper"]["layout"] == "dynamic":
        not_drawn = dynamic.figures(fit, add, fit_path)
        context = {"title": f"Identification report: {fit['context']['name']}", "fit": fit, "fit_file": fit_path.name,
                   "warnings": list(fit.get("warnings", [])) + not_drawn,
                   "poor": (fit["damper"].get("adequacy") or {}).get("warnings", []),
                   "tables_markdown": tables.markdown, "tables": {n: _records(f) for n, f in tables.frames.items()},
                   "figures": {name: {"caption": c, "file": f, "data": base64.b64encode(png).decode("ascii")}
                               for name, (c, f, png) in figs.items()},
                   "conditioning": (fit.get("conditioning") or {}).get("runs", []),
                   "models": [m for m in (fit.get("models") or []) if not m.get("failed")],
                   "failed_models": [m for m in (fit.get("models") or []) if m.get("failed")],
                   **dynamic.context(fit, quality)}
        return _write(out_dir, context, figs, "dynamic")
    not_drawn = damper.figures(fit, add, fit_path)
    warnings = list(fit.get("warnings", [])) + not_drawn
    context = {
        "title": f"Identification report: {fit['context']['name']}",
        "fit": fit,
        "fit_file": fit_path.name,
        "tiles": damper.tiles(fit, quality),
        "engineering": quantities.engineering(fit),
        "damper_parameters": quantities.parameter_rows(fit, quantities.damper_parameter_names(fit)),
        "groups": sorted(fit["damper"]["groups"], key=lambda g: (natural_key(g["setting"] or ""), g["temperature_C"] is None,
                                                                 g["temperature_C"] or 0.0)),
        "warnings": warnings,
        "poor": (fit["damper"].get("adequacy") or {}).get("warnings", []),
        "tables": {name: _records(frame) for name, frame in tables.frames.items()},
        "tables_markdown": tables.markdown,
        "summary_headings": summary_headings(fit),
        "figures": {name: {"caption": c, "file": f, "data": base64.b64encode(png).decode("ascii")}
                    for name, (c, f, png) in figs.items()},
        "conditioning": (fit.get("conditioning") or {}).get("runs", []),
        "manifest": damper.manifest_rows(fit),
        "models": [m for m in (fit.get("models") or []) if not m.get("failed")],
        "failed_models": [m for m in (fit.get("models") or []) if m.get("failed")],
    }
    return _write(out_dir, context, figs, "damper")
